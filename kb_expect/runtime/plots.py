"""The normality of a replay over time: a CSV table and a PNG plot.

Both take the snapshots of a run, as :meth:`kb_expect.runtime.history.HistoryStore.snapshots`
returns
them or as ``kb-expect replay`` prints them (``t``, ``normality`` or ``None``, and
``violations``, a list of expectation ids or of SPEC §4 violation dicts). The plot also takes
the violation intervals of :meth:`~kb_expect.runtime.history.HistoryStore.intervals`.

The CSV needs only the standard library. The plot needs matplotlib, the optional extra
``plots`` (``pip install 'kb-expect[plots]'``); it is imported when a plot is drawn, never
when this module is imported, and without a matching extra the call raises
:class:`kb_expect.errors.MissingExtraError`. The figure is drawn on an Agg canvas of its own,
without pyplot, so drawing a plot neither needs a display nor changes the backend of a
program that uses matplotlib interactively.

Examples
--------
>>> import csv, io, tempfile, pathlib
>>> folder = pathlib.Path(tempfile.mkdtemp())
>>> write_normality_csv(folder / "normality.csv",
...                     [{"t": 0.0, "normality": 1.0, "violations": []},
...                      {"t": 1.0, "normality": None, "violations": []},
...                      {"t": 2.0, "normality": 0.5, "violations": ["demo:dry"]}])
>>> print((folder / "normality.csv").read_text(), end="")
t,normality,violations
0.0,1.0,
1.0,,
2.0,0.5,demo:dry
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from kb_expect.base.extras import require

__all__ = ["write_normality_csv", "plot_normality", "short_name", "violation_ids"]

#: Colours of the plot (matplotlib's "tab" palette): the curve, a violation's beginning, its
#: end, and the unknown stretches.
COLOURS: Mapping[str, str] = {"normality": "tab:blue", "begin": "tab:red", "end": "tab:green",
                              "unknown": "0.85"}


def violation_ids(violations: Iterable[str | Mapping[str, Any]]) -> list[str]:
    """The expectation ids of a snapshot's violations, given as ids or as SPEC §4 dicts.

    >>> violation_ids(["a:x", {"id": "b:y", "source": "b"}])
    ['a:x', 'b:y']
    """
    return [v if isinstance(v, str) else str(v["id"]) for v in violations]


def short_name(expectation_id: str) -> str:
    """An id without its source prefix, for labels: ``naive_physics:supported(cup_1)`` →
    ``supported(cup_1)``.

    >>> short_name("naive_physics:supported(cup_1)"), short_name("plain")
    ('supported(cup_1)', 'plain')
    """
    return expectation_id.split(":", 1)[1] if ":" in expectation_id else expectation_id


def write_normality_csv(path: str | Path, snapshots: Iterable[Mapping[str, Any]]) -> None:
    """Write the root normality over time as CSV.

    Columns: ``t``; ``normality`` (empty when unknown); ``violations``, the violated ids
    joined by ``;`` (worst first, empty when none). Numbers are written in Python's shortest
    round-trip form, so ``float()`` gives back exactly what was recorded. Lines end in
    ``\\n``.

    Parameters
    ----------
    path:
        The file to write (replaced if it exists).
    snapshots:
        Mappings with ``t``, ``normality`` and ``violations`` (ids or violation dicts).
    """
    with open(path, "w", newline="", encoding="utf-8") as f:
        out = csv.writer(f, lineterminator="\n")
        out.writerow(["t", "normality", "violations"])
        for s in snapshots:
            n = s["normality"]
            out.writerow([repr(float(s["t"])), "" if n is None else repr(float(n)),
                          ";".join(violation_ids(s.get("violations", ())))])


def _group_by_time(intervals: Sequence[Mapping[str, Any]], key: str) -> dict[float, list[str]]:
    """Short names of the intervals by their ``key`` time (``start`` or ``end``), sorted."""
    groups: dict[float, list[str]] = {}
    for i in intervals:
        t = i.get(key)
        if t is not None:
            groups.setdefault(float(t), []).append(short_name(str(i["id"])))
    return {t: sorted(names) for t, names in sorted(groups.items())}


def _unknown_spans(ts: Sequence[float], ys: Sequence[float]) -> list[tuple[float, float]]:
    """The stretches ``[t_i, t_j)`` over which the normality is unknown (NaN); a run that
    ends unknown stretches to its last snapshot."""
    spans: list[tuple[float, float]] = []
    start: float | None = None
    for t, y in zip(ts, ys, strict=True):
        if math.isnan(y):
            if start is None:
                start = t
        elif start is not None:
            spans.append((start, t))
            start = None
    if start is not None:
        spans.append((start, ts[-1]))
    return spans


def plot_normality(path: str | Path, snapshots: Sequence[Mapping[str, Any]],
                   intervals: Sequence[Mapping[str, Any]] = (), *,
                   title: str = "normality over time",
                   size: tuple[float, float] = (8.0, 4.0)) -> None:
    """Plot the root normality over time and the violations, as a PNG (100 dpi).

    The curve is a step plot: the normality of a snapshot holds until the next one. Where
    it is unknown the curve has a gap over a light grey band; unknown is never drawn as 0
    or 1. Each moment a violation begins is a red downward triangle above the curve with a
    dashed red line, labelled with the short names (:func:`short_name`) of the expectations
    violated from then on; each end is a green upward triangle with a dotted green line, as
    in Figures 6, 8 and 10 of Karg & Kirsch. The y axis spans [0, 1.05].

    The output is the same bytes for the same data with the same matplotlib: the plot uses
    matplotlib's default style whatever the user's ``matplotlibrc``, and the PNG carries no
    software version or date.

    Parameters
    ----------
    path:
        The PNG file to write.
    snapshots:
        Mappings with ``t`` and ``normality`` (``None`` when unknown), in time order.
    intervals:
        Mappings with ``id``, ``start`` and ``end`` (``None`` while still violated), as
        :meth:`kb_expect.runtime.history.HistoryStore.intervals` returns them.
    title:
        The plot's title.
    size:
        Width and height in inches (pixels / 100).

    Raises
    ------
    MissingExtraError
        If matplotlib is not installed.
    """
    require("matplotlib", "plots")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from matplotlib.style import context as style_context

    ts = [float(s["t"]) for s in snapshots]
    ys = [math.nan if s["normality"] is None else float(s["normality"]) for s in snapshots]
    begins = _group_by_time(intervals, "start")
    ends = _group_by_time(intervals, "end")

    with style_context("default"):
        fig = Figure(figsize=size, dpi=100)
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
        handles: list[Any] = []

        spans = _unknown_spans(ts, ys)
        for a, b in spans:
            ax.axvspan(a, b, color=COLOURS["unknown"], alpha=0.6, lw=0, zorder=0)
        if ts:
            # A last point one step on (or 1 s for a single snapshot) shows how long the
            # last value holds.
            step = ts[-1] - ts[-2] if len(ts) > 1 and ts[-1] > ts[-2] else 1.0
            (line,) = ax.step(ts + [ts[-1] + step], ys + [ys[-1]], where="post",
                              color=COLOURS["normality"], lw=1.6, zorder=3, label="normality")
            handles.append(line)
        if spans:
            handles.append(Patch(color=COLOURS["unknown"], alpha=0.6, label="unknown"))

        for t, names in begins.items():
            ax.axvline(t, color=COLOURS["begin"], ls="--", lw=0.9, alpha=0.8, zorder=2)
            ax.plot([t], [1.03], marker="v", ls="", ms=7, color=COLOURS["begin"], zorder=4,
                    clip_on=False)
            label = ", ".join(names[:2]) + (f" +{len(names) - 2} more" if len(names) > 2 else "")
            note = ax.annotate(label, (t, 0.02), xytext=(3, 0), textcoords="offset points",
                               rotation=90, va="bottom", ha="left", fontsize=7,
                               color=COLOURS["begin"], zorder=5, clip_on=True)
            note.set_in_layout(False)  # a long label must not shrink the axes
        for t in ends:
            ax.axvline(t, color=COLOURS["end"], ls=":", lw=0.9, alpha=0.9, zorder=2)
            ax.plot([t], [1.03], marker="^", ls="", ms=7, color=COLOURS["end"], zorder=4,
                    clip_on=False)
        if begins:
            handles.append(Line2D([], [], marker="v", ls="--", lw=0.9, ms=7,
                                  color=COLOURS["begin"], label="violation begins"))
        if ends:
            handles.append(Line2D([], [], marker="^", ls=":", lw=0.9, ms=7,
                                  color=COLOURS["end"], label="violation ends"))

        ax.set_ylim(0.0, 1.05)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("normality")
        ax.set_title(title)
        ax.grid(True, axis="y", alpha=0.3)
        if not ts:
            ax.text(0.5, 0.5, "no snapshots", transform=ax.transAxes, ha="center",
                    va="center", color="0.4")
        if handles:
            # Below the axes, in one row, so it never hides the curve or a label.
            ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.14),
                      ncol=len(handles), fontsize=8, frameon=False)
        fig.tight_layout()
        fig.savefig(path, format="png", dpi=100, metadata={"Software": None})
