"""Atomic file output and hashing shared by every writer in the package.

Writers never leave a half-written file: data go to a temporary file in the
same folder, which is renamed over the target only once complete.
:func:`atomic_dir` does the same for a whole output folder.

Every output is also guarded against the hostile cases met in practice:

- the destination is checked first (:func:`check_output`): an empty name, a
  path below a regular file, or an existing output without ``force`` are one-line
  :class:`~bayes_sfc.errors.OutputError` s, before any work is done;
- an exclusive lock (``fcntl.flock`` on ``.NAME.bayes_sfc-lock`` beside the
  output) is held while the output is built, so a second run writing the same
  output fails with one line instead of silently replacing the first run's
  result; the existence check is repeated under the lock just before the rename;
- temporary names carry the tag ``bayes_sfc-tmp`` (``.NAME.XXXXXXXX.bayes_sfc-tmp``);
  stale ones, left by a killed run, are swept (under the lock) on the next run
  writing the same output;
- any ``OSError`` (disk full, read-only folder, permissions) or libsndfile
  error while writing becomes an :class:`~bayes_sfc.errors.OutputError` naming
  the output, and nothing is left behind;
- ``force`` replaces a folder, a regular file or a symbolic link (the link, not
  its target) without leaving the old one behind;
- outputs get the usual modes of new files and folders (``0o666`` / ``0o777``
  less the umask): the temporaries are created with those modes
  (:func:`new_temp_file`, :func:`new_temp_dir`), so the process umask is never
  read or changed.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import math
import os
import re
import secrets
import shutil
import stat
import sys
import tempfile
from pathlib import Path
from typing import Iterator

from .errors import BayesSfcError, OutputError

try:  # POSIX only; elsewhere outputs are not locked
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None

__all__ = ["atomic_write_bytes", "atomic_write_text", "atomic_write_json", "atomic_path", "atomic_dir",
           "atomic_files", "check_output", "probe_writable", "output_lock", "OutputExistsError", "TMP_TAG", "sha256_file",
           "save_figure", "jsonable", "json_text", "new_temp_file", "new_temp_dir", "new_file_mode"]

#: Tag of every temporary name this module makes (what the sweep of stale temporaries looks for).
TMP_TAG = "bayes_sfc-tmp"
LOCK_TAG = "bayes_sfc-lock"


class OutputExistsError(OutputError, FileExistsError):
    """The output exists and ``force`` was not given (also a ``FileExistsError``)."""

    def __init__(self, path, problem: str = "output exists; pass --force to replace it"):
        super().__init__(path, problem)

    def __str__(self) -> str:
        return self.message


def _reason(e: BaseException) -> str:
    if isinstance(e, OSError):
        return e.strerror or e.__class__.__name__
    return " ".join(str(e).split()) or e.__class__.__name__


def _is_write_error(e: BaseException) -> bool:
    """An ``OSError`` or soundfile's ``LibsndfileError`` (a ``RuntimeError``, not an ``OSError``)."""
    if isinstance(e, BayesSfcError):
        return False
    if isinstance(e, OSError):
        return True
    sf = sys.modules.get("soundfile")     # matched by class; soundfile is not imported for this
    return sf is not None and isinstance(e, getattr(sf, "SoundFileError", ()))


def check_output(path: str | Path, *, force: bool = False, what: str = "output", option: str = "--out") -> Path:
    """Check that ``path`` can become a new output, before any work is done.

    Parameters
    ----------
    path : str or Path
        The output (file or folder) to be written.
    force : bool
        An existing output may be replaced.
    what : str
        What the output is, for the message (``"output folder"`` ...).
    option : str
        The option that named it, for the message about an empty name.

    Returns
    -------
    Path

    Raises
    ------
    OutputError
        Empty name, ``.``/``..``, a path below something that is not a folder,
        or (:class:`OutputExistsError`) an existing output without ``force``.
    """
    if path is None or not str(path).strip():
        raise OutputError(None, f"{option}: empty path; give the name of the {what}")
    path = Path(path)
    if path.name in ("", ".", ".."):
        raise OutputError(path, f"{option} must name a new {what}, not {str(path)!r}")
    anc = path.parent
    while not os.path.lexists(anc) and anc != anc.parent:
        anc = anc.parent
    if os.path.lexists(anc) and not anc.is_dir():
        raise OutputError(anc, f"is not a folder, so it cannot hold the {what} {path}")
    if os.path.lexists(path) and not force:
        raise OutputExistsError(path, f"{what} exists; pass --force to replace it")
    return path


