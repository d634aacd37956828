"""Feature set → arrays of the take model: each expressive take beside the neutral take it converts.

The take model (:mod:`bayes_sfc.models.take`) predicts an expressive take from
the neutral take of the same actor and sentence, so every training row pairs an
expressive syllable with the neutral syllable it corresponds to:

- the **neutral reference** of (actor, sentence) is its first neutral take (by
  take label), as a conversion starts from one neutral take;
- when the two takes have the same number of syllables, syllable *i* pairs
  with syllable *i*; otherwise (EmoDB labellers merged or split syllables in
  20 of 57 takes) the syllable labels are aligned with :class:`difflib.SequenceMatcher`
  and a syllable outside the matched blocks takes the neutral syllable at the same
  relative position in its unmatched stretch;
- a take with no neutral take of its actor and sentence is left out (counted in
  :attr:`TakeData.dropped`).

Outputs ``D = 5``: the three f0 points (semitones re register), rhythm as
``log(1 + C)`` (nearly Gaussian, where C itself is skewed), and energy (dB re
register).  Values are divided by one scale per output (the sd of the training
values; the f0 points share one), not centred: the model reads the neutral
values on the same scale.  The inputs of the hidden layer are the three ramps, the
three position features (:mod:`bayes_sfc.features.positions`) and the values
of the *neutral* syllable (:func:`hidden_inputs`).

Takes are laid out as ``(U, N, ...)`` (U takes, N syllables, padded and
masked) with a style, actor and sentence index each; :func:`buckets` splits them
into a few length classes so that no take pays for the longest one's padding.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np

from ..errors import InputError
from ..features.align import align_syllables
from ..features.featureset import FeatureSet
from ..features.positions import PAUSE_MIN_S, PAUSE_SCALE, model_positions
from ..features.ramps import ramps
from ..features.voice_quality import ENVELOPE_NAMES, VQ_NAMES
from .take import ACOUSTIC, VOICE, TakeLayout

__all__ = ["OUTPUTS", "GROUP_SLICES", "TakeData", "TakeInput", "build_take_data", "align_syllables",
           "take_input", "neutral_reference", "to_model_scale", "from_model_scale", "buckets", "voice_values",
           "has_voice_quality"]

#: the take model's outputs, in order
OUTPUTS = ("f0_20", "f0_50", "f0_80", "log1p_C", "energy")
#: feature group -> slice of OUTPUTS
GROUP_SLICES = {"melody": slice(0, 3), "rhythm": slice(3, 4), "energy": slice(4, 5)}


class TakeInput(NamedTuple):
    """What the model reads of one take to predict (one neutral take, mapped to the output syllables)."""

    x: np.ndarray       # (n, D) neutral values on the model's (raw) scale (acoustic: f0 st, log(1+C), energy); NaN masked
    P: np.ndarray       # (n, R_IN) hidden-layer inputs: ramps, position features, neutral values


class TakeData(NamedTuple):
    """Arrays the take model consumes (numpy; see the module docstring).  U takes, N syllables (padded),
    D outputs (those of ``layout``: 5 acoustic, 3 voice-quality)."""

    Y: np.ndarray          # (U, N, D) expressive values / scale, 0 where unobserved
    M: np.ndarray          # (U, N, D) bool observed
    X: np.ndarray          # (U, N, D) neutral values / scale, 0 where unobserved
    XM: np.ndarray         # (U, N, D) bool neutral observed
    P: np.ndarray          # (U, N, R_IN) hidden-layer inputs
    length: np.ndarray     # (U,) syllables of each take
    style: np.ndarray      # (U,) style index
    actor: np.ndarray      # (U,) actor index
    sentence: np.ndarray   # (U,) sentence index
    utt: np.ndarray        # (U,) feature-set utterance index
    neutral_utt: np.ndarray  # (U,) utterance index of the neutral reference
    scale: np.ndarray      # (D,) output scales
    actors: tuple
    styles: tuple          # expressive styles
    sentences: tuple
    dropped: tuple         # ids of takes left out (no neutral reference)
    layout: TakeLayout = ACOUSTIC   # what the outputs are (:data:`bayes_sfc.models.take.LAYOUTS`)


def to_model_scale(v: np.ndarray) -> np.ndarray:
    """(…, 5) raw values with C in column 3 → model values (log(1 + C))."""
    v = np.array(v, dtype=float, copy=True)
    v[..., 3] = np.log1p(np.maximum(v[..., 3], -0.95))
    return v


def from_model_scale(v: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_model_scale`: column 3 back to C."""
    v = np.array(v, dtype=float, copy=True)
    v[..., 3] = np.expm1(v[..., 3])
    return v


