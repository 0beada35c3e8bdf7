"""The FastAPI application of ``kb-expect serve``: every route of SPEC §6.

:func:`create_app` makes it from a :class:`~kb_expect.service.config.ServiceConfig` whose
token is set. Each route is a thin layer: it reads the request (the body through
:func:`read_json` and :func:`read_events`, which bound it and refuse NaN and keys given
twice), hands the work to the scene's own thread (:mod:`kb_expect.service.scenes`), and
answers with the same JSON as the command line.

Every failure is answered with JSON ``{"error": "<field>: <what is wrong>"}`` and a status:
400 a body that is no JSON (or of a content type not taken), 401 no or a wrong token, 404 an
unknown scene or route, 413 a body or a batch beyond its limit, 422 input that is JSON but
wrong (a bad event, a bad world, a limit of scenes or entities). A bug is a 500 with one line,
never a stack trace.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any, TypeVar

from fastapi import APIRouter, Depends, FastAPI, Request, Response
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse, StreamingResponse
from pydantic import BaseModel, ConfigDict, Field
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from kb_expect._version import __version__
from kb_expect.base.checks import reject_json_constant, shown, unique_pairs
from kb_expect.errors import InputError, KbExpectError, NotFoundError
from kb_expect.service.auth import Unauthorized, token_checker
from kb_expect.service.config import ServiceConfig
from kb_expect.service.scenes import LimitExceeded, SceneHost, SceneRegistry
from kb_expect.service.stream import StreamQueue, event_stream, last_event_id

_LOG = logging.getLogger(__name__)

__all__ = ["create_app", "read_json", "check_json_type", "parse_events", "STATIC"]

T = TypeVar("T")

STATIC = Path(__file__).parent / "static"
"""The dashboard's files (``index.html`` and what it loads)."""

NDJSON = ("application/x-ndjson", "application/jsonl", "application/json-lines",
          "application/x-jsonlines")
"""Content types read as JSON Lines, one event a line."""

_DECODER = json.JSONDecoder(parse_constant=reject_json_constant, object_pairs_hook=unique_pairs)


# -- the documented JSON -----------------------------------------------------------------------
class ErrorOut(BaseModel):
    """Every failure: what was wrong, naming the field first."""

    error: str = Field(description="'<field>: <what is wrong>'")


class HealthOut(BaseModel):
    """``GET /health``."""

    status: str = Field(description="'ok' while the service runs")
    version: str = Field(description="the kb-expect version")


class SourcesOut(BaseModel):
    """``GET /sources``: as ``kb-expect sources --format json``."""

    sources: list[dict[str, Any]] = Field(
        description="each installed source: name, available, reason (why not), description")


class SceneIn(BaseModel):
    """``POST /scenes``."""

    world: dict[str, Any] = Field(description="a SPEC §2 world as JSON; meshes only from "
                                              "the service's --data folder")
    sources: list[str] | None = Field(None, description="source names (default: every "
                                                        "available source)")
    id: str | None = Field(None, description="the scene's id (default: scene-<n>); 1 to 64 "
                                             "letters, digits, '_', '.', '-'")
    period: float | None = Field(None, description="seconds of scene time between "
                                                   "validations (default: after each batch)")


class SceneCreated(BaseModel):
    """``POST /scenes``: 201."""

    id: str = Field(description="the new scene's id")


class SceneOut(BaseModel):
    """One scene: ``GET /scenes/{id}`` (``world`` is the world posted) and each item of
    ``GET /scenes`` (``world`` is its name)."""

    model_config = ConfigDict(extra="allow")  # what the report adds is kept

    id: str
    world: dict[str, Any] | str = Field(description="the world (its name in the list)")
    name: str = Field(description="the world's name")
    sources: list[str] = Field(description="the scene's sources, by registered name")
    t: float | None = Field(description="the time of the latest validation")
    normality: float | None = Field(description="the root's normality then; null: unknown")
    seq: int = Field(description="the number of the latest snapshot (the stream's event id)")
    period: float | None = Field(description="seconds between validations; null: each batch")


class ScenesOut(BaseModel):
    """``GET /scenes``."""

    scenes: list[SceneOut]


