"""Helpers for testing a knowledge source against a world, step by step.

A source's tests usually load a world, run a monitor with the source, feed it events and
look at leaves of the snapshots. These three functions are that loop, for the built-in
sources' tests and for anyone writing a source of their own; they run on a
:class:`~kb_expect.runtime.session.Session`, so an event is checked exactly as
``kb-expect replay`` checks a line of its stream.

Examples
--------
>>> from kb_expect.sources.geometry import GeometrySource
>>> scene, monitor, first = start("breakfast", GeometrySource())
>>> first.normality
1.0
>>> snap = step(monitor, {"t": 1.0, "pose": {"fork_1": {"position": [0.5, 0.3, 0.0]}}})
>>> leaf(snap, "geometry:not_on_floor(fork_1)").normality
0.0
"""

from __future__ import annotations

import ast
import importlib.util
import os
import subprocess
import sys
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

from kb_expect.errors import SharedDataError
from kb_expect.io.events import event_from_dict
from kb_expect.plugins.source import KnowledgeSource
from kb_expect.runtime.monitor import Monitor, Snapshot
from kb_expect.runtime.session import Session, World
from kb_expect.scene.graph import SceneGraph
from kb_expect.tree.nodes import NormalityNode

__all__ = ["start", "step", "leaf", "modules_loaded", "shared_data", "require_data",
           "chattr_immutable", "load_script", "data_folder", "install_plugin"]


def _checkouts() -> list[Path]:
    """The kb-expect source checkouts in reach: the one this package is imported from (an
    editable install), then the current folder or its nearest ancestor holding kb-expect's
    ``pyproject.toml``. An installed wheel has no checkout of its own."""
    found: list[Path] = []
    candidates = [Path(__file__).resolve().parents[1], Path.cwd().resolve(),
                  *Path.cwd().resolve().parents]
    for folder in candidates:
        project = folder / "pyproject.toml"
        try:
            text = project.read_text(encoding="utf-8") if project.is_file() else ""
        except OSError:
            text = ""
        if 'name = "kb-expect"' in text and folder not in found:
            found.append(folder)
    return found


def data_folder() -> Path:
    """The folder of the third-party data the tests and benchmarks read:
    ``$KB_EXPECT_DATA`` when set, else ``shared/data`` beside the checkout
    (``../shared/data`` from its root).

    Raises :class:`~kb_expect.errors.SharedDataError` naming both places when neither
    holds it.
    """
    env = os.environ.get("KB_EXPECT_DATA")
    beside = [c.parent / "shared" / "data" for c in _checkouts()]
    if env:
        if Path(env).is_dir():
            return Path(env)
        raise SharedDataError(f"the shared data is not found: KB_EXPECT_DATA={env!r} is not a "
                              "folder (unset it to use shared/data beside the checkout)")
    for folder in beside:
        if folder.is_dir():
            return folder
    looked = ", ".join(str(f) for f in beside) or "no checkout in reach (an installed wheel)"
    raise SharedDataError("the shared data is not found: KB_EXPECT_DATA is not set, and "
                          f"there is no shared/data beside the checkout ({looked}); set "
                          "KB_EXPECT_DATA to the folder of the third-party data")


def shared_data(*parts: str) -> Path:
    """A path in the third-party data the tests and benchmarks read (see
    :func:`data_folder`). Where the data folder is not found, the path it would have beside
    the checkout (or in ``$KB_EXPECT_DATA``), so that a module can name its data at import and
    :func:`require_data` says what is missing when a test asks for it.

    >>> shared_data("stacks", "stacks.npz").parts[-2:]
    ('stacks', 'stacks.npz')
    """
    try:
        root = data_folder()
    except SharedDataError:
        env = os.environ.get("KB_EXPECT_DATA")
        checkouts = _checkouts()
        root = Path(env) if env else (checkouts[0].parent if checkouts else Path.cwd()) \
            / "shared" / "data"
    return root.joinpath(*parts)


def require_data(*paths: Path) -> None:
    """Skip the calling test when a file or folder of the shared data is missing, naming
    it, except under CI (the environment variable ``CI`` set, as ``.ci/run`` runs), where a
    missing data folder fails the test: a skipped test must not pass for a checked one.
    When the data folder itself is not found, the message says where it was looked for."""
    import pytest

    missing = [p for p in paths if not p.exists()]
    if not missing:
        return
    try:
        data_folder()
        message = f"the shared data is missing: {missing[0]} (set KB_EXPECT_DATA)"
    except SharedDataError as exc:
        message = str(exc)
    if os.environ.get("CI"):
        pytest.fail(message + "; under CI, missing data fails", pytrace=False)
    pytest.skip(message)


