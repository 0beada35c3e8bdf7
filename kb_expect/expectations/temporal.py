"""Temporal expectations: something holds for an expected duration, then normality decays.

The normality is 1 while the time the situation has held so far, ``elapsed``, is at most the
expected duration ``T``; after that a *decay* (a value passed in) maps ``x = elapsed / T`` to
the normality. The default, as in the original system, falls linearly from 1 at T to 0 at 2T.

Examples
--------
>>> e = TemporalExpectation("paper:duration(cupboard)", "the person stays at the cupboard 4 s",
...                         duration=4.0, since=0.0)
>>> [e.validate(None, t).normality for t in (3.0, 4.0, 6.0, 8.0)]
[1.0, 1.0, 0.5, 0.0]
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from kb_expect.base.checks import check_number
from kb_expect.errors import InputError
from kb_expect.expectations.expectation import Expectation, Measurement, SceneView, Unknown

__all__ = ["Decay", "LinearDecay", "ExponentialDecay", "StepDecay", "TemporalExpectation"]


class Decay(Protocol):
    """Maps ``x = elapsed / T`` (with ``x > 1``) to a normality in [0, 1]."""

    @property
    def name(self) -> str:
        """Shown in the evidence (``linear``, ``exponential``, ``step``)."""
        ...

    def __call__(self, x: float) -> float: ...


def _positive(value: float, field: str) -> float:
    return check_number(value, field, positive=True)


@dataclass(frozen=True, slots=True)
class LinearDecay:
    """Linear from 1 at T to 0 at ``(1 + slack)·T``. ``slack=1`` (the default) reaches 0 at 2T."""

    slack: float = 1.0
    name: str = "linear"

    def __post_init__(self) -> None:
        _positive(self.slack, "decay.slack")

    def __call__(self, x: float) -> float:
        return max(0.0, 1.0 - (x - 1.0) / self.slack)


@dataclass(frozen=True, slots=True)
class ExponentialDecay:
    """``exp(-ln 2 · (x − 1) / half_life)``: halves every ``half_life``·T past T; never 0
    (where the exponential would underflow, the smallest positive normal float is given)."""

    half_life: float = 0.5
    name: str = "exponential"

    def __post_init__(self) -> None:
        _positive(self.half_life, "decay.half_life")

    def __call__(self, x: float) -> float:
        return max(sys.float_info.min, math.exp(-math.log(2.0) * (x - 1.0) / self.half_life))


@dataclass(frozen=True, slots=True)
class StepDecay:
    """A staircase: the value of the first step whose bound ``x`` does not exceed, else
    ``after``. The default is the original robot-navigation rule: 0.75 up to 1.25T, 0.5 up to
    1.5T, 0.25 up to 2T, and 0 beyond."""

    steps: Sequence[tuple[float, float]] = ((1.25, 0.75), (1.5, 0.5), (2.0, 0.25))
    after: float = 0.0
    name: str = "step"

    def __post_init__(self) -> None:
        bounds = [b for b, _ in self.steps]
        if bounds != sorted(bounds) or any(b <= 1.0 for b in bounds):
            raise InputError(f"step bounds must increase and exceed 1, got {bounds}",
                             field="decay.steps")
        if any(not 0.0 <= v <= 1.0 for _, v in self.steps) or not 0.0 <= self.after <= 1.0:
            raise InputError("step values must lie in [0, 1]", field="decay.steps")
        object.__setattr__(self, "steps", tuple((float(b), float(v)) for b, v in self.steps))

    def __call__(self, x: float) -> float:
        for bound, value in self.steps:
            if x <= bound:
                return value
        return self.after


Since = Callable[[SceneView, float], "float | None"]
"""A function of the scene and the time giving when the situation began, or ``None`` when it
has not begun (the expectation is then not ready)."""


class TemporalExpectation(Expectation):
    """A situation expected to last at most ``duration`` seconds.

    Parameters
    ----------
    duration:
        The expected duration T, in seconds.
    since:
        When the situation began: a time in seconds, or a :data:`Since` function.
    decay:
        How normality falls after T; default :class:`LinearDecay` (0 at 2T).
    """

    type = "temporal"
    __slots__ = ("duration", "since", "decay")

    def __init__(self, id: str, statement: str, *, duration: float,
                 since: float | Since, decay: Decay | None = None, **kwargs: Any) -> None:
        super().__init__(id, statement, **kwargs)
        self.duration = _positive(duration, "duration")
        if not callable(since):
            since = float(since)
            if not math.isfinite(since):
                raise InputError(f"must be a finite time, got {since!r}", field="since")
        self.since = since
        self.decay: Decay = decay if decay is not None else LinearDecay()

    def start(self, scene: SceneView, t: float) -> float | None:
        """When the situation began, or ``None``."""
        return self.since(scene, t) if callable(self.since) else self.since

    def is_ready(self, scene: SceneView, t: float) -> bool:
        return self.start(scene, t) is not None

    def measure(self, scene: SceneView, t: float) -> Measurement | Unknown:
        start = self.start(scene, t)
        if start is None:
            return Unknown("the situation has not begun")
        elapsed = t - start
        if elapsed < 0:
            return Unknown(f"the situation begins at {start:g} s, after t = {t:g} s")
        x = elapsed / self.duration
        value = 1.0 if x <= 1.0 else self.decay(x)
        return Measurement(value, f"held {elapsed:.3g} s of an expected {self.duration:.3g} s"
                                  + ("" if x <= 1.0 else f" ({self.decay.name} decay)"))
