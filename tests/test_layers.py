"""The package's import layers hold: ``lint-imports`` with the contracts in pyproject.toml.

``[tool.importlinter]`` declares the layers top to bottom (cli, reports,
evaluation | audition, sources, synthetic | plots, synthesis, render | export,
inference, models, features, corpus, io | progress | seeds | jaxconfig, errors)
and that no package's modules import each other in a cycle.  Imports inside
functions count.  The layers contract is exhaustive: a new subpackage or
top-level module fails here until it is given a layer.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_import_contracts_are_kept():
    exe = Path(sys.executable).with_name("lint-imports")
    assert exe.is_file(), "lint-imports not found beside the interpreter: install the test extras (.[test])"
    env = dict(os.environ)
    # analyse this tree's bayes_sfc, whatever copy the environment has installed
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    r = subprocess.run([str(exe), "--config", str(ROOT / "pyproject.toml"), "--no-cache"], cwd=ROOT, env=env,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
    assert "2 kept, 0 broken" in r.stdout


#: a function longer than this says why, in a comment ``# over 60 lines: <reason>`` in its head
MAX_FUNCTION_LINES = 60


def _long_functions_without_a_reason():
    """(file:line name lines) of every function in bayes_sfc over MAX_FUNCTION_LINES lines (docstring
    included) without the reason comment between its ``def`` and the first statement after the docstring."""
    import ast

    bad = []
    for path in sorted((ROOT / "bayes_sfc").rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        lines = text.splitlines()
        for node in ast.walk(ast.parse(text)):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            n = node.end_lineno - node.lineno + 1
            body = node.body[1:] if ast.get_docstring(node) is not None and len(node.body) > 1 else node.body
            head = lines[node.lineno - 1:body[0].lineno - 1]
            says = any("# over 60 lines" in ln for ln in head)
            if n > MAX_FUNCTION_LINES and not says:
                bad.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({n} lines)")
            elif n <= MAX_FUNCTION_LINES and says:          # a reason left behind after a split
                bad.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({n} lines, says it is longer)")
    return bad


def test_long_functions_say_why():
    bad = _long_functions_without_a_reason()
    assert not bad, "split these functions or write why they are long (# over 60 lines: ...):\n" + "\n".join(bad)
