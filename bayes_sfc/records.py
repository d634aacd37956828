"""Named-array records for ``npz`` files: one prefix, one JSON format record, the checks on reading.

A saved model keeps each part (GV posterior, baseline, blink posterior, face
NMF) as plain arrays (str, bool, int, float: loadable with
``allow_pickle=False``) whose names share a prefix (``gv_mu``, ``bl_V``, …), plus
one 0-d string array holding a JSON record with the part's ``kind`` and
``version``.  :func:`pack` writes such a record, :func:`unpack` reads one back
(missing arrays → ``KeyError``, a foreign kind or version → ``ValueError``),
and :func:`check_shapes` checks the shapes that must fit together.  The
``*_to_arrays`` / ``*_from_arrays`` functions of those parts are built on these
three.

Examples
--------
>>> import numpy as np
>>> from bayes_sfc.records import pack, unpack
>>> d = pack("toy", {"w": np.zeros((2, 3))}, meta={"kind": "bayes_sfc.toy", "version": 1})
>>> sorted(d)
['toy_format', 'toy_w']
>>> arrays, meta = unpack(d, "toy", ["w"], what="toy", kind="bayes_sfc.toy", version=1)
>>> arrays["w"].shape, meta["version"]
((2, 3), 1)
"""

from __future__ import annotations

import json
from typing import Any, Mapping, Sequence

import numpy as np

__all__ = ["pack", "unpack", "check_shapes"]


def pack(prefix: str, arrays: Mapping[str, Any], *, meta: dict, meta_key: str = "format") -> dict[str, np.ndarray]:
    """``{prefix_name: array}`` for each of ``arrays``, and ``prefix_<meta_key>``: ``meta`` as JSON.

    Parameters
    ----------
    prefix : str
        Shared by every array name, so that several records can share one file.
    arrays : mapping of str to array-like
        Plain arrays (no objects); each goes through :func:`numpy.asarray` unchanged.
    meta : dict
        JSON-able; must hold ``kind`` (and should hold ``version``).  Keys are sorted,
        so the same record gives the same bytes.
    meta_key : str, optional
        Name of the record's JSON array after the prefix (default ``format``).
    """
    if "kind" not in meta:
        raise ValueError("a record's meta needs a 'kind'")
    out = {f"{prefix}_{name}": np.asarray(value) for name, value in arrays.items()}
    out[f"{prefix}_{meta_key}"] = np.asarray(json.dumps(meta, sort_keys=True))
    return out


def unpack(d, prefix: str, names: Sequence[str], *, what: str, kind: str, version: int | None = None,
           meta_key: str = "format") -> tuple[dict[str, np.ndarray], dict]:
    """The arrays ``names`` of the record ``prefix`` in ``d`` (a dict or an open ``np.load`` file), and its meta.

    Raises
    ------
    KeyError
        An array (or the meta record) is missing; the message names them all, as
        ``<what> arrays missing: ...``.
    ValueError
        The meta's ``kind`` is not ``kind``, or its ``version`` is not ``version``
        (when given): ``not a bayes_sfc <what> (format {...})``.
    """
    keys = [f"{prefix}_{n}" for n in (*names, meta_key)]
    missing = [k for k in keys if k not in d]
    if missing:
        raise KeyError(f"{what} arrays missing: {', '.join(missing)}")
    try:
        meta = json.loads(str(np.asarray(d[f"{prefix}_{meta_key}"])))
    except json.JSONDecodeError:
        meta = None
    if not isinstance(meta, dict) or meta.get("kind") != kind or (version is not None and meta.get("version") != version):
        raise ValueError(f"not a bayes_sfc {what} (format {meta!r})")
    return {n: np.asarray(d[f"{prefix}_{n}"]) for n in names}, meta


def check_shapes(arrays: Mapping[str, np.ndarray], expected: Mapping[str, tuple], *, what: str) -> None:
    """Raise ``ValueError`` (``<what> array 'f' has shape (…), expected (…)``) for the first array whose
    shape is not the expected one."""
    for name, shape in expected.items():
        if tuple(arrays[name].shape) != tuple(shape):
            raise ValueError(f"{what} array {name!r} has shape {arrays[name].shape}, expected {tuple(shape)}")
