"""EmoDB reader: xlabel parsing, label normalisation, time convention, the 73 takes."""

from __future__ import annotations

import math
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bayes_sfc.corpus.emodb import (
    EMOTIONS,
    classify_label,
    fit_syllables,
    label_time_convention,
    normalise_label,
    parse_emodb_name,
    parse_silb,
    parse_xlabel,
    phones_from_labels,
    read_emodb,
    syllable_intervals,
)
from bayes_sfc.corpus.inventory import get_inventory
from bayes_sfc.corpus.model import Phone
from bayes_sfc.errors import InputError, LabelFileError

DE = get_inventory("de-sampa")
HEADER = "signal x\ntype 0\nseparator ;\nnfields 1\n#\n"


def _write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(text.encode("latin-1"))
    return path


def _lines(rows) -> str:
    return HEADER + "".join(f"    {t:.6f}   -1 {lab}\n" for t, lab in rows)


# --------------------------------------------------------------------------- parse_xlabel

def test_parse_xlabel_fields(tmp_path):
    p = _write(tmp_path / "a.lablaut", HEADER + "    0.1   -1 _t\n    0.2  125 !t\t+asp\n"
               "    0.3   -1 \t+hoe\n    0.35   -1   -lar\n    0.4   -1 i +hoe    2\n\n    0.5   -1 .\n")
    assert parse_xlabel(p) == [(0.1, "_t", ""), (0.2, "!t", "+asp"), (0.3, "", "+hoe"), (0.35, "", "-lar"),
                               (0.4, "i", "+hoe\t2"), (0.5, ".", "")]


def test_parse_xlabel_latin1(tmp_path):
    p = tmp_path / "s.labsilb"
    p.write_bytes(HEADER.encode() + "    0.1   -1 für\t0.4\n    0.3   -1 .\n".encode("latin-1"))
    assert parse_xlabel(p)[0] == (0.1, "für", "0.4")


@pytest.mark.parametrize("content, problem", [
    ("\n".join(["nfields 1", "#", "  0.1 -1 a", "  0.2 -1 ."]).encode("utf-16"), "UTF-16"),
    (b"nfields 1\n#\n  0.1 -1 a\x00b\n", "NUL"),
    (b"nfields 1\n  0.1 -1 a\n  0.2 -1 .\n", "'#'"),
    (b"nfields 1\n#\n  0.1 -1 a\n  zero -1 b\n", "line 4"),
    (b"nfields 1\n#\n  0.1 -1 a\n  nan -1 b\n", "not a number"),
    (b"nfields 1\n#\n  0.3 -1 a\n  0.2 -1 b\n", "goes back"),
    (b"nfields 1\n#\n  0.1\n", "expected"),
    (b"nfields 1\n#\n  0.1 red a\n", "colour"),
    (b"nfields 1\n#\n  -0.1 -1 a\n", "negative"),
])
def test_parse_xlabel_bad_files(tmp_path, content, problem):
    p = tmp_path / "bad.lablaut"
    p.write_bytes(content)
    with pytest.raises(LabelFileError) as e:
        parse_xlabel(p)
    msg = str(e.value)
    assert str(p) in msg and problem in msg and "\n" not in msg


def test_parse_xlabel_missing(tmp_path):
    p = tmp_path / "nope.lablaut"
    with pytest.raises(LabelFileError, match="not found") as e:
        parse_xlabel(p)
    assert str(p) in str(e.value)


def test_parse_silb(tmp_path):
    p = tmp_path / "a.silb"
    p.write_bytes("0.080080\tder\n0.244195\tfür\n0.3    .\n".encode("latin-1"))
    assert parse_silb(p) == [(0.08008, "der"), (0.244195, "für"), (0.3, ".")]
    p.write_bytes(b"0.3\ta\n0.2\tb\n")
    with pytest.raises(LabelFileError, match="goes back"):
        parse_silb(p)


# --------------------------------------------------------------------------- property-based

@pytest.fixture(scope="module")
def scratch():
    with tempfile.TemporaryDirectory() as d:
        yield Path(d) / "x.lablaut"


def _check_result(p: Path) -> None:
    try:
        rows = parse_xlabel(p)
    except LabelFileError as e:
        assert str(p) in str(e) and "\n" not in str(e)
        return
    times = [t for t, _, _ in rows]
    assert all(math.isfinite(t) and t >= 0 for t in times)
    assert times == sorted(times)
    assert all(isinstance(lab, str) and isinstance(rest, str) for _, lab, rest in rows)
    try:
        phones = phones_from_labels(rows, path=p, strict=False)
    except LabelFileError:
        return
    assert all(ph.end > ph.start for ph in phones)


