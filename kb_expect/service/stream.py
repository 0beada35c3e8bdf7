"""A scene's live stream: Server-Sent Events of its snapshots and alerts.

``GET /scenes/{id}/stream`` answers ``text/event-stream``. After each validation of the
scene it sends::

    id: 7
    event: snapshot
    data: {"seq": 7, "t": 2.0, "normality": 0.71, "violations": [...]}

and one ``alert`` event for each alert that validation raised or cleared (``data``: the
alert's object, ``id``: the same sequence number). A comment line (``: keep-alive``) goes
out when nothing else has for ``keepalive`` seconds, so proxies and clients see the
connection is alive.

A client that reconnects with the header ``Last-Event-ID: N`` first gets every snapshot
after ``N`` from the journal, then the live ones, with no gap and no repeat: the stream
subscribes *before* it reads the journal and skips live snapshots it already sent.

Each subscriber has a bounded queue (:class:`StreamQueue`); the scene offers it each
snapshot without waiting. A subscriber that falls so far behind that its queue is full is
dropped (its stream ends); it reconnects with ``Last-Event-ID`` and misses nothing.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator, Callable, Mapping
from typing import Any

__all__ = ["StreamQueue", "sse_event", "event_stream", "last_event_id"]


def sse_event(kind: str, seq: int, data: Mapping[str, Any]) -> str:
    """One Server-Sent Event's text.

    >>> print(sse_event("snapshot", 3, {"seq": 3, "t": 1.0}), end="")
    id: 3
    event: snapshot
    data: {"seq":3,"t":1.0}
    <BLANKLINE>
    """
    text = json.dumps(data, separators=(",", ":"), allow_nan=False)
    return f"id: {seq}\nevent: {kind}\ndata: {text}\n\n"


def events_of(seq: int, line: Mapping[str, Any]) -> list[str]:
    """The events one snapshot makes: the snapshot, then each of its alerts."""
    out = [sse_event("snapshot", seq, line)]
    for alert in line.get("alerts") or ():
        out.append(sse_event("alert", seq, {"seq": seq, "t": line.get("t"), **alert}))
    return out


MAX_SEQ = 2**63 - 1
"""The largest sequence number (SQLite's INTEGER): a ``Last-Event-ID`` is bounded by it."""


def last_event_id(header: str | None) -> int:
    """The sequence number a ``Last-Event-ID`` header resumes after (0: from the start of
    the live stream, for no header or one that is no number).

    A number beyond the journal's 64-bit sequence numbers is taken as the largest one
    (the client has seen everything: it gets the snapshots to come, if ever any).

    >>> last_event_id("12"), last_event_id(None), last_event_id("x"), last_event_id("-3")
    (12, 0, 0, 0)
    >>> last_event_id("9" * 30) == MAX_SEQ
    True
    """
    if header is None:
        return 0
    try:
        value = int(header.strip())
    except ValueError:
        return 0
    return min(max(value, 0), MAX_SEQ)


class StreamQueue:
    """One subscriber's bounded queue of snapshots, fed from a scene's thread.

    Parameters
    ----------
    loop:
        The event loop the stream's response runs on.
    size:
        How many snapshots may wait; beyond, the subscriber is dropped.
    """

    def __init__(self, loop: asyncio.AbstractEventLoop, size: int) -> None:
        self._loop = loop
        self._queue: asyncio.Queue[tuple[int, dict[str, Any]] | None] = asyncio.Queue(size)
        self.dropped = False

    def offer(self, seq: int, line: Mapping[str, Any]) -> None:
        """Hand over snapshot ``seq`` (called on the scene's thread; never blocks)."""
        if not self.dropped:
            self._loop.call_soon_threadsafe(self._put, (seq, dict(line)))

    def _put(self, item: tuple[int, dict[str, Any]]) -> None:
        if self.dropped:
            return
        try:
            self._queue.put_nowait(item)
        except asyncio.QueueFull:
            self.dropped = True  # the reader is too slow: end its stream, it resumes
            self._queue.get_nowait()
            self._queue.put_nowait(None)

    async def get(self, timeout: float) -> tuple[int, dict[str, Any]] | None:
        """The next snapshot; ``None`` when dropped; :class:`TimeoutError` after
        ``timeout`` seconds of nothing."""
        return await asyncio.wait_for(self._queue.get(), timeout)


async def event_stream(queue: StreamQueue, after: int,
                       missed: Callable[[int], Any], keepalive: float,
                       done: Callable[[], None]) -> AsyncIterator[str]:
    """The text of one subscriber's stream.

    Parameters
    ----------
    queue:
        The subscriber's queue, already subscribed to the scene.
    after:
        The last sequence number the client has (``Last-Event-ID``; 0: none).
    missed:
        An awaitable-returning function of ``after``: the journal's snapshots after it, as
        ``(seq, line)`` pairs in order.
    keepalive:
        Seconds of silence before a keep-alive comment.
    done:
        Called when the stream ends (unsubscribes the queue).
    """
    sent = after
    try:
        yield ": stream of snapshots\n\n"
        if after > 0:
            for seq, line in await missed(after):
                if seq > sent:
                    for text in events_of(seq, line):
                        yield text
                    sent = seq
        while True:
            try:
                item = await queue.get(keepalive)
            except TimeoutError:
                yield ": keep-alive\n\n"
                continue
            if item is None:
                return  # dropped: the client reconnects with Last-Event-ID
            seq, line = item
            if seq <= sent:
                continue
            for text in events_of(seq, line):
                yield text
            sent = seq
    finally:
        done()
