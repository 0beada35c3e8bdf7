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


def test_the_data_folder_is_kb_expect_data_when_set(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    from kb_expect.testing import data_folder, shared_data

    monkeypatch.setenv("KB_EXPECT_DATA", str(tmp_path))
    assert data_folder() == tmp_path
    assert shared_data("meshes", "cup.obj") == tmp_path / "meshes" / "cup.obj"


def test_a_kb_expect_data_that_is_no_folder_is_an_error_naming_it(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from kb_expect.errors import SharedDataError
    from kb_expect.testing import data_folder, shared_data

    monkeypatch.setenv("KB_EXPECT_DATA", str(tmp_path / "nowhere"))
    with pytest.raises(SharedDataError, match=r"KB_EXPECT_DATA='.*nowhere' is not a folder"):
        data_folder()
    # a module may still name its data at import; require_data then says what is wrong
    assert shared_data("x") == tmp_path / "nowhere" / "x"


def test_without_kb_expect_data_it_is_beside_the_checkout(monkeypatch: pytest.MonkeyPatch,
                                                           tmp_path: Path) -> None:
    from kb_expect.testing import data_folder

    monkeypatch.delenv("KB_EXPECT_DATA", raising=False)
    monkeypatch.chdir(tmp_path)  # not the checkout: found from the package's own checkout
    checkout = Path(__file__).resolve().parents[2]
    beside = checkout.parent / "shared" / "data"
    if not beside.is_dir():
        pytest.fail(f"this checkout has no {beside}: the tests need it (or KB_EXPECT_DATA)")
    assert data_folder() == beside
