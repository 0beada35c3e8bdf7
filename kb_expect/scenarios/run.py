"""``kb-expect demo NAME``: simulate a scenario, replay it, write what SPEC §5 lists.

:func:`run_demo` does it in four steps:

1. **Simulate** (:meth:`~kb_expect.scenarios.base.Scenario.simulate` with the seed): a
   :class:`~kb_expect.sim.recording.Recording` of what the robot perceived.
2. **Write the recording**: ``world.yaml`` and ``events.jsonl`` (the recording's own
   writers) and ``frames/<name>.png``.
3. **Replay the files on disk** through a :class:`~kb_expect.Session` with every available
   source, by the very function ``kb-expect replay`` runs
   (:func:`kb_expect.runtime.replay.replay`, period :attr:`Scenario.period`, its default
   line), so ``kb-expect replay DIR/world.yaml DIR/events.jsonl --period P`` prints
   ``lines.jsonl`` byte for byte. What is replayed is what was written, read back.
4. **Write the results**: ``lines.jsonl``, ``normality.csv`` (``t,normality``, one column
   per source used and ``paper``: :mod:`kb_expect.scenarios.outputs`), ``figure.png``
   (:mod:`kb_expect.scenarios.figure`) and ``summary.json``.

Other runs (:class:`WithRuns`)
------------------------------
SPEC §5 gives a demo folder one world and one event stream, but some of the paper's figures
compare runs: Figure 10 draws a normal, an interrupted and a cleaning morning. A scenario may
therefore also name other runs (``runs``) and simulate each (``simulate_run``); each is
written and replayed the same way into ``DIR/runs/<name>/`` (``world.yaml``,
``events.jsonl``, ``lines.jsonl``, ``normality.csv``; reproducible alone with ``kb-expect
replay DIR/runs/<name>/world.yaml DIR/runs/<name>/events.jsonl --period P``), its frames go
into ``frames/<name>_<frame>.png``, its paper curve into the figure and its means into
``summary.json`` under ``runs``. The folder's own files stay the main run's.

Determinism: the same scenario and seed give the same ``world.yaml``, ``events.jsonl``,
``lines.jsonl``, ``normality.csv`` and ``summary.json``, byte for byte (nothing of the wall
clock goes into them; :attr:`DemoResult.elapsed` has it); the PNGs are drawn from the same
data and are meant to be stable too, but are not promised.

Examples
--------
A scenario needs no physics to be one: this one's robot sees a cup fall off the table.

>>> import tempfile, json, pathlib
>>> from kb_expect.sim.recording import Recording
>>> class Falling:
...     name, title, period = "falling", "A cup falls", 1.0
...     paper, moments = ("naive_physics:*",), ("fall",)
...     def simulate(self, seed, progress=None):
...         world = {"format": "kb-expect/world@1", "name": "tiny", "entities": [
...             {"id": "cup_1", "type": "Cup", "pose": {"position": [0.0, 0.0, 0.05]},
...              "shape": {"box": {"size": [0.1, 0.1, 0.1]}}, "mass": 0.2}]}
...         rec = Recording(world)
...         rec.add_event({"t": 0.0, "seen": ["cup_1"]})
...         rec.add_event({"t": 1.0, "pose": {"cup_1": {"position": [0.0, 0.0, 0.5]}}})
...         rec.mark("fall", 1.0)
...         return rec
>>> out = pathlib.Path(tempfile.mkdtemp())
>>> result = run_demo(Falling(), out, seed=0, sources=["naive_physics"])
>>> sorted(p.name for p in out.iterdir())
['events.jsonl', 'figure.png', 'frames', 'lines.jsonl', 'normality.csv', 'summary.json', \
'world.yaml']
>>> summary = json.loads((out / "summary.json").read_text())
>>> summary["moments"], summary["sources"], summary["final"]["paper"] < 1
({'fall': 1.0}, ['naive_physics'], True)
"""

from __future__ import annotations

import json
import math
import shutil
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from kb_expect.base.files import check_path_text, os_problem, output_folder, show_path
from kb_expect.errors import InputError
from kb_expect.runtime.monitor import Snapshot
from kb_expect.runtime.progress import Progress
from kb_expect.runtime.replay import json_line, replay
from kb_expect.runtime.session import Session
from kb_expect.scenarios.base import ProgressCallback, Scenario
from kb_expect.scenarios.figure import Curve, draw_figure
from kb_expect.scenarios.outputs import Row, known_mean, paper_matcher, write_csv
from kb_expect.scenarios.png import write_png
from kb_expect.sim.recording import Recording

