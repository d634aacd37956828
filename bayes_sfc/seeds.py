"""The seed range shared by the CLI and the API.

A seed is an integer from 0 to 2³²−1 (:data:`SEED_MAX`): every random
operation derives its key from it (``jax.random.PRNGKey(seed)``, numpy's
``default_rng(seed)``, Praat's seed), and larger integers overflow some of them.
"""

from __future__ import annotations

import numbers

from .errors import InputError

__all__ = ["SEED_MAX", "check_seed"]

#: Largest seed accepted (2**32 - 1).
SEED_MAX = 2 ** 32 - 1


def check_seed(seed, *, name: str = "--seed") -> int:
    """``seed`` as an ``int`` when it is an integer in 0 … :data:`SEED_MAX`, else :class:`InputError`."""
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not 0 <= int(seed) <= SEED_MAX:
        raise InputError(None, f"{name} must be an integer from 0 to {SEED_MAX}, got {seed!r}")
    return int(seed)
