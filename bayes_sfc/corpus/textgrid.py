"""Praat TextGrid reading (through parselmouth) with tier auto-detection.

Praat's own reader is used, so every TextGrid flavour Praat writes (long and
short text, UTF-8/UTF-16, binary) is accepted.  Interval tiers are then matched
to roles by name, case-insensitively:

=========  ==============================================================
role       names tried, in order
=========  ==============================================================
phones     ``phones``, ``phone``, ``phoneme``, ``phonemes``, ``PHON``,
           ``segments``, ``segment``, ``MAU``
words      ``words``, ``word``, ``ORTHOGRAPHE``, ``ortho``, ``ORT``
syllables  ``syllables``, ``syllable``, ``SYLL``, ``syll``, ``syl``
=========  ==============================================================

This covers MFA (``phones``/``words``), Praat's SpeechSynthesizer
(``phoneme``/``word``) and the 7-tier French SFC files (``PHON``/``SYLL``/
``ORTHOGRAPHE``).  Any role can be overridden by naming the tier.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import parselmouth
from parselmouth.praat import call

from ..errors import AlignmentError
from ..io import atomic_write_text
from .model import PAUSE_LABELS, Phone, Word

__all__ = ["Alignment", "read_textgrid", "write_textgrid", "TIER_NAMES"]

TIER_NAMES = {
    "phones": ("phones", "phone", "phoneme", "phonemes", "phon", "segments", "segment", "mau"),
    "words": ("words", "word", "orthographe", "ortho", "ort"),
    "syllables": ("syllables", "syllable", "syll", "syl"),
}


@dataclass(frozen=True)
class Alignment:
    """What a TextGrid says about one utterance."""

    phones: tuple[Phone, ...]
    words: tuple[Word, ...]
    syllables: tuple[tuple[float, float, str], ...] | None
    xmin: float
    xmax: float
    tier_names: tuple[str, ...]


def _intervals(tg, index: int) -> list[tuple[float, float, str]]:
    n = int(call(tg, "Get number of intervals", index))
    out = []
    for i in range(1, n + 1):
        t0 = float(call(tg, "Get start time of interval", index, i))
        t1 = float(call(tg, "Get end time of interval", index, i))
        out.append((t0, t1, call(tg, "Get label of interval", index, i)))
    return out


def _pick(role: str, names: Sequence[str], interval: Sequence[bool], override: str | None, path) -> int | None:
    if override is not None:
        for i, n in enumerate(names):
            if n == override:
                if not interval[i]:
                    raise AlignmentError(path, f"tier {override!r} is a point tier, not an interval tier")
                return i
        raise AlignmentError(path, f"no tier named {override!r} (tiers: {', '.join(names)})")
    lowered = [n.strip().lower() for n in names]
    for cand in TIER_NAMES[role]:
        for i, n in enumerate(lowered):
            if n == cand and interval[i]:
                return i
    return None


def read_textgrid(path: str | Path, *, phone_tier: str | None = None, word_tier: str | None = None,
                  syllable_tier: str | None = None) -> Alignment:
    """Read phones, words and (optional) syllables from a TextGrid.

    Parameters
    ----------
    path : str or Path
    phone_tier, word_tier, syllable_tier : str, optional
        Tier names overriding the auto-detection (see module docstring).

    Raises
    ------
    AlignmentError
        Missing or unreadable file, no phone tier, labelled intervals of zero
        length.
    """
    path = Path(path)
    if not path.is_file():
        raise AlignmentError(path, "TextGrid file not found")
    try:
        tg = parselmouth.read(str(path))
    except parselmouth.PraatError as e:
        first = next((ln for ln in str(e).splitlines() if ln.strip()), "unreadable")
        raise AlignmentError(path, f"not a readable TextGrid ({first.strip()})") from None
    if not isinstance(tg, parselmouth.TextGrid):
        raise AlignmentError(path, f"file holds a Praat {type(tg).__name__}, not a TextGrid")
    n = int(call(tg, "Get number of tiers"))
    names = [call(tg, "Get tier name", i) for i in range(1, n + 1)]
    interval = [bool(call(tg, "Is interval tier", i)) for i in range(1, n + 1)]
    ip = _pick("phones", names, interval, phone_tier, path)
    if ip is None:
        raise AlignmentError(path, f"no phone tier found (tiers: {', '.join(names) or 'none'}); "
                                   "name one with phone_tier=")
    iw = _pick("words", names, interval, word_tier, path)
    isy = _pick("syllables", names, interval, syllable_tier, path)
    phones = []
    for t0, t1, lab in _intervals(tg, ip + 1):
        lab = lab.strip()
        if t1 - t0 <= 1e-9:
            if lab and lab not in PAUSE_LABELS:
                raise AlignmentError(path, f"phone {lab!r} at {t0:.3f} s has zero length")
            continue
        phones.append(Phone(lab, t0, t1))
    words = ()
    if iw is not None:
        # punctuation-only labels ("." closing a sentence) are not words
        words = tuple(Word(lab.strip(), t0, t1) for t0, t1, lab in _intervals(tg, iw + 1)
                      if t1 > t0 and any(ch.isalnum() for ch in lab) and lab.strip() not in PAUSE_LABELS)
    syls = None
    if isy is not None:
        syls = tuple((t0, t1, lab) for t0, t1, lab in _intervals(tg, isy + 1)
                     if t1 > t0 and lab.strip() and lab.strip() not in PAUSE_LABELS)
    return Alignment(phones=tuple(phones), words=words, syllables=syls,
                     xmin=float(call(tg, "Get start time")), xmax=float(call(tg, "Get end time")),
                     tier_names=tuple(names))


def write_textgrid(path: str | Path, *, xmax: float, tiers: Sequence[tuple[str, Sequence[tuple[float, float, str]]]],
                   xmin: float = 0.0) -> None:
    """Write interval tiers as a long-format text TextGrid (UTF-8), atomically.

    Gaps between intervals are filled with empty intervals, as Praat requires.
    """
    def esc(s: str) -> str:
        return s.replace('"', '""')

    xmin, xmax = float(xmin), float(xmax)
    lines = ['File type = "ooTextFile"', 'Object class = "TextGrid"', "",
             f"xmin = {xmin!r}", f"xmax = {xmax!r}", "tiers? <exists>", f"size = {len(tiers)}", "item []:"]
    for k, (name, ivs) in enumerate(tiers, 1):
        filled = []
        t = xmin
        for t0, t1, lab in sorted((float(a), float(b), str(c)) for a, b, c in ivs):
            if t0 > t + 1e-9:
                filled.append((t, t0, ""))
            t0 = max(t0, t)
            if t1 > t0:
                filled.append((t0, t1, lab))
                t = t1
        if t < xmax - 1e-9:
            filled.append((t, xmax, ""))
        lines += [f"    item [{k}]:", '        class = "IntervalTier"', f'        name = "{esc(name)}"',
                  f"        xmin = {xmin!r}", f"        xmax = {xmax!r}", f"        intervals: size = {len(filled)}"]
        for j, (t0, t1, lab) in enumerate(filled, 1):
            lines += [f"        intervals [{j}]:", f"            xmin = {t0!r}", f"            xmax = {t1!r}",
                      f'            text = "{esc(lab)}"']
    atomic_write_text(path, "\n".join(lines) + "\n")
