"""Rendering a normality tree: text, Graphviz dot, and the JSON of SPEC §4.

Renderers only read the tree. The text forms are driven by a symbol table, so a caller can
switch to plain ASCII. There are two of them:

:func:`render_text`
    The whole tree, one node a line: every category with its normality, combiner and
    sources, every expectation with its mark, normality, type, statement and evidence.
:func:`render_check_text`
    What ``kb-expect check --format text`` prints, read from the SPEC §4 ``check`` JSON (so
    the command line and the HTTP service print the same text from the same dict): a header,
    a line per source, the violations worst first, the unknown expectations grouped by
    reason, and, with ``verbose``, the whole tree.

Evidence is shown only where it says something the statement does not: see
:func:`informative_evidence`.

Examples
--------
>>> from kb_expect import ExpectationCategory, LogicalExpectation
>>> tree = ExpectationCategory("situation", [
...     LogicalExpectation("demo:dry", "the floor is dry", holds=False),
...     LogicalExpectation("demo:lit", "the lamp is on", holds=True)]).validate(None, 0.0)
>>> print(render_text(tree, symbols=ASCII))
situation  0.50  mean  [demo]
|-- x dry  0.00  logical  demo: the floor is dry (does not hold)
`-- + lit  1.00  logical  demo: the lamp is on (holds)
>>> print(render_check_text(check_report("hall", 0.0, tree), symbols=ASCII))
hall at t = 0 s: normality 0.50 (2 expectations: 1 violated, 0 unknown)
  demo  0.50  2 expectations  1 violated  0 unknown
<BLANKLINE>
1 violated, worst first:
  x 0.00  demo  the floor is dry: does not hold
<BLANKLINE>
--verbose shows the whole tree
"""

from __future__ import annotations

import json
import re
import textwrap
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from kb_expect.base.checks import kind_of
from kb_expect.errors import InputError
from kb_expect.tree.nodes import NormalityNode, diagnose

__all__ = ["UNICODE", "ASCII", "WIDTH", "MAX_VIOLATIONS", "MAX_UNKNOWN_GROUPS", "render_text",
           "render_check_text", "informative_evidence", "render_dot", "node_to_dict",
           "check_report", "format_normality", "dumps"]

UNICODE: Mapping[str, str] = {"branch": "├── ", "last": "└── ", "pipe": "│   ", "space": "    ",
                              "met": "✓", "violated": "✗", "unknown": "?", "alarm": "‼",
                              "ellipsis": "…"}
ASCII: Mapping[str, str] = {"branch": "|-- ", "last": "`-- ", "pipe": "|   ", "space": "    ",
                            "met": "+", "violated": "x", "unknown": "?", "alarm": "!",
                            "ellipsis": "..."}

WIDTH = 100
"""No line of :func:`render_check_text`'s summary is longer (longer text ends in an
ellipsis; the verbose tree keeps every word)."""

MAX_VIOLATIONS = 15
"""Violations listed one a line by the default :func:`render_check_text`; the rest are
counted on one line (``verbose`` lists them all)."""

MAX_UNKNOWN_GROUPS = 4
"""Groups of unknown expectations (two or three lines each) listed by the default
:func:`render_check_text`; the rest are counted on one line (``verbose`` lists them all)."""

_STATUS_WORDS: Mapping[str, str] = {"unready": "not ready", "stale": "stale",
                                    "failed": "failed", "invalid": "not validated"}
"""How each unknown status of SPEC §4 reads in the text (``valid`` is never unknown)."""

_SUBJECT = "<subject>"
"""What stands for an expectation's own subjects where the reasons of a group differ only
in them."""


def format_normality(value: float | None) -> str:
    """``0.94`` style, or ``unknown``."""
    return "unknown" if value is None else f"{value:.2f}"


def _one_line(text: str) -> str:
    """``text`` with every run of white space (line breaks too) folded to one space."""
    return " ".join(text.split())


def _plural(count: int, noun: str) -> str:
    return f"{count} {noun}" if count == 1 else f"{count} {noun}s"


