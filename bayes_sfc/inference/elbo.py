"""A Trace_ELBO whose value does not depend on Python's string-hash seed.

numpyro 0.22's ``Trace_ELBO`` sums the per-site terms over a ``set`` of site
names, so the order of the float32 additions (and the last bits of the loss)
changes with ``PYTHONHASHSEED`` from one process to the next: two fits with the
same seed gave identical draws but ELBO traces (and ``final_loss``) differing in
the last digits.  :class:`SortedTraceELBO` asks numpyro for the per-site terms
(``sum_sites=False``) and adds them in sorted site order.

The class subclasses numpyro's, so it is made on first access (module
``__getattr__``): importing this module imports neither numpyro nor JAX, which
must wait for :func:`bayes_sfc.jaxconfig.configure_jax`.
"""

from __future__ import annotations

from ..jaxconfig import configure_jax

__all__ = ["SortedTraceELBO"]


def _make():
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    from numpyro.infer import Trace_ELBO

    configure_jax()

    class SortedTraceELBO(Trace_ELBO):
        """``Trace_ELBO`` with the site terms summed in sorted name order (same bytes in every process)."""

        def __init__(self, num_particles: int = 1):
            super().__init__(num_particles=num_particles, sum_sites=False)

        def loss_with_mutable_state(self, rng_key, param_map, model, guide, *args, **kwargs):
            # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
            import jax.numpy as jnp

            out = super().loss_with_mutable_state(rng_key, param_map, model, guide, *args, **kwargs)
            loss = out["loss"]
            if isinstance(loss, dict):
                total = jnp.array(0.0)
                for name in sorted(loss):
                    total = total + loss[name]
                out = {**out, "loss": total}
            return out

    SortedTraceELBO.__module__, SortedTraceELBO.__qualname__ = __name__, "SortedTraceELBO"
    return SortedTraceELBO


def __getattr__(name: str):
    if name == "SortedTraceELBO":
        cls = globals()["SortedTraceELBO"] = _make()
        return cls
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
