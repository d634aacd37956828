"""Run the Khronos glTF-Validator (the npm package ``gltf-validator``) on a file, when it is installed.

The validator is a JavaScript library; :func:`validate_gltf` runs a few lines of
Node.js that call its ``validateBytes`` and returns the report's ``issues``
(``numErrors``, ``numWarnings``, ``messages``...).  Install it with
``npm install -g gltf-validator``; :func:`validator_available` says why it cannot
run (no ``node``, package not found).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

__all__ = ["validator_available", "validate_gltf"]

_SCRIPT = r"""
const fs = require('fs');
const validator = require('gltf-validator');
const path = process.argv[1];
validator.validateBytes(new Uint8Array(fs.readFileSync(path)), {maxIssues: 200})
  .then((report) => { process.stdout.write(JSON.stringify(report)); })
  .catch((error) => { process.stderr.write(String(error)); process.exit(3); });
"""


def _node_env() -> dict:
    env = dict(os.environ)
    node = shutil.which("node")
    paths = [p for p in env.get("NODE_PATH", "").split(os.pathsep) if p]
    npm = shutil.which("npm")
    if npm:
        try:
            root = subprocess.run([npm, "root", "-g"], capture_output=True, text=True, timeout=60).stdout.strip()
            if root:
                paths.append(root)
        except (OSError, subprocess.TimeoutExpired):
            pass
    if node:
        paths.append(str(Path(node).resolve().parent.parent / "lib" / "node_modules"))
    env["NODE_PATH"] = os.pathsep.join(dict.fromkeys(paths))
    return env


def validator_available() -> tuple[bool, str]:
    """(True, "") when ``node`` can load ``gltf-validator``; else (False, the reason).

    Examples
    --------
    >>> ok, why = validator_available()
    >>> isinstance(ok, bool)
    True
    """
    node = shutil.which("node")
    if node is None:
        return False, "node is not installed"
    try:
        r = subprocess.run([node, "-e", "require('gltf-validator')"], capture_output=True, text=True,
                           env=_node_env(), timeout=60)
    except (OSError, subprocess.TimeoutExpired) as e:
        return False, f"node failed ({e})"
    if r.returncode != 0:
        return False, "the npm package gltf-validator is not installed (npm install -g gltf-validator)"
    return True, ""


def validate_gltf(path) -> dict:
    """The glTF-Validator report of ``path`` (a dict; ``report["issues"]["numErrors"]``).

    Raises ``RuntimeError`` when the validator cannot run (see :func:`validator_available`).
    """
    ok, why = validator_available()
    if not ok:
        raise RuntimeError(why)
    r = subprocess.run([shutil.which("node"), "-e", _SCRIPT, str(Path(path).resolve())], capture_output=True,
                       text=True, env=_node_env(), timeout=120)
    if r.returncode != 0:
        raise RuntimeError(f"gltf-validator failed: {r.stderr.strip()[:300]}")
    return json.loads(r.stdout)
