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

import json
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.signal import resample_poly

from ..synthesis import psola as _psola
from ..synthesis.psola import RAMP, Warp, seed_praat  # noqa: F401  (re-exported)
from ..synthesis.voice import tilt_filter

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


def _sound(samples: np.ndarray):
    return _psola.sound(samples, SAMPLE_RATE)


def neutral_pitch(samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Voiced frames ``(times, f0_hz)`` of Praat's To Pitch (ac) every 10 ms."""
    p = _sound(samples).to_pitch_ac(time_step=PITCH_STEP, pitch_floor=PITCH_FLOOR, pitch_ceiling=PITCH_CEILING)
    f = np.asarray(p.selected_array["frequency"], dtype=float)
    t = np.asarray(p.xs(), dtype=float)
    v = f > 0
    return t[v], f[v]


def gain_curve(n_samples: int, bounds_t, gains_db) -> np.ndarray:
    """:func:`bayes_sfc.synthesis.psola.gain_curve` at the corpus rate."""
    return _psola.gain_curve(n_samples, SAMPLE_RATE, bounds_t, gains_db, crossfade=CROSSFADE)


def nucleus_energy_db(samples: np.ndarray, starts, ends) -> np.ndarray:
    """:func:`bayes_sfc.synthesis.psola.nucleus_energy_db` at the corpus rate."""
    return _psola.nucleus_energy_db(samples, SAMPLE_RATE, starts, ends)


def transform(samples: np.ndarray, pitch_t: np.ndarray, pitch_hz: np.ndarray, warp: Warp,
              f0_points_t: np.ndarray, f0_delta_st: np.ndarray, seg_bounds_t: np.ndarray,
              energy_db: np.ndarray, nuclei_neutral: tuple, nuclei_expressive: tuple,
              iterations: int = 3, praat_seed: int | None = None,
              tilt_db_per_oct: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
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
    tilt_db_per_oct : float
        A spectral tilt applied to the PSOLA output before the energy gain
        (:func:`bayes_sfc.synthesis.voice.tilt_filter`; 0: none, the default corpus).

    Returns
    -------
    y : the expressive audio
    gain_db : (n,) the per-syllable gains applied to the PSOLA output
    """
    # The PitchTier points stay at the neutral frame times (a Manipulation's PitchTier is on
    # the original time axis); the delta is read at the frames' stretched times, where the
    # expressive nuclei are.
    delta = np.interp(warp.forward(pitch_t), f0_points_t, f0_delta_st)
    hz = pitch_hz * 2.0 ** (delta / 12.0)
    y = _psola.resynthesise(samples, SAMPLE_RATE, pitch_t=pitch_t, pitch_hz=hz, warp=warp, time_step=PITCH_STEP,
                            floor=PITCH_FLOOR, ceiling=PITCH_CEILING, praat_seed=praat_seed)
    y = tilt_filter(y, SAMPLE_RATE, tilt_db_per_oct)
    target = nucleus_energy_db(samples, *nuclei_neutral) + np.asarray(energy_db, dtype=float)
    return _psola.match_energy(y, SAMPLE_RATE, seg_bounds_t=seg_bounds_t, target_db=target, nuclei=nuclei_expressive,
                               gain0_db=energy_db, iterations=iterations, crossfade=CROSSFADE)
