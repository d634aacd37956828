"""Voice-quality targets of a variant → WORLD's envelope and aperiodicity changes.

The voice-quality take model (:data:`bayes_sfc.models.take.VOICE`) predicts, per
syllable nucleus, the alpha ratio (dB), the harmonics-to-noise ratio (dB), the
formants' geometric mean (semitones re 1 kHz), the envelope's mel-cepstral
coefficients 1–4 (dB) and the spectral slope 0–500 Hz (dB/kHz).  The WORLD backend
(:func:`bayes_sfc.synthesis.world.world_resynthesise`) changes a take by an
envelope gain, a low-band ramp, a spectral tilt, a formant warp and an aperiodicity
change per nucleus.  The change asked of each is the variant's value minus the neutral
take's own (measured on the input, :func:`neutral_voice`):

- **envelope** (dB per coefficient, from WORLD's unchanged copy of the take,
  :func:`world_copy_voice`, which moves them a little): decoded into a smooth gain
  (:func:`~bayes_sfc.features.voice_quality.envelope_gain`).  Where the target has
  them, the alpha ratio is not rendered apart: it and the first coefficient both
  read the envelope's tilt, and a tilt solved on top of the gain fights it (tilt
  and coefficients 2–3 move each other's measures by several dB on a vowel);
- **low-band slope** (dB/kHz, from WORLD's copy too): a gain ramp below 500 Hz
  (:func:`~bayes_sfc.synthesis.world.lowband_gain_db`) that changes the slope
  0–500 Hz by the asked amount.  The ramp also moves coefficients 1–4 and the
  coefficients' gain moves the slope; both measures are linear in the log gain,
  so the ramp and the coefficient change are solved together, each meeting its
  target (:func:`_envelope_and_slope`).  On EmoDB the slope 0–500 Hz is
  eGeMAPS's most style-telling functional (one-way F = 58 over the styles; tense
  anger about +30 dB/kHz re neutral, sadness −20); coefficients 1–3 were too broad to
  move it (an oracle with the real takes' coefficients reproduced 0.89 of its
  change, their correlation);
- **tilt** (dB/octave, pivot 1 kHz), for a nucleus with no envelope target: the
  tilt whose gain changes the alpha ratio of WORLD's own envelope at the
  nucleus's voiced frames by the asked amount,
  solved per nucleus (:func:`tilt_for_alpha`; the change is monotone in the tilt).
  On EmoDB a tilt so solved is measured back by Praat within 0.74 dB RMSE
  (``reports/voice_quality.md`` §4);
- **formant warp** α = 2^(Δ/12): the formant mean is in semitones, and a warp by
  α moves every formant by that factor;
- **HNR**: measured against WORLD's unchanged copy of the take (its HNR per
  nucleus, :func:`world_copy_voice`, which sits about 1–2 dB above the input's), the
  target ``neutral + ΔHNR`` asks either for more noise, rendered by turning a share
  of the periodic power aperiodic (:func:`noise_for_hnr`), or for less, rendered as
  a lower aperiodicity (``aperiodicity_db``; D4C's aperiodicity is already far down
  where the HNR is decided, so a measured HNR hardly rises: what the written audio
  measures back is reported, not assumed).

Changes are clipped to :data:`LIMITS`; a nucleus with no measured neutral value
or no prediction gets no change.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq
from scipy.signal import filtfilt, firwin2

from ..features.voice_quality import (ENVELOPE_NAMES, ENVELOPE_ORDER, envelope_coefficients, envelope_gain,
                                      voice_quality_features)
from ..models.take import VOICE
from ..models.take_data import voice_values
from .world import WorldAnalysis, identity_warp, lowband_gain_db, tilt_gain_db, world_resynthesise

__all__ = ["LIMITS", "HNR_RESPONSE", "neutral_voice", "world_copy_hnr", "alpha_change", "tilt_for_alpha",
           "world_copy_voice",
           "noise_for_hnr", "voice_controls", "tilt_filter", "lowband_coefficients"]

#: the envelope coefficients' and the slope's columns among the voice outputs (:data:`~bayes_sfc.models.take.VOICE`)
_ENV = slice(VOICE.outputs.index(ENVELOPE_NAMES[0]), VOICE.outputs.index(ENVELOPE_NAMES[-1]) + 1)
_SLOPE = VOICE.outputs.index("slope_0_500")

#: bounds of the changes: tilt (dB/octave), formant warp factor, aperiodicity (dB), noise fraction, envelope
#: coefficients (dB), low-band slope (dB/kHz: ±80 is a ramp of ±40 dB at 0 Hz, ±30 dB at a 120 Hz H1; EmoDB's
#: per-nucleus slopes span −36 … 97 dB/kHz, 1st … 99th percentile)
LIMITS = {"tilt_db_per_oct": 12.0, "formant_warp": (0.8, 1.25), "aperiodicity_db": 20.0, "noise_fraction": 0.6,
          "envelope_db": 6.0, "lowband_slope": 80.0}
#: Praat's HNR of WORLD's output falls by about this share of the first-order change that a noise fraction
#: predicts (:func:`noise_for_hnr`).  Measured on 8 EmoDB neutral takes (95 nuclei), noise fractions 0.03, 0.1,
#: 0.3, 0.6: measured / predicted mean change 0.80, 0.77, 0.75, 0.67 (the cross-correlation HNR saturates as
#: the noise grows); ``tests/test_world.py`` checks the response on a synthetic vowel.
HNR_RESPONSE = 0.75


def neutral_voice(y: np.ndarray, sr: int, nuclei: np.ndarray, pitch_range, *, path=None) -> np.ndarray:
    """(n, 8) voice-quality outputs of the neutral take (alpha ratio, HNR, formant mean, envelope coefficients
    1–4, slope 0–500 Hz; :func:`~bayes_sfc.models.take_data.voice_values`), NaN where masked."""
    X, _ = voice_quality_features(y, sr, [tuple(n) for n in np.asarray(nuclei, float)], tuple(pitch_range), path=path)
    return voice_values(X, np.isfinite(X))


def world_copy_voice(y: np.ndarray, sr: int, analysis: WorldAnalysis, nuclei: np.ndarray, pitch_range, *,
                     path=None) -> np.ndarray:
    """(n, 8) voice-quality outputs (:func:`neutral_voice`) of WORLD's unchanged copy of ``y``: what the HNR,
    envelope and slope changes of :func:`voice_controls` start from (the copy moves them a little)."""
    y_copy = world_resynthesise(y, sr, pitch_t=[], pitch_hz=[], warp=identity_warp(len(y) / sr), analysis=analysis)
    return neutral_voice(y_copy, sr, nuclei, pitch_range, path=path)


def world_copy_hnr(y: np.ndarray, sr: int, analysis: WorldAnalysis, nuclei: np.ndarray, pitch_range, *,
                   path=None) -> np.ndarray:
    """(n,) HNR (dB) of each nucleus in WORLD's unchanged copy of ``y`` (NaN where masked)."""
    return world_copy_voice(y, sr, analysis, nuclei, pitch_range, path=path)[:, 1]


