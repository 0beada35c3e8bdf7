"""The expectation pool: changes, groups, hooks and incremental validation."""

from __future__ import annotations

import math
from typing import Any

import pytest

from kb_expect import (
    Always,
    DuplicateIdError,
    Expectation,
    ExpectationCategory,
    ExpectationPool,
    InputError,
    LogicalExpectation,
    Max,
    Measurement,
    Min,
    NotFoundError,
    OnChange,
    OnEvent,
    Periodic,
    Status,
    TreeError,
)
from kb_expect.expectations.observed import ObservedFact
from kb_expect.tree.display import node_to_dict
from kb_expect.tree.nodes import is_close_tree

from .helpers import Const, Reader, logical


class Recorder(Expectation):
    """Always met; records the times it was measured."""

    type = "recorder"

    def __init__(self, id: str, **kwargs: Any) -> None:
        super().__init__(id, "records its validations", **kwargs)
        self.times: list[float] = []

    def measure(self, scene: Any, t: float) -> Measurement:
        self.times.append(t)
        return Measurement(1.0, "recorded")


# ---------------------------------------------------------------------------------------------
# add / adapt / remove
# ---------------------------------------------------------------------------------------------


def test_empty_pool() -> None:
    pool = ExpectationPool()
    assert len(pool) == 0
    tree = pool.validate(None, 0.0)
    assert tree.name == "situation" and tree.normality is None
    assert pool.snapshot is tree


def test_add_creates_categories_and_validates() -> None:
    pool = ExpectationPool()
    pool.add(logical("p:cup", True), category="objects/cups")
    pool.add(logical("p:table", False), category=("objects",))
    pool.add(logical("h:there", True), category="human")
    assert len(pool) == 3 and "p:cup" in pool and "p:nosuch" not in pool
    assert pool.root.category("objects/cups").path == ("situation", "objects", "cups")
    assert pool.get("p:table").id == "p:table"
    assert {e.id for e in pool} == {"p:cup", "p:table", "h:there"}
    assert pool.validation("p:cup").status is Status.INVALID  # not validated yet
    tree = pool.validate(None, 1.0)
    # objects = mean(cups 1, table 0) = 0.5; root = mean(0.5, 1) = 0.75
    assert tree.find("objects").normality == 0.5  # type: ignore[union-attr]
    assert tree.normality == 0.75
    assert pool.validation("p:table").normality == 0.0
    assert pool.validation("p:table").time == 1.0


def test_add_duplicate_id_is_refused() -> None:
    pool = ExpectationPool()
    pool.add(logical("p:cup"), category="objects")
    with pytest.raises(DuplicateIdError, match="p:cup"):
        pool.add(logical("p:cup", False), category="elsewhere")
    assert len(pool) == 1
    assert pool.root.parent_of("p:cup").name == "objects"


def test_add_refuses_non_expectations_and_paths_through_leaves() -> None:
    pool = ExpectationPool()
    with pytest.raises(InputError) as info:
        pool.add("p:cup")  # type: ignore[arg-type]
    assert info.value.field == "expectation"
    assert info.value.message == "must be an Expectation, got 'p:cup'"
    pool.add(logical("p:cup"), category="objects")
    with pytest.raises(InputError) as info:
        pool.add(logical("p:x"), category=("objects", "p:cup"))
    assert info.value.field == "category"
    assert info.value.message == "'p:cup' is an expectation, not a category"


def test_category_gives_its_combiner_to_the_last_name_only() -> None:
    # the categories made on the way are means; the one at the end of the path gets the
    # combiner, whether it is made now or already there
    pool = ExpectationPool()
    deepest = pool.category(("house", "kitchen", "fridge"), Min())
    assert deepest.name == "fridge" and isinstance(deepest.combiner, Min)
    house = pool.root.find("house")
    kitchen = pool.root.find("kitchen")
    assert type(house.combiner).__name__ == "Mean" and type(kitchen.combiner).__name__ == "Mean"
    alone = pool.category("hall", Max())  # a path of one name: that one is the last
    assert isinstance(alone.combiner, Max)
    again = pool.category(("house", "kitchen"), Max())
    assert again is kitchen and isinstance(kitchen.combiner, Max)


def test_reading_views_before_a_validation_is_a_tree_error() -> None:
    with pytest.raises(TreeError) as info:
        ExpectationPool().by_source()
    assert str(info.value) == "the pool has not been validated yet: call validate() first"


def test_adapt_keeps_the_category_and_revalidates() -> None:
    pool = ExpectationPool()
    pool.add(logical("p:a", True), category="objects")
    pool.add(Reader("p:cup", "cup", hooks=(OnChange(),), reads=["cup"]), category="objects")
    pool.add(logical("p:z", True), category="objects")
    scene = {"cup": 1.0}
    assert pool.validate(scene, 0.0).normality == 1.0
    new = Reader("p:cup", "cup_v2", hooks=(OnChange(),), reads=["cup"])
    old = pool.adapt(new)
    assert old is not new and old.id == new.id
    assert pool.get("p:cup") is new
    cat = pool.root.category("objects")
    assert [c.id for c in cat.children] == ["p:a", "p:cup", "p:z"]  # type: ignore[union-attr]
    scene["cup_v2"] = 0.25
    # nothing listed as changed, yet the new version is validated because it is new
    tree = pool.validate(scene, 1.0, changed=set())
    assert new.calls == 1
    assert tree.find("p:cup").normality == 0.25  # type: ignore[union-attr]
    assert tree.normality == pytest.approx(0.75)  # mean(1, 0.25, 1)


