"""The household ontology and its loader, with the real rdflib."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("rdflib")

from kb_expect.errors import InputError  # noqa: E402
from kb_expect.ontology.hierarchy import (  # noqa: E402
    DEFAULT_ONTOLOGY,
    KNOWROB_NS,
    Ontology,
    default_ontology,
    local_name,
)
from kb_expect.testing import require_data, shared_data  # noqa: E402

HOUSEHOLD_CLASSES = [
    # asked for by name
    "Cup", "Mug", "Plate", "Bowl", "Fork", "Knife", "Spoon", "Milk", "Butter", "Cheese",
    "Yogurt", "Jam", "HazelnutSpread", "Cereals", "Bread", "Box", "Table", "Counter", "Shelf",
    "Refrigerator", "Freezer", "Cupboard", "Drawer", "Dishwasher", "Kitchen", "LivingRoom",
    "Bedroom", "Hallway", "Outside", "Door", "TV", "Person", "Robot", "Floor",
    # superclasses
    "PhysicalObject", "Region", "Agent", "KitchenItem", "Tableware", "Cutlery", "Food",
    "DairyProduct", "Perishable", "Spread", "Drink", "Container", "Furniture", "Fixture",
    "StoragePlace", "Appliance", "Room",
    # the commonly useful extras
    "Sink", "Stove", "Oven", "Pantry", "Chair", "Sofa", "Bed", "SmokeDetector", "Window",
    "Bathroom",
    # the storage rules' classes (issue 6)
    "Dishware", "Glass", "Meat", "Egg", "PreparedFood", "Juice", "FrozenFood", "ShelfStable",
    "DryFood", "Pasta", "Rice", "Flour", "Sugar", "Snack", "CannedFood", "CookingOil", "Water",
    "SoftDrink", "Produce", "Fruit", "Vegetable",
]




KNOWROB_OWL = shared_data() / "knowrob" / "knowrob_hydro.owl"


@pytest.fixture(scope="module")
def onto() -> Ontology:
    return default_ontology()


@pytest.fixture(scope="module")
def knowrob() -> Ontology:
    require_data(KNOWROB_OWL)
    return Ontology.load([KNOWROB_OWL])


@pytest.fixture
def no_network(monkeypatch: pytest.MonkeyPatch) -> None:
    """Any attempt to open a connection or resolve a name fails the test."""

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError(f"network access attempted: {args!r}")

    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)
    monkeypatch.setattr(socket, "getaddrinfo", refuse)


# ---------------------------------------------------------------------------------------------
# The household ontology
# ---------------------------------------------------------------------------------------------


def test_default_ontology_is_the_shipped_file() -> None:
    assert DEFAULT_ONTOLOGY.name == "household.ttl"
    assert DEFAULT_ONTOLOGY.is_file()
    assert default_ontology() is default_ontology()


@pytest.mark.parametrize("name", HOUSEHOLD_CLASSES)
def test_every_household_class_is_known(onto: Ontology, name: str) -> None:
    assert onto.known(name)
    assert name in onto.classes()
    assert onto.iri(name) == "https://kb-expect.dev/ontology/household#" + name
    assert onto.label(name)


def test_classes_are_sorted_and_complete(onto: Ontology) -> None:
    names = onto.classes()
    assert names == sorted(names)
    assert set(HOUSEHOLD_CLASSES) == set(names)
    assert len(onto) == len(names)


def test_no_class_is_an_orphan(onto: Ontology) -> None:
    roots = {"PhysicalObject", "Region", "Agent"}
    for name in onto.classes():
        assert onto.superclasses(name) & roots, name
    assert {n for n in onto.classes() if not onto.direct_superclasses(n)} == roots


@pytest.mark.parametrize("name, cls", [
    ("Milk", "Food"), ("Milk", "DairyProduct"), ("Milk", "Perishable"), ("Milk", "KitchenItem"),
    ("Milk", "Drink"), ("Butter", "Spread"), ("Butter", "Perishable"), ("Jam", "Spread"),
    ("Fork", "Cutlery"), ("Fork", "KitchenItem"), ("Knife", "Tableware"), ("Cup", "Tableware"),
    ("Refrigerator", "StoragePlace"), ("Refrigerator", "Appliance"),
    ("Refrigerator", "PhysicalObject"), ("Refrigerator", "Region"), ("Cupboard", "Furniture"),
    ("Kitchen", "Room"), ("Kitchen", "Region"), ("Outside", "Region"), ("Pantry", "Room"),
    ("Person", "Agent"), ("Robot", "Agent"), ("Table", "Furniture"), ("Door", "Furniture"),
    ("Box", "Container"), ("TV", "Appliance"), ("Cup", "Cup"),
])
def test_is_a(onto: Ontology, name: str, cls: str) -> None:
    assert onto.is_a(name, cls)
    assert cls in onto.superclasses(name)
    assert name in onto.subclasses(cls)


@pytest.mark.parametrize("name, cls", [
    ("Table", "KitchenItem"), ("Food", "Milk"), ("Bread", "Perishable"),
    ("Person", "PhysicalObject"), ("Kitchen", "PhysicalObject"), ("Cup", "Food"),
    ("Nosuch", "Food"), ("Cup", "Nosuch"),
])
def test_is_not_a(onto: Ontology, name: str, cls: str) -> None:
    assert not onto.is_a(name, cls)
    assert onto.chain(name, cls) is None


def test_chain_is_a_shortest_path(onto: Ontology) -> None:
    assert onto.chain("Milk", "Perishable") == ["Milk", "DairyProduct", "Perishable"]
    assert onto.chain("Fork", "KitchenItem") == ["Fork", "Cutlery", "Tableware", "KitchenItem"]
    assert onto.chain("Milk", "Milk") == ["Milk"]
    for name in onto.classes():
        for cls in onto.superclasses(name):
            path = onto.chain(name, cls)
            assert path is not None and path[0] == name and path[-1] == cls
            for sub, sup in zip(path, path[1:], strict=False):
                assert sup in onto.direct_superclasses(sub)


def test_superclasses_include_the_class_and_are_transitive(onto: Ontology) -> None:
    assert onto.superclasses("Fork") == {"Fork", "Cutlery", "Tableware", "KitchenItem",
                                         "PhysicalObject"}
    assert onto.direct_superclasses("Milk") == {"DairyProduct", "Drink"}
    assert onto.subclasses("Cutlery") == {"Cutlery", "Fork", "Knife", "Spoon"}


def test_unknown_names(onto: Ontology) -> None:
    assert not onto.known("Mlik")
    assert onto.knowrob_class("Mlik") is None
    with pytest.raises(InputError, match=r"unknown ontology class 'Mlik'.*'Milk'"):
        onto.superclasses("Mlik")
    with pytest.raises(InputError):
        onto.subclasses("Mlik")
    with pytest.raises(InputError):
        onto.label("Mlik")


def test_labels(onto: Ontology) -> None:
    assert onto.label("HazelnutSpread") == "hazelnut spread"
    assert onto.label("TV") == "television"


def test_knowrob_links(onto: Ontology) -> None:
    expected = {"Cup": "Cup", "Milk": "CowsMilk-Product", "Refrigerator": "Refrigerator",
                "Table": "Table-PieceOfFurniture", "Drawer": "Drawer", "Cupboard": "Cupboard",
                "Fork": "Fork-SilverwarePiece", "Plate": "DinnerPlate", "Bowl": "Bowl-Eating"}
    for name, knowrob_name in expected.items():
        assert onto.knowrob_class(name) == KNOWROB_NS + knowrob_name
    assert onto.knowrob_class("HazelnutSpread") is None


def test_every_knowrob_link_names_a_knowrob_class(onto: Ontology, knowrob: Ontology) -> None:
    linked = {name: iri for name in onto.classes()
              if (iri := onto.knowrob_class(name)) is not None}
    assert len(linked) > 30
    for name, iri in linked.items():
        assert knowrob.known(local_name(iri)), f"{name} -> {iri}"
        assert knowrob.iri(local_name(iri)) == iri


# ---------------------------------------------------------------------------------------------
# Declared classes
# ---------------------------------------------------------------------------------------------


def test_with_classes_adds_declared_types(onto: Ontology) -> None:
    more = onto.with_classes({"Toaster": ["Appliance", "KitchenItem"], "Bagel": ["Bread"],
                              "Gadget": []})
    assert more.is_a("Toaster", "PhysicalObject") and more.is_a("Toaster", "KitchenItem")
    assert more.is_a("Bagel", "Food")
    assert "Bagel" in more.subclasses("Food")
    assert more.chain("Bagel", "KitchenItem") == ["Bagel", "Bread", "Food", "KitchenItem"]
    assert more.direct_superclasses("Gadget") == frozenset()
    assert more.label("Toaster") == "Toaster"
    assert more.knowrob_class("Toaster") is None
    assert not onto.known("Toaster") and "Toaster" not in onto.subclasses("Appliance")
    assert onto.with_classes({}) is onto


def test_with_classes_may_refer_to_other_declared_types(onto: Ontology) -> None:
    more = onto.with_classes({"Espresso": ["Coffee"], "Coffee": ["Drink"]})
    assert more.chain("Espresso", "Food") == ["Espresso", "Coffee", "Drink", "Food"]


@pytest.mark.parametrize("known", [{"Box": ["KitchenItem"]}, {"Cup": ["Floor"]}])
def test_with_classes_refuses_to_redeclare_a_known_class(onto: Ontology, known: dict) -> None:
    # a world must not change what a known class means for every source (Cup ⊑ Floor)
    (name,) = known
    with pytest.raises(InputError, match="already a class of the ontology") as info:
        onto.with_classes(known)
    assert info.value.field == f"types.{name}"
    assert not onto.is_a(name, known[name][0])


@pytest.mark.parametrize(("extra", "cycle"), [
    ({"A": ["B"], "B": ["A", "Food"]}, "A ⊑ B ⊑ A"),
    ({"Zed": ["Zed"]}, "Zed ⊑ Zed"),
    ({"P": ["Q"], "Q": ["R"], "R": ["P"], "S": ["P"]}, "P ⊑ Q ⊑ R ⊑ P"),
])
def test_with_classes_refuses_cycles(onto: Ontology, extra: dict, cycle: str) -> None:
    with pytest.raises(InputError, match="form a cycle") as info:
        onto.with_classes(extra)
    assert cycle in str(info.value)


def test_with_classes_accepts_a_long_chain_of_declared_classes(onto: Ontology) -> None:
    # the cycle search is iterative: 5,000 declared classes in a chain are fine
    chain = {f"C{i}": [f"C{i + 1}"] for i in range(5000)} | {"C5000": ["Food"]}
    assert onto.with_classes(chain).is_a("C0", "Food")


def test_with_classes_rejects_an_unknown_superclass(onto: Ontology) -> None:
    with pytest.raises(InputError, match="'Aplliance'") as info:
        onto.with_classes({"Toaster": ["Aplliance"]})
    assert info.value.field == "types.Toaster"
    assert "'Appliance'" in str(info.value)  # the suggestion


@pytest.mark.parametrize("extra", [{"Toaster": "Appliance"}, {"Toaster": [3]}, {"": []},
                                   {"Toaster": None}])
def test_with_classes_rejects_malformed_declarations(onto: Ontology, extra: dict) -> None:
    with pytest.raises(InputError):
        onto.with_classes(extra)


# ---------------------------------------------------------------------------------------------
# Loading other files
# ---------------------------------------------------------------------------------------------


def test_knowrob_loads_fast_and_says_milk_is_perishable() -> None:
    require_data(KNOWROB_OWL)
    start = time.perf_counter()
    knowrob = Ontology.load([KNOWROB_OWL])
    assert time.perf_counter() - start < 5.0
    assert len(knowrob) > 800
    # knowrob_hydro.owl: CowsMilk-Product ⊑ DairyProduct, Drink; DairyProduct ⊑ Food, Perishable
    assert knowrob.direct_superclasses("CowsMilk-Product") == {"DairyProduct", "Drink"}
    assert knowrob.is_a("CowsMilk-Product", "Perishable")
    assert knowrob.is_a("CowsMilk-Product", "FoodOrDrink")
    assert knowrob.chain("CowsMilk-Product", "Perishable") == [
        "CowsMilk-Product", "DairyProduct", "Perishable"]
    # the file's Milk is only a Drink, which is why the household Milk links to CowsMilk-Product
    assert not knowrob.is_a("Milk", "DairyProduct")
    assert knowrob.is_a("Milk", "Drink")
    assert knowrob.knowrob_class("Cup") == KNOWROB_NS + "Cup"
    assert not knowrob.known("Thing")  # owl:Thing is not a household class


def test_loading_two_files_merges_by_local_name(knowrob: Ontology) -> None:
    both = Ontology.load([DEFAULT_ONTOLOGY, KNOWROB_OWL])
    assert both.iri("Cup").startswith("https://kb-expect.dev/")  # the first file wins
    assert both.is_a("Cup", "Tableware") and both.is_a("Cup", "DrinkingVessel")
    assert both.is_a("Table-PieceOfFurniture", "FurniturePiece")
    assert len(both) < len(default_ontology()) + len(knowrob)


def test_a_broken_turtle_file_is_an_input_error(tmp_path: Path) -> None:
    path = tmp_path / "broken.ttl"
    path.write_text("@prefix kbx: <https://kb-expect.dev/ontology/household#> .\n"
                    "kbx:A a kbx:B\n"
                    "kbx:C a kbx:D .\n")
    with pytest.raises(InputError) as info:
        Ontology.load([path])
    error = info.value
    assert error.file == str(path)
    assert error.line == 3
    assert str(path) in str(error)
    assert "cannot parse as Turtle" in error.message and "Bad syntax" in error.message
    assert "\n" not in str(error) and "Traceback" not in str(error)
    assert error.__cause__ is None and error.__suppress_context__


@pytest.mark.parametrize("name, text", [
    ("broken.owl", "<rdf:RDF xmlns:rdf='http://www.w3.org/1999/02/22-rdf-syntax-ns#'>"),
    ("broken.nt", "<a> <b> .\n"),
    ("unbound.ttl", "kbx:A a kbx:B .\n"),
])
def test_other_broken_files(tmp_path: Path, name: str, text: str) -> None:
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(InputError) as info:
        Ontology.load([path])
    assert info.value.file == str(path)
    assert "\n" not in str(info.value)


def test_a_file_that_is_not_text(tmp_path: Path) -> None:
    path = tmp_path / "binary.ttl"
    path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(InputError, match="not UTF-8"):
        Ontology.load([path])


def test_a_missing_file_is_an_input_error(tmp_path: Path) -> None:
    path = tmp_path / "nosuch.ttl"
    with pytest.raises(InputError, match="no such ontology file") as info:
        Ontology.load([path])
    assert info.value.file == str(path)


def test_an_unknown_suffix_is_an_input_error(tmp_path: Path) -> None:
    path = tmp_path / "onto.json"
    path.write_text("{}")
    with pytest.raises(InputError, match="unknown ontology format '.json'"):
        Ontology.load([path])


def test_no_files_is_an_input_error() -> None:
    with pytest.raises(InputError):
        Ontology.load([])


def test_a_file_over_max_bytes_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "big.ttl"
    path.write_text("@prefix kbx: <https://kb-expect.dev/ontology/household#> .\n"
                    + "kbx:A a <http://www.w3.org/2002/07/owl#Class> .\n" * 100)
    with pytest.raises(InputError, match="limit of 1000") as info:
        Ontology.load([path], max_bytes=1000)
    assert info.value.file == str(path)
    assert Ontology.load([path], max_bytes=path.stat().st_size).known("A")


def test_owl_imports_are_not_followed(tmp_path: Path, no_network: None) -> None:
    path = tmp_path / "importing.ttl"
    path.write_text(
        "@prefix owl: <http://www.w3.org/2002/07/owl#> .\n"
        "@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .\n"
        "@prefix ex: <http://example.invalid/x.owl#> .\n"
        "@prefix my: <https://example.org/mine#> .\n"
        "<https://example.org/mine> a owl:Ontology ; owl:imports <http://example.invalid/x.owl> .\n"
        "my:Toaster a owl:Class ; rdfs:subClassOf ex:Appliance .\n")
    onto = Ontology.load([path])
    assert onto.known("Toaster")
    # the imported class is only what this file says about it: a name with no superclasses
    assert onto.direct_superclasses("Appliance") == frozenset()
    assert not onto.known("PhysicalObject")
    assert len(onto) == 2
    owl_imports = onto.graph.namespace_manager.expand_curie("owl:imports")
    assert len(list(onto.graph.objects(None, owl_imports))) == 1


def test_external_xml_entities_are_not_fetched(tmp_path: Path, no_network: None) -> None:
    path = tmp_path / "entity.owl"
    path.write_text(
        "<?xml version='1.0'?>\n"
        "<!DOCTYPE rdf:RDF [<!ENTITY remote SYSTEM 'http://example.invalid/x'>]>\n"
        "<rdf:RDF xmlns:rdf='http://www.w3.org/1999/02/22-rdf-syntax-ns#'\n"
        "         xmlns:rdfs='http://www.w3.org/2000/01/rdf-schema#'\n"
        "         xmlns:owl='http://www.w3.org/2002/07/owl#'>\n"
        "  <owl:Class rdf:about='https://example.org/mine#Toaster'>\n"
        "    <rdfs:label>&remote;</rdfs:label>\n"
        "  </owl:Class>\n"
        "</rdf:RDF>\n")
    assert Ontology.load([path]).known("Toaster")


def test_importing_the_module_does_not_import_rdflib() -> None:
    code = ("import sys, kb_expect.ontology.hierarchy as o; "
            "assert o.DEFAULT_ONTOLOGY.is_file(); "
            "assert 'rdflib' not in sys.modules, 'rdflib was imported'")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
