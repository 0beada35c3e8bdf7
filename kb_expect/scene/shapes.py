"""Shapes of physical bodies (SPEC §2): box, cylinder, sphere, mesh, and parts.

A shape is plain, immutable data in the body's own frame, centred as SPEC §1 says (a box's
centre, a cylinder's centre with its axis along local z, a sphere's centre, a mesh's own
origin). :meth:`Shape.hull_points` gives points whose convex hull contains the shape; that
is enough for axis-aligned bounds and footprints. Mesh files are read through trimesh (the
``physics`` extra) and only from allowed folders.

Every number and file is checked here, where it enters, against the bounds of
:func:`kb_expect.base.limits.limits`: a finite number is not yet a plausible one, and a box
1e200 m wide or a mesh vertex at 1e300 m passes ``math.isfinite`` and then crashes FCL's
or Eigen's native code. So

- a box's sides, a cylinder's radius and height and a sphere's radius lie within
  [``size_min``, ``size_max``] metres, a mesh's ``scale`` within [``mesh_scale_min``,
  ``mesh_scale_max``];
- a mesh file has at most ``mesh_bytes`` bytes, ``mesh_vertices`` vertices and ``mesh_faces``
  triangles, counted from the raw bytes *before* trimesh parses them, and checked again
  exactly after;
- a mesh, once scaled, has finite vertices within ``coordinate`` of its origin, an extent of
  at most ``size_max`` and at least ``size_min``, faces that name existing vertices, and
  faces of some area (a mesh whose vertices all lie on one line is refused; a flat mesh, a
  sheet, is accepted);
- every problem with a mesh path (missing, a folder, too long, a NUL character, a symbolic
  link loop, permission denied) is one short :class:`~kb_expect.errors.InputError` naming
  the field.

>>> parse_shape({"box": {"size": [1e200, 1, 1]}}, "shape", base=None, allowed=())
Traceback (most recent call last):
...
kb_expect.errors.InputError: shape.box.size: 1e+200 is more than the limit of 1000 m \
(size_max; KB_EXPECT_LIMITS="size_max=..." changes it)
"""

from __future__ import annotations

import functools
import io
import math
import os
import re
import stat
import threading
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kb_expect.base.checks import check_number, over_limit
from kb_expect.base.extras import require
from kb_expect.base.files import check_path_text, os_problem, read_bytes, show_path
from kb_expect.base.limits import Limits, change_hint, limits
from kb_expect.errors import InputError
from kb_expect.scene.transforms import IDENTITY_QUATERNION, Array, Pose

__all__ = ["Shape", "Box", "Cylinder", "Sphere", "Mesh", "Compound", "parse_shape",
           "aabb", "volume_of", "local_com", "load_mesh", "mesh_counts", "MESH_SUFFIXES"]


class Shape:
    """Base of the shape types."""

    kind: str = "shape"

    def hull_points(self) -> Array:
        """Points (n×3, local frame) whose convex hull contains the shape."""
        raise NotImplementedError

    def to_dict(self) -> dict[str, object]:
        """SPEC §2 form."""
        raise NotImplementedError


def _beyond(bound: float, limit: str, unit: str = "", *, below: bool = False,
            form: str = "g") -> str:
    """The end of a message about a value beyond the bound named ``limit`` of
    :class:`~kb_expect.base.limits.Limits`: which bound, and how to change it (the wording of
    :func:`kb_expect.base.checks.over_limit`, for messages about a mesh's derived numbers).

    >>> _beyond(1000.0, "size_max", " m")
    'more than the limit of 1000 m (size_max; KB_EXPECT_LIMITS="size_max=..." changes it)'
    """
    word = "less" if below else "more"
    return f"{word} than the limit of {bound:{form}}{unit} {change_hint(limit)}"


