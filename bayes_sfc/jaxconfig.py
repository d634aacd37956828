"""Process-wide JAX settings, applied once before JAX is first imported by bayes_sfc.

- ``XLA_FLAGS`` gets ``--xla_backend_optimization_level=1`` unless the user set a
  level: on CPU it halves the compile time of the generators' ELBO with no loss
  of speed per step (measured: init + first update 5.4 s → 3.4 s, steps 1.3 →
  1.1 ms on 2 cores).
- JAX's persistent compilation cache is enabled in ``$BAYES_SFC_CACHE/jax``
  (default ``~/.cache/bayes_sfc/jax``) so a second process reuses compiled code;
  set ``BAYES_SFC_JAX_CACHE=0`` to turn it off.
- 64-bit floats stay off (SPEC §6: 1.6× slower for no accuracy gain).

Call :func:`configure` before the first ``import jax``; importing
:mod:`bayes_sfc.models` or :mod:`bayes_sfc.inference` does it.  If JAX was
imported by someone else first, the XLA flag cannot take effect any more: results
are then still reproducible run to run, but their last bits may differ from a run
where the flag was applied (:func:`settings` records which was the case).
"""

from __future__ import annotations

import os
from pathlib import Path

_DONE = False


def cache_root() -> Path:
    return Path(os.environ.get("BAYES_SFC_CACHE", Path.home() / ".cache" / "bayes_sfc"))


_STATE: dict = {}


def settings() -> dict:
    """What :func:`configure` could apply (saved in model manifests)."""
    return dict(_STATE)


def configure() -> None:
    global _DONE
    if _DONE:
        return
    import sys

    _STATE["jax_imported_before"] = "jax" in sys.modules
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_backend_optimization_level" not in flags:
        os.environ["XLA_FLAGS"] = (flags + " --xla_backend_optimization_level=1").strip()
    import jax

    if os.environ.get("BAYES_SFC_JAX_CACHE", "1") != "0":
        d = cache_root() / "jax"
        try:
            d.mkdir(parents=True, exist_ok=True)
            jax.config.update("jax_compilation_cache_dir", str(d))
            jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
            _STATE["compilation_cache"] = str(d)
        except OSError:
            pass
    _STATE["xla_flags"] = os.environ.get("XLA_FLAGS", "")
    _DONE = True
