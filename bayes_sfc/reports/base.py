"""The one interface of every report: ``build(ctx: ReportContext) -> Report``.

Standard library only, so that the CLI can import it without numpy.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

__all__ = ["Report", "ReportContext"]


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
    """

    out: Path
    seed: int = 0
    fast: bool = False
    progress: bool = False
    shared_data: Path | None = None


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
