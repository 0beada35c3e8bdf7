"""The Python client of the reasoning service (``kb-expect serve``, SPEC §6).

A robot, a notebook or a test talks to a running service through :class:`Client`: it
creates scenes, posts what it perceives in batches, asks which expectations hold, reads the
history and follows the live stream of snapshots. Every answer is the JSON of SPEC §6 as
plain Python data, the same as the command line prints; every refusal is a
:class:`~kb_expect.errors.ServiceError` carrying the HTTP status and the service's own
``error`` text.

The client knows only the HTTP contract: it imports nothing of kb-expect but its errors and
version, so a robot can install it (``pip install 'kb-expect[client]'``, which brings httpx)
without the reasoning stack. httpx is imported when the first :class:`Client` is made, so
``import kb_expect`` never needs it.

Examples
--------
With a service running (``kb-expect serve``, which prints where it wrote its token):

>>> from kb_expect.client import Client

.. code-block:: python

    with Client("http://127.0.0.1:8765", token="...") as kb:
        scene = kb.create_scene("worlds/breakfast.yaml")
        kb.post_events(scene, "worlds/breakfast_bump.jsonl")
        print(kb.check(scene)["normality"])
        for snapshot in kb.stream(scene, max_events=1, timeout=5):
            print(snapshot["seq"], snapshot["normality"])

Without a service, the pieces that need no network work on their own, as the stream's
parser of Server-Sent Events:

>>> parser = SSEParser()
>>> [(e.event, e.id, e.data) for e in parser.feed('event: snapshot\\nid: 3\\ndata: {"t": 2}\\n\\n')]
[('snapshot', '3', '{"t": 2}')]
"""

from __future__ import annotations

import codecs
import json
import os
import re
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any
from urllib.parse import quote, urlsplit

from kb_expect._version import __version__
from kb_expect.errors import InputError, MissingExtraError, ServiceError

if TYPE_CHECKING:  # httpx is the extra `client`: imported lazily, see _httpx()
    import httpx

__all__ = ["Client", "SSEEvent", "SSEParser", "batches", "read_events", "read_world",
           "DEFAULT_URL", "TERMINAL_JOB_STATES"]

DEFAULT_URL = "http://127.0.0.1:8765"
"""Where ``kb-expect serve`` listens unless told otherwise (SPEC §6)."""

TOKEN_VARIABLE = "KB_EXPECT_TOKEN"
"""The environment variable that holds the token when none is given (the server reads it too)."""

TERMINAL_JOB_STATES = frozenset({"done", "failed", "cancelled"})
"""The states of a projection job after which it changes no more: :meth:`Client.wait` returns
at the first of them."""

_FIRST_INDEX = re.compile(r"\[(\d+)\]")


def _httpx() -> Any:
    """The httpx module, or :class:`~kb_expect.errors.MissingExtraError` naming the extra."""
    try:
        import httpx
    except ImportError as error:  # only a missing httpx, never a programming mistake inside
        raise MissingExtraError(
            "the kb-expect client needs httpx, which is not installed: "
            "pip install 'kb-expect[client]'") from error
    return httpx


# --- reading what is sent ---------------------------------------------------------------------

def read_world(world: Mapping[str, Any] | str | os.PathLike[str]) -> dict[str, Any]:
    """A world (SPEC §2) as the JSON object the service takes.

    Parameters
    ----------
    world:
        The world as a mapping (sent as it is), or the path of a world file, YAML or JSON
        (JSON is YAML, so one reader takes both).

    Returns
    -------
    dict
        The world. Only its form is checked here (an object); the service checks the rest
        and names the field it refuses.

    Raises
    ------
    InputError
        When the file cannot be read or does not hold one object; the message names the file.

    Examples
    --------
    >>> read_world({"name": "empty", "entities": []})["name"]
    'empty'
    """
    if isinstance(world, Mapping):
        return dict(world)
    import yaml  # a dependency of kb-expect itself; imported only when a file is read

    path = Path(world)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise InputError(f"cannot read the world file: {error.strerror or error}",
                         file=str(path)) from error
    except yaml.YAMLError as error:
        raise InputError(f"not YAML or JSON: {' '.join(str(error).split())}",
                         file=str(path)) from error
    if not isinstance(data, dict):
        raise InputError(f"a world is an object (a mapping), not {type(data).__name__}",
                         file=str(path))
    return data


