"""What an executor is: work items in, one outcome per item out, as they finish.

``kb-expect batch`` and ``kb-expect project`` hand many independent pieces of work (a world
to check, a log to replay, a world to project) to an **executor**, which runs a function on
each in parallel and streams back an :data:`Outcome` for every item the moment it
finishes, whatever order that is. Two executors keep this contract:

* :class:`~kb_expect.fleet.process.ProcessExecutor` (``--executor process``, the default):
  ``spawn`` worker processes on this machine (``--jobs``);
* :class:`~kb_expect.fleet.ray_executor.RayExecutor` (``--executor ray``): Ray tasks, on a
  local Ray it starts or on a running cluster (``--address``).

The contract, which the tests hold both to:

* The function is called as ``fn(item)`` in a worker; it and the items must be picklable
  (a module-level function of an importable module). Its return value is the item's
  :class:`Done`. Whatever it raises becomes the item's :class:`Failed` (``lost`` false),
  one line naming the exception, never a traceback: the other items go on.
* A worker **lost** in the middle of an item (killed, crashed in native code, its node
  gone) is replaced and the item is run once more (:data:`RETRIES`); lost again, the item
  is a :class:`Failed` with ``lost`` true. (Ray runs a few items a task: a task lost twice
  has each of its items run alone, with the same retry, so an item is reported lost only
  when its own task was, and its neighbours are not.)
* An executor given a **budget** (the process pool's ``budget``: wall-clock seconds an item
  may take) kills the worker of an item over it, replaces it, and reports the item as an
  :class:`OverBudget` (a kind of :class:`Failed`, so a caller that does not care treats
  it as one).
* Every worker the executor started has ended when :meth:`Executor.close` returns, and
  work not yet finished is cancelled; use an executor in a ``with`` block.

A function's result may depend only on its item, never on the worker that ran it or on the
order of the work, so :func:`in_order` (which holds outcomes back until those of every
earlier item are out) gives the same sequence, and the same bytes once written, for any
executor and any number of workers.

Examples
--------
>>> outcomes = [Done(1, "b"), Failed(2, "boom"), Done(0, "a")]
>>> [o.index for o in in_order(outcomes)]
[0, 1, 2]
"""

from __future__ import annotations

from collections.abc import Callable, Generator, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any, Protocol

from kb_expect.errors import InputError

__all__ = ["Done", "Failed", "OverBudget", "Outcome", "Executor", "in_order", "failure_text",
           "RETRIES", "EXECUTORS", "check_executor"]

RETRIES = 1
"""How many times an item whose worker was lost is run again before it is reported."""

EXECUTORS = ("process", "ray")
"""The names ``--executor`` takes."""


def check_executor(name: str, address: str | None) -> None:
    """Refuse an ``--executor`` that is not one of :data:`EXECUTORS`, and an ``--address``
    with any executor but Ray, naming the option.

    >>> check_executor("process", "auto")
    Traceback (most recent call last):
    ...
    kb_expect.errors.InputError: --address: is for --executor ray only (the process pool \
runs on this machine)
    """
    if name not in EXECUTORS:
        raise InputError(f"must be one of {', '.join(EXECUTORS)}, got {name!r}",
                         field="--executor")
    if address is not None and name != "ray":
        raise InputError("is for --executor ray only (the process pool runs on this "
                         "machine)", field="--address")


@dataclass(frozen=True, slots=True)
class Done:
    """Item ``index`` finished; ``value`` is what the function returned for it."""

    index: int
    value: Any


@dataclass(frozen=True, slots=True)
class Failed:
    """Item ``index`` failed: the function raised (``error`` names the exception), or its
    worker was lost more than :data:`RETRIES` times (``lost``).

    ``how`` says how a lost worker ended (``"signal SIGSEGV"``) when the executor knows it
    (the process pool does), for a caller that words its own line; ``error`` says it too,
    so ``how`` takes no part in comparing two failures.
    """

    index: int
    error: str
    lost: bool = False
    how: str = field(default="", compare=False)


@dataclass(frozen=True, slots=True)
class OverBudget(Failed):
    """Item ``index`` took longer than the executor's ``budget`` (seconds), so its worker
    was ended; it is not run again.

    >>> OverBudget(3, "it took longer than the budget of 2 s", budget=2.0).budget
    2.0
    """

    budget: float = 0.0


Outcome = Done | Failed
"""What became of one item."""


class Executor(Protocol):
    """Runs a function on many items in parallel (see the module docstring)."""

    @property
    def workers(self) -> int:
        """How many items may run at the same time."""

    def run(self, fn: Callable[[Any], Any], items: Sequence[Any]
            ) -> Generator[Outcome, None, None]:
        """One :data:`Outcome` per item of ``items``, as each finishes. Closing the
        iterator early cancels the items not yet finished."""

    def close(self) -> None:
        """End every worker this executor started; calling it again does nothing."""

    def __enter__(self) -> Executor: ...

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None: ...


def failure_text(exc: BaseException, limit: int = 300) -> str:
    """An exception as one line: ``Type: message``, the message's whitespace folded and cut
    to about ``limit`` characters.

    >>> failure_text(MemoryError("cannot\\n allocate"))
    'MemoryError: cannot allocate'
    """
    text = " ".join(str(exc).split())
    if len(text) > limit:
        text = f"{text[:limit - 60]} ... {text[-50:]}"
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def in_order(outcomes: Iterable[Outcome],
             done: Callable[[Outcome], None] | None = None) -> Iterator[Outcome]:
    """The ``outcomes`` (of items ``0 ... n-1``, in any order) in item order: each is held
    until every earlier item's is out. ``done``, if given, is called on each outcome as it
    arrives (a progress bar's update)."""
    held: dict[int, Outcome] = {}
    next_out = 0
    for outcome in outcomes:
        if done is not None:
            done(outcome)
        held[outcome.index] = outcome
        while next_out in held:
            yield held.pop(next_out)
            next_out += 1
    for index in sorted(held):  # only if indices were skipped: never for a full run
        yield held[index]
