"""Replaying an event stream through a session: into the history, and out as lines.

:func:`replay` is ``kb-expect replay`` as a library function (the command line only turns
its options into the parameters): it feeds an events file to a
:class:`~kb_expect.runtime.session.Session`, validates on the schedule below, records each
snapshot in a history database and writes each validation as a line. Its errors name the
command line's options (``--period``, ``--out``, ``--db``), which its parameters stand
for. :func:`validations` and :func:`indexed_validations` are the schedule alone, for any
iterable of events.

Validation happens after every line (``--period 0``), or whenever ``--period`` seconds of
stream time have passed since the last one; a line with only ``t`` always validates, and
the stream's end validates once more if anything came after the last validation. Each
validation is a JSON line on stdout, printed only after its snapshot is committed to the
history database, so every printed line is also stored (see :mod:`kb_expect.runtime.history`).

Resuming (``--resume``)
-----------------------
Each snapshot is stored with its event *line*: the 0-based index of the last event line fed
before it (blank lines are not counted), and with the alerts it raised or cleared, in the
same commit. ``--resume`` continues the latest run of the world in the database:

1. Every event is fed to the monitor again: the scene, and the sources that observe each
   event, need the whole stream. None is validated up to the last stored line, whatever
   the times (many lines may share one ``t``).
2. Just before the first line after it, the monitor validates once without storing or
   printing: its pool and the alarms of critical expectations are then what they were
   after the last stored snapshot. The threshold alerts that the run had raised and not
   cleared (their hysteresis) are restored from the stored alerts.
3. The schedule goes on as the run's would have: its last validation was at that line's
   time. The run's ``--period`` is kept in its ``meta``; resuming with another is refused.

So the lines a run killed by ``SIGKILL`` printed, followed by those its resume prints, are
byte for byte those of one uninterrupted run, and the database then holds the same
snapshots. A run that had finished prints nothing more; a database without a run of the
world starts a new one. A run stored before schema 3 has no lines: its resume falls back to
times, and takes every event at or before the last stored ``t`` as done.

One gap remains, and no ordering can close it: a line is printed right *after* the commit
that stores it, so a process killed between the two (most likely when whatever reads the
output has stopped reading, and the write blocks) has stored lines it never printed, and
the resume does not print them again. They are in the database
(:meth:`~kb_expect.runtime.history.HistoryStore.snapshots`).

Paths
-----
Every path is checked before anything is created, and every problem is one
:class:`~kb_expect.errors.InputError` (exit status 2): ``EVENTS`` missing, a folder or
unreadable names the file; a bad ``--out`` (an existing file, a folder that cannot be
created, a NUL, a name too long) or ``--db`` (a folder, a missing folder, a read-only file,
not a database, a newer schema) names the option. A folder made for ``--out`` is removed
again if the database cannot be opened.
"""

from __future__ import annotations

import gc
import itertools
import json
import math
import os
import sys
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import Any, TextIO

from kb_expect.base.files import (
    check_path_text,
    os_problem,
    output_folder,
    show_path,
    write_all,
)
from kb_expect.base.tolerances import DEFAULT_TOLERANCES
from kb_expect.errors import InputError
from kb_expect.io.bag import bag_events, check_bag, is_bag
from kb_expect.io.events import Event, read_events
from kb_expect.io.topics import TopicMap, read_topic_map
from kb_expect.runtime.alerts import AlertTracker
from kb_expect.runtime.history import HistoryStore, ResumePoint
from kb_expect.runtime.monitor import Monitor, Snapshot
from kb_expect.runtime.progress import Progress
from kb_expect.runtime.session import Session
from kb_expect.tree.display import dumps

__all__ = ["replay", "validations", "indexed_validations", "check_period", "events_file",
           "replay_input", "json_line"]


def _count_lines(path: Path) -> int | None:
    try:
        with path.open("rb") as f:
            return sum(chunk.count(b"\n") for chunk in iter(lambda: f.read(1 << 20), b""))
    except OSError:
        return None


# -- checking the command line -------------------------------------------------------------


