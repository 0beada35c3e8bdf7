"""The reasoning service, ``kb-expect serve`` (SPEC §6): kb-expect over HTTP/JSON.

Its modules, one concept each:

* :mod:`~kb_expect.service.config`: :class:`~kb_expect.service.config.ServiceConfig`, where
  it listens, where it keeps its state, and its limits;
* :mod:`~kb_expect.service.auth`: the bearer token, where it comes from, how it is checked;
* :mod:`~kb_expect.service.scenes`: a scene's host (its session on a thread of its own)
  and the registry of scenes;
* :mod:`~kb_expect.service.stream`: the Server-Sent Events of a scene's snapshots;
* :mod:`~kb_expect.service.journal`: the SQLite journal that makes acknowledged work durable;
* :mod:`~kb_expect.service.jobs`: projection jobs in worker processes;
* :mod:`~kb_expect.service.app`: the FastAPI application, every route of SPEC §6;
* :mod:`~kb_expect.service.server`: uvicorn, the signals and the clean shutdown.

Nothing here is imported by ``import kb_expect``: the service needs the extra ``service``
(``pip install 'kb-expect[service]'``: FastAPI, uvicorn, httpx).
"""