def informative_evidence(statement: str, evidence: str, ellipsis: str = "…") -> str | None:
    """The part of ``evidence`` worth printing beside ``statement``, or ``None``.

    The rule, so that no line says the same thing twice:

    - evidence that is empty, or the statement itself (ignoring case, white space and
      closing punctuation), is left out;
    - evidence that begins with the whole statement (ending at a word boundary) shows only
      what it adds, after ``ellipsis``;
    - any other evidence is shown whole, on one line. (Evidence found *inside* the
      statement is kept: ``locked`` beside ``the door is not locked`` says the opposite.)

    >>> informative_evidence("table_1 is in kitchen", "table_1 is in kitchen") is None
    True
    >>> informative_evidence("drawer_1 is in cabinet", "drawer_1 is in cabinet, kitchen")
    '…, kitchen'
    >>> informative_evidence("cup_1 is in kitchen", "cup_1 is in kitchen_island")
    'cup_1 is in kitchen_island'
    >>> informative_evidence("the floor is dry", "does not hold")
    'does not hold'
    """
    text, said = _one_line(evidence), _one_line(statement).rstrip(" .;:,!")
    folded, said_folded = text.casefold().rstrip(" .;:,!"), said.casefold()
    if not folded or folded == said_folded:
        return None
    if said_folded and folded.startswith(said_folded):
        rest = text[len(said):]
        if rest[:1].isalnum() or rest[:1] == "_":  # ``kitchen`` is no prefix of ``kitchen_2``
            return text
        rest = rest.rstrip()
        return None if not rest.strip(" .;:,!") else ellipsis + rest
    return text


# ---------------------------------------------------------------------------------------------
# reading the SPEC §4 dict
# ---------------------------------------------------------------------------------------------


def _get(d: Mapping[str, Any], key: str, kinds: type | tuple[type, ...], where: str,
         what: str, default: Any = ...) -> Any:
    """``d[key]`` checked to be one of ``kinds`` (``default`` when absent, if given), else an
    :class:`InputError` naming ``where.key``."""
    field = f"{where}.{key}" if where else key
    if key not in d:
        if default is not ...:
            return default
        raise InputError(f"is missing (expected {what})", field=field)
    value = d[key]
    allowed = kinds if isinstance(kinds, tuple) else (kinds,)
    if not isinstance(value, allowed) or (isinstance(value, bool) and bool not in allowed):
        raise InputError(f"must be {what}, got {kind_of(value)}", field=field)
    return value


def _normality(d: Mapping[str, Any], where: str) -> float | None:
    value = _get(d, "normality", (int, float, type(None)), where, "a number or null")
    if value is not None and not 0.0 <= value <= 1.0:
        raise InputError(f"must be in [0, 1] or null, got {value!r}",
                         field=f"{where}.normality" if where else "normality")
    return None if value is None else float(value)


@dataclass(frozen=True, slots=True)
class _Leaf:
    """What the text needs of one expectation of the report."""

    id: str
    name: str
    source: str
    statement: str
    normality: float | None
    evidence: str
    status: str
    subjects: tuple[str, ...]

    @property
    def short(self) -> str:
        """The id without its source prefix (the node name when the name is the default)."""
        return self.id.split(":", 1)[1] if ":" in self.id else self.id


def _leaf(d: Mapping[str, Any], where: str) -> _Leaf:
    ident = _get(d, "id", str, where, "a string")
    normality = _normality(d, where)
    subjects = _get(d, "subjects", list, where, "a list of strings", [])
    status = _get(d, "status", str, where, "a string",
                  "valid" if normality is not None else "invalid")
    return _Leaf(ident, _get(d, "name", str, where, "a string", ident.split(":", 1)[-1]),
                 _get(d, "source", str, where, "a string"),
                 _get(d, "statement", str, where, "a string"), normality,
                 _get(d, "evidence", str, where, "a string", ""), status,
                 tuple(str(s) for s in subjects))