def check_period(period: float) -> float:
    """``--period`` as given, if it is a finite number >= 0, else an
    :class:`~kb_expect.errors.InputError` naming the option.

    >>> check_period(0.5)
    0.5
    """
    if not (math.isfinite(period) and period >= 0):
        raise InputError(f"must be a finite number >= 0, got {period!r}", field="--period")
    return period


def _shown_file(path: Path) -> str:
    """``path`` as the ``file`` of an error: as given, unless it is very long."""
    text = str(path)
    return text if len(text) <= 120 else show_path(text)


def replay_input(text: str | os.PathLike[str], field: str = "EVENTS") -> Path:
    """What a replay reads, checked: a bag (told by its form,
    :func:`kb_expect.io.bag.is_bag`; :func:`kb_expect.io.bag.check_bag`), else an events
    file (:func:`events_file`). ``field`` names the option or key that gave it."""
    return check_bag(text, field) if is_bag(text) else events_file(text, field)


def events_file(text: str | os.PathLike[str], field: str = "EVENTS") -> Path:
    """The events file, checked: a regular file that can be opened for reading. Missing,
    a folder, a device or unreadable is one :class:`InputError` naming the file."""
    path = check_path_text(text, field)
    try:
        if path.is_dir():
            raise InputError("is a folder, not a file", file=_shown_file(path))
        if not path.exists():
            raise InputError("no such file", file=_shown_file(path))
        if not path.is_file():
            raise InputError("is not a regular file", file=_shown_file(path))
        with path.open("rb"):
            pass
    except InputError:
        raise
    except (OSError, ValueError) as exc:
        raise InputError(os_problem(exc), file=_shown_file(path)) from None
    return path


def _missing_folders(path: Path) -> list[Path]:
    """``path`` and those of its parents that do not exist yet, deepest first: what
    ``mkdir(parents=True)`` may create."""
    missing = []
    for p in (path, *path.parents):
        try:
            if p.exists():
                break
        except (OSError, ValueError):  # too long, say: it does not exist either
            pass
        missing.append(p)
    return missing


def _remove_folders(folders: Sequence[Path]) -> None:
    """Remove the ``folders`` (deepest first) that are there and empty: undo a ``mkdir``."""
    for p in folders:
        try:
            p.rmdir()
        except OSError:
            pass


def _open_outputs(out_text: str | os.PathLike[str] | None,
                  db_text: str | os.PathLike[str] | None,
                  on_commit: Callable[[list[int]], object]) -> tuple[Path | None, HistoryStore]:
    """The ``--out`` folder, created, and the history store, opened (``--db``; by default
    ``DIR/history.sqlite`` with ``--out``, else in memory). A problem with either is one
    :class:`InputError` naming the option, and leaves nothing created."""
    out = check_path_text(out_text, "--out") if out_text is not None else None
    made = _missing_folders(out) if out is not None else []
    try:
        if out is not None:
            output_folder(out, "--out")
        if db_text is not None:  # checked by the store, which names the option
            db, field = str(db_text), "--db"
        elif out is not None:
            db, field = str(out / "history.sqlite"), "--out"
        else:
            db, field = ":memory:", "--db"
        return out, HistoryStore(db, commit_every=64, on_commit=on_commit, field=field)
    except InputError:
        _remove_folders(made)
        raise


# -- resuming ------------------------------------------------------------------------------


def _raised_alerts(alerts: Iterable[Mapping[str, Any]]) -> set[str]:
    """The threshold alerts that stored ``alerts`` (in order) leave raised.

    >>> _raised_alerts([{"kind": "threshold", "state": "raised", "node": "situation"},
    ...                 {"kind": "critical", "state": "raised", "node": "g:door"},
    ...                 {"kind": "threshold", "state": "raised", "node": "situation/g"},
    ...                 {"kind": "threshold", "state": "cleared", "node": "situation"}])
    {'situation/g'}
    """
    raised: set[str] = set()
    for a in alerts:
        if a["kind"] == "threshold":
            if a["state"] == "raised":
                raised.add(a["node"])
            else:
                raised.discard(a["node"])
    return raised


