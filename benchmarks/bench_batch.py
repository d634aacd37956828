"""Batch conversion speed: lines per minute, serial loop vs ``convert-batch`` on Dask with 1 and 2 workers.

One run, three ways over the same ``M`` lines (default 200; ``--quick``: 24),
each line a conversion of one of the embedded corpus's neutral takes into one of
its styles (``--samples`` variants, default 1, no motion, different seeds):

* **serial**: a plain loop of :func:`bayes_sfc.synthesis.convert.convert` in this
  process, the model loaded once (its first call compiles, as a worker's does);
* **dask-1** / **dask-2**: :func:`bayes_sfc.synthesis.batch.convert_batch` on a
  fresh :class:`~distributed.LocalCluster` of 1 / 2 worker processes (cluster
  start, each worker's model load and JIT compile included).

Printed: seconds and lines per minute of each, and the ratios dask-1 / serial,
dask-2 / serial and dask-2 / dask-1 (throughput ratios: > 1 is faster).  The
model is the tiny one of the tests (3 sentences, 300 SVI steps) unless
``--model`` is given.  On a machine with 2 cores shared with other work the
2-worker gain is bounded by what the cores give.

Usage::

    python benchmarks/bench_batch.py [--quick] [--lines M] [--samples N] [--model MODEL] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
import warnings
from pathlib import Path


def _tiny_model(root: Path) -> tuple[Path, Path]:
    from bayes_sfc.corpus.directory import read_directory_corpus
    from bayes_sfc.features.extract import extract_features
    from bayes_sfc.inference.fit import DiagnosticsWarning, fit_model
    from bayes_sfc.models.store import save_model
    from bayes_sfc.synthetic import generate_corpus

    d = generate_corpus(root / "corpus", seed=0, n_sentences=3)
    fs = extract_features(read_directory_corpus(d))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DiagnosticsWarning)
        model = fit_model(fs, seed=0, steps=300, num_draws=50, baseline_steps=200)
    return Path(d), Path(save_model(model, root / "model"))


def _script(corpus: Path, styles, m: int, samples: int, path: Path) -> Path:
    takes = sorted(p.with_suffix("") for p in corpus.glob("*_neutral.wav"))
    rows = ["wav,textgrid,attitude,samples,seed"]
    for i in range(m):
        t = takes[i % len(takes)]
        rows.append(f"{t}.wav,{t}.TextGrid,{styles[i % len(styles)]},{samples},{i}")
    path.write_text("\n".join(rows) + "\n")
    return path


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="24 lines instead of 200")
    ap.add_argument("--lines", type=int, default=None, metavar="M", help="number of lines (default 200, --quick 24)")
    ap.add_argument("--samples", type=int, default=1, metavar="N", help="variants per line (default 1)")
    ap.add_argument("--model", default=None, metavar="MODEL", help="model folder (default: fit the tiny one)")
    ap.add_argument("--corpus", default=None, metavar="DIR", help="folder of neutral takes (with --model)")
    ap.add_argument("--json", default=None, metavar="PATH", help="also write the figures here")
    a = ap.parse_args(argv)
    m = a.lines or (24 if a.quick else 200)

    from bayes_sfc.models.store import load_model
    from bayes_sfc.synthesis.batch import convert_batch, read_script
    from bayes_sfc.synthesis.convert import convert

    with tempfile.TemporaryDirectory(prefix="bench_batch_") as tmp:
        root = Path(tmp)
        if a.model:
            mdir, corpus = Path(a.model), Path(a.corpus or ".")
        else:
            corpus, mdir = _tiny_model(root)
        model = load_model(mdir)
        styles = [s for s in model.styles if s != "neutral"]
        script = _script(corpus, styles, m, a.samples, root / "lines.csv")
        lines = read_script(script)
        fig = {"lines": m, "samples": a.samples}

        t0 = time.perf_counter()
        model = load_model(mdir)
        for ln in lines:
            convert(model, wav=ln.wav, textgrid=ln.textgrid, style=ln.style, samples=ln.samples, seed=ln.seed,
                    out=root / "serial" / ln.name, model_path=str(mdir))
        fig["serial_s"] = time.perf_counter() - t0
        for w in (1, 2):
            t0 = time.perf_counter()
            res = convert_batch(script, model=mdir, out=root / f"dask{w}", workers=w, progress=False)
            fig[f"dask{w}_s"] = time.perf_counter() - t0
            assert res.report["counts"]["done"] == m, res.report["counts"]
    for k in ("serial", "dask1", "dask2"):
        fig[f"{k}_lines_per_min"] = 60.0 * m / fig[f"{k}_s"]
    fig["ratio_dask1_vs_serial"] = fig["dask1_lines_per_min"] / fig["serial_lines_per_min"]
    fig["ratio_dask2_vs_serial"] = fig["dask2_lines_per_min"] / fig["serial_lines_per_min"]
    fig["ratio_dask2_vs_dask1"] = fig["dask2_lines_per_min"] / fig["dask1_lines_per_min"]
    print(f"batch of {m} lines x {a.samples} variant(s):")
    for k, label in (("serial", "serial loop"), ("dask1", "Dask, 1 worker"), ("dask2", "Dask, 2 workers")):
        print(f"  {label:<16} {fig[k + '_s']:7.1f} s  {fig[k + '_lines_per_min']:7.1f} lines/minute")
    print(f"  ratios (throughput): dask-1 / serial {fig['ratio_dask1_vs_serial']:.2f}, "
          f"dask-2 / serial {fig['ratio_dask2_vs_serial']:.2f}, dask-2 / dask-1 {fig['ratio_dask2_vs_dask1']:.2f}")
    if a.json:
        Path(a.json).write_text(json.dumps(fig, indent=2) + "\n")
    return fig


if __name__ == "__main__":
    main()
