"""Facial motion of the embedded corpus (30 fps, ARKit-style channel names).

The *base* motion of an actor saying a sentence is built once, in the neutral
take's time, from

* articulation: per-phone targets of four latent gestures (jaw opening, lip
  rounding, lip spreading, lip closure, plus lower-lip tuck for f/v) placed at
  25 % and 75 % of every phone and pause, joined linearly and smoothed with a
  20 ms Gaussian (coarticulation), mapped to jaw and mouth blendshapes;
* head: three slow sinusoids per rotation axis (0.1-0.7 Hz, 0.2-0.8 degrees)
  plus a small nod (1 degree, Gaussian of 120 ms) on accented syllables (the
  last one and about a third of the others), which also raise the brows;
* gaze: fixations held 0.4-1.5 s with small random directions, 15 ms saccades,
  written as the eight ``eyeLook*`` channels;
* small constant resting values for the other channels.

The neutral take's motion is the base motion plus blinks.  An expressive take's
motion is the base motion read through the inverse of its time warp (so it
follows the stretched timing, phone by phone), plus the style's per-syllable
motion deltas (placed at 20/50/80 % of each expressive syllable, joined
linearly, held before the first and after the last syllable), plus blinks of its
own.  Blendshapes are clipped to [0, 1]; head rotations are in degrees.
"""

from __future__ import annotations

import io

import numpy as np
from scipy.ndimage import gaussian_filter1d

from ..corpus.inventory import get_inventory
from .prototypes import (BLINK_MIN_INTERVAL, HEAD_CHANNELS, MOTION_CHANNELS, NUCLEUS_POINTS,
                         blink_shape)

__all__ = ["FPS", "GRID_STEP", "BaseMotion", "base_motion", "frame_times", "draw_blinks",
           "take_motion", "motion_csv"]

FPS = 30.0
#: Step of the fine grid the base motion is built on (seconds).
GRID_STEP = 0.002

_FR = get_inventory("fr-ipa")
_OPEN = {"a": .55, "ɑ": .55, "ɛ": .40, "ɔ": .40, "œ": .40, "ɑ̃": .42, "ɛ̃": .40, "ɔ̃": .38, "œ̃": .38,
         "ɒ̃": .42, "ɐ": .45, "ɜ": .38, "e": .28, "o": .28, "ø": .28, "ə": .26, "i": .15, "y": .14,
         "u": .14, "ɪ": .18, "ʊ": .18, "ʏ": .18, "p": .03, "b": .03, "m": .04, "f": .08, "v": .08}
_ROUND = {"u": .70, "y": .60, "o": .60, "ɔ": .45, "ø": .50, "œ": .35, "ɔ̃": .50, "œ̃": .30, "ʊ": .50,
          "ʏ": .50, "w": .60, "ɥ": .50, "ʃ": .40, "ʒ": .40}
_SPREAD = {"i": .50, "e": .40, "ɛ": .30, "ɛ̃": .30, "ɪ": .40, "j": .30}
_CLOSE = {"p": 1.0, "b": 1.0, "m": 1.0}
_TUCK = {"f": 1.0, "v": 1.0}
_REST = {"open": .04, "round": 0.0, "spread": 0.0, "close": .15, "tuck": 0.0}

#: Resting values of channels not otherwise driven.
_CONST = {"browDownLeft": .04, "browDownRight": .04, "eyeBlinkLeft": .06, "eyeBlinkRight": .06,
          "eyeSquintLeft": .05, "eyeSquintRight": .05, "eyeWideLeft": .03, "eyeWideRight": .03,
          "jawForward": .02, "mouthLeft": .02, "mouthFrownLeft": .03, "mouthFrownRight": .03,
          "mouthDimpleLeft": .03, "mouthDimpleRight": .03, "cheekSquintLeft": .04,
          "cheekSquintRight": .04, "noseSneerLeft": .02, "noseSneerRight": .02}


class BaseMotion:
    """Base motion on a fine grid of neutral time; ``at(u)`` reads it at any times."""

    def __init__(self, grid: np.ndarray, values: np.ndarray):
        self.grid = grid
        self.values = values  # (G, C) in MOTION_CHANNELS order

    def at(self, u: np.ndarray) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        idx = np.clip((u - self.grid[0]) / GRID_STEP, 0, len(self.grid) - 1)
        i0 = np.floor(idx).astype(int)
        i1 = np.minimum(i0 + 1, len(self.grid) - 1)
        w = (idx - i0)[:, None]
        return self.values[i0] * (1 - w) + self.values[i1] * w


