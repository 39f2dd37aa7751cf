"""Pieces every sub-command shares: reading inputs, profiles, consoles, JSON output."""

from __future__ import annotations

import argparse
import glob
import json
import math
import os
import sys
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import InputError

if TYPE_CHECKING:  # annotations only: --help must not import the constraints module
    from ..constraints import ConstraintSet
    from ..skeleton import Skeleton


def add_profile_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--profile", metavar="FILE", help="subject profile (TOML): ROM regions, hinge axes, "
        "ranges and segment lengths of one person (see docs/profiles.md)"
    )


def add_estimate_axes_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--estimate-axes", action="store_true",
        help="use the knee/elbow hinge axes and flexion sides the data shows instead of the "
        "skeleton's (the zero, the straight limb, is taken from the data wherever it shows "
        "the limb straight, with or without this option); reports the angle to the "
        "skeleton's axes",
    )


def fit_hinges_for(motion, constraints=None, *, estimate: bool = False):
    """The capture ready to edit and what its hinges look like.

    The zero of every hinge (the straight limb) is estimated where the data shows it; with
    ``estimate`` the axis and flexion side too (:func:`motionsphere.hinge_fit.fit_hinges`).
    Then every hinge pair is checked against the data
    (:func:`~motionsphere.hinge_fit.check_hinge_fit`).  Returns ``(motion, constraints,
    findings, hinges)``: the findings keyed by child segment and, JSON-ready, ``hinges["fit"]``
    (each pair's finding and its zero) and ``hinges["axes"]`` (the estimated axes, only with
    ``estimate``).
    """
    from ..hinge_fit import fit_and_check

    motion, constraints, estimates, findings = fit_and_check(motion, constraints,
                                                             axes=estimate)
    fit = {child: {**f.to_dict(), **(estimates[child].zero_dict() if child in estimates
                                     else {})} for child, f in findings.items()}
    axes = {k: v.to_dict() for k, v in estimates.items() if v.axis_source == "data"}
    return motion, constraints, findings, {"fit": fit, "axes": axes}


def refuse_misfit(findings, path, advice: str) -> None:
    """Raise :class:`~motionsphere.errors.HingeFitError` (exit 2) if a hinge does not fit."""
    from ..errors import HingeFitError
    from ..hinge_fit import misfits

    bad = misfits(findings)
    if bad:
        raise HingeFitError(bad, advice, path)


def misfit_advice(profile: str | None, *, estimate_option: bool, written: bool = True) -> str:
    """What a command tells the user to do about a hinge that does not fit."""
    fixes = ["pass --estimate-axes to use the hinges the data shows"] if estimate_option else []
    fixes.append(f"correct hinge_axis in the profile {profile}" if profile
                 else "give the hinge axes in a --profile (see docs/profiles.md)")
    return ("nothing written: " if written else "") + ", or ".join(fixes)


def add_fps_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--fps", type=float, default=None, metavar="F",
        help="frames per second of the input, overriding the rate stored with it (a .sensors "
        "file: its .fps sidecar, else TotalCapture's 60)",
    )


def expand_inputs(patterns: list[str]) -> list[Path]:
    """Paths named on the command line; globs (``captures/**/*.sensors``) are expanded.

    A pattern with wildcards that matches nothing is an error; so is a plain path that does not
    exist (reported by the reader with its name).
    """
    paths: list[Path] = []
    for pattern in patterns:
        if glob.has_magic(pattern):
            matches = sorted(glob.glob(pattern, recursive=True))
            if not matches:
                raise InputError(pattern, "no file matches this pattern")
            paths.extend(Path(m) for m in matches)
        else:
            paths.append(Path(pattern))
    return paths


def load_capture(
    path: str | os.PathLike[str], profile: str | None = None, fps: float | None = None
):
    """Read a capture; with a profile, its skeleton (lengths, axes, ranges) replaces the default;
    ``fps`` (``--fps``) overrides the rate stored with it.

    Returns ``(motion, constraints)``; constraints is None without a profile (defaults apply).
    """
    from .. import io

    motion = io.read(path, fps=fps)
    note = absent_note(motion)
    if note is not None:  # said once per file, on stderr: stdout stays the report/JSON
        print(f"{path}: {note}", file=sys.stderr)
    if profile is None:
        return motion, None
    skeleton, constraints = apply_profile(motion.skeleton, profile)
    return replace(motion, skeleton=skeleton), constraints


