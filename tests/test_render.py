"""Cartoon-face rendering: features move the right pixels, GIF/MP4 output, CLI errors, atomic writes."""

from __future__ import annotations

import numpy as np
import pytest

from bayes_sfc.cli.main import main
from bayes_sfc.corpus.motion import Motion, write_motion_csv
from bayes_sfc.render import face2d, face_state, render_frames, render_video
from bayes_sfc.render.face2d import UnknownChannelsError, region_box
from bayes_sfc.render.video import probe

W = 160  # face panel width in the tests (height 200)


def _motion(duration=1.0, fps=30.0, **channels):
    """A motion whose channels are functions of time (callables) or constants."""
    t = np.arange(int(round(duration * fps)) + 1) / fps
    names = tuple(channels) or ("jawOpen",)
    vals = np.column_stack([np.broadcast_to(np.asarray(f(t) if callable(f) else f, float), t.shape)
                            for f in (channels.values() if channels else [0.0])])
    return Motion(times=t, values=vals, channels=names)


def _diff(a, b, region):
    rows, cols = region_box(region, a.shape[0], a.shape[1])
    return float(np.mean(np.abs(a[rows, cols].astype(int) - b[rows, cols].astype(int))))


def test_blink_closes_the_eyes_only():
    m = _motion(eyeBlinkLeft=lambda t: np.clip(2 * t, 0, 1), eyeBlinkRight=lambda t: np.clip(2 * t, 0, 1),
                jawOpen=0.1)
    opened, closed = render_frames(m, [0.0, 0.5], width=W)
    assert opened.shape == (200, W, 3) and opened.dtype == np.uint8
    assert _diff(opened, closed, "eyes") > 5.0
    assert _diff(opened, closed, "mouth") == 0.0
    # the closed eye shows no white of the eye: far fewer near-white pixels in the eye band
    rows, cols = region_box("eyes", 200, W)
    white = lambda f: int(np.sum(np.all(f[rows, cols] > 245, axis=-1)))  # noqa: E731
    assert white(closed) < 0.1 * white(opened)


def test_jaw_opens_the_mouth_only():
    m = _motion(jawOpen=lambda t: t)
    shut, wide = render_frames(m, [0.0, 1.0], width=W)
    assert _diff(shut, wide, "mouth") > 5.0
    assert _diff(shut, wide, "eyes") == 0.0


def test_head_roll_rotates_the_face():
    m = _motion(headRoll=lambda t: 12.0 * t)
    upright, tilted = render_frames(m, [0.0, 1.0], width=W)
    assert np.mean(np.any(upright != tilted, axis=-1)) > 0.05
    # positive roll tilts the head towards the actor's left shoulder, the image's right: the top of
    # the head (hair) moves right
    dark = lambda f: np.nonzero(np.all(f[:60] < 90, axis=-1))[1].mean()  # noqa: E731
    assert dark(tilted) > dark(upright) + 2


def test_face_state_reads_arkit_and_facegood_names():
    t = np.array([0.0, 1.0])
    arkit = Motion(t, np.array([[0.0, 0.2], [1.0, 0.4]]), ("eyeBlinkLeft", "mouthSmileRight"))
    fg = Motion(t, np.array([[0.0, 0.2, 0.5], [1.0, 0.4, 0.5]]), ("eye_blink1_l", "mouth_lipCornerPull_r", "what"))
    for m in (arkit, fg):
        s = face_state(m, 0.5)
        assert s["blink_l"] == pytest.approx(0.5) and s["smile_r"] == pytest.approx(0.3)
        assert s["blink_r"] == 0.0 and set(s) == set(face2d.STATE_KEYS)
    assert face_state(arkit, 5.0)["blink_l"] == 1.0            # held after the end
    with pytest.raises(UnknownChannelsError, match="none of its 2 channels"):
        face_state(Motion(t, np.zeros((2, 2)), ("foo", "bar")), 0.0)


