"""The ``storage`` knowledge source through the real monitor and the ``kb-expect`` CLI.

Worlds are written to ``tmp_path``; the rules come from the real household ontology (and
KnowRob's knowrob_hydro.owl where named), read with the real rdflib.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("rdflib")

from kb_expect import testing  # noqa: E402
from kb_expect.cli.main import main  # noqa: E402
from kb_expect.errors import InputError  # noqa: E402
from kb_expect.expectations.status import Status  # noqa: E402
from kb_expect.ontology.hierarchy import DEFAULT_ONTOLOGY  # noqa: E402
from kb_expect.plugins.registry import SourceRegistry  # noqa: E402
from kb_expect.sources.storage import StorageConfig, StorageSource  # noqa: E402
from kb_expect.testing import leaf, require_data, shared_data, step  # noqa: E402
from kb_expect.tree.nodes import NormalityNode  # noqa: E402

KNOWROB_OWL = shared_data("knowrob", "knowrob_hydro.owl")

WORLD = """\
format: kb-expect/world@1
name: put_away
context: {context}
types: {{Ketchup: [Food, Perishable]}}
regions:
  - id: kitchen
    type: Kitchen
    box: {{center: [2.0, 1.5, 1.25], size: [4.0, 3.0, 2.5]}}
  - id: fridge_inside
    type: Refrigerator
    box: {{center: [3.6, 0.4, 0.9], size: [0.6, 0.6, 1.6]}}
  - id: cupboard_inside
    type: Cupboard
    box: {{center: [0.4, 2.7, 1.5], size: [0.8, 0.4, 0.6]}}
entities:
  - id: table_1
    type: Table
    pose: {{position: [1.0, 1.0, 0.725]}}
    shape: {{box: {{size: [1.2, 0.8, 0.05]}}}}
    mass: 0
  - id: shelf_1
    type: Shelf
    pose: {{position: [3.0, 2.8, 1.0]}}
    shape: {{box: {{size: [0.8, 0.3, 0.02]}}}}
    mass: 0
  - id: milk_1
    type: Milk
    pose: {{position: {milk}}}
    shape: {{box: {{size: [0.07, 0.07, 0.2]}}}}
    mass: 1.0
  - id: cup_1
    type: Cup
    pose: {{position: [0.3, 2.7, 1.5]}}
    shape: {{cylinder: {{radius: 0.04, height: 0.10}}}}
    mass: 0.2
  - id: plate_1
    type: Plate
    pose: {{position: [3.0, 2.8, 1.02]}}
    shape: {{cylinder: {{radius: 0.12, height: 0.02}}}}
    mass: 0.4
  - id: bowl_1
    type: Bowl
    pose: {{position: [3.0, 2.8, 1.06]}}
    shape: {{cylinder: {{radius: 0.07, height: 0.06}}}}
    mass: 0.25
  - id: cereals_1
    type: Cereals
    pose: {{position: [3.3, 2.8, 1.16]}}
    shape: {{box: {{size: [0.19, 0.07, 0.3]}}}}
    mass: 0.5
  - id: ketchup_1
    type: Ketchup
    pose: {{position: [3.6, 0.4, 0.6]}}
    shape: {{cylinder: {{radius: 0.03, height: 0.15}}}}
    mass: 0.3
  - id: apple_1
    type: Fruit
    pose: {{position: [1.2, 1.0, 0.79]}}
    shape: {{sphere: {{radius: 0.04}}}}
    mass: 0.2
