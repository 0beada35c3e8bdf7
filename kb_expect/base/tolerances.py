"""Every numeric tolerance of the framework, in one documented place.

Code reads tolerances from a :class:`Tolerances` value instead of scattering literals, so a
user can see, and change, what "equal", "moved" or "sums to one" means.

Where the tolerances of one part live:

- the framework's own (this module): distributions, normalities, quaternions, p-value
  ties, region boundaries, the ranking of violations, comparing two trees, the slack of a
  period in stream time, the decimals of derived figures;
- an alert's default clear margin: :attr:`kb_expect.runtime.alerts.AlertRule.CLEAR_MARGIN`;
- importing a semantic map (wall thickness, tilt, room height):
  :class:`kb_expect.io.semantic_map.MapImport`;
- the scene's derived relations (moved, near, on, on the floor):
  :class:`kb_expect.scene.graph.SceneTolerances`;
- each knowledge source's thresholds: its own frozen config dataclass
  (``GeometryConfig``, ``NaivePhysicsConfig``, ``ProjectionConfig``, ``StorageConfig``,
  ``HumanActivityConfig``);
- the bounds on what is accepted at all (sizes, counts, times): :mod:`kb_expect.base.limits`.

Examples
--------
>>> DEFAULT_TOLERANCES.pvalue_tie
1e-12
>>> Tolerances(region_slack=1e-9).region_slack
1e-09
>>> round(0.6 + 0.1 + 0.1, DEFAULT_TOLERANCES.ndigits)  # 0.7999999999999999 unrounded
0.8
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Tolerances", "DEFAULT_TOLERANCES"]


@dataclass(frozen=True, slots=True)
class Tolerances:
    """Numeric tolerances.

    Attributes
    ----------
    distribution_sum:
        A probabilistic expectation's distribution must sum to 1 within this (absolute).
    normality_eps:
        A measured normality may overshoot [0, 1] by this much from rounding; it is then
        clipped. Anything further out is nonsense and the validation fails.
    quaternion_norm_min:
        A quaternion whose norm is below this cannot be normalised and is refused.
    pvalue_tie:
        In ``pvalue`` mode, an outcome whose probability exceeds the observed one's by at
        most this *relative* amount counts as tied with it (at most as likely), so that two
        outcomes meant to be equally likely, whose probabilities differ only by rounding
        (``0.1 + 0.2`` against ``0.3``), score the same. 1e-12: far below any difference a
        model means, far above the rounding of a sum of a few dozen terms.
    region_slack:
        A point counts as inside a region's box when it lies at most this far (m) outside
        a face, so a point on the boundary stays inside after the rotation by the region's
        yaw rounds it (1e-12 m, a picometre).
    lowering_digits:
        :func:`kb_expect.tree.nodes.diagnose` ranks violations by their lowering rounded to
        this many decimals, so lowerings equal but for the rounding of different paths
        through the tree tie, and the tie-breakers (normality, then id) decide the order.
    tree_close:
        The default absolute tolerance of :func:`kb_expect.tree.nodes.is_close_tree` on
        each node's normality.
    time_slack:
        A span of stream time counts as reaching a duration when it falls short of it by
        at most this *relative* amount (1e-9: the duration times ``1 - time_slack``), so
        that times written as decimals (``0.1 + 0.2`` s against ``0.3`` s) do not miss a
        period by the rounding of ``t``. Read by the replay's validation schedule
        (:func:`kb_expect.runtime.replay.replay`, ``period``) and by the
        ``human_activity`` source's stop window.
    ndigits:
        Decimals a derived figure is rounded to where it must not depend on the rounding
        of the few floating-point operations that made it (12): an alert's margin
        (``0.6 + 0.1`` is ``0.7``), a yaw read from a quaternion, a projection's
        normality (``1 - p``). Unlike ``lowering_digits`` (a ranking key), these are
        figures that are printed and compared. 12 decimals keep every figure a user
        writes, and drop the noise of a few operations (about 1e-16 relative).
    """

    distribution_sum: float = 1e-6
    normality_eps: float = 1e-9
    quaternion_norm_min: float = 1e-6
    pvalue_tie: float = 1e-12
    region_slack: float = 1e-12
    lowering_digits: int = 12
    tree_close: float = 1e-12
    time_slack: float = 1e-9
    ndigits: int = 12


DEFAULT_TOLERANCES = Tolerances()
"""The tolerances the framework uses."""
