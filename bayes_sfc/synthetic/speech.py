"""Speech side of the embedded corpus: eSpeak neutral takes and PSOLA transforms.

* :func:`synthesize_neutral` runs Praat's SpeechSynthesizer (eSpeak), in a fresh
  process per voice, and returns the 16 kHz neutral audio with its phone and word
  intervals.
* :class:`Warp` is the piecewise-constant time stretch of an expressive take:
  the Praat DurationTier (two points 1 ms apart at every syllable boundary) and
  its exact integral, used both for the audio and for the TextGrid.
* :func:`transform` does the PSOLA resynthesis (new PitchTier and DurationTier,
  Praat's overlap-add) and the per-syllable energy gain.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SAMPLE_RATE", "ESPEAK_RATE", "LEAD_SILENCE", "AUDIO_SCALE", "RAMP", "CROSSFADE",
           "NeutralSpeech", "synthesize_neutral", "neutral_pitch", "Warp",
           "gain_curve", "nucleus_energy_db", "seed_praat", "transform"]

#: Sampling rate of the corpus audio (eSpeak's 44.1 kHz output is resampled).
SAMPLE_RATE = 16000
ESPEAK_RATE = 44100
#: Silence put before eSpeak's output (eSpeak starts speaking at once), seconds.
LEAD_SILENCE = 0.2
#: Constant gain applied to every take (eSpeak peaks near 0.75): headroom for
#: the louder styles, so that no sample clips in 16-bit PCM.
AUDIO_SCALE = 0.4
#: Width of the DurationTier's step between two syllables (two points this far apart).
RAMP = 0.001
#: Width of the raised-cosine crossfade of the energy gain across syllable boundaries.
CROSSFADE = 0.02
#: Analysis settings of Praat's pitch and Manipulation (time step, floor, ceiling).  The
#: floor is 50 Hz because male1 (register about 90 Hz) goes down to about 60 Hz in the
#: low attitudes.
PITCH_STEP, PITCH_FLOOR, PITCH_CEILING = 0.01, 50.0, 600.0

_PUNCT = " \t\n\"'«»“”.,;:!?…()[]"


@dataclass(frozen=True)
class NeutralSpeech:
    """A neutral take: 16 kHz samples and intervals ``(start, end, label)`` in seconds."""

    samples: np.ndarray
    phones: tuple[tuple[float, float, str], ...]
    words: tuple[tuple[float, float, str], ...]

    @property
    def duration(self) -> float:
        return len(self.samples) / SAMPLE_RATE


def _to_neutral(y: np.ndarray, rate: float, xmin: float, tiers: dict) -> NeutralSpeech:
    """Lead silence, resampling to 16 kHz and scaling of one eSpeak output."""
    from scipy.signal import resample_poly

    if int(round(rate)) != ESPEAK_RATE:
        raise RuntimeError(f"eSpeak produced {rate} Hz audio, expected {ESPEAK_RATE}")
    names = {n.strip().lower(): n for n in tiers}
    if "phoneme" not in names or "word" not in names:
        raise RuntimeError(f"the SpeechSynthesizer TextGrid lacks a phoneme or word tier ({', '.join(tiers)})")
    lead = int(round(LEAD_SILENCE * ESPEAK_RATE))
    y16 = resample_poly(np.concatenate([np.zeros(lead), y]), 160, 441) * AUDIO_SCALE
    phones = tuple((a - xmin + LEAD_SILENCE, b - xmin + LEAD_SILENCE, lab.strip())
                   for a, b, lab in tiers[names["phoneme"]] if b - a > 1e-9 and lab.strip())
    words = []
    for a, b, lab in tiers[names["word"]]:
        w = lab.strip(_PUNCT)
        if b - a > 1e-9 and w:
            words.append((a - xmin + LEAD_SILENCE, b - xmin + LEAD_SILENCE, w))
    return NeutralSpeech(samples=y16, phones=phones, words=tuple(words))


def synthesize_neutral(jobs: dict[str, list[str]]) -> dict[str, list[NeutralSpeech]]:
    """eSpeak's renderings of ``{voice: [text, ...]}``, each voice in a fresh process.

    eSpeak inside Praat carries state from one synthesis to the next (the same
    text comes out up to ~1 % longer or shorter depending on what came before),
    so each voice's sentences are synthesised in order by a fresh Python
    process (:mod:`bayes_sfc.synthetic._espeak_worker`): the output is then the
    same on every run, and the first k sentences do not depend on later ones.

    Each result has 200 ms of silence put before it (eSpeak starts speaking at
    once), is resampled from 44.1 to 16 kHz and scaled by :data:`AUDIO_SCALE`.
    Phone labels are kept as eSpeak writes them (IPA, ``ə-`` for reduced
    vowels); eSpeak's empty intervals (between words, at the end) are pauses and
    are left out of ``phones`` (the TextGrid writer fills gaps with empty
    intervals).  Word labels lose their surrounding punctuation.
    """
    import json
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    worker = Path(__file__).with_name("_espeak_worker.py")
    out: dict[str, list[NeutralSpeech]] = {}
    with tempfile.TemporaryDirectory(prefix="bayes_sfc_espeak_") as tmp:
        procs = {}
        for voice, texts in jobs.items():
            path = Path(tmp) / f"{voice}.npz"
            p = subprocess.Popen([sys.executable, str(worker), str(path)], stdin=subprocess.PIPE,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE)
            procs[voice] = (p, path, json.dumps({"voice": voice, "texts": list(texts)}).encode("utf-8"))
        for voice, (p, path, payload) in procs.items():
            _, err = p.communicate(payload)
            if p.returncode != 0:
                raise RuntimeError(f"eSpeak worker for voice {voice!r} failed: "
                                   f"{err.decode('utf-8', 'replace').strip()[-2000:]}")
            with np.load(path, allow_pickle=False) as z:
                out[voice] = [_to_neutral(z[f"samples_{k}"], float(z[f"rate_{k}"]), float(z[f"xmin_{k}"]),
                                          json.loads(str(z[f"tiers_{k}"])))
                              for k in range(len(jobs[voice]))]
    return out


def seed_praat(seed: int | None) -> None:
    """Seed Praat's random generator (its overlap-add draws random numbers), or unseed it with ``None``."""
    from parselmouth.praat import run

    if seed is None:
        run("random_initializeSafelyAndUnpredictably ()\n")
    else:
        run(f"random_initializeWithSeedUnsafelyButPredictably ({int(seed)})\n")


