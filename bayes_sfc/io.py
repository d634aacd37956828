"""Atomic file output and hashing shared by every writer in the package.

Writers never leave a half-written file: data go to a temporary file in the
same folder, which is renamed over the target only once complete.
:func:`atomic_dir` does the same for a whole output folder.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterator

__all__ = ["atomic_write_bytes", "atomic_write_text", "atomic_write_json", "atomic_path", "atomic_dir",
           "sha256_file"]


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix or path.suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        if tmp.exists():
            os.chmod(tmp, 0o666 & ~_umask())     # mkstemp makes 0600 files; give the usual mode
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def _strict(x):
    """NaN/inf → None (strict JSON), recursively; numpy scalars → Python numbers."""
    import math

    if isinstance(x, dict):
        return {k: _strict(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_strict(v) for v in x]
    if hasattr(x, "item") and not isinstance(x, (str, bytes)):
        try:
            x = x.item()
        except (ValueError, TypeError):
            return x
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def atomic_write_json(path: str | Path, obj) -> None:
    """Strict JSON (NaN written as null), sorted keys, written atomically."""
    atomic_write_text(path, json.dumps(_strict(obj), indent=2, sort_keys=True, ensure_ascii=False, allow_nan=False) + "\n")


@contextlib.contextmanager
def atomic_dir(path: str | Path, *, force: bool = False) -> Iterator[Path]:
    """Build a folder in a temporary sibling and move it to ``path`` when done.

    If ``path`` exists it is replaced only when ``force`` is true (else
    ``FileExistsError``).  On any exception the temporary folder is removed and
    ``path`` is left as it was.
    """
    path = Path(path)
    if path.exists() and not force:
        raise FileExistsError(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        yield tmp
        os.chmod(tmp, 0o777 & ~_umask())
        if path.exists():
            old = path.with_name(f".{path.name}.old")
            if old.exists():
                shutil.rmtree(old)
            os.replace(path, old)
            os.replace(tmp, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, path)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def sha256_file(path: str | Path, *, chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while True:
            b = f.read(chunk)
            if not b:
                break
            h.update(b)
    return h.hexdigest()


def read_manifest(path: str | Path, *, field: str, value: str, version: int, error, what: str) -> dict:
    """Read a JSON manifest and check its kind (``doc[field] == value``) and schema version.

    ``error`` is the :class:`~bayes_sfc.errors.InputError` subclass raised (one
    line naming ``path``) for a missing, unreadable, foreign or other-version file.
    """
    path = Path(path)
    if not path.is_file():
        raise error(path, f"{what} not found")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise error(path, f"corrupt manifest ({e.__class__.__name__})") from None
    if not isinstance(doc, dict) or doc.get(field) != value:
        raise error(path, f"not a {what}")
    if doc.get("schema_version") != version:
        raise error(path, f"schema version {doc.get('schema_version')!r} is not the supported {version}")
    return doc
