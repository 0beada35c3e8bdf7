"""The ``storage`` source on real activities: BEHAVIOR-1K's kitchen tasks and TidyBot.

Five figures on the household ontology's rules (``ontology/household.ttl``), each with
what it measures and where it does not hold, and the TidyBot accuracy (below). Every one
runs the real monitor with the ``storage`` source alone, phase ``after_meal``, on worlds
built from the data (below).

1. **Coverage** (``bddl.covered`` of ``bddl.placements``): a BDDL placement is *covered*
   when the rules give its object's class at least one storage place. It measures
   :data:`LEXICON` and the ontology's reach together, on ten activities' objects (food
   and dishes); what is not covered gets no expectation at all.
2. **Goal placements normal** (``bddl.goal_normal`` of ``bddl.goal_covered``): of the
   covered goal placements, how many the source finds normal (normality 1) after the
   activity. The goals that are no storage (food served on a plate, dishes in the sink)
   are the ones it finds abnormal: the figure holds only for tidying goals.
3. **Off storage flagged** (``bddl.off_storage_flagged`` of ``bddl.off_storage_moved``;
   called ``init_flagged`` of ``init_changed_covered`` before, renamed because the old name
   claimed more): of the covered initial placements that the goal moves to a receptacle of
   another class, those lying in no storage place (on a counter, a table, a plate, in a
   sack), how many are flagged. Every such object scores 0.04 (0.01 over the floor)
   *whatever its class*: the figure measures the phase rule and :func:`locate`, not the
   ontology's places. A test shows it stays the same when the ontology puts dishware in
   the fridge. The data has no initial placement in a storage place that the goal moves
   to another (``bddl.in_storage_moved`` is 0), which is why figure 4 builds them.
4. **Wrong storage places** (``wrong_place``, per source of data): objects put *inside a
   storage place the data says is wrong* for them (milk in a cupboard, a plate in the
   fridge), and, as the control, into the one the data says is right. This is the figure
   that tests the ontology: it falls when a rule is wrong or missing (tested with altered
   copies of the ontology). The labels come from the data alone, never from the rules:

   - *BDDL* (ten activities): each goal placement of an object with a class whose
     receptacle chain ends in a storage place of :data:`DATA_PLACES` (a chicken in a box
     in the fridge is in the Refrigerator; :func:`storage_class`) is a *right* test. The
     goals use two storage places, Refrigerator and Cupboard, and never both for one
     class, so each is also a *wrong* test in the other place.
   - *TidyBot* (96 scenarios): within a scenario, each placement (seen or unseen) of an
     object with a class into a receptacle that is a storage place by
     :data:`TIDYBOT_PLACES` is a right test, and a wrong test for every other storage
     place among that scenario's receptacles into which the scenario puts no object of
     that class. These are one person's preferences each (this user's dishes go on the
     shelf, not in the cabinet): the figure measures how far the ontology's generic
     rules are from these users' sorting, not whether the rules are sound.

   Each test is a 6 cm box inside a region of its place's class (:func:`judge_places`).
   ``wrong.flagged``: wrong tests with normality below 1 (a violation in the tree; in
   ``pvalue`` mode another storage place scores 0.1), ``right.normal``: right tests with
   normality 1. The rates are over all tests, so a class no rule covers (fresh produce, a
   food box) counts as a miss in both (listed with ``"normality": null``);
   ``flagged_of_covered`` leaves them out. ``missed`` and ``not_normal`` name each
   class-in-place pair that went the other way. Where it does not hold: the BDDL labels
   cover two places only (nothing in the data says whether milk belongs in a drawer), and
   a right place can be flagged by its prior rather than its rules: a Shelf (prior 0.5) is
   less probable than a Cupboard or Pantry, so shelf-stable food on a shelf scores 0.28.
5. **Places precision and recall** (``bddl.places``): for each goal placement of an object
   with a class whose chain ends in a storage place g (as in 4), the rules' places of its
   class R (``StorageRules.places_of``). Summed over the *covered* ones (R not empty):
   ``precision`` = Σ|R ∩ {g}| / Σ|R|, the fraction of predicted places that are the goal's
   container; ``recall`` = Σ|R ∩ {g}| / their number, the fraction of goal containers
   predicted; ``recall_all`` divides by every such placement, covered or not;
   ``precision_offered`` = Σ|R ∩ {g}| / Σ|R ∩ O|, with O the classes of the activity's
   own objects, the predicted places the activity has at all. Precision is low by
   construction where the rules give several places and an activity offers one (a plate:
   Cupboard, Dishwasher or Drawer, in an activity with a cabinet only): read it beside
   ``precision_offered``. ``classes`` lists each class's goal and predicted places;
   ``goal_placements_elsewhere`` counts the goal placements left out because their chain
   ends outside every storage place (dishes in the sink, toast on a plate).

**BDDL** (``../shared/data/bddl/activity_definitions``, ten kitchen activities). Each
activity's ``problem0.bddl`` gives the objects (instances of WordNet-style synsets), the
initial state and the goal. The placements are the ``inside`` and ``ontop`` atoms whose
object is movable. The goal's quantifiers are read so: ``exists``/``forn`` pick the first
instance(s) of the type, ``forall`` takes them all, an ``or`` its first disjunct that
places something, ``not`` is skipped. For each activity two worlds are built, the initial
state and the goal state (the initial one with the goal's placements applied), with the
phase ``after_meal``, and the real monitor runs the ``storage`` source on them.

The worlds: a receptacle whose class is a storage place (refrigerator, cabinet) is a region
of that class, 1 m on a side; any other receptacle (table, countertop, sink, a car) is a
fixed slab with its top at 0.75 m; objects are 6 cm boxes placed in or on their receptacle,
stacked on other objects (``ontop``) or put where their container is (``inside``), and an
object with no placement floats in no region.

Synsets become household classes by one fixed lexicon, :data:`LEXICON`, written from what
the words mean and the household ontology's classes, never from the answers: a packaged
synset names its content (``carton__of__milk`` is milk, ``half__chicken`` chicken), the
lemma is looked up, then its hypernyms in ``synsets.csv`` in turn (``beefsteak_tomato`` →
``tomato``, ``banana`` → ``edible_fruit``). Words with no agreed place are left out:
``spaghetti_sauce`` (shelf-stable until opened), ``pitcher``, ``detergent__bottle``.

**TidyBot** (``../shared/data/tidybot/scenarios.yml``, 96 scenarios): each scenario's seen
placements become storage rules and the unseen placements are predicted. Object names
become synsets of ``synsets.csv`` (the whole name as a lemma, else its longest word
suffix that is one, a plural ``s`` dropped), placed in the ``synsets.csv`` taxonomy. A
seen placement (object o, receptacle r) becomes the OWL rule ``r ⊑
∃typePrimaryFunction-StoragePlaceFor.H`` for o's synset and each of its hypernyms H, in a
Turtle ontology per scenario that :class:`kb_expect.sources.storage.rules.StorageRules` reads like
any other. An unseen object's expectation is its storage places with the shortest
justifying chain (the most specific class it shares with a seen object); the accuracy
credits 1/k when the true receptacle is one of k tied places. An object with no synset or
no applicable rule falls back to the scenario's most frequent receptacle among the seen
placements, which is also reported alone as the baseline. This measures the rule reader
and the taxonomy on rules learned from the scenario, not the household ontology.

Run: ``python bench/storage.py [--data DIR] [--quick] [--details]``; prints one JSON line.
``--quick`` takes three activities and ten scenarios for figures 1-3, 5 and the TidyBot
accuracy (the wrong-place figures always use all the data: about half a second);
``--details`` adds every BDDL placement with its normality.

Measured (full run, about 2 s): BDDL 96 of 127 placements covered; 37 of 45 covered goal
placements normal (the 8 others: a breakfast served on a plate, and dishes put in the sink
to be washed); 40 of 40 moved initial placements off storage flagged (0 moved from a
storage place). Wrong places, BDDL (9 activities, 17 classes): 37 of 44 wrong placements
flagged (0.841; all 37 covered ones; the 7 misses are tomatoes, a banana and food boxes no
rule covers), 37 of 44 right ones normal (0.841, the same 7 uncovered). Wrong places,
TidyBot (42 scenarios, 19 classes): 58 of 94 wrong placements flagged (0.617; 33 of the 36
misses are dishes in a cabinet or drawer where that user keeps dishes elsewhere), 71 of
158 right ones normal (0.449; of the 78 flagged, 49 are shelf-stable food on a shelf, a
rule's place scored 0.28 by its prior, and 20 dishes or perishables on a shelf). Places:
precision 0.446 (37 of 83 predicted places), precision_offered 1.0, recall 1.0 on the 37
covered goal placements in storage, recall_all 0.841 of 44. TidyBot accuracy 0.489 on 672
unseen placements (majority baseline 0.286; 179 objects without a synset, 283 without an
applicable rule).
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import tempfile
import time
from collections import Counter, defaultdict
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from kb_expect.testing import shared_data

LEXICON: Mapping[str, str] = {
    # perishable: dairy, meat, eggs, juice, prepared dishes
    "milk": "Milk", "yogurt": "Yogurt", "cheese": "Cheese", "butter": "Butter",
    "egg": "Egg", "raw_egg": "Egg", "chicken": "Meat", "poultry": "Meat", "beef": "Meat",
    "ground_beef": "Meat", "meat": "Meat", "steak": "Meat", "orange_juice": "Juice",
    "juice": "Juice", "lasagna": "PreparedFood", "pie": "PreparedFood",
    "dish": "PreparedFood",
    # shelf-stable
    "cereal": "Cereals", "oatmeal": "Cereals", "sugar": "Sugar", "chips": "Snack",
    "olive_oil": "CookingOil", "cooking_oil": "CookingOil", "canned_food": "CannedFood",
    "pasta": "Pasta", "rice": "Rice", "flour": "Flour", "water": "Water", "bread": "Bread",
    # fresh produce (no storage rule)
    "tomato": "Vegetable", "vegetable": "Vegetable", "edible_fruit": "Fruit", "fruit": "Fruit",
    # tableware
    "cup": "Cup", "mug": "Mug", "plate": "Plate", "bowl": "Bowl", "glass": "Glass",
    "fork": "Fork", "knife": "Knife", "spoon": "Spoon",
    # containers
    "tupperware": "Box", "sack": "Container", "container": "Container",
    # receptacles
    "electric_refrigerator": "Refrigerator", "refrigerator": "Refrigerator",
    "cabinet": "Cupboard", "countertop": "Counter", "table": "Table",
    "breakfast_table": "Table", "sink": "Sink", "stove": "Stove", "floor": "Floor",
}
"""Synset lemma → household class (see the module docstring)."""

PLACEMENTS = ("inside", "ontop")
PHASE = "after_meal"
SIDE = 0.06  # the objects' boxes (m)

DATA_PLACES: tuple[str, ...] = ("Refrigerator", "Cupboard", "Drawer", "Shelf")
"""The storage-place classes the data's receptacles name (BDDL's refrigerator and cabinet;
TidyBot's fridge, cabinets, cupboards, drawers and shelves), in the household ontology's
words. They are where the wrong-place test puts objects; none comes from a storage rule."""

TIDYBOT_PLACES: Mapping[str, str] = {
    "fridge": "Refrigerator", "refrigerator": "Refrigerator", "cabinet": "Cupboard",
    "cupboard": "Cupboard", "drawer": "Drawer", "shelf": "Shelf"}
"""A TidyBot receptacle's last word → its storage-place class (``top shelf``, ``cabinet 2``,
``oven drawer``); a receptacle whose last word is not here (``rack``, ``storage box``,
``counter``) is no storage place of the household ontology."""


# ---------------------------------------------------------------------------------------
# the synsets.csv taxonomy
# ---------------------------------------------------------------------------------------


@dataclass
class Taxonomy:
    """``synsets.csv``: each synset's hypernyms."""

    hypernyms: dict[str, list[str]]

    @classmethod
    def load(cls, path: Path) -> Taxonomy:
        with path.open(newline="") as f:
            rows = {r["synset"]: [h for h in r["hypernyms"].split(",") if h]
                    for r in csv.DictReader(f)}
        return cls(rows)

    def ancestors(self, synset: str) -> list[str]:
        """``synset`` and its hypernyms, breadth first, each once."""
        out, queue = [synset], [synset]
        while queue:
            for h in self.hypernyms.get(queue.pop(0), []):
                if h not in out:
                    out.append(h)
                    queue.append(h)
        return out

    def lemmas(self) -> dict[str, str]:
        """Lemma → its lowest-numbered noun synset."""
        best: dict[str, str] = {}
        names = set(self.hypernyms) | {h for hs in self.hypernyms.values() for h in hs}
        for s in sorted(names, key=lambda s: (s.rsplit(".", 1)[-1], s)):
            best.setdefault(s.split(".")[0], s)
        return best


