"""The fleet benchmark: ``kb-expect project`` with the process pool and with Ray, and the
throughput of ``kb-expect batch check``. One JSON line.

``project``
    ``--worlds`` (400) tabletop worlds (the table of ``bench/projection.py`` with 20
    objects, each world's objects shifted by up to 1 cm by a generator seeded with the
    world's number), ``--samples 8``, projected by ``kb-expect project --jobs 2`` with
    ``--executor process`` and with ``--executor ray`` (a local Ray of 2 processors that
    the command starts and shuts down: its start and stop, about 3 s here, are in the time),
    and with ``--executor ray --address`` of a Ray already running (``ray start --head
    --num-cpus 2`` on 127.0.0.1 before the timing, ``ray stop`` after it: how a fleet runs,
    its Ray up before the day's checks). Each run is a fresh ``kb-expect`` process, timed from
    start to exit; the outputs must be the same bytes (``identical``). ``ratio`` is Ray's time
    with its own start over the pool's, ``ratio_attached`` the running Ray's over the pool's;
    the target is at most 1.15.
``batch check``
    ``--batch-worlds`` (2,000) generated worlds (a table and 2 to 6 objects, one in ten
    with an object floating 20 cm up), ``kb-expect batch check DIR --source geometry
    --source naive_physics --jobs 2 --out OUT``: worlds per second, start-up included, and
    how many came out unusual (final normality below 1).

The machine's 1-minute load average is recorded before and after each run: the figures
are only as good as the machine was idle.

Which ratio the target is for: the issue does not say whether Ray's own start-up counts.
``ratio_attached`` is the one held to 1.15. It is the executor's own cost, with the Ray
running as a fleet runs it: started once, with ``ray start --head``, and joined by every
check. ``ratio`` is reported beside it. On this 2-core machine a Ray that the command starts
itself costs about 3.2 s that no size of the run changes: ``import ray`` about 0.4 s,
``ray.init`` 2.4-3.5 s (the GCS, the dashboard's API server, which ``ray.init`` waits for
before it starts the raylet, the raylet and its agents: nothing ``ray.init`` lets one leave
out) and ``ray.shutdown`` 0.15-0.4 s. The shutdown took 1.4 s before the executor killed
Ray's autoscaler monitor itself (:func:`kb_expect.fleet.ray_executor._stop_autoscaler`),
instead of letting ``ray.shutdown`` wait a second for it to end.

How the runs are timed: ``--rounds`` (3) rounds, each a run of the pool, of Ray started by the
command and of Ray attached, in turn; the best of each kind is compared (``all_s`` gives
every run). The host's speed changes from minute to minute: the same pool run took 14.6 s
and 19.9 s one after the other, so one run of each is not a comparison.

Measured here (2026-12-17, load 1.4-2.1): three rounds, best of each: the pool 14.34 s,
Ray attached 15.26 s, ``ratio_attached`` **1.064**; Ray started by the command 17.76 s,
``ratio`` 1.238; outputs identical bytes. Single runs earlier that hour, after the
autoscaler change: ``ratio_attached`` 1.052 and 0.956, ``ratio`` 1.228, 1.117 and 1.533.
Before that change ``ratio`` was 1.18-1.335 (three runs); before Ray ran its work in chunks
(:data:`kb_expect.fleet.ray_executor.MAX_CHUNK`), ``ratio_attached`` was 1.16-1.19 and
``ratio`` 1.31-1.40. ``batch check``: 190.6-201.5 worlds/s (four runs), 200 of 2,000
unusual (the floating ones).

Run: ``python bench/fleet.py [--rounds N]`` (about 4 minutes on two cores), ``python
bench/fleet.py --quick`` (20 worlds, 200 for batch, one round: the smoke run).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

BENCH = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH))

from projection import tabletop_entities  # noqa: E402

COMMAND = [sys.executable, "-m", "kb_expect"]


def write_tabletops(folder: Path, count: int) -> list[Path]:
    """``count`` tabletop worlds, world ``i``'s objects shifted by its own generator."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(count):
        rng = np.random.default_rng(i)
        entities = tabletop_entities()
        for e in entities[1:]:
            p = e["pose"]["position"]
            p[0] += float(rng.uniform(-0.01, 0.01))
            p[1] += float(rng.uniform(-0.01, 0.01))
        path = folder / f"tabletop_{i:04d}.json"
        path.write_text(json.dumps({"format": "kb-expect/world@1", "name": path.stem,
                                    "entities": entities}), encoding="utf-8")
        paths.append(path)
    return paths


def write_small_worlds(folder: Path, count: int) -> Path:
    """``count`` small worlds for ``batch check``: a table and 2 to 6 boxes on it; one in
    ten has a box floating 20 cm above the table."""
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(count):
        rng = np.random.default_rng(10_000 + i)
        entities: list[dict[str, Any]] = [
            {"id": "table", "type": "Table", "pose": {"position": [0.0, 0.0, 0.725]},
             "shape": {"box": {"size": [1.6, 1.0, 0.05]}}, "mass": 0}]
        for k in range(int(rng.integers(2, 7))):
            z = 0.8 + (0.2 if i % 10 == 0 and k == 0 else 0.0)
            entities.append({"id": f"box_{k}", "type": "Box",
                             "pose": {"position": [-0.6 + 0.25 * k, float(rng.uniform(-0.3, 0.3)),
                                                   z]},
                             "shape": {"box": {"size": [0.1, 0.1, 0.1]}}, "mass": 0.3})
        (folder / f"small_{i:05d}.json").write_text(
            json.dumps({"format": "kb-expect/world@1", "name": f"small_{i:05d}",
                        "entities": entities}), encoding="utf-8")
    return folder