def _raw_values(fs: FeatureSet, k: int, layout: TakeLayout = ACOUSTIC) -> np.ndarray:
    sl = fs.utterance_slice(k)
    if layout == VOICE:
        return voice_values(fs.arrays["vq"][sl], fs.arrays["vq_mask"][sl])
    f0 = np.where(fs.arrays["f0_mask"][sl], fs.arrays["f0"][sl], np.nan)
    return to_model_scale(np.column_stack([f0, fs.arrays["C"][sl], fs.arrays["energy"][sl]]))


def has_voice_quality(fs: FeatureSet) -> bool:
    """Whether the feature set carries the voice-quality group (``bayes-sfc extract --voice-quality``) with
    today's columns (:data:`~bayes_sfc.features.voice_quality.VQ_NAMES`; a set extracted before the envelope
    coefficients were added has fewer and must be extracted again)."""
    return ("vq" in fs.arrays and "vq_mask" in fs.arrays
            and np.shape(fs.arrays["vq"])[-1] == len(VQ_NAMES))


#: reference of the formant output: semitones re 1 kHz
FORMANT_REF_HZ = 1000.0


def voice_values(vq: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(n, 8) outputs of the voice-quality take model from per-nucleus voice quality (n, 13) and its mask.

    The alpha ratio (dB) for spectral tilt, the harmonics-to-noise ratio (dB) for breathiness,
    ``12 log2(√(F1 F2) / 1 kHz)``, the geometric mean of the first two formants in semitones (a formant
    warp by α moves it by ``12 log2 α``), and the envelope's mel-cepstral coefficients 1–4 (dB,
    :data:`~bayes_sfc.features.voice_quality.ENVELOPE_NAMES`) and the spectral slope 0–500 Hz (dB/kHz): the
    quantities the WORLD backend can change (tilt, aperiodicity, formant warp, envelope gain, low-band ramp;
    :mod:`bayes_sfc.synthesis.world`).  NaN where unmeasured.
    """
    vq = np.asarray(vq, float)
    ok = np.asarray(mask, bool)
    col = {n: np.where(ok[:, i], vq[:, i], np.nan) for i, n in enumerate(VQ_NAMES)}
    f12 = col["f1_hz"] * col["f2_hz"]
    formant = np.where(f12 > 0, 6.0 * np.log2(np.where(f12 > 0, f12, 1.0) / FORMANT_REF_HZ ** 2), np.nan)
    return np.column_stack([col["alpha_ratio_db"], col["hnr_db"], formant] + [col[n] for n in ENVELOPE_NAMES]
                           + [col["slope_0_500"]])


def _positions(fs: FeatureSet, k: int) -> np.ndarray:
    sl = fs.utterance_slice(k)
    if "positions" in fs.arrays:
        return np.asarray(fs.arrays["positions"][sl], float)
    # feature sets saved before positions existed: pauses only, word boundaries unknown
    pa = np.asarray(fs.arrays["pause_after"][sl], float)
    n = pa.size
    to = np.zeros(n)
    nxt = 0
    for i in range(n - 1, -1, -1):
        nxt = 0 if (pa[i] >= PAUSE_MIN_S or i == n - 1) else nxt + 1
        to[i] = nxt
    return np.column_stack([np.full(n, np.nan), np.full(n, np.nan), to / PAUSE_SCALE])


#: fixed divisors of the neutral values the hidden layer reads (st, log(1 + C), dB): about one sd each
NEUTRAL_INPUT_SCALES = (6.0, 0.4, 6.0)
#: number of hidden-layer inputs: 3 ramps, 3 position features, 4 neutral values
R_IN = 10


def hidden_inputs(x_raw: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """(n, R_IN) inputs of the hidden layer from a neutral take's (n, 5) model-scale values and positions.

    Besides the ramps and the position features, the hidden layer reads the
    neutral syllable itself, centred on its utterance: the mean of its measured
    f0 points, ``log(1 + C)`` and energy, each divided by
    :data:`NEUTRAL_INPUT_SCALES`, and a voiced flag (f0 of an unvoiced nucleus
    reads 0, its utterance mean).
    """
    x = np.asarray(x_raw, float)
    n = x.shape[0]
    ok3 = np.isfinite(x[:, :3])
    cnt = ok3.sum(1)
    f0 = np.where(cnt > 0, np.where(ok3, x[:, :3], 0.0).sum(1) / np.maximum(cnt, 1), np.nan)
    voiced = np.isfinite(f0)
    cols = []
    for v, sc in ((f0, NEUTRAL_INPUT_SCALES[0]), (x[:, 3], NEUTRAL_INPUT_SCALES[1]), (x[:, 4], NEUTRAL_INPUT_SCALES[2])):
        ok = np.isfinite(v)
        c = np.where(ok, v - (v[ok].mean() if ok.any() else 0.0), 0.0) / sc
        cols.append(c)
    return np.column_stack([ramps(n), model_positions(positions), *cols, voiced.astype(float)])


def take_input(x_raw: np.ndarray, positions: np.ndarray) -> TakeInput:
    """A :class:`TakeInput` from a neutral take's (n, 5) model-scale values and (n, 3) positions."""
    return TakeInput(x=np.asarray(x_raw, float), P=hidden_inputs(x_raw, positions))