def test_adapt_unknown_is_not_found() -> None:
    pool = ExpectationPool()
    with pytest.raises(NotFoundError):
        pool.adapt(logical("p:nosuch"))


def test_remove() -> None:
    pool = ExpectationPool()
    pool.add(logical("p:a", True), category="objects")
    pool.add(logical("p:b", False), category="objects")
    assert pool.validate(None, 0.0).normality == 0.5
    removed = pool.remove("p:b")
    assert removed.id == "p:b" and "p:b" not in pool and len(pool) == 1
    tree = pool.validate(None, 1.0)
    assert tree.normality == 1.0
    assert tree.find("p:b") is None
    with pytest.raises(NotFoundError):
        pool.remove("p:b")
    with pytest.raises(NotFoundError):
        pool.get("p:b")
    with pytest.raises(NotFoundError):
        pool.validation("p:b")


def test_pool_over_an_existing_tree() -> None:
    root = ExpectationCategory("home", [ExpectationCategory("k", [logical("p:a", False)]),
                                        logical("p:b", True)])
    pool = ExpectationPool(root)
    assert len(pool) == 2
    assert pool.validate(None, 0.0).normality == 0.5
    with pytest.raises(InputError):
        ExpectationPool(root.category("k"))  # not a root


def test_category_combiner_change_is_seen() -> None:
    pool = ExpectationPool()
    pool.add(Const("x:a", 0.2), category="c")
    pool.add(Const("x:b", 0.8), category="c")
    assert pool.validate(None, 0.0).normality == pytest.approx(0.5)
    pool.category("c", Min())
    assert pool.validate(None, 1.0).normality == 0.2
    pool.category("c", Max())
    assert pool.validate(None, 2.0).normality == 0.8


def test_validate_refuses_non_finite_time() -> None:
    pool = ExpectationPool()
    with pytest.raises(InputError):
        pool.validate(None, float("nan"))
    with pytest.raises(InputError):
        pool.validate(None, float("inf"))


# ---------------------------------------------------------------------------------------------
# groups
# ---------------------------------------------------------------------------------------------


def test_add_and_remove_group() -> None:
    pool = ExpectationPool()
    pool.add(logical("p:table"), category="objects")
    pool.add_group("breakfast", [logical("h:cereal"), (logical("h:milk"), "kitchen/fridge")],
                   category="human")
    assert pool.groups == {"breakfast": True}
    assert pool.root.parent_of("h:cereal").path == ("situation", "human")
    assert pool.root.parent_of("h:milk").path == ("situation", "kitchen", "fridge")
    assert len(pool) == 3
    pool.remove_group("breakfast")
    assert pool.groups == {}
    assert "h:cereal" not in pool and "h:milk" not in pool and "p:table" in pool
    with pytest.raises(NotFoundError):
        pool.remove_group("breakfast")


def test_group_name_must_be_unique() -> None:
    pool = ExpectationPool()
    pool.add_group("g", [logical("a:1")])
    with pytest.raises(DuplicateIdError):
        pool.add_group("g", [logical("a:2")])
    assert "a:2" not in pool


def test_group_bound_to_the_context() -> None:
    pool = ExpectationPool()
    pool.add(logical("p:table"), category="objects")
    pool.add_group("human", [logical("h:at_cupboard", False), logical("h:calm", True)],
                   category="human", when=lambda ctx: ctx.get("person_present"))
    assert pool.groups == {"human": False}
    assert "h:at_cupboard" not in pool
    assert pool.validate(None, 0.0).normality == 1.0

    pool.update_context({"person_present": True})
    assert pool.groups == {"human": True}
    assert "h:at_cupboard" in pool and "h:calm" in pool
    tree = pool.validate(None, 1.0)
    assert tree.find("human").normality == 0.5  # type: ignore[union-attr]
    assert tree.normality == 0.75  # mean(objects 1, human 0.5)

    pool.update_context({"person_present": True})  # no change: still there, once
    assert len(pool) == 3

    pool.update_context({"person_present": False})
    assert pool.groups == {"human": False}
    assert "h:at_cupboard" not in pool and "h:calm" not in pool
    assert pool.validate(None, 2.0).normality == 1.0

    pool.update_context({"person_present": True})  # and back again
    assert "h:calm" in pool


def test_group_active_at_once_when_the_context_already_holds() -> None:
    pool = ExpectationPool()
    pool.update_context({"person_present": True})
    pool.add_group("human", [logical("h:a")], when=lambda ctx: ctx.get("person_present"))
    assert pool.groups == {"human": True} and "h:a" in pool


