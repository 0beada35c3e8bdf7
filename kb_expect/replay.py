"""``kb-expect replay``: an event stream through the monitor, into the history and out.

Validation happens after every line (``--period 0``), or whenever ``--period`` seconds of
stream time have passed since the last one; a line with only ``t`` always validates, and
the stream's end validates once more if anything came after the last validation. Each
validation is a JSON line on stdout, printed only after its snapshot is committed to the
history database, so every printed line is also stored (see :mod:`kb_expect.history`).
"""

from __future__ import annotations

import argparse
import gc
import json
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path

from .alerts import AlertRule
from .display import dumps, format_normality
from .errors import InputError
from .events import Event, read_events
from .history import HistoryStore
from .monitor import Monitor, Snapshot
from .progress import Progress

__all__ = ["replay", "validations"]



def parse_alert(text: str) -> AlertRule:
    """An alert rule from ``PATH=BELOW[:CLEAR]`` (``situation/geometry=0.5:0.7``).

    >>> parse_alert("situation=0.6")
    AlertRule(path=('situation',), below=0.6, clear_above=0.7)
    """
    path, sep, values = text.partition("=")
    below_text, _, clear_text = values.partition(":")
    try:
        below = float(below_text)
        clear = float(clear_text) if clear_text else min(1.0, below + 0.1)
    except ValueError:
        below = clear = float("nan")
    names = tuple(p for p in path.split("/") if p)
    try:
        if not sep or not names:
            raise InputError("no path")
        return AlertRule(names, round(below, 12), round(clear, 12))  # checks the numbers
    except InputError:
        raise InputError(f"expected PATH=BELOW[:CLEAR] with 0 <= BELOW <= CLEAR <= 1, got "
                         f"{text!r}", field="--alert") from None


def _count_lines(path: Path) -> int | None:
    try:
        with path.open("rb") as f:
            return sum(chunk.count(b"\n") for chunk in iter(lambda: f.read(1 << 20), b""))
    except OSError:
        return None


def replay(args: argparse.Namespace, *, json_lines: bool = True) -> int:
    """Run the replay described by the parsed command-line ``args``; return the status."""
    from .cli import _scene, _sources

    if not (args.period >= 0 and args.period == args.period and args.period != float("inf")):
        raise InputError(f"must be a finite number >= 0, got {args.period!r}", field="--period")
    events_path = Path(args.events)
    if not events_path.is_file():
        raise InputError("no such file", file=str(events_path))
    scene = _scene(args)
    sources = _sources(args)
    out = Path(args.out) if args.out else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    db = args.db or (str(out / "history.sqlite") if out is not None else ":memory:")

    pending: list[tuple[int, str]] = []   # lines waiting for their snapshot's commit
    committed = [-1]                       # the highest committed sequence number

    def release() -> None:
        ready = [line for seq, line in pending if seq <= committed[0]]
        if ready:
            pending[:] = [(seq, line) for seq, line in pending if seq > committed[0]]
            sys.stdout.write("".join(line + "\n" for line in ready))
            sys.stdout.flush()

    def emit(seqs: list[int]) -> None:
        # called from inside record(): the line of the record that triggered the commit is
        # queued just after, and released by validate() below
        committed[0] = max(committed[0], max(seqs))
        release()

    thresholds = gc.get_threshold()
    store = HistoryStore(db, commit_every=64, on_commit=emit)
    try:
        run = store.start_run(scene.name, resume=args.resume,
                              meta={"world": str(args.world), "events": str(events_path)})
        skip_until = store.last_time(run) if args.resume else None
        monitor = Monitor(scene, sources, history=store,
                          alerts=[parse_alert(a) for a in args.alert or ()])
        def validated(snap: Snapshot) -> None:
            seq = monitor.last_record
            line = dumps(snap.to_line()) if json_lines else (
                f"t={snap.t:g}  normality={format_normality(snap.normality)}  "
                f"violations={len(snap.violations)}")
            pending.append((seq, line))
            release()

        total = _count_lines(events_path)
        # The world, the sources and the pool live for the whole replay: keep them out of the
        # cyclic collector's scans, and collect young objects less often (restored below).
        monitor.expectations()  # generate now, so the expectations are frozen with the world
        gc.freeze()
        gc.set_threshold(50_000, thresholds[1], thresholds[2])
        with events_path.open(encoding="utf-8") as stream, \
                Progress(total, label="replay") as progress:
            update = progress.update

            def counted(events: Iterable[Event]) -> Iterator[Event]:
                for event in events:
                    update()
                    yield event

            for snap in validations(monitor, counted(read_events(
                    stream, scene, file=events_path, apply=False)), args.period,
                    resume_after=skip_until):
                validated(snap)
        store.flush()
        if out is not None:
            _write_outputs(out, store, run, scene.name, monitor)
    finally:
        store.close()
        gc.unfreeze()
        gc.set_threshold(*thresholds)
    return 0


def validations(monitor: Monitor, events: Iterable[Event], period: float, *,
                resume_after: float | None = None) -> Iterator[Snapshot]:
    """Feed ``events`` to ``monitor`` and validate as ``kb-expect replay --period`` does
    (see the module docstring), yielding each snapshot.

    Every event is fed. A validation follows the first event, then whenever ``period``
    seconds of stream time have passed since the last one (``0``: after every event), and
    after any line with only ``t``; the end validates once more if anything came after the
    last validation, or if nothing was validated at all. Events at or before
    ``resume_after`` (a resumed run's last stored time) are fed but not validated.
    """
    step = period * (1.0 - 1e-9)  # the period, less the rounding of t
    feed, validate = monitor.feed, monitor.validate
    last: float | None = None
    dirty = validated = False
    for event in events:
        feed(event)
        if resume_after is not None and event.t <= resume_after:
            continue  # already in the history: this run resumes after it
        dirty = True
        if last is None or event.t - last >= step or event.only_time:
            yield validate()
            last, dirty, validated = event.t, False, True
    if dirty or not validated and resume_after is None:
        yield validate()


def _write_outputs(out: Path, store: HistoryStore, run: int, world: str,
                   monitor: Monitor) -> None:
    from .display import check_report
    from .plots import plot_normality, write_normality_csv

    snapshots = store.snapshots(run)
    write_normality_csv(out / "normality.csv", snapshots)
    plot_normality(out / "normality.png", snapshots, store.intervals(run),
                   title=f"{world}: normality over time")
    final = monitor.snapshot
    if final is not None:
        (out / "tree_final.json").write_text(
            json.dumps(check_report(world, final.t, final.tree), indent=2, allow_nan=False)
            + "\n", encoding="utf-8")
