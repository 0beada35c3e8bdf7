"""The ``kb-expect`` command line (SPEC §4).

Every command takes ``--format json|text``; text (a readable tree) is the default on a
terminal and JSON the default when the output is piped.

What the command answers when things go wrong, each on **one line** of standard error:

* **Bad input** (a file, a value, an option) exits with status 2 and
  ``error: <file>[:<line>]: <what is wrong>``, or ``error: <option>: <what is wrong>``.
* **A usage error** that argparse finds (an unknown command or option, a missing
  argument, ``--samples many``, ``--format xml``) is bad input too: status 2 and
  ``error: --samples: invalid int value: 'many'`` or ``error: WORLD: is required``, not
  argparse's usage text (``kb-expect COMMAND --help`` still prints that). ``kb-expect``
  with no command prints the help and exits 2.
* **A bug** (any other exception) exits with status 1 and
  ``error: internal: <ExceptionType>: <message>``; ``kb-expect --debug COMMAND ...``
  prints the traceback before that line.
* **A signal**: SIGINT (Ctrl-C) exits with status 130, SIGTERM with 143 and SIGHUP with
  129, without a traceback and without a line. Each is turned into an exception in the
  main thread, so ``with`` blocks and ``finally`` clauses run (worker processes are ended,
  files closed, databases committed or rolled back) before the command exits; any
  multiprocessing child still running then is ended too. An exception that clean-up code
  raises *while* a signal (or a closed standard output, ``kb-expect ... | head``) unwinds
  the command does not turn it into a bug report: the command ends as the interruption
  says (``--debug`` shows that exception's traceback, to be fixed where it was raised).
"""

from __future__ import annotations

import argparse
import contextlib
import re
import signal
import sys
import threading
import traceback
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from types import FrameType
from typing import Any, NoReturn

from kb_expect._version import __version__
from kb_expect.errors import InputError, KbExpectError
from kb_expect.plugins.registry import SourceRegistry
from kb_expect.tree.display import dumps

__all__ = ["main", "build_parser"]

Command = Callable[[argparse.Namespace], int]


# -- usage errors ------------------------------------------------------------------------------

_SHOWN = 300
"""At most this many characters of a message go on the one line (the rest is elided)."""


def _one_line(text: str, limit: int | None = None) -> str:
    """``text`` on one line: line breaks (and other control characters) escaped, and
    shortened in the middle to ``limit`` characters when given."""
    text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text.strip())
    if limit is not None and len(text) > limit:
        text = f"{text[:limit - 60]} ... {text[-50:]}"
    return text


_ARGUMENT = re.compile(r"argument (?P<name>[^:]+): (?P<what>.*)", re.S)
_CHOICES = re.compile(r"\(choose from (?P<choices>.*)\)$", re.S)


def usage_error(message: str) -> InputError:
    """argparse's error ``message`` as an :class:`InputError` whose field is the option or
    argument it is about, so that it renders as one line ``<name>: <what is wrong>``.

    >>> usage_error("argument --samples: invalid int value: 'many'").render()
    "--samples: invalid int value: 'many'"
    >>> usage_error("the following arguments are required: WORLD").render()
    'WORLD: is required'
    >>> usage_error("argument --format: invalid choice: 'xml' (choose from 'json', 'text')"
    ...             ).render()
    "--format: invalid choice: 'xml' (choose from json, text)"
    >>> usage_error("unrecognized arguments: --nope").render()
    '--nope: unknown option'
    """
    field: str | None = None
    what = message
    if m := _ARGUMENT.fullmatch(message):
        field, what = m["name"], m["what"]
    elif message.startswith(prefix := "the following arguments are required: "):
        field = message[len(prefix):]
        what = "are required" if ", " in field else "is required"
    elif message.startswith(prefix := "unrecognized arguments: "):
        extra = message[len(prefix):].split(" ")
        options = all(a.startswith("-") for a in extra)
        field = ", ".join(extra)
        what = ("unknown option" if options else "unexpected argument") + \
            ("s" if len(extra) > 1 else "")
    if m := _CHOICES.search(what):  # the choices without their quotes, as --help shows them
        choices = ", ".join(c.strip().strip("'") for c in m["choices"].split(","))
        what = f"{what[:m.start()]}(choose from {choices})"
    return InputError(_one_line(what, _SHOWN),
                      field=None if field is None else _one_line(field, _SHOWN))