def test_group_with_a_clashing_id_is_refused_whole() -> None:
    pool = ExpectationPool()
    pool.add(logical("h:there"), category="human")
    with pytest.raises(DuplicateIdError, match="h:there"):
        pool.add_group("visit", [logical("h:new1"), logical("h:there"), logical("h:new2")])
    assert "h:new1" not in pool and "h:new2" not in pool
    assert len(pool) == 1
    assert "visit" not in pool.groups


def test_group_with_an_id_twice_is_refused() -> None:
    pool = ExpectationPool()
    with pytest.raises(DuplicateIdError):
        pool.add_group("g", [logical("a:1"), logical("a:2"), logical("a:1", False)])
    assert len(pool) == 0 and pool.groups == {}


def test_group_errors_name_the_group_and_the_ids() -> None:
    pool = ExpectationPool()
    pool.add(logical("h:there"), category="human")
    pool.add(logical("h:here"), category="human")
    assert pool.add_group("a", [logical("a:1")]).name == "a"
    with pytest.raises(NotFoundError) as missing:
        pool.remove_group("nobody")
    assert str(missing.value) == "no group 'nobody'"
    pool.add_group("one", [logical("h:there")], when=lambda ctx: ctx.get("go"))
    pool.add_group("two", [logical("h:here")], when=lambda ctx: ctx.get("go"))
    with pytest.raises(DuplicateIdError) as clash:
        pool.update_context({"go": True})
    assert str(clash.value) == (
        "group 'one': expectation id 'h:there' is already in the pool; "
        "group 'two': expectation id 'h:here' is already in the pool")


def test_a_group_that_stays_is_left_alone_by_a_new_context() -> None:
    # the context changes but the group still wants to be there: it is not taken out and
    # put back (which would forget its members' validations)
    pool = ExpectationPool()
    pool.add_group("human", [logical("h:calm")], when=lambda ctx: ctx.get("person", False))
    pool.update_context({"person": True})
    pool.validate(None, 1.0)
    pool.update_context({"person": True, "light": "on"})
    assert pool.validation("h:calm").time == 1.0
    assert pool.groups == {"human": True}


def test_a_group_taken_out_by_the_context_can_be_removed() -> None:
    pool = ExpectationPool()
    group = pool.add_group("human", [logical("h:calm")], when=lambda ctx: ctx.get("person"))
    pool.update_context({"person": True})
    pool.update_context({"person": False})
    assert group.ids == [] and not group.active
    pool.remove_group("human")
    assert pool.groups == {} and len(pool) == 0


def test_context_group_that_clashes_adds_none_of_its_members() -> None:
    pool = ExpectationPool()
    pool.add(logical("h:there"), category="human")
    pool.add_group("visit", [logical("v:new"), logical("h:there")],
                   when=lambda ctx: ctx.get("person_present"))
    with pytest.raises(DuplicateIdError):
        pool.update_context({"person_present": True})
    assert "v:new" not in pool
    assert pool.groups["visit"] is False
    assert len(pool) == 1


# ---------------------------------------------------------------------------------------------
# hooks
# ---------------------------------------------------------------------------------------------


def test_on_change_only_when_a_read_key_changed() -> None:
    scene = {"cup": 1.0, "box": 1.0}
    cup = Reader("p:cup", "cup", hooks=(OnChange(),), reads=["entity:cup"])
    pool = ExpectationPool()
    pool.add(cup)
    assert pool.validate(scene, 0.0).normality == 1.0
    assert cup.calls == 1  # first validation: never validated yet

    scene["cup"] = 0.0  # changed, but nobody says so
    assert pool.validate(scene, 1.0, changed={"entity:box"}).normality == 1.0
    assert pool.validate(scene, 2.0, changed=set()).normality == 1.0
    assert cup.calls == 1

    assert pool.validate(scene, 3.0, changed={"entity:box", "entity:cup"}).normality == 0.0
    assert cup.calls == 2

    scene["cup"] = 0.5
    assert pool.validate(scene, 4.0).normality == 0.5  # changed=None: unknown, so due
    assert cup.calls == 3


def test_on_change_with_several_reads() -> None:
    e = Reader("p:pair", "v", hooks=(OnChange(),), reads=["a", "b"])
    pool = ExpectationPool()
    pool.add(e)
    scene = {"v": 1.0}
    pool.validate(scene, 0.0)
    pool.validate(scene, 1.0, changed={"b"})
    pool.validate(scene, 2.0, changed={"a"})
    pool.validate(scene, 3.0, changed={"c"})
    assert e.calls == 3


def test_periodic_only_every_period() -> None:
    e = Recorder("p:every2", hooks=(Periodic(2.0),))
    pool = ExpectationPool()
    pool.add(e)
    for t in (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0, 5.9, 6.0):
        pool.validate(None, t)
    assert e.times == [0.0, 2.0, 4.0, 6.0]


