"""The take model: data layout, syllable alignment, fitting, prediction, variants, storage."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from bayes_sfc.features.featureset import FeatureSet  # noqa: E402
from bayes_sfc.features.ramps import ramps  # noqa: E402
from bayes_sfc.models.take_data import (align_syllables, build_take_data, buckets, from_model_scale,  # noqa: E402
                                        paired_input, neutral_reference, to_model_scale)

#: known truth of the simulation: style -> (f0 offset st, f0 gain on the neutral's deviation, log(1+C) offset,
#: energy offset dB)
TRUTH = {"happy": (4.0, 0.5, -0.05, 2.0), "sad": (-3.0, -0.4, 0.15, -1.5)}
TAKE_SD = 1.0       # take-level f0 offset sd (st)
RESID_SD = 0.5      # per-syllable f0 residual sd (st)


def take_featureset(*, seed: int = 0, n_sentences: int = 10, actors=("a", "b"), takes: int = 2,
                    slopes: dict | None = None, first_take_resid: float = 1.0,
                    point_noise: dict | None = None, take_slope_sd: float = 0.0) -> FeatureSet:
    """Neutral takes with sentence-specific contours; expressive takes from a known take model.

    ``slopes`` (style -> st): a linear f0 slope over the utterance added to that style's takes (none by default).
    ``first_take_resid``: the melody residual's sd of every expressive cell's first take, times the others'.
    ``point_noise`` (style -> (shared, own)): the sds (st) of the melody residual's part shared by a syllable's
    three f0 points and of each point's own part (default ``(RESID_SD, 0.1)``: points correlated at 0.96).
    ``take_slope_sd``: the sd (st per utterance) of each expressive take's own f0 slope over relative position.
    """
    rng = np.random.default_rng(seed)
    cols = {k: [] for k in ("utt", "syl", "ramps", "f0", "f0_mask", "C", "energy", "energy_db", "expected",
                            "duration", "pause_after", "nucleus", "bounds", "positions")}
    utts = []

    def add(a, s, sent, take, f0, C, e):
        n = len(C)
        k = len(utts)
        mask = np.isfinite(f0)
        cols["utt"].append(np.full(n, k, np.int32))
        cols["syl"].append(np.arange(n, dtype=np.int32))
        cols["ramps"].append(ramps(n))
        cols["f0"].append(f0)
        cols["f0_mask"].append(mask)
        cols["C"].append(C)
        cols["energy"].append(e)
        cols["energy_db"].append(e - 20)
        cols["expected"].append(np.full(n, 0.2))
        cols["duration"].append(np.full(n, 0.2))
        pa = np.zeros(n)
        pa[n // 2] = 0.2
        cols["pause_after"].append(pa)
        t = np.arange(n) * 0.2
        cols["nucleus"].append(np.stack([t + 0.05, t + 0.15], 1))
        cols["bounds"].append(np.stack([t, t + 0.2], 1))
        cols["positions"].append(np.column_stack([np.ones(n), np.ones(n), np.zeros(n)]))
        utts.append({"id": f"{a}_{s}_{sent}_{take}", "actor": a, "style": s, "sentence": sent, "take": str(take),
                     "n_syllables": n, "audio": "", "alignment": None, "motion": None,
                     "syllables": [f"{sent}{i}" for i in range(n)]})

    for j in range(n_sentences):
        n = 5 + j % 6
        shape = 3.0 * rng.standard_normal(n)          # the sentence's own melody
        for a in actors:
            x = np.repeat(shape[:, None], 3, 1) + np.array([-0.3, 0.0, 0.3]) + 0.3 * rng.standard_normal((n, 3))
            x[rng.random(n) < 0.1] = np.nan
            Cn = 0.1 * rng.standard_normal(n)
            en = 2.0 * rng.standard_normal(n)
            add(a, "neutral", f"s{j}", 1, x, Cn, en)
            xbar = np.nanmean(x)
            for s, (off, gain, c_off, e_off) in TRUTH.items():
                shared, own = (point_noise or {}).get(s, (RESID_SD, 0.1))
                for t in range(1, takes + 1):
                    dev = np.where(np.isfinite(x), x - xbar, 0.0)
                    w = first_take_resid if t == 1 else 1.0
                    y = xbar + dev * (1 + gain) + off + TAKE_SD * rng.standard_normal() \
                        + w * (shared * rng.standard_normal((n, 1)) + own * rng.standard_normal((n, 3))) \
                        + (slopes or {}).get(s, 0.0) * (ramps(n)[:, 2:3] - 0.5)
                    if take_slope_sd:        # drawn only when asked: the other tests' random streams stay as they were
                        y = y + take_slope_sd * rng.standard_normal() * (ramps(n)[:, 2:3] - 0.5)
                    y[rng.random(n) < 0.1] = np.nan
                    C = np.expm1(np.log1p(Cn) + c_off + 0.05 * rng.standard_normal(n))
                    e = en + e_off + 0.5 * rng.standard_normal(n)
                    add(a, s, f"s{j}", t, y, C, e)
    arrays = {k: np.concatenate(v) for k, v in cols.items()}
    return FeatureSet(arrays=arrays, utterances=utts,
                      meta={"corpus": "simulated-takes", "neutral_style": "neutral",
                            "actors": {a: {"f0_ref_hz": 100.0} for a in actors}})


@pytest.fixture(scope="module")
def tfs():
    return take_featureset()


@pytest.fixture(scope="module")
def fitted(tfs):
    import jax

    from bayes_sfc.inference.take_fit import fit_take

    train = [k for k, u in enumerate(tfs.utterances) if u["sentence"] not in ("s8", "s9")]
    td = build_take_data(tfs, utterances=train)
    post, diag = fit_take(td, key=jax.random.PRNGKey(0), steps=1500, num_draws=100)
    return post, diag, train


def test_align_equal_lengths_is_identity():
    assert align_syllables(list("abcd"), list("abcd")).tolist() == [0, 1, 2, 3]


def test_align_merged_and_split_syllables():
    # a merged syllable maps two target syllables onto one source syllable, in order
    idx = align_syllables(["was", "sind", "tisch", "stehen", "hn"], ["was", "sind", "tisch", "stehn"])
    assert idx.tolist()[:3] == [0, 1, 2] and set(idx[3:].tolist()) == {3}
    idx = align_syllables(["an", "binichjetzt", "im"], ["an", "bin", "ich", "jetzt", "im"])
    assert idx[0] == 0 and idx[-1] == 4 and 1 <= idx[1] <= 3
    assert np.all(np.diff(align_syllables(list("abxyzcd"), list("abcd"))) >= 0)


def test_model_scale_round_trip():
    v = np.array([[1.0, 2.0, 3.0, 0.3, -2.0], [np.nan, 0.0, 1.0, -0.5, 4.0]])
    back = from_model_scale(to_model_scale(v))
    assert np.allclose(back, v, equal_nan=True)
    assert to_model_scale(v)[0, 3] == pytest.approx(np.log1p(0.3))


def test_take_data_pairs_each_expressive_take_with_its_neutral(tfs):
    td = build_take_data(tfs)
    ref = neutral_reference(tfs)
    assert td.length.size == sum(u["style"] != "neutral" for u in tfs.utterances)
    assert td.styles == ("happy", "sad")
    for i in range(0, td.length.size, 7):
        u = tfs.utterances[td.utt[i]]
        assert td.neutral_utt[i] == ref[(u["actor"], u["sentence"])]
        n = td.length[i]
        assert td.M[i, n:].sum() == 0 and td.P[i, :n, :3] == pytest.approx(ramps(n))
    # the neutral input, on the model's scale, is what the data layout holds
    x = paired_input(tfs, int(td.utt[0]), ref)[0].x / td.scale
    n = td.length[0]
    assert np.allclose(np.nan_to_num(x), td.X[0, :n])


def test_buckets_cover_every_take_once(tfs):
    td = build_take_data(tfs)
    bks = buckets(td, n_buckets=3)
    taken = np.concatenate([b["take"] for b in bks])
    assert sorted(taken.tolist()) == list(range(td.length.size))
    for b in bks:
        assert b["Y"].shape[1] == td.length[b["take"]].max()
        assert np.array_equal(b["row"].sum(1), td.length[b["take"]])


def test_no_pairs_is_a_clear_error():
    from bayes_sfc.errors import InputError

    fs = take_featureset(n_sentences=2)
    keep = [k for k, u in enumerate(fs.utterances) if u["style"] != "neutral"]
    with pytest.raises(InputError, match="neutral take"):
        build_take_data(fs, utterances=keep)


def test_fit_recovers_style_offsets_and_gains(tfs, fitted):
    """Held-out sentences: the posterior mean follows the known take model, not a constant."""
    import jax

    from bayes_sfc.models.take_posterior import predict_take

    post, diag, train = fitted
    assert np.all(np.isfinite(diag["losses"]))
    ref = neutral_reference(tfs)
    errs, errs_shift = [], []
    for k, u in enumerate(tfs.utterances):
        if u["sentence"] not in ("s8", "s9") or u["style"] == "neutral":
            continue
        inp = paired_input(tfs, k, ref)[0]
        m = predict_take(post, inp, actor=u["actor"], style=u["style"], key=jax.random.PRNGKey(k), kind="mean")
        m = m.mean(0)
        off, gain, _, e_off = TRUTH[u["style"]]
        x = inp.x[:, :3]
        xbar = np.nanmean(x)
        expect = xbar + np.where(np.isfinite(x), x - xbar, 0.0) * (1 + gain) + off
        errs.append(np.sqrt(np.mean((m[:, :3] - expect) ** 2)))
        errs_shift.append(np.sqrt(np.mean((np.where(np.isfinite(x), x, xbar) + off - expect) ** 2)))
        assert m[:, 4].mean() - np.nanmean(inp.x[:, 4]) == pytest.approx(e_off, abs=0.6)
    # the gain on the neutral's own contour is learnt: better than neutral + the right shift
    assert np.mean(errs) < 0.6 * np.mean(errs_shift)
    assert np.mean(errs) < 0.8


def test_take_draws_spread_like_the_truth(tfs, fitted):
    """Predictive takes vary by about the known take sd; the mean draws much less."""
    import jax

    from bayes_sfc.models.take_posterior import predict_take

    post, _, _ = fitted
    ref = neutral_reference(tfs)
    k = next(k for k, u in enumerate(tfs.utterances) if u["sentence"] == "s9" and u["style"] == "happy")
    inp = paired_input(tfs, k, ref)[0]
    takes = predict_take(post, inp, actor="a", style="happy", key=jax.random.PRNGKey(1), kind="take")
    means = predict_take(post, inp, actor="a", style="happy", key=jax.random.PRNGKey(1), kind="mean")
    utt_sd = takes[:, :, :3].mean((1, 2)).std()
    assert 0.6 * TAKE_SD < utt_sd < 1.8 * TAKE_SD
    assert means[:, :, :3].mean((1, 2)).std() < 0.5 * utt_sd
    # the same key gives the same draws; a new speaker is predicted too
    again = predict_take(post, inp, actor="a", style="happy", key=jax.random.PRNGKey(1), kind="take")
    assert np.array_equal(takes, again)
    new = predict_take(post, inp, actor=None, style="happy", key=jax.random.PRNGKey(2), kind="take")
    assert np.all(np.isfinite(new))


def _s9_happy(tfs) -> int:
    return next(k for k, u in enumerate(tfs.utterances) if u["sentence"] == "s9" and u["style"] == "happy")


def _kinds_of_s9_happy(tfs, post, kinds, *, n_draws: int, seed: int) -> list:
    """Draws of each kind for the held-out take (s9, happy) of actor a, the same draws and key for every kind."""
    import jax

    from bayes_sfc.models.take_posterior import predict_take

    inp = paired_input(tfs, _s9_happy(tfs), neutral_reference(tfs))[0]
    kw = dict(actor="a", style="happy", key=jax.random.PRNGKey(seed), draw_indices=np.arange(n_draws) % post.num_draws)
    return [predict_take(post, inp, kind=kind, **kw) for kind in kinds]


@pytest.mark.parametrize("n_draws", [40, 300])           # the numpy path and the jitted one
def test_line_kind_adds_the_sentence_effect_and_nothing_else(tfs, fitted, n_draws):
    """``kind="line"`` (the expected take of a new line): for a known actor, the contour mean plus one
    sentence × style offset per feature group and draw (constant along the syllables), so its utterance
    means spread more than the mean's and less than whole takes'."""
    post, _, _ = fitted
    mean, line, take = _kinds_of_s9_happy(tfs, post, ("mean", "line", "take"), n_draws=n_draws, seed=3)
    idx = np.arange(n_draws) % post.num_draws
    d = line - mean
    for _, d0, Dg in post.layout.groups:            # one offset per group and draw, the same at every syllable
        np.testing.assert_allclose(d[:, :, d0:d0 + Dg], d[:, :1, d0:d0 + Dg].repeat(d.shape[1], 1), atol=1e-3)
    # its sd over draws is the model's sentence × style sd (tau row 5 = 0.5 · tau_raw, model units × scale)
    sd_beta = np.sqrt(np.mean((0.5 * np.asarray(post.draws["tau_raw"])[idx, 5, 0] * post.scale[0]) ** 2))
    assert np.std(d[:, 0, 0]) == pytest.approx(sd_beta, rel=0.45 if n_draws < 100 else 0.25)
    sd = [np.std(v[:, :, :3].mean((1, 2))) for v in (line, take)]
    assert sd[0] < sd[1]
    with pytest.raises(ValueError, match="kind must be one of mean, line, take"):
        _kinds_of_s9_happy(tfs, post, ("sentence",), n_draws=2, seed=3)


@pytest.mark.parametrize("n_draws", [40, 300])           # the numpy path and the jitted one
def test_take_without_offset_keeps_the_residual_and_drops_the_take_level_shift(tfs, fitted, n_draws):
    """``kind="take_no_offset"``: a new take at its line's level.  Its utterance means spread less than whole
    takes' (no take offset), its values about their utterance mean as much (the residual path is kept)."""
    post, _, _ = fitted
    line, take, level = _kinds_of_s9_happy(tfs, post, ("line", "take", "take_no_offset"), n_draws=n_draws, seed=5)
    spread = [np.std(v[:, :, :3].mean((1, 2))) for v in (level, take)]     # f0: the known take offset sd
    assert spread[0] < 0.7 * spread[1]
    e = 4                                               # energy: no range gain

    def inside(v):      # draw-to-draw spread of the values about their utterance mean
        r = v[:, :, e] - v[:, :, e].mean(0)
        return np.std(r - r.mean(1, keepdims=True))

    assert 0.8 < inside(level) / inside(take) < 1.25
    assert inside(line) < 0.5 * inside(level)


