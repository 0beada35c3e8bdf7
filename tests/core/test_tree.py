"""Category trees, the normality snapshot, the critical rule, diagnosis and views."""

from __future__ import annotations

from pathlib import Path

import pytest

from kb_expect import (
    DuplicateIdError,
    ExpectationCategory,
    InputError,
    LogicalExpectation,
    Max,
    Mean,
    Min,
    NotFoundError,
    ProbabilisticExpectation,
    Product,
    Status,
    Threshold,
    WeightedMean,
    by_source,
    by_subject,
    diagnose,
)
from kb_expect.tree.nodes import NormalityNode

from .helpers import Const, logical

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

ALL_COMBINERS = [Mean(), WeightedMean({"b": 3.0}), Min(), Max(), Product(), Threshold(0.5)]


def value(node: NormalityNode, key: str) -> float | None:
    hit = node.find(key)
    assert hit is not None, key
    return hit.normality


# ---------------------------------------------------------------------------------------------
# Figure 3 of the paper
# ---------------------------------------------------------------------------------------------


def figure3() -> ExpectationCategory:
    return ExpectationCategory("situation", [
        ExpectationCategory("objects", [
            LogicalExpectation("paper:table_not_moved", "the table has not moved", holds=True),
            LogicalExpectation("paper:cup_on_table", "the cup is on the table", holds=True),
        ]),
        ExpectationCategory("human", [
            ProbabilisticExpectation("paper:next_location", "the person goes to the cupboard",
                                     distribution={"cupboard": 0.92, "fridge": 0.08},
                                     observed="cupboard", mode="raw"),
            ProbabilisticExpectation("paper:activity", "the person prepares breakfast",
                                     distribution={"prepare_breakfast": 0.85, "clean": 0.15},
                                     observed="prepare_breakfast", mode="raw"),
        ]),
    ])


PAPER_ROOT = ("the paper's Figure 3 prints 0.95 for the root, but the exact mean is "
              "mean(1, 0.885) = 0.9425 (0.94 to two places): the paper rounded the human "
              "category to 0.89 first, and mean(1, 0.89) = 0.945 rounds up to 0.95")


def check_figure3(tree: NormalityNode) -> None:
    # objects: mean(1, 1) = 1; human: mean(0.92, 0.85) = 0.885; situation: mean(1, 0.885)
    assert tree.name == "situation" and tree.kind == "category"
    assert value(tree, "objects") == 1.0
    assert value(tree, "human") == pytest.approx(0.885, abs=1e-12)
    assert tree.normality == pytest.approx(0.9425, abs=1e-12), PAPER_ROOT
    assert round(value(tree, "human"), 2) == 0.89  # as printed in the paper
    # the root as printed here (0.94), not as in the paper (0.95): see PAPER_ROOT
    assert round(tree.normality, 2) == 0.94 or round(tree.normality + 1e-9, 2) == 0.94, \
        PAPER_ROOT
    assert f"{tree.normality:.2f}" == "0.94", PAPER_ROOT
    # the paper's own figure: the human category rounded first, then the mean
    assert (1.0 + 0.89) / 2 == pytest.approx(0.945, abs=1e-12), PAPER_ROOT
    assert tree.sources == ("paper",)
    assert [c.name for c in tree.children] == ["objects", "human"]


def test_figure3() -> None:
    tree = figure3().validate(None, 0.0)
    check_figure3(tree)
    assert value(tree, "paper:next_location") == 0.92
    assert value(tree, "paper:activity") == 0.85
    assert diagnose(tree)[0].node.key == "paper:activity"  # 0.85 lowers more than 0.92


def test_figure3_example_script_builds_the_same_tree() -> None:
    from kb_expect.testing import load_script

    module = load_script(EXAMPLES / "figure3.py", "figure3_example")
    check_figure3(module.figure3().validate(scene=None, t=0.0))


# ---------------------------------------------------------------------------------------------
# The critical rule
# ---------------------------------------------------------------------------------------------


def deep_tree(critical_value: float, critical: float | None = 0.5,
              root_combiner: object = None, inner: object = None) -> ExpectationCategory:
    """situation / home / kitchen / <critical leaf> with many met siblings at every level."""
    kitchen = ExpectationCategory("kitchen", [
        Const("safety:stove_off", critical_value, critical=critical),
        *[Const(f"k:{i}", 1.0) for i in range(9)],
    ], combiner=inner)  # type: ignore[arg-type]
    home = ExpectationCategory("home", [kitchen, *[Const(f"h:{i}", 1.0) for i in range(5)]],
                               combiner=inner)  # type: ignore[arg-type]
    garden = ExpectationCategory("garden", [Const(f"g:{i}", 1.0) for i in range(4)],
                                 combiner=inner)  # type: ignore[arg-type]
    return ExpectationCategory("situation", [home, garden, Const("r:ok", 1.0)],
                               combiner=root_combiner)  # type: ignore[arg-type]


def test_without_critical_the_mean_hides_the_violation() -> None:
    tree = deep_tree(0.0, critical=None).validate(None, 0.0)
    # kitchen: 9/10; home: (0.9 + 5)/6; situation: (home + 1 + 1)/3
    kitchen = 0.9
    home = (kitchen + 5) / 6
    assert value(tree, "kitchen") == pytest.approx(kitchen)
    assert value(tree, "home") == pytest.approx(home)
    assert tree.normality == pytest.approx((home + 2) / 3)
    assert tree.normality > 0.9
    assert tree.alarms == ()