VALID = _lines([(0.08, "_t"), (0.119, "!t\t+asp"), (0.144, "E6"), (0.2, "\t+hoe"), (0.244, "l"),
                (0.3, "(gef"), (0.4, "tasp"), (0.5, "a\t\t2"), (0.6, ".")])
label_line = st.tuples(st.one_of(st.floats(min_value=-1, max_value=10), st.floats()),
                       st.sampled_from(["-1", "125", "x"]),
                       st.sampled_from(["_t", "!t", "tasp", "a", "", "\t+hoe", "(", ".", "hoe", "ss", "zz", "!"]))


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=st.text(max_size=300))
def test_parse_xlabel_random_text(scratch, text):
    scratch.write_bytes(text.encode("utf-8", "surrogatepass"))
    _check_result(scratch)


@settings(max_examples=100, deadline=None)
@given(data=st.binary(max_size=300), header=st.booleans())
def test_parse_xlabel_random_bytes(scratch, data, header):
    scratch.write_bytes((b"nfields 1\n#\n" if header else b"") + data)
    _check_result(scratch)


@settings(max_examples=100, deadline=None)
@given(data=st.data())
def test_parse_xlabel_mangled(scratch, data):
    raw = bytearray(VALID.encode("latin-1"))
    for _ in range(data.draw(st.integers(1, 6))):
        i = data.draw(st.integers(0, len(raw) - 1))
        op = data.draw(st.sampled_from(["del", "ins", "sub"]))
        b = data.draw(st.integers(0, 255))
        if op == "del":
            del raw[i]
        elif op == "ins":
            raw.insert(i, b)
        else:
            raw[i] = b
    scratch.write_bytes(bytes(raw))
    _check_result(scratch)


@settings(max_examples=100, deadline=None)
@given(rows=st.lists(label_line, max_size=12))
def test_parse_xlabel_random_lines(scratch, rows):
    scratch.write_bytes((HEADER + "".join(f"  {t} {c} {lab}\n" for t, c, lab in rows)).encode("latin-1"))
    _check_result(scratch)


# --------------------------------------------------------------------------- labels

@pytest.mark.parametrize("raw, kind, phone", [
    ("_t", "closure", "t"), ("t", "closure", "t"), ("!t", "release", "t"), ("!", "release", None),
    ("tasp", "aspiration", "t"), ("kasp", "aspiration", "k"), ("ss", "phone", "s"), ("I+nas", "phone", "I"),
    ("(", "pause", ""), ("(gef", "pause", ""), ("[+eng", "event", None), ("hoe", "event", None),
    ("+sth", "event", None), ("-lar,+nas", "event", None), ("", "event", None), (".", "end", None),
    ("4", "phone", "4"), ("H", "phone", "H"), ("9", "phone", "9"), ("@6", "phone", "@6"), ("X ", "phone", "X"),
    ("aO", "phone", "aO"), ("qq", "unknown", "qq"),
])
def test_classify_label(raw, kind, phone):
    assert classify_label(raw) == (kind, phone)
    assert normalise_label(raw) == phone


def test_phones_merge_subphones():
    rows = [(0.1, "_d", ""), (0.15, "!d", ""), (0.18, "a:", "2"), (0.3, "", "+lar"), (0.32, "s", ""),
            (0.4, "(", ""), (0.45, "(gef", ""), (0.5, "t", ""), (0.55, "!t", ""), (0.57, "tasp", ""),
            (0.6, "U", ""), (0.6, "hoe", ""), (0.75, "n", ""), (0.9, ".", "")]
    phones = phones_from_labels(rows, duration=1.0)
    assert phones == [Phone("", 0, 0.1), Phone("d", 0.1, 0.18), Phone("a:", 0.18, 0.32), Phone("s", 0.32, 0.4),
                      Phone("", 0.4, 0.5), Phone("t", 0.5, 0.6), Phone("U", 0.6, 0.75), Phone("n", 0.75, 0.9),
                      Phone("", 0.9, 1.0)]


def test_phones_release_without_closure_and_errors():
    phones = phones_from_labels([(0.1, "(", ""), (0.2, "!k", ""), (0.25, "kasp", ""), (0.3, "a", ""),
                                 (0.4, ".", "")])
    assert [p.label for p in phones] == ["", "k", "a"]
    assert phones[1] == Phone("k", 0.2, 0.3)
    with pytest.raises(LabelFileError, match="'.'"):
        phones_from_labels([(0.1, "a", "")], path="x.lablaut")
    with pytest.raises(LabelFileError, match="qq"):
        phones_from_labels([(0.1, "qq", ""), (0.2, ".", "")], path="x.lablaut")
    assert phones_from_labels([(0.1, "qq", ""), (0.2, ".", "")], strict=False) == [Phone("", 0, 0.2)]


