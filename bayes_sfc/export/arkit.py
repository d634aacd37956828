"""Motion → ARKit blendshape CSV in the column layout of Live Link Face recordings.

Live Link Face (Epic's iPhone app) writes one row per frame::

    Timecode,BlendShapeCount,EyeBlinkLeft,EyeLookDownLeft,...,TongueOut,
    HeadYaw,HeadPitch,HeadRoll,LeftEyeYaw,LeftEyePitch,LeftEyeRoll,RightEyeYaw,RightEyePitch,RightEyeRoll

``Timecode`` is ``HH:MM:SS:FF.fff`` (hours, minutes, seconds, frame within the
second at the file's whole-number frame rate, then the sub-frame fraction),
``BlendShapeCount`` is 61 (the 52 blendshapes plus the 9 rotations), then the
52 ARKit blendshapes in Live Link Face's order (:data:`LIVE_LINK_FACE_BLENDSHAPES`,
PascalCase spellings of ARKit's ``ARFaceAnchor.BlendShapeLocation`` names),
then the head and eye rotations.

What is written from a ``bayes_sfc`` motion (CSV ``time`` + channels, ARKit
names as in ``bayes_sfc/data/channel_maps/arkit.json``):

* each blendshape from the channel of the same name (case-insensitive), clipped
  to ``[0, 1]``; a blendshape the motion lacks is written as 0 (the count of
  such names is returned);
* ``HeadYaw``/``HeadPitch``/``HeadRoll`` from ``headYaw``/``headPitch``/``headRoll``
  (degrees in the motion), converted to radians (``head_units="degrees"``
  keeps degrees);
* eye rotations from the gaze blendshapes, a linear approximation: yaw =
  (eyeLookOut − eyeLookIn) × 30°, pitch = (eyeLookUp − eyeLookDown) × 25°
  (positive yaw towards the eye's outer corner, positive pitch up), roll 0.
"""

from __future__ import annotations

import io
import logging
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..corpus.motion import read_motion_csv
from ..errors import InputError
from ..io import atomic_write_text

__all__ = ["LIVE_LINK_FACE_BLENDSHAPES", "LIVE_LINK_FACE_ROTATIONS", "LIVE_LINK_FACE_HEADER", "ArkitFrames",
           "arkit_frames", "live_link_csv_text", "write_live_link_csv", "read_live_link_csv", "timecode"]

log = logging.getLogger(__name__)

#: The 52 ARKit blendshapes in the order Live Link Face writes them.
LIVE_LINK_FACE_BLENDSHAPES = (
    "EyeBlinkLeft", "EyeLookDownLeft", "EyeLookInLeft", "EyeLookOutLeft", "EyeLookUpLeft", "EyeSquintLeft",
    "EyeWideLeft", "EyeBlinkRight", "EyeLookDownRight", "EyeLookInRight", "EyeLookOutRight", "EyeLookUpRight",
    "EyeSquintRight", "EyeWideRight", "JawForward", "JawRight", "JawLeft", "JawOpen", "MouthClose", "MouthFunnel",
    "MouthPucker", "MouthRight", "MouthLeft", "MouthSmileLeft", "MouthSmileRight", "MouthFrownLeft",
    "MouthFrownRight", "MouthDimpleLeft", "MouthDimpleRight", "MouthStretchLeft", "MouthStretchRight",
    "MouthRollLower", "MouthRollUpper", "MouthShrugLower", "MouthShrugUpper", "MouthPressLeft", "MouthPressRight",
    "MouthLowerDownLeft", "MouthLowerDownRight", "MouthUpperUpLeft", "MouthUpperUpRight", "BrowDownLeft",
    "BrowDownRight", "BrowInnerUp", "BrowOuterUpLeft", "BrowOuterUpRight", "CheekPuff", "CheekSquintLeft",
    "CheekSquintRight", "NoseSneerLeft", "NoseSneerRight", "TongueOut",
)
#: The rotations that follow the blendshapes.
LIVE_LINK_FACE_ROTATIONS = ("HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll",
                            "RightEyeYaw", "RightEyePitch", "RightEyeRoll")
