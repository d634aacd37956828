"""Hostile but realistic use of the CLI (issue 13): each defect found becomes a test here.

Every failure must be one last line naming the file or the option, exit status 2,
and nothing left beside the output.  Read-only folders and full disks are
simulated (the tests may run as root, for whom ``chmod`` does not bite): the
writing call is patched to raise ``OSError(EROFS / ENOSPC)`` or libsndfile's error.
Tests that need a conversion model are in ``test_convert.py`` (its session fixture).
"""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from bayes_sfc.cli.main import main
from bayes_sfc.errors import InputError, OutputError
from bayes_sfc.reports import Report

from conftest import ROOT, TOY_SR, toy_signal
from simulated import simulated_featureset
from test_bad_input import _corpus_dir


def _cli(argv, capsys):
    """(exit status, stderr lines) of one in-process CLI call (argparse errors included)."""
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as e:
        rc = e.code
    return rc, capsys.readouterr().err.strip().splitlines()


def _listing(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()} if folder.is_dir() else set()


def _one_line(rc, err, *needles):
    assert rc == 2, err
    assert err and err[-1].startswith("bayes-sfc"), err
    for n in needles:
        assert n in err[-1], err[-1]


# --- a tiny model, fitted twice in two processes (also the byte-identity check of defect 19) ---------

FIT_SCRIPT = textwrap.dedent("""
    import sys, warnings
    from bayes_sfc.features.featureset import load_features
    from bayes_sfc.inference.fit import DiagnosticsWarning, fit_model
    from bayes_sfc.models.store import save_model
    warnings.simplefilter("ignore", DiagnosticsWarning)
    fs = load_features(sys.argv[1])
    m = fit_model(fs, seed=3, steps=60, num_draws=10, baseline_steps=20, gv_warmup=20, gv_samples=20)
    save_model(m, sys.argv[2])
""")


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    """Feature set and two model folders fitted with the same seed in two processes
    (different ``PYTHONHASHSEED``, so that set-order float noise would show)."""
    from bayes_sfc.features.featureset import save_features

    root = tmp_path_factory.mktemp("hostile")
    feats = save_features(simulated_featureset(lengths=(3, 4, 5)), root / "features")
    models = []
    for k, hashseed in enumerate(("1", "2")):
        out = root / f"model{k}"
        env = {**os.environ, "PYTHONHASHSEED": hashseed, "PYTHONPATH": str(ROOT)}
        r = subprocess.run([sys.executable, "-c", FIT_SCRIPT, str(feats), str(out)], capture_output=True,
                           text=True, env=env)
        assert r.returncode == 0, r.stderr[-2000:]
        models.append(out)
    return {"features": feats, "models": models}


def test_19_fit_twice_same_seed_same_bytes(fitted):
    a, b = fitted["models"]
    names = sorted(p.name for p in a.iterdir())
    assert names == sorted(p.name for p in b.iterdir())
    assert {"model.json", "generators.npz", "diagnostics.nc"} <= set(names)
    for n in names:
        assert (a / n).read_bytes() == (b / n).read_bytes(), f"{n} differs between two fits with the same seed"


def test_19_elbo_sum_order_is_sorted():
    from bayes_sfc.inference.elbo import SortedTraceELBO

    assert SortedTraceELBO().sum_sites is False       # per-site terms, added by us in sorted order


# --- 1. audio too short for Praat's pitch analysis ----------------------------------------------------

def _short_take(tmp_path):
    wav, tg = tmp_path / "short.wav", tmp_path / "short.TextGrid"
    t = np.arange(int(0.05 * TOY_SR)) / TOY_SR
    sf.write(wav, 0.3 * np.sin(2 * np.pi * 150 * t), TOY_SR)
    from bayes_sfc.corpus.textgrid import write_textgrid

    write_textgrid(tg, xmax=0.05, tiers=[("phones", [(0.0, 0.015, "p"), (0.015, 0.05, "a")])])
    return wav, tg


