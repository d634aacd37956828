"""Expressive variants: one joint posterior draw each (SPEC §2 "Variants").

**Take model** (models fitted with ``inputs="neutral"``, the default).  A
variant's acoustic contours (melody, rhythm, energy) are one draw of a whole new
take from the take model given the neutral input
(:func:`bayes_sfc.models.take_posterior.predict_take` with ``kind="take"``): one
posterior draw of the parameters, take-level effects (f0 offset, f0 range gain —
the model's GV —, tempo, energy offset) and a residual path correlated across the
three f0 points and along the syllables.  The variants of one call are repeated
takes of one line (``one_line=True``, default): they share one draw of the new
sentence's sentence × style effect (and, for a new speaker, of that speaker's
deviations and sds) from the line's key ``variant_key(seed, 0, style)``, as an
actor's repeated takes of a sentence share what is particular to it; each variant
alone is still a draw of the marginal predictive.  ``one_line=False`` gives each
variant its own, like takes of different lines.  Nothing is added after the fact:
no process draws and no GV equalisation of the acoustic groups.  The key of
variant ``i`` depends on the style too, so that variant 1 of two styles does not
share its tempo draw.

**Ramps-only generators** (``inputs="ramps"``, the article's mode and the
previous model, kept for comparison) work as follows; visual groups always do.

Variant ``i`` of a call with seed ``s`` uses its own key
``fold_in(PRNGKey(s), i)``, so it is reproducible on its own (asking for 3 or
10 variants gives the same first 3).  That key is split once into the named
subkeys of :data:`VARIANT_STREAMS` (:func:`variant_subkeys`):

- ``draw``: the posterior draw of the generator weights (an index);
- ``predict``: the generators' prediction of that draw (a new actor's offset);
- ``gv``: the posterior-predictive GV target variances;
- ``process``: the process draws (its own key: the other draws do not depend on ``process``);
- ``take_draw``, ``take``: the take model's posterior draw and its whole-take draw;
- ``praat``: the seed of Praat's overlap-add when the variant is rendered (:func:`~bayes_sfc.seeds.praat_key_seed`);
- ``blinks``: the numpy stream of the variant's blink onsets.

From them it draws

1. one posterior draw of the generator weights (an index into the stored
   draws; for a new actor also the actor-level offset around the style level),
   whose noise-free contour is smooth by construction (no per-syllable jitter);
2. one posterior-predictive draw of the GV target variance of every feature
   (:func:`bayes_sfc.models.gv.sample_target_variance`), to which each feature
   group's contour is rescaled around its utterance mean (GV equalisation,
   :func:`bayes_sfc.models.gv.gv_equalise_channels`: one factor per channel, so
   the three points of a nucleus keep their shape; factor capped at 3).

Between (1) and (2) come the *process draws* of the acoustic groups (melody,
rhythm, energy; ``process=True``, the default): how one take of a line differs
from another.  Their sd is the take-to-take sd measured on the training set's
repeated takes (:mod:`bayes_sfc.models.process`), capped by the model's noise sd
``sigma`` of that style and output (of the same posterior draw); without
repeated takes in the training data, ``sigma`` itself.  The draw is split into

- a whole-take offset shared by every syllable (share ``offset_share`` of the
  variance), and
- an independent deviation per syllable (the rest), shared by the three f0
  points of a nucleus so that each nucleus keeps its stylised shape.

Why this form: in EmoDB, the differences between repeated takes of one
(speaker, sentence, emotion) are a whole-take offset plus syllable deviations
with no lag-1 autocorrelation (f0: offset 3.6 st and syllable sd 2.9 st RMS in
the 7 repeated pairs; C: 0.26 and 0.22; energy: 2.0 and 3.9 dB), so neither
a smooth curve nor per-point noise describes them; ``offset_share`` 0.5 is in
the middle of those proportions.  Without process draws, variants differ only
by the posterior uncertainty of the mean contour, much less than real
repetitions do (``bayes-sfc report evaluation``: diversity ratio).  Visual
groups get no process draw (their variants are posterior draws + GV).

**Control** (take model only; ``intensity``, ``blend``; ``convert --intensity
--blend``).  ``intensity`` X in [0, 1.5] scales the style's departure from the
neutral take at the style level of the posterior: the take model's output layer
θ of the style (and the sentence × style and new-actor deviations) is multiplied
by X, while the take-level effects and the residual path keep their sds, so X = 0
is the neutral contour plus take-to-take noise and X = 1 the style
(:func:`bayes_sfc.models.take_posterior.predict_take`).  ``blend`` (weights
normalised to sum to 1, :mod:`bayes_sfc.synthesis.control`) replaces θ by the
weighted mean of the styles' θ *within one posterior draw*, and the take-level
sds by the weighted mean of their sds.  A blend's variant keys fold in the
blend's canonical text (``doubtful:0.6,ironic:0.4``) instead of a style name;
intensity does not change the keys, so the variants of one seed at X = 0, 0.5, 1
share their posterior draw and random numbers and differ only by X.  Visual
groups (ramps-only generators): a blend weights the styles' contours of the same
draw (the output is affine in the output layer, so this is the blended layer's
output), GV targets likewise; intensity multiplies the differential contour
after GV.  Models without a take model reject both controls.
"""

