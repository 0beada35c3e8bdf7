"""A scene's identity (SceneKey): the same for the graph and every read-only view of it, held
by the graph alone, so a cache keyed on it goes with the scene."""

from __future__ import annotations

import gc
import weakref

import numpy as np

from kb_expect.scene.graph import Entity, SceneGraph, SceneKey, SceneView
from kb_expect.scene.shapes import Box
from kb_expect.scene.transforms import Pose


def test_the_graph_and_every_view_share_one_key() -> None:
    scene = SceneGraph("kitchen")
    view = scene.view()
    assert isinstance(scene.key, SceneKey) and view.key is scene.key
    assert scene.view() is view  # the same view while one is held
    assert SceneView(scene).key is scene.key  # a view made directly, too
    other = SceneGraph("kitchen")
    assert other.key is not scene.key and other.key != scene.key
    assert len({scene.key, view.key, other.key}) == 2  # hashed by identity
    assert repr(scene.key) == "SceneKey('kitchen')"


def test_the_key_gives_the_read_only_view_back_while_the_graph_lives() -> None:
    scene = SceneGraph("hall")
    scene.add_entity(Entity("cup_1", "Cup", Pose(np.array([0.0, 0.0, 0.05])), Box((0.1,) * 3),
                            0.2))
    key = scene.key
    view = key.view()
    assert isinstance(view, SceneView) and view.revision == scene.revision
    assert [e.id for e in view.entities()] == ["floor", "cup_1"]
    assert not hasattr(view, "add_entity")  # reading only
    del view, scene
    gc.collect()
    assert key.view() is None  # the key does not keep its graph alive
    assert repr(key) == "SceneKey(<gone>)"


def test_a_cache_keyed_on_the_key_goes_with_the_scene() -> None:
    cache: weakref.WeakKeyDictionary[SceneKey, str] = weakref.WeakKeyDictionary()
    scene = SceneGraph("hall")
    view = scene.view()
    cache[view.key] = "model of the hall"
    assert cache[scene.key] == "model of the hall"  # found from the graph as from the view
    del scene, view
    gc.collect()
    assert len(cache) == 0
