"""``kb-expect convert-bag BAG --world WORLD --topics MAP.yaml [--out EVENTS.jsonl]``: a ROS
bag as a SPEC §3 events file (:func:`kb_expect.io.bag.convert`).

The events go to standard output, one JSON line each, or with ``--out`` into that file,
which is written whole or not at all: the lines go to a temporary file beside it, renamed
into place once the whole bag has converted, so a bag refused halfway (a truncated file, a
frame that never connects) leaves no partial events file. With ``--out``, the command
prints a summary: ``{"bag": ..., "out": ..., "events": N}`` (``--format json``), or a line
of text.

A bag the conversion refuses is exit status 2 and one line
``error: <bag>: <topic> message <i>: <what is wrong>``; a problem of the topic map names
its file, line and field (``error: map.yaml:7: topics./tf.entities.cup_9: unknown entity
'cup_9': not in the world``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from kb_expect.plugins.commands import add_format, wants_json

__all__ = ["add_convert_bag", "run_convert_bag", "dumps_event"]


def dumps_event(event: dict[str, Any]) -> str:
    """One event as its JSON line (without the line break), as the bundled events files
    write theirs.

    >>> dumps_event({"t": 0.5, "seen": ["cup_1"]})
    '{"t": 0.5, "seen": ["cup_1"]}'
    """
    return json.dumps(event, allow_nan=False)


def run_convert_bag(args: argparse.Namespace) -> int:
    """Convert a ROS 1 or ROS 2 bag (sqlite3 or MCAP) into SPEC §3 events."""
    from kb_expect.base.files import output_file
    from kb_expect.io.bag import check_bag, convert
    from kb_expect.io.topics import read_topic_map
    from kb_expect.io.world import load_world
    from kb_expect.runtime.session import world_file

    bag = check_bag(args.bag)
    out = output_file(args.out, "--out") if args.out is not None else None
    topics = read_topic_map(args.topics)
    scene = load_world(world_file(args.world),
                       mesh_roots=[Path(p) for p in args.mesh_root or ()])
    if out is None:
        write = sys.stdout.write
        for event in convert(bag, scene, topics):
            write(dumps_event(event) + "\n")
        sys.stdout.flush()
        return 0
    folder = out.parent if str(out.parent) else Path(".")
    fd, tmp_name = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=folder)
    tmp = Path(tmp_name)
    count = 0
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            for event in convert(bag, scene, topics):
                f.write(dumps_event(event) + "\n")
                count += 1
        tmp.replace(out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    if wants_json(args):
        print(json.dumps({"bag": str(bag), "out": str(out), "events": count}))
    else:
        print(f"{bag}: {count} events written to {out}")
    return 0


def add_convert_bag(sub: Any) -> None:
    """``kb-expect convert-bag BAG --world WORLD --topics MAP.yaml [--out EVENTS.jsonl]``."""
    p = sub.add_parser("convert-bag", help=run_convert_bag.__doc__)
    add_format(p)
    p.add_argument("bag", metavar="BAG",
                   help="a ROS 2 bag folder (sqlite3 or MCAP), a .db3 or .mcap file, or a "
                        "ROS 1 .bag file")
    p.add_argument("--world", required=True, metavar="WORLD",
                   help="the world file (YAML or JSON) or a bundled world's name: the ids "
                        "the events are checked against")
    p.add_argument("--topics", required=True, metavar="MAP.yaml",
                   help="the topic map: which topic carries what (kb_expect.io.topics)")
    p.add_argument("--out", metavar="EVENTS.jsonl",
                   help="write the events into this file (default: standard output)")
    p.add_argument("--mesh-root", action="append", metavar="DIR",
                   help="another folder mesh files may come from")
    p.set_defaults(func=run_convert_bag)
