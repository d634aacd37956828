"""Channel maps: shipped maps, user maps, assignment and detection."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from bayes_sfc.corpus.channels import (SHIPPED_MAPS, STANDARD_GROUPS, ChannelMap, assign, coverage,
                                       detect_channel_map, load_channel_map)
from bayes_sfc.errors import InputError
from bayes_sfc.synthetic.prototypes import HEAD_CHANNELS, LOWER_CHANNELS, MOTION_CHANNELS, UPPER_CHANNELS


@pytest.mark.parametrize("name", SHIPPED_MAPS)
def test_shipped_maps_load_and_are_consistent(name):
    cm = load_channel_map(name)
    assert isinstance(cm, ChannelMap) and cm.name == name
    assert cm.source == f"shipped:{name}"
    for g in STANDARD_GROUPS:
        assert g in cm.groups and g in cm.ranges
    chans = cm.channels
    assert len(chans) == len(set(chans)), "a channel is in two groups"
    assert cm.ranges["head"] == (-math.inf, math.inf)
    for g in cm.groups:
        if g != "head":
            assert cm.ranges[g] == (0.0, 1.0)
    assert cm.notes, "ambiguous choices are documented"
    assert load_channel_map(name) is cm  # cached


def test_arkit_map_covers_the_embedded_corpus():
    cm = load_channel_map("arkit")
    idx = assign(MOTION_CHANNELS, cm)  # strict: no unknown names
    name = {g: [MOTION_CHANNELS[i] for i in v] for g, v in idx.items()}
    assert name["head"] == list(HEAD_CHANNELS)
    assert name["eyelids"] == ["eyeBlinkLeft", "eyeBlinkRight"]
    assert len(name["gaze"]) == 8 and all(c.startswith("eyeLook") for c in name["gaze"])
    assert not set(name["upper"]) & {"eyeBlinkLeft", "eyeBlinkRight"}
    assert all(c.startswith(("brow", "eyeSquint", "eyeWide", "cheekSquint")) for c in name["upper"])
    assert all(c.startswith(("jaw", "mouth", "cheekPuff", "noseSneer")) for c in name["lower"])
    assert sum(map(len, idx.values())) == len(MOTION_CHANNELS)
    # the article's upper/lower split of the corpus, minus blinks and gaze, plus the cheek raisers
    assert set(name["upper"]) == (set(UPPER_CHANNELS) - set(name["eyelids"]) - set(name["gaze"])
                                  | {"cheekSquintLeft", "cheekSquintRight"})
    assert set(name["lower"]) == set(LOWER_CHANNELS) - {"cheekSquintLeft", "cheekSquintRight"}
    # full 52-name ARKit set
    assert len([c for c in cm.channels if not c.startswith("head")]) == 52


def test_facegood_map_classifies_116_controls():
    cm = load_channel_map("facegood")
    sizes = {g: len(v) for g, v in cm.groups.items()}
    assert sizes == {"head": 0, "gaze": 10, "eyelids": 4, "upper": 17, "lower": 53, "interior": 32}
    assert sum(sizes.values()) == 116
    assert set(cm.groups["eyelids"]) == {"eye_blink1_l", "eye_blink1_r", "eye_blink2_l", "eye_blink2_r"}


def test_facegood_map_covers_the_real_names(shared_data):
    from bayes_sfc.corpus.facegood import read_facegood_names

    for f in sorted((shared_data / "facegood").glob("*bs_name*.npy")):
        names = read_facegood_names(f)
        assert len(names) == 116
        idx = assign(names, "facegood")
        assert sum(map(len, idx.values())) == 116
        assert detect_channel_map(names).name == "facegood"


def test_unknown_names_error_lists_the_first_few(tmp_path):
    chans = list(MOTION_CHANNELS) + [f"weird{i}" for i in range(8)]
    with pytest.raises(InputError) as e:
        assign(chans, "arkit", path=tmp_path / "take.csv")
    msg = str(e.value)
    assert "take.csv" in msg and "unknown channel names" in msg
    assert "'weird0'" in msg and "'weird4'" in msg and "'weird5'" not in msg and "8 in all" in msg
    idx = assign(chans, "arkit", strict=False)
    assert sum(map(len, idx.values())) == len(MOTION_CHANNELS)
    assert coverage(chans, "arkit") == pytest.approx(len(MOTION_CHANNELS) / len(chans))


def test_detect_channel_map():
    assert detect_channel_map(MOTION_CHANNELS).name == "arkit"
    assert detect_channel_map(["jawOpen", "mouth_oh_c", "mouth_oo_c"]).name == "facegood"
    with pytest.raises(InputError, match="no shipped channel map"):
        detect_channel_map(["foo", "bar"])


def _write(tmp_path, obj, name="map.json"):
    p = tmp_path / name
    p.write_text(obj if isinstance(obj, str) else json.dumps(obj), encoding="utf-8")
    return p


def test_user_map_file(tmp_path):
    p = _write(tmp_path, {"schema": "bayes_sfc.channel_map", "schema_version": 1, "name": "mine",
                          "groups": {"head": ["rx"], "eyelids": ["blinkL", "blinkR"], "lower": ["jaw"]},
                          "ranges": {"head": [None, None], "lower": [0, 2]}, "notes": "a note"})
    cm = load_channel_map(p)
    assert cm.name == "mine" and cm.notes == ("a note",)
    assert cm.ranges["lower"] == (0.0, 2.0) and cm.ranges["eyelids"] == (0.0, 1.0)
    assert cm.groups["upper"] == () and cm.groups["gaze"] == ()
    assert assign(["jaw", "blinkR", "rx"], cm) == {"head": [2], "gaze": [], "eyelids": [1], "upper": [],
                                                  "lower": [0]}
    assert load_channel_map(cm) is cm


@pytest.mark.parametrize("content, problem", [
    ("{not json", "not valid JSON"),
    ({"groups": {"head": ["a"]}}, "schema_version"),
    ({"schema_version": 2, "groups": {"head": ["a"]}}, "schema_version 2"),
    ({"schema": "other", "schema_version": 1, "groups": {"head": ["a"]}}, "schema is 'other'"),
    ({"schema_version": 1, "groups": []}, "'groups' must be an object"),
    ({"schema_version": 1, "groups": {"head": "a"}}, "must be a list"),
    ({"schema_version": 1, "groups": {"head": ["a"], "upper": ["a"]}}, "in two groups"),
    ({"schema_version": 1, "groups": {"head": ["a", "a"]}}, "listed twice"),
    ({"schema_version": 1, "groups": {"head": [3]}}, "not a non-empty string"),
    ({"schema_version": 1, "groups": {"upper": ["a"]}, "ranges": {"upper": [1, 0]}}, "empty"),
    ({"schema_version": 1, "groups": {"upper": ["a"]}, "ranges": {"upper": "0..1"}}, "must be \\[low, high\\]"),
    ({"schema_version": 1, "groups": {"upper": ["a"]}, "ranges": {"teeth": [0, 1]}}, "do not exist"),
    ([1, 2], "JSON object"),
])
def test_malformed_user_map(tmp_path, content, problem):
    p = _write(tmp_path, content)
    with pytest.raises(InputError, match=problem) as e:
        load_channel_map(p)
    assert e.value.path == p


def test_missing_map_file(tmp_path):
    with pytest.raises(InputError, match="channel map not found"):
        load_channel_map(tmp_path / "nope.json")


def test_package_data_lists_channel_maps():
    import tomllib
    from pathlib import Path

    pp = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    assert "data/channel_maps/*.json" in pp["tool"]["setuptools"]["package-data"]["bayes_sfc"]


def test_assign_preserves_file_order():
    chans = ["jawOpen", "eyeBlinkRight", "headYaw", "eyeBlinkLeft"]
    idx = assign(chans, "arkit")
    assert idx["eyelids"] == [1, 3] and idx["head"] == [2] and idx["lower"] == [0]
    assert np.array_equal(np.array(chans)[idx["eyelids"]], ["eyeBlinkRight", "eyeBlinkLeft"])
