"""Typed exceptions of bayes_sfc.

Every problem with a user's input is raised as a :class:`InputError` (or one of
its subclasses) that names the offending file and the problem in one line.  The
CLI turns these into ``bayes-sfc: error: <file>: <problem>`` and exit code 2.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "BayesSfcError",
    "FallbackWarning",
    "InputError",
    "AudioError",
    "AlignmentError",
    "InventoryError",
    "LabelFileError",
    "ManifestError",
    "UnvoicedError",
    "FeatureSetError",
    "UnknownStyleError",
    "OutputError",
]


class BayesSfcError(Exception):
    """Base class of every error raised on purpose by bayes_sfc."""


class InputError(BayesSfcError):
    """A user-supplied file (or value) is missing, unreadable or inconsistent.

    Parameters
    ----------
    path : str or Path or None
        The file the problem is about (``None`` when it is not about a file).
    problem : str
        One line describing the problem, without the file name.
    """

    def __init__(self, path: str | Path | None, problem: str):
        self.path = None if path is None else Path(path)
        self.problem = " ".join(str(problem).split())
        super().__init__(self.message)

    @property
    def message(self) -> str:
        if self.path is None:
            return self.problem
        return f"{self.path}: {self.problem}"

    def __reduce__(self):  # keep the two-argument signature picklable by multiprocessing
        return (type(self), (self.path, self.problem))


class AudioError(InputError):
    """Audio that is missing, corrupt, empty or unusable."""


class UnvoicedError(AudioError):
    """A take (or every take of a corpus) with no voiced frame: its f0 cannot be measured."""


class AlignmentError(InputError):
    """A TextGrid or label file that does not fit its audio or lacks a needed tier."""


class InventoryError(InputError):
    """A phone label outside the phone inventory, or a syllable without a vowel."""


class LabelFileError(InputError):
    """A label file (EmoDB xlabel, manifest entry) that cannot be parsed."""


class ManifestError(InputError):
    """A corpus manifest that is malformed or names files that do not exist."""


class FeatureSetError(InputError):
    """A saved feature set that is corrupt, foreign or of another schema version."""


class UnknownStyleError(InputError):
    """A style (attitude) name that the corpus or model does not know."""


class OutputError(InputError):
    """An output that cannot be written (existing folder without --force, disk full, permissions)."""


class FallbackWarning(UserWarning):
    """bayes_sfc used a fall-back instead of what was asked (a warning, not an error).

    Every fall-back is also recorded in the output it affects (a conversion's
    ``manifest.json`` ``"fallbacks"``, an evaluation's counts), so it is seen even
    when warnings are not; tests assert it with ``pytest.warns(FallbackWarning)``.
    """
