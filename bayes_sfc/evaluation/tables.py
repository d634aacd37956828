"""Markdown tables of one held-out evaluation's metrics, and its headline checks.

Used by ``bayes-sfc evaluate`` and the evaluation report (:mod:`bayes_sfc.reports.evaluation`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["markdown_section", "headline", "fmt", "GROUP_UNITS", "VAR_UNITS"]

GROUP_UNITS = {"melody": "st", "rhythm": "", "energy": "dB"}
VAR_UNITS = {"f0_st": "st", "C": "", "energy_db": "dB"}


def fmt(x, p: int = 3) -> str:
    """``x`` with ``p`` decimals; "–" for None and non-finite floats."""
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "–"
    return f"{x:.{p}f}" if isinstance(x, float) else str(x)


def _num(x) -> float:
    """``x``, or NaN for None (a NaN saved to JSON reads back as null)."""
    return float("nan") if x is None else x


def headline(metrics: dict) -> list[dict]:
    """The checks the evaluation issue asks about, with their values (nothing is hidden when they fail)."""
    c = metrics.get("contours", {}).get("melody", {})
    b = c.get("baseline", {})
    lis = metrics.get("listener", {})
    conv = lis.get("converted", {})
    var = metrics.get("variants", {}).get("f0_st", {})
    rows = []
    if b:
        rows.append({"check": "posterior-mean f0 RMSE ≤ baseline (st, same values)",
                     "value": f"{fmt(b.get('rmse_bayes_same_rows'), 2)} vs {fmt(b.get('rmse'), 2)}",
                     "holds": bool(_num(b.get("rmse_bayes_same_rows")) <= _num(b.get("rmse")))})
    if c:
        cov = _num(c.get("coverage90"))
        rows.append({"check": "f0 90 % interval coverage in [0.85, 0.95]", "value": fmt(cov, 3),
                     "holds": bool(0.85 <= cov <= 0.95)})
    if conv and "real" in lis:
        r = _num(conv.get("macro_f1_ratio_to_real"))
        rows.append({"check": "listener macro-F1 converted ≥ 0.9 × real",
                     "value": f"{fmt(conv['macro_f1'], 2)} vs {fmt(lis['real']['macro_f1'], 2)} (ratio {fmt(r, 2)})",
                     "holds": bool(np.isfinite(r) and r >= 0.9)})
        if "oracle" in lis:
            ro = _num(conv.get("accuracy_ratio_to_oracle"))
            ri = conv.get("accuracy_ratio_to_oracle_bootstrap", {}).get("ratio_interval")
            ci = f", 95 % bootstrap by line [{fmt(ri[0], 2)}, {fmt(ri[1], 2)}]" if ri else ""
            rows.append({"check": "listener accuracy converted ≥ 0.9 × oracle (real prosody, same synthesis)",
                         "value": f"{fmt(conv.get('accuracy'), 2)} vs {fmt(lis['oracle'].get('accuracy'), 2)} "
                                  f"(ratio {fmt(ro, 2)}{ci}; real takes {fmt(lis['real'].get('accuracy'), 2)})",
                         "holds": bool(np.isfinite(ro) and ro >= 0.9)})
        lr = conv.get("lr_test_vs_real", {})
        bt = lr.get("bootstrap_by_line", {})
        gi = bt.get("G_interval")
        rows.append({"check": "LR test converted vs real responses (p > 0.05: no detectable difference)",
                     "value": f"G = {fmt(lr.get('G'), 1)}, dof {lr.get('dof')}, p = {fmt(lr.get('p_value'), 3)}"
                              + (f"; G 95 % bootstrap by line [{fmt(gi[0], 1)}, {fmt(gi[1], 1)}], "
                                 f"p > 0.05 in {fmt(100 * bt['share_p_above_0.05'], 0)} % of resamples" if gi else ""),
                     "holds": bool(_num(lr.get("p_value")) > 0.05)})
    if var:
        dr = _num(var.get("diversity_ratio"))
        rows.append({"check": "f0 diversity / real repeated-take spread in [0.5, 2]", "value": fmt(dr, 2),
                     "holds": bool(np.isfinite(dr) and 0.5 <= dr <= 2)})
    return rows


def _headline_md(rows: list[dict]) -> list[str]:
    out = ["| check | value | holds |", "|---|---|---|"]
    out += [f"| {r['check']} | {r['value']} | {'yes' if r['holds'] else '**no**'} |" for r in rows]
    return out


def markdown_section(m: dict, *, figures: dict | None = None, level: int = 2) -> list[str]:
    """Markdown tables (and figure links) of one evaluation's metrics."""
    h = "#" * level
    figures = figures or {}
    L = [f"{h} Headline", ""] + _headline_md(headline(m)) + [""]
    L += _runs_md(m.get("runs", {}))
    L += _contours_md(m, h, figures)
    L += _listener_md(m.get("listener", {}), h, figures)
    L += _listener_gap_md(m.get("listener_gap", {}), h)
    L += _egemaps_md(m.get("listener_egemaps", {}), h)
    L += _variants_md(m, h, figures)
    return L


