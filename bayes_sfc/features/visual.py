"""Visual prosody features: differential motion stylised per syllable (SPEC §1 "Visual features").

For every expressive take with a neutral take of the same actor and sentence
(and motion for both):

1. **phone-level warping**: the expressive motion is resampled onto the neutral
   take's timing with a piecewise-linear map through matching phone boundaries
   (:func:`phone_time_map`; syllable boundaries when the phone sequences differ);
2. **differential motion**: warped expressive − neutral, per channel.  Face
   blendshapes are first reduced by NMF per face group (upper, lower;
   :mod:`bayes_sfc.features.nmf`), and the difference is taken between NMF
   activations; head rotations and gaze are used as they are; the eyelid
   (blink) channels are left to the blink model;
3. **virtual syllables** of 250 ms before the first and after the last syllable
   carry pre- and post-phonatory motion (motion outside the recording is held at
   its first/last frame);
4. **stylisation** at 20 / 50 / 80 % of each syllable (virtual ones included),
   in the neutral timing.

The result is added to a :class:`~bayes_sfc.features.featureset.FeatureSet` as
rows of their own (``vis_utt``, ``vis_pos`` with -1 and n for the virtual
syllables) and one array per group, ``vis_<group>`` (channel-major: channel 0 at
20/50/80 %, channel 1 …) with ``vis_<group>_mask`` (False for neutral takes,
whose differential is zero by definition).  NMF components and channel lists are
stored too, so that conversion can re-project and reconstruct.
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from ..corpus.audio import audio_duration
from ..corpus.channels import assign, detect_channel_map, load_channel_map
from ..corpus.model import Corpus, Utterance
from ..corpus.motion import check_motion_length, read_motion_csv
from ..errors import AlignmentError, InputError
from ..progress import bar
from .acoustic import POINTS
from .blinks import detect_blinks, eyelid_signal
from .featureset import BlinkEvents, FeatureSet, VisualFeatures
from .nmf import fit_face_nmf

__all__ = ["VIRTUAL_DURATION", "POINTS", "syllable_spans", "phone_time_map", "stylise_channels",
           "extract_visual", "FACE_GROUPS", "DIRECT_GROUPS", "read_motions", "channel_groups", "fit_group_nmf",
           "warp_jobs", "nmf_activations", "differential_rows", "blink_events", "visual_meta"]

VIRTUAL_DURATION = 0.25
#: NMF is fitted on at most about this many frames (an even subsample of the corpus's frames).
MAX_NMF_FRAMES = 4000
#: Solver iterations of the corpus NMF (its reconstruction error is recorded in the metadata).
NMF_MAX_ITER = 600
FACE_GROUPS = ("upper", "lower")
DIRECT_GROUPS = ("head", "gaze")


def syllable_spans(utt: Utterance, *, virtual: float = VIRTUAL_DURATION) -> np.ndarray:
    """(n + 2, 2) spans: the virtual syllable before, the n syllables, the virtual syllable after."""
    sb = np.array([[s.start, s.end] for s in utt.syllables])
    return np.vstack([[sb[0, 0] - virtual, sb[0, 0]], sb, [sb[-1, 1], sb[-1, 1] + virtual]])


def phone_time_map(neutral: Utterance, expressive: Utterance, *, path=None) -> tuple[np.ndarray, np.ndarray]:
    """Knots (neutral times, expressive times) of the piecewise-linear phone-level time map.

    Matching non-pause phones give their start and end; when the two phone
    sequences differ, the syllable boundaries are used.  Outside the first and
    last knots the map continues with slope 1.
    """
    if neutral.n_syllables != expressive.n_syllables:
        raise AlignmentError(path or expressive.textgrid,
                             f"{expressive.id} has {expressive.n_syllables} syllables but its neutral take "
                             f"{neutral.id} has {neutral.n_syllables}: cannot warp one onto the other")
    pn = [p for s in neutral.syllables for p in s.phones]
    pe = [p for s in expressive.syllables for p in s.phones]
    if len(pn) == len(pe) and all(a.label == b.label for a, b in zip(pn, pe)):
        kn = np.ravel([[p.start, p.end] for p in pn])
        ke = np.ravel([[p.start, p.end] for p in pe])
    else:
        kn = np.ravel([[s.start, s.end] for s in neutral.syllables])
        ke = np.ravel([[s.start, s.end] for s in expressive.syllables])
    # strictly increasing knots (touching phones repeat a time)
    keep = np.concatenate([[True], np.diff(kn) > 1e-6]) & np.concatenate([[True], np.diff(ke) > 1e-6])
    return kn[keep], ke[keep]


def map_time(t, kn: np.ndarray, ke: np.ndarray) -> np.ndarray:
    """Neutral time → expressive time through the knots (slope 1 outside)."""
    t = np.asarray(t, float)
    out = np.interp(t, kn, ke)
    out = np.where(t < kn[0], ke[0] + (t - kn[0]), out)
    return np.where(t > kn[-1], ke[-1] + (t - kn[-1]), out)


def stylise_channels(times: np.ndarray, values: np.ndarray, spans: np.ndarray, *, points=POINTS) -> np.ndarray:
    """Values (frames, C) read at 20/50/80 % of each span (linear interpolation, held at the ends): (S, C, 3)."""
    at = spans[:, :1] + np.asarray(points)[None] * (spans[:, 1:] - spans[:, :1])       # (S, 3)
    out = np.stack([np.interp(at, times, values[:, c]) for c in range(values.shape[1])], axis=1)
    return out


def _flat(x: np.ndarray) -> np.ndarray:
    """(S, C, 3) → (S, C * 3), channel-major."""
    return x.reshape(x.shape[0], -1)


class _Job(NamedTuple):
    """One take with motion: its feature-set index, its neutral take and its motion warped onto that
    neutral take's frames (both None for a neutral take or one without a neutral take)."""

    utt: Utterance
    k: int
    neutral: Utterance | None
    warped: np.ndarray | None


