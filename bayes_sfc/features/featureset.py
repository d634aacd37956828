"""A saved set of per-syllable features with provenance.

On disk a feature set is a folder::

    FEATURES/
      features.json   schema version, parameters, provenance, utterance table
      arrays.npz      per-syllable arrays (no pickled objects)

``features.json`` records the sha256 of ``arrays.npz``; :func:`load_features`
checks it, the schema version and the array shapes, and raises
:class:`~bayes_sfc.errors.FeatureSetError` for anything corrupt or foreign.

Per-syllable arrays (S syllables over all takes, rows grouped by utterance):

==============  ========  ===============================================
name            shape     meaning
==============  ========  ===============================================
``utt``         (S,)      index into the utterance table
``syl``         (S,)      syllable index within its utterance (0-based)
``ramps``       (S, 3)    generator inputs (:mod:`bayes_sfc.features.ramps`)
``f0``          (S, 3)    semitones re register at 20/50/80 % of the nucleus
``f0_mask``     (S, 3)    True where ``f0`` was measured (NaN elsewhere)
``C``           (S,)      rhythm lengthening coefficient
``energy``      (S,)      nucleus energy, dB re the actor's neutral median
``energy_db``   (S,)      nucleus energy, dB (10·log10 mean square)
``expected``    (S,)      Δ' expected duration, s
``duration``    (S,)      syllable duration (no pause), s
``pause_after`` (S,)      following pause, s
``nucleus``     (S, 2)    nucleus start/end, s
``bounds``      (S, 2)    syllable start/end, s
``positions``   (S, 3)    word-initial, word-final, syllables to the next pause
                          (:mod:`bayes_sfc.features.positions`; optional: sets
                          saved before it was added lack it)
``vq``          (S, 13)   voice quality per nucleus (optional, ``extract
                          --voice-quality``; columns
                          :data:`bayes_sfc.features.voice_quality.VQ_NAMES`)
``vq_mask``     (S, 13)   True where ``vq`` was measured (NaN elsewhere)
==============  ========  ===============================================

Visual arrays (``extract --visual``; read them as :class:`VisualFeatures` and
:class:`BlinkEvents` rather than by key):

=========================  ===========  =========================================
name                       shape        meaning
=========================  ===========  =========================================
``vis_utt``                (V,)         visual row → index into the utterance table
``vis_pos``                (V,)         syllable position, -1 and n the virtual ones
``vis_<group>``            (V, 3·C)     differential motion, channel-major points
``vis_<group>_mask``       (V, 3·C)     False for takes without a neutral take
``nmf_<group>_components`` (K, C)       NMF components of a face group
``blink_utt``              (B,)         blink → index into the utterance table
``blink_onset``            (B,)         blink onset, s
``blink_duration``         (B,)         blink duration, s
``motion_utt``             (M,)         takes with motion (whose blinks were counted)
``motion_duration``        (M,)         their durations, s (blinks are counted over the whole take)
=========================  ===========  =========================================
"""

from __future__ import annotations

import hashlib
import io
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from .. import SCHEMA_VERSION, __version__
from ..errors import FeatureSetError, UnknownStyleError
from ..io import atomic_dir, read_manifest, sha256_file

__all__ = ["FeatureSet", "save_features", "load_features", "ARRAY_SPECS", "UTT_COLUMNS", "FEATURE_GROUPS",
           "VisualFeatures", "BlinkEvents"]

KIND = "bayes_sfc.features"

ARRAY_SPECS = {  # name -> (trailing shape, dtype kind)
    "utt": ((), "i"), "syl": ((), "i"), "ramps": ((3,), "f"), "f0": ((3,), "f"), "f0_mask": ((3,), "b"),
    "C": ((), "f"), "energy": ((), "f"), "energy_db": ((), "f"), "expected": ((), "f"),
    "duration": ((), "f"), "pause_after": ((), "f"), "nucleus": ((2,), "f"), "bounds": ((2,), "f"),
}
#: arrays a feature set may lack (written by later versions; readers derive a fall-back)
#: voice-quality columns (:data:`bayes_sfc.features.voice_quality.VQ_NAMES`); sets saved by an older version have
#: fewer (9 before the envelope coefficients, 12 before the fourth) and are refused with a message to extract
#: them again
N_VQ = 13
#: column counts of older versions' voice-quality arrays -> what they lack
OLDER_VQ_COLUMNS = {9: "the envelope coefficients", 12: "the envelope's fourth coefficient"}
OPTIONAL_ARRAYS = {"positions": ((3,), "f"), "vq": ((N_VQ,), "f"), "vq_mask": ((N_VQ,), "b")}
UTT_COLUMNS = ("id", "actor", "style", "sentence", "take", "n_syllables", "audio", "alignment", "motion")

