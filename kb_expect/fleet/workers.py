"""Worker processes that never outlive the process that started them.

The framework's process pool (:mod:`kb_expect.fleet.process`: ``kb-expect batch
--executor process``, ``kb-expect project`` and the service's projection jobs) and the
projection source's background worker of the projector (through
:mod:`kb_expect.sources.projection.workers`) run their work in ``spawn`` worker
processes. A worker busy in a native call (a PyBullet
step) runs no Python code, so nothing in it notices that its parent is gone: when the
parent is killed (SIGKILL, or SIGTERM without a handler, as ``timeout`` sends it), the
worker keeps running at 100 % CPU with parent 1, and it keeps multiprocessing's resource
tracker alive too (the tracker ends when the last process holding its pipe ends).
:func:`worker_started` is called first thing in every worker and closes that hole:

* **Linux**: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (through :mod:`ctypes`) asks the kernel
  to kill the worker the moment its parent ends, however it ends; the worker then checks
  that the parent it was started by is still its parent (it may have ended before the
  ``prctl``) and exits if not. The kernel ties the request to the parent *thread* that
  started the worker: start workers from a thread that outlives them (the pools here are
  started and ended within one call, in one thread).
* **Elsewhere** (no ``prctl``), a daemon thread polls the parent's pid once a second
  and ends the worker when it changes, which works between Python bytecodes only (a long
  native call delays it).
* **SIGINT is ignored** in the worker: Ctrl-C on a terminal goes to the whole process group,
  and the parent decides what happens to its workers (it ends them); a worker that raised
  :class:`KeyboardInterrupt` would print its own traceback.

The resource tracker itself is started by multiprocessing (it is not one of these
workers); it ends by itself once the parent and every worker are gone.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys
import threading
import time

__all__ = ["worker_started", "die_with_parent"]

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def die_with_parent(parent: int) -> str:
    """Make this process end when process ``parent`` (its parent) ends; return how
    (``"prctl"`` or ``"poll"``). Exits at once when ``parent`` is already gone."""
    how = "poll"
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
            if libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0:
                how = "prctl"
        except (OSError, AttributeError):  # no libc to speak of: poll instead
            pass
    if os.getppid() != parent:  # the parent ended before the request took effect
        os._exit(1)
    if how == "poll":
        def watch() -> None:
            while os.getppid() == parent:
                time.sleep(1.0)
            os._exit(1)

        threading.Thread(target=watch, name="kb-expect:parent-watch", daemon=True).start()
    return how


def worker_started(parent: int) -> None:
    """Call first in a worker process started by process ``parent``: it dies with its
    parent and ignores SIGINT (see the module docstring)."""
    die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
