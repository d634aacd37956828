"""Generation of the embedded "exercises in style" corpus (SPEC §4).

:func:`generate_corpus` writes a plain directory corpus (readable by
:func:`bayes_sfc.corpus.directory.read_directory_corpus`)::

    manifest.csv                       one row per take
    <actor>_<sentence>_<style>.wav     16 kHz mono, 16-bit PCM
    <actor>_<sentence>_<style>.TextGrid  tiers "words" and "phones" (eSpeak's IPA labels,
                                       empty intervals for pauses)
    <actor>_<sentence>_<style>.csv     motion, 30 fps: "time" then the channels of
                                       :data:`~bayes_sfc.synthetic.prototypes.MOTION_CHANNELS`
    prototypes.json                    the ground truth (schema below)
    README.md                          what the corpus is, in words and tables

The same seed (and package version) gives byte-identical files.

How a take is made
------------------
*Neutral*: Praat's SpeechSynthesizer (eSpeak, ``French (France)``, voice
``Male1`` or ``Female1``) says the sentence; 200 ms of silence is put before it,
the audio is resampled from 44.1 to 16 kHz and scaled by 0.4 (headroom).  eSpeak
inside Praat carries state from one synthesis to the next, so each voice's
sentences are synthesised in id order by a fresh process
(:func:`bayes_sfc.synthetic.speech.synthesize_neutral`).

*Expressive*: the neutral audio is transformed with Praat's PSOLA
(Manipulation, overlap-add) by the style's prototype for the actor plus noise
(:mod:`bayes_sfc.synthetic.prototypes`):

* rhythm: syllable i with the pause that follows it is stretched by
  ``k_i = 1 + deltaC_i * Δ'_i / Δ_i`` so that its lengthening coefficient
  ``C = (Δ - Δ') / Δ'`` (SPEC §1; ``Δ' = 0.4 Σ d̄(p) + 0.6 * 0.19 s``) grows by
  ``deltaC_i``.  ``d̄(p)`` is the mean duration of phone ``p`` (labels
  normalised by the ``fr-ipa`` inventory, so ``ə-`` counts as ``ə``) over *all*
  takes of the generated corpus, neutral and expressive, which depends on the
  stretches themselves: the ``k`` are found by fixed-point iteration over the
  corpus's timings.  Pauses before the first and after the last syllable are
  not stretched.  The stretch is a DurationTier with two points 1 ms apart at
  every boundary; the TextGrid's times are its exact integral.
* melody: every voiced 10 ms frame of the neutral pitch (Praat To Pitch (ac),
  50-600 Hz) is multiplied by ``2 ** (delta / 12)``, ``delta`` interpolated
  linearly between the 20/50/80 % points of the expressive nuclei (held before
  the first and after the last) at the frame's stretched time.  The PitchTier
  point stays at the frame's *neutral* time: a Manipulation's PitchTier is on
  the original time axis, Praat applies the DurationTier after it.
* energy: the resynthesised audio of syllable segment i (the syllable and its
  following pause) is multiplied by a gain with a 20 ms raised-cosine crossfade
  across segment boundaries.  PSOLA alone changes nucleus energies (by about
  -1 dB for -3 st, by several dB on a few nuclei), so the gain is not
  ``deltaE_i`` itself but ``deltaE_i`` minus what PSOLA changed, refined over
  three passes: the written take's nucleus energy ``10 log10(mean(y^2))`` is
  the neutral one plus ``deltaE_i`` (to 0.01 dB).  The gains are stored as
  ``energy_gain_db``.

Praat's overlap-add draws random numbers; Praat's generator is seeded from the
take's key before each resynthesis (and left unpredictable again afterwards).
What an analysis measures on the written files still deviates a little from the
applied deltas for the melody (PSOLA and pitch tracking: 95 % of nuclei within
0.4 st); ``deltaC_realised`` records the rhythm as the written TextGrids give it.

prototypes.json (``schema_version`` 1)
--------------------------------------
``schema``, ``schema_version``
    ``"bayes_sfc.synthetic.prototypes"`` and 1.
``generator``
    ``package_version``, ``seed``, ``n_sentences``, ``parselmouth_version``, ``praat_version``.
``constants``
    ``sample_rate``, ``fps``, ``lead_silence``, ``audio_scale``, ``nucleus_points``,
    ``melody_final_weights``, ``rhythm_r`` (0.6), ``rhythm_D`` (0.19), ``phone_key``,
    ``duration_ramp``, ``energy_crossfade``, ``pitch_analysis`` (settings of the
    neutral pitch and the Manipulation), ``blink`` (``duration``, ``closing``,
    ``min_interval``), ``position`` (how x and final are defined).
``noise``
    The noise sds (see :data:`~bayes_sfc.synthetic.prototypes.NOISE`).
``actors``
    Per actor: ``voice``, ``description``, ``factors`` (melody, rhythm, energy,
    motion, blink_interval), ``register_hz`` (median f0 of its neutral takes).
``styles``
    Per style, unscaled: ``description``, ``melody``/``rhythm``/``energy``
    (``offset``, ``slope``, ``final``), ``motion`` (channel: ``offset``, ``slope``),
    ``blinks`` (``mean_interval``, ``sd_interval``).
``prototypes``
    Per style and actor, the same parameters scaled by the actor's factors.
``sentences``
    Per sentence id: ``text``, ``n_syllables`` (as found), ``syllables`` (their phones).
``motion_channels``
    ``head``, ``upper``, ``lower`` channel lists (the CSV's column order).
``phone_mean_durations``
    The final ``d̄(p)`` (seconds) from the written TextGrids.
``takes``
    Per take id (``<actor>_<sentence>_<style>``): ``actor``, ``style``, ``sentence``,
    ``n_syllables``, ``duration`` (s), ``blink_onsets`` (s), ``C`` (per-syllable
    lengthening coefficient of the written take).  Expressive takes add, per
    syllable: ``f0_delta_st`` (n × 3, applied), ``f0_delta_st_prototype``,
    ``f0_take_offset_st``; ``deltaC`` (applied), ``deltaC_prototype``,
    ``deltaC_realised``, ``stretch`` (k); ``energy_delta_db`` (applied),
    ``energy_delta_db_prototype``, ``energy_gain_db`` (the gain put on the PSOLA
    output to reach it); ``motion_delta`` and ``motion_delta_prototype``
    (channel: n values) and ``motion_offset_noise`` (channel: value).
"""

