"""Many conversions from a script, on Dask (``bayes-sfc convert-batch``).

A *script* is a CSV with one line to convert per row::

    wav,textgrid,motion,attitude,samples,seed,actor
    takes/s01.wav,takes/s01.TextGrid,takes/s01.csv,doubtful,5,0,
    takes/s02.wav,takes/s02.TextGrid,,scandalized,3,7,female1

``wav``, ``textgrid`` and ``attitude`` (alias ``style``) are required; ``motion``,
``samples`` (default 5), ``seed`` (default 0), ``actor`` (default: a new speaker)
and ``name`` (the output folder's name; default ``<wav stem>_<attitude>_seed<seed>``)
are optional.  Relative paths are relative to the CSV's folder.

Each line becomes ``OUT/<name>/`` through :func:`bayes_sfc.synthesis.convert.convert`
(atomic: a failed line leaves nothing).  The lines run as tasks on a
:mod:`dask.distributed` cluster -- a :class:`~distributed.LocalCluster` of worker
processes by default, or the scheduler at ``scheduler`` -- and each worker loads
the model once (:func:`worker_model`, a per-process cache keyed by the model's
path and the sha256 of its ``model.json``, which itself records the sha256 of
every array file).

**Resumable**: a line whose output folder holds a ``manifest.json`` for the same
request (style, seed, samples, actor, input files) and whose files all match the
sha256 recorded there is skipped (checked before anything is submitted: a batch
that is complete starts no cluster).  **One bad line does not stop the batch**:
its error is recorded in the per-line table ``OUT/batch_report.json`` and the
other lines go on.
"""

from __future__ import annotations

import csv
import hashlib
import json
import logging
import os
import re
import threading
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from distributed import Client, LocalCluster, as_completed

from ..errors import BayesSfcError, InputError
from ..io import atomic_write_json, sha256_file
from ..models.store import load_model
from ..progress import bar
from .convert import convert

__all__ = ["BatchLine", "BatchResult", "read_script", "line_complete", "worker_model", "convert_line",
           "convert_batch", "REPORT_NAME", "REPORT_KIND"]

log = logging.getLogger(__name__)

REPORT_NAME = "batch_report.json"
#: How long to wait for an existing scheduler (``--scheduler``) to answer.
SCHEDULER_TIMEOUT = "20s"
REPORT_KIND = "bayes_sfc.batch_report"
_REQUIRED = ("wav", "textgrid", "attitude")
_KNOWN = ("name", "wav", "textgrid", "motion", "attitude", "style", "samples", "seed", "actor")


@dataclass(frozen=True)
class BatchLine:
    """One row of a batch script (paths resolved against the script's folder).

    ``problem`` is set (and the line reported as failed without running) when
    the row itself is unusable, e.g. a non-integer ``samples``.
    """

    row: int
    name: str
    wav: str
    textgrid: str
    motion: str | None
    style: str
    samples: int
    seed: int
    actor: str | None
    problem: str | None = None


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "line"


