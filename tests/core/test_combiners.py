"""Combiners on hand-computed values."""

from __future__ import annotations

import math

import pytest

from kb_expect import (
    InputError,
    Max,
    Mean,
    Min,
    Product,
    Threshold,
    TreeError,
    WeightedMean,
    combiner_from_name,
)
from kb_expect.tree.combiners import ConfidenceWeightedMean, exact, exact_mean

ITEMS = [("a", 1.0), ("b", 0.5), ("c", 0.25), ("d", 0.0)]


def test_mean() -> None:
    assert Mean()(ITEMS) == 0.4375  # 1.75 / 4
    assert Mean()([("a", 0.3)]) == 0.3
    assert Mean()([("a", 1.0), ("b", 0.5)]) == 0.75
    assert Mean().name == "mean"


def test_mean_is_exactly_rounded() -> None:
    # 0.1 * 10 by naive summation is 0.9999999999999999; fsum gives exactly 1.0
    assert Mean()([(str(i), 0.1) for i in range(10)]) == 0.1
    # naive left-to-right sums of these differ with the order (1.0 vs 1.0000000000000002)
    x, y, z = ("x", 1e-16), ("y", 1.0), ("z", 1e-16)
    assert (1e-16 + 1.0) + 1e-16 != (1e-16 + 1e-16) + 1.0
    assert Mean()([x, y, z]) == Mean()([x, z, y]) == Mean()([y, x, z])


def test_weighted_mean_by_key() -> None:
    # weights a=3, b=1 (default) -> (3*1 + 1*0) / 4
    assert WeightedMean({"a": 3.0})([("a", 1.0), ("b", 0.0)]) == 0.75
    # a=1, b=2, c=0 -> (1*1 + 2*0.5 + 0*0) / 3 = 2/3
    w = WeightedMean({"a": 1.0, "b": 2.0, "c": 0.0})
    assert w([("a", 1.0), ("b", 0.5), ("c", 0.0)]) == pytest.approx(2 / 3)
    assert w.name == "weighted"


def test_weighted_mean_default_weight() -> None:
    # listed a=1; unlisted b and c weigh 0.5 each -> (1 + 0.5*0 + 0.5*0.5) / 2 = 0.625
    w = WeightedMean({"a": 1.0}, default=0.5)
    assert w([("a", 1.0), ("b", 0.0), ("c", 0.5)]) == 0.625
    # default 0: only listed children count
    assert WeightedMean({"a": 2.0}, default=0.0)([("a", 0.8), ("b", 0.0)]) == 0.8


def test_weighted_mean_without_weights_is_the_mean() -> None:
    assert WeightedMean()(ITEMS) == 0.4375


def test_weighted_mean_all_zero_weights_fall_back_to_mean() -> None:
    w = WeightedMean({"a": 0.0, "b": 0.0})
    assert w([("a", 1.0), ("b", 0.5)]) == 0.75
    assert WeightedMean(default=0.0)([("a", 1.0), ("b", 0.0), ("c", 0.5)]) == 0.5


def test_weighted_mean_weights_of_absent_children_do_not_count() -> None:
    # "zzz" is not among the items: its big weight must not dilute the result
    assert WeightedMean({"zzz": 100.0})([("a", 1.0), ("b", 0.5)]) == 0.75


@pytest.mark.parametrize("weights, default", [
    ({"a": -1.0}, 1.0), ({}, -0.5), ({"a": math.nan}, 1.0), ({"a": math.inf}, 1.0),
    ({"a": True}, 1.0), ({"a": "1"}, 1.0),
])
def test_weighted_mean_bad_weights_refused(weights: dict, default: float) -> None:
    with pytest.raises(InputError, match="weight"):
        WeightedMean(weights, default=default)


