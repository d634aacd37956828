"""Neutral take → N expressive variants (speech, TextGrid, motion, manifest, plot).

:func:`convert` mirrors ``bayes-sfc convert``.  For each variant
(:mod:`bayes_sfc.synthesis.variants`):

1. **durations** from its rhythm contour C (:mod:`bayes_sfc.synthesis.durations`);
2. **melody**: its stylised f0 (semitones re register) at 20/50/80 % of each
   nucleus is turned into Hz with the **input speaker's register** (median f0 of
   the input take: the speaker's individuality is kept), interpolated linearly
   in semitones between the points (held before the first / after the last) and
   written to a PitchTier at every 10 ms frame of the input's voiced part;
3. **speech**: Praat's Manipulation with that PitchTier and the duration tier,
   overlap-add resynthesis (:func:`bayes_sfc.synthesis.psola.resynthesise`), or,
   with ``vocoder="world"``, the WORLD vocoder with the same pitch points and
   warp (:func:`bayes_sfc.synthesis.world.world_resynthesise`; a take WORLD
   cannot analyse is an error naming the file, not a fall-back);
4. **energy**: per-syllable gains, crossfaded over 20 ms across boundaries,
   so that each nucleus reaches ``E_ref + E_pred`` dB (``E_ref`` the input's
   register energy: the median of its nucleus energies), which is the
   article's ``y·10^((E_pred − E_neutral)/20)`` corrected for what PSOLA itself
   changed; then inserted pauses (silence) where the duration rule asks;
   samples that would exceed full scale are turned down by a look-ahead peak
   limiter (:mod:`bayes_sfc.synthesis.limiter`: a smooth gain over about 10 ms
   around each such peak, recorded in the manifest) rather than clipped, and
   rather than scaling the whole variant down, which changed its loudness;
5. **motion** (if given): the input's motion warped onto the new timing.

Audio keeps the input's sample rate; multi-channel input is mixed to mono
(documented in the manifest).  All outputs of a call are written in a
temporary folder moved into place at the end: an error leaves nothing behind.
"""

from __future__ import annotations

import json
import time
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np
import soundfile as sf

from .. import __version__
from ..corpus.assemble import make_utterance
from ..corpus.audio import load_audio
from ..corpus.inventory import get_inventory
from ..corpus.motion import Motion, check_motion_length, motion_csv_text, read_motion_csv
from ..corpus.textgrid import read_textgrid, write_textgrid
from ..errors import AlignmentError, FallbackWarning, InputError, OutputError, UnknownStyleError
from ..features.acoustic import (
    AcousticSettings, POINTS, measure_pitch, nucleus_energy, pitch_range, stylise_f0,
)
from ..features.blinks import detect_blinks, eyelid_signal
from ..features.positions import position_features
from ..models.meta import ModelMeta
from ..io import atomic_dir, check_output, jsonable, save_figure, sha256_file
from ..models.blinks import NEW_SPEAKER, sample_blink_onsets
from ..models.data import VISUAL_GROUPS
from ..models.store import load_model
from ..models.take_data import TakeInput, take_input, to_model_scale
from ..numeric import rmse
from ..progress import bar
from ..seeds import check_seed, praat_key_seed
from .control import check_intensity, mix_label, normalise_blend
from .durations import plan_durations
from .figure import variants_figure
from .motion import reconstruct_motion
from .limiter import limit_peaks, nucleus_gain_db
from .psola import match_energy, resynthesise, sound
from .variants import baseline_variant, sample_variants, variant_subkeys
from .voice import neutral_voice, voice_controls, world_copy_voice
from .world import world_analyse, world_resynthesise

__all__ = ["NeutralInput", "load_neutral", "convert", "ConversionResult", "TEXTGRID_SLACK", "ConvertConfig",
           "PreparedInput", "RenderedVariant", "prepare_input", "draw_variants", "render_variant", "write_variant",
           "write_figure", "write_manifest"]

#: Samples louder than this are turned down locally by the peak limiter (:mod:`bayes_sfc.synthesis.limiter`; its
#: deepest cut is recorded as ``output_gain_db``, its cut per nucleus as ``measured.limiter_gain_db``).
PEAK_LIMIT = 0.99
#: How far (s, or fraction of the audio) a TextGrid's end may differ from its audio's.
TEXTGRID_SLACK = (0.25, 0.05)


@dataclass
class NeutralInput:
    utt: object
    samples: np.ndarray
    sr: int
    channels: int
    subtype: str
    register_hz: float
    energy_ref_db: float
    pitch_t: np.ndarray       # voiced frame times
    pitch_hz: np.ndarray
    f0_st: np.ndarray         # (n, 3) stylised, re register
    energy_db: np.ndarray     # (n,) nucleus energies
    pitch_range: tuple
    duration: float
    voice: np.ndarray | None = None   # (n, 8) voice quality of the nuclei (measured for a voice-quality model)
    world_copy: np.ndarray | None = None  # (n, 8) voice quality of WORLD's unchanged copy (where HNR and envelope changes start)


