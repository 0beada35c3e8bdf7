"""``--executor process``: a pool of ``spawn`` worker processes on this machine.

The pool keeps the :mod:`executor contract <kb_expect.fleet.executor>`. It keeps its own
workers instead of using a :class:`concurrent.futures.ProcessPoolExecutor` because it must
know which item each worker is on: a ``ProcessPoolExecutor`` breaks as a whole when one of
its workers dies, cannot say which item killed it and cannot kill one worker, while here
the lost worker's item, and only it, is run once more in a fresh worker (then reported),
a worker over its item's budget is killed and replaced, and the others go on.

Each worker is a ``spawn`` process (nothing of the parent is inherited, so no PyBullet
client or open database is ever shared) with one pipe to the parent. It calls
:func:`~kb_expect.fleet.workers.worker_started` first (it dies with the parent however
the parent ends, and ignores SIGINT), runs the pool's ``warm_up`` if it has one (an import
of PyBullet, say, so that a budget counts only an item's own work), says ``ready``, then
takes one item at a time, answering ``("done", value)`` or ``("failed", text)``. The
function travels with a worker's first item only. The parent ends every worker (asked
politely when idle, else SIGTERM, SIGKILL after :data:`GRACE` seconds) when the run ends,
is stopped, is closed early, or raises.

What the pool's keywords change, for callers that need more than the contract (the
projection's ``kb-expect project`` and its service jobs):

* ``retries``: how many times a lost worker's item is run again (:data:`~kb_expect.fleet.
  executor.RETRIES` by default; 0 reports it at once);
* ``budget``: wall-clock seconds an item may take from the moment its worker got it; a
  worker over it is killed (a worker busy in native code cannot notice anything itself)
  and replaced, and the item is an :class:`~kb_expect.fleet.executor.OverBudget`, not run
  again;
* :meth:`ProcessExecutor.run`'s ``stop``: anything :func:`multiprocessing.connection.wait`
  waits on; once it is readable, every worker is ended and no more outcomes come.

Examples
--------
>>> import math
>>> with ProcessExecutor(2) as pool:
...     sorted((o.index, o.value) for o in pool.run(math.sqrt, [4.0, 9.0]))
[(0, 2.0), (1, 3.0)]

A worker that ends in the middle of its item (here the item is the exit status it ends
with) is lost; with ``retries=0`` it is reported at once. An item over the budget has its
worker killed:

>>> import os, time
>>> with ProcessExecutor(1, retries=0) as pool:
...     [(o.index, o.lost, o.error) for o in pool.run(os._exit, [3])]
[(0, True, 'its worker process was lost once while working on it (exit status 3)')]
>>> with ProcessExecutor(1, budget=0.5) as pool:
...     [(type(o).__name__, o.index) for o in pool.run(time.sleep, [60.0])]
[('OverBudget', 0)]
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import time
from collections import deque
from collections.abc import Callable, Generator, Sequence
from multiprocessing.connection import Connection, wait
from types import TracebackType
from typing import Any

from kb_expect.base.checks import check_int, check_number
from kb_expect.errors import SourceError
from kb_expect.fleet.executor import RETRIES, Done, Failed, Outcome, OverBudget, failure_text
from kb_expect.fleet.workers import worker_started

__all__ = ["ProcessExecutor", "GRACE", "WORKERS_PER_CPU"]

GRACE = 2.0
"""Seconds a worker is given to end after SIGTERM before it is killed."""

WORKERS_PER_CPU = 4
"""More workers than this many per processor are not started, whatever ``jobs`` says."""


def _serve(conn: Connection, parent: int, warm_up: Callable[[], Any] | None) -> None:
    """A worker's life: die with the parent, warm up, say ``ready``, then answer each
    ``(fn, item)`` (``fn`` ``None`` after the first: the last one again) until ``None`` or
    the end of the pipe."""
    worker_started(parent)
    if warm_up is not None:
        with contextlib.suppress(Exception):  # the items meet the trouble again, and say it
            warm_up()
    conn.send(("ready",))
    fn: Callable[[Any], Any] | None = None
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        given, item = job
        fn = given if given is not None else fn
        assert fn is not None
        try:
            reply: tuple[str, Any] = ("done", fn(item))
        except BaseException as exc:  # anything at all: this item's line, not a traceback
            reply = ("failed", failure_text(exc))
        try:
            conn.send(reply)
        except (OSError, ValueError):  # the parent is gone
            return
        except Exception as exc:  # the value cannot be pickled: say so instead
            conn.send(("failed", f"the result cannot be sent back: {failure_text(exc)}"))


class _Worker:
    """One ``spawn`` worker process, its pipe, and the item it is on (if any) since when."""

    def __init__(self, context: Any, name: str, warm_up: Callable[[], Any] | None) -> None:
        self.conn, theirs = context.Pipe(duplex=True)
        self.process = context.Process(target=_serve, args=(theirs, os.getpid(), warm_up),
                                       name=name, daemon=True)
        self.process.start()
        theirs.close()
        self.ready = False
        self.ended = False
        self.has_fn = False
        self.index: int | None = None
        self.since = 0.0

    def give(self, index: int, fn: Callable[[Any], Any], item: Any) -> None:
        """Send item ``index`` (and ``fn``, the first time) and start its clock."""
        self.conn.send((None if self.has_fn else fn, item))
        self.has_fn = True
        self.index, self.since = index, time.monotonic()

    def how(self) -> str:
        """How the process ended, in a few words (``signal SIGKILL``, ``exit status 3``)."""
        self.process.join(GRACE)
        code = self.process.exitcode
        if code is not None and code < 0:
            try:
                return f"signal {signal.Signals(-code).name}"
            except ValueError:
                return f"signal {-code}"
        return f"exit status {code}"


def _end(workers: Sequence[_Worker], *, politely: bool = False) -> None:
    """End every worker, all at the same time: idle ones asked to stop when ``politely``,
    the rest (and those that do not stop) sent SIGTERM, then SIGKILL after :data:`GRACE`
    seconds. Ending a worker twice does nothing."""
    workers = [w for w in workers if not w.ended]
    if politely:
        for w in workers:
            if w.index is None:
                with contextlib.suppress(OSError, ValueError):
                    w.conn.send(None)
        deadline = time.monotonic() + GRACE
        for w in workers:
            if w.index is None:
                w.process.join(max(0.0, deadline - time.monotonic()))
    for w in workers:
        if w.process.is_alive():
            w.process.terminate()
    deadline = time.monotonic() + GRACE
    for w in workers:
        w.process.join(max(0.0, deadline - time.monotonic()))
        if w.process.is_alive():
            w.process.kill()
            w.process.join(GRACE)
        w.conn.close()
        with contextlib.suppress(ValueError):  # still running after SIGKILL: left to init
            w.process.close()
        w.ended = True


def _lost_text(times: int, how: str) -> str:
    """Why an item lost its worker ``times`` times is reported."""
    count = "once" if times == 1 else f"{times} times"
    return f"its worker process was lost {count} while working on it ({how})"


class ProcessExecutor:
    """Runs a function on many items in at most ``jobs`` ``spawn`` worker processes (see
    the module docstring).

    Parameters
    ----------
    jobs:
        Worker processes, at least 1; no more than :data:`WORKERS_PER_CPU` per processor
        and no more than there are items are started.
    retries:
        How many times an item whose worker was lost is run again in a fresh worker before
        it is a :class:`~kb_expect.fleet.executor.Failed` with ``lost`` true (0: at once).
    budget:
        Wall-clock seconds one item may take in its worker, ``None`` for no limit; the
        worker of an item over it is killed and replaced, and the item is an
        :class:`~kb_expect.fleet.executor.OverBudget`.
    warm_up:
        A picklable function of no arguments each worker calls before it says it is ready
        (what it raises is ignored: the items meet the same trouble and report it).
    name:
        The worker processes' name (what :func:`multiprocessing.active_children` shows).
    purpose:
        What the workers are for, in the error raised when none can start (``"the
        projection"``).

    Raises
    ------
    kb_expect.errors.InputError
        ``budget`` is not a positive number, or ``retries`` not a whole number of at
        least 0 (the field named ``budget`` or ``retries``).
    """

    def __init__(self, jobs: int = 1, *, retries: int = RETRIES, budget: float | None = None,
                 warm_up: Callable[[], Any] | None = None, name: str = "kb-expect:fleet",
                 purpose: str = "") -> None:
        self._jobs = max(1, int(jobs))
        self._retries = check_int(retries, "retries", minimum=0)
        self._budget = None if budget is None else check_number(budget, "budget",
                                                                positive=True)
        self._warm_up = warm_up
        self._name = name
        self._purpose = purpose
        self._workers: list[_Worker] = []

    @property
    def workers(self) -> int:
        """How many items may run at the same time."""
        return min(self._jobs, WORKERS_PER_CPU * (os.cpu_count() or 1))

    def run(self, fn: Callable[[Any], Any], items: Sequence[Any], *, stop: Any = None
            ) -> Generator[Outcome, None, None]:
        """One outcome per item, as each finishes (see :mod:`kb_expect.fleet.executor`).
        Every worker has ended when the iterator is exhausted, closed or interrupted, or
        once ``stop`` (anything with a ``fileno()``) is readable: then no more outcomes
        come."""
        context = multiprocessing.get_context("spawn")
        todo = deque(range(len(items)))
        lost = [0] * len(items)
        size = min(self.workers, len(items))
        budget = self._budget
        workers = self._workers
        false_starts = 0
        try:
            while todo or any(w.index is not None for w in workers):
                busy = sum(w.index is not None for w in workers)
                while len(workers) < min(size, busy + len(todo)):
                    workers.append(_Worker(context, self._name, self._warm_up))
                for w in workers:
                    if w.ready and w.index is None and todo:
                        index = todo.popleft()
                        w.give(index, fn, items[index])
                left = ([w.since + budget - time.monotonic() for w in workers
                         if w.index is not None] if budget is not None else [])
                ready = set(wait([w.conn for w in workers]
                                 + [w.process.sentinel for w in workers]
                                 + ([stop] if stop is not None else []),
                                 max(0.0, min(left)) if left else None))
                if stop is not None and stop in ready:
                    return  # the finally below ends every worker
                for w in list(workers):
                    if w.conn in ready:
                        try:
                            message = w.conn.recv()
                        except (EOFError, OSError):  # it died: below
                            pass
                        else:
                            if message[0] == "ready":
                                w.ready, false_starts = True, 0
                                continue
                            finished, w.index = w.index, None
                            assert finished is not None
                            yield (Done(finished, message[1]) if message[0] == "done"
                                   else Failed(finished, message[1]))
                            continue
                    elif w.process.sentinel not in ready:
                        continue
                    workers.remove(w)  # it died
                    how = w.how()
                    _end([w])
                    if w.index is not None:
                        lost[w.index] += 1
                        if lost[w.index] > self._retries:
                            yield Failed(w.index, _lost_text(lost[w.index], how), lost=True,
                                         how=how)
                        else:
                            todo.appendleft(w.index)  # once more, in a fresh worker
                    elif not w.ready:
                        false_starts += 1
                        if false_starts >= 3:
                            purpose = f" for {self._purpose}" if self._purpose else ""
                            raise SourceError(f"cannot start a worker process{purpose}: "
                                              f"it ended at once ({how})")
                if budget is not None:
                    now = time.monotonic()
                    for w in list(workers):
                        if w.index is not None and now - w.since >= budget:
                            workers.remove(w)
                            _end([w])
                            yield OverBudget(w.index, f"it took longer than the budget of "
                                             f"{budget:g} s, so its worker was ended",
                                             budget=budget)
            _end(workers, politely=True)
        finally:
            self.close()

    def close(self) -> None:
        """End every worker (SIGTERM, SIGKILL after :data:`GRACE` s); twice does nothing."""
        workers, self._workers = self._workers, []
        _end(workers)

    def __enter__(self) -> ProcessExecutor:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"ProcessExecutor(jobs={self._jobs})"