class AcceptedOut(BaseModel):
    """``POST /scenes/{id}/events``: 200 once the events are journaled."""

    accepted: int = Field(description="how many events were accepted (all of the request)")
    t: float = Field(description="the scene's time after them")


class ExpectationsOut(BaseModel):
    """``GET /scenes/{id}/expectations``: as ``kb-expect expectations --format json``."""

    model_config = ConfigDict(extra="allow")  # what the report adds is kept

    world: str
    expectations: list[dict[str, Any]] = Field(
        description="id, type, source, subjects, statement, ... of each expectation")


class CheckOut(BaseModel):
    """``GET /scenes/{id}/check``: as ``kb-expect check --format json`` (SPEC §4)."""

    model_config = ConfigDict(extra="allow")  # what the report adds is kept

    world: str
    time: float
    normality: float | None
    tree: dict[str, Any] = Field(description="the normality tree: name, kind, combiner, "
                                             "normality, sources, children")
    violations: list[dict[str, Any]] = Field(description="every expectation below 1, worst "
                                                         "first, with its path")


class LineOut(BaseModel):
    """One snapshot: the SPEC §4 replay line and its number."""

    model_config = ConfigDict(extra="allow")  # what the report adds is kept

    seq: int
    t: float
    normality: float | None
    violations: list[str]
    alerts: list[dict[str, Any]] | None = None


_ERRORS: dict[int | str, dict[str, Any]] = {
    code: {"model": ErrorOut} for code in (400, 401, 404, 413, 422)}


# -- reading requests --------------------------------------------------------------------------
class BodyLimit:
    """ASGI middleware: a request body over ``limit`` bytes is refused with 413, from its
    ``Content-Length`` before it is read, or while it streams in."""

    def __init__(self, app: ASGIApp, limit: int) -> None:
        self.app = app
        self.limit = limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        for name, value in scope.get("headers", ()):
            if name == b"content-length":
                try:
                    size = int(value)
                except ValueError:
                    await _send_error(send, 400, "content-length: not a number")
                    return
                if size > self.limit:
                    await _send_error(send, 413, self._message())
                    return
        seen = 0

        async def counted() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.limit:
                    raise LimitExceeded(self._message().split(": ", 1)[1], field="body",
                                        status=413)
            return message

        await self.app(scope, counted, send)

    def _message(self) -> str:
        return f"body: more than {self.limit} bytes, the limit (--max-body)"


async def _send_error(send: Send, status: int, error: str) -> None:
    body = json.dumps({"error": error}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"),
                            (b"content-length", str(len(body)).encode()),
                            (b"connection", b"close")]})
    await send({"type": "http.response.body", "body": body})


class BadBody(InputError):
    """A body that is no JSON, or of a content type not taken: answered 400."""


def read_json(raw: bytes, field: str = "body") -> Any:
    """A request body as JSON data, strictly: no NaN or Infinity, no key given twice.

    >>> read_json(b'{"a": [1, 2]}')
    {'a': [1, 2]}
    >>> read_json(b'{"a": NaN}')
    Traceback (most recent call last):
    ...
    kb_expect.service.app.BadBody: body: invalid JSON: NaN is not a number JSON allows
    """
    return _read_text(_utf8(raw, field), field)


def _utf8(raw: bytes, field: str) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise BadBody("not UTF-8 text", field=field) from None


def _read_text(text: str, field: str) -> Any:
    """:func:`read_json` of text already decoded."""
    try:
        return _DECODER.decode(text)
    except json.JSONDecodeError as exc:
        raise BadBody(f"invalid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})",
                      field=field) from None
    except RecursionError:
        raise BadBody("invalid JSON: nested too deeply", field=field) from None
    except ValueError as exc:
        raise BadBody(f"invalid JSON: {exc}", field=field) from None


