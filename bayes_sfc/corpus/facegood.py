"""Reader of FACEGOOD Audio2Face training takes (audio + per-frame rig weights).

A FACEGOOD folder holds, per take ``<id>``, ``<id>.wav`` and
``bs_value_<id>.npy`` (frames × controls, float, 30 fps) plus one or more
``*bs_name*.npy`` files with the control names (SPEC §3: the 116 controls of
the "shirley" rig; see the ``facegood`` channel map).

Checks made here, each an :class:`~bayes_sfc.errors.InputError` naming the file:

* the names file must be a plain unicode array (read with
  ``np.load(..., allow_pickle=False)``: a file that needs pickle is refused,
  not unpickled), with unique names, one per value column;
* the values must be a finite 2-D float array (NaN / inf: the first bad frame
  and control are named);
* frame count against audio length: ``F`` frames at ``fps`` must cover the
  audio to within ``max_frame_mismatch`` frames (default 2), i.e.
  ``|n_samples / sr · fps − F| ≤ 2``.  Measured on the five shipped takes
  (``1114_2_01`` … ``05``): ``n_samples / sr · 30 − F`` = 0.71, 0.06, 0.10, 0.88,
  0.81 frames, i.e. ``F = floor(duration · 30)`` exactly; no repair is needed
  and none is made (a larger disagreement is an error, since it means the
  values belong to another recording or another frame rate).

Frame ``i`` is placed at ``t = i / fps`` (the start of its 1/30 s slot): the
last frame then lies within one frame of the end of the audio.

Which names file?  The two shipped names files hold the same 116 names in two
orders (``shirley_1015`` and ``shirley_1119``).  The values of the 1114 takes
follow the **1015 order**: with it, pooled over the five takes, 11 of the
moving left/right control pairs follow each other as the symmetric rig output
must (8 identical frame by frame, e.g. ``mouth_funnel_dl``/``dr``,
``mouth_press_l``/``r``; 3 with correlation > 0.999, e.g.
``mouth_pucker_l``/``r``; the others, ``jaw_sideways_l`` and ``tooth_l``, move by
at most 2e-4), while the 1119 order scatters mouth motion onto
``brow_raise_c``, ``brow_raise_r``, ``cheek_UP`` and ``eye_lookDown1_l`` and no
pair matches.  The reader picks the candidate by that test
(:func:`mirror_pair_score`: the number of moving left/right pairs that are
equal or correlate above 0.99, summed over the takes), and raises when the best
candidates tie with a positive score on different orders.

What the shipped takes contain: only 34 of the 116 controls ever move, all of
them mouth, nose, teeth or tongue controls.  Every eyelid (``eye_blink*``),
gaze, brow and cheek-raise control is exactly 0 in every frame: the takes have
no blinks and no upper-face motion (they are lip-sync training data).
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np
import soundfile as sf

from ..errors import AudioError, InputError
from .motion import Motion

__all__ = ["FPS", "FacegoodTake", "read_facegood", "read_facegood_names", "read_facegood_values",
           "mirror_pair_score", "choose_names"]

#: Frame rate of FACEGOOD ``bs_value`` files.
FPS = 30.0
_VALUES = re.compile(r"^bs_value_(?P<id>.+)\.npy$")
#: left control of a mirrored pair: ``*_l``, ``*_dl``, ``*_ul`` (partner: last letter ``r``)
_LEFT = re.compile(r"_[du]?l$")


class FacegoodTake(NamedTuple):
    """One FACEGOOD take.

    Attributes
    ----------
    id : str
        e.g. ``"1114_2_01"``.
    wav : Path
    values_path : Path
        The ``bs_value_<id>.npy`` file.
    names_path : Path
        The names file used for the channel names.
    motion : Motion
        ``times = arange(F) / fps`` (s), ``values`` (F, 116) rig weights, ``channels`` the names.
    sample_rate : int
    n_samples : int
    duration : float
        Audio duration, seconds.
    frame_mismatch : float
        ``duration · fps − F`` (frames; 0 ≤ it < 1 when ``F = floor(duration · fps)``).
    """

    id: str
    wav: Path
    values_path: Path
    names_path: Path
    motion: Motion
    sample_rate: int
    n_samples: int
    duration: float
    frame_mismatch: float


def _load_npy(path: Path) -> np.ndarray:
    try:
        with warnings.catch_warnings():
            # the files were written by Python 2 numpy: harmless header warning
            warnings.filterwarnings("ignore", message=".*created on Python 2.*")
            return np.load(path, allow_pickle=False)
    except ValueError as e:
        if "allow_pickle" in str(e) or "pickle" in str(e).lower():
            raise InputError(path, "the array holds Python objects and needs pickle to load; it is refused "
                                   "(unpickling runs arbitrary code): re-save it as a plain array, e.g. "
                                   "np.save(path, np.asarray(names, dtype=str))") from None
        raise InputError(path, f"not a readable .npy array ({e})") from None
    except (OSError, EOFError) as e:
        raise InputError(path, f"not a readable .npy file ({e})") from None


def read_facegood_names(path) -> tuple[str, ...]:
    """Control names from a ``*bs_name*.npy`` file (a 1-D unicode or bytes array, no pickle)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "names file not found")
    a = _load_npy(path)
    if a.ndim != 1 or a.dtype.kind not in "US":
        raise InputError(path, f"names file must be a 1-D array of strings, found dtype {a.dtype} shape {a.shape}")
    names = tuple(x.decode("utf-8") if isinstance(x, bytes) else str(x) for x in a.tolist())
    if any(not n.strip() for n in names):
        raise InputError(path, "names file holds an empty name")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(path, f"duplicate control names: {', '.join(dup[:5])}")
    return names


