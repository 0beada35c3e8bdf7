"""The import graph of kb-expect, read from the source with :mod:`ast`.

Every ``import`` and ``from ... import`` in ``kb_expect/`` and ``sources/`` (installed as
``kb_expect.sources``) counts, at module level or inside a function, except those under
``if TYPE_CHECKING:`` (annotations only, never executed). Relative imports are resolved. An
``from package import name`` counts as an import of ``package.name`` when that is a module,
else of ``package``.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
"""The checkout's root."""

PACKAGES = {"kb_expect": ROOT / "kb_expect", "kb_expect.sources": ROOT / "sources"}


def modules() -> dict[str, Path]:
    """Every module of the project by its dotted name (``kb_expect.tree.pool``; a package by
    its own name, for its ``__init__.py``)."""
    found: dict[str, Path] = {}
    for prefix, folder in PACKAGES.items():
        for path in sorted(folder.rglob("*.py")):
            rel = path.relative_to(folder).with_suffix("").parts
            if rel[-1] == "__init__":
                rel = rel[:-1]
            name = ".".join((prefix, *rel))
            if prefix == "kb_expect" and name.startswith("kb_expect.sources"):
                continue  # not a folder of the checkout's kb_expect/
            found[name] = path
    return found


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _import_nodes(tree: ast.AST) -> Iterator[ast.Import | ast.ImportFrom]:
    """The import statements of ``tree``, skipping ``if TYPE_CHECKING:`` bodies."""
    stack: list[ast.AST] = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            stack.extend(node.orelse)
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        stack.extend(ast.iter_child_nodes(node))


def imports_of(name: str, path: Path, known: set[str]) -> set[str]:
    """The project modules that module ``name`` (at ``path``) imports."""
    is_package = path.name == "__init__.py"
    package = name if is_package else name.rpartition(".")[0]
    targets: set[str] = set()
    for node in _import_nodes(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            bases = [alias.name for alias in node.names]
            candidates = [(b, ()) for b in bases]
        else:
            if node.level:
                parts = package.split(".")
                parts = parts[:len(parts) - (node.level - 1)]
                base = ".".join(parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            candidates = [(base, tuple(a.name for a in node.names))]
        for base, names in candidates:
            if not base.startswith("kb_expect"):
                continue
            subs = [f"{base}.{n}" for n in names if f"{base}.{n}" in known]
            if subs:
                targets.update(subs)
            if len(subs) < len(names) or not names:
                # the module itself, or the nearest enclosing module that exists
                mod = base
                while mod and mod not in known:
                    mod = mod.rpartition(".")[0]
                if mod:
                    targets.add(mod)
    targets.discard(name)
    return targets


def graph() -> dict[str, set[str]]:
    """Module → the project modules it imports."""
    mods = modules()
    known = set(mods)
    return {name: imports_of(name, path, known) for name, path in mods.items()}
