"""Alignments recovered from the Montreal Forced Aligner's alignment plots (SVG).

The MFA documentation ships, for one English sentence said at two speaking
rates, the audio and an svglite plot of waveform, spectrogram and alignment,
but no TextGrid.  The plot draws each alignment tier as a row of ``<rect>``
boxes stroked ``#FFC300``, each with a ``<text>`` label centred in it: the
upper row is the word tier, the lower row the phone tier.  Below them an x
axis carries ``<text>`` tick labels ``0``, ``1``, ``2`` ... (seconds).

:func:`read_alignment_svg` maps x to time by a least-squares line through the
tick labels' (x, value) pairs, reads each row's boxes as intervals and fills
the gaps between boxes (and from the plot's left edge to the first box, and
from the last box to the right edge) with pauses ``Phone("", t0, t1)``.
Times are rounded to 0.1 ms: svglite writes coordinates to 0.01 px, about
0.05 ms at the plots' 180 to 200 px per second, and a time within 1 ms of 0
at the panel's left edge is taken as 0.

The Japanese plots of the same folder (``japanese_fast.svg``,
``japanese_slow.svg``) hold only waveform and spectrogram panels, no tier
boxes, so :func:`svg_corpus` reads the English takes only by default.
"""

from __future__ import annotations

# The standard library's ElementTree is enough: svglite writes plain SVG (no
# entities, no external references), so no XML or SVG dependency is needed.
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from ..errors import AlignmentError, InputError
from .assemble import make_utterance
from .model import Corpus, Phone, Word
from .textgrid import Alignment

__all__ = ["TIER_STROKE", "SVG_TAKES", "read_alignment_svg", "svg_corpus"]

#: Stroke colour of the tier boxes in MFA's plots.
TIER_STROKE = "#ffc300"

#: The takes of the ``mfa_rate_pairs`` fixture: stem -> (actor, sentence, style, take, inventory).
SVG_TAKES = {
    "english_fast": ("mfa_en", "red_fox", "fast", "1", "en-ipa"),
    "english_slow": ("mfa_en", "red_fox", "slow", "1", "en-ipa"),
    "japanese_fast": ("mfa_ja", "akagitsune", "fast", "1", "ja-ipa"),
    "japanese_slow": ("mfa_ja", "akagitsune", "slow", "1", "ja-ipa"),
}

_TOL = 0.05  # px: boxes closer than this touch (svglite rounds to 0.01 px)


@dataclass(frozen=True)
class _Box:
    x0: float
    x1: float
    y0: float
    y1: float


@dataclass(frozen=True)
class _Text:
    x: float
    y: float
    text: str


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _num(el: ET.Element, name: str) -> float | None:
    try:
        return float(el.get(name, ""))
    except ValueError:
        return None


def _style(el: ET.Element) -> dict[str, str]:
    out = {}
    for part in el.get("style", "").split(";"):
        k, _, v = part.partition(":")
        if k.strip():
            out[k.strip().lower()] = v.strip().lower()
    if el.get("stroke"):
        out.setdefault("stroke", el.get("stroke").strip().lower())
    return out


def _load(path: Path) -> ET.Element:
    if not path.is_file():
        raise AlignmentError(path, "SVG file not found")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise AlignmentError(path, f"not a readable SVG file (XML error: {e})") from None
    except (OSError, UnicodeError, ValueError) as e:
        raise AlignmentError(path, f"not a readable SVG file ({e})") from None
    if _local(root.tag) != "svg":
        raise AlignmentError(path, f"root element is <{_local(root.tag)}>, not <svg>")
    return root


def _boxes(root: ET.Element) -> list[_Box]:
    out = []
    for el in root.iter():
        if _local(el.tag) != "rect" or _style(el).get("stroke") != TIER_STROKE:
            continue
        x, y, w, h = (_num(el, k) for k in ("x", "y", "width", "height"))
        if None not in (x, y, w, h) and w > 0 and h > 0:
            out.append(_Box(x, x + w, y, y + h))
    return out