def _mappings(d: Mapping[str, Any], key: str, where: str, what: str
              ) -> list[Mapping[str, Any]]:
    """``d[key]``, checked to be a list of mappings."""
    items = _get(d, key, list, where, what)
    for i, item in enumerate(items):
        if not isinstance(item, Mapping):
            field = f"{where}.{key}[{i}]" if where else f"{key}[{i}]"
            raise InputError(f"must be a mapping, got {kind_of(item)}", field=field)
    return items


def _is_leaf(d: Mapping[str, Any], where: str) -> bool:
    kind = _get(d, "kind", str, where, "'category' or 'expectation'")
    if kind not in ("category", "expectation"):
        raise InputError(f"must be 'category' or 'expectation', got {kind!r}",
                         field=f"{where}.kind")
    return kind == "expectation"


def _leaves(d: Mapping[str, Any], where: str) -> Iterator[_Leaf]:
    """Every expectation beneath the node ``d`` (at ``where``), in tree order."""
    if _is_leaf(d, where):
        yield _leaf(d, where)
        return
    for i, child in enumerate(_mappings(d, "children", where, "a list of nodes")):
        yield from _leaves(child, f"{where}.children[{i}]")


def _node_sources(d: Mapping[str, Any]) -> tuple[str, ...]:
    if d.get("kind") == "expectation":
        return (str(d.get("source")),)
    sources = d.get("sources")
    if isinstance(sources, list):
        return tuple(sorted(str(s) for s in sources))
    return tuple(sorted({s for c in d.get("children", ()) for s in _node_sources(c)}))


def _source_normalities(d: Mapping[str, Any], out: dict[str, list[float | None]]) -> None:
    """For each source, the normalities of the topmost nodes that hold its expectations
    alone (the monitor puts each source under a category of its own)."""
    sources = _node_sources(d)
    if len(sources) == 1:
        out.setdefault(sources[0], []).append(d.get("normality"))
        return
    for child in d.get("children", ()):
        _source_normalities(child, out)


# ---------------------------------------------------------------------------------------------
# text: the tree
# ---------------------------------------------------------------------------------------------


def _is_alarm(d: Mapping[str, Any]) -> bool:
    critical, value = d.get("critical"), d.get("normality")
    return critical is not None and value is not None and value < critical


def _leaf_mark(d: Mapping[str, Any], symbols: Mapping[str, str]) -> str:
    if _is_alarm(d):
        return symbols["alarm"]
    value = d.get("normality")
    if value is None:
        return symbols["unknown"]
    return symbols["met"] if value >= 1.0 else symbols["violated"]


def _leaf_line(d: Mapping[str, Any], symbols: Mapping[str, str], ids: bool) -> str:
    leaf = _leaf(d, "")
    shown = informative_evidence(leaf.statement, leaf.evidence, symbols["ellipsis"])
    body = _one_line(leaf.statement) + (f" ({shown})" if shown else "")
    if not ids:
        body = f"{leaf.source}: {body}"
    return (f"{_leaf_mark(d, symbols)} {leaf.id if ids else leaf.name}  "
            f"{format_normality(leaf.normality)}  {d.get('type', '?')}  {body}")


def _tree_lines(d: Mapping[str, Any], symbols: Mapping[str, str], ids: bool,
                first: str, rest: str, out: list[str]) -> int:
    """Append the lines of the node ``d`` and those beneath to ``out`` (the node's own line
    prefixed by ``first``, its children's by ``rest``); the number of alarms beneath."""
    if d.get("kind") == "expectation":
        out.append(first + _leaf_line(d, symbols, ids))
        return int(_is_alarm(d))
    at = len(out)
    out.append("")  # its own line, once the alarms beneath are counted
    children = d.get("children", ())
    alarms = 0
    for i, child in enumerate(children):
        last = i == len(children) - 1
        alarms += _tree_lines(child, symbols, ids, rest + symbols["last" if last else "branch"],
                              rest + symbols["space" if last else "pipe"], out)
    unknown = d.get("unknown")
    if not isinstance(unknown, int):
        unknown = sum(c.get("normality") is None for c in children)
    extra = f"  {unknown} unknown" if unknown else ""
    alarm = f"  {symbols['alarm']} {alarms} alarm(s)" if alarms else ""
    out[at] = (f"{first}{d.get('name', '?')}  {format_normality(d.get('normality'))}  "
               f"{d.get('combiner') or '?'}  [{', '.join(_node_sources(d))}]{extra}{alarm}")
    return alarms


