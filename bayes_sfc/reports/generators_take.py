"""Sections of the generators report about the take model (:mod:`bayes_sfc.models.take`).

- the comparison table: constant per group, neutral + group shift, the article's
  baseline (both regularisations), the previous (ramps-only) model and the take
  model on the same held-out values (:func:`bayes_sfc.evaluation.take_eval.compare_on_folds`);
- posterior predictive checks of utterance-level statistics and the variants'
  diversity against real repeated takes;
- the new-speaker path (leave-one-actor-out);
- NUTS on the full set (convergence on predicted contours) and SVI's 90 %
  intervals against NUTS's;
- on the embedded corpus: the known prototypes inside the 90 % intervals and
  the recovery of the known take-noise scales.
"""

from __future__ import annotations

import time

import numpy as np

from ..evaluation.sbc import prototype_draws_take
from ..features.featureset import FeatureSet
from ..inference.diagnostics import PARETO_K_LIMIT
from ..inference.take_fit import fit_take, predictive_draws
from ..models.take import TakeConfig, derived, residual_sd_factor
from ..models.take_data import build_take_data

__all__ = ["nuts_vs_svi", "svi_nuts_agreement", "interval_agreement", "NUTS_CONFIG", "NUTS_OPTIONS", "prototype_coverage_take", "noise_recovery", "comparison_markdown", "ppc_markdown", "tails_markdown",
           "nuts_markdown", "prototype_markdown"]

PREDICTORS = (("constant", "constant per (actor, style)"), ("neutral_shift", "neutral + group shift"),
              ("baseline", "article baseline (wd 1e-4)"), ("baseline_wd1e-2", "article baseline (wd 1e-2)"),
              ("previous", "previous model (ramps only)"), ("take", "take model"))


def _num(x) -> float:
    """A metric as a float: None (JSON's null, written for NaN) is NaN."""
    return float("nan") if x is None else float(x)


def _fmt(x, p: int = 3) -> str:
    return "–" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{x:.{p}f}"


#: NUTS settings: the hidden layer held at the SVI mean, the SVI covariance as a fixed metric.  ``NUTS_CONFIG``:
#: the log-normal scale prior with centred residual sds and Gaussian residuals (issue 10 notes: the first
#: settings under which NUTS converged on EmoDB's predicted contours; the report's NUTS section ran it until
#: stop 24, it now runs the default ``TakeConfig()``, whose Student-t rhythm weights add 733 dimensions on
#: EmoDB; ``benchmarks/bench_nuts.py --config nuts`` still runs this one).
NUTS_CONFIG = TakeConfig(scale_prior="lognormal", sd_centring="residuals", student=(), student_take=())
NUTS_OPTIONS = {"nuts_hidden": "svi", "nuts_mass": "svi_fixed"}
#: guide draws whose importance ratios check the SVI fit of the NUTS section (Pareto k̂, :func:`nuts_vs_svi`)
PSIS_DRAWS = 1000


def interval_agreement(reference: np.ndarray, other: np.ndarray, *, level: float = 0.9) -> dict:
    """How well ``reference``'s central intervals match ``other``'s, per value (columns), draws in rows.

    ``inside``: the share of ``other``'s draws inside ``reference``'s ``level`` interval (``level`` when the
    two agree), averaged over values, and its 5th percentile over values; ``width_ratio``: mean width of
    ``reference``'s intervals over ``other``'s.
    """
    a = (1.0 - level) / 2
    lo, hi = np.quantile(reference, [a, 1.0 - a], axis=0)
    inside = ((other >= lo[None]) & (other <= hi[None])).mean(0)
    lo_o, hi_o = np.quantile(other, [a, 1.0 - a], axis=0)
    return {"inside": float(inside.mean()), "inside_q05": float(np.quantile(inside, 0.05)),
            "width_ratio": float(np.mean(hi - lo) / np.mean(hi_o - lo_o))}


