"""The normality tree: an immutable snapshot of one validation.

Validating a category tree gives a tree of :class:`NormalityNode`. Every node knows its
normality (or ``None`` for unknown), its combiner, the sources beneath it, the keys of its
unknown children and the critical alarms beneath it; a leaf also carries its expectation's
description and validation. Snapshots share unchanged subtrees, so an incremental update
costs only the path from the changed leaf to the root. Nothing here modifies a node.

:func:`diagnose` ranks the violated leaves by how much each lowers the root.

A combiner with a ``weighed`` method (a
:class:`~kb_expect.tree.combiners.ConfidenceCombiner`) is given each known child's
:func:`confidence` as well as its normality, wherever a category is combined: in
:func:`category_node`, in :func:`patched_category` (the pool's incremental updates) and in
:func:`diagnose`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, fields
from typing import Any, NamedTuple

from kb_expect.base.records import slot_setters
from kb_expect.base.tolerances import DEFAULT_TOLERANCES
from kb_expect.expectations.expectation import Expectation
from kb_expect.expectations.status import Status, Validation
from kb_expect.tree.combiners import Combiner, Mean, exact, exact_mean

__all__ = ["NormalityNode", "Violation", "combine", "confidence", "leaf_node", "category_node",
           "patched_category", "violated_children", "diagnose"]


@dataclass(frozen=True, slots=True, eq=False)
class NormalityNode:
    """One node of a validated tree.

    Attributes
    ----------
    name:
        The node's name (a category's name, or an expectation's short name).
    kind:
        ``"category"`` or ``"expectation"``.
    key:
        What identifies it among its siblings: the expectation id, or the category name.
    normality:
        In [0, 1], or ``None`` when unknown.
    sources:
        Sorted registered names of the sources of the expectations beneath (or of the leaf).
    children:
        Child nodes (categories only), in the order they were added.
    combiner:
        The category's combiner (``None`` for a leaf).
    unknown:
        Keys of the children left out of the combination because they are unknown.
    alarms:
        Critical leaves beneath (or this leaf) whose normality is below their threshold.
    expectation, validation:
        The leaf's expectation and its validation (``None`` for a category).
    """

    name: str
    kind: str
    key: str
    normality: float | None
    sources: tuple[str, ...]
    children: tuple[NormalityNode, ...] = ()
    combiner: Combiner | None = None
    unknown: tuple[str, ...] = ()
    alarms: tuple[NormalityNode, ...] = ()
    expectation: Expectation | None = None
    validation: Validation | None = None
    violated: int = 0
    """How many violated leaves (known, below 1) lie beneath (1 or 0 for a leaf)."""
    combined: float | None = None
    """A category's combiner value before the critical cap (equals ``normality`` without
    alarms)."""
    acc: tuple[int, int] | None = None
    """For a mean: the exact integer sum and the count of the known children."""

    @property
    def is_leaf(self) -> bool:
        """True for an expectation node."""
        return self.kind == "expectation"

    @property
    def status(self) -> Status:
        """A leaf's validation status; for a category VALID when known, else INVALID."""
        if self.validation is not None:
            return self.validation.status
        return Status.VALID if self.normality is not None else Status.INVALID

    @property
    def evidence(self) -> str:
        """A leaf's evidence text; for a category a one-line summary."""
        if self.validation is not None:
            return self.validation.evidence
        return f"{len(self.children)} children, {len(self.unknown)} unknown"

    def violations(self) -> list[Violation]:
        """The violated leaves beneath, worst first (see :func:`diagnose`)."""
        return diagnose(self)

    def find(self, key: str) -> NormalityNode | None:
        """The node beneath (or this one) with this key, depth first; ``None`` if absent."""
        if self.key == key:
            return self
        for child in self.children:
            hit = child.find(key)
            if hit is not None:
                return hit
        return None

    def walk(self, path: tuple[str, ...] = ()) -> Iterator[tuple[tuple[str, ...], NormalityNode]]:
        """Every node beneath, with its path of names from this node, depth first."""
        here = path + (self.name,)
        yield here, self
        for child in self.children:
            yield from child.walk(here)


