"""The regression corpus of issue 12 ("hostile and careless input: no traceback, no native
crash, no hang"): every input the issue lists, generated here (no stored files), run
through the real command line, each with the answer it must get.

The answer, unless a case says otherwise: exit status 2 and exactly one stderr line
``error: <file>[:<line>]: <field>: <what>`` (for a file), or ``error: ...`` naming the
option (for a command-line option), in bounded time. Never a traceback (status 1), never a
signal (a native crash), never a hang: each process has a timeout, after which its whole
process group is killed.

All the processes start together, a few at a time, from one module fixture (the slowest
first), so the corpus costs about as long as its slowest case; each case is still its own
test. The seconds each case took are in its failure message and in the printed summary
(``pytest -s``).
"""

from __future__ import annotations

import json
import os
import re
import signal
import stat
import subprocess
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

REQUIRED = "required"
OPTIONAL = "optional"
NONE = "none"

# A small good world. Its line numbers matter to the cases below:
#   entity table_1 spans lines 8-12, entity cup_1 lines 13-17, line 18 is the first free one.
BASE = """\
format: kb-expect/world@1
name: corpus
regions:
  - id: kitchen
    type: Kitchen
    box: {center: [2.0, 1.5, 1.25], size: [4.0, 3.0, 2.5]}
entities:
  - id: table_1
    type: Table
    pose: {position: [1.0, 1.0, 0.725]}
    shape: {box: {size: [1.2, 0.8, 0.05]}}
    mass: 0
  - id: cup_1
    type: Cup
    pose: {position: [1.0, 1.0, 0.80]}
    shape: {cylinder: {radius: 0.04, height: 0.10}}
    mass: 0.2
"""
CUP_LINES = (13, 17)
FREE_LINE = 18
assert BASE.splitlines()[CUP_LINES[0] - 1].strip() == "- id: cup_1"
assert len(BASE.splitlines()) == FREE_LINE - 1

GOOD_EVENTS = '{"t": 0.0, "seen": ["cup_1", "table_1"]}\n'
CUBE_OBJ = ("v -0.05 -0.05 -0.05\nv -0.05 -0.05 0.05\nv -0.05 0.05 -0.05\nv -0.05 0.05 0.05\n"
            "v 0.05 -0.05 -0.05\nv 0.05 -0.05 0.05\nv 0.05 0.05 -0.05\nv 0.05 0.05 0.05\n"
            "f 1 2 4\nf 1 4 3\nf 5 7 8\nf 5 8 6\nf 1 5 6\nf 1 6 2\n"
            "f 3 4 8\nf 3 8 7\nf 1 3 7\nf 1 7 5\nf 2 6 8\nf 2 8 4\n")


def base_with(old: str, new: str) -> str:
    assert BASE.count(old) == 1, old
    return BASE.replace(old, new)


def cup_shape(shape: str) -> str:
    """BASE with the cup's shape replaced (the cup's lines stay 13-17)."""
    return base_with("{cylinder: {radius: 0.04, height: 0.10}}", shape)


def cup_position(position: str) -> str:
    return base_with("[1.0, 1.0, 0.80]", position)


def appended(text: str) -> str:
    """BASE with ``text`` from line 18 on."""
    return BASE + text + ("" if text.endswith("\n") else "\n")


Build = Callable[[Path], None]


@dataclass
class Case:
    """One command line and the answer it must get.

    ``files`` maps a name to its text (or bytes); ``build`` may make more (a symlink, a
    read-only folder). ``blame`` is the file the error line must name (``None``: an option
    error, which must name ``mentions`` instead). ``line`` is ``REQUIRED``, ``OPTIONAL``,
    ``NONE``, a number, a set of numbers or an inclusive range. ``mentions`` are regular
    expressions the message must contain (case-insensitive).
    """

    name: str
    args: list[str]
    files: dict[str, str | bytes]
    blame: str | None
    line: object = OPTIONAL
    mentions: tuple[str, ...] = ()
    build: Build | None = None
    accept_success: bool = False    # status 0 is a right answer too
    root_may_succeed: bool = False  # status 0 is right when run as root (permissions)
    timeout: float = 60.0
    max_seconds: float | None = None  # must answer within this many seconds
    note: str = ""


