"""Motion → glTF 2.0 (``.glb``, or ``.gltf`` with an embedded buffer) with morph-target animation.

The file holds one node with the procedural head of :mod:`bayes_sfc.export.head`
(52 morph targets named after the ARKit blendshapes, in Live Link Face order,
listed in ``mesh.extras.targetNames`` -- the convention three.js, Blender and
Babylon.js read), and one animation ``"motion"`` with

* a ``weights`` channel: one keyframe per motion frame (sampler input: the
  frame times in seconds; output: ``frames × 52`` weights, LINEAR), the
  weights computed as in :func:`bayes_sfc.export.arkit.arkit_frames`;
* when the motion has head rotations, a ``rotation`` channel on the same node
  (unit quaternions ``[x, y, z, w]``), ``q = R_y(yaw) · R_x(pitch) · R_z(roll)``
  with the motion's degrees turned to radians.

Written with :mod:`pygltflib`, atomically.  The Khronos glTF-Validator
(``npm install -g gltf-validator``) reports no error on these files (checked
in ``tests/test_export_anim.py`` where it is installed).
"""

from __future__ import annotations

import base64
import logging
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pygltflib as gl

from ..corpus.motion import read_motion_csv
from ..errors import InputError, OutputError
from ..io import atomic_write_bytes
from .arkit import arkit_frames
from .head import head_mesh

__all__ = ["GltfResult", "motion_to_gltf", "write_gltf", "GLTF_SUFFIXES"]

log = logging.getLogger(__name__)

GLTF_SUFFIXES = (".glb", ".gltf")
_FLOAT, _USHORT = 5126, 5123
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963


class GltfResult(NamedTuple):
    path: Path | None
    n_frames: int
    n_targets: int
    head_rotation: bool
    missing: tuple         # ARKit blendshapes absent from the motion (animated as 0)
    bytes: int


def _quat_yxz(yaw, pitch, roll) -> np.ndarray:
    """(F, 4) quaternions [x, y, z, w] of R_y(yaw) R_x(pitch) R_z(roll) (radians)."""
    def q(axis, a):
        out = np.zeros((len(a), 4))
        out[:, axis] = np.sin(a / 2)
        out[:, 3] = np.cos(a / 2)
        return out

    def mul(p, r):
        x1, y1, z1, w1 = p.T
        x2, y2, z2, w2 = r.T
        return np.stack([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                         w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                         w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
                         w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2], 1)

    out = mul(mul(q(1, yaw), q(0, pitch)), q(2, roll))
    return out / np.linalg.norm(out, axis=1, keepdims=True)


