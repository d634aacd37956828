"""The seed range shared by the CLI and the API, and how one root key feeds every random consumer.

A seed is an integer from 0 to 2³²−1 (:data:`SEED_MAX`): larger integers
overflow ``jax.random.PRNGKey`` and some of numpy's and scikit-learn's seeds.

One root per public call
------------------------
A public call that draws random numbers takes one root (a ``seed`` or a JAX
``key``), splits it *once* into named subkeys (:func:`subkeys`) and hands each
consumer its own: JAX draws take the subkey itself; numpy, emcee, scikit-learn
and Praat take an integer seed or a generator derived from it
(:func:`numpy_seed`, :func:`numpy_rng`, :func:`praat_key_seed`).  No stream is
picked by a magic offset (``seed + 7``, ``fold_in(key, 7)``); ``fold_in`` is
kept for true indices (variant *i*, fold *f*, group *g*), so that item *i* does
not depend on how many items are drawn.
"""

from __future__ import annotations

import hashlib
import numbers

from .errors import InputError

__all__ = ["SEED_MAX", "PRAAT_SEED_MAX", "check_seed", "praat_seed", "line_seed", "subkeys", "numpy_seed",
           "numpy_rng", "praat_key_seed"]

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
    order give the same keys, so a call site moved onto this helper keeps its outputs.  Appending a
    name keeps the other keys under JAX's partitionable threefry (``jax_threefry_partitionable``,
    the default of recent JAX); otherwise it changes every key of that call.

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


def line_seed(seed: int, line: str) -> int:
    """The seed of one line's conversion in a call that converts many lines from one ``seed``.

    A conversion's variant *i* is keyed by (seed, *i*, style) alone
    (:func:`bayes_sfc.synthesis.variants.variant_key`), so two lines converted with the
    same seed share their random numbers: the same posterior draws, take effects and
    line-level draws.  A call that pools many lines (an evaluation's listener, its
    per-style means) gives each line its own seed, derived from ``seed`` and the line's
    name by sha256: the lines' variants are then independent, and the call is still
    reproducible from its one seed.

    Examples
    --------
    >>> line_seed(0, "03a01Nc") == line_seed(0, "03a01Nc")
    True
    >>> line_seed(0, "03a01Nc") != line_seed(0, "03a02Nc") != line_seed(1, "03a02Nc")
    True
    >>> 0 <= line_seed(7, "x") <= SEED_MAX
    True
    """
    key = f"bayes_sfc.line:{check_seed(seed, name='seed')}:{line}"
    return int.from_bytes(hashlib.sha256(key.encode("utf-8")).digest()[:4], "little")


def _key_words(key) -> list[int]:
    """The 32-bit words of a JAX key (typed or raw ``uint32``), as Python ints."""
    # lazy: this module imports with neither numpy nor JAX (--help reads SEED_MAX from it)
    import numpy as np

    if isinstance(key, np.ndarray) and key.dtype == np.uint32:      # a raw key already on the host: no JAX call
        data = key
    else:
        import jax      # lazy: seeds stays importable without JAX (the CLI's --help)

        try:
            data = jax.random.key_data(key)
        except (TypeError, ValueError):     # a raw uint32 key
            data = key
    return [int(v) for v in np.asarray(data, dtype=np.uint64).ravel()]


def numpy_seed(key, *, low: int = 0, high: int = SEED_MAX + 1) -> int:
    """An integer seed in ``low`` … ``high``−1 derived from the JAX ``key`` (for numpy, emcee, scikit-learn ...).

    The key's words are hashed by numpy's :class:`~numpy.random.SeedSequence`, so
    neighbouring keys give unrelated seeds.  The default range is that of
    :func:`check_seed` (a seed any public call accepts); Praat's is
    :func:`praat_key_seed`.

    Parameters
    ----------
    key : JAX PRNG key (typed, or raw ``uint32`` words)
        A named subkey of the call's root (:func:`subkeys`), used for nothing else.
    low, high : int, keyword-only
        The half-open range of the seed.

    Examples
    --------
    >>> k = subkeys(0, ("listener", "conversions"))
    >>> numpy_seed(k["listener"]) == numpy_seed(k["listener"])
    True
    >>> numpy_seed(k["listener"]) != numpy_seed(k["conversions"])
    True
    >>> 0 <= numpy_seed(k["listener"]) <= SEED_MAX
    True
    """
    # lazy: this module imports with neither numpy nor JAX (--help reads SEED_MAX from it)
    import numpy as np

    low, high = int(low), int(high)
    if not 0 <= low < high <= SEED_MAX + 1:
        raise ValueError(f"need 0 <= low < high <= {SEED_MAX + 1}, got low={low}, high={high}")
    word = int(np.random.SeedSequence(_key_words(key)).generate_state(1, np.uint32)[0])
    return low + word % (high - low)


def numpy_rng(key):
    """A :class:`numpy.random.Generator` seeded by every word of the JAX ``key`` (its own numpy stream).

    ``default_rng([w0, w1])`` of the key's 32-bit words: the same key gives the
    same stream, with the key's full entropy (64 bits for threefry keys).

    Examples
    --------
    >>> k = subkeys(1, ("split", "ties"))
    >>> float(numpy_rng(k["ties"]).random()) == float(numpy_rng(k["ties"]).random())
    True
    >>> float(numpy_rng(k["ties"]).random()) != float(numpy_rng(k["split"]).random())
    True
    """
    # lazy: this module imports with neither numpy nor JAX (--help reads SEED_MAX from it)
    import numpy as np

    return np.random.default_rng(_key_words(key))


def praat_key_seed(key) -> int:
    """A Praat seed (1 … :data:`PRAAT_SEED_MAX` − 1) derived from the JAX ``key`` (:func:`numpy_seed`).

    Examples
    --------
    >>> 1 <= praat_key_seed(subkeys(3, ("praat",))["praat"]) < PRAAT_SEED_MAX
    True
    """
    return numpy_seed(key, low=1, high=PRAAT_SEED_MAX)
