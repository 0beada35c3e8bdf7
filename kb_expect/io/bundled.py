"""The example worlds that ship inside the package, found by name from any folder.

The repository's ``worlds/`` folder is installed as the data package
``kb_expect.worlds_files``, so a wheel installed anywhere carries the paper's scenes:
``kb-expect check breakfast`` works without the checkout. A *world* is a ``<name>.yaml``
file; its event streams are the ``<name>_<what>.jsonl`` files beside it; files named
``<name>.activities.yaml`` are activity models (the ``human_activity`` source's), not worlds.

>>> [w.name for w in bundled_worlds()][:2]
['breakfast', 'iai_kitchen']
>>> resolve_world("breakfast").name
'breakfast.yaml'
>>> [p.name for p in bundled_worlds()[0].events]
['breakfast_bump.jsonl']
>>> resolve_world(Path("patrol")) == bundled_file("patrol.yaml")  # a name, as a path too
True
>>> resolve_world("brekfast")  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
kb_expect.errors.InputError: world: no file 'brekfast' and no bundled world ... (bundled: ...)
"""

from __future__ import annotations

import importlib.resources
import os
from dataclasses import dataclass
from pathlib import Path

from kb_expect.errors import InputError

__all__ = ["BundledWorld", "bundled_folder", "bundled_file", "bundled_worlds", "resolve_world"]

_ACTIVITIES = ".activities.yaml"


@dataclass(frozen=True)
class BundledWorld:
    """One bundled world: its name, its file, what its header comment says, and the event
    streams that go with it."""

    name: str
    path: Path
    description: str
    events: tuple[Path, ...]

    def to_dict(self) -> dict[str, object]:
        """The JSON form that ``kb-expect worlds --format json`` prints."""
        return {"name": self.name, "path": str(self.path), "description": self.description,
                "events": [p.name for p in self.events]}


def bundled_folder() -> Path:
    """The folder of the bundled worlds (inside the installed package, or the checkout's
    ``worlds/`` in an editable install)."""
    return Path(str(importlib.resources.files("kb_expect.worlds_files")))


def bundled_file(name: str) -> Path:
    """A bundled file by its file name (``"breakfast_bump.jsonl"``, or the activity model
    ``"morning_routine.activities.yaml"``); :class:`InputError` listing what there is."""
    path = bundled_folder() / name
    if "/" in name or "\\" in name or not path.is_file():
        have = sorted(p.name for p in bundled_folder().iterdir()
                      if p.suffix in (".yaml", ".jsonl"))
        raise InputError(f"no bundled file {name!r}; bundled: {', '.join(have)}")
    return path


def _description(path: Path) -> str:
    """The world file's leading comment, joined into one line."""
    lines = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("#").strip())
    return " ".join(part for part in lines if part)


def bundled_worlds() -> list[BundledWorld]:
    """Every bundled world, sorted by name."""
    folder = bundled_folder()
    worlds = []
    for path in sorted(folder.glob("*.yaml")):
        if path.name.endswith(_ACTIVITIES):
            continue
        events = tuple(sorted(folder.glob(f"{path.stem}_*.jsonl")))
        worlds.append(BundledWorld(path.stem, path, _description(path), events))
    return worlds


def resolve_world(arg: str | os.PathLike[str]) -> Path:
    """The world file that a command-line argument names: an existing path as it is, else
    a bundled world's name (``breakfast`` or ``breakfast.yaml``).

    Raises :class:`InputError` naming both readings when it is neither, e.g.
    ``world: no file 'brekfast' and no bundled world of that name (bundled: ...)``.
    """
    path = Path(arg)
    if path.exists() or path.is_symlink():
        return path
    text = os.fspath(arg)
    name = text[:-5] if text.endswith(".yaml") else text
    for world in bundled_worlds():
        if world.name == name:
            return world.path
    names = ", ".join(w.name for w in bundled_worlds())
    raise InputError(f"world: no file {text!r} and no bundled world of that name "
                     f"(bundled: {names})")
