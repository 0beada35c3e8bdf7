"""Rendering: text, dot, and the SPEC §4 check JSON."""

from __future__ import annotations

import json
import re

import pytest

from kb_expect import (
    ExpectationCategory,
    LogicalExpectation,
    ProbabilisticExpectation,
    TemporalExpectation,
    check_report,
    node_to_dict,
    render_dot,
    render_text,
)
from kb_expect.expectations.status import Status
from kb_expect.tree.display import ASCII, UNICODE, dumps, format_normality
from kb_expect.tree.nodes import NormalityNode

from .helpers import Const

CATEGORY_FIELDS = {"name", "kind", "combiner", "normality", "sources", "children"}
EXPECTATION_FIELDS = {"name", "kind", "id", "type", "source", "subjects", "statement",
                      "normality", "evidence"}
VIOLATION_FIELDS = {"id", "source", "subjects", "statement", "normality", "evidence", "path"}
REPORT_FIELDS = {"world", "time", "normality", "tree", "violations"}


def sample_tree() -> NormalityNode:
    return ExpectationCategory("situation", [
        ExpectationCategory("objects", [
            LogicalExpectation("naive_physics:supported(cup_1)", "cup_1 is supported",
                               subjects=["cup_1"], holds=True),
            LogicalExpectation("geometry:on(cup_1,table)", "cup_1 is on the table",
                               subjects=["cup_1", "table"], holds=False),
        ]),
        ExpectationCategory("human", [
            ProbabilisticExpectation("human_activity:next", "the person goes to the fridge",
                                     subjects=["person"],
                                     distribution={"fridge": 0.6, "oven": 0.4},
                                     observed="oven", mode="relative"),
            TemporalExpectation("human_activity:stay", "the person stays 4 s", duration=4.0,
                                since=lambda s, t: None, subjects=["person"]),
            Const("safety:stove", 1.0, critical=0.5),
        ]),
    ]).validate(None, 2.0)


def test_sample_tree_values() -> None:
    tree = sample_tree()
    # objects = mean(1, 0) = 0.5; human = mean(0.4/0.6, 1) (stay is unknown); root = mean
    human = (0.4 / 0.6 + 1.0) / 2
    assert tree.find("objects").normality == 0.5  # type: ignore[union-attr]
    assert tree.find("human").normality == pytest.approx(human)  # type: ignore[union-attr]
    assert tree.normality == pytest.approx((0.5 + human) / 2)


# ---------------------------------------------------------------------------------------------
# text
# ---------------------------------------------------------------------------------------------


def test_render_text_shows_every_node_value_and_marks() -> None:
    tree = sample_tree()
    text = render_text(tree)
    lines = text.splitlines()
    nodes = [node for _, node in tree.walk()]
    assert len(lines) == len(nodes)  # one line a node
    for line, node in zip(lines, nodes, strict=True):
        assert node.name in line
        assert format_normality(node.normality) in line
    assert format_normality(None) == "unknown"
    assert format_normality(0.9425) == "0.94"
    # marks: met, violated, unknown
    by_name = {node.name: line for line, node in zip(lines, nodes, strict=True)}
    assert UNICODE["violated"] in by_name["on(cup_1,table)"]
    assert UNICODE["met"] in by_name["supported(cup_1)"]
    assert UNICODE["unknown"] in by_name["stay"]
    assert UNICODE["violated"] in by_name["next"]
    assert "0.50" in lines[1] and "objects" in lines[1]
    assert lines[0].startswith("situation")
    # the statement and the source of a leaf are in its line
    assert "geometry: cup_1 is on the table" in by_name["on(cup_1,table)"]
    assert "1 unknown" in by_name["human"]


def test_render_text_marks_an_alarm() -> None:
    tree = ExpectationCategory("r", [Const("safety:stove", 0.0, critical=0.5),
                                     Const("x:ok", 1.0)]).validate(None, 0.0)
    text = render_text(tree)
    assert UNICODE["alarm"] in text
    assert "1 alarm" in text.splitlines()[0]


def test_render_text_ascii_symbol_table() -> None:
    tree = sample_tree()
    text = render_text(tree, symbols=ASCII)
    assert text.isascii()
    assert set(ASCII) == set(UNICODE)
    assert all(v.isascii() for v in ASCII.values())
    lines = text.splitlines()
    assert any(line.lstrip("|` -").startswith("x on(cup_1,table)") for line in lines)
    assert lines[1].startswith(ASCII["branch"])  # objects: not the last child
    assert lines[-1].startswith(ASCII["space"] + ASCII["last"])  # last leaf of the last child
    # the unicode rendering differs only by its symbols
    translated = render_text(tree)
    for key in UNICODE:
        translated = translated.replace(UNICODE[key], ASCII[key])
    assert translated == text


def test_render_text_doctest_form() -> None:
    tree = ExpectationCategory("situation", [
        LogicalExpectation("demo:dry", "the floor is dry", holds=False)]).validate(None, 0.0)
    assert render_text(tree, symbols=ASCII) == (
        "situation  0.00  mean  [demo]\n"
        "`-- x dry  0.00  logical  demo: the floor is dry (does not hold)")


# ---------------------------------------------------------------------------------------------
# dot
# ---------------------------------------------------------------------------------------------


