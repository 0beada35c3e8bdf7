"""One input of ``kb-expect batch``, checked or replayed, as one result line.

:func:`run_job` is what a worker runs (in a process of the pool or as a Ray task): it
makes a :class:`~kb_expect.runtime.session.Session` for the input's world with the batch's
sources, and

* ``check``: generates and validates once (``kb-expect check``);
* ``replay``: feeds the input's log through the monitor on ``kb-expect replay``'s schedule
  (:func:`kb_expect.runtime.replay.indexed_validations`, ``--period``), nothing stored.
  The log is an events file or a ROS bag, read as ``kb-expect replay WORLD BAG --topics
  MAP`` reads it (:func:`kb_expect.io.bag.events_of`, with the input's topic map), so a
  bag gives the line of the events file it was recorded from;

and sums the run up as one line (a dict, written as one JSON line):

``id``, ``world`` (and ``events`` for a replay)
    the input (:class:`~kb_expect.fleet.inputs.BatchInput`);
``final_normality``
    the root's normality at the last validation (``null`` if unknown);
``lowest_normality``, ``lowest_t``
    the lowest the root went, and the stream time of the first validation at that value
    (for ``check``, the one validation's);
``validations``
    how many validations there were (1 for ``check``);
``violations``
    every expectation that was violated at some validation, in the order first seen (the
    worst first within a validation): ``id``, ``source``, ``statement``, ``normality``
    (the lowest it had), ``first`` (the time it was first listed) and ``duration``, the
    stream seconds it was violated: the sum of its intervals, each from the validation
    that first lists it to the next one that does not (or to the last validation, if it is
    still violated then), as :meth:`~kb_expect.runtime.history.HistoryStore.intervals`
    reads them; ``null`` for ``check``, which validates once and measures no time;

or, when the input fails (its world or log cannot be read, a line or a message of its
log is refused, a bag has no topic map or its map is bad, an events file is given one, the
``bags`` extra that reads bags is not installed), ``id``, ``world`` (``events``) and
``error``: one line naming the file and what is wrong.
A failing input never stops the batch. Nothing in a line depends on the machine, the
executor, the worker or the time it ran: the same input and settings give the same bytes.
"""

from __future__ import annotations

import contextlib
from collections.abc import Generator, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from kb_expect.errors import InputError, KbExpectError, MissingExtraError
from kb_expect.fleet.inputs import BatchInput

__all__ = ["Job", "run_job", "check_kind", "KINDS", "DIGITS"]

KINDS = ("check", "replay")
"""What ``kb-expect batch`` does with each input."""

DIGITS = 9
"""Decimals the durations are rounded to (a sum of time differences: ``0.3``, not
``0.30000000000000004``)."""


@dataclass(frozen=True, slots=True)
class Job:
    """One input and the batch's settings: what a worker needs, picklable."""

    kind: str
    input: BatchInput
    sources: tuple[str, ...] | None = None
    period: float = 0.0
    mesh_roots: tuple[str, ...] = ()


def _events(item: BatchInput, scene: Any, stack: contextlib.ExitStack) -> Iterable[Any]:
    """The checked events of the input's log, through :func:`kb_expect.io.bag.events_of`:
    an event stream, or a bag (:func:`kb_expect.io.bag.is_bag`) read with the input's
    topic map. Every refusal names the log (or the map) it is about."""
    from kb_expect.io.bag import events_of, is_bag
    from kb_expect.runtime.replay import replay_input

    if item.events is None:
        raise InputError("has no events to replay: give a manifest line with 'events', "
                         f"or put {Path(item.world).stem}.jsonl (or a bag) next to it",
                         file=item.world)
    path = replay_input(item.events, "events")
    if is_bag(path) and item.topics is None:
        raise InputError("is a bag and has no topic map (which topic carries what): "
                         "give its manifest line a 'topics', or batch replay "
                         "--topics MAP.yaml for every bag", file=str(path))
    # closed with the stack, which closes the reader inside (an events file, a bag)
    return stack.enter_context(contextlib.closing(
        _naming(events_of(path, scene, item.topics), path)))


