"""The violation record a monitor hands its history: made once, recorded many times.

A lasting violation is the same from one snapshot to the next. The monitor
(:mod:`kb_expect.runtime.monitor`) makes one :class:`StoredViolation` for each violated leaf
and hands the same record in again at every snapshot while the leaf lasts; a history
(:class:`kb_expect.runtime.history.HistoryStore`) checks and encodes a record's row the first
time and keeps it on the record (:attr:`StoredViolation.row`), so a lasting violation costs
its encoding once. The record lives here, below both, so that the monitor does not depend
on the store: any history that takes mappings works with it, and ignores ``row``.

Examples
--------
>>> v = StoredViolation({"id": "demo:dry", "source": "demo", "subjects": ["floor"],
...                      "statement": "the floor is dry", "normality": 0.0,
...                      "evidence": "wet", "path": ["situation", "dry"]})
>>> v["subjects"], v["path"], v.row
(('floor',), ('situation', 'dry'), None)
>>> dict(v) == dict(StoredViolation(v))
True
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

__all__ = ["StoredViolation"]


class StoredViolation(Mapping[str, Any]):
    """An immutable violation mapping (the keys of
    :meth:`kb_expect.tree.nodes.Violation.to_dict`, with ``subjects`` and ``path`` as
    tuples).

    A lasting violation is the same from one snapshot to the next; handing the same
    ``StoredViolation`` to :meth:`~kb_expect.runtime.history.HistoryStore.record` again
    lets the store check and encode its row once (in ``row``) instead of at every snapshot.
    It cannot change afterwards.
    """

    __slots__ = ("_data", "row")

    def __init__(self, violation: Mapping[str, Any]) -> None:
        data = dict(violation)
        for key in ("subjects", "path"):
            if isinstance(data.get(key), list):
                data[key] = tuple(data[key])
        self._data = data
        self.row: tuple[Any, ...] | None = None
        """The checked, encoded row (without run, seq and rank), set by the history the
        first time it records this violation."""

    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)
