"""Process-wide JAX settings, applied once before JAX is first imported by bayes_sfc.

- ``XLA_FLAGS`` gets ``--xla_backend_optimization_level=1`` unless the user set a
  level: on CPU it halves the compile time of the generators' ELBO with no loss
  of speed per step (measured: init + first update 5.4 s → 3.4 s, steps 1.3 →
  1.1 ms on 2 cores).
- JAX's persistent compilation cache is enabled in ``$BAYES_SFC_CACHE/jax``
  (default ``~/.cache/bayes_sfc/jax``) so a second process reuses compiled code;
  set ``BAYES_SFC_JAX_CACHE=0`` to turn it off.
- 64-bit floats stay off (SPEC §6: 1.6× slower for no accuracy gain).

Call :func:`configure` before the first ``import jax`` (the inference modules do).
"""

from __future__ import annotations

import os
from pathlib import Path

_DONE = False


def cache_root() -> Path:
    return Path(os.environ.get("BAYES_SFC_CACHE", Path.home() / ".cache" / "bayes_sfc"))


def configure() -> None:
    global _DONE
    if _DONE:
        return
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
        except OSError:
            pass
    _DONE = True
