"""Print a fixed random sample of the not-yet-run mutants of some modules, for ``mutmut run``.

The machine this was first run on was shared and slow, so the big modules were sampled::

    ../../.venv/bin/mutmut run --max-children 1 $(../../.venv/bin/python ../sample.py \\
        kb_expect.tree.nodes=100 kb_expect.tree.pool=100)

Each ``module=k`` draws ``k`` of that module's unchecked mutants (all of them if fewer), with
a fixed seed, so the sample is the same on every run.
"""

from __future__ import annotations

import random
import sys

from score import module_of, results


def main(args: list[str]) -> None:
    status = results()
    rng = random.Random(13)
    for arg in args:
        module, _, k = arg.partition("=")
        todo = sorted(n for n, s in status.items()
                      if module_of(n) == module and s == "not checked")
        for name in rng.sample(todo, min(int(k), len(todo))):
            print(name)


if __name__ == "__main__":
    main(sys.argv[1:])