def neutral_reference(fs: FeatureSet, among=None) -> dict:
    """(actor, sentence) → utterance index of the first neutral take (of the utterances ``among``)."""
    ref = {}
    for k, u in sorted(enumerate(fs.utterances), key=lambda ku: str(ku[1]["take"])):
        if among is not None and k not in among:
            continue
        if u["style"] == fs.neutral_style:
            ref.setdefault((u["actor"], u["sentence"]), k)
    return ref


def paired_input(fs: FeatureSet, k: int, ref: dict, layout: TakeLayout = ACOUSTIC) -> tuple[TakeInput, int] | None:
    """The input of expressive take ``k`` (mapped onto its syllables) and its neutral take, or None.

    The hidden layer reads the neutral take's acoustic values whatever the layout; ``x`` holds the
    layout's own outputs of the neutral take."""
    u = fs.utterances[k]
    j = ref.get((u["actor"], u["sentence"]))
    if j is None:
        return None
    idx = align_syllables(u.get("syllables") or [""] * u["n_syllables"],
                          fs.utterances[j].get("syllables") or [""] * fs.utterances[j]["n_syllables"])
    if len(idx) != u["n_syllables"]:      # no labels and different counts: relative position
        n, m = u["n_syllables"], fs.utterances[j]["n_syllables"]
        idx = np.minimum(((np.arange(n) + 0.5) / n * m).astype(int), m - 1)
    inp = take_input(_raw_values(fs, j)[idx], _positions(fs, j)[idx])
    if layout != ACOUSTIC:
        inp = TakeInput(x=_raw_values(fs, j, layout)[idx], P=inp.P)
    return inp, j


