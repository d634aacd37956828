"""Voice-quality features, the optional vq arrays, and the eGeMAPS listener."""

from __future__ import annotations

import numpy as np
import pytest

from bayes_sfc.errors import FeatureSetError, InputError
from bayes_sfc.features.voice_quality import VQ_NAMES, spectral_measures, voice_quality_features

SR = 16000
RANGE = (75.0, 500.0)
I = {n: i for i, n in enumerate(VQ_NAMES)}


def harmonic(f0=150.0, decay=0.7, dur=0.5, n=25, amps=None):
    t = np.arange(int(dur * SR)) / SR
    amps = amps if amps is not None else [decay ** k for k in range(n)]
    y = sum(a * np.sin(2 * np.pi * f0 * (k + 1) * t) for k, a in enumerate(amps) if f0 * (k + 1) < SR / 2)
    return 0.3 * y / np.max(np.abs(y))


def vowel(formants=(700.0, 1200.0, 2600.0, 3500.0, 4500.0), f0=120.0, dur=0.5, seed=0):
    """An impulse train through three resonators: a vowel with known formants."""
    from scipy.signal import lfilter

    n = int(dur * SR)
    x = np.zeros(n)
    x[:: int(SR / f0)] = 1.0
    x += 0.001 * np.random.default_rng(seed).standard_normal(n)
    for f, bw in zip(formants, (80.0, 100.0, 150.0, 200.0, 250.0)):
        r = np.exp(-np.pi * bw / SR)
        x = lfilter([1 - r], [1, -2 * r * np.cos(2 * np.pi * f / SR), r * r], x)
    return 0.3 * x / np.max(np.abs(x))


NUC = [(0.15, 0.35)]


def test_brighter_signal_lower_alpha_ratio_and_hammarberg():
    bright, _ = voice_quality_features(harmonic(decay=0.92), SR, NUC, RANGE)
    dark, _ = voice_quality_features(harmonic(decay=0.5), SR, NUC, RANGE)
    # alpha ratio as in eGeMAPS: energy 50-1000 Hz over 1-5 kHz, so a brighter voice has a lower one
    assert bright[0, I["alpha_ratio_db"]] < dark[0, I["alpha_ratio_db"]] - 10
    assert bright[0, I["hammarberg_db"]] < dark[0, I["hammarberg_db"]] - 10
    assert bright[0, I["slope_500_1500"]] > dark[0, I["slope_500_1500"]]


def test_h1_h2_of_a_known_spectrum():
    X, _ = voice_quality_features(harmonic(amps=[1.0, 0.5, 0.25, 0.1]), SR, NUC, RANGE)
    assert X[0, I["h1_h2_db"]] == pytest.approx(20 * np.log10(2.0), abs=0.5)
    X, _ = voice_quality_features(harmonic(amps=[0.25, 1.0, 0.5]), SR, NUC, RANGE)
    assert X[0, I["h1_h2_db"]] == pytest.approx(-12.04, abs=0.5)
    assert spectral_measures(harmonic(amps=[1, 0.1])[:800], SR, 150.0)[4] == pytest.approx(20.0, abs=0.5)


def test_hnr_high_for_harmonic_tone_low_with_noise():
    clean, _ = voice_quality_features(harmonic(), SR, NUC, RANGE)
    y = harmonic()
    noisy = y + np.random.default_rng(0).standard_normal(len(y)) * np.std(y) * 0.7
    dirty, _ = voice_quality_features(noisy, SR, NUC, RANGE)
    assert clean[0, I["hnr_db"]] > 20
    assert dirty[0, I["hnr_db"]] < clean[0, I["hnr_db"]] - 10


def test_formants_of_a_synthetic_vowel():
    X, _ = voice_quality_features(vowel(), SR, NUC, RANGE)
    assert X[0, I["f1_hz"]] == pytest.approx(700, rel=0.12)
    assert X[0, I["f2_hz"]] == pytest.approx(1200, rel=0.12)
    assert X[0, I["f3_hz"]] == pytest.approx(2600, rel=0.12)


