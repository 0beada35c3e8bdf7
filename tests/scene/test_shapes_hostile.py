"""Hostile and careless shapes and mesh files (issue 12): no traceback, no native crash, no
hang.

Numbers that are finite but absurd (a box 1e200 m wide, a mesh scaled by 1e200, a vertex at
1e300 m) once crashed python-fcl or Eigen natively under ``kb-expect check``: those cases run
the real command in a subprocess and want exit status 2 and one ``error:`` line naming the
field. Everything else calls the loaders in-process on real files and checks the
:class:`InputError`'s field and message: ranges of every shape number, the mesh file's size
and counts (refused before trimesh parses), degenerate geometry, and every way a mesh path
can be wrong.
"""

from __future__ import annotations

import json
import os
import signal
import struct
import subprocess
import sys
import warnings
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import pytest

from kb_expect.base.limits import ENV_VAR, limits, use_limits
from kb_expect.errors import InputError
from kb_expect.io.world import load_world
from kb_expect.scene.shapes import Box, Cylinder, Mesh, Sphere, mesh_counts, parse_shape

pytest.importorskip("trimesh")
pytest.importorskip("fcl")

ROOT = Path(__file__).resolve().parents[2]

# -- helpers -------------------------------------------------------------------------------

CUBE_FACES: list[tuple[int, ...]] = [
    (1, 2, 3), (2, 4, 3), (5, 7, 6), (6, 7, 8), (1, 5, 2), (2, 5, 6), (3, 4, 7), (4, 8, 7),
    (1, 3, 5), (3, 7, 5), (2, 6, 4), (4, 6, 8)]
"""The 12 triangles of a closed cube over :func:`cube`'s vertices (OBJ, 1-based)."""


def cube(side: float = 0.1, at: float = 0.0) -> list[tuple[float, float, float]]:
    """The 8 corners of an axis-aligned cube of ``side`` with its lowest corner at
    (``at``, ``at``, ``at``)."""
    return [(at + x * side, at + y * side, at + z * side)
            for z in (0, 1) for y in (0, 1) for x in (0, 1)]


def obj_text(vertices: list[tuple[Any, Any, Any]],
             faces: list[tuple[int, ...]] = CUBE_FACES) -> str:
    return ("".join(f"v {a} {b} {c}\n" for a, b, c in vertices)
            + "".join("f " + " ".join(str(i) for i in f) + "\n" for f in faces))


def binary_stl(triangles: int, *, claimed: int | None = None) -> bytes:
    """A binary STL of ``triangles`` copies of one triangle whose header claims
    ``claimed`` triangles (``triangles`` if not given)."""
    tri = struct.pack("<12fH", 0, 0, 1, 0, 0, 0, 0.1, 0, 0, 0, 0.1, 0, 0)
    head = b"binary".ljust(80, b"\0") + struct.pack("<I", triangles if claimed is None
                                                    else claimed)
    return head + tri * triangles


TABLE = """\
  - id: table
    type: Table
    pose: {position: [1.0, 1.0, 0.5]}
    shape: {box: {size: [1.0, 1.0, 0.1]}}
    mass: 0
"""


