"""The wheel works anywhere: built from the checkout, installed into a fresh venv outside it,
and run from another folder with the checkout nowhere on ``sys.path``.

What each step is, and why it is done this way:

- **The build** copies what the build reads (``pyproject.toml``, ``README.md`` and the folders
  of ``[tool.setuptools.package-dir]``) into a temporary folder and runs ``pip wheel
  --no-deps`` there. Building in the checkout itself would leave ``build/`` and
  ``kb_expect.egg-info/`` in it (setuptools builds in-tree; the egg-info is a second
  ``kb-expect`` distribution on ``sys.path`` for anything run from the checkout, and stale
  files in ``build/lib`` can end up in a later wheel). The build is isolated, as a user's
  ``pip install .`` is: pip puts the ``[build-system]`` requirements (setuptools ≥ 68,
  wheel) into a throwaway environment. ``--no-build-isolation`` would not work in CI: a
  fresh ``python3 -m venv`` has setuptools 65.5 and no ``wheel``.
- **The install** is a real ``pip install '<wheel>[all]'`` into a fresh venv (the base
  interpreter's ``venv``, so no ``.pth`` file of the main venv, the editable finder among
  them, is ever read): every dependency comes from the wheel's own metadata, as a user gets
  it. On the development machine it took 21.2 s, 22.0 s and 59.3 s (the last with other
  work on both cores; pip's cache stayed empty there, so each install fetched about 24 MB
  from the index), the build 3.4 s and the venv with its pip 3.2 s: well inside CI's
  budget, and a failure, not a skip, when the index cannot be reached.
- **The commands** run from an empty temporary folder with ``PYTHONPATH`` and the other
  ``PYTHON*`` variables removed, and ``KB_EXPECT_CACHE`` pointing at a fresh folder, so the
  venv parses the installed ontology itself. The fixture asserts where everything is read
  from: ``kb_expect``, the bundled worlds, the ontology and the activity model all lie inside
  the venv, and no ``sys.path`` entry lies inside the checkout.

The venv is built once for the module (``installed``); the tests only read it, except that
each writes its outputs into a folder of its own.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
PACKAGE_DIRS: dict[str, str] = PYPROJECT["tool"]["setuptools"]["package-dir"]
SOURCES = sorted(PYPROJECT["project"]["entry-points"]["kb_expect.sources"])
"""Every built-in source, by its entry-point name."""
EVERY_SOURCE = [arg for name in SOURCES for arg in ("--source", name)]
TIMEOUT = 900  # s: a build or an install that hangs fails the test instead of CI's budget

# the environment variables that would let something other than the venv decide what runs
_DROP = ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP", "PYTHONUSERBASE", "PYTHONSAFEPATH",
         "VIRTUAL_ENV", "KB_EXPECT_LIMITS", "KB_EXPECT_CACHE", "KB_EXPECT_DATA")


def _run(args: list[str | Path], *, cwd: Path, env: dict[str, str] | None = None
         ) -> subprocess.CompletedProcess[str]:
    """Run a command; a failure shows its output."""
    proc = subprocess.run([str(a) for a in args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=TIMEOUT, check=False)
    assert proc.returncode == 0, (f"{' '.join(map(str, args))} exited {proc.returncode}\n"
                                  f"stdout:\n{proc.stdout[-4000:]}\nstderr:\n{proc.stderr[-4000:]}")
    return proc


def _inside(path: str | Path, folder: Path) -> bool:
    return Path(path).resolve().is_relative_to(folder.resolve())


@dataclass(frozen=True)
class Installed:
    """The fresh venv with the wheel installed, and how to run things in it."""

    venv: Path
    site: Path
    """The venv's site-packages."""
    cwd: Path
    """An empty working folder outside the checkout."""
    env: dict[str, str]
    cache: Path
    """The venv's ``KB_EXPECT_CACHE``."""

    def kb(self, *args: str | Path) -> subprocess.CompletedProcess[str]:
        """Run the venv's ``kb-expect``."""
        return _run([self.venv / "bin" / "kb-expect", *args], cwd=self.cwd, env=self.env)

    def python(self, code: str) -> Any:
        """Run ``code`` in the venv's python; it prints one JSON value, returned here."""
        proc = _run([self.venv / "bin" / "python", "-c", code], cwd=self.cwd, env=self.env)
        return json.loads(proc.stdout)

    def json_lines(self, *args: str | Path) -> list[dict[str, Any]]:
        """Run ``kb-expect`` and read its output as JSON lines."""
        return [json.loads(line) for line in self.kb(*args).stdout.splitlines() if line]