def test_masked_where_unvoiced_or_too_short():
    y = harmonic(dur=0.6)
    y[int(0.4 * SR):] = 0.02 * np.random.default_rng(1).standard_normal(len(y) - int(0.4 * SR))
    X, names = voice_quality_features(y, SR, [(0.1, 0.3), (0.2, 0.215), (0.45, 0.55)], RANGE)
    assert names == VQ_NAMES and X.shape == (3, len(VQ_NAMES))
    assert np.isfinite(X[0]).all()
    assert np.isnan(X[1]).all()          # 15 ms nucleus
    assert np.isnan(X[2]).all()          # noise: no voiced frame
    assert voice_quality_features(y, SR, [], RANGE)[0].shape == (0, len(VQ_NAMES))


def _with_vq(fs, seed=0):
    rng = np.random.default_rng(seed)
    vq = rng.standard_normal((len(fs), len(VQ_NAMES)))
    vq[::4, 4] = np.nan
    fs.arrays["vq"], fs.arrays["vq_mask"] = vq, np.isfinite(vq)
    return fs


def test_featureset_roundtrip_with_and_without_vq(tmp_path):
    from simulated import simulated_featureset

    from bayes_sfc.features.featureset import load_features, save_features

    fs = simulated_featureset(seed=0)
    back = load_features(save_features(fs, tmp_path / "plain"))
    assert "vq" not in back.arrays and "vq_mask" not in back.arrays
    fs = _with_vq(simulated_featureset(seed=0))
    back = load_features(save_features(fs, tmp_path / "vq"))
    np.testing.assert_array_equal(back.arrays["vq_mask"], fs.arrays["vq_mask"])
    np.testing.assert_allclose(back.arrays["vq"], fs.arrays["vq"], equal_nan=True)
    assert back.to_dataset()["vq"].dims == ("syllable", "vq_feature")
    fs.arrays["vq"] = fs.arrays["vq"][:, :4]
    with pytest.raises(FeatureSetError, match="vq"):
        save_features(fs, tmp_path / "bad")
    from bayes_sfc.features.featureset import N_VQ
    assert N_VQ == len(VQ_NAMES)
    fs.arrays["vq"], fs.arrays["vq_mask"] = fs.arrays["vq_mask"][:, :9].astype(float), fs.arrays["vq_mask"][:, :9]
    with pytest.raises(FeatureSetError, match="older version.*extract again with --voice-quality"):
        save_features(fs, tmp_path / "old")
    fs.arrays["vq"], fs.arrays["vq_mask"] = np.zeros((len(fs.arrays["vq"]), 12)), np.ones((len(fs.arrays["vq"]), 12), bool)
    with pytest.raises(FeatureSetError, match="12 voice-quality columns of an older version, without the envelope's "
                                              "fourth coefficient"):
        save_features(fs, tmp_path / "old12")


def test_paired_differential_aligns_with_the_neutral_take():
    from simulated import simulated_featureset

    from bayes_sfc.features.voice_quality import paired_differential

    fs = _with_vq(simulated_featureset(seed=0))
    j, k = fs.pairs()[0]
    d = paired_differential(fs, k)
    vq = np.where(fs.arrays["vq_mask"], fs.arrays["vq"], np.nan)
    np.testing.assert_allclose(d, vq[fs.utterance_slice(k)] - vq[fs.utterance_slice(j)], equal_nan=True)
    del fs.arrays["vq"]
    with pytest.raises(InputError, match="voice-quality"):
        paired_differential(fs, k)


