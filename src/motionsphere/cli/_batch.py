"""Whole datasets in one command: many inputs, a process pool, a progress bar, a summary.

``inspect``, ``edit`` and ``eval`` hand :func:`run_batch` their list of files and a worker — a
module-level function ``worker(path, args) -> dict`` that does the command's work for one file
(picklable, so it runs in a :class:`concurrent.futures.ProcessPoolExecutor` with ``--jobs N``).
A file that fails is reported with a one-line reason and the others go on; the command then
exits with 1.  Bad arguments stay exit code 2 (raised before anything runs).
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import InputError

Worker = Callable[[Path, argparse.Namespace], dict]


def add_batch_arguments(parser: argparse.ArgumentParser) -> None:
    """``--jobs N``: the size of the process pool (1: in this process; 0: one per CPU)."""
    parser.add_argument(
        "-j", "--jobs", type=int, default=1, metavar="N",
        help="process several files in parallel with N worker processes (0 = one per CPU; "
        "default 1)",
    )


def is_batch(patterns: Sequence[str]) -> bool:
    """Several inputs, or a glob: the multi-file behaviour (``-o`` is a directory, JSON keyed
    by file, failures reported per file)."""
    import glob

    return len(patterns) > 1 or any(glob.has_magic(p) for p in patterns)


def job_count(jobs: int) -> int:
    if jobs < 0:
        raise InputError(None, f"--jobs must be 0 (one per CPU) or positive, got {jobs}")
    return jobs or (os.cpu_count() or 1)


@dataclass
class Outcome:
    """What happened to one file."""

    path: Path
    result: dict[str, Any] | None = None
    error: str | None = None
    seconds: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.error is None


def one_line(exc: BaseException) -> str:
    """The error of one file as a single line (InputError and OS errors as the CLI prints them)."""
    if isinstance(exc, InputError):
        text = str(exc)
    elif isinstance(exc, OSError) and exc.strerror:
        text = f"{exc.filename}: {exc.strerror}" if exc.filename else exc.strerror
    else:
        text = f"{type(exc).__name__}: {exc}"
    return " ".join(text.split())


def _call(worker: Worker, path: Path, args: argparse.Namespace) -> Outcome:
    """Run the worker on one file, never raising (runs in the worker process)."""
    t0 = time.perf_counter()
    try:
        result = worker(path, args)
    except Exception as exc:  # one bad file must not stop the others
        return Outcome(path, error=one_line(exc), seconds=time.perf_counter() - t0)
    return Outcome(path, result=result, seconds=time.perf_counter() - t0)


def run_batch(
    paths: Sequence[Path],
    worker: Worker,
    args: argparse.Namespace,
    *,
    jobs: int = 1,
    label: str = "processing",
) -> list[Outcome]:
    """Run ``worker`` on every path (in input order in the result), with a progress bar on
    stderr; ``jobs`` > 1 uses that many worker processes."""
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from ._common import stderr_console

    jobs = min(job_count(jobs), max(1, len(paths)))
    outcomes: dict[int, Outcome] = {}
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
               TimeElapsedColumn(), TextColumn("eta"), TimeRemainingColumn())
    if jobs == 1:
        with Progress(*columns, console=stderr_console()) as bar:
            task = bar.add_task(label, total=len(paths))
            for i, path in enumerate(paths):
                outcomes[i] = _call(worker, path, args)
                bar.advance(task)
    else:
        # Submit everything before the progress bar starts its refresh thread, so the worker
        # processes are forked from a process without it.
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = {pool.submit(_call, worker, path, args): i for i, path in enumerate(paths)}
            with Progress(*columns, console=stderr_console()) as bar:
                task = bar.add_task(f"{label} ({jobs} jobs)", total=len(paths))
                for future in as_completed(futures):
                    i = futures[future]
                    try:
                        outcomes[i] = future.result()
                    except Exception as exc:  # the worker process died (e.g. out of memory)
                        outcomes[i] = Outcome(paths[i], error=one_line(exc))
                    bar.advance(task)
    return [outcomes[i] for i in range(len(paths))]


def report_single(
    path: Path,
    worker: Worker,
    args: argparse.Namespace,
    print_report: Callable[[str, dict[str, Any]], None],
) -> int:
    """One file for ``inspect``/``eval``: errors propagate (exit 2); JSON or the readable table."""
    from ._common import print_json

    report = worker(path, args)
    if args.json:
        print_json(report)
    else:
        print_report(str(path), report)
    return 0


def report_batch(
    paths: Sequence[Path],
    worker: Worker,
    args: argparse.Namespace,
    *,
    label: str,
    title: str,
    columns: Sequence[str],
    cells: Callable[[dict[str, Any]], Sequence[str]],
    print_report: Callable[[str, dict[str, Any]], None] | None = None,
) -> int:
    """The multi-file run of ``inspect``, ``edit`` and ``eval``; returns the exit code.

    Runs ``worker`` on every path (``args.jobs`` processes), then prints either the JSON
    object of :func:`json_object` (``args.json``) or each file's report (``print_report``,
    when given), and the summary table (on stderr beside JSON, so stdout stays one object).
    """
    from ._common import print_json

    outcomes = run_batch(paths, worker, args, jobs=args.jobs, label=label)
    if args.json:
        print_json(json_object(outcomes))
    elif print_report is not None:
        for o in outcomes:
            if o.ok:
                print_report(str(o.path), o.result)
    print_summary(outcomes, title, columns, cells, stderr=args.json)
    return exit_code(outcomes)


def exit_code(outcomes: Sequence[Outcome]) -> int:
    return 0 if all(o.ok for o in outcomes) else 1


def json_object(outcomes: Sequence[Outcome]) -> dict[str, Any]:
    """``{"files": {path: report}, "failed": {path: "one-line error"}}``."""
    return {
        "files": {str(o.path): o.result for o in outcomes if o.ok},
        "failed": {str(o.path): o.error for o in outcomes if not o.ok},
    }


def print_summary(
    outcomes: Sequence[Outcome],
    title: str,
    columns: Sequence[str],
    cells: Callable[[dict[str, Any]], Sequence[str]],
    *,
    stderr: bool = False,
) -> None:
    """The table at the end: one row per file (status, time, the command's cells), then the
    failures with their reasons."""
    from rich.markup import escape
    from rich.table import Table

    from ._common import stderr_console, stdout_console

    ok = sum(o.ok for o in outcomes)
    total_s = sum(o.seconds for o in outcomes)
    table = Table(title=escape(title), title_justify="left")
    table.add_column("file", overflow="fold")
    table.add_column("status")
    for name in columns:
        table.add_column(name, justify="right")
    table.add_column("s", justify="right")
    for o in outcomes:
        if o.ok:
            table.add_row(escape(str(o.path)), "[green]ok[/]", *map(escape, cells(o.result)),
                          f"{o.seconds:.2f}")
        else:
            table.add_row(escape(str(o.path)), "[red]failed[/]", *([""] * len(columns)),
                          f"{o.seconds:.2f}")
    console = stderr_console() if stderr else stdout_console()
    console.print(table)
    for o in outcomes:
        if not o.ok:
            console.print(f"[red]failed[/] {escape(str(o.path))}: {escape(o.error or '')}",
                          soft_wrap=True)
    console.print(f"{ok} of {len(outcomes)} files done, {len(outcomes) - ok} failed "
                  f"({total_s:.1f} s of work)", soft_wrap=True)
