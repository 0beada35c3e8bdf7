"""The ``kb-expect`` command line (SPEC §4): the parser, and what a command's end turns into.

The built-in commands are in :mod:`kb_expect.cli.commands` and :mod:`kb_expect.cli.replay`;
plug-ins add theirs through the entry-point group ``kb_expect.commands``
(:mod:`kb_expect.plugins.commands`: the projection source's ``project`` comes so). Every
command takes ``--format json|text``; text (a readable tree) is the default on a terminal
and JSON the default when the output is piped.

What the command answers when things go wrong, each on **one line** of standard error:

* **Bad input** (a file, a value, an option) exits with status 2 and
  ``error: <file>[:<line>]: <what is wrong>``, or ``error: <option>: <what is wrong>``.
* **A usage error** that argparse finds (an unknown command or option, a missing
  argument, ``--samples many``, ``--format xml``) is bad input too: status 2 and
  ``error: --samples: invalid int value: 'many'`` or ``error: WORLD: is required``, not
  argparse's usage text (``kb-expect COMMAND --help`` still prints that;
  :mod:`kb_expect.cli.parser`). ``kb-expect`` with no command prints the help and exits 2.
* **A bug** (any other exception) exits with status 1 and
  ``error: internal: <ExceptionType>: <message>``; ``kb-expect --debug COMMAND ...``
  prints the traceback before that line.
* **A signal**: SIGINT (Ctrl-C) exits with status 130, SIGTERM with 143 and SIGHUP with
  129, without a traceback and without a line, after every ``with`` block and ``finally``
  clause on the way out has run (:mod:`kb_expect.cli.signals`). An exception that clean-up
  code raises *while* a signal (or a closed standard output, ``kb-expect ... | head``)
  unwinds the command does not turn it into a bug report: the command ends as the
  interruption says (``--debug`` shows that exception's traceback, to be fixed where it
  was raised).
"""

from __future__ import annotations

import argparse
import sys
import traceback
from collections.abc import Sequence

from kb_expect._version import __version__
from kb_expect.cli.bags import add_convert_bag
from kb_expect.cli.batch import add_batch
from kb_expect.cli.commands import (
    add_check,
    add_expectations,
    add_import_map,
    add_sources_command,
    add_worlds,
)
from kb_expect.cli.demo import add_demo
from kb_expect.cli.parser import SHOWN, Parser, one_line
from kb_expect.cli.replay import add_replay
from kb_expect.cli.serve import add_serve
from kb_expect.cli.signals import Terminated, end_children, interrupted_by, signals_raise
from kb_expect.errors import KbExpectError
from kb_expect.plugins.commands import add_commands

__all__ = ["main", "build_parser"]

BUILT_IN = (add_sources_command, add_worlds, add_expectations, add_check, add_replay,
            add_import_map, add_serve, add_demo, add_convert_bag, add_batch)
"""The built-in commands, in the order ``kb-expect --help`` lists them; the plug-ins'
follow."""

BUILT_IN_NAMES = frozenset({"sources", "worlds", "expectations", "check", "replay",
                            "import-map", "serve", "demo", "convert-bag", "batch"})
"""The names :data:`BUILT_IN` adds (a test holds the two together)."""


def _builtin_command(argv: Sequence[str]) -> bool:
    """Whether ``argv`` runs a built-in command: its first word that is no option (the
    top-level options take no value) is one of theirs."""
    word = next((a for a in argv if not a.startswith("-")), None)
    return word in BUILT_IN_NAMES


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The argument parser of ``kb-expect``: the built-in commands, then the plug-ins'.

    The plug-ins' entry points are loaded now (a broken one is a warning and is left
    out), unless ``argv`` is given and runs a built-in command: a plug-in cannot replace
    one, so ``kb-expect check ...`` spends nothing on them, while ``kb-expect --help``, a
    plug-in's command and an unknown command (whose error lists every command) load them.
    """
    parser = Parser(
        prog="kb-expect",
        description="Knowledge-based expectations: notice when a situation is unusual.")
    parser.add_argument("--version", action="version", version=f"kb-expect {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="on an internal error, print the traceback too")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for add in BUILT_IN:
        add(sub)
    if argv is None or not _builtin_command(argv):
        add_commands(sub)
    return parser


def _internal(exc: BaseException, debug: bool) -> int:
    """Report a bug: the traceback with ``--debug``, then one line; status 1."""
    if debug:
        traceback.print_exception(exc, file=sys.stderr)
    print(f"error: internal: {type(exc).__name__}: {one_line(str(exc), SHOWN)}",
          file=sys.stderr)
    return 1


def _quiet_stdout() -> None:
    """Point standard output at the null device after a broken pipe (``kb-expect ... |
    head``), so that the interpreter's final flush does not complain on standard error."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # not a real file (captured output)
        pass


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``kb-expect`` with ``argv`` (default: the process's arguments); return the status.

    The statuses: 0 done; 2 bad input, a usage error included (one ``error:`` line); 1 a
    bug (one ``error: internal:`` line, the traceback too with ``--debug``); 130, 143,
    129 interrupted by SIGINT, SIGTERM, SIGHUP (see the module docstring).
    """
    args_list = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args_list  # until the parser has said so
    try:
        with signals_raise():
            try:
                parser = build_parser(args_list)
                args = parser.parse_args(args_list)
                debug = bool(getattr(args, "debug", debug))
                if getattr(args, "func", None) is None:
                    parser.print_help(sys.stderr)
                    return 2
                return int(args.func(args))
            except (KeyboardInterrupt, Terminated):
                end_children()
                raise
    except KeyboardInterrupt:
        return 130
    except Terminated as exc:
        return exc.status
    except KbExpectError as exc:
        render = getattr(exc, "render", None)
        print(f"error: {one_line(render() if render else str(exc))}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        _quiet_stdout()
        return 0
    except Exception as exc:  # the last guard: a bug is one line, never a traceback
        cause = interrupted_by(exc)
        if cause is None:
            return _internal(exc, debug)
        if debug:
            traceback.print_exception(exc, file=sys.stderr)
        if isinstance(cause, BrokenPipeError):
            _quiet_stdout()
            return 0
        end_children()
        return cause.status if isinstance(cause, Terminated) else 130