def test_periodic_counts_from_the_last_validation() -> None:
    e = Recorder("p:every2", hooks=(Periodic(2.0),))
    pool = ExpectationPool()
    pool.add(e)
    for t in (0.0, 1.0, 2.5, 3.0, 4.4, 4.5, 7.0):
        pool.validate(None, t)
    # 0; next due 2 -> validated at 2.5; next due 4.5 -> 4.5; next due 6.5 -> 7.0
    assert e.times == [0.0, 2.5, 4.5, 7.0]


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_periodic_bad_period(bad: float) -> None:
    with pytest.raises(InputError):
        Periodic(bad)


def test_on_event_only_on_that_event() -> None:
    e = Recorder("h:greet", hooks=(OnEvent("arrived"),))
    pool = ExpectationPool()
    pool.add(e)
    pool.validate(None, 0.0)  # never validated: due once
    pool.validate(None, 1.0)
    pool.validate(None, 2.0, events=["left"])
    pool.validate(None, 3.0, events=["arrived"])
    pool.validate(None, 4.0, changed=None)
    pool.validate(None, 5.0, events=["left", "arrived"])
    assert e.times == [0.0, 3.0, 5.0]


def test_always_every_time() -> None:
    e = Recorder("p:always", hooks=(Always(),))
    default = Recorder("p:default")  # Always is the default
    pool = ExpectationPool()
    pool.add(e)
    pool.add(default)
    for t in (0.0, 0.1, 0.2):
        pool.validate(None, t, changed=set())
    assert e.times == default.times == [0.0, 0.1, 0.2]


def test_hooks_combine_with_or() -> None:
    e = Recorder("p:both", hooks=(OnEvent("door"), Periodic(10.0)))
    pool = ExpectationPool()
    pool.add(e)
    for t, events in [(0.0, ()), (1.0, ("door",)), (2.0, ()), (12.0, ())]:
        pool.validate(None, t, events=events)
    # 0: new; 1: the event; 2: nothing; 12: ten seconds after 1.0
    assert e.times == [0.0, 1.0, 12.0]


def test_periodic_is_never_early_when_another_hook_validates() -> None:
    e = Recorder("p:both", hooks=(OnEvent("door"), Periodic(10.0)))
    pool = ExpectationPool()
    pool.add(e)
    for t, events in [(0.0, ()), (1.0, ("door",)), (10.5, ()), (11.0, ()), (20.5, ())]:
        pool.validate(None, t, events=events)
    # 10.5 is only 9.5 s after the door: not due; 11.0 is; 20.5 is 9.5 s after 11.0
    assert e.times == [0.0, 1.0, 11.0]


def test_a_fact_seen_again_is_revalidated_only_when_it_goes_stale() -> None:
    seen = {"cup": 0.0}
    calls: list[float] = []

    class Scene:
        def last_seen(self, id: str) -> float | None:
            return seen.get(id)

    def holds(scene: Any, t: float) -> bool:
        calls.append(t)
        return True

    fact = ObservedFact("p:cup_ok", "the cup is fine", subjects=("cup",), max_age=5.0,
                        holds=holds, reads=["seen:cup"], hooks=(OnChange(),))
    pool = ExpectationPool()
    pool.add(fact)
    scene = Scene()
    pool.validate(scene, 0.0, changed=set())
    seen["cup"] = 3.0
    pool.validate(scene, 3.0, changed={"seen:cup"})
    pool.validate(scene, 5.5, changed=set())  # stale by the first sighting, not the second
    assert calls == [0.0, 3.0]
    assert pool.validation("p:cup_ok").status is Status.VALID
    pool.validate(scene, 8.5, changed=set())  # 5.5 s after the second: stale, not measured
    assert calls == [0.0, 3.0]
    assert pool.validation("p:cup_ok").status is Status.STALE
    assert pool.validation("p:cup_ok").time == 8.5


def test_custom_hook() -> None:
    class AfterTen:
        def due(self, *, last_time: float, t: float, changed: Any, events: Any,
                reads: Any) -> bool:
            return t >= 10.0

    e = Recorder("p:late", hooks=(AfterTen(),))
    pool = ExpectationPool()
    pool.add(e)
    for t in (0.0, 5.0, 10.0, 11.0):
        pool.validate(None, t)
    assert e.times == [0.0, 10.0, 11.0]


def test_not_due_keeps_the_previous_result() -> None:
    scene = {"cup": 0.5}
    e = Reader("p:cup", "cup", hooks=(OnEvent("look"),))
    pool = ExpectationPool()
    pool.add(e)
    pool.validate(scene, 0.0)
    scene["cup"] = 1.0
    assert pool.validate(scene, 1.0).normality == 0.5
    assert pool.validation("p:cup").time == 0.0
    assert pool.validate(scene, 2.0, events=["look"]).normality == 1.0


# ---------------------------------------------------------------------------------------------
# incremental validation
# ---------------------------------------------------------------------------------------------


