"""Durations from the rhythm coefficient C (SPEC §1 "Generation" step 2; bayes_sfc.synthesis.durations).

Checked on real utterances of a tiny generated corpus: every syllable lasts
Δ'(1 + C) (with the pause that follows it), its phones share one stretch
factor, and the pause rule puts a silence after a word-final syllable whose
lengthening is excessive, never inside a word.
"""

from __future__ import annotations

import numpy as np
import pytest

from bayes_sfc.corpus.assemble import make_utterance
from bayes_sfc.corpus.model import Phone, Word
from bayes_sfc.features.acoustic import phone_means, rhythm_coefficients
from bayes_sfc.synthesis.durations import (MAX_STRETCH, MIN_FACTOR, MIN_PAUSE, Timing, expected_durations,
                                           plan_durations)

TOL = 0.002  # 2 ms


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    from bayes_sfc.corpus.directory import read_directory_corpus
    from bayes_sfc.synthetic import generate_corpus

    d = generate_corpus(tmp_path_factory.mktemp("durations") / "corpus", seed=0, n_sentences=3)
    return read_directory_corpus(d)


@pytest.fixture(scope="module")
def means(corpus):
    return phone_means(list(corpus))


def _utt(corpus, uid):
    return next(u for u in corpus if u.id == uid)


def _total(utt) -> float:
    return float(utt.phones[-1].end)


def _spans(t: Timing) -> np.ndarray:
    """New syllable spans: start of i to start of i + 1 (the last: its own end)."""
    st = t.syllables[:, 0]
    return np.append(np.diff(st), t.syllables[-1, 1] - t.syllables[-1, 0])


def _speech_phones(phones):
    return [p for p in phones if not p.is_pause]


def _check_phones_well_formed(t: Timing, total_new: float):
    ph = t.phones
    assert all(p.end > p.start for p in ph), "every phone must last a positive time"
    for a, b in zip(ph, ph[1:]):
        assert b.start >= a.end - 1e-9, f"phones overlap: {a} / {b}"
        assert b.start <= a.end + 1e-6, f"gap between phones: {a} / {b}"  # the corpus takes are contiguous
    assert ph[0].start == pytest.approx(0.0, abs=1e-9)
    assert ph[-1].end == pytest.approx(total_new, abs=1e-6)


def _check_targets(utt, t: Timing, C, means, *, tol=TOL):
    exp = expected_durations(utt, means)
    np.testing.assert_allclose(t.targets, np.maximum(exp * (1 + np.asarray(C)), 0.03), atol=1e-12)
    np.testing.assert_allclose(_spans(t), t.targets, atol=tol)


def _check_same_factor(utt, t: Timing, *, tol=0.001):
    """Every phone of syllable i is stretched by factors[i] (1 ms slack for the DurationTier's ramps)."""
    old = _speech_phones(utt.phones)
    new = _speech_phones(t.phones)
    assert [p.label for p in old] == [p.label for p in new]
    j = 0
    for i, s in enumerate(utt.syllables):
        for p in s.phones:
            assert old[j] == p
            assert new[j].duration == pytest.approx(t.factors[i] * p.duration, abs=tol), (i, p.label)
            j += 1
    assert j == len(old)


def _gap_pause(t: Timing, i: int) -> tuple[float, float]:
    """(gap between new syllables i and i+1, total length of empty-label phones inside it)."""
    a, b = t.syllables[i, 1], t.syllables[i + 1, 0]
    empty = sum(p.duration for p in t.phones if p.is_pause and p.start >= a - 1e-6 and p.end <= b + 1e-6)
    return float(b - a), float(empty)


def _close_pause(utt, i: int):
    """The utterance with the pause after syllable ``i`` removed (its last phone runs to the next syllable)."""
    s, nxt = utt.syllables[i], utt.syllables[i + 1]
    assert s.pause_after > 0
    phones = []
    for p in utt.phones:
        if p.is_pause and p.start >= s.end - 1e-9 and p.end <= nxt.start + 1e-9:
            continue
        if p == s.phones[-1]:
            p = Phone(p.label, p.start, nxt.start)
        phones.append(p)
    words = tuple(Word(w.label, w.start, nxt.start) if abs(w.end - s.end) < 1e-6 else w for w in utt.words)
    u = make_utterance(id=f"{utt.id}_closed", actor=utt.actor, style=utt.style, sentence=utt.sentence, take="1",
                       audio=utt.audio, phones=phones, words=words, inventory=utt.inventory, check_audio=False)
    assert u.n_syllables == utt.n_syllables and u.syllables[i].pause_after == 0.0
    return u


