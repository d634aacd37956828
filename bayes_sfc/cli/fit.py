"""``bayes-sfc fit FEATURES --out MODEL [--method svi|nuts] [--seed S]``."""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

from ..errors import InputError
from .options import add_deprecated_alias, add_force, add_number, add_quiet, add_seed


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("features", metavar="FEATURES", help="feature-set folder written by `bayes-sfc extract`")
    p.add_argument("--out", required=True, metavar="MODEL", help="output model folder")
    p.add_argument("--method", choices=("svi", "nuts"), default="svi", help="inference (default svi; nuts is the slow reference)")
    add_number(p, "fit", "--steps", default=3000, help="SVI steps of the ramps-only generators (default 3000)")
    add_number(p, "fit", "--take-steps", default=1000,
               help="SVI steps of the take model, its step size decaying 0.03 -> 0.003 (default 1000)")
    add_number(p, "fit", "--draws", default=400, help="posterior draws kept from SVI (default 400)")
    add_number(p, "fit", "--warmup", default=300, help="NUTS warm-up draws per chain (default 300)")
    add_number(p, "fit", "--nuts-samples", default=300, help="NUTS draws per chain (default 300)")
    add_deprecated_alias(p, "fit", "--samples", "--nuts-samples")       # until the next release
    add_number(p, "fit", "--hidden", default=17, help="hidden logistic units of the ramps-only generators (default 17)")
    p.add_argument("--inputs", choices=("neutral", "ramps"), default="neutral",
                   help="neutral (default): also fit the take model, whose generators read the neutral take "
                        "being converted; ramps: the article's ramps-only generators alone")
    add_number(p, "fit", "--take-hidden", default=8, help="hidden logistic units of the take model (default 8)")
    p.add_argument("--take-student", default=None, metavar="GROUPS",
                   help="feature groups (melody, rhythm, energy; comma-separated, or none) whose take-model residual "
                        "is Student-t, nu = 10 (default rhythm)")
    p.add_argument("--take-student-take", default=None, metavar="GROUPS",
                   help="feature groups (melody, rhythm, energy; comma-separated, or none) whose take-model residual "
                        "scale varies per take, Student-t over takes with nu = 10 (default melody)")
    p.add_argument("--take-position-slope", action="store_true",
                   help="give each style of the take model its own linear slope over the utterance (an output-layer "
                        "column beside the hidden units; off by default, see bayes_sfc.models.take)")
    p.add_argument("--take-point-corr", choices=("style", "global"), default="style",
                   help="the take model's residual correlation of the three f0 points: one per style (default) or "
                        "one for all styles (the model before stop 33)")
    p.add_argument("--take-slope", choices=("take", "none"), default="take",
                   help="the take model's f0 slope over the utterance per take: a take-level random effect (default) "
                        "or none (the model before stop 34)")
    p.add_argument("--prior", choices=("hierarchical", "independent"), default="hierarchical",
                   help="prior over (actor, style) generators (default hierarchical)")
    p.add_argument("--hold-out", default=None, metavar="S1,S2,...",
                   help="sentence ids to leave out of the fit (for `bayes-sfc evaluate`)")
    add_seed(p)
    add_force(p)
    add_quiet(p)


def run(args) -> int:
    # lazy: --help imports every command module (cli/main.py); the library loads when the command runs
    from ..features.featureset import load_features
    from ..inference.fit import DiagnosticsWarning, fit_model
    from ..io import check_output
    from ..models.store import save_model

    config = fit_config(args)            # options first: a bad one costs no loading
    out = check_output(args.out, force=args.force)
    fs = load_features(args.features)
    utterances = None
    if args.hold_out:
        held = [x.strip() for x in args.hold_out.split(",") if x.strip()]
        if not held:
            raise InputError(None, f"--hold-out names no sentence ({args.hold_out!r})")
        nameless = [u.get("id", f"#{k}") for k, u in enumerate(fs.utterances) if not u.get("sentence")]
        if nameless:
            raise InputError(args.features, f"--hold-out needs the sentence of every take, but {len(nameless)} "
                                            f"take(s) have none (first: {nameless[0]})")
        sents = sorted({u["sentence"] for u in fs.utterances})
        unknown = [x for x in held if x not in sents]
        if unknown:
            raise InputError(args.features, f"--hold-out: unknown sentence(s) {', '.join(unknown)}; "
                                            f"known: {', '.join(sents)}")
        utterances = [k for k, u in enumerate(fs.utterances) if u["sentence"] not in held]
        if not utterances:
            raise InputError(args.features, "--hold-out leaves no sentence to fit on")
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DiagnosticsWarning)
        model = fit_model(fs, seed=args.seed, fit=config, progress=not args.quiet,
                          features_path=Path(args.features).resolve(), utterances=utterances)
    save_model(model, out, force=args.force)
    print(summary(model))
    for w in caught:
        if issubclass(w.category, DiagnosticsWarning):
            print(f"WARNING: {w.message}")
    print(f"wrote {out} in {time.perf_counter() - t0:.1f} s")
    return 0


