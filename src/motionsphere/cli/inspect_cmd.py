"""``motionsphere inspect``: what a capture looks like as it is, per segment."""

from __future__ import annotations

import argparse
from pathlib import Path

from ._batch import add_batch_arguments, is_batch
from ._common import add_profile_argument, expand_inputs, fmt, load_capture


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "inspect",
        help="per-segment lateral swing, twist, flexion, KUA fraction and missing frames",
        description="Describe a capture as it is: for every segment the lateral swing, relative "
        "twist and flexion (degrees: median, p95, max of absolute values), the fraction of frames "
        "in the kinematically unconstrained area (KUA) and the missing frames. INPUT is a "
        "TotalCapture .sensors file (calibration found beside it), .npz, .csv or .bvh. "
        "Several INPUTs or globs (quoted: \"captures/**/*.sensors\") inspect a whole dataset: "
        "--jobs N in parallel, a progress bar, a summary table; a file that fails is reported "
        "and the others go on (exit code 1).",
    )
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="capture file(s) or glob(s)")
    p.add_argument("--json", action="store_true", help="print one JSON object (DESIGN §7 keys); "
                   'several files: {"files": {path: report}, "failed": {path: error}}')
    add_profile_argument(p)
    add_batch_arguments(p)
    p.set_defaults(func=run)


def inspect_file(path: Path, args: argparse.Namespace) -> dict:
    """The ``inspect`` report of one file (the batch worker)."""
    from ..metrics import inspect_report

    motion, constraints = load_capture(path, args.profile)
    return inspect_report(motion, constraints)


def run(args: argparse.Namespace) -> int:
    from . import _batch

    paths = expand_inputs(args.inputs)
    if not is_batch(args.inputs):
        return _batch.report_single(paths[0], inspect_file, args, _print_table)
    return _batch.report_batch(
        paths, inspect_file, args, label="inspecting", title="inspect",
        columns=("frames", "knee/elbow lateral swing p95 ° (worst)", "missing"),
        cells=_summary_cells, print_report=_print_table,
    )


def _summary_cells(report: dict) -> list[str]:
    from ..skeleton import LIMB_PAIRS

    hinges = {child for _parent, child in LIMB_PAIRS}
    segs = report["segments"]
    p95 = [s["lateral_swing_deg"]["p95"] for name, s in segs.items()
           if name in hinges and s["lateral_swing_deg"]["p95"] is not None]
    return [str(report["frames"]), fmt(max(p95) if p95 else None),
            str(sum(s["missing_frames"] for s in segs.values()))]


def _print_table(path: str, report: dict) -> None:
    from rich.table import Table

    from ._common import stdout_console

    table = Table(
        title=f"{path}: {report['frames']} frames, {report['fps']:g} Hz "
        f"({report['duration_s']:.1f} s)",
        title_justify="left",
    )
    table.add_column("segment")
    for label in ("lateral swing °", "relative twist °", "flexion °"):
        table.add_column(label + "\nmedian / p95 / max", justify="right")
    table.add_column("KUA", justify="right")
    table.add_column("missing", justify="right")
    for name, s in report["segments"].items():
        cells = [
            f"{fmt(s[k]['median'])} / {fmt(s[k]['p95'])} / {fmt(s[k]['max'])}"
            for k in ("lateral_swing_deg", "relative_twist_deg", "flexion_deg")
        ]
        kua = s["kua_fraction"]
        table.add_row(
            name, *cells, "–" if kua is None else f"{100 * kua:.1f}%", str(s["missing_frames"])
        )
    stdout_console().print(table)
