"""One line for every way the command line can go wrong (issue 12), in real processes.

* A usage error that argparse finds is ``error: <option or argument>: <what>``, status 2,
  nothing on standard output (argparse's own answer is six or seven lines of usage).
* A bug is ``error: internal: <Type>: <message>``, status 1, without a traceback; with
  ``--debug`` the traceback comes first. The bug here is a real one a user can reach
  without touching the code: a knowledge source installed through the entry-point group
  ``kb_expect.sources`` (a ``.dist-info`` folder on ``PYTHONPATH``) whose constructor
  raises, which the registry does not guard.

The processes of each test run together, a few at a time.
"""

from __future__ import annotations

import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from kb_expect.testing import install_plugin

ROOT = Path(__file__).resolve().parents[2]
WORLD = str(ROOT / "worlds" / "breakfast.yaml")


def _run(args: list[str], env: dict[str, str] | None = None
         ) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "kb_expect", *args], capture_output=True,
                          text=True, timeout=120,
                          env=dict(os.environ, PYTHONDONTWRITEBYTECODE="1", **(env or {})))


def _run_all(cases: list[list[str]], env: dict[str, str] | None = None
             ) -> list[subprocess.CompletedProcess[str]]:
    with ThreadPoolExecutor(max_workers=3) as pool:
        return list(pool.map(lambda args: _run(args, env), cases))


USAGE = {
    ("project", "--samples", "many", WORLD): "error: --samples: invalid int value: 'many'",
    ("project",): "error: WORLD: is required",
    ("replay",): "error: WORLD, EVENTS: are required",
    ("replay", "--format", "xml", WORLD, "events.jsonl"):
        "error: --format: invalid choice: 'xml' (choose from json, text)",
    ("check", "--format=yaml", WORLD):
        "error: --format: invalid choice: 'yaml' (choose from json, text)",
    ("frobnicate",):
        "error: COMMAND: invalid choice: 'frobnicate' (choose from sources, worlds, "
        "expectations, check, replay, import-map, serve, demo, convert-bag, batch, project)",
    ("check", "--nope", WORLD): "error: --nope: unknown option",
    ("check", WORLD, "--nope", "--nada"): "error: --nope, --nada: unknown options",
    ("sources", "extra"): "error: extra: unexpected argument",
    ("project", WORLD, "--horizon"): "error: --horizon: expected one argument",
    ("project", WORLD, "--horizon", "soon"): "error: --horizon: invalid float value: 'soon'",
    ("replay", WORLD, "e.jsonl", "--period", "1\n2"):
        "error: --period: invalid float value: '1\\n2'",
}


@pytest.fixture(scope="module")
def usage_runs() -> dict[tuple[str, ...], subprocess.CompletedProcess[str]]:
    cases = list(USAGE)
    return dict(zip(cases, _run_all([list(c) for c in cases])))


@pytest.mark.parametrize("args", list(USAGE), ids=lambda a: " ".join(a)[:40])
def test_a_usage_error_is_one_line_naming_the_option(
        usage_runs: dict[tuple[str, ...], subprocess.CompletedProcess[str]],
        args: tuple[str, ...]) -> None:
    res = usage_runs[args]
    assert res.returncode == 2
    assert res.stdout == ""
    assert res.stderr == USAGE[args] + "\n"


def test_help_stays_as_it_was_and_no_command_prints_it_with_status_2() -> None:
    helped, top, none, debug_only = _run_all([["project", "--help"], ["--help"], [],
                                              ["--debug"]])
    assert helped.returncode == 0 and helped.stderr == ""
    assert helped.stdout.startswith("usage: kb-expect project")
    assert "--budget S" in helped.stdout and "--samples" in helped.stdout
    assert top.returncode == 0 and "--debug" in top.stdout
    for res in (none, debug_only):
        assert res.returncode == 2 and res.stdout == ""
        assert res.stderr.startswith("usage: kb-expect") and "COMMAND" in res.stderr