def nuts_vs_svi(fs: FeatureSet, *, key, steps: int, num_draws: int, num_warmup: int, num_samples: int,
                max_tree_depth: int, config=None, nuts_options=None) -> dict:
    """Fit the full set by SVI and by NUTS (the same model); NUTS convergence, timings, and SVI's intervals vs NUTS's.

    ``interval_agreement``: the share of NUTS's draws of each predicted contour
    value (conditional mean) that fall inside SVI's 90 % interval of it (90 % when
    the two agree); ``predictive_agreement``: the same for the posterior predictive
    takes (:func:`~bayes_sfc.inference.take_fit.predictive_draws`), with each
    method's coverage of the real values.  ``config`` and ``nuts_options``
    default to :data:`NUTS_CONFIG` and :data:`NUTS_OPTIONS`.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    td = build_take_data(fs)
    k1, k2, k3 = jax.random.split(key, 3)
    cfg = NUTS_CONFIG if config is None else config
    opts = NUTS_OPTIONS if nuts_options is None else nuts_options
    t0 = time.perf_counter()
    p_svi, d_svi = fit_take(td, key=k1, method="svi", steps=steps, num_draws=num_draws, config=cfg)
    t_svi = time.perf_counter() - t0
    # the same fit again (the same key: the same guide), now with PSIS's check of it, untimed
    psis = fit_take(td, key=k1, method="svi", steps=steps, num_draws=num_draws, config=cfg,
                    svi_log_ratios=PSIS_DRAWS)[1]["psis"]
    t0 = time.perf_counter()
    p_nuts, d_nuts = fit_take(td, key=k2, method="nuts", num_warmup=num_warmup, num_samples=num_samples,
                              max_tree_depth=max_tree_depth, config=cfg, steps=steps, **opts)
    t_nuts = time.perf_counter() - t0
    return {"svi_wall_s": t_svi, "nuts_wall_s": t_nuts, "nuts_over_svi": t_nuts / t_svi,
            **svi_nuts_agreement(p_svi, d_svi, p_nuts, d_nuts, td, key=k3),
            "config": cfg._asdict(), "nuts_options": dict(opts), "n_takes": int(td.length.size), "psis": psis}


def svi_nuts_agreement(p_svi, d_svi: dict, p_nuts, d_nuts: dict, td, *, key) -> dict:
    """NUTS's convergence figures and SVI's 90 % intervals against NUTS's, of contours and predictive takes."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    cont = interval_agreement(d_svi["contours"], d_nuts["contours"])
    ks, kn = jax.random.split(key)
    vs, y, m = predictive_draws(p_svi, td, key=ks)
    vn, _, _ = predictive_draws(p_nuts, td, key=kn)
    pred = interval_agreement(vs[:, m], vn[:, m])

    def cover(v):
        lo, hi = np.quantile(v, [0.05, 0.95], axis=0)
        return float(np.mean((y[m] >= lo) & (y[m] <= hi)))

    pred.update(svi_covers_real=cover(vs[:, m]), nuts_covers_real=cover(vn[:, m]), n_values=int(m.sum()))
    keep = ("divergences", "mean_steps", "max_steps", "at_max_depth", "rhat_max", "rhat_q99", "ess_bulk_min",
            "ess_bulk_q01", "n_contour_values")
    return {"nuts": {k: d_nuts[k] for k in keep if k in d_nuts}, "nuts_settings": d_nuts["settings"],
            "interval_agreement": cont["inside"], "interval_agreement_q05": cont["inside_q05"],
            "svi_over_nuts_interval_width": cont["width_ratio"], "predictive_agreement": pred,
            **({"variance_ratio": d_nuts["variance_ratio"]} if "variance_ratio" in d_nuts else {})}


