"""Durations from the rhythm coefficient C (SPEC §1 "Generation", step 2).

Each syllable ``i`` of the neutral take, with ``d_i`` the duration of its
phones and ``p_i`` the pause after it, gets the target duration
``T_i = Δ'_i (1 + C_i)`` (``Δ'`` from the model's corpus mean phone durations,
r = 0.6, D = 190 ms), which, like C, includes the following pause.

**The pause rule.**  All phones of a syllable are stretched by one factor
``k_i``.  Normally the syllable and its neutral pause are stretched alike,
``k_i = T_i / (d_i + p_i)`` (a neutral pause keeps its share; with the take's
own C nothing changes).  When the syllable ends a word and that factor exceeds
:data:`MAX_STRETCH` (1.6), the lengthening is *excessive*: the phones get 1.6
and the rest, ``q_i = T_i − 1.6 d_i``, becomes the pause after the syllable —
the neutral pause is stretched to it, or, when there was none, a silence of
``q_i`` is inserted if ``q_i ≥`` :data:`MIN_PAUSE` (40 ms; a shorter remainder
goes to the phones).  Inside a word there is no room for a pause: the phones
take it all.  So pauses emerge where lengthening at a word boundary is
excessive.  The last syllable has no following pause
(C does not count one); silence before the first and after the last syllable
is kept as it is.

:func:`plan_durations` returns a :class:`Timing`: the new phone, syllable and
word times, the :class:`~bayes_sfc.synthesis.psola.Warp` for PSOLA, and the
silences to insert after it.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np

from ..corpus.inventory import get_inventory
from ..corpus.model import Phone, Utterance, Word
from ..features.acoustic import AcousticSettings
from .psola import RAMP, Warp

__all__ = ["MAX_STRETCH", "MIN_PAUSE", "MIN_KEPT_PAUSE", "Timing", "expected_durations", "plan_durations"]

MAX_STRETCH = 1.6
MIN_PAUSE = 0.04
MIN_KEPT_PAUSE = 0.005
MIN_FACTOR = 0.2
MAX_PAUSE_GROWTH = 4.0


class Timing(NamedTuple):
    """New timing of a take.

    Attributes
    ----------
    phones : tuple of Phone
        Every phone and pause interval in new time (inserted pauses have empty labels; one
        inserted next to a kept pause is merged into it).
    syllables : (n, 2) new syllable start/end
    nuclei : (n, 2) new nucleus start/end
    words : tuple of Word
    warp : Warp
        Original → PSOLA time (before insertions).
    insertions : (m, 2) array of (PSOLA-time, duration) silences inserted after PSOLA
    targets : (n,) target durations T_i (phones + pause)
    factors : (n,) phone stretch factors k_i
    pauses : (n,) new pause after each syllable
    total : float, new duration of the take
    """

    phones: tuple
    syllables: np.ndarray
    nuclei: np.ndarray
    words: tuple
    warp: Warp
    insertions: np.ndarray
    targets: np.ndarray
    factors: np.ndarray
    pauses: np.ndarray
    total: float

    def to_new(self, u) -> np.ndarray:
        """Original time → new time (PSOLA warp, then the inserted silences)."""
        t = self.warp.forward(u)
        return t + self._shift(t)

    def psola_to_new(self, t) -> np.ndarray:
        t = np.asarray(t, float)
        return t + self._shift(t)

    def _shift(self, t):
        t = np.asarray(t, float)
        s = np.zeros_like(t)
        for at, dur in self.insertions:
            s = s + np.where(t >= at - 1e-9, dur, 0.0)
        return s


def expected_durations(utt: Utterance, phone_means: dict, *, r: float = AcousticSettings.r,
                       D: float = AcousticSettings.D) -> np.ndarray:
    """Δ'_i of every syllable (unknown phones fall back to the mean over all phones)."""
    inv = get_inventory(utt.inventory) if utt.inventory else None
    fallback = float(np.mean(list(phone_means.values())))
    out = []
    for s in utt.syllables:
        tot = 0.0
        for p in s.phones:
            lab = inv.normalise(p.label) if inv else p.label
            tot += phone_means.get(lab, fallback)
        out.append((1 - r) * tot + r * D)
    return np.array(out)


