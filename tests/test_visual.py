"""Visual features on a tiny embedded corpus: warping, differential motion, virtual syllables, layout."""

from __future__ import annotations

import numpy as np
import pytest

from bayes_sfc.corpus.directory import read_directory_corpus
from bayes_sfc.features.extract import extract_features
from bayes_sfc.features.visual import add_visual, extract_visual, map_time, phone_time_map, stylise_channels, syllable_spans
from bayes_sfc.models.data import available_groups, build_data
from bayes_sfc.synthetic import generate_corpus, load_prototypes


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    d = generate_corpus(tmp_path_factory.mktemp("vis") / "c", seed=1, n_sentences=2)
    c = read_directory_corpus(d)
    fs = extract_features(c)
    return d, c, add_visual(fs, extract_visual(c, fs))


def test_phone_map_hits_expressive_boundaries(tiny):
    _, c, _ = tiny
    n = next(u for u in c if u.style == "neutral")
    e = next(u for u in c if u.actor == n.actor and u.sentence == n.sentence and u.style == "seductive")
    kn, ke = phone_time_map(n, e)
    np.testing.assert_allclose(map_time([s.start for s in n.syllables], kn, ke), [s.start for s in e.syllables],
                               atol=1e-6)


def test_stylise_reads_points_of_spans():
    t = np.linspace(0, 1, 101)
    v = np.stack([t, 2 * t], 1)
    st = stylise_channels(t, v, np.array([[0.0, 1.0], [0.5, 0.7]]))
    np.testing.assert_allclose(st[0, 0], [0.2, 0.5, 0.8])
    np.testing.assert_allclose(st[1, 1], [1.08, 1.2, 1.32])


def test_visual_rows_and_head_prototype(tiny):
    d, c, fs = tiny
    truth = load_prototypes(d)
    assert set(available_groups(fs)) >= {"head", "gaze", "upper", "lower"}
    a = fs.arrays
    k = next(i for i, u in enumerate(fs.utterances) if u["style"] == "scandalized")
    u = fs.utterances[k]
    rows = a["vis_utt"] == k
    assert a["vis_pos"][rows].tolist() == list(range(-1, u["n_syllables"] + 1))   # 2 virtual syllables
    head = a["vis_head"][rows].reshape(-1, 3, 3)                                   # rows, channel, point
    chans = fs.meta["visual"]["groups"]["head"]
    proto = truth["takes"][u["id"]]["motion_delta"]
    i = chans.index("headPitch")
    # the differential at the middle of each real syllable is the applied head delta (degrees)
    np.testing.assert_allclose(head[1:-1, i, 1], proto["headPitch"], atol=0.3)
    neutral_rows = a["vis_utt"] == next(i for i, x in enumerate(fs.utterances) if x["style"] == "neutral")
    assert not a["vis_head_mask"][neutral_rows].any()


def test_layout_with_virtual_rows(tiny):
    _, _, fs = tiny
    d = build_data(fs, groups=("melody", "head"))
    pos = d.row_pos[d.row_utt >= 0]
    assert pos.min() == -1
    virt = (d.row_pos == -1) & (d.row_utt >= 0)
    assert not d.M[virt][:, 0].any()          # melody masked on virtual syllables
    assert d.X[virt][:, 0].max() < 0          # from_start ramp is negative before the sentence


def _motion_file(path, times, values, names=("headPitch", "jawOpen")):
    from bayes_sfc.corpus.motion import motion_csv_text

    path.write_text(motion_csv_text(times, values, names))
    return path


def test_motion_bad_input(tmp_path):
    from bayes_sfc.corpus.channels import assign, load_channel_map
    from bayes_sfc.corpus.motion import check_motion_length, read_motion_csv
    from bayes_sfc.errors import InputError

    t = np.arange(0, 2, 1 / 30)
    v = np.zeros((t.size, 2))
    nan = v.copy()
    nan[5, 1] = np.nan
    with pytest.raises(InputError, match="NaN"):
        read_motion_csv(_motion_file(tmp_path / "nan.csv", t, nan))
    gap = np.concatenate([t[:10], t[40:]])                     # 1 s of frames missing
    with pytest.raises(InputError, match="gap of 1.03 s"):
        read_motion_csv(_motion_file(tmp_path / "gap.csv", gap, v[:gap.size]))
    small = np.concatenate([t[:10], t[13:]])                   # 3 frames missing: repaired by interpolation
    m = read_motion_csv(_motion_file(tmp_path / "small.csv", small, np.stack([small, small], 1)))
    np.testing.assert_allclose(m.sample([t[11]])[0], [t[11], t[11]])
    mo = read_motion_csv(_motion_file(tmp_path / "ok.csv", t, v))
    with pytest.raises(InputError, match="shorter than the audio"):
        check_motion_length(mo, 4.0, path="ok.csv")
    with pytest.raises(InputError, match="wrong frame rate"):
        check_motion_length(mo, 0.9, path="ok.csv")
    with pytest.raises(InputError, match="unknown channel names"):
        assign(["headPitch", "noSuchChannel"], load_channel_map("arkit"), strict=True, path="m.csv")


def test_fit_and_convert_with_motion(tiny, tmp_path):
    """The visual groups fit with the acoustic ones; conversion writes a reconstructed motion per variant."""
    import warnings

    from bayes_sfc.corpus.motion import read_motion_csv
    from bayes_sfc.inference.fit import DiagnosticsWarning, fit_model
    from bayes_sfc.models.store import load_model, save_model
    from bayes_sfc.synthesis.convert import convert

    d, c, fs = tiny
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DiagnosticsWarning)
        model = fit_model(fs, seed=0, steps=200, num_draws=30, baseline_steps=100, gv_warmup=30, gv_samples=30)
    assert {g.name for g in model.generators.groups} >= {"head", "gaze", "upper", "lower"}
    assert model.blinks is not None and model.visual
    m2 = load_model(save_model(model, tmp_path / "m"))
    assert m2.blinks is not None and set(m2.visual) == set(model.visual)
    src = next(u for u in c if u.style == "neutral")
    res = convert(m2, wav=src.audio, textgrid=src.textgrid, motion=src.motion, style="scandalized", samples=2,
                  actor=src.actor, out=tmp_path / "out", seed=0)
    nm = read_motion_csv(src.motion)
    for v in res.manifest["variants"]:
        mo = read_motion_csv(tmp_path / "out" / f"{v['name']}.csv")
        assert mo.channels == nm.channels
        face = [i for i, ch in enumerate(mo.channels) if not ch.startswith("head")]
        assert mo.values[:, face].min() >= 0.0 and mo.values[:, face].max() <= 1.0
        assert abs(mo.times[-1] - v["durations"]["total_s"]) < 0.05
        # the motion differs from a plain time warp of the neutral motion (the style's deltas were added)
        i = mo.channels.index("headPitch")
        assert np.abs(mo.values[:, i].mean() - nm.values[:, i].mean()) > 0.2
    # held-out scoring of a model with visual groups scores its acoustic groups (motion truth is elsewhere)
    import jax

    from bayes_sfc.evaluation.heldout import predict_heldout, score

    expr = [k for k, u in enumerate(fs.utterances) if u["style"] != "neutral"][:2]
    sc = score([predict_heldout(fs, model.generators, {"baseline": model.baseline}, expr,
                                key=jax.random.PRNGKey(0), num_draws=20)])
    assert set(sc) == {"melody", "rhythm", "energy"} and all(np.isfinite(sc[g]["rmse_bayes"]) for g in sc)
