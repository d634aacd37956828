"""Shared fixtures: paths to ../shared/data (skipped when absent) and small made-up data."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"

os.environ.setdefault("MPLBACKEND", "Agg")

# JAX's settings (XLA flag, compilation cache) are applied explicitly, before any test imports JAX:
# importing bayes_sfc does not do it (bayes_sfc.jaxconfig)
from bayes_sfc.jaxconfig import configure_jax  # noqa: E402

configure_jax()


def _need(sub: str = "") -> Path:
    p = SHARED_DATA / sub if sub else SHARED_DATA
    if not p.exists():
        pytest.skip(f"real data not available: {p} is absent (it is provided beside the repository as ../shared/data)")
    return p


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The read-only ../shared/data folder (tests skip when it is absent)."""
    return _need()


@pytest.fixture(scope="session")
def emodb_dir() -> Path:
    return _need("emodb")


@pytest.fixture(scope="session")
def fixtures_dir() -> Path:
    return _need("fixtures")


# --- a toy take made here: harmonic vowels of known f0 and level ---------------

import numpy as np  # noqa: E402

TOY_SR = 16000
#: (label, start, end, f0 Hz or None for unvoiced noise, amplitude)
TOY_PHONES = [
    ("", 0.00, 0.10, None, 0.0),
    ("p", 0.10, 0.16, None, 0.01),
    ("a", 0.16, 0.36, 150.0, 0.30),
    ("t", 0.36, 0.42, None, 0.01),
    ("i", 0.42, 0.60, 180.0, 0.20),
    ("", 0.60, 0.75, None, 0.0),
    ("l", 0.75, 0.82, 130.0, 0.05),
    ("u", 0.82, 1.02, 120.0, 0.25),
    ("", 1.02, 1.20, None, 0.0),
]


def toy_signal(phones=TOY_PHONES, sr: int = TOY_SR, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    total = phones[-1][2]
    y = np.zeros(int(round(total * sr)))
    for _, t0, t1, f0, amp in phones:
        a, b = int(round(t0 * sr)), int(round(t1 * sr))
        t = np.arange(b - a) / sr
        if f0 is None:
            y[a:b] = amp * rng.standard_normal(b - a) * 0.5
        else:
            # a few harmonics with decaying amplitude: Praat's ac pitch finds f0 easily
            s = sum((0.7 ** k) * np.sin(2 * np.pi * f0 * (k + 1) * t) for k in range(6))
            y[a:b] = amp * s / np.sqrt(np.mean(s * s)) / np.sqrt(2)
    return y


def write_toy_textgrid(path, phones=TOY_PHONES, words=(("pati", 0.10, 0.60), ("lu", 0.75, 1.02))):
    from bayes_sfc.corpus.textgrid import write_textgrid

    total = phones[-1][2]
    write_textgrid(path, xmax=total, tiers=[("words", [(t0, t1, w) for w, t0, t1 in words]),
                                           ("phones", [(t0, t1, lab) for lab, t0, t1, *_ in phones])])


@pytest.fixture()
def toy_take(tmp_path):
    """(wav path, TextGrid path) of the toy take, written into ``tmp_path``."""
    import soundfile as sf

    wav = tmp_path / "toy.wav"
    tg = tmp_path / "toy.TextGrid"
    sf.write(wav, toy_signal(), TOY_SR, subtype="PCM_16")
    write_toy_textgrid(tg)
    return wav, tg
