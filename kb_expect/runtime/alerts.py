"""Alerts: thresholds with hysteresis on any node, and alarms for critical expectations.

An :class:`AlertRule` watches one node of the tree (by its path of names, ``("situation",)``
for the root). It *raises* when the node's normality falls below ``below`` and *clears* only
when it climbs back above ``clear_above``, so a value hovering at the threshold does not
flap. Critical expectations below their threshold (the tree's ``alarms``) raise an alarm at
once and clear when they recover.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, ClassVar

from kb_expect.errors import InputError
from kb_expect.tree.nodes import NormalityNode

__all__ = ["AlertRule", "Alert", "AlertTracker"]


@dataclass(frozen=True, slots=True)
class AlertRule:
    """Raise when the node at ``path`` falls below ``below``; clear above ``clear_above``.

    >>> AlertRule.CLEAR_MARGIN
    0.1
    """

    CLEAR_MARGIN: ClassVar[float] = 0.1
    """How far above ``below`` a rule clears when no ``clear_above`` is given on the command
    line (``kb-expect replay --alert PATH=BELOW``: ``clear_above`` is ``BELOW + 0.1``, at
    most 1), in normality (a number in [0, 1]); the defaults here keep the same margin."""

    path: tuple[str, ...] = ("situation",)
    below: float = 0.5
    clear_above: float = 0.6

    def __post_init__(self) -> None:
        if not 0.0 <= self.below <= self.clear_above <= 1.0:
            raise InputError(f"need 0 <= below <= clear_above <= 1, got {self.below!r}, "
                             f"{self.clear_above!r}", field="alert")


@dataclass(frozen=True, slots=True)
class Alert:
    """An alert raised or cleared at time ``t``."""

    t: float
    kind: str          # "threshold" or "critical"
    state: str         # "raised" or "cleared"
    node: str          # the node's path joined by '/', or the critical expectation's id
    normality: float | None

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready form."""
        return {"t": self.t, "kind": self.kind, "state": self.state, "node": self.node,
                "normality": self.normality}


def _at(tree: NormalityNode, path: tuple[str, ...]) -> NormalityNode | None:
    if not path or path[0] != tree.name:
        return None
    node = tree
    for name in path[1:]:
        node = next((c for c in node.children if c.name == name), None)  # type: ignore[assignment]
        if node is None:
            return None
    return node


class AlertTracker:
    """Turns successive trees into alert transitions."""

    def __init__(self, rules: tuple[AlertRule, ...] = (), *,
                 raised: Iterable[str] = ()) -> None:
        """``raised``: the threshold alerts (node paths joined by ``/``) already raised and
        not yet cleared, as a resumed run left them; their hysteresis decides the next
        transitions. Paths no rule watches are ignored. (The alarms of critical expectations
        follow the last tree alone.)"""
        self.rules = rules
        watched = {"/".join(rule.path) for rule in rules}
        self._raised: set[str] = set(raised) & watched
        self._alarms: set[str] = set()

    @property
    def active(self) -> list[str]:
        """The nodes and critical ids currently in alert, sorted."""
        return sorted(self._raised | self._alarms)

    def update(self, t: float, tree: NormalityNode) -> list[Alert]:
        """The alerts raised or cleared by this tree."""
        out: list[Alert] = []
        for rule in self.rules:
            key = "/".join(rule.path)
            node = _at(tree, rule.path)
            value = None if node is None else node.normality
            if value is None:
                continue  # unknown neither raises nor clears
            if key not in self._raised and value < rule.below:
                self._raised.add(key)
                out.append(Alert(t, "threshold", "raised", key, value))
            elif key in self._raised and value > rule.clear_above:
                self._raised.discard(key)
                out.append(Alert(t, "threshold", "cleared", key, value))
        now = {a.key: a.normality for a in tree.alarms}
        for id in sorted(set(now) - self._alarms):
            out.append(Alert(t, "critical", "raised", id, now[id]))
        for id in sorted(self._alarms - set(now)):
            node = tree.find(id)
            out.append(Alert(t, "critical", "cleared", id, node.normality if node else None))
        self._alarms = set(now)
        return out