class Violation(NamedTuple):
    """A violated leaf, where it is, and how much it lowers the root."""

    node: NormalityNode
    path: tuple[str, ...]
    lowering: float
    """Root normality if this leaf were fully met, minus the root's actual normality."""

    def to_dict(self) -> dict[str, Any]:
        """The SPEC §4 ``violations`` entry."""
        e = self.node.expectation
        assert e is not None and self.node.validation is not None
        return {"id": e.id, "source": e.source, "subjects": list(e.subjects),
                "statement": e.statement, "normality": self.node.normality,
                "evidence": self.node.validation.evidence, "path": list(self.path)}


def combine(combiner: Combiner, items: Sequence[tuple[str, float | None]],
            alarm_values: Sequence[float] = ()) -> float | None:
    """A category's normality: its combiner over the known items, capped by the alarms.

    Unknown items (``None``) are left out; with no known item the result is unknown, unless
    an alarm gives it a value. The items carry no confidences, so a
    :class:`~kb_expect.tree.combiners.ConfidenceCombiner` is called as a plain combiner
    (every item certain).
    """
    known = [(k, v) for k, v in items if v is not None]
    value = combiner(known) if known else None
    if alarm_values:
        floor = min(alarm_values)
        value = floor if value is None else min(value, floor)
    return value


def _node(name: str, kind: str, key: str, normality: float | None,
          sources: tuple[str, ...], children: tuple[NormalityNode, ...] | None,
          combiner: Combiner | None, unknown: tuple[str, ...],
          alarms: tuple[NormalityNode, ...], expectation: Expectation | None,
          validation: Validation | None, violated: int, combined: float | None,
          acc: tuple[int, int] | None, cls: type[NormalityNode] | None = None
          ) -> NormalityNode:
    """``NormalityNode(name, kind, ..., acc)``, every field given in order, made without the
    frozen dataclass's ``__init__`` (which calls ``object.__setattr__`` once per field): the
    same node, in half the time. The hot path makes a leaf node at every changed result.

    ``cls`` makes a :class:`_PatchedNode` instead; ``children=None`` leaves its ``children``
    to be made on first access.
    """
    node = _new(cls or NormalityNode)
    _set_name(node, name)
    _set_kind(node, kind)
    _set_key(node, key)
    _set_normality(node, normality)
    _set_sources(node, sources)
    if children is not None:
        _set_children(node, children)
    _set_combiner(node, combiner)
    _set_unknown(node, unknown)
    _set_alarms(node, alarms)
    _set_expectation(node, expectation)
    _set_validation(node, validation)
    _set_violated(node, violated)
    _set_combined(node, combined)
    _set_acc(node, acc)
    return node


_new = object.__new__
(_set_name, _set_kind, _set_key, _set_normality, _set_sources, _set_children, _set_combiner,
 _set_unknown, _set_alarms, _set_expectation, _set_validation, _set_violated, _set_combined,
 _set_acc) = slot_setters(NormalityNode)


def leaf_node(expectation: Expectation, validation: Validation) -> NormalityNode:
    """The snapshot node of a validated expectation."""
    v = validation.normality
    node = _node(expectation.name, "expectation", expectation.id, v, (expectation.source,),
                 (), None, (), (), expectation, validation,
                 1 if v is not None and v < 1.0 else 0, v, None)
    if expectation.is_critical_alarm(v):
        _set_alarms(node, (node,))
    return node


def confidence(node: NormalityNode) -> float:
    """How certain the prediction behind a child is, as a confidence combiner weighs it.

    A leaf's is its expectation's
    :attr:`~kb_expect.expectations.expectation.Expectation.confidence` (1 unless its type
    says otherwise: a probabilistic expectation's is 1 − its distribution's normalised
    entropy). A category's is 1: it predicts nothing of its own, and its normality already
    weighs its children (see :class:`~kb_expect.tree.combiners.ConfidenceWeightedMean`).
    """
    e = node.expectation
    return 1.0 if e is None else e.confidence


