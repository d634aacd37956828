"""FACEGOOD reader: the real folder (skipped when absent) and made-up folders with faults."""

from __future__ import annotations

import numpy as np
import pytest
import soundfile as sf

from bayes_sfc.corpus.channels import assign
from bayes_sfc.corpus.facegood import (FPS, choose_names, mirror_pair_score, read_facegood, read_facegood_names,
                                       read_facegood_values)
from bayes_sfc.errors import InputError


@pytest.fixture(scope="module")
def real_takes(shared_data):
    return read_facegood(shared_data / "facegood")


def test_real_folder(real_takes, shared_data):
    assert [t.id for t in real_takes] == [f"1114_2_0{i}" for i in range(1, 6)]
    for t in real_takes:
        m = t.motion
        assert m.values.shape[1] == 116 and len(m.channels) == 116
        assert t.names_path.name == "shirley_1015_bs_name.npy"
        assert t.sample_rate == 16000
        assert m.fps == pytest.approx(FPS)
        assert m.times[0] == 0.0
        # measured: F = floor(duration * 30) exactly
        assert 0.0 <= t.frame_mismatch < 1.0
        assert m.values.shape[0] == int(np.floor(t.duration * FPS))
        assert 105 < t.duration < 115
        assert m.values.min() >= -1e-12 and m.values.max() <= 1.0


def test_real_names_order_is_1015(real_takes, shared_data):
    v = np.vstack([t.motion.values for t in real_takes])
    n1015 = read_facegood_names(shared_data / "facegood" / "shirley_1015_bs_name.npy")
    n1119 = read_facegood_names(shared_data / "facegood" / "shirley_1119_bs_name.npy")
    assert sorted(n1015) == sorted(n1119) and n1015 != n1119
    assert mirror_pair_score(v, n1015) == 11 and mirror_pair_score(v, n1119) == 0
    i = {n: k for k, n in enumerate(n1015)}
    assert np.array_equal(v[:, i["mouth_press_l"]], v[:, i["mouth_press_r"]])
    assert np.corrcoef(v[:, i["mouth_pucker_l"]], v[:, i["mouth_pucker_r"]])[0, 1] > 0.999


def test_real_takes_have_no_eye_motion(real_takes):
    """Documented finding: only mouth/nose/teeth/tongue controls move; eyelids, gaze, brows are 0."""
    ch = real_takes[0].motion.channels
    idx = assign(ch, "facegood")
    v = np.vstack([t.motion.values for t in real_takes])
    for g in ("eyelids", "gaze", "upper"):
        assert np.all(v[:, idx[g]] == 0), g
    assert np.flatnonzero(np.ptp(v, axis=0) > 0).size == 34
    assert np.ptp(v[:, idx["lower"]], axis=0).max() > 0.5


def _folder(tmp_path, *, n_frames=60, dur_frames=None, values=None, names=None, sr=16000):
    d = tmp_path / "fg"
    d.mkdir()
    names = names if names is not None else np.array(["mouth_a_l", "mouth_a_r", "eye_blink1_l"])
    np.save(d / "bs_name.npy", names, allow_pickle=True)
    if values is None:
        rng = np.random.default_rng(0)
        a = rng.random(n_frames)
        values = np.column_stack([a, a, np.zeros(n_frames)])
    np.save(d / "bs_value_t1.npy", values)
    n = int(round((dur_frames if dur_frames is not None else n_frames + 0.5) / FPS * sr))
    sf.write(d / "t1.wav", np.zeros(n), sr, subtype="PCM_16")
    return d


def test_made_up_folder(tmp_path):
    d = _folder(tmp_path)
    (t,) = read_facegood(d)
    assert t.id == "t1" and t.motion.channels == ("mouth_a_l", "mouth_a_r", "eye_blink1_l")
    assert t.frame_mismatch == pytest.approx(0.5, abs=1e-3)
    assert np.allclose(np.diff(t.motion.times), 1 / FPS)


def test_nan_is_an_error(tmp_path):
    v = np.zeros((60, 3))
    v[17, 1] = np.nan
    d = _folder(tmp_path, values=v)
    with pytest.raises(InputError, match="NaN or infinite value at frame 17.*column 1") as e:
        read_facegood(d)
    assert e.value.path.name == "bs_value_t1.npy"


@pytest.mark.parametrize("dur_frames", [56.0, 64.0])
def test_frame_count_must_fit_audio(tmp_path, dur_frames):
    d = _folder(tmp_path, dur_frames=dur_frames)
    with pytest.raises(InputError, match="frames at 30 fps"):
        read_facegood(d)
    # a looser tolerance accepts it
    assert len(read_facegood(d, max_frame_mismatch=5)) == 1


def test_names_needing_pickle_are_refused(tmp_path):
    d = _folder(tmp_path, names=np.array(["mouth_a_l", "mouth_a_r", "eye_blink1_l"], dtype=object))
    with pytest.raises(InputError, match="needs pickle"):
        read_facegood(d)


def test_column_count_and_missing_files(tmp_path):
    d = _folder(tmp_path, values=np.zeros((60, 4)))
    with pytest.raises(InputError, match="no names file has 4 names"):
        read_facegood(d)
    (d / "t1.wav").unlink()
    with pytest.raises(InputError, match="no audio t1.wav"):
        read_facegood(d)
    with pytest.raises(InputError, match="not found"):
        read_facegood(tmp_path / "absent")
    with pytest.raises(InputError, match="values file not found"):
        read_facegood_values(tmp_path / "absent.npy")


def test_duplicate_names_are_refused(tmp_path):
    p = tmp_path / "n.npy"
    np.save(p, np.array(["a", "b", "a"]))
    with pytest.raises(InputError, match="duplicate control names: a"):
        read_facegood_names(p)


def test_choose_names_by_mirror_pairs(tmp_path):
    a = np.linspace(0, 1, 50)
    v = np.column_stack([a, a, a[::-1]])
    good = tmp_path / "good.npy"
    bad = tmp_path / "bad.npy"
    np.save(good, np.array(["x_l", "x_r", "y_c"]))
    np.save(bad, np.array(["x_l", "y_c", "x_r"]))
    assert choose_names(v, [bad, good]) == good
    same = tmp_path / "same.npy"
    np.save(same, np.array(["x_l", "x_r", "z_c"]))
    with pytest.raises(InputError, match="cannot tell which names file"):
        choose_names(v, [good, same])