def test_1_measure_pitch_too_short_is_audio_error():
    from bayes_sfc.errors import AudioError
    from bayes_sfc.features.acoustic import measure_pitch
    from bayes_sfc.synthesis.psola import sound

    with pytest.raises(AudioError, match="too short for pitch analysis: 50 ms, at least 60 ms"):
        measure_pitch(sound(np.zeros(int(0.05 * TOY_SR)), TOY_SR), floor=50.0, ceiling=600.0, path="x.wav")


def test_1_convert_50ms_wav(fitted, tmp_path, capsys):
    wav, tg = _short_take(tmp_path)
    out = tmp_path / "out"
    rc, err = _cli(["convert", "--model", fitted["models"][0], "--wav", wav, "--textgrid", tg, "--attitude", "happy",
                    "--out", out, "--quiet"], capsys)
    _one_line(rc, err, "short.wav", "too short")
    assert _listing(tmp_path) == {"short.wav", "short.TextGrid"}


def test_1_extract_50ms_wav(tmp_path, capsys):
    y = toy_signal()[: int(0.05 * TOY_SR)]
    phones = [("p", 0.0, 0.015, None, 0.01), ("a", 0.015, 0.05, 150.0, 0.3)]
    d = _corpus_dir(tmp_path, phones=phones, samples=y)
    rc, err = _cli(["extract", d, "--out", tmp_path / "f", "--quiet"], capsys)
    _one_line(rc, err, "t1.wav", "too short")
    assert not (tmp_path / "f").exists()


# --- 2. seed range ------------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", ["9223372036854775808", "-1", "4294967296", "1.5"])
@pytest.mark.parametrize("cmd", ["convert", "fit", "evaluate", "demo", "report"])
def test_2_seed_out_of_range(cmd, seed, tmp_path, capsys):
    argv = {"convert": ["convert", "--model", "m", "--wav", "w", "--textgrid", "t", "--attitude", "a"],
            "fit": ["fit", "feats"], "evaluate": ["evaluate", "--model", "m", "--corpus", "c"],
            "demo": ["demo"], "report": ["report", "features"]}[cmd]
    rc, err = _cli(argv + ["--out", tmp_path / "o", f"--seed={seed}"], capsys)
    _one_line(rc, err, "argument --seed", "0 to 4294967295")
    assert _listing(tmp_path) == set()


def test_2_seed_range_in_the_api(fitted, tmp_path):
    from bayes_sfc.inference.fit import fit_model
    from bayes_sfc.seeds import SEED_MAX, check_seed
    from bayes_sfc.synthesis.convert import convert

    assert check_seed(SEED_MAX) == SEED_MAX and check_seed(np.uint32(7)) == 7
    for bad in (2 ** 63, -1, 1.0, True, "3"):
        with pytest.raises(InputError, match="seed must be an integer from 0 to 4294967295"):
            check_seed(bad)
    with pytest.raises(InputError, match="--seed"):
        fit_model(simulated_featureset(lengths=(3,)), seed=2 ** 63)
    with pytest.raises(InputError, match="--seed"):
        convert(fitted["models"][0], wav="w", textgrid="t", style="happy", out=tmp_path / "o", seed=2 ** 63)
    with pytest.raises(InputError, match="synthetic corpus seed"):
        from bayes_sfc.sources import open_corpus

        open_corpus(f"synthetic:{2 ** 64}")


# --- 3./4. disk full, read-only folder ----------------------------------------------------------------

def _raise(err):
    def f(*a, **k):
        raise err
    return f


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EROFS, errno.EACCES])
def test_4_extract_disk_full_or_read_only(code, tmp_path, capsys, monkeypatch):
    d = _corpus_dir(tmp_path)
    before = _listing(tmp_path)
    monkeypatch.setattr(Path, "write_bytes", _raise(OSError(code, os.strerror(code))))
    rc, err = _cli(["extract", d, "--out", tmp_path / "features", "--quiet"], capsys)
    _one_line(rc, err, str(tmp_path / "features"), os.strerror(code), "nothing was written")
    assert _listing(tmp_path) == before


