"""``motionsphere inspect``: what a capture looks like as it is, per segment."""

from __future__ import annotations

import argparse
from pathlib import Path

from ._batch import add_batch_arguments, is_batch
from ._common import (
    add_estimate_axes_argument,
    add_fps_argument,
    add_profile_argument,
    expand_inputs,
    fit_hinges_for,
    fmt,
    load_capture,
    misfit_advice,
    without_write_back,
)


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
    p.add_argument("--json", action="store_true",
                   help="print the report as one JSON object (the figures of the text report); "
                   'several files: {"files": {path: report}, "failed": {path: error}}')
    add_profile_argument(p)
    add_estimate_axes_argument(p)
    add_fps_argument(p)
    add_batch_arguments(p)
    p.set_defaults(func=run)


def inspect_file(path: Path, args: argparse.Namespace) -> dict:
    """The ``inspect`` report of one file (the batch worker)."""
    from ..hinge_fit import misfits
    from ..metrics import inspect_report

    motion, constraints = load_capture(path, args.profile, args.fps)
    motion = without_write_back(motion)  # inspect writes nothing: the file's text goes now
    motion, constraints, findings, hinges = fit_hinges_for(
        motion, constraints, estimate=args.estimate_axes)
    report = inspect_report(motion, constraints)
    # the capture is described as it is; a hinge that does not fit is a warning here
    report["hinge_fit"] = hinges["fit"]
    report["hinge_axes"] = hinges["axes"]
    bad = misfits(findings)
    report["warnings"] = [
        f"{child}: the skeleton's hinge does not fit the data: {what}; `edit` and `eval` "
        f"refuse it: {misfit_advice(args.profile, estimate_option=True, written=False)}"
        for child, what in bad
    ]
    return report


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
    """The readable inspect report: every figure of the JSON, labelled."""
    from . import _report as r

    r.print_lines([f"{path}: " + r.line(
        (r.label("frames"), r.number(report["frames"])),
        (r.label("fps"), r.number(report["fps"], "fps")),
        (r.label("duration_s"), f"{r.number(report['duration_s'])} s"))])
    angles = ("lateral_swing_deg", "relative_twist_deg", "flexion_deg")
    t = r.table("per segment", [r.label("segments"), *(r.header(k, r.STATS) for k in angles),
                                r.label("kua_fraction"), "missing\nframes"])
    for name, s in report["segments"].items():
        t.add_row(name, *(r.joined(s[k], r.STATS) for k in angles),
                  r.number(s["kua_fraction"], "kua_fraction"), r.number(s["missing_frames"]))
    r.console().print(t)
    r.print_hinge_fit(report["hinge_fit"], report["hinge_axes"], report["warnings"])
