"""Writing an utterance's alignment as a TextGrid (bayes_sfc.corpus.export): round trips."""

from __future__ import annotations

import pytest

from bayes_sfc.corpus.assemble import utterance_from_textgrid
from bayes_sfc.corpus.audio import audio_duration
from bayes_sfc.corpus.export import write_utterance_textgrid
from bayes_sfc.corpus.textgrid import read_textgrid


def _reread(utt, path, inventory="auto"):
    return utterance_from_textgrid(id=utt.id, actor=utt.actor, style=utt.style, sentence=utt.sentence,
                                   take=utt.take, audio=utt.audio, textgrid=path, inventory=inventory)


def _assert_same_syllables(a, b):
    assert b.n_syllables == a.n_syllables
    for i, (s, t) in enumerate(zip(a.syllables, b.syllables)):
        assert t.phones == s.phones, f"syllable {i}: phones differ"
        assert t.nucleus == s.nucleus, f"syllable {i}: nucleus differs"
        assert t.text == s.text, f"syllable {i}: label differs"
        assert t.pause_after == pytest.approx(s.pause_after, abs=1e-9)
        assert t.word == s.word


EMODB_TAKES = ("03a01Nc", "09b03Nb", "03b10Wc", "09a07Eb", "09b10Aa")


@pytest.mark.shared_data
@pytest.mark.parametrize("stem", EMODB_TAKES)
def test_emodb_round_trip(emodb_dir, tmp_path, stem):
    from bayes_sfc.corpus.emodb import INVENTORY, read_emodb_take

    wav = emodb_dir / "wav" / f"{stem}.wav"
    if not wav.is_file():
        pytest.skip(f"{wav} is absent")
    utt = read_emodb_take(emodb_dir, wav)
    tg = write_utterance_textgrid(utt, tmp_path / f"{stem}.TextGrid")
    al = read_textgrid(tg)
    assert al.tier_names == ("phones", "syllables")          # EmoDB has no words
    assert al.xmax == pytest.approx(audio_duration(wav))
    # pauses come back as empty intervals; every phone and pause interval is there
    assert [(p.label, p.start, p.end) for p in al.phones] == \
        [("" if p.is_pause else p.label, p.start, p.end) for p in utt.phones]
    _assert_same_syllables(utt, _reread(utt, tg, inventory=INVENTORY))
    # the inventory is recognised from the written labels too
    again = _reread(utt, tg)
    assert again.inventory == INVENTORY
    _assert_same_syllables(utt, again)


@pytest.fixture(scope="module")
def tiny_corpus(tmp_path_factory):
    from bayes_sfc.corpus.directory import read_directory_corpus
    from bayes_sfc.synthetic import generate_corpus

    path = generate_corpus(tmp_path_factory.mktemp("export") / "corpus", seed=0, n_sentences=2)
    return read_directory_corpus(path)


@pytest.mark.slow
def test_embedded_corpus_round_trip(tiny_corpus, tmp_path):
    utts = [u for u in tiny_corpus if u.style == tiny_corpus.neutral_style][:1] + \
           [u for u in tiny_corpus if u.style != tiny_corpus.neutral_style][:1]
    for utt in utts:
        assert utt.words, "embedded takes have words"
        tg = write_utterance_textgrid(utt, tmp_path / f"{utt.id}.TextGrid")
        al = read_textgrid(tg)
        assert al.tier_names == ("words", "phones", "syllables")
        assert [w.label for w in al.words] == [w.label for w in utt.words]
        back = _reread(utt, tg, inventory=utt.inventory)
        _assert_same_syllables(utt, back)
        assert back.words == utt.words


def test_convert_accepts_the_exported_textgrid(tmp_path, toy_take):
    """The written TextGrid is one ``load_neutral`` (the conversion's reader) accepts."""
    from bayes_sfc.corpus.assemble import utterance_from_textgrid as read
    from bayes_sfc.synthesis.convert import load_neutral

    wav, tg = toy_take
    utt = read(id="toy", actor="a", style="neutral", sentence="s", take="1", audio=wav, textgrid=tg)
    out = write_utterance_textgrid(utt, tmp_path / "out.TextGrid")
    inp = load_neutral(wav, out)
    _assert_same_syllables(utt, inp.utt)


def test_conversion_report_statistics():
    """The shape and spread statistics of the conversion report on hand-made contours."""
    import numpy as np

    from bayes_sfc.reports.conversion import _sd_mean, _within_sd, _zigzag

    line = np.array([[0.0, 1.0, 2.0], [2.0, 2.0, 2.0]])           # straight within each nucleus
    assert _zigzag(line) == 0.0
    assert _zigzag(np.array([[0.0, -4.0, 0.0], [1.0, 1.0, np.nan]])) == 4.0   # NaN syllable ignored
    assert _within_sd(np.array([[0.0], [2.0], [np.nan]])) == 1.0              # ddof=0, finite only
    two = np.stack([np.zeros((2, 3)), np.ones((2, 3))])
    assert _sd_mean(two) == pytest.approx(np.sqrt(0.5))                       # ddof=1 across variants
    two[0, 0, 0] = np.nan                                                     # a point missing in one variant
    assert _sd_mean(two, 10.0) == pytest.approx(10 * np.sqrt(0.5))
