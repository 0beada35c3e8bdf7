"""``kb-expect serve``: the reasoning service over HTTP (SPEC §6).

The command's options make a :class:`~kb_expect.service.config.ServiceConfig`; the service
itself (FastAPI, uvicorn) is imported only when the command runs, so every other command
stays as light as it was. It exits 0 after SIGTERM or SIGINT (a clean stop:
:mod:`kb_expect.service.server`), 2 for a bad option or a refused binding (one ``error:``
line), 1 when it could not start listening.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from kb_expect.service.config import DEFAULT_LIMITS

__all__ = ["add_serve", "run_serve"]


def run_serve(args: argparse.Namespace) -> int:
    """Run the reasoning service (HTTP/JSON, a dashboard at /) until SIGTERM."""
    from kb_expect.service.config import ServiceConfig, ServiceLimits
    from kb_expect.service.server import serve

    limits = ServiceLimits(body=args.max_body, events=args.max_events, scenes=args.max_scenes,
                           entities=args.max_entities, jobs=args.max_jobs)
    config = ServiceConfig(state=Path(args.state), host=args.host, port=args.port,
                           data=Path(args.data) if args.data else None, limits=limits)
    return serve(config, Path(args.token_file) if args.token_file else None)


def add_serve(sub: Any) -> None:
    """``kb-expect serve``."""
    p = sub.add_parser("serve", help=run_serve.__doc__)
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default 127.0.0.1; another needs an explicit token)")
    p.add_argument("--port", type=int, default=8765, help="TCP port (default 8765)")
    p.add_argument("--state", default="kb-expect-state",
                   help="folder of the journal and the made token (default ./kb-expect-state)")
    p.add_argument("--data", help="the folder posted worlds may take mesh files from")
    p.add_argument("--token-file", help="the bearer token (its first line); else "
                                        "KB_EXPECT_TOKEN, else one is made in --state")
    d = DEFAULT_LIMITS
    p.add_argument("--max-body", type=int, default=d.body,
                   help=f"bytes of a request body (default {d.body})")
    p.add_argument("--max-events", type=int, default=d.events,
                   help=f"events in one request (default {d.events})")
    p.add_argument("--max-scenes", type=int, default=d.scenes,
                   help=f"scenes held at once (default {d.scenes})")
    p.add_argument("--max-entities", type=int, default=d.entities,
                   help=f"entities, regions and agents of a world (default {d.entities})")
    p.add_argument("--max-jobs", type=int, default=d.jobs,
                   help=f"projection jobs queued or running (default {d.jobs})")
    p.set_defaults(func=run_serve)
