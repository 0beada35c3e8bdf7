"""A batch on a simulated two-node Ray cluster (``ray.cluster_utils.Cluster``, both nodes
on 127.0.0.1, one processor each), joined by ``--address``: the process pool's bytes, work
on both nodes, and no Ray process left afterwards."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from kb_expect.base.extras import require
from kb_expect.fleet.ray_executor import RayExecutor

from .helpers import cli, small_fleet

SOURCES = ("--source", "naive_physics")
LOOPBACK = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


def ray_processes() -> list[str]:
    found = subprocess.run(["pgrep", "-fa", "raylet|gcs_server"], capture_output=True,
                           text=True).stdout.splitlines()
    return [line for line in found if "pgrep" not in line]


def _node_of(_: Any) -> str:
    """Where a task ran: its node's id (after a short wait, so that eight of them need
    both nodes' processors)."""
    import time

    import ray

    time.sleep(0.3)
    return str(ray.get_runtime_context().get_node_id())


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    """Two nodes of one processor each, both on 127.0.0.1, and the address to join them.

    On Linux Ray names a node by the machine's outward address (``ray.init`` even turns a
    given ``127.0.0.1`` into it), which a sandbox may not route back to. Ray's switch for a
    machine that is no cluster, ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, keeps every address
    on the loopback: it is read when ``ray`` is first imported (so it is set here, for this
    process's later imports and for every process Ray and the tests start) and patched into
    the constant for a ``ray`` that was imported already."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv(LOOPBACK, "0")
        utils: Any = require("ray.cluster_utils", "cluster")
        import ray._private.ray_constants as constants

        patch.setattr(constants, "ENABLE_RAY_CLUSTER", False)
        assert ray_processes() == [], "a Ray is running already"
        node = {"num_cpus": 1, "node_ip_address": "127.0.0.1", "include_dashboard": False,
                "object_store_memory": 80 * 2**20}
        made = utils.Cluster(initialize_head=True, head_node_args=node)
        try:
            made.add_node(**{k: v for k, v in node.items() if k != "include_dashboard"})
            made.wait_for_nodes()
            yield made, "127.0.0.1:" + made.address.rsplit(":", 1)[1]
        finally:
            import ray

            ray.shutdown()
            made.shutdown()
    assert ray_processes() == []


def test_a_batch_on_two_nodes_gives_the_process_pool_s_bytes(cluster: Any,
                                                             tmp_path: Path) -> None:
    _, address = cluster
    small_fleet(tmp_path / "fleet", n=6)
    here = cli("batch", "check", str(tmp_path / "fleet"), *SOURCES, "--jobs", "2")
    there = cli("batch", "check", str(tmp_path / "fleet"), *SOURCES, "--executor", "ray",
                "--address", address)
    assert here == there and here[0] == 0 and here[1].count("\n") == 6
    import ray

    assert not ray.is_initialized()  # the command disconnected from the cluster
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # for _node_of
    with RayExecutor(address=address) as executor:
        nodes = {o.value for o in executor.run(_node_of, list(range(8)))}
        assert executor.workers == 2  # one processor on each node
    assert len(nodes) == 2, nodes  # both nodes did work
