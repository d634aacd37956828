"""The corpus data model: phones, syllables, words, utterances, corpora, pairs.

An :class:`Utterance` is one take of one sentence by one actor in one style.  Its
phones carry times in seconds; pauses are phones whose label is empty (or one of
:data:`PAUSE_LABELS`).  Syllables group the non-pause phones and point at their
vocalic nucleus; ``pause_after`` is the duration of the pause that follows the
syllable (it counts as lengthening in the rhythm coefficient, SPEC §1).

Style labels are free strings: the article's attitudes, EmoDB's emotions or any
label a user brings.  The *neutral* style of a corpus is named by
:attr:`Corpus.neutral_style` ("neutral" by default); :meth:`Corpus.pairs` pairs
every expressive take with the neutral take(s) of the same actor and sentence.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Iterable, Iterator, Sequence

from ..errors import InputError, UnknownStyleError

__all__ = [
    "PAUSE_LABELS",
    "Phone",
    "Syllable",
    "Word",
    "Utterance",
    "Pair",
    "Corpus",
]

#: Labels that mean "no phone" (silence, pause, breath) in the supported conventions.
PAUSE_LABELS = frozenset({"", "_", "#", "sil", "sp", "spn", "<p:>", "pau", "SIL", "(...)", "<sil>"})


@dataclass(frozen=True, slots=True)
class Phone:
    """One phone (or pause) interval."""

    label: str
    start: float
    end: float

    @property
    def duration(self) -> float:
        return self.end - self.start

    @property
    def is_pause(self) -> bool:
        return self.label in PAUSE_LABELS


@dataclass(frozen=True, slots=True)
class Syllable:
    """A syllable: its phones (no pauses), the index of its nucleus among them.

    Attributes
    ----------
    phones : tuple of Phone
        Non-pause phones, in time order.
    nucleus : int
        Index in ``phones`` of the vocalic nucleus.
    word : int or None
        Index of the word the syllable belongs to, if words are known.
    pause_after : float
        Duration in seconds of the pause between this syllable and the next one
        (or the end of speech).
    label : str
        Label of the syllable (from a syllable tier, else the phone labels joined).
    """

    phones: tuple[Phone, ...]
    nucleus: int
    word: int | None = None
    pause_after: float = 0.0
    label: str = ""

    @property
    def start(self) -> float:
        return self.phones[0].start

    @property
    def end(self) -> float:
        return self.phones[-1].end

    @property
    def duration(self) -> float:
        return self.end - self.start

    @property
    def nucleus_phone(self) -> Phone:
        return self.phones[self.nucleus]

    @property
    def text(self) -> str:
        return self.label or "".join(p.label for p in self.phones)


@dataclass(frozen=True, slots=True)
class Word:
    """A word interval (label may be empty for unnamed stretches)."""

    label: str
    start: float
    end: float


@dataclass(frozen=True)
class Utterance:
    """One take: an actor saying a sentence in a style.

    Attributes
    ----------
    id : str
        Unique identifier within its corpus.
    actor, style, sentence, take : str
        Who, how, what, and which repetition.
    audio : Path
        The wav file.
    phones, syllables, words
        The segmentation (times in seconds from the start of ``audio``).
    textgrid : Path or None
        The alignment file it was read from (TextGrid, label file, ...).
    motion : Path or None
        Per-frame motion (CSV) of the take, if any.
    inventory : str
        Name of the phone inventory the labels belong to.
    """

    id: str
    actor: str
    style: str
    sentence: str
    take: str
    audio: Path
    phones: tuple[Phone, ...]
    syllables: tuple[Syllable, ...]
    words: tuple[Word, ...] = ()
    textgrid: Path | None = None
    motion: Path | None = None
    inventory: str = ""
    extra: dict = field(default_factory=dict, compare=False)

    @property
    def n_syllables(self) -> int:
        return len(self.syllables)

    @property
    def speech_start(self) -> float:
        return self.syllables[0].start if self.syllables else 0.0

    @property
    def speech_end(self) -> float:
        return self.syllables[-1].end if self.syllables else 0.0

    @property
    def source_files(self) -> tuple[Path, ...]:
        files = [self.audio]
        if self.textgrid is not None:
            files.append(self.textgrid)
        files.extend(Path(p) for p in self.extra.get("label_files", ()))
        if self.motion is not None:
            files.append(self.motion)
        return tuple(files)

    def with_(self, **changes) -> "Utterance":
        """A copy with some fields replaced."""
        return replace(self, **changes)


@dataclass(frozen=True, slots=True)
class Pair:
    """An expressive take and the neutral take of the same actor and sentence."""

    neutral: Utterance
    expressive: Utterance


class Corpus(Sequence[Utterance]):
    """An ordered collection of utterances with pairing helpers.

    Parameters
    ----------
    utterances : iterable of Utterance
    name : str
        A short name (used in provenance).
    neutral_style : str
        The style label of the neutral takes.

    Examples
    --------
    >>> from bayes_sfc.corpus.model import Corpus
    >>> Corpus([], name="empty").styles
    ()
    """

    def __init__(self, utterances: Iterable[Utterance], *, name: str = "corpus",
                 neutral_style: str = "neutral"):
        self._utts = tuple(utterances)
        self.name = name
        self.neutral_style = neutral_style
        ids = [u.id for u in self._utts]
        if len(set(ids)) != len(ids):
            dup = sorted({i for i in ids if ids.count(i) > 1})
            raise InputError(None, f"corpus {name!r} has duplicate utterance ids: {', '.join(dup[:5])}")

    def __len__(self) -> int:
        return len(self._utts)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return Corpus(self._utts[i], name=self.name, neutral_style=self.neutral_style)
        return self._utts[i]

    def __iter__(self) -> Iterator[Utterance]:
        return iter(self._utts)

    def __repr__(self) -> str:
        return (f"Corpus({self.name!r}, {len(self)} utterances, actors={list(self.actors)}, "
                f"styles={list(self.styles)})")

    @property
    def actors(self) -> tuple[str, ...]:
        return tuple(sorted({u.actor for u in self._utts}))

    @property
    def styles(self) -> tuple[str, ...]:
        """All style labels, the neutral one first."""
        s = {u.style for u in self._utts}
        rest = sorted(s - {self.neutral_style})
        return ((self.neutral_style,) if self.neutral_style in s else ()) + tuple(rest)

    @property
    def expressive_styles(self) -> tuple[str, ...]:
        return tuple(s for s in self.styles if s != self.neutral_style)

    @property
    def sentences(self) -> tuple[str, ...]:
        return tuple(sorted({u.sentence for u in self._utts}))

    def select(self, *, actors=None, styles=None, sentences=None) -> "Corpus":
        """The utterances matching every given criterion (each a collection)."""
        if styles is not None:
            known = set(self.styles)
            for s in styles:
                if s not in known:
                    raise UnknownStyleError(None, f"unknown style {s!r}; known styles: {', '.join(self.styles)}")
        keep = [u for u in self._utts
                if (actors is None or u.actor in actors)
                and (styles is None or u.style in styles)
                and (sentences is None or u.sentence in sentences)]
        return Corpus(keep, name=self.name, neutral_style=self.neutral_style)

    def pairs(self) -> list[Pair]:
        """Pair every expressive take with a neutral take of the same actor and sentence.

        When the actor said the sentence neutrally more than once, the first neutral
        take (by take label) is used.  Expressive takes without a neutral partner are
        left out.
        """
        neutral: dict[tuple[str, str], Utterance] = {}
        for u in sorted(self._utts, key=lambda u: u.take):
            if u.style == self.neutral_style:
                neutral.setdefault((u.actor, u.sentence), u)
        out = []
        for u in self._utts:
            if u.style != self.neutral_style and (u.actor, u.sentence) in neutral:
                out.append(Pair(neutral[(u.actor, u.sentence)], u))
        return out

    def groups(self) -> dict[tuple[str, str], list[Utterance]]:
        """Utterances grouped by (actor, style)."""
        g: dict[tuple[str, str], list[Utterance]] = defaultdict(list)
        for u in self._utts:
            g[(u.actor, u.style)].append(u)
        return dict(g)
