"""The one place where a ``seed`` argument becomes a random generator (DESIGN: normalised once at
the API boundary)."""

from __future__ import annotations

import numbers

import numpy as np

from covplan.errors import InvalidSeedError
from covplan.types import Seed


def generator(seed: Seed) -> np.random.Generator:
    """The generator for ``seed``: a Generator passes through, an int seeds a new one.

    Examples
    --------
    >>> bool(generator(3).integers(100) == generator(3).integers(100))
    True
    >>> generator("abc")
    Traceback (most recent call last):
    ...
    covplan.errors.InvalidSeedError: seed must be an int >= 0, a numpy Generator or None, got 'abc'
    """
    if isinstance(seed, np.random.Generator) or seed is None:
        return np.random.default_rng(seed)
    if isinstance(seed, numbers.Integral) and not isinstance(seed, bool) and seed >= 0:
        return np.random.default_rng(int(seed))
    raise InvalidSeedError(f"seed must be an int >= 0, a numpy Generator or None, got {seed!r}")
