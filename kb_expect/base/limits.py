"""Every bound on what kb-expect accepts, in one documented place (beside the tolerances).

A number that is finite is not yet plausible: a box 1e200 m wide passes ``math.isfinite``
and then crashes FCL or PyBullet in native code. Every number, file and piece of work that
enters from outside (a world file, an event, a mesh, a command-line option, an HTTP request)
is checked against a :class:`Limits` value *where it enters*, and a value out of range is an
:class:`~kb_expect.errors.InputError` naming the field, the value and the bound.

The defaults suit a household robot and its logs: a house is not 10 km wide, no cup weighs
100 t, and no log runs past the year 2286. To raise a bound, set the environment variable
``KB_EXPECT_LIMITS`` to comma-separated ``name=value`` pairs, for example
``KB_EXPECT_LIMITS="samples=100000,horizon=3600"``; a wrong name or value there is itself an
error naming the variable. In Python, :func:`use_limits` puts other limits in force.

>>> limits().coordinate
10000.0
>>> Limits.parse("samples=20000,horizon=60").samples
20000
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

from kb_expect.errors import InputError

__all__ = ["Limits", "DEFAULT_LIMITS", "limits", "use_limits", "change_hint", "ENV_VAR"]

ENV_VAR = "KB_EXPECT_LIMITS"

_MIB = 1 << 20


@dataclass(frozen=True, slots=True)
class Limits:
    """Bounds on input. Each attribute says what it bounds; its unit is SI.

    Attributes
    ----------
    coordinate:
        Largest absolute value of any coordinate of a position, a region's centre or a
        path point (1e4 m: a campus map frame, far more than any house).
    size_max:
        Largest extent of a shape: a box's side, a cylinder's radius or height, a sphere's
        radius, a region's side, and a mesh's extent after scaling (1e3 m).
    size_min:
        Smallest extent of a shape (1e-6 m: a micron); smaller is below what any
        collision checker resolves.
    mass:
        Largest mass of a body (1e5 kg); 0 still means fixed.
    friction:
        Largest friction coefficient (100).
    time:
        Largest absolute time stamp (1e10 s: Unix time until the year 2286).
    angle:
        Largest absolute angle given in radians, such as a region's yaw (1e3 rad).
    speed:
        Largest speed, such as a robot's average navigation speed (10 m/s).
    path_points:
        Most points of a robot's planned path in a navigation event (10,000: a path
        sampled every 5 cm across a 500 m campus; a household planner gives tens).
    mesh_scale_min, mesh_scale_max:
        A mesh's ``scale`` (1e-6 to 1e3).
    depth:
        Deepest nesting of mappings and lists in a world document, an event line or a
        free-fact value such as ``context`` (32 levels; a SPEC world needs 7).
    yaml_nodes:
        Most nodes a YAML document may hold once its aliases are expanded (1,000,000): a
        "billion laughs" of anchors and aliases is refused before it is expanded.
    world_bytes:
        Largest world file (64 MiB).
    event_line_bytes:
        Longest line of an event stream (1 MiB).
    mesh_bytes:
        Largest mesh file (64 MiB).
    mesh_vertices, mesh_faces:
        Most vertices and faces of one mesh (200,000 and 400,000; the household meshes of
        the shared data have at most a few thousand).
    samples:
        Most noisy rollouts per world in ``project`` (10,000).
    horizon:
        Longest simulated horizon per rollout in ``project`` (600 s).
    project_bodies:
        Most bodies (fixed and movable) a world may have in ``project`` (1,000).
    position_noise:
        Largest standard deviation of the position noise in ``project`` (1 m).
    yaw_noise:
        Largest standard deviation of the yaw noise in ``project`` (π rad; the command line
        takes degrees: 180).
    """

    coordinate: float = 1e4
    size_max: float = 1e3
    size_min: float = 1e-6
    mass: float = 1e5
    friction: float = 100.0
    time: float = 1e10
    angle: float = 1e3
    speed: float = 10.0
    path_points: int = 10_000
    mesh_scale_min: float = 1e-6
    mesh_scale_max: float = 1e3
    depth: int = 32
    yaml_nodes: int = 1_000_000
    world_bytes: int = 64 * _MIB
    event_line_bytes: int = 1 * _MIB
    mesh_bytes: int = 64 * _MIB
    mesh_vertices: int = 200_000
    mesh_faces: int = 400_000
    samples: int = 10_000
    horizon: float = 600.0
    project_bodies: int = 1_000
    position_noise: float = 1.0
    yaw_noise: float = 3.141592653589793

    @classmethod
    def parse(cls, text: str, *, base: Limits | None = None,
              field: str = ENV_VAR) -> Limits:
        """``base`` (the defaults) with the ``name=value`` pairs of ``text`` applied.

        >>> Limits.parse("depth=8").depth
        8
        >>> Limits.parse("depht=8")  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        kb_expect.errors.InputError: KB_EXPECT_LIMITS: unknown limit 'depht'; expected one of ...
        """
        base = base if base is not None else DEFAULT_LIMITS
        fields = {f.name: f for f in dataclasses.fields(cls)}
        changes: dict[str, float | int] = {}
        for pair in (p.strip() for p in text.split(",")):
            if not pair:
                continue
            name, sep, value = (s.strip() for s in pair.partition("="))
            if name not in fields:
                raise InputError(f"unknown limit {name!r}; expected one of {sorted(fields)}",
                                 field=field)
            whole = isinstance(getattr(base, name), int)
            try:
                number: float | int = int(value) if whole else float(value)
            except ValueError:
                number = -1
            if not sep or not number > 0 or number == float("inf"):
                kind = "a positive whole number" if whole else "a positive finite number"
                raise InputError(f"{name} must be {kind}, got {value!r}", field=field)
            changes[name] = number
        return dataclasses.replace(base, **changes) if changes else base  # type: ignore[arg-type]


DEFAULT_LIMITS = Limits()

def change_hint(name: str) -> str:
    """How a message about the bound ``name`` says which bound it is and how to change it:
    the one wording every limit error ends with.

    >>> change_hint("depth")
    '(depth; KB_EXPECT_LIMITS="depth=..." changes it)'
    """
    return f'({name}; {ENV_VAR}="{name}=..." changes it)'


_override: Limits | None = None
_cached: tuple[str, Limits] = ("", DEFAULT_LIMITS)


def limits() -> Limits:
    """The limits in force: those put in force by :func:`use_limits`, else the defaults
    raised or lowered by ``KB_EXPECT_LIMITS`` (parsed once per distinct value of it).

    A call costs an environment look-up (under a microsecond); a loop over many inputs,
    such as the lines of an event stream, asks once and passes the value on.
    """
    global _cached
    if _override is not None:
        return _override
    text = os.environ.get(ENV_VAR, "")
    if text != _cached[0]:
        _cached = (text, Limits.parse(text))
    return _cached[1]


def use_limits(new: Limits | None) -> Limits:
    """Put ``new`` in force for this process, over ``KB_EXPECT_LIMITS`` (``None``: follow
    the variable again), and return the limits now in force.

    >>> old = limits()
    >>> use_limits(Limits(depth=4)).depth
    4
    >>> use_limits(None) == old
    True
    """
    global _override
    _override = new
    return limits()