def check_json_type(content_type: str, wanted: str = "application/json") -> None:
    """Refuse (400, naming ``content-type``) a body declared as anything but JSON; none
    declared is taken as JSON.

    >>> check_json_type("application/json; charset=utf-8")
    >>> check_json_type("text/plain")
    Traceback (most recent call last):
    ...
    kb_expect.service.app.BadBody: content-type: must be application/json, got 'text/plain'
    """
    kind = content_type.split(";")[0].strip().lower()
    if kind not in ("application/json", "") and not kind.endswith("+json"):
        raise BadBody(f"must be {wanted}, got {kind!r}", field="content-type")


def parse_events(raw: bytes, content_type: str, limit: int) -> tuple[list[Any], str]:
    """The events of a ``POST /scenes/{id}/events`` body, and their JSON text as a list.

    The body is one JSON object, a JSON list of them, or JSON Lines
    (``application/x-ndjson``: one object a line, blank lines skipped). More than ``limit``
    events is a 413; what is no JSON is a 400 naming the line. The text is the request's
    own (a single object wrapped, the lines joined), decoded once: the journal stores it
    instead of encoding the events again, and reading it back gives the same events.

    >>> parse_events(b'{"t": 1}\\n\\n{"t": 2}\\n', "application/x-ndjson", 10)
    ([{'t': 1}, {'t': 2}], '[{"t": 1},{"t": 2}]')
    >>> parse_events(b'{"t": 1}', "application/json", 10)
    ([{'t': 1}], '[{"t": 1}]')
    """
    kind = content_type.split(";")[0].strip().lower()
    if kind in NDJSON:
        events: list[Any] = []
        lines: list[str] = []
        for i, line in enumerate(raw.split(b"\n")):
            if line.strip():
                if len(events) >= limit:
                    raise _too_many(limit)
                field = f"events[{len(events)}] (line {i + 1})"
                text = _utf8(line, field)
                events.append(_read_text(text, field))
                lines.append(text)
        return events, "[" + ",".join(lines) + "]"
    check_json_type(kind, "application/json or application/x-ndjson")
    text = _utf8(raw, "body")
    data = _read_text(text, "body")
    if isinstance(data, list):
        events, text = data, text.strip()
    else:
        events, text = [data], f"[{text.strip()}]"
    if len(events) > limit:
        raise _too_many(limit)
    return events, text


def _too_many(limit: int) -> LimitExceeded:
    return LimitExceeded(f"more than {limit} events in one request, the limit "
                         f"(--max-events); send them in batches", field="events", status=413)


def _check_scene_body(data: Any) -> tuple[Any, list[str] | None, str | None, float | None]:
    """The fields of a ``POST /scenes`` body, checked (the world itself is checked when the
    scene's session is made)."""
    if not isinstance(data, dict):
        raise InputError("must be an object with 'world'", field="body")
    extra = set(data) - {"world", "sources", "id", "period"}
    if extra:
        raise InputError("unknown key; expected world, sources, id, period",
                         field=sorted(extra)[0])
    if "world" not in data:
        raise InputError("is missing", field="world")
    sources = data.get("sources")
    if sources is not None and not (isinstance(sources, list)
                                    and all(isinstance(s, str) for s in sources)):
        raise InputError("must be a list of source names", field="sources")
    period = data.get("period")
    # compared, not made a float first: an integer of 400 digits is JSON too (and NaN
    # fails the comparison)
    if period is not None and (isinstance(period, bool) or not isinstance(period, int | float)
                               or not 0 <= period <= 1e6):
        raise InputError(f"must be a number of seconds in [0, 1e6], got {shown(period)}",
                         field="period")
    scene_id = data.get("id")
    if scene_id is not None and not isinstance(scene_id, str):
        raise InputError(f"must be a string, got {type(scene_id).__name__}", field="id")
    return data["world"], sources, scene_id, None if period is None else float(period)


async def _on(host: SceneHost, fn: Callable[..., T], *args: Any) -> T:
    """``fn(*args)`` run on the scene's thread, awaited without blocking the loop."""
    return await asyncio.wrap_future(host.submit(fn, *args))


