"""Turning an audio file plus an alignment into a checked :class:`Utterance`."""

from __future__ import annotations

from pathlib import Path

from ..errors import AlignmentError, InventoryError
from .audio import audio_duration
from .inventory import Inventory, detect_inventory, get_inventory
from .model import Phone, Utterance, Word
from .syllabify import syllabify, syllables_from_tier
from .textgrid import Alignment, read_textgrid

__all__ = ["make_utterance", "utterance_from_textgrid", "ALIGN_TOLERANCE"]

#: How far (seconds) an alignment may run past the end of its audio.
ALIGN_TOLERANCE = 0.05


#: Phones may overlap by at most this much (s): rounding in label files, not a second phone at the same time.
OVERLAP_TOLERANCE = 1e-4


def check_no_overlap(phones, *, path=None) -> None:
    """Raise :class:`AlignmentError` naming the first two phones (labels and times) that overlap."""
    def name(p):
        return repr(p.label) if p.label else "(pause)"

    for a, b in zip(phones, phones[1:]):
        if b.start < a.end - OVERLAP_TOLERANCE or b.start < a.start:
            raise AlignmentError(path, f"phones {name(a)} ({a.start:.3f}-{a.end:.3f} s) and {name(b)} "
                                       f"({b.start:.3f}-{b.end:.3f} s) overlap")


def make_utterance(*, id: str, actor: str, style: str, sentence: str, take: str, audio: str | Path,
                   phones, words=(), syllable_intervals=None, inventory: str | Inventory = "auto",
                   alignment_path: str | Path | None = None, motion: str | Path | None = None,
                   strict: bool = True, extra: dict | None = None, check_audio: bool = True) -> Utterance:
    """Check an alignment against its audio, syllabify, and build the utterance.

    Raises
    ------
    AudioError
        The audio is missing, corrupt or empty.
    AlignmentError
        The alignment runs past the end of the audio, or has no phones.
    InventoryError
        A phone outside the inventory, or a syllable without a vowel.
    """
    audio = Path(audio)
    where = alignment_path if alignment_path is not None else audio
    phones = tuple(phones)
    words = tuple(words)
    check_no_overlap(phones, path=where)
    speech = [p for p in phones if not p.is_pause]
    if not speech:
        raise AlignmentError(where, "alignment holds no phones (only pauses)")
    if check_audio:
        dur = audio_duration(audio)
        last = max(p.end for p in speech)
        if last > dur + ALIGN_TOLERANCE:
            raise AlignmentError(where, f"alignment runs to {last:.3f} s but the audio {audio.name} lasts "
                                        f"{dur:.3f} s: they do not belong together")
    inv = detect_inventory([p.label for p in speech], path=where) if inventory == "auto" else (
        get_inventory(inventory) if isinstance(inventory, str) else inventory)
    if syllable_intervals is not None:
        syls = syllables_from_tier(phones, syllable_intervals, inv, words=words, path=where, strict=strict)
        dropped = 0
    else:
        syls, dropped = syllabify(phones, inv, words=words, path=where, strict=strict)
    if not syls:
        raise InventoryError(where, "no syllable found: no phone is a vowel of the "
                                    f"{inv.name} inventory")
    ex = dict(extra or {})
    if dropped:
        ex["dropped_fragments"] = dropped
    return Utterance(id=id, actor=actor, style=style, sentence=sentence, take=take, audio=audio,
                     phones=phones, syllables=syls, words=words,
                     textgrid=None if alignment_path is None else Path(alignment_path),
                     motion=None if motion is None else Path(motion), inventory=inv.name, extra=ex)


def utterance_from_textgrid(*, id: str, actor: str, style: str, sentence: str, take: str,
                            audio: str | Path, textgrid: str | Path, inventory: str | Inventory = "auto",
                            motion=None, phone_tier=None, word_tier=None, syllable_tier=None,
                            strict: bool = True) -> Utterance:
    """Read a TextGrid and build the utterance (see :func:`make_utterance`)."""
    al: Alignment = read_textgrid(textgrid, phone_tier=phone_tier, word_tier=word_tier,
                                  syllable_tier=syllable_tier)
    return make_utterance(id=id, actor=actor, style=style, sentence=sentence, take=take, audio=audio,
                          phones=al.phones, words=al.words, syllable_intervals=al.syllables,
                          inventory=inventory, alignment_path=textgrid, motion=motion, strict=strict)
