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

__all__ = ["Motion", "read_motion_csv", "write_motion_csv", "motion_csv_text"]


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


def read_motion_csv(path: str | Path) -> Motion:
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
    return Motion(times=t, values=arr[:, 1:], channels=tuple(header[1:]))


def motion_csv_text(times, values, channels) -> str:
    buf = io.StringIO()
    buf.write(",".join(["time", *channels]) + "\n")
    for t, row in zip(np.asarray(times, float), np.asarray(values, float)):
        buf.write(f"{t:.6f}," + ",".join(f"{v:.6f}" for v in row) + "\n")
    return buf.getvalue()


def write_motion_csv(path: str | Path, motion: Motion) -> None:
    from ..io import atomic_write_text

    atomic_write_text(path, motion_csv_text(motion.times, motion.values, motion.channels))
