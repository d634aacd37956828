"""Cold start (issue 12, item 3): fresh ``convert`` processes hit JAX's persistent compilation cache.

No wall-clock limit is asserted (a loaded 2-core CI machine would fail it;
``benchmarks/bench_cold_start.py`` reports the times).  What is asserted is
what makes a fresh process fast: after a first process has filled an empty
cache, further fresh processes — each with its own ``PYTHONHASHSEED``, so that a
traced program whose op order depended on the hash seed would show up as a
miss — compile nothing: every compile request is a cache hit and the cache gains
no entry.  ``BAYES_SFC_CACHE_STATS`` makes each process count JAX's own hit /
miss log lines (:mod:`bayes_sfc.jaxconfig`).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

ROOT = Path(__file__).resolve().parents[1]


def _fresh(argv, *, cache: Path, stats: Path, hash_seed: int) -> dict:
    env = dict(os.environ, BAYES_SFC_CACHE=str(cache), BAYES_SFC_CACHE_STATS=str(stats),
               PYTHONHASHSEED=str(hash_seed), MPLBACKEND="Agg",
               PYTHONPATH=os.pathsep.join([str(ROOT)] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH")
                                                         else [])))
    r = subprocess.run([sys.executable, "-m", "bayes_sfc", *argv], env=env, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    st = json.loads(stats.read_text())
    st["entries"] = sorted(p.name for p in (cache / "jax").glob("*")) if (cache / "jax").is_dir() else []
    return st


def test_cache_stats_hook_counts_hits(tmp_path):
    """The counting hook itself: a jitted function compiled in one process is a hit in the next."""
    code = ("from bayes_sfc.jaxconfig import configure; configure(); import jax, jax.numpy as jnp; "
            "f = jax.jit(lambda x: jnp.sort(jnp.cumsum(jnp.sin(x) * 3.0) ** 2)); f(jnp.arange(7.0)).block_until_ready()")
    runs = []
    for k in range(2):
        env = dict(os.environ, BAYES_SFC_CACHE=str(tmp_path / "cache"), PYTHONHASHSEED=str(k + 1),
                   BAYES_SFC_CACHE_STATS=str(tmp_path / f"s{k}.json"), PYTHONPATH=str(ROOT))
        subprocess.run([sys.executable, "-c", code], env=env, check=True, timeout=300)
        runs.append(json.loads((tmp_path / f"s{k}.json").read_text()))
    assert runs[0]["misses"] >= 1
    assert runs[1]["hits"] >= 1 and runs[1]["misses"] == 0, runs[1]


@pytest.mark.slow
def test_fresh_convert_processes_hit_the_cache(tmp_path):
    from tinymodel import LONG_TAKE, take, tiny_model

    t = tiny_model()
    w, tg, _ = take(LONG_TAKE)
    cache = tmp_path / "cache"
    runs = []
    for k in range(3):
        argv = ["convert", "--model", str(t["model_dir"]), "--wav", str(w), "--textgrid", str(tg),
                "--attitude", "ironic", "--samples", "5", "--out", str(tmp_path / f"out{k}"), "--quiet"]
        runs.append(_fresh(argv, cache=cache, stats=tmp_path / f"stats{k}.json", hash_seed=k + 1))
    first, later = runs[0], runs[1:]
    assert first["entries"], "the first process wrote nothing into the persistent cache"
    for r in later:
        assert r["misses"] == 0, f"compiled again in a fresh process: {r['missed_modules']}"
        assert r["hits"] == first["hits"] + first["misses"], (first, r)
        assert r["entries"] == first["entries"]
    # the same bytes from every process
    a, b = (json.loads((tmp_path / f"out{k}" / "manifest.json").read_text()) for k in (0, 2))
    assert [v["sha256"] for v in a["variants"]] == [v["sha256"] for v in b["variants"]]
