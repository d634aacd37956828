"""Praat TD-PSOLA (Manipulation, overlap-add) with a new pitch and duration, and energy gains.

Used by conversion and by the embedded corpus alike.

* :class:`Warp` is a piecewise-constant time stretch: the Praat DurationTier
  (two points :data:`RAMP` apart at every boundary) and its exact integral, so
  that TextGrid times and the resynthesised audio agree.
* :func:`resynthesise` runs Praat's overlap-add with a PitchTier and the Warp.
  A Manipulation's PitchTier lives on the **original** time axis (Praat applies
  the DurationTier afterwards: a pitch step at 0.4 s comes out at 0.8 s under a
  uniform stretch of 2), so pitch points are given at original times.
* :func:`gain_curve` / :func:`match_energy` put a per-segment gain on the
  output, crossfaded with a raised cosine across boundaries (no clicks), and
  refine it so that each nucleus reaches a target energy (PSOLA changes energy
  by itself: about −1 dB for −3 st, several dB on a few nuclei).
* Praat's overlap-add draws random numbers: :func:`seed_praat` makes it
  reproducible.
"""

from __future__ import annotations

import numpy as np
import parselmouth
from parselmouth.praat import call, run

__all__ = ["RAMP", "CROSSFADE", "Warp", "seed_praat", "sound", "resynthesise", "gain_curve",
           "nucleus_energy_db", "match_energy"]

#: Width of the DurationTier's step between two segments (two points this far apart).
RAMP = 0.001
#: Width of the raised-cosine crossfade of the energy gain across segment boundaries.
CROSSFADE = 0.02


def seed_praat(seed: int | None) -> None:
    """Seed Praat's random generator (its overlap-add draws random numbers), or unseed it with ``None``."""
    if seed is None:
        run("random_initializeSafelyAndUnpredictably ()\n")
    else:
        run(f"random_initializeWithSeedUnsafelyButPredictably ({int(seed)})\n")


def sound(samples: np.ndarray, sr: float):
    return parselmouth.Sound(np.asarray(samples, dtype=float), sampling_frequency=float(sr))


class Warp:
    """Piecewise-constant time stretch (original time ``u`` -> new time ``t``).

    Segment ``i`` occupies ``[bounds[i], bounds[i + 1])`` of original time and
    is stretched by ``factors[i]``; time before ``bounds[0]`` and after
    ``bounds[-1]`` is not stretched.  As a Praat DurationTier this is two points
    :data:`RAMP` apart around every boundary; :meth:`forward` integrates exactly
    that tier (piecewise-linear, held constant outside its points).
    """

    def __init__(self, bounds, factors, total: float):
        bounds = np.asarray(bounds, dtype=float)
        factors = np.asarray(factors, dtype=float)
        if len(bounds) != len(factors) + 1:
            raise ValueError("need one more boundary than factors")
        h = 0.5 * RAMP
        if bounds[0] - h < 0 or bounds[-1] + h > total or np.any(np.diff(bounds) <= RAMP):
            raise ValueError("segment boundaries must lie inside (0, total) and more than 1 ms apart")
        levels = np.concatenate([[1.0], factors, [1.0]])
        pt, pk = [], []
        for j, b in enumerate(bounds):
            pt += [b - h, b + h]
            pk += [levels[j], levels[j + 1]]
        self.total = float(total)
        self.points_t = np.asarray(pt)
        self.points_k = np.asarray(pk)
        kt = np.concatenate([[0.0], self.points_t, [self.total]])
        kk = np.concatenate([[self.points_k[0]], self.points_k, [self.points_k[-1]]])
        self._kt, self._kk = kt, kk
        seg = np.diff(kt) * 0.5 * (kk[:-1] + kk[1:])
        self._cum = np.concatenate([[0.0], np.cumsum(seg)])

    @property
    def new_total(self) -> float:
        return float(self._cum[-1])

    def forward(self, u) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        kt, kk, cum = self._kt, self._kk, self._cum
        j = np.clip(np.searchsorted(kt, u, side="right") - 1, 0, len(kt) - 2)
        d = u - kt[j]
        slope = (kk[j + 1] - kk[j]) / np.maximum(kt[j + 1] - kt[j], 1e-15)
        return cum[j] + kk[j] * d + 0.5 * slope * d * d

    def inverse(self, t) -> np.ndarray:
        """Original time of new time ``t`` (exact outside the 1 ms ramps, within µs inside)."""
        grid = np.union1d(np.linspace(0.0, self.total, int(self.total / 0.001) + 2), self._kt)
        return np.interp(np.asarray(t, dtype=float), self.forward(grid), grid)

    def duration_tier(self):
        dt = call("Create DurationTier", "stretch", 0.0, self.total)
        for t, k in zip(self.points_t, self.points_k):
            call(dt, "Add point", float(t), float(k))
        return dt


