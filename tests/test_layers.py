"""The package's import layers hold: ``lint-imports`` with the contracts in pyproject.toml.

``[tool.importlinter]`` declares the layers top to bottom (cli, reports,
evaluation | audition, sources, synthetic | plots, synthesis, render | export,
inference, models, features, corpus, io | progress | seeds | jaxconfig | numeric | records, errors)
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


def _lazy_imports_without_a_reason():
    """(file:line import) of every import inside a function of bayes_sfc whose block has no
    ``# lazy: <reason>`` comment on the line above it (or a comment of its own on each line)."""
    import ast

    bad = []
    for path in sorted((ROOT / "bayes_sfc").rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        lines = text.splitlines()
        for fn in ast.walk(ast.parse(text)):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(fn):
                if not isinstance(node, (ast.Import, ast.ImportFrom)):
                    continue
                k = node.lineno - 1                      # walk up over the imports of the same block
                while k > 0 and (lines[k - 1].lstrip().startswith(("import ", "from ")) or not lines[k - 1].strip()):
                    k -= 1
                said = k > 0 and lines[k - 1].lstrip().startswith("# lazy:")
                if not said and "#" not in lines[node.lineno - 1]:
                    bad.append(f"{path.relative_to(ROOT)}:{node.lineno} {ast.unparse(node)}")
    return sorted(set(bad))


def test_imports_inside_functions_say_why():
    """Imports sit at the module top unless a reason keeps them lazy (--help speed, JAX after
    configure_jax, pyplot's backend, …), written beside them as ``# lazy: ...``."""
    bad = _lazy_imports_without_a_reason()
    assert not bad, "move these imports to the module top or write why they are lazy (# lazy: ...):\n" + "\n".join(bad)


def test_the_reason_check_finds_a_bare_lazy_import(tmp_path, monkeypatch):
    """The check above can fail: a bare in-function import is reported, a commented one is not."""
    pkg = tmp_path / "bayes_sfc"
    pkg.mkdir()
    (pkg / "m.py").write_text("def f():\n    import json\n    return json\n\n\n"
                              "def g():\n    # lazy: a reason\n    import json\n    from os import path\n    return json, path\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert _lazy_imports_without_a_reason() == ["bayes_sfc/m.py:2 import json"]
