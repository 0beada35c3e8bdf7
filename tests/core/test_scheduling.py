"""One scheduling mechanism: the built-in hooks are declarations the pool indexes; only a
hook of the user's own is asked, and it alone."""

from __future__ import annotations

from collections.abc import Collection, Hashable
from typing import Any

import pytest

from kb_expect import (
    Always,
    Expectation,
    ExpectationPool,
    InputError,
    LogicalExpectation,
    Measurement,
    OnChange,
    OnEvent,
    OnTrigger,
    Periodic,
    Unknown,
)
from kb_expect.expectations.hooks import BUILT_IN_HOOKS, CustomHook, check_hooks


class Counted(Expectation):
    type = "counted"
    __slots__ = ("times",)

    def __init__(self, id: str, **kwargs: Any) -> None:
        super().__init__(id, "counted", **kwargs)
        self.times: list[float] = []

    def measure(self, scene: Any, t: float) -> Measurement | Unknown:
        self.times.append(t)
        return Measurement(1.0, "")


class Never:
    """A hook of the user's own kind that never makes its expectation due, and counts the
    questions."""

    def __init__(self) -> None:
        self.asked = 0

    def due(self, *, last_time: float, t: float, changed: Any, events: Any,
            reads: Any) -> bool:
        self.asked += 1
        return False


class Quiet:
    """A trigger that never reports a change once asked."""

    def mark(self) -> Hashable:
        return 0

    def changed_since(self, token: Hashable) -> Collection[Hashable] | None:
        return ()


def test_the_built_in_hooks_carry_no_scheduling_of_their_own() -> None:
    for hook in (Always(), Periodic(1.0), OnChange(), OnEvent("door"), OnTrigger(Quiet(), 1)):
        assert isinstance(hook, BUILT_IN_HOOKS)
        assert not isinstance(hook, CustomHook)  # no due(): the pool decides
    assert isinstance(Never(), CustomHook)


def test_beside_a_custom_hook_the_built_in_ones_are_scheduled_by_the_pool() -> None:
    never = Never()
    door = Counted("p:door", hooks=(OnEvent("door"), never))
    trig = Counted("p:trig", hooks=(OnTrigger(Quiet(), "k"), Never()))
    period = Counted("p:period", hooks=(Periodic(5.0), Never()))
    pool = ExpectationPool()
    for e in (door, trig, period):
        pool.add(e)
    pool.validate(None, 0.0, changed=set())            # new: all due
    for t in (1.0, 2.0, 3.0):
        pool.validate(None, t, changed=set())          # nothing says due
    pool.validate(None, 4.0, changed=set(), events=("door",))
    pool.validate(None, 5.0, changed=set())
    assert door.times == [0.0, 4.0]
    assert trig.times == [0.0]      # the trigger said nothing (no hook said "always")
    assert period.times == [0.0, 5.0]
    assert never.asked == 6         # the custom hook is asked at every validation


def test_check_hooks_refuses_what_is_not_a_hook() -> None:
    assert check_hooks((Always(), Never()))[0] == Always()
    with pytest.raises(InputError) as info:
        LogicalExpectation("p:x", "x", holds=True, hooks=(object(),))
    assert info.value.field == "hooks" and "due() method" in info.value.message
    with pytest.raises(InputError) as info:
        LogicalExpectation("p:x", "x", holds=True, hooks="always")  # type: ignore[arg-type]
    assert info.value.field == "hooks"
    assert LogicalExpectation("p:x", "x", holds=True, hooks=[OnChange()]).hooks == (OnChange(),)
    assert LogicalExpectation("p:x", "x", holds=True).hooks == (Always(),)


def test_a_periodic_expectation_is_due_once_its_period_has_passed() -> None:
    pool = ExpectationPool()
    pool.add(Counted("p:tick", hooks=(Periodic(2.0),)))
    pool.validate(None, 0.0)
    assert pool.due(1.0, changed=set()) == set()
    assert pool.due(2.0, changed=set()) == {"p:tick"}


def test_an_on_change_expectation_is_due_when_what_it_reads_changed_or_is_unknown() -> None:
    pool = ExpectationPool()
    pool.add(Counted("p:cup", hooks=(OnChange(),), reads=("pose:cup_1",)))
    pool.validate(None, 0.0)
    assert pool.due(1.0, changed={"pose:plate"}) == set()
    assert pool.due(2.0, changed={"pose:cup_1"}) == {"p:cup"}
    assert pool.due(3.0, changed=None) == {"p:cup"}
