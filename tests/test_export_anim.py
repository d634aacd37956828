"""Export to animation tools (issue 12): Live Link Face ARKit CSV and glTF morph-target animation, read back."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bayes_sfc.cli.main import main
from bayes_sfc.corpus.channels import load_channel_map
from bayes_sfc.corpus.motion import Motion, write_motion_csv
from bayes_sfc.export import LIVE_LINK_FACE_BLENDSHAPES, LIVE_LINK_FACE_HEADER
from bayes_sfc.export.arkit import read_live_link_csv, timecode
from bayes_sfc.export.head import ARKIT_NAMES

FPS = 30.0
FRAMES = 46


def _arkit_motion(frames=FRAMES, fps=FPS) -> Motion:
    """Every channel of the shipped ARKit map: blendshapes as slow sines in [0, 1], head in degrees."""
    cm = load_channel_map("arkit")
    names = [c for g in cm.groups.values() for c in g]
    t = np.arange(frames) / fps
    vals = np.column_stack([(8.0 if n.startswith("head") else 0.5) * np.sin(2 * np.pi * (0.5 + 0.05 * k) * t)
                            + (0.0 if n.startswith("head") else 0.5) for k, n in enumerate(names)])
    return Motion(times=t, values=vals, channels=tuple(names))


@pytest.fixture()
def motion_csv(tmp_path):
    p = tmp_path / "variant_01.csv"
    write_motion_csv(p, _arkit_motion())
    return p


def test_live_link_face_header_and_values(motion_csv, tmp_path):
    out = tmp_path / "take_arkit.csv"
    assert main(["export", str(motion_csv), "--out", str(out)]) == 0
    header = out.read_text().splitlines()[0].split(",")
    assert header[:3] == ["Timecode", "BlendShapeCount", "EyeBlinkLeft"]
    assert header[2 + 51] == "TongueOut" and header[2 + 52:] == ["HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw",
                                                                   "LeftEyePitch", "LeftEyeRoll", "RightEyeYaw",
                                                                   "RightEyePitch", "RightEyeRoll"]
    assert tuple(header) == LIVE_LINK_FACE_HEADER and len(header) == 63
    tcs, w, r = read_live_link_csv(out)
    assert len(tcs) == FRAMES and tcs[0] == "00:00:00:00.000" and tcs[31] == "00:00:01:01.000"
    assert all(line.split(",")[1] == "61" for line in out.read_text().splitlines()[1:])
    m = _arkit_motion()
    jaw = m.values[:, m.channels.index("jawOpen")]
    np.testing.assert_allclose(w[:, LIVE_LINK_FACE_BLENDSHAPES.index("JawOpen")], jaw, atol=1e-6)
    assert w.min() >= 0 and w.max() <= 1
    np.testing.assert_allclose(r[:, 0], np.radians(m.values[:, m.channels.index("headYaw")]), atol=1e-6)


def test_timecode_format():
    assert timecode(0.0, 30) == "00:00:00:00.000"
    assert timecode(59.999, 60) == "00:00:59:59.940"
    assert timecode(3600 + 0.5, 30) == "01:00:00:15.000"


def _load(path):
    import pygltflib

    g = pygltflib.GLTF2().load(str(path))
    return g


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_gltf_morph_animation_reads_back(motion_csv, tmp_path, suffix):
    out = tmp_path / f"head{suffix}"
    assert main(["export", str(motion_csv), "--out", str(out)]) == 0
    g = _load(out)
    mesh = g.meshes[0]
    assert mesh.extras["targetNames"] == list(ARKIT_NAMES)
    assert ARKIT_NAMES[0] == "eyeBlinkLeft" and "jawOpen" in ARKIT_NAMES and len(set(ARKIT_NAMES)) == 52
    prim = mesh.primitives[0]
    assert len(prim.targets) == 52 and len(mesh.weights) == 52
    n_vert = g.accessors[prim.attributes.POSITION].count
    pos = lambda t: t["POSITION"] if isinstance(t, dict) else t.POSITION  # noqa: E731 (pygltflib reads dicts)
    assert all(g.accessors[pos(t)].count == n_vert for t in prim.targets)
    anim = g.animations[0]
    paths = {c.target.path: anim.samplers[c.sampler] for c in anim.channels}
    assert set(paths) == {"weights", "rotation"}
    ws = paths["weights"]
    assert g.accessors[ws.input].count == FRAMES
    assert g.accessors[ws.output].count == FRAMES * 52
    assert g.accessors[ws.input].max[0] == pytest.approx((FRAMES - 1) / FPS, rel=1e-6)
    assert g.accessors[paths["rotation"].output].count == FRAMES
    # the weights themselves: decode the output accessor and compare jawOpen with the motion
    blob = g.binary_blob() if suffix == ".glb" else g.get_data_from_buffer_uri(g.buffers[0].uri)
    acc = g.accessors[ws.output]
    view = g.bufferViews[acc.bufferView]
    w = np.frombuffer(blob, np.float32, count=acc.count, offset=view.byteOffset + (acc.byteOffset or 0)).reshape(FRAMES, 52)
    m = _arkit_motion()
    np.testing.assert_allclose(w[:, ARKIT_NAMES.index("jawOpen")], m.values[:, m.channels.index("jawOpen")], atol=1e-6)


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_khronos_validator_finds_no_error(motion_csv, tmp_path, suffix):
    from bayes_sfc.export.validate import validate_gltf, validator_available

    ok, why = validator_available()
    if not ok:
        pytest.skip(f"Khronos glTF-Validator not available: {why}")
    out = tmp_path / f"head{suffix}"
    assert main(["export", str(motion_csv), "--out", str(out)]) == 0
    report = validate_gltf(out)
    issues = report["issues"]
    assert issues["numErrors"] == 0, json.dumps(issues["messages"][:5])
    assert issues["numWarnings"] == 0, json.dumps(issues["messages"][:5])


def test_variants_folder_export(motion_csv, tmp_path):
    import shutil

    conv = tmp_path / "conv"
    conv.mkdir()
    shutil.copy(motion_csv, conv / "variant_01.csv")
    shutil.copy(motion_csv, conv / "variant_02.csv")
    out = tmp_path / "anim"
    assert main(["export", "--variants", str(conv), "--out", str(out), "--format", "arkit,gltf,gltf-json"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["variant_01.glb", "variant_01.gltf", "variant_01_arkit.csv",
                                                     "variant_02.glb", "variant_02.gltf", "variant_02_arkit.csv"]
    # again without --force: refused, nothing changed
    assert main(["export", "--variants", str(conv), "--out", str(out)]) == 2


def test_bad_inputs_are_one_line_errors(tmp_path, motion_csv, capsys):
    fg = tmp_path / "facegood.csv"
    write_motion_csv(fg, Motion(times=np.arange(3) / 30, values=np.zeros((3, 1)), channels=("JawOpen_ctrl",)))
    for argv in (["export", str(fg), "--out", str(tmp_path / "a.glb")],
                 ["export", str(tmp_path / "missing.csv"), "--out", str(tmp_path / "b.csv")],
                 ["export", str(motion_csv), "--out", str(tmp_path / "c.fbx")],
                 ["export", "--variants", str(tmp_path / "nowhere"), "--out", str(tmp_path / "d")]):
        capsys.readouterr()
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("bayes-sfc: error:"), err
    assert not list(tmp_path.glob("*.glb")) and not list(tmp_path.glob(".*"))
