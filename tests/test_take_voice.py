"""The voice-quality take model (issue 11 item 3): the take model's layout for voice quality, fitted on a
simulated feature set whose voice quality follows known style shifts; its storage; and WORLD controls."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from test_take_model import take_featureset  # noqa: E402

from bayes_sfc.errors import InputError  # noqa: E402
from bayes_sfc.features.featureset import FeatureSet  # noqa: E402
from bayes_sfc.features.voice_quality import ENVELOPE_NAMES, VQ_NAMES  # noqa: E402
from bayes_sfc.models.take import ACOUSTIC, VOICE, TakeConfig, layout_of  # noqa: E402
from bayes_sfc.models.take_data import (build_take_data, has_voice_quality, neutral_reference,  # noqa: E402
                                        paired_input, voice_values)

#: known style shifts of the simulation: style -> (alpha ratio dB, HNR dB, formant mean st, envelope
#: coefficients 1-4 dB, slope 0-500 Hz dB/kHz)
VQ_TRUTH = {"happy": (-6.0, 2.0, 1.5, -1.0, 0.5, 0.3, -0.4, 20.0), "sad": (3.0, -1.5, -0.5, 1.0, -0.5, 0.0, 0.6, -15.0)}
VQ_NOISE = (1.0, 1.0, 0.3, 0.5, 0.5, 0.5, 0.5, 5.0)


def _with_voice_quality(fs: FeatureSet, *, seed: int = 1) -> FeatureSet:
    """``fs`` plus per-nucleus voice quality: a neutral value per (actor, sentence, syllable), shifted by the
    style's known offsets (alpha ratio, HNR, formants), with noise; 5 % of nuclei masked."""
    rng = np.random.default_rng(seed)
    n_rows = fs.arrays["utt"].size
    vq = np.full((n_rows, len(VQ_NAMES)), np.nan)
    base = {}
    ix = {n: i for i, n in enumerate(VQ_NAMES)}
    for k, u in enumerate(fs.utterances):
        sl = fs.utterance_slice(k)
        n = u["n_syllables"]
        key = (u["actor"], u["sentence"])
        if key not in base:
            base[key] = (12.0 + 3.0 * rng.standard_normal(n), 10.0 + 2.0 * rng.standard_normal(n),
                         -3.0 + 1.0 * rng.standard_normal(n), 2.0 * rng.standard_normal((n, 4)),
                         20.0 + 8.0 * rng.standard_normal(n))
        a0, h0, f0, e0, s0 = base[key]
        da, dh, dfm, *de, ds = VQ_TRUTH.get(u["style"], (0.0,) * 8)
        rows = np.full((n, len(VQ_NAMES)), np.nan)
        rows[:, ix["alpha_ratio_db"]] = a0 + da + VQ_NOISE[0] * rng.standard_normal(n)
        rows[:, ix["hnr_db"]] = h0 + dh + VQ_NOISE[1] * rng.standard_normal(n)
        # formant mean in st re 1 kHz -> F1 = F2 = 1 kHz · 2^(st / 12) (voice_values reads their geometric mean)
        f = 1000.0 * 2.0 ** ((f0 + dfm + VQ_NOISE[2] * rng.standard_normal(n)) / 12.0)
        rows[:, ix["f1_hz"]] = f
        rows[:, ix["f2_hz"]] = f
        rows[:, 9:] = e0 + np.asarray(de) + np.asarray(VQ_NOISE[3:7]) * rng.standard_normal((n, 4))
        rows[:, ix["slope_0_500"]] = s0 + ds + VQ_NOISE[7] * rng.standard_normal(n)
        rows[rng.random(n) < 0.05] = np.nan
        vq[sl] = rows
    arrays = dict(fs.arrays, vq=vq, vq_mask=np.isfinite(vq))
    return FeatureSet(arrays=arrays, utterances=fs.utterances, meta=fs.meta)


@pytest.fixture(scope="module")
def vfs():
    return _with_voice_quality(take_featureset())


@pytest.fixture(scope="module")
def vfitted(vfs):
    import jax

    from bayes_sfc.inference.fit import voice_config
    from bayes_sfc.inference.take_fit import fit_take

    train = [k for k, u in enumerate(vfs.utterances) if u["sentence"] not in ("s8", "s9")]
    td = build_take_data(vfs, utterances=train, layout=VOICE)
    post, diag = fit_take(td, key=jax.random.PRNGKey(0), config=voice_config(None), steps=800, num_draws=100)
    return post, diag, td