def probe_writable(path: str | Path) -> Path:
    """Check that the output ``path`` could be written, before any work is done.

    Creates (and removes) an empty temporary file in the nearest existing folder
    at or above ``path``'s parent (or in ``path`` itself when it is a folder):
    a read-only folder, a full inode table or missing permissions are then an
    :class:`OutputError` now rather than after the work.
    """
    path = Path(path)
    anc = path if path.is_dir() else path.parent
    while not os.path.lexists(anc) and anc != anc.parent:
        anc = anc.parent
    try:
        fd, probe = tempfile.mkstemp(prefix=".bayes_sfc-probe.", suffix=f".{TMP_TAG}", dir=anc)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise OutputError(path, f"cannot be written ({_reason(e)})") from None
    return path


def _mkparent(path: Path) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(path.parent, f"cannot create the folder ({_reason(e)})") from None


@contextlib.contextmanager
def output_lock(path: str | Path) -> Iterator[None]:
    """Hold an exclusive lock on the output ``path`` (non-blocking).

    The lock is ``fcntl.flock`` on ``.NAME.bayes_sfc-lock`` beside ``path``; the
    lock file is removed on release.  Raises :class:`OutputError` when another
    process holds it.
    """
    path = Path(path)
    if fcntl is None:  # pragma: no cover
        yield
        return
    lock = path.parent / f".{path.name}.{LOCK_TAG}"
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as e:
            raise OutputError(path.parent, f"cannot write in this folder ({_reason(e)})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise OutputError(path, "another bayes-sfc run is writing this output now; "
                                    "wait for it to finish or choose another output") from None
        except OSError:                  # a file system without locks (ENOLCK ...): go on unlocked
            break
        # the previous holder may have removed the file between our open and flock: retry on the new one
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(lock))
        except OSError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        yield
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock)
        os.close(fd)


def _stale_re(name: str) -> re.Pattern:
    n = re.escape(name)
    return re.compile(rf"^\.{n}\.[a-z0-9_]{{8}}(\.old)?\.{TMP_TAG}(\.[^.]+)?$|^\.{n}\.[a-z0-9_]{{8}}$|^\.{n}\.old$")


def sweep_stale(path: str | Path) -> list[str]:
    """Remove the temporaries of ``path`` left by a killed run (call it holding :func:`output_lock`).

    Only names of this module's making are removed: ``.NAME.XXXXXXXX.bayes_sfc-tmp[.ext]``,
    ``.NAME.XXXXXXXX.old.bayes_sfc-tmp`` and the older ``.NAME.XXXXXXXX`` folders and ``.NAME.old``.
    Returns the names removed.
    """
    path = Path(path)
    pat = _stale_re(path.name)
    gone = []
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return gone
    for e in entries:
        if not pat.match(e.name):
            continue
        legacy = not e.name.endswith(TMP_TAG) and TMP_TAG not in e.name
        if legacy and not e.is_dir(follow_symlinks=False):
            continue
        if _remove(Path(e.path)):
            gone.append(e.name)
    return gone


def _remove(p: Path) -> bool:
    """Remove a file, a symbolic link (not its target) or a folder (also read-only ones). True when gone."""
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        return True
    except OSError:
        return False
    if not stat.S_ISDIR(st.st_mode):
        with contextlib.suppress(OSError):
            os.unlink(p)
        return not os.path.lexists(p)

    def onexc(func, name, exc):     # a read-only folder inside: make it writable and retry once
        with contextlib.suppress(OSError):
            os.chmod(os.path.dirname(name), 0o700)
            func(name)

    with contextlib.suppress(OSError):
        os.chmod(p, 0o700)
    shutil.rmtree(p, onexc=onexc)
    return not os.path.lexists(p)


