"""Job kinds from plug-ins: the entry-point group ``kb_expect.jobs``, installed for real.

A module and a ``*.dist-info`` folder with ``entry_points.txt`` are written into a folder put
on ``sys.path``, as ``tests/cli/test_plugin_commands.py`` installs commands. A good kind is
found and runs under the real :class:`~kb_expect.service.jobs.JobManager`; each broken one is
a warning and is left out, and the host goes on. The projection's kind is installed by the
project itself.
"""

from __future__ import annotations

import select
import sys
import threading
import time
import warnings
from collections.abc import Iterator
from importlib.metadata import entry_points
from pathlib import Path

import pytest

from kb_expect.plugins.jobs import JOBS_GROUP, Cancel, JobKind, job_kinds
from kb_expect.testing import install_plugin

GOOD = '''
from kb_expect.errors import InputError


class Count:
    """Counts to n, one result a number; stops when cancelled."""

    def check(self, params):
        n = params.get("n")
        if not isinstance(n, int) or n < 1:
            raise InputError(f"must be a whole number of at least 1, got {n!r}", field="n")
        return {"n": n, "pause": float(params.get("pause", 0.0))}

    def total(self, params):
        return params["n"]

    def run(self, params, emit, cancelled, progress):
        for i in range(params["n"]):
            if cancelled.wait(params["pause"]):
                return
            progress()
            emit({"i": i})


class Fails(Count):
    def run(self, params, emit, cancelled, progress):
        emit({"i": 0})
        raise RuntimeError("the kind broke")
'''

BROKEN = '''
def raises():
    raise RuntimeError("cannot make the kind")


class NoRun:
    def check(self, params):
        return dict(params)

    def total(self, params):
        return 1


not_callable = 42
'''

ENTRY_POINTS = {
    "count": "good_kb_job:Count",
    "fails": "good_kb_job:Fails",
    "missing": "no_such_kb_job_module:Kind",
    "raises": "broken_kb_job:raises",
    "norun": "broken_kb_job:NoRun",
    "notcallable": "broken_kb_job:not_callable",
}
PROBLEMS = {
    "missing": "cannot be imported: ModuleNotFoundError",
    "raises": "raised RuntimeError: cannot make the kind",
    "norun": "has no run method",
    "notcallable": "is not callable",
}


@pytest.fixture
def site(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    install_plugin(tmp_path, "kb-jobs", {JOBS_GROUP: ENTRY_POINTS},
                   modules={"good_kb_job": GOOD, "broken_kb_job": BROKEN})
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    for name in ("good_kb_job", "broken_kb_job"):
        sys.modules.pop(name, None)


def test_good_kinds_load_and_each_broken_one_is_a_warning(site: Path) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        kinds = job_kinds()
    assert {"count", "fails", "project"} <= set(kinds)
    assert not set(PROBLEMS) & set(kinds)
    assert all(isinstance(kind, JobKind) for kind in kinds.values())
    messages = [str(w.message) for w in caught if issubclass(w.category, UserWarning)]
    for name, problem in PROBLEMS.items():
        assert any(f"job kind {name!r} is skipped" in m and problem in m for m in messages), \
            (name, messages)


def test_the_projection_kind_is_installed() -> None:
    eps = {ep.name: ep.value for ep in entry_points(group=JOBS_GROUP)}
    assert eps["project"] == "kb_expect.sources.projection.jobs:ProjectionJob"
    assert type(job_kinds()["project"]).__name__ == "ProjectionJob"


def test_a_name_registered_twice_keeps_the_first(site: Path) -> None:
    from importlib.metadata import EntryPoint

    eps = [EntryPoint("count", "good_kb_job:Count", JOBS_GROUP),
           EntryPoint("count", "good_kb_job:Fails", JOBS_GROUP)]
    with pytest.warns(UserWarning, match="registered twice"):
        kinds = job_kinds(eps)
    assert type(kinds["count"]).__name__ == "Count"


def test_a_plugged_in_kind_runs_under_the_manager(site: Path) -> None:
    pytest.importorskip("fastapi")
    from kb_expect.errors import InputError
    from kb_expect.service.jobs import JobManager

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        jobs = JobManager(workers=1)
    try:
        done = jobs.wait(jobs.submit("count", {"n": 3}), timeout=10)
        assert done["state"] == "done" and done["done"] == done["total"] == 3
        assert done["results"] == [{"i": 0}, {"i": 1}, {"i": 2}]
        with pytest.raises(InputError, match="^n: must be a whole number"):
            jobs.submit("count", {"n": 0})
        with pytest.raises(InputError, match="^kind: unknown job kind 'nosuch'"):
            jobs.submit("nosuch", {})
        failed = jobs.wait(jobs.submit("fails", {"n": 2}), timeout=10)
        assert failed["state"] == "failed"
        assert failed["error"] == "fails: internal error: RuntimeError: the kind broke"
        assert failed["results"] == [{"i": 0}]  # what came before the failure stays
        slow = jobs.submit("count", {"n": 1000, "pause": 0.01})
        while jobs.status(slow)["done"] < 2:
            time.sleep(0.01)
        assert jobs.cancel(slow) is True
        cancelled = jobs.wait(slow, timeout=10)
        assert cancelled["state"] == "cancelled" and 2 <= cancelled["done"] < 1000
        assert jobs.cancel(slow) is False
    finally:
        jobs.close()


def test_cancel_wakes_a_waiter_on_its_file_descriptor() -> None:
    cancel = Cancel()
    woke: list[float] = []

    def waiter() -> None:
        start = time.monotonic()
        ready, _, _ = select.select([cancel], [], [], 10.0)
        woke.append(time.monotonic() - start if ready else -1.0)

    thread = threading.Thread(target=waiter)
    thread.start()
    time.sleep(0.1)
    assert not cancel.is_set() and not woke
    cancel.set()
    cancel.set()  # again: nothing more
    thread.join(5)
    assert cancel.is_set() and woke and 0.0 <= woke[0] < 5.0
    cancel.close()
    cancel.close()  # again: nothing
    cancel.set()    # after close: still set, no error
    assert cancel.wait(0) is True
