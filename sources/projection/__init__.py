"""The ``projection`` knowledge source: what will move or fall, by simulating forward.

Simulation-based projection (Kunze et al.; Mösenlechner & Beetz) with noisy physical
simulation (Battaglia et al. 2013): the scene graph becomes a PyBullet world
(:mod:`.world`), which is rolled forward ``samples`` times from the observed poses plus
seeded noise (:mod:`.rollout`). Two expectations per movable body (:mod:`.expectations`):

``projection:stays(X)`` (``probabilistic``)
    X stays where it is, with P(stays) = 1 − p_moved; ``pvalue`` mode by default.
``projection:ends_near(X)`` (``graded``)
    For a body expected to move (p_moved ≥ 0.5): once it moved, how near it is to the
    projected mean resting position (1 within 5 cm plus the projection's spread, 0 at 20 cm
    beyond).

Tree paths are ``projection/<rule>``. The projections run in the source's own background
worker (a process by default: PyBullet holds the GIL), only when the scene changed in a
way that matters, and are taken up at fixed points so that ``replay`` is deterministic
(:mod:`.projector`).

Thresholds (:class:`ProjectionConfig`, all documented there): at most 16 samples over a 2 s
horizon; pose noise σ = 2 mm in x and y and 1° about z; a body *moved* beyond 2 cm or 5°;
time step 1/480 s with at most 35 solver iterations; a body has *settled* once it has
moved slower than 5 mm/s and 0.05 rad/s for 0.05 s.

How many samples (:mod:`.sequential`): the rollouts run in rounds of 8. After the first
round, sampling stops if every body moved in all 8 rollouts or in none (and the same for
"anything moved"); otherwise all 16 run. In general, a round's counts must pass an exact
binomial test against ``expect_move_at`` at level 1 %/2^i after round i, which bounds the
chance of stopping early with a body's ``p_moved`` on the wrong side of 0.5 by 1 %
(``decision_error``). ``p_moved`` is the fraction of the rollouts run; ``samples_used``
says how many ran.

Why these engine settings: on the upstream-labelled block stacks (``../shared/data/stacks``,
tall 10-box stacks) the fine reference (1/1000 s, 150 iterations) agreed with every label
we tried, while 1/120 s with 20 iterations called more than half of the stable stacks
unstable, and even PyBullet's default (1/240 s, 50) let 2 % of them jitter apart. 1/480 s
with 35 iterations agreed like the reference (noise off, one sample, the upstream
criterion; over all 4,157 stacks, of which one of each class is refused for boxes that
start deep inside one another: 2,147 of 2,154 stable and 2,000 of 2,001 unstable, 99.7 %
and 99.95 %, the same stacks before and after the changes of issue 13; upstream's own
replay in PyBullet 3.2.7 agreed on 99.3 % and 100 %). The solver stops iterating once its
squared residual is below 1e-5 (PyBullet's default 1e-7): settled contacts meet that in a
few iterations, which made the toppling tower of the benchmark about a quarter cheaper and
kept every stack's verdict; 1e-4 let 2 of the first 149 stable stacks jitter apart.
``tests/sources/projection/test_accuracy.py`` checks the settings against the reference on
random towers.

Why it is cheap (:mod:`.settling`, :mod:`.world`): a body that has settled is put to sleep
unless something moving is near (and woken when something comes near), so bodies at rest
cost next to nothing while another falls; a round's samples run side by side as copies of
the scene in one PyBullet world (up to 8, for scenes of up to 4 bodies; 32 bodies in all),
one ``stepSimulation`` for all. ``python bench/projection.py`` measures the CPU time of a
projection against one plain 2 s rollout at PyBullet's defaults, building included: a
table of 20 resting objects, the same with a cup falling 30 cm onto it, and a toppling
three-box tower (see that benchmark for the figures and where they do not hold).

Requires the extra ``projection`` (pybullet); meshes are read through trimesh (``physics``).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import ClassVar

from kb_expect.expectations.expectation import Expectation, SceneView
from kb_expect.plugins.source import KnowledgeSource, Reads, by_rule
from kb_expect.scene.graph import FLOOR_ID

from .config import ProjectionConfig
from .expectations import EndsNearExpectation, StaysExpectation
from .projector import Projector

__all__ = ["ProjectionSource", "ProjectionConfig"]


class ProjectionSource(KnowledgeSource):
    """What will move, predicted by noisy physical simulation (see the module docstring).

    Parameters
    ----------
    config:
        The thresholds and engine settings; :class:`ProjectionConfig` by default.
    """

    name: ClassVar[str] = "projection"
    description: ClassVar[str] = ("what will move or fall, by simulating the scene forward "
                                  "(PyBullet, noisy rollouts)")
    reads: ClassVar[Reads] = Reads(entity_types=frozenset({"*"}))
    requires: ClassVar[tuple[tuple[str, str], ...]] = (("pybullet", "projection"),
                                                        ("trimesh", "physics"))

    def __init__(self, config: ProjectionConfig | None = None) -> None:
        self.config = config or ProjectionConfig()
        self.projector = Projector(self.config)

    category_of = by_rule  # <source>/<rule> in the tree

    def generate(self, scene: SceneView) -> Iterator[Expectation]:
        for e in sorted(scene.entities(), key=lambda e: e.id):
            if e.id == FLOOR_ID or e.fixed or e.shape is None:
                continue
            yield StaysExpectation(self.name, e.id, self.projector)
            yield EndsNearExpectation(self.name, e.id, self.projector)

    def close(self) -> None:
        """Stop the background projections and release their worker process (or thread)
        and PyBullet worlds (:meth:`.projector.Projector.close`); called by
        :meth:`kb_expect.runtime.monitor.Monitor.close`. Calling it again does nothing."""
        self.projector.close()
