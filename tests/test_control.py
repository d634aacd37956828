"""Intensity and blend controls (issue 12, item 4): parsing, and what they do to the take model's predictions.

The take model is fitted once on the simulated take corpus of ``test_take_model``
(two styles with known offsets: happy +4 st, sad −3 st).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from bayes_sfc.errors import InputError, UnknownStyleError  # noqa: E402
from bayes_sfc.synthesis.control import blend_label, check_intensity, mix_label, parse_blend  # noqa: E402


def test_parse_blend_normalises():
    assert parse_blend("doubtful:0.6,ironic:0.4") == pytest.approx({"doubtful": 0.6, "ironic": 0.4})
    assert parse_blend("doubtful:3, ironic:1") == pytest.approx({"doubtful": 0.75, "ironic": 0.25})
    assert blend_label({"a": 1, "b": 1}) == "a:0.5,b:0.5"
    assert mix_label(None, {"a": 2.0}) == "a" and mix_label("x", None) == "x"


@pytest.mark.parametrize("text", ["doubtful", "doubtful:x", ":1", "a:-1,b:1", "a:0,b:0", "a:1,a:2", "a:nan"])
def test_parse_blend_rejects(text):
    with pytest.raises(InputError):
        parse_blend(text)


@pytest.mark.parametrize("x", ["-0.1", "1.6", "nan", "inf", "big"])
def test_intensity_out_of_range(x):
    with pytest.raises(InputError, match="intensity"):
        check_intensity(x)


def test_intensity_bounds_accepted():
    assert check_intensity("0") == 0.0 and check_intensity(1.5) == 1.5


@pytest.mark.parametrize("argv, needle", [
    (["--attitude", "ironic", "--intensity", "2"], "--intensity must be in [0, 1.5]"),
    (["--attitude", "ironic", "--intensity", "-1"], "--intensity must be in [0, 1.5]"),
    (["--blend", "ironic"], "is not STYLE:WEIGHT"),
    (["--blend", "ironic:-1,doubtful:2"], "must be a number >= 0"),
])
def test_cli_rejects_bad_controls_before_loading(tmp_path, capsys, argv, needle):
    from bayes_sfc.cli.main import main

    rc = main(["convert", "--model", str(tmp_path / "no_model"), "--wav", "x.wav", "--textgrid", "x.TextGrid",
               "--out", str(tmp_path / "out"), "--quiet", *argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and needle in err[0], err
    assert not (tmp_path / "out").exists()


# --- the take model ---------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def take_fit():
    import jax

    from bayes_sfc.inference.take_fit import fit_take
    from bayes_sfc.models.take_data import build_take_data, neutral_reference, paired_input
    from test_take_model import take_featureset

    fs = take_featureset(n_sentences=6)
    post, _ = fit_take(build_take_data(fs), key=jax.random.PRNGKey(0), steps=800, num_draws=60)
    ref = neutral_reference(fs)
    k = next(k for k, u in enumerate(fs.utterances) if u["style"] == "happy" and u["sentence"] == "s3")
    inp, _ = paired_input(fs, k, ref)
    return post, inp


def _pred(post, inp, *, kind="mean", seed=0, n=60, **kw):
    import jax

    from bayes_sfc.models.take_posterior import predict_take

    kw.setdefault("style", None if "blend" in kw else "happy")
    return predict_take(post, inp, actor=None, key=jax.random.PRNGKey(seed), kind=kind,
                        draw_indices=np.arange(n) % post.num_draws, **kw)


def _neutral_raw(post, inp):
    """The neutral input's own values on the raw model scale (unvoiced f0 points at the utterance mean)."""
    from bayes_sfc.models.take import GROUPS

    xs = inp.x / post.scale
    base = np.zeros_like(xs)
    for _, d0, Dg in GROUPS:
        x = xs[:, d0:d0 + Dg]
        ok = np.isfinite(x)
        base[:, d0:d0 + Dg] = np.where(ok, x, x[ok].mean() if ok.any() else 0.0)
    return base * post.scale


def test_intensity_zero_mean_is_the_neutral_contour(take_fit):
    post, inp = take_fit
    m0 = _pred(post, inp, intensity=0.0)
    assert np.allclose(m0, _neutral_raw(post, inp)[None], atol=1e-4)


