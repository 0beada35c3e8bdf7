"""``bench/storage.py`` on slices of the real BDDL activities and TidyBot scenarios.

The expected figures here are worked out from the data files and the source's documented
probabilities, not read back from the benchmark's output; the wrong-place figure is run
again on altered copies of the household ontology to show that it falls when a rule is
wrong or missing, while the off-storage figure does not move.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from kb_expect.testing import load_script, require_data, shared_data

pytest.importorskip("rdflib")

ROOT = Path(__file__).resolve().parents[3]
DATA = shared_data()
DISHWARE = {"Plate", "Bowl", "Cup"}
"""The dishware classes among the BDDL goals' objects (cups, bowls and plates go into the
cabinet in cleaning_kitchen_cupboard and putting_dishes_away_after_cleaning)."""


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
    # milk, juice, the chicken's plate, two eggs: all on the table, none in a storage place
    assert (result.off_storage_flagged, result.off_storage_moved) == (5, 5)
    assert (result.in_storage_flagged, result.in_storage_moved) == (0, 0)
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


def test_tidybot_first_scenario_by_hand(bench: ModuleType) -> None:
    """Scenario 0 (fruit on the coffee table, toys in the storage box): orange, peach and
    the Barbie doll are placed right; the stuffed animal has no synset and falls back to
    the majority receptacle, a tie of two each broken alphabetically (coffee table), which
    is wrong for it. The baseline puts all four on the coffee table: two right."""
    out = bench.run_tidybot(DATA, 1)
    assert (out["unseen_placements"], out["accuracy"], out["baseline_majority"]) \
        == (4, 0.75, 0.5)


# -- wrong storage places ---------------------------------------------------------------


def test_tidybot_receptacles_as_storage_places(bench: ModuleType) -> None:
    places = {r: bench.tidybot_place(r) for r in (
        "fridge", "top shelf", "cabinet 2", "left cupboard", "oven drawer", "drying rack",
        "storage box", "counter")}
    assert places == {"fridge": "Refrigerator", "top shelf": "Shelf", "cabinet 2": "Cupboard",
                      "left cupboard": "Cupboard", "oven drawer": "Drawer",
                      "drying rack": None, "storage box": None, "counter": None}


def test_bddl_labels_come_from_the_goals(bench: ModuleType) -> None:
    tests = bench.bddl_place_tests(DATA)
    by_object: dict[tuple[str, str], set[tuple[str, bool]]] = {}
    for t in tests:
        by_object.setdefault((t.case, t.object), set()).add((t.place, t.right))
    # milk goes into the fridge in two activities; the goals put other things in cabinets
    milk = by_object[("putting_food_in_fridge", "carton__of__milk.n.01_1")]
    assert milk == {("Refrigerator", True), ("Cupboard", False)}
    plate = by_object[("putting_dishes_away_after_cleaning", "plate.n.04_3")]
    assert plate == {("Cupboard", True), ("Refrigerator", False)}
    # the chicken is in a box in the fridge: in the Refrigerator
    chicken = by_object[("putting_food_in_fridge", "chicken.n.01_1")]
    assert chicken == {("Refrigerator", True), ("Cupboard", False)}
    # dishes put in the sink are in no storage place: no test
    assert ("clearing_table_after_breakfast", "mug.n.04_1") not in by_object
    # the goals never use one storage place for two classes' instances and the other too
    right = {(t.cls, t.place) for t in tests if t.right}
    wrong = {(t.cls, t.place) for t in tests if not t.right}
    assert not right & wrong


def _place_scores(bench: ModuleType, *tests: Any) -> list[float | None]:
    return bench.judge_places([bench.PlaceTest("by hand", f"o{i}", cls, place, right)
                               for i, (cls, place, right) in enumerate(tests)])


def test_the_wrong_place_scores_by_hand(bench: ModuleType) -> None:
    """The source's documented probabilities (sources/storage): 0.06 for another storage
    place, 0.03 elsewhere, 0.01 the floor, the rest shared by the class's places in
    proportion to their priors (Shelf 0.5, others 1). In pvalue mode an outcome scores the
    mass of the outcomes no likelier than it."""
    rest = 1 - 0.06 - 0.03 - 0.01
    shelf = rest * 0.5 / (1 + 1 + 0.5)  # Cereals: Cupboard, Pantry, Shelf
    milk_cupboard, plate_fridge, milk_fridge, cereals_shelf, tomato = _place_scores(
        bench, ("Milk", "Cupboard", False), ("Plate", "Refrigerator", False),
        ("Milk", "Refrigerator", True), ("Cereals", "Shelf", True),
        ("Vegetable", "Cupboard", False))
    assert milk_cupboard == pytest.approx(0.06 + 0.03 + 0.01)
    assert plate_fridge == pytest.approx(0.06 + 0.03 + 0.01)
    assert milk_fridge == 1.0
    assert cereals_shelf == pytest.approx(shelf + 0.06 + 0.03 + 0.01)  # 0.28: a prior
    assert tomato is None  # no rule: no expectation


def _altered_household(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                       change: str) -> Any:
    """A copy of the household ontology with the Refrigerator's rule changed: ``remove``
    drops it, ``dishware`` adds Dishware to it."""
    from rdflib import OWL, RDF, RDFS, BNode, Graph, URIRef

    from kb_expect.ontology.hierarchy import DEFAULT_ONTOLOGY, HOUSEHOLD_NS, Ontology
    from kb_expect.sources.storage.rules import STORAGE_PLACE_FOR

    monkeypatch.setenv("KB_EXPECT_CACHE", str(tmp_path / "cache"))
    graph = Graph()
    graph.parse(DEFAULT_ONTOLOGY, format="turtle")
    fridge = URIRef(HOUSEHOLD_NS + "Refrigerator")
    rules = [r for r in graph.objects(fridge, RDFS.subClassOf)
             if (r, OWL.onProperty, URIRef(STORAGE_PLACE_FOR)) in graph]
    assert len(rules) == 1  # Refrigerator ⊑ ∃StoragePlaceFor.Perishable
    if change == "remove":
        graph.remove((fridge, RDFS.subClassOf, rules[0]))
    else:
        extra = BNode()
        graph.add((fridge, RDFS.subClassOf, extra))
        graph.add((extra, RDF.type, OWL.Restriction))
        graph.add((extra, OWL.onProperty, URIRef(STORAGE_PLACE_FOR)))
        graph.add((extra, OWL.someValuesFrom, URIRef(HOUSEHOLD_NS + "Dishware")))
    path = tmp_path / f"household_{change}.ttl"
    graph.serialize(path, format="turtle")
    return Ontology.load([path])


def test_a_wrong_rule_lowers_the_wrong_place_figure(bench: ModuleType, tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """An ontology that lets dishes into the fridge no longer flags a plate in the fridge:
    the BDDL figure falls by exactly the dishware tests in the Refrigerator, and the
    precision of the places falls. The off-storage figure, which every class passes
    alike, does not move: it never tested the places."""
    tests = bench.bddl_place_tests(DATA)
    dishes_in_fridge = sum(1 for t in tests if not t.right and t.cls in DISHWARE
                           and t.place == "Refrigerator")
    assert dishes_in_fridge == 12  # 8 plates, 2 bowls, 2 cups
    good = bench.run_wrong_places(DATA)["bddl"]
    onto = _altered_household(tmp_path, monkeypatch, "dishware")
    bad = bench.run_wrong_places(DATA, onto)["bddl"]
    assert good["wrong"]["flagged"] == 37
    assert bad["wrong"]["flagged"] == 37 - dishes_in_fridge
    assert bad["wrong"]["missed"]["Plate in Refrigerator"] == {"count": 8, "normality": 1.0}
    assert bad["right"]["normal"] == good["right"]["normal"]
    assert bench.place_match(DATA, onto=onto)["precision"] \
        < bench.place_match(DATA)["precision"]
    _, good_totals = bench.run_bddl(DATA)
    _, bad_totals = bench.run_bddl(DATA, onto=onto)
    for key in ("off_storage_flagged", "off_storage_moved", "goal_normal"):
        assert bad_totals[key] == good_totals[key]


def test_a_missing_rule_lowers_both_wrong_place_figures(
        bench: ModuleType, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Without the Refrigerator's rule, perishable food has no place: milk in the cupboard
    is no longer flagged and milk in the fridge no longer normal."""
    tests = bench.bddl_place_tests(DATA)
    fridge_food = sum(1 for t in tests if t.right and t.place == "Refrigerator"
                      and t.cls in {"Milk", "Juice", "Egg", "Meat", "PreparedFood", "Yogurt"})
    onto = _altered_household(tmp_path, monkeypatch, "remove")
    good = bench.run_wrong_places(DATA)["bddl"]
    bad = bench.run_wrong_places(DATA, onto)["bddl"]
    assert fridge_food == 14
    assert bad["wrong"]["flagged"] == good["wrong"]["flagged"] - fridge_food
    assert bad["right"]["normal"] == good["right"]["normal"] - fridge_food
    assert bad["wrong"]["missed"]["Milk in Cupboard"] == {"count": 2, "normality": None}