def _texts(root: ET.Element) -> list[_Text]:
    out = []
    for el in root.iter():
        if _local(el.tag) == "text":
            x, y = _num(el, "x"), _num(el, "y")
            if x is not None and y is not None:
                out.append(_Text(x, y, "".join(el.itertext()).strip()))
    return out


def _rows(boxes: Sequence[_Box], path: Path) -> tuple[list[_Box], list[_Box]]:
    """(word boxes, phone boxes): the boxes grouped by their top edge, upper row first."""
    rows: dict[float, list[_Box]] = {}
    for b in boxes:
        key = next((k for k in rows if abs(k - b.y0) < 0.5), b.y0)
        rows.setdefault(key, []).append(b)
    if len(rows) != 2:
        raise AlignmentError(path, f"expected 2 rows of tier boxes (stroke {TIER_STROKE.upper()}), "
                                   f"found {len(rows)}")
    upper, lower = (sorted(rows[k], key=lambda b: b.x0) for k in sorted(rows))
    return upper, lower


def _inside(t: _Text, b: _Box) -> bool:
    return b.x0 - _TOL <= t.x <= b.x1 + _TOL and b.y0 <= t.y <= b.y1


def _axis(texts: Iterable[_Text], boxes: Sequence[_Box], path: Path) -> tuple[float, float]:
    """(slope, intercept) of time = slope * x + intercept from the numeric tick labels."""
    rows: dict[float, list[tuple[float, float]]] = {}
    for t in texts:
        if any(_inside(t, b) for b in boxes):
            continue
        try:
            v = float(t.text)
        except ValueError:
            continue
        key = next((k for k in rows if abs(k - t.y) < 0.5), t.y)
        rows.setdefault(key, []).append((t.x, v))
    ticks = max(rows.values(), key=len, default=[])
    if len({v for _, v in ticks}) < 2:
        raise AlignmentError(path, "no time axis: fewer than 2 numeric tick labels")
    x, v = np.array(ticks).T
    slope, icpt = np.polyfit(x, v, 1)
    resid = np.abs(slope * x + icpt - v).max()
    if not slope > 0 or resid > 0.01 * (v.max() - v.min()):
        raise AlignmentError(path, f"tick labels do not lie on a linear time axis (worst misfit {resid:.3g} s)")
    return float(slope), float(icpt)


def _panel(root: ET.Element, band: tuple[float, float]) -> tuple[float, float] | None:
    """x range of the horizontal frame lines bounding the tier panel, if drawn."""
    xs = []
    for el in root.iter():
        if _local(el.tag) != "line":
            continue
        x1, y1, x2, y2 = (_num(el, k) for k in ("x1", "y1", "x2", "y2"))
        if None in (x1, y1, x2, y2) or abs(y1 - y2) > 0.01:
            continue
        if band[0] - 1 <= y1 <= band[1] + 1:
            xs += [x1, x2]
    return (min(xs), max(xs)) if xs else None


def _intervals(boxes: Sequence[_Box], texts: Sequence[_Text], path: Path, tier: str) -> list[tuple[float, float, str]]:
    """(x0, x1, label) per box in x order; touching boxes share their boundary."""
    out: list[tuple[float, float, str]] = []
    for b in boxes:
        inside = sorted((t for t in texts if _inside(t, b)), key=lambda t: abs(t.x - 0.5 * (b.x0 + b.x1)))
        x0 = b.x0
        if out:
            prev = out[-1][1]
            if x0 < prev - _TOL:
                raise AlignmentError(path, f"{tier} boxes overlap at x = {x0:.2f}")
            if x0 - prev <= _TOL:
                x0 = prev
        out.append((x0, b.x1, inside[0].text if inside else ""))
    return out


def _phones(iv: Sequence[tuple[float, float, str]], lo: float, hi: float) -> list[Phone]:
    phones: list[Phone] = []
    cur = lo
    for t0, t1, lab in iv:
        if t0 > cur:
            phones.append(Phone("", cur, t0))
        phones.append(Phone(lab, t0, t1))
        cur = t1
    if hi > cur:
        phones.append(Phone("", cur, hi))
    return phones


