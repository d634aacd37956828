"""The take model's optional style slope over relative position (``TakeConfig.position_slope``)."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from test_take_model import take_featureset  # noqa: E402

from bayes_sfc.models.take import TakeConfig  # noqa: E402
from bayes_sfc.models.take_data import build_take_data, neutral_reference, paired_input  # noqa: E402

#: the simulated styles' own f0 slopes over the utterance (st), beyond the neutral's contour
SLOPES = {"happy": 0.0, "sad": -8.0}


def _slope(f0: np.ndarray) -> float:
    """Least-squares slope of the syllables' mean f0 over relative position (st per utterance)."""
    with np.errstate(all="ignore"), warnings.catch_warnings():   # a fully unvoiced syllable has no mean
        warnings.simplefilter("ignore", RuntimeWarning)
        s = np.nanmean(f0, axis=1)
    r = (np.arange(s.size) + 0.5) / s.size
    ok = np.isfinite(s)
    return float(np.polyfit(r[ok], s[ok], 1)[0])


@pytest.fixture(scope="module")
def sloped():
    """Takes whose sad style falls by 8 st over the utterance, and the take model with λ fitted to them."""
    import jax

    from bayes_sfc.inference.take_fit import fit_take

    fs = take_featureset(n_sentences=6, slopes=SLOPES)
    td = build_take_data(fs)
    post, _ = fit_take(td, key=jax.random.PRNGKey(0), config=TakeConfig(hidden=3, position_slope=True), steps=800,
                       num_draws=100)
    return fs, post


def test_the_style_slope_recovers_a_simulated_fall(sloped):
    """With λ the mean prediction of the sad takes falls as much as the takes do (within 1.5 st over the
    utterance, the mean over its takes); the slope column adds 1 to every output's block of θ and to V0."""
    import jax

    from bayes_sfc.models.take import n_theta
    from bayes_sfc.models.take_posterior import predict_take

    fs, post = sloped
    ref = neutral_reference(fs)
    diffs, reals = [], []
    for k, u in enumerate(fs.utterances):
        if u["style"] != "sad":
            continue
        inp = paired_input(fs, k, ref)[0]
        m = predict_take(post, inp, actor=u["actor"], style="sad", key=jax.random.PRNGKey(1), kind="mean",
                         num_draws=50).mean(0)
        real = np.asarray(fs.arrays["f0"][fs.utterance_slice(k)], float)
        reals.append(_slope(real))
        diffs.append(_slope(m[:, :3]) - _slope(real))
    assert np.mean(reals) < -5.0                   # the simulated fall is there
    assert abs(float(np.mean(diffs))) < 1.5, diffs
    A, J = len(post.actors), len(post.sentences)
    assert n_theta(post.config, A, J) == n_theta(post.config._replace(position_slope=False), A, J) + 1
    assert post.config.position_slope and post.draws["V0"].shape[-1] == post.config.hidden + 1


@pytest.mark.parametrize("flag", [False, True])
def test_fit_take_position_slope_option(flag):
    import argparse

    from bayes_sfc.cli.fit import add_arguments, fit_config

    p = argparse.ArgumentParser()
    add_arguments(p)
    args = p.parse_args(["features", "--out", "m"] + (["--take-position-slope"] if flag else []))
    assert fit_config(args).take.position_slope is flag


@pytest.mark.parametrize(("value", "by_style"), [(None, True), ("style", True), ("global", False)])
def test_fit_take_point_corr_option(value, by_style):
    import argparse

    from bayes_sfc.cli.fit import add_arguments, fit_config

    p = argparse.ArgumentParser()
    add_arguments(p)
    args = p.parse_args(["features", "--out", "m"] + (["--take-point-corr", value] if value else []))
    assert fit_config(args).take.corr_by_style is by_style
