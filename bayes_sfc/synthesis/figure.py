"""The variants figure ``variants_f0.png`` that ``convert`` writes beside the variants.

The variants' f0 targets and measured f0 over the posterior band of the
contour mean, and the neutral contour.  Drawn on a matplotlib ``Figure``
without pyplot (no backend needed; a cold ``convert`` does not import pyplot).
"""

from __future__ import annotations

import numpy as np

from ..features.acoustic import measure_pitch
from ..models.posterior import POINT_COORDS, predict_contours
from ..models.take_posterior import predict_take
from ..seeds import subkeys
from .control import mix_label
from .psola import sound
from matplotlib import colormaps
from matplotlib.figure import Figure

__all__ = ["variants_figure"]


def variants_figure(model, inp, rendered, *, style: str | None, actor: str | None, seed: int, band_draws: int = 200,
                    intensity: float = 1.0, blend=None, take_input=None):
    """Variants' f0 over the posterior band and the neutral contour (stylised points and tracks).

    ``intensity`` and ``blend`` (take model only) are those of the conversion
    (:func:`bayes_sfc.models.take_posterior.predict_take`): the band is the
    contour mean at that intensity / blend.  ``take_input`` is what the take
    model reads of the neutral input
    (:func:`bayes_sfc.synthesis.convert.neutral_take_input`; take model only).
    """
    n = inp.utt.n_syllables
    x = (np.arange(n)[:, None] + np.asarray(POINT_COORDS)[None]).ravel()
    # the band's own key: a named subkey of the conversion's seed, not the root the variant keys fold from
    band_key = subkeys(seed, ("figure_band",))["figure_band"]
    v, band_label, line_label = _band_draws(model, n, style=style, actor=actor, key=band_key, band_draws=band_draws,
                                            intensity=intensity, blend=blend, take_input=take_input)
    v = v.reshape(v.shape[0], -1)
    lo, hi = np.quantile(v, [0.05, 0.95], axis=0)
    fig = Figure(figsize=(9, 6.5))
    a1, a2 = fig.subplots(2, 1)
    a1.fill_between(x, lo, hi, color="0.8", lw=0, label=band_label)
    a1.plot(x, inp.f0_st.ravel(), "k--", lw=1.2, label="neutral input")
    cmap = colormaps["tab10"]
    for j, (var, timing, meas, y) in enumerate(rendered):
        c = cmap(j % 10)
        a1.plot(x, var.contours["melody"].ravel(), "-", color=c, lw=1.2, label=f"variant {var.index} target")
        a1.plot(x, meas["f0_st"].ravel(), "o", color=c, ms=3)
        if "track" in meas:      # the voiced frames convert measured already (no second pitch pass)
            t_v, hz_v = meas["track"]
        else:
            tr = measure_pitch(sound(y, inp.sr), floor=inp.pitch_range[0], ceiling=inp.pitch_range[1])
            t_v, hz_v = tr.times[tr.voiced], tr.f0[tr.voiced]
        a2.plot(t_v, 12 * np.log2(np.maximum(hz_v, 1e-9) / inp.register_hz), ".", color=c, ms=2)
    # the input's voiced frames from its analysis (load_neutral's second pitch pass, same range)
    a2.plot(inp.pitch_t, 12 * np.log2(np.maximum(inp.pitch_hz, 1e-9) / inp.register_hz), ".", color="k", ms=2,
            label="neutral input")
    a1.set_xlabel("syllable (20/50/80 % of each nucleus)")
    a1.set_ylabel("f0 (st re input register)")
    title = mix_label(style, blend) + ("" if intensity == 1.0 else f", intensity {intensity:g}")
    a1.set_title(f"{title}: {len(rendered)} variants\n({line_label}; dots: measured on the output)", fontsize=9)
    a1.legend(fontsize=7, ncol=3)
    a1.grid(alpha=0.3)
    a2.set_xlabel("time (s)")
    a2.set_ylabel("f0 (st re input register)")
    a2.set_title("Praat pitch of the outputs (colours as above) and of the neutral input (black)")
    a2.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def _band_draws(model, n: int, *, style, actor, key, band_draws: int, intensity: float, blend, take_input):
    """Draws (draws, n, 3) of the f0 contour mean the band shows (3 points per syllable), and the labels
    of the band and of the lines."""
    take = getattr(model, "take", None)
    if take is not None:       # the take model's contour mean given this neutral input

        v = predict_take(take, take_input, actor=actor, style=None if blend else style,
                         key=key, kind="mean", num_draws=band_draws, intensity=intensity,
                         blend=blend)[:, :, :3]
        band_label = "90 % band of the take model's contour mean (no take effects)"
        line_label = "lines: variant targets, posterior-predictive takes"
    else:
        ds = predict_contours(model.generators, n, actor=actor, style=style, key=key,
                              num_draws=band_draws)
        v = ds["melody"].values
        band_label = "90 % band of the mean contour (before GV and process draws)"
        line_label = "lines: targets after GV"
    return v, band_label, line_label