__all__ = ["run_demo", "DemoResult", "RunResult", "WithRuns", "check_seed", "DIGITS"]

DIGITS = 6
"""Decimals of the normalities in ``summary.json`` (the CSV and the lines keep every digit)."""

_SIMULATION_STEPS = 1000
"""The simulation progress bar's resolution (the scenario reports fractions)."""


@runtime_checkable
class WithRuns(Protocol):
    """What a scenario adds to :class:`~kb_expect.scenarios.base.Scenario` to have other runs
    replayed and drawn beside its main one (see the module docstring).

    Attributes
    ----------
    main_run:
        The main run's name, as the figure's legend and ``summary.json`` call it
        (``"interrupted"``).
    runs:
        The other runs' names, in the order they are drawn (``("normal", "cleaning")``).
    """

    main_run: str
    runs: tuple[str, ...]

    def simulate_run(self, name: str, seed: int,
                     progress: ProgressCallback | None = None) -> Recording:
        """Simulate the run ``name`` (one of :attr:`runs`) with ``seed``."""
        ...


@dataclass(frozen=True)
class RunResult:
    """One replayed run of a demo.

    Attributes
    ----------
    name:
        The run's name (the scenario's ``main_run``, else ``"main"``, for the main run).
    folder:
        Where its ``world.yaml``, ``events.jsonl`` and ``lines.jsonl`` are.
    sources:
        The sources the replay used, by name, sorted.
    rows:
        Each validation's normalities (:class:`~kb_expect.scenarios.outputs.Row`).
    events:
        How many events the run has.
    """

    name: str
    folder: Path
    sources: tuple[str, ...]
    rows: tuple[Row, ...]
    events: int

    def paper_points(self) -> list[tuple[float, float | None]]:
        """``(t, paper normality)`` of each validation."""
        return [(r.t, r.paper) for r in self.rows]

    def root_points(self) -> list[tuple[float, float | None]]:
        """``(t, root normality)`` of each validation."""
        return [(r.t, r.normality) for r in self.rows]

    def figures(self) -> dict[str, Any]:
        """Its figures for ``summary.json``: validations, events, the paper curve's mean and
        final value, the root's mean and final value."""
        last = self.rows[-1] if self.rows else None
        return {"events": self.events, "validations": len(self.rows),
                "mean": {"normality": _rounded(known_mean(r.normality for r in self.rows)),
                         "paper": _rounded(known_mean(r.paper for r in self.rows))},
                "final": {"normality": _rounded(last.normality if last else None),
                          "paper": _rounded(last.paper if last else None)}}


@dataclass(frozen=True)
class DemoResult:
    """What :func:`run_demo` did.

    Attributes
    ----------
    out:
        The demo's folder.
    summary:
        What ``summary.json`` holds.
    main:
        The main run; ``others``: the scenario's other runs, by name.
    elapsed:
        Wall-clock seconds of each phase (``simulate``, ``replay``, ``outputs``) and in all
        (``total``): printed, never written into a file (they differ from run to run).
    """

    out: Path
    summary: dict[str, Any]
    main: RunResult
    others: dict[str, RunResult] = field(default_factory=dict)
    elapsed: dict[str, float] = field(default_factory=dict)


def check_seed(seed: object) -> int:
    """``--seed``, if it is an integer from 0 to 2**63 - 1, else an
    :class:`~kb_expect.errors.InputError` naming the option.

    >>> check_seed(7)
    7
    >>> check_seed(-1)
    Traceback (most recent call last):
    ...
    kb_expect.errors.InputError: --seed: must be an integer from 0 to 2**63 - 1, got -1
    """
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2 ** 63:
        raise InputError(f"must be an integer from 0 to 2**63 - 1, got {seed!r}",
                         field="--seed")
    return seed


def _rounded(value: float | None) -> float | None:
    return None if value is None else round(float(value), DIGITS)