def prototype_coverage_take(fs: FeatureSet, truth: dict, post, test: list[int], *, key, num_draws: int = 200) -> dict:
    """Share of the embedded corpus's known prototype deltas inside the take model's 90 % intervals.

    For every test expressive take, the draws minus the neutral input against the noise-free prototype
    (style − neutral) of that take (:func:`~bayes_sfc.evaluation.sbc.prototype_draws_take`): of the contour
    mean (``kind="mean"``: no sentence or take effects; the groups' keys), of the expected take of the line
    (``"line"``: a fresh sentence × style effect, the interval a prototype of a new sentence belongs in;
    ``line``) and of a whole new take (``take``).
    """
    kinds = ("mean", "line", "take")
    inside = {kind: {name: [] for name, _, _ in post.layout.groups} for kind in kinds}
    takes = set()
    for _, k, kind, name, d, proto in prototype_draws_take(fs, truth, post, test, key=key, kinds=kinds,
                                                           num_draws=num_draws):
        lo, hi = np.quantile(d, [0.05, 0.95], axis=0)
        ok = np.isfinite(proto) & np.isfinite(lo)
        inside[kind][name].append(((proto >= lo) & (proto <= hi))[ok])
        takes.add(k)
    share = {kind: {g: float(np.concatenate(v).mean()) if v else None for g, v in inside[kind].items()}
             for kind in kinds}
    return {"n_takes": len(takes), **share["mean"], "line": share["line"], "take": share["take"]}


#: each acoustic take-level sd's unit from the take data's output scales (f0 st, C, energy dB; the range gain has none)
_SD_UNIT = {**{n: (lambda sc: sc[0]) for n in ("resid_f0_20", "resid_f0_50", "resid_f0_80", "take_f0_offset",
                                                "take_f0_slope")},
            "resid_log1p_C": lambda sc: sc[3], "take_tempo": lambda sc: sc[3],
            "resid_energy": lambda sc: sc[4], "take_energy_offset": lambda sc: sc[4], "take_f0_range": lambda sc: 1.0}


def noise_recovery(post, noise: dict) -> dict:
    """The take model's posterior of the take-noise sds (median over actors, styles and draws) beside the truth."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp

    sd = np.stack([np.asarray(derived({k: jnp.asarray(v[i]) for k, v in post.draws.items()
                                       if not k.startswith("theta_")}, post.config)["sd"])
                   for i in range(post.num_draws)])                       # (S, A, S_styles, n_sd)
    names = post.layout.sd_names
    sd = sd * np.array([_SD_UNIT[n](post.scale) for n in names]) * residual_sd_factor(post.config)   # t scale → sd
    med = np.median(sd, axis=(1, 2))
    q = {n: [float(np.quantile(med[:, j], 0.05)), float(np.median(med[:, j])), float(np.quantile(med[:, j], 0.95))]
         for j, n in enumerate(names)}
    truth = {"take_f0_offset": noise.get("melody_take_sd"), "resid_f0_50": noise.get("melody_point_sd"),
             "resid_log1p_C": noise.get("rhythm_sd"), "resid_energy": noise.get("energy_sd")}
    return {"posterior_5_50_95": q, "truth": truth,
            "note": "the range gain take_f0_range is unitless (a gain on the neutral's own contour); the truth is "
                    "the noise the generator added, before PSOLA and re-measurement add their own"}


#: the order of the markdown's rows: a section kept from the report's JSON (``--only``) comes back with its keys
#: sorted (io.json_text), a section just built in the order it was made
ROW_ORDER = ("melody", "rhythm", "energy", "take", "previous", "f0_mean", "f0_sd", "f0_slope", "energy_mean",
             "energy_sd", "f0_jump_rms", "duration_s", "rate_syl_per_s")


def in_order(d: dict) -> list:
    """``d``'s items in :data:`ROW_ORDER` (keys it lacks last, in their own order)."""
    return sorted(d.items(), key=lambda kv: ROW_ORDER.index(kv[0]) if kv[0] in ROW_ORDER else len(ROW_ORDER))