def _combined(combiner: Combiner, children: Iterable[NormalityNode]) -> float | None:
    """The combiner over the known ``children`` (``None`` if none is known), given their
    confidences too if it weighs by them."""
    weigh = getattr(combiner, "weighed", None)
    if weigh is None:
        known = [(c.key, c.normality) for c in children if c.normality is not None]
        return combiner(known) if known else None  # type: ignore[arg-type]
    weighed = [(c.key, c.normality, confidence(c)) for c in children if c.normality is not None]
    return weigh(weighed) if weighed else None  # type: ignore[no-any-return]


def _cap(value: float | None, alarms: Sequence[NormalityNode]) -> float | None:
    if not alarms:
        return value
    floor = min(a.normality for a in alarms if a.normality is not None)  # alarms are known
    return floor if value is None else min(value, floor)


def category_node(name: str, combiner: Combiner,
                  children: Sequence[NormalityNode]) -> NormalityNode:
    """The snapshot node of a category from its children's nodes."""
    sources = sorted(set().union(*[c.sources for c in children])) if children else []
    alarms = tuple(a for c in children if c.alarms for a in c.alarms)
    acc = None
    if type(combiner) is Mean:
        known = [c.normality for c in children if c.normality is not None]
        acc = (sum(exact(v) for v in known), len(known))  # type: ignore[arg-type]
        combined = exact_mean(*acc) if known else None
    else:
        combined = _combined(combiner, children)
    return NormalityNode(name, "category", name, _cap(combined, alarms), tuple(sources),
                         tuple(children), combiner,
                         tuple(c.key for c in children if c.normality is None), alarms,
                         violated=sum(c.violated for c in children), combined=combined,
                         acc=acc)


class _Base:
    """A children tuple shared by a chain of :class:`_PatchedNode` versions of a category,
    with the positions of its violated and of its unknown children (each found once, when
    first asked; the tuple and its nodes are immutable, so they never go out of date)."""

    __slots__ = ("children", "_violated_at", "_unknown_at")

    def __init__(self, children: tuple[NormalityNode, ...]) -> None:
        self.children = children
        self._violated_at: tuple[int, ...] | None = None
        self._unknown_at: tuple[int, ...] | None = None

    def violated_at(self) -> tuple[int, ...]:
        """The indices of the children with a violated leaf beneath."""
        if self._violated_at is None:
            self._violated_at = tuple(i for i, c in enumerate(self.children) if c.violated)
        return self._violated_at

    def unknown_at(self) -> tuple[int, ...]:
        """The indices of the children whose normality is unknown."""
        if self._unknown_at is None:
            self._unknown_at = tuple(i for i, c in enumerate(self.children)
                                     if c.normality is None)
        return self._unknown_at


class _PatchedNode(NormalityNode):
    """A category node whose ``children`` are ``_base.children`` with those at the indices
    in ``_over`` replaced, and whose ``children`` tuple is made only when first read.

    A big category (the geometry rules have a child per entity) changes a few children at a
    validation; copying its whole tuple every time (and scanning it again for its violated
    children) is what would cost, so :func:`patched_category` records the changes instead
    and folds them into a new base once they are many. Everything else about the node is
    an ordinary :class:`NormalityNode`, and ``children`` reads the same tuple either way.
    """

    __slots__ = ("_base", "_over")

    _base: _Base
    _over: dict[int, NormalityNode]

    def __getattr__(self, name: str) -> Any:
        # called only while the ``children`` slot is still empty (or for a missing name)
        if name != "children":
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        children = _apply(self._base.children, self._over)
        _set_children(self, children)
        return children

    def __reduce__(self) -> tuple[Any, ...]:
        # copied or pickled as the plain node it stands for
        return NormalityNode, tuple(getattr(self, f.name) for f in fields(NormalityNode))


_PATCH_MIN = 64
"""Categories with fewer children are copied whole at every change (cheap enough)."""