def render_text(tree: NormalityNode, symbols: Mapping[str, str] = UNICODE, *,
                ids: bool = False) -> str:
    """The tree as indented text, one node a line, violated leaves marked.

    An expectation's line is its mark, name, normality, type, source and statement, then its
    evidence in parentheses where :func:`informative_evidence` finds it says more.

    Parameters
    ----------
    tree:
        A validated tree.
    symbols:
        :data:`UNICODE` (the default) or :data:`ASCII`.
    ids:
        Name each expectation by its full id (``geometry:in_region(cup_1)``) instead of its
        node name, and leave out the ``source:`` before its statement, which the id begins
        with.
    """
    out: list[str] = []
    _tree_lines(node_to_dict(tree), symbols, ids, "", "", out)
    return "\n".join(out)


# ---------------------------------------------------------------------------------------------
# text: the check report
# ---------------------------------------------------------------------------------------------


def _clip(line: str, symbols: Mapping[str, str], width: int = WIDTH) -> str:
    """``line`` cut to ``width`` characters, ending in an ellipsis when cut."""
    if len(line) <= width:
        return line
    ellipsis = symbols["ellipsis"]
    return line[:width - len(ellipsis)].rstrip() + ellipsis


def _wrapped(text: str, symbols: Mapping[str, str]) -> list[str]:
    """``text`` indented under a group's line, on at most two lines (the second cut with an
    ellipsis): the end of a reason, such as the ``pip install`` that fixes it, matters."""
    lines = textwrap.wrap(text, WIDTH, initial_indent=" " * 6, subsequent_indent=" " * 8,
                          break_on_hyphens=False) or [" " * 6]
    if len(lines) > 2:
        lines = [lines[0], _clip(" ".join([lines[1], *(ln.strip() for ln in lines[2:])]),
                                 symbols)]
    return lines


def _names(shorts: Sequence[str]) -> str:
    """Expectation names, those of one rule written once: ``ends_near(bowl_1, fork_1)``.

    >>> _names(["ends_near(bowl_1)", "ends_near(fork_1)", "dwell(resident)", "source"])
    'ends_near(bowl_1, fork_1), dwell(resident), source'
    """
    rules: dict[str, list[str] | None] = {}  # a rule's arguments; None for another name
    for name in shorts:
        call = re.fullmatch(r"([^()]+)\(([^(),]*)\)", name)
        if call is None:
            rules.setdefault(name, None)
        else:
            args = rules.setdefault(call.group(1) + "(", [])
            assert args is not None
            args.append(call.group(2))
    return ", ".join(key if args is None else f"{key}{', '.join(args)})"
                     for key, args in rules.items())


def _masked(leaf: _Leaf) -> str:
    """The leaf's reason with its own subjects replaced by :data:`_SUBJECT`."""
    text = _one_line(leaf.evidence)
    for subject in sorted(set(leaf.subjects), key=len, reverse=True):
        if subject:
            text = re.sub(rf"(?<!\w){re.escape(subject)}(?!\w)", _SUBJECT, text)
    return text


def _unknown_groups(unknown: Sequence[_Leaf]) -> list[tuple[str, str, str, list[_Leaf]]]:
    """The unknown leaves grouped by source, status and reason (the reasons compared with
    each leaf's subjects masked): ``(source, status, reason, leaves)``, the biggest group
    first, then by source, then in tree order. The reason is the common one when the
    leaves' reasons are equal, else the masked form they share."""
    groups: dict[tuple[str, str, str], list[_Leaf]] = {}
    for leaf in unknown:
        groups.setdefault((leaf.source, leaf.status, _masked(leaf)), []).append(leaf)
    ordered = sorted(groups.items(), key=lambda kv: (-len(kv[1]), kv[0][0]))  # stable
    out = []
    for (source, status, masked), leaves in ordered:
        reasons = {_one_line(leaf.evidence) for leaf in leaves}
        out.append((source, status, reasons.pop() if len(reasons) == 1 else masked, leaves))
    return out


