"""Sphinx configuration of radscan's documentation (``make docs``).

The API pages are made here from each package's ``__all__`` before autosummary runs, so a name
added to ``__all__`` gets its page on the next build and a name removed loses it.
"""

from __future__ import annotations

import inspect
import os
import sys
from pathlib import Path

# The docs only read docstrings: numba's compiler (covplan compiles its kernels on a fresh
# install's first import, about a minute) is not needed for that.
os.environ.setdefault("NUMBA_DISABLE_JIT", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import radscan  # noqa: E402

project = "radscan"
author = "the radscan authors"
copyright = "2026, the radscan authors"
release = radscan.__version__
version = release

extensions = [
    "myst_parser",
    "numpydoc",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]
templates_path: list[str] = []

html_theme = "furo"
html_title = f"radscan {release}"
html_static_path: list[str] = []

myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3  # [text](page.md#a-heading) links to headings of levels 1-3

autosummary_generate = False  # write_api_pages() below writes the pages
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_typehints = "none"  # the numpydoc Parameters sections give the types
autodoc_member_order = "bysource"
numpydoc_show_class_members = False  # members are documented once, by autodoc on the class page
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# The packages of the API reference, each with its public subpackages that keep an ``__all__``.
API = {
    "covplan": "coverage planning: grids, problems, bounds, solvers, re-planning",
    "trajopt": "from a route to a trajectory the robot can drive",
    "trajopt.control": "tracking controllers, pose sources and the closed loop",
    "localize": "odometry, UWB gate, EKF, multilateration, laser ground truth",
    "hwio": "drivers for the robot's devices and the simulated robot",
    "hwio.fakes": "fake devices that speak the real protocols, for tests without hardware",
    "radmap": "from Geiger counts to sources, a dose map and a clearance verdict",
    "radscan": "the application: scenarios, the mission, reports, the survey database",
    "radscan.web": "the operator web app",
    "benchmarks": "the benchmark suites behind ``python -m benchmarks SUITE``",
}
KINDS = ("Classes", "Exceptions", "Functions", "Submodules", "Constants")


def _kind(value: object) -> str:
    if inspect.isclass(value):
        return "Exceptions" if issubclass(value, BaseException) else "Classes"
    if inspect.ismodule(value):
        return "Submodules"
    if callable(value):
        return "Functions"
    return "Constants"


def _public_names(module: object) -> list[str]:
    """``__all__``, or for a package without one (benchmarks) its suite modules."""
    names = getattr(module, "__all__", None)
    if names is not None:
        return [n for n in names if not n.startswith("_")]
    folder = Path(inspect.getfile(module)).parent  # type: ignore[arg-type]
    return sorted(p.stem for p in folder.glob("*.py") if not p.stem.startswith("_"))


DIRECTIVE = {"Classes": "autoclass", "Exceptions": "autoexception", "Functions": "autofunction",
             "Submodules": "automodule", "Constants": "autodata"}


def _write(path: Path, text: str) -> None:
    """Write only what changed, so that Sphinx reads again only those pages."""
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


def write_api_pages() -> None:
    """docs/api/<package>.rst, a table per kind of public name, and a page for each name.

    The name's pages are orphans (in no toctree) that the tables link to: in the toctree, their
    hundreds of entries would be copied into the navigation of every page, the most of the
    build's time.
    """
    import importlib

    out = Path(__file__).parent / "api"
    (out / "generated").mkdir(exist_ok=True)
    for package, summary in API.items():
        module = importlib.import_module(package)
        groups: dict[str, list[str]] = {kind: [] for kind in KINDS}
        for name in _public_names(module):
            value = getattr(module, name, None)
            if value is None:
                value = importlib.import_module(f"{package}.{name}")
            kind = _kind(value)
            groups[kind].append(name)
            full = f"{package}.{name}"
            options = "   :members:\n   :show-inheritance:\n" if kind != "Functions" else ""
            if kind == "Constants":
                options = "   :no-value:\n" if not isinstance(value, (int, float, str)) else ""
            _write(out / "generated" / f"{full}.rst",
                   f":orphan:\n\n{full}\n{'=' * len(full)}\n\n.. currentmodule:: {package}\n\n"
                   f".. {DIRECTIVE[kind]}:: {full if kind == 'Submodules' else name}\n{options}")
        title = f"``{package}``: {summary}"
        lines = [title, "=" * len(title), "", f".. automodule:: {package}", "   :no-members:", "",
                 f".. currentmodule:: {package}", ""]
        for kind, names in groups.items():
            if names:
                lines += [kind, "-" * len(kind), "", ".. autosummary::", "",
                          *[f"   {n}" for n in names], ""]
        _write(out / f"{package}.rst", "\n".join(lines))


write_api_pages()
