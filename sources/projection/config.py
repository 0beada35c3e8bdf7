"""Every threshold of the projection source, in one documented, frozen dataclass.

The engine settings were chosen by measurement (see :mod:`kb_expect.sources.projection`):
a time step of 1/480 s with 35 solver iterations and an early stop after 0.05 s at rest
agrees with a fine reference (1/1000 s, 150 iterations) on random towers and with the
upstream labels of the block stacks. Coarser steps (1/120 s with 20 iterations, even
PyBullet's default 1/240 s with 50) let tall stacks that the reference and the labels call
stable jitter apart.

**Bounds on the work.** A projection costs about ``samples`` × ``horizon`` /
``time_step`` simulation steps, so the settings that multiply the work are bounded where a
configuration is made, for the Python API, the command line and the HTTP service alike:
``samples``, ``horizon``, ``position_noise`` and ``yaw_noise`` by
:func:`kb_expect.base.limits.limits` (10,000 rollouts, 600 s, 1 m, π rad by default; the
environment variable ``KB_EXPECT_LIMITS`` raises them), ``moved_distance`` by the largest
coordinate of the same limits (10 km), ``moved_angle`` and ``settle_angle`` by π (no two
orientations are farther apart), and the engine's own settings by plausible ranges
(``time_step`` from 0.1 ms to 0.1 s, at most 1,000 solver iterations, gravity at most
100 m/s², frictions at most the limits' ``friction``). A value beyond its bound is an
:class:`~kb_expect.errors.InputError` naming the field, the value, the bound and how to
raise it::

    samples: 1000000000 is more than the limit of 10000 (samples;
    KB_EXPECT_LIMITS="samples=..." changes it)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from kb_expect.base.checks import check_int, check_number, over_limit
from kb_expect.base.limits import limits
from kb_expect.errors import InputError
from kb_expect.expectations.probabilistic import check_mode
from kb_expect.scene.graph import SceneTolerances

__all__ = ["ProjectionConfig", "check_at_most", "MAX_COPIES"]

_SCENE = SceneTolerances()  # its movement tolerances are the defaults of a rollout's
MAX_COPIES = 16
"""The most copies of a scene in one PyBullet world (each has a collision bit of its own)."""


def check_at_most(value: float, bound: float, field: str, limit: str | None = None, *,
                  unit: str = "") -> None:
    """Refuse ``value`` above ``bound`` with an :class:`InputError` naming ``field``; when
    the bound is the limit ``limit`` of :class:`kb_expect.base.limits.Limits`, the message is
    :func:`kb_expect.base.checks.over_limit`'s, which says how to change it.

    >>> check_at_most(1_000_000_000, 10_000, "samples", "samples")
    Traceback (most recent call last):
    ...
    kb_expect.errors.InputError: samples: 1000000000 is more than the limit of 10000 \
