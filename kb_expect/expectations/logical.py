"""Logical expectations: a proposition that holds (normality 1) or does not (0)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from kb_expect.errors import InputError
from kb_expect.expectations.expectation import Expectation, Measurement, SceneView, Unknown

__all__ = ["LogicalExpectation", "Proposition"]

Proposition = Callable[[SceneView, float], "bool | tuple[bool, str] | None"]
"""A function of the scene and the time: ``True``/``False``, or ``(holds, evidence)``, or
``None`` when it cannot be decided yet."""


_tuple_new = tuple.__new__
_HOLDS = Measurement(1.0, "holds")
_DOES_NOT_HOLD = Measurement(0.0, "does not hold")


class LogicalExpectation(Expectation):
    """A proposition: normality 1 if it holds, 0 if not.

    Parameters
    ----------
    holds:
        A :data:`Proposition`, or a constant ``bool`` (for a fact already known).
    **kwargs:
        As for :class:`~kb_expect.expectations.expectation.Expectation`.

    Examples
    --------
    >>> e = LogicalExpectation("paper:cup_on_table", "the cup is on the table", holds=True)
    >>> e.validate(None, 0.0).normality
    1.0
    """

    type = "logical"
    __slots__ = ("holds",)

    def __init__(self, id: str, statement: str, *, holds: Proposition | bool,
                 **kwargs: Any) -> None:
        super().__init__(id, statement, **kwargs)
        if not (callable(holds) or isinstance(holds, bool)):
            raise InputError(f"must be a bool or a function (scene, t), got {holds!r}",
                             field="holds")
        self.holds = holds

    def measure(self, scene: SceneView, t: float) -> Measurement | Unknown:
        holds = self.holds
        value = holds if holds is True or holds is False else holds(scene, t)
        if type(value) is tuple and len(value) == 2:  # (holds, evidence): the common answer
            ok, evidence = value
            if ok is True:
                return _tuple_new(Measurement, (1.0, evidence or "holds"))
            if ok is False:
                return _tuple_new(Measurement, (0.0, evidence or "does not hold"))
        if value is True:
            return _HOLDS
        if value is False:
            return _DOES_NOT_HOLD
        if value is None:
            return Unknown("the proposition cannot be decided yet")
        said = None
        if isinstance(value, tuple):
            value, said = value
        if not isinstance(value, bool):
            raise TypeError(f"proposition returned {value!r}, not a bool")
        return Measurement(1.0 if value else 0.0,
                           said or ("holds" if value else "does not hold"))
