"""The examples in the docstrings of the hwio drivers run and give what they show."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "hwio.framing",
    "hwio.motorboard",
    "hwio.serialport",
    "hwio.scip",
    "hwio.urg",
    "hwio.udp",
    "hwio.pozyx",
    "hwio.hardware",
    "hwio.fakes.motorboard",
    "hwio.fakes.urg",
    "hwio.fakes.pozyx",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    if name.endswith("pozyx"):
        pytest.importorskip("pypozyx")
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
