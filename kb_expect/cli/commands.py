"""The built-in commands of ``kb-expect`` but ``replay`` (:mod:`kb_expect.cli.replay`):
``sources``, ``worlds``, ``expectations``, ``check`` and ``import-map``.

Each is a function ``add_<command>(subparsers)`` that adds its sub-parser, and a function
that runs it: the parsed arguments in, the exit status out, its output on standard output.
The commands that run sources on a world do it through a
:class:`~kb_expect.runtime.session.Session`, which the Python API offers as well, so what
they print is what the session returns (:meth:`~kb_expect.runtime.session.Session.check`,
:meth:`~kb_expect.runtime.session.Session.expectations`).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from kb_expect.cli.options import add_sources, add_world, open_session
from kb_expect.plugins.commands import add_format, wants_json
from kb_expect.plugins.registry import SourceRegistry
from kb_expect.tree.display import dumps

__all__ = ["add_sources_command", "add_worlds", "add_expectations", "add_check",
           "add_import_map", "run_sources", "run_worlds", "run_expectations", "run_check",
           "run_import_map"]


def run_sources(args: argparse.Namespace) -> int:
    """List the installed knowledge sources, each available or not, and why not."""
    infos = SourceRegistry().all()
    if wants_json(args):
        print(dumps({"sources": [i.to_dict() for i in infos]}))
        return 0
    if not infos:
        print("no knowledge sources installed")
    width = max((len(i.name) for i in infos), default=0)
    for i in infos:
        state = "available" if i.available else f"not available: {i.reason}"
        desc = f" - {i.description}" if i.description and i.available else ""
        print(f"{i.name:<{width}}  {state}{desc}")
    return 0


def add_sources_command(sub: Any) -> None:
    """``kb-expect sources``."""
    p = sub.add_parser("sources", help=run_sources.__doc__)
    add_format(p)
    p.set_defaults(func=run_sources)


def run_worlds(args: argparse.Namespace) -> int:
    """List the bundled example worlds, which a WORLD argument may name."""
    from kb_expect.io.bundled import bundled_worlds

    worlds = bundled_worlds()
    if wants_json(args):
        print(dumps({"worlds": [w.to_dict() for w in worlds]}))
        return 0
    width = max((len(w.name) for w in worlds), default=0)
    for w in worlds:
        events = f" (events: {', '.join(p.name for p in w.events)})" if w.events else ""
        print(f"{w.name:<{width}}  {w.description}{events}".rstrip())
    return 0


def add_worlds(sub: Any) -> None:
    """``kb-expect worlds``."""
    p = sub.add_parser("worlds", help=run_worlds.__doc__)
    add_format(p)
    p.set_defaults(func=run_worlds)


def run_expectations(args: argparse.Namespace) -> int:
    """Print the expectations the sources generate for the world, unvalidated."""
    with open_session(args) as session:
        expectations = session.expectations()
        if wants_json(args):
            print(dumps({"world": session.name, "expectations": expectations}))
        else:
            for e in expectations:
                print(f"{e['id']}  [{e['type']}]  {e['statement']}")
    return 0


def add_expectations(sub: Any) -> None:
    """``kb-expect expectations WORLD``."""
    p = sub.add_parser("expectations", help=run_expectations.__doc__)
    add_format(p)
    add_world(p)
    add_sources(p)
    p.set_defaults(func=run_expectations)


def run_check(args: argparse.Namespace) -> int:
    """Generate, validate, and print the normality tree and the violations."""
    from kb_expect.tree.display import render_check_text

    with open_session(args) as session:
        report = session.check()
        print(dumps(report) if wants_json(args)
              else render_check_text(report, verbose=args.verbose))
    return 0


def add_check(sub: Any) -> None:
    """``kb-expect check WORLD``."""
    p = sub.add_parser("check", help=run_check.__doc__)
    add_format(p)
    add_world(p)
    add_sources(p)
    p.add_argument("-v", "--verbose", action="store_true",
                   help="with text output, list every violation and unknown, then the whole tree")
    p.set_defaults(func=run_check)


def run_import_map(args: argparse.Namespace) -> int:
    """Convert a KnowRob/SOMA semantic map (OWL) into a world file."""
    from kb_expect.io.semantic_map import import_map, summary

    text = import_map(args.owl, args.out, name=args.name)
    if args.out is None:  # the world itself is the output
        sys.stdout.write(text)
        return 0
    info = {"map": args.owl, "out": args.out, **summary(text)}
    if wants_json(args):
        print(dumps(info))
    else:
        print(f"{args.out}: world {info['world']!r} with {info['entities']} entities and "
              f"{info['regions']} regions ({info['storage_regions']} storage places)")
    return 0


def add_import_map(sub: Any) -> None:
    """``kb-expect import-map OWL``."""
    p = sub.add_parser("import-map", help=run_import_map.__doc__)
    add_format(p)
    p.add_argument("owl", metavar="OWL", help="the semantic map (RDF/XML, Turtle or N-Triples)")
    p.add_argument("--out", help="the world file to write (default: standard output)")
    p.add_argument("--name", help="the world's name (default: the output file's stem)")
    p.set_defaults(func=run_import_map)
