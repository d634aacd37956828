"""Reading audio files with clear errors (soundfile underneath)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import soundfile as sf

from ..errors import AudioError

__all__ = ["load_audio", "audio_duration"]


def load_audio(path: str | Path) -> tuple[np.ndarray, int]:
    """Read a sound file as mono float64 samples in [-1, 1].

    Multi-channel files are averaged to mono.

    Raises
    ------
    AudioError
        If the file is missing, not readable audio, empty, or holds NaN/inf.

    Examples
    --------
    >>> import numpy as np, soundfile as sf, tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "a.wav")
    >>> sf.write(p, np.zeros(160), 16000)
    >>> y, sr = load_audio(p); y.shape, sr
    ((160,), 16000)
    """
    path = Path(path)
    if not path.is_file():
        raise AudioError(path, "audio file not found")
    try:
        y, sr = sf.read(str(path), dtype="float64", always_2d=True)
    except Exception as e:  # soundfile raises LibsndfileError / RuntimeError / TypeError
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise AudioError(path, f"not a readable audio file ({msg})") from None
    if y.shape[0] == 0:
        raise AudioError(path, "audio file holds no samples")
    if not np.all(np.isfinite(y)):
        raise AudioError(path, "audio holds NaN or infinite samples")
    return y.mean(axis=1), int(sr)


def audio_duration(path: str | Path) -> float:
    """Duration in seconds from the file header (raises :class:`AudioError`)."""
    path = Path(path)
    if not path.is_file():
        raise AudioError(path, "audio file not found")
    try:
        info = sf.info(str(path))
    except Exception as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise AudioError(path, f"not a readable audio file ({msg})") from None
    if info.frames == 0:
        raise AudioError(path, "audio file holds no samples")
    return info.frames / info.samplerate