def _token() -> str:
    return secrets.token_hex(4)


def _replace(tmp: Path, path: Path) -> None:
    """Move ``tmp`` onto ``path``, replacing whatever is there (folder, file or link) without leaving it behind."""
    if not os.path.lexists(path):
        os.rename(tmp, path)
        return
    old = path.with_name(f".{path.name}.{_token()}.old.{TMP_TAG}")
    os.rename(path, old)
    try:
        os.rename(tmp, path)
    except OSError:
        with contextlib.suppress(OSError):
            os.rename(old, path)
        raise
    _remove(old)       # if even that fails, the next run's sweep removes it


def _fresh_name(folder: Path, prefix: str, suffix: str, make) -> Path:
    """``make(path)`` on a new name ``PREFIX + 8 random characters + SUFFIX`` in ``folder`` (retried on a clash)."""
    for _ in range(100):
        p = folder / f"{prefix}{_token()}{suffix}"
        try:
            make(p)
        except FileExistsError:
            continue
        return p
    raise FileExistsError(errno.EEXIST, "no free temporary name", str(folder / prefix))


def _create_file(p: Path) -> None:
    # mode 0o666 less the process umask, applied by the kernel (as open() gives it): no umask to read or set
    os.close(os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o666))


def new_temp_file(folder: str | Path, prefix: str, suffix: str) -> Path:
    """Create an empty file with a fresh name in ``folder``, with the usual mode of a new file.

    Unlike :func:`tempfile.mkstemp` (always ``0o600``), the file gets ``0o666`` less the
    process umask, as ``open(path, "w")`` would; the umask itself is neither read nor changed.
    """
    return _fresh_name(Path(folder), prefix, suffix, _create_file)


def new_temp_dir(folder: str | Path, prefix: str, suffix: str) -> Path:
    """Create an empty folder with a fresh name in ``folder``, with the usual mode (``0o777`` less the umask)."""
    return _fresh_name(Path(folder), prefix, suffix, lambda p: os.mkdir(p, 0o777))