def load_neutral(wav, textgrid, *, inventory: str = "auto", phone_tier=None, word_tier=None,
                 syllable_tier=None) -> NeutralInput:
    """Read and analyse the neutral take (clear errors for bad or mismatched files)."""
    wav, textgrid = Path(wav), Path(textgrid)
    y, sr = load_audio(wav)
    info = sf.info(str(wav))
    dur = len(y) / sr
    al = read_textgrid(textgrid, phone_tier=phone_tier, word_tier=word_tier, syllable_tier=syllable_tier)
    slack = max(TEXTGRID_SLACK[0], TEXTGRID_SLACK[1] * dur)
    if abs(al.xmax - dur) > slack:
        raise AlignmentError(textgrid, f"TextGrid lasts {al.xmax:.3f} s but {wav.name} lasts {dur:.3f} s: "
                                       "they do not belong together")
    utt = make_utterance(id=wav.stem, actor="input", style="neutral", sentence=wav.stem, take="1", audio=wav,
                         phones=al.phones, words=al.words, syllable_intervals=al.syllables, inventory=inventory,
                         alignment_path=textgrid)
    st = AcousticSettings()
    snd = sound(y, sr)
    tr = measure_pitch(snd, floor=st.first_pass_floor, ceiling=st.first_pass_ceiling, path=wav)
    if not tr.voiced.any():
        raise InputError(wav, "no voiced frame in the take: there is no melody to transform")
    lo, hi = pitch_range(tr.f0[tr.voiced], st)
    tr = measure_pitch(snd, floor=lo, ceiling=hi, path=wav)
    if not tr.voiced.any():
        raise InputError(wav, "no voiced frame in the take: there is no melody to transform")
    reg = float(np.median(tr.f0[tr.voiced]))
    nuc = np.array([[s.nucleus_phone.start, s.nucleus_phone.end] for s in utt.syllables])
    f0 = np.stack([stylise_f0(tr, a, b, reg, settings=st) for a, b in nuc])
    en = np.array([nucleus_energy(y, sr, a, b) for a, b in nuc])
    return NeutralInput(utt=utt, samples=y, sr=sr, channels=info.channels, subtype=info.subtype, register_hz=reg,
                        energy_ref_db=float(np.median(en)), pitch_t=tr.times[tr.voiced], pitch_hz=tr.f0[tr.voiced],
                        f0_st=f0, energy_db=en, pitch_range=(lo, hi), duration=dur)


@dataclass
class ConversionResult:
    out: Path
    manifest: dict
    files: list = field(default_factory=list)