def _value_at(rows: Sequence[Row], t: float, key: Callable[[Row], float | None]
              ) -> float | None:
    """The value of the last validation at or before ``t`` (``None`` before the first)."""
    value: float | None = None
    for r in rows:
        if r.t > t:
            break
        value = key(r)
    return value


class _Phases:
    """The simulation's progress bar: each simulated run is a share of one bar."""

    def __init__(self, bar: Progress, runs: int) -> None:
        self._bar = bar
        self._share = _SIMULATION_STEPS // max(runs, 1)
        self._base = 0
        self._done = 0

    def callback(self, index: int) -> ProgressCallback:
        base = index * self._share

        def told(fraction: float) -> None:
            if not math.isfinite(fraction):
                return
            step = base + int(min(max(fraction, 0.0), 1.0) * self._share)
            if step > self._done:
                self._bar.update(step - self._done)
                self._done = step

        return told

    def finish(self) -> None:
        if self._done < _SIMULATION_STEPS:
            self._bar.update(_SIMULATION_STEPS - self._done)
            self._done = _SIMULATION_STEPS


def _checked(recording: object, scenario: str, run: str) -> Recording:
    if not isinstance(recording, Recording):
        raise InputError(f"scenario {scenario!r} gave {type(recording).__name__} for its run "
                         f"{run!r}, not a Recording", field="scenario")
    return recording


def _write_recording(recording: Recording, folder: Path) -> tuple[Path, Path]:
    folder.mkdir(parents=True, exist_ok=True)
    return (recording.write_world(folder / "world.yaml"),
            recording.write_events(folder / "events.jsonl"))


def _write_frames(frames: Mapping[str, Any], folder: Path, prefix: str = "") -> list[str]:
    names = []
    for name in sorted(frames):
        if not name or "/" in name or name.startswith("."):
            raise InputError(f"a frame's name must be a plain file name, got {name!r}",
                             field="frames")
        write_png(folder / f"{prefix}{name}.png", frames[name], field=f"frames.{name}")
        names.append(f"{prefix}{name}")
    return names


def _replay(name: str, folder: Path, world: Path, events: Path, period: float,
            paper: Sequence[str], sources: Iterable[str] | None, count: int) -> RunResult:
    """Replay ``events`` on ``world`` as ``kb-expect replay --period`` does, writing its
    lines to ``folder/lines.jsonl``, and keep each validation's :class:`Row`."""
    matcher = paper_matcher(paper)
    rows: list[Row] = []
    with Session(str(world), None if sources is None else list(sources)) as session:
        names = tuple(sorted(s.name for s in session.sources))

        def line(snap: Snapshot) -> str:
            rows.append(Row.of(snap, names, matcher))
            return json_line(snap)

        with (folder / "lines.jsonl").open("w", encoding="utf-8") as stream:
            replay(session, events, period=period, render=line, stream=stream)
    write_csv(folder / "normality.csv", rows, names)
    return RunResult(name, folder, names, tuple(rows), count)


def _clear(out: Path) -> None:
    """Remove what an earlier demo left in ``out`` that this one may not write again (the
    frames and the other runs), so the folder holds one run's files only."""
    for sub in ("frames", "runs"):
        target = out / sub
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target)


