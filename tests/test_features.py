"""Acoustic features on a toy take of known f0, level and timing; feature-set storage."""

from __future__ import annotations

import json

import numpy as np
import pytest
import soundfile as sf

from bayes_sfc.corpus.assemble import utterance_from_textgrid
from bayes_sfc.corpus.model import Corpus
from bayes_sfc.errors import AudioError, FeatureSetError, UnvoicedError
from bayes_sfc.features.acoustic import AcousticSettings, PitchTrack, continuous_frames, stylise_f0
from bayes_sfc.features.extract import NO_VOICED, extract_features
from bayes_sfc.features.featureset import load_features, save_features

from conftest import TOY_PHONES, TOY_SR, toy_signal, write_toy_textgrid


def _corpus(wav, tg, style="neutral"):
    u = utterance_from_textgrid(id="toy", actor="a", style=style, sentence="s", take="1", audio=wav, textgrid=tg)
    return Corpus([u], name="toy")


@pytest.fixture()
def toy_features(toy_take):
    return extract_features(_corpus(*toy_take))


def test_syllables_of_toy(toy_take):
    c = _corpus(*toy_take)
    assert [s.text for s in c[0].syllables] == ["pa", "ti", "lu"]
    assert [s.word for s in c[0].syllables] == [0, 0, 1]


def test_f0_in_semitones_re_register(toy_features):
    fs = toy_features
    ref = fs.registers["a"]
    assert ref == pytest.approx(150.0, rel=0.01)  # median of voiced frames of the neutral take
    expected = 12 * np.log2(np.array([150.0, 180.0, 120.0]) / ref)
    np.testing.assert_allclose(fs.arrays["f0"], np.repeat(expected[:, None], 3, 1), atol=0.15)
    assert fs.arrays["f0_mask"].all()


def test_energy_db_of_known_levels(toy_features):
    amps = np.array([0.30, 0.20, 0.25])
    np.testing.assert_allclose(toy_features.arrays["energy_db"], 10 * np.log10(amps ** 2 / 2), atol=0.05)
    # re register: the median over the actor's neutral nuclei
    e = toy_features.arrays["energy_db"]
    np.testing.assert_allclose(toy_features.arrays["energy"], e - np.median(e))


def test_rhythm_coefficient_formula(toy_features):
    # one take: corpus mean durations are the phones' own; r = .6, D = .19
    exp = 0.4 * np.array([0.26, 0.24, 0.27]) + 0.6 * 0.19
    dur = np.array([0.26, 0.24 + 0.15, 0.27])       # ti is followed by a 150 ms pause
    np.testing.assert_allclose(toy_features.arrays["C"], dur / exp - 1, atol=1e-9)
    np.testing.assert_allclose(toy_features.arrays["pause_after"], [0, 0.15, 0], atol=1e-9)


def test_ramps_and_rows(toy_features):
    np.testing.assert_allclose(toy_features.arrays["ramps"][:, 0], [0, 0.1, 0.2])
    np.testing.assert_allclose(toy_features.arrays["ramps"][:, 2], [1 / 6, 0.5, 5 / 6])


def test_unvoiced_nucleus_is_masked_not_zero(tmp_path):
    ph = [(lab, t0, t1, (None if lab == "i" else f0), (0.02 if lab == "i" else amp))
          for lab, t0, t1, f0, amp in TOY_PHONES]                 # whispered "i"
    wav, tg = tmp_path / "w.wav", tmp_path / "w.TextGrid"
    sf.write(wav, toy_signal(ph), TOY_SR)
    write_toy_textgrid(tg, ph)
    fs = extract_features(_corpus(wav, tg))
    assert not fs.arrays["f0_mask"][1].any() and np.isnan(fs.arrays["f0"][1]).all()
    assert fs.arrays["f0_mask"][[0, 2]].all()


def test_all_unvoiced_take_is_a_clear_error(tmp_path):
    ph = [(lab, t0, t1, None, 0.05) for lab, t0, t1, *_ in TOY_PHONES]
    wav, tg = tmp_path / "noise.wav", tmp_path / "noise.TextGrid"
    sf.write(wav, toy_signal(ph), TOY_SR)
    write_toy_textgrid(tg, ph)
    with pytest.raises(AudioError) as e:
        extract_features(_corpus(wav, tg))
    assert "noise.wav" in str(e.value) and "no voiced frame" in str(e.value)