def three_level_pool() -> tuple[ExpectationPool, dict[str, float | None]]:
    scene: dict[str, float | None] = {k: 1.0 for k in ("cup1", "cup2", "plate", "table",
                                                        "person")}
    pool = ExpectationPool()

    def reader(key: str) -> Reader:
        return Reader(f"p:{key}", key, hooks=(OnChange(),), reads=[f"entity:{key}"])

    pool.add(reader("cup1"), category="objects/cups")
    pool.add(reader("cup2"), category="objects/cups")
    pool.add(reader("plate"), category="objects/plates")
    pool.add(reader("table"), category="objects")
    pool.add(reader("person"), category="human")
    pool.add(logical("h:constant", True), category="human")  # Always, never changes
    return pool, scene


def test_incremental_shares_unchanged_subtrees() -> None:
    pool, scene = three_level_pool()
    first = pool.validate(scene, 0.0)
    assert first.normality == 1.0

    scene["cup1"] = 0.0
    second = pool.validate(scene, 1.0, changed={"entity:cup1"})
    # cups = 0.5; objects = mean(cups 0.5, plates 1, table 1) = 2.5/3; root = (2.5/3 + 1)/2
    assert second.find("cups").normality == 0.5  # type: ignore[union-attr]
    assert second.normality == pytest.approx((2.5 / 3 + 1) / 2)

    def node(tree: Any, key: str) -> Any:
        return tree.find(key)

    # the changed path is new ...
    for key in ("situation", "objects", "cups", "p:cup1"):
        assert node(second, key) is not node(first, key), key
    # ... everything beside it is shared
    for key in ("plates", "human", "p:cup2", "p:table", "p:plate", "p:person", "h:constant"):
        assert node(second, key) is node(first, key), key

    # and it equals a full validation of the same tree
    full = pool.root.validate(scene, 1.0)
    assert is_close_tree(second, full, tol=0.0)
    assert node_to_dict(second) == node_to_dict(full)


def test_incremental_no_change_returns_the_same_snapshot() -> None:
    pool, scene = three_level_pool()
    first = pool.validate(scene, 0.0)
    assert pool.validate(scene, 1.0, changed=set()) is first
    # revalidated but with the same result: still shared
    assert pool.validate(scene, 2.0, changed={"entity:cup1"}) is first


def test_incremental_after_structural_changes_equals_full() -> None:
    pool, scene = three_level_pool()
    pool.validate(scene, 0.0)
    pool.add(Const("p:new", 0.25), category="objects/plates")
    pool.remove("p:person")
    scene["table"] = None  # unknown now
    tree = pool.validate(scene, 1.0, changed={"entity:table"})
    full = pool.root.validate(scene, 1.0)
    assert is_close_tree(tree, full, tol=0.0)
    assert node_to_dict(tree) == node_to_dict(full)
    # plates = mean(1, 0.25); objects = mean(cups 1, plates 0.625) (table unknown);
    # human = 1 (constant only); root = (0.8125 + 1) / 2
    assert tree.find("objects").unknown == ("p:table",)  # type: ignore[union-attr]
    assert tree.normality == pytest.approx((0.8125 + 1) / 2)


def test_incremental_after_group_leaves_equals_full() -> None:
    pool, scene = three_level_pool()
    pool.add_group("visitor", [Const("v:stranger", 0.0)], category="human",
                   when=lambda ctx: ctx.get("visitor", False))
    pool.validate(scene, 0.0)
    pool.update_context({"visitor": True})
    with_visitor = pool.validate(scene, 1.0, changed=set())
    assert with_visitor.find("human").normality == pytest.approx(2 / 3)  # type: ignore
    pool.update_context({"visitor": False})
    without = pool.validate(scene, 2.0, changed=set())
    assert without.find("human").normality == 1.0  # type: ignore[union-attr]
    assert node_to_dict(without) == node_to_dict(pool.root.validate(scene, 2.0))


def test_pool_views_by_source_and_by_subject() -> None:
    pool = ExpectationPool()
    pool.add(LogicalExpectation("a:one", "one", subjects=["cup", "table"], holds=False), "x")
    pool.add(LogicalExpectation("b:two", "two", subjects=["cup"], holds=True), "y")
    with pytest.raises(TreeError):
        pool.by_source()
    pool.validate(None, 0.0)
    src = pool.by_source()
    assert [(c.name, c.normality) for c in src.children] == [("a", 0.0), ("b", 1.0)]
    subj = pool.by_subject()
    assert [(c.name, c.normality) for c in subj.children] == [("cup", 0.5), ("table", 0.0)]


@pytest.mark.parametrize("period", ["2", None, float("nan"), 0, -1.0, True])
def test_periodic_refuses_a_period_that_is_not_a_positive_number(period: Any) -> None:
    with pytest.raises(InputError, match="period"):
        Periodic(period)


class Distance(Expectation):
    """Met while ``scene['d']`` is at most 0.02 m; the evidence is the measured distance."""

    type = "distance"

    def measure(self, scene: Any, t: float) -> Measurement:
        d = scene["d"]
        return Measurement(1.0 if d <= 0.02 else 0.0, f"{d:.3f} m")


