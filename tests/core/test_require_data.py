"""A test that needs the shared data skips without it on a developer's machine, and fails
under CI: 34 skipped data tests must never pass as checked ones."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

TEST = """
from pathlib import Path
from kb_expect.testing import require_data

def test_needs_data():
    require_data(Path({path!r}))
"""


@pytest.mark.parametrize(("ci", "status", "says"), [("", 0, "1 skipped"),
                                                    ("true", 1, "under CI, missing data fails")])
def test_missing_data_skips_locally_and_fails_under_ci(tmp_path: Path, ci: str, status: int,
                                                       says: str) -> None:
    test = tmp_path / "test_needs.py"
    test.write_text(TEST.format(path=str(tmp_path / "no" / "data")), encoding="utf-8")
    env = {k: v for k, v in os.environ.items() if k != "CI"} | ({"CI": ci} if ci else {})
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          "-rs", str(test)], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == status, run.stdout
    assert says in run.stdout


def test_present_data_neither_skips_nor_fails(tmp_path: Path) -> None:
    from kb_expect.testing import require_data

    require_data(tmp_path)  # returns: nothing to say