def _apply(children: tuple[NormalityNode, ...], changes: dict[int, NormalityNode]
           ) -> tuple[NormalityNode, ...]:
    """``children`` with the nodes at the indices in ``changes`` replaced."""
    kids = list(children)
    for i, node in changes.items():
        kids[i] = node
    return tuple(kids)


def _child_at(node: NormalityNode, i: int) -> NormalityNode:
    """``node.children[i]``, without making a patched node's tuple."""
    if type(node) is _PatchedNode:
        hit = node._over.get(i)
        return hit if hit is not None else node._base.children[i]
    return node.children[i]


def violated_children(node: NormalityNode) -> list[NormalityNode]:
    """The children of ``node`` with a violated leaf beneath, in order (for a patched big
    category, without visiting the others)."""
    if type(node) is not _PatchedNode:
        return [c for c in node.children if c.violated]
    base, over = node._base, node._over
    at = {i for i in base.violated_at() if i not in over}
    at.update([i for i, c in over.items() if c.violated])
    return [over[i] if i in over else base.children[i] for i in sorted(at)]


def patched_category(prev: NormalityNode, changes: dict[int, NormalityNode]
                     ) -> NormalityNode:
    """``prev`` with its children at the indices in ``changes`` replaced by the nodes there:
    only what those children affect is recomputed, and the result equals
    :func:`category_node` on the new children.

    For a mean this takes time in proportion to the number of changes: the exact sum and
    count are updated, and a big category's children are patched rather than copied (see
    :class:`_PatchedNode`).
    """
    acc = prev.acc  # a mean's exact sum and count of the known children
    total, count = acc if acc is not None else (0, 0)
    violated, flips = prev.violated, False
    for i, n in changes.items():  # what each change does to the counts (and the sum)
        o = _child_at(prev, i)
        if o.sources != n.sources or o.alarms or n.alarms:
            return category_node(prev.name, prev.combiner,  # type: ignore[arg-type]
                                 _apply(prev.children, changes))
        violated += n.violated - o.violated
        if (o.normality is None) != (n.normality is None):
            flips = True
        if acc is not None:
            if o.normality is not None:
                total -= exact(o.normality)
                count -= 1
            if n.normality is not None:
                total += exact(n.normality)
                count += 1
    if acc is None:  # another combiner: recombine every known child
        if flips:
            return category_node(prev.name, prev.combiner,  # type: ignore[arg-type]
                                 _apply(prev.children, changes))
        children = _apply(prev.children, changes)
        combined = _combined(prev.combiner, children)  # type: ignore[arg-type]
        return _node(prev.name, "category", prev.key, _cap(combined, prev.alarms),
                     prev.sources, children, prev.combiner, prev.unknown, prev.alarms, None,
                     None, violated, combined, None)
    combined = exact_mean(total, count) if count else None
    normality = _cap(combined, prev.alarms)
    if type(prev) is _PatchedNode:
        base: _Base | None = prev._base
        over = {**prev._over, **changes}
        size = len(prev._base.children)
    else:
        base, over, size = None, changes, len(prev.children)
    if base is None or size < _PATCH_MIN or len(over) > size // 8:
        # a small category, or many changes: a plain tuple (a new base for a big one)
        children = _apply(base.children if base is not None else prev.children, over)
        unknown = prev.unknown if not flips else \
            tuple(c.key for c in children if c.normality is None)
        cls = None
        if size >= _PATCH_MIN:
            base, over, cls = _Base(children), {}, _PatchedNode
    else:  # the children tuple is made on first read
        children = None  # type: ignore[assignment]
        if flips:  # the unknown keys, in order, from those of the base and the patches
            at = {i for i in base.unknown_at() if i not in over}
            at.update([i for i, c in over.items() if c.normality is None])
            unknown = tuple((over[i] if i in over else base.children[i]).key
                            for i in sorted(at))
        else:
            unknown = prev.unknown
        cls = _PatchedNode
    node = _node(prev.name, "category", prev.key, normality, prev.sources, children,
                 prev.combiner, unknown, prev.alarms, None, None, violated, combined,
                 (total, count), cls)
    if cls is _PatchedNode:
        object.__setattr__(node, "_base", base)
        object.__setattr__(node, "_over", over)
    return node


