"""A static audition page for one or many conversions (``bayes-sfc audition DIR [DIR ...] --out PAGE_DIR``).

``PAGE_DIR`` is self-contained (relative links only; open ``index.html`` from
disk, no server)::

    PAGE_DIR/
      index.html            per line: facts of the manifest (style, speaker, seed, method, input),
                            the neutral input and every variant as audio players, each variant's
                            2-D face preview (MP4 with its audio) where the conversion has motion,
                            the measured f0 fidelity, and the f0 figure (variants over the posterior band)
      abx.html              the blind A/B/X test: no labels, neutral file names; the listener's
                            answers are offered for download as JSON (Blob + download link)
      abx_key.json          which stimulus each A, B and X is (not read by the pages)
      lines/NN_<name>/      copies of the audio (input.wav, variant_XX.wav), the previews
                            (variant_XX.mp4 + poster PNG) and variants_f0.png
      abx/tNN_{A,B,X}.wav   the trials' stimuli

**A/B/X trials** (drawn with ``seed``): for every variant, the neutral input
against that variant; and for lines converted from the same input into
different styles, their first variants against each other.  In each trial the
order of A and B and whether X repeats A or B are random.
:func:`score_abx` scores a returned answers file against the key.

The page is written with :mod:`jinja2` templates shipped in
``bayes_sfc/audition/templates``; plain JavaScript, no framework.  Each media
element records its duration in the DOM once its metadata are loaded
(``data-duration``; the browser test reads them back).  The folder is written
atomically (:func:`bayes_sfc.io.atomic_dir`).
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import jinja2
import numpy as np
from PIL import Image
from scipy.stats import binom

from .. import __version__
from ..errors import InputError, OutputError
from ..io import atomic_dir, atomic_write_json
from ..progress import bar
from ..render.video import load_motion, render_frames, render_video

__all__ = ["ConversionFolder", "read_conversion", "build_audition", "AuditionResult", "score_abx",
           "ABX_KEY", "ABX_ANSWERS"]

log = logging.getLogger(__name__)

ABX_KEY = "bayes_sfc.abx_key"
ABX_ANSWERS = "bayes_sfc.abx_answers"


@dataclass
class ConversionFolder:
    path: Path
    manifest: dict
    input_wav: Path | None          # the neutral input, when it can still be found
    input_motion: Path | None


def _find(p: str | None, base: Path) -> Path | None:
    if not p:
        return None
    q = Path(p)
    for cand in ([q] if q.is_absolute() else [q, base / q, base.parent / q]):
        if cand.is_file():
            return cand
    return None


def read_conversion(path) -> ConversionFolder:
    """Check that ``path`` is a ``bayes-sfc convert`` output folder and read its manifest.

    Raises
    ------
    InputError
        One line naming the folder: not a folder, no or a foreign ``manifest.json``,
        or a variant file it lists is missing.

    Examples
    --------
    >>> read_conversion("/nonexistent")
    Traceback (most recent call last):
    ...
    bayes_sfc.errors.InputError: /nonexistent: conversion folder not found
    """
    path = Path(path)
    if not path.is_dir():
        raise InputError(path, "conversion folder not found")
    man = path / "manifest.json"
    if not man.is_file():
        raise InputError(path, "not a conversion folder (no manifest.json written by bayes-sfc convert)")
    try:
        doc = json.loads(man.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputError(man, f"corrupt manifest ({e.__class__.__name__})") from None
    if not isinstance(doc, dict) or doc.get("kind") != "bayes_sfc.conversion" or not doc.get("variants"):
        raise InputError(man, "not the manifest of a bayes-sfc convert output (kind bayes_sfc.conversion)")
    for v in doc["variants"]:
        for f in v.get("files", []):
            if not (path / f).is_file():
                raise InputError(path / f, f"listed in {man.name} but missing")
    inp = doc.get("input") or {}
    return ConversionFolder(path=path, manifest=doc, input_wav=_find(inp.get("wav"), path),
                            input_motion=_find(inp.get("motion"), path))


@dataclass
class AuditionResult:
    out: Path
    lines: int
    variants: int
    videos: int
    trials: int
    files: list = field(default_factory=list)


def _fmt(x, spec=".2f") -> str:
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def _poster(motion_csv: Path, png: Path, *, width: int) -> None:
    m, _ = load_motion(motion_csv)
    frame = render_frames(m, [0.0], width=width)[0]
    Image.fromarray(frame).save(png)


def _video(motion_csv: Path, audio: Path | None, mp4: Path, *, width: int) -> None:
    render_video(motion_csv, mp4, audio=audio, width=width, progress=False)


def _trials(lines: list[dict], *, seed: int) -> list[dict]:
    """(A, B, X) trials: input vs each variant; same input, different styles: first variants against each other."""
    rng = np.random.default_rng(seed)
    pairs = []
    for ln in lines:
        if ln["input_src"] is None:
            continue
        for v in ln["variants"]:
            pairs.append(({"line": ln["title"], "stimulus": "neutral input", "style": "neutral",
                           "src": ln["input_src"]},
                          {"line": ln["title"], "stimulus": v["name"], "style": ln["style"], "src": v["src"]}))
    for i, a in enumerate(lines):
        for b in lines[i + 1:]:
            if a["input_key"] == b["input_key"] and a["style"] != b["style"]:
                va, vb = a["variants"][0], b["variants"][0]
                pairs.append(({"line": a["title"], "stimulus": va["name"], "style": a["style"], "src": va["src"]},
                              {"line": b["title"], "stimulus": vb["name"], "style": b["style"], "src": vb["src"]}))
    trials = []
    for k, (p, q) in enumerate(pairs, start=1):
        if rng.random() < 0.5:
            p, q = q, p
        x = "A" if rng.random() < 0.5 else "B"
        trials.append({"id": f"t{k:02d}", "A": p, "B": q, "X": x})
    return trials


def build_audition(dirs, out, *, seed: int = 0, force: bool = False, video: bool = True, width: int = 200,
                   progress: bool = False) -> AuditionResult:
    # over 60 lines: a 27-line docstring; the body (~35 lines) is the checks and named steps
    """Write the audition page of the conversion folders ``dirs`` into the folder ``out``.

    Parameters
    ----------
    dirs : list of paths
        Output folders of ``bayes-sfc convert`` (each checked by :func:`read_conversion`).
    out : path
        The page's folder (must not exist unless ``force``).
    seed : int
        Seed of the A/B/X trial order.
    video : bool
        Render each variant's face preview where the conversion has motion.
    width : int
        Width of a face preview in pixels.

    Returns
    -------
    AuditionResult

    Examples
    --------
    >>> r = build_audition(["convert_doubtful", "convert_scandalized"], "audition")   # doctest: +SKIP
    >>> r.lines, r.variants, r.trials                                                    # doctest: +SKIP
    (2, 10, 11)
    """
    dirs = [Path(d) for d in dirs]
    if not dirs:
        raise InputError(None, "no conversion folder given")
    convs = [read_conversion(d) for d in dirs]
    out = Path(out)
    if out.exists() and not force:
        raise OutputError(out, "output folder exists; pass --force to replace it")
    if any(out.resolve() == c.path.resolve() for c in convs):
        raise OutputError(out, "the page folder cannot be one of the conversion folders")
    env = jinja2.Environment(loader=jinja2.PackageLoader("bayes_sfc.audition", "templates"),
                             autoescape=jinja2.select_autoescape(["html", "j2"]), undefined=jinja2.StrictUndefined,
                             keep_trailing_newline=True)
    n_jobs = sum(len(c.manifest["variants"]) + 1 for c in convs)
    lines, n_videos = [], 0
    try:
        with atomic_dir(out, force=force) as tmp, bar(total=n_jobs, desc="audition", unit="file",
                                                      enabled=progress) as pbar:
            for i, c in enumerate(convs, start=1):
                line, nv = _write_line(c, i, tmp, video=video, width=width, pbar=pbar)
                lines.append(line)
                n_videos += nv
            trials = _trials(lines, seed=seed)
            page_trials, page_id = _write_abx(tmp, trials, seed=seed)
            n_var = sum(len(ln["variants"]) for ln in lines)
            _write_pages(env, tmp, lines, trials, page_trials, page_id)
    except FileExistsError:
        raise OutputError(out, "output folder exists; pass --force to replace it") from None
    except OSError as e:
        raise OutputError(out, f"could not write the page ({e.strerror or e}); nothing was written") from None
    files = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    log.info("wrote %s: %d lines, %d variants, %d previews, %d A/B/X trials", out, len(lines), n_var, n_videos,
             len(trials))
    return AuditionResult(out=out, lines=len(lines), variants=n_var, videos=n_videos, trials=len(trials), files=files)


def _line_record(c, rel: str) -> dict:
    """The page's record of conversion ``c`` (its settings and input, read from the manifest), files not yet set."""
    m = c.manifest
    intensity = m.get("intensity")
    return {"title": c.path.resolve().name, "style": m.get("style"), "method": m.get("method", "bayes"),
            "intensity": 1.0 if intensity is None else float(intensity),
            "blend": [(k, float(w)) for k, w in (m.get("blend") or {}).items()],
            "process_draws": m.get("process_draws"), "actor": m.get("actor"), "seed": m.get("seed"),
            "n_syllables": m["input"].get("n_syllables"),
            "syllables": " ".join(m["input"].get("syllables") or []),
            "input_duration": m["input"].get("duration_s") or 0.0,
            "register_hz": m["input"].get("register_hz") or 0.0,
            "model": (m.get("model") or {}).get("path") or "n/a",
            "input_audio": None, "input_video": None, "input_poster": None, "input_src": None,
            "input_missing": m["input"].get("wav"),
            "input_key": str(c.input_wav.resolve()) if c.input_wav else f"missing:{m['input'].get('wav')}",
            "figure": None, "variants": []}