def _latents(label: str) -> dict:
    if not label:
        return _REST
    p = _FR.normalise(label)
    vowel = _FR.is_vowel(p)
    return {"open": _OPEN.get(p, .30 if vowel else .14), "round": _ROUND.get(p, 0.0),
            "spread": _SPREAD.get(p, 0.0), "close": _CLOSE.get(p, 0.0), "tuck": _TUCK.get(p, 0.0)}


def _bump(grid, centres, width):
    if len(centres) == 0:
        return np.zeros_like(grid)
    return np.exp(-0.5 * ((grid[:, None] - np.asarray(centres)[None, :]) / width) ** 2).sum(axis=1)


def base_motion(phones, nucleus_mid, duration: float, rng: np.random.Generator) -> BaseMotion:
    """The base motion of one actor saying one sentence (neutral time).

    Parameters
    ----------
    phones : sequence of (start, end, label)
        Every interval of the take, pauses (empty labels) included, covering [0, duration].
    nucleus_mid : sequence of float
        Mid-times of the syllables' vocalic nuclei.
    duration : float
    rng : numpy Generator (keyed by actor and sentence)
    """
    grid = np.arange(0.0, duration + GRID_STEP, GRID_STEP)
    ch = {c: np.zeros_like(grid) for c in MOTION_CHANNELS}
    spread = _articulation(ch, grid, phones)
    _head_and_brows(ch, grid, nucleus_mid, rng)      # the rng's draws in this order: head, then gaze
    _gaze(ch, grid, duration, rng, spread)
    values = np.stack([np.asarray(ch[c], dtype=float) for c in MOTION_CHANNELS], axis=1)
    return BaseMotion(grid, values)


def _articulation(ch: dict, grid, phones):
    """Mouth and jaw channels from the phones' articulatory latents (in place); returns the lip spread."""
    tt, lat = [], {k: [] for k in _REST}
    for a, b, lab in phones:
        la = _latents(lab)
        for q in (0.25, 0.75):
            tt.append(a + q * (b - a))
            for k in lat:
                lat[k].append(la[k])
    tt = np.asarray(tt)
    sig = 0.02 / GRID_STEP
    L = {k: np.clip(gaussian_filter1d(np.interp(grid, tt, np.asarray(v)), sig, mode="nearest"), 0, 1)
         for k, v in lat.items()}
    o, r, s, c, f = L["open"], L["round"], L["spread"], L["close"], L["tuck"]
    ch["jawOpen"] = o
    ch["mouthClose"] = 0.5 * c
    ch["mouthFunnel"] = 0.5 * r * (o + 0.3)
    ch["mouthPucker"] = 0.6 * r
    for side in ("Left", "Right"):
        ch["mouthStretch" + side] = 0.35 * s
        ch["mouthLowerDown" + side] = 0.5 * o * (1 - r)
        ch["mouthUpperUp" + side] = 0.25 * s + 0.1 * o
        ch["mouthPress" + side] = 0.3 * c
        ch["mouthSmile" + side] = 0.05 + 0.1 * s
    ch["mouthRollLower"] = 0.5 * f
    ch["mouthRollUpper"] = 0.2 * c
    ch["mouthShrugLower"] = 0.15 * r + 0.1 * c
    ch["mouthShrugUpper"] = 0.1 * r
    ch["cheekPuff"] = 0.01 + 0.05 * c
    for k, v in _CONST.items():
        ch[k] = np.full_like(grid, v)
    return s


def _head_and_brows(ch: dict, grid, nucleus_mid, rng) -> None:
    """Head: slow sway plus nods on accented syllables (a third, and the last); brows raised with the nods."""
    nuc = np.asarray(nucleus_mid, dtype=float)
    accented = rng.random(len(nuc)) < 1 / 3
    if len(nuc):
        accented[-1] = True
    acc = nuc[accented]
    nod = _bump(grid, acc, 0.12)
    for name in HEAD_CHANNELS:
        amp = rng.uniform(0.2, 0.8, 3)
        freq = rng.uniform(0.1, 0.7, 3)
        ph = rng.uniform(0, 2 * np.pi, 3)
        ch[name] = (amp[None, :] * np.sin(2 * np.pi * freq[None, :] * grid[:, None] + ph[None, :])).sum(axis=1)
    ch["headPitch"] = ch["headPitch"] + 1.0 * nod
    brow = _bump(grid, acc, 0.10)
    ch["browInnerUp"] = 0.08 + 0.06 * brow
    ch["browOuterUpLeft"] = 0.06 + 0.05 * brow
    ch["browOuterUpRight"] = 0.06 + 0.05 * brow


