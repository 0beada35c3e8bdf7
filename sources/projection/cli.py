"""``kb-expect project WORLD...``: the projection source's command, plugged into
``kb-expect`` through the entry-point group ``kb_expect.commands``
(:mod:`kb_expect.plugins.commands`)::

    [project.entry-points."kb_expect.commands"]
    project = "kb_expect.sources.projection.cli:add_commands"

This module holds the command's options and their checks (degrees turned into radians,
each bound named in the user's unit); :func:`~kb_expect.sources.projection.command.run_projection`
does the work. ``kb-expect`` imports this module whenever it builds its parser, so it
imports nothing heavy: PyBullet and the projection's modules come in when the command runs.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from kb_expect.errors import InputError
from kb_expect.plugins.commands import CommandSet, add_executor, add_format, wants_json

__all__ = ["add_commands", "run_project", "OPTIONS"]

OPTIONS = {"samples": "--samples", "horizon": "--horizon", "seed": "--seed",
           "moved_distance": "--moved-distance", "moved_angle": "--moved-angle",
           "position_noise": "--position-noise", "yaw_noise": "--yaw-noise"}
"""The command-line option of each :class:`ProjectionConfig` field it sets, so that an
error about a field names the option the user wrote."""


def _world_args(worlds: list[str]) -> list[str]:
    """Each WORLD as given, except a bundled world's name, which becomes its file (a world
    that is neither stays as given, for its error line to name it)."""
    from pathlib import Path

    from kb_expect.runtime.session import world_file

    return [text if world_file(text) == Path(text) else str(world_file(text))
            for text in worlds]


def run_project(args: argparse.Namespace) -> int:
    """Offline physics projection of each world: what will move."""
    from kb_expect.base.checks import check_number
    from kb_expect.base.limits import limits

    from .command import run_projection
    from .config import ProjectionConfig, check_at_most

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
            option = OPTIONS[name]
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
                         field=OPTIONS.get(exc.field or "", exc.field)) from None
    return run_projection(_world_args(args.worlds), config, jobs=args.jobs, budget=budget,
                          mesh_roots=args.mesh_root or (), json_lines=wants_json(args),
                          out=sys.stdout, err=sys.stderr, executor=args.executor,
                          address=args.address, resume=args.resume)


def add_commands(commands: CommandSet) -> None:
    """The entry point: add ``project`` and its options to ``kb-expect``."""
    p = commands.add_parser("project", help=run_project.__doc__)
    add_format(p)
    p.add_argument("worlds", nargs="+", metavar="WORLD",
                   help="world files (YAML or JSON), or names of bundled worlds")
    p.add_argument("--horizon", type=float, default=2.0,
                   help="simulated seconds per rollout (default 2.0)")
    p.add_argument("--samples", type=int, default=16,
                   help="noisy rollouts per world (default 16)")
    p.add_argument("--seed", type=int, default=0, help="seed of the pose noise (default 0)")
    p.add_argument("--jobs", type=int, default=1,
                   help="worker processes, or a local Ray's processors (default 1; at most "
                        "4 processes per processor are started); the output does not "
                        "depend on it")
    p.add_argument("--budget", type=float, metavar="S",
                   help="wall-clock seconds one world may take before its worker is ended "
                        "and the world reported as an error, with --executor process "
                        "(default 120)")
    add_executor(p)
    p.add_argument("--resume", metavar="OUT",
                   help="continue an interrupted 'kb-expect project WORLD... > OUT' of the "
                        "same worlds: OUT's lines are kept (each checked against its "
                        "world; a half-written last line is dropped), the other worlds "
                        "projected and their lines appended to OUT, nothing on standard "
                        "output; OUT then holds what an uninterrupted run prints (a "
                        "missing OUT is started)")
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
    p.set_defaults(func=run_project)
