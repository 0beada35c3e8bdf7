"""The inputs of ``kb-expect batch``: worlds (and their logs) from folders, globs and
manifests.

Each ``INPUT`` on the command line is, in this order of precedence:

* a **folder**: every world file directly in it (``*.yaml``, ``*.yml``, ``*.json``), sorted
  by name;
* a **manifest**, a file whose name ends in ``.jsonl`` (world files never do): one JSON
  object a line (blank lines and lines starting with ``#`` are skipped), with the fields

  ``world`` (required)
      the world file, or a bundled world's name;
  ``events``
      the log to replay with it (``batch replay``): a SPEC §3 event stream (JSON Lines),
      or a ROS bag (``.bag``, ``.mcap``, ``.db3``, read by ``kb_expect.io.bag`` where that
      module is installed);
  ``topics``
      for a bag, the topics to read (a list of strings; default all the topic map has);
  ``id``
      the input's name in the results (default: ``world``, and ``world`` + ``events`` when
      both are given);

  relative paths are taken from the manifest's folder, and any other field is an error
  naming the manifest's line and the field;
* a **glob pattern** (``runs/*/world.yaml``, ``**`` for any depth) that is no existing
  file: the files it matches, sorted; a pattern that matches nothing is an error;
* otherwise a **world file** or a bundled world's name, as it is (a missing file becomes
  that input's error line, not the batch's).

For ``batch replay``, a world that comes without ``events`` (from a folder, a glob or by
itself) is replayed with the events file next to it: ``NAME.jsonl`` for ``NAME.yaml``; if
there is none, that input's line says so.

Every input has an **id**, unique in the batch (two inputs of one id are an error): the
results are keyed by it, and ``--resume`` skips the ids already written.

Examples
--------
>>> import pathlib, tempfile
>>> folder = pathlib.Path(tempfile.mkdtemp())
>>> _ = (folder / "b.yaml").write_text("x"), (folder / "a.json").write_text("x")
>>> [i.id for i in gather([str(folder)])] == [str(folder / "a.json"), str(folder / "b.yaml")]
True
"""

from __future__ import annotations

import glob
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from kb_expect.base.files import os_problem
from kb_expect.errors import InputError

__all__ = ["BatchInput", "gather", "read_manifest", "WORLD_SUFFIXES", "MANIFEST_SUFFIX",
           "BAG_SUFFIXES"]

WORLD_SUFFIXES = (".yaml", ".yml", ".json")
"""The names of world files that a folder contributes."""

MANIFEST_SUFFIX = ".jsonl"
"""An INPUT whose name ends so is a manifest."""

BAG_SUFFIXES = (".bag", ".mcap", ".db3")
"""Logs that are ROS bags, not event streams."""

_FIELDS = ("id", "world", "events", "topics")


@dataclass(frozen=True, slots=True)
class BatchInput:
    """One input of a batch: its id, its world, and (for a replay) its log and topics."""

    id: str
    world: str
    events: str | None = None
    topics: tuple[str, ...] | None = None

    def to_dict(self) -> dict[str, Any]:
        """The fields of the input that a result line starts with."""
        d: dict[str, Any] = {"id": self.id, "world": self.world}
        if self.events is not None:
            d["events"] = self.events
        return d


def _is_pattern(text: str) -> bool:
    return any(c in text for c in "*?[")


def _folder_worlds(folder: Path) -> list[str]:
    try:
        names = sorted(p for p in folder.iterdir()
                       if p.suffix.lower() in WORLD_SUFFIXES and p.is_file())
    except OSError as exc:
        raise InputError(f"{folder}: cannot be listed: {os_problem(exc)}",
                         field="INPUTS") from None
    return [str(p) for p in names]


def _text_field(value: Any, name: str, where: str, number: int) -> str:
    if not isinstance(value, str) or not value or "\x00" in value:
        raise InputError(f"must be a non-empty string, got {value!r}", file=where,
                         line=number, field=name)
    return value


