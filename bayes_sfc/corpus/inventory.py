"""Phone inventories and legal onsets for the label sets met in practice.

Each :class:`Inventory` knows its vowels, its consonants grouped by manner, and
which consonant clusters may begin a syllable (used to maximise onsets in
:mod:`bayes_sfc.corpus.syllabify`).  Shipped inventories:

``fr-ipa``
    French in IPA as written by eSpeak (Praat's SpeechSynthesizer) and by the
    Montreal Forced Aligner's French models.
``fr-sampa``
    French in the SAMPA-like set of the SFC tools (``a~``, ``o^``, ``e^`` ...).
``de-sampa``
    German SAMPA as used in EmoDB's ``lablaut`` files (after
    :func:`bayes_sfc.corpus.emodb.normalise_label`).
``en-arpabet``
    CMU/ARPAbet (stress digits allowed), as in praatio's examples.
``en-ipa``
    English IPA as written by MFA's English models.
``ja-ipa``
    Japanese IPA as written by MFA's Japanese model.

Labels are normalised before lookup: stress marks, eSpeak's reduction hyphen and
ARPAbet stress digits are removed (:meth:`Inventory.normalise`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Iterable

from ..errors import InventoryError

__all__ = ["Inventory", "INVENTORIES", "get_inventory", "detect_inventory"]

_STRIP = re.compile(r"[ˈˌ'\-]")


@dataclass(frozen=True)
class Inventory:
    """A phone set.

    Attributes
    ----------
    name : str
    vowels : frozenset of str
    classes : dict
        Consonants by manner: ``stop``, ``fricative``, ``nasal``, ``liquid``,
        ``glide``, ``affricate``.
    onsets : frozenset of tuple
        Legal multi-consonant onsets (single consonants are always legal).
    strip_digits : bool
        Remove trailing stress digits (ARPAbet).
    strip_modifiers : str
        Trailing modifier characters that may be removed to reach a known base
        phone (length, palatalisation, aspiration ...).
    """

    name: str
    vowels: frozenset
    classes: dict = field(default_factory=dict)
    onsets: frozenset = frozenset()
    strip_digits: bool = False
    strip_modifiers: str = "ːʲʷʰ̃"

    @property
    def consonants(self) -> frozenset:
        return frozenset().union(*self.classes.values()) if self.classes else frozenset()

    @property
    def phones(self) -> frozenset:
        return self.vowels | self.consonants

    @property
    def sonorants(self) -> frozenset:
        return frozenset(self.classes.get("nasal", ())) | frozenset(self.classes.get("liquid", ()))

    def normalise(self, label: str) -> str:
        """The label reduced to this inventory's spelling (unknown labels kept as given)."""
        lab = _STRIP.sub("", label.strip())
        if self.strip_digits:
            lab = lab.rstrip("012")
        if lab in self.phones or not lab:
            return lab
        base = lab
        while base and base[-1] in self.strip_modifiers:
            base = base[:-1]
            if base in self.phones:
                # keep nasal vowels whole: only strip when the result is a known phone
                return base
        return lab

    def knows(self, label: str) -> bool:
        return self.normalise(label) in self.phones

    def is_vowel(self, label: str) -> bool:
        return self.normalise(label) in self.vowels

    def legal_onset(self, cluster: Iterable[str]) -> bool:
        c = tuple(self.normalise(x) for x in cluster)
        if len(c) <= 1:
            return True
        return c in self.onsets

    def check(self, labels: Iterable[str], *, path=None) -> None:
        """Raise :class:`InventoryError` naming the first label this inventory does not know."""
        for lab in labels:
            if not self.knows(lab):
                raise InventoryError(path, f"phone {lab!r} is not in the {self.name} inventory")


def _onsets(*groups: Iterable[tuple[str, ...]]) -> frozenset:
    out = set()
    for g in groups:
        out.update(tuple(x) for x in g)
    return frozenset(out)


def _cross(*sets: Iterable[str]) -> list[tuple[str, ...]]:
    res: list[tuple[str, ...]] = [()]
    for s in sets:
        res = [r + (x,) for r in res for x in s]
    return res