def _runs_md(runs: dict) -> list[str]:
    """What was held out and scored, and the fall-backs."""
    L: list[str] = []
    if runs:
        held = runs.get("held_out_sentences", [])
        L += [f"Held-out sentences: {'; '.join(', '.join(x) for x in held)} "
              f"({sum(runs.get('n_heldout_expressive_takes', []))} expressive takes scored; "
              f"{sum(runs.get('n_converted_inputs', []))} neutral inputs converted, "
              f"{sum(runs.get('n_conversions', []))} conversions).", ""]
        skipped = sum(x or 0 for x in runs.get("skipped_unknown_style", []))
        no_base = sum(len(x or []) for x in runs.get("heldout_takes_without_baseline", []))
        if skipped or no_base:          # fall-backs, said where they happened
            L += [f"Fall-backs: {skipped} conversion(s) skipped (no network for that actor and style); "
                  f"{no_base} held-out take(s) without a baseline prediction (NaN, left out of its scores).", ""]
        unmeasurable: dict = {}
        for by in runs.get("unmeasurable_by_set", []):
            for name, n in (by or {}).items():
                unmeasurable[name] = unmeasurable.get(name, 0) + n
        if unmeasurable:
            L += ["Unmeasurable conversions (no voiced frame: f0 cannot be measured): "
                  + ", ".join(f"{n} of set {name}" for name, n in sorted(unmeasurable.items()))
                  + ". Each counts as a take the listener did not recognise; the variant figures leave it out.", ""]
    return L


def _contours_md(m: dict, h: str, figures: dict) -> list[str]:
    """The held-out contour table (RMSE, correlation, coverage, CRPS)."""
    L: list[str] = []
    L += [f"{h} Contours (held-out expressive takes)", "",
          "| group | n | RMSE Bayes mean | RMSE baseline | RMSE copy-neutral | corr Bayes | corr baseline "
          "| corr copy-neutral | cov50 | cov90 | CRPS Bayes | CRPS baseline |", "|---|" + "---|" * 11]
    for g, r in m.get("contours", {}).items():
        b = r.get("baseline", {})
        u = GROUP_UNITS.get(g, "")
        L.append(f"| {g}{' (' + u + ')' if u else ''} | {r['n_values']} | {fmt(r['rmse_bayes'])} | {fmt(b.get('rmse'))} | "
                 f"{fmt(r['rmse_copy_neutral'])} | {fmt(r.get('corr_bayes'))} | {fmt(b.get('corr'))} | "
                 f"{fmt(r.get('corr_copy_neutral'))} | {fmt(r['coverage50'])} | {fmt(r['coverage90'])} | "
                 f"{fmt(r['crps_bayes'])} | {fmt(b.get('crps'))} |")
    L += ["", "RMSE and correlation of the baseline are over the values it can predict (a (actor, style) it saw); "
          "the Bayesian figures on those same values: "
          + "; ".join(f"{g} {fmt(r.get('baseline', {}).get('rmse_bayes_same_rows'))}"
                      for g, r in m.get("contours", {}).items()) + ".", ""]
    if "calibration" in figures:
        L += [f"![calibration]({figures['calibration']})", ""]
    return L


def _listener_md(lis: dict, h: str, figures: dict) -> list[str]:
    """The automatic listener: F1 per stimulus kind, accuracies, LR tests."""
    L: list[str] = []
    if lis:
        L += [f"{h} Automatic listener", "",
              "Trained on the real expressive takes of the training sentences (statistics of "
              "`bayes_sfc.evaluation.listener`), applied to held-out takes.", "",
              "| stimuli | n | macro-F1 | " + " | ".join(f"F1 {s}" for s in lis[next(iter(lis))]["labels"]) + " |",
              "|---|---|---|" + "---|" * len(lis[next(iter(lis))]["labels"])]
        for name, r in lis.items():
            L.append(f"| {name} | {r['n']} | {fmt(r['macro_f1'], 2)} | "
                     + " | ".join(fmt(r["f1"][s], 2) for s in r["labels"]) + " |")
        L.append("")
        L.append("Accuracy: " + "; ".join(f"{name} {fmt(r.get('accuracy'), 2)}" for name, r in lis.items())
                 + ".  The *oracle* renders each held-out real take's own measured prosody (f0 points, durations, "
                   "energy) onto its neutral take through the conversion's synthesis path: the ceiling of a "
                   "prosody-only conversion.")
        L.append("")
        for name in ("oracle", "converted", "baseline"):
            t = lis.get(name, {}).get("lr_test_vs_real")
            if t:
                bt = t.get("bootstrap_by_line", {})
                extra = (f"; bootstrap by line ({bt['n_lines']} lines, {bt['n_boot']} resamples): G 95 % "
                         f"[{fmt(bt['G_interval'][0], 1)}, {fmt(bt['G_interval'][1], 1)}], p > 0.05 in "
                         f"{fmt(100 * bt['share_p_above_0.05'], 0)} %" if bt.get("G_interval") else "")
                L.append(f"- LR test {name} vs real: G = {fmt(t['G'], 2)}, dof {t['dof']}, p = {fmt(t['p_value'], 4)} "
                         f"({t['n_synthetic']} vs {t['n_real']} responses; {t['responses']}{extra})")
        L.append("")
        if "confusion" in figures:
            L += [f"![confusion matrices]({figures['confusion']})", ""]
    return L


