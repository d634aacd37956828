"""Motion reconstruction for a variant (SPEC §1 "Generation", step 4).

From a variant's differential contours (20/50/80 % of every *neutral* syllable,
virtual syllables included):

1. the points are placed in the neutral take's time and interpolated with a
   cubic spline (:class:`scipy.interpolate.CubicSpline`, natural ends; held
   constant before the first and after the last point);
2. face groups are re-projected from NMF activations to blendshapes
   (``Δ activations @ components``);
3. the differential is added to the neutral motion;
4. the result is warped at phone level onto the variant's new timing
   (the same time map as the audio, pauses included);
5. the neutral take's blinks are removed from the eyelid channels and the
   variant's own blinks (drawn from the blink posterior, when the model has
   one) are inserted as the 600 ms prototype;
6. values are clipped to each channel group's valid range.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from ..corpus.motion import Motion
from ..errors import InputError
from ..features.acoustic import POINTS
from ..features.visual import syllable_spans
from .blinks import insert_blinks, remove_blinks

__all__ = ["differential_frames", "reconstruct_motion"]


def differential_frames(times: np.ndarray, spans: np.ndarray, flat_points: np.ndarray, n_channels: int,
                        *, points=POINTS) -> np.ndarray:
    """(frames, channels) from (rows, channels * 3) stylised points by cubic-spline interpolation."""
    at = (spans[:, :1] + np.asarray(points)[None] * (spans[:, 1:] - spans[:, :1])).ravel()    # (rows * 3,)
    vals = np.asarray(flat_points, float).reshape(len(spans), n_channels, len(points))
    vals = vals.transpose(0, 2, 1).reshape(-1, n_channels)                                     # time-ordered
    order = np.argsort(at, kind="stable")
    at, vals = at[order], vals[order]
    keep = np.concatenate([[True], np.diff(at) > 1e-6])
    at, vals = at[keep], vals[keep]
    if len(at) < 2:
        return np.repeat(vals[:1], len(times), axis=0)
    cs = CubicSpline(at, vals, axis=0, bc_type="natural")
    return cs(np.clip(times, at[0], at[-1]))


def reconstruct_motion(motion, utt, timing, contours: dict, visual_meta: dict, nmf_components: dict, *,
                       blink_onsets=None, neutral_blinks=None, ranges: dict | None = None):
    # over 60 lines: a 23-line docstring; the body is one reconstruction (~45 lines)
    """The variant's motion (a :class:`~bayes_sfc.corpus.motion.Motion` on the new timing).

    Parameters
    ----------
    motion : Motion
        The neutral take's motion (its channels must include the model's).
    utt : Utterance
        The neutral take (its syllables give the point times).
    timing : Timing
        The variant's new timing (:func:`bayes_sfc.synthesis.durations.plan_durations`).
    contours : dict
        The variant's visual contours, group -> (n + 2, channels * 3) (raw units).
    visual_meta : dict
        ``model.meta["visual"]``: channel lists per group.
    nmf_components : dict
        Face group -> (k, channels) NMF components.
    blink_onsets : array, optional
        The variant's blink onsets (new time, s).
    neutral_blinks : (onsets, durations), optional
        Blinks detected in the neutral motion (neutral time), removed before warping.
    ranges : dict, optional
        Group -> (lo, hi) valid range (default [0, 1] for face groups and eyelids).
    """
    chan_index = {c: i for i, c in enumerate(motion.channels)}
    spans = syllable_spans(utt)
    values = motion.values.copy()
    groups = visual_meta["groups"]
    for g, pts in contours.items():
        chans = groups.get(g, [])
        missing = [c for c in chans if c not in chan_index]
        if missing:
            raise InputError(None, f"the motion lacks channels the model needs: {', '.join(missing[:5])}")
        cols = [chan_index[c] for c in chans]
        if g in nmf_components:
            H = np.asarray(nmf_components[g])
            d_act = differential_frames(motion.times, spans, pts, H.shape[0])
            values[:, cols] += d_act @ H
        else:
            values[:, cols] += differential_frames(motion.times, spans, pts, len(cols))
    eyelid_cols = [chan_index[c] for c in groups.get("eyelids", []) if c in chan_index]
    if eyelid_cols and neutral_blinks is not None and len(neutral_blinks[0]):
        for c in eyelid_cols:
            values[:, c] = remove_blinks(motion.times, values[:, c], *neutral_blinks)
    # warp onto the new timing
    fps = motion.fps
    t_new = np.arange(0.0, timing.total, 1.0 / fps)
    grid = np.linspace(0.0, timing.warp.total, int(timing.warp.total * 1000) + 2)
    u = np.interp(t_new, timing.to_new(grid), grid)
    warped = Motion(times=motion.times, values=values, channels=motion.channels).sample(u)
    if eyelid_cols and blink_onsets is not None and len(blink_onsets):
        for c in eyelid_cols:
            warped[:, c] = insert_blinks(t_new, warped[:, c], blink_onsets)
    rng = {"upper": (0.0, 1.0), "lower": (0.0, 1.0), "eyelids": (0.0, 1.0), **(ranges or {})}
    for g, (lo, hi) in rng.items():                 # every group with a valid range (blendshapes: [0, 1])
        cols = [chan_index[c] for c in groups.get(g, []) if c in chan_index]
        if cols and (np.isfinite(lo) or np.isfinite(hi)):
            warped[:, cols] = np.clip(warped[:, cols], lo, hi)
    return Motion(times=t_new, values=warped, channels=motion.channels)
