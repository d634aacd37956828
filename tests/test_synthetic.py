"""The embedded synthetic corpus: readable, deterministic, and true to its prototypes."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from bayes_sfc import __version__
from bayes_sfc.corpus.audio import audio_duration, load_audio
from bayes_sfc.corpus.directory import read_directory_corpus
from bayes_sfc.corpus.inventory import get_inventory
from bayes_sfc.corpus.textgrid import read_textgrid
from bayes_sfc.errors import InputError
from bayes_sfc.synthetic import (EXTRAPOLATION_SENTENCES, MOTION_CHANNELS, SENTENCES, STYLES,
                                 default_corpus_dir, ensure_corpus, generate_corpus, load_prototypes)
from bayes_sfc.synthetic import cache as cache_mod
from bayes_sfc.synthetic.prototypes import HEAD_CHANNELS, blink_shape, positions
from bayes_sfc.synthetic.speech import Warp

N_SENTENCES = 4


def _hashes(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


@pytest.fixture(scope="module")
def corpus_dir(tmp_path_factory) -> Path:
    return generate_corpus(tmp_path_factory.mktemp("synthetic") / "corpus", seed=0, n_sentences=N_SENTENCES)


@pytest.fixture(scope="module")
def corpus(corpus_dir):
    return read_directory_corpus(corpus_dir)


@pytest.fixture(scope="module")
def truth(corpus_dir):
    return load_prototypes(corpus_dir)


@pytest.fixture(scope="module")
def by_id(corpus):
    return {u.id: u for u in corpus}


def _expressive(truth):
    return [(tid, t) for tid, t in truth["takes"].items() if t["style"] != "neutral"]


# ----------------------------------------------------------------------------- constants
def test_sentence_list_spans_1_to_21_syllables():
    assert [s.id for s in SENTENCES] == [f"s{i:02d}" for i in range(1, 25)]
    counts = {s.n_syllables for s in SENTENCES}
    assert set(range(1, 22)) <= counts
    others = [s.n_syllables for s in SENTENCES if s.id not in EXTRAPOLATION_SENTENCES]
    extra = [s.n_syllables for s in SENTENCES if s.id in EXTRAPOLATION_SENTENCES]
    assert all(n < min(others) or n > max(others) for n in extra)


def test_styles_have_distinct_prototypes():
    assert len(STYLES) >= 7 and "neutral" in STYLES
    sigs = {(p.melody, p.rhythm, p.energy) for p in STYLES.values()}
    assert len(sigs) == len(STYLES)


def test_blink_shape_is_fast_close_slow_open():
    t = np.linspace(0, 0.6, 601)
    b = blink_shape(t)
    assert b[0] == 0 and b[-1] == pytest.approx(0, abs=1e-12) and b.max() == pytest.approx(1.0)
    peak = t[np.argmax(b)]
    assert peak < 0.6 - peak  # closing shorter than opening
    assert blink_shape(np.array([-0.1, 0.7])).tolist() == [0.0, 0.0]


def test_positions():
    x, final = positions(5)
    assert x.tolist() == [0, .25, .5, .75, 1] and final.tolist() == [0, 0, 0, 0, 1]
    x, final = positions(1)
    assert x.tolist() == [0] and final.tolist() == [1]


def test_warp_integrates_its_duration_tier():
    w = Warp([0.2, 0.5, 0.8, 1.0], [2.0, 0.5, 1.0], total=1.3)
    assert w.new_total == pytest.approx(0.2 + 0.6 + 0.15 + 0.2 + 0.3)
    b = w.forward(np.array([0.2, 0.5, 0.8, 1.0]))
    assert np.diff(b) == pytest.approx([0.6, 0.15, 0.2], abs=1e-3)
    u = np.linspace(0, 1.3, 50)
    assert w.inverse(w.forward(u)) == pytest.approx(u, abs=1e-6)


# ----------------------------------------------------------------------------- the corpus
def test_reads_as_directory_corpus(corpus, truth):
    assert corpus.actors == ("female1", "male1")
    assert len(corpus.styles) == 7 and corpus.styles[0] == "neutral"
    assert set(corpus.styles) == set(STYLES)
    assert corpus.sentences == tuple(s.id for s in SENTENCES[:N_SENTENCES])
    assert len(corpus) == 2 * 7 * N_SENTENCES
    assert len(corpus.pairs()) == 2 * 6 * N_SENTENCES
    expected = {s.id: s.n_syllables for s in SENTENCES}
    for u in corpus:
        assert u.inventory == "fr-ipa"
        assert u.motion is not None and u.motion.is_file()
        assert u.n_syllables == truth["takes"][u.id]["n_syllables"] == expected[u.sentence]
        assert not u.extra.get("dropped_fragments")


def test_same_seed_same_bytes_and_silent(corpus_dir, tmp_path, capfd):
    again = generate_corpus(tmp_path / "again", seed=0, n_sentences=N_SENTENCES)
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    h0, h1 = _hashes(corpus_dir), _hashes(again)
    assert h0.keys() == h1.keys()
    assert {"manifest.csv", "prototypes.json", "README.md"} <= h0.keys()
    assert len(h0) == 3 + 3 * 2 * 7 * N_SENTENCES
    assert h0 == h1
    # the folder exists now: no overwrite without force
    with pytest.raises(FileExistsError):
        generate_corpus(again, seed=0, n_sentences=N_SENTENCES)


def test_other_seed_other_bytes(corpus_dir, tmp_path):
    other = generate_corpus(tmp_path / "seed1", seed=1, n_sentences=N_SENTENCES)
    h0, h1 = _hashes(corpus_dir), _hashes(other)
    assert h0.keys() == h1.keys()
    changed = {n for n in h0 if h0[n] != h1[n]}
    assert "prototypes.json" in changed
    expressive = [n for n in h0 if n.endswith((".wav", ".csv")) and "neutral" not in n and n != "manifest.csv"]
    assert all(n in changed for n in expressive)
    # neutral audio and alignment are eSpeak's output: the seed does not touch them
    neutral = [n for n in h0 if "neutral" in n and n.endswith((".wav", ".TextGrid"))]
    assert neutral and not any(n in changed for n in neutral)


def test_prototypes_schema(corpus_dir, truth, tmp_path):
    assert truth["schema"] == "bayes_sfc.synthetic.prototypes" and truth["schema_version"] == 1
    for key in ("generator", "constants", "noise", "actors", "styles", "prototypes", "sentences",
                "motion_channels", "phone_mean_durations", "takes"):
        assert key in truth
    assert truth["generator"]["seed"] == 0 and truth["generator"]["package_version"] == __version__
    assert set(truth["styles"]) == set(STYLES)
    assert set(truth["prototypes"]["doubtful"]) == {"male1", "female1"}
    f = truth["actors"]["female1"]["factors"]["melody"]
    assert truth["prototypes"]["doubtful"]["female1"]["melody"]["final"] == pytest.approx(
        f * truth["styles"]["doubtful"]["melody"]["final"])
    assert 80 < truth["actors"]["male1"]["register_hz"] < 100
    assert 150 < truth["actors"]["female1"]["register_hz"] < 190
    assert len(truth["takes"]) == 2 * 7 * N_SENTENCES
    for tid, t in _expressive(truth):
        n = t["n_syllables"]
        assert np.shape(t["f0_delta_st"]) == np.shape(t["f0_delta_st_prototype"]) == (n, 3)
        for k in ("deltaC", "deltaC_prototype", "deltaC_realised", "stretch", "energy_delta_db",
                  "energy_delta_db_prototype", "energy_gain_db", "C"):
            assert len(t[k]) == n, k
        assert set(t["motion_delta"]) == set(truth["styles"][t["style"]]["motion"])
        assert all(len(v) == n for v in t["motion_delta"].values())
    # noise is small next to the prototype but present
    resid = np.concatenate([np.ravel(t["f0_delta_st"]) - np.ravel(t["f0_delta_st_prototype"])
                            for _, t in _expressive(truth)])
    assert 0.2 < resid.std() < 0.6
    # wrong schema versions are refused
    doc = json.loads((corpus_dir / "prototypes.json").read_text(encoding="utf-8"))
    doc["schema_version"] = 99
    bad = tmp_path / "prototypes.json"
    bad.write_text(json.dumps(doc), encoding="utf-8")
    with pytest.raises(InputError, match="schema version"):
        load_prototypes(tmp_path)
    with pytest.raises(InputError, match="not found"):
        load_prototypes(tmp_path / "nowhere")


def test_readme_describes_the_corpus(corpus_dir):
    text = (corpus_dir / "README.md").read_text(encoding="utf-8")
    for word in ("male1", "female1", "doubtful", "prototypes.json", SENTENCES[0].text):
        assert word in text


def test_textgrids_end_within_audio(corpus):
    for u in corpus:
        dur = audio_duration(u.audio)
        al = read_textgrid(u.textgrid)
        assert al.xmax <= dur + 1e-9
        assert max(p.end for p in al.phones) <= dur + 1e-9
        assert [t for t in al.tier_names] == ["words", "phones"]
        assert u.phones[0].is_pause and u.phones[0].end >= 0.199  # the 200 ms lead silence


def test_rhythm_follows_delta_c(by_id, truth):
    inv = get_inventory("fr-ipa")
    # stretch factors, measured on the TextGrids as the reader gives them
    for tid, t in _expressive(truth):
        u = by_id[tid]
        nu = by_id[f"{t['actor']}_{t['sentence']}_neutral"]
        de = np.array([s.duration + s.pause_after for s in u.syllables])
        dn = np.array([s.duration + s.pause_after for s in nu.syllables])
        assert de / dn == pytest.approx(np.array(t["stretch"]), rel=0.02)
    # lengthening coefficients recomputed from the read corpus (SPEC §1)
    durs: dict[str, list[float]] = {}
    for u in by_id.values():
        for s in u.syllables:
            for p in s.phones:
                durs.setdefault(inv.normalise(p.label), []).append(p.duration)
    dbar = {k: float(np.mean(v)) for k, v in durs.items()}

    def C(u):
        exp = np.array([0.4 * sum(dbar[inv.normalise(p.label)] for p in s.phones) + 0.6 * 0.19
                        for s in u.syllables])
        return np.array([s.duration + s.pause_after for s in u.syllables]) / exp - 1

    for tid, t in _expressive(truth):
        nu = by_id[f"{t['actor']}_{t['sentence']}_neutral"]
        assert C(by_id[tid]) - C(nu) == pytest.approx(np.array(t["deltaC"]), abs=0.01)
        assert np.array(t["deltaC_realised"]) == pytest.approx(np.array(t["deltaC"]), abs=0.01)


def _nucleus_energy(y, sr, s):
    n = s.nucleus_phone
    seg = y[int(round(n.start * sr)):int(round(n.end * sr))]
    return 10 * np.log10(np.mean(seg ** 2))


def test_energy_follows_its_delta(by_id, truth):
    cache = {}

    def audio(u):
        if u.id not in cache:
            cache[u.id] = load_audio(u.audio)
        return cache[u.id]

    for tid, t in _expressive(truth):
        u = by_id[tid]
        nu = by_id[f"{t['actor']}_{t['sentence']}_neutral"]
        (ye, sr), (yn, _) = audio(u), audio(nu)
        got = [_nucleus_energy(ye, sr, a) - _nucleus_energy(yn, sr, b) for a, b in zip(u.syllables, nu.syllables)]
        assert np.array(got) == pytest.approx(np.array(t["energy_delta_db"]), abs=0.1)


def test_f0_shift_in_long_nucleus(by_id, truth):
    import parselmouth

    def pitch(u):
        y, sr = load_audio(u.audio)
        floor = max(50.0, 0.55 * truth["actors"][u.actor]["register_hz"])
        return parselmouth.Sound(y, sr).to_pitch_ac(time_step=0.005, pitch_floor=floor, pitch_ceiling=600)

    errors = []
    for tid, t in _expressive(truth):
        u = by_id[tid]
        nu = by_id[f"{t['actor']}_{t['sentence']}_neutral"]
        # the longest nucleus before the last syllable (whose final rise or fall is steep)
        i = int(np.argmax([s.nucleus_phone.duration for s in nu.syllables[:-1]]))
        pe, pn = pitch(u), pitch(nu)
        ne, nn = u.syllables[i].nucleus_phone, nu.syllables[i].nucleus_phone
        fe = pe.get_value_at_time(0.5 * (ne.start + ne.end))
        fn = pn.get_value_at_time(0.5 * (nn.start + nn.end))
        assert np.isfinite(fe) and np.isfinite(fn), tid
        errors.append(12 * np.log2(fe / fn) - t["f0_delta_st"][i][1])
    assert np.abs(errors) == pytest.approx(0, abs=0.5)


def _motion(path):
    header = Path(path).read_text(encoding="utf-8").splitlines()[0].split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def test_motion_frames_blendshapes_and_blinks(corpus, truth):
    blinks_seen = 0
    for u in corpus:
        header, m = _motion(u.motion)
        assert header == ["time", *MOTION_CHANNELS]
        assert m[:, 0] == pytest.approx(np.arange(len(m)) / 30.0, abs=1e-6)
        dur = audio_duration(u.audio)
        assert m[-1, 0] <= dur < m[-1, 0] + 1 / 30 + 1e-9
        bs = m[:, 1 + len(HEAD_CHANNELS):]
        assert bs.min() >= 0.0 and bs.max() <= 1.0
        lid = m[:, header.index("eyeBlinkLeft")]
        onsets = truth["takes"][u.id]["blink_onsets"]
        for t0 in onsets:
            k = int(np.argmin(np.abs(m[:, 0] - (t0 + 0.1))))
            if m[k, 0] <= dur - 0.02:
                assert lid[k] > 0.9
                blinks_seen += 1
        if not onsets:
            assert lid.max() < 0.5
    assert blinks_seen >= 5


def test_expressive_motion_is_neutral_warped_plus_delta(by_id, truth):
    """Warping the neutral motion phone by phone onto the expressive timing and subtracting
    it leaves the per-syllable motion delta, at the syllables' middles (head channels)."""
    idx = {c: 1 + i for i, c in enumerate(MOTION_CHANNELS)}
    checked = 0
    for tid, t in _expressive(truth):
        u = by_id[tid]
        nu = by_id[f"{t['actor']}_{t['sentence']}_neutral"]
        _, me = _motion(u.motion)
        _, mn = _motion(nu.motion)
        te = [p.start for p in u.phones] + [u.phones[-1].end]
        tn = [p.start for p in nu.phones] + [nu.phones[-1].end]
        for ch, v in t["motion_delta"].items():
            if ch not in HEAD_CHANNELS:
                continue
            for s, want in zip(u.syllables, v):
                mid = 0.5 * (s.start + s.end)
                neutral_at = np.interp(np.interp(mid, te, tn), mn[:, 0], mn[:, idx[ch]])
                got = np.interp(mid, me[:, 0], me[:, idx[ch]]) - neutral_at
                assert got == pytest.approx(want, abs=0.25), (tid, ch)
                checked += 1
    assert checked > 50