class Parser(argparse.ArgumentParser):
    """An :class:`argparse.ArgumentParser` whose errors are exceptions, not usage text.

    argparse answers a bad command line by printing the whole usage (six lines for
    ``project``) and exiting; this parser raises :func:`usage_error` instead, which
    :func:`main` prints as one ``error:`` line with status 2. Sub-parsers are made of the
    same class (``add_subparsers`` uses the parent's class by default), so every command
    behaves the same. ``--help`` and ``--version`` still print and exit 0.
    """

    def error(self, message: str) -> NoReturn:
        raise usage_error(message)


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


def _sources(args: argparse.Namespace) -> list[Any]:
    """Instances of the sources named with ``--source`` (default: every available one)."""
    registry = SourceRegistry()
    names = args.source or registry.available()
    return [registry.create(n) for n in dict.fromkeys(names)]


def _scene(args: argparse.Namespace) -> Any:
    from kb_expect.io.world import load_world

    return load_world(args.world, mesh_roots=[Path(p) for p in args.mesh_root or ()])


def cmd_expectations(args: argparse.Namespace) -> int:
    """Print the expectations the sources generate for the world, unvalidated."""
    from kb_expect.runtime.monitor import Monitor

    scene = _scene(args)
    monitor = Monitor(scene, _sources(args))
    expectations = sorted(monitor.expectations(), key=lambda e: e.id)
    if _wants_json(args):
        print(dumps({"world": scene.name, "expectations": [e.describe() for e in expectations]}))
    else:
        for e in expectations:
            print(f"{e.id}  [{e.type}]  {e.statement}")
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    """Generate, validate, and print the normality tree and the violations."""
    from kb_expect.runtime.monitor import Monitor
    from kb_expect.tree.display import check_report, format_normality, render_text

    scene = _scene(args)
    snap = Monitor(scene, _sources(args)).validate()
    if _wants_json(args):
        print(dumps(check_report(scene.name, snap.t, snap.tree)))
    else:
        print(f"{scene.name} at t = {snap.t:g} s: normality {format_normality(snap.normality)}")
        print(render_text(snap.tree))
        if snap.violations:
            print("\nviolations, worst first:")
            for v in snap.violations:
                print(f"  {format_normality(v.node.normality)}  {v.node.key}  "
                      f"({v.node.evidence})")
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    """Feed the events through the monitor; print one JSON line a validation."""
    from kb_expect.runtime.replay import replay

    return replay(args, json_lines=_wants_json(args) or args.format is None)


_PROJECT_OPTIONS = {"samples": "--samples", "horizon": "--horizon", "seed": "--seed",
                    "moved_distance": "--moved-distance", "moved_angle": "--moved-angle",
                    "position_noise": "--position-noise", "yaw_noise": "--yaw-noise"}


def cmd_project(args: argparse.Namespace) -> int:
    """Offline physics projection of each world: what will move."""
    import math

    from kb_expect.base.checks import check_number
    from kb_expect.base.limits import limits
    from kb_expect.sources.projection.command import run_projection
    from kb_expect.sources.projection.config import ProjectionConfig, check_at_most

    if args.jobs < 1:
        raise InputError(f"must be at least 1, got {args.jobs}", field="--jobs")
    budget = None if args.budget is None else check_number(args.budget, "--budget",
                                                           positive=True)
    values: dict[str, Any] = {"samples": args.samples, "horizon": args.horizon,
                              "seed": args.seed}
    for name, degrees in (("moved_distance", False), ("moved_angle", True),
                          ("position_noise", False), ("yaw_noise", True)):
        value = getattr(args, name)
        if value is not None:
            option = _PROJECT_OPTIONS[name]
            check_number(value, option, minimum=0.0)  # as the user wrote it
            if degrees:  # the bound in the user's unit, before the conversion
                bound, limit = ((math.degrees(limits().yaw_noise), "yaw_noise")
                                if name == "yaw_noise" else (180.0, None))
                check_at_most(value, bound, option, limit, unit=" degrees")
            values[name] = math.radians(value) if degrees else value
    try:
        config = ProjectionConfig(**values)
    except InputError as exc:
        raise InputError(exc.message,
                         field=_PROJECT_OPTIONS.get(exc.field or "", exc.field)) from None
    return run_projection(args.worlds, config, jobs=args.jobs, budget=budget,
                          mesh_roots=args.mesh_root or (), json_lines=_wants_json(args),
                          out=sys.stdout, err=sys.stderr)