LIVE_LINK_FACE_HEADER = ("Timecode", "BlendShapeCount", *LIVE_LINK_FACE_BLENDSHAPES, *LIVE_LINK_FACE_ROTATIONS)

#: Eye rotation (degrees) of a full gaze blendshape (the linear approximation of the module docstring).
EYE_YAW_DEG, EYE_PITCH_DEG = 30.0, 25.0


class ArkitFrames(NamedTuple):
    """Per-frame ARKit values of a motion.

    Attributes
    ----------
    times : (F,) seconds
    weights : (F, 52) blendshape weights in :data:`LIVE_LINK_FACE_BLENDSHAPES` order, in [0, 1]
    rotations : (F, 9) the :data:`LIVE_LINK_FACE_ROTATIONS` (radians unless asked otherwise)
    missing : names of the 52 blendshapes the motion does not have (written as 0)
    head : whether the motion had head rotations
    """

    times: np.ndarray
    weights: np.ndarray
    rotations: np.ndarray
    missing: tuple
    head: bool


def arkit_frames(motion, *, head_units: str = "radians", path=None) -> ArkitFrames:
    # over 60 lines: a 26-line docstring (the ARKit layout and units); the body (~40 lines) is one mapping from channels to blendshape weights and rotations
    """ARKit blendshape weights and rotations of a :class:`~bayes_sfc.corpus.motion.Motion`.

    Parameters
    ----------
    motion : Motion
    head_units : {"radians", "degrees"}
        Units of the head and eye rotations written.
    path : optional, the file named in errors.

    Raises
    ------
    InputError
        When the motion has none of the 52 ARKit blendshapes nor a head rotation
        (e.g. a FACEGOOD motion).

    Examples
    --------
    >>> import numpy as np
    >>> from bayes_sfc.corpus.motion import Motion
    >>> m = Motion(times=np.array([0.0, 0.04]), values=np.array([[0.5, 3.0], [1.2, 6.0]]),
    ...            channels=("jawOpen", "headYaw"))
    >>> f = arkit_frames(m)
    >>> f.weights[:, LIVE_LINK_FACE_BLENDSHAPES.index("JawOpen")].tolist()
    [0.5, 1.0]
    """
    if head_units not in ("radians", "degrees"):
        raise InputError(None, f"head_units must be 'radians' or 'degrees', got {head_units!r}")
    idx = {c.lower(): i for i, c in enumerate(motion.channels)}
    vals = np.asarray(motion.values, float)
    F = len(motion.times)

    def col(name):
        i = idx.get(name.lower())
        return None if i is None else vals[:, i]

    w = np.zeros((F, len(LIVE_LINK_FACE_BLENDSHAPES)))
    missing = []
    for k, name in enumerate(LIVE_LINK_FACE_BLENDSHAPES):
        c = col(name)
        if c is None:
            missing.append(name)
        else:
            w[:, k] = np.clip(c, 0.0, 1.0)
    head = [col(n) for n in ("headYaw", "headPitch", "headRoll")]
    if len(missing) == len(LIVE_LINK_FACE_BLENDSHAPES) and all(h is None for h in head):
        raise InputError(path, "the motion has no ARKit blendshape nor head rotation channel "
                               f"(its channels: {', '.join(motion.channels[:5])}{' ...' if len(motion.channels) > 5 else ''})")
    conv = math.pi / 180.0 if head_units == "radians" else 1.0
    rot = np.zeros((F, len(LIVE_LINK_FACE_ROTATIONS)))
    for k, h in enumerate(head):
        if h is not None:
            rot[:, k] = h * conv

    def wt(name):
        return w[:, LIVE_LINK_FACE_BLENDSHAPES.index(name)]

    for side, base in (("Left", 3), ("Right", 6)):
        rot[:, base] = (wt(f"EyeLookOut{side}") - wt(f"EyeLookIn{side}")) * EYE_YAW_DEG * conv
        rot[:, base + 1] = (wt(f"EyeLookUp{side}") - wt(f"EyeLookDown{side}")) * EYE_PITCH_DEG * conv
    if missing:
        log.debug("%s: %d of the 52 ARKit blendshapes are not in the motion and are written as 0",
                 path or "motion", len(missing))
    return ArkitFrames(times=np.asarray(motion.times, float), weights=w, rotations=rot, missing=tuple(missing),
                       head=any(h is not None for h in head))


