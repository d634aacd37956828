"""Batch conversion on Dask (issue 12): a small batch, a resumed batch re-does nothing, corrupt lines are reported."""

from __future__ import annotations

import json

import pytest

from tinymodel import LONG_TAKE, TAKE, take, tiny_model

from bayes_sfc.cli.main import main
from bayes_sfc.synthesis.batch import convert_batch, line_complete, read_script

pytestmark = pytest.mark.slow


def _script(tmp_path, rows, name="lines.csv"):
    """A script beside copies-by-reference of the takes: paths relative to the CSV."""
    import os

    d = tiny_model()["dir"]
    link = tmp_path / "takes"
    if not link.exists():
        os.symlink(d, link)
    text = "wav,textgrid,motion,attitude,samples,seed,actor\n" + "\n".join(",".join(r) for r in rows) + "\n"
    p = tmp_path / name
    p.write_text(text)
    return p


def _row(uid, style, samples=2, seed=0, motion=True):
    return [f"takes/{uid}.wav", f"takes/{uid}.TextGrid", f"takes/{uid}.csv" if motion else "", style,
            str(samples), str(seed), ""]


GOOD = [_row(TAKE, "ironic"), _row(TAKE, "doubtful", seed=3, motion=False), _row(LONG_TAKE, "scandalized", samples=1)]


def test_script_parsing(tmp_path):
    p = _script(tmp_path, GOOD + [_row(TAKE, "ironic")])
    lines = read_script(p)
    assert [ln.name for ln in lines] == ["male1_s03_neutral_ironic_seed0", "male1_s03_neutral_doubtful_seed3",
                                         "male1_s02_neutral_scandalized_seed0", "male1_s03_neutral_ironic_seed0_row5"]
    assert lines[0].wav == str(tmp_path / "takes" / f"{TAKE}.wav") and lines[1].motion is None
    assert lines[2].samples == 1 and lines[1].seed == 3 and lines[0].actor is None


