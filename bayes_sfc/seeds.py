"""The seed range shared by the CLI and the API.

A seed is an integer from 0 to 2³²−1 (:data:`SEED_MAX`): every random
operation derives its key from it (``jax.random.PRNGKey(seed)``, numpy's
``default_rng(seed)``, Praat's seed), and larger integers overflow some of them.
"""

from __future__ import annotations

import hashlib
import numbers

from .errors import InputError

__all__ = ["SEED_MAX", "PRAAT_SEED_MAX", "check_seed", "praat_seed", "subkeys"]

#: Largest seed accepted (2**32 - 1).
SEED_MAX = 2 ** 32 - 1
#: Praat's random seeds are below this (a positive 31-bit integer).
PRAAT_SEED_MAX = 2 ** 31 - 1


def check_seed(seed, *, name: str = "--seed") -> int:
    """``seed`` as an ``int`` when it is an integer in 0 … :data:`SEED_MAX`, else :class:`InputError`."""
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not 0 <= int(seed) <= SEED_MAX:
        raise InputError(None, f"{name} must be an integer from 0 to {SEED_MAX}, got {seed!r}")
    return int(seed)


def praat_seed(namespace: str, *parts, rng=None) -> int:
    """A seed for Praat's random numbers (PSOLA jitter ...), below :data:`PRAAT_SEED_MAX`.

    Derived from ``namespace`` and ``parts`` by sha256 (``"namespace:part:part"``), so
    each (seed, variant ...) has its own reproducible stream whatever else is drawn; or,
    given ``rng`` (a :class:`numpy.random.Generator` of a named stream), drawn from it
    (1 … 2**31-2: the synthetic corpus's per-take streams).

    Examples
    --------
    >>> praat_seed("bayes_sfc.convert", 0, 3) == praat_seed("bayes_sfc.convert", 0, 3)
    True
    >>> 0 <= praat_seed("bayes_sfc.convert", 7, 1000) < PRAAT_SEED_MAX
    True
    """
    if rng is not None:
        return int(rng.integers(1, PRAAT_SEED_MAX))
    key = ":".join([namespace, *map(str, parts)])
    return int.from_bytes(hashlib.sha256(key.encode()).digest()[:4], "little") % PRAAT_SEED_MAX


def subkeys(key, names) -> dict:
    """The root ``key`` (a JAX PRNG key, or a seed) split into one named subkey per entry of ``names``.

    ``jax.random.split(key, len(names))`` in the order of ``names``: the same names in the same
    order give the same keys, so a call site moved onto this helper keeps its outputs.  Adding a
    name changes every key of that call (put new names in a call of their own).

    Examples
    --------
    >>> k = subkeys(0, ("generators", "gv"))
    >>> sorted(k)
    ['generators', 'gv']
    """
    import jax      # lazy: seeds stays importable without JAX (the CLI's --help)

    names = tuple(names)
    if len(set(names)) != len(names):
        raise ValueError(f"subkey names must differ, got {names}")
    if isinstance(key, numbers.Integral):
        key = jax.random.PRNGKey(check_seed(key, name="seed"))
    return dict(zip(names, jax.random.split(key, len(names))))
