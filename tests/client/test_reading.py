"""What the client reads and cuts before it sends: worlds from files, events from JSON Lines,
batches, and the index of a refused event made absolute across batches."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest

from kb_expect.client import batches, read_events, read_world, shift_index
from kb_expect.errors import InputError
from kb_expect.io.bundled import bundled_file


def test_a_world_file_is_read_as_the_dict_it_holds(tmp_path: Path) -> None:
    import yaml

    world = read_world(bundled_file("breakfast.yaml"))
    assert world == yaml.safe_load(bundled_file("breakfast.yaml").read_text())
    assert any(e["id"] == "table_1" for e in world["entities"])
    as_json = tmp_path / "w.json"
    as_json.write_text(json.dumps(world))
    assert read_world(str(as_json)) == world  # a str path, and JSON, read the same
    assert read_world(world) == world and read_world(world) is not world


def test_a_bad_world_file_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"nosuch\.yaml: cannot read the world file"):
        read_world(tmp_path / "nosuch.yaml")
    listed = tmp_path / "list.yaml"
    listed.write_text("- a\n- b\n")
    with pytest.raises(InputError, match=r"list\.yaml: a world is an object .*not list"):
        read_world(listed)
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: [unclosed\n")
    with pytest.raises(InputError, match=r"broken\.yaml: not YAML or JSON"):
        read_world(broken)


def test_events_from_a_file_skip_blank_lines_and_name_a_bad_line(tmp_path: Path) -> None:
    events = list(read_events(bundled_file("breakfast_bump.jsonl")))
    assert len(events) == 9 and events[0]["t"] == 0.0 and events[-1] == {"t": 6.0}
    path = tmp_path / "e.jsonl"
    path.write_text('{"t": 0.0}\n\n{"t": 1.0}\n[1]\n')
    reader = read_events(path)
    assert next(reader) == {"t": 0.0} and next(reader) == {"t": 1.0}
    with pytest.raises(InputError, match=r"e\.jsonl:4: an event is a JSON object, not list"):
        next(reader)
    path.write_text('{"t": 0.0}\n{"t": \n')
    with pytest.raises(InputError, match=r"e\.jsonl:2: not JSON"):
        list(read_events(path))


def test_batches_cut_without_reading_ahead() -> None:
    assert list(batches(range(7), 3)) == [[0, 1, 2], [3, 4, 5], [6]]
    assert list(batches([], 3)) == []
    read: list[int] = []

    def counted() -> Iterator[int]:
        for i in range(10):
            read.append(i)
            yield i

    first = next(batches(counted(), 4))
    assert first == [0, 1, 2, 3] and read == [0, 1, 2, 3]
    for bad in (0, -1, 1.5, True):
        with pytest.raises(InputError, match="batch: a batch holds at least one event"):
            list(batches([1], bad))  # type: ignore[arg-type]


@pytest.mark.parametrize(("error", "offset", "shifted", "index"), [
    ("[3].pose.position: expected 3 numbers, got 2", 200,
     "[203].pose.position: expected 3 numbers, got 2", 203),
    ("events[0].t: goes back in time (2.0 after 3.0)", 100,
     "events[100].t: goes back in time (2.0 after 3.0)", 100),
    ("[12]: unknown entity cup_9 [5]", 0, "[12]: unknown entity cup_9 [5]", 12),
    ("body: not JSON [1]", 50, "body: not JSON [1]", None),  # an index after the field: kept
    ("not the service's form", 10, "not the service's form", None),
])
def test_the_refused_index_is_moved_by_the_events_sent_before(
        error: str, offset: int, shifted: str, index: int | None) -> None:
    assert shift_index(error, offset) == (shifted, index)