def read_facegood_values(path) -> np.ndarray:
    """The (F, C) float64 array of a ``bs_value_*.npy`` file, checked finite."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "values file not found")
    v = _load_npy(path)
    if v.ndim != 2 or v.dtype.kind not in "fiu":
        raise InputError(path, f"values must be a 2-D numeric array (frames x controls), found dtype {v.dtype} "
                               f"shape {v.shape}")
    if v.shape[0] < 2:
        raise InputError(path, f"values hold {v.shape[0]} frame(s); at least 2 are needed")
    v = np.asarray(v, dtype=float)
    bad = ~np.isfinite(v)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise InputError(path, f"NaN or infinite value at frame {r} (t = {r / FPS:.3f} s), column {c} "
                               f"({int(bad.sum())} bad values in all)")
    return v


def mirror_pair_score(values: np.ndarray, names, *, min_corr: float = 0.99) -> int:
    """How many moving left/right control pairs are equal or correlate above ``min_corr``.

    Pairs are ``*_l``/``*_r``, ``*_dl``/``*_dr`` and ``*_ul``/``*_ur``; a pair counts
    when at least one of its two columns moves.

    A measure of whether ``names`` is the right column order for ``values``
    (the FACEGOOD rig output is left/right symmetric).
    """
    values = np.asarray(values, float)
    idx = {n: i for i, n in enumerate(names)}
    score = 0
    for n, i in idx.items():
        if not _LEFT.search(n):
            continue
        j = idx.get(n[:-1] + "r")
        if j is None or j >= values.shape[1] or i >= values.shape[1]:
            continue
        a, b = values[:, i], values[:, j]
        if np.ptp(a) == 0 and np.ptp(b) == 0:
            continue
        if np.array_equal(a, b):
            score += 1
        elif np.ptp(a) > 0 and np.ptp(b) > 0 and np.corrcoef(a, b)[0, 1] > min_corr:
            score += 1
    return score


def choose_names(values, candidates, *, path=None) -> Path:
    """The names file among ``candidates`` whose order fits ``values`` best (see the module docstring).

    ``values`` is one (F, C) array or a list of them (the takes of a folder: their
    :func:`mirror_pair_score` are summed).  Files whose name count is not ``C``
    are skipped; on a tie the first candidate wins unless the tied files order
    the names differently and the score is positive (then it is ambiguous).
    """
    arrays = [values] if isinstance(values, np.ndarray) else list(values)
    ncol = {a.shape[1] for a in arrays}
    if len(ncol) != 1:
        raise InputError(path, f"the takes have different column counts: {sorted(ncol)}")
    ncol = ncol.pop()
    scored = []
    for p in candidates:
        names = read_facegood_names(p)
        if len(names) != ncol:
            continue
        scored.append((sum(mirror_pair_score(a, names) for a in arrays), Path(p), names))
    if not scored:
        raise InputError(path, f"no names file has {ncol} names (one per column): "
                               f"{', '.join(Path(p).name for p in candidates) or 'none found'}")
    best = max(scored, key=lambda s: s[0])
    ties = [s for s in scored if s[0] == best[0] and s[2] != best[2]]
    if ties and best[0] > 0:
        raise InputError(path, f"cannot tell which names file fits: {best[1].name} and {ties[0][1].name} "
                               f"score the same ({best[0]} matching left/right pairs); pass names=")
    return best[1]


def _audio_info(wav: Path) -> tuple[int, int]:
    try:
        info = sf.info(str(wav))
    except Exception as e:  # soundfile raises RuntimeError / LibsndfileError
        raise AudioError(wav, f"cannot read audio ({e})") from None
    if info.frames <= 0:
        raise AudioError(wav, "audio is empty")
    return int(info.samplerate), int(info.frames)


def read_facegood(directory, *, names=None, fps: float = FPS, max_frame_mismatch: float = 2.0) -> list[FacegoodTake]:
    """Every take of a FACEGOOD folder, sorted by id.

    Parameters
    ----------
    directory : path
        Folder with ``<id>.wav``, ``bs_value_<id>.npy`` and ``*bs_name*.npy``.
    names : path, optional
        The names file to use; default: the ``*bs_name*.npy`` file of the folder
        that fits the values of all takes together (:func:`choose_names`).
    fps : float
        Frame rate of the values (30).
    max_frame_mismatch : float
        Largest allowed ``|duration · fps − F|`` in frames.

    Raises
    ------
    InputError
        Missing folder / names / wav, unreadable arrays, NaN, column count or
        frame count not fitting (see the module docstring).
    """
    d = Path(directory)
    if not d.is_dir():
        raise InputError(d, "FACEGOOD folder not found")
    value_files = sorted(p for p in d.iterdir() if _VALUES.match(p.name))
    if not value_files:
        raise InputError(d, "no bs_value_<id>.npy files in the folder")
    candidates = [Path(names)] if names is not None else sorted(d.glob("*bs_name*.npy"))
    if not candidates:
        raise InputError(d, "no *bs_name*.npy names file in the folder (pass names=)")
    loaded = []
    for vf in value_files:
        tid = _VALUES.match(vf.name).group("id")
        wav = d / f"{tid}.wav"
        if not wav.is_file():
            raise InputError(vf, f"no audio {wav.name} beside it")
        loaded.append((tid, vf, wav, read_facegood_values(vf)))
    chosen = choose_names([v for *_, v in loaded], candidates, path=d)
    chan = read_facegood_names(chosen)
    takes = []
    for tid, vf, wav, v in loaded:
        if len(chan) != v.shape[1]:
            raise InputError(vf, f"{v.shape[1]} columns but {len(chan)} names in {chosen.name}")
        sr, n = _audio_info(wav)
        dur = n / sr
        mismatch = dur * fps - v.shape[0]
        if abs(mismatch) > max_frame_mismatch:
            raise InputError(vf, f"{v.shape[0]} frames at {fps:g} fps ({v.shape[0] / fps:.3f} s) but the audio "
                                 f"{wav.name} lasts {dur:.3f} s ({mismatch:+.2f} frames; at most "
                                 f"{max_frame_mismatch:g} allowed)")
        times = np.arange(v.shape[0]) / fps
        takes.append(FacegoodTake(id=tid, wav=wav, values_path=vf, names_path=chosen,
                                  motion=Motion(times=times, values=v, channels=chan), sample_rate=sr,
                                  n_samples=n, duration=dur, frame_mismatch=float(mismatch)))
    return takes