def test_voice_values_are_alpha_hnr_and_the_formants_geometric_mean_in_semitones():
    vq = np.full((2, len(VQ_NAMES)), np.nan)
    vq[0, [0, 5, 6, 7]] = [10.0, 12.0, 500.0, 2000.0]        # √(500 · 2000) = 1 kHz: 0 st
    vq[1, [0, 5, 6, 7]] = [-3.0, 4.0, 1000.0, 4000.0]        # 2 kHz: 12 st
    vq[0, 9:] = [1.0, -2.0, 0.5, 0.25]                        # the envelope coefficients pass through
    vq[0, 2] = 30.0                                           # and so does the slope 0-500 Hz
    v = voice_values(vq, np.isfinite(vq))
    assert v[0].tolist() == pytest.approx([10.0, 12.0, 0.0, 1.0, -2.0, 0.5, 0.25, 30.0])
    assert v[1, :3].tolist() == pytest.approx([-3.0, 4.0, 12.0]) and np.isnan(v[1, 3:]).all()
    vq[1, 6] = np.nan                                         # a missing formant masks the formant output only
    v = voice_values(vq, np.isfinite(vq))
    assert np.isnan(v[1, 2]) and v[1, 0] == -3.0


def test_the_voice_layout_and_a_feature_set_without_voice_quality():
    assert layout_of(TakeConfig(take_slope=False)) == ACOUSTIC and layout_of(TakeConfig(layout="voice")) == VOICE
    assert layout_of(TakeConfig(layout="voice", take_slope=True)) == VOICE       # the take slope is acoustic only
    assert VOICE.n_sd == 14 and VOICE.correlated and ACOUSTIC.n_sd == 9 and ACOUSTIC.correlated
    assert VOICE.outputs[3:7] == ENVELOPE_NAMES and VOICE.groups[3:5] == (("envelope", 3, 3), ("envelope_c4", 6, 1))
    assert VOICE.outputs[7] == "slope_0_500" and VOICE.groups[-1] == ("low_slope", 7, 1)
    assert VOICE.n_sd == VOICE.n_out + len(VOICE.groups) and len(VOICE.sd_prior) == VOICE.n_sd
    with pytest.raises(ValueError, match="layout"):
        layout_of(TakeConfig(layout="spectrum"))
    fs = take_featureset(n_sentences=3)
    assert not has_voice_quality(fs)
    with pytest.raises(InputError, match="--voice-quality"):
        build_take_data(fs, layout=VOICE)


def test_voice_data_read_voice_quality_and_the_acoustic_hidden_inputs(vfs):
    td = build_take_data(vfs, layout=VOICE)
    ta = build_take_data(vfs)
    assert td.Y.shape[-1] == 8 and td.layout == VOICE and ta.layout == ACOUSTIC
    # the hidden layer reads the same inputs in both layouts (ramps, positions, the neutral's acoustic values)
    assert np.array_equal(td.P, ta.P)
    assert td.scale.shape == (8,) and np.all(td.scale > 0)


def test_the_layout_must_match_the_data(vfs):
    import jax

    from bayes_sfc.inference.take_fit import fit_take

    td = build_take_data(vfs, layout=VOICE)
    with pytest.raises(ValueError, match="does not match"):
        fit_take(td, key=jax.random.PRNGKey(0), config=TakeConfig(), steps=2)


def test_voice_model_recovers_the_style_shifts_on_held_out_sentences(vfs, vfitted):
    """The posterior mean of held-out takes follows the known shift from the neutral take's own voice quality,
    per output, far closer than a constant per style would."""
    import jax

    from bayes_sfc.models.take_posterior import predict_take

    post, diag, _ = vfitted
    assert np.all(np.isfinite(diag["losses"])) and "L3" in post.draws      # the envelope group's correlation
    ref = neutral_reference(vfs)
    err = {s: [] for s in VQ_TRUTH}
    for k, u in enumerate(vfs.utterances):
        if u["sentence"] not in ("s8", "s9") or u["style"] == "neutral":
            continue
        inp = paired_input(vfs, k, ref, VOICE)[0]
        m = predict_take(post, inp, actor=u["actor"], style=u["style"], key=jax.random.PRNGKey(k), kind="mean").mean(0)
        shift = np.nanmean(m - inp.x, axis=0)
        err[u["style"]].append(shift - np.array(VQ_TRUTH[u["style"]]))
    for s, e in err.items():
        e = np.abs(np.mean(e, axis=0))
        assert e[0] < 1.0 and e[1] < 1.0 and e[2] < 0.4 and np.all(e[3:7] < 0.5) and e[7] < 3.0, (s, e)


