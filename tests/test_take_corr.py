"""The take model's residual correlation of the three f0 points, one per style (``TakeConfig.corr_by_style``)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from test_take_model import take_featureset  # noqa: E402

from bayes_sfc.models.take import TakeConfig  # noqa: E402
from bayes_sfc.models.take_data import build_take_data  # noqa: E402

#: the sad takes' melody residual: 0.1 st shared by a syllable's three points, 0.5 st each point's own (points
#: correlated at 0.04); the happy takes keep the fixture's 0.5 shared and 0.1 own (0.96).  Same sd, 0.51 st.
POINT_NOISE = {"sad": (0.1, 0.5)}
POINT_SD = float(np.hypot(0.1, 0.5))


def _corr(L):
    C = L @ np.swapaxes(L, -1, -2)
    return np.median(C, axis=0)


@pytest.fixture(scope="module")
def fits():
    """The same takes fitted with one correlation per style and with one for all styles."""
    import jax

    from bayes_sfc.inference.take_fit import fit_take

    td = build_take_data(take_featureset(n_sentences=6, point_noise=POINT_NOISE))
    out = {}
    for by_style in (True, False):
        post, _ = fit_take(td, key=jax.random.PRNGKey(0), config=TakeConfig(hidden=3, corr_by_style=by_style),
                           steps=800, num_draws=100)
        out[by_style] = post
    return out


def test_each_style_gets_its_own_point_correlation(fits):
    post = fits[True]
    L = post.draws["L3"]
    assert L.shape[1:] == (len(post.styles), 3, 3)
    C = {s: _corr(L[:, i]) for i, s in enumerate(post.styles)}
    assert C["happy"][0, 2] > 0.8 and C["sad"][0, 2] < 0.4, C
    assert post.draws["L3"].shape == fits[True].draws["L3"].shape and fits[False].draws["L3"].shape[1:] == (3, 3)


def test_a_shared_correlation_inflates_the_residual_sd_of_the_style_it_does_not_fit(fits):
    """With one correlation for both styles, the sad takes' within-syllable contrasts are covered by a larger
    residual sd; with one per style the sd is near the truth."""
    from bayes_sfc.models.take import derived

    def sad_f0_sd(post):
        s = post.styles.index("sad")
        sd = np.stack([derived({k: np.asarray(v[i]) for k, v in post.draws.items()}, post.config, xp=np)["sd"]
                       for i in range(post.num_draws)])
        return float(np.median(sd[:, :, s, :3]) * post.scale[0])       # st

    own, shared = sad_f0_sd(fits[True]), sad_f0_sd(fits[False])
    assert abs(own - POINT_SD) < 0.15 * POINT_SD, own
    assert shared > 1.2 * own, (shared, own)


def test_a_blend_uses_the_weighted_mean_of_the_styles_correlations(fits):
    """A prediction's bucket carries the blend's correlation: the weighted mean of the styles' (a correlation
    matrix), and nothing when the model has one correlation."""
    from bayes_sfc.models.take import derived
    from bayes_sfc.models.take_posterior import _blended_corr

    post = fits[True]
    draw = {k: np.asarray(v[0]) for k, v in post.draws.items() if not k.startswith("theta") and k != "take_share"}
    p = derived(draw, post.config, xp=np)
    C = p["L3"] @ np.swapaxes(p["L3"], -1, -2)
    w = np.array([0.25, 0.75, 0.0])[:len(post.styles)]
    got = _blended_corr(p, post.config, w, np)["C3"][0]
    assert np.allclose(got, np.einsum("s,sij->ij", w, C)) and np.allclose(np.diag(got), 1.0, atol=1e-5)
    assert _blended_corr(derived({k: np.asarray(v[0]) for k, v in fits[False].draws.items()
                                  if not k.startswith("theta") and k != "take_share"}, fits[False].config, xp=np),
                         fits[False].config, w, np) == {}
