"""Combiners: how a category turns its children's normalities into its own.

A combiner is a *value* passed to a category (as py_trees passes a policy to a composite),
not a subclass of it. It sees only the known children, as ``(key, normality)`` pairs, never
an empty list: unknown children are left out by the framework, and a category with no known
child is unknown. Every combiner returns a number in [0, 1] and does not depend on the order
of the children.

A combiner that weighs each child by how certain its prediction is (a
:class:`ConfidenceCombiner`, such as :class:`ConfidenceWeightedMean`) also has a method
``weighed``, which the framework calls instead, with ``(key, normality, confidence)``
triples. A leaf's confidence is its expectation's
:attr:`~kb_expect.expectations.expectation.Expectation.confidence`; a sub-category's is 1
(see :class:`ConfidenceWeightedMean` for why).

The *critical rule* is not a combiner: a critical expectation below its threshold caps every
category above it at its value, whatever their combiners (see :mod:`kb_expect.tree.nodes`).

Examples
--------
>>> Mean()([("a", 1.0), ("b", 0.5)])
0.75
>>> WeightedMean({"a": 3.0})([("a", 1.0), ("b", 0.0)])
0.75
>>> Threshold(0.8)([("a", 0.9), ("b", 0.5)])
0.5
>>> ConfidenceWeightedMean().weighed([("a", 1.0, 1.0), ("b", 0.5, 0.25)])
0.9
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from kb_expect.base.checks import check_number
from kb_expect.errors import InputError, TreeError

__all__ = ["Combiner", "ConfidenceCombiner", "exact", "exact_mean", "Mean", "WeightedMean",
           "ConfidenceWeightedMean", "Min", "Max", "Product", "Threshold",
           "combiner_from_name"]

Items = Sequence[tuple[str, float]]
"""The known children as ``(key, normality)`` pairs."""

Weighed = Sequence[tuple[str, float, float]]
"""The known children as ``(key, normality, confidence)`` triples, each number in [0, 1]."""


class Combiner(Protocol):
    """Combines the known children's normalities of a category."""

    @property
    def name(self) -> str:
        """Shown in the tree (``mean``, ``weighted``, ``min``...)."""
        ...

    def __call__(self, items: Items) -> float:
        """The category's normality from its known children (never empty)."""
        ...


class ConfidenceCombiner(Combiner, Protocol):
    """A combiner that also sees how certain each child's prediction is.

    The framework (:func:`kb_expect.tree.nodes.category_node` and the pool's incremental
    updates) calls :meth:`weighed` for such a combiner, and ``__call__`` never; ``__call__``
    stays for callers that have no confidences (it then treats every child as certain).
    """

    def weighed(self, items: Weighed) -> float:
        """The category's normality from its known children and their confidences."""
        ...


def _clip(x: float) -> float:
    return 0.0 if x < 0.0 else 1.0 if x > 1.0 else x


_SCALE = 1074  # every float in [0, 1] is an integer multiple of 2**-1074


def exact(v: float) -> int:
    """``v`` (a float in [0, 1]) as the exact integer ``v · 2**1074``."""
    if v == 1.0:
        return _ONE
    if v == 0.0:
        return 0
    n, d = v.as_integer_ratio()
    return n << (_SCALE + 1 - d.bit_length())


_ONE = 1 << _SCALE


def exact_mean(total: int, count: int) -> float:
    """The correctly rounded mean of values whose :func:`exact` forms sum to ``total``."""
    return total / (count << _SCALE)


@dataclass(frozen=True, slots=True)
class Mean:
    """The arithmetic mean (the default, as in the paper).

    Computed exactly (integer sum of the values' exact binary forms, one rounding at the
    end), so the result does not depend on the order of the children, and an incremental
    update of one child gives bit-for-bit the same value as a full recomputation.
    """

    name: str = "mean"

    def __call__(self, items: Items) -> float:
        return exact_mean(sum(exact(v) for _, v in items), len(items))


@dataclass(frozen=True, slots=True)
class WeightedMean:
    """A weighted mean: ``weights`` maps a child's key (expectation id or category name) to a
    non-negative weight; unlisted children weigh ``default``. If every known child weighs 0
    the plain mean is used."""

    weights: Mapping[str, float] = field(default_factory=dict)
    default: float = 1.0
    name: str = "weighted"

    def __post_init__(self) -> None:
        for key, w in {**self.weights, "<default>": self.default}.items():
            check_number(w, f"weights[{key!r}]", minimum=0.0)

    def __call__(self, items: Items) -> float:
        ws = [self.weights.get(k, self.default) for k, _ in items]
        total = math.fsum(ws)
        if total == 0:
            return Mean()(items)
        return _clip(math.fsum(w * v for w, (_, v) in zip(ws, items)) / total)


