"""The field's standard listener: openSMILE eGeMAPS v02 functionals + logistic regression.

Beside the project's prosodic listener (:mod:`bayes_sfc.evaluation.listener`),
which sees 12 sentence-level statistics of the project's own f0, rhythm and
energy, this listener sees what the affective-computing field reports on:

1. **features**: the 88 eGeMAPS v02 functionals of each take
   (``opensmile.Smile(feature_set=FeatureSet.eGeMAPSv02,
   feature_level=FeatureLevel.Functionals)``, :func:`egemaps_functionals`);
2. **per-speaker z-scoring** over that speaker's *training* takes only (a
   speaker absent from training is z-scored with the pooled training statistics);
   a constant column gets sd 1;
3. **multinomial logistic regression** (scikit-learn) whose inverse
   regularisation ``C`` is chosen by **leave-one-sentence-out** cross-validation
   on the training takes (:class:`sklearn.model_selection.GridSearchCV` with
   :class:`~sklearn.model_selection.LeaveOneGroupOut`, groups = sentences;
   macro-F1 scoring), then refitted on all training takes.

:data:`PROSODY_COLUMNS` is the **prosody-only** subset: the F0, loudness and
temporal functionals (and the equivalent sound level), by openSMILE's names;
the rest (spectral, MFCC, formants, jitter/shimmer, HNR, H1–H2, tilt) is the
voice-quality and spectral share, so that full vs prosody-only shows what voice
quality adds.  Scores, confusions and the likelihood-ratio test are the
prosodic listener's (:func:`~bayes_sfc.evaluation.listener.scores`,
:func:`~bayes_sfc.evaluation.listener.likelihood_ratio_test`).

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> y = np.repeat(["a", "b"], 12); spk = np.tile(["s1", "s2"], 12); sent = np.tile(np.arange(6).repeat(2), 2)
>>> X = rng.standard_normal((24, 3)) + (y == "b")[:, None] * 3.0
>>> lis = train_egemaps_listener(X, y, speakers=spk, sentences=sent, columns=None, Cs=(0.1, 1.0))
>>> float(np.mean(listen_egemaps(lis, X, speakers=spk) == y))
1.0
"""

from __future__ import annotations

import logging
import warnings
from typing import NamedTuple, Sequence

import numpy as np
import opensmile
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import GridSearchCV, LeaveOneGroupOut
from sklearn.pipeline import Pipeline

from ..errors import InputError
from .listener import likelihood_ratio_test, scores

__all__ = ["EGEMAPS_N", "PROSODY_PREFIXES", "PROSODY_EXTRA", "prosody_columns", "PROSODY_COLUMNS",
           "egemaps_names", "egemaps_functionals", "SpeakerNorm", "EgemapsListener", "train_egemaps_listener",
           "standardise", "listen_egemaps", "SpeakerScaler", "fit_norm", "sentence_folds", "scores", "likelihood_ratio_test", "DEFAULT_CS"]

log = logging.getLogger(__name__)

EGEMAPS_N = 88
#: openSMILE name prefixes of the prosody-only subset: F0 and loudness functionals
PROSODY_PREFIXES = ("F0semitoneFrom27.5Hz_", "loudness_sma3_")
#: ... plus the temporal functionals and the equivalent sound level
PROSODY_EXTRA = ("loudnessPeaksPerSec", "VoicedSegmentsPerSec", "MeanVoicedSegmentLengthSec",
                 "StddevVoicedSegmentLengthSec", "MeanUnvoicedSegmentLength", "StddevUnvoicedSegmentLength",
                 "equivalentSoundLevel_dBp")
#: regularisation grid searched by leave-one-sentence-out CV
DEFAULT_CS = (0.003, 0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0)

_SMILE = None


def _smile():
    global _SMILE
    if _SMILE is None:
        _SMILE = opensmile.Smile(feature_set=opensmile.FeatureSet.eGeMAPSv02,
                                 feature_level=opensmile.FeatureLevel.Functionals)
    return _SMILE


def egemaps_names() -> tuple[str, ...]:
    """The 88 eGeMAPS v02 functional names, in openSMILE's order."""
    return tuple(_smile().feature_names)


def prosody_columns(names: Sequence[str]) -> tuple[str, ...]:
    """The prosody-only subset of ``names`` (see :data:`PROSODY_PREFIXES`, :data:`PROSODY_EXTRA`).

    Examples
    --------
    >>> prosody_columns(["F0semitoneFrom27.5Hz_sma3nz_amean", "mfcc1_sma3_amean", "VoicedSegmentsPerSec"])
    ('F0semitoneFrom27.5Hz_sma3nz_amean', 'VoicedSegmentsPerSec')
    """
    return tuple(n for n in names if n.startswith(PROSODY_PREFIXES) or n in PROSODY_EXTRA)


def __getattr__(name):     # PROSODY_COLUMNS needs openSMILE's names: computed on first use
    if name == "PROSODY_COLUMNS":
        return prosody_columns(egemaps_names())
    raise AttributeError(name)


