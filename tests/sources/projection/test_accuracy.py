"""The fast engine settings against a fine reference and against labelled stacks.

The source simulates at 1/480 s with at most 35 solver iterations (it stops iterating at a
squared residual of 1e-5) and lets each body sleep once it has settled; the reference at
1/1000 s with 150 (PyBullet's residual, 1e-7), its bodies sleeping only all together, once
everything rests. Both judge 40 random three-box towers, noise-free; they must agree on
at least 95 % (measured: 40 of 40, 20 of them toppling). On the upstream-labelled block
stacks (the first 40 of each class, noise off, the upstream criterion: a box moved more
than 0.1 m over 500 steps of 1/240 s) the fast settings must agree on at least 39 of 40 of
each class (measured: 40 and 40; over all 4,157 stacks, 99.7 % of the stable and 99.95 % of
the unstable ones: see :mod:`kb_expect.sources.projection`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from kb_expect.scene.graph import Entity, SceneGraph
from kb_expect.scene.shapes import Box, Cylinder
from kb_expect.scene.transforms import Pose, yaw_quaternion
from kb_expect.testing import require_data, shared_data

pytest.importorskip("pybullet")

from kb_expect.sources.projection import ProjectionConfig  # noqa: E402
from kb_expect.sources.projection.rollout import project_scene  # noqa: E402

FAST = ProjectionConfig(samples=1, horizon=2.0, position_noise=0.0, yaw_noise=0.0)
REFERENCE = ProjectionConfig(samples=1, horizon=2.0, position_noise=0.0, yaw_noise=0.0,
                             time_step=1 / 1000, solver_iterations=150, solver_residual=1e-7,
                             settle="scene")
STACKS = shared_data() / "stacks" / "stacks.npz"


def random_tower(rng: np.random.Generator) -> list[Entity]:
    """Three boxes of random sizes, each shifted at random (up to its half width,
    so about half of the towers topple) and turned a little about z."""
    scene = SceneGraph("tower")
    z = 0.0
    x = y = 0.0
    for i in range(3):
        sx, sy, sz = rng.uniform(0.06, 0.14, size=3)
        if i:
            x += rng.uniform(-1.0, 1.0) * sx / 2
            y += rng.uniform(-1.0, 1.0) * sy / 2
        scene.add_entity(Entity(f"box_{i}", "Box",
                                Pose(np.array([x, y, z + sz / 2]),
                                     yaw_quaternion(float(rng.uniform(-0.2, 0.2)))),
                                Box((float(sx), float(sy), float(sz))), 0.2, 0.5))
        z += sz
    return scene.entities()


def test_fast_settings_agree_with_the_fine_reference_on_random_towers() -> None:
    rng = np.random.default_rng(20240607)
    fast, reference = [], []
    for _ in range(40):
        tower = random_tower(rng)
        fast.append(project_scene(tower, FAST).p_any_moved >= 0.5)
        reference.append(project_scene(tower, REFERENCE).p_any_moved >= 0.5)
    agree = sum(f == r for f, r in zip(fast, reference))
    assert agree >= 38, (agree, fast, reference)
    assert 10 <= sum(reference) <= 30  # both outcomes are well represented


def stack(positions: np.ndarray, boxidx: np.ndarray, sizes: np.ndarray) -> list[Entity]:
    scene = SceneGraph("stack")
    scene.add_entity(Entity("ground", "Floor", Pose(np.zeros(3)), Cylinder(5.0, 0.1), 0.0,
                            1.0))
    for i, (p, k) in enumerate(zip(positions, boxidx)):
        scene.add_entity(Entity(f"box_{i}", "Box", Pose(np.array(p, dtype=float)),
                                Box(tuple(float(s) for s in sizes[int(k)])),  # type: ignore[arg-type]
                                0.2, 0.5))
    return scene.entities()


def test_fast_settings_agree_with_the_labels_of_real_stacks() -> None:
    require_data(STACKS)
    arrays = np.load(STACKS, allow_pickle=False)
    sizes = arrays["boxsize"]
    config = ProjectionConfig(samples=1, horizon=500 / 240, position_noise=0.0, yaw_noise=0.0,
                              moved_distance=0.1, moved_angle=math.pi)
    for label in ("stable", "unstable"):
        positions = arrays[f"{label}_configurations_info__position"][:40]
        boxidx = arrays[f"{label}_configurations_info__boxidx"][:40]
        judged = [project_scene(stack(p, k, sizes), config).p_any_moved >= 0.5
                  for p, k in zip(positions, boxidx)]
        agree = sum(j == (label == "unstable") for j in judged)
        assert agree >= 39, (label, agree)
