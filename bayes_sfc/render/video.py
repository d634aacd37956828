"""Animate one or several motions as cartoon faces side by side: MP4 (H.264 + AAC audio) or GIF.

Frames are drawn with matplotlib (Agg) and animated with
:class:`matplotlib.animation.FuncAnimation`.  MP4 goes through matplotlib's
:class:`~matplotlib.animation.FFMpegWriter` pointed at the ffmpeg binary that
ships inside the ``imageio-ffmpeg`` wheel (a system ``ffmpeg`` on ``PATH`` is
the fallback); audio, when given, is muxed in afterwards with the same binary
(video stream copied, audio encoded as AAC).  GIF goes through
:class:`~matplotlib.animation.PillowWriter` and cannot hold audio.

Every output is written atomically: a temporary file beside the target,
renamed onto it only once complete, so a failure leaves nothing behind.

Timing: frame ``k`` shows time ``k / fps``; the video covers the longest motion
(and the audio, if longer).  Motions that end earlier hold their last frame.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import imageio_ffmpeg
import matplotlib as mpl
import numpy as np
import soundfile as sf
from matplotlib import animation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..corpus.motion import Motion, read_motion_csv
from ..errors import AudioError, InputError, OutputError
from ..io import atomic_path
from ..progress import bar
from . import face2d

__all__ = ["RenderResult", "SUFFIXES", "GIF_FPS", "ffmpeg_exe", "load_motion", "frame_times",
           "render_frames", "render_video", "probe"]

SUFFIXES = (".mp4", ".gif")
#: Default GIF frame rate: GIF delays are whole centiseconds, 25 fps (4 cs) is exact.
GIF_FPS = 25.0


@dataclass(frozen=True)
class RenderResult:
    path: Path
    n_frames: int
    fps: float
    size: tuple            # (width, height) in pixels
    duration_s: float
    audio: bool
    elapsed_s: float
    bytes: int

    @property
    def frames_per_s(self) -> float:
        return self.n_frames / self.elapsed_s if self.elapsed_s > 0 else float("inf")


def ffmpeg_exe() -> str:
    """Path of an ffmpeg binary: imageio-ffmpeg's bundled one, else ``ffmpeg`` on ``PATH``."""
    try:
        return imageio_ffmpeg.get_ffmpeg_exe()
    except Exception:  # noqa: BLE001 - any failure: fall back to the system binary
        exe = shutil.which("ffmpeg")
        if exe:
            return exe
    raise OutputError(None, "no ffmpeg binary found: install imageio-ffmpeg (pip install imageio-ffmpeg) "
                      "or put ffmpeg on PATH")


def probe(path) -> str:
    """ffmpeg's description of a media file (its stderr of ``ffmpeg -i FILE``)."""
    r = subprocess.run([ffmpeg_exe(), "-hide_banner", "-i", str(path)], capture_output=True, text=True)
    return r.stderr


def load_motion(m):
    """``(Motion, path or None)`` from a :class:`Motion` or a CSV path; checks the channels."""
    if isinstance(m, Motion):
        path = None
    elif isinstance(m, (str, Path)):
        path = Path(m)
        m = read_motion_csv(path)
    else:
        raise TypeError(f"expected a Motion or a path, got {type(m).__name__}")
    face2d.check_channels(m.channels, path)
    return m, path


def frame_times(duration: float, fps: float) -> np.ndarray:
    """Times of the frames that cover ``[0, duration]`` at ``fps``."""
    n = int(np.floor(max(duration, 0.0) * fps + 1e-6)) + 1
    return np.arange(n) / fps


