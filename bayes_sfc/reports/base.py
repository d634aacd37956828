"""The one interface of every report: ``build(ctx: ReportContext) -> Report``.

Standard library only, so that the CLI can import it without numpy.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

__all__ = ["Report", "ReportContext", "FitRecord", "fit_for_report", "REPORT_STREAMS", "report_seed"]


@dataclass(frozen=True)
class ReportContext:
    """What a report builder is given.

    Parameters
    ----------
    out : Path
        The reports folder; builders write their figures here (the CLI writes
        the metrics and markdown files, both or neither).
    seed : int
        Root seed of the report's fits, draws and corpus.
    fast : bool
        Fewer steps and draws (smoke runs, tests); the markdown says so.
    progress : bool
        Progress bars and progress lines on the terminal.
    shared_data : Path or None
        The real-data folder (``../shared/data``); None skips its sections.
    only : tuple of str or None
        The sections to build, for a report that has them (its ``SECTIONS``);
        None builds all.
    """

    out: Path
    seed: int = 0
    fast: bool = False
    progress: bool = False
    shared_data: Path | None = None
    only: tuple | None = None


class Report(NamedTuple):
    """What a report builder returns.

    Attributes
    ----------
    metrics : dict
        JSON-ready numbers (written as the report's ``.json`` file).
    markdown : str
        The report text (written as the report's ``.md`` file).
    figures : dict
        Figures the builder wrote into ``ctx.out``: kind -> file name (or, for
        the evaluation report, section -> {kind: file name}); empty for none.
    """

    metrics: dict
    markdown: str
    figures: dict


class FitRecord(NamedTuple):
    """A report's model fit: the model, its wall time and its diagnostics warnings."""

    model: object
    wall_s: float
    warnings: list


def fit_for_report(fs, train, *, seed: int, also=None, **options) -> FitRecord:
    """``fit_model(fs, seed=seed, utterances=train, **options)``, timed, its warnings recorded, not shown.

    The warnings kept (sorted, each message once) are the
    :class:`~bayes_sfc.inference.fit.DiagnosticsWarning` s, matched by class, and those
    for which ``also(warning)`` is true.  (numpy, JAX and the fit itself are
    imported here, at call time: this module stays importable without numpy.)
    """
    # lazy: --help imports this module (through cli/report.py); the library loads when a report runs
    from ..inference.fit import DiagnosticsWarning, fit_model

    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        model = fit_model(fs, seed=seed, utterances=train, **options)
    wall = time.perf_counter() - t0
    msgs = sorted({str(x.message) for x in w
                   if issubclass(x.category, DiagnosticsWarning) or (also is not None and also(x))})
    return FitRecord(model, wall, msgs)


#: The named streams of a report's root seed (:func:`report_seed`), one split shared by the reports, so that
#: the evaluation and conversion reports hold out the same sentences: ``folds`` (the sentence folds), ``split``
#: (the embedded corpus's held-out sentences), ``fits`` (the model fits), ``evaluations`` (``run_heldout``),
#: ``conversions`` (``convert``), ``sbc`` (the prototype ranks), ``bootstrap`` (the LR tests' bootstrap by line;
#: appended last, so that the other streams kept their keys: JAX's threefry split is partitionable).
REPORT_STREAMS = ("folds", "split", "fits", "evaluations", "conversions", "sbc", "bootstrap")


def report_seed(seed: int, stream: str, fold: int | None = None) -> int:
    """The integer seed of ``stream`` (:data:`REPORT_STREAMS`) of the report's root ``seed``, fold ``fold``'s own if given.

    ``numpy_seed(fold_in(subkeys(seed, REPORT_STREAMS)[stream], fold))``: fold *f* of one seed is not
    fold 0 of another (as ``seed + f`` was).  JAX is imported at call time (this module stays
    importable without it).
    """
    # lazy: --help imports this module (through cli/report.py); the library loads when a report runs
    import jax

    from ..seeds import numpy_seed, subkeys

    key = subkeys(seed, REPORT_STREAMS)[stream]
    return numpy_seed(key if fold is None else jax.random.fold_in(key, int(fold)))