def world(folder: Path, shape: str, files: Mapping[str, str | bytes] | None = None) -> Path:
    """A world file in ``folder``: a table and the entity ``x`` of ``shape`` (YAML flow
    text) resting on it; ``files`` are written beside it first."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, content in (files or {}).items():
        target = folder / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            target.write_bytes(content)
        else:
            target.write_text(content, encoding="utf-8")
    path = folder / "w.yaml"
    path.write_text("format: kb-expect/world@1\nentities:\n" + TABLE
                    + "  - id: x\n    type: Cup\n    pose: {position: [1.0, 1.0, 0.6]}\n"
                    f"    shape: {shape}\n    mass: 0.2\n", encoding="utf-8")
    return path


def refused(path: Path) -> InputError:
    """The InputError loading the world ``path`` gives (the test fails if it loads)."""
    with pytest.raises(InputError) as info:
        load_world(path)
    assert info.value.file == str(path)
    return info.value


def mesh_error(folder: Path, content: str | bytes, name: str = "m.obj",
               scale: float | None = None) -> InputError:
    """The InputError for a world whose entity ``x`` is the mesh file ``content``."""
    extra = f", scale: {scale!r}" if scale is not None else ""
    err = refused(world(folder, f'{{mesh: {{file: {name}{extra}}}}}', {name: content}))
    assert err.field == "entities[1].shape.mesh.file"
    return err


@pytest.fixture
def limits_from_env(monkeypatch: pytest.MonkeyPatch) -> Iterator[Any]:
    """``set(text)``: put ``KB_EXPECT_LIMITS=text`` in force, as a new process reading it
    would; the limits before are restored afterwards."""
    old = limits()

    def set_limits(text: str) -> None:
        monkeypatch.setenv(ENV_VAR, text)
        use_limits(None)

    yield set_limits
    use_limits(old)


@pytest.fixture
def small_limits(limits_from_env: Any) -> None:
    """Mesh limits of 20 vertices, 30 faces and 4 KiB, so files over them stay tiny."""
    limits_from_env("mesh_vertices=20,mesh_faces=30,mesh_bytes=4096")


# -- the native crashes, through the real command ------------------------------------------

CRASHES = {
    # python-fcl segfaulted on these (exit status 139) ...
    "box": ("{box: {size: [1.0e+200, 1, 1]}}", {}, "check",
            "entities[1].shape.box.size: 1e+200 is more than the limit of 1000 m (size_max"),
    "scale": ("{mesh: {file: m.obj, scale: 1.0e+200}}", {"m.obj": obj_text(cube())}, "check",
              "entities[1].shape.mesh.scale: 1e+200 is more than the limit of 1000 "
              "(mesh_scale_max"),
    # ... and Eigen printed "too many iterations in Jacobi transform" and died on this one
    "vertex": ("{mesh: {file: m.obj}}", {"m.obj": obj_text([(1e300, -3e299, 7e299)]
                                                           + cube()[1:])}, "check",
               "entities[1].shape.mesh.file: mesh file "),
    # PyBullet's kb-expect project gave a traceback (non-finite JSON) on the same mesh
    "vertex_project": ("{mesh: {file: m.obj}}", {"m.obj": obj_text([(1e300, -3e299, 7e299)]
                                                                   + cube()[1:])}, "project",
                       "entities[1].shape.mesh.file: mesh file "),
}


@pytest.fixture(scope="module")
def crash_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, Any]]:
    """Every case of CRASHES run at once as ``python -m kb_expect <command> WORLD`` (the
    runs are independent; together they take one start-up's time)."""
    env = {k: v for k, v in os.environ.items() if k != ENV_VAR}
    procs = {}
    for name, (shape, files, command, _) in CRASHES.items():
        path = world(tmp_path_factory.mktemp(name), shape, files)
        args = [sys.executable, "-m", "kb_expect", command, str(path), "--format", "json"]
        if command == "check":
            args += ["--source", "naive_physics"]
        procs[name] = path, subprocess.Popen(args, cwd=ROOT, env=env, text=True,
                                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    results = {}
    for name, (path, proc) in procs.items():
        try:
            out, err = proc.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
        results[name] = path, (proc.returncode, out, err)
    return results


@pytest.mark.parametrize("name", sorted(CRASHES))
def test_native_crash_cases_exit_2_with_one_line(crash_runs: dict[str, Any], name: str) -> None:
    path, (code, out, err) = crash_runs[name]
    assert code == 2, (code, err[-2000:])
    lines = err.splitlines()
    assert len(lines) == 1, err[-2000:]  # no warnings, no traceback, no Eigen chatter
    assert lines[0].startswith(f"error: {path}:"), lines[0]
    assert CRASHES[name][3] in lines[0], lines[0]
    if name.startswith("vertex"):
        assert "has a vertex 1e+300 m from its origin, more than the limit of 10000 m " \
               "(coordinate;" in lines[0]
    if CRASHES[name][2] == "project":  # project also reports each world on stdout
        assert json.loads(out) == {"world": str(path), "error": lines[0][len("error: "):]}
    else:
        assert out == ""


# -- ranges of shape numbers ---------------------------------------------------------------


@pytest.mark.parametrize(("shape", "field", "text"), [
    ({"box": {"size": [1.0, 1e200, 1.0]}}, "s.box.size",
     "1e+200 is more than the limit of 1000 m (size_max; KB_EXPECT_LIMITS=\"size_max=...\""),
    ({"box": {"size": [1.0, 1.0, 1e-9]}}, "s.box.size",
     "1e-09 is less than the limit of 1e-06 m (size_min;"),
    ({"cylinder": {"radius": 2000, "height": 0.1}}, "s.cylinder.radius",
     "2000 is more than the limit of 1000 m (size_max;"),
    ({"cylinder": {"radius": 0.1, "height": 1e-7}}, "s.cylinder.height",
     "1e-07 is less than the limit of 1e-06 m (size_min;"),
    ({"sphere": {"radius": 1e308}}, "s.sphere.radius", "1e+308 is more than the limit"),
    ({"sphere": {"radius": 5e-324}}, "s.sphere.radius", "4.94066e-324 is less than the limit"),
    ({"mesh": {"file": "m.obj", "scale": 1e200}}, "s.mesh.scale",
     "1e+200 is more than the limit of 1000 (mesh_scale_max;"),
    ({"mesh": {"file": "m.obj", "scale": 1e-7}}, "s.mesh.scale",
     "1e-07 is less than the limit of 1e-06 (mesh_scale_min;"),
    # what was refused before still is, with the same words
    ({"box": {"size": [1.0, -1.0, 1.0]}}, "s.box.size", "must be a positive number"),
    ({"sphere": {"radius": float("inf")}}, "s.sphere.radius", "must be a finite number"),
    ({"cylinder": {"radius": True, "height": 1}}, "s.cylinder.radius", "must be a finite"),
])
def test_shape_numbers_out_of_range(tmp_path: Path, shape: dict[str, Any], field: str,
                                    text: str) -> None:
    (tmp_path / "m.obj").write_text(obj_text(cube()), encoding="utf-8")
    with pytest.raises(InputError) as info:
        parse_shape(shape, "s", base=tmp_path, allowed=[tmp_path])
    assert info.value.field == field
    assert text in info.value.message, info.value.message


def test_the_bounds_themselves_are_accepted(tmp_path: Path) -> None:
    lim = limits()
    box = parse_shape({"box": {"size": [lim.size_max, lim.size_min, 1]}}, "s", base=None,
                      allowed=())
    assert box == Box((lim.size_max, lim.size_min, 1.0))
    assert isinstance(box, Box) and [type(v) for v in box.size] == [float] * 3  # 1 -> 1.0
    assert parse_shape({"cylinder": {"radius": lim.size_min, "height": lim.size_max}}, "s",
                       base=None, allowed=()) == Cylinder(lim.size_min, lim.size_max)
    assert parse_shape({"sphere": {"radius": 1}}, "s", base=None, allowed=()) == Sphere(1.0)
    (tmp_path / "m.obj").write_text(obj_text(cube(1.0)), encoding="utf-8")
    mesh = parse_shape({"mesh": {"file": "m.obj", "scale": lim.mesh_scale_max}}, "s",
                       base=tmp_path, allowed=[tmp_path])
    assert isinstance(mesh, Mesh) and float(mesh.vertices.max()) == lim.mesh_scale_max


def test_kb_expect_limits_raises_the_bounds(limits_from_env: Any) -> None:
    shape = {"box": {"size": [5000.0, 1.0, 1.0]}}
    with pytest.raises(InputError, match="size_max"):
        parse_shape(shape, "s", base=None, allowed=())
    limits_from_env("size_max=1e4")
    assert parse_shape(shape, "s", base=None, allowed=()) == Box((5000.0, 1.0, 1.0))


# -- the geometry of a mesh ----------------------------------------------------------------


@pytest.mark.parametrize(("vertices", "faces", "scale", "text"), [
    # a vertex far from the mesh's origin (the cube itself is small)
    (cube(0.1, at=2e4), CUBE_FACES, None,
     "has a vertex 20000.1 m from its origin, more than the limit of 10000 m (coordinate;"),
    (cube(0.1, at=1e150), CUBE_FACES, None, "has a vertex 1e+150 m from its origin"),
    # within the coordinate bound, but wider than any shape may be
    (cube(2000.0, at=-1000), CUBE_FACES, None,
     "is 2000 m across, more than the limit of 1000 m (size_max;"),
    # ... or made so by its scale
    (cube(2.0), CUBE_FACES, 1000.0,
     "is 2000 m across once scaled by 1000, more than the limit of 1000 m (size_max;"),
    (cube(1e306), CUBE_FACES, 1000.0, "vertex coordinates that are not finite numbers "
                                      "once scaled by 1000"),
    # NaN and infinity as OBJ text
    (cube()[:7] + [("nan", 0, 0)], CUBE_FACES, None, "are not finite numbers"),
    (cube()[:7] + [(0, "-inf", 0)], CUBE_FACES, None, "are not finite numbers"),
    # degenerate: a point, a line
    ([(0.1, 0.2, 0.3)] * 8, CUBE_FACES, None,
     "has all its vertices at one point: 0 m across, less than the limit of 1e-06 m "
     "(size_min;"),
    ([(0.01 * i, 0.02 * i, 0.0) for i in range(8)], CUBE_FACES, None,
     "has faces of no area (its vertices lie on one line)"),
    # faces naming vertices that do not exist (trimesh itself stumbles on them)
    (cube(), CUBE_FACES + [(1, 2, 99)], None, "cannot be read: index 98 is out of bounds"),
    (cube(), CUBE_FACES + [(1, 2, -99)], None, "cannot be read: index -99 is out of bounds"),
    # too little
    (cube(), [], None, "has no faces"),
    (cube()[:3], [(1, 2, 3)], None, "has no usable vertices (it needs at least 4, got 3)"),
])
def test_bad_mesh_geometry(tmp_path: Path, vertices: list[tuple[Any, Any, Any]],
                           faces: list[tuple[int, ...]], scale: float | None,
                           text: str) -> None:
    err = mesh_error(tmp_path, obj_text(vertices, faces), scale=scale)
    assert text in err.message, err.message
    assert str(tmp_path / "m.obj") in err.message


def test_a_flat_mesh_is_accepted_and_checked_quietly(tmp_path: Path) -> None:
    """A mesh flat along one axis (a sheet, folded onto itself) loads, and FCL's checks on
    it neither crash nor warn (trimesh's centre of mass divides by its volume of 0)."""
    flat = [(x, y, 0.0) for x, y, _ in cube()]
    path = world(tmp_path, "{mesh: {file: m.obj}}", {"m.obj": obj_text(flat)})
    from kb_expect.sources.naive_physics import NaivePhysicsSource
    from kb_expect.testing import leaf, start
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene, _, snap = start(path, NaivePhysicsSource())
    shape = scene.entity("x").shape
    assert isinstance(shape, Mesh) and float(shape.vertices[:, 2].max()) == 0.0
    assert leaf(snap, "naive_physics:no_interpenetration(x)").normality is not None
    assert [str(w.message) for w in caught] == []


# -- counts and sizes, refused before trimesh parses -----------------------------------------


def test_obj_counts_are_read_from_the_bytes() -> None:
    text = obj_text(cube(), CUBE_FACES + [(1, 2, 4, 3), (1, 2, 3, 4, 5, 6)])
    assert mesh_counts(text.encode(), ".obj") == (8, 12 + 2 + 4)
    # tabs, CRLF line ends and texture/normal indices are words like any other
    crlf = "v 0 0 0\r\nv\t1 0 0\r\nv 0 1 0\r\nv 0 0 1\r\nf 1/1/1 2/2/2 3//3 4\r\nvn 0 0 1\r\n"
    assert mesh_counts(crlf.encode(), ".obj") == (4, 2)
    assert mesh_counts(binary_stl(7), ".stl") == (21, 7)
    ascii_stl = b"solid s\n" + b"FACET normal 0 0 1\n outer loop\n  vertex 0 0 0\n  vertex " \
        b"1 0 0\n  vertex 0 1 0\n endloop\nENDFACET\n" * 5 + b"endsolid s\n"
    assert mesh_counts(ascii_stl, ".stl") == (15, 5)


@pytest.mark.usefixtures("small_limits")
@pytest.mark.parametrize(("name", "content", "text"), [
    # face indices that name nothing: parsed, they would give trimesh's IndexError, so
    # the refusal for the count came before the parse
    ("m.obj", obj_text(cube(), [(1, 2, 99)] * 31), "has at least 31 faces, more than the "
     "limit of 30 (mesh_faces; KB_EXPECT_LIMITS=\"mesh_faces=...\" changes it)"),
    # one face line of 40 corners is 38 triangles
    ("m.obj", obj_text(cube(), [tuple([1, 2, 3] * 13 + [99])]), "has at least 38 faces"),
    ("m.obj", obj_text(cube() * 3, [(1, 2, 99)]), "has at least 24 vertices, more than the "
     "limit of 20 (mesh_vertices;"),
    ("m.stl", binary_stl(31), "has at least 93 vertices, more than the limit of 20"),
    ("m.stl", binary_stl(1, claimed=5_000_000), "is not an STL file: not ASCII (no 'solid' "
     "at the start) and not binary (its header counts 5,000,000 triangles, which take "
     "250,000,084 bytes; the file has 134)"),
    ("m.stl", b"short", "is not an STL file: not ASCII (no 'solid' at the start) and not "
     "binary (it is shorter than an STL header; the file has 5)"),
    ("m.obj", "#" * 5000 + "\n", "has 5,001 bytes, more than the limit of 4,096 "
     "(mesh_bytes; KB_EXPECT_LIMITS=\"mesh_bytes=...\" changes it)"),
])
def test_mesh_over_its_limits_is_refused_before_parsing(tmp_path: Path, name: str,
                                                        content: str | bytes,
                                                        text: str) -> None:
    err = mesh_error(tmp_path, content, name=name)
    assert text in err.message, err.message


@pytest.mark.usefixtures("small_limits")
def test_mesh_at_its_limits_loads(tmp_path: Path) -> None:
    (tmp_path / "m.stl").write_bytes(binary_stl(6))
    stl = parse_shape({"mesh": {"file": "m.stl"}}, "s", base=tmp_path, allowed=[tmp_path])
    assert isinstance(stl, Mesh) and stl.vertices.shape == (18, 3)
    # 16 vertices: two cubes; 24 triangles: theirs; 30 with a split quad and a pentagon
    two = cube() + cube(0.1, at=0.5)
    faces = CUBE_FACES + [tuple(i + 8 for i in f) for f in CUBE_FACES] + \
        [(1, 2, 4, 3), (5, 6, 8, 7, 1)]
    (tmp_path / "m.obj").write_text(obj_text(two, faces), encoding="utf-8")
    mesh = parse_shape({"mesh": {"file": "m.obj"}}, "s", base=tmp_path, allowed=[tmp_path])
    assert isinstance(mesh, Mesh) and mesh.vertices.shape == (16, 3)
    assert mesh.faces.shape == (24 + 2 + 3, 3)


@pytest.mark.parametrize(("name", "content"), [
    ("m.obj", b"# caf\xe9 au lait\n" + obj_text(cube()).encode()),
    ("m.stl", b"solid caf\xe9\n" + b"".join(
        b"facet normal 0 0 1\n outer loop\n" + b"".join(
            b"  vertex %g %g %g\n" % v for v in tri) + b" endloop\nendfacet\n"
        for tri in [((0, 0, 0), (0.1, 0, 0), (0, 0.1, 0)), ((0, 0, 0), (0.1, 0, 0), (0, 0, 0.1))])
     + b"endsolid\n"),
])
def test_text_meshes_in_latin_1_load(tmp_path: Path, name: str, content: bytes) -> None:
    """trimesh guesses the encoding of text that is not UTF-8 through a package that is not
    installed ("cannot be read: No module named 'charset_normalizer'"); a comment or a
    solid's name in Latin-1 must not refuse a good mesh."""
    (tmp_path / name).write_bytes(content)
    with pytest.raises(UnicodeDecodeError):
        content.decode("utf-8")
    shape = parse_shape({"mesh": {"file": name}}, "s", base=tmp_path, allowed=[tmp_path])
    assert isinstance(shape, Mesh) and len(shape.faces) == (12 if name == "m.obj" else 2)


def test_a_mesh_file_is_read_once_while_it_is_unchanged(tmp_path: Path,
                                                        limits_from_env: Any) -> None:
    """A world may name one big file for thousands of bodies (20 bodies of a 400,000-face
    mesh took 22 s to load); the mesh is read once and shared, as long as the file, the
    scale and the limits stay the same."""
    path = tmp_path / "m.obj"
    path.write_text(obj_text(cube(0.1)), encoding="utf-8")

    def load(scale: float = 1.0) -> Mesh:
        shape = parse_shape({"mesh": {"file": "m.obj", "scale": scale}}, "s", base=tmp_path,
                            allowed=[tmp_path])
        assert isinstance(shape, Mesh)
        return shape

    first = load()
    assert load() is first
    doubled = load(2.0)
    assert doubled is not first and float(doubled.vertices.max()) == 0.2
    path.write_text(obj_text(cube(0.25)), encoding="utf-8")  # a changed file is read again
    changed = load()
    assert changed is not first and float(changed.vertices.max()) == 0.25
    limits_from_env("mesh_faces=5")  # and checked against the limits in force
    with pytest.raises(InputError, match="has at least 12 faces, more than the limit of 5"):
        load()


# -- mesh paths ----------------------------------------------------------------------------

FIELD = "s.mesh.file"


def path_error(folder: Path, file: str) -> InputError:
    with pytest.raises(InputError) as info:
        parse_shape({"mesh": {"file": file}}, "s", base=folder, allowed=[folder])
    assert info.value.field == FIELD
    assert len(info.value.message) < 400, info.value.message  # one short line
    assert "\n" not in info.value.message
    return info.value


def test_missing_mesh(tmp_path: Path) -> None:
    assert path_error(tmp_path, "nosuch.obj").message == \
        f"{str(tmp_path / 'nosuch.obj')!r}: no such file"


def test_mesh_that_is_a_folder(tmp_path: Path) -> None:
    (tmp_path / "dir.obj").mkdir()
    assert path_error(tmp_path, "dir.obj").message.endswith(": is a folder, not a file")


def test_mesh_under_a_file(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    assert path_error(tmp_path, "file/m.obj").message.endswith(
        ": a part of the path is not a folder")


@pytest.mark.parametrize("file", ["x" * 5000 + ".obj",
                                  "/".join(["d" * 200] * 30) + "/m.obj"])
def test_mesh_path_too_long(tmp_path: Path, file: str) -> None:
    message = path_error(tmp_path, file).message
    assert message.endswith(": the path is too long")
    assert "characters)" in message  # the path is shortened in the middle


def test_mesh_path_with_a_nul(tmp_path: Path) -> None:
    assert path_error(tmp_path, "a\0b.obj").message == \
        "'a\\x00b.obj': the path contains a NUL character"


def test_mesh_path_in_a_symlink_loop(tmp_path: Path) -> None:
    (tmp_path / "a.obj").symlink_to("b.obj")
    (tmp_path / "b.obj").symlink_to("a.obj")
    for file in ("a.obj", "a.obj/m.obj"):
        assert path_error(tmp_path, file).message.endswith(
            ": the path loops through symbolic links")


def test_mesh_that_is_a_named_pipe(tmp_path: Path) -> None:
    """Opening a pipe waits for a writer for ever: it must be refused from its stat."""
    os.mkfifo(tmp_path / "m.obj")

    def hung(signum: int, frame: object) -> None:
        raise AssertionError("loading a named pipe as a mesh hangs")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(10)
    try:
        message = path_error(tmp_path, "m.obj").message
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    assert message.endswith("is not a regular file (a pipe, a socket or a device)")


def test_mesh_without_permission(tmp_path: Path) -> None:
    """Read as a user who may not read the file. root may read anything, so as root the
    load runs in a forked child that has become ``nobody`` first."""
    target = tmp_path / "m.obj"
    target.write_text(obj_text(cube()), encoding="utf-8")
    target.chmod(0)
    if os.geteuid() != 0:
        assert path_error(tmp_path, "m.obj").message.endswith(": permission denied")
        return
    import trimesh  # noqa: F401  (imported before the child can no longer read the venv)
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: become nobody, load, report, leave without pytest's cleanup
        os.close(read)
        answer = "loaded"
        try:
            os.setgid(65534)
            os.setuid(65534)
            parse_shape({"mesh": {"file": "m.obj"}}, "s", base=tmp_path, allowed=[tmp_path])
        except InputError as exc:
            answer = f"{exc.field}|{exc.message}"
        except BaseException as exc:  # anything else is the failure the test looks for
            answer = f"{type(exc).__name__}|{exc}"
        os.write(write, answer.encode())
        os._exit(0)
    os.close(write)
    os.waitpid(pid, 0)
    with os.fdopen(read, "rb") as f:
        field, _, message = f.read().decode().partition("|")
    assert field == FIELD, message
    assert message.endswith(": permission denied"), message


def test_mesh_suffix_and_folders_still_checked(tmp_path: Path) -> None:
    (tmp_path / "m.ply").write_text(obj_text(cube()))
    assert path_error(tmp_path, "m.ply").message.endswith("must be .obj or .stl")
    inner = tmp_path / "inner"
    inner.mkdir()
    (tmp_path / "m.obj").write_text(obj_text(cube()))
    assert "leaves the allowed folders" in path_error(inner, "../m.obj").message
    # a symbolic link inside the tree to a file inside the tree is fine
    (inner / "link.obj").symlink_to(tmp_path / "m.obj")
    shape = parse_shape({"mesh": {"file": "link.obj"}}, "s", base=inner, allowed=[tmp_path])
    assert isinstance(shape, Mesh) and shape.file == tmp_path / "m.obj"


def test_path_errors_reach_the_world_loader_with_file_and_line(tmp_path: Path) -> None:
    err = refused(world(tmp_path, '{mesh: {file: "a\\0b.obj"}}'))
    assert err.field == "entities[1].shape.mesh.file" and err.line == 8
    assert err.render() == (f"{tmp_path / 'w.yaml'}:8: entities[1].shape.mesh.file: "
                            "'a\\x00b.obj': the path contains a NUL character")