def test_critical_at_zero_deep_sets_category_and_root_to_zero() -> None:
    tree = deep_tree(0.0).validate(None, 0.0)
    assert value(tree, "kitchen") == 0.0
    assert value(tree, "home") == 0.0
    assert tree.normality == 0.0
    assert value(tree, "garden") == 1.0  # a sibling branch is not touched
    leaf = tree.find("safety:stove_off")
    assert leaf is not None
    assert tree.alarms == (leaf,)
    assert tree.find("home").alarms == (leaf,)  # type: ignore[union-attr]
    assert tree.find("garden").alarms == ()  # type: ignore[union-attr]


def test_critical_below_threshold_caps_at_its_value() -> None:
    # critical=0.8, measured 0.6: every ancestor is at most 0.6
    tree = deep_tree(0.6, critical=0.8).validate(None, 0.0)
    assert value(tree, "kitchen") == 0.6
    assert value(tree, "home") == 0.6
    assert tree.normality == 0.6


@pytest.mark.parametrize("measured", [0.5, 0.7, 1.0])
def test_critical_at_or_above_threshold_has_no_extra_effect(measured: float) -> None:
    with_critical = deep_tree(measured, critical=0.5).validate(None, 0.0)
    plain = deep_tree(measured, critical=None).validate(None, 0.0)
    assert with_critical.alarms == ()
    kitchen = (measured + 9) / 10
    home = (kitchen + 5) / 6
    assert value(with_critical, "kitchen") == pytest.approx(kitchen)
    assert with_critical.normality == pytest.approx((home + 2) / 3)
    assert with_critical.normality == plain.normality


@pytest.mark.parametrize("combiner", ALL_COMBINERS, ids=lambda c: c.name)
def test_critical_rule_under_every_combiner(combiner: object) -> None:
    tree = deep_tree(0.0, root_combiner=combiner, inner=combiner).validate(None, 0.0)
    assert value(tree, "kitchen") == 0.0
    assert value(tree, "home") == 0.0
    assert tree.normality == 0.0
    assert [a.key for a in tree.alarms] == ["safety:stove_off"]


def test_critical_under_max_root() -> None:
    # Max at the root would pick the fully met garden (1.0); the alarm still caps it at 0
    tree = deep_tree(0.0, root_combiner=Max()).validate(None, 0.0)
    assert value(tree, "garden") == 1.0
    assert tree.normality == 0.0
    # and without the critical mark Max gives 1
    assert deep_tree(0.0, critical=None, root_combiner=Max()).validate(None, 0.0).normality == 1.0


def test_two_alarms_the_lowest_wins() -> None:
    root = ExpectationCategory("r", [
        ExpectationCategory("a", [Const("x:1", 0.3, critical=0.9), Const("x:2", 1.0)]),
        ExpectationCategory("b", [Const("y:1", 0.1, critical=0.5), Const("y:2", 1.0)]),
    ])
    tree = root.validate(None, 0.0)
    assert value(tree, "a") == 0.3
    assert value(tree, "b") == 0.1
    assert tree.normality == 0.1
    assert sorted(a.key for a in tree.alarms) == ["x:1", "y:1"]


def test_critical_unknown_is_no_alarm() -> None:
    root = ExpectationCategory("r", [Const("x:1", None, critical=0.9), Const("x:2", 0.8)])
    tree = root.validate(None, 0.0)
    assert tree.normality == 0.8
    assert tree.alarms == ()


# ---------------------------------------------------------------------------------------------
# Unknown children
# ---------------------------------------------------------------------------------------------


def test_unknown_children_are_left_out() -> None:
    root = ExpectationCategory("r", [Const("x:a", 1.0), Const("x:b", None), Const("x:c", 0.5),
                                     Const("x:d", Status.STALE)])
    tree = root.validate(None, 0.0)
    assert tree.normality == 0.75  # mean of 1.0 and 0.5 only
    assert tree.unknown == ("x:b", "x:d")
    assert tree.find("x:d").status is Status.STALE  # type: ignore[union-attr]


@pytest.mark.parametrize("combiner", ALL_COMBINERS, ids=lambda c: c.name)
def test_unknown_is_never_counted_as_zero_or_one(combiner: object) -> None:
    known = ExpectationCategory("k", [Const("x:a", 0.6), Const("x:b", 0.2)],
                                combiner=combiner)  # type: ignore[arg-type]
    mixed = ExpectationCategory("k", [Const("x:a", 0.6), Const("x:u", None), Const("x:b", 0.2),
                                      Const("x:v", None)],
                                combiner=combiner)  # type: ignore[arg-type]
    assert mixed.validate(None, 0.0).normality == known.validate(None, 0.0).normality


def test_all_unknown_category_is_unknown_and_left_out_above() -> None:
    root = ExpectationCategory("r", [
        ExpectationCategory("blind", [Const("x:a", None), Const("x:b", Status.FAILED)]),
        ExpectationCategory("seen", [Const("y:a", 0.4)]),
    ])
    tree = root.validate(None, 0.0)
    assert value(tree, "blind") is None
    assert tree.find("blind").unknown == ("x:a", "x:b")  # type: ignore[union-attr]
    assert tree.normality == 0.4
    assert tree.unknown == ("blind",)