from __future__ import annotations

import csv
import io
import json
import re
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import parselmouth
import soundfile as sf

from .. import __version__
from ..corpus.inventory import get_inventory
from ..corpus.model import Phone, Word
from ..corpus.syllabify import syllabify
from ..corpus.textgrid import write_textgrid
from ..errors import InputError
from ..features.acoustic import AcousticSettings
from ..features.voice_quality import voice_quality_features
from ..io import atomic_dir, atomic_write_text, jsonable
from ..progress import bar as _bar
from ..seeds import praat_seed
from ..synthesis.voice import tilt_filter
from . import motion as mo
from . import speech as sp
from .prototypes import (ACTORS, BLINK_CLOSING, BLINK_DURATION, BLINK_MIN_INTERVAL, FINAL_WEIGHTS,
                         HEAD_CHANNELS, LOWER_CHANNELS, NEUTRAL, NOISE, NUCLEUS_POINTS, STYLES,
                         UPPER_CHANNELS, VOICE_FACTORS, VOICE_TILT_TAKE_SD, VOICE_TILTS, acoustic_prototype,
                         motion_prototype, voice_tilt_prototype)
from .readme import corpus_readme
from .sentences import SENTENCES, Sentence

__all__ = ["generate_corpus", "load_prototypes", "PROTOTYPES_SCHEMA", "PROTOTYPES_SCHEMA_VERSION",
           "RHYTHM_R", "RHYTHM_D"]