def _pitch_points(inp: NeutralInput, f0_st: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """PitchTier points (original times, Hz): the stylised target interpolated in semitones."""
    nuc = np.array([[s.nucleus_phone.start, s.nucleus_phone.end] for s in inp.utt.syllables])
    pts = np.asarray(POINTS)
    t = (nuc[:, :1] + pts[None] * (nuc[:, 1:] - nuc[:, :1])).ravel()
    v = np.asarray(f0_st, float).ravel()
    st_at = np.interp(inp.pitch_t, t, v)
    return inp.pitch_t, inp.register_hz * 2.0 ** (st_at / 12.0)


def _insert_silences(y: np.ndarray, sr: int, insertions: np.ndarray) -> np.ndarray:
    if len(insertions) == 0:
        return y
    parts, prev = [], 0
    for at, dur in sorted(map(tuple, insertions)):
        i = int(round(at * sr))
        parts += [y[prev:i], np.zeros(int(round(dur * sr)))]
        prev = i
    parts.append(y[prev:])
    return np.concatenate(parts)


def _measure(y: np.ndarray, sr: int, timing, register_hz: float, pitch_range) -> dict:
    st = AcousticSettings()
    tr = measure_pitch(sound(y, sr), floor=pitch_range[0], ceiling=pitch_range[1])
    f0 = np.stack([stylise_f0(tr, a, b, register_hz, settings=st) for a, b in timing.nuclei])
    en = np.array([nucleus_energy(y, sr, a, b) for a, b in timing.nuclei])
    # the pitch track too: the variants figure draws it (no second pitch pass)
    return {"f0_st": f0, "energy_db": en, "track": (tr.times[tr.voiced], tr.f0[tr.voiced])}


def _measure_range(inp: NeutralInput, f0_st: np.ndarray) -> tuple[float, float]:
    """Pitch range to measure an output with: the input's, widened to the targets (no octave errors)."""
    top = inp.register_hz * 2.0 ** ((float(np.nanmax(f0_st)) + 4.0) / 12.0)
    bottom = inp.register_hz * 2.0 ** ((float(np.nanmin(f0_st)) - 4.0) / 12.0)
    return (max(30.0, min(inp.pitch_range[0], bottom)), min(1500.0, max(inp.pitch_range[1], top)))


#: Why ``vocoder="auto"`` (the default) is WORLD for a model with a voice-quality take model and PSOLA otherwise
#: (``reports/voice_model.md``, EmoDB leave-sentences-out, 4 folds): with the variants' voice quality rendered,
#: WORLD raised the eGeMAPS listener's accuracy on conversions from 0.23 (PSOLA) to 0.36 and the project's
#: listener's from 0.42 to 0.44; without voice quality WORLD gains nothing (the oracle through WORLD: eGeMAPS 0.19
#: vs 0.23 through PSOLA, project listener 0.63 vs 0.63), moves the emotions of a copy on its own more than PSOLA
#: (``reports/voice_quality.md`` §3) and is 4.8× slower.
AUTO_VOCODER_NOTE = "world with a voice-quality take model (its variants' voice quality rendered), psola otherwise"
#: Resynthesis back-ends of :func:`convert` (``--vocoder``; ``"auto"`` picks one, :data:`AUTO_VOCODER_NOTE`).
VOCODERS = ("psola", "world")


def _render(inp: NeutralInput, variant, model, *, praat_seed: int, vocoder: str = "psola", world_analysis=None):
    meta = ModelMeta.of(model)
    st = meta.acoustic_settings
    timing = plan_durations(inp.utt, variant.contours["rhythm"][:, 0], meta.phone_means_s,
                            total=inp.duration, r=st.r, D=st.D)
    pt, hz = _pitch_points(inp, variant.contours["melody"])
    if vocoder == "world":
        controls = {}
        if "voice" in variant.contours and inp.voice is not None:
            # the variant's voice quality, as changes of WORLD's envelope and aperiodicity (synthesis/voice.py)
            if world_analysis is None:
                world_analysis = world_analyse(inp.samples, inp.sr, f0_floor=inp.pitch_range[0],
                                               f0_ceil=inp.pitch_range[1], path=inp.utt.audio)
            nuc = np.array([[s.nucleus_phone.start, s.nucleus_phone.end] for s in inp.utt.syllables])
            if inp.world_copy is None:
                inp.world_copy = world_copy_voice(inp.samples, inp.sr, world_analysis, nuc, inp.pitch_range,
                                                  path=inp.utt.audio)
            controls = voice_controls(world_analysis, nuc, variant.contours["voice"], inp.voice,
                                      copy=inp.world_copy)
        y = world_resynthesise(inp.samples, inp.sr, pitch_t=pt, pitch_hz=hz, warp=timing.warp,
                               analysis=world_analysis, path=inp.utt.audio, f0_floor=inp.pitch_range[0],
                               f0_ceil=inp.pitch_range[1], praat_seed=0 if praat_seed is None else praat_seed,
                               **controls)
    else:
        y = resynthesise(inp.samples, inp.sr, pitch_t=pt, pitch_hz=hz, warp=timing.warp, floor=inp.pitch_range[0],
                         ceiling=inp.pitch_range[1], praat_seed=praat_seed)
    w = timing.warp
    syl = inp.utt.syllables
    seg = np.array([w.forward(s.start) for s in syl] + [w.forward(syl[-1].end)])
    nuc = (w.forward(np.array([s.nucleus_phone.start for s in syl])), w.forward(np.array([s.nucleus_phone.end for s in syl])))
    target = inp.energy_ref_db + variant.contours["energy"][:, 0]
    y, gains = match_energy(y, inp.sr, seg_bounds_t=seg, target_db=target, nuclei=nuc,
                            gain0_db=target - inp.energy_db)
    y = _insert_silences(y, inp.sr, timing.insertions)
    return y, timing, gains, target


def neutral_take_input(inp: NeutralInput, model):
    """What the take model reads of the neutral input: its f0 points, C, energy and positions.

    C uses the model's phone mean durations (a phone the model never saw counts
    with the mean of all phone means); energy is re the input's own register
    energy, as the training features are re their actor's.
    """
    meta = ModelMeta.of(model)
    r, D = meta.acoustic_settings.r, meta.acoustic_settings.D
    means = meta.phone_means_s
    fallback = float(np.mean(list(means.values()))) if means else 0.08
    inv = get_inventory(inp.utt.inventory)
    exp = np.array([(1 - r) * sum(means.get(inv.normalise(p.label), fallback) for p in s.phones) + r * D
                    for s in inp.utt.syllables])
    dur = np.array([s.duration + s.pause_after for s in inp.utt.syllables])
    x = np.column_stack([inp.f0_st, dur / exp - 1.0, inp.energy_db - inp.energy_ref_db])
    return take_input(to_model_scale(x), position_features(inp.utt))


def _fallback(fallbacks: list | None, record: dict) -> None:
    """Record a fall-back (once) for the manifest's ``"fallbacks"`` and warn with :class:`FallbackWarning`."""
    if fallbacks is None or record in fallbacks:
        return
    fallbacks.append(record)
    warnings.warn(f"{record['what']}: {record['fallback']} ({record['reason']})", FallbackWarning, stacklevel=3)


def _variant_motion(model, motion, inp: NeutralInput, variant, timing, total_new: float, *, style, actor, seed,
                    fallbacks: list | None = None):
    """Expressive motion of a variant (model with visual groups) or the neutral motion warped (otherwise).

    Fall-backs (no neutral blinks detected, another group's blink posterior) are added to ``fallbacks``.
    """
    visual = {g: c for g, c in variant.contours.items() if g in VISUAL_GROUPS}
    if not visual or "visual" not in model.meta:
        return _warp_motion(motion, timing, total_new)

    vm = model.meta["visual"]
    comps = {g: np.asarray(model.visual[f"nmf_{g}_components"]) for g in ("upper", "lower")
             if model.visual and f"nmf_{g}_components" in model.visual}
    neutral_blinks = None
    onsets = None
    if vm["groups"].get("eyelids"):
        try:
            bl = detect_blinks(motion.times, eyelid_signal(motion.values, motion.channels, vm["channel_map"]))
            neutral_blinks = (bl.onsets, bl.durations)
        except InputError as e:
            neutral_blinks = None
            _fallback(fallbacks, {"what": "neutral blinks", "fallback": "none: the input's blinks are not removed",
                                  "reason": f"blink detection failed: {' '.join(str(e).split())}"})
        if model.blinks is not None:
            keys = model.blinks.keys
            # a known actor: its own (style-pooled) posterior; a new speaker: the style level; models fitted
            # before style pooling have no style level and fall back to the first actor of the style
            group = (actor, style) if actor is not None and (actor, style) in keys else (
                (NEW_SPEAKER, style) if (NEW_SPEAKER, style) in keys else next((k for k in keys if k[1] == style), None))
            if group is None:
                _fallback(fallbacks, {"what": "blink posterior", "fallback": "no blinks drawn",
                                      "reason": f"the model has no blink posterior for style {style!r}"})
            elif group != (actor, style) and group[0] != NEW_SPEAKER:
                _fallback(fallbacks, {"what": "blink posterior", "fallback": f"that of actor {group[0]!r}",
                                      "reason": "the model has no style-level blink posterior (fitted before "
                                                "style pooling)" + (f" and none for actor {actor!r}" if actor else "")})
            elif actor is not None and group[0] == NEW_SPEAKER:
                _fallback(fallbacks, {"what": "blink posterior", "fallback": "the style level (a new speaker's)",
                                      "reason": f"actor {actor!r} has no blink posterior in style {style!r}"})
            if group is not None:
                onsets = sample_blink_onsets(model.blinks, duration=total_new, group=group,
                                             key=_render_keys(seed, variant.index)["blinks"])
    ranges = {g: (-np.inf if r[0] is None else float(r[0]), np.inf if r[1] is None else float(r[1]))
              for g, r in vm.get("ranges", {}).items()}
    return reconstruct_motion(motion, inp.utt, timing, visual, vm, comps, blink_onsets=onsets,
                              neutral_blinks=neutral_blinks, ranges=ranges)


def _warp_motion(motion, timing, total_new: float):
    fps = motion.fps
    t_new = np.arange(0.0, total_new, 1.0 / fps)
    grid = np.linspace(0.0, timing.warp.total, int(timing.warp.total * 1000) + 2)
    u = np.interp(t_new, timing.to_new(grid), grid)
    return Motion(times=t_new, values=motion.sample(u), channels=motion.channels)


@dataclass(frozen=True)
class ConvertConfig:
    """The keyword options of :func:`convert` (see its docstring), checked by :meth:`checked`."""

    style: str | None
    samples: int = 5
    seed: int = 0
    actor: str | None = None
    force: bool = False
    inventory: str = "auto"
    gv: bool = True
    plot: bool = True
    progress: bool = False
    method: str = "bayes"
    process: bool = True
    vocoder: str = "auto"
    intensity: float = 1.0
    blend: dict | None = None
    one_line: bool = True

    def check_options(self) -> "ConvertConfig":
        """Seed, vocoder, count, intensity and blend checked; a blend of one style made that style."""
        seed = check_seed(self.seed)
        if self.vocoder not in VOCODERS + ("auto",):
            raise InputError(None, f"unknown vocoder {self.vocoder!r} ({', '.join(VOCODERS)} or auto)")
        if self.samples < 1:
            raise InputError(None, f"--samples must be at least 1, got {self.samples}")
        intensity = check_intensity(self.intensity)
        style, blend = self.style, self.blend
        if blend is not None:
            blend = normalise_blend(blend)
            style = next(iter(blend)) if len(blend) == 1 else None     # a blend of one style is that style
            blend = None if style is not None else blend
        elif style is None:
            raise InputError(None, "give an attitude (--attitude) or a blend (--blend)")
        return replace(self, seed=seed, intensity=intensity, style=style, blend=blend)

    def with_vocoder(self, model) -> "ConvertConfig":
        """``vocoder="auto"`` resolved for ``model``: :data:`AUTO_VOCODER_NOTE`."""
        if self.vocoder != "auto":
            return self
        voice = self.method == "bayes" and _has_take(model) and getattr(model, "take_voice", None) is not None
        return replace(self, vocoder="world" if voice else "psola")

    def check_model(self, model) -> None:
        """The styles, actor, intensity and blend against what ``model`` has."""
        post = model.generators
        for st in self.weights:
            post.check_style(st)
        if (self.intensity != 1.0 or self.blend is not None) and (self.method != "bayes" or not _has_take(model)):
            raise InputError(None, "--intensity and --blend need the posterior variants of a take model "
                                   "(method bayes, a model fitted with --inputs neutral)")
        if self.actor is not None and self.actor not in post.actors:
            raise UnknownStyleError(None, f"unknown actor {self.actor!r}; known actors: {', '.join(post.actors)} "
                                          "(or leave --actor out for a new speaker)")

    @property
    def weights(self) -> dict:
        """Style -> weight: the blend, or the one style."""
        return self.blend or {self.style: 1.0}

    @property
    def label(self) -> str:
        return mix_label(self.style, self.blend)

    @property
    def motion_style(self) -> str:
        """The style whose blink rates a variant's motion uses: a blend's heaviest."""
        return self.style or max(self.blend, key=self.blend.get)


class PreparedInput(NamedTuple):
    """The neutral take analysed, its motion read, and its WORLD analysis (``vocoder="world"``)."""

    inp: NeutralInput
    motion: object | None
    world_analysis: object | None


class RenderedVariant(NamedTuple):
    """One variant, rendered in memory: what :func:`write_variant` writes, and its manifest entry."""

    name: str
    variant: object
    audio: np.ndarray
    sr: int
    subtype: str
    textgrid: tuple            # (xmax, tiers) for :func:`bayes_sfc.corpus.textgrid.write_textgrid`
    motion: object | None      # Motion on the new timing, or None
    timing: object
    measured: dict
    entry: dict                # manifest entry (``"sha256"`` is added once the files are written)


def _has_take(model) -> bool:
    return getattr(model, "take", None) is not None


def prepare_input(wav, textgrid, motion, cfg: ConvertConfig) -> PreparedInput:
    """Read the neutral take, its motion and (WORLD) its analysis, before anything is written."""
    inp = load_neutral(wav, textgrid, inventory=cfg.inventory)
    mot = read_motion_csv(motion) if motion is not None else None
    if mot is not None:
        check_motion_length(mot, inp.duration, path=motion)
    world_analysis = None
    if cfg.vocoder == "world":     # analysed once, before anything is written: a take WORLD cannot use fails here

        world_analysis = world_analyse(inp.samples, inp.sr, f0_floor=inp.pitch_range[0],
                                       f0_ceil=inp.pitch_range[1], path=wav)
    return PreparedInput(inp, mot, world_analysis)


def _measure_voice(inp: NeutralInput) -> np.ndarray:
    """(n, 8) voice quality of the input's nuclei (alpha ratio, HNR, formant mean, envelope coefficients 1–4, slope 0–500 Hz; NaN where masked)."""
    nuc = np.array([[s.nucleus_phone.start, s.nucleus_phone.end] for s in inp.utt.syllables])
    return neutral_voice(inp.samples, inp.sr, nuc, inp.pitch_range, path=inp.utt.audio)


def draw_variants(model, inp: NeutralInput, cfg: ConvertConfig, given=None) -> list:
    """The variants' contours: posterior draws, the baseline's one contour, or ``given``."""
    n = inp.utt.n_syllables
    if cfg.method == "baseline":     # the article's deterministic method: one contour, point GV
        if cfg.actor is None:
            raise UnknownStyleError(None, "the deterministic baseline needs --actor (it has one network per actor)")

        return [baseline_variant(model, n, style=cfg.style, actor=cfg.actor, gv=cfg.gv)]
    if cfg.method == "bayes":
        neutral = neutral_take_input(inp, model) if _has_take(model) else None
        voice_in = None
        if neutral is not None and getattr(model, "take_voice", None) is not None:
            if inp.voice is None:
                inp.voice = _measure_voice(inp)
            voice_in = TakeInput(x=inp.voice, P=neutral.P)
        return sample_variants(model, n, style=cfg.style, actor=cfg.actor, n_variants=cfg.samples, seed=cfg.seed,
                               gv=cfg.gv, process=cfg.process, neutral=neutral, intensity=cfg.intensity,
                               blend=cfg.blend, one_line=cfg.one_line, neutral_voice=voice_in)
    if cfg.method == "given":
        if given is None or given.contours["melody"].shape[0] != n:
            raise InputError(None, f"method 'given' needs a variant of the input's {n} syllables")
        if "voice" in given.contours and inp.voice is None:     # the neutral's own, for WORLD's changes
            inp.voice = _measure_voice(inp)
        return [given]
    raise InputError(None, f"unknown conversion method {cfg.method!r} (bayes, baseline or given)")


def generator_fallbacks(model, cfg: ConvertConfig) -> list:
    """Fall-backs of the ramps-only generators: an actor without a take in a style gets the style level."""
    fallbacks: list = []
    if cfg.method == "bayes" and cfg.actor is not None and not _has_take(model):
        for st in cfg.weights:
            if model.generators.group_index(cfg.actor, st) is None:
                _fallback(fallbacks, {"what": "generators", "fallback": "a new actor of that style (style level)",
                                      "reason": f"actor {cfg.actor!r} has no training take in style {st!r}"})
    return fallbacks


def manifest_head(model, model_path, cfg: ConvertConfig, inp: NeutralInput, *, wav, textgrid, motion,
                  n_variants: int, fallbacks: list) -> dict:
    """The manifest without its variants (``"variants"`` empty, ``"fallbacks"`` the list given)."""
    take = _has_take(model)
    return {
        "kind": "bayes_sfc.conversion", "package_version": __version__, "style": cfg.label, "method": cfg.method,
        "intensity": cfg.intensity, "blend": cfg.blend,
        "vocoder": cfg.vocoder,
        "voice_quality": _voice_record(model, cfg, inp),
        "actor": cfg.actor or "(new speaker: style-level posterior)", "seed": cfg.seed,
        "generator": ("take model (reads the neutral take)" if take and cfg.method == "bayes"
                      else "ramps-only generators"),
        "process_draws": (bool(cfg.process) and not take) if cfg.method == "bayes" else False,
        "variants_share_line": bool(cfg.one_line and take and cfg.method == "bayes"),
        "samples": n_variants,
        "model": {"path": None if model_path is None else str(model_path), "features": ModelMeta.of(model).features},
        "input": {"wav": str(wav), "textgrid": str(textgrid), "motion": None if motion is None else str(motion),
                  "sample_rate": inp.sr, "channels": inp.channels,
                  "mixed_to_mono": inp.channels > 1, "register_hz": inp.register_hz,
                  "energy_ref_db": inp.energy_ref_db, "n_syllables": inp.utt.n_syllables, "duration_s": inp.duration,
                  "syllables": [s.text for s in inp.utt.syllables],
                  "f0_st": inp.f0_st.tolist(), "energy_db": inp.energy_db.tolist()},
        "variants": [],
        "fallbacks": fallbacks,         # every fall-back taken (also warned as FallbackWarning)
    }


def _voice_record(model, cfg: ConvertConfig, inp: NeutralInput) -> dict:
    """Whether the variants carry voice quality and whether the vocoder renders it (the manifest's record); a
    given variant carries it when it has a voice contour (the input's own voice quality was then measured)."""
    drawn = ((_has_take(model) and getattr(model, "take_voice", None) is not None and cfg.method == "bayes")
             or (cfg.method == "given" and inp.voice is not None))
    rendered = drawn and cfg.vocoder == "world"
    why = ("the model has no voice-quality take model (fit it on features extracted with --voice-quality)"
           if not drawn and cfg.method == "bayes" else
           "PSOLA keeps the input's spectrum: use --vocoder world to render it" if drawn and not rendered else None)
    return {"drawn": bool(drawn), "rendered": bool(rendered), **({"why_not": why} if why else {})}


def _limit_peak(y: np.ndarray, sr: int, nuclei) -> tuple[np.ndarray, dict]:
    """Peak limiting (:func:`~bayes_sfc.synthesis.limiter.limit_peaks`): only the stretches around samples over
    :data:`PEAK_LIMIT` are turned down, so the variant's loudness and energy contour are kept.  Returns the audio
    and the levels recorded in the manifest: the peak before limiting, the deepest cut (dB, ``output_gain_db``), the
    cut per nucleus (dB) and the samples still clipped."""
    peak = float(np.max(np.abs(y))) if len(y) else 0.0
    out, gain = limit_peaks(y, sr, limit=PEAK_LIMIT)
    deepest = float(20 * np.log10(gain.min())) if len(gain) else 0.0
    return out, {"peak": peak, "output_gain_db": deepest, "limiter_gain_db": nucleus_gain_db(y, gain, sr, nuclei),
                 "clipped": int(np.sum(np.abs(y * gain) > 1.0))}


def _textgrid_tiers(timing, utt, xmax: float) -> list:
    """Tiers (words, phones, syllables) of the new timing, no interval ending after ``xmax`` (the audio's end)."""
    # plain floats: write_textgrid writes repr(), and numpy 2 spells np.float64 out
    syl_ivs = [(float(a), float(b), s.text) for (a, b), s in zip(timing.syllables, utt.syllables)]
    tiers = [("phones", [(p.start, p.end, p.label) for p in timing.phones if p.end > p.start]),
             ("syllables", syl_ivs)]
    if timing.words:
        tiers.insert(0, ("words", [(w.start, w.end, w.label) for w in timing.words]))
    return [(nm, [(a, min(b, xmax), lab) for a, b, lab in ivs if min(b, xmax) > a]) for nm, ivs in tiers]


def _variant_entry(name: str, v, files: list, timing, meas: dict, levels: dict, *, key: str, total_s: float) -> dict:
    """A variant's manifest entry (without ``"sha256"``); ``levels``: energy targets and gains, peak limiting."""
    f0_t = v.contours["melody"]
    ok = np.isfinite(meas["f0_st"])
    return {
        "name": name, "index": v.index, "posterior_draw": v.draw, "files": files, "key": key,
        "gv_target": {k: x.tolist() for k, x in v.gv_target.items()},
        "predicted": {"f0_st": f0_t.tolist(), "C": v.contours["rhythm"][:, 0].tolist(),
                      "energy_db_re_register": v.contours["energy"][:, 0].tolist(),
                      "f0_st_before_gv": v.before_gv["melody"].tolist(),
                      # alpha ratio dB, HNR dB, formant mean st re 1 kHz (models.take.VOICE)
                      **({"voice": v.contours["voice"].tolist()} if "voice" in v.contours else {})},
        "durations": {"syllable_targets_s": timing.targets.tolist(), "phone_factors": timing.factors.tolist(),
                      "pauses_s": timing.pauses.tolist(), "inserted_silences": timing.insertions.tolist(),
                      "phones": [[p.label, p.start, p.end] for p in timing.phones], "total_s": total_s},
        "measured": {"f0_st": np.where(ok, meas["f0_st"], np.nan).tolist(), "f0_rms_diff_st": rmse(meas["f0_st"], f0_t),
                     "energy_db": meas["energy_db"].tolist(), "energy_target_db": levels["energy_target_db"].tolist(),
                     "energy_gain_db": levels["energy_gain_db"].tolist(),
                     "limiter_gain_db": levels["limiter_gain_db"].tolist(),
                     **({"voice": meas["voice"].tolist()} if "voice" in meas else {}),
                     # the neutral input's own voice quality (what the asked change is from)
                     **({"voice_input": meas["voice_input"].tolist()} if "voice_input" in meas else {})},
        "peak_before_limiting": levels["peak"], "output_gain_db": levels["output_gain_db"],
        "clipped_samples": levels["clipped"],
    }


def _render_keys(seed: int, index: int) -> dict:
    """Variant ``index``'s named subkeys (:func:`~bayes_sfc.synthesis.variants.variant_subkeys`, no style).

    ``praat`` seeds Praat's overlap-add, ``blinks`` the blink onsets: both depend on ``(seed, index)``
    only, whatever the style, method or number of variants.
    """
    return variant_subkeys(seed, index)


def _variant_key(cfg: ConvertConfig, model, index: int) -> str:
    """How variant ``index``'s PRNG key was made (recorded in the manifest)."""
    if _has_take(model) and cfg.method == "bayes":
        return f"fold_in(fold_in(PRNGKey({cfg.seed}), crc32({cfg.label!r})), {index})"
    return f"fold_in(PRNGKey({cfg.seed}), {index})"


def render_variant(model, prepared: PreparedInput, v, cfg: ConvertConfig, *, n_variants: int,
                   fallbacks: list | None = None) -> RenderedVariant:
    """Render variant ``v`` in memory (speech, TextGrid, motion, measurements, manifest entry); writes nothing.

    Depends on ``cfg.seed`` and ``v.index`` only, so variant ``i`` is reproducible on its own.  Motion
    fall-backs are added to ``fallbacks``.
    """
    inp = prepared.inp
    name = variant_name(v.index, n_variants)
    y, timing, gains, e_target = _render(inp, v, model,
                                         praat_seed=praat_key_seed(_render_keys(cfg.seed, v.index)["praat"]),
                                         vocoder=cfg.vocoder, world_analysis=prepared.world_analysis)
    y, levels = _limit_peak(y, inp.sr, timing.nuclei)
    subtype = inp.subtype if inp.subtype in ("PCM_16", "PCM_24", "PCM_32", "FLOAT", "DOUBLE") else "PCM_16"
    xmax = len(y) / inp.sr      # the audio is a whole number of samples: no interval may end after it
    tiers = _textgrid_tiers(timing, inp.utt, xmax)
    files = [f"{name}.wav", f"{name}.TextGrid"]
    wm = None
    if prepared.motion is not None:
        wm = _variant_motion(model, prepared.motion, inp, v, timing, len(y) / inp.sr, style=cfg.motion_style,
                             actor=cfg.actor, seed=cfg.seed, fallbacks=fallbacks)
        files.append(f"{name}.csv")
    meas = _measure(y, inp.sr, timing, inp.register_hz, _measure_range(inp, v.contours["melody"]))
    if "voice" in v.contours:       # what the written audio's nuclei measure, beside what was asked
        meas["voice"] = neutral_voice(y, inp.sr, timing.nuclei, inp.pitch_range)
        if inp.voice is not None:
            meas["voice_input"] = inp.voice
    levels.update(energy_target_db=e_target, energy_gain_db=gains)
    entry = _variant_entry(name, v, files, timing, meas, levels, key=_variant_key(cfg, model, v.index),
                           total_s=len(y) / inp.sr)
    return RenderedVariant(name=name, variant=v, audio=y, sr=inp.sr, subtype=subtype, textgrid=(xmax, tiers),
                           motion=wm, timing=timing, measured=meas, entry=entry)


def write_variant(folder: Path, rendered: RenderedVariant) -> list[str]:
    """Write a rendered variant's files (wav, TextGrid, motion CSV) into ``folder``; returns their names."""
    name = rendered.name
    sf.write(str(folder / f"{name}.wav"), rendered.audio, rendered.sr, subtype=rendered.subtype)
    xmax, tiers = rendered.textgrid
    write_textgrid(folder / f"{name}.TextGrid", xmax=xmax, tiers=tiers)
    if rendered.motion is not None:
        wm = rendered.motion
        (folder / f"{name}.csv").write_text(motion_csv_text(wm.times, wm.values, wm.channels), encoding="utf-8")
    return list(rendered.entry["files"])


def write_figure(folder: Path, model, inp: NeutralInput, rendered: list, cfg: ConvertConfig) -> None:
    """``variants_f0.png``: the variants' targets and measured f0 (matplotlib only when drawn)."""
    take_in = neutral_take_input(inp, model) if _has_take(model) else None
    fig = variants_figure(model, inp, [(r.variant, r.timing, r.measured, r.audio) for r in rendered],
                          style=cfg.style, actor=cfg.actor, seed=cfg.seed, intensity=cfg.intensity, blend=cfg.blend,
                          take_input=take_in)
    save_figure(fig, folder / "variants_f0.png")


def write_manifest(folder: Path, manifest: dict) -> None:
    """``manifest.json`` with each variant's file hashes (``elapsed_s`` None: timings differ run to run)."""
    for vm in manifest["variants"]:
        vm["sha256"] = {f: sha256_file(folder / f) for f in vm["files"]}
    manifest["elapsed_s"] = None   # left out of the bytes: timings differ run to run
    (folder / "manifest.json").write_text(json.dumps(jsonable(manifest, str_keys=False), indent=1, sort_keys=True)
                                          + "\n", encoding="utf-8")


def _checked_model(model, model_path, cfg: ConvertConfig):
    """(model, its path, ``cfg`` with the model's vocoder): ``model`` loaded if a path, checked against ``cfg``."""
    if isinstance(model, (str, Path)):
        model_path = Path(model)
        model = load_model(model_path)
    cfg.check_model(model)
    return model, model_path, cfg.with_vocoder(model)


def _write_conversion(out: Path, model, prepared: PreparedInput, variants: list, cfg: ConvertConfig,
                      manifest: dict) -> None:
    """Render and write every variant, the figure (``cfg.plot``) and ``manifest`` into ``out``, atomically.

    Each variant's entry is appended to ``manifest["variants"]``.

    Raises
    ------
    OutputError
        ``out`` exists (without ``cfg.force``) or cannot be written; nothing is left behind.
    """
    rendered = []
    try:
        with atomic_dir(out, force=cfg.force) as tmp:
            for v in bar(variants, desc="variants", unit="variant", enabled=cfg.progress):
                r = render_variant(model, prepared, v, cfg, n_variants=len(variants), fallbacks=manifest["fallbacks"])
                write_variant(tmp, r)
                manifest["variants"].append(r.entry)
                rendered.append(r)
            if cfg.plot:
                write_figure(tmp, model, prepared.inp, rendered, cfg)
            write_manifest(tmp, manifest)
    except FileExistsError:
        raise OutputError(out, "output folder exists; pass --force to replace it") from None
    except OSError as e:
        raise OutputError(out, f"could not write the variants ({e.strerror or e}); nothing was written") from None


def convert(model, *, wav, textgrid, style: str | None, out, samples: int = 5, seed: int = 0, actor: str | None = None,
            motion=None, force: bool = False, inventory: str = "auto", gv: bool = True, plot: bool = True,
            model_path=None, progress: bool = False, method: str = "bayes", process: bool = True,
            given=None, vocoder: str = "auto", intensity: float = 1.0, blend=None,
            one_line: bool = True) -> ConversionResult:
    # over 60 lines only for its 53-line docstring (every public keyword documented); the body is named steps
    """Write ``samples`` expressive variants of a neutral take into the folder ``out``.

    Parameters
    ----------
    model : FittedModel or path
    wav, textgrid : paths of the neutral take and its alignment
    style : str
        Target attitude; :class:`UnknownStyleError` lists the known ones.
    out : path
        Output folder (must not exist unless ``force``).
    samples : int
        Number of variants; variant ``i`` is reproducible on its own.
    seed : int
        0 … 2**32 − 1 (:data:`bayes_sfc.seeds.SEED_MAX`).
    actor : str, optional
        Use this training actor's generators (default: a new speaker, drawn
        from the style level).
    motion : path, optional
        Motion CSV of the neutral take, warped onto each variant's timing.
    method : {"bayes", "baseline", "given"}
        Posterior variants, the deterministic baseline's single contour, or
        the contours of ``given`` (e.g. the evaluation's oracle: a real take's
        own prosody, :mod:`bayes_sfc.evaluation.oracle`).
    given : Variant, optional
        The variant rendered by ``method="given"``.
    process : bool
        Add the process draws (take-level residual variation) to each variant
        (:mod:`bayes_sfc.synthesis.variants`); False gives noise-free posterior contours.
    vocoder : {"auto", "psola", "world"}
        Praat overlap-add or the WORLD vocoder (:mod:`bayes_sfc.synthesis.world`), which
        also renders the variants' voice quality; ``"auto"`` (default): WORLD for a model
        with a voice-quality take model, PSOLA otherwise (:data:`AUTO_VOCODER_NOTE`).  The
        manifest records the one used.
    intensity : float
        0 … 1.5, the style's departure from neutral (0 = the neutral contour
        plus take-to-take noise, 1 = the style; take model only,
        :mod:`bayes_sfc.synthesis.variants` "Control").
    blend : mapping of str to float, optional
        Style -> weight (normalised to sum to 1): a blend at the style level
        of the posterior; ``style`` is then None (or ignored).  Take model only.
    one_line : bool
        Take model: the variants are repeated takes of this one line (default:
        they share its sentence × style effect); False draws it per variant
        (:func:`~bayes_sfc.synthesis.variants.sample_variants`).

    The options (all but the paths, ``model`` and ``given``) form a :class:`ConvertConfig`;
    the steps are :func:`prepare_input`, :func:`draw_variants`, :func:`render_variant`,
    :func:`write_variant`, :func:`write_figure` and :func:`write_manifest`.

    Returns
    -------
    ConversionResult
    """
    cfg = ConvertConfig(style=style, samples=samples, seed=seed, actor=actor, force=force, inventory=inventory, gv=gv,
                        plot=plot, progress=progress, method=method, process=process, vocoder=vocoder,
                        intensity=intensity, blend=blend, one_line=one_line).check_options()
    out = check_output(out, force=force, what="output folder")
    model, model_path, cfg = _checked_model(model, model_path, cfg)
    t0 = time.perf_counter()
    prepared = prepare_input(wav, textgrid, motion, cfg)
    variants = draw_variants(model, prepared.inp, cfg, given)
    manifest = manifest_head(model, model_path, cfg, prepared.inp, wav=wav, textgrid=textgrid, motion=motion,
                             n_variants=len(variants), fallbacks=generator_fallbacks(model, cfg))
    _write_conversion(out, model, prepared, variants, cfg, manifest)
    manifest["elapsed_s"] = time.perf_counter() - t0
    return ConversionResult(out=out, manifest=manifest, files=sorted(p.name for p in out.iterdir()))


def variant_name(index: int, n: int) -> str:
    """``variant_01`` ... : the index zero-padded to the width of ``n`` (at least 2), so names sort."""
    return f"variant_{index:0{max(2, len(str(n)))}d}"