async def _posted(host: SceneHost, events: list[Any], text: str) -> dict[str, Any]:
    """Post a batch on the scene's thread and return its answer as soon as it is journaled
    (:meth:`SceneHost.post_now`'s ``acknowledge``), not once it is applied and validated; a
    refused batch raises here as before. A failure after the answer (a bug: checked events
    apply) cannot reach the client any more and is logged."""
    loop = asyncio.get_running_loop()
    acked: asyncio.Future[dict[str, Any]] = loop.create_future()

    def settle(answer: dict[str, Any]) -> None:
        if not acked.done():  # the request may have been cancelled meanwhile
            acked.set_result(answer)

    def acknowledge(answer: dict[str, Any]) -> None:
        loop.call_soon_threadsafe(settle, answer)

    work = asyncio.wrap_future(host.submit(host.post_now, events, text=text,
                                           acknowledge=acknowledge))
    await asyncio.wait((acked, work), return_when=asyncio.FIRST_COMPLETED)
    if acked.done():
        work.add_done_callback(_log_late_failure)
        return acked.result()
    return work.result()  # refused before it was journaled: raises the InputError


def _nothing() -> None:
    """Submitted to a scene's thread to wait for what was submitted before it."""


def _log_late_failure(work: asyncio.Future[Any]) -> None:
    if not work.cancelled() and work.exception() is not None:
        _LOG.error("a journaled batch failed while being applied", exc_info=work.exception())


