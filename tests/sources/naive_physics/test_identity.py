"""The naive-physics source finds its analysis of a scene by the scene's identity
(SceneKey), from the graph and from any view alike, never by reaching through a view to the
writable graph; the monitor's setup builds it before the first generate."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from kb_expect.errors import SourceError
from kb_expect.runtime.monitor import Monitor
from kb_expect.scene.graph import Entity, SceneGraph
from kb_expect.scene.shapes import Box
from kb_expect.scene.transforms import Pose

pytest.importorskip("fcl")
pytest.importorskip("trimesh")

from kb_expect.sources.naive_physics import NaivePhysicsSource  # noqa: E402


def table_with_cup() -> SceneGraph:
    scene = SceneGraph("table")
    scene.add_entity(Entity("table", "Table", Pose(np.array([0.0, 0.0, 0.725])),
                            Box((1.0, 1.0, 0.05)), 0.0))
    scene.add_entity(Entity("cup", "Cup", Pose(np.array([0.0, 0.0, 0.8])), Box((0.1,) * 3),
                            0.2))
    return scene


def test_the_graph_and_its_views_share_one_analysis() -> None:
    scene = table_with_cup()
    source = NaivePhysicsSource()
    from_view = source.analysis(scene.view())
    assert source.analysis(scene) is from_view
    assert source.analysis(SceneGraph("other")) is not from_view
    scene.provide(source.relation_provider())
    assert scene.related("supported_by", "cup") == ("table",)  # the provider: the graph
    assert source.analysis(scene.view()) is from_view


class LooksLikeAView:
    """Offers the graph's own bound changes_since, as the view does (what the source once
    reached through to find the graph)."""

    def __init__(self, scene: SceneGraph) -> None:
        self.changes_since = scene.changes_since
        self.revision = scene.revision

    def entities(self) -> Any:
        return []


def test_something_that_is_not_a_kb_expect_scene_is_refused() -> None:
    source = NaivePhysicsSource()
    with pytest.raises(SourceError, match="needs a kb_expect scene graph, got LooksLikeAView"):
        source.analysis(LooksLikeAView(table_with_cup()))  # type: ignore[arg-type]


def test_the_monitor_s_setup_builds_the_contact_model_before_the_first_generate() -> None:
    scene = table_with_cup()
    source = NaivePhysicsSource()
    monitor = Monitor(scene, [source])
    assert not monitor.pool  # nothing generated yet ...
    analysis = source._analyses.get(scene.key)
    assert analysis is not None and analysis.model.revision == scene.revision  # ... but built
    assert sorted(analysis.model.bodies) == ["cup", "floor", "table"]
    snap = monitor.validate()
    assert source.analysis(scene) is analysis
    assert snap.tree.find("naive_physics:supported(cup)") is not None
    assert snap.normality == 1.0


def test_a_trigger_asked_by_the_pool_reads_the_scene_through_its_key() -> None:
    scene = table_with_cup()
    source = NaivePhysicsSource()
    made = list(source.generate(scene.view()))  # the triggers are made with the rules
    analysis = source.analysis(scene)
    assert made and analysis.triggers
    trigger = next(iter(analysis.triggers.values()))
    token = trigger.mark()
    scene.set_pose("cup", Pose(np.array([0.05, 0.0, 0.8])), 1.0)  # no view is held now
    assert "cup" in trigger.changed_since(token)
    assert analysis.model.revision == scene.revision