def test_4_extract_into_read_only_folder(tmp_path, capsys, monkeypatch):
    d = _corpus_dir(tmp_path)
    before = _listing(tmp_path)
    real = tempfile.mkdtemp

    def mkdtemp(*a, dir=None, **k):
        if dir is not None and Path(dir) == tmp_path:
            raise PermissionError(errno.EACCES, "Permission denied")
        return real(*a, dir=dir, **k)

    real_mkdir = os.mkdir

    def mkdir(p, *a, **k):         # bayes_sfc.io.new_temp_dir makes its folders with os.mkdir
        if Path(p).parent == tmp_path:
            raise PermissionError(errno.EACCES, "Permission denied")
        return real_mkdir(p, *a, **k)

    monkeypatch.setattr(tempfile, "mkdtemp", mkdtemp)
    monkeypatch.setattr(os, "mkdir", mkdir)
    rc, err = _cli(["extract", d, "--out", tmp_path / "features", "--quiet"], capsys)
    _one_line(rc, err, "features", "Permission denied")
    assert _listing(tmp_path) == before


def test_4_save_model_disk_full(fitted, tmp_path, monkeypatch):
    """``fit`` writes through the same code (models/store.py) as ``extract``."""
    from bayes_sfc.models.store import load_model, save_model

    model = load_model(fitted["models"][0], diagnostics=True)
    monkeypatch.setattr(Path, "write_text", _raise(OSError(errno.ENOSPC, "No space left on device")))
    with pytest.raises(OutputError, match="No space left on device"):
        save_model(model, tmp_path / "m")
    assert _listing(tmp_path) == set()


def test_3_libsndfile_error_becomes_output_error(tmp_path):
    from bayes_sfc.io import atomic_dir

    with pytest.raises(OutputError, match="cannot write the output"):
        with atomic_dir(tmp_path / "o") as tmp:
            sf.write(tmp / "a.wav", np.zeros(10), 16000)
            raise sf.LibsndfileError(2, "Error writing: ")
    assert _listing(tmp_path) == set()


# --- 5. report: output checked first, files all or none ------------------------------------------------

def test_5_report_output_checked_before_the_work(tmp_path, capsys, monkeypatch):
    import bayes_sfc.reports.features as fr

    called = []
    monkeypatch.setattr(fr, "build", lambda ctx: called.append(1) or Report({}, "", {}))
    (tmp_path / "file").write_text("x")
    rc, err = _cli(["report", "features", "--out", tmp_path / "file" / "reports", "--quiet"], capsys)
    _one_line(rc, err, "file", "not a folder")
    assert not called
    real = tempfile.mkstemp
    monkeypatch.setattr(tempfile, "mkstemp", lambda *a, **k: _raise(OSError(errno.EROFS, "Read-only file system"))()
                        if k.get("dir") and Path(k["dir"]) == tmp_path else real(*a, **k))
    rc, err = _cli(["report", "features", "--out", tmp_path / "reports", "--quiet"], capsys)
    _one_line(rc, err, "reports", "Read-only file system")
    assert not called


def test_5_report_files_all_or_none(tmp_path, capsys, monkeypatch):
    import bayes_sfc.reports.features as fr

    monkeypatch.setattr(fr, "build", lambda ctx: Report({"a": 1.0}, "# features\n", {}))
    out = tmp_path / "reports"
    real = Path.write_text

    def write_text(self, *a, **k):
        if self.name.endswith(".md"):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(self, *a, **k)

    monkeypatch.setattr(Path, "write_text", write_text)
    rc, err = _cli(["report", "features", "--out", out, "--quiet"], capsys)
    _one_line(rc, err, "reports", "No space left on device")
    assert _listing(out) == set()          # neither features.json nor features.md
    monkeypatch.setattr(Path, "write_text", real)
    rc, err = _cli(["report", "features", "--out", out, "--quiet"], capsys)
    assert rc == 0 and _listing(out) == {"features.json", "features.md"}
    assert json.loads((out / "features.json").read_text()) == {"a": 1.0}


# --- 6. model.json: dims checked against the arrays, and a checksum -----------------------------------

def _rewrite_manifest(src: Path, dst: Path, edit, *, fix_checksum: bool) -> Path:
    import shutil

    from bayes_sfc.io import sha256_json
    from bayes_sfc.models.store import CHECKSUM_FIELD

    shutil.copytree(src, dst)
    doc = json.loads((dst / "model.json").read_text())
    edit(doc)
    if fix_checksum:
        doc[CHECKSUM_FIELD] = sha256_json(doc, field=CHECKSUM_FIELD)
    (dst / "model.json").write_text(json.dumps(doc, indent=1, sort_keys=True))
    return dst


