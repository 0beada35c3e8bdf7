"""The declared plug-in contract: every member the runtime asks of an expectation or a source
exists on the base classes, with its documented default."""

from __future__ import annotations

from typing import Any

from kb_expect import (
    Expectation,
    KnowledgeSource,
    LogicalExpectation,
    Measurement,
    TemporalExpectation,
    Unknown,
)
from kb_expect.plugins.source import by_rule


class Plain(Expectation):
    type = "plain"

    def measure(self, scene: Any, t: float) -> Measurement | Unknown:
        return Measurement(1.0, "")


class Sure(Expectation):
    """Overrides confidence with a property, as a probabilistic type does."""

    type = "sure"
    __slots__ = ("certainty",)

    def __init__(self, id: str, certainty: float) -> None:
        super().__init__(id, "something")
        self.certainty = certainty

    @property
    def confidence(self) -> float:
        return self.certainty

    def measure(self, scene: Any, t: float) -> Measurement | Unknown:
        return Measurement(1.0, "")


def test_an_expectation_is_fully_confident_and_has_no_content_by_default() -> None:
    for e in (Plain("demo:p", "p"), LogicalExpectation("demo:l", "l", holds=False),
              TemporalExpectation("demo:t", "t", duration=4.0, since=0.0)):
        assert e.confidence == 1.0
        assert e.content is None


def test_a_type_may_override_confidence() -> None:
    assert Sure("demo:s", 0.25).confidence == 0.25
    assert Sure("demo:s", 0.25).validate(None, 0.0).normality == 1.0  # not part of it


class Bare(KnowledgeSource):
    name = "bare"

    def generate(self, scene: Any) -> list[Expectation]:
        return []


class ByRule(Bare):
    name = "byrule"
    category_of = by_rule


def test_a_source_has_every_member_the_monitor_calls_with_its_default() -> None:
    source = Bare()
    e = LogicalExpectation("bare:off(hall)", "off", holds=True)
    assert source.category_of(e) == ("bare",)
    assert source.setup(None) is None
    assert source.observe(None, 0.0) is False
    assert source.relation_provider() is None
    assert source.close() is None
    assert ByRule().category_of(LogicalExpectation("byrule:off(hall)", "off", holds=True)) \
        == ("byrule", "off")


def test_the_built_in_sources_declare_their_grouping_without_probing() -> None:
    import importlib

    for module, cls in (("kb_expect.sources.geometry", "GeometrySource"),
                        ("kb_expect.sources.storage", "StorageSource"),
                        ("kb_expect.sources.naive_physics", "NaivePhysicsSource"),
                        ("kb_expect.sources.projection", "ProjectionSource")):
        source_cls = getattr(importlib.import_module(module), cls)
        assert source_cls.category_of is by_rule, cls
