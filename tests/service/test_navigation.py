"""Navigation events (SPEC §3) through the service: posted in batches, checked against the
batch's overlay (a robot added earlier in the same batch may start a navigation, a person
may not), and validated as a Session would."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from kb_expect import Session
from kb_expect.testing import load_script

_worlds = load_script(Path(__file__).resolve().parents[1] / "sources" / "navigation"
                      / "worlds.py", "navigation_test_worlds")
PATH, end, start, world = _worlds.PATH, _worlds.end, _worlds.start, _worlds.world

ID = "navigation:arrives(robot)"


def _leaf(check: dict[str, Any], id: str) -> dict[str, Any] | None:
    def walk(node: dict[str, Any]) -> dict[str, Any] | None:
        if node.get("id") == id:
            return node
        for child in node.get("children", ()):
            hit = walk(child)
            if hit is not None:
                return hit
        return None
    return walk(check["tree"])


def test_a_navigation_round_trip(app_client: Any) -> None:
    w = world(0.5)
    r = app_client.post("/scenes", json={"world": w, "sources": ["navigation"], "id": "nav"})
    assert r.status_code == 201
    batch = [start(0.0), {"t": 11.0}]
    r = app_client.post("/scenes/nav/events", json=batch)
    assert r.status_code == 200 and r.json() == {"accepted": 2, "t": 11.0}
    check = app_client.get("/scenes/nav/check").json()
    with Session(w, ["navigation"]) as session:
        session.validate()
        session.feed_many(batch)
        expected = session.check()
    assert check == expected
    node = _leaf(check, ID)
    assert node is not None and node["normality"] == 0.75 and node["type"] == "temporal"
    assert node["statement"] == "robot reaches wp_2 within 10.0 s (5.0 m at 0.5 m/s)"
    history = app_client.get("/scenes/nav/history").json()
    assert history[-1]["violations"] == [ID]
    # the end: no navigation expectation while the robot stands at wp_2
    r = app_client.post("/scenes/nav/events", json=[end(12.0, [3.0, 5.0, 0.0]), {"t": 30.0}])
    assert r.status_code == 200
    check = app_client.get("/scenes/nav/check").json()
    assert _leaf(check, ID) is None and check["normality"] is None
    assert app_client.get("/scenes/nav/expectations").json()["expectations"] == []


def test_a_batch_may_add_a_robot_and_start_its_navigation(app_client: Any) -> None:
    assert app_client.post("/scenes", json={"world": world(0.5), "sources": ["navigation"],
                                            "id": "two"}).status_code == 201
    batch = [{"t": 1.0, "add": [{"id": "robot_2", "type": "Robot", "position": [1, 2, 0],
                                 "speed": 1.0}]},
             {"t": 2.0, "agents": {"robot_2": {"navigation": {"goal": "wp_2",
                                                              "path": PATH}}}},
             {"t": 7.5}]
    r = app_client.post("/scenes/two/events", json=batch)
    assert r.status_code == 200, r.text
    node = _leaf(app_client.get("/scenes/two/check").json(), "navigation:arrives(robot_2)")
    # 5 m at 1 m/s from t = 2: 5.5 s elapsed of 5 s, the first step
    assert node is not None and node["normality"] == 0.75


def test_a_batch_that_navigates_a_person_is_refused_whole(app_client: Any) -> None:
    assert app_client.post("/scenes", json={"world": world(0.5), "sources": ["navigation"],
                                            "id": "p"}).status_code == 201
    batch = [start(1.0),
             {"t": 2.0, "add": [{"id": "p_2", "type": "Person", "position": [0, 0, 0]}]},
             {"t": 3.0, "agents": {"p_2": {"navigation": None}}}]
    r = app_client.post("/scenes/p/events", json=batch)
    assert r.status_code == 422
    assert r.json()["error"] == ("events[2].agents.p_2.navigation: only a robot navigates; "
                                 "'p_2' is a Person")
    scene = app_client.get("/scenes/p").json()
    assert scene["t"] == 0.0  # nothing of the batch applied
    assert app_client.get("/scenes/p/expectations").json()["expectations"] == []
    r = app_client.post("/scenes/p/events",
                        json=[{"t": 1.0, "agents": {"robot": {"navigation": {
                            "goal": "wp_2", "path": [[1, 2], [3, 2], [3, "x"]]}}}}])
    assert r.status_code == 422
    assert r.json()["error"] == ("events[0].agents.robot.navigation.path[2]: must be a "
                                 "finite number, got 'x'")
