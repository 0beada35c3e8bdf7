"""Worker processes that never outlive the process that started them: the projection's
``spawn`` workers (``kb-expect project``'s pool, the projector's background worker) call
:func:`worker_started` first thing.

The functions live in the framework, :mod:`kb_expect.fleet.workers` (the process pool of
``kb-expect batch`` needs the same guarantee), and are re-exported here under the names
the projection has always used; read that module for how they work (``PR_SET_PDEATHSIG``
on Linux, a polling thread elsewhere, SIGINT ignored).
"""

from __future__ import annotations

from kb_expect.fleet.workers import die_with_parent, worker_started

__all__ = ["worker_started", "die_with_parent"]
