"""The oracle condition: a real expressive take's own prosody rendered onto its neutral take.

For a held-out expressive take and the neutral take of the same actor and
sentence, the oracle *variant* carries the expressive take's measured
per-syllable values, mapped onto the neutral take's syllables
(:func:`bayes_sfc.features.align.align_syllables`):

- melody: its stylised f0 points, moved from the actor's register to the
  input's register (the conversion turns semitones into Hz with the input's);
  unvoiced points are interpolated along the syllables from the voiced ones
  (the whole contour falls back to the neutral's when none is voiced);
- rhythm: its lengthening coefficients C;
- energy: its nucleus energies, re the input's register energy.

It goes through exactly the conversion's synthesis path
(:func:`bayes_sfc.synthesis.convert.convert` with ``method="given"``), so it is
the ceiling of what a conversion can reach with prosody alone.
"""

from __future__ import annotations

import numpy as np

from ..features.featureset import FeatureSet
from ..features.align import align_syllables
from ..models.take_data import has_voice_quality, voice_values
from ..synthesis.variants import Variant

__all__ = ["oracle_variant"]


def _fill(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    flat = v.ravel()
    ok = np.isfinite(flat)
    if not ok.any():
        return np.asarray(fallback, float).copy()
    x = np.arange(flat.size)
    return np.interp(x, x[ok], flat[ok]).reshape(v.shape)


def oracle_variant(fs: FeatureSet, k: int, inp, *, register_hz: float | None = None, voice: bool = False):
    """The :class:`~bayes_sfc.synthesis.variants.Variant` rendering take ``k``'s prosody onto ``inp``.

    Parameters
    ----------
    fs : FeatureSet
        Holds take ``k`` (its f0 in semitones re its actor's register).
    k : int
        The expressive take.
    inp : NeutralInput
        The neutral take it is rendered onto (:func:`bayes_sfc.synthesis.convert.load_neutral`).
    register_hz : float, optional
        The actor's register (default: ``fs``'s record of it).
    voice : bool
        Also carry the take's own voice quality (``"voice"``: alpha ratio, HNR, formant mean, envelope coefficients;
        :func:`~bayes_sfc.models.take_data.voice_values`), which ``--vocoder world`` renders; needs a
        feature set with voice quality (ValueError otherwise).  NaN where unmeasured: no change there.
    """
    u = fs.utterances[k]
    sl = fs.utterance_slice(k)
    reg = register_hz or fs.registers[u["actor"]]
    idx = align_syllables([s.text for s in inp.utt.syllables], u.get("syllables") or [""] * u["n_syllables"])
    f0 = np.where(fs.arrays["f0_mask"][sl], fs.arrays["f0"][sl], np.nan)[idx]
    f0 = f0 + 12.0 * np.log2(reg / inp.register_hz)
    f0 = _fill(f0, _fill(np.asarray(inp.f0_st, float), np.zeros_like(f0)))
    C = np.asarray(fs.arrays["C"][sl], float)[idx]
    e = np.asarray(fs.arrays["energy_db"][sl], float)[idx] - inp.energy_ref_db
    e = np.where(np.isfinite(e), e, inp.energy_db - inp.energy_ref_db)
    contours = {"melody": f0, "rhythm": C[:, None], "energy": e[:, None]}
    if voice:
        if not has_voice_quality(fs):
            raise ValueError("an oracle with voice quality needs features extracted with voice quality")
        contours["voice"] = voice_values(fs.arrays["vq"][sl], fs.arrays["vq_mask"][sl])[idx]
    return Variant(index=1, draw=-1, contours=contours, before_gv=contours,
                   gv_target={g: np.full(v.shape[1], np.nan) for g, v in contours.items()})