(samples; KB_EXPECT_LIMITS="samples=..." changes it)
    """
    if value <= bound:
        return
    if limit:
        raise over_limit(value, field, limit, bound, unit=unit)
    raise InputError(f"{_shown(value)}{unit} is more than the limit of {_shown(bound)}{unit}",
                     field=field)


def _shown(x: float) -> str:
    """A whole number as it is, any other with six significant digits."""
    return str(x) if isinstance(x, int) else f"{x:g}"


@dataclass(frozen=True, slots=True)
class ProjectionConfig:
    """How the scene is simulated forward, and when a body counts as moved.

    Attributes
    ----------
    samples:
        The most noisy rollouts per projection (16); fewer are run when the verdicts are
        clear sooner (``min_samples``, ``decision_error``).
    min_samples:
        Rollouts run in rounds of this many (8); after each round but the last, sampling
        stops if every body's verdict (and the world's) is clear
        (:mod:`kb_expect.sources.projection.sequential`). ``min_samples`` ≥ ``samples``
        runs them all, always.
    decision_error:
        The stopping rule's bound (0.01): for a body whose true probability of moving is on
        the other side of ``expect_move_at``, the chance that sampling stops early with its
        ``p_moved`` on the wrong side is at most this. 0 never stops early.
    copies:
        The most samples simulated side by side in one PyBullet world, one copy of the
        scene each, stepped together (8; at most 16): a round runs as one batch when it
        fits. Fewer copies are made of a large scene, so that a world holds at most
        ``copy_bodies`` (32) bodies; 1 simulates one sample at a time
        (:mod:`kb_expect.sources.projection.world`).
    copy_bodies:
        See ``copies``.
    settle:
        ``"body"`` (default): each body sleeps once it has settled and nothing moving is
        near, and is woken when something comes near; ``"scene"``: a sample's bodies sleep
        only all together, once all of them have settled
        (:mod:`kb_expect.sources.projection.settling`).
    settle_margin:
        A moving body is *near* a resting one when their bounding boxes, the moving one's
        grown by this (5 cm) and by twice what it covers between two looks, overlap.
    settle_check:
        With ``settle="body"``, the bodies' neighbours are looked at every this many rest
        checks (4, i.e. every 12 steps, 1/40 s); a copy whose bodies have all settled
        sleeps at the rest check itself.
    horizon:
        Simulated seconds per rollout (2.0), unless every body comes to rest before.
    seed:
        Seed of the pose noise; sample ``k`` draws from ``numpy.random.default_rng([seed,
        k])``, so its noise depends neither on the order of the samples nor on ``--jobs``.
    position_noise:
        Standard deviation (m) of the Gaussian noise added to x and y of every movable
        body's observed position (2 mm). No noise in z: a body resting on another neither
        sinks into it nor is lifted off it.
    yaw_noise:
        Standard deviation (rad) of a Gaussian rotation about the world's z axis applied to
        every movable body's observed orientation (1°).
    moved_distance, moved_angle:
        A body *moved* in a rollout when its final pose is more than 2 cm or 5° away from
        its (noisy) start pose: the scene's own movement tolerances.
    time_step:
        Simulation step in seconds (1/480).
    solver_iterations:
        The most iterations of Bullet's constraint solver per step (35).
    solver_residual:
        Bullet's solver stops iterating within a step once the squared residual of the
        contacts is below this (1e-5; PyBullet's default is 1e-7). Contacts that have
        settled (resting or sliding steadily, their impulses warm-started from the step
        before) meet it in a few iterations, contacts that change (impacts, toppling) take
        all of them: the solver is cheaper once contacts settle. Measured
        (``python bench/projection.py``): it cuts the toppling tower's cost by a quarter and
        keeps every stack's verdict of the benchmark; 1e-4 let 2 of 149 stable stacks
        jitter apart.
    rest_speed, rest_spin:
        A body is at rest while its linear speed is below 5 mm/s and its angular speed below
        0.05 rad/s.
    rest_time:
        A body has *settled* once it has been at rest at every check for the last 0.05 s of
        simulated time (checked every ``rest_check_steps`` steps), and a rollout ends once
        every movable body has settled; nothing settles before ``rest_time`` has passed,
        since every body starts at rest.
    rest_check_steps:
        Steps between two rest checks (3, i.e. every 1/160 s).
    default_friction:
        Lateral friction of a body whose world file gives none (0.5, PyBullet's default).
    floor_friction:
        Lateral friction of the floor plane (1.0, as PyBullet's ``plane.urdf``).
    gravity:
        Gravity along −z in m/s² (9.8).
    overlap_fraction, overlap_slack:
        A world is refused (:class:`~kb_expect.sources.projection.world.StartOverlapError`)
        when two movable bodies start inside one another deeper than ``overlap_fraction``
        (0.5) of the thinner one's smallest extent and deeper than ``overlap_slack``
        (1 cm): Bullet cannot simulate such a start sensibly, and a pile of bodies at one
        spot would take it hours (see :mod:`kb_expect.sources.projection.world`).
    expect_move_at:
        A body whose ``p_moved`` is at least 0.5 is *expected to move*: its
        ``ends_near`` expectation is graded, and in ``project`` a world whose
        ``p_any_moved`` is at least 0.5 is judged unstable.
    end_radius, end_falloff:
        ``ends_near`` is 1 while the body is within ``end_radius`` (5 cm) plus the spread of
        the projected resting positions from their mean, and falls linearly to 0 over a
        further ``end_falloff`` (20 cm).
    settle_distance, settle_angle:
        ``ends_near`` grades a body only once it is at rest as far as perception can tell:
        seen twice in a row within 1 cm and 3° (a pose, or a sighting without a new pose).
    settle_time:
        ... or not seen again for 1 s after its latest observation (perception that reports
        changes only). A body that moved beyond the moved tolerance is re-projected only
        once it has settled.
    stays_mode:
        The normality mode of ``stays`` (:class:`kb_expect.expectations.probabilistic.Mode`):
        ``pvalue`` by default, so the likelier outcome scores 1 and the less likely one its
        probability (see :mod:`kb_expect.sources.projection.expectations`).
    wait_for_first:
        Whether the validation that starts the first projection of a scene waits for it
        (default ``True``, so ``kb-expect check``, which validates once, judges the scene);
        with ``False`` the expectations are unknown (``unready``) until the next
        validation takes the result up.
    background:
        Where the monitor's projections run: ``"process"`` (default), one worker process
        of the source's own, started with ``spawn`` at its first projection, so the
        monitor keeps its core; or ``"thread"``, a worker thread in the monitor's process,
        which shares the interpreter (PyBullet holds the GIL while it steps).
    """

    samples: int = 16
    min_samples: int = 8
    decision_error: float = 0.01
    copies: int = 8
    copy_bodies: int = 32
    settle: str = "body"
    settle_margin: float = 0.05
    settle_check: int = 4
    horizon: float = 2.0
    seed: int = 0
    position_noise: float = 0.002
    yaw_noise: float = math.radians(1.0)
    moved_distance: float = _SCENE.moved_distance
    moved_angle: float = _SCENE.moved_angle
    time_step: float = 1.0 / 480.0
    solver_iterations: int = 35
    solver_residual: float = 1e-5
    rest_speed: float = 0.005
    rest_spin: float = 0.05
    rest_time: float = 0.05
    rest_check_steps: int = 3
    default_friction: float = 0.5
    floor_friction: float = 1.0
    gravity: float = 9.8
    overlap_fraction: float = 0.5
    overlap_slack: float = 0.01
    expect_move_at: float = 0.5
    end_radius: float = 0.05
    end_falloff: float = 0.20
    settle_distance: float = 0.01
    settle_angle: float = math.radians(3.0)
    settle_time: float = 1.0
    stays_mode: str = "pvalue"
    wait_for_first: bool = True
    background: str = "process"

    def __post_init__(self) -> None:
        for name, least in (("samples", 1), ("solver_iterations", 1),
                            ("rest_check_steps", 1), ("seed", 0), ("min_samples", 1),
                            ("copies", 1), ("copy_bodies", 1), ("settle_check", 1)):
            check_int(getattr(self, name), name, minimum=least)
        for name in ("horizon", "time_step", "gravity"):
            check_number(getattr(self, name), name, positive=True)
        for name in ("position_noise", "yaw_noise", "moved_distance", "moved_angle",
                     "rest_speed", "rest_spin", "rest_time", "default_friction",
                     "floor_friction", "end_radius", "settle_distance", "settle_angle",
                     "settle_time", "overlap_fraction", "overlap_slack", "settle_margin",
                     "decision_error", "solver_residual"):
            check_number(getattr(self, name), name, minimum=0.0)
        check_number(self.end_falloff, "end_falloff", positive=True)
        self._check_bounds()
        if not 0.0 < check_number(self.expect_move_at, "expect_move_at") <= 1.0:
            raise InputError(f"must be in (0, 1], got {self.expect_move_at!r}",
                             field="expect_move_at")
        if self.decision_error >= 1.0:
            raise InputError(f"must be below 1, got {self.decision_error!r}",
                             field="decision_error")
        if self.settle not in ("body", "scene"):
            raise InputError(f"must be body or scene, got {self.settle!r}", field="settle")
        if self.background not in ("process", "thread"):
            raise InputError(f"must be process or thread, got {self.background!r}",
                             field="background")
        check_mode(self.stays_mode, "stays_mode")

    def _check_bounds(self) -> None:
        """The bounds on the work and the plausible ranges (see the module docstring)."""
        lim = limits()
        for name in ("samples", "horizon", "position_noise", "yaw_noise"):
            check_at_most(getattr(self, name), getattr(lim, name), name, name)
        check_at_most(self.moved_distance, lim.coordinate, "moved_distance", "coordinate")
        for name in ("moved_angle", "settle_angle"):
            check_at_most(getattr(self, name), math.pi, name)
        for name in ("default_friction", "floor_friction"):
            check_at_most(getattr(self, name), lim.friction, name, "friction")
        if not 1e-4 <= self.time_step <= 0.1:
            raise InputError(f"must be from 0.0001 to 0.1 s, got {self.time_step!r}",
                             field="time_step")
        check_at_most(self.solver_iterations, 1000, "solver_iterations")
        check_at_most(self.solver_residual, 1.0, "solver_residual")
        check_at_most(self.copies, MAX_COPIES, "copies")
        check_at_most(self.settle_margin, lim.coordinate, "settle_margin", "coordinate")
        check_at_most(self.gravity, 100.0, "gravity")

    def moved(self, distance: float, angle: float) -> bool:
        """Whether a body that went ``distance`` (m) and turned ``angle`` (rad) moved."""
        return distance > self.moved_distance or angle > self.moved_angle

    @property
    def round_size(self) -> int:
        """Rollouts per round of the sequential sampling."""
        return min(self.min_samples, self.samples)

    def copies_for(self, bodies: int) -> int:
        """Copies of a scene of ``bodies`` simulated bodies in one world: at most
        ``copies``, at most a round, and at most ``copy_bodies`` bodies in all."""
        return max(1, min(self.copies, self.round_size, self.copy_bodies // max(1, bodies)))

    @property
    def max_steps(self) -> int:
        """Steps of a rollout that runs the whole horizon."""
        return max(1, round(self.horizon / self.time_step))