def test_intensity_zero_takes_are_neutral_within_the_noise(take_fit):
    post, inp = take_fit
    neutral = _neutral_raw(post, inp)
    t0 = _pred(post, inp, kind="take", intensity=0.0, n=200)
    t1 = _pred(post, inp, kind="take", intensity=1.0, n=200)
    off0 = (t0[..., :3] - neutral[None, :, :3]).mean(axis=(1, 2))        # per take: f0 mean offset (st)
    off1 = (t1[..., :3] - neutral[None, :, :3]).mean(axis=(1, 2))
    se = off0.std() / np.sqrt(len(off0))
    assert abs(off0.mean()) < 4 * se + 0.1          # centred on the neutral contour: only take-to-take noise
    assert off1.mean() > 2.0 and off1.mean() - off0.mean() > 10 * se   # the style (happy: +4 st) is far from it


def test_intensity_scales_the_departure_linearly(take_fit):
    post, inp = take_fit
    m0, mh, m1, m15 = (_pred(post, inp, intensity=x) for x in (0.0, 0.5, 1.0, 1.5))
    assert np.allclose(mh, 0.5 * (m0 + m1), atol=1e-4)
    assert np.allclose(m15, m0 + 1.5 * (m1 - m0), atol=1e-4)


def test_blend_lies_between_its_styles(take_fit):
    post, inp = take_fit
    neutral = _neutral_raw(post, inp)[None, :, :3]
    happy, sad = _pred(post, inp, style="happy"), _pred(post, inp, style="sad")
    mid = _pred(post, inp, blend={"happy": 1, "sad": 1})
    assert np.allclose(mid, 0.5 * (happy + sad), atol=1e-4)       # same draws: exactly the midpoint of the means
    # whole takes (same key: same random numbers): the blend's f0 offset lies between the styles'
    off = {name: float((_pred(post, inp, kind="take", n=200, **kw)[..., :3] - neutral).mean())
           for name, kw in {"happy": {"style": "happy"}, "sad": {"style": "sad"},
                            "mid": {"blend": {"happy": 0.5, "sad": 0.5}},
                            "mostly_sad": {"blend": {"happy": 0.2, "sad": 0.8}}}.items()}
    assert off["sad"] < off["mostly_sad"] < off["mid"] < off["happy"]
    assert off["mid"] == pytest.approx(0.5 * (off["happy"] + off["sad"]), abs=0.3)


def test_blend_unknown_style(take_fit):
    post, inp = take_fit
    with pytest.raises(UnknownStyleError, match="known styles"):
        _pred(post, inp, blend={"happy": 0.5, "bored": 0.5})


# --- conversion, CLI and audition page (the tiny embedded-corpus model) ----------------------------------

@pytest.mark.slow
def test_blend_and_intensity_conversion_and_audition_page(tmp_path):
    import json

    from tinymodel import tiny_conversion

    from bayes_sfc.audition import build_audition

    d = tiny_conversion(None, samples=2, intensity=0.5, blend={"ironic": 3, "doubtful": 1}, motion=False)
    m = json.loads((d / "manifest.json").read_text())
    assert m["intensity"] == 0.5 and m["blend"] == {"ironic": 0.75, "doubtful": 0.25}
    assert m["style"] == "ironic:0.75,doubtful:0.25"
    assert "crc32('ironic:0.75,doubtful:0.25')" in m["variants"][0]["key"]
    plain = json.loads((tiny_conversion("ironic", samples=2, motion=False) / "manifest.json").read_text())
    assert plain["intensity"] == 1.0 and plain["blend"] is None
    build_audition([d], tmp_path / "page", video=False)
    html = (tmp_path / "page" / "index.html").read_text()
    assert "intensity <b>0.5</b>" in html and "<b>ironic</b> 75 %" in html and "<b>doubtful</b> 25 %" in html
    assert html.count("at intensity 0.5") == 2            # on every variant's card


@pytest.mark.slow
@pytest.mark.parametrize("extra, needle", [(["--blend", "ironic:0.5,bored:0.5"], "unknown style 'bored'"),
                                           (["--attitude", "bored"], "unknown style 'bored'")])
def test_cli_unknown_blend_style_is_one_line(tmp_path, capsys, extra, needle):
    from tinymodel import take, tiny_model

    from bayes_sfc.cli.main import main

    w, tg, _ = take()
    rc = main(["convert", "--model", str(tiny_model()["model_dir"]), "--wav", str(w), "--textgrid", str(tg),
               "--out", str(tmp_path / "out"), "--quiet", "--intensity", "0.5", *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and needle in err[0], err
    assert not (tmp_path / "out").exists()