def read_manifest(path: Path) -> list[BatchInput]:
    """The inputs a manifest lists (see the module docstring), in its order."""
    where = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        problem = os_problem(exc) if isinstance(exc, OSError) else "is not UTF-8 text"
        raise InputError(problem, file=where) from None
    base = path.parent
    found: list[BatchInput] = []
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        try:
            entry = json.loads(line)
        except json.JSONDecodeError as exc:
            raise InputError(f"is not JSON: {exc.msg}", file=where, line=number) from None
        if not isinstance(entry, dict):
            raise InputError(f"must be a JSON object with a 'world', got "
                             f"{type(entry).__name__}", file=where, line=number)
        unknown = sorted(set(entry) - set(_FIELDS))
        if unknown:
            raise InputError(f"unknown field (a manifest line has {', '.join(_FIELDS)})",
                             file=where, line=number, field=unknown[0])
        if "world" not in entry:
            raise InputError("is required", file=where, line=number, field="world")
        world = _text_field(entry["world"], "world", where, number)
        if not Path(world).is_absolute() and (base / world).exists():
            world = str(base / world)
        events = None
        if entry.get("events") is not None:
            events = _text_field(entry["events"], "events", where, number)
            if not Path(events).is_absolute():
                events = str(base / events)
        topics = None
        if entry.get("topics") is not None:
            raw = entry["topics"]
            if not isinstance(raw, list) or not all(isinstance(t, str) and t for t in raw):
                raise InputError(f"must be a list of topic names, got {raw!r}", file=where,
                                 line=number, field="topics")
            topics = tuple(raw)
        default_id = world if events is None else f"{world} {events}"
        ident = (_text_field(entry["id"], "id", where, number) if "id" in entry
                 else default_id)
        found.append(BatchInput(ident, world, events, topics))
    return found


def _with_events(item: BatchInput) -> BatchInput:
    """A world of a replay without a log: the log next to it (``NAME.jsonl``), if any."""
    if item.events is not None:
        return item
    sibling = Path(item.world).with_suffix(MANIFEST_SUFFIX)
    return BatchInput(item.id, item.world, str(sibling) if sibling.is_file() else None,
                      item.topics)


def gather(texts: Sequence[str], *, replay: bool = False) -> list[BatchInput]:
    """Every input that the command line's ``INPUTS`` name (see the module docstring), in
    their order; an :class:`InputError` naming ``INPUTS`` (or the manifest's line) for none
    at all, a pattern that matches nothing, a bad manifest, or an id given twice."""
    if not texts:
        raise InputError("give at least one world, folder, glob or manifest", field="INPUTS")
    found: list[BatchInput] = []
    for text in texts:
        if not isinstance(text, str) or not text or "\x00" in text:
            raise InputError(f"must be a path or a pattern, got {text!r}", field="INPUTS")
        path = Path(text)
        if path.is_dir():
            worlds = _folder_worlds(path)
            if not worlds:
                raise InputError(f"{text}: the folder holds no world file "
                                 f"({', '.join(WORLD_SUFFIXES)})", field="INPUTS")
            found += [BatchInput(w, w) for w in worlds]
        elif path.suffix.lower() == MANIFEST_SUFFIX and path.is_file():
            found += read_manifest(path)
        elif _is_pattern(text) and not path.exists():
            matches = sorted(m for m in glob.glob(text, recursive=True)
                             if Path(m).is_file())
            if not matches:
                raise InputError(f"{text}: the pattern matches no file", field="INPUTS")
            found += [BatchInput(m, m) for m in matches]
        else:
            found.append(BatchInput(text, text))
    seen: set[str] = set()
    for item in found:
        if item.id in seen:
            raise InputError(f"the input {item.id!r} is given twice (each id must be "
                             "unique: give a manifest's lines their own 'id')", field="INPUTS")
        seen.add(item.id)
    return [_with_events(i) for i in found] if replay else found
