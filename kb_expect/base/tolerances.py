"""Every numeric tolerance of the project, in one documented place.

Code reads tolerances from a :class:`Tolerances` value instead of scattering literals, so a
user can see, and change, what "equal", "moved" or "sums to one" means.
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
    """

    distribution_sum: float = 1e-6
    normality_eps: float = 1e-9
    quaternion_norm_min: float = 1e-6


DEFAULT_TOLERANCES = Tolerances()
