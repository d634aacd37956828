"""Alignments read from MFA's svglite alignment plots."""

from __future__ import annotations


import numpy as np
import pytest
import soundfile as sf

from bayes_sfc.corpus.audio import audio_duration
from bayes_sfc.corpus.mfa_svg import read_alignment_svg, svg_corpus
from bayes_sfc.errors import AlignmentError

TEXT = "the red fox has read many books but um there 's always more to read".split()
PX_PER_S = 200.0
X0 = 10.0


def _rect(x0, x1, y, h=50.0):
    return (f"<rect x='{X0 + x0 * PX_PER_S:.2f}' y='{y:.2f}' width='{(x1 - x0) * PX_PER_S:.2f}' height='{h:.2f}' "
            "style='stroke-width: 2.13; stroke: #FFC300; stroke-linecap: square;' />")


def _text(x, y, s):
    return f"<text x='{X0 + x * PX_PER_S:.2f}' y='{y:.2f}' text-anchor='middle'>{s}</text>"


def _svg(words, phones, *, ticks=(0, 1, 2), duration=2.0, extra=""):
    """A small svglite-like plot: word row at y=100, phone row at y=150, axis at y=220."""
    els = []
    for row_y, tier in ((100.0, words), (150.0, phones)):
        for a, b, lab in tier:
            els += [_rect(a, b, row_y), _text((a + b) / 2, row_y + 30, lab)]
    els += [_text(t, 220.0, str(t)) for t in ticks]
    els += [f"<line x1='{X0 + duration * PX_PER_S:.2f}' y1='200.00' x2='{X0:.2f}' y2='200.00' />",
            f"<line x1='{X0:.2f}' y1='100.00' x2='{X0 + duration * PX_PER_S:.2f}' y2='100.00' />"]
    return ("<?xml version='1.0' encoding='UTF-8' ?>\n<svg xmlns='http://www.w3.org/2000/svg' class='svglite'>"
            + "\n".join(els) + extra + "</svg>\n")


WORDS = [(0.2, 0.5, "the"), (0.5, 1.0, "red"), (1.2, 1.6, "fox")]
PHONES = [(0.2, 0.35, "ð"), (0.35, 0.5, "ə"), (0.5, 0.6, "ɹ"), (0.6, 0.8, "ɛ"), (0.8, 1.0, "d"),
          (1.2, 1.3, "f"), (1.3, 1.5, "ɑː"), (1.5, 1.6, "k")]


def test_made_up_plot(tmp_path):
    p = tmp_path / "a.svg"
    p.write_text(_svg(WORDS, PHONES), encoding="utf-8")
    al = read_alignment_svg(p)
    assert al.tier_names == ("words", "phones") and al.syllables is None
    assert al.xmin == 0.0 and al.xmax == pytest.approx(2.0, abs=1e-6)
    assert [w.label for w in al.words] == ["the", "red", "fox"]
    assert al.words[2].start == pytest.approx(1.2, abs=1e-4)
    labels = [p.label for p in al.phones]
    assert labels == ["", "ð", "ə", "ɹ", "ɛ", "d", "", "f", "ɑː", "k", ""]
    gap = al.phones[6]
    assert (gap.start, gap.end) == pytest.approx((1.0, 1.2), abs=1e-4)
    assert all(a.end == b.start for a, b in zip(al.phones, al.phones[1:]))


def test_made_up_corpus_style_take(tmp_path):
    # numeric word labels are not mistaken for axis ticks
    p = tmp_path / "a.svg"
    p.write_text(_svg([(0.2, 1.0, "7")], [(0.2, 0.5, "s"), (0.5, 1.0, "ɛ")]), encoding="utf-8")
    al = read_alignment_svg(p)
    assert [w.label for w in al.words] == ["7"] and al.xmax == pytest.approx(2.0, abs=1e-6)


