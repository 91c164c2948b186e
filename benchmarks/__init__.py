"""Benchmark suites for radscan; run them with ``python -m benchmarks SUITE``.

Each suite is a module ``benchmarks.<suite>`` that defines ``add_arguments(parser)`` and
``run(args) -> dict``; the returned dict is the JSON report. Suites print their own tables.
"""
