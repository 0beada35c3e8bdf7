"""Benchmark of the reasoning service: ``kb-expect serve`` under live load, on loopback.

It starts a real ``kb-expect serve`` subprocess (a fresh ``--state`` folder in a temporary
directory, bound to 127.0.0.1, the token in ``KB_EXPECT_TOKEN``), waits for ``GET /health``
and runs two phases through the Python client (:class:`kb_expect.client.Client`), each
bounded in time:

1. **Live load.** ``--scenes`` scenes (default 8) of the breakfast world
   (``worlds/breakfast.yaml``) with every available source, each validated after every
   accepted batch (no ``period``). For each scene one poster thread sends ``--rate``
   events/s (default 100) in batches of ``--batch`` (default 10), on a fixed schedule
   (batch ``k`` is due ``k * batch / rate`` seconds after the start; a poster that is late
   sends at once, so a slow service shows as a lower accepted rate, never as skipped
   batches), and one subscriber thread follows the scene's SSE stream
   (``GET /scenes/{id}/stream``, resuming after the creation snapshot so nothing is missed
   while it connects), for ``--seconds`` (default 30). The events are perception of the
   breakfast table at 100 Hz of event time: each one sees one or two of the seven objects
   on the table (plate, bowl, fork, knife, jam, spread, cereals) at its world position plus
   2 mm of Gaussian noise in x and y, and lists them and the table as ``seen``; ``t``
   increases by 0.01 s an event. Figures:

   - ``accepted_events_per_s``: events acknowledged (200) over the time from the first POST
     to the last answer; ``offered_events_per_s`` what the schedule asked for.
   - ``latency_ms`` (``p50``, ``p99``, ``max``, ``min``): for each acknowledged batch, the
     arrival (in the subscriber thread) of the SSE snapshot whose ``t`` is the answer's
     ``t`` (the snapshot that batch's validation made: one a batch, as there is no
     ``period``), minus the time the POST's answer arrived in the poster thread. The scene
     answers a batch once it is journaled and validates it right after, so the snapshot
     usually follows the answer; it can still reach its subscriber thread before the
     poster thread reads the answer, and then the value is negative:
     ``snapshot_before_answer`` counts those. ``post_ms`` is the POST's own round trip.
   - ``events_lost``: events sent that were not acknowledged, plus acknowledged ones that
     no snapshot received on the stream covers (none with ``t`` at or after theirs within
     ``--grace`` seconds of the end); must be 0. ``snapshots_missed``: gaps in the ``seq``
     of the snapshots each subscriber received. ``final_t_matches``: each scene's ``t``
     (``GET /scenes/{id}``) is its last acknowledged ``t``.
   - ``rss_mb``: ``VmRSS`` of the server process (``/proc/<pid>/status``) when it is up,
     when the scenes are made (the start of the load), at the end of the load, and the end
     of the bench; ``rss_growth`` = end of load / start of load − 1.
     ``children_rss_mb``: the same for its descendant processes (the projection source's
     rollout workers), which are not part of ``VmRSS``.
   - ``server_cpu_s`` and ``bench_cpu_s``: CPU time (user + system) the server (with its
     children) and this process (the clients) used during the load.

2. **Sustained throughput on one scene.** For each size in ``--sustain-batches`` (default
   10, 100 and 1000), a fresh breakfast scene with every source (the live-load scenes are
   deleted first) and one client posting batches back to back, each as soon as the last
   is answered, for ``--sustain-seconds`` (default 10): ``events_per_s`` acknowledged and
   ``batches_per_s``, and the POST round trip.

Where the figures do not hold:

- **Two cores, shared.** This machine has 2 cores (``cpus``), shared by the server, its
  projection workers and the clients of this bench: 8 posters and 8 subscribers, which
  build and parse JSON in Python threads of one interpreter (one GIL). ``bench_cpu_s``
  against the phase's wall time says how much of a core the clients took from the server;
  a robot posting from another machine leaves the service all of them. Latency includes
  the subscriber thread waiting for the GIL of this process. ``load_avg_1m`` (start, end)
  says whether other work ran on the machine meanwhile.
- Loopback only: no network latency, no TLS.
- The breakfast world is small (8 entities, 2 regions, 1 agent) and the objects stand
  still but for noise, so validation after a batch is incremental and cheap; a scene where
  things move, or a large world, costs more per validation. The projection source's
  rollouts run in its own worker processes in the background and are not waited for.
- ``events_per_s`` of phase 2 is one client, one request at a time (a scene takes its
  batches in order, and ``t`` must not go back, so a second poster on the same scene
  would not be a sustained stream). It includes the client's time to build, encode and
  send each batch and read the answer, on the same 2 cores.
- The journal makes each batch durable (an fsync) before it is answered: the disk under
  the temporary folder (``TMPDIR``) is part of every figure.

Measured here (2 cores shared, 2026-12-17, load 1.2-1.7; the same work in process, no
HTTP, took 4.7-5.6 ms a batch of 100): a full run accepted 801.8 events/s of 800 offered,
latency p50 7.5 ms and p99 21.6 ms, 0 events lost, server RSS 342.3 → 348.4 MiB (+1.8 %);
one scene: 2,690 events/s in batches of 10, 13,571 in batches of 100 and 26,127 in batches
of 1000. Five sustained-only runs in batches of 100 (10 s each): 13,312-14,963 events/s,
POST p50 5.8-6.6 ms, p99 11.0-12.3 ms. Where a batch of 100 goes, in process: parsing 0.3
ms, checking 0.5-0.6 ms, the journal's durable append about 0.9 ms (the ``fsync``; the
request's own text is stored, not encoded again), applying and observing 1.8-2.5 ms (every
observing source is asked after every event), validating 1.1-1.3 ms. The answer comes once
the batch is journaled; applying and validating it overlap the client's next request. A
slower host (the same in-process work taking 1.5-1.9 times as long was seen here) scales
every figure down alike. In a scene where every event moves an object 5 cm (geometry, naive
physics and the projection react): 11,094 events/s in batches of 100, POST p99 13.5 ms and
max 548 ms (a validation joins the projection that the one before it started, waiting
for its worker process if it has not finished: the projector's deterministic rule).

Run: ``python bench/service.py [--scenes 8] [--rate 100] [--batch 10] [--seconds 30]
[--sustain-batches 10,100,1000] [--sustain-seconds 10] [--phase all|live|sustained]``
(``--phase`` runs one phase only, for iterating on it); ``--quick`` (CI smoke run): 2
scenes, 5 s, then batches of 100 for 3 s. ``--profile FILE`` runs the server under
``cProfile`` (its main thread: the HTTP event loop; the scenes' threads are not in it).
Prints one JSON line. Targets (issue 15): ``latency_ms.p99`` ≤ 50 at 800 events/s
aggregate, ≥ 10,000 events/s sustained on one scene in batches of 100, ``rss_growth`` ≤
10 %; ``targets`` says for each whether it was met in this run.
"""

