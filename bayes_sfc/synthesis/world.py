"""WORLD vocoder backend: new f0, new timing and a smooth spectral-envelope change.

Same role as :func:`bayes_sfc.synthesis.psola.resynthesise` (Praat overlap-add),
through WORLD (``pyworld``, installed as ``pyworld-prebuilt``):

1. **analysis** on a 5 ms frame grid: f0 by DIO refined by StoneMask (default,
   fast) or Harvest (``f0_method="harvest"``, slower, more robust), spectral
   envelope by CheapTrick, aperiodicity by D4C;
2. **f0**: the target contour, given like the PSOLA path's PitchTier as points
   (times on the *original* axis, Hz), is interpolated in log-Hz at every frame
   that WORLD found voiced (held before the first / after the last point);
   unvoiced frames stay unvoiced;
3. **timing**: the output frame at new time ``t`` reads the analysis at original
   time ``warp.inverse(t)`` (:class:`~bayes_sfc.synthesis.psola.Warp`, the duration
   plan of :func:`bayes_sfc.synthesis.durations.plan_durations`); the envelope is
   interpolated between frames in log power, the aperiodicity linearly, f0 in log-Hz
   (voicing from the nearer frame).  The output lasts ``round(warp.new_total · sr)``
   samples exactly;
4. **voice quality** (optional, each given per syllable nucleus at ``times``,
   original axis, and interpolated linearly between nuclei, held outside):

   * ``envelope_db`` (n, 4): a change of the envelope's mel-cepstral coefficients
     1–4 (dB, :data:`~bayes_sfc.features.voice_quality.ENVELOPE_NAMES`), decoded
     into a smooth gain (:func:`~bayes_sfc.features.voice_quality.envelope_gain`),
     applied first;
   * ``lowband_slope`` (dB/kHz): a gain of ``s · (min(f, 500 Hz) − 500 Hz)`` dB,
     a ramp below 500 Hz and nothing above (:func:`lowband_gain_db`), which changes
     the spectral slope 0–500 Hz (H1 against the first formant's region: weaker
     in a tense voice, stronger in a lax or breathy one) by ``s``; the broad part
     of the ramp that coefficients 1–4 read is taken off ``envelope_db`` by
     :func:`bayes_sfc.synthesis.voice.voice_controls`;
   * ``tilt_db_per_oct``: a gain of ``tilt · log2(f / 1 kHz)`` dB on the envelope
     (frequencies below 50 Hz get the 50 Hz gain): positive tilts brighten;
   * ``formant_warp``: the envelope is read at ``f / α`` (α > 1 raises every
     formant by the factor α, a shorter vocal tract);
   * ``aperiodicity_db``: added to the aperiodicity in dB (capped at 0 dB):
     positive is breathier.  On real speech this barely moves a measured HNR
     (EmoDB: Praat's HNR changes by about 0.03 dB per dB), because D4C's
     aperiodicity is tens of dB down in the low bands that dominate the HNR;
   * ``noise_fraction`` c in [0, 1): that share of the periodic power at every
     frequency is made aperiodic (aperiodic power ``a² + c (1 − a²)``): a
     breathier voice whose HNR falls (:func:`bayes_sfc.synthesis.voice.noise_for_hnr`);
5. **synthesis** by WORLD;
6. **unvoiced stretches** (``unvoiced="psola"``, the default: the frames DIO finds
   unvoiced) are taken from Praat's
   overlap-add of the same take with the same f0 points and Warp
   (:func:`bayes_sfc.synthesis.psola.resynthesise`, which copies their waveform),
   cross-faded over :data:`UNVOICED_CROSSFADE` with WORLD's voiced output; the
   envelope change of item 4 is given to them as a time-varying gain.  WORLD
   re-excites fricatives, bursts and pauses with filtered noise, and that moved the
   eGeMAPS listener most (its unvoiced-segment spectral functionals and loudness
   slopes).  On EmoDB copies (own f0, no time change; the expressive takes of two
   halves of the sentences, a listener trained on the other half each) the
   listener's answers stayed unchanged on 0.68 / 0.72 of WORLD-only copies and
   0.79 / 0.69 of these; with the level matched to the original's, as conversions
   match it, 0.64 / 0.79 and 0.86 / 0.76 (``reports/voice_quality.md`` §3 has the
   report's own figure).  Also taking the voiced frames that D4C finds wholly
   aperiodic from the overlap-add made the copies worse (mean |dz| 0.53 → 0.60,
   accuracy on copies 0.67 → 0.60: cross-fades inside voiced stretches), so DIO's
   voicing decides (noise that DIO calls voiced, near its f0 floor, stays WORLD's).
   ``unvoiced="world"`` keeps WORLD's own.

Bad input is an :class:`~bayes_sfc.errors.AudioError` naming the file, never a
silent fall-back: a take shorter than :data:`MIN_DURATION`, or one where WORLD
finds fewer than :data:`MIN_VOICED_FRAMES` voiced frames or fewer than
:data:`MIN_VOICED_FRACTION` of its frames voiced (silence, noise, whisper: DIO
finds up to 15 % "voiced" frames in white noise, real EmoDB takes have 36 % or
more), cannot be vocoded (use ``--vocoder psola``).

Examples
--------
>>> import numpy as np
>>> from bayes_sfc.synthesis.world import identity_warp, world_resynthesise
>>> sr = 16000; t = np.arange(int(0.5 * sr)) / sr
>>> y = 0.3 * sum(0.6 ** k * np.sin(2 * np.pi * 140 * (k + 1) * t) for k in range(8))
>>> z = world_resynthesise(y, sr, pitch_t=[0.25], pitch_hz=[140.0], warp=identity_warp(0.5))
>>> len(z) == len(y)
True
"""

