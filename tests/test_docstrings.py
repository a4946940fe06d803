"""The examples in docstrings run as tests."""

import doctest
import importlib

import pytest

MODULES = ["fearfield_skrl.envs.schedule", "fearfield_skrl.shield.prediction", "fearfield_skrl.validation"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    result = doctest.testmod(importlib.import_module(name))
    assert result.attempted > 0 and result.failed == 0