#: feature groups the generators model: name -> (array, columns)
FEATURE_GROUPS = {"melody": ("f0", 3), "rhythm": ("C", 1), "energy": ("energy", 1)}


@dataclass(frozen=True)
class VisualFeatures:
    """The visual rows of a feature set: the ``vis_*`` and ``nmf_*`` arrays by name (see the module table)."""

    utt: np.ndarray                       # (V,) utterance index of each row
    pos: np.ndarray                       # (V,) syllable position (-1 and n: the virtual syllables)
    groups: dict                          # group -> (V, 3·C) differential points
    masks: dict                           # group -> (V, 3·C) bool
    components: dict = field(default_factory=dict)     # face group -> (K, C) NMF components

    @classmethod
    def from_arrays(cls, arrays: dict) -> "VisualFeatures | None":
        """The visual rows of ``arrays`` (None when the feature set has none)."""
        if "vis_utt" not in arrays:
            return None
        names = [k[4:] for k in arrays if k.startswith("vis_") and k not in ("vis_utt", "vis_pos")
                 and not k.endswith("_mask")]
        return cls(utt=arrays["vis_utt"], pos=arrays["vis_pos"], groups={g: arrays[f"vis_{g}"] for g in names},
                   masks={g: arrays[f"vis_{g}_mask"] for g in names},
                   components={k[4:-len("_components")]: arrays[k] for k in arrays
                               if k.startswith("nmf_") and k.endswith("_components")})

    def to_arrays(self) -> dict:
        """The arrays by name, in the order :func:`~bayes_sfc.features.visual.extract_visual` writes them."""
        out = {"vis_utt": self.utt, "vis_pos": self.pos}
        for g in self.groups:
            out[f"vis_{g}"] = self.groups[g]
            out[f"vis_{g}_mask"] = self.masks[g]
        out.update({f"nmf_{g}_components": c for g, c in self.components.items()})
        return out

    def rows_of(self, k: int) -> np.ndarray:
        """Indices of utterance ``k``'s visual rows."""
        return np.flatnonzero(np.asarray(self.utt) == k)


@dataclass(frozen=True)
class BlinkEvents:
    """Blinks detected in every take with motion: the ``blink_*`` and ``motion_*`` arrays by name."""

    utt: np.ndarray               # (B,) utterance index of each blink
    onset: np.ndarray             # (B,) s
    duration: np.ndarray          # (B,) s
    motion_utt: np.ndarray        # (M,) utterances with motion (blinks counted in them)
    motion_duration: np.ndarray   # (M,) s

    KEYS = {"utt": "blink_utt", "onset": "blink_onset", "duration": "blink_duration",
            "motion_utt": "motion_utt", "motion_duration": "motion_duration"}

    @classmethod
    def from_arrays(cls, arrays: dict) -> "BlinkEvents | None":
        """The blinks of ``arrays`` (None when the feature set has none)."""
        if "blink_utt" not in arrays:
            return None
        return cls(**{f: arrays[k] for f, k in cls.KEYS.items()})

    def to_arrays(self) -> dict:
        return {k: getattr(self, f) for f, k in self.KEYS.items()}

    def onsets_of(self, k: int) -> np.ndarray:
        """Sorted blink onsets of utterance ``k``."""
        return np.sort(np.asarray(self.onset)[np.asarray(self.utt) == k])

    def takes(self):
        """(utterance index, duration) of every take with motion."""
        return [(int(k), float(d)) for k, d in zip(self.motion_utt, self.motion_duration)]