def _copy_build_inputs(into: Path) -> Path:
    """The files the build reads, copied out of the checkout (no caches, no ``build/``)."""
    src = into / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for folder in sorted(set(PACKAGE_DIRS.values())):
        shutil.copytree(ROOT / folder, src / folder, ignore=ignore)
    return src


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel, built from a copy of the checkout's build inputs."""
    work = tmp_path_factory.mktemp("wheel")
    src = _copy_build_inputs(work)
    out = work / "dist"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", out, src], cwd=work)
    wheels = sorted(out.glob("kb_expect-*.whl"))
    assert len(wheels) == 1, wheels
    assert (src / "build").is_dir()  # setuptools built in-tree: in the copy, not the checkout
    return wheels[0]


@pytest.fixture(scope="module")
def installed(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Installed]:
    """A fresh venv outside the checkout with ``<wheel>[all]`` installed, checked to read
    everything from itself."""
    base = tmp_path_factory.mktemp("installed")
    assert not _inside(base, ROOT)
    venv = base / "venv"
    cwd = base / "cwd"
    cache = base / "cache"
    cwd.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in _DROP}
    env["KB_EXPECT_CACHE"] = str(cache)
    env["PATH"] = os.pathsep.join([str(venv / "bin"), env.get("PATH", "")])
    _run([sys.executable, "-m", "venv", venv], cwd=cwd, env=env)
    _run([venv / "bin" / "python", "-m", "pip", "install", "-q", f"{wheel}[all]"], cwd=cwd,
         env=env)
    site = Path(str(_run([venv / "bin" / "python", "-c",
                          "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                         cwd=cwd, env=env).stdout.strip()))
    yield Installed(venv, site, cwd, env, cache)
    shutil.rmtree(venv, ignore_errors=True)  # 0.7 GB; the wheel and the outputs stay


# -- the wheel's contents ----------------------------------------------------------------------
def test_the_wheel_holds_every_module_and_data_file(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    dist_info = "kb_expect-0.1.0.dist-info/"
    # nothing installs beside kb_expect: no top-level `sources` or `worlds`
    assert {n.split("/")[0] for n in names} == {"kb_expect", dist_info.rstrip("/")}
    # every module of every mapped folder, at its package's place (kb_expect.sources.* too)
    for package, folder in PACKAGE_DIRS.items():
        for path in (ROOT / folder).rglob("*.py"):
            if "__pycache__" in path.parts:
                continue
            rel = path.relative_to(ROOT / folder).as_posix()
            assert f"{package.replace('.', '/')}/{rel}" in names, (package, rel)
    for sub in ("geometry", "naive_physics", "projection", "storage", "human_activity",
                "navigation"):
        assert f"kb_expect/sources/{sub}/__init__.py" in names
    assert "kb_expect/py.typed" in names
    assert "kb_expect/ontology_files/household.ttl" in names
    # every file of the bundled worlds' folder ships: a world that one day names a mesh
    # beside it fails here until pyproject's package-data lists the mesh's suffix
    worlds = ROOT / PACKAGE_DIRS["kb_expect.worlds_files"]
    for path in worlds.rglob("*"):
        if path.is_file() and "__pycache__" not in path.parts:
            rel = path.relative_to(worlds).as_posix()
            assert f"kb_expect/worlds_files/{rel}" in names, rel
    for name in ("breakfast.yaml", "breakfast_bump.jsonl", "patrol.yaml",
                 "patrol_burglar.jsonl", "kitchen_morning.yaml",
                 "morning_routine.activities.yaml"):
        assert f"kb_expect/worlds_files/{name}" in names
    entry_points = zipfile.ZipFile(wheel).read(dist_info + "entry_points.txt").decode()
    assert "kb-expect = kb_expect.cli.main:main" in entry_points
    for name in SOURCES:
        assert f"{name} = kb_expect.sources.{name}:" in entry_points
    for group, points in PYPROJECT["project"]["entry-points"].items():
        assert f"[{group}]" in entry_points
        for name, target in points.items():
            assert f"{name} = {target}" in entry_points, (group, name)


# -- the installed package -------------------------------------------------------------------
def test_the_installed_package_reads_only_its_own_files(installed: Installed) -> None:
    where = installed.python(
        "import json, sys, importlib.metadata, importlib.util\n"
        "import kb_expect\n"
        "from kb_expect.io.bundled import bundled_folder, bundled_file\n"
        "from kb_expect.ontology.hierarchy import DEFAULT_ONTOLOGY\n"
        "import kb_expect.sources.human_activity as human_activity\n"
        "dist = importlib.metadata.distribution('kb-expect')\n"
        "print(json.dumps({'kb_expect': kb_expect.__file__, 'prefix': sys.prefix,\n"
        "    'path': [p for p in sys.path if p], 'bundled': str(bundled_folder()),\n"
        "    'breakfast': str(bundled_file('breakfast.yaml')),\n"
        "    'ontology': str(DEFAULT_ONTOLOGY), 'model': str(human_activity.DEFAULT_MODEL),\n"
        "    'source': human_activity.__file__,\n"
        "    'dist': str(dist.locate_file('kb_expect/__init__.py')),\n"
        "    'n_dists': sum(d.metadata['Name'] == 'kb-expect'\n"
        "                   for d in importlib.metadata.distributions()),\n"
        "    'top_level': [n for n in ('sources', 'worlds', 'ontology')\n"
        "                  if importlib.util.find_spec(n)]}))")
    assert isinstance(where, dict)
    site = installed.site
    assert Path(where["prefix"]).resolve() == installed.venv.resolve()
    for key in ("kb_expect", "bundled", "breakfast", "ontology", "model", "source", "dist"):
        assert _inside(where[key], site), (key, where[key])
        assert not _inside(where[key], ROOT), (key, where[key])
    assert Path(where["bundled"]) == site / "kb_expect" / "worlds_files"
    assert Path(where["model"]).name == "morning_routine.activities.yaml"
    assert Path(where["ontology"]) == site / "kb_expect" / "ontology_files" / "household.ttl"
    assert not [p for p in where["path"] if _inside(p, ROOT)], where["path"]
    assert where["n_dists"] == 1
    assert where["top_level"] == []


def test_every_built_in_source_is_available(installed: Installed) -> None:
    listed = json.loads(installed.kb("sources", "--format", "json").stdout)["sources"]
    assert sorted(s["name"] for s in listed) == SOURCES
    for s in listed:
        assert s["available"] is True and s["reason"] is None, s
        assert s["distribution"] == "kb-expect"
        assert s["target"].startswith(f"kb_expect.sources.{s['name']}:")


def test_worlds_lists_the_bundled_worlds(installed: Installed) -> None:
    worlds = json.loads(installed.kb("worlds", "--format", "json").stdout)["worlds"]
    by_name = {w["name"]: w for w in worlds}
    assert sorted(by_name) == ["breakfast", "iai_kitchen", "kitchen_morning", "patrol"]
    assert by_name["breakfast"]["events"] == ["breakfast_bump.jsonl"]
    assert by_name["patrol"]["events"] == ["patrol_burglar.jsonl"]
    assert "breakfast table" in by_name["breakfast"]["description"]
    for w in worlds:
        assert _inside(w["path"], installed.site), w["path"]


def _check(installed: Installed, world: str) -> dict[str, Any]:
    out = json.loads(installed.kb("check", world, "--format", "json", *EVERY_SOURCE).stdout)
    assert isinstance(out, dict)
    return out


def test_check_breakfast_by_its_bundled_name(installed: Installed) -> None:
    out = _check(installed, "breakfast")
    assert out["world"] == "breakfast" and out["time"] == 0.0
    assert out["normality"] == 1.0 and out["violations"] == [] and out["alarms"] == []
    tree = out["tree"]
    assert isinstance(tree, dict) and tree["name"] == "situation"
    # the table is laid: geometry, support/contact and projection have something to say;
    # storage (not put-away time) and human_activity (nobody tracked) generate nothing
    assert tree["sources"] == ["geometry", "naive_physics", "projection"]
    assert [c["name"] for c in tree["children"]] == ["geometry", "naive_physics",
                                                     "projection"]
    ids = _leaf_ids(tree)
    assert "geometry:fixed_in_place(table_1)" in ids
    assert {"naive_physics:supported(cereals_1)", "projection:stays(cereals_1)"} <= ids


def test_check_patrol_by_its_bundled_name(installed: Installed) -> None:
    out = _check(installed, "patrol")
    assert out["world"] == "patrol" and out["normality"] == 1.0
    tree = out["tree"]
    assert isinstance(tree, dict)
    assert tree["sources"] == ["geometry", "human_activity", "naive_physics", "projection"]
    assert [c["name"] for c in tree["children"]] == ["geometry", "human activity",
                                                     "naive_physics", "projection"]
    ids = _leaf_ids(tree)
    assert {"geometry:door_state(front_door)", "naive_physics:supported(tv_1)"} <= ids


def _leaf_ids(node: dict[str, Any]) -> set[str]:
    """The ids of every expectation below ``node`` (a JSON normality tree)."""
    if node["kind"] == "expectation":
        return {str(node["id"])}
    return set().union(*(_leaf_ids(c) for c in node["children"]))


def test_replay_a_bundled_world_with_its_bundled_stream(installed: Installed) -> None:
    paths = installed.python(
        "import json\n"
        "from kb_expect.io.bundled import bundled_file\n"
        "print(json.dumps([str(bundled_file(n)) for n in "
        "('patrol.yaml', 'patrol_burglar.jsonl')]))")
    assert isinstance(paths, list)
    world, events = paths
    assert _inside(world, installed.site) and _inside(events, installed.site)
    out = installed.cwd / "replay"
    lines = installed.json_lines("replay", world, events, "--format", "json", "--out", out,
                                 *EVERY_SOURCE)
    assert [line["t"] for line in lines] == [0.0, 10.0, 20.0, 25.0, 26.0, 30.0, 34.0, 36.0,
                                            40.0]
    assert lines[0] == {"t": 0.0, "normality": 1.0, "violations": []}
    # the front door opens at 25 s, an intruder walks in at 26 s, the TV is carried off at 36
    assert lines[3]["violations"] == ["geometry:door_state(front_door)"]
    assert lines[4]["violations"] == ["geometry:door_state(front_door)",
                                      "geometry:person_allowed(intruder)"]
    assert set(lines[-1]["violations"]) == {
        "projection:stays(tv_1)", "naive_physics:not_floating(tv_1)",
        "naive_physics:supported(tv_1)", "geometry:door_state(front_door)",
        "geometry:not_moving(tv_1)", "geometry:person_allowed(intruder)"}
    normality = [float(line["normality"]) for line in lines]
    assert normality == sorted(normality, reverse=True) and normality[-1] < 0.5
    # the CSV, the plot (matplotlib from the venv) and the final tree
    assert {p.name for p in out.iterdir()} >= {"normality.csv", "normality.png",
                                               "tree_final.json", "history.sqlite"}
    assert (out / "normality.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    final = json.loads((out / "tree_final.json").read_text(encoding="utf-8"))
    assert final["world"] == "patrol" and final["time"] == 40.0
    assert final["normality"] == lines[-1]["normality"]
    assert {v["id"] for v in final["violations"]} == set(lines[-1]["violations"])
    csv = (out / "normality.csv").read_text(encoding="utf-8").splitlines()
    assert csv[0] == "t,normality,violations" and len(csv) == 1 + len(lines)
    # the venv parsed the installed ontology itself (rdflib), into its own cache
    assert list(installed.cache.glob("ontology-*.idx"))


def test_the_shared_data_is_not_found_from_a_wheel_without_a_checkout(
        installed: Installed) -> None:
    # outside any checkout and without KB_EXPECT_DATA, the error names both places
    said = installed.python(
        "import json\n"
        "from kb_expect.errors import SharedDataError\n"
        "from kb_expect.testing import data_folder\n"
        "try:\n    data_folder()\nexcept SharedDataError as exc:\n"
        "    print(json.dumps(str(exc)))\n")
    assert isinstance(said, str)
    assert "KB_EXPECT_DATA is not set" in said
    assert "no shared/data beside the checkout (no checkout in reach" in said
