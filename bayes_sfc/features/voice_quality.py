"""Voice-quality features per syllable nucleus: spectral tilt, H1–H2, HNR, formants.

One row per nucleus, :data:`VQ_NAMES` columns:

========================  ======================================================
name                      definition
========================  ======================================================
``alpha_ratio_db``        energy 50–1000 Hz minus energy 1–5 kHz (dB)
``hammarberg_db``         max level 0–2 kHz minus max level 2–5 kHz (dB)
``slope_0_500``           least-squares slope of the level spectrum 0–500 Hz (dB/kHz)
``slope_500_1500``        same over 500–1500 Hz (dB/kHz)
``h1_h2_db``              level of the 1st minus the 2nd harmonic (dB, uncorrected
                          for formants), peaks searched within ±10 % of f0 and 2·f0
``hnr_db``                harmonics-to-noise ratio, Praat ``To Harmonicity (cc)``
``f1_hz`` … ``f3_hz``     Burg formants (Praat ``To Formant (burg)``)
``env_c1_db`` … ``_c4_db``  the envelope's low-order mel cepstrum (dB): WORLD's
                          CheapTrick envelope at the voiced frames (the Praat
                          track's times and f0), coded by
                          :func:`pyworld.code_spectral_envelope` on
                          :data:`ENVELOPE_DIMS` mel-spaced points, coefficients
                          1 … :data:`ENVELOPE_ORDER` (0, the level, is energy's)
========================  ======================================================

Every value is the mean over the nucleus's **voiced frames** (Praat's pitch
track, 10 ms), spectral levels in dB averaged over frames.  Spectral measures use
a Hann-windowed frame (at least 3 periods of the frame's f0, 30 ms at least)
around each voiced frame, zero-padded FFT.  A nucleus shorter than
:data:`MIN_NUCLEUS` or with fewer than :data:`MIN_VOICED_FRAMES` voiced frames is
masked: its row is NaN and its mask False (HNR and formants separately masked
where Praat leaves them undefined).

Why Praat (parselmouth) and not openSMILE's low-level descriptors: the features
must sit on the project's syllable nuclei and on the *same* voicing decisions as
the melody features (the project's Praat pitch track), so that a masked f0 and a
masked voice quality agree; openSMILE's LLDs use their own pitch tracker and
voicing, are smoothed over 3 frames (``sma3``) and are only exposed per frame,
not per segment.  Praat is also the instrument the converted takes are measured
with, so what WORLD renders is read back with the same ruler.  openSMILE stays
the field's standard for the take-level listener
(:mod:`bayes_sfc.evaluation.egemaps_listener`).

Why the envelope cepstrum is WORLD's and not Praat's MFCC: it is what the WORLD
backend renders (:func:`envelope_gain` decodes a change of these coefficients
into a smooth gain on the envelope, the exact inverse of the coding, which is
linear in log power), so a target and its rendering share one definition.  The
coefficients describe the envelope's broad shape (tilt, the balance of the
formant regions) that the alpha ratio and the formant mean summarise only in
part; eGeMAPS's MFCC 1–4 read the same shape.

Examples
--------
>>> import numpy as np
>>> sr = 16000; t = np.arange(int(0.4 * sr)) / sr
>>> y = sum(0.6 ** k * np.sin(2 * np.pi * 150 * (k + 1) * t) for k in range(20)) * 0.1
>>> X, names = voice_quality_features(y, sr, [(0.1, 0.3)], (75.0, 500.0))
>>> X.shape, names[4]
((1, 13), 'h1_h2_db')
>>> bool(abs(X[0, 4] - 20 * np.log10(1 / 0.6)) < 0.5)
True
"""

from __future__ import annotations

import logging
from typing import Sequence

import numpy as np
import parselmouth
import pyworld as pw
from parselmouth.praat import call

from ..corpus.audio import load_audio
from ..errors import InputError
from .acoustic import PitchTrack, measure_pitch
from .align import align_syllables

__all__ = ["VQ_NAMES", "ENVELOPE_NAMES", "ENVELOPE_DIMS", "ENVELOPE_ORDER", "envelope_coefficients", "envelope_gain",
           "MIN_NUCLEUS", "MIN_VOICED_FRAMES", "voice_quality_features", "spectral_measures",
           "utterance_voice_quality", "paired_differential"]

