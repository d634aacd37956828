"""One tiny fitted model (3-sentence embedded corpus, 300 SVI steps), shared by the issue-12 tests.

Built on first use and cached for the whole pytest process (``tiny_model()``),
so test files that need it fit it once between them; conversions of it are
cached the same way (``tiny_conversion(style, ...)``).
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
import warnings
from pathlib import Path

_CACHE: dict = {}
TAKE = "male1_s03_neutral"        # 3 syllables: quick conversions
LONG_TAKE = "male1_s02_neutral"   # 12 syllables


def _root() -> Path:
    if "root" not in _CACHE:
        d = Path(tempfile.mkdtemp(prefix="bayes_sfc_tiny12_"))
        atexit.register(shutil.rmtree, d, ignore_errors=True)
        _CACHE["root"] = d
    return _CACHE["root"]


def tiny_model() -> dict:
    """{"dir": corpus folder, "model_dir": model folder, "model": FittedModel}."""
    if "model" not in _CACHE:
        from bayes_sfc.features.extract import extract_features
        from bayes_sfc.corpus.directory import read_directory_corpus
        from bayes_sfc.inference.fit import DiagnosticsWarning, fit_model
        from bayes_sfc.models.store import load_model, save_model
        from bayes_sfc.synthetic import generate_corpus

        root = _root()
        d = generate_corpus(root / "corpus", seed=0, n_sentences=3)
        fs = extract_features(read_directory_corpus(d))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DiagnosticsWarning)
            model = fit_model(fs, seed=0, steps=300, num_draws=50, baseline_steps=200)
        mdir = save_model(model, root / "model")
        _CACHE["model"] = {"dir": Path(d), "model_dir": Path(mdir), "model": load_model(mdir)}
    return _CACHE["model"]


def take(uid: str = TAKE) -> tuple[Path, Path, Path]:
    d = tiny_model()["dir"]
    return d / f"{uid}.wav", d / f"{uid}.TextGrid", d / f"{uid}.csv"


def tiny_conversion(style: str | None = "ironic", *, uid: str = TAKE, samples: int = 2, seed: int = 0,
                    motion: bool = True, intensity: float = 1.0, blend: dict | None = None) -> Path:
    """Folder of a cached conversion of the tiny model (do not modify it: copy it first)."""
    key = ("conv", style, uid, samples, seed, motion, intensity, tuple(sorted((blend or {}).items())))
    if key not in _CACHE:
        from bayes_sfc.synthesis.convert import convert

        t = tiny_model()
        w, tg, m = take(uid)
        out = _root() / f"conv_{len(_CACHE)}_{style}_{uid}_{samples}_{seed}_{int(motion)}"
        convert(t["model"], wav=w, textgrid=tg, motion=m if motion else None, style=style, samples=samples,
                seed=seed, out=out, model_path=t["model_dir"], intensity=intensity, blend=blend)
        _CACHE[key] = out
    return _CACHE[key]
