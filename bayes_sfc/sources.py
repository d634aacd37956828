"""Open a corpus from the CLI's ``CORPUS`` argument (any source, the generated one included).

It sits above :mod:`bayes_sfc.corpus` and :mod:`bayes_sfc.synthetic` (it may
generate the embedded corpus), so that the corpus readers never import the
generator.

========================  ==================================================
spec                      corpus
========================  ==================================================
``emodb:DIR``             EmoDB layout (:mod:`bayes_sfc.corpus.emodb`)
``mfa-svg:DIR``           wavs + MFA alignment plots (:mod:`bayes_sfc.corpus.mfa_svg`)
``synthetic[:SEED]``      the embedded corpus, generated (and cached) on demand
``synthetic-vq[:SEED]``   the same with voice-quality prototypes (a spectral tilt per style)
``DIR`` or manifest       a plain directory corpus (:mod:`bayes_sfc.corpus.directory`)
========================  ==================================================
"""

from __future__ import annotations

from pathlib import Path

from .corpus.directory import read_directory_corpus
from .corpus.emodb import read_emodb
from .corpus.inventory import get_inventory
from .corpus.mfa_svg import svg_corpus
from .corpus.model import Corpus
from .errors import InputError
from .seeds import SEED_MAX
from .synthetic import ensure_corpus

__all__ = ["open_corpus"]


def open_corpus(spec: str, *, progress: bool = False, inventory: str = "auto") -> Corpus:
    """The corpus named by ``spec`` (see module docstring).

    ``inventory`` (``auto`` or a shipped inventory) is checked for every kind of
    corpus: EmoDB labels are always ``de-sampa`` and the embedded corpus's
    ``fr-ipa``, so any other name is an error there, not silently ignored.
    """
    if inventory != "auto":
        get_inventory(inventory)            # unknown name: InventoryError listing the known ones
    kind, _, rest = spec.partition(":")
    fixed = ({"emodb": "de-sampa", "synthetic": "fr-ipa", "synthetic-vq": "fr-ipa"}.get(kind)
             if (rest or kind in ("synthetic", "synthetic-vq")) else None)
    if kind == "mfa-svg" and rest and inventory != "auto":
        raise InputError(rest, f"--inventory {inventory} does not apply: the inventory of an mfa-svg corpus "
                               "is fixed per take (leave --inventory out)")
    if fixed is not None and inventory not in ("auto", fixed):
        raise InputError(rest or None, f"--inventory {inventory} does not apply: {kind} corpora are labelled "
                                       f"in {fixed} (leave --inventory out or pass {fixed})")
    if kind == "emodb" and rest:
        return read_emodb(rest, progress=progress)
    if kind == "mfa-svg" and rest:
        return svg_corpus(rest)
    if kind in ("synthetic", "synthetic-vq"):
        try:
            seed = int(rest) if rest else 0
        except ValueError:
            raise InputError(spec, f"synthetic corpus seed must be an integer, got {rest!r}") from None

        if not 0 <= seed <= SEED_MAX:
            raise InputError(spec, f"synthetic corpus seed must be an integer from 0 to {SEED_MAX}, got {seed}")

        return read_directory_corpus(ensure_corpus(seed=seed, progress=progress, voice_quality=kind == "synthetic-vq"),
                                     progress=progress)

    if not Path(spec).exists():
        raise InputError(spec, "corpus not found (expected a folder with a manifest, emodb:DIR, "
                               "mfa-svg:DIR, synthetic[:SEED] or synthetic-vq[:SEED])")
    return read_directory_corpus(spec, inventory=inventory, progress=progress)
