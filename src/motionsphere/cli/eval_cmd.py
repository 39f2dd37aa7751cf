"""``motionsphere eval``: SHMD and EHMD side by side against ground truth."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import InputError
from ._batch import add_batch_arguments, is_batch
from ._common import expand_inputs, fmt, load_capture, stderr_console, without_write_back
from .edit_cmd import add_edit_arguments, edit_capture, edit_summary, fit_capture

#: ``--truth`` value meaning "each capture's ground truth is in the capture's own folder".
TRUTH_BESIDE = "beside"

#: Longest capture (frames) whose α sweep and position estimates run in a second process.
#: That process's own arrays and the pages the two stop sharing add about 2.4 KB a frame to
#: the memory of the two together (measured: 87 MiB on a 10-minute 60 Hz walk, 457 MiB on a
#: 60-minute one), which a longer capture would carry past 150 MiB + 2x its input files.
SECOND_PROCESS_MAX_FRAMES = 40_000


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "eval",
        help="compare SHMD and EHMD: violations, orientation and position error vs ground truth",
        description="Edit the capture and report, side by side for the sensor data (SHMD) and "
        "the edited data (EHMD): lateral swing, relative twist, flexion and KUA fraction per "
        "segment, and what the edit did per limb (including how far it moved the ankles and "
        "wrists relative to the hips and shoulders). With --truth also: the orientation error "
        "per segment, the knee and elbow joint angle and flexion errors, the joint position "
        "error of forward kinematics, the pelvis drift of the vector-based position estimator "
        "(also per metre of path, with the truth's own orientations, and for an ideal anchor on "
        "the lower true ankle) and that drift at alpha 0, 0.25, 0.5, 0.75 and 1; a warning when "
        "the truth does not look like this capture's. Several INPUTs or globs "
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
    p.add_argument("--json", action="store_true",
                   help="print the report as one JSON object (the figures of the text report); "
                   'several files: {"files": {path: report}, "failed": {path: error}}')
    p.add_argument("--plot", metavar="FILE", help="write the pelvis trajectory figure (png/svg)")
    add_batch_arguments(p)
    p.set_defaults(func=run)


def evaluate(motion, args: argparse.Namespace, constraints=None, path=None) -> dict:
    """The eval report for one capture (the ``eval --json`` object; ``path`` names it in
    errors).

    Beside :func:`~motionsphere.metrics.compare_report`'s keys: ``alpha``; ``edit`` (the
    edit's report, each pair with its ``distal_displacement_cm``); with --keyframes
    ``keyframes`` (the selection and its interpolation ``artifacts``); with a truth that has
    root positions ``alpha_sweep`` (EHMD pelvis drift at every α of
    :data:`~motionsphere.metrics.SWEEP_ALPHAS`, per-frame edit, otherwise the same options).
    With a truth that has root positions, one job (``--jobs 1``) and at most
    :data:`SECOND_PROCESS_MAX_FRAMES` frames, a second process (:mod:`._background`, where
    there is a second CPU and the memory for it) fits the skeleton to the truth and makes the
    SHMD and truth-orientation position estimates, then the α sweep, while this one computes
    the segment statistics and errors, then the EHMD estimate and the joint position errors;
    the same results either way.
    """
    from .. import io
    from ..kinematics import skeleton_from_truth, support_segments
    from ..metrics import (
        SWEEP_ALPHAS,
        alpha_sweep,
        compare_report,
        compared_part,
        estimate_from_truth_start,
        estimated_drift,
        position_report,
    )
    from . import _background

    truth = None
    if args.truth:
        truth = without_write_back(io.read_truth(args.truth, skeleton=motion.skeleton))
    elif args.plot:
        raise InputError(None, "--plot needs --truth (it compares with the true trajectory)")
    # SHMD and EHMD are both judged in the hinges the edit uses (--estimate-axes: the data's)
    motion, constraints, hinges = fit_capture(motion, args, constraints, path, written=False)
    result = edit_capture(motion, args, constraints, progress=False, hinges=hinges)
    background = None
    if truth is not None and truth.motion.root_positions is not None:
        truth_root = truth.motion.root_positions
        per_frame = argparse.Namespace(**{**vars(args), "keyframes": None})
        # the sweep's estimates read the legs only: the arm pairs' edits would change nothing
        legs = support_segments(motion.skeleton)
        leg_pairs = [(p, c) for p, c in motion.skeleton.limb_pairs
                     if {motion.skeleton.index(p), motion.skeleton.index(c)} & legs]

        def edit_at(alpha: float):
            # the EHMD's own α (without --keyframes: the same edit) reuses the EHMD estimate
            if alpha == result.report.alpha and result.full_edit is None:
                return result.motion
            per_frame.alpha = alpha
            return edit_capture(motion, per_frame, constraints, progress=False,
                                pairs=leg_pairs).motion

        def work():
            fitted = skeleton_from_truth(truth, motion.skeleton)
            yield fitted, {key: compared_part(estimate_from_truth_start(m, fitted, truth_root))
                           for key, m in (("shmd", motion), ("truth_orientations", truth.motion))}
            # each other α: one per-frame edit and one position estimate
            yield {a: estimated_drift(edit_at(a), fitted, truth_root) for a in SWEEP_ALPHAS
                   if not (a == result.report.alpha and result.full_edit is None)}

        background = _background.start(
            work, parallel=getattr(args, "jobs", 1) == 1
            and motion.n_frames <= SECOND_PROCESS_MAX_FRAMES)
        if not background.forked:
            background = None  # no second process: everything here, in the plain order
    positions = None

    def position_comparison():
        # with a second process: asked for last, after the rest of the report (it has made
        # the fitted skeleton and two of the estimates meanwhile)
        nonlocal positions
        fitted, estimates = background.next()
        positions = position_report(motion, result.motion, truth, fitted, estimates)
        return positions

    if background is not None:
        wanted = position_comparison
    elif truth is not None:  # first, so its temporaries are gone before the report's are made
        wanted = positions = position_report(motion, result.motion, truth)
    else:
        wanted = None
    report = compare_report(motion, result.motion, truth, constraints, positions=wanted)
    if report.get("truth_mismatch"):
        stderr_console().print(
            f"warning: --truth {args.truth} does not look like this capture's ground truth: "
            f"{report['truth_mismatch']}", soft_wrap=True, markup=False,
        )
    report["alpha"] = result.report.alpha
    edit = edit_summary(motion, result)
    edit.pop("keyframes", None)  # reported once, as the top-level "keyframes"
    report["edit"] = edit
    report["hinge_fit"] = hinges["fit"]
    if result.full_edit is not None:  # --keyframes: measure what interpolation costs
        from ..keyframes import keyframe_artifacts

        artifacts = keyframe_artifacts(result.motion, result.full_edit, truth)
        artifacts.pop("keyframes", None)  # not recorded there; the selection holds them
        report["keyframes"] = {**result.report.keyframes, "artifacts": artifacts}
    if truth is not None and truth.motion.root_positions is not None:
        measured = background.next() if background is not None else None
        report["alpha_sweep"] = alpha_sweep(positions, edit_at, measured=measured)
    if args.plot and positions is not None:
        plot_trajectories(positions, result.report.alpha, motion.fps, args.plot)
        stderr_console().print(f"wrote the pelvis trajectory figure {args.plot}",
                               soft_wrap=True, markup=False)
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
    motion, constraints = load_capture(path, args.profile, args.fps)
    motion = without_write_back(motion)  # the reader's copy is freed here, before the truth is read
    return evaluate(motion, args, constraints, path)


def run(args: argparse.Namespace) -> int:
    from . import _batch

    paths = expand_inputs(args.inputs)
    if not is_batch(args.inputs):
        return _batch.report_single(paths[0], evaluate_file, args, print_table)
    if args.plot:
        raise InputError(None, "--plot takes one INPUT")
    return _batch.report_batch(
        paths, evaluate_file, args, label="evaluating",
        title="eval, SHMD → EHMD (knees and elbows: the worst, or the mean of their medians)",
        columns=("frames", "lateral swing\np95 ° (worst)", "orientation error\nmedian ° (mean)",
                 "joint angle error\nmedian ° (mean)", "pelvis drift\nmean cm"),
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

    def arrow(key: str) -> str:
        if not any(key in s for s in segs):
            return "–"
        return f"{fmt(mean(key, 'shmd', 'median'))} → {fmt(mean(key, 'ehmd', 'median'))}"

    drift = report.get("pelvis_drift_cm")
    return [str(report["frames"]),
            f"{fmt(worst('lateral_swing_deg', 'shmd', 'p95'))} → "
            f"{fmt(worst('lateral_swing_deg', 'ehmd', 'p95'))}",
            arrow("orientation_error_deg"), arrow("joint_angle_error_deg"),
            f"{fmt(drift['shmd']['mean'])} → {fmt(drift['ehmd']['mean'])}" if drift else "–"]


def print_table(path: str, report: dict) -> None:
    """The readable eval report: every figure of :func:`evaluate`'s JSON, labelled."""
    from . import _report as r

    r.print_lines([f"{path}: SHMD → EHMD · " + r.line(
        (r.label("frames"), r.number(report["frames"])),
        (r.label("fps"), r.number(report["fps"], "fps")),
        (r.label("alpha"), r.number(report["alpha"], "alpha")))])
    if "truth_mismatch" in report:
        r.print_lines([f"{r.label('truth_mismatch')}: {report['truth_mismatch'] or 'none'}"])
    segments = report["segments"]
    angles = ("lateral_swing_deg", "relative_twist_deg", "flexion_deg")
    out = r.console()
    t = r.table("per segment, SHMD and EHMD",
                [r.label("segments"), "data", *(r.header(k, r.STATS) for k in angles),
                 r.label("kua_fraction"), "missing\nframes"], label_columns=2)
    for name, s in segments.items():
        for src in r.SOURCES:
            t.add_row(name, r.label(src), *(r.joined(s[k][src], r.STATS) for k in angles),
                      r.number(s["kua_fraction"][src], "kua_fraction"),
                      r.number(s["missing_frames"]) if src == "shmd" else "",
                      end_section=src == r.SOURCES[-1])
    out.print(t)
    if any("orientation_error_deg" in s for s in segments.values()):
        _print_truth_errors(segments)
    if "joint_position_error_cm" in report:
        _print_positions(report)
    if "alpha_sweep" in report:
        _print_alpha_sweep(report["alpha_sweep"])
    if "hinge_fit" in report:
        r.print_hinge_fit(report["hinge_fit"], {})
    if "edit" in report:
        r.print_edit(report["edit"])
    if "keyframes" in report:
        r.print_keyframes(report["keyframes"])
        _print_artifacts(report["keyframes"]["artifacts"])


