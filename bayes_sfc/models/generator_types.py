"""The light part of :mod:`bayes_sfc.models.generators`: its configuration, dimensions and the layout of ``z``.

Kept apart (numpy only) so that loading a model and converting with it imports
neither numpyro nor the generators' model code; :mod:`bayes_sfc.models.generators`
re-exports everything here.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["GeneratorConfig", "Dims", "z_layout", "z_size"]


class GeneratorConfig(NamedTuple):
    hidden: int = 17
    prior: str = "hierarchical"          # or "independent"
    w1_scale: float = 1.0
    tau_style_scale: float = 0.5
    tau_actor_scale: float = 0.3
    sigma_scale: float = 1.0


class Dims(NamedTuple):
    K: int   # (actor, style) groups
    S: int   # styles
    G: int   # feature groups
    D: int   # outputs (padded)
    R: int   # ramps


def z_layout(dims: Dims, config: GeneratorConfig) -> dict[str, tuple[int, ...]]:
    """Shapes of the blocks of the flat weight vector ``z``, in order."""
    K, S, G, D, R = dims
    H = config.hidden
    if config.prior == "hierarchical":
        return {"W1": (G, R, H), "b1": (G, H), "V0": (G, H + 1, D), "eta": (S, G, H + 1, D),
                "eps": (K, G, H + 1, D)}
    if config.prior == "independent":
        return {"W1": (K, G, R, H), "b1": (K, G, H), "V": (K, G, H + 1, D)}
    raise ValueError(f"unknown prior {config.prior!r}")


def z_size(dims: Dims, config: GeneratorConfig) -> int:
    return int(sum(np.prod(s) for s in z_layout(dims, config).values()))
