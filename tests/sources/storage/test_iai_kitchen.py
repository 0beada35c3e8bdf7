"""``kb-expect import-map`` on the real IAI kitchen map, and the storage source on the world
it made (``worlds/iai_kitchen.yaml``)."""

from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

pytest.importorskip("rdflib")

from kb_expect import testing  # noqa: E402
from kb_expect.cli.main import main  # noqa: E402
from kb_expect.errors import InputError  # noqa: E402
from kb_expect.io.semantic_map import import_map, read_map  # noqa: E402
from kb_expect.io.world import load_world  # noqa: E402
from kb_expect.sources.storage import StorageSource  # noqa: E402
from kb_expect.testing import leaf, require_data, shared_data, step  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
WORLD = ROOT / "worlds" / "iai_kitchen.yaml"
MAP = shared_data("knowrob", "iai_room_v1.owl")


@pytest.fixture(scope="module")
def owl() -> Path:
    require_data(MAP)
    return MAP


def test_regenerating_gives_the_committed_file(owl: Path, tmp_path: Path) -> None:
    out = tmp_path / "iai_kitchen.yaml"
    assert main(["import-map", str(owl), "--out", str(out)]) == 0
    assert out.read_text() == WORLD.read_text()
    assert import_map(owl, name="iai_kitchen") == WORLD.read_text()