def fit_config(args):
    """The :class:`~bayes_sfc.inference.fit.FitConfig` of ``bayes-sfc fit``'s options."""
    # lazy: --help imports every command module (cli/main.py); the library loads when the command runs
    from ..inference.fit import FitConfig
    from ..models.generators import GeneratorConfig
    from ..models.take import TakeConfig, tail_sites

    take = TakeConfig(hidden=args.take_hidden, position_slope=bool(getattr(args, "take_position_slope", False)),
                      corr_by_style=getattr(args, "take_point_corr", "style") == "style",
                      take_slope=getattr(args, "take_slope", "take") == "take")
    for option, field in (("take_student", "student"), ("take_student_take", "student_take")):
        value = getattr(args, option, None)
        if value is None:
            continue
        names = () if value.strip() == "none" else tuple(g.strip() for g in value.split(",") if g.strip())
        take = take._replace(**{field: names})
        try:
            tail_sites(take)
        except ValueError as e:
            raise InputError(None, f"--{option.replace('_', '-')}: {e}") from None
    return FitConfig(method=args.method, steps=args.steps, num_draws=args.draws, num_warmup=args.warmup,
                     num_samples=args.nuts_samples, generator=GeneratorConfig(hidden=args.hidden, prior=args.prior),
                     inputs=args.inputs, take=take, take_steps=args.take_steps)


def summary(model) -> str:
    g = model.generators
    inf = g.inference
    d = inf["diagnostics"]
    lines = [f"generators: {len(g.group_keys)} (actor, style) groups x {len(g.groups)} feature groups "
             f"({', '.join(s.name for s in g.groups)}), {g.config.hidden} hidden units, {g.config.prior} prior, "
             f"{g.num_draws} posterior draws by {inf['settings']['method']}"]
    t = {"compile_s": float("nan"), "run_s": float("nan"), "wall_s": float("nan"), **inf.get("timing", {})}
    if d["method"] == "svi":
        lines.append(f"  SVI: compile {t['compile_s']:.1f} s, {inf['settings']['steps']} steps {t['run_s']:.1f} s, "
                     f"final loss {d['final_loss']:.1f}, loss change over last 40% {100 * d['relative_change_last_40pct']:.2f}%")
    else:
        lines.append(f"  NUTS: {t['wall_s']:.1f} s, divergences {d['divergences']}/{d['draws']}, worst predictive r-hat "
                     f"{d['predictive_rhat_max']:.3f}, min predictive ESS {d['predictive_ess_bulk_min']:.0f}")
    if model.take is not None:
        t = model.take
        ti = t.inference
        what = (f"final loss {model.meta['take'].get('final_loss', float('nan')):.1f}" if ti.get("method") == "svi"
                else f"divergences {ti.get('divergences')}, worst contour r-hat {ti.get('rhat_max', float('nan')):.3f}, "
                     f"min bulk ESS {ti.get('ess_bulk_min', float('nan')):.0f}")
        lines.append(f"take model (reads the neutral take): {len(t.styles)} styles x {len(t.actors)} actors, "
                     f"{model.meta['take']['n_takes']} takes, {t.config.hidden} hidden units, {t.num_draws} draws by "
                     f"{ti.get('method')}, {what}")
        if model.meta["take"]["dropped_no_neutral"]:
            lines.append(f"  left out (no neutral take of the same actor and sentence): "
                         f"{', '.join(model.meta['take']['dropped_no_neutral'])}")
    elif model.meta.get("take", {}).get("fitted") is False:
        lines.append(f"take model not fitted: {model.meta['take']['reason']}")
    if "gv" in model.meta:
        m = model.meta["gv"]
        lines.append(f"  GV posterior (NUTS): {m.get('wall_s', float('nan')):.1f} s, divergences {m['divergences']}, "
                     f"worst r-hat {m['rhat_mu_max']:.3f}")
    if "baseline" in model.meta:
        i = model.meta["baseline"]["info"]
        lines.append(f"  baseline: compile {i.get('compile_s', float('nan')):.1f} s, run {i.get('run_s', float('nan')):.1f} s")
    return "\n".join(lines)
