"""The four naive-physics rules as expectations, and the hook that says when they are due.

Each expectation is about one movable body and measures it through the source's
:class:`~.analysis.Analysis` of the scene (see the package docstring for the rules and
thresholds). A body's support changes when a neighbour moves, and its neighbours change as
things move, so a fixed list of ``reads`` keys cannot say when it must be revalidated:
each expectation has an :class:`kb_expect.expectations.hooks.OnTrigger` hook on its analysis's
:class:`StampTrigger`, which the pool asks once per validation which bodies' contacts, loads
or stacks changed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

from kb_expect.expectations.expectation import Expectation, Measurement, SceneView, Unknown
from kb_expect.expectations.hooks import OnTrigger
from kb_expect.expectations.status import Evidence

from .analysis import Analysis
from .contacts import Contact

__all__ = ["StampTrigger", "GradedRule", "LogicalRule", "supported",
           "not_floating", "no_interpenetration", "stack_stable", "RULES"]

Rule = Callable[[Analysis, str], Measurement]


@dataclass(frozen=True, eq=False)
class StampTrigger:
    """The question a pool asks once per validation for all the rules of one kind (a
    :class:`kb_expect.expectations.hooks.Trigger`): which bodies were stamped ``stamps`` after a
    token,
    the contact model's revision when the pool last asked."""

    analysis: Analysis
    stamps: str

    def mark(self) -> int:
        return self.analysis.model.revision

    def changed_since(self, token: Any) -> list[str]:
        self.analysis.sync()
        return [id for id, rev in self.analysis.stamps[self.stamps].items() if rev > token]


def trigger_of(analysis: Analysis, stamps: str) -> StampTrigger:
    """The one :class:`StampTrigger` of ``analysis`` for ``stamps`` (kept on the analysis)."""
    found = analysis.triggers.get(stamps)
    if found is None:
        found = analysis.triggers[stamps] = StampTrigger(analysis, stamps)
    return found  # type: ignore[no-any-return]


class GradedRule(Expectation):
    """A naive-physics rule about one body: a normality in [0, 1] from a measured margin."""

    type: ClassVar[str] = "graded"
    __slots__ = ("analysis", "rule")

    def __init__(self, id: str, statement: str, *, analysis: Analysis, rule: Rule,
                 **kwargs: Any) -> None:
        super().__init__(id, statement, **kwargs)
        self.analysis = analysis
        self.rule = rule

    def measure(self, scene: SceneView, t: float) -> Measurement | Unknown:
        return self.rule(self.analysis.check(scene), self.subjects[0])


class LogicalRule(GradedRule):
    """A naive-physics rule that holds (1) or not (0)."""

    type: ClassVar[str] = "logical"
    __slots__ = ()


_new = tuple.__new__  # Measurement(n, text) and Evidence(...) made without their __new__


def _names(ids: tuple[str, ...] | list[str]) -> str:
    return ", ".join(ids) if ids else "nothing"


def _count(ids: tuple[str, ...] | list[str]) -> str:
    return f"{len(ids)} {'body' if len(ids) == 1 else 'bodies'}"


def _position(m: float) -> str:
    if m == -math.inf:
        return "with no support polygon"
    return f"{abs(m):.3f} m {'inside' if m >= 0 else 'outside'} its support polygon"


# The evidence of each rule, formatted only when read (see kb_expect.expectations.status.Evidence):
# a
# monitor validates every body's rules and reports the few that are violated.

def _supported_text(m: float, corners: int, carriers: tuple[str, ...], full: float,
                    above: tuple[str, ...]) -> str:
    what = f" (with the {_count(above)} it carries: {_names(above)})" if above else ""
    return (f"centre of mass{what} {_position(m)} ({corners} corners, carried by "
            f"{', '.join(carriers)}; normality 1 from {full:.3g} m inside)")


def _touches_text(id: str, contacts: tuple[Contact, ...]) -> str:
    partners = sorted(c.b if c.a == id else c.a for c in contacts)
    gap = max(c.distance for c in contacts)
    return f"touches {', '.join(partners)} (largest gap {gap:.3f} m)"


def _penetrates_nothing_text(tol: float) -> str:
    return f"penetrates nothing (tolerance {tol:g} m)"


def _stack_text(under: tuple[str, ...], worst: str, carried: bool, m: float,
                full: float) -> str:
    where = _position(m) if carried else "with nothing carrying it"
    return (f"{_count(under)} under it ({_names(under)}); the worst, {worst}, bears its load "
            f"{where} (normality 1 from {full:.3g} m inside)")


def supported(a: Analysis, id: str) -> Measurement:
    """``supported(X)``: the centre of mass of X and what it carries over X's support
    polygon, graded by margin."""
    s = a.support(id)
    if not s.carriers:
        return Measurement(0.0, "nothing carries it")
    normality, m, full = a.load_grade(id)
    return _new(Measurement, (normality, _new(Evidence, (
        _supported_text, m, s.corners, s.carriers, full, a.load(id).above))))


def not_floating(a: Analysis, id: str) -> Measurement:
    """``not_floating(X)``: X touches something."""
    contacts = a.model.contacts.get(id)
    if contacts:
        return _new(Measurement, (1.0, _new(Evidence, (_touches_text, id,
                                                       tuple(contacts.values())))))
    return Measurement(0.0, f"touches nothing within {a.config.contact_tolerance:g} m")


def no_interpenetration(a: Analysis, id: str) -> Measurement:
    """``no_interpenetration(X)``: X sinks into no body deeper than the tolerance."""
    depth, other = a.deepest(id)
    tol = a.config.penetration_tolerance
    if other is None:
        return _new(Measurement, (1.0, _new(Evidence, (_penetrates_nothing_text, tol))))
    return Measurement(1.0 if depth <= tol else 0.0,
                       f"deepest penetration {depth:.4f} m, into {other} (tolerance {tol:g} m)")


def stack_stable(a: Analysis, id: str) -> Measurement:
    """``stack_stable(X)``: every movable body under X, recursively, bears its load inside
    its support polygon; the worst of them graded as ``supported``. Met when X stands on
    fixed bodies (or the floor) only."""
    under = a.beneath(id)
    if not under:
        return _new(Measurement, (1.0, "stands on fixed bodies only"))
    worst = min(under, key=lambda u: (a.load_grade(u)[0], u))
    normality, m, full = a.load_grade(worst)
    carried = bool(a.support(worst).carriers)
    return _new(Measurement, (normality if carried else 0.0, _new(Evidence, (
        _stack_text, tuple(under), worst, carried, m, full))))


RULES: dict[str, tuple[type[GradedRule], Rule, str, str]] = {
    "supported": (GradedRule, supported, "{id} is supported", "loaded"),
    "not_floating": (LogicalRule, not_floating, "{id} touches something", "touched"),
    "no_interpenetration": (LogicalRule, no_interpenetration,
                            "{id} does not sink into another body", "touched"),
    "stack_stable": (GradedRule, stack_stable,
                     "the stack under {id} is statically plausible", "stacked"),
}
"""Each rule: its expectation type, measurement, statement and the stamps that make it due
(see :attr:`~.analysis.Analysis.stamps`)."""


def make(rule: str, source: str, id: str, analysis: Analysis) -> GradedRule:
    """The expectation ``<source>:<rule>(<id>)``."""
    cls, measure, statement, stamps = RULES[rule]
    return cls(f"{source}:{rule}({id})", statement.format(id=id), analysis=analysis,
               rule=measure, subjects=(id,), reads=(f"pose:{id}",),
               hooks=(OnTrigger(trigger_of(analysis, stamps), id),))
