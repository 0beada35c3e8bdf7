"""``kb-expect replay`` with a plug-in source whose ``observe`` hangs: it ends, exit 0.

The source is installed for real (a module and a ``*.dist-info`` directory registering it in
the ``kb_expect.sources`` entry-point group, on ``PYTHONPATH`` for the subprocess), as
tests/core/test_registry.py does. From the second event on its ``observe`` never returns:
it blocks in a lock, or loops in Python. The monitor gives up on it after its timeout (the
command line's: 10 s), the replay goes on with the geometry source, and the final tree
shows the hung source as unknown with the reason.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import pytest

from kb_expect.testing import install_plugin

ROOT = Path(__file__).resolve().parents[2]
BREAKFAST = ROOT / "worlds" / "breakfast.yaml"
BUMP = ROOT / "worlds" / "breakfast_bump.jsonl"
TIMEOUT = 10.0  # the monitor's default, which the command line uses

HANGING_SOURCE = '''
import threading

from kb_expect import KnowledgeSource, LogicalExpectation


class Hanging(KnowledgeSource):
    name = "hanging"
    description = "an online source whose observe never returns from the second event on"
    how = "{how}"

    def __init__(self):
        self.calls = 0

    def observe(self, scene, t):
        self.calls += 1
        if self.calls >= 2:
            if self.how == "blocks":
                threading.Event().wait()
            while True:
                pass
        return False

    def generate(self, scene):
        yield LogicalExpectation("hanging:fine", "all is fine", holds=True)
'''


def install(site: Path, how: str) -> None:
    """Write the plug-in module and its dist-info (entry point ``hanging``)."""
    install_plugin(site, "hanging-kb-source",
                   {"kb_expect.sources": {"hanging": "hanging_kb_source:Hanging"}},
                   modules={"hanging_kb_source": textwrap.dedent(HANGING_SOURCE)
                            .replace("{how}", how)})


def find(node: dict[str, Any], key: str) -> dict[str, Any] | None:
    """The node of ``key`` in a tree written by ``--out`` (``tree_final.json``)."""
    if node.get("id") == key:
        return node
    for child in node.get("children", ()):
        got = find(child, key)
        if got is not None:
            return got
    return None


@pytest.mark.parametrize("how", ["blocks", "loops"])
def test_replay_with_a_hanging_observe_ends_with_the_failure(tmp_path: Path, how: str) -> None:
    site = tmp_path / "site"
    site.mkdir()
    install(site, how)
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(site), PYTHONDONTWRITEBYTECODE="1")
    began = time.monotonic()
    res = subprocess.run([sys.executable, "-m", "kb_expect", "replay", str(BREAKFAST),
                          str(BUMP), "--format", "json", "--source", "hanging",
                          "--source", "geometry", "--out", str(out)],
                         capture_output=True, text=True, env=env, timeout=TIMEOUT + 60)
    took = time.monotonic() - began
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    assert took < TIMEOUT + 40  # one timeout, not one per event (the bump has 9 lines)
    lines = [json.loads(line) for line in res.stdout.splitlines()]
    assert [line["t"] for line in lines] == [0.0, 1.0, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0, 6.0]
    # the geometry source goes on: the bump's fallen items are violations at the end
    assert any(v.startswith("geometry:") for v in lines[-1]["violations"])
    assert not any(v.startswith("hanging:") for line in lines for v in line["violations"])
    tree = json.loads((out / "tree_final.json").read_text(encoding="utf-8"))
    failed = find(tree["tree"], "hanging:source")
    assert failed is not None, tree
    assert failed["normality"] is None
    text = json.dumps(failed)
    assert "failed" in text
    assert f"observe took more than the timeout of {TIMEOUT:g} s" in text
    assert find(tree["tree"], "hanging:fine") is None