def _listener_gap_md(gap: dict, h: str) -> list[str]:
    """The listener's accuracy with each statistic's style means moved to the training takes', and the biases."""
    if not gap:
        return []
    sets = [n for n in ("converted", "oracle") if n in gap]
    names = gap[sets[0]]["names"]
    L = [f"{h}# What the listener hears differently", "",
         "Accuracy with one statistic's per-style mean moved to the listener's training takes' (each stimulus "
         "keeps its deviation from its style's mean, every other statistic its value; "
         "`bayes_sfc/evaluation/listener_gap.py`), then with all moved:", "",
         "| statistic | " + " | ".join(sets) + " |", "|---|" + "---|" * len(sets),
         "| none (as heard) | " + " | ".join(fmt(gap[n]["accuracy"], 3) for n in sets) + " |"]
    L += [f"| {k} | " + " | ".join(fmt(gap[n]["corrected"][k], 3) for n in sets) + " |" for k in names]
    L += ["| all | " + " | ".join(fmt(gap[n]["all_corrected"], 3) for n in sets) + " |", ""]
    for n in sets:
        styles = list(gap[n]["bias"])
        L += [f"Bias of the {n} stimuli per style: their mean minus the training takes' mean, in the training "
              "takes' sd within the style:", "",
              "| statistic | " + " | ".join(f"{s} (n {gap[n]['n_style'][s]})" for s in styles) + " |",
              "|---|" + "---|" * len(styles)]
        L += [f"| {k} | " + " | ".join(fmt(gap[n]["bias"][s][j], 2) for s in styles) + " |"
              for j, k in enumerate(names)]
        L.append("")
    return L


def _egemaps_md(eg: dict, h: str) -> list[str]:
    """The eGeMAPS listeners (all functionals, prosody only): accuracy, macro-F1 and the LR test per set."""
    if not eg:
        return []
    L = [f"{h} eGeMAPS listener", "",
         "openSMILE eGeMAPS v02 functionals, z-scored per speaker over the training takes, logistic regression "
         "with C chosen by leave-one-sentence-out on the training sentences "
         "(`bayes_sfc.evaluation.egemaps_listener`); *prosody* keeps the F0, loudness and temporal functionals. "
         "`*_world` sets are rendered by WORLD; `oracle_world_vq` also carries the real take's own voice quality.",
         "", "| listener | stimuli | n | accuracy | macro-F1 | accuracy / oracle | LR G vs real (p) |",
         "|---|---|---|---|---|---|---|"]
    for lname, lis in eg.items():
        for name, r in lis.items():
            if not isinstance(r, dict) or "accuracy" not in r:
                continue
            t = r.get("lr_test_vs_real", {})
            lr = f"{fmt(t['G'], 1)} ({fmt(t['p_value'], 3)})" if t else "–"
            L.append(f"| {lname} | {name} | {r['n']} | {fmt(r['accuracy'], 2)} | {fmt(r['macro_f1'], 2)} | "
                     f"{fmt(r.get('accuracy_ratio_to_oracle'), 2)} | {lr} |")
    return L + [""]


def _variants_md(m: dict, h: str, figures: dict) -> list[str]:
    """The variants measured on the converted audio against the real spread."""
    L: list[str] = []
    var = m.get("variants", {})
    if var.get("n_lines"):
        L += [f"{h} Variants (measured on the converted audio)", "",
              f"{var['n_lines']} converted lines of {var['n_variants']} variants, {var['n_lines_with_real_take']} "
              f"with a real take of the same actor, sentence and style; real spread from "
              f"{var['n_real_repeat_groups']} groups of repeated takes."
              + (f"  {var['n_variants_other_syllable_count']} written variants measured back at another syllable "
                 f"count than their input and are left out of these figures."
                 if var.get("n_variants_other_syllable_count") else ""), "",
              "| feature | variants | copy-neutral | baseline | mean of N | error of mean | best of N | diversity "
              "| real spread | diversity ratio |", "|---|" + "---|" * 9]
        for f in VAR_UNITS:
            for key, label in (("variants", "converted"), ("variants_no_process", "converted, no process draws")):
                if f in m.get(key, {}):
                    d = m[key][f]
                    L.append(f"| {f} | {label} | " + " | ".join(fmt(d.get(k)) for k in
                             ("copy_neutral", "baseline", "mean_of_n", "of_mean", "best_of_n", "diversity",
                              "real_spread", "diversity_ratio")) + " |")
        L.append("")
        if "variants" in figures:
            L += [f"![variants]({figures['variants']})", ""]
    return L