def _in_range(value: object, field: str, low: float, high: float, names: tuple[str, str],
              unit: str = "") -> float:
    """``value`` as a finite float within [``low``, ``high``] (the bounds named ``names``),
    or InputError naming ``field``, the value and the bound it passes.

    >>> _in_range(0.5, "r", 1e-6, 1e3, ("size_min", "size_max"), " m")
    0.5
    >>> _in_range(1e-9, "r", 1e-6, 1e3, ("size_min", "size_max"), " m")
    Traceback (most recent call last):
    ...
    kb_expect.errors.InputError: r: 1e-09 is less than the limit of 1e-06 m (size_min; \
KB_EXPECT_LIMITS="size_min=..." changes it)
    """
    x = check_number(value, field, positive=True)
    if x > high:
        raise over_limit(x, field, names[1], high, unit=unit)
    if x < low:
        raise over_limit(x, field, names[0], low, unit=unit, below=True)
    return x


_SIZE = ("size_min", "size_max")


def _size(value: object, field: str, lim: Limits) -> float:
    """A shape's extent: a positive number of metres within [size_min, size_max]. (On the
    path of every event's ``add``: an ordinary size costs one test beyond the number's.)"""
    if (type(value) is float or type(value) is int) and lim.size_min <= value <= lim.size_max:
        return float(value)
    return _in_range(value, field, lim.size_min, lim.size_max, _SIZE, " m")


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


MESH_SUFFIXES = (".obj", ".stl")
"""The mesh file types kb-expect reads."""

_MESHES: OrderedDict[tuple[Any, ...], Mesh] = OrderedDict()
"""The meshes read last, by file identity (device, inode, size, modification time), scale
and limits: a world that names one file for many bodies, or events that add it again and
again, read and parse it once (a file of 400,000 faces takes 1.5 s each time)."""

_MESHES_KEPT = 16
_MESHES_LOCK = threading.Lock()


def load_mesh(path: Path, scale: float, field: str, *, lim: Limits | None = None) -> Mesh:
    """Read an OBJ or STL file through trimesh into a :class:`Mesh`, checked.

    The file's ``stat`` comes first (a pipe, which would block the open for ever, and a file
    over ``mesh_bytes`` are refused before it is opened); it is then read once, as bytes,
    through :func:`kb_expect.base.files.read_bytes`, so a missing file, a folder or a permission
    problem is one short InputError naming the field. Its vertices and triangles are then
    counted in the raw bytes (:func:`mesh_counts`) and a mesh over ``mesh_vertices`` or
    ``mesh_faces`` is refused before trimesh parses it. trimesh parses the bytes, not the
    path, so an OBJ's ``mtllib`` line cannot make it read another file. The result is
    checked by :func:`_check_geometry`. The last few meshes read are kept: the same file
    (unchanged since), scale and limits give the same :class:`Mesh` object again.

    Parameters
    ----------
    path:
        The mesh file (already resolved and checked to be inside the allowed folders).
    scale:
        The factor applied to every vertex coordinate.
    field:
        The field named in errors (``entities[1].shape.mesh.file``).
    lim:
        The bounds to check against; :func:`kb_expect.base.limits.limits` if not given.
    """
    trimesh = require("trimesh", "physics")
    lim = lim if lim is not None else limits()
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise InputError(f"mesh file {show_path(path)} must be .obj or .stl", field=field)
    where = f"mesh file {show_path(path)}"
    st = _check_file(path, lim, where, field)
    key = (path, st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, float(scale), lim)
    with _MESHES_LOCK:
        if key in _MESHES:
            _MESHES.move_to_end(key)
            return _MESHES[key]
    mesh = _read_mesh(trimesh, path, scale, field, lim, where)
    with _MESHES_LOCK:
        _MESHES[key] = mesh
        while len(_MESHES) > _MESHES_KEPT:
            _MESHES.popitem(last=False)
    return mesh


def _read_mesh(trimesh: Any, path: Path, scale: float, field: str, lim: Limits,
               where: str) -> Mesh:
    """The uncached part of :func:`load_mesh`: read, count, parse, check."""
    suffix = path.suffix.lower()
    data = read_bytes(path, limit=lim.mesh_bytes, field=field, what="mesh file",
                      limit_name="mesh_bytes")
    n_vertices, n_faces = mesh_counts(data, suffix, where, field, most_faces=lim.mesh_faces)
    _check_counts(n_vertices, n_faces, lim, where, field, "at least ")
    data = _as_utf8(data, suffix)
    try:
        loaded = trimesh.load(io.BytesIO(data), file_type=suffix[1:],  # type: ignore[attr-defined]
                              force="mesh", process=False)
    except Exception as exc:  # trimesh's parsers raise anything from IndexError to KeyError
        why = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise InputError(f"{where} cannot be read: {why}", field=field) from None
    vertices, faces = _check_geometry(loaded, scale, lim, where, field)
    return Mesh(path, scale, vertices, faces)


