"""Property tests over random category trees (hypothesis; profile in tests/conftest.py).

A tree is first drawn as plain data (a *spec*), then built into real expectations and
categories. An independent model evaluates the spec: leaves by their definitions, categories
by "combine the known children, then cap by the critical alarms beneath". Every combiner is
drawn, the confidence-weighted mean included (the model weighs a probabilistic leaf by
1 − H/log n, written out here, and every other child by 1).
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field
from typing import Any

from hypothesis import given
from hypothesis import strategies as st

from kb_expect import (
    ExpectationCategory,
    ExpectationPool,
    LogicalExpectation,
    Max,
    Mean,
    Min,
    OnChange,
    ProbabilisticExpectation,
    Product,
    Status,
    Threshold,
    WeightedMean,
)
from kb_expect.tree.combiners import ConfidenceWeightedMean
from kb_expect.tree.display import node_to_dict
from kb_expect.tree.nodes import NormalityNode, is_close_tree

from .helpers import Const, Reader

# ---------------------------------------------------------------------------------------------
# specs
# ---------------------------------------------------------------------------------------------

DISTRIBUTIONS = [
    {"refrigerator": 0.75, "oven": 0.1, "drawer": 0.1, "table": 0.05},
    {"refrigerator": 0.4, "oven": 0.4, "drawer": 0.15, "table": 0.05},
    {"a": 0.5, "b": 0.5},
    {"only": 1.0},
    {"x": 0.7, "y": 0.2, "z": 0.1},
]
WEIGHTS = [0.0, 0.25, 1.0, 2.0, 3.5]


@dataclass
class Leaf:
    kind: str                 # "logical", "prob", "const", "reader", "prob_reader"
    value: Any                # logical: bool/None; prob, prob_reader: outcome/None;
    #                           const: float/None/Status; reader: float/None
    critical: float | None = None
    dist: int = 0
    mode: str = "raw"
    key: str = ""


@dataclass
class Cat:
    combiner: str
    children: list[Any]
    weights: list[float] = field(default_factory=list)   # per child, for "weighted"
    default: float = 1.0
    threshold: float = 0.5
    key: str = ""


criticals = st.one_of(st.none(), st.none(), st.floats(0.05, 1.0))
unit = st.floats(0.0, 1.0)


@st.composite
def leaves(draw: Any, readers: bool = False) -> Leaf:
    if readers:
        if draw(st.booleans()):
            return Leaf("reader", draw(st.one_of(unit, st.none())), draw(criticals))
        d = draw(st.integers(0, len(DISTRIBUTIONS) - 1))
        return Leaf("prob_reader", draw(st.sampled_from([*DISTRIBUTIONS[d], "unlisted", None])),
                    draw(criticals), dist=d,
                    mode=draw(st.sampled_from(["raw", "pvalue", "relative"])))
    kind = draw(st.sampled_from(["logical", "prob", "const"]))
    if kind == "logical":
        return Leaf(kind, draw(st.sampled_from([True, False, None])), draw(criticals))
    if kind == "prob":
        d = draw(st.integers(0, len(DISTRIBUTIONS) - 1))
        outcome = draw(st.sampled_from([*DISTRIBUTIONS[d], "unlisted", None]))
        return Leaf(kind, outcome, draw(criticals), dist=d,
                    mode=draw(st.sampled_from(["raw", "pvalue", "relative"])))
    value = draw(st.one_of(unit, st.none(), st.sampled_from([Status.STALE, Status.FAILED])))
    return Leaf(kind, value, draw(criticals))


@st.composite
def categories(draw: Any, depth: int, readers: bool = False) -> Cat:
    child = leaves(readers) if depth == 1 else st.one_of(leaves(readers),
                                                         categories(depth - 1, readers))
    children = draw(st.lists(child, max_size=4))
    name = draw(st.sampled_from(["mean", "weighted", "min", "max", "product", "threshold",
                                 "confidence"]))
    return Cat(name, children,
               weights=[draw(st.sampled_from(WEIGHTS)) for _ in children],
               default=draw(st.sampled_from(WEIGHTS)),
               threshold=draw(unit))


def trees(readers: bool = False) -> st.SearchStrategy[Cat]:
    """A root category with up to 4 levels of categories beneath (depth up to 4)."""
    return st.integers(1, 4).flatmap(lambda d: categories(d, readers))


def number(spec: Cat) -> Cat:
    """Give every leaf a unique id and every category a unique name (in place)."""
    counter = iter(range(10**6))

    def visit(node: Any) -> None:
        i = next(counter)
        if isinstance(node, Leaf):
            node.key = f"t{i % 3}:leaf{i}"
        else:
            node.key = f"cat{i}"
            for c in node.children:
                visit(c)

    visit(spec)
    return spec


def all_leaves(spec: Any) -> list[Leaf]:
    if isinstance(spec, Leaf):
        return [spec]
    return [leaf for c in spec.children for leaf in all_leaves(c)]


# ---------------------------------------------------------------------------------------------
# building
# ---------------------------------------------------------------------------------------------


def combiner_of(spec: Cat) -> Any:
    if spec.combiner == "weighted":
        return WeightedMean({c.key: w for c, w in zip(spec.children, spec.weights, strict=True)},
                            default=spec.default)
    if spec.combiner == "threshold":
        return Threshold(spec.threshold)
    return {"mean": Mean, "min": Min, "max": Max, "product": Product,
            "confidence": ConfidenceWeightedMean}[spec.combiner]()


def build_leaf(leaf: Leaf) -> Any:
    if leaf.kind == "logical":
        v = leaf.value
        return LogicalExpectation(leaf.key, "a proposition", holds=lambda s, t: v,
                                  critical=leaf.critical)
    if leaf.kind == "prob":
        return ProbabilisticExpectation(leaf.key, "an outcome",
                                        distribution=DISTRIBUTIONS[leaf.dist],
                                        observe=lambda s, t, o=leaf.value: o, mode=leaf.mode,
                                        critical=leaf.critical)
    if leaf.kind == "reader":
        return Reader(leaf.key, leaf.key, hooks=(OnChange(),), reads=[leaf.key],
                      critical=leaf.critical)
    if leaf.kind == "prob_reader":
        return ProbabilisticExpectation(leaf.key, "an outcome read from the scene",
                                        distribution=DISTRIBUTIONS[leaf.dist],
                                        observe=lambda s, t, k=leaf.key: s[k], mode=leaf.mode,
                                        hooks=(OnChange(),), reads=[leaf.key],
                                        critical=leaf.critical)
    return Const(leaf.key, leaf.value, critical=leaf.critical)


def build(spec: Cat, order: random.Random | None = None) -> ExpectationCategory:
    children = list(spec.children)
    if order is not None:
        order.shuffle(children)
    cat = ExpectationCategory(spec.key, combiner=combiner_of(spec))
    for c in children:
        cat.add(build_leaf(c) if isinstance(c, Leaf) else build(c, order))
    return cat


# ---------------------------------------------------------------------------------------------
# the model
# ---------------------------------------------------------------------------------------------


def model_leaf(leaf: Leaf, scene: dict[str, Any] | None = None) -> float | None:
    if leaf.kind == "reader":
        assert scene is not None
        return scene[leaf.key]
    if leaf.kind == "logical":
        return None if leaf.value is None else float(leaf.value)
    if leaf.kind == "const":
        return leaf.value if isinstance(leaf.value, float) else None
    outcome = leaf.value
    if leaf.kind == "prob_reader":
        assert scene is not None
        outcome = scene[leaf.key]
    if outcome is None:
        return None
    d = DISTRIBUTIONS[leaf.dist]
    p = d.get(outcome, 0.0)
    if leaf.mode == "raw":
        return p
    if leaf.mode == "relative":
        return p / max(d.values())
    return math.fsum(q for q in d.values() if q <= p)


def model_confidence(node: Any) -> float:
    """A child's weight under the confidence-weighted mean: 1 − H/log n for a probabilistic
    leaf (H in nats, 0 log 0 = 0), 1 for any other leaf and for a category."""
    if not isinstance(node, Leaf) or node.kind not in ("prob", "prob_reader"):
        return 1.0
    d = DISTRIBUTIONS[node.dist]
    if len(d) == 1:
        return 1.0
    h = -sum(p * math.log(p) for p in d.values() if p > 0)
    return 1.0 - h / math.log(len(d))


def model_combine(spec: Cat, known: list[tuple[str, float]]) -> float:
    values = [v for _, v in known]
    if spec.combiner == "mean":
        return math.fsum(values) / len(values)
    if spec.combiner == "confidence":
        weight = {c.key: model_confidence(c) for c in spec.children}
        cs = [weight[k] for k, _ in known]
        if sum(cs) == 0:
            return math.fsum(values) / len(values)
        return math.fsum(c * v for c, v in zip(cs, values, strict=True)) / math.fsum(cs)
    if spec.combiner == "weighted":
        w = dict(zip((c.key for c in spec.children), spec.weights, strict=True))
        ws = [w.get(k, spec.default) for k, _ in known]
        if sum(ws) == 0:
            return math.fsum(values) / len(values)
        return math.fsum(wi * v for wi, v in zip(ws, values, strict=True)) / math.fsum(ws)
    if spec.combiner == "min":
        return min(values)
    if spec.combiner == "max":
        return max(values)
    if spec.combiner == "product":
        return math.prod(sorted(values))
    return sum(v >= spec.threshold for v in values) / len(values)


def model(spec: Any, scene: dict[str, Any] | None = None
          ) -> tuple[float | None, list[float]]:
    """(normality, alarm values beneath) of a spec node."""
    if isinstance(spec, Leaf):
        v = model_leaf(spec, scene)
        alarms = [v] if v is not None and spec.critical is not None and v < spec.critical else []
        return v, alarms
    known: list[tuple[str, float]] = []
    alarms: list[float] = []
    for c in spec.children:
        v, a = model(c, scene)
        alarms += a
        if v is not None:
            known.append((c.key, v))
    value = model_combine(spec, known) if known else None
    if alarms:
        value = min(alarms) if value is None else min(value, min(alarms))
    return value, alarms


def close(a: float | None, b: float | None) -> bool:
    return (a is None and b is None) or (a is not None and b is not None
                                         and math.isclose(a, b, abs_tol=1e-9))


def comparable(d: dict[str, Any]) -> dict[str, Any]:
    """A node's JSON, less the evidence of probabilistic leaves: a leaf keeps its validation
    while its result does not change, and two outcomes of equal probability give one result
    with two evidences (the plain readers' evidence follows their value, and stays)."""
    out = {k: v for k, v in d.items() if not (k == "evidence" and d.get("type") ==
                                              "probabilistic")}
    if "children" in out:
        out["children"] = [comparable(c) for c in out["children"]]
    return out


def categories_of(tree: NormalityNode) -> dict[str, NormalityNode]:
    return {node.key: node for _, node in tree.walk() if not node.is_leaf}


# ---------------------------------------------------------------------------------------------
# properties
# ---------------------------------------------------------------------------------------------


@given(trees())
def test_root_is_in_unit_interval_or_unknown_and_matches_the_model(spec: Cat) -> None:
    number(spec)
    tree = build(spec).validate(None, 0.0)
    assert tree.normality is None or 0.0 <= tree.normality <= 1.0
    # unknown exactly when no leaf could be validated
    leaf_values = [model_leaf(leaf) for leaf in all_leaves(spec)]
    assert (tree.normality is None) == all(v is None for v in leaf_values)
    # every node agrees with the independent model
    specs = {}

    def index(s: Any) -> None:
        specs[s.key] = s
        for c in getattr(s, "children", ()):
            index(c)

    index(spec)
    for _, node in tree.walk():
        expected, alarms = model(specs[node.key])
        assert close(node.normality, expected), (node.key, node.normality, expected)
        assert sorted(a.normality for a in node.alarms) == sorted(alarms)  # type: ignore


@given(trees())
def test_mean_category_lies_between_its_known_children(spec: Cat) -> None:
    number(spec)
    tree = build(spec).validate(None, 0.0)
    for _, node in tree.walk():
        if node.is_leaf or not isinstance(node.combiner, (Mean, ConfidenceWeightedMean)) or \
                node.alarms:
            continue
        known = [c.normality for c in node.children if c.normality is not None]
        if not known:
            assert node.normality is None
            continue
        assert node.normality is not None
        assert min(known) <= node.normality <= max(known)


@given(trees(), st.randoms(use_true_random=False))
def test_result_does_not_depend_on_the_order_of_children(spec: Cat, rnd: random.Random) -> None:
    number(spec)
    forward = build(spec).validate(None, 0.0)
    shuffled = build(spec, rnd).validate(None, 0.0)
    assert forward.normality == shuffled.normality
    a, b = categories_of(forward), categories_of(shuffled)
    assert a.keys() == b.keys()
    for key in a:
        assert a[key].normality == b[key].normality, key
        assert set(a[key].unknown) == set(b[key].unknown)
        assert {x.key for x in a[key].alarms} == {x.key for x in b[key].alarms}


ops = st.lists(st.lists(st.one_of(
    st.tuples(st.just("set"), st.integers(0, 63), st.one_of(unit, st.none())),
    st.tuples(st.just("remove"), st.integers(0, 63), st.none()),
), max_size=5), min_size=1, max_size=6)


def scene_value(leaf: Leaf, value: float | None) -> Any:
    """What a "set" step writes for ``leaf``: the number for a reader; for a probabilistic
    reader the outcome the number picks among its distribution's and one unlisted."""
    if leaf.kind == "reader" or value is None:
        return value
    choices = [*DISTRIBUTIONS[leaf.dist], "unlisted"]
    return choices[min(int(value * len(choices)), len(choices) - 1)]


@given(trees(readers=True), ops)
def test_incremental_equals_full_validation(spec: Cat, steps: list) -> None:
    number(spec)
    readers = all_leaves(spec)
    scene: dict[str, Any] = {leaf.key: leaf.value for leaf in readers}
    pool = ExpectationPool(build(spec))
    t = 0.0
    tree = pool.validate(scene, t)
    assert comparable(node_to_dict(tree)) == comparable(node_to_dict(pool.root.validate(scene, t)))
    for step in steps:
        t += 1.0
        changed = set()
        for op, i, value in step:
            if not readers:
                break
            leaf = readers[i % len(readers)]
            key = leaf.key
            if op == "set":
                scene[key] = scene_value(leaf, value)
                changed.add(key)
            elif key in pool:
                pool.remove(key)
        tree = pool.validate(scene, t, changed=changed)
        full = pool.root.validate(scene, t)
        assert is_close_tree(tree, full, tol=0.0)
        assert comparable(node_to_dict(tree)) == comparable(node_to_dict(full))
