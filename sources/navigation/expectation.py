"""``navigation:arrives(R)``: robot R reaches its goal within the time its path takes.

A :class:`~kb_expect.expectations.temporal.TemporalExpectation` whose expected duration is

    T = (planned − started) + length / speed

with ``started`` the time the navigation toward this goal began, ``planned`` the time of
its latest (re)plan and ``length`` that plan's path length: at the start, simply the path's
length over the robot's average speed; after a replan, the time spent so far plus the new
path's length over the speed. The elapsed time always counts from ``started``, so a replan
that leaves the robot's schedule unchanged (the new path is what was left of the old one)
leaves T, and so the normality, unchanged. Past T the normality decays (the source's
choice: the original system's steps, or linear). T is at least ``min_duration`` (a path of
one point, at the goal, would give 0).

The evidence names the elapsed time, T, and the path left: measured at validation from the
robot's position, projected onto the path (:class:`.path.Polyline`).

Examples
--------
>>> from kb_expect.scene.graph import Navigation
>>> from kb_expect.expectations.temporal import StepDecay
>>> nav = Navigation.plan("wp_2", [(0.0, 0.0), (3.0, 0.0)], t=10.0)
>>> e = ArrivalExpectation("robot", nav, speed=0.3, decay=StepDecay())
>>> e.id, e.duration
('navigation:arrives(robot)', 10.0)
>>> e.statement
'robot reaches wp_2 within 10.0 s (3.0 m at 0.3 m/s)'
>>> [e.validate(None, t).normality for t in (15.0, 20.0, 22.0, 24.0, 29.0, 31.0)]
[1.0, 1.0, 0.75, 0.5, 0.25, 0.0]
"""

from __future__ import annotations

from typing import Any

from kb_expect.expectations.expectation import Measurement, SceneView, Unknown
from kb_expect.expectations.temporal import Decay, TemporalExpectation
from kb_expect.scene.graph import Navigation

from .path import Polyline

__all__ = ["ArrivalExpectation", "goal_text"]


def goal_text(goal: str | tuple[float, float]) -> str:
    """A goal as the statement shows it: the region id, or the point.

    >>> goal_text("wp_2"), goal_text((3.0, 5.25))
    ('wp_2', '(3, 5.25)')
    """
    return goal if isinstance(goal, str) else f"({goal[0]:g}, {goal[1]:g})"


class ArrivalExpectation(TemporalExpectation):
    """Robot ``robot`` reaches the goal of ``navigation`` within its expected duration.

    Parameters
    ----------
    robot:
        The robot agent's id.
    navigation:
        Its navigation (the scene's record: goal, path, started, planned).
    speed:
        Its average speed in m/s.
    decay:
        How the normality falls past T.
    min_duration:
        The least T in seconds.
    """

    __slots__ = ("robot", "navigation", "speed", "content", "_polyline")

    def __init__(self, robot: str, navigation: Navigation, *, speed: float, decay: Decay,
                 min_duration: float = 1.0, **kwargs: Any) -> None:
        spent = navigation.planned - navigation.started
        duration = max(spent + navigation.length / speed, min_duration)
        plan = f"{navigation.length:.1f} m at {speed:g} m/s"
        if spent > 0:
            plan = f"{spent:.1f} s so far, then {plan} as replanned at " \
                   f"t = {navigation.planned:g} s"
        super().__init__(
            f"navigation:arrives({robot})",
            f"{robot} reaches {goal_text(navigation.goal)} within {duration:.1f} s ({plan})",
            duration=duration, since=navigation.started, decay=decay, subjects=(robot,),
            reads=(f"navigation:{robot}", f"agent:{robot}"), **kwargs)
        self.robot = robot
        self.navigation = navigation
        self.speed = speed
        self.content = (duration, navigation, speed, decay)
        self._polyline: Polyline | None = None

    def measure(self, scene: SceneView, t: float) -> Measurement | Unknown:
        m = super().measure(scene, t)
        if isinstance(m, Unknown):
            return m
        elapsed = t - self.navigation.started
        late = "" if elapsed <= self.duration else f", {self.decay.name} decay past T"
        text = f"{elapsed:.1f} s elapsed of T = {self.duration:.1f} s{late}"
        if scene is not None and self.robot in scene:
            if self._polyline is None:
                self._polyline = Polyline(self.navigation.path)
            left, off = self._polyline.remaining(scene.agent(self.robot).position)
            text += (f"; {left:.1f} m of the {self._polyline.length:.1f} m path left "
                     f"({off:.2f} m from the path)")
        return Measurement(m.normality, text)