def test_voice_takes_spread_and_a_new_speaker(vfs, vfitted):
    """Whole new takes vary take to take (their sd per syllable near the simulated noise), and a new speaker
    gets the style-level prediction."""
    import jax

    from bayes_sfc.models.take_posterior import predict_take

    post, _, _ = vfitted
    ref = neutral_reference(vfs)
    k = next(k for k, u in enumerate(vfs.utterances) if u["sentence"] == "s9" and u["style"] == "sad")
    inp = paired_input(vfs, k, ref, VOICE)[0]
    takes = predict_take(post, inp, actor="a", style="sad", key=jax.random.PRNGKey(3), kind="take")
    sd = np.nanstd(takes, axis=0).mean(axis=0)
    assert 0.5 * VQ_NOISE[0] < sd[0] < 3.0 * VQ_NOISE[0]
    new = predict_take(post, inp, actor=None, style="sad", key=jax.random.PRNGKey(3), kind="mean").mean(0)
    assert np.nanmean(new[:, 0] - inp.x[:, 0]) == pytest.approx(VQ_TRUTH["sad"][0], abs=1.5)


def test_voice_model_store_round_trip(vfitted, tmp_path):
    from bayes_sfc.io import sha256_file
    from bayes_sfc.models.store import ModelStoreError, _load_take, _npz_bytes

    post, _, _ = vfitted
    p = tmp_path / "take_voice.npz"
    p.write_bytes(_npz_bytes({**{f"draw_{k}": v for k, v in post.draws.items()}, "scale": post.scale}))
    doc = {"config": post.config._asdict(), "actors": list(post.actors), "styles": list(post.styles),
           "sentences": list(post.sentences), "neutral_style": "neutral", "inference": {}}
    back = _load_take(p, sha256_file(p), doc)
    assert back.config.layout == "voice" and np.array_equal(back.draws["theta_alpha_ratio"],
                                                            post.draws["theta_alpha_ratio"])
    with pytest.raises(ModelStoreError, match="missing or malformed"):
        _load_take(p, sha256_file(p), {**doc, "config": {**doc["config"], "layout": "acoustic"}})
    for n_old in (6, 7):        # older versions' outputs: no slope 0-500 Hz; no fourth envelope coefficient
        old = tmp_path / f"old{n_old}_take_voice.npz"
        old.write_bytes(_npz_bytes({**{f"draw_{k}": v for k, v in post.draws.items()}, "scale": post.scale[:n_old]}))
        with pytest.raises(ModelStoreError,
                           match=rf"has {n_old} outputs, this version.s has 8 .*older version; fit the model again"):
            _load_take(old, sha256_file(old), doc)


