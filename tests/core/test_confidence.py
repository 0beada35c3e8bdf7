"""The confidence-weighted mean on the paper's section 5, through categories and the pool.

Karg & Kirsch's open problem: under ``raw``, a prediction spread over several likely
outcomes scores low even when it comes true. Their suggestion: let each prediction count by
how certain it was. :class:`kb_expect.ConfidenceWeightedMean` does that; these tests put the
two distributions of section 5 in a category beside a met logical expectation.

D1 is the paper's first distribution. D2 is the second one as this repository states it
(README and tests/core/test_expectations.py).
"""

from __future__ import annotations

import math
from typing import Any

import pytest

from kb_expect import (
    ExpectationCategory,
    ExpectationPool,
    LogicalExpectation,
    Mean,
    OnChange,
    ProbabilisticExpectation,
    TreeError,
    combiner_from_name,
    diagnose,
    node_to_dict,
)
from kb_expect.tree.combiners import ConfidenceWeightedMean
from kb_expect.tree.nodes import _PATCH_MIN, NormalityNode, confidence, is_close_tree

from .helpers import Const

D1 = {"refrigerator": 0.75, "oven": 0.15, "drawer": 0.05, "table": 0.05}
D2 = {"refrigerator": 0.4, "oven": 0.4, "drawer": 0.15, "table": 0.05}

# 1 − H/log 4, written out term by term
C1 = 1 - (-(0.75 * math.log(0.75) + 0.15 * math.log(0.15) + 2 * 0.05 * math.log(0.05))
          ) / math.log(4)
C2 = 1 - (-(2 * 0.4 * math.log(0.4) + 0.15 * math.log(0.15) + 0.05 * math.log(0.05))
          ) / math.log(4)


def situation(distribution: dict[str, float], observed: str, combiner: Any,
              mode: str = "raw") -> ExpectationCategory:
    """human: the person is in the kitchen (met) and where they go next (observed)."""
    return ExpectationCategory("human", [
        LogicalExpectation("paper:in_kitchen", "the person is in the kitchen", holds=True),
        ProbabilisticExpectation("paper:next_location", "where the person goes next",
                                 distribution=distribution, observed=observed, mode=mode),
    ], combiner=combiner)


def value(distribution: dict[str, float], observed: str, combiner: Any,
          mode: str = "raw") -> float:
    v = situation(distribution, observed, combiner, mode).validate(None, 0.0).normality
    assert v is not None
    return v


def test_the_two_confidences() -> None:
    assert C1 == pytest.approx(0.42299211346, abs=1e-11)
    assert C2 == pytest.approx(0.15790814011, abs=1e-11)
    tree = situation(D2, "refrigerator", ConfidenceWeightedMean()).validate(None, 0.0)
    leaf = tree.find("paper:next_location")
    assert leaf is not None
    assert confidence(leaf) == pytest.approx(C2, abs=1e-15)
    assert confidence(tree.find("paper:in_kitchen")) == 1.0  # type: ignore[arg-type]
    assert confidence(tree) == 1.0  # a category


def test_a_fulfilled_uncertain_prediction_lowers_its_category_less_than_a_broken_confident_one(
        ) -> None:
    cw = ConfidenceWeightedMean()
    # D2, the person goes to the refrigerator: fulfilled, but raw P is only 0.4
    fulfilled_uncertain = value(D2, "refrigerator", cw)
    assert fulfilled_uncertain == pytest.approx((1 + C2 * 0.4) / (1 + C2), abs=1e-15)
    assert fulfilled_uncertain == pytest.approx(0.918176, abs=1e-6)
    # D1, the person goes to the table: broken, P = 0.05
    broken_confident = value(D1, "table", cw)
    assert broken_confident == pytest.approx((1 + C1 * 0.05) / (1 + C1), abs=1e-15)
    assert broken_confident == pytest.approx(0.717607, abs=1e-6)
    # it lowers its category (1 without it) by 0.082, the broken one by 0.282
    assert 1 - fulfilled_uncertain < 1 - broken_confident
    assert 1 - fulfilled_uncertain == pytest.approx(0.081824, abs=1e-6)
    assert 1 - broken_confident == pytest.approx(0.282393, abs=1e-6)
    # the mean, for comparison: 0.3 against 0.475; the uncertain prediction that came true
    # costs the category 63 % of what the broken confident one costs, weighted 29 %
    assert value(D2, "refrigerator", Mean()) == pytest.approx(0.7, abs=1e-15)
    assert value(D1, "table", Mean()) == pytest.approx(0.525, abs=1e-15)
    assert (1 - fulfilled_uncertain) / (1 - broken_confident) == pytest.approx(0.2898, abs=1e-4)


