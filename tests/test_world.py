"""The WORLD vocoder backend: copy synthesis, f0 and time changes, envelope changes, bad input, convert wiring."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from bayes_sfc.errors import AudioError, InputError
from bayes_sfc.features.acoustic import measure_pitch
from bayes_sfc.features.voice_quality import VQ_NAMES, voice_quality_features
from bayes_sfc.synthesis.psola import Warp, sound
from bayes_sfc.synthesis.world import identity_warp, world_analyse, world_resynthesise

from conftest import TOY_SR, toy_signal, write_toy_textgrid
from test_voice_quality import vowel

SR = 16000
I = {n: i for i, n in enumerate(VQ_NAMES)}


def glide(dur=0.6, f0=(130.0, 170.0)):
    t = np.arange(int(dur * SR)) / SR
    f = np.linspace(*f0, len(t))
    ph = 2 * np.pi * np.cumsum(f) / SR
    y = sum(0.7 ** k * np.sin((k + 1) * ph) for k in range(12))
    return 0.3 * y / np.max(np.abs(y))


def _track(y):
    return measure_pitch(sound(y, SR), floor=75.0, ceiling=500.0)


def test_copy_synthesis_keeps_f0_and_duration():
    y = glide()
    tr = _track(y)
    pt, ph = tr.times[tr.voiced], tr.f0[tr.voiced]
    z = world_resynthesise(y, SR, pitch_t=pt, pitch_hz=ph, warp=identity_warp(len(y) / SR))
    assert len(z) == len(y)
    # deterministic: the same call gives the same samples (WORLD reseeds its noise per synthesis)
    assert np.array_equal(z, world_resynthesise(y, SR, pitch_t=pt, pitch_hz=ph, warp=identity_warp(len(y) / SR)))
    tz = _track(z)
    m = tr.voiced & tz.voiced
    assert m.sum() > 0.8 * tr.voiced.sum()
    assert np.median(np.abs(12 * np.log2(tz.f0[m] / tr.f0[m]))) < 0.2      # a fraction of a semitone
    assert abs(10 * np.log10(np.mean(z ** 2) / np.mean(y ** 2))) < 3.0


def test_pitch_shift_and_warp():
    y = glide()
    tr = _track(y)
    pt, ph = tr.times[tr.voiced], tr.f0[tr.voiced] * 2 ** (3 / 12)
    w = Warp([0.1, 0.5], [1.5], 0.6)
    z = world_resynthesise(y, SR, pitch_t=pt, pitch_hz=ph, warp=w)
    assert len(z) == round(w.new_total * SR) and w.new_total == pytest.approx(0.8, abs=1e-3)
    tz = _track(z)
    # the output at new time t is the input at original time w.inverse(t), 3 st higher
    t = tz.times[tz.voiced]
    u = w.inverse(t)
    ok = (u > tr.times[tr.voiced][0]) & (u < tr.times[tr.voiced][-1])
    ref = np.interp(u[ok], tr.times[tr.voiced], tr.f0[tr.voiced])
    assert np.median(12 * np.log2(tz.f0[tz.voiced][ok] / ref)) == pytest.approx(3.0, abs=0.25)
    # own f0 (no points) also works
    assert len(world_resynthesise(y, SR, pitch_t=[], pitch_hz=[], warp=w)) == len(z)


def test_tilt_formant_and_aperiodicity_changes():
    y = vowel(dur=0.6)
    w = identity_warp(0.6)
    tr = _track(y)
    nuc = [(0.2, 0.4)]
    an = world_analyse(y, SR)
    kw = dict(pitch_t=tr.times[tr.voiced], pitch_hz=tr.f0[tr.voiced], warp=w, analysis=an)
    base = voice_quality_features(world_resynthesise(y, SR, **kw), SR, nuc, tr)[0][0]
    bright = voice_quality_features(world_resynthesise(y, SR, tilt_db_per_oct=4.0, **kw), SR, nuc, tr)[0][0]
    assert bright[I["alpha_ratio_db"]] < base[I["alpha_ratio_db"]] - 2       # positive tilt brightens
    up = voice_quality_features(world_resynthesise(y, SR, formant_warp=1.2, **kw), SR, nuc, tr)[0][0]
    assert up[I["f1_hz"]] / base[I["f1_hz"]] == pytest.approx(1.2, abs=0.08)
    breathy = voice_quality_features(world_resynthesise(y, SR, aperiodicity_db=25.0, **kw), SR, nuc, tr)[0][0]
    assert breathy[I["hnr_db"]] < base[I["hnr_db"]] - 5
    # per-nucleus values need their times
    with pytest.raises(ValueError, match="times"):
        world_resynthesise(y, SR, tilt_db_per_oct=[1.0, 2.0], **kw)
    z = world_resynthesise(y, SR, tilt_db_per_oct=[-2.0, 2.0], times=[0.1, 0.5], **kw)
    assert len(z) == len(y)


def test_noise_fraction_lowers_the_hnr_as_noise_for_hnr_asks():
    """A share of the periodic power made aperiodic lowers Praat's HNR, monotonically, and
    :func:`noise_for_hnr`'s fraction lands near the asked HNR (within the response it assumes)."""
    from bayes_sfc.synthesis.voice import noise_for_hnr, world_copy_hnr

    y = vowel(dur=0.6)
    tr = _track(y)
    nuc = np.array([(0.2, 0.4)])
    an = world_analyse(y, SR)
    kw = dict(pitch_t=[], pitch_hz=[], warp=identity_warp(0.6), analysis=an)
    hnr = [voice_quality_features(world_resynthesise(y, SR, noise_fraction=c, **kw), SR, nuc, tr)[0][0][I["hnr_db"]]
           for c in (0.0, 0.05, 0.2, 0.5)]
    assert all(a > b + 1.0 for a, b in zip(hnr, hnr[1:]))
    base = world_copy_hnr(y, SR, an, nuc, (75.0, 500.0))
    assert base[0] == pytest.approx(hnr[0], abs=1e-6)          # the copy is what the change starts from
    for drop in (3.0, 8.0):
        c, ap = noise_for_hnr(base, base - drop)
        assert 0 < c[0] < 0.6 and ap[0] == 0.0
        got = voice_quality_features(world_resynthesise(y, SR, noise_fraction=c, **kw), SR, nuc, tr)[0][0]
        assert got[I["hnr_db"]] == pytest.approx(base[0] - drop, abs=0.5 * drop)
    with pytest.raises(ValueError, match="noise fractions"):
        world_resynthesise(y, SR, noise_fraction=1.0, **kw)


