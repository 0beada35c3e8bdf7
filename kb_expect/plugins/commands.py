"""Sub-commands of ``kb-expect`` that plug-ins contribute: the entry-point group
``kb_expect.commands``.

A package adds a command to ``kb-expect`` the way it adds a knowledge source, through an
entry point; the projection source's ``kb-expect project`` is registered so, and the
command line names no source. The entry point's name is the command's name, and it names
a callable that is handed a :class:`CommandSet` and adds the command to it, as one adds
a sub-command to :mod:`argparse`::

    [project.entry-points."kb_expect.commands"]
    project = "kb_expect.sources.projection.cli:add_commands"

.. code-block:: python

    def add_commands(commands: CommandSet) -> None:
        p = commands.add_parser("project", help="Offline physics projection ...")
        add_format(p)                       # --format json|text, as every command has
        p.add_argument("worlds", nargs="+", metavar="WORLD")
        p.set_defaults(func=run)            # run(args: argparse.Namespace) -> int

The protocol, in full:

* ``add_parser(name, help=..., description=..., epilog=...)`` gives an
  :class:`argparse.ArgumentParser` to fill with arguments, exactly as a sub-parser; it
  may be called more than once (one entry point, several commands).
* Each command sets ``func`` (``set_defaults(func=...)``): a callable that takes the
  parsed :class:`argparse.Namespace` and returns the exit status. It prints its output
  itself (:func:`wants_json` says which format); bad input is an
  :class:`~kb_expect.errors.InputError` (one ``error:`` line, status 2), as in every
  command, and the command line's handling of signals and bugs applies to it unchanged.
* The module the entry point names is imported every time ``kb-expect`` builds its
  parser, whatever the command, so it must import quickly and pull in no heavy library:
  it imports what its command needs inside ``func``. (The framework's layers apply to
  it: a source's module imports no ``kb_expect.cli``; what a command needs from the
  command line is here.)

A broken entry point (its module cannot be imported, it names no callable, the callable
raises, adds no command, a command without ``func``, or a name that is taken) is a
:class:`UserWarning` on standard error and is skipped, never a crash of ``kb-expect``;
nothing of what it had added so far is kept. The built-in commands come first, the
plug-ins' after them in the order of their entry points' names.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from importlib.metadata import EntryPoint
from typing import Any

from kb_expect.plugins.entry import by_name

__all__ = ["COMMANDS_GROUP", "Command", "CommandSet", "add_commands", "add_format",
           "add_executor", "wants_json"]

COMMANDS_GROUP = "kb_expect.commands"
"""The entry-point group of the sub-commands that plug-ins contribute."""

Command = Callable[[argparse.Namespace], int]
"""What a command runs: the parsed arguments in, the exit status out."""


def add_format(parser: argparse.ArgumentParser) -> None:
    """Give ``parser`` the ``--format json|text`` option that every command has."""
    parser.add_argument("--format", choices=("json", "text"), default=None,
                        help="output format (default: text on a terminal, json when piped)")


def add_executor(parser: argparse.ArgumentParser) -> None:
    """Give ``parser`` ``--executor process|ray`` and ``--address A``, the options of every
    command that runs its work on an executor (``batch``, ``project``)."""
    parser.add_argument("--executor", choices=("process", "ray"), default="process",
                        help="where the work runs: 'process', --jobs worker processes on "
                             "this machine (the default), or 'ray', Ray tasks (pip install "
                             "'kb-expect[cluster]'); the output is the same")
    parser.add_argument("--address", metavar="A",
                        help="with --executor ray: the running Ray cluster to use ('auto' "
                             "for one started here with 'ray start --head', HOST:PORT, or "
                             "ray://HOST:10001); default: start a local Ray of --jobs "
                             "processors")


def wants_json(args: argparse.Namespace) -> bool:
    """Whether a command prints JSON: ``--format json``, or no ``--format`` and a standard
    output that is not a terminal (a pipe, a file)."""
    if args.format is not None:
        return bool(args.format == "json")
    return not sys.stdout.isatty()


@dataclass
class _Pending:
    """One command a plug-in asked for: its name, what the sub-parser gets, and the parser
    the plug-in fills (attached as the real sub-parser's parent once all went well)."""

    name: str
    options: dict[str, Any]
    parser: argparse.ArgumentParser


@dataclass
class CommandSet:
    """What a plug-in's entry point adds its commands to (see the module docstring).

    It collects the commands; :func:`add_commands` attaches them to ``kb-expect``'s parser
    only once the plug-in's callable has returned and every command checks out, so a
    plug-in that fails half-way leaves nothing behind.
    """

    prog: str = "kb-expect"
    pending: list[_Pending] = field(default_factory=list)

    def add_parser(self, name: str, *, help: str | None = None, description: str | None = None,
                   epilog: str | None = None) -> argparse.ArgumentParser:
        """A parser for the command ``name``, to fill as an :mod:`argparse` sub-parser
        (``help`` is its line in ``kb-expect --help``)."""
        if not isinstance(name, str) or not name or name.startswith("-") or \
                any(c.isspace() for c in name):
            raise ValueError(f"a command's name must be a word, got {name!r}")
        parser = argparse.ArgumentParser(prog=f"{self.prog} {name}", description=description,
                                         epilog=epilog)
        options: dict[str, Any] = {"description": description, "epilog": epilog}
        if help is not None:  # without one, argparse lists no line for the command
            options["help"] = help
        self.pending.append(_Pending(name, options, parser))
        return parser


def _entry_points(eps: Iterable[EntryPoint] | None) -> list[EntryPoint]:
    """The entry points of :data:`COMMANDS_GROUP` (or ``eps``), one per name
    (:func:`kb_expect.plugins.entry.by_name`)."""
    return by_name(COMMANDS_GROUP, "kb-expect command", eps, stacklevel=4)


def _problem(ep: EntryPoint, taken: set[str]) -> tuple[str | None, CommandSet]:
    """Load ``ep`` and run it on a fresh :class:`CommandSet`: what is wrong with it (or
    ``None``), and the commands it added."""
    commands = CommandSet()
    try:
        register = ep.load()
    except Exception as exc:  # a broken plug-in must not take the host down
        return f"cannot be imported: {type(exc).__name__}: {exc}", commands
    if not callable(register):
        return f"{ep.value} is not callable", commands
    try:
        register(commands)
    except Exception as exc:
        return f"{ep.value} raised {type(exc).__name__}: {exc}", commands
    if not commands.pending:
        return f"{ep.value} added no command", commands
    names = [c.name for c in commands.pending]
    for command in commands.pending:
        if command.name in taken or names.count(command.name) > 1:
            return f"the command name {command.name!r} is taken", commands
        if not callable(command.parser.get_default("func")):
            return (f"the command {command.name!r} sets no func (set_defaults(func=...))",
                    commands)
    return None, commands


def add_commands(subparsers: Any, *, eps: Iterable[EntryPoint] | None = None) -> list[str]:
    """Add the plug-ins' commands to ``subparsers`` (what
    :meth:`argparse.ArgumentParser.add_subparsers` returned); the names added.

    ``eps``: the entry points to use (default: those installed in :data:`COMMANDS_GROUP`).
    Each broken one is a :class:`UserWarning` and is skipped (see the module docstring).
    """
    taken = set(subparsers.choices)
    added: list[str] = []
    for ep in _entry_points(eps):
        problem, commands = _problem(ep, taken)
        if problem is not None:
            warnings.warn(f"kb-expect command {ep.name!r} is skipped: {problem}",
                          stacklevel=2)
            continue
        for command in commands.pending:
            # argparse copies the plug-in's arguments and defaults from the parent
            subparsers.add_parser(command.name, parents=[command.parser], add_help=False,
                                  **command.options)
            taken.add(command.name)
            added.append(command.name)
    return added