class _Buffer:
    """The one binary buffer of a glTF file, with its buffer views and accessors (4-byte aligned)."""

    def __init__(self, gl):
        self.gl, self.blob, self.views, self.accessors = gl, bytearray(), [], []

    def _align(self) -> None:
        while len(self.blob) % 4:
            self.blob.append(0)

    def add(self, arr: np.ndarray, *, ctype: int, atype: str, target=None, minmax: bool = False) -> int:
        """Append ``arr``'s bytes; the index of its new accessor."""
        gl = self.gl
        data = np.ascontiguousarray(arr).tobytes()
        self._align()
        self.views.append(gl.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=len(data), target=target))
        self.blob.extend(data)
        a = arr.reshape(len(arr), -1) if arr.ndim > 1 else arr.reshape(-1, 1)
        acc = gl.Accessor(bufferView=len(self.views) - 1, componentType=ctype,
                          count=len(arr) if arr.ndim > 1 or atype != "SCALAR" else arr.size, type=atype)
        if minmax:
            acc.min = [float(x) for x in a.min(axis=0)]
            acc.max = [float(x) for x in a.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def finish(self) -> bytearray:
        """The buffer's bytes, padded to a multiple of 4."""
        self._align()
        return self.blob

def motion_to_gltf(motion, *, name: str = "bayes_sfc head", path=None):
    """A :class:`pygltflib.GLTF2` (binary blob set) animating the procedural head with ``motion``.

    Examples
    --------
    >>> import numpy as np
    >>> from bayes_sfc.corpus.motion import Motion
    >>> m = Motion(times=np.arange(4) / 30, values=np.linspace(0, 1, 4)[:, None], channels=("jawOpen",))
    >>> g, info = motion_to_gltf(m)
    >>> len(g.meshes[0].extras["targetNames"]), g.accessors[g.animations[0].samplers[0].input].count
    (52, 4)
    """
    fr = arkit_frames(motion, head_units="radians", path=path)
    if len(fr.times) < 2:
        raise InputError(path, "the motion needs at least 2 frames to animate")
    mesh = head_mesh()
    buf = _Buffer(gl)
    add, accessors = buf.add, buf.accessors
    pos = add(mesh.positions, ctype=_FLOAT, atype="VEC3", target=_ARRAY_BUFFER, minmax=True)
    nrm = add(mesh.normals, ctype=_FLOAT, atype="VEC3", target=_ARRAY_BUFFER)
    ind = add(mesh.indices, ctype=_USHORT, atype="SCALAR", target=_ELEMENT_ARRAY_BUFFER, minmax=False)
    accessors[ind].count = int(mesh.indices.size)
    targets = [gl.Attributes(POSITION=add(t, ctype=_FLOAT, atype="VEC3", target=_ARRAY_BUFFER, minmax=True))
               for t in mesh.targets]
    times = fr.times.astype(np.float32)
    t_in = add(times, ctype=_FLOAT, atype="SCALAR", minmax=True)
    w_out = add(fr.weights.astype(np.float32).ravel(), ctype=_FLOAT, atype="SCALAR")
    samplers = [gl.AnimationSampler(input=t_in, output=w_out, interpolation="LINEAR")]
    channels = [gl.AnimationChannel(sampler=0, target=gl.AnimationChannelTarget(node=0, path="weights"))]
    if fr.head:
        q = _quat_yxz(fr.rotations[:, 0], fr.rotations[:, 1], fr.rotations[:, 2]).astype(np.float32)
        r_out = add(q, ctype=_FLOAT, atype="VEC4")
        samplers.append(gl.AnimationSampler(input=t_in, output=r_out, interpolation="LINEAR"))
        channels.append(gl.AnimationChannel(sampler=1, target=gl.AnimationChannelTarget(node=0, path="rotation")))
    blob = buf.finish()
    g = gl.GLTF2(
        asset=gl.Asset(version="2.0", generator="bayes_sfc export"),
        scene=0, scenes=[gl.Scene(nodes=[0])],
        nodes=[gl.Node(mesh=0, name=name)],
        meshes=[gl.Mesh(name="head", primitives=[gl.Primitive(attributes=gl.Attributes(POSITION=pos, NORMAL=nrm),
                                                              indices=ind, material=0, targets=targets)],
                        weights=[0.0] * len(mesh.names), extras={"targetNames": list(mesh.names)})],
        materials=[gl.Material(name="skin", pbrMetallicRoughness=gl.PbrMetallicRoughness(
            baseColorFactor=[0.93, 0.76, 0.65, 1.0], metallicFactor=0.0, roughnessFactor=0.8))],
        accessors=accessors, bufferViews=buf.views, buffers=[gl.Buffer(byteLength=len(blob))],
        animations=[gl.Animation(name="motion", samplers=samplers, channels=channels)],
    )
    g.set_binary_blob(bytes(blob))
    return g, GltfResult(path=None, n_frames=len(times), n_targets=len(mesh.names), head_rotation=fr.head,
                         missing=fr.missing, bytes=len(blob))


def gltf_bytes(g, suffix: str) -> bytes:
    """The file bytes of ``g``: a GLB container, or glTF JSON with a base64 ``data:`` buffer."""
    if suffix == ".glb":
        return b"".join(g.save_to_bytes())
    blob = g.binary_blob()
    g2 = g.__class__.from_json(g.to_json())
    g2.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(blob).decode("ascii")
    return g2.to_json(separators=(",", ":")).encode("utf-8")


def write_gltf(motion, out, *, name: str | None = None) -> GltfResult:
    """Write ``motion`` (a Motion or a motion CSV path) as ``out`` (``.glb`` or ``.gltf``), atomically.

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> from bayes_sfc.corpus.motion import Motion
    >>> m = Motion(times=np.arange(5) / 30, values=np.zeros((5, 1)), channels=("jawOpen",))
    >>> r = write_gltf(m, pathlib.Path(tempfile.mkdtemp()) / "head.glb")
    >>> r.n_frames, r.n_targets
    (5, 52)
    """
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in GLTF_SUFFIXES:
        raise OutputError(out, f"unsupported glTF file type {out.suffix or '(no suffix)'!r}; use .glb or .gltf")
    path = None
    if isinstance(motion, (str, Path)):
        path = Path(motion)
        motion = read_motion_csv(path)
    g, info = motion_to_gltf(motion, name=name or (path.stem if path else "bayes_sfc head"), path=path)
    data = gltf_bytes(g, suffix)
    try:
        atomic_write_bytes(out, data)
    except OSError as e:
        raise OutputError(out, f"cannot write the glTF file ({e.strerror or e})") from None
    log.info("wrote %s: %d frames, %d morph targets%s", out, info.n_frames, info.n_targets,
             ", head rotation" if info.head_rotation else "")
    return info._replace(path=out, bytes=len(data))
