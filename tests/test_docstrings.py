"""The Examples sections of the public API's docstrings run and print what they say."""
import doctest

import pytest

import suspsweep
from suspsweep import adapt, config, kernel, linear, simulate, sweep

MODULES = [linear, config, simulate, sweep, adapt, kernel, suspsweep]


@pytest.mark.parametrize("module", MODULES, ids=lambda m: m.__name__)
def test_docstring_examples(module):
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS)
    assert result.failed == 0
