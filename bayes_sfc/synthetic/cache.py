"""Where the default embedded corpus lives, and generating it there once."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from .. import __version__
from .generate import generate_corpus

__all__ = ["cache_root", "default_corpus_dir", "ensure_corpus"]


def cache_root() -> Path:
    """``$BAYES_SFC_CACHE`` if set, else ``~/.cache/bayes_sfc``."""
    env = os.environ.get("BAYES_SFC_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "bayes_sfc"


def default_corpus_dir(seed: int = 0, *, voice_quality: bool = False) -> Path:
    """Cache folder of the default synthetic corpus for ``seed`` (need not exist yet); ``voice_quality``: of
    the corpus with voice-quality prototypes (:func:`~bayes_sfc.synthetic.generate.generate_corpus`)."""
    return cache_root() / f"synthetic-corpus-v{__version__}-seed{int(seed)}{'-vq' if voice_quality else ''}"


def _complete(path: Path) -> bool:
    return (path / "manifest.csv").is_file() and (path / "prototypes.json").is_file()


@contextlib.contextmanager
def _lock(path: Path):
    """An exclusive advisory lock on ``path`` (no-op where fcntl is missing)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        # lazy: fcntl exists on POSIX only (the lock is skipped elsewhere)
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield
        return
    with open(path, "a") as f:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


def ensure_corpus(seed: int = 0, *, progress: bool = False, voice_quality: bool = False) -> Path:
    """The default corpus for ``seed`` (with voice-quality prototypes if ``voice_quality``), generated into the
    cache if absent.

    Safe when several processes call it at once: they take turns on a lock
    file beside the folder, and the folder is written atomically.
    """
    out = default_corpus_dir(seed, voice_quality=voice_quality)
    if _complete(out):
        return out
    with _lock(out.with_name(f".{out.name}.lock")):
        if not _complete(out):
            generate_corpus(out, seed=seed, force=out.exists(), progress=progress, voice_quality=voice_quality)
    return out
