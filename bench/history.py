"""Benchmark of the history store: how many snapshots a second it records into a file.

Records ``--snapshots`` snapshots (100,000 by default), each with ``--violations`` violations
(2 by default, SPEC §4 dicts), into a fresh SQLite file in a temporary folder, through
:meth:`kb_expect.runtime.history.HistoryStore.record` with the default batching, and closes the
store
(so the time includes the last commit). The violation dicts are built before the clock
starts: the figure is the store's cost, not the monitor's.

Run: ``python bench/history.py [--snapshots N] [--violations V] [--commit-every C]``; prints
one JSON line. Target: ``snapshots_per_s`` well over 20,000.

Where the figure does not hold: the violations are the same dicts at every snapshot, which
the store encodes once and stores once (a snapshot whose list equals the previous one's
stores no rows), so a stream whose violations change at every snapshot records more slowly;
the file lies in a temporary folder (usually a local disk or tmpfs) with
``synchronous=NORMAL``, so ``FULL`` (one fsync a commit) or a network file system costs far
more; and the figure leaves out the monitor that makes the snapshots.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

from kb_expect.runtime.history import HistoryStore


def make_violations(count: int) -> list[list[dict[str, Any]]]:
    """A small cycle of distinct violation lists, ``count`` violations each."""
    cycle = []
    for k in range(8):
        cycle.append([{"id": f"naive_physics:supported(cup_{k}_{j})", "source": "naive_physics",
                       "subjects": [f"cup_{k}_{j}", "table_1"],
                       "statement": f"cup_{k}_{j} is supported by table_1",
                       "normality": 0.25 * (j % 4), "evidence": "no support below the footprint",
                       "path": ["situation", "objects", f"supported(cup_{k}_{j})"]}
                      for j in range(count)])
    return cycle


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--snapshots", type=int, default=100_000)
    parser.add_argument("--violations", type=int, default=2)
    parser.add_argument("--commit-every", type=int, default=256)
    args = parser.parse_args()

    cycle = make_violations(args.violations)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "history.sqlite"
        t0 = time.perf_counter()
        store = HistoryStore(path, commit_every=args.commit_every)
        store.start_run("bench")
        for i in range(args.snapshots):
            store.record(i * 0.1, 0.5, cycle[i & 7])
        store.close()
        elapsed = time.perf_counter() - t0
        size = path.stat().st_size
    print(json.dumps({
        "bench": "history", "snapshots": args.snapshots,
        "violations_per_snapshot": args.violations, "commit_every": args.commit_every,
        "seconds": round(elapsed, 4), "snapshots_per_s": round(args.snapshots / elapsed),
        "bytes_per_snapshot": round(size / args.snapshots, 1),
    }))


if __name__ == "__main__":
    main()
