"""``render_check_text``: the text of ``kb-expect check``, read at a glance.

Real worlds go through the real monitor with every available source, and the text is checked
for its structure: a header, a line per source, the violations worst first and each once, the
unknowns as unknown with their reasons, no statement said twice on a line, at most 40 lines
by default for a world of 65 to 80 expectations, and the whole tree (every id) with
``verbose``.
"""

from __future__ import annotations

import copy
import json
import re
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import pytest
import yaml

from kb_expect import ExpectationCategory, KnowledgeSource, LogicalExpectation
from kb_expect.base.extras import require
from kb_expect.errors import InputError
from kb_expect.expectations.expectation import Expectation, Measurement, Unknown
from kb_expect.expectations.observed import stale
from kb_expect.expectations.status import Status
from kb_expect.plugins.registry import SourceRegistry
from kb_expect.testing import start, step
from kb_expect.tree.display import (
    ASCII,
    MAX_UNKNOWN_GROUPS,
    MAX_VIOLATIONS,
    UNICODE,
    WIDTH,
    check_report,
    dumps,
    informative_evidence,
    render_check_text,
    render_text,
)

from .helpers import Const

WORLDS = Path(__file__).resolve().parents[2] / "worlds"
FOOTER = "--verbose shows the whole tree"


def every_source() -> list[KnowledgeSource]:
    registry = SourceRegistry()
    return [registry.create(name) for name in registry.available()]


def report_of(world: Path, events: Path | None = None,
              extra: tuple[KnowledgeSource, ...] = ()) -> dict[str, Any]:
    """The check report of ``world`` (after ``events``, if given) with every source."""
    scene, monitor, snap = start(world, *every_source(), *extra)
    if events is not None:
        for line in events.read_text().splitlines():
            snap = step(monitor, json.loads(line))
    return check_report(scene.name, snap.t, snap.tree)


def breakfast_variant(folder: Path, name: str, **changes: Any) -> Path:
    """The breakfast world after the meal, with entities added (``add``) and moved
    (``moved``: id -> position)."""
    world = yaml.safe_load((WORLDS / "breakfast.yaml").read_text())
    world["name"] = name
    world["context"] = {"phase": "after_meal"}  # the storage source wakes up
    world["regions"].append({"id": "cupboard_inside", "type": "Cupboard",
                             "box": {"center": [0.3, 2.7, 1.5], "size": [0.6, 0.4, 0.6]}})
    world["entities"] += copy.deepcopy(changes.get("add", []))
    for entity in world["entities"]:
        if entity["id"] in changes.get("moved", {}):
            entity["pose"] = {"position": changes["moved"][entity["id"]]}
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(world))
    return path


MILK_IN_CUPBOARD = [{"id": "milk_1", "type": "Milk", "pose": {"position": [0.3, 2.7, 1.31]},
                     "shape": {"box": {"size": [0.07, 0.07, 0.2]}}, "mass": 1.0}]
TWO_MILKS = [*MILK_IN_CUPBOARD, {**MILK_IN_CUPBOARD[0], "id": "milk_2",
                                 "pose": {"position": [0.45, 2.7, 1.31]}}]


@pytest.fixture(scope="module")
def reports(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Any]]:
    """The reports every test here reads, each made once."""
    folder = tmp_path_factory.mktemp("worlds")
    messy = breakfast_variant(folder, "breakfast_messy", add=MILK_IN_CUPBOARD, moved={
        "jam_1": [0.5, 1.3, 0.055], "spread_1": [0.6, 1.45, 0.055],  # on the floor
        "knife_1": [1.16, 0.8, 0.9]})  # floating
    on_floor = breakfast_variant(folder, "breakfast_on_floor", add=TWO_MILKS, moved={
        "plate_1": [1.0, 0.4, 0.01], "bowl_1": [1.4, 0.4, 0.03], "fork_1": [0.6, 0.4, 0.0055],
        "knife_1": [0.6, 0.6, 0.0055], "jam_1": [0.5, 1.3, 0.055],
        "spread_1": [0.6, 1.6, 0.055], "cereals_1": [2.0, 2.0, 0.15]})
    return {
        "breakfast": report_of(WORLDS / "breakfast.yaml"),
        "bump": report_of(WORLDS / "breakfast.yaml", WORLDS / "breakfast_bump.jsonl"),
        "messy": report_of(messy),
        "on_floor": report_of(on_floor),
        "patrol": report_of(WORLDS / "patrol.yaml"),
        "kitchen_morning": report_of(WORLDS / "kitchen_morning.yaml"),
        "iai_kitchen": report_of(WORLDS / "iai_kitchen.yaml"),
    }