def test_empty_category_is_unknown() -> None:
    assert ExpectationCategory("empty").validate(None, 0.0).normality is None
    root = ExpectationCategory("r", [ExpectationCategory("empty"), Const("x:a", 0.3)])
    tree = root.validate(None, 0.0)
    assert tree.normality == 0.3
    assert tree.unknown == ("empty",)
    assert tree.find("empty").status is Status.INVALID  # type: ignore[union-attr]


def test_everything_unknown_gives_unknown_root() -> None:
    root = ExpectationCategory("r", [ExpectationCategory("a", [Const("x:a", None)]),
                                     Const("x:b", None)])
    assert root.validate(None, 0.0).normality is None


def test_failing_expectation_does_not_break_the_tree() -> None:
    def boom(scene: object, t: float) -> bool:
        raise ZeroDivisionError("oops")

    root = ExpectationCategory("r", [logical("x:a", boom), logical("x:b", True)])
    tree = root.validate(None, 0.0)
    assert tree.normality == 1.0
    assert tree.find("x:a").status is Status.FAILED  # type: ignore[union-attr]


# ---------------------------------------------------------------------------------------------
# add / remove / replace / find
# ---------------------------------------------------------------------------------------------


def kitchen_tree() -> ExpectationCategory:
    return ExpectationCategory("situation", [
        ExpectationCategory("objects", [
            ExpectationCategory("cups", [logical("p:cup1"), logical("p:cup2", False)]),
            logical("p:table"),
        ]),
        ExpectationCategory("human", [logical("h:there")]),
    ])


def shape(cat: ExpectationCategory) -> list:
    return [(c.name, shape(c)) if isinstance(c, ExpectationCategory) else c.id
            for c in cat.children]


def test_children_in_order_and_paths() -> None:
    root = kitchen_tree()
    assert shape(root) == [("objects", [("cups", ["p:cup1", "p:cup2"]), "p:table"]),
                           ("human", ["h:there"])]
    assert root.category("objects/cups").path == ("situation", "objects", "cups")
    assert root.category(("objects", "cups")).root is root
    assert [e.id for e in root.expectations()] == ["p:cup1", "p:cup2", "p:table", "h:there"]
    assert "p:cup2" in root and "p:cup2" in root.category("objects")
    assert "p:cup2" not in root.category("human")
    assert root.parent_of("p:cup2") is root.category("objects/cups")


@pytest.mark.parametrize("where", ["", "objects", "objects/cups", "human"])
def test_duplicate_id_anywhere_is_refused_and_tree_unchanged(where: str) -> None:
    root = kitchen_tree()
    before = shape(root)
    with pytest.raises(DuplicateIdError, match="p:cup1"):
        root.category(where).add(logical("p:cup1"))
    assert shape(root) == before
    assert root.parent_of("p:cup1") is root.category("objects/cups")


def test_duplicate_id_inside_an_added_category_is_refused() -> None:
    root = kitchen_tree()
    before = shape(root)
    newcomer = ExpectationCategory("drawers", [
        logical("d:open"), ExpectationCategory("deep", [logical("p:table")])])
    with pytest.raises(DuplicateIdError, match="p:table"):
        root.category("human").add(newcomer)
    assert shape(root) == before
    assert newcomer.parent is None
    # the refused category is intact and can go elsewhere once the clash is gone
    assert newcomer.find("p:table").id == "p:table"  # type: ignore[union-attr]
    root.remove("p:table")
    root.add(newcomer)
    assert root.parent_of("p:table") is root.category("drawers/deep")


def test_duplicate_id_is_an_input_error() -> None:
    assert issubclass(DuplicateIdError, InputError)


def test_duplicate_sibling_category_name_is_refused() -> None:
    root = kitchen_tree()
    before = shape(root)
    with pytest.raises(DuplicateIdError, match="objects"):
        root.add(ExpectationCategory("objects", [logical("z:new")]))
    assert shape(root) == before
    assert "z:new" not in root
    # the same name is fine under another parent
    root.category("human").add(ExpectationCategory("objects", [logical("z:new")]))
    assert root.parent_of("z:new").path == ("situation", "human", "objects")


def test_duplicate_in_constructor_is_refused() -> None:
    with pytest.raises(DuplicateIdError):
        ExpectationCategory("r", [logical("a:x"), logical("a:x", False)])


def test_adding_a_category_with_a_parent_is_refused() -> None:
    root = kitchen_tree()
    other = ExpectationCategory("other")
    cups = root.category("objects/cups")
    with pytest.raises(InputError, match="already belongs"):
        other.add(cups)
    assert cups.parent is root.category("objects")
    assert other.children == ()


def test_a_category_cannot_contain_itself() -> None:
    root = kitchen_tree()
    with pytest.raises(InputError):
        root.category("objects/cups").add(root)
    with pytest.raises(InputError):
        root.add(root)


def test_non_node_is_refused() -> None:
    with pytest.raises(InputError):
        ExpectationCategory("r").add("p:cup")  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", ["", "a/b", None])
