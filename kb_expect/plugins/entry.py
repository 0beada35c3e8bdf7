"""The installed entry points of one plug-in group, one per name.

The three plug-in groups (``kb_expect.sources``, ``kb_expect.commands``, ``kb_expect.jobs``)
are read the same way: every entry point of the group, in a deterministic order (by name,
then by target), and where two distributions register one name differently, a warning and
the first kept, so a clash never crashes the host.

>>> from importlib.metadata import EntryPoint
>>> eps = [EntryPoint("b", "pkg.b:B", "g"), EntryPoint("a", "pkg.a:A", "g"),
...        EntryPoint("a", "pkg.a:A", "g")]
>>> [ep.name for ep in by_name("g", "thing", eps)]
['a', 'b']
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from importlib.metadata import EntryPoint, entry_points

__all__ = ["by_name"]


def by_name(group: str, what: str, eps: Iterable[EntryPoint] | None = None,
            stacklevel: int = 3) -> list[EntryPoint]:
    """The entry points of ``group`` (or ``eps``), one per name, sorted by name.

    A name registered twice with different targets is warned about (``<what> 'x' is
    registered twice (a and b); using the first``) and the first target, in sorted order,
    kept; the same target twice (one distribution seen twice on the path) is kept once
    without a word.
    """
    found = entry_points(group=group) if eps is None else eps
    chosen: dict[str, EntryPoint] = {}
    for ep in sorted(found, key=lambda e: (e.name, e.value)):
        if ep.name in chosen:
            if chosen[ep.name].value != ep.value:
                warnings.warn(f"{what} {ep.name!r} is registered twice "
                              f"({chosen[ep.name].value} and {ep.value}); using the first",
                              stacklevel=stacklevel)
            continue
        chosen[ep.name] = ep
    return list(chosen.values())