@dataclass
class FeatureSet:
    """Per-syllable features of a corpus plus its utterance table and provenance."""

    arrays: dict[str, np.ndarray]
    utterances: list[dict]
    meta: dict = field(default_factory=dict)

    # --- convenience ---------------------------------------------------------
    @property
    def visual(self) -> VisualFeatures | None:
        """The visual rows (:class:`VisualFeatures`), None without ``extract --visual``."""
        return VisualFeatures.from_arrays(self.arrays)

    @property
    def blinks(self) -> BlinkEvents | None:
        """The blinks (:class:`BlinkEvents`), None without eyelid channels."""
        return BlinkEvents.from_arrays(self.arrays)

    def __len__(self) -> int:
        return int(self.arrays["utt"].shape[0])

    @property
    def actors(self) -> tuple[str, ...]:
        return tuple(sorted({u["actor"] for u in self.utterances}))

    @property
    def styles(self) -> tuple[str, ...]:
        neutral = self.neutral_style
        s = {u["style"] for u in self.utterances}
        return ((neutral,) if neutral in s else ()) + tuple(sorted(s - {neutral}))

    @property
    def neutral_style(self) -> str:
        return self.meta.get("neutral_style", "neutral")

    @property
    def registers(self) -> dict[str, float]:
        """Register (Hz) per actor."""
        return {a: v["f0_ref_hz"] for a, v in self.meta.get("actors", {}).items()}

    def column(self, key: str) -> np.ndarray:
        """An utterance-table column broadcast to syllables (e.g. ``"style"``)."""
        col = np.array([u[key] for u in self.utterances], dtype=object)
        return col[self.arrays["utt"]]

    def rows(self, *, actor=None, style=None) -> np.ndarray:
        """Boolean selector of syllables of one actor and/or style."""
        if style is not None and style not in self.styles:
            raise UnknownStyleError(None, f"unknown style {style!r}; known styles: {', '.join(self.styles)}")
        sel = np.ones(len(self), bool)
        if actor is not None:
            sel &= self.column("actor") == actor
        if style is not None:
            sel &= self.column("style") == style
        return sel

    def utterance_slice(self, k: int) -> slice:
        idx = np.flatnonzero(self.arrays["utt"] == k)
        return slice(int(idx[0]), int(idx[-1]) + 1) if idx.size else slice(0, 0)

    def pairs(self) -> list[tuple[int, int]]:
        """(neutral, expressive) utterance indices of the same actor and sentence, same syllable count."""
        neutral = {}
        for k, u in sorted(enumerate(self.utterances), key=lambda ku: ku[1]["take"]):
            if u["style"] == self.neutral_style:
                neutral.setdefault((u["actor"], u["sentence"]), k)
        out = []
        for k, u in enumerate(self.utterances):
            if u["style"] == self.neutral_style:
                continue
            j = neutral.get((u["actor"], u["sentence"]))
            if j is not None and self.utterances[j]["n_syllables"] == u["n_syllables"]:
                out.append((j, k))
        return out

    def content_hash(self) -> str:
        """sha256 of the arrays' names, dtypes, shapes and bytes (identifies the training data)."""
        h = hashlib.sha256()
        for k in sorted(self.arrays):
            a = np.ascontiguousarray(self.arrays[k])
            h.update(f"{k}|{a.dtype.str}|{a.shape}".encode())
            h.update(a.tobytes())
        return h.hexdigest()

    def to_dataset(self):
        """The per-syllable arrays as an :class:`xarray.Dataset` with named dimensions."""
        a = self.arrays
        data = {}
        for name, arr in a.items():
            if name.startswith(("vis_", "nmf_")):   # visual rows have their own table
                continue
            dims = ("syllable",) + {3: ("point",), 2: ("edge",)}.get(arr.shape[1], ()) if arr.ndim == 2 else ("syllable",)
            if name in ("vq", "vq_mask"):
                dims = ("syllable", "vq_feature")
            if name == "ramps":
                dims = ("syllable", "ramp")
            data[name] = (dims, arr)
        for key in ("actor", "style", "sentence", "take"):
            data[key] = (("syllable",), self.column(key).astype(str))
        return xr.Dataset(data, attrs={"schema_version": SCHEMA_VERSION})