def test_render_dot_is_valid_looking() -> None:
    tree = sample_tree()
    dot = render_dot(tree)
    assert dot.startswith("digraph")
    assert dot.rstrip().endswith("}")
    # braces balance and never go negative (outside quoted labels)
    unquoted = re.sub(r'"(?:[^"\\]|\\.)*"', '""', dot)
    depth = 0
    for ch in unquoted:
        depth += {"{": 1, "}": -1}.get(ch, 0)
        assert depth >= 0
    assert depth == 0
    nodes = [node for _, node in tree.walk()]
    node_lines = [ln for ln in dot.splitlines() if re.match(r"^\s+n\d+ \[", ln)]
    edge_lines = [ln for ln in dot.splitlines() if re.match(r"^\s+n\d+ -> n\d+;$", ln)]
    assert len(node_lines) == len(nodes)
    assert len(edge_lines) == len(nodes) - 1  # a tree
    ids = [re.match(r"^\s+(n\d+)", ln).group(1) for ln in node_lines]  # type: ignore[union-attr]
    assert len(set(ids)) == len(ids)
    assert sum("shape=box" in ln for ln in node_lines) == sum(not n.is_leaf for n in nodes)
    assert any("color=red" in ln and "on(cup_1,table)" in ln for ln in node_lines)
    assert any("color=grey" in ln and "stay" in ln for ln in node_lines)


def test_render_dot_quotes_awkward_names() -> None:
    tree = ExpectationCategory('a "quoted" {name}', [Const("x:a", 1.0)]).validate(None, 0.0)
    dot = render_dot(tree, name='my "graph"')
    assert dot.startswith('digraph "my \\"graph\\"" {')
    assert '\\"quoted\\"' in dot


# ---------------------------------------------------------------------------------------------
# JSON
# ---------------------------------------------------------------------------------------------


def check_fields(d: dict) -> int:
    """Check the SPEC §4 fields recursively; return the number of nodes seen."""
    if d["kind"] == "category":
        assert CATEGORY_FIELDS <= set(d), set(d)
        assert isinstance(d["children"], list) and isinstance(d["sources"], list)
        return 1 + sum(check_fields(c) for c in d["children"])
    assert d["kind"] == "expectation"
    assert EXPECTATION_FIELDS <= set(d), set(d)
    assert d["id"].startswith(d["source"] + ":")
    assert isinstance(d["subjects"], list)
    assert d["type"] in {"logical", "temporal", "probabilistic", "constant"}
    return 1


def test_node_to_dict_fields_and_values() -> None:
    tree = sample_tree()
    d = node_to_dict(tree)
    assert check_fields(d) == len(list(tree.walk()))
    assert d["name"] == "situation" and d["combiner"] == "mean"
    assert d["sources"] == ["geometry", "human_activity", "naive_physics", "safety"]
    objects = d["children"][0]
    assert objects["normality"] == 0.5
    leaf = objects["children"][1]
    assert leaf == {**leaf, "name": "on(cup_1,table)", "kind": "expectation",
                    "id": "geometry:on(cup_1,table)", "type": "logical", "source": "geometry",
                    "subjects": ["cup_1", "table"], "statement": "cup_1 is on the table",
                    "normality": 0.0, "evidence": "does not hold"}
    stay = d["children"][1]["children"][1]
    assert stay["normality"] is None
    assert stay["type"] == "temporal"
    assert stay["status"] == Status.UNREADY.value
    stove = d["children"][1]["children"][2]
    assert stove["critical"] == 0.5


def test_check_report_fields() -> None:
    tree = sample_tree()
    report = check_report("breakfast", 2.0, tree)
    assert REPORT_FIELDS <= set(report)
    assert report["world"] == "breakfast" and report["time"] == 2.0
    assert report["normality"] == tree.normality
    assert report["tree"] == node_to_dict(tree)
    violations = report["violations"]
    assert [v["id"] for v in violations] == ["geometry:on(cup_1,table)", "human_activity:next"]
    for v in violations:
        assert set(v) == VIOLATION_FIELDS
        assert v["path"][0] == "situation"
        assert v["normality"] < 1.0
    assert violations[0]["path"] == ["situation", "objects", "on(cup_1,table)"]
    assert report["alarms"] == []


def test_report_with_unknowns_is_strict_json() -> None:
    tree = ExpectationCategory("situation", [
        ExpectationCategory("blind", [Const("x:a", None), Const("x:b", Status.STALE)]),
        ProbabilisticExpectation("p:unlisted", "an outcome", distribution={"a": 1.0},
                                 observed="b"),  # surprise inf, normality 0
    ]).validate(None, 0.0)
    report = check_report("w", 0.0, tree)
    text = json.dumps(report, allow_nan=False)
    back = json.loads(text)
    assert back["tree"]["children"][0]["normality"] is None
    assert back["tree"]["children"][0]["children"][0]["normality"] is None
    assert back["normality"] == 0.0
    assert dumps(report) == json.dumps(report, ensure_ascii=False, allow_nan=False,
                                       separators=(", ", ": "))
    # an entirely unknown tree, too
    empty = check_report("w", 0.0, ExpectationCategory("situation").validate(None, 0.0))
    assert json.loads(json.dumps(empty, allow_nan=False))["normality"] is None

