"""A 2-D cartoon face drawn with matplotlib artists, driven by motion channels.

The renderer knows a small set of *features* (head rotation, eyelids, gaze,
brows, jaw and mouth).  Each feature is read from the first matching channels
of :data:`FEATURE_CHANNELS` -- ARKit names first (the embedded corpus), then
the FACEGOOD rig names that could be identified -- matched case-insensitively;
when several candidates are present their maximum is used.  Channels the table
does not name are ignored.

Conventions (those of :mod:`bayes_sfc.synthetic.prototypes`):

* the face is seen from the front, so the actor's **left** is on the image's
  **right**; ``...Left`` / ``..._l`` channels move the features on the right
  half of the image;
* ``headPitch`` > 0 bends the head down, ``headYaw`` > 0 turns it to the
  actor's left (the face slides to the image's right and is squashed),
  ``headRoll`` > 0 tilts it towards the actor's left shoulder (clockwise in
  the image); all in degrees;
* blendshape weights are in [0, 1]; gaze is the difference of the two
  opposite look channels, in [-1, 1].

Head rotations are rigid 3-D rotations of the face points (each point gets a
depth on an ellipsoid, the nose sticks out) about a pivot behind the face,
followed by an orthographic projection, so yaw and pitch shift and squash the
outline and move the inner features more than the outline (parallax); roll is
an in-plane rotation about the top of the neck.

Public, pure functions: :func:`face_state` / :func:`face_states` (motion →
normalised features), :func:`draw_face` (features → artists, created on the
first call for an axes and updated in place afterwards).
"""

from __future__ import annotations

import weakref

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon

from ..errors import InputError

__all__ = [
    "FEATURE_CHANNELS", "STATE_KEYS", "UnknownChannelsError", "resolve_channels", "driven_features",
    "check_channels", "neutral_state", "face_state", "face_states", "draw_face", "setup_axes",
    "region_box", "XLIM", "YLIM", "PANEL_ASPECT",
]


class UnknownChannelsError(InputError):
    """A motion without any channel the face renderer knows."""


