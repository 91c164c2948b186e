"""Every docstring example of every package runs and prints what it shows.

The packages are found, not listed: every top-level folder of the repository with an
``__init__.py`` (tests excluded), so a new package's doctests are collected the day it lands.
"""

from __future__ import annotations

import doctest
import importlib
import pkgutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = sorted(
    p.name for p in ROOT.iterdir() if (p / "__init__.py").is_file() and p.name != "tests"
)
# modules that are programs or need an optional dependency that may be missing
OPTIONAL = {"pypozyx", "matplotlib", "fastapi", "uvicorn", "httpx", "playwright", "mcap"}


def _modules() -> list[str]:
    names = []
    for package in PACKAGES:
        names.append(package)
        path = [str(ROOT / package)]
        names += sorted(m.name for m in pkgutil.walk_packages(path, f"{package}."))
    return names


@pytest.mark.parametrize("name", _modules())
def test_docstring_examples(name: str) -> None:
    try:
        module = importlib.import_module(name)
    except ModuleNotFoundError as error:
        if error.name in OPTIONAL:
            pytest.skip(f"{name} needs the optional {error.name}")
        raise
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples of {name} failed"
