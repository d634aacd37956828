"""The command line: fast help, no heavy imports at start-up, exit codes."""

from __future__ import annotations

import subprocess
import sys
import time

from bayes_sfc.cli.main import main


def test_help_is_fast_and_light():
    code = ("import sys, time; t = time.perf_counter(); from bayes_sfc.cli.main import build_parser; "
            "build_parser().format_help(); "
            "print(time.perf_counter() - t, 'jax' in sys.modules, 'numpyro' in sys.modules, 'numpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert float(out[0]) < 0.5
    assert out[1:] == ["False", "False", "False"]


def test_help_subprocess_under_a_second():
    t = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "bayes_sfc", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "extract" in r.stdout
    assert time.perf_counter() - t < 1.0


def test_no_command_prints_help(capsys):
    assert main([]) == 0
    assert "COMMAND" in capsys.readouterr().out


def test_unknown_corpus_spec(tmp_path, capsys):
    assert main(["extract", "synthetic:abc", "--out", str(tmp_path / "f"), "--quiet"]) == 2
    assert "seed must be an integer" in capsys.readouterr().err
