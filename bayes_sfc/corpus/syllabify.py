"""Syllables from a phone sequence, with or without a syllable tier.

Without a syllable tier (:func:`syllabify`), every vowel is a nucleus and the
consonants between two vowels are split so that the following syllable gets the
longest cluster that is a *legal onset* of the language
(:meth:`~bayes_sfc.corpus.inventory.Inventory.legal_onset`), the maximal-onset
principle.  Pauses always separate syllables; when words are known, word
boundaries do too, except that a word without a vowel (French ``l'`` aligned on
its own, say) is joined to the word that follows it (or precedes it, at the end
of a stretch).  A stretch between pauses that holds no vowel at all (a breath,
a click labelled as a consonant) is not speech we can syllabify: it is treated
as part of the surrounding pause and reported in the ``dropped`` count.

With a syllable tier (:func:`syllables_from_tier`), phones are assigned to the
syllable interval that contains their midpoint; the nucleus is the longest
vowel, or, in a syllable with no vowel, the longest sonorant (syllabic nasals
and laterals, as in German ``haben`` [ha:bn]).  A syllable with neither is an
error.
"""

from __future__ import annotations

from typing import Sequence

from ..errors import InventoryError
from .inventory import Inventory
from .model import Phone, Syllable, Word

__all__ = ["syllabify", "syllables_from_tier", "assign_words", "add_pauses"]


def _stretches(phones: Sequence[Phone]) -> list[list[Phone]]:
    """Runs of non-pause phones separated by pauses (or by gaps in time)."""
    out: list[list[Phone]] = []
    cur: list[Phone] = []
    for p in phones:
        if p.is_pause:
            if cur:
                out.append(cur)
                cur = []
            continue
        if cur and p.start - cur[-1].end > 1e-3:
            out.append(cur)
            cur = []
        cur.append(p)
    if cur:
        out.append(cur)
    return out


def _word_chunks(stretch: list[Phone], words: Sequence[Word] | None, inv: Inventory) -> list[list[Phone]]:
    if not words:
        return [stretch]
    chunks: list[list[Phone]] = []
    chunk_words: list[int | None] = []
    cur: list[Phone] = []
    cur_word = None
    for p in stretch:
        mid = 0.5 * (p.start + p.end)
        w = next((i for i, wd in enumerate(words) if wd.start - 1e-6 <= mid <= wd.end + 1e-6), None)
        if cur and w != cur_word:
            chunks.append(cur)
            chunk_words.append(cur_word)
            cur = []
        cur.append(p)
        cur_word = w
    if cur:
        chunks.append(cur)
        chunk_words.append(cur_word)
    # join vowelless chunks to their right neighbour (French l', j'), or to the
    # left one for enclitics written with a leading apostrophe (English 's, 've)
    # and at the end of a stretch
    merged: list[list[Phone]] = []
    pending: list[Phone] = []
    for ch, wi in zip(chunks, chunk_words):
        if not any(inv.is_vowel(p.label) for p in ch):
            enclitic = wi is not None and words[wi].label.startswith(("'", "’"))
            if enclitic and merged and not pending:
                merged[-1].extend(ch)
            else:
                pending.extend(ch)
            continue
        merged.append(pending + ch)
        pending = []
    if pending:
        if merged:
            merged[-1].extend(pending)
        else:
            merged.append(pending)
    return merged


def _split_chunk(chunk: list[Phone], inv: Inventory) -> list[tuple[list[Phone], int]]:
    vowels = [i for i, p in enumerate(chunk) if inv.is_vowel(p.label)]
    if not vowels:
        return []
    bounds = [0]
    for a, b in zip(vowels[:-1], vowels[1:]):
        cons = chunk[a + 1:b]
        k = 0  # number of consonants kept as coda of the first syllable
        for k in range(len(cons) + 1):
            if inv.legal_onset([c.label for c in cons[k:]]):
                break
        bounds.append(a + 1 + k)
    bounds.append(len(chunk))
    out = []
    for j, v in enumerate(vowels):
        lo, hi = bounds[j], bounds[j + 1]
        out.append((chunk[lo:hi], v - lo))
    return out