def test_prototype_ranks_of_the_take_model_on_known_truth(tfs, fitted):
    """``prototype_ranks_take``: the simulation's noise-free style deltas (TRUTH on the measured neutral values)
    of the held-out sentences ranked among the line draws: every value of every group ranked, in 0 … S, and
    not piled up at the extremes (the truth is what the model was fitted to recover)."""
    import jax

    from bayes_sfc.evaluation.sbc import prototype_ranks_take

    post, _, _ = fitted
    ref = neutral_reference(tfs)
    test = [k for k, u in enumerate(tfs.utterances) if u["sentence"] in ("s8", "s9") and u["style"] != "neutral"]
    takes = {}
    for k in test:
        u = tfs.utterances[k]
        j = ref[(u["actor"], u["sentence"])]
        sl = tfs.utterance_slice(j)
        x, Cn = np.where(tfs.arrays["f0_mask"][sl], tfs.arrays["f0"][sl], np.nan), tfs.arrays["C"][sl]
        off, gain, c_off, e_off = TRUTH[u["style"]]
        dev = np.where(np.isfinite(x), x - np.nanmean(x), 0.0)
        takes[u["id"]] = {"f0_delta_st_prototype": (dev * gain + off).tolist(),
                          "deltaC_prototype": (np.expm1(np.log1p(Cn) + c_off) - Cn).tolist(),
                          "energy_delta_db_prototype": np.full(len(Cn), e_off).tolist()}
    r = prototype_ranks_take(tfs, {"takes": takes}, post, test, key=jax.random.PRNGKey(5), num_draws=49)
    assert r["n_takes"] == len(test) and r["kind"] == "line"
    for g, n_out in (("melody", 3), ("rhythm", 1), ("energy", 1)):
        assert r[g]["n_values"] > 0.8 * n_out * sum(tfs.utterances[k]["n_syllables"] for k in test)
        assert sum(r[g]["all"]["counts"]) == r[g]["n_values"]
        assert r[g]["all"]["fraction_extreme"] < 0.5, (g, r[g]["all"])