def _print_truth_errors(segments: dict) -> None:
    from . import _report as r

    t = r.table("errors against the truth, SHMD and EHMD",
                [r.label("segments"), "data", r.header("orientation_error_deg", r.STATS),
                 r.header("joint_angle_error_deg", r.STATS),
                 r.header("flexion_error_deg", ("rmse",))], label_columns=2)
    for name, s in segments.items():
        if "orientation_error_deg" not in s:
            continue
        for src in r.SOURCES:
            joint = s.get("joint_angle_error_deg")
            flexion = s.get("flexion_error_deg")
            t.add_row(name, r.label(src), r.joined(s["orientation_error_deg"][src], r.STATS),
                      r.joined(joint[src], r.STATS) if joint else "",
                      r.joined(flexion[src], ("rmse",)) if flexion else "",
                      end_section=src == r.SOURCES[-1])
    r.console().print(t)


def _print_positions(report: dict) -> None:
    from . import _report as r

    joint = report["joint_position_error_cm"]
    feet = report.get("foot_position_rmse_cm", {})
    t = r.table("positions", ["data", r.header("joint_position_error_cm", r.STATS),
                              r.header("foot_position_rmse_cm", ("right", "left"))])
    for src in dict.fromkeys([*joint, *feet]):
        t.add_row(r.label(src), r.joined(joint[src], r.STATS) if src in joint else "",
                  r.joined(feet[src], ("right", "left")) if src in feet else "")
    r.console().print(t)
    drifts = [k for k in ("pelvis_drift_cm", "pelvis_drift_3d_cm") if k in report]
    if not drifts:
        return
    t = r.table("pelvis drift (start position and heading aligned)",
                ["data", "drift", *(r.label(k) for k in r.DRIFT)], label_columns=2)
    sources = dict.fromkeys(src for k in drifts for src in report[k])
    for src in sources:
        for k in drifts:
            if src in report[k]:
                d = report[k][src]
                t.add_row(r.label(src), r.label(k), *(r.number(d[s], s) for s in r.DRIFT),
                          end_section=k == drifts[-1])
    r.console().print(t)


