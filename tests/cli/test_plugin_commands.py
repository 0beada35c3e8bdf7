"""Sub-commands from plug-ins: the entry-point group ``kb_expect.commands``, installed for real.

A module and a ``*.dist-info`` folder with ``entry_points.txt`` are written into a folder that
is put on ``sys.path`` (in this process) or on ``PYTHONPATH`` (for the real command line), as
``tests/core/test_registry.py`` installs sources. A good plug-in's command runs like a built-in
one; each broken one is a warning and is left out, and ``kb-expect`` goes on.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import warnings
from collections.abc import Iterator
from importlib.metadata import entry_points
from pathlib import Path

import pytest

from kb_expect.cli.main import BUILT_IN_NAMES, build_parser
from kb_expect.cli.parser import Parser
from kb_expect.plugins.commands import COMMANDS_GROUP, CommandSet, add_commands
from kb_expect.testing import install_plugin

GOOD = '''
from kb_expect.errors import InputError
from kb_expect.plugins.commands import add_format, wants_json


def add(commands):
    p = commands.add_parser("hello", help="Say hello to someone.")
    add_format(p)
    p.add_argument("who", metavar="WHO")
    p.add_argument("--times", type=int, default=1)
    p.set_defaults(func=run)
    q = commands.add_parser("bye", help="Say goodbye.", description="Say goodbye, politely.")
    q.set_defaults(func=lambda args: print("bye") or 0)


def run(args):
    if args.who == "nobody":
        raise InputError("there is nobody to greet", field="WHO")
    for _ in range(args.times):
        print('{"hello": "%s"}' % args.who if wants_json(args) else f"hello, {args.who}")
    return 0
'''

BROKEN = '''
def half(commands):
    commands.add_parser("half", help="added, then the plug-in fails").set_defaults(func=print)
    raise RuntimeError("the plug-in broke half-way")


def nothing(commands):
    pass


def no_func(commands):
    commands.add_parser("nofunc", help="never runs")


def taken(commands):
    commands.add_parser("check", help="a second check").set_defaults(func=print)


def own_help(commands):
    commands.add_parser("ownhelp").add_argument("-h")


not_callable = 42
'''

ENTRY_POINTS = {
    "hello": "good_kb_command:add",
    "half": "broken_kb_command:half",
    "missing": "no_such_kb_module:add",
    "nothing": "broken_kb_command:nothing",
    "nofunc": "broken_kb_command:no_func",
    "taken": "broken_kb_command:taken",
    "ownhelp": "broken_kb_command:own_help",
    "notcallable": "broken_kb_command:not_callable",
}
PROBLEMS = {
    "half": "RuntimeError: the plug-in broke half-way",
    "missing": "cannot be imported: ModuleNotFoundError",
    "nothing": "added no command",
    "nofunc": "sets no func",
    "taken": "the command name 'check' is taken",
    "ownhelp": "raised ArgumentError",
    "notcallable": "is not callable",
}


def install(site: Path) -> None:
    install_plugin(site, "kb-commands", {COMMANDS_GROUP: ENTRY_POINTS},
                   modules={"good_kb_command": GOOD, "broken_kb_command": BROKEN})


@pytest.fixture
def site(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    install(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    for name in ("good_kb_command", "broken_kb_command"):
        sys.modules.pop(name, None)


def _subparsers() -> tuple[argparse.ArgumentParser, argparse._SubParsersAction]:  # type: ignore[type-arg]
    parser = Parser(prog="kb-expect")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.add_parser("check", help="the built-in one")
    return parser, sub


def test_a_good_plugin_adds_its_commands_and_each_broken_one_is_warned_and_skipped(
        site: Path) -> None:
    parser, sub = _subparsers()
    eps = [ep for ep in entry_points(group=COMMANDS_GROUP) if ep.name in ENTRY_POINTS]
    with pytest.warns(UserWarning) as caught:
        added = add_commands(sub, eps=eps)
    assert added == ["hello", "bye"]
    assert set(sub.choices) == {"check", "hello", "bye"}  # nothing of a broken one is kept
    messages = [str(w.message) for w in caught]
    for name, problem in PROBLEMS.items():
        assert any(m.startswith(f"kb-expect command {name!r} is skipped: ") and problem in m
                   for m in messages), (name, messages)
    assert len(messages) == len(PROBLEMS)
    args = parser.parse_args(["hello", "world", "--times", "2"])
    assert (args.who, args.times, args.format) == ("world", 2, None)
    assert args.func.__module__ == "good_kb_command"
    help_text = sub.choices["bye"].format_help()
    assert help_text.startswith("usage: kb-expect bye [-h]") and "Say goodbye, politely." \
        in help_text


def test_a_name_two_distributions_register_is_warned_and_the_first_kept(site: Path) -> None:
    install_plugin(site, "kb-commands-again", {COMMANDS_GROUP: {"hello": "other_module:add"}})
    _, sub = _subparsers()
    eps = [ep for ep in entry_points(group=COMMANDS_GROUP) if ep.name == "hello"]
    assert len(eps) == 2
    with pytest.warns(UserWarning, match="'hello' is registered twice"):
        assert add_commands(sub, eps=eps) == ["hello", "bye"]


def test_a_command_name_must_be_a_word() -> None:
    commands = CommandSet()
    for bad in ("", "-x", "two words"):
        with pytest.raises(ValueError, match="must be a word"):
            commands.add_parser(bad)


def test_the_installed_project_command_comes_through_the_entry_point() -> None:
    """The projection source's ``project`` is a plug-in command like any other: the
    framework's parser names no source."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no broken plug-in is installed here
        parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    names = list(sub.choices)  # type: ignore[arg-type]
    assert names[:10] == ["sources", "worlds", "expectations", "check", "replay", "import-map",
                          "serve", "demo", "convert-bag", "batch"]
    assert set(names[:10]) == BUILT_IN_NAMES
    assert "project" in names[10:]
    assert list(build_parser(["check", "x.yaml"])._actions[-1].choices) == names[:10]  # type: ignore[arg-type]
    func = sub.choices["project"].get_default("func")  # type: ignore[index]
    assert func.__module__ == "kb_expect.sources.projection.cli"