def test_a_bad_weight_is_named_by_its_key() -> None:
    # the error names the offending weight: a listed key as itself, the default as
    # "<default>" (a configuration file's reader shows this field to its author)
    with pytest.raises(InputError) as info:
        WeightedMean({"door": -1.0})
    assert info.value.field == "weights['door']"
    with pytest.raises(InputError) as info:
        WeightedMean({"door": 1.0}, default=-0.5)
    assert info.value.field == "weights['<default>']"
    assert "at least 0" in str(info.value)


def test_min_max() -> None:
    assert Min()(ITEMS) == 0.0
    assert Max()(ITEMS) == 1.0
    assert Min()([("a", 0.7), ("b", 0.2), ("c", 0.9)]) == 0.2
    assert Max()([("a", 0.7), ("b", 0.2), ("c", 0.9)]) == 0.9
    assert (Min().name, Max().name) == ("min", "max")


def test_product() -> None:
    assert Product()([("a", 0.5), ("b", 0.5), ("c", 0.5)]) == 0.125
    assert Product()([("a", 0.8), ("b", 0.5)]) == pytest.approx(0.4)
    assert Product()(ITEMS) == 0.0
    assert Product()([("a", 1.0)]) == 1.0
    assert Product().name == "product"


def test_threshold_fraction_at_or_above() -> None:
    # default 0.5: 1.0 and 0.5 are at or above, 0.25 and 0.0 are not -> 2/4
    assert Threshold()(ITEMS) == 0.5
    assert Threshold(0.8)([("a", 0.9), ("b", 0.5)]) == 0.5
    assert Threshold(0.25)(ITEMS) == 0.75  # 0.25 itself counts
    assert Threshold(1.0)(ITEMS) == 0.25
    assert Threshold(0.0)(ITEMS) == 1.0
    assert Threshold(0.9)([("a", 0.1), ("b", 0.2), ("c", 0.95)]) == pytest.approx(1 / 3)
    assert Threshold().name == "threshold"


@pytest.mark.parametrize("bad", [-0.1, 1.1, math.nan, "0.5"])
def test_threshold_out_of_range_refused(bad: object) -> None:
    with pytest.raises(InputError, match="threshold") as info:
        Threshold(bad)  # type: ignore[arg-type]
    assert info.value.field == "threshold"
    assert f"must be in [0, 1], got {bad!r}" in str(info.value)


def test_clip_bounds_a_value_to_the_unit_interval() -> None:
    # the weighted mean and the product clip their result: with non-negative weights and
    # values in [0, 1] neither can leave [0, 1] (rounding is monotone), so the combiners'
    # own tests never reach the clip's branches; its contract is checked here directly
    from kb_expect.tree.combiners import _clip

    assert [_clip(x) for x in (-0.5, 0.0, 0.3, 1.0, 1.5, 3.0)] == [
        0.0, 0.0, 0.3, 1.0, 1.0, 1.0]


def test_confidence_weighted_mean_by_confidence() -> None:
    cw = ConfidenceWeightedMean()
    assert cw.name == "confidence"
    # (1·1 + 0.25·0.5) / 1.25 = 0.9
    assert cw.weighed([("a", 1.0, 1.0), ("b", 0.5, 0.25)]) == 0.9
    # (0.5·1 + 0.5·0) / 1 = 0.5: equal confidences are a plain mean
    assert cw.weighed([("a", 1.0, 0.5), ("b", 0.0, 0.5)]) == 0.5
    # a child of confidence 0 does not count at all
    assert cw.weighed([("a", 0.8, 1.0), ("b", 0.0, 0.0)]) == 0.8
    assert cw.weighed([("a", 0.3, 0.7)]) == 0.3


def test_confidence_weighted_mean_of_certain_children_is_the_mean_bit_for_bit() -> None:
    # every confidence 1: exactly Mean's value, also where a float sum would round
    values = [0.1] * 10 + [1e-16, 1.0, 1 / 3]
    items = [(str(i), v) for i, v in enumerate(values)]
    assert ConfidenceWeightedMean().weighed([(k, v, 1.0) for k, v in items]) == Mean()(items)
    assert ConfidenceWeightedMean()(ITEMS) == Mean()(ITEMS) == 0.4375  # no confidences given


