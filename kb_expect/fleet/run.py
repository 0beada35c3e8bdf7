"""``kb-expect batch check|replay`` as a library function: many inputs, one line each.

:func:`run_batch` gathers the inputs (:func:`kb_expect.fleet.inputs.gather`), hands one
:class:`~kb_expect.fleet.batch.Job` per input to an executor (``process`` or ``ray``:
:func:`make_executor`), and writes each result line
(:func:`kb_expect.fleet.batch.run_job`) **in input order**, each as soon as it and every
earlier one are done, whatever finished first: the output of a batch is the same bytes for
any executor and any number of workers.

Where the lines go
------------------
* Without ``out``: one JSON line per input on standard output (a pipe's reader gets them
  as they come), nothing else.
* With ``out`` (a folder, created if need be): ``results.jsonl`` (the lines, nothing on
  standard output), then, once every input is done, ``summary.csv`` (least normal first:
  :mod:`kb_expect.fleet.summary`) and ``distribution.png``.

Each failed input's error is also printed on standard error as ``error: <what>`` (after
the progress bar is erased, when one is drawn: on a terminal). The exit status is 2 if any
input of the results failed, else 0.

Resuming
--------
``resume`` (``--resume DIR``) continues a batch whose ``DIR/results.jsonl`` a kill or a
crash cut short: the inputs whose ids are in it are skipped, the others are run and their
lines appended, still in input order. A last line without its line break (the process was
killed while writing it) is dropped from the file and its input run again. Since a run
writes its lines in input order, the file it leaves is a prefix of the uninterrupted run's,
and the resumed file is then, byte for byte, the file of one uninterrupted run.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TextIO

from kb_expect.base.checks import check_int
from kb_expect.base.files import os_problem, output_folder, write_all
from kb_expect.errors import InputError
from kb_expect.fleet.batch import Job, check_kind, run_job
from kb_expect.fleet.executor import Executor, Failed, check_executor, in_order
from kb_expect.fleet.inputs import BatchInput, gather
from kb_expect.runtime.progress import Progress
from kb_expect.tree.display import dumps

__all__ = ["run_batch", "make_executor", "read_results", "RESULTS", "SUMMARY", "PLOT"]

RESULTS = "results.jsonl"
SUMMARY = "summary.csv"
PLOT = "distribution.png"


def make_executor(name: str, *, jobs: int = 1, address: str | None = None) -> Executor:
    """The executor ``--executor name`` asks for, with ``--jobs`` and ``--address``.

    ``jobs`` is the number of worker processes of the process pool, and the number of
    processors of a local Ray (with an ``address``, the cluster decides: every processor
    it has may be used). An ``address`` is refused with the process executor, which has no
    cluster to join.

    >>> make_executor("threads")
    Traceback (most recent call last):
    ...
    kb_expect.errors.InputError: --executor: must be one of process, ray, got 'threads'
    """
    check_executor(name, address)
    check_int(jobs, "--jobs", minimum=1)
    if name == "process":
        from kb_expect.fleet.process import ProcessExecutor

        return ProcessExecutor(jobs)
    from kb_expect.fleet.ray_executor import RayExecutor

    return RayExecutor(jobs, address=address)


def read_results(path: Path, *, key: str = "id", command: str = "kb-expect batch",
                 check: Callable[[int, dict[str, Any]], None] | None = None
                 ) -> list[dict[str, Any]]:
    """The complete lines of a file of JSON lines that a kill may have cut short, such as
    ``results.jsonl``; a last line without its line break (cut while being written) is cut
    off the file, for its input to be run again (see the module docstring).

    ``key`` is the field every line of ``command`` has; a complete line that is no JSON
    object with a string ``key`` is an :class:`InputError` naming the file and line: the
    file is not ``command``'s output. ``check(number, line)``, if given, is called on each
    complete line (numbered from 1) and may raise an :class:`InputError` to refuse it. The
    file is cut only once every complete line passed, so a file given by mistake is left
    as it was. A missing file has no lines. ``kb-expect project --resume``
    (:mod:`kb_expect.sources.projection.command`) reads its output with this too.

    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "results.jsonl"
    >>> _ = path.write_bytes(b'{"id": "a"}\\n{"id": "b"}\\n{"id": "c", "fin')
    >>> read_results(path)
    [{'id': 'a'}, {'id': 'b'}]
    >>> path.read_bytes()  # the torn line is gone, its input is run again
    b'{"id": "a"}\\n{"id": "b"}\\n'
    >>> try:  # a batch's file is no output of kb-expect project
    ...     read_results(path, key="world", command="kb-expect project")
    ... except InputError as exc:
    ...     print(f"line {exc.line}: {exc.message}")
    line 1: is not a line of kb-expect project (a JSON object with the field 'world')
    """
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return []
    except OSError as exc:
        raise InputError(os_problem(exc), file=str(path)) from None
    end = data.rfind(b"\n") + 1
    lines: list[dict[str, Any]] = []
    for number, raw in enumerate(data[:end].splitlines(), 1):
        try:
            line = json.loads(raw)
        except (json.JSONDecodeError, UnicodeDecodeError):
            line = None
        if not isinstance(line, dict) or not isinstance(line.get(key), str):
            raise InputError(f"is not a line of {command} (a JSON object with the field {key!r})",
                             file=str(path), line=number)
        if check is not None:
            check(number, line)
        lines.append(line)
    if end < len(data):  # cut short while being written: that input is run again
        try:
            with path.open("r+b") as f:
                f.truncate(end)
        except OSError as exc:
            raise InputError(f"cannot be cut to its complete lines: {os_problem(exc)}",
                             file=str(path)) from None
    return lines


def _folder(out: str | os.PathLike[str] | None,
            resume: str | os.PathLike[str] | None) -> Path | None:
    if resume is not None and out is not None and Path(out) != Path(resume):
        raise InputError(f"--resume writes into its own folder; --out {out} names another",
                         field="--out")
    if resume is not None:
        folder = Path(resume)
        if not (folder / RESULTS).is_file():
            raise InputError(f"{folder}: holds no {RESULTS} to resume", field="--resume")
        return folder
    if out is None:
        return None
    folder = Path(out)
    output_folder(folder, "--out")
    return folder


def run_batch(kind: str, inputs: Sequence[str], *, executor: str = "process",
              jobs: int = 1, address: str | None = None,
              out: str | os.PathLike[str] | None = None,
              resume: str | os.PathLike[str] | None = None,
              sources: Sequence[str] | None = None, period: float = 0.0,
              mesh_roots: Sequence[str] = (), topics: str | None = None,
              stdout: TextIO | None = None, stderr: TextIO | None = None,
              progress: bool | None = None) -> int:
    """Check or replay every input; return the exit status (0, or 2 if any input failed).

    Parameters
    ----------
    kind:
        ``"check"`` or ``"replay"``.
    inputs:
        Folders, globs, manifests and world files (:mod:`kb_expect.fleet.inputs`).
    executor, jobs, address:
        Where the work runs (:func:`make_executor`).
    out:
        The folder of ``results.jsonl``, ``summary.csv`` and ``distribution.png``
        (default: the lines on standard output only).
    resume:
        A folder of an interrupted batch to continue (see the module docstring).
    sources:
        The knowledge sources by name (default: every available one).
    period:
        ``--period`` of the replays (:mod:`kb_expect.runtime.replay`).
    mesh_roots:
        More folders mesh files may come from.
    topics:
        The topic map file of every bag input without one of its own (``--topics``).
    stdout, stderr:
        Where the lines and the errors go (default: the process's).
    progress:
        Draw a progress bar on ``stderr``: ``None`` (the default) if it is a terminal.
    """
    from kb_expect.runtime.replay import check_period

    check_kind(kind, "COMMAND")
    period = check_period(period)
    items = gather(list(inputs), replay=kind == "replay", topics=topics)
    pool = make_executor(executor, jobs=jobs, address=address)  # checks the options
    folder = _folder(out, resume)
    stdout = sys.stdout if stdout is None else stdout
    stderr = sys.stderr if stderr is None else stderr
    done_lines = read_results(folder / RESULTS) if resume is not None and folder else []
    done_ids = {line["id"] for line in done_lines}
    todo: list[BatchInput] = [i for i in items if i.id not in done_ids]
    names = tuple(sources) if sources else None
    work = [Job(kind, i, names, period, tuple(mesh_roots)) for i in todo]
    lines = list(done_lines)
    fd: int | None = None
    if folder is not None:
        flags = os.O_WRONLY | os.O_CREAT | (os.O_APPEND if resume is not None else os.O_TRUNC)
        try:
            fd = os.open(folder / RESULTS, flags, 0o644)
        except OSError as exc:
            raise InputError(f"{folder / RESULTS}: cannot be written: {os_problem(exc)}",
                             field="--out") from None
    try:
        with pool, Progress(len(work), stream=stderr, enabled=progress,
                            label=f"batch {kind}", leave=False) as bar:
            outcomes = in_order(pool.run(run_job, work) if work else iter(()),
                                done=lambda _: bar.update())
            for outcome in outcomes:
                item = todo[outcome.index]
                if isinstance(outcome, Failed):  # the worker was lost, or a bug
                    line = {**item.to_dict(), "error": f"{item.world}: {outcome.error}"}
                else:
                    line = outcome.value
                lines.append(line)
                if "error" in line:  # under a bar, once the bar is erased
                    bar.message(f"error: {line['error']}")
                text = dumps(line) + "\n"
                if fd is not None:
                    write_all(fd, text.encode("utf-8"))
                else:
                    stdout.write(text)
                    stdout.flush()
    finally:
        if fd is not None:
            os.close(fd)
    if folder is not None:
        _outputs(folder, lines, kind)
    return 2 if any("error" in line for line in lines) else 0


def _outputs(folder: Path, lines: list[dict[str, Any]], kind: str) -> None:
    from kb_expect.fleet.summary import plot_distribution, write_summary

    try:
        with (folder / SUMMARY).open("w", encoding="utf-8", newline="") as f:
            write_summary(f, lines)
        plot_distribution(folder / PLOT, lines, title=f"batch {kind}")
    except OSError as exc:
        raise InputError(f"{folder}: cannot write the summary: {os_problem(exc)}",
                         field="--out") from None