def _cli(site: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1",
               PYTHONPATH=os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]))
    return subprocess.run([sys.executable, "-m", "kb_expect", *args], capture_output=True,
                          text=True, timeout=120, env=env)


def test_the_command_line_runs_a_plugin_command_and_survives_the_broken_ones(
        tmp_path: Path) -> None:
    install(tmp_path)
    text, as_json, bad, listed = (
        _cli(tmp_path, "hello", "world", "--format", "text"),
        _cli(tmp_path, "hello", "robot", "--format", "json"),
        _cli(tmp_path, "hello", "nobody"),
        _cli(tmp_path, "--help"))
    assert (text.returncode, text.stdout) == (0, "hello, world\n")
    assert json.loads(as_json.stdout) == {"hello": "robot"}
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr.splitlines()[-1] == "error: WHO: there is nobody to greet"
    assert listed.returncode == 0 and "Say hello to someone." in listed.stdout
    for res in (text, as_json, bad, listed):
        assert "Traceback" not in res.stderr
        for name in PROBLEMS:  # each broken one: a warning on standard error
            assert f"kb-expect command {name!r} is skipped" in res.stderr, res.stderr
    builtin = _cli(tmp_path, "worlds", "--format", "json")  # the plug-ins are not loaded
    assert builtin.returncode == 0 and builtin.stderr == ""
    usage = _cli(tmp_path, "half")
    assert usage.returncode == 2 and usage.stderr.splitlines()[-1].startswith(
        "error: COMMAND: invalid choice: 'half' (choose from sources, worlds, expectations, "
        "check, replay, import-map, serve, demo, convert-bag, batch, hello, bye, project)")


def test_a_built_in_command_loads_no_plugin() -> None:
    from kb_expect.testing import modules_loaded

    code = ("import contextlib, io\nfrom kb_expect.cli.main import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    main(['worlds', '--format', 'json'])")
    loaded = modules_loaded(code, ["kb_expect"])
    assert "kb_expect.cli.commands" in loaded
    assert [m for m in loaded if m.startswith("kb_expect.sources")] == []
    assert modules_loaded(code, ["numpy", "networkx", "pybullet"]) == []
    assert modules_loaded("from kb_expect.cli.main import build_parser\nbuild_parser()",
                          ["pybullet", "fcl", "trimesh"]) == []  # project's module is light
