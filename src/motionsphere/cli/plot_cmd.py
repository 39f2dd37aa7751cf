"""``motionsphere plot``: publication figures — a segment's Motion-sphere, or the avatar."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import InputError
from ._common import add_profile_argument, checked_alpha, load_capture

SUFFIXES = (".png", ".svg", ".pdf")
VIEWS = ("auto", "front", "back", "left", "right")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plot",
        help="draw a segment's Motion-sphere (or the avatar at key frames) as PNG/SVG/PDF",
        description="Draw the Motion-sphere of one segment as in the paper (§III, Figs. 1-10): "
        "the unit sphere in the parent's frame with a 10°x10° latitude/longitude grid, "
        "Front/Back/Left/Right labels, the attention pose at the south pole (limbs) or north "
        "pole (pelvis, chest, head), the swing trajectory, beads coloured by twist, and the "
        "kinematically constrained area (KCA) highlighted with the unconstrained area (KUA) "
        "darkened. With --edited (edit it here) or --compare EDITED_FILE, SHMD and EHMD are "
        "drawn side by side. With --avatar, the avatar at the key frames instead. The format "
        "follows the suffix of -o: .png, .svg or .pdf.",
    )
    p.add_argument("input", metavar="INPUT", help="capture (.sensors, .npz, .csv, .bvh)")
    p.add_argument(
        "--segment", metavar="NAME",
        help="segment to draw: canonical name (right_lower_leg) or paper index (b7); "
        "required unless --avatar",
    )  # fmt: skip
    which = p.add_mutually_exclusive_group()
    which.add_argument(
        "--edited", action="store_true", help="edit INPUT (see --alpha) and show SHMD vs EHMD"
    )
    which.add_argument(
        "--compare", metavar="EDITED_FILE", help="an edited capture to show beside INPUT"
    )
    p.add_argument(
        "--alpha", type=float, default=1.0, metavar="A",
        help="with --edited: 1 = pose-preserving parent twist (default), 0 = negate the "
        "child's lateral swing",
    )  # fmt: skip
    p.add_argument(
        "--frames", metavar="A:B",
        help="frame range A..B-1 to draw (either end may be left out: 100: or :500)",
    )  # fmt: skip
    p.add_argument(
        "--keyframes", metavar="N,N,...",
        help="frames that get numbered beads (sphere) or are drawn (avatar); default: beads "
        "spaced along the trajectory, 6 evenly spaced avatar poses",
    )  # fmt: skip
    p.add_argument(
        "--view", choices=VIEWS, default="auto",
        help="side the sphere is seen from, relative to the parent; auto = the side that best "
        "shows the trajectory (default)",
    )  # fmt: skip
    p.add_argument("--avatar", action="store_true", help="draw the avatar at the key frames")
    p.add_argument(
        "--layout", choices=("superimposed", "side_by_side"), default="superimposed",
        help="avatar with an edit: EHMD stick figure over SHMD (default) or one row each",
    )  # fmt: skip
    p.add_argument("--no-kca", action="store_true", help="do not shade the KCA/KUA (plain sphere)")
    add_profile_argument(p)
    p.add_argument("--dpi", type=float, default=150.0, help="resolution (default 150)")
    p.add_argument(
        "-o", "--output", required=True, metavar="FILE", help="figure to write (.png/.svg/.pdf)"
    )
    p.set_defaults(func=run)


def parse_frames(text: str | None, n_frames: int) -> slice | None:
    """``"A:B"`` → ``slice(A, B)`` checked against the capture's length (B exclusive)."""
    if text is None:
        return None
    parts = text.split(":")
    if len(parts) != 2:
        raise InputError(None, f"--frames must be A:B (e.g. 0:600), got {text!r}")
    try:
        start = int(parts[0]) if parts[0].strip() else 0
        stop = int(parts[1]) if parts[1].strip() else n_frames
    except ValueError:
        raise InputError(None, f"--frames must be A:B with whole numbers, got {text!r}") from None
    if start < 0 or stop > n_frames or start >= stop:
        raise InputError(
            None, f"--frames {text} is not a range inside 0:{n_frames} "
            f"(the capture has {n_frames} frames)",
        )  # fmt: skip
    return slice(start, stop)


