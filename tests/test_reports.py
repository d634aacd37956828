"""Report sections on small data: prototype recovery of the embedded corpus, rate pairs."""

from __future__ import annotations

import numpy as np
import pytest

from bayes_sfc.corpus.directory import read_directory_corpus
from bayes_sfc.reports.features import markdown, paired_deltas, rate_pair_section, synthetic_section
from bayes_sfc.features.extract import extract_features
from bayes_sfc.synthetic import generate_corpus, load_prototypes


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    d = generate_corpus(tmp_path_factory.mktemp("syn") / "c", seed=3, n_sentences=2)
    return d, extract_features(read_directory_corpus(d))


def test_prototype_recovery_on_tiny_corpus(tiny):
    d, fs = tiny
    sec = synthetic_section(fs, load_prototypes(d))
    assert sec["pairs"] == 2 * 2 * 6
    # measured deltas equal the applied ones up to PSOLA / pitch tracking
    assert sec["rmse_vs_applied"]["f0"] < 0.6
    assert sec["rmse_vs_applied"]["C"] < 0.01
    assert sec["rmse_vs_applied"]["energy"] < 0.1
    # and differ from the noise-free prototypes by about the documented noise
    assert 0.1 < sec["rmse_vs_prototype"]["energy"] < 1.0
    text = markdown({"synthetic": sec})
    assert "RMSE vs applied" in text


def test_paired_deltas_are_expressive_minus_neutral(tiny):
    _, fs = tiny
    d = paired_deltas(fs)[0]
    j, k = d["neutral"], d["expressive"]
    np.testing.assert_allclose(d["C"], fs.arrays["C"][fs.utterance_slice(k)] - fs.arrays["C"][fs.utterance_slice(j)])


def test_rate_pairs(fixtures_dir):
    from bayes_sfc.corpus.mfa_svg import svg_corpus

    fs = extract_features(svg_corpus(fixtures_dir / "mfa_rate_pairs"))
    r = rate_pair_section(fs)
    assert r["fast"]["mean_C"] < r["slow"]["mean_C"]


def test_every_report_has_one_interface_and_keeps_its_file_names():
    """``bayes-sfc report NAME`` looks NAME up in one table; each module has build(ctx) -> Report and FILES."""
    import inspect

    from bayes_sfc.cli.main import build_parser
    from bayes_sfc.reports import REPORTS, builder, files

    expected = {n: (f"{n.replace('-', '_')}.json", f"{n.replace('-', '_')}.md") for n in REPORTS}
    expected["evaluation"] = ("metrics.json", "evaluation.md")      # the names reports/ has always had
    assert set(REPORTS) == {"features", "generators", "sbc", "conversion", "visual", "evaluation", "audition",
                            "voice-quality", "voice-model"}
    for name in REPORTS:
        assert files(name) == expected[name]
        assert list(inspect.signature(builder(name)).parameters) == ["ctx"]
        assert build_parser().parse_args(["report", name]).which == name


def test_interval_agreement_is_the_nominal_level_for_the_same_distribution_and_less_for_a_narrower_one():
    from bayes_sfc.reports.generators_take import interval_agreement

    rng = np.random.default_rng(0)
    ref = rng.standard_normal((4000, 50))
    same = interval_agreement(ref, rng.standard_normal((4000, 50)))
    assert abs(same["inside"] - 0.9) < 0.01 and abs(same["width_ratio"] - 1.0) < 0.05
    narrow = interval_agreement(0.5 * ref, rng.standard_normal((4000, 50)))
    assert narrow["inside"] < 0.65 and abs(narrow["width_ratio"] - 0.5) < 0.03
    shifted = interval_agreement(ref + 1.0, rng.standard_normal((4000, 50)))
    assert shifted["inside"] < 0.8 and shifted["inside_q05"] <= shifted["inside"]


def test_the_committed_generators_report_renders_again_from_its_json():
    """``report --only`` re-reads the report in the folder: its JSON (NaN written as null, keys sorted) must give
    the same markdown rows as the run that wrote it (the rows may come in another order)."""
    import json
    from pathlib import Path

    from bayes_sfc.reports.generators import markdown

    root = Path(__file__).resolve().parents[1] / "reports"
    m = json.loads((root / "generators.json").read_text(encoding="utf-8"))
    wording = ("This run holds", "This report holds")     # the sentence was reworded after the committed run
    again = sorted(x for x in markdown(m).splitlines() if not x.startswith(wording))
    committed = sorted(x for x in (root / "generators.md").read_text(encoding="utf-8").splitlines()
                       if not x.startswith(wording))
    assert again == committed


def test_the_conversion_report_leaves_out_a_variant_the_extractor_cannot_measure(monkeypatch):
    """A variant with no voiced frame in the speaker's range is counted and named, not the end of the report."""
    from pathlib import Path
    from types import SimpleNamespace

    import bayes_sfc.reports.conversion as conv
    from bayes_sfc.errors import AudioError

    inp = SimpleNamespace(audio=Path("in.wav"))
    vutts = [SimpleNamespace(audio=Path(f"variant_0{i}.wav")) for i in (1, 2, 3)]
    vs = [{"name": f"variant_0{i}", "predicted": {"f0_st": [-15.0, -16.0, None]}} for i in (1, 2, 3)]
    calls = []

    def extractor(i, us, settings):
        calls.append([u.audio.name for u in us])
        if any(u.audio.name == "variant_02.wav" for u in us):
            raise AudioError(Path("variant_02.wav"), "no voiced frame in the whole take")
        return "features"

    monkeypatch.setattr(conv, "_extractor_pass", extractor)
    fsx, vs2, vutts2, unmeasured = conv._measurable(inp, vs, vutts, None)
    assert fsx == "features" and [v["name"] for v in vs2] == ["variant_01", "variant_03"]
    assert [u.audio.name for u in vutts2] == ["variant_01.wav", "variant_03.wav"]
    assert calls == [["variant_01.wav", "variant_02.wav", "variant_03.wav"], ["variant_01.wav", "variant_03.wav"]]
    assert unmeasured == [{"name": "variant_02", "reason": "no voiced frame in the whole take",
                           "f0_target_mean_st": -15.5}]
    line = conv._unmeasured_line([{"take": "03b01Nb", "style": "sadness", **unmeasured[0]}])
    assert "1 could not be measured" in line and "03b01Nb sadness variant_02" in line and "-15.5 st" in line
    assert conv._unmeasured_line([]) == "."

    def broken_input(i, us, settings):       # a problem with the input itself is not swallowed
        raise AudioError(Path("in.wav"), "empty")

    monkeypatch.setattr(conv, "_extractor_pass", broken_input)
    with pytest.raises(AudioError):
        conv._measurable(inp, vs, vutts, None)