def _C_for(utt, means, i: int, target: float, base=None):
    """C vector (``base`` or zeros) with syllable i's C set so that its target is ``target`` seconds."""
    exp = expected_durations(utt, means)
    C = np.zeros(utt.n_syllables) if base is None else np.array(base, float)
    C[i] = target / exp[i] - 1.0
    return C


# ----------------------------------------------------------------------------- targets are met

def test_random_C_targets_met(corpus, means):
    rng = np.random.default_rng(0)
    n_checked = 0
    for u in corpus:
        for _ in range(3):
            C = rng.normal(0.1, 0.2, u.n_syllables)
            t = plan_durations(u, C, means, total=_total(u))
            _check_targets(u, t, C, means)
            _check_same_factor(u, t)
            _check_phones_well_formed(t, t.total)
            # speech before the first and after the last syllable is left as it was
            assert t.syllables[0, 0] == pytest.approx(u.syllables[0].start, abs=5e-4)  # 1 ms ramp
            tail = _total(u) - u.syllables[-1].end
            assert t.total == pytest.approx(t.syllables[0, 0] + _spans(t).sum() + tail, abs=1e-3)
            assert t.total == pytest.approx(float(t.to_new(_total(u))), abs=1e-6)
            # the pause after each syllable is an empty-label stretch of the expected length
            for i in range(u.n_syllables - 1):
                gap, empty = _gap_pause(t, i)
                assert gap == pytest.approx(t.pauses[i], abs=TOL)
                assert empty == pytest.approx(gap, abs=1e-6)
            # new syllable / nucleus / word times agree with the phones
            sp = _speech_phones(t.phones)
            j = 0
            for i, s in enumerate(u.syllables):
                assert t.syllables[i, 0] == pytest.approx(sp[j].start, abs=1e-9)
                assert t.nuclei[i, 0] == pytest.approx(sp[j + s.nucleus].start, abs=1e-9)
                assert t.nuclei[i, 1] == pytest.approx(sp[j + s.nucleus].end, abs=1e-9)
                j += len(s.phones)
                assert t.syllables[i, 1] == pytest.approx(sp[j - 1].end, abs=1e-9)
            assert len(t.words) == len(u.words)
            assert all(w.end > w.start for w in t.words)
            n_checked += 1
    assert n_checked == 3 * len(corpus)


def test_zero_C_gives_expected_durations(corpus, means):
    """C = 0: every syllable (with its pause) lasts exactly Δ' — the model's expected duration."""
    for u in corpus.select(styles=["neutral"]):
        C = np.zeros(u.n_syllables)
        t = plan_durations(u, C, means, total=_total(u))
        np.testing.assert_allclose(t.targets, expected_durations(u, means), atol=1e-12)
        np.testing.assert_allclose(_spans(t), expected_durations(u, means), atol=TOL)
        _check_same_factor(u, t)


def test_measured_C_keeps_syllable_spans(corpus, means):
    """C measured on the take itself: each syllable + pause keeps its neutral length, so does the take."""
    for u in corpus.select(styles=["neutral"]):
        C, _ = rhythm_coefficients(u, means)
        t = plan_durations(u, C, means, total=_total(u))
        old = np.array([s.duration + s.pause_after for s in u.syllables])
        old[-1] = u.syllables[-1].duration
        np.testing.assert_allclose(_spans(t), old, atol=TOL)
        assert t.total == pytest.approx(_total(u), abs=TOL)


# ----------------------------------------------------------------------------- the pause rule