def test_unknown_style_is_typed(fitted):
    from bayes_sfc.errors import UnknownStyleError

    with pytest.raises(UnknownStyleError, match="known styles"):
        fitted[0].check_style("furious")


def test_store_round_trip_and_dimension_check(tfs, fitted, tmp_path):
    from bayes_sfc.models.store import FittedModel, ModelStoreError, _load_take

    post, _, _ = fitted
    from bayes_sfc.models.store import _npz_bytes
    from bayes_sfc.io import sha256_file

    p = tmp_path / "take.npz"
    p.write_bytes(_npz_bytes({**{f"draw_{k}": v for k, v in post.draws.items()}, "scale": post.scale}))
    doc = {"config": post.config._asdict(), "actors": list(post.actors), "styles": list(post.styles),
           "sentences": list(post.sentences), "neutral_style": "neutral", "inference": {}}
    back = _load_take(p, sha256_file(p), doc)
    assert back.styles == post.styles and np.array_equal(back.draws["theta_melody"], post.draws["theta_melody"])
    with pytest.raises(ModelStoreError, match="expected"):
        _load_take(p, sha256_file(p), {**doc, "sentences": doc["sentences"] + ["extra"]})
    assert FittedModel.__dataclass_fields__["take"].default is None


def test_prior_predictive_simulation_has_the_data_shape(tfs):
    """SBC's simulator: a data set shaped like the real one (masks kept), reproducible by key."""
    import jax

    from bayes_sfc.evaluation.sbc_take import rank_uniformity, simulate_take_data

    td = build_take_data(tfs, utterances=[k for k, u in enumerate(tfs.utterances) if u["sentence"] in ("s0", "s1")])
    sim, truth = simulate_take_data(td, key=jax.random.PRNGKey(3))
    assert sim.Y.shape == td.Y.shape and np.array_equal(sim.M, td.M)
    assert np.all(sim.Y[~td.M] == 0) and np.all(np.isfinite(sim.Y)) and sim.Y[td.M].std() > 0
    again, _ = simulate_take_data(td, key=jax.random.PRNGKey(3))
    assert np.array_equal(again.Y, sim.Y)
    assert truth["contours"].ndim == 1 and len(truth["thetas"]) == 3
    u = rank_uniformity(np.arange(100) % 100, 99)
    assert u["n"] == 100 and u["p_value"] > 0.5
    assert rank_uniformity(np.zeros(100), 99)["p_value"] < 1e-6


def test_position_features_from_words_and_pauses():
    from bayes_sfc.corpus.model import Phone, Syllable, Utterance
    from bayes_sfc.features.positions import PAUSE_SCALE, model_positions, position_features

    def syl(t, word, pause=0.0):
        return Syllable(phones=(Phone("a", t, t + 0.1),), nucleus=0, word=word, pause_after=pause)

    sy = (syl(0.0, 0), syl(0.1, 0, 0.2), syl(0.4, 1), syl(0.5, 2), syl(0.6, 2))
    utt = Utterance(id="u", actor="a", style="neutral", sentence="s", take="1", audio=Path("u.wav"),
                    phones=tuple(p for s in sy for p in s.phones), syllables=sy)
    pos = position_features(utt)
    assert pos[:, 0].tolist() == [1, 0, 1, 1, 0] and pos[:, 1].tolist() == [0, 1, 1, 0, 1]
    assert (pos[:, 2] * PAUSE_SCALE).tolist() == [1, 0, 2, 1, 0]
    no_words = Utterance(id="v", actor="a", style="neutral", sentence="s", take="1", audio=Path("v.wav"),
                         phones=utt.phones, syllables=tuple(Syllable(s.phones, 0, None, s.pause_after) for s in sy))
    p2 = position_features(no_words)
    assert np.isnan(p2[:, :2]).all() and np.array_equal(p2[:, 2], pos[:, 2])
    assert np.all(model_positions(p2)[:, :2] == 0.5)


def test_variant_keys_depend_on_the_style():
    import jax  # noqa: F401

    from bayes_sfc.synthesis.variants import variant_key

    k = lambda *a: np.asarray(variant_key(*a)).tolist()  # noqa: E731
    assert k(0, 1, "anger") == k(0, 1, "anger") != k(0, 1, "sadness")
    assert k(0, 1, "anger") != k(0, 2, "anger") and k(0, 1) != k(0, 1, "anger")


def test_comparison_on_folds_scores_every_predictor_on_the_same_values(tfs):
    """compare_on_folds: anchors and take model on the same held-out takes; PPC and report tables build."""
    from bayes_sfc.evaluation.take_eval import compare_on_folds
    from bayes_sfc.reports.generators_take import comparison_markdown, ppc_markdown

    r = compare_on_folds(tfs, [["s8", "s9"]], steps=200, take_steps=300, num_draws=40, ramps_models=False)
    n_expr = sum(u["sentence"] in ("s8", "s9") and u["style"] != "neutral" for u in tfs.utterances)
    assert r["n_takes"] == n_expr
    mel = r["scores"]["melody"]
    # the simulated styles scale the neutral's own contour: the take model beats both anchors
    assert mel["rmse_take"] < mel["rmse_neutral_shift"] < mel["rmse_constant"]
    assert 0 <= mel["coverage50_take"] <= mel["coverage90_take"] <= 1
    ppc = r["ppc"]["take"]
    assert set(ppc) >= {"f0_mean", "f0_slope", "f0_jump_rms", "duration_s", "rate_syl_per_s", "diversity", "tails"}
    assert 0 <= ppc["tails"]["f0_mean"]["model_beyond"] <= 1 and ppc["tails"]["log_tempo"]["limit"] > 0
    assert ppc["duration_s"]["real"] > 0          # a take's spoken duration, not a timing
    assert 0 <= ppc["f0_mean"]["inside_90"] <= 1
    # the spread of the predictive beside the real error: both positive, their ratio theirs
    for s in ("f0_slope", "f0_mean", "duration_s"):
        v = ppc[s]
        assert v["predictive_sd"] > 0 and v["real_error_rms"] > 0
        assert v["sd_over_error"] == pytest.approx(v["predictive_sd"] / v["real_error_rms"])
    md = "\n".join(comparison_markdown(r, "simulated") + ppc_markdown(r))
    assert "take model" in md and "| melody |" in md and "| log_tempo |" in md