def test_envelope_change_is_measured_back_from_the_input_and_replaces_the_tilt():
    """An asked change of the envelope's mel-cepstral coefficients is what the written audio measures back
    (the same CheapTrick ruler); ``voice_controls`` starts it from WORLD's copy, so the input's values plus
    the change are what comes back, and renders no tilt on top of it (a nucleus with no envelope target
    gets the tilt for its alpha ratio)."""
    from bayes_sfc.synthesis.voice import LIMITS, lowband_coefficients, neutral_voice, voice_controls

    y = vowel(dur=0.6)
    tr = _track(y)
    nuc = np.array([(0.15, 0.3), (0.35, 0.5)])
    an = world_analyse(y, SR)
    kw = dict(pitch_t=[], pitch_hz=[], warp=identity_warp(0.6), analysis=an)
    env = [I[n] for n in ("env_c1_db", "env_c2_db", "env_c3_db", "env_c4_db")]
    before = voice_quality_features(world_resynthesise(y, SR, **kw), SR, nuc, tr)[0]
    ask = np.array([[2.0, -1.0, 0.5, -0.75], [2.0, -1.0, 0.5, -0.75]])
    after = voice_quality_features(world_resynthesise(y, SR, envelope_db=ask, times=nuc.mean(1), **kw), SR, nuc, tr)[0]
    assert np.allclose(after[:, env] - before[:, env], ask, atol=0.35)
    from bayes_sfc.synthesis.voice import world_copy_voice

    neutral = neutral_voice(y, SR, nuc, (75.0, 500.0))
    copy = world_copy_voice(y, SR, an, nuc, (75.0, 500.0))
    target = neutral.copy()
    target[:, 0] += 3.0
    target[:, 3:7] += ask
    ctl = voice_controls(an, nuc, target, neutral, copy=copy)
    assert np.all(ctl["tilt_db_per_oct"] == 0.0)            # the envelope renders the tilt: no tilt on top
    # from the copy, less the part of the low-band ramp that coefficients 1-4 read (the ramp takes the slope
    # 0-500 Hz from the copy's back to the neutral's: WORLD's copy of this vowel raises it by ~40 dB/kHz)
    ramp = ctl["lowband_slope"][:, None] * lowband_coefficients(an.freqs)[None]
    assert np.all(ctl["lowband_slope"] < -20.0)
    lim = LIMITS["envelope_db"]
    assert np.allclose(ctl["envelope_db"], np.clip(target[:, 3:7] - copy[:, 3:7] - ramp, -lim, lim))
    # taking this vowel's ~40 dB/kHz back needs a ramp whose share of the coefficients pushes c2 past
    # LIMITS["envelope_db"] (with four coefficients the ramp and the coefficients read more of each other:
    # 1 / (1 - u·w) is 2.4, 1.55 with three), so the coefficients are measured back without a slope asked
    assert np.any(np.abs(ctl["envelope_db"]) == lim)
    target[:, 7] = np.nan
    ctl = voice_controls(an, nuc, target, neutral, copy=copy)
    assert np.all(ctl["lowband_slope"] == 0.0)
    got = neutral_voice(world_resynthesise(y, SR, **kw, **ctl), SR, nuc, (75.0, 500.0))
    # measured from the input, the copy's bias (here up to 1.6 dB) is gone; a change this large (the asked
    # change plus the copy's bias: up to 3.6 dB) comes back at 60–90 % of its size
    err = np.abs(got[:, 3:7] - neutral[:, 3:7] - ask)
    assert np.all(err < 0.4 * np.abs(target[:, 3:7] - copy[:, 3:7]) + 0.1), err
    target[:, 3:] = np.nan                                   # no envelope target: the tilt meets the alpha ratio
    ctl = voice_controls(an, nuc, target, neutral, copy=copy)
    got = neutral_voice(world_resynthesise(y, SR, **kw, **ctl), SR, nuc, (75.0, 500.0))
    assert np.allclose(got[:, 0] - neutral[:, 0], 3.0, atol=1.0) and np.all(ctl["envelope_db"] == 0.0)