def _why(status: str, reason: str) -> str:
    """An unknown status and its reason, the status word said once.

    >>> _why("stale", "cup_1 was last seen 75 s ago"), _why("unready", "not ready yet")
    ('stale: cup_1 was last seen 75 s ago', 'not ready yet')
    """
    word = _STATUS_WORDS.get(status, status)
    shown = informative_evidence(word, reason)
    if shown is None:
        return word
    return _one_line(reason) if shown != _one_line(reason) else f"{word}: {shown}"


def render_check_text(report: Mapping[str, Any], *, verbose: bool = False,
                      symbols: Mapping[str, str] = UNICODE) -> str:
    """The text of ``kb-expect check``, from the SPEC §4 ``check`` JSON dict.

    Parameters
    ----------
    report:
        What :func:`check_report` returns (or the same JSON read back). ``alarms``,
        ``status``, ``unknown`` and ``critical`` are used when present.
    verbose:
        List every violation and every group of unknowns, then print the whole tree
        (:func:`render_text`'s form, each expectation named by its id).
    symbols:
        :data:`UNICODE` (the default) or :data:`ASCII`.

    Returns
    -------
    str
        Without ``verbose``, and no line longer than :data:`WIDTH`:

        - ``WORLD at t = T s: normality N (E expectations: V violated, U unknown)``, and
          the number of alarms if any;
        - a line per source, sorted by name: its normality (that of the topmost category
          holding its expectations alone; the lowest of them if there are several), how
          many expectations it has, how many are violated and how many unknown;
        - the violations, worst first as in the report, each once: its mark (the alarm
          mark for a critical one below its threshold), normality, source, statement and,
          after a colon, its evidence where :func:`informative_evidence` finds it says
          more; at most :data:`MAX_VIOLATIONS` (or one more), then how many more;
        - the unknown expectations (left out of every normality, never counted as 0),
          grouped by source, status and reason: the source and their names (those of one
          rule written once, ``ends_near(bowl_1, fork_1)``), and beneath, on one or two
          lines, how many, the status and the reason (``<subject>`` standing for each
          one's own subjects where only those differ); the biggest group first, at most
          :data:`MAX_UNKNOWN_GROUPS`, then how many more;
        - ``--verbose shows the whole tree``.

        The sections are set apart by a blank line; an empty section is left out. At most
        ``9 + sources + MAX_VIOLATIONS + 3 * MAX_UNKNOWN_GROUPS`` lines (40 with four
        sources), whatever the size of the world.

    Raises
    ------
    InputError
        When a field the text needs is missing or of the wrong kind; the error names it
        (``tree.children[2].normality``).
    """
    if not isinstance(report, Mapping):
        raise InputError(f"must be a mapping, got {kind_of(report)}", field="report")
    world = _get(report, "world", str, "", "a string")
    time = _get(report, "time", (int, float), "", "a number")
    normality = _normality(report, "")
    tree = _get(report, "tree", Mapping, "", "a mapping (the root node)")
    leaves = list(_leaves(tree, "tree"))
    violations = [_leaf(v, f"violations[{i}]") for i, v in
                  enumerate(_mappings(report, "violations", "", "a list of violations"))]
    alarms = {str(a) for a in _get(report, "alarms", list, "", "a list of ids", [])}

    unknown = [leaf for leaf in leaves if leaf.normality is None]
    head = (f"{_one_line(world)} at t = {time:g} s: normality {format_normality(normality)} "
            f"({_plural(len(leaves), 'expectation')}: {sum(map(_violated, leaves))} violated, "
            f"{len(unknown)} unknown)")
    if alarms:
        head += f", {symbols['alarm']} {_plural(len(alarms), 'alarm')}"
    lines = [head, *_source_lines(tree, leaves)]
    if violations:
        lines += ["", *_violation_lines(violations, alarms, symbols, verbose)]
    if unknown:
        lines += ["", *_unknown_lines(unknown, symbols, verbose)]
    lines = [_clip(line, symbols) for line in lines]
    if verbose:
        lines.append("")
        _tree_lines(tree, symbols, True, "", "", lines)
    else:
        lines += ["", "--verbose shows the whole tree"]
    return "\n".join(lines)