def read_events(
    events: Iterable[Mapping[str, Any]] | str | os.PathLike[str],
) -> Iterator[dict[str, Any]]:
    """The events (SPEC §3) to send, one at a time.

    Parameters
    ----------
    events:
        Event objects, or the path of a JSON Lines file of them (blank lines are skipped).

    Yields
    ------
    dict
        Each event, in order.

    Raises
    ------
    InputError
        When a line of the file is not a JSON object; the message names the file and line.

    Examples
    --------
    >>> [e["t"] for e in read_events([{"t": 0.0}, {"t": 1.0}])]
    [0.0, 1.0]
    """
    if isinstance(events, (str, os.PathLike)):
        yield from _read_events_file(Path(events))
        return
    for event in events:
        yield dict(event)


def _read_events_file(path: Path) -> Iterator[dict[str, Any]]:
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as error:
        raise InputError(f"cannot read the events file: {error.strerror or error}",
                         file=str(path)) from error
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            event = json.loads(line)
        except json.JSONDecodeError as error:
            raise InputError(f"not JSON: {error.msg}", file=str(path), line=number) from error
        if not isinstance(event, dict):
            raise InputError(f"an event is a JSON object, not {type(event).__name__}",
                             file=str(path), line=number)
        yield event


def batches(items: Iterable[Any], size: int) -> Iterator[list[Any]]:
    """``items`` cut into lists of ``size`` (the last one shorter), without reading ahead.

    Examples
    --------
    >>> list(batches(range(5), 2))
    [[0, 1], [2, 3], [4]]
    """
    if isinstance(size, bool) or not isinstance(size, int) or size < 1:
        raise InputError(f"a batch holds at least one event, not {size!r}", field="batch")
    batch: list[Any] = []
    for item in items:
        batch.append(item)
        if len(batch) == size:
            yield batch
            batch = []
    if batch:
        yield batch


def shift_index(error: str, offset: int) -> tuple[str, int | None]:
    """The service's ``error`` for one batch, with its first event index made absolute.

    The service names a refused event by its index within the request (``[3].pose: ...``,
    or ``events[3].pose: ...``); the caller of :meth:`Client.post_events` knows the events as
    one sequence, so the index is moved by the number of events sent before that batch.

    Returns
    -------
    tuple
        The message with the index replaced, and the absolute index (``None`` when the
        message names none).

    Examples
    --------
    >>> shift_index("[3].pose.position: expected 3 numbers, got 2", 200)
    ('[203].pose.position: expected 3 numbers, got 2', 203)
    >>> shift_index("body: not JSON", 200)
    ('body: not JSON', None)
    """
    match = _FIRST_INDEX.search(error.split(": ", 1)[0])
    if match is None:
        return error, None
    index = int(match.group(1)) + offset
    return error[:match.start(1)] + str(index) + error[match.end(1):], index


# --- Server-Sent Events -----------------------------------------------------------------------

@dataclass(frozen=True)
class SSEEvent:
    """One event of a Server-Sent Events stream, as dispatched.

    Attributes
    ----------
    event:
        Its type (``snapshot``, ``alert``; ``message`` when the server named none).
    data:
        Its data, the ``data:`` lines joined with line breaks (a JSON text here).
    id:
        The stream's last event id when it was dispatched (the snapshot's sequence number
        for this service), ``None`` if no id was ever given.
    """

    event: str
    data: str
    id: str | None