def test_extract_with_voice_quality_on_emodb(emodb_dir):
    from bayes_sfc.corpus.model import Corpus
    from bayes_sfc.features.extract import extract_features
    from bayes_sfc.features.voice_quality import paired_differential
    from bayes_sfc.sources import open_corpus

    c = open_corpus(f"emodb:{emodb_dir}")
    keep = [u for u in c if u.actor == "03" and u.sentence == "a01" and u.style in ("neutral", "anger")][:3]
    small = Corpus(keep, name="emodb-small", neutral_style=c.neutral_style)
    plain = extract_features(small, hash_files=False)
    assert "vq" not in plain.arrays
    fs = extract_features(small, hash_files=False, voice_quality=True)
    assert fs.arrays["vq"].shape == (len(fs), len(VQ_NAMES)) and fs.arrays["vq_mask"].mean() > 0.7
    assert fs.meta["voice_quality"]["names"] == list(VQ_NAMES)
    k = next(i for i, u in enumerate(fs.utterances) if u["style"] == "anger")
    d = paired_differential(fs, k)
    assert d.shape == (fs.utterances[k]["n_syllables"], len(VQ_NAMES))
    assert np.nanmean(d[:, 0]) < 0           # anger: brighter, lower alpha ratio than neutral


# --- the eGeMAPS listener -------------------------------------------------------------------------------------

def _toy_takes(seed=0, n_sent=6):
    rng = np.random.default_rng(seed)
    rows, y, spk, sent = [], [], [], []
    for s in range(n_sent):
        for who, off in (("a", 0.0), ("b", 50.0)):      # speaker b is offset by 50 on every column
            for style, shift in (("hot", 1.5), ("cold", -1.5)):
                rows.append(off + rng.standard_normal(4) + np.array([shift, 0, 0, 0]))
                y.append(style), spk.append(who), sent.append(f"s{s}")
    return np.array(rows), np.array(y), np.array(spk), np.array(sent)


def test_listener_per_speaker_norm_uses_training_takes_only():
    from bayes_sfc.evaluation.egemaps_listener import listen_egemaps, standardise, train_egemaps_listener

    X, y, spk, sent = _toy_takes()
    train = sent != "s5"
    lis = train_egemaps_listener(X[train], y[train], speakers=spk[train], sentences=sent[train], Cs=(0.1, 1.0))
    code_b = str(lis.codes["b"])
    np.testing.assert_allclose(lis.norm.mean[code_b], X[train & (spk == "b")].mean(axis=0))
    # a wild test take does not move the statistics: they come from the training takes
    wild = X[~train] + np.array([100.0, 0, 0, 0])
    Z = standardise(lis, wild, spk[~train])
    tb = X[train & (spk == "b")]
    b = spk[~train] == "b"
    np.testing.assert_allclose(Z[b], (wild[b] - tb.mean(axis=0)) / tb.std(axis=0))
    ans = listen_egemaps(lis, X[~train], speakers=spk[~train])
    assert np.mean(ans == y[~train]) == 1.0       # the speaker offset is gone after z-scoring
    # an unseen speaker is z-scored with the pooled statistics
    assert listen_egemaps(lis, X[:1], speakers=["new"]).shape == (1,)


def test_listener_C_by_leave_one_sentence_out():
    from sklearn.linear_model import LogisticRegression
    from sklearn.model_selection import LeaveOneGroupOut, cross_val_score
    from sklearn.pipeline import Pipeline

    from bayes_sfc.evaluation.egemaps_listener import SpeakerScaler, _with_codes, train_egemaps_listener

    X, y, spk, sent = _toy_takes(seed=1)
    Cs = (0.001, 0.1, 10.0)
    lis = train_egemaps_listener(X, y, speakers=spk, sentences=sent, Cs=Cs)
    assert set(lis.cv_scores) == set(Cs) and lis.C in Cs
    assert lis.cv_scores[lis.C] == max(lis.cv_scores.values())
    lr = LogisticRegression(max_iter=5000)
    lr.set_params(**({"alpha": 10.0} if "alpha" in lr.get_params() else {"C": 0.1}))
    pipe = Pipeline([("speaker_z", SpeakerScaler()), ("logreg", lr)])
    manual = cross_val_score(pipe, _with_codes(X, spk, lis.codes), y, groups=sent, cv=LeaveOneGroupOut(),
                             scoring="f1_macro").mean()
    assert lis.cv_scores[0.1] == pytest.approx(manual)
    with pytest.raises(InputError, match="two training sentences"):
        train_egemaps_listener(X, y, speakers=spk, sentences=np.full(len(y), "s0"))
    with pytest.raises(InputError, match="two styles"):
        train_egemaps_listener(X, np.full(len(y), "hot"), speakers=spk, sentences=sent)


