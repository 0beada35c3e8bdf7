"""Shapes of physical bodies (SPEC §2): box, cylinder, sphere, mesh, and parts.

A shape is plain, immutable data in the body's own frame, centred as SPEC §1 says (a box's
centre, a cylinder's centre with its axis along local z, a sphere's centre, a mesh's own
origin). :meth:`Shape.hull_points` gives points whose convex hull contains the shape; that
is enough for axis-aligned bounds and footprints. Mesh files are read through trimesh (the
``physics`` extra) and only from allowed folders.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .checks import check_number
from .errors import InputError
from .source import require
from .transforms import IDENTITY_QUATERNION, Array, Pose

__all__ = ["Shape", "Box", "Cylinder", "Sphere", "Mesh", "Compound", "parse_shape",
           "aabb", "volume_of", "local_com"]


class Shape:
    """Base of the shape types."""

    kind: str = "shape"

    def hull_points(self) -> Array:
        """Points (n×3, local frame) whose convex hull contains the shape."""
        raise NotImplementedError

    def to_dict(self) -> dict[str, object]:
        """SPEC §2 form."""
        raise NotImplementedError


def _positive(value: object, field: str) -> float:
    return check_number(value, field, positive=True)


@dataclass(frozen=True, slots=True)
class Box(Shape):
    """A box of full extents ``size`` = [x, y, z]."""

    size: tuple[float, float, float]
    kind = "box"

    def hull_points(self) -> Array:
        h = np.asarray(self.size) / 2.0
        return np.array([[sx * h[0], sy * h[1], sz * h[2]]
                         for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])

    def to_dict(self) -> dict[str, object]:
        return {"box": {"size": list(self.size)}}


@dataclass(frozen=True, slots=True)
class Cylinder(Shape):
    """A cylinder of ``radius`` and ``height`` about local z (hull: a 16-gon prism around
    it, within 2 % of the radius)."""

    radius: float
    height: float
    kind = "cylinder"

    def hull_points(self) -> Array:
        n = 16
        r = self.radius / math.cos(math.pi / n)  # the polygon circumscribes the circle
        ang = np.arange(n) * 2 * math.pi / n
        ring = np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1)
        h = self.height / 2.0
        return np.vstack([np.column_stack([ring, np.full(n, -h)]),
                          np.column_stack([ring, np.full(n, h)])])

    def to_dict(self) -> dict[str, object]:
        return {"cylinder": {"radius": self.radius, "height": self.height}}


@dataclass(frozen=True, slots=True)
class Sphere(Shape):
    """A sphere of ``radius`` (hull: its bounding box's corners)."""

    radius: float
    kind = "sphere"

    def hull_points(self) -> Array:
        return Box((2 * self.radius,) * 3).hull_points()

    def to_dict(self) -> dict[str, object]:
        return {"sphere": {"radius": self.radius}}


@dataclass(frozen=True, slots=True, eq=False)
class Mesh(Shape):
    """A triangle mesh read from an OBJ or STL ``file``, scaled by ``scale``.

    ``vertices`` (n×3) and ``faces`` (m×3) are read once, at load, through trimesh.
    """

    file: Path
    scale: float
    vertices: Array = field(repr=False)
    faces: NDArray[np.int64] = field(repr=False)
    kind = "mesh"

    def hull_points(self) -> Array:
        return self.vertices

    def to_dict(self) -> dict[str, object]:
        return {"mesh": {"file": str(self.file), "scale": self.scale}}


@dataclass(frozen=True, slots=True, eq=False)
class Compound(Shape):
    """Several shapes, each with a pose relative to the body (SPEC ``parts``)."""

    parts: tuple[tuple[Shape, Pose], ...]
    kind = "parts"

    def hull_points(self) -> Array:
        return np.vstack([pose.transform(shape.hull_points()) for shape, pose in self.parts])

    def to_dict(self) -> dict[str, object]:
        return {"parts": [{"shape": s.to_dict(), "pose": p.to_dict()} for s, p in self.parts]}


@functools.lru_cache(maxsize=8192)
def hull_of(shape: Shape) -> Array:
    """``shape.hull_points()``, computed once per shape and read-only."""
    pts = np.ascontiguousarray(shape.hull_points(), dtype=float)
    pts.flags.writeable = False
    return pts


def local_bounds(shape: Shape) -> tuple[Array, Array]:
    """The shape's axis-aligned bounds in its own frame (read-only arrays), computed once
    and kept on the shape (an immutable value)."""
    try:
        return shape.__dict__["_local_bounds"]  # type: ignore[no-any-return]
    except KeyError:
        pass
    pts = hull_of(shape)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    lo.flags.writeable = hi.flags.writeable = False
    shape.__dict__["_local_bounds"] = (lo, hi)
    return lo, hi


def aabb(shape: Shape, pose: Pose) -> tuple[Array, Array]:
    """The world axis-aligned bounds (lower, upper corners) of ``shape`` at ``pose``."""
    if pose.orientation is IDENTITY_QUATERNION:  # no rotation: shift the local bounds
        lo, hi = local_bounds(shape)
        return lo + pose.position, hi + pose.position
    pts = pose.transform(hull_of(shape))
    return pts.min(axis=0), pts.max(axis=0)


def load_mesh(path: Path, scale: float, field: str) -> Mesh:
    """Read an OBJ or STL file through trimesh into a :class:`Mesh`."""
    trimesh = require("trimesh", "physics")
    if path.suffix.lower() not in (".obj", ".stl"):
        raise InputError(f"mesh file {str(path)!r} must be .obj or .stl", field=field)
    if not path.is_file():
        raise InputError(f"mesh file {str(path)!r} does not exist", field=field)
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)  # type: ignore[attr-defined]
    except Exception as exc:
        raise InputError(f"mesh file {str(path)!r} cannot be read: {exc}", field=field) from None
    vertices = np.asarray(getattr(loaded, "vertices", ()), dtype=float) * scale
    faces = np.asarray(getattr(loaded, "faces", ()), dtype=np.int64)
    if vertices.ndim != 2 or len(vertices) < 4 or not np.isfinite(vertices).all():
        raise InputError(f"mesh file {str(path)!r} has no usable vertices", field=field)
    vertices.flags.writeable = False
    faces.flags.writeable = False
    return Mesh(path, scale, vertices, faces)


