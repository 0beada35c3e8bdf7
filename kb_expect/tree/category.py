"""Expectation categories: the Composite that groups expectations, to any depth.

A category holds expectations and sub-categories, and a *combiner* (a value, see
:mod:`kb_expect.tree.combiners`) that turns its children's normalities into its own. Every
operation checks before it changes anything: a failed :meth:`~ExpectationCategory.add`
leaves the tree as it was.

Within one tree, expectation ids are unique, and category names are unique among siblings.

Examples
--------
>>> from kb_expect import LogicalExpectation
>>> objects = ExpectationCategory("objects", [
...     LogicalExpectation("paper:table_not_moved", "the table has not moved", holds=True),
...     LogicalExpectation("paper:cup_on_table", "the cup is on the table", holds=False)])
>>> objects.validate(None, 0.0).normality
0.5
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Union

from kb_expect.errors import DuplicateIdError, InputError, NotFoundError
from kb_expect.expectations.expectation import Expectation, SceneView
from kb_expect.tree.combiners import Combiner, Mean
from kb_expect.tree.nodes import NormalityNode, category_node, leaf_node

__all__ = ["ExpectationCategory", "Node", "Path", "as_path"]

Node = Union[Expectation, "ExpectationCategory"]
Path = str | Sequence[str]
"""A category path below a root: ``"objects/cups"`` or ``("objects", "cups")``."""

Listener = Callable[[list[Expectation], list[Expectation]], None]


def as_path(path: Path) -> tuple[str, ...]:
    """A path as a tuple of names (``"a/b"`` → ``("a", "b")``; ``""`` → ``()``)."""
    if isinstance(path, str):
        return tuple(p for p in path.split("/") if p)
    return tuple(path)


def _key(node: Node) -> str:
    return node.id if isinstance(node, Expectation) else node.name


class ExpectationCategory:
    """A category of expectations (a Composite node).

    Parameters
    ----------
    name:
        The category's name, unique among its siblings; no ``/``.
    children:
        Initial expectations and categories.
    combiner:
        How the children's normalities combine; default :class:`~kb_expect.tree.combiners.Mean`.
    """

    def __init__(self, name: str, children: Iterable[Node] = (), *,
                 combiner: Combiner | None = None) -> None:
        if not isinstance(name, str) or not name or "/" in name:
            raise InputError(f"must be a non-empty name without '/', got {name!r}",
                             field="category.name")
        self.name = name
        self.combiner: Combiner = combiner if combiner is not None else Mean()
        self.parent: ExpectationCategory | None = None
        self._children: dict[str, Node] = {}
        self._index: dict[str, ExpectationCategory] = {}  # root only: id -> parent category
        self._listeners: list[Listener] = []              # root only
        self._snapshot: NormalityNode | None = None       # cached by the pool; None = dirty
        self._prev: NormalityNode | None = None           # the pool's last build, kept
        self._dirty_keys: set[str] = set()                 # children changed since _prev
        self._reshaped = True                              # children added/removed/moved
        self._position: dict[str, int] = {}                # child key -> index in _prev
        self._pooled = False                               # owned by an ExpectationPool
        for child in children:
            self.add(child)

    # -- reading -----------------------------------------------------------------------------
    @property
    def children(self) -> tuple[Node, ...]:
        """The children, in the order they were added."""
        return tuple(self._children.values())

    @property
    def root(self) -> ExpectationCategory:
        """The top of the tree this category belongs to."""
        node = self
        while node.parent is not None:
            node = node.parent
        return node

    @property
    def path(self) -> tuple[str, ...]:
        """Names from the root down to this category."""
        names: list[str] = []
        node: ExpectationCategory | None = self
        while node is not None:
            names.append(node.name)
            node = node.parent
        return tuple(reversed(names))

    def expectations(self) -> Iterator[Expectation]:
        """Every expectation beneath, depth first."""
        for child in self._children.values():
            if isinstance(child, Expectation):
                yield child
            else:
                yield from child.expectations()

    def __contains__(self, id: str) -> bool:
        return id in self.root._index and self._holds(id)

    def _holds(self, id: str) -> bool:
        cat: ExpectationCategory | None = self.root._index.get(id)
        while cat is not None:
            if cat is self:
                return True
            cat = cat.parent
        return False

    def parent_of(self, id: str) -> ExpectationCategory:
        """The category directly holding expectation ``id``; raises NotFoundError."""
        cat = self.root._index.get(id)
        if cat is None or not self._holds(id):
            raise NotFoundError(f"no expectation {id!r} in category {self.name!r}")
        return cat

    def find(self, key: str) -> Node:
        """The expectation with this id, or the first category with this name, beneath.

        Raises :class:`~kb_expect.errors.NotFoundError` if there is none.
        """
        if key in self.root._index and self._holds(key):
            return self.parent_of(key)._children[key]
        for child in self._children.values():
            if isinstance(child, ExpectationCategory):
                if child.name == key:
                    return child
                try:
                    return child.find(key)
                except NotFoundError:
                    pass
        raise NotFoundError(f"nothing named {key!r} in category {self.name!r}")

    def category(self, path: Path) -> ExpectationCategory:
        """The sub-category at ``path`` below this one; raises NotFoundError."""
        node = self
        for name in as_path(path):
            child = node._children.get(name)
            if not isinstance(child, ExpectationCategory):
                raise NotFoundError(f"no category {name!r} in {'/'.join(node.path)!r}")
            node = child
        return node

    # -- changing ----------------------------------------------------------------------------
    def add(self, node: Node) -> Node:
        """Add an expectation or a category (with everything beneath it) as a child.

        Raises :class:`~kb_expect.errors.DuplicateIdError` if its key is taken among the
        children or one of its expectation ids is already in the tree, and
        :class:`~kb_expect.errors.InputError` if it is not a node or already has a parent.
        Nothing changes when it raises.
        """
        self._check_addable(node)
        self._attach(node)
        return node

    def remove(self, key: str) -> Node:
        """Remove the expectation with this id, or the child category with this name, from
        beneath this category, and return it."""
        if key in self._children:
            holder = self
        elif key in self.root._index and self._holds(key):
            holder = self.parent_of(key)
        else:
            raise NotFoundError(f"nothing to remove named {key!r} in category {self.name!r}")
        return holder._detach(key)

    def replace(self, key: str, node: Node) -> Node:
        """Put ``node`` where the child (or expectation beneath) ``key`` is, keeping its place
        in the order; returns the old node. Checks everything before changing anything."""
        if key in self._children:
            holder = self
        elif key in self.root._index and self._holds(key):
            holder = self.parent_of(key)
        else:
            raise NotFoundError(f"nothing to replace named {key!r} in category {self.name!r}")
        old = holder._children[key]
        holder._check_addable(node, replacing=old)
        order = list(holder._children)
        holder._detach(key)
        holder._attach(node)
        new_key = _key(node)
        holder._children = {k if k != key else new_key: holder._children[k if k != key else new_key]
                            for k in order}
        return old

    def subscribe(self, listener: Listener) -> None:
        """Call ``listener(added, removed)`` after every change of the tree's expectations.
        Only a root category accepts listeners."""
        if self.parent is not None:
            raise InputError("only a root category takes listeners", field="category")
        self._listeners.append(listener)

    # -- validation --------------------------------------------------------------------------
    def validate(self, scene: SceneView, t: float) -> NormalityNode:
        """Validate every expectation beneath at time ``t`` and return the snapshot tree.

        This is the full, uncached validation; :class:`~kb_expect.tree.pool.ExpectationPool`
        validates incrementally and gives the same tree.
        """
        children = [leaf_node(c, c.validate(scene, t)) if isinstance(c, Expectation)
                    else c.validate(scene, t) for c in self._children.values()]
        return category_node(self.name, self.combiner, children)

    def mark_dirty(self, child_key: str | None = None) -> None:
        """Forget the cached snapshot of this category and its ancestors.

        ``child_key`` names the child whose value changed; without it the category's shape
        (or combiner) changed and it is rebuilt whole. Each ancestor learns which of its
        children lies on the way, so a rebuild revisits only those.
        """
        if child_key is None:
            self._reshaped = True
        else:
            self._dirty_keys.add(child_key)
        node: ExpectationCategory | None = self
        while node is not None:
            was_clean = node._snapshot is not None
            node._snapshot = None
            parent = node.parent
            if parent is None:
                break
            if node.name in parent._dirty_keys and not was_clean:
                break  # the ancestors above already know this path is dirty
            parent._dirty_keys.add(node.name)
            node = parent

    # -- internals ---------------------------------------------------------------------------
    def _check_addable(self, node: Node, replacing: Node | None = None) -> None:
        if not isinstance(node, (Expectation, ExpectationCategory)):
            raise InputError(f"must be an Expectation or ExpectationCategory, got {node!r}",
                             field="child")
        key = _key(node)
        if key in self._children and (replacing is None or _key(replacing) != key):
            raise DuplicateIdError(f"{key!r} is already a child of category {self.name!r}")
        if isinstance(node, ExpectationCategory):
            if node.parent is not None:
                raise InputError(f"category {node.name!r} already belongs to "
                                 f"{'/'.join(node.parent.path)!r}", field="child")
            node_cat: ExpectationCategory | None = self
            while node_cat is not None:
                if node_cat is node:
                    raise InputError(f"category {node.name!r} cannot contain itself",
                                     field="child")
                node_cat = node_cat.parent
            new_ids = list(node._index)
        else:
            new_ids = [node.id]
        index = self.root._index
        freed = set()
        if replacing is not None:
            freed = ({replacing.id} if isinstance(replacing, Expectation)
                     else {e.id for e in replacing.expectations()})
        for id in new_ids:
            if id in index and id not in freed:
                raise DuplicateIdError(f"expectation id {id!r} is already in the tree "
                                       f"(in {'/'.join(index[id].path)!r})")

    def _attach(self, node: Node) -> None:
        self._children[_key(node)] = node
        root = self.root
        if isinstance(node, ExpectationCategory):
            node.parent = self
            added = list(node.expectations())
            for e in added:
                root._index[e.id] = node._index.pop(e.id)
            node._index.clear()
            node._listeners.clear()
        else:
            added = [node]
            root._index[node.id] = self
        self.mark_dirty()
        for listener in root._listeners:
            listener(added, [])

    def _detach(self, key: str) -> Node:
        root = self.root
        node = self._children.pop(key)
        if isinstance(node, ExpectationCategory):
            removed = list(node.expectations())
            node.parent = None
            for e in removed:
                node._index[e.id] = root._index.pop(e.id)
            node.mark_dirty()
        else:
            removed = [node]
            del root._index[node.id]
        self.mark_dirty()
        for listener in root._listeners:
            listener([], removed)
        return node

    def __repr__(self) -> str:
        return f"ExpectationCategory({self.name!r}, {len(self._children)} children)"
