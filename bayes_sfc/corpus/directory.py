"""A plain directory corpus: wav + TextGrid (+ motion CSV) and a small manifest.

The manifest is ``manifest.csv`` or ``manifest.toml`` in the folder (or the path
given).  CSV columns, one row per take (paths relative to the manifest)::

    audio,textgrid,actor,style,sentence,take,motion
    a1_s01_neutral.wav,a1_s01_neutral.TextGrid,a1,neutral,s01,1,a1_s01_neutral.csv

``motion`` and ``take`` are optional (take defaults to ``"1"``); an ``id`` column
may name the utterance (default: the audio file's stem).  In TOML, the same keys
go in ``[[utterance]]`` tables, and an optional ``[corpus]`` table may set
``name``, ``neutral_style``, ``inventory`` and tier names (``phone_tier`` ...)::

    [corpus]
    name = "my-corpus"
    neutral_style = "neutral"

    [[utterance]]
    audio = "a1_s01_neutral.wav"
    textgrid = "a1_s01_neutral.TextGrid"
    actor = "a1"
    style = "neutral"
    sentence = "s01"
"""

from __future__ import annotations

import csv
import io
import tomllib
from pathlib import Path

from ..errors import InputError, ManifestError
from ..io import atomic_write_text
from ..progress import bar
from .assemble import utterance_from_textgrid
from .model import Corpus

__all__ = ["read_directory_corpus", "find_manifest", "write_manifest_csv"]

REQUIRED = ("audio", "textgrid", "actor", "style", "sentence")


def find_manifest(path: str | Path) -> Path:
    path = Path(path)
    if path.is_file():
        return path
    if not path.exists():
        raise ManifestError(path, "corpus folder not found")
    for name in ("manifest.toml", "manifest.csv"):
        if (path / name).is_file():
            return path / name
    raise ManifestError(path, "no manifest.csv or manifest.toml in the corpus folder")


def _read_rows(man: Path) -> tuple[list[dict], dict]:
    try:
        text = man.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise ManifestError(man, f"manifest is not UTF-8 text (byte {e.start})") from None
    if man.suffix.lower() == ".toml":
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise ManifestError(man, f"invalid TOML ({e})") from None
        rows = doc.get("utterance", [])
        if not isinstance(rows, list):
            raise ManifestError(man, "[[utterance]] must be an array of tables")
        return [dict(r) for r in rows], dict(doc.get("corpus", {}))
    reader = csv.DictReader(text.splitlines())
    if reader.fieldnames is None:
        raise ManifestError(man, "manifest is empty")
    missing = [c for c in REQUIRED if c not in reader.fieldnames]
    if missing:
        raise ManifestError(man, f"manifest lacks column(s) {', '.join(missing)}")
    return [dict(r) for r in reader], {}


def read_directory_corpus(path: str | Path, *, inventory: str = "auto", neutral_style: str | None = None,
                          progress: bool = False, strict: bool = True) -> Corpus:
    """Read every take listed in the folder's manifest.

    Raises
    ------
    ManifestError
        Malformed manifest, missing columns, or a row naming a file that does not exist.
    AudioError, AlignmentError, InventoryError
        From the takes themselves.
    """
    man = find_manifest(path)
    rows, meta = _read_rows(man)
    if not rows:
        raise ManifestError(man, "manifest lists no utterances")
    base = man.parent
    utts = []
    it = rows
    if progress:
        it = bar(rows, desc="reading corpus", unit="take")
    for k, row in enumerate(it, 1):
        for c in REQUIRED:
            if not str(row.get(c) or "").strip():
                raise ManifestError(man, f"row {k}: empty {c!r}")
        files = {}
        for c in ("audio", "textgrid", "motion"):
            v = str(row.get(c) or "").strip()
            if v:
                p = (base / v).resolve() if not Path(v).is_absolute() else Path(v)
                if not p.is_file():
                    raise ManifestError(man, f"row {k}: {c} file {v!r} does not exist")
                files[c] = p
        uid = str(row.get("id") or files["audio"].stem).strip()
        utts.append(utterance_from_textgrid(
            id=uid, actor=str(row["actor"]).strip(), style=str(row["style"]).strip(),
            sentence=str(row["sentence"]).strip(), take=str(row.get("take") or "1").strip(),
            audio=files["audio"], textgrid=files["textgrid"], motion=files.get("motion"),
            inventory=meta.get("inventory", inventory), phone_tier=meta.get("phone_tier"),
            word_tier=meta.get("word_tier"), syllable_tier=meta.get("syllable_tier"), strict=strict))
    try:
        return Corpus(utts, name=str(meta.get("name", base.name)),
                      neutral_style=neutral_style or str(meta.get("neutral_style", "neutral")))
    except InputError as e:
        raise ManifestError(man, e.problem) from None


def write_manifest_csv(path: str | Path, rows: list[dict]) -> None:
    """Write a CSV manifest (atomically) from dicts with the manifest's keys."""
    cols = ["id", "audio", "textgrid", "actor", "style", "sentence", "take", "motion"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({c: r.get(c, "") or "" for c in cols})
    atomic_write_text(path, buf.getvalue())