def run_demo(scenario: Scenario, out: str | Path, seed: int = 0, *,
             progress: bool | None = None,
             sources: Iterable[str] | None = None) -> DemoResult:
    """Simulate ``scenario`` with ``seed``, replay it, and write SPEC §5's files into ``out``.

    Parameters
    ----------
    scenario:
        The scenario (:class:`~kb_expect.scenarios.base.Scenario`; with
        :class:`WithRuns`, its other runs too).
    out:
        The demo's folder, created if need be; the files it writes are replaced, and
        ``frames/`` and ``runs/`` of an earlier demo removed first.
    seed:
        The simulation's seed (an integer >= 0): the same seed gives the same files.
    progress:
        Draw the simulation's progress bar on standard error: ``None`` (the default) when
        that is a terminal. (Each replay draws its own bar on a terminal, as ``kb-expect
        replay`` does.)
    sources:
        The sources to replay with, by name; ``None`` (the default, and what ``kb-expect
        demo`` uses): every available one, as ``kb-expect replay`` without ``--source``.

    Raises
    ------
    InputError
        A bad ``seed`` or ``out`` (naming ``--seed`` or ``--out``), or files that cannot be
        written.
    MissingExtraError
        The simulation needs PyBullet (extra ``projection``) or the figure matplotlib
        (extra ``plots``) and it is not installed.
    """
    seed = check_seed(seed)
    out = output_folder(check_path_text(out, "--out"), "--out")
    others = tuple(scenario.runs) if isinstance(scenario, WithRuns) else ()
    main_name = str(scenario.main_run) if isinstance(scenario, WithRuns) else "main"
    paper = tuple(scenario.paper)
    period = float(scenario.period)
    chosen = None if sources is None else list(sources)
    clock = time.monotonic()
    elapsed: dict[str, float] = {}
    try:
        _clear(out)
        # 1. simulate
        with Progress(_SIMULATION_STEPS, label=f"simulate {scenario.name}",
                      enabled=progress) as bar:
            phases = _Phases(bar, 1 + len(others))
            recordings = {main_name: _checked(scenario.simulate(seed, phases.callback(0)),
                                              scenario.name, main_name)}
            for i, name in enumerate(others, start=1):
                assert isinstance(scenario, WithRuns)
                recordings[name] = _checked(scenario.simulate_run(name, seed,
                                                                  phases.callback(i)),
                                            scenario.name, name)
            phases.finish()
        elapsed["simulate"] = time.monotonic() - clock
        # 2. write the recordings, 3. replay what was written
        (out / "frames").mkdir(exist_ok=True)
        results: dict[str, RunResult] = {}
        frames: list[str] = []
        for name, rec in recordings.items():
            folder = out if name == main_name else out / "runs" / name
            world, events = _write_recording(rec, folder)
            frames += _write_frames(rec.frames, out / "frames",
                                    "" if name == main_name else f"{name}_")
            results[name] = _replay(name, folder, world, events, period, paper, chosen,
                                    len(rec.events))
        elapsed["replay"] = time.monotonic() - clock - elapsed["simulate"]
        # 4. the figure and the summary
        main = results.pop(main_name)
        moments = dict(recordings[main_name].moments)
        summary = _summary(scenario, seed, period, main, results, moments, sorted(frames),
                           recordings[main_name].facts)
        _draw(out / "figure.png", scenario, main, results, moments)
        (out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False)
                                          + "\n", encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{show_path(out)}: cannot write the demo: {os_problem(exc)}",
                         field="--out") from None
    elapsed["total"] = time.monotonic() - clock
    elapsed["outputs"] = elapsed["total"] - elapsed["simulate"] - elapsed["replay"]
    return DemoResult(out, summary, main, results, elapsed)


def _summary(scenario: Scenario, seed: int, period: float, main: RunResult,
             others: Mapping[str, RunResult], moments: Mapping[str, float],
             frames: list[str], facts: Mapping[str, Any]) -> dict[str, Any]:
    """``summary.json``: SPEC §5's keys first, then what the demo measured."""
    summary: dict[str, Any] = {
        "scenario": scenario.name, "seed": seed, "period": period,
        "sources": list(main.sources), "moments": dict(moments),
        "title": scenario.title, "paper": list(scenario.paper),
        "at_moments": {name: {"normality": _rounded(_value_at(main.rows, t,
                                                              lambda r: r.normality)),
                              "paper": _rounded(_value_at(main.rows, t, lambda r: r.paper))}
                       for name, t in moments.items()},
        **main.figures(),
        "frames": frames,
    }
    if others:
        summary["runs"] = {main.name: main.figures(),
                           **{name: r.figures() for name, r in others.items()}}
    if facts:
        summary["facts"] = dict(facts)
    return summary


def _draw(path: Path, scenario: Scenario, main: RunResult, others: Mapping[str, RunResult],
          moments: Mapping[str, float]) -> None:
    """``figure.png``: the main run's paper curve and root, the other runs' paper curves,
    the main run's moments."""
    curves = []
    if scenario.paper:
        label = "the paper's expectations" + (f" ({main.name})" if others else "")
        curves.append(Curve(label, main.paper_points(), "paper"))
        curves += [Curve(f"the paper's expectations ({name})", r.paper_points(), "run")
                   for name, r in others.items()]
    curves.append(Curve("every source" + (f" ({main.name})" if others else ""),
                        main.root_points(), "all"))
    draw_figure(path, curves, moments, title=scenario.title)