def _word_final(utt: Utterance) -> np.ndarray:
    """Syllables where a pause may emerge: word ends (or, when words are unknown, before a neutral pause)."""
    n = utt.n_syllables
    wf = np.zeros(n, bool)
    for i, s in enumerate(utt.syllables):
        if i + 1 < n:
            nxt = utt.syllables[i + 1]
            if s.word is None or nxt.word is None:
                wf[i] = s.pause_after > 0
            else:
                wf[i] = s.pause_after > 0 or nxt.word != s.word
    return wf


def plan_durations(utt: Utterance, C: Sequence[float], phone_means: dict, *, total: float,
                   r: float = AcousticSettings.r, D: float = AcousticSettings.D, max_stretch: float = MAX_STRETCH,
                   min_pause: float = MIN_PAUSE) -> Timing:
    """New timing of ``utt`` for per-syllable lengthening coefficients ``C`` (see module docstring).

    ``total`` is the duration of the neutral audio.
    """
    C = np.asarray(C, float)
    n = utt.n_syllables
    if C.shape != (n,):
        raise ValueError(f"need {n} rhythm coefficients, got {C.shape}")
    exp = expected_durations(utt, phone_means, r=r, D=D)
    T = np.maximum(exp * (1.0 + C), 0.03)
    d = np.array([s.duration for s in utt.syllables])
    p = np.array([s.pause_after for s in utt.syllables])
    k, q = _stretch_and_pauses(T, d, p, _word_final(utt), max_stretch=max_stretch, min_pause=min_pause)
    warp, insert_after = _warp_and_insertions(utt, k, q, p, total)
    ins_arr = _insertion_times(utt, warp, insert_after)
    timing = Timing(phones=(), syllables=np.zeros((0, 2)), nuclei=np.zeros((0, 2)), words=(), warp=warp,
                    insertions=ins_arr, targets=T, factors=k, pauses=q, total=0.0)
    new_phones = _new_phones(utt, timing)
    sb = np.array([[_new_edge(timing, s.start, "start"), _new_edge(timing, s.end, "end")] for s in utt.syllables])
    nb = np.array([[_new_edge(timing, s.nucleus_phone.start, "start"), _new_edge(timing, s.nucleus_phone.end, "end")]
                   for s in utt.syllables])
    words = tuple(Word(w.label, _new_edge(timing, w.start, "start"), _new_edge(timing, w.end, "end"))
                  for w in utt.words)
    total_new = float(warp.new_total + (ins_arr[:, 1].sum() if len(ins_arr) else 0.0))
    return timing._replace(phones=new_phones, syllables=sb, nuclei=nb, words=words, total=total_new)


def _stretch_and_pauses(T: np.ndarray, d: np.ndarray, p: np.ndarray, wf: np.ndarray, *, max_stretch: float,
                        min_pause: float) -> tuple[np.ndarray, np.ndarray]:
    """(phone stretch factors k, new pause after each syllable q): the module docstring's pause rule."""
    n = len(T)
    k = np.empty(n)
    q = np.zeros(n)
    for i in range(n):
        if i == n - 1:
            k[i] = T[i] / d[i]
            continue
        k0 = T[i] / (d[i] + p[i])                # phones and the existing pause stretched alike
        if wf[i] and k0 > max_stretch:            # excessive lengthening at a word end: a pause emerges
            ki, qi = max_stretch, T[i] - max_stretch * d[i]
            if p[i] <= 0 and qi < min_pause:
                ki, qi = T[i] / d[i], 0.0
        else:
            ki, qi = k0, k0 * p[i]
        k[i], q[i] = ki, qi
    return np.maximum(k, MIN_FACTOR), q