def test_a_leaf_changes_with_its_result_and_the_latest_evidence_is_kept_beside_it() -> None:
    scene = {"d": 0.003}
    pool = ExpectationPool()
    pool.add(Distance("p:cup", "the cup has not moved", hooks=(OnChange(),), reads=["pose"]))
    first = pool.validate(scene, 0.0)
    scene["d"] = 0.002                      # the same result, other evidence
    second = pool.validate(scene, 1.0, changed={"pose"})
    assert second is first                  # the tree is shared whole
    assert second.find("p:cup").validation.evidence == "0.003 m"  # type: ignore[union-attr]
    latest = pool.validation("p:cup")
    assert (latest.evidence, latest.time) == ("0.002 m", 1.0)
    scene["d"] = 0.1                        # another result: a new leaf with its evidence
    third = pool.validate(scene, 2.0, changed={"pose"})
    assert third is not first and third.normality == 0.0
    leaf = third.find("p:cup")
    assert leaf is not None and leaf.validation is not None
    assert (leaf.validation.evidence, leaf.validation.time) == ("0.100 m", 2.0)
    assert pool.validation("p:cup") is leaf.validation


class Counter:
    """A trigger over a dict of counters: the keys whose counter rose since a token."""

    def __init__(self) -> None:
        self.counts: dict[str, int] = {}
        self.clock = 0
        self.asked = 0

    def bump(self, key: str) -> None:
        self.clock += 1
        self.counts[key] = self.clock

    def mark(self) -> int:
        return self.clock

    def changed_since(self, token: Any) -> list[str]:
        self.asked += 1
        return [k for k, c in self.counts.items() if c > token]


def test_a_trigger_is_asked_once_per_validation_for_all_its_expectations() -> None:
    from kb_expect import OnTrigger

    trigger = Counter()
    recorders = {k: Recorder(f"p:{k}", hooks=(OnTrigger(trigger, k),)) for k in "abc"}
    pool = ExpectationPool()
    for r in recorders.values():
        pool.add(r)
    pool.validate({}, 0.0)                       # new: all validated
    assert [len(r.times) for r in recorders.values()] == [1, 1, 1]
    trigger.bump("b")
    pool.validate({}, 1.0, changed=set())
    assert [r.times for r in recorders.values()] == [[0.0], [0.0, 1.0], [0.0]]
    pool.validate({}, 2.0, changed=set())        # nothing since: nothing due
    assert recorders["b"].times == [0.0, 1.0]
    assert trigger.asked == 2                    # once per validation, not per expectation
    trigger.bump("a")
    trigger.bump("c")
    pool.validate({}, 3.0)                       # unknown changes: every expectation
    assert [r.times[-1] for r in recorders.values()] == [3.0, 3.0, 3.0]
    pool.remove("p:a")
    pool.remove("p:b")
    pool.remove("p:c")
    assert pool._triggered == {} and pool._tokens == {}  # forgotten with its last expectation


# -- found by mutation testing (mutation/README.md) ---------------------------------------------


def test_validate_errors_name_their_field() -> None:
    pool = ExpectationPool()
    with pytest.raises(InputError) as info:
        pool.validate(None, float("nan"))
    assert info.value.field == "t" and info.value.message == "must be a finite time, got nan"
    for kwargs, field in (({"changed": "pose:cup"}, "changed"), ({"events": "door"}, "events")):
        with pytest.raises(InputError) as info:
            pool.validate(None, 0.0, **kwargs)  # type: ignore[arg-type]
        assert info.value.field == field
        assert info.value.message == "must be a collection of keys or names, not one string"
    with pytest.raises(NotFoundError) as missing:
        pool.get("p:none")
    assert str(missing.value) == "no expectation 'p:none' in the pool"


def test_a_combiner_set_on_the_category_itself_is_seen() -> None:
    # the category's combiner is a plain attribute: set it directly and change a leaf, and
    # the next validation recombines with the new combiner (not patches the old one)
    pool = ExpectationPool()
    pool.add(Reader("x:a", "a", hooks=(OnChange(),), reads=("a",)), category="c")
    pool.add(Const("x:b", 0.8), category="c")
    assert pool.validate({"a": 0.2}, 0.0).normality == pytest.approx(0.5)
    pool.root.find("c").combiner = Min()
    assert pool.validate({"a": 0.4}, 1.0, changed={"a"}).normality == 0.4


def test_a_removed_expectation_is_forgotten_by_every_hook() -> None:
    # removing expectations with each kind of hook leaves nothing due and nothing behind:
    # reads that no OnChange indexes, an event, a trigger never yet asked
    from kb_expect import OnTrigger

    trigger = Counter()
    pool = ExpectationPool()
    pool.add(Recorder("p:always", hooks=(Always(),), reads=("x",)))
    pool.add(Recorder("p:change", hooks=(OnChange(),), reads=("x",)))
    pool.add(Recorder("p:event", hooks=(OnEvent("door"),)))
    pool.add(Recorder("p:trigger", hooks=(OnTrigger(trigger, "k"),)))
    pool.remove("p:trigger")  # before the trigger was ever asked
    pool.validate({}, 0.0)
    for id in ("p:always", "p:change", "p:event"):
        pool.remove(id)
    assert pool.due(1.0, changed=None, events=("door",)) == set()
    assert len(pool) == 0 and pool.validate({}, 1.0, events=("door",)).normality is None


