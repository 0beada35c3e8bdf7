"""Other views of one validation: the same leaves grouped by source or by subject.

The pool's own tree groups expectations by meaning (objects, human, ...). These functions
regroup the leaves of a snapshot without validating anything again; the leaf nodes are
shared, not copied.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from kb_expect.tree.combiners import Combiner, Mean
from kb_expect.tree.nodes import NormalityNode, category_node

__all__ = ["by_source", "by_subject", "regroup"]


def _leaves(node: NormalityNode) -> Iterable[NormalityNode]:
    if node.is_leaf:
        yield node
    else:
        for child in node.children:
            yield from _leaves(child)


def regroup(tree: NormalityNode, keys: Callable[[NormalityNode], Iterable[str]], *,
            name: str, combiner: Combiner | None = None) -> NormalityNode:
    """A two-level tree: one category per key, holding the leaves that ``keys`` gives it.

    A leaf with several keys appears under each; one with none is left out.
    """
    groups: dict[str, list[NormalityNode]] = {}
    for leaf in _leaves(tree):
        for key in keys(leaf):
            groups.setdefault(key, []).append(leaf)
    comb = combiner if combiner is not None else Mean()
    children = [category_node(k, comb, groups[k]) for k in sorted(groups)]
    return category_node(name, comb, children)


def by_source(tree: NormalityNode, combiner: Combiner | None = None) -> NormalityNode:
    """The leaves grouped by the knowledge source that raised them."""
    return regroup(tree, lambda leaf: leaf.sources, name="by source", combiner=combiner)


def by_subject(tree: NormalityNode, combiner: Combiner | None = None) -> NormalityNode:
    """The leaves grouped by subject (entity, region or agent id)."""
    return regroup(tree, lambda leaf: leaf.expectation.subjects if leaf.expectation else (),
                   name="by subject", combiner=combiner)
