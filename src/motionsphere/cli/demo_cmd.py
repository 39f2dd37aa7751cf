"""``motionsphere demo``: the main job on the built-in sample, end to end.

Synthesize a walk with ground truth (TotalCapture layout), read it back through the real
reader, edit it, compare SHMD and EHMD against the truth, and write the edited capture, the
pelvis trajectory figure (paper Fig. 9) and a Motion-sphere figure into the output folder.
"""

from __future__ import annotations

import argparse
from pathlib import Path

TRAJECTORY_PNG = "pelvis_trajectory.png"
SPHERE_PNG = "sphere_right_lower_leg.png"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="synthesize a walk, edit it, compare with ground truth, write figures",
        description="Run the main job on a built-in synthetic sample: a walk with ground truth "
        "is written in the TotalCapture layout, read back, edited (α = 1), evaluated against "
        "the truth (SHMD vs EHMD table), and the edited capture, the pelvis trajectory plot "
        "and a Motion-sphere figure are written to the output folder. The report goes to "
        "stdout, progress to stderr. An earlier demo in the folder is not replaced unless "
        "--force is given.",
    )
    p.add_argument("-o", "--output", default="demo-output", metavar="DIR",
                   help="output folder (default: demo-output)")
    p.add_argument("--motion", choices=("walk", "rom", "mixed"), default="walk")
    p.add_argument("--seconds", type=float, default=30.0, help="length of the sample")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--alpha", type=float, default=1.0, help="edit parameter α (default 1)")
    p.add_argument("--force", action="store_true",
                   help="overwrite an earlier demo's files in the output folder")
    p.set_defaults(func=run)


def demo_files(out: Path, motion: str) -> list[Path]:
    """Every file the demo writes into ``out`` (the capture, the edited capture, the figures)."""
    from .synth_cmd import capture_files

    capture = capture_files(out / "capture", motion)
    edited = [out / "edited" / p.name for p in capture[:3]]  # the .sensors and its calibration
    return [*capture, *edited, out / TRAJECTORY_PNG, out / SPHERE_PNG]


def run(args: argparse.Namespace) -> int:
    from .. import io
    from ..constraints import default_constraints
    from ..edit import edit_motion
    from ..errors import InputError
    from ..metrics import compare_report, position_report
    from ..synth import synthesize, write_capture
    from ..viz.sphere_plot import plot_sphere_figure
    from ._common import (
        checked_alpha,
        fit_hinges_for,
        refuse_misfit,
        stderr_console,
    )
    from .eval_cmd import plot_trajectories, print_table
    from .synth_cmd import refuse_overwrite

    if not args.seconds > 0:
        raise InputError(None, f"--seconds must be positive, got {args.seconds}")
    alpha = checked_alpha(args.alpha)
    out = Path(args.output)
    files_out = demo_files(out, args.motion)
    refuse_overwrite(files_out, args.force)
    progress = stderr_console()
    capture_dir = out / "capture"
    progress.print(f"synthesizing a {args.seconds:g} s {args.motion} (seed {args.seed}) …")
    capture = synthesize(args.motion, seconds=args.seconds, seed=args.seed)
    files = write_capture(capture, capture_dir)
    sensors_path = next(p for p in files if p.suffix == ".sensors")

    shmd = io.read(sensors_path)  # through the real TotalCapture reader and calibration
    truth = io.read_truth(capture_dir, skeleton=shmd.skeleton)
    # the check every edit makes: a skeleton whose hinges do not fit is refused (exit 2)
    shmd, _constraints, findings, _estimates = fit_hinges_for(shmd)
    refuse_misfit(findings, sensors_path, "the built-in skeleton does not fit its own sample; "
                  "nothing edited")
    result = edit_motion(shmd, alpha=alpha, check_fit=False)
    edited_path = out / "edited" / sensors_path.name
    edited_path.parent.mkdir(parents=True, exist_ok=True)
    edited_files = io.write(result.motion, edited_path)

    positions = position_report(shmd, result.motion, truth)
    report = compare_report(shmd, result.motion, truth, positions=positions)
    report["alpha"] = alpha
    print_table(str(sensors_path), report)  # drift and joint position errors included

    progress.print("drawing the figures …")
    trajectory_png, sphere_png = out / TRAJECTORY_PNG, out / SPHERE_PNG
    plot_trajectories(positions, alpha, shmd.fps, trajectory_png)
    plot_sphere_figure(
        shmd, shmd.skeleton, "right_lower_leg", sphere_png, edited=result.motion,
        frames=slice(0, min(shmd.n_frames, int(10 * shmd.fps))),
        constraints=default_constraints(shmd.skeleton),
    )
    print(f"capture with ground truth: {capture_dir}/")
    print(f"edited capture (EHMD):     {', '.join(str(p) for p in edited_files)}")
    print(f"pelvis trajectory (Fig. 9): {trajectory_png}")
    print(f"Motion-sphere figure:      {sphere_png}")
    return 0
