"""TextGrid reading: tier detection on real fixtures, round trip, errors, fuzzing."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from bayes_sfc.corpus.textgrid import read_textgrid, write_textgrid
from bayes_sfc.errors import AlignmentError, InputError


@pytest.mark.parametrize("rel,phones,words,syll", [
    ("librivox_fr_mfa/VH_dernierjour_chapI_01.TextGrid", "phones", True, False),
    ("pysfc_morlec_fr/morlec_DC_393.TextGrid", "PHON", True, True),
    ("parselmouth_en/the_north_wind_and_the_sun.TextGrid", "phonemes", False, False),
    ("praatio_en/mary.TextGrid", "phone", True, False),  # short-format TextGrid
])
def test_tier_detection_on_fixtures(fixtures_dir, rel, phones, words, syll):
    al = read_textgrid(fixtures_dir / rel)
    assert phones in al.tier_names
    assert len(al.phones) > 5
    assert bool(al.words) is words
    assert (al.syllables is not None) is syll
    assert all(p.end > p.start for p in al.phones)
    assert al.phones == tuple(sorted(al.phones, key=lambda p: p.start))


def test_morlec_seven_tiers(fixtures_dir):
    al = read_textgrid(fixtures_dir / "pysfc_morlec_fr/morlec_DC_393.TextGrid")
    assert len(al.tier_names) == 7
    assert [w.label for w in al.words][:2] == ["SON", "BAGOU"]
    assert len(al.syllables) == 15  # the last interval covers the final pause


def test_morlec_utterance_syllables(fixtures_dir):
    from bayes_sfc.corpus.assemble import utterance_from_textgrid

    d = fixtures_dir / "pysfc_morlec_fr"
    u = utterance_from_textgrid(id="dc393", actor="a", style="neutral", sentence="393", take="1",
                                audio=d / "morlec_DC_393.wav", textgrid=d / "morlec_DC_393.TextGrid")
    # son ba-gou pou-rraient fa-ci-li-ter la com-mu-nau-té
    assert u.inventory == "fr-sampa"
    assert u.n_syllables == 14
    assert [w.label for w in u.words] == ["SON", "BAGOU", "POURRAIENT", "FACILITER", "LA", "COMMUNAUTE"]
    assert [s.word for s in u.syllables] == [0, 1, 1, 2, 2, 3, 3, 3, 3, 4, 5, 5, 5, 5]


def test_tier_override(fixtures_dir):
    al = read_textgrid(fixtures_dir / "praatio_en/bobby_words.TextGrid", phone_tier="word")
    assert [p.label for p in al.phones if p.label][:2] == ["BOBBY", "RIPPED"]
    with pytest.raises(AlignmentError, match="no tier named 'nope'"):
        read_textgrid(fixtures_dir / "praatio_en/bobby_words.TextGrid", phone_tier="nope")


def test_round_trip(tmp_path):
    p = tmp_path / "a.TextGrid"
    write_textgrid(p, xmax=1.0, tiers=[("phones", [(0.1, 0.2, "a"), (0.25, 0.5, "b\"q")]), ("words", [(0.1, 0.5, "ab")])])
    al = read_textgrid(p)
    assert [(p.label, round(p.start, 6), round(p.end, 6)) for p in al.phones] == [
        ("", 0.0, 0.1), ("a", 0.1, 0.2), ("", 0.2, 0.25), ('b"q', 0.25, 0.5), ("", 0.5, 1.0)]
    assert al.xmax == 1.0


def test_no_phone_tier(tmp_path):
    p = tmp_path / "w.TextGrid"
    write_textgrid(p, xmax=1.0, tiers=[("words", [(0.1, 0.5, "ab")])])
    with pytest.raises(AlignmentError) as e:
        read_textgrid(p)
    assert "w.TextGrid" in str(e.value) and "no phone tier" in str(e.value)


def test_zero_length_interval(tmp_path):
    p = tmp_path / "z.TextGrid"
    p.write_text('File type = "ooTextFile"\nObject class = "TextGrid"\n\nxmin = 0\nxmax = 1\ntiers? <exists>\n'
                 'size = 1\nitem []:\n    item [1]:\n        class = "IntervalTier"\n        name = "phones"\n'
                 '        xmin = 0\n        xmax = 1\n        intervals: size = 3\n'
                 '        intervals [1]:\n            xmin = 0\n            xmax = 0.5\n            text = "a"\n'
                 '        intervals [2]:\n            xmin = 0.5\n            xmax = 0.5\n            text = "b"\n'
                 '        intervals [3]:\n            xmin = 0.5\n            xmax = 1\n            text = "c"\n')
    with pytest.raises(AlignmentError) as e:
        read_textgrid(p)
    assert "z.TextGrid" in str(e.value)


def test_missing_and_garbage(tmp_path):
    with pytest.raises(AlignmentError, match="not found"):
        read_textgrid(tmp_path / "none.TextGrid")
    g = tmp_path / "g.TextGrid"
    g.write_bytes(b"\x00\x01garbage")
    with pytest.raises(AlignmentError, match="g.TextGrid"):
        read_textgrid(g)


_HEAD = 'File type = "ooTextFile"\nObject class = "TextGrid"\n\n'


def _valid_text() -> str:
    return (_HEAD + 'xmin = 0\nxmax = 1\ntiers? <exists>\nsize = 1\nitem []:\n    item [1]:\n'
            '        class = "IntervalTier"\n        name = "phones"\n        xmin = 0\n        xmax = 1\n'
            '        intervals: size = 2\n        intervals [1]:\n            xmin = 0\n            xmax = 0.4\n'
            '            text = "a"\n        intervals [2]:\n            xmin = 0.4\n            xmax = 1\n'
            '            text = "t"\n')


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzz_mangled_textgrid(tmp_path, data):
    """Mangled TextGrids give a valid alignment or AlignmentError, never anything else."""
    text = _valid_text()
    ops = data.draw(st.lists(st.tuples(st.integers(0, len(text) - 1), st.integers(0, 20),
                                       st.text(max_size=8)), max_size=4))
    for pos, cut, ins in ops:
        text = text[:pos] + ins + text[pos + cut:]
    p = tmp_path / "fuzz.TextGrid"
    p.write_text(text, encoding="utf-8")
    try:
        al = read_textgrid(p)
    except InputError:
        return
    assert all(ph.end > ph.start for ph in al.phones)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(st.floats(0, 2, allow_nan=False), st.floats(0, 2, allow_nan=False),
                          st.text(st.characters(blacklist_categories=("Cs",)), max_size=4)), max_size=8))
def test_fuzz_written_intervals(tmp_path, ivs):
    """Whatever intervals we write, reading back gives ordered, positive-length phones or AlignmentError."""
    p = tmp_path / "w.TextGrid"
    write_textgrid(p, xmax=2.5, tiers=[("phones", [(min(a, b), max(a, b), lab) for a, b, lab in ivs])])
    try:
        al = read_textgrid(p)
    except InputError:
        return
    starts = [ph.start for ph in al.phones]
    assert starts == sorted(starts)
