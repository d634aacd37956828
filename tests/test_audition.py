"""Audition page (issue 12): a static, self-contained page, checked in a real (headless Chromium) browser."""

from __future__ import annotations

import json
import math
import re
import shutil
from pathlib import Path

import pytest

from tinymodel import tiny_conversion

from bayes_sfc.audition import build_audition, score_abx
from bayes_sfc.audition.browser import dump_dom, find_chromium, media_durations, screenshot
from bayes_sfc.cli.main import main

pytestmark = pytest.mark.slow

STYLES = ("ironic", "doubtful")
SAMPLES = 2


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    root = tmp_path_factory.mktemp("audition")
    convs = []
    for s in STYLES:                       # copies under the names a user would give them
        d = root / f"convert_{s}"
        shutil.copytree(tiny_conversion(s, samples=SAMPLES), d)
        convs.append(d)
    out = root / "page"
    assert main(["audition", *map(str, convs), "--out", str(out), "--quiet"]) == 0
    return {"out": out, "convs": convs}


def _needs_browser():
    if find_chromium() is None:
        pytest.skip("headless Chromium is not installed (apt-get install chromium); the page's browser test is skipped")


def _refs(html: str) -> list[str]:
    return re.findall(r'(?:src|href|poster)="([^"#]+)"', html)


def test_page_is_self_contained(page):
    out = page["out"]
    index = (out / "index.html").read_text()
    refs = _refs(index)
    assert refs and all(not r.startswith(("/", "file:", "http")) for r in refs), refs
    assert all((out / r).is_file() for r in refs), [r for r in refs if not (out / r).is_file()]
    assert index.count("<audio ") == len(STYLES) * (1 + SAMPLES)
    assert index.count("<video ") == len(STYLES) * (1 + SAMPLES)      # input + variants: the take has motion
    assert index.count("variants_f0.png") == len(STYLES)
    for s in STYLES:
        m = json.loads((page["convs"][STYLES.index(s)] / "manifest.json").read_text())
        assert f"<b>{s}</b>" in index
        for v in m["variants"]:
            assert f"{v['measured']['f0_rms_diff_st']:.2f}" in index      # the measured fidelity is shown
    # nothing left over from the atomic write
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".page")]


def test_abx_page_hides_the_labels(page):
    out = page["out"]
    abx = (out / "abx.html").read_text()
    key = json.loads((out / "abx_key.json").read_text())
    # input vs each variant of both lines, and the two styles' first variants against each other
    assert len(key["trials"]) == len(STYLES) * SAMPLES + 1
    assert abx.count('class="trial"') == len(key["trials"])
    for word in (*STYLES, "variant_", "neutral input", "convert_", "abx_key"):
        assert word not in abx, word
    # no native player: it would show each sound's duration (and so give X away)
    assert re.findall(r"<audio[^>]*>", abx) and not [a for a in re.findall(r"<audio[^>]*>", abx) if "controls" in a]
    refs = _refs(abx)
    assert refs and all(re.fullmatch(r"abx/t\d\d_[ABX]\.wav", r) for r in refs), refs
    for t in key["trials"]:                 # X is a copy of the A or B the key names
        x = (out / "abx" / f"{t['trial']}_X.wav").read_bytes()
        assert x == (out / "abx" / f"{t['trial']}_{t['X']}.wav").read_bytes()
        assert x != (out / "abx" / f"{t['trial']}_{'B' if t['X'] == 'A' else 'A'}.wav").read_bytes()


def test_every_media_element_plays_in_chromium(page):
    _needs_browser()
    out = page["out"]
    for name in ("index.html", "abx.html"):
        items, ready = media_durations(dump_dom(out / name, budget_ms=8000))
        assert items and ready == f"{len(items)}/{len(items)}", (name, ready)
        bad = [it for it in items if it["error"] or it["duration"] is None or not math.isfinite(it["duration"])
               or it["duration"] <= 0]
        assert not bad, (name, bad)
    items, _ = media_durations(dump_dom(out / "index.html", budget_ms=8000))
    kinds = {it["kind"] for it in items}
    assert kinds == {"audio", "video"}
    # each variant's audio lasts what its manifest says
    for d in page["convs"]:
        for v in json.loads((d / "manifest.json").read_text())["variants"]:
            src = f"lines/{page['convs'].index(d) + 1:02d}_{d.name}/{v['name']}.wav"
            dur = next(it["duration"] for it in items if it["src"] == src)
            assert dur == pytest.approx(v["durations"]["total_s"], abs=0.01)


def test_abx_answers_download_and_score(page):
    _needs_browser()
    out = page["out"]
    dom = dump_dom((out / "abx.html").resolve().as_uri() + "#autofill=A", budget_ms=4000)
    m = re.search(r'<pre id="answers-json"[^>]*>(.*?)</pre>', dom, re.S)
    import html

    answers = json.loads(html.unescape(m.group(1)))
    assert answers["kind"] == "bayes_sfc.abx_answers" and answers["n_answered"] == answers["n_trials"] > 0
    assert re.search(r'id="download"[^>]*href="blob:', dom) or re.search(r'href="blob:[^"]*"[^>]*id="download"', dom)
    key = json.loads((out / "abx_key.json").read_text())
    s = score_abx(answers, key)
    assert s["n"] == len(key["trials"]) and s["correct"] == sum(t["X"] == "A" for t in key["trials"])
    (out.parent / "answers.json").write_text(json.dumps(answers))
    assert main(["audition", "--score", str(out.parent / "answers.json"), "--out", str(out)]) == 0


def test_screenshot(page, tmp_path):
    _needs_browser()
    from PIL import Image
    import numpy as np

    png = screenshot(page["out"] / "index.html", tmp_path / "shot.png", width=1000, height=900)
    im = np.asarray(Image.open(png).convert("RGB"))
    assert im.shape == (900, 1000, 3)
    assert im.std() > 20          # not a blank page: text, faces and the figure


def test_bad_input_is_one_line_error(page, tmp_path, capsys):
    not_conv = tmp_path / "notes"
    not_conv.mkdir()
    (not_conv / "readme.txt").write_text("hello")
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "manifest.json").write_text('{"kind": "something.else"}')
    broken = tmp_path / "broken"
    shutil.copytree(page["convs"][0], broken)
    (broken / "variant_01.wav").unlink()
    for argv in (["audition", str(not_conv), "--out", str(tmp_path / "p1")],
                 ["audition", str(foreign), "--out", str(tmp_path / "p2")],
                 ["audition", str(broken), "--out", str(tmp_path / "p3")],
                 ["audition", str(tmp_path / "nowhere"), "--out", str(tmp_path / "p4")],
                 ["audition", str(page["convs"][0]), "--out", str(page["out"])]):       # exists, no --force
        capsys.readouterr()
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("bayes-sfc: error:"), err
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(("p", ".p"))]


def test_page_without_video_and_missing_input(page, tmp_path):
    d = tmp_path / "moved #1 (copy)"          # a name that would need URL escaping
    shutil.copytree(page["convs"][0], d)
    m = json.loads((d / "manifest.json").read_text())
    m["input"]["wav"] = str(tmp_path / "gone.wav")
    (d / "manifest.json").write_text(json.dumps(m))
    r = build_audition([d], tmp_path / "pg", video=False)
    index = (tmp_path / "pg" / "index.html").read_text()
    assert r.videos == 0 and "<video " not in index and "not found" in index and r.trials == 0
    refs = _refs(index)
    assert refs and all((tmp_path / "pg" / x).is_file() for x in refs) and all(" " not in x for x in refs)