def syllabify(phones: Sequence[Phone], inventory: Inventory, *, words: Sequence[Word] | None = None,
              path=None, strict: bool = True) -> tuple[tuple[Syllable, ...], int]:
    """Group phones into syllables by vowel nuclei and maximal legal onsets.

    Parameters
    ----------
    phones : sequence of Phone
        All phone and pause intervals of an utterance, in time order.
    inventory : Inventory
    words : sequence of Word, optional
        Word intervals; syllables do not straddle word boundaries.
    path : path, optional
        File named in errors.
    strict : bool
        Raise :class:`InventoryError` for a phone outside the inventory.

    Returns
    -------
    syllables : tuple of Syllable
    dropped : int
        Number of vowelless stretches treated as pause.

    Examples
    --------
    >>> from bayes_sfc.corpus.model import Phone
    >>> from bayes_sfc.corpus.inventory import get_inventory
    >>> ph = [Phone(x, i * .1, i * .1 + .1) for i, x in enumerate("p a t ʁ i".split())]
    >>> syls, _ = syllabify(ph, get_inventory("fr-ipa"))
    >>> [s.text for s in syls]
    ['pa', 'tʁi']
    """
    if strict:
        inventory.check((p.label for p in phones if not p.is_pause), path=path)
    syls: list[Syllable] = []
    dropped = 0
    for stretch in _stretches(phones):
        if not any(inventory.is_vowel(p.label) for p in stretch):
            dropped += 1
            continue
        for chunk in _word_chunks(stretch, words, inventory):
            for ph, nuc in _split_chunk(chunk, inventory):
                syls.append(Syllable(phones=tuple(ph), nucleus=nuc))
    syls_t = add_pauses(tuple(syls), phones)
    if words:
        syls_t = assign_words(syls_t, words)
    return syls_t, dropped


def syllables_from_tier(phones: Sequence[Phone], intervals: Sequence[tuple[float, float, str]],
                        inventory: Inventory, *, words: Sequence[Word] | None = None, path=None,
                        strict: bool = True) -> tuple[Syllable, ...]:
    """Syllables given by a tier of (start, end, label) intervals.

    Empty-labelled intervals and intervals that contain only pauses are skipped.
    Raises :class:`InventoryError` for a syllable with neither a vowel nor a sonorant.
    """
    if strict:
        inventory.check((p.label for p in phones if not p.is_pause), path=path)
    speech = [p for p in phones if not p.is_pause]
    syls: list[Syllable] = []
    for (t0, t1, lab) in intervals:
        members = [p for p in speech if t0 - 1e-6 <= 0.5 * (p.start + p.end) < t1 + 1e-6]
        if not members:
            continue
        vowels = [i for i, p in enumerate(members) if inventory.is_vowel(p.label)]
        if not vowels:
            vowels = [i for i, p in enumerate(members) if inventory.normalise(p.label) in inventory.sonorants]
        if not vowels:
            raise InventoryError(path, f"syllable {lab or '?'!r} at {t0:.3f}-{t1:.3f} s has no vowel "
                                       f"(phones: {' '.join(p.label for p in members)})")
        nuc = max(vowels, key=lambda i: members[i].duration)
        syls.append(Syllable(phones=tuple(members), nucleus=nuc, label=lab.strip()))
    out = add_pauses(tuple(syls), phones)
    if words:
        out = assign_words(out, words)
    return out


def add_pauses(syls: tuple[Syllable, ...], phones: Sequence[Phone]) -> tuple[Syllable, ...]:
    """Set ``pause_after`` of each syllable: silence up to the next syllable.

    The silence after the last syllable is the end of the utterance, not a pause,
    and is not counted.
    """
    out = []
    for i, s in enumerate(syls):
        gap = 0.0
        if i + 1 < len(syls):
            gap = max(0.0, syls[i + 1].start - s.end)
        out.append(Syllable(phones=s.phones, nucleus=s.nucleus, word=s.word, pause_after=gap, label=s.label))
    return tuple(out)


def assign_words(syls: tuple[Syllable, ...], words: Sequence[Word]) -> tuple[Syllable, ...]:
    """Set ``word`` of each syllable to the index of the word holding its nucleus."""
    out = []
    for s in syls:
        n = s.nucleus_phone
        mid = 0.5 * (n.start + n.end)
        w = next((i for i, wd in enumerate(words) if wd.label.strip() and wd.start - 1e-6 <= mid <= wd.end + 1e-6),
                 None)
        out.append(Syllable(phones=s.phones, nucleus=s.nucleus, word=w, pause_after=s.pause_after, label=s.label))
    return tuple(out)