def _start_run(store: HistoryStore, world: str, label: str, resume: bool, period: float,
               events: Path) -> tuple[int, ResumePoint | None]:
    """Begin a run, or resume the latest of ``world``: its id and where it stopped
    (``None``: from the beginning). ``label`` is the world as the caller named it."""
    run = store.start_run(world, resume=resume,
                          meta={"world": label, "events": str(events), "period": period})
    if not resume:
        return run, None
    recorded = store.meta(run).get("period")
    if isinstance(recorded, int | float) and recorded != period:
        raise InputError(f"the run being resumed (run {run}) validated with --period "
                         f"{recorded:g}; resume it with the same period, got {period:g}",
                         field="--period")
    return run, store.resume_point(run)


# -- printing ------------------------------------------------------------------------------


class _Printer:
    """Writes each snapshot's line once the commit that stores it is done (``on_commit``):
    every printed line is in the database.

    A line is staged just before its snapshot is recorded, so the commit that a record
    sets off writes that record's line too. The lines of one commit go out in *one*
    ``write`` system call when ``out`` has a file descriptor (the text layer would cut
    them into 8 KiB writes): a reader then gets all of a batch or none of it, and a
    ``SIGKILL`` cannot fall between two parts of a batch that is stored already. What
    remains is the moment between the commit and that call.
    """

    __slots__ = ("_out", "_fd", "_encoding", "_errors", "_pending")

    def __init__(self, out: TextIO) -> None:
        self._out = out
        try:
            self._fd: int | None = out.fileno()
        except (AttributeError, OSError, ValueError):  # a StringIO, say
            self._fd = None
        self._encoding = getattr(out, "encoding", None) or "utf-8"
        self._errors = getattr(out, "errors", None) or "strict"
        self._pending: list[str] = []

    def stage(self, line: str) -> None:
        """The line of the snapshot about to be recorded: printed at the next commit."""
        self._pending.append(line + "\n")

    def unstage(self) -> None:
        """Drop the line staged last: its record was refused. (If the record's commit went
        through and the write after it failed, nothing is pending any more.)"""
        if self._pending:
            self._pending.pop()

    def committed(self, seqs: list[int]) -> None:
        """``on_commit``: every staged line's snapshot is in this commit or an earlier one."""
        if self._pending:
            self._write()

    def _write(self) -> None:
        text = "".join(self._pending)
        self._pending.clear()
        out = self._out
        if self._fd is None:
            out.write(text)
            out.flush()
            return
        data = text.encode(self._encoding, self._errors)
        try:
            out.flush()  # whatever was written to the stream before goes first
            write_all(self._fd, data)
        except BrokenPipeError:
            raise  # the reader has gone: the command line ends quietly
        except OSError as exc:  # a full disk, say
            raise InputError(f"cannot be written: {os_problem(exc)}",
                             field="standard output") from None


class _Deferred:
    """The monitor's history during a replay: it keeps the arguments of the monitor's
    ``record`` until the replay knows the snapshot's event line and alerts, and records
    them then (a warm-up validation is never recorded)."""

    __slots__ = ("args",)

    def __init__(self) -> None:
        self.args: tuple[float, float | None, Sequence[Mapping[str, Any]]] | None = None

    def record(self, t: float, normality: float | None,
               violations: Sequence[Mapping[str, Any]]) -> None:
        self.args = (t, normality, violations)


# -- the command ---------------------------------------------------------------------------


def json_line(snap: Snapshot) -> str:
    """The SPEC §4 ``replay`` JSON line of a snapshot (without its line break): what
    :func:`replay` writes by default."""
    return dumps(snap.to_line())