def test_bad_category_names(bad: object) -> None:
    with pytest.raises(InputError):
        ExpectationCategory(bad)  # type: ignore[arg-type]


def test_remove_expectation_deep_and_category() -> None:
    root = kitchen_tree()
    removed = root.remove("p:cup2")
    assert removed.id == "p:cup2"  # type: ignore[union-attr]
    assert "p:cup2" not in root
    assert shape(root.category("objects/cups")) == ["p:cup1"]
    root.add(removed)  # the id is free again, anywhere
    assert root.parent_of("p:cup2") is root
    root.remove("p:cup2")
    root.category("objects/cups").add(removed)
    assert shape(root.category("objects/cups")) == ["p:cup1", "p:cup2"]

    objects = root.remove("objects")
    assert isinstance(objects, ExpectationCategory) and objects.parent is None
    assert "p:cup1" not in root and "p:table" not in root
    # the removed category keeps its own expectations and can be validated alone
    assert "p:cup1" in objects
    assert objects.validate(None, 0.0).normality == pytest.approx(0.75)  # mean(cups 0.5, table 1)


def test_remove_missing_is_not_found() -> None:
    root = kitchen_tree()
    with pytest.raises(NotFoundError, match="nosuch"):
        root.remove("p:nosuch")
    with pytest.raises(NotFoundError):
        root.category("human").remove("p:cup1")  # exists, but not beneath "human"
    assert "p:cup1" in root
    assert issubclass(NotFoundError, KeyError)


def test_replace_keeps_the_position() -> None:
    root = kitchen_tree()
    old = root.replace("p:cup1", logical("p:cup1", False))
    assert old.id == "p:cup1"  # type: ignore[union-attr]
    assert shape(root.category("objects/cups")) == ["p:cup1", "p:cup2"]
    assert value(root.validate(None, 0.0), "cups") == 0.0

    # a different id, in the middle of the order
    cat = ExpectationCategory("c", [logical("a:1"), logical("a:2"), logical("a:3")])
    cat.replace("a:2", logical("a:9"))
    assert [c.id for c in cat.children] == ["a:1", "a:9", "a:3"]  # type: ignore[union-attr]
    assert "a:2" not in cat and "a:9" in cat


def test_replace_a_category_keeps_the_position() -> None:
    root = kitchen_tree()
    root.add(logical("r:last"))
    root.replace("objects", ExpectationCategory("things", [logical("p:table")]))
    assert shape(root) == [("things", ["p:table"]), ("human", ["h:there"]), "r:last"]
    assert "p:cup1" not in root
    assert root.parent_of("p:table").name == "things"


def test_replace_refuses_clashes_and_leaves_the_tree() -> None:
    root = kitchen_tree()
    before = shape(root)
    with pytest.raises(DuplicateIdError):
        root.replace("p:cup1", logical("h:there"))  # id used elsewhere
    with pytest.raises(DuplicateIdError):
        root.replace("objects", ExpectationCategory("human"))  # sibling name taken
    with pytest.raises(NotFoundError):
        root.replace("p:nosuch", logical("p:other"))
    assert shape(root) == before


def test_find() -> None:
    root = kitchen_tree()
    assert root.find("p:cup2").id == "p:cup2"  # type: ignore[union-attr]
    assert root.find("cups") is root.category("objects/cups")
    assert root.find("human") is root.category("human")
    assert root.category("objects").find("p:cup1").id == "p:cup1"  # type: ignore[union-attr]
    with pytest.raises(NotFoundError):
        root.find("nothing")
    with pytest.raises(NotFoundError):
        root.category("human").find("p:cup1")  # not beneath human
    with pytest.raises(NotFoundError):
        root.category("nosuch/path")


def test_listener_sees_adds_and_removes() -> None:
    root = kitchen_tree()
    log: list[tuple[list[str], list[str]]] = []
    root.subscribe(lambda added, removed: log.append(([e.id for e in added],
                                                      [e.id for e in removed])))
    root.category("human").add(logical("h:new"))
    root.remove("objects")
    assert log == [(["h:new"], []), ([], ["p:cup1", "p:cup2", "p:table"])]
    with pytest.raises(InputError):
        root.category("human").subscribe(lambda a, r: None)


def test_depth_five_tree() -> None:
    # l1 / l2 / l3 / l4 / l5 (categories), each level with one extra leaf beside the deeper one
    l5 = ExpectationCategory("l5", [Const("x:5a", 0.2), Const("x:5b", 0.6)])              # 0.4
    l4 = ExpectationCategory("l4", [l5, Const("x:4", 0.8)])                                # 0.6
    l3 = ExpectationCategory("l3", [l4, Const("x:3a", 0.0), Const("x:3b", 0.9)],
                             combiner=Max())                                               # 0.9
    l2 = ExpectationCategory("l2", [l3, Const("x:2", 0.5)], combiner=Product())            # 0.45
    l1 = ExpectationCategory("l1", [l2, Const("x:1", 1.0), Const("x:1u", None)],
                             combiner=WeightedMean({"l2": 3.0}))  # (3*0.45 + 1)/4 = 0.5875
    tree = l1.validate(None, 0.0)
    assert value(tree, "l5") == pytest.approx(0.4)
    assert value(tree, "l4") == pytest.approx(0.6)
    assert value(tree, "l3") == pytest.approx(0.9)
    assert value(tree, "l2") == pytest.approx(0.45)
    assert tree.normality == pytest.approx(0.5875)
    assert l1.category("l2/l3/l4/l5").path == ("l1", "l2", "l3", "l4", "l5")
    paths = {node.key: path for path, node in tree.walk()}
    assert paths["x:5a"] == ("l1", "l2", "l3", "l4", "l5", "5a")


