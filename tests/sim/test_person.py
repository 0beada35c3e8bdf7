"""A scripted person carries an object, opens a door, and the same seed gives the same
events."""

from __future__ import annotations

from kb_expect.sim.harness import Harness

from .conftest import box, world


def _scene() -> dict[str, object]:
    return world(box("table", "Table", [2.0, 0.0, 0.4], [0.8, 0.8, 0.8]),
                 box("cup", "Cup", [2.0, 0.0, 0.85], [0.08, 0.08, 0.1], mass=0.2),
                 box("door", "Door", [3.5, 1.5, 1.0], [0.05, 0.9, 2.0],
                     state={"open": False}),
                 people=("anna",))


def _run() -> Harness:
    h = Harness(_scene())
    h.add_robot((0.0, 0.0))
    h.add_sensor()
    anna = h.add_person("anna", (1.4, 0.0))
    anna.pick_up("cup").walk([(1.4, -1.5), (0.5, -1.5)]).put_down([0.5, -1.8, 0.05])
    anna.walk([(3.0, 1.5)]).open_door("door")
    h.run(8.0)
    return h


def test_a_person_carries_an_object_and_puts_it_down_elsewhere() -> None:
    h = _run()
    try:
        events = h.recording.events
        # carried: the cup moves with her and stays in the air while she walks
        mid = [e for e in events if 0.5 < e["t"] < 1.5 and "cup" in e["seen"]]
        assert mid and all(e["pose"]["cup"]["position"][2] > 0.9 for e in mid)
        x, y, z = h.sim.pose("cup")["position"]
        assert abs(x - 0.5) < 0.05 and abs(y + 1.8) < 0.05 and z < 0.1
        assert h.doors["door"] == {"open": True, "locked": False}
    finally:
        h.close()


def test_the_same_script_gives_identical_events() -> None:
    a, b = _run(), _run()
    try:
        assert a.recording.events == b.recording.events
        assert len(a.recording.events) == 17
    finally:
        a.close()
        b.close()