from __future__ import annotations

import logging

import numpy as np
import pyworld as pw
from scipy.signal import istft, stft

from ..errors import AudioError
from ..features.voice_quality import envelope_gain
from .psola import RAMP, Warp, resynthesise

__all__ = ["MIN_DURATION", "MIN_VOICED_FRAMES", "MIN_VOICED_FRACTION", "FRAME_PERIOD_MS", "TILT_REF_HZ", "UNVOICED_CROSSFADE", "WorldAnalysis", "identity_warp",
           "world_analyse", "envelope_change", "world_resynthesise", "tilt_gain_db",
           "lowband_gain_db", "LOWBAND_HZ"]

log = logging.getLogger(__name__)

#: Shorter takes are refused (s).
MIN_DURATION = 0.1
#: Fewer voiced WORLD frames (5 ms each) than this: refused.
MIN_VOICED_FRAMES = 10
#: Fewer voiced WORLD frames than this fraction of all frames: refused (too noisy).
MIN_VOICED_FRACTION = 0.2
FRAME_PERIOD_MS = 5.0
#: The tilt change pivots here (Hz): its gain is 0 dB at 1 kHz.
TILT_REF_HZ = 1000.0
#: width (s) of the cross-fade between WORLD's voiced output and the overlap-add's unvoiced stretches
UNVOICED_CROSSFADE = 0.01


class WorldAnalysis:
    """f0 (Hz, 0 unvoiced), spectral envelope (frames × bins, power), aperiodicity and frame times."""

    def __init__(self, f0, sp, ap, times, sr, fft_size):
        self.f0, self.sp, self.ap, self.times, self.sr, self.fft_size = f0, sp, ap, times, sr, fft_size

    @property
    def freqs(self) -> np.ndarray:
        return np.arange(self.sp.shape[1]) * self.sr / self.fft_size


def identity_warp(total: float) -> Warp:
    """A :class:`Warp` that changes nothing (one segment stretched by 1).

    Examples
    --------
    >>> float(identity_warp(1.0).forward(0.5))
    0.5
    """
    return Warp([RAMP, total - RAMP], [1.0], total)