def test_lowband_slope_is_measured_back_and_leaves_the_envelope_coefficients_alone():
    """A low-band ramp changes the spectral slope 0-500 Hz that Praat measures on the written audio by about
    the asked amount and leaves the level above 500 Hz; through ``voice_controls`` (its share of coefficients
    1-3 taken off the envelope change) the coefficients come back where they were asked to stay."""
    from bayes_sfc.synthesis.voice import neutral_voice, voice_controls, world_copy_voice
    from bayes_sfc.synthesis.world import lowband_gain_db

    assert lowband_gain_db(np.array([100.0, 600.0]), -30.0).tolist() == pytest.approx([12.0, 0.0])
    y = vowel(dur=0.6)
    nuc = np.array([(0.15, 0.3), (0.35, 0.5)])
    an = world_analyse(y, SR)
    kw = dict(pitch_t=[], pitch_hz=[], warp=identity_warp(0.6), analysis=an)
    copy = world_copy_voice(y, SR, an, nuc, (75.0, 500.0))
    for asked in (30.0, -30.0):
        out = world_resynthesise(y, SR, lowband_slope=asked, **kw)
        got = neutral_voice(out, SR, nuc, (75.0, 500.0))
        assert np.allclose(got[:, 7] - copy[:, 7], asked, rtol=0.3), (asked, got[:, 7] - copy[:, 7])
    target = copy.copy()
    target[:, 7] += 40.0                                     # a tenser voice: only the slope asked to change
    ctl = voice_controls(an, nuc, target, copy, copy=copy)
    # the ramp is steeper than asked: the coefficient correction gives part of the slope back
    assert np.all(ctl["lowband_slope"] > 40.0) and np.any(np.abs(ctl["envelope_db"]) > 0.3)
    got = neutral_voice(world_resynthesise(y, SR, **kw, **ctl), SR, nuc, (75.0, 500.0))
    assert np.allclose(got[:, 7] - copy[:, 7], 40.0, rtol=0.3), got[:, 7] - copy[:, 7]
    ramp_only = neutral_voice(world_resynthesise(y, SR, lowband_slope=40.0, **kw), SR, nuc, (75.0, 500.0))
    # without the correction the ramp moves the coefficients; with it they stay closer to the copy's
    assert np.abs(got[:, 3:7] - copy[:, 3:7]).max() < 0.5 * np.abs(ramp_only[:, 3:7] - copy[:, 3:7]).max()


