"""Worker processes that never outlive the process that started them: the projector's
background ``spawn`` worker calls :func:`worker_started` first thing (``kb-expect
project``'s workers are those of :class:`kb_expect.fleet.process.ProcessExecutor`, which
calls it too).

The functions live in the framework, :mod:`kb_expect.fleet.workers` (the process pool of
``kb-expect batch`` and ``kb-expect project`` needs the same guarantee), and are
re-exported here under the names
the projection has always used; read that module for how they work (``PR_SET_PDEATHSIG``
on Linux, a polling thread elsewhere, SIGINT ignored).
"""

from __future__ import annotations

from kb_expect.fleet.workers import die_with_parent, worker_started

__all__ = ["worker_started", "die_with_parent"]
