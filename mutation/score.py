"""Tally mutmut's results per module: total, killed, survived, and the rest.

Run from ``mutation/work/`` after ``mutmut run`` (see README.md)::

    ../../.venv/bin/python ../score.py            # the table
    ../../.venv/bin/python ../score.py --survivors  # and each survivor's name
    ../../.venv/bin/python ../score.py --before ../results/survivors-before.txt

``--before`` reads the survivors of an earlier full run (``--survivors`` output): a mutant
not run this time ("not checked") counts as that run found it, killed unless listed. So a
run of only the earlier survivors, with new tests, gives the whole table again.

Mutants listed in ``equivalent.txt`` (one name a line, ``#`` comments) are counted as
equivalent, not as survivors: each is explained in README.md. The score is
killed / (total − equivalent), and the raw score killed / total; timeouts count as killed
(the mutant hangs a test), mutants that no selected test reaches ("no tests") as survivors.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from collections import Counter, defaultdict
from pathlib import Path

HERE = Path(__file__).resolve().parent
MUTMUT = Path(sys.executable).with_name("mutmut")
KILLED = {"killed", "timeout"}
SURVIVED = {"survived", "no tests"}  # "no tests": no selected test reaches the mutant


def module_of(name: str) -> str:
    """``kb_expect.tree.nodes.x_combine__mutmut_3`` → ``kb_expect.tree.nodes``."""
    return re.split(r"\.x[_ǁ]", name, maxsplit=1)[0]


def results() -> dict[str, str]:
    out = subprocess.run([str(MUTMUT), "results", "--all", "true"], capture_output=True,
                         text=True, check=True).stdout
    found = {}
    for line in out.splitlines():
        name, sep, status = line.strip().rpartition(": ")
        if sep:
            found[name] = status
    return found


def equivalent() -> set[str]:
    path = HERE / "equivalent.txt"
    if not path.exists():
        return set()
    return {line.split("#")[0].strip() for line in path.read_text("utf-8").splitlines()
            if line.split("#")[0].strip()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--survivors", action="store_true", help="list each survivor")
    parser.add_argument("--before", type=Path, help="survivors of an earlier full run")
    args = parser.parse_args()
    status = results()
    if args.before is not None:
        earlier = {line.split()[0]: ("no tests" if "(no tests)" in line else "survived")
                   for line in args.before.read_text("utf-8").splitlines() if line.strip()}
        status = {name: (earlier.get(name, "killed") if s == "not checked" else s)
                  for name, s in status.items()}
    same = equivalent()
    table: dict[str, Counter[str]] = defaultdict(Counter)
    for name, s in status.items():
        kind = "equivalent" if name in same and s in SURVIVED else \
            "killed" if s in KILLED else "survived" if s in SURVIVED else s
        table[module_of(name)][kind] += 1
    cols = ["total", "killed", "survived", "equivalent", "other"]
    print(f"{'module':48} " + " ".join(f"{c:>10}" for c in cols) + "   raw score      score")
    for module in sorted(table):
        c = table[module]
        other = sum(v for k, v in c.items() if k not in ("killed", "survived", "equivalent"))
        total = sum(c.values())
        judged = total - c["equivalent"] - other
        score = f"{100 * c['killed'] / judged:6.1f} %" if judged else "     -"
        raw = f"{100 * c['killed'] / total:6.1f} %"  # killed / total, equivalents included
        print(f"{module:48} " + " ".join(f"{v:>10}" for v in (
            total, c["killed"], c["survived"], c["equivalent"], other)) + f"    {raw}   {score}")
    if args.survivors:
        for name, s in sorted(status.items()):
            if s in SURVIVED and name not in same:
                print(name, "" if s == "survived" else f"({s})")
    others = Counter(s for s in status.values()
                     if s not in KILLED and s not in SURVIVED)
    if others:
        print("not killed or survived:", dict(others))


if __name__ == "__main__":
    main()
