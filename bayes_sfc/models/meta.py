"""A typed reader over a fitted model's metadata (``FittedModel.meta``, saved in ``model.json``).

The metadata stays the plain dict that :func:`bayes_sfc.inference.fit.fit_model` writes and
:mod:`bayes_sfc.models.store` saves (its bytes are unchanged); :class:`ModelMeta` reads it by
attribute, with the fall-backs of models saved before a key existed in one place.

Schema (keys of the dict)::

    features           {path, corpus, content_sha256, n_utterances}: the feature set fitted
    ramps              the ramps' settings (:mod:`bayes_sfc.features.ramps`)
    registers_hz       actor -> f0 register
    neutral_style      str
    phone_means_s      normalised phone label -> mean duration (s)
    acoustic_settings  :meth:`AcousticSettings.as_dict` of the feature extraction
    seed               the fit's seed
    jax_settings       JAX versions and flags
    training           {utterances, sentences}: what the model saw (held-out scoring)
    process            {sd: {group: [sd per output]} or None, n_pairs, n_values}
    inputs             "neutral" (take model too) or "ramps"
    gv, baseline       settings and diagnostics of the GV posterior and the baseline (optional)
    visual             the feature set's ``meta["visual"]`` (optional: visual models only)
    blinks             settings and diagnostics of the blink posterior (optional)
    take               {fitted, ...}: the take model's record (optional)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

from ..features.acoustic import AcousticSettings

__all__ = ["ModelMeta"]


@dataclass(frozen=True)
class ModelMeta:
    """Read-only view of a model's ``meta`` dict (see the module docstring for the schema)."""

    raw: Mapping

    @classmethod
    def of(cls, model) -> "ModelMeta":
        return cls(model.meta)

    @property
    def acoustic_settings(self) -> AcousticSettings:
        """The feature extraction's settings (defaults for keys an older model lacks)."""
        return AcousticSettings.from_dict(self.raw.get("acoustic_settings"))

    @property
    def phone_means_s(self) -> dict:
        return self.raw.get("phone_means_s", {}) or {}

    @property
    def features(self) -> dict | None:
        return self.raw.get("features")

    @property
    def neutral_style(self) -> str | None:
        return self.raw.get("neutral_style")

    @property
    def visual(self) -> dict | None:
        """The visual features' metadata (channel map, groups, ranges, NMF), None for acoustic-only models."""
        return self.raw.get("visual")

    @property
    def process_sd(self) -> dict:
        """Group -> take-to-take sd per output ({} when the corpus had too few repeated takes)."""
        return (self.raw.get("process") or {}).get("sd") or {}

    @property
    def take_fitted(self) -> bool:
        return bool((self.raw.get("take") or {}).get("fitted", False))
