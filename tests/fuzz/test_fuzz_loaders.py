"""Fuzz the loaders in-process (issue 12): every input is accepted or refused with an
:class:`~kb_expect.errors.InputError` of one non-empty line; nothing else is raised and
nothing hangs.

World documents go through ``parse_world`` (as Python objects) and ``load_world`` (as YAML
and JSON files, now and then damaged as bytes); event lines through ``parse_event`` (and,
when accepted, ``apply_event``); whole streams through ``read_events``, whose errors must
name the file and the line. Types are checked against the default ontology. No physics runs
here (no sources): a native crash in FCL or PyBullet would take pytest down with it, so
that is :mod:`tests.fuzz.test_fuzz_cli`'s job.

Hypothesis' ``deadline`` is no hard timeout, so each call runs under ``SIGALRM``
(:func:`time_limit`), which raises :class:`Hang` (a ``BaseException``: code that catches
``Exception`` and re-raises it as an ``InputError`` cannot hide a hang) and fails the
example.
"""

from __future__ import annotations

import io
import json
import signal
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from kb_expect.errors import InputError
from kb_expect.io.events import apply_event, parse_event, read_events
from kb_expect.io.world import load_world, parse_world
from kb_expect.ontology.hierarchy import default_ontology

from .strategies import (
    EVENT_WORLD,
    PROFILE,
    event_lines,
    event_streams,
    fuzz_settings,
    materialize,
    mutated_worlds,
    to_json,
    to_yaml,
    write_meshes,
)

LIMIT = 10.0 if PROFILE == "ci" else 20.0
"""Seconds one call may take (generous: CI machines are shared and slow)."""

ONTOLOGY = default_ontology()


class Hang(BaseException):
    """Raised by SIGALRM inside a call that took longer than :data:`LIMIT`."""


@contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    def ring(signum: int, frame: Any) -> None:
        raise Hang(f"no answer within {seconds:g} s")

    old = signal.signal(signal.SIGALRM, ring)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def check_message(exc: InputError) -> str:
    """The error's one-line form, checked: non-empty, one line."""
    msg = str(exc)
    assert isinstance(exc.message, str) and exc.message.strip(), f"empty message: {exc!r}"
    assert msg.strip(), f"empty message: {exc!r}"
    lines = msg.splitlines()
    assert len(lines) == 1 and lines[0] == msg, f"the message is not one line: {msg!r:.2000}"
    return msg


def accepted_or_refused(call: Callable[[], Any]) -> tuple[Any, InputError | None]:
    """``(result, None)`` if ``call`` accepted its input, ``(None, error)`` if it refused it
    with a good InputError; any other exception, or a hang, fails the example."""
    start = time.monotonic()
    try:
        with time_limit(LIMIT):
            try:
                return call(), None
            except InputError as exc:
                check_message(exc)
                return None, exc
    except Hang:
        pytest.fail(f"hang: no answer within {LIMIT:g} s "
                    f"(stopped after {time.monotonic() - start:.1f} s)")


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A world folder holding the meshes the strategies name (see ``MESH_FILES``)."""
    return write_meshes(tmp_path_factory.mktemp("fuzz_loaders") / "worlds")


# -- worlds -------------------------------------------------------------------------------------

@fuzz_settings(ci=250, long=5000)
@given(doc=mutated_worlds(), with_file=st.booleans())
def test_parse_world_accepts_or_refuses(folder: Path, doc: Any, with_file: bool) -> None:
    """A document as Python objects; with a file (its folder holds the meshes), or without
    one (mesh paths are then relative to the working directory, outside every allowed
    folder)."""
    value = materialize(doc)
    file = folder / "world.yaml" if with_file else None
    accepted_or_refused(lambda: parse_world(value, file=file, ontology=ONTOLOGY))


_BYTE_DAMAGE = st.sampled_from(["none"] * 6 + ["truncate", "bom", "nul", "invalid_utf8",
                                                "crlf", "tabs", "cr", "latin1"])


def _damage(data: bytes, how: str, where: int) -> bytes:
    if how == "truncate":
        return data[:where % max(1, len(data))]
    if how == "bom":
        return b"\xef\xbb\xbf" + data
    if how == "nul":
        i = where % max(1, len(data))
        return data[:i] + b"\0" + data[i:]
    if how == "invalid_utf8":
        i = where % max(1, len(data))
        return data[:i] + b"\xff\xfe\xc3" + data[i:]
    if how == "crlf":
        return data.replace(b"\n", b"\r\n")
    if how == "cr":
        return data.replace(b"\n", b"\r")
    if how == "tabs":
        return data.replace(b"  - ", b"\t- ").replace(b"    ", b"\t")
    if how == "latin1":
        return data.decode("utf-8").encode("latin-1", errors="replace") if data else data
    return data


@fuzz_settings(ci=250, long=4000)
@given(doc=mutated_worlds(), suffix=st.sampled_from([".yaml", ".json", ".yml", ".JSON"]),
       how=_BYTE_DAMAGE, where=st.integers(0, 10**6))
def test_load_world_files_accepts_or_refuses(folder: Path, doc: Any, suffix: str, how: str,
                                             where: int) -> None:
    text = to_json(doc) if suffix.lower() == ".json" else to_yaml(doc)
    path = folder / f"world{suffix}"
    path.write_bytes(_damage(text.encode("utf-8"), how, where))
    scene, error = accepted_or_refused(lambda: load_world(path, ontology=ONTOLOGY))
    if error is not None:
        assert error.file is not None and Path(error.file).name == path.name, \
            f"the error does not name the file: {error}"


# -- events -------------------------------------------------------------------------------------

def _event_scene(folder: Path) -> Any:
    return parse_world(materialize(EVENT_WORLD), file=folder / "events.yaml", ontology=ONTOLOGY)


@fuzz_settings(ci=400, long=5000)
@given(line=event_lines())
def test_parse_event_accepts_or_refuses(folder: Path, line: str) -> None:
    scene = _event_scene(folder)
    event, error = accepted_or_refused(lambda: parse_event(line, scene))
    if error is None:  # a checked event applies without error
        accepted_or_refused(lambda: apply_event(scene, event))
        frame = json.dumps({"t": event.t})
        after, error = accepted_or_refused(lambda: parse_event(frame, scene))
        assert error is None, f"the scene no longer takes a plain frame after: {error}"


@fuzz_settings(ci=120, long=1500)
@given(lines=event_streams(max_lines=8, deep=True), blank=st.booleans())
def test_read_events_names_file_and_line(folder: Path, lines: list[str], blank: bool) -> None:
    scene = _event_scene(folder)
    text = ("\n\n" if blank else "\n").join(lines) + "\n"
    events, error = accepted_or_refused(
        lambda: [apply_event(scene, e) or e  # each applied before the next is read
                 for e in read_events(io.StringIO(text), scene, file="events.jsonl")])
    if error is not None:
        assert error.file == "events.jsonl", f"the error does not name the file: {error}"
        assert error.line is not None, f"the error does not name the line: {error}"
        assert 1 <= error.line <= text.count("\n"), f"line {error.line} is not in the file"
        assert str(error).startswith(f"events.jsonl:{error.line}: "), str(error)