def _check_arrays(arrays: dict[str, np.ndarray], where) -> None:
    n = None
    for name, (shape, kind) in ARRAY_SPECS.items():
        if name not in arrays:
            raise FeatureSetError(where, f"array {name!r} is missing")
        arr = arrays[name]
        if arr.dtype.kind != kind and not (kind == "f" and arr.dtype.kind == "f"):
            raise FeatureSetError(where, f"array {name!r} has dtype {arr.dtype}, expected kind {kind!r}")
        if arr.shape[1:] != shape:
            raise FeatureSetError(where, f"array {name!r} has shape {arr.shape}, expected (S,{shape})")
        if n is None:
            n = arr.shape[0]
        elif arr.shape[0] != n:
            raise FeatureSetError(where, f"array {name!r} has {arr.shape[0]} rows, expected {n}")
    for name, (shape, kind) in OPTIONAL_ARRAYS.items():
        if (name in ("vq", "vq_mask") and name in arrays and arrays[name].ndim == 2
                and arrays[name].shape[1] in OLDER_VQ_COLUMNS):
            raise FeatureSetError(where, f"array {name!r} has the {arrays[name].shape[1]} voice-quality columns of an "
                                         f"older version, without {OLDER_VQ_COLUMNS[arrays[name].shape[1]]}: "
                                         "extract again with --voice-quality")
        if name in arrays and (arrays[name].shape[1:] != shape or arrays[name].shape[0] != n
                               or arrays[name].dtype.kind != kind):
            raise FeatureSetError(where, f"array {name!r} has shape {arrays[name].shape} and dtype "
                                         f"{arrays[name].dtype}, expected ({n},{shape}) of kind {kind!r}")


def save_features(fs: FeatureSet, path: str | Path, *, force: bool = False) -> Path:
    """Write ``fs`` to the folder ``path`` atomically (see module docstring)."""
    path = Path(path)
    _check_arrays(fs.arrays, path)
    try:
        with atomic_dir(path, force=force) as tmp:
            buf = io.BytesIO()
            np.savez_compressed(buf, **{k: np.asarray(v) for k, v in fs.arrays.items()})
            (tmp / "arrays.npz").write_bytes(buf.getvalue())
            doc = {"kind": KIND, "schema_version": SCHEMA_VERSION, "package_version": __version__,
                   "arrays_sha256": sha256_file(tmp / "arrays.npz"), "n_syllables": len(fs),
                   "utterances": fs.utterances, **{k: v for k, v in fs.meta.items() if k not in ("kind",)}}
            (tmp / "features.json").write_text(json.dumps(doc, indent=1, sort_keys=True, ensure_ascii=False) + "\n",
                                               encoding="utf-8")
    except FileExistsError:
        raise FeatureSetError(path, "output exists; pass force=True (--force) to replace it") from None
    return path


def load_features(path: str | Path) -> FeatureSet:
    """Read and validate a feature set written by :func:`save_features`."""
    path = Path(path)
    man = path / "features.json"
    npz = path / "arrays.npz"
    if not path.is_dir():
        raise FeatureSetError(path, "feature set folder not found")
    if not man.is_file() or not npz.is_file():
        raise FeatureSetError(path, "not a feature set (features.json or arrays.npz missing)")
    doc = read_manifest(man, field="kind", value=KIND, version=SCHEMA_VERSION, error=FeatureSetError,
                        what="bayes_sfc feature set manifest")
    if sha256_file(npz) != doc.get("arrays_sha256"):
        raise FeatureSetError(npz, "arrays do not match the checksum in features.json (corrupt or edited)")
    try:
        with np.load(npz, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as e:
        raise FeatureSetError(npz, f"unreadable arrays ({e.__class__.__name__})") from None
    _check_arrays(arrays, npz)
    utts = doc.pop("utterances", [])
    for k in ("kind", "arrays_sha256", "n_syllables"):
        doc.pop(k, None)
    return FeatureSet(arrays=arrays, utterances=utts, meta=doc)
