"""The morning routine as a demo (``kb-expect demo morning``): the paper's Figure 10.

The paper tracked a person's morning routine in a kitchen and plotted normality over time
for three runs (its Figure 10): a normal morning, one interrupted (the person sits down at
the table to eat and does not get up again), and someone cleaning the kitchen, a task the
routine model does not hold. :class:`MorningScenario` makes the same three runs with the
source's generator (:mod:`.generator`, as ``bench/activity.py`` makes them) on the bundled
``kitchen_morning`` world, tracked at 15 Hz:

- **interrupted** (the demo's main run: ``world.yaml``, ``events.jsonl``, its moment):
  a routine up to the meal (seed ``[seed, 2]``, :func:`.generator.interrupted_stops`), then
  the person sits at the table for four times the meal's true length.
- **normal** (``runs/normal/``): a whole routine day (seed ``[seed, 0, 0]``,
  :func:`.generator.morning_plan` and :func:`.generator.routine_stops`).
- **cleaning** (``runs/cleaning/``): wiping every surface, rinsing at the sink (seed
  ``[seed, 1, 0]``, :func:`.generator.cleaning_stops`).

The bench's routine day 0, cleaning run 0 and interrupted routine for the same seed are
these very runs. The figure draws the mean normality of the ``human_activity``
expectations (the paper's curve) of all three, and the root's normality of the interrupted
run over every source.

**The moment** ``interrupted`` is a fact of the simulation, not of the monitor: the time
the person, had the routine gone on, would have got up from the meal (the arrival at the
table plus the meal's true length, :data:`.generator.TRUE_ACTIVITIES`). The monitor cannot
know it at that instant: the activity source lowers the normality once the stay outlasts
the model's expected maximum (mean + 2 sd of the meal's dwell), a little later.

**Frames** (``frames/*.png``, 320 × 240, the harness's camera: PyBullet's TinyRenderer,
headless): the kitchen's furniture drawn as boxes against the walls behind its locations,
the table as ``pybullet_data``'s textured table, and the person as its humanoid, at
``preparing`` (the middle of the stove stop, else of the first stop) and
``interrupted``; the normal run's ``normal_eating`` and the cleaning run's
``cleaning_wiping`` (the middle of each run's longest stop). The stops are found with the
source's own stop rule (:class:`.stops.StopDetector`) on the tracked samples.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import yaml

from kb_expect.errors import InputError
from kb_expect.io.bundled import bundled_file
from kb_expect.io.world import load_world
from kb_expect.scene.transforms import yaw_quaternion
from kb_expect.sim.recording import Recording

from .generator import (
    Noise,
    Tracking,
    cleaning_stops,
    events,
    interrupted_stops,
    morning_plan,
    routine_stops,
    stand_points,
    trajectory,
)
from .stops import Stop, StopDetector

__all__ = ["MorningScenario", "render_kitchen", "FRAME_SIZE"]

WORLD = "kitchen_morning.yaml"
"""The bundled world the runs happen in."""
FRAME_SIZE = (320, 240)
"""Width and height of a frame, in pixels."""

Samples = list[tuple[float, float, float]]
Stops = list[tuple[str, float]]


def _interrupted(rng: np.random.Generator) -> Stops:
    return interrupted_stops(rng, Noise())


def _normal(rng: np.random.Generator) -> Stops:
    noise = Noise()
    return routine_stops(morning_plan(rng, noise), rng, noise)


def _cleaning(rng: np.random.Generator) -> Stops:
    return cleaning_stops(rng)


#: Each run: its stops' maker and the stream of its seed (bench/activity.py's: routine day 0
#: is ``[seed, 0, 0]``, cleaning run 0 ``[seed, 1, 0]``, the interrupted routine ``[seed, 2]``).
RUNS: Mapping[str, tuple[Callable[[np.random.Generator], Stops], tuple[int, ...]]] = {
    "interrupted": (_interrupted, (2,)),
    "normal": (_normal, (0, 0)),
    "cleaning": (_cleaning, (1, 0)),
}


class MorningScenario:
    """The morning routine of Figure 10: an interrupted morning, a normal one, a cleaning
    run (see the module docstring). A :class:`kb_expect.scenarios.base.Scenario` with other
    runs (:class:`kb_expect.scenarios.run.WithRuns`).

    Examples
    --------
    >>> rec = MorningScenario().simulate_run("normal", seed=0, frames=False)
    >>> rec.world["name"], len(rec.events) > 1000, rec.events[0]["agents"].keys()
    ('kitchen_morning', True, dict_keys(['person_1']))
    """

    name = "morning"
    title = "Morning routine: an interrupted morning, a normal one, cleaning (Figure 10)"
    period = 2.0
    paper: tuple[str, ...] = ("human_activity:*",)
    moments: tuple[str, ...] = ("interrupted",)
    main_run = "interrupted"
    runs: tuple[str, ...] = ("normal", "cleaning")

    def simulate(self, seed: int, progress: Callable[[float], None] | None = None
                 ) -> Recording:
        """The interrupted morning with ``seed``, its moment and frames."""
        return self.simulate_run(self.main_run, seed, progress)

    def simulate_run(self, name: str, seed: int,
                     progress: Callable[[float], None] | None = None, *,
                     frames: bool = True) -> Recording:
        """One of the three runs (``interrupted``, ``normal``, ``cleaning``) with ``seed``;
        ``frames=False`` leaves the pictures out (no PyBullet needed)."""
        if name not in RUNS:
            raise InputError(f"expected one of {', '.join(RUNS)}, got {name!r}", field="run")
        make, stream = RUNS[name]
        tell = progress or (lambda fraction: None)
        world_path = bundled_file(WORLD)
        world = yaml.safe_load(world_path.read_text(encoding="utf-8"))
        points = stand_points(load_world(world_path).regions())
        rng = np.random.default_rng([seed, *stream])
        stops = make(rng)
        samples = trajectory(stops, points, rng, Tracking())
        tell(0.3)
        rec = Recording(world)
        for event in events(samples):
            rec.add_event(event)
        tell(0.6)
        found = _stops(samples)
        at: dict[str, float] = {}
        if name == "interrupted":
            dwell = stops[-1][1]
            dt = 1.0 / Tracking().rate
            arrival = samples[-1][0] - (round(dwell / dt) - 1) * dt
            meal = dwell / 4.0  # interrupted_stops: four times the meal's true length
            rec.mark("interrupted", round(arrival + meal, 4))
            rec.facts.update({"seated_at": round(arrival, 4),
                              "meal_true_length_s": round(meal, 4),
                              "stay_at_table_s": round(dwell, 4)})
            stove = [s for s in found if _nearest(s, points) == "stove"]
            at["preparing"] = _middle(stove[0] if stove else found[0])
            at["interrupted"] = rec.moments["interrupted"]
        else:
            longest = max(found, key=lambda s: (s.end or s.last) - s.start)
            at["eating" if name == "normal" else "wiping"] = _middle(longest)
        rec.facts.update({"stops": [[loc, round(d, 4)] for loc, d in stops],
                          "duration_s": round(samples[-1][0], 4)})
        if frames:
            rec.frames.update(render_kitchen(world, {k: _position(samples, t)
                                                     for k, t in at.items()}))
        tell(1.0)
        return rec


def _stops(samples: Samples) -> list[Stop]:
    """The stops the source's own rule finds in ``samples`` (the last one, still under way
    at the end, included)."""
    det = StopDetector(keep=1024)
    for t, x, y in samples:
        det.push(t, x, y)
    found = list(det.finished)
    if det.current is not None:
        found.append(det.current)
    if not found:
        raise InputError("the person never stood still", field="samples")
    return found


def _middle(stop: Stop) -> float:
    end = stop.end if stop.end is not None else stop.last
    return (stop.start + end) / 2.0


def _nearest(stop: Stop, points: Mapping[str, tuple[float, float]]) -> str:
    return min(points, key=lambda k: (points[k][0] - stop.x) ** 2 + (points[k][1] - stop.y) ** 2)


def _position(samples: Samples, t: float) -> tuple[float, float]:
    """The person's tracked position at ``t``: the last sample at or before it."""
    i = max(bisect.bisect_right([s[0] for s in samples], t) - 1, 0)
    return samples[i][1], samples[i][2]


