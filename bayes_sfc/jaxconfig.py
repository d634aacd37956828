"""Process-wide JAX settings, applied once before JAX is first imported by bayes_sfc.

- ``XLA_FLAGS`` gets ``--xla_backend_optimization_level=1`` unless the user set a
  level: on CPU it halves the compile time of the generators' ELBO with no loss
  of speed per step (measured: init + first update 5.4 s → 3.4 s, steps 1.3 →
  1.1 ms on 2 cores).
- JAX's persistent compilation cache is enabled in ``$BAYES_SFC_CACHE/jax``
  (default ``~/.cache/bayes_sfc/jax``) so a second process reuses compiled code;
  set ``BAYES_SFC_JAX_CACHE=0`` to turn it off.
- 64-bit floats stay off (SPEC §6: 1.6× slower for no accuracy gain).
- ``BAYES_SFC_CPU_DEVICES=N`` (unset: one device) adds
  ``--xla_force_host_platform_device_count=N`` to ``XLA_FLAGS``: JAX then sees N CPU devices, so that
  NUTS can run its chains in parallel (``fit_nuts(chain_method="parallel")``,
  ``fit_take(nuts_chains="parallel")``), one per core, each at the pace of its own trees.
  ``chain_method="threads"`` (``nuts_chains="threads"``) does the same with one device, a thread per chain.
- ``BAYES_SFC_CACHE_STATS=PATH``: count the persistent cache's hits and misses
  in this process (JAX logs one line per compile request) and write them as
  JSON to ``PATH`` at exit — how ``benchmarks/bench_cold_start.py`` and
  ``tests/test_cold_start.py`` measure hits over fresh processes.

Call :func:`configure_jax` explicitly, before the first ``import jax``: the
``bayes-sfc`` entry point (:func:`bayes_sfc.cli.main.main`) does it before running
a command, ``tests/conftest.py`` before the tests, and the notebooks in their first
cell.  Importing :mod:`bayes_sfc` or any of its packages has no such side effect
(no module of the package imports JAX at its top).  Library functions that run JAX
code also call :func:`configure_jax` at call time; it is idempotent, so that is a
no-op after the first call, and a safety net for callers who forgot it.

If JAX was imported by someone else first, the XLA flag cannot take effect any
more: results are then still reproducible run to run, but their last bits may
differ from a run where the flag was applied (:func:`settings` records which was
the case).  If the cache folder cannot be made, the cache stays off: a warning is
logged and :func:`settings` records the reason under ``compilation_cache_error``.
"""

from __future__ import annotations

import atexit
import json
import logging
import os
import sys
from pathlib import Path

__all__ = ["configure_jax", "configure", "configured_jax", "settings", "cache_root", "CACHE_MIN_COMPILE_S"]

log = logging.getLogger(__name__)

_DONE = False


def cache_root() -> Path:
    return Path(os.environ.get("BAYES_SFC_CACHE", Path.home() / ".cache" / "bayes_sfc"))


_STATE: dict = {}


def settings() -> dict:
    """What :func:`configure_jax` could apply, and its fall-backs (saved in model manifests).

    Keys: ``jax_imported_before`` (JAX was imported before the first call, so the
    XLA flag may not have taken effect), ``xla_flags``, ``compilation_cache`` (the
    cache folder, when on) or ``compilation_cache_error`` (why it is off).
    """
    return dict(_STATE)


#: compiled programs that took at least this long (s) go into the persistent cache (``BAYES_SFC_JAX_CACHE_MIN_S``)
CACHE_MIN_COMPILE_S = 0.0


def _min_compile_s() -> float:
    try:
        return float(os.environ.get("BAYES_SFC_JAX_CACHE_MIN_S", CACHE_MIN_COMPILE_S))
    except ValueError:
        return CACHE_MIN_COMPILE_S


def _count_cache_events(path: str) -> None:
    """Count JAX's persistent-cache hit / miss log lines; write the counts and module names to ``path`` at exit."""
    counts = {"hits": 0, "misses": 0, "missed_modules": [], "hit_modules": []}

    class _Count(logging.Handler):
        def emit(self, record):
            msg = record.getMessage()
            if msg.startswith("Persistent compilation cache hit"):
                counts["hits"] += 1
                counts["hit_modules"].append(msg.split("'")[1] if "'" in msg else msg)
            elif msg.startswith("PERSISTENT COMPILATION CACHE MISS"):
                counts["misses"] += 1
                counts["missed_modules"].append(msg.split("'")[1] if "'" in msg else msg)

    log = logging.getLogger("jax._src.compiler")
    log.addHandler(_Count(level=logging.DEBUG))
    log.setLevel(logging.DEBUG)
    log.propagate = False           # the counted debug lines are not printed

    def _write():
        p = Path(path)
        tmp = p.with_name(f".{p.name}.tmp")
        tmp.write_text(json.dumps(counts) + "\n", encoding="utf-8")
        tmp.replace(p)

    atexit.register(_write)


def configure_jax() -> None:
    """Apply bayes_sfc's JAX settings to this process (idempotent: later calls do nothing).

    Call it before the first ``import jax`` (see the module docstring); library
    functions that need JAX call it too, at call time.  Nothing is raised: a cache
    folder that cannot be made turns the persistent cache off, with a logged
    warning and ``settings()["compilation_cache_error"]``.
    """
    global _DONE
    if _DONE:
        return

    if os.environ.get("BAYES_SFC_CACHE_STATS"):
        _count_cache_events(os.environ["BAYES_SFC_CACHE_STATS"])

    _STATE["jax_imported_before"] = "jax" in sys.modules
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_backend_optimization_level" not in flags:
        flags = (flags + " --xla_backend_optimization_level=1").strip()
    devices = os.environ.get("BAYES_SFC_CPU_DEVICES", "").strip()
    if devices and "xla_force_host_platform_device_count" not in flags:
        if devices.isdigit() and int(devices) >= 1:
            flags += f" --xla_force_host_platform_device_count={int(devices)}"
        else:
            log.warning("BAYES_SFC_CPU_DEVICES=%r is not a positive integer: ignored (one CPU device)", devices)
            _STATE["cpu_devices_error"] = f"BAYES_SFC_CPU_DEVICES={devices!r} is not a positive integer"
    os.environ["XLA_FLAGS"] = flags
    # lazy: JAX is imported only once the XLA flag above is set
    import jax

    if os.environ.get("BAYES_SFC_JAX_CACHE", "1") != "0":
        d = cache_root() / "jax"
        try:
            d.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            reason = f"{d}: {e.strerror or e.__class__.__name__}"
            _STATE["compilation_cache_error"] = reason
            log.warning("JAX's persistent compilation cache is off (cannot create %s); "
                        "set BAYES_SFC_CACHE to a writable folder to turn it on", reason)
        else:
            jax.config.update("jax_compilation_cache_dir", str(d))
            jax.config.update("jax_persistent_cache_min_compile_time_secs", _min_compile_s())
            _STATE["compilation_cache"] = str(d)
    _STATE["xla_flags"] = os.environ.get("XLA_FLAGS", "")
    _DONE = True


def configured_jax():
    """The ``jax`` module, after :func:`configure_jax` (for functions that need JAX at call time)."""
    configure_jax()
    # lazy: JAX is imported only once the XLA flag above is set
    import jax

    return jax


#: the earlier name of :func:`configure_jax` (kept: many call sites and the notebooks use it)
configure = configure_jax