def read_alignment_svg(path: str | Path) -> Alignment:
    """Read the word and phone tiers drawn in an MFA alignment plot.

    Parameters
    ----------
    path : str or Path
        An svglite SVG as in MFA's documentation.

    Returns
    -------
    Alignment
        Phones (gaps between boxes filled with pauses ``""``), words (labelled
        boxes of the upper row), ``syllables=None``, ``xmin``/``xmax`` the times
        at the tier panel's edges, ``tier_names=("words", "phones")``.

    Raises
    ------
    AlignmentError
        Missing or malformed file, not two rows of tier boxes, no linear time
        axis, overlapping boxes, or a box before time 0.
    """
    path = Path(path)
    root = _load(path)
    boxes = _boxes(root)
    if not boxes:
        raise AlignmentError(path, f"no alignment tiers: no <rect> stroked {TIER_STROKE.upper()}")
    upper, lower = _rows(boxes, path)
    texts = _texts(root)
    slope, icpt = _axis(texts, boxes, path)

    def t(x: float) -> float:
        return round(slope * x + icpt, 4)

    words_x, phones_x = _intervals(upper, texts, path, "word"), _intervals(lower, texts, path, "phone")
    edge = _panel(root, (min(b.y0 for b in boxes), max(b.y1 for b in boxes)))
    first, last = min(phones_x[0][0], words_x[0][0]), max(phones_x[-1][1], words_x[-1][1])
    lo, hi = (min(edge[0], first), max(edge[1], last)) if edge else (None, last)
    xmin = 0.0 if lo is None or abs(t(lo)) <= 1e-3 else t(lo)
    if xmin < 0 or t(first) < -1e-3:
        raise AlignmentError(path, f"tier boxes start before time 0 ({min(xmin, t(first)):.3f} s)")
    phones = _phones([(max(xmin, t(a)), t(b), lab) for a, b, lab in phones_x], xmin, t(hi))
    words = tuple(Word(lab, max(xmin, t(a)), t(b)) for a, b, lab in words_x if lab)
    return Alignment(phones=tuple(phones), words=words, syllables=None, xmin=xmin, xmax=t(hi),
                     tier_names=("words", "phones"))


def svg_corpus(path: str | Path, *, languages: Sequence[str] = ("english",), strict: bool = True) -> Corpus:
    """The ``mfa_rate_pairs`` fixture as a corpus: one sentence at two speaking rates.

    Parameters
    ----------
    path : str or Path
        The folder holding ``english_fast.wav`` / ``.svg`` and the others of
        :data:`SVG_TAKES`.
    languages : sequence of str
        Which takes to read (``"english"``, ``"japanese"``).  The Japanese plots
        draw no alignment tiers, so asking for them raises :class:`AlignmentError`.
    strict : bool
        Raise for phones outside the inventory.

    Returns
    -------
    Corpus
        Named ``mfa_rate_pairs``, neutral style ``slow``; utterance ids are the
        file stems (``english_fast``), styles ``fast``/``slow``.

    Raises
    ------
    InputError
        The folder or a take's wav or SVG is missing.
    AlignmentError, AudioError, InventoryError
        From the SVG and :func:`~bayes_sfc.corpus.assemble.make_utterance`.
    """
    root = Path(path)
    if not root.is_dir():
        raise InputError(root, "folder not found")
    utts = []
    for stem, (actor, sentence, style, take, inv) in SVG_TAKES.items():
        if stem.split("_")[0] not in languages:
            continue
        wav, svg = root / f"{stem}.wav", root / f"{stem}.svg"
        for f in (wav, svg):
            if not f.is_file():
                raise InputError(f, "file of the MFA rate-pair fixture not found")
        al = read_alignment_svg(svg)
        utts.append(make_utterance(id=stem, actor=actor, style=style, sentence=sentence, take=take, audio=wav,
                                   phones=al.phones, words=al.words, inventory=inv, alignment_path=svg,
                                   strict=strict))
    return Corpus(utts, name="mfa_rate_pairs", neutral_style="slow")
