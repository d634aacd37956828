"""Reading the Berlin Database of Emotional Speech (EmoDB) with its label files.

Layout of an EmoDB folder (SPEC §3)::

    wav/03a01Fa.wav              16 kHz mono audio
    lablaut/03a01Faxx.lablaut    phone labels (xlabel format, latin-1)
    labsilb/03a01Fa.labsilb      syllable labels with a stress value (xlabel)
    silb/03a01Fa.silb            syllable start times, ``<time>\\t<label>`` lines

A file name is ``SS TTT E V``: speaker (``03``), sentence code (``a01`` ..
``b10``), emotion letter (:data:`EMOTIONS`) and take letter.  Only takes with
audio are read; label files of other speakers are ignored.  When a take has
no ``labsilb`` file (6 of the 73 takes here), its ``silb`` file, which holds
the same syllable start times without stress values, is used instead.

xlabel format
-------------
Header lines, a line holding only ``#``, then one line per label::

    <time> <colour> <label>[<tab or spaces><diacritics>[<tab or spaces><stress>]]

Times are **segment starts**; the label ``.`` marks the end of the last
segment.  This was checked against the audio (:func:`label_time_convention`):
over the 73 takes, the audio before the first time and after the ``.`` time
is much quieter than the speech next to it, and vowels are much louder than
consonants only when a label is read as the start of its segment (medians
over files: +31.6 dB after vs before the first time, +20.0 dB before vs after
``.``, within 100 ms windows; vowels minus other segments +13.1 dB read as
starts, +0.5 dB read as ends).  The colour
(``-1`` or ``125``) means nothing to us.  A line whose label field is empty,
or holds only a diacritic (``+hoe``, ``-lar``, ``[+eng`` ...), is an *event*
(the start or end of a voice-quality stretch), not a segment: the previous
segment continues through it.

Label normalisation
-------------------
:func:`classify_label` says what a raw label is; :func:`normalise_label` gives
the ``de-sampa`` phone it contributes (``""`` for a pause, ``None`` for a line
that is not a segment of its own).  Every label occurring in the 73 lablaut
files with audio is covered:

=======================  ============  ===========================================
raw label                result        why
=======================  ============  ===========================================
``a``, ``E6``, ``aI``,   unchanged     known to ``de-sampa`` (vowels incl. ``6``,
``9``, ``@6``, ``I@``,                 ``@6``, ``@a``, ``I@``, ``AO``/``aO``;
``AO``, ``@a``, ``?``,                 glottal stop ``?``; tap ``4`` (in
``4``, ``B``, ``D``,                   *gerade*, *runter*); narrow allophone
``V``, ``H``, ``L``,                   labels: ``B``/``D`` lenited b/d, ``V``
``R``, ``X`` ...                       approximant w, ``H`` voiced h, ``L`` an
                                       l variant, ``R``/``X`` uvular r as
                                       approximant/fricative.  Kept as they
                                       are: the inventory lists them all)
``_t``, ``_d``, ``_k``   stop ``t`` …  closure: starts the stop phone
``t``, ``d``, ``p`` …    stop          closure written without ``_``: same
``!t``, ``!d``, ``!b``…  merged        release: joins the stop before it
``!``                    merged        release with its stop letter missing
                                       (09a07Na ``t ! tasp``)
``tasp``, ``kasp``,      merged        aspiration: joins the stop before it
``dasp``, ``gasp`` …
``ss``                   ``s``         geminate across a word boundary
                                       (*es soweit*): one long ``s``
``I+nas``                ``I``         diacritic typed without its tab
``(``                    pause ``""``  pause (also a syllable ``(`` in labsilb)
``(gef``                 pause ``""``  pause with a note (``(`` + comment);
                                       0.08 to 1.3 s long, not speech
``+sth``, ``-lar``,      event         diacritic typed in the label field: the
``+tie``, ``[+eng`` …                  previous segment continues (``[+eng``
                                       in 09a07Eb opens a stretch closed by
                                       ``. -eng]``; the 117 ms after it are
                                       voiced at -25 dB, like the ``i`` before)
``hoe``                  event         ``-hoe`` with its sign lost: it closes
                                       the ``+hoe`` opened on the vowel before
                                       (09b10Aa, *sie immer*: voiced, -13 dB,
                                       not a pause)
empty                    event         diacritic-only line (``\\t+hoe``)
``.``                    end           end of the last segment
=======================  ============  ===========================================

*Stop merging rule.*  A closure (``_t``, or a stop label ``t``) starts a
phone; a release (``!t`` or ``!``) that directly follows a stop phone extends
it, and so does an aspiration (``tasp``) that follows the same stop.  The
merged phone keeps the label of its first part (``d`` … ``!t`` is one ``d``:
a devoiced final ``d``).  A release or aspiration with no stop before it (the
closure silence was labelled as part of a pause) starts a new phone of its
stop; a bare ``!`` with no stop before it joins the pause.  Two plain stop
labels in a row (``t t`` in *Tüten* with nasal release) stay two phones.  A
segment starting where the next one starts (zero length) is dropped.  Blanks
around labels are removed; a label outside this table raises
:class:`~bayes_sfc.errors.LabelFileError` when ``strict`` (else it is read as
a pause).  Pauses from time 0 to the first label and from ``.`` to the end of
the audio are added, so the phones tile the whole recording.

Syllables come from the labsilb (or silb) start times; labels starting with
``(`` mark pauses and are not syllables.  A phone belongs to the syllable
holding its midpoint; a syllable interval left without a vowel or sonorant
(the speaker elided its vowel: *g'rade*, *könnt' ich's*; 29 intervals in 21
takes) is joined to the syllable before it (:func:`fit_syllables`).  Words
are not labelled in EmoDB: utterances have no words.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple, Sequence

import numpy as np

from ..errors import InputError, LabelFileError
from ..progress import bar
from .assemble import make_utterance
from .audio import audio_duration, load_audio
from .inventory import get_inventory
from .model import Corpus, Phone, Utterance

__all__ = [
    "EMOTIONS",
    "LabelInfo",
    "TimeConvention",
    "classify_label",
    "label_time_convention",
    "normalise_label",
    "parse_emodb_name",
    "parse_silb",
    "parse_xlabel",
    "phones_from_labels",
    "fit_syllables",
    "read_emodb",
    "read_emodb_take",
    "syllable_intervals",
]

#: Emotion letters of EmoDB file names and the style names we give them.
EMOTIONS = {
    "W": "anger",  # Wut / Ärger
    "L": "boredom",  # Langeweile
    "E": "disgust",  # Ekel
    "A": "fear",  # Angst
    "F": "joy",  # Freude
    "T": "sadness",  # Trauer
    "N": "neutral",
}

INVENTORY = "de-sampa"

_NAME = re.compile(r"^(\d\d)([ab]\d\d)([A-Z])([a-z])$")
_LINE = re.compile(r"^[ \t]*(\S+)[ \t]+(\S+)(?:[ \t](.*))?$")
#: Diacritic names of the EmoDB labellers (``+sth`` voiced, ``+lar`` laryngealised, ...).
_DIACRITICS = frozenset({"asp", "beh", "den", "det", "eng", "fal", "flu", "fr", "ger", "ges", "har", "hoe",
                         "lab", "lac", "lar", "lat", "na", "nas", "pal", "rue", "sil", "spr", "sth", "tie",
                         "ung", "vel", "vor", "zen"})
_STOPS = frozenset({"p", "b", "t", "d", "k", "g"})


# --------------------------------------------------------------------------- parsing

def _read_text(path: Path, what: str) -> str:
    """The file decoded as latin-1, refusing files that are clearly not text."""
    if not path.is_file():
        raise LabelFileError(path, f"{what} not found")
    try:
        data = path.read_bytes()
    except OSError as e:
        raise LabelFileError(path, f"cannot read {what} ({e.strerror or e})") from None
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise LabelFileError(path, f"{what} is UTF-16 text; EmoDB label files are latin-1")
    if b"\x00" in data:
        raise LabelFileError(path, f"{what} holds NUL bytes: a binary or UTF-16 file, not latin-1 text")
    return data.decode("latin-1")


def _lines(text: str) -> list[str]:
    # split on \n only: str.splitlines() would also split on latin-1 \x85, \x1c ...
    return [ln.rstrip("\r") for ln in text.split("\n")]


def _time(path: Path, lineno: int, tok: str, prev: float | None) -> float:
    try:
        t = float(tok)
    except ValueError:
        t = math.nan
    if not math.isfinite(t):
        raise LabelFileError(path, f"line {lineno}: time {tok[:20]!r} is not a number")
    if t < 0:
        raise LabelFileError(path, f"line {lineno}: negative time {t:g} s")
    if prev is not None and t < prev:
        raise LabelFileError(path, f"line {lineno}: time {t:.6f} s goes back before the previous "
                                   f"label's {prev:.6f} s")
    return t


def _split_field(field: str) -> tuple[str, str]:
    """(label, rest) of what follows the colour; an empty label when it starts with a blank."""
    if not field or field[:1].isspace():
        return "", "\t".join(field.split())
    parts = field.split(None, 1)
    return parts[0], "\t".join(parts[1].split()) if len(parts) > 1 else ""


def parse_xlabel(path: str | Path) -> list[tuple[float, str, str]]:
    """Read an xlabel (ESPS) label file: header, ``#``, then time/colour/label lines.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    list of (float, str, str)
        ``(time, label, rest)`` per label line, in file order.  ``label`` is empty
        for diacritic-only lines; ``rest`` holds the diacritic and stress fields
        joined by tabs.  Blank lines are skipped.

    Raises
    ------
    LabelFileError
        Missing file, UTF-16 or binary content, no ``#`` line ending the header,
        a line that is not ``<time> <colour> [label]``, a time that is not a
        finite non-negative number, or times going backwards.

    Examples
    --------
    >>> import tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "x.lablaut")
    >>> _ = open(p, "w").write("nfields 1\\n#\\n  0.10 -1 a\\t+lar\\t2\\n  0.20 -1 \\t-lar\\n  0.30 -1 .\\n")
    >>> parse_xlabel(p)
    [(0.1, 'a', '+lar\\t2'), (0.2, '', '-lar'), (0.3, '.', '')]
    """
    path = Path(path)
    lines = _lines(_read_text(path, "label file"))
    sep = next((i for i, ln in enumerate(lines) if ln.strip() == "#"), None)
    if sep is None:
        raise LabelFileError(path, "no '#' line ending the header: not an xlabel file")
    out: list[tuple[float, str, str]] = []
    prev = None
    for i in range(sep + 1, len(lines)):
        ln = lines[i]
        if not ln.strip():
            continue
        m = _LINE.match(ln)
        if m is None:
            raise LabelFileError(path, f"line {i + 1}: expected '<time> <colour> <label>', got {ln.strip()[:40]!r}")
        t = _time(path, i + 1, m.group(1), prev)
        if not re.fullmatch(r"[+-]?\d+", m.group(2)):
            raise LabelFileError(path, f"line {i + 1}: colour {m.group(2)[:20]!r} is not an integer")
        label, rest = _split_field(m.group(3) or "")
        out.append((t, label, rest))
        prev = t
    return out


def parse_silb(path: str | Path) -> list[tuple[float, str]]:
    """Read a ``silb`` file: ``<time> <label>`` lines (syllable starts, ``.`` the end).

    Raises
    ------
    LabelFileError
        Missing or binary file, an unparseable time, times going backwards.
    """
    path = Path(path)
    out: list[tuple[float, str]] = []
    prev = None
    for i, ln in enumerate(_lines(_read_text(path, "syllable file")), 1):
        parts = ln.split(None, 1)
        if not parts:
            continue
        t = _time(path, i, parts[0], prev)
        out.append((t, parts[1].strip() if len(parts) > 1 else ""))
        prev = t
    return out


# --------------------------------------------------------------------------- labels

class LabelInfo(NamedTuple):
    """What a raw lablaut label is.

    ``kind`` is one of ``phone``, ``closure``, ``release``, ``aspiration``,
    ``pause``, ``event`` (not a segment), ``end`` (the ``.`` mark), ``unknown``;
    ``phone`` the de-sampa phone it contributes (``""`` for a pause, ``None``
    when the line is no segment or the stop is not named).
    """

    kind: str
    phone: str | None


def classify_label(raw: str) -> LabelInfo:
    """Classify one raw lablaut label (see the table in the module docstring).

    Examples
    --------
    >>> classify_label("_t"), classify_label("!d"), classify_label("kasp")
    (LabelInfo(kind='closure', phone='t'), LabelInfo(kind='release', phone='d'), \
LabelInfo(kind='aspiration', phone='k'))
    >>> classify_label("(gef"), classify_label("+hoe"), classify_label("ss")
    (LabelInfo(kind='pause', phone=''), LabelInfo(kind='event', phone=None), LabelInfo(kind='phone', phone='s'))
    """
    lab = raw.strip()
    inv = get_inventory(INVENTORY)
    if lab == ".":
        return LabelInfo("end", None)
    if not lab or lab[0] in "+-[" or lab.endswith("]") or lab in _DIACRITICS:
        return LabelInfo("event", None)
    if lab.startswith("(") or lab in ("#", "_", "sil", "pau"):
        return LabelInfo("pause", "")
    if lab in inv.phones:
        return LabelInfo("closure" if lab in _STOPS else "phone", lab)
    if lab[0] == "_" and lab[1:] in _STOPS:
        return LabelInfo("closure", lab[1:])
    if lab == "!" or (lab[0] == "!" and lab[1:] in _STOPS):
        return LabelInfo("release", lab[1:] or None)
    if lab.endswith("asp") and lab[:-3] in _STOPS:
        return LabelInfo("aspiration", lab[:-3])
    if len(lab) == 2 and lab[0] == lab[1] and lab[0] in inv.consonants:
        return LabelInfo("phone", lab[0])
    m = re.match(r"^(.+?)[+-]", lab)
    if m and m.group(1) in inv.phones:
        return classify_label(m.group(1))
    return LabelInfo("unknown", lab)


def normalise_label(raw: str) -> str | None:
    """The de-sampa phone a raw lablaut label stands for.

    Returns
    -------
    str or None
        A phone of the ``de-sampa`` inventory, ``""`` for a pause or noise, or
        ``None`` for a line that is not a segment of its own (an event, the end
        mark ``.``, a bare release ``!`` that belongs to the stop before it).
        Labels outside the table of the module docstring come back stripped but
        otherwise unchanged (the inventory check then names them).

    Examples
    --------
    >>> [normalise_label(x) for x in ["_t", "!t", "tasp", "ss", "I+nas", "(", "hoe", "4", "."]]
    ['t', 't', 't', 's', 'I', '', None, '4', None]
    """
    return classify_label(raw).phone


def _extend(phones: list[Phone], end: float) -> None:
    last = phones[-1]
    phones[-1] = Phone(last.label, last.start, end)


def _add(phones: list[Phone], info: LabelInfo, t0: float, t1: float) -> None:
    last = phones[-1] if phones else None
    touching = last is not None and abs(last.end - t0) < 1e-9
    if info.kind == "release" and touching and last.label in _STOPS:
        _extend(phones, t1)
    elif info.kind == "aspiration" and touching and last.label == info.phone:
        _extend(phones, t1)
    elif info.phone == "" and touching and last.label == "":
        _extend(phones, t1)
    elif info.phone is None:  # bare "!" with no stop before it: part of the silence
        _add(phones, LabelInfo("pause", ""), t0, t1)
    else:
        phones.append(Phone(info.phone, t0, t1))


def phones_from_labels(rows: Sequence[tuple[float, str, str]], *, path=None, strict: bool = True,
                       duration: float | None = None) -> list[Phone]:
    """Phones (and pauses) from parsed lablaut rows, merging sub-phone segments.

    Parameters
    ----------
    rows : sequence of (time, label, rest)
        As returned by :func:`parse_xlabel`.
    path : path, optional
        The label file, named in errors.
    strict : bool
        Raise for a label the normaliser does not know (else read it as a pause).
    duration : float, optional
        Audio duration: a pause is added from the ``.`` time to it.

    Raises
    ------
    LabelFileError
        No ``.`` end mark, or no segment before it; an unknown label when strict.
    """
    segs = [(t, classify_label(lab)) for t, lab, _ in rows]
    end = next((i for i, (_, info) in enumerate(segs) if info.kind == "end"), None)
    if end is None:
        raise LabelFileError(path, "no '.' label marking the end of the last segment")
    segs = [(t, info) for t, info in segs[:end + 1] if info.kind != "event"]
    if len(segs) < 2:
        raise LabelFileError(path, "no segment before the '.' end mark")
    phones: list[Phone] = []
    if segs[0][0] > 0:
        phones.append(Phone("", 0.0, segs[0][0]))
    for (t0, info), (t1, _) in zip(segs[:-1], segs[1:]):
        if info.kind == "unknown":
            if strict:
                raise LabelFileError(path, f"label {info.phone!r} at {t0:.6f} s is not a known EmoDB "
                                           f"label (see bayes_sfc.corpus.emodb)")
            info = LabelInfo("pause", "")
        if t1 > t0:
            _add(phones, info, t0, t1)
    t_end = segs[-1][0]
    if duration is not None and duration > t_end:
        _add(phones, LabelInfo("pause", ""), t_end, duration)
    return phones


def syllable_intervals(rows: Sequence[tuple[float, str]], *, path=None) -> list[tuple[float, float, str]]:
    """``(start, end, label)`` syllables from (time, label) start times ending with ``.``.

    Pause syllables (labels starting with ``(``) and zero-length ones are left out.

    Raises
    ------
    LabelFileError
        No ``.`` end mark.
    """
    end = next((i for i, (_, lab) in enumerate(rows) if lab.strip().split()[:1] == ["."]), None)
    if end is None:
        raise LabelFileError(path, "no '.' label marking the end of the last syllable")
    out = []
    for (t0, lab), (t1, _) in zip(rows[:end], rows[1:end + 1]):
        lab = lab.strip()
        if t1 > t0 and lab and not lab.startswith("("):
            out.append((t0, t1, lab))
    return out


# --------------------------------------------------------------------------- corpus

def parse_emodb_name(stem: str, *, path=None) -> dict[str, str]:
    """Speaker, sentence, emotion (style name) and take of an EmoDB file stem.

    Examples
    --------
    >>> parse_emodb_name("03a01Fa")
    {'actor': '03', 'sentence': 'a01', 'style': 'joy', 'take': 'a'}
    """
    m = _NAME.match(stem)
    if m is None or m.group(3) not in EMOTIONS:
        raise InputError(path if path is not None else stem,
                         "file name does not follow EmoDB's pattern <speaker 2 digits><sentence a01..b10>"
                         f"<emotion {''.join(EMOTIONS)}><take letter>")
    return {"actor": m.group(1), "sentence": m.group(2), "style": EMOTIONS[m.group(3)], "take": m.group(4)}


def _label_files(root: Path, wav: Path) -> tuple[Path, Path, str]:
    """(lablaut, syllable file, its kind) of a take, or LabelFileError naming the wav."""
    stem = wav.stem
    lab = next((p for p in (root / "lablaut" / f"{stem}xx.lablaut", root / "lablaut" / f"{stem}.lablaut")
                if p.is_file()), None)
    if lab is None:
        raise LabelFileError(wav, f"no phone label file lablaut/{stem}xx.lablaut for this recording")
    for kind, p in (("labsilb", root / "labsilb" / f"{stem}.labsilb"), ("silb", root / "silb" / f"{stem}.silb")):
        if p.is_file():
            return lab, p, kind
    raise LabelFileError(wav, f"no syllable label file (labsilb/{stem}.labsilb or silb/{stem}.silb) "
                              "for this recording")


def _has_nucleus(phones: Sequence[Phone], t0: float, t1: float) -> bool | None:
    """None: no phone in [t0, t1); else whether one is a vowel or sonorant (as syllables_from_tier)."""
    inv = get_inventory(INVENTORY)
    members = [p for p in phones if not p.is_pause and t0 - 1e-6 <= 0.5 * (p.start + p.end) < t1 + 1e-6]
    if not members:
        return None
    return any(inv.is_vowel(p.label) or inv.normalise(p.label) in inv.sonorants for p in members)


def fit_syllables(phones: Sequence[Phone], intervals: Sequence[tuple[float, float, str]]
                  ) -> list[tuple[float, float, str]]:
    """Join syllable intervals that hold no vowel or sonorant to their neighbour.

    A phone belongs to the syllable holding its midpoint, so where a syllable
    boundary lies a little late, a short syllable (``es`` in *ich es*) may be left
    with a consonant only; it is joined to the syllable before it (or after it,
    at the start).  Intervals holding no phone are kept (they yield nothing).
    The first and last intervals are stretched over speech phones whose
    midpoints lie just outside them.
    """
    out: list[list] = []
    pending = None  # vowelless interval at the start, waiting for the next one
    for t0, t1, lab in intervals:
        ok = _has_nucleus(phones, t0, t1)
        if pending is not None and ok is not False:
            t0, lab, pending = pending[0], pending[2] + lab, None
        if ok is False:
            if out:
                out[-1][1], out[-1][2] = t1, out[-1][2] + lab
            else:
                pending = (t0, t1, lab) if pending is None else (pending[0], t1, pending[2] + lab)
            continue
        out.append([t0, t1, lab])
    if pending is not None:
        out.append(list(pending))  # no nucleus anywhere: syllables_from_tier names the problem
    _cover_edges(phones, out)
    return [tuple(x) for x in out]


def _cover_edges(phones: Sequence[Phone], out: list[list]) -> None:
    """Stretch the first and last syllables over speech phones just outside them.

    The labsilb times were set apart from the lablaut ones and may start a few
    ms after the first phone (09a02Wb: ``d`` at 0.052 s, ``das`` at 0.075 s).
    """
    mids = [0.5 * (p.start + p.end) for p in phones if not p.is_pause]
    if out and mids:
        out[0][0] = min(out[0][0], min(mids) - 1e-3)
        out[-1][1] = max(out[-1][1], max(mids) + 1e-3)


def _syllables(path: Path, kind: str, phones: Sequence[Phone]) -> list[tuple[float, float, str]]:
    rows = [(t, lab) for t, lab, _ in parse_xlabel(path)] if kind == "labsilb" else parse_silb(path)
    return fit_syllables(phones, syllable_intervals(rows, path=path))


def read_emodb_take(root: str | Path, wav: str | Path, *, strict: bool = True) -> Utterance:
    """One EmoDB take (its wav in ``root/wav``) as a checked :class:`Utterance`.

    Raises
    ------
    InputError
        A file name outside EmoDB's pattern.
    LabelFileError
        Missing or malformed label files.
    AudioError, AlignmentError, InventoryError
        From :func:`~bayes_sfc.corpus.assemble.make_utterance`.
    """
    root, wav = Path(root), Path(wav)
    meta = parse_emodb_name(wav.stem, path=wav)
    lab, syl, kind = _label_files(root, wav)
    phones = phones_from_labels(parse_xlabel(lab), path=lab, strict=strict, duration=audio_duration(wav))
    return make_utterance(id=wav.stem, audio=wav, phones=phones, syllable_intervals=_syllables(syl, kind, phones),
                          inventory=INVENTORY, alignment_path=lab, strict=strict,
                          extra={"label_files": [syl]}, **meta)


def _wavs(root: Path) -> list[Path]:
    if not root.is_dir():
        raise InputError(root, "EmoDB folder not found")
    wavs = sorted((root / "wav").glob("*.wav")) if (root / "wav").is_dir() else []
    if not wavs:
        raise InputError(root, "no wav/*.wav recordings in the EmoDB folder")
    return wavs


def read_emodb(path: str | Path, *, progress: bool = False, strict: bool = True) -> Corpus:
    """Read every EmoDB take that has audio, with its phones and syllables.

    Parameters
    ----------
    path : str or Path
        The EmoDB folder (holding ``wav/``, ``lablaut/``, ``labsilb/``, ``silb/``).
    progress : bool
        Show a ``tqdm`` progress bar.
    strict : bool
        Raise for labels outside the inventory (else they are read as pauses).

    Returns
    -------
    Corpus
        Named ``emodb``, neutral style ``neutral``; utterance ids are the file
        stems, actors the speakers, styles the emotion names of :data:`EMOTIONS`.

    Raises
    ------
    InputError, LabelFileError, AudioError, AlignmentError, InventoryError
        See :func:`read_emodb_take`.
    """
    root = Path(path)
    wavs = _wavs(root)
    it = wavs
    if progress:
        it = bar(wavs, desc="reading EmoDB", unit="take")
    return Corpus([read_emodb_take(root, w, strict=strict) for w in it], name="emodb", neutral_style="neutral")


# --------------------------------------------------------------------------- time convention

@dataclass(frozen=True)
class TimeConvention:
    """Whether label times start or end segments, with the audio evidence.

    All differences are medians over files, in dB of RMS energy.

    Attributes
    ----------
    convention : str
        ``"start"`` or ``"end"`` (majority of the three tests below).
    n_files : int
    lead_db : float
        Energy just after the first label time minus just before it (> 0: the
        first time is where sound starts).
    tail_db : float
        Energy just before the ``.`` time minus just after it (> 0: ``.`` is
        where sound ends).
    vowel_contrast_start_db, vowel_contrast_end_db : float
        Mean energy of vowel segments minus that of the other segments, reading
        each time as the start (resp. the end) of its label's segment.
    window : float
        Length (s) of the windows of the lead and tail tests.
    """

    convention: str
    n_files: int
    lead_db: float
    tail_db: float
    vowel_contrast_start_db: float
    vowel_contrast_end_db: float
    window: float

    def __str__(self) -> str:
        return (f"label times are segment {self.convention}s ({self.n_files} files): "
                f"lead {self.lead_db:+.1f} dB, tail {self.tail_db:+.1f} dB, vowel contrast "
                f"{self.vowel_contrast_start_db:+.1f} dB read as starts vs "
                f"{self.vowel_contrast_end_db:+.1f} dB read as ends")


def _db(y: np.ndarray, sr: int, t0: float, t1: float) -> float | None:
    a, b = max(0, int(round(t0 * sr))), min(len(y), int(round(t1 * sr)))
    if b - a < max(1, int(0.005 * sr)):
        return None
    return float(10 * np.log10(np.mean(y[a:b] ** 2) + 1e-12))


def _vowel_contrast(y, sr, segs: list[tuple[float, LabelInfo]], t_end: float, *, as_start: bool) -> float | None:
    inv = get_inventory(INVENTORY)
    times = [t for t, _ in segs] + [t_end]
    vow, other = [], []
    for i, (_, info) in enumerate(segs):
        t0, t1 = (times[i], times[i + 1]) if as_start else ((times[i - 1] if i else 0.0), times[i])
        e = _db(y, sr, t0, t1)
        if e is not None:
            (vow if info.phone and inv.is_vowel(info.phone) else other).append(e)
    return float(np.mean(vow) - np.mean(other)) if vow and other else None


def _file_evidence(wav: Path, lab: Path, window: float) -> tuple[float | None, ...]:
    y, sr = load_audio(wav)
    rows = parse_xlabel(lab)
    segs = [(t, classify_label(x)) for t, x, _ in rows]
    end = next((i for i, (_, info) in enumerate(segs) if info.kind == "end"), None)
    if end is None:
        raise LabelFileError(lab, "no '.' label marking the end of the last segment")
    t_end = segs[end][0]
    segs = [s for s in segs[:end] if s[1].kind != "event"]
    if not segs:
        raise LabelFileError(lab, "no segment before the '.' end mark")
    t0 = segs[0][0]
    before, after = _db(y, sr, t0 - window, t0), _db(y, sr, t0, t0 + window)
    last, past = _db(y, sr, t_end - window, t_end), _db(y, sr, t_end, t_end + window)
    lead = None if before is None or after is None else after - before
    tail = None if last is None or past is None else last - past
    return (lead, tail, _vowel_contrast(y, sr, segs, t_end, as_start=True),
            _vowel_contrast(y, sr, segs, t_end, as_start=False))


def _median(vals) -> float:
    v = [x for x in vals if x is not None]
    return float(np.median(v)) if v else math.nan


def label_time_convention(path: str | Path, *, window: float = 0.1) -> TimeConvention:
    """Decide from the audio whether lablaut times start or end their segments.

    Three tests over every take with audio: the audio before the first label
    time should be quieter than after it, the audio after ``.`` quieter than
    before it, and vowels louder than other segments under the right reading.

    Parameters
    ----------
    path : str or Path
        The EmoDB folder.
    window : float
        Seconds on each side of the first and last label times.

    Returns
    -------
    TimeConvention
    """
    root = Path(path)
    ev = []
    for wav in _wavs(root):
        lab, _, _ = _label_files(root, wav)
        ev.append(_file_evidence(wav, lab, window))
    lead, tail, vs, ve = (_median(col) for col in zip(*ev))
    votes = [lead > 0, tail > 0, vs > ve]
    return TimeConvention(convention="start" if sum(votes) >= 2 else "end", n_files=len(ev), lead_db=lead,
                          tail_db=tail, vowel_contrast_start_db=vs, vowel_contrast_end_db=ve, window=window)