from __future__ import annotations

import zlib
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from ..errors import InputError
from ..jaxconfig import configure
from ..models.baseline import baseline_predict
from ..models.data import VISUAL_GROUPS
from ..models.gv import group_index as gv_group_index, gv_equalise_channels, sample_target_variance
from ..models.meta import ModelMeta
from ..models.posterior import predict_mean_std
from ..models.take_data import GROUP_SLICES, from_model_scale
from ..models.take_posterior import predict_take
from ..seeds import subkeys
from .control import check_intensity, mix_label, normalise_blend

__all__ = ["Variant", "variant_key", "variant_subkeys", "VARIANT_STREAMS", "sample_variants", "process_draw",
           "OFFSET_SHARE"]

#: share of the process variance given to the whole-take offset (see the module docstring)
OFFSET_SHARE = 0.5
#: the named subkeys of one variant's key, in split order (module docstring): one stream per consumer
VARIANT_STREAMS = ("draw", "predict", "gv", "process", "take_draw", "take", "praat", "blinks")


class Variant(NamedTuple):
    index: int                 # 1-based
    draw: int                  # posterior draw of the generator weights
    contours: dict             # group -> (n, dim) raw values after GV ((n + 2, dim) for visual groups)
    before_gv: dict            # group -> (n, dim) raw values before GV
    gv_target: dict            # group -> (dim,) target variances (NaN: not equalised)


def style_code(style: str) -> int:
    """A stable 31-bit code of a style name (folded into the variant keys)."""
    return zlib.crc32(style.encode("utf-8")) & 0x7FFFFFFF


def variant_key(seed: int, index: int, style: str | None = None):
    """The PRNG key of variant ``index`` (1-based) for ``seed`` (and ``style``, for take-model variants)."""
    configure()
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    key = jax.random.PRNGKey(seed)
    if style is not None:
        key = jax.random.fold_in(key, style_code(style))
    return jax.random.fold_in(key, index)


def variant_subkeys(seed: int, index: int, style: str | None = None) -> dict:
    """The named subkeys (:data:`VARIANT_STREAMS`) of variant ``index``'s key :func:`variant_key`.

    They depend on ``(seed, index, style)`` only, not on how many variants are drawn.

    Examples
    --------
    >>> k = variant_subkeys(0, 2)
    >>> list(k) == list(VARIANT_STREAMS)
    True
    """
    return subkeys(variant_key(seed, index, style), VARIANT_STREAMS)