def timed(args: list[str], env: dict[str, str] | None = None
          ) -> tuple[float, bytes, list[float]]:
    """Run ``kb-expect ARGS``; its wall time, standard output and the load before/after."""
    load = [round(os.getloadavg()[0], 2)]
    start = time.perf_counter()
    done = subprocess.run([*COMMAND, *args], capture_output=True, env=env)
    seconds = time.perf_counter() - start
    load.append(round(os.getloadavg()[0], 2))
    if done.returncode not in (0, 2):
        raise SystemExit(f"kb-expect {' '.join(args[:3])} ...: status {done.returncode}: "
                         f"{done.stderr.decode(errors='replace')[-500:]}")
    return seconds, done.stdout, load


def running_ray() -> tuple[str, dict[str, str]]:
    """Start a local Ray head of 2 processors on 127.0.0.1 (``ray start``): its address and
    the environment that keeps a client on the loopback (see tests/fleet/test_cluster.py)."""
    env = os.environ | {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0"}
    port = 6390
    ray = str(Path(sys.executable).with_name("ray"))
    subprocess.run([ray, "start", "--head", f"--port={port}", "--num-cpus=2",
                    "--node-ip-address=127.0.0.1", "--include-dashboard=false",
                    "--disable-usage-stats"], env=env, check=True, capture_output=True)
    return f"127.0.0.1:{port}", env


def stop_ray(env: dict[str, str]) -> None:
    """``ray stop`` (every Ray process of this machine's head started by :func:`running_ray`)."""
    subprocess.run([str(Path(sys.executable).with_name("ray")), "stop", "--force"], env=env,
                   capture_output=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--worlds", type=int, default=400)
    parser.add_argument("--samples", type=int, default=8)
    parser.add_argument("--batch-worlds", type=int, default=2000)
    parser.add_argument("--rounds", type=int, default=3,
                        help="runs of each executor, in turn; the best of each is compared")
    parser.add_argument("--quick", action="store_true",
                        help="20 worlds, 200 for batch, one round")
    args = parser.parse_args()
    if args.quick:
        args.worlds, args.batch_worlds, args.rounds = 20, 200, 1
    with tempfile.TemporaryDirectory(prefix="kb_fleet_") as tmp:
        root = Path(tmp)
        worlds = [str(p) for p in write_tabletops(root / "tabletops", args.worlds)]
        project = ["project", *worlds, "--samples", str(args.samples), "--jobs", "2"]
        runs: dict[str, list[tuple[float, bytes, list[float]]]] = {
            "process": [], "ray": [], "attached": []}
        for _ in range(args.rounds):  # in turn, so that a slow spell of the host hits all
            runs["process"].append(timed([*project, "--executor", "process"]))
            runs["ray"].append(timed([*project, "--executor", "ray"]))
            address, env = running_ray()
            try:
                runs["attached"].append(timed([*project, "--executor", "ray", "--address",
                                               address], env=env))
            finally:
                stop_ray(env)
        best = {kind: min(r[0] for r in done) for kind, done in runs.items()}
        outputs = {r[1] for done in runs.values() for r in done}
        small = write_small_worlds(root / "small", args.batch_worlds)
        batch_s, _, batch_load = timed(["batch", "check", str(small), "--source", "geometry",
                                        "--source", "naive_physics", "--jobs", "2",
                                        "--out", str(root / "report")])
        lines = [json.loads(x) for x in
                 (root / "report" / "results.jsonl").read_text().splitlines()]
    unusual = sum(1 for x in lines if "error" in x or (x["final_normality"] or 0) < 1.0)
    print(json.dumps({
        "bench": "fleet", "cpus": os.cpu_count(), "quick": args.quick,
        "project": {"worlds": args.worlds, "samples": args.samples, "jobs": 2,
                    "rounds": args.rounds, "process_s": round(best["process"], 2),
                    "ray_s": round(best["ray"], 2),
                    "ray_attached_s": round(best["attached"], 2),
                    "ratio": round(best["ray"] / best["process"], 3),
                    "ratio_attached": round(best["attached"] / best["process"], 3),
                    "target_ratio": 1.15, "identical": len(outputs) == 1,
                    "lines": runs["process"][0][1].count(b"\n"),
                    "all_s": {kind: [round(r[0], 2) for r in done]
                              for kind, done in runs.items()},
                    "load": {kind: [r[2] for r in done] for kind, done in runs.items()}},
        "batch_check": {"worlds": args.batch_worlds, "seconds": round(batch_s, 2),
                        "worlds_per_s": round(args.batch_worlds / batch_s, 1),
                        "unusual": unusual, "lines": len(lines), "load": batch_load}}))


if __name__ == "__main__":
    main()