def comparison_markdown(r: dict, title: str) -> list[str]:
    sc = r["scores"]
    names = [(k, lbl) for k, lbl in PREDICTORS if any(f"rmse_{k}" in v for v in sc.values())]
    L = [f"### {title} ({r['n_takes']} held-out expressive takes)", "",
         "RMSE of the point prediction on the same held-out values (f0 st over measured points, C, energy dB); "
         "the last column is the take model's ratio to the best of the simple anchors and the regularised baseline:", "",
         "| group | n | " + " | ".join(lbl for _, lbl in names) + " | take / best anchor |",
         "|---|---|" + "---|" * len(names) + "---|"]
    for g, v in in_order(sc):
        # a report read back from its JSON has null where NaN was written (io.json_text)
        anchors = [_num(v.get(f"rmse_{k}")) for k in ("constant", "neutral_shift", "baseline_wd1e-2")]
        best = min((x for x in anchors if np.isfinite(x)), default=float("nan"))
        L.append(f"| {g} | {v['n_values']} | " + " | ".join(_fmt(v.get(f"rmse_{k}")) for k, _ in names)
                 + f" | {_fmt(_num(v.get('rmse_take')) / best if best else float('nan'))} |")
    L += ["", "Distributional scores of the predictive takes (CRPS, energy score: lower is better) and interval "
          "coverage of syllable values and of utterance means (in brackets: 95 % bootstrap interval, resampling "
          "lines, an actor's sentence):", "",
          "| group | model | CRPS | energy score | cov50 | cov90 | utterance cov50 | utterance cov90 |",
          "|---|---|---|---|---|---|---|---|"]
    for g, v in in_order(sc):
        for m in ("previous", "take"):
            if f"crps_{m}" in v:
                L.append(f"| {g} | {m} | {_fmt(v[f'crps_{m}'])} | {_fmt(v[f'energy_score_{m}'])} | "
                         f"{_fmt(v[f'coverage50_{m}'], 2)} | {_fmt(v[f'coverage90_{m}'], 2)} | "
                         f"{_utt(v, 50, m)} | {_utt(v, 90, m)} |")
    t = r["timing"]
    if t.get("baseline_fit_s"):
        tk, bl = np.mean(t["take_fit_s"][1:] or t["take_fit_s"]), np.mean(t["baseline_fit_s"])
        L += ["", f"Fit time per fold (after the first, which compiles): take model {tk:.1f} s, previous model "
              f"{np.mean(t['previous_fit_s']):.1f} s, baseline {bl:.1f} s: **take / baseline = {tk / bl:.1f}**."]
    return L + [""]


def _utt(v: dict, level: int, model: str) -> str:
    """An utterance coverage with its bootstrap interval by line, where the scores have one."""
    iv = v.get(f"utt_coverage{level}_{model}_interval")
    ci = f" [{_fmt(iv[0], 2)}, {_fmt(iv[1], 2)}]" if iv else ""
    return _fmt(v[f"utt_coverage{level}_{model}"], 2) + ci


def ppc_markdown(r: dict) -> list[str]:
    L = ["Posterior predictive checks on the held-out takes (mean of the real statistic, mean of the model's "
         "predictive takes, ratio, share of takes whose real value is inside the model's 90 % predictive interval; "
         "spread: a take's predictive sd of the statistic against the real value's RMS distance from the predictive "
         "median, about 1 when calibrated, above 1 when the predictive takes vary more than the real ones miss by; "
         "`f0_slope`: st per utterance, the listener's statistic):", "",
         "| statistic | model | real | model | ratio | inside 90 % | predictive sd | real error (rms) | spread ratio |",
         "|---|---|---|---|---|---|---|---|---|"]
    for m, p in in_order(r["ppc"]):
        for s, v in in_order(p):
            if s in ("diversity", "tails"):
                continue
            L.append(f"| {s} | {m} | {_fmt(v['real'])} | {_fmt(v['model'])} | {_fmt(v['ratio'], 2)} | "
                     f"{_fmt(v['inside_90'], 2)} | {_fmt(v.get('predictive_sd'))} | {_fmt(v.get('real_error_rms'))} | "
                     f"{_fmt(v.get('sd_over_error'), 2)} |")
    L += ["", "Diversity of 5 variants (mean pairwise RMS) against the spread of real repeated takes of the training "
          "sentences (the take model's variants are repeated takes of one line: they share its line-level part, "
          "`models/take_repeats.py`; the previous model's are independent draws):", "", "| group | model | variants | real repeated takes | ratio |", "|---|---|---|---|---|"]
    for m, p in in_order(r["ppc"]):
        for g in ("melody", "rhythm", "energy"):
            d = p["diversity"][g]
            L.append(f"| {g} | {m} | {_fmt(d['model'])} | {_fmt(d['real_repeated_takes'])} | {_fmt(d['ratio'], 2)} |")
    return L + tails_markdown(r)


