"""Rendering a normality tree: text, Graphviz dot, and the JSON of SPEC §4.

Renderers only read the tree. The text form is driven by a symbol table, so a caller can
switch to plain ASCII.

Examples
--------
>>> from kb_expect import ExpectationCategory, LogicalExpectation
>>> tree = ExpectationCategory("situation", [
...     LogicalExpectation("demo:dry", "the floor is dry", holds=False)]).validate(None, 0.0)
>>> print(render_text(tree, symbols=ASCII))
situation  0.00  mean  [demo]
`-- x dry  0.00  logical  demo: the floor is dry (does not hold)
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from kb_expect.tree.nodes import NormalityNode, diagnose

__all__ = ["UNICODE", "ASCII", "render_text", "render_dot", "node_to_dict", "check_report",
           "format_normality", "dumps"]

UNICODE: Mapping[str, str] = {"branch": "├── ", "last": "└── ", "pipe": "│   ", "space": "    ",
                              "met": "✓", "violated": "✗", "unknown": "?", "alarm": "‼"}
ASCII: Mapping[str, str] = {"branch": "|-- ", "last": "`-- ", "pipe": "|   ", "space": "    ",
                            "met": "+", "violated": "x", "unknown": "?", "alarm": "!"}


def format_normality(value: float | None) -> str:
    """``0.94`` style, or ``unknown``."""
    return "unknown" if value is None else f"{value:.2f}"


def _mark(node: NormalityNode, symbols: Mapping[str, str]) -> str:
    if node.alarms and node.is_leaf:
        return symbols["alarm"]
    if node.normality is None:
        return symbols["unknown"]
    return symbols["met"] if node.normality >= 1.0 else symbols["violated"]


def _line(node: NormalityNode, symbols: Mapping[str, str]) -> str:
    value = format_normality(node.normality)
    if node.is_leaf:
        e = node.expectation
        assert e is not None
        return (f"{_mark(node, symbols)} {node.name}  {value}  {e.type}  {e.source}: "
                f"{e.statement} ({node.evidence})")
    combiner = node.combiner.name if node.combiner is not None else "?"
    extra = f"  {len(node.unknown)} unknown" if node.unknown else ""
    alarm = f"  {symbols['alarm']} {len(node.alarms)} alarm(s)" if node.alarms else ""
    return f"{node.name}  {value}  {combiner}  [{', '.join(node.sources)}]{extra}{alarm}"


def render_text(tree: NormalityNode, symbols: Mapping[str, str] = UNICODE) -> str:
    """The tree as indented text, one node a line, violated leaves marked."""
    lines = [_line(tree, symbols)]

    def visit(node: NormalityNode, prefix: str) -> None:
        for i, child in enumerate(node.children):
            last = i == len(node.children) - 1
            lines.append(prefix + symbols["last" if last else "branch"] + _line(child, symbols))
            visit(child, prefix + symbols["space" if last else "pipe"])

    visit(tree, "")
    return "\n".join(lines)


def _dot_quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def render_dot(tree: NormalityNode, name: str = "normality") -> str:
    """The tree as Graphviz dot source (plain text; no dot binary needed to produce it).

    Violated leaves are red, unknown ones grey, categories boxes.
    """
    out = [f"digraph {_dot_quote(name)} {{", "  node [fontname=Helvetica];"]
    counter = iter(range(1 << 62))

    def visit(node: NormalityNode) -> str:
        me = f"n{next(counter)}"
        label = f"{node.name}\\n{format_normality(node.normality)}"
        if node.is_leaf:
            color = "grey" if node.normality is None else \
                "red" if node.normality < 1.0 else "darkgreen"
            out.append(f"  {me} [shape=ellipse, color={color}, label={_dot_quote(label)}];")
        else:
            comb = node.combiner.name if node.combiner else "?"
            out.append(f"  {me} [shape=box, label={_dot_quote(label + ' (' + comb + ')')}];")
            for child in node.children:
                out.append(f"  {me} -> {visit(child)};")
        return me

    visit(tree)
    out.append("}")
    return "\n".join(out) + "\n"


def node_to_dict(node: NormalityNode) -> dict[str, Any]:
    """A node and everything beneath as the ``tree`` object of SPEC §4 ``check`` JSON.

    Leaves carry ``status`` beside the SPEC fields (``valid``, ``unready``, ``stale``,
    ``failed``, ``invalid``), and ``critical`` when they are critical.
    """
    if node.is_leaf:
        e = node.expectation
        assert e is not None
        d: dict[str, Any] = {"name": node.name, "kind": "expectation", **e.describe(),
                             "normality": node.normality, "evidence": node.evidence,
                             "status": node.status.value}
        if e.critical is not None:
            d["critical"] = e.critical
        return d
    return {"name": node.name, "kind": "category",
            "combiner": node.combiner.name if node.combiner else None,
            "normality": node.normality, "sources": list(node.sources),
            "unknown": len(node.unknown),
            "children": [node_to_dict(c) for c in node.children]}


def check_report(world: str, time: float, tree: NormalityNode) -> dict[str, Any]:
    """The whole ``check`` JSON object of SPEC §4; ``alarms`` lists critical violations."""
    return {"world": world, "time": time, "normality": tree.normality,
            "tree": node_to_dict(tree),
            "violations": [v.to_dict() for v in diagnose(tree)],
            "alarms": [a.key for a in tree.alarms]}


_encoder = json.JSONEncoder(ensure_ascii=False, allow_nan=False, separators=(", ", ": "))


def dumps(obj: Any) -> str:
    """Compact, deterministic JSON (sorted keys are *not* used: the SPEC order is kept),
    from one encoder made once (``replay`` writes a line per validation)."""
    return _encoder.encode(obj)