PROTOTYPES_SCHEMA = "bayes_sfc.synthetic.prototypes"
PROTOTYPES_SCHEMA_VERSION = 1
#: The rhythm rule's r and D (s): those of the feature extraction (:class:`AcousticSettings`).
RHYTHM_R = AcousticSettings.r
RHYTHM_D = AcousticSettings.D
#: Bounds on the stretch factor of a syllable (never reached by the shipped prototypes).
STRETCH_MIN, STRETCH_MAX = 0.5, 3.0

_FR = get_inventory("fr-ipa")
_STREAMS = {"acoustic": 0, "motion": 1, "blinks": 2, "base": 3, "praat": 4, "voice": 5}


# ----------------------------------------------------------------------------- randomness
def _key(s: str) -> int:
    return zlib.crc32(s.encode("utf-8"))


def take_rng(seed: int, actor: str, sentence: str, style: str, stream: str) -> np.random.Generator:
    """Generator for one take and purpose, keyed by names (adding a sentence changes no other draw)."""
    ss = np.random.SeedSequence(int(seed), spawn_key=(_key(actor), _key(sentence), _key(style), _STREAMS[stream]))
    return np.random.default_rng(ss)


# ----------------------------------------------------------------------------- planning
@dataclass
class _Base:
    """One actor saying one sentence neutrally."""

    actor: str
    sentence: Sentence
    speech: sp.NeutralSpeech
    phones: tuple  # (start, end, label) covering [0, duration], pauses with ""
    syllable_texts: list
    bounds: np.ndarray  # (n + 1,) syllable segment boundaries
    ph_key: list  # normalised label of every syllable phone
    ph_start: np.ndarray
    ph_end: np.ndarray
    ph_syl: np.ndarray
    nuc_start: np.ndarray
    nuc_end: np.ndarray
    pitch_t: np.ndarray
    pitch_hz: np.ndarray

    @property
    def n(self) -> int:
        return len(self.bounds) - 1


@dataclass
class _Take:
    id: str
    actor: str
    style: str
    base: _Base
    f0: np.ndarray | None = None
    f0_proto: np.ndarray | None = None
    f0_offset: float = 0.0
    dC: np.ndarray | None = None
    dC_proto: np.ndarray | None = None
    dE: np.ndarray | None = None
    dE_proto: np.ndarray | None = None
    motion: dict = field(default_factory=dict)
    motion_proto: dict = field(default_factory=dict)
    motion_noise: dict = field(default_factory=dict)
    k: np.ndarray | None = None
    warp: sp.Warp | None = None
    tilt: float = 0.0          # spectral tilt, dB/octave (a corpus with voice quality only)
    tilt_proto: float = 0.0

    @property
    def expressive(self) -> bool:
        return self.style != NEUTRAL


def _fill_pauses(intervals, total: float) -> tuple:
    out, t = [], 0.0
    for a, b, lab in sorted(intervals):
        if a > t + 1e-9:
            out.append((t, a, ""))
        out.append((a, b, lab))
        t = b
    if total > t + 1e-9:
        out.append((t, total, ""))
    return tuple(out)


def _make_base(actor: str, sentence: Sentence, speech: sp.NeutralSpeech) -> _Base:
    phones = _fill_pauses(speech.phones, speech.duration)
    P = [Phone(lab, a, b) for a, b, lab in phones]
    W = [Word(lab, a, b) for a, b, lab in speech.words]
    syls, dropped = syllabify(P, _FR, words=W)
    if dropped or not syls:
        raise RuntimeError(f"eSpeak's rendering of {sentence.id} {sentence.text!r} has vowelless "
                           f"fragments: choose another sentence")
    bounds = np.array([s.start for s in syls] + [syls[-1].end])
    key, st, en, si = [], [], [], []
    for i, s in enumerate(syls):
        for p in s.phones:
            key.append(_FR.normalise(p.label))
            st.append(p.start)
            en.append(p.end)
            si.append(i)
    pt, ph = sp.neutral_pitch(speech.samples)
    return _Base(actor=actor, sentence=sentence, speech=speech, phones=phones,
                 syllable_texts=[s.text for s in syls], bounds=bounds, ph_key=key,
                 ph_start=np.array(st), ph_end=np.array(en), ph_syl=np.array(si, dtype=int),
                 nuc_start=np.array([s.nucleus_phone.start for s in syls]),
                 nuc_end=np.array([s.nucleus_phone.end for s in syls]), pitch_t=pt, pitch_hz=ph)