def leaves(node: Mapping[str, Any]) -> Iterator[Mapping[str, Any]]:
    if node["kind"] == "expectation":
        yield node
    else:
        for child in node["children"]:
            yield from leaves(child)


def nodes(node: Mapping[str, Any]) -> int:
    return 1 + sum(nodes(child) for child in node.get("children", ()))


def sections(text: str) -> list[list[str]]:
    """The text's blocks, as set apart by blank lines."""
    return [block.splitlines() for block in text.split("\n\n")]


def assert_glanceable(report: Mapping[str, Any], text: str) -> None:
    """What every default text holds: its shape, its width, no statement said twice."""
    lines = text.splitlines()
    assert all(len(line) <= WIDTH for line in lines), max(lines, key=len)
    assert lines[-1] == FOOTER and lines[-2] == ""
    assert "\n\n\n" not in text  # one blank line between sections
    assert lines[0].startswith(f"{report['world']} at t = {report['time']:g} s: normality ")
    assert_no_repetition(report, text)


def assert_no_repetition(report: Mapping[str, Any], text: str) -> None:
    statements = {leaf["statement"] for leaf in leaves(report["tree"])}
    for line in text.splitlines():
        assert not re.search(r"(\S.{7,}) \(\1\)", line), line  # no ``X (X)``
        for statement in statements:
            assert line.count(statement) <= 1, line


def source_lines(report: Mapping[str, Any], text: str) -> dict[str, str]:
    """The summary line of each source, checked to follow the header in name order."""
    names = sorted({leaf["source"] for leaf in leaves(report["tree"])})
    block = sections(text)[0]
    assert len(block) == 1 + len(names)
    for name, line in zip(names, block[1:], strict=True):
        assert line.split()[0] == name
    return dict(zip(names, block[1:], strict=True))


# ---------------------------------------------------------------------------------------------
# the breakfast world with every source
# ---------------------------------------------------------------------------------------------


def test_breakfast_with_every_source_fits_in_40_lines(reports: dict[str, Any]) -> None:
    report = reports["breakfast"]
    count = sum(1 for _ in leaves(report["tree"]))
    assert count >= 60  # geometry 23, naive_physics 28, projection 14
    text = render_check_text(report)
    assert_glanceable(report, text)
    assert len(text.splitlines()) <= 40
    assert text.splitlines()[0] == (f"breakfast at t = 0 s: normality 1.00 ({count} "
                                    "expectations: 0 violated, 7 unknown)")


def test_a_line_per_source_with_its_counts(reports: dict[str, Any]) -> None:
    report = reports["breakfast"]
    lines = source_lines(report, render_check_text(report))
    assert set(lines) >= {"geometry", "naive_physics", "projection"}
    for name, line in lines.items():
        mine = [leaf for leaf in leaves(report["tree"]) if leaf["source"] == name]
        unknown = sum(leaf["normality"] is None for leaf in mine)
        violated = sum(leaf["normality"] is not None and leaf["normality"] < 1 for leaf in mine)
        assert re.search(rf"\b{len(mine)} expectations?\s+{violated} violated\s+"
                         rf"{unknown} unknown$", line), line
        category = next(c for c in report["tree"]["children"] if c["sources"] == [name])
        assert line.split()[1] == ("unknown" if category["normality"] is None
                                   else f"{category['normality']:.2f}")
    assert "7 unknown" in lines["projection"] and "0 unknown" in lines["geometry"]


