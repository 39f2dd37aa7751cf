"""``motionsphere eval``: SHMD and EHMD side by side against ground truth."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import InputError
from ._batch import add_batch_arguments, is_batch
from ._common import expand_inputs, fmt, load_capture, stdout_console
from .edit_cmd import add_edit_arguments, edit_capture

#: ``--truth`` value meaning "each capture's ground truth is in the capture's own folder".
TRUTH_BESIDE = "beside"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "eval",
        help="compare SHMD and EHMD: violations, orientation and position error vs ground truth",
        description="Edit the capture and report, side by side for the sensor data (SHMD) and "
        "the edited data (EHMD): lateral swing, relative twist and KUA fraction per segment, "
        "and with --truth the orientation error, the joint position error of forward kinematics "
        "and the pelvis drift of the vector-based position estimator. Several INPUTs or globs "
        "(quoted: \"captures/**/*.sensors\") evaluate a whole dataset: --jobs N in parallel, a "
        "progress bar, a summary table; a file that fails is reported and the others go on "
        "(exit code 1).",
    )
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="capture(s) to evaluate, or globs")
    p.add_argument(
        "--truth", metavar="DIR",
        help="ground truth: folder with gt_skel_gbl_ori.txt/gt_skel_gbl_pos.txt or truth.npz, "
        f"or a truth .npz file; '{TRUTH_BESIDE}': each capture's own folder (for datasets)",
    )
    add_edit_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object (DESIGN §7 keys); "
                   'several files: {"files": {path: report}, "failed": {path: error}}')
    p.add_argument("--plot", metavar="FILE", help="write the pelvis trajectory figure (png/svg)")
    add_batch_arguments(p)
    p.set_defaults(func=run)


def evaluate(motion, args: argparse.Namespace, constraints=None) -> dict:
    """The eval report (DESIGN §7) for one capture."""
    from .. import io
    from ..metrics import compare_report, position_report

    truth = None
    if args.truth:
        truth = io.read_truth(args.truth, skeleton=motion.skeleton)
    elif args.plot:
        raise InputError(None, "--plot needs --truth (it compares with the true trajectory)")
    result = edit_capture(motion, args, constraints, progress=False)
    positions = position_report(motion, result.motion, truth) if truth is not None else None
    report = compare_report(motion, result.motion, truth, constraints, positions=positions)
    report["alpha"] = result.report.alpha
    report["edit"] = result.report.summary()
    if result.full_edit is not None:  # --keyframes: measure what interpolation costs
        from ..keyframes import keyframe_artifacts

        report["keyframes"] = {
            **result.report.keyframes,
            "artifacts": keyframe_artifacts(result.motion, result.full_edit, truth),
        }
    if args.plot and positions is not None:
        plot_trajectories(positions, result.report.alpha, motion.fps, args.plot)
    return report


def plot_trajectories(positions, alpha: float, fps: float, path) -> None:
    """The paper's Fig. 9 from a :class:`~motionsphere.metrics.PositionComparison`."""
    from ..viz.trajectory import plot_pelvis_trajectories

    plot_pelvis_trajectories(
        positions.truth_root,
        {"SHMD": positions.roots["shmd"], f"EHMD (α = {alpha:g})": positions.roots["ehmd"],
         "truth orientations": positions.roots["truth_orientations"]},
        path, fps=fps,
    )


def evaluate_file(path: Path, args: argparse.Namespace) -> dict:
    """The eval report of one capture file (the batch worker); ``--truth beside`` resolves to
    the capture's folder."""
    if args.truth == TRUTH_BESIDE:
        args = argparse.Namespace(**{**vars(args), "truth": str(path.parent)})
    motion, constraints = load_capture(path, args.profile)
    return evaluate(motion, args, constraints)


def run(args: argparse.Namespace) -> int:
    from . import _batch

    paths = expand_inputs(args.inputs)
    if not is_batch(args.inputs):
        return _batch.report_single(paths[0], evaluate_file, args, print_table)
    if args.plot:
        raise InputError(None, "--plot takes one INPUT")
    return _batch.report_batch(
        paths, evaluate_file, args, label="evaluating", title="eval",
        columns=("frames", "knee/elbow lateral swing p95 ° (worst) SHMD → EHMD",
                 "knee/elbow orientation error median ° (mean) SHMD → EHMD"),
        cells=_summary_cells, print_report=print_table,
    )


def _summary_cells(report: dict) -> list[str]:
    from ..skeleton import LIMB_PAIRS

    hinges = {child for _parent, child in LIMB_PAIRS}
    segs = [s for name, s in report["segments"].items() if name in hinges]

    def values(key: str, side: str, stat: str) -> list[float]:
        return [s[key][side][stat] for s in segs if key in s and s[key][side][stat] is not None]

    def worst(key: str, side: str, stat: str) -> float | None:
        vals = values(key, side, stat)
        return max(vals) if vals else None

    def mean(key: str, side: str, stat: str) -> float | None:
        vals = values(key, side, stat)
        return sum(vals) / len(vals) if vals else None

    err = (f"{fmt(mean('orientation_error_deg', 'shmd', 'median'))} → "
           f"{fmt(mean('orientation_error_deg', 'ehmd', 'median'))}")
    return [str(report["frames"]),
            f"{fmt(worst('lateral_swing_deg', 'shmd', 'p95'))} → "
            f"{fmt(worst('lateral_swing_deg', 'ehmd', 'p95'))}",
            err if any("orientation_error_deg" in s for s in segs) else "–"]


def print_table(path: str, report: dict) -> None:
    from rich.table import Table

    table = Table(
        title=f"{path}: SHMD → EHMD (α = {report['alpha']:g}), {report['frames']} frames",
        title_justify="left",
    )
    table.add_column("segment", no_wrap=True)
    table.add_column("lateral swing\np95 °", justify="right", no_wrap=True)
    table.add_column("relative twist\np95 °", justify="right", no_wrap=True)
    table.add_column("KUA", justify="right", no_wrap=True)
    has_truth = any("orientation_error_deg" in s for s in report["segments"].values())
    if has_truth:
        table.add_column("orientation error\nmedian °", justify="right", no_wrap=True)
        table.add_column("orientation error\np95 °", justify="right", no_wrap=True)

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