# -- the application ---------------------------------------------------------------------------
def create_app(config: ServiceConfig, *, journal: Any = None, restore: bool = True,
               sources: Any = None) -> FastAPI:
    """The service's application.

    Parameters
    ----------
    config:
        Its configuration; ``config.token`` must be set.
    journal:
        The journal to use; ``None``: ``journal.sqlite`` in the state folder
        (:class:`kb_expect.service.journal.Journal`).
    restore:
        Rebuild the journaled scenes when the application starts.
    sources:
        The :class:`~kb_expect.plugins.registry.SourceRegistry` that scenes' source names
        are looked up in and ``GET /sources`` lists (default: the installed sources).
    """
    if not config.token:
        raise InputError("the service needs a token (kb_expect.service.auth.load_token)",
                         field="token")
    if journal is None:
        from kb_expect.service.journal import Journal

        config.state.mkdir(parents=True, exist_ok=True)
        journal = Journal(config.state / "journal.sqlite")
    registry = SceneRegistry(config.limits, config.data, journal, sources)
    check = token_checker(config.token)
    jobs: Any = None

    def authorized(request: Request) -> None:
        check(request.headers.get("authorization"), request.query_params)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        if restore:
            await asyncio.to_thread(registry.restore)
        try:
            yield
        finally:
            await asyncio.to_thread(registry.close)
            if jobs is not None:
                await asyncio.to_thread(jobs.close)
            close = getattr(journal, "close", None)
            if close is not None:
                close()

    # redirect_slashes off: a path with a slash too many (``/jobs/..%2F``) is a JSON 404,
    # not a redirect to a path that the client never asked for
    app = FastAPI(title="kb-expect", version=__version__, lifespan=lifespan,
                  redirect_slashes=False,
                  description="The knowledge-based reasoning service (SPEC §6). Every route "
                              "but GET /health and the dashboard's files needs the header "
                              "`Authorization: Bearer <token>`.")
    app.state.registry = registry
    app.state.config = config
    _handlers(app)
    api = APIRouter(dependencies=[Depends(authorized)], responses=_ERRORS)

    @app.get("/health", response_model=HealthOut, tags=["service"])
    async def health() -> dict[str, str]:
        """Whether the service runs (no token needed)."""
        return {"status": "ok", "version": __version__}

    @api.get("/sources", response_model=SourcesOut, tags=["service"])
    async def list_sources() -> dict[str, Any]:
        """The installed knowledge sources, as ``kb-expect sources --format json``."""
        from kb_expect.plugins.registry import SourceRegistry

        infos = await asyncio.to_thread(lambda: (sources or SourceRegistry()).all())
        return {"sources": [i.to_dict() for i in infos]}

    @api.post("/scenes", status_code=201, response_model=SceneCreated, tags=["scenes"],
              openapi_extra={"requestBody": {"required": True, "content": {
                  "application/json": {"schema": SceneIn.model_json_schema()}}}})
    async def create_scene(request: Request) -> dict[str, str]:
        """Make a scene from a world: its sources generate and validate once (snapshot 1).
        The scene is journaled before the answer."""
        check_json_type(request.headers.get("content-type", ""))
        world, names, wanted, period = _check_scene_body(read_json(await request.body()))
        scene_id = registry.reserve(wanted, world)
        try:
            host = registry.host(scene_id, world, names, period)
            try:
                await _on(host, lambda: host.open_now(journal_it=True))
            except BaseException:
                host.close(wait=False)
                raise
            registry.add(host)
        finally:
            registry.release(scene_id)
        return {"id": scene_id}

    @api.get("/scenes", response_model=ScenesOut, tags=["scenes"])
    async def list_scenes() -> dict[str, Any]:
        """Every scene, in the order they were made (``world`` is its name here)."""
        return {"scenes": [h.describe(world=False) for h in registry.all()]}

    @api.get("/scenes/{scene_id}", response_model=SceneOut, tags=["scenes"])
    async def get_scene(scene_id: str) -> dict[str, Any]:
        """One scene: its world, sources, and latest time and normality (after every batch
        answered before this request is applied and validated)."""
        host = registry.get(scene_id)
        return await _on(host, host.describe)

    @api.delete("/scenes/{scene_id}", status_code=204, tags=["scenes"])
    async def delete_scene(scene_id: str) -> Response:
        """Forget a scene (and its journal) and close its sources."""
        host = registry.remove(scene_id)
        await asyncio.to_thread(host.close)
        return Response(status_code=204)

    @api.post("/scenes/{scene_id}/events", response_model=AcceptedOut, tags=["scenes"],
              openapi_extra={"requestBody": {"required": True, "content": {
                  "application/json": {"schema": {
                      "description": "one SPEC §3 event object, or a list of them",
                      "oneOf": [{"type": "object"}, {"type": "array",
                                                     "items": {"type": "object"}}]}},
                  "application/x-ndjson": {"schema": {
                      "type": "string", "description": "one SPEC §3 event a line"}}}}})
    async def post_events(scene_id: str, request: Request) -> dict[str, Any]:
        """Feed events: all are checked first (a bad one: 422 naming its index and field,
        and nothing applied), then journaled, then applied and validated (each batch, or
        by the scene's period). The answer comes once they are stored."""
        host = registry.get(scene_id)
        raw = await request.body()
        kind = request.headers.get("content-type", "application/json")
        events, text = parse_events(raw, kind, config.limits.events)
        return await _posted(host, events, text)

    @api.get("/scenes/{scene_id}/expectations", response_model=ExpectationsOut,
             tags=["scenes"])
    async def expectations(scene_id: str) -> dict[str, Any]:
        """The scene's expectations, as ``kb-expect expectations --format json``."""
        host = registry.get(scene_id)
        return await _on(host, host.expectations_now)

    @api.get("/scenes/{scene_id}/check", response_model=CheckOut, tags=["scenes"])
    async def check_scene(scene_id: str) -> dict[str, Any]:
        """The scene's latest validation, as ``kb-expect check --format json``."""
        host = registry.get(scene_id)
        return await _on(host, host.check_now)

    @api.get("/scenes/{scene_id}/history", response_model=list[LineOut], tags=["scenes"],
             response_model_exclude_none=True)
    async def history(scene_id: str, since: float | None = None) -> list[dict[str, Any]]:
        """The snapshots (replay lines with ``seq``) recorded at times ``t >= since``
        (every one without ``since``), in order."""
        host = registry.get(scene_id)
        if since is not None and not math.isfinite(since):
            raise InputError(f"must be a finite number, got {since!r}", field="since")
        await _on(host, _nothing)  # the batches answered before are validated and recorded
        rows = await asyncio.to_thread(journal.snapshots, scene_id, 0, since)
        return [line for _, line in rows]

    @api.get("/scenes/{scene_id}/stream", tags=["scenes"],
             responses={200: {"content": {"text/event-stream": {}},
                              "description": "snapshot and alert events; id = seq"}})
    async def stream(scene_id: str, request: Request) -> StreamingResponse:
        """Server-Sent Events: a ``snapshot`` after each validation and its ``alert``\\ s;
        the header ``Last-Event-ID`` resumes after that snapshot without a gap."""
        host = registry.get(scene_id)
        after = last_event_id(request.headers.get("last-event-id"))
        queue = StreamQueue(asyncio.get_running_loop(), config.limits.subscriber_queue)
        host.subscribe(queue)

        async def missed(since: int) -> list[tuple[int, dict[str, Any]]]:
            return await asyncio.to_thread(journal.snapshots, scene_id, since)

        body = event_stream(queue, after, missed, config.keepalive,
                            lambda: host.unsubscribe(queue))
        return StreamingResponse(body, media_type="text/event-stream",
                                 headers={"Cache-Control": "no-store",
                                          "X-Accel-Buffering": "no"})

    from kb_expect.service.jobs import JobManager, job_routes

    # projection jobs read meshes from the data folder only, as the scenes do
    jobs = JobManager(max_queued=config.limits.jobs,
                      mesh_roots=[str(config.data)] if config.data is not None else [])
    app.state.jobs = jobs
    app.include_router(job_routes(jobs), dependencies=[Depends(authorized)],
                       responses=_ERRORS)
    app.include_router(api)
    _dashboard(app)
    app.add_middleware(BodyLimit, limit=config.limits.body)
    return app


