"""Static audition pages of conversions (``bayes-sfc audition``): see :mod:`bayes_sfc.audition.page`."""

from .page import AuditionResult, build_audition, read_conversion, score_abx

__all__ = ["build_audition", "read_conversion", "score_abx", "AuditionResult"]