def world_analyse(y: np.ndarray, sr: int, *, f0_floor: float = 60.0, f0_ceil: float = 600.0,
                  f0_method: str = "dio", path=None) -> WorldAnalysis:
    """WORLD analysis of a mono take; :class:`AudioError` (naming ``path``) when it cannot be vocoded."""
    y = np.ascontiguousarray(np.asarray(y, dtype=np.float64))
    name = "the take" if path is None else "it"
    if y.ndim != 1:
        raise AudioError(path, "WORLD needs mono audio")
    dur = len(y) / float(sr)
    if dur < MIN_DURATION:
        raise AudioError(path, f"too short for WORLD analysis: {1000 * dur:.0f} ms, at least "
                               f"{1000 * MIN_DURATION:.0f} ms needed (use --vocoder psola?)")
    if not np.all(np.isfinite(y)):
        raise AudioError(path, "audio holds NaN or infinite samples")
    f0_floor = float(max(f0_floor, 40.0))
    f0_ceil = float(min(max(f0_ceil, f0_floor * 2), sr / 4))
    if f0_method == "harvest":
        f0, t = pw.harvest(y, sr, f0_floor=f0_floor, f0_ceil=f0_ceil, frame_period=FRAME_PERIOD_MS)
    elif f0_method == "dio":
        f0, t = pw.dio(y, sr, f0_floor=f0_floor, f0_ceil=f0_ceil, frame_period=FRAME_PERIOD_MS)
        f0 = pw.stonemask(y, f0, t, sr)
    else:
        raise ValueError(f"f0_method must be 'dio' or 'harvest', got {f0_method!r}")
    nv = int(np.sum(f0 > 0))
    need = max(MIN_VOICED_FRAMES, int(np.ceil(MIN_VOICED_FRACTION * len(f0))))
    if nv < need:
        raise AudioError(path, f"WORLD found {nv} voiced frame(s) of {len(f0)} in {name} (at least {need} needed): "
                               "silence, noise or whisper cannot be vocoded (use --vocoder psola?)")
    fft_size = pw.get_cheaptrick_fft_size(sr, f0_floor)
    sp = pw.cheaptrick(y, f0, t, sr, f0_floor=f0_floor, fft_size=fft_size)
    ap = pw.d4c(y, f0, t, sr, fft_size=fft_size)
    return WorldAnalysis(f0, sp, ap, t, int(sr), fft_size)


def tilt_gain_db(freqs: np.ndarray, tilt_db_per_oct: float) -> np.ndarray:
    """Gain (dB) of a tilt change: ``tilt · log2(max(f, 50) / 1000)``.

    Examples
    --------
    >>> tilt_gain_db(np.array([500.0, 1000.0, 2000.0]), 3.0).tolist()
    [-3.0, 0.0, 3.0]
    """
    return float(tilt_db_per_oct) * np.log2(np.maximum(np.asarray(freqs, float), 50.0) / TILT_REF_HZ)


#: the low-band slope control's corner (Hz): its ramp gain is zero from here up
LOWBAND_HZ = 500.0


def lowband_gain_db(freqs: np.ndarray, slope_db_per_khz: float) -> np.ndarray:
    """Gain (dB) of a low-band slope change: ``s · (min(f, 500) − 500) / 1000``.

    Examples
    --------
    >>> lowband_gain_db(np.array([0.0, 250.0, 500.0, 2000.0]), 40.0).tolist()
    [-20.0, -10.0, 0.0, 0.0]
    """
    return float(slope_db_per_khz) * (np.minimum(np.asarray(freqs, float), LOWBAND_HZ) - LOWBAND_HZ) / 1000.0


def _per_frame(values, times, at: np.ndarray, default: float) -> np.ndarray:
    """A per-nucleus change (scalar or at ``times``) at every frame time ``at`` (linear, held outside)."""
    if values is None:
        return np.full(len(at), default)
    v = np.atleast_1d(np.asarray(values, float)).ravel()
    if v.size == 1:
        return np.full(len(at), float(v[0]))
    if times is None:
        raise ValueError("a per-nucleus change needs its times (nucleus centres, original axis)")
    tt = np.asarray(times, float).ravel()
    if tt.shape != v.shape:
        raise ValueError(f"times has {tt.size} values but the change has {v.size}")
    o = np.argsort(tt)
    return np.interp(at, tt[o], v[o])