def noise_for_hnr(base_hnr, target_hnr) -> tuple[np.ndarray, np.ndarray]:
    """WORLD's changes that take a nucleus's HNR from ``base_hnr`` (WORLD's copy, dB) to ``target_hnr``.

    Returns ``(noise_fraction, aperiodicity_db)``, both (n,).  A lower target is more noise: with the
    HNR read as harmonic over noise power, ``r = 10^(−HNR/10)``, turning a share ``c`` of the periodic
    power aperiodic gives ``r' = (r + c) / (1 − c)``, so the first-order ``c = (r' − r) / (1 + r')``;
    the drop asked is divided by :data:`HNR_RESPONSE` (what the measured HNR follows) and ``c`` is
    capped at ``LIMITS["noise_fraction"]``.  A higher target lowers the aperiodicity by the difference
    (dB, capped at ``LIMITS["aperiodicity_db"]``), which WORLD's output barely follows.  NaN in either:
    no change.

    Examples
    --------
    >>> c, ap = noise_for_hnr([12.0, 12.0, 12.0], [12.0, 9.0, 14.0])
    >>> [round(float(v), 3) for v in c], [float(v) for v in ap]
    ([0.0, 0.082, 0.0], [0.0, 0.0, -2.0])
    """
    b, t = np.asarray(base_hnr, float), np.asarray(target_hnr, float)
    ok = np.isfinite(b) & np.isfinite(t)
    drop = np.where(ok, b - t, 0.0)
    r0 = 10.0 ** (-np.where(ok, b, 0.0) / 10.0)
    r1 = 10.0 ** (-(np.where(ok, b, 0.0) - np.maximum(drop, 0.0) / HNR_RESPONSE) / 10.0)
    c = np.clip((r1 - r0) / (1.0 + r1), 0.0, LIMITS["noise_fraction"])
    lim = LIMITS["aperiodicity_db"]
    return c, np.clip(np.minimum(drop, 0.0), -lim, 0.0) + 0.0


