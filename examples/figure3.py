"""The normality tree of the paper's Figure 3, built and printed with kb-expect.

Two categories under the situation: *objects* (the table has not moved, the cup is on the
table: both logical and met) and *human* (two probabilistic expectations about the person,
whose observed outcomes were given probabilities 0.92 and 0.85). Mean everywhere: human
0.885, overall 0.9425, printed 0.89 and 0.94. The paper's figure shows 0.95 for the
root: it rounded the human category to 0.89 first, and mean(1, 0.89) = 0.945 rounds up.

Run: ``python examples/figure3.py [--format text|json|dot]``
"""

from __future__ import annotations

import argparse

from kb_expect import (
    ExpectationCategory,
    LogicalExpectation,
    ProbabilisticExpectation,
    check_report,
    render_dot,
    render_text,
)
from kb_expect.tree.display import dumps


def figure3() -> ExpectationCategory:
    """The category tree of Figure 3."""
    return ExpectationCategory("situation", [
        ExpectationCategory("objects", [
            LogicalExpectation("paper:table_not_moved", "the table has not moved",
                               subjects=["table"], holds=True),
            LogicalExpectation("paper:cup_on_table", "the cup is on the table",
                               subjects=["cup", "table"], holds=True),
        ]),
        ExpectationCategory("human", [
            ProbabilisticExpectation("paper:next_location", "the person goes to the cupboard next",
                                     subjects=["person"],
                                     distribution={"cupboard": 0.92, "fridge": 0.08},
                                     observed="cupboard"),
            ProbabilisticExpectation("paper:activity", "the person is preparing breakfast",
                                     subjects=["person"],
                                     distribution={"prepare_breakfast": 0.85, "clean": 0.15},
                                     observed="prepare_breakfast"),
        ]),
    ])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--format", choices=("text", "json", "dot"), default="text")
    args = parser.parse_args()
    tree = figure3().validate(scene=None, t=0.0)
    if args.format == "json":
        print(dumps(check_report("figure3", 0.0, tree)))
    elif args.format == "dot":
        print(render_dot(tree), end="")
    else:
        print(render_text(tree))


if __name__ == "__main__":
    main()
