"""Plant each bug that issue 13 says the tests missed, one at a time, in the workspace
(``mutation/work/``, see ``workspace.py``), and check that the strengthened test fails.

Each bug is a text replacement in one module of the copy; its test selection must fail
with it and pass without it. The checkout is never touched. Run::

    .venv/bin/python mutation/workspace.py && nice -n 19 .venv/bin/python mutation/planted.py
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass

from workspace import WORK


@dataclass(frozen=True)
class Bug:
    name: str
    path: str          # in the workspace
    old: str
    new: str
    tests: tuple[str, ...]


NP = "tests/sources/naive_physics/"
BUGS = [
    Bug("supported() crashes (its leaf turns unknown)",
        "kb_expect/sources/naive_physics/rules.py",
        '    s = a.support(id)\n    if not s.carriers:',
        '    s = a.support(id)\n    raise RuntimeError("planted")\n    if not s.carriers:',
        (NP + "test_naive_physics.py", "-k", "bridge")),
    Bug("each carrier bears the whole load",
        "kb_expect/sources/naive_physics/analysis.py",
        "        return load.mass * fractions[i], centres[i]",
        "        return load.mass, centres[i]",
        (NP + "test_naive_physics.py", "-k", "bridge")),
    Bug("the lever rule's fractions swapped",
        "kb_expect/sources/naive_physics/support.py",
        "        return [1.0 - t, t]",
        "        return [t, 1.0 - t]",
        (NP + "test_naive_physics.py", "-k", "bridge")),
    Bug("stop: leave 0.2 -> 0.05",
        "kb_expect/sources/human_activity/stops.py",
        "    leave: float = 0.2\n", "    leave: float = 0.05\n",
        ("tests/sources/human_activity/test_stops.py",)),
    Bug("stop: leave 0.2 -> 0.3",
        "kb_expect/sources/human_activity/stops.py",
        "    leave: float = 0.2\n", "    leave: float = 0.3\n",
        ("tests/sources/human_activity/test_stops.py",)),
    Bug("stop: an excursion of exactly `leave` is still jitter (< becomes <=)",
        "kb_expect/sources/human_activity/stops.py",
        "if t - self._out_since < p.leave:", "if t - self._out_since <= p.leave:",
        ("tests/sources/human_activity/test_stops.py",)),
    Bug("pvalue: no tie slack",
        "kb_expect/expectations/probabilistic.py",
        "tie = p * (1.0 + 1e-12)", "tie = p",
        ("tests/core/test_expectations.py",)),
    Bug("pvalue: a slack too wide (1e-6)",
        "kb_expect/expectations/probabilistic.py",
        "tie = p * (1.0 + 1e-12)", "tie = p * (1.0 + 1e-6)",
        ("tests/core/test_expectations.py",)),
    Bug("clip returns nothing",
        "kb_expect/sources/naive_physics/support.py",
        "    return list(dict.fromkeys(out))  # drop repeats, keep the order",
        "    return []",
        (NP + "test_support.py", "-k", "lies_in_both or covers_exactly or closed_form")),
    Bug("clip keeps only the subject's corners inside (no crossing points)",
        "kb_expect/sources/naive_physics/support.py",
        "            if (sp >= 0) != (sq >= 0) and m > 1:",
        "            if False:",
        (NP + "test_support.py", "-k", "lies_in_both or covers_exactly or closed_form")),
    Bug("clip stops after the first window edge",
        "kb_expect/sources/naive_physics/support.py",
        "        out = kept\n",
        "        out = kept\n        break\n",
        (NP + "test_support.py", "-k", "lies_in_both or covers_exactly or closed_form")),
]


def run(tests: tuple[str, ...]) -> int:
    cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *tests]
    return subprocess.run(cmd, cwd=WORK, capture_output=True, text=True).returncode


def main() -> int:
    bad = 0
    for bug in BUGS:
        path = WORK / bug.path
        text = path.read_text("utf-8")
        if text.count(bug.old) != 1:
            print(f"?? {bug.name}: the text to replace is not there once")
            bad += 1
            continue
        clean = run(bug.tests)
        path.write_text(text.replace(bug.old, bug.new), encoding="utf-8")
        try:
            planted = run(bug.tests)
        finally:
            path.write_text(text, encoding="utf-8")
        ok = clean == 0 and planted == 1
        bad += not ok
        print(f"{'caught' if ok else 'MISSED'}: {bug.name} (clean exit {clean}, "
              f"with the bug {planted}) [{' '.join(bug.tests)}]", flush=True)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