def replay(session: Session, events: str | os.PathLike[str], *, period: float = 0.0,
           out: str | os.PathLike[str] | None = None, db: str | os.PathLike[str] | None = None,
           resume: bool = False, world: str | None = None,
           render: Callable[[Snapshot], str] = json_line, stream: TextIO | None = None,
           topics: TopicMap | str | os.PathLike[str] | None = None) -> int:
    """Replay the events file (or bag) ``events`` through ``session``, as ``kb-expect
    replay`` does; return the number of validations written.

    Parameters
    ----------
    session:
        The world and its sources. The replay feeds it and validates it; it neither makes
        nor closes it. While the replay runs, its monitor records into the replay's history
        (its own ``history`` is put back afterwards).
    events:
        The event stream, a JSON Lines file (SPEC §3), or a ROS bag (a ROS 2 bag folder,
        a ``.db3``, ``.mcap`` or ROS 1 ``.bag`` file: :func:`kb_expect.io.bag.is_bag`),
        whose events are those :func:`kb_expect.io.bag.bag_events` makes of it.
    period:
        Validate when this many seconds of stream time have passed since the last
        validation (0: after every line; see the module docstring).
    out:
        A folder to write ``normality.csv``, ``normality.png`` and ``tree_final.json``
        into (created if need be), and where the history goes by default.
    db:
        The history database (default: ``out/history.sqlite`` with ``out``, else in
        memory).
    resume:
        Continue the latest run of this world in the database (see the module docstring).
    world:
        The world as the caller named it, kept in the run's ``meta`` (default: the
        session's world file, or the world's name).
    render:
        A validation's line (default: :func:`json_line`).
    stream:
        Where the lines go (default: standard output); each is written once the commit
        that stores its snapshot is done.
    topics:
        For a bag: the topic map (:class:`~kb_expect.io.topics.TopicMap`, or its file;
        ``--topics``), required then and refused for an events file.
    """
    period = check_period(period)
    events_path = replay_input(events)
    bag = is_bag(events_path)
    topic_map = _topic_map(topics, bag, events_path)
    monitor = session.monitor
    scene = session.scene
    label = world if world is not None else \
        str(session.path) if session.path is not None else session.name
    printer = _Printer(sys.stdout if stream is None else stream)
    out_path, store = _open_outputs(out, db, printer.committed)
    thresholds = gc.get_threshold()
    history = monitor.history
    written = 0
    try:
        run, point = _start_run(store, scene.name, label, resume, period, events_path)
        deferred = _Deferred()
        monitor.history = deferred
        if point is not None:
            monitor.tracker = AlertTracker(monitor.tracker.rules,
                                           raised=_raised_alerts(store.alerts(run)))
        record, stage = store.record, printer.stage
        total = None if bag else _count_lines(events_path)
        # The world, the sources and the pool live for the whole replay: keep them out of the
        # cyclic collector's scans, and collect young objects less often (restored below).
        monitor.expectations()  # generate now, so the expectations are frozen with the world
        gc.freeze()
        gc.set_threshold(50_000, thresholds[1], thresholds[2])
        with ExitStack() as stack, Progress(total, label="replay") as progress:
            update = progress.update

            def counted(events: Iterable[Event]) -> Iterator[Event]:
                for event in events:
                    update()
                    yield event

            stream_events = bag_events(events_path, scene, topic_map) \
                if topic_map is not None else read_events(
                    stack.enter_context(events_path.open("rb")), scene, file=events_path)
            for line, snap in indexed_validations(monitor, counted(stream_events), period,
                                                  resume=point):
                assert deferred.args is not None
                t, normality, violations = deferred.args
                stage(render(snap))
                try:
                    record(t, normality, violations, line=line,
                           alerts=[a.to_dict() for a in snap.alerts] if snap.alerts else ())
                except BaseException:
                    printer.unstage()
                    raise
                written += 1
        store.flush()
        if out_path is not None:
            _write_outputs(out_path, store, run, scene.name, monitor)
    finally:
        monitor.history = history
        store.close()
        gc.unfreeze()
        gc.set_threshold(*thresholds)
    return written