def tails_markdown(r: dict) -> list[str]:
    """The PPC's tails table (:func:`bayes_sfc.evaluation.take_eval.tail_checks`), empty without one."""
    L: list[str] = []
    if any("tails" in p for _, p in in_order(r["ppc"])):
        L += ["", "Tails of the predictive takes: the real range is the largest deviation of a real training take from "
              "its (actor, style) mean; deviations of held-out takes are from the median of their predictive draws "
              "(shares beyond the range; 95th percentiles of the absolute deviations; log tempo = log of the duration "
              "over its neutral-based expectation):", "",
              "| statistic | model | real range | model beyond | real beyond | model q95 | real q95 | ratio |",
              "|---|---|---|---|---|---|---|---|"]
        for m, p in in_order(r["ppc"]):
            for s, v in in_order(p.get("tails", {})):
                L.append(f"| {s} | {m} | {_fmt(v['limit'], 2)} | {_fmt(v['model_beyond'])} | {_fmt(v['real_beyond'])} | "
                         f"{_fmt(v['model_q95'], 2)} | {_fmt(v['real_q95'], 2)} | {_fmt(v['q95_ratio'], 2)} |")
    return L + [""]


def nuts_markdown(n: dict) -> list[str]:
    d = n["nuts"]
    s = n["nuts_settings"]
    return ["### NUTS on the full set (output layer and take effects integrated out)", "",
            f"{s['num_warmup']} + {s['num_samples']} draws × {s['num_chains']} chains, max tree depth "
            f"{s['max_tree_depth']}, {n['n_takes']} takes: {n['nuts_wall_s']:.0f} s (**{n['nuts_over_svi']:.1f}× the "
            f"SVI fit**, {n['svi_wall_s']:.0f} s); divergences {d.get('divergences')}; mean leapfrog steps "
            f"{_fmt(d.get('mean_steps'), 1)} (max {d.get('max_steps')}, {100 * d.get('at_max_depth', float('nan')):.0f} % "
            f"at the maximum depth); over {d.get('n_contour_values')} predicted contour values: worst r-hat "
            f"{_fmt(d.get('rhat_max'))} (99th percentile {_fmt(d.get('rhat_q99'))}), min bulk ESS "
            f"{_fmt(d.get('ess_bulk_min'), 0)} (1st percentile {_fmt(d.get('ess_bulk_q01'), 0)}).", "",
            f"SVI against NUTS: {100 * n['interval_agreement']:.1f} % of NUTS's draws of the predicted contours fall "
            f"inside SVI's 90 % intervals (5th percentile over values {100 * n['interval_agreement_q05']:.1f} %); "
            f"SVI's intervals are {n['svi_over_nuts_interval_width']:.2f}× as wide as NUTS's.", "",
            *_predictive_lines(n), *_variance_lines(n), *_psis_lines(n)]


def _psis_lines(n: dict) -> list[str]:
    p = n.get("psis")
    if not p:
        return []
    verdict = ("below" if p["k_hat"] <= PARETO_K_LIMIT else "above")
    return [f"Pareto-smoothed importance sampling's check of the SVI fit (Yao et al. 2018; {p['n']} guide draws of "
            f"log p(data, z) − log q(z), the whole model, hidden layer included): Pareto k̂ = {p['k_hat']:.2f}, "
            f"{verdict} the {PARETO_K_LIMIT} past which importance weights cannot repair the guide; the weights' "
            f"ESS {p['ess']:.1f} of {p['n']}.", ""]


