"""``motionsphere calibrate``: raw IMU recording → capture in segment frames, mounting checked."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..errors import InputError
from ._common import print_json, stdout_console

#: Outputs a calibrated capture can be written to.
OUTPUT_SUFFIXES = frozenset({".npz", ".sensors", ".csv", ".bvh", ".sto"})


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "calibrate",
        help="calibrate a raw IMU recording (Xsens MT .txt, OpenSim .sto) from a standing pose",
        description="Read raw sensor orientations (an Xsens MT Manager trial: a directory of "
        "<prefix>_<sensor>.txt files or one of them, with a sensor-to-segment mapping; or an "
        "OpenSim quaternion .sto), find a still standing period (or take --frames), assume the "
        "skeleton's attention pose there with the heading of a base sensor's axis (as "
        "OpenSense's IMUPlacer does), and write the capture in segment frames at the "
        "recording's own rate. Prints per sensor how still the pose was and checks the motion "
        "after it: knees must flex the right way about their hinge and left and right sensors "
        "must pair with their own side; a problem is named (exit code 2, nothing written), never"
        " edited away.",
    )
    p.add_argument("input", metavar="INPUT",
                   help="directory of MT .txt files, one MT .txt file, or an .sto table")
    p.add_argument("-o", "--output", required=True, metavar="OUTPUT",
                   help="calibrated capture: .npz (lossless), .sensors (TotalCapture layout, "
                   "calibration files beside it), .csv, .bvh or .sto")
    p.add_argument("--mapping", metavar="FILE",
                   help="sensor → segment: OpenSense myIMUMappings.xml or a TOML/JSON mapping "
                   "(see examples/imu-mapping.toml); required for MT .txt files")
    p.add_argument("--trial", metavar="PREFIX",
                   help="trial prefix of the MT files (default: the mapping's, else the only "
                   "trial in the directory)")
    p.add_argument("--fps", type=float, metavar="F",
                   help="sample rate, overriding the one the files state")
    p.add_argument("--base", default="pelvis", metavar="SEGMENT",
                   help="segment whose sensor gives the heading (default pelvis); 'none' for "
                   "no heading correction")
    p.add_argument("--heading-axis", default="z", choices=("x", "-x", "y", "-y", "z", "-z"),
                   help="the base sensor's axis that points forward (default z, as in "
                   "OpenSense's shipped set-up)")
    p.add_argument("--frames", metavar="START:STOP",
                   help="frames of the standing pose (default: the first still second)")
    p.add_argument("--still-seconds", type=float, default=1.0, metavar="S",
                   help="length of the still period searched for (default 1)")
    p.add_argument("--threshold", type=float, default=5.0, metavar="DEG_S",
                   help="largest mean angular speed of a still sensor, deg/s (default 5)")
    p.add_argument("--world", default="z-up", choices=("z-up", "y-up"),
                   help="IMU world of an .sto input (default z-up: Xsens / OpenSense)")
    p.add_argument("--force", action="store_true", help="overwrite an existing OUTPUT")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=run)


def _frames(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    start, sep, stop = text.partition(":")
    try:
        if not sep:
            raise ValueError
        return int(start), int(stop)
    except ValueError:
        raise InputError("--frames", f"expected START:STOP (frame numbers), got {text!r}"
                         ) from None


def run(args: argparse.Namespace) -> int:
    from .. import io
    from ..calibration import calibrate, report
    from .edit_cmd import check_output

    for name in ("fps", "still_seconds", "threshold"):
        value = getattr(args, name)
        if value is not None and not (math.isfinite(value) and value > 0):
            raise InputError(f"--{name.replace('_', '-')}", f"must be a positive number, got "
                             f"{value:g}")
    source, output = Path(args.input), Path(args.output)
    if output.suffix.lower() not in OUTPUT_SUFFIXES:
        raise InputError(output, f"unknown output format {output.suffix!r}; use one of "
                         + ", ".join(sorted(OUTPUT_SUFFIXES)))
    check_output(source, output, args.force)
    raw = io.read_raw(source, mapping=args.mapping, prefix=args.trial, fps=args.fps,
                      world=args.world)
    base = None if args.base.lower() == "none" else args.base
    try:
        motion, cal = calibrate(raw, base=base, heading_axis=args.heading_axis,
                                frames=_frames(args.frames), seconds=args.still_seconds,
                                threshold_deg_s=args.threshold)
    except ValueError as exc:
        raise InputError(source, str(exc)) from None
    out = report(cal, motion)
    out["input"] = str(source)
    # a mounting problem (swapped sides, a sensor on the wrong segment) is named and nothing is
    # written: a capture calibrated on a wrong mapping would be edited as if it were right
    written = io.write(motion, output) if cal.ok else []
    out["written"] = [str(p) for p in written]
    if args.json:
        print_json(out)
    else:
        _print(out)
    if not cal.ok:
        bad = next(f for f in cal.findings if not f.ok)
        raise InputError(source, f"mounting check failed ({bad.check}: {bad.message}); nothing "
                         "written: correct the sensor → segment mapping")
    return 0


def _print(out: dict) -> None:
    from rich.table import Table

    console = stdout_console()
    sp = out["still_period"]
    console.print(
        f"{out['input']}: {out['frames']} frames at {out['fps']:g} Hz; standing pose frames "
        f"{sp['start']}–{sp['stop']} ({sp['start_s']:.2f}–{sp['stop_s']:.2f} s)"
        + ("" if sp["still"] else " — NOT still: no window met the threshold, the stillest "
           "was taken")
    )
    if out["base"] is None:
        console.print("heading: none (the subject is assumed to face the skeleton's forward)")
    else:
        console.print(f"heading {out['heading_deg']:.1f}° about up, from the {out['base']} "
                      f"sensor's {out['heading_axis']} axis")
    table = Table(title="stillness of the standing pose, per sensor")
    for col in ("segment", "sensor", "mean °/s", "max °/s", "spread °", "missing frames"):
        table.add_column(col, justify="left" if col in ("segment", "sensor") else "right")
    for name, s in out["sensors"].items():
        table.add_row(name, str(s["sensor"]), f"{s['mean_speed_deg_s']:.2f}",
                      f"{s['max_speed_deg_s']:.2f}", f"{s['spread_deg']:.2f}",
                      str(s["missing_frames"]))
    console.print(table)
    for c in out["checks"]:
        console.print(f"{'ok  ' if c['ok'] else 'FAIL'} {c['check']}: {c['message']}")
    for path in out["written"]:
        console.print(path)