def _warp_and_insertions(utt: Utterance, k: np.ndarray, q: np.ndarray, p: np.ndarray, total: float):
    """(PSOLA warp, per syllable but the last: ``None`` or ``(where, duration)`` of the silence inserted after it).

    ``where`` is ``"end"`` (at the syllable's end) or ``"start"`` (at the next syllable's start, after a kept pause).
    """
    n = utt.n_syllables
    # segments of original time: each syllable's phones, then its pause (if any).  A pause
    # that must grow more than MAX_PAUSE_GROWTH times keeps its length and gets the rest as
    # inserted silence (a huge PSOLA factor would smear the DurationTier's 1 ms ramps).
    bounds, factors, insert_after = [utt.syllables[0].start], [], []
    for i, s in enumerate(utt.syllables):
        bounds.append(s.end)
        factors.append(k[i])
        if i + 1 < n:
            nxt = utt.syllables[i + 1].start
            if p[i] > RAMP * 2:
                bounds.append(nxt)
                if q[i] > MAX_PAUSE_GROWTH * p[i]:
                    factors.append(1.0)
                    insert_after.append(("start", q[i] - p[i]))
                else:
                    factors.append(max(q[i], 1e-3) / p[i])
                    insert_after.append(None)
            else:
                insert_after.append(("end", q[i]) if q[i] > 0 else None)
    bounds = np.asarray(bounds)
    # boundaries closer than the Warp's ramp (touching segments) are merged into the next segment
    keep = np.concatenate([[True], np.diff(bounds) > 2 * RAMP])
    if not keep.all():
        bounds, factors = bounds[keep], list(np.asarray(factors)[keep[1:]])
    h = RAMP
    lo = max(bounds[0], h)
    hi = min(bounds[-1], total - h)
    bounds[0], bounds[-1] = lo, hi
    return Warp(bounds, factors, total), insert_after


def _insertion_times(utt: Utterance, warp: Warp, insert_after: list) -> np.ndarray:
    """(m, 2) array of (PSOLA time, duration) of the silences inserted after PSOLA."""
    ins = []
    for i, s in enumerate(utt.syllables[:-1]):
        if insert_after[i] is not None:
            where, dur = insert_after[i]
            at = s.end if where == "end" else utt.syllables[i + 1].start
            ins.append((float(warp.forward(at)), float(dur)))
    return np.array(ins).reshape(-1, 2)


def _new_phones(utt: Utterance, timing: Timing) -> tuple:
    """Every phone and pause interval in new time, and the inserted silences (one touching a kept pause
    merged into it)."""
    new_phones: list[Phone] = []
    for ph in utt.phones:
        new_phones.append(Phone(ph.label, _new_edge(timing, ph.start, "start"), _new_edge(timing, ph.end, "end")))
    for at, dur in timing.insertions:
        t0 = float(at + timing._shift(at - 1e-7))
        new_phones.append(Phone("", t0, t0 + float(dur)))
    new_phones.sort(key=lambda x: (x.start, x.end))
    # an inserted silence touching a kept pause is one pause, not two empty intervals
    merged: list[Phone] = []
    for ph in new_phones:
        if merged and ph.is_pause and merged[-1].is_pause and ph.start <= merged[-1].end + 1e-9:
            merged[-1] = Phone(merged[-1].label, merged[-1].start, max(merged[-1].end, ph.end))
        else:
            merged.append(ph)
    return tuple(merged)


def _new_edge(timing: Timing, u: float, side: str) -> float:
    """New time of an original boundary.  A silence inserted exactly there comes after an
    interval's ``end`` and before the next interval's ``start``."""
    t = float(timing.warp.forward(u))
    return t + float(timing._shift(t - 1e-7 if side == "end" else t + 1e-7))
