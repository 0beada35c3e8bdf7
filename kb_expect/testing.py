"""Helpers for testing a knowledge source against a world, step by step.

A source's tests usually load a world, run a monitor with the source, feed it events and
look at leaves of the snapshots. These three functions are that loop, for the built-in
sources' tests and for anyone writing a source of their own; they run on a
:class:`~kb_expect.runtime.session.Session`, so an event is checked exactly as
``kb-expect replay`` checks a line of its stream.

Examples
--------
>>> from pathlib import Path
>>> from kb_expect.sources.geometry import GeometrySource
>>> world = Path(__file__).parents[1] / "worlds" / "breakfast.yaml"
>>> scene, monitor, first = start(world, GeometrySource())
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

from kb_expect.io.events import event_from_dict
from kb_expect.plugins.source import KnowledgeSource
from kb_expect.runtime.monitor import Monitor, Snapshot
from kb_expect.runtime.session import Session, World
from kb_expect.scene.graph import SceneGraph
from kb_expect.tree.nodes import NormalityNode

__all__ = ["start", "step", "leaf", "modules_loaded", "shared_data", "require_data",
           "chattr_immutable", "load_script"]


def shared_data(*parts: str) -> Path:
    """A path in the third-party data the tests and benchmarks read: ``$KB_EXPECT_DATA``,
    else ``shared/data`` beside the checkout (``../shared/data`` from its root).

    >>> shared_data("stacks", "stacks.npz").parts[-2:]
    ('stacks', 'stacks.npz')
    """
    env = os.environ.get("KB_EXPECT_DATA")
    root = Path(env) if env else Path(__file__).resolve().parents[2] / "shared" / "data"
    return root.joinpath(*parts)


def require_data(*paths: Path) -> None:
    """Skip the calling test when a file or folder of the shared data is missing, naming
    it, except under CI (the environment variable ``CI`` set, as ``.ci/run`` runs), where a
    missing data folder fails the test: a skipped test must not pass for a checked one."""
    import pytest

    missing = [p for p in paths if not p.exists()]
    if not missing:
        return
    message = f"the shared data is missing: {missing[0]} (set KB_EXPECT_DATA)"
    if os.environ.get("CI"):
        pytest.fail(message + "; under CI, missing data fails", pytrace=False)
    pytest.skip(message)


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
