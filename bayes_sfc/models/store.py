"""The model store: a folder of npz arrays and a JSON manifest (no pickle).

::

    MODEL/
      model.json        kind, schema version, package version, features (path, hash),
                        actors, styles, groups, ramps, inference settings and diagnostics,
                        and the sha256 of every array file
      generators.npz    posterior draws (z, tau, sigma) and the scaler of the ramps-only generators
      take.npz          take-model posterior draws (sampled sites, θ per style)  (``--inputs neutral``)
      take_voice.npz    the voice-quality take model's draws (features extracted with ``--voice-quality``)
      gv.npz            GV posterior draws                          (if fitted)
      baseline.npz      deterministic baseline weights and point GV  (if fitted)
      blinks.npz        inter-blink-interval posterior               (with motion)
      visual.npz        NMF components of the face groups            (with motion)
      diagnostics.nc    arviz/xarray DataTree (ELBO or NUTS stats, predictive contours)

:func:`load_model` checks the kind, the schema version and every checksum, and
raises :class:`~bayes_sfc.errors.ModelStoreError` (one line naming the file)
for anything corrupt or foreign.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from .. import SCHEMA_VERSION, __version__
from ..errors import InputError
from ..io import atomic_dir, jsonable, read_manifest, sha256_file, sha256_json
from .baseline import baseline_from_arrays, baseline_to_arrays
from .blinks import blinks_from_arrays, blinks_to_arrays
from .data import GroupSpec, Scaler
from .generator_types import Dims, GeneratorConfig, z_size
from .gv import gv_from_arrays, gv_to_arrays
from .posterior import GeneratorPosterior
from .take import TakeConfig, layout_of, n_theta, tail_sites
from .take_posterior import TakePosterior, stored_sites

__all__ = ["FittedModel", "ModelStoreError", "save_model", "load_model", "KIND"]

KIND = "bayes_sfc.model"


class ModelStoreError(InputError):
    """A model folder that is missing, corrupt, foreign or of another schema version."""


@dataclass
class FittedModel:
    """Everything ``bayes-sfc fit`` produces."""

    generators: GeneratorPosterior
    gv: object | None = None          # bayes_sfc.models.gv.GVPosterior
    baseline: object | None = None    # bayes_sfc.models.baseline.BaselineModel
    meta: dict = field(default_factory=dict)
    diagnostics: object | None = None  # xarray.DataTree (not needed for prediction)
    blinks: object | None = None      # bayes_sfc.models.blinks.BlinkPosterior
    visual: dict | None = None        # NMF components of the face groups (nmf_<group>_components)
    take: object | None = None        # bayes_sfc.models.take_posterior.TakePosterior (inputs="neutral")
    take_voice: object | None = None  # the voice-quality take model (layout "voice"; features with voice quality)

    @property
    def styles(self) -> tuple:
        return self.generators.styles

    @property
    def actors(self) -> tuple:
        return self.generators.actors


def _npz_bytes(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez_compressed(buf, **{k: np.asarray(v) for k, v in arrays.items()})
    return buf.getvalue()


#: Keys left out of model.json: wall-clock timings differ run to run, and the same seed must give the same bytes.
TIMING_KEYS = frozenset({"timing", "wall_s", "compile_s", "run_s"})


def _without_timings(x):
    if isinstance(x, dict):
        return {k: _without_timings(v) for k, v in x.items() if k not in TIMING_KEYS}
    if isinstance(x, (list, tuple)):
        return [_without_timings(v) for v in x]
    return x


def save_model(model: FittedModel, path: str | Path, *, force: bool = False) -> Path:
    """Write ``model`` to the folder ``path`` atomically (timings are not saved: same seed, same bytes)."""
    path = Path(path)
    g = model.generators
    files = {"generators.npz": {**{f"draw_{k}": v for k, v in g.draws.items()},
                                "scaler_mean": g.scaler.mean, "scaler_sd": g.scaler.sd}}
    if model.gv is not None:
        files["gv.npz"] = gv_to_arrays(model.gv)
    if model.baseline is not None:
        files["baseline.npz"] = baseline_to_arrays(model.baseline)
    if model.blinks is not None:
        files["blinks.npz"] = blinks_to_arrays(model.blinks)
    if model.visual:
        files["visual.npz"] = dict(model.visual)
    take_docs = {}
    for file, field_, t in (("take.npz", "take_model", model.take), ("take_voice.npz", "take_voice_model",
                                                                      model.take_voice)):
        if t is not None:
            files[file] = {**{f"draw_{k}": v for k, v in t.draws.items()}, "scale": t.scale}
            take_docs[field_] = {"config": t.config._asdict(), "actors": list(t.actors), "styles": list(t.styles),
                                 "sentences": list(t.sentences), "neutral_style": t.neutral_style,
                                 "inference": t.inference}
    try:
        with atomic_dir(path, force=force) as tmp:
            sums = {}
            for name, arrays in files.items():
                (tmp / name).write_bytes(_npz_bytes(arrays))
                sums[name] = sha256_file(tmp / name)
            if model.diagnostics is not None:
                model.diagnostics.to_netcdf(tmp / "diagnostics.nc", engine="netcdf4")
            doc = {"kind": KIND, "schema_version": SCHEMA_VERSION, "package_version": __version__,
                   "files": sums,
                   "generators": {"config": g.config._asdict(), "dims": g.dims._asdict(),
                                  "actors": list(g.actors), "styles": list(g.styles),
                                  "groups": [s._asdict() for s in g.groups],
                                  "group_keys": [list(k) for k in g.group_keys], "inference": g.inference},
                   **take_docs, **model.meta}
            doc = jsonable(_without_timings(doc), nan="keep")
            doc[CHECKSUM_FIELD] = sha256_json(doc, field=CHECKSUM_FIELD)
            (tmp / "model.json").write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    except FileExistsError:
        raise ModelStoreError(path, "output exists; pass --force to replace it") from None
    return path


#: model.json's own checksum: sha256 of the manifest without this field (:func:`bayes_sfc.io.sha256_json`).
CHECKSUM_FIELD = "manifest_sha256"


def _check_dims(post: GeneratorPosterior, man: Path, npz: Path) -> None:
    """Every dimension in model.json against the others and against the arrays (one line naming the file)."""
    d, cfg = post.dims, post.config
    if not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in d):
        raise ModelStoreError(man, f"generators.dims must be positive integers, got {dict(d._asdict())}")
    if not (isinstance(cfg.hidden, int) and cfg.hidden > 0) or cfg.prior not in ("hierarchical", "independent"):
        raise ModelStoreError(man, f"generators.config is malformed ({dict(cfg._asdict())})")
    told = {"K": len(post.group_keys), "S": len(post.styles), "G": len(post.groups),
            "D": max((int(s.dim) for s in post.groups), default=0)}
    for name, n in told.items():
        if getattr(d, name) != n:
            raise ModelStoreError(man, f"generators.dims.{name} = {getattr(d, name)} disagrees with the manifest's "
                                       f"own lists ({n})")
    for a, s in post.group_keys:
        if a not in post.actors or s not in post.styles:
            raise ModelStoreError(man, f"group ({a}, {s}) names an unknown actor or style")
    z, sigma = post.draws["z"], post.draws["sigma"]
    n = z.shape[0]
    want = {"z": (n, z_size(d, cfg)), "sigma": (n, d.S, d.G, d.D)}
    if cfg.prior == "hierarchical":
        want["tau"] = (n, 2, d.G, 1, d.D)
    for name, shape in want.items():
        arr = post.draws.get(name)
        if arr is None or tuple(arr.shape) != shape:
            raise ModelStoreError(npz, f"draw_{name} has shape {None if arr is None else tuple(arr.shape)}, but "
                                       f"generators.dims and config in model.json give {shape}")
    for name in ("mean", "sd"):
        arr = np.asarray(getattr(post.scaler, name))
        if arr.shape != (d.G, d.D):
            raise ModelStoreError(npz, f"scaler_{name} has shape {arr.shape}, expected ({d.G}, {d.D})")
    if n < 1:
        raise ModelStoreError(npz, "no posterior draw")


def _load_npz(path: Path, expected: str) -> dict:
    if not path.is_file():
        raise ModelStoreError(path, "array file listed in model.json is missing")
    if sha256_file(path) != expected:
        raise ModelStoreError(path, "array file does not match its checksum in model.json (corrupt or edited)")
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except Exception as e:
        raise ModelStoreError(path, f"unreadable arrays ({e.__class__.__name__})") from None


def load_model(path: str | Path, *, diagnostics: bool = False) -> FittedModel:
    """Read and validate a model folder written by :func:`save_model`."""
    path = Path(path)
    man = path / "model.json"
    if not path.is_dir():
        raise ModelStoreError(path, "model folder not found")
    if not man.is_file():
        raise ModelStoreError(path, "not a bayes_sfc model (model.json missing)")
    doc = read_manifest(man, field="kind", value=KIND, version=SCHEMA_VERSION, error=ModelStoreError,
                        what="bayes_sfc model manifest")
    if doc.get(CHECKSUM_FIELD) != sha256_json(doc, field=CHECKSUM_FIELD):
        raise ModelStoreError(man, "manifest does not match its own checksum (corrupt or edited)"
                              if CHECKSUM_FIELD in doc else "manifest has no checksum (written by an older version?)")
    try:
        gdoc = doc["generators"]
        files = doc["files"]
        arr = _load_npz(path / "generators.npz", files["generators.npz"])
        draws = {k[len("draw_"):]: v for k, v in arr.items() if k.startswith("draw_")}
        post = GeneratorPosterior(
            config=GeneratorConfig(**gdoc["config"]), dims=Dims(**gdoc["dims"]), draws=draws,
            actors=tuple(gdoc["actors"]), styles=tuple(gdoc["styles"]),
            groups=tuple(GroupSpec(**s) for s in gdoc["groups"]),
            group_keys=tuple(tuple(k) for k in gdoc["group_keys"]),
            scaler=Scaler(mean=arr["scaler_mean"], sd=arr["scaler_sd"]), inference=gdoc.get("inference", {}))
        if "z" not in draws or draws["z"].ndim != 2 or "sigma" not in draws:
            raise ModelStoreError(path / "generators.npz", "posterior draws are missing or malformed")
        _check_dims(post, man, path / "generators.npz")
        gv = baseline = None
        if "gv.npz" in files:
            gv = gv_from_arrays(_load_npz(path / "gv.npz", files["gv.npz"]))
        if "baseline.npz" in files:
            baseline = baseline_from_arrays(_load_npz(path / "baseline.npz", files["baseline.npz"]))
        blinks = visual = None
        if "blinks.npz" in files:
            blinks = blinks_from_arrays(_load_npz(path / "blinks.npz", files["blinks.npz"]))
        if "visual.npz" in files:
            visual = _load_npz(path / "visual.npz", files["visual.npz"])
        take = take_voice = None
        if "take.npz" in files:
            take = _load_take(path / "take.npz", files["take.npz"], doc["take_model"])
        if "take_voice.npz" in files:
            take_voice = _load_take(path / "take_voice.npz", files["take_voice.npz"], doc["take_voice_model"])
    except ModelStoreError:
        raise
    except (KeyError, TypeError, ValueError) as e:
        raise ModelStoreError(man, f"manifest lacks or mangles a field ({e.__class__.__name__}: {e})") from None
    meta = {k: v for k, v in doc.items() if k not in ("kind", "schema_version", "files", "generators", "take_model",
                                                     "take_voice_model")}
    tree = None
    if diagnostics and (path / "diagnostics.nc").is_file():
        tree = xr.open_datatree(path / "diagnostics.nc", engine="netcdf4")
    return FittedModel(generators=post, gv=gv, baseline=baseline, meta=meta, diagnostics=tree, blinks=blinks,
                       visual=visual, take=take, take_voice=take_voice)


def _load_take(path: Path, checksum: str, tdoc: dict):
    """The take-model posterior, every site checked against the manifest's dimensions."""
    arr = _load_npz(path, checksum)
    draws = {k[len("draw_"):]: v for k, v in arr.items() if k.startswith("draw_")}
    # fields a model saved before them lacks, at the values it was fitted with (Gaussian residuals, ...)
    config = TakeConfig(**{"sd_centring": "none", "scale_prior": "halfnormal", "student": (), "student_df": 4.0,
                           "take_sd_spread": 0.5, "position_slope": False, "student_take": (),
                           "corr_by_style": False, "take_slope": False, **tdoc["config"]})
    # JSON gives lists; the config is hashed
    config = config._replace(student=tuple(config.student), student_take=tuple(config.student_take))
    try:
        tail_sites(config)
        lay = layout_of(config)
    except ValueError as e:
        raise ModelStoreError(path, f"model.json: {e}") from None
    S, A, J = len(tdoc["styles"]), len(tdoc["actors"]), len(tdoc["sentences"])
    if config.layout == "voice" and "scale" in arr and arr["scale"].ndim == 1 and arr["scale"].size < lay.n_out:
        raise ModelStoreError(path, f"the {config.layout} take model has {arr['scale'].shape[0]} outputs, this "
                                    f"version's has {lay.n_out} ({', '.join(lay.outputs)}): it was saved by an older "
                                    "version; fit the model again")
    missing = [k for k in stored_sites(config) + tuple(f"theta_{g}" for g, _, _ in lay.groups) if k not in draws]
    if missing or "scale" not in arr or arr["scale"].shape != (lay.n_out,):
        raise ModelStoreError(path, f"take-model arrays are missing or malformed ({', '.join(missing) or 'scale'})")
    n = draws["c0"].shape[0]
    for g, _, Dg in lay.groups:
        want = (n, S, Dg * n_theta(config, A, J))
        if draws[f"theta_{g}"].shape != want:
            raise ModelStoreError(path, f"theta_{g} has shape {draws[f'theta_{g}'].shape}, expected {want} "
                                        "from model.json")
    G = len(lay.groups)
    if "take_share" in draws and draws["take_share"].shape != (n, G):
        raise ModelStoreError(path, f"take_share has shape {draws['take_share'].shape}, expected {(n, G)}")
    if draws["ls_eps"].shape[1:] != (A, S, lay.n_sd) or draws["W1"].shape[-1] != config.hidden:
        raise ModelStoreError(path, "take-model draws disagree with the actors, styles or hidden size in model.json")
    return TakePosterior(config=config, draws=draws, actors=tuple(tdoc["actors"]), styles=tuple(tdoc["styles"]),
                         sentences=tuple(tdoc["sentences"]), scale=np.asarray(arr["scale"], float),
                         neutral_style=tdoc.get("neutral_style", "neutral"), inference=tdoc.get("inference", {}))
