"""Acoustic prosodic features per syllable (SPEC §1): melody, rhythm, energy.

Melody
    Praat's autocorrelation pitch (``To Pitch (ac)``, 10 ms).  The pitch range is
    set per actor in two passes (De Looze & Hirst): a first pass at 60–700 Hz over
    all the actor's takes gives the quartiles, the second uses
    ``[0.75·q25, 1.5·q75]``... widened to ``2.5·q75`` so that aroused styles are
    not clipped.  f0 is expressed in semitones re the actor's **register**, the
    median f0 of the voiced frames of the actor's neutral takes (all takes if the
    actor has none).  Each syllable is stylised by a polynomial fit (degree ≤ 2,
    :class:`numpy.polynomial.Polynomial`) of its nucleus's voiced frames, read at
    20 / 50 / 80 % of the nucleus.  A point is **masked** (NaN, mask False) when
    the nucleus has fewer than ``min_voiced`` voiced frames or when the point lies
    outside the voiced frames' span (no extrapolation).  Before the fit, frames of
    a **pitch-halving or -doubling error** are dropped (:func:`continuous_frames`):
    the nucleus's voiced frames are cut into stretches wherever two consecutive
    ones differ by more than ``jump_st`` (6 st, half an octave), and a stretch whose
    median lies more than ``jump_st`` from the longest stretch's is left out.

Rhythm
    ``C = (Δ − Δ') / Δ'`` with ``Δ' = (1 − r)·Σ d̄(p) + r·D`` (r = 0.6, D = 0.19 s),
    ``d̄(p)`` the mean duration of phone ``p`` over the corpus's takes
    (``phone_means="all"``, as in the article, or ``"neutral"``), and Δ the
    syllable's duration plus the pause that follows it.

Energy
    ``10·log10(Σ y² / |y|)`` dB over the nucleus samples (``energy_db``), and the
    same re the actor's register energy, the median nucleus energy of the actor's
    neutral takes (``energy``), so that recording levels cancel across actors.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Mapping, Sequence

import numpy as np
import parselmouth
from parselmouth.praat import call

from ..corpus.inventory import get_inventory
from ..corpus.model import Corpus, Utterance
from ..errors import AudioError, InputError
from .ramps import ramps

__all__ = ["POINTS", "AcousticSettings", "PitchTrack", "measure_pitch", "stylise_f0", "nucleus_energy",
           "continuous_frames", "pitch_range", "rhythm_coefficients", "phone_means", "UtteranceFeatures",
           "utterance_features"]

#: Where every contour is read: at 20 / 50 / 80 % of a nucleus (acoustic) or a syllable (visual).
#: The one definition: the visual features, the models, synthesis and the synthetic corpus import it.
POINTS = (0.2, 0.5, 0.8)
#: Bounds (Hz) of any pitch range set from quartiles (:func:`pitch_range`).
PITCH_RANGE_LIMITS = (40.0, 1000.0)


@dataclass(frozen=True)
class AcousticSettings:
    """Parameters of the acoustic feature extraction (saved in provenance)."""

    time_step: float = 0.01
    first_pass_floor: float = 50.0
    first_pass_ceiling: float = 700.0
    floor_factor: float = 0.75
    ceiling_factor: float = 2.5
    min_voiced: int = 3
    poly_degree: int = 2
    jump_st: float = 6.0
    r: float = 0.6
    D: float = 0.19
    phone_means: str = "all"
    points: tuple = POINTS

    def as_dict(self) -> dict:
        d = asdict(self)
        d["points"] = list(self.points)
        return d

    @classmethod
    def from_dict(cls, d: Mapping | None) -> "AcousticSettings":
        """Settings saved by :meth:`as_dict` (e.g. a model's ``acoustic_settings``): missing keys take
        the defaults, unknown keys are ignored."""
        names = {f.name for f in fields(cls)}
        kw = {k: v for k, v in (d or {}).items() if k in names}
        if "points" in kw:
            kw["points"] = tuple(kw["points"])
        return cls(**kw)


def pitch_range(f0_voiced, settings: AcousticSettings = AcousticSettings()) -> tuple[float, float]:
    """Pitch floor and ceiling (Hz) from voiced f0 values (De Looze & Hirst, see the module docstring).

    ``[floor_factor·q25, ceiling_factor·q75]`` kept within :data:`PITCH_RANGE_LIMITS`; used for an
    actor's corpus range (:func:`bayes_sfc.features.extract.pitch_ranges`) and a neutral take being
    converted (:func:`bayes_sfc.synthesis.convert.load_neutral`).
    """
    q25, q75 = np.percentile(f0_voiced, [25, 75])
    lo, hi = PITCH_RANGE_LIMITS
    return float(max(lo, settings.floor_factor * q25)), float(min(hi, settings.ceiling_factor * q75))


@dataclass(frozen=True)
class PitchTrack:
    """Frame times (s) and f0 (Hz; 0 where unvoiced) of one take."""

    times: np.ndarray
    f0: np.ndarray

    @property
    def voiced(self) -> np.ndarray:
        return self.f0 > 0


#: Periods of the pitch floor in Praat's analysis window (``To Pitch (ac)``): a sound must last that long.
PERIODS_PER_WINDOW = 3.0


def measure_pitch(sound, *, floor: float, ceiling: float, time_step: float = 0.01, path=None) -> PitchTrack:
    """Praat ``To Pitch (ac)`` with default thresholds and the given range.

    Raises :class:`~bayes_sfc.errors.AudioError` naming ``path`` for a sound too
    short for the analysis window (``PERIODS_PER_WINDOW / floor`` s, 60 ms at
    50 Hz) or any other Praat failure, instead of Praat's own message.
    """
    need = PERIODS_PER_WINDOW / floor
    if sound.duration < need:
        raise AudioError(path, f"too short for pitch analysis: {1000 * sound.duration:.0f} ms, "
                               f"at least {1000 * need:.0f} ms needed (pitch floor {floor:g} Hz)")
    try:
        pitch = call(sound, "To Pitch (ac)", time_step, floor, 15, "no", 0.03, 0.45, 0.01, 0.35, 0.14, ceiling)
    except parselmouth.PraatError as e:
        first = next((ln.strip() for ln in str(e).splitlines() if ln.strip()), "Praat error")
        raise AudioError(path, f"pitch analysis failed ({first})") from None
    f0 = np.asarray(pitch.selected_array["frequency"], dtype=float)
    return PitchTrack(times=np.asarray(pitch.xs(), dtype=float), f0=f0)


def continuous_frames(st: np.ndarray, *, jump_st: float = AcousticSettings.jump_st) -> np.ndarray:
    """Which of a nucleus's voiced f0 values (semitones, time order) belong to its main voiced stretch.

    The values are cut into stretches wherever two consecutive ones differ by more
    than ``jump_st``; the longest stretch (the first of equals) is the reference, and
    a stretch is kept when its median lies within ``jump_st`` of the reference's.
    f0 moves at most ~1–2 st per 10 ms frame, and Praat's halving/doubling errors
    and isolated spurious frames sit 10–20 st off, so half an octave separates them.
    (Praat's ``Kill octave jumps`` shifts frames by whole octaves towards a running
    mean; several of the spurious frames seen on EmoDB sit 17–20 st off, not a whole
    octave, and it works on the whole track, so it is not used here.)  ``jump_st=inf`` keeps all.

    Examples
    --------
    >>> continuous_frames(np.array([-5.1, 12.3, 12.6, 12.7, 13.5, 13.9]))
    array([False,  True,  True,  True,  True,  True])
    >>> continuous_frames(np.array([9.0, 9.9, 11.0, -0.5, -0.4, 11.1, 10.4])).astype(int)
    array([1, 1, 1, 0, 0, 1, 1])
    """
    st = np.asarray(st, dtype=float)
    if st.size < 2 or not np.isfinite(jump_st):
        return np.ones(st.size, dtype=bool)
    piece = np.concatenate([[0], np.cumsum(np.abs(np.diff(st)) > jump_st)])
    counts = np.bincount(piece)
    ref = np.median(st[piece == np.argmax(counts)])
    medians = np.array([np.median(st[piece == k]) for k in range(counts.size)])
    return np.abs(medians - ref)[piece] <= jump_st


def stylise_f0(track: PitchTrack, t0: float, t1: float, ref_hz: float, *, settings: AcousticSettings
               ) -> np.ndarray:
    """Three f0 values (semitones re ``ref_hz``) at 20/50/80 % of ``[t0, t1]``; NaN where masked.

    Examples
    --------
    >>> t = np.arange(0, 1, 0.01); tr = PitchTrack(t, np.full(t.size, 200.0))
    >>> stylise_f0(tr, 0.2, 0.4, 100.0, settings=AcousticSettings()).round(3)
    array([12., 12., 12.])
    """
    sel = (track.times >= t0) & (track.times <= t1) & track.voiced
    out = np.full(len(settings.points), np.nan)
    tt = track.times[sel]
    st = 12.0 * np.log2(track.f0[sel] / ref_hz)
    keep = continuous_frames(st, jump_st=settings.jump_st)
    tt, st = tt[keep], st[keep]
    n = tt.size
    if n < settings.min_voiced or t1 <= t0:
        return out
    deg = min(settings.poly_degree, n - 1)
    poly = np.polynomial.Polynomial.fit(tt, st, deg)
    at = t0 + np.asarray(settings.points) * (t1 - t0)
    ok = (at >= tt[0] - settings.time_step) & (at <= tt[-1] + settings.time_step)
    out[ok] = poly(at[ok])
    return out


def nucleus_energy(y: np.ndarray, sr: int, t0: float, t1: float) -> float:
    """``10·log10(mean(y²))`` in dB over ``[t0, t1]`` (−120 dB for digital silence)."""
    a = max(0, int(round(t0 * sr)))
    b = min(len(y), max(a + 1, int(round(t1 * sr))))
    seg = y[a:b]
    if seg.size == 0:
        return float("nan")
    return float(10.0 * np.log10(max(np.mean(seg * seg), 1e-12)))


def phone_means(utts: Sequence[Utterance]) -> dict[str, float]:
    """Mean duration (s) of each (inventory-normalised) phone label over ``utts``."""
    sums: dict[str, list[float]] = {}
    for u in utts:
        inv = get_inventory(u.inventory)
        for s in u.syllables:
            for p in s.phones:
                sums.setdefault(inv.normalise(p.label), []).append(p.duration)
    return {k: float(np.mean(v)) for k, v in sorted(sums.items())}


def rhythm_coefficients(utt: Utterance, means: dict[str, float], *, r: float = AcousticSettings.r,
                        D: float = AcousticSettings.D
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Lengthening coefficient C of each syllable, and the expected durations Δ'."""
    inv = get_inventory(utt.inventory)
    exp = np.array([(1 - r) * sum(means[inv.normalise(p.label)] for p in s.phones) + r * D
                    for s in utt.syllables])
    dur = np.array([s.duration + s.pause_after for s in utt.syllables])
    return dur / exp - 1.0, exp


@dataclass
class UtteranceFeatures:
    """Per-syllable acoustic features of one take (arrays of length n_syllables)."""

    f0: np.ndarray            # (n, 3) semitones re register, NaN where masked
    energy_db: np.ndarray     # (n,)
    C: np.ndarray             # (n,)
    expected: np.ndarray      # (n,) Δ' in s
    duration: np.ndarray      # (n,) syllable duration without pause, s
    pause_after: np.ndarray   # (n,)
    nucleus: np.ndarray       # (n, 2) nucleus start/end, s
    bounds: np.ndarray        # (n, 2) syllable start/end, s
    ramps: np.ndarray         # (n, 3)
    n_voiced_frames: int


def utterance_features(utt: Utterance, y: np.ndarray, sr: int, track: PitchTrack, ref_hz: float,
                       means: dict[str, float], *, settings: AcousticSettings) -> UtteranceFeatures:
    """All acoustic features of one take, given its samples and pitch track.

    Raises :class:`InputError` naming the audio when no frame of the take is voiced.
    """
    nv = int(track.voiced.sum())
    if nv == 0:
        raise AudioError(utt.audio, "no voiced frame in the whole take: f0 cannot be measured "
                                    "(silence, noise or whisper?)")
    n = utt.n_syllables
    nuc = np.array([[s.nucleus_phone.start, s.nucleus_phone.end] for s in utt.syllables])
    f0 = np.stack([stylise_f0(track, a, b, ref_hz, settings=settings) for a, b in nuc]) if n else np.zeros((0, 3))
    en = np.array([nucleus_energy(y, sr, a, b) for a, b in nuc])
    C, exp = rhythm_coefficients(utt, means, r=settings.r, D=settings.D)
    return UtteranceFeatures(
        f0=f0, energy_db=en, C=C, expected=exp,
        duration=np.array([s.duration for s in utt.syllables]),
        pause_after=np.array([s.pause_after for s in utt.syllables]),
        nucleus=nuc, bounds=np.array([[s.start, s.end] for s in utt.syllables]),
        ramps=ramps(n), n_voiced_frames=nv)


def check_corpus(corpus: Corpus) -> None:
    if len(corpus) == 0:
        raise InputError(None, f"corpus {corpus.name!r} holds no utterances")