#: feature -> candidate channel names (ARKit first, then FACEGOOD), matched case-insensitively.
#: ``_l`` / ``Left`` is the actor's left.  ``look_left_*`` means "looking towards the actor's left".
FEATURE_CHANNELS: dict[str, tuple[str, ...]] = {
    "head_pitch": ("headPitch", "head_pitch"),
    "head_yaw": ("headYaw", "head_yaw"),
    "head_roll": ("headRoll", "head_roll"),
    "blink_l": ("eyeBlinkLeft", "eye_blink1_l", "eye_blink2_l", "eye_shutTight_l"),
    "blink_r": ("eyeBlinkRight", "eye_blink1_r", "eye_blink2_r", "eye_shutTight_r"),
    "squint_l": ("eyeSquintLeft", "eye_lidTight_l"),
    "squint_r": ("eyeSquintRight", "eye_lidTight_r"),
    "wide_l": ("eyeWideLeft", "eye_upperLidRaise_l"),
    "wide_r": ("eyeWideRight", "eye_upperLidRaise_r"),
    "lower_lid_up_l": ("cheekSquintLeft", "eye_downLidRaise_l", "cheek_raise_l"),
    "lower_lid_up_r": ("cheekSquintRight", "eye_downLidRaise_r", "cheek_raise_r"),
    "look_up_l": ("eyeLookUpLeft", "eye_lookUp_l"),
    "look_up_r": ("eyeLookUpRight", "eye_lookUp_r"),
    "look_down_l": ("eyeLookDownLeft", "eye_lookDown1_l", "eye_lookDown2_l"),
    "look_down_r": ("eyeLookDownRight", "eye_lookDown1_r", "eye_lookDown2_r"),
    "look_left_l": ("eyeLookOutLeft", "eye_lookLeft_l"),
    "look_right_l": ("eyeLookInLeft", "eye_lookRight_l"),
    "look_left_r": ("eyeLookInRight", "eye_lookLeft_r"),
    "look_right_r": ("eyeLookOutRight", "eye_lookRight_r"),
    "brow_inner_up": ("browInnerUp", "brow_raise_c"),
    "brow_outer_up_l": ("browOuterUpLeft", "brow_raise_l"),
    "brow_outer_up_r": ("browOuterUpRight", "brow_raise_r"),
    "brow_down_l": ("browDownLeft", "brow_lower_l"),
    "brow_down_r": ("browDownRight", "brow_lower_r"),
    "jaw_open": ("jawOpen", "mouth_stretch_c"),
    "mouth_close": ("mouthClose",),
    "lower_lip_down_l": ("mouthLowerDownLeft", "mouth_lowerLipDepress_l"),
    "lower_lip_down_r": ("mouthLowerDownRight", "mouth_lowerLipDepress_r"),
    "upper_lip_up_l": ("mouthUpperUpLeft", "mouth_upperLipRaise_l"),
    "upper_lip_up_r": ("mouthUpperUpRight", "mouth_upperLipRaise_r"),
    "smile_l": ("mouthSmileLeft", "mouth_lipCornerPull_l", "mouth_lipCornerPullOpen_l"),
    "smile_r": ("mouthSmileRight", "mouth_lipCornerPull_r", "mouth_lipCornerPullOpen_r"),
    "frown_l": ("mouthFrownLeft", "mouth_lipCornerDepress_l", "mouth_lipCornerDepressFix_l"),
    "frown_r": ("mouthFrownRight", "mouth_lipCornerDepress_r", "mouth_lipCornerDepressFix_r"),
    "stretch_l": ("mouthStretchLeft", "mouth_lipStretch_l", "mouth_lipStretchOpen_l"),
    "stretch_r": ("mouthStretchRight", "mouth_lipStretch_r", "mouth_lipStretchOpen_r"),
    "pucker": ("mouthPucker", "mouth_pucker_l", "mouth_pucker_r", "mouth_oo_c"),
    "funnel": ("mouthFunnel", "mouth_funnel_ul", "mouth_funnel_ur", "mouth_funnel_dl", "mouth_funnel_dr",
               "mouth_oh_c"),
    "press": ("mouthPressLeft", "mouthPressRight", "mouth_press_l", "mouth_press_r"),
    "mouth_left": ("mouthLeft", "mouth_sideways_l"),
    "mouth_right": ("mouthRight", "mouth_sideways_r"),
}

_HEAD = ("head_pitch", "head_yaw", "head_roll")

#: Keys of a face state (what :func:`draw_face` reads).  Head angles in degrees,
#: gaze in [-1, 1] (x > 0: towards the actor's left, y > 0: up), the rest in [0, 1].
STATE_KEYS = (
    "head_pitch", "head_yaw", "head_roll",
    "blink_l", "blink_r", "squint_l", "squint_r", "wide_l", "wide_r", "lower_lid_up_l", "lower_lid_up_r",
    "gaze_x_l", "gaze_y_l", "gaze_x_r", "gaze_y_r",
    "brow_inner_up", "brow_outer_up_l", "brow_outer_up_r", "brow_down_l", "brow_down_r",
    "jaw_open", "mouth_close", "lower_lip_down", "upper_lip_up", "smile_l", "smile_r", "frown_l", "frown_r",
    "stretch_l", "stretch_r", "pucker", "funnel", "press", "mouth_shift",
)


def resolve_channels(channels) -> dict[str, list[int]]:
    """``{feature: [column indices]}`` for the features some of ``channels`` drive."""
    index = {}
    for i, name in enumerate(channels):
        index.setdefault(str(name).strip().lower(), i)
    out = {}
    for feat, cands in FEATURE_CHANNELS.items():
        cols = [index[c.lower()] for c in cands if c.lower() in index]
        if cols:
            out[feat] = cols
    return out


def driven_features(channels) -> tuple[list[str], list[str]]:
    """``(features driven, channels ignored)`` for a list of channel names."""
    res = resolve_channels(channels)
    used = {i for cols in res.values() for i in cols}
    return list(res), [str(c) for i, c in enumerate(channels) if i not in used]


