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
      or a ROS bag (a ROS 2 bag folder with its ``metadata.yaml``, or a ``.db3``,
      ``.mcap`` or ROS 1 ``.bag`` file: :func:`kb_expect.io.bag.is_bag`);
  ``topics``
      for a bag, its **topic map**: the path of the map file (a string; format
      ``kb-expect/topics@1``, :mod:`kb_expect.io.topics`), which says which topic carries
      what; ``batch replay --topics MAP.yaml`` gives the map of every bag input that has
      none of its own (an events file never gets it), and a bag with no map at all is
      that input's error line;
  ``id``
      the input's name in the results (default: ``world``, and ``world`` + ``events`` when
      both are given);

  relative paths are taken from the manifest's folder, and any other field is an error
  naming the manifest's line and the field;
* a **glob pattern** (``runs/*/world.yaml``, ``**`` for any depth) that is no existing
  file: the files it matches, sorted, but for the ``metadata.yaml`` of ROS 2 bag folders
  (``runs/**/*.yaml`` finds those too); a pattern that matches nothing is an error;
* otherwise a **world file** or a bundled world's name, as it is (a missing file becomes
  that input's error line, not the batch's).

For ``batch replay``, a world that comes without ``events`` (from a folder, a glob or by
itself) is replayed with the log next to it: the events file ``NAME.jsonl`` for
``NAME.yaml``, else the first bag of :data:`SIBLING_BAGS` (the ROS 2 bag folder ``NAME/``,
then ``NAME.db3``, ``NAME.mcap``, ``NAME.bag``) that is there; if there is none, that
input's line says so. A bag found so has the ``--topics`` map.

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
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from kb_expect.base.files import os_problem
from kb_expect.errors import InputError
from kb_expect.io.bag import BAG_SUFFIXES, is_bag

__all__ = ["BatchInput", "gather", "read_manifest", "WORLD_SUFFIXES",
           "MANIFEST_SUFFIX", "BAG_SUFFIXES", "SIBLING_BAGS"]

WORLD_SUFFIXES = (".yaml", ".yml", ".json")
"""The names of world files that a folder contributes."""

MANIFEST_SUFFIX = ".jsonl"
"""An INPUT whose name ends so is a manifest."""

SIBLING_BAGS = ("", ".db3", ".mcap", ".bag")
"""The suffixes, in the order they are tried, of a bag next to a world without a log:
``NAME`` (a ROS 2 bag folder), ``NAME.db3``, ``NAME.mcap``, ``NAME.bag``."""

_FIELDS = ("id", "world", "events", "topics")


@dataclass(frozen=True, slots=True)
class BatchInput:
    """One input of a batch: its id, its world, and (for a replay) its log and, for a bag,
    the path of its topic map."""

    id: str
    world: str
    events: str | None = None
    topics: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """The fields of the input that a result line starts with."""
        d: dict[str, Any] = {"id": self.id, "world": self.world}
        if self.events is not None:
            d["events"] = self.events
        return d


def _is_pattern(text: str) -> bool:
    return any(c in text for c in "*?[")


BAG_METADATA_KEY = "rosbag2_bagfile_information"
"""The top key of a ROS 2 bag folder's ``metadata.yaml``."""


def _bag_metadata(path: str) -> bool:
    """Whether ``path`` is a ROS 2 bag folder's ``metadata.yaml`` (a glob such as
    ``logs/**/*.yaml`` finds those beside the worlds): named so, and its first lines hold
    :data:`BAG_METADATA_KEY`. A world of that name is kept.

    >>> import pathlib, tempfile
    >>> bag = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (bag / "metadata.yaml").write_text("rosbag2_bagfile_information:\\n  version: 5\\n")
    >>> _bag_metadata(str(bag / "metadata.yaml")), _bag_metadata(str(bag / "world.yaml"))
    (True, False)
    """
    if Path(path).name != "metadata.yaml":
        return False
    try:
        with open(path, "rb") as f:
            head = f.read(4096)
    except OSError:
        return False  # then it is that input's own error line
    return BAG_METADATA_KEY.encode() in head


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
            if not isinstance(raw, str) or not raw or "\x00" in raw:
                raise InputError(f"must be the path of a topic map file (a string), got "
                                 f"{raw!r}", file=where, line=number, field="topics")
            topics = raw if Path(raw).is_absolute() else str(base / raw)
        default_id = world if events is None else f"{world} {events}"
        ident = (_text_field(entry["id"], "id", where, number) if "id" in entry
                 else default_id)
        found.append(BatchInput(ident, world, events, topics))
    return found


def _sibling_log(world: Path) -> str | None:
    """The log next to a world: ``NAME.jsonl``, else the first bag of :data:`SIBLING_BAGS`."""
    events = world.with_suffix(MANIFEST_SUFFIX)
    if events.is_file():
        return str(events)
    for suffix in SIBLING_BAGS:
        bag = world.with_suffix(suffix)
        if bag != world and is_bag(bag) and bag.exists():
            return str(bag)
    return None


def _with_events(item: BatchInput, topics: str | None) -> BatchInput:
    """A world of a replay without a log gets the log next to it, if any; a bag without a
    topic map gets ``topics`` (``--topics``)."""
    if item.events is None:
        item = replace(item, events=_sibling_log(Path(item.world)))
    if item.topics is None and topics is not None and item.events is not None \
            and is_bag(item.events):
        item = replace(item, topics=topics)
    return item


def gather(texts: Sequence[str], *, replay: bool = False,
           topics: str | None = None) -> list[BatchInput]:
    r"""Every input that the command line's ``INPUTS`` name (see the module docstring), in
    their order; an :class:`InputError` naming ``INPUTS`` (or the manifest's line) for none
    at all, a pattern that matches nothing, a bad manifest, or an id given twice.

    With ``replay``, each world without a log gets the one next to it, and each bag
    without a topic map gets ``topics`` (the path of a topic map file: ``kb-expect batch
    replay --topics``).

    >>> import pathlib, tempfile
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (folder / "runs.jsonl").write_text(
    ...     '{"id": "a", "world": "patrol", "events": "a.mcap"}\n'
    ...     '{"id": "b", "world": "patrol", "events": "b.mcap", "topics": "b_map.yaml"}\n'
    ...     '{"id": "c", "world": "patrol", "events": "c.jsonl"}\n')
    >>> items = gather([str(folder / "runs.jsonl")], replay=True, topics="all_map.yaml")
    >>> [(i.id, i.topics and pathlib.Path(i.topics).name) for i in items]
    [('a', 'all_map.yaml'), ('b', 'b_map.yaml'), ('c', None)]
    """
    if topics is not None and (not isinstance(topics, str) or not topics
                               or "\x00" in topics):
        raise InputError(f"must be the path of a topic map file, got {topics!r}",
                         field="--topics")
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
                             if Path(m).is_file() and not _bag_metadata(m))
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
    if not replay:
        return found
    return [_with_events(i, topics) for i in found]