def test_fit_syllables_joins_vowelless():
    ph = [Phone(x, i * 0.1, i * 0.1 + 0.1) for i, x in enumerate(["k", "9", "n", "t", "I", "C", "s"])]
    iv = [(0.0, 0.3, "könn"), (0.3, 0.4, "te"), (0.4, 0.6, "ich"), (0.6, 0.7, "es")]
    assert fit_syllables(ph, iv) == [(0.0, 0.4, "könnte"), (0.4, 0.7, "iches")]
    assert fit_syllables(ph, [(0.0, 0.1, "k"), (0.1, 0.7, "rest")]) == [(0.0, 0.7, "krest")]


def test_syllable_intervals_skip_pauses():
    rows = [(0.1, "das"), (0.4, "("), (0.5, "tun"), (0.9, ".")]
    assert syllable_intervals(rows) == [(0.1, 0.4, "das"), (0.5, 0.9, "tun")]
    with pytest.raises(LabelFileError):
        syllable_intervals(rows[:-1], path="x.silb")


def test_parse_emodb_name():
    assert parse_emodb_name("09b10Wa") == {"actor": "09", "sentence": "b10", "style": "anger", "take": "a"}
    assert set(EMOTIONS.values()) == {"anger", "boredom", "disgust", "fear", "joy", "sadness", "neutral"}
    with pytest.raises(InputError):
        parse_emodb_name("03a01Qa")


# --------------------------------------------------------------------------- a made-up EmoDB folder

def _mini_emodb(root: Path, *, labsilb: bool = True, lablaut: bool = True) -> Path:
    (root / "wav").mkdir(parents=True)
    sr = 16000
    t = np.arange(sr) / sr
    y = 0.3 * np.sin(2 * np.pi * 150 * t) * ((t > 0.1) & (t < 0.9))
    sf.write(root / "wav" / "03a01Na.wav", y, sr)
    if lablaut:
        _write(root / "lablaut" / "03a01Naxx.lablaut", _lines(
            [(0.1, "_d"), (0.15, "!d"), (0.18, "a:"), (0.3, "s"), (0.4, "("), (0.5, "t"), (0.55, "!t"),
             (0.57, "tasp"), (0.6, "U\t+lar"), (0.7, "\t-lar"), (0.75, "n"), (0.9, ".")]))
    if labsilb:
        _write(root / "labsilb" / "03a01Na.labsilb",
               _lines([(0.1, "das\t0.4"), (0.4, "("), (0.5, "tun\t1.0"), (0.9, ".")]))
    else:
        _write(root / "silb" / "03a01Na.silb", "0.1\tdas\n0.4\t(\n0.5\ttun\n0.9\t.\n")
    return root


@pytest.mark.parametrize("labsilb", [True, False])
def test_read_mini_emodb(tmp_path, labsilb):
    c = read_emodb(_mini_emodb(tmp_path / "emo", labsilb=labsilb))
    assert c.name == "emodb" and c.neutral_style == "neutral" and len(c) == 1
    u = c[0]
    assert (u.id, u.actor, u.style, u.sentence, u.take) == ("03a01Na", "03", "neutral", "a01", "a")
    assert [s.label for s in u.syllables] == ["das", "tun"]
    assert [p.label for p in u.syllables[1].phones] == ["t", "U", "n"]
    assert u.syllables[0].pause_after == pytest.approx(0.1)
    assert u.words == () and u.inventory == "de-sampa"
    assert u.textgrid.name == "03a01Naxx.lablaut"
    assert u.extra["label_files"][0].name == ("03a01Na.labsilb" if labsilb else "03a01Na.silb")
    assert u.phones[0] == Phone("", 0.0, 0.1) and u.phones[-1].end == pytest.approx(1.0)


def test_missing_label_files_name_the_wav(tmp_path):
    root = _mini_emodb(tmp_path / "a", lablaut=False)
    with pytest.raises(LabelFileError, match="lablaut") as e:
        read_emodb(root)
    assert "03a01Na.wav" in str(e.value)
    root = _mini_emodb(tmp_path / "b")
    (root / "labsilb" / "03a01Na.labsilb").unlink()
    with pytest.raises(LabelFileError, match="syllable") as e:
        read_emodb(root)
    assert "03a01Na.wav" in str(e.value)


