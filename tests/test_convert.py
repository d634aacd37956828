"""Neutral take → N expressive variants (SPEC §1 "Generation", §2 "Variants"), API and CLI.

One tiny model is fitted once per session on a 3-sentence generated corpus and
reused by every test here.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from bayes_sfc.cli.main import main
from bayes_sfc.errors import AlignmentError, InputError, OutputError, UnknownStyleError

STYLE = "ironic"
TAKE = "male1_s02_neutral"       # 12 syllables, the longest sentence of the tiny corpus
SHORT = "male1_s03_neutral"      # 3 syllables


@pytest.fixture(scope="session")
def tiny(tmp_path_factory):
    """(corpus dir, corpus, fitted model, model dir) of the tiny embedded corpus."""
    from bayes_sfc.corpus.directory import read_directory_corpus
    from bayes_sfc.features.extract import extract_features
    from bayes_sfc.inference.fit import DiagnosticsWarning, fit_model
    from bayes_sfc.models.store import load_model, save_model
    from bayes_sfc.synthetic import generate_corpus

    root = tmp_path_factory.mktemp("convert")
    d = generate_corpus(root / "corpus", seed=0, n_sentences=3)
    corpus = read_directory_corpus(d)
    fs = extract_features(corpus)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DiagnosticsWarning)
        model = fit_model(fs, seed=0, steps=300, num_draws=50, baseline_steps=200)
    mdir = save_model(model, root / "model")
    return {"dir": Path(d), "corpus": corpus, "model": load_model(mdir), "model_dir": mdir}


def _take(tiny, uid=TAKE):
    d = tiny["dir"]
    return d / f"{uid}.wav", d / f"{uid}.TextGrid", d / f"{uid}.csv"


def _sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _convert(tiny, out, *, uid=TAKE, wav=None, textgrid=None, motion=True, **kw):
    from bayes_sfc.synthesis.convert import convert

    w, t, m = _take(tiny, uid)
    kw.setdefault("style", STYLE)
    return convert(tiny["model"], wav=wav or w, textgrid=textgrid or t, motion=(m if motion is True else motion),
                   out=out, model_path=tiny["model_dir"], **kw)


def _cli_args(tiny, out, *, uid=TAKE, samples=3, seed=0, extra=()):
    w, t, m = _take(tiny, uid)
    return ["convert", "--model", str(tiny["model_dir"]), "--wav", str(w), "--textgrid", str(t), "--motion", str(m),
            "--attitude", STYLE, "--samples", str(samples), "--seed", str(seed), "--out", str(out), "--quiet",
            *extra]


def _no_leftovers(out: Path):
    assert not [p.name for p in out.parent.iterdir() if p.name.startswith(f".{out.name}")], \
        "a temporary folder was left behind"


def _textgrid(path):
    from bayes_sfc.corpus.textgrid import read_textgrid

    return read_textgrid(path)


def _tier(path, name):
    import parselmouth
    from parselmouth.praat import call

    tg = parselmouth.read(str(path))
    n = int(call(tg, "Get number of tiers"))
    k = next(i for i in range(1, n + 1) if call(tg, "Get tier name", i) == name)
    out = []
    for j in range(1, int(call(tg, "Get number of intervals", k)) + 1):
        out.append((call(tg, "Get start time of interval", k, j), call(tg, "Get end time of interval", k, j),
                    call(tg, "Get label of interval", k, j)))
    return out


@pytest.fixture(scope="module")
def conv3(tiny, tmp_path_factory):
    out = tmp_path_factory.mktemp("conv3") / "out"
    res = _convert(tiny, out, samples=3, seed=0)
    return res, out


# ----------------------------------------------------------------------------- a good conversion

def test_three_variants_written(tiny, conv3):
    res, out = conv3
    names = {f"variant_{i:02d}{ext}" for i in (1, 2, 3) for ext in (".wav", ".TextGrid", ".csv")}
    assert set(res.files) == names | {"manifest.json", "variants_f0.png"}
    assert set(p.name for p in out.iterdir()) == set(res.files)
    _no_leftovers(out)
    man = json.loads((out / "manifest.json").read_text(encoding="utf-8"))
    wav_in, _, mot_in = _take(tiny)
    info_in = sf.info(str(wav_in))
    n = tiny["corpus"][[u.id for u in tiny["corpus"]].index(TAKE)].n_syllables
    assert man["style"] == STYLE and man["samples"] == 3 and man["seed"] == 0
    assert man["input"]["n_syllables"] == n and man["input"]["sample_rate"] == info_in.samplerate
    assert man["input"]["mixed_to_mono"] is False
    assert man["model"]["path"] == str(tiny["model_dir"])
    assert [v["name"] for v in man["variants"]] == ["variant_01", "variant_02", "variant_03"]
    assert man["fallbacks"] == []                 # every fall-back would be listed here (and warned)
    from bayes_sfc.corpus.motion import read_motion_csv

    m_in = read_motion_csv(mot_in)
    for v in man["variants"]:
        name = v["name"]
        # every file's checksum is right
        assert set(v["sha256"]) == {f"{name}.wav", f"{name}.TextGrid", f"{name}.csv"}
        for f, h in v["sha256"].items():
            assert _sha(out / f) == h, f
        # predicted values, durations and measurements are all there, one per syllable
        assert np.asarray(v["predicted"]["f0_st"], float).shape == (n, 3)
        assert len(v["predicted"]["C"]) == n and len(v["predicted"]["energy_db_re_register"]) == n
        assert len(v["durations"]["syllable_targets_s"]) == n and len(v["durations"]["phone_factors"]) == n
        assert np.asarray(v["measured"]["f0_st"], float).shape == (n, 3)
        assert len(v["measured"]["energy_db"]) == n
        # audio: the input's rate, mono; the TextGrid ends where the audio ends
        y, sr = sf.read(str(out / f"{name}.wav"), always_2d=True)
        info = sf.info(str(out / f"{name}.wav"))
        assert sr == info_in.samplerate and y.shape[1] == 1 and info.subtype == info_in.subtype
        dur = y.shape[0] / sr
        assert v["durations"]["total_s"] == pytest.approx(dur, abs=1e-9)
        al = _textgrid(out / f"{name}.TextGrid")
        assert al.xmax == pytest.approx(dur, abs=1e-9)
        assert al.phones[-1].end == pytest.approx(dur, abs=1e-9)
        # motion: the input's channels, warped onto the new duration
        m = read_motion_csv(out / f"{name}.csv")
        assert m.channels == m_in.channels
        assert m.times[0] == 0.0 and dur - 1.0 / m_in.fps <= m.times[-1] < dur
        assert m.fps == pytest.approx(m_in.fps, rel=1e-3)
        assert np.all(np.isfinite(m.values))


def test_png_is_a_png(conv3):
    _, out = conv3
    assert (out / "variants_f0.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_output_follows_targets(tiny, conv3):
    """Praat's f0 on the written audio at the written TextGrid's nuclei, their energy, their durations."""
    from bayes_sfc.features.acoustic import AcousticSettings, measure_pitch, nucleus_energy, stylise_f0
    from bayes_sfc.synthesis.convert import load_neutral
    from bayes_sfc.synthesis.psola import sound

    res, out = conv3
    man = json.loads((out / "manifest.json").read_text(encoding="utf-8"))
    wav_in, tg_in, _ = _take(tiny)
    inp = load_neutral(wav_in, tg_in)
    assert man["input"]["register_hz"] == pytest.approx(inp.register_hz)
    syl = inp.utt.syllables
    for v in man["variants"]:
        name = v["name"]
        assert v["measured"]["f0_rms_diff_st"] < 1.0, name
        # durations: the written syllable tier gives the targets (start to next start)
        syl_tier = [iv for iv in _tier(out / f"{name}.TextGrid", "syllables") if iv[2]]
        assert [iv[2] for iv in syl_tier] == [s.text for s in syl]
        starts = np.array([iv[0] for iv in syl_tier])
        spans = np.append(np.diff(starts), syl_tier[-1][1] - syl_tier[-1][0])
        np.testing.assert_allclose(spans, v["durations"]["syllable_targets_s"], atol=0.002)
        # the written phones are the manifest's (zero-length ones left out)
        al = _textgrid(out / f"{name}.TextGrid")
        y, sr = sf.read(str(out / f"{name}.wav"))
        written = [(p.label, p.start, p.end) for p in al.phones]
        listed = [tuple(p) for p in v["durations"]["phones"] if p[2] > p[1]]
        if len(written) == len(listed) + 1:              # audio a little longer than planned: a filler pause
            assert written[-1][0] == "" and written[-1][2] - written[-1][1] < 2.0 / sr
            written = written[:-1]
        assert [w[0] for w in written] == [p[0] for p in listed]
        np.testing.assert_allclose([w[1:] for w in written], [p[1:] for p in listed], atol=1.0 / sr)
        # one stretch factor per syllable on the written phones
        sp_in = [p for p in inp.utt.phones if not p.is_pause]
        sp_out = [p for p in al.phones if not p.is_pause]
        assert [p.label for p in sp_in] == [p.label for p in sp_out]
        j, nuclei = 0, []
        for i, s in enumerate(syl):
            for p in s.phones:
                assert sp_out[j].duration == pytest.approx(v["durations"]["phone_factors"][i] * p.duration, abs=0.001)
                j += 1
            nuclei.append((sp_out[j - len(s.phones) + s.nucleus].start, sp_out[j - len(s.phones) + s.nucleus].end))
        # f0 and energy measured here, on the file, at the TextGrid's nuclei
        tr = measure_pitch(sound(y, sr), floor=inp.pitch_range[0], ceiling=inp.pitch_range[1])
        f0 = np.stack([stylise_f0(tr, a, b, inp.register_hz, settings=AcousticSettings()) for a, b in nuclei])
        target = np.asarray(v["predicted"]["f0_st"], float)
        ok = np.isfinite(f0)
        assert ok.mean() > 0.8
        assert np.sqrt(np.mean((f0[ok] - target[ok]) ** 2)) < 1.0, name
        en = np.array([nucleus_energy(y, sr, a, b) for a, b in nuclei])
        np.testing.assert_allclose(en, v["measured"]["energy_target_db"], atol=1.0)
        np.testing.assert_allclose(np.asarray(v["measured"]["energy_target_db"]),
                                   man["input"]["energy_ref_db"] + np.asarray(v["predicted"]["energy_db_re_register"]),
                                   atol=1e-9)


# ----------------------------------------------------------------------------- reproducibility

@pytest.fixture(scope="module")
def cli_runs(tiny, tmp_path_factory):
    root = tmp_path_factory.mktemp("cli_runs")
    outs = {}
    for tag, seed in (("a", 0), ("b", 0), ("c", 1)):
        outs[tag] = root / tag
        assert main(_cli_args(tiny, outs[tag], seed=seed)) == 0
    return outs


def test_cli_convert_prints_summary(tiny, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(_cli_args(tiny, out, samples=1)) == 0
    cap = capsys.readouterr()
    assert "1 variants of 12 syllables" in cap.out and "variant_01" in cap.out and str(out) in cap.out
    assert cap.err.strip() == ""


def test_same_seed_same_bytes(cli_runs):
    a, b = cli_runs["a"], cli_runs["b"]
    names = sorted(p.name for p in a.iterdir())
    assert names == sorted(p.name for p in b.iterdir())
    # every file, the PNG included (matplotlib's "Software" metadata is turned off), is byte-identical
    for f in names:
        assert _sha(a / f) == _sha(b / f), f


def test_other_seed_other_variants(cli_runs):
    a, c = cli_runs["a"], cli_runs["c"]
    for i in (1, 2, 3):
        assert _sha(a / f"variant_{i:02d}.wav") != _sha(c / f"variant_{i:02d}.wav")
    ma = json.loads((a / "manifest.json").read_text())
    mc = json.loads((c / "manifest.json").read_text())
    assert ma["seed"] == 0 and mc["seed"] == 1
    assert ma["variants"][0]["predicted"]["f0_st"] != mc["variants"][0]["predicted"]["f0_st"]


def test_variant_keys_do_not_depend_on_count(tiny, tmp_path):
    r2 = _convert(tiny, tmp_path / "two", samples=2, seed=3, plot=False)
    r4 = _convert(tiny, tmp_path / "four", samples=4, seed=3, plot=False)
    for ext in (".wav", ".TextGrid", ".csv"):
        assert _sha(tmp_path / "two" / f"variant_02{ext}") == _sha(tmp_path / "four" / f"variant_02{ext}"), ext
    v2, v4 = r2.manifest["variants"][1], r4.manifest["variants"][1]
    assert v2["index"] == v4["index"] == 2 and v2["posterior_draw"] == v4["posterior_draw"]
    assert v2["sha256"] == v4["sha256"]
    assert _sha(tmp_path / "two" / "variant_01.wav") != _sha(tmp_path / "two" / "variant_02.wav")


# ----------------------------------------------------------------------------- bad input

def _cli_fails(argv, capsys, out: Path, *needles):
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("bayes-sfc: error: "), err
    for n in needles:
        assert n in err[0], err[0]
    assert not out.exists()
    _no_leftovers(out)
    return err[0]


def test_unknown_style(tiny, tmp_path, capsys):
    out = tmp_path / "out"
    with pytest.raises(UnknownStyleError) as e:
        _convert(tiny, out, style="furious")
    for s in tiny["model"].styles:
        assert s in str(e.value)
    argv = _cli_args(tiny, out)
    argv[argv.index("--attitude") + 1] = "furious"
    line = _cli_fails(argv, capsys, out, "furious", "known styles")
    assert all(s in line for s in tiny["model"].styles)


def test_unknown_actor(tiny, tmp_path, capsys):
    out = tmp_path / "out"
    with pytest.raises(UnknownStyleError, match="unknown actor 'nobody'.*male1"):
        _convert(tiny, out, actor="nobody")
    _cli_fails(_cli_args(tiny, out, extra=("--actor", "nobody")), capsys, out, "nobody", "female1", "male1")


def test_known_actor_converts(tiny, tmp_path):
    res = _convert(tiny, tmp_path / "out", actor="female1", samples=1, plot=False)
    assert res.manifest["actor"] == "female1"
    assert res.manifest["variants"][0]["measured"]["f0_rms_diff_st"] < 1.0


@pytest.mark.parametrize("wav_of,tg_of", [(SHORT, TAKE), (TAKE, SHORT)])
def test_wav_and_textgrid_of_different_takes(tiny, tmp_path, capsys, wav_of, tg_of):
    out = tmp_path / "out"
    wav, tg = _take(tiny, wav_of)[0], _take(tiny, tg_of)[1]
    with pytest.raises(AlignmentError, match="do not belong together"):
        _convert(tiny, out, wav=wav, textgrid=tg, motion=None)
    argv = _cli_args(tiny, out)
    argv[argv.index("--wav") + 1] = str(wav)
    argv[argv.index("--textgrid") + 1] = str(tg)
    _cli_fails(argv, capsys, out, tg.name, "do not belong together")


def test_existing_output_needs_force(tiny, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(OutputError, match="--force"):
        _convert(tiny, out)
    rc = main(_cli_args(tiny, out, samples=1))
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "out" in err[0] and "--force" in err[0]
    assert [p.name for p in out.iterdir()] == ["keep.txt"] and (out / "keep.txt").read_text() == "mine"
    _no_leftovers(out)
    assert main(_cli_args(tiny, out, samples=1, extra=("--force",))) == 0
    assert not (out / "keep.txt").exists() and (out / "variant_01.wav").is_file()
    _no_leftovers(out)


def test_write_failure_leaves_nothing(tiny, tmp_path, capsys, monkeypatch):
    real = sf.write
    calls = []

    def failing(*a, **k):
        calls.append(a[0])
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real(*a, **k)

    monkeypatch.setattr(sf, "write", failing)
    out = tmp_path / "out"
    with pytest.raises(OutputError, match="No space left on device"):
        _convert(tiny, out, samples=3, plot=False)
    assert len(calls) == 2 and not out.exists()
    _no_leftovers(out)
    calls.clear()
    _cli_fails(_cli_args(tiny, out, samples=3), capsys, out, "out", "No space left on device")
    assert len(calls) == 2
    # with --force, a failed run leaves the folder it would have replaced as it was
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    calls.clear()
    assert main(_cli_args(tiny, out, samples=3, extra=("--force",))) == 2
    assert "No space left on device" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
    _no_leftovers(out)


def _bad_motion(tiny, tmp_path, how):
    src = _take(tiny)[2]
    lines = src.read_text().splitlines()
    if how == "nan":
        cells = lines[5].split(",")
        cells[3] = "nan"
        lines[5] = ",".join(cells)
    else:
        lines = lines[:11]                       # 10 frames: a third of a second
    p = tmp_path / f"motion_{how}.csv"
    p.write_text("\n".join(lines) + "\n")
    return p


@pytest.mark.parametrize("how,needle", [("nan", "NaN"), ("short", "motion ends at")])
def test_bad_motion(tiny, tmp_path, capsys, how, needle):
    out = tmp_path / "out"
    m = _bad_motion(tiny, tmp_path, how)
    with pytest.raises(InputError, match=needle):
        _convert(tiny, out, motion=m)
    argv = _cli_args(tiny, out)
    argv[argv.index("--motion") + 1] = str(m)
    _cli_fails(argv, capsys, out, m.name, needle)


def test_zero_samples(tiny, tmp_path, capsys):
    out = tmp_path / "out"
    with pytest.raises(InputError, match="at least 1"):
        _convert(tiny, out, samples=0)
    with pytest.raises(SystemExit) as e:        # the parser refuses it (options.LIMITS)
        main(_cli_args(tiny, out, samples=0))
    err = capsys.readouterr().err.strip().splitlines()
    assert e.value.code == 2 and "argument --samples: must be an integer from 1 to" in err[-1]
    assert not out.exists()
    _no_leftovers(out)


# ----------------------------------------------------------------------------- other sample rates

@pytest.mark.parametrize("rate,channels", [(8000, 1), (48000, 2)])
def test_other_sample_rates(tiny, tmp_path, rate, channels):
    from scipy.signal import resample_poly

    wav, tg, _ = _take(tiny)
    y, sr = sf.read(str(wav))
    assert sr == 16000
    z = resample_poly(y, rate // 1000, 16)
    if channels == 2:
        z = np.stack([z, z], axis=1)
    w2 = tmp_path / f"take_{rate}.wav"
    sf.write(str(w2), z, rate, subtype="PCM_16")
    t2 = tmp_path / f"take_{rate}.TextGrid"
    shutil.copy(tg, t2)
    res = _convert(tiny, tmp_path / "out", wav=w2, textgrid=t2, samples=2, plot=False)
    m = res.manifest
    assert m["input"]["sample_rate"] == rate and m["input"]["channels"] == channels
    assert m["input"]["mixed_to_mono"] is (channels > 1)
    for v in m["variants"]:
        info = sf.info(str(tmp_path / "out" / f"{v['name']}.wav"))
        assert info.samplerate == rate and info.channels == 1
        assert _textgrid(tmp_path / "out" / f"{v['name']}.TextGrid").xmax == pytest.approx(info.frames / rate)
        assert v["measured"]["f0_rms_diff_st"] < 1.0
        np.testing.assert_allclose(v["measured"]["energy_db"], v["measured"]["energy_target_db"], atol=1.0)


def test_loud_input_is_limited_locally(tiny, tmp_path):
    """A take peaking over full scale: the look-ahead limiter keeps every written sample under the limit, turns
    down only the loud stretches (the cut varies per nucleus) and records the cut the energies then show."""
    from bayes_sfc.synthesis.convert import PEAK_LIMIT

    wav, tg, _ = _take(tiny)
    y, sr = sf.read(str(wav))
    loud = tmp_path / "loud.wav"
    sf.write(str(loud), 1.3 * y / np.abs(y).max(), sr, subtype="FLOAT")
    res = _convert(tiny, tmp_path / "out", wav=loud, samples=2, plot=False, motion=None)
    for v in res.manifest["variants"]:
        z, _ = sf.read(str(tmp_path / "out" / f"{v['name']}.wav"))
        assert np.abs(z).max() <= PEAK_LIMIT + 1e-6
        assert v["peak_before_limiting"] > PEAK_LIMIT and v["output_gain_db"] < -0.5
        cut = np.asarray(v["measured"]["limiter_gain_db"])
        assert cut.shape == (len(v["predicted"]["C"]),) and np.all(cut <= 1e-9)
        assert cut.max() > cut.min() + 0.5          # local, not one gain for the whole take
        meas, target = np.asarray(v["measured"]["energy_db"]), np.asarray(v["measured"]["energy_target_db"])
        np.testing.assert_allclose(meas, target + cut, atol=1.0)


# ----------------------------------------------------------------------------- a longer sentence than in training

def test_sentence_longer_than_training(tiny, tmp_path):
    import jax

    from bayes_sfc.corpus.textgrid import write_textgrid
    from bayes_sfc.models.posterior import predict_contours

    corpus = tiny["corpus"]
    longest = max(u.n_syllables for u in corpus)
    parts = [_take(tiny, "male1_s02_neutral"), _take(tiny, "male1_s01_neutral")]
    ys, phones, words, t0 = [], [], [], 0.0
    for wav, tg, _ in parts:
        y, sr = sf.read(str(wav))
        al = _textgrid(tg)
        phones += [(p.start + t0, p.end + t0, p.label) for p in al.phones]
        words += [(w.start + t0, w.end + t0, w.label) for w in al.words]
        ys.append(y)
        t0 += len(y) / sr
    wav, tg = tmp_path / "long.wav", tmp_path / "long.TextGrid"
    sf.write(str(wav), np.concatenate(ys), sr, subtype="PCM_16")
    write_textgrid(tg, xmax=t0, tiers=[("words", words), ("phones", phones)])
    res = _convert(tiny, tmp_path / "out", wav=wav, textgrid=tg, motion=None, samples=2, plot=True)
    n = res.manifest["input"]["n_syllables"]
    assert n == 19 > longest
    for v in res.manifest["variants"]:
        assert np.asarray(v["predicted"]["f0_st"]).shape == (n, 3)
        assert v["measured"]["f0_rms_diff_st"] < 1.0
    # the posterior band is wider where the generator extrapolates
    post = tiny["model"].generators
    band = {}
    for m in (longest, n):
        ds = predict_contours(post, m, actor=None, style=STYLE, key=jax.random.PRNGKey(0))
        band[m] = {g: float(ds[g].std("draw").mean()) for g in ("melody", "rhythm", "energy")}
    assert band[n]["melody"] > band[longest]["melody"], band


def test_baseline_conversion_is_one_deterministic_variant(tiny, tmp_path):
    actor = TAKE.split("_")[0]
    a = _convert(tiny, tmp_path / "a", method="baseline", actor=actor, samples=5)
    b = _convert(tiny, tmp_path / "b", method="baseline", actor=actor, samples=5, seed=7)
    assert a.manifest["method"] == "baseline" and len(a.manifest["variants"]) == 1
    assert a.manifest["variants"][0]["measured"]["f0_rms_diff_st"] < 1.0
    # no randomness in the baseline's contour: another seed gives the same targets
    assert a.manifest["variants"][0]["predicted"] == b.manifest["variants"][0]["predicted"]
    with pytest.raises(UnknownStyleError, match="needs --actor"):
        _convert(tiny, tmp_path / "c", method="baseline")


def test_process_draws_change_only_the_residual(tiny):
    from bayes_sfc.synthesis.variants import sample_variants

    a = sample_variants(tiny["model"], 6, style=STYLE, n_variants=3, seed=3, gv=False)
    b = sample_variants(tiny["model"], 6, style=STYLE, n_variants=3, seed=3, gv=False, process=False)
    assert [v.draw for v in a] == [v.draw for v in b]          # same posterior draws of the weights
    for va, vb in zip(a, b):
        for g in ("melody", "rhythm", "energy"):
            d = va.contours[g] - vb.contours[g]
            assert np.all(np.isfinite(d)) and np.abs(d).max() > 0
        # f0: the three points of a nucleus move by the same number of noise sds
        d = va.contours["melody"] - vb.contours["melody"]
        ratio = d / d[:, :1]
        assert np.allclose(ratio, ratio[0], atol=1e-5)


# ----------------------------------------------------------------------------- hostile use (issue 13)

def test_disk_full_while_writing_a_wav_libsndfile(tiny, tmp_path, capsys, monkeypatch):
    """libsndfile's own error (not an OSError) on a full disk: one line, nothing left (defect 3)."""
    def failing(*a, **k):
        raise sf.LibsndfileError(2, "Error writing: ")

    monkeypatch.setattr(sf, "write", failing)
    out = tmp_path / "out"
    _cli_fails(_cli_args(tiny, out, samples=2), capsys, out, "out", "cannot write the output",
               "nothing was written")
    assert [p.name for p in tmp_path.iterdir()] == []