def build_take_data(fs: FeatureSet, *, utterances: Sequence[int] | None = None, actors=None, styles=None,
                    sentences=None, scale: np.ndarray | None = None, layout: TakeLayout = ACOUSTIC) -> TakeData:
    """Lay out the expressive takes among ``utterances`` (default all) with their neutral inputs.

    ``actors`` / ``styles`` / ``sentences`` fix the index order (default: those
    of the training takes), ``scale`` the output scales (default: the training
    values' sd), so that a fold's training and test layouts agree.  ``layout``:
    which outputs (:data:`~bayes_sfc.models.take.ACOUSTIC`, or
    :data:`~bayes_sfc.models.take.VOICE`, which needs a feature set extracted
    with ``--voice-quality``: :class:`~bayes_sfc.errors.InputError` otherwise).
    """
    if layout == VOICE and not has_voice_quality(fs):
        raise InputError(None, "the feature set has no voice-quality features, or an older set of them: extract it "
                               "(again) with --voice-quality")
    use = set(range(len(fs.utterances))) if utterances is None else {int(k) for k in utterances}
    takes, dropped = _paired_takes(fs, use, layout)
    actors = tuple(actors or sorted({fs.utterances[k]["actor"] for k, _, _ in takes}))
    styles = tuple(styles or sorted({fs.utterances[k]["style"] for k, _, _ in takes}))
    sentences = tuple(sentences or sorted({fs.utterances[k]["sentence"] for k, _, _ in takes}))
    takes = [t for t in takes if fs.utterances[t[0]]["style"] in styles]
    ys = {k: _raw_values(fs, k, layout) for k, _, _ in takes}
    if scale is None:
        scale = _output_scale(np.concatenate([ys[k] for k, _, _ in takes]), layout)
    U, N, D = len(takes), max(fs.utterances[k]["n_syllables"] for k, _, _ in takes), layout.n_out
    Y = np.zeros((U, N, D))
    M = np.zeros((U, N, D), bool)
    X = np.zeros((U, N, D))
    XM = np.zeros((U, N, D), bool)
    P = np.zeros((U, N, R_IN))
    length = np.zeros(U, np.int32)
    style, actor, sent = (np.zeros(U, np.int32) for _ in range(3))
    utt = np.zeros(U, np.int32)
    nutt = np.zeros(U, np.int32)
    for i, (k, inp, j) in enumerate(takes):
        u = fs.utterances[k]
        n = u["n_syllables"]
        y = ys[k] / scale
        x = inp.x / scale
        Y[i, :n] = np.nan_to_num(y)
        M[i, :n] = np.isfinite(y)
        X[i, :n] = np.nan_to_num(x)
        XM[i, :n] = np.isfinite(x)
        P[i, :n] = inp.P
        length[i] = n
        style[i] = styles.index(u["style"])
        actor[i] = actors.index(u["actor"]) if u["actor"] in actors else 0
        sent[i] = sentences.index(u["sentence"]) if u["sentence"] in sentences else 0
        utt[i] = k
        nutt[i] = j
    return TakeData(Y=Y, M=M, X=X, XM=XM, P=P, length=length, style=style, actor=actor, sentence=sent, utt=utt,
                    neutral_utt=nutt, scale=np.asarray(scale, float), actors=actors, styles=styles,
                    sentences=sentences, dropped=tuple(dropped), layout=layout)


def _paired_takes(fs: FeatureSet, use: set, layout: TakeLayout = ACOUSTIC) -> tuple[list, list]:
    """(utterance, neutral input, neutral utterance) of every expressive take in ``use`` with a neutral
    take of the same actor and sentence, and the ids of those without (InputError if none has one)."""
    ref = neutral_reference(fs, among=use)
    neutral = fs.neutral_style
    takes, dropped = [], []
    for k in sorted(use):
        u = fs.utterances[k]
        if u["style"] == neutral:
            continue
        pi = paired_input(fs, k, ref, layout)
        if pi is None:
            dropped.append(u["id"])
            continue
        takes.append((k, pi[0], pi[1]))
    if not takes:
        raise InputError(None, "no expressive take has a neutral take of the same actor and sentence: "
                               "the take model needs paired neutral / expressive takes")
    return takes, dropped


def _output_scale(values: np.ndarray, layout: TakeLayout = ACOUSTIC) -> np.ndarray:
    """Output scales (D,): each output's sd over ``values`` (n, D), one sd shared by the outputs of a group
    (the three f0 points)."""
    sd = np.nanstd(values, axis=0)
    for _, d0, Dg in layout.groups:
        if Dg > 1:
            sd[d0:d0 + Dg] = np.nanstd(values[:, d0:d0 + Dg])
    return np.where(np.isfinite(sd) & (sd > 1e-6), sd, 1.0)


def buckets(data: TakeData, *, n_buckets: int = 3) -> list[dict]:
    """Split the takes into up to ``n_buckets`` length classes, each padded to its own longest take.

    A take's covariance costs O(n³): padding every take to the longest one wastes
    most of it.  Returns numpy dicts of the per-take arrays (``Y, M, X, XM, P, row,
    style, actor, sentence``) and the take indices (``take``).
    """
    order = np.argsort(data.length, kind="stable")
    parts = [p for p in np.array_split(order, min(n_buckets, len(order))) if p.size]
    out = []
    for idx in parts:
        idx = np.sort(idx)
        n = int(data.length[idx].max())
        row = np.arange(n)[None, :] < data.length[idx, None]
        out.append({"Y": data.Y[idx, :n], "M": data.M[idx, :n], "X": data.X[idx, :n], "XM": data.XM[idx, :n],
                    "P": data.P[idx, :n], "row": row, "style": data.style[idx], "actor": data.actor[idx],
                    "sentence": data.sentence[idx], "take": idx})
    return out