# --- French IPA (eSpeak, MFA) -------------------------------------------------
_fr_classes = {
    "stop": {"p", "b", "t", "d", "k", "ɡ", "g", "c", "ɟ"},
    "fricative": {"f", "v", "s", "z", "ʃ", "ʒ", "χ", "x", "h"},
    "nasal": {"m", "n", "ɲ", "ŋ"},
    "liquid": {"l", "ʁ", "r", "ʀ", "ʎ"},
    "glide": {"j", "w", "ɥ"},
    "affricate": {"ts", "dz", "tʃ", "dʒ"},
}
_fr_obstr = ["p", "b", "t", "d", "k", "ɡ", "g", "f", "v"]
_fr_liq = ["l", "ʁ", "r", "ʀ"]
_fr_cons = sorted(set().union(*_fr_classes.values()))
FR_IPA = Inventory(
    name="fr-ipa",
    vowels=frozenset({"i", "e", "ɛ", "a", "ɑ", "ɔ", "o", "u", "y", "ø", "œ", "ə", "ɜ", "ɐ",
                      "ɛ̃", "ɑ̃", "ɔ̃", "œ̃", "ɒ̃", "ɪ", "ʊ", "ʏ"}),
    classes={k: frozenset(v) for k, v in _fr_classes.items()},
    onsets=_onsets(_cross(_fr_obstr, _fr_liq), _cross(_fr_cons, ["j", "w", "ɥ"]),
                   _cross(_fr_obstr, _fr_liq, ["j", "w", "ɥ"])),
)

# --- French SAMPA of the SFC tools (pysfc / morlec) ----------------------------
_frs_classes = {
    "stop": {"p", "b", "t", "d", "k", "g"},
    "fricative": {"f", "v", "s", "z", "S", "Z"},
    "nasal": {"m", "n", "J", "N"},
    "liquid": {"l", "r", "R"},
    "glide": {"j", "w", "H"},
}
_frs_cons = sorted(set().union(*_frs_classes.values()))
FR_SAMPA = Inventory(
    name="fr-sampa",
    vowels=frozenset({"a", "a^", "e", "e^", "E", "i", "o", "o^", "O", "u", "y", "2", "9", "@",
                      "x", "x^", "X", "a~", "e~", "o~", "9~", "A", "A~", "E~", "O~", "U~"}),
    classes={k: frozenset(v) for k, v in _frs_classes.items()},
    onsets=_onsets(_cross(["p", "b", "t", "d", "k", "g", "f", "v"], ["l", "r", "R"]),
                   _cross(_frs_cons, ["j", "w", "H"])),
    strip_modifiers="",
)

# --- German SAMPA (EmoDB lablaut, normalised) ---------------------------------
_de_classes = {
    "stop": {"p", "b", "t", "d", "k", "g", "?", "4"},
    "fricative": {"f", "v", "s", "z", "S", "Z", "C", "x", "X", "h", "j", "B", "D", "V", "H"},
    "nasal": {"m", "n", "N"},
    "liquid": {"l", "r", "R", "L"},
    "glide": set(),
    "affricate": {"ts", "pf", "tS", "dZ"},
}
_de_vowels = {"a", "a:", "e", "e:", "E", "E:", "i", "i:", "I", "o", "o:", "O", "u", "u:", "U",
              "y", "y:", "Y", "2", "2:", "9", "@", "6", "aI", "aU", "OY", "AU", "AO", "aO", "AI"}
_de_vowels |= {v + "6" for v in ("a", "E", "e", "i", "I", "o", "O", "u", "U", "y", "Y", "2", "9", "@")}
_de_vowels |= {"I@", "@a"}
DE_SAMPA = Inventory(
    name="de-sampa",
    vowels=frozenset(_de_vowels),
    classes={k: frozenset(v) for k, v in _de_classes.items()},
    onsets=_onsets(_cross(["p", "b", "t", "d", "k", "g", "f"], ["l", "r", "R"]),
                   _cross(["S"], ["p", "t", "m", "n", "l", "r", "R", "v"]),
                   _cross(["S"], ["p", "t"], ["r", "R"]),
                   [("k", "n"), ("g", "n"), ("k", "v"), ("t", "s"), ("p", "f"), ("t", "v"),
                    ("s", "t"), ("s", "p")]),
    strip_modifiers="",
)

# --- English ARPAbet ----------------------------------------------------------
_arpa_classes = {
    "stop": {"P", "B", "T", "D", "K", "G"},
    "fricative": {"F", "V", "TH", "DH", "S", "Z", "SH", "ZH", "HH"},
    "nasal": {"M", "N", "NG"},
    "liquid": {"L", "R"},
    "glide": {"W", "Y"},
    "affricate": {"CH", "JH"},
}
EN_ARPABET = Inventory(
    name="en-arpabet",
    vowels=frozenset({"AA", "AE", "AH", "AO", "AW", "AY", "EH", "ER", "EY", "IH", "IY", "OW",
                      "OY", "UH", "UW", "AX", "AXR", "IX", "UX"}),
    classes={k: frozenset(v) for k, v in _arpa_classes.items()},
    onsets=_onsets(_cross(["P", "B", "T", "D", "K", "G", "F", "TH", "SH"], ["L", "R", "W"]),
                   _cross(["S"], ["P", "T", "K", "M", "N", "L", "W", "F"]),
                   _cross(["S"], ["P", "T", "K"], ["L", "R", "W", "Y"]),
                   _cross(["P", "B", "K", "G", "M", "F", "V", "HH", "T", "D", "N", "L", "S"], ["Y"])),
    strip_digits=True,
    strip_modifiers="",
)