class _Figure:
    """A figure of N face panels side by side (+ titles and a clock)."""

    def __init__(self, n: int, width: int, titles=None, show_time: bool = False):
        width = max(2 * int(round(width / 2)), 64)              # even sizes for yuv420p
        height = 2 * int(round(width * face2d.PANEL_ASPECT / 2))
        self.size = (n * width, height)
        self.dpi = 100.0
        self.fig = Figure(figsize=(n * width / self.dpi, height / self.dpi), dpi=self.dpi)
        FigureCanvasAgg(self.fig)
        self.fig.patch.set_facecolor("white")
        self.axes = []
        fs = 11.0 * width / 320.0
        for i in range(n):
            ax = self.fig.add_axes((i / n, 0.0, 1.0 / n, 1.0))
            face2d.setup_axes(ax)
            if titles is not None and titles[i]:
                ax.text(0.5, 0.985, str(titles[i]), transform=ax.transAxes, ha="center", va="top",
                        fontsize=fs, color="#222222", zorder=10)
            self.axes.append(ax)
        self.clock = (self.fig.text(0.995, 0.008, "", ha="right", va="bottom", fontsize=0.8 * fs,
                                    color="#555555", family="monospace") if show_time else None)

    def update(self, states: list[dict], k: int, t: float, head_gain: float):
        arts = []
        for ax, st in zip(self.axes, states):
            arts += face2d.draw_face(ax, {key: v[k] for key, v in st.items()}, head_gain=head_gain)
        if self.clock is not None:
            self.clock.set_text(f"{t:5.2f} s")
            arts.append(self.clock)
        return arts

    def rgb(self) -> np.ndarray:
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()


def _states(motions, times):
    return [face2d.face_states(m, times) for m, _ in motions]


def render_frames(motion, times, *, width: int = 320, head_gain: float = 1.0, titles=None,
                  show_time: bool = False) -> list[np.ndarray]:
    """RGB frames (``(H, W, 3)`` uint8 arrays) of ``motion`` at ``times`` (s).

    ``motion`` is a :class:`~bayes_sfc.corpus.motion.Motion` or a CSV path, or a
    list of them (drawn side by side); ``width`` is the width of one face panel
    in pixels (height = 1.25 x width).
    """
    many = isinstance(motion, (list, tuple)) and not _is_motion(motion)
    ms = [load_motion(m) for m in (motion if many else [motion])]
    times = np.atleast_1d(np.asarray(times, float))
    fig = _Figure(len(ms), width, titles, show_time)
    states = _states(ms, times)
    frames = []
    for k, t in enumerate(times):
        fig.update(states, k, float(t), head_gain)
        frames.append(fig.rgb())
    return frames


def _is_motion(x) -> bool:
    return isinstance(x, Motion)


def _audio_duration(audio) -> float:
    p = Path(audio)
    if not p.is_file():
        raise AudioError(p, "audio file not found")
    try:
        info = sf.info(str(p))
    except Exception as e:  # noqa: BLE001 - soundfile raises several types
        raise AudioError(p, f"cannot read audio ({str(e).splitlines()[0] if str(e) else type(e).__name__})") from None
    if info.frames == 0 or info.samplerate <= 0:
        raise AudioError(p, "audio file is empty")
    return info.frames / info.samplerate


def render_video(motions, out_path, *, audio=None, fps: float | None = None, titles=None, width: int = 320,
                 head_gain: float = 1.0, show_time: bool = True, progress: bool = False) -> RenderResult:
    """Animate ``motions`` (one, or a list drawn side by side) into ``out_path`` (.mp4 or .gif).

    Parameters
    ----------
    motions : Motion or path, or a list of them
        Motions (CSV: ``time`` + channels); each must drive at least one face feature.
    out_path : path ending in ``.mp4`` (H.264, yuv420p) or ``.gif``
    audio : path to a sound file, optional
        Muxed into the MP4 as AAC (not possible for GIF).  The video lasts as long
        as the longest of the motions and the audio.
    fps : frame rate; default: the first motion's for MP4, :data:`GIF_FPS` for GIF.
    titles : one label per motion (drawn above each face), optional.
    width : width of one face panel in pixels (rounded to even; height = 1.25 x width).
    head_gain : factor on the head angles (1 = true angles).
    show_time : draw a clock in the bottom right corner.
    """
    t0 = time.perf_counter()
    out = Path(out_path)
    ms, titles, fps = _checked_inputs(motions, out, audio=audio, titles=titles, fps=fps)
    duration = max(float(m.times[-1]) for m, _ in ms)
    if audio is not None:
        duration = max(duration, _audio_duration(audio))
    times = frame_times(duration, fps)
    states = _states(ms, times)
    fig = _Figure(len(ms), width, titles, show_time)
    _write_animation(fig, states, times, out, fps=fps, audio=audio, head_gain=head_gain, progress=progress)
    return RenderResult(path=out, n_frames=len(times), fps=fps, size=fig.size, duration_s=len(times) / fps,
                        audio=audio is not None, elapsed_s=time.perf_counter() - t0, bytes=out.stat().st_size)