def install_plugin(site: Path, dist: str, entry_points: Mapping[str, Mapping[str, str]], *,
                   modules: Mapping[str, str] | None = None, version: str = "1.0") -> Path:
    r"""Install a plug-in for real into the folder ``site``: each of ``modules`` (name →
    source, dedented) as ``<name>.py``, and a ``<dist>-<version>.dist-info`` folder whose
    ``entry_points.txt`` registers ``entry_points`` (group → {name: "module:attr"}). Put
    ``site`` on ``sys.path`` (or ``PYTHONPATH`` for a subprocess) and
    :func:`importlib.metadata.entry_points` finds them, as it finds a ``pip install``-ed
    package: how a source's or a command's entry point is tested without a package build.
    The dist-info folder is returned.

    >>> import tempfile
    >>> site = Path(tempfile.mkdtemp())
    >>> info = install_plugin(site, "lamps", {"kb_expect.sources": {"lamps": "lamps:Lamps"}},
    ...                       modules={"lamps": "class Lamps: ..."})
    >>> info.name, (info / "entry_points.txt").read_text()
    ('lamps-1.0.dist-info', '[kb_expect.sources]\nlamps = lamps:Lamps\n')
    """
    import textwrap

    for name, source in (modules or {}).items():
        (site / f"{name}.py").write_text(textwrap.dedent(source), encoding="utf-8")
    info = site / f"{dist.replace('-', '_')}-{version}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: {version}\n",
                                   encoding="utf-8")
    text = "".join(f"[{group}]\n" + "".join(f"{name} = {target}\n"
                                             for name, target in eps.items())
                   for group, eps in entry_points.items())
    (info / "entry_points.txt").write_text(text, encoding="utf-8")
    return info


def chattr_immutable(on: bool, *paths: Path) -> bool:
    """Make ``paths`` immutable (``chattr +i``) or mutable again (``on=False``); whether it
    worked. An immutable file or folder cannot be written even by root, so a test running
    as root (as CI does) can still show what a read-only file does; where the file system or
    the machine has no ``chattr``, it returns ``False`` and the test says so."""
    import subprocess

    try:
        return subprocess.run(["chattr", "+i" if on else "-i", *map(str, paths)],
                              capture_output=True, timeout=10).returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False


def load_script(path: str | Path, name: str) -> ModuleType:
    """A script that is no module of a package (a benchmark, an example) imported from its
    file as the module ``name`` (registered in ``sys.modules``, so its dataclasses and
    pickling find it)."""
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot import {path} as a module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def start(path: World, *sources: KnowledgeSource,
          mesh_roots: Sequence[Path] = ()) -> tuple[SceneGraph, Monitor, Snapshot]:
    """Load the world at ``path`` (a world file, a bundled world's name or a world
    mapping, as :class:`~kb_expect.runtime.session.Session` takes it), watch it with
    ``sources`` (none: no source), and validate once: the scene, the monitor and the
    first snapshot."""
    monitor = Session(path, list(sources), mesh_roots=mesh_roots).monitor
    return monitor.scene, monitor, monitor.validate()


def step(monitor: Monitor | Session, event: Mapping[str, Any]) -> Snapshot:
    """Feed one event (a SPEC §3 line, as a mapping) to ``monitor`` (or a session) and
    validate. The event is checked as a line of a stream is
    (:func:`~kb_expect.io.events.event_from_dict`): a refused one raises
    :class:`~kb_expect.errors.InputError` and changes nothing."""
    if isinstance(monitor, Session):
        monitor.feed(event)
        return monitor.validate()
    monitor.feed(event_from_dict(event, monitor.scene))
    return monitor.validate()


def leaf(snap: Snapshot, id: str) -> NormalityNode:
    """The leaf of expectation ``id`` in ``snap``'s tree; AssertionError if there is none."""
    node = snap.tree.find(id)
    assert node is not None, f"no expectation {id} in the tree"
    assert node.is_leaf, f"{id} is a category, not an expectation"
    return node


def modules_loaded(code: str, roots: Iterable[str]) -> list[str]:
    """The modules under ``roots`` (top-level names: ``fcl``, ``pybullet``) that a fresh
    interpreter has loaded after running ``code``: how to check that importing something
    pulls in no heavy optional library.

    >>> modules_loaded("import json", ["json"])[:1]
    ['json']
    >>> modules_loaded("import kb_expect", ["fcl", "pybullet"])
    []
    """
    probe = (f"{code}\nimport sys\n"
             f"print(sorted(m for m in sys.modules if m.split('.')[0] in {sorted(roots)!r}))")
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          timeout=120)
    if proc.returncode != 0:
        raise AssertionError(f"the probe failed: {proc.stderr.strip()}")
    return ast.literal_eval(proc.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]
