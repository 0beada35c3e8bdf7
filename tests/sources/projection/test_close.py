"""Closing the monitor releases the projection source's worker process and PyBullet worlds."""

from __future__ import annotations

import multiprocessing
import os
from pathlib import Path

import pytest

from kb_expect.io.world import load_world
from kb_expect.runtime.monitor import Monitor

from .helpers import CUP, TABLE, TABLE_TOP, body, write_world

pytest.importorskip("pybullet")
pytest.importorskip("trimesh")

from kb_expect.sources.projection import ProjectionConfig, ProjectionSource  # noqa: E402

SCENE = [TABLE, body("cup_rest", "Cup", [1.3, 1.0, TABLE_TOP + 0.05], CUP, 0.2)]


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_closing_the_monitor_ends_the_projection_worker_process(tmp_path: Path) -> None:
    source = ProjectionSource(ProjectionConfig(samples=2, horizon=0.5, wait_for_first=False))
    before = {p.pid for p in multiprocessing.active_children()}
    with Monitor(load_world(write_world(tmp_path, SCENE)), [source]) as monitor:
        monitor.validate()  # the first projection starts in the worker process ...
        monitor.validate(0.5)  # ... and is taken up
        workers = [p for p in multiprocessing.active_children() if p.pid not in before]
        assert workers and all(p.is_alive() for p in workers)
        pids = [p.pid for p in workers]
        assert all(pid is not None and alive(pid) for pid in pids)
    assert source.projector._executor is None
    assert not any(p.is_alive() for p in workers)
    assert not any(alive(pid) for pid in pids if pid is not None)  # ended and reaped
    assert not {p.pid for p in multiprocessing.active_children()} - before
    source.close()  # a second close does nothing


def test_closing_closes_the_world_kept_in_this_process(tmp_path: Path) -> None:
    # background="thread" keeps the first projection's PyBullet world in this process
    source = ProjectionSource(ProjectionConfig(samples=2, horizon=0.5, background="thread"))
    monitor = Monitor(load_world(write_world(tmp_path, SCENE)), [source])
    monitor.validate()
    cache = source.projector._cache
    assert cache.world is not None and cache.world.client >= 0
    client = cache.world.client
    import pybullet

    assert pybullet.isConnected(physicsClientId=client)
    assert monitor.close() == {}
    assert cache.world is None and not pybullet.isConnected(physicsClientId=client)
