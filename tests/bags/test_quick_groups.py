"""The quick event of a message alone in its group (``_Converter._single``, and
``_single_tf`` for a transform) is the event the general builder (``_Converter._event``)
makes of it, to the byte of its JSON line, and each of its fields is traced to the same
message.

A bag's messages are mostly alone at their stamp: a robot's pose, a door's state, one
detection array. The converter makes their events directly; these tests convert the same
bags with that quick path on and off (every group through ``_event``) and compare.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rosbags", reason="the bag input needs the bags extra (rosbags)")

from kb_expect.io import bag as bag_module  # noqa: E402
from kb_expect.io.bag import _Converter, convert  # noqa: E402
from kb_expect.io.topics import parse_topic_map  # noqa: E402
from kb_expect.io.world import load_world, parse_world  # noqa: E402
from kb_expect.ontology.hierarchy import default_ontology  # noqa: E402

from .test_patrol import TOPICS as PATROL_TOPICS  # noqa: E402
from .test_patrol import WORLD as PATROL_WORLD  # noqa: E402
from .test_patrol import patrol_records  # noqa: E402
from .writing import write_bag  # noqa: E402

BENCH = Path(__file__).resolve().parents[2] / "bench" / "bags.py"


def bench_module() -> Any:
    spec = importlib.util.spec_from_file_location("bench_bags", BENCH)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def fields(event: dict[str, Any]) -> list[str | None]:
    """The fields an error about ``event`` may name (``agents.robot.position``,
    ``seen[0]``, ``t``), and none."""
    out: list[str | None] = [None, "t"]
    for key, value in event.items():
        if isinstance(value, dict):
            out += [f"{key}.{id}.position" for id in value]
        elif isinstance(value, list):
            out += [f"{key}[{i}]" for i in range(len(value))] + [f"{key}[0].pose"]
    return out


def lines_and_origins(bag: Path, scene_of: Any, topics: Any) -> list[tuple[str, Any]]:
    """Each event's JSON line, and the message each field of it is traced to."""
    reader = bag_module._Reader(bag, topics)
    converter = _Converter(reader, scene_of())
    return [(json.dumps(e), [bag_module._source_of(f, o) for f in fields(e)])
            for e, o in converter.events(reader.items())]


def both_ways(bag: Path, scene_of: Any, topics: Any, monkeypatch: pytest.MonkeyPatch
              ) -> tuple[list[tuple[str, Any]], list[tuple[str, Any]]]:
    quick = lines_and_origins(bag, scene_of, topics)
    with monkeypatch.context() as m:
        m.setattr(_Converter, "SINGLE_ROLES", frozenset())
        m.setattr(_Converter, "SINGLE_TF", False)
        general = lines_and_origins(bag, scene_of, topics)
    return quick, general


@pytest.mark.parametrize("storage", ["sqlite3", "ros1"])
def test_the_bench_bag_gives_the_same_events_either_way(
        tmp_path: Path, storage: str, monkeypatch: pytest.MonkeyPatch) -> None:
    bench = bench_module()
    name = "bench.bag" if storage == "ros1" else "bench"
    bag = bench.write_bench_bag(tmp_path / name, 600, storage, 3)
    topics = parse_topic_map(bench.TOPICS)

    def scene_of() -> Any:
        return parse_world(bench.WORLD, ontology=default_ontology())

    quick, general = both_ways(bag, scene_of, topics, monkeypatch)
    assert quick == general
    kinds = {tuple(sorted(json.loads(line))) for line, _ in quick}
    # every role of the quick path is in the bag: the comparison compares them all
    assert {("agents", "t"), ("pose", "seen", "t"), ("state", "t"), ("context", "t"),
            ("pose", "t")} <= kinds
    checked = list(convert(bag, scene_of(), topics))
    assert [json.dumps(e) for e in checked] == [line for line, _ in quick]


def test_the_patrol_bag_gives_the_same_events_either_way(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    bag = write_bag(tmp_path / "patrol", patrol_records(), "sqlite3")
    topics = parse_topic_map(PATROL_TOPICS)  # new_agents: poses by the general path

    def scene_of() -> Any:
        return load_world(PATROL_WORLD)

    quick, general = both_ways(bag, scene_of, topics, monkeypatch)
    assert quick == general and len(quick) > 5


def test_a_refusal_names_the_same_message_either_way(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    bench = bench_module()
    bag = bench.write_bench_bag(tmp_path / "bench", 200, "sqlite3", 0)
    topics = parse_topic_map(bench.TOPICS)

    def refusal() -> str:
        scene = parse_world(bench.WORLD, ontology=default_ontology())
        with monkeypatch.context() as m:  # the people, at x = 3 m, are beyond 2.5 m
            m.setenv("KB_EXPECT_LIMITS", "coordinate=2.5")
            with pytest.raises(bag_module.BagError) as info:
                list(convert(bag, scene, topics))
        return str(info.value)

    quick = refusal()
    with monkeypatch.context() as m:
        m.setattr(_Converter, "SINGLE_ROLES", frozenset())
        m.setattr(_Converter, "SINGLE_TF", False)
        assert refusal() == quick
    assert "/people message 0: gives an event that is refused: agents.person_1.position" \
        in quick, quick