def _all_outputs(v) -> np.ndarray:
    """(n, 8) float: the voice outputs given, NaN (no change) for those a shorter row leaves out."""
    v = np.atleast_2d(np.asarray(v, float))
    n_out = VOICE.n_out
    if v.shape[1] > n_out:
        raise ValueError(f"voice quality has {v.shape[1]} columns, at most {n_out} expected ({', '.join(VOICE.outputs)})")
    return np.pad(v, ((0, 0), (0, n_out - v.shape[1])), constant_values=np.nan)


def lowband_coefficients(freqs: np.ndarray) -> np.ndarray:
    """(ENVELOPE_ORDER,) change (dB) of the envelope coefficients 1–4 that a low-band slope change of 1 dB/kHz makes
    (:func:`~bayes_sfc.synthesis.world.lowband_gain_db` on an envelope with bins at ``freqs``, 0 … sr/2).

    Examples
    --------
    >>> f = np.linspace(0, 8000, 513)
    >>> c = lowband_coefficients(f)
    >>> bool(c[0] < 0)                          # it cuts the lowest band: less low-frequency power, c1 falls
    True
    """
    f = np.asarray(freqs, float)
    sr = int(round(2 * f[-1]))
    return envelope_coefficients(10.0 ** (lowband_gain_db(f, 1.0) / 10.0)[None], sr)[0]


def _slope_0_500(freqs: np.ndarray, gain_db: np.ndarray) -> np.ndarray:
    """Least-squares slope (dB/kHz) over 0–500 Hz of gains (…, bins) in dB, as ``slope_0_500`` reads a level
    spectrum (:func:`~bayes_sfc.features.voice_quality.spectral_measures`)."""
    m = np.asarray(freqs) < 500.0
    x = freqs[m] / 1000.0
    x = x - x.mean()
    return (gain_db[..., m] @ x) / float(x @ x)