def _check_file(path: Path, lim: Limits, where: str, field: str) -> os.stat_result:
    """The ``stat`` of ``path``, refusing it unless it is a regular file of at most
    ``mesh_bytes`` bytes: opening a named pipe would wait for a writer for ever, and a file
    too large is refused before a byte of it is read. (:func:`read_bytes` checks the size
    again on the open file, in case it changed.)"""
    try:
        st = path.stat()
    except (OSError, ValueError, RuntimeError) as exc:
        raise InputError(f"{show_path(path)}: {os_problem(exc)}", field=field) from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"{show_path(path)}: is a folder, not a file", field=field)
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"{where} is not a regular file (a pipe, a socket or a device)",
                         field=field)
    if st.st_size > lim.mesh_bytes:
        raise InputError(f"{where} has {st.st_size:,} bytes, "
                         f"{_beyond(lim.mesh_bytes, 'mesh_bytes', form=',')}", field=field)
    return st


_OBJ_FACE = re.compile(rb"^f[ \t][^\n]*", re.MULTILINE)
"""An OBJ face line."""

_WORDS = bytes(32 if b in b" \t\r\n\v\f" else 120 for b in range(256))
"""A ``bytes.translate`` table: white space to a blank, anything else to ``x``; in the
result every word but the first starts at a ``" x"``."""


def mesh_counts(data: bytes, suffix: str, where: str = "mesh file",
                field: str = "mesh", *, most_faces: int | None = None) -> tuple[int, int]:
    r"""The number of vertices and triangles of the mesh file ``data``, counted without
    parsing it, in a few passes of C code over the bytes (0.1 s for an OBJ of 400,000
    faces, where trimesh's parse takes 1 s).

    - OBJ: vertices are the lines beginning with ``v`` and a blank; trimesh may give more,
      since it splits a vertex used with several texture coordinates, so :func:`load_mesh`
      checks the exact number again after parsing. Triangles: a face line of *k* corners
      becomes *k* − 2 triangles, so one line can hold millions; the corners are counted by
      joining the face lines and counting the starts of words (a line with fewer than 3
      corners makes this a slight under-count, again caught after parsing). With
      ``most_faces``, more face *lines* than that return at once, without the second pass.
    - binary STL: the triangle count of the header (bytes 80 to 84), which must agree with
      the file's length (84 + 50 bytes per triangle); 3 vertices per triangle, since STL
      shares none.
    - ASCII STL (begins with ``solid``, length not that of a binary STL): the ``facet``
      keywords that do not end one (``endfacet``); 3 vertices per triangle.

    >>> mesh_counts(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\n", ".obj")
    (4, 1)
    >>> mesh_counts(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 4 3\n", ".obj")  # a quad
    (4, 2)
    >>> mesh_counts(bytes(80) + (2).to_bytes(4, "little") + bytes(100), ".stl")
    (6, 2)
    """
    if suffix == ".obj":
        def lines(letter: bytes) -> int:
            return sum(data.count(b"\n" + letter + sep) + data.startswith(letter + sep)
                       for sep in (b" ", b"\t"))
        n_vertices, n_lines = lines(b"v"), lines(b"f")
        if n_lines == 0 or (most_faces is not None and n_lines > most_faces):
            return n_vertices, n_lines
        faces = _OBJ_FACE.findall(data)
        words = b" ".join(faces).translate(_WORDS).count(b" x") + 1
        return n_vertices, max(words - 3 * len(faces), n_lines)  # less 'f' and 2 a line
    if len(data) >= 84:
        n = int.from_bytes(data[80:84], "little")
        if len(data) == 84 + 50 * n:
            return 3 * n, n
    if data[:1024].lstrip()[:5].lower() != b"solid":
        size = int.from_bytes(data[80:84], "little") if len(data) >= 84 else None
        told = (f"its header counts {size:,} triangles, which take {84 + 50 * size:,} bytes"
                if size is not None else "it is shorter than an STL header")
        raise InputError(f"{where} is not an STL file: not ASCII (no 'solid' at the start) "
                         f"and not binary ({told}; the file has {len(data):,})", field=field)
    low = data.lower()
    n = low.count(b"facet") - low.count(b"endfacet")
    return 3 * n, n