def test_voice_contours_of_variants_drive_world(vfs, vfitted):
    """A variant's voice contour comes from the voice model; its WORLD controls follow the asked change: the
    tilt solved per nucleus moves WORLD's envelope alpha ratio by the change asked."""
    from bayes_sfc.synthesis.voice import alpha_change, tilt_for_alpha, voice_controls
    from bayes_sfc.synthesis.world import world_analyse

    sr = 16000
    t = np.arange(int(0.8 * sr)) / sr
    y = 0.3 * sum(0.7 ** k * np.sin(2 * np.pi * 130 * (k + 1) * t) for k in range(30))
    an = world_analyse(y, sr)
    nuclei = np.array([[0.1, 0.3], [0.4, 0.6]])
    asked = np.array([-4.0, 2.5])
    tilt = tilt_for_alpha(an, nuclei, asked)
    assert tilt[0] > 0 > tilt[1]                  # brighter (lower alpha ratio) is a positive tilt
    got = [alpha_change(an, a, b, tl) for (a, b), tl in zip(nuclei, tilt)]
    assert got == pytest.approx(asked.tolist(), abs=0.05)
    c = voice_controls(an, nuclei, np.array([[8.0, 12.0, 1.0], [np.nan, 9.0, 0.0]]),
                       np.array([[10.0, 10.0, 0.0], [10.0, 10.0, 0.0]]))
    # HNR: a higher target lowers the aperiodicity by the difference, a lower one adds noise
    assert c["aperiodicity_db"].tolist() == pytest.approx([-2.0, 0.0])
    assert c["noise_fraction"][0] == 0.0 and 0 < c["noise_fraction"][1] < 0.6
    # from WORLD's copy: a copy 3 dB above the target needs noise even where the neutral take is below it
    c2 = voice_controls(an, nuclei, np.array([[8.0, 12.0, 1.0], [np.nan, 9.0, 0.0]]),
                        np.array([[10.0, 10.0, 0.0], [10.0, 10.0, 0.0]]), copy_hnr=np.array([15.0, np.nan]))
    assert c2["noise_fraction"][0] > 0 and c2["noise_fraction"][1] == 0.0 and c2["aperiodicity_db"][0] == 0.0
    assert c["formant_warp"][0] == pytest.approx(2 ** (1 / 12)) and c["formant_warp"][1] == 1.0
    assert c["tilt_db_per_oct"][1] == 0.0         # no target: no change


def test_conversion_sets_by_vocoder():
    from bayes_sfc.evaluation.evaluate import _conversion_sets

    names = [n for n, _ in _conversion_sets(False, True, vocoders=("psola", "world"), voice=True)]
    assert names == ["converted", "baseline", "oracle", "converted_world", "oracle_world", "oracle_world_vq"]
    kw = dict(_conversion_sets(False, True, vocoders=("world",), voice=False))
    assert set(kw) == {"converted_world", "oracle_world"} and kw["converted_world"]["vocoder"] == "world"
    with pytest.raises(ValueError, match="vocoders"):
        _conversion_sets(False, True, vocoders=("vocaloid",))


def test_voice_following_scores_measured_against_asked_changes():
    from bayes_sfc.evaluation.evaluate import voice_following

    rng = np.random.default_rng(0)
    x = rng.normal(10.0, 2.0, (40, 6))
    asked = rng.normal(0.0, 3.0, (40, 6))
    follows = {"set": "converted_world", "style": "s", "input": x.tolist(), "predicted": (x + asked).tolist(),
               "measured": (x + asked + 0.1 * rng.standard_normal((40, 6))).tolist()}
    ignores = {"set": "converted", "style": "s", "input": x.tolist(), "predicted": (x + asked).tolist(),
               "measured": (x + 0.1 * rng.standard_normal((40, 6))).tolist()}
    vf = voice_following([follows, ignores])
    w, p = vf["converted_world"]["alpha_ratio_db"], vf["converted"]["alpha_ratio_db"]
    assert w["corr_asked_vs_measured_change"] > 0.99 and w["rmse"] < 0.2
    assert abs(p["corr_asked_vs_measured_change"]) < 0.5 and p["rmse"] > 2.0


def test_listener_summary_scores_each_set_against_real_and_oracle():
    from bayes_sfc.evaluation.evaluate import listener_summary

    truth = ["a", "b", "a", "b"]
    sets = [{"real": {"truth": truth, "answers": truth, "lines": ["l1", "l2", "l3", "l4"]},
             "oracle": {"truth": truth, "answers": ["a", "b", "b", "b"], "first_truth": truth,
                        "first_answers": ["a", "b", "b", "b"], "first_lines": ["l1", "l2", "l3", "l4"]},
             "converted_world": {"truth": truth, "answers": ["a", "a", "a", "a"], "first_truth": truth,
                                 "first_answers": ["a", "a", "a", "a"], "first_lines": ["l1", "l2", "l3", "l4"]},
             "C": 1.0}]
    lis = listener_summary(sets, ["a", "b"], seed=0)
    assert lis["real"]["accuracy"] == 1.0 and lis["oracle"]["accuracy"] == 0.75
    assert lis["converted_world"]["accuracy_ratio_to_oracle"] == pytest.approx(0.5 / 0.75)
    assert "lr_test_vs_real" in lis["converted_world"] and "C" not in lis


