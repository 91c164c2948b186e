"""The examples in covplan's docstrings run and print what they say."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import covplan

MODULES = sorted(m.name for m in pkgutil.walk_packages(covplan.__path__, "covplan."))


@pytest.mark.parametrize("name", ["covplan", *MODULES])
def test_docstring_examples(name: str) -> None:
    module = importlib.import_module(name)
    failures, _ = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert failures == 0
