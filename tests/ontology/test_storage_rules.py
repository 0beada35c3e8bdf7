"""Storage rules read from OWL restrictions, with the real rdflib, the household ontology and
KnowRob's knowrob_hydro.owl; hostile ontology files."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

pytest.importorskip("rdflib")

from kb_expect.errors import InputError  # noqa: E402
from kb_expect.ontology.hierarchy import DEFAULT_ONTOLOGY, Ontology, default_ontology, local_name  # noqa: E402
from kb_expect.sources.storage.rules import StorageRules  # noqa: E402
from kb_expect.testing import require_data, shared_data

DATA = shared_data()
KNOWROB_OWL = DATA / "knowrob" / "knowrob_hydro.owl"


@pytest.fixture(scope="module")
def rules() -> StorageRules:
    return StorageRules.of(default_ontology())


@pytest.fixture(scope="module")
def knowrob() -> StorageRules:
    require_data(KNOWROB_OWL)
    return StorageRules.of(Ontology.load([KNOWROB_OWL]))


def places(rules: StorageRules, cls: str) -> list[str]:
    return [p.place for p in rules.places_of(cls)]


# ---------------------------------------------------------------------------------------------
# Each rule of the household ontology, with its reason
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("cls, expected", [
    ("Milk", ["Refrigerator"]), ("Butter", ["Refrigerator"]), ("Cheese", ["Refrigerator"]),
    ("Yogurt", ["Refrigerator"]), ("Meat", ["Refrigerator"]), ("Egg", ["Refrigerator"]),
    ("Juice", ["Refrigerator"]), ("PreparedFood", ["Refrigerator"]),
    ("FrozenFood", ["Freezer"]),
    ("Cup", ["Cupboard", "Dishwasher", "Drawer"]), ("Mug", ["Cupboard", "Dishwasher", "Drawer"]),
    ("Plate", ["Cupboard", "Dishwasher", "Drawer"]), ("Bowl", ["Cupboard", "Dishwasher", "Drawer"]),
    ("Glass", ["Cupboard", "Dishwasher", "Drawer"]),
    ("Fork", ["Drawer"]), ("Knife", ["Drawer"]), ("Spoon", ["Drawer"]), ("Cutlery", ["Drawer"]),
    ("Cereals", ["Cupboard", "Pantry", "Shelf"]), ("Pasta", ["Cupboard", "Pantry", "Shelf"]),
    ("Bread", ["Cupboard", "Pantry", "Shelf"]), ("Water", ["Cupboard", "Pantry", "Shelf"]),
    ("CannedFood", ["Cupboard", "Pantry", "Shelf"]),
    # no rule: not food or tableware, or no agreed place
    ("Table", []), ("Person", []), ("Fruit", []), ("Jam", []), ("Drink", []), ("Food", []),
    ("Nosuch", []),
])
def test_storage_places_of_each_class(rules: StorageRules, cls: str, expected: list[str]) -> None:
    assert places(rules, cls) == expected


def test_the_household_rules_as_stated(rules: StorageRules) -> None:
    stated = [(r.place, r.property, r.stored_text()) for r in rules.rules]
    assert stated == [
        ("Cupboard", "StoragePlaceFor", "Dishware"),
        ("Cupboard", "StoragePlaceFor", "ShelfStable"),
        ("Cupboard", "storedAtPlace", "Dishware"),
        ("Dishwasher", "StoragePlaceFor", "Dishware"),
        ("Drawer", "StoragePlaceFor", "Cutlery or Dishware"),
        ("Freezer", "StoragePlaceFor", "FrozenFood"),
        ("Pantry", "StoragePlaceFor", "ShelfStable"),
        ("Refrigerator", "StoragePlaceFor", "Perishable"),
        ("Shelf", "StoragePlaceFor", "ShelfStable"),
    ]
    assert rules.skipped == ()


@pytest.mark.parametrize("cls, place, because", [
    ("Milk", "Refrigerator",
     "Milk ⊑ DairyProduct ⊑ Perishable and a Refrigerator is a storage place for Perishable"),
    ("Egg", "Refrigerator", "Egg ⊑ Perishable and a Refrigerator is a storage place for "
                            "Perishable"),
    ("FrozenFood", "Freezer", "a Freezer is a storage place for FrozenFood"),
    ("Plate", "Cupboard", "Plate ⊑ Dishware and a Cupboard is a storage place for Dishware"),
    ("Pasta", "Cupboard", "Pasta ⊑ DryFood ⊑ ShelfStable and a Cupboard is a storage place "
                          "for ShelfStable"),
    ("Bowl", "Dishwasher", "Bowl ⊑ Dishware and a Dishwasher is a storage place for Dishware"),
    ("Spoon", "Drawer", "Spoon ⊑ Cutlery and a Drawer is a storage place for Cutlery"),
    ("Glass", "Drawer", "Glass ⊑ Dishware and a Drawer is a storage place for Dishware"),
    ("Water", "Pantry", "Water ⊑ ShelfStable and a Pantry is a storage place for ShelfStable"),
    ("CannedFood", "Shelf", "CannedFood ⊑ ShelfStable and a Shelf is a storage place for "
                            "ShelfStable"),
])
def test_each_rule_with_its_reason(rules: StorageRules, cls: str, place: str,
                                   because: str) -> None:
    found = {p.place: p for p in rules.places_of(cls)}
    assert found[place].because() == because
    assert found[place].reason(f"{cls.lower()}_1") == (
        f"{cls.lower()}_1 belongs in a {place} because {because}")


def test_the_reason_names_the_chain_and_the_rule(rules: StorageRules) -> None:
    (milk,) = rules.places_of("Milk")
    assert milk.reason("milk_1") == (
        "milk_1 belongs in a Refrigerator because Milk ⊑ DairyProduct ⊑ Perishable and a "
        "Refrigerator is a storage place for Perishable")
    assert milk.chains == (("Milk", "DairyProduct", "Perishable"),)
    assert milk.rule.property == "StoragePlaceFor"
    fork = rules.places_of("Fork")[0]
    assert fork.because() == ("Fork ⊑ Cutlery and a Drawer is a storage place for "
                              "Cutlery")
    assert fork.rule.stored_text() == "Cutlery or Dishware"  # the union on Drawer
    frozen = rules.places_of("FrozenFood")[0]
    assert frozen.because() == "a Freezer is a storage place for FrozenFood"


def test_a_rule_on_the_stored_class_reads_as_stored_at(tmp_path: Path) -> None:
    path = tmp_path / "inverse.ttl"
    path.write_text(PREFIXES + """