def process_draw(sd: np.ndarray, n_syllables: int, *, key, offset_share: float = OFFSET_SHARE,
                 points: int = 1) -> np.ndarray:
    """One draw (n, D) of a take's residual: a whole-take offset plus one deviation per syllable.

    ``sd`` (D,) is the noise sd of each output; with ``points`` > 1 the outputs
    are ``D // points`` channels of ``points`` stylisation points each, and the
    points of one syllable and channel share their draws.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    sd = np.asarray(sd, float)
    ch = sd.size // points
    k_off, k_syl = jax.random.split(key)
    off = np.asarray(jax.random.normal(k_off, (1, ch)))
    syl = np.asarray(jax.random.normal(k_syl, (n_syllables, ch)))
    z = np.sqrt(offset_share) * off + np.sqrt(1.0 - offset_share) * syl        # (n, channels), unit variance
    return np.repeat(z, points, axis=1) * sd[None, :]


def sample_variants(model, n_syllables: int, *, style: str | None, actor: str | None = None, n_variants: int = 5,
                    seed: int = 0, gv: bool = True, first: int = 1, process: bool = True,
                    offset_share: float = OFFSET_SHARE, neutral=None, intensity: float = 1.0,
                    blend=None, one_line: bool = True, neutral_voice=None) -> list[Variant]:
    # over 60 lines: a 50-line docstring (every option); the body is the call's plan and one step per variant
    """Draw ``n_variants`` variants (indices ``first`` …) of a sentence of ``n_syllables`` syllables.

    Parameters
    ----------
    model : FittedModel
    style : str or None
        Target style (None when ``blend`` is given).
    actor : str, optional
        A training actor, or None for a new speaker (the style-level posterior).
    gv : bool
        Apply GV equalisation (needs ``model.gv``).
    process : bool
        Add the process draws of the acoustic groups (see the module docstring).
    offset_share : float
        Share of the process variance in the whole-take offset.
    neutral : TakeInput, optional
        The neutral take being converted (:func:`bayes_sfc.models.take_data.take_input`).
        With a take model, the acoustic groups are drawn from it (module docstring);
        ``gv``, ``process`` and ``offset_share`` then apply to visual groups only.
    intensity : float
        0 … 1.5: scales the style's departure from neutral (module docstring
        "Control"); needs a take model (``neutral`` given) unless it is 1.
    blend : mapping of str to float, optional
        Style -> weight (normalised): a blend of styles at the style level of
        the posterior (module docstring "Control"); needs a take model.
    one_line : bool
        Take model: the variants are repeated takes of *one* line by one speaker
        (default): they share the line's sentence × style effect and, for a new
        speaker, that speaker's deviations, drawn from the line's key
        ``variant_key(seed, 0, style)``, and differ by their posterior draw, take
        effects and residual path.  ``False``: each variant draws its own, as if
        each were a different line like this one (module docstring).
    neutral_voice : TakeInput, optional
        The neutral take's voice quality (:func:`bayes_sfc.models.take_data.voice_values`
        and the hidden inputs of ``neutral``).  With a voice-quality take model
        (``model.take_voice``) each variant also gets a ``"voice"`` contour (n, 8):
        alpha ratio (dB), HNR (dB), formant mean (st re 1 kHz), drawn in the same way
        from that model with the variant's keys (:data:`VOICE_STREAM` folded in).

    Returns
    -------
    list of Variant

    Raises
    ------
    UnknownStyleError
        A style (or blend style) the model does not know.
    InputError
        Intensity out of range, bad blend weights, or a control without a take model.
    """
    post = model.generators
    mix, label, style, blend, intensity, take = _resolve_controls(model, style, blend, intensity, neutral)
    # every variant's keys and draw indices in one compiled program (the same bits as variant_key & co.)
    plan = _variant_plan(seed, label if take is not None else None, np.arange(first, first + n_variants),
                         n_gen=post.num_draws, n_take=take.num_draws if take is not None else 1)
    call = dict(n_syllables=n_syllables, actor=actor, mix=mix, style=style, blend=blend, intensity=intensity,
                take=take, neutral=neutral, neutral_voice=neutral_voice, gv=gv, process=process,
                offset_share=offset_share, line_key=plan["k_line"] if one_line else None)
    return [_one_variant(model, i, {name: plan[name][j] for name in _PLAN_ROWS}, **call)
            for j, i in enumerate(range(first, first + n_variants))]


#: the per-variant entries of :func:`_variant_plan` (``k_line`` is the line's, shared)
_PLAN_ROWS = ("d", "k_pred", "k_gv", "k_proc", "k_take", "d_take")


def _one_variant(model, index: int, keys: dict, *, n_syllables: int, actor, mix: dict, style, blend,
                 intensity: float, take, neutral, neutral_voice, gv: bool, process: bool, offset_share: float,
                 line_key) -> Variant:
    """Variant ``index`` of :func:`sample_variants` (options resolved), from its entries ``keys`` of the plan.

    In order: the ramps-only generators' draw (when some group needs them), the take model's contours
    (and the voice-quality take model's), then the groups the generators give.
    """
    post = model.generators
    visual = any(g.name in VISUAL_GROUPS for g in post.groups)
    positions = np.arange(-1, n_syllables + 1) if visual else np.arange(n_syllables)
    real = slice(1, n_syllables + 1) if visual else slice(0, n_syllables)
    # with a take model the ramps-only generators are still asked for the visual groups, if any
    need_gen = take is None or any(g.name not in TAKE_GROUPS for g in post.groups)
    voice = getattr(model, "take_voice", None) if (take is not None and neutral_voice is not None) else None
    d = int(keys["d"])
    mu = sig = target = None
    if need_gen:
        mu, sig, target = _generator_draw(model, n_syllables, actor, mix, draw=d, positions=positions,
                                          k_pred=keys["k_pred"], k_gv=keys["k_gv"], gv=gv)
    contours, before, tv = {}, {}, {}
    if take is not None:
        d = int(keys["d_take"])
        contours, before, tv = _take_contours(take, neutral, actor=actor, style=style, key=keys["k_take"], draw=d,
                                              intensity=intensity, blend=blend, line_key=line_key)
        if voice is not None:
            _voice_contours(voice, neutral_voice, contours, before, tv, actor=actor, style=style,
                            key=keys["k_take"], draw=d, intensity=intensity, blend=blend, line_key=line_key)
    for g, spec in enumerate(post.groups):
        if take is not None and spec.name in TAKE_GROUPS:
            continue
        before[spec.name], contours[spec.name], tv[spec.name] = _generator_group(
            model, g, spec, mu, sig, target, real=real, n_syllables=n_syllables, process=process,
            offset_share=offset_share, k_proc=keys["k_proc"], intensity=intensity)
    return Variant(index=index, draw=d, contours=contours, before_gv=before, gv_target=tv)


def _resolve_controls(model, style, blend, intensity, neutral):
    """Check the style and the controls of :func:`sample_variants`.

    Returns ``(mix, label, style, blend, intensity, take)``: the normalised style weights,
    the label folded into the take model's keys, the style and blend as used (a one-style
    blend becomes that style), the checked intensity, and the take model (``None`` without
    one or without the neutral take).

    Raises
    ------
    UnknownStyleError
        A style (or blend style) the model does not know.
    InputError
        Intensity out of range, bad blend weights, or a control without a take model.
    """
    post = model.generators
    intensity = check_intensity(intensity)
    mix = {style: 1.0} if blend is None else normalise_blend(blend)
    for st in mix:
        post.check_style(st)
    label = mix_label(style, blend)
    if len(mix) == 1:
        style, blend = next(iter(mix)), None
    take = getattr(model, "take", None) if neutral is not None else None
    if take is not None:
        for st in mix:
            take.check_style(st)
    elif intensity != 1.0 or blend is not None:
        raise InputError(None, "--intensity and --blend need a take model (fitted with --inputs neutral, "
                               "the default) and the neutral take")
    return mix, label, style, blend, intensity, take


def _generator_draw(model, n_syllables: int, actor, mix: dict, *, draw: int, positions, k_pred, k_gv, gv: bool):
    """One posterior draw of the ramps-only generators: ``(mu, sig, target)``.

    ``mu`` (rows, G, D) the noise-free contours at ``positions``, ``sig`` (G, D) the noise
    sd, ``target`` (G, D) one draw of the GV target variances (``None`` without GV).  A
    blend weights the styles' outputs of the same draw and key: their output is affine in
    the style's output layer, so this is the blended layer's output.
    """
    post = model.generators
    mu = sig = 0.0
    for st, w in mix.items():
        m_, s_ = predict_mean_std(post, n_syllables, actor, st, key=k_pred, draw_indices=[draw],
                                  positions=positions)
        mu, sig = mu + w * m_[0], sig + w * np.asarray(s_[0])     # (rows, G, D), (G, D)
    target = None
    if gv and model.gv is not None:
        target = 0.0
        for st, w in mix.items():
            gi = gv_group_index(model.gv, actor, st) if actor is not None else None
            target = target + w * np.asarray(sample_target_variance(
                model.gv, style_index=post.check_style(st), group_index=gi, key=k_gv))
    return mu, sig, target


def _process_sd(model, name: str, dim: int, sd: np.ndarray) -> np.ndarray:
    """The process-draw sd of group ``name``: the noise sd ``sd`` capped by the measured take-to-take sd."""
    rep = ModelMeta.of(model).process_sd
    if rep.get(name) is not None:
        r = np.array([np.nan if x is None else x for x in rep[name]], float)[:dim]
        sd = np.where(np.isfinite(r), np.minimum(sd, r), sd)
    return sd


def _generator_group(model, g: int, spec, mu, sig, target, *, real: slice, n_syllables: int, process: bool,
                     offset_share: float, k_proc, intensity: float):
    """``(before GV, contour, GV target)`` of group ``g`` of one ramps-only generator draw.

    Acoustic groups: the ``n`` real syllables, plus a process draw (``process``); visual
    groups: with the two virtual syllables, scaled by ``intensity`` after GV.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    c = mu[:, g, :spec.dim] if spec.name in VISUAL_GROUPS else mu[real, g, :spec.dim]
    if process and spec.name not in VISUAL_GROUPS:
        sd = _process_sd(model, spec.name, spec.dim, sig[g, :spec.dim])
        c = c + process_draw(sd, n_syllables, key=jax.random.fold_in(k_proc, g),
                             offset_share=offset_share, points=3 if spec.name == "melody" else 1)
    before = c.copy()
    if target is not None:
        t = target[g, :spec.dim]
        # melody and visual groups: 3 stylisation points per channel share one GV factor
        pts = 3 if (spec.name == "melody" or spec.name in VISUAL_GROUPS) else 1
        contour = gv_equalise_channels(c, t, points=pts)
    else:
        contour = c
        t = np.full(spec.dim, np.nan)
    if spec.name in VISUAL_GROUPS and intensity != 1.0:
        # visual contours are departures from the neutral motion already: scaled after GV
        # (which would otherwise restore their variance)
        contour = intensity * contour
    return before, contour, t