def test_pause_grows_where_neutral_had_one(corpus, means):
    u = _utt(corpus, "male1_s01_neutral")          # "Merci | pour | ces | jolies | fleurs"
    i = 1                                           # "si": ends "Merci", followed by a 49 ms pause
    s = u.syllables[i]
    assert s.pause_after > 0.03 and s.word != u.syllables[i + 1].word
    C = np.zeros(u.n_syllables)
    C[i] = 3.0
    t = plan_durations(u, C, means, total=_total(u))
    _check_targets(u, t, C, means)
    assert t.factors[i] == pytest.approx(MAX_STRETCH)
    want = t.targets[i] - MAX_STRETCH * s.duration
    assert want >= MIN_PAUSE
    gap, empty = _gap_pause(t, i)
    assert gap == pytest.approx(want, abs=TOL) and empty == pytest.approx(gap, abs=1e-6)
    assert t.pauses[i] == pytest.approx(want, abs=1e-9)
    # the pause is one empty-label interval
    pauses = [p for p in t.phones if p.is_pause and p.start >= t.syllables[i, 1] - 1e-6
              and p.end <= t.syllables[i + 1, 0] + 1e-6]
    assert len(pauses) == 1 and pauses[0].duration == pytest.approx(want, abs=TOL)


def test_pause_inserted_where_neutral_had_none(corpus, means):
    u = _close_pause(_utt(corpus, "male1_s01_neutral"), 2)   # "pour" now runs straight into "ces"
    i = 2
    s = u.syllables[i]
    C = np.zeros(u.n_syllables)
    C[i] = 3.0
    t = plan_durations(u, C, means, total=_total(u))
    _check_targets(u, t, C, means)
    _check_same_factor(u, t)
    want = t.targets[i] - MAX_STRETCH * s.duration
    assert want >= MIN_PAUSE
    assert t.factors[i] == pytest.approx(MAX_STRETCH)
    assert t.insertions.shape == (1, 2)
    assert t.insertions[0, 1] == pytest.approx(want, abs=1e-9)
    # inserted right at the (PSOLA-time) end of the syllable
    assert t.insertions[0, 0] == pytest.approx(float(t.warp.forward(s.end)), abs=1e-9)
    gap, empty = _gap_pause(t, i)
    assert gap == pytest.approx(want, abs=TOL) and empty == pytest.approx(gap, abs=1e-6)
    new = [p for p in t.phones if p.is_pause and abs(p.start - t.syllables[i, 1]) < 1e-6]
    assert len(new) == 1 and new[0].duration == pytest.approx(want, abs=1e-6)
    _check_phones_well_formed(t, t.total)
    assert t.total == pytest.approx(t.warp.new_total + want, abs=1e-9)


def test_small_excess_goes_to_the_phones(corpus, means):
    """Word-final, no neutral pause: a remainder below MIN_PAUSE is no pause, the phones take it."""
    u = _close_pause(_utt(corpus, "male1_s01_neutral"), 2)
    i = 2
    d = u.syllables[i].duration
    for extra, pause in ((0.5 * MIN_PAUSE, False), (1.5 * MIN_PAUSE, True)):
        C = _C_for(u, means, i, MAX_STRETCH * d + extra)
        t = plan_durations(u, C, means, total=_total(u))
        _check_targets(u, t, C, means)
        gap, _ = _gap_pause(t, i)
        if pause:
            assert len(t.insertions) == 1 and gap == pytest.approx(extra, abs=TOL)
            assert t.factors[i] == pytest.approx(MAX_STRETCH)
        else:
            assert len(t.insertions) == 0 and gap == pytest.approx(0.0, abs=1e-6)
            assert t.factors[i] == pytest.approx(MAX_STRETCH + extra / d)


def test_no_pause_inside_a_word(corpus, means):
    u = _utt(corpus, "male1_s01_neutral")
    i = 4                                            # "ʒo" of "jolies": word-internal, no pause after
    assert u.syllables[i].word == u.syllables[i + 1].word and u.syllables[i].pause_after == 0
    C = np.zeros(u.n_syllables)
    C[i] = 3.0
    t = plan_durations(u, C, means, total=_total(u))
    _check_targets(u, t, C, means)
    _check_same_factor(u, t)
    assert t.factors[i] == pytest.approx(t.targets[i] / u.syllables[i].duration)
    assert t.factors[i] > MAX_STRETCH
    assert t.pauses[i] == 0.0 and len(t.insertions) == 0
    gap, empty = _gap_pause(t, i)
    assert gap == pytest.approx(0.0, abs=1e-6) and empty == 0.0


