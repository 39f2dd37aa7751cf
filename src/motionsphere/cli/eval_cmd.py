"""``motionsphere eval``: SHMD and EHMD side by side against ground truth."""

from __future__ import annotations

import argparse
from pathlib import Path

from ._common import fmt, load_capture, print_json, stdout_console
from .edit_cmd import add_edit_arguments, edit_capture


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "eval",
        help="compare SHMD and EHMD: violations, orientation and position error vs ground truth",
        description="Edit the capture and report, side by side for the sensor data (SHMD) and "
        "the edited data (EHMD): lateral swing, relative twist and KUA fraction per segment, "
        "and with --truth the orientation error, the joint position error of forward kinematics "
        "and the pelvis drift of the vector-based position estimator.",
    )
    p.add_argument("input", metavar="INPUT", help="capture to evaluate")
    p.add_argument(
        "--truth", metavar="DIR",
        help="ground truth: folder with gt_skel_gbl_ori.txt/gt_skel_gbl_pos.txt or truth.npz, "
        "or a truth .npz file",
    )
    add_edit_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object (DESIGN §7 keys)")
    p.add_argument("--plot", metavar="FILE", help="write the pelvis trajectory figure (png/svg)")
    p.set_defaults(func=run)


def evaluate(motion, args: argparse.Namespace, constraints=None) -> dict:
    """The eval report (DESIGN §7) for one capture."""
    from .. import io
    from ..metrics import compare_report

    truth = None
    if args.truth:
        truth = io.read_truth(args.truth, skeleton=motion.skeleton)
    result = edit_capture(motion, args, constraints, progress=False)
    report = compare_report(motion, result.motion, truth, constraints)
    report["alpha"] = result.report.alpha
    report["edit"] = result.report.summary()
    return report


def run(args: argparse.Namespace) -> int:
    motion, constraints = load_capture(Path(args.input), args.profile)
    report = evaluate(motion, args, constraints)
    if args.json:
        print_json(report)
    else:
        _print_table(args.input, report)
    return 0


def _print_table(path: str, report: dict) -> None:
    from rich.table import Table

    table = Table(
        title=f"{path}: SHMD → EHMD (α = {report['alpha']:g}), {report['frames']} frames",
        title_justify="left",
    )
    table.add_column("segment")
    table.add_column("lateral swing p95 °", justify="right")
    table.add_column("relative twist p95 °", justify="right")
    table.add_column("KUA", justify="right")
    has_truth = any("orientation_error_deg" in s for s in report["segments"].values())
    if has_truth:
        table.add_column("orientation error median °", justify="right")
        table.add_column("orientation error p95 °", justify="right")

    def arrow(entry, key):
        return f"{fmt(entry['shmd'][key])} → {fmt(entry['ehmd'][key])}"

    for name, s in report["segments"].items():
        kua = s["kua_fraction"]
        kua_cell = "–" if kua["shmd"] is None else (
            f"{100 * kua['shmd']:.1f}% → {100 * kua['ehmd']:.1f}%"
        )
        row = [name, arrow(s["lateral_swing_deg"], "p95"), arrow(s["relative_twist_deg"], "p95"),
               kua_cell]
        if has_truth:
            err = s.get("orientation_error_deg")
            row += [arrow(err, "median"), arrow(err, "p95")] if err else ["", ""]
        table.add_row(*row)
    stdout_console().print(table)
