"""Bad input through the CLI: one line naming the file, exit status 2, no output left behind."""

from __future__ import annotations

import numpy as np
import pytest
import soundfile as sf

from bayes_sfc.cli.main import main
from bayes_sfc.corpus.textgrid import write_textgrid

from conftest import TOY_PHONES, TOY_SR, toy_signal, write_toy_textgrid


def _corpus_dir(tmp_path, *, phones=TOY_PHONES, wav_bytes=None, samples=None, tg_tiers=None, manifest=None):
    d = tmp_path / "corpus"
    d.mkdir()
    wav, tg = d / "t1.wav", d / "t1.TextGrid"
    if wav_bytes is not None:
        wav.write_bytes(wav_bytes)
    else:
        sf.write(wav, toy_signal(phones) if samples is None else samples, TOY_SR)
    if tg_tiers is not None:
        write_textgrid(tg, xmax=phones[-1][2], tiers=tg_tiers)
    else:
        write_toy_textgrid(tg, phones)
    (d / "manifest.csv").write_text(manifest or "audio,textgrid,actor,style,sentence,take\n"
                                    "t1.wav,t1.TextGrid,a,neutral,s1,1\n")
    return d


def _run(tmp_path, corpus, capsys):
    out = tmp_path / "features"
    rc = main(["extract", str(corpus), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    return rc, err, out


def _check(rc, err, out, *needles):
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("bayes-sfc: error: ")
    for n in needles:
        assert n in err[0], err[0]
    assert not out.exists()
    assert not list(out.parent.glob(".features*"))  # no temporary left over


def test_good_corpus_extracts(tmp_path, capsys):
    d = _corpus_dir(tmp_path)
    rc = main(["extract", str(d), "--out", str(tmp_path / "features"), "--quiet"])
    assert rc == 0 and (tmp_path / "features" / "arrays.npz").is_file()
    assert "3 syllables" in capsys.readouterr().out


def test_missing_corpus(tmp_path, capsys):
    _check(*_run(tmp_path, tmp_path / "nothing", capsys), "nothing", "not found")


def test_manifest_names_missing_file(tmp_path, capsys):
    d = _corpus_dir(tmp_path, manifest="audio,textgrid,actor,style,sentence\nt1.wav,gone.TextGrid,a,neutral,s1\n")
    _check(*_run(tmp_path, d, capsys), "manifest.csv", "gone.TextGrid", "does not exist")


def test_manifest_missing_column(tmp_path, capsys):
    d = _corpus_dir(tmp_path, manifest="audio,textgrid,actor\nt1.wav,t1.TextGrid,a\n")
    _check(*_run(tmp_path, d, capsys), "manifest.csv", "style")


def test_corrupt_wav(tmp_path, capsys):
    d = _corpus_dir(tmp_path, wav_bytes=b"RIFF\x10\x00\x00\x00WAVEjunkjunkjunk" * 3)
    _check(*_run(tmp_path, d, capsys), "t1.wav", "not a readable audio file")


def test_empty_wav(tmp_path, capsys):
    d = _corpus_dir(tmp_path, samples=np.zeros(0))
    _check(*_run(tmp_path, d, capsys), "t1.wav", "no samples")


def test_textgrid_without_phone_tier(tmp_path, capsys):
    d = _corpus_dir(tmp_path, tg_tiers=[("words", [(0.1, 0.6, "pati")])])
    _check(*_run(tmp_path, d, capsys), "t1.TextGrid", "no phone tier")


def test_textgrid_longer_than_audio(tmp_path, capsys):
    d = _corpus_dir(tmp_path, samples=toy_signal()[: TOY_SR // 2])
    _check(*_run(tmp_path, d, capsys), "t1.TextGrid", "do not belong together")


def test_phone_outside_inventory(tmp_path, capsys):
    ph = [("q" if lab == "t" else lab, *rest) for lab, *rest in TOY_PHONES]
    d = _corpus_dir(tmp_path, phones=ph)
    _check(*_run(tmp_path, d, capsys), "t1.TextGrid", "'q' is not in the")


def test_syllable_without_vowel(tmp_path, capsys):
    tiers = [("phones", [(t0, t1, lab) for lab, t0, t1, *_ in TOY_PHONES]),
             ("syllables", [(0.10, 0.36, "pa"), (0.36, 0.42, "t"), (0.42, 0.60, "i"), (0.75, 1.02, "lu")])]
    d = _corpus_dir(tmp_path, tg_tiers=tiers)
    _check(*_run(tmp_path, d, capsys), "t1.TextGrid", "has no vowel")


def test_all_unvoiced_sentence(tmp_path, capsys):
    ph = [(lab, t0, t1, None, 0.05) for lab, t0, t1, *_ in TOY_PHONES]
    d = _corpus_dir(tmp_path, phones=ph)
    _check(*_run(tmp_path, d, capsys), "t1.wav", "no voiced frame")


def test_zero_length_interval(tmp_path, capsys):
    d = _corpus_dir(tmp_path)
    tg = d / "t1.TextGrid"
    text = tg.read_text()
    # make the "a" interval zero-length: its end equals its start
    text = text.replace('xmax = 0.36\n            text = "a"', 'xmax = 0.16\n            text = "a"')
    tg.write_text(text)
    _check(*_run(tmp_path, d, capsys), "t1.TextGrid")


def test_existing_output_not_overwritten(tmp_path, capsys):
    d = _corpus_dir(tmp_path)
    out = tmp_path / "features"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    rc = main(["extract", str(d), "--out", str(out), "--quiet"])
    assert rc == 2 and "--force" in capsys.readouterr().err
    assert (out / "keep.txt").read_text() == "mine"
