"""Face NMF: exact-rank recovery, conventions, storage, and the error on real FACEGOOD data."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from bayes_sfc.features.nmf import (FaceNMF, fit_face_nmf, fit_group_nmfs, nmf_from_arrays, nmf_to_arrays,
                                    relative_error)


def _exact(rank=4, F=400, C=12, seed=0):
    rng = np.random.default_rng(seed)
    W = rng.gamma(1.0, 0.3, (F, rank))
    H = rng.random((rank, C)) * (rng.random((rank, C)) < 0.6)
    return W @ H, [f"c{i}" for i in range(C)]


def test_exact_rank_is_reconstructed():
    X, ch = _exact()
    m = fit_face_nmf(X, ch, n_components=4)
    assert isinstance(m, FaceNMF) and m.components.shape == (4, 12)
    assert m.reconstruction_error < 1e-3
    assert np.all(m.components >= 0) and np.allclose(m.components.max(axis=1), 1.0)
    # new frames of the same components: transform + inverse
    Y, _ = _exact(seed=1)
    Y = np.random.default_rng(2).gamma(1.0, 0.3, (50, 4)) @ (m.components * 0.7)
    assert m.error_on(Y) < 1e-3
    A = m.transform(Y)
    assert A.shape == (50, 4) and np.all(A >= 0)
    assert relative_error(Y, A, m.components) < 1e-3
    assert np.allclose(m.inverse(A), A @ m.components)


def test_components_ordered_by_energy_and_deterministic():
    X, ch = _exact(rank=6, C=15)
    a = fit_face_nmf(X, ch, n_components=3, seed=0)
    b = fit_face_nmf(X, ch, n_components=3, seed=0)
    assert a.components.tobytes() == b.components.tobytes() and a.reconstruction_error == b.reconstruction_error
    W = a.transform(X)
    energy = np.linalg.norm(W, axis=0) * np.linalg.norm(a.components, axis=1)
    assert np.all(np.diff(energy) <= 1e-6 * energy[0])


def test_tiny_negatives_are_clipped_big_ones_raise():
    X, ch = _exact()
    Xn = X.copy()
    Xn[0, 0] = -5e-4
    Xn[3, 2] = -0.0
    m = fit_face_nmf(Xn, ch, n_components=4)
    assert np.isfinite(m.reconstruction_error)
    Xn[5, 5] = -0.05
    with pytest.raises(ValueError, match="negative beyond the tolerance"):
        fit_face_nmf(Xn, ch, n_components=4)
    with pytest.raises(ValueError, match="channels but"):
        fit_face_nmf(X, ch[:-1])
    Xn[5, 5] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        fit_face_nmf(Xn, ch)


def test_all_zero_group_and_few_moving_channels():
    with pytest.warns(UserWarning, match="every weight is 0"):
        m = fit_face_nmf(np.zeros((100, 5)), list("abcde"))
    assert m.reconstruction_error == 0.0 and m.components.shape == (8, 5) and not m.components.any()
    assert np.array_equal(m.transform(np.ones((3, 5))), np.zeros((3, 8)))
    # 3 moving channels, 8 components asked: exact fit, 5 zero rows
    rng = np.random.default_rng(0)
    X = np.zeros((200, 6))
    X[:, [0, 2, 5]] = rng.random((200, 3))
    m = fit_face_nmf(X, list("abcdef"), n_components=8)
    assert m.components.shape == (8, 6)
    assert m.active.size == 3 and m.reconstruction_error < 1e-3
    assert not m.components[:, [1, 3, 4]].any()
    assert m.error_on(X[:20]) < 1e-3


def test_differences_go_through_inverse():
    X, ch = _exact()
    m = fit_face_nmf(X, ch, n_components=4)
    a = m.transform(X[:10])
    b = m.transform(X[10:20])
    assert np.allclose(m.inverse(b - a), m.inverse(b) - m.inverse(a))
    with pytest.raises(ValueError, match="components"):
        m.inverse(np.zeros((2, 3)))


def test_arrays_round_trip(tmp_path):
    X, ch = _exact()
    m = fit_face_nmf(X, ch, n_components=4)
    up = nmf_to_arrays(m, "nmf_upper")
    lo = nmf_to_arrays(fit_face_nmf(X[:, :6], ch[:6], n_components=2), "nmf_lower")
    p = tmp_path / "nmf.npz"
    np.savez(p, **up, **lo)
    with np.load(p, allow_pickle=False) as d:
        back = nmf_from_arrays(d, "nmf_upper")
        back_lo = nmf_from_arrays(d, "nmf_lower")
    assert back.components.tobytes() == m.components.tobytes()
    assert back.channels == m.channels and back.reconstruction_error == m.reconstruction_error
    assert (back.seed, back.tol, back.max_iter, back.n_iter) == (m.seed, m.tol, m.max_iter, m.n_iter)
    assert back_lo.components.shape == (2, 6)
    with pytest.raises(KeyError, match="missing"):
        nmf_from_arrays(up, "nmf_lower")
    bad = dict(up)
    bad["nmf_upper_format"] = np.asarray('{"kind": "other", "version": 1}')
    with pytest.raises(ValueError, match="not a bayes_sfc face NMF"):
        nmf_from_arrays(bad, "nmf_upper")


def test_group_nmfs_on_arkit_channels():
    from bayes_sfc.synthetic.prototypes import MOTION_CHANNELS

    rng = np.random.default_rng(0)
    F, C = 300, len(MOTION_CHANNELS)
    V = rng.random((F, 4)) @ rng.random((4, C)) / 4
    V[:, :3] = rng.normal(0, 2, (F, 3))  # head rotations: negative, not in any NMF group
    out = fit_group_nmfs(V, MOTION_CHANNELS, "arkit")
    assert set(out) == {"upper", "lower"}
    assert len(out["upper"].channels) == 11 and len(out["lower"].channels) == 27
    assert "eyeBlinkLeft" not in out["upper"].channels
    assert out["lower"].reconstruction_error < 1e-2


def test_facegood_reconstruction_error(shared_data):
    """Measured (five takes pooled, seed 0): lower face 8 components 0.158 (4: 0.376, 12: 0.082);
    the upper face never moves in these takes (error 0).  Bound: measured x 1.25."""
    from bayes_sfc.corpus.channels import assign
    from bayes_sfc.corpus.facegood import read_facegood

    takes = read_facegood(shared_data / "facegood")
    V = np.vstack([t.motion.values for t in takes])
    ch = takes[0].motion.channels
    idx = assign(ch, "facegood")
    lower = fit_face_nmf(V[:, idx["lower"]], [ch[i] for i in idx["lower"]], n_components=8, seed=0)
    assert len(lower.channels) == 53
    assert lower.reconstruction_error < 0.158 * 1.25
    # near the best rank-8 approximation (truncated SVD: 0.152), so the article's 5 % is out of reach here
    assert lower.reconstruction_error > 0.15
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert lower.error_on(V[::7, idx["lower"]]) < 0.158 * 1.25
    with pytest.warns(UserWarning, match="every weight is 0"):
        upper = fit_face_nmf(V[:, idx["upper"]], [ch[i] for i in idx["upper"]], n_components=8)
    assert upper.reconstruction_error == 0.0 and len(upper.channels) == 17
