"""The thesis benchmark's GA warm-up compiles every kernel the timed runs call."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
# a fresh interpreter, so that no earlier test has compiled the kernels already
PROBE = """
import json, covplan
from benchmarks.thesis import warm_up
from covplan.solvers import genetic_ops as ops
problem = covplan.load_instance("thesis-5x5")
# a run that meets the bound in its initial population stops like one with no generations
covplan.solve(problem, method="genetic", seed=0, iterations=0)
before = bool(ops.generation.signatures)
warm_up(problem, {})
print(json.dumps([before, bool(ops.generation.signatures)]))
"""


def test_warm_up_compiles_the_generation_kernel_even_where_a_run_stops_at_once() -> None:
    out = subprocess.run([sys.executable, "-c", PROBE], cwd=ROOT, capture_output=True, text=True,
                         check=True, timeout=300)
    compiled_by_a_run_that_stops, compiled_by_warm_up = json.loads(out.stdout)
    assert not compiled_by_a_run_that_stops  # why a plain run is no warm-up
    assert compiled_by_warm_up