def _random_draw(td, data, config, key):
    """A draw of every site of the take model's collapsed likelihood (moderate values, correlated f0 points)."""
    import jax
    import jax.numpy as jnp

    from bayes_sfc.models.take import layout_of, n_units, tail_sites, tau_scales

    H, K = config.hidden, layout_of(config).n_sd
    shapes = {"W1": (3, td.P.shape[-1], H), "b1": (3, H), "c0": (5,), "g0": (5,), "V0": (5, n_units(config)),
              "tau_raw": (tau_scales(config).shape[0], 5),
              "ls_mu": (K,), "ls_tau_raw": (2, K), "ls_eta": (len(td.styles), K),
              "ls_eps": (len(td.actors), len(td.styles), K)}
    draw = {k: 0.3 * jax.random.normal(jax.random.fold_in(key, i), s) for i, (k, s) in enumerate(shapes.items())}
    draw["tau_raw"] = jnp.abs(draw["tau_raw"]) + 0.5
    draw["ls_tau_raw"] = jnp.abs(draw["ls_tau_raw"])
    draw["phi_raw"] = jnp.array([0.8, 0.3, 0.6])
    L3 = jnp.linalg.cholesky(jnp.array([[1.0, 0.8, 0.5], [0.8, 1.0, 0.8], [0.5, 0.8, 1.0]]))
    if config.corr_by_style:     # one factor per style, each another correlation
        L3 = jnp.stack([jnp.linalg.cholesky(jnp.array([[1.0, r, 0.5 * r], [r, 1.0, r], [0.5 * r, r, 1.0]]))
                        for r in np.linspace(0.2, 0.8, len(td.styles))])
    draw["L3"] = L3
    for i, site in enumerate(tail_sites(config)):
        draw[site] = jnp.exp(0.7 * jax.random.normal(jax.random.fold_in(key, 50 + i), (data[f"n_{site}"],)))
    return draw


@pytest.mark.parametrize(("student", "student_take", "position_slope", "corr_by_style", "take_slope"),
                         [((), (), False, True, True), (("rhythm", "melody"), ("melody", "energy"), False, True, True),
                          (("rhythm",), ("melody",), True, False, False)])
def test_closed_form_likelihood_equals_the_dense_cholesky(tfs, student, student_take, position_slope, corr_by_style,
                                                          take_slope):
    """The likelihood's closed-form Gram products (``models/take_gram.py``) give the dense Cholesky
    likelihood and gradient (with Student-t weights: per-syllable and per-take residual scales; with the style
    slope over position: one more output-layer column; with the f0 points' correlation per style or one for
    all; with the f0 slope per take or without), on takes with unvoiced and partly voiced syllables."""
    import jax

    from bayes_sfc.inference.take_fit import take_model_data
    from bayes_sfc.models.take import TakeConfig, dense_marginal_ll, derived, marginal_ll
    from bayes_sfc.models.take_posterior import model_sites

    td = build_take_data(take_featureset(n_sentences=3))
    M = td.M.copy()
    M[::3, 1, 0] = False                # partly voiced syllables (the fixture's f0 is voiced or not per syllable)
    M[1::3, 2, 2] = False
    td = td._replace(M=M)
    data = take_model_data(td, n_buckets=2)
    config = TakeConfig(hidden=3, student=student, student_take=student_take, position_slope=position_slope,
                        corr_by_style=corr_by_style, take_slope=take_slope)
    draw = _random_draw(td, data, config, jax.random.PRNGKey(4))
    assert set(draw) == set(model_sites(config))
    miss = np.concatenate([np.asarray(bk["miss_melody"]).ravel() for bk in data["buckets"]])
    gaps = sum(int((np.asarray(bk["row"]) & ~np.asarray(bk["M"][..., :3]).any(-1)).sum()) for bk in data["buckets"])
    assert (miss >= 0).sum() > 0 and gaps > 0          # partly voiced and unvoiced syllables are in the test

    def dense_ll(p):
        return dense_marginal_ll(p, data, config)

    def gram_ll(p):
        return marginal_ll(p, data, config)

    p = derived(draw, config)
    a, b = float(gram_ll(p)), float(dense_ll(p))
    assert abs(a - b) < 1e-4 * abs(b), (a, b)
    ga, gb = jax.grad(gram_ll)(p), jax.grad(dense_ll)(p)
    scale = max(float(np.abs(np.asarray(v)).max()) for v in gb.values())      # float32 sums of large terms
    for k in ga:
        assert np.allclose(np.asarray(ga[k]), np.asarray(gb[k]), rtol=2e-3, atol=1e-4 * scale), k


def _padded(n_buckets: int = 2):
    """A small data set and the same padded to the shape of a larger corpus it could be a fold of."""
    from bayes_sfc.inference.take_fit import take_model_data, take_shape

    td = build_take_data(take_featureset(n_sentences=3))
    corpus = take_shape(build_take_data(take_featureset(n_sentences=5, takes=3)))
    return td, take_model_data(td, n_buckets=n_buckets), take_model_data(td, n_buckets=n_buckets, pad_to=corpus), corpus


def test_padded_data_give_the_same_likelihood_and_gradient():
    """fit_take's padding to the corpus's shape (takes, syllables, sentences, Student-t weights) changes the
    shapes, not the collapsed likelihood: the same value and gradient, no gradient on the padded weights."""
    import jax
    import jax.numpy as jnp

    from bayes_sfc.models.take import TakeConfig, derived, marginal_ll

    td, data, padded, corpus = _padded()
    for bk in padded["buckets"]:
        assert bk["Y"].shape[0] == corpus["takes"] > td.length.size
    assert padded["n_sentences"] == 5 and data["n_sentences"] == 3
    config = TakeConfig(hidden=3, student=("rhythm", "melody"))
    draw = _random_draw(td, data, config, jax.random.PRNGKey(5))
    wide = dict(draw)
    for g in config.student:
        n, n_pad = data[f"n_tail_{g}"], padded[f"n_tail_{g}"]
        assert n_pad == corpus[f"observed_{g}"] > n == padded["unpadded"][f"observed_{g}"]
        wide[f"tail_{g}"] = jnp.concatenate([draw[f"tail_{g}"], jnp.full(n_pad - n, 0.3)])
    a = float(marginal_ll(derived(draw, config), data, config))
    b = float(marginal_ll(derived(wide, config), padded, config))
    assert abs(a - b) < 1e-5 * abs(a), (a, b)
    ga = jax.grad(lambda d: marginal_ll(derived(d, config), data, config))(draw)
    gb = jax.grad(lambda d: marginal_ll(derived(d, config), padded, config))(wide)
    for k in ga:
        v = np.asarray(gb[k])
        if k.startswith("tail_"):
            assert np.all(v[ga[k].shape[0]:] == 0), k
            v = v[:ga[k].shape[0]]
        assert np.allclose(np.asarray(ga[k]), v, rtol=2e-3, atol=1e-3), k


def test_contours_and_theta_of_padded_data_unpad_to_the_unpadded_ones():
    """θ's conditional mean and the contours it gives are those of the unpadded data once the padding is
    removed (the padded sentences' columns are independent of the rest in θ's conditional), and the fitted
    posterior's θ has the real sentences' columns only."""
    import jax
    import jax.numpy as jnp

    from bayes_sfc.inference.take_fit import _theta_and_contours, unpad_contours, unpad_sites, unpad_thetas
    from bayes_sfc.models.take import TakeConfig

    td, data, padded, _ = _padded()
    config = TakeConfig(hidden=3, student=("rhythm",))
    draw = _random_draw(td, data, config, jax.random.PRNGKey(6))
    n, n_pad = data["n_tail_rhythm"], padded["n_tail_rhythm"]
    wide = dict(draw, tail_rhythm=jnp.concatenate([draw["tail_rhythm"], jnp.full(n_pad - n, 2.0)]))
    two = lambda d: {k: jnp.stack([v, v]) for k, v in d.items()}                         # noqa: E731
    _, c = _theta_and_contours(two(draw), data, config, jax.random.PRNGKey(0))
    _, cp = _theta_and_contours(two(wide), padded, config, jax.random.PRNGKey(0))
    assert cp.shape[1] > c.shape[1]
    back = unpad_contours(cp, padded, config)
    assert back.shape == c.shape
    assert np.allclose(back, c, rtol=1e-4, atol=1e-4 * np.abs(c).max())
    assert np.array_equal(unpad_sites(two(wide), padded, config)["tail_rhythm"], np.asarray(two(draw)["tail_rhythm"]))
    # θ per output: 2 + H + 2A columns, then one per sentence; the padded sentences' columns go
    q, Dg = 2 + 3 + 2 * data["n_actors"], 3
    th = np.arange(2 * 4 * Dg * (q + 5)).reshape(2, 4, Dg, q + 5)
    (back,) = unpad_thetas([th.reshape(2, 4, -1)], padded, config)[:1]
    assert np.array_equal(back, th[..., :q + 3].reshape(2, 4, -1))


