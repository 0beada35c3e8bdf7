"""Our shapes as python-fcl geometry, and the mass properties the support rules need.

Each :class:`kb_expect.scene.shapes.Shape` becomes a tuple of *parts*: ``(fcl geometry, local
pose)`` pairs, the local pose relative to the body (``None`` for the body's own frame).

=========== ===========================================================================
shape       fcl geometry
=========== ===========================================================================
Box         ``fcl.Box(x, y, z)``
Cylinder    ``fcl.Cylinder(radius, height)`` (axis along local z, as in SPEC §1)
Sphere      ``fcl.Sphere(radius)``
Mesh        ``fcl.BVHModel`` of the mesh's own triangles (exact surface, OBB tree)
Compound    one part per sub-shape, with the sub-shape's pose composed in
=========== ===========================================================================

The geometry is built once per shape and shared by every body of that shape (python-fcl
objects hold their geometry alive). fcl wants quaternions as ``[w, x, y, z]``; our poses are
``[x, y, z, w]`` (:mod:`kb_expect.scene.transforms`): :func:`fcl_transform` converts.

The centre of mass is the shape's volume centroid at uniform density: the origin of a box,
cylinder or sphere; a closed mesh's volume centroid (through trimesh), else the centre of
its bounds; the volume-weighted centroid of a compound's parts.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from kb_expect.base.extras import require
from kb_expect.errors import InputError
from kb_expect.scene.shapes import (
    Box,
    Compound,
    Cylinder,
    Mesh,
    Shape,
    Sphere,
    local_bounds,
    local_com,
)
from kb_expect.scene.transforms import Pose

__all__ = ["fcl_parts", "fcl_transform", "shape_frame"]


@functools.lru_cache(maxsize=4096)
def fcl_parts(shape: Shape) -> tuple[tuple[Any, Pose | None], ...]:
    """The fcl geometries of ``shape`` with their poses relative to the body (cached)."""
    fcl: Any = require("fcl", "physics")
    if isinstance(shape, Compound):
        out: list[tuple[Any, Pose | None]] = []
        for sub, sub2body in shape.parts:
            for geom, local in fcl_parts(sub):
                out.append((geom, sub2body if local is None else sub2body.compose(local)))
        return tuple(out)
    if isinstance(shape, Box):
        return ((fcl.Box(*(float(s) for s in shape.size)), None),)
    if isinstance(shape, Cylinder):
        return ((fcl.Cylinder(float(shape.radius), float(shape.height)), None),)
    if isinstance(shape, Sphere):
        return ((fcl.Sphere(float(shape.radius)), None),)
    if isinstance(shape, Mesh):
        model = fcl.BVHModel()
        model.beginModel(len(shape.vertices), len(shape.faces))
        model.addSubModel(np.asarray(shape.vertices, dtype=float),
                          np.asarray(shape.faces, dtype=np.int64))
        model.endModel()
        return ((model, None),)
    raise InputError(f"naive_physics cannot model a shape of kind {shape.kind!r}",
                     field="shape")


def fcl_transform(pose: Pose) -> Any:
    """The ``fcl.Transform`` of ``pose`` (quaternion reordered to fcl's ``[w, x, y, z]``)."""
    fcl: Any = require("fcl", "physics")
    x, y, z, w = (float(v) for v in pose.orientation)
    return fcl.Transform(np.array([w, x, y, z]), np.asarray(pose.position, dtype=float))


Triple = tuple[float, float, float]


@functools.lru_cache(maxsize=4096)
def shape_frame(shape: Shape) -> tuple[Triple, Triple, Triple]:
    """The shape's local bounds (lower, upper) and centre of mass as plain floats (cached):
    for a body that is not turned, its world bounds and centre are these shifted."""
    lo, hi = local_bounds(shape)
    com = local_com(shape)
    a, b, c = lo.tolist(), hi.tolist(), com.tolist()
    return (a[0], a[1], a[2]), (b[0], b[1], b[2]), (c[0], c[1], c[2])