def test_an_id_added_again_is_a_new_expectation() -> None:
    pool = ExpectationPool()
    first = Const("p:cup", 1.0, statement="the cup is on the table")
    pool.add(first)
    pool.validate(None, 0.0)
    pool.remove("p:cup")
    second = Const("p:cup", 1.0, statement="the cup is in the cupboard")
    pool.add(second)
    tree = pool.validate(None, 1.0)
    assert tree.find("p:cup").expectation is second  # type: ignore[union-attr]


def test_a_trigger_and_other_hooks_are_due_together() -> None:
    from kb_expect import OnTrigger

    trigger = Counter()
    on_trigger = Recorder("p:t", hooks=(OnTrigger(trigger, "k"),))
    always = Recorder("p:a", hooks=(Always(),))
    pool = ExpectationPool()
    pool.add(on_trigger)
    pool.add(always)
    pool.validate({}, 0.0)
    trigger.bump("k")
    assert pool.due(1.0, changed=set()) == {"p:t", "p:a"}
    assert pool.due(2.0, changed=set()) == {"p:a"}  # the trigger's own set was not changed


def test_the_root_must_be_a_free_root_category() -> None:
    inner = ExpectationCategory("inner")
    ExpectationCategory("outer", [inner])
    with pytest.raises(InputError) as info:
        ExpectationPool(inner)
    assert info.value.field == "root"
    assert info.value.message == "the pool's root must be a root category"
    root = ExpectationCategory("house")
    ExpectationPool(root)
    with pytest.raises(InputError) as info:
        ExpectationPool(root)  # a second pool over the same tree
    assert info.value.field == "root"
    assert info.value.message == ("this category tree already belongs to a pool (the pool "
                                  "caches its snapshots on the categories)")


class AfterTen:
    """A hook of the user's own kind: due from t = 10 on, recording what it was asked."""

    def __init__(self) -> None:
        self.asked: list[dict[str, Any]] = []

    def due(self, *, last_time: float, t: float, changed: Any, events: Any,
            reads: Any) -> bool:
        self.asked.append(dict(last_time=last_time, t=t, changed=changed, events=events,
                               reads=reads))
        return t >= 10.0


def test_a_custom_hook_is_asked_with_everything_it_may_need() -> None:
    hook = AfterTen()
    pool = ExpectationPool()
    pool.add(Recorder("p:late", hooks=(hook,), reads=("pose:cup",)))
    pool.validate(None, 0.0)                       # new: validated (the hook is asked too)
    pool.validate(None, 10.0, changed={"pose:cup"}, events=("door",))
    pool.validate(None, 12.0)
    first, second, third = hook.asked
    assert math.isnan(first["last_time"])          # never validated yet
    assert second == dict(last_time=0.0, t=10.0, changed=frozenset({"pose:cup"}),
                          events=frozenset({"door"}), reads=frozenset({"pose:cup"}))
    assert third["last_time"] == 10.0 and third["changed"] is None
    assert third["events"] == frozenset()


def test_an_event_and_other_hooks_are_due_together() -> None:
    pool = ExpectationPool()
    pool.add(Recorder("p:door", hooks=(OnEvent("door"),)))
    pool.add(Recorder("p:a", hooks=(Always(),)))
    pool.validate({}, 0.0)
    assert pool.due(1.0, changed=set(), events=("door",)) == {"p:door", "p:a"}
    assert pool.due(2.0, changed=set(), events=("door",)) == {"p:door", "p:a"}  # not aliased


def test_removing_expectations_leaves_no_index_behind() -> None:
    # a monitor adds and removes groups for hours: every index forgets a removed one
    from kb_expect import OnTrigger

    trigger, alone = Counter(), Counter()
    pool = ExpectationPool()
    members = [Recorder("p:always", hooks=(Always(),), reads=("z",)),  # z: no OnChange reads it
               Recorder("p:change", hooks=(OnChange(),), reads=("x", "y")),
               Recorder("p:event", hooks=(OnEvent("door", "bell"),)),
               Recorder("p:period", hooks=(Periodic(2.0),)),
               Recorder("p:custom", hooks=(AfterTen(),)),
               Recorder("p:twice", hooks=(OnTrigger(alone, "k"), OnTrigger(alone, "k"))),
               Recorder("p:other", hooks=(OnTrigger(trigger, "j"),))]
    for e in members:
        pool.add(e)
    pool.validate({}, 0.0)
    pool.add(Recorder("p:never"))                  # removed before it was ever validated
    pool.remove("p:never")
    pool.remove("p:twice")
    trigger.bump("j")                              # the other one on the trigger stays
    assert pool.due(1.0, changed=set()) == {"p:always", "p:other"}
    for e in members:
        if e.id != "p:twice":
            pool.remove(e.id)
    assert not pool._entries and not pool._leaves and not pool._validations
    assert not pool._pending and not pool._always and not pool._on_change
    assert not pool._custom and not pool._next_due and not pool._queued
    assert not any(pool._by_read.values()) and not any(pool._by_event.values())
    assert pool._triggered == {} and pool._tokens == {}
    assert pool.due(20.0, changed=None, events=("door", "bell")) == set()
    assert pool.validate({}, 20.0, events=("door",)).normality is None


