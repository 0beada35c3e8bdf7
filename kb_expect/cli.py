"""The ``kb-expect`` command line (SPEC §4).

Every command takes ``--format json|text``; text (a readable tree) is the default on a
terminal and JSON the default when the output is piped. Bad input exits with status 2 and
one line ``error: <file>[:<line>]: <what is wrong>`` on stderr; status 1 means a bug.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from typing import Any

from . import __version__
from .display import dumps
from .errors import KbExpectError
from .registry import SourceRegistry

__all__ = ["main", "build_parser"]

Command = Callable[[argparse.Namespace], int]


def _add_format(p: argparse.ArgumentParser) -> None:
    p.add_argument("--format", choices=("json", "text"), default=None,
                   help="output format (default: text on a terminal, json when piped)")


def _wants_json(args: argparse.Namespace) -> bool:
    if args.format is not None:
        return bool(args.format == "json")
    return not sys.stdout.isatty()


def cmd_sources(args: argparse.Namespace) -> int:
    """List the installed knowledge sources, each available or not, and why not."""
    infos = SourceRegistry().all()
    if _wants_json(args):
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


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``kb-expect``."""
    parser = argparse.ArgumentParser(
        prog="kb-expect",
        description="Knowledge-based expectations: notice when a situation is unusual.")
    parser.add_argument("--version", action="version", version=f"kb-expect {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    p = sub.add_parser("sources", help=cmd_sources.__doc__)
    _add_format(p)
    p.set_defaults(func=cmd_sources)
    for register in _EXTRA_COMMANDS:
        register(sub)
    return parser


_EXTRA_COMMANDS: list[Callable[[Any], None]] = []
"""Functions that add sub-commands; filled by the modules that implement them."""


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``kb-expect`` with ``argv`` (default: the process's arguments); return the status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args))
    except KbExpectError as exc:
        render = getattr(exc, "render", None)
        print(f"error: {render() if render else exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return 0