def test_convert_empty_out(tiny, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for extra in ((), ("--force",)):
        argv = _cli_args(tiny, "", extra=extra)
        assert main(argv) == 2
        assert "--out: empty path" in capsys.readouterr().err.strip().splitlines()[-1]
    assert list(tmp_path.iterdir()) == []


def test_two_concurrent_runs_same_out(tiny, tmp_path):
    """Two convert runs, same --out, no --force: one writes, the other fails with one line (defect 11)."""
    import os
    import subprocess
    import sys

    from conftest import ROOT

    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = [subprocess.Popen([sys.executable, "-m", "bayes_sfc", *_cli_args(tiny, out, samples=s, seed=s)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env) for s in (6, 2)]
    res = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    codes = sorted(rc for rc, _ in res)
    assert codes == [0, 2], res
    err = next(e for rc, e in res if rc == 2).strip().splitlines()[-1]
    assert err.startswith("bayes-sfc: error: ") and str(out) in err
    assert "another bayes-sfc run is writing this output" in err or "exists" in err
    winner = next(s for (rc, _), s in zip(res, (6, 2)) if rc == 0)
    man = json.loads((out / "manifest.json").read_text())
    assert man["seed"] == winner and len(man["variants"]) == winner     # the finished output was kept
    _no_leftovers(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_sigterm_during_convert_leaves_nothing(tiny, tmp_path):
    """SIGTERM while the variants are written: the temporary folder is removed (defect 10)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from conftest import ROOT

    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "bayes_sfc", *_cli_args(tiny, out, samples=300)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    t0 = time.monotonic()
    while time.monotonic() - t0 < 240 and p.poll() is None:
        tmps = [q for q in tmp_path.iterdir() if q.name.startswith(".out.") and q.name.endswith(".bayes_sfc-tmp")]
        if tmps and any(tmps[0].glob("variant_*.wav")):
            break
        time.sleep(0.1)
    assert p.poll() is None, "convert ended before the signal"
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 128 + signal.SIGTERM, err
    assert err.strip().splitlines()[-1] == "bayes-sfc: terminated by SIGTERM"
    assert list(tmp_path.iterdir()) == []


def test_variant_names_sort_with_many_samples(tiny, tmp_path):
    res = _convert(tiny, tmp_path / "out", samples=10, motion=None, plot=False)
    names = [v["name"] for v in res.manifest["variants"]]
    assert names[0] == "variant_01" and names[-1] == "variant_10" and names == sorted(names)


def test_independent_variants_draw_their_own_line_effects(tiny, cli_runs, tmp_path):
    """By default the variants of one call are repeated takes of one line (the manifest says so);
    ``--independent-variants`` gives each its own line-level draws, so the same seed gives other contours."""
    out = tmp_path / "indep"
    assert main(_cli_args(tiny, out, samples=3, seed=0, extra=("--independent-variants",))) == 0
    shared = json.loads((cli_runs["a"] / "manifest.json").read_text())
    indep = json.loads((out / "manifest.json").read_text())
    assert shared["variants_share_line"] is True and indep["variants_share_line"] is False
    assert [v["posterior_draw"] for v in shared["variants"]] == [v["posterior_draw"] for v in indep["variants"]]
    assert shared["variants"][0]["predicted"]["f0_st"] != indep["variants"][0]["predicted"]["f0_st"]


def test_self_copies_give_a_take_back_and_the_scores_read_them(tiny):
    """An expressive take converted onto itself (its own contours, PSOLA and WORLD) comes back close to the
    original in eGeMAPS terms; a copy that is the original itself scores zero distance and unchanged answers."""
    from bayes_sfc.evaluation.copies import copy_scores, self_copy_functionals
    from bayes_sfc.evaluation.egemaps_listener import egemaps_functionals, train_egemaps_listener
    from bayes_sfc.features.extract import extract_features

    fs = extract_features(tiny["corpus"], hash_files=False)
    takes = [k for k, u in enumerate(fs.utterances) if u["style"] != fs.neutral_style][:2]
    sets = (("psola", "psola", False), ("world", "world", False))
    X = self_copy_functionals(tiny["model"], fs, tiny["corpus"], takes, sets=sets)
    assert set(X) == {"psola", "world"} and all(v.shape == (2, 88) and np.isfinite(v).all() for v in X.values())
    by_id = {u.id: u for u in tiny["corpus"]}
    expr = [k for k, u in enumerate(fs.utterances) if u["style"] != fs.neutral_style]
    Xr = egemaps_functionals([by_id[fs.utterances[k]["id"]].audio for k in expr])
    u = [fs.utterances[k] for k in expr]
    lis = train_egemaps_listener(Xr, [x["style"] for x in u], speakers=[x["actor"] for x in u],
                                 sentences=[x["sentence"] for x in u])
    X0 = Xr[:2]
    res = copy_scores(X0, {**X, "same": X0.copy()}, truth=[x["style"] for x in u[:2]],
                      speakers=[x["actor"] for x in u[:2]], listeners=[lis, lis])
    assert res["same"]["egemaps_mean_abs_dz"] == 0.0 and res["same"]["unchanged_answer_fraction"] == 1.0
    assert res["same"]["egemaps_median_abs_dz"] == 0.0
    far = X0.copy()
    far[:, 0] += 1e6                    # one functional far out: the mean moves, the median hardly
    r2 = copy_scores(X0, {"far": far}, truth=[x["style"] for x in u[:2]], speakers=[x["actor"] for x in u[:2]],
                     listeners=[lis, lis])["far"]
    assert r2["egemaps_mean_abs_dz"] > 100.0 and r2["egemaps_median_abs_dz"] == 0.0
    for name in ("psola", "world"):
        assert 0.0 < res[name]["egemaps_mean_abs_dz"] < 1.5, (name, res[name])
        assert 0.0 <= res[name]["unchanged_answer_fraction"] <= 1.0