def test_prosody_columns_and_functionals():
    from bayes_sfc.evaluation.egemaps_listener import PROSODY_COLUMNS, egemaps_functionals, egemaps_names, \
        train_egemaps_listener

    names = egemaps_names()
    assert len(names) == 88 and set(PROSODY_COLUMNS) <= set(names)
    assert len(PROSODY_COLUMNS) == 27
    assert not any(k in c for c in PROSODY_COLUMNS for k in ("mfcc", "HNR", "alphaRatio", "H1-H2", "F1freq"))
    F = egemaps_functionals([harmonic(dur=1.0)], sr=SR)
    assert F.shape == (1, 88)
    X = np.random.default_rng(0).standard_normal((8, 88))
    lis = train_egemaps_listener(X, ["a", "b"] * 4, speakers=["s"] * 8, sentences=[0, 0, 1, 1, 2, 2, 3, 3],
                                 columns="prosody", Cs=(1.0,))
    assert len(lis.columns) == 27 and lis.names == PROSODY_COLUMNS
    with pytest.raises(InputError, match="sample rate"):
        egemaps_functionals([harmonic()])


def test_report_without_data_measures_speed(tmp_path):
    from bayes_sfc.reports import ReportContext
    from bayes_sfc.reports.voice_quality import build

    metrics, md, figures = build(ReportContext(out=tmp_path, shared_data=None))
    assert figures == {}
    assert metrics["emodb"] is None and metrics["speed"]["world_over_psola"] > 0
    assert "# Voice quality" in md and "EmoDB is absent" in md


def test_cli_knows_the_options():
    from bayes_sfc.cli.main import build_parser

    p = build_parser()
    assert p.parse_args(["report", "voice-quality"]).which == "voice-quality"
    assert p.parse_args(["extract", "synthetic", "--out", "x", "--voice-quality"]).voice_quality
    a = p.parse_args(["convert", "--model", "m", "--wav", "w", "--textgrid", "t", "--attitude", "joy",
                      "--out", "o", "--vocoder", "world"])
    assert a.vocoder == "world"


@pytest.mark.parametrize("name", ["bayes_sfc.features.voice_quality", "bayes_sfc.synthesis.world",
                                  "bayes_sfc.evaluation.egemaps_listener"])
def test_examples(name):
    import doctest
    import importlib

    res = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert res.failed == 0 and res.attempted > 0


def test_emodb_functionals_and_copies(emodb_dir):
    """A few real takes: 88 finite functionals; WORLD and PSOLA copies keep the length (report §3)."""
    from bayes_sfc.evaluation.egemaps_listener import egemaps_functionals
    from bayes_sfc.reports.voice_quality import _copies
    from bayes_sfc.sources import open_corpus

    c = open_corpus(f"emodb:{emodb_dir}")
    X = egemaps_functionals([u.audio for u in c[:3]])
    assert X.shape == (3, 88) and np.isfinite(X).all()
    y, zw, zp, sr = _copies(c[0])
    assert len(zw) == len(y) == len(zp)
    F = egemaps_functionals([zw, zp], sr=sr)
    sd = X.std(axis=0) + 1e-9
    assert np.isfinite(F).all() and np.mean(np.abs(F[1] - X[0]) / sd) < 2.0