def read_script(path) -> list[BatchLine]:
    """Read a batch script (see the module docstring).

    Raises
    ------
    InputError
        For a missing or unreadable file, a missing required column or an empty
        script.  A bad row is not an error here: the line carries ``problem``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "s.csv").write_text("wav,textgrid,attitude,seed\\na.wav,a.TextGrid,ironic,3\\n")
    >>> [(l.name, l.samples, l.seed) for l in read_script(d / "s.csv")]
    [('a_ironic_seed3', 5, 3)]
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "batch script not found")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as e:
        raise InputError(path, f"batch script is not UTF-8 text (byte {e.start})") from None
    rows = list(csv.DictReader([ln for ln in text.splitlines() if ln.strip()]))
    header = [h.strip().lower() for h in (csv.DictReader(text.splitlines()).fieldnames or [])]
    if "style" in header and "attitude" not in header:
        header.append("attitude")
    missing = [c for c in _REQUIRED if c not in header]
    if missing:
        raise InputError(path, f"batch script lacks the column(s) {', '.join(missing)} "
                               f"(expected {', '.join(('wav', 'textgrid', 'motion', 'attitude', 'samples', 'seed', 'actor'))})")
    if not rows:
        raise InputError(path, "batch script lists no line")
    base = path.resolve().parent
    lines, seen = [], set()
    for k, raw in enumerate(rows, start=2):           # row 1 is the header
        line = _script_line(k, raw, base)
        if line.name in seen:
            line = replace(line, name=f"{line.name}_row{k}")
        seen.add(line.name)
        lines.append(line)
    return lines


def _script_line(k: int, raw: dict, base: Path) -> BatchLine:
    """Row ``k`` of a batch script as a :class:`BatchLine` (relative paths from ``base``; what is wrong
    with the row in ``problem``, the line kept)."""
    r = {(a or "").strip().lower(): (b or "").strip() if isinstance(b, str) else "" for a, b in raw.items()}
    style = r.get("attitude") or r.get("style") or ""
    problems = []

    def num(key, default):
        v = r.get(key, "")
        if v == "":
            return default
        try:
            return int(v)
        except ValueError:
            problems.append(f"{key} {v!r} is not an integer")
            return default

    samples, seed = num("samples", 5), num("seed", 0)
    if samples < 1:
        problems.append(f"samples must be at least 1, got {samples}")
    for key in _REQUIRED:
        if not (style if key == "attitude" else r.get(key)):
            problems.append(f"empty {key}")

    def res(v):
        return None if not v else str(p if (p := Path(v)).is_absolute() else base / p)

    name = _safe(r.get("name") or f"{Path(r.get('wav') or 'line').stem}_{style or 'style'}_seed{seed}")
    return BatchLine(row=k, name=name, wav=res(r.get("wav")) or "", textgrid=res(r.get("textgrid")) or "",
                     motion=res(r.get("motion")), style=style, samples=samples, seed=seed,
                     actor=r.get("actor") or None, problem=f"row {k}: " + "; ".join(problems) if problems else None)

def line_complete(out_dir, line: BatchLine, *, model_path=None) -> bool:
    """Whether ``out_dir`` already holds this line's finished conversion (same request, every hash right).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> line_complete(pathlib.Path(tempfile.mkdtemp()) / "nothing", BatchLine(2, "a", "a.wav", "a.TextGrid",
    ...               None, "ironic", 5, 0, None))
    False
    """
    out_dir = Path(out_dir)
    man = out_dir / "manifest.json"
    if not man.is_file():
        return False
    try:
        doc = json.loads(man.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False
    inp = doc.get("input") or {}
    want = {"kind": "bayes_sfc.conversion", "style": line.style, "seed": line.seed, "samples": line.samples}
    if any(doc.get(k) != v for k, v in want.items()):
        return False
    if line.actor is None and not str(doc.get("actor", "")).startswith("(new speaker"):
        return False
    if line.actor is not None and doc.get("actor") != line.actor:
        return False
    if inp.get("wav") != line.wav or inp.get("textgrid") != line.textgrid or inp.get("motion") != line.motion:
        return False
    if model_path is not None and (doc.get("model") or {}).get("path") != str(model_path):
        return False
    variants = doc.get("variants") or []
    if len(variants) != line.samples:
        return False
    for v in variants:
        for f, digest in (v.get("sha256") or {}).items():
            p = out_dir / f
            if not p.is_file() or sha256_file(p) != digest:
                return False
        if set(v.get("files") or []) - set(v.get("sha256") or {}):
            return False
    return (out_dir / "variants_f0.png").is_file()


# --- worker side ------------------------------------------------------------------------------------------

_MODELS: dict = {}
_MODELS_LOCK = threading.Lock()


def model_digest(model_path) -> str:
    """sha256 of the model's ``model.json`` (which records the sha256 of every array file)."""
    p = Path(model_path) / "model.json"
    return hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else ""