def world_case(name: str, text: str | bytes, *, line: object = OPTIONAL,
               mentions: tuple[str, ...] = (), command: str = "check",
               extra_files: dict[str, str | bytes] | None = None,
               suffix: str = ".yaml", **kw: object) -> Case:
    fname = f"{name}{suffix}"
    files: dict[str, str | bytes] = {fname: text, **(extra_files or {})}
    if command == "replay":
        files["events.jsonl"] = GOOD_EVENTS
        args = ["replay", fname, "events.jsonl", "--format", "json"]
    elif command == "project":
        args = ["project", fname, "--format", "json"]
    else:
        args = [command, fname, "--format", "json"]
    return Case(name, args, files, fname, line, mentions, **kw)  # type: ignore[arg-type]


def events_case(name: str, second_line: str | bytes, *, line: object = 2,
                mentions: tuple[str, ...] = (), **kw: object) -> Case:
    """A replay of BASE whose events file has a good line 1, then ``second_line``, then
    another good line."""
    if isinstance(second_line, bytes):
        events: str | bytes = GOOD_EVENTS.encode() + second_line + b'\n{"t": 3.0}\n'
    else:
        events = GOOD_EVENTS + second_line + '\n{"t": 3.0}\n'
    return Case(name, ["replay", "world.yaml", "events.jsonl", "--format", "json"],
                {"world.yaml": BASE, "events.jsonl": events}, "events.jsonl", line, mentions,
                **kw)  # type: ignore[arg-type]


def option_case(name: str, args: list[str], mentions: tuple[str, ...], **kw: object) -> Case:
    files: dict[str, str | bytes] = {"world.yaml": BASE, "events.jsonl": GOOD_EVENTS}
    return Case(name, args, files, None, NONE, mentions, **kw)  # type: ignore[arg-type]


# -- the inputs that need more than text ------------------------------------------------------

