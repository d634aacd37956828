"""Intensity and blend controls of a conversion (``convert --intensity X --blend A:w,B:w``).

What they mean for the posterior is documented with the take model
(:func:`bayes_sfc.models.take_posterior.predict_take`): ``intensity`` scales the
style's departure from neutral (its output layer θ), ``blend`` replaces one
style's θ by a convex combination of several styles' θ within each posterior
draw.  This module only parses and checks the user's values.

Blend weights are **normalised** to sum to 1 (``doubtful:3,ironic:1`` is the
same blend as ``doubtful:0.75,ironic:0.25``); they must be >= 0 and not all 0,
and a style may appear once.  A blend of one style is that style.

Examples
--------
>>> parse_blend("doubtful:3,ironic:1")
{'doubtful': 0.75, 'ironic': 0.25}
>>> blend_label({"doubtful": 0.6, "ironic": 0.4})
'doubtful:0.6,ironic:0.4'
>>> mix_label(None, {"ironic": 2.0})
'ironic'
>>> check_intensity("1.5")
1.5
"""

from __future__ import annotations

import math

from ..errors import InputError

__all__ = ["INTENSITY_MAX", "parse_blend", "normalise_blend", "blend_label", "check_intensity", "mix_label"]

#: the largest intensity accepted (same as :data:`bayes_sfc.models.take_posterior.INTENSITY_MAX`)
INTENSITY_MAX = 1.5


def check_intensity(x) -> float:
    """``x`` as a float in [0, :data:`INTENSITY_MAX`], else :class:`InputError` (one line)."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise InputError(None, f"--intensity must be a number in [0, {INTENSITY_MAX}], got {x!r}") from None
    if not (math.isfinite(v) and 0.0 <= v <= INTENSITY_MAX):
        raise InputError(None, f"--intensity must be in [0, {INTENSITY_MAX}] (0 = neutral, 1 = the style), got {x}")
    return v


def normalise_blend(blend) -> dict:
    """Style -> weight normalised to sum to 1 (checks the weights; order kept).

    Raises
    ------
    InputError
        Negative, non-finite or all-zero weights, or an empty blend.
    """
    items = dict(blend)
    if not items:
        raise InputError(None, "--blend needs at least one STYLE:WEIGHT")
    for k, w in items.items():
        if not isinstance(w, (int, float)) or not math.isfinite(w) or w < 0:
            raise InputError(None, f"--blend weight of {k!r} must be a number >= 0, got {w!r}")
    total = float(sum(items.values()))
    if total <= 0:
        raise InputError(None, "--blend weights are all 0")
    return {k: float(w) / total for k, w in items.items()}


def parse_blend(text: str) -> dict:
    """``"doubtful:0.6,ironic:0.4"`` -> ``{"doubtful": 0.6, "ironic": 0.4}`` (normalised).

    Raises
    ------
    InputError
        A malformed item, a weight that is not a number >= 0, or a style given twice.
    """
    out: dict = {}
    for item in str(text).split(","):
        item = item.strip()
        name, sep, w = item.rpartition(":")
        name = name.strip()
        if not sep or not name:
            raise InputError(None, f"--blend item {item!r} is not STYLE:WEIGHT (e.g. doubtful:0.6,ironic:0.4)")
        try:
            x = float(w)
        except ValueError:
            raise InputError(None, f"--blend weight of {name!r} is not a number: {w!r}") from None
        if name in out:
            raise InputError(None, f"--blend names {name!r} twice")
        out[name] = x
    return normalise_blend(out)


def blend_label(blend) -> str:
    """Canonical text of a (normalised) blend: ``"doubtful:0.6,ironic:0.4"`` (weights to 4 digits)."""
    return ",".join(f"{k}:{w:.4g}" for k, w in normalise_blend(blend).items())


def mix_label(style: str | None, blend) -> str:
    """The style name, or the blend's canonical text (a blend of one style is that style)."""
    if blend is None:
        return str(style)
    b = normalise_blend(blend)
    if len(b) == 1:
        return next(iter(b))
    return blend_label(b)