def test_oracle_variant_carries_the_takes_voice_quality_only_when_asked(vfs):
    from types import SimpleNamespace

    from bayes_sfc.evaluation.oracle import oracle_variant

    k = next(k for k, u in enumerate(vfs.utterances) if u["style"] == "happy")
    u = vfs.utterances[k]
    n = u["n_syllables"]
    syl = [SimpleNamespace(text=t) for t in u["syllables"]]
    inp = SimpleNamespace(utt=SimpleNamespace(syllables=syl), register_hz=100.0, f0_st=np.zeros((n, 3)),
                          energy_ref_db=0.0, energy_db=np.zeros(n))
    assert "voice" not in oracle_variant(vfs, k, inp, register_hz=100.0).contours
    v = oracle_variant(vfs, k, inp, register_hz=100.0, voice=True).contours["voice"]
    sl = vfs.utterance_slice(k)
    assert np.array_equal(v, voice_values(vfs.arrays["vq"][sl], vfs.arrays["vq_mask"][sl]), equal_nan=True)
    with pytest.raises(ValueError, match="voice quality"):
        oracle_variant(take_featureset(n_sentences=2), 1, inp, register_hz=100.0, voice=True)


def test_the_voice_model_report_without_emodb(tmp_path):
    from bayes_sfc.reports import builder
    from bayes_sfc.reports.base import ReportContext

    rep = builder("voice-model")(ReportContext(out=tmp_path, seed=0, fast=True, progress=False, shared_data=None))
    assert rep.metrics["emodb"] is None and "nothing was measured" in rep.markdown


def test_report_only_keeps_the_other_sections_with_their_timings(tmp_path):
    """``report voice-model --only X`` keeps the sections it does not build, and their timings, from the report
    already there, but only one made with the same seed and settings."""
    import json

    from bayes_sfc.reports.voice_model import FILES, _earlier

    old = {"seed": 0, "settings": {"a": 1}, "heldout": {"h": 1}, "embedded": {"e": 2},
           "timings": {"heldout_s": 10.0, "embedded_s": 20.0}}
    (tmp_path / FILES[0]).write_text(json.dumps(old), encoding="utf-8")
    kept = _earlier(tmp_path, seed=0, st={"a": 1}, want={"heldout", "conversions"})
    assert kept == {"embedded": {"e": 2}, "timings": {"embedded_s": 20.0}}
    assert _earlier(tmp_path, seed=1, st={"a": 1}, want={"heldout"}) == {}


def test_a_corpus_with_voice_quality_prototypes_records_them_and_its_tilt_moves_the_alpha_ratio(tmp_path):
    """``generate_corpus(voice_quality=True)``: every style's known tilt, per take the tilts and the alpha
    ratios with and without them; a positive tilt lowers the alpha ratio, a negative one raises it."""
    from bayes_sfc.synthetic.generate import generate_corpus, load_prototypes
    from bayes_sfc.synthetic.prototypes import VOICE_TILTS

    out = generate_corpus(tmp_path / "c", seed=0, n_sentences=1, voice_quality=True)
    doc = load_prototypes(out)
    assert doc["voice_quality"]["tilts_db_per_oct"] == VOICE_TILTS
    shifts = {}
    for tid, t in doc["takes"].items():
        v = t["voice"]
        part = np.nanmean(np.asarray(v["alpha_ratio_db"], float) - np.asarray(v["alpha_ratio_db_untilted"], float))
        shifts[t["style"], t["actor"]] = (v["tilt_db_per_oct"], part)
    assert shifts["neutral", "male1"] == (0.0, 0.0)
    for (style, actor), (tilt, part) in shifts.items():
        if abs(tilt) > 1.0:
            assert np.sign(part) == -np.sign(tilt) and 1.5 < abs(part) / abs(tilt) < 4.0, (style, actor, tilt, part)