def billion_laughs() -> str:
    lines = ["format: kb-expect/world@1", "name: lol", "context:",
             "  a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    for i in range(1, 10):
        lines.append(f"  a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]")
    return "\n".join(lines) + "\n"   # 10**10 leaves once expanded


def many_faces_obj(faces: int) -> bytes:
    return b"v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\n" + \
        b"f 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n" * (faces // 4)


def pile_of_boxes(n: int) -> str:
    lines = ["format: kb-expect/world@1", "name: pile", "entities:"]
    for i in range(n):
        lines += [f"  - id: box_{i}", "    type: Cup", "    pose: {position: [0.0, 0.0, 0.5]}",
                  "    shape: {box: {size: [1.0, 1.0, 1.0]}}", "    mass: 1.0"]
    return "\n".join(lines) + "\n"


def nested_yaml_world(depth: int) -> str:
    return ("format: kb-expect/world@1\nname: deep\ncontext:\n  deep: "
            + "[" * depth + "0" + "]" * depth + "\n")


def nested_json_world(depth: int) -> str:
    return ('{"format": "kb-expect/world@1", "name": "deep", "context": {"deep": '
            + "[" * depth + "0" + "]" * depth + "}}\n")


def symlink_loop(folder: Path) -> None:
    os.symlink("loop.obj", folder / "loop.obj")


def read_only_folder(folder: Path) -> None:
    (folder / "ro").mkdir()
    (folder / "ro").chmod(stat.S_IRUSR | stat.S_IXUSR | stat.S_IRGRP | stat.S_IXGRP)


def read_only_db(folder: Path) -> None:
    db = folder / "history.sqlite"
    db.write_bytes(b"")
    db.chmod(stat.S_IRUSR | stat.S_IRGRP | stat.S_IROTH)


HUGE_MESH = "".join(f"v {x} {y} {z}\n" for x in (-1e150, 1e150) for y in (-1e150, 1e150)
                    for z in (-1e150, 1e150)) + CUBE_OBJ[CUBE_OBJ.index("f "):]

CASES: list[Case] = [
    # -- slow ones first: they overlap with the rest ---------------------------------------
    world_case("project_500_boxes_in_one_spot", pile_of_boxes(500), command="project",
               accept_success=True, timeout=120.0,
               note="must finish (status 0, or 2 with one error line) in bounded time"),
    world_case("mesh_of_3_million_faces", cup_shape("{mesh: {file: big.obj}}"),
               line=CUP_LINES, mentions=("mesh",),
               extra_files={"big.obj": many_faces_obj(3_000_000)}, timeout=90.0,
               max_seconds=30.0, note="refused before parsing takes long"),
    world_case("yaml_billion_laughs", billion_laughs(), timeout=60.0, max_seconds=20.0,
               note="refused quickly"),
    # -- numbers out of all proportion ------------------------------------------------------
    world_case("box_size_1e200", cup_shape("{box: {size: [1.0e+200, 0.1, 0.1]}}"),
               line=CUP_LINES, mentions=("size",)),
    world_case("position_1e308_check", cup_position("[1.0e+308, 1.0, 0.8]"), line=CUP_LINES,
               mentions=("position",)),
    world_case("position_1e308_replay", cup_position("[1.0e+308, 1.0, 0.8]"),
               command="replay", line=CUP_LINES, mentions=("position",)),
    world_case("mesh_scale_1e200", cup_shape("{mesh: {file: cube.obj, scale: 1.0e+200}}"),
               line=CUP_LINES, mentions=("scale",), extra_files={"cube.obj": CUBE_OBJ}),
    world_case("mesh_vertices_1e150_check", cup_shape("{mesh: {file: huge.obj}}"),
               line=CUP_LINES, mentions=("mesh",), extra_files={"huge.obj": HUGE_MESH}),
    world_case("mesh_vertices_1e150_project", cup_shape("{mesh: {file: huge.obj}}"),
               command="project", mentions=("mesh",), extra_files={"huge.obj": HUGE_MESH}),
    # -- deep, long and odd -----------------------------------------------------------------
    world_case("yaml_nested_5000_levels", nested_yaml_world(5_000)),
    world_case("json_nested_100000_levels", nested_json_world(100_000), suffix=".json"),
    events_case("events_invalid_utf8", b'{"t": 1.0, "context": {"x": "\xff\xfe\xc3"}}',
                line=2),
    events_case("event_context_nested_5000_levels",
                '{"t": 1.0, "context": {"x": ' + "[" * 5000 + "0" + "]" * 5000 + "}}", line=2),
    world_case("mesh_file_name_5000_characters",
               cup_shape("{mesh: {file: " + "m" * 4996 + ".obj}}"), line=CUP_LINES,
               mentions=("mesh",)),
    world_case("mesh_file_name_with_nul", cup_shape('{mesh: {file: "cup\\0.obj"}}'),
               line=CUP_LINES, mentions=("mesh",)),
    world_case("mesh_symlink_loop", cup_shape("{mesh: {file: loop.obj}}"), line=CUP_LINES,
               mentions=("mesh",), build=symlink_loop),
    # -- output and database paths ---------------------------------------------------------
    option_case("replay_out_is_a_file",
                ["replay", "world.yaml", "events.jsonl", "--out", "taken.txt"], ("--out",),
                build=lambda d: (d / "taken.txt").write_text("not a folder\n")),
    option_case("replay_out_under_read_only_folder",
                ["replay", "world.yaml", "events.jsonl", "--out", "ro/new/out"], ("--out",),
                build=read_only_folder, root_may_succeed=True),
    option_case("replay_db_read_only_file",
                ["replay", "world.yaml", "events.jsonl", "--db", "history.sqlite"], ("--db",),
                build=read_only_db, root_may_succeed=True),
    option_case("project_samples_1e9",
                ["project", "world.yaml", "--samples", "1000000000"], ("--samples",)),
    # -- argparse's own errors: one line too ------------------------------------------------
    option_case("argparse_samples_not_a_number",
                ["project", "world.yaml", "--samples", "many"], ("--samples",)),
    option_case("argparse_project_without_world", ["project"], ("world",)),
    option_case("argparse_replay_format_xml",
                ["replay", "world.yaml", "events.jsonl", "--format", "xml"], ("--format",)),
    # -- YAML worlds whose error must give the line -----------------------------------------
    world_case("yaml_nul_character", b"format: kb-expect/world@1\nname: a\0b\n", line=2),
    world_case("yaml_time_nan", appended("time: .nan"), line=FREE_LINE, mentions=("time",)),
    world_case("yaml_time_noon", appended("time: noon"), line=FREE_LINE, mentions=("time",)),
    world_case("yaml_context_nan", appended("context: {x: .nan}"), line=FREE_LINE,
               mentions=("context",)),
    world_case("yaml_context_list", appended("context: [a, b]"), line=FREE_LINE,
               mentions=("context",)),
    world_case("yaml_floor_maybe", appended("floor: maybe"), line=FREE_LINE,
               mentions=("floor",)),
    world_case("yaml_name_list", base_with("name: corpus", "name: [a, b]"), line=2,
               mentions=("name",)),
    world_case("yaml_types_unknown_supertype", appended("types: {Gadget: [NoSuchClass]}"),
               line=FREE_LINE, mentions=("types", "NoSuchClass")),
    # the item's own line (18), or at least the line of 'entities:' (7)
    world_case("yaml_entity_plain_string", appended("  - just_a_string"),
               line={7, FREE_LINE}, mentions=("entities",)),
    # -- accepted before issue 12, refused now ----------------------------------------------
    events_case("event_adds_body_1e200_away",
                '{"t": 1.0, "add": [{"id": "cup_2", "type": "Cup", "pose": {"position": '
                '[1e200, 0, 0.8]}, "shape": {"sphere": {"radius": 0.03}}, "mass": 0.1}]}',
                mentions=("position",)),
    events_case("event_moves_body_1e200_away",
                '{"t": 1.0, "pose": {"cup_1": {"position": [1e200, 1.0, 0.8]}}}',
                mentions=("position",)),
    option_case("project_yaw_noise_1e308",
                ["project", "world.yaml", "--yaw-noise", "1e308"], ("--yaw-noise",)),
    option_case("mesh_root_nonexistent",
                ["check", "world.yaml", "--mesh-root", "/nonexistent"], ("--mesh-root",)),
    world_case("types_redefine_known_class", appended("types: {Cup: [Floor]}"),
               mentions=("types", "Cup")),
    world_case("types_cycle", appended("types: {A1: [B1], B1: [A1]}"), mentions=("types",)),
    world_case("types_self_cycle", appended("types: {Zed: [Zed]}"), mentions=("types", "Zed")),
    world_case("agent_of_type_cup",
               appended("agents:\n  - id: ghost\n    type: Cup\n    position: [0, 0, 0]"),
               mentions=("type",)),
    events_case("event_context_integer_of_400_digits",
                '{"t": 1.0, "context": {"x": 1' + "0" * 400 + "}}", mentions=("context",)),
    events_case("event_duplicate_keys", '{"t": 2, "t": 0}', mentions=(r"\bt\b",)),
    # -- found by the fuzz suite -------------------------------------------------------------
    # a YAML world may say "\ud800" (a lone surrogate); the answer must still be written out
    world_case("world_name_lone_surrogate_check", base_with("name: corpus", 'name: "a\\ud800"'),
               accept_success=True),
    world_case("world_name_lone_surrogate_replay",
               base_with("name: corpus", 'name: "a\\ud800"'), command="replay",
               accept_success=True),
    # an item of regions, entities or agents that is a list, not a mapping
    world_case("yaml_region_that_is_a_list", "format: kb-expect/world@1\nregions:\n  - [1, 2]\n",
               line={2, 3}, mentions=("regions",)),
    world_case("yaml_agent_that_is_a_list", "format: kb-expect/world@1\nagents: [[1, 2]]\n",
               line=2, mentions=("agents",)),
]

BY_NAME = {c.name: c for c in CASES}
assert len(BY_NAME) == len(CASES), "case names must be unique"

PARALLEL = 3


@dataclass
class Result:
    folder: Path
    status: int | str         # the exit status, or "timeout"
    stdout: str
    stderr: str
    seconds: float


def _run(case: Case, folder: Path) -> Result:
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", PYTHONFAULTHANDLER="1")
    start = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "kb_expect", *case.args], cwd=folder,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    try:
        out, err = proc.communicate(timeout=case.timeout)
        status: int | str = proc.returncode
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the process and the workers it started
        out, err = proc.communicate()
        status = "timeout"
    return Result(folder, status, out.decode("utf-8", "replace"),
                  err.decode("utf-8", "replace"), time.monotonic() - start)


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Result]:
    folders = {}
    for case in CASES:
        # two levels down, so that '..' and '../..' stay inside the case's own folder
        d = tmp_path_factory.mktemp(case.name[:40]) / "a" / "b"
        d.mkdir(parents=True)
        for name, content in case.files.items():
            if isinstance(content, bytes):
                (d / name).write_bytes(content)
            else:
                (d / name).write_text(content, encoding="utf-8")
        if case.build is not None:
            case.build(d)
        folders[case.name] = d
    with ThreadPoolExecutor(max_workers=PARALLEL) as pool:
        futures = {c.name: pool.submit(_run, c, folders[c.name]) for c in CASES}
        out = {name: f.result() for name, f in futures.items()}
    print("\ncorpus: status, seconds, first stderr line")
    for name, r in out.items():
        first = (r.stderr.splitlines() or [""])[0][:110]
        print(f"  {name:<42} {r.status!s:>7} {r.seconds:6.1f} s  {first}")
    return out