def check_channels(channels, path=None) -> dict[str, list[int]]:
    """:func:`resolve_channels`, raising :class:`UnknownChannelsError` when nothing is known."""
    res = resolve_channels(channels)
    if not res:
        shown = ", ".join(list(map(str, channels))[:5]) + (" ..." if len(channels) > 5 else "")
        raise UnknownChannelsError(path, f"none of its {len(channels)} channels ({shown or 'none'}) is known to the "
                                   "face renderer; expected ARKit names (headYaw, eyeBlinkLeft, jawOpen, "
                                   "mouthSmileLeft, ...) or FACEGOOD rig names (eye_blink1_l, brow_raise_l, ...)")
    return res


def neutral_state() -> dict[str, float]:
    """A state with every feature at rest."""
    return {k: 0.0 for k in STATE_KEYS}


def _compose(raw: dict[str, np.ndarray], shape) -> dict[str, np.ndarray]:
    z = np.zeros(shape)

    def g(name):
        return raw.get(name, z)

    def u(name):  # blendshape in [0, 1]
        return np.clip(g(name), 0.0, 1.0)

    st = {k: np.asarray(g(k), float) for k in _HEAD}
    for k in ("blink", "squint", "wide", "lower_lid_up", "brow_outer_up", "brow_down", "smile", "frown", "stretch"):
        for s in ("l", "r"):
            st[f"{k}_{s}"] = u(f"{k}_{s}")
    for s in ("l", "r"):
        st[f"gaze_x_{s}"] = np.clip(u(f"look_left_{s}") - u(f"look_right_{s}"), -1, 1)
        st[f"gaze_y_{s}"] = np.clip(u(f"look_up_{s}") - u(f"look_down_{s}"), -1, 1)
    for k in ("brow_inner_up", "jaw_open", "mouth_close", "pucker", "funnel", "press"):
        st[k] = u(k)
    st["lower_lip_down"] = 0.5 * (u("lower_lip_down_l") + u("lower_lip_down_r"))
    st["upper_lip_up"] = 0.5 * (u("upper_lip_up_l") + u("upper_lip_up_r"))
    st["mouth_shift"] = np.clip(u("mouth_left") - u("mouth_right"), -1, 1)
    return st


def face_states(motion, times, resolved: dict | None = None) -> dict[str, np.ndarray]:
    """Normalised features at every time of ``times``: ``{key: (T,) array}`` (keys :data:`STATE_KEYS`).

    ``motion`` is a :class:`~bayes_sfc.corpus.motion.Motion`; values are linearly
    interpolated and held at the ends (as :meth:`Motion.sample`).
    """
    times = np.atleast_1d(np.asarray(times, float))
    res = check_channels(motion.channels) if resolved is None else resolved
    raw = {}
    for feat, cols in res.items():
        vals = [np.interp(times, motion.times, motion.values[:, c]) for c in cols]
        raw[feat] = np.max(vals, axis=0)
    return _compose(raw, times.shape)


def face_state(motion, t: float) -> dict[str, float]:
    """Normalised features of ``motion`` at time ``t`` (s): ``{key: float}`` (see :data:`STATE_KEYS`)."""
    return {k: float(v[0]) for k, v in face_states(motion, [float(t)]).items()}


# --------------------------------------------------------------------------- geometry

#: Data limits of one face panel (face-local units: the head is about 1.9 tall).
XLIM = (-1.0, 1.0)
YLIM = (-1.25, 1.25)
PANEL_ASPECT = (YLIM[1] - YLIM[0]) / (XLIM[1] - XLIM[0])  # height / width