def test_snapshot_records_time_and_source() -> None:
    tree = ExpectationCategory("r", [Const("geo:a", 0.5), Const("phys:b", 1.0)]).validate(None,
                                                                                        3.5)
    assert tree.sources == ("geo", "phys")
    leaf = tree.find("geo:a")
    assert leaf is not None and leaf.validation is not None
    assert leaf.validation.time == 3.5 and leaf.validation.source == "geo"
    assert leaf.is_leaf and not tree.is_leaf
    assert tree.combiner is not None and tree.combiner.name == "mean"


# ---------------------------------------------------------------------------------------------
# diagnose
# ---------------------------------------------------------------------------------------------


def diagnosis_tree() -> ExpectationCategory:
    return ExpectationCategory("situation", [
        ExpectationCategory("small", [Const("s:half", 0.5, subjects=["cup"]), Const("s:ok", 1.0)]),
        ExpectationCategory("large", [Const("l:zero", 0.0, subjects=["box"]),
                                      *[Const(f"l:{i}", 1.0) for i in range(9)]]),
    ])


def test_diagnose_orders_by_lowering_of_the_root() -> None:
    tree = diagnosis_tree().validate(None, 0.0)
    # small = 0.75, large = 0.9, root = 0.825
    assert tree.normality == pytest.approx(0.825)
    violations = diagnose(tree)
    assert [v.node.key for v in violations] == ["s:half", "l:zero"]
    # s:half fully met: small = 1, root = (1 + 0.9)/2 = 0.95 -> lowers by 0.125
    # l:zero fully met: large = 1, root = (0.75 + 1)/2 = 0.875 -> lowers by 0.05
    assert violations[0].lowering == pytest.approx(0.125)
    assert violations[1].lowering == pytest.approx(0.05)
    assert violations[0].path == ("situation", "small", "half")
    assert violations[1].path == ("situation", "large", "zero")
    assert tree.violations() == violations


def test_diagnose_lists_only_known_violated_leaves() -> None:
    root = ExpectationCategory("r", [Const("x:met", 1.0), Const("x:unk", None),
                                     Const("x:bad", 0.25)])
    assert [v.node.key for v in diagnose(root.validate(None, 0.0))] == ["x:bad"]
    assert diagnose(ExpectationCategory("r", [Const("x:met", 1.0)]).validate(None, 0.0)) == []


def test_diagnose_ties_broken_by_normality_then_id() -> None:
    # under Min only the worst leaf lowers the root; the others lower it by 0
    root = ExpectationCategory("r", [Const("x:c", 0.9), Const("x:b", 0.9), Const("x:a", 0.95),
                                     Const("x:worst", 0.1)], combiner=Min())
    violations = diagnose(root.validate(None, 0.0))
    assert [v.node.key for v in violations] == ["x:worst", "x:b", "x:c", "x:a"]
    # lifting x:worst to 1, the min becomes 0.9: lowering 0.8
    assert violations[0].lowering == pytest.approx(0.8)
    assert [v.lowering for v in violations[1:]] == [0.0, 0.0, 0.0]


def test_diagnose_critical_alarm_lowering() -> None:
    tree = deep_tree(0.0).validate(None, 0.0)
    (v,) = diagnose(tree)
    assert v.node.key == "safety:stove_off"
    # without the alarm the leaf fully met makes every leaf 1: root 1, lowering 1
    assert v.lowering == pytest.approx(1.0)
    assert v.path == ("situation", "home", "kitchen", "stove_off")


def test_violation_to_dict_has_exactly_the_spec_fields() -> None:
    tree = diagnosis_tree().validate(None, 0.0)
    d = diagnose(tree)[0].to_dict()
    assert set(d) == {"id", "source", "subjects", "statement", "normality", "evidence", "path"}
    assert d == {"id": "s:half", "source": "s", "subjects": ["cup"],
                 "statement": "constant 0.5", "normality": 0.5, "evidence": "value 0.5",
                 "path": ["situation", "small", "half"]}


# ---------------------------------------------------------------------------------------------
# views
# ---------------------------------------------------------------------------------------------


def views_tree() -> NormalityNode:
    return ExpectationCategory("situation", [
        ExpectationCategory("objects", [
            Const("geometry:cup_on_table", 1.0, subjects=["cup", "table"]),
            Const("physics:cup_stable", 0.5, subjects=["cup"]),
        ]),
        ExpectationCategory("human", [
            Const("human:at_cupboard", 0.0, subjects=["person"]),
            Const("geometry:room_tidy", 0.25),            # no subject
            Const("physics:unknown", None, subjects=["cup"]),
        ]),
    ]).validate(None, 0.0)


def leaves_under(view: NormalityNode) -> dict[str, list[str]]:
    return {c.name: [leaf.key for leaf in c.children] for c in view.children}


