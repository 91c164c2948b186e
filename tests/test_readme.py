"""The ```python examples of the repository's Markdown files run and print what they say.

Convention (README.md, FIDELITY.md, any ``*.md`` at the repository root, and every page of the
documentation under ``docs/``): every ```python block
runs on its own, top to bottom, in a fresh namespace. An expression statement whose last line ends
in ``# -> VALUE`` is checked: the ``repr`` of its value must match ``VALUE`` as doctest would match
it (``...`` matches anything, runs of whitespace are equal); a further `` # note`` after the
value is not part of it. Round floats in the example itself
(``round(err, 3)  # -> 0.005``) so that what the reader sees is what is checked. Lines that need
hardware or a network belong in ```text blocks. A time-limited call whose printed value depends on
finishing must leave room for numba's first compile (a fresh checkout compiles the kernels inside
the first call; give such calls ``time_limit=60`` or more: they return at once when done).
"""

from __future__ import annotations

import ast
import doctest
import io
import re
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FENCE = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.S | re.M)
ARROW = "# ->"
CHECKER = doctest.OutputChecker()
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def _pages() -> list[Path]:
    """The root Markdown files and every Markdown page of the documentation."""
    return sorted(ROOT.glob("*.md")) + sorted((ROOT / "docs").rglob("*.md"))


def _blocks() -> list[tuple[str, str]]:
    """(id "FILE:LINE", source) of every ```python block of the Markdown pages."""
    found = []
    for md in _pages():
        text = md.read_text(encoding="utf-8")
        for match in FENCE.finditer(text):
            line = text.count("\n", 0, match.start(1)) + 1
            found.append((f"{md.relative_to(ROOT).as_posix()}:{line}", match.group(1)))
    return found


def _expectations(source: str) -> dict[int, str]:
    """Line number -> expected repr, from the ``# -> VALUE`` comments."""
    tokens = tokenize.generate_tokens(io.StringIO(source).readline)
    return {
        tok.start[0]: tok.string[len(ARROW):].split(" #", 1)[0].strip()
        for tok in tokens
        if tok.type == tokenize.COMMENT and tok.string.startswith(ARROW)
    }


def run_example(source: str, name: str = "<example>") -> int:
    """Run one example; return how many ``# ->`` values it checked; raise on a mismatch."""
    tree = ast.parse(source, name)
    expected = _expectations(source)
    namespace: dict[str, object] = {"__name__": "__readme__"}
    checked = 0
    for stmt, after in zip(tree.body, [*tree.body[1:], None], strict=True):
        shares_line = after is not None and after.lineno == stmt.end_lineno
        # on "a; b  # -> v" the value is b's
        want = None if shares_line else expected.pop(stmt.end_lineno or stmt.lineno, None)
        if want is None:
            exec(compile(ast.Module([stmt], []), name, "exec"), namespace)
            continue
        if not isinstance(stmt, ast.Expr):
            raise AssertionError(f"{name}, line {stmt.lineno}: '# ->' needs an expression")
        got = repr(eval(compile(ast.Expression(stmt.value), name, "eval"), namespace))
        if not CHECKER.check_output(want + "\n", got + "\n", FLAGS):
            raise AssertionError(
                f"{name}, line {stmt.lineno}: {ast.get_source_segment(source, stmt)!r}\n"
                f"  README says: {want}\n  it gives:    {got}"
            )
        checked += 1
    if expected:
        lines = ", ".join(str(n) for n in sorted(expected))
        raise AssertionError(f"{name}: '# ->' inside a statement, not at its end (lines {lines})")
    return checked


@pytest.mark.parametrize(("name", "source"), _blocks(), ids=[b[0] for b in _blocks()])
def test_markdown_example(name: str, source: str) -> None:
    plt = pytest.importorskip("matplotlib.pyplot", reason="needs matplotlib (the plot extra)")
    plt.switch_backend("Agg")  # examples may draw; never open a window
    try:
        run_example(source, name)
    finally:
        plt.close("all")


def test_the_docs_pages_are_collected() -> None:
    names = {name.split(":")[0] for name, _ in _blocks()}
    assert {"README.md", "docs/guides/coverage.md", "docs/getting-started.md"} <= names


def test_checker_catches_a_wrong_value() -> None:
    source = "x = 2\nx + 1  # -> 3\n[x] * 2  # -> [2, ...]  # note\nx = 5; x  # -> 5\n"
    assert run_example(source) == 3
    with pytest.raises(AssertionError, match="README says: 4"):
        run_example("x = 2\nx + 1  # -> 4\n")
    with pytest.raises(AssertionError, match="needs an expression"):
        run_example("x = 3  # -> 3\n")
    with pytest.raises(AssertionError, match="inside a statement"):
        run_example("f = max(1,  # -> 1\n  2)\n")