_SKIN, _LINE, _HAIR = "#f3cfa9", "#6b4226", "#4b2e1f"
_IRIS, _MOUTH, _LIP, _BG = "#3f6fa3", "#7a1f2b", "#b0484f", "#e9eef3"
_HEAD_A, _HEAD_B, _HEAD_C = 0.72, 0.95, 0.72   # ellipsoid half-axes (x, y, depth)
_HEAD_Y = 0.0
_PIVOT_Y, _PIVOT_Z = -0.45, -0.45              # pitch/yaw pivot (behind the face)
_ROLL_PIVOT = (0.0, -0.75)
_EYE_X, _EYE_Y, _EYE_W, _EYE_H = 0.30, 0.12, 0.145, 0.085
_BROW_Y, _BROW_IN, _BROW_OUT = 0.285, 0.12, 0.45
_MOUTH_Y, _MOUTH_W = -0.50, 0.20
_N = 25                                        # points per curve
_S = np.linspace(-1.0, 1.0, _N)
_ARC = np.sqrt(np.clip(1.0 - _S ** 2, 0.0, 1.0))
_CIRCLE = np.linspace(0.0, 2.0 * np.pi, 33)


def region_box(region: str, height: int, width: int, pad: float = 0.06) -> tuple[slice, slice]:
    """Pixel ``(rows, cols)`` slices of a region ('eyes', 'brows', 'mouth', 'head') of an upright,
    frontal face filling a ``height`` x ``width`` panel (what :func:`render_frames` returns)."""
    boxes = {
        "eyes": (-_EYE_X - _EYE_W, _EYE_X + _EYE_W, _EYE_Y - 1.6 * _EYE_H, _EYE_Y + 1.6 * _EYE_H),
        "brows": (-_BROW_OUT, _BROW_OUT, _BROW_Y - 0.08, _BROW_Y + 0.16),
        "mouth": (-_MOUTH_W * 1.4, _MOUTH_W * 1.4, _MOUTH_Y - 0.33, _MOUTH_Y + 0.12),
        "head": (-_HEAD_A, _HEAD_A, _HEAD_Y - _HEAD_B, _HEAD_Y + _HEAD_B),
    }
    x0, x1, y0, y1 = boxes[region]
    x0, x1, y0, y1 = x0 - pad, x1 + pad, y0 - pad, y1 + pad

    def col(x):
        return int(round((x - XLIM[0]) / (XLIM[1] - XLIM[0]) * width))

    def row(y):
        return int(round((YLIM[1] - y) / (YLIM[1] - YLIM[0]) * height))

    return slice(max(row(y1), 0), min(row(y0), height)), slice(max(col(x0), 0), min(col(x1), width))


def _depth(x, y):
    """Depth of face points on the head ellipsoid (0 at the outline)."""
    r = 1.0 - (x / _HEAD_A) ** 2 - ((y - _HEAD_Y) / _HEAD_B) ** 2
    return _HEAD_C * np.sqrt(np.clip(r, 0.0, 1.0))


class _Pose:
    """Rigid head pose: pitch and yaw about a pivot behind the face, then in-plane roll."""

    def __init__(self, state, gain: float):
        p, y, r = (np.deg2rad(gain * float(state.get(k, 0.0))) for k in _HEAD)
        self.cp, self.sp, self.cy, self.sy = np.cos(p), np.sin(p), np.cos(y), np.sin(y)
        self.cr, self.sr = np.cos(-r), np.sin(-r)   # roll > 0: clockwise in the image

    def __call__(self, x, y, z=None):
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        z = _depth(x, y) if z is None else np.asarray(z, float)
        yy, zz = y - _PIVOT_Y, z - _PIVOT_Z
        y1 = yy * self.cp - zz * self.sp           # pitch > 0: head down
        z1 = yy * self.sp + zz * self.cp
        x2 = x * self.cy + z1 * self.sy            # yaw > 0: towards the actor's left (image right)
        y2 = y1 + _PIVOT_Y
        x2, y2 = x2 - _ROLL_PIVOT[0], y2 - _ROLL_PIVOT[1]
        return (np.column_stack([x2 * self.cr - y2 * self.sr + _ROLL_PIVOT[0],
                                 x2 * self.sr + y2 * self.cr + _ROLL_PIVOT[1]]))


