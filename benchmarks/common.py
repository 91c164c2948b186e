"""Helpers shared by the benchmark suites: repeated timing, plain-text tables, progress on
stderr, and the one-line notes for optional packages that are not installed."""

from __future__ import annotations

import importlib.util
import statistics
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, TypeVar

T = TypeVar("T")

_state = {"quiet": False, "open_line": False}


def set_quiet(quiet: bool) -> None:
    """Silence :func:`progress` (the CLI's ``--quiet``); tables on stdout still print."""
    _state["quiet"] = quiet


def progress(suite: str, message: str, transient: bool = False) -> None:
    """One line ``[suite] message`` on stderr, nothing with ``--quiet``.

    A ``transient`` line (a step inside a loop) is overwritten by the next line on a terminal and
    left out when stderr is a file or a pipe, so logs keep only the lasting lines.
    """
    if _state["quiet"] or (transient and not sys.stderr.isatty()):
        return
    clear = "\r\x1b[K" if _state["open_line"] else ""
    end = "" if transient else "\n"
    print(f"{clear}[{suite}] {message}", file=sys.stderr, end=end, flush=True)
    _state["open_line"] = transient


def tracked(suite: str, label: str, items: Iterable[T], total: int | None = None) -> Iterator[T]:
    """Yield ``items``, showing ``[suite] label k/total`` as a transient line before each.

    >>> list(tracked("demo", "seed", range(3)))
    [0, 1, 2]
    """
    total = total if total is not None else len(items) if isinstance(items, Sequence) else None
    for k, item in enumerate(items, start=1):
        progress(suite, f"{label} {k}/{total}" if total is not None else f"{label} {k}",
                 transient=True)
        yield item


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the file-only Agg backend, or None after printing the one line
    that says the figures are skipped because matplotlib is not installed."""
    note = missing("matplotlib")
    if note is not None:
        print(f"plots skipped: {note}")
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def missing(module: str) -> str | None:
    """None when ``module`` can be imported, else the line a suite prints in its place.

    >>> missing("math") is None, missing("no_such_module_here")
    (True, "no_such_module_here not installed (pip install 'radscan[bench]')")
    """
    if importlib.util.find_spec(module.split(".")[0]) is not None:
        return None
    extra = "plot" if module.startswith("matplotlib") else "bench"
    return f"{module} not installed (pip install 'radscan[{extra}]')"


def timed(fn: Callable[[], Any], repeats: int = 5, warmup: int = 1) -> tuple[Any, dict[str, float]]:
    """Run ``fn`` ``warmup`` times untimed, then ``repeats`` times; return the last result and the
    median, min and max wall time in seconds."""
    for _ in range(warmup):
        fn()
    times = []
    result = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return result, {"median": statistics.median(times), "min": min(times), "max": max(times)}


def table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """Format rows as a fixed-width text table."""
    cells = [[str(h) for h in headers]] + [[_fmt(v) for v in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return "-" if value is None else str(value)
