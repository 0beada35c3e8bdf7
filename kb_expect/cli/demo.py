"""``kb-expect demo NAME [--out DIR] [--seed K]``: one of the paper's scenarios, simulated
and replayed (SPEC §5; :func:`kb_expect.scenarios.run.run_demo`).

``NAME``'s choices are the installed scenarios (the ``kb_expect.scenarios`` entry-point
group, read from the metadata alone when the parser is built: no scenario module is
imported for ``--help``), so an unknown name is a usage error (status 2, one line). The
default folder is ``out/NAME``. On a terminal a progress bar shows the simulation, then
the replay, on standard error; the wall time goes to standard error at the end, never into
a file. ``--format json`` prints ``summary.json``; text prints a few lines: where the files
are, the moments, and the normality at each and at the end.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from kb_expect.plugins.commands import add_format, wants_json

__all__ = ["add_demo", "run_demo_command", "summary_text"]


def summary_text(summary: dict[str, Any], out: str) -> str:
    """The text output of ``kb-expect demo``: a few readable lines.

    >>> print(summary_text({"scenario": "tiny", "seed": 0, "title": "A tiny demo",
    ...     "sources": ["geometry"], "moments": {"bump": 1.5}, "validations": 3,
    ...     "events": 9, "at_moments": {"bump": {"normality": 0.5, "paper": 0.25}},
    ...     "final": {"normality": 0.75, "paper": None}, "frames": ["bump"]}, "out/tiny"))
    tiny (seed 0): A tiny demo
      out/tiny: 9 events, 3 validations (sources: geometry); figure.png, 1 frame
      bump at t = 1.5 s: normality 0.500, paper 0.250
      final: normality 0.750, paper unknown
    """
    def value(x: float | None) -> str:
        return "unknown" if x is None else f"{x:.3f}"

    frames = len(summary.get("frames", ()))
    lines = [f"{summary['scenario']} (seed {summary['seed']}): {summary.get('title', '')}",
             f"  {out}: {summary.get('events', 0)} events, {summary.get('validations', 0)} "
             f"validations (sources: {', '.join(summary['sources']) or 'none'}); figure.png, "
             f"{frames} frame{'' if frames == 1 else 's'}"]
    at = summary.get("at_moments", {})
    for name, t in summary["moments"].items():
        v = at.get(name, {})
        lines.append(f"  {name} at t = {t:g} s: normality {value(v.get('normality'))}, "
                     f"paper {value(v.get('paper'))}")
    for name, run in summary.get("runs", {}).items():
        m = run["mean"]
        lines.append(f"  run {name}: mean normality {value(m['normality'])}, "
                     f"paper {value(m['paper'])}")
    final = summary.get("final", {})
    lines.append(f"  final: normality {value(final.get('normality'))}, "
                 f"paper {value(final.get('paper'))}")
    return "\n".join(lines)


def run_demo_command(args: argparse.Namespace) -> int:
    """Simulate one of the paper's scenarios, replay it, and write the demo's files."""
    from kb_expect.scenarios.registry import load_scenario
    from kb_expect.scenarios.run import check_seed, run_demo
    from kb_expect.tree.display import dumps

    seed = check_seed(args.seed)
    out = args.out if args.out is not None else f"out/{args.name}"
    result = run_demo(load_scenario(args.name), out, seed)
    print(dumps(result.summary) if wants_json(args) else summary_text(result.summary, out))
    e = result.elapsed
    print(f"kb-expect demo {args.name}: {e['total']:.1f} s (simulation {e['simulate']:.1f} s, "
          f"replay {e['replay']:.1f} s, outputs {e['outputs']:.1f} s)", file=sys.stderr)
    return 0


def add_demo(sub: Any) -> None:
    """``kb-expect demo NAME``."""
    from kb_expect.scenarios.registry import scenario_names

    p = sub.add_parser("demo", help=run_demo_command.__doc__)
    add_format(p)
    p.add_argument("name", metavar="NAME", choices=scenario_names(),
                   help="the scenario: " + (", ".join(scenario_names()) or "none installed"))
    p.add_argument("--out", metavar="DIR",
                   help="the folder to write into (default: out/NAME)")
    p.add_argument("--seed", type=int, default=0, metavar="K",
                   help="the simulation's seed (default 0): the same seed, the same files")
    p.set_defaults(func=run_demo_command)