def apply_profile(
    skeleton: Skeleton, profile: str | None
) -> tuple[Skeleton, ConstraintSet | None]:
    """``(skeleton, constraints)`` of a subject profile over ``skeleton``; without a profile
    ``(skeleton, None)`` (the default constraints apply)."""
    if profile is None:
        return skeleton, None
    from ..constraints import load_profile

    prof = load_profile(profile, skeleton)
    return prof.skeleton, prof.constraints


def _pipe_aware(console):
    """Let a closed pipe reach the entry point as :class:`BrokenPipeError` (which ends quietly
    with status 141) instead of rich's own ``SystemExit(1)``."""

    def closed() -> None:
        console.quiet = True
        raise BrokenPipeError

    console.on_broken_pipe = closed
    return console


def stderr_console():
    """Progress and warnings on stderr. Not a terminal (a log file, CI): lines are never
    wrapped, so a message stays one line, and tables get 120 columns instead of 80."""
    from rich.console import Console

    tty = sys.stderr.isatty()
    return _pipe_aware(Console(stderr=True, highlight=False, soft_wrap=not tty,
                               width=None if tty else 120))


def stdout_console():
    """Tables on stdout; piped or captured output gets 120 columns instead of rich's 80, so the
    tables stay readable in logs and CI, and lines of text are not wrapped at all."""
    from rich.console import Console

    tty = sys.stdout.isatty()
    return _pipe_aware(Console(highlight=False, soft_wrap=not tty, width=None if tty else 120))


def _clean(value: Any) -> Any:
    """JSON has no NaN/inf: turn them into null, recursively; numpy scalars into Python."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, "tolist"):
        return _clean(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def print_json(obj: Any) -> None:
    json.dump(_clean(obj), sys.stdout, indent=2)
    sys.stdout.write("\n")


def checked_alpha(alpha: float | None) -> float:
    """The edit's α from the command line (default 1); outside [0, 1] is bad input."""
    if alpha is None:
        return 1.0
    if not 0.0 <= alpha <= 1.0:  # also rejects NaN
        raise InputError(None, f"--alpha must be between 0 and 1, got {alpha:g}")
    return float(alpha)


def fmt(x: float | None, digits: int = 1) -> str:
    return "–" if x is None else f"{x:.{digits}f}"



def absent_note(motion) -> str | None:
    """What a capture with fewer segments than the built-in skeleton lacks, or None.

    Such a capture (a lower-body set) works in every command with the segments it has; the
    built-in segments it does not have are skipped, and so are the knee/elbow edits whose pair
    is incomplete.  None when the capture has every segment or a skeleton of its own.
    """
    from ..skeleton import LIMB_PAIRS, totalcapture_skeleton

    full = totalcapture_skeleton().names
    names = motion.skeleton.names
    if not set(names) < set(full):
        return None
    note = ("not in this capture (skipped, nothing invented): "
            + ", ".join(n for n in full if n not in names))
    present = set(motion.skeleton.limb_pairs)
    skipped = [c for p, c in LIMB_PAIRS if (p, c) not in present]
    if skipped:
        note += "; not edited: " + ", ".join(skipped)
    return note


def without_write_back(data):
    """A capture (Motion) or truth (GroundTruth) without what only writing it back needs.

    For commands that write no capture (``inspect``, ``eval``): the other channels
    (accelerations, the truth's extra orientations and joints) and the reader's format
    details (which may keep the file's own text, to write unchanged lines back as they were)
    are let go, so they do not sit in memory through the command (on a ten-minute
    TotalCapture-format capture: the accelerations 11 MiB, the truth's extra orientations and
    joints 15 MiB, the file's text 34 MiB).  The orientations, positions and frame rate are
    the same arrays.
    """
    from dataclasses import replace

    from ..motion import GroundTruth

    if isinstance(data, GroundTruth):
        return replace(data, motion=without_write_back(data.motion), extra_joints={})
    return replace(data, channels={},
                   meta={k: v for k, v in data.meta.items() if isinstance(v, str)})
