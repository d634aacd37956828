"""Cartoon-face rendering of motion files: frames, MP4 (with audio) and GIF.

:mod:`~bayes_sfc.render.face2d` maps motion channels (ARKit or FACEGOOD names)
to face features and draws them with matplotlib artists;
:mod:`~bayes_sfc.render.video` animates one or several motions side by side.
Importing this package is light; matplotlib is loaded on first use.
"""

from __future__ import annotations

from .face2d import FEATURE_CHANNELS, UnknownChannelsError, draw_face, driven_features, face_state, face_states
from .video import RenderResult, render_frames, render_video

__all__ = ["FEATURE_CHANNELS", "UnknownChannelsError", "draw_face", "driven_features", "face_state",
           "face_states", "RenderResult", "render_frames", "render_video"]