def _outline(state):
    """Head outline (local coordinates), the chin lowered by the jaw."""
    t = np.linspace(0.0, 2.0 * np.pi, 73)
    x = _HEAD_A * np.cos(t)
    y = _HEAD_Y + _HEAD_B * np.sin(t)
    # squarer jaw, narrower chin
    low = np.clip(-(y - _HEAD_Y) / _HEAD_B, 0.0, 1.0)
    x = x * (1.0 - 0.18 * low ** 2)
    y = y - 0.13 * state["jaw_open"] * low ** 2
    return x, y


def _eye(state, side: str):
    """Eyeball, iris, lid polygons and lid lines of one eye (local coordinates)."""
    sgn = 1.0 if side == "l" else -1.0             # actor's left eye on the image's right
    cx, cy = sgn * _EYE_X, _EYE_Y
    blink = state[f"blink_{side}"]
    squint = state[f"squint_{side}"]
    wide = state[f"wide_{side}"]
    low_up = state[f"lower_lid_up_{side}"]
    open_ = 1.0 - blink
    a_u = _EYE_H * (1.0 + 0.9 * wide) * (1.0 - 0.45 * squint) * open_
    a_l = 0.75 * _EYE_H * (1.0 - 0.5 * squint) * (1.0 - 0.35 * low_up) * open_
    close_y = cy - 0.15 * _EYE_H * blink               # the lids meet a little below the middle
    xs = cx + _EYE_W * _S
    upper = close_y + (cy - close_y) * open_ + a_u * _ARC
    lower = close_y + (cy - close_y) * open_ - a_l * _ARC
    hb = 1.9 * _EYE_H
    ball_x = cx + 0.96 * _EYE_W * np.cos(_CIRCLE)
    ball_y = cy + hb * np.sin(_CIRCLE)
    # iris: a disc moved by the gaze, pulled back inside the eyeball
    r = 0.52 * _EYE_H
    ix = cx + 0.55 * _EYE_W * state[f"gaze_x_{side}"] + r * np.cos(_CIRCLE)
    iy = cy + 0.6 * _EYE_H * state[f"gaze_y_{side}"] + r * np.sin(_CIRCLE)
    q = np.sqrt(((ix - cx) / _EYE_W) ** 2 + ((iy - cy) / hb) ** 2)
    f = np.where(q > 1.0, 1.0 / np.maximum(q, 1e-9), 1.0)
    ix, iy = cx + (ix - cx) * f, cy + (iy - cy) * f
    pcx = cx + 0.55 * _EYE_W * state[f"gaze_x_{side}"]
    pcy = cy + 0.6 * _EYE_H * state[f"gaze_y_{side}"]
    px, py = pcx + 0.45 * r * np.cos(_CIRCLE), pcy + 0.45 * r * np.sin(_CIRCLE)
    # skin above / below the lid lines, a little larger than the eyeball so no white shows at the corners
    cover_x = cx + 1.06 * _EYE_W * _S
    cover = hb * 1.1 * _ARC + 0.008
    lid_u = (np.concatenate([xs, cover_x[::-1]]), np.concatenate([upper, (cy + cover)[::-1]]))
    lid_l = (np.concatenate([xs, cover_x[::-1]]), np.concatenate([lower, (cy - cover)[::-1]]))
    return {"ball": (ball_x, ball_y), "iris": (ix, iy), "pupil": (px, py), "lid_u": lid_u, "lid_l": lid_l,
            "line_u": (xs, upper), "line_l": (xs, lower)}


def _brow(state, side: str):
    sgn = 1.0 if side == "l" else -1.0
    inner = 0.19 * state["brow_inner_up"] - 0.17 * state[f"brow_down_{side}"]
    outer = 0.19 * state[f"brow_outer_up_{side}"] - 0.07 * state[f"brow_down_{side}"] \
        + 0.04 * state["brow_inner_up"]
    u = np.linspace(0.0, 1.0, 15)                 # 0 inner end, 1 outer end
    x = sgn * (_BROW_IN + (_BROW_OUT - _BROW_IN) * u)
    arch = 0.045 * np.sin(np.pi * u ** 0.8) * (1.0 - 0.6 * state[f"brow_down_{side}"])
    y = _BROW_Y + inner * (1.0 - u) + outer * u + arch - 0.01 * u
    return x, y