def test_unknowns_grouped_by_reason_and_read_as_unknown(reports: dict[str, Any]) -> None:
    report = reports["breakfast"]
    text = render_check_text(report)
    block = sections(text)[1]
    assert block[0] == "7 unknown, left out of the normality:"
    names = ", ".join(f"{o}_1" for o in
                      ("bowl", "cereals", "fork", "jam", "knife", "plate", "spread"))
    assert block[1] == f"  {UNICODE['unknown']} projection  ends_near({names})"
    # the seven reasons differ only in their subject: said once, the subject stood for
    assert block[2] == ("      7 not ready: the projection does not expect <subject> to move "
                        "(p_moved 0 < 0.5)")
    assert len(block) == 3
    assert "0.00" not in text  # nothing unknown is shown as 0


def test_patrol_unknowns_share_a_reason_and_an_unknown_source_reads_unknown(
        reports: dict[str, Any]) -> None:
    report = reports["patrol"]
    text = render_check_text(report)
    assert_glanceable(report, text)
    lines = source_lines(report, text)
    assert lines["human_activity"].split()[1] == "unknown"
    assert "2 unknown" in lines["human_activity"]
    unknown = sections(text)[1]
    assert unknown[0] == "3 unknown, left out of the normality:"
    # the biggest group first; the status is said once (``not ready yet``, not twice)
    assert unknown[1].split()[1:] == ["human_activity", "next_location(resident),",
                                      "dwell(resident)"]
    assert unknown[2] == "      2 not ready yet"
    assert unknown[3].split()[1:] == ["projection", "ends_near(tv_1)"]
    assert unknown[4] == ("      1 not ready: the projection does not expect tv_1 to move "
                          "(p_moved 0 < 0.5)")  # one alone keeps its own words


@pytest.mark.parametrize("world", ["breakfast", "bump", "messy", "on_floor", "patrol",
                                   "kitchen_morning", "iai_kitchen"])
def test_every_world_is_glanceable_and_verbose_holds_every_id(
        reports: dict[str, Any], world: str) -> None:
    report = reports[world]
    text = render_check_text(report)
    assert_glanceable(report, text)
    assert len(text.splitlines()) <= 40
    verbose = render_check_text(report, verbose=True)
    assert_no_repetition(report, verbose)
    tree = verbose.split("\n\n")[-1].splitlines()  # the whole tree, a line a node
    assert tree[0].startswith("situation  ")
    assert len(tree) == nodes(report["tree"])
    for ident in (leaf["id"] for leaf in leaves(report["tree"])):
        assert sum(f" {ident}  " in line for line in tree) == 1, ident
    if f"{UNICODE['ellipsis']} " not in text:  # nothing cut: the same summary first
        assert verbose.startswith(text[:-len(FOOTER)])
    assert render_check_text(report) == text  # the same dict, the same text


def test_the_tree_no_longer_repeats_the_statement(reports: dict[str, Any]) -> None:
    verbose = render_check_text(reports["breakfast"], verbose=True)
    line = next(ln for ln in verbose.splitlines() if "geometry:in_region(table_1)" in ln)
    assert line.endswith(f"{UNICODE['met']} geometry:in_region(table_1)  1.00  logical  "
                         "table_1 is in kitchen")
    iai = render_check_text(reports["iai_kitchen"], verbose=True)
    line = next(ln for ln in iai.splitlines() if "geometry:in_region(drawer_fridge_lower)" in ln)
    # evidence that begins with the statement shows only what it adds
    assert line.endswith("drawer_fridge_lower is in drawer_fridge_lower_inside (…, kitchen)")


# ---------------------------------------------------------------------------------------------
# violations
# ---------------------------------------------------------------------------------------------


def violation_block(text: str) -> list[str]:
    block = sections(text)[1]
    assert re.fullmatch(r"\d+ violated, worst first:", block[0]), block[0]
    return block