def _print_alpha_sweep(sweep: dict) -> None:
    from . import _report as r

    t = r.table(f"{r.label('alpha_sweep')}: EHMD, per-frame edit",
                [r.label("alpha"), r.header("pelvis_drift_cm", r.DRIFT)])
    for alpha, d in sweep["pelvis_drift_cm"].items():
        t.add_row(alpha, r.joined(d, r.DRIFT))
    r.console().print(t)
    r.print_lines([f"{r.label('alpha_sweep')}: {r.label('best_alpha')} "
                   f"{r.number(sweep['best_alpha'], 'best_alpha')} (smallest mean drift)"])


def _print_artifacts(artifacts: dict) -> None:
    from . import _report as r

    keys = ("vs_full_edit_deg", "vs_truth_deg", "full_edit_vs_truth_deg")
    t = r.table(f"{r.label('keyframes')}: interpolation {r.label('artifacts')} · "
                f"{r.label('frames')} {artifacts['frames']}",
                [r.label("segments"), *(r.header(k, r.STATS) for k in keys)])
    rows = {**artifacts["segments"], "overall": artifacts["overall"]}
    for name, s in rows.items():
        t.add_row(name, *(r.joined(s[k], r.STATS) for k in keys),
                  end_section=name == list(artifacts["segments"])[-1])
    r.console().print(t)
