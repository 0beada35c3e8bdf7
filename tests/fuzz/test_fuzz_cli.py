"""Fuzz the command line in child processes (issue 12): generated worlds, and worlds with
generated event streams, through ``check`` and ``replay`` with every available source (so
FCL and PyBullet run), where a native crash takes down a child, never pytest.

Contract: exit status 0 or 2; on 2, exactly one stderr line ``error: <file>...`` naming
the world or the events file; on 0, no stderr and a JSON answer on stdout; never a
negative status (a signal: a native crash), never a hang, never a traceback (status 1).

To stay cheap, most cases run in a *driver*: one ``python -c`` process that calls the real
``kb_expect.cli.main`` for each case in turn, with its output captured, and appends one
result line per case to a file, flushed before the next case starts. When the driver dies
(a native crash) or stops answering (a native hang), the last case it started is the
culprit; it is reported, and a new driver carries on after it. A few cases also run as
real ``python -m kb_expect`` processes. Drivers and processes run a few at a time.

The cases are drawn by hypothesis (deterministically in the ``ci`` profile), collected
first, then run; a failure lists every failing case with its file, status and stderr.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from .strategies import (
    EVENT_WORLD,
    PROFILE,
    event_streams,
    fuzz_settings,
    mutated_worlds,
    to_json,
    to_yaml,
    worlds,
    write_meshes,
)

ROOT = Path(__file__).resolve().parents[2]

N_CHECK = 120 if PROFILE == "ci" else 800
"""Generated worlds through ``check``."""
N_REPLAY = 40 if PROFILE == "ci" else 400
"""Generated world + event stream pairs through ``replay``."""
N_REAL = 6 if PROFILE == "ci" else 40
"""Of those, cases also run as real ``python -m kb_expect`` processes (each kind)."""
CASE_SECONDS = 45.0
"""Most one case may take in a driver (Python-level: SIGALRM) and as a process."""
PARALLEL = 3

DRIVER = textwrap.dedent('''
    import contextlib, io, json, re, signal, sys, time, traceback
    cases_file, results_file, first, limit = sys.argv[1], sys.argv[2], int(sys.argv[3]), \\
        float(sys.argv[4])
    from kb_expect.cli.main import main

    class Hang(BaseException):
        pass

    def ring(signum, frame):
        raise Hang()

    signal.signal(signal.SIGALRM, ring)
    cases = json.load(open(cases_file))
    with open(results_file, "a", buffering=1, encoding="utf-8") as out:
        for i in range(first, len(cases)):
            out.write(json.dumps({"i": i, "started": True}) + "\\n")
            out.flush()
            so, se = io.StringIO(), io.StringIO()
            status, tb, t0 = None, None, time.monotonic()
            signal.setitimer(signal.ITIMER_REAL, limit)
            try:
                with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se):
                    try:
                        status = main(cases[i])
                    except SystemExit as exc:  # argparse
                        status = exc.code if isinstance(exc.code, int) else 1
            except Hang:
                status = "hang"
            except BaseException:
                status, tb = "traceback", traceback.format_exc()
            finally:
                signal.setitimer(signal.ITIMER_REAL, 0)
            stdout, json_error = so.getvalue(), None
            try:  # the real stdout is UTF-8 and strict
                stdout.encode("utf-8")
            except UnicodeEncodeError as exc:
                status, tb = "traceback", f"stdout cannot be written as UTF-8: {exc}"
            if status == 0:
                try:
                    for text in [stdout] if cases[i][0] == "check" else \\
                            [t for t in stdout.split("\\n") if t]:
                        json.loads(text)
                except ValueError as exc:
                    json_error = str(exc)
            raised = sorted(set(re.findall(
                r'raised [A-Za-z_.]*(?:Error|Exception)[^"]{0,160}', stdout)))
            out.write(json.dumps({"i": i, "status": status, "stdout": stdout[:2000],
                                  "json_error": json_error, "raised": raised,
                                  "stderr": se.getvalue()[:4000], "traceback": tb,
                                  "seconds": round(time.monotonic() - t0, 2)}) + "\\n")
            out.flush()
''')


@dataclass
class Case:
    """One command line: ``args`` run in the folder of the world."""

    name: str
    args: list[str]
    files: list[str]            # the input files; an error line must name one of them
    command: str                # check | replay
    doc: str = ""               # what was generated, for the report
    result: dict[str, Any] = field(default_factory=dict)


def collect(strategy: st.SearchStrategy[Any], n: int) -> list[Any]:
    """``n`` values of ``strategy`` as hypothesis draws them under the active profile
    (deterministic in ``ci``), without running anything."""
    values: list[Any] = []
    seen: set[str] = set()

    @fuzz_settings(ci=n, long=n)
    @given(strategy)
    def draw(value: Any) -> None:
        key = repr(value)
        if key not in seen and len(values) < n:
            seen.add(key)
            values.append(value)

    draw()
    return values


def _sub_env() -> dict[str, str]:
    return dict(os.environ, PYTHONDONTWRITEBYTECODE="1", PYTHONFAULTHANDLER="1")


def _run(cmd: list[str], cwd: Path, timeout: float) -> tuple[int | str, str, str, float]:
    """(status or "timeout", stdout, stderr, seconds); the whole process group is killed on
    a timeout (the projection source starts worker processes)."""
    start = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=cwd, env=_sub_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
        status: int | str = proc.returncode
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        status = "timeout"
    return (status, out.decode("utf-8", "replace"), err.decode("utf-8", "replace"),
            time.monotonic() - start)


def _drive(cases: list[Case], folder: Path, tag: str) -> None:
    """Run ``cases`` in drivers, restarting after a case that crashed or hung one; fill in
    each case's ``result``.

    A watchdog reads the driver's result file: a driver that has shown no progress for
    :data:`CASE_SECONDS` + 30 s (a native hang, which SIGALRM cannot break) is killed with
    its process group, and the case it had started is reported as hung."""
    cases_file = folder / f"{tag}.cases.json"
    results_file = folder / f"{tag}.results.jsonl"
    cases_file.write_text(json.dumps([c.args for c in cases]), encoding="utf-8")
    results_file.write_text("", encoding="utf-8")
    first = 0
    while first < len(cases):
        with open(folder / f"{tag}.stdout", "wb") as so, \
                open(folder / f"{tag}.stderr", "wb") as se:
            proc = subprocess.Popen([sys.executable, "-c", DRIVER, str(cases_file),
                                     str(results_file), str(first), str(CASE_SECONDS)],
                                    cwd=folder, env=_sub_env(), stdout=so, stderr=se,
                                    start_new_session=True)
            size, last_progress, hung = -1, time.monotonic(), False
            while proc.poll() is None:
                time.sleep(0.2)
                now_size = results_file.stat().st_size
                if now_size != size:
                    size, last_progress = now_size, time.monotonic()
                elif time.monotonic() - last_progress > CASE_SECONDS + 30:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait()
                    hung = True
        status = proc.returncode
        err = (folder / f"{tag}.stderr").read_text(encoding="utf-8", errors="replace")
        started: int | None = None
        for line in results_file.read_text(encoding="utf-8").splitlines():
            rec = json.loads(line)
            if rec.get("started"):
                started = rec["i"]
            else:
                cases[rec["i"]].result = rec
                started = None
        if started is None:  # every case it started has a result
            if status != 0:
                pytest.fail(f"the driver ended with status {status} outside any case:\n{err}")
            break
        tail = "\n".join(err.strip().splitlines()[-12:])
        cases[started].result = {
            "i": started, "status": "native hang" if hung else "crash",
            "exit": status, "stderr": tail, "traceback": None}
        first = started + 1


def _json_error(case: Case, stdout: str) -> str | None:
    try:
        # JSON lines are split at newlines only: a JSON string may hold U+2028 or U+0085
        for text in [stdout] if case.command == "check" else \
                [t for t in stdout.split("\n") if t]:
            json.loads(text)
    except ValueError as exc:
        return str(exc)
    return None


def _problems(case: Case, status: Any, stdout: str, stderr: str,
              json_error: str | None = None) -> list[str]:
    """What is wrong with an answer to ``case`` (nothing: an empty list)."""
    if status == 0:
        problems = []
        if stderr:
            problems.append(f"status 0 with stderr: {stderr[:500]!r}")
        if json_error:
            problems.append(f"status 0 but stdout is not JSON ({json_error}): "
                            f"{stdout[:300]!r}")
        return problems
    if status == 2:
        lines = stderr.splitlines()
        if len(lines) != 1 or not lines[0].startswith("error: "):
            return [f"status 2 without exactly one 'error: ' line: {stderr[:1500]!r}"]
        if not any(lines[0].startswith(f"error: {f}") for f in case.files):
            return [f"the error line names none of {case.files}: {lines[0][:300]!r}"]
        return []
    return [f"status {status}" + (f" (a native crash: signal {-status})"
                                  if isinstance(status, int) and status < 0 else "")
            + f"; stderr: {stderr[-1500:]!r}"]


def _summary(cases: list[Case]) -> str:
    counts: dict[str, int] = {}
    for c in cases:
        key = str(c.result.get("status"))
        counts[key] = counts.get(key, 0) + 1
    seconds = sum(float(c.result.get("seconds") or 0) for c in cases)
    errors: dict[str, int] = {}
    for c in cases:
        for line in str(c.result.get("stderr") or "").splitlines()[:1]:
            what = line.split(": ", 2)[-1][:50]
            errors[what] = errors.get(what, 0) + 1
    common = sorted(errors.items(), key=lambda kv: -kv[1])[:8]
    raised = sorted({r for c in cases for r in c.result.get("raised") or ()})
    return (f"{len(cases)} cases, statuses {dict(sorted(counts.items()))}, {seconds:.1f} s "
            f"in all; most common errors: {common}; a source failed on an accepted input "
            f"(not a contract breach, shown as unknown): {raised}")


def _signature(failure: str) -> str:
    """What a failure report says, without the case: its last traceback line or problem."""
    lines = [line.strip() for line in failure.splitlines()[1:] if line.strip()]
    lines = [line for line in lines if not line.startswith("input:")]
    tb = [line for line in lines if not line.startswith(("File ", "^", "Traceback", "traceback"))
          and not line.startswith("  ")]
    return (tb[-1] if tb else lines[-1] if lines else failure)[:200]


def _report(cases: list[Case], failures: list[str], what: str, summary: str) -> None:
    """Fail with every failing case, grouped by what went wrong (three cases shown in
    full per group, the others named)."""
    print(f"{what}: {summary}")
    if not failures:
        return
    groups: dict[str, list[str]] = {}
    for f in failures:
        groups.setdefault(_signature(f), []).append(f)
    parts = []
    for sig, fs in sorted(groups.items(), key=lambda kv: -len(kv[1])):
        shown = "\n\n".join(fs[:3])
        more = [f.splitlines()[0] for f in fs[3:]]
        parts.append(f"=== {len(fs)} case(s): {sig}\n{shown}"
                     + (f"\n... and {', '.join(more)}" if more else ""))
    pytest.fail(f"{len(failures)} of {len(cases)} {what} broke the contract, in "
                f"{len(groups)} way(s):\n\n" + "\n\n".join(parts), pytrace=False)


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_meshes(tmp_path_factory.mktemp("fuzz_cli") / "worlds")


def _world_text(doc: Any, i: int) -> tuple[str, str]:
    if i % 3 == 2:
        return f"world_{i}.json", to_json(doc, ascii=bool(i % 2))
    return f"world_{i}.yaml", to_yaml(doc)


@pytest.fixture(scope="module")
def check_cases(folder: Path) -> list[Case]:
    cases = []
    for i, doc in enumerate(collect(mutated_worlds(), N_CHECK)):
        name, text = _world_text(doc, i)
        (folder / name).write_text(text, encoding="utf-8")
        path = str(folder / name)
        cases.append(Case(f"check {name}", ["check", path, "--format", "json"], [path],
                          "check", text[:600]))
    return cases


@pytest.fixture(scope="module")
def replay_cases(folder: Path) -> list[Case]:
    cases = []
    pairs = st.tuples(st.sampled_from([EVENT_WORLD] * 4 + [None]).flatmap(
        lambda w: st.just(w) if w is not None else worlds(False)),
                      event_streams(max_lines=8))
    for i, (doc, lines) in enumerate(collect(pairs, N_REPLAY)):
        if isinstance(doc, dict):  # the streams start at t = 0
            doc = {k: v for k, v in doc.items() if k != "time"}
        name, text = _world_text(doc, 1000 + i)
        (folder / name).write_text(text, encoding="utf-8")
        events = folder / f"events_{i}.jsonl"
        events.write_text("\n".join(lines) + "\n", encoding="utf-8")
        args = ["replay", str(folder / name), str(events), "--format", "json"]
        if i % 4 == 3:
            args += ["--period", "1.0"]
        cases.append(Case(f"replay {name} {events.name}", args,
                          [str(folder / name), str(events)], "replay",
                          text[:300] + "\n--- events ---\n" + "\n".join(lines)[:400]))
    return cases


def _judge(cases: list[Case]) -> list[str]:
    failures = []
    for case in cases:
        r = case.result
        status = r.get("status")
        problems = (["traceback:\n" + (r.get("traceback") or "")[-2500:]]
                    if status == "traceback" else
                    [f"no answer within {CASE_SECONDS:g} s"] if status == "hang" else
                    [f"{status} (driver exit {r.get('exit')}): {r.get('stderr', '')}"]
                    if status in ("crash", "native hang") else
                    ["no result"] if not r else
                    _problems(case, status, r.get("stdout", ""), r.get("stderr", ""),
                              r.get("json_error")))
        if problems:
            failures.append(f"[{case.name}] ({r.get('seconds', '?')} s)\n  "
                            + "\n  ".join(problems) + "\n  input: " + repr(case.doc[:700]))
    return failures


@pytest.fixture(scope="module")
def driven(folder: Path, check_cases: list[Case], replay_cases: list[Case]) -> float:
    """Run every case in drivers (a few at a time); the seconds it took."""
    start = time.monotonic()
    half = len(check_cases) // 2
    groups = [("check_a", check_cases[:half]), ("check_b", check_cases[half:]),
              ("replay", replay_cases)]
    with ThreadPoolExecutor(max_workers=PARALLEL) as pool:
        for f in [pool.submit(_drive, cases, folder, tag) for tag, cases in groups]:
            f.result()
    return time.monotonic() - start


def test_generated_worlds_through_check(check_cases: list[Case], driven: float) -> None:
    _report(check_cases, _judge(check_cases), "generated worlds under check",
            _summary(check_cases))


def test_generated_streams_through_replay(replay_cases: list[Case], driven: float) -> None:
    _report(replay_cases, _judge(replay_cases), "generated event streams under replay",
            _summary(replay_cases))


def _spread(cases: list[Case], n: int) -> list[Case]:
    """``n`` of ``cases``, evenly spread (the first are the simplest hypothesis draws)."""
    step = max(1, len(cases) // max(1, n))
    return cases[::step][:n]


def test_real_command_lines(folder: Path, check_cases: list[Case],
                            replay_cases: list[Case]) -> None:
    """Some of the same cases as real ``python -m kb_expect`` processes (the driver calls
    ``main`` in-process: this covers what it cannot, the interpreter's own streams and
    exit)."""
    chosen = _spread(check_cases, N_REAL) + _spread(replay_cases, N_REAL)
    with ThreadPoolExecutor(max_workers=PARALLEL) as pool:
        runs = list(pool.map(lambda c: _run([sys.executable, "-m", "kb_expect", *c.args],
                                            folder, CASE_SECONDS + 30), chosen))
    failures = []
    for case, (status, out, err, seconds) in zip(chosen, runs):
        problems = ([f"no answer within {CASE_SECONDS + 30:g} s"] if status == "timeout"
                    else _problems(case, status, out, err, _json_error(case, out)))
        if problems:
            failures.append(f"[{case.name}] ({seconds:.1f} s)\n  " + "\n  ".join(problems)
                            + "\n  input: " + repr(case.doc[:400]))
    statuses = [str(status) for status, _, _, _ in runs]
    _report(chosen, failures, "real command lines",
            f"{len(chosen)} runs, statuses {sorted(statuses)}, "
            f"{sum(r[3] for r in runs):.1f} s in all")


N_PROJECT = 24 if PROFILE == "ci" else 200
"""Accepted generated worlds projected by one real ``project`` command."""


def test_accepted_worlds_through_project(folder: Path, check_cases: list[Case],
                                         driven: float) -> None:
    """The worlds ``check`` accepted, projected by PyBullet in one real ``project`` command
    (short: 2 samples, 0.5 s). A world may still be refused (status 2, one error line
    naming it); a worker that died (PyBullet crashed natively on a world, which the command
    reports as an error line) breaks the contract like any native crash."""
    worlds = [c.args[1] for c in check_cases if c.result.get("status") == 0][:N_PROJECT]
    if not worlds:
        pytest.skip("no generated world was accepted")
    status, out, err, seconds = _run(
        [sys.executable, "-m", "kb_expect", "project", *worlds, "--samples", "2",
         "--horizon", "0.5", "--jobs", "2", "--format", "json"], folder, 60.0 + 10 * len(worlds))
    print(f"project: {len(worlds)} worlds, status {status}, {seconds:.1f} s")
    problems = []
    if status not in (0, 2):
        problems.append(f"status {status}")
    lines = err.splitlines()
    for line in lines:
        if not line.startswith("error: ") or not any(line.startswith(f"error: {w}")
                                                     for w in worlds):
            problems.append(f"a stderr line that is no 'error: <world>' line: {line[:300]!r}")
        elif "died" in line or "crash" in line.lower():
            problems.append(f"a native crash: {line[:300]!r}")
    if status == 2 and not lines:
        problems.append("status 2 without an error line")
    if status == 0 and lines:
        problems.append("status 0 with error lines")
    out_lines = [t for t in out.split("\n") if t]
    try:
        answers = [json.loads(line) for line in out_lines]
        if status in (0, 2) and len(answers) != len(worlds):
            problems.append(f"{len(answers)} answer lines for {len(worlds)} worlds")
    except ValueError as exc:
        problems.append(f"stdout is not JSON lines ({exc}): {out[:300]!r}")
    if problems:
        pytest.fail(f"project of {len(worlds)} accepted generated worlds ({seconds:.1f} s):\n  "
                    + "\n  ".join(problems) + f"\nstderr:\n{err[-3000:]}", pytrace=False)