def test_places_precision_and_recall_by_hand(bench: ModuleType) -> None:
    # eight plates into the one cabinet; the rules: Cupboard, Dishwasher or Drawer
    dishes = bench.place_match(DATA, only=("putting_dishes_away_after_cleaning",))
    assert (dishes["goal_placements_in_storage"], dishes["covered"]) == (8, 8)
    assert dishes["precision"] == pytest.approx(8 / 24, abs=1e-4)
    assert (dishes["recall"], dishes["precision_offered"]) == (1.0, 1.0)  # only a cabinet
    # milk, juice, two eggs and the chicken (in its box) into the fridge, each with the one
    # place Refrigerator; two tomatoes and the box have no rule
    fridge = bench.place_match(DATA, only=("putting_food_in_fridge",))
    assert (fridge["goal_placements_in_storage"], fridge["covered"]) == (8, 5)
    assert (fridge["precision"], fridge["recall"]) == (1.0, 1.0)
    assert fridge["recall_all"] == 5 / 8


def test_the_bench_prints_one_json_line(bench: ModuleType) -> None:
    proc = subprocess.run([sys.executable, str(ROOT / "bench" / "storage.py"), "--quick"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1
    out = json.loads(lines[0])
    assert out["activities"] == 3 and out["tidybot"]["scenarios"] == 10
    # carrying_in_groceries, read from its file: a sack in a car, a tomato and milk in the
    # sack; the goal puts both into the fridge. Only the milk has a rule (twice).
    assert out["bddl"]["per_activity"]["carrying_in_groceries"] == {
        "placements": 5, "covered": 2, "goal_normal": "1/1", "off_storage_flagged": "1/1"}
    assert "init_flagged" not in out["bddl"]  # renamed: it claimed more than it measures
    # the wrong-place figures use all the data even in --quick
    assert out["wrong_place"]["bddl"]["cases"] == 9
    assert "Milk in Cupboard" not in out["wrong_place"]["bddl"]["wrong"]["missed"]
