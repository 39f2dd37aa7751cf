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


def load_capture(path: str | os.PathLike[str], profile: str | None = None):
    """Read a capture; with a profile, its skeleton (lengths, axes, ranges) replaces the default.

    Returns ``(motion, constraints)``; constraints is None without a profile (defaults apply).
    """
    from .. import io

    motion = io.read(path)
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


def stderr_console():
    from rich.console import Console

    return Console(stderr=True, highlight=False)


def stdout_console():
    """Tables on stdout; piped or captured output gets 120 columns instead of rich's 80, so the
    tables stay readable in logs and CI."""
    from rich.console import Console

    return Console(highlight=False, width=None if sys.stdout.isatty() else 120)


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