#: what the sites of the take model's NUTS posterior are (its variance table, :func:`_variance_lines`)
SITE_NOTES = {"c0": "global offsets", "g0": "global gains", "V0": "global hidden-unit weights",
              "tau_raw": "pooling sds of the output layer", "ls_mu": "global log-sds",
              "ls_tau_raw": "sds of the log-sd hierarchy", "ls_eta": "style log-sds",
              "ls_eps": "actor × style log-sds", "phi_raw": "AR(1) coefficients", "L3": "f0 points' correlation"}


def _variance_lines(n: dict) -> list[str]:
    v = n.get("variance_ratio")
    if not v:
        return []
    L = ["NUTS's posterior variance over SVI's, per unconstrained coordinate (both given the hidden layer NUTS "
         "holds; SVI's from the covariance of its draws NUTS runs under): above 1 where SVI's posterior is too "
         "narrow.", "", "| site | what | coordinates | median | min | max |", "|---|---|---|---|---|---|"]
    for site, r in v.items():
        what = SITE_NOTES.get(site, "Student-t weights" if site.startswith("tail_") else "")
        L.append(f"| {site} | {what} | {r['n']} | {r['median']:.2f} | {r['min']:.2f} | {r['max']:.2f} |")
    return L + [""]


def _predictive_lines(n: dict) -> list[str]:
    p = n.get("predictive_agreement")
    if not p:
        return []
    cfg, opts = n.get("config", {}), n.get("nuts_options", {})
    return [f"Posterior predictive takes ({p['n_values']} real values): {100 * p['inside']:.1f} % of NUTS's "
            f"predictive draws fall inside SVI's 90 % predictive intervals (5th percentile over values "
            f"{100 * p['inside_q05']:.1f} %; target 90 ± 2); SVI's are {p['width_ratio']:.2f}× as wide. The 90 % "
            f"predictive intervals hold {100 * p['svi_covers_real']:.1f} % (SVI) and {100 * p['nuts_covers_real']:.1f} % "
            f"(NUTS) of the real training values.", "",
            f"Model and sampler settings of both fits: {_settings_text(cfg)}; NUTS {_settings_text(opts)}.", ""]


def _settings_text(d: dict) -> str:
    """``k=v, …`` in name order, a sequence as ``[a, b]``: a fresh run and its JSON (keys sorted, tuples as
    lists) render alike."""
    def plain(v):
        return "[" + ", ".join(str(x) for x in v) + "]" if isinstance(v, (list, tuple)) else str(v)

    return ", ".join(f"{k}={plain(v)}" for k, v in sorted(d.items()))


def prototype_markdown(p: dict, noise: dict) -> list[str]:
    L = ["### Embedded corpus: known truth", "",
         f"Known prototypes (style − neutral, noise-free) inside the take model's 90 % intervals (minus the neutral "
         f"input), on {p['n_takes']} held-out takes:", "",
         "| interval | melody | rhythm | energy |", "|---|---|---|---|"]
    for what, q in (("contour mean (no sentence or take effects)", p),
                    ("expected take of the line (a fresh sentence × style effect): the target's", p.get("line")),
                    ("whole new take", p.get("take"))):
        if q:
            L.append(f"| {what} | {_fmt(q['melody'], 2)} | {_fmt(q['rhythm'], 2)} | {_fmt(q['energy'], 2)} |")
    L += ["", "A prototype of a held-out sentence is what that sentence's takes average to; a new sentence's "
              "own part of it is the sentence × style effect, so the line's interval is the one it belongs in.", "",
          "Take-noise scales (posterior median over actors and styles; 5 / 50 / 95 % over draws) beside the noise "
         "the generator added:", "", "| sd | posterior 5 % | 50 % | 95 % | added by the generator |", "|---|---|---|---|---|"]
    for name, q in sorted(noise["posterior_5_50_95"].items()):     # the order of a fresh run and of its JSON
        t = noise["truth"].get(name)
        L.append(f"| {name} | {_fmt(q[0])} | {_fmt(q[1])} | {_fmt(q[2])} | {_fmt(t) if t is not None else ''} |")
    return L + ["", f"({noise['note']}.)", ""]