def test_by_source() -> None:
    tree = views_tree()
    view = by_source(tree)
    assert view.name == "by source"
    assert leaves_under(view) == {
        "geometry": ["geometry:cup_on_table", "geometry:room_tidy"],
        "human": ["human:at_cupboard"],
        "physics": ["physics:cup_stable", "physics:unknown"],
    }
    assert value(view, "geometry") == pytest.approx(0.625)  # mean(1, 0.25)
    assert value(view, "human") == 0.0
    assert value(view, "physics") == 0.5  # the unknown is left out
    # (0.625 + 0 + 0.5) / 3
    assert view.normality == pytest.approx(0.375)
    # leaves are shared with the original snapshot, not copied
    original = {node.key: node for _, node in tree.walk() if node.is_leaf}
    for group in view.children:
        for leaf in group.children:
            assert leaf is original[leaf.key]


def test_by_subject_a_leaf_with_two_subjects_appears_under_both() -> None:
    tree = views_tree()
    view = by_subject(tree)
    assert view.name == "by subject"
    assert leaves_under(view) == {
        "cup": ["geometry:cup_on_table", "physics:cup_stable", "physics:unknown"],
        "person": ["human:at_cupboard"],
        "table": ["geometry:cup_on_table"],
    }
    assert view.find("cup").children[0] is view.find("table").children[0]  # type: ignore
    assert value(view, "cup") == 0.75  # mean(1, 0.5), unknown left out
    assert value(view, "table") == 1.0
    # (0.75 + 0 + 1) / 3; the subject-less leaf is not in this view
    assert view.normality == pytest.approx(1.75 / 3)
    assert view.find("geometry:room_tidy") is None


def test_views_take_a_combiner() -> None:
    assert by_source(views_tree(), Min()).normality == 0.0
    assert by_subject(views_tree(), Max()).normality == 1.0


def _same_node(a: NormalityNode, b: NormalityNode) -> None:
    """Every field equal; children the very same nodes, in order."""
    for f in ("name", "kind", "key", "normality", "sources", "combiner", "unknown", "alarms",
              "violated", "combined", "acc"):
        assert getattr(a, f) == getattr(b, f), f
    assert len(a.children) == len(b.children)
    assert all(x is y for x, y in zip(a.children, b.children))


@pytest.mark.parametrize("combiner", [Mean(), Min()])
def test_patched_big_category_equals_a_full_rebuild(combiner: object) -> None:
    import random

    from kb_expect.tree.nodes import (
        category_node,
        leaf_node,
        patched_category,
        violated_children,
    )

    rng = random.Random(7)
    values: list[float | None] = [1.0, 0.0, 0.25, None]
    exps = [Const(f"c:{i}", 1.0) for i in range(300)]

    def node(i: int) -> NormalityNode:
        return leaf_node(exps[i], Const(f"c:{i}", rng.choice(values)).validate(None, 0.0))

    kids = [node(i) for i in range(300)]
    tree = category_node("big", combiner, kids)  # type: ignore[arg-type]
    for step in range(120):
        changes = {i: node(i) for i in rng.sample(range(300), rng.choice([1, 3, 10, 40]))}
        for i, n in changes.items():
            kids[i] = n
        tree = patched_category(tree, changes)
        full = category_node("big", combiner, kids)  # type: ignore[arg-type]
        assert (tree.normality, tree.unknown, tree.violated) == \
            (full.normality, full.unknown, full.violated)
        if step % 3:  # read the children only now and then: the rest stay patched
            assert [c.key for c in violated_children(tree)] == \
                [c.key for c in full.children if c.violated]
        else:
            _same_node(tree, full)
        assert tree.normality == full.normality and tree.unknown == full.unknown
        assert tree.violated == full.violated and tree.acc == full.acc
        assert [v.node.key for v in diagnose(tree)] == [v.node.key for v in diagnose(full)]
    _same_node(tree, full)


def test_diagnose_shares_lifted_roots_only_where_they_are_equal() -> None:
    from kb_expect.tree.nodes import _lifted_root

    inner = ExpectationCategory("inner", [Const("a:0", 0.0), Const("a:1", 0.0),
                                          Const("a:2", 0.5), Const("a:3", 0.5, critical=0.9),
                                          Const("a:4", 1.0)])
    other = ExpectationCategory("other", [Const("b:0", 0.0), Const("b:1", 0.25)],
                                combiner=Min())
    tree = ExpectationCategory("root", [inner, other, Const("c:0", 0.0)]).validate(None, 0.0)
    found = diagnose(tree)
    got = {v.node.key: v.lowering for v in found}
    # every violated leaf (known, below 1) with its path, found by walking the tree
    violated = [(path, leaf) for path, leaf in tree.walk()
                if leaf.is_leaf and leaf.normality is not None and leaf.normality < 1.0]
    assert sorted((v.path, v.node.key) for v in found) == \
        sorted((path, leaf.key) for path, leaf in violated)
    want = {}
    for path, leaf in violated:
        chain = [tree]
        for name in path[1:]:
            chain.append(next(c for c in chain[-1].children if c.name == name))
        lifted = _lifted_root(chain, leaf)
        want[leaf.key] = 0.0 if lifted is None else max(0.0, lifted - tree.normality)
    assert got == want and len(got) == 7