def test_confidence_weighted_mean_all_zero_confidences_fall_back_to_mean() -> None:
    assert ConfidenceWeightedMean().weighed([("a", 1.0, 0.0), ("b", 0.5, 0.0)]) == 0.75


def test_confidence_weighted_mean_is_exactly_rounded() -> None:
    # Σ c·v / Σ c with one rounding: the exact rational value, rounded once
    from fractions import Fraction

    triples = [("a", 0.1, 0.3), ("b", 0.7, 1 / 3), ("c", 0.3, 0.9), ("d", 0.9, 1e-300)]
    exact_value = sum(Fraction(c) * Fraction(v) for _, v, c in triples) / \
        sum(Fraction(c) for _, _, c in triples)
    assert ConfidenceWeightedMean().weighed(triples) == float(exact_value)
    assert exact_mean(exact(0.25) + exact(0.5), 2) == 0.375  # the integer forms it builds on


@pytest.mark.parametrize("bad", [-0.1, 1.5, math.nan, math.inf])
def test_confidence_weighted_mean_refuses_a_confidence_outside_the_unit_interval(
        bad: float) -> None:
    with pytest.raises(TreeError) as info:
        ConfidenceWeightedMean().weighed([("a", 1.0, 1.0), ("paper:odd", 0.5, bad)])
    assert str(info.value) == f"the confidence of 'paper:odd' must be in [0, 1], got {bad!r}"


def test_confidence_weighted_mean_does_not_depend_on_order() -> None:
    triples = [("a", 0.1, 0.2), ("b", 0.7, 1.0), ("c", 0.3, 0.45), ("d", 0.9, 0.0),
               ("e", 1 / 3, 1 / 7)]
    forward = ConfidenceWeightedMean().weighed(triples)
    assert forward == ConfidenceWeightedMean().weighed(list(reversed(triples)))
    assert forward == ConfidenceWeightedMean().weighed(sorted(triples, key=lambda t: t[1]))
    assert 0.0 <= forward <= 1.0


@pytest.mark.parametrize("combiner", [Mean(), WeightedMean({"a": 2.0, "c": 0.5}), Min(), Max(),
                                      Product(), Threshold(0.3), ConfidenceWeightedMean()])
def test_combiners_do_not_depend_on_order(combiner: object) -> None:
    items = [("a", 0.1), ("b", 0.7), ("c", 0.3), ("d", 0.9), ("e", 1 / 3)]
    forward = combiner(items)  # type: ignore[operator]
    assert forward == combiner(list(reversed(items)))  # type: ignore[operator]
    assert forward == combiner(sorted(items, key=lambda kv: kv[1]))  # type: ignore[operator]
    assert 0.0 <= forward <= 1.0


@pytest.mark.parametrize("name, cls", [("mean", Mean), ("weighted", WeightedMean), ("min", Min),
                                       ("max", Max), ("product", Product),
                                       ("threshold", Threshold),
                                       ("confidence", ConfidenceWeightedMean)])
def test_combiner_from_name(name: str, cls: type) -> None:
    c = combiner_from_name(name)
    assert isinstance(c, cls)
    assert c.name == name
    # default parameters: check one hand value per kind
    expected = {"mean": 0.4375, "weighted": 0.4375, "min": 0.0, "max": 1.0, "product": 0.0,
                "threshold": 0.5, "confidence": 0.4375}[name]
    assert c(ITEMS) == expected


@pytest.mark.parametrize("bad", ["average", "", "Mean", "median", "confidence_weighted"])
def test_combiner_from_unknown_name(bad: str) -> None:
    with pytest.raises(InputError, match="unknown combiner") as info:
        combiner_from_name(bad)
    assert info.value.field == "combiner"
