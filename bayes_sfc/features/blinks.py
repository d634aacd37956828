"""Blink detection in eyelid channels, and blink statistics (SPEC §1 "Blinks").

Signal
------
The eyelid signal is the mean of the map's ``eyelids`` channels (ARKit
``eyeBlinkLeft``/``eyeBlinkRight``; FACEGOOD ``eye_blink1/2_l/r``), 0 open ..
1 closed (:func:`eyelid_signal`).

Detection rule (:func:`detect_blinks`)
--------------------------------------
1. **Baseline**: a running lower quantile (``baseline_quantile`` = 0.2) of
   the signal over ``baseline_window`` (2 s; the window is truncated at the ends
   of the take, not padded).  Blinks only ever raise the signal, so a low
   quantile follows slow eyelid motion (a style's heavy lids, a squint) and
   ignores blinks even when they fill up to ~80 % of the window; a running
   median failed once blinks came faster than about one a second (measured:
   recall 0.97 at a 1 s mean interval, 1.00 with the 0.2 quantile).
2. **Excursion** ``d = signal − baseline``; its per-take maximum ``A`` is the
   amplitude reference.  If ``A < min_amplitude`` (0.2 weight units) the take
   has **no blinks** (a flat or merely noisy eyelid track).
3. **Threshold with hysteresis**: a blink is a peak of ``d`` above the *high*
   level ``h = high · A`` (``high`` = 0.5: half the take's deepest closure) that
   stands out by at least ``h / 2`` from the dips beside it (so two overlapping
   blinks are two peaks); peaks closer than ``min_gap`` (0.25 s) keep the
   higher one.  Going back from the peak, the blink starts at the *foot*: the
   first frame at or below ``f = low · A`` (``low`` = 0.1) or a local minimum,
   whichever comes first; going forward it ends at the first frame at or below
   the *release* level ``r = release · A`` (``release`` = 0.02) or a local
   minimum.  ``threshold=`` gives ``h`` directly (weight units above the
   baseline); ``f`` and ``r`` keep their ratios to it.
4. **Onset** = time of the foot frame (or of the dip between two overlapping
   blinks); **duration** = from the onset to the end frame; **peak** = the
   eyelid value at the peak frame.

The release level is lower than the foot so that
:func:`bayes_sfc.synthesis.blinks.remove_blinks` takes out nearly the whole slow
opening (the corpus's blinks come out at their full 0.6 s); the foot stays at
0.1 because walking further back follows a rising baseline and makes onsets
early.  At 30 fps the onset is the frame just before the closing starts, or the
first frame of the closing when that frame is still below the foot level.  A
blink already under way at the first frame gets onset ``times[0]``; one that
starts in the last ~100 ms of a take (closure not reached) is not seen.

Limits: the thresholds are relative to the take's deepest closure, so partial
closures below half of it are not blinks, and a take whose only eyelid motion is
partial closures (above ``min_amplitude``) has them counted as blinks.

Measured on the embedded corpus (``generate_corpus(n_sentences=2)``, 28 takes):
14 of the 14 visible blinks found, no false detection, onsets −0.3 … +0.6
frames from the truth (2 further onsets lie within one frame of a take's end).
On 10-minute simulated tracks (mean intervals 1-3 s, drifting baseline, noise
up to 0.01): recall and precision 1.0, onsets −0.4 … +1.5 frames.

Measured on the five FACEGOOD takes: every eyelid control is exactly 0 in every
frame, so ``A = 0`` and no blink is detected (0 blinks/min): these takes carry
no blink information.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..corpus.channels import assign, detect_channel_map, load_channel_map
from ..errors import InputError
from scipy.signal import find_peaks

__all__ = ["MIN_AMPLITUDE", "HIGH", "LOW", "RELEASE", "MIN_GAP", "BASELINE_WINDOW", "BASELINE_QUANTILE", "Blinks",
           "BlinkStats", "eyelid_signal", "running_quantile", "detection_levels", "detect_blinks",
           "blink_statistics", "pooled_blink_statistics"]

MIN_AMPLITUDE = 0.2
HIGH = 0.5
LOW = 0.1
RELEASE = 0.02
MIN_GAP = 0.25
BASELINE_WINDOW = 2.0
BASELINE_QUANTILE = 0.2


class Blinks(NamedTuple):
    """Detected blinks: ``onsets``, ``durations`` (s) and ``peaks`` (eyelid value at maximum closure)."""

    onsets: np.ndarray
    durations: np.ndarray
    peaks: np.ndarray


class BlinkStats(NamedTuple):
    """Blink statistics of one take or of several pooled.

    ``ibi_*`` are over inter-blink intervals between consecutive onsets of the
    same take (NaN when there are fewer than 1 resp. 2 intervals); ``ibi_sd``
    uses ``ddof=1``.
    """

    n_blinks: int
    duration: float
    rate_per_min: float
    n_intervals: int
    ibi_mean: float
    ibi_sd: float


def eyelid_signal(values, channels, cmap=None, *, path=None) -> np.ndarray:
    """Mean of the ``eyelids`` channels of a motion (F, C) -> (F,).

    ``cmap``: a channel map or its name (default: detected from ``channels``).

    Raises
    ------
    InputError
        The map has no eyelid channel among ``channels``.
    """
    cm = detect_channel_map(channels, path=path) if cmap is None else load_channel_map(cmap)
    idx = assign(list(channels), cm, strict=False).get("eyelids", [])
    if not idx:
        raise InputError(path, f"no eyelid channel of channel map {cm.name!r} among the motion's channels")
    return np.asarray(values, dtype=float)[:, idx].mean(axis=1)


def _signal(eyelid_values) -> np.ndarray:
    x = np.asarray(eyelid_values, dtype=float)
    if x.ndim == 2:
        x = x.mean(axis=1)
    if x.ndim != 1:
        raise ValueError(f"eyelid values must be (F,) or (F, k), got shape {np.shape(eyelid_values)}")
    if not np.all(np.isfinite(x)):
        raise ValueError("eyelid values hold NaN or infinite values")
    return x


def running_quantile(x, width: int, q: float = BASELINE_QUANTILE) -> np.ndarray:
    """Quantile ``q`` over a centred window of ``width`` frames, truncated at the ends (no padding values).

    Padding by repeating the edge value (``mode="nearest"``) would turn a blink
    cut by the end of the take into "baseline".
    """
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return x.copy()
    h = int(width) // 2
    padded = np.concatenate([np.full(h, np.nan), x, np.full(h, np.nan)])
    win = np.lib.stride_tricks.sliding_window_view(padded, 2 * h + 1)
    return np.nanquantile(win, float(q), axis=1)


def _frames(seconds: float, dt: float) -> int:
    return max(1, int(round(seconds / dt)))


def detection_levels(times, eyelid_values, *, threshold: float | None = None, min_amplitude: float = MIN_AMPLITUDE,
                     high: float = HIGH, low: float = LOW, baseline_window: float = BASELINE_WINDOW,
                     baseline_quantile: float = BASELINE_QUANTILE) -> dict:
    """The quantities of the detection rule: ``baseline`` (F,), ``excursion`` (F,), ``amplitude``,
    ``high`` and ``foot`` levels (above the baseline), and ``active`` (False: no blinks by rule 2)."""
    t = np.asarray(times, dtype=float)
    x = _signal(eyelid_values)
    if t.shape != x.shape:
        raise ValueError(f"{t.size} times but {x.size} eyelid frames")
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0 / 30
    base = running_quantile(x, _frames(baseline_window, dt) | 1, baseline_quantile)
    d = x - base
    amp = float(d.max()) if d.size else 0.0
    if threshold is None:
        h, f = high * amp, low * amp
        active = amp >= min_amplitude
    else:
        h = float(threshold)
        f = h * low / high
        active = amp >= h and h > 0
    return {"baseline": base, "excursion": d, "amplitude": amp, "high": h, "foot": f, "active": bool(active),
            "dt": dt}


def detect_blinks(times, eyelid_values, *, threshold: float | None = None, min_gap: float = MIN_GAP,
                  min_amplitude: float = MIN_AMPLITUDE, high: float = HIGH, low: float = LOW, release: float = RELEASE,
                  baseline_window: float = BASELINE_WINDOW, baseline_quantile: float = BASELINE_QUANTILE) -> Blinks:
    # over 60 lines: a 21-line docstring; the body (~40 lines) is one peak-picking pass (levels, peaks, onsets and ends, the min-gap rule) over shared arrays
    """Blinks of one take (see the module docstring for the rule).

    Parameters
    ----------
    times : (F,) frame times, seconds (increasing)
    eyelid_values : (F,) or (F, k)
        Eyelid closure; several columns (left/right) are averaged.
    threshold : float, optional
        High level above the baseline (weight units); default ``high · A``.
    min_gap : float
        Shortest time between two blink peaks (s).
    min_amplitude, high, low, release, baseline_window, baseline_quantile : see the module docstring.

    Returns
    -------
    Blinks
        ``onsets``, ``durations``, ``peaks`` (float arrays, sorted by onset).
    """
    t = np.asarray(times, dtype=float)
    x = _signal(eyelid_values)
    empty = Blinks(np.zeros(0), np.zeros(0), np.zeros(0))
    if x.size < 3:
        return empty
    lv = detection_levels(t, x, threshold=threshold, min_amplitude=min_amplitude, high=high, low=low,
                          baseline_window=baseline_window, baseline_quantile=baseline_quantile)
    if not lv["active"]:
        return empty
    d, h, f = lv["excursion"], lv["high"], lv["foot"]
    r = f * release / low
    # pad with the foot level so a blink at either end is still a peak
    pad = np.concatenate([[min(f, d[0])], d, [min(f, d[-1])]])
    pk, _ = find_peaks(pad, height=h, prominence=0.5 * h, distance=_frames(min_gap, lv["dt"]))
    pk = pk - 1
    n = x.size
    onsets, ends = [], []
    for p in pk:
        i = p
        while i > 0 and d[i] > f and d[i - 1] < d[i]:
            i -= 1
        j = p
        while j < n - 1 and d[j] > r and d[j + 1] < d[j]:
            j += 1
        onsets.append(i)
        ends.append(j)
    on = np.asarray(onsets, int)
    en = np.asarray(ends, int)
    # onsets closer than min_gap: keep the deeper blink
    keep = np.ones(pk.size, bool)
    for k in range(1, pk.size):
        prev = np.flatnonzero(keep[:k])
        if prev.size and t[on[k]] - t[on[prev[-1]]] < min_gap:
            q = prev[-1]
            if d[pk[k]] > d[pk[q]]:
                keep[q] = False
            else:
                keep[k] = False
    on, en, pk = on[keep], en[keep], pk[keep]
    return Blinks(onsets=t[on].astype(float), durations=(t[en] - t[on]).astype(float), peaks=x[pk].astype(float))


def blink_statistics(onsets, duration: float) -> BlinkStats:
    """Blink count, rate (per minute) and inter-blink intervals of one take of ``duration`` seconds."""
    return pooled_blink_statistics([(onsets, duration)])


def pooled_blink_statistics(takes) -> BlinkStats:
    """Statistics pooled over takes ``[(onsets, duration), ...]``: rate = all blinks / all minutes;
    intervals only between onsets of the same take."""
    n, total, ibis = 0, 0.0, []
    for onsets, duration in takes:
        on = np.sort(np.asarray(onsets, dtype=float).ravel())
        n += on.size
        total += float(duration)
        ibis.extend(np.diff(on).tolist())
    ibis = np.asarray(ibis, float)
    return BlinkStats(n_blinks=int(n), duration=total, rate_per_min=60.0 * n / total if total > 0 else float("nan"),
                      n_intervals=int(ibis.size), ibi_mean=float(ibis.mean()) if ibis.size else float("nan"),
                      ibi_sd=float(ibis.std(ddof=1)) if ibis.size > 1 else float("nan"))