def test_bumped_breakfast_lists_violations_first_and_worst_first(
        reports: dict[str, Any]) -> None:
    report = reports["bump"]
    text = render_check_text(report)
    # 7 and geometry's transient not_moving of the three objects that moved
    assert len(report["violations"]) == 10
    assert "10 violated" in text.splitlines()[0]
    block = violation_block(text)
    assert block[0] == "10 violated, worst first:"
    assert len(block) == 1 + 10
    for v, line in zip(report["violations"], block[1:], strict=True):  # the report's order
        assert line.startswith(f"  {UNICODE['violated']} {v['normality']:.2f}  {v['source']}")
        assert v["statement"] in line
        assert text.count(v["statement"]) == 1  # each once
    assert block[1] == (f"  {UNICODE['violated']} 0.00  geometry  table_1 has not moved: moved "
                        "0.124 m and turned 8.0° from its place in the map")
    assert sections(text)[2][0] == "7 unknown, left out of the normality:"  # after them


def test_messy_world_of_80_expectations(reports: dict[str, Any]) -> None:
    report = reports["messy"]
    found = list(leaves(report["tree"]))
    assert 70 <= len(found) <= 90
    text = render_check_text(report)
    assert len(text.splitlines()) <= 40
    lines = source_lines(report, text)
    assert set(lines) == {"geometry", "naive_physics", "projection", "storage"}
    block = violation_block(text)
    shown = block[1:]
    assert len(shown) == len(report["violations"]) <= MAX_VIOLATIONS
    worst = report["violations"][0]
    assert worst["source"] == "storage" and worst["statement"] in shown[0]
    milk = next(ln for ln in shown if "milk_1 is put away in a Refrigerator" in ln)
    assert ": found in cupboard_inside (Cupboard)" in milk
    assert milk.endswith(UNICODE["ellipsis"]) and len(milk) == WIDTH  # long evidence, cut
    assert any("knife_1 touches something: touches nothing" in ln for ln in shown)


def test_many_violations_are_cut_at_the_limit_and_verbose_lists_them_all(
        reports: dict[str, Any]) -> None:
    report = reports["on_floor"]
    assert len(report["violations"]) > MAX_VIOLATIONS + 1  # one more would be shown
    text = render_check_text(report)
    assert len(text.splitlines()) <= 40
    block = violation_block(text)
    assert len(block) == 1 + MAX_VIOLATIONS + 1
    rest = len(report["violations"]) - MAX_VIOLATIONS
    assert block[-1] == f"  {UNICODE['ellipsis']} {rest} more (--verbose lists them all)"
    for v, line in zip(report["violations"], block[1:-1], strict=False):
        assert v["statement"] in line
    verbose = violation_block(render_check_text(report, verbose=True))
    assert len(verbose) == 1 + len(report["violations"])
    for v, line in zip(report["violations"], verbose[1:], strict=True):
        assert v["statement"] in line


def test_a_critical_violation_is_an_alarm() -> None:
    tree = ExpectationCategory("situation", [
        Const("safety:stove", 0.2, critical=0.5, statement="the stove is off"),
        Const("safety:tap", 0.8, statement="the tap is closed"),
        LogicalExpectation("safety:door", "the door is shut", holds=True),
    ]).validate(None, 3.0)
    report = check_report("flat", 3.0, tree)
    assert report["alarms"] == ["safety:stove"]
    text = render_check_text(report)
    assert text.splitlines()[0] == ("flat at t = 3 s: normality 0.20 (3 expectations: "
                                    f"2 violated, 0 unknown), {UNICODE['alarm']} 1 alarm")
    block = violation_block(text)
    assert block[1] == f"  {UNICODE['alarm']} 0.20  safety  the stove is off: value 0.2"
    assert block[2] == f"  {UNICODE['violated']} 0.80  safety  the tap is closed: value 0.8"
    assert "‼ 1 alarm(s)" in render_check_text(report, verbose=True)


# ---------------------------------------------------------------------------------------------
# unknowns: failed sources, a missing extra, stale subjects
# ---------------------------------------------------------------------------------------------


class Broken(KnowledgeSource):
    """A source that fails outright."""

    name = "broken"

    def generate(self, scene: Any) -> Iterator[LogicalExpectation]:
        raise RuntimeError("the ontology server is down")