ex:Vessel a owl:Class ; rdfs:subClassOf [ a owl:Restriction ;
    owl:onProperty knowrob:storedAtPlace ; owl:someValuesFrom ex:Cupboard ] .
ex:Cup a owl:Class ; rdfs:subClassOf ex:Vessel .
ex:Cupboard a owl:Class .
""")
    rules = StorageRules(Ontology.load([path]))
    (cup,) = rules.places_of("Cup")
    assert cup.reason("cup_1") == ("cup_1 belongs in a Cupboard because Cup ⊑ Vessel and a "
                                   "Vessel is stored at a Cupboard")


def test_placement_rules_come_from_the_ontology(rules: StorageRules) -> None:
    (floor,) = rules.forbidden_for("Fork")
    assert floor.place == "Floor"
    assert floor.chain == ("Fork", "Cutlery", "Tableware", "KitchenItem")
    assert floor.reason("fork_1").endswith("a KitchenItem is never placed on a Floor")
    assert rules.forbidden_for("Table") == ()
    assert rules.forbidden_for("Box") == ()


def test_rules_are_read_not_written_in_code(tmp_path: Path) -> None:
    """A different ontology gives different rules: nothing is hard-coded."""
    path = tmp_path / "other.ttl"
    path.write_text(PREFIXES + """