def test_a_fulfilled_uncertain_prediction_costs_about_what_a_fulfilled_confident_one_does(
        ) -> None:
    cw = ConfidenceWeightedMean()
    # D1, refrigerator (P = 0.75): lowers by 0.074; D2, refrigerator (P = 0.4): by 0.082.
    # Under the mean the uncertain one costs 0.3, more than twice the confident one's 0.125.
    assert 1 - value(D1, "refrigerator", cw) == pytest.approx(0.074314, abs=1e-6)
    assert 1 - value(D2, "refrigerator", cw) == pytest.approx(0.081824, abs=1e-6)
    assert 1 - value(D1, "refrigerator", Mean()) == pytest.approx(0.125, abs=1e-15)
    assert 1 - value(D2, "refrigerator", Mean()) == pytest.approx(0.3, abs=1e-15)


def test_an_uncertain_prediction_counts_little_whichever_way_it_turns_out() -> None:
    # D2, the table (P = 0.05): broken, but it said little, so it lowers by 0.130 only
    cw = ConfidenceWeightedMean()
    assert value(D2, "table", cw) == pytest.approx((1 + C2 * 0.05) / (1 + C2), abs=1e-15)
    assert 1 - value(D2, "table", cw) < 1 - value(D1, "table", cw)


def test_the_mode_still_decides_the_normality() -> None:
    # in pvalue mode D2's refrigerator scores 1 already; the weight changes nothing then
    assert value(D2, "refrigerator", ConfidenceWeightedMean(), "pvalue") == 1.0
    # D1's table under pvalue: 0.1 (tied with the drawer)
    assert value(D1, "table", ConfidenceWeightedMean(), "pvalue") == \
        pytest.approx((1 + C1 * 0.1) / (1 + C1), abs=1e-15)


def test_by_name_and_in_the_json() -> None:
    tree = situation(D2, "refrigerator", combiner_from_name("confidence")).validate(None, 0.0)
    assert tree.normality == value(D2, "refrigerator", ConfidenceWeightedMean())
    assert node_to_dict(tree)["combiner"] == "confidence"


def test_diagnose_lifts_a_leaf_with_its_confidence() -> None:
    # lifting the broken prediction to 1 makes the category 1: lowering = 1 − value
    tree = situation(D1, "table", ConfidenceWeightedMean()).validate(None, 0.0)
    [violation] = diagnose(tree)
    assert violation.node.key == "paper:next_location"
    assert violation.lowering == pytest.approx(1 - (1 + C1 * 0.05) / (1 + C1), abs=1e-15)


def test_a_sub_category_counts_one() -> None:
    # root (confidence-weighted): a met logical leaf and the human category beneath,
    # which holds one fulfilled uncertain prediction; the category weighs 1, not C2
    root = ExpectationCategory("situation", [
        LogicalExpectation("paper:table_not_moved", "the table has not moved", holds=True),
        ExpectationCategory("human", [
            ProbabilisticExpectation("paper:next_location", "where the person goes next",
                                     distribution=D2, observed="refrigerator"),
        ], combiner=ConfidenceWeightedMean()),
    ], combiner=ConfidenceWeightedMean())
    tree = root.validate(None, 0.0)
    assert tree.find("human").normality == pytest.approx(0.4, abs=1e-15)  # type: ignore
    assert tree.normality == pytest.approx(0.7, abs=1e-15)  # (1 + 1 · 0.4) / 2


