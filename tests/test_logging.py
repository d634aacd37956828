"""Logging, not prints (issue 12): library code logs per module; the CLI's --quiet/--verbose set the level."""

from __future__ import annotations

import ast
import logging
from pathlib import Path

import numpy as np

from bayes_sfc.cli.main import configure_logging, main
from bayes_sfc.corpus.motion import Motion, write_motion_csv

PKG = Path(__file__).resolve().parents[1] / "bayes_sfc"
#: Modules another change rewrites; their progress prints are to become logging there.
NOT_YET = ("models/", "inference/", "evaluation/", "synthesis/variants.py")


def _prints(path: Path) -> list[int]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return [n.lineno for n in ast.walk(tree)
            if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == "print"]


def test_library_code_does_not_print():
    found = {}
    for p in PKG.rglob("*.py"):
        rel = p.relative_to(PKG).as_posix()
        if rel.startswith("cli/") or rel.startswith(NOT_YET):
            continue
        if lines := _prints(p):
            found[rel] = lines
    assert not found, f"print() in library code (use logging.getLogger(__name__)): {found}"


def _motion(tmp_path):
    p = tmp_path / "m.csv"
    write_motion_csv(p, Motion(times=np.arange(4) / 30, values=np.full((4, 1), 0.3), channels=("jawOpen",)))
    return p


def test_verbose_and_quiet_set_the_level(tmp_path, capsys):
    m = _motion(tmp_path)
    try:
        assert main(["--verbose", "export", str(m), "--out", str(tmp_path / "a.glb")]) == 0
        err = capsys.readouterr().err
        assert "bayes_sfc.export.gltf: INFO: wrote" in err and "DEBUG" in err
        assert main(["export", str(m), "--out", str(tmp_path / "b.glb")]) == 0
        err = capsys.readouterr().err
        assert "bayes-sfc: wrote" in err and "DEBUG" not in err
        assert main(["--quiet", "export", str(m), "--out", str(tmp_path / "c.glb")]) == 0
        cap = capsys.readouterr()
        assert cap.err == "" and "wrote" in cap.out        # the command's result stays on stdout
        assert logging.getLogger("bayes_sfc").level == logging.WARNING
        # errors are still one line
        assert main(["--quiet", "export", str(tmp_path / "none.csv"), "--out", str(tmp_path / "d.glb")]) == 2
        assert capsys.readouterr().err.startswith("bayes-sfc: error:")
    finally:
        configure_logging(logging.WARNING)


def test_configure_logging_is_idempotent():
    a = configure_logging(logging.INFO)
    n = len(a.handlers)
    b = configure_logging(logging.DEBUG)
    assert a is b and len(b.handlers) == n and b.level == logging.DEBUG
    configure_logging(logging.WARNING)
