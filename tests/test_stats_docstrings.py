"""The Examples in the docstrings of granograph.stats run as written."""
import doctest
import importlib

import pytest

MODULES = ["bins", "blocks", "resample", "pairs", "group", "scaling"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(f"granograph.stats.{name}")
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0, f"granograph.stats.{name} lost its examples"
    assert result.failed == 0
