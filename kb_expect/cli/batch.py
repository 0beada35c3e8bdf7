"""``kb-expect batch check|replay INPUTS...``: many worlds (or world + log pairs) at once.

The command line of :func:`kb_expect.fleet.run.run_batch` (read it for the outputs and
``--resume``; :mod:`kb_expect.fleet.inputs` for what an INPUT may be and the manifest's
format; :mod:`kb_expect.fleet.batch` for the result line)::

    kb-expect batch check worlds/ --source geometry --out report/
    kb-expect batch replay runs.jsonl --executor ray --address auto --period 0.5
    kb-expect batch replay 'runs/*.yaml' --topics robot_topics.yaml
    kb-expect batch check 'fleet/**/*.yaml' --resume report/

``--executor process`` (the default) runs ``--jobs`` worker processes here;
``--executor ray`` runs Ray tasks on a local Ray (``--jobs`` processors) or, with
``--address``, on a running cluster. Both write the same bytes for the same inputs.

A replay's log may be a ROS bag (a manifest line's ``events``, or the bag next to a world:
:mod:`kb_expect.fleet.inputs`); a bag is read with its topic map, the manifest line's
``topics`` or else ``--topics MAP.yaml``, the map of every bag that has none of its own.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from kb_expect.cli.options import add_sources
from kb_expect.plugins.commands import add_executor

__all__ = ["add_batch", "run_batch_command"]


def run_batch_command(args: argparse.Namespace) -> int:
    """Check or replay many worlds at once: one JSON line each, a CSV summary and a plot."""
    from kb_expect.errors import InputError
    from kb_expect.fleet.run import run_batch

    if args.jobs < 1:
        raise InputError(f"must be at least 1, got {args.jobs}", field="--jobs")
    return run_batch(args.kind, args.inputs, executor=args.executor, jobs=args.jobs,
                     address=args.address, out=args.out, resume=args.resume,
                     sources=args.source or None, period=getattr(args, "period", 0.0),
                     mesh_roots=args.mesh_root or (), topics=getattr(args, "topics", None),
                     stdout=sys.stdout, stderr=sys.stderr)


def add_batch(sub: Any) -> None:
    """``kb-expect batch check|replay INPUTS...``."""
    p = sub.add_parser("batch", help=run_batch_command.__doc__)
    kinds = p.add_subparsers(dest="kind", metavar="check|replay", parser_class=type(p))
    kinds.required = True
    for kind, text in (("check", "generate and validate each world once"),
                       ("replay", "replay each world's log through the monitor")):
        k = kinds.add_parser(kind, help=text)
        k.add_argument("inputs", nargs="+", metavar="INPUT",
                       help="world files, folders of them, glob patterns, or manifests "
                            "(*.jsonl: one {\"world\", \"events\", \"topics\", \"id\"} "
                            "object a line; 'topics': a bag's topic map file)")
        add_executor(k)
        k.add_argument("--jobs", type=int, default=1,
                       help="worker processes, or a local Ray's processors (default 1)")
        k.add_argument("--out", metavar="DIR",
                       help="write results.jsonl, summary.csv and distribution.png here "
                            "(default: the JSON lines on standard output)")
        k.add_argument("--resume", metavar="DIR",
                       help="continue the batch whose DIR/results.jsonl was cut short: "
                            "skip the inputs already in it, append the rest")
        if kind == "replay":
            k.add_argument("--period", type=float, default=0.0,
                           help="validate when this many seconds of stream time have "
                                "passed since the last validation (0: after every line)")
            k.add_argument("--topics", metavar="MAP.yaml",
                           help="the topic map (kb_expect.io.topics) of every bag input "
                                "that has none of its own in its manifest line")
        add_sources(k)
        k.set_defaults(func=run_batch_command)
