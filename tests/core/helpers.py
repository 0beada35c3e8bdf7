"""Small builders shared by the core tests (real classes, no mocks)."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

from kb_expect import Expectation, LogicalExpectation, Measurement, Unknown
from kb_expect.expectations.status import Status


class Const(Expectation):
    """An expectation whose measure returns a fixed value: a number gives a Measurement,
    ``None`` an UNREADY Unknown, a Status an Unknown with that status."""

    type = "constant"
    __slots__ = ("value",)

    def __init__(self, id: str, value: float | None | Status, **kwargs: Any) -> None:
        kwargs.setdefault("statement", f"constant {value!r}")
        statement = kwargs.pop("statement")
        super().__init__(id, statement, **kwargs)
        self.value = value

    def measure(self, scene: Any, t: float) -> Measurement | Unknown:
        if self.value is None:
            return Unknown("no value")
        if isinstance(self.value, Status):
            return Unknown("given status", self.value)
        return Measurement(self.value, f"value {self.value}")


class Reader(Expectation):
    """Reads ``scene[key]``: a number is the normality, ``None`` is unknown. Counts calls."""

    type = "reader"
    __slots__ = ("key", "calls")

    def __init__(self, id: str, key: str, **kwargs: Any) -> None:
        super().__init__(id, f"reads {key}", **kwargs)
        self.key = key
        self.calls = 0

    def measure(self, scene: Any, t: float) -> Measurement | Unknown:
        self.calls += 1
        value = scene[self.key]
        if value is None:
            return Unknown(f"{self.key} unknown")
        return Measurement(value, f"{self.key}={value}")


def logical(id: str, holds: bool | Callable[..., Any] = True, **kwargs: Any) -> LogicalExpectation:
    kwargs.setdefault("statement", f"{id} holds")
    statement = kwargs.pop("statement")
    return LogicalExpectation(id, statement, holds=holds, **kwargs)


def consts(prefix: str, values: Iterable[float | None], **kwargs: Any) -> list[Const]:
    return [Const(f"{prefix}:{i}", v, **kwargs) for i, v in enumerate(values)]
