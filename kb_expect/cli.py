"""The ``kb-expect`` command line (SPEC §4).

Every command takes ``--format json|text``; text (a readable tree) is the default on a
terminal and JSON the default when the output is piped. Bad input exits with status 2 and
one line ``error: <file>[:<line>]: <what is wrong>`` on stderr; status 1 means a bug.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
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


def _sources(args: argparse.Namespace) -> list[Any]:
    """Instances of the sources named with ``--source`` (default: every available one)."""
    registry = SourceRegistry()
    names = args.source or registry.available()
    return [registry.create(n) for n in dict.fromkeys(names)]


def _scene(args: argparse.Namespace) -> Any:
    from .world import load_world

    return load_world(args.world, mesh_roots=[Path(p) for p in args.mesh_root or ()])


def cmd_expectations(args: argparse.Namespace) -> int:
    """Print the expectations the sources generate for the world, unvalidated."""
    from .monitor import Monitor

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
    from .display import check_report, format_normality, render_text
    from .monitor import Monitor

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
    from .replay import replay

    return replay(args, json_lines=_wants_json(args) or args.format is None)


_PROJECT_OPTIONS = {"samples": "--samples", "horizon": "--horizon", "seed": "--seed",
                    "moved_distance": "--moved-distance", "moved_angle": "--moved-angle",
                    "position_noise": "--position-noise", "yaw_noise": "--yaw-noise"}


def cmd_project(args: argparse.Namespace) -> int:
    """Offline physics projection of each world: what will move."""
    import math

    from .checks import check_number
    from .errors import InputError
    from .sources.projection.command import run_projection
    from .sources.projection.config import ProjectionConfig

    if args.jobs < 1:
        raise InputError(f"must be at least 1, got {args.jobs}", field="--jobs")
    values: dict[str, Any] = {"samples": args.samples, "horizon": args.horizon,
                              "seed": args.seed}
    for name, degrees in (("moved_distance", False), ("moved_angle", True),
                          ("position_noise", False), ("yaw_noise", True)):
        value = getattr(args, name)
        if value is not None:
            check_number(value, _PROJECT_OPTIONS[name], minimum=0.0)  # as the user wrote it
            values[name] = math.radians(value) if degrees else value
    try:
        config = ProjectionConfig(**values)
    except InputError as exc:
        raise InputError(exc.message,
                         field=_PROJECT_OPTIONS.get(exc.field or "", exc.field)) from None
    return run_projection(args.worlds, config, jobs=args.jobs,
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
                   help="worker processes (default 1); the output does not depend on it")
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
    from .semantic_map import import_map, summary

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
    parser = argparse.ArgumentParser(
        prog="kb-expect",
        description="Knowledge-based expectations: notice when a situation is unusual.")
    parser.add_argument("--version", action="version", version=f"kb-expect {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    p = sub.add_parser("sources", help=cmd_sources.__doc__)
    _add_format(p)
    p.set_defaults(func=cmd_sources)
    for name, func, extra in (("expectations", cmd_expectations, None),
                              ("check", cmd_check, None), ("replay", cmd_replay, "replay")):
        p = sub.add_parser(name, help=func.__doc__)
        _add_format(p)
        p.add_argument("world", help="the world file (YAML or JSON)")
        if extra == "replay":
            p.add_argument("events", help="the event stream (JSON Lines)")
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
