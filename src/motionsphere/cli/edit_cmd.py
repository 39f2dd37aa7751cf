"""``motionsphere edit``: write the kinematically admissible version (EHMD) of a capture."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import InputError
from ._batch import add_batch_arguments, is_batch
from ._common import (
    add_estimate_axes_argument,
    add_fps_argument,
    add_profile_argument,
    checked_alpha,
    expand_inputs,
    fit_hinges_for,
    fmt,
    load_capture,
    misfit_advice,
    print_json,
    refuse_misfit,
    stderr_console,
)

#: Formats ``io.write`` produces, by suffix.
OUTPUT_SUFFIXES = frozenset({".sensors", ".npz", ".csv", ".bvh", ".sto"})

#: Frames per chunk when a progress bar is shown (the edit is per frame, so chunking is exact).
CHUNK = 200_000


def add_edit_arguments(p: argparse.ArgumentParser) -> None:
    """Options shared by ``edit`` and ``eval``."""
    p.add_argument(
        "--alpha", type=float, default=None, metavar="A",
        help="split of the correction: 1 = pose preserving parent twist (default), "
        "0 = negate the child's lateral swing",
    )
    p.add_argument(
        "--clamp-rom", action="store_true",
        help="clamp upper arms/legs that leave their KCA to its border (off by default)",
    )
    add_estimate_axes_argument(p)
    add_profile_argument(p)
    add_fps_argument(p)
    from ..keyframes import EASES, MODES

    kf = p.add_argument_group(
        "key frames", "edit only key frames and synthesize the frames between them (paper §VI)"
    )
    kf.add_argument(
        "--keyframes", metavar="auto|N,N,…",
        help="'auto' selects key frames where the motion changes most; or a list of frames",
    )
    kf.add_argument("--count", type=int, metavar="K", help="with --keyframes auto: how many")
    kf.add_argument("--tolerance", type=float, metavar="DEG",
                    help="with --keyframes auto: add keys until interpolation is within DEG")
    kf.add_argument("--interp", choices=MODES, default="slerp",
                    help="interpolation between key frames (default slerp)")
    kf.add_argument("--ease", choices=EASES, default="in-out",
                    help="easing of the eased modes (default in-out)")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "edit",
        help="edit knees and elbows into kinematically admissible motion (EHMD)",
        description="Negate the lateral swing of the lower arms/legs and compensate it by twist "
        "of the upper segment, so the pose is kept (paper §IV). No frame is clipped, dropped or "
        "added; other segments and channels are kept bit-for-bit. OUTPUT format by extension: "
        ".sensors (TotalCapture, calibration files written beside it), .npz, .csv, .bvh, .sto "
        "(IMU orientations for OpenSense, the capture's calibration applied back). "
        "Several INPUTs or globs (quoted: \"captures/**/*.sensors\") edit a whole dataset: "
        "OUTPUT is then a directory (created) and each edited file keeps its input's name (and "
        "format, unless --format); --jobs N in parallel, a progress bar, a summary table; a file "
        "that fails is reported and the others go on (exit code 1).",
    )
    p.add_argument("inputs", nargs="+", metavar="INPUT",
                   help="capture(s) to edit, or glob(s) (never modified)")
    p.add_argument("-o", "--output", required=True, metavar="OUTPUT",
                   help="edited capture; with several inputs, the output directory")
    p.add_argument("--format", choices=sorted(s.lstrip(".") for s in OUTPUT_SUFFIXES),
                   help="with several inputs: write every output in this format (default: the "
                   "input's)")
    add_edit_arguments(p)
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("--json", action="store_true", help="print the edit report as JSON")
    add_batch_arguments(p)
    p.set_defaults(func=run)


def check_output(input_path: Path, output: Path, force: bool) -> None:
    """Refuse to overwrite the input, or an existing output without ``--force``."""
    if output.suffix.lower() not in OUTPUT_SUFFIXES:
        raise InputError(
            output, f"unknown output format {output.suffix!r}; use one of "
            + ", ".join(sorted(OUTPUT_SUFFIXES))
        )
    if output.exists() and input_path.exists() and output.resolve() == input_path.resolve():
        raise InputError(output, "OUTPUT is the INPUT; the input is never modified")
    if output.is_dir():
        raise InputError(output, "OUTPUT is a directory")
    if output.exists() and not force:
        raise InputError(output, "OUTPUT exists; pass --force to overwrite it")
    if output.suffix.lower() == ".sensors":
        # a TotalCapture output also writes its two calibration files beside it
        from ..io.totalcapture import calibration_paths

        mine = calibration_paths(output)
        if input_path.suffix.lower() == ".sensors":
            theirs = {p.resolve() for p in calibration_paths(input_path) if p.exists()}
            clash = [p for p in mine if p.exists() and p.resolve() in theirs]
            if clash:
                raise InputError(
                    clash[0], "is the INPUT's calibration file, which OUTPUT would overwrite; "
                    "the input is never modified"
                )
        for calibration in mine if not force else ():
            if calibration.exists():
                raise InputError(
                    calibration, "exists (the calibration file of OUTPUT); pass --force to "
                    "overwrite it"
                )


def fit_capture(motion, args: argparse.Namespace, constraints, path, *, written: bool = True):
    """Before any edit: the hinges (``--estimate-axes``) and the fit check.

    Returns ``(motion, constraints, hinges)``, ``hinges`` the JSON-ready ``{"estimated": …,
    "fit": …}``; a hinge that does not fit raises HingeFitError naming this command's options.
    """
    motion, constraints, findings, hinges = fit_hinges_for(
        motion, constraints, estimate=args.estimate_axes)
    refuse_misfit(findings, path, misfit_advice(args.profile, estimate_option=True,
                                                written=written))
    return motion, constraints, {"estimated": hinges["axes"], "fit": hinges["fit"]}


def edit_capture(motion, args: argparse.Namespace, constraints=None, progress: bool = True,
                 hinges: dict | None = None, pairs=None):
    """Run the edit as the command-line options ask; returns an EditResult.

    ``motion`` has been through :func:`fit_capture` (its skeleton holds the hinges to edit
    about; ``hinges`` is what that reported).  ``pairs``: edit only these limb pairs
    (parent, child) (default all; the other segments are returned as they are).
    """
    from dataclasses import replace

    import numpy as np

    from ..edit import EditResult, edit_motion

    alpha = checked_alpha(args.alpha)
    kwargs = dict(alpha=alpha, constraints=constraints, clamp_rom=args.clamp_rom,
                  check_fit=False, pairs=pairs)  # fit_capture checked the whole capture
    if not progress or motion.n_frames <= CHUNK:
        result = edit_motion(motion, **kwargs)
    else:
        from rich.progress import Progress

        pieces, reports = [], []
        with Progress(console=stderr_console(), transient=True) as bar:
            task = bar.add_task("editing", total=motion.n_frames)
            for start in range(0, motion.n_frames, CHUNK):
                part = edit_motion(motion.frames(slice(start, start + CHUNK)), **kwargs)
                pieces.append(part.motion.orientations)
                reports.append(part.report)
                bar.advance(task, part.motion.n_frames)
        report = _concatenate_reports(reports)
        result = EditResult(replace(motion, orientations=np.concatenate(pieces)), report)
    result.report.hinge_axes = {} if hinges is None else hinges["estimated"]
    if getattr(args, "keyframes", None):
        result = _through_keyframes(motion, result, args, kwargs)
    return result


def _through_keyframes(motion, full, args: argparse.Namespace, kwargs: dict):
    """Edit only the key frames and synthesize the rest (``--keyframes``).

    Returns an EditResult whose motion is the key-frame result and whose report keeps the
    full per-frame edit's pair reports, plus the selection, and whose ``full_edit`` is the full
    per-frame edit, so ``eval`` can measure the interpolation artefacts.
    """
    from ..edit import EditResult, edit_motion
    from ..keyframes import KeyframeSelection, edit_keyframes, select_keyframes

    if args.keyframes == "auto":
        selection = select_keyframes(motion, count=args.count, tolerance_deg=args.tolerance)
    else:
        if args.count is not None or args.tolerance is not None:
            raise InputError(None, "--count and --tolerance go with --keyframes auto")
        frames = [f.strip() for f in args.keyframes.split(",") if f.strip()]
        selection = KeyframeSelection.manual(frames, motion.n_frames)
    edited = edit_keyframes(
        motion, selection, edit_fn=lambda m: edit_motion(m, **kwargs).motion,
        mode=args.interp, ease=args.ease,
    )
    report = full.report
    report.keyframes = {**selection.to_dict(), "interp": args.interp, "ease": args.ease}
    return EditResult(edited, report, full_edit=full.motion)


def _concatenate_reports(reports):
    from dataclasses import fields, replace

    import numpy as np

    first = reports[0]
    for child, pair in first.pairs.items():
        joined = {
            f.name: np.concatenate([r.pairs[child].__dict__[f.name] for r in reports])
            for f in fields(pair) if f.name not in ("parent", "child")
        }
        first.pairs[child] = replace(pair, **joined)
    for r in reports[1:]:
        for k, v in r.rom_clamped.items():
            first.rom_clamped[k] = first.rom_clamped.get(k, 0) + v
    return first


def edit_file(input_path: Path, output: Path, args: argparse.Namespace,
              progress: bool = True) -> dict:
    """Edit one capture into ``output``; returns the JSON report (``input``, ``written``, …)."""
    from .. import io

    check_output(input_path, output, args.force)
    motion, constraints = load_capture(input_path, args.profile, args.fps)
    motion, constraints, hinges = fit_capture(motion, args, constraints, input_path)
    result = edit_capture(motion, args, constraints, progress=progress, hinges=hinges)
    report = {"frames": motion.n_frames, **edit_summary(motion, result),
              "hinge_fit": hinges["fit"]}
    edited = result.motion
    del motion, result  # summarized: only the edited capture is held while it is written
    written = io.write(edited, output)
    return {"input": str(input_path), "written": [str(p) for p in written], **report}


def edit_summary(motion, result) -> dict:
    """The edit's JSON report, each pair with ``distal_displacement_cm`` (S, cm): how far the
    edit moved the distal joint relative to the proximal one
    (:func:`~motionsphere.metrics.distal_displacement`).  Through key frames it is measured
    on the per-frame edit, as the pair counts are; what interpolation adds is ``eval``'s
    ``keyframes.artifacts``."""
    from ..metrics import distal_displacement_report

    summary = result.report.summary()
    edited = result.full_edit if result.full_edit is not None else result.motion
    for child, shift in distal_displacement_report(motion, edited).items():
        summary["pairs"][child]["distal_displacement_cm"] = shift
    return summary


def _edit_into_directory(input_path: Path, args: argparse.Namespace) -> dict:
    """The batch worker: edit ``input_path`` into the output directory ``args.output``."""
    return edit_file(input_path, output_path(input_path, Path(args.output), args.format), args,
                     progress=False)


def output_path(input_path: Path, directory: Path, fmt_name: str | None) -> Path:
    """Where a batch edit writes ``input_path``: same base name, in ``directory``."""
    return directory / (input_path.name if fmt_name is None
                        else input_path.with_suffix("." + fmt_name).name)


def run(args: argparse.Namespace) -> int:
    from . import _batch

    paths = expand_inputs(args.inputs)
    if not is_batch(args.inputs):
        if args.format is not None:
            raise InputError(None, "--format is for several inputs; with one, OUTPUT's "
                             "extension names the format")
        report = edit_file(paths[0], Path(args.output), args)
        _print_single(report, args.json)
        return 0
    directory = Path(args.output)
    if directory.exists() and not directory.is_dir():
        raise InputError(directory, "with several inputs OUTPUT must be a directory")
    _check_batch_outputs(paths, directory, args.format)
    directory.mkdir(parents=True, exist_ok=True)
    return _batch.report_batch(
        paths, _edit_into_directory, args, label="editing", title=f"edit → {directory}",
        columns=("frames", "written", "parent twist max °"), cells=_summary_cells,
    )


def _check_batch_outputs(paths: list[Path], directory: Path, fmt_name: str | None) -> None:
    """Two inputs with one output name would overwrite each other: refuse before starting."""
    seen: dict[Path, Path] = {}
    for path in paths:
        out = output_path(path, directory, fmt_name)
        if out.suffix.lower() not in OUTPUT_SUFFIXES:
            raise InputError(path, f"cannot write {out.suffix!r} files; pass --format")
        if out in seen and seen[out] != path:
            raise InputError(path, f"same output name as {seen[out]} ({out.name}); edit them "
                             "into different directories")
        seen[out] = path


def _summary_cells(report: dict) -> list[str]:
    twist = [p["parent_twist_deg_max"] for p in report["pairs"].values()]
    return [str(report["frames"]), Path(report["written"][0]).name,
            fmt(max(twist) if twist else None)]


def _print_single(report: dict, as_json: bool) -> None:
    """The edit report: JSON; or the paths written on stdout, one per line (for scripts),
    and every other figure labelled on stderr."""
    if as_json:
        print_json(report)
        return
    from . import _report as r

    for path in report["written"]:
        print(path)
    out = r.console(stderr=True)
    out.print(f"{r.label('input')}: {report['input']} · {r.label('frames')} {report['frames']}",
              soft_wrap=True, markup=False)
    r.print_edit(report, out)
    r.print_hinge_fit(report["hinge_fit"], report["hinge_axes"], out=out)
