"""What a running service is told: where it listens, where it keeps its state, its limits.

A :class:`ServiceConfig` is checked when it is made, so a bad value is an
:class:`~kb_expect.errors.InputError` naming the option before anything listens. The
limits bound what one request (or all of them together) can make the server hold; each
has a documented default (:data:`DEFAULT_LIMITS`), and a request beyond one is answered
413 (a body or a batch too large) or 422 (a world too large, too many scenes) with an
error naming the limit and the option that raises it.

>>> config = ServiceConfig(state=Path("/tmp/kb-state"))
>>> config.host, config.port, config.limits.events
('127.0.0.1', 8765, 10000)
>>> ServiceConfig(state=Path("/tmp/kb-state"), port=0).port
0
>>> ServiceConfig(state=Path("/tmp/kb-state"), port=70000)
Traceback (most recent call last):
...
kb_expect.errors.InputError: --port: must be an integer in [0, 65535], got 70000
"""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass, field
from pathlib import Path

from kb_expect.errors import InputError

__all__ = ["ServiceLimits", "ServiceConfig", "DEFAULT_LIMITS", "is_loopback"]


@dataclass(frozen=True)
class ServiceLimits:
    """The bounds of what requests can make the server hold.

    Attributes
    ----------
    body:
        Bytes of one request body (default 8 MiB; ``--max-body``). Beyond: 413.
    events:
        Events in one ``POST /scenes/{id}/events`` (default 10,000; ``--max-events``).
        Beyond: 413.
    scenes:
        Scenes held at once (default 64; ``--max-scenes``). Beyond: 422.
    entities:
        Entities, regions and agents of one world (default 5,000; ``--max-entities``).
        Beyond: 422.
    jobs:
        Projection jobs queued or running (default 8; ``--max-jobs``). Beyond: 422.
    subscriber_queue:
        Messages waiting for one stream subscriber (default 256). A subscriber that falls
        that far behind is dropped, so a slow reader never holds a scene back; it can
        reconnect with ``Last-Event-ID`` and miss nothing.
    """

    body: int = 8 * 1024 * 1024
    events: int = 10_000
    scenes: int = 64
    entities: int = 5_000
    jobs: int = 8
    subscriber_queue: int = 256

    def __post_init__(self) -> None:
        for name, option in (("body", "--max-body"), ("events", "--max-events"),
                             ("scenes", "--max-scenes"), ("entities", "--max-entities"),
                             ("jobs", "--max-jobs"), ("subscriber_queue", "subscriber_queue")):
            value = getattr(self, name)
            if type(value) is not int or value < 1:
                raise InputError(f"must be an integer >= 1, got {value!r}", field=option)


DEFAULT_LIMITS = ServiceLimits()
"""The limits a service has unless told otherwise."""


def is_loopback(host: str) -> bool:
    """Whether ``host`` names the local machine only (``127.0.0.1``, ``::1``,
    ``localhost``), so that nobody else can reach a server bound to it.

    >>> is_loopback("127.0.0.1"), is_loopback("localhost"), is_loopback("0.0.0.0")
    (True, True, False)
    """
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:  # a host name: it may resolve to anything
        return False


@dataclass(frozen=True)
class ServiceConfig:
    """How one ``kb-expect serve`` runs.

    Attributes
    ----------
    state:
        The state folder: the journal (``journal.sqlite``) and, when no token is given,
        the token file it makes (``token``). Made if missing.
    host:
        The address to bind (default ``127.0.0.1``). Anything but a loopback address
        needs a token given explicitly (:func:`kb_expect.service.auth.load_token`).
    port:
        The TCP port (default 8765; 0: any free one).
    data:
        The one folder that worlds posted to the service may take mesh files from
        (``--data DIR``); ``None``: only the bundled worlds' meshes.
    token:
        The bearer token every request but ``GET /health`` and the dashboard's files must
        carry; ``None`` until :func:`kb_expect.service.auth.load_token` has found or made
        it.
    token_explicit:
        Whether the token was given (a file or ``KB_EXPECT_TOKEN``) rather than made.
    limits:
        :class:`ServiceLimits`.
    keepalive:
        Seconds between the keep-alive comments of an idle event stream (default 15).
    """

    state: Path
    host: str = "127.0.0.1"
    port: int = 8765
    data: Path | None = None
    token: str | None = None
    token_explicit: bool = False
    limits: ServiceLimits = field(default_factory=ServiceLimits)
    keepalive: float = 15.0

    def __post_init__(self) -> None:
        if type(self.port) is not int or not 0 <= self.port <= 65535:
            raise InputError(f"must be an integer in [0, 65535], got {self.port!r}",
                             field="--port")
        if not isinstance(self.host, str) or not self.host.strip():
            raise InputError("must be a host name or address", field="--host")
        if self.data is not None and not Path(self.data).is_dir():
            raise InputError(f"not a folder: {self.data}", field="--data")
        if not (isinstance(self.keepalive, int | float) and 0 < self.keepalive <= 3600):
            raise InputError(f"must be a number of seconds in (0, 3600], got "
                             f"{self.keepalive!r}", field="keepalive")
        if self.state.exists() and not self.state.is_dir():
            raise InputError(f"not a folder: {self.state}", field="--state")
