"""Region look-ups of the scene graph agree with Region.contains."""

from __future__ import annotations

import math
import random

import numpy as np

from kb_expect.scene.graph import Agent, Region, SceneGraph


def test_regions_at_equals_contains_sorted_by_volume_then_id() -> None:
    rng = random.Random(3)
    scene = SceneGraph()
    regions = []
    for i in range(12):
        center = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(0, 2)])
        size = np.array([rng.choice([1.0, 2.0, 3.0]), rng.uniform(0.5, 4), 2.0])
        yaw = rng.choice([0.0, 0.3, -math.pi / 2, math.pi])
        regions.append(Region(f"r{i}", "Room", center, size, yaw))
        scene.add_region(regions[-1])
    scene.regions_at(np.zeros(3))  # makes the cached table
    regions.append(Region("twin", "Room", regions[0].center, regions[0].size, regions[0].yaw))
    scene.add_region(regions[-1])  # added after the cache was made: same volume as r0
    for _ in range(2000):
        point = np.array([rng.uniform(-4, 4), rng.uniform(-4, 4), rng.uniform(-1, 3)])
        want = tuple(r.id for r in sorted((r for r in regions if r.contains(point)),
                                          key=lambda r: (r.volume, r.id)))
        assert scene.regions_at(point) == want
        assert scene.regions_at(point.tolist()) == want
    scene.add_agent(Agent("p", "Person", np.array([0.1, 0.2, 0.0])))
    p = scene.agent("p").position
    assert scene.regions_of("p") == tuple(
        r.id for r in sorted((r for r in regions if r.contains(p)),
                             key=lambda r: (r.volume, r.id)))