def _add_project(sub: Any) -> None:
    p = sub.add_parser("project", help=cmd_project.__doc__)
    _add_format(p)
    p.add_argument("worlds", nargs="+", metavar="WORLD", help="world files (YAML or JSON)")
    p.add_argument("--horizon", type=float, default=2.0,
                   help="simulated seconds per rollout (default 2.0)")
    p.add_argument("--samples", type=int, default=16,
                   help="noisy rollouts per world (default 16)")
    p.add_argument("--seed", type=int, default=0, help="seed of the pose noise (default 0)")
    p.add_argument("--jobs", type=int, default=1,
                   help="worker processes (default 1; at most 4 per processor are started); "
                        "the output does not depend on it")
    p.add_argument("--budget", type=float, metavar="S",
                   help="wall-clock seconds one world may take before its worker is ended "
                        "and the world reported as an error (default 120)")
    p.add_argument("--moved-distance", type=float, metavar="M",
                   help="a body moved when it went farther than this (default 0.02 m)")
    p.add_argument("--moved-angle", type=float, metavar="DEG",
                   help="... or turned more than this (default 5 degrees)")
    p.add_argument("--position-noise", type=float, metavar="M",
                   help="standard deviation of the x/y pose noise (default 0.002 m)")
    p.add_argument("--yaw-noise", type=float, metavar="DEG",
                   help="standard deviation of the noise about z (default 1 degree)")
    p.add_argument("--mesh-root", action="append", metavar="DIR",
                   help="another folder mesh files may come from")
    p.set_defaults(func=cmd_project)


def cmd_import_map(args: argparse.Namespace) -> int:
    """Convert a KnowRob/SOMA semantic map (OWL) into a world file."""
    from kb_expect.io.semantic_map import import_map, summary

    text = import_map(args.owl, args.out, name=args.name)
    if args.out is None:  # the world itself is the output
        sys.stdout.write(text)
        return 0
    info = {"map": args.owl, "out": args.out, **summary(text)}
    if _wants_json(args):
        print(dumps(info))
    else:
        print(f"{args.out}: world {info['world']!r} with {info['entities']} entities and "
              f"{info['regions']} regions ({info['storage_regions']} storage places)")
    return 0


def _add_import_map(sub: Any) -> None:
    p = sub.add_parser("import-map", help=cmd_import_map.__doc__)
    _add_format(p)
    p.add_argument("owl", metavar="OWL", help="the semantic map (RDF/XML, Turtle or N-Triples)")
    p.add_argument("--out", help="the world file to write (default: standard output)")
    p.add_argument("--name", help="the world's name (default: the output file's stem)")
    p.set_defaults(func=cmd_import_map)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``kb-expect``."""
    parser = Parser(
        prog="kb-expect",
        description="Knowledge-based expectations: notice when a situation is unusual.")
    parser.add_argument("--version", action="version", version=f"kb-expect {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="on an internal error, print the traceback too")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    p = sub.add_parser("sources", help=cmd_sources.__doc__)
    _add_format(p)
    p.set_defaults(func=cmd_sources)
    for name, func, extra in (("expectations", cmd_expectations, None),
                              ("check", cmd_check, None), ("replay", cmd_replay, "replay")):
        p = sub.add_parser(name, help=func.__doc__)
        _add_format(p)
        p.add_argument("world", metavar="WORLD", help="the world file (YAML or JSON)")
        if extra == "replay":
            p.add_argument("events", metavar="EVENTS", help="the event stream (JSON Lines)")
            p.add_argument("--out", help="also write normality.csv, normality.png and "
                                         "tree_final.json into this folder")
            p.add_argument("--period", type=float, default=0.0,
                           help="validate when this many seconds of stream time have passed "
                                "since the last validation (0: after every line; a line with "
                                "only t always validates)")
            p.add_argument("--db", help="the history database (default: DIR/history.sqlite "
                                        "with --out, else in memory)")
            p.add_argument("--resume", action="store_true",
                           help="continue the latest run of this world in the database")
            p.add_argument("--alert", action="append", metavar="PATH=BELOW[:CLEAR]",
                           help="raise an alert when the node at PATH (names from the root "
                                "joined by '/', e.g. situation/geometry) falls below BELOW, "
                                "and clear it above CLEAR (default BELOW + 0.1); repeatable")
        p.add_argument("--source", action="append", metavar="NAME",
                       help="use this source (repeatable; default: every available one)")
        p.add_argument("--mesh-root", action="append", metavar="DIR",
                       help="another folder mesh files may come from")
        p.set_defaults(func=func)
    _add_project(sub)
    _add_import_map(sub)
    for register in _EXTRA_COMMANDS:
        register(sub)
    return parser


_EXTRA_COMMANDS: list[Callable[[Any], None]] = []
"""Functions that add sub-commands; filled by the modules that implement them."""


class Terminated(BaseException):
    """Raised in the main thread by SIGTERM or SIGHUP while :func:`main` runs.

    A ``BaseException``, like :class:`KeyboardInterrupt` (which SIGINT raises), so that no
    ``except Exception`` on the way swallows it, while every ``with`` block and ``finally``
    clause on the way out still runs. ``status`` is the shell's convention, 128 + the
    signal's number.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(f"terminated by {signal.Signals(signum).name}")
        self.status = 128 + signum