# -- the pictures -------------------------------------------------------------------------

#: Colour (RGBA) and height (m) of the furniture drawn behind each location.
FURNITURE: Mapping[str, tuple[tuple[float, float, float, float], float]] = {
    "fridge": ((0.92, 0.93, 0.95, 1.0), 1.8),
    "cupboard": ((0.62, 0.45, 0.30, 1.0), 1.9),
    "drawer": ((0.72, 0.55, 0.38, 1.0), 0.9),
    "stove": ((0.25, 0.25, 0.27, 1.0), 0.9),
    "sink": ((0.70, 0.75, 0.80, 1.0), 0.9),
    "door": ((0.50, 0.33, 0.20, 1.0), 2.0),
}
FURNITURE_DEPTH = 0.6
PERSON_COLOUR = (0.85, 0.25, 0.2, 1.0)


def _furniture_box(center: Sequence[float], room: tuple[float, float, float, float],
                   height: float, door: bool = False) -> tuple[list[float], list[float]]:
    """A box of :data:`FURNITURE_DEPTH` (a door: a thin panel) against the wall nearest to a
    location's centre: its centre and half extents."""
    x, y = float(center[0]), float(center[1])
    x0, y0, x1, y1 = room
    walls = {"x0": x - x0, "x1": x1 - x, "y0": y - y0, "y1": y1 - y}
    wall = min(walls, key=lambda w: (walls[w], w))
    d, w = (0.04 if door else FURNITURE_DEPTH / 2), 0.38
    if wall == "x0":
        return [x0 + d, y, height / 2], [d, w, height / 2]
    if wall == "x1":
        return [x1 - d, y, height / 2], [d, w, height / 2]
    if wall == "y0":
        return [x, y0 + d, height / 2], [w, d, height / 2]
    return [x, y1 - d, height / 2], [w, d, height / 2]


