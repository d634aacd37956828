"""f0 offsets from neutral of ``convert --intensity`` and ``--blend`` (issue 12, item 4), in one run.

For one neutral take (the embedded corpus's take closest to 3 s by default) and
a model, prints the f0 offset from the neutral input (mean over syllables and
the three points, semitones) of

- the take model's contour mean (posterior mean over ``--draws`` draws) and
- the variants' targets (``--samples`` variants, mean over them ± sd),

at intensity 0 / 0.5 / 1 / 1.5 for ``--style``, and of a blend of ``--style``
and ``--other`` (``--weight``), with both styles at intensity 1.  The same seed
is used for all of them, so they share their posterior draws and random numbers.

Usage::

    python benchmarks/control_offsets.py --model MODEL [--style doubtful] [--other ironic] [--weight 0.6]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_convert import neutral_take, take_files  # noqa: E402


def offsets(model, inp, *, style, blend=None, intensity=1.0, samples=20, draws=200, seed=0) -> dict:
    """Mean-contour and variant f0 offsets (st) from the neutral input's stylised f0."""
    import jax

    from bayes_sfc.models.take_posterior import predict_take
    from bayes_sfc.synthesis.convert import neutral_take_input
    from bayes_sfc.synthesis.variants import sample_variants

    neutral = neutral_take_input(inp, model)
    ok = np.isfinite(inp.f0_st)
    m = predict_take(model.take, neutral, actor=None, style=None if blend else style, key=jax.random.PRNGKey(seed),
                     kind="mean", num_draws=draws, intensity=intensity, blend=blend)[:, :, :3].mean(0)
    vs = sample_variants(model, inp.utt.n_syllables, style=None if blend else style, n_variants=samples, seed=seed,
                         neutral=neutral, intensity=intensity, blend=blend)
    v = np.array([float(np.mean((x.contours["melody"] - inp.f0_st)[ok])) for x in vs])
    return {"mean": float(np.mean((m - inp.f0_st)[ok])), "variants": float(v.mean()), "variants_sd": float(v.std())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", required=True)
    ap.add_argument("--style", default="doubtful")
    ap.add_argument("--other", default="ironic")
    ap.add_argument("--weight", type=float, default=0.6, help="weight of --style in the blend")
    ap.add_argument("--samples", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)

    import tempfile

    from bayes_sfc.models.store import load_model
    from bayes_sfc.sources import open_corpus
    from bayes_sfc.synthesis.convert import load_neutral

    model = load_model(a.model)
    take = neutral_take(open_corpus("synthetic:0"))
    with tempfile.TemporaryDirectory() as d:
        wav, tg = take_files(take, d)
        inp = load_neutral(wav, tg)
    print(f"line {take.id} ({inp.utt.n_syllables} syllables); f0 offset from the neutral input, st "
          f"(mean over syllables and points); contour mean over 200 draws; {a.samples} variants, seed {a.seed}")
    rows = [(f"{a.style} intensity {x:g}", dict(style=a.style, intensity=x)) for x in (0.0, 0.5, 1.0, 1.5)]
    rows.append((f"{a.other} intensity 1", dict(style=a.other)))
    blend = {a.style: a.weight, a.other: 1 - a.weight}
    rows.append((f"blend {a.style}:{a.weight:g},{a.other}:{1 - a.weight:g}", dict(style=None, blend=blend)))
    rows.append((f"blend {a.style}:{a.weight:g},{a.other}:{1 - a.weight:g} at intensity 0.5",
                 dict(style=None, blend=blend, intensity=0.5)))
    for label, kw in rows:
        o = offsets(model, inp, samples=a.samples, seed=a.seed, **kw)
        print(f"  {label:<46} mean contour {o['mean']:+6.2f}   variants {o['variants']:+6.2f} ± {o['variants_sd']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
