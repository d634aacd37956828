"""A small procedural head mesh with the 52 ARKit blendshapes as morph targets.

Nothing is bundled as data: the mesh is generated here, deterministically (no
randomness), so the package stays small.  It is an ellipsoid (a UV sphere of
``rings`` × ``segments`` quads, 16 cm wide, 22 cm tall, 19 cm deep, in metres,
glTF axes: +Y up, +Z out of the face) and each ARKit blendshape is a smooth
bump (Gaussian fall-off) that moves the vertices around the named feature in
the named direction: ``jawOpen`` lowers the chin, ``eyeBlinkLeft`` closes the
actor's left eye region (the actor's left is +X), ``mouthSmileRight`` lifts and
widens the right mouth corner, and so on.  It is a stand-in to preview the
animation in any glTF viewer, not a sculpted face: a rig with the same target
names (a MetaHuman, a Ready Player Me avatar, ...) takes the same weights.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .arkit import LIVE_LINK_FACE_BLENDSHAPES

__all__ = ["HeadMesh", "ARKIT_NAMES", "head_mesh"]

#: The 52 ARKit names (camelCase, as ARKit and the channel map spell them), Live Link Face order.
ARKIT_NAMES = tuple(n[0].lower() + n[1:] for n in LIVE_LINK_FACE_BLENDSHAPES)

#: Half-axes of the ellipsoid (m).
SCALE = np.array([0.08, 0.11, 0.095])


class HeadMesh(NamedTuple):
    positions: np.ndarray   # (V, 3) float32
    normals: np.ndarray     # (V, 3) float32, unit length
    indices: np.ndarray     # (T*3,) uint16, counter-clockwise seen from outside
    targets: np.ndarray     # (52, V, 3) float32 position displacements, ARKIT_NAMES order
    names: tuple


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _features() -> dict:
    """Feature centres on the unit sphere (before scaling); L = actor's left = +X."""
    f = {}
    for side, sx in (("Left", 1.0), ("Right", -1.0)):
        f[f"eye{side}"] = _unit([0.38 * sx, 0.22, 0.9])
        f[f"lid{side}"] = _unit([0.38 * sx, 0.3, 0.88])
        f[f"underEye{side}"] = _unit([0.38 * sx, 0.1, 0.92])
        f[f"brow{side}"] = _unit([0.38 * sx, 0.45, 0.8])
        f[f"browOuter{side}"] = _unit([0.6 * sx, 0.42, 0.68])
        f[f"cheek{side}"] = _unit([0.55 * sx, -0.1, 0.8])
        f[f"corner{side}"] = _unit([0.3 * sx, -0.42, 0.85])
        f[f"nose{side}"] = _unit([0.12 * sx, 0.05, 0.99])
    f["browInner"] = _unit([0.0, 0.42, 0.9])
    f["chin"] = _unit([0.0, -0.8, 0.6])
    f["upperLip"] = _unit([0.0, -0.35, 0.94])
    f["lowerLip"] = _unit([0.0, -0.5, 0.87])
    f["mouth"] = _unit([0.0, -0.42, 0.9])
    return f


