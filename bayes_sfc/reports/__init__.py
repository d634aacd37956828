"""The reports in ``reports/`` (``bayes-sfc report NAME --out reports``): one module a report.

Each module has ``build(ctx: ReportContext) -> Report`` and ``FILES``, the
(metrics, markdown) file names the CLI writes.  This package sits above
:mod:`bayes_sfc.evaluation` (it fits models, reads ``../shared/data`` and
writes markdown); nothing in the library imports it.

==================  ====================================  ===========================================
name                module                                files
==================  ====================================  ===========================================
``features``        :mod:`bayes_sfc.reports.features`       ``features.json``, ``features.md``
``generators``      :mod:`bayes_sfc.reports.generators`     ``generators.json``, ``generators.md``
``sbc``             :mod:`bayes_sfc.reports.sbc`            ``sbc.json``, ``sbc.md``, ``sbc_ranks.png``
``conversion``      :mod:`bayes_sfc.reports.conversion`     ``conversion.json``, ``conversion.md``, figure
``visual``          :mod:`bayes_sfc.reports.visual`         ``visual.json``, ``visual.md``
``evaluation``      :mod:`bayes_sfc.reports.evaluation`     ``metrics.json``, ``evaluation.md``, ``eval_*.png``
``audition``        :mod:`bayes_sfc.reports.audition`       ``audition.json``, ``audition.md``, screenshots
``voice-quality``   :mod:`bayes_sfc.reports.voice_quality`  ``voice_quality.json``, ``voice_quality.md``
``voice-model``     :mod:`bayes_sfc.reports.voice_model`    ``voice_model.json``, ``voice_model.md``
==================  ====================================  ===========================================
"""

from __future__ import annotations

import importlib
from typing import Callable

from .base import Report, ReportContext

__all__ = ["REPORTS", "Report", "ReportContext", "builder", "files", "sections"]

#: report name (the CLI's word) -> its module under bayes_sfc.reports
REPORTS = {"features": "features", "generators": "generators", "sbc": "sbc", "conversion": "conversion",
           "visual": "visual", "evaluation": "evaluation", "audition": "audition", "voice-quality": "voice_quality",
           "voice-model": "voice_model"}


def _module(name: str):
    # imported by name, when the report runs: every report module pulls in numpy
    # (and more), which ``bayes-sfc --help`` must not import
    return importlib.import_module(f"{__name__}.{REPORTS[name]}")


def builder(name: str) -> Callable[[ReportContext], Report]:
    """The ``build`` function of report ``name`` (a key of :data:`REPORTS`)."""
    return _module(name).build


def files(name: str) -> tuple[str, str]:
    """The (metrics, markdown) file names of report ``name``."""
    return _module(name).FILES


def sections(name: str) -> tuple[str, ...]:
    """The sections report ``name`` can build alone (``report NAME --only A,B``); () if it has none."""
    return tuple(getattr(_module(name), "SECTIONS", ()))
