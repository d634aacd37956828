"""Corpus → :class:`~bayes_sfc.features.featureset.FeatureSet` (acoustic features).

Two passes over the audio: the first sets each actor's pitch range, the second
measures pitch, energy and durations.  Registers (f0 and energy) come from the
neutral takes.  See :mod:`bayes_sfc.features.acoustic` for the definitions.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
import parselmouth

from .. import SCHEMA_VERSION, __version__
from ..corpus.audio import load_audio
from ..corpus.model import Corpus, Utterance
from ..errors import InputError, UnvoicedError
from ..io import sha256_file
from ..progress import bar
from .acoustic import (AcousticSettings, measure_pitch, nucleus_energy, phone_means, pitch_range, rhythm_coefficients,
                       stylise_f0)
from .featureset import FeatureSet
from .positions import position_features
from .ramps import RAMP_NAMES, RAMP_SCALE, ramps
from .visual import add_visual, extract_visual
from .voice_quality import VQ_NAMES, voice_quality_features

__all__ = ["extract_features", "extract_all", "pitch_ranges"]


def _sound(utt: Utterance):
    y, sr = load_audio(utt.audio)
    return y, sr, parselmouth.Sound(y, sampling_frequency=sr)


def _bar(it, progress: bool, desc: str, total: int):
    if not progress:
        return it

    return bar(it, desc=desc, total=total, unit="take")


#: why a take cannot be measured (:func:`extract_features`, ``skip_unvoiced``)
NO_VOICED = "no voiced frame in the whole take: f0 cannot be measured (silence, noise or whisper?)"


def pitch_ranges(corpus: Corpus, *, settings: AcousticSettings = AcousticSettings(), progress: bool = False,
                 skip_unvoiced: bool = False) -> dict[str, tuple[float, float]]:
    """Per-actor pitch floor and ceiling (Hz) from a wide first pitch pass (``skip_unvoiced``: a take with no
    voiced frame adds nothing, else it raises :class:`~bayes_sfc.errors.UnvoicedError`)."""
    voiced: dict[str, list[np.ndarray]] = defaultdict(list)
    for u in _bar(corpus, progress, "pitch range", len(corpus)):
        _, _, snd = _sound(u)
        tr = measure_pitch(snd, floor=settings.first_pass_floor, ceiling=settings.first_pass_ceiling,
                           time_step=settings.time_step, path=u.audio)
        if not tr.voiced.any():
            if skip_unvoiced:
                continue
            raise UnvoicedError(u.audio, NO_VOICED)
        voiced[u.actor].append(tr.f0[tr.voiced])
    out = {}
    for actor, chunks in voiced.items():
        f = np.concatenate(chunks)
        if f.size < 10:
            raise InputError(None, f"actor {actor!r}: fewer than 10 voiced frames in all takes; "
                                   "cannot set a pitch range")
        out[actor] = pitch_range(f, settings)
    return out


def _provenance(corpus: Corpus) -> list[dict]:
    files = []
    seen = set()
    for u in corpus:
        for p in u.source_files:
            p = Path(p)
            if p in seen:
                continue
            seen.add(p)
            files.append({"path": str(p), "sha256": sha256_file(p)})
    return files


def extract_features(corpus: Corpus, *, settings: AcousticSettings = AcousticSettings(),
                     progress: bool = False, hash_files: bool = True, reference: FeatureSet | None = None,
                     voice_quality: bool = False, skip_unvoiced: bool = False) -> FeatureSet:
    """Measure melody, rhythm and energy of every syllable of every take.

    Parameters
    ----------
    corpus : Corpus
    settings : AcousticSettings
    progress : bool
        Show progress bars (tqdm).
    hash_files : bool
        Record the sha256 of every source file in the provenance.
    reference : FeatureSet, optional
        Measure with the rulers of this feature set instead of the corpus's own:
        its actors' pitch ranges, f0 and energy registers and its phone mean
        durations (actors it lacks get their own).  Used to measure converted
        takes exactly as the real takes they are compared with.
    skip_unvoiced : bool
        Leave out (and list in ``meta["skipped_unvoiced"]``) a take with no voiced frame.

    Raises
    ------
    InputError
        Empty corpus; an actor with (almost) no voiced frames; a take with no voiced frame
        (:class:`~bayes_sfc.errors.UnvoicedError` naming the file; with ``skip_unvoiced``: no take with one).
    """
    if len(corpus) == 0:
        raise InputError(None, f"corpus {corpus.name!r} holds no utterances")
    if settings.phone_means not in ("all", "neutral"):
        raise ValueError("phone_means must be 'all' or 'neutral'")
    ref_actors = reference.meta["actors"] if reference is not None else {}
    ranges, means = _rulers(corpus, settings, reference, progress=progress, skip_unvoiced=skip_unvoiced)
    tracks, energies, vqs = _measure_takes(corpus, ranges, settings, voice_quality=voice_quality, progress=progress,
                                           skip_unvoiced=skip_unvoiced)
    corpus, tracks, energies, vqs, skipped = _without_unvoiced(corpus, tracks, energies, vqs)
    actors_meta = _actors_meta(corpus, tracks, energies, ranges, ref_actors)
    cols = defaultdict(list)
    utt_rows = []
    for k, u in enumerate(corpus):
        for name, col in _syllable_columns(u, k, tracks[k], energies[k], actors_meta[u.actor], means, settings,
                                           vq=vqs[k] if voice_quality else None).items():
            cols[name].append(col)
        utt_rows.append(_utterance_row(u, tracks[k]))
    arrays = {k: np.concatenate(v) for k, v in cols.items()}
    arrays["utt"] = arrays["utt"].astype(np.int32)
    arrays["syl"] = arrays["syl"].astype(np.int32)
    meta = {
        "corpus": corpus.name, "neutral_style": corpus.neutral_style, "package_version": __version__,
        "schema_version": SCHEMA_VERSION, "settings": settings.as_dict(),
        "ramps": {"names": list(RAMP_NAMES), "scale": RAMP_SCALE,
                  "definition": "from_start=i/scale, to_end=(n-1-i)/scale, relative=(i+0.5)/n"},
        "actors": actors_meta, "phone_means_s": means,
        "f0_unit": "semitones re actor register (median neutral f0)",
        "sources": _provenance(corpus) if hash_files else [],
        **({"skipped_unvoiced": skipped} if skip_unvoiced else {}),
    }
    if voice_quality:
        meta["voice_quality"] = {"names": list(VQ_NAMES), "pitch_track": "second-pass Praat pitch", "max_formant_hz": 5500.0}
    return FeatureSet(arrays=arrays, utterances=utt_rows, meta=meta)


def _without_unvoiced(corpus: Corpus, tracks: list, energies: list, vqs: list):
    """The corpus and its measurements less the takes :func:`_measure_takes` found unvoiced (``None``), and
    those takes (id, audio, why).  :class:`~bayes_sfc.errors.UnvoicedError` when no take is left."""
    skipped = [{"id": u.id, "audio": str(u.audio), "why": NO_VOICED} for u, t in zip(corpus, tracks) if t is None]
    if not skipped:
        return corpus, tracks, energies, vqs, skipped
    keep = [k for k, t in enumerate(tracks) if t is not None]
    if not keep:
        raise UnvoicedError(None, f"corpus {corpus.name!r}: no take has a voiced frame; f0 cannot be measured")
    corpus = Corpus([corpus[k] for k in keep], name=corpus.name, neutral_style=corpus.neutral_style)
    return corpus, [tracks[k] for k in keep], [energies[k] for k in keep], [vqs[k] for k in keep] if vqs else vqs, skipped


def _rulers(corpus: Corpus, settings: AcousticSettings, reference: FeatureSet | None, *, progress: bool,
            skip_unvoiced: bool = False):
    """(pitch range per actor, phone mean durations): the rulers the takes are measured with.

    The reference feature set's where it has them (its actors' ranges, its phone
    means), else this corpus's own (a first pitch pass; the means of all takes or of
    the neutral ones, ``settings.phone_means``).
    """
    ref_actors = reference.meta["actors"] if reference is not None else {}
    own = Corpus([u for u in corpus if u.actor not in ref_actors], name=corpus.name, neutral_style=corpus.neutral_style)
    ranges = pitch_ranges(own, settings=settings, progress=progress, skip_unvoiced=skip_unvoiced) if len(own) else {}
    ranges.update({a: (m["pitch_floor_hz"], m["pitch_ceiling_hz"]) for a, m in ref_actors.items()})
    mean_src = [u for u in corpus if u.style == corpus.neutral_style] if settings.phone_means == "neutral" else list(corpus)
    means = phone_means(mean_src or list(corpus))
    if reference is not None:   # the reference's means; labels it never saw keep this corpus's own
        means.update(reference.meta["phone_means_s"])
    return ranges, means


def _measure_takes(corpus: Corpus, ranges: dict, settings: AcousticSettings, *, voice_quality: bool,
                   progress: bool, skip_unvoiced: bool = False):
    """The second pass over the audio: (pitch tracks, nucleus energies (dB), voice quality or ``[]``) per take;
    with ``skip_unvoiced``, ``None`` for each of a take with no voiced frame.

    Raises
    ------
    AudioError
        A take with no voiced frame (unless ``skip_unvoiced``).
    """
    tracks, energies, vqs = [], [], []
    for u in _bar(corpus, progress, "features", len(corpus)):
        y, sr, snd = _sound(u)
        lo, hi = ranges.get(u.actor, (settings.first_pass_floor, settings.first_pass_ceiling))
        tr = measure_pitch(snd, floor=lo, ceiling=hi, time_step=settings.time_step, path=u.audio)
        if not tr.voiced.any():
            if not skip_unvoiced:
                raise UnvoicedError(u.audio, NO_VOICED)
            tracks.append(None)
            energies.append(None)
            vqs += [None] if voice_quality else []
            continue
        tracks.append(tr)
        energies.append(np.array([nucleus_energy(y, sr, s.nucleus_phone.start, s.nucleus_phone.end)
                                  for s in u.syllables]))
        if voice_quality:
            vqs.append(voice_quality_features(y, sr, [(s.nucleus_phone.start, s.nucleus_phone.end)
                                                      for s in u.syllables], tr, path=u.audio)[0])
    return tracks, energies, vqs


def _actors_meta(corpus: Corpus, tracks: list, energies: list, ranges: dict, ref_actors: dict) -> dict:
    """Per actor: f0 and energy registers (medians of the neutral takes, else of all), pitch range, counts.

    An actor of the reference feature set keeps the reference's registers.
    """
    actors_meta = {}
    for actor in corpus.actors:
        idx = [k for k, u in enumerate(corpus) if u.actor == actor]
        if actor in ref_actors:
            actors_meta[actor] = {**ref_actors[actor], "n_takes": len(idx), "register_from": "reference feature set"}
            continue
        neu = [k for k in idx if corpus[k].style == corpus.neutral_style]
        src = neu or idx
        f = np.concatenate([tracks[k].f0[tracks[k].voiced] for k in src])
        e = np.concatenate([energies[k] for k in src])
        actors_meta[actor] = {"f0_ref_hz": float(np.median(f)), "energy_ref_db": float(np.nanmedian(e)),
                              "pitch_floor_hz": ranges[actor][0], "pitch_ceiling_hz": ranges[actor][1],
                              "register_from": "neutral" if neu else "all takes (no neutral take)",
                              "n_takes": len(idx)}
    return actors_meta


def _syllable_columns(u: Utterance, k: int, track, energy: np.ndarray, am: dict, means: dict,
                      settings: AcousticSettings, *, vq: np.ndarray | None) -> dict:
    """The per-syllable columns of take ``k`` (one row per syllable), in the feature set's column order."""
    n = u.n_syllables
    nuc = np.array([[s.nucleus_phone.start, s.nucleus_phone.end] for s in u.syllables])
    f0 = np.stack([stylise_f0(track, a, b, am["f0_ref_hz"], settings=settings) for a, b in nuc])
    C, exp = rhythm_coefficients(u, means, r=settings.r, D=settings.D)
    cols = {"utt": np.full(n, k), "syl": np.arange(n), "ramps": ramps(n), "f0": f0, "f0_mask": np.isfinite(f0),
            "C": C, "energy_db": energy, "energy": energy - am["energy_ref_db"], "expected": exp,
            "duration": np.array([s.duration for s in u.syllables]),
            "pause_after": np.array([s.pause_after for s in u.syllables]), "nucleus": nuc,
            "bounds": np.array([[s.start, s.end] for s in u.syllables]), "positions": position_features(u)}
    if vq is not None:
        cols["vq"] = vq
        cols["vq_mask"] = np.isfinite(vq)
    return cols