def lemma(synset: str) -> str:
    return synset.split(".")[0]


def content(synset: str) -> str:
    """The lemma of what a packaged synset holds: ``carton__of__milk.n.01`` → ``milk``."""
    word = lemma(synset)
    if "__of__" in word:
        word = word.split("__of__", 1)[1]
    return word[len("half__"):] if word.startswith("half__") else word


def household_class(synset: str, taxonomy: Taxonomy) -> str | None:
    """The household class of a synset by :data:`LEXICON`, or ``None``."""
    for word in (content(synset), lemma(synset)):
        if word in LEXICON:
            return LEXICON[word]
    for ancestor in taxonomy.ancestors(synset)[1:]:
        if lemma(ancestor) in LEXICON:
            return LEXICON[lemma(ancestor)]
    return None


# ---------------------------------------------------------------------------------------
# BDDL
# ---------------------------------------------------------------------------------------


def sexpr(text: str) -> list[Any]:
    """A BDDL file as nested lists of atoms."""
    tokens = re.findall(r"\(|\)|[^\s()]+", re.sub(r";[^\n]*", "", text))
    stack: list[list[Any]] = [[]]
    for tok in tokens:
        if tok == "(":
            stack.append([])
        elif tok == ")":
            done = stack.pop()
            stack[-1].append(done)
        else:
            stack[-1].append(tok)
    return stack[0]


