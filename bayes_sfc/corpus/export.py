"""Writing an utterance's alignment back out as a TextGrid.

EmoDB takes carry xlabel label files (``lablaut``/``labsilb``), not TextGrids;
:func:`write_utterance_textgrid` writes the alignment the project read from
them (or from anywhere else) as a Praat TextGrid that
:func:`~bayes_sfc.corpus.textgrid.read_textgrid` and
:func:`~bayes_sfc.corpus.assemble.utterance_from_textgrid` read back to the
same syllables, so that ``bayes-sfc convert`` runs on such takes::

    from bayes_sfc.corpus.emodb import read_emodb_take
    from bayes_sfc.corpus.export import write_utterance_textgrid

    utt = read_emodb_take("emodb", "emodb/wav/03a01Nc.wav")
    write_utterance_textgrid(utt, "03a01Nc.TextGrid")

Tiers, in this order:

``words``
    Only when the utterance has words (EmoDB has none).
``phones``
    Every phone interval with its label; pauses (``Phone.is_pause``) as empty
    intervals, and gaps filled with empty intervals.
``syllables``
    One interval per syllable from its first phone's start to its last
    phone's end, labelled with the syllable's text (its label, else its phones
    joined).  Phones are assigned to syllables by their midpoint on reading,
    so the round trip keeps each syllable's phones; the nucleus is found again
    as the longest vowel (or sonorant) of the syllable, which is how the
    readers chose it in the first place.

``xmax`` is the audio's duration (from its header), or the end of the last
phone when that is later (an alignment may run a few ms past the audio).
"""

from __future__ import annotations

from pathlib import Path

from .audio import audio_duration
from .model import PAUSE_LABELS, Utterance
from .textgrid import write_textgrid

__all__ = ["utterance_tiers", "write_utterance_textgrid"]


def utterance_tiers(utt: Utterance) -> list[tuple[str, list[tuple[float, float, str]]]]:
    """The (name, intervals) tiers :func:`write_utterance_textgrid` writes."""
    phones = [(p.start, p.end, "" if p.is_pause else p.label) for p in utt.phones if p.end > p.start]
    syls = [(s.start, s.end, _syllable_label(s)) for s in utt.syllables]
    tiers = [("phones", phones), ("syllables", syls)]
    if utt.words:
        tiers.insert(0, ("words", [(w.start, w.end, w.label) for w in utt.words if w.end > w.start]))
    return tiers


def _syllable_label(s) -> str:
    lab = s.text.strip()
    # an empty or pause-like label would make the reader skip the syllable

    return lab if lab and lab not in PAUSE_LABELS else "".join(p.label for p in s.phones) or "syl"


def write_utterance_textgrid(utt: Utterance, path: str | Path) -> Path:
    """Write ``utt``'s phones, syllables (and words) as a long-format TextGrid.

    Parameters
    ----------
    utt : Utterance
    path : str or Path
        Where to write (atomically); the parent folder must exist.

    Returns
    -------
    Path
    """
    path = Path(path)
    xmax = audio_duration(utt.audio)
    last = max((p.end for p in utt.phones), default=0.0)
    xmax = max(xmax, last)
    write_textgrid(path, xmax=xmax, tiers=utterance_tiers(utt))
    return path
