"""One root key per public call, split into named subkeys (issue 14, item 5)."""

from __future__ import annotations

import warnings
from types import SimpleNamespace

import numpy as np
import pytest

from bayes_sfc.jaxconfig import configure

configure()
import jax  # noqa: E402

from bayes_sfc.seeds import (PRAAT_SEED_MAX, SEED_MAX, line_seed, numpy_rng, numpy_seed,  # noqa: E402
                             praat_key_seed, subkeys)

from simulated import simulated_featureset  # noqa: E402


def _words(k) -> list:
    return np.asarray(jax.random.key_data(k) if jax.dtypes.issubdtype(k.dtype, jax.dtypes.prng_key) else k).tolist()


def test_named_subkeys_differ_from_each_other_and_from_the_root():
    names = ("predictions", "listener", "conversions", "blinks")
    k = subkeys(7, names)
    words = [tuple(_words(k[n])) for n in names]
    assert len(set(words)) == len(names)
    assert tuple(_words(jax.random.PRNGKey(7))) not in words
    # the same root and names give the same keys; another root other keys
    assert [tuple(_words(v)) for v in subkeys(7, names).values()] == words
    assert not set(tuple(_words(v)) for v in subkeys(8, names).values()) & set(words)


def test_numpy_seed_is_deterministic_in_range_and_differs_across_keys():
    keys = subkeys(0, [f"k{i}" for i in range(50)])
    seeds = [numpy_seed(k) for k in keys.values()]
    assert seeds == [numpy_seed(k) for k in keys.values()]
    assert len(set(seeds)) == 50 and all(0 <= s <= SEED_MAX for s in seeds)
    k = keys["k0"]
    # a raw uint32 key on the host, a typed key and the JAX array give the same seed
    assert numpy_seed(np.asarray(k)) == numpy_seed(k) == numpy_seed(jax.random.wrap_key_data(k))
    # neighbouring roots give unrelated seeds
    assert numpy_seed(jax.random.PRNGKey(0)) != numpy_seed(jax.random.PRNGKey(1))
    p = [praat_key_seed(v) for v in keys.values()]
    assert all(1 <= s < PRAAT_SEED_MAX for s in p) and len(set(p)) == 50
    assert all(3 <= numpy_seed(v, low=3, high=5) < 5 for v in keys.values())
    with pytest.raises(ValueError):
        numpy_seed(k, high=SEED_MAX + 2)
    with pytest.raises(ValueError):
        numpy_seed(k, low=5, high=5)


def test_numpy_rng_is_the_stream_of_its_key():
    k = subkeys(3, ("a", "b"))
    a1, a2, b = numpy_rng(k["a"]).random(5), numpy_rng(k["a"]).random(5), numpy_rng(k["b"]).random(5)
    np.testing.assert_array_equal(a1, a2)
    assert not np.allclose(a1, b)


def test_variant_subkeys_depend_on_seed_index_and_style_only():
    from bayes_sfc.synthesis.variants import VARIANT_STREAMS, _variant_plan, variant_key, variant_subkeys

    k = variant_subkeys(4, 3)
    assert list(k) == list(VARIANT_STREAMS)
    assert len({tuple(_words(v)) for v in k.values()}) == len(VARIANT_STREAMS)
    assert _words(k["praat"]) == _words(subkeys(variant_key(4, 3), VARIANT_STREAMS)["praat"])
    assert _words(variant_subkeys(4, 3, "joy")["gv"]) != _words(k["gv"])
    # variant 3 drawn alone, or among 1 … 6: the same keys and posterior draws
    many = _variant_plan(4, None, np.arange(1, 7), n_gen=50, n_take=40)
    one = _variant_plan(4, None, np.array([3]), n_gen=50, n_take=40)
    for name, v in one.items():
        if name != "k_line":
            np.testing.assert_array_equal(v[0], many[name][2])
    # the line's key (shared by all variants of a call) is variant_key(seed, 0, label), whatever is drawn
    np.testing.assert_array_equal(one["k_line"], many["k_line"])
    np.testing.assert_array_equal(one["k_line"], np.asarray(variant_key(4, 0)))
    joy = _variant_plan(4, "joy", np.array([3]), n_gen=50, n_take=40)
    np.testing.assert_array_equal(joy["k_line"], np.asarray(variant_key(4, 0, "joy")))
    assert not np.array_equal(joy["k_line"], one["k_line"])
    np.testing.assert_array_equal(one["k_proc"][0], np.asarray(k["process"]))
    np.testing.assert_array_equal(one["k_take"][0], np.asarray(k["take"]))
    # the plan's keys are the named subkeys, not the same key twice
    assert len({tuple(np.asarray(one[n][0]).tolist()) for n in ("k_pred", "k_gv", "k_proc", "k_take")}) == 4


