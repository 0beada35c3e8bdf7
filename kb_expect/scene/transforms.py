"""Poses and rotations: checked at the boundary, then plain numpy.

Names follow pytransform3d: ``cup2world`` is the transform from the cup's frame to the
world's. Quaternions are ``[qx, qy, qz, qw]`` (ROS and PyBullet order). Check functions
return the cleaned value, so validation and normalisation happen in one place.

Examples
--------
>>> q = check_quaternion([0, 0, 0, 2])
>>> q.tolist()
[0.0, 0.0, 0.0, 1.0]
>>> rotation_angle(quaternion_multiply(quaternion_conjugate(q), q))
0.0
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from kb_expect.base.checks import check_number, over_limit, shown
from kb_expect.base.limits import limits
from kb_expect.base.records import slot_setters
from kb_expect.base.tolerances import DEFAULT_TOLERANCES
from kb_expect.errors import InputError

__all__ = ["Pose", "check_vector", "check_quaternion", "quaternion_to_matrix",
           "quaternion_multiply", "quaternion_conjugate", "rotation_angle", "yaw_quaternion",
           "IDENTITY_QUATERNION"]

Array = NDArray[np.float64]
IDENTITY_QUATERNION: Array = np.array([0.0, 0.0, 0.0, 1.0])
IDENTITY_QUATERNION.flags.writeable = False


_BIG_INT = 10**300


def is_plain_finite(x: object) -> bool:
    """A float that is finite, or an int a float can hold: the common case, checked fast."""
    tx = type(x)
    return (tx is float and x - x == 0.0) or (  # type: ignore[operator]
        tx is int and -_BIG_INT < x < _BIG_INT)  # type: ignore[operator]


def is_plain_within(x: object, bound: float) -> bool:
    """A float or an int of magnitude at most ``bound`` (so finite): checked fast."""
    tx = type(x)
    return (tx is float or tx is int) and -bound <= x <= bound  # type: ignore[operator]


def _finite_numbers(value: object, n: int, field: str, bound: float | None = None
                    ) -> list[float]:
    if type(value) is list and len(value) == n and (
            all(is_plain_finite(x) for x in value) if bound is None else
            all(is_plain_within(x, bound) for x in value)):
        return value  # type: ignore[return-value]
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise InputError(f"must be a list of {n} numbers, got {shown(value)}", field=field)
    numbers = [check_number(x, field) for x in value]
    if bound is not None:
        for x in numbers:
            if abs(x) > bound:
                raise over_limit(x, field, "coordinate", bound, unit=" m")
    return numbers


def check_vector(value: object, field: str = "position", n: int = 3,
                 bound: float | None = None) -> Array:
    """``value`` as a read-only float array of ``n`` finite numbers, or InputError.

    With ``bound`` (a position's: the ``coordinate`` limit of :mod:`kb_expect.base.limits`),
    every number's magnitude must be at most ``bound``.
    """
    arr = np.array(_finite_numbers(value, n, field, bound), dtype=float)
    arr.setflags(write=False)
    return arr


def check_quaternion(value: object, field: str = "orientation") -> Array:
    """``value`` as a unit quaternion ``[qx, qy, qz, qw]``; refuses zero or non-finite ones."""
    q = np.array(_finite_numbers(value, 4, field))
    big = float(np.max(np.abs(q)))
    if big > 1.0:  # scale first, so huge components do not overflow the norm
        q = q / big
    norm = float(np.linalg.norm(q))
    if norm < DEFAULT_TOLERANCES.quaternion_norm_min:
        raise InputError(f"quaternion {value!r} has norm {norm:g} and cannot be normalised",
                         field=field)
    q = q / norm
    if q[3] < 0:  # one canonical sign, so equal rotations compare equal
        q = -q
    if q[3] == 1.0:
        return IDENTITY_QUATERNION  # shared, so code can test `is IDENTITY_QUATERNION`
    q.flags.writeable = False
    return q


def quaternion_to_matrix(q: Array) -> Array:
    """The 3×3 rotation matrix of a unit quaternion ``[qx, qy, qz, qw]``."""
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def quaternion_multiply(a: Array, b: Array) -> Array:
    """The Hamilton product ``a ⊗ b`` (apply ``b``, then ``a``)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz])


def quaternion_conjugate(q: Array) -> Array:
    """The inverse rotation of a unit quaternion."""
    return np.array([-q[0], -q[1], -q[2], q[3]])


def rotation_angle(q: Array) -> float:
    """The angle in radians, in [0, π], of the rotation ``q``."""
    return float(2.0 * math.acos(min(1.0, abs(float(q[3])))))


def yaw_quaternion(yaw: float) -> Array:
    """The rotation by ``yaw`` radians about z."""
    return np.array([0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)])


@dataclass(frozen=True, slots=True)
class Pose:
    """A position and an orientation; ``thing2world`` maps the thing's frame to the world."""

    position: Array
    orientation: Array = field(default_factory=lambda: IDENTITY_QUATERNION)

    @property
    def rotation(self) -> Array:
        """The 3×3 rotation matrix."""
        return quaternion_to_matrix(self.orientation)

    def transform(self, points: Array) -> Array:
        """Points (n×3) from the local frame into the parent frame."""
        if self.orientation is IDENTITY_QUATERNION:
            return points + self.position
        return points @ self.rotation.T + self.position

    def compose(self, local: Pose) -> Pose:
        """``self ∘ local``: a pose given relative to this one, in this one's parent frame."""
        return Pose(self.transform(local.position[None, :])[0],
                    quaternion_multiply(self.orientation, local.orientation))

    def distance(self, other: Pose) -> tuple[float, float]:
        """(translation in metres, rotation angle in radians) between two poses."""
        d = math.dist(self.position.tolist(), other.position.tolist())
        if self.orientation is other.orientation:
            return d, 0.0
        # the angle of q1* ⊗ q2 is 2·acos(|q1 · q2|)
        dot = abs(sum(a * b for a, b in zip(self.orientation.tolist(),
                                            other.orientation.tolist())))
        return d, 2.0 * math.acos(min(1.0, dot))

    @staticmethod
    def at(position: Array) -> Pose:
        """``Pose(position)`` with the shared identity orientation, made without the frozen
        dataclass's ``__init__``: the pose of most perception frames, made fast."""
        pose = _new_pose(Pose)
        _set_position(pose, position)
        _set_orientation(pose, IDENTITY_QUATERNION)
        return pose

    def to_dict(self) -> dict[str, list[float]]:
        """SPEC §1 form."""
        return {"position": [float(x) for x in self.position],
                "orientation": [float(x) for x in self.orientation]}

    @staticmethod
    def parse(value: object, field: str = "pose") -> Pose:
        """A SPEC §1 pose mapping, checked; ``orientation`` may be left out."""
        if not isinstance(value, dict):
            raise InputError(f"must be a mapping with position and orientation, got {shown(value)}",
                             field=field)
        unknown = set(value) - {"position", "orientation"}
        if unknown:
            raise InputError(f"unknown field(s) {sorted(unknown)}; expected position, "
                             "orientation", field=field)
        if "position" not in value:
            raise InputError("is missing 'position'", field=field)
        pos = check_vector(value["position"], f"{field}.position", bound=limits().coordinate)
        if "orientation" in value:
            return Pose(pos, check_quaternion(value["orientation"], f"{field}.orientation"))
        return Pose(pos)


_new_pose = object.__new__
_set_position, _set_orientation = slot_setters(Pose)


def points_of(values: Sequence[Sequence[float]]) -> Array:
    """A float array of points (n×3)."""
    return np.asarray(values, dtype=float).reshape(-1, 3)