def _as_utf8(data: bytes, suffix: str) -> bytes:
    r"""A text mesh (OBJ, ASCII STL) as UTF-8: trimesh guesses the encoding of any other text
    through a package kb-expect does not install, and fails. Its keywords and numbers are
    ASCII, so text that is not UTF-8 (a comment or a solid's name in Latin-1) is read as
    Latin-1, where every byte is a character.

    >>> _as_utf8(b"# caf\xe9\nv 0 0 0\n", ".obj")
    b'# caf\xc3\xa9\nv 0 0 0\n'
    """
    if suffix == ".stl" and len(data) >= 84 and \
            len(data) == 84 + 50 * int.from_bytes(data[80:84], "little"):
        return data  # binary STL
    try:
        data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1").encode("utf-8")
    return data


def _check_counts(n_vertices: int, n_faces: int, lim: Limits, where: str, field: str,
                  prefix: str = "") -> None:
    """Refuse a mesh over the vertex or face limit."""
    for n, most, what, name in ((n_vertices, lim.mesh_vertices, "vertices", "mesh_vertices"),
                                (n_faces, lim.mesh_faces, "faces", "mesh_faces")):
        if n > most:
            raise InputError(f"{where} has {prefix}{n:,} {what}, "
                             f"{_beyond(most, name, form=',')}", field=field)


def _check_geometry(loaded: Any, scale: float, lim: Limits, where: str,
                    field: str) -> tuple[Array, NDArray[np.int64]]:
    """The scaled, read-only vertices and faces of a parsed mesh, or InputError.

    Checked in order of cost, each before any work that could hang or crash on it:
    the exact counts, the array shapes, finite coordinates, coordinates within
    ``coordinate`` and an extent within ``size_max`` (FCL's and Eigen's fits of bounding
    boxes fail natively on coordinates near 1e300), an extent of at least ``size_min``
    (all vertices at one point), face indices naming existing vertices, and a surface of
    some area (all vertices on one line). A flat mesh is accepted: its extent along one
    axis is 0, which FCL and PyBullet handle as a sheet.
    """
    vertices = np.asarray(getattr(loaded, "vertices", ()), dtype=float)
    faces = np.asarray(getattr(loaded, "faces", ()))
    _check_counts(len(vertices), len(faces), lim, where, field)
    if len(faces) == 0:
        raise InputError(f"{where} has no faces", field=field)
    if vertices.ndim != 2 or vertices.shape[1:] != (3,) or len(vertices) < 4:
        raise InputError(f"{where} has no usable vertices (it needs at least 4, got "
                         f"{len(vertices)})", field=field)
    if faces.ndim != 2 or faces.shape[1:] != (3,) or faces.dtype.kind not in "iu":
        raise InputError(f"{where} has no usable faces (trimesh gave an array of shape "
                         f"{faces.shape})", field=field)
    scaled = f" once scaled by {scale:g}" if scale != 1.0 else ""
    with np.errstate(over="ignore", invalid="ignore"):
        vertices = vertices * scale
        if not np.isfinite(vertices).all():
            raise InputError(f"{where} has vertex coordinates that are not finite numbers"
                             f"{scaled}", field=field)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    reach = float(max(np.abs(lo).max(), np.abs(hi).max()))
    if reach > lim.coordinate:
        raise InputError(f"{where} has a vertex {reach:g} m from its origin{scaled}, "
                         f"{_beyond(lim.coordinate, 'coordinate', ' m')}", field=field)
    extent = float((hi - lo).max())
    if extent > lim.size_max:
        raise InputError(f"{where} is {extent:g} m across{scaled}, "
                         f"{_beyond(lim.size_max, 'size_max', ' m')}", field=field)
    if extent < lim.size_min:
        raise InputError(f"{where} has all its vertices at one point: {extent:g} m "
                         f"across{scaled}, {_beyond(lim.size_min, 'size_min', ' m', below=True)}",
                         field=field)
    faces = faces.astype(np.int64, copy=False)
    if faces.min() < 0 or faces.max() >= len(vertices):
        bad = int(faces.min()) if faces.min() < 0 else int(faces.max())
        raise InputError(f"{where} has a face naming vertex {bad}, but its vertices are "
                         f"0 to {len(vertices) - 1}", field=field)
    least = lim.size_min ** 2
    if not (_area(vertices, faces[:1024]) > least or _area(vertices, faces[1024:]) > least):
        raise InputError(f"{where} has faces of no area (its vertices lie on one line)",
                         field=field)
    vertices.flags.writeable = False
    faces.flags.writeable = False
    return vertices, faces