def worker_model(model_path, digest: str):
    """The model at ``model_path``, loaded once per process (cache keyed by path and digest)."""
    key = (str(Path(model_path).resolve()), digest)
    with _MODELS_LOCK:
        if key not in _MODELS:
            log.debug("loading model %s (%s)", model_path, digest[:12])
            _MODELS[key] = load_model(model_path)
        return _MODELS[key]


def convert_line(line: dict, *, model_path: str, digest: str, out_root: str, force: bool = False) -> dict:
    """Convert one script line (a :class:`BatchLine` as a dict) into ``out_root/<name>``; never raises.

    Returns a dict with ``status`` (``done``, ``skipped`` or ``failed``), ``error``
    (one line, for a failure), ``elapsed_s`` and a few figures of the conversion.
    """
    t0 = time.perf_counter()
    ln = BatchLine(**line)
    out = Path(out_root) / ln.name
    res = {"row": ln.row, "name": ln.name, "out": str(out), "status": "failed", "error": None}
    try:
        if ln.problem:
            raise InputError(None, ln.problem)
        if not force and line_complete(out, ln, model_path=model_path):
            res["status"] = "skipped"
        else:
            model = worker_model(model_path, digest)
            r = convert(model, wav=ln.wav, textgrid=ln.textgrid, motion=ln.motion, style=ln.style,
                        samples=ln.samples, seed=ln.seed, actor=ln.actor, out=out, force=True,
                        model_path=model_path, progress=False)
            rms = [v["measured"]["f0_rms_diff_st"] for v in r.manifest["variants"]
                   if v["measured"]["f0_rms_diff_st"] is not None]
            res.update(status="done", variants=len(r.manifest["variants"]),
                       f0_rms_diff_st=(sum(rms) / len(rms)) if rms else None)
    except BayesSfcError as e:
        res["error"] = str(e)
    except Exception as e:  # noqa: BLE001 -- one bad line must not stop the batch; it is reported
        res["error"] = f"{type(e).__name__}: {' '.join(str(e).split())}"
    res["elapsed_s"] = time.perf_counter() - t0
    return res


# --- client side ------------------------------------------------------------------------------------------

@dataclass
class BatchResult:
    out: Path
    report: dict
    lines: list = field(default_factory=list)

    @property
    def failed(self) -> list:
        return [r for r in self.lines if r["status"] == "failed"]

    @property
    def report_path(self) -> Path:
        return self.out / REPORT_NAME


def _client(scheduler, workers, processes):
    if scheduler:
        try:
            return Client(scheduler, timeout=SCHEDULER_TIMEOUT), None
        except (OSError, TimeoutError) as e:
            raise InputError(None, f"cannot reach the Dask scheduler {scheduler!r} ({e})") from None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=processes, dashboard_address=None,
                           silence_logs=logging.ERROR)
    return Client(cluster), cluster