from __future__ import annotations

import argparse
import bisect
import json
import math
import os
import random
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from kb_expect.client import Client, read_world
from kb_expect.errors import ServiceError

ROOT = Path(__file__).resolve().parents[1]
WORLD = ROOT / "worlds" / "breakfast.yaml"
OBJECTS = ("plate_1", "bowl_1", "fork_1", "knife_1", "jam_1", "spread_1", "cereals_1")
"""The seven objects on the breakfast table, which the events see."""
TOKEN = "bench-service-token-0123456789abcdef"


# -- the server -----------------------------------------------------------------------------

def free_port() -> int:
    """A TCP port free on the loopback interface now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_server(state: Path, logs: Path, profile: Path | None) -> tuple[subprocess.Popen[bytes],
                                                                          str]:
    """``kb-expect serve`` on a free loopback port, answering ``/health``: the process and
    its URL (its output goes to files in ``logs``, never a pipe that could fill)."""
    port = free_port()
    if profile is None:
        script = Path(sys.executable).with_name("kb-expect")
        cmd = [str(script)] if script.is_file() else [sys.executable, "-m", "kb_expect"]
    else:
        cmd = [sys.executable, "-m", "cProfile", "-o", str(profile), "-m", "kb_expect"]
    cmd += ["serve", "--host", "127.0.0.1", "--port", str(port), "--state", str(state)]
    env = os.environ | {"KB_EXPECT_TOKEN": TOKEN}
    with (logs / "serve.out").open("wb") as out, (logs / "serve.err").open("wb") as err:
        proc = subprocess.Popen(cmd, env=env, stdout=out, stderr=err, cwd=ROOT)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 120
    with Client(url, TOKEN, timeout=2.0) as probe:
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                raise SystemExit(f"kb-expect serve exited {proc.returncode}: "
                                 f"{(logs / 'serve.err').read_text()[-2000:]}")
            try:
                probe.health()
                return proc, url
            except ServiceError:
                time.sleep(0.1)
    proc.kill()
    raise SystemExit("kb-expect serve did not answer /health within 120 s")


def stop_server(proc: subprocess.Popen[bytes], timeout: float = 60.0) -> int | None:
    """SIGTERM, then wait (SIGKILL after ``timeout``): the exit status (None if killed)."""
    if proc.poll() is None:
        proc.terminate()
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return None


def descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (from ``/proc/<pid>/task/*/children``)."""
    out: list[int] = []
    todo = [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = [int(k) for k in (task / "children").read_text().split()]
            except OSError:
                continue
            out += kids
            todo += kids
    return out


def rss_mb(pid: int) -> float | None:
    """``VmRSS`` of ``pid`` in MiB (None when it is gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return round(int(line.split()[1]) / 1024, 1)
    except OSError:
        return None
    return None


def memory(pid: int) -> tuple[float | None, float]:
    """The server's own RSS and its descendants' summed, in MiB."""
    return rss_mb(pid), round(sum(rss_mb(k) or 0.0 for k in descendants(pid)), 1)


def cpu_s(pid: int) -> float:
    """CPU time (user + system, seconds) of ``pid`` and its descendants now."""
    tick = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for p in [pid, *descendants(pid)]:
        try:
            fields = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += (int(fields[11]) + int(fields[12])) / tick  # utime, stime
    return total


# -- the events -----------------------------------------------------------------------------

class Perception:
    """Perception of the breakfast table at 100 Hz of event time: each event sees one or
    two of the seven objects at their world positions plus 2 mm of noise in x and y."""

    def __init__(self, world: dict[str, Any], seed: int) -> None:
        self._rng = random.Random(seed)
        poses = {e["id"]: e["pose"]["position"] for e in world["entities"]}
        self._true = {o: [float(x) for x in poses[o]] for o in OBJECTS}
        self._k = 0

    def events(self, n: int) -> list[dict[str, Any]]:
        """The next ``n`` events."""
        out = []
        for _ in range(n):
            self._k += 1
            seen = self._rng.sample(OBJECTS, self._rng.choice((1, 2)))
            pose = {}
            for o in seen:
                x, y, z = self._true[o]
                pose[o] = {"position": [round(x + self._rng.gauss(0, 0.002), 4),
                                        round(y + self._rng.gauss(0, 0.002), 4), z]}
            out.append({"t": round(self._k * 0.01, 2), "pose": pose,
                        "seen": [*seen, "table_1"]})
        return out


# -- phase 1: live load ---------------------------------------------------------------------

@dataclass
class Poster:
    """One scene's poster: what it sent and when each answer came."""

    scene: str
    sent: int = 0
    accepted: int = 0
    failed: list[str] = field(default_factory=list)
    answers: list[tuple[float, int, float, float]] = field(default_factory=list)
    """(answer's t, events, time sent, time answered) of each acknowledged batch."""
    max_lag_s: float = 0.0


@dataclass
class Subscriber:
    """One scene's stream: each snapshot's (seq, t, arrival time)."""

    scene: str
    snapshots: list[tuple[int, float, float]] = field(default_factory=list)
    error: str | None = None


def post_loop(url: str, poster: Poster, perception: Perception, batch: int, rate: float,
              start: float, seconds: float) -> None:
    """Send batches of ``batch`` events on the schedule of ``rate`` events/s until
    ``seconds`` after ``start``."""
    interval = batch / rate
    with Client(url, TOKEN, timeout=60.0) as kb:
        k = 0
        while True:
            due = start + k * interval
            if due >= start + seconds:
                return
            now = time.perf_counter()
            if due > now:
                time.sleep(due - now)
            else:
                poster.max_lag_s = max(poster.max_lag_s, now - due)
            events = perception.events(batch)
            poster.sent += len(events)
            t0 = time.perf_counter()
            try:
                reply = kb.post_events(poster.scene, events, batch=batch)
            except ServiceError as error:
                poster.failed.append(str(error))
            else:
                t1 = time.perf_counter()
                poster.accepted += int(reply["accepted"])
                poster.answers.append((float(reply["t"]), int(reply["accepted"]), t0, t1))
            k += 1


def stream_loop(url: str, sub: Subscriber, after: int, until: float) -> None:
    """Follow the scene's stream from after snapshot ``after`` until ``until``
    (``time.perf_counter()``), recording each snapshot's arrival."""
    try:
        with Client(url, TOKEN, timeout=30.0) as kb:
            for snap in kb.stream(sub.scene, last_event_id=after,
                                  timeout=until - time.perf_counter()):
                sub.snapshots.append((int(snap["seq"]), float(snap["t"]),
                                      time.perf_counter()))
    except ServiceError as error:
        sub.error = str(error)


def percentiles(values: Sequence[float]) -> dict[str, float | None]:
    """p50, p99, min and max of ``values`` in ms (None for none)."""
    if not values:
        return {"p50": None, "p99": None, "min": None, "max": None}
    s = sorted(values)
    def at(q: float) -> float:
        return round(1000 * s[min(len(s) - 1, max(0, math.ceil(q * len(s)) - 1))], 2)
    return {"p50": at(0.50), "p99": at(0.99), "min": round(1000 * s[0], 2),
            "max": round(1000 * s[-1], 2)}


def live_load(url: str, pid: int, world: dict[str, Any], args: argparse.Namespace
              ) -> dict[str, Any]:
    """Phase 1 (see the module docstring): its figures."""
    with Client(url, TOKEN, timeout=120.0) as kb:
        t0 = time.perf_counter()
        scenes = [kb.create_scene(world, id=f"live-{i}") for i in range(args.scenes)]
        create_s = time.perf_counter() - t0
        seqs = {s: int(kb.scene(s)["seq"]) for s in scenes}
    time.sleep(1.0)  # let the scenes' background work (projection's first rollouts) settle
    rss_start, children_start = memory(pid)
    posters = [Poster(s) for s in scenes]
    subs = [Subscriber(s) for s in scenes]
    start = time.perf_counter() + 0.5
    until = start + args.seconds + args.grace
    threads = [threading.Thread(target=stream_loop, args=(url, sub, seqs[sub.scene], until),
                                daemon=True) for sub in subs]
    threads += [threading.Thread(target=post_loop,
                                 args=(url, p, Perception(world, args.seed + i), args.batch,
                                       args.rate, start, args.seconds), daemon=True)
                for i, p in enumerate(posters)]
    cpu_server0, cpu_bench0 = cpu_s(pid), time.process_time()
    for th in threads:
        th.start()
    for th in threads[len(subs):]:
        th.join()
    end = time.perf_counter()
    first = min((a[2] for p in posters for a in p.answers), default=start)
    last = max((a[3] for p in posters for a in p.answers), default=end)
    cpu_server, cpu_bench = cpu_s(pid) - cpu_server0, time.process_time() - cpu_bench0
    # wait (at most --grace) for each stream to reach its scene's last acknowledged t
    while time.perf_counter() < until:
        if all(not p.answers or (s.snapshots and s.snapshots[-1][1] >= p.answers[-1][0])
               for p, s in zip(posters, subs)):
            break
        time.sleep(0.05)
    rss_end, children_end = memory(pid)
    latencies: list[float] = []
    posts: list[float] = []
    lost = sum(p.sent - p.accepted for p in posters)
    before = 0
    missed = 0
    with Client(url, TOKEN, timeout=60.0) as kb:
        final_ok = all(kb.scene(p.scene)["t"] == p.answers[-1][0]
                       for p in posters if p.answers)
    for p, s in zip(posters, subs):
        snaps = sorted(s.snapshots)
        seqs_got = [x[0] for x in snaps]
        expected = set(range(seqs[p.scene] + 1, max(seqs_got, default=seqs[p.scene]) + 1))
        missed += len(expected - set(seqs_got))
        times = [x[1] for x in snaps]
        for t, n, sent, answered in p.answers:
            posts.append(answered - sent)
            i = bisect.bisect_left(times, t - 1e-9)
            if i == len(times):
                lost += n
                continue
            latency = snaps[i][2] - answered
            before += latency < 0
            latencies.append(latency)
    elapsed = max(last - first, 1e-9)
    accepted = sum(p.accepted for p in posters)
    return {"scenes": args.scenes, "sources": "all", "batch": args.batch,
            "rate_per_scene": args.rate, "seconds": args.seconds,
            "create_scenes_s": round(create_s, 3),
            "offered_events_per_s": round(args.rate * args.scenes),
            "accepted_events": accepted,
            "accepted_events_per_s": round(accepted / elapsed, 1),
            "load_wall_s": round(end - start, 3),
            "max_lag_behind_schedule_s": round(max(p.max_lag_s for p in posters), 3),
            "latency_ms": percentiles(latencies), "post_ms": percentiles(posts),
            "snapshot_before_answer": before, "events_lost": lost,
            "failed_posts": sum(len(p.failed) for p in posters),
            "first_failure": next((p.failed[0] for p in posters if p.failed), None),
            "stream_errors": [s.error for s in subs if s.error],
            "snapshots_missed": missed, "final_t_matches": final_ok,
            "rss_mb": {"start": rss_start, "end": rss_end},
            "children_rss_mb": {"start": children_start, "end": children_end},
            "rss_growth": None if not (rss_start and rss_end)
            else round(rss_end / rss_start - 1, 4),
            "server_cpu_s": round(cpu_server, 2), "bench_cpu_s": round(cpu_bench, 2),
            "scene_ids": scenes}


# -- phase 2: sustained on one scene --------------------------------------------------------

def sustained(url: str, world: dict[str, Any], batch: int, seconds: float, seed: int
              ) -> dict[str, Any]:
    """One fresh scene, batches of ``batch`` back to back for ``seconds``: its figures."""
    perception = Perception(world, seed)
    posts: list[float] = []
    accepted = 0
    failed: list[str] = []
    with Client(url, TOKEN, timeout=120.0) as kb:
        scene = kb.create_scene(world, id=f"sustain-{batch}")
        ready = [perception.events(batch) for _ in range(8)][::-1]  # pop() takes the first
        start = time.perf_counter()
        while time.perf_counter() - start < seconds:
            events = ready.pop() if ready else perception.events(batch)
            t0 = time.perf_counter()
            try:
                reply = kb.post_events(scene, events, batch=batch)
            except ServiceError as error:
                failed.append(str(error))
                break
            posts.append(time.perf_counter() - t0)
            accepted += int(reply["accepted"])
        elapsed = time.perf_counter() - start
        info = kb.scene(scene)
        kb.delete_scene(scene)
    return {"batch": batch, "seconds": round(elapsed, 3), "accepted_events": accepted,
            "events_per_s": round(accepted / elapsed, 1),
            "batches_per_s": round(len(posts) / elapsed, 2), "post_ms": percentiles(posts),
            "validations": info["seq"], "failed": failed[:1]}


# -- the bench ------------------------------------------------------------------------------

def batch_sizes(text: str) -> list[int]:
    """``"10,100"`` as ``[10, 100]`` (argparse's type for ``--sustain-batches``)."""
    sizes = [int(x) for x in text.split(",") if x.strip()]
    if not sizes or min(sizes) < 1:
        raise argparse.ArgumentTypeError("batch sizes >= 1, separated by commas")
    return sizes


def _no_live(rss: float | None) -> dict[str, Any]:
    """The figures of phase 1 when ``--phase sustained`` skips it: none."""
    return {"scene_ids": [], "latency_ms": {"p99": None}, "accepted_events_per_s": 0.0,
            "rss_growth": None, "events_lost": 0, "rss_mb": {"start": rss, "end": None},
            "children_rss_mb": {}}


def load_avg() -> float | None:
    return round(os.getloadavg()[0], 2) if hasattr(os, "getloadavg") else None


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=8)
    parser.add_argument("--rate", type=float, default=100.0, help="events/s of each poster")
    parser.add_argument("--batch", type=int, default=10, help="events per POST (phase 1)")
    parser.add_argument("--seconds", type=float, default=30.0, help="phase 1's length")
    parser.add_argument("--grace", type=float, default=10.0,
                        help="seconds after phase 1 for the streams to catch up")
    parser.add_argument("--sustain-batches", type=batch_sizes, default=[10, 100, 1000])
    parser.add_argument("--sustain-seconds", type=float, default=10.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true",
                        help="CI smoke run: 2 scenes for 5 s, then batches of 100 for 3 s")
    parser.add_argument("--profile", type=Path, default=None,
                        help="run the server under cProfile, its stats into this file")
    parser.add_argument("--phase", choices=("all", "live", "sustained"), default="all",
                        help="run only phase 1 (live) or phase 2 (sustained); default both")
    args = parser.parse_args(argv)
    if args.quick:
        args.scenes, args.seconds, args.grace = 2, 5.0, 5.0
        args.sustain_batches, args.sustain_seconds = [100], 3.0
    world = read_world(WORLD)
    load_start = load_avg()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "state").mkdir()
        t0 = time.perf_counter()
        proc, url = start_server(folder / "state", folder,
                                 args.profile.resolve() if args.profile else None)
        try:
            startup_s = time.perf_counter() - t0
            rss_up, _ = memory(proc.pid)
            live = live_load(url, proc.pid, world, args) if args.phase != "sustained" \
                else _no_live(rss_up)
            with Client(url, TOKEN, timeout=60.0) as kb:
                for scene in live.pop("scene_ids"):
                    kb.delete_scene(scene)
            sustain = [sustained(url, world, b, args.sustain_seconds, args.seed + 100 + b)
                       for b in args.sustain_batches] if args.phase != "live" else []
            rss_final, children_final = memory(proc.pid)
        finally:
            status = stop_server(proc)
    live["rss_mb"] = {"up": rss_up, **live["rss_mb"], "bench_end": rss_final}
    live["children_rss_mb"]["bench_end"] = children_final
    p99 = live["latency_ms"]["p99"]
    at_100 = next((s["events_per_s"] for s in sustain if s["batch"] == 100), None)
    aggregate = live["accepted_events_per_s"]
    targets = {
        # judged only on a run that offers 800 events/s; missed if fewer were accepted
        "p99_latency_le_50ms_at_800_events_per_s": None
        if args.scenes * args.rate < 800 or args.phase == "sustained"
        else p99 is not None and p99 <= 50 and aggregate >= 0.95 * 800,
        "sustained_ge_10000_events_per_s_batches_of_100": None if at_100 is None
        else at_100 >= 10_000,
        "rss_growth_le_10_percent": None if live["rss_growth"] is None
        else live["rss_growth"] <= 0.10,
        "events_lost_0": None if args.phase == "sustained" else live["events_lost"] == 0,
    }
    print(json.dumps({"bench": "service", "quick": args.quick, "phase": args.phase, **live,
                      "sustained": sustain, "targets": targets,
                      "server_startup_s": round(startup_s, 3), "server_exit": status,
                      "cpus": os.cpu_count(), "load_avg_1m": [load_start, load_avg()]}))


if __name__ == "__main__":
    main()