"""
# the shelf's top is at 1.01 m: the plate (2 cm) on it has its centre at 1.02 m, the bowl
# (6 cm) on the plate at 1.06 m, the cereal box (30 cm) on the shelf at 1.16 m

IN_FRIDGE = "[3.6, 0.4, 0.9]"
IN_CUPBOARD = "[0.5, 2.7, 1.5]"
ON_TABLE = "[1.0, 1.0, 0.85]"
ON_FLOOR = "[2.0, 2.0, 0.1]"


def world(tmp_path: Path, *, milk: str = IN_FRIDGE,
          context: str = "{phase: after_meal}") -> Path:
    path = tmp_path / "put_away.yaml"
    path.write_text(WORLD.format(milk=milk, context=context))
    return path


def milk_leaf(tmp_path: Path, milk: str, source: StorageSource | None = None) -> NormalityNode:
    _, _, snap = testing.start(world(tmp_path, milk=milk), source or StorageSource())
    return leaf(snap, "storage:stored(milk_1)")


REASON = ("milk_1 belongs in a Refrigerator because Milk ⊑ DairyProduct ⊑ Perishable and a "
          "Refrigerator is a storage place for Perishable")


def test_registered_and_available() -> None:
    info = {i.name: i for i in SourceRegistry().all()}["storage"]
    assert info.available
    assert info.target == "kb_expect.sources.storage:StorageSource"
    assert info.reads is not None and info.reads["context"] == ["phase", "put_away"]


# ---------------------------------------------------------------------------------------------
# where milk is: fridge > cupboard > table > floor
# ---------------------------------------------------------------------------------------------

def test_milk_in_the_fridge_is_normal(tmp_path: Path) -> None:
    node = milk_leaf(tmp_path, IN_FRIDGE)
    assert node.normality == 1.0
    assert node.evidence.startswith("found in fridge_inside (Refrigerator): Refrigerator, "
                                    "P = 0.9 (pvalue)")
    assert REASON in node.evidence


def test_less_normal_the_farther_from_where_it_belongs(tmp_path: Path) -> None:
    scores: dict[str, float] = {}
    for name, where in (("fridge", IN_FRIDGE), ("cupboard", IN_CUPBOARD),
                        ("table", ON_TABLE), ("floor", ON_FLOOR)):
        normality = milk_leaf(tmp_path, where).normality
        assert normality is not None
        scores[name] = normality
    assert scores["fridge"] > scores["cupboard"] > scores["table"] > scores["floor"]
    # the documented pvalue figures: 1, 0.06 + 0.03 + 0.01, 0.03 + 0.01, 0.01
    assert scores == pytest.approx({"fridge": 1.0, "cupboard": 0.1, "table": 0.04,
                                    "floor": 0.01})


def test_evidence_names_the_place_found_and_the_reason(tmp_path: Path) -> None:
    cupboard = milk_leaf(tmp_path, IN_CUPBOARD)
    assert cupboard.evidence.startswith("found in cupboard_inside (Cupboard): other storage "
                                        "place, P = 0.06")
    assert REASON in cupboard.evidence
    floor = milk_leaf(tmp_path, ON_FLOOR)
    assert floor.evidence.startswith("found on floor (Floor): Floor, P = 0.01")
    assert ("milk_1 should not be on a Floor because Milk ⊑ DairyProduct ⊑ Food ⊑ KitchenItem"
            " and a KitchenItem is never placed on a Floor") in floor.evidence
    table = milk_leaf(tmp_path, ON_TABLE)
    assert table.evidence.startswith("found on table_1 (Table), in no storage place: elsewhere")


def test_raw_and_relative_modes(tmp_path: Path) -> None:
    raw = StorageSource(StorageConfig(mode="raw"))
    assert milk_leaf(tmp_path, IN_FRIDGE, raw).normality == pytest.approx(0.9)
    rel = StorageSource(StorageConfig(mode="relative"))
    assert milk_leaf(tmp_path, IN_CUPBOARD, rel).normality == pytest.approx(0.06 / 0.9)


def test_each_object_by_its_rule(tmp_path: Path) -> None:
    _, monitor, snap = testing.start(world(tmp_path), StorageSource())
    ids = sorted(e.id for e in monitor.expectations())
    # fixed bodies (table, shelf) and classes without a rule (fruit) get none
    assert ids == [f"storage:stored({x})" for x in
                   ("bowl_1", "cereals_1", "cup_1", "ketchup_1", "milk_1", "plate_1")]
    cup = leaf(snap, "storage:stored(cup_1)")
    assert cup.normality == 1.0
    assert "cup_1 belongs in a Cupboard because Cup ⊑ Dishware and a Cupboard is a storage " \
           "place for Dishware" in cup.evidence
    # on the shelf, through the plate: a shelf is no place for dishware
    bowl = leaf(snap, "storage:stored(bowl_1)")
    assert bowl.evidence.startswith("found on plate_1 (Plate), on shelf_1 (Shelf): other "
                                    "storage place")
    assert bowl.normality == pytest.approx(0.1)
    # dry food on a shelf: one of its places, with the shelf's lower prior (0.5)
    cereals = leaf(snap, "storage:stored(cereals_1)")
    assert cereals.evidence.startswith("found on shelf_1 (Shelf): Shelf, P = 0.18")
    assert "a Shelf is a storage place for ShelfStable" in cereals.evidence
    assert cereals.normality == pytest.approx(0.18 + 0.1)
    # a type the world declares (Ketchup ⊑ Perishable) gets the rule of its superclass
    ketchup = leaf(snap, "storage:stored(ketchup_1)")
    assert ketchup.normality == 1.0
    assert "Ketchup ⊑ Perishable and a Refrigerator" in ketchup.evidence


def test_a_misplaced_object_is_a_violation_of_source_storage_on_the_cli(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = world(tmp_path, milk=ON_FLOOR)
    assert main(["check", str(path), "--source", "storage", "--format", "json"]) == 0
    report = json.loads(capsys.readouterr().out)
    worst = report["violations"][0]
    assert worst["id"] == "storage:stored(milk_1)"
    assert worst["source"] == "storage"
    assert worst["subjects"] == ["milk_1"]
    assert worst["statement"] == "milk_1 is put away in a Refrigerator"
    assert worst["normality"] == pytest.approx(0.01)
    assert REASON in worst["evidence"]
    assert worst["path"] == ["situation", "storage", "stored", "stored(milk_1)"]
    assert {v["id"] for v in report["violations"]} == {"storage:stored(milk_1)",
                                                       "storage:stored(bowl_1)",
                                                       "storage:stored(cereals_1)",
                                                       "storage:stored(plate_1)"}


def test_places_with_one_justification_are_named_in_one_sentence(tmp_path: Path) -> None:
    # the plate lies on the shelf, no place for dishware: all three places, one reason
    _, _, snap = testing.start(world(tmp_path), StorageSource())
    plate = leaf(snap, "storage:stored(plate_1)")
    assert plate.evidence.endswith(
        "plate_1 belongs in a Cupboard, a Dishwasher or a Drawer because Plate ⊑ Dishware "
        "and each is a storage place for Dishware")
    assert plate.evidence.count("belongs in") == 1


# ---------------------------------------------------------------------------------------------
# the context: expectations appear and disappear
# ---------------------------------------------------------------------------------------------

def test_switching_the_phase_adds_and_removes_the_expectations(tmp_path: Path) -> None:
    path = world(tmp_path, milk=ON_TABLE, context="{phase: breakfast}")
    _, monitor, snap = testing.start(path, StorageSource())
    assert monitor.expectations() == []
    assert snap.tree.find("storage:stored(milk_1)") is None  # a meal: milk on the table is fine
    snap = step(monitor, {"t": 1.0, "context": {"phase": "after_meal"}})
    assert leaf(snap, "storage:stored(milk_1)").normality == pytest.approx(0.04)
    assert len(monitor.expectations()) == 6
    snap = step(monitor, {"t": 2.0, "pose": {"milk_1": {"position": [3.6, 0.4, 0.9]}}})
    assert leaf(snap, "storage:stored(milk_1)").normality == 1.0
    snap = step(monitor, {"t": 3.0, "context": {"phase": "lunch"}})
    assert snap.tree.find("storage:stored(milk_1)") is None
    assert monitor.expectations() == []
    snap = step(monitor, {"t": 4.0, "context": {"phase": "night"}})
    assert leaf(snap, "storage:stored(milk_1)").normality == 1.0


def test_put_away_overrides_the_phase(tmp_path: Path) -> None:
    path = world(tmp_path, milk=ON_TABLE, context="{phase: breakfast, put_away: true}")
    _, monitor, snap = testing.start(path, StorageSource())
    assert leaf(snap, "storage:stored(milk_1)").normality == pytest.approx(0.04)
    step(monitor, {"t": 1.0, "context": {"put_away": False, "phase": "after_meal"}})
    assert monitor.expectations() == []


def test_a_phase_of_ones_own(tmp_path: Path) -> None:
    source = StorageSource(StorageConfig(put_away_phases=("bedtime",)))
    _, monitor, _ = testing.start(world(tmp_path), source)  # after_meal: not listed
    assert monitor.expectations() == []
    step(monitor, {"t": 1.0, "context": {"phase": "bedtime"}})
    assert len(monitor.expectations()) == 6


def test_an_object_not_seen_for_long_is_unknown(tmp_path: Path) -> None:
    _, monitor, _ = testing.start(world(tmp_path, milk=ON_FLOOR), StorageSource())
    snap = step(monitor, {"t": 61.0, "seen": ["cup_1"]})
    node = leaf(snap, "storage:stored(milk_1)")
    assert node.normality is None and node.status is Status.STALE
    snap = step(monitor, {"t": 62.0, "seen": ["milk_1"]})
    assert leaf(snap, "storage:stored(milk_1)").normality == pytest.approx(0.01)


def test_moving_in_and_out_of_the_fridge(tmp_path: Path) -> None:
    _, monitor, snap = testing.start(world(tmp_path, milk=ON_TABLE), StorageSource())
    assert leaf(snap, "storage:stored(milk_1)").normality == pytest.approx(0.04)
    snap = step(monitor, {"t": 1.0, "pose": {"milk_1": {"position": [3.6, 0.4, 0.9]}}})
    assert leaf(snap, "storage:stored(milk_1)").normality == 1.0
    snap = step(monitor, {"t": 2.0, "pose": {"milk_1": {"position": [2.0, 2.0, 0.1]}}})
    assert leaf(snap, "storage:stored(milk_1)").normality == pytest.approx(0.01)


# ---------------------------------------------------------------------------------------------
# other ontologies, and bad ones
# ---------------------------------------------------------------------------------------------

def test_rules_from_knowrob_beside_the_household_ontology(tmp_path: Path) -> None:
    require_data(KNOWROB_OWL)
    source = StorageSource(StorageConfig(
        ontology_files=(str(DEFAULT_ONTOLOGY), str(KNOWROB_OWL))))
    _, monitor, snap = testing.start(world(tmp_path, milk=IN_CUPBOARD), source)
    node = leaf(snap, "storage:stored(milk_1)")
    assert node.normality == pytest.approx(0.1)
    assert REASON in node.evidence
    assert leaf(snap, "storage:stored(cup_1)").normality == 1.0


@pytest.mark.parametrize("text, message", [
    ("@prefix ex: <https://example.org/x#> .\nex:A ex:b", "cannot parse as Turtle"),
    ("", None),  # an empty file parses: it simply has no rules
])
def test_a_broken_ontology_file_is_a_clear_error(tmp_path: Path, text: str,
                                                 message: str | None) -> None:
    path = tmp_path / "broken.ttl"
    path.write_text(text)
    if message is None:
        source = StorageSource(StorageConfig(ontology_files=(str(path),)))
        _, monitor, _ = testing.start(world(tmp_path), source)
        assert monitor.expectations() == []
        return
    with pytest.raises(InputError) as err:
        StorageSource(StorageConfig(ontology_files=(str(path),)))
    assert err.value.file == str(path)
    assert message in err.value.message


def test_bad_configuration_is_an_input_error() -> None:
    with pytest.raises(InputError, match="mode"):
        StorageConfig(mode="loud")
    with pytest.raises(InputError, match="priors.Shelf"):
        StorageConfig(priors={"Shelf": 0.0})
    with pytest.raises(InputError, match="p_other"):
        StorageConfig(p_other=0.5, p_elsewhere=0.5)


def test_the_configured_surfaces_hold_down_a_stack(tmp_path: Path) -> None:
    # the bowl stands on the plate, which stands on the shelf
    from kb_expect.sources.storage import locate

    scene, _, _ = testing.start(world(tmp_path), StorageSource())
    view = scene.view()
    places = ["Shelf", "Cupboard", "Refrigerator"]
    assert locate(view, "bowl_1", places).place == "Shelf"
    # with no surface places, resting on the shelf is not being on it, at any depth
    assert locate(view, "plate_1", places, surfaces=()).place is None
    assert locate(view, "bowl_1", places, surfaces=()).place is None


def test_what_it_rests_on_comes_from_naive_physics_when_it_runs(tmp_path: Path) -> None:
    pytest.importorskip("fcl")
    from kb_expect.sources.naive_physics import NaivePhysicsSource

    scene, monitor, snap = testing.start(world(tmp_path), StorageSource(), NaivePhysicsSource())
    assert scene.provides("resting_on")
    assert scene.on("bowl_1") == ("plate_1",)
    bowl = leaf(snap, "storage:stored(bowl_1)")
    assert bowl.evidence.startswith("found on plate_1 (Plate), on shelf_1 (Shelf)")
    snap = step(monitor, {"t": 1.0, "pose": {"cereals_1": {"position": [2.0, 2.0, 0.15]}}})
    assert scene.on("cereals_1") == ("floor",)
    assert leaf(snap, "storage:stored(cereals_1)").normality == pytest.approx(0.01)


def test_inside_a_hollow_storage_entity_without_a_region(tmp_path: Path) -> None:
    """What rests on the bottom of a hollow cupboard is in it, what stands on its top is
    not. (Resting on an inner part needs naive_physics: the placeholder ``on`` compares
    whole bounding boxes.)"""
    pytest.importorskip("fcl")
    from kb_expect.sources.naive_physics import NaivePhysicsSource

    path = tmp_path / "hollow.yaml"
    path.write_text("""\
