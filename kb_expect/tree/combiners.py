"""Combiners: how a category turns its children's normalities into its own.

A combiner is a *value* passed to a category (as py_trees passes a policy to a composite),
not a subclass of it. It sees only the known children, as ``(key, normality)`` pairs, never
an empty list: unknown children are left out by the framework, and a category with no known
child is unknown. Every combiner returns a number in [0, 1] and does not depend on the order
of the children.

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
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from kb_expect.base.checks import check_number
from kb_expect.errors import InputError

__all__ = ["Combiner", "exact", "exact_mean", "Mean", "WeightedMean", "Min", "Max", "Product",
           "Threshold",
           "combiner_from_name"]

Items = Sequence[tuple[str, float]]


class Combiner(Protocol):
    """Combines the known children's normalities of a category."""

    @property
    def name(self) -> str:
        """Shown in the tree (``mean``, ``weighted``, ``min``...)."""
        ...

    def __call__(self, items: Items) -> float:
        """The category's normality from its known children (never empty)."""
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


_BY_NAME = {"mean": Mean, "weighted": WeightedMean, "min": Min, "max": Max,
            "product": Product, "threshold": Threshold}


def combiner_from_name(name: str) -> Combiner:
    """The combiner with default parameters for a name (``"min"``), for configuration files.

    Raises :class:`~kb_expect.errors.InputError` for an unknown name.
    """
    try:
        return _BY_NAME[name]()  # type: ignore[no-any-return]
    except KeyError:
        raise InputError(f"unknown combiner {name!r}; expected one of {sorted(_BY_NAME)}",
                         field="combiner") from None