def _area(vertices: Array, faces: NDArray[np.int64]) -> float:
    """The summed area of the triangles ``faces`` (a few array passes; ``np.cross`` is
    slower). Callers try the first faces alone first: almost every mesh has area there."""
    if len(faces) == 0:
        return 0.0
    a = vertices[faces[:, 1]] - vertices[faces[:, 0]]
    b = vertices[faces[:, 2]] - vertices[faces[:, 0]]
    cx = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    cy = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    cz = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return float(np.sqrt(cx * cx + cy * cy + cz * cz).sum()) / 2.0


def _inside(path: Path, folders: Sequence[Path]) -> bool:
    return any(path.is_relative_to(f) for f in folders)


def _resolve(path: Path, field: str) -> Path:
    """``path`` made absolute with its symbolic links followed, or InputError (a symlink
    loop raises RuntimeError in Python 3.11 and OSError in 3.13)."""
    try:
        return path.resolve()
    except (OSError, RuntimeError, ValueError) as exc:
        raise InputError(f"{show_path(path)}: {os_problem(exc)}", field=field) from None


def _resolved_folders(allowed: Sequence[Path]) -> list[Path]:
    """The allowed folders, resolved; a folder that cannot be resolved holds nothing."""
    out = []
    for folder in allowed:
        try:
            out.append(Path(folder).resolve())
        except (OSError, RuntimeError, ValueError):
            continue
    return out


def parse_shape(value: object, field: str, *, base: Path | None,
                allowed: Sequence[Path]) -> Shape:
    """A SPEC §2 shape mapping (``{box: {size}}``, ...), checked against :func:`limits`.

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

    lim = limits()
    if kind == "box":
        only("size")
        size = spec["size"]
        if not isinstance(size, list) or len(size) != 3:
            raise InputError(f"must be 3 positive numbers, got {size!r}",
                             field=f"{field}.box.size")
        f = f"{field}.box.size"
        return Box((_size(size[0], f, lim), _size(size[1], f, lim), _size(size[2], f, lim)))
    if kind == "cylinder":
        only("radius", "height")
        return Cylinder(_size(spec["radius"], f"{field}.cylinder.radius", lim),
                        _size(spec["height"], f"{field}.cylinder.height", lim))
    if kind == "sphere":
        only("radius")
        return Sphere(_size(spec["radius"], f"{field}.sphere.radius", lim))
    if kind == "mesh":
        only("file", "scale")
        file, ff = spec["file"], f"{field}.mesh.file"
        if not isinstance(file, str) or not file:
            raise InputError(f"must be a file path, got {file!r}", field=ff)
        scale = _in_range(spec.get("scale", 1.0), f"{field}.mesh.scale",
                          lim.mesh_scale_min, lim.mesh_scale_max,
                          ("mesh_scale_min", "mesh_scale_max"))
        given = check_path_text(file, ff)
        path = _resolve(base / given if base is not None else given, ff)
        if not _inside(path, _resolved_folders(allowed)):
            raise InputError(f"mesh path {show_path(file)} leaves the allowed folders "
                             f"({', '.join(show_path(a) for a in allowed)})", field=ff)
        return load_mesh(path, scale, ff, lim=lim)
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
    # a closed but flat mesh (a sheet folded onto itself) has volume 0, and trimesh divides
    # by it while computing the centre of mass: that is a ``None`` here, not a warning
    with np.errstate(divide="ignore", invalid="ignore"):
        if not mesh.is_watertight or not mesh.volume > 0:
            return None
    return mesh
