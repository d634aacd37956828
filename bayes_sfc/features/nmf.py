"""Non-negative matrix factorisation of face blendshapes, per face group (SPEC §1).

The article reduces the upper face (19 blendshapes) and the lower face (29) by
NMF to 8 components each (< 5 % reconstruction error).  Here, per group
(``upper`` and ``lower`` of a :mod:`~bayes_sfc.corpus.channels` map), the
frames × channels matrix ``X`` of blendshape weights is factorised as
``X ≈ W H`` with scikit-learn's :class:`~sklearn.decomposition.NMF`
(Frobenius loss, coordinate-descent solver, ``init="nndsvda"``, deterministic
``random_state``).

Conventions
-----------
* **Tiny negatives are clipped to 0 before fitting.**  Rig exports and CSV
  rounding give values such as ``-0.0`` or ``-1e-9``; NMF needs ``X ≥ 0``.  A
  value below ``-negative_tol`` (default 1e-3) is not a rounding artefact and
  raises :class:`ValueError`.  Values above 1 are kept.
* **Relative reconstruction error** ``= ||X − W H||_F / ||X||_F`` on the
  (clipped) training matrix, ``W`` the fitted activations.  For an all-zero
  ``X`` it is defined as 0 (the zero factorisation is exact) and a warning says
  the group never moves.
* Channels that are 0 in every training frame are left out of the fit and get
  zero weight in every component (the optimum anyway; it makes the fit faster).
* ``n_components`` is kept as asked (shapes stay stable for the generators);
  when fewer channels move than components are asked, the fit uses as many
  components as moving channels (an exact factorisation) and the remaining rows
  of ``components`` are zero, with zero activations.
* Components are ordered by decreasing energy ``||W_k|| · ||H_k||`` and scaled
  so that each component's largest channel weight is 1 (activation 1 = the
  component's shape at full strength).

``transform`` solves for the activations of new frames with the components fixed
(``sklearn.decomposition.non_negative_factorization(..., update_H=False)``, the
same solver ``NMF.transform`` uses).  ``inverse`` maps activations back to
channels (``A @ components``); it is linear, so it also maps *differences* of
activations (the differential motion) to differences of weights.

Measured on the five FACEGOOD takes pooled (16 772 frames at 30 fps; lower face
= the ``facegood`` map's 53 controls, 29 of which move; seed 0): relative error
**0.158 with 8 components** (4: 0.376, 12: 0.082, 16: 0.016).  The article's
"< 5 % with 8" is *not* reached on this rig, and cannot be: the moving lower-face
controls have rank 21 (11 left/right pairs move together) and even the best
unconstrained rank-8 approximation (truncated SVD) leaves 0.152.  The upper
face (17 controls) is 0 in every frame of these takes: error 0 by the
convention above.  Fit time ≈ 1.5-3 s on 2 CPU cores.
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np

from ..corpus.channels import assign
from ..records import pack, unpack
from sklearn.decomposition import NMF, non_negative_factorization

__all__ = ["N_COMPONENTS", "NEGATIVE_TOL", "FaceNMF", "fit_face_nmf", "fit_group_nmfs", "relative_error",
           "nmf_to_arrays", "nmf_from_arrays"]

N_COMPONENTS = 8
NEGATIVE_TOL = 1e-3
_FORMAT = {"kind": "bayes_sfc.face_nmf", "version": 1}


def relative_error(X, W, H) -> float:
    """``||X − W H||_F / ||X||_F`` (0 when ``X`` is all zero)."""
    X = np.asarray(X, float)
    nx = float(np.linalg.norm(X))
    if nx == 0.0:
        return 0.0
    return float(np.linalg.norm(X - np.asarray(W, float) @ np.asarray(H, float)) / nx)


def _prepare(frames, n_channels: int, negative_tol: float) -> np.ndarray:
    X = np.asarray(frames, dtype=float)
    if X.ndim != 2:
        raise ValueError(f"frames must be a 2-D array (frames x channels), got shape {X.shape}")
    if X.shape[1] != n_channels:
        raise ValueError(f"frames have {X.shape[1]} channels but {n_channels} channel names were given")
    if not np.all(np.isfinite(X)):
        raise ValueError("frames hold NaN or infinite values")
    if X.size and X.min() < -negative_tol:
        r, c = np.unravel_index(int(np.argmin(X)), X.shape)
        raise ValueError(f"value {X[r, c]:.4g} at frame {r}, channel {c} is negative beyond the tolerance "
                         f"{negative_tol:g}: these are not blendshape weights")
    return np.clip(X, 0.0, None)


class FaceNMF(NamedTuple):
    """A fitted NMF of one face group (numpy only; save with :func:`nmf_to_arrays`).

    Attributes
    ----------
    components : (k, C) float
        Non-negative components, each scaled to a maximum of 1 (zero rows: unused).
    channels : tuple[str, ...]
        The C channel names, in column order.
    reconstruction_error : float
        Relative error on the training frames (module docstring).
    n_iter : int
        Solver iterations of the fit.
    seed : int
    max_iter : int
    tol : float
    """

    components: np.ndarray
    channels: tuple
    reconstruction_error: float
    n_iter: int = 0
    seed: int = 0
    max_iter: int = 2000
    tol: float = 1e-5

    @property
    def n_components(self) -> int:
        return int(self.components.shape[0])

    @property
    def active(self) -> np.ndarray:
        """Rows of ``components`` that are not all zero."""
        return np.flatnonzero(np.any(self.components > 0, axis=1))

    def transform(self, frames, *, negative_tol: float = NEGATIVE_TOL) -> np.ndarray:
        """Activations (F, k) of new frames (F, C), components fixed."""
        X = _prepare(frames, len(self.channels), negative_tol)
        A = np.zeros((X.shape[0], self.n_components))
        act = self.active
        if act.size == 0 or X.shape[0] == 0 or not np.any(X > 0):
            return A
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Maximum number of iterations")
            W, _, _ = non_negative_factorization(
                X, H=np.ascontiguousarray(self.components[act]), n_components=int(act.size), init="custom",
                update_H=False, solver="cd", beta_loss="frobenius", tol=self.tol, max_iter=self.max_iter,
                random_state=self.seed)
        A[:, act] = W
        return A

    def inverse(self, activations) -> np.ndarray:
        """Channel values (F, C) = ``activations @ components`` (no clipping: differences are allowed)."""
        A = np.asarray(activations, dtype=float)
        if A.shape[-1] != self.n_components:
            raise ValueError(f"activations have {A.shape[-1]} columns, the NMF has {self.n_components} components")
        return A @ self.components

    def error_on(self, frames) -> float:
        """Relative reconstruction error of ``frames`` through :meth:`transform` and :meth:`inverse`."""
        X = _prepare(frames, len(self.channels), NEGATIVE_TOL)
        return relative_error(X, self.transform(X), self.components)


def fit_face_nmf(motion_frames, channels, *, n_components: int = N_COMPONENTS, seed: int = 0,
                 max_iter: int = 2000, tol: float = 1e-5, negative_tol: float = NEGATIVE_TOL) -> FaceNMF:
    # over 60 lines: a 24-line docstring; the body (~40 lines) is the checks and one scikit-learn NMF fit per group
    """Fit the NMF of one face group.

    Parameters
    ----------
    motion_frames : (F, C) array
        Blendshape weights of the group's channels (frames of all training takes stacked).
    channels : sequence of str
        The C channel names.
    n_components : int
        Components kept (8, as in the article).
    seed : int
        ``random_state`` of scikit-learn (the fit is deterministic given it).
    max_iter, tol : solver settings (coordinate descent).  ``tol`` = 1e-5, ten times
        tighter than scikit-learn's default: exact-rank data then come back to
        ~3e-4 relative error instead of ~1.3e-3; on FACEGOOD both give 0.1583.
    negative_tol : float
        Values in ``[-negative_tol, 0)`` are clipped to 0; lower values raise.

    Returns
    -------
    FaceNMF
    """
    channels = tuple(str(c) for c in channels)
    if int(n_components) < 1:
        raise ValueError(f"n_components must be >= 1, got {n_components!r}")
    k = int(n_components)
    X = _prepare(motion_frames, len(channels), negative_tol)
    H = np.zeros((k, len(channels)))
    moving = np.flatnonzero(X.max(axis=0) > 0) if X.shape[0] else np.array([], int)
    if moving.size == 0:
        warnings.warn(f"NMF of {len(channels)} channels: every weight is 0 in every frame; the components are "
                      "zero and the reconstruction error is 0 by definition", UserWarning, stacklevel=2)
        return FaceNMF(components=H, channels=channels, reconstruction_error=0.0, n_iter=0, seed=int(seed),
                       max_iter=int(max_iter), tol=float(tol))
    Xa = X[:, moving]
    k_fit = min(k, moving.size, X.shape[0])
    model = NMF(n_components=k_fit, init="nndsvda", solver="cd", beta_loss="frobenius", tol=tol,
                max_iter=int(max_iter), random_state=int(seed))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        W = model.fit_transform(Xa)
    for w in caught:
        if "Maximum number of iterations" in str(w.message):
            warnings.warn(f"NMF did not converge in {max_iter} iterations (tol {tol:g}); raise max_iter",
                          UserWarning, stacklevel=2)
        elif not issubclass(w.category, (DeprecationWarning, FutureWarning)):
            warnings.warn(w.message, w.category, stacklevel=2)
    Ha = model.components_
    scale = Ha.max(axis=1)
    scale = np.where(scale > 0, scale, 1.0)
    Ha = Ha / scale[:, None]
    W = W * scale[None, :]
    energy = np.linalg.norm(W, axis=0) * np.linalg.norm(Ha, axis=1)
    order = np.argsort(-energy, kind="stable")
    H[:k_fit, moving] = Ha[order]
    W = W[:, order]
    err = relative_error(X, np.concatenate([W, np.zeros((W.shape[0], k - k_fit))], axis=1), H)
    return FaceNMF(components=H, channels=channels, reconstruction_error=err, n_iter=int(model.n_iter_),
                   seed=int(seed), max_iter=int(max_iter), tol=float(tol))


def fit_group_nmfs(values, channels, cmap="arkit", *, groups=("upper", "lower"), n_components: int = N_COMPONENTS,
                   seed: int = 0, strict: bool = False, **kw) -> dict[str, FaceNMF]:
    """One :class:`FaceNMF` per face group of a channel map.

    ``values`` (F, C_all) holds every channel of the motion (``channels`` their
    names); the columns of each group are picked with
    :func:`bayes_sfc.corpus.channels.assign` (unknown channels ignored unless
    ``strict``).  Groups without channels are skipped.
    """
    idx = assign(list(channels), cmap, strict=strict)
    values = np.asarray(values, float)
    out = {}
    for g in groups:
        cols = idx.get(g, [])
        if cols:
            out[g] = fit_face_nmf(values[:, cols], [channels[i] for i in cols], n_components=n_components,
                                  seed=seed, **kw)
    return out


def nmf_to_arrays(nmf: FaceNMF, prefix: str = "nmf") -> dict[str, np.ndarray]:
    """Plain arrays (float, str; no objects) for an ``npz`` file; ``prefix`` lets several groups share one file."""
    return pack(prefix, {"components": np.asarray(nmf.components, dtype=float),
                         "channels": np.asarray(nmf.channels, dtype=str),
                         "error": np.asarray(float(nmf.reconstruction_error))},
                meta={**_FORMAT, "n_iter": int(nmf.n_iter), "seed": int(nmf.seed), "max_iter": int(nmf.max_iter),
                      "tol": float(nmf.tol)})


def nmf_from_arrays(d, prefix: str = "nmf") -> FaceNMF:
    """Inverse of :func:`nmf_to_arrays` (``d``: a dict or an open ``np.load(..., allow_pickle=False)`` file).

    Raises ``KeyError`` or ``ValueError`` as :func:`bayes_sfc.records.unpack` does, and ``ValueError`` for
    channels that do not fit the components.
    """
    a, meta = unpack(d, prefix, ("components", "channels", "error"), what="face NMF", kind=_FORMAT["kind"],
                     version=_FORMAT["version"])
    comp = a["components"].astype(float)
    chans = tuple(str(c) for c in a["channels"].astype(str).tolist())
    if comp.ndim != 2 or comp.shape[1] != len(chans):
        raise ValueError(f"components of shape {comp.shape} do not fit {len(chans)} channels")
    return FaceNMF(components=comp, channels=chans, reconstruction_error=float(a["error"]),
                   n_iter=int(meta.get("n_iter", 0)), seed=int(meta.get("seed", 0)),
                   max_iter=int(meta.get("max_iter", 2000)), tol=float(meta.get("tol", 1e-5)))
