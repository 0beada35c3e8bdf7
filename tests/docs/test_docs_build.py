"""The reference docs build, with every warning an error, and leave no module out.

``sphinx-build -W --keep-going -b html docs <out>`` runs in a subprocess into a temporary
folder (about 15 s on two cores), as a reader would run it: offline, from the docstrings of
the installed package. A docstring that docutils cannot parse, an ambiguous cross-reference
or a page missing from the table of contents fails the build, and the failure message is
Sphinx's own list of warnings (``file:line: WARNING: ...``).
"""

from __future__ import annotations

import importlib
import pkgutil
import re
import subprocess
import sys
from pathlib import Path

import pytest

import kb_expect

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"

pytest.importorskip("sphinx", reason="the docs need the dev extra (sphinx, myst-parser)")
pytest.importorskip("myst_parser", reason="the docs need the dev extra (sphinx, myst-parser)")


def documented_modules() -> set[str]:
    """The modules the API pages document with ``.. automodule::``."""
    found: set[str] = set()
    for page in (DOCS / "api").rglob("*.rst"):
        found.update(re.findall(r"^\.\. automodule:: (\S+)$", page.read_text(), flags=re.M))
    return found


def package_modules(package: str) -> set[str]:
    """Every module of ``package`` and its sub-packages, the package included; the data
    packages (``*_files``), ``__main__`` and ``_version`` left out."""
    root = importlib.import_module(package)
    names = {package}
    for info in pkgutil.walk_packages(root.__path__, prefix=f"{package}."):
        last = info.name.rsplit(".", 1)[-1]
        if last in ("__main__", "_version") or last.endswith("_files"):
            continue
        names.add(info.name)
    return names


def test_the_docs_build_without_warnings(tmp_path: Path) -> None:
    out = tmp_path / "html"
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
         "-d", str(tmp_path / "doctrees"), str(DOCS), str(out)],
        capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert proc.returncode == 0, f"sphinx-build failed:\n{proc.stderr}"
    assert proc.stderr == ""
    # the pages are there, with what they are for
    tutorial = (out / "tutorial.html").read_text(encoding="utf-8")
    # literalinclude'd and highlighted (Pygments 2.19 wraps the space in a span of its own)
    assert re.search(r'class</span>(?: |<span class="w"> </span>)<span class="nc">'
                     r'ValuablesSource', tutorial)
    assert "valuables:stays_put(tv_1)" in tutorial
    tree = (out / "api" / "tree.html").read_text(encoding="utf-8")
    assert 'id="kb_expect.tree.pool.ExpectationPool"' in tree  # autodoc
    public = (out / "api" / "kb_expect.html").read_text(encoding="utf-8")
    assert 'href="expectations.html#kb_expect.expectations.logical.LogicalExpectation"' in public
    assert (out / "architecture.html").is_file()
    assert (out / "interfaces.html").is_file()
    # Sphinx leaves a reference it cannot resolve as plain code, without warning (outside
    # nitpicky mode, which the type hints of other libraries would flood): on the pages
    # written by hand, every reference to kb-expect must lead somewhere
    for page in ("index.html", "tutorial.html"):
        html = (out / page).read_text(encoding="utf-8")
        dead = re.findall(r'(?<!">)<code class="xref [^"]*"><span class="pre">([^<]*)', html)
        assert dead == [], f"{page}: references that lead nowhere: {dead}"


def test_every_module_has_an_api_page() -> None:
    wanted = package_modules("kb_expect") | {"kb_expect.errors", "kb_expect.testing"}
    missing = sorted(wanted - documented_modules())
    assert not missing, f"modules on no page of docs/api (add an automodule): {missing}"


def test_every_documented_module_exists() -> None:
    for name in sorted(documented_modules()):
        importlib.import_module(name)


def test_every_public_name_is_in_the_table() -> None:
    table = (DOCS / "api" / "kb_expect.rst").read_text()
    listed = set(re.findall(r"^   ~[\w.]+\.(\w+)$", table, flags=re.M))
    public = set(kb_expect.__all__) - {"__version__"}
    assert sorted(public - listed) == [], "names of kb_expect.__all__ missing in docs/api"
    assert sorted(listed - public) == [], "names in docs/api/kb_expect.rst not in __all__"