log = logging.getLogger(__name__)

#: the envelope's mel-cepstral coefficients kept (1 … ENVELOPE_ORDER): four, as eGeMAPS reads MFCC 1–4.  On
#: EmoDB the oracle of ``report voice-model`` section 6 (53 takes), rendering the real takes' own coefficients,
#: was recognised by the eGeMAPS listener 0.49 of the time with coefficients 1–3, 0.60 with 1–4 and 0.57 with
#: 1–6 (a probe that changed this constant; the order is not a run-time option); the report regenerated with
#: four (and the low-band ramp's limit set on its net slope change) gives 0.58
ENVELOPE_ORDER = 4
ENVELOPE_NAMES = tuple(f"env_c{k}_db" for k in range(1, ENVELOPE_ORDER + 1))
VQ_NAMES = ("alpha_ratio_db", "hammarberg_db", "slope_0_500", "slope_500_1500", "h1_h2_db", "hnr_db",
            "f1_hz", "f2_hz", "f3_hz") + ENVELOPE_NAMES
#: mel-spaced points of WORLD's envelope coding (:func:`pyworld.code_spectral_envelope`)
ENVELOPE_DIMS = 24
#: CheapTrick's f0 floor for the envelope, the WORLD backend's (:func:`bayes_sfc.synthesis.world.world_analyse`)
ENVELOPE_F0_FLOOR = 60.0
#: dB per neper of power: WORLD codes the natural log of the power envelope
DB_PER_NEPER = 10.0 / np.log(10.0)
#: Nuclei shorter than this (s) are masked.
MIN_NUCLEUS = 0.03
#: Nuclei with fewer voiced pitch frames than this are masked.
MIN_VOICED_FRAMES = 2
#: FFT length of the spectral measures (zero padding).
NFFT = 4096


def _db(p):
    return 10.0 * np.log10(np.maximum(p, 1e-20))


def spectral_measures(frame: np.ndarray, sr: float, f0: float) -> np.ndarray:
    """Alpha ratio, Hammarberg index, the two slopes and H1–H2 of one frame (Hann window applied here).

    Examples
    --------
    >>> sr = 16000; t = np.arange(640) / sr
    >>> y = np.sin(2 * np.pi * 200 * t) + 0.5 * np.sin(2 * np.pi * 400 * t)
    >>> round(float(spectral_measures(y, sr, 200.0)[4]), 1)
    6.0
    """
    x = np.asarray(frame, float) * np.hanning(len(frame))
    n = max(NFFT, int(2 ** np.ceil(np.log2(len(x)))))
    p = np.abs(np.fft.rfft(x, n)) ** 2
    f = np.fft.rfftfreq(n, 1.0 / sr)
    L = _db(p)

    def band(a, b):
        return (f >= a) & (f < b)

    alpha = _db(p[band(50, 1000)].sum()) - _db(p[band(1000, 5000)].sum())
    hamm = L[band(0, 2000)].max() - L[band(2000, 5000)].max()
    slopes = []
    for a, b in ((0, 500), (500, 1500)):
        m = band(a, b)
        slopes.append(float(np.polyfit(f[m] / 1000.0, L[m], 1)[0]))
    h = []
    for k in (1, 2):
        m = band(0.9 * k * f0, 1.1 * k * f0)
        h.append(L[m].max() if m.any() else np.nan)
    return np.array([alpha, hamm, slopes[0], slopes[1], h[0] - h[1]])


def envelope_coefficients(sp: np.ndarray, sr: int) -> np.ndarray:
    """(frames, :data:`ENVELOPE_ORDER`) mel-cepstral coefficients 1 … ENVELOPE_ORDER (dB) of WORLD power
    envelopes ``sp`` (frames × bins).

    Examples
    --------
    >>> sp = np.ones((2, 513))
    >>> envelope_coefficients(sp, 16000).round(6).tolist()
    [[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]
    """
    sp = np.ascontiguousarray(np.atleast_2d(np.asarray(sp, np.float64)))
    return pw.code_spectral_envelope(np.maximum(sp, 1e-30), int(sr), ENVELOPE_DIMS)[:, 1:1 + ENVELOPE_ORDER] * DB_PER_NEPER


