"""``--executor ray``: the work as Ray tasks, on a local Ray or on a running cluster.

The executor keeps the :mod:`executor contract <kb_expect.fleet.executor>` with Ray (the
extra ``cluster``: ``pip install 'kb-expect[cluster]'``; Ray is imported only when an
executor starts, through :func:`kb_expect.base.extras.require`).

Where the tasks run
-------------------
* **No address**: a local Ray is started for the run, with ``jobs`` processors, no
  dashboard, a 200 MB object store (:data:`OBJECT_STORE_BYTES`), on ``127.0.0.1``, its
  logs in a fresh temporary folder that is removed afterwards; it is shut down when the
  executor closes.
* ``address="auto"`` (a cluster started on this machine with ``ray start --head``), an
  address ``HOST:PORT`` or ``ray://HOST:10001`` (Ray Client): the tasks run on that
  cluster, on every processor it has, and the executor only disconnects at the end.
* If Ray is already initialised in this process (a program or a test that called
  :func:`ray.init` itself), the executor uses that and leaves it running.

What comes back
---------------
The items go to Ray in **chunks**: one task (``num_cpus=1``, ``max_retries=1`` =
:data:`RETRIES`, so Ray itself runs again a task whose worker process or node was lost)
runs the function on a few consecutive items, up to :data:`MAX_CHUNK`, and returns their
outcomes together. A Ray task costs some milliseconds of scheduling on top of its work,
and on two cores that showed: 400 projections of about 70 ms each, joined to a running
Ray, took 15.7-17.5 s in chunks of 8 against 17.0-20.0 s one a task, with the process pool
at 14.6-15.9 s (alternated runs). The chunk is small enough that every processor gets
:data:`TASKS_PER_WORKER` tasks or more, so a short run still spreads over all of them and
the last chunks do not leave processors idle for long; a run of a few items is one item a
task (:func:`chunk_size`).

At most two tasks per processor of the cluster are in flight at a time, so a fleet of
thousands does not fill the object store, and a closed run has little to cancel.
:func:`ray.wait` hands back each task as it finishes, and its items' outcomes are yielded
then; what the function raised is the item's :class:`~kb_expect.fleet.executor.Failed`
line. A chunk whose worker was lost twice (:class:`ray.exceptions.WorkerCrashedError`, a
node that died, ...) is split: each of its items runs again as a task of its own, so only
an item that loses its own task's worker twice more is a ``Failed`` with ``lost`` true,
and the items beside it are not. Closing the run early (an error, Ctrl-C) cancels every
task still in flight (``ray.cancel(force=True)``).

The workers' standard output is not copied to the driver's (``log_to_driver=False``): the
driver's standard output carries the results, and a world's PyBullet or a source must not
write into it.
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import tempfile
from collections import deque
from collections.abc import Callable, Generator, Sequence
from types import TracebackType
from typing import Any

from kb_expect.base.checks import check_int
from kb_expect.base.extras import require
from kb_expect.errors import InputError, SourceError
from kb_expect.fleet.executor import RETRIES, Done, Failed, Outcome, failure_text

__all__ = ["RayExecutor", "OBJECT_STORE_BYTES", "IN_FLIGHT_PER_CPU", "MAX_CHUNK",
           "TASKS_PER_WORKER", "chunk_size"]

OBJECT_STORE_BYTES = 200 * 1024 * 1024
"""The object store of a local Ray: the results are small JSON-able values."""

IN_FLIGHT_PER_CPU = 2
"""Tasks submitted and not yet finished, per processor of the cluster."""

MAX_CHUNK = 8
"""The most items one Ray task runs."""

TASKS_PER_WORKER = 25
"""The fewest tasks each processor gets when the items allow it (see :func:`chunk_size`)."""

_LOST = ("WorkerCrashedError", "NodeDiedError", "ObjectLostError", "OwnerDiedError",
         "LocalRayletDiedError", "OutOfMemoryError", "ActorDiedError")
"""The Ray exceptions that mean the task's worker (or its node) was lost, not that the
function failed."""


def chunk_size(items: int, workers: int) -> int:
    """How many items one task runs: as many as leave each of ``workers`` processors at
    least :data:`TASKS_PER_WORKER` tasks, between 1 and :data:`MAX_CHUNK`.

    >>> chunk_size(400, 2), chunk_size(20, 2), chunk_size(100_000, 64), chunk_size(0, 2)
    (8, 1, 8, 1)
    """
    return max(1, min(MAX_CHUNK, items // (max(1, workers) * TASKS_PER_WORKER)))


def _call(fn: Callable[[Any], Any], items: Sequence[Any]) -> list[tuple[str, Any]]:
    """The task: for each item, ``("done", fn(item))`` or ``("failed", "Type: message")``."""
    out: list[tuple[str, Any]] = []
    for item in items:
        try:
            out.append(("done", fn(item)))
        except BaseException as exc:  # noqa: BLE001 - a line for the item, never a traceback
            out.append(("failed", failure_text(exc)))
    return out


_remote: dict[str, Any] = {}


def _task(ray: Any) -> Any:
    """:func:`_call` as a Ray remote function (made once per process)."""
    if "call" not in _remote:
        _remote["call"] = ray.remote(num_cpus=1, max_retries=RETRIES)(_call)
    return _remote["call"]


def _check_address(address: str | None) -> str | None:
    if address is None:
        return None
    text = str(address).strip()
    if not text or "\x00" in text:
        raise InputError(f"must be 'auto', HOST:PORT or ray://HOST:PORT, got {address!r}",
                         field="--address")
    return text


def _stop_autoscaler(ray: Any) -> None:
    """Kill the autoscaler monitor of the local Ray this process started, before
    :func:`ray.shutdown`. ``ray.shutdown`` stops its processes one after another, each
    with ``SIGTERM`` and up to a second's wait before ``SIGKILL``; the monitor (a
    single-node Ray's autoscaler, with nothing to save) does not end on ``SIGTERM`` within
    that second, so the wait cost every run a second (measured: 1.01 s of the 1.40 s
    shutdown). Ray keeps its processes in a private table; if that table is not there (another
    Ray version), nothing is done and the shutdown is Ray's own."""
    node = getattr(getattr(getattr(ray, "_private", None), "worker", None), "_global_node", None)
    processes = getattr(node, "all_processes", None)
    if not isinstance(processes, dict):
        return
    for info in processes.get("monitor", ()):
        process = getattr(info, "process", None)
        with contextlib.suppress(Exception):
            if process is not None and process.poll() is None:
                process.kill()
                process.wait(timeout=5)


