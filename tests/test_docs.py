"""The documentation site builds without a warning, documents every public name, links right.

The site is built once per session as ``make docs`` builds it (``sphinx-build -E -W``: a warning
is an error), into a temporary folder. Then every ``href`` and ``src`` of every built page that
points inside the site must name a file that exists, and a ``#fragment`` an ``id`` on that page;
README.md's relative links (the README is not part of the site) must name files of the
repository. The python blocks of the pages run in ``tests/test_readme.py``.
"""

from __future__ import annotations

import importlib
import os
import re
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs"))
PACKAGES = ("covplan", "trajopt", "trajopt.control", "localize", "hwio", "hwio.fakes", "radmap",
            "radscan", "radscan.web")

pytestmark = pytest.mark.slow


@pytest.fixture(scope="session")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("sphinx", reason="needs Sphinx (the docs extra)")
    out = tmp_path_factory.mktemp("docs")
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    run = subprocess.run(
        [sys.executable, "-m", "sphinx", "-E", "-W", "--keep-going", "-j", "auto", "-q",
         "-b", "html", str(ROOT / "docs"), str(out)],
        capture_output=True, text=True, env=env, cwd=ROOT,
    )
    assert run.returncode == 0, f"sphinx-build failed:\n{run.stderr[-6000:]}"
    return out


class _Links(HTMLParser):
    """The ids of a page and the targets of its links."""

    def __init__(self) -> None:
        super().__init__()
        self.ids: set[str] = set()
        self.targets: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        for name, value in attrs:
            if value is None:
                continue
            if name == "id":
                self.ids.add(value)
            elif name in ("href", "src") and not value.startswith(("data:", "mailto:")):
                self.targets.append(value)


def _parse(path: Path) -> _Links:
    links = _Links()
    links.feed(path.read_text(encoding="utf-8"))
    return links


def _broken(site: Path) -> list[str]:
    """Every link of the site's pages to a file that is not there or to an id that is not."""
    pages = {p: _parse(p) for p in site.rglob("*.html")}
    broken = []
    for page, links in pages.items():
        for target in links.targets:
            url = urlsplit(target)
            if url.scheme or url.netloc:  # another site: not checked (no network in the tests)
                continue
            path = (page.parent / unquote(url.path)).resolve() if url.path else page
            if not path.exists():
                broken.append(f"{page.relative_to(site)}: {target} (no such file)")
            elif url.fragment and path.suffix == ".html":
                ids = pages[path].ids if path in pages else _parse(path).ids
                if unquote(url.fragment) not in ids:
                    broken.append(f"{page.relative_to(site)}: {target} (no such anchor)")
    return broken


def test_every_internal_link_resolves(site: Path) -> None:
    assert len(list(site.rglob("*.html"))) > 50
    broken = _broken(site)
    assert not broken, "\n".join(broken[:40])


def test_the_link_check_finds_broken_links(tmp_path: Path) -> None:
    (tmp_path / "sub").mkdir()
    (tmp_path / "a.html").write_text(
        '<p id="x"><a href="a.html#x">ok</a><a href="sub/b.html#y">ok</a><a href="#x">ok</a>'
        '<a href="c.html">no file</a><a href="sub/b.html#z">no anchor</a>'
        '<img src="https://example.org/i.png"></p>', encoding="utf-8")
    (tmp_path / "sub" / "b.html").write_text('<h1 id="y"><a href="../a.html#x">up</a></h1>',
                                              encoding="utf-8")
    assert sorted(_broken(tmp_path)) == ["a.html: c.html (no such file)",
                                         "a.html: sub/b.html#z (no such anchor)"]


def _public(package: str) -> list[str]:
    """``__all__``, or for the benchmarks (no ``__all__``) their suite modules."""
    names = getattr(importlib.import_module(package), "__all__", None)
    if names is None:
        names = [p.stem for p in (ROOT / package.replace(".", "/")).glob("*.py")]
    return [n for n in names if not n.startswith("_")]


@pytest.mark.parametrize("package", [*PACKAGES, "benchmarks"])
def test_every_public_name_has_its_api_page(site: Path, package: str) -> None:
    table = set(_parse(site / "api" / f"{package}.html").targets)
    missing = []
    for name in _public(package):
        full = f"{package}.{name}"
        page = site / "api" / "generated" / f"{full}.html"
        if not page.exists() or not {full, f"module-{full}"} & _parse(page).ids:
            missing.append(f"{name} (no page)")
        elif not any(t.startswith(f"generated/{full}.html") for t in table):
            missing.append(f"{name} (not in the package's table)")
    assert _public(package) and not missing, f"{package}: {missing}"


def test_readme_links_name_files_of_the_repository() -> None:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    targets = re.findall(r"\]\(([^)\s]+)\)", text)
    local = [t for t in targets if not urlsplit(t).scheme and not t.startswith("#")]
    assert local, "README.md links to no page of the repository"
    missing = [t for t in local if not (ROOT / unquote(urlsplit(t).path)).exists()]
    assert not missing, f"README.md links to missing files: {missing}"