@pytest.mark.parametrize("content, problem", [
    ("<svg xmlns='http://www.w3.org/2000/svg'><rect x='1'", "XML"),
    ("<html><body/></html>", "not <svg>"),
    (_svg([], []), "no alignment tiers"),
    (_svg(WORDS, []), "2 rows"),
    (_svg(WORDS, PHONES, ticks=(1,)), "time axis"),
    (_svg(WORDS, PHONES, extra=_text(0.5, 220.0, "7")), "linear"),
    (_svg(WORDS, [(0.2, 0.5, "ð"), (0.4, 0.6, "ə")]), "overlap"),
    ("\x00\x01 binary", "not a readable SVG"),
])
def test_bad_svg(tmp_path, content, problem):
    p = tmp_path / "bad.svg"
    p.write_text(content, encoding="utf-8")
    with pytest.raises(AlignmentError) as e:
        read_alignment_svg(p)
    msg = str(e.value)
    assert str(p) in msg and problem in msg and "\n" not in msg


def test_missing_svg(tmp_path):
    with pytest.raises(AlignmentError, match="not found"):
        read_alignment_svg(tmp_path / "none.svg")


def test_made_up_fixture_folder(tmp_path):
    for stem in ("english_fast", "english_slow"):
        (tmp_path / f"{stem}.svg").write_text(_svg(WORDS, PHONES), encoding="utf-8")
        sf.write(tmp_path / f"{stem}.wav", np.zeros(32000), 16000)
    c = svg_corpus(tmp_path)
    assert [u.id for u in c] == ["english_fast", "english_slow"]
    assert [s.text for s in c[0].syllables] == ["ðə", "ɹɛd", "fɑːk"]


# --------------------------------------------------------------------------- the real plots

@pytest.fixture(scope="module")
def pairs_dir(fixtures_dir):
    d = fixtures_dir / "mfa_rate_pairs"
    if not d.is_dir():
        pytest.skip(f"real data not available: {d} is absent")
    return d


@pytest.mark.shared_data
@pytest.mark.parametrize("stem", ["english_fast", "english_slow"])
def test_real_plot_matches_audio(pairs_dir, stem):
    al = read_alignment_svg(pairs_dir / f"{stem}.svg")
    dur = audio_duration(pairs_dir / f"{stem}.wav")
    assert al.xmin == 0.0 and al.xmax == pytest.approx(dur, abs=0.005)
    assert al.phones[0].start == 0.0 and al.phones[-1].end == pytest.approx(dur, abs=0.005)
    assert all(a.end == b.start and a.end > a.start for a, b in zip(al.phones, al.phones[1:]))
    words = [w.label for w in al.words]
    want = TEXT if stem == "english_fast" else [w for w in TEXT if w != "um"]
    assert words == want
    for w in al.words:  # every word is covered by the phones inside it, pauses excepted
        inside = [p for p in al.phones if p.start >= w.start - 1e-6 and p.end <= w.end + 1e-6]
        assert inside and not any(p.is_pause for p in inside)


@pytest.mark.shared_data
def test_real_corpus(pairs_dir):
    c = svg_corpus(pairs_dir)
    fast, slow = c
    assert (fast.id, fast.actor, fast.sentence, fast.style, fast.take) == ("english_fast", "mfa_en", "red_fox",
                                                                         "fast", "1")
    assert (slow.id, slow.style, slow.inventory) == ("english_slow", "slow", "en-ipa")
    assert fast.phones[1].label == "ð" and fast.phones[1].start == pytest.approx(0.16, abs=0.002)
    # the fast take has the filled pause "um" (one syllable, ɐm) that the slow one lacks
    um = [w.label for w in fast.words].index("um")
    assert [s.text for s in fast.syllables if s.word == um] == ["ɐm"]
    assert (fast.n_syllables, slow.n_syllables) == (16, 15)
    assert len(c.pairs()) == 1


@pytest.mark.shared_data
def test_real_japanese_plots_have_no_tiers(pairs_dir):
    with pytest.raises(AlignmentError, match="no alignment tiers"):
        read_alignment_svg(pairs_dir / "japanese_fast.svg")
    with pytest.raises(AlignmentError):
        svg_corpus(pairs_dir, languages=("japanese",))


@pytest.mark.shared_data
def test_truncated_real_plot(pairs_dir, tmp_path):
    p = tmp_path / "cut.svg"
    p.write_bytes((pairs_dir / "english_fast.svg").read_bytes()[:700_000])
    with pytest.raises(AlignmentError, match="XML") as e:
        read_alignment_svg(p)
    assert str(p) in str(e.value)
