"""A look-ahead peak limiter: only the samples near an over-full-scale peak are turned down.

A variant whose peak would pass full scale used to be scaled down *as a whole*.
WORLD's resynthesis raises a take's crest factor (its pulses are phase-aligned):
on the EmoDB neutral takes the unchanged WORLD copy peaked at about 1.2 × the
original, so a whole-take gain took about 1.75 dB off every WORLD variant, and
the eGeMAPS loudness of WORLD copies sat 0.84 per-speaker sd below their
originals (``reports/voice_model.md``).  Loudness carries attitude, so that
gain was a change of style nobody asked for.

:func:`limit_peaks` instead builds a gain curve ``g(t) ≤ 1``:

1. the gain each sample needs, ``min(1, limit / |y|)``;
2. its running minimum over ``2h + 1`` samples (``h = window_s · sr``);
3. that smoothed by a normalised Hann window of ``2h + 1`` samples.

Each value of step 3 at a peak sample ``p`` averages step-2 values whose windows
all contain ``p``, so ``g(p)`` never exceeds the gain ``p`` needs: the output
peak is at most ``limit`` (the curve is also capped by step 1, which only
removes rounding; a final clip at ±1 is a guard).  The gain moves over about ``2 window_s`` (10 ms by
default), slow enough not to add roughness to a voice at 80–500 Hz and short
enough to leave the syllables' energy contour alone.

Written here rather than taken from a library: scipy has no limiter, and the
audio-production packages on PyPI that have one (e.g. ``pedalboard``) bring a
C++ framework for these twenty lines of ``scipy.ndimage``.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import minimum_filter1d
from scipy.signal.windows import hann

__all__ = ["limit_peaks", "nucleus_gain_db", "WINDOW_S"]

#: half-width (s) of the limiter's running minimum and of its smoothing window
WINDOW_S = 0.005


def limit_peaks(y: np.ndarray, sr: int, *, limit: float, window_s: float = WINDOW_S) -> tuple[np.ndarray, np.ndarray]:
    """``y`` with its peaks above ``limit`` turned down locally, and the gain curve applied.

    Parameters
    ----------
    y : (n,) float audio
    sr : sample rate (Hz)
    limit : the largest absolute sample value allowed (> 0)
    window_s : half-width (s) of the gain's running minimum and smoothing

    Returns
    -------
    out : (n,) the limited audio, ``|out| ≤ limit``
    gain : (n,) the gain applied, in (0, 1]; all ones when no sample passes ``limit``

    Examples
    --------
    >>> sr = 16000; t = np.arange(sr) / sr
    >>> y = 0.5 * np.sin(2 * np.pi * 200 * t); y[8000] = 1.5        # one click over full scale
    >>> out, g = limit_peaks(y, sr, limit=0.99)
    >>> bool(np.abs(out).max() <= 0.99), bool(np.all(g[:7800] == 1.0)), bool(np.all(g[8200:] == 1.0))
    (True, True, True)
    """
    y = np.asarray(y, float)
    if limit <= 0:
        raise ValueError(f"limit must be > 0, got {limit}")
    a = np.abs(y)
    if not len(y) or a.max() <= limit:
        return y.copy(), np.ones(len(y))
    need = np.minimum(1.0, limit / np.maximum(a, 1e-12))
    h = max(1, int(round(window_s * sr)))
    floor = minimum_filter1d(need, size=2 * h + 1, mode="nearest")
    w = hann(2 * h + 3)[1:-1]           # 2h + 1 strictly positive taps
    w /= w.sum()
    smooth = np.convolve(np.pad(floor, h, mode="edge"), w, mode="valid")
    gain = np.minimum(smooth, need)       # equal up to rounding (module docstring): keeps |out| <= limit exactly
    return np.clip(y * gain, -1.0, 1.0), gain


def nucleus_gain_db(y: np.ndarray, gain: np.ndarray, sr: int, nuclei) -> np.ndarray:
    """The energy change (dB) the gain curve made in each nucleus ``(start, end)`` (s) of ``y`` (before limiting)."""
    out = np.zeros(len(nuclei))
    for i, (a, b) in enumerate(nuclei):
        s = slice(max(0, int(round(a * sr))), max(0, int(round(b * sr))))
        e = float(np.sum(y[s] ** 2))
        out[i] = 10.0 * np.log10(float(np.sum((gain[s] * y[s]) ** 2)) / e) if e > 0 else 0.0
    return out
