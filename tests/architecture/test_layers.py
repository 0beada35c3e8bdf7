"""The house stays as drawn in docs/architecture.md: no import circles, and each layer imports
only the layers below it.

The layers and what each may import are the table :data:`BELOW`; the test reads every import
of the project with :mod:`ast` (see ``imports.py``) and fails on an import that the table does
not allow, naming the module, the import and the rule, and on any circle, naming it.
"""

from __future__ import annotations

from pathlib import Path

import networkx as nx
import pytest

from .imports import ROOT, graph, modules

FRAMEWORK = ("errors", "_version", "base", "expectations", "tree", "scene", "ontology", "io",
             "plugins", "runtime", "fleet", "sim", "scenarios", "service", "client", "cli",
             "testing")

BELOW: dict[str, set[str]] = {
    "errors": set(),
    "_version": set(),
    "base": {"errors"},
    "expectations": {"errors", "base"},
    "tree": {"errors", "base", "expectations"},
    "scene": {"errors", "base"},
    "ontology": {"errors", "_version", "base"},
    "io": {"errors", "base", "scene", "ontology"},
    "plugins": {"errors", "base", "expectations", "tree", "scene"},
    "runtime": {"errors", "_version", "base", "expectations", "tree", "scene", "ontology", "io",
                "plugins"},
}
BELOW["fleet"] = BELOW["runtime"] | {"runtime"}
BELOW["sim"] = {"errors", "_version", "base", "scene", "ontology", "io"}
BELOW["scenarios"] = BELOW["runtime"] | {"runtime", "sim"}
BELOW["service"] = BELOW["runtime"] | {"runtime"}
BELOW["client"] = {"errors", "_version"}
BELOW["cli"] = BELOW["service"] | {"service", "fleet", "sim", "scenarios"}
BELOW["testing"] = BELOW["runtime"] | {"runtime"}
# its public names: the layers below the command line, but for the service, fleet and demos
BELOW["kb_expect"] = set(FRAMEWORK) - {"cli", "testing", "service", "fleet", "sim", "scenarios"}
BELOW["__main__"] = {"cli"}
SOURCE = set(FRAMEWORK) - {"cli", "testing", "service", "client", "scenarios"} | {"kb_expect"}
"""What a built-in source may import: the framework below the command line, never another
source (a source's own modules import each other freely)."""


def layer(module: str) -> str:
    """The layer of a module: its subpackage of ``kb_expect`` (``tree`` for
    ``kb_expect.tree.pool``), ``kb_expect`` for the package itself, ``sources.<name>`` for a
    built-in source."""
    parts = module.split(".")
    if len(parts) == 1:
        return "kb_expect"
    if parts[1] == "sources":
        return f"sources.{parts[2]}" if len(parts) > 2 else "sources"
    return parts[1]


def allowed(source: str, target: str) -> bool:
    """Whether a module of layer ``source`` may import one of layer ``target``."""
    if source == target:
        return True
    if source.startswith("sources"):
        return target in SOURCE
    return target in BELOW[source]


def test_every_module_has_a_layer() -> None:
    layers = {layer(m) for m in modules()}
    unknown = {x for x in layers if not x.startswith("sources") and x not in BELOW}
    assert "sources.geometry" in layers
    assert not unknown, f"modules outside every layer of docs/architecture.md: {unknown}"
    assert {"tree", "scene", "runtime", "sources.projection"} <= layers  # the walk found them


def test_each_layer_imports_only_the_layers_below_it() -> None:
    wrong = sorted(f"{a} ({layer(a)}) imports {b} ({layer(b)})"
                   for a, targets in graph().items() for b in targets
                   if not allowed(layer(a), layer(b)))
    assert not wrong, "upward or sideways imports:\n" + "\n".join(wrong)


def circles(g: dict[str, set[str]]) -> list[list[str]]:
    """One import circle through each group of modules that import each other (a strongly
    connected component of more than one module, or a module importing itself): its modules
    in order, the first repeated at the end. Sorted, so the message is deterministic."""
    graph = nx.DiGraph()
    graph.add_nodes_from(g)
    graph.add_edges_from((a, b) for a, targets in g.items() for b in targets)
    found = []
    for group in nx.strongly_connected_components(graph):
        first = min(group)
        if len(group) == 1 and not graph.has_edge(first, first):
            continue
        edges = nx.find_cycle(graph.subgraph(group), source=first)
        found.append([a for a, _ in edges] + [edges[0][0]])
    return sorted(found)


def test_there_is_no_import_circle() -> None:
    found = circles(graph())
    assert not found, "import circles:\n" + "\n".join(" -> ".join(c) for c in found)


def test_the_circle_finder_finds_circles() -> None:
    # the test above cannot pass by a finder that never finds anything
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == [["a", "b", "c", "a"]]
    assert circles({"a": {"b"}, "b": set(), "c": {"b"}}) == []
    assert circles({"x": {"x"}, "y": {"z"}, "z": {"y"}}) == [["x", "x"], ["y", "z", "y"]]


def test_the_import_reader_sees_relative_lazy_and_skips_type_checking(tmp_path: Path) -> None:
    from .imports import imports_of

    path = tmp_path / "mod.py"
    path.write_text("from typing import TYPE_CHECKING\n"
                    "from ..scene import graph\n"
                    "from .pool import X\n"
                    "if TYPE_CHECKING:\n    from kb_expect.runtime.monitor import Monitor\n"
                    "def f():\n    import kb_expect.io.world\n")
    known = {"kb_expect.scene", "kb_expect.scene.graph", "kb_expect.tree.pool",
             "kb_expect.io.world", "kb_expect.runtime.monitor"}
    assert imports_of("kb_expect.tree.mod", path, known) == {
        "kb_expect.scene.graph", "kb_expect.tree.pool", "kb_expect.io.world"}


def test_the_rules_are_the_ones_drawn_in_the_architecture_page() -> None:
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    for name, below in BELOW.items():
        if name in ("kb_expect", "__main__"):
            continue
        row = next((line for line in text.splitlines()
                    if line.startswith(f"| `{name}`")), None)
        assert row is not None, f"docs/architecture.md has no row for the layer {name!r}"
        cells = row.split("|")
        listed = {c.strip(" `") for c in cells[3].split(",") if c.strip(" `—-")}
        assert listed == below, f"docs/architecture.md says {name} may import {listed}, " \
                                f"the test holds {below}"


@pytest.mark.parametrize("module", ["kb_expect.sources.projection", "kb_expect.tree.pool"])
def test_known_modules_are_found(module: str) -> None:
    assert module in modules()