def _draw_noise(take: _Take, seed: int, voice_quality: bool = False) -> None:
    b = take.base
    if voice_quality:      # its own stream: the other draws are those of the default corpus
        take.tilt_proto = voice_tilt_prototype(take.style, take.actor)
        rngv = take_rng(seed, take.actor, b.sentence.id, take.style, "voice")
        take.tilt = take.tilt_proto + float(rngv.normal(0.0, VOICE_TILT_TAKE_SD))
    n = b.n
    f0p, dCp, dEp = acoustic_prototype(take.style, take.actor, n)
    rng = take_rng(seed, take.actor, b.sentence.id, take.style, "acoustic")
    off = rng.normal(0.0, NOISE["melody_take_sd"])
    take.f0_proto, take.dC_proto, take.dE_proto = f0p, dCp, dEp
    take.f0_offset = float(off)
    take.f0 = f0p + off + rng.normal(0.0, NOISE["melody_point_sd"], f0p.shape)
    take.dC = dCp + rng.normal(0.0, NOISE["rhythm_sd"], n)
    take.dE = dEp + rng.normal(0.0, NOISE["energy_sd"], n)
    take.motion_proto = motion_prototype(take.style, take.actor, n)
    rngm = take_rng(seed, take.actor, b.sentence.id, take.style, "motion")
    for ch, v in take.motion_proto.items():
        sd = NOISE["motion_head_sd"] if ch in HEAD_CHANNELS else NOISE["motion_blendshape_sd"]
        e = float(rngm.normal(0.0, sd))
        take.motion_noise[ch] = e
        take.motion[ch] = v + e


def _solve_stretches(takes: list[_Take], *, iterations: int = 100, tol: float = 1e-12) -> None:
    """Fixed point of the stretch factors over the corpus's timings (sets ``take.k``)."""
    keys = sorted({k for t in takes for k in t.base.ph_key})
    code = {k: i for i, k in enumerate(keys)}
    pk, pd, ps, dC, dn = [], [], [], [], []
    off = 0
    for t in takes:
        b = t.base
        pk.append([code[k] for k in b.ph_key])
        pd.append(b.ph_end - b.ph_start)
        ps.append(b.ph_syl + off)
        dC.append(t.dC if t.expressive else np.zeros(b.n))
        dn.append(np.diff(b.bounds))
        off += b.n
    pk, pd, ps = np.concatenate(pk), np.concatenate(pd), np.concatenate(ps)
    dC, dn = np.concatenate(dC), np.concatenate(dn)
    count = np.bincount(pk, minlength=len(keys))
    k = np.ones(off)
    for _ in range(iterations):
        dbar = np.bincount(pk, weights=pd * k[ps], minlength=len(keys)) / count
        expected = (1 - RHYTHM_R) * np.bincount(ps, weights=dbar[pk], minlength=off) + RHYTHM_R * RHYTHM_D
        new = np.clip(1.0 + dC * expected / dn, STRETCH_MIN, STRETCH_MAX)
        done = np.max(np.abs(new - k)) < tol
        k = new
        if done:
            break
    off = 0
    for t in takes:
        t.k = k[off:off + t.base.n]
        off += t.base.n
        if t.expressive:
            t.warp = sp.Warp(t.base.bounds, t.k, t.base.speech.duration)