def _inside(path: Path, folders: Sequence[Path]) -> bool:
    return any(path.is_relative_to(f) for f in folders)


def parse_shape(value: object, field: str, *, base: Path | None,
                allowed: Sequence[Path]) -> Shape:
    """A SPEC §2 shape mapping (``{box: {size}}``, ...), checked.

    Mesh paths resolve relative to ``base`` and must lie inside one of ``allowed``.
    """
    if not isinstance(value, dict) or len(value) != 1:
        raise InputError(f"must be one of box, cylinder, sphere, mesh, got {value!r}",
                         field=field)
    (kind, spec), = value.items()
    if not isinstance(spec, dict):
        raise InputError(f"must be a mapping, got {spec!r}", field=f"{field}.{kind}")

    def only(*keys: str) -> None:
        extra = set(spec) - set(keys)
        missing = [k for k in keys if k not in spec and k != "scale"]
        if extra:
            raise InputError(f"unknown field(s) {sorted(extra)}; expected {list(keys)}",
                             field=f"{field}.{kind}")
        if missing:
            raise InputError(f"is missing {missing[0]!r}", field=f"{field}.{kind}")

    if kind == "box":
        only("size")
        size = spec["size"]
        if not isinstance(size, list) or len(size) != 3:
            raise InputError(f"must be 3 positive numbers, got {size!r}",
                             field=f"{field}.box.size")
        return Box(tuple(_positive(s, f"{field}.box.size") for s in size))  # type: ignore[arg-type]
    if kind == "cylinder":
        only("radius", "height")
        return Cylinder(_positive(spec["radius"], f"{field}.cylinder.radius"),
                        _positive(spec["height"], f"{field}.cylinder.height"))
    if kind == "sphere":
        only("radius")
        return Sphere(_positive(spec["radius"], f"{field}.sphere.radius"))
    if kind == "mesh":
        only("file", "scale")
        file = spec["file"]
        if not isinstance(file, str) or not file:
            raise InputError(f"must be a file path, got {file!r}", field=f"{field}.mesh.file")
        scale = _positive(spec.get("scale", 1.0), f"{field}.mesh.scale")
        path = ((base / file) if base is not None else Path(file)).resolve()
        if not _inside(path, [a.resolve() for a in allowed]):
            raise InputError(f"mesh path {file!r} leaves the allowed folders "
                             f"({', '.join(str(a) for a in allowed)})", field=f"{field}.mesh.file")
        return load_mesh(path, scale, f"{field}.mesh.file")
    raise InputError(f"unknown shape {kind!r}; expected box, cylinder, sphere or mesh",
                     field=field)


@functools.lru_cache(maxsize=4096)
def volume_of(shape: Shape) -> float:
    """The shape's volume in m³ (a mesh that is not closed: its bounds' volume)."""
    if isinstance(shape, Box):
        return float(np.prod(shape.size))
    if isinstance(shape, Cylinder):
        return math.pi * shape.radius ** 2 * shape.height
    if isinstance(shape, Sphere):
        return 4.0 / 3.0 * math.pi * shape.radius ** 3
    if isinstance(shape, Compound):
        return sum(volume_of(sub) for sub, _ in shape.parts)
    mesh = _closed_mesh(shape)
    if mesh is not None:
        return float(abs(mesh.volume))
    lo, hi = local_bounds(shape)
    return float(np.prod(hi - lo))


@functools.lru_cache(maxsize=4096)
def local_com(shape: Shape) -> Array:
    """The shape's centre of mass in its own frame, at uniform density (read-only)."""
    if isinstance(shape, (Box, Cylinder, Sphere)):
        com = np.zeros(3)
    elif isinstance(shape, Compound):
        weights = np.array([volume_of(sub) for sub, _ in shape.parts])
        centres = np.array([pose.transform(local_com(sub)[None, :])[0]
                            for sub, pose in shape.parts])
        com = (weights[:, None] * centres).sum(axis=0) / weights.sum()
    else:
        mesh = _closed_mesh(shape)
        if mesh is not None:
            com = np.asarray(mesh.center_mass, dtype=float)
        else:
            lo, hi = local_bounds(shape)
            com = (lo + hi) / 2.0
    com.setflags(write=False)
    return com


def _closed_mesh(shape: Shape) -> Any:
    """A trimesh of a :class:`Mesh` that is closed and has a positive volume, else ``None``."""
    if not isinstance(shape, Mesh):
        return None
    trimesh: Any = require("trimesh", "physics")
    mesh = trimesh.Trimesh(vertices=shape.vertices, faces=shape.faces, process=False)
    if not mesh.is_watertight or not mesh.volume > 0:
        return None
    return mesh