def envelope_change(sp: np.ndarray, sr: int, u: np.ndarray, times, envelope_db) -> np.ndarray:
    """``sp`` (frames at original times ``u``) times the gain of a per-nucleus envelope-coefficient change
    ``envelope_db`` ((n, K) at ``times``, or (K,) for every frame), interpolated between nuclei."""
    d = np.asarray(envelope_db, float)
    if d.ndim == 1:
        d = d[None]
    per = np.column_stack([_per_frame(d[:, k] if len(d) > 1 else d[0, k], times, u, 0.0) for k in range(d.shape[1])])
    return sp * envelope_gain(per, sr, 2 * (sp.shape[1] - 1))


def _voice_changes(sp: np.ndarray, ap: np.ndarray, f: np.ndarray, u: np.ndarray, times, *, tilt_db_per_oct=None,
                   formant_warp=None, aperiodicity_db=None, noise_fraction=None, envelope_db=None,
                   lowband_slope=None) -> tuple[np.ndarray, np.ndarray]:
    """The envelope ``sp`` and aperiodicity ``ap`` (frames at original times ``u``, bins at ``f`` Hz) with the
    voice-quality changes of :func:`world_resynthesise` (module docstring, item 4) applied."""
    if envelope_db is not None:
        sp = envelope_change(sp, int(round(f[1] * 2 * (len(f) - 1))), u, times, envelope_db)
    if lowband_slope is not None:
        slope = _per_frame(lowband_slope, times, u, 0.0)
        sp = sp * 10.0 ** (slope[:, None] * lowband_gain_db(f, 1.0)[None] / 10.0)
    if tilt_db_per_oct is not None:
        tilt = _per_frame(tilt_db_per_oct, times, u, 0.0)
        sp = sp * 10.0 ** (tilt[:, None] * np.log2(np.maximum(f, 50.0) / TILT_REF_HZ)[None] / 10.0)
    if formant_warp is not None:
        alpha = _per_frame(formant_warp, times, u, 1.0)
        if np.any(alpha <= 0):
            raise ValueError("formant warp factors must be positive")
        logs = np.log(sp)
        for j in np.flatnonzero(np.abs(alpha - 1.0) > 1e-6):
            logs[j] = np.interp(f / alpha[j], f, logs[j])
        sp = np.exp(logs)
    if aperiodicity_db is not None:
        d = _per_frame(aperiodicity_db, times, u, 0.0)
        ap = np.minimum(ap * 10.0 ** (d[:, None] / 20.0), 1.0)
    if noise_fraction is not None:
        c = _per_frame(noise_fraction, times, u, 0.0)
        if np.any((c < 0) | (c >= 1)):
            raise ValueError("noise fractions must lie in [0, 1)")
        p = np.clip(ap, 0.0, 1.0) ** 2
        ap = np.sqrt(p + c[:, None] * (1.0 - p))
    return sp, ap