def _realised_rhythm(takes: list[_Take]) -> tuple[dict, dict]:
    """Phone mean durations and per-take C, from the times the TextGrids will hold."""
    keys = sorted({k for t in takes for k in t.base.ph_key})
    code = {k: i for i, k in enumerate(keys)}
    times = {}
    allk, alld = [], []
    for t in takes:
        b = t.base
        if t.warp is None:
            st, en, bd = b.ph_start, b.ph_end, b.bounds
        else:
            st, en, bd = t.warp.forward(b.ph_start), t.warp.forward(b.ph_end), t.warp.forward(b.bounds)
        times[t.id] = (st, en, bd)
        allk.append([code[k] for k in b.ph_key])
        alld.append(en - st)
    allk, alld = np.concatenate(allk), np.concatenate(alld)
    dbar = np.bincount(allk, weights=alld, minlength=len(keys)) / np.bincount(allk, minlength=len(keys))
    C = {}
    for t in takes:
        b = t.base
        st, en, bd = times[t.id]
        expected = ((1 - RHYTHM_R) * np.bincount(b.ph_syl, weights=dbar[[code[k] for k in b.ph_key]],
                                                 minlength=b.n) + RHYTHM_R * RHYTHM_D)
        C[t.id] = np.diff(bd) / expected - 1.0
    return {k: float(d) for k, d in zip(keys, dbar)}, C


# ----------------------------------------------------------------------------- rendering
def _render(take: _Take, seed: int, out: Path, voice_quality: bool = False) -> dict:
    """Write the wav, TextGrid and motion CSV of one take; return its metadata."""
    b = take.base
    sname = b.sentence.id
    gain = None
    if take.warp is None:
        y = b.speech.samples.copy()
        fwd = lambda u: np.asarray(u, dtype=float)  # noqa: E731
    else:
        w = take.warp
        fwd = w.forward
        ns, ne = fwd(b.nuc_start), fwd(b.nuc_end)
        pts = ns[:, None] + np.asarray(NUCLEUS_POINTS)[None, :] * (ne - ns)[:, None]
        y, gain = sp.transform(b.speech.samples, b.pitch_t, b.pitch_hz, w, pts.ravel(), take.f0.ravel(),
                               fwd(b.bounds), take.dE, (b.nuc_start, b.nuc_end), (ns, ne),
                               praat_seed=praat_seed("bayes_sfc.synthetic",
                                                     rng=take_rng(seed, take.actor, sname, take.style, "praat")),
                               tilt_db_per_oct=take.tilt)
    clipped = int(np.count_nonzero(np.abs(y) > 1.0))
    y = np.clip(y, -1.0, 1.0)
    duration = len(y) / sp.SAMPLE_RATE
    sf.write(str(out / f"{take.id}.wav"), y, sp.SAMPLE_RATE, subtype="PCM_16", format="WAV")
    phones = [(float(fwd(a)), float(fwd(e)), lab) for a, e, lab in b.phones if lab]
    words = [(float(fwd(a)), float(fwd(e)), lab) for a, e, lab in b.speech.words]
    if phones[-1][1] > duration:
        raise RuntimeError(f"{take.id}: alignment runs past the resynthesised audio")
    write_textgrid(out / f"{take.id}.TextGrid", xmax=duration, tiers=[("words", words), ("phones", phones)])
    # motion
    times = mo.frame_times(duration)
    base = mo.base_motion(b.phones, 0.5 * (b.nuc_start + b.nuc_end), b.speech.duration,
                          take_rng(seed, take.actor, sname, "", "base"))
    u = times if take.warp is None else take.warp.inverse(times)
    proto = STYLES[take.style]
    bf = ACTORS[take.actor].factors["blink_interval"]
    onsets = mo.draw_blinks(duration, proto.blinks[0] * bf, proto.blinks[1] * bf,
                            take_rng(seed, take.actor, sname, take.style, "blinks"))
    delta_pts = None
    if take.motion:
        ss, se = fwd(b.bounds[:-1]), fwd(np.array([s_end for s_end in _syl_ends(b)]))
        delta_pts = ss[:, None] + np.asarray(NUCLEUS_POINTS)[None, :] * (se - ss)[:, None]
    frames = mo.take_motion(times, base.at(u), delta_points=delta_pts, deltas=take.motion, blink_onsets=onsets)
    atomic_write_text(out / f"{take.id}.csv", mo.motion_csv(times, frames))
    meta = {"duration": duration, "blink_onsets": onsets, "clipped_samples": clipped, "gain_db": gain}
    if voice_quality:
        meta["voice"] = _voice_truth(take, y, (fwd(b.nuc_start), fwd(b.nuc_end)))
    return meta


