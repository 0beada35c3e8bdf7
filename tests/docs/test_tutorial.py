"""The tutorial ("Write your own knowledge source", docs/tutorial.md) runs as written.

Its code is ``examples/tutorial_source.py``; the page shows that file's output verbatim.
These tests run the file as a script and compare what it prints with the page, check the
numbers and the violated expectation the page explains, and hold the behaviour the page
promises (the day phase withdraws the expectations, the tolerance, registering the class).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

from kb_expect import SourceRegistry
from kb_expect.runtime.session import Session
from kb_expect.testing import leaf, load_script, start, step

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "examples" / "tutorial_source.py"
PAGE = ROOT / "docs" / "tutorial.md"
TV = "valuables:stays_put(tv_1)"


@pytest.fixture(scope="module")
def tutorial() -> ModuleType:
    return load_script(SCRIPT, "tutorial_source")


@pytest.fixture(scope="module")
def printed() -> str:
    """What ``python examples/tutorial_source.py`` prints, run from another folder."""
    proc = subprocess.run([sys.executable, str(SCRIPT)], capture_output=True, text=True,
                          timeout=300, cwd=ROOT.parent)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    return proc.stdout


def shown_output() -> str:
    """The block of output the page shows under its "exact output" comment."""
    text = PAGE.read_text(encoding="utf-8")
    found = re.search(r"^% The block below is the script's exact output.*?\n\n```text\n(.*?)^```",
                      text, flags=re.S | re.M)
    assert found, "docs/tutorial.md has lost its output block"
    return found.group(1)


def test_the_page_shows_what_the_script_prints(printed: str) -> None:
    assert printed == shown_output(), (
        "docs/tutorial.md shows other output than examples/tutorial_source.py prints: "
        "paste the script's output into the page's text block")


def test_the_numbers_the_page_explains(printed: str) -> None:
    lines = [json.loads(line) for line in printed.split("\n\n")[0].splitlines()]
    by_t = {line["t"]: line for line in lines}
    assert [line["t"] for line in lines] == [0.0, 10.0, 20.0, 25.0, 26.0, 30.0, 34.0, 36.0,
                                             40.0]
    assert by_t[20.0] == {"t": 20.0, "normality": 1.0, "violations": []}
    assert by_t[25.0]["normality"] == pytest.approx(11 / 12)  # geometry 5/6, valuables 1
    assert by_t[34.0]["normality"] == pytest.approx(0.875)
    assert by_t[34.0]["violations"] == ["geometry:door_state(front_door)",
                                        "geometry:person_allowed(intruder)"]
    # the TV carried away: our source's expectation is violated, and it is the worst
    assert by_t[36.0]["normality"] == pytest.approx(7 / 24)  # geometry 3.5/6, valuables 0
    assert by_t[36.0]["violations"][0] == TV
    assert by_t[40.0]["violations"] == [TV, "geometry:door_state(front_door)",
                                        "geometry:not_moving(tv_1)",
                                        "geometry:person_allowed(intruder)"]
    assert printed.rstrip().endswith(
        f"worst: {TV} from the 'valuables' source, normality 0.0, evidence: 0.81 m from its "
        "place in the map; it lowers the root by 0.50")


def test_main_returns_the_snapshots_it_printed(tutorial: ModuleType,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    snapshots = tutorial.main()
    capsys.readouterr()
    last = snapshots[-1]
    assert last.normality == pytest.approx(7 / 24)
    worst = last.violations[0]
    assert worst.node.key == TV
    assert worst.node.expectation.source == "valuables"
    assert worst.node.expectation.subjects == ("tv_1",)
    assert worst.path == ("situation", "valuables", "stays_put(tv_1)")
    assert worst.lowering == pytest.approx(0.5)
    assert last.tree.find("valuables").normality == 0.0
    assert last.tree.find("geometry").normality == pytest.approx(3.5 / 6)


def test_alone_the_source_sees_only_the_tv(tutorial: ModuleType) -> None:
    snapshots = tutorial.watch("patrol", "patrol_burglar.jsonl", [tutorial.ValuablesSource()])
    assert [s.normality for s in snapshots] == [1.0] * 8 + [0.0, 0.0]
    assert [v.node.key for v in snapshots[-1].violations] == [TV]
    assert snapshots[-1].tree.find(TV).evidence == "0.81 m from its place in the map"


def test_the_pages_own_test(tutorial: ModuleType) -> None:
    # Step 6 of the page, verbatim but for where ValuablesSource comes from
    _scene, monitor, first = start("patrol", tutorial.ValuablesSource())
    assert leaf(first, TV).normality == 1.0
    snap = step(monitor, {"t": 1.0, "pose": {"tv_1": {"position": [5.0, 1.0, 1.0]}}})
    assert leaf(snap, TV).normality == 0.0


def test_within_the_tolerance_the_tv_stays_put(tutorial: ModuleType) -> None:
    _scene, monitor, _first = start("patrol", tutorial.ValuablesSource(tolerance=1.0))
    snap = step(monitor, {"t": 1.0, "pose": {"tv_1": {"position": [5.0, 1.0, 1.0]}}})
    assert leaf(snap, TV).normality == 1.0
    # the tree keeps a leaf whose result did not change; the pool has the latest evidence
    assert monitor.pool.validation(TV).evidence == "0.81 m from its place in the map"


def test_by_day_the_source_expects_nothing(tutorial: ModuleType) -> None:
    _scene, monitor, first = start("patrol", tutorial.ValuablesSource())
    assert first.tree.find(TV) is not None
    day = step(monitor, {"t": 1.0, "context": {"phase": "day"}})
    assert day.tree.find(TV) is None
    moved = step(monitor, {"t": 2.0, "pose": {"tv_1": {"position": [5.0, 1.0, 1.0]}}})
    assert moved.violations == []
    night = step(monitor, {"t": 3.0, "context": {"phase": "night"}})
    assert leaf(night, TV).normality == 0.0  # back at night, it is still out of place


def test_registered_directly_it_is_made_by_name(tutorial: ModuleType) -> None:
    # step 5 of the page
    registry = SourceRegistry()
    registry.register(tutorial.ValuablesSource)
    with Session("patrol", ["geometry", "valuables"], registry=registry) as session:
        assert session.check()["normality"] == 1.0
        assert [s.name for s in session.sources] == ["geometry", "valuables"]
        session.feed({"t": 1.0, "pose": {"tv_1": {"position": [5.0, 1.0, 1.0]}}})
        report = session.check()
    # moved with nobody near: geometry sees it too (two rules), but ours lowers the root more
    assert [(v["id"], v["source"]) for v in report["violations"]] == [
        (TV, "valuables"), ("geometry:not_moving(tv_1)", "geometry"),
        ("geometry:unmoved_unattended(tv_1)", "geometry")]
    source = registry.create("valuables", tolerance=0.5)
    assert isinstance(source, tutorial.ValuablesSource)
    assert source.tolerance == 0.5
    assert registry.info("valuables").available
