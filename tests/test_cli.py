"""The command line: fast help, no heavy imports at start-up, exit codes."""

from __future__ import annotations

import subprocess
import sys

from bayes_sfc.cli.main import main


def test_help_is_light():
    """--help imports neither JAX, numpyro nor numpy (what keeps it fast; its time: benchmarks/bench_help.py)."""
    code = ("import sys; from bayes_sfc.cli.main import build_parser; build_parser().format_help(); "
            "print('jax' in sys.modules, 'numpyro' in sys.modules, 'numpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False", "False"]


def test_help_subprocess():
    r = subprocess.run([sys.executable, "-m", "bayes_sfc", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "extract" in r.stdout


def test_no_command_prints_help(capsys):
    assert main([]) == 0
    assert "COMMAND" in capsys.readouterr().out


def test_unknown_corpus_spec(tmp_path, capsys):
    assert main(["extract", "synthetic:abc", "--out", str(tmp_path / "f"), "--quiet"]) == 2
    assert "seed must be an integer" in capsys.readouterr().err


def test_evaluate_rejects_an_unknown_vocoder_in_one_line(tmp_path, capsys):
    assert main(["evaluate", "--model", str(tmp_path / "m"), "--corpus", "synthetic", "--out", str(tmp_path / "e"),
                 "--vocoders", "psola,vocaloid", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--vocoders must be" in err and "Traceback" not in err and not (tmp_path / "e").exists()


def test_synthetic_vq_spec_checks_its_seed(tmp_path, capsys):
    assert main(["extract", "synthetic-vq:abc", "--out", str(tmp_path / "f"), "--quiet"]) == 2
    assert "seed must be an integer" in capsys.readouterr().err
