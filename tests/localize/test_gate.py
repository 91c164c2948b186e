import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from localize import InvalidInputError, MedianGate


@settings(max_examples=50)
@given(
    st.integers(0, 2**31),
    st.integers(3, 9),
    st.integers(5, 30),
    st.floats(0.5, 5.0),
    st.floats(0, 2 * np.pi),
)
def test_gate_rejects_spike_keeps_normal_fixes(seed, window, spike_at, size, direction):
    rng = np.random.default_rng(seed)
    gate = MedianGate(window=window, threshold=0.3)
    t = np.arange(40) * 0.1
    # Robot driving at 0.05 m/s with the thesis-sized UWB noise (a few cm).
    fixes = np.c_[1 + 0.05 * t, 1 + 0.0 * t] + rng.normal(0, 0.04, (40, 2))
    fixes[spike_at] += size * np.array([np.cos(direction), np.sin(direction)])
    accepted = [gate(f) for f in fixes]
    assert not accepted[spike_at]
    assert all(a for i, a in enumerate(accepted) if i != spike_at)


def test_gate_follows_after_a_jump():
    # A real move (e.g. after a kidnap) is followed once the median has moved.
    gate = MedianGate(window=3, threshold=0.1)
    out = [gate((x, 0.0)) for x in [0, 0, 0, 1, 1, 1]]
    assert out == [True, True, True, False, True, True]


def test_gate_errors():
    with pytest.raises(InvalidInputError, match="window must be an integer >= 1"):
        MedianGate(window=0)
    with pytest.raises(InvalidInputError, match="threshold must be a positive"):
        MedianGate(threshold=-1.0)
    with pytest.raises(InvalidInputError, match=r"min_fill must be an integer in \[1, window\]"):
        MedianGate(window=3, min_fill=4)
    with pytest.raises(InvalidInputError, match="fix must be finite"):
        MedianGate()((np.nan, 0.0))