def test_without_probabilistic_children_it_is_the_mean() -> None:
    values = [1.0, 0.25, 0.0, 1 / 3, None]
    kids = [Const(f"c:{i}", v) for i, v in enumerate(values)]
    plain = ExpectationCategory("m", kids).validate(None, 0.0)
    weighted = ExpectationCategory(
        "w", [Const(f"c:{i}", v) for i, v in enumerate(values)],
        combiner=ConfidenceWeightedMean()).validate(None, 0.0)
    assert weighted.normality == plain.normality
    assert weighted.unknown == plain.unknown == ("c:4",)


def test_a_critical_alarm_still_caps_it() -> None:
    root = situation(D1, "refrigerator", ConfidenceWeightedMean())
    root.add(Const("safety:stove_off", 0.2, critical=0.5))
    tree = root.validate(None, 0.0)
    assert tree.combined is not None and tree.combined > 0.2
    assert tree.normality == 0.2


class Odd(Const):
    """A type whose confidence is out of range (a bug of the type)."""

    __slots__ = ()

    @property
    def confidence(self) -> float:
        return 1.5


def test_a_confidence_out_of_range_is_an_error_naming_the_child() -> None:
    cat = ExpectationCategory("c", [Odd("odd:x", 0.5)], combiner=ConfidenceWeightedMean())
    with pytest.raises(TreeError, match=r"the confidence of 'odd:x' must be in \[0, 1\], "
                                        r"got 1.5"):
        cat.validate(None, 0.0)
    # other combiners never ask for it
    assert ExpectationCategory("m", [Odd("odd:y", 0.5)]).validate(None, 0.0).normality == 0.5


def without_evidence(d: dict[str, Any]) -> dict[str, Any]:
    """A node's JSON without the leaves' evidence."""
    out = {k: v for k, v in d.items() if k != "evidence"}
    if "children" in out:
        out["children"] = [without_evidence(c) for c in out["children"]]
    return out


def _prob_reader(i: int, distribution: dict[str, float]) -> ProbabilisticExpectation:
    key = f"k{i}"
    return ProbabilisticExpectation(f"p:{i}", f"outcome {i}", distribution=distribution,
                                    observe=lambda s, t, k=key: s[k], reads=[key],
                                    hooks=(OnChange(),))


@pytest.mark.parametrize("size", [6, 2 * _PATCH_MIN])
def test_incremental_pool_equals_a_full_validation(size: int) -> None:
    # a confidence-weighted category (big enough to be patched, and small) of probabilistic
    # readers under D1 and D2 and a sub-category: each step changes a few outcomes, and the
    # pool's tree equals the full validation's exactly
    import random

    rng = random.Random(3)
    outcomes = [*D1, "bathroom", None]
    scene: dict[str, Any] = {f"k{i}": rng.choice(outcomes) for i in range(size + 2)}
    big = ExpectationCategory("big", [_prob_reader(i, D1 if i % 2 else D2)
                                      for i in range(size)], combiner=ConfidenceWeightedMean())
    sub = ExpectationCategory("sub", [_prob_reader(size, D2), _prob_reader(size + 1, D1)],
                              combiner=ConfidenceWeightedMean())
    pool = ExpectationPool(ExpectationCategory("root", [big, sub],
                                               combiner=ConfidenceWeightedMean()))
    t = 0.0
    tree = pool.validate(scene, t)
    for _ in range(40):
        t += 1.0
        changed = set()
        for _ in range(rng.choice([1, 2, 5])):
            key = f"k{rng.randrange(size + 2)}"
            scene[key] = rng.choice(outcomes)
            changed.add(key)
        tree = pool.validate(scene, t, changed=changed)
        full = pool.root.validate(scene, t)
        assert is_close_tree(tree, full, tol=0.0)
        # everything but the evidence, which a leaf keeps while its result does not change
        # (D2's refrigerator and oven both score 0.4: see ExpectationPool.validate)
        assert without_evidence(node_to_dict(tree)) == without_evidence(node_to_dict(full))
        assert [(v.node.key, v.lowering) for v in diagnose(tree)] == \
            [(v.node.key, v.lowering) for v in diagnose(full)]
    assert isinstance(tree, NormalityNode)