def _write_line(c, i: int, tmp: Path, *, video: bool, width: int, pbar) -> tuple[dict, int]:
    """Copy conversion ``c`` (line ``i``) into ``tmp/lines/``: (its record for the page, face previews written)."""
    m = c.manifest
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", c.path.resolve().name).strip("._") or "line"
    rel = f"lines/{i:02d}_{safe}"         # a plain name: links need no URL escaping
    dst = tmp / rel
    dst.mkdir(parents=True)
    line = _line_record(c, rel)
    n_videos = 0
    if c.input_wav is not None:
        shutil.copyfile(c.input_wav, dst / "input.wav")
        line["input_audio"] = line["input_src"] = f"{rel}/input.wav"
        if video and c.input_motion is not None:
            _video(c.input_motion, c.input_wav, dst / "input.mp4", width=width)
            _poster(c.input_motion, dst / "input.png", width=width)
            line["input_video"], line["input_poster"] = f"{rel}/input.mp4", f"{rel}/input.png"
            n_videos += 1
    else:
        log.warning("%s: the neutral input %s is not found; the page leaves it out", c.path,
                    m["input"].get("wav"))
    pbar.update(1)
    if (c.path / "variants_f0.png").is_file():
        shutil.copyfile(c.path / "variants_f0.png", dst / "variants_f0.png")
        line["figure"] = f"{rel}/variants_f0.png"
    rms = []
    for v in m["variants"]:
        item, r = _write_variant(c, v, dst, rel, video=video, width=width)
        if r is not None:
            rms.append(r)
        n_videos += item["video"] is not None
        line["variants"].append(item)
        pbar.update(1)
    line["mean_rms"] = _fmt(sum(rms) / len(rms)) if rms else "n/a"
    return line, n_videos