def _violated(leaf: _Leaf) -> bool:
    return leaf.normality is not None and leaf.normality < 1.0


def _source_lines(tree: Mapping[str, Any], leaves: Sequence[_Leaf]) -> list[str]:
    """A line per source, by name: normality, expectations, violated, unknown."""
    if not leaves:
        return ["  no expectations"]
    tops: dict[str, list[float | None]] = {}
    _source_normalities(tree, tops)
    mine: dict[str, list[_Leaf]] = {}
    for leaf in leaves:
        mine.setdefault(leaf.source, []).append(leaf)
    values = {}
    for name in mine:
        known = [v for v in tops.get(name, []) if v is not None]
        values[name] = format_normality(min(known) if known else None)
    width = max(len(name) for name in mine)
    value_width = max(len(value) for value in values.values())
    digits = max(len(str(len(group))) for group in mine.values())
    return [f"  {name:<{width}}  {values[name]:>{value_width}}  {len(group):>{digits}} "
            f"{'expectation ' if len(group) == 1 else 'expectations'}  "
            f"{sum(map(_violated, group))} violated  "
            f"{sum(m.normality is None for m in group)} unknown"
            for name, group in sorted(mine.items())]


def _violation_lines(violations: Sequence[_Leaf], alarms: set[str],
                     symbols: Mapping[str, str], verbose: bool) -> list[str]:
    """The violations in the report's order (worst first), at most :data:`MAX_VIOLATIONS`
    unless ``verbose``."""
    lines = [f"{len(violations)} violated, worst first:"]
    width = max(len(v.source) for v in violations)
    # one more is shown rather than counted: its line costs no more than the count's
    shown = violations if verbose or len(violations) <= MAX_VIOLATIONS + 1 else \
        violations[:MAX_VIOLATIONS]
    for v in shown:
        mark = symbols["alarm"] if v.id in alarms else symbols["violated"]
        evidence = informative_evidence(v.statement, v.evidence, symbols["ellipsis"])
        lines.append(f"  {mark} {format_normality(v.normality)}  {v.source:<{width}}  "
                     f"{_one_line(v.statement)}" + (f": {evidence}" if evidence else ""))
    if len(shown) < len(violations):
        lines.append(f"  {symbols['ellipsis']} {len(violations) - len(shown)} more "
                     "(--verbose lists them all)")
    return lines


def _unknown_lines(unknown: Sequence[_Leaf], symbols: Mapping[str, str],
                   verbose: bool) -> list[str]:
    """The unknown leaves grouped by reason, two or three lines a group, at most
    :data:`MAX_UNKNOWN_GROUPS` groups unless ``verbose``."""
    lines = [f"{len(unknown)} unknown, left out of the normality:"]
    groups = _unknown_groups(unknown)
    width = max(len(source) for source, *_ in groups)
    kept = groups if verbose else groups[:MAX_UNKNOWN_GROUPS]
    for source, status, reason, members in kept:
        lines.append(f"  {symbols['unknown']} {source:<{width}}  "
                     f"{_names([m.short for m in members])}")
        lines += _wrapped(f"{len(members)} {_why(status, reason)}", symbols)
    if len(kept) < len(groups):
        rest = sum(len(members) for *_, members in groups[len(kept):])
        lines.append(f"  {symbols['ellipsis']} {rest} more, for "
                     f"{_plural(len(groups) - len(kept), 'other reason')} "
                     "(--verbose lists them all)")
    return lines


# ---------------------------------------------------------------------------------------------
# dot and JSON
# ---------------------------------------------------------------------------------------------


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