# -- found by mutation testing (mutation/README.md) ---------------------------------------------


def test_combine_leaves_out_the_unknown_and_caps_by_the_alarms() -> None:
    from kb_expect.tree.nodes import combine

    items = [("a", 1.0), ("b", None), ("c", 0.5)]
    assert combine(Mean(), items) == 0.75                      # b is left out, not 0
    assert combine(Min(), items) == 0.5
    assert combine(Mean(), items, alarm_values=(0.4, 0.2)) == 0.2  # the lowest alarm caps
    assert combine(Mean(), items, alarm_values=(0.9,)) == 0.75     # a cap above changes nothing
    assert combine(Mean(), [("b", None)]) is None              # nothing known: unknown
    assert combine(Mean(), [("b", None)], alarm_values=(0.3,)) == 0.3  # unless an alarm says
    assert combine(Mean(), []) is None


def _patched() -> NormalityNode:
    """A big mean category after one change: a patched node whose children are not made."""
    from kb_expect.tree.nodes import (
        _PATCH_MIN,
        _PatchedNode,
        category_node,
        leaf_node,
        patched_category,
    )

    exps = [Const(f"c:{i}", 1.0) for i in range(2 * _PATCH_MIN)]
    kids = [leaf_node(e, e.validate(None, 0.0)) for e in exps]
    first = patched_category(category_node("big", Mean(), kids),
                             {0: leaf_node(exps[0], Const("c:0", 0.0).validate(None, 0.0))})
    node = patched_category(first, {1: leaf_node(exps[1],
                                                 Const("c:1", 0.5).validate(None, 0.0))})
    assert type(node) is _PatchedNode
    return node


def test_a_patched_node_copies_as_the_plain_node_it_stands_for() -> None:
    import copy

    node = _patched()
    plain = copy.copy(node)
    assert type(plain) is NormalityNode
    _same_node(plain, node)
    assert [c.normality for c in plain.children[:3]] == [0.0, 0.5, 1.0]
    assert plain.normality == node.normality == (0.0 + 0.5 + 126) / 128


def test_a_patched_node_has_no_other_attribute() -> None:
    with pytest.raises(AttributeError, match="'_PatchedNode' object has no attribute 'nope'"):
        _patched().nope  # noqa: B018



def test_a_lowering_is_the_rise_of_the_root_were_the_leaf_met() -> None:
    # root mean of 0.0 and 0.5 is 0.25; met, the first lifts it to 0.75 (lowering 0.5), the
    # second to 0.5 (lowering 0.25): "met" is normality 1, not "left out"
    tree = ExpectationCategory("root", [Const("a:0", 0.0), Const("a:1", 0.5)]).validate(
        None, 0.0)
    assert [(v.node.key, v.lowering) for v in diagnose(tree)] == [("a:0", 0.5), ("a:1", 0.25)]
    # one level down, under a min: lifting a:0 leaves the min at a:1's 0.5
    nested = ExpectationCategory("root", [
        ExpectationCategory("inner", [Const("a:0", 0.0), Const("a:1", 0.5)], combiner=Min()),
        Const("b:0", 1.0)]).validate(None, 0.0)
    assert {v.node.key: v.lowering for v in diagnose(nested)} == {"a:0": 0.25, "a:1": 0.0}


def test_diagnose_of_a_lone_leaf() -> None:
    from kb_expect.tree.nodes import leaf_node

    def alone(value: float | None) -> NormalityNode:
        e = Const("a:0", value)
        return leaf_node(e, e.validate(None, 0.0))

    assert diagnose(alone(None)) == [] and diagnose(alone(1.0)) == []
    [only] = diagnose(alone(0.25))
    assert only.node.key == "a:0" and only.lowering == 0.75 and only.path == ("0",)  # its name


def test_lowerings_equal_to_twelve_decimals_are_tied() -> None:
    # a weighted mean where b's lowering exceeds a's by about 3e-13 (rounding noise at
    # this size): they tie, and the tie goes to the lower normality (a), not to b
    w = 2.0 * (1 + 1e-12)
    tree = ExpectationCategory("root", [Const("a:0", 0.0), Const("b:0", 0.5)],
                               combiner=WeightedMean({"b:0": w})).validate(None, 0.0)
    low = {v.node.key: v.lowering for v in diagnose(tree)}
    assert 1e-13 < low["b:0"] - low["a:0"] < 1e-12
    assert round(low["a:0"], 12) == round(low["b:0"], 12)
    assert [v.node.key for v in diagnose(tree)] == ["a:0", "b:0"]


def test_is_close_tree_compares_shape_status_and_values() -> None:
    from kb_expect.tree.nodes import is_close_tree

    def tree(*values: float | None, name: str = "root") -> NormalityNode:
        return ExpectationCategory(name, [Const(f"a:{i}", v) for i, v in enumerate(values)]
                                   ).validate(None, 0.0)

    assert is_close_tree(tree(0.5, 1.0), tree(0.5, 1.0))
    assert is_close_tree(tree(0.0, 1.0), tree(1e-13, 1.0))        # within 1e-12, absolute
    assert not is_close_tree(tree(0.5, 1.0), tree(0.25, 1.0))     # a leaf and the root differ
    assert not is_close_tree(tree(0.5, 1.0), tree(0.5))           # another shape
    assert not is_close_tree(tree(0.5), tree(0.5, name="other"))  # another key
    assert not is_close_tree(tree(0.5, None), tree(0.5, 0.5))     # unknown against known
    # the tolerance applies all the way down
    assert is_close_tree(tree(0.5, 1.0), tree(0.55, 1.0), tol=0.1)
    assert not is_close_tree(tree(0.5, 1.0), tree(0.55, 1.0))


