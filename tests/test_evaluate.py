"""``bayes-sfc evaluate``: held-out contours, listener, variants; SBC ranks; the pieces on toy arrays."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from bayes_sfc.cli.main import main
from bayes_sfc.evaluation.variants_eval import _pairwise, summarise_variants

HELD = "s02"


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    """A 4-sentence embedded corpus, its features, and a model fitted (by the CLI) with one sentence held out."""
    from bayes_sfc.synthetic import generate_corpus

    root = tmp_path_factory.mktemp("evaluate")
    d = generate_corpus(root / "corpus", seed=0, n_sentences=4)
    assert main(["extract", str(d), "--out", str(root / "feat"), "--quiet"]) == 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["fit", str(root / "feat"), "--out", str(root / "model"), "--steps", "300", "--draws", "60",
                     "--hold-out", HELD, "--quiet"]) == 0
    return {"root": root, "corpus": Path(d), "model": root / "model"}


@pytest.fixture(scope="module")
def evaluated(setup):
    out = setup["root"] / "eval"
    argv = ["evaluate", "--model", str(setup["model"]), "--corpus", str(setup["corpus"]), "--out", str(out),
            "--samples", "3", "--draws", "80", "--quiet", "--json"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(argv) == 0
    return out, argv


def test_writes_report_and_figures(evaluated):
    out, _ = evaluated
    names = {p.name for p in out.iterdir()}
    assert {"metrics.json", "evaluation.md", "calibration.png", "confusion.png", "variants.png"} <= names
    assert "## Headline" in (out / "evaluation.md").read_text()


def test_only_held_out_sentences_are_scored(evaluated, setup):
    out, _ = evaluated
    m = json.loads((out / "metrics.json").read_text())
    assert m["runs"]["held_out_sentences"] == [[HELD]]
    from bayes_sfc.models.store import load_model

    assert HELD not in load_model(setup["model"]).meta["training"]["sentences"]
    # every held-out expressive take of the 2 actors x 6 styles is scored, and every style is converted
    assert m["listener"]["real"]["n"] == 12
    assert m["listener"]["converted"]["n"] == 2 * 6 * 3          # 2 neutral inputs x 6 styles x 3 variants
    assert m["listener"]["baseline"]["n"] == 2 * 6
    # fall-backs are counted: no conversion was skipped, no held-out take lacked a baseline here
    assert m["runs"]["skipped_unknown_style"] == [0] and m["runs"]["heldout_takes_without_baseline"] == [[]]


def test_metrics_are_consistent(evaluated):
    m = json.loads(evaluated[0].joinpath("metrics.json").read_text())
    for g in ("melody", "rhythm", "energy"):
        c = m["contours"][g]
        assert 0 <= c["coverage50"] <= c["coverage90"] <= 1
        assert c["rmse_bayes"] > 0 and c["crps_bayes"] > 0
        cal = m["calibration"][g]
        assert sum(cal["pit_hist"]) == cal["n_values"] == c["n_values"]
        assert all(np.diff(cal["coverage"]) >= -1e-12)          # wider intervals never cover less
    for f in ("f0_st", "C", "energy_db"):
        v = m["variants"][f]
        assert v["best_of_n"] <= v["mean_of_n"] + 1e-12 and v["diversity"] > 0
    # the embedded corpus has a single take per (actor, sentence, style): no real spread, said as such
    assert m["variants"]["n_real_repeat_groups"] == 0 and m["variants"]["f0_st"]["diversity_ratio"] is None
    # the held-out contours are far closer to the model than to the neutral input (prototypes are strong)
    assert m["contours"]["melody"]["rmse_bayes"] < m["contours"]["melody"]["rmse_copy_neutral"]
    lr = m["listener"]["converted"]["lr_test_vs_real"]
    # p is undefined (null) when every row of both tables answers in one column (no degree of freedom)
    assert lr["n_synthetic"] == 12 and (0 <= lr["p_value"] <= 1 if lr["dof"] > 0 else lr["p_value"] is None)
    boot = lr["bootstrap_by_line"]
    assert boot["n_lines"] == 2 and boot["G_interval"][0] <= boot["G_interval"][1]
    assert 0 <= boot["share_p_above_0.05"] <= 1
    # the oracle: every held-out real take rendered onto its neutral input (one response each)
    assert m["listener"]["oracle"]["n"] == 12
    assert m["listener"]["converted"]["accuracy_ratio_to_oracle"] >= 0
    ci = m["listener"]["converted"]["accuracy_ratio_to_oracle_bootstrap"]
    assert ci["n_lines"] == 2 and ci["ratio_interval"][0] <= ci["ratio_interval"][1]
    # the listener gap: counts of the same stimuli the listener section scored, one bias per style and statistic
    from bayes_sfc.evaluation.listener import LISTENER_FEATURES

    gap = m["listener_gap"]["converted"]
    assert gap["n"] == m["listener"]["converted"]["n"]
    assert gap["accuracy"] == pytest.approx(m["listener"]["converted"]["accuracy"])
    assert set(gap["corrected"]) == set(LISTENER_FEATURES) and 0 <= gap["all_corrected"] <= 1
    assert len(gap["bias"]) == 6 and all(len(v) == len(LISTENER_FEATURES) for v in gap["bias"].values())
    assert "What the listener hears differently" in evaluated[0].joinpath("evaluation.md").read_text()
    assert m["runs"]["generator"] == ["take model"]


def test_same_seed_same_metrics(evaluated, tmp_path):
    out, argv = evaluated
    again = tmp_path / "again"
    argv = [a if a != str(out) else str(again) for a in argv]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(argv) == 0
    assert (again / "metrics.json").read_bytes() == (out / "metrics.json").read_bytes()


def test_nothing_held_out_is_a_clear_error(setup, tmp_path, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["fit", str(setup["root"] / "feat"), "--out", str(tmp_path / "m"), "--steps", "50",
                     "--draws", "20", "--quiet"]) == 0
    rc = main(["evaluate", "--model", str(tmp_path / "m"), "--corpus", str(setup["corpus"]),
               "--out", str(tmp_path / "e"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "nothing is held out" in err[0]
    assert not (tmp_path / "e").exists()


def test_unknown_hold_out_sentence(setup, tmp_path, capsys):
    rc = main(["fit", str(setup["root"] / "feat"), "--out", str(tmp_path / "m"), "--hold-out", "nope", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "unknown sentence(s) nope" in err[0]


def test_existing_output_needs_force(evaluated, setup, capsys):
    out, _ = evaluated
    before = (out / "metrics.json").read_bytes()
    rc = main(["evaluate", "--model", str(setup["model"]), "--corpus", str(setup["corpus"]), "--out", str(out),
               "--quiet"])
    assert rc == 2 and "exists" in capsys.readouterr().err
    assert (out / "metrics.json").read_bytes() == before


def test_sbc_ranks_on_the_fitted_model(setup):
    import jax

    from bayes_sfc.evaluation.sbc import prototype_ranks
    from bayes_sfc.models.store import load_model
    from bayes_sfc.synthetic import load_prototypes

    model = load_model(setup["model"])
    s = prototype_ranks(model.generators, load_prototypes(setup["corpus"]), key=jax.random.PRNGKey(0), num_draws=39)
    assert s["n_contours"] == 2 * 6 * 4        # (actor, style, length) of the 4 sentences
    for g in ("melody", "rhythm", "energy"):
        a = s[g]["all"]
        assert sum(a["counts"]) == s[g]["n_values"] > 0 and 0 <= a["p_value"] <= 1


# ----------------------------------------------------------------------------------- pieces

def test_pairwise_distance():
    a, b = np.array([0.0, 1.0, np.nan]), np.array([1.0, 2.0, 5.0])
    assert _pairwise([a, b]) == pytest.approx(1.0)          # NaN positions skipped
    assert _pairwise([a, a, a]) == 0.0
    assert np.isnan(_pairwise([a]))


def test_summarise_variants_ratio_and_dedup():
    row = {"n_real": 1, "n_variants": 3, **{f: {"diversity": 2.0, "mean_of_n": 1.0, "best_of_n": 0.5, "of_mean": 0.8,
                                                 "baseline": 1.1, "copy_neutral": 3.0} for f in ("f0_st", "C", "energy_db")}}
    spread = {"actor": "a", "sentence": "s", "style": "x", "f0_st": 4.0, "C": 1.0, "energy_db": 2.0}
    other = {**spread, "sentence": "t", "f0_st": 2.0}
    s = summarise_variants([row], [spread, spread, other])   # the same group from two folds counts once
    assert s["n_real_repeat_groups"] == 2
    assert s["f0_st"]["real_spread"] == pytest.approx(3.0) and s["f0_st"]["diversity_ratio"] == pytest.approx(2 / 3)
    assert s["C"]["diversity_ratio"] == pytest.approx(2.0)


def _toy_fs(lengths, styles, *, offset=0.0):
    from bayes_sfc.features.featureset import FeatureSet

    utt = np.concatenate([np.full(n, k) for k, n in enumerate(lengths)]).astype(np.int32)
    N = len(utt)
    arrays = {"utt": utt, "f0": np.tile([[1.0, 2.0, 3.0]], (N, 1)) + offset + 0.1 * np.arange(N)[:, None],
              "C": np.linspace(0, 1, N) + offset, "energy": np.linspace(-3, 3, N) + offset}
    rows = [{"id": f"u{k}", "actor": "a", "sentence": "s", "style": st, "n_syllables": n, "take": str(k)}
            for k, (n, st) in enumerate(zip(lengths, styles))]
    return FeatureSet(arrays=arrays, utterances=rows, meta={})


def test_variant_rows_leave_out_a_variant_measured_back_at_another_syllable_count():
    """A written variant whose TextGrid re-syllabifies to another count is left out and counted (it used to
    end the whole evaluation with a broadcasting error)."""
    from bayes_sfc.evaluation.variants_eval import variant_rows

    fs = _toy_fs([4, 4], ["neutral", "angry"])
    conv = _toy_fs([4, 7, 4], ["angry"] * 3, offset=0.5)
    meta = [{"input": 0, "style": "angry", "method": "converted"} for _ in range(3)]
    rows = variant_rows(fs, conv, meta)
    assert len(rows) == 1 and rows[0]["n_variants"] == 2 and rows[0]["n_variants_other_syllable_count"] == 1
    assert rows[0]["f0_st"]["diversity"] == pytest.approx(1.1) and np.isfinite(rows[0]["C"]["mean_of_n"])
    s = summarise_variants(rows, [])
    assert s["n_variants_other_syllable_count"] == 1
    bad = variant_rows(fs, _toy_fs([5], ["angry"]), meta[:1])      # none left: a row without figures
    assert bad[0]["n_variants"] == 0 and np.isnan(bad[0]["f0_st"]["diversity"])
    assert summarise_variants(bad, [])["n_variants_other_syllable_count"] == 1


def test_corpus_of_new_sentences_is_evaluated(setup, tmp_path, capsys):
    from bayes_sfc.synthetic import generate_corpus

    other = generate_corpus(tmp_path / "other", seed=0, n_sentences=2)
    for p in other.glob("*"):        # rename the sentences: same voices, sentences the model never saw
        if "_s0" in p.name:
            p.rename(p.with_name(p.name.replace("_s0", "_t0")))
    man = other / "manifest.csv"
    man.write_text(man.read_text().replace("_s0", "_t0").replace(",s0", ",t0"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rc = main(["evaluate", "--model", str(setup["model"]), "--corpus", str(other), "--out", str(tmp_path / "e"),
                   "--samples", "2", "--draws", "40", "--quiet"])
    assert rc == 0, capsys.readouterr().err
    m = json.loads((tmp_path / "e" / "metrics.json").read_text())
    # every take of the new corpus is held out; the listener was trained on the model's own training takes
    assert m["runs"]["corpus_of_new_sentences"] == [True]
    assert sorted(m["runs"]["held_out_sentences"][0]) == ["t01", "t02"]
    assert m["runs"]["n_training_sentences"] == [3]
    assert m["listener"]["real"]["n"] == 2 * 2 * 6


def test_new_sentences_without_training_features_is_a_clear_error(setup, tmp_path, capsys):
    from bayes_sfc.evaluation.evaluate import EvaluationError, training_features
    from bayes_sfc.models.store import load_model

    model = load_model(setup["model"])
    model.meta["features"] = {**model.meta["features"], "path": str(tmp_path / "gone")}
    with pytest.raises(EvaluationError, match="training features"):
        training_features(model)


def test_an_unmeasurable_conversion_is_counted_as_a_miss_not_fatal(toy_take, tmp_path, monkeypatch):
    """A converted variant with no voiced frame (its f0 under the pitch floor) is left out of the measured takes,
    counted per set, and heard as a miss; the other takes are measured and heard as usual."""
    import soundfile as sf

    import bayes_sfc.evaluation.evaluate as ev
    from bayes_sfc.corpus.assemble import utterance_from_textgrid
    from bayes_sfc.corpus.model import Corpus
    from bayes_sfc.evaluation.tables import _runs_md
    from bayes_sfc.features.extract import extract_features

    from conftest import TOY_PHONES, TOY_SR, toy_signal, write_toy_textgrid

    ph = [(lab, t0, t1, None, 0.05) for lab, t0, t1, *_ in TOY_PHONES]
    wav, tg = tmp_path / "mute.wav", tmp_path / "mute.TextGrid"
    sf.write(wav, toy_signal(ph), TOY_SR)
    write_toy_textgrid(tg, ph)

    def utt(i, audio, textgrid):
        return utterance_from_textgrid(id=f"c{i}", actor="a", style="joy", sentence="s", take=str(i), audio=audio,
                                       textgrid=textgrid)

    ref = extract_features(Corpus([utt(0, *toy_take)], name="ref"))
    conv = [utt(1, *toy_take), utt(2, wav, tg), utt(3, *toy_take)]
    meta = [{"input": 0, "style": "joy", "method": "converted", "index": i, "first": i == 1, "line": "L"}
            for i in (1, 2, 3)]
    counts: dict = {"unmeasurable_by_set": {}}
    fs_conv = ev._measure_conversions(conv, meta, ref, counts, progress=False)
    assert [u["id"] for u in fs_conv.utterances] == ["c1", "c3"]
    assert [m["measured"] for m in meta] == [True, False, True]
    assert counts["unmeasurable_by_set"] == {"converted": 1}

    monkeypatch.setattr(ev, "listen", lambda lis, X: np.array(["joy"] * len(X)))
    monkeypatch.setattr(ev, "_line", lambda u: "L")
    heard = ev._listen_conversions(None, ref, np.zeros((2, 4)), meta, [("converted", {})])
    assert heard["converted"]["answers"] == ["joy", ev.UNMEASURABLE, "joy"]
    assert heard["converted"]["truth"] == ["joy"] * 3
    line = "\n".join(_runs_md({"held_out_sentences": [["s"]], "unmeasurable_by_set": [counts["unmeasurable_by_set"]]}))
    assert "1 of set converted" in line and "did not recognise" in line
    # not one measurable take: no features, every row counted
    meta2 = [dict(m) for m in meta[1:2]]
    counts2: dict = {"unmeasurable_by_set": {}}
    assert ev._measure_conversions(conv[1:2], meta2, ref, counts2, progress=False) is None
    assert counts2["unmeasurable_by_set"] == {"converted": 1} and meta2[0]["measured"] is False
