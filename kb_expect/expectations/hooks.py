"""When an expectation is (re)validated: hooks are values attached to an expectation.

An expectation carries a tuple of hooks; it is due at a validation of the pool when any of
them makes it due, and one never validated is always due. The built-in hooks are
*declarations*: they hold no logic of their own. The pool
(:class:`kb_expect.tree.pool.ExpectationPool`) reads them once, when the expectation enters
it, and files the expectation in an index, so a validation touches only what is due:

=============================== ===================================================
hook                            due at a validation when (how the pool finds it)
=============================== ===================================================
:class:`Always`                 always (a set of ids, all due)
:class:`OnChange`               one of the expectation's ``reads`` keys is among
                                the changed keys, or the changes are unknown
                                (an index from read key to ids)
:class:`OnEvent`                one of its names is among the validation's events
                                (an index from event name to ids)
:class:`Periodic`               ``period`` seconds have passed since it was last
                                validated (a heap of reminder times; the
                                expectation's :meth:`~kb_expect.expectations.
                                expectation.Expectation.revalidate_at` hint can
                                make a reminder sooner)
:class:`OnTrigger`              its trigger reports its key changed (each trigger
                                is asked once per validation, for all its keys)
a hook of your own              its ``due()`` says so (:class:`CustomHook`: asked
                                at every validation, for every expectation that
                                carries one)
=============================== ===================================================

So there is one place where scheduling is decided, the pool; a hook of your own is the one
kind that decides for itself, at the price of being asked every time. Prefer a built-in
hook (or a :class:`Trigger`, which answers for thousands of expectations at once) where one
fits.

Examples
--------
>>> from kb_expect import ExpectationPool, LogicalExpectation, OnChange, OnEvent, Periodic
>>> pool = ExpectationPool()
>>> _ = pool.add(LogicalExpectation("demo:cup", "the cup is there", holds=True,
...                                 reads=("pose:cup_1",), hooks=(OnChange(),)))
>>> _ = pool.add(LogicalExpectation("demo:bell", "the bell rang", holds=True,
...                                 hooks=(OnEvent("bell"),)))
>>> _ = pool.add(LogicalExpectation("demo:tick", "the clock ticks", holds=True,
...                                 hooks=(Periodic(2.0),)))
>>> sorted(pool.due(0.0))  # never validated: all due
['demo:bell', 'demo:cup', 'demo:tick']
>>> _ = pool.validate(None, 0.0)
>>> sorted(pool.due(1.0, changed={"pose:cup_1"}))
['demo:cup']
>>> sorted(pool.due(2.0, changed=(), events=("bell",)))
['demo:bell', 'demo:tick']
"""

from __future__ import annotations

from collections.abc import Collection, Hashable, Iterable
from dataclasses import dataclass
from typing import Protocol, TypeAlias, runtime_checkable

from kb_expect.errors import InputError

__all__ = ["Hook", "CustomHook", "BUILT_IN_HOOKS", "Always", "Periodic", "OnChange", "OnEvent",
           "Trigger", "OnTrigger", "check_hooks"]


@runtime_checkable
class CustomHook(Protocol):
    """A hook of your own: it decides for itself, and is asked at every validation.

    The pool calls :meth:`due` for each expectation that carries such a hook, at every
    validation, with everything it may need; the expectation is due when this (or any of
    its other hooks) says so.
    """

    def due(
        self,
        *,
        last_time: float,
        t: float,
        changed: frozenset[str] | None,
        events: frozenset[str],
        reads: frozenset[str],
    ) -> bool:
        """True when the expectation should be validated at time ``t``.

        Parameters
        ----------
        last_time:
            When the expectation was last validated (NaN: never).
        t:
            The time of this validation.
        changed:
            The keys (``pose:cup_1``, ``context:phase``) that changed since the last
            validation, or ``None`` when unknown (then everything may have changed).
        events:
            The names of the events of this validation.
        reads:
            The expectation's read keys.
        """
        ...


@dataclass(frozen=True, slots=True)
class Always:
    """Validate at every validation of the pool (the default): for expectations that read
    time, such as a temporal expectation, and are validated continually."""


@dataclass(frozen=True, slots=True)
class Periodic:
    """Validate when at least ``period`` seconds have passed since the last validation."""

    period: float

    def __post_init__(self) -> None:
        from kb_expect.base.checks import check_number

        object.__setattr__(self, "period", check_number(self.period, "period", positive=True))


@dataclass(frozen=True, slots=True)
class OnChange:
    """Validate when something the expectation reads (its ``reads`` keys) has changed, or
    when the validation does not know what changed."""


@dataclass(frozen=True, slots=True)
class OnEvent:
    """Validate when one of the named events occurs (``"person_arrived"``)."""

    names: frozenset[str]

    def __init__(self, *names: str) -> None:
        object.__setattr__(self, "names", frozenset(names))


class Trigger(Protocol):
    """A source of changes shared by many expectations, asked once per validation.

    A knowledge source that tracks for itself what changed (a contact model knows whose
    contacts changed when anything moves) gives each of its expectations an
    :class:`OnTrigger` hook with the same trigger and the expectation's *key* (its body's
    id). At each validation the pool asks every trigger once for the keys that changed
    since it last asked, and validates the expectations of those keys: one question for
    thousands of expectations instead of one each. A trigger is a dictionary key in the
    pool, so it must be hashable (identity is fine).
    """

    def mark(self) -> Hashable:
        """A token standing for what the trigger has seen so far."""
        ...

    def changed_since(self, token: Hashable) -> Collection[Hashable] | None:
        """The keys that changed after ``token`` was made, or ``None`` if it cannot tell
        (then every key is due). Called before :meth:`mark` at each validation."""
        ...


@dataclass(frozen=True, slots=True)
class OnTrigger:
    """Validate when ``trigger`` reports ``key`` changed (see :class:`Trigger`); also at
    a validation that does not know what changed, and the first time the pool asks the
    trigger."""

    trigger: Trigger
    key: Hashable


BUILT_IN_HOOKS = (Always, Periodic, OnChange, OnEvent, OnTrigger)
"""The hooks the pool indexes (see the module docstring)."""

Hook: TypeAlias = Always | Periodic | OnChange | OnEvent | OnTrigger | CustomHook
"""What an expectation's ``hooks`` may hold: a built-in hook or one of your own."""


def check_hooks(hooks: Iterable[object]) -> tuple[Hook, ...]:
    """The hooks as a tuple, each a built-in hook or a :class:`CustomHook`; raises
    :class:`~kb_expect.errors.InputError` (field ``hooks``) otherwise.

    >>> check_hooks([Always(), OnEvent("bell")])
    (Always(), OnEvent(names=frozenset({'bell'})))
    >>> from kb_expect.errors import InputError
    >>> try:
    ...     check_hooks([len])
    ... except InputError as exc:
    ...     print(exc.field, "|", exc.message.split(", got ")[1])
    hooks | <built-in function len>
    """
    if isinstance(hooks, (str, bytes)):
        raise InputError(f"must be a sequence of hooks, got {hooks!r}", field="hooks")
    try:
        out = tuple(hooks)
    except TypeError:
        raise InputError(f"must be a sequence of hooks, got {hooks!r}", field="hooks") from None
    for h in out:
        if not isinstance(h, BUILT_IN_HOOKS) and not isinstance(h, CustomHook):
            raise InputError("must be built-in hooks (Always, Periodic, OnChange, OnEvent, "
                             f"OnTrigger) or objects with a due() method, got {h!r}",
                             field="hooks")
    return out  # type: ignore[return-value]  # each one checked above
