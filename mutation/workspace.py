"""Lay out a throw-away copy of the project for mutation testing (``mutation/work/``).

The installed package maps ``kb_expect.sources`` to ``sources/`` and
``kb_expect.ontology_files`` to ``ontology/`` (setuptools ``package-dir``), and the virtualenv's
editable install points every import of ``kb_expect`` at the real checkout. A mutation tool
must neither edit the checkout (others run its tests at the same time) nor import it, so this
script copies the package into the plain layout Python finds on ``sys.path`` by itself::

    work/kb_expect/                the package (kb_expect/)
    work/kb_expect/sources/        sources/
    work/kb_expect/ontology_files/ ontology/
    work/tests/  work/worlds/  work/ontology/  work/docs/  work/examples/
    work/pyproject.toml            pytest's settings, and mutmut's (from mutation/mutmut.toml)

Run from anywhere with the project's interpreter::

    .venv/bin/python mutation/workspace.py            # (re)make mutation/work/
    .venv/bin/python mutation/workspace.py --tests    # refresh only the tests (keeps mutants/)

A directory on ``sys.path`` is searched before the editable finder (which setuptools
appends to ``sys.meta_path``), so with the workspace as the working directory ``import
kb_expect`` finds the copy. :func:`check` makes sure of that before any mutant runs.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HERE = Path(__file__).resolve().parent
WORK = HERE / "work"

_IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", ".hypothesis", ".pytest_cache")


def _copy(src: Path, dst: Path) -> None:
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(src, dst, ignore=_IGNORE)


def pyproject() -> str:
    """The workspace's ``pyproject.toml``: the project's pytest options (no doctests: the
    mutated modules' docstrings are not the tests being judged), then ``mutation/mutmut.toml``."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text("utf-8"))
    opts = project["tool"]["pytest"]["ini_options"]
    addopts = " ".join(a for a in opts["addopts"].split() if a != "--doctest-modules")
    lines = ["[tool.pytest.ini_options]", 'testpaths = ["tests"]', f"addopts = {addopts!r}",
             f"filterwarnings = {opts.get('filterwarnings', [])!r}", ""]
    return "\n".join(lines) + "\n" + (HERE / "mutmut.toml").read_text("utf-8")


def make(tests_only: bool = False) -> Path:
    """(Re)make the workspace; with ``tests_only`` refresh its tests and settings alone."""
    WORK.mkdir(exist_ok=True)
    if not tests_only:
        _copy(ROOT / "kb_expect", WORK / "kb_expect")
        _copy(ROOT / "sources", WORK / "kb_expect" / "sources")
        _copy(ROOT / "ontology", WORK / "kb_expect" / "ontology_files")
        _copy(ROOT / "ontology", WORK / "ontology")
        for folder in ("worlds", "docs", "examples"):  # read by some tests
            _copy(ROOT / folder, WORK / folder)
    _copy(ROOT / "tests", WORK / "tests")
    (WORK / "pyproject.toml").write_text(pyproject(), encoding="utf-8")
    return WORK


def check(where: Path = WORK) -> None:
    """Fail unless ``import kb_expect.sources`` from ``where`` loads the copy there."""
    probe = ("import kb_expect, kb_expect.sources.human_activity.stops as s; "
             "print(kb_expect.__file__); print(s.__file__)")
    out = subprocess.run([sys.executable, "-c", probe], cwd=where, capture_output=True,
                         text=True, check=True).stdout.split()
    for path in out:
        if not Path(path).resolve().is_relative_to(where.resolve()):
            raise SystemExit(f"the workspace imports {path}, outside {where}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tests", action="store_true", help="refresh only the tests")
    args = parser.parse_args()
    work = make(tests_only=args.tests)
    check(work)
    print(work)


if __name__ == "__main__":
    main()