# --- English IPA (MFA) --------------------------------------------------------
_eni_classes = {
    "stop": {"p", "b", "t", "d", "k", "ɡ", "g", "ʔ", "c", "ɟ", "tʰ", "pʰ", "kʰ", "cʰ"},
    "fricative": {"f", "v", "θ", "ð", "s", "z", "ʃ", "ʒ", "h", "ç"},
    "nasal": {"m", "n", "ŋ", "ɲ", "m̩", "n̩"},
    "liquid": {"l", "ɫ", "ɹ", "r", "ɾ", "ɫ̩", "ʎ"},
    "glide": {"j", "w", "ʍ"},
    "affricate": {"tʃ", "dʒ"},
}
EN_IPA = Inventory(
    name="en-ipa",
    vowels=frozenset({"i", "iː", "ɪ", "e", "eː", "ɛ", "ɛː", "æ", "a", "aː", "ɑ", "ɑː", "ɒ", "ɒː",
                      "ɔ", "ɔː", "o", "oː", "ʊ", "u", "uː", "ʉ", "ʉː", "ʌ", "ə", "ɚ", "ɝ", "ɜ",
                      "ɜː", "ɐ", "aj", "aw", "ej", "ow", "ɔj", "əw", "əʊ", "eɪ", "aɪ", "aʊ", "ɔɪ",
                      "oʊ", "ɪə", "eə", "ʊə"}),
    classes={k: frozenset(v) for k, v in _eni_classes.items()},
    onsets=_onsets(_cross(["p", "b", "t", "d", "k", "ɡ", "g", "f", "θ", "ʃ", "pʰ", "tʰ", "kʰ"],
                          ["l", "ɫ", "ɹ", "w"]),
                   _cross(["s"], ["p", "t", "k", "m", "n", "l", "ɫ", "w", "f"]),
                   _cross(["s"], ["p", "t", "k"], ["l", "ɫ", "ɹ", "w", "j"]),
                   _cross(["p", "b", "k", "ɡ", "m", "f", "v", "h", "c", "ɟ", "pʰ", "kʰ", "cʰ"], ["j"])),
)

# --- Japanese IPA (MFA) -------------------------------------------------------
_ja_classes = {
    "stop": {"p", "b", "t", "d", "k", "ɡ", "g", "ʔ", "c", "ɟ"},
    "fricative": {"s", "z", "ɕ", "ʑ", "h", "ç", "ɸ", "β"},
    "nasal": {"m", "n", "ɲ", "ŋ", "ɴ"},
    "liquid": {"ɾ", "r"},
    "glide": {"j", "w", "ɰ"},
    "affricate": {"ts", "dz", "tɕ", "dʑ"},
}
_ja_cons = sorted(set().union(*_ja_classes.values()))
JA_IPA = Inventory(
    name="ja-ipa",
    vowels=frozenset({"a", "i", "ɯ", "u", "e", "o", "aː", "iː", "ɯː", "uː", "eː", "oː", "ɨ", "i̥", "ɯ̥"}),
    classes={k: frozenset(v) for k, v in _ja_classes.items()},
    onsets=_onsets(_cross(_ja_cons, ["j"])),
)

INVENTORIES: dict[str, Inventory] = {
    inv.name: inv for inv in (FR_IPA, FR_SAMPA, DE_SAMPA, EN_ARPABET, EN_IPA, JA_IPA)
}


def get_inventory(name: str) -> Inventory:
    """The shipped inventory called ``name`` (``ValueError`` listing the known ones)."""
    try:
        return INVENTORIES[name]
    except KeyError:
        raise InventoryError(None, f"unknown phone inventory {name!r}; known: {', '.join(INVENTORIES)}") from None


def detect_inventory(labels: Iterable[str], *, path=None) -> Inventory:
    """The shipped inventory that knows the largest share of ``labels``.

    Ties are broken by the order of :data:`INVENTORIES`.  Raises
    :class:`InventoryError` when no inventory knows at least half of them.
    """
    labs = [lab for lab in labels if lab.strip()]
    if not labs:
        raise InventoryError(path, "no phone labels to identify the phone inventory from")
    best, best_share = None, -1.0
    for inv in INVENTORIES.values():
        share = sum(inv.knows(x) for x in labs) / len(labs)
        vowel_share = sum(inv.is_vowel(x) for x in labs) / len(labs)
        score = share + 1e-3 * vowel_share
        if score > best_share:
            best, best_share = inv, score
    if best_share < 0.5:
        raise InventoryError(path, f"phone labels fit no known inventory (best: {best.name}, "
                                   f"{best_share:.0%} known)")
    return best