def envelope_gain(delta_db: np.ndarray, sr: int, fft_size: int) -> np.ndarray:
    """(frames, fft_size // 2 + 1) power gains that change :func:`envelope_coefficients` by ``delta_db``
    (frames, ENVELOPE_ORDER): the decoding of that change alone (WORLD's coding is linear in log power, so
    gain × envelope codes to the envelope's coefficients plus ``delta_db``, to about 1e-4 dB).

    Examples
    --------
    >>> g = envelope_gain(np.array([[1.0, 0.0, 0.0, 0.0]]), 16000, 1024)
    >>> bool(g[0, 0] > 1.0 > g[0, -1])             # c1 > 0: more low-frequency power (darker)
    True
    >>> sp = np.exp(np.random.default_rng(0).normal(0, 0.3, (1, 513)))
    >>> d = envelope_coefficients(sp * g, 16000) - envelope_coefficients(sp, 16000)
    >>> np.allclose(d, [[1.0, 0.0, 0.0, 0.0]], atol=1e-3)   # up to the coding's interpolation
    True
    """
    d = np.atleast_2d(np.asarray(delta_db, float))
    coded = np.zeros((d.shape[0], ENVELOPE_DIMS))
    coded[:, 1:1 + d.shape[1]] = d / DB_PER_NEPER
    return pw.decode_spectral_envelope(np.ascontiguousarray(coded), int(sr), int(fft_size))


def _envelope_rows(y: np.ndarray, sr: float, times: np.ndarray, f0: np.ndarray) -> np.ndarray:
    """:func:`envelope_coefficients` of CheapTrick envelopes at ``times`` with Praat's ``f0`` there."""
    fft_size = pw.get_cheaptrick_fft_size(int(sr), ENVELOPE_F0_FLOOR)
    sp = pw.cheaptrick(np.ascontiguousarray(y, dtype=np.float64), np.ascontiguousarray(f0, dtype=np.float64),
                       np.ascontiguousarray(times, dtype=np.float64), int(sr), f0_floor=ENVELOPE_F0_FLOOR,
                       fft_size=fft_size)
    return envelope_coefficients(sp, int(sr))


def _pitch(snd, pitch_track_or_params):
    if isinstance(pitch_track_or_params, PitchTrack):
        return pitch_track_or_params
    floor, ceiling = pitch_track_or_params
    return measure_pitch(snd, floor=float(floor), ceiling=float(ceiling))