def _voice_truth(take: _Take, y: np.ndarray, nuclei: tuple) -> dict:
    """Per nucleus, the alpha ratio (dB) of the written take, of the take without its tilt and of the take
    with its prototype tilt instead (the noise-free truth), all measured with the feature extraction's own
    measure (:func:`bayes_sfc.features.voice_quality.voice_quality_features`); the filter is linear, so
    un-tilting the written take is tilting the PSOLA output by the other tilt."""
    nuc = list(zip(*nuclei))
    rng = (sp.PITCH_FLOOR, sp.PITCH_CEILING)

    def alpha(z):
        return voice_quality_features(z, sp.SAMPLE_RATE, nuc, rng)[0][:, 0]

    untilted = tilt_filter(y, sp.SAMPLE_RATE, -take.tilt)
    return {"tilt_db_per_oct": take.tilt, "tilt_db_per_oct_prototype": take.tilt_proto,
            "alpha_ratio_db": alpha(y), "alpha_ratio_db_untilted": alpha(untilted),
            "alpha_ratio_db_prototype": alpha(tilt_filter(untilted, sp.SAMPLE_RATE, take.tilt_proto))}


def _syl_ends(b: _Base) -> np.ndarray:
    """End of every syllable's last phone (neutral time)."""
    ends = np.zeros(b.n)
    np.maximum.at(ends, b.ph_syl, b.ph_end)
    return ends


# ----------------------------------------------------------------------------- output
_FLAT = re.compile(r"\[\n\s*([^\[\]{}]*?)\n\s*\]")


def _dumps(obj) -> str:
    """JSON with sorted keys, innermost arrays on one line."""
    text = json.dumps(jsonable(obj, nan="keep", decimals=6), indent=1, sort_keys=True, ensure_ascii=False)
    return _FLAT.sub(lambda m: "[" + " ".join(ln.strip() for ln in m.group(1).splitlines()) + "]", text) + "\n"


def _scaled_prototypes() -> dict:
    out = {}
    for s, p in STYLES.items():
        out[s] = {}
        for a, act in ACTORS.items():
            f = act.factors
            out[s][a] = {
                "melody": p.melody.scaled(f["melody"]).as_dict(),
                "rhythm": p.rhythm.scaled(f["rhythm"]).as_dict(),
                "energy": p.energy.scaled(f["energy"]).as_dict(),
                "motion": {ch: {"offset": o * f["motion"], "slope": sl * f["motion"]}
                           for ch, (o, sl) in sorted(p.motion.items())},
                "blinks": {"mean_interval": p.blinks[0] * f["blink_interval"],
                           "sd_interval": p.blinks[1] * f["blink_interval"]},
            }
    return out


