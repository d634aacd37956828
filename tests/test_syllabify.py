"""Syllabification: maximal legal onsets, word boundaries, syllable tiers, fuzzing."""

from __future__ import annotations

import pytest
from hypothesis import given, settings, strategies as st

from bayes_sfc.corpus.inventory import INVENTORIES, detect_inventory, get_inventory
from bayes_sfc.corpus.model import Phone, Word
from bayes_sfc.corpus.syllabify import syllabify, syllables_from_tier
from bayes_sfc.errors import InputError, InventoryError


def _phones(labels: str, step: float = 0.1):
    return [Phone(x if x != "_" else "", i * step, (i + 1) * step) for i, x in enumerate(labels.split())]


@pytest.mark.parametrize("inv,labels,expected", [
    ("fr-ipa", "p a t ʁ i", ["pa", "tʁi"]),                 # obstruent + liquid onset
    ("fr-ipa", "a ʁ b ʁ ə", ["aʁ", "bʁə"]),                 # r.br
    ("fr-ipa", "ɛ s p a s", ["ɛs", "pas"]),                 # French splits s.C
    ("fr-ipa", "m w a", ["mwa"]),                           # C + glide
    ("fr-ipa", "ɔ̃ k l ə", ["ɔ̃", "klə"]),
    ("de-sampa", "f E n s t 6", ["fEn", "st6"]),            # German s+t onset
    ("de-sampa", "a b S p r I C t", ["ab", "SprICt"]),
    ("en-arpabet", "EH1 K S T R AH0", ["EH1K", "STRAH0"]),  # s+t+r onset
    ("en-ipa", "ɪ n s t ɛ d", ["ɪn", "stɛd"]),
])
def test_maximal_legal_onset(inv, labels, expected):
    syls, dropped = syllabify(_phones(labels), get_inventory(inv))
    assert [s.text for s in syls] == expected
    assert dropped == 0


def test_pause_separates_and_counts():
    syls, _ = syllabify(_phones("p a _ _ t i"), get_inventory("fr-ipa"))
    assert [s.text for s in syls] == ["pa", "ti"]
    assert syls[0].pause_after == pytest.approx(0.2)
    assert syls[1].pause_after == 0.0  # nothing after the last syllable counts


def test_word_boundary_respected_and_vowelless_word_joined():
    ph = _phones("l a m i")      # "la mi": without words -> la.mi anyway
    words = [Word("l'", 0.0, 0.1), Word("ami", 0.1, 0.4)]
    syls, _ = syllabify(ph, get_inventory("fr-ipa"), words=words)
    assert [s.text for s in syls] == ["la", "mi"]
    assert [s.word for s in syls] == [1, 1]
    ph = _phones("a p l i")
    syls, _ = syllabify(ph, get_inventory("fr-ipa"), words=[Word("ap", 0, .2), Word("li", .2, .4)])
    assert [s.text for s in syls] == ["ap", "li"]  # a.pli without the word boundary
    syls, _ = syllabify(ph, get_inventory("fr-ipa"))
    assert [s.text for s in syls] == ["a", "pli"]


def test_enclitic_joins_previous_word():
    ph = _phones("ð ɛ ɹ z ɒː ɫ w ej z")
    words = [Word("there", 0, .3), Word("'s", .3, .4), Word("always", .4, .9)]
    syls, _ = syllabify(ph, get_inventory("en-ipa"), words=words)
    assert [s.text for s in syls] == ["ðɛɹz", "ɒːɫ", "wejz"]


def test_vowelless_stretch_dropped():
    syls, dropped = syllabify(_phones("p a _ s _ t i"), get_inventory("fr-ipa"))
    assert [s.text for s in syls] == ["pa", "ti"] and dropped == 1


def test_unknown_phone_is_an_error():
    with pytest.raises(InventoryError, match="'q' is not in the fr-ipa inventory"):
        syllabify(_phones("p a q i"), get_inventory("fr-ipa"), path="x.TextGrid")


def test_syllable_tier_nucleus_and_errors():
    inv = get_inventory("de-sampa")
    ph = _phones("h a: b n")
    syls = syllables_from_tier(ph, [(0.0, 0.2, "ha:"), (0.2, 0.4, "bn")], inv)
    assert [s.nucleus_phone.label for s in syls] == ["a:", "n"]  # syllabic n
    with pytest.raises(InventoryError, match="has no vowel"):
        syllables_from_tier(_phones("a s t"), [(0.0, 0.1, "a"), (0.1, 0.3, "st")], inv, path="t.labsilb")


def test_detect_inventory():
    assert detect_inventory("l ə- p ə t i ʃ a".split()).name == "fr-ipa"
    assert detect_inventory("B AA1 B IY0 R IH1 P".split()).name == "en-arpabet"
    assert detect_inventory("d E6 l a: p @ n C".split()).name == "de-sampa"
    with pytest.raises(InventoryError):
        detect_inventory(["★", "☆", "✪"])


_ALL = sorted(set().union(*(inv.phones for inv in INVENTORIES.values())))


@settings(max_examples=150, deadline=None)
@given(st.sampled_from(sorted(INVENTORIES)),
       st.lists(st.one_of(st.sampled_from(_ALL + ["", "_"]), st.text(max_size=3)), max_size=30),
       st.booleans())
def test_fuzz_syllabify(inv_name, labels, strict):
    """Random phone strings give well-formed syllables or the reader's own error."""
    inv = get_inventory(inv_name)
    ph = [Phone(x, i * 0.05, (i + 1) * 0.05) for i, x in enumerate(labels)]
    try:
        syls, dropped = syllabify(ph, inv, strict=strict)
    except InputError:
        return
    speech = [p for p in ph if not p.is_pause]
    used = [p for s in syls for p in s.phones]
    assert len(used) == len(set(map(id, used)))           # each phone in at most one syllable
    assert all(inv.is_vowel(s.nucleus_phone.label) for s in syls)
    assert all(s.pause_after >= 0 for s in syls)
    assert [s.start for s in syls] == sorted(s.start for s in syls)
    assert set(map(id, used)) <= set(map(id, speech))