ex:Thing a owl:Class .
ex:Sock a owl:Class ; rdfs:subClassOf ex:Clothing .
ex:Clothing a owl:Class ; rdfs:subClassOf ex:Thing ,
    [ a owl:Class ; owl:complementOf [ a owl:Restriction ; owl:onProperty kbx:placedOn ;
                                       owl:someValuesFrom ex:Table ] ] .
ex:Wardrobe a owl:Class ; rdfs:subClassOf [ a owl:Restriction ;
    owl:onProperty knowrob:typePrimaryFunction-StoragePlaceFor ; owl:someValuesFrom ex:Clothing ] .
ex:Table a owl:Class .
""")
    rules = StorageRules(Ontology.load([path]))
    assert places(rules, "Sock") == ["Wardrobe"]
    assert [f.place for f in rules.forbidden_for("Sock")] == ["Table"]
    assert rules.places() == ["Wardrobe"]


PREFIXES = """@prefix owl: <http://www.w3.org/2002/07/owl#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
@prefix knowrob: <http://knowrob.org/kb/knowrob.owl#> .
@prefix kbx: <https://kb-expect.dev/ontology/household#> .
@prefix ex: <https://example.org/x#> .
"""


def test_union_intersection_and_unreadable_fillers(tmp_path: Path) -> None:
    path = tmp_path / "forms.ttl"
    path.write_text(PREFIXES + """
ex:A a owl:Class . ex:B a owl:Class . ex:C a owl:Class .
ex:AB a owl:Class ; rdfs:subClassOf ex:A , ex:B .
ex:OnlyA a owl:Class ; rdfs:subClassOf ex:A .
ex:Either a owl:Class ; rdfs:subClassOf [ a owl:Restriction ;
    owl:onProperty knowrob:typePrimaryFunction-StoragePlaceFor ;
    owl:someValuesFrom [ a owl:Class ; owl:unionOf ( ex:A ex:C ) ] ] .
ex:Both a owl:Class ; rdfs:subClassOf [ a owl:Restriction ;
    owl:onProperty knowrob:typePrimaryFunction-StoragePlaceFor ;
    owl:someValuesFrom [ a owl:Class ; owl:intersectionOf ( ex:A ex:B ) ] ] .
# the restriction as one conjunct of an intersection the place is equal to
ex:Defined a owl:Class ; owl:equivalentClass [ a owl:Class ; owl:intersectionOf (
    ex:C [ a owl:Restriction ; owl:onProperty knowrob:typePrimaryFunction-StoragePlaceFor ;
           owl:someValuesFrom ex:B ] ) ] .
# a filler that needs more than the class hierarchy: skipped, and said so
ex:Odd a owl:Class ; rdfs:subClassOf [ a owl:Restriction ;
    owl:onProperty knowrob:typePrimaryFunction-StoragePlaceFor ;
    owl:someValuesFrom [ a owl:Class ; owl:intersectionOf ( ex:A
        [ a owl:Restriction ; owl:onProperty ex:p ; owl:someValuesFrom ex:B ] ) ] ] .
