"""The Examples sections of the issue-12 modules (and of later small modules) run as written (doctest)."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = ["bayes_sfc.export", "bayes_sfc.export.arkit", "bayes_sfc.export.head", "bayes_sfc.export.gltf",
           "bayes_sfc.export.validate", "bayes_sfc.audition.page", "bayes_sfc.audition.browser",
           "bayes_sfc.synthesis.batch", "bayes_sfc.synthesis.control", "bayes_sfc.cli.main", "bayes_sfc.records", "bayes_sfc.inference.nuts",
           "bayes_sfc.synthesis.limiter", "bayes_sfc.models.take_gram", "bayes_sfc.features.acoustic"]


@pytest.mark.parametrize("name", MODULES)
def test_examples(name):
    mod = importlib.import_module(name)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert res.failed == 0, f"{res.failed} failing example(s) in {name}"