def _tc_rate(times) -> int:
    dt = np.diff(times)
    fps = 1.0 / float(np.median(dt)) if dt.size else 30.0
    return max(1, int(round(fps)))


def timecode(t: float, fps: int) -> str:
    """Live Link Face timecode ``HH:MM:SS:FF.fff`` of time ``t`` (s) at ``fps`` whole frames a second.

    Examples
    --------
    >>> timecode(1.5, 30)
    '00:00:01:15.000'
    >>> timecode(3661.02, 60)
    '01:01:01:01.200'
    """
    f = round(t * fps, 3)      # to the millisecond of a frame: 6-decimal times of 30 fps land on whole frames
    whole = int(math.floor(f))
    sub = f - whole
    s, ff = divmod(whole, fps)
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h:02d}:{m:02d}:{s:02d}:{ff:02d}.{int(round(sub * 1000)) % 1000:03d}"


def live_link_csv_text(frames: ArkitFrames) -> str:
    """The CSV text (Live Link Face layout) of :func:`arkit_frames`' result."""
    fps = _tc_rate(frames.times)
    buf = io.StringIO()
    buf.write(",".join(LIVE_LINK_FACE_HEADER) + "\n")
    n = len(LIVE_LINK_FACE_BLENDSHAPES) + len(LIVE_LINK_FACE_ROTATIONS)
    for t, w, r in zip(frames.times, frames.weights, frames.rotations):
        buf.write(f"{timecode(float(t), fps)},{n}," + ",".join(f"{v:.6f}" for v in w) + ","
                  + ",".join(f"{v:.6f}" for v in r) + "\n")
    return buf.getvalue()


def write_live_link_csv(motion, out, *, head_units: str = "radians") -> ArkitFrames:
    """Write ``motion`` (a Motion or a motion CSV path) as a Live Link Face CSV, atomically.

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> from bayes_sfc.corpus.motion import Motion
    >>> m = Motion(times=np.arange(3) / 30, values=np.full((3, 1), 0.2), channels=("jawOpen",))
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "take.csv"
    >>> f = write_live_link_csv(m, out)
    >>> out.read_text().splitlines()[1][:20]
    '00:00:00:00.000,61,0'
    """
    path = None
    if isinstance(motion, (str, Path)):
        path = Path(motion)
        motion = read_motion_csv(path)
    frames = arkit_frames(motion, head_units=head_units, path=path)
    atomic_write_text(out, live_link_csv_text(frames))
    return frames


def read_live_link_csv(path) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Read a Live Link Face CSV back: (timecodes, (F, 52) weights, (F, 9) rotations)."""
    path = Path(path)
    lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if ln.strip()]
    header = lines[0].split(",")
    if tuple(header[:2]) != ("Timecode", "BlendShapeCount"):
        raise InputError(path, "not a Live Link Face CSV (no Timecode,BlendShapeCount header)")
    rows = [ln.split(",") for ln in lines[1:]]
    tcs = [r[0] for r in rows]
    arr = np.array([[float(x) for x in r[2:]] for r in rows]).reshape(len(rows), len(header) - 2)
    names = header[2:]
    w = np.stack([arr[:, names.index(n)] for n in LIVE_LINK_FACE_BLENDSHAPES], 1)
    r = np.stack([arr[:, names.index(n)] for n in LIVE_LINK_FACE_ROTATIONS], 1)
    return tcs, w, r
