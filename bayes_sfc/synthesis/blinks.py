"""Blink prototype, insertion into and removal from eyelid channels (SPEC §1 "Blinks").

The prototype (:func:`blink_shape`, also :func:`prototype_blink`; the embedded
corpus generator, :mod:`bayes_sfc.synthetic`, draws its blinks with it): after
Trutoiu et al. (cited by the article), a fast and full closure followed by a
slower opening, 600 ms in all
(:data:`BLINK_DURATION`).  The closure is a raised sine reaching full closure
after :data:`BLINK_CLOSING` = 100 ms (1/6 of the blink); the opening follows
``(1 − u)² (1 + 2u)`` over the remaining 500 ms.  Closure is 0 (open) .. 1
(closed).

:func:`insert_blinks` combines the closure with the existing eyelid values by
**max** (default): a lid already half closed (a sleepy or seductive style) is
not closed further by the start of a blink, and a full blink always reaches 1.
``combine="screen"`` gives ``v + (1 − v) · closure`` instead, the rule the
embedded corpus generator uses (so its takes can be rebuilt bit for bit).
Results are clipped to [0, 1].

:func:`remove_blinks` replaces the frames of detected blinks by linear
interpolation between the last frame before and the first frame after each
blink (overlapping blinks are merged), so the continuous eyelid motion (e.g. a
style's eyelid offset) survives and the visual features see no blink spikes.
"""

from __future__ import annotations

import numpy as np

__all__ = ["BLINK_DURATION", "BLINK_CLOSING", "blink_shape", "prototype_blink", "blink_closure", "insert_blinks",
           "remove_blinks", "blink_intervals"]


#: Blink prototype: 600 ms, full closure reached after 100 ms, then a slower opening.
BLINK_DURATION = 0.6
BLINK_CLOSING = 0.1


def blink_shape(tau: np.ndarray) -> np.ndarray:
    """Eyelid closure (0 open .. 1 closed) ``tau`` seconds after a blink onset.

    A fast raised-sine closing over :data:`BLINK_CLOSING` s, then an opening
    that follows ``(1 - u) ** 2 * (1 + 2 u)`` (a smooth, slower release) until
    :data:`BLINK_DURATION`; zero outside ``[0, BLINK_DURATION]``.
    """
    tau = np.asarray(tau, dtype=float)
    out = np.zeros_like(tau)
    c = (tau >= 0) & (tau < BLINK_CLOSING)
    out[c] = np.sin(0.5 * np.pi * tau[c] / BLINK_CLOSING) ** 2
    o = (tau >= BLINK_CLOSING) & (tau <= BLINK_DURATION)
    u = (tau[o] - BLINK_CLOSING) / (BLINK_DURATION - BLINK_CLOSING)
    out[o] = (1.0 - u) ** 2 * (1.0 + 2.0 * u)
    return out


def prototype_blink(tau) -> np.ndarray:
    """Eyelid closure (0 open .. 1 closed) ``tau`` seconds after a blink onset (0 outside [0, 0.6 s])."""
    return blink_shape(np.asarray(tau, dtype=float))


def blink_closure(times, onsets, *, amplitude: float = 1.0) -> np.ndarray:
    """Closure (F,) at ``times`` of blinks starting at ``onsets``: the max over blinks of the prototype."""
    t = np.asarray(times, dtype=float)
    on = np.asarray(onsets, dtype=float).ravel()
    if on.size == 0:
        return np.zeros_like(t)
    return float(amplitude) * blink_shape(t[:, None] - on[None, :]).max(axis=1)


def insert_blinks(times, eyelid_values, onsets, *, amplitude: float = 1.0, combine: str = "max") -> np.ndarray:
    """Eyelid values with prototype blinks inserted at ``onsets``.

    Parameters
    ----------
    times : (F,) frame times, seconds
    eyelid_values : (F,) or (F, k) eyelid channel values (every column gets the same blinks)
    onsets : blink onset times, seconds
    amplitude : float
        Peak closure of the inserted blinks (1: full closure).
    combine : "max" or "screen"
        ``max(v, closure)`` (default) or ``v + (1 − v) · closure`` (the embedded corpus's rule).

    Returns
    -------
    ndarray, same shape as ``eyelid_values``, clipped to [0, 1].
    """
    v = np.asarray(eyelid_values, dtype=float)
    t = np.asarray(times, dtype=float)
    if v.shape[0] != t.shape[0]:
        raise ValueError(f"{t.shape[0]} times but {v.shape[0]} eyelid frames")
    c = blink_closure(t, onsets, amplitude=amplitude)
    if v.ndim == 2:
        c = c[:, None]
    if combine == "max":
        out = np.maximum(v, c)
    elif combine == "screen":
        out = v + (1.0 - v) * c
    else:
        raise ValueError(f"combine must be 'max' or 'screen', got {combine!r}")
    return np.clip(out, 0.0, 1.0)


def blink_intervals(onsets, durations) -> list[tuple[float, float]]:
    """``[onset, onset + duration]`` spans, sorted, overlapping or touching spans merged."""
    on = np.asarray(onsets, dtype=float).ravel()
    du = np.broadcast_to(np.asarray(durations, dtype=float), on.shape)
    spans = sorted(zip(on.tolist(), (on + du).tolist()))
    merged: list[list[float]] = []
    for a, b in spans:
        if merged and a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    return [(a, b) for a, b in merged]


def remove_blinks(times, eyelid_values, onsets, durations) -> np.ndarray:
    """Eyelid values with the frames of each blink replaced by linear interpolation.

    Frames with ``onset <= t <= onset + duration`` are replaced by the straight
    line between the last frame before the span and the first frame after it
    (held constant when the span touches the start or the end of the take).

    Parameters
    ----------
    times : (F,) seconds
    eyelid_values : (F,) or (F, k)
    onsets, durations : blinks (seconds); ``durations`` may be a scalar

    Returns
    -------
    ndarray, same shape as ``eyelid_values``.
    """
    t = np.asarray(times, dtype=float)
    v = np.array(eyelid_values, dtype=float, copy=True)
    if v.shape[0] != t.shape[0]:
        raise ValueError(f"{t.shape[0]} times but {v.shape[0]} eyelid frames")
    flat = v.ndim == 1
    if flat:
        v = v[:, None]
    keep = np.ones(t.shape[0], dtype=bool)
    for a, b in blink_intervals(onsets, durations):
        keep &= ~((t >= a) & (t <= b))
    if keep.all():
        return v[:, 0] if flat else v
    if not keep.any():
        raise ValueError("the blinks cover every frame: nothing left to interpolate from")
    for c in range(v.shape[1]):
        v[~keep, c] = np.interp(t[~keep], t[keep], v[keep, c])
    return v[:, 0] if flat else v