def _topic_map(topics: TopicMap | str | os.PathLike[str] | None, bag: bool, events: Path
               ) -> TopicMap | None:
    """The topic map of a bag input, read and checked; ``None`` for an events file. A bag
    without one, or an events file with one, is an :class:`InputError` naming
    ``--topics``."""
    if not bag:
        if topics is not None:
            raise InputError(f"a topic map is for a bag input; {_shown_file(events)} is an "
                             "events file", field="--topics")
        return None
    if topics is None:
        raise InputError(f"{_shown_file(events)} is a bag: give its topic map (which topic "
                         "carries what)", field="--topics")
    return topics if isinstance(topics, TopicMap) else read_topic_map(topics)


def indexed_validations(monitor: Monitor, events: Iterable[Event], period: float, *,
                        resume: ResumePoint | None = None) -> Iterator[tuple[int, Snapshot]]:
    """Feed ``events`` to ``monitor`` and validate as ``kb-expect replay --period`` does
    (see the module docstring), yielding each snapshot with its event line: the 0-based
    index of the last event fed before it (``-1`` if none was).

    Every event is fed. A validation follows the first event, then whenever ``period``
    seconds of stream time have passed since the last one (``0``: after every event), and
    after any line with only ``t``; the end validates once more if anything came after the
    last validation, or if nothing was validated at all.

    With ``resume`` (where a stored run stopped), the events it covers are fed but not
    validated, and the first one after them is preceded by one validation that is not
    yielded (the pool and the alarms are then as they were after the stored run's last
    snapshot); from there the schedule goes on as if the stored run's validations had
    happened here. If no event comes after them, nothing is yielded.
    """
    step = period * (1.0 - DEFAULT_TOLERANCES.time_slack)  # less the rounding of t
    feed, validate = monitor.feed, monitor.validate
    numbered: Iterator[tuple[int, Event]] = enumerate(events)
    last: float | None = None
    dirty = validated = False
    index = -1
    if resume is not None:
        last, first = _feed_covered(feed, numbered, resume)
        if first is None:
            return  # the stored run had validated everything there is
        validate()  # the warm-up: not yielded, so neither stored nor printed
        validated = True
        numbered = itertools.chain((first,), numbered)
    for index, event in numbered:
        feed(event)
        dirty = True
        if last is None or event.t - last >= step or event.only_time:
            yield index, validate()
            last, dirty, validated = event.t, False, True
    if dirty or not validated:
        yield index, validate()


def _feed_covered(feed: Callable[[Event], None], numbered: Iterator[tuple[int, Event]],
                  resume: ResumePoint) -> tuple[float, tuple[int, Event] | None]:
    """Feed the events that ``resume`` covers; return the time of the stored run's last
    validation (its last covered event's), and the first event it does not cover, unfed
    (``None`` when the stream ends first)."""
    last = resume.t
    covers = resume.covers
    for index, event in numbered:
        if not covers(index, event.t):
            return last, (index, event)
        feed(event)
        last = event.t
    return last, None


def validations(monitor: Monitor, events: Iterable[Event], period: float, *,
                resume: ResumePoint | None = None) -> Iterator[Snapshot]:
    """The snapshots of :func:`indexed_validations`, without their event lines."""
    for _, snap in indexed_validations(monitor, events, period, resume=resume):
        yield snap


def _write_outputs(out: Path, store: HistoryStore, run: int, world: str,
                   monitor: Monitor) -> None:
    """``normality.csv``, ``normality.png`` (the whole run, from the database) and
    ``tree_final.json`` (the last tree; validated now if this process validated nothing,
    as when resuming a run that had finished) in ``out``."""
    from kb_expect.runtime.plots import plot_normality, write_normality_csv
    from kb_expect.tree.display import check_report

    snapshots = store.snapshots(run)
    intervals = store.intervals(run)
    final = monitor.snapshot or monitor.validate()  # the monitor's history is not the store
    try:
        write_normality_csv(out / "normality.csv", snapshots)
        plot_normality(out / "normality.png", snapshots, intervals,
                       title=f"{world}: normality over time")
        (out / "tree_final.json").write_text(
            json.dumps(check_report(world, final.t, final.tree), indent=2, allow_nan=False)
            + "\n", encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{show_path(out)}: cannot write the outputs: {os_problem(exc)}",
                         field="--out") from None
