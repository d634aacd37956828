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