def test_small_batch_then_resume_redoes_nothing(tmp_path, capsys):
    t = tiny_model()
    script = _script(tmp_path, GOOD)
    out = tmp_path / "batch"
    res = convert_batch(script, model=t["model_dir"], out=out, workers=1, processes=False, progress=False)
    assert [r["status"] for r in res.lines] == ["done"] * 3, res.lines
    for ln in read_script(script):
        assert line_complete(out / ln.name, ln, model_path=res.report["model"])
        man = json.loads((out / ln.name / "manifest.json").read_text())
        assert man["style"] == ln.style and man["seed"] == ln.seed and len(man["variants"]) == ln.samples
    assert (out / "male1_s03_neutral_ironic_seed0" / "variant_01.csv").is_file()
    assert not (out / "male1_s03_neutral_doubtful_seed3" / "variant_01.csv").exists()
    report = json.loads((out / "batch_report.json").read_text())
    assert report["counts"] == {"done": 3, "skipped": 0, "failed": 0}
    mtimes = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and p.name != "batch_report.json"}
    # resumed through the CLI: nothing is converted again, no cluster is started, exit 0
    capsys.readouterr()
    assert main(["convert-batch", str(script), "--model", str(t["model_dir"]), "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "0 converted, 3 already complete, 0 failed" in printed
    assert {p: p.stat().st_mtime_ns for p in mtimes} == mtimes
    report = json.loads((out / "batch_report.json").read_text())
    assert report["counts"] == {"done": 0, "skipped": 3, "failed": 0} and report["workers"] is None
    # a damaged output (one wav truncated) is re-done, the others are not
    victim = out / "male1_s03_neutral_ironic_seed0" / "variant_02.wav"
    victim.write_bytes(victim.read_bytes()[:100])
    res = convert_batch(script, model=t["model_dir"], out=out, workers=1, processes=False, progress=False)
    assert [r["status"] for r in res.lines] == ["done", "skipped", "skipped"]
    assert line_complete(victim.parent, read_script(script)[0], model_path=res.report["model"])


def test_corrupt_lines_are_listed_and_the_rest_finishes(tmp_path, capsys):
    t = tiny_model()
    w, tg, _ = take(TAKE)
    (tmp_path / "bad.wav").write_bytes(b"RIFF\x00\x00\x00\x00WAVEjunkjunkjunk")
    (tmp_path / "bad.TextGrid").write_text("this is not a TextGrid\n")
    rows = [_row(TAKE, "ironic"),
            ["bad.wav", f"takes/{TAKE}.TextGrid", "", "ironic", "2", "0", ""],          # corrupt audio
            _row(LONG_TAKE, "doubtful", samples=1),
            [f"takes/{TAKE}.wav", "bad.TextGrid", "", "ironic", "2", "0", ""]]           # corrupt TextGrid
    script = _script(tmp_path, rows)
    out = tmp_path / "batch"
    capsys.readouterr()
    rc = main(["convert-batch", str(script), "--model", str(t["model_dir"]), "--out", str(out), "--quiet",
               "--workers", "1"])
    cap = capsys.readouterr()
    assert rc == 2
    last = cap.err.strip().splitlines()[-1]
    assert last.startswith("bayes-sfc: error: 2 of 4 lines failed") and str(out / "batch_report.json") in last
    report = json.loads((out / "batch_report.json").read_text())
    status = {r["row"]: r["status"] for r in report["lines"]}
    assert status == {2: "done", 3: "failed", 4: "done", 5: "failed"}
    errors = {r["row"]: r["error"] for r in report["lines"] if r["status"] == "failed"}
    assert "bad.wav" in errors[3] and "bad.TextGrid" in errors[5]
    assert "bad.wav" in cap.out and "bad.TextGrid" in cap.out          # the printed table lists them
    # nothing half-written: only the two good lines' folders (and the report) exist
    assert sorted(p.name for p in out.iterdir()) == ["batch_report.json", "male1_s02_neutral_doubtful_seed0",
                                                     "male1_s03_neutral_ironic_seed0"]


def test_bad_script_is_one_line_error(tmp_path, capsys):
    t = tiny_model()
    p = tmp_path / "s.csv"
    p.write_text("wav,attitude\na.wav,ironic\n")
    for argv in (["convert-batch", str(p), "--model", str(t["model_dir"]), "--out", str(tmp_path / "o")],
                 ["convert-batch", str(tmp_path / "none.csv"), "--model", str(t["model_dir"]), "--out", str(tmp_path / "o")],
                 ["convert-batch", str(p), "--model", str(tmp_path), "--out", str(tmp_path / "o")]):
        capsys.readouterr()
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("bayes-sfc: error:"), err
    assert not (tmp_path / "o").exists()


def test_existing_scheduler(tmp_path):
    from distributed import LocalCluster

    t = tiny_model()
    script = _script(tmp_path, GOOD[:1])
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        res = convert_batch(script, model=t["model_dir"], out=tmp_path / "b", scheduler=cluster.scheduler_address,
                            progress=False)
        assert len(cluster.scheduler.workers) == 1            # the cluster outlives the batch
    assert [r["status"] for r in res.lines] == ["done"]
    assert res.report["scheduler"] == cluster.scheduler_address


def test_unreachable_scheduler_is_one_line_error(tmp_path, capsys, monkeypatch):
    import bayes_sfc.synthesis.batch as batch

    monkeypatch.setattr(batch, "SCHEDULER_TIMEOUT", "2s")
    t = tiny_model()
    script = _script(tmp_path, GOOD[:1])
    capsys.readouterr()
    assert main(["convert-batch", str(script), "--model", str(t["model_dir"]), "--out", str(tmp_path / "b"),
                 "--scheduler", "tcp://127.0.0.1:9", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot reach the Dask scheduler" in err[0], err