def test_unvoiced_stretches_come_from_the_overlap_add_with_the_same_envelope_change():
    """A noise stretch between two vowels: by default WORLD's output there is Praat's overlap-add of the
    input (close to the input's own waveform), not WORLD's re-excited noise; an envelope change reaches it
    as a gain (a brightening tilt raises its high band against its low band)."""
    rng = np.random.default_rng(0)
    v = glide(dur=0.4)
    gap = np.zeros(int(0.05 * SR))
    hiss = np.diff(rng.standard_normal(int(0.2 * SR) + 1))         # a fricative's high-passed noise
    y = np.concatenate([v, gap, 0.05 * hiss, gap, v])
    an = world_analyse(y, SR, f0_floor=100.0)              # (with a floor of 60 Hz, DIO finds "voicing" in the noise)
    assert not np.any(an.f0[int(0.5 / 0.005):int(0.6 / 0.005)] > 0)   # DIO: unvoiced
    kw = dict(pitch_t=[], pitch_hz=[], warp=identity_warp(len(y) / SR), f0_floor=100.0)
    fric = slice(int(0.5 * SR), int(0.6 * SR))
    ola = world_resynthesise(y, SR, analysis=an, **kw)
    own = world_resynthesise(y, SR, analysis=an, unvoiced="world", **kw)
    err = lambda z: float(np.sqrt(np.mean((z[fric] - y[fric]) ** 2) / np.mean(y[fric] ** 2)))   # noqa: E731
    assert err(ola) < 0.5 < err(own)

    def hi_lo(z):
        p = np.abs(np.fft.rfft(z[fric])) ** 2
        f = np.fft.rfftfreq(fric.stop - fric.start, 1.0 / SR)
        return 10 * np.log10(p[(f > 3000) & (f < 7000)].mean() / p[(f > 300) & (f < 1000)].mean())

    bright = world_resynthesise(y, SR, analysis=an, tilt_db_per_oct=4.0, **kw)
    assert hi_lo(bright) - hi_lo(ola) > 8.0          # 4 dB/oct over ~2.6 octaves between the band centres
    with pytest.raises(ValueError, match="unvoiced"):
        world_resynthesise(y, SR, analysis=an, unvoiced="noise", **kw)


