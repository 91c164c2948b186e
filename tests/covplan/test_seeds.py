"""Seeds are normalised once, and a bad one is a clear covplan error at every front door."""

from __future__ import annotations

import numpy as np
import pytest

import covplan
from covplan.generators import random_problem
from covplan.seeds import generator

PROBLEM = covplan.load_instance("thesis-5x5")
NOTHING = np.zeros(PROBLEM.grid.shape, dtype=bool)
CALLS = {
    "solve": lambda seed: covplan.solve(PROBLEM, method="genetic", time_limit=0.2, seed=seed),
    "replan": lambda seed: covplan.replan(PROBLEM, NOTHING, PROBLEM.start, seed=seed),
    "simulate": lambda seed: covplan.simulate(PROBLEM, [PROBLEM.start], [], seed=seed),
    "random_problem": lambda seed: random_problem(4, 4, 0.1, seed=seed),
}


@pytest.mark.parametrize("seed", ["abc", -1, 1.5, True, [1, 2]])
@pytest.mark.parametrize("call", CALLS)
def test_bad_seed_is_refused_with_the_rule(call: str, seed: object) -> None:
    with pytest.raises(covplan.InvalidSeedError, match="seed must be an int >= 0, a numpy "
                       f"Generator or None, got {seed!r}".replace("[", r"\[").replace("]", r"\]")):
        CALLS[call](seed)


def test_generator_passes_a_generator_through_and_seeds_ints() -> None:
    rng = np.random.default_rng(0)
    assert generator(rng) is rng
    assert generator(np.int64(5)).random() == np.random.default_rng(5).random()
    assert isinstance(generator(None), np.random.Generator)