def _envelope_and_slope(freqs: np.ndarray, d_env: np.ndarray, d_slope: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n,) low-band ramps (dB/kHz) and (n, ENVELOPE_ORDER) envelope-coefficient changes that together change the
    coefficients 1–4 by ``d_env`` and the envelope's slope 0–500 Hz by ``d_slope`` (NaN: not asked).

    Both measures are linear in the envelope's log gain.  A ramp ``r`` moves the coefficients by ``r u``
    (:func:`lowband_coefficients`) and the slope by ``r``; a coefficient change ``c`` moves the slope by
    ``c · w`` (the slope of its decoded gain).  So the coefficients get ``d_env − r u`` and the ramp is
    ``r = (d_slope − d_env · w) / (1 − u · w)``.  Where no coefficients are asked the ramp is the slope
    change alone and the coefficients stay.  Both are clipped to :data:`LIMITS`, the ramp by the slope change
    it makes with the coefficients held (``r (1 − u · w)``; ``u · w`` is 0.58 with four coefficients at
    16 kHz, 0.36 with three: the more coefficients, the more of the ramp they read).
    """
    f = np.asarray(freqs, float)
    sr = int(round(2 * f[-1]))
    u = lowband_coefficients(f)
    w = _slope_0_500(f, 10.0 * np.log10(envelope_gain(np.eye(ENVELOPE_ORDER), sr, 2 * (len(f) - 1))))
    has_env = np.all(np.isfinite(d_env), axis=1)
    has_slope = np.isfinite(d_slope)
    c = np.where(has_env[:, None], d_env, 0.0)
    k = 1.0 - u @ w                 # the share of a ramp's slope left once the coefficients are held
    ramp = np.where(has_slope, np.where(has_env, (np.nan_to_num(d_slope) - c @ w) / k, np.nan_to_num(d_slope)), 0.0)
    lim_r, lim_e = LIMITS["lowband_slope"], LIMITS["envelope_db"]
    # the limit bounds the slope change the ramp makes, with the coefficients held where they are asked
    lim = np.where(has_env, lim_r / k, lim_r)
    ramp = np.clip(ramp, -lim, lim)
    env = np.where(has_env[:, None], np.clip(c - ramp[:, None] * u[None], -lim_e, lim_e), 0.0)
    return ramp, env


def _bands(f: np.ndarray):
    return (f >= 50) & (f < 1000), (f >= 1000) & (f < 5000)


def alpha_change(analysis: WorldAnalysis, start: float, end: float, tilt: float) -> float:
    """Mean change (dB) of the alpha ratio of WORLD's envelope over the voiced frames in [start, end]
    under a tilt of ``tilt`` dB/octave (NaN: no voiced frame)."""
    fr = (analysis.times >= start) & (analysis.times <= end) & (analysis.f0 > 0)
    if not fr.any():
        return float("nan")
    f = analysis.freqs
    lo, hi = _bands(f)
    P = analysis.sp[fr]
    G = 10.0 ** (tilt_gain_db(f, tilt) / 10.0)
    a0 = 10 * np.log10(P[:, lo].sum(1) / P[:, hi].sum(1))
    a1 = 10 * np.log10((P * G)[:, lo].sum(1) / (P * G)[:, hi].sum(1))
    return float(np.mean(a1 - a0))


def tilt_for_alpha(analysis: WorldAnalysis, nuclei: np.ndarray, delta_alpha: np.ndarray) -> np.ndarray:
    """(n,) tilts (dB/octave) that change each nucleus's envelope alpha ratio by ``delta_alpha`` (dB).

    Solved by Brent's method within ±``LIMITS["tilt_db_per_oct"]`` (the bound where the asked change lies
    beyond it); 0 where the change is NaN or the nucleus has no voiced frame.
    """
    lim = LIMITS["tilt_db_per_oct"]
    out = np.zeros(len(nuclei))
    for i, ((a, b), d) in enumerate(zip(np.asarray(nuclei, float), np.asarray(delta_alpha, float))):
        if not np.isfinite(d) or not np.isfinite(alpha_change(analysis, a, b, 0.0)):
            continue
        f = lambda t, a=a, b=b, d=d: alpha_change(analysis, a, b, t) - d   # noqa: E731
        lo, hi = f(-lim), f(lim)          # decreasing in t: a positive tilt brightens (lower alpha ratio)
        if lo <= 0:
            out[i] = -lim
        elif hi >= 0:
            out[i] = lim
        else:
            out[i] = brentq(f, -lim, lim, xtol=1e-3)
    return out


def voice_controls(analysis: WorldAnalysis, nuclei: np.ndarray, target: np.ndarray, neutral: np.ndarray, *,
                   copy=None, copy_hnr=None) -> dict:
    """WORLD's changes per nucleus from the variant's voice-quality ``target`` and the ``neutral`` values
    (both (n, 8): alpha ratio, HNR, formant mean, envelope coefficients 1–4, slope 0–500 Hz): keywords of
    :func:`~bayes_sfc.synthesis.world.world_resynthesise` (``envelope_db``, ``lowband_slope``, ``tilt_db_per_oct``,
    ``formant_warp``, ``aperiodicity_db``, ``noise_fraction``, ``times``).

    A nucleus whose target has envelope coefficients gets them as an envelope gain and no tilt (its alpha
    ratio follows from the gain); one without gets the tilt that meets its alpha ratio.  Rows with fewer
    columns (an older layout) get no change for the outputs they lack.  The slope 0–500 Hz is rendered as
    a low-band ramp solved with the coefficients so that each gets its change (:func:`_envelope_and_slope`).
    ``copy`` (n, 8): :func:`world_copy_voice`,
    from which the HNR, the envelope and the slope are taken to the target's (default: the neutral take's
    own values; ``copy_hnr`` (n,) gives the HNR's alone)."""
    target, neutral = _all_outputs(target), _all_outputs(neutral)
    delta = target - neutral
    base = neutral.copy() if copy is None else np.where(np.isfinite(_all_outputs(copy)), _all_outputs(copy), neutral)
    if copy_hnr is not None:
        base[:, 1] = np.asarray(copy_hnr, float)
    w_lo, w_hi = LIMITS["formant_warp"]
    noise, ap = noise_for_hnr(base[:, 1], np.where(np.isfinite(neutral[:, 1]), target[:, 1], np.nan))
    slope, env = _envelope_and_slope(analysis.freqs, target[:, _ENV] - base[:, _ENV], target[:, _SLOPE] - base[:, _SLOPE])
    has_env = np.all(np.isfinite(target[:, _ENV] - base[:, _ENV]), axis=1)
    tilt = tilt_for_alpha(analysis, nuclei, np.where(has_env, np.nan, delta[:, 0]))
    return {"envelope_db": env, "lowband_slope": slope, "tilt_db_per_oct": tilt, "aperiodicity_db": ap,
            "noise_fraction": noise,
            "formant_warp": np.clip(2.0 ** (np.nan_to_num(delta[:, 2]) / 12.0), w_lo, w_hi),
            "times": np.asarray(nuclei, float).mean(axis=1)}