def test_bad_label_file_in_corpus(tmp_path):
    root = _mini_emodb(tmp_path / "a")
    lab = root / "lablaut" / "03a01Naxx.lablaut"
    lab.write_bytes(lab.read_text(encoding="latin-1").encode("utf-16"))
    with pytest.raises(LabelFileError, match="UTF-16") as e:
        read_emodb(root)
    assert str(lab) in str(e.value)


def test_bad_folders(tmp_path):
    with pytest.raises(InputError, match="not found"):
        read_emodb(tmp_path / "nothing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no wav"):
        read_emodb(tmp_path / "empty")


def test_time_convention_on_made_up_data(tmp_path):
    tc = label_time_convention(_mini_emodb(tmp_path / "emo"))
    assert tc.convention == "start" and tc.n_files == 1


# --------------------------------------------------------------------------- the real EmoDB subset

@pytest.fixture(scope="module")
def emodb(emodb_dir):
    return read_emodb(emodb_dir)


@pytest.mark.shared_data
def test_label_time_convention(emodb_dir):
    tc = label_time_convention(emodb_dir)
    assert tc.convention == "start", str(tc)
    assert tc.n_files == 73
    assert tc.lead_db > 10 and tc.tail_db > 10
    assert tc.vowel_contrast_start_db > tc.vowel_contrast_end_db + 5


@pytest.mark.shared_data
def test_every_take_loads(emodb, emodb_dir):
    assert len(emodb) == len(list((emodb_dir / "wav").glob("*.wav"))) == 73
    assert emodb.actors == ("03", "09")
    assert emodb.styles == ("neutral", "anger", "boredom", "disgust", "fear", "joy", "sadness")
    assert Counter(u.style for u in emodb)["neutral"] == 16
    assert len(emodb.pairs()) == 53  # 09a02: 4 takes, no neutral one
    for u in emodb:
        assert u.n_syllables > 0 and u.words == ()
        assert all(DE.knows(p.label) for p in u.phones if not p.is_pause)
        assert all(a.end == b.start for a, b in zip(u.phones, u.phones[1:])), u.id
        assert u.phones[0].start == 0.0
        assert abs(u.phones[-1].end - sf.info(str(u.audio)).duration) < 1e-6
        in_syl = {(p.start, p.label) for s in u.syllables for p in s.phones}
        assert all((p.start, p.label) in in_syl for p in u.phones if not p.is_pause), u.id
    assert sum(u.n_syllables for u in emodb) == 989
    assert sum(1 for u in emodb for p in u.phones if not p.is_pause) == 2265


@pytest.mark.shared_data
def test_every_label_is_covered(emodb_dir):
    kinds = Counter()
    for wav in sorted((emodb_dir / "wav").glob("*.wav")):
        for _, lab, _ in parse_xlabel(emodb_dir / "lablaut" / f"{wav.stem}xx.lablaut"):
            kind, phone = classify_label(lab)
            kinds[kind] += 1
            assert kind != "unknown", lab
            assert phone is None or phone == "" or DE.knows(phone), lab
    assert kinds["end"] == 73 and kinds["pause"] == 8


@pytest.mark.shared_data
def test_exact_facts(emodb, emodb_dir):
    rows = parse_xlabel(emodb_dir / "labsilb" / "03a01Fa.labsilb")
    assert rows[0] == (0.080080, "der", "0.4")
    assert syllable_intervals([(t, lab) for t, lab, _ in rows])[0] == (0.080080, 0.244195, "der")
    assert parse_xlabel(emodb_dir / "lablaut" / "03a01Faxx.lablaut")[:2] == [(0.080109, "_t", ""),
                                                                               (0.119160, "!t", "+asp")]
    u = next(x for x in emodb if x.id == "03a01Fa")
    assert (u.actor, u.style, u.sentence, u.take) == ("03", "joy", "a01", "a")
    assert [s.label for s in u.syllables] == ["der", "la", "pen", "liegt", "auf", "dem", "eis", "schrank"]
    first = u.syllables[0]
    assert first.phones == (Phone("t", 0.080109, 0.144370), Phone("E6", 0.144370, 0.244223))
    assert first.nucleus_phone.label == "E6"
    assert u.syllables[-1].phones[-1] == Phone("k", 1.724730, 1.841390)  # k + !k + kasp
    assert u.extra["label_files"] == [emodb_dir / "labsilb" / "03a01Fa.labsilb"]
    silb_only = {x.id for x in emodb if x.extra["label_files"][0].suffix == ".silb"}
    assert silb_only == {"03b01Td", "03b02Tb", "03b10Ec", "09a02Eb", "09b02Tb", "09b03Fd"}


@pytest.mark.shared_data
def test_progress_bar(emodb_dir):
    assert len(read_emodb(emodb_dir, progress=True)) == 73
