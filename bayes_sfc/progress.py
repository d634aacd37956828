"""One place for progress bars: tqdm, shown only on a terminal unless forced.

``BAYES_SFC_PROGRESS=1`` forces bars (e.g. in a notebook log), ``0`` hides them.
"""

from __future__ import annotations

import os

from tqdm.auto import tqdm


def bar(iterable=None, *, desc: str, total: int | None = None, unit: str = "it", enabled: bool = True):
    """A tqdm bar (a no-op wrapper when ``enabled`` is false or output is not a terminal)."""
    env = os.environ.get("BAYES_SFC_PROGRESS")
    disable = (not enabled) if env is None else (env == "0")
    if env is None and enabled:
        disable = None  # tqdm: disable on non-TTY
    return tqdm(iterable, desc=desc, total=total, unit=unit, disable=disable, dynamic_ncols=True)