def _describe(r: Result) -> str:
    return (f"status {r.status} after {r.seconds:.1f} s; stderr ({len(r.stderr.splitlines())} "
            f"lines):\n{r.stderr[-3000:]}\nstdout: {r.stdout[:500]!r}")


def _check_line(case: Case, r: Result) -> None:
    """The one ``error:`` line, with the file, the line and the words the case wants."""
    lines = r.stderr.splitlines()
    assert len(lines) == 1, f"expected exactly one stderr line; {_describe(r)}"
    msg = lines[0]
    assert msg.startswith("error: "), f"the line does not start with 'error: ': {msg!r}"
    assert msg[len("error: "):].strip(), f"the error line says nothing: {msg!r}"
    rest = msg[len("error: "):]
    if case.blame is not None:
        forms = [case.blame, str(r.folder / case.blame), str((r.folder / case.blame).resolve())]
        where = next((f for f in sorted(forms, key=len, reverse=True)
                      if rest.startswith(f + ":")), None)
        assert where is not None, f"{msg!r} does not start with 'error: {case.blame}:'"
        m = re.match(r"(?::(\d+))?: (.+)", rest[len(where):])
        assert m is not None, f"{msg!r} is not 'error: <file>[:<line>]: <what>'"
        got = None if m.group(1) is None else int(m.group(1))
        what = m.group(2)
        if case.line == NONE:
            assert got is None, f"no line number expected: {msg!r}"
        elif case.line == REQUIRED:
            assert got is not None, f"a line number is expected: {msg!r}"
        elif isinstance(case.line, int):
            assert got == case.line, f"line {case.line} expected: {msg!r}"
        elif isinstance(case.line, set):
            assert got in case.line, f"one of the lines {sorted(case.line)} expected: {msg!r}"
        elif isinstance(case.line, tuple):
            assert got is not None and case.line[0] <= got <= case.line[1], \
                f"a line in {case.line[0]}-{case.line[1]} expected: {msg!r}"
    else:
        what = rest
    for pattern in case.mentions:
        assert re.search(pattern, what, re.IGNORECASE), \
            f"{msg!r} does not mention {pattern!r}"