def test_last_syllable_gets_no_pause(corpus, means):
    u = _utt(corpus, "male1_s01_neutral")
    C = np.zeros(u.n_syllables)
    C[-1] = 3.0
    t = plan_durations(u, C, means, total=_total(u))
    _check_targets(u, t, C, means)
    assert t.factors[-1] == pytest.approx(t.targets[-1] / u.syllables[-1].duration)
    assert len(t.insertions) == 0
    # the silence after the last syllable is kept as it was
    assert t.total - t.syllables[-1, 1] == pytest.approx(_total(u) - u.syllables[-1].end, abs=1e-3)


# ----------------------------------------------------------------------------- edge cases

def test_one_syllable_utterance(corpus, means):
    src = _utt(corpus, "male1_s03_neutral")
    s = src.syllables[0]
    end = s.end + 0.2
    phones = [Phone("", 0.0, s.start), *s.phones, Phone("", s.end, end)]
    words = (Word(src.words[s.word].label, s.start, s.end),)
    u = make_utterance(id="one", actor="a", style="neutral", sentence="one", take="1", audio=src.audio,
                       phones=phones, words=words, inventory=src.inventory, check_audio=False)
    assert u.n_syllables == 1
    for c in (-0.3, 0.0, 0.4, 3.0):
        t = plan_durations(u, [c], means, total=end)
        _check_targets(u, t, [c], means)
        _check_same_factor(u, t)
        _check_phones_well_formed(t, t.total)
        assert len(t.insertions) == 0
        assert t.total == pytest.approx(end + t.targets[0] - s.duration, abs=TOL)
    with pytest.raises(ValueError, match="rhythm coefficients"):
        plan_durations(u, [0.0, 0.0], means, total=end)


@pytest.mark.parametrize("c", [-0.95, -5.0, -1e6])
def test_very_negative_C_is_clamped(corpus, means, c):
    for u in corpus.select(styles=["neutral"]):
        C = np.full(u.n_syllables, c)
        C[::3] = 0.0                                    # and a mix with ordinary syllables
        t = plan_durations(u, C, means, total=_total(u))
        assert np.all(t.targets >= 0.03 - 1e-12)
        assert np.all(t.factors >= MIN_FACTOR - 1e-12)
        assert np.all(np.isfinite(t.factors)) and np.isfinite(t.total) and t.total > 0
        _check_phones_well_formed(t, t.total)
        assert np.all(np.diff(t.syllables.ravel()) >= -1e-9)
        assert np.all(t.pauses >= 0)
        grid = np.linspace(0, _total(u), 500)
        assert np.all(np.diff(t.to_new(grid)) > 0)
        # a syllable whose target the floor on the stretch factor allows is met exactly
        d = np.array([s.duration for s in u.syllables])
        ok = t.targets >= MIN_FACTOR * d + 0.01
        np.testing.assert_allclose(_spans(t)[ok], t.targets[ok], atol=TOL)


def test_huge_and_mixed_C(corpus, means):
    """Extreme lengthening everywhere: still well-formed, pauses only at word ends, targets met."""
    rng = np.random.default_rng(1)
    for u in corpus.select(styles=["neutral"]):
        C = rng.uniform(-0.9, 6.0, u.n_syllables)
        t = plan_durations(u, C, means, total=_total(u))
        _check_phones_well_formed(t, t.total)
        d = np.array([s.duration for s in u.syllables])
        ok = t.targets >= MIN_FACTOR * d + 0.01
        np.testing.assert_allclose(_spans(t)[ok], t.targets[ok], atol=TOL)
        for i in range(u.n_syllables - 1):
            inside = u.syllables[i].word == u.syllables[i + 1].word and u.syllables[i].pause_after == 0
            if inside:
                assert _gap_pause(t, i)[0] == pytest.approx(0.0, abs=1e-6)
