"""The control suite's pose sources: the gated EKF row has the median gate of Figure 4.1."""

from __future__ import annotations

from benchmarks import control
from localize import MedianGate


def test_gated_rows_put_the_median_gate_before_the_ekf():
    gated = [c for c in control.CASES if c.pose_source == "ekf+gate"]
    assert gated and all(isinstance(c.source().gate, MedianGate) for c in gated)
    assert all(c.source().gate is None for c in control.CASES if c.pose_source == "ekf")