def _check_success(case: Case, r: Result) -> None:
    assert r.stderr == "", f"status 0 but stderr is not empty: {r.stderr[-2000:]!r}"
    command = case.args[0]
    try:
        if command in ("check", "expectations"):
            json.loads(r.stdout)
        else:
            for line in (t for t in r.stdout.split("\n") if t):  # not at U+2028
                json.loads(line)
    except ValueError as exc:
        pytest.fail(f"status 0 but stdout is not JSON ({exc}): {r.stdout[:500]!r}")


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_corpus(case: Case, results: dict[str, Result]) -> None:
    r = results[case.name]
    assert r.status != "timeout", f"no answer within {case.timeout:g} s (killed); " \
        f"{case.note}\nstderr so far:\n{r.stderr[-2000:]}"
    assert isinstance(r.status, int)
    assert r.status >= 0, f"killed by signal {-r.status} (a native crash); {_describe(r)}"
    assert "Traceback" not in r.stderr, f"a traceback; {_describe(r)}"
    if case.max_seconds is not None:
        assert r.seconds <= case.max_seconds, \
            f"took {r.seconds:.1f} s, more than {case.max_seconds:g} s ({case.note}); " \
            + _describe(r)
    if r.status == 0 and (case.accept_success or (case.root_may_succeed and os.geteuid() == 0)):
        if case.root_may_succeed:
            print(f"{case.name}: status 0 as root (permissions do not stop root); accepted")
        _check_success(case, r)
        return
    assert r.status == 2, f"expected status 2; {_describe(r)}"
    _check_line(case, r)