@pytest.mark.parametrize("dim", ["K", "S", "G", "D", "R"])
def test_6_model_dims_disagree_with_arrays(dim, fitted, tmp_path, capsys):
    from bayes_sfc.models.store import ModelStoreError, load_model

    def edit(doc):
        doc["generators"]["dims"][dim] += 1
    m = _rewrite_manifest(fitted["models"][0], tmp_path / "m", edit, fix_checksum=True)
    with pytest.raises(ModelStoreError, match="dims"):
        load_model(m)
    rc, err = _cli(["convert", "--model", m, "--wav", "w.wav", "--textgrid", "t", "--attitude", "happy",
                    "--out", tmp_path / "o", "--quiet"], capsys)
    _one_line(rc, err, "model", "dims")


def test_6_model_json_has_a_checksum(fitted, tmp_path):
    from bayes_sfc.models.store import ModelStoreError, load_model

    def edit(doc):
        doc["generators"]["styles"] = list(reversed(doc["generators"]["styles"]))
    m = _rewrite_manifest(fitted["models"][0], tmp_path / "m", edit, fix_checksum=False)
    with pytest.raises(ModelStoreError, match="model.json: manifest does not match its own checksum"):
        load_model(m)


# --- 7. fit --hold-out on feature rows without a sentence ---------------------------------------------

def test_7_hold_out_without_sentences(tmp_path, capsys):
    from bayes_sfc.features.featureset import save_features

    fs = simulated_featureset(lengths=(3, 4))
    for u in fs.utterances:
        del u["sentence"]
    feats = save_features(fs, tmp_path / "feats")
    rc, err = _cli(["fit", feats, "--out", tmp_path / "m", "--hold-out", "s3", "--quiet"], capsys)
    _one_line(rc, err, "feats", "--hold-out needs the sentence of every take")
    assert _listing(tmp_path) == {"feats"}


# --- 8. numeric options: every range in one place -------------------------------------------------------

def _argv_for(cmd: str, tmp_path: Path) -> list:
    return {"convert": ["convert", "--model", "m", "--wav", "w", "--textgrid", "t", "--attitude", "a",
                        "--out", tmp_path / "o"],
            "fit": ["fit", "feats", "--out", tmp_path / "o"],
            "evaluate": ["evaluate", "--model", "m", "--corpus", "c", "--out", tmp_path / "o"],
            "demo": ["demo", "--out", tmp_path / "o"], "report": ["report", "features", "--out", tmp_path / "o"],
            "render": ["render", "x.csv", "--out", tmp_path / "o.gif"],
            "extract": ["extract", "c", "--out", tmp_path / "o"],
            "convert-batch": ["convert-batch", "s.csv", "--model", "m", "--out", tmp_path / "o"],
            "audition": ["audition", "d", "--out", tmp_path / "o"],
            "export": ["export", "x.csv", "--out", tmp_path / "o.csv"]}[cmd]


def test_8_evaluate_draws_zero_and_negative_max_inputs(tmp_path, capsys):
    for opt, val in (("--draws", "0"), ("--max-inputs", "-1"), ("--samples", "1")):
        rc, err = _cli(_argv_for("evaluate", tmp_path) + [opt, val], capsys)
        _one_line(rc, err, f"argument {opt}", f"got '{val}'")


def test_8_every_numeric_option_is_range_checked(tmp_path, capsys):
    from bayes_sfc.cli.main import COMMANDS
    from bayes_sfc.cli.options import LIMITS

    checked = 0
    for (cmd, flag), (kind, lo, hi) in LIMITS.items():
        for c in (COMMANDS if cmd == "*" else [cmd]):
            if c == "render" and flag == "--seed":
                continue
            argv = _argv_for(c, tmp_path)
            parser_has = flag in " ".join(_help(c))
            if not parser_has:
                continue
            bad = [str(lo - 1) if kind is int else str(lo - 0.05), str(hi + 1), "nan" if kind is float else "1e3x"]
            for v in bad:
                rc, err = _cli(argv + [f"{flag}={v}"], capsys)
                _one_line(rc, err, f"argument {flag}")
                checked += 1
    assert checked >= 3 * len(LIMITS)
    assert _listing(tmp_path) == set()