def test_gif_two_faces_side_by_side(tmp_path):
    from PIL import Image

    long = _motion(1.0, jawOpen=lambda t: t)
    short = _motion(0.6, headYaw=lambda t: 10 * t)
    out = tmp_path / "two.gif"
    res = render_video([long, short], out, fps=10, titles=["long", "short"], width=W)
    assert res.n_frames == 11 and res.size == (2 * W, 200)
    with Image.open(out) as im:
        assert im.n_frames == 11 and im.size == (2 * W, 200)
        im.seek(10)
        last = np.asarray(im.convert("RGB"))
    assert last.shape == (200, 2 * W, 3)
    assert [p.name for p in tmp_path.iterdir()] == ["two.gif"]


def test_mp4_with_audio(tmp_path):
    import soundfile as sf

    wav = tmp_path / "a.wav"
    sr = 16000
    sf.write(wav, 0.3 * np.sin(2 * np.pi * 220 * np.arange(int(0.8 * sr)) / sr), sr)
    out = tmp_path / "face.mp4"
    res = render_video(_motion(0.5, jawOpen=lambda t: t), out, audio=wav, width=W)
    assert res.audio and res.n_frames == 25            # the video covers the 0.8 s of audio at 30 fps
    info = probe(out)
    assert "Audio:" in info and "Video: h264" in info and "yuv420p" in info
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.wav", "face.mp4"]


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_failure_leaves_no_file(tmp_path, monkeypatch, suffix):
    calls = {"n": 0}
    real = face2d.draw_face

    def failing(ax, state, **kw):
        calls["n"] += 1
        if calls["n"] > 6:
            raise RuntimeError("boom")
        return real(ax, state, **kw)

    monkeypatch.setattr(face2d, "draw_face", failing)
    out = tmp_path / f"x{suffix}"
    with pytest.raises(RuntimeError, match="boom"):
        render_video(_motion(1.0, jawOpen=lambda t: t), out, width=W)
    assert calls["n"] > 6
    assert list(tmp_path.iterdir()) == []


def test_cli_errors(tmp_path, capsys):
    m = tmp_path / "m.csv"
    write_motion_csv(m, _motion(0.3, jawOpen=lambda t: t))
    bad = tmp_path / "bad.csv"
    write_motion_csv(bad, _motion(0.3, foo=lambda t: t))
    cases = [
        ([str(tmp_path / "missing.csv"), "--out", str(tmp_path / "o.mp4")], "motion file not found"),
        ([str(m), "--out", str(tmp_path / "o.avi")], "unsupported video format '.avi'"),
        ([str(bad), "--out", str(tmp_path / "o.gif")], "none of its 1 channels (foo)"),
        ([str(m), "--out", str(tmp_path / "o.gif"), "--titles", "a,b"], "2 labels for 1 motions"),
        (["--variants", str(tmp_path), "--out", str(tmp_path / "o.gif")], "no variant_*.csv"),
        (["--out", str(tmp_path / "o.gif")], "no motion file given"),
    ]
    for argv, msg in cases:
        assert main(["render", *argv, "--quiet"]) == 2, argv
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and msg in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv", "m.csv"]


def test_cli_variants_folder(tmp_path, capsys):
    import soundfile as sf

    for i in range(2):
        write_motion_csv(tmp_path / f"variant_{i:02d}.csv", _motion(0.3 + 0.1 * i, jawOpen=lambda t: t))
    sf.write(tmp_path / "variant_00.wav", np.zeros(8000), 16000)
    out = tmp_path / "v.mp4"
    assert main(["render", "--variants", str(tmp_path), "--out", str(out), "--width", str(W), "--quiet"]) == 0
    assert "wrote" in capsys.readouterr().out
    assert "Audio:" in probe(out)
    assert main(["render", "--variants", str(tmp_path), "--out", str(out), "--quiet"]) == 2   # exists
    assert "--force" in capsys.readouterr().err