def _gaze(ch: dict, grid, duration: float, rng, spread) -> None:
    """Gaze: fixations and fast saccades; the eye squint follows the lip spread."""
    starts = [0.0]
    while starts[-1] < duration:
        starts.append(starts[-1] + rng.uniform(0.4, 1.5))
    starts = np.asarray(starts)
    h = rng.normal(0.0, 0.08, len(starts))
    v = rng.normal(-0.03, 0.05, len(starts))
    k = np.clip(np.searchsorted(starts, grid, side="right") - 1, 0, len(starts) - 1)
    hs = gaussian_filter1d(h[k], 0.015 / GRID_STEP, mode="nearest")
    vs = gaussian_filter1d(v[k], 0.015 / GRID_STEP, mode="nearest")
    ch["eyeLookUpLeft"] = ch["eyeLookUpRight"] = np.maximum(vs, 0)
    ch["eyeLookDownLeft"] = ch["eyeLookDownRight"] = np.maximum(-vs, 0)
    ch["eyeLookOutLeft"] = ch["eyeLookInRight"] = np.maximum(hs, 0)
    ch["eyeLookInLeft"] = ch["eyeLookOutRight"] = np.maximum(-hs, 0)
    ch["eyeSquintLeft"] = ch["eyeSquintLeft"] + 0.1 * spread
    ch["eyeSquintRight"] = ch["eyeSquintRight"] + 0.1 * spread


def frame_times(duration: float) -> np.ndarray:
    """Frame times at :data:`FPS` from 0 up to ``duration``."""
    n = int(np.floor(duration * FPS + 1e-9)) + 1
    return np.arange(n) / FPS


def draw_blinks(duration: float, mean: float, sd: float, rng: np.random.Generator) -> np.ndarray:
    """Blink onsets: intervals from N(mean, sd) truncated above the minimum, from t = 0."""
    onsets = []
    t = 0.0
    while True:
        iv = rng.normal(mean, sd)
        while iv <= BLINK_MIN_INTERVAL:
            iv = rng.normal(mean, sd)
        t += iv
        if t >= duration:
            break
        onsets.append(t)
    return np.asarray(onsets)


def take_motion(times: np.ndarray, base_values: np.ndarray, *, delta_points: np.ndarray | None = None,
                deltas: dict | None = None, blink_onsets: np.ndarray = ()) -> np.ndarray:
    """Frames (T, C) of one take.

    Parameters
    ----------
    times : (T,) frame times of the take
    base_values : (T, C) the base motion read at the frames' neutral times
    delta_points : (n, 3) times of the 20/50/80 % points of the take's syllables
    deltas : {channel: (n,)} per-syllable style deltas (already including take noise)
    blink_onsets : blink onset times of the take
    """
    out = np.array(base_values, dtype=float, copy=True)
    idx = {c: i for i, c in enumerate(MOTION_CHANNELS)}
    if deltas:
        pts = np.asarray(delta_points, dtype=float).ravel()
        for c, v in deltas.items():
            out[:, idx[c]] += np.interp(times, pts, np.repeat(np.asarray(v, dtype=float), len(NUCLEUS_POINTS)))
    head = [idx[c] for c in HEAD_CHANNELS]
    bs = np.ones(out.shape[1], dtype=bool)
    bs[head] = False
    out[:, bs] = np.clip(out[:, bs], 0.0, 1.0)
    onsets = np.asarray(blink_onsets, dtype=float)
    if onsets.size:
        closure = blink_shape(times[:, None] - onsets[None, :]).max(axis=1)
        for c in ("eyeBlinkLeft", "eyeBlinkRight"):
            lid = out[:, idx[c]]
            out[:, idx[c]] = np.clip(lid + (1.0 - lid) * closure, 0.0, 1.0)
    return out


def motion_csv(times: np.ndarray, frames: np.ndarray) -> str:
    """CSV text: ``time`` then :data:`MOTION_CHANNELS` (degrees for head, weights otherwise)."""
    buf = io.StringIO()
    buf.write(",".join(("time",) + MOTION_CHANNELS) + "\n")
    data = np.column_stack([np.round(times, 6), np.round(frames, 5)]) + 0.0  # + 0.0: no "-0.00000"
    np.savetxt(buf, data, fmt=["%.6f"] + ["%.5f"] * frames.shape[1], delimiter=",")
    return buf.getvalue()
