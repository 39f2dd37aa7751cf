"""``motionsphere synth``: write a synthetic capture with ground truth (TotalCapture layout)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..errors import InputError

MOTIONS = ("walk", "rom", "mixed", "acting")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "synth",
        help="write a synthetic capture (IMU data with realistic errors + ground truth)",
        description="Synthesize a capture whose ground truth is kinematically admissible (hinge "
        "knees, hinge + pronation elbows, feet fixed while they support) and whose sensor data "
        "carries the IMU errors of real captures (misalignment, soft-tissue twist, heading "
        "drift, noise; see docs/mathematics.md). Writes s1_<motion>_Xsens.sensors with its two "
        "calibration files, gt_skel_gbl_ori.txt / gt_skel_gbl_pos.txt, truth.npz and "
        "<motion>.npz into DIR and prints the paths written, one per line. If any of these "
        "files exists already, nothing is written unless --force is given.",
    )
    p.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="directory to write into (created if needed)")
    p.add_argument("--motion", choices=MOTIONS, default="walk",
                   help="walk (several metres, turning), rom (range-of-motion sequences of the "
                   "paper's Figs. 4-8), mixed (both, with a turn on the spot and a jump) or "
                   "acting (turn on the spot, side steps, walking backwards, pivots on toe and "
                   "heel, a kick, a crouch); default walk")
    p.add_argument("--seconds", type=float, default=30.0, metavar="S",
                   help="length in seconds (default 30)")
    p.add_argument("--fps", type=float, default=60.0, metavar="F",
                   help="frames per second (default 60)")
    p.add_argument("--seed", type=int, default=0, metavar="N",
                   help="random seed; the same seed gives the same files (default 0)")
    p.add_argument("--no-sensor-errors", dest="sensor_errors", action="store_false",
                   help="sensors report the true segment orientations (no misalignment, soft "
                   "tissue, drift or noise): a capture on which an estimate must be exact")
    p.add_argument("--force", action="store_true", help="overwrite an existing capture in DIR")
    p.set_defaults(func=run)


def capture_files(directory: str | Path, motion: str) -> list[Path]:
    """The paths :func:`motionsphere.synth.write_capture` writes for ``motion`` into
    ``directory``, in its order (known before synthesizing, so a refusal writes nothing)."""
    d = Path(directory)
    return [d / f"s1_{motion}_Xsens.sensors", d / f"s1_{motion}_calib_imu_ref.txt",
            d / f"s1_{motion}_calib_imu_bone.txt", d / "gt_skel_gbl_ori.txt",
            d / "gt_skel_gbl_pos.txt", d / "truth.npz", d / f"{motion}.npz"]


def refuse_overwrite(paths: list[Path], force: bool) -> None:
    """Bad input unless ``force`` or none of ``paths`` exists: a capture is never replaced
    silently (the same rule as ``edit``)."""
    existing = [p for p in paths if p.exists()]
    if existing and not force:
        more = f" (as do {len(existing) - 1} more files it would write)" if existing[1:] else ""
        raise InputError(existing[0], f"exists{more}; pass --force to overwrite")


def run(args: argparse.Namespace) -> int:
    for name in ("seconds", "fps"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0):
            raise InputError(f"--{name}", f"must be a positive number, got {value:g}")
    if args.seconds * args.fps < 2:
        raise InputError("--seconds", "--seconds × --fps must give at least 2 frames")
    if args.seed < 0:
        raise InputError("--seed", f"must be ≥ 0, got {args.seed}")
    refuse_overwrite(capture_files(args.output, args.motion), args.force)
    from ..synth import synthesize, write_capture

    capture = synthesize(args.motion, args.seconds, args.fps, args.seed,
                         sensor_errors=args.sensor_errors)
    for path in write_capture(capture, args.output, args.motion):
        print(path)
    return 0
