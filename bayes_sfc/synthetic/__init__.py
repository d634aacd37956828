"""The embedded "exercises in style" corpus (SPEC §4), generated deterministically.

>>> from bayes_sfc.synthetic import generate_corpus, load_prototypes   # doctest: +SKIP
>>> path = generate_corpus("corpus", seed=0)                           # doctest: +SKIP
>>> load_prototypes(path)["styles"]["doubtful"]["melody"]              # doctest: +SKIP
{'final': 4.0, 'offset': 1.0, 'slope': 0.5}

See :mod:`bayes_sfc.synthetic.generate` for how takes are made and for the
schema of ``prototypes.json``, :mod:`bayes_sfc.synthetic.prototypes` for the
actors, styles and noise, and :mod:`bayes_sfc.synthetic.sentences` for the text.
"""

from .cache import default_corpus_dir, ensure_corpus
from .generate import PROTOTYPES_SCHEMA, PROTOTYPES_SCHEMA_VERSION, generate_corpus, load_prototypes
from .prototypes import ACTORS, MOTION_CHANNELS, NEUTRAL, NOISE, STYLE_NAMES, STYLES
from .sentences import EXTRAPOLATION_SENTENCES, SENTENCES

__all__ = [
    "generate_corpus", "load_prototypes", "default_corpus_dir", "ensure_corpus",
    "PROTOTYPES_SCHEMA", "PROTOTYPES_SCHEMA_VERSION", "ACTORS", "STYLES", "STYLE_NAMES", "NEUTRAL",
    "NOISE", "MOTION_CHANNELS", "SENTENCES", "EXTRAPOLATION_SENTENCES",
]