def test_fit_returns_theta_of_the_real_sentences(tfs, fitted):
    from bayes_sfc.models.take import n_theta

    post, diag, train = fitted
    td = build_take_data(tfs, utterances=train)
    for name, d0, Dg in post.layout.groups:
        q = n_theta(post.config, len(td.actors), len(td.sentences))
        assert post.draws[f"theta_{name}"].shape[1:] == (len(td.styles), Dg * q)


def test_sbc_refits_by_the_schedule_and_start_of_the_fit_it_checks():
    """The SBC refits by fit_take's SVI settings: its defaults are fit_take's step count and decaying step
    size, and the batched refit honours the schedule and the starting values it is given.  (Until stop 15
    the SBC refitted 600 steps at a constant 0.01 from other starting values: it checked another fit.)"""
    import inspect
    from functools import partial

    import jax
    import jax.numpy as jnp

    from bayes_sfc.evaluation.sbc_take import run_sbc
    from bayes_sfc.inference.svi import fit_svi_batched
    from bayes_sfc.inference.take_fit import (TAKE_GUIDE, TAKE_LR, TAKE_LR_END, TAKE_STEPS, fit_take, start_values,
                                              take_model_data)
    from bayes_sfc.models.take import TakeConfig, layout_of, take_model

    sbc, fit = inspect.signature(run_sbc).parameters, inspect.signature(fit_take).parameters
    defaults = [TAKE_GUIDE, TAKE_STEPS, TAKE_LR, TAKE_LR_END]
    assert [sbc[k].default for k in ("guide", "steps", "lr", "lr_end")] == defaults
    assert [fit[k].default for k in ("guide", "steps", "lr", "lr_end")] == defaults
    config = TakeConfig(hidden=3)
    data = take_model_data(build_take_data(take_featureset(n_sentences=3)))
    model = partial(take_model, config=config)
    ys = [b["Y"][None] for b in data["buckets"]]

    def make_kwargs(yy):
        return {"data": {**data, "buckets": [dict(bk, Y=y) for bk, y in zip(data["buckets"], yy)]}}

    def refit(**kw):
        return fit_svi_batched(model, make_kwargs, ys, keys=jnp.stack([jax.random.PRNGKey(3)]), num_draws=50,
                               **kw)[0]

    start = dict(start_values(config, data), ls_mu=jnp.full(layout_of(config).n_sd, 2.0))   # far from the prior median
    at_start = refit(steps=0, init_values=start)
    assert np.allclose(at_start["ls_mu"].mean(0), 2.0, atol=0.05)
    assert np.abs(refit(steps=0)["ls_mu"].mean(0) - 2.0).min() > 0.5
    decayed, constant = refit(steps=30, lr=0.03, lr_end=0.003), refit(steps=30, lr=0.03)
    assert not np.allclose(decayed["ls_mu"], constant["ls_mu"], atol=1e-3)


def test_sbc_ranks_every_quantity_of_every_refit(tmp_path, monkeypatch):
    """Batched SBC refits: ranks in 0 … num_draws for every quantity, and the report renders them."""
    import jax

    from bayes_sfc.evaluation.sbc_take import run_sbc
    from bayes_sfc.models.take import TakeConfig, layout_of, n_theta
    from bayes_sfc.reports.sbc import markdown, ranks_figure

    td = build_take_data(take_featureset(n_sentences=3))
    ck = tmp_path / "ck.npz"
    kw = dict(key=jax.random.PRNGKey(1), n_datasets=2, steps=40, num_draws=9, batch=1,
              config=TakeConfig(hidden=3), n_contour_values=10)
    res = run_sbc(td, checkpoint=ck, **kw)
    S = len(td.styles)
    # resumed from the checkpoint: no refit at all, the same ranks
    def no_fit(*a, **k):
        raise AssertionError("a finished data set was refitted")

    monkeypatch.setattr("bayes_sfc.evaluation.sbc_take.fit_svi_batched", no_fit)
    again = run_sbc(td, checkpoint=ck, **kw)
    assert again.pop("resumed") == 2 and res.pop("resumed") == 0 and again == res
    with np.load(ck) as z:
        assert z["ids"].tolist() == [0, 1] and z["contours"].shape == (2, 10)
    assert res["style_offset"]["n"] == 2 * S * 5 and res["style_gain"]["n"] == 2 * S * 5
    assert res["scales"]["n"] == 2 * layout_of(TakeConfig()).n_sd and res["contours"]["n"] == 2 * 10 and res["style_mean"]["n"] == 2 * S * 5
    for k in ("style_offset", "style_gain", "style_mean", "scales", "contours"):
        assert sum(res[k]["counts"]) == res[k]["n"] and 0.0 <= res[k]["p_value"] <= 1.0
    assert n_theta(TakeConfig(hidden=3), len(td.actors), len(td.sentences)) > 2
    ranks_figure(res, tmp_path / "new" / "r.png")          # the report folder need not exist yet
    md = markdown({"settings": {"n_datasets": 2, "steps": 40, "num_draws": 9}, "seed": 1, "shape": "a test set",
                   "n_takes": int(td.length.size), "sbc": res, "wall_s": 1.0})
    assert (tmp_path / "new" / "r.png").stat().st_size > 1000 and "| style-level offset" in md