def test_skip_unvoiced_leaves_out_and_lists_a_take_with_no_voiced_frame(tmp_path, toy_take):
    ph = [(lab, t0, t1, None, 0.05) for lab, t0, t1, *_ in TOY_PHONES]
    wav, tg = tmp_path / "noise.wav", tmp_path / "noise.TextGrid"
    sf.write(wav, toy_signal(ph), TOY_SR)
    write_toy_textgrid(tg, ph)
    good = utterance_from_textgrid(id="toy", actor="a", style="neutral", sentence="s", take="1",
                                   audio=toy_take[0], textgrid=toy_take[1])
    bad = utterance_from_textgrid(id="noise", actor="a", style="neutral", sentence="s", take="2", audio=wav, textgrid=tg)
    corpus = Corpus([bad, good], name="mixed")
    with pytest.raises(UnvoicedError, match="noise.wav"):
        extract_features(corpus)
    fs = extract_features(corpus, skip_unvoiced=True)
    assert [u["id"] for u in fs.utterances] == ["toy"]
    assert fs.meta["skipped_unvoiced"] == [{"id": "noise", "audio": str(wav), "why": NO_VOICED}]
    # the kept take is measured as it is alone (the pitch range from its own voiced frames)
    np.testing.assert_array_equal(fs.arrays["f0"], extract_features(Corpus([good], name="one")).arrays["f0"])
    with pytest.raises(UnvoicedError, match="no take has a voiced frame"):
        extract_features(Corpus([bad], name="none"), skip_unvoiced=True)


def test_stylise_masks_points_outside_voicing():
    t = np.arange(0, 1, 0.01)
    f0 = np.where((t >= 0.45) & (t <= 0.6), 200.0, 0.0)   # voiced only in the middle of [0.3, 0.7]
    out = stylise_f0(PitchTrack(t, f0), 0.3, 0.7, 100.0, settings=AcousticSettings())
    assert np.isnan(out[0]) and np.isnan(out[2]) and out[1] == pytest.approx(12.0)


def test_stylise_leaves_out_a_pitch_halving_error():
    t = np.arange(0, 1, 0.01)
    f0 = np.where((t >= 0.3) & (t <= 0.7), 200.0, 0.0)
    f0[(t > 0.33) & (t < 0.37)] = 100.0                     # three frames halved: 12 st below the rest
    out = stylise_f0(PitchTrack(t, f0), 0.3, 0.7, 100.0, settings=AcousticSettings())
    np.testing.assert_allclose(out, 12.0, atol=1e-6)
    kept_all = stylise_f0(PitchTrack(t, f0), 0.3, 0.7, 100.0, settings=AcousticSettings(jump_st=np.inf))
    assert np.abs(kept_all - 12.0).max() > 1.0              # without the cleaning the fit is pulled down


def test_stylise_keeps_a_fast_real_fall():
    t = np.arange(0, 1, 0.01)
    inside = (t >= 0.3) & (t <= 0.7)
    st = np.where(inside, 14.0 - 25.0 * (t - 0.3), 0.0)    # a smooth 10 st fall, 0.25 st per frame
    f0 = np.where(inside, 100.0 * 2.0 ** (st / 12.0), 0.0)
    keep = continuous_frames(st[inside])
    assert keep.all()
    out = stylise_f0(PitchTrack(t, f0), 0.3, 0.7, 100.0, settings=AcousticSettings())
    np.testing.assert_allclose(out, [12.0, 9.0, 6.0], atol=1e-6)


def test_save_load_round_trip_and_corruption(toy_features, tmp_path):
    p = save_features(toy_features, tmp_path / "fs")
    fs = load_features(p)
    for k, v in toy_features.arrays.items():
        np.testing.assert_array_equal(fs.arrays[k], v)
    assert fs.meta["settings"]["r"] == 0.6 and fs.meta["sources"][0]["sha256"]
    assert fs.utterances[0]["syllables"] == ["pa", "ti", "lu"]
    # same input, same bytes
    p2 = save_features(extract_features(_corpus(toy_features.utterances[0]["audio"],
                                                 toy_features.utterances[0]["alignment"])), tmp_path / "fs2")
    assert (p / "arrays.npz").read_bytes() == (p2 / "arrays.npz").read_bytes()
    assert (p / "features.json").read_text() == (p2 / "features.json").read_text()
    with pytest.raises(FeatureSetError, match="exists"):
        save_features(toy_features, p)
    # corrupt arrays
    raw = bytearray((p / "arrays.npz").read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    (p / "arrays.npz").write_bytes(bytes(raw))
    with pytest.raises(FeatureSetError, match="checksum"):
        load_features(p)
    # foreign manifest
    (p / "features.json").write_text(json.dumps({"kind": "something else"}))
    with pytest.raises(FeatureSetError, match="not a bayes_sfc feature set"):
        load_features(p)
    with pytest.raises(FeatureSetError, match="not found"):
        load_features(tmp_path / "none")


def test_schema_version_checked(toy_features, tmp_path):
    p = save_features(toy_features, tmp_path / "fs")
    doc = json.loads((p / "features.json").read_text())
    doc["schema_version"] = 999
    (p / "features.json").write_text(json.dumps(doc))
    with pytest.raises(FeatureSetError, match="schema version 999"):
        load_features(p)


def test_xarray_view(toy_features):
    ds = toy_features.to_dataset()
    assert ds["f0"].dims == ("syllable", "point") and ds.sizes["syllable"] == 3
