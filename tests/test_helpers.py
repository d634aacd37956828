"""One helper per repeated job (issue 14, item 7): the JSON sanitiser, RMS, Praat seeds, deprecated CLI names."""

from __future__ import annotations

import json
import logging
import math

import numpy as np
import pytest

from bayes_sfc.cli.main import build_parser, configure_logging, main
from bayes_sfc.cli.options import deprecation_messages
from bayes_sfc.evaluation import metrics
from bayes_sfc.io import json_text, jsonable
from bayes_sfc.numeric import rms, rmse
from bayes_sfc.seeds import PRAAT_SEED_MAX, praat_seed


def test_jsonable_covers_numpy_and_the_options_of_every_former_copy():
    x = {"f": np.float32(0.25), "i": np.int64(3), "b": np.bool_(False), "a": np.arange(3.0), "t": (1, 2),
         "nan": float("nan"), np.int16(7): [np.float64(-1e-12), 1.23456789]}
    assert jsonable(x) == {"f": 0.25, "i": 3, "b": False, "a": [0.0, 1.0, 2.0], "t": [1, 2], "nan": None,
                           "7": [-1e-12, 1.23456789]}
    kept = jsonable(x, nan="keep", decimals=6)
    assert math.isnan(kept["nan"]) and kept["7"] == [0.0, 1.234568]              # -0.0 written as 0.0
    assert jsonable(123456.0, digits=3) == 123000.0
    assert jsonable({2: 1, 10: 2}, str_keys=False) == {2: 1, 10: 2}             # integer keys sort as numbers
    assert json_text({10: 1, 2: float("inf")}) == '{\n  "2": null,\n  "10": 1\n}\n'
    json.dumps(jsonable(x), allow_nan=False)
    with pytest.raises(ValueError):
        jsonable(1.0, nan="nope")


def test_rms_and_rmse_are_the_one_implementation():
    assert metrics.rmse is rmse
    a = np.array([1.0, 2.0, np.nan, 4.0])
    b = np.array([1.5, np.nan, 3.0, 2.0])
    assert rmse(a, b) == pytest.approx(np.sqrt((0.25 + 4.0) / 2))
    assert rmse(a, b, mask=[True, True, True, False]) == pytest.approx(0.5)
    assert math.isnan(rmse([np.nan], [1.0])) and math.isnan(rms([]))
    assert rms([3.0, -4.0, np.inf]) == pytest.approx(np.sqrt(12.5))


def test_praat_seeds_are_stable_and_in_range():
    import hashlib

    h = hashlib.sha256(b"bayes_sfc.convert:5:2").digest()                     # the formula convert has always used
    assert praat_seed("bayes_sfc.convert", 5, 2) == int.from_bytes(h[:4], "little") % (2 ** 31 - 1)
    s = praat_seed("x", rng=np.random.default_rng(0))
    assert 1 <= s < PRAAT_SEED_MAX and s == praat_seed("x", rng=np.random.default_rng(0))


@pytest.mark.parametrize("argv, old, dest, value", [
    (["fit", "F", "--out", "M", "--samples", "7"], "--samples", "nuts_samples", 7),
    (["demo", "--held-out", "s3"], "--held-out", "hold_out", "s3"),
])
def test_deprecated_option_names_still_work_and_say_so(argv, old, dest, value):
    args = build_parser().parse_args(argv)
    assert getattr(args, dest) == value
    msgs = deprecation_messages(args)
    assert len(msgs) == 1 and old in msgs[0] and "--" + dest.replace("_", "-") in msgs[0]
    new = build_parser().parse_args([a if a != old else "--" + dest.replace("_", "-") for a in argv])
    assert getattr(new, dest) == value and deprecation_messages(new) == []


def test_the_deprecated_fit_samples_is_range_checked(capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["fit", "F", "--out", "M", "--samples", "0"])
    assert e.value.code == 2 and "argument --samples: must be an integer" in capsys.readouterr().err


def test_the_cli_logs_the_deprecation_once(tmp_path, capsys):
    try:
        rc = main(["fit", str(tmp_path / "none"), "--out", str(tmp_path / "m"), "--samples", "5", "--samples", "6"])
    finally:
        configure_logging(logging.WARNING)
    err = capsys.readouterr().err
    assert rc == 2 and err.count("--samples is deprecated") == 1 and "use --nuts-samples" in err
