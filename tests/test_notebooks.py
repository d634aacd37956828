"""The notebooks in notebooks/ run end to end (fast settings) and their final checks pass.

Each notebook is executed with nbclient in a fresh ``python3`` kernel, with
``BAYES_SFC_NOTEBOOK_FAST=1`` (tiny fits), in a temporary working directory, its
committed outputs cleared first; the notebooks write their outputs into
temporary folders only.  The committed notebooks themselves carry the outputs
of one full-settings run (``python notebooks/run_all.py``) and stay small:
:func:`test_committed_notebooks_read_without_running` checks that (not slow).  After the run the
test inspects variables of the live kernel (e.g. the number of variants written,
the rows of the forest plot), so a notebook that runs but shows the wrong thing
fails too.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
CELL_TIMEOUT = 300


def _run(name: str, tmp_path: Path, monkeypatch, checks: str) -> tuple[dict, float, Path]:
    """Execute notebook ``name``; then run ``checks`` (code printing one JSON line) in its kernel.

    The kernel runs in ``tmp_path/cwd`` with ``TMPDIR=tmp_path/tmp`` (so the notebook's temporary
    folders are cleaned up with pytest's); returns the checks' values, the wall time and the cwd.
    """
    cwd, tmp = tmp_path / "cwd", tmp_path / "tmp"
    cwd.mkdir()
    tmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp))
    monkeypatch.setenv("BAYES_SFC_NOTEBOOK_FAST", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.delenv("BAYES_SFC_MODEL", raising=False)
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    for c in nb.cells:                      # committed with the outputs of a full run: executed from scratch here
        if c.cell_type == "code":
            c.outputs, c.execution_count = [], None
    nb.cells.append(nbformat.v4.new_code_cell(checks))
    client = nbclient.NotebookClient(nb, timeout=CELL_TIMEOUT, kernel_name="python3",
                                     resources={"metadata": {"path": str(cwd)}})
    t0 = time.perf_counter()
    client.execute()
    wall = time.perf_counter() - t0
    out = "".join(o.get("text", "") for o in nb.cells[-1].outputs if o.get("output_type") == "stream")
    return json.loads(out.strip().splitlines()[-1]), wall, cwd


#: what the committed outputs of each notebook must contain: (PNG figures at least, audio players at least)
COMMITTED = {"01_variants.ipynb": (2, 4), "02_uncertainty.ipynb": (3, 0), "03_evaluation.ipynb": (3, 0)}


@pytest.mark.parametrize("name", sorted(COMMITTED))
def test_committed_notebooks_read_without_running(name):
    import sys

    sys.path.insert(0, str(NOTEBOOKS))
    from run_all import MAX_BYTES

    path = NOTEBOOKS / name
    nb = nbformat.read(path, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.execution_count is not None for c in code), f"{name}: not every cell was run"
    assert not [o for c in code for o in c.outputs if o.get("output_type") == "error"], f"{name}: a cell failed"
    data = [o.get("data", {}) for c in code for o in c.outputs]
    pngs = sum("image/png" in d for d in data)
    audio = sum("data:audio/wav;base64," in "".join(d.get("text/html", "")) for d in data)
    n_png, n_audio = COMMITTED[name]
    assert pngs >= n_png and audio >= n_audio, (name, pngs, audio)
    meta = nb.metadata.get("bayes_sfc", {})
    assert isinstance(meta.get("fast"), bool) and meta.get("command", "").startswith("python notebooks/run_all.py"), \
        f"{name}: outputs not written by notebooks/run_all.py (it records its settings)"
    assert path.stat().st_size < MAX_BYTES, f"{name} is {path.stat().st_size / 1e6:.1f} MB"


@pytest.mark.slow
def test_variants_notebook(tmp_path, monkeypatch):
    checks = """
import json as _json
print(_json.dumps({
    "n_wavs": len(sorted(res.out.glob("variant_*.wav"))), "n_variants": N_VARIANTS,
    "distinct": len(set(first.values())), "same_bytes": bool(same_seed_same_bytes),
    "prefix": bool(prefix_stable), "inside": float(inside), "fast": FAST,
    "out": str(OUT),
}))
"""
    r, wall, cwd = _run("01_variants.ipynb", tmp_path, monkeypatch, checks)
    print(f"01_variants.ipynb ran in {wall:.1f} s")
    assert r["fast"]
    assert r["n_wavs"] == r["n_variants"] == r["distinct"] >= 2
    assert r["same_bytes"] and r["prefix"]
    assert r["inside"] >= 0.5
    assert Path(r["out"]).parent == tmp_path / "tmp"         # outputs in a temporary folder only
    assert not any(cwd.iterdir()), "the notebook wrote into its working directory"


@pytest.mark.slow
def test_uncertainty_notebook(tmp_path, monkeypatch):
    checks = """
import json as _json
_pe = pc.viz["point_estimate"]["f0_shift_st"]
print(_json.dumps({
    "forest_rows": int(_pe.sizes["style"]), "forest_styles": [str(s) for s in _pe["style"].values],
    "styles": [s for s in model.styles if s != "neutral"],
    "lengths": [int(n) for n in widths["n_syllables"].values],
    "train_max": int(SHORT_MAX),
    "w_short": [float(w) for w in widths["short"].values], "w_all": [float(w) for w in widths["all"].values],
    "gv_draws": int(model.gv.n_draws), "blink_groups": len(model.blinks.keys), "fast": FAST,
}))
"""
    r, wall, cwd = _run("02_uncertainty.ipynb", tmp_path, monkeypatch, checks)
    print(f"02_uncertainty.ipynb ran in {wall:.1f} s")
    assert r["fast"]
    assert r["forest_rows"] == len(r["styles"]) and sorted(r["forest_styles"]) == sorted(r["styles"])
    assert max(r["lengths"]) > r["train_max"] >= min(r["lengths"])
    assert all(w > 0 for w in r["w_short"] + r["w_all"])
    assert r["gv_draws"] > 0 and r["blink_groups"] > 0
    assert not any(cwd.iterdir()), "the notebook wrote into its working directory"


@pytest.mark.slow
def test_evaluation_notebook(tmp_path, monkeypatch):
    checks = """
import json as _json
print(_json.dumps({
    "held_out": run.info["held_out_sentences"], "trained": model.meta["training"]["sentences"],
    "sets": sorted(metrics["listener"]), "n_real": metrics["listener"]["real"]["n"],
    "n_conv": metrics["listener"]["converted"]["n"], "samples": SETTINGS["samples"],
    "axes": [len(fig_cal.axes), len(fig_conf.axes), len(fig_var.axes)],
    "best_le_mean": all(r["f0_st"]["best_of_n"] <= r["f0_st"]["mean_of_n"] + 1e-9 for r in run.variants["converted"]),
    "fast": FAST, "work_is_tmp": str(WORK).startswith(tempfile.gettempdir()),
}))
"""
    r, wall, cwd = _run("03_evaluation.ipynb", tmp_path, monkeypatch, checks)
    print(f"03_evaluation.ipynb ran in {wall:.1f} s")
    assert r["fast"] and r["work_is_tmp"]
    assert r["held_out"] and not set(r["held_out"]) & set(r["trained"])
    assert r["sets"] == ["baseline", "converted", "oracle", "real"]
    assert r["n_conv"] == r["n_real"] * r["samples"]     # one converted line per held-out real take here
    assert r["axes"] == [6, 3, 3] and r["best_le_mean"]
    assert not any(cwd.iterdir()), "the notebook wrote into its working directory"