BOOM = '''
from kb_expect.plugins.source import KnowledgeSource


class BoomSource(KnowledgeSource):
    """A plugin with a bug: its constructor raises."""

    name = "boom"
    description = "raises in its constructor"

    def __init__(self):
        raise RuntimeError("the boom source broke\\nacross two lines")

    def generate(self, scene):
        return iter(())
'''


@pytest.fixture(scope="module")
def plugin(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """``PYTHONPATH`` for a process that has the ``boom`` source installed."""
    folder = tmp_path_factory.mktemp("plugin")
    install_plugin(folder, "boom-plugin", {"kb_expect.sources": {"boom": "boom_plugin:BoomSource"}},
                   modules={"boom_plugin": BOOM}, version="0.1")
    return {"PYTHONPATH": os.pathsep.join([str(folder), os.environ.get("PYTHONPATH", "")])}


LINE = "error: internal: RuntimeError: the boom source broke\\nacross two lines"


def test_a_bug_is_one_line_with_status_1_and_the_traceback_only_with_debug(
        plugin: dict[str, str]) -> None:
    listed, plain, debug = _run_all(
        [["sources", "--format", "json"],
         ["check", WORLD, "--source", "boom", "--format", "json"],
         ["--debug", "check", WORLD, "--source", "boom", "--format", "json"]], env=plugin)
    assert listed.returncode == 0 and '"boom"' in listed.stdout  # the plugin is installed
    assert plain.returncode == 1
    assert plain.stdout == ""
    assert plain.stderr == LINE + "\n"
    assert debug.returncode == 1 and debug.stdout == ""
    lines = debug.stderr.splitlines()
    assert lines[0] == "Traceback (most recent call last):"
    assert any("boom_plugin.py" in line for line in lines)  # where the bug is
    assert lines[-1] == LINE


INTERRUPTED = '''
def add(commands):
    p = commands.add_parser("interrupted")
    p.add_argument("how", choices=["plain", "cleanup-fails", "pipe-then-bug"])
    p.set_defaults(func=run)


def run(args):
    pending = []
    if args.how == "pipe-then-bug":
        try:
            raise BrokenPipeError(32, "Broken pipe")
        finally:
            pending.pop()  # a bug on the way out
    try:
        raise KeyboardInterrupt
    finally:
        if args.how == "cleanup-fails":
            pending.pop()  # IndexError while the interrupt unwinds
'''


@pytest.fixture(scope="module")
def interrupted_plugin(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """``PYTHONPATH`` for a process that has the command ``interrupted`` installed through
    the entry-point group ``kb_expect.commands``."""
    folder = tmp_path_factory.mktemp("command_plugin")
    install_plugin(folder, "interrupted-plugin",
                   {"kb_expect.commands": {"interrupted": "interrupted_plugin:add"}},
                   modules={"interrupted_plugin": INTERRUPTED}, version="0.1")
    return {"PYTHONPATH": os.pathsep.join([str(folder), os.environ.get("PYTHONPATH", "")])}


def test_an_interrupt_is_130_without_a_traceback_even_when_clean_up_fails(
        interrupted_plugin: dict[str, str]) -> None:
    """A command registered the documented way (an entry point of ``kb_expect.commands``)
    is interrupted; clean-up code that fails on the way out (as replay's printer once did)
    does not turn the interruption into a bug report."""
    plain, failing, debug, pipe = _run_all([
        ["interrupted", "plain"], ["interrupted", "cleanup-fails"],
        ["--debug", "interrupted", "cleanup-fails"], ["interrupted", "pipe-then-bug"]],
        env=interrupted_plugin)
    for res in (plain, failing):
        assert (res.returncode, res.stdout, res.stderr) == (130, "", "")
    assert debug.returncode == 130 and "IndexError: pop from empty list" in debug.stderr
    assert (pipe.returncode, pipe.stderr) == (0, "")