@dataclass(frozen=True, slots=True)
class ConfidenceWeightedMean:
    """A mean in which each child counts by how certain its prediction was (the paper's
    suggestion for its open problem, section 5).

    Each known child weighs its *confidence* c in [0, 1]: a probabilistic expectation
    1 − H(P)/log n, the normalised entropy of its distribution taken from 1
    (:attr:`~kb_expect.expectations.probabilistic.ProbabilisticExpectation.confidence`);
    every other type of expectation 1; a sub-category 1. The category's normality is
    Σ cᵢ·vᵢ / Σ cᵢ, and the plain mean when every known child weighs 0.

    Why: under ``raw`` a prediction spread over several likely outcomes scores low even when
    it comes true ({refrigerator 0.4, oven 0.4, drawer 0.15, table 0.05} and the person goes
    to the refrigerator: 0.4). Counted by its confidence (0.158) it lowers its category
    little, while a confident prediction ({refrigerator 0.75, oven 0.15, drawer 0.05, table
    0.05}, confidence 0.423) that is broken still lowers it much. An uncertain prediction
    counts little whichever way it turns out: it said little.

    Why a sub-category counts 1: the weight is the certainty of a *prediction*, and a
    category predicts nothing of its own; its normality already weighs its own children by
    their confidence, so weighing it again by their mean confidence would count the same
    uncertainty twice (and a category of uncertain predictions that all came true would
    vanish from its parent). So a category counts as one child, as in the mean, and a tree
    without probabilistic expectations has exactly the mean's values.

    Computed exactly: the weighted sum and the total weight are integers (each number's
    exact binary form, as in :class:`Mean`), divided once at the end. So the result does not
    depend on the order of the children, an incremental update gives bit-for-bit the value
    of a full recomputation, and with every weight 1 it equals :class:`Mean` bit for bit.

    >>> ConfidenceWeightedMean().weighed([("logical", 1.0, 1.0), ("uncertain", 0.4, 0.0)])
    1.0
    >>> ConfidenceWeightedMean()([("a", 1.0), ("b", 0.5)])  # no confidences: the mean
    0.75
    """

    name: str = "confidence"

    def __call__(self, items: Items) -> float:
        """Without confidences every child counts 1: the mean."""
        return exact_mean(sum(exact(v) for _, v in items), len(items))

    def weighed(self, items: Weighed) -> float:
        """Σ cᵢ·vᵢ / Σ cᵢ over ``(key, vᵢ, cᵢ)``, exactly rounded; the mean if Σ cᵢ = 0.

        A confidence outside [0, 1] (or NaN) raises :class:`~kb_expect.errors.TreeError`
        naming the child: no weight can be made of it, and it is a bug of the expectation's
        type (whose ``confidence`` must lie in [0, 1]), so it is not hidden by clipping.
        """
        total = weight = 0
        for key, v, c in items:
            if not 0.0 <= c <= 1.0:
                raise TreeError(f"the confidence of {key!r} must be in [0, 1], got {c!r}")
            w = exact(c)
            weight += w
            total += w * exact(v)
        if weight == 0:
            return exact_mean(sum(exact(v) for _, v, _ in items), len(items))
        return total / (weight << _SCALE)


@dataclass(frozen=True, slots=True)
class Min:
    """The worst child: the category is only as normal as its least normal part."""

    name: str = "min"

    def __call__(self, items: Items) -> float:
        return min(v for _, v in items)


@dataclass(frozen=True, slots=True)
class Max:
    """The best child: the category is normal if any part of it is."""

    name: str = "max"

    def __call__(self, items: Items) -> float:
        return max(v for _, v in items)


@dataclass(frozen=True, slots=True)
class Product:
    """The product, as for independent conditions that must all hold (values are sorted
    before multiplying so the rounding does not depend on their order)."""

    name: str = "product"

    def __call__(self, items: Items) -> float:
        return _clip(math.prod(sorted(v for _, v in items)))


@dataclass(frozen=True, slots=True)
class Threshold:
    """The fraction of known children whose normality is at least ``threshold``: "how many
    of these expectations are met well enough"."""

    threshold: float = 0.5
    name: str = "threshold"

    def __post_init__(self) -> None:
        if isinstance(self.threshold, bool) or not (
                isinstance(self.threshold, (int, float)) and 0.0 <= self.threshold <= 1.0):
            raise InputError(f"must be in [0, 1], got {self.threshold!r}", field="threshold")

    def __call__(self, items: Items) -> float:
        return sum(1 for _, v in items if v >= self.threshold) / len(items)


_BY_NAME = {"mean": Mean, "weighted": WeightedMean, "confidence": ConfidenceWeightedMean,
            "min": Min, "max": Max, "product": Product, "threshold": Threshold}


def combiner_from_name(name: str) -> Combiner:
    """The combiner with default parameters for a name, for configuration files.

    The names are the combiners' own ``name``: ``mean``, ``weighted``, ``confidence``
    (:class:`ConfidenceWeightedMean`), ``min``, ``max``, ``product`` and ``threshold``;
    the same name is what the tree's JSON shows as a category's ``combiner``.

    >>> combiner_from_name("confidence")
    ConfidenceWeightedMean(name='confidence')

    Raises :class:`~kb_expect.errors.InputError` for an unknown name.
    """
    try:
        return _BY_NAME[name]()  # type: ignore[no-any-return]
    except KeyError:
        raise InputError(f"unknown combiner {name!r}; expected one of {sorted(_BY_NAME)}",
                         field="combiner") from None
