"""Which eGeMAPS functionals keep a stimulus set from being recognised like the real takes?

For stimuli rendered from real takes (the oracle: each expressive take's own
prosody and voice quality rendered onto its neutral take), the eGeMAPS listener
(:mod:`bayes_sfc.evaluation.egemaps_listener`) is scored twice per group of
functionals, with the listener of each take's fold held fixed:

- the stimuli with that group's functionals replaced by the real take's
  (``stimulus_with_real``): what rendering the group right would give;
- the real takes with that group replaced by the stimulus's
  (``real_with_stimulus``): what rendering it as now costs the real takes.

A gap carried by one group shows as a large rise in the first and a large fall in
the second; a gap spread over many groups shows as small changes everywhere.
Swapping columns keeps every other functional at its value, so the groups'
changes need not add up.

Examples
--------
>>> g = functional_groups(["F0semitoneFrom27.5Hz_sma3nz_amean", "mfcc1_sma3_amean",
...                        "MeanUnvoicedSegmentLength", "HNRdBACF_sma3nz_amean"])
>>> {k: v for k, v in g.items() if v}
{'F0': [0], 'temporal': [2], 'HNR, jitter, shimmer': [3], 'MFCC and spectral flux': [1]}
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .egemaps_listener import egemaps_names, listen_egemaps

__all__ = ["FUNCTIONAL_GROUPS", "functional_groups", "swap_accuracies"]

#: eGeMAPS v02 functional groups, by name prefix (every functional falls in exactly one)
FUNCTIONAL_GROUPS = (
    ("F0", ("F0semitone",)),
    ("loudness", ("loudness_sma3", "equivalentSoundLevel")),
    ("temporal", ("loudnessPeaksPerSec", "VoicedSegments", "MeanVoiced", "StddevVoiced", "MeanUnvoiced",
                  "StddevUnvoiced")),
    ("HNR, jitter, shimmer", ("HNR", "jitter", "shimmer")),
    ("H1–H2, H1–A3", ("logRelF0",)),
    ("formant frequencies and bandwidths", ("F1frequency", "F1bandwidth", "F2frequency", "F2bandwidth",
                                            "F3frequency", "F3bandwidth")),
    ("formant amplitudes (re F0)", ("F1amplitude", "F2amplitude", "F3amplitude")),
    ("tilt, voiced (alpha, Hammarberg, slopes)", ("alphaRatioV", "hammarbergIndexV", "slopeV")),
    ("tilt, unvoiced", ("alphaRatioUV", "hammarbergIndexUV", "slopeUV", "spectralFluxUV")),
    ("MFCC and spectral flux", ("mfcc", "spectralFlux")),
)


def functional_groups(names: Sequence[str] | None = None) -> dict[str, list[int]]:
    """Column indices of each group of :data:`FUNCTIONAL_GROUPS` among ``names`` (default: eGeMAPS v02's 88).

    Groups are matched in order; a functional goes to the first group one of whose prefixes it starts with
    (``loudnessPeaksPerSec`` is temporal, not loudness, because temporal's prefixes are tried for it first).
    """
    names = list(egemaps_names() if names is None else names)
    temporal = dict(FUNCTIONAL_GROUPS)["temporal"]
    out: dict[str, list[int]] = {g: [] for g, _ in FUNCTIONAL_GROUPS}
    for j, n in enumerate(names):
        if n.startswith(temporal):
            out["temporal"].append(j)
            continue
        for g, prefixes in FUNCTIONAL_GROUPS:
            if n.startswith(prefixes):
                out[g].append(j)
                break
    return out


def _accuracy(X: np.ndarray, truth, speakers, listeners) -> float:
    ans = [str(listen_egemaps(lis, X[i:i + 1], speakers=[s])[0]) for i, (lis, s) in enumerate(zip(listeners, speakers))]
    return float(np.mean(np.array(ans) == np.asarray(truth, str)))


def swap_accuracies(X_real: np.ndarray, X_stim: np.ndarray, *, truth: Sequence[str], speakers: Sequence[str],
                    listeners: Sequence, names: Sequence[str] | None = None, top: int = 8) -> dict:
    """The listener's accuracy with groups of functionals swapped between real takes and their stimuli.

    Parameters
    ----------
    X_real, X_stim : (n, F) the real takes' and their stimuli's functionals, row by row
    truth, speakers : (n,) each take's style and speaker
    listeners : (n,) the listener that scores each take (trained on other sentences)
    names : the F functional names (default eGeMAPS v02's)
    top : how many single functionals to list

    Returns
    -------
    dict
        ``real_accuracy``, ``stimulus_accuracy``; ``groups``: per group its number of functionals,
        ``stimulus_with_real`` and ``real_with_stimulus`` (module docstring); ``single``: the ``top``
        functionals whose real value alone raises the stimuli's accuracy most (name, accuracy).
    """
    X_real, X_stim = np.asarray(X_real, float), np.asarray(X_stim, float)
    names = list(egemaps_names() if names is None else names)
    acc = lambda X: _accuracy(X, truth, speakers, listeners)      # noqa: E731
    out = {"n_takes": len(truth), "real_accuracy": acc(X_real), "stimulus_accuracy": acc(X_stim), "groups": {}}
    for g, cols in functional_groups(names).items():
        if not cols:
            continue
        a, b = X_stim.copy(), X_real.copy()
        a[:, cols], b[:, cols] = X_real[:, cols], X_stim[:, cols]
        out["groups"][g] = {"n_functionals": len(cols), "stimulus_with_real": acc(a), "real_with_stimulus": acc(b)}
    single = []
    for j, n in enumerate(names):
        a = X_stim.copy()
        a[:, j] = X_real[:, j]
        single.append((acc(a), n))
    single.sort(key=lambda t: (-t[0], t[1]))
    out["single"] = [{"functional": n, "stimulus_with_real": v} for v, n in single[:top]]
    return out
