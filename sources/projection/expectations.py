"""The projection's two expectations: a body stays where it is, or ends where projected.

``projection:stays(X)`` (type ``probabilistic``)
    The projection gives X the outcomes ``stays`` with probability 1 − p_moved and
    ``moves`` with p_moved. The observed outcome is ``moves`` when X is now more than the
    moved tolerance (2 cm / 5°) away from the pose the projection started from, else
    ``stays``. It is scored by
    :class:`~kb_expect.expectations.probabilistic.ProbabilisticExpectation`
    in the mode ``stays_mode``, ``pvalue`` by default: the likelier outcome scores 1 and the
    less likely one its probability. So a body the projection expects to stay (p_moved
    0.06) scores 1 while it stays and 0.06 if it moves; a body it expects to fall (p_moved
    0.94) scores 1 when it falls and 1 − p_moved = 0.06 when it stays. (In ``raw`` mode,
    P(observed), a body that stays would score 1 − p_moved even when that is the likely
    outcome, and every noise-induced wobble of a rollout would show as a violation.)
``projection:ends_near(X)`` (type ``graded``)
    For a body the projection expects to move (p_moved ≥ ``expect_move_at``, 0.5): once X
    has moved beyond the tolerance from its start pose, the distance d between its observed
    position and the projected mean resting position is graded: 1 while d ≤ r, with
    r = ``end_radius`` (5 cm) plus the spread of the projected resting positions, then
    linearly down to 0 at r + ``end_falloff`` (20 cm). The evidence names both positions.
    So a fall that matches the projection (high) is told apart from one that does not
    (low). It waits until X has come to rest as far as perception can tell: seen twice in a
    row within ``settle_distance`` / ``settle_angle`` (1 cm, 3°), by a new pose or by a
    sighting (``seen``) alone, or not seen again for ``settle_time`` (1 s, when it is
    revalidated by itself), so a frame caught in mid-fall is not graded. It is unknown
    (``unready``) while X has not moved, while it is still moving, and for a body the
    projection does not expect to move.

Both read ``pose:X`` (``ends_near`` also ``seen:X``; hook
:class:`~kb_expect.expectations.hooks.OnChange`)
and follow the projector (an :class:`~kb_expect.expectations.hooks.OnTrigger` hook on it, the pool's
:class:`~kb_expect.expectations.hooks.Trigger`). While no projection
exists they are unknown (``unready``); when the projection failed, ``failed``.
"""

from __future__ import annotations

import math

from kb_expect.expectations.expectation import Expectation, Measurement, SceneView, Unknown
from kb_expect.expectations.hooks import OnChange, OnTrigger
from kb_expect.expectations.probabilistic import ProbabilisticExpectation
from kb_expect.expectations.status import Status

from .projector import Projector, Taken

__all__ = ["StaysExpectation", "EndsNearExpectation"]


def _fmt(position: object) -> str:
    return "[" + ", ".join(f"{float(x):.3f}" for x in position) + "]"  # type: ignore[attr-defined]


class _Projected(Expectation):
    """Shared by the two: the subject, the projector, and the projection to judge by."""

    __slots__ = ("subject", "projector")

    def __init__(self, id: str, statement: str, subject: str, projector: Projector,
                 reads: tuple[str, ...] = ()) -> None:
        super().__init__(id, statement, subjects=(subject,),
                         reads=(f"pose:{subject}", *reads),
                         hooks=(OnChange(), OnTrigger(projector, subject)))
        self.subject = subject
        self.projector = projector

    def _taken(self, scene: SceneView, t: float) -> Taken | Unknown:
        taken = self.projector.step(scene, t)
        if taken is None:
            return Unknown("no projection of the scene has been taken up yet", Status.UNREADY)
        if taken.failure is not None:
            return Unknown(f"the projection failed: {taken.failure}", Status.FAILED)
        assert taken.projection is not None
        if self.subject not in taken.projection.p_moved:
            return Unknown(f"{self.subject} was not in the scene when it was projected",
                           Status.UNREADY)
        return taken

    def _moved(self, scene: SceneView, taken: Taken) -> tuple[bool, float, float]:
        """Whether the subject moved from the projection's start pose, and how far."""
        assert taken.projection is not None
        cfg = self.projector.config
        d, a = taken.projection.start[self.subject].distance(scene.entity(self.subject).pose)
        return cfg.moved(d, a), d, a


class StaysExpectation(_Projected):
    """``projection:stays(X)``: X stays where it is (see the module docstring)."""

    type = "probabilistic"
    __slots__ = ()

    def __init__(self, source: str, subject: str, projector: Projector) -> None:
        super().__init__(f"{source}:stays({subject})", f"{subject} stays where it is",
                         subject, projector)

    def measure(self, scene: SceneView, t: float) -> Measurement | Unknown:
        taken = self._taken(scene, t)
        if isinstance(taken, Unknown):
            return taken
        assert taken.projection is not None
        p = taken.projection.p_moved[self.subject]
        moved, d, a = self._moved(scene, taken)
        judge = ProbabilisticExpectation(
            self.id, self.statement, distribution={"stays": 1.0 - p, "moves": p},
            observed="moves" if moved else "stays", mode=self.projector.config.stays_mode)
        m = judge.measure(scene, t)
        assert isinstance(m, Measurement)
        return Measurement(m.normality, f"{m.evidence}; {d * 100:.1f} cm and {math.degrees(a):.1f}"
                           f"° from the pose projected at t = {taken.started_at:g} s "
                           f"(p_moved {p:.3g} over {taken.projection.samples_used} samples)")


class EndsNearExpectation(_Projected):
    """``projection:ends_near(X)``: if X moves as projected, it ends near the projected
    resting place (see the module docstring)."""

    type = "graded"
    __slots__ = ()

    def revalidate_at(self, scene: SceneView, t: float) -> float | None:
        """While the subject is moving: when it counts as settled if it is not seen again."""
        return self.projector.settles_at(self.subject)

    def __init__(self, source: str, subject: str, projector: Projector) -> None:
        super().__init__(f"{source}:ends_near({subject})",
                         f"if {subject} moves, it ends where the projection expects it",
                         subject, projector, reads=(f"seen:{subject}",))

    def measure(self, scene: SceneView, t: float) -> Measurement | Unknown:
        taken = self._taken(scene, t)
        if isinstance(taken, Unknown):
            return taken
        projection = taken.projection
        assert projection is not None
        cfg = self.projector.config
        p = projection.p_moved[self.subject]
        if p < cfg.expect_move_at:
            return Unknown(f"the projection does not expect {self.subject} to move "
                           f"(p_moved {p:.3g} < {cfg.expect_move_at:g})", Status.UNREADY)
        moved, _, _ = self._moved(scene, taken)
        if not moved:
            return Unknown(f"{self.subject} has not moved yet (p_moved {p:.3g})",
                           Status.UNREADY)
        if not self.projector.settled(self.subject, t):
            return Unknown(f"{self.subject} is still moving: it has not been seen twice at "
                           "the same place yet", Status.UNREADY)
        end = projection.expected_end[self.subject]
        here = scene.entity(self.subject).pose.position
        d = float(((here - end) ** 2).sum() ** 0.5)
        r = cfg.end_radius + projection.end_spread[self.subject]
        normality = 1.0 if d <= r else max(0.0, 1.0 - (d - r) / cfg.end_falloff)
        return Measurement(normality, f"{self.subject} at {_fmt(here)}, projected to end at "
                           f"{_fmt(end)} (spread {projection.end_spread[self.subject]:.3f} m): "
                           f"{d:.3f} m apart, full normality within {r:.3f} m")
