"""``bench/storage.py`` on slices of the real BDDL activities and TidyBot scenarios."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

from kb_expect.testing import load_script, require_data, shared_data

pytest.importorskip("rdflib")

ROOT = Path(__file__).resolve().parents[3]
DATA = shared_data()


@pytest.fixture(scope="module")
def bench() -> ModuleType:
    require_data(DATA / "bddl", DATA / "tidybot")
    return load_script(ROOT / "bench" / "storage.py", "storage_bench")


def test_synsets_map_to_household_classes(bench: ModuleType) -> None:
    taxonomy = bench.Taxonomy.load(DATA / "bddl" / "synsets.csv")
    cls = {s: bench.household_class(s, taxonomy) for s in (
        "carton__of__milk.n.01", "cup__of__yogurt.n.01", "half__chicken.n.01",
        "beefsteak_tomato.n.01", "banana.n.02", "electric_refrigerator.n.01", "cabinet.n.01",
        "jar__of__spaghetti_sauce.n.01", "chocolate_milk.n.01")}
    assert cls == {"carton__of__milk.n.01": "Milk", "cup__of__yogurt.n.01": "Yogurt",
                   "half__chicken.n.01": "Meat", "beefsteak_tomato.n.01": "Vegetable",
                   "banana.n.02": "Fruit", "electric_refrigerator.n.01": "Refrigerator",
                   "cabinet.n.01": "Cupboard", "jar__of__spaghetti_sauce.n.01": None,
                   "chocolate_milk.n.01": "Milk"}


def test_milk_from_the_breakfast_table_into_the_fridge(bench: ModuleType) -> None:
    results, totals = bench.run_bddl(DATA, only=("putting_food_in_fridge",))
    (result,) = results
    by_atom = {d["atom"]: d for d in result.details}
    initial = by_atom["(ontop carton__of__milk.n.01_1 breakfast_table.n.01_1)"]
    assert initial["covered"] and initial["normality"] == pytest.approx(0.04)  # flagged
    goal = by_atom["(inside carton__of__milk.n.01_1 electric_refrigerator.n.01_1)"]
    assert goal["normality"] == 1.0
    # the chicken goes into a box that goes into the fridge
    assert by_atom["(inside chicken.n.01_1 tupperware.n.01_1)"]["normality"] == 1.0
    # tomatoes have no storage rule: not covered, no expectation
    tomato = by_atom["(ontop beefsteak_tomato.n.01_1 breakfast_table.n.01_1)"]
    assert not tomato["covered"] and tomato["normality"] is None
    assert (result.goal_normal, result.goal_covered) == (5, 5)
    assert (result.init_flagged, result.init_changed_covered) == (5, 5)
    assert totals["placements"] == result.placements == 17
    assert totals["covered"] == 11


def test_goal_form_reading(bench: ModuleType) -> None:
    """forall over every instance, exists picks a named instance before ``_*``."""
    activity = bench.read_activity(DATA / "bddl" / "activity_definitions" / "storing_food"
                                   / "problem0.bddl")
    assert len(activity.goal) == 8
    assert {y for _, _, y in activity.goal} == {"cabinet.n.01_1"}
    groceries = bench.read_activity(DATA / "bddl" / "activity_definitions"
                                    / "carrying_in_groceries" / "problem0.bddl")
    assert ("inside", "carton__of__milk.n.01_1", "electric_refrigerator.n.01_1") \
        in groceries.goal


def test_tidybot_rules_generalise_through_the_taxonomy(bench: ModuleType,
                                                       tmp_path: Path) -> None:
    taxonomy = bench.Taxonomy.load(DATA / "bddl" / "synsets.csv")
    lemmas = taxonomy.lemmas()
    seen = [("banana", "coffee table"), ("toy car", "storage box")]
    expected = bench.predict(seen, ["apple", "Barbie doll", "banana", "stuffed animal"],
                             taxonomy, lemmas, tmp_path)
    assert expected == {"apple": ["coffee table"],       # both edible_fruit
                        "Barbie doll": ["storage box"],  # both plaything
                        "banana": ["coffee table"],
                        "stuffed animal": None}          # no synset for the name


def test_the_bench_prints_one_json_line(bench: ModuleType) -> None:
    proc = subprocess.run([sys.executable, str(ROOT / "bench" / "storage.py"), "--quick"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1
    out = json.loads(lines[0])
    assert out["activities"] == 3 and out["tidybot"]["scenarios"] == 10
    assert 0.0 <= out["tidybot"]["accuracy"] <= 1.0
    assert out["bddl"]["covered"] <= out["bddl"]["placements"]
