"""Command line: ``python -m benchmarks SUITE [--json PATH] [suite options]``."""

from __future__ import annotations

import argparse
import importlib
import json
import pkgutil
import signal
import sys
from pathlib import Path

import benchmarks
from benchmarks.common import set_quiet

_NOT_SUITES = {"common"}


def suite_names() -> list[str]:
    """Names of the benchmark suites shipped in this package."""
    return sorted(
        m.name
        for m in pkgutil.iter_modules(benchmarks.__path__)
        if not m.name.startswith("_") and m.name not in _NOT_SUITES
    )


def _terminated(signum: int, frame: object) -> None:
    # a SIGTERM (``timeout``, a CI job stopped) unwinds as an exception, so the suites' cleanup
    # runs and no child process outlives the run
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    signal.signal(signal.SIGTERM, _terminated)
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    sub = parser.add_subparsers(dest="suite", required=True, metavar="SUITE")
    for name in suite_names():
        module = importlib.import_module(f"benchmarks.{name}")
        suite_parser = sub.add_parser(name, help=(module.__doc__ or "").strip().splitlines()[0])
        suite_parser.add_argument("--json", type=Path, help="write the full report to this file")
        suite_parser.add_argument("--quiet", action="store_true",
                                  help="no progress lines on stderr (tables still print)")
        module.add_arguments(suite_parser)
        suite_parser.set_defaults(module=module)
    args = parser.parse_args(argv)
    set_quiet(args.quiet)
    report = args.module.run(args)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1))
        print(f"report written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
