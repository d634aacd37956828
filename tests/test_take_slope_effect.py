"""The take model's f0 slope per take (``TakeConfig.take_slope``): a take-level random slope over relative position."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from test_take_model import take_featureset  # noqa: E402

from bayes_sfc.models.take import ACOUSTIC, TakeConfig, layout_of  # noqa: E402
from bayes_sfc.models.take_data import build_take_data  # noqa: E402

#: the sd (st per utterance) of each simulated expressive take's own f0 slope
SLOPE_SD = 4.0


@pytest.fixture(scope="module")
def fits():
    """Takes whose f0 slopes differ from take to take, fitted with and without the take slope."""
    import jax

    from bayes_sfc.inference.take_fit import fit_take

    td = build_take_data(take_featureset(n_sentences=6, take_slope_sd=SLOPE_SD))
    return {on: fit_take(td, key=jax.random.PRNGKey(0), config=TakeConfig(hidden=3, take_slope=on), steps=800,
                         num_draws=100)[0] for on in (True, False)}


def _slope_sd(post) -> float:
    """Posterior median of the take slope's sd (st per utterance), over draws, actors and styles."""
    from bayes_sfc.models.take import derived

    sd = np.stack([derived({k: np.asarray(v[i]) for k, v in post.draws.items()}, post.config, xp=np)["sd"]
                   for i in range(post.num_draws)])
    return float(np.median(sd[..., -1]) * post.scale[0])


def test_the_slope_is_one_more_take_level_sd_of_the_acoustic_layout_only():
    lay = layout_of(TakeConfig())
    assert lay.sd_names == ACOUSTIC.sd_names + ("take_f0_slope",) and lay.slope_group == "melody"
    assert layout_of(TakeConfig(take_slope=False)) is ACOUSTIC
    assert layout_of(TakeConfig(layout="voice")).slope_group is None


def test_the_take_slope_sd_is_recovered(fits):
    post = fits[True]
    assert post.draws["ls_mu"].shape[-1] == len(ACOUSTIC.sd_names) + 1
    assert abs(_slope_sd(post) - SLOPE_SD) < 0.3 * SLOPE_SD, _slope_sd(post)


def test_new_takes_spread_their_slopes_as_the_simulated_takes_do_only_with_the_take_slope(fits):
    """The predictive takes' utterance slopes (about their own mean) spread like the simulated takes' (the
    contour's slope sd 4 st plus the residual's), and without the take slope they are too narrow."""
    import jax

    from bayes_sfc.models.take_data import neutral_reference, paired_input
    from bayes_sfc.models.take_posterior import predict_take

    fs = take_featureset(n_sentences=6, take_slope_sd=SLOPE_SD)
    ref = neutral_reference(fs)
    k = next(i for i, u in enumerate(fs.utterances) if u["style"] == "sad")
    inp, _ = paired_input(fs, k, ref)
    r = (np.arange(inp.x.shape[0]) + 0.5) / inp.x.shape[0]

    def spread(post):
        t = predict_take(post, inp, actor="a", style="sad", key=jax.random.PRNGKey(1), kind="take", num_draws=400)
        return float(np.std([np.polyfit(r, np.nanmean(x[:, :3], axis=1), 1)[0] for x in t]))

    on, off = spread(fits[True]), spread(fits[False])
    assert 0.8 * SLOPE_SD < on < 1.6 * SLOPE_SD, on
    assert off < 0.75 * on, (off, on)


@pytest.mark.parametrize(("value", "on"), [(None, True), ("take", True), ("none", False)])
def test_fit_take_slope_option(value, on):
    import argparse

    from bayes_sfc.cli.fit import add_arguments, fit_config

    p = argparse.ArgumentParser()
    add_arguments(p)
    args = p.parse_args(["features", "--out", "m"] + (["--take-slope", value] if value else []))
    assert fit_config(args).take.take_slope is on
