"""The mission benchmark's seeded rooms are valid scenarios of the kind the issue describes."""

from __future__ import annotations

import pytest

from benchmarks import __main__ as cli
from benchmarks.mission import SIZES, seeded_room
from radscan import load_scenario


@pytest.mark.parametrize("size", list(SIZES))
def test_seeded_rooms(size: str) -> None:
    for seed in range(6):
        data = seeded_room(size, seed, speed=0.1)
        s = load_scenario(data)  # checked as any scenario: start, goal free, all reachable
        assert s.room.grid.dx == 0.5 and not s.room.grid.free.all()
        assert s.room.problem.n_cells == s.room.grid.n_free
        assert bool(s.sources) == (seed % 2 == 0)
        for src in s.sources:
            assert 0.15 <= src.strength <= 0.45
            cell = (round(src.y / 0.5) - 1, round(src.x / 0.5) - 1)
            assert not s.room.grid.contains(cell) or s.room.grid.is_free(cell)
    assert seeded_room(size, 3, 0.1) == seeded_room(size, 3, 0.1)


def test_mission_suite_is_listed() -> None:
    assert "mission" in cli.suite_names()
