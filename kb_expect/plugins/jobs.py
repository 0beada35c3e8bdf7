"""Kinds of long-running jobs that plug-ins contribute: the entry-point group ``kb_expect.jobs``.

The reasoning service runs work that takes longer than a request (``POST /project``: the
projection of many worlds) as *jobs*, but the service names no source: a package provides a
job kind through an entry point, the way it provides a knowledge source or a command
(:mod:`kb_expect.plugins.commands`). The entry point's name is the kind's name; it names a
class (or any callable taking no argument) whose instance is the kind::

    [project.entry-points."kb_expect.jobs"]
    project = "kb_expect.sources.projection.jobs:ProjectionJob"

The protocol, :class:`JobKind`, in full:

* ``check(params) -> params``: the cleaned parameters of one job (defaults filled in), or
  an :class:`~kb_expect.errors.InputError` naming the field (``worlds[2].entities[0].mass``,
  ``samples``). It runs in the request, so it must be quick and must refuse everything
  :meth:`~JobKind.run` would refuse for the job as a whole; what fails for one item of the
  job (a world that cannot be simulated) is that item's result instead.
* ``total(params) -> int``: how many results the job gives (a world each), for the
  progress ``done`` / ``total``.
* ``run(params, emit, cancelled)``: does the work, in a thread of the host's, and calls
  ``emit(result)`` once for each result (a JSON-ready dict), in the order they belong in;
  ``progress()`` is another callable it may call each time an item finishes, when results
  are kept in order and an item finishes before the ones ahead of it. It returns once the
  job is done, or soon after ``cancelled`` is set (:class:`Cancel`: it has ``fileno()``, so
  a kind that waits on pipes or processes waits on it too), having ended every process it
  started. What it raises fails the job with that message.
* The host fills in the parameters of :data:`RESERVED` itself, after ``check`` has refused
  them from a request: ``mesh_roots`` (the folders a world's meshes may come from: the
  service's ``--data``) and ``workers`` (the most worker processes one job may start).

The module the entry point names is imported when the host starts (``kb-expect serve``),
so it must import quickly and pull in no heavy library; it imports what its work needs
inside ``run``. A broken entry point (it cannot be imported, it is not callable, the call
raises, or the kind lacks one of the three methods) is a :class:`UserWarning` and is
skipped, never a crash of the host.

Examples
--------
>>> cancel = Cancel()
>>> cancel.is_set()
False
>>> cancel.set()
>>> cancel.is_set(), cancel.wait(0.0)
(True, True)
>>> cancel.close()
"""

from __future__ import annotations

import os
import threading
import warnings
from collections.abc import Callable, Iterable, Mapping
from importlib.metadata import EntryPoint
from typing import Any, Protocol, runtime_checkable

from kb_expect.plugins.entry import by_name

__all__ = ["JOBS_GROUP", "RESERVED", "Cancel", "Emit", "JobKind", "job_kinds"]

JOBS_GROUP = "kb_expect.jobs"
"""The entry-point group of the job kinds that plug-ins contribute."""

RESERVED = ("mesh_roots", "workers")
"""The parameters that the host sets and a request may not (see the module docstring)."""

Emit = Callable[[dict[str, Any]], None]
"""What a job hands each result to."""


class Cancel:
    """A job's cancel flag: a :class:`threading.Event` that can also be waited on as a file.

    :meth:`set` makes :meth:`fileno` readable, so a job waiting on its worker processes'
    pipes (``multiprocessing.connection.wait``, ``select``) wakes at once when it is
    cancelled. :meth:`close` frees the pipe once the job has ended.
    """

    def __init__(self) -> None:
        self._event = threading.Event()
        self._lock = threading.Lock()
        self._read, self._write = os.pipe()

    def set(self) -> None:
        """Cancel the job (again does nothing)."""
        with self._lock:
            if self._event.is_set():
                return
            self._event.set()
            if self._write >= 0:
                os.write(self._write, b"x")

    def is_set(self) -> bool:
        """Whether the job was cancelled."""
        return self._event.is_set()

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until the job is cancelled or ``timeout`` seconds have passed; whether it
        was cancelled."""
        return self._event.wait(timeout)

    def fileno(self) -> int:
        """A file descriptor that is readable once the job is cancelled."""
        return self._read

    def close(self) -> None:
        """Close the pipe (once the job no longer waits on it); closing twice does nothing."""
        with self._lock:
            for fd in (self._read, self._write):
                if fd >= 0:
                    os.close(fd)
            self._read = self._write = -1


@runtime_checkable
class JobKind(Protocol):
    """What a job kind provides (see the module docstring)."""

    def check(self, params: Mapping[str, Any]) -> dict[str, Any]:
        """The cleaned parameters, or InputError naming the field."""
        ...  # pragma: no cover

    def total(self, params: Mapping[str, Any]) -> int:
        """How many results the job gives."""
        ...  # pragma: no cover

    def run(self, params: Mapping[str, Any], emit: Emit, cancelled: Cancel,
            progress: Callable[[], None]) -> None:
        """Do the work: ``emit`` each result, ``progress()`` as each item finishes; return
        soon after ``cancelled`` is set, every process it started ended."""
        ...  # pragma: no cover


def _entry_points(eps: Iterable[EntryPoint] | None) -> list[EntryPoint]:
    """The entry points of :data:`JOBS_GROUP` (or ``eps``), one per name
    (:func:`kb_expect.plugins.entry.by_name`)."""
    return by_name(JOBS_GROUP, "kb-expect job kind", eps, stacklevel=4)


def _load(ep: EntryPoint) -> tuple[JobKind | None, str]:
    """The kind ``ep`` names, or ``None`` and what is wrong with it."""
    try:
        factory = ep.load()
    except Exception as exc:  # a broken plug-in must not take the host down
        return None, f"cannot be imported: {type(exc).__name__}: {exc}"
    if not callable(factory):
        return None, f"{ep.value} is not callable"
    try:
        kind = factory()
    except Exception as exc:
        return None, f"{ep.value}() raised {type(exc).__name__}: {exc}"
    missing = [m for m in ("check", "total", "run") if not callable(getattr(kind, m, None))]
    if missing:
        return None, f"{ep.value}() has no {', '.join(missing)} method"
    return kind, ""


def job_kinds(eps: Iterable[EntryPoint] | None = None) -> dict[str, JobKind]:
    """The installed job kinds by name (those of ``eps`` if given), each loaded now; each
    broken one is a :class:`UserWarning` and is left out (see the module docstring)."""
    kinds: dict[str, JobKind] = {}
    for ep in _entry_points(eps):
        kind, problem = _load(ep)
        if kind is None:
            warnings.warn(f"kb-expect job kind {ep.name!r} is skipped: {problem}",
                          stacklevel=2)
            continue
        kinds[ep.name] = kind
    return kinds
