"""The stop → location rule: containing region, else the nearest within 0.5 m, else none."""

from __future__ import annotations

import math

import numpy as np

from kb_expect.scene.graph import Region
from kb_expect.sources.human_activity.locations import LocationMap


def region(id: str, x: float, y: float, sx: float, sy: float, yaw: float = 0.0) -> Region:
    return Region(id, "Region", np.array([x, y, 1.0]), np.array([sx, sy, 2.0]), yaw)


REGIONS = [region("sink", 0.0, 0.0, 1.0, 1.0), region("table", 3.0, 0.0, 2.0, 2.0),
           region("stove", 0.2, 0.2, 0.4, 0.4), region("kitchen", 2.0, 0.0, 8.0, 8.0)]


def test_containing_region_smallest_first() -> None:
    where = LocationMap.from_regions(["sink", "table", "stove"], REGIONS)
    assert where(-0.3, -0.3) == "sink"
    assert where(0.25, 0.25) == "stove"  # inside sink too, but the stove's area is smaller
    assert where(3.9, 0.9) == "table"


def test_nearest_within_the_distance_else_none() -> None:
    where = LocationMap.from_regions(["sink", "table"], REGIONS)
    # 1.45 is 0.45 from the table's edge at x = 2 and 0.95 from the sink's at x = 0.5
    assert where(1.55, 0.0) == "table"
    assert where(1.0, 0.0) == "sink"   # 0.5 from the sink, 1.0 from the table
    assert where(1.25, 0.0) is None    # 0.75 from both
    assert LocationMap.from_regions(["sink"], REGIONS, max_distance=1.0)(1.25, 0.0) == "sink"


def test_only_model_locations_and_named_regions() -> None:
    where = LocationMap.from_regions(["sink", "fridge"], REGIONS, names={"fridge": "table"})
    assert where.locations == ("sink", "fridge")
    assert where(3.0, 0.0) == "fridge"
    assert where(-5.0, -5.0) is None   # inside the kitchen, which is not a location


def test_yaw_is_honoured() -> None:
    # a 2 x 0.2 box turned by 90 degrees is 0.2 wide along x and 2 long along y
    turned = region("door", 0.0, 0.0, 2.0, 0.2, math.pi / 2)
    where = LocationMap.from_regions(["door"], [turned], max_distance=0.0)
    assert where(0.0, 0.9) == "door"
    assert where(0.9, 0.0) is None