#: taps of :func:`tilt_filter`'s FIR (odd: a linear-phase type I filter)
TILT_TAPS = 513


def tilt_filter(y: np.ndarray, sr: int, tilt_db_per_oct: float) -> np.ndarray:
    """``y`` through a zero-phase filter whose gain is :func:`~bayes_sfc.synthesis.world.tilt_gain_db`
    (``tilt · log2(max(f, 50 Hz) / 1 kHz)`` dB): a spectral tilt on a waveform, without WORLD.

    A linear-phase FIR (:func:`scipy.signal.firwin2`, :data:`TILT_TAPS` taps) with half the gain in dB,
    run forwards and backwards (:func:`scipy.signal.filtfilt`): the gains add and the phase cancels, so
    nothing moves in time.  ``tilt_db_per_oct = 0`` returns ``y`` itself.

    Examples
    --------
    >>> sr = 16000; t = np.arange(sr) / sr
    >>> y = np.sin(2 * np.pi * 500 * t) + np.sin(2 * np.pi * 2000 * t)
    >>> z = tilt_filter(y, sr, 3.0)
    >>> spec = np.abs(np.fft.rfft(z)) / np.abs(np.fft.rfft(y)).max()
    >>> [round(float(20 * np.log10(spec[f])), 1) for f in (500, 2000)]
    [-3.0, 3.0]
    """
    y = np.asarray(y, float)
    if tilt_db_per_oct == 0:
        return y
    f = np.linspace(0.0, sr / 2.0, 257)
    gain = 10.0 ** (0.5 * tilt_gain_db(f, tilt_db_per_oct) / 20.0)
    h = firwin2(TILT_TAPS, f, gain, fs=sr)
    return filtfilt(h, [1.0], y, padlen=min(3 * TILT_TAPS, y.size - 1))