#: acoustic groups the take model draws
TAKE_GROUPS = ("melody", "rhythm", "energy")


def _variant_plan(seed: int, label: str | None, indices: np.ndarray, *, n_gen: int, n_take: int) -> dict:
    """Keys and posterior draws of variants ``indices``, as :func:`variant_key` and the splits below give them.

    Per variant ``i``, ``k = variant_subkeys(seed, i, label)`` (one split of ``variant_key(seed, i, label)``
    into :data:`VARIANT_STREAMS`): ``d = randint(k["draw"], 0, n_gen)``, ``k_pred = k["predict"]``,
    ``k_gv = k["gv"]``, ``k_proc = k["process"]`` and, for the take model, ``k_take = k["take"]`` and
    ``d_take = randint(k["take_draw"], 0, n_take)``; and the line's key ``k_line = variant_key(seed, 0, label)``
(shared by all variants of the line).  One compiled program for all of them (cached
    persistently): a fresh process traces and looks up one program instead of a dozen.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    base = jax.random.PRNGKey(seed)
    return {k: np.asarray(v) for k, v in
            _plan_fn(None if label is None else style_code(label), int(n_gen), int(n_take))(
                base, np.asarray(indices, np.uint32)).items()}


@lru_cache(maxsize=16)
def _plan_fn(code: int | None, n_gen: int, n_take: int):
    configure()
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    def root(base):
        return base if code is None else jax.random.fold_in(base, code)

    def one(base, i):
        # = variant_subkeys(seed, i, label), traced
        k = subkeys(jax.random.fold_in(root(base), i), VARIANT_STREAMS)
        return {"k_pred": k["predict"], "k_gv": k["gv"], "d": jax.random.randint(k["draw"], (), 0, n_gen),
                "k_proc": k["process"], "k_take": k["take"],
                "d_take": jax.random.randint(k["take_draw"], (), 0, n_take)}

    def f(base, idx):
        # the line's key: variant_key(seed, 0, label) (variants are numbered from 1, so index 0 is the line's)
        return dict(jax.vmap(one, in_axes=(None, 0))(base, idx), k_line=jax.random.fold_in(root(base), 0))

    return jax.jit(f)


def _take_contours(take, neutral, *, actor, style, key, draw: int, intensity: float = 1.0, blend=None,
                   line_key=None):
    """Acoustic contours of one take-model variant (posterior draw ``draw``): (contours, before_gv, gv_target)."""
    y = from_model_scale(predict_take(take, neutral, actor=actor, style=None if blend else style, key=key,
                                      kind="take", draw_indices=[draw], intensity=intensity, blend=blend,
                                      line_key=line_key)[0])
    contours = {g: y[:, sl] for g, sl in GROUP_SLICES.items()}
    before = {g: v.copy() for g, v in contours.items()}
    tv = {g: np.full(v.shape[1], np.nan) for g, v in contours.items()}
    return contours, before, tv


#: folded into a variant's take-model keys for its voice-quality contours (the acoustic ones keep their keys)
VOICE_STREAM = 0x70C3


def _voice_contours(voice, neutral_voice, contours: dict, before: dict, tv: dict, *, actor, style, key, draw: int,
                    intensity: float, blend, line_key) -> None:
    """Add the ``"voice"`` contour (n, 8) of one variant from the voice-quality take model (in place)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    fold = (lambda k: None if k is None else jax.random.fold_in(k, VOICE_STREAM))   # noqa: E731
    y = predict_take(voice, neutral_voice, actor=actor, style=None if blend else style, key=fold(key),
                     kind="take", draw_indices=[draw % voice.num_draws], intensity=intensity, blend=blend,
                     line_key=fold(line_key))[0]
    contours["voice"] = y
    before["voice"] = y.copy()
    tv["voice"] = np.full(y.shape[1], np.nan)


def baseline_variant(model, n_syllables: int, *, style: str, actor: str, gv: bool = True) -> Variant:
    """The deterministic baseline's single contour (the article's method), as a :class:`Variant`.

    Acoustic groups only (the baseline was fitted on the model's groups; visual groups, if any,
    are left out so that conversion passes the motion through unchanged).
    """
    if model.baseline is None:
        raise InputError(None, "this model has no deterministic baseline (fit it with the baseline)")
    y = baseline_predict(model.baseline, n_syllables, actor, style, gv=gv)           # (n, G, D)
    contours = {}
    for g, spec in enumerate(model.generators.groups):
        if spec.name in VISUAL_GROUPS:
            continue
        contours[spec.name] = y[:, g, :spec.dim]
    return Variant(index=1, draw=-1, contours=contours, before_gv=contours,
                   gv_target={k: np.full(v.shape[1], np.nan) for k, v in contours.items()})
