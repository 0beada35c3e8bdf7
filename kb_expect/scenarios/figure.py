"""A demo's ``figure.png``: normality over time, shaped like the paper's figure.

The paper's figures of its scenarios (Figures 6, 8 and 10 of Karg & Kirsch) plot the
normality of the scenario's expectations over time on an axis from 0 to 1, with the
moments that matter marked. :func:`draw_figure` draws that: the *paper* curve (the mean of
the scenario's own expectations, see :mod:`kb_expect.scenarios.outputs`) bold, the root's
normality over every source beside it, a scenario's other runs (the morning routine's
normal and cleaning runs, as Figure 10 shows them) as further curves, and each moment as a
labelled vertical line. A curve has a gap where its normality is unknown; unknown is never
drawn as 0 or 1.

Like :func:`kb_expect.runtime.plots.plot_normality`, the figure is drawn on an Agg canvas
of its own (no pyplot, no display, the caller's backend untouched) in matplotlib's default
style, and the PNG carries no software version or date: the same data gives the same bytes
with the same matplotlib. matplotlib is the extra ``plots``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from kb_expect.base.extras import require

__all__ = ["Curve", "draw_figure", "FIGURE_SIZE", "DPI"]

FIGURE_SIZE = (8.0, 4.2)
"""Width and height in inches of ``figure.png`` (times :data:`DPI`: 800 × 420 pixels)."""
DPI = 100

#: How each kind of curve is drawn: the scenario's own expectations, every source, another run.
STYLES: Mapping[str, Mapping[str, Any]] = {
    "paper": {"color": "tab:blue", "lw": 2.0, "ls": "-", "zorder": 4},
    "all": {"color": "0.45", "lw": 1.2, "ls": "--", "zorder": 3},
    "run": {"lw": 1.4, "ls": "-", "zorder": 3, "alpha": 0.9},
}
RUN_COLOURS = ("tab:green", "tab:orange", "tab:purple", "tab:brown")
"""The colours of a scenario's other runs, in order."""
MOMENT_COLOUR = "tab:red"


@dataclass(frozen=True)
class Curve:
    """One line of the figure.

    Attributes
    ----------
    label:
        Its entry in the legend.
    points:
        ``(t, normality)`` in time order, the normality ``None`` where unknown.
    kind:
        ``"paper"``, ``"all"`` or ``"run"`` (:data:`STYLES`).
    """

    label: str
    points: Sequence[tuple[float, float | None]]
    kind: str = "paper"


def draw_figure(path: str | Path, curves: Sequence[Curve], moments: Mapping[str, float], *,
                title: str, size: tuple[float, float] = FIGURE_SIZE) -> Path:
    """Draw the curves and the moments into a PNG at ``path`` and return the path.

    Each curve is a step plot (a validation's normality holds until the next one); the y
    axis spans [0, 1.05]; the moments are dashed red vertical lines labelled with their
    names at the top; the legend sits below the axes.

    Raises
    ------
    MissingExtraError
        If matplotlib is not installed (the extra ``plots``).
    """
    require("matplotlib", "plots")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.style import context as style_context

    path = Path(path)
    with style_context("default"):
        fig = Figure(figsize=size, dpi=DPI)
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
        runs = 0
        for curve in curves:
            ts = [float(t) for t, _ in curve.points]
            ys = [math.nan if n is None else float(n) for _, n in curve.points]
            if not ts:
                continue
            style = dict(STYLES[curve.kind])
            if curve.kind == "run":
                style["color"] = RUN_COLOURS[runs % len(RUN_COLOURS)]
                runs += 1
            ax.step(ts, ys, where="post", label=curve.label, **style)
        for name, t in sorted(moments.items(), key=lambda m: (m[1], m[0])):
            ax.axvline(t, color=MOMENT_COLOUR, ls="--", lw=1.0, alpha=0.8, zorder=2)
            note = ax.annotate(name, (t, 1.05), xytext=(3, -3), textcoords="offset points",
                               rotation=90, va="top", ha="left", fontsize=8,
                               color=MOMENT_COLOUR, zorder=5)
            note.set_in_layout(False)
        ax.set_ylim(0.0, 1.05)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("normality")
        ax.set_title(title, fontsize=10)
        ax.grid(True, axis="y", alpha=0.3)
        if any(c.points for c in curves):
            ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14),
                      ncol=min(len(curves), 2), fontsize=8, frameon=False)
        else:
            ax.text(0.5, 0.5, "no validations", transform=ax.transAxes, ha="center",
                    va="center", color="0.4")
        fig.tight_layout()
        fig.savefig(path, format="png", dpi=DPI, metadata={"Software": None})
    return path
