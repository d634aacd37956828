"""The French sentences of the embedded corpus.

Plain, neutral sentences written for this project (no copyrighted text).  Their
syllable counts, as the project's syllabifier finds them on the phone tier that
Praat's eSpeak (``French (France)``) produces, span 1 to 21 syllables like the
article's training set.  ``n_syllables`` below is what eSpeak gave on the
reference machine (parselmouth 0.4.7, Praat 6.1.38); the generator recounts and
stores the counts it actually found in ``prototypes.json``.

The ids are ordered so that the first few sentences already cover short,
medium and long sentences (``generate_corpus(n_sentences=4)`` gives 3 to 16
syllables).  The three sentences of :data:`EXTRAPOLATION_SENTENCES` lie at the
extremes (1, 20 and 21 syllables): leave them out of training to test how a
model extrapolates to sentence lengths it has not seen (the other 21 sentences
span 2 to 19 syllables).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Sentence", "SENTENCES", "EXTRAPOLATION_SENTENCES", "sentence_by_id"]


@dataclass(frozen=True, slots=True)
class Sentence:
    """One sentence: its id (``s01`` ...), its text, and its expected syllable count."""

    id: str
    text: str
    n_syllables: int


SENTENCES: tuple[Sentence, ...] = (
    Sentence("s01", "Merci pour ces jolies fleurs.", 7),
    Sentence("s02", "Le médecin reçoit ses patients le lundi.", 12),
    Sentence("s03", "C'est fini.", 3),
    Sentence("s04", "Le facteur a déposé trois lettres et un colis ce matin.", 16),
    Sentence("s05", "Nous avons pris le bus ce matin.", 9),
    Sentence("s06", "Il fait beau ce soir.", 5),
    Sentence("s07", "Elle a lu le journal avant de partir au bureau.", 14),
    Sentence("s08", "Nous avons mangé une soupe de légumes.", 10),
    Sentence("s09", "La bibliothèque municipale ouvre ses portes à neuf heures le samedi.", 18),
    Sentence("s10", "Bonjour.", 2),
    Sentence("s11", "Le chat dort sur le canapé, près de la fenêtre.", 13),
    Sentence("s12", "Le train part dans une heure.", 6),
    Sentence("s13", "La voiture est garée devant la maison.", 11),
    Sentence("s14", "Nous partirons demain matin.", 8),
    Sentence("s15", "Le petit garçon regarde les bateaux qui passent sur le grand canal.", 17),
    Sentence("s16", "Je vous en prie.", 4),
    Sentence("s17", "Demain matin, nous irons au marché pour acheter du pain.", 15),
    Sentence("s18", "Le musée présente une exposition de peinture sur la vie des marins.", 19),
    Sentence("s19", "Mon voisin a planté un pommier dans son jardin.", 13),
    Sentence("s20", "Le café est encore chaud.", 7),
    Sentence("s21", "Elle a rangé les livres sur l'étagère.", 10),
    Sentence("s22", "Oui.", 1),
    Sentence("s23", "Pendant les vacances, nous avons visité plusieurs villages au bord de la mer.", 20),
    Sentence("s24", "Chaque été, ma grand-mère prépare de la confiture avec les fruits du verger.", 21),
)

#: Sentences at the extremes of the length range, to hold out for extrapolation tests.
EXTRAPOLATION_SENTENCES: tuple[str, ...] = ("s22", "s23", "s24")


def sentence_by_id(sid: str) -> Sentence:
    for s in SENTENCES:
        if s.id == sid:
            return s
    raise KeyError(sid)
