"""The ``navigation`` knowledge source: a navigating robot reaches its goal in time.

When a robot agent reports a navigation (SPEC §3: ``"navigation": {"goal": ..., "path":
[...]}`` in its ``agents`` entry), the source holds ``navigation:arrives(R)``, a temporal
expectation (:class:`.expectation.ArrivalExpectation`) whose expected duration T is the
planned path's length over the robot's average speed (the world file's ``speed`` of the
agent, else :attr:`NavigationConfig.default_speed`, 0.3 m/s as in the original system),
counted from the start of the navigation.

* **Replanning.** A new ``navigation`` toward the same goal while one is in progress is a
  replan: the expectation keeps its id and its start (the elapsed time still counts), and
  T becomes the time spent so far plus the new path's length over the speed. A navigation
  toward another goal starts anew.
* **End.** ``"navigation": null`` ends it and the expectation goes: a robot standing at a
  waypoint has no navigation expectation.
* **Decay** past T: ``step`` (the default), the original system's staircase: 1 up to T,
  0.75 up to 1.25T, 0.5 up to 1.5T, 0.25 up to 2T, then 0
  (:class:`~kb_expect.expectations.temporal.StepDecay`); or ``linear`` (the paper's text):
  from 1 at T to 0 at 2T (:class:`~kb_expect.expectations.temporal.LinearDecay`). Chosen by
  :attr:`NavigationConfig.decay`, or per world by the context fact ``navigation_decay:
  linear`` (``step`` or ``linear``; it wins over the configuration, and changing it in an
  event regenerates the expectations). Any other value makes the source fail with the
  reason (``navigation:source``, unknown), naming ``context.navigation_decay``.
* **When.** The expectation is validated at every validation (it changes with time, not
  only with events); its reads are ``navigation:R`` and ``agent:R``. The source overrides
  :meth:`~kb_expect.plugins.source.KnowledgeSource.observe`: after each event it asks to be
  regenerated when a robot's navigation record changed, so a start, a replan or an end is
  in the pool at the next validation.

Its expectations go into the tree's category ``navigation``.

Examples
--------
>>> from kb_expect import Session
>>> world = {"format": "kb-expect/world@1", "agents": [
...     {"id": "robot", "type": "Robot", "position": [0, 0, 0], "speed": 0.5}]}
>>> with Session(world, [NavigationSource()]) as session:
...     session.feed({"t": 0.0, "agents": {"robot": {"navigation": {
...         "goal": [4.0, 0.0], "path": [[0.0, 0.0], [4.0, 0.0]]}}}})
...     [e["statement"] for e in session.expectations()]
['robot reaches (4, 0) within 8.0 s (4.0 m at 0.5 m/s)']
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from kb_expect.base.checks import check_number, shown
from kb_expect.errors import InputError
from kb_expect.expectations.expectation import Expectation, SceneView
from kb_expect.expectations.temporal import Decay, LinearDecay, StepDecay
from kb_expect.plugins.source import KnowledgeSource, Reads
from kb_expect.scene.graph import Navigation

from .expectation import ArrivalExpectation

__all__ = ["NavigationSource", "NavigationConfig", "DECAYS", "DEFAULT_SPEED"]

DEFAULT_SPEED = 0.3
"""The average navigation speed (m/s) of a robot whose world file gives none: the original
system's."""

DECAYS: Mapping[str, Decay] = {"step": StepDecay(), "linear": LinearDecay()}
"""The decays past T, by the name a configuration or the context gives."""

DECAY_KEY = "navigation_decay"
"""The context fact that chooses the decay for a world (``step`` or ``linear``)."""


def decay_named(name: Any, field: str) -> Decay:
    """The decay called ``name`` (:data:`DECAYS`), or InputError naming ``field``.

    >>> decay_named("linear", "decay").name
    'linear'
    >>> decay_named("cubic", "context.navigation_decay")
    Traceback (most recent call last):
    ...
    kb_expect.errors.InputError: context.navigation_decay: must be 'step' or 'linear', \
got 'cubic'
    """
    decay = DECAYS.get(name) if isinstance(name, str) else None
    if decay is None:
        raise InputError(f"must be 'step' or 'linear', got {shown(name)}", field=field)
    return decay


@dataclass(frozen=True)
class NavigationConfig:
    """The source's settings.

    Attributes
    ----------
    decay:
        ``step`` (default: the original system's steps) or ``linear`` (the paper's text);
        a world's context fact ``navigation_decay`` wins over it.
    default_speed:
        The speed (m/s) of a robot whose world file gives none (0.3).
    min_duration:
        The least expected duration T in seconds (1 s): a path of one point (the robot is
        at its goal) would otherwise expect it there in no time.
    """

    decay: str = "step"
    default_speed: float = DEFAULT_SPEED
    min_duration: float = 1.0

    def __post_init__(self) -> None:
        decay_named(self.decay, "decay")
        check_number(self.default_speed, "default_speed", positive=True)
        check_number(self.min_duration, "min_duration", positive=True)


class NavigationSource(KnowledgeSource):
    """A navigating robot reaches its goal in time (see the module docstring)."""

    name: ClassVar[str] = "navigation"
    description: ClassVar[str] = ("a navigating robot reaches its goal within its path's "
                                  "length over its speed")
    reads: ClassVar[Reads] = Reads(agents=True, context=frozenset({DECAY_KEY}))

    def __init__(self, config: NavigationConfig | None = None) -> None:
        self.config = config or NavigationConfig()
        self._basis: dict[str, Navigation | None] = {}  # what generate last saw, per agent

    def generate(self, scene: SceneView) -> Iterator[Expectation]:
        cfg = self.config
        chosen = scene.context.get(DECAY_KEY)
        decay = decay_named(chosen, f"context.{DECAY_KEY}") if chosen is not None else \
            DECAYS[cfg.decay]
        basis: dict[str, Navigation | None] = {}
        found = []
        for a in scene.agents():
            basis[a.id] = a.navigation
            if a.navigation is None or not scene.is_a(a.type, "Robot"):
                continue
            speed = a.speed if a.speed is not None else cfg.default_speed
            found.append(ArrivalExpectation(a.id, a.navigation, speed=speed, decay=decay,
                                            min_duration=cfg.min_duration))
        self._basis = basis
        yield from found

    def observe(self, scene: SceneView, t: float) -> bool:
        """``True`` (regenerate) when an agent's navigation is not the one :meth:`generate`
        last saw: it started, was replanned or ended."""
        basis = self._basis
        return any(a.navigation is not basis.get(a.id) for a in scene.agents())