def parse_keyframes(text: str | None, frames: slice | None, n_frames: int) -> list[int] | None:
    """``"N,N,..."`` → frame numbers inside the capture (and inside ``--frames``)."""
    if text is None:
        return None
    try:
        keys = [int(k) for k in text.split(",") if k.strip()]
    except ValueError:
        raise InputError(None, f"--keyframes must be frame numbers N,N,..., got {text!r}") from None
    if not keys:
        raise InputError(None, "--keyframes is empty")
    lo, hi = (0, n_frames) if frames is None else (frames.start, frames.stop)
    bad = [k for k in keys if not lo <= k < hi]
    if bad:
        raise InputError(
            None, f"key frame {bad[0]} is outside {lo}:{hi}"
        )  # fmt: skip
    return keys


def run(args: argparse.Namespace) -> int:
    import numpy as np

    output = Path(args.output)
    if output.suffix.lower() not in SUFFIXES:
        raise InputError(output, f"unknown figure format {output.suffix!r}; use .png, .svg or .pdf")
    if not output.parent.is_dir():
        raise InputError(output, f"directory {str(output.parent)!r} does not exist")
    if not args.avatar and not args.segment:
        raise InputError(None, "--segment NAME is required (or --avatar)")
    if not np.isfinite(args.dpi) or not 10 <= args.dpi <= 1200:
        raise InputError(None, f"--dpi must be 10-1200, got {args.dpi:g}")

    motion, constraints = load_capture(args.input, args.profile)
    frames = parse_frames(args.frames, motion.n_frames)
    keyframes = parse_keyframes(args.keyframes, frames, motion.n_frames)
    segment = None
    if args.segment:
        try:
            segment = motion.skeleton.resolve(args.segment)
        except KeyError as exc:
            raise InputError(args.input, exc.args[0]) from None
    if constraints is None and not args.no_kca:
        from ..constraints import default_constraints

        constraints = default_constraints(motion.skeleton)

    edited = None
    if args.edited:
        checked_alpha(args.alpha)
        from ..edit import edit_motion
        from ._common import fit_hinges_for, misfit_advice, refuse_misfit

        # as `edit` does: the straight limb's zero from the data, the fit check, the edit
        motion, constraints, findings, _estimates = fit_hinges_for(motion, constraints)
        refuse_misfit(findings, args.input, misfit_advice(args.profile, estimate_option=False))
        edited = edit_motion(motion, alpha=args.alpha, constraints=constraints,
                             check_fit=False).motion
    elif args.compare:
        edited, _ = load_capture(args.compare, None)
        if edited.orientations.shape != motion.orientations.shape:
            raise InputError(
                args.compare, f"has {edited.n_frames} frames x {len(edited.skeleton)} segments; "
                f"INPUT has {motion.n_frames} x {len(motion.skeleton)}",
            )  # fmt: skip
        if edited.skeleton.names != motion.skeleton.names:
            raise InputError(args.compare, "has other segments than INPUT")

    if args.avatar:
        from ..viz.avatar_plot import DEFAULT_KEYFRAMES, plot_avatar

        if keyframes is None and frames is not None:
            keyframes = np.unique(
                np.linspace(frames.start, frames.stop - 1, DEFAULT_KEYFRAMES).round().astype(int)
            )
        plot_avatar(motion, output, frames=keyframes, edited=edited, layout=args.layout,
                    dpi=args.dpi)  # fmt: skip
    else:
        from ..viz.sphere_plot import plot_sphere_figure

        plot_sphere_figure(
            motion, None, segment, output, edited=edited, frames=frames, keyframes=keyframes,
            constraints=None if args.no_kca else constraints, view=args.view, dpi=args.dpi,
        )  # fmt: skip
    print(output)
    return 0