""")
    rules = StorageRules(Ontology.load([path]))
    assert places(rules, "OnlyA") == ["Either"]
    assert places(rules, "AB") == ["Both", "Defined", "Either"]
    assert places(rules, "C") == ["Either"]
    assert places(rules, "B") == ["Defined"]
    both = {p.place: p for p in rules.places_of("AB")}["Both"]
    assert both.because() == "AB ⊑ A and AB ⊑ B and a Both is a storage place for A and B"
    assert len(rules.skipped) == 1 and rules.skipped[0].startswith("Odd:")


# ---------------------------------------------------------------------------------------------
# KnowRob: the same answers for the classes both know
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("cls, expected", [
    ("CowsMilk-Product", ["Refrigerator"]), ("Butter", ["Refrigerator"]),
    ("Cheese", ["Refrigerator"]), ("Yogurt", ["Refrigerator"]), ("Meat", ["Refrigerator"]),
    ("Cup", ["Cupboard", "Dishwasher", "Drawer"]),
    ("DinnerPlate", ["Cupboard", "Dishwasher", "Drawer"]),
    ("Bowl-Eating", ["Cupboard", "Dishwasher", "Drawer"]),
    ("Fork-SilverwarePiece", ["Drawer"]), ("Spoon-SilverwarePiece", ["Drawer"]),
    ("Milk", []),  # KnowRob's plain Milk is only a Drink
])
def test_knowrob_storage_places(knowrob: StorageRules, cls: str, expected: list[str]) -> None:
    assert places(knowrob, cls) == expected


def test_knowrob_reason(knowrob: StorageRules) -> None:
    (milk,) = knowrob.places_of("CowsMilk-Product")
    assert milk.because() == ("CowsMilk-Product ⊑ DairyProduct ⊑ Perishable and a "
                              "Refrigerator is a storage place for Perishable")
    assert knowrob.skipped == ()
    assert len(knowrob.rules) == 6  # the five restrictions on places and FoodVessel's


def test_household_rules_equal_knowrob_where_knowrob_has_a_rule(
        rules: StorageRules, knowrob: StorageRules) -> None:
    """Every household class linked to KnowRob: where KnowRob's rules give places for the
    linked class, the household rules give the same places (mapped to KnowRob's IRIs).
    Where KnowRob has no rule, the household ontology may add one: those are listed."""
    onto = default_ontology()
    compared, extended = [], []
    for cls in onto.classes():
        iri = onto.knowrob_class(cls)
        if iri is None:
            continue
        ours = set()
        for p in rules.places_of(cls):
            place_iri = onto.knowrob_class(p.place)  # Pantry has none: its own name
            ours.add(local_name(place_iri) if place_iri else p.place)
        theirs = set(places(knowrob, local_name(iri)))
        if theirs:
            assert ours == theirs, cls
            compared.append(cls)
        elif ours:
            extended.append(cls)
    assert {"Milk", "Butter", "Cheese", "Cup", "Plate", "Bowl", "Fork", "Spoon",
            "Knife"} <= set(compared)
    assert len(compared) == 18
    # the rules kb-expect adds where KnowRob is silent (documented in household.ttl)
    assert sorted(extended) == ["Bread", "CannedFood", "Cereals", "CookingOil", "Egg", "Juice",
                                "Pasta", "Rice", "SoftDrink", "Sugar", "Water"]


def test_knowrob_beside_the_household_ontology(rules: StorageRules) -> None:
    require_data(KNOWROB_OWL)
    both = StorageRules(Ontology.load([DEFAULT_ONTOLOGY, KNOWROB_OWL]))
    for cls in ("Milk", "Butter", "Cheese", "Cup", "Plate", "Fork", "Spoon", "Cereals"):
        assert places(both, cls) == places(rules, cls), cls
    assert places(both, "CowsMilk-Product") == ["Refrigerator"]
    assert places(both, "DinnerPlate") == ["Cupboard", "Dishwasher", "Drawer"]


# ---------------------------------------------------------------------------------------------
# Hostile files: bounded, clean errors
# ---------------------------------------------------------------------------------------------

RDF_HEAD = ("<rdf:RDF xmlns:rdf='http://www.w3.org/1999/02/22-rdf-syntax-ns#'\n"
            " xmlns:rdfs='http://www.w3.org/2000/01/rdf-schema#'\n"
            " xmlns:owl='http://www.w3.org/2002/07/owl#'>\n")


def billion_laughs() -> str:
    entities = ['<!ENTITY lol0 "lol">'] + [
        f'<!ENTITY lol{i} "{f"&lol{i - 1};" * 10}">' for i in range(1, 10)]
    return ("<?xml version='1.0'?>\n<!DOCTYPE rdf:RDF [\n" + "\n".join(entities) + "\n]>\n"
            + RDF_HEAD + "<owl:Class rdf:about='https://example.org/x#A'>"
            "<rdfs:label>&lol9;</rdfs:label></owl:Class>\n</rdf:RDF>\n")


def test_billion_laughs_after_a_long_prolog_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "late.owl"
    text = billion_laughs().replace("<?xml version='1.0'?>\n",
                                    "<?xml version='1.0'?>\n<!--" + "x" * 10_000 + "-->\n")
    path.write_text(text)
    with pytest.raises(InputError, match="refers to other entities"):
        Ontology.load([path])


def test_billion_laughs_is_refused_at_once(tmp_path: Path) -> None:
    path = tmp_path / "lol.owl"
    path.write_text(billion_laughs())
    started = time.perf_counter()
    with pytest.raises(InputError) as err:
        Ontology.load([path])
    assert time.perf_counter() - started < 5.0  # unguarded, rdflib spends minutes on it
    assert err.value.file == str(path)
    assert err.value.line == 4
    assert "entity 'lol1' refers to other entities" in err.value.message


@pytest.mark.parametrize("dtd, message", [
    ('<!ENTITY % pe "x">', "parameter entity 'pe'"),
    ('<!ENTITY big "' + "x" * 5000 + '">', "entity 'big' is 5000 bytes long"),
    ('<!FOO bar>', "cannot check the XML document type declaration"),
])
def test_other_dangerous_dtds_are_refused(tmp_path: Path, dtd: str, message: str) -> None:
    path = tmp_path / "dtd.owl"
    path.write_text(f"<?xml version='1.0'?>\n<!DOCTYPE rdf:RDF [\n{dtd}\n]>\n{RDF_HEAD}"
                    "</rdf:RDF>\n")
    with pytest.raises(InputError, match="dtd.owl") as err:
        Ontology.load([path])
    assert message in err.value.message


def test_namespace_entities_as_owl_tools_write_them_are_fine(tmp_path: Path) -> None:
    path = tmp_path / "ns.owl"
    path.write_text("<?xml version='1.0'?>\n<!DOCTYPE rdf:RDF [\n"
                    "  <!ENTITY ex 'https://example.org/x#' >\n"
                    "  <!-- a comment -->\n  <!ENTITY owl \"http://www.w3.org/2002/07/owl#\" >\n"
                    "]>\n" + RDF_HEAD + "<owl:Class rdf:about='&ex;A'/>\n</rdf:RDF>\n")
    assert Ontology.load([path]).iri("A") == "https://example.org/x#A"


def test_an_external_entity_is_never_read(tmp_path: Path) -> None:
    secret = tmp_path / "secret.txt"
    secret.write_text("TOP-SECRET-42")
    path = tmp_path / "xxe.owl"
    path.write_text(f"<?xml version='1.0'?>\n<!DOCTYPE rdf:RDF [\n"
                    f"<!ENTITY xxe SYSTEM '{secret.as_uri()}'>\n]>\n{RDF_HEAD}"
                    "<owl:Class rdf:about='https://example.org/x#A'>"
                    "<rdfs:label>&xxe;</rdfs:label></owl:Class>\n</rdf:RDF>\n")
    onto = Ontology.load([path])
    assert all("TOP-SECRET" not in str(o) for o in onto.graph.objects())


def test_deep_nesting_is_a_clean_error(tmp_path: Path) -> None:
    path = tmp_path / "deep.ttl"
    path.write_text("@prefix e: <https://example.org/x#> .\ne:a e:p "
                    + "[ e:p " * 20000 + "e:b" + " ]" * 20000 + " .\n")
    with pytest.raises(InputError, match="deep.ttl: cannot parse as Turtle"):
        Ontology.load([path])


def test_a_huge_file_is_refused_unread(tmp_path: Path) -> None:
    path = tmp_path / "huge.ttl"
    with path.open("wb") as f:
        f.truncate(60_000_000)  # sparse: nothing is written, nothing should be read
    with pytest.raises(InputError, match="more than the limit of 50000000"):
        Ontology.load([path])