def _utterance_row(u: Utterance, track) -> dict:
    """The feature set's record of one take (identity, files, syllable texts, voiced fraction)."""
    return {"id": u.id, "actor": u.actor, "style": u.style, "sentence": u.sentence, "take": u.take,
            "n_syllables": u.n_syllables, "audio": str(u.audio),
            "alignment": None if u.textgrid is None else str(u.textgrid),
            "motion": None if u.motion is None else str(u.motion),
            "syllables": [s.text for s in u.syllables], "inventory": u.inventory,
            "voiced_fraction": float(track.voiced.mean())}


def extract_all(corpus: Corpus, *, settings: AcousticSettings = AcousticSettings(), visual: bool = True,
                channel_map: str = "auto", n_components: int = 8, seed: int = 0, progress: bool = False,
                hash_files: bool = True, voice_quality: bool = False) -> FeatureSet:
    """Acoustic features (and voice quality if asked), plus visual features and blinks when the corpus has motion files."""
    fs = extract_features(corpus, settings=settings, progress=progress, hash_files=hash_files,
                          voice_quality=voice_quality)
    if visual and any(u.motion is not None for u in corpus):
        fs = add_visual(fs, extract_visual(corpus, fs, channel_map=channel_map, n_components=n_components,
                                           seed=seed, progress=progress))
    return fs
