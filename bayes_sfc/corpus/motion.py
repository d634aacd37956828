"""Per-frame motion files: CSV with a ``time`` column (seconds) and named channels.

:func:`read_motion_csv` checks what a user's file can get wrong (missing time
column, non-numeric cells, NaN, time not increasing) and raises
:class:`~bayes_sfc.errors.InputError` naming the file.  :func:`write_motion_csv`
writes atomically with the same layout.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import InputError
from ..io import atomic_write_text

__all__ = ["Motion", "read_motion_csv", "write_motion_csv", "motion_csv_text", "check_motion_length", "MAX_GAP"]


class Motion(NamedTuple):
    times: np.ndarray      # (F,)
    values: np.ndarray     # (F, C)
    channels: tuple

    @property
    def fps(self) -> float:
        return float(1.0 / np.median(np.diff(self.times))) if len(self.times) > 1 else float("nan")

    def sample(self, t) -> np.ndarray:
        """Values at times ``t`` (linear interpolation, held at the ends)."""
        t = np.asarray(t, float)
        return np.stack([np.interp(t, self.times, self.values[:, c]) for c in range(self.values.shape[1])], axis=-1)


#: Gaps in the frame times up to this long (s) are repaired by linear interpolation; longer ones are an error.
MAX_GAP = 0.5


def read_motion_csv(path: str | Path, *, max_gap: float = MAX_GAP) -> Motion:
    """Read a motion CSV (``time`` + channels).

    Missing frames (a jump in ``time`` longer than 1.5 frame steps but at most
    ``max_gap``) are a documented repair: values in between are linearly
    interpolated when sampled (:meth:`Motion.sample`).  A longer gap, NaN or
    infinite values, time not increasing, ragged rows or a missing ``time``
    column raise :class:`~bayes_sfc.errors.InputError` naming the file.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "motion file not found")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise InputError(path, f"motion file is not UTF-8 text (byte {e.start})") from None
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if len(lines) < 3:
        raise InputError(path, "motion file holds fewer than 2 frames")
    header = [h.strip() for h in lines[0].split(",")]
    if header[0].lower() != "time":
        raise InputError(path, f"first column must be 'time', found {header[0]!r}")
    if len(set(header)) != len(header):
        raise InputError(path, "duplicate channel names in the header")
    try:
        arr = np.loadtxt(io.StringIO("\n".join(lines[1:])), delimiter=",", ndmin=2)
    except ValueError as e:
        raise InputError(path, f"non-numeric or ragged motion data ({str(e).splitlines()[0]})") from None
    if arr.shape[1] != len(header):
        raise InputError(path, f"{arr.shape[1]} values per frame but {len(header)} columns in the header")
    if not np.all(np.isfinite(arr)):
        r, c = np.argwhere(~np.isfinite(arr))[0]
        raise InputError(path, f"NaN or infinite value at frame {r + 1}, channel {header[c]!r}")
    t = arr[:, 0]
    if np.any(np.diff(t) <= 0):
        i = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise InputError(path, f"time does not increase at frame {i + 2} ({t[i]:.4f} -> {t[i + 1]:.4f} s)")
    dt = np.diff(t)
    if dt.size and dt.max() > max_gap:
        i = int(np.argmax(dt))
        raise InputError(path, f"a gap of {dt[i]:.2f} s in the frames after {t[i]:.3f} s (more than {max_gap} s: "
                               "too long to interpolate)")
    return Motion(times=t, values=arr[:, 1:], channels=tuple(header[1:]))


def motion_csv_text(times, values, channels) -> str:
    buf = io.StringIO()
    buf.write(",".join(["time", *channels]) + "\n")
    for t, row in zip(np.asarray(times, float), np.asarray(values, float)):
        buf.write(f"{t:.6f}," + ",".join(f"{v:.6f}" for v in row) + "\n")
    return buf.getvalue()


def write_motion_csv(path: str | Path, motion: Motion) -> None:
    atomic_write_text(path, motion_csv_text(motion.times, motion.values, motion.channels))


def check_motion_length(motion: Motion, audio_duration: float, *, path=None, slack: float = 0.5) -> None:
    """Raise when the motion does not cover the audio (within ``slack`` s) or runs well past it.

    A motion much longer than its audio usually means a wrong frame rate (e.g.
    60 fps frames time-stamped as 30 fps).
    """
    end = float(motion.times[-1])
    if end < audio_duration - slack:
        raise InputError(path, f"motion ends at {end:.2f} s but the audio lasts {audio_duration:.2f} s "
                               "(motion shorter than the audio)")
    if end > audio_duration + slack:
        raise InputError(path, f"motion lasts {end:.2f} s but the audio only {audio_duration:.2f} s: "
                               f"wrong frame rate ({motion.fps:.1f} fps)?")