def test_a_leaf_node_counts_itself_violated_only_below_one() -> None:
    from kb_expect.tree.nodes import leaf_node

    def node(value: float | None) -> NormalityNode:
        e = Const("a:0", value)
        return leaf_node(e, e.validate(None, 0.0))

    assert [node(v).violated for v in (1.0, 0.5, 0.0, None)] == [0, 1, 1, 0]
    assert node(0.5).combined == 0.5 and node(0.5).unknown == () and node(0.5).alarms == ()


def test_lifting_one_alarm_leaves_the_other_capping() -> None:
    # two alarms (0.2 and 0.4, critical below 0.5): the root is capped at 0.2; meeting the
    # first lifts it only to the second alarm's 0.4, and meeting the second lifts nothing
    tree = ExpectationCategory("root", [Const("a:0", 0.2, critical=0.5),
                                        Const("a:1", 0.4, critical=0.5),
                                        Const("a:2", 1.0)]).validate(None, 0.0)
    assert tree.normality == 0.2
    assert {v.node.key: v.lowering for v in diagnose(tree)} == {
        "a:0": pytest.approx(0.2), "a:1": 0.0}


def test_an_alarm_and_a_plain_leaf_of_equal_value_do_not_share_a_lifted_root() -> None:
    # the alarm comes first: its lifted root (the cap gone) must not be reused for the
    # plain leaf of the same value after it (whose lifting leaves the cap in place)
    tree = ExpectationCategory("root", [Const("a:0", 0.2, critical=0.5), Const("a:1", 0.2),
                                        Const("a:2", 1.0)]).validate(None, 0.0)
    low = {v.node.key: v.lowering for v in diagnose(tree)}
    assert low["a:1"] == 0.0                       # still capped at 0.2 by a:0
    assert low["a:0"] == pytest.approx((0.2 + 1.0 + 1.0) / 3 - 0.2)


def test_an_incremental_change_keeps_the_cap_of_an_unchanged_alarm() -> None:
    from kb_expect import ExpectationPool, OnChange

    from .helpers import Reader

    # a mean (patched from its exact sum) and a max (recombined) under an unchanged alarm:
    # each category itself stays capped, not only the root above
    pool = ExpectationPool()
    pool.category("m", Max())
    for cat in ("c", "m"):
        pool.add(Const(f"{cat}:alarm", 0.1, critical=0.5), category=cat)
        pool.add(Reader(f"{cat}:r", "r", hooks=(OnChange(),), reads=("r",)), category=cat)
    assert pool.validate({"r": 1.0}, 0.0).normality == 0.1
    tree = pool.validate({"r": 0.5}, 1.0, changed={"r"})
    assert tree.find("c").normality == 0.1 and tree.find("m").normality == 0.1  # type: ignore[union-attr]
    # and an alarm that recovers lifts its cap
    pool.add(Reader("a:crit", "k", hooks=(OnChange(),), reads=("k",), critical=0.5),
             category="d")
    pool.validate({"r": 0.5, "k": 0.2}, 2.0, changed={"k"})
    tree = pool.validate({"r": 0.5, "k": 0.9}, 3.0, changed={"k"})
    assert tree.find("d").normality == 0.9          # type: ignore[union-attr]


def test_a_min_category_whose_only_leaf_stays_unknown() -> None:
    # unknown (not ready), then unknown again (failed): nothing known, so still unknown
    from kb_expect import ExpectationPool, OnChange

    from .helpers import Reader

    pool = ExpectationPool()
    pool.category("c", Min())
    pool.add(Reader("a:r", "r", hooks=(OnChange(),), reads=("r",)), category="c")
    assert pool.validate({"r": None}, 0.0).normality is None
    tree = pool.validate({}, 1.0, changed={"r"})   # KeyError: the leaf fails
    assert tree.find("a:r").status is Status.FAILED  # type: ignore[union-attr]
    assert tree.find("c").normality is None        # type: ignore[union-attr]


def test_an_alarm_caps_a_category_but_never_raises_it() -> None:
    # found by mutation testing: only the property test over random trees caught a cap that
    # always gave the alarm's value. Mean of 0.4 (an alarm, critical 0.5), 0.0 and 0.0 is
    # 0.133: already below the alarm, so it stays; the alarm caps only what lies above it
    low = ExpectationCategory("root", [Const("a:0", 0.4, critical=0.5), Const("a:1", 0.0),
                                       Const("a:2", 0.0)]).validate(None, 0.0)
    assert low.normality == pytest.approx(0.4 / 3)
    high = ExpectationCategory("root", [Const("a:0", 0.4, critical=0.5), Const("a:1", 1.0),
                                        Const("a:2", 1.0)]).validate(None, 0.0)
    assert high.normality == 0.4
