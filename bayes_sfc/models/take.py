"""The take model: one generative model of an expressive take, given the neutral take it converts.

For every expressive take (style ``s``, actor ``a``, sentence ``j``) and output
``d`` (three f0 points, ``log(1 + C)``, energy; :mod:`bayes_sfc.models.take_data`),
with ``x`` the neutral take's value at the corresponding syllable, ``x̄`` its
utterance mean (per feature group) and ``xc = x − x̄`` (0 where the neutral value
is unvoiced)::

    y[n, d] = x̄_d + xc[n, d]
              + c[s, d] + δc[a, s, d]                       style offset, actor deviation
              + (γ[s, d] + δγ[a, s, d]) · xc[n, d]            style gain on the neutral's own contour
              + h_g(P[n]) · V[s, :, d]                        shape from position (hidden layer)
              + λ[s, d] · (r[n] − ½)                          style slope over relative position
              + β[j, s, d]                                    sentence × style effect
              + b[take, g] + ρ[take] · xc[n, d]  (f0 only)    take effects: offset / tempo, f0 range
              + e[n, d]                                       residual

- ``h_g`` is a hidden layer of ``H`` logistic units of the inputs ``P``
  (:func:`bayes_sfc.models.take_data.hidden_inputs`: the three ramps, the three
  position features and the neutral syllable's own f0, C and energy), one per
  feature group (melody, rhythm, energy), shared by all styles and actors.
  Hidden-unit symmetry makes pooling separate networks meaningless, so the
  hierarchy pools what refers to the shared units: the output layer.
- ``r[n] = (n + ½) / N`` is the syllable's relative position (the third ramp),
  so ``λ`` is the style's own linear slope over the utterance (its declination
  beyond the neutral's, which ``γ`` scales).  The hidden layer reads the ramps
  too, but its units are shared by every style and ``V[s]`` is pooled hard
  towards ``V0`` (``τ_V`` about 0.24): on EmoDB's leave-sentences-out folds
  the model without ``λ`` fits boredom's mean slope at −2.8 st on its own
  training takes (real −6.2) and sadness's at −2.3 (real −3.4).
  ``λ`` is one more output-layer column, pooled like ``γ``
  (``λ[s] ~ N(λ0, τ_λs)``; ``λ0`` is ``V0``'s last column).  It is off by
  default (``TakeConfig.position_slope``; ``bayes-sfc fit --take-position-slope``):
  on the held-out sentences of the same folds it moved the mean slopes from
  −2.9 to −3.9 st (boredom) and −2.4 to −3.1 (sadness), but the RMSE, CRPS and
  the listener moved within one fit's noise (issue 10 notes), so the reports
  keep the model without it.
- **Hierarchy.**  Style level ``c[s] ~ N(c0, τ_cs)``, ``γ[s] ~ N(γ0, τ_γs)``,
  ``V[s] ~ N(V0, τ_V)`` around a global level; actor deviations
  ``δc ~ N(0, τ_ca)``, ``δγ ~ N(0, τ_γa)`` per (actor, style).  A new speaker
  gets fresh deviations: the style-level prediction with the actor spread.
  Actor deviations are an offset and a gain only; with two actors per style,
  actor-specific contour *shapes* are not identifiable.
- **Variance components.**  Sentence × style ``β ~ N(0, σ_β)`` (a new sentence
  draws a fresh one); per take an f0 offset, a tempo offset (``log(1 + C)``), an
  energy offset, and an f0 range gain ``ρ`` (the take-level range scale: the
  GV of the article, as a distribution inside the model), and an f0 slope over
  relative position ``b (r[n] − ½)`` (``TakeConfig.take_slope``, default on, :data:`TAKE_SLOPE_NOTE`);
  a residual correlated
  across the three f0 points (3 × 3 correlation per style, LKJ prior, :data:`CORR_BY_STYLE_NOTE`) and along the
  syllables (AR(1), one coefficient per feature group); optionally Student-t per
  feature group (``TakeConfig.student``: a per-syllable precision weight, :func:`tail_sites`),
  where the residuals are heavy-tailed (EmoDB's rhythm), and per take
  (``TakeConfig.student_take``: one precision weight for a take's whole residual
  path), where takes differ in how much their contour wanders (EmoDB's melody,
  :data:`STUDENT_TAKE_NOTE`).  The ten take-level sds
  (five residual sds, three offset sds, the range sd, the slope sd; nine without the slope) are per (actor, style),
  pooled on the log scale: ``log σ[a, s] = μ + τ_s η[s] + τ_a ε[a, s]``, the
  residual sds optionally parametrised centred (``TakeConfig.sd_centring``, :func:`sd_levels`).
- **Integrated out.**  Given the hidden layer and the scales, everything in the
  first four lines is linear with a Gaussian prior, and the take effects and the
  residual are Gaussian: the output-layer parameters ``θ_s = (c, γ, V, δc, δγ, β)``
  of each style are integrated out in closed form (the styles are independent
  given the global level), and the take effects too (they sit in each take's
  covariance).  Inference (NUTS or SVI, :mod:`bayes_sfc.inference.take_fit`) runs
  on the hidden layer, the global level, the scales (and the Student-t weights) only; ``θ_s`` is then drawn
  from its exact Gaussian conditional (:func:`conditional_theta`).

Everything is vectorised over styles and takes (padded and masked): one compiled
program, no Python loop over groups.

**Layouts.**  What the model predicts is a :class:`TakeLayout` (``TakeConfig.layout``):
:data:`ACOUSTIC` (the above: melody, rhythm, energy; nine take-level sds) or
:data:`VOICE` (alpha ratio, HNR, formant mean, one group each, the envelope's
mel-cepstral coefficients 1–3, a group of three, its coefficient 4 and the slope
0–500 Hz; each group with its own take offset and AR(1) residual; fourteen sds; no
range gain).  The
hierarchy, inputs and variance components are the same code; the groups are
independent given their own parameters, so the two layouts fitted apart are the
model with all nine groups.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .take_gram import MISSING_PAD, take_gram

__all__ = ["TakeConfig", "TakeCov", "dense_cov", "GROUPS", "take_model", "prior_theta", "simulate_bucket", "style_stats_all", "marginal_ll", "dense_marginal_ll", "conditional_theta", "sd_table", "sd_levels", "scale_prior", "ls_tau_scale", "new_actor_sd", "SD_NAMES",
           "hidden", "n_theta", "n_units", "tau_scales", "theta_prior", "position_column", "tail_sites", "tail_df", "has_tails", "tail_scales", "residual_sd_factor"]

#: feature group -> (first output, number of outputs)
GROUPS = (("melody", 0, 3), ("rhythm", 3, 1), ("energy", 4, 1))
#: the nine take-level sds, per (actor, style)
SD_NAMES = ("resid_f0_20", "resid_f0_50", "resid_f0_80", "resid_log1p_C", "resid_energy",
            "take_f0_offset", "take_tempo", "take_energy_offset", "take_f0_range")
#: prior medians of those sds, in model units (values / output scale)
_SD_PRIOR = np.array([0.4, 0.4, 0.4, 0.6, 0.6, 0.3, 0.3, 0.3, 0.2])


class TakeLayout(NamedTuple):
    """What one take model predicts: its outputs, their feature groups and its take-level sds.

    Each group has its own hidden layer, AR(1) coefficient, take offset (one sd per (actor, style)) and
    residual sds; a group of three outputs has a residual correlated across them (LKJ); ``range_group``
    has a take-level range gain as well, ``slope_group`` a take-level slope.  The sds are ordered: one residual
    sd per output, one take offset sd per group, then the range sd, then the slope sd.  The groups are independent given their own parameters, so
    two layouts fitted apart are one model with both sets of groups.
    """

    outputs: tuple          # output names, in order
    groups: tuple           # (name, first output, number of outputs): 1 or 3
    sd_names: tuple         # the take-level sds (see above)
    sd_prior: tuple         # their prior medians, model units (values / output scale)
    range_group: str | None  # the group with a take-level range gain
    slope_group: str | None = None  # the group with a take-level slope over relative position (``TakeConfig.take_slope``)

    @property
    def n_out(self) -> int:
        return len(self.outputs)

    @property
    def n_sd(self) -> int:
        return len(self.sd_names)

    @property
    def correlated(self) -> bool:
        """Whether a group of three outputs (and so the LKJ site ``L3``) exists."""
        return any(Dg == 3 for _, _, Dg in self.groups)


#: the acoustic take model: melody (three f0 points), rhythm (log(1 + C)), energy
ACOUSTIC = TakeLayout(outputs=("f0_20", "f0_50", "f0_80", "log1p_C", "energy"), groups=GROUPS, sd_names=SD_NAMES,
                      sd_prior=tuple(float(v) for v in _SD_PRIOR), range_group="melody")
#: the voice-quality take model (issue 11; :mod:`bayes_sfc.models.take_data` says how each is measured):
#: spectral tilt (alpha ratio, dB), harmonics-to-noise ratio (dB) and the formants' geometric mean
#: (F1, F2; semitones re 1 kHz), one group each, the envelope's mel-cepstral coefficients 1–3 (dB), one
#: group of three with a correlated residual, its coefficient 4 (dB), a group of its own (a group has one
#: or three outputs; the fourth's residual is independent of the first three's), and the spectral slope
#: 0–500 Hz (dB/kHz), a group of its own
VOICE = TakeLayout(outputs=("alpha_ratio_db", "hnr_db", "formant_st", "env_c1_db", "env_c2_db", "env_c3_db",
                            "env_c4_db", "slope_0_500"),
                   groups=(("alpha_ratio", 0, 1), ("hnr", 1, 1), ("formants", 2, 1), ("envelope", 3, 3),
                           ("envelope_c4", 6, 1), ("low_slope", 7, 1)),
                   sd_names=("resid_alpha_ratio", "resid_hnr", "resid_formants", "resid_env_c1", "resid_env_c2",
                             "resid_env_c3", "resid_env_c4", "resid_slope_0_500", "take_alpha_ratio_offset",
                             "take_hnr_offset", "take_formant_offset", "take_envelope_offset",
                             "take_envelope_c4_offset", "take_slope_offset"),
                   sd_prior=(0.6,) * 8 + (0.3,) * 6, range_group=None)
#: the acoustic take model with a take-level f0 slope (``TakeConfig.take_slope``; :data:`TAKE_SLOPE_NOTE`): one more
#: take-level sd, of melody's slope over relative position (model units per utterance)
ACOUSTIC_SLOPE = ACOUSTIC._replace(sd_names=SD_NAMES + ("take_f0_slope",), sd_prior=ACOUSTIC.sd_prior + (0.3,),
                                   slope_group="melody")
#: ``TakeConfig.layout`` -> layout
LAYOUTS = {"acoustic": ACOUSTIC, "voice": VOICE}


def layout_of(config: "TakeConfig") -> TakeLayout:
    """The :class:`TakeLayout` a configuration names (ValueError for an unknown one)."""
    try:
        lay = LAYOUTS[config.layout]
    except KeyError:
        raise ValueError(f"TakeConfig.layout must be one of {', '.join(LAYOUTS)}, got {config.layout!r}") from None
    return ACOUSTIC_SLOPE if (config.take_slope and lay is ACOUSTIC) else lay


class TakeConfig(NamedTuple):
    hidden: int = 8
    w1_scale: float = 1.0
    inputs: str = "neutral"          # the take model reads the neutral take (the article's mode is "ramps")
    sd_centring: str = "residuals"   # which log-sd levels are centred (:func:`sd_levels`): "residuals" or "none"
    scale_prior: str = "lognormal"   # prior of the hierarchy's sds ``tau_raw``, ``ls_tau_raw`` (:func:`scale_prior`)
    student: tuple = ("rhythm",)     # feature groups whose residual is Student-t (:func:`tail_sites`); () all Gaussian
    student_df: float = 10.0         # its degrees of freedom (fixed; see :data:`STUDENT_DF_NOTE`)
    layout: str = "acoustic"         # what the model predicts (:data:`LAYOUTS`): "acoustic" or "voice"
    take_sd_spread: float = 0.5      # scale of the take-effect sds' spread across styles and actors (:func:`ls_tau_scale`)
    position_slope: bool = False     # a style slope over relative position (λ, one more output-layer column)
    student_take: tuple = ("melody",)  # feature groups whose residual scale varies per take (:func:`tail_sites`); () none
    student_take_df: float = 10.0    # its degrees of freedom (fixed; see :data:`STUDENT_TAKE_NOTE`)
    corr_by_style: bool = True       # the f0 points' residual correlation L3 per style (:data:`CORR_BY_STYLE_NOTE`)
    take_slope: bool = True          # a take-level f0 slope over relative position (:data:`TAKE_SLOPE_NOTE`; acoustic only)


#: the log-sds that ``sd_centring="residuals"`` centres: the five residual sds.  Each (actor, style) cell
#: with a take holds some 20 syllables × its outputs of residuals, so its residual sd is well identified and
#: a non-centred ``μ + τ ε`` ties ``τ`` and ``ε`` into a curved ridge; a take offset or range gain is one
#: value per take, weakly identified, and stays non-centred (the usual funnel otherwise).  The same model
#: either way (same prior, same likelihood); only what the samplers see differs.  The default since
#: stop 18 (with ``scale_prior="lognormal"``): together they are the configuration under which NUTS
#: converged on EmoDB and under which SBC's scale ranks are least piled in the end bins (issue 10 notes);
#: by itself centring did not bring NUTS below the maximum tree depth.
CENTRED_SDS = np.arange(9) < 5


def _centred(config: "TakeConfig", xp):
    lay = layout_of(config)
    if config.sd_centring == "residuals":
        return xp.asarray(np.arange(lay.n_sd) < lay.n_out)
    if config.sd_centring == "none":
        return xp.zeros(lay.n_sd, bool)
    raise ValueError(f"sd_centring must be 'residuals' or 'none', got {config.sd_centring!r}")


#: spread (log scale) of the ``"lognormal"`` scale prior; its median is HalfNormal(1)'s (0.674)
SCALE_LOG_SD = 0.5


#: scale of the spread ``τ`` (across styles and across actors, log scale) of the residual sds: ``τ = 0.5 τ_raw``
RESIDUAL_SD_SPREAD = 0.5


def ls_tau_scale(config: "TakeConfig") -> np.ndarray:
    """(n_sd,) factors from ``ls_tau_raw`` to the spread ``τ`` of each take-level log-sd across styles and actors.

    The residual sds get :data:`RESIDUAL_SD_SPREAD`; the take effects' sds (offsets, range) get
    ``config.take_sd_spread``.  A residual sd is seen in every syllable of a cell's takes and the data
    place it; a take effect's sd is seen once per take (some four per (actor, style) on EmoDB), so its spread
    across cells stays at the prior's, and each cell's sd, drawn from that spread, turns the predictive take
    effect into a wide scale mixture (issue 10 notes: a smaller spread pools the cells' take sds harder).
    """
    if not (np.isfinite(config.take_sd_spread) and config.take_sd_spread > 0):
        raise ValueError(f"TakeConfig.take_sd_spread must be a positive number, got {config.take_sd_spread!r}")
    lay = layout_of(config)
    return np.where(np.arange(lay.n_sd) < lay.n_out, RESIDUAL_SD_SPREAD, float(config.take_sd_spread))


def scale_prior(config: "TakeConfig", shape):
    """Prior of the raw hierarchy sds (``tau_raw``, ``ls_tau_raw``; multiplied by fixed scales in the model).

    ``"halfnormal"``: HalfNormal(1).  In the unconstrained (log) space the samplers see, its density
    falls only like ``exp(u)`` towards ``u → −∞``, and with the output layer integrated out the
    marginal likelihood of a weakly identified sd (actor-level offsets with two actors) is flat or
    convex there: the potential has flat and negative-curvature directions (measured on EmoDB at an SVI
    draw: 14 negative Hessian eigenvalues, 95 % along these sds), and NUTS runs at its maximum tree depth.
    ``"lognormal"`` (the default): LogNormal(log 0.674, 0.5), the same median; curvature ``1 / 0.5² = 4``
    in log space everywhere, which bounds those directions; 90 % of its mass in [0.30, 1.53].
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import numpyro.distributions as dist

    if config.scale_prior == "halfnormal":
        return dist.HalfNormal(1.0).expand(list(shape)).to_event(len(shape))
    if config.scale_prior == "lognormal":
        return dist.LogNormal(float(np.log(0.674)), SCALE_LOG_SD).expand(list(shape)).to_event(len(shape))
    raise ValueError(f"scale_prior must be 'halfnormal' or 'lognormal', got {config.scale_prior!r}")


#: Why ν is fixed at 4 by default.  On EmoDB the rhythm residuals (``log(1 + C)`` about a per-style regression
#: on the neutral take, take-centred, 733 syllables) have an excess kurtosis of 14: a few syllables last 8× or
#: 0.1× their expected duration.  Profile log likelihoods of a t fit: ν = 3: −65.7, ν = 4: −66.6, ν = 6: −74.8,
#: ν = 10: −91.5, Gaussian: −185.6 (the maximum at ν ≈ 3.3).  Sampling ν as well couples it to every latent
#: weight (a funnel for NUTS) for little gain over a value inside the likelihood's flat top.
#: Why ν is fixed at 10 for rhythm (issue 10 notes, EmoDB leave-sentences-out folds).  The profile likelihood of the
#: take-centred rhythm residuals peaks at ν ≈ 3.3 (ν = 4: −66.6, ν = 10: −91.5, Gaussian: −185.6), but new takes
#: drawn with ν = 4 last too long (predictive total duration 1.27 × the real takes') while ν = 10 keeps the
#: likelihood's gain over the Gaussian and predicts durations at 1.00 × (Gaussian 1.02), variant diversity at
#: 1.14 × the real repeated takes' (Gaussian 1.33), with lower CRPS (0.187 vs 0.191) and 50 % coverage 0.55
#: (Gaussian 0.62).  Melody and energy stay Gaussian.
STUDENT_DF_NOTE = "nu fixed at 10: EmoDB rhythm, best predictive checks of nu in {4, 10, Gaussian}"


#: Why the f0 points' residual correlation is per style (``TakeConfig.corr_by_style``, issue 10 notes; EmoDB, seed 0).
#: With one correlation for all styles (posterior median 0.87 / 0.73 / 0.91 between the 20 / 50 / 80 % points),
#: the in-sample residuals of fear (0.77 / 0.36 / 0.81) and sadness (0.84 / 0.64 / 0.87) move more *within* a
#: syllable than that correlation allows, and the Gaussian likelihood covers those contrasts with a larger
#: residual sd: sadness's f0 sd came out 1.9 st where its residuals' RMS is 1.4 (fear 2.2 against 1.6), so the
#: predictive takes of held-out sentences were too wandering for these styles (mean predictive f0 sd 1.4 and 1.5
#: training-take sds above their style's training takes, adjacent-syllable jump RMS 3.5 and 1.2 sds above; the real
#: held-out takes within 0.1).  One LKJ(2) factor per style took those to 0.5 and 0.3 (f0 sd) and 1.5 and 0.3
#: (jumps), and the pooled scores of ``report generators``' folds moved within a fit's noise (melody RMSE
#: 3.428 → 3.418 st, CRPS 1.929 → 1.915, energy score 14.06 → 13.98, jump RMS ratio 1.13 → 1.07).  The voice
#: layout's envelope group of three gets one per style too.
CORR_BY_STYLE_NOTE = "one LKJ(2) correlation of a group's three outputs per style"


#: Why melody's residual scale varies per take, Student-t over takes with ν = 10 (issue 10 notes, EmoDB
#: leave-sentences-out folds of ``report generators``).  With one residual sd per (actor, style), the posterior
#: predictive of a held-out take is too narrow for its contour's shape: the predictive sd of the utterance f0 sd
#: was 0.67 × the real error of its mean, of the f0 slope 0.72 ×, of the adjacent-syllable jump RMS 0.68 ×
#: (inside the 90 % interval 62 %, 74 %, 66 % of the time), while the utterance means were covered (1.28 ×).
#: The takes of one (actor, style) differ in how much their contour wanders, not only in where it sits.  One
#: precision weight per take, Gamma(ν/2, ν/2), multiplying the melody residual's variance, brought the f0 sd's
#: spread to 0.89 × (inside 75 %) and the jump RMS's to 0.94 × (77 %) at ν = 10, and overshot at ν = 4 (1.50 ×);
#: the melody RMSE, CRPS and energy score moved within one fit's noise (3.445 → 3.428 st, 1.935 → 1.929,
#: 14.21 → 14.06).  Energy too (``("melody", "energy")``, same folds): its utterance sd's spread 0.83 → 1.12
#: (inside 74 % → 83 %), CRPS 2.80 → 2.77, but the coverage of its utterance means moved away from nominal
#: (50 %: 0.49 → 0.45; 90 %: 0.94 → 0.96) and its variants' diversity up to 1.15 × the real repeated takes';
#: so energy stays with one residual scale per (actor, style).
STUDENT_TAKE_NOTE = "nu fixed at 10: EmoDB melody, predictive spread of the utterance f0 sd and jump RMS"


#: Why each take has its own f0 slope over relative position (``TakeConfig.take_slope``, issue 10 notes; EmoDB,
#: seed 0).  Without it, the predictive takes' utterance f0 slope (the listener's statistic, st per utterance)
#: was the one utterance statistic the model could not cover, on its own training takes as on held-out sentences:
#: in-sample, the real slopes missed the predictive median by 4.3 st (rms) where the predictive sd was 3.0
#: (inside the 90 % interval 74 %), while the f0 mean, sd and jump RMS were calibrated (inside 94 %, 91 %, 85 %).
#: Takes of one line differ in their declination, not only in their register and range.  With the slope
#: ``b ~ N(0, σ_slope[a, s])`` per take (one more take-level sd, pooled like the others; its direction is the
#: centred relative position, a rank-one term of the take covariance beside the offset's and the range's),
#: in-sample 4.5 against 4.3 (inside 91 %); on the held-out sentences of ``report generators`` the slope's
#: spread ratio went 0.72 → 1.12 (inside 74 % → 87 %), the f0 sd's 0.93 → 1.08 (79 % → 89 %), the jump RMS
#: inside 77 % → 85 %; melody RMSE 3.418 → 3.433 st, CRPS 1.915 → 1.919, energy score 13.98 → 13.98.
TAKE_SLOPE_NOTE = "a take-level f0 slope: EmoDB's utterance f0 slope was under-dispersed in- and out-of-sample"


def tail_sites(config: "TakeConfig") -> tuple:
    """Sample sites of the Student-t residuals: ``tail_<group>`` for each group of ``config.student``, then
    ``tail_take_<group>`` for each group of ``config.student_take``.

    A Student-t residual is a Gaussian one whose variance is divided by a latent precision weight
    ``λ ~ Gamma(ν/2, ν/2)`` (the scale-mixture form): per syllable for ``student`` (heavy-tailed syllables,
    EmoDB's rhythm), per take for ``student_take`` (takes whose whole residual path is wider or narrower than
    their cell's, :data:`STUDENT_TAKE_NOTE`); a group may have both, and the two weights multiply.  Given the
    weights the model stays linear-Gaussian, so the output layer and the take effects are still integrated out
    exactly; the weights of the training syllables and takes are sampled with the other sites
    (``n_tail_<group>`` and ``n_tail_take_<group>`` of the model data: one per observed syllable, one per take
    with an observed value of the group).  A new take draws fresh weights from their prior.  The take effects
    (offsets, range gain) stay Gaussian.
    """
    names = [name for name, _, _ in layout_of(config).groups]
    for field, groups, df in (("student", config.student, config.student_df),
                              ("student_take", config.student_take, config.student_take_df)):
        bad = [g for g in groups if g not in names]
        if bad or len(set(groups)) != len(groups):
            raise ValueError(f"TakeConfig.{field} names feature groups ({', '.join(names)}) at most once each, "
                             f"got {tuple(groups)!r}")
        if not (np.isfinite(df) and df > 2):
            # ν > 2: a finite residual variance (utterance variance, the take share's moment match)
            raise ValueError(f"TakeConfig.{field}_df must be a number above 2, got {df!r}")
    return tuple(f"tail_{g}" for g in config.student) + tuple(f"tail_take_{g}" for g in config.student_take)


def tail_df(config: "TakeConfig", site: str) -> float:
    """The degrees of freedom ν of a site of :func:`tail_sites` (its weights are Gamma(ν/2, ν/2))."""
    return float(config.student_take_df if site.startswith("tail_take_") else config.student_df)


def has_tails(config: "TakeConfig") -> bool:
    """Whether any residual is Student-t (per syllable or per take): new takes then draw weights."""
    return bool(config.student) or bool(config.student_take)


#: smallest weight a new syllable draws (its residual sd at most 10× the scale): Gamma(2, 2) puts 2e-4 of its
#: mass below.  Unclipped, a weight of ~1e-8 made a new speaker's take covariance numerically singular (its
#: Cholesky factor failed in the EmoDB leave-one-actor-out run).
NEW_WEIGHT_MIN = 1e-2


def tail_scales(config: "TakeConfig", shape: tuple, draw_gamma, xp) -> object:
    """(…, N, G) residual sd multipliers ``λ^(-1/2)`` of new syllables, ``shape + (G,)`` (1 for Gaussian groups).

    ``shape`` is (takes…, syllables).  ``draw_gamma(stream, a, shape)`` returns standard Gamma(a) draws (jax or
    numpy, ``xp``): stream ``g`` the syllable weights of group ``g`` (``config.student``), stream ``G + g`` its
    take weights (``config.student_take``; shape ``shape[:-1] + (1,)``, shared by the take's syllables).  It is
    called only for the Student-t groups, so a Gaussian configuration draws no extra random numbers.  Weights
    below :data:`NEW_WEIGHT_MIN` are raised to it.
    """
    groups = layout_of(config).groups
    G = len(groups)
    out = []
    for g, (name, _, _) in enumerate(groups):
        f = xp.ones(shape)
        for stream, on, df, sh in ((g, config.student, config.student_df, shape),
                                   (G + g, config.student_take, config.student_take_df, tuple(shape[:-1]) + (1,))):
            if name in on:
                f = f * xp.maximum(draw_gamma(stream, 0.5 * df, sh) / (0.5 * df), NEW_WEIGHT_MIN) ** -0.5
        out.append(f)
    return xp.stack(out, axis=-1)


def residual_sd_factor(config: "TakeConfig") -> np.ndarray:
    """(n_sd,) factors from the take-level sds (:attr:`TakeLayout.sd_names`) to the sds of what they scale.

    A Student-t residual of scale σ has sd ``σ √(ν / (ν − 2))`` (per syllable and per take: the product of
    both factors); every other sd is its own.  What compares
    with a simulation's noise sd, and what moment-matches the t residual with a Gaussian.
    """
    lay = layout_of(config)
    f = np.ones(lay.n_sd)
    for g, (name, d0, Dg) in enumerate(lay.groups):
        if name in config.student:
            f[d0:d0 + Dg] *= np.sqrt(config.student_df / (config.student_df - 2.0))
        if name in config.student_take:      # independent of the syllable weight: the variance factors multiply
            f[d0:d0 + Dg] *= np.sqrt(config.student_take_df / (config.student_take_df - 2.0))
    return f


def _residual_scale(g: int, params: dict, bk: dict, shape: tuple, xp, groups=GROUPS):
    """(U, N, Dg) per-syllable residual sd multiplier of group ``g`` in one bucket.

    ``bk["tail_sw"]`` (U, N, G): given (new takes, drawn by :func:`tail_scales`); else the training
    weights ``params["tail_<group>"]`` at the bucket's ``tail_index_<group>`` (U, N; the last, dummy entry for an
    unobserved syllable) times ``params["tail_take_<group>"]`` at ``tail_index_take_<group>`` (U,), where
    present; else 1.
    """
    name = groups[g][0]
    if "tail_sw" in bk:
        return xp.broadcast_to(bk["tail_sw"][..., g][..., None], shape)
    f = xp.ones(shape)
    if f"tail_{name}" in params and f"tail_index_{name}" in bk:
        lam = xp.concatenate([params[f"tail_{name}"], xp.ones(1)])
        f = f * (lam[bk[f"tail_index_{name}"]] ** -0.5)[..., None]
    if f"tail_take_{name}" in params and f"tail_index_take_{name}" in bk:
        lam = xp.concatenate([params[f"tail_take_{name}"], xp.ones(1)])
        f = f * (lam[bk[f"tail_index_take_{name}"]] ** -0.5)[:, None, None]
    return f


def n_units(config: TakeConfig) -> int:
    """Output-layer columns after (1, xc): the ``hidden`` logistic units, and the relative position if
    ``config.position_slope`` (its slope λ)."""
    return config.hidden + int(config.position_slope)


def n_theta(config: TakeConfig, A: int, J: int) -> int:
    """Length of the per-output block of θ: c, γ, V (H, and λ with the slope), δc (A), δγ (A), β (J)."""
    return 2 + n_units(config) + 2 * A + J


def tau_scales(config: TakeConfig) -> np.ndarray:
    """(R, 1) fixed factors from ``tau_raw`` to the spreads τ of θ's rows: c, γ, V, δc, δγ, β (and λ last,
    with the position slope)."""
    H = config.hidden
    return np.array([1.0, 0.5, 1.0 / np.sqrt(H), 0.5, 0.3, 0.5] + [0.5] * int(config.position_slope))[:, None]


def theta_prior(params: dict, config: TakeConfig, d0: int, Dg: int, A: int, J: int, xp):
    """Prior mean and variance (Dg, q) of the output layer θ of outputs ``d0 … d0 + Dg`` given the global level."""
    H = config.hidden
    mean = xp.concatenate([params["c0"][d0:d0 + Dg, None], params["g0"][d0:d0 + Dg, None],
                           params["V0"][d0:d0 + Dg], xp.zeros((Dg, 2 * A + J))], axis=1)
    t2 = (params["tau"][:, d0:d0 + Dg] ** 2).T                                 # (Dg, R)
    if config.position_slope:     # λ's column sits after the hidden units, its spread is tau's last row
        t2 = t2[:, np.array([0, 1, 2, 6, 3, 4, 5])]
        counts = np.array([1, 1, H, 1, A, A, J])
    else:
        counts = np.array([1, 1, H, A, A, J])
    # a static index (numpy) rather than repeat counts: jax's repeat needs its total length under tracing
    return mean, t2[:, np.repeat(np.arange(counts.size), counts)]


def position_column(P, row, xp):
    """(U, N) the centred relative position ``r − ½`` of every syllable (``P[..., 2]``, the third ramp), 0 off ``row``.

    Examples
    --------
    >>> from bayes_sfc.features.ramps import ramps
    >>> position_column(ramps(4)[None], np.ones((1, 4), bool), np).round(3)
    array([[-0.375, -0.125,  0.125,  0.375]])
    """
    return xp.where(row, P[..., 2] - 0.5, 0.0)


def hidden(P, W1, b1):
    """Hidden features of every group: P (..., R), W1 (G, R, H), b1 (G, H) → (..., G, H)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp

    return jax.nn.sigmoid(jnp.einsum("...r,grh->...gh", P, W1) + b1)


def sd_levels(ls_mu, ls_tau, ls_eta, ls_eps, centred, xp=None):
    """Log-sds per style (S, n_sd) and per (actor, style) (A, S, n_sd) from the sampled ``ls_eta``, ``ls_eps``.

    ``log σ_s = μ + τ_s η_s`` and ``log σ_as = log σ_s + τ_a ε_as`` for the non-centred sds; where
    ``centred`` (n_sd,) is true, ``η`` and ``ε`` *are* those log-sds (their priors in :func:`take_model`
    are then ``N(μ, τ_s)`` and ``N(log σ_s, τ_a)``): the same model, another parametrisation.
    """
    if xp is None:
        # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
        import jax.numpy as xp
    style = xp.where(centred, ls_eta, ls_mu + ls_tau[0] * ls_eta)
    return style, xp.where(centred, ls_eps, style[None] + ls_tau[1] * ls_eps)


def sd_table(ls_mu, ls_tau, ls_eta, ls_eps, centred=CENTRED_SDS, xp=None):
    """(A, S, n_sd) take-level sds from the log-scale hierarchy."""
    if xp is None:
        # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
        import jax.numpy as xp
    return xp.exp(sd_levels(ls_mu, ls_tau, ls_eta, ls_eps, xp.asarray(centred), xp=xp)[1])


def new_actor_sd(draw: dict, config: "TakeConfig", z, xp=None):
    """(S, n_sd) sds of a new actor: ``exp(log σ_s + τ_a z)`` with ``z`` (S, n_sd) standard normal."""
    if xp is None:
        # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
        import jax.numpy as xp
    ls_tau = ls_tau_scale(config) * draw["ls_tau_raw"]
    style, _ = sd_levels(draw["ls_mu"], ls_tau, draw["ls_eta"], draw["ls_eps"], _centred(config, xp), xp=xp)
    return xp.exp(style + ls_tau[1] * z)


def _ar1(phi, N: int, xp=None):
    if xp is None:
        # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
        import jax.numpy as xp
    k = xp.abs(xp.arange(N)[:, None] - xp.arange(N)[None, :])
    sign = xp.where(k % 2 == 0, 1.0, xp.sign(phi))
    return sign * xp.abs(phi) ** k


class TakeCov(NamedTuple):
    """The covariance of one feature group's values in each take, in structured form.

    ``B = S (R(φ) ⊗ Ce) S + σ_off² 1 1ᵀ + σ_rng² xc xcᵀ [+ σ_slp² p pᵀ]`` (the range term for melody only; the
    slope term, p the centred relative position, for ``TakeLayout.slope_group``), restricted to the
    observed entries ``m``, where ``R(φ)`` is the AR(1) correlation along syllables and ``S = diag(sw)`` the
    per-syllable scale of a Student-t residual (:func:`tail_sites`; the identity otherwise).  :func:`dense_cov`
    builds the matrix (for one take's prediction); :func:`~bayes_sfc.models.take_gram.take_gram` gives the
    likelihood's products under ``B⁻¹`` in closed form, never forming ``B``.
    """

    Ce: object        # (U, Dg, Dg) residual covariance across the group's outputs
    phi: object       # () AR(1) coefficient along syllables
    off_sd: object    # (U,) take offset sd (f0 offset, tempo, energy offset)
    rng_sd: object    # (U,) f0 range-gain sd (0 for the other groups)
    xc: object        # (U, N, Dg) neutral values about their take mean (the range term's direction)
    m: object         # (U, N, Dg) bool: observed entries
    sw: object        # (U, N, Dg) residual sd multiplier per syllable (λ^(-1/2) of a Student-t group, else 1)
    slp_sd: object = None   # (U,) take-level slope sd (0 for the other groups); None: the layout has no slope
    pos: object = None      # (U, N, Dg) the slope's direction, centred relative position r − ½ (None with slp_sd)


#: added to every observed variance of :func:`dense_cov` (model units, where residual sds are about 0.4): keeps
#: float32 Cholesky factors of new takes' covariances positive definite; the likelihood needs none
#: (:func:`~bayes_sfc.models.take_gram.take_gram` factors only Ce, an AR(1) precision block and 2 × 2 matrices)
JITTER = 1e-4


def _group_parts(g: int, params: dict, bk: dict, config: TakeConfig, A: int, J: int, *, actor_on: float = 1.0,
                 sentence_on: float = 1.0, xp=None, dense: bool = True):
    """Design, target, mask and take covariance of feature group ``g`` for the takes of one bucket.

    Returns X (U, n·Dg, Dg·q), z (U, n·Dg), m (U, n·Dg), the covariance B (U, n·Dg, n·Dg), the prior
    mean (Dg·q,) and the prior variance (Dg·q,) of θ.  With ``dense=False`` (jax only): the compressed
    design per output (U, n, Dg, 2 + H) (output d's columns on its own values), z, m, a :class:`TakeCov`, the prior mean and variance, and the
    expansion ``E`` from compressed to full columns (per output; an :class:`Expansion`).  ``xp`` is the array module (default ``jax.numpy``; ``numpy`` gives the same values with no
    compilation, for few draws).
    """
    if xp is None:
        # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
        import jax.numpy as xp
    jnp = xp

    lay = layout_of(config)
    name, d0, Dg = lay.groups[g]
    U, N, _ = bk["Y"].shape
    H = n_units(config)
    y = bk["Y"][..., d0:d0 + Dg]
    m, xbar, xc, cov = _group_cov(g, params, bk, config, xp)
    z = jnp.where(m, y - xbar[:, None, None] - xc, 0.0)
    a_ = xp.einsum("...r,rh->...h", bk["P"], params["W1"][g]) + params["b1"][g]
    h = 1.0 / (1.0 + xp.exp(-a_))                                           # (U, N, hidden) logistic units
    if config.position_slope:                                               # relative position: λ's column
        h = xp.concatenate([h, position_column(bk["P"], bk["row"], xp)[..., None]], axis=-1)
    # actor_on / sentence_on = 0: a new actor / sentence (its deviations are drawn apart, see predict_take)
    oa = actor_on * (bk["actor"][:, None] == xp.arange(A)[None]).astype(xp.float32)[:, None, None, :]   # (U,1,1,A)
    oj = sentence_on * (bk["sentence"][:, None] == xp.arange(J)[None]).astype(xp.float32)[:, None, None, :]
    xcd = xc[..., None]
    shape = xc.shape
    phi = jnp.concatenate([jnp.ones(shape + (1,)), xcd, jnp.broadcast_to(h[:, :, None, :], shape + (H,)),
                           jnp.broadcast_to(oa, shape + (A,)), oa * xcd,
                           jnp.broadcast_to(oj, shape + (J,))], axis=-1)     # (U, N, Dg, q)
    q = phi.shape[-1]
    mf = m.reshape(U, N * Dg)
    zf = z.reshape(U, N * Dg)
    if dense:
        Xd = (phi[..., None, :] * jnp.eye(Dg)[:, :, None]).reshape(U, N * Dg, Dg * q)   # row (n, d), column (d', k)
        Xd = Xd * mf[..., None]
    else:
        # A take has one actor and one sentence: its design has only 2 + H distinct columns per output (1, xc,
        # h), the others are copies of them (actor offset and sentence effect = 1, actor gain = xc) or 0.
        # Whitening is per take, so it is applied to the distinct columns only and expanded afterwards
        # (``E``: compressed column → full column), 4× fewer columns on EmoDB.
        Xd = phi[..., :2 + H] * m[..., None]                # (U, N, Dg, 2 + H): output d's own columns
        E = _expansion(bk, H, A, J, actor_on=actor_on, sentence_on=sentence_on)
    # prior of θ per output: mean (c0, γ0, V0 (λ0), 0…), variance (τ_cs², τ_γs², τ_V², (τ_λs²), τ_ca², τ_γa², σ_β²)
    mean, var = theta_prior(params, config, d0, Dg, A, J, xp)
    if dense:
        return Xd, zf, mf, dense_cov(cov, xp=xp), mean.reshape(-1), var.reshape(-1)
    return Xd, zf, mf, cov, mean.reshape(-1), var.reshape(-1), E


def _group_cov(g: int, params: dict, bk: dict, config: TakeConfig, xp):
    """Mask m (U, N, Dg), the neutral input's take mean (U,) and centred values xc (U, N, Dg), and the
    :class:`TakeCov` of feature group ``g`` for the takes of one bucket: the part of :func:`_group_parts` that
    does not depend on the design (the take shares of :mod:`~bayes_sfc.models.take_repeats` need only this)."""
    lay = layout_of(config)
    name, d0, Dg = lay.groups[g]
    row = bk["row"][..., None]
    m = bk["M"][..., d0:d0 + Dg] & row
    x = bk["X"][..., d0:d0 + Dg]
    xm = bk["XM"][..., d0:d0 + Dg] & row
    xbar = (x * xm).sum((1, 2)) / xp.maximum(xm.sum((1, 2)), 1)          # (U,)
    xc = xp.where(xm, x - xbar[:, None, None], 0.0)                      # (U, N, Dg)
    sd = bk["sd"] if "sd" in bk else params["sd"][bk["actor"], bk["style"]]    # (U, n_sd)
    s_e = sd[:, d0:d0 + Dg]
    if Dg == 3:
        C3 = point_corr(params["L3"], bk, xp)
        Ce = s_e[:, :, None] * C3 * s_e[:, None, :]
    else:
        Ce = (s_e ** 2)[..., None]
    r_i = lay.n_out + len(lay.groups)                     # the range sd, where the layout has one: after the offsets
    rng = sd[:, r_i] if name == lay.range_group else 0.0 * sd[:, -1]
    slope = {}
    if lay.slope_group is not None:                       # the slope sd: after the range's
        slp = sd[:, r_i + 1] if name == lay.slope_group else 0.0 * sd[:, -1]
        slope = {"slp_sd": slp, "pos": xp.broadcast_to(position_column(bk["P"], bk["row"], xp)[..., None], xc.shape)}
    cov = TakeCov(Ce=Ce, phi=params["phi"][g], off_sd=sd[:, lay.n_out + g], rng_sd=rng,
                  xc=xc, m=m, sw=_residual_scale(g, params, bk, xc.shape, xp, lay.groups), **slope)
    return m, xbar, xc, cov


def point_corr(L3, bk: dict, xp):
    """The residual correlation of the three f0 points: (3, 3) from one LKJ factor ``L3`` (3, 3), or per take
    (U, 3, 3) from one factor per style (S, 3, 3; ``TakeConfig.corr_by_style``), the bucket's ``C3`` where it
    gives one (a prediction's blend of styles, :func:`~bayes_sfc.models.take_posterior.predict_take`)."""
    if "C3" in bk:
        return bk["C3"]
    C3 = L3 @ xp.swapaxes(L3, -1, -2)
    return C3[bk["style"]] if C3.ndim == 3 else C3


class Expansion(NamedTuple):
    """Where a take's compressed design columns go among the full ones (:func:`_group_parts`, ``dense=False``).

    Full column ``cols[u, k]`` of take ``u`` is ``weight[u, k]`` × compressed column ``source[k]``: the
    constant goes to the style's offset, the take's actor offset and its sentence effect; ``xc`` to the
    style's gain and the actor's gain; each hidden unit to its own column.  As a dense (U, 2 + H, q) matrix
    this is mostly zeros; :func:`style_stats_all` scatters by it instead.
    """
    cols: object      # (U, K) int32: full column index of each image (< q)
    weight: object    # (U, K) float: 1, or 0 for an actor / sentence the take does not have (padding, a new one)
    source: np.ndarray  # (K,) int: the compressed column each image copies (static)


def _expansion(bk: dict, H: int, A: int, J: int, *, actor_on: float = 1.0, sentence_on: float = 1.0) -> Expansion:
    """The :class:`Expansion` of the takes of one bucket (jax)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp

    a, j = bk["actor"], bk["sentence"]
    a_ok = actor_on * ((a >= 0) & (a < A)).astype(jnp.float32)
    j_ok = sentence_on * ((j >= 0) & (j < J)).astype(jnp.float32)
    a, j = jnp.clip(a, 0, A - 1), jnp.clip(j, 0, J - 1)
    one = jnp.ones_like(a_ok)
    fixed = lambda c: jnp.full(a.shape, c, jnp.int32)     # noqa: E731
    cols = [fixed(0), 2 + H + a, 2 + H + 2 * A + j, fixed(1), 2 + H + A + a] + [fixed(2 + h) for h in range(H)]
    weight = [one, a_ok, j_ok, one, a_ok] + [one] * H
    source = np.array([0, 0, 0, 1, 1] + list(range(2, 2 + H)))
    return Expansion(cols=jnp.stack(cols, -1).astype(jnp.int32), weight=jnp.stack(weight, -1), source=source)


def _expanded_stats(Gc, Wr, ex: Expansion, style, *, S: int, Dg: int, q: int):
    """Per-style ``Σ Eᵀ G E`` (S, Dg·q, Dg·q) and ``Σ Eᵀ w`` (S, Dg·q) from the compressed per-take products.

    ``Gc`` (U, Dg, qc, Dg, qc) and ``Wr`` (U, Dg, qc): WᵀW and Wᵀr of each take's compressed whitened design.
    A scatter-add (``segment_sum``) of each entry into its full column(s), some 80 000 values on EmoDB's
    melody, instead of forming every take's dense (Dg·q)² product by a three-operand einsum with a dense
    expansion matrix and summing those: the expansion's value and gradient alone 9.3 → 1.1 ms (EmoDB's
    melody shapes), a take-model SVI step ~12 % faster.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp

    src, w = ex.source, ex.weight
    Gk = Gc[:, :, src][..., src] * (w[:, None, :, None, None] * w[:, None, None, None, :])   # (U, Dg, K, Dg, K)
    row = jnp.arange(Dg)[None, :, None] * q + ex.cols[:, None, :]                           # (U, Dg, K)
    n = Dg * q
    flat = style[:, None, None, None, None] * (n * n) + row[:, :, :, None, None] * n + row[:, None, None, :, :]
    WtW = jax.ops.segment_sum(Gk.reshape(-1), flat.reshape(-1), num_segments=S * n * n).reshape(S, n, n)
    flat_u = style[:, None, None] * n + row
    u = jax.ops.segment_sum((Wr[:, :, src] * w[:, None, :]).reshape(-1), flat_u.reshape(-1),
                            num_segments=S * n).reshape(S, n)
    return WtW, u


def _expanded_mean(mean, ex: Expansion, *, Dg: int, q: int, qc: int):
    """``E · mean`` per take (U, Dg·qc): the prior mean of θ seen through each take's compressed columns."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp

    U = ex.cols.shape[0]
    got = mean.reshape(Dg, q)[jnp.arange(Dg)[None, :, None], ex.cols[:, None, :]] * ex.weight[:, None, :]
    pick = np.eye(qc, dtype=np.float32)[ex.source]                                          # (K, qc)
    return jnp.einsum("udk,kc->udc", got, pick).reshape(U, Dg * qc)


def dense_cov(cov: TakeCov, xp=None):
    """The matrix B (U, n·Dg, n·Dg) of a :class:`TakeCov` (unobserved entries: unit variance, uncorrelated)."""
    if xp is None:
        # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
        import jax.numpy as xp
    U, N, Dg = cov.xc.shape
    R = _ar1(cov.phi, N, xp)
    B = (R[None, :, None, :, None] * cov.Ce[:, None, :, None, :]).reshape(U, N * Dg, N * Dg)
    swf = cov.sw.reshape(U, N * Dg)
    B = B * swf[:, :, None] * swf[:, None, :]
    B = B + (cov.off_sd ** 2)[:, None, None]
    xcf = cov.xc.reshape(U, N * Dg)
    B = B + (cov.rng_sd ** 2)[:, None, None] * xcf[:, :, None] * xcf[:, None, :]
    if cov.slp_sd is not None:
        pf = cov.pos.reshape(U, N * Dg)
        B = B + (cov.slp_sd ** 2)[:, None, None] * pf[:, :, None] * pf[:, None, :]
    mf = cov.m.reshape(U, N * Dg).astype(B.dtype)
    eye = xp.eye(N * Dg)
    return B * (mf[:, :, None] * mf[:, None, :]) + eye * (1.0 - mf[:, None, :]) + JITTER * eye * mf[:, None, :]


def prior_theta(params: dict, config: TakeConfig, A: int, J: int, key) -> list:
    """One draw of every style's output layer θ from its prior given the global level: list of (S, p_g)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp

    S = int(params["sd"].shape[1])
    out = []
    for g, (name, d0, Dg) in enumerate(layout_of(config).groups):
        mean, var = theta_prior(params, config, d0, Dg, A, J, jnp)
        mean, var = mean.reshape(-1), var.reshape(-1)
        out.append(mean[None] + jnp.sqrt(var)[None] * jax.random.normal(jax.random.fold_in(key, g), (S, mean.size)))
    return out


def simulate_bucket(params: dict, bk: dict, config: TakeConfig, A: int, J: int, thetas: list, key):
    """Simulate the expressive values (U, N, D), model scale, of one bucket's takes given θ (e.g. from
    :func:`prior_theta`): the contour mean plus take effects and residual path drawn from each take's covariance."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp

    U, N, _ = bk["Y"].shape
    full = dict(bk, M=jnp.broadcast_to(bk["row"][..., None], bk["M"].shape))
    if has_tails(config):      # new takes: fresh Student-t weights (no extra draws for a Gaussian model)
        full["tail_sw"] = tail_scales(config, (U, N), lambda g, a, sh: jax.random.gamma(
            jax.random.fold_in(key, 100 + g), a, sh), jnp)
    ys = []
    for g, (name, d0, Dg) in enumerate(layout_of(config).groups):
        Xd, _, _, B, _, _ = _group_parts(g, params, full, config, A, J)
        z = jnp.einsum("unp,up->un", Xd, jnp.asarray(thetas[g])[bk["style"]])
        z = z + jnp.einsum("unm,um->un", jnp.linalg.cholesky(B),
                           jax.random.normal(jax.random.fold_in(key, g), z.shape))
        x = bk["X"][..., d0:d0 + Dg]
        xm = bk["XM"][..., d0:d0 + Dg] & bk["row"][..., None]
        xbar = (x * xm).sum((1, 2)) / jnp.maximum(xm.sum((1, 2)), 1)
        xc = jnp.where(xm, x - xbar[:, None, None], 0.0)
        ys.append(z.reshape(U, N, Dg) + xbar[:, None, None] + xc)
    return jnp.concatenate(ys, axis=-1)


def _gram_groups(params: dict, bk: dict, config: TakeConfig, A: int, J: int):
    """Gram products of every group's compressed design and target under its take covariance, one bucket.

    Returns a list over groups of (G (U, C, C) with C = Dg·(2 + H) + 1: ``[W, z]ᵀ [W, z]`` of the whitened
    compressed design and target, log det B (U,), mask, prior mean, prior variance, :class:`Expansion` E).
    The groups of the same number of outputs are stacked (columns padded to the widest) into one call of
    :func:`~bayes_sfc.models.take_gram.take_gram`, whose cost is its count of operations more than their size.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp

    lay = layout_of(config)
    parts = [_group_parts(g, params, bk, config, A, J, dense=False) for g in range(len(lay.groups))]
    U = parts[0][0].shape[0]
    grams: dict = {}
    for D in sorted({Dg for _, _, Dg in lay.groups}):
        members = [g for g, (_, _, Dg) in enumerate(lay.groups) if Dg == D]
        k = max(parts[g][0].shape[-1] for g in members)
        M = max(bk[f"miss_{lay.groups[g][0]}"].shape[-1] for g in members)
        covs = [parts[g][3]._replace(phi=jnp.broadcast_to(parts[g][3].phi, (U,)),
                                     rng_sd=jnp.broadcast_to(parts[g][3].rng_sd, (U,))) for g in members]
        cov = TakeCov(*[None if f[0] is None else jnp.concatenate(f, axis=0) for f in zip(*covs)])
        design = jnp.concatenate([jnp.pad(parts[g][0], ((0, 0), (0, 0), (0, 0), (0, k - parts[g][0].shape[-1])))
                                  for g in members], axis=0)
        target = jnp.concatenate([parts[g][1].reshape(U, -1, D, 1) for g in members], axis=0)
        names = [lay.groups[g][0] for g in members]
        miss = jnp.concatenate([jnp.pad(bk[f"miss_{nm}"], ((0, 0), (0, M - bk[f"miss_{nm}"].shape[-1])),
                                        constant_values=MISSING_PAD) for nm in names], axis=0)
        links = (jnp.concatenate([bk[f"prev_{nm}"] for nm in names], axis=0),
                 jnp.concatenate([bk[f"next_{nm}"] for nm in names], axis=0), miss)
        G, ld = take_gram(cov, design, target, links, jnp.concatenate([bk["row"]] * len(members), axis=0))
        for i, g in enumerate(members):
            Gi = G[i * U:(i + 1) * U]
            if parts[g][0].shape[-1] < k:
                # drop the padded design columns of a narrower group (its own columns, then the target)
                keep = np.concatenate([(np.arange(D)[:, None] * k + np.arange(parts[g][0].shape[-1])[None]).ravel(),
                                       [D * k]])
                Gi = Gi[:, keep][:, :, keep]
            grams[g] = (Gi, ld[i * U:(i + 1) * U])
    return [grams[g] + (m, mean, var, E) for g, (_, _, m, _, mean, var, E) in enumerate(parts)]


def _logdet_quad_fwd(Q, u):
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    from jax.scipy.linalg import solve_triangular
    import jax.numpy as jnp

    L = jnp.linalg.cholesky(Q)
    v = solve_triangular(L, u[..., None], lower=True)[..., 0]
    return L, v, 2.0 * jnp.sum(jnp.log(jnp.diagonal(L, axis1=-2, axis2=-1)), -1), jnp.sum(v ** 2, -1)


def _logdet_quad():
    """``(log det Q, uᵀ Q⁻¹ u)`` for SPD ``Q`` with an explicit derivative.

    JAX differentiates the Cholesky factor itself (triangular solves on every cotangent) even where only
    these two scalars are needed; their derivatives are ``tr(Q⁻¹ dQ)`` and ``2 aᵀdu − aᵀ dQ a`` with
    ``a = Q⁻¹ u``, one explicit inverse.  Measured on EmoDB's melody block: the gradient 4× faster.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp
    from jax.scipy.linalg import solve_triangular

    @jax.custom_jvp
    def f(Q, u):
        return _logdet_quad_fwd(Q, u)[2:]

    @f.defjvp
    def _jvp(primals, tangents):
        Q, u = primals
        dQ, du = tangents
        L, v, ld, quad = _logdet_quad_fwd(Q, u)
        Li = solve_triangular(L, jnp.broadcast_to(jnp.eye(Q.shape[-1]), Q.shape), lower=True)
        Qi = jnp.swapaxes(Li, -1, -2) @ Li
        a = jnp.einsum("...pq,...q->...p", Qi, u)
        dld = jnp.einsum("...pq,...qp->...", Qi, dQ)
        dquad = 2.0 * jnp.sum(a * du, -1) - jnp.einsum("...p,...pq,...q->...", a, dQ, a)
        return (ld, quad), (dld, dquad)

    return f


def style_stats_all(params: dict, data: dict, config: TakeConfig, *, need_factor: bool = True) -> list:
    """Per-style sufficient statistics of every feature group after whitening each take.

    Returns a list over groups of (log marginal likelihood per style (S,), precision Q (S, p, p), u (S, p),
    Cholesky factor of Q (``None`` unless ``need_factor``), prior mean (p,)); the conditional of θ_s is
    ``N(mean + Q⁻¹ u, Q⁻¹)``.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp

    S, A, J = data["n_styles"], data["n_actors"], data["n_sentences"]
    groups = layout_of(config).groups
    G = len(groups)
    acc = [dict(WtW=0.0, u=0.0, rr=0.0, ld=0.0, n=0.0) for _ in range(G)]
    means = [None] * G
    vars_ = [None] * G
    for bk in data["buckets"]:
        seg = lambda v, bk=bk: jax.ops.segment_sum(v, bk["style"], num_segments=S)   # noqa: E731
        for g, (Gw, ld, m, mean, var, E) in enumerate(_gram_groups(params, bk, config, A, J)):
            U, Cw, _ = Gw.shape
            Dg = groups[g][2]
            p = Cw - 1
            qc, q = p // Dg, mean.shape[0] // Dg
            # [W, z] of the compressed design and target: r = z − W μ (μ the prior mean through each take's
            # columns), so Wᵀr and rᵀr follow from the Gram; WᵀW and Wᵀr are expanded to the full columns
            mu = _expanded_mean(mean, E, Dg=Dg, q=q, qc=qc)
            Gc, Wz, zz = Gw[:, :p, :p], Gw[:, :p, p], Gw[:, p, p]
            GcMu = jnp.einsum("upq,uq->up", Gc, mu)
            Wr = (Wz - GcMu).reshape(U, Dg, qc)
            rr = zz - 2.0 * jnp.sum(mu * Wz, -1) + jnp.sum(mu * GcMu, -1)
            WtW, u = _expanded_stats(Gc.reshape(U, Dg, qc, Dg, qc), Wr, E, bk["style"], S=S, Dg=Dg, q=q)
            a = acc[g]
            a["WtW"] = a["WtW"] + WtW
            a["u"] = a["u"] + u
            a["rr"] = a["rr"] + seg(rr)
            a["ld"] = a["ld"] + seg(ld)
            a["n"] = a["n"] + seg(m.sum(-1))
            means[g], vars_[g] = mean, var
    f = _logdet_quad()
    out = []
    for g in range(G):
        a, var = acc[g], vars_[g]
        Q = a["WtW"] + jnp.diag(1.0 / var)
        logdetQ, quad = f(Q, a["u"])
        ll = -0.5 * (a["rr"] - quad + a["ld"] + jnp.sum(jnp.log(var)) + logdetQ + a["n"] * jnp.log(2 * jnp.pi))
        Lq = jnp.linalg.cholesky(Q) if need_factor else None
        out.append((ll, Q, a["u"], Lq, means[g]))
    return out


def dense_marginal_ll(params: dict, data: dict, config: TakeConfig):
    """The collapsed log likelihood by dense per-take Cholesky factors of :func:`dense_cov`.

    The reference :func:`style_stats_all` is tested and benchmarked against (``benchmarks/
    bench_take_likelihood.py``); O(n³) per take and slow to differentiate on CPU, so the model does not use it.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp
    from jax.scipy.linalg import solve_triangular

    S, A, J = data["n_styles"], data["n_actors"], data["n_sentences"]
    total = 0.0
    for g in range(len(layout_of(config).groups)):
        acc = [0.0] * 5
        for bk in data["buckets"]:
            Xd, z, m, B, mean, var = _group_parts(g, params, bk, config, A, J)
            # the likelihood's covariance has no jitter (dense_cov's keeps float32 factors of new takes positive)
            L = jnp.linalg.cholesky(B - JITTER * jnp.eye(B.shape[-1]) * m[:, None, :])
            W = solve_triangular(L, Xd, lower=True)
            r = solve_triangular(L, (z - Xd @ mean)[..., None], lower=True)[..., 0]
            seg = lambda v, bk=bk: jax.ops.segment_sum(v, bk["style"], num_segments=S)   # noqa: E731
            parts = (jnp.einsum("unp,unq->upq", W, W), jnp.einsum("unp,un->up", W, r), jnp.sum(r ** 2, -1),
                     2 * jnp.sum(jnp.log(jnp.diagonal(L, axis1=-2, axis2=-1)), -1), m.sum(-1))
            acc = [a + seg(v) for a, v in zip(acc, parts)]
        Q = acc[0] + jnp.diag(1.0 / var)
        Lq = jnp.linalg.cholesky(Q)
        v = solve_triangular(Lq, acc[1][..., None], lower=True)[..., 0]
        total = total - 0.5 * jnp.sum(acc[2] - jnp.sum(v ** 2, -1) + acc[3] + jnp.sum(jnp.log(var))
                                      + 2 * jnp.sum(jnp.log(jnp.diagonal(Lq, axis1=-2, axis2=-1)), -1)
                                      + acc[4] * jnp.log(2 * jnp.pi))
    return total


def marginal_ll(params: dict, data: dict, config: TakeConfig):
    """The collapsed log likelihood of every take (output layer and take effects integrated out)."""
    return sum(st[0].sum() for st in style_stats_all(params, data, config, need_factor=False))


def take_model(data: dict, *, config: TakeConfig = TakeConfig(), likelihood: bool = True):
    """numpyro model of every expressive take, output layer and take effects integrated out.

    ``data`` holds ``buckets`` (:func:`bayes_sfc.models.take_data.buckets`, as jnp)
    and the ints ``n_styles, n_actors, n_sentences``.  ``likelihood=False``: the priors alone (the same
    sites), for setting up an SVI guide without compiling the likelihood (:func:`~bayes_sfc.inference.svi.fit_svi`).
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp
    import numpyro
    import numpyro.distributions as dist

    S = data["n_styles"]
    A = data["n_actors"]
    R = data["buckets"][0]["P"].shape[-1]
    H = config.hidden
    lay = layout_of(config)
    G, D, K = len(lay.groups), lay.n_out, lay.n_sd
    W1 = config.w1_scale * numpyro.sample("W1", dist.Normal(0.0, 1.0).expand([G, R, H]).to_event(3))
    b1 = config.w1_scale * numpyro.sample("b1", dist.Normal(0.0, 1.0).expand([G, H]).to_event(2))
    c0 = numpyro.sample("c0", dist.Normal(0.0, 1.0).expand([D]).to_event(1))
    g0 = numpyro.sample("g0", dist.Normal(0.0, 0.5).expand([D]).to_event(1))
    v_sd = np.array([1.0 / np.sqrt(H)] * H + [1.0] * int(config.position_slope))   # V0's hidden units, λ0
    V0 = numpyro.sample("V0", dist.Normal(0.0, jnp.asarray(v_sd)).expand([D, n_units(config)]).to_event(2))
    ts = tau_scales(config)
    tau = jnp.asarray(ts) * numpyro.sample("tau_raw", scale_prior(config, ts.shape[:1] + (D,)))
    ls_mu = numpyro.sample("ls_mu", dist.Normal(jnp.log(jnp.asarray(np.array(lay.sd_prior))), 1.0).to_event(1))
    ls_tau = jnp.asarray(ls_tau_scale(config)) * numpyro.sample("ls_tau_raw", scale_prior(config, (2, K)))
    c = _centred(config, jnp)
    ls_eta = numpyro.sample("ls_eta", dist.Normal(jnp.where(c, ls_mu, 0.0),
                                                  jnp.where(c, ls_tau[0], 1.0)).expand([S, K]).to_event(2))
    style_ls = jnp.where(c, ls_eta, ls_mu + ls_tau[0] * ls_eta)
    ls_eps = numpyro.sample("ls_eps", dist.Normal(jnp.where(c, style_ls, 0.0)[None],
                                                  jnp.where(c, ls_tau[1], 1.0)).expand([A, S, K]).to_event(3))
    u_phi = numpyro.sample("phi_raw", dist.Beta(2.0, 2.0).expand([G]).to_event(1))
    phi = -0.5 + 1.45 * u_phi
    params = {"W1": W1, "b1": b1, "c0": c0, "g0": g0, "V0": V0, "tau": tau, "phi": phi,
              "sd": sd_table(ls_mu, ls_tau, ls_eta, ls_eps, c)}
    if lay.correlated:      # the residual correlation across a group's three outputs (melody's f0 points)
        lkj = dist.LKJCholesky(3, concentration=2.0)
        params["L3"] = numpyro.sample("L3", lkj.expand([S]).to_event(1) if config.corr_by_style else lkj)
    for site in tail_sites(config):
        # one precision weight per observed syllable (or take) of the group (take_model_data's tail_index_*)
        half = 0.5 * tail_df(config, site)
        params[site] = numpyro.sample(site, dist.Gamma(half, half).expand([data[f"n_{site}"]]).to_event(1))
    if likelihood:
        numpyro.factor("marginal", marginal_ll(params, data, config))


def derived(draw: dict, config: TakeConfig, xp=None) -> dict:
    """The deterministic parameters of one draw of the sampled sites (``xp``: jax.numpy by default, or numpy)."""
    if xp is None:
        # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
        import jax.numpy as xp
    tau_scale = xp.asarray(tau_scales(config))
    return {"W1": config.w1_scale * draw["W1"], "b1": config.w1_scale * draw["b1"], "c0": draw["c0"],
            "g0": draw["g0"], "V0": draw["V0"], "tau": tau_scale * draw["tau_raw"],
            "phi": -0.5 + 1.45 * draw["phi_raw"], **({"L3": draw["L3"]} if "L3" in draw else {}),
            "sd": sd_table(draw["ls_mu"], ls_tau_scale(config) * draw["ls_tau_raw"], draw["ls_eta"], draw["ls_eps"],
                           _centred(config, xp), xp=xp),
            # the training syllables' Student-t weights, where the draw has them (fit time; not stored)
            **{k: draw[k] for k in tail_sites(config) if k in draw}}


def conditional_theta(draw: dict, data: dict, config: TakeConfig, key):
    """One exact draw of θ_s (every style) per group from its Gaussian conditional: list of (S, p_g)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp
    from jax.scipy.linalg import solve_triangular

    params = derived(draw, config)
    out = []
    for g, (_, Q, u, Lq, mean) in enumerate(style_stats_all(params, data, config)):
        mu = mean[None] + jax.scipy.linalg.cho_solve((Lq, True), u[..., None])[..., 0]
        e = jax.random.normal(jax.random.fold_in(key, g), mu.shape)
        out.append(mu + solve_triangular(jnp.swapaxes(Lq, -1, -2), e[..., None], lower=False)[..., 0])
    return out