def test_the_command_as_documented(owl: Path, tmp_path: Path) -> None:
    out = tmp_path / "kitchen.yaml"
    proc = subprocess.run([sys.executable, "-m", "kb_expect", "import-map", str(owl),
                           "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == {"map": str(owl), "out": str(out), "world": "kitchen",
                                       "entities": 49, "regions": 21, "storage_regions": 20}
    assert out.read_text().count("\n  - id: ") == 70
    assert "name: kitchen\n" in out.read_text()  # the name follows --out
    # without --out the world itself is printed
    proc = subprocess.run([sys.executable, "-m", "kb_expect", "import-map", str(owl),
                           "--name", "iai_kitchen"], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0 and proc.stdout == WORLD.read_text()


def test_the_parts_of_the_map(owl: Path) -> None:
    parts = read_map(owl)
    assert len(parts) == 49
    kinds = Counter(p.soma_type for p in parts)
    assert kinds["Drawer"] == 15 and kinds["Refrigerator"] == 1 and kinds["Cupboard"] == 3
    assert kinds["Countertop"] == 2 and kinds["Wall"] == 5 and kinds["DesignedHandle"] == 18
    # the handle the map left without an IRI is named after its shape region
    assert "drawer_island_left_upper_handle" in {p.name for p in parts}


def test_the_world_and_its_conventions() -> None:
    scene = load_world(WORLD)
    entities = {e.id: e for e in scene.entities()}
    assert len(entities) == 50  # 49 parts and the floor
    assert all(e.fixed for e in entities.values())
    # quaternion x y z w: the east wall is turned a quarter about z, so its 1 m width
    # (local y) runs along world x
    lo, hi = entities["kitchen_wall_east_1"].bounds()
    assert hi[0] - lo[0] == pytest.approx(1.0) and hi[1] - lo[1] == pytest.approx(0.01)
    # the fridge handle is turned about x: its 0.85 m width stands upright
    lo, hi = entities["drawer_fridge_upper_handle"].bounds()
    assert hi[2] - lo[2] == pytest.approx(0.85)
    # depth along x, width along y; translation is the centre: the sink-block drawers stack
    upper, middle = entities["drawer_sinkblock_upper"], entities["drawer_sinkblock_middle"]
    assert upper.bounds()[0][2] == pytest.approx(middle.bounds()[1][2], abs=0.006)
    assert upper.bounds()[1][0] - upper.bounds()[0][0] == pytest.approx(0.5)
    # storage places are hollow, with a region inside of the same class
    fridge = scene.region("drawer_fridge_upper_inside")
    assert fridge.type == "Refrigerator"
    assert list(fridge.size) == pytest.approx([0.46, 0.55, 0.93])
    types = Counter(r.type for r in scene.regions())
    assert types == {"Drawer": 15, "Cupboard": 3, "Refrigerator": 1, "Dishwasher": 1,
                     "Kitchen": 1}
    counter = entities["kitchen_island_counter_top"]
    assert counter.type == "Counter" and counter.shape is not None


def add(id: str, type: str, position: list[float], shape: dict) -> dict:
    return {"id": id, "type": type, "pose": {"position": position}, "shape": shape,
            "mass": 0.3}


def test_storage_checks_on_the_iai_kitchen() -> None:
    scene, monitor, _ = testing.start(WORLD, StorageSource())
    # the fridge's bottom wall has its top at 0.99 - 0.465 = 0.525 m
    milk = add("milk_1", "Milk", [1.4, -1.05, 0.626], {"box": {"size": [0.07, 0.07, 0.2]}})
    cup = add("cup_1", "Cup", [-1.1, 0.91, 0.476], {"cylinder": {"radius": 0.04,
                                                                 "height": 0.09}})
    fork = add("fork_1", "Fork", [1.4, 0.2, 0.14], {"box": {"size": [0.02, 0.18, 0.011]}})
    # the island's counter top is at 0.875 m
    butter = add("butter_1", "Butter", [-1.0, 1.6, 0.905], {"box": {"size": [0.1, 0.06,
                                                                              0.06]}})
    snap = step(monitor, {"t": 1.0, "add": [milk, cup, fork, butter],
                          "context": {"phase": "after_meal"}})
    assert scene.regions_of("milk_1")[0] == "drawer_fridge_upper_inside"
    assert leaf(snap, "storage:stored(milk_1)").normality == 1.0
    cup_leaf = leaf(snap, "storage:stored(cup_1)")
    assert cup_leaf.normality == 1.0
    assert cup_leaf.evidence.startswith("found in drawer_island_left_upper_inside (Drawer)")
    fork_leaf = leaf(snap, "storage:stored(fork_1)")  # in the dishwasher: not a fork's place
    assert fork_leaf.evidence.startswith("found in drawer_sinkblock_dishwasher_inside "
                                         "(Dishwasher): other storage place")
    assert fork_leaf.normality == pytest.approx(0.1)
    butter_leaf = leaf(snap, "storage:stored(butter_1)")
    assert butter_leaf.evidence.startswith("found on kitchen_island_counter_top (Counter), "
                                           "in no storage place: elsewhere")
    assert butter_leaf.normality == pytest.approx(0.04)
    snap = step(monitor, {"t": 2.0, "pose": {"butter_1": {"position": [1.4, -1.05, 0.56]}}})
    assert leaf(snap, "storage:stored(butter_1)").normality == 1.0
    # on top of a cupboard (the pancake table, a Cupboard in the map, top at 0.72 m) is
    # not in it
    snap = step(monitor, {"t": 3.0, "pose": {"cup_1": {"position": [-1.0, -0.45, 0.765]}}})
    assert scene.on("cup_1") == ("pancake_table",)
    cup_leaf = leaf(snap, "storage:stored(cup_1)")
    assert cup_leaf.evidence.startswith("found on pancake_table (Cupboard), in no storage "
                                        "place: elsewhere")
    assert cup_leaf.normality == pytest.approx(0.04)


def test_import_map_bad_input_exits_2(tmp_path: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nosuch.owl"
    assert main(["import-map", str(missing)]) == 2
    assert capsys.readouterr().err == f"error: {missing}: no such ontology file\n"
    empty = tmp_path / "empty.ttl"
    empty.write_text("@prefix ex: <https://example.org/x#> .\nex:a ex:b ex:c .\n")
    assert main(["import-map", str(empty)]) == 2
    assert "not a KnowRob semantic map" in capsys.readouterr().err
    broken = tmp_path / "broken.owl"
    broken.write_text("<rdf:RDF xmlns:rdf='http://www.w3.org/1999/02/22-rdf-syntax-ns#'>")
    assert main(["import-map", str(broken)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {broken}:1: cannot parse as RDF/XML") and err.count("\n") == 1


def test_a_malformed_pose_names_the_part(tmp_path: Path, owl: Path) -> None:
    bad = tmp_path / "bad.owl"
    bad.write_text(owl.read_text().replace(">1.4 0.9 0.75<", ">1.4 0.9<", 1))
    with pytest.raises(InputError, match="drawer_sinkblock_upper: knowrob:translation: "
                                         "expected 3 finite numbers"):
        read_map(bad)
    zero = tmp_path / "zero.owl"
    text = owl.read_text()
    at = text.index("drawer_sinkblock_upper\">")
    q = text.index(">0.0 0.0 0.0 1.0<", at)
    zero.write_text(text[:q] + ">0 0 0 0<" + text[q + len(">0.0 0.0 0.0 1.0<"):])
    with pytest.raises(InputError, match="drawer_sinkblock_upper: knowrob:quaternion is zero"):
        read_map(zero)


def test_import_map_without_rdflib_names_the_extra(owl: Path, tmp_path: Path) -> None:
    code = ("import sys; sys.modules['rdflib'] = None\n"
            "from kb_expect.cli.main import main\n"
            f"sys.exit(main(['import-map', {str(owl)!r}, '--out', {str(tmp_path / 'w.yaml')!r}]))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 2, run.stderr
    assert "Traceback" not in run.stderr
    assert "pip install 'kb-expect[ontology]'" in run.stderr