def _write_variant(c, v: dict, dst: Path, rel: str, *, video: bool, width: int):
    """Copy variant ``v`` of conversion ``c`` into ``dst`` (plus its face preview): (its page record, f0 RMS or None)."""
    name = v["name"]
    shutil.copyfile(c.path / f"{name}.wav", dst / f"{name}.wav")
    meas = v.get("measured") or {}
    r = meas.get("f0_rms_diff_st")
    item = {"name": name, "audio": f"{rel}/{name}.wav", "src": f"{rel}/{name}.wav",
            "total_s": (v.get("durations") or {}).get("total_s") or 0.0, "rms": _fmt(r),
            "draw": v.get("posterior_draw"), "clipped": v.get("clipped_samples") or 0,
            "gain": None if not v.get("output_gain_db") else _fmt(v["output_gain_db"], ".1f"),
            "video": None, "poster": None}
    csv = c.path / f"{name}.csv"
    if video and csv.is_file():
        _video(csv, c.path / f"{name}.wav", dst / f"{name}.mp4", width=width)
        _poster(csv, dst / f"{name}.png", width=width)
        item["video"], item["poster"] = f"{rel}/{name}.mp4", f"{rel}/{name}.png"
    return item, r


def _write_abx(tmp: Path, trials: list[dict], *, seed: int) -> tuple[list[dict], str]:
    """Copy each trial's A, B and X stimuli into ``tmp/abx/`` and write ``abx_key.json``: (page trials, page id)."""
    (tmp / "abx").mkdir()
    page_trials = []
    for t in trials:
        files = {}
        for s in ("A", "B"):
            shutil.copyfile(tmp / t[s]["src"], tmp / "abx" / f"{t['id']}_{s}.wav")
            files[s] = f"abx/{t['id']}_{s}.wav"
        shutil.copyfile(tmp / t[t["X"]]["src"], tmp / "abx" / f"{t['id']}_X.wav")
        files["X"] = f"abx/{t['id']}_X.wav"
        page_trials.append({"id": t["id"], "files": files})
    key_doc = {"kind": ABX_KEY, "schema_version": 1, "seed": seed,
               "trials": [{"trial": t["id"], "X": t["X"],
                           "A": {k: t["A"][k] for k in ("line", "stimulus", "style")},
                           "B": {k: t["B"][k] for k in ("line", "stimulus", "style")}} for t in trials]}
    page_id = hashlib.sha256(json.dumps(key_doc, sort_keys=True).encode()).hexdigest()[:16]
    key_doc["page_id"] = page_id
    atomic_write_json(tmp / "abx_key.json", key_doc)
    return page_trials, page_id


