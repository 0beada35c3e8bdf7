"""What the camera sees: visual shapes from ``pybullet_data``'s real assets, never colliding.

The physics of a simulation is built from SPEC §2 shapes only (what ``world.yaml`` says is
exactly what collides, and the monitor reads that file). This module gives the *pictures* a
better look, with the assets that ship with PyBullet (``pybullet_data``, part of the
``projection`` extra; nothing is downloaded):

* :func:`humanoid_parts`: ``humanoid/humanoid.urdf`` (the DeepMimic humanoid) standing in its
  zero pose, turned z-up and scaled to a person's height, as a list of :class:`VisualPart`
  (spheres, capsules and boxes, coloured as skin, shirt, trousers and shoes);
* :func:`husky_parts`: the Husky mobile base's meshes (``husky/meshes/*.stl``: chassis,
  four wheels, top plate, rail and bumpers) scaled to a robot's footprint;
* :func:`table_parts`: ``table/table.obj`` (a unit cube with the texture
  ``table/table.png``) stretched over each box part of a table, as ``table.urdf`` does.

A list of parts becomes one visual shape (:func:`visual_shape`, Bullet's
``createVisualShapeArray``), used either as the visual of a body whose collision shape is a
SPEC shape (:meth:`kb_expect.sim.world.SimWorld.add_body`) or as a body of its own with no
collision shape at all (:meth:`kb_expect.sim.world.SimWorld.add_visual`): rays
(``rayTestBatch``) and contacts pass through it, so the sensor's detections and the physics
are the same with or without it.

The URDF is read here as XML (the humanoid's joints are at zero, so each link's frame is the
sum of its joints' offsets) rather than loaded into a client, so building a person costs one
``createVisualShapeArray`` call and prints nothing.

Examples
--------
>>> parts = humanoid_parts(1.7)
>>> len(parts), round(max(p.top for p in parts), 3), round(min(p.bottom for p in parts), 3)
(15, 1.7, 0.0)
>>> [p.kind for p in husky_parts(0.6)][:2]
['mesh', 'mesh']
"""

from __future__ import annotations

import functools
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from kb_expect.base.extras import require
from kb_expect.errors import InputError
from kb_expect.scene.shapes import Box, Compound, Cylinder, Shape, Sphere
from kb_expect.scene.transforms import Pose, quaternion_to_matrix, yaw_quaternion

__all__ = ["VisualPart", "data_path", "humanoid_parts", "husky_parts", "robot_parts",
           "table_parts", "visual_shape", "apply_textures"]

SKIN = (0.87, 0.68, 0.55, 1.0)
SHIRT = (0.2, 0.4, 0.75, 1.0)
TROUSERS = (0.22, 0.22, 0.28, 1.0)
SHOES = (0.12, 0.1, 0.08, 1.0)
_HUMAN_COLOURS = {"neck": SKIN, "chest": SHIRT, "root": TROUSERS, "shoulder": SHIRT,
                  "elbow": SKIN, "wrist": SKIN, "hip": TROUSERS, "knee": TROUSERS,
                  "ankle": SHOES}


@dataclass(frozen=True)
class VisualPart:
    """One visual shape of a body, in the body's own frame.

    Parameters
    ----------
    kind:
        ``"box"``, ``"sphere"``, ``"cylinder"``, ``"capsule"`` (along its z axis; ``length``
        is the straight part) or ``"mesh"`` (``file`` scaled by ``scale``).
    size:
        The box's full size, or ``(radius, length)`` for a cylinder or capsule, ``(radius,)``
        for a sphere.
    position, orientation:
        The part's frame in the body's frame (a quaternion ``[x, y, z, w]``).
    rgba:
        Its colour (white leaves a texture as it is).
    file, scale:
        The mesh file (an absolute path) and its per-axis scale.
    texture:
        An image file to put on the part (:func:`apply_textures`), or ``None``.
    bottom, top:
        The part's lowest and highest z in the body's frame (to stand a body on the floor).
    """

    kind: str
    size: tuple[float, ...]
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    rgba: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    file: str = ""
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    texture: str | None = None
    bottom: float = field(default=0.0, compare=False)
    top: float = field(default=0.0, compare=False)


def data_path() -> str:
    """``pybullet_data``'s folder (the ``projection`` extra)."""
    module: Any = require("pybullet_data", "projection")
    return str(module.getDataPath())


def _asset(relative: str) -> str:
    path = os.path.join(data_path(), relative)
    if not os.path.isfile(path):
        raise InputError(f"pybullet_data has no {relative!r} (looked in {data_path()})",
                         field="asset")
    return path