format: kb-expect/world@1
name: hollow
context: {phase: night}
entities:
  - id: cupboard_1
    type: Cupboard
    pose: {position: [0.0, 0.0, 0.5]}
    parts:
      - {shape: {box: {size: [0.5, 0.8, 0.02]}}, pose: {position: [0.0, 0.0, -0.49]}}
      - {shape: {box: {size: [0.5, 0.8, 0.02]}}, pose: {position: [0.0, 0.0, 0.49]}}
    mass: 0
  - id: cup_in
    type: Cup
    pose: {position: [0.0, 0.0, 0.07]}
    shape: {cylinder: {radius: 0.04, height: 0.10}}
    mass: 0.2
  - id: cup_on
    type: Cup
    pose: {position: [0.0, 0.0, 1.05]}
    shape: {cylinder: {radius: 0.04, height: 0.10}}
    mass: 0.2
""")
    scene, _, snap = testing.start(path, StorageSource(), NaivePhysicsSource())
    assert scene.on("cup_in") == ("cupboard_1",)  # on the bottom board, the centre above
    assert scene.related("supported_by", "cup_in") == ("cupboard_1",)
    inside = leaf(snap, "storage:stored(cup_in)")
    assert inside.evidence.startswith("found inside cupboard_1 (Cupboard): Cupboard")
    assert inside.normality == 1.0
    on_top = leaf(snap, "storage:stored(cup_on)")
    assert on_top.evidence.startswith("found on cupboard_1 (Cupboard), in no storage place")
    assert on_top.normality == pytest.approx(0.04)


def test_importing_the_source_loads_no_rdflib() -> None:
    assert testing.modules_loaded("import kb_expect.sources.storage, "
                                  "kb_expect.sources.storage.rules, "
                                  "kb_expect.io.semantic_map", ["rdflib"]) == []
