"""Signals and interruptions of ``kb-expect``: each ends the command cleanly, as the shell
expects.

SIGINT (Ctrl-C) exits with status 130, SIGTERM with 143 and SIGHUP with 129, without a
traceback and without a line. Each is turned into an exception in the main thread
(:class:`KeyboardInterrupt`, or :class:`Terminated` within :func:`signals_raise`), so
``with`` blocks and ``finally`` clauses run (worker processes are ended, sessions closed,
databases committed or rolled back) before the command exits; :func:`end_children` ends
any multiprocessing child still running then. :func:`interrupted_by` tells an exception
that clean-up code raised *while* an interruption unwound the command, which must not turn
the interruption into a bug report.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Iterator
from types import FrameType

__all__ = ["Terminated", "signals_raise", "end_children", "interrupted_by"]


class Terminated(BaseException):
    """Raised in the main thread by SIGTERM or SIGHUP while :func:`signals_raise` is on.

    A ``BaseException``, like :class:`KeyboardInterrupt` (which SIGINT raises), so that no
    ``except Exception`` on the way swallows it, while every ``with`` block and ``finally``
    clause on the way out still runs. ``status`` is the shell's convention, 128 + the
    signal's number.

    >>> Terminated(signal.SIGTERM).status
    143
    """

    def __init__(self, signum: int) -> None:
        super().__init__(f"terminated by {signal.Signals(signum).name}")
        self.status = 128 + signum


def _terminate(signum: int, frame: FrameType | None) -> None:
    raise Terminated(signum)


_TERMINATING = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGHUP")
                     if hasattr(signal, name))


@contextlib.contextmanager
def signals_raise() -> Iterator[None]:
    """SIGTERM and SIGHUP raise :class:`Terminated` in the main thread for the block (the
    handlers before are restored after it). SIGINT keeps Python's own handler, which
    raises :class:`KeyboardInterrupt` (and stays ignored when the shell started the
    command with SIGINT ignored, as for a background job). From another thread, where
    Python cannot install handlers, nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = {s: signal.signal(s, _terminate) for s in _TERMINATING}
    try:
        yield
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)


_GRACE_S = 2.0
"""Seconds a child is given by default to end after SIGTERM before it is killed."""

_KILLED_WAIT_S = 1.0
"""Seconds waited for a killed child to be reaped (SIGKILL cannot be caught: moments)."""

_POOL_THREADS_WAIT_S = 0.5
"""Seconds each process pool's manager thread is waited for at least, even once the grace
is spent (see :func:`end_children`)."""


def end_children(grace: float = _GRACE_S) -> None:
    """End every multiprocessing child of this process still running (SIGTERM, then
    SIGKILL after ``grace`` seconds): the worker of a projection source's projector, say,
    when the command is interrupted. The commands end their own workers on the way out;
    this is the last net under them."""
    mp = sys.modules.get("multiprocessing")
    if mp is None:
        return
    import time

    children = mp.active_children()
    for child in children:
        child.terminate()
    deadline = time.monotonic() + grace
    for child in children:
        child.join(max(0.0, deadline - time.monotonic()))
        if child.is_alive():
            child.kill()
            child.join(_KILLED_WAIT_S)
    # A process pool whose worker was ended notices it on its manager thread, which then
    # closes the pool's wake-up pipe. Python 3.11's exit hook for process pools writes to
    # that pipe without the pool's lock: if the two race, the exit prints "Exception
    # ignored ... Bad file descriptor" with a traceback. Let the manager threads finish
    # first (they end within moments of their workers).
    pools = sys.modules.get("concurrent.futures.process")
    for thread in list(getattr(pools, "_threads_wakeups", {}).keys()):
        thread.join(max(_POOL_THREADS_WAIT_S, deadline - time.monotonic()))


def interrupted_by(exc: BaseException) -> BaseException | None:
    """The interruption that ``exc`` was raised while handling, if any: a
    :class:`Terminated`, :class:`KeyboardInterrupt` or :class:`BrokenPipeError` in its
    chain of causes and contexts. Clean-up code that fails while a signal or a closed pipe
    unwinds the command is a consequence of the interruption (a bug of its own, to be
    fixed there, which ``--debug`` shows), and the command still ends as the interruption
    says.

    >>> try:
    ...     try:
    ...         raise KeyboardInterrupt
    ...     finally:
    ...         [].pop()
    ... except IndexError as exc:
    ...     type(interrupted_by(exc)).__name__
    'KeyboardInterrupt'
    """
    seen: set[int] = set()
    link = exc.__cause__ or exc.__context__
    while link is not None and id(link) not in seen:
        if isinstance(link, (Terminated, KeyboardInterrupt, BrokenPipeError)):
            return link
        seen.add(id(link))
        link = link.__cause__ or link.__context__
    return None
