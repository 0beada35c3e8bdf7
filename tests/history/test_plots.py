"""The normality CSV and plot of a replay."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest

from kb_expect.runtime.history import HistoryStore
from kb_expect.runtime.plots import plot_normality, short_name, write_normality_csv
from kb_expect.testing import modules_loaded

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def violation(eid: str) -> dict[str, Any]:
    return {"id": eid, "source": eid.split(":")[0], "subjects": ["cup_1"], "statement": eid,
            "normality": 0.0, "evidence": "", "path": ["situation", eid]}


Snapshots = Sequence[tuple[float, float | None, list[str]]]


def run_of(sequence: Snapshots
           ) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The snapshots and intervals of ``sequence`` recorded in a history."""
    with HistoryStore() as store:
        run = store.start_run("w")
        for t, n, ids in sequence:
            store.record(t, n, [violation(i) for i in ids])
        return store.snapshots(run), store.intervals(run)


CALM: Snapshots = [(float(t), 1.0, []) for t in range(10)]
TROUBLED: Snapshots = [
    (0.0, 1.0, []), (1.0, 1.0, []), (2.0, 0.5, ["naive_physics:supported(cup_1)"]),
    (3.0, 0.4, ["naive_physics:supported(cup_1)", "human_activity:stays(cupboard)"]),
    (4.0, None, []), (5.0, None, []), (6.0, 0.8, ["human_activity:stays(cupboard)"]),
    (7.0, 1.0, []), (8.0, 0.2, ["storage:milk_in_fridge"]), (9.0, 0.2, ["storage:milk_in_fridge"]),
]


def test_csv_reads_back(tmp_path: Path) -> None:
    snapshots, _ = run_of(TROUBLED)
    path = tmp_path / "normality.csv"
    write_normality_csv(path, snapshots)
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert [r["t"] for r in rows] == [repr(float(t)) for t, _, _ in TROUBLED]
    assert [None if r["normality"] == "" else float(r["normality"]) for r in rows] == \
        [n for _, n, _ in TROUBLED]
    assert [r["violations"].split(";") if r["violations"] else [] for r in rows] == \
        [ids for _, _, ids in TROUBLED]
    assert list(rows[0]) == ["t", "normality", "violations"]


def test_csv_takes_violation_dicts_and_exact_floats(tmp_path: Path) -> None:
    path = tmp_path / "n.csv"
    write_normality_csv(path, [{"t": 0.1 + 0.2, "normality": 1 / 3,
                                "violations": [violation("a:x"), violation("b:y")]}])
    (row,) = list(csv.DictReader(path.open(newline="")))
    assert float(row["t"]) == 0.1 + 0.2 and float(row["normality"]) == 1 / 3
    assert row["violations"] == "a:x;b:y"


def test_short_names() -> None:
    assert short_name("naive_physics:supported(cup_1)") == "supported(cup_1)"
    assert short_name("a:b:c") == "b:c"


def test_importing_plots_does_not_import_matplotlib() -> None:
    assert modules_loaded("import kb_expect.runtime.plots, kb_expect.runtime.history, "
                          "kb_expect.runtime.progress",
                          ["matplotlib"]) == []


def test_plot_writes_a_png_that_shows_the_violations(tmp_path: Path) -> None:
    image = pytest.importorskip("matplotlib.image")
    calm, troubled, again = tmp_path / "calm.png", tmp_path / "troubled.png", tmp_path / "2.png"
    plot_normality(calm, *run_of(CALM), title="breakfast")
    snapshots, intervals = run_of(TROUBLED)
    assert any(i["end"] is None for i in intervals)
    plot_normality(troubled, snapshots, intervals, title="breakfast")
    plot_normality(again, snapshots, intervals, title="breakfast")
    for p in (calm, troubled):
        data = p.read_bytes()
        assert data.startswith(PNG_SIGNATURE) and len(data) > 10_000
    assert troubled.read_bytes() == again.read_bytes()          # deterministic
    assert b"Software" not in troubled.read_bytes()
    a, b = image.imread(calm), image.imread(troubled)
    assert a.shape == b.shape == (400, 800, 4)                  # 8 x 4 in at 100 dpi
    assert (a != b).any()
    red = (b[..., 0] > 0.7) & (b[..., 1] < 0.3) & (b[..., 2] < 0.3)   # tab:red markers
    assert red.sum() > 100 and not ((a[..., 0] > 0.7) & (a[..., 1] < 0.3)
                                    & (a[..., 2] < 0.3)).any()


def test_plot_of_nothing_and_of_all_unknown(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    plot_normality(tmp_path / "empty.png", [], [])
    plot_normality(tmp_path / "unknown.png", *run_of([(0.0, None, []), (1.0, None, [])]))
    plot_normality(tmp_path / "one.png", *run_of([(0.0, 0.5, ["demo:a"])]))
    for name in ("empty", "unknown", "one"):
        assert (tmp_path / f"{name}.png").read_bytes().startswith(PNG_SIGNATURE)