def _mouth(state):
    """Mouth opening polygon and the two lip lines (local coordinates)."""
    smile = {s: state[f"smile_{s}"] for s in "lr"}
    frown = {s: state[f"frown_{s}"] for s in "lr"}
    stretch = 0.5 * (state["stretch_l"] + state["stretch_r"])
    w = _MOUTH_W * (1.0 + 0.3 * stretch + 0.2 * 0.5 * (smile["l"] + smile["r"])
                    - 0.35 * state["pucker"] - 0.25 * state["funnel"])
    cx = 0.07 * state["mouth_shift"]
    lift = {s: 0.16 * smile[s] - 0.12 * frown[s] for s in "lr"}
    corner = np.where(_S > 0, lift["l"], lift["r"]) * np.abs(_S) ** 1.5
    opening = np.clip(state["jaw_open"] - 0.8 * state["mouth_close"], 0.0, 1.0)
    opening = 0.32 * opening + 0.06 * state["lower_lip_down"] + 0.08 * state["funnel"]
    opening *= 1.0 - 0.6 * state["press"]
    up = 0.008 + 0.05 * state["upper_lip_up"] + 0.03 * state["funnel"]
    down = 0.008 + opening
    xs = cx + w * _S
    base = _MOUTH_Y + corner
    upper = base + up * _ARC ** 1.2
    lower = base - down * _ARC ** 0.9
    poly = (np.concatenate([xs, xs[::-1]]), np.concatenate([upper, lower[::-1]]))
    out = {"mouth": poly, "upper": (xs, upper), "lower": (xs, lower)}
    # smile creases beside the corners, fading in with the smile
    u = np.linspace(0.0, 1.0, 9)
    for s, sgn in (("l", 1.0), ("r", -1.0)):
        kx, ky = cx + sgn * w, _MOUTH_Y + lift[s]
        x = kx + sgn * (0.035 + 0.03 * np.sin(np.pi * u))
        y = ky + 0.09 - 0.14 * u
        out[f"crease_{s}"] = (x, y, float(np.clip((smile[s] - 0.08) / 0.25, 0.0, 1.0)))
    return out


def _nose():
    x = np.array([0.0, 0.035, 0.045, -0.035])
    y = np.array([0.06, -0.12, -0.19, -0.215])
    z = np.array([0.80, 0.86, 0.84, 0.82])
    return x, y, z


def _hair(ox, oy):
    """Hair cap: the outline above the hairline (silhouette, depth 0) closed by a wavy fringe on
    the forehead.  Returns ``x, y, z``."""
    idx = np.flatnonzero(oy > 0.50)
    ordered = idx[np.argsort(-ox[idx])]           # top of the outline, from the image's right to left
    t = np.linspace(-1.0, 1.0, 31)
    fx = 0.86 * _HEAD_A * t
    fy = 0.60 + 0.05 * np.cos(3.0 * np.pi * t) - 0.06 * np.abs(t)
    hx = np.concatenate([ox[ordered], fx])
    hy = np.concatenate([oy[ordered], fy])
    hz = np.concatenate([np.zeros(len(ordered)), _depth(fx, fy)])
    return hx, hy, hz