@dataclass
class Activity:
    name: str
    objects: dict[str, str]  # instance -> synset
    init: list[tuple[str, str, str]]  # (relation, object, receptacle)
    goal: list[tuple[str, str, str]]

    def instances(self, synset: str) -> list[str]:
        """The instances of ``synset``, the named ones first (``_*`` stands for more)."""
        return sorted((i for i, s in self.objects.items() if s == synset),
                      key=lambda i: (i.endswith("_*"), i))


def read_activity(path: Path) -> Activity:
    (define,) = sexpr(path.read_text())
    sections = {part[0]: part[1:] for part in define if isinstance(part, list) and part
                and isinstance(part[0], str)}
    objects: dict[str, str] = {}  # "a b - type c - type2"
    toks = sections[":objects"]
    pending: list[str] = []
    i = 0
    while i < len(toks):
        if toks[i] == "-":
            for n in pending:
                objects[n] = toks[i + 1]
            pending = []
            i += 2
        else:
            pending.append(toks[i])
            i += 1
    init = [(a[0], a[1], a[2]) for a in sections[":init"]
            if isinstance(a, list) and a and a[0] in PLACEMENTS]
    activity = Activity(path.parent.name, objects, init, [])
    activity.goal = list(_goal_atoms(sections[":goal"][0], {}, activity))
    return activity


