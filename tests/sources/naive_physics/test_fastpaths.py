"""The shortcuts the naive-physics source takes for speed, each checked against the plain
computation it replaces: the numpy broadphase against every pair of boxes; the support of a
body standing unturned on one carrier against the general support; the rectangle margin and
a shape's own margin against the polygon margin."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from kb_expect.scene import FLOOR_ID, Entity, SceneGraph
from kb_expect.shapes import Box, Cylinder, Shape, Sphere, local_bounds
from kb_expect.transforms import Pose

pytest.importorskip("fcl")

from kb_expect.sources.naive_physics import NaivePhysicsSource  # noqa: E402
from kb_expect.sources.naive_physics.analysis import own_margin  # noqa: E402
from kb_expect.sources.naive_physics.broadphase import Broadphase  # noqa: E402
from kb_expect.sources.naive_physics.contacts import local_face  # noqa: E402
from kb_expect.sources.naive_physics.support import (  # noqa: E402
    convex_hull,
    margin,
    rectangle_margin,
)


def brute_pairs(lo: np.ndarray, hi: np.ndarray) -> list[tuple[str, str]]:
    return [(f"b{i:02d}", f"b{j:02d}") for i, j in itertools.combinations(range(len(lo)), 2)
            if all(lo[i, k] <= hi[j, k] and lo[j, k] <= hi[i, k] for k in range(3))]


def corners(lo: np.ndarray, hi: np.ndarray, i: int) -> Any:
    return tuple(lo[i].tolist()), tuple(hi[i].tolist())


@pytest.mark.parametrize("seed", range(40))
def test_the_fcl_broadphase_finds_every_touching_or_overlapping_pair(seed: int) -> None:
    import fcl

    rng = np.random.default_rng(seed)
    n = int(rng.integers(0, 60))
    # integer corners, so that boxes touching exactly (closed intervals) are common
    lo = rng.integers(0, 12, size=(n, 3)).astype(float)
    hi = lo + rng.integers(1, 4, size=(n, 3))
    if seed % 4 == 0 and n:  # one huge box, like the floor's proxy
        lo[0], hi[0] = (-1000.0, -1000.0, -1000.0), (1000.0, 1000.0, 0.0)
    broad = Broadphase(fcl)
    pairs = broad.build({f"b{i:02d}": corners(lo, hi, i) for i in range(n)})
    assert_candidates(pairs, brute_pairs(lo, hi), lo, hi)
    if n < 2:
        return
    # move a few boxes: the manager updates them, and their partners follow
    for i in rng.choice(n, size=min(5, n), replace=False).tolist():
        shift = rng.integers(-3, 4, size=3).astype(float)
        lo[i] += shift
        hi[i] += shift
        broad.move({f"b{i:02d}": corners(lo, hi, i)})
    expected = brute_pairs(lo, hi)
    for i in range(n):
        id = f"b{i:02d}"
        found = [tuple(sorted((id, x))) for x in broad.partners(id)]
        assert_candidates(found, [p for p in expected if id in p], lo, hi)


def assert_candidates(found: Any, exact: Any, lo: np.ndarray, hi: np.ndarray) -> None:
    """Every overlapping pair is found, and any other pair found is one the proxies' shared
    centres leave open (the superset the broadphase documents)."""
    assert set(exact) <= set(found)
    centre = {f"b{i:02d}": tuple(((lo[i] + hi[i]) / 2).tolist()) for i in range(len(lo))}
    for a, b in set(found) - set(exact):
        twins = [x for x in centre if x not in (a, b) and centre[x] in (centre[a], centre[b])]
        assert twins, (a, b)


# -- support: the standing shortcut against the general computation --------------------------

def random_scene(seed: int) -> SceneGraph:
    """Unturned boxes, cylinders and spheres on an unturned table (some over its edge, some
    hovering or sunk by a few mm), a few stacked on others, one on the floor."""
    rng = np.random.default_rng(seed)
    scene = SceneGraph(f"random_{seed}")
    size = (float(rng.uniform(0.3, 1.5)), float(rng.uniform(0.3, 1.0)), 0.05)
    scene.add_entity(Entity("table", "Table", Pose(np.array([0.0, 0.0, 0.725])), Box(size),
                            0.0))
    top = 0.75
    for i in range(int(rng.integers(3, 12))):
        kind = int(rng.integers(0, 3))
        shape: Shape
        if kind == 0:
            shape = Box(tuple(float(v) for v in rng.uniform(0.02, 0.3, size=3)))
        elif kind == 1:
            shape = Cylinder(float(rng.uniform(0.01, 0.1)), float(rng.uniform(0.02, 0.3)))
        else:
            shape = Sphere(float(rng.uniform(0.01, 0.1)))
        lo, hi = local_bounds(shape)
        x = float(rng.uniform(-size[0] / 2 - 0.05, size[0] / 2 + 0.05))
        y = float(rng.uniform(-size[1] / 2 - 0.05, size[1] / 2 + 0.05))
        base = 0.0 if i == 0 else top
        z = base - float(lo[2]) + float(rng.uniform(-0.003, 0.003))
        scene.add_entity(Entity(f"obj_{i:02d}", "Thing", Pose(np.array([x, y, z])), shape,
                                float(rng.uniform(0.05, 1.0))))
        if kind == 0 and rng.random() < 0.5:  # a box on top of it
            cap = Box(tuple(float(v) for v in rng.uniform(0.02, 0.2, size=3)))
            clo, _ = local_bounds(cap)
            cz = z + float(hi[2]) - float(clo[2]) + float(rng.uniform(-0.002, 0.002))
            scene.add_entity(Entity(f"obj_{i:02d}_top", "Thing",
                                    Pose(np.array([x + float(rng.uniform(-0.1, 0.1)),
                                                   y + float(rng.uniform(-0.1, 0.1)), cz])),
                                    cap, float(rng.uniform(0.05, 1.0))))
    return scene


@pytest.mark.parametrize("seed", range(60))
def test_the_standing_shortcut_equals_the_general_support(seed: int) -> None:
    scene = random_scene(seed)
    analysis = NaivePhysicsSource().analysis(scene)
    model = analysis.model
    for id, body in sorted(model.bodies.items()):
        c = analysis.sole_carrier(id)
        if id == FLOOR_ID or body.fixed or c is None:
            continue
        assert c.below is not None
        fast = analysis._standing(body, model.bodies[c.below], c)
        slow = analysis._support_of(id)
        if fast is None:
            continue
        assert fast.corners == len(slow.polygon) == slow.corners  # before and after made
        assert analysis.support(id) == fast
        assert (fast.id, fast.carriers, fast.from_below, fast.com) == \
            (slow.id, slow.carriers, slow.from_below, slow.com)
        assert fast.patches == slow.patches and fast.polygon == slow.polygon
        assert fast.margin == pytest.approx(slow.margin, rel=1e-12, abs=1e-12)


def test_the_shortcut_is_taken_for_the_common_case() -> None:
    taken = carrying = 0
    for seed in range(20):
        analysis = NaivePhysicsSource().analysis(random_scene(seed))
        model = analysis.model
        for id, body in model.bodies.items():
            c = analysis.sole_carrier(id)
            if id != FLOOR_ID and not body.fixed and c is not None and c.below is not None:
                taken += analysis._standing(body, model.bodies[c.below], c) is not None
                carrying += any(d.below == id for d in model.contacts[id].values())
    assert taken >= 40 and carrying >= 5  # some carry others and still take it


rect_coord = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)


@given(rect_coord, rect_coord, st.floats(0.001, 3.0), st.floats(0.001, 3.0), rect_coord,
       rect_coord)
def test_the_rectangle_margin_equals_the_polygon_margin(x: float, y: float, w: float, h: float,
                                                        px: float, py: float) -> None:
    corners = convex_hull([(x, y), (x + w, y), (x + w, y + h), (x, y + h)])
    lo, hi = (min(p[0] for p in corners), min(p[1] for p in corners)), \
        (max(p[0] for p in corners), max(p[1] for p in corners))
    assert rectangle_margin((px, py), lo, hi) == \
        pytest.approx(margin((px, py), corners), rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("shape", [Box((0.1, 0.2, 0.3)), Cylinder(0.04, 0.1), Sphere(0.05),
                                   Box((1.2, 0.8, 0.05))])
def test_a_shapes_own_margin_is_its_margin_anywhere(shape: Shape) -> None:
    face = local_face(shape, False, 0.005)
    rng = np.random.default_rng(3)
    for x, y in rng.uniform(-500.0, 500.0, size=(50, 2)).tolist():
        world = [(px + x, py + y) for px, py in face.points]
        assert own_margin(shape, 0.005) == pytest.approx(margin((x, y), world), abs=1e-9)


# -- the broadphase rows under updates: an incremental model equals a fresh one --------------

def test_an_updated_model_equals_a_fresh_one_through_moves_additions_and_removals() -> None:
    from kb_expect.sources.naive_physics.contacts import ContactModel

    rng = np.random.default_rng(11)
    scene = random_scene(5)
    config = NaivePhysicsSource().config
    model = ContactModel(scene, config)
    model.sync()
    made = 0
    for step in range(40):
        t = float(step + 1)
        movable = sorted(e.id for e in scene.entities() if e.shape is not None and not e.fixed)
        roll = rng.random()
        if roll < 0.2 or len(movable) < 3:  # a new body, somewhere on the table
            made += 1
            scene.add_entity(Entity(f"new_{made:02d}", "Thing",
                                    Pose(np.array([float(rng.uniform(-0.3, 0.3)),
                                                   float(rng.uniform(-0.2, 0.2)),
                                                   0.75 + float(rng.uniform(0.0, 0.05))])),
                                    Box((0.05, 0.05, 0.05)), 0.1))
        elif roll < 0.35:
            scene.remove(str(rng.choice(movable)))
        else:
            for id in rng.choice(movable, size=min(3, len(movable)), replace=False):
                p = scene.entity(str(id)).pose.position
                scene.set_pose(str(id), Pose(p + rng.normal(0.0, 0.02, 3)), t)
        model.sync()
        fresh = ContactModel(scene, config)
        fresh.sync()
        assert model.contacts == fresh.contacts, step
        assert {id: (b.lo, b.hi, b.com) for id, b in model.bodies.items()} == \
            {id: (b.lo, b.hi, b.com) for id, b in fresh.bodies.items()}


def test_an_analysis_and_its_triggers_are_freed_with_the_scene() -> None:
    import gc
    import weakref

    from kb_expect import ExpectationPool

    scene = SceneGraph("freed")
    scene.add_entity(Entity("table", "Table", Pose(np.array([0.0, 0.0, 0.725])),
                            Box((1.0, 1.0, 0.05)), 0.0))
    scene.add_entity(Entity("cup", "Cup", Pose(np.array([0.0, 0.0, 0.8])), Box((0.1,) * 3),
                            0.2))
    source = NaivePhysicsSource()
    pool = ExpectationPool()
    for e in source.generate(scene.view()):
        pool.add(e, source.category_of(e))
    pool.validate(scene.view(), 0.0)
    analysis = weakref.ref(source.analysis(scene))
    del pool, source, e, scene
    gc.collect()
    assert analysis() is None