def _write_pages(env, tmp: Path, lines: list[dict], trials: list[dict], page_trials: list[dict],
                 page_id: str) -> None:
    """Render ``index.html`` (the lines and their variants) and ``abx.html`` (the trials) into ``tmp``."""
    common = {"version": __version__}
    n_var = sum(len(ln["variants"]) for ln in lines)
    (tmp / "index.html").write_text(env.get_template("index.html.j2").render(
        lines=lines, n_variants=n_var, n_trials=len(trials), **common), encoding="utf-8")
    (tmp / "abx.html").write_text(env.get_template("abx.html.j2").render(
        trials=page_trials, page_info={"page_id": page_id, "n_trials": len(trials)}, **common),
        encoding="utf-8")


def score_abx(answers, key) -> dict:
    """Score a listener's answers file (downloaded from ``abx.html``) against the page's ``abx_key.json``.

    Returns ``{"n": answered trials, "correct": ..., "proportion": ..., "p_value": ...}``,
    ``p_value`` the one-sided binomial probability of at least that many correct by
    chance (p = 0.5), and ``per_trial``.

    Examples
    --------
    >>> key = {"kind": ABX_KEY, "page_id": "p", "trials": [{"trial": "t01", "X": "A"}, {"trial": "t02", "X": "B"}]}
    >>> ans = {"kind": ABX_ANSWERS, "page_id": "p", "answers": [{"trial": "t01", "answer": "A"},
    ...                                                          {"trial": "t02", "answer": "A"}]}
    >>> s = score_abx(ans, key); (s["n"], s["correct"], s["p_value"])
    (2, 1, 0.75)
    """
    def load(x, kind):
        if isinstance(x, (str, Path)):
            p = Path(x)
            try:
                x = json.loads(p.read_text(encoding="utf-8"))
            except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
                raise InputError(p, f"cannot read the {kind} file ({e.__class__.__name__})") from None
        if not isinstance(x, dict) or x.get("kind") != kind:
            raise InputError(None, f"not a {kind} document")
        return x

    key, answers = load(key, ABX_KEY), load(answers, ABX_ANSWERS)
    if answers.get("page_id") != key.get("page_id"):
        raise InputError(None, "the answers were given on another page (page_id differs from the key's)")
    truth = {t["trial"]: t["X"] for t in key["trials"]}
    per = [{"trial": a["trial"], "answer": a["answer"], "correct": a["answer"] == truth.get(a["trial"])}
           for a in answers.get("answers", []) if a.get("answer") in ("A", "B") and a.get("trial") in truth]
    n, k = len(per), sum(p["correct"] for p in per)
    return {"n": n, "correct": k, "proportion": (k / n) if n else None,
            "p_value": float(binom.sf(k - 1, n, 0.5)) if n else None, "per_trial": per}