def test_conversion_praat_and_blink_seeds_are_per_variant():
    from bayes_sfc.synthesis.convert import _render_keys

    praat = [praat_key_seed(_render_keys(0, i)["praat"]) for i in range(1, 6)]
    assert len(set(praat)) == 5 and praat == [praat_key_seed(_render_keys(0, i)["praat"]) for i in range(1, 6)]
    assert praat_key_seed(_render_keys(1, 1)["praat"]) != praat[0]
    assert _words(_render_keys(0, 1)["blinks"]) != _words(_render_keys(0, 1)["praat"])


def test_run_heldout_gives_predictions_listener_and_conversions_their_own_streams(monkeypatch):
    import bayes_sfc.evaluation.evaluate as ev

    class Stop(Exception):
        pass

    seen: dict = {}

    def fake_predict(fs, post, baselines, test, *, key, **kw):
        seen["predictions"] = tuple(_words(key))
        return SimpleNamespace(skipped=[], no_baseline=[])

    def fake_listener(fs_train, train_src, neutral, seed):
        seen["listener"] = seed
        return None, ["joy", "anger"]

    def fake_convert(*a, seed, **kw):
        seen["conversions"] = seed
        raise Stop

    monkeypatch.setattr(ev, "heldout_split", lambda model, fs: ([0], [1, 2], ["s2"]))
    monkeypatch.setattr(ev, "predict_heldout", fake_predict)
    monkeypatch.setattr(ev, "_train_heldout_listener", fake_listener)
    monkeypatch.setattr(ev, "_listen_real", lambda *a: {})
    monkeypatch.setattr(ev, "_convert_heldout", fake_convert)
    fs = SimpleNamespace(neutral_style="neutral",
                         utterances=[{"style": "joy"}, {"style": "neutral"}, {"style": "anger"}])
    model = SimpleNamespace(generators=SimpleNamespace(styles=("neutral", "joy", "anger")), baseline=None, take=None)

    def streams(seed):
        seen.clear()
        with pytest.raises(Stop):
            ev.run_heldout(model, fs, None, seed=seed)
        return dict(seen)

    a, b, c = streams(0), streams(0), streams(1)
    assert a == b
    assert all(a[n] != c[n] for n in a)
    # three streams, none the root seed itself
    assert a["listener"] != a["conversions"] and 0 not in (a["listener"], a["conversions"])
    assert a["predictions"] != tuple(_words(jax.random.PRNGKey(0)))


