"""Export variants' motion to animation tools.

* :mod:`bayes_sfc.export.arkit` -- ARKit blendshape CSV in the layout of Live Link Face recordings
  (Unreal's LiveLinkFaceImporter, Blender add-ons, ...);
* :mod:`bayes_sfc.export.gltf` -- glTF 2.0 with morph-target (and head rotation) animation on the
  procedural head of :mod:`bayes_sfc.export.head`.

:func:`export_motion` picks the format from the output's suffix (``bayes-sfc export``).
"""

from __future__ import annotations

from pathlib import Path

from ..errors import OutputError
from .arkit import LIVE_LINK_FACE_BLENDSHAPES, LIVE_LINK_FACE_HEADER, write_live_link_csv
from .gltf import write_gltf

__all__ = ["export_motion", "EXPORT_SUFFIXES", "LIVE_LINK_FACE_BLENDSHAPES", "LIVE_LINK_FACE_HEADER",
           "write_live_link_csv", "write_gltf"]

EXPORT_SUFFIXES = (".csv", ".glb", ".gltf")


def export_motion(motion, out, *, head_units: str = "radians"):
    """Write a motion (CSV path or Motion) as a Live Link Face CSV (``.csv``) or glTF (``.glb``/``.gltf``).

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> from bayes_sfc.corpus.motion import Motion
    >>> m = Motion(times=np.arange(3) / 30, values=np.zeros((3, 1)), channels=("jawOpen",))
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = export_motion(m, d / "a.csv"); _ = export_motion(m, d / "a.glb")
    >>> sorted(p.name for p in d.iterdir())
    ['a.csv', 'a.glb']
    """
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix == ".csv":
        return write_live_link_csv(motion, out, head_units=head_units)
    if suffix in (".glb", ".gltf"):
        return write_gltf(motion, out)
    raise OutputError(out, f"unsupported export format {out.suffix or '(no suffix)'!r}; use .csv, .glb or .gltf")