def _terminate(signum: int, frame: FrameType | None) -> None:
    raise Terminated(signum)


_TERMINATING = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGHUP")
                     if hasattr(signal, name))


@contextlib.contextmanager
def _signals_raise() -> Iterator[None]:
    """SIGTERM and SIGHUP raise :class:`Terminated` in the main thread for the block (the
    handlers before are restored after it). SIGINT keeps Python's own handler, which
    raises :class:`KeyboardInterrupt` (and stays ignored when the shell started the
    command with SIGINT ignored, as for a background job). From another thread, where
    Python cannot install handlers, nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = {s: signal.signal(s, _terminate) for s in _TERMINATING}
    try:
        yield
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)


def _end_children(grace: float = 2.0) -> None:
    """End every multiprocessing child of this process still running (SIGTERM, then
    SIGKILL after ``grace`` seconds): the worker of a projection source's projector, say,
    when the command is interrupted. The commands end their own workers on the way out;
    this is the last net under them."""
    mp = sys.modules.get("multiprocessing")
    if mp is None:
        return
    import time

    children = mp.active_children()
    for child in children:
        child.terminate()
    deadline = time.monotonic() + grace
    for child in children:
        child.join(max(0.0, deadline - time.monotonic()))
        if child.is_alive():
            child.kill()
            child.join(1.0)
    # A process pool whose worker was ended notices it on its manager thread, which then
    # closes the pool's wake-up pipe. Python 3.11's exit hook for process pools writes to
    # that pipe without the pool's lock: if the two race, the exit prints "Exception
    # ignored ... Bad file descriptor" with a traceback. Let the manager threads finish
    # first (they end within moments of their workers).
    pools = sys.modules.get("concurrent.futures.process")
    for thread in list(getattr(pools, "_threads_wakeups", {}).keys()):
        thread.join(max(0.5, deadline - time.monotonic()))


def _interrupted_by(exc: BaseException) -> BaseException | None:
    """The interruption that ``exc`` was raised while handling, if any: a
    :class:`Terminated`, :class:`KeyboardInterrupt` or :class:`BrokenPipeError` in its
    chain of causes and contexts. Clean-up code that fails while a signal or a closed pipe
    unwinds the command is a consequence of the interruption (a bug of its own, to be
    fixed there, which ``--debug`` shows), and the command still ends as the interruption
    says."""
    seen: set[int] = set()
    link = exc.__cause__ or exc.__context__
    while link is not None and id(link) not in seen:
        if isinstance(link, (Terminated, KeyboardInterrupt, BrokenPipeError)):
            return link
        seen.add(id(link))
        link = link.__cause__ or link.__context__
    return None


def _internal(exc: BaseException, debug: bool) -> int:
    """Report a bug: the traceback with ``--debug``, then one line; status 1."""
    if debug:
        traceback.print_exception(exc, file=sys.stderr)
    print(f"error: internal: {type(exc).__name__}: {_one_line(str(exc), _SHOWN)}",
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
        with _signals_raise():
            try:
                parser = build_parser()
                args = parser.parse_args(args_list)
                debug = bool(getattr(args, "debug", debug))
                if getattr(args, "func", None) is None:
                    parser.print_help(sys.stderr)
                    return 2
                return int(args.func(args))
            except (KeyboardInterrupt, Terminated):
                _end_children()
                raise
    except KeyboardInterrupt:
        return 130
    except Terminated as exc:
        return exc.status
    except KbExpectError as exc:
        render = getattr(exc, "render", None)
        print(f"error: {_one_line(render() if render else str(exc))}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        _quiet_stdout()
        return 0
    except Exception as exc:  # the last guard: a bug is one line, never a traceback
        cause = _interrupted_by(exc)
        if cause is None:
            return _internal(exc, debug)
        if debug:
            traceback.print_exception(exc, file=sys.stderr)
        if isinstance(cause, BrokenPipeError):
            _quiet_stdout()
            return 0
        _end_children()
        return cause.status if isinstance(cause, Terminated) else 130