def voice_quality_features(y: np.ndarray, sr: float, nuclei: Sequence[tuple[float, float]], pitch_track_or_params,
                           *, max_formant: float = 5500.0, path=None) -> tuple[np.ndarray, tuple[str, ...]]:
    # over 60 lines: a 30-line docstring (every measure and its Praat call); the body (~50 lines) is one loop over nuclei filling the measures
    """Voice-quality features of each nucleus of one take (see module docstring).

    Parameters
    ----------
    y : (N,) samples
    sr : sample rate (Hz)
    nuclei : (n, 2) nucleus start/end times (s)
    pitch_track_or_params : PitchTrack or (floor, ceiling)
        The take's Praat pitch track (:func:`bayes_sfc.features.acoustic.measure_pitch`,
        its voiced frames define where voice quality is measured), or the pitch range
        to measure one with.
    max_formant : float
        Praat's formant ceiling (5000 Hz suits male voices, 5500 female; 5500 default).
    path : optional
        File named in errors.

    Returns
    -------
    X : (n, len(VQ_NAMES)) array, NaN where masked
    names : tuple of str

    Examples
    --------
    >>> sr = 16000; rng = np.random.default_rng(0)
    >>> X, _ = voice_quality_features(0.1 * rng.standard_normal(sr // 2), sr, [(0.1, 0.3)], (75.0, 500.0))
    >>> bool(np.isnan(X).all())                # noise: no voiced frame, masked
    True
    """
    y = np.asarray(y, float)
    nuc = np.asarray(nuclei, float).reshape(-1, 2)
    out = np.full((len(nuc), len(VQ_NAMES)), np.nan)
    if len(nuc) == 0:
        return out, VQ_NAMES
    if y.ndim != 1 or len(y) == 0:
        raise InputError(path, "voice quality needs a non-empty mono signal")
    snd = parselmouth.Sound(y, sampling_frequency=float(sr))
    tr = _pitch(snd, pitch_track_or_params)
    floor = 75.0 if hasattr(pitch_track_or_params, "f0") else float(pitch_track_or_params[0])
    try:
        harm = call(snd, "To Harmonicity (cc)", 0.01, max(floor, 40.0), 0.1, 1.0)
        formant = call(snd, "To Formant (burg)", 0.0, 5.0, float(max_formant), 0.025, 50.0)
    except parselmouth.PraatError as e:
        first = next((ln.strip() for ln in str(e).splitlines() if ln.strip()), "Praat error")
        raise InputError(path, f"voice-quality analysis failed ({first})") from None
    hv = np.asarray(harm.values, float)[0]
    ht = np.asarray(harm.xs(), float)
    for i, (a, b) in enumerate(nuc):
        if b - a < MIN_NUCLEUS:
            continue
        sel = (tr.times >= a) & (tr.times <= b) & tr.voiced
        if int(sel.sum()) < MIN_VOICED_FRAMES:
            continue
        rows = []
        for t, f0 in zip(tr.times[sel], tr.f0[sel]):
            half = 0.5 * max(3.0 / f0, 0.03)
            i0, i1 = int(round((t - half) * sr)), int(round((t + half) * sr))
            if i0 < 0 or i1 > len(y) or i1 - i0 < 16:
                continue
            fr = y[i0:i1]
            if not np.any(fr):
                continue
            rows.append(spectral_measures(fr, sr, f0))
        if rows:
            out[i, :5] = np.nanmean(np.asarray(rows), axis=0)
        hs = (ht >= a) & (ht <= b) & (hv > -199.0)
        if hs.any():
            out[i, 5] = float(hv[hs].mean())
        for k in range(3):
            vals = [call(formant, "Get value at time", k + 1, float(t), "Hertz", "Linear") for t in tr.times[sel]]
            vals = np.array([v for v in vals if v is not None and np.isfinite(v)], float)
            if vals.size:
                out[i, 6 + k] = float(vals.mean())
        out[i, 9:] = _envelope_rows(y, sr, tr.times[sel], tr.f0[sel]).mean(axis=0)
    return out, VQ_NAMES


def utterance_voice_quality(utt, *, pitch_range: tuple[float, float], max_formant: float = 5500.0
                            ) -> np.ndarray:
    """:func:`voice_quality_features` of an :class:`~bayes_sfc.corpus.model.Utterance` (reads its audio)."""
    y, sr = load_audio(utt.audio)
    nuc = [(s.nucleus_phone.start, s.nucleus_phone.end) for s in utt.syllables]
    return voice_quality_features(y, sr, nuc, pitch_range, max_formant=max_formant, path=utt.audio)[0]


def paired_differential(fs, k: int, *, neutral: int | None = None) -> np.ndarray:
    """Expressive − neutral voice quality of take ``k`` of a feature set with ``vq``, syllable by syllable.

    The paired neutral take is the first neutral take (by take label) of the same
    actor and sentence; syllables are aligned by their text with
    :func:`bayes_sfc.features.align.align_syllables`.  NaN where either is
    masked.  Raises :class:`InputError` when the set has no ``vq`` array or the
    take has no paired neutral take.
    """
    if "vq" not in fs.arrays:
        raise InputError(None, "the feature set has no voice-quality arrays (extract with --voice-quality)")
    u = fs.utterances[k]
    if neutral is None:
        cands = sorted((v["take"], j) for j, v in enumerate(fs.utterances)
                       if v["style"] == fs.neutral_style and v["actor"] == u["actor"]
                       and v["sentence"] == u["sentence"])
        if not cands:
            raise InputError(None, f"take {u['id']!r} has no neutral take of the same actor and sentence")
        neutral = cands[0][1]
    vq = np.where(fs.arrays["vq_mask"], fs.arrays["vq"], np.nan)
    e = vq[fs.utterance_slice(k)]
    n = vq[fs.utterance_slice(neutral)]
    idx = align_syllables(fs.utterances[k].get("syllables") or list(range(len(e))),
                          fs.utterances[neutral].get("syllables") or list(range(len(n))))
    return e - n[idx]
