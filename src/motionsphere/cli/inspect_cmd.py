"""``motionsphere inspect``: what a capture looks like as it is, per segment."""

from __future__ import annotations

import argparse

from ._common import add_profile_argument, expand_inputs, fmt, load_capture, print_json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "inspect",
        help="per-segment lateral swing, twist, flexion, KUA fraction and missing frames",
        description="Describe a capture as it is: for every segment the lateral swing, relative "
        "twist and flexion (degrees: median, p95, max of absolute values), the fraction of frames "
        "in the kinematically unconstrained area (KUA) and the missing frames. INPUT is a "
        "TotalCapture .sensors file (calibration found beside it), .npz, .csv or .bvh.",
    )
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="capture file(s) or glob(s)")
    p.add_argument("--json", action="store_true", help="print one JSON object (DESIGN §7 keys)")
    add_profile_argument(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..metrics import inspect_report

    paths = expand_inputs(args.inputs)
    reports = {}
    for path in paths:
        motion, constraints = load_capture(path, args.profile)
        reports[str(path)] = inspect_report(motion, constraints)
    if args.json:
        print_json(next(iter(reports.values())) if len(reports) == 1 else {"files": reports})
        return 0
    for path, report in reports.items():
        _print_table(path, report)
    return 0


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