def _truth(seed: int, bases: dict, takes: list[_Take], meta: dict, dbar: dict, C: dict,
           voice_quality: bool = False) -> dict:
    register = {}
    for a in ACTORS:
        f = np.concatenate([b.pitch_hz for (aa, _), b in bases.items() if aa == a])
        register[a] = float(np.median(f))
    sentences = {}
    for (a, sid), b in bases.items():
        sentences.setdefault(sid, {"text": b.sentence.text, "n_syllables": b.n, "syllables": b.syllable_texts})
    tk = {}
    for t in takes:
        m = meta[t.id]
        d = {"actor": t.actor, "style": t.style, "sentence": t.base.sentence.id, "n_syllables": t.base.n,
             "duration": m["duration"], "blink_onsets": m["blink_onsets"], "C": C[t.id]}
        if m["clipped_samples"]:
            d["clipped_samples"] = m["clipped_samples"]
        if t.expressive:
            neutral_id = f"{t.actor}_{t.base.sentence.id}_{NEUTRAL}"
            d.update({
                "f0_delta_st": t.f0, "f0_delta_st_prototype": t.f0_proto, "f0_take_offset_st": t.f0_offset,
                "deltaC": t.dC, "deltaC_prototype": t.dC_proto, "deltaC_realised": C[t.id] - C[neutral_id],
                "stretch": t.k, "energy_delta_db": t.dE, "energy_delta_db_prototype": t.dE_proto,
                "energy_gain_db": m["gain_db"],
                "motion_delta": t.motion, "motion_delta_prototype": t.motion_proto,
                "motion_offset_noise": t.motion_noise,
            })
        if "voice" in m:
            d["voice"] = m["voice"]
        tk[t.id] = d
    return {
        "schema": PROTOTYPES_SCHEMA,
        "schema_version": PROTOTYPES_SCHEMA_VERSION,
        "generator": {"package_version": __version__, "seed": int(seed), "n_sentences": len(sentences),
                      "parselmouth_version": parselmouth.VERSION, "praat_version": parselmouth.PRAAT_VERSION},
        "constants": {
            "sample_rate": sp.SAMPLE_RATE, "fps": mo.FPS, "lead_silence": sp.LEAD_SILENCE,
            "audio_scale": sp.AUDIO_SCALE, "nucleus_points": list(NUCLEUS_POINTS),
            "melody_final_weights": list(FINAL_WEIGHTS), "rhythm_r": RHYTHM_R, "rhythm_D": RHYTHM_D,
            "phone_key": "phone label normalised by the fr-ipa inventory (stress marks and eSpeak's '-' removed)",
            "duration_ramp": sp.RAMP, "energy_crossfade": sp.CROSSFADE,
            "pitch_analysis": {"time_step": sp.PITCH_STEP, "floor": sp.PITCH_FLOOR, "ceiling": sp.PITCH_CEILING},
            "blink": {"duration": BLINK_DURATION, "closing": BLINK_CLOSING, "min_interval": BLINK_MIN_INTERVAL},
            "position": "x = (i - 1) / (n - 1) for syllable i of n (0 when n = 1); final = 1 on syllable n",
        },
        "noise": dict(NOISE),
        "actors": {a: {"voice": act.voice, "description": act.description, "factors": act.factors,
                       "register_hz": register[a]} for a, act in ACTORS.items()},
        "styles": {s: p.as_dict() for s, p in STYLES.items()},
        "prototypes": _scaled_prototypes(),
        "sentences": sentences,
        "motion_channels": {"head": list(HEAD_CHANNELS), "upper": list(UPPER_CHANNELS),
                            "lower": list(LOWER_CHANNELS)},
        "phone_mean_durations": dbar,
        "takes": tk,
        **({"voice_quality": {"tilts_db_per_oct": dict(VOICE_TILTS), "actor_factors": dict(VOICE_FACTORS),
                              "tilt_take_sd": VOICE_TILT_TAKE_SD, "pivot_hz": 1000.0,
                              "filter": "bayes_sfc.synthesis.voice.tilt_filter on the PSOLA output, before the "
                                        "energy gain"}} if voice_quality else {}),
    }


def _readme(truth: dict) -> str:
    return corpus_readme(truth)


# ----------------------------------------------------------------------------- API
def _select_sentences(n_sentences) -> tuple[Sentence, ...]:
    if n_sentences is None:
        return SENTENCES
    n = int(n_sentences)
    if not 1 <= n <= len(SENTENCES):
        raise ValueError(f"n_sentences must be between 1 and {len(SENTENCES)}, got {n_sentences!r}")
    return SENTENCES[:n]


