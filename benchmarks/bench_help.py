"""Start-up of the command line: ``bayes-sfc --help``, each figure a ratio to a bare interpreter timed in the same run.

The wall-clock limits that ``tests/test_cli.py`` once asserted (0.5 s for
building the parser and its help text, 1.0 s for ``python -m bayes_sfc
--help``) failed on a loaded 2-core machine, so the tests keep only what
cannot flake (the help imports neither JAX, numpyro nor numpy) and the timing
lives here.  Printed, median of ``--repeat`` fresh processes each:

- **baseline**: ``python -c pass`` (interpreter start-up on this machine, now);
- **parser**: a fresh process that imports :mod:`bayes_sfc.cli.main`, builds
  the parser and formats the help (the old 0.5 s figure, start-up excluded:
  its time minus the baseline's);
- **--help**: ``python -m bayes_sfc --help`` (the old 1.0 s figure);

each as seconds and as a ratio to the baseline.  Seconds are for context;
compare the ratios across machines and loads.

Usage::

    python benchmarks/bench_help.py [--repeat 7] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: what each fresh process runs
COMMANDS = {
    "baseline": ["-c", "pass"],
    "parser": ["-c", "from bayes_sfc.cli.main import build_parser; build_parser().format_help()"],
    "help": ["-m", "bayes_sfc", "--help"],
}
#: the limits test_cli.py once asserted (s): parser (start-up excluded), --help
OLD_LIMITS = {"parser": 0.5, "help": 1.0}


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    return env


def fresh_seconds(args: list[str], *, repeat: int) -> list[float]:
    """Wall seconds of ``repeat`` fresh ``python ARGS`` processes (interleaving is the caller's)."""
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        subprocess.run([sys.executable, *args], env=_env(), capture_output=True, check=True)
        out.append(time.perf_counter() - t)
    return out


def help_timings(*, repeat: int = 7) -> dict:
    """Median seconds of each of :data:`COMMANDS` and their ratios to the bare interpreter.

    The three commands are interleaved, one round at a time, so that a change of
    load during the run hits them alike.
    """
    runs: dict[str, list[float]] = {k: [] for k in COMMANDS}
    for _ in range(repeat):
        for k, args in COMMANDS.items():
            runs[k] += fresh_seconds(args, repeat=1)
    med = {k: statistics.median(v) for k, v in runs.items()}
    base = med["baseline"]
    parser_only = max(med["parser"] - base, 0.0)
    return {"seconds": med, "runs": runs, "parser_minus_startup_s": parser_only,
            "ratio_to_baseline": {"parser": med["parser"] / base, "help": med["help"] / base},
            "old_limits_s": OLD_LIMITS,
            "within_old_limits": {"parser": parser_only < OLD_LIMITS["parser"], "help": med["help"] < OLD_LIMITS["help"]}}


def report(t: dict) -> list[str]:
    """The printed lines of :func:`help_timings`'s result."""
    s, r = t["seconds"], t["ratio_to_baseline"]
    return [f"bayes-sfc start-up, median of {len(t['runs']['baseline'])} fresh processes each:",
            f"  python -c pass (baseline):       {s['baseline']:.3f} s",
            f"  build parser + format help:      {s['parser']:.3f} s = {r['parser']:.2f} x baseline "
            f"({t['parser_minus_startup_s']:.3f} s over start-up; old test limit {OLD_LIMITS['parser']} s)",
            f"  python -m bayes_sfc --help:      {s['help']:.3f} s = {r['help']:.2f} x baseline "
            f"(old test limit {OLD_LIMITS['help']} s)"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=7, help="fresh processes per command (default 7)")
    ap.add_argument("--json", default=None, metavar="PATH", help="also write the timings here")
    a = ap.parse_args(argv)
    t = help_timings(repeat=a.repeat)
    print("\n".join(report(t)))
    if a.json:
        Path(a.json).write_text(json.dumps(t, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