class SSEParser:
    """An incremental parser of ``text/event-stream`` (the WHATWG HTML standard, §9.2.6).

    Text is fed as it arrives, in pieces cut anywhere; complete events come out. A byte
    order mark opening the stream is dropped. Lines end
    in CRLF, LF or CR; a line starting with ``:`` is a comment (a keep-alive); ``event``,
    ``data``, ``id`` and ``retry`` are the fields, the first space after the colon is not
    part of the value; a blank line dispatches the event, and one without data is dropped.
    An ``id`` persists for the following events until another one is given, which is what
    a reconnecting client sends back as ``Last-Event-ID``.

    Attributes
    ----------
    last_event_id:
        The last ``id`` the stream set, ``None`` if none.
    retry:
        The reconnection delay in milliseconds the server asked for, ``None`` if it did not.

    Examples
    --------
    >>> parser = SSEParser()
    >>> parser.feed(": keep-alive\\r\\nevent: alert\\r\\nid: 7\\r\\ndata: {\\"a\\"")
    []
    >>> parser.feed(": 1}\\r\\n\\r\\n")
    [SSEEvent(event='alert', data='{"a": 1}', id='7')]
    >>> parser.last_event_id
    '7'
    """

    def __init__(self) -> None:
        self.last_event_id: str | None = None
        self.retry: int | None = None
        self._buffer = ""
        self._started = False
        self._after_cr = False  # the last text ended in CR: an LF opening the next is its pair
        self._event = ""
        self._data: list[str] = []

    def feed(self, text: str) -> list[SSEEvent]:
        """The events completed by ``text`` (possibly none), in order."""
        if not self._started and text:
            self._started = True
            text = text.removeprefix("\ufeff")
        if self._after_cr and text:
            self._after_cr = False
            text = text.removeprefix("\n")
        self._buffer += text
        dispatched: list[SSEEvent] = []
        while True:
            cut = _line_end(self._buffer)
            if cut is None:
                return dispatched
            line, ending = self._buffer[:cut[0]], self._buffer[cut[0]:cut[1]]
            self._buffer = self._buffer[cut[1]:]
            self._after_cr = ending == "\r" and not self._buffer  # its LF may be on the way
            event = self._line(line)
            if event is not None:
                dispatched.append(event)

    def _line(self, line: str) -> SSEEvent | None:
        if not line:
            return self._dispatch()
        if line.startswith(":"):
            return None
        name, _, value = line.partition(":")
        if value.startswith(" "):
            value = value[1:]
        if name == "event":
            self._event = value
        elif name == "data":
            self._data.append(value)
        elif name == "id" and "\0" not in value:
            self.last_event_id = value
        elif name == "retry" and value.isdigit():
            self.retry = int(value)
        return None

    def _dispatch(self) -> SSEEvent | None:
        event, data = self._event or "message", self._data
        self._event, self._data = "", []
        if not data:
            return None
        return SSEEvent(event=event, data="\n".join(data), id=self.last_event_id)


def _line_end(buffer: str) -> tuple[int, int] | None:
    """Where the first complete line of ``buffer`` ends and the next begins, or ``None``."""
    lf, cr = buffer.find("\n"), buffer.find("\r")
    if cr < 0 or 0 <= lf < cr:
        return None if lf < 0 else (lf, lf + 1)
    return cr, cr + 2 if buffer[cr + 1:cr + 2] == "\n" else cr + 1


# --- the client -------------------------------------------------------------------------------

