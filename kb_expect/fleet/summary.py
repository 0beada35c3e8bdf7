"""The fleet at a glance: ``summary.csv`` and ``distribution.png`` of a batch's results.

A batch over thousands of runs is read for its few unusual ones. :func:`write_summary`
writes one CSV row per result line, sorted from the least normal run to the most (lowest
normality first; failed inputs, which have none, first of all), so the head of the table is
where to look. :func:`plot_distribution` draws the histogram of the fleet's final
normality (and, for a replay, of each run's lowest), with the failed inputs counted in the
title (matplotlib, the extra ``plots``, in the Agg backend: no display is needed).

Examples
--------
>>> import io
>>> rows = [{"id": "a", "world": "a.yaml", "final_normality": 1.0, "lowest_normality": 1.0,
...          "lowest_t": 0.0, "validations": 1, "violations": []},
...         {"id": "b", "world": "b.yaml", "error": "b.yaml: no such file"}]
>>> out = io.StringIO()
>>> write_summary(out, rows)
>>> print(out.getvalue().splitlines()[1])
b,b.yaml,,,,,,0,,b.yaml: no such file
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Mapping, Sequence
from typing import Any, TextIO

from kb_expect.base.extras import require

__all__ = ["COLUMNS", "write_summary", "plot_distribution", "sort_key"]

COLUMNS = ("id", "world", "events", "final_normality", "lowest_normality", "lowest_t",
           "validations", "violations", "worst_violation", "error")
"""The columns of ``summary.csv``."""


def sort_key(line: Mapping[str, Any]) -> tuple[int, float, float, str]:
    """Least normal first: failed inputs, then by lowest normality, final normality, id
    (an unknown normality after every known one)."""
    if "error" in line:
        return (0, 0.0, 0.0, str(line.get("id", "")))
    low = line.get("lowest_normality")
    final = line.get("final_normality")
    return (1, math.inf if low is None else float(low),
            math.inf if final is None else float(final), str(line.get("id", "")))


def _cell(value: Any) -> str:
    return "" if value is None else repr(value) if isinstance(value, float) else str(value)


def write_summary(out: TextIO, lines: Sequence[Mapping[str, Any]]) -> None:
    """Write the CSV summary of ``lines`` (result lines of :func:`kb_expect.fleet.batch.
    run_job`) to the text stream ``out``, least normal first (see :func:`sort_key`);
    ``worst_violation`` is the id of the violation of lowest normality."""
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(COLUMNS)
    for line in sorted(lines, key=sort_key):
        violations = line.get("violations") or []
        known = [v for v in violations if v.get("normality") is not None]
        worst = min(known, key=lambda v: v["normality"])["id"] if known else \
            (violations[0]["id"] if violations else None)
        writer.writerow([_cell(line.get("id")), _cell(line.get("world")),
                         _cell(line.get("events")), _cell(line.get("final_normality")),
                         _cell(line.get("lowest_normality")), _cell(line.get("lowest_t")),
                         _cell(line.get("validations")), len(violations), _cell(worst),
                         _cell(line.get("error"))])


def plot_distribution(path: str | os.PathLike[str], lines: Sequence[Mapping[str, Any]], *,
                      title: str = "fleet normality", bins: int = 20) -> None:
    """A PNG histogram of the final (and, when it differs for some run, the lowest)
    normality of ``lines``, over [0, 1] in ``bins`` bins; the title counts the runs, the
    failed inputs and those of unknown normality.

    Raises
    ------
    MissingExtraError
        If matplotlib is not installed.
    """
    require("matplotlib", "plots")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.style import context as style_context

    ok = [line for line in lines if "error" not in line]
    final = [float(x["final_normality"]) for x in ok if x.get("final_normality") is not None]
    lowest = [float(x["lowest_normality"]) for x in ok
              if x.get("lowest_normality") is not None]
    failed = len(lines) - len(ok)
    unknown = len(ok) - len(final)
    edges = [i / bins for i in range(bins + 1)]
    with style_context("default"):
        fig = Figure(figsize=(7.0, 4.0), dpi=100)
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
        if final:
            ax.hist(final, bins=edges, color="#3465a4", alpha=0.8, label="final normality")
        if lowest and lowest != final:
            ax.hist(lowest, bins=edges, histtype="step", color="#cc0000", lw=1.6,
                    label="lowest normality")
        if not final and not lowest:
            ax.text(0.5, 0.5, "no normality to show", transform=ax.transAxes,
                    ha="center", va="center", color="0.4")
        ax.set_xlim(0.0, 1.0)
        ax.set_xlabel("normality")
        ax.set_ylabel("runs")
        ax.set_yscale("symlog", linthresh=10)  # a few unusual runs among thousands show
        ax.set_title(f"{title}: {len(lines)} runs, {failed} failed, {unknown} unknown")
        ax.grid(True, axis="y", alpha=0.3)
        if final or lowest:
            ax.legend(loc="upper left", fontsize=8, frameon=False)
        fig.tight_layout()
        fig.savefig(path, format="png", dpi=100, metadata={"Software": None})
