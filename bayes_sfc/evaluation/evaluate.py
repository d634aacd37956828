"""Held-out evaluation of one fitted model: contours, calibration, an automatic listener, variants.

``bayes-sfc evaluate --model M --corpus C --out DIR`` runs :func:`evaluate`.
The *held-out* takes are those of sentences the model was not fitted on
(``model.meta["training"]["sentences"]``); nothing is scored on a training
sentence.  One run (:func:`run_heldout`) gives raw results that several folds
can pool (:func:`summarise`):

1. **Contours** — for every held-out expressive take, the posterior mean, the
   deterministic baseline and copy-neutral (the neutral take of the same actor
   and sentence) against the measured contour: RMSE and correlation per feature
   group; coverage of the 50 %/90 % posterior-predictive intervals, CRPS, PIT
   values and a coverage curve (nominal vs empirical).
2. **Automatic listener** (:mod:`bayes_sfc.evaluation.listener`) trained on the
   real expressive takes of the *training* sentences, applied to (a) the real
   held-out expressive takes, (b) our conversions of the held-out neutral takes
   (``samples`` posterior variants per line and style; features re-extracted
   from the converted audio with the real takes' rulers: same pitch ranges,
   registers and phone means) and (c) the baseline's conversions.  F1 per style,
   macro-F1, confusions, and the likelihood-ratio (G) test of each synthetic
   response table against the real one.  The test uses the *first* variant of
   each line only, so that both tables count one response per stimulus and the
   N correlated variants of one line do not inflate G; F1 and confusions pool
   every variant.
3. **Variants** (:mod:`bayes_sfc.evaluation.variants_eval`) — against each real
   held-out take of the same actor, sentence and style: mean-of-N error,
   error of the N-variant mean, best-of-N error, diversity among the N variants,
   and its ratio to the spread between real repeated takes.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..corpus.assemble import utterance_from_textgrid
from ..corpus.export import write_utterance_textgrid
from ..corpus.model import Corpus
from ..errors import InputError, OutputError, UnknownStyleError, UnvoicedError
from ..features.acoustic import AcousticSettings
from ..features.extract import extract_features
from ..features.featureset import load_features
from ..io import atomic_dir, atomic_write_json, atomic_write_text
from ..models.store import load_model
from ..models.take import VOICE
from ..models.take_data import has_voice_quality
from ..progress import bar
from ..seeds import check_seed, line_seed, numpy_seed, subkeys
from ..sources import open_corpus
from ..synthesis.convert import convert, load_neutral
from .figures import figures
from .heldout import _cat, predict_heldout, score
from .listener import (
    accuracy_ratio_bootstrap, likelihood_ratio_test, listen, lr_test_bootstrap, scores, take_statistics, train_listener,
)
from .listener_gap import gap_counts, pool_gaps
from .metrics import interval_coverage, pit_values, rmse
from .oracle import oracle_variant
from .tables import markdown_section
from .egemaps_listener import egemaps_functionals, listen_egemaps, train_egemaps_listener
from .variants_eval import real_spread, summarise_variants, variant_rows

__all__ = ["EvaluationError", "HeldoutRun", "heldout_split", "run_heldout", "summarise", "evaluate"]

#: the conversion sets whose listener gap (:mod:`~bayes_sfc.evaluation.listener_gap`) is measured
GAP_SETS = ("oracle", "converted")


class EvaluationError(InputError):
    """The model and corpus cannot be evaluated together (e.g. no held-out sentence)."""


@dataclass
class HeldoutRun:
    """Raw results of one model on its held-out sentences (pool several with :func:`summarise`)."""

    predictions: object                                  # heldout.FoldPredictions
    listener: dict = field(default_factory=dict)         # set -> {"truth": [...], "answers": [...]}
    variants: dict = field(default_factory=dict)         # set -> per (input, style) rows (variants_eval)
    info: dict = field(default_factory=dict)
    # eGeMAPS listeners ("all", "prosody") -> set -> answers, as ``listener`` (empty unless asked for)
    listener_egemaps: dict = field(default_factory=dict)
    # per converted variant with a voice contour: set, style, predicted / measured / input voice quality (n, 8)
    voice: list = field(default_factory=list)
    # set -> the listener's counts with each statistic's style means corrected (listener_gap.gap_counts)
    listener_gap: dict = field(default_factory=dict)


def heldout_split(model, fs) -> tuple[list[int], list[int], list[str]]:
    """(training utterances, held-out utterances, held-out sentences) of ``fs`` for ``model``.

    A corpus that shares no sentence with the model's training corpus (new sentences kept
    in a folder of their own) is held out whole: the training list is then empty and the
    caller reads the training takes from the model's recorded feature set
    (:func:`training_features`).

    Raises
    ------
    EvaluationError
        When every sentence of ``fs`` was used in training.
    """
    trained = set(model.meta.get("training", {}).get("sentences") or [])
    if not trained:
        raise EvaluationError(None, "the model does not record its training sentences (fitted by an older "
                                    "version?); refit it with `bayes-sfc fit`")
    sents = sorted({u["sentence"] for u in fs.utterances})
    if not trained & set(sents):     # a corpus of new sentences only: every take is held out
        return [], list(range(len(fs.utterances))), sents
    held = [s for s in sents if s not in trained]
    if not held:
        raise EvaluationError(None, f"the model was fitted on every sentence of corpus {fs.meta.get('corpus')!r}; "
                                    "nothing is held out (refit with `bayes-sfc fit --hold-out S1,S2,...`)")
    train = [k for k, u in enumerate(fs.utterances) if u["sentence"] in trained]
    test = [k for k, u in enumerate(fs.utterances) if u["sentence"] in held]
    return train, test, held


def training_features(model):
    """(feature set, utterance indices) the model was fitted on, from the path its manifest records."""
    path = (model.meta.get("features") or {}).get("path")
    if not path or not Path(path).is_dir():
        raise EvaluationError(None, "the corpus holds none of the model's training sentences, and the model's "
                                    f"training features ({path or 'no path recorded'}) are not available to train "
                                    "the listener: evaluate on the training corpus (held-out sentences) or keep "
                                    "the features the model was fitted on")
    fs = load_features(path)
    ids = set(model.meta.get("training", {}).get("utterances") or [])
    train = [k for k, u in enumerate(fs.utterances) if u["id"] in ids] if ids else list(range(len(fs.utterances)))
    return fs, train


def _bar(it, progress, desc, total):
    return bar(it, desc=desc, total=total, unit="line", enabled=progress)


def run_heldout(model, fs, corpus, *, samples: int = 5, seed: int = 0, num_draws: int = 300, workdir=None,
                max_inputs: int | None = None, compare_no_process: bool = False, oracle: bool = True,
                progress: bool = False, egemaps: bool = False, vocoders=("psola",)) -> HeldoutRun:
    # over 60 lines: a 40-line docstring (every option); the body (~25 lines) is named steps
    """Evaluate ``model`` on the held-out sentences of ``fs`` (features of ``corpus``).

    Parameters
    ----------
    model : FittedModel
    fs : FeatureSet
        Features of ``corpus`` (``extract_features(corpus)``).
    corpus : Corpus
        The takes (audio and alignments), for the conversions.
    samples : int
        Posterior variants per converted line and style.
    seed : int
        The root of every random draw, split once into named subkeys
        (:func:`bayes_sfc.seeds.subkeys`): ``predictions`` (the key of the posterior
        draws of the contour metrics), ``listener`` (the listener's scikit-learn
        seed) and ``conversions`` (the root of the ``convert`` calls' seeds: each held-out line
        converts with its own, :func:`bayes_sfc.seeds.line_seed`, so that the variants of
        different lines are independent draws).
    num_draws : int
        Posterior draws for the contour metrics.
    workdir : path, optional
        Where the conversions are written (default: a temporary folder, removed).
    max_inputs : int, optional
        Convert at most this many held-out neutral takes (default all).
    compare_no_process : bool
        Also convert without process draws (set ``converted_no_process``), to
        show what the process draws change.
    oracle : bool
        Also render every held-out expressive take's own prosody onto its neutral
        take (set ``oracle``, :mod:`bayes_sfc.evaluation.oracle`): the ceiling of
        conversion through the same synthesis path.
    egemaps : bool
        Also run the field's standard listener (:mod:`bayes_sfc.evaluation.egemaps_listener`: openSMILE
        eGeMAPS v02 functionals, per-speaker z-scores over the training takes, C by leave-one-sentence-out
        on the training sentences), with all 88 functionals and the prosody-only subset, on every set
        (``run.listener_egemaps``).  Needs the training takes' audio in ``corpus``.
    vocoders : sequence of {"psola", "world"}
        The synthesis back-ends of the conversion sets: ``"psola"`` gives ``converted``, ``baseline``
        and ``oracle``; ``"world"`` adds ``converted_world`` (with a voice-quality take model its
        variants' voice quality is rendered) and ``oracle_world``, and, when ``fs`` has voice quality,
        ``oracle_world_vq`` (the real take's own voice quality as well, :func:`~.oracle.oracle_variant`).
    """
    # one root, one split: predictions -> predict_heldout's key; listener -> its scikit-learn seed;
    # conversions -> the root of the convert calls' seeds, one per line (seeds.line_seed: lines never share draws)
    keys = subkeys(seed, ("predictions", "listener", "conversions"))
    train, held, test_expr, inputs, unknown = _heldout_takes(model, fs, egemaps=egemaps, max_inputs=max_inputs)
    baselines = {"baseline": model.baseline} if model.baseline is not None else {}
    preds = predict_heldout(fs, model.generators, baselines, test_expr, key=keys["predictions"], num_draws=num_draws,
                            take=getattr(model, "take", None))

    fs_train, train_src, lis, styles = _heldout_listener(model, fs, train, key=keys["listener"])
    listener = {"real": _listen_real(lis, fs, test_expr, styles)}

    # conversions of the held-out neutral takes, into every style the listener knows
    sets = _conversion_sets(compare_no_process, oracle, vocoders=vocoders,
                            voice="world" in vocoders and has_voice_quality(fs))
    fs_conv, conv_meta, counts, X_conv = _convert_heldout(
        model, fs, corpus, inputs, test_expr, styles, sets, has_baseline=bool(baselines), samples=samples,
        seed=numpy_seed(keys["conversions"]), workdir=workdir, progress=progress, egemaps=egemaps)
    # the converted takes fs_conv measured, in its order (an unmeasurable one, no voiced frame, is not among them)
    measured = [m for m in conv_meta if m["measured"]]
    gaps = {}
    if fs_conv is not None:
        stats_conv = take_statistics(fs_conv)            # the listener's statistics of every measured converted take
        listener.update(_listen_conversions(lis, fs, stats_conv, conv_meta, sets))
        gaps = _listener_gaps(lis, fs_train, train_src, stats_conv, measured)
    lis_eg = (_egemaps_listeners(fs, corpus, train, test_expr, styles, conv_meta, X_conv, sets,
                                 seed=numpy_seed(keys["listener"])) if egemaps else {})
    variants = _variant_sets(fs, fs_conv, measured, sets)
    info = _run_info(model, preds, fs_train, train_src, held=held, new_sentences=not train, test_expr=test_expr,
                     inputs=inputs, conv_meta=conv_meta, styles=styles, unknown=unknown, samples=samples,
                     num_draws=num_draws, counts=counts)
    return HeldoutRun(predictions=preds, listener=listener, variants=variants, info=info, listener_egemaps=lis_eg,
                      voice=_voice_rows(conv_meta), listener_gap=gaps)


def _heldout_takes(model, fs, *, egemaps: bool, max_inputs: int | None):
    """The takes of :func:`run_heldout` (:func:`heldout_split`), as indices into ``fs.utterances``.

    Returns ``(train, held, test_expr, inputs, unknown)``: the training takes, the held-out
    sentences, the held-out expressive takes of a style the model knows, the held-out neutral
    takes to convert (the first ``max_inputs``, if given) and the held-out styles the model
    does not know.

    Raises
    ------
    EvaluationError
        As :func:`heldout_split`; with ``egemaps``, when ``fs`` holds no training take.
    """
    neutral = fs.neutral_style
    train, test, held = heldout_split(model, fs)
    if egemaps and not train:       # before any work
        raise EvaluationError(None, "the eGeMAPS listener needs the training takes' audio: evaluate on a "
                                    "corpus that holds the training sentences")
    known = set(model.generators.styles)
    unknown = sorted({fs.utterances[k]["style"] for k in test} - known)
    test_expr = [k for k in test if fs.utterances[k]["style"] != neutral and fs.utterances[k]["style"] in known]
    inputs = [k for k in test if fs.utterances[k]["style"] == neutral]
    if max_inputs is not None:
        inputs = inputs[:max_inputs]
    return train, held, test_expr, inputs, unknown


def _heldout_listener(model, fs, train: list[int], *, key):
    """``(fs_train, train_src, listener, styles)``: the automatic listener (:func:`_train_heldout_listener`,
    seeded by ``key``) and the takes it was trained on.

    Those are the real expressive takes of the training sentences: of this corpus, or of the model's
    training corpus (:func:`training_features`) when this one holds new sentences only.
    """
    fs_train, train_src = (fs, train) if train else training_features(model)
    lis, styles = _train_heldout_listener(fs_train, train_src, fs.neutral_style, numpy_seed(key))
    return fs_train, train_src, lis, styles


def _run_info(model, preds, fs_train, train_src, *, held, new_sentences: bool, test_expr, inputs, conv_meta, styles,
              unknown, samples: int, num_draws: int, counts: dict) -> dict:
    """:class:`HeldoutRun`'s ``info``: what was held out, converted and skipped, and the real spread between
    repeated takes of the training sentences only (:func:`~.variants_eval.real_spread`)."""
    spreads = real_spread(fs_train, train_src)
    return {"held_out_sentences": held,
            "n_training_sentences": len({fs_train.utterances[k]["sentence"] for k in train_src}),
            "corpus_of_new_sentences": new_sentences,
            "n_heldout_expressive_takes": len(test_expr), "n_converted_inputs": len(inputs),
            "n_conversions": len(conv_meta), "listener_styles": styles, "styles_unknown_to_model": unknown,
            "samples": samples, "num_draws": num_draws, "real_spread": spreads,
            "generator": "take model" if getattr(model, "take", None) is not None else "ramps-only generators",
            "heldout_takes_without_neutral_input": list(preds.skipped),
            "heldout_takes_without_baseline": [list(x) for x in preds.no_baseline], **counts}


def _voice_rows(conv_meta: list[dict]) -> list[dict]:
    """:class:`HeldoutRun`'s ``voice``: one row per converted variant with a voice contour."""
    return [{"set": m["method"], "style": m["style"], **m["voice"]} for m in conv_meta if "voice" in m]


def _egemaps_listeners(fs, corpus, train, test_expr, styles, conv_meta, X_conv, sets, *, seed: int) -> dict:
    """The eGeMAPS listeners (all functionals, prosody only) trained on the real expressive training takes,
    and their answers on the real held-out takes and every conversion set (the structure of ``listener``)."""
    by_id = {u.id: u for u in corpus}
    neutral = fs.neutral_style
    tr = [k for k in train if fs.utterances[k]["style"] in styles and fs.utterances[k]["style"] != neutral]
    real = [k for k in test_expr if fs.utterances[k]["style"] in styles]
    X = egemaps_functionals([by_id[fs.utterances[k]["id"]].audio for k in tr + real])
    Xtr, Xre = X[:len(tr)], X[len(tr):]
    spk = lambda ks: [fs.utterances[k]["actor"] for k in ks]                    # noqa: E731
    out = {}
    for name, cols in (("all", None), ("prosody", "prosody")):
        el = train_egemaps_listener(Xtr, [fs.utterances[k]["style"] for k in tr], speakers=spk(tr),
                                    sentences=[fs.utterances[k]["sentence"] for k in tr], columns=cols, seed=seed)
        res = {"real": {"truth": [fs.utterances[k]["style"] for k in real],
                        "answers": listen_egemaps(el, Xre, speakers=spk(real)).tolist() if real else [],
                        "ids": [fs.utterances[k]["id"] for k in real],
                        "lines": [_line(fs.utterances[k]) for k in real]}, "C": el.C}
        if X_conv is not None and len(conv_meta):
            ans = listen_egemaps(el, X_conv, speakers=[fs.utterances[m["input"]]["actor"] for m in conv_meta])
            res.update(_answers_by_set(fs, [str(a) for a in ans], conv_meta, sets))
        out[name] = res
    return out


def _train_heldout_listener(fs_train, train_src, neutral: str, seed: int):
    """(listener, its styles): the automatic listener trained on the real expressive takes ``train_src``.

    Raises
    ------
    EvaluationError
        When those takes hold fewer than two expressive styles.
    """
    train_expr = [k for k in train_src if fs_train.utterances[k]["style"] != neutral]
    styles = sorted({fs_train.utterances[k]["style"] for k in train_expr})
    if len(styles) < 2:
        raise EvaluationError(None, "the training sentences hold fewer than two expressive styles: "
                                    "no listener can be trained")
    lis = train_listener(take_statistics(fs_train, train_expr),
                         [fs_train.utterances[k]["style"] for k in train_expr], seed=seed)
    return lis, styles


def _listen_real(lis, fs, test_expr: list[int], styles: list[str]) -> dict:
    """The listener's answers on the real held-out expressive takes of a style it knows (set ``real``)."""
    real = [k for k in test_expr if fs.utterances[k]["style"] in styles]
    return {"truth": [fs.utterances[k]["style"] for k in real],
            "answers": listen(lis, take_statistics(fs, real)).tolist() if real else [],
            "ids": [fs.utterances[k]["id"] for k in real],
            "lines": [_line(fs.utterances[k]) for k in real]}


def _conversion_sets(compare_no_process: bool, oracle: bool, *, vocoders=("psola",),
                     voice: bool = False) -> list[tuple[str, dict]]:
    """The sets of conversions to make: (set name, keyword arguments of ``convert``), in order.

    A ``"voice"`` keyword (oracle sets only) is :func:`_jobs`'s: the oracle carries the real take's voice
    quality."""
    bad = [v for v in vocoders if v not in ("psola", "world")]
    if bad or not vocoders:
        raise ValueError(f"vocoders must be some of 'psola', 'world', got {tuple(vocoders)!r}")
    sets = []
    if "psola" in vocoders:
        sets += [("converted", {"method": "bayes", "vocoder": "psola"}),
                 ("baseline", {"method": "baseline", "vocoder": "psola"})]
        if compare_no_process:
            sets.append(("converted_no_process", {"method": "bayes", "process": False, "vocoder": "psola"}))
        if oracle:
            sets.append(("oracle", {"method": "given", "vocoder": "psola"}))
    if "world" in vocoders:
        sets.append(("converted_world", {"method": "bayes", "vocoder": "world"}))
        if oracle:
            sets.append(("oracle_world", {"method": "given", "vocoder": "world"}))
            if voice:
                sets.append(("oracle_world_vq", {"method": "given", "vocoder": "world", "voice": True}))
    return sets


def _convert_heldout(model, fs, corpus, inputs, test_expr, styles, sets, *, has_baseline: bool, samples: int,
                     seed: int, workdir, progress: bool, egemaps: bool = False):
    """Convert every held-out neutral take ``inputs`` into every style in ``styles``, by every set in ``sets``.

    Returns ``(fs_conv, conv_meta, counts, X_conv)``: the features of the converted takes (measured
    with ``fs``'s rulers; ``None`` when nothing was converted or none could be measured), one metadata row per
    converted variant (:func:`_collect`; ``"measured"``: whether ``fs_conv`` holds it, in the same order), the
    fall-back counts (conversions skipped on :class:`UnknownStyleError`, in total and by set; variants with no
    voiced frame, which cannot be measured, by set: :data:`UNMEASURABLE`) and, with ``egemaps``, the eGeMAPS
    functionals of every converted take (else ``None``).  The conversions are written under ``workdir``
    (default: a temporary folder, removed).
    """
    post = model.generators
    by_id = {u.id: u for u in corpus}
    conv_utts, conv_meta = [], []
    # fall-backs, recorded in the output (runs.*): conversions skipped because the model cannot
    # convert to that (actor, style)
    counts: dict = {"skipped_unknown_style": 0, "skipped_unknown_style_by_method": {}}
    expr_of = _expressive_takes_by_line(fs, test_expr)
    with tempfile.TemporaryDirectory(prefix="bayes_sfc_eval_") as tmpd:
        wd = Path(workdir) if workdir is not None else Path(tmpd)
        wd.mkdir(parents=True, exist_ok=True)
        for k in _bar(inputs, progress, "converting", len(inputs)):
            u = fs.utterances[k]
            utt = by_id[u["id"]]
            tg = write_utterance_textgrid(utt, wd / f"{_safe(utt.id)}.TextGrid")
            actor = u["actor"] if u["actor"] in post.actors else None
            for s in styles:
                if s not in post.styles:
                    continue
                for name, kw in sets:
                    if kw["method"] == "baseline" and (actor is None or not has_baseline):
                        continue
                    jobs = _jobs(fs, name, kw, utt, tg, expr_of.get((u["actor"], u["sentence"], s), []))
                    for jn, (jname, jkw) in enumerate(jobs):
                        # each line its own seed: lines converted with one seed would share their draws
                        res = _convert_job(model, utt, tg, s, wd / f"{_safe(utt.id)}__{s}__{jname}", jkw,
                                           samples=samples, seed=line_seed(seed, utt.id), actor=actor)
                        if res is None:     # the baseline has no network for this (actor, style)
                            counts["skipped_unknown_style"] += 1
                            by = counts["skipped_unknown_style_by_method"]
                            by[name] = by.get(name, 0) + 1
                            continue
                        _collect(res, utt, u, k, s, name, jn, jname, conv_utts, conv_meta)
        fs_conv = X_conv = None
        counts["unmeasurable_by_set"] = {}
        if conv_utts:
            fs_conv = _measure_conversions(conv_utts, conv_meta, fs, counts, progress=progress)
            if egemaps:     # while the converted audio exists
                X_conv = egemaps_functionals([u.audio for u in conv_utts])
    return fs_conv, conv_meta, counts, X_conv


#: the automatic listener's answer for a converted take with no voiced frame: it cannot be measured, and it
#: counts as a take the listener did not recognise (never its style)
UNMEASURABLE = "(unmeasurable)"


def _measure_conversions(conv_utts: list, conv_meta: list[dict], fs, counts: dict, *, progress: bool):
    """The features of the converted takes ``conv_utts`` (``fs``'s rulers), those with no voiced frame left out:
    each row of ``conv_meta`` gets ``"measured"``, and ``counts["unmeasurable_by_set"]`` the left-out ones per
    set.  ``None`` when no take can be measured."""
    try:
        fs_conv = extract_features(Corpus(conv_utts, name="conversions", neutral_style=fs.neutral_style),
                                   reference=fs, hash_files=False, progress=progress, skip_unvoiced=True)
    except UnvoicedError:    # not one converted take has a voiced frame
        fs_conv = None
    skipped = {r["id"] for r in fs_conv.meta["skipped_unvoiced"]} if fs_conv is not None else {u.id for u in conv_utts}
    for u, m in zip(conv_utts, conv_meta):
        m["measured"] = u.id not in skipped
        if not m["measured"]:
            by = counts["unmeasurable_by_set"]
            by[m["method"]] = by.get(m["method"], 0) + 1
    return fs_conv


def _expressive_takes_by_line(fs, test_expr: list[int]) -> dict:
    """(actor, sentence, style) -> the held-out expressive takes of that line and style."""
    expr_of: dict = {}
    for k in test_expr:
        u = fs.utterances[k]
        expr_of.setdefault((u["actor"], u["sentence"], u["style"]), []).append(k)
    return expr_of


def _jobs(fs, name: str, kw: dict, utt, tg, expressive: list[int]) -> list[tuple[str, dict]]:
    """The conversions of one line into one style for set ``name``: (job name, ``convert`` keywords).

    One job, except for the oracle (method ``given``): one job per real take ``expressive``
    of this line in this style, its own prosody rendered onto the neutral take.
    """
    if kw["method"] != "given":
        return [(name, kw)]

    inp = load_neutral(utt.audio, tg, inventory=utt.inventory)
    kw = dict(kw)
    voice = kw.pop("voice", False)
    return [(f"{name}_{e}", {**kw, "given": oracle_variant(fs, e, inp, voice=voice)}) for e in expressive]


def _convert_job(model, utt, tg, style: str, out: Path, kw: dict, *, samples: int, seed: int, actor):
    """One conversion of ``utt`` into ``style`` written to ``out``; ``None`` on :class:`UnknownStyleError`."""
    try:
        return convert(model, wav=utt.audio, textgrid=tg, style=style, out=out, samples=samples,
                       seed=seed, actor=actor, inventory=utt.inventory, plot=False, force=True, **kw)
    except UnknownStyleError:
        return None


def _listen_conversions(lis, fs, stats_conv: np.ndarray, conv_meta: list[dict], sets) -> dict:
    """The listener's answers on the converted takes (the statistics ``stats_conv`` of the measured ones, in
    ``conv_meta``'s order), per set (every variant, and the first of each line); an unmeasurable take's answer
    is :data:`UNMEASURABLE`."""
    heard = iter(str(a) for a in listen(lis, stats_conv))
    return _answers_by_set(fs, [next(heard) if m["measured"] else UNMEASURABLE for m in conv_meta], conv_meta, sets)


def _listener_gaps(lis, fs_train, train_src, stats_conv: np.ndarray, conv_meta: list[dict], sets=GAP_SETS) -> dict:
    """Per set of ``sets`` that was converted: :func:`~.listener_gap.gap_counts` of its stimuli (rows of
    ``stats_conv``) under ``lis``, against the listener's training takes (the expressive ones of ``train_src``
    in ``fs_train``)."""
    train = [k for k in train_src if fs_train.utterances[k]["style"] in lis.styles]
    X_train, X = take_statistics(fs_train, train), np.asarray(stats_conv)
    out = {}
    for name in sets:
        rows = [i for i, m in enumerate(conv_meta) if m["method"] == name]
        if rows:
            out[name] = gap_counts(lis, X[rows], [conv_meta[i]["style"] for i in rows], X_train,
                                   [fs_train.utterances[k]["style"] for k in train])
    return out


def _answers_by_set(fs, answers: list, conv_meta: list[dict], sets) -> dict:
    """A listener's ``answers`` (one per converted take, in ``conv_meta``'s order) split by set: every
    variant, and the first variant of each line (with its line, the LR bootstrap's cluster)."""
    listener = {}
    for name, _ in sets:
        rows = [i for i, m in enumerate(conv_meta) if m["method"] == name]
        first = [i for i in rows if conv_meta[i]["first"]]
        if not rows:
            continue
        listener[name] = {"truth": [conv_meta[i]["style"] for i in rows],
                          "answers": [str(answers[i]) for i in rows],
                          "lines": [_line(fs.utterances[conv_meta[i]["input"]]) for i in rows],
                          "first_truth": [conv_meta[i]["style"] for i in first],
                          "first_answers": [str(answers[i]) for i in first],
                          "first_lines": [_line(fs.utterances[conv_meta[i]["input"]]) for i in first]}
    return listener


def _variant_sets(fs, fs_conv, conv_meta: list[dict], sets) -> dict:
    """Per posterior-sampled set (method ``bayes``): the variant rows (:func:`~.variants_eval.variant_rows`)."""
    return {name: variant_rows(fs, fs_conv, conv_meta, variants=name) if fs_conv is not None else []
            for name, kw in sets if kw["method"] == "bayes"}


def _line(u: dict) -> str:
    """The line a take belongs to (its actor and sentence): the cluster of the LR test's bootstrap."""
    return f"{u['actor']}/{u['sentence']}"


def _collect(res, utt, u, k, style, name, job, jname, conv_utts, conv_meta) -> None:
    """Add the variants of one conversion to the corpus of converted takes to be measured."""
    out = res.out
    for j, v in enumerate(res.manifest["variants"]):
        cid = f"{utt.id}__{style}__{jname}__{v['index']}"
        conv_utts.append(utterance_from_textgrid(
            id=cid, actor=u["actor"], style=style, sentence=u["sentence"], take=f"{jname}{v['index']}",
            audio=out / f"{v['name']}.wav", textgrid=out / f"{v['name']}.TextGrid", inventory=utt.inventory))
        conv_meta.append({"input": k, "style": style, "method": name, "index": v["index"],
                          "first": j == 0 and job == 0, "line": f"{utt.id}__{style}"})
        pv, mv = v["predicted"].get("voice"), v["measured"].get("voice")
        if pv is not None and mv is not None and "voice_input" in v["measured"]:
            conv_meta[-1]["voice"] = {"predicted": pv, "measured": mv, "input": v["measured"]["voice_input"]}


def _set_order(name: str) -> tuple:
    order = ["real", "oracle", "converted", "baseline", "converted_no_process", "oracle_world", "oracle_world_vq",
             "converted_world"]
    return (order.index(name) if name in order else len(order), name)


def _safe(s: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in str(s))


def summarise(runs: list[HeldoutRun], *, seed: int = 0,
              coverage_levels=(0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95)) -> dict:
    """Pool runs (e.g. folds) and compute every metric (a JSON-able dict).

    ``seed`` is the only random input: the resampling of the LR tests' bootstrap by line
    (:func:`~bayes_sfc.evaluation.listener.lr_test_bootstrap`); callers derive it from their root
    (:func:`evaluate`: the ``"bootstrap"`` subkey of its seed).
    """
    preds = [r.predictions for r in runs]
    spreads = [x for r in runs for x in r.info.get("real_spread", [])]
    contours = score(preds)
    calib = calibration_curves(preds, levels=coverage_levels)
    styles = sorted({s for r in runs for s in r.info["listener_styles"]})
    lis = listener_summary([r.listener for r in runs], styles, seed=seed)
    egemaps = {}
    for name in ("all", "prosody"):
        if runs and all(name in r.listener_egemaps for r in runs):
            egemaps[name] = {**listener_summary([r.listener_egemaps[name] for r in runs], styles, seed=seed),
                             "C_per_run": [r.listener_egemaps[name]["C"] for r in runs]}
    info = {k: [r.info.get(k) for r in runs] for k in dict.fromkeys(k for r in runs for k in r.info)}
    voice_rows = [row for r in runs for row in r.voice]
    gaps = {name: pool_gaps([r.listener_gap.get(name) for r in runs]) for name in GAP_SETS
            if any(name in r.listener_gap for r in runs)}
    return {"contours": contours, "calibration": calib, "listener": lis,
            **({"listener_gap": gaps} if gaps else {}),
            **({"listener_egemaps": egemaps} if egemaps else {}),
            **({"voice_following": voice_following(voice_rows)} if voice_rows else {}),
            "variants": summarise_variants([row for r in runs for row in r.variants.get("converted", [])], spreads),
            **({"variants_no_process": summarise_variants(
                [row for r in runs for row in r.variants["converted_no_process"]], spreads)}
               if all("converted_no_process" in r.variants for r in runs) and runs else {}),
            "runs": {k: v for k, v in info.items() if k != "real_spread"}}


def listener_summary(sets: list[dict], styles: list, *, seed: int) -> dict:
    """Scores of one listener pooled over runs: ``sets`` holds each run's answers by set (``real``, the
    conversion sets; :class:`HeldoutRun`'s ``listener``), with F1, confusions, the LR test of every
    synthetic set against the real takes (first variant of each line, bootstrap clustered by line) and
    the ratios to the real takes and to the oracle."""
    lis = {}
    names = ["real"] + sorted({n for r in sets for n in r if isinstance(r[n], dict)} - {"real"}, key=_set_order)
    for name in names:
        truth = [t for r in sets for t in r.get(name, {}).get("truth", [])]
        ans = [a for r in sets for a in r.get(name, {}).get("answers", [])]
        if truth:
            lis[name] = {"n": len(truth), **scores(truth, ans, styles)}
    for name in names[1:]:
        if name in lis and "real" in lis:
            ft = [t for r in sets for t in r[name]["first_truth"]]
            fa = [a for r in sets for a in r[name]["first_answers"]]
            first = scores(ft, fa, styles)
            lis[name]["lr_test_vs_real"] = {**likelihood_ratio_test(np.array(first["confusion"]),
                                                                    np.array(lis["real"]["confusion"])),
                                            "responses": "first variant of each line vs real takes",
                                            "n_synthetic": len(ft), "n_real": lis["real"]["n"]}
            lis[name]["macro_f1_ratio_to_real"] = (lis[name]["macro_f1"] / lis["real"]["macro_f1"]
                                                   if lis["real"]["macro_f1"] > 0 else float("nan"))
            if all("lines" in r.get("real", {}) for r in sets):
                fl = [x for r in sets for x in r[name]["first_lines"]]
                rl = [x for r in sets for x in r["real"]["lines"]]
                rt = [t for r in sets for t in r["real"]["truth"]]
                ra = [a for r in sets for a in r["real"]["answers"]]
                lis[name]["lr_test_vs_real"]["bootstrap_by_line"] = lr_test_bootstrap(
                    ft, fa, fl, rt, ra, rl, styles, seed=seed, n_boot=500)
    for name in names:
        if name in lis and name not in ("real", "oracle") and "oracle" in lis:
            lis[name]["accuracy_ratio_to_oracle"] = (lis[name]["accuracy"] / lis["oracle"]["accuracy"]
                                                     if lis["oracle"]["accuracy"] > 0 else float("nan"))
            lis[name]["macro_f1_ratio_to_oracle"] = (lis[name]["macro_f1"] / lis["oracle"]["macro_f1"]
                                                     if lis["oracle"]["macro_f1"] > 0 else float("nan"))
            if all("lines" in r.get(n, {}) for r in sets for n in (name, "oracle") if n in r):
                cols = [[x for r in sets for x in r.get(n, {}).get(f, [])]
                        for n in (name, "oracle") for f in ("truth", "answers", "lines")]
                lis[name]["accuracy_ratio_to_oracle_bootstrap"] = accuracy_ratio_bootstrap(*cols, seed=seed, n_boot=500)
    return lis


def voice_following(rows: list[dict]) -> dict:
    """Per set and voice-quality output: how the written audio's voice quality follows what was asked.

    ``rmse`` of measured − predicted (the output's unit), the correlation of the asked change
    (predicted − input) with the measured change (measured − input) over nuclei, and the mean of each."""
    out = {}
    for name in sorted({r["set"] for r in rows}):
        sel = [r for r in rows if r["set"] == name]
        P, M, X = (np.concatenate([np.asarray(r[k], float) for r in sel]) for k in ("predicted", "measured", "input"))
        res = {"n_variants": len(sel)}
        for d, o in enumerate(VOICE.outputs[:P.shape[1]]):        # rows of an older 3-output layout too
            ok = np.isfinite(P[:, d]) & np.isfinite(M[:, d]) & np.isfinite(X[:, d])
            asked, got = P[ok, d] - X[ok, d], M[ok, d] - X[ok, d]
            res[o] = {"n_nuclei": int(ok.sum()), "rmse": rmse(M[ok, d], P[ok, d]) if ok.any() else float("nan"),
                      "corr_asked_vs_measured_change": (float(np.corrcoef(asked, got)[0, 1])
                                                        if ok.sum() > 2 and np.std(asked) > 0 and np.std(got) > 0
                                                        else float("nan")),
                      "mean_asked_change": float(np.mean(asked)) if ok.any() else float("nan"),
                      "mean_measured_change": float(np.mean(got)) if ok.any() else float("nan")}
        out[name] = res
    return out


def calibration_curves(preds, *, levels) -> dict:
    """Per feature group: empirical coverage of central intervals at ``levels``, and a PIT histogram."""
    out = {}
    for g in preds[0].truth if preds else []:
        t = _cat([x for p in preds for x in p.truth[g]])
        m = _cat([x for p in preds for x in p.mask[g]])
        d = _cat([x for p in preds for x in p.bayes_draws[g]], axis=1)
        pit = pit_values(d, t, m)
        hist, _ = np.histogram(pit, bins=10, range=(0.0, 1.0))
        out[g] = {"levels": list(levels), "coverage": [interval_coverage(d, t, m, prob=q) for q in levels],
                  "pit_hist": hist.tolist(), "pit_bins": 10, "n_values": int(m.sum())}
    return out


def load_for_evaluation(model_path, corpus_spec: str, *, inventory: str = "auto", progress: bool = False):
    """(model, corpus, features) with the corpus measured as the model's training features were."""
    model = load_model(model_path) if not hasattr(model_path, "generators") else model_path
    corpus = open_corpus(corpus_spec, progress=progress, inventory=inventory)
    acs = model.meta.get("acoustic_settings") or {}
    fields = AcousticSettings.__dataclass_fields__
    settings = AcousticSettings(**{k: v for k, v in acs.items() if k in fields})
    # a voice-quality take model is scored (and its oracle built) on the corpus's own voice quality
    fs = extract_features(corpus, settings=settings, progress=progress, hash_files=False,
                          voice_quality=getattr(model, "take_voice", None) is not None)
    return model, corpus, fs


def evaluate(model, corpus_spec: str, *, out, samples: int = 5, seed: int = 0, num_draws: int = 300,
             max_inputs: int | None = None, inventory: str = "auto", force: bool = False,
             progress: bool = False, egemaps: bool = False, vocoders=("psola",)) -> dict:
    """Evaluate a fitted model on the held-out sentences of a corpus; write ``out/`` atomically.

    Writes ``metrics.json``, ``evaluation.md`` and figures (``calibration.png``,
    ``confusion.png``, ``variants.png``).  Returns the metrics.  ``egemaps`` and ``vocoders``
    are :func:`run_heldout`'s (the eGeMAPS listener; WORLD conversion sets); with a
    voice-quality take model the corpus is measured with voice quality too.

    Examples
    --------
    >>> metrics = evaluate("model", "synthetic", out="eval", samples=5)   # doctest: +SKIP
    >>> metrics["listener"]["converted"]["macro_f1"]                       # doctest: +SKIP
    """
    seed = check_seed(seed)     # 0 … 2**32-1: larger seeds overflow PRNGKey

    out = Path(out)
    if out.exists() and not force:
        raise OutputError(out, "output folder exists; pass --force to replace it")
    _conversion_sets(False, True, vocoders=vocoders)     # a bad back-end name fails here, before any work
    model, corpus, fs = load_for_evaluation(model, corpus_spec, inventory=inventory, progress=progress)
    run = run_heldout(model, fs, corpus, samples=samples, seed=seed, num_draws=num_draws, max_inputs=max_inputs,
                      progress=progress, egemaps=egemaps, vocoders=vocoders)
    # the bootstrap's own stream of the root (run_heldout splits the same root into its three)
    metrics = summarise([run], seed=numpy_seed(subkeys(seed, ("bootstrap",))["bootstrap"]))
    metrics["settings"] = {"corpus": corpus_spec, "samples": samples, "seed": seed, "num_draws": num_draws,
                           "max_inputs": max_inputs, "egemaps": bool(egemaps), "vocoders": list(vocoders)}
    try:
        with atomic_dir(out, force=force) as tmp:
            files = figures(metrics, tmp)
            atomic_write_json(tmp / "metrics.json", metrics)
            md = "\n".join([f"# Held-out evaluation of {corpus_spec}", ""] +
                           markdown_section(metrics, figures=files) + [""])
            atomic_write_text(tmp / "evaluation.md", md)
    except FileExistsError:
        raise OutputError(out, "output folder exists; pass --force to replace it") from None
    return metrics
