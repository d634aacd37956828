"""Student-t residuals of the take model (TakeConfig.student): weights, likelihood, fit, prediction, store."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from test_take_model import take_featureset  # noqa: E402

from bayes_sfc.models.take import GROUPS, TakeConfig, layout_of, tail_scales, tail_sites  # noqa: E402
from bayes_sfc.models.take_data import build_take_data  # noqa: E402


def test_tail_sites_name_known_groups_once():
    # the default: t rhythm per syllable, ν = 10 (STUDENT_DF_NOTE); melody's scale per take, ν = 10
    assert tail_sites(TakeConfig()) == ("tail_rhythm", "tail_take_melody")
    assert TakeConfig().student_df == 10.0 and TakeConfig().student_take_df == 10.0
    assert tail_sites(TakeConfig(student=(), student_take=("energy", "melody"))) == ("tail_take_energy",
                                                                                     "tail_take_melody")
    with pytest.raises(ValueError, match="student_take names feature groups"):
        tail_sites(TakeConfig(student_take=("tempo",)))
    with pytest.raises(ValueError, match="student_take_df"):
        tail_sites(TakeConfig(student_take_df=1.5))
    assert tail_sites(TakeConfig(student=("rhythm",), student_take=())) == ("tail_rhythm",)
    assert tail_sites(TakeConfig(student=(), student_take=())) == ()
    assert tail_sites(TakeConfig(student=("rhythm", "melody"), student_take=())) == ("tail_rhythm", "tail_melody")
    with pytest.raises(ValueError, match="feature groups"):
        tail_sites(TakeConfig(student=("tempo",)))
    with pytest.raises(ValueError, match="at most once"):
        tail_sites(TakeConfig(student=("rhythm", "rhythm")))
    with pytest.raises(ValueError, match="student_df"):
        tail_sites(TakeConfig(student=("rhythm",), student_df=2.0))


def test_tail_scales_draw_only_for_student_groups():
    calls = []

    def gamma(g, a, shape):
        calls.append((g, a, shape))
        return np.full(shape, 8.0)          # λ = 8 / (ν/2) = 4 → sd multiplier 1/2

    sw = tail_scales(TakeConfig(student=("rhythm",), student_df=4.0, student_take=()), (2, 3), gamma, np)
    assert sw.shape == (2, 3, len(GROUPS)) and calls == [(1, 2.0, (2, 3))]
    assert np.allclose(sw[..., 1], 0.5) and np.allclose(sw[..., [0, 2]], 1.0)
    # a far-tail weight is raised to NEW_WEIGHT_MIN (sd at most 10× the scale)
    tiny = tail_scales(TakeConfig(student=("rhythm",), student_take=()), (4,), lambda g, a, sh: np.full(sh, 1e-12), np)
    assert np.allclose(tiny[..., 1], 10.0)


def test_take_weights_are_drawn_once_per_take_and_multiply_the_syllable_weights():
    calls = []

    def gamma(g, a, shape):
        calls.append((g, a, shape))
        return np.arange(1.0, 1.0 + np.prod(shape)).reshape(shape)

    cfg = TakeConfig(student=("melody",), student_df=4.0, student_take=("melody", "energy"), student_take_df=6.0)
    sw = tail_scales(cfg, (2, 3), gamma, np)
    # streams: group g's syllable weights g, its take weights len(GROUPS) + g; a take weight per take (shape (2, 1))
    assert calls == [(0, 2.0, (2, 3)), (3, 3.0, (2, 1)), (5, 3.0, (2, 1))]
    syl = (np.arange(1.0, 7.0).reshape(2, 3) / 2.0) ** -0.5
    take = (np.arange(1.0, 3.0).reshape(2, 1) / 3.0) ** -0.5
    np.testing.assert_allclose(sw[..., 0], syl * take)
    np.testing.assert_allclose(sw[..., 2], np.broadcast_to(take, (2, 3)))
    np.testing.assert_allclose(sw[..., 1], 1.0)


def test_residual_sd_factor_is_the_t_residuals_sd_per_unit_scale():
    from bayes_sfc.models.take import residual_sd_factor

    cfg = TakeConfig(student=("melody",), student_df=6.0, student_take=())
    f = residual_sd_factor(cfg)
    assert np.allclose(f[:3], np.sqrt(1.5)) and np.allclose(f[3:], 1.0) and len(f) == layout_of(cfg).n_sd
    rng = np.random.default_rng(0)
    t = rng.standard_t(6.0, 400_000)
    assert np.std(t) == pytest.approx(f[0], rel=0.01)
    # per syllable and per take: independent weights, the variance factors multiply
    both = residual_sd_factor(TakeConfig(student=("melody",), student_df=6.0, student_take=("melody",),
                                         student_take_df=10.0))
    nu = 10.0
    mixed = t * (rng.gamma(nu / 2, 2 / nu, t.size) ** -0.5)
    assert np.allclose(both[:3], np.sqrt(1.5 * 1.25)) and np.std(mixed) == pytest.approx(both[0], rel=0.01)


def test_tail_indices_number_each_observed_syllable_once():
    from bayes_sfc.inference.take_fit import take_model_data

    td = build_take_data(take_featureset(n_sentences=4))
    data = take_model_data(td, n_buckets=2)
    for name, d0, Dg in GROUPS:
        n = data[f"n_tail_{name}"]
        seen = []
        for bk in data["buckets"]:
            idx = np.asarray(bk[f"tail_index_{name}"])
            obs = np.asarray(bk["M"])[..., d0:d0 + Dg].any(-1) & np.asarray(bk["row"])
            assert np.all(idx[~obs] == n)                     # the dummy entry (weight 1)
            seen.extend(idx[obs].tolist())
        assert sorted(seen) == list(range(n))
        # one take weight per take with an observed value of the group, the dummy entry for the others
        nt, seen = data[f"n_tail_take_{name}"], []
        for bk in data["buckets"]:
            idx = np.asarray(bk[f"tail_index_take_{name}"])
            obs = (np.asarray(bk["M"])[..., d0:d0 + Dg].any(-1) & np.asarray(bk["row"])).any(-1)
            assert idx.shape == obs.shape and np.all(idx[~obs] == nt)
            seen.extend(idx[obs].tolist())
        assert sorted(seen) == list(range(nt)) and nt == len(td.length)


def _two_sentence_bucket(sd_at):
    """A two-sentence fixture's one bucket, its sizes and parameters with a flat hidden layer; ``sd_at(sd)``
    edits the (A, S, n_sd) take-level sds (all 0.3; the default layout's, with the take slope)."""
    import jax.numpy as jnp

    from bayes_sfc.inference.take_fit import take_model_data

    td = build_take_data(take_featureset(n_sentences=2))
    data = take_model_data(td, n_buckets=1)
    A, J, S = data["n_actors"], data["n_sentences"], data["n_styles"]
    H = 2
    params = {"W1": jnp.zeros((3, td.P.shape[-1], H)), "b1": jnp.zeros((3, H)), "c0": jnp.zeros(5),
              "g0": jnp.zeros(5), "V0": jnp.zeros((5, H)), "tau": jnp.ones((6, 5)), "phi": jnp.array([0.5, 0.4, 0.3]),
              "L3": jnp.eye(3), "sd": sd_at(jnp.full((A, S, layout_of(TakeConfig()).n_sd), 0.3))}
    return data, data["buckets"][0], A, J, H, params


def test_a_small_weight_inflates_only_its_syllables_residual_variance():
    import jax.numpy as jnp

    from bayes_sfc.models.take import _group_parts

    data, bk, A, J, H, params = _two_sentence_bucket(lambda sd: sd.at[..., 3].set(0.5))
    cfg = TakeConfig(hidden=H, student=("rhythm",))
    n = data["n_tail_rhythm"]
    lam = jnp.ones(n).at[0].set(0.25)                         # the first observed syllable: variance × 4
    _, _, m, B1, _, _ = _group_parts(1, {**params, "tail_rhythm": jnp.ones(n)}, bk, cfg, A, J)
    B4 = _group_parts(1, {**params, "tail_rhythm": lam}, bk, cfg, A, J)[3]
    u, i = np.argwhere(np.asarray(bk["tail_index_rhythm"]) == 0)[0]
    d = np.asarray(B4 - B1)[u]
    assert d[i, i] == pytest.approx(3 * 0.5 ** 2, rel=1e-4)       # residual variance 0.25 → 1.0
    # its covariances with the take's other observed syllables scale by 2 (one sd factor; the take offset's
    # 0.3² stays); the other takes are untouched
    R1 = np.asarray(B1)[u]
    off = [k for k in np.flatnonzero(np.asarray(m)[u]) if k != i]
    assert len(off) > 2
    assert np.allclose(np.asarray(B4)[u][i, off] - 0.3 ** 2, 2 * (R1[i, off] - 0.3 ** 2), atol=1e-5)
    others = [k for k in range(B1.shape[0]) if k != u]
    assert np.allclose(np.asarray(B4)[others], np.asarray(B1)[others])


def test_a_small_take_weight_inflates_its_takes_whole_melody_residual():
    import jax.numpy as jnp

    from bayes_sfc.models.take import JITTER, _group_parts

    # no range gain and no take slope: offset + residual
    data, bk, A, J, H, params = _two_sentence_bucket(lambda sd: sd.at[..., 8:].set(0.0))
    cfg = TakeConfig(hidden=H, student=(), student_take=("melody",))
    n = data["n_tail_take_melody"]
    lam = jnp.ones(n).at[1].set(0.25)                             # the second take: residual variance × 4
    _, _, m, B1, _, _ = _group_parts(0, {**params, "tail_take_melody": jnp.ones(n)}, bk, cfg, A, J)
    B4 = _group_parts(0, {**params, "tail_take_melody": lam}, bk, cfg, A, J)[3]
    u = int(np.flatnonzero(np.asarray(bk["tail_index_take_melody"]) == 1)[0])
    obs = np.flatnonzero(np.asarray(m)[u])
    # residual part = B − the take offset's 0.3² on observed pairs − the jitter on observed diagonal entries
    fixed = 0.3 ** 2 + JITTER * np.eye(len(obs))
    r1 = np.asarray(B1)[u][np.ix_(obs, obs)] - fixed
    r4 = np.asarray(B4)[u][np.ix_(obs, obs)] - fixed
    np.testing.assert_allclose(r4, 4.0 * r1, rtol=1e-4, atol=1e-6)
    others = [k for k in range(B1.shape[0]) if k != u]
    assert np.allclose(np.asarray(B4)[others], np.asarray(B1)[others])
    # the rhythm and energy groups ignore melody's take weights
    for g in (1, 2):
        np.testing.assert_array_equal(
            np.asarray(_group_parts(g, {**params, "tail_take_melody": lam}, bk, cfg, A, J)[3]),
            np.asarray(_group_parts(g, {**params, "tail_take_melody": jnp.ones(n)}, bk, cfg, A, J)[3]))


def test_take_weights_find_the_takes_whose_melody_wanders_more():
    """Every cell's first take simulated with 3× the melody residual sd: the fitted take weights split into two
    groups (their spread far wider than when all takes share one sd)."""
    import jax

    from bayes_sfc.inference.take_fit import fit_take

    cfg = TakeConfig(hidden=2, student=(), student_take=("melody",), student_take_df=4.0)
    spread = {}
    for wide in (1.0, 3.0):
        td = build_take_data(take_featureset(n_sentences=6, first_take_resid=wide))
        _, diag = fit_take(td, key=jax.random.PRNGKey(0), config=cfg, steps=800, num_draws=100)
        q01, q50, q99 = diag["tail_weight_quantiles"]["tail_take_melody"]
        assert q01 < q50 < q99
        spread[wide] = q99 / q01
    assert spread[3.0] > 3.0 * spread[1.0], spread


def _with_rhythm_outliers(fs, *, share: float, size: float, seed: int):
    """The feature set with ``share`` of the expressive syllables' ``log(1 + C)`` shifted by ±``size``."""
    rng = np.random.default_rng(seed)
    C = fs.arrays["C"].copy()
    expressive = np.array([fs.utterances[k]["style"] != "neutral" for k in fs.arrays["utt"]])
    hit = expressive & (rng.random(C.size) < share)
    C[hit] = np.expm1(np.log1p(C[hit]) + size * rng.choice([-1.0, 1.0], hit.sum()))
    return type(fs)(arrays={**fs.arrays, "C": C}, utterances=fs.utterances, meta=fs.meta), int(hit.sum())


def test_student_rhythm_is_robust_to_outlying_syllables(tmp_path):
    """With 5 % of the rhythm values 12 sd off, the Gaussian residual sd inflates; the Student-t one stays near
    the simulation's 0.05 (log(1 + C)), and its predictive takes carry heavy-tailed rhythm."""
    import jax

    from bayes_sfc.inference.take_fit import fit_take
    from bayes_sfc.io import sha256_file
    from bayes_sfc.models.store import ModelStoreError, _load_take, _npz_bytes
    from bayes_sfc.models.take import derived
    from bayes_sfc.models.take_data import neutral_reference, paired_input
    from bayes_sfc.models.take_posterior import SITES, predict_take

    fs, n_hit = _with_rhythm_outliers(take_featureset(n_sentences=6), share=0.05, size=0.6, seed=1)
    assert n_hit > 5
    td = build_take_data(fs)
    sds = {}
    posts = {}
    for name, cfg in (("gauss", TakeConfig(hidden=2, student=(), student_take=())),
                      ("student", TakeConfig(hidden=2, student=("rhythm",), student_df=4.0,     # heavy tails: ν = 4
                                             student_take=()))):
        post, diag = fit_take(td, key=jax.random.PRNGKey(0), config=cfg, steps=800, num_draws=100)
        sd = np.stack([derived({k: np.asarray(post.draws[k][i], float) for k in SITES}, cfg, xp=np)["sd"]
                       for i in range(post.num_draws)])
        sds[name] = float(np.median(sd[..., 3])) * td.scale[3]
        posts[name] = post
        assert not any(k.startswith("tail_") for k in post.draws)        # fit-time only, not stored
        if cfg.student:
            q01, q50, _ = diag["tail_weight_quantiles"]["tail_rhythm"]
        else:
            assert "tail_weight_quantiles" not in diag
    assert q01 < 0.5 < q50                                               # the outliers get small weights
    assert sds["student"] < 0.6 * sds["gauss"], sds
    assert abs(sds["student"] - 0.05) < abs(sds["gauss"] - 0.05), sds

    # the store keeps the configuration (a JSON list back to a tuple) and the predictions' bytes
    post = posts["student"]
    p = tmp_path / "take.npz"
    p.write_bytes(_npz_bytes({**{f"draw_{k}": v for k, v in post.draws.items()}, "scale": post.scale}))
    doc = {"config": {**post.config._asdict(), "student": list(post.config.student)}, "actors": list(post.actors),
           "styles": list(post.styles), "sentences": list(post.sentences), "neutral_style": "neutral", "inference": {}}
    back = _load_take(p, sha256_file(p), doc)
    assert back.config == post.config
    k = next(i for i, u in enumerate(fs.utterances) if u["style"] != "neutral")
    inp, _ = paired_input(fs, k, neutral_reference(fs))
    args = dict(actor="a", style="happy", key=jax.random.PRNGKey(3), kind="take", num_draws=20)
    assert np.array_equal(predict_take(post, inp, **args), predict_take(back, inp, **args))
    with pytest.raises(ModelStoreError, match="feature groups"):
        _load_take(p, sha256_file(p), {**doc, "config": {**doc["config"], "student": ["tempo"]}})

    # new takes: the Student-t model's rhythm has heavier tails than the Gaussian model's (same draws count)
    def kurtosis(post):
        v = predict_take(post, inp, actor="a", style="happy", key=jax.random.PRNGKey(5), kind="take",
                         num_draws=300)[..., 3]
        r = v - v.mean(0)
        return float((r ** 4).mean() / (r ** 2).mean() ** 2)

    assert kurtosis(posts["student"]) > kurtosis(posts["gauss"]) + 1.0


@pytest.mark.parametrize("value, want", [("none", ()), ("rhythm, melody", ("rhythm", "melody")), (None, None)])
def test_fit_take_student_option(value, want):
    import argparse

    from bayes_sfc.cli.fit import add_arguments, fit_config

    p = argparse.ArgumentParser()
    add_arguments(p)
    args = p.parse_args(["features", "--out", "m"] + ([] if value is None else ["--take-student", value]))
    assert fit_config(args).take.student == (TakeConfig().student if want is None else want)


@pytest.mark.parametrize("value, want", [("none", ()), ("melody,energy", ("melody", "energy")), (None, None)])
def test_fit_take_student_take_option(value, want):
    import argparse

    from bayes_sfc.cli.fit import add_arguments, fit_config

    p = argparse.ArgumentParser()
    add_arguments(p)
    args = p.parse_args(["features", "--out", "m"] + ([] if value is None else ["--take-student-take", value]))
    assert fit_config(args).take.student_take == (TakeConfig().student_take if want is None else want)
    assert fit_config(args).take.student == TakeConfig().student


def test_fit_refuses_an_unknown_student_group_in_one_line(tmp_path, capsys):
    from bayes_sfc.cli.main import main

    rc = main(["fit", str(tmp_path / "no_features"), "--out", str(tmp_path / "m"), "--take-student", "tempo"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--take-student" in err[0] and "tempo" in err[0], err
    assert not (tmp_path / "m").exists()
    rc = main(["fit", str(tmp_path / "no_features"), "--out", str(tmp_path / "m"), "--take-student-take", "pitch"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--take-student-take" in err[0] and "pitch" in err[0], err
    assert not (tmp_path / "m").exists()


def test_point_prediction_of_c_is_the_log_normal_mean_and_ignores_a_far_tail_draw():
    """Rhythm's point prediction: exp(μ + σ²/2) − 1 of the predictive log(1 + C) draws; one far-tail draw of a
    Student-t residual moves it by its share of the variance only, not by its exponential."""
    from bayes_sfc.evaluation.take_eval import point_prediction

    rng = np.random.default_rng(0)
    mu, sd, S, n = 0.1, 0.3, 4000, 3
    take = np.zeros((S, n, 5))
    take[:, :, 3] = mu + sd * rng.standard_normal((S, n))
    mean = np.zeros((S, n, 5))
    got = point_prediction(mean, take)[:, 3]
    np.testing.assert_allclose(got, np.expm1(mu + sd ** 2 / 2), atol=0.02)
    take[0, 0, 3] = 12.0                    # one draw 40 sd out: the plain average of expm1 would be ~40
    got2 = point_prediction(mean, take)[:, 3]
    assert np.expm1(take[:, 0, 3]).mean() > 30 and got2[0] < 0.3, (got2, np.expm1(take[:, 0, 3]).mean())
    np.testing.assert_array_equal(got2[1:], got[1:])
