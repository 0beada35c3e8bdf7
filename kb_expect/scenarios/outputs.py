"""A demo's numbers over time: each validation's normality, per source and the paper's.

A scenario's figure in the paper plots the mean normality of *its own* expectations (the
kitchen's 15, the patrol's five, the morning routine's activity expectations); a demo runs
every available source, so it keeps three things for each validation: the root's normality,
the normality of each source's expectations (their mean, as
:func:`kb_expect.tree.views.by_source` groups them) and the *paper* normality, the mean of
the leaves whose ids match the scenario's ``paper`` patterns (:func:`paper_normality`).
Unknown leaves are left out of every mean; a mean over no known leaf is unknown (``None``,
an empty CSV cell), never 0 or 1.

Examples
--------
>>> from kb_expect import Session
>>> with Session("breakfast", ["geometry"]) as session:
...     session.feed({"t": 1.0, "pose": {"fork_1": {"position": [0.5, 0.3, 0.0]}}})
...     row = Row.of(session.validate(), ("geometry", "storage"), ("geometry:not_on_floor(*",))
>>> row.t, row.sources["storage"], row.paper < 1.0
(1.0, None, True)
"""

from __future__ import annotations

import csv
import fnmatch
import math
import re
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from kb_expect.runtime.monitor import Snapshot
from kb_expect.tree.nodes import NormalityNode
from kb_expect.tree.views import by_source

__all__ = ["Row", "paper_normality", "paper_matcher", "write_csv", "known_mean"]


def _leaves(node: NormalityNode) -> Iterator[NormalityNode]:
    if node.is_leaf:
        yield node
        return
    for child in node.children:
        yield from _leaves(child)


def paper_matcher(patterns: Sequence[str]) -> re.Pattern[str]:
    """One compiled expression for the ``fnmatch`` ``patterns`` (case-sensitive, as ids
    are); it matches nothing when there are none.

    >>> bool(paper_matcher(["human_activity:*"]).match("human_activity:dwell(person_1)"))
    True
    >>> bool(paper_matcher([]).match("anything"))
    False
    """
    if not patterns:
        return re.compile(r"(?!)")
    return re.compile("|".join(f"(?:{fnmatch.translate(p)})" for p in patterns))


def paper_normality(tree: NormalityNode, matcher: re.Pattern[str]) -> float | None:
    """The mean normality of the known leaves of ``tree`` whose ids ``matcher`` matches,
    or ``None`` when none of them is known."""
    values = [leaf.normality for leaf in _leaves(tree)
              if leaf.normality is not None and matcher.match(leaf.key)]
    return math.fsum(values) / len(values) if values else None


def known_mean(values: Iterable[float | None]) -> float | None:
    """The mean of the known values, ``None`` when there are none.

    >>> known_mean([1.0, None, 0.5]), known_mean([None])
    (0.75, None)
    """
    known = [v for v in values if v is not None]
    return math.fsum(known) / len(known) if known else None


@dataclass(frozen=True)
class Row:
    """One validation of a demo: its time and normalities (``None`` when unknown)."""

    t: float
    normality: float | None
    sources: dict[str, float | None]
    """Per source used (every one, in the order given): the mean of its leaves."""
    paper: float | None
    """The mean of the leaves matching the scenario's ``paper`` patterns."""

    @classmethod
    def of(cls, snap: Snapshot, sources: Sequence[str],
           paper: Sequence[str] | re.Pattern[str]) -> Row:
        """The row of a snapshot: ``sources`` are the names of the sources used (a source
        without an expectation in the tree gets ``None``), ``paper`` the patterns (or
        their :func:`paper_matcher`)."""
        matcher = paper if isinstance(paper, re.Pattern) else paper_matcher(paper)
        grouped = {c.key: c.normality for c in by_source(snap.tree).children}
        return cls(snap.t, snap.normality, {s: grouped.get(s) for s in sources},
                   paper_normality(snap.tree, matcher))


def _cell(value: float | None) -> str:
    return "" if value is None else repr(float(value))


def write_csv(path: str | Path, rows: Iterable[Row], sources: Sequence[str]) -> Path:
    """Write ``normality.csv``: ``t,normality,<each source>,paper``, one line a validation.

    Numbers are Python's shortest round-trip form (``float()`` gives back the value); an
    unknown is an empty cell; lines end in ``\\n``. Returns the path.
    """
    path = Path(path)
    with path.open("w", newline="", encoding="utf-8") as f:
        out = csv.writer(f, lineterminator="\n")
        out.writerow(["t", "normality", *sources, "paper"])
        for r in rows:
            out.writerow([repr(float(r.t)), _cell(r.normality),
                          *(_cell(r.sources.get(s)) for s in sources), _cell(r.paper)])
    return path
