"""Probabilistic expectations: a distribution over outcomes, judged by what was observed.

Modes (values of :class:`Mode`):

``raw``
    normality = P(observed), as in the paper. With {refrigerator 0.4, oven 0.4, ...} an
    observed refrigerator scores 0.4 although nothing likelier could have happened.
``pvalue``
    the predictive p-value: Σ P(o) over the outcomes o with P(o) ≤ P(observed). The most
    probable outcome always scores 1; an outcome scores low only when most of the
    probability lies on outcomes likelier than it. This is one answer to the paper's open
    problem (section 5: under ``raw`` an uncertain prediction scores low even when it is
    fulfilled); the paper's own suggestion, weighing each prediction by its certainty when
    a category combines them, is :class:`kb_expect.tree.combiners.ConfidenceWeightedMean`
    (see :attr:`ProbabilisticExpectation.confidence`).
``relative``
    P(observed) / max P: 1 for any most-probable outcome.

:meth:`ProbabilisticExpectation.surprise` gives −log P(observed) in nats, and
:attr:`ProbabilisticExpectation.confidence` how certain the prediction is, 1 − H(P)/log n.

Examples
--------
>>> d = {"refrigerator": 0.4, "oven": 0.4, "drawer": 0.15, "table": 0.05}
>>> e = ProbabilisticExpectation("paper:next", "next location", distribution=d,
...                              observed="refrigerator", mode="pvalue")
>>> e.validate(None, 0.0).normality
1.0
>>> round(e.confidence, 4)  # spread over two likely outcomes: an uncertain prediction
0.1579
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Hashable, Mapping
from typing import Any

from kb_expect.base.tolerances import DEFAULT_TOLERANCES
from kb_expect.errors import DistributionError, InputError
from kb_expect.expectations.expectation import Expectation, Measurement, SceneView, Unknown

__all__ = ["Mode", "ProbabilisticExpectation", "check_distribution", "check_mode"]


class Mode(enum.Enum):
    """How an observed outcome's probability becomes a normality."""

    RAW = "raw"
    """normality = P(observed)."""

    PVALUE = "pvalue"
    """normality = Σ P(o) over outcomes with P(o) ≤ P(observed)."""

    RELATIVE = "relative"
    """normality = P(observed) / max P."""


def check_mode(mode: Mode | str, field: str = "mode") -> Mode:
    """``mode`` as a :class:`Mode`, or :class:`InputError` naming ``field``.

    >>> check_mode("pvalue")
    <Mode.PVALUE: 'pvalue'>
    """
    if isinstance(mode, Mode):
        return mode
    try:
        return Mode(mode)
    except ValueError:
        raise InputError(f"must be one of {[m.value for m in Mode]}, got {mode!r}",
                         field=field) from None


def check_distribution(distribution: Mapping[Hashable, float],
                       tolerance: float = DEFAULT_TOLERANCES.distribution_sum
                       ) -> dict[Hashable, float]:
    """Return ``distribution`` as a dict of floats, or raise :class:`DistributionError`.

    Probabilities must be finite, non-negative, and sum to 1 within ``tolerance``.
    """
    if not isinstance(distribution, Mapping) or not distribution:
        raise DistributionError(f"must be a non-empty mapping of outcomes to probabilities, "
                                f"got {distribution!r}", field="distribution")
    out: dict[Hashable, float] = {}
    for outcome, p in distribution.items():
        if isinstance(p, bool) or not isinstance(p, (int, float)) or not math.isfinite(p):
            raise DistributionError(f"P({outcome!r}) must be a finite number, got {p!r}",
                                    field="distribution")
        if p < 0:
            raise DistributionError(f"P({outcome!r}) must not be negative, got {p!r}",
                                    field="distribution")
        out[outcome] = float(p)
    total = math.fsum(out.values())
    if abs(total - 1.0) > tolerance:
        raise DistributionError(f"probabilities must sum to 1 (within {tolerance:g}), "
                                f"they sum to {total!r}", field="distribution")
    return out


Observe = Callable[[SceneView, float], Hashable | None]
"""A function of the scene and the time giving the observed outcome, or ``None`` when the
outcome is not known yet (the expectation is then not ready)."""


