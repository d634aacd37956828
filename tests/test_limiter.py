"""The look-ahead peak limiter (bayes_sfc.synthesis.limiter)."""

from __future__ import annotations

import numpy as np
import pytest

from bayes_sfc.synthesis.limiter import limit_peaks, nucleus_gain_db

SR = 16000


def _vowels(peaks=(0.6, 1.4, 0.8), f0=120.0, seed=0):
    """Three 0.3 s pulse-like vowels (phase-aligned harmonics, as WORLD writes them) of the given peaks."""
    t = np.arange(int(0.3 * SR)) / SR
    pulse = sum(0.7 ** k * np.cos(2 * np.pi * f0 * (k + 1) * t) for k in range(12))
    pulse /= np.abs(pulse).max()
    gap = np.random.default_rng(seed).normal(0, 0.01, int(0.2 * SR))
    return np.concatenate([np.concatenate([p * pulse, gap]) for p in peaks])


def test_peaks_bounded_and_gain_local():
    y = _vowels()
    out, g = limit_peaks(y, SR, limit=0.99)
    assert np.abs(out).max() <= 0.99
    assert np.all((g > 0) & (g <= 1))
    n = int(0.5 * SR)      # the first vowel and its gap lie one window away from the loud vowel
    assert np.all(g[: n - int(0.011 * SR)] == 1.0)
    assert np.all(g[2 * n + int(0.011 * SR):] == 1.0)
    np.testing.assert_array_equal(out[:n - 200], y[:n - 200])


def test_quiet_input_is_untouched():
    y = _vowels(peaks=(0.3, 0.5, 0.4))
    out, g = limit_peaks(y, SR, limit=0.99)
    np.testing.assert_array_equal(out, y)
    assert np.all(g == 1.0)


def test_loudness_kept_where_whole_scaling_lost_it():
    """Only the over-full-scale vowel is turned down: the other two keep their level, which scaling the whole
    take by limit / peak would have lowered by 3 dB."""
    y = _vowels()
    out, g = limit_peaks(y, SR, limit=0.99)
    nuclei = [(0.0, 0.3), (0.5, 0.8), (1.0, 1.3)]
    cut = nucleus_gain_db(y, g, SR, nuclei)
    assert abs(cut[0]) < 1e-9 and abs(cut[2]) < 1e-9
    assert -3.2 < cut[1] < -2.0         # 20 log10(0.99 / 1.4) = -3.0 dB, applied over the loud vowel
    e = lambda x: 10 * np.log10(np.sum(x ** 2))        # noqa: E731
    assert e(out) - e(y * 0.99 / np.abs(y).max()) > 1.0    # louder than the whole-take scaling


def test_bad_limit():
    with pytest.raises(ValueError, match="limit"):
        limit_peaks(np.zeros(10), SR, limit=0.0)


def test_same_input_same_bytes():
    y = _vowels(seed=3)
    a, _ = limit_peaks(y, SR, limit=0.9)
    b, _ = limit_peaks(y.copy(), SR, limit=0.9)
    assert a.tobytes() == b.tobytes()
