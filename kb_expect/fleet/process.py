"""``--executor process``: a pool of ``spawn`` worker processes on this machine.

The pool keeps the :mod:`executor contract <kb_expect.fleet.executor>`. It keeps its own
workers instead of using a :class:`concurrent.futures.ProcessPoolExecutor` because it must
know which item each worker is on: a ``ProcessPoolExecutor`` breaks as a whole when one of
its workers dies and cannot say which item killed it, while here the lost worker's item,
and only it, is run once more in a fresh worker (then reported), and the others go on.

Each worker is a ``spawn`` process (nothing of the parent is inherited, so no PyBullet
client or open database is ever shared) with one pipe to the parent. It calls
:func:`~kb_expect.fleet.workers.worker_started` first (it dies with the parent however
the parent ends, and ignores SIGINT), says ``ready``, then takes one item at a time,
answering ``("done", value)`` or ``("failed", text)``. The parent ends every worker
(asked politely when idle, else SIGTERM, SIGKILL after :data:`GRACE` seconds) when the run
ends, is closed early, or raises.

Examples
--------
>>> import math
>>> with ProcessExecutor(2) as pool:
...     sorted((o.index, o.value) for o in pool.run(math.sqrt, [4.0, 9.0]))
[(0, 2.0), (1, 3.0)]
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
from collections import deque
from collections.abc import Callable, Generator, Sequence
from multiprocessing.connection import Connection, wait
from types import TracebackType
from typing import Any

from kb_expect.errors import SourceError
from kb_expect.fleet.executor import RETRIES, Done, Failed, Outcome, failure_text
from kb_expect.fleet.workers import worker_started

__all__ = ["ProcessExecutor", "GRACE", "WORKERS_PER_CPU"]

GRACE = 2.0
"""Seconds a worker is given to end after SIGTERM before it is killed."""

WORKERS_PER_CPU = 4
"""More workers than this many per processor are not started, whatever ``jobs`` says."""


def _serve(conn: Connection, parent: int) -> None:
    """A worker's life: die with the parent, say ``ready``, then answer each
    ``(fn, item)`` until ``None`` or the end of the pipe."""
    worker_started(parent)
    conn.send(("ready",))
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        fn, item = job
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


def _how(process: Any) -> str:
    """How a process ended, in a few words (``signal SIGKILL``, ``exit status 3``)."""
    process.join(GRACE)
    code = process.exitcode
    if code is not None and code < 0:
        try:
            return f"signal {signal.Signals(-code).name}"
        except ValueError:
            return f"signal {-code}"
    return f"exit status {code}"


class _Worker:
    """One ``spawn`` worker process, its pipe, and the item it is on (if any)."""

    def __init__(self, context: Any) -> None:
        self.conn, theirs = context.Pipe(duplex=True)
        self.process = context.Process(target=_serve, args=(theirs, os.getpid()),
                                       name="kb-expect:fleet", daemon=True)
        self.process.start()
        theirs.close()
        self.ready = False
        self.ended = False
        self.index: int | None = None

    def end(self, politely: bool = False) -> None:
        """End the process (asked first when ``politely`` and idle); twice does nothing."""
        if self.ended:
            return
        self.ended = True
        if politely and self.index is None:
            with contextlib.suppress(OSError, ValueError):
                self.conn.send(None)
            self.process.join(GRACE)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(GRACE)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(GRACE)
        self.conn.close()
        with contextlib.suppress(ValueError):
            self.process.close()


class ProcessExecutor:
    """Runs a function on many items in at most ``jobs`` ``spawn`` worker processes (see
    the module docstring).

    Parameters
    ----------
    jobs:
        Worker processes, at least 1; no more than :data:`WORKERS_PER_CPU` per processor
        and no more than there are items are started.
    """

    def __init__(self, jobs: int = 1) -> None:
        self._jobs = max(1, int(jobs))
        self._workers: list[_Worker] = []

    @property
    def workers(self) -> int:
        """How many items may run at the same time."""
        return min(self._jobs, WORKERS_PER_CPU * (os.cpu_count() or 1))

    def run(self, fn: Callable[[Any], Any], items: Sequence[Any]
            ) -> Generator[Outcome, None, None]:
        """One outcome per item, as each finishes (see :mod:`kb_expect.fleet.executor`).
        Every worker has ended when the iterator is exhausted, closed or interrupted."""
        context = multiprocessing.get_context("spawn")
        todo = deque(range(len(items)))
        lost = [0] * len(items)
        size = min(self.workers, len(items))
        workers = self._workers
        false_starts = 0
        try:
            while todo or any(w.index is not None for w in workers):
                busy = sum(w.index is not None for w in workers)
                while len(workers) < min(size, busy + len(todo)):
                    workers.append(_Worker(context))
                for w in workers:
                    if w.ready and w.index is None and todo:
                        w.index = todo.popleft()
                        w.conn.send((fn, items[w.index]))
                ready = set(wait([w.conn for w in workers]
                                 + [w.process.sentinel for w in workers]))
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
                            index, w.index = w.index, None
                            assert index is not None
                            yield (Done(index, message[1]) if message[0] == "done"
                                   else Failed(index, message[1]))
                            continue
                    elif w.process.sentinel not in ready:
                        continue
                    workers.remove(w)  # it died
                    how = _how(w.process)
                    w.end()
                    if w.index is not None:
                        lost[w.index] += 1
                        if lost[w.index] > RETRIES:
                            yield Failed(w.index, f"its worker process was lost {lost[w.index]} "
                                                  f"times while working on it ({how})",
                                         lost=True)
                        else:
                            todo.appendleft(w.index)  # once more, in a fresh worker
                    elif not w.ready:
                        false_starts += 1
                        if false_starts >= 3:
                            raise SourceError(f"cannot start a worker process: it ended "
                                              f"at once ({how})")
            for w in workers:
                w.end(politely=True)
        finally:
            self.close()

    def close(self) -> None:
        """End every worker (SIGTERM, SIGKILL after :data:`GRACE` s); twice does nothing."""
        workers, self._workers = self._workers, []
        for w in workers:
            if not w.ended and w.process.is_alive():
                w.process.terminate()
        for w in workers:
            w.end()

    def __enter__(self) -> ProcessExecutor:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"ProcessExecutor(jobs={self._jobs})"