def _goal_atoms(node: Any, bound: dict[str, list[str]],
                activity: Activity) -> Iterator[tuple[str, str, str]]:
    if not isinstance(node, list) or not node:
        return
    head = node[0]
    if head == "and":
        for part in node[1:]:
            yield from _goal_atoms(part, bound, activity)
    elif head in ("exists", "forall", "forn"):
        args = node[1:]
        if head == "forn":
            count, args = int(args[0][0]), args[1:]
        var, _, synset = args[0]
        found = activity.instances(synset)
        chosen = found if head == "forall" else found[:count if head == "forn" else 1]
        yield from _goal_atoms(args[1], {**bound, var.lstrip("?"): chosen}, activity)
    elif head == "or":
        for part in node[1:]:
            atoms = list(_goal_atoms(part, bound, activity))
            if atoms:
                yield from atoms
                break
    elif head in PLACEMENTS:
        subjects = [bound.get(a.lstrip("?"), [a.lstrip("?")]) for a in node[1:3]]
        for x in subjects[0]:
            for y in subjects[1][:1]:
                yield (head, x, y)


def _is_fixture(cls: str | None, onto: Any) -> bool:
    """Receptacles that stay put: storage places, furniture, fixtures, appliances, the
    floor, and anything unmapped that something is placed on or in."""
    if cls is None:
        return True
    return any(onto.is_a(cls, c) for c in ("StoragePlace", "Furniture", "Appliance", "Floor"))