class Hinted(Expectation):
    """Met; its staleness hint is the next of ``hints`` (a number, ``None``, or an exception
    to raise), and it records the scenes its hint was asked with."""

    type = "hinted"

    def __init__(self, id: str, hints: list[Any], **kwargs: Any) -> None:
        super().__init__(id, "hinted", **kwargs)
        self.hints = hints
        self.times: list[float] = []
        self.scenes: list[Any] = []

    def measure(self, scene: Any, t: float) -> Measurement:
        self.times.append(t)
        return Measurement(1.0, "met")

    def revalidate_at(self, scene: Any, t: float) -> float | None:
        self.scenes.append(scene)
        hint = self.hints.pop(0) if self.hints else None
        if isinstance(hint, Exception):
            raise hint
        return hint  # type: ignore[no-any-return]


def test_a_staleness_hint_reminds_at_its_time_exactly() -> None:
    e = Hinted("p:h", [5.0, 5.0, 5.0], hooks=(OnEvent("look"),))
    pool = ExpectationPool()
    pool.add(e)
    scene = {"k": 1}
    pool.validate(scene, 0.0)                       # new: validated, reminded at 5
    assert e.scenes == [scene]                      # the hint reads the scene
    pool.validate(scene, 1.0, events=("look",))     # the same hint again: no new heap entry
    pool.validate(scene, 2.0, events=("look",))
    assert len(pool._periodic) == 1
    pool.validate(scene, 4.9, changed=set())
    pool.validate(scene, 5.0, changed=set())
    assert e.times == [0.0, 1.0, 2.0, 5.0]


def test_a_hint_that_is_now_or_fails_is_no_reminder() -> None:
    for hints in ([0.0], [RuntimeError("no clock")], [float("inf")], [None]):
        e = Hinted("p:h", list(hints), hooks=(OnEvent("look"),))
        pool = ExpectationPool()
        pool.add(e)
        pool.validate(None, 0.0)
        assert pool._next_due == {} and pool._periodic == [], hints
        pool.validate(None, 100.0, changed=set())
        assert e.times == [0.0], hints


def test_a_hint_sooner_than_the_period_wins_and_a_later_one_does_not() -> None:
    e = Hinted("p:h", [3.0, 50.0], hooks=(Periodic(10.0),))
    pool = ExpectationPool()
    pool.add(e)
    pool.validate(None, 0.0)                        # period: 10; hint: 3
    assert pool._next_due == {"p:h": 3.0}
    pool.validate(None, 3.0, changed=set())         # period: 13; hint: 50
    assert pool._next_due == {"p:h": 13.0}


def test_a_superseded_reminder_does_not_hold_up_the_others() -> None:
    # p:h is first reminded at 10, then (seen again) at 5: its entry for 10 is stale. When
    # both have passed, the stale one is skipped and p:p, due at 12, is still found
    e = Hinted("p:h", [10.0, 5.0], hooks=(OnEvent("look"),))
    p = Recorder("p:p", hooks=(Periodic(12.0),))
    pool = ExpectationPool()
    pool.add(e)
    pool.add(p)
    pool.validate(None, 0.0)
    pool.validate(None, 1.0, events=("look",))
    assert pool.due(20.0, changed=set()) == {"p:h", "p:p"}


def test_a_withdrawn_reminder_fires_no_validation_and_holds_up_no_other() -> None:
    # reminded at 5, then (seen again at 1) no longer: nothing at 6; p:p, due at 8, is
    # still found behind the withdrawn entry
    e = Hinted("p:h", [5.0, None], hooks=(OnEvent("look"),))
    p = Recorder("p:p", hooks=(Periodic(8.0),))
    pool = ExpectationPool()
    pool.add(e)
    pool.add(p)
    pool.validate(None, 0.0)
    pool.validate(None, 1.0, events=("look",))
    assert "p:h" not in pool._next_due
    assert pool.due(9.0, changed=set()) == {"p:p"}



def test_removing_one_of_two_expectations_on_a_trigger_keeps_the_other() -> None:
    from kb_expect import OnTrigger

    trigger = Counter()
    pool = ExpectationPool()
    pool.add(Recorder("p:a", hooks=(OnTrigger(trigger, "a"),)))
    pool.add(Recorder("p:b", hooks=(OnTrigger(trigger, "b"),)))
    pool.validate({}, 0.0)
    pool.remove("p:a")
    trigger.bump("a")
    trigger.bump("b")
    assert pool.due(1.0, changed=set()) == {"p:b"}
    assert list(pool._triggered[trigger]) == ["b"]