def resynthesise(samples: np.ndarray, sr: float, *, pitch_t, pitch_hz, warp: Warp, time_step: float = 0.01,
                 floor: float = 75.0, ceiling: float = 600.0, praat_seed: int | None = None) -> np.ndarray:
    """Praat overlap-add of ``samples`` with a PitchTier (points at *original* times) and the Warp."""
    if praat_seed is not None:
        seed_praat(praat_seed)
    try:
        manip = call(sound(samples, sr), "To Manipulation", time_step, floor, ceiling)
        tier = call("Create PitchTier", "new", 0.0, warp.total)
        for t, f in zip(np.asarray(pitch_t, float), np.asarray(pitch_hz, float)):
            call(tier, "Add point", float(t), float(f))
        call([tier, manip], "Replace pitch tier")
        call([warp.duration_tier(), manip], "Replace duration tier")
        out = call(manip, "Get resynthesis (overlap-add)")
    finally:
        if praat_seed is not None:
            seed_praat(None)
    return np.asarray(out.values, dtype=float).mean(axis=0)


def gain_curve(n_samples: int, sr: float, bounds_t, gains_db, *, crossfade: float = CROSSFADE) -> np.ndarray:
    """Per-sample linear gain: ``10^(g_i/20)`` over segment i.

    ``bounds_t`` (n + 1 times, seconds) delimit the n segments; the first gain
    holds before the first segment and the last after the last.  Between two
    segments the gain crosses over with a raised cosine ``crossfade`` wide,
    centred on the boundary.
    """
    g = 10.0 ** (np.asarray(gains_db, dtype=float) / 20.0)
    t = np.arange(n_samples) / sr
    out = np.full(n_samples, g[0])
    half = 0.5 * crossfade
    for b, step in zip(np.asarray(bounds_t)[1:-1], np.diff(g)):
        lo = int(np.searchsorted(t, b - half))
        hi = int(np.searchsorted(t, b + half))
        out[hi:] += step
        s = (t[lo:hi] - (b - half)) / crossfade
        out[lo:hi] += step * 0.5 * (1.0 - np.cos(np.pi * s))
    return out


def nucleus_energy_db(samples: np.ndarray, sr: float, starts, ends) -> np.ndarray:
    """``10 log10(mean(y^2))`` over each interval (sample indices rounded to the nearest)."""
    i0 = np.rint(np.asarray(starts) * sr).astype(int)
    i1 = np.maximum(np.rint(np.asarray(ends) * sr).astype(int), i0 + 1)
    c = np.concatenate([[0.0], np.cumsum(np.asarray(samples, dtype=float) ** 2)])
    i0, i1 = np.clip(i0, 0, len(samples)), np.clip(i1, 0, len(samples))
    mean = (c[i1] - c[i0]) / np.maximum(i1 - i0, 1)
    return 10.0 * np.log10(np.maximum(mean, 1e-20))


def match_energy(y: np.ndarray, sr: float, *, seg_bounds_t, target_db, nuclei, gain0_db, iterations: int = 3,
                 crossfade: float = CROSSFADE) -> tuple[np.ndarray, np.ndarray]:
    """Per-segment gains (starting from ``gain0_db``) so each nucleus of ``y`` reaches ``target_db``.

    Returns the gained audio and the gains (dB).
    """
    gain = np.asarray(gain0_db, dtype=float).copy()
    target = np.asarray(target_db, dtype=float)
    for _ in range(iterations):
        gain = gain + (target - nucleus_energy_db(y * gain_curve(len(y), sr, seg_bounds_t, gain, crossfade=crossfade),
                                                  sr, *nuclei))
    return y * gain_curve(len(y), sr, seg_bounds_t, gain, crossfade=crossfade), gain