class NeedsExtra(Expectation):
    """Needs a module that is not installed: every one fails with the same reason."""

    type = "logical"

    def measure(self, scene: Any, t: float) -> Measurement:
        require("kb_expect_no_such_module", "lamps")
        return Measurement(1.0, "lit")


class Lamps(KnowledgeSource):
    """A lamp expectation per entity, each needing a missing extra."""

    name = "lamps"

    def generate(self, scene: Any) -> list[Expectation]:
        return [NeedsExtra(f"lamps:lit({room})", f"the lamp in the {room} is lit",
                           subjects=(room,)) for room in ("hall", "kitchen", "porch")]


def test_a_failed_source_and_a_missing_extra_read_unknown_with_their_reason() -> None:
    report = report_of(WORLDS / "kitchen_morning.yaml", extra=(Broken(), Lamps()))
    text = render_check_text(report)
    assert_glanceable(report, text)
    lines = source_lines(report, text)
    assert lines["broken"].split()[1:] == ["unknown", "1", "expectation", "0", "violated",
                                           "1", "unknown"]
    assert lines["lamps"].split()[1] == "unknown"
    block = sections(text)[1]
    lamps = [e for e in leaves(report["tree"]) if e["source"] == "lamps"]
    assert lamps and all(e["status"] == "failed" for e in lamps)
    i = next(i for i, ln in enumerate(block) if ln.split()[1] == "lamps")
    assert block[i + 1].startswith(f"      {len(lamps)} failed: MissingExtraError: "
                                   "kb_expect_no_such_module is not installed")
    # a long reason wraps onto a second line, so the fix at its end is still read
    assert block[i + 2] == "        'kb_expect_no_such_module'); pip install 'kb-expect[lamps]'"
    j = next(i for i, ln in enumerate(block) if ln.split()[1] == "broken")
    assert block[j].split()[1:] == ["broken", "source"]
    assert "failed: generate raised RuntimeError: the ontology server is down" in block[j + 1]


class Seen(Expectation):
    """Unknown as stale: its subject was last seen ``age`` seconds ago."""

    type = "logical"

    def __init__(self, id: str, subject: str, age: float) -> None:
        super().__init__(id, f"{subject} is where it was", subjects=(subject,))
        self.age = age

    def measure(self, scene: Any, t: float) -> Unknown:
        return stale(self.subjects[0], self.age, 60.0)


def test_stale_reasons_group_by_their_words_and_the_rest_are_counted() -> None:
    same = [Seen(f"eyes:seen(cup_{i})", f"cup_{i}", 75.0) for i in range(4)]
    other = [Seen(f"eyes:seen(box_{i})", f"box_{i}", 60.0 + 10 * i) for i in range(1, 8)]
    tree = ExpectationCategory("situation", [*same, *other, Const("eyes:ok", 1.0)]
                               ).validate(None, 0.0)
    report = check_report("hall", 0.0, tree)
    text = render_check_text(report)
    assert_glanceable(report, text)
    block = sections(text)[1]
    assert block[0] == "11 unknown, left out of the normality:"
    assert block[1] == "  ? eyes  seen(cup_0, cup_1, cup_2, cup_3)"
    assert block[2] == "      4 stale: <subject> was last seen 75 s ago (more than 60 s)"
    # the box reasons differ in their numbers: a group each, the first few shown
    assert len(block) == 1 + 2 * MAX_UNKNOWN_GROUPS + 1
    assert block[3] == "  ? eyes  seen(box_1)"
    assert block[4] == "      1 stale: box_1 was last seen 70 s ago (more than 60 s)"
    hidden = len(other) - (MAX_UNKNOWN_GROUPS - 1)
    assert block[-1] == (f"  {UNICODE['ellipsis']} {hidden} more, for {hidden} other reasons "
                         "(--verbose lists them all)")
    verbose = sections(render_check_text(report, verbose=True))[1]
    assert len(verbose) == 1 + 2 * (1 + len(other))