def _sound(samples: np.ndarray):
    import parselmouth

    return parselmouth.Sound(np.asarray(samples, dtype=float), sampling_frequency=float(SAMPLE_RATE))


def neutral_pitch(samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Voiced frames ``(times, f0_hz)`` of Praat's To Pitch (ac) every 10 ms."""
    p = _sound(samples).to_pitch_ac(time_step=PITCH_STEP, pitch_floor=PITCH_FLOOR, pitch_ceiling=PITCH_CEILING)
    f = np.asarray(p.selected_array["frequency"], dtype=float)
    t = np.asarray(p.xs(), dtype=float)
    v = f > 0
    return t[v], f[v]


class Warp:
    """Piecewise-constant time stretch (neutral time ``u`` -> expressive time ``t``).

    Syllable ``i`` together with the pause that follows it occupies
    ``[bounds[i], bounds[i + 1])`` of neutral time and is stretched by
    ``factors[i]``; time before ``bounds[0]`` and after ``bounds[-1]`` is not
    stretched.  As a Praat DurationTier this is two points :data:`RAMP` apart
    around every boundary; :meth:`forward` integrates exactly that tier
    (piecewise-linear, held constant outside its points), so TextGrid times
    and the PSOLA output agree.
    """

    def __init__(self, bounds, factors, total: float):
        bounds = np.asarray(bounds, dtype=float)
        factors = np.asarray(factors, dtype=float)
        if len(bounds) != len(factors) + 1:
            raise ValueError("need one more boundary than factors")
        h = 0.5 * RAMP
        if bounds[0] - h < 0 or bounds[-1] + h > total or np.any(np.diff(bounds) <= RAMP):
            raise ValueError("syllable boundaries must lie inside (0, total) and more than 1 ms apart")
        levels = np.concatenate([[1.0], factors, [1.0]])
        pt, pk = [], []
        for j, b in enumerate(bounds):
            pt += [b - h, b + h]
            pk += [levels[j], levels[j + 1]]
        self.total = float(total)
        self.points_t = np.asarray(pt)
        self.points_k = np.asarray(pk)
        # knots of the piecewise-linear factor over [0, total] and its cumulative integral
        kt = np.concatenate([[0.0], self.points_t, [self.total]])
        kk = np.concatenate([[self.points_k[0]], self.points_k, [self.points_k[-1]]])
        self._kt, self._kk = kt, kk
        seg = np.diff(kt) * 0.5 * (kk[:-1] + kk[1:])
        self._cum = np.concatenate([[0.0], np.cumsum(seg)])

    @property
    def new_total(self) -> float:
        return float(self._cum[-1])

    def forward(self, u) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        kt, kk, cum = self._kt, self._kk, self._cum
        j = np.clip(np.searchsorted(kt, u, side="right") - 1, 0, len(kt) - 2)
        d = u - kt[j]
        slope = (kk[j + 1] - kk[j]) / np.maximum(kt[j + 1] - kt[j], 1e-15)
        return cum[j] + kk[j] * d + 0.5 * slope * d * d

    def inverse(self, t) -> np.ndarray:
        """Neutral time of expressive time ``t`` (exact outside the 1 ms ramps, within µs inside)."""
        grid = np.union1d(np.linspace(0.0, self.total, int(self.total / 0.001) + 2), self._kt)
        return np.interp(np.asarray(t, dtype=float), self.forward(grid), grid)

    def duration_tier(self):
        from parselmouth.praat import call

        dt = call("Create DurationTier", "stretch", 0.0, self.total)
        for t, k in zip(self.points_t, self.points_k):
            call(dt, "Add point", float(t), float(k))
        return dt


def gain_curve(n_samples: int, bounds_t, gains_db) -> np.ndarray:
    """Per-sample linear gain: ``10^(g_i/20)`` over syllable segment i.

    ``bounds_t`` (n + 1 times, expressive seconds) delimit the n syllable
    segments; the first gain holds before the first segment and the last after
    the last.  Between two segments the gain crosses over with a raised cosine
    :data:`CROSSFADE` wide, centred on the boundary.
    """
    g = 10.0 ** (np.asarray(gains_db, dtype=float) / 20.0)
    t = np.arange(n_samples) / SAMPLE_RATE
    out = np.full(n_samples, g[0])
    half = 0.5 * CROSSFADE
    for b, step in zip(np.asarray(bounds_t)[1:-1], np.diff(g)):
        lo = int(np.searchsorted(t, b - half))
        hi = int(np.searchsorted(t, b + half))
        out[hi:] += step
        s = (t[lo:hi] - (b - half)) / CROSSFADE
        out[lo:hi] += step * 0.5 * (1.0 - np.cos(np.pi * s))
    return out


def nucleus_energy_db(samples: np.ndarray, starts, ends) -> np.ndarray:
    """``10 log10(mean(y^2))`` over each interval (sample indices rounded to the nearest)."""
    i0 = np.rint(np.asarray(starts) * SAMPLE_RATE).astype(int)
    i1 = np.maximum(np.rint(np.asarray(ends) * SAMPLE_RATE).astype(int), i0 + 1)
    c = np.concatenate([[0.0], np.cumsum(np.asarray(samples, dtype=float) ** 2)])
    i0, i1 = np.clip(i0, 0, len(samples)), np.clip(i1, 0, len(samples))
    mean = (c[i1] - c[i0]) / np.maximum(i1 - i0, 1)
    return 10.0 * np.log10(np.maximum(mean, 1e-20))


def transform(samples: np.ndarray, pitch_t: np.ndarray, pitch_hz: np.ndarray, warp: Warp,
              f0_points_t: np.ndarray, f0_delta_st: np.ndarray, seg_bounds_t: np.ndarray,
              energy_db: np.ndarray, nuclei_neutral: tuple, nuclei_expressive: tuple,
              iterations: int = 3, praat_seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """PSOLA resynthesis of a neutral take with new pitch and durations, then the energy gain.

    PSOLA changes the energy by itself (lowering f0 by 3 st costs about 1 dB, and
    a few nuclei lose several dB), so the per-syllable gain is set to make each
    nucleus's energy (:func:`nucleus_energy_db`) exceed the neutral one by
    exactly ``energy_db``: ``gain = energy_db - (E_psola - E_neutral)``, refined
    by a few passes that also absorb the crossfades.

    Parameters
    ----------
    samples : neutral 16 kHz audio
    pitch_t, pitch_hz : voiced pitch frames of the neutral take (neutral time)
    warp : the duration change
    f0_points_t, f0_delta_st : melody deltas (semitones) at times of the *expressive* take,
        linearly interpolated between the points and held constant outside them; the
        PitchTier gets one point per voiced neutral frame, at the frame's neutral time
    seg_bounds_t : (n + 1,) syllable segment boundaries in expressive time
    energy_db : (n,) per-syllable energy deltas in dB
    nuclei_neutral, nuclei_expressive : (starts, ends) of the vocalic nuclei in each take
    praat_seed : int, optional
        Seed of Praat's random generator for this resynthesis: Praat's
        overlap-add draws random numbers, so without it the output changes
        from run to run.

    Returns
    -------
    y : the expressive audio
    gain_db : (n,) the per-syllable gains applied to the PSOLA output
    """
    from parselmouth.praat import call

    if praat_seed is not None:
        seed_praat(praat_seed)
    snd = _sound(samples)
    manip = call(snd, "To Manipulation", PITCH_STEP, PITCH_FLOOR, PITCH_CEILING)
    # A Manipulation's PitchTier lives on the *original* time axis (Praat applies the
    # DurationTier afterwards: a pitch step put at 0.4 s comes out at 0.8 s under a
    # uniform stretch of 2), so the points stay at the neutral frame times; the delta
    # is read at the frames' stretched times, where the expressive nuclei are.
    tier = call("Create PitchTier", "expressive", 0.0, warp.total)
    delta = np.interp(warp.forward(pitch_t), f0_points_t, f0_delta_st)
    hz = pitch_hz * 2.0 ** (delta / 12.0)
    for t, f in zip(pitch_t, hz):
        call(tier, "Add point", float(t), float(f))
    call([tier, manip], "Replace pitch tier")
    call([warp.duration_tier(), manip], "Replace duration tier")
    out = call(manip, "Get resynthesis (overlap-add)")
    y = np.asarray(out.values, dtype=float).mean(axis=0)
    target = nucleus_energy_db(samples, *nuclei_neutral) + np.asarray(energy_db, dtype=float)
    gain = np.asarray(energy_db, dtype=float).copy()
    for _ in range(iterations):
        gain = gain + (target - nucleus_energy_db(y * gain_curve(len(y), seg_bounds_t, gain), *nuclei_expressive))
    return y * gain_curve(len(y), seg_bounds_t, gain), gain