class RayExecutor:
    """Runs a function on many items as Ray tasks (see the module docstring).

    Parameters
    ----------
    jobs:
        The processors of a local Ray started for the run (ignored with ``address``, or
        when Ray is already initialised: the cluster's processors are used).
    address:
        A running cluster: ``"auto"``, ``"HOST:PORT"`` or ``"ray://HOST:PORT"``; ``None``
        starts a local Ray.
    chunk:
        Items per task; ``None`` (the default) chooses by :func:`chunk_size` for each run.
    """

    def __init__(self, jobs: int = 1, *, address: str | None = None,
                 chunk: int | None = None) -> None:
        self._chunk = None if chunk is None else check_int(chunk, "chunk", minimum=1)
        self._jobs = max(1, int(jobs))
        self._address = _check_address(address)
        self._ray: Any = None
        self._owned = False
        self._temp: str | None = None
        self._cpus = 0

    # -- the connection ----------------------------------------------------------------------
    def start(self) -> None:
        """Start or join Ray (see the module docstring); nothing if already done."""
        if self._ray is not None:
            return
        ray: Any = require("ray", "cluster")
        if not ray.is_initialized():
            os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
            options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                       "logging_level": logging.ERROR}
            if self._address is None:
                self._temp = tempfile.mkdtemp(prefix="kbray_")
                options.update(num_cpus=self._jobs, object_store_memory=OBJECT_STORE_BYTES,
                               _node_ip_address="127.0.0.1", _temp_dir=self._temp)
            else:
                options.pop("include_dashboard")  # the cluster's own setting
            try:
                ray.init(address=self._address, **options)
            except Exception as exc:  # no cluster there, or it cannot start here
                self._remove_temp()
                where = (f"the Ray cluster at {self._address}" if self._address
                         else "a local Ray")
                raise SourceError(f"cannot start or join {where}: "
                                  f"{failure_text(exc)}") from None
            self._owned = True
        self._ray = ray
        self._cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))

    @property
    def workers(self) -> int:
        """How many tasks may run at the same time: the cluster's processors (``jobs``
        until Ray is started)."""
        return self._cpus or self._jobs

    # -- the work ----------------------------------------------------------------------------
    def run(self, fn: Callable[[Any], Any], items: Sequence[Any]
            ) -> Generator[Outcome, None, None]:
        """One outcome per item, as each finishes (see :mod:`kb_expect.fleet.executor`).
        Closing the iterator early cancels the tasks in flight."""
        self.start()
        ray = self._ray
        task = _task(ray)
        errors = ray.exceptions
        lost_types = tuple(getattr(errors, name) for name in _LOST if hasattr(errors, name))
        fn_ref = ray.put(fn)  # sent once, not with every task
        window = IN_FLIGHT_PER_CPU * self.workers
        size = self._chunk or chunk_size(len(items), self.workers)
        # the work still to submit, as (first index, count); a lost chunk's items come
        # back to the front of it, one each
        todo = deque((k, min(size, len(items) - k)) for k in range(0, len(items), size))
        pending: dict[Any, tuple[int, int]] = {}
        try:
            while todo or pending:
                while todo and len(pending) < window:
                    first, count = todo.popleft()
                    pending[task.remote(fn_ref, items[first:first + count])] = (first, count)
                finished, _ = ray.wait(list(pending), num_returns=1)
                for ref in finished:
                    first, count = pending.pop(ref)
                    try:
                        results = ray.get(ref)
                    except lost_types as exc:
                        if count > 1:  # run each of them alone: only the culprit is lost
                            todo.extendleft((i, 1) for i in reversed(
                                range(first, first + count)))
                            continue
                        yield Failed(first, f"its Ray worker was lost {RETRIES + 1} times "
                                            f"while working on it ({type(exc).__name__})",
                                     lost=True)
                        continue
                    except errors.RayError as exc:
                        for i in range(first, first + count):
                            yield Failed(i, failure_text(exc))
                        continue
                    for i, (kind, value) in enumerate(results, first):
                        yield Done(i, value) if kind == "done" else Failed(i, value)
        finally:
            for ref in pending:
                with contextlib.suppress(Exception):
                    ray.cancel(ref, force=True)

    # -- the end -----------------------------------------------------------------------------
    def close(self) -> None:
        """Shut down the Ray this executor started (or disconnect from the cluster it
        joined); a Ray it found initialised is left running. Twice does nothing."""
        ray, self._ray = self._ray, None
        if ray is not None and self._owned:
            self._owned = False
            if self._address is None:
                _stop_autoscaler(ray)
            with contextlib.suppress(Exception):
                ray.shutdown()
        self._remove_temp()

    def _remove_temp(self) -> None:
        temp, self._temp = self._temp, None
        if temp is not None:
            shutil.rmtree(temp, ignore_errors=True)

    def __enter__(self) -> RayExecutor:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def __repr__(self) -> str:
        where = self._address or "local"
        return f"RayExecutor(jobs={self._jobs}, address={where!r})"
