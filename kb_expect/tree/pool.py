"""The expectation pool: the dynamic set of expectations, validated incrementally.

Expectations are keyed by their stable id and placed in a category tree. They are added,
adapted (replaced by a new version with the same id) and removed as the situation changes;
*groups* come and go together, optionally bound to the context (a person enters: the human
group is added; they leave: it is removed).

Each expectation's hooks (:mod:`kb_expect.expectations.hooks`) say when it is validated: at every
validation, periodically, when something it reads changes, on an event, or when a trigger
says so. The built-in hooks are declarations and this pool is where they take effect: it
files each expectation, when it enters, in indexes from read keys and event names, a heap
of reminder times and a table per trigger (:meth:`ExpectationPool.due`), so a validation
touches only the expectations that are due; only a hook of the user's own
(:class:`~kb_expect.expectations.hooks.CustomHook`) is asked, at every validation. It
recomputes only the categories above a leaf whose value changed; everything else is shared
with the previous snapshot.

Examples
--------
>>> from kb_expect import LogicalExpectation
>>> pool = ExpectationPool()
>>> _ = pool.add(LogicalExpectation("demo:door_closed", "the door is closed", holds=True),
...              category="house")
>>> pool.validate(None, t=0.0).normality
1.0
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Hashable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

from kb_expect.errors import DuplicateIdError, InputError, NotFoundError, TreeError
from kb_expect.expectations.expectation import Expectation, SceneView
from kb_expect.expectations.hooks import (
    BUILT_IN_HOOKS,
    Always,
    CustomHook,
    OnChange,
    OnEvent,
    OnTrigger,
    Periodic,
    Trigger,
)
from kb_expect.expectations.status import Validation
from kb_expect.tree.category import ExpectationCategory, Path, as_path
from kb_expect.tree.combiners import Combiner
from kb_expect.tree.nodes import NormalityNode, category_node, leaf_node, patched_category

__all__ = ["ExpectationPool", "Group"]

ContextCondition = Callable[[Mapping[str, Any]], bool]


@dataclass
class Group:
    """Expectations that are added and removed together.

    ``when``, if given, binds the group to the context: it is in the pool exactly while
    ``when(context)`` is true (see :meth:`ExpectationPool.update_context`).
    """

    name: str
    members: list[tuple[Expectation, tuple[str, ...]]]
    when: ContextCondition | None = None
    active: bool = False
    ids: list[str] = field(default_factory=list)


class _Entry:
    """What the pool's validation loop needs of one expectation, found with one look-up: the
    expectation, the category holding it, its shortest :class:`Periodic` period (or
    ``None``), whether its type gives staleness hints (overrides ``revalidate_at``), and
    its hooks of the user's own kind (asked at every validation).
    Made when the expectation enters the pool; a move in the tree removes and re-adds it."""

    __slots__ = ("expectation", "parent", "period", "reminding", "custom")

    def __init__(self, expectation: Expectation, parent: ExpectationCategory,
                 period: float | None, reminding: bool,
                 custom: tuple[CustomHook, ...]) -> None:
        self.expectation = expectation
        self.parent = parent
        self.period = period
        self.reminding = reminding
        self.custom = custom


class ExpectationPool:
    """A dynamic pool of expectations in a category tree.

    Parameters
    ----------
    root:
        The root category; default a new category called ``situation``.
    """

    def __init__(self, root: ExpectationCategory | None = None) -> None:
        self.root = root if root is not None else ExpectationCategory("situation")
        if self.root.parent is not None:
            raise InputError("the pool's root must be a root category", field="root")
        if self.root._pooled:
            raise InputError("this category tree already belongs to a pool (the pool caches "
                             "its snapshots on the categories)", field="root")
        self.root._pooled = True
        self._leaves: dict[str, NormalityNode] = {}
        self._validations: dict[str, Validation] = {}  # the latest of each expectation
        self._pending: set[str] = set()       # never validated since added or adapted
        self._always: set[str] = set()
        self._on_change: set[str] = set()
        self._by_read: dict[str, set[str]] = {}
        self._by_event: dict[str, set[str]] = {}
        self._periodic: list[tuple[float, str]] = []  # heap of (time, id), see validate
        self._next_due: dict[str, float] = {}  # when each is next due by a reminder
        self._queued: dict[str, float] = {}    # the time of each one's live heap entry
        self._custom: set[str] = set()        # expectations with hooks of their own kind
        self._triggered: dict[Trigger, dict[Hashable, set[str]]] = {}  # trigger: key: ids
        self._tokens: dict[Trigger, Hashable] = {}  # what each trigger had seen when asked
        self._entries: dict[str, _Entry] = {}  # what validate() needs of each, in one place
        self._groups: dict[str, Group] = {}
        self._context: dict[str, Any] = {}
        self.snapshot: NormalityNode | None = None
        """The tree of the latest validation."""
        for e in self.root.expectations():
            self._index(e)
        self.root.subscribe(self._on_tree_change)

    # -- reading -----------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.root._index)

    def __contains__(self, id: str) -> bool:
        return id in self.root._index

    def __iter__(self) -> Iterator[Expectation]:
        return self.root.expectations()

    def get(self, id: str) -> Expectation:
        """The expectation with this id; raises NotFoundError."""
        try:
            return self.root.parent_of(id)._children[id]  # type: ignore[return-value]
        except NotFoundError:
            raise NotFoundError(f"no expectation {id!r} in the pool") from None

    def validation(self, id: str) -> Validation:
        """The latest validation of expectation ``id`` (never-validated if not yet), with
        its evidence and time even when the snapshot's leaf kept an earlier one with the
        same result (see :meth:`validate`)."""
        latest = self._validations.get(id)
        return latest if latest is not None else Validation.never(self.get(id).source)

    def by_source(self) -> NormalityNode:
        """The latest snapshot's leaves grouped by the source that raised them."""
        from kb_expect.tree.views import by_source
        return by_source(self._latest())

    def by_subject(self) -> NormalityNode:
        """The latest snapshot's leaves grouped by subject (entity, region or agent id)."""
        from kb_expect.tree.views import by_subject
        return by_subject(self._latest())

    def _latest(self) -> NormalityNode:
        if self.snapshot is None:
            raise TreeError("the pool has not been validated yet: call validate() first")
        return self.snapshot

    @property
    def groups(self) -> dict[str, bool]:
        """Each group's name and whether it is in the pool now."""
        return {name: g.active for name, g in self._groups.items()}

    # -- changing ----------------------------------------------------------------------------
    def category(self, path: Path, combiner: Combiner | None = None) -> ExpectationCategory:
        """The category at ``path`` below the root, created (with ``combiner``, default mean)
        where missing. A ``combiner`` given for an existing category replaces its combiner."""
        node: ExpectationCategory = self.root
        names = as_path(path)
        for i, name in enumerate(names):
            child = node._children.get(name)
            if child is None:
                last = i == len(names) - 1
                child = ExpectationCategory(name, combiner=combiner if last else None)
                node.add(child)
            elif not isinstance(child, ExpectationCategory):
                raise InputError(f"{name!r} is an expectation, not a category", field="category")
            node = child
        if combiner is not None and node.combiner is not combiner:
            node.combiner = combiner
            node.mark_dirty()  # reshaped: a new combiner recomputes it whole
        return node

    def add(self, expectation: Expectation, category: Path = ()) -> Expectation:
        """Add an expectation into the category at ``category`` (created if missing).

        Raises :class:`~kb_expect.errors.DuplicateIdError` if the id is taken.
        """
        if not isinstance(expectation, Expectation):
            raise InputError(f"must be an Expectation, got {expectation!r}", field="expectation")
        if expectation.id in self:
            raise DuplicateIdError(f"expectation id {expectation.id!r} is already in the pool")
        self.category(category).add(expectation)
        return expectation

    def adapt(self, expectation: Expectation) -> Expectation:
        """Replace the expectation with the same id by this new version, in the same place;
        it is validated afresh at the next validation. Returns the old version."""
        old = self.get(expectation.id)
        self.root.parent_of(expectation.id).replace(expectation.id, expectation)
        return old

    def remove(self, id: str) -> Expectation:
        """Remove expectation ``id`` and return it; raises NotFoundError."""
        self.get(id)
        return self.root.remove(id)  # type: ignore[return-value]

    def add_group(self, name: str, members: Iterable[Expectation | tuple[Expectation, Path]],
                  *, category: Path = (), when: ContextCondition | None = None) -> Group:
        """Register a group of expectations that come and go together.

        ``members`` are expectations (placed in ``category``) or ``(expectation, path)``
        pairs. Without ``when`` the group is added now; with it, the group is in the pool
        while ``when(context)`` is true. Checks every id before adding any.
        """
        if name in self._groups:
            raise DuplicateIdError(f"group {name!r} already exists")
        base = as_path(category)
        placed = [(m[0], as_path(m[1])) if isinstance(m, tuple) else (m, base) for m in members]
        ids = [e.id for e, _ in placed]
        if len(set(ids)) != len(ids):
            raise DuplicateIdError(f"group {name!r} has an id twice")
        group = Group(name, placed, when)
        if when is None or when(self._context):
            self._activate(group)
        self._groups[name] = group
        return group

    def remove_group(self, name: str) -> None:
        """Remove a group's expectations from the pool and forget the group."""
        group = self._groups.pop(name, None)
        if group is None:
            raise NotFoundError(f"no group {name!r}")
        self._deactivate(group)

    def update_context(self, context: Mapping[str, Any]) -> None:
        """Set the context; context-bound groups are added or removed to match it.

        Groups leaving are removed before groups arriving are added. A group whose ids
        clash with the pool is not added; the other groups are still updated, and a
        :class:`~kb_expect.errors.DuplicateIdError` naming every clash is raised at the end.
        """
        self._context = dict(context)
        wanted = {name: bool(g.when(self._context)) for name, g in self._groups.items()
                  if g.when is not None}
        for name, want in wanted.items():
            if not want and self._groups[name].active:
                self._deactivate(self._groups[name])
        clashes = []
        for name, want in wanted.items():
            if want and not self._groups[name].active:
                try:
                    self._activate(self._groups[name])
                except DuplicateIdError as exc:
                    clashes.append(str(exc))
        if clashes:
            raise DuplicateIdError("; ".join(clashes))

    # -- validation --------------------------------------------------------------------------
    def due(self, t: float, changed: Iterable[str] | None = None,
            events: Iterable[str] = ()) -> set[str]:
        """The ids of the expectations due for validation at ``t``: the scheduling of
        every hook (see :mod:`kb_expect.expectations.hooks` for what each means).

        Never validated (added or adapted since): due. :class:`Always`: due.
        :class:`OnChange`: due when one of its read keys is in ``changed``, or
        ``changed`` is ``None`` (unknown). :class:`OnEvent`: due when one of its names is
        in ``events``. :class:`Periodic`: due once its reminder time has come (the last
        validation plus the period, or sooner by the expectation's
        :meth:`~kb_expect.expectations.expectation.Expectation.revalidate_at`).
        :class:`OnTrigger`: due when its trigger reports its key changed (every key of a
        trigger asked for the first time, or when ``changed`` is ``None``). A hook of the
        user's own: due when its ``due()`` says so.

        Asking moves the reminders and the triggers on (what is due now is not due again),
        so it is asked once per validation, as :meth:`validate` does.
        """
        changed = None if changed is None else frozenset(changed)
        due = set(self._pending) | self._always
        if changed is None:
            due |= self._on_change
        else:
            by_read = self._by_read
            for key in changed:
                ids = by_read.get(key)
                if ids:
                    due |= ids
        for name in events:
            due |= self._by_event.get(name, set())
        heap = self._periodic
        while heap and heap[0][0] <= t:
            when, id = heapq.heappop(heap)
            if self._queued.get(id) != when:
                continue  # superseded by an earlier entry for the same id
            del self._queued[id]
            at = self._next_due.get(id)
            if at is None:
                continue  # the reminder was withdrawn
            if at <= t:
                del self._next_due[id]
                due.add(id)
            else:  # put off since this entry was queued: move it on, no validation
                self._queued[id] = at
                heapq.heappush(heap, (at, id))
        for trigger, by_key in self._triggered.items():
            token = self._tokens.get(trigger)
            keys = None if token is None or changed is None else trigger.changed_since(token)
            self._tokens[trigger] = trigger.mark()
            if keys is None:
                for ids in by_key.values():
                    due |= ids
            else:
                for k in keys:
                    ids = by_key.get(k)
                    if ids:
                        due |= ids
        if self._custom:
            events_set = frozenset(events)
            entries = self._entries
            for id in self._custom:
                entry = entries[id]
                done = self._validations.get(id)
                last = math.nan if done is None else done.time
                reads = entry.expectation.reads
                if any(h.due(last_time=last, t=t, changed=changed, events=events_set,
                             reads=reads) for h in entry.custom):
                    due.add(id)
        return due

    def validate(self, scene: SceneView, t: float, *, changed: Iterable[str] | None = None,
                 events: Iterable[str] = ()) -> NormalityNode:
        """Validate the expectations that are due and return the new snapshot tree.

        ``changed`` lists the read keys that changed since the last validation (``None``:
        unknown, so every :class:`~kb_expect.expectations.hooks.OnChange` expectation is due);
        ``events``
        names the events that occurred. Only categories above a leaf whose result changed are
        recomputed.

        A snapshot's leaf changes when its *result* changes: its normality or its status. A
        revalidation that gives the same result with other evidence (a cup measured 3 mm
        from where it was put, then 2 mm) keeps the leaf, and with it the validation that
        gave that result: so a tree that nothing changed in is the same tree, shared, and
        its diagnosis and history rows need no work. :meth:`validation` has the latest
        evidence of each expectation.
        """
        if not math.isfinite(t):
            raise InputError(f"must be a finite time, got {t!r}", field="t")
        if isinstance(changed, str) or isinstance(events, str):
            raise InputError("must be a collection of keys or names, not one string",
                             field="changed" if isinstance(changed, str) else "events")
        changed_set = None if changed is None else frozenset(changed)
        entries, leaves, pending, latest = self._entries, self._leaves, self._pending, \
            self._validations
        next_due, queued, heap = self._next_due, self._queued, self._periodic
        isfinite = math.isfinite
        for id in sorted(self.due(t, changed_set, tuple(events))):
            entry = entries.get(id)
            if entry is None:
                continue
            e = entry.expectation
            v = e.validate(scene, t)
            latest[id] = v  # its time is the expectation's last validation's
            if pending:
                pending.discard(id)
            # the next reminder: the sooner of the period's end and the expectation's hint
            period = entry.period
            soonest = None if period is None else t + period
            if entry.reminding:
                try:
                    when = e.revalidate_at(scene, t)
                except Exception:  # a failing hint only loses the reminder
                    when = None
                if when is not None and isfinite(when) and when > t and (
                        soonest is None or when < soonest):
                    soonest = when
            # Remind: make ``id`` due again at ``soonest``, exactly. The heap keeps at most
            # one live entry per id, never later than its due time. A reminder put off (a
            # fact seen again goes stale later) only updates ``next_due``; its earlier entry,
            # when it pops in due(), is moved on to the new time instead of validating. So a
            # fact seen every frame pushes nothing every frame, and nothing is early.
            if soonest is not None:
                next_due[id] = soonest
                q = queued.get(id)
                if q is None or soonest < q:
                    queued[id] = soonest
                    heapq.heappush(heap, (soonest, id))
            else:
                next_due.pop(id, None)
            old = leaves.get(id)
            if old is None or old.normality != v[0] or old.validation is None or \
                    old.validation.status is not v[1]:  # v: (normality, status, ...)
                leaves[id] = leaf_node(e, v)
                entry.parent.mark_dirty(id)
        self.snapshot = self._build(self.root)
        return self.snapshot

    # -- internals ---------------------------------------------------------------------------
    def _child_node(self, child: Expectation | ExpectationCategory) -> NormalityNode:
        if isinstance(child, Expectation):
            node = self._leaves.get(child.id)
            if node is None:
                node = leaf_node(child, Validation.never(child.source))
                self._leaves[child.id] = node
            return node
        return self._build(child)

    def _build(self, cat: ExpectationCategory) -> NormalityNode:
        if cat._snapshot is not None:
            return cat._snapshot
        prev = cat._prev
        if prev is None or cat._reshaped or prev.combiner is not cat.combiner:
            children = [self._child_node(c) for c in cat._children.values()]
            node = category_node(cat.name, cat.combiner, children)
            cat._position = {k: i for i, k in enumerate(cat._children)}
        else:  # only some children changed value: revisit those alone
            changes = {}
            for key in cat._dirty_keys:
                i = cat._position.get(key)
                if i is None:
                    continue
                changes[i] = self._child_node(cat._children[key])
            node = patched_category(prev, changes)
        cat._dirty_keys.clear()
        cat._reshaped = False
        cat._snapshot = cat._prev = node
        return node

    def _activate(self, group: Group) -> None:
        for e, _ in group.members:
            if e.id in self:
                raise DuplicateIdError(f"group {group.name!r}: expectation id {e.id!r} is "
                                       "already in the pool")
        for e, path in group.members:
            self.category(path).add(e)
        group.ids = [e.id for e, _ in group.members]
        group.active = True

    def _deactivate(self, group: Group) -> None:
        for id in group.ids:
            if id in self:
                self.root.remove(id)
        group.ids = []
        group.active = False

    def _index(self, e: Expectation) -> None:
        """File ``e`` where :meth:`due` finds it, by the kind of each of its hooks."""
        self._pending.add(e.id)
        periods = [h.period for h in e.hooks if isinstance(h, Periodic)]
        custom = tuple(h for h in e.hooks if not isinstance(h, BUILT_IN_HOOKS))
        self._entries[e.id] = _Entry(e, self.root._index[e.id],
                                     min(periods) if periods else None,
                                     type(e).revalidate_at is not Expectation.revalidate_at,
                                     custom)
        for hook in e.hooks:
            if isinstance(hook, Always):
                self._always.add(e.id)
            elif isinstance(hook, OnChange):
                self._on_change.add(e.id)
                for key in e.reads:
                    self._by_read.setdefault(key, set()).add(e.id)
            elif isinstance(hook, OnEvent):
                for name in hook.names:
                    self._by_event.setdefault(name, set()).add(e.id)
            elif isinstance(hook, Periodic):
                pass  # scheduled after its first validation, in validate()
            elif isinstance(hook, OnTrigger):
                self._triggered.setdefault(hook.trigger, {}).setdefault(hook.key, set()) \
                    .add(e.id)
        if custom:
            self._custom.add(e.id)  # hooks of the user's own: asked at every validation

    def _unindex(self, e: Expectation) -> None:
        self._pending.discard(e.id)
        self._always.discard(e.id)
        self._on_change.discard(e.id)
        self._custom.discard(e.id)
        self._next_due.pop(e.id, None)
        self._queued.pop(e.id, None)
        self._entries.pop(e.id, None)
        for key in e.reads:
            self._by_read.get(key, set()).discard(e.id)
        for hook in e.hooks:
            if isinstance(hook, OnEvent):
                for name in hook.names:
                    self._by_event.get(name, set()).discard(e.id)
            elif isinstance(hook, OnTrigger):
                trigger, mark = hook.trigger, hook.key
                by_key = self._triggered.get(trigger, {})
                ids = by_key.get(mark)
                if ids is not None:
                    ids.discard(e.id)
                    if not ids:
                        del by_key[mark]
                if not by_key and trigger in self._triggered:
                    del self._triggered[trigger]
                    self._tokens.pop(trigger, None)
        self._leaves.pop(e.id, None)
        self._validations.pop(e.id, None)

    def _on_tree_change(self, added: list[Expectation], removed: list[Expectation]) -> None:
        for e in removed:
            self._unindex(e)
        for e in added:
            self._index(e)