def read_motions(takes: list, *, progress: bool = False) -> tuple[dict, list]:
    """Motion of every take (checked against its audio's length) and the channels they share."""
    motions = {}
    for u in bar(takes, desc="reading motion", unit="take", enabled=progress):
        motions[u.id] = read_motion_csv(u.motion)
        check_motion_length(motions[u.id], audio_duration(u.audio), path=u.motion)
    channels = motions[takes[0].id].channels
    for u in takes:
        if motions[u.id].channels != channels:
            raise InputError(u.motion, "motion channels differ from the corpus's first motion file")
    return motions, channels


def channel_groups(channels: list, channel_map: str, *, path=None) -> tuple[object, dict, list]:
    """(channel map, group -> channel indices, ignored channels).

    An auto-detected map ignores the channels it does not know (listed in the metadata); a map the
    user names must know every channel (else one error listing the unknown ones).
    """
    auto = channel_map == "auto"
    cmap = detect_channel_map(channels) if auto else load_channel_map(channel_map)
    idx = assign(channels, cmap, strict=not auto, path=path)
    known = {c for chans in cmap.groups.values() for c in chans}
    ignored = [c for c in channels if c not in known]
    groups = {g: [int(i) for i in idx.get(g, [])] for g in DIRECT_GROUPS + FACE_GROUPS + ("eyelids",)}
    return cmap, groups, ignored