class Client:
    """A connection to a running reasoning service (``kb-expect serve``, SPEC §6).

    Parameters
    ----------
    url:
        Where the service listens, ``http://host:port`` (a path prefix is kept, for a service
        behind a proxy).
    token:
        The bearer token (SPEC §6: ``--token-file``, ``$KB_EXPECT_TOKEN`` or the file the
        service wrote into its state folder). ``None`` reads ``$KB_EXPECT_TOKEN``; without
        one only :meth:`health` is answered.
    timeout:
        Seconds to wait for each answer (the live stream waits as long as it is told by its
        own ``timeout``).

    Raises
    ------
    InputError
        When ``url`` is not an ``http://`` or ``https://`` address (field ``url``).
    MissingExtraError
        When httpx is not installed (the extra ``client``).

    Notes
    -----
    Every method raises :class:`~kb_expect.errors.ServiceError` when the service refuses
    (its ``status`` and ``error`` are the HTTP status and the service's ``error`` text) or
    cannot be reached (``status`` is ``None``). A client holds one connection pool: use it
    as a context manager, or call :meth:`close`. It is not meant to be shared by threads
    that post at the same time; make one per thread.

    Examples
    --------
    .. code-block:: python

        with Client() as kb:
            kb.health()
        # -> {'status': 'ok', 'version': '0.1.0'}
    """

    def __init__(self, url: str = DEFAULT_URL, token: str | None = None, *,
                 timeout: float = 30.0) -> None:
        parts = urlsplit(url)
        if parts.scheme not in ("http", "https") or not parts.netloc:
            raise InputError(f"the service's address is http://host:port, not {url!r}",
                             field="url")
        if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or timeout <= 0:
            raise InputError(f"seconds to wait, a positive number, not {timeout!r}",
                             field="timeout")
        self.url = url.rstrip("/")
        self.token = token if token is not None else os.environ.get(TOKEN_VARIABLE) or None
        self.timeout = float(timeout)
        self._httpx = _httpx()
        headers = {"User-Agent": f"kb-expect-client/{__version__}",
                   "Accept": "application/json"}
        if self.token:
            headers["Authorization"] = f"Bearer {self.token}"
        self._http: httpx.Client = self._httpx.Client(base_url=self.url, headers=headers,
                                                      timeout=self.timeout)

    # -- lifecycle ------------------------------------------------------------------------------

    def close(self) -> None:
        """Close the connection pool (a closed client sends nothing more)."""
        self._http.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"Client({self.url!r}, token={'<set>' if self.token else None})"

    # -- the service ----------------------------------------------------------------------------

    def health(self) -> dict[str, Any]:
        """``GET /health``: ``{"status": "ok", "version": ...}`` (needs no token)."""
        return self._json("GET", "/health")

    def sources(self) -> Any:
        """``GET /sources``: the registered knowledge sources, as ``kb-expect sources
        --format json`` prints them."""
        return self._json("GET", "/sources")

    # -- scenes ---------------------------------------------------------------------------------

    def create_scene(self, world: Mapping[str, Any] | str | os.PathLike[str],
                     sources: Sequence[str] | None = None, id: str | None = None,
                     period: float | None = None) -> str:
        """``POST /scenes``: a new scene of ``world``; returns its id.

        Parameters
        ----------
        world:
            A §2 world as a mapping, or the path of a world file (YAML or JSON), read here
            and sent as JSON: the service never reads a path of the client's.
        sources:
            The registered names of the sources to run; ``None`` runs every one available.
        id:
            The scene's id; ``None`` lets the service choose one.
        period:
            Validate every ``period`` seconds of event time; ``None`` validates after each
            accepted batch.

        Examples
        --------
        .. code-block:: python

            kb.create_scene("worlds/breakfast.yaml", sources=["geometry"],
                            id="kitchen")
            # -> 'kitchen'
        """
        body: dict[str, Any] = {"world": read_world(world)}
        if sources is not None:
            if isinstance(sources, str):
                raise InputError(f"a list of source names, not the string {sources!r}",
                                 field="sources")
            body["sources"] = list(sources)
        if id is not None:
            body["id"] = id
        if period is not None:
            body["period"] = period
        answer = self._json("POST", "/scenes", json=body)
        return str(answer["id"])

    def scenes(self) -> list[dict[str, Any]]:
        """``GET /scenes``: every scene, in the order they were made."""
        answer = self._json("GET", "/scenes")
        if isinstance(answer, Mapping) and "scenes" in answer:
            answer = answer["scenes"]
        return list(answer)

    def scene(self, scene_id: str) -> dict[str, Any]:
        """``GET /scenes/{id}``: ``id``, ``world``, ``sources``, ``t`` and ``normality``."""
        return self._json("GET", _scene_path(scene_id))

    def delete_scene(self, scene_id: str) -> None:
        """``DELETE /scenes/{id}``: the scene, its journal and its history are gone."""
        self._send("DELETE", _scene_path(scene_id))

    # -- events ---------------------------------------------------------------------------------

    def post_events(self, scene_id: str,
                    events: Iterable[Mapping[str, Any]] | str | os.PathLike[str],
                    batch: int = 100) -> dict[str, Any]:
        """``POST /scenes/{id}/events``, in batches of ``batch`` events (JSON lists).

        Each batch is one request: the service stores it before it answers, and applies all
        of it or, when an event is bad, none of it.

        Parameters
        ----------
        scene_id:
            The scene.
        events:
            §3 event objects in time order, or the path of a JSON Lines file of them. They
            are read as they are sent, so a long file is never held whole.
        batch:
            Events per request (at most the service's limit of events per request).

        Returns
        -------
        dict
            The last batch's answer, ``{"accepted": N, "t": last t}``, with ``accepted``
            summed over every batch (``{"accepted": 0, "t": None}`` for no events).

        Raises
        ------
        ServiceError
            When a batch is refused. The batches before it stay accepted; the error's
            ``error`` names the refused event by its index among all ``events`` (not within
            its batch), and it carries ``index`` (that index, or ``None``) and ``accepted``
            (the events accepted before it).

        Examples
        --------
        .. code-block:: python

            kb.post_events("kitchen", "worlds/breakfast_bump.jsonl", batch=4)
            # -> {'accepted': 9, 't': 6.0}
        """
        path = f"{_scene_path(scene_id)}/events"
        answer: dict[str, Any] = {"accepted": 0, "t": None}
        sent = 0
        for chunk in batches(read_events(events), batch):
            try:
                reply = self._json("POST", path, json=chunk)
            except ServiceError as error:
                raise _refused_batch(error, sent) from error
            accepted = sent + int(reply.get("accepted", len(chunk)))
            answer = {**reply, "accepted": accepted}
            sent += len(chunk)
        return answer

    # -- reasoning ------------------------------------------------------------------------------

    def check(self, scene_id: str) -> dict[str, Any]:
        """``GET /scenes/{id}/check``: the check JSON (SPEC §4) at the scene's latest time:
        ``normality``, the ``tree`` with each node's sources, the ``violations`` worst first."""
        return self._json("GET", f"{_scene_path(scene_id)}/check")

    def expectations(self, scene_id: str) -> dict[str, Any]:
        """``GET /scenes/{id}/expectations``: ``{"world": ..., "expectations": [...]}``."""
        return self._json("GET", f"{_scene_path(scene_id)}/expectations")

    def history(self, scene_id: str, since: float | None = None) -> list[dict[str, Any]]:
        """``GET /scenes/{id}/history?since=T``: the replay JSON lines (SPEC §4) recorded at
        time ``since`` or later (all of them for ``None``), oldest first."""
        params = None if since is None else {"since": since}
        response = self._send("GET", f"{_scene_path(scene_id)}/history", params=params)
        return _lines(response)

    # -- the live stream ------------------------------------------------------------------------

    def stream(self, scene_id: str, last_event_id: int | str | None = None, *,
               timeout: float | None = None, max_events: int | None = None,
               alerts: bool = False, reconnect: int = 5) -> Iterator[dict[str, Any]]:
        """``GET /scenes/{id}/stream``: the scene's snapshots as they are made.

        Each snapshot is a replay JSON line (SPEC §4) with its ``seq``, the sequence number
        the service gave it (the stream's event id). When the connection drops, the client
        reconnects with ``Last-Event-ID`` set to the last ``seq`` it yielded; the service
        sends what was made meanwhile from its history, so no snapshot is lost, and none is
        yielded twice (one at or below the last ``seq`` is skipped).

        Parameters
        ----------
        scene_id:
            The scene.
        last_event_id:
            Resume after this ``seq`` (what an earlier stream yielded last); ``None`` starts
            with what the service sends a new subscriber.
        timeout:
            Stop after this many seconds (``None``: never; the iterator then ends only with
            ``max_events``, an error, or when the caller stops iterating).
        max_events:
            Stop after this many items.
        alerts:
            Also yield the ``alert`` events, as their JSON with ``"event": "alert"`` added
            (snapshots are yielded without an ``event`` key).
        reconnect:
            Attempts, in a row, to reconnect a dropped stream before the error is raised.

        Yields
        ------
        dict
            Each snapshot (and alert), in order.

        Raises
        ------
        ServiceError
            When the service refuses the stream (unknown scene, a wrong token) or cannot
            be reached ``reconnect`` times in a row.

        Examples
        --------
        .. code-block:: python

            for snapshot in kb.stream("kitchen", timeout=10):
                print(snapshot["seq"], snapshot["t"], snapshot["normality"])
        """
        if max_events is not None and max_events <= 0:
            return
        deadline = None if timeout is None else time.monotonic() + timeout
        last = None if last_event_id is None else str(last_event_id)
        count, failures = 0, 0
        hx = self._httpx
        while True:
            headers = {"Accept": "text/event-stream", "Cache-Control": "no-cache"}
            if last is not None:
                headers["Last-Event-ID"] = last
            remaining = None if deadline is None else deadline - time.monotonic()
            if remaining is not None and remaining <= 0:
                return
            read = self.timeout if remaining is None else min(self.timeout, remaining)
            parser = SSEParser()
            try:
                with self._http.stream("GET", f"{_scene_path(scene_id)}/stream",
                                       headers=headers,
                                       timeout=hx.Timeout(self.timeout, read=read)) as response:
                    if response.status_code >= 400:
                        response.read()
                        raise _answer_error(response)
                    decoder = codecs.getincrementaldecoder("utf-8")("replace")
                    for chunk in response.iter_bytes():
                        for event in parser.feed(decoder.decode(chunk)):
                            item = _stream_item(event, last, alerts)
                            if event.event == "snapshot" and _seq(event.id) > _seq(last):
                                last = event.id
                            failures = 0
                            if item is None:
                                continue
                            yield item
                            count += 1
                            if max_events is not None and count >= max_events:
                                return
                        if deadline is not None and time.monotonic() >= deadline:
                            return
            except hx.ReadTimeout:
                failures = 0  # quiet, not broken: ask again (the server may close idle streams)
            except hx.TransportError as error:
                failures += 1
                if failures > reconnect:
                    raise _transport_error(error, "GET", f"{self.url}{_scene_path(scene_id)}"
                                           "/stream") from error
            # the stream ended (dropped, or closed by the service): resume after `last`
            pause = (parser.retry / 1000 if parser.retry is not None
                     else min(0.1 * 2 ** failures, 5.0))
            if deadline is not None and time.monotonic() + pause >= deadline:
                return
            time.sleep(pause)

    # -- projection jobs ------------------------------------------------------------------------

    def project(self, worlds: Iterable[Mapping[str, Any] | str | os.PathLike[str]], *,
                horizon: float = 2.0, samples: int = 16, seed: int = 0) -> str:
        """``POST /project``: offline projection of ``worlds`` in the service's workers;
        returns the job's id at once (see :meth:`job` and :meth:`wait`).

        Parameters
        ----------
        worlds:
            §2 worlds, as mappings or paths of world files (read here).
        horizon, samples, seed:
            As ``kb-expect project``: seconds simulated, noisy rollouts per world, and the
            seed (the same seed gives the same numbers).
        """
        if isinstance(worlds, (str, os.PathLike, Mapping)):
            worlds = [worlds]
        body = {"worlds": [read_world(w) for w in worlds], "horizon": horizon,
                "samples": samples, "seed": seed}
        return str(self._json("POST", "/project", json=body)["job"])

    def job(self, job_id: str) -> dict[str, Any]:
        """``GET /jobs/{id}``: ``{"state", "done", "total", "results": [project lines]}``."""
        return self._json("GET", f"/jobs/{quote(str(job_id), safe='')}")

    def cancel(self, job_id: str) -> bool:
        """``DELETE /jobs/{id}``: cancel the job; whether the service said it was cancelled
        (``False`` when it had finished already)."""
        response = self._send("DELETE", f"/jobs/{quote(str(job_id), safe='')}")
        if response.status_code == 204 or not response.content:
            return True
        answer = response.json()
        if isinstance(answer, Mapping):
            if "cancelled" in answer:
                return bool(answer["cancelled"])
            return answer.get("state") in ("cancelled", "canceled")
        return bool(answer)

    def wait(self, job_id: str, poll: float = 0.2, timeout: float | None = None
             ) -> dict[str, Any]:
        """The job's status once it is done, failed or cancelled, asking every ``poll``
        seconds; :class:`~kb_expect.errors.ServiceError` (status ``None``) after ``timeout``
        seconds without that."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            status = self.job(job_id)
            if status.get("state") in TERMINAL_JOB_STATES:
                return status
            if deadline is not None and time.monotonic() >= deadline:
                raise ServiceError(f"job {job_id} is still {status.get('state')!r} after "
                                   f"{timeout} s ({status.get('done')} of "
                                   f"{status.get('total')} done)", error="timeout")
            time.sleep(poll)

    # -- HTTP -----------------------------------------------------------------------------------

    def _send(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        """One request; the answer if it is a success, else the :class:`ServiceError`."""
        hx = self._httpx
        try:
            response = self._http.request(method, path, **kwargs)
        except hx.HTTPError as error:
            raise _transport_error(error, method, f"{self.url}{path}") from error
        if response.status_code >= 400:
            raise _answer_error(response)
        return response

    def _json(self, method: str, path: str, **kwargs: Any) -> Any:
        response = self._send(method, path, **kwargs)
        try:
            return response.json()
        except ValueError as error:
            raise ServiceError(f"{method} {path}: the service's answer is not JSON "
                               f"({response.headers.get('content-type')})",
                               status=response.status_code, error="not JSON") from error


# --- helpers of the client --------------------------------------------------------------------

def _scene_path(scene_id: str) -> str:
    if not isinstance(scene_id, str) or not scene_id:
        raise InputError(f"a scene id is a non-empty string, not {scene_id!r}", field="id")
    return f"/scenes/{quote(scene_id, safe='')}"


def _answer_error(response: httpx.Response) -> ServiceError:
    """The :class:`ServiceError` of a refusal: status, the service's ``error`` text."""
    error = ""
    try:
        body = response.json()
        if isinstance(body, Mapping) and isinstance(body.get("error"), str):
            error = body["error"]
    except ValueError:
        pass
    if not error:
        error = " ".join(response.text.split())[:200] or response.reason_phrase
    request = response.request
    return ServiceError(f"{request.method} {request.url.path}: {response.status_code} {error}",
                        status=response.status_code, error=error)


