"""The two expectations the ``human_activity`` source holds about each tracked person.

``human_activity:next_location(P)`` (probabilistic)
    Where P stops next. At each stop the filter forecasts the location of the next stop
    (P(next observed location), with the current location left out and the rest
    renormalised, because a visit ends only when the person stops somewhere *else*). The
    expectation holds that forecast, and is *ready once the person stops somewhere new*:
    its outcome is that new stop's location, judged in the source's probabilistic mode
    (``raw`` = P(observed), ``pvalue`` = Σ P(o) over outcomes no likelier than the observed
    one, see :mod:`kb_expect.expectations.probabilistic`). At that stop the source makes the next
    forecast; the judged one stays in the tree (its value, and its evidence with the new
    forecast) until the person stops somewhere new again.
``human_activity:dwell(P)`` (temporal)
    How long P stays where they are: at most the *expected maximum* T = Σ_s P(s | stops) ·
    (mean_s + z · sd_s) over the flattened states s (z = 2 by default), from the visit's
    start. Validated continually: normality 1 up to T, then linear decay to 0 at 2T
    (:class:`kb_expect.expectations.temporal.LinearDecay`). Once P walks off, the elapsed time
    stops at
    the visit's end.

Both carry ``content``, the numbers they stand for, so that the monitor adapts the pool when
one changes (:func:`kb_expect.runtime.monitor.signature`).

Examples
--------
>>> e = DwellExpectation("human_activity:dwell(p)", "p stays at the sink at most 20 s",
...                      duration=20.0, since=100.0, until=None)
>>> [e.validate(None, t).normality for t in (110.0, 120.0, 130.0, 140.0)]
[1.0, 1.0, 0.5, 0.0]
>>> DwellExpectation("human_activity:dwell(p)", "p stays at the sink at most 20 s",
...                  duration=20.0, since=100.0, until=130.0).validate(None, 200.0).normality
0.5
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from kb_expect.expectations.expectation import Measurement, SceneView, Unknown
from kb_expect.expectations.probabilistic import ProbabilisticExpectation
from kb_expect.expectations.temporal import TemporalExpectation

__all__ = ["NextLocationExpectation", "DwellExpectation"]


def _top(distribution: Mapping[Any, float], n: int = 3) -> str:
    best = sorted(distribution.items(), key=lambda kv: (-kv[1], str(kv[0])))[:n]
    return ", ".join(f"{k} {p:.2f}" for k, p in best)


class NextLocationExpectation(ProbabilisticExpectation):
    """The forecast of a person's next stop, judged by where they stopped (see the module
    docstring).

    Parameters
    ----------
    forecast:
        The forecast made at the stop being judged, for the stop after it (shown in the
        evidence), or ``None``.
    """

    __slots__ = ("forecast", "content")

    def __init__(self, id: str, statement: str, *, distribution: Mapping[Any, float],
                 observed: str | None, forecast: Mapping[str, float] | None = None,
                 **kwargs: Any) -> None:
        super().__init__(id, statement, distribution=distribution, observed=observed,
                         **kwargs)
        self.forecast = dict(forecast) if forecast is not None else None
        self.content = (tuple(sorted(self.distribution.items(), key=lambda kv: str(kv[0]))),
                        observed, self.mode,
                        None if forecast is None else tuple(sorted(forecast.items())))

    def measure(self, scene: SceneView, t: float) -> Measurement | Unknown:
        m = super().measure(scene, t)  # validate asks is_ready first: observed is known
        if isinstance(m, Unknown):
            return m
        return Measurement(m.normality, f"{m.evidence}; forecast was {_top(self.distribution)}"
                           + (f"; next: {_top(self.forecast)}" if self.forecast else ""))


def _not_begun(scene: SceneView, t: float) -> float | None:
    return None


class DwellExpectation(TemporalExpectation):
    """A visit expected to last at most ``duration`` seconds from ``since`` (``None``: no
    visit yet, not ready); the elapsed time stops at ``until`` once the person has left (see
    the module docstring)."""

    __slots__ = ("until", "content")

    def __init__(self, id: str, statement: str, *, duration: float, since: float | None,
                 until: float | None, **kwargs: Any) -> None:
        super().__init__(id, statement, duration=duration,
                         since=_not_begun if since is None else since, **kwargs)
        self.until = until
        self.content = (self.duration, since, until)

    def measure(self, scene: SceneView, t: float) -> Measurement | Unknown:
        m = super().measure(scene, t if self.until is None else min(t, self.until))
        if isinstance(m, Unknown) or self.until is None or t <= self.until:
            return m
        return Measurement(m.normality, f"{m.evidence}, then left")
