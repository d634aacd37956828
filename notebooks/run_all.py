"""Execute the three notebooks with their full settings and commit-ready outputs, in one command.

Usage (from the repository root)::

    python notebooks/run_all.py [--fast] [--only 01_variants.ipynb ...] [--timeout 1800]

Each notebook runs with nbclient in a fresh ``python3`` kernel, in a temporary
working directory (the notebooks write only into temporary folders), with this
checkout first on ``PYTHONPATH``.  Unset ``BAYES_SFC_NOTEBOOK_FAST`` gives the
settings a user would use (the notebooks' own "full" branch); ``--fast`` runs the
test suite's tiny settings instead (for trying this script out; do not commit
those outputs).

The outputs are then made small enough to commit (:func:`shrink_outputs`):
embedded audio is re-encoded as 16-bit mono at :data:`AUDIO_RATE` Hz at most,
PNG figures are re-quantised to a 256-colour palette and scaled down to
:data:`MAX_WIDTH` pixels wide at most, and volatile metadata (execution
timestamps) is dropped so that a re-run changes only what changed.  The
notebook's metadata records the settings it ran with (``bayes_sfc``).  Each
notebook is written atomically; one that fails is left as it was and the script
exits 1 after trying the others.
"""

from __future__ import annotations

import argparse
import base64
import io
import os
import re
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
NOTEBOOKS = ("01_variants.ipynb", "02_uncertainty.ipynb", "03_evaluation.ipynb")
#: embedded audio is resampled to at most this rate (prosody needs no more)
AUDIO_RATE = 8000
#: embedded PNG figures are scaled down to at most this width (pixels)
MAX_WIDTH = 900
#: a committed notebook must stay under this size (bytes; tests/test_notebooks.py checks it)
MAX_BYTES = 2_000_000

_AUDIO_RE = re.compile(r'src="data:audio/(?:x-)?wav;base64,([A-Za-z0-9+/=\s]+)"')


def _small_wav(b64: str) -> str:
    """A base64 WAV re-encoded as 16-bit mono at <= AUDIO_RATE Hz (base64 again)."""
    import numpy as np
    import soundfile as sf
    from scipy.signal import resample_poly

    y, sr = sf.read(io.BytesIO(base64.b64decode(b64)), always_2d=True)
    y = y.mean(axis=1)
    if sr > AUDIO_RATE:
        from math import gcd

        g = gcd(int(sr), AUDIO_RATE)
        y = resample_poly(y, AUDIO_RATE // g, int(sr) // g)
        sr = AUDIO_RATE
    buf = io.BytesIO()
    sf.write(buf, np.clip(y, -1.0, 1.0), int(sr), format="WAV", subtype="PCM_16")
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _small_png(b64: str) -> str:
    """A base64 PNG scaled to <= MAX_WIDTH pixels wide and quantised to 256 colours (base64 again)."""
    from PIL import Image

    im = Image.open(io.BytesIO(base64.b64decode(b64)))
    im.load()
    if im.width > MAX_WIDTH:
        im = im.resize((MAX_WIDTH, round(im.height * MAX_WIDTH / im.width)), Image.LANCZOS)
    im = im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT)
    buf = io.BytesIO()
    im.save(buf, format="PNG", optimize=True)
    new = base64.b64encode(buf.getvalue()).decode("ascii")
    return new if len(new) < len(b64) else b64


def shrink_outputs(nb) -> None:
    """Make a notebook's outputs small enough to commit (in place; see the module docstring)."""
    for cell in nb.cells:
        cell.get("metadata", {}).pop("execution", None)
        for out in cell.get("outputs", []):
            data = out.get("data", {})
            if "image/png" in data:
                data["image/png"] = _small_png(data["image/png"])
            html = data.get("text/html")
            if html is not None:
                text = "".join(html) if isinstance(html, list) else html
                if "data:audio" in text:
                    text = _AUDIO_RE.sub(lambda m: 'src="data:audio/wav;base64,' + _small_wav(m.group(1)) + '"', text)
                    data["text/html"] = text


def run_notebook(name: str, *, fast: bool, timeout: int) -> tuple[Path, float]:
    """Execute ``notebooks/name`` (outputs cleared first) and write it back with small outputs."""
    import nbclient
    import nbformat

    path = HERE / name
    nb = nbformat.read(path, as_version=4)
    for c in nb.cells:
        if c.cell_type == "code":
            c.outputs, c.execution_count = [], None
    env_fast = "1" if fast else ""
    with tempfile.TemporaryDirectory(prefix="bayes_sfc_nb_") as d:
        cwd, tmp = Path(d) / "cwd", Path(d) / "tmp"
        cwd.mkdir()
        tmp.mkdir()
        saved = {k: os.environ.get(k) for k in ("TMPDIR", "BAYES_SFC_NOTEBOOK_FAST", "MPLBACKEND", "PYTHONPATH")}
        os.environ.update(TMPDIR=str(tmp), BAYES_SFC_NOTEBOOK_FAST=env_fast, MPLBACKEND="Agg",
                          PYTHONPATH=os.pathsep.join([str(ROOT)] + ([saved["PYTHONPATH"]] if saved["PYTHONPATH"] else [])))
        try:
            client = nbclient.NotebookClient(nb, timeout=timeout, kernel_name="python3",
                                             resources={"metadata": {"path": str(cwd)}})
            t0 = time.perf_counter()
            client.execute()
            wall = time.perf_counter() - t0
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
    shrink_outputs(nb)
    nb.metadata["bayes_sfc"] = {"fast": bool(fast), "command": "python notebooks/run_all.py" + (" --fast" if fast else ""),
                                "wall_s": round(wall)}
    tmp_path = path.with_name(f".{path.name}.tmp")
    nbformat.write(nb, tmp_path)
    os.replace(tmp_path, path)
    return path, wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fast", action="store_true", help="the tests' tiny settings (do not commit those outputs)")
    ap.add_argument("--only", nargs="+", default=None, metavar="NB", help="run only these notebooks")
    ap.add_argument("--timeout", type=int, default=1800, help="seconds per cell (default 1800)")
    args = ap.parse_args(argv)
    names = args.only or NOTEBOOKS
    failed = []
    for name in names:
        try:
            path, wall = run_notebook(name, fast=args.fast, timeout=args.timeout)
        except Exception as e:       # noqa: BLE001 - report and go on with the others
            # the cell's own traceback is the end of the message (nbclient puts the cell source first)
            tail = "\n".join(str(e).strip().splitlines()[-25:])
            print(f"{name}: FAILED ({type(e).__name__})\n{tail}", file=sys.stderr)
            failed.append(name)
            continue
        size = path.stat().st_size
        print(f"{name}: ran in {wall:.0f} s, {size / 1e6:.2f} MB" + ("  (over the limit!)" if size > MAX_BYTES else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