class _FaceArtists:
    """The artists of one face on one axes (created once, updated per frame)."""

    def __init__(self, ax, lw_scale: float):
        self.ax = ax
        empty = np.zeros((3, 2))
        lw = lw_scale

        def poly(fc, ec="none", z=1.0, w=0.0):
            p = Polygon(empty, closed=True, facecolor=fc, edgecolor=ec, linewidth=w, zorder=z,
                        joinstyle="round")
            ax.add_patch(p)
            return p

        def line(color, w, z):
            ln = Line2D([], [], color=color, linewidth=w, zorder=z, solid_capstyle="round",
                        solid_joinstyle="round")
            ax.add_line(ln)
            return ln

        nx = 0.23
        self.neck = poly(_SKIN, _LINE, 0.5, 1.5 * lw)
        self.neck.set_xy([(-nx, -1.3), (-nx, -0.6), (nx, -0.6), (nx, -1.3)])
        self.head = poly(_SKIN, _LINE, 1.0, 2.0 * lw)
        self.hair = poly(_HAIR, "none", 1.1)
        self.eyes = {}
        for s in "lr":
            self.eyes[s] = {
                "ball": poly("white", "none", 2.0), "iris": poly(_IRIS, "none", 2.1),
                "pupil": poly("#111111", "none", 2.2),
                "lid_u": poly(_SKIN, "none", 2.5), "lid_l": poly(_SKIN, "none", 2.5),
                "line_u": line(_LINE, 2.6 * lw, 2.7), "line_l": line(_LINE, 1.0 * lw, 2.6),
            }
        self.brows = {s: line(_HAIR, 4.0 * lw, 3.0) for s in "lr"}
        self.nose = line(_LINE, 1.6 * lw, 2.0)
        self.mouth = poly(_MOUTH, "none", 2.0)
        self.lips = {"upper": line(_LIP, 2.6 * lw, 2.3), "lower": line(_LIP, 3.0 * lw, 2.3)}
        self.creases = {s: line(_LINE, 1.4 * lw, 2.2) for s in "lr"}

    def update(self, state, head_gain: float):
        st = neutral_state()
        st.update({k: float(v) for k, v in state.items() if k in st})
        pose = _Pose(st, head_gain)
        ox, oy = _outline(st)
        self.head.set_xy(pose(ox, oy, np.zeros_like(ox)))
        self.hair.set_xy(pose(*_hair(ox, oy)))
        for s in "lr":
            parts = _eye(st, s)
            for name, (x, y) in parts.items():
                art = self.eyes[s][name]
                xy = pose(x, y)
                if name.startswith("line"):
                    art.set_data(xy[:, 0], xy[:, 1])
                else:
                    art.set_xy(xy)
            bx, by = _brow(st, s)
            xy = pose(bx, by)
            self.brows[s].set_data(xy[:, 0], xy[:, 1])
        xy = pose(*_nose())
        self.nose.set_data(xy[:, 0], xy[:, 1])
        m = _mouth(st)
        self.mouth.set_xy(pose(*m["mouth"]))
        for k in ("upper", "lower"):
            xy = pose(*m[k])
            self.lips[k].set_data(xy[:, 0], xy[:, 1])
        for s in "lr":
            x, y, alpha = m[f"crease_{s}"]
            xy = pose(x, y)
            self.creases[s].set_data(xy[:, 0], xy[:, 1])
            self.creases[s].set_alpha(alpha)
            self.creases[s].set_visible(alpha > 0.0)
        return self.artists()

    def artists(self):
        out = [self.neck, self.head, self.hair]
        for s in "lr":
            out += list(self.eyes[s].values())
        return out + list(self.brows.values()) + [self.nose, self.mouth, *self.lips.values(),
                                                  *self.creases.values()]


_REGISTRY: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def setup_axes(ax) -> None:
    """Prepare an axes for a face panel (limits, equal aspect, no ticks, background)."""
    ax.set_xlim(*XLIM)
    ax.set_ylim(*YLIM)
    ax.set_aspect("equal", adjustable="box")
    ax.set_axis_off()
    ax.set_facecolor(_BG)
    ax.patch.set_visible(True)


def draw_face(ax, state: dict, *, head_gain: float = 1.0):
    """Draw (first call) or update (later calls) the face of ``state`` on ``ax``.

    ``state`` is a dict as returned by :func:`face_state` (missing keys are at rest).
    ``head_gain`` multiplies the head angles (1 = true angles; > 1 exaggerates them).
    Returns the list of artists (for blitting).
    """
    face = _REGISTRY.get(ax)
    if face is None:
        setup_axes(ax)
        width_px = ax.get_window_extent().width if ax.figure is not None else 320.0
        lw_scale = max(width_px, 50.0) / 320.0 * 72.0 / ax.figure.dpi
        face = _FaceArtists(ax, lw_scale)
        _REGISTRY[ax] = face
    return face.update(state, head_gain)
