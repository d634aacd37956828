"""``bayes-sfc report audition``: an audition page of two styles of one held-out line, and its screenshot.

Fits a small model on the embedded corpus (the first 6 sentences; 3 with
``fast``), converts the neutral take of the held-out sentence (with its
motion) into three lines of 3 variants each (:data:`LINES`: a style, the other at
intensity 0.5, and a blend, so the page shows the controls), builds the audition page with
:func:`bayes_sfc.audition.build_audition` in a temporary folder, loads it in
headless Chromium (every media element must report a finite duration) and
writes ``audition_screenshot.png`` (and ``audition_abx_screenshot.png``) into
the reports folder.  The page itself is not kept (it is ~ megabytes of media);
run ``bayes-sfc audition`` on your own conversions to get one.
"""

from __future__ import annotations

import logging
import math
import tempfile
import time
import warnings
from pathlib import Path

from ..audition.browser import dump_dom, find_chromium, media_durations, screenshot
from ..audition.page import build_audition
from ..corpus.directory import read_directory_corpus
from ..errors import BayesSfcError
from ..features.extract import extract_features
from ..inference.fit import DiagnosticsWarning, fit_model
from ..models.store import save_model
from ..synthesis.convert import convert
from ..synthetic import generate_corpus
from .base import Report, ReportContext

__all__ = ["build", "FILES", "LINES", "STYLES"]

#: (metrics file, markdown file) written by ``bayes-sfc report``
FILES = ("audition.json", "audition.md")

log = logging.getLogger(__name__)

STYLES = ("doubtful", "scandalized")
#: the lines of the page: (style, intensity, blend); the last two show the controls (issue 12, item 4)
LINES = ((STYLES[0], 1.0, None), (STYLES[1], 0.5, None), (STYLES[0], 1.0, {STYLES[0]: 0.6, STYLES[1]: 0.4}))


def build(ctx: ReportContext) -> Report:
    """Write the screenshots into ``ctx.out`` (module docstring)."""
    seed, fast, progress = ctx.seed, ctx.fast, ctx.progress

    out = Path(ctx.out)
    exe = find_chromium()
    if exe is None:
        raise BayesSfcError("report audition needs headless Chromium (apt-get install chromium)")
    n_sent, steps = (3, 300) if fast else (6, 1500)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bayes_sfc_audition_report_") as tmp:
        tmp = Path(tmp)
        d = Path(generate_corpus(tmp / "corpus", seed=seed, n_sentences=n_sent))
        corpus = read_directory_corpus(d)
        held = sorted({u.sentence for u in corpus})[-1]
        fs = extract_features(corpus)
        train = [k for k, u in enumerate(fs.utterances) if u["sentence"] != held]
        log.info("fitting a %d-step model on %d sentences (held out: %s)", steps, n_sent, held)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DiagnosticsWarning)
            model = fit_model(fs, utterances=train, seed=seed, steps=steps, num_draws=100, baseline_steps=200)
        mdir = save_model(model, tmp / "model")
        take = next(u for u in corpus if u.sentence == held and u.style == corpus.neutral_style)
        convs = []
        for n, (s, intensity, blend) in enumerate(LINES):
            r = convert(model, wav=take.audio, textgrid=take.textgrid, motion=take.motion, style=s, samples=3,
                        seed=seed, out=tmp / f"convert_{n}_{s}", model_path=mdir, progress=progress,
                        intensity=intensity, blend=blend)
            convs.append(r.out)
        page = build_audition(convs, tmp / "audition", seed=seed, progress=progress)
        items, ready = media_durations(dump_dom(page.out / "index.html", budget_ms=8000))
        ok = [it for it in items if it["duration"] is not None and math.isfinite(it["duration"]) and it["duration"] > 0]
        shot = screenshot(page.out / "index.html", out / "audition_screenshot.png", width=1280, height=3900)
        abx = screenshot(page.out / "abx.html", out / "audition_abx_screenshot.png", width=1000, height=900)
    metrics = {"sentences": n_sent, "steps": steps, "held_out": held, "take": take.id, "styles": list(STYLES),
               "lines": [{"style": s, "intensity": i, "blend": b} for s, i, b in LINES],
               "variants_per_style": 3, "media_elements": len(items), "media_with_duration": len(ok),
               "face_previews": page.videos, "abx_trials": page.trials, "seed": seed, "fast": fast,
               "elapsed_s": time.perf_counter() - t0, "screenshots": [shot.name, abx.name]}
    md = _markdown(metrics, out=out, ready=ready)
    return Report(metrics, md, {"page": shot.name, "abx": abx.name})


def _markdown(m: dict, *, out: Path, ready) -> str:
    """The report's page: what was fitted and converted, what Chromium saw, the two screenshots."""
    n_sent, steps, held, fast, seed = m["sentences"], m["steps"], m["held_out"], m["fast"], m["seed"]
    return "\n".join([
        "# Audition page", "",
        f"Made by `bayes-sfc report audition --out {out}`{' --fast' if fast else ''} (seed {seed}).", "",
        f"A model fitted on the first {n_sent} sentences of the embedded corpus but `{held}` ({steps} SVI steps) "
        f"converted the held-out neutral take `{m['take']}` (with its motion) into three lines, 3 variants each: "
        + "; ".join(("blend " + " / ".join(f"{k} {w:g}" for k, w in b.items()) if b else f"{s}")
                    + f" at intensity {i:g}"
                    for s, i, b in LINES)
        + ". `bayes-sfc audition` made the page, headless Chromium loaded it.", "",
        f"- media elements on the page: {m['media_elements']}; with a finite duration > 0 once loaded: {m['media_with_duration']} "
        f"(`body[data-media]` = {ready});",
        f"- face previews (MP4 with the variant's audio): {m['face_previews']}; blind A/B/X trials: {m['abx_trials']};",
        "", "![audition page](audition_screenshot.png)", "",
        "The blind A/B/X page (labels hidden; answers downloaded as JSON):", "",
        "![A/B/X page](audition_abx_screenshot.png)", ""])

