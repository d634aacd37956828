"""Typed readers over the string-keyed data (issue 14 item 3): feature-set arrays, saved settings, options."""

import numpy as np
import pytest

from bayes_sfc.errors import InputError
from bayes_sfc.features.acoustic import POINTS, AcousticSettings, pitch_range
from bayes_sfc.features.featureset import BlinkEvents, FeatureSet, VisualFeatures


def _visual_arrays():
    return {"utt": np.zeros(3, np.int32), "vis_utt": np.array([0, 0, 1, 1], np.int32),
            "vis_pos": np.array([-1, 0, -1, 0], np.int32), "vis_head": np.arange(12.0).reshape(4, 3),
            "vis_head_mask": np.ones((4, 3), bool), "vis_upper": np.zeros((4, 6)),
            "vis_upper_mask": np.zeros((4, 6), bool), "nmf_upper_components": np.ones((2, 5)),
            "blink_utt": np.array([1, 0, 1], np.int32), "blink_onset": np.array([0.9, 0.2, 0.3]),
            "blink_duration": np.full(3, 0.2), "motion_utt": np.array([0, 1], np.int32),
            "motion_duration": np.array([2.0, 3.0])}


def test_visual_features_read_and_write_the_arrays_by_name():
    a = _visual_arrays()
    vf = VisualFeatures.from_arrays(a)
    assert sorted(vf.groups) == ["head", "upper"] and list(vf.components) == ["upper"]
    np.testing.assert_array_equal(vf.rows_of(1), [2, 3])
    back = vf.to_arrays()
    assert list(back) == ["vis_utt", "vis_pos", "vis_head", "vis_head_mask", "vis_upper", "vis_upper_mask",
                          "nmf_upper_components"]
    for k, v in back.items():
        np.testing.assert_array_equal(v, a[k])
    fs = FeatureSet(arrays=a, utterances=[])
    assert fs.visual.groups.keys() == vf.groups.keys()
    assert FeatureSet(arrays={"utt": a["utt"]}, utterances=[]).visual is None


def test_blink_events_read_and_write_the_arrays_by_name():
    a = _visual_arrays()
    ev = BlinkEvents.from_arrays(a)
    np.testing.assert_array_equal(ev.onsets_of(1), [0.3, 0.9])      # sorted
    assert ev.takes() == [(0, 2.0), (1, 3.0)]
    assert set(ev.to_arrays()) == {"blink_utt", "blink_onset", "blink_duration", "motion_utt", "motion_duration"}
    assert FeatureSet(arrays={"utt": a["utt"]}, utterances=[]).blinks is None


def test_acoustic_settings_from_a_saved_dict():
    st = AcousticSettings()
    assert AcousticSettings.from_dict(st.as_dict()) == st
    assert AcousticSettings.from_dict(None) == st
    old = AcousticSettings.from_dict({"r": 0.5, "unknown_later_key": 1})    # unknown keys ignored
    assert old.r == 0.5 and old.D == st.D and old.points == POINTS


def test_pitch_range_rule():
    f = np.array([100.0, 120.0, 140.0, 160.0, 180.0])
    lo, hi = pitch_range(f)
    assert (lo, hi) == (0.75 * 120.0, 2.5 * 160.0) and isinstance(lo, float)
    assert pitch_range(np.array([20.0, 30.0, 40.0]))[0] == 40.0          # floor bound
    assert pitch_range(np.array([500.0, 600.0, 700.0]))[1] == 1000.0     # ceiling bound


def test_convert_config_checks_and_resolves_a_one_style_blend():
    from bayes_sfc.synthesis.convert import ConvertConfig

    cfg = ConvertConfig(style=None, blend={"joy": 2.0}).check_options()
    assert cfg.style == "joy" and cfg.blend is None and cfg.weights == {"joy": 1.0}
    two = ConvertConfig(style=None, blend={"joy": 1.0, "anger": 3.0}).check_options()
    assert two.style is None and two.motion_style == "anger" and abs(sum(two.blend.values()) - 1) < 1e-12
    with pytest.raises(InputError, match="at least 1"):
        ConvertConfig(style="joy", samples=0).check_options()
    with pytest.raises(InputError, match="give an attitude"):
        ConvertConfig(style=None).check_options()


def test_model_meta_reads_the_saved_dict_with_the_old_models_fall_backs():
    from types import SimpleNamespace

    from bayes_sfc.models.meta import ModelMeta

    mm = ModelMeta.of(SimpleNamespace(meta={"acoustic_settings": {"r": 0.5}, "phone_means_s": {"a": 0.1},
                                            "process": {"sd": {"melody": [1.0]}}, "take": {"fitted": True}}))
    assert mm.acoustic_settings.r == 0.5 and mm.acoustic_settings.D == AcousticSettings.D
    assert mm.phone_means_s == {"a": 0.1} and mm.process_sd == {"melody": [1.0]} and mm.take_fitted
    old = ModelMeta({})                       # a model saved before these keys existed
    assert old.acoustic_settings == AcousticSettings() and old.phone_means_s == {} and old.process_sd == {}
    assert old.visual is None and not old.take_fitted


def test_subkeys_are_the_split_of_the_root_key_by_name():
    import jax

    from bayes_sfc.seeds import subkeys

    k = subkeys(jax.random.PRNGKey(5), ("a", "b", "c"))
    ref = jax.random.split(jax.random.PRNGKey(5), 3)
    for i, name in enumerate("abc"):
        np.testing.assert_array_equal(np.asarray(k[name]), np.asarray(ref[i]))
    np.testing.assert_array_equal(np.asarray(subkeys(5, "ab")["a"]), np.asarray(subkeys(jax.random.PRNGKey(5), "ab")["a"]))
    with pytest.raises(ValueError, match="must differ"):
        subkeys(0, ("a", "a"))


def test_fit_config_takes_the_old_keywords_and_refuses_unknown_ones():
    from bayes_sfc.inference.fit import FitConfig
    from bayes_sfc.models.generators import GeneratorConfig
    from bayes_sfc.models.take import TakeConfig

    base = FitConfig(steps=500)
    new = base.with_options(config=GeneratorConfig(hidden=3), take_config=TakeConfig(hidden=2), gv=False)
    assert new.generator.hidden == 3 and new.take.hidden == 2 and not new.gv and new.steps == 500
    assert base.gv and base.generator == GeneratorConfig()          # frozen: the original unchanged
    with pytest.raises(TypeError, match="'stepz'"):
        base.with_options(stepz=3)
    with pytest.raises(ValueError, match="inputs"):
        FitConfig(inputs="both").checked()
    with pytest.raises(ValueError, match="unknown method"):
        FitConfig(method="mcmc").checked()


def test_fit_model_gives_the_same_fit_from_a_fit_config_as_from_keywords():
    import warnings

    from bayes_sfc.inference.fit import DiagnosticsWarning, FitConfig, fit_model
    from bayes_sfc.models.generators import GeneratorConfig
    from simulated import simulated_featureset

    fs = simulated_featureset(lengths=(3, 4, 5))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DiagnosticsWarning)
        a = fit_model(fs, seed=5, steps=20, num_draws=4, gv=False, baseline=False, inputs="ramps",
                      config=GeneratorConfig(hidden=3))
        b = fit_model(fs, seed=5, fit=FitConfig(steps=20, num_draws=4, gv=False, baseline=False, inputs="ramps",
                                                generator=GeneratorConfig(hidden=3)))
    assert a.generators.config.hidden == 3 and a.gv is None and a.baseline is None and a.take is None
    for k, v in a.generators.draws.items():
        np.testing.assert_array_equal(v, b.generators.draws[k])
