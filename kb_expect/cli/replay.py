"""``kb-expect replay WORLD EVENTS``: the command line of
:func:`kb_expect.runtime.replay.replay`.

``EVENTS`` may be a ROS bag instead of an events file (told by its form:
:func:`kb_expect.io.bag.is_bag`), with its topic map: ``kb-expect replay WORLD BAG --topics
MAP.yaml``.

This module turns the options into the library function's parameters (``--alert`` texts
into :class:`~kb_expect.runtime.alerts.AlertRule` values, ``--format`` into the line's
form) and checks the cheap ones first, so that a wrong ``--period``, a missing events file
or a bad ``--alert`` is reported before the world is loaded and the sources are made.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from kb_expect.cli.options import add_sources, add_world, open_session
from kb_expect.errors import InputError
from kb_expect.plugins.commands import add_format, wants_json

if TYPE_CHECKING:
    from kb_expect.runtime.alerts import AlertRule
    from kb_expect.runtime.monitor import Snapshot

__all__ = ["add_replay", "run_replay", "parse_alert", "text_line"]


def parse_alert(text: str) -> AlertRule:
    """An alert rule from ``PATH=BELOW[:CLEAR]`` (``situation/geometry=0.5:0.7``).

    CLEAR defaults to BELOW + :attr:`~kb_expect.runtime.alerts.AlertRule.CLEAR_MARGIN`
    (0.1), at most 1; both are rounded to :attr:`~kb_expect.base.tolerances.Tolerances.ndigits`
    decimals.

    >>> parse_alert("situation=0.6")
    AlertRule(path=('situation',), below=0.6, clear_above=0.7)
    >>> parse_alert("situation")
    Traceback (most recent call last):
    ...
    kb_expect.errors.InputError: --alert: expected PATH=BELOW[:CLEAR] with 0 <= BELOW <= \
CLEAR <= 1, got 'situation'
    """
    from kb_expect.base.tolerances import DEFAULT_TOLERANCES
    from kb_expect.runtime.alerts import AlertRule

    path, sep, values = text.partition("=")
    below_text, _, clear_text = values.partition(":")
    try:
        below = float(below_text)
        clear = (float(clear_text) if clear_text
                 else min(1.0, below + AlertRule.CLEAR_MARGIN))
    except ValueError:
        below = clear = float("nan")
    names = tuple(p for p in path.split("/") if p)
    digits = DEFAULT_TOLERANCES.ndigits  # 0.7 + 0.1 is 0.8, not 0.7999999999999999
    try:
        if not sep or not names:
            raise InputError("no path")
        return AlertRule(names, round(below, digits), round(clear, digits))  # checks them
    except InputError:
        raise InputError(f"expected PATH=BELOW[:CLEAR] with 0 <= BELOW <= CLEAR <= 1, got "
                         f"{text!r}", field="--alert") from None


def text_line(snap: Snapshot) -> str:
    """A validation's line with ``--format text``: time, normality, number of violations."""
    from kb_expect.tree.display import format_normality

    return (f"t={snap.t:g}  normality={format_normality(snap.normality)}  "
            f"violations={len(snap.violations)}")


def run_replay(args: argparse.Namespace) -> int:
    """Feed the events through the monitor; print one JSON line a validation."""
    from kb_expect.io.topics import read_topic_map
    from kb_expect.runtime.replay import check_period, json_line, replay, replay_input

    period = check_period(args.period)
    events = replay_input(args.events)  # before the world is loaded: a wrong path fails fast
    rules = tuple(parse_alert(a) for a in args.alert or ())
    topics = read_topic_map(args.topics) if args.topics is not None else None
    # JSON lines unless text is asked for: a replay's lines are for programs
    render = json_line if wants_json(args) or args.format is None else text_line
    with open_session(args, alerts=rules) as session:
        replay(session, events, period=period, out=args.out, db=args.db, resume=args.resume,
               world=str(args.world), render=render, topics=topics)
    return 0


def add_replay(sub: Any) -> None:
    """``kb-expect replay WORLD EVENTS``."""
    p = sub.add_parser("replay", help=run_replay.__doc__)
    add_format(p)
    add_world(p)
    p.add_argument("events", metavar="EVENTS",
                   help="the event stream (JSON Lines), or a ROS bag: a ROS 2 bag folder, "
                        "a .db3 or .mcap file, a ROS 1 .bag file (with --topics)")
    p.add_argument("--topics", metavar="MAP.yaml",
                   help="for a bag: the topic map, which topic carries what "
                        "(kb_expect.io.topics)")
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
    add_sources(p)
    p.set_defaults(func=run_replay)