def world_resynthesise(y: np.ndarray, sr: int, *, pitch_t, pitch_hz, warp: Warp, tilt_db_per_oct=None,
                       formant_warp=None, aperiodicity_db=None, noise_fraction=None, envelope_db=None, lowband_slope=None,
                       times=None,
                       f0_floor: float = 60.0,
                       f0_ceil: float = 600.0, f0_method: str = "dio", path=None,
                       analysis: WorldAnalysis | None = None, unvoiced: str = "psola",
                       praat_seed: int = 0) -> np.ndarray:
    # over 60 lines: a 39-line docstring (every keyword); the body (~35 lines) is one WORLD analysis-modification-synthesis pass
    """WORLD resynthesis of ``y`` with a new f0 contour, the Warp and optional envelope changes.

    Parameters
    ----------
    y, sr : the take (mono) and its rate
    pitch_t, pitch_hz : target pitch points (original times, Hz); empty keeps WORLD's own f0
    warp : Warp
        Original → new time (:func:`identity_warp` for none).
    tilt_db_per_oct, formant_warp, aperiodicity_db, noise_fraction : (n,) or scalar, optional
        Changes per syllable nucleus (see the module docstring), at ``times``.
    envelope_db : (n, 3) or (3,), optional
        The change of the envelope's mel-cepstral coefficients per nucleus (dB), at ``times``.
    lowband_slope : (n,) or scalar, optional
        The change of the spectral slope 0–500 Hz per nucleus (dB/kHz; :func:`lowband_gain_db`), at ``times``.
    times : (n,) nucleus times (original axis), needed when a change has several values
    f0_floor, f0_ceil : analysis pitch range (Hz)
    f0_method : {"dio", "harvest"}
    path : file named in errors
    analysis : WorldAnalysis, optional
        Reuse an analysis of ``y`` (the same take rendered several times).
    unvoiced : {"psola", "world"}
        Where the unvoiced stretches come from (module docstring, item 6).
    praat_seed : int
        Seed of Praat's overlap-add (``unvoiced="psola"``; seeded so that the same call gives the same
        samples, as WORLD's own synthesis does).

    Returns
    -------
    (round(warp.new_total · sr),) float array

    Raises
    ------
    AudioError
        Too short, or no voicing WORLD can use (:func:`world_analyse`).

    Examples
    --------
    >>> sr = 16000; t = np.arange(int(0.6 * sr)) / sr
    >>> y = 0.3 * sum(0.6 ** k * np.sin(2 * np.pi * 120 * (k + 1) * t) for k in range(8))
    >>> w = Warp([0.1, 0.5], [1.5], 0.6)
    >>> len(world_resynthesise(y, sr, pitch_t=[], pitch_hz=[], warp=w)) == round(w.new_total * sr)
    True
    """
    if unvoiced not in ("psola", "world"):
        raise ValueError(f"unvoiced must be 'psola' or 'world', got {unvoiced!r}")
    a = analysis if analysis is not None else world_analyse(y, sr, f0_floor=f0_floor, f0_ceil=f0_ceil,
                                                              f0_method=f0_method, path=path)
    fp = FRAME_PERIOD_MS / 1000.0
    n_out = int(round(warp.new_total * sr))
    t_new = np.arange(int(np.ceil(n_out / (sr * fp))) + 1) * fp
    u = np.clip(warp.inverse(t_new), 0.0, a.times[-1])
    sp, ap, voiced, f0 = _frames_at(a, u, pitch_t, pitch_hz)
    # per-frame voice-quality changes
    sp_in = sp
    sp, ap = _voice_changes(sp, ap, a.freqs, u, times, tilt_db_per_oct=tilt_db_per_oct, formant_warp=formant_warp,
                            aperiodicity_db=aperiodicity_db, noise_fraction=noise_fraction, envelope_db=envelope_db,
                            lowband_slope=lowband_slope)
    ap = np.clip(ap, 1e-6, 1.0)
    out = pw.synthesize(np.ascontiguousarray(f0), np.ascontiguousarray(sp), np.ascontiguousarray(ap), sr,
                        FRAME_PERIOD_MS)
    if len(out) < n_out:
        out = np.concatenate([out, np.zeros(n_out - len(out))])
    out = np.asarray(out[:n_out], float)
    if unvoiced == "psola":
        ola = _overlap_add(y, sr, a, pitch_t, pitch_hz, warp, n_out, floor=max(f0_floor, 40.0), ceiling=f0_ceil,
                           praat_seed=praat_seed)
        if sp is not sp_in:         # the same envelope change on the unvoiced stretches
            ola = _frame_gain(ola, sr, t_new, sp / np.maximum(sp_in, 1e-30))
        out = _keep_unvoiced(out, ola, t_new, voiced, sr)
    return out


