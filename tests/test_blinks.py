"""Blinks: prototype, insertion/removal, detection (embedded corpus, simulations, FACEGOOD), IBI posterior."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from bayes_sfc.features.blinks import (blink_statistics, detect_blinks, detection_levels, eyelid_signal,
                                       pooled_blink_statistics)
from bayes_sfc.models.blinks import (BlinkTake, blink_ppc, blinks_from_arrays, blinks_to_arrays, fit_blink_posterior,
                                     sample_blink_onsets, simulate_blink_counts)
from bayes_sfc.synthesis.blinks import (BLINK_CLOSING, BLINK_DURATION, blink_intervals, insert_blinks,
                                        prototype_blink, remove_blinks)
from bayes_sfc.synthetic.motion import draw_blinks, frame_times, take_motion
from bayes_sfc.synthetic.prototypes import MOTION_CHANNELS

FRAME = 1 / 30
# tests run short chains on purpose (speed); test_short_chains_warn checks the warning itself
pytestmark = pytest.mark.filterwarnings("ignore:.*autocorrelation times:RuntimeWarning")


# --------------------------------------------------------------------------- prototype / insert / remove

def test_prototype_shape():
    tau = np.linspace(-0.1, 0.7, 8001)
    c = prototype_blink(tau)
    assert BLINK_DURATION == 0.6 and BLINK_CLOSING == pytest.approx(0.1)
    assert c.max() == pytest.approx(1.0) and tau[np.argmax(c)] == pytest.approx(BLINK_CLOSING, abs=1e-3)
    assert np.all(c[(tau < 0) | (tau > BLINK_DURATION)] == 0)
    assert np.all(c >= 0) and np.all(c <= 1)
    # fast close, slower open: time from 10 % to 90 % closure vs 90 % back to 10 %
    up = tau[(c >= 0.1) & (tau < BLINK_CLOSING)]
    down = tau[(c >= 0.1) & (tau > BLINK_CLOSING)]
    assert (down.max() - BLINK_CLOSING) > 3 * (BLINK_CLOSING - up.min())


def _base(t, seed=0):
    rng = np.random.default_rng(seed)
    base = np.full((t.size, len(MOTION_CHANNELS)), 0.06)
    base[:, MOTION_CHANNELS.index("eyeBlinkLeft")] += 0.05 * np.sin(2 * np.pi * t / 4.0)
    base[:, MOTION_CHANNELS.index("eyeBlinkRight")] += 0.05 * np.sin(2 * np.pi * t / 4.0 + 0.3)
    return base + 0.001 * rng.random(base.shape)


def test_insert_screen_matches_the_corpus_generator():
    t = frame_times(5.0)
    base = _base(t)
    on = np.array([0.4, 2.0, 2.35, 4.7])
    out = take_motion(t, base, blink_onsets=on)
    ix = [MOTION_CHANNELS.index("eyeBlinkLeft"), MOTION_CHANNELS.index("eyeBlinkRight")]
    mine = insert_blinks(t, np.clip(base[:, ix], 0, 1), on, combine="screen")
    assert mine.tobytes() == out[:, ix].tobytes()


def test_insert_max():
    t = frame_times(3.0)
    v = np.full(t.size, 0.3)
    out = insert_blinks(t, v, [1.0])
    assert np.all(out >= v) and out.max() == pytest.approx(1.0, abs=0.02) and np.all(out <= 1)
    assert np.array_equal(out[t < 1.0], v[t < 1.0]) and np.array_equal(out[t > 1.6], v[t > 1.6])
    half = insert_blinks(t, np.zeros(t.size), [1.0], amplitude=0.5)
    assert half.max() == pytest.approx(0.5, abs=0.01)
    assert insert_blinks(t, v[:, None].repeat(2, 1), [1.0]).shape == (t.size, 2)
    with pytest.raises(ValueError, match="combine"):
        insert_blinks(t, v, [1.0], combine="add")


def test_insert_remove_round_trip():
    t = frame_times(8.0)
    v = 0.1 + 0.02 * t  # linear: interpolation gives it back exactly
    on = np.array([0.5, 2.0, 2.4, 5.0, 7.8])
    back = remove_blinks(t, insert_blinks(t, v, on), on, BLINK_DURATION)
    inner = t < 7.8
    assert np.max(np.abs(back[inner] - v[inner])) < 1e-12
    assert np.all(back[~inner] == back[inner][-1])  # a blink cut by the end: held
    assert blink_intervals(on, 0.6) == [(0.5, 1.1), (2.0, 3.0), (5.0, 5.6), (7.8, 8.4)]
    two = np.column_stack([v, v * 0.5])
    assert remove_blinks(t, insert_blinks(t, two, on), on, 0.6).shape == two.shape
    with pytest.raises(ValueError, match="every frame"):
        remove_blinks(t, v, [-1.0], 20.0)


def test_detect_then_remove_gives_the_blink_free_track():
    t = frame_times(12.0)
    base = _base(t)
    rng = np.random.default_rng(3)
    on = draw_blinks(12.0, 2.0, 0.6, rng)
    ix = [MOTION_CHANNELS.index("eyeBlinkLeft"), MOTION_CHANNELS.index("eyeBlinkRight")]
    clean = take_motion(t, base)[:, ix]
    lids = take_motion(t, base, blink_onsets=on)[:, ix]
    b = detect_blinks(t, lids)
    assert b.onsets.size == on[on + BLINK_CLOSING <= t[-1]].size
    back = remove_blinks(t, lids, b.onsets, b.durations)
    seen = t <= t[-1] - BLINK_CLOSING  # a blink starting in the last 100 ms is not detectable
    assert np.max(np.abs(back - clean)[seen]) < 0.03
    assert np.max(np.abs(lids - clean)) > 0.8


# --------------------------------------------------------------------------- detection

def _match(true, found, tol=2 * FRAME + 1e-9):
    """Greedy one-to-one matching within ``tol``: (n matched, errors in frames)."""
    used, errs = set(), []
    for o in found:
        if true.size == 0:
            continue
        d = np.abs(true - o)
        d[list(used)] = np.inf
        k = int(np.argmin(d))
        if d[k] <= tol:
            used.add(k)
            errs.append((o - true[k]) / FRAME)
    return len(used), np.asarray(errs)


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    from bayes_sfc.synthetic import generate_corpus

    return generate_corpus(tmp_path_factory.mktemp("blinks") / "corpus", seed=0, n_sentences=2)


def test_detection_on_the_embedded_corpus(corpus):
    from bayes_sfc.corpus.motion import read_motion_csv

    truth = json.loads((corpus / "prototypes.json").read_text())["takes"]
    n_true = n_found = n_hit = 0
    errs = []
    for tid, tk in truth.items():
        m = read_motion_csv(corpus / f"{tid}.csv")
        lids = eyelid_signal(m.values, m.channels)
        b = detect_blinks(m.times, lids)
        on = np.asarray(tk["blink_onsets"], float)
        # a blink whose closure is not complete by the last frame cannot be seen
        on = on[on + BLINK_CLOSING <= m.times[-1]]
        hit, e = _match(on, b.onsets)
        n_true += on.size
        n_found += b.onsets.size
        n_hit += hit
        errs.extend(e.tolist())
    assert n_true >= 10
    assert n_hit / n_true >= 0.95 and n_hit / n_found >= 0.95
    assert np.max(np.abs(errs)) <= 1.0  # measured -0.32 .. +0.59 frames


@pytest.mark.parametrize("mean, sd, noise", [(1.8, 0.6, 0.0), (3.0, 1.0, 0.01), (1.0, 0.6, 0.005)])
def test_detection_on_long_simulated_tracks(mean, sd, noise):
    rng = np.random.default_rng(1)
    t = frame_times(300.0)
    on = draw_blinks(300.0, mean, sd, rng)
    base = 0.06 + 0.08 * (1 + np.sin(2 * np.pi * t / 7.3)) / 2 + noise * rng.standard_normal(t.size)
    lids = insert_blinks(t, np.clip(base, 0, 1), on, combine="screen")
    b = detect_blinks(t, lids)
    on = on[on + BLINK_CLOSING <= t[-1]]
    hit, e = _match(on, b.onsets)
    assert hit / on.size >= 0.99 and hit / b.onsets.size >= 0.99
    assert np.all(np.abs(e) <= 2)
    assert np.all(np.diff(b.onsets) > 0) and np.all(b.durations > 0)
    assert np.all(b.peaks[b.onsets + BLINK_CLOSING <= t[-1]] > 0.8)


def test_flat_and_noisy_tracks_have_no_blinks():
    t = frame_times(20.0)
    for v in (np.zeros(t.size), 0.2 + 0.02 * np.random.default_rng(0).standard_normal(t.size)):
        b = detect_blinks(t, v)
        assert b.onsets.size == 0 and b.durations.size == 0 and b.peaks.size == 0
    assert not detection_levels(t, np.zeros(t.size))["active"]
    # an explicit threshold
    lids = insert_blinks(t, np.zeros(t.size), [3.0, 9.0], amplitude=0.3)
    assert detect_blinks(t, lids).onsets.size == 2
    assert detect_blinks(t, lids, threshold=0.5).onsets.size == 0


def test_blink_statistics():
    s = blink_statistics([1.0, 3.0, 6.0], 60.0)
    assert s.n_blinks == 3 and s.rate_per_min == pytest.approx(3.0)
    assert s.ibi_mean == pytest.approx(2.5) and s.ibi_sd == pytest.approx(np.std([2.0, 3.0], ddof=1))
    p = pooled_blink_statistics([([1.0, 3.0], 30.0), ([0.5, 1.5, 4.5], 30.0), ([], 60.0)])
    assert p.n_blinks == 5 and p.rate_per_min == pytest.approx(2.5) and p.n_intervals == 3
    assert p.ibi_mean == pytest.approx(2.0)
    e = blink_statistics([], 10.0)
    assert e.rate_per_min == 0 and np.isnan(e.ibi_mean) and np.isnan(e.ibi_sd)


@pytest.fixture(scope="module")
def facegood_takes(shared_data):
    from bayes_sfc.corpus.facegood import read_facegood

    return read_facegood(shared_data / "facegood")


def test_facegood_has_no_blinks_and_the_model_says_so(facegood_takes):
    """Measured: the eyelid controls are 0 in every frame of the five takes -> 0 blinks/min."""
    takes = []
    for t in facegood_takes:
        lids = eyelid_signal(t.motion.values, t.motion.channels, "facegood")
        assert lids.shape == (t.motion.values.shape[0],) and not lids.any()
        b = detect_blinks(t.motion.times, lids)
        assert b.onsets.size == 0
        takes.append(BlinkTake("shirley", "speech", t.duration, b.onsets, t.id))
    stats = pooled_blink_statistics([(tk.onsets, tk.duration) for tk in takes])
    assert stats.n_blinks == 0 and stats.rate_per_min == 0.0
    fit = fit_blink_posterior(takes, first="stationary", nsteps=800, burn=200, n_draws=500, seed=0)
    # only censored data: the posterior puts the mean interval far beyond the 110 s takes' reach of the prior
    assert np.median(fit.posterior.mean_interval()) > 60
    ppc = blink_ppc(fit.posterior, takes, seed=0, n_sims=400)
    assert ppc.observed.tolist() == [0] * 5 and ppc.simulated.shape == (400, 5)
    assert np.all(ppc.quantile <= 0.5) and 0 <= ppc.p_value <= 1 and 0 <= ppc.p_total <= 1


# --------------------------------------------------------------------------- IBI posterior

def _simulated_takes(n=40, mean=3.0, sd=1.0, seed=0, actor="a", style="x"):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        T = float(rng.uniform(3, 10))
        out.append(BlinkTake(actor, style, T, draw_blinks(T, mean, sd, rng), f"{style}{i}"))
    return out


@pytest.fixture(scope="module")
def two_style_fit():
    takes = _simulated_takes(40, 3.0, 1.0, seed=0, style="x") + _simulated_takes(40, 1.8, 0.6, seed=1, style="y")
    return takes, fit_blink_posterior(takes, seed=1, nsteps=1800, burn=200)


def test_posterior_recovers_the_truth(two_style_fit):
    takes, fit = two_style_fit
    post = fit.posterior
    assert post.keys == [("a", "x"), ("a", "y")] and post.first == "renewal" and post.family == "truncnorm"
    for k, (mu, sig) in enumerate([(3.0, 1.0), (1.8, 0.6)]):
        m = post.loc[:, k]
        s = post.scale[:, k]
        assert abs(m.mean() - mu) < 3 * m.std(), (k, m.mean(), m.std())
        assert abs(s.mean() - sig) < 3 * s.std(), (k, s.mean(), s.std())
    assert np.all((fit.acceptance > 0.2) & (fit.acceptance < 0.9))
    assert fit.autocorr.shape == (2, 2) and np.all(fit.autocorr < 100) and not fit.warnings
    assert np.all(fit.n_effective > 500)
    assert fit.n_blinks.sum() == sum(tk.onsets.size for tk in takes)


def test_stationary_mode_recovers_the_truth_from_windows():
    rng = np.random.default_rng(5)
    takes = []
    for i in range(60):
        on = draw_blinks(120.0, 3.0, 1.0, rng)
        start, T = rng.uniform(10, 100), rng.uniform(3, 10)
        takes.append(BlinkTake("a", "x", T, on[(on >= start) & (on < start + T)] - start, f"w{i}"))
    fit = fit_blink_posterior(takes, first="stationary", seed=0, nsteps=1000, burn=200)
    mi = fit.posterior.mean_interval()[:, 0]
    assert abs(mi.mean() - 3.0) < 3 * mi.std(), (mi.mean(), mi.std())
    with pytest.raises(ValueError, match="first='renewal'"):
        fit_blink_posterior([tk for tk in takes if tk.onsets.size and tk.onsets[0] < 0.2] or
                            [BlinkTake("a", "x", 5.0, np.array([0.1, 2.0]))], first="renewal")


def test_lognormal_family_runs():
    takes = _simulated_takes(30, 3.0, 1.0, seed=2)
    fit = fit_blink_posterior(takes, family="lognormal", seed=0, nsteps=800, burn=200)
    mi = fit.posterior.mean_interval()[:, 0]
    assert 2.5 < mi.mean() < 3.6


def test_fit_is_reproducible():
    takes = _simulated_takes(15, seed=3)
    a = fit_blink_posterior(takes, seed=7, nsteps=600, burn=100, n_draws=300)
    b = fit_blink_posterior(takes, seed=7, nsteps=600, burn=100, n_draws=300)
    c = fit_blink_posterior(takes, seed=8, nsteps=600, burn=100, n_draws=300)
    assert a.posterior.loc.tobytes() == b.posterior.loc.tobytes()
    assert a.posterior.scale.tobytes() == b.posterior.scale.tobytes()
    assert a.posterior.loc.tobytes() != c.posterior.loc.tobytes()


def test_short_chains_warn():
    takes = _simulated_takes(10, seed=4)
    with pytest.warns(RuntimeWarning, match="autocorrelation times"):
        fit = fit_blink_posterior(takes, seed=0, nsteps=120, burn=20)
    assert fit.warnings


def test_intervals_below_the_truncation_raise():
    with pytest.raises(ValueError, match="min_interval"):
        fit_blink_posterior([BlinkTake("a", "x", 5.0, np.array([1.0, 1.1]))])
    with pytest.raises(ValueError, match="outside"):
        fit_blink_posterior([BlinkTake("a", "x", 5.0, np.array([1.0, 6.0]))])


def test_ppc_shape_and_calibration(two_style_fit):
    takes, fit = two_style_fit
    ppc = blink_ppc(fit.posterior, takes, seed=0, n_sims=300)
    N = len(takes)
    assert ppc.observed.shape == (N,) and ppc.simulated.shape == (300, N) and ppc.quantile.shape == (N,)
    assert ppc.take_ids[0] == "x0" and ppc.groups[0] == ("a", "x")
    assert np.all((ppc.quantile >= 0) & (ppc.quantile <= 1))
    assert ppc.p_value > 0.05 and ppc.p_total > 0.05  # the model is the truth here
    # mean count per take close to the predictive mean overall
    assert abs(ppc.observed.sum() - ppc.predictive_mean.sum()) < 4 * np.sqrt(ppc.predictive_mean.sum())
    again = blink_ppc(fit.posterior, takes, seed=0, n_sims=300)
    assert np.array_equal(again.simulated, ppc.simulated)


def test_sample_onsets(two_style_fit):
    _, fit = two_style_fit
    post = fit.posterior
    a = sample_blink_onsets(post, duration=30.0, group=("a", "x"), seed=3)
    b = sample_blink_onsets(post, duration=30.0, group=("a", "x"), seed=3)
    assert a.tobytes() == b.tobytes()
    assert np.all(np.diff(a) > post.min_interval) and a[0] > post.min_interval and a[-1] < 30.0
    assert sample_blink_onsets(post, duration=30.0, group=1, seed=3, draw=0).size > 0
    # the iterative sampler reproduces the posterior mean interval
    ibis = np.concatenate([np.diff(sample_blink_onsets(post, duration=120.0, group=("a", "y"), seed=s, draw=0))
                           for s in range(20)])
    assert ibis.mean() == pytest.approx(post.mean_interval()[0, 1], rel=0.05)
    st = sample_blink_onsets(post, duration=30.0, group=("a", "x"), seed=3, first="stationary")
    assert np.all(np.diff(st) > 0)
    from bayes_sfc.errors import UnknownStyleError

    with pytest.raises(UnknownStyleError, match="no blink model"):
        sample_blink_onsets(post, duration=3.0, group=("b", "x"), seed=0)
    with pytest.raises(ValueError, match="exactly one"):
        sample_blink_onsets(post, duration=3.0, group=0)


def test_sample_onsets_with_a_jax_key(two_style_fit):
    jax = pytest.importorskip("jax")
    post = two_style_fit[1].posterior
    k = jax.random.PRNGKey(4)
    a = sample_blink_onsets(post, duration=20.0, group=0, key=k)
    assert a.tobytes() == sample_blink_onsets(post, duration=20.0, group=0, key=k).tobytes()
    assert a.tobytes() != sample_blink_onsets(post, duration=20.0, group=0, key=jax.random.PRNGKey(5)).tobytes()


def test_simulated_counts_match_the_generator():
    rng = np.random.default_rng(0)
    n = simulate_blink_counts("truncnorm", 3.0, 1.0, np.full(4000, 10.0), rng, min_interval=0.3)
    ref = [draw_blinks(10.0, 3.0, 1.0, np.random.default_rng(i)).size for i in range(4000)]
    assert n.mean() == pytest.approx(np.mean(ref), abs=0.06)


def test_posterior_arrays_round_trip(tmp_path, two_style_fit):
    post = two_style_fit[1].posterior
    p = tmp_path / "blinks.npz"
    np.savez(p, **blinks_to_arrays(post))
    with np.load(p, allow_pickle=False) as d:
        back = blinks_from_arrays(d)
    assert back.loc.tobytes() == post.loc.tobytes() and back.keys == post.keys
    assert (back.family, back.first, back.min_interval) == (post.family, post.first, post.min_interval)
    bad = blinks_to_arrays(post)
    bad["blinks_scale"] = bad["blinks_scale"][:, :1]
    with pytest.raises(ValueError, match="do not fit"):
        blinks_from_arrays(bad)
    with pytest.raises(KeyError):
        blinks_from_arrays({})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.all(np.isfinite(back.mean_interval()))


@pytest.mark.parametrize("family", ["truncnorm", "lognormal"])
@pytest.mark.parametrize("first", ["renewal", "stationary"])
def test_log_posterior_equals_the_direct_sum(family, first):
    """The sufficient-statistics shortcut gives the same numbers as summing log densities."""
    from bayes_sfc.models import blinks as B

    takes = _simulated_takes(20, seed=6) + [BlinkTake("a", "x", 4.0, np.zeros(0), "empty")]
    fam = B._family(family, 0.2)
    gd = B._group_data(takes, family, first, 0.2)
    rng = np.random.default_rng(0)
    th = np.column_stack([rng.normal(1.0, 0.3, 16), rng.normal(-0.3, 0.4, 16)])
    lp = B.log_posterior(th, gd, fam, first, B.PRIORS[family])
    loc, scale = fam.natural(th[:, :1], th[:, 1:])
    (m0, s0), (m1, s1) = B.PRIORS[family]
    ref = -0.5 * ((th[:, 0] - m0) / s0) ** 2 - 0.5 * ((th[:, 1] - m1) / s1) ** 2
    ref += fam.logpdf(gd.ibis[None], loc, scale).sum(1) + fam.logsf(gd.tail[None], loc, scale).sum(1)
    if first == "renewal":
        ref += fam.logpdf(gd.first[None], loc, scale).sum(1) + fam.logsf(gd.empty[None], loc, scale).sum(1)
    else:
        lm = fam.log_mean(loc, scale)[:, 0]
        ref += (fam.logsf(gd.first[None], loc, scale).sum(1) - gd.first.size * lm
                + fam.log_int_sf(gd.empty[None], loc, scale).sum(1) - gd.empty.size * lm)
    assert np.allclose(lp, ref, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("family", ["truncnorm", "lognormal"])
def test_integrated_survival_and_mean(family):
    """∫_T^∞ S(u) du and E[X] of the families against numerical integration."""
    from scipy.integrate import quad

    from bayes_sfc.models import blinks as B

    fam = B._family(family, 0.3)
    loc, scale = (2.5, 0.9) if family == "truncnorm" else (0.9, 0.45)
    S = lambda u: float(np.exp(fam.logsf(np.array(u), loc, scale)))  # noqa: E731
    for T in (0.0, 0.2, 1.0, 3.0, 8.0):
        num = quad(S, T, 60.0, limit=200)[0]
        assert float(np.exp(fam.log_int_sf(np.array(T), loc, scale))) == pytest.approx(num, rel=1e-6)
    assert float(np.exp(fam.log_mean(np.array(loc), np.array(scale)))) == pytest.approx(quad(S, 0, 60.0)[0], rel=1e-6)


def test_actor_pooling_pulls_sparse_styles_to_the_actor():
    rich = _simulated_takes(30, 2.0, 0.6, seed=8, style="rich")
    sparse = [BlinkTake("a", "sparse", 2.0, np.zeros(0), f"s{i}") for i in range(2)]
    kw = dict(seed=0, nsteps=700, burn=200, n_draws=400)
    none = fit_blink_posterior(rich + sparse, **kw)
    pooled = fit_blink_posterior(rich + sparse, pooling="actor", **kw)
    k = pooled.posterior.keys.index(("a", "sparse"))
    assert pooled.settings["pooling"] == "actor"
    assert pooled.settings["priors"]["a/sparse"][0][0] == pytest.approx(np.log(2.0), abs=0.15)
    # without pooling the blink-free style drifts to long intervals; pooled it stays near the actor's 2 s
    m_none = np.median(none.posterior.mean_interval()[:, k])
    m_pool = np.median(pooled.posterior.mean_interval()[:, k])
    assert m_pool < m_none and m_pool < 4.0
    with pytest.raises(ValueError, match="pooling"):
        fit_blink_posterior(rich, pooling="sentence")


def test_style_pooling_gives_a_new_speaker_the_style_level():
    """pooling="style": actors of a style share a prior, and a new speaker gets the pooled style level."""
    from bayes_sfc.models.blinks import NEW_SPEAKER

    takes = (_simulated_takes(25, 2.0, 0.6, seed=5, actor="a", style="x")
             + _simulated_takes(25, 3.5, 1.0, seed=6, actor="b", style="x")
             + _simulated_takes(3, 2.0, 0.6, seed=7, actor="a", style="y"))
    fit = fit_blink_posterior(takes, seed=0, pooling="style", nsteps=900, burn=200, n_draws=400)
    post = fit.posterior
    assert (NEW_SPEAKER, "x") in post.keys and (NEW_SPEAKER, "y") in post.keys
    m = post.mean_interval().mean(0)
    ka, kb, kn = (post.group_index(g) for g in (("a", "x"), ("b", "x"), (NEW_SPEAKER, "x")))
    assert m[ka] < m[kn] < m[kb]
    # the new speaker is less certain than either actor (the actor spread is added)
    spread = np.log(post.mean_interval()).std(0)
    assert spread[kn] > max(spread[ka], spread[kb])
    assert len(sample_blink_onsets(post, duration=10.0, group=(NEW_SPEAKER, "x"), seed=1)) > 0