def fit_group_nmf(takes: list, motions: dict, channels: list, groups: dict, *, n_components: int, seed: int) -> dict:
    """One NMF per face group over (an even subsample of) the frames of all the takes."""
    nmf = {}
    for g in FACE_GROUPS:
        if not groups[g]:
            continue
        frames = np.concatenate([motions[u.id].values[:, groups[g]] for u in takes])
        stride = max(1, len(frames) // MAX_NMF_FRAMES)        # a deterministic subsample keeps the fit fast
        with warnings.catch_warnings():      # the solver's tolerance is strict; the error is what counts
            warnings.filterwarnings("ignore", message="NMF did not converge")
            nmf[g] = fit_face_nmf(frames[::stride], [channels[i] for i in groups[g]], n_components=n_components,
                                  seed=seed, max_iter=NMF_MAX_ITER)
    return nmf


def warp_jobs(corpus: Corpus, takes: list, motions: dict, uidx: dict, *, progress: bool = False) -> list[_Job]:
    """Step 1: every expressive take's motion warped onto its neutral take's frames."""
    neutral = {}
    for u in takes:
        if u.style == corpus.neutral_style:
            neutral.setdefault((u.actor, u.sentence), u)
    jobs = []
    for u in bar(takes, desc="visual features", unit="take", enabled=progress):
        k = uidx.get(u.id)
        if k is None:
            continue
        nu = neutral.get((u.actor, u.sentence))
        if u.style != corpus.neutral_style and nu is not None:
            mn, me = motions[nu.id], motions[u.id]
            kn, ke = phone_time_map(nu, u)
            jobs.append(_Job(u, k, nu, me.sample(map_time(mn.times, kn, ke))))
        else:
            jobs.append(_Job(u, k, None, None))
    return jobs


def nmf_activations(nmf: dict, groups: dict, jobs: list[_Job], motions: dict) -> dict:
    """Step 2: NMF activations of all the frames involved, one solver call per face group.

    ``acts[g][2j]`` / ``acts[g][2j + 1]``: the neutral / warped expressive frames of the j-th job that
    has a neutral take.
    """
    acts = {}
    for g, m in nmf.items():
        ch = groups[g]
        blocks = []
        for job in jobs:
            if job.neutral is not None:
                blocks += [motions[job.neutral.id].values[:, ch], job.warped[:, ch]]
        if blocks:
            sizes = np.cumsum([0] + [len(b) for b in blocks])
            A = m.transform(np.concatenate(blocks))
            acts[g] = [A[a:b] for a, b in zip(sizes[:-1], sizes[1:])]
    return acts


def differential_rows(jobs: list[_Job], groups: dict, nmf: dict, acts: dict, motions: dict) -> VisualFeatures:
    """Step 3: the differential, stylised on the neutral syllables (virtual ones included).

    The rows (``vis_utt``, ``vis_pos``) and per group the points and masks (zero and False for takes
    without a neutral take to compare with); no NMF components yet.
    """
    cols = {k: [] for k in ("vis_utt", "vis_pos")}
    per_group: dict[str, list] = {g: [] for g in groups if groups[g] and g != "eyelids"}
    masks: dict[str, list] = {g: [] for g in per_group}
    j = 0
    for u, k, nu, warped in jobs:
        n = u.n_syllables
        cols["vis_utt"].append(np.full(n + 2, k, np.int32))
        cols["vis_pos"].append(np.arange(-1, n + 1, dtype=np.int32))
        if nu is not None:
            spans = syllable_spans(nu)
            tn = motions[nu.id].times
        for g in per_group:
            ch = groups[g]
            if nu is None:
                width = (nmf[g].n_components if g in nmf else len(ch)) * len(POINTS)
                per_group[g].append(np.zeros((n + 2, width)))
                masks[g].append(np.zeros((n + 2, width), bool))
                continue
            if g in nmf:
                dn, de = acts[g][2 * j], acts[g][2 * j + 1]
            else:
                dn, de = motions[nu.id].values[:, ch], warped[:, ch]
            st = _flat(stylise_channels(tn, de - dn, spans))
            per_group[g].append(st)
            masks[g].append(np.ones_like(st, bool))
        if nu is not None:
            j += 1
    return VisualFeatures(utt=np.concatenate(cols["vis_utt"]), pos=np.concatenate(cols["vis_pos"]),
                          groups={g: np.concatenate(per_group[g]) for g in per_group},
                          masks={g: np.concatenate(masks[g]) for g in per_group})


def blink_events(takes: list, motions: dict, uidx: dict, channels: list, cmap) -> BlinkEvents:
    """Blinks of every take with motion (for the blink model)."""
    b_utt, b_on, b_dur, m_utt, m_dur = [], [], [], [], []
    for u in takes:
        k = uidx.get(u.id)
        if k is None:
            continue
        mo = motions[u.id]
        bl = detect_blinks(mo.times, eyelid_signal(mo.values, channels, cmap, path=u.motion))
        b_utt.append(np.full(len(bl.onsets), k, np.int32))
        b_on.append(bl.onsets)
        b_dur.append(bl.durations)
        m_utt.append(k)
        m_dur.append(float(audio_duration(u.audio)))    # blinks are counted over the whole take
    return BlinkEvents(utt=np.concatenate(b_utt) if b_utt else np.zeros(0, np.int32),
                       onset=np.concatenate(b_on) if b_on else np.zeros(0),
                       duration=np.concatenate(b_dur) if b_dur else np.zeros(0),
                       motion_utt=np.asarray(m_utt, np.int32), motion_duration=np.asarray(m_dur))


def visual_meta(cmap, channels: list, ignored: list, groups: dict, nmf: dict) -> dict:
    """The feature set's ``meta["visual"]``."""
    return {"channel_map": cmap.name, "channels": list(channels), "ignored_channels": ignored,
            "groups": {g: [channels[i] for i in v] for g, v in groups.items()},
            "ranges": {g: [float(x) if np.isfinite(x) else None for x in r] for g, r in cmap.ranges.items()},
            "nmf": {g: {"n_components": int(m.components.shape[0]),
                        "reconstruction_error": float(m.reconstruction_error)} for g, m in nmf.items()},
            "virtual_duration_s": VIRTUAL_DURATION, "points": list(POINTS),
            "layout": "vis_<group>[row, channel*3 + point]; rows vis_utt/vis_pos (pos -1 and n: virtual syllables)"}


def extract_visual(corpus: Corpus, fs, *, channel_map: str = "auto", n_components: int = 8, seed: int = 0,
                   progress: bool = False) -> dict:
    """Visual arrays and metadata to add to ``fs`` (the corpus's acoustic feature set).

    Returns ``{"arrays": {...}, "meta": {...}}``; :func:`add_visual` merges them.
    Takes without motion are left out (no visual rows).  The steps: :func:`read_motions`,
    :func:`channel_groups`, :func:`fit_group_nmf`, :func:`warp_jobs`, :func:`nmf_activations`,
    :func:`differential_rows`, :func:`blink_events`, :func:`visual_meta`.
    """
    with_motion = [u for u in corpus if u.motion is not None]
    if not with_motion:
        raise InputError(None, f"corpus {corpus.name!r} has no motion files: no visual features")
    motions, channels = read_motions(with_motion, progress=progress)
    cmap, groups, ignored = channel_groups(channels, channel_map, path=with_motion[0].motion)
    nmf = fit_group_nmf(with_motion, motions, channels, groups, n_components=n_components, seed=seed)
    uidx = {u["id"]: k for k, u in enumerate(fs.utterances)}
    jobs = warp_jobs(corpus, with_motion, motions, uidx, progress=progress)
    acts = nmf_activations(nmf, groups, jobs, motions)
    rows = differential_rows(jobs, groups, nmf, acts, motions)
    rows = replace(rows, components={g: np.asarray(m.components) for g, m in nmf.items()})
    arrays = rows.to_arrays()
    if groups["eyelids"]:
        arrays.update(blink_events(with_motion, motions, uidx, channels, cmap).to_arrays())
    return {"arrays": arrays, "meta": visual_meta(cmap, channels, ignored, groups, nmf)}


def add_visual(fs, visual: dict):
    """A copy of ``fs`` with the visual arrays and metadata added."""
    arrays = dict(fs.arrays)
    arrays.update(visual["arrays"])
    meta = dict(fs.meta)
    meta["visual"] = visual["meta"]
    return FeatureSet(arrays=arrays, utterances=fs.utterances, meta=meta)