def _frames_at(a: WorldAnalysis, u: np.ndarray, pitch_t, pitch_hz):
    """The analysis read at original times ``u`` (item 3 of the module docstring): envelope (log-power
    interpolation), aperiodicity (linear), voicing (nearer frame) and the target f0 (log-Hz, 0 unvoiced)."""
    fp = FRAME_PERIOD_MS / 1000.0
    pos = u / fp
    i0 = np.clip(np.floor(pos).astype(int), 0, len(a.times) - 1)
    i1 = np.clip(i0 + 1, 0, len(a.times) - 1)
    w1 = np.clip(pos - i0, 0.0, 1.0)[:, None]
    logsp = np.log(np.maximum(a.sp, 1e-30))
    sp = np.exp((1 - w1) * logsp[i0] + w1 * logsp[i1])
    ap = (1 - w1) * a.ap[i0] + w1 * a.ap[i1]
    near = np.where(w1[:, 0] < 0.5, i0, i1)
    voiced = a.f0[near] > 0
    pt = np.asarray(pitch_t, float).ravel()
    ph = np.asarray(pitch_hz, float).ravel()
    if pt.size:
        ok = np.isfinite(ph) & (ph > 0)
        o = np.argsort(pt[ok])
        f0 = np.exp(np.interp(u, pt[ok][o], np.log(ph[ok][o])))
    else:
        lf = np.where(a.f0 > 0, np.log(np.maximum(a.f0, 1e-6)), np.nan)
        vt = np.flatnonzero(a.f0 > 0)
        f0 = np.exp(np.interp(pos, vt, lf[vt]))
    return sp, ap, voiced, np.where(voiced, f0, 0.0)


def _overlap_add(y: np.ndarray, sr: int, a: WorldAnalysis, pitch_t, pitch_hz, warp: Warp, n_out: int, *,
                 floor: float, ceiling: float, praat_seed: int) -> np.ndarray:
    """Praat's overlap-add of ``y`` with the target f0 points (WORLD's own f0 where none is given) and the Warp,
    ``n_out`` samples long: where the unvoiced stretches come from (module docstring, item 6)."""
    pt = np.asarray(pitch_t, float).ravel()
    ph = np.asarray(pitch_hz, float).ravel()
    good = np.isfinite(ph) & (ph > 0)
    qt, qh = (pt[good], ph[good]) if good.any() else (a.times[a.f0 > 0], a.f0[a.f0 > 0])
    ola = resynthesise(y, sr, pitch_t=qt, pitch_hz=qh, warp=warp, floor=floor, ceiling=ceiling,
                       praat_seed=praat_seed)
    return np.concatenate([ola, np.zeros(max(0, n_out - len(ola)))])[:n_out]


#: STFT length (s) of :func:`_frame_gain`
GAIN_WINDOW = 0.032


def _frame_gain(y: np.ndarray, sr: int, frame_t: np.ndarray, gain: np.ndarray) -> np.ndarray:
    """``y`` with a time-varying power ``gain`` (frames at ``frame_t`` × WORLD's bins) applied in the STFT
    domain (:func:`scipy.signal.stft`, Hann window of :data:`GAIN_WINDOW`, hop of one WORLD frame): the
    voice-quality change of the envelope, given to the overlap-add's unvoiced stretches too."""
    hop = int(round(FRAME_PERIOD_MS / 1000.0 * sr))
    n = int(2 ** np.ceil(np.log2(GAIN_WINDOW * sr)))
    f, t, Z = stft(y, fs=sr, nperseg=n, noverlap=n - hop, boundary="even", padded=True)
    fw = np.linspace(0.0, sr / 2.0, gain.shape[1])
    j = np.clip(np.searchsorted(frame_t, t), 0, len(frame_t) - 1)
    g = np.sqrt(np.stack([np.interp(f, fw, gain[i]) for i in j], axis=1))
    _, z = istft(Z * g, fs=sr, nperseg=n, noverlap=n - hop, boundary=True)
    return np.concatenate([z, np.zeros(max(0, len(y) - len(z)))])[:len(y)]


def _keep_unvoiced(voiced_out: np.ndarray, unvoiced_out: np.ndarray, frame_t: np.ndarray, voiced: np.ndarray,
                   sr: int) -> np.ndarray:
    """``voiced_out`` where the output frames (times ``frame_t``) are voiced, ``unvoiced_out`` elsewhere,
    cross-faded over :data:`UNVOICED_CROSSFADE`."""
    t = np.arange(len(voiced_out)) / sr
    m = np.interp(t, frame_t, voiced.astype(float))
    k = max(1, int(round(UNVOICED_CROSSFADE * sr)))
    m = np.clip(np.convolve(m, np.ones(k) / k, mode="same"), 0.0, 1.0)
    return m * voiced_out + (1.0 - m) * unvoiced_out