def egemaps_functionals(sources, *, sr: int | None = None) -> np.ndarray:
    """(n, 88) eGeMAPS v02 functionals of wav paths or of sample arrays (then ``sr`` is needed).

    Raises :class:`InputError` naming a file openSMILE cannot read.
    """
    smile = _smile()
    rows = []
    for src in sources:
        if isinstance(src, np.ndarray):
            if sr is None:
                raise InputError(None, "egemaps_functionals: arrays need their sample rate (sr=)")
            df = smile.process_signal(np.asarray(src, np.float32), sr)
        else:
            try:
                df = smile.process_file(str(src))
            except Exception as e:       # openSMILE raises plain RuntimeErrors for unreadable files
                raise InputError(src, f"openSMILE could not read it ({' '.join(str(e).split())[:120]})") from None
        rows.append(np.asarray(df.values, float)[0])
    return np.asarray(rows, float).reshape(-1, EGEMAPS_N)


class SpeakerNorm(NamedTuple):
    """Per-speaker mean and sd (training takes), and the pooled ones for unseen speakers."""

    mean: dict
    sd: dict
    pooled_mean: np.ndarray
    pooled_sd: np.ndarray


class EgemapsListener(NamedTuple):
    model: object           # sklearn LogisticRegression
    styles: tuple
    columns: tuple | None   # column indices used (None: all)
    names: tuple | None     # their names, if known
    norm: SpeakerNorm
    C: float
    cv_scores: dict         # C -> mean leave-one-sentence-out macro-F1
    codes: dict             # speaker -> code given to the scaler


def _sd(x: np.ndarray) -> np.ndarray:
    s = np.nanstd(x, axis=0)
    return np.where(np.isfinite(s) & (s > 1e-12), s, 1.0)


def fit_norm(X: np.ndarray, speakers: Sequence[str]) -> SpeakerNorm:
    """Per-speaker z-score statistics of the rows ``X`` (training takes only).

    Examples
    --------
    >>> n = fit_norm(np.array([[0.0], [2.0], [10.0], [14.0]]), ["a", "a", "b", "b"])
    >>> float(n.mean["b"][0]), float(n.sd["a"][0])
    (12.0, 1.0)
    """
    X = np.asarray(X, float)
    spk = np.asarray(speakers)
    mean, sd = {}, {}
    for s in np.unique(spk):
        m = spk == s
        mean[str(s)] = np.nanmean(X[m], axis=0)
        sd[str(s)] = _sd(X[m])
    return SpeakerNorm(mean, sd, np.nanmean(X, axis=0), _sd(X))


def _apply_norm(norm: SpeakerNorm, X: np.ndarray, speakers: Sequence[str]) -> np.ndarray:
    X = np.asarray(X, float)
    Z = np.empty_like(X)
    for i, s in enumerate(np.asarray(speakers)):
        mu = norm.mean.get(str(s), norm.pooled_mean)
        sd = norm.sd.get(str(s), norm.pooled_sd)
        Z[i] = (X[i] - mu) / sd
    return np.nan_to_num(Z, nan=0.0)


def _select(X: np.ndarray, columns) -> np.ndarray:
    X = np.asarray(X, float)
    return X if columns is None else X[:, list(columns)]


def _resolve_columns(columns, n_cols: int):
    if columns is None:
        return None, None
    if isinstance(columns, str):
        if columns != "prosody":
            raise ValueError(f"columns must be None, 'prosody' or indices, got {columns!r}")
        names = egemaps_names()
        if n_cols != len(names):
            raise ValueError(f"'prosody' needs the 88 eGeMAPS columns, got {n_cols}")
        keep = set(prosody_columns(names))
        idx = tuple(i for i, n in enumerate(names) if n in keep)
        return idx, tuple(names[i] for i in idx)
    idx = tuple(int(i) for i in columns)
    return idx, None


class SpeakerScaler:
    """scikit-learn transformer: z-scores every column per speaker, the speaker code in column 0.

    Fitted inside each cross-validation fold, so a held-out sentence never
    contributes to the statistics it is scaled with.  Code −1 (or a code unseen
    in fitting) is scaled with the pooled statistics.  Drops column 0 and keeps
    ``columns`` (indices into the remaining columns; None: all).
    """

    def __init__(self, columns=None):
        self.columns = columns

    def get_params(self, deep=True):
        return {"columns": self.columns}

    def set_params(self, **kw):
        for k, v in kw.items():
            setattr(self, k, v)
        return self

    def fit(self, X, y=None):
        X = np.asarray(X, float)
        self.norm_ = fit_norm(X[:, 1:], X[:, 0].astype(int).astype(str))
        return self

    def transform(self, X):
        X = np.asarray(X, float)
        return _select(_apply_norm(self.norm_, X[:, 1:], X[:, 0].astype(int).astype(str)), self.columns)

    def fit_transform(self, X, y=None):
        return self.fit(X, y).transform(X)


