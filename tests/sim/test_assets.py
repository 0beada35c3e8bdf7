"""Real assets change what the camera sees and nothing else: rays, detections and motion
are those of the SPEC shapes."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from kb_expect.errors import InputError
from kb_expect.sim.assets import humanoid_parts, husky_parts, robot_parts, table_parts
from kb_expect.sim.camera import snapshot
from kb_expect.sim.harness import Harness
from kb_expect.sim.person import Person
from kb_expect.sim.world import SimWorld, parse_body_shape

from .conftest import box, world


def _table(id: str = "table", x: float = 2.0) -> dict[str, Any]:
    legs = [{"shape": {"box": {"size": [0.05, 0.05, 0.7]}},
             "pose": {"position": [sx * 0.5, sy * 0.3, -0.37]}}
            for sx in (-1, 1) for sy in (-1, 1)]
    return {"id": id, "type": "Table", "pose": {"position": [x, 0.0, 0.74]},
            "parts": [{"shape": {"box": {"size": [1.2, 0.8, 0.04]}},
                       "pose": {"position": [0, 0, 0]}}, *legs], "mass": 5.0}


def test_the_humanoid_stands_on_the_floor_at_the_persons_height() -> None:
    parts = humanoid_parts(1.7)
    assert min(p.bottom for p in parts) == pytest.approx(0.0, abs=1e-9)
    assert max(p.top for p in parts) == pytest.approx(1.7)
    # two legs side by side (y), the feet pointing ahead (+x)
    feet = [p for p in parts if p.kind == "box"]
    assert len(feet) == 2 and feet[0].position[1] == pytest.approx(-feet[1].position[1])
    assert abs(feet[0].position[1]) > 0.05
    assert all(f.position[0] > 0 for f in feet)
    with pytest.raises(InputError) as err:
        humanoid_parts(0.0)
    assert err.value.field == "height"


def test_rays_pass_through_the_humanoid_but_not_the_persons_cylinder() -> None:
    with SimWorld(world(people=("anna",))) as sim:
        anna = Person(sim, "anna", (1.0, 0.0))
        anna.update(1 / 240)
        pb, c = sim.pb, sim.client
        starts = [[-1.0, 0.0, z] for z in (0.1, 0.5, 0.9, 1.3, 1.6)]
        ends = [[3.0, 0.0, z] for z in (0.1, 0.5, 0.9, 1.3, 1.6)]
        hits = pb.rayTestBatch(starts, ends, physicsClientId=c)
        assert {h[0] for h in hits} == {anna.uid}  # the cylinder, never the look
        assert anna.look_uid is not None
        pb.setCollisionFilterGroupMask(anna.uid, -1, 0, 0, physicsClientId=c)
        hits = pb.rayTestBatch(starts, ends, physicsClientId=c)
        assert [h[0] for h in hits] == [-1] * 5  # and the humanoid alone: nothing


def test_a_visual_only_body_is_hit_by_no_ray() -> None:
    with SimWorld(world()) as sim:
        uid = sim.add_visual("look", humanoid_parts(1.7), position=[1.0, 0.0, 0.0])
        assert sim.visual_bodies == {"look": uid} and "look" not in sim.bodies
        hits = sim.pb.rayTestBatch([[1.0, -2.0, z] for z in np.linspace(0.05, 1.65, 9)],
                                   [[1.0, 2.0, z] for z in np.linspace(0.05, 1.65, 9)],
                                   physicsClientId=sim.client)
        assert [h[0] for h in hits] == [-1] * 9
        with pytest.raises(InputError):
            sim.move_visual("nobody", [0, 0, 0])


def _events(look: str, robot_look: str) -> tuple[list[dict[str, Any]], np.ndarray]:
    """A robot driving past a cube that a walking person hides for a while."""
    entities = (box("cube", "Box", [3.0, 0.0, 0.3], [0.2, 0.2, 0.6], mass=1.0),
                box("crate", "Box", [2.5, 1.2, 0.3], [0.3, 0.3, 0.6], mass=2.0))
    with Harness(world(*entities, people=("anna",))) as h:
        h.add_robot((0.0, 0.0), radius=0.25, height=1.0, look=robot_look)
        h.add_sensor(rate=4.0)
        h.add_person("anna", (1.5, -1.5), look=look).walk([(1.5, 1.5)])
        h.drive_to((1.0, 0.6), bounds=((-1, -2), (4, 2)))
        rec = h.run(4.0)
        picture = snapshot(h.sim, [-1.0, -2.0, 2.0], [1.5, 0.0, 0.6], width=160, height=120)
        return rec.events, picture


def test_the_sensor_and_the_motion_are_the_same_with_the_assets_as_without() -> None:
    seen, pic_assets = _events("humanoid", "husky")
    plain, pic_plain = _events("shape", "shape")
    assert seen == plain  # every pose, detection and agent entry, to the last digit
    # the person walked through the line of sight: the cube was hidden, then seen again
    cube = [("cube" in e["seen"]) for e in seen]
    assert True in cube and False in cube and cube[-1]
    assert any("anna" in e.get("agents", {}) for e in seen)
    assert not np.array_equal(pic_assets, pic_plain)  # but the pictures differ


def test_a_hidden_body_is_not_drawn_but_still_collides() -> None:
    shown = world(box("ghost", "Box", [2.0, 0.0, 0.5], [0.4, 0.4, 1.0]))
    with SimWorld(world()) as empty:
        nothing = snapshot(empty, [0.0, -2.0, 1.5], [2.0, 0.0, 0.5], width=96, height=72)
    with SimWorld(shown) as sim:
        drawn = snapshot(sim, [0.0, -2.0, 1.5], [2.0, 0.0, 0.5], width=96, height=72)
    with SimWorld(shown, visuals={"ghost": "hidden"}) as sim:
        hidden = snapshot(sim, [0.0, -2.0, 1.5], [2.0, 0.0, 0.5], width=96, height=72)
        hit = sim.pb.rayTestBatch([[0.0, 0.0, 0.5]], [[4.0, 0.0, 0.5]],
                                  physicsClientId=sim.client)[0]
        assert hit[0] == sim.uid("ghost")
    assert not np.array_equal(drawn, nothing)
    assert np.array_equal(hidden, nothing)


def test_the_textured_table_covers_the_table_parts_and_falls_the_same() -> None:
    def run(visuals: dict[str, str] | None) -> tuple[list[float], np.ndarray]:
        w = world(_table())
        w["entities"][0]["pose"]["position"][2] = 1.0  # dropped from 26 cm higher
        with SimWorld(w, visuals=visuals) as sim:
            sim.step(240)
            picture = snapshot(sim, [0.0, -2.0, 1.8], [2.0, 0.0, 0.5], width=96, height=72)
            return sim.pose_of("table")[0], picture
    plain, textured = run(None), run({"table": "table"})
    assert plain[0] == textured[0]
    assert not np.array_equal(plain[1], textured[1])
    shape = parse_body_shape({"parts": _table()["parts"]})
    parts = table_parts(shape)
    assert [p.scale for p in parts] == [(1.2, 0.8, 0.04)] + [(0.05, 0.05, 0.7)] * 4
    assert all(p.file.endswith("table.obj") and p.texture for p in parts)


def test_bad_visuals_are_refused_naming_the_field() -> None:
    with pytest.raises(InputError) as err:
        SimWorld(world(_table()), visuals={"sofa": "table"})
    assert err.value.field == "visuals.sofa"
    with pytest.raises(InputError) as err:
        SimWorld(world(_table()), visuals={"table": "marble"})
    assert err.value.field == "visuals.table"
    round_table = {"id": "t", "type": "Table", "pose": {"position": [0, 0, 0.4]},
                   "shape": {"cylinder": {"radius": 0.5, "height": 0.8}}, "mass": 0}
    with pytest.raises(InputError) as err:
        SimWorld(world(round_table), visuals={"t": "table"})
    assert err.value.field == "visuals"
    with SimWorld(world()) as sim, pytest.raises(InputError) as err:
        Person(sim, "anna", (0, 0), look="ghost")
    assert err.value.field == "look"


def test_the_husky_spans_the_footprint_and_the_torso_stays() -> None:
    base = husky_parts(0.6)
    assert {p.file.rsplit("/", 1)[-1] for p in base} == {
        "base_link.stl", "top_plate.stl", "user_rail.stl", "bumper.stl", "wheel.stl"}
    assert max(abs(p.position[0]) for p in base) == pytest.approx(0.48 * 0.6 / 0.99)
    torso = parse_body_shape({"parts": [
        {"shape": {"cylinder": {"radius": 0.15, "height": 0.72}},
         "pose": {"position": [0.0, 0.0, -0.19]}},
        {"shape": {"cylinder": {"radius": 0.3, "height": 0.38}},
         "pose": {"position": [0.0, 0.0, 0.36]}}]})
    parts = robot_parts(torso, 0.3, centre=0.55)
    assert min(p.bottom for p in parts) == pytest.approx(-0.55)  # wheels on the ground
    body = [p for p in parts if p.kind == "cylinder" and p.size == (0.3, 0.38)]
    assert len(body) == 1 and body[0].position[2] == pytest.approx(0.36)
    assert max(p.top for p in parts) == pytest.approx(0.55)
    assert math.isclose(parts[0].scale[0], 0.6 / 0.99)