def test_prototype_coverage_reports_the_mean_line_and_take_intervals(vfs):
    """``prototype_coverage_voice`` against known deltas (the simulation's style shifts on the measured neutral
    values): the four intervals are nested in width, so their coverages rise; every style has both intervals."""
    from bayes_sfc.evaluation.voice_eval import prototype_coverage_voice

    ref = neutral_reference(vfs)
    takes = {}
    for k, u in enumerate(vfs.utterances):
        pi = paired_input(vfs, k, ref, VOICE)
        if u["sentence"] not in ("s8", "s9") or u["style"] == vfs.neutral_style or pi is None:
            continue
        x = pi[0].x[:, 0]
        takes[u["id"]] = {"voice": {"alpha_ratio_db_prototype": (x + VQ_TRUTH[u["style"]][0]).tolist(),
                                    "alpha_ratio_db_untilted": x.tolist(), "tilt_db_per_oct_prototype": 0.0}}
    c = prototype_coverage_voice(vfs, {"takes": takes}, ("s8", "s9"), seed=0, steps=300, num_draws=60)
    assert c["n_takes"] == len(takes) > 0 and c["n_nuclei"] > 0
    for p in (50, 90):
        assert c[f"coverage{p}"] <= c[f"coverage{p}_line"] + 0.05 <= c[f"coverage{p}_take_no_offset"] + 0.1
        assert c[f"coverage{p}_take_no_offset"] <= c[f"coverage{p}_take"] + 0.05
    assert c["coverage90_take"] > 0.8
    # the known deltas here are one shift per style: nothing of them varies inside a take
    w = c["within_take"]
    assert w["rms_proto"] < 1e-6 and w["rms_psola"] < 1e-6 and w["rms_line"] > 0
    assert np.isnan(w["corr_line_proto"])
    for s, r in c["styles"].items():
        assert np.isnan(r["prototype_delta_train"])         # the truth here holds held-out takes only
        lo, hi = r["model_delta_90"]
        llo, lhi = r["line_delta_90"]
        assert llo <= lo + 0.05 and lhi >= hi - 0.05


def test_the_default_vocoder_is_world_for_a_voice_quality_model_only():
    from types import SimpleNamespace

    from bayes_sfc.synthesis.convert import ConvertConfig

    cfg = ConvertConfig(style="happy").check_options()
    assert cfg.vocoder == "auto"
    plain = SimpleNamespace(take=object(), take_voice=None)
    voiced = SimpleNamespace(take=object(), take_voice=object())
    assert cfg.with_vocoder(plain).vocoder == "psola" and cfg.with_vocoder(voiced).vocoder == "world"
    assert ConvertConfig(style="happy", method="baseline").with_vocoder(voiced).vocoder == "psola"
    assert ConvertConfig(style="happy", vocoder="psola").with_vocoder(voiced).vocoder == "psola"


def test_voice_layout_closed_form_likelihood_equals_the_dense_cholesky(vfs):
    """The voice layout mixes one-output groups with a group of three (the envelope): each group size gets
    its own call of the closed-form Gram, and together they give the dense Cholesky log likelihood and its
    gradient."""
    import jax
    import numpyro
    from numpyro.infer.util import constrain_fn, initialize_model

    from bayes_sfc.inference.fit import voice_config
    from bayes_sfc.inference.take_fit import take_model_data
    from bayes_sfc.models.take import dense_marginal_ll, derived, marginal_ll, take_model

    config = voice_config(TakeConfig(hidden=3))
    few = [k for k, u in enumerate(vfs.utterances) if u["sentence"] in ("s0", "s1", "s2")]
    data = take_model_data(build_take_data(vfs, utterances=few, layout=VOICE), n_buckets=2)
    model = lambda data: take_model(data, config=config)          # noqa: E731
    info = initialize_model(jax.random.PRNGKey(3), model, model_kwargs={"data": data},
                            init_strategy=numpyro.infer.init_to_sample)
    p = derived(constrain_fn(model, (), {"data": data}, info.param_info.z), config)
    a, b = float(marginal_ll(p, data, config)), float(dense_marginal_ll(p, data, config))
    assert abs(a - b) < 1e-4 * abs(b), (a, b)
    ga = jax.grad(lambda q: marginal_ll(q, data, config))(p)
    gb = jax.grad(lambda q: dense_marginal_ll(q, data, config))(p)
    scale = max(float(np.abs(np.asarray(v)).max()) for v in gb.values())
    for k in ga:
        assert np.allclose(np.asarray(ga[k]), np.asarray(gb[k]), rtol=2e-3, atol=1e-4 * scale), k