# ---------------------------------------------------------------------------------------------
# the evidence rule
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("statement, evidence, shown", [
    ("table_1 is in kitchen", "table_1 is in kitchen", None),  # the same words
    ("table_1 is in kitchen", "Table_1  is in\nkitchen.", None),  # case, space, full stop
    ("the cup is supported", "", None),
    ("the cup is supported", "   ", None),
    ("the door is not locked", "locked", "locked"),  # inside the statement, yet news
    ("the cup is in the sink", "in the sink", "in the sink"),
    ("drawer_1 is in cabinet", "drawer_1 is in cabinet, kitchen", "…, kitchen"),
    ("drawer_1 is in cabinet", "drawer_1 is in cabinet.", None),
    ("cup_1 is in kitchen", "cup_1 is in kitchen_island", "cup_1 is in kitchen_island"),
    ("cup_1 is in kitchen", "cup_1 is in kitchens", "cup_1 is in kitchens"),
    ("the floor is dry", "does not hold", "does not hold"),
    ("table_1 has not moved", "moved 0.124 m\nand turned 8.0°", "moved 0.124 m and turned 8.0°"),
])
def test_informative_evidence(statement: str, evidence: str, shown: str | None) -> None:
    assert informative_evidence(statement, evidence) == shown


def test_render_text_drops_repeated_evidence_and_keeps_the_rest() -> None:
    tree = ExpectationCategory("situation", [
        LogicalExpectation("geometry:in_region(cup_1)", "cup_1 is in kitchen",
                           holds=lambda s, t: (True, "cup_1 is in kitchen")),
        LogicalExpectation("geometry:in_region(pan_1)", "pan_1 is in drawer",
                           holds=lambda s, t: (True, "pan_1 is in drawer, kitchen")),
        LogicalExpectation("geometry:dry", "the floor is dry", holds=False),
    ]).validate(None, 0.0)
    lines = render_text(tree, symbols=ASCII).splitlines()
    assert lines[1] == "|-- + in_region(cup_1)  1.00  logical  geometry: cup_1 is in kitchen"
    assert lines[2] == ("|-- + in_region(pan_1)  1.00  logical  geometry: pan_1 is in drawer "
                        "(..., kitchen)")
    assert lines[3] == "`-- x dry  0.00  logical  geometry: the floor is dry (does not hold)"
    by_id = render_text(tree, symbols=ASCII, ids=True).splitlines()
    assert by_id[1] == "|-- + geometry:in_region(cup_1)  1.00  logical  cup_1 is in kitchen"


# ---------------------------------------------------------------------------------------------
# the dict as input
# ---------------------------------------------------------------------------------------------


def test_the_same_text_from_the_json_read_back_and_in_ascii(reports: dict[str, Any]) -> None:
    report = reports["kitchen_morning"]
    back = json.loads(dumps(report))
    assert render_check_text(back) == render_check_text(report)
    assert render_check_text(back, verbose=True) == render_check_text(report, verbose=True)
    ascii_text = render_check_text(report, symbols=ASCII, verbose=True)
    assert all(ch.isascii() or ch == "°" for ch in ascii_text)  # ° is the evidence's own
    translated = render_check_text(report, verbose=True)
    for key in UNICODE:
        translated = translated.replace(UNICODE[key], ASCII[key])
    assert translated == ascii_text


def test_a_spec_dict_without_the_added_fields() -> None:
    report = {"world": "w", "time": 1.5, "normality": 0.5, "violations": [
        {"id": "x:a", "source": "x", "subjects": [], "statement": "a holds", "normality": 0.0,
         "evidence": "does not hold", "path": ["situation", "a"]}],
        "tree": {"name": "situation", "kind": "category", "combiner": "mean", "normality": 0.5,
                 "sources": ["x"], "children": [
                     {"name": "a", "kind": "expectation", "id": "x:a", "type": "logical",
                      "source": "x", "subjects": [], "statement": "a holds", "normality": 0.0,
                      "evidence": "does not hold"},
                     {"name": "b", "kind": "expectation", "id": "x:b", "type": "logical",
                      "source": "x", "subjects": [], "statement": "b holds", "normality": 1.0,
                      "evidence": "holds"},
                     {"name": "c", "kind": "expectation", "id": "x:c", "type": "logical",
                      "source": "x", "subjects": [], "statement": "c holds",
                      "normality": None, "evidence": "not ready yet"}]}}
    assert render_check_text(report).splitlines() == [
        "w at t = 1.5 s: normality 0.50 (3 expectations: 1 violated, 1 unknown)",
        "  x  0.50  3 expectations  1 violated  1 unknown",
        "",
        "1 violated, worst first:",
        f"  {UNICODE['violated']} 0.00  x  a holds: does not hold",
        "",
        "1 unknown, left out of the normality:",
        "  ? x  c",
        "      1 not validated: not ready yet",
        "",
        FOOTER]
    tree = render_check_text(report, verbose=True).split("\n\n")[-1]
    assert tree.splitlines()[0] == "situation  0.50  mean  [x]  1 unknown"