def test_each_heldout_line_converts_with_its_own_seed(monkeypatch, tmp_path):
    """The held-out lines of an evaluation are converted from one root seed, each with its own: with one
    seed for all, variant i of every line would be the same draw (variant_key depends on seed, i, style)."""
    import bayes_sfc.evaluation.evaluate as ev

    seen = []

    def fake_job(model, utt, tg, style, out, kw, *, samples, seed, actor):
        seen.append((utt.id, style, seed))
        return None      # as for a style the model cannot convert to: counted, nothing collected

    monkeypatch.setattr(ev, "write_utterance_textgrid", lambda utt, path: path)
    monkeypatch.setattr(ev, "_convert_job", fake_job)
    fs = SimpleNamespace(utterances=[{"id": i, "actor": "x", "sentence": i[-1], "style": "neutral"} for i in ("a1", "a2", "a3")])
    corpus = [SimpleNamespace(id=u["id"]) for u in fs.utterances]
    model = SimpleNamespace(generators=SimpleNamespace(styles=("neutral", "joy", "anger"), actors=("x",)))

    def run(seed):
        seen.clear()
        ev._convert_heldout(model, fs, corpus, [0, 1, 2], [], ["joy", "anger"], [("converted", {"method": "bayes"})],
                            has_baseline=False, samples=2, seed=seed, workdir=tmp_path, progress=False)
        return list(seen)

    a = run(5)
    assert len(a) == 6
    seeds = {line: {s for i, _, s in a if i == line} for line in ("a1", "a2", "a3")}
    assert all(len(v) == 1 for v in seeds.values())                 # one seed per line, whatever the style
    assert len({next(iter(v)) for v in seeds.values()}) == 3        # a seed of its own for each line
    assert seeds["a2"] == {line_seed(5, "a2")}
    assert run(5) == a and {s for _, _, s in run(6)}.isdisjoint({s for _, _, s in a})


def test_heldout_predictions_same_key_same_output_other_key_other_output():
    from bayes_sfc.evaluation.heldout import predict_heldout
    from bayes_sfc.inference.fit import DiagnosticsWarning, fit_generators
    from bayes_sfc.models.data import build_data

    fs = simulated_featureset(lengths=(3, 4, 5))
    train = [k for k, u in enumerate(fs.utterances) if u["sentence"] != "s4"]
    tst = [k for k, u in enumerate(fs.utterances) if u["sentence"] == "s4" and u["style"] != "neutral"]
    data = build_data(fs, utterances=train, actors=fs.actors, styles=fs.styles)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DiagnosticsWarning)
        post, _ = fit_generators(data, key=jax.random.PRNGKey(0), steps=150, num_draws=30)
    run = lambda s: predict_heldout(fs, post, None, tst, key=jax.random.PRNGKey(s), num_draws=20)  # noqa: E731
    p1, p2, p3 = run(1), run(1), run(2)
    for g in ("melody", "rhythm", "energy"):
        for x, y, z in zip(p1.bayes_draws[g], p2.bayes_draws[g], p3.bayes_draws[g]):
            np.testing.assert_array_equal(x, y)
            assert not np.allclose(x, z)


def test_bootstrap_same_seed_same_interval_other_seed_other_interval():
    from bayes_sfc.evaluation.listener import lr_test_bootstrap

    rng = np.random.default_rng(0)
    styles = ["a", "b", "c"]
    truth = [styles[i % 3] for i in range(60)]
    ans_a = [s if rng.random() < 0.7 else styles[rng.integers(3)] for s in truth]
    ans_b = [s if rng.random() < 0.5 else styles[rng.integers(3)] for s in truth]
    lines = [f"l{i // 3}" for i in range(60)]
    k = subkeys(0, ("x", "y"))
    go = lambda key: lr_test_bootstrap(truth, ans_a, lines, truth, ans_b, lines, styles,  # noqa: E731
                                       seed=numpy_seed(key), n_boot=50)
    assert go(k["x"]) == go(k["x"])
    assert go(k["x"])["G_interval"] != go(k["y"])["G_interval"]


@pytest.mark.parametrize("name", ["bayes_sfc.seeds", "bayes_sfc.evaluation.calibration", "bayes_sfc.synthesis.variants"])
def test_examples_of_the_seed_helpers_run(name):
    import doctest
    import importlib

    res = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert res.failed == 0 and res.attempted > 0


def test_seeds_imports_without_jax():
    import subprocess
    import sys

    code = "import sys, bayes_sfc.seeds; assert 'jax' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)
