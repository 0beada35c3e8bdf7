"""``--executor ray``: the same bytes as the process pool (``batch check`` and ``project``),
a lost worker retried once then reported, a failing input's line, and no Ray process left.

One local Ray (two processors, on 127.0.0.1, no dashboard) is started for the module and
shut down at its end; the executors find it initialised and use it. One test runs the
command line in a subprocess without it, which starts (and must stop) a Ray of its own.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

from kb_expect.base.extras import require
from kb_expect.errors import InputError
from kb_expect.fleet.executor import Done, Failed
from kb_expect.fleet.ray_executor import RayExecutor

from .helpers import bag_tests, cli, killer_module, small_fleet, write_world

SOURCES = ("--source", "naive_physics")


def ray_processes() -> list[str]:
    """The command lines of the Ray daemons running on this machine: the raylet, the GCS
    and Ray's Python helpers (the autoscaler monitor, which the executor kills itself,
    the dashboard, the log monitor and the agents)."""
    found = subprocess.run(["pgrep", "-fa", "raylet|gcs_server|ray/autoscaler/|ray/dashboard/"
                            "|log_monitor.py|runtime_env/agent"], capture_output=True,
                           text=True).stdout.splitlines()
    return [line for line in found if "pgrep" not in line]


def test_a_local_ray_of_its_own_is_started_and_shut_down(tmp_path: Path) -> None:
    # first in the module: before the module's Ray starts
    assert ray_processes() == []
    good = write_world(tmp_path, "one", [])
    done = subprocess.run([sys.executable, "-m", "kb_expect", "batch", "check", str(good),
                           *SOURCES, "--executor", "ray", "--jobs", "1", "--out",
                           str(tmp_path / "out")], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout == ""
    line = (tmp_path / "out" / "results.jsonl").read_text()
    assert line.startswith(f'{{"id": "{good}", "world": "{good}", "final_normality": null')
    assert ray_processes() == []  # the command shut down the Ray it started


def test_the_executor_s_own_ray_leaves_no_process_of_it_behind() -> None:
    # before the module's Ray starts; in this process, so its helpers can be seen
    assert ray_processes() == []
    executor = RayExecutor(1)
    try:
        executor.start()
        running = ray_processes()
        assert any("monitor.py" in line and "log_monitor" not in line for line in running)
        assert any("raylet" in line for line in running)
        assert sorted(o.value for o in executor.run(abs, [-1, -2]) if isinstance(o, Done)) \
            == [1, 2]
    finally:
        executor.close()
    assert ray_processes() == []  # the monitor too, which close() kills before shutdown


@pytest.fixture(scope="module")
def ray() -> Iterator[Any]:
    ray: Any = require("ray", "cluster")  # a missing extra fails here, it does not skip
    assert ray_processes() == [], "a Ray is running already"
    temp = tempfile.mkdtemp(prefix="kbray_")
    ray.init(num_cpus=2, include_dashboard=False, object_store_memory=100 * 2**20,
             _node_ip_address="127.0.0.1", _temp_dir=temp, log_to_driver=False)
    try:
        yield ray
    finally:
        ray.shutdown()
        assert ray_processes() == []


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("fleet")
    small_fleet(folder, n=6)
    (folder / "broken.json").write_text('{"format": "kb-expect/world@1", "entities": 3}')
    return folder


def test_batch_check_gives_the_process_pool_s_bytes(ray: Any, fleet: Path) -> None:
    pool1 = cli("batch", "check", str(fleet), *SOURCES, "--jobs", "1")
    pool2 = cli("batch", "check", str(fleet), *SOURCES, "--jobs", "2")
    on_ray = cli("batch", "check", str(fleet), *SOURCES, "--executor", "ray")
    assert pool1 == pool2 == on_ray
    status, out, err = on_ray
    assert status == 2 and out.count("\n") == 7  # the broken world's line, and the rest
    assert err == f"error: {fleet / 'broken.json'}: entities: must be a list, got int\n"
    assert ray.is_initialized()  # the executor left the Ray it found running


def test_project_gives_the_process_pool_s_bytes(ray: Any, fleet: Path) -> None:
    worlds = [str(fleet / "w00.json"), str(fleet / "w01.json"), str(fleet / "broken.json")]
    options = ("--samples", "2", "--horizon", "0.5", "--seed", "3")
    pool1 = cli("project", *worlds, *options, "--jobs", "1")
    pool2 = cli("project", *worlds, *options, "--jobs", "2")
    on_ray = cli("project", *worlds, *options, "--executor", "ray")
    assert pool1 == pool2 == on_ray and on_ray[0] == 2
    assert '"p_any_moved": 1.0' in on_ray[1].splitlines()[1]  # the floating box falls


def test_a_lost_ray_worker_is_retried_once_then_reported(
        ray: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    tasks = killer_module(tmp_path, monkeypatch)
    ray.cloudpickle.register_pickle_by_value(tasks)  # the workers do not have it
    items = [("a", str(tmp_path)), ("die_1", str(tmp_path)), ("b", str(tmp_path))]
    executor = RayExecutor()
    once = sorted(executor.run(tasks.kill_first, items), key=lambda o: o.index)
    assert once == [Done(0, "A"), Done(1, "DIE_1"), Done(2, "B")]
    assert (tmp_path / "die_1.seen").exists()  # the first attempt was killed indeed
    twice = sorted(executor.run(tasks.kill_always, items), key=lambda o: o.index)
    assert twice[0] == Done(0, "A") and twice[2] == Done(2, "B")
    assert twice[1] == Failed(1, "its Ray worker was lost 2 times while working on it "
                                 "(WorkerCrashedError)", lost=True)
    assert list(executor.run(tasks.boom, [1])) == [
        Failed(0, "MemoryError: cannot allocate 8 GiB")]
    executor.close()
    assert ray.is_initialized()


def test_a_chunk_that_loses_its_worker_is_split_and_only_the_culprit_is_reported(
        ray: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    tasks = killer_module(tmp_path, monkeypatch)
    ray.cloudpickle.register_pickle_by_value(tasks)
    items = [(name, str(tmp_path)) for name in ("a", "b", "die_1", "c", "d", "e", "f")]
    with RayExecutor(chunk=3) as executor:  # chunks: a b die_1 | c d e | f
        once = sorted(executor.run(tasks.kill_first, items), key=lambda o: o.index)
        twice = sorted(executor.run(tasks.kill_always, items), key=lambda o: o.index)
    assert once == [Done(i, name.upper()) for i, (name, _) in enumerate(items)]
    assert twice[2] == Failed(2, "its Ray worker was lost 2 times while working on it "
                                 "(WorkerCrashedError)", lost=True)
    assert [o for o in twice if o.index != 2] == [
        Done(i, name.upper()) for i, (name, _) in enumerate(items) if i != 2]
    with pytest.raises(InputError, match="chunk: must be a whole number"):
        RayExecutor(chunk=0)


def test_chunks_of_any_size_give_the_same_outcomes(ray: Any) -> None:
    items = list(range(23))
    expected = [Done(i, str(i)) for i in items]
    for chunk in (1, 4, 8, 30):
        with RayExecutor(chunk=chunk) as executor:
            assert sorted(executor.run(str, items), key=lambda o: o.index) == expected


def test_batch_replay_of_a_bag_gives_the_process_pool_s_bytes(ray: Any, tmp_path: Path
                                                              ) -> None:
    patrol = bag_tests("test_patrol")  # the patrol stream as a ROS 2 MCAP bag, as there
    shutil.copy(patrol.WORLD, tmp_path / "patrol.yaml")
    bag_tests("writing").write_bag(tmp_path / "patrol", patrol.patrol_records(), "mcap")
    (tmp_path / "map.yaml").write_text(yaml.safe_dump(patrol.TOPICS), encoding="utf-8")
    args = ("batch", "replay", str(tmp_path / "patrol.yaml"), "--topics",
            str(tmp_path / "map.yaml"), "--source", "geometry")
    pool = cli(*args)
    on_ray = cli(*args, "--executor", "ray")
    assert pool == on_ray
    status, out, err = on_ray
    assert (status, err) == (0, "")
    line = json.loads(out)
    assert line["events"] == str(tmp_path / "patrol")  # the bag folder next to the world
    assert line["validations"] == 9 and line["final_normality"] < 1.0