def _recipes() -> dict:
    """name -> list of (feature, direction (unit-sphere axes), radius, amplitude m)."""
    D, U, F, B = (0, -1, 0), (0, 1, 0), (0, 0, 1), (0, 0, -1)
    r = {}
    for side, sx in (("Left", 1.0), ("Right", -1.0)):
        out, inn = (sx, 0, 0), (-sx, 0, 0)
        r[f"eyeBlink{side}"] = [(f"lid{side}", D, 0.16, 0.012)]
        r[f"eyeLookDown{side}"] = [(f"eye{side}", D, 0.1, 0.004)]
        r[f"eyeLookIn{side}"] = [(f"eye{side}", inn, 0.1, 0.004)]
        r[f"eyeLookOut{side}"] = [(f"eye{side}", out, 0.1, 0.004)]
        r[f"eyeLookUp{side}"] = [(f"eye{side}", U, 0.1, 0.004)]
        r[f"eyeSquint{side}"] = [(f"underEye{side}", U, 0.14, 0.006)]
        r[f"eyeWide{side}"] = [(f"lid{side}", U, 0.16, 0.006)]
        r[f"mouthSmile{side}"] = [(f"corner{side}", (0.5 * sx, 1, 0), 0.18, 0.012)]
        r[f"mouthFrown{side}"] = [(f"corner{side}", D, 0.18, 0.01)]
        r[f"mouthDimple{side}"] = [(f"corner{side}", (0.3 * sx, 0, -1), 0.15, 0.008)]
        r[f"mouthStretch{side}"] = [(f"corner{side}", (sx, -0.3, 0), 0.18, 0.01)]
        r[f"mouthPress{side}"] = [(f"corner{side}", B, 0.14, 0.006)]
        r[f"mouthLowerDown{side}"] = [("lowerLip", (0.3 * sx, -1, 0), 0.14, 0.008)]
        r[f"mouthUpperUp{side}"] = [("upperLip", (0.3 * sx, 1, 0), 0.14, 0.008)]
        r[f"browDown{side}"] = [(f"brow{side}", D, 0.2, 0.01)]
        r[f"browOuterUp{side}"] = [(f"browOuter{side}", U, 0.2, 0.012)]
        r[f"cheekSquint{side}"] = [(f"cheek{side}", U, 0.2, 0.008)]
        r[f"noseSneer{side}"] = [(f"nose{side}", U, 0.12, 0.006)]
    r["jawOpen"] = [("chin", D, 0.45, 0.03), ("lowerLip", D, 0.2, 0.012)]
    r["jawForward"] = [("chin", F, 0.45, 0.012)]
    r["jawLeft"] = [("chin", (1, 0, 0), 0.45, 0.012)]
    r["jawRight"] = [("chin", (-1, 0, 0), 0.45, 0.012)]
    r["mouthClose"] = [("upperLip", D, 0.15, 0.006), ("lowerLip", U, 0.15, 0.006)]
    r["mouthFunnel"] = [("mouth", F, 0.2, 0.012)]
    r["mouthPucker"] = [("mouth", F, 0.15, 0.015), ("cornerLeft", (-1, 0, 0), 0.12, 0.006),
                        ("cornerRight", (1, 0, 0), 0.12, 0.006)]
    r["mouthLeft"] = [("mouth", (1, 0, 0), 0.25, 0.012)]
    r["mouthRight"] = [("mouth", (-1, 0, 0), 0.25, 0.012)]
    r["mouthRollLower"] = [("lowerLip", B, 0.12, 0.008)]
    r["mouthRollUpper"] = [("upperLip", B, 0.12, 0.008)]
    r["mouthShrugLower"] = [("lowerLip", U, 0.14, 0.008)]
    r["mouthShrugUpper"] = [("upperLip", U, 0.14, 0.008)]
    r["browInnerUp"] = [("browInner", U, 0.22, 0.012)]
    r["cheekPuff"] = [("cheekLeft", (1, 0, 0.5), 0.25, 0.015), ("cheekRight", (-1, 0, 0.5), 0.25, 0.015)]
    r["tongueOut"] = [("mouth", F, 0.1, 0.02)]
    return r


def head_mesh(*, rings: int = 12, segments: int = 18) -> HeadMesh:
    """The procedural head (positions, normals, triangles, 52 ARKit morph targets).

    Parameters
    ----------
    rings, segments : int
        Latitude bands and longitude segments of the UV sphere
        (``(rings - 1) * segments + 2`` vertices; 200 by default).

    Examples
    --------
    >>> m = head_mesh()
    >>> m.positions.shape, m.targets.shape, m.names[0], m.names[-1]
    ((200, 3), (52, 200, 3), 'eyeBlinkLeft', 'tongueOut')
    """
    if rings < 3 or segments < 3:
        raise ValueError("rings and segments must be at least 3")
    # unit sphere, poles on the Y axis; longitude 0 looks along +Z (the face)
    pts = [(0.0, 1.0, 0.0)]
    for i in range(1, rings):
        th = np.pi * i / rings
        for j in range(segments):
            ph = 2 * np.pi * j / segments
            pts.append((np.sin(th) * np.sin(ph), np.cos(th), np.sin(th) * np.cos(ph)))
    pts.append((0.0, -1.0, 0.0))
    u = np.array(pts)
    V = len(u)
    tris = []
    ring = lambda i, j: 1 + (i - 1) * segments + (j % segments)  # noqa: E731
    for j in range(segments):                        # top cap
        tris.append((0, ring(1, j), ring(1, j + 1)))
    for i in range(1, rings - 1):
        for j in range(segments):
            a, b, c, d = ring(i, j), ring(i, j + 1), ring(i + 1, j), ring(i + 1, j + 1)
            tris += [(a, c, b), (b, c, d)]
    for j in range(segments):                        # bottom cap
        tris.append((V - 1, ring(rings - 1, j + 1), ring(rings - 1, j)))
    idx = np.array(tris, np.int64)
    # orient every triangle outwards (counter-clockwise seen from outside)
    p0, p1, p2 = u[idx[:, 0]], u[idx[:, 1]], u[idx[:, 2]]
    flip = np.einsum("ij,ij->i", np.cross(p1 - p0, p2 - p0), p0 + p1 + p2) < 0
    idx[flip] = idx[flip][:, [0, 2, 1]]
    pos = u * SCALE
    nrm = u / SCALE ** 2
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    feats = _features()
    recipes = _recipes()
    targets = np.zeros((len(ARKIT_NAMES), V, 3))
    for k, name in enumerate(ARKIT_NAMES):
        for feat, direction, radius, amp in recipes[name]:
            d2 = np.sum((u - feats[feat]) ** 2, axis=1)
            fall = np.exp(-d2 / (2 * radius ** 2))
            fall[fall < 1e-3] = 0.0
            targets[k] += amp * fall[:, None] * _unit(direction)[None, :]
    return HeadMesh(positions=pos.astype(np.float32), normals=nrm.astype(np.float32),
                    indices=idx.ravel().astype(np.uint16), targets=targets.astype(np.float32), names=ARKIT_NAMES)