# ----------------------------------------------------------------------------- cache
def test_default_corpus_dir_uses_cache_env(monkeypatch, tmp_path):
    monkeypatch.setenv("BAYES_SFC_CACHE", str(tmp_path))
    p = default_corpus_dir(3)
    assert p.parent == tmp_path and __version__ in p.name and p.name.endswith("seed3")
    monkeypatch.delenv("BAYES_SFC_CACHE")
    assert default_corpus_dir().parent == Path.home() / ".cache" / "bayes_sfc"


def test_ensure_corpus_generates_once(monkeypatch, tmp_path):
    monkeypatch.setenv("BAYES_SFC_CACHE", str(tmp_path))
    calls = []

    def fake(out, *, seed, force, progress, voice_quality=False):
        calls.append((Path(out), seed))
        Path(out).mkdir(parents=True)
        (Path(out) / "manifest.csv").write_text("x")
        (Path(out) / "prototypes.json").write_text("{}")
        return Path(out)

    monkeypatch.setattr("bayes_sfc.synthetic.cache.generate_corpus", fake)
    p = ensure_corpus(7)
    assert p == default_corpus_dir(7) and calls == [(p, 7)]
    assert ensure_corpus(7) == p and len(calls) == 1
    # the corpus with voice-quality prototypes is a folder of its own
    q = ensure_corpus(7, voice_quality=True)
    assert q == default_corpus_dir(7, voice_quality=True) != p and len(calls) == 2
    assert cache_mod._complete(p)