def convert_batch(script, *, model, out, scheduler: str | None = None, workers: int | None = None,
                  processes: bool = True, force: bool = False, progress: bool = True, client=None) -> BatchResult:
    # over 60 lines: a 27-line docstring; the body (~40 lines) is checks, then named steps (_triage, _run_lines) and the report
    """Convert every line of ``script`` into ``out/<name>/`` on Dask; write ``out/batch_report.json``.

    Parameters
    ----------
    script : path of the CSV script (module docstring)
    model : path of the model folder (``bayes-sfc fit``)
    out : output folder (created; existing line folders are kept and checked)
    scheduler : address of a running ``dask.distributed`` scheduler, optional
    workers : number of local worker processes (default 2, at most the CPU count)
    processes : local workers as processes (True) or threads of this process
    force : re-do complete lines too
    progress : tqdm bar over the lines (stderr, terminals only)
    client : an existing :class:`distributed.Client` to use (tests, notebooks)

    Returns
    -------
    BatchResult
        ``.lines`` one dict per script line (status done/skipped/failed, error, out, elapsed_s).

    Examples
    --------
    >>> res = convert_batch("lines.csv", model="model", out="batch")      # doctest: +SKIP
    >>> [r["status"] for r in res.lines]                                  # doctest: +SKIP
    ['done', 'done', 'failed']
    """
    t0 = time.perf_counter()
    script = Path(script)
    lines = read_script(script)
    model_path = str(Path(model).resolve())
    load_model(model_path)                  # a bad model is one clear error before anything starts
    digest = model_digest(model_path)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(out, "output exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    results, todo = _triage(lines, out, model_path=model_path, force=force)
    log.info("%d lines in %s: %d to convert, %d already complete", len(lines), script, len(todo),
             sum(r["status"] == "skipped" for r in results.values()))
    n_workers = None
    if todo:
        own = cluster = None
        if client is None:
            n_workers = workers or max(1, min(2, os.cpu_count() or 1))
            own, cluster = _client(scheduler, n_workers, processes)
        try:
            results.update(_run_lines(client or own, todo, out, model_path=model_path, digest=digest, force=force,
                                      progress=progress))
        finally:
            if own is not None:
                own.close()
            if cluster is not None:
                cluster.close()
    rows = [results[ln.row] for ln in lines]
    elapsed = time.perf_counter() - t0
    counts = {s: sum(r["status"] == s for r in rows) for s in ("done", "skipped", "failed")}
    report = {"kind": REPORT_KIND, "script": str(script), "model": model_path, "model_sha256": digest,
              "out": str(out), "scheduler": scheduler or ("client" if client is not None else "LocalCluster"),
              "workers": n_workers, "lines": rows, "counts": counts, "elapsed_s": elapsed,
              "lines_per_minute": (60.0 * counts["done"] / elapsed) if elapsed > 0 and counts["done"] else None}
    atomic_write_json(out / REPORT_NAME, report)
    return BatchResult(out=out, report=report, lines=rows)


def _line_record(ln, out: Path, status: str, error, elapsed_s) -> dict:
    return {"row": ln.row, "name": ln.name, "out": str(out / ln.name), "status": status, "error": error,
            "elapsed_s": elapsed_s}


def _triage(lines, out: Path, *, model_path: str, force: bool) -> tuple[dict, list]:
    """Records of the lines settled without a worker (unusable rows: failed; complete ones: skipped)
    by row, and the lines left to convert."""
    results: dict[int, dict] = {}
    todo = []
    for ln in lines:
        if ln.problem is not None:          # an unusable row fails here, without a worker
            results[ln.row] = _line_record(ln, out, "failed", ln.problem, 0.0)
            log.warning("line %s (row %d) failed: %s", ln.name, ln.row, ln.problem)
        elif not force and line_complete(out / ln.name, ln, model_path=model_path):
            results[ln.row] = _line_record(ln, out, "skipped", None, 0.0)
        else:
            todo.append(ln)
    return results, todo


def _run_lines(client, todo, out: Path, *, model_path: str, digest: str, force: bool, progress: bool) -> dict:
    """Convert ``todo`` on ``client``'s workers; one record per line by row (a lost worker fails its line only)."""
    results: dict[int, dict] = {}
    futs = {client.submit(convert_line, asdict(ln), model_path=model_path, digest=digest, out_root=str(out),
                          force=force, pure=False, key=f"bayes_sfc-line-{ln.row}-{ln.name}-{time.time_ns()}"): ln
            for ln in todo}
    with bar(total=len(futs), desc="lines", unit="line", enabled=progress) as pbar:
        for f in as_completed(futs):
            ln = futs[f]
            try:
                r = f.result()
            except Exception as e:  # noqa: BLE001 -- a worker lost mid-line is that line's failure
                r = _line_record(ln, out, "failed", f"{type(e).__name__}: {' '.join(str(e).split())}", None)
            results[ln.row] = r
            pbar.update(1)
            if r["status"] == "failed":
                log.warning("line %s (row %d) failed: %s", ln.name, ln.row, r["error"])
    return results
