"""Running the service: uvicorn, the signals, and a clean end.

:func:`serve` finds or makes the token (:func:`kb_expect.service.auth.load_token`), refuses
to bind beyond the local machine without an explicit one, makes the application, and runs
it under uvicorn until SIGTERM or SIGINT. Then it stops accepting connections, lets the
requests in flight finish (what was acknowledged was journaled before it was answered),
gives open event streams :data:`GRACE` seconds, closes every scene's sources and the
journal, and returns 0: a clean stop is how a service ends, so ``kb-expect serve`` exits 0
on SIGTERM, not the 143 of the other commands.
"""

from __future__ import annotations

import contextlib
import signal
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from kb_expect.service.auth import check_binding, load_token
from kb_expect.service.config import ServiceConfig

__all__ = ["serve", "GRACE", "SWITCH_INTERVAL"]

GRACE = 3.0
"""Seconds the open connections (event streams) get to end after a stop is asked."""

SWITCH_INTERVAL = 0.001
"""Seconds a thread may hold the interpreter lock while another waits for it
(:func:`sys.setswitchinterval`; Python's default is 0.005).

A request crosses three threads (the event loop, the scene's thread, its sources' watch),
and each handoff lands on a thread that may have to wait for the lock while another one
computes: with the default, up to 5 ms for every crossing. ``bench/service.py --phase
sustained`` (one scene, batches of 100, four runs each, alternated): 11,098-11,818
events/s and a POST p50 of 7.4-8.1 ms with 1 ms, against 9,375-11,098 and 8.2-9.8 ms with
the default."""


def _server_class(ready: str) -> Any:
    import uvicorn

    class Server(uvicorn.Server):  # type: ignore[misc]
        """uvicorn's server, whose signal handling ends the run and nothing more (uvicorn
        raises the caught signal again after shutting down, which would make the command
        line end with 143), and which says ``ready`` on standard error once it listens: a
        SIGTERM after that line is a clean end (exit 0), never the default action."""

        async def startup(self, sockets: Any = None) -> None:
            await super().startup(sockets=sockets)
            if self.started:
                print(ready, file=sys.stderr, flush=True)

        @contextlib.contextmanager
        def capture_signals(self) -> Iterator[None]:
            wanted = (signal.SIGINT, signal.SIGTERM)
            before = {s: signal.signal(s, self.handle_exit) for s in wanted}
            try:
                yield
            finally:
                for s, handler in before.items():
                    signal.signal(s, handler)

    return Server


def serve(config: ServiceConfig, token_file: Path | None = None) -> int:
    """Run the service of ``config`` until stopped; the exit status (0).

    ``config.token`` is ignored: the token comes from ``token_file``, ``KB_EXPECT_TOKEN``
    or the state folder (:func:`~kb_expect.service.auth.load_token`). Raises
    :class:`~kb_expect.errors.InputError` for a bad option or a refused binding, before
    anything listens.
    """
    import dataclasses

    import uvicorn

    from kb_expect.service.app import create_app

    token, explicit, written = load_token(config.state, token_file)
    check_binding(config.host, explicit)
    config = dataclasses.replace(config, token=token, token_explicit=explicit)
    app = create_app(config)
    where = f"token in {written}" if written is not None else \
        ("token from --token-file" if token_file is not None else "token from KB_EXPECT_TOKEN")
    ready = (f"kb-expect serve: http://{config.host}:{config.port}/ ({where}; state in "
             f"{config.state})")
    uv = uvicorn.Config(app, host=config.host, port=config.port, log_level="warning",
                        timeout_graceful_shutdown=int(GRACE), lifespan="on",
                        access_log=False, server_header=False)
    server = _server_class(ready)(uv)
    _tune_garbage_collector()
    sys.setswitchinterval(SWITCH_INTERVAL)
    server.run()
    if not server.started:  # the port was taken, the lifespan failed: uvicorn said why
        return 1
    return 0


def _tune_garbage_collector() -> None:
    """Tune Python's cyclic garbage collector for a long-running service.

    What was loaded at start-up (the modules, the application) is frozen out of the
    collections (:func:`gc.freeze`). The youngest generation is then collected every 20,000
    allocations instead of 700, the middle one after 20 of those instead of 10, and the
    oldest after 50 of the middle one's instead of 10.

    A service that validates thousands of events a second allocates many short-lived
    objects, and with the defaults every collection of the older generations walks every
    long-lived object again: the scenes' graphs, the sources' models, the pools.
    ``bench/service.py``, one scene in batches of 1,000: 17,389-20,496 events/s with the
    defaults, 21,355-24,313 with this.
    """
    import gc

    gc.freeze()
    gc.set_threshold(20_000, 20, 50)