def _with_codes(X: np.ndarray, speakers: Sequence[str], codes: dict) -> np.ndarray:
    c = np.array([codes.get(str(s), -1) for s in speakers], float)
    return np.column_stack([c, np.asarray(X, float)])


def train_egemaps_listener(X: np.ndarray, y: Sequence[str], *, speakers: Sequence[str], sentences: Sequence,
                           columns=None, Cs: Sequence[float] = DEFAULT_CS, seed: int = 0) -> EgemapsListener:
    """Fit the listener on training takes (rows of ``X``) with their styles, speakers and sentences.

    Parameters
    ----------
    X : (n, F) functionals (:func:`egemaps_functionals`) of the training takes
    y : (n,) style labels
    speakers : (n,) speaker of each take (z-scoring is per speaker, over training rows only,
        re-fitted inside every cross-validation fold)
    sentences : (n,) sentence of each take (the groups of the leave-one-sentence-out CV)
    columns : None, "prosody" or indices
        All columns, the prosody-only subset (:data:`PROSODY_COLUMNS`), or given indices.
    Cs : grid of inverse regularisation strengths
    seed : random state of the solver

    Raises
    ------
    InputError
        Fewer than two styles or two sentences.
    """
    y = np.asarray(list(y))
    groups = np.asarray(list(sentences))
    if len(set(y.tolist())) < 2:
        raise InputError(None, "the eGeMAPS listener needs takes of at least two styles")
    if len(set(groups.tolist())) < 2:
        raise InputError(None, "choosing C by leave-one-sentence-out needs at least two training sentences")
    X = np.asarray(X, float)
    idx, names = _resolve_columns(columns, X.shape[1])
    codes = {s: i for i, s in enumerate(sorted({str(v) for v in speakers}))}
    Xc = _with_codes(X, speakers, codes)
    lr = LogisticRegression(max_iter=5000, random_state=seed)
    # scikit-learn >= 1.10 spells the strength alpha = 1/C (C is deprecated there): same model
    key, grid = ("alpha", [1.0 / c for c in Cs]) if "alpha" in lr.get_params() else ("C", list(Cs))
    pipe = Pipeline([("speaker_z", SpeakerScaler(columns=idx)), ("logreg", lr)])
    gs = GridSearchCV(pipe, {f"logreg__{key}": grid}, cv=LeaveOneGroupOut(), scoring="f1_macro", refit=True,
                      error_score=np.nan)
    with np.errstate(all="ignore"):
        with warnings.catch_warnings():      # a CV fold may lack a style: its F1 is 0 by definition
            warnings.simplefilter("ignore")
            gs.fit(Xc, y, groups=groups)
    to_C = (lambda a: 1.0 / float(a)) if key == "alpha" else float
    cv = {to_C(c): float(v) for c, v in zip(gs.cv_results_[f"param_logreg__{key}"], gs.cv_results_["mean_test_score"])}
    C = to_C(gs.best_params_[f"logreg__{key}"])
    C = min(Cs, key=lambda c: abs(c - C))      # the grid's own value (1/(1/C) may differ in the last bit)
    cv = {min(Cs, key=lambda c: abs(c - k)): v for k, v in cv.items()}
    log.info("eGeMAPS listener: C=%g chosen by leave-one-sentence-out (%d sentences)", C, len(set(groups.tolist())))
    best = gs.best_estimator_
    return EgemapsListener(model=best, styles=tuple(best.classes_), columns=idx, names=names,
                           norm=best.named_steps["speaker_z"].norm_, C=C, cv_scores=cv, codes=codes)


def standardise(listener: EgemapsListener, X: np.ndarray, speakers: Sequence[str]) -> np.ndarray:
    """``X`` z-scored with the listener's per-speaker training statistics, columns selected."""
    return listener.model.named_steps["speaker_z"].transform(_with_codes(X, speakers, listener.codes))


def listen_egemaps(listener: EgemapsListener, X: np.ndarray, *, speakers: Sequence[str]) -> np.ndarray:
    """The listener's answers (style labels) for takes with functionals ``X`` of the given speakers."""
    return np.asarray(listener.model.predict(_with_codes(X, speakers, listener.codes)))


def sentence_folds(sentences: Sequence[str], *, n_folds: int, seed: int = 0) -> list[list[str]]:
    """The sentence ids split into ``n_folds`` groups, shuffled with ``seed``.

    The same split as :func:`bayes_sfc.evaluation.heldout.sentence_folds` for the
    same sentences and seed.

    Examples
    --------
    >>> sorted(sum(sentence_folds(["s1", "s2", "s3", "s4"], n_folds=2), []))
    ['s1', 's2', 's3', 's4']
    """
    sents = sorted(set(sentences))
    order = np.random.default_rng(seed).permutation(len(sents))
    return [sorted(sents[i] for i in order[f::n_folds]) for f in range(n_folds)]