def _help(cmd):
    from bayes_sfc.cli.main import build_parser

    p = build_parser()
    sub = next(a for a in p._actions if a.dest == "command")
    return [s for a in sub.choices[cmd]._actions for s in a.option_strings]


# --- 9., 13. unusable --out ----------------------------------------------------------------------------

@pytest.mark.parametrize("cmd", ["convert", "extract", "fit", "evaluate", "report", "render"])
def test_9_empty_out(cmd, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = [a for a in _argv_for(cmd, tmp_path)]
    k = argv.index("--out")
    argv[k + 1] = ""
    for extra in ([], ["--force"]) if cmd != "report" else ([],):
        rc, err = _cli(argv + extra, capsys)
        _one_line(rc, err, "--out")
    assert _listing(tmp_path) == set()


def test_13_out_below_a_regular_file(tmp_path, capsys):
    d = _corpus_dir(tmp_path)
    (tmp_path / "FILE").write_text("mine")
    rc, err = _cli(["extract", d, "--out", tmp_path / "FILE" / "sub", "--quiet"], capsys)
    _one_line(rc, err, "FILE", "is not a folder")
    assert "--force" not in err[-1]
    assert (tmp_path / "FILE").read_text() == "mine"


# --- 10., 11. interrupted and concurrent runs -----------------------------------------------------------

def test_10_stale_temporaries_are_swept(tmp_path, capsys):
    d = _corpus_dir(tmp_path)
    stale = [tmp_path / ".features.abcd_123.bayes_sfc-tmp", tmp_path / ".features.zzzzzzzz",
             tmp_path / ".features.0123abcd.old.bayes_sfc-tmp", tmp_path / ".features.old"]
    for s in stale:
        s.mkdir()
        (s / "arrays.npz").write_bytes(b"x")
    keep = [tmp_path / ".features.user-notes", tmp_path / ".features2.abcdefgh.bayes_sfc-tmp"]
    for k in keep:
        k.mkdir()
    rc, err = _cli(["extract", d, "--out", tmp_path / "features", "--quiet"], capsys)
    assert rc == 0, err
    assert not any(s.exists() for s in stale) and all(k.exists() for k in keep)


def test_10_sigterm_sighup_clean_up(tmp_path):
    """A termination signal during a run removes the temporary folder (like Ctrl-C) and exits 128+N."""
    import signal
    import time

    script = textwrap.dedent("""
        import sys, time
        from pathlib import Path
        import bayes_sfc.cli.main as m
        from bayes_sfc.io import atomic_dir
        out = Path(sys.argv[1])
        class Slow:
            def run(args):
                with atomic_dir(out) as tmp:
                    for k in range(120):
                        (tmp / f"f{k}.txt").write_text("x")
                    print("ready", flush=True)
                    time.sleep(60)
            add_arguments = staticmethod(lambda p: None)
        sys.modules["slowcmd"] = Slow
        m.COMMANDS["slow"] = ("slowcmd", "sleeps")
        sys.exit(m.main(["slow"]))
    """)
    for sig in (signal.SIGTERM, signal.SIGHUP):
        out = tmp_path / f"out_{sig.name}"
        p = subprocess.Popen([sys.executable, "-c", script, str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
        assert p.stdout.readline().strip() == "ready"
        assert any(n.name.endswith(".bayes_sfc-tmp") for n in tmp_path.iterdir())
        p.send_signal(sig)
        _, err = p.communicate(timeout=60)
        assert p.returncode == 128 + sig, err
        assert err.strip().splitlines()[-1] == f"bayes-sfc: terminated by {sig.name}"
        assert not out.exists() and not [n for n in tmp_path.iterdir() if n.name.startswith(f".{out.name}")]


def test_11_second_writer_fails_while_the_first_holds_the_lock(tmp_path, capsys):
    from bayes_sfc.io import atomic_dir

    d = _corpus_dir(tmp_path)
    out = tmp_path / "features"
    with atomic_dir(out) as tmp:            # "the first run", still writing
        (tmp / "first.txt").write_text("first")
        rc, err = _cli(["extract", d, "--out", out, "--quiet"], capsys)
        _one_line(rc, err, "features", "another bayes-sfc run is writing this output")
    assert (out / "first.txt").read_text() == "first"
    assert _listing(tmp_path) == {"corpus", "features"}


def test_11_output_appearing_meanwhile_is_not_replaced(tmp_path):
    from bayes_sfc.io import OutputExistsError, atomic_dir

    out = tmp_path / "o"
    with pytest.raises(OutputExistsError, match="appeared while this run was writing"):
        with atomic_dir(out) as tmp:
            (tmp / "slow.txt").write_text("slow")
            out.mkdir()                      # a writer that took no lock finished first
            (out / "fast.txt").write_text("fast")
    assert _listing(out) == {"fast.txt"} and _listing(tmp_path) == {"o"}


# --- 12. --force over a file, a symlink, a read-only folder -------------------------------------------

@pytest.mark.parametrize("kind", ["file", "symlink", "dangling-symlink", "read-only-folder"])
def test_12_force_replaces_without_leftovers(kind, tmp_path, capsys):
    d = _corpus_dir(tmp_path)
    out = tmp_path / "features"
    target = tmp_path / "target"
    if kind == "file":
        out.write_text("old")
    elif kind == "symlink":
        target.mkdir()
        (target / "keep.txt").write_text("keep")
        out.symlink_to(target)
    elif kind == "dangling-symlink":
        out.symlink_to(tmp_path / "nowhere")
    else:
        (out / "sub").mkdir(parents=True)
        (out / "sub" / "x.txt").write_text("x")
        os.chmod(out / "sub", 0o555)
        os.chmod(out, 0o555)
    before = _listing(tmp_path)
    rc, err = _cli(["extract", d, "--out", out, "--quiet"], capsys)
    _one_line(rc, err, "--force")
    for _ in range(2):                      # and every later --force works too
        rc, err = _cli(["extract", d, "--out", out, "--quiet", "--force"], capsys)
        assert rc == 0, err
        assert out.is_dir() and not out.is_symlink() and (out / "arrays.npz").is_file()
        assert _listing(tmp_path) == before
    if kind == "symlink":
        assert (target / "keep.txt").read_text() == "keep"     # the link is replaced, not its target


# --- 14. overlapping phones --------------------------------------------------------------------------

def test_14_overlapping_phone_intervals(tmp_path, capsys):
    d = _corpus_dir(tmp_path)
    tg = d / "t1.TextGrid"
    text = tg.read_text()
    old = 'xmin = 0.36\n            xmax = 0.42\n            text = "t"'
    assert old in text
    tg.write_text(text.replace(old, 'xmin = 0.3\n            xmax = 0.42\n            text = "t"'))
    rc, err = _cli(["extract", d, "--out", tmp_path / "f", "--quiet"], capsys)
    _one_line(rc, err, "t1.TextGrid", "phones 'a' (0.160-0.360 s) and 't' (0.300-0.420 s) overlap")


# --- 15., 16. render ---------------------------------------------------------------------------------

def _motion_csv(path: Path) -> Path:
    from bayes_sfc.corpus.motion import Motion, write_motion_csv

    t = np.arange(16) / 25.0
    write_motion_csv(path, Motion(times=t, values=np.column_stack([0.5 * t, 0.0 * t]), channels=("jawOpen", "headYaw")))
    return path


@pytest.mark.parametrize("gain", ["nan", "inf", "-inf", "1e400", "-1"])
def test_15_render_head_gain_not_finite(gain, tmp_path, capsys):
    m = _motion_csv(tmp_path / "m.csv")
    rc, err = _cli(["render", m, "--out", tmp_path / "o.gif", f"--head-gain={gain}", "--quiet"], capsys)
    _one_line(rc, err, "argument --head-gain")
    assert _listing(tmp_path) == {"m.csv"}


def test_16_render_read_only_error_is_the_last_line(tmp_path):
    m = _motion_csv(tmp_path / "m.csv")
    out = tmp_path / "out" / "o.gif"
    out.parent.mkdir()
    # the probe passes; the video's own temporary file (".o.gif.*") fails as in a read-only folder
    script = textwrap.dedent(f"""
        import errno, sys
        import bayes_sfc.io as bio
        real = bio.new_temp_file
        def new_temp_file(folder, prefix, suffix):
            if prefix.startswith(".o.gif."):
                raise PermissionError(errno.EACCES, "Permission denied")
            return real(folder, prefix, suffix)
        bio.new_temp_file = new_temp_file
        from bayes_sfc.cli.main import main
        sys.exit(main(["render", {str(m)!r}, "--out", {str(out)!r}, "--quiet"]))
    """)
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"})
    assert r.returncode == 2, r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("bayes-sfc: error: ") and "o.gif" in last and "Permission denied" in last, r.stderr
    assert "Warning" not in r.stderr
    assert _listing(out.parent) == set()


# --- 17., 18. options silently ignored ------------------------------------------------------------------

@pytest.mark.parametrize("spec", ["synthetic", "emodb:/nonexistent", "mfa-svg:/nonexistent", "."])
def test_17_unknown_inventory_rejected(spec, tmp_path, capsys):
    rc, err = _cli(["extract", spec, "--out", tmp_path / "f", "--inventory", "klingon", "--quiet"], capsys)
    _one_line(rc, err, "argument --inventory", "klingon")


def test_17_inventory_that_does_not_apply(tmp_path):
    from bayes_sfc.sources import open_corpus

    with pytest.raises(InputError, match="--inventory fr-ipa does not apply: emodb corpora are labelled in de-sampa"):
        open_corpus(f"emodb:{tmp_path}", inventory="fr-ipa")
    with pytest.raises(InputError, match="synthetic corpora are labelled in fr-ipa"):
        open_corpus("synthetic", inventory="de-sampa")
    with pytest.raises(InputError, match="unknown phone inventory 'klingon'"):
        open_corpus("synthetic", inventory="klingon")


def test_18_report_shared_data_not_found(tmp_path, capsys, monkeypatch):
    import bayes_sfc.reports.features as fr

    monkeypatch.setattr(fr, "build", lambda ctx: pytest.fail("the report must not run"))
    rc, err = _cli(["report", "features", "--shared-data", tmp_path / "nonexistent", "--out", tmp_path / "r"], capsys)
    _one_line(rc, err, "nonexistent", "--shared-data: folder not found")
    assert _listing(tmp_path) == set()


# --- 20. variant names sort -------------------------------------------------------------------------

def test_20_variant_names_padded_to_the_width_of_n():
    from bayes_sfc.synthesis.convert import variant_name

    assert [variant_name(i, 5) for i in (1, 5)] == ["variant_01", "variant_05"]
    names = [variant_name(i, 1000) for i in range(1, 1001)]
    assert names[0] == "variant_0001" and names[-1] == "variant_1000" and names == sorted(names)
    assert sorted(variant_name(i, 100) for i in range(1, 101)) == [variant_name(i, 100) for i in range(1, 101)]


# --- argparse: the one-line error stays last ---------------------------------------------------------

@pytest.mark.parametrize("argv", [["convert", "--samples", "abc"], ["fit"], ["render", "--bogus"],
                                  ["extract", "c", "--out"], ["report", "nothing"]])
def test_argparse_error_is_the_last_line(argv, capsys):
    rc, err = _cli(argv, capsys)
    assert rc == 2 and len(err) >= 2 and err[0].startswith("usage: bayes-sfc")
    assert err[-1].startswith("bayes-sfc ") and ": error: " in err[-1]


def test_demo_out_below_a_file_or_empty(tmp_path, capsys):
    (tmp_path / "FILE").write_text("x")
    for out, needle in ((tmp_path / "FILE" / "demo", "is not a folder"), (tmp_path / "FILE", "is not a folder"),
                        ("", "--out: empty path")):
        rc, err = _cli(["demo", "--out", out, "--quiet"], capsys)
        _one_line(rc, err, needle)
    assert _listing(tmp_path) == {"FILE"}


def test_report_only_names_sections_the_report_has(tmp_path, capsys, monkeypatch):
    """``report --only`` takes the report's own sections; anything else is one line, exit 2, nothing built."""
    import bayes_sfc.reports.generators as gr

    seen = []
    monkeypatch.setattr(gr, "build", lambda ctx: seen.append(ctx.only) or Report({}, "# g\n", {}))
    rc, err = _cli(["report", "generators", "--only", "lso,bogus", "--out", tmp_path / "r", "--quiet"], capsys)
    _one_line(rc, err, "--only", "not bogus")
    rc, err = _cli(["report", "features", "--only", "lso", "--out", tmp_path / "r", "--quiet"], capsys)
    _one_line(rc, err, "--only", "no sections")
    assert not seen and not (tmp_path / "r").exists()
    rc, _ = _cli(["report", "generators", "--only", "embedded, nuts", "--out", tmp_path / "r", "--quiet"], capsys)
    assert rc == 0 and seen == [("embedded", "nuts")]


def test_generators_markdown_says_which_sections_it_holds():
    from bayes_sfc.reports.generators import markdown

    st = {"folds": 4, "take_steps": 2000, "take_steps_embedded": 800, "steps": 3000, "baseline_steps": 3000,
          "num_draws": 200}
    text = markdown({"settings": st, "seed": 0, "sections": ["nuts"]})
    assert "--only nuts" in text and "holds the sections nuts only" in text and "Embedded corpus" not in text
    assert "--only" not in markdown({"settings": st, "seed": 0,
                                     "sections": ["lso", "new_speaker", "nuts", "embedded"]})


def test_report_only_keeps_the_other_sections_of_the_report_in_the_folder(tmp_path, monkeypatch):
    """``--only embedded`` over a report with the NUTS section (same seed and settings) keeps that section and
    says which run made which; with other settings the old sections are dropped."""
    import bayes_sfc.reports.generators as gr
    from bayes_sfc.reports import ReportContext

    def embedded(m, **kw):
        m.update(synthetic_compare={"new": 1}, synthetic_prototypes_take={}, synthetic_noise={})

    monkeypatch.setattr(gr, "_embedded", embedded)
    monkeypatch.setattr(gr, "markdown", lambda m: "")
    st = gr._settings(True)
    old = {"settings": st, "seed": 0, "sections": ["nuts"], "runs": [["nuts"]], "emodb_nuts": {"old": 1},
           "synthetic_compare": {"old": 1}}
    (tmp_path / "generators.json").write_text(json.dumps(old))
    m = gr.build(ReportContext(out=tmp_path, fast=True, only=("embedded",))).metrics
    assert m["emodb_nuts"] == {"old": 1} and m["synthetic_compare"] == {"new": 1}
    assert m["sections"] == ["nuts", "embedded"] and m["runs"] == [["nuts"], ["embedded"]]
    (tmp_path / "generators.json").write_text(json.dumps({**old, "seed": 5}))
    m = gr.build(ReportContext(out=tmp_path, fast=True, only=("embedded",))).metrics
    assert "emodb_nuts" not in m and m["sections"] == ["embedded"] and m["runs"] == [["embedded"]]
    # the NUTS run's own settings (nuts_*) bind the NUTS section only: other NUTS draws drop it and keep the rest
    other = {**old, "settings": {**st, "nuts_samples": st["nuts_samples"] + 1}}
    (tmp_path / "generators.json").write_text(json.dumps(other))
    m = gr.build(ReportContext(out=tmp_path, fast=True, only=("embedded",))).metrics
    assert "emodb_nuts" not in m
    assert gr._same_settings("lso", other["settings"], st) and not gr._same_settings("nuts", other["settings"], st)
    assert not gr._same_settings("lso", {**st, "take_steps": 1}, st)


def test_generators_markdown_names_each_run():
    from bayes_sfc.reports.generators import markdown

    st = {"folds": 4, "take_steps": 2000, "take_steps_embedded": 800, "steps": 3000, "baseline_steps": 3000,
          "num_draws": 200}
    text = markdown({"settings": st, "seed": 0, "sections": ["lso", "nuts"], "runs": [["lso"], ["nuts"]]})
    assert "`bayes-sfc report generators --out reports --only lso` then `bayes-sfc report generators --out " \
           "reports --only nuts`" in text and "kept the others" in text