def test_bad_input_is_one_line_naming_the_file():
    with pytest.raises(AudioError, match=r"take\.wav: too short for WORLD analysis: 50 ms") as e:
        world_analyse(glide(dur=0.05), SR, path="take.wav")
    assert "\n" not in str(e.value)
    with pytest.raises(AudioError, match=r"quiet\.wav: WORLD found 0 voiced frame") as e:
        world_analyse(np.zeros(SR // 2), SR, path="quiet.wav")
    assert "\n" not in str(e.value)
    noise = 0.1 * np.random.default_rng(0).standard_normal(SR)
    with pytest.raises(AudioError, match="noise.wav: WORLD found"):
        world_analyse(noise, SR, path="noise.wav")
    with pytest.raises(AudioError, match="NaN"):
        world_analyse(np.full(SR, np.nan), SR, path="nan.wav")


def test_render_with_either_vocoder_and_manifest_option(tmp_path):
    """``_render`` with ``vocoder="world"``: same timing and energy matching as PSOLA."""
    import soundfile as sf

    from bayes_sfc.synthesis.convert import VOCODERS, _render, convert, load_neutral
    from bayes_sfc.synthesis.world import world_analyse as analyse

    wav, tg = tmp_path / "toy.wav", tmp_path / "toy.TextGrid"
    sf.write(str(wav), toy_signal(), TOY_SR)
    write_toy_textgrid(tg)
    inp = load_neutral(wav, tg)
    n = inp.utt.n_syllables
    variant = SimpleNamespace(contours={"rhythm": np.full((n, 1), 0.3), "melody": inp.f0_st + 2.0,
                                        "energy": (inp.energy_db - inp.energy_ref_db)[:, None]})
    from bayes_sfc.features.acoustic import phone_means

    model = SimpleNamespace(meta={"phone_means_s": phone_means([inp.utt])})
    out = {}
    for v in VOCODERS:
        an = analyse(inp.samples, inp.sr, path=wav) if v == "world" else None
        y, timing, gains, target = _render(inp, variant, model, praat_seed=1, vocoder=v, world_analysis=an)
        out[v] = (y, timing)
    assert len(out["world"][0]) == len(out["psola"][0])
    from bayes_sfc.synthesis.psola import nucleus_energy_db

    y, timing = out["world"]
    e = nucleus_energy_db(y, TOY_SR, *timing.warp.forward(np.array(
        [[s.nucleus_phone.start, s.nucleus_phone.end] for s in inp.utt.syllables]).T))
    assert np.max(np.abs(e - (inp.energy_ref_db + variant.contours["energy"][:, 0]))) < 1.0
    with pytest.raises(InputError, match="unknown vocoder 'straight'"):
        convert(None, wav=wav, textgrid=tg, style="joy", out=tmp_path / "o", vocoder="straight")


@pytest.mark.slow
def test_convert_with_world_records_the_vocoder(tmp_path):
    """End to end on the tiny fitted model (shared with other test files): the manifest names the vocoder."""
    import json

    import soundfile as sf
    from tinymodel import take, tiny_model

    from bayes_sfc.synthesis.convert import convert

    t = tiny_model()
    w, tg, _ = take()
    res = convert(t["model"], wav=w, textgrid=tg, style="ironic", samples=1, seed=0, out=tmp_path / "o",
                  model_path=t["model_dir"], vocoder="world", plot=False)
    man = json.loads((tmp_path / "o" / "manifest.json").read_text())
    assert man["vocoder"] == "world" and res.manifest["vocoder"] == "world"
    # the tiny model has no voice-quality take model: nothing drawn, and the manifest says why
    assert man["voice_quality"]["drawn"] is False and "--voice-quality" in man["voice_quality"]["why_not"]
    assert "voice" not in man["variants"][0]["predicted"]
    y, sr = sf.read(str(tmp_path / "o" / f"{man['variants'][0]['name']}.wav"))
    assert len(y) / sr == pytest.approx(man["variants"][0]["durations"]["total_s"], abs=1e-3)
    assert man["variants"][0]["measured"]["f0_rms_diff_st"] < 1.5