def _heading(x: float, y: float, regions: Mapping[str, Any],
             room: tuple[float, float, float, float]) -> float:
    """Which way a person at (x, y) faces: toward what they use, the furniture of the
    nearest location (the table's centre for the table)."""
    near = [r for r in regions if r in FURNITURE or r == "table"]
    if not near:
        return -math.pi / 2
    rid = min(near, key=lambda r: (math.dist((x, y), regions[r]["box"]["center"][:2]), r))
    centre = regions[rid]["box"]["center"]
    if rid in FURNITURE:
        centre = _furniture_box(centre, room, FURNITURE[rid][1], door=rid == "door")[0]
    return math.atan2(float(centre[1]) - y, float(centre[0]) - x)


def render_kitchen(world: Mapping[str, Any], people: Mapping[str, tuple[float, float]], *,
                   size: tuple[int, int] = FRAME_SIZE) -> dict[str, np.ndarray]:
    """Pictures of the kitchen with the person at each of ``people``'s positions, by name:
    ``H×W×3`` ``uint8`` arrays from the harness's camera
    (:func:`kb_expect.sim.camera.snapshot`, PyBullet's TinyRenderer, headless; the same
    inputs give the same pixels).

    The world is built as the harness builds it (:class:`kb_expect.sim.world.SimWorld`):
    its table entities drawn as ``pybullet_data``'s textured table, on four legs. The
    ``kitchen`` region is the room (a floor); every other region named in
    :data:`FURNITURE` gets its furniture against the nearest wall; the person is
    ``pybullet_data``'s humanoid (:func:`kb_expect.sim.assets.humanoid_parts`) in a shirt
    of :data:`PERSON_COLOUR`, facing what they use. Nothing is simulated: the bodies
    only make the picture.

    Raises
    ------
    MissingExtraError
        PyBullet is not installed (the extra ``projection``).
    """
    from kb_expect.scene.shapes import Box, Compound
    from kb_expect.scene.transforms import Pose
    from kb_expect.sim.assets import VisualPart, humanoid_parts, table_parts
    from kb_expect.sim.camera import snapshot
    from kb_expect.sim.world import SimWorld

    tables = [e for e in world.get("entities", ())
              if e.get("type") == "Table" and "box" in e.get("shape", {})]
    with SimWorld(world, visuals={e["id"]: "table" for e in tables}) as sim:
        regions = {r["id"]: r for r in world.get("regions", ())}
        room_box = regions.get("kitchen", {}).get("box", {"center": [2.5, 2.0, 1.25],
                                                          "size": [5.0, 4.0, 2.5]})
        (cx, cy, _), (sx, sy, _) = room_box["center"], room_box["size"]
        room = (cx - sx / 2, cy - sy / 2, cx + sx / 2, cy + sy / 2)
        boxes: list[VisualPart] = []

        def box(center: Sequence[float], half: Sequence[float],
                rgba: Sequence[float]) -> None:
            boxes.append(VisualPart("box", tuple(2 * float(h) for h in half),
                                    tuple(map(float, center)),  # type: ignore[arg-type]
                                    rgba=tuple(map(float, rgba))))  # type: ignore[arg-type]

        box([cx, cy, -0.009], [sx / 2, sy / 2, 0.01], [0.80, 0.78, 0.72, 1.0])  # the floor
        box([cx, room[3] + 0.02, 1.2], [sx / 2, 0.02, 1.2], [0.93, 0.91, 0.86, 1.0])
        box([room[2] + 0.02, cy, 1.2], [0.02, sy / 2, 1.2], [0.90, 0.88, 0.83, 1.0])
        for rid, (rgba, height) in sorted(FURNITURE.items()):
            if rid in regions:
                center, half = _furniture_box(regions[rid]["box"]["center"], room, height,
                                              door=rid == "door")
                box(center, half, rgba)
        sim.add_visual("room", boxes)
        for e in tables:
            lx, ly, lz = e["shape"]["box"]["size"]
            x, y, z = e["pose"]["position"]
            leg = z - lz / 2
            legs = Compound(tuple(
                (Box((0.05, 0.05, leg)),
                 Pose(np.array([kx * (lx / 2 - 0.08), ky * (ly / 2 - 0.08), leg / 2])))
                for kx in (-1, 1) for ky in (-1, 1)))
            sim.add_visual(f"{e['id']}/legs", table_parts(legs), position=[x, y, 0.0])
        sim.add_visual("person", humanoid_parts(1.7, shirt=PERSON_COLOUR),
                       position=[0.0, 0.0, -5.0])
        width, height = size
        out: dict[str, np.ndarray] = {}
        for name, (x, y) in people.items():
            yaw = _heading(float(x), float(y), regions, room)
            sim.move_visual("person", [x, y, 0.0], yaw_quaternion(yaw).tolist())
            out[name] = snapshot(sim, [cx, room[1] - 2.6, 4.2], [cx, cy + 0.3, 0.3],
                                 width=width, height=height, fov=58.0,
                                 light=[1.0, -2.0, 4.0])
        return out