def _transport_error(error: Exception, method: str, url: str) -> ServiceError:
    """The :class:`ServiceError` of a request that got no answer."""
    what = " ".join(str(error).split()) or type(error).__name__
    return ServiceError(f"{method} {url}: no answer from the service ({what}); is "
                        "`kb-expect serve` running there?", error=what)


def _refused_batch(error: ServiceError, sent: int) -> ServiceError:
    """The error of a refused batch, its event index made absolute across the batches."""
    text, index = shift_index(error.error, sent)
    message = str(error).replace(error.error, text) if error.error else str(error)
    if sent:
        message += f" (the {sent} events before this batch were accepted)"
    refused = ServiceError(message, status=error.status, error=text)
    refused.index = index  # type: ignore[attr-defined]
    refused.accepted = sent  # type: ignore[attr-defined]
    return refused


def _stream_item(event: SSEEvent, last: str | None, alerts: bool) -> dict[str, Any] | None:
    """What :meth:`Client.stream` yields for an SSE event, ``None`` to skip it."""
    if event.event == "snapshot":
        if event.id is not None and last is not None and _seq(event.id) <= _seq(last):
            return None  # seen before a reconnect: never yield it twice
        item = json.loads(event.data)
        if isinstance(item, dict) and "seq" not in item and event.id is not None:
            item["seq"] = _seq(event.id)
        return item if isinstance(item, dict) else {"data": item, "seq": _seq(event.id)}
    if event.event == "alert" and alerts:
        item = json.loads(event.data)
        return {"event": "alert", **(item if isinstance(item, dict) else {"data": item})}
    return None


def _seq(event_id: str | None) -> int:
    """A stream event id as the snapshot sequence number it is (-1 when it is none)."""
    try:
        return int(event_id) if event_id is not None else -1
    except ValueError:
        return -1


def _lines(response: httpx.Response) -> list[dict[str, Any]]:
    """A list of JSON objects from a JSON answer (a list, or an object holding one) or a JSON
    Lines one."""
    kind = response.headers.get("content-type", "")
    if "ndjson" in kind or "jsonl" in kind:
        return [json.loads(line) for line in response.text.splitlines() if line.strip()]
    body = response.json()
    if isinstance(body, Mapping):
        for key in ("lines", "history", "snapshots"):
            if isinstance(body.get(key), list):
                return list(body[key])
    return list(body)