def _rpy(text: str | None) -> np.ndarray:
    roll, pitch, yaw = (float(v) for v in (text or "0 0 0").split())
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy])


def _xyz(text: str | None) -> np.ndarray:
    return np.array([float(v) for v in (text or "0 0 0").split()])


def _origin(element: ET.Element | None) -> Pose:
    origin = None if element is None else element.find("origin")
    if origin is None:
        return Pose(np.zeros(3))
    return Pose(_xyz(origin.get("xyz")), _rpy(origin.get("rpy")))


@functools.lru_cache(maxsize=4)
def _humanoid_unit() -> tuple[VisualPart, ...]:
    """The humanoid's collision geometry (it has no visual of its own) at zero pose, z-up,
    in the URDF's units, each part with its link's colour."""
    with open(_asset("humanoid/humanoid.urdf"), "rb") as f:
        raw = f.read()
    root = ET.fromstring(raw.split(b"\0", 1)[0].decode("utf-8", "replace"))
    parent_of: dict[str, tuple[str, Pose]] = {}
    for joint in root.iter("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            continue
        parent_of[str(child.get("link"))] = (str(parent.get("link")), _origin(joint))

    @functools.cache
    def frame(link: str) -> Pose:  # zero joint angles: the joints' offsets composed
        if link not in parent_of:
            # the DeepMimic model is y-up: turn it z-up (+90° about x), facing +x
            return Pose(np.zeros(3), np.array([math.sin(math.pi / 4), 0, 0,
                                               math.cos(math.pi / 4)]))
        parent, offset = parent_of[link]
        return frame(parent).compose(offset)

    parts = []
    for link in root.iter("link"):
        name = str(link.get("name"))
        for collision in link.iter("collision"):
            geometry = collision.find("geometry")
            if geometry is None or len(geometry) == 0:
                continue
            pose = frame(name).compose(_origin(collision))
            g = geometry[0]
            colour = next((c for k, c in _HUMAN_COLOURS.items() if k in name), SHIRT)
            if g.tag == "sphere":
                r = float(g.get("radius", 0))
                size: tuple[float, ...] = (r,)
                reach = np.array([r, r, r])
            elif g.tag == "capsule":
                r, length = float(g.get("radius", 0)), float(g.get("length", 0))
                size = (r, length)
                axis = quaternion_to_matrix(pose.orientation)[:, 2]
                reach = np.abs(axis) * length / 2 + r
            elif g.tag == "box":
                size = tuple(float(v) for v in str(g.get("size")).split())
                reach = np.abs(quaternion_to_matrix(pose.orientation)) @ (np.array(size) / 2)
            else:
                continue
            parts.append(VisualPart(
                g.tag, size, tuple(pose.position.tolist()),  # type: ignore[arg-type]
                tuple(pose.orientation.tolist()), colour,  # type: ignore[arg-type]
                bottom=float(pose.position[2] - reach[2]),
                top=float(pose.position[2] + reach[2])))
    return tuple(parts)


def humanoid_parts(height: float = 1.7, *,
                   shirt: Sequence[float] | None = None) -> list[VisualPart]:
    """The humanoid standing on z = 0 with its feet, ``height`` metres tall, facing +x.

    Parameters
    ----------
    height:
        Metres from the soles to the top of the head (0.3 to 3).
    shirt:
        The colour (RGBA) of the chest and upper arms instead of :data:`SHIRT`.
    """
    if isinstance(height, bool) or not isinstance(height, (int, float)) \
            or not 0.3 <= height <= 3.0:
        raise InputError(f"must be a height in metres in [0.3, 3], got {height!r}",
                         field="height")
    unit = _humanoid_unit()
    if shirt is not None:
        colour = _rgba(shirt, "shirt")
        unit = tuple(replace(p, rgba=colour) if p.rgba == SHIRT else p for p in unit)
    low, high = min(p.bottom for p in unit), max(p.top for p in unit)
    s = height / (high - low)
    return [replace(p, size=tuple(v * s for v in p.size),
                    position=(p.position[0] * s, p.position[1] * s, (p.position[2] - low) * s),
                    bottom=(p.bottom - low) * s, top=(p.top - low) * s) for p in unit]


def _rgba(value: Sequence[float], field: str) -> tuple[float, float, float, float]:
    try:
        rgba = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        rgba = ()
    if len(rgba) != 4 or not all(0.0 <= v <= 1.0 for v in rgba):
        raise InputError(f"must be four numbers in [0, 1] (RGBA), got {value!r}", field=field)
    return rgba  # type: ignore[return-value]


# The Husky's visuals (husky.urdf): mesh, offset of its link from base_link, colour, yaw.
_HUSKY_CHASSIS_UP = 0.14493
_HUSKY_LENGTH = 0.99
_HUSKY_GREY = (0.25, 0.25, 0.27, 1.0)
_HUSKY_MESHES: tuple[tuple[str, tuple[float, float, float], tuple[float, ...], float], ...] = (
    ("base_link.stl", (0.0, 0.0, 0.0), (0.1, 0.1, 0.1, 1.0), 0.0),
    ("top_plate.stl", (0.0, 0.0, 0.0), (0.95, 0.75, 0.1, 1.0), 0.0),
    ("user_rail.stl", (0.272, 0.0, 0.245), _HUSKY_GREY, 0.0),
    ("bumper.stl", (0.48, 0.0, 0.091), _HUSKY_GREY, 0.0),
    ("bumper.stl", (-0.48, 0.0, 0.091), _HUSKY_GREY, math.pi),
    *(("wheel.stl", (sx * 0.256, sy * 0.2854, 0.03282), (0.15, 0.15, 0.15, 1.0), 0.0)
      for sx in (1, -1) for sy in (1, -1)),
)
_HUSKY_TOP = 0.225 + _HUSKY_CHASSIS_UP
"""The top plate's height above the ground, unscaled (m)."""


def husky_parts(length: float, *, ground: float = 0.0) -> list[VisualPart]:
    """The Husky base, ``length`` metres long (bumper to bumper), on z = ``ground``, facing +x.

    Its height is scaled with its length: the top plate is ``0.374 × length`` up.
    """
    if isinstance(length, bool) or not isinstance(length, (int, float)) \
            or not 0.05 <= length <= 5.0:
        raise InputError(f"must be a length in metres in [0.05, 5], got {length!r}",
                         field="length")
    s = float(length) / _HUSKY_LENGTH
    parts = []
    for name, (x, y, z), rgba, yaw in _HUSKY_MESHES:
        parts.append(VisualPart(
            "mesh", (), (x * s, y * s, ground + (z + _HUSKY_CHASSIS_UP) * s),
            tuple(yaw_quaternion(yaw).tolist()),
            rgba, file=_asset(f"husky/meshes/{name}"),  # type: ignore[arg-type]
            scale=(s, s, s), bottom=ground, top=ground + _HUSKY_TOP * s))
    return parts


def robot_parts(shape: Shape, radius: float, *, centre: float) -> list[VisualPart]:
    """A robot's look: the Husky under it, scaled to its footprint (``2 × radius`` long),
    and the parts of its SPEC ``shape`` that stand above the Husky's top plate (a torso, a
    body); a part that reaches down into the base shows only from the plate up, no wider
    than half the footprint (a column). ``centre`` is the height of the shape's origin above
    the ground; the parts are in the shape's frame."""
    base = husky_parts(2 * radius, ground=-centre)
    plate = base[0].top
    parts = list(base)
    pieces = shape.parts if isinstance(shape, Compound) else ((shape, Pose(np.zeros(3))),)
    top = max((local.position[2] + _half_height(s) for s, local in pieces), default=plate)
    for s, local in pieces:
        z0, z1 = local.position[2] - _half_height(s), local.position[2] + _half_height(s)
        x, y = float(local.position[0]), float(local.position[1])
        if z0 >= plate - 1e-9:
            parts.append(_primitive_part(s, local, (0.85, 0.86, 0.88, 1.0)))
        elif z1 > plate:
            r = min(_footprint(s), 0.5 * radius)
            h = z1 - plate
            parts.append(VisualPart("cylinder", (r, h), (x, y, plate + h / 2),
                                    rgba=(0.7, 0.72, 0.75, 1.0), bottom=plate, top=z1))
    if top <= plate + 1e-9:
        return parts
    head = 0.08 * radius / 0.3
    parts.append(VisualPart("box", (head, 2.4 * head, head),
                            (0.6 * radius, 0.0, top - head / 2 - 0.01),
                            rgba=(0.1, 0.1, 0.12, 1.0), bottom=top - head, top=top))
    return parts


def _half_height(s: Shape) -> float:
    if isinstance(s, Box):
        return float(s.size[2]) / 2
    if isinstance(s, Cylinder):
        return float(s.height) / 2
    if isinstance(s, Sphere):
        return float(s.radius)
    return 0.0


def _footprint(s: Shape) -> float:
    if isinstance(s, Box):
        return float(min(s.size[0], s.size[1])) / 2
    if isinstance(s, Cylinder):
        return float(s.radius)
    if isinstance(s, Sphere):
        return float(s.radius)
    return 0.0


def _primitive_part(s: Shape, local: Pose, rgba: Sequence[float]) -> VisualPart:
    pos = tuple(float(v) for v in local.position)
    orn = tuple(float(v) for v in local.orientation)
    h = _half_height(s)
    common: dict[str, Any] = {"position": pos, "orientation": orn, "rgba": tuple(rgba),
                              "bottom": pos[2] - h, "top": pos[2] + h}
    if isinstance(s, Box):
        return VisualPart("box", tuple(float(v) for v in s.size), **common)
    if isinstance(s, Cylinder):
        return VisualPart("cylinder", (float(s.radius), float(s.height)), **common)
    if isinstance(s, Sphere):
        return VisualPart("sphere", (float(s.radius),), **common)
    raise InputError(f"no visual for a {s.kind} part", field="shape")


def table_parts(shape: Shape) -> list[VisualPart]:
    """A table's look: ``table/table.obj`` (a unit cube), textured with ``table/table.png``,
    stretched over each box part (its top and legs), in the shape's frame.

    An :class:`~kb_expect.errors.InputError` if a part is not a box.
    """
    mesh, texture = _asset("table/table.obj"), _asset("table/table.png")
    pieces = shape.parts if isinstance(shape, Compound) else ((shape, Pose(np.zeros(3))),)
    parts = []
    for i, (s, local) in enumerate(pieces):
        if not isinstance(s, Box):
            raise InputError(f"a textured table is made of boxes; part {i} is a {s.kind}",
                             field="visuals")
        size = tuple(float(v) for v in s.size)
        parts.append(VisualPart(
            "mesh", size, tuple(float(v) for v in local.position),  # type: ignore[arg-type]
            tuple(float(v) for v in local.orientation),  # type: ignore[arg-type]
            file=mesh, scale=size, texture=texture,  # type: ignore[arg-type]
            bottom=float(local.position[2] - size[2] / 2),
            top=float(local.position[2] + size[2] / 2)))
    return parts


def visual_shape(pb: Any, client: int, parts: Sequence[VisualPart],
                 offset: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0)) -> int:
    """One visual shape of ``parts`` in a client, each part shifted by ``-offset`` (the
    body's centre of mass in its own frame, where Bullet puts the base frame)."""
    if not parts:
        raise InputError("must have at least one visual part", field="visual")
    kinds = {"box": pb.GEOM_BOX, "sphere": pb.GEOM_SPHERE, "cylinder": pb.GEOM_CYLINDER,
             "capsule": pb.GEOM_CAPSULE, "mesh": pb.GEOM_MESH}
    o = np.asarray(offset, float)
    for p in parts:
        if p.kind not in kinds:
            raise InputError(f"unknown visual kind {p.kind!r}; one of {sorted(kinds)}",
                             field="visual")
    return int(pb.createVisualShapeArray(
        shapeTypes=[kinds[p.kind] for p in parts],
        halfExtents=[[v / 2 for v in p.size] if p.kind == "box" else [0.0, 0.0, 0.0]
                     for p in parts],
        radii=[p.size[0] if p.kind in ("sphere", "cylinder", "capsule") else 0.0
               for p in parts],
        lengths=[p.size[1] if p.kind in ("cylinder", "capsule") else 0.0 for p in parts],
        fileNames=[p.file for p in parts],
        meshScales=[list(p.scale) for p in parts],
        rgbaColors=[list(p.rgba) for p in parts],
        visualFramePositions=[(np.asarray(p.position) - o).tolist() for p in parts],
        visualFrameOrientations=[list(p.orientation) for p in parts],
        physicsClientId=client))


def apply_textures(pb: Any, client: int, body: int, parts: Sequence[VisualPart],
                   textures: dict[str, int]) -> None:
    """Put each part's ``texture`` on the body built from ``parts`` (loading each image
    once per client: ``textures`` maps a file to its texture id)."""
    for i, p in enumerate(parts):
        if p.texture is None:
            continue
        if p.texture not in textures:
            textures[p.texture] = int(pb.loadTexture(p.texture, physicsClientId=client))
        pb.changeVisualShape(body, -1, shapeIndex=i, textureUniqueId=textures[p.texture],
                             rgbaColor=list(p.rgba), physicsClientId=client)