def _dashboard(app: FastAPI) -> None:
    """``GET /`` (the page) and ``GET /static/{file}`` (what it loads): no token, no data."""
    from fastapi.staticfiles import StaticFiles

    @app.get("/", include_in_schema=False)
    async def index() -> Response:
        page = STATIC / "index.html"
        if not page.is_file():
            raise NotFoundError("path: the dashboard is not installed")
        return FileResponse(page, headers={"Cache-Control": "no-cache"})

    app.mount("/static", StaticFiles(directory=STATIC, check_dir=False), name="static")


def _error(status: int, message: str, headers: dict[str, str] | None = None) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status, headers=headers)


def _handlers(app: FastAPI) -> None:
    """Every failure as ``{"error": "<field>: ..."}``, never a stack trace."""

    async def unauthorized(request: Request, exc: Exception) -> Response:
        return _error(401, str(exc), {"WWW-Authenticate": "Bearer"})

    async def bad_input(request: Request, exc: Exception) -> Response:
        assert isinstance(exc, InputError)
        status = 400 if isinstance(exc, BadBody) else getattr(exc, "status", 422)
        return _error(status, exc.render())

    async def not_found(request: Request, exc: Exception) -> Response:
        return _error(404, str(exc))

    async def known(request: Request, exc: Exception) -> Response:
        return _error(422, " ".join(str(exc).split()))

    async def validation(request: Request, exc: Exception) -> Response:
        assert isinstance(exc, RequestValidationError)
        first = exc.errors()[0] if exc.errors() else {}
        where = ".".join(str(p) for p in first.get("loc", ()) if p not in ("body", "query",
                                                                             "path"))
        return _error(422, f"{where or 'request'}: {first.get('msg', 'invalid')}")

    async def http(request: Request, exc: Exception) -> Response:
        assert isinstance(exc, StarletteHTTPException)
        if exc.status_code == 404:
            return _error(404, f"path: no route {request.method} {request.url.path}")
        if exc.status_code == 405:
            return _error(405, f"method: {request.method} is not allowed on "
                               f"{request.url.path}")
        return _error(exc.status_code, f"request: {exc.detail}")

    async def internal(request: Request, exc: Exception) -> Response:
        return _error(500, f"internal: {type(exc).__name__}: "
                           f"{' '.join(str(exc).split())[:300]}")

    app.add_exception_handler(Unauthorized, unauthorized)
    app.add_exception_handler(InputError, bad_input)
    app.add_exception_handler(NotFoundError, not_found)
    app.add_exception_handler(KbExpectError, known)
    app.add_exception_handler(RequestValidationError, validation)
    app.add_exception_handler(StarletteHTTPException, http)
    app.add_exception_handler(Exception, internal)