def activity_world(activity: Activity, state: Sequence[tuple[str, str, str]],
                   taxonomy: Taxonomy, onto: Any) -> dict[str, Any]:
    """A world document for one state of ``activity`` (see the module docstring)."""
    cls = {i: household_class(s, taxonomy) for i, s in activity.objects.items()
           if not s.startswith("agent.")}
    receptacles = {y for _, _, y in state} | {x for x, c in cls.items()
                                             if c is not None and _is_fixture(c, onto)}
    fixtures = sorted(x for x in receptacles if x in cls and _is_fixture(cls[x], onto))
    movable = sorted(x for x in cls if x not in fixtures)
    regions, entities = [], []
    where: dict[str, tuple[str, float]] = {}  # fixture -> ("region"|"surface"|"floor", x)
    for k, f in enumerate(fixtures):
        c, x0 = cls[f], 2.5 * k
        if c == "Floor":
            where[f] = ("floor", 0.0)
        elif c is not None and onto.is_a(c, "StoragePlace"):
            regions.append({"id": _id(f), "type": c,
                            "box": {"center": [x0, 0.0, 1.0], "size": [1.0, 1.0, 1.0]}})
            where[f] = ("region", x0)
        else:
            entities.append({"id": _id(f), "type": c if c is not None else "Furniture",
                             "pose": {"position": [x0, 0.0, 0.725]},
                             "shape": {"box": {"size": [1.0, 1.0, 0.05]}}, "mass": 0})
            where[f] = ("surface", x0)
    placed = {x: (rel, y) for rel, x, y in state if x in movable}
    slots: Counter[str] = Counter()
    pos: dict[str, list[float]] = {}

    def position(x: str, depth: int = 0) -> list[float]:
        if x in pos:
            return pos[x]
        rel, y = placed.get(x, (None, None))
        if y is None or depth > 10:
            p = [-20.0 - 0.2 * slots["none"], 0.0, 1.5]
            slots["none"] += 1
        elif y in where:
            kind, x0 = where[y]
            k = slots[y]
            slots[y] += 1
            dx, dy = -0.4 + 0.1 * (k % 9), -0.4 + 0.1 * (k // 9)
            if kind == "floor":
                p = [40.0 + dx, dy, SIDE / 2]
            elif kind == "region":
                p = [x0 + dx, dy, 1.0]
            else:
                p = [x0 + dx, dy, 0.75 + SIDE / 2]
        else:
            under = position(y, depth + 1)
            p = [under[0], under[1], under[2] + (SIDE if rel == "ontop" else 0.0)]
        pos[x] = p
        return p

    for x in movable:
        c = cls[x] or "PhysicalObject"
        entities.append({"id": _id(x), "type": c, "pose": {"position": position(x)},
                         "shape": {"box": {"size": [SIDE, SIDE, SIDE]}}, "mass": 0.2})
    return {"format": "kb-expect/world@1", "name": activity.name,
            "context": {"phase": PHASE}, "regions": regions, "entities": entities}


def _id(instance: str) -> str:
    return re.sub(r"[^\w.\-]", "_", instance)


@dataclass
class ActivityResult:
    name: str
    placements: int = 0
    covered: int = 0
    goal_covered: int = 0
    goal_normal: int = 0
    off_storage_moved: int = 0
    off_storage_flagged: int = 0
    in_storage_moved: int = 0
    in_storage_flagged: int = 0
    details: list[dict[str, Any]] = field(default_factory=list)


def run_bddl(data: Path, limit: int | None = None, only: Sequence[str] = (),
             onto: Any = None) -> tuple[list[ActivityResult], dict[str, Any]]:
    """Every activity's figures (the first ``limit``, or those named in ``only``), and the
    totals; the rules are read from ``onto`` (default: the household ontology)."""
    from kb_expect.io.world import parse_world
    from kb_expect.ontology.hierarchy import default_ontology
    from kb_expect.runtime.monitor import Monitor
    from kb_expect.sources.storage import StorageSource
    from kb_expect.sources.storage.rules import StorageRules

    onto = onto if onto is not None else default_ontology()
    rules = StorageRules.of(onto)
    taxonomy = Taxonomy.load(data / "bddl" / "synsets.csv")
    results = []
    for activity in bddl_activities(data, limit, only):
        goal_of = {x: (rel, y) for rel, x, y in activity.goal}
        final = final_state(activity)
        normality: dict[str, dict[str, float | None]] = {}
        for label, state in (("init", activity.init), ("goal", final)):
            doc = activity_world(activity, state, taxonomy, onto)
            scene = parse_world(doc, ontology=onto)
            snap = Monitor(scene, [StorageSource()]).validate()
            normality[label] = {}
            for e in scene.entities():
                node = snap.tree.find(f"storage:stored({e.id})")
                if node is not None:
                    normality[label][e.id] = node.normality
        result = ActivityResult(activity.name)
        classes = instance_classes(activity, taxonomy)
        init_placed = {x: (rel, y) for rel, x, y in activity.init}

        def receptacle_class(y: str, objects: dict[str, str] = activity.objects) -> str:
            return household_class(objects.get(y, ""), taxonomy) or y
        for label, atoms in (("init", activity.init), ("goal", activity.goal)):
            for rel, x, y in atoms:
                c = household_class(activity.objects.get(x, ""), taxonomy)
                if c is not None and _is_fixture(c, onto) or x.startswith("agent."):
                    continue  # a placement of a fixture (the map's error) or of the agent
                result.placements += 1
                covered = c is not None and bool(rules.places_of(c))
                result.covered += covered
                n = normality[label].get(_id(x))
                detail = {"state": label, "atom": f"({rel} {x} {y})", "class": c,
                          "covered": covered, "normality": n}
                result.details.append(detail)
                if not covered:
                    continue
                if label == "goal":
                    result.goal_covered += 1
                    result.goal_normal += n == 1.0
                elif x in goal_of and receptacle_class(goal_of[x][1]) != receptacle_class(y):
                    flagged = n is not None and n < 1.0
                    if storage_class(x, init_placed, classes) is None:
                        result.off_storage_moved += 1
                        result.off_storage_flagged += flagged
                    else:
                        result.in_storage_moved += 1
                        result.in_storage_flagged += flagged
        results.append(result)
    totals = {k: sum(getattr(r, k) for r in results)
              for k in ("placements", "covered", "goal_covered", "goal_normal",
                        "off_storage_moved", "off_storage_flagged", "in_storage_moved",
                        "in_storage_flagged")}
    return results, totals


def bddl_activities(data: Path, limit: int | None = None, only: Sequence[str] = ()
                    ) -> list[Activity]:
    """The activities (sorted by folder name; the first ``limit``, or those in ``only``)."""
    folders = sorted(p for p in (data / "bddl" / "activity_definitions").iterdir()
                     if (p / "problem0.bddl").is_file())
    if only:
        folders = [f for f in folders if f.name in only]
    return [read_activity(f / "problem0.bddl") for f in folders[:limit]]


def final_state(activity: Activity) -> list[tuple[str, str, str]]:
    """The goal state: the initial placements the goal does not move, and the goal's."""
    moved = {x for _, x, _ in activity.goal}
    return [(r, x, y) for r, x, y in activity.init if x not in moved] + activity.goal


def instance_classes(activity: Activity, taxonomy: Taxonomy) -> dict[str, str | None]:
    """Each instance's household class by :data:`LEXICON` (``None`` when it has none)."""
    return {i: household_class(s, taxonomy) for i, s in activity.objects.items()}


def storage_class(x: str, placed: Mapping[str, tuple[str, str]],
                  classes: Mapping[str, str | None], depth: int = 0) -> str | None:
    """The storage place ``x`` is in according to the data: the class of its receptacle
    when that is one of :data:`DATA_PLACES`, else that of the receptacle's receptacle (a
    chicken in a box in the fridge is in the Refrigerator), up to 10 down; ``None`` when the
    chain ends anywhere else (a table, a sink, a plate on the counter, a sack)."""
    if x not in placed or depth > 10:
        return None
    y = placed[x][1]
    cls = classes.get(y)
    if cls in DATA_PLACES:
        return cls
    return storage_class(y, placed, classes, depth + 1)


# ---------------------------------------------------------------------------------------
# TidyBot
# ---------------------------------------------------------------------------------------


def name_synset(name: str, lemmas: Mapping[str, str]) -> str | None:
    """The synset of a TidyBot object name (see the module docstring), or ``None``."""
    words = [w for w in re.split(r"[^a-z0-9]+", name.lower()) if w]
    for start in range(len(words)):
        key = "_".join(words[start:])
        for candidate in (key, key[:-1] if key.endswith("s") else None):
            if candidate and candidate in lemmas:
                return lemmas[candidate]
    return None


def _iri(prefix: str, text: str) -> str:
    return prefix + re.sub(r"[^A-Za-z0-9_]", "_", text)


def scenario_ontology(seen: Sequence[tuple[str, str]], unseen: Sequence[str],
                      taxonomy: Taxonomy, lemmas: Mapping[str, str]) -> str:
    """A Turtle ontology: the synsets involved with their hypernyms, and one storage rule
    per receptacle and class of a seen object or its hypernyms."""
    lines = ["@prefix owl: <http://www.w3.org/2002/07/owl#> .",
             "@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .",
             "@prefix knowrob: <http://knowrob.org/kb/knowrob.owl#> .",
             "@prefix s: <https://kb-expect.dev/bench/synset#> .",
             "@prefix r: <https://kb-expect.dev/bench/receptacle#> ."]
    classes: set[str] = set()
    for name in [o for o, _ in seen] + list(unseen):
        synset = name_synset(name, lemmas)
        if synset is not None:
            classes.update(taxonomy.ancestors(synset))
    for c in sorted(classes):
        sups = [h for h in taxonomy.hypernyms.get(c, []) if h in classes]
        line = f"<{_iri('https://kb-expect.dev/bench/synset#', c)}> a owl:Class"
        if sups:
            line += " ; rdfs:subClassOf " + " , ".join(
                f"<{_iri('https://kb-expect.dev/bench/synset#', h)}>" for h in sups)
        lines.append(line + " .")
    stored: dict[str, set[str]] = defaultdict(set)
    for o, receptacle in seen:
        synset = name_synset(o, lemmas)
        if synset is not None:
            stored[receptacle].update(taxonomy.ancestors(synset))
    for receptacle, targets in sorted(stored.items()):
        rule = " ,\n  ".join(
            "[ a owl:Restriction ; owl:onProperty knowrob:typePrimaryFunction-StoragePlaceFor"
            f" ; owl:someValuesFrom <{_iri('https://kb-expect.dev/bench/synset#', t)}> ]"
            for t in sorted(targets))
        lines.append(f"<{_iri('https://kb-expect.dev/bench/receptacle#', receptacle)}> "
                     f"a owl:Class ;\n  rdfs:subClassOf {rule} .")
    return "\n".join(lines) + "\n"


def predict(seen: Sequence[tuple[str, str]], objects: Sequence[str], taxonomy: Taxonomy,
            lemmas: Mapping[str, str], folder: Path) -> dict[str, list[str] | None]:
    """Each object's expected receptacles (the storage places with the shortest chain), or
    ``None`` when it has no synset or no rule applies; the scenario's ontology is written
    to ``folder``."""
    from kb_expect.ontology.hierarchy import Ontology, local_name
    from kb_expect.sources.storage.rules import StorageRules

    path = folder / "scenario.ttl"
    path.write_text(scenario_ontology(seen, objects, taxonomy, lemmas))
    rules = StorageRules(Ontology.load([path]))
    receptacle_of = {local_name(_iri("r#", r)): r for _, r in seen}
    out: dict[str, list[str] | None] = {}
    for o in objects:
        synset = name_synset(o, lemmas)
        placements = rules.places_of(local_name(_iri("s#", synset))) if synset else ()
        if not placements:
            out[o] = None
            continue
        shortest = min(sum(len(c) for c in p.chains) for p in placements)
        out[o] = [receptacle_of[p.place] for p in placements
                  if sum(len(c) for c in p.chains) == shortest]
    return out


def run_tidybot(data: Path, limit: int | None = None) -> dict[str, Any]:
    import yaml

    taxonomy = Taxonomy.load(data / "bddl" / "synsets.csv")
    lemmas = taxonomy.lemmas()
    scenarios = yaml.safe_load((data / "tidybot" / "scenarios.yml").read_text())[:limit]
    correct = baseline = 0.0
    total = unmapped = no_rule = 0
    with tempfile.TemporaryDirectory() as tmp:
        for sc in scenarios:
            seen = [(o, r) for o, r in sc["seen_placements"]]
            unseen = [(o, r) for o, r in sc["unseen_placements"]]
            counts = Counter(r for _, r in seen)
            majority = max(sorted(counts), key=lambda r: counts[r])
            expected = predict(seen, [o for o, _ in unseen], taxonomy, lemmas, Path(tmp))
            for o, truth in unseen:
                total += 1
                baseline += truth == majority
                best = expected[o]
                if best is None:
                    if name_synset(o, lemmas) is None:
                        unmapped += 1
                    else:
                        no_rule += 1
                    correct += truth == majority
                    continue
                correct += (truth in best) / len(best)
    return {"scenarios": len(scenarios), "unseen_placements": total,
            "accuracy": round(correct / total, 4) if total else None,
            "baseline_majority": round(baseline / total, 4) if total else None,
            "unseen_without_synset": unmapped, "unseen_without_rule": no_rule}


# ---------------------------------------------------------------------------------------
# wrong storage places: what tests the ontology
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlaceTest:
    """One object put into one storage place, and whether the data says it belongs there.

    Attributes
    ----------
    case:
        The BDDL activity or the TidyBot scenario (``scenario 7``) it comes from.
    object:
        The BDDL instance or the TidyBot object name.
    cls:
        Its household class by :data:`LEXICON`.
    place:
        The storage place class (one of :data:`DATA_PLACES`) it is put into.
    right:
        ``True`` when the data puts an object of this class there (the control), ``False``
        when the data puts other classes there and never this one (a wrong place).
    """

    case: str
    object: str
    cls: str
    place: str
    right: bool


def bddl_place_tests(data: Path, limit: int | None = None, only: Sequence[str] = ()
                     ) -> list[PlaceTest]:
    """The wrong-place tests of the BDDL goals (see the module docstring): each goal
    placement whose object has a class and ends in a storage place is a right test, and a
    wrong test for every other storage place the goals use that they never use for its
    class. The storage rules play no part."""
    from kb_expect.ontology.hierarchy import default_ontology

    hierarchy = default_ontology()  # only to tell fixtures from movables, never its rules
    taxonomy = Taxonomy.load(data / "bddl" / "synsets.csv")
    found: list[tuple[str, str, str, str]] = []  # (activity, instance, class, place)
    for activity in bddl_activities(data, limit, only):
        classes = instance_classes(activity, taxonomy)
        placed = {x: (rel, y) for rel, x, y in final_state(activity)}
        for _, x, _ in activity.goal:
            c = classes.get(x)
            if c is None or _is_fixture(c, hierarchy) or x.startswith("agent."):
                continue
            place = storage_class(x, placed, classes)
            if place is not None:
                found.append((activity.name, x, c, place))
    right: dict[str, set[str]] = defaultdict(set)
    for _, _, c, place in found:
        right[c].add(place)
    used = set().union(*right.values()) if right else set()
    tests = []
    for case, x, c, place in found:
        tests.append(PlaceTest(case, x, c, place, True))
        tests += [PlaceTest(case, x, c, w, False) for w in sorted(used - right[c])]
    return tests


def tidybot_place(receptacle: str) -> str | None:
    """A TidyBot receptacle's storage place class by :data:`TIDYBOT_PLACES`, or ``None``.

    >>> tidybot_place("top shelf"), tidybot_place("cabinet 2"), tidybot_place("drying rack")
    ('Shelf', 'Cupboard', None)
    """
    words = re.findall(r"[a-z]+", receptacle.lower())
    return TIDYBOT_PLACES.get(words[-1]) if words else None


def tidybot_place_tests(data: Path, limit: int | None = None) -> list[PlaceTest]:
    """The wrong-place tests of the TidyBot scenarios (see the module docstring): within a
    scenario, each placement (seen or unseen) of an object with a class into a storage
    place is a right test, and a wrong test for every other storage place among the
    scenario's receptacles into which the scenario puts no object of that class."""
    import yaml

    taxonomy = Taxonomy.load(data / "bddl" / "synsets.csv")
    lemmas = taxonomy.lemmas()
    scenarios = yaml.safe_load((data / "tidybot" / "scenarios.yml").read_text())[:limit]
    tests = []
    for k, sc in enumerate(scenarios):
        offered = {p for p in map(tidybot_place, sc["receptacles"]) if p is not None}
        found = []
        for o, r in [*sc["seen_placements"], *sc["unseen_placements"]]:
            synset = name_synset(o, lemmas)
            c = household_class(synset, taxonomy) if synset else None
            place = tidybot_place(r)
            if c is not None and place is not None:
                found.append((o, c, place))
        used: dict[str, set[str]] = defaultdict(set)
        for _, c, place in found:
            used[c].add(place)
        for o, c, place in found:
            tests.append(PlaceTest(f"scenario {k}", o, c, place, True))
            tests += [PlaceTest(f"scenario {k}", o, c, w, False)
                      for w in sorted(offered - used[c])]
    return tests


def judge_places(tests: Sequence[PlaceTest], onto: Any = None) -> list[float | None]:
    """Each test's normality: the real monitor runs the ``storage`` source (phase
    ``after_meal``) on one world where every test is a 6 cm box inside a region of its
    place's class; ``None`` when the rules give the class no storage place (no
    expectation)."""
    from kb_expect.io.world import parse_world
    from kb_expect.ontology.hierarchy import default_ontology
    from kb_expect.runtime.monitor import Monitor
    from kb_expect.sources.storage import StorageSource

    onto = onto if onto is not None else default_ontology()
    places = sorted({t.place for t in tests})
    origin = {p: 5.0 * k for k, p in enumerate(places)}
    slots: Counter[str] = Counter()
    entities = []
    for i, t in enumerate(tests):
        k = slots[t.place]
        slots[t.place] += 1
        position = [origin[t.place] - 1.9 + 0.1 * (k % 39), -1.9 + 0.1 * (k // 39 % 39),
                    0.55 + 0.1 * (k // 39 ** 2)]
        entities.append({"id": f"t{i}", "type": t.cls, "pose": {"position": position},
                         "shape": {"box": {"size": [SIDE, SIDE, SIDE]}}, "mass": 0.2})
    regions = [{"id": f"{p.lower()}_inside", "type": p,
                "box": {"center": [origin[p], 0.0, 1.0], "size": [4.0, 4.0, 1.0]}}
               for p in places]
    doc = {"format": "kb-expect/world@1", "name": "wrong_places",
           "context": {"phase": PHASE}, "regions": regions, "entities": entities}
    snap = Monitor(parse_world(doc, ontology=onto), [StorageSource()]).validate()
    out: list[float | None] = []
    for i in range(len(tests)):
        node = snap.tree.find(f"storage:stored(t{i})")
        out.append(None if node is None else node.normality)
    return out


def _rate(k: int, n: int) -> float | None:
    return round(k / n, 4) if n else None


def place_summary(tests: Sequence[PlaceTest], normality: Sequence[float | None]
                  ) -> dict[str, Any]:
    """The wrong-place figures (see the module docstring): for the wrong tests how many are
    flagged (normality below 1, which is also what makes a violation in the tree), for the
    right ones how many are normal (normality 1), each as a count and a rate over all the
    tests, covered or not; and the class-in-place pairs that went the other way, each with
    how many tests and the normality they got (``None``: no rule covers the class)."""
    out: dict[str, Any] = {}
    for right, key in ((False, "wrong"), (True, "right")):
        pairs = [(t, n) for t, n in zip(tests, normality) if t.right is right]
        covered = [n for _, n in pairs if n is not None]
        flagged = sum(1 for n in covered if n < 1.0)
        figure: dict[str, Any] = {
            "placements": len(pairs), "classes": len({t.cls for t, _ in pairs}),
            "covered": len(covered), "flagged": flagged, "normal": len(covered) - flagged}
        if right:
            figure["normal_rate"] = _rate(figure["normal"], len(pairs))
            odd = [(t, n) for t, n in pairs if n is None or n < 1.0]
            name = "not_normal"
        else:
            figure["flagged_rate"] = _rate(flagged, len(pairs))
            figure["flagged_of_covered"] = _rate(flagged, len(covered))
            odd = [(t, n) for t, n in pairs if n is None or n == 1.0]
            name = "missed"
        groups: dict[str, list[float | None]] = defaultdict(list)
        for t, n in odd:
            groups[f"{t.cls} in {t.place}"].append(n)
        figure[name] = {k: {"count": len(v), "normality": None if v[0] is None
                            else round(v[0], 4)} for k, v in sorted(groups.items())}
        out[key] = figure
    return out


def run_wrong_places(data: Path, onto: Any = None) -> dict[str, Any]:
    """The wrong-place figures of both sources of data, on all of it (it takes about half a
    second, so ``--quick`` does not cut it), with the rules of ``onto``."""
    out = {}
    for name, tests in (("bddl", bddl_place_tests(data)),
                        ("tidybot", tidybot_place_tests(data))):
        out[name] = {"cases": len({t.case for t in tests}),
                     **place_summary(tests, judge_places(tests, onto))}
    return out


# ---------------------------------------------------------------------------------------
# the rules' places against the goals' containers
# ---------------------------------------------------------------------------------------


def place_match(data: Path, limit: int | None = None, only: Sequence[str] = (),
                onto: Any = None) -> dict[str, Any]:
    """Precision and recall of the rules' places against the BDDL goals' storage places
    (defined in the module docstring), with the rules of ``onto``."""
    from kb_expect.ontology.hierarchy import default_ontology
    from kb_expect.sources.storage.rules import StorageRules

    rules = StorageRules.of(onto if onto is not None else default_ontology())
    hierarchy = default_ontology()
    taxonomy = Taxonomy.load(data / "bddl" / "synsets.csv")
    n = outside = uncovered = hits = predicted = offered_predicted = 0
    per_class: dict[str, dict[str, set[str]]] = defaultdict(lambda: defaultdict(set))
    for activity in bddl_activities(data, limit, only):
        classes = instance_classes(activity, taxonomy)
        placed = {x: (rel, y) for rel, x, y in final_state(activity)}
        offered = {c for c in classes.values() if c is not None}
        for _, x, _ in activity.goal:
            c = classes.get(x)
            if c is None or _is_fixture(c, hierarchy) or x.startswith("agent."):
                continue
            goal = storage_class(x, placed, classes)
            if goal is None:
                outside += 1
                continue
            n += 1
            pred = {p.place for p in rules.places_of(c)}
            per_class[c]["goal"].add(goal)
            per_class[c]["predicted"].update(pred)
            if not pred:
                uncovered += 1
                continue
            hits += goal in pred
            predicted += len(pred)
            offered_predicted += len(pred & offered)
    covered = n - uncovered
    return {"goal_placements_in_storage": n, "covered": covered,
            "goal_placements_elsewhere": outside,
            "precision": _rate(hits, predicted), "recall": _rate(hits, covered),
            "recall_all": _rate(hits, n), "precision_offered": _rate(hits, offered_predicted),
            "classes": {c: {k: sorted(v) for k, v in sorted(d.items())}
                        for c, d in sorted(per_class.items())}}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--data", type=Path, default=None, help="the shared data folder")
    parser.add_argument("--quick", action="store_true", help="a CI smoke size")
    parser.add_argument("--details", action="store_true",
                        help="also list every BDDL placement with its normality")
    args = parser.parse_args(argv)
    data = args.data or shared_data()
    started = time.perf_counter()
    limit, tidy_limit = (3, 10) if args.quick else (None, None)
    results, totals = run_bddl(data, limit)
    tidy = run_tidybot(data, tidy_limit)
    out: dict[str, Any] = {
        "bench": "storage", "quick": args.quick, "activities": len(results),
        "bddl": {**totals,
                 "coverage": _rate(totals["covered"], totals["placements"]),
                 "places": place_match(data, limit),
                 "per_activity": {r.name: {"placements": r.placements, "covered": r.covered,
                                           "goal_normal": f"{r.goal_normal}/{r.goal_covered}",
                                           "off_storage_flagged":
                                               f"{r.off_storage_flagged}/{r.off_storage_moved}"}
                                  for r in results}},
        "tidybot": tidy,
        "wrong_place": run_wrong_places(data),
        "seconds": round(time.perf_counter() - started, 2)}
    if args.details:
        out["bddl"]["details"] = {r.name: r.details for r in results}
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
