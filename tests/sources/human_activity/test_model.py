"""The activity model file: loading, checking (errors name the file, line and field), and
its flattening into an HMM."""

from __future__ import annotations

import ast
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from kb_expect.errors import InputError
from kb_expect.io.bundled import bundled_file, bundled_folder
from kb_expect.sources.human_activity import DEFAULT_MODEL, HumanActivitySource
from kb_expect.sources.human_activity.hmm import FlatHMM
from kb_expect.sources.human_activity.model import ActivityModel, load_model, parse_model

from .helpers import TINY_MODEL, write


def test_the_project_model_loads_and_flattens() -> None:
    m = load_model(bundled_file("morning_routine.activities.yaml"))
    assert len(m.activities) == 10
    assert set(m.locations) == {"fridge", "cupboard", "drawer", "table", "sink", "stove",
                                "door"}
    h = FlatHMM.from_model(m)
    assert h.n_states == sum(len(a.steps) for a in m.activities)
    assert np.allclose(h.A.sum(axis=1), 1.0) and np.isclose(h.pi.sum(), 1.0)
    assert np.allclose(h.B.sum(axis=1), 1.0)


def test_tiny_model_flattens_to_the_hand_made_hmm(tmp_path: Path) -> None:
    m = load_model(write(tmp_path)[0])
    h = FlatHMM.from_model(m)
    assert h.pi.tolist() == [0.75, 0.0, 0.25, 0.0]
    assert h.A.tolist() == [[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [1, 0, 0, 0]]
    assert np.allclose(h.B, [[0.8, 0.1, 0.1], [0.1, 0.8, 0.1], [0.8, 0.1, 0.1],
                             [0.1, 0.1, 0.8]])


def test_skip_flattening_by_hand() -> None:
    # X: three steps; skip 0.1. From step 0: step 1 w.p. 0.9, step 2 w.p. 0.1. From step 1:
    # step 2 w.p. 0.9, or skip it and leave X (w.p. 0.1). Leaving X enters Y (one step).
    # From Y (its only step) leave: X entered at step 0 w.p. 0.9, at step 1 w.p. 0.1.
    doc = {"format": "kb-expect/activities@1", "locations": ["a", "b", "c"], "skip": 0.1,
           "start": {"X": 1.0}, "activities": {
               "X": {"steps": [{"location": x, "dwell": {"mean": 1, "sd": 1}}
                               for x in "abc"], "next": {"Y": 1.0}},
               "Y": {"steps": [{"location": "a", "dwell": {"mean": 1, "sd": 1}}],
                     "next": {"X": 1.0}}}}
    h = FlatHMM.from_model(parse_model(doc))
    assert np.allclose(h.pi, [0.9, 0.1, 0, 0])
    assert np.allclose(h.A, [[0, 0.9, 0.1, 0], [0, 0, 0.9, 0.1], [0, 0, 0, 1],
                             [0.9, 0.1, 0, 0]])


def test_the_model_does_not_know_the_hmm() -> None:
    """One direction: hmm.py imports model.py (``FlatHMM.from_model``), model.py imports
    nothing of hmm.py, not even inside a function, and keeps no second flattening."""
    import kb_expect.sources.human_activity.hmm as hmm_module
    import kb_expect.sources.human_activity.model as model_module

    def relative_imports(module: ModuleType) -> set[str]:
        tree = ast.parse(Path(str(module.__file__)).read_text(encoding="utf-8"))
        return {node.module or "" for node in ast.walk(tree)
                if isinstance(node, ast.ImportFrom) and node.level == 1}

    assert "hmm" not in relative_imports(model_module)
    assert "model" in relative_imports(hmm_module)
    assert not hasattr(ActivityModel, "flatten")


def test_the_default_model_is_the_bundled_file() -> None:
    assert DEFAULT_MODEL == bundled_folder() / "morning_routine.activities.yaml"
    assert DEFAULT_MODEL.is_file()
    assert HumanActivitySource().model_name == "morning_routine"


def _bad(tmp_path: Path, old: str, new: str) -> InputError:
    path = tmp_path / "bad.activities.yaml"
    assert old in TINY_MODEL
    path.write_text(TINY_MODEL.replace(old, new, 1), encoding="utf-8")
    with pytest.raises(InputError) as info:
        load_model(path)
    assert info.value.file == str(path)
    return info.value


@pytest.mark.parametrize("old, new, field, words", [
    ("format: kb-expect/activities@1", "format: nope", "format", "must be"),
    ("name: tiny", "nmae: tiny", "nmae", "unknown field"),
    ("{location: b,", "{location: q,", "activities.X.steps[1].location", "unknown location"),
    ("mean: 20", "mean: -1", "activities.X.steps[1].dwell.mean", "positive"),
    ("sd: 5", "sd: .nan", "activities.X.steps[1].dwell.sd", "finite"),
    ("next: {Y: 1.0}", "next: {Z: 1.0}", "activities.X.next.Z", "unknown activity"),
    ("next: {Y: 1.0}", "next: {Y: 0.5}", "activities.X.next", "sum to 1"),
    ("start: {X: 0.75, Y: 0.25}", "start: {X: 0.75, Y: 0.5}", "start", "sum to 1"),
    ("start: {X: 0.75, Y: 0.25}", "start: {X: 1.5, Y: -0.5}", "start.X", "probability"),
    ("accuracy: 0.8", "accuracy: yes", "detection.accuracy", "number"),
    ("skip: 0.0", "skip: 1.0", "skip", "below 1"),
    ("{location: b,", "{location: a,", "activities.X.steps[1].location", "repeats"),
    ("locations: [a, b, c]", "locations: [a, b, a]", "locations", "twice"),
    ("      - {location: a, dwell: {mean: 10, sd: 2}}",
     "      - {location: a, dwell: {mean: 10, sd: 2}, wait: 3}",
     "activities.X.steps[0].wait", "unknown field"),
])
def test_errors_name_the_field(tmp_path: Path, old: str, new: str, field: str,
                               words: str) -> None:
    err = _bad(tmp_path, old, new)
    assert err.field == field, err
    assert words in err.message


def test_errors_carry_the_line(tmp_path: Path) -> None:
    err = _bad(tmp_path, "name: tiny", "nmae: tiny")
    assert err.line == 2
    assert str(err).startswith(f"{tmp_path / 'bad.activities.yaml'}:2: nmae: unknown field")


def test_missing_and_unparsable_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        load_model(tmp_path / "nothing.yaml")
    (tmp_path / "broken.yaml").write_text("format: [\n", encoding="utf-8")
    with pytest.raises(InputError, match="invalid YAML"):
        load_model(tmp_path / "broken.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n", encoding="utf-8")
    with pytest.raises(InputError, match="must be a mapping"):
        load_model(tmp_path / "list.yaml")


def test_a_model_round_trips_through_its_document(tmp_path: Path) -> None:
    m = load_model(write(tmp_path)[0])
    again = parse_model(m.to_dict())
    assert again == m


def test_sampling_is_deterministic_and_follows_the_model(tmp_path: Path) -> None:
    m = load_model(write(tmp_path)[0])
    a = m.sample(np.random.default_rng(7), max_activities=20)
    b = m.sample(np.random.default_rng(7), max_activities=20)
    assert a == b and len(a) == 40  # no skips, no end: 20 activities of 2 steps
    assert [s.activity for s in a[:4]] in (["X", "X", "Y", "Y"], ["Y", "Y", "X", "X"])
