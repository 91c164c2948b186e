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
# Modules outside ``__all__`` that the guides send users to, each on a page of its own.
MODULES = {"trajopt": ["trajopt.plotting"], "hwio": ["hwio.sim", "hwio.udp"],
           "hwio.fakes": ["hwio.fakes.avr"]}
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
             "Submodules": "automodule"}


def _attr_doc(package: str, name: str) -> str:
    """The docstring of a constant (``#:`` or a string after it) in the module that defines it.

    autodoc would document an imported ``int`` with the docstring of ``int``.
    """
    import importlib
    import pkgutil

    from sphinx.pycode import ModuleAnalyzer

    module = importlib.import_module(package)
    names = [package] + [m.name for m in pkgutil.walk_packages(getattr(module, "__path__", []),
                                                                f"{package}.")]
    for modname in names:
        try:
            docs = ModuleAnalyzer.for_module(modname).find_attr_docs()
        except Exception:  # a module without source: nothing to find there
            continue
        if ("", name) in docs:
            return "\n".join(f"   {line}" for line in docs["", name]).rstrip()
    raise ValueError(f"docs: {package}.{name} is public but has no docstring (a string after it)")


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
    written = set()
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
            head = f":orphan:\n\n{full}\n{'=' * len(full)}\n\n.. currentmodule:: {package}\n\n"
            if kind == "Constants":
                simple = isinstance(value, (int, float, str))
                body = (f".. py:data:: {name}\n" + (f"   :value: {value!r}\n" if simple else "")
                        + f"\n{_attr_doc(package, name)}\n")
            else:
                options = ":members:\n   :show-inheritance:\n" if kind != "Functions" else ""
                target = full if kind == "Submodules" else name
                body = f".. {DIRECTIVE[kind]}:: {target}\n   {options}"
            written.add(f"{full}.rst")
            _write(out / "generated" / f"{full}.rst", head + body)
        for full in MODULES.get(package, []):
            groups["Submodules"].append(full.removeprefix(f"{package}."))
            written.add(f"{full}.rst")
            _write(out / "generated" / f"{full}.rst", f":orphan:\n\n{full}\n{'=' * len(full)}\n\n"
                   f".. automodule:: {full}\n   :members:\n   :show-inheritance:\n")
        title = f"``{package}``: {summary}"
        lines = [title, "=" * len(title), "", f".. automodule:: {package}", "   :no-members:", "",
                 f".. currentmodule:: {package}", ""]
        for kind, names in groups.items():
            if names:
                lines += [kind, "-" * len(kind), "", ".. autosummary::", "",
                          *[f"   {n}" for n in names], ""]
        _write(out / f"{package}.rst", "\n".join(lines))
    for stale in (out / "generated").glob("*.rst"):  # a name no longer public loses its page
        if stale.name not in written:
            stale.unlink()


write_api_pages()