def _naming(events: Iterator[Any], path: Path) -> Generator[Any, None, None]:
    """``events``, with an error that names no file located at ``path``, and a missing
    ``bags`` extra (``rosbags``, imported when the bag is first read) as the input's
    :class:`InputError` rather than a failure of the worker."""
    try:
        yield from events
    except MissingExtraError as exc:
        raise InputError(f"is a ROS bag, and reading it needs the bags extra: {exc}",
                         file=str(path)) from None
    except InputError as exc:
        if exc.file is not None:
            raise
        raise exc.located(file=str(path)) from None


def _check(session: Any) -> Iterator[Any]:
    yield session.validate()


def _replay(session: Any, job: Job, stack: contextlib.ExitStack) -> Iterator[Any]:
    from kb_expect.runtime.replay import check_period, indexed_validations

    period = check_period(job.period)
    events = _events(job.input, session.scene, stack)
    for _, snap in indexed_validations(session.monitor, events, period):
        yield snap


def _summary(snapshots: Iterable[Any], timed: bool) -> dict[str, Any]:
    """Final and lowest normality, and the violations with their durations."""
    final: float | None = None
    lowest: float | None = None
    lowest_t: float | None = None
    count = 0
    seen: dict[str, dict[str, Any]] = {}
    since: dict[str, float] = {}  # the violations listed now, and since when
    last_t = 0.0
    for snap in snapshots:
        count += 1
        last_t = snap.t
        final = snap.normality
        if final is not None and (lowest is None or final < lowest):
            lowest, lowest_t = final, snap.t
        listed = []
        for v in snap.violations:
            d = v.to_dict()
            listed.append(d["id"])
            entry = seen.get(d["id"])
            if entry is None:
                seen[d["id"]] = {"id": d["id"], "source": d["source"],
                                 "statement": d["statement"], "normality": d["normality"],
                                 "first": snap.t, "duration": 0.0 if timed else None}
            elif d["normality"] is not None and (entry["normality"] is None
                                                 or d["normality"] < entry["normality"]):
                entry["normality"] = d["normality"]
            if d["id"] not in since:
                since[d["id"]] = snap.t
        for ident in [i for i in since if i not in listed]:
            if timed:
                seen[ident]["duration"] += snap.t - since[ident]
            del since[ident]
    if timed:
        for ident, start in since.items():
            seen[ident]["duration"] += last_t - start
        for entry in seen.values():
            entry["duration"] = round(entry["duration"], DIGITS)
    return {"final_normality": final, "lowest_normality": lowest, "lowest_t": lowest_t,
            "validations": count, "violations": list(seen.values())}


def _error_text(exc: BaseException, item: BatchInput, kind: str) -> str:
    if isinstance(exc, InputError):
        return exc.render() if exc.file else f"{item.world}: {exc.render()}"
    if isinstance(exc, KbExpectError):
        return f"{item.world}: {exc}"
    from kb_expect.fleet.executor import failure_text

    doing = "checking" if kind == "check" else "replaying"
    return f"{item.world}: internal error while {doing} it: {failure_text(exc)}"


def check_kind(kind: str, field: str) -> str:
    """``kind``, one of :data:`KINDS`; anything else is an :class:`InputError` naming
    ``field``.

    >>> check_kind("replay", "COMMAND")
    'replay'
    """
    if kind not in KINDS:
        raise InputError(f"must be one of {', '.join(KINDS)}, got {kind!r}", field=field)
    return kind


def run_job(job: Job) -> dict[str, Any]:
    """The result line of one input (see the module docstring); never raises for a bad
    input: its line has ``error``."""
    from kb_expect.runtime.session import Session

    line = job.input.to_dict()
    try:
        check_kind(job.kind, "kind")
        with contextlib.ExitStack() as stack:
            session = stack.enter_context(
                Session(job.input.world, job.sources, mesh_roots=job.mesh_roots))
            snapshots = (_check(session) if job.kind == "check"
                         else _replay(session, job, stack))
            line.update(_summary(snapshots, timed=job.kind == "replay"))
    except Exception as exc:  # this input's line, and the batch goes on
        line["error"] = _error_text(exc, job.input, job.kind)
    return line