def test_contour_cells_average_a_style_over_its_own_real_syllables():
    """contour_cells labels each contour entry with its (style, output); padding is −1; the SBC cell mean of a
    contour that is constant per (style, output) is that constant."""
    from bayes_sfc.evaluation.sbc_take import _cell_means
    from bayes_sfc.inference.take_fit import contour_cells, contour_rows, take_model_data

    td = build_take_data(take_featureset(n_sentences=3))
    data = take_model_data(td)
    cells, rows = contour_cells(data), contour_rows(data)
    assert np.array_equal(cells >= 0, rows)
    S, D = len(td.styles), 5
    assert set(np.unique(cells[rows])) == set(range(S * D))
    const = np.where(cells >= 0, 10.0 * (cells // D) + (cells % D), 123.0)      # padding must not count
    means = _cell_means(np.stack([const, 2 * const]), cells)
    expect = np.array([10.0 * s + d for s in range(S) for d in range(D)])
    assert np.allclose(means, np.stack([expect, 2 * expect]))


def test_contour_rows_mark_the_real_syllables():
    """SBC ranks contour values of real syllables only: a padded entry's contour is 0 in every draw (and in
    the truth), a tie that the first runs counted as rank 0 (stop 7: 1803 of 4000 ranks in the lowest bin)."""
    import jax

    from bayes_sfc.inference.take_fit import contour_rows, fit_take, take_model_data
    from bayes_sfc.models.take import TakeConfig

    td = build_take_data(take_featureset(n_sentences=3))
    rows = contour_rows(take_model_data(td))
    _, diag = fit_take(td, key=jax.random.PRNGKey(0), config=TakeConfig(hidden=3), steps=20, num_draws=6)
    c = diag["contours"]
    assert rows.shape == (c.shape[1],) and (~rows).any() and rows.any()
    assert np.all(c[:, ~rows] == 0) and np.all(np.std(c[:, rows], axis=0) > 0)


def test_centred_residual_sds_are_the_same_prior():
    """sd_centring="residuals" reparametrises the residual log-sds: the prior over the sds must not change."""
    import jax
    from numpyro.infer import Predictive

    from bayes_sfc.inference.take_fit import take_model_data
    from bayes_sfc.models.take import TakeConfig, derived, take_model

    td = build_take_data(take_featureset(n_sentences=3))
    data = take_model_data(td)
    logs = {}
    for c in ("none", "residuals"):
        cfg = TakeConfig(hidden=2, sd_centring=c)
        pr = Predictive(take_model, num_samples=3000)(jax.random.PRNGKey(5), data=data, config=cfg)
        sd = np.asarray(jax.vmap(lambda d: derived(d, cfg)["sd"])({k: v for k, v in pr.items() if k != "marginal"}))
        logs[c] = np.log(sd).reshape(sd.shape[0], -1, sd.shape[-1])     # (draws, cells, n_sd)
    a, b = logs["none"], logs["residuals"]
    for f in (lambda x: x.mean(0), lambda x: x.std(0)):         # per cell and sd: location and spread
        se = np.sqrt(2.0 / a.shape[0]) * a.std(0) * 4 + 0.02
        assert np.all(np.abs(f(a) - f(b)) < se)


def test_take_sd_spread_narrows_the_take_effect_sds_across_cells_and_leaves_the_residual_sds():
    """take_sd_spread scales the prior spread of the take effects' log-sds across (actor, style) cells only."""
    import jax
    from numpyro.infer import Predictive

    from bayes_sfc.inference.take_fit import take_model_data
    from bayes_sfc.models.take import TakeConfig, derived, take_model

    data = take_model_data(build_take_data(take_featureset(n_sentences=3)))
    spread = {}
    for v in (0.5, 0.1):
        cfg = TakeConfig(hidden=2, take_sd_spread=v)
        pr = Predictive(take_model, num_samples=1500)(jax.random.PRNGKey(2), data=data, config=cfg)
        sd = np.asarray(jax.vmap(lambda d: derived(d, cfg)["sd"])({k: x for k, x in pr.items() if k != "marginal"}))
        ls = np.log(sd).reshape(sd.shape[0], -1, sd.shape[-1])
        spread[v] = (ls - ls.mean(1, keepdims=True)).std((0, 1))      # (n_sd,) spread across cells within a draw
    assert np.all(spread[0.1][5:] < 0.3 * spread[0.5][5:])            # take offsets and range: 5× narrower
    assert np.allclose(spread[0.1][:5], spread[0.5][:5], rtol=0.1)     # residual sds: the same prior
    with pytest.raises(ValueError, match="take_sd_spread"):
        Predictive(take_model, num_samples=1)(jax.random.PRNGKey(0), data=data,
                                              config=TakeConfig(hidden=2, take_sd_spread=0.0))


def test_lognormal_scale_prior_has_the_halfnormal_median_and_no_mass_near_zero():
    """scale_prior="lognormal" keeps HalfNormal(1)'s median but bounds the sds away from 0 (issue 10 notes)."""
    import jax
    from numpyro.infer import Predictive

    from bayes_sfc.inference.take_fit import take_model_data
    from bayes_sfc.models.take import TakeConfig, take_model

    data = take_model_data(build_take_data(take_featureset(n_sentences=3)))
    q = {}
    for prior in ("halfnormal", "lognormal"):
        pr = Predictive(take_model, num_samples=2000, return_sites=["tau_raw", "ls_tau_raw"])(
            jax.random.PRNGKey(1), data=data, config=TakeConfig(hidden=2, scale_prior=prior))
        v = np.concatenate([np.asarray(pr["tau_raw"]).ravel(), np.asarray(pr["ls_tau_raw"]).ravel()])
        q[prior] = (np.median(v), np.mean(v < 0.1))
    assert abs(q["halfnormal"][0] - 0.674) < 0.03 and abs(q["lognormal"][0] - 0.674) < 0.03
    assert q["halfnormal"][1] > 0.05          # HalfNormal(1): 8 % of its mass below 0.1
    assert q["lognormal"][1] < 0.001          # LogNormal(log 0.674, 0.5): 7e-5
    with pytest.raises(ValueError, match="scale_prior"):
        Predictive(take_model, num_samples=1)(jax.random.PRNGKey(0), data=data,
                                              config=TakeConfig(hidden=2, scale_prior="flat"))


@pytest.mark.slow
@pytest.mark.parametrize("chains", ["vectorized", "threads"])
def test_nuts_runs_in_double_precision_and_returns_float32_draws(chains):
    """NUTS on the collapsed take model runs under jax.enable_x64 (float32 gradients are too inexact for
    its trajectories, issue 10 notes) and leaves the process in float32 afterwards; so do its chains run one
    per thread (``nuts_chains="threads"``: the SVI metric and starts, x64 in every thread)."""
    import jax
    import jax.numpy as jnp

    from bayes_sfc.inference.take_fit import fit_take
    from bayes_sfc.models.take import TakeConfig

    td = build_take_data(take_featureset(n_sentences=3))
    post, diag = fit_take(td, key=jax.random.PRNGKey(0), method="nuts", config=TakeConfig(hidden=2), steps=200,
                          num_warmup=30, num_samples=20, num_chains=2, max_tree_depth=4, nuts_hidden="svi",
                          nuts_target_accept=0.75, nuts_chains=chains)
    assert diag["precision"] == "float64" and diag["hidden"] == "svi" and diag["settings"]["chain_method"] == chains
    assert diag["settings"]["target_accept"] == 0.75
    # NUTS's variance over the SVI metric's, per sampled site (the hidden layer is held, so not among them)
    vr = diag["variance_ratio"]
    assert "W1" not in vr and {"c0", "ls_mu", "phi_raw", "L3"} <= set(vr) and vr["L3"]["n"] == 3 * len(td.styles)
    assert all(0 < r["min"] <= r["median"] <= r["max"] < np.inf for r in vr.values())
    assert all(v.dtype == np.float32 and np.all(np.isfinite(v)) for v in post.draws.values())
    assert post.draws["c0"].shape[0] == 40
    assert jnp.zeros(1).dtype == jnp.float32                # the x64 switch did not leak out
    with pytest.raises(ValueError, match="nuts_precision"):
        fit_take(td, key=jax.random.PRNGKey(0), method="nuts", nuts_precision="half")
    with pytest.raises(ValueError, match="nuts_target_accept"):
        fit_take(td, key=jax.random.PRNGKey(0), method="nuts", nuts_target_accept=1.0)


def test_an_svi_take_fit_can_check_its_guide_by_psis():
    """fit_take(svi_log_ratios=n): PSIS's Pareto k̂ and weights' ESS of n guide draws in diag["psis"]; the fit's
    draws are those of the fit without the check."""
    import jax

    from bayes_sfc.inference.take_fit import fit_take
    from bayes_sfc.models.take import TakeConfig

    td = build_take_data(take_featureset(n_sentences=3))
    kw = dict(key=jax.random.PRNGKey(0), config=TakeConfig(hidden=2), steps=100, num_draws=20)
    plain, d0 = fit_take(td, **kw)
    checked, d1 = fit_take(td, svi_log_ratios=100, **kw)
    assert "psis" not in d0 and d1["psis"]["n"] == 100 and 1.0 <= d1["psis"]["ess"] <= 100.0
    assert np.isfinite(d1["psis"]["k_hat"])
    np.testing.assert_array_equal(plain.draws["c0"], checked.draws["c0"])


def test_a_fixed_mass_matrix_stays_the_metric_through_warm_up():
    """nuts_mass="svi_fixed" hands NUTS the SVI covariance with adapt_mass_matrix=False: warm-up adapts the
    step size only (a dense matrix re-estimated from a 25-draw window sent EmoDB's trees to the maximum)."""
    import jax
    import numpyro
    import numpyro.distributions as dist

    from bayes_sfc.inference.nuts import fit_nuts
    from bayes_sfc.inference.take_fit import fit_take

    def model():
        numpyro.sample("x", dist.Normal(0.0, jax.numpy.array([1.0, 10.0])).to_event(1))

    imm = np.array([[2.0, 0.3], [0.3, 50.0]])
    kw = dict(key=jax.random.PRNGKey(0), num_warmup=120, num_samples=10, num_chains=1, dense_mass=True,
              inverse_mass_matrix=imm)
    kept = fit_nuts(model, {}, adapt_mass_matrix=False, **kw)
    moved = fit_nuts(model, {}, **kw)
    got = lambda r: np.asarray(next(iter(r.mcmc.last_state.adapt_state.inverse_mass_matrix.values())))  # noqa: E731
    np.testing.assert_allclose(got(kept), imm, rtol=1e-6)
    assert not np.allclose(got(moved), imm) and kept.settings["mass_adapted"] is False
    td = build_take_data(take_featureset(n_sentences=3))
    with pytest.raises(ValueError, match="needs an SVI fit"):
        fit_take(td, key=jax.random.PRNGKey(0), method="nuts", nuts_init="prior", nuts_mass="svi_fixed",
                 nuts_hidden="sample")


def test_fit_nuts_binds_the_model_arguments_and_gives_numpyros_own_draws():
    """fit_nuts hands NUTS the model with its arguments bound (numpyro traced them as arguments of its sampling
    loop when they were passed to run: EmoDB's take model 774 → 728 s, issue 10 notes); the draws are those of
    numpyro's MCMC run with the arguments passed, and the data do reach the model."""
    import jax
    import numpyro
    import numpyro.distributions as dist
    from numpyro.infer import MCMC, NUTS, init_to_sample

    from bayes_sfc.inference.nuts import fit_nuts

    def model(y):
        mu = numpyro.sample("mu", dist.Normal(0.0, 10.0))
        numpyro.sample("y", dist.Normal(mu, 1.0), obs=y)

    y = np.random.default_rng(0).normal(3.0, 1.0, size=40)
    got = fit_nuts(model, {"y": y}, key=jax.random.PRNGKey(1), num_warmup=60, num_samples=30, num_chains=1)
    ref = MCMC(NUTS(model, max_tree_depth=8, target_accept_prob=0.9, init_strategy=init_to_sample),
               num_warmup=60, num_samples=30, num_chains=1, progress_bar=False)
    ref.run(jax.random.PRNGKey(1), y=y)
    np.testing.assert_allclose(got.draws["mu"], np.asarray(ref.get_samples()["mu"]), rtol=1e-5)
    assert abs(float(np.mean(got.draws["mu"])) - float(np.mean(y))) < 0.6   # the posterior saw the data


def test_the_nuts_metric_is_the_covariance_given_the_held_sites():
    """unconstrained_covariance(given=...) is the Gaussian conditional covariance of the draws in NUTS's
    unconstrained space (a positive site through its log), the Schur complement S_xx − S_xg S_gg⁻¹ S_gx:
    the metric of NUTS when the hidden layer is held at a value (trees 95 → 38 leapfrog steps on EmoDB with
    20 × more draws, issue 10 notes)."""
    import jax
    import numpyro
    import numpyro.distributions as dist

    from bayes_sfc.inference.nuts import unconstrained_covariance

    def model():
        numpyro.sample("x", dist.Normal(0.0, 1.0))
        numpyro.sample("s", dist.HalfNormal(1.0))
        numpyro.sample("g", dist.Normal(0.0, 1.0).expand([2]).to_event(1))

    Sigma = np.array([[1.0, 0.3, 0.8, 0.1], [0.3, 0.5, -0.2, 0.3], [0.8, -0.2, 2.0, 0.4], [0.1, 0.3, 0.4, 1.0]])
    u = np.random.default_rng(0).multivariate_normal(np.zeros(4), Sigma, size=20000)
    draws, given = {"x": u[:, 0], "s": np.exp(u[:, 1])}, {"g": u[:, 2:]}
    got = unconstrained_covariance(model, {}, draws, key=jax.random.PRNGKey(0), shrink=0.0, given=given)
    S = np.cov(u, rowvar=False)                 # sorted site order: s, x (then g)
    S = S[np.ix_([1, 0, 2, 3], [1, 0, 2, 3])]
    want = S[:2, :2] - S[:2, 2:] @ np.linalg.solve(S[2:, 2:], S[2:, :2])
    np.testing.assert_allclose(got, want, atol=1e-5)
    exact = Sigma[:2, :2] - Sigma[:2, 2:] @ np.linalg.solve(Sigma[2:, 2:], Sigma[2:, :2])
    np.testing.assert_allclose(got, exact[np.ix_([1, 0], [1, 0])], atol=0.03)
    marginal = unconstrained_covariance(model, {}, draws, key=jax.random.PRNGKey(0), shrink=0.0)
    assert marginal[1, 1] > got[1, 1] + 0.2     # x's variance without holding g: 1.0 against 0.68


def test_contour_draws_carry_theta_spread_beyond_the_conditional_means(tfs, fitted):
    """SBC ranks a true contour X θ among posterior draws of X θ (of="draw"); the conditional means
    (of="mean", what convergence is judged on) agree with them on average but are narrower."""
    import jax

    from bayes_sfc.inference.take_fit import _theta_and_contours, take_model_data
    from bayes_sfc.models.take_posterior import SITES

    post, _, train = fitted
    data = take_model_data(build_take_data(tfs, utterances=train))
    draws = {k: post.draws[k] for k in SITES}
    _, mean = _theta_and_contours(draws, data, post.config, jax.random.PRNGKey(3), of="mean")
    _, draw = _theta_and_contours(draws, data, post.config, jax.random.PRNGKey(3), of="draw")
    assert mean.shape == draw.shape
    ok = draw.std(0) > 1e-6                                   # padded syllables are 0 in every draw
    sd_m, sd_d = mean[:, ok].std(0), draw[:, ok].std(0)
    assert np.median(sd_d / np.maximum(sd_m, 1e-9)) > 1.2
    assert np.median(np.abs(mean[:, ok].mean(0) - draw[:, ok].mean(0)) / sd_d) < 0.5
    with pytest.raises(ValueError, match="of must be"):
        _theta_and_contours(draws, data, post.config, jax.random.PRNGKey(3), of="both")
    # the conditional means use no randomness (contour_draws passes a fixed key for that reason); the draws do
    _, mean9 = _theta_and_contours(draws, data, post.config, jax.random.PRNGKey(9), of="mean")
    _, draw9 = _theta_and_contours(draws, data, post.config, jax.random.PRNGKey(9), of="draw")
    np.testing.assert_array_equal(mean9, mean)
    assert not np.array_equal(draw9, draw)


def test_predictive_draws_cover_the_training_values_and_are_wider_than_the_contours(tfs, fitted):
    """A posterior predictive take adds take effects and a residual path to the contour mean: its 90 %
    intervals hold about 90 % of the real training values, where the contour means' intervals hold far fewer."""
    import jax

    from bayes_sfc.inference.take_fit import contour_draws, contour_rows, predictive_draws, take_model_data

    post, _, train = fitted
    td = build_take_data(tfs, utterances=train)
    values, y, m = predictive_draws(post, td, key=jax.random.PRNGKey(1))
    assert values.shape == (post.num_draws, y.size) and m.dtype == bool and 0 < m.sum() < m.size
    lo, hi = np.quantile(values[:, m], [0.05, 0.95], axis=0)
    cover = float(np.mean((y[m] >= lo) & (y[m] <= hi)))
    assert 0.82 <= cover <= 0.97, cover
    # the contour means' intervals (no take effects, no residual) are much narrower
    c = contour_draws(post, td)
    rows = contour_rows(take_model_data(td))
    assert np.median(values[:, m].std(0)) > 2 * np.median(c[:, rows].std(0))
    again, _, _ = predictive_draws(post, td, key=jax.random.PRNGKey(1))
    np.testing.assert_array_equal(again, values)
    other, _, _ = predictive_draws(post, td, key=jax.random.PRNGKey(2))
    assert not np.array_equal(other, values)


@pytest.mark.parametrize("n_draws", [3, 257])          # the numpy path and the jitted one (over NUMPY_MAX_DRAWS)
@pytest.mark.parametrize("actor", ["a", None])          # a known actor, a new speaker
def test_a_line_key_shares_the_line_level_effects_across_draw_keys(tfs, fitted, n_draws, actor):
    """With ``line_key`` the sentence × style effect (and a new speaker's deviations) come from the line:
    a take at intensity 1 minus the same take at intensity 0 (same keys: the same take effects and residual)
    is X θ + the line effects, so it no longer depends on the draw key; without it, it does."""
    import jax

    from bayes_sfc.models.take_posterior import predict_take

    post, _, _ = fitted
    k = next(k for k, u in enumerate(tfs.utterances) if u["style"] == "happy" and u["sentence"] == "s8")
    inp, _ = paired_input(tfs, k, neutral_reference(tfs))
    idx = [0] * n_draws

    def effect(key, line):
        a = predict_take(post, inp, actor=actor, style="happy", key=key, kind="take", draw_indices=idx,
                         line_key=line)
        b = predict_take(post, inp, actor=actor, style="happy", key=key, kind="take", draw_indices=idx,
                         line_key=line, intensity=0.0)
        return a - b

    line = jax.random.PRNGKey(77)
    e1, e2 = effect(jax.random.PRNGKey(1), line), effect(jax.random.PRNGKey(2), line)
    np.testing.assert_allclose(e1, e2, atol=1e-4)
    np.testing.assert_allclose(e1[0], e1[-1], atol=1e-4)             # every draw (the same index) shares them
    f1, f2 = effect(jax.random.PRNGKey(1), None), effect(jax.random.PRNGKey(2), None)
    assert np.max(np.abs(f1 - f2)) > 1e-2
    # the take effects and the residual still differ from draw to draw
    t = predict_take(post, inp, actor=actor, style="happy", key=jax.random.PRNGKey(1), kind="take",
                     draw_indices=idx, line_key=line)
    assert np.max(np.abs(t[0] - t[1])) > 1e-2


@pytest.mark.parametrize("r_true", [0.3, 1.0])
def test_the_take_share_is_recovered_from_repeated_takes(tfs, fitted, r_true):
    """Second takes made from the first plus a contrast drawn from r · B (B: one draw's take covariance):
    the exact conditional draws of the take share r centre on r, per feature group."""
    import jax

    from bayes_sfc.inference.take_fit import take_share_draws
    from bayes_sfc.models.take import GROUPS, _group_parts, derived, residual_sd_factor
    from bayes_sfc.models.take_posterior import SITES
    from bayes_sfc.models.take_repeats import repeat_contrasts

    post, _, train = fitted
    td = build_take_data(tfs, utterances=train)
    cb = repeat_contrasts(td)
    assert cb is not None and cb["n_lines"] == len(cb["take"]) == 8 * 2 * 2     # 8 sentences, 2 actors, 2 styles
    draw = {k: np.asarray(post.draws[k][0], float) for k in SITES}
    p = derived(draw, post.config, xp=np)
    A, J = len(td.actors), len(td.sentences)
    rng = np.random.default_rng(4)
    Y = td.Y.copy()
    first = {int(t): i for i, t in enumerate(cb["take"])}
    # a Student-t group's take covariance, without the fit's weights: the t residual's variance (take_fit)
    f = residual_sd_factor(post.config)
    cbt = dict(cb, tail_sw=np.stack([np.full(cb["row"].shape, f[d0]) for _, d0, _ in GROUPS], axis=-1))
    for g, (name, d0, Dg) in enumerate(GROUPS):
        _, _, mf, B, _, _ = _group_parts(g, p, cbt, post.config, A, J, xp=np)
        c = np.sqrt(r_true) * np.einsum("unm,um->un", np.linalg.cholesky(B), rng.standard_normal(mf.shape))
        U, N = cb["Y"].shape[:2]
        c = c.reshape(U, N, Dg)
        for t, i in first.items():          # pairs: y2 = y1 + √2 c
            u1 = np.flatnonzero((td.actor == cb["actor"][i]) & (td.sentence == cb["sentence"][i])
                                & (td.style == cb["style"][i]))[0]
            Y[t, :N, d0:d0 + Dg] = Y[u1, :N, d0:d0 + Dg] + np.sqrt(2.0) * c[i]
    draws = {k: np.repeat(np.asarray(post.draws[k][:1]), 200, axis=0) for k in SITES}
    r = take_share_draws(draws, td._replace(Y=Y), post.config, key=jax.random.PRNGKey(0))
    assert r.shape == (200, 3) and np.all((r > 0) & (r <= 1))
    med = np.median(r, axis=0)
    if r_true < 1:
        np.testing.assert_allclose(med, r_true, atol=0.08)
        lo, hi = np.quantile(r, [0.005, 0.995], axis=0)
        assert np.all((lo < r_true) & (r_true < hi))
    else:
        assert np.all(med > 0.85)
    # the same key, the same draws
    np.testing.assert_array_equal(r, take_share_draws(draws, td._replace(Y=Y), post.config, key=jax.random.PRNGKey(0)))


def test_a_fit_with_repeated_takes_stores_its_take_shares(fitted):
    """The simulated takes repeat independently (no line-level part): the shares sit well above a half (true 1).

    Measured on this fixture (medians, melody / rhythm / energy): Gaussian melody residual 0.77 / 0.90 / 0.84;
    with melody's per-take residual scale (the default, which the simulation does not have) 0.63–0.72 for
    melody: each take's weight follows its own residuals, and the shares move within the fit's noise."""
    post, diag, _ = fitted
    assert post.draws["take_share"].shape == (post.num_draws, 3)
    assert np.all(np.median(post.draws["take_share"], axis=0) > 0.55), diag["take_share_median"]


def test_the_likelihood_free_model_has_the_same_sites_and_start_values_fit_them():
    """fit_take sets its SVI guide up on ``take_model(likelihood=False)``: the same latent sites, no likelihood;
    ``start_values`` gives some of them (their prior medians) with the sites' own shapes."""
    import jax
    from numpyro.handlers import seed, trace

    from bayes_sfc.inference.take_fit import start_values, take_model_data
    from bayes_sfc.models.take import TakeConfig, take_model

    data = take_model_data(build_take_data(take_featureset(n_sentences=3)))
    cfg = TakeConfig(hidden=2)
    full = trace(seed(take_model, jax.random.PRNGKey(0))).get_trace(data=data, config=cfg)
    prior = trace(seed(take_model, jax.random.PRNGKey(0))).get_trace(data=data, config=cfg, likelihood=False)
    latent = {k: v["value"].shape for k, v in full.items() if v["type"] == "sample" and not v["is_observed"]}
    assert "marginal" in full and "marginal" not in prior
    assert latent == {k: v["value"].shape for k, v in prior.items() if v["type"] == "sample"}
    start = start_values(cfg, data)
    # the default's t rhythm has syllable weights, its melody take weights
    assert set(start) == {"phi_raw", "L3", "tail_rhythm", "tail_take_melody"}
    assert start["tail_take_melody"].shape == (data["n_tail_take_melody"],)
    for k, v in start.items():
        assert v.shape == latent[k]
        assert np.isfinite(float(full[k]["fn"].log_prob(v).sum()))
    assert float(start["tail_rhythm"][0]) == pytest.approx(0.934, abs=1e-3)      # median of Gamma(5, 5)
    assert set(start_values(TakeConfig(student=(), student_take=()), data)) == {"phi_raw", "L3"}


def test_utterance_f0_slope_is_the_nuclei_slope_over_relative_position():
    """utterance_stats' f0_slope: 6 st over the utterance for nuclei rising by 6 st from the first to the last
    position of the ramp, unvoiced nuclei left out, NaN with fewer than two voiced nuclei."""
    from bayes_sfc.evaluation.take_eval import utterance_stats

    n = 7
    r = (np.arange(n) + 0.5) / n
    v = np.zeros((n, 5))
    v[:, :3] = (6.0 * r)[:, None] + np.array([-0.5, 0.0, 0.5])
    v[2, :3] = np.nan
    st = utterance_stats(v, np.full(n, 0.2))
    assert st["f0_slope"] == pytest.approx(6.0)
    v[1:, :3] = np.nan
    assert np.isnan(utterance_stats(v, np.full(n, 0.2))["f0_slope"])
