"""Every fall-back is recorded (issue 14, item 6): in the manifest, the evaluation's counts, or a FallbackWarning."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from bayes_sfc.errors import FallbackWarning, InputError
from bayes_sfc.models.blinks import NEW_SPEAKER
from bayes_sfc.synthesis import convert as cv


def _model(blink_keys):
    return SimpleNamespace(meta={"visual": {"groups": {"eyelids": True}, "channel_map": None, "ranges": {}}},
                           visual={}, blinks=None if blink_keys is None else SimpleNamespace(keys=blink_keys))


def _motion(monkeypatch, *, detect_fails: bool):
    got = {}

    def detect(times, values):
        if detect_fails:
            raise InputError(None, "the eyelid track is flat")
        return SimpleNamespace(onsets=np.array([0.5]), durations=np.array([0.2]))

    # patched where convert looks them up (its module namespace: it imports them at its top)
    monkeypatch.setattr(cv, "detect_blinks", detect)
    monkeypatch.setattr(cv, "eyelid_signal", lambda *a, **k: np.zeros(3))
    monkeypatch.setattr(cv, "sample_blink_onsets", lambda post, *, duration, group, **kw: got.setdefault("group", group))
    monkeypatch.setattr(cv, "reconstruct_motion", lambda *a, **k: k)
    return got


def _run(model, fallbacks, *, actor="a1", style="joy"):
    variant = SimpleNamespace(contours={"upper": np.zeros((2, 1))}, index=1)
    mot = SimpleNamespace(times=np.arange(3) / 30, values=np.zeros((3, 1)), channels=("eyeBlinkLeft",))
    return cv._variant_motion(model, mot, SimpleNamespace(utt=None), variant, None, 1.0, style=style, actor=actor,
                              seed=0, fallbacks=fallbacks)


def test_failed_blink_detection_is_recorded_and_warned(monkeypatch):
    _motion(monkeypatch, detect_fails=True)
    fallbacks = []
    with pytest.warns(FallbackWarning, match="blink detection failed"):
        kw = _run(_model(None), fallbacks)
    assert kw["neutral_blinks"] is None
    assert fallbacks == [{"what": "neutral blinks", "fallback": "none: the input's blinks are not removed",
                          "reason": "blink detection failed: the eyelid track is flat"}]
    _run(_model(None), fallbacks)                         # the same fall-back again: recorded once
    assert len(fallbacks) == 1


def test_another_actors_blink_posterior_is_recorded(monkeypatch):
    got = _motion(monkeypatch, detect_fails=False)
    fallbacks = []
    with pytest.warns(FallbackWarning, match="actor 'a2'"):
        _run(_model([("a2", "joy")]), fallbacks, actor=None)
    assert got["group"] == ("a2", "joy") and fallbacks[0]["what"] == "blink posterior"


def test_a_known_actor_without_a_blink_posterior_gets_the_style_level_recorded(monkeypatch):
    got = _motion(monkeypatch, detect_fails=False)
    fallbacks = []
    with pytest.warns(FallbackWarning, match="no blink posterior in style"):
        _run(_model([(NEW_SPEAKER, "joy")]), fallbacks, actor="a1")
    assert got["group"] == (NEW_SPEAKER, "joy") and fallbacks[0]["fallback"].startswith("the style level")


def test_a_planned_group_records_nothing(monkeypatch, recwarn):
    got = _motion(monkeypatch, detect_fails=False)
    fallbacks = []
    _run(_model([("a1", "joy"), (NEW_SPEAKER, "joy")]), fallbacks, actor="a1")
    _run(_model([("a1", "joy"), (NEW_SPEAKER, "joy")]), fallbacks, actor=None)   # a new speaker: as designed
    assert fallbacks == [] and got["group"] == ("a1", "joy")
    assert not [w for w in recwarn if issubclass(w.category, FallbackWarning)]


def test_evaluation_tables_say_the_fall_backs():
    from bayes_sfc.evaluation.tables import markdown_section

    runs = {"held_out_sentences": [["s1"]], "n_heldout_expressive_takes": [1], "n_converted_inputs": [1],
            "n_conversions": [1], "skipped_unknown_style": [3], "heldout_takes_without_baseline": [[["t1", "b"]]]}
    md = "\n".join(markdown_section({"runs": runs}))
    assert "Fall-backs: 3 conversion(s) skipped" in md and "1 held-out take(s) without a baseline" in md


def test_evaluation_tables_read_metrics_saved_with_nan_as_null():
    """A NaN metric reads back from JSON as null: the tables show "–" and the check fails, no TypeError."""
    from bayes_sfc.evaluation.tables import headline, markdown_section

    m = {"contours": {"melody": {"n_values": 3, "rmse_bayes": None, "rmse_copy_neutral": 1.0, "coverage50": None,
                                 "coverage90": None, "crps_bayes": None,
                                 "baseline": {"rmse": None, "rmse_bayes_same_rows": 1.0}}},
         "variants": {"f0_st": {"diversity_ratio": None}}}
    rows = headline(m)
    assert len(rows) == 3 and not any(r["holds"] for r in rows)
    assert "| melody (st) | 3 | – |" in "\n".join(markdown_section(m))


def test_write_errors_are_matched_by_class():
    import soundfile as sf

    from bayes_sfc.io import _is_write_error

    assert _is_write_error(sf.SoundFileError("x")) and _is_write_error(OSError(5, "EIO"))
    assert not _is_write_error(RuntimeError("SoundFileError"))