def new_file_mode(folder: str | Path) -> int:
    """The permission bits a new file in ``folder`` gets (``0o666`` less the umask), read from a probe file."""
    probe = new_temp_file(folder, ".bayes_sfc-mode.", f".{TMP_TAG}")
    try:
        return stat.S_IMODE(os.stat(probe).st_mode)
    finally:
        with contextlib.suppress(OSError):
            os.unlink(probe)


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    The temporary file exists (empty) when yielded, with the usual mode of a new
    file (:func:`new_temp_file`); if the writer replaced it by a file of another
    mode, that mode is set back before the rename.  Write errors (``OSError``,
    libsndfile) become an :class:`OutputError` naming ``path``.
    """
    path = check_output(path, force=True, what="output file")
    _mkparent(path)
    with output_lock(path):
        sweep_stale(path)
        try:
            tmp = new_temp_file(path.parent, f".{path.name}.", f".{TMP_TAG}{suffix or path.suffix}")
            mode = stat.S_IMODE(os.stat(tmp).st_mode)
        except OSError as e:
            raise OutputError(path, f"cannot write the file ({_reason(e)})") from None
        try:
            yield tmp
            if tmp.exists() and stat.S_IMODE(os.stat(tmp).st_mode) != mode:
                os.chmod(tmp, mode)
            if path.is_dir() and not path.is_symlink():
                raise OutputError(path, "is a folder; cannot replace it with a file")
            os.replace(tmp, path)
        except BaseException as e:
            if _is_write_error(e):
                raise OutputError(path, f"cannot write the file ({_reason(e)}); nothing was written") from None
            raise
        finally:
            if os.path.lexists(tmp):
                _remove(tmp)


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def jsonable(x, *, nan: str = "null", decimals: int | None = None, digits: int | None = None,
             str_keys: bool = True):
    # over 60 lines: a 29-line docstring (every type it converts, with Examples); the body (~35 lines) is one case per type
    """A JSON-ready copy of ``x``: the package's one sanitiser for everything it writes as JSON.

    Recursively: dicts, lists and tuples (→ lists), numpy arrays (→ nested lists),
    numpy scalars and other objects with ``.item()`` (→ Python numbers), numpy booleans.

    Parameters
    ----------
    nan : {"null", "keep"}
        Non-finite floats become ``None`` (strict JSON; the default) or are kept
        (for ``allow_nan`` JSON such as model manifests).
    decimals : int, optional
        Round floats to this many decimals (``-0.0`` written as ``0.0``).
    digits : int, optional
        Round floats to this many significant digits.
    str_keys : bool
        Every dict key becomes ``str(key)`` (the default), so that ``sort_keys``
        orders them as strings; when false only keys JSON cannot take (numpy
        integers ...) are, and integer keys sort as numbers.

    Examples
    --------
    >>> import numpy as np
    >>> jsonable({"a": np.float32(0.5), np.int64(2): [np.nan, np.bool_(True)]})
    {'a': 0.5, '2': [None, True]}
    >>> jsonable([1.23456789, -1e-9], decimals=6), jsonable(123.456, digits=2)
    ([1.234568, 0.0], 120.0)
    """
    def go(v):
        if isinstance(v, dict):
            return {(str(k) if str_keys or not (isinstance(k, (str, int, float, bool)) or k is None) else k): go(w)
                    for k, w in v.items()}
        if isinstance(v, (list, tuple)):
            return [go(w) for w in v]
        if ndarray is not None and isinstance(v, ndarray):      # whole arrays, even of one element
            return go(v.tolist())
        if isinstance(v, bool):
            return v
        if isinstance(v, int):
            return int(v)
        if isinstance(v, float):
            f = float(v)
            if not math.isfinite(f):
                return None if nan == "null" else f
            if decimals is not None:
                f = round(f, decimals)
                f = 0.0 if f == 0 else f
            if digits:
                f = float(f"{f:.{digits}g}")
            return f
        if hasattr(v, "item") and not isinstance(v, (str, bytes)):
            try:
                w = v.item()
            except (ValueError, TypeError):           # an array of another library (JAX ...)
                return go(v.tolist()) if hasattr(v, "tolist") else v
            return go(w)
        return v

    if nan not in ("null", "keep"):
        raise ValueError(f"nan must be 'null' or 'keep', not {nan!r}")
    ndarray = getattr(sys.modules.get("numpy"), "ndarray", None)     # no array without numpy imported
    return go(x)


def json_text(obj) -> str:
    """Strict JSON (NaN written as null), sorted keys, indented, with a final newline."""
    return json.dumps(jsonable(obj, str_keys=False), indent=2, sort_keys=True, ensure_ascii=False, allow_nan=False) + "\n"


def atomic_write_json(path: str | Path, obj) -> None:
    """Strict JSON (NaN written as null), sorted keys, written atomically."""
    atomic_write_text(path, json_text(obj))


@contextlib.contextmanager
def atomic_dir(path: str | Path, *, force: bool = False, what: str = "output") -> Iterator[Path]:
    """Build a folder in a temporary sibling and move it to ``path`` when done.

    If ``path`` exists it is replaced only when ``force`` is true (else
    :class:`OutputExistsError`, which is also a ``FileExistsError``).  The
    output is locked while it is built (:func:`output_lock`), stale temporaries
    of earlier killed runs are swept, and the existence check is repeated just
    before the final rename.  On any exception (or signal turned into one) the
    temporary folder is removed and ``path`` is left as it was; write errors
    become an :class:`OutputError` naming ``path``.
    """
    path = check_output(path, force=force, what=what)
    _mkparent(path)
    with output_lock(path):
        sweep_stale(path)
        if os.path.lexists(path) and not force:
            raise OutputExistsError(path, f"{what} exists; pass --force to replace it")
        try:
            tmp = new_temp_dir(path.parent, f".{path.name}.", f".{TMP_TAG}")     # the usual mode, not mkdtemp's 0o700
        except OSError as e:
            raise OutputError(path, f"cannot write the {what} ({_reason(e)})") from None
        try:
            yield tmp
            if os.path.lexists(path) and not force:       # made meanwhile by a writer that took no lock
                raise OutputExistsError(path, f"{what} appeared while this run was writing it; "
                                              "pass --force to replace it")
            _replace(tmp, path)
        except BaseException as e:
            if _is_write_error(e):
                raise OutputError(path, f"cannot write the {what} ({_reason(e)}); nothing was written") from None
            raise
        finally:
            if os.path.lexists(tmp):
                _remove(tmp)


@contextlib.contextmanager
def atomic_files(folder: str | Path, names) -> Iterator[Path]:
    """Write several files into an existing (or new) ``folder``: all of them or none.

    Yields a temporary staging folder inside ``folder``; the caller writes each
    of ``names`` there.  Only when every one is complete are they renamed into
    ``folder`` (renames within one file system do not fail for lack of space),
    so an error never leaves some written and others not.  Each name is locked
    (:func:`output_lock`) meanwhile.
    """
    folder = Path(folder)
    names = list(names)
    check_output(folder, force=True, what="output folder")
    for n in names:
        check_output(folder / n, force=True, what="output file")
        if (folder / n).is_dir() and not (folder / n).is_symlink():
            raise OutputError(folder / n, "is a folder; cannot replace it with a file")
    _mkparent(folder / names[0])
    with contextlib.ExitStack() as locks:
        for n in sorted(names):
            locks.enter_context(output_lock(folder / n))
            sweep_stale(folder / n)
        try:
            stage = Path(tempfile.mkdtemp(prefix=f".{names[0]}.", suffix=f".{TMP_TAG}", dir=folder))
            mode = new_file_mode(stage)
        except OSError as e:
            raise OutputError(folder, f"cannot write in this folder ({_reason(e)})") from None
        try:
            yield stage
            missing = [n for n in names if not (stage / n).is_file()]
            if missing:
                raise OutputError(folder / missing[0], "was not written")
            for n in names:
                if stat.S_IMODE(os.stat(stage / n).st_mode) != mode:
                    os.chmod(stage / n, mode)
            for n in names:
                os.replace(stage / n, folder / n)
        except BaseException as e:
            if _is_write_error(e):
                raise OutputError(folder, f"cannot write {', '.join(names)} ({_reason(e)}); "
                                          "none of them was written") from None
            raise
        finally:
            if os.path.lexists(stage):
                _remove(stage)


def sha256_file(path: str | Path, *, chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while True:
            b = f.read(chunk)
            if not b:
                break
            h.update(b)
    return h.hexdigest()


def sha256_json(doc: dict, *, field: str) -> str:
    """sha256 of ``doc`` without ``field`` (canonical JSON: sorted keys, no spaces), for self-checksummed manifests."""
    body = {k: v for k, v in doc.items() if k != field}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                                     allow_nan=True).encode("ascii")).hexdigest()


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
    except OSError as e:
        raise error(path, f"unreadable manifest ({_reason(e)})") from None
    if not isinstance(doc, dict) or doc.get(field) != value:
        raise error(path, f"not a {what}")
    if doc.get("schema_version") != version:
        raise error(path, f"schema version {doc.get('schema_version')!r} is not the supported {version}")
    return doc


def save_figure(fig, path: str | Path, *, dpi: int = 110) -> Path:
    """Save ``fig`` atomically (PNG unless the suffix says otherwise) and close it (if pyplot manages it)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png", metadata={"Software": None}
                    if path.suffix in ("", ".png") else None)
    if "matplotlib.pyplot" in sys.modules:      # a figure made without pyplot needs no closing
        sys.modules["matplotlib.pyplot"].close(fig)
    return path