def generate_corpus(out_dir, *, seed: int = 0, n_sentences: int | None = None, force: bool = False,
                    progress: bool = False, voice_quality: bool = False) -> Path:
    """Generate the embedded "exercises in style" corpus into ``out_dir``.

    Parameters
    ----------
    out_dir : path
        The folder to create (written atomically: it appears complete or not at all).
    seed : int
        Seed of every random draw (noise, motion, blinks).  Same seed ⇒ same bytes.
    n_sentences : int, optional
        Use only the first ``n_sentences`` sentences of
        :data:`~bayes_sfc.synthetic.sentences.SENTENCES` (default: all 24).
    force : bool
        Replace ``out_dir`` if it exists (else ``FileExistsError``).
    progress : bool
        Show a tqdm progress bar (nothing is printed otherwise).
    voice_quality : bool
        Also give every style a known voice-quality prototype: a spectral tilt
        (:data:`~bayes_sfc.synthetic.prototypes.VOICE_TILTS`, times the actor's
        factor, plus a take offset) filtered into each expressive take, recorded
        in ``prototypes.json`` (``"voice_quality"``; per take ``"voice"``: the
        tilts and, per nucleus, the alpha ratio as written, without the tilt and
        with the prototype tilt).  Every other draw is the default corpus's.

    Returns
    -------
    Path
        ``out_dir``.
    """
    out_dir = Path(out_dir)
    if int(seed) != seed or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    seed = int(seed)
    if out_dir.exists() and not force:
        raise FileExistsError(f"{out_dir} exists (pass force=True to replace it)")
    sentences = _select_sentences(n_sentences)
    try:
        return _generate(out_dir, seed, sentences, force, progress, voice_quality)
    finally:
        sp.seed_praat(None)  # leave Praat's random generator unpredictable again


def _generate(out_dir: Path, seed: int, sentences, force: bool, progress: bool, voice_quality: bool = False) -> Path:
    speech = sp.synthesize_neutral({act.voice: [s.text for s in sentences] for act in ACTORS.values()})
    bases = {(a, s.id): _make_base(a, s, speech[act.voice][j])
             for a, act in ACTORS.items() for j, s in enumerate(sentences)}
    takes = []
    for a in ACTORS:
        for s in sentences:
            for style in STYLES:
                t = _Take(id=f"{a}_{s.id}_{style}", actor=a, style=style, base=bases[(a, s.id)])
                if t.expressive:
                    _draw_noise(t, seed, voice_quality)
                takes.append(t)
    _solve_stretches(takes)
    dbar, C = _realised_rhythm(takes)
    bar = None
    if progress:
        bar = _bar(total=len(takes), desc="synthetic corpus", unit="take")
    try:
        with atomic_dir(out_dir, force=force) as tmp:
            meta = {}
            for t in takes:
                meta[t.id] = _render(t, seed, tmp, voice_quality)
                if bar is not None:
                    bar.update(1)
            truth = _truth(seed, bases, takes, meta, dbar, C, voice_quality)
            atomic_write_text(tmp / "prototypes.json", _dumps(truth))
            _write_manifest(tmp / "manifest.csv", takes)
            atomic_write_text(tmp / "README.md", _readme(truth))
    finally:
        if bar is not None:
            bar.close()
    return out_dir


def _write_manifest(path: Path, takes: list[_Take]) -> None:
    buf = io.StringIO()
    cols = ["id", "audio", "textgrid", "actor", "style", "sentence", "take", "motion"]
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for t in takes:
        w.writerow({"id": t.id, "audio": f"{t.id}.wav", "textgrid": f"{t.id}.TextGrid", "actor": t.actor,
                    "style": t.style, "sentence": t.base.sentence.id, "take": "1", "motion": f"{t.id}.csv"})
    atomic_write_text(path, buf.getvalue())


def load_prototypes(corpus_dir) -> dict:
    """Read and check ``prototypes.json`` of a generated corpus (see the module docstring).

    Raises
    ------
    InputError
        Missing or unreadable file, or another schema or schema version.
    """
    p = Path(corpus_dir)
    if p.is_dir():
        p = p / "prototypes.json"
    if not p.is_file():
        raise InputError(p, "prototypes.json not found (is this a generated synthetic corpus?)")
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputError(p, f"not readable JSON ({e})") from None
    if not isinstance(doc, dict) or doc.get("schema") != PROTOTYPES_SCHEMA:
        raise InputError(p, f"not a {PROTOTYPES_SCHEMA} file")
    if doc.get("schema_version") != PROTOTYPES_SCHEMA_VERSION:
        raise InputError(p, f"schema version {doc.get('schema_version')!r}; this bayes_sfc reads version "
                            f"{PROTOTYPES_SCHEMA_VERSION}: regenerate the corpus")
    return doc