def _lifted_root(chain: Sequence[NormalityNode], leaf: NormalityNode) -> float | None:
    """The root's normality if ``leaf`` (the last node of ``chain``) were fully met.

    A mean is updated from its exact sum in constant time; other combiners recombine (a
    lifted leaf keeps its confidence: its prediction is the same, only its outcome is not).
    """
    value: float | None = 1.0
    child = leaf
    for parent in reversed(chain[:-1]):
        assert parent.combiner is not None
        alarms = [a for a in parent.alarms if a is not leaf]
        if parent.acc is not None and child.normality is not None and value is not None:
            total, count = parent.acc
            combined: float | None = exact_mean(total - exact(child.normality) + exact(value),
                                                count)
        else:
            weigh = getattr(parent.combiner, "weighed", None)
            if weigh is None:
                items = [(c.key, value if c is child else c.normality) for c in parent.children
                         if (value if c is child else c.normality) is not None]
                combined = parent.combiner(items) if items else None  # type: ignore[arg-type]
            else:
                weighed = [(c.key, value if c is child else c.normality, confidence(c))
                           for c in parent.children
                           if (value if c is child else c.normality) is not None]
                combined = weigh(weighed) if weighed else None
        value = _cap(combined, alarms)
        child = parent
    return value


def diagnose(root: NormalityNode) -> list[Violation]:
    """The violated leaves under ``root``, ranked by how much each lowers it.

    For each violated leaf the root is recomputed as if that leaf were fully met (only the
    path from the leaf up is recombined); the difference is its ``lowering``. Ties are
    broken by lower normality, then by id, so the order is deterministic.
    """
    out: list[Violation] = []
    base = root.normality

    def add(leaf: NormalityNode, path: tuple[str, ...], lifted: float | None) -> None:
        lowering = 0.0 if lifted is None or base is None else max(0.0, lifted - base)
        out.append(Violation(leaf, path, lowering))

    def visit(node: NormalityNode, chain: list[NormalityNode], path: tuple[str, ...]) -> None:
        # ``node`` is a category; its violated leaves are handled here, without recursing
        chain.append(node)
        here = path + (node.name,)
        # The lifted root depends on a leaf only through its normality, and through the
        # alarms above it when the leaf is itself an alarm; so this category's violated
        # leaves with the same normality that are not alarms share it.
        lifted_of: dict[float, float | None] = {}
        for child in violated_children(node):
            if child.kind != "expectation":
                visit(child, chain, here)
                continue
            v = child.normality
            if v is None or not v < 1.0:
                continue
            if child.alarms or v not in lifted_of:
                chain.append(child)
                lifted = _lifted_root(chain, child)
                chain.pop()
                if not child.alarms:
                    lifted_of[v] = lifted
            else:
                lifted = lifted_of[v]
            add(child, here + (child.name,), lifted)
        chain.pop()

    if root.is_leaf:
        if root.normality is not None and root.normality < 1.0:
            add(root, (root.name,), _lifted_root([root], root))
    else:
        visit(root, [], ())
    digits = DEFAULT_TOLERANCES.lowering_digits  # lowerings equal to rounding tie
    out.sort(key=lambda v: (-round(v.lowering, digits), v.node.normality, v.node.key))
    return out


def is_close_tree(a: NormalityNode, b: NormalityNode,
                  tol: float = DEFAULT_TOLERANCES.tree_close) -> bool:
    """True when two snapshots have the same shape, keys, statuses and normalities (each
    within ``tol``, absolute)."""
    if (a.key, a.kind, a.status, len(a.children)) != (b.key, b.kind, b.status, len(b.children)):
        return False
    if (a.normality is None) != (b.normality is None):
        return False
    if a.normality is not None and not math.isclose(a.normality, b.normality or 0.0,  # type: ignore[arg-type]
                                                    abs_tol=tol):
        return False
    return all(is_close_tree(x, y, tol) for x, y in zip(a.children, b.children))