def test_an_empty_tree() -> None:
    report = check_report("void", 0.0, ExpectationCategory("situation").validate(None, 0.0))
    assert render_check_text(report).splitlines() == [
        "void at t = 0 s: normality unknown (0 expectations: 0 violated, 0 unknown)",
        "  no expectations", "", FOOTER]


@pytest.mark.parametrize("change, field", [
    (lambda r: r.pop("tree"), "tree"),
    (lambda r: r.update(world=3), "world"),
    (lambda r: r.update(time="now"), "time"),
    (lambda r: r.update(normality=1.5), "normality"),
    (lambda r: r.update(violations={}), "violations"),
    (lambda r: r.update(violations=[7]), "violations[0]"),
    (lambda r: r["tree"]["children"][0].update(normality="high"), "tree.children[0].normality"),
    (lambda r: r["tree"]["children"][0].pop("statement"), "tree.children[0].statement"),
    (lambda r: r["tree"]["children"][0].update(kind="leaf"), "tree.children[0].kind"),
    (lambda r: r["tree"].update(children=None), "tree.children"),
])
def test_a_bad_report_names_the_field(change: Any, field: str) -> None:
    tree = ExpectationCategory("situation", [Const("x:a", 0.5)]).validate(None, 0.0)
    report = json.loads(dumps(check_report("w", 0.0, tree)))
    change(report)
    with pytest.raises(InputError) as info:
        render_check_text(report)
    assert info.value.field == field
    with pytest.raises(InputError, match="report: must be a mapping, got a list"):
        render_check_text([])  # type: ignore[arg-type]


class Because(Expectation):
    """Unknown for the reason given."""

    type = "logical"

    def __init__(self, id: str, reason: str) -> None:
        super().__init__(id, "it can be judged")
        self.reason = reason

    def measure(self, scene: Any, t: float) -> Unknown:
        return Unknown(self.reason, Status.FAILED)


def test_a_long_reason_takes_two_lines_at_most() -> None:
    reason = " ".join(f"word{i}" for i in range(80))
    tree = ExpectationCategory("situation", [Because("x:long", reason)]).validate(None, 0.0)
    block = sections(render_check_text(check_report("w", 0.0, tree)))[1]
    assert block[1] == "  ? x  long"
    assert block[2].startswith("      1 failed: word0 word1 ")
    assert block[3].startswith("        word") and block[3].endswith(UNICODE["ellipsis"])
    assert len(block) == 4 and all(len(line) <= WIDTH for line in block)
    verbose = render_check_text(check_report("w", 0.0, tree), verbose=True)
    assert reason in verbose.splitlines()[-1]  # the tree keeps every word


@pytest.mark.parametrize("count, listed", [(MAX_VIOLATIONS + 1, MAX_VIOLATIONS + 1),
                                           (MAX_VIOLATIONS + 2, MAX_VIOLATIONS)])
def test_one_more_violation_is_listed_rather_than_counted(count: int, listed: int) -> None:
    tree = ExpectationCategory("situation", [Const(f"x:c{i:02}", 0.5) for i in range(count)]
                               ).validate(None, 0.0)
    block = violation_block(render_check_text(check_report("w", 0.0, tree)))
    assert sum(line.startswith(f"  {UNICODE['violated']} 0.50  x  ") for line in block) == listed
    assert len(block) == 1 + listed + (listed < count)