def _checked_inputs(motions, out: Path, *, audio, titles, fps):
    """The loaded motions, titles and frame rate of :func:`render_video`, or its typed errors."""
    suffix = out.suffix.lower()
    if suffix not in SUFFIXES:
        raise OutputError(out, f"unsupported video format {out.suffix or '(no suffix)'!r}; use .mp4 or .gif")
    single = _is_motion(motions) or isinstance(motions, (str, Path))
    ms = [load_motion(m) for m in ([motions] if single else list(motions))]
    if not ms:
        raise InputError(None, "no motion to render")
    if titles is not None:
        titles = list(titles)
        if len(titles) != len(ms):
            raise InputError(None, f"{len(titles)} titles for {len(ms)} motions")
    if audio is not None and suffix == ".gif":
        raise OutputError(out, "a GIF cannot hold audio; write an .mp4 or leave the audio out")
    if fps is None:
        fps = GIF_FPS if suffix == ".gif" else ms[0][0].fps
        fps = 30.0 if not np.isfinite(fps) else float(round(fps, 3))
    fps = float(fps)
    if not (np.isfinite(fps) and 0 < fps <= 240):
        raise InputError(None, f"frame rate must be in (0, 240], got {fps}")
    return ms, titles, fps


def _write_animation(fig, states, times, out: Path, *, fps: float, audio, head_gain: float, progress: bool) -> None:
    """Draw every frame into ``out`` atomically (GIF by Pillow; MP4 by ffmpeg, then remuxed with ``audio``)."""
    suffix = out.suffix.lower()
    exe = ffmpeg_exe() if suffix == ".mp4" else None

    pbar = bar(total=len(times), desc=f"render {out.name}", unit="frame", enabled=progress)

    def update(k):
        arts = fig.update(states, k, float(times[k]), head_gain)
        return arts

    anim = None
    try:
        with atomic_path(out) as tmp, tempfile.TemporaryDirectory(prefix="bayes_sfc_render_") as work:
            # made only once the output is open: an animation deleted unused warns after the error line
            anim = animation.FuncAnimation(fig.fig, update, frames=len(times), blit=False, repeat=False,
                                           cache_frame_data=False)
            if suffix == ".gif":
                writer = animation.PillowWriter(fps=fps)
                target = tmp
            else:
                writer = animation.FFMpegWriter(fps=fps, codec="libx264",
                                                extra_args=["-pix_fmt", "yuv420p", "-preset", "medium",
                                                            "-crf", "20"])
                target = Path(work) / "video.mp4"
            with mpl.rc_context({"animation.ffmpeg_path": exe or mpl.rcParams["animation.ffmpeg_path"]}):
                anim.save(str(target), writer=writer, dpi=fig.dpi,
                          progress_callback=lambda i, n: pbar.update(1))
            if suffix == ".mp4":
                _finish_mp4(exe, target, None if audio is None else Path(audio), tmp)
            if tmp.stat().st_size == 0:
                raise OutputError(out, "the video writer produced an empty file")
    except subprocess.CalledProcessError as e:
        err = (e.stderr or b"").decode("utf-8", "replace").strip().splitlines() if isinstance(e.stderr, bytes) \
            else str(e.stderr or "").strip().splitlines()
        raise OutputError(out, f"ffmpeg failed ({err[-1] if err else e})") from None
    except OSError as e:
        raise OutputError(out, f"cannot write the video ({e.strerror or e})") from None
    finally:
        pbar.close()
        if anim is not None:
            anim._draw_was_started = True      # a failed save must not add matplotlib's "never rendered" warning


def _finish_mp4(exe, video: Path, audio: Path | None, dst: Path) -> None:
    """Copy the video stream into ``dst`` with the index at the front (streamable), muxing in
    ``audio`` as AAC when given."""
    cmd = [exe, "-y", "-v", "error", "-i", str(video)]
    if audio is not None:
        cmd += ["-i", str(audio), "-map", "0:v:0", "-map", "1:a:0", "-c:a", "aac", "-b:a", "160k"]
    cmd += ["-c:v", "copy", "-movflags", "+faststart", str(dst)]
    subprocess.run(cmd, check=True, capture_output=True)