class ProbabilisticExpectation(Expectation):
    """A distribution over outcomes; validated once the outcome is observed.

    Parameters
    ----------
    distribution:
        Outcome → probability; checked by :func:`check_distribution`.
    observe:
        A function giving the observed outcome (or ``None`` while unknown).
    observed:
        Instead of ``observe``, an outcome already known.
    mode:
        A :class:`Mode` or its value (``"raw"``, ``"pvalue"``, ``"relative"``); default raw.
    """

    type = "probabilistic"
    __slots__ = ("distribution", "observe", "observed", "mode", "_confidence")

    def __init__(self, id: str, statement: str, *, distribution: Mapping[Hashable, float],
                 observe: Observe | None = None, observed: Hashable | None = None,
                 mode: Mode | str = Mode.RAW, **kwargs: Any) -> None:
        super().__init__(id, statement, **kwargs)
        self.distribution = check_distribution(distribution)
        if observe is not None and observed is not None:
            raise InputError("give either observe or observed, not both", field="observe")
        self.observe = observe
        self.observed = observed
        self.mode = check_mode(mode)
        self._confidence: float | None = None  # worked out when first asked

    def outcome(self, scene: SceneView, t: float) -> Hashable | None:
        """The observed outcome, or ``None`` while unknown."""
        return self.observe(scene, t) if self.observe is not None else self.observed

    def is_ready(self, scene: SceneView, t: float) -> bool:
        return self.outcome(scene, t) is not None

    def probability(self, outcome: Hashable) -> float:
        """P(outcome); 0 for an outcome outside the distribution."""
        return self.distribution.get(outcome, 0.0)

    def surprise(self, outcome: Hashable) -> float:
        """−log P(outcome) in nats; ``inf`` for an outcome given no probability."""
        p = self.probability(outcome)
        return math.inf if p <= 0.0 else 0.0 - math.log(p)  # 0.0 - 0.0: no "-0" for P = 1

    def score(self, outcome: Hashable) -> float:
        """The normality of ``outcome`` under this expectation's mode."""
        p = self.probability(outcome)
        if self.mode is Mode.RAW:
            return p
        if self.mode is Mode.RELATIVE:
            return p / max(self.distribution.values()) if p > 0 else 0.0
        # a small relative slack so that outcomes tied with the observed one count as tied
        tie = p * (1.0 + DEFAULT_TOLERANCES.pvalue_tie)
        return min(1.0, math.fsum(q for q in self.distribution.values() if q <= tie))

    @property
    def confidence(self) -> float:
        """How certain the prediction is: 1 − H(P) / log n, in [0, 1].

        H(P) = −Σ P(o) log P(o) is the distribution's entropy (0 log 0 = 0) and n its number
        of outcomes, so H / log n is the entropy as a fraction of its largest value (the
        uniform distribution's). A certain prediction (one outcome with P = 1, or a
        distribution of one outcome) has confidence 1; a uniform one over n ≥ 2 outcomes 0
        (to within rounding: 2e-16 for three outcomes). It depends on the distribution
        only, never on what was observed, so it is the same before and after the outcome is
        known, and the same in every mode; it is worked out once, when first asked (the
        distribution is not changed after the expectation is made).

        :class:`kb_expect.tree.combiners.ConfidenceWeightedMean` weighs a child by it.

        >>> d = {"refrigerator": 0.75, "oven": 0.15, "drawer": 0.05, "table": 0.05}
        >>> e = ProbabilisticExpectation("paper:next", "next location", distribution=d)
        >>> round(e.confidence, 4)
        0.423
        >>> ProbabilisticExpectation("a:b", "a coin", distribution={"h": 0.5, "t": 0.5}).confidence
        0.0
        """
        if self._confidence is None:
            n = len(self.distribution)
            if n < 2:
                self._confidence = 1.0
            else:
                entropy = 0.0 - math.fsum(p * math.log(p) for p in self.distribution.values()
                                          if p > 0)
                self._confidence = min(1.0, max(0.0, 1.0 - entropy / math.log(n)))
        return self._confidence

    def measure(self, scene: SceneView, t: float) -> Measurement | Unknown:
        outcome = self.outcome(scene, t)
        if outcome is None:
            return Unknown("the outcome is not observed yet")
        p = self.probability(outcome)
        return Measurement(self.score(outcome),
                           f"observed {outcome}: P = {p:.3g}, surprise {self.surprise(outcome):.3g}"
                           f" nats ({self.mode.value})")
