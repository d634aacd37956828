"""Hypothesis-driven CLI fuzz (issue 13): random option values and mangled files for each command.

For every generated call: exit status 0 or 2, never a traceback (any exception
but ``SystemExit`` fails the test), the last stderr line is ``bayes-sfc...`` and
names a file or an option, and nothing is left in the output's parent folder
that was not there.  The inputs are chosen to fail fast (mangled models, feature
sets, audio, TextGrids, motion files, corpus specs; out-of-range numbers), so no
model is fitted and no corpus generated.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bayes_sfc.cli.main import main

#: examples per command (6 commands): the number of generated cases is 6 × this
EXAMPLES = 30
COMMANDS = ("extract", "fit", "convert", "evaluate", "render", "report")
CASES: dict[str, int] = {}


@pytest.fixture(scope="module")
def mangled(tmp_path_factory):
    """Small broken inputs of every kind, made once."""
    d = tmp_path_factory.mktemp("mangled")
    f = {}
    # models
    (d / "model_garbage").mkdir()
    (d / "model_garbage" / "model.json").write_bytes(b"\x00\xffnot json")
    (d / "model_foreign").mkdir()
    (d / "model_foreign" / "model.json").write_text(json.dumps({"kind": "something.else", "schema_version": 1}))
    (d / "model_empty").mkdir()
    (d / "model_nochecksum").mkdir()
    from bayes_sfc import SCHEMA_VERSION

    (d / "model_nochecksum" / "model.json").write_text(json.dumps({"kind": "bayes_sfc.model",
                                                                   "schema_version": SCHEMA_VERSION}))
    f["model"] = [d / n for n in ("model_garbage", "model_foreign", "model_empty", "model_nochecksum")] + \
        [d / "no_model", d / "file.txt"]
    (d / "file.txt").write_text("just text\n")
    # feature sets
    (d / "feat_garbage").mkdir()
    (d / "feat_garbage" / "features.json").write_text("{")
    (d / "feat_garbage" / "arrays.npz").write_bytes(b"PK\x03\x04broken")
    (d / "feat_half").mkdir()
    (d / "feat_half" / "features.json").write_text("{}")
    f["features"] = [d / "feat_garbage", d / "feat_half", d / "no_features", d / "file.txt"]
    # audio, TextGrids, motion
    (d / "bad.wav").write_bytes(b"RIFF\x24\x00\x00\x00WAVEfmt " + bytes(range(40)))
    (d / "empty.wav").write_bytes(b"")
    (d / "bad.TextGrid").write_bytes(b'File type = "ooTextFile"\nObject class = "TextGrid"\n\x00\x01garbage')
    (d / "bad.csv").write_text("time,jawOpen\n0,abc\n0.1,\n")
    (d / "nochannel.csv").write_text("time,nothing_known\n0,1\n0.04,2\n")
    f["wav"] = [d / "bad.wav", d / "empty.wav", d / "missing.wav", d / "file.txt"]
    f["textgrid"] = [d / "bad.TextGrid", d / "missing.TextGrid", d / "file.txt"]
    f["motion"] = [d / "bad.csv", d / "nochannel.csv", d / "missing.csv", d / "file.txt"]
    # corpora that fail fast
    (d / "corpus_bad").mkdir()
    (d / "corpus_bad" / "manifest.csv").write_text("audio,textgrid,actor,style,sentence\n../bad.wav,"
                                                   "../bad.TextGrid,a,neutral,s1\n")
    (d / "corpus_nomanifest").mkdir()
    f["corpus"] = [str(d / "corpus_bad"), str(d / "corpus_nomanifest"), str(d / "no_corpus"), "emodb:" + str(d / "x"),
                   "mfa-svg:" + str(d / "x"), "synthetic:abc", "synthetic:-3", "synthetic:99999999999999999999"]
    f["_dir"] = d
    return f


NUMBERS = st.one_of(st.integers(-10 ** 20, 10 ** 20).map(str), st.sampled_from(
    ["0", "-1", "1", "2", "nan", "inf", "-inf", "1e400", "", "abc", "0x10", "1.5", "4294967296", " 3 "]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr))
NUMERIC = {"extract": [], "fit": ["--steps", "--draws", "--warmup", "--nuts-samples", "--samples", "--hidden", "--seed"],
           "convert": ["--samples", "--seed"], "evaluate": ["--samples", "--draws", "--max-inputs", "--seed"],
           "render": ["--fps", "--width", "--head-gain"], "report": ["--seed"]}
TEXT = st.text(alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=12)


@st.composite
def calls(draw, cmd: str, f: dict):
    """(argv, output path or None) of one hostile call of ``cmd``."""
    pick = lambda key: str(draw(st.sampled_from(f[key])))  # noqa: E731
    out_kind = draw(st.sampled_from(["new", "new", "empty", "below-file", "existing", "dot"]))
    argv = [cmd]
    if cmd == "extract":
        argv += [pick("corpus")]
        if draw(st.booleans()):
            argv += ["--inventory", draw(st.sampled_from(["auto", "fr-ipa", "klingon", ""]))]
        if draw(st.booleans()):
            argv += ["--phone-means", draw(st.sampled_from(["all", "neutral", "some"]))]
    elif cmd == "fit":
        argv += [pick("features")]
        if draw(st.booleans()):
            argv += ["--hold-out", draw(TEXT)]
        if draw(st.booleans()):
            argv += ["--method", draw(st.sampled_from(["svi", "nuts", "mcmc"]))]
    elif cmd == "convert":
        argv += ["--model", pick("model"), "--wav", pick("wav"), "--textgrid", pick("textgrid"),
                 "--attitude", draw(TEXT)]
        if draw(st.booleans()):
            argv += ["--motion", pick("motion")]
        if draw(st.booleans()):
            argv += ["--actor", draw(TEXT)]
    elif cmd == "evaluate":
        argv += ["--model", pick("model"), "--corpus", pick("corpus")]
    elif cmd == "render":
        argv += [pick("motion") for _ in range(draw(st.integers(0, 2)))]
        if draw(st.booleans()):
            argv += ["--variants", draw(st.sampled_from([str(f["_dir"]), str(f["_dir"] / "none"), ""]))]
        if draw(st.booleans()):
            argv += ["--audio", pick("wav")]
        if draw(st.booleans()):
            argv += ["--titles", draw(TEXT)]
    elif cmd == "report":
        argv += [draw(st.sampled_from(["features", "generators", "conversion", "visual", "evaluation", "bogus"]))]
        # a report that could start its (long) work always gets one bad input
        argv += ["--shared-data", str(f["_dir"] / draw(st.sampled_from(["none", "file.txt", "nope/x"])))]
    for flag in draw(st.lists(st.sampled_from(NUMERIC[cmd]), unique=True, max_size=3)) if NUMERIC[cmd] else []:
        argv += [f"{flag}={draw(NUMBERS)}"]
    if draw(st.booleans()):
        argv += ["--force"]
    argv += ["--quiet"]
    return argv, out_kind


def _out_path(kind: str, work: Path, cmd: str) -> str:
    name = "o.gif" if cmd == "render" else "out"
    return {"new": str(work / name), "empty": "", "below-file": str(work / "FILE" / name),
            "existing": str(work / "EXISTING"), "dot": str(work / ".")}[kind]


@pytest.mark.parametrize("cmd", COMMANDS)
def test_fuzz_cli(cmd, mangled, capsys, monkeypatch):
    @settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(call=calls(cmd, mangled))
    def one(call):
        argv, out_kind = call
        with tempfile.TemporaryDirectory(prefix="fuzz_") as w:
            work = Path(w)
            (work / "FILE").write_text("a file")
            (work / "EXISTING").mkdir()
            (work / "EXISTING" / "keep.txt").write_text("keep")
            monkeypatch.chdir(work)
            before = {p.name for p in work.iterdir()}
            out = _out_path(out_kind, work, cmd)
            full = [*argv[:-1], "--out", out, argv[-1]]
            try:
                rc = main(full)
            except SystemExit as e:
                rc = e.code
            err = capsys.readouterr().err.strip().splitlines()
            CASES[cmd] = CASES.get(cmd, 0) + 1
            assert rc in (0, 2), (full, err)
            assert not any("Traceback" in ln for ln in err), (full, err)
            if rc == 2:
                last = err[-1] if err else ""
                assert last.startswith("bayes-sfc"), (full, err)
                tokens = [a for a in full if a and ("/" in a or "." in a or ":" in a)] + [str(mangled["_dir"])]
                assert "--" in last or "argument" in last or any(t in last for t in tokens) or \
                    str(work) in last, (full, last)
            assert {p.name for p in work.iterdir()} == before, (full, err)
            assert (work / "EXISTING" / "keep.txt").is_file() or "--force" in full
            monkeypatch.undo()

    one()
    assert CASES[cmd] >= EXAMPLES


def test_fuzz_case_count():
    """The number of generated cases (reported in the issue's closing note)."""
    if len(CASES) < len(COMMANDS):
        pytest.skip("run with the fuzz tests above")
    print(f"fuzz: {sum(CASES.values())} generated cases ({CASES})")
    assert sum(CASES.values()) >= EXAMPLES * len(COMMANDS)
