"""Deterministic baseline: fit on a toy function of the ramps, determinism, errors, store, real EmoDB."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from bayes_sfc.jaxconfig import configure

configure()

import jax  # noqa: E402

from bayes_sfc.errors import UnknownStyleError  # noqa: E402
from bayes_sfc.features.ramps import ramps  # noqa: E402
from bayes_sfc.models.baseline import (  # noqa: E402
    BaselineModel,
    baseline_from_arrays,
    baseline_predict,
    baseline_to_arrays,
    fit_baseline,
)
from bayes_sfc.models.data import GeneratorData, GroupSpec, Scaler  # noqa: E402

LENGTHS = (5, 8, 11, 14)
KEYS = [("a1", "neutral"), ("a1", "joy"), ("a2", "neutral")]     # ("a2", "joy") is not trained
AMP = np.array([[1.0, 0.3], [3.0, 0.6], [2.0, 0.1]])               # (K, G)
OFFSET = np.array([2.0, -0.5])                                     # (G,)
STEPS = 1500


def truth(n: int, k: int) -> np.ndarray:
    """(n, G=2, D=3) raw values: melody (3 outputs, shifted copies), rhythm (1 output)."""
    rel = ramps(n)[:, 2]
    y = np.zeros((n, 2, 3))
    for d in range(3):
        y[:, 0, d] = OFFSET[0] + AMP[k, 0] * np.sin(3 * rel) + 0.3 * d
    y[:, 1, 0] = OFFSET[1] + AMP[k, 1] * np.sin(3 * rel)
    return y


def toy_data() -> GeneratorData:
    K, N = len(KEYS), sum(LENGTHS)
    out_mask = np.array([[True, True, True], [True, False, False]])
    X = np.zeros((K, N, 3))
    raw = np.zeros((K, N, 2, 3))
    M = np.zeros((K, N, 2, 3), bool)
    row_utt = np.full((K, N), -1, np.int32)
    u = 0
    for k in range(K):
        o = 0
        for n in LENGTHS:
            X[k, o:o + n] = ramps(n)
            raw[k, o:o + n] = truth(n, k)
            M[k, o:o + n] = out_mask
            row_utt[k, o:o + n] = u
            u += 1
            o += n
    mean = (raw * M).sum((0, 1)) / np.maximum(M.sum((0, 1)), 1)
    sd = np.sqrt((((raw - mean) ** 2) * M).sum((0, 1)) / np.maximum(M.sum((0, 1)), 1))
    sc = Scaler(mean=np.where(out_mask, mean, 0.0), sd=np.where(out_mask & (sd > 0), sd, 1.0))
    return GeneratorData(X=X, Y=np.where(M, sc.forward(raw), 0.0), M=M, row_utt=row_utt,
                         actor_idx=np.array([0, 0, 1], np.int32), style_idx=np.array([0, 1, 0], np.int32),
                         out_mask=out_mask, actors=("a1", "a2"), styles=("neutral", "joy"),
                         groups=(GroupSpec("melody", "f0", 3), GroupSpec("rhythm", "C", 1)), scaler=sc)


@pytest.fixture(scope="module")
def toy():
    data = toy_data()
    return data, fit_baseline(data, key=jax.random.PRNGKey(0), steps=STEPS)


def _digest(m: BaselineModel) -> str:
    return hashlib.sha256(m.W1.tobytes() + m.b1.tobytes() + m.V.tobytes()).hexdigest()


def test_fits_toy_function(toy):
    data, m = toy
    assert m.W1.shape == (3, 2, 3, 17) and m.V.shape == (3, 2, 18, 3) and m.resid_sd.shape == (3, 2, 3)
    assert np.isnan(m.resid_sd[:, 1, 1:]).all()
    # training RMSE in raw units: small against each network's amplitude (λ = 1e-4 costs ≈ 3-7 %)
    assert np.all(m.resid_sd[:, 0, :] < 0.08 * AMP[:, :1]), m.resid_sd
    assert np.all(m.resid_sd[:, 1, 0] < 0.08 * AMP[:, 1]), m.resid_sd
    assert m.losses.shape == (STEPS,) and m.losses[-1] < 0.05 * m.losses[0]
    assert m.info["compile_s"] > 0 and m.info["run_s"] > 0
    for k, (a, s) in enumerate(KEYS):
        pred = baseline_predict(m, 11, a, s)
        np.testing.assert_allclose(pred[:, 0], truth(11, k)[:, 0], atol=0.1 * AMP[k, 0])
        assert np.isnan(pred[:, 1, 1:]).all()


def test_unseen_lengths_finite_and_gv(toy):
    data, m = toy
    for n in (1, 2, 3, 20, 30):
        pred = baseline_predict(m, n, "a1", "joy")
        assert pred.shape == (n, 2, 3)
        assert np.isfinite(pred[:, m.out_mask]).all()
    # point GV: per-group log variance mean of the training utterances, applied by gv=True
    n = 9
    g = baseline_predict(m, n, "a1", "joy", gv=True)
    np.testing.assert_allclose(g[:, 0].var(0), np.exp(m.gv_mean[1, 0]), rtol=1e-6)
    np.testing.assert_allclose(g[:, 0].mean(0), baseline_predict(m, n, "a1", "joy")[:, 0].mean(0), rtol=1e-6)
    np.testing.assert_array_equal(baseline_predict(m, 1, "a1", "joy", gv=True), baseline_predict(m, 1, "a1", "joy"))
    assert np.all(m.gv_var[:, m.out_mask] >= 0) and np.isnan(m.gv_mean[:, ~m.out_mask]).all()


def test_same_key_same_bytes_other_key_differs(toy):
    data, m = toy
    again = fit_baseline(data, key=jax.random.PRNGKey(0), steps=50)
    twice = fit_baseline(data, key=jax.random.PRNGKey(0), steps=50)
    other = fit_baseline(data, key=jax.random.PRNGKey(1), steps=50)
    assert _digest(again) == _digest(twice)
    assert _digest(again) != _digest(other)
    assert not np.allclose(again.W1[0, 0], again.W1[0, 0, :, :1])   # random init: hidden units differ


def test_unknown_actor_or_style(toy):
    _, m = toy
    for a, s in (("a2", "joy"), ("zz", "neutral"), ("a1", "anger")):
        with pytest.raises(UnknownStyleError) as e:
            baseline_predict(m, 5, a, s)
        msg = str(e.value)
        assert "\n" not in msg and "a1, a2" in msg and "neutral, joy" in msg


def test_arrays_round_trip(toy, tmp_path):
    _, m = toy
    np.savez(tmp_path / "bl.npz", **baseline_to_arrays(m))
    with np.load(tmp_path / "bl.npz", allow_pickle=False) as z:
        back = baseline_from_arrays(z)
    for f in ("W1", "b1", "V", "resid_sd", "gv_mean", "gv_var", "out_mask", "losses"):
        np.testing.assert_array_equal(getattr(back, f), getattr(m, f))
    np.testing.assert_array_equal(back.scaler.sd, m.scaler.sd)
    assert back.keys == m.keys and back.group_names == m.group_names and back.config == m.config
    np.testing.assert_array_equal(baseline_predict(back, 7, "a2", "neutral", gv=True),
                                  baseline_predict(m, 7, "a2", "neutral", gv=True))
    bad = baseline_to_arrays(m)
    del bad["bl_V"]
    with pytest.raises(KeyError, match="bl_V"):
        baseline_from_arrays(bad)


def test_emodb_baseline_fits_f0(emodb_dir):
    from bayes_sfc.corpus.emodb import read_emodb
    from bayes_sfc.features.extract import extract_features
    from bayes_sfc.models.data import build_data

    fs = extract_features(read_emodb(emodb_dir), hash_files=False)
    data = build_data(fs, groups=("melody", "rhythm", "energy"))
    m = fit_baseline(data, key=jax.random.PRNGKey(0), steps=1000)
    W = data.M & data.out_mask[None, None]
    for g in range(3):
        n = W[:, :, g].sum(1)                                       # (K, D)
        rmse = np.sqrt(np.nansum(m.resid_sd[:, g] ** 2 * n) / n.sum())
        raw = data.scaler.inverse(data.Y)[:, :, g]
        sd = np.sqrt(np.where(W[:, :, g], (raw - data.scaler.mean[g]) ** 2, 0.0).sum() / n.sum())
        assert rmse < sd, (data.groups[g].name, rmse, sd)
        if g == 0:
            assert rmse < 0.7 * sd
    pred = baseline_predict(m, 12, "03", "anger", gv=True)
    assert np.isfinite(pred[:, data.out_mask]).all()
