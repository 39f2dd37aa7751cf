"""``motionsphere view``: the browser viewer/editor of a capture."""

from __future__ import annotations

import argparse
import ipaddress
import sys
import time
from dataclasses import replace
from pathlib import Path

from ._common import add_profile_argument, fit_hinges_for, load_capture, misfit_advice

_LOOPBACK = {"localhost"}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view",
        help="open a capture in the browser: avatar, Motion-spheres, timeline, edit, export",
        description="Serve an interactive viewer/editor (viser, three.js) for INPUT: the avatar "
        "playing the motion, SHMD and EHMD side by side or overlaid; Motion-spheres of selected "
        "segments with 10° grid, trajectory, twist beads and KCA/KUA shading; a timeline with "
        "play/pause, speed and 'next violation'; key frames (list with reasons, previous/next, "
        "add/remove the current frame, auto-select, rings on the spheres, interpolation mode "
        "and ease); alpha and KCA controls, 'apply edit' per frame or through the key frames "
        "(with the interpolation artefact against the full edit), export of the edited capture "
        "and a PNG of the view into --export-dir. Binds 127.0.0.1 unless --host says otherwise. "
        "Blocks until Ctrl-C.",
    )
    p.add_argument("input", metavar="INPUT", help="capture (.sensors, .npz, .csv, .bvh)")
    p.add_argument("--edited", metavar="EDITED", help="its edit (EHMD) to show beside it")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=int, default=8080, help="TCP port (default 8080)")
    p.add_argument("--export-dir", default="motionsphere-export", metavar="DIR",
                   help="the only directory the viewer writes exports and PNGs to "
                   "(default ./motionsphere-export/)")
    add_profile_argument(p)
    p.set_defaults(func=run)


def _is_loopback(host: str) -> bool:
    if host.lower() in _LOOPBACK:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _check_bindable(host: str, port: int) -> None:
    """Fail early, in one line, if the address cannot be bound.

    viser binds in a background thread and only logs a failure there, which would leave this
    command waiting forever; so try the address first (released at once).
    """
    import socket

    from ..errors import InputError

    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
        family, kind, proto, _name, address = infos[0]
        with socket.socket(family, kind, proto) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            probe.bind(address)
    except OSError as exc:
        raise InputError(None, f"--host/--port: cannot serve on {host}:{port}: "
                         f"{exc.strerror or exc}") from None


def run(args: argparse.Namespace) -> int:
    from ..errors import InputError
    from ..viz.viewer import launch_viewer

    if not 0 <= args.port <= 65535:
        raise InputError(None, f"--port must be 0–65535, got {args.port}", field="port")
    motion, constraints = load_capture(args.input, args.profile)
    # as `edit` does: the straight limb's zero from the data (the viewer checks the fit)
    motion, constraints, _findings, _estimates = fit_hinges_for(motion, constraints)
    edited = None
    if args.edited:
        edited, _ = load_capture(args.edited, None)
        if edited.n_frames != motion.n_frames or len(edited.skeleton) != len(motion.skeleton):
            raise InputError(args.edited, f"has {edited.n_frames} frames × "
                             f"{len(edited.skeleton)} segments, the input "
                             f"{motion.n_frames} × {len(motion.skeleton)}")
        edited = replace(edited, skeleton=motion.skeleton)  # the profile's, if any
    if not _is_loopback(args.host):
        print(f"motionsphere view: warning: serving on {args.host}: anyone who can reach this "
              "address can view and edit the capture and write into the export directory",
              file=sys.stderr)
    _check_bindable(args.host, args.port)
    viewer = launch_viewer(motion, edited=edited, host=args.host, port=args.port,
                           export_dir=args.export_dir, constraints=constraints,
                           title=Path(args.input).name)
    if viewer.hinge_misfit is not None:
        print(f"motionsphere view: warning: {args.input}: the skeleton's hinge does not fit the "
              f"data: {viewer.hinge_misfit}; the edit is not applied: "
              f"{misfit_advice(args.profile, estimate_option=False, written=False)}",
              file=sys.stderr)
    print(f"motionsphere view: {viewer.url} (loaded {motion.n_frames} frames in "
          f"{viewer.load_seconds:.2f} s; exports go to {viewer.export_dir}; Ctrl-C to stop)",
          flush=True)
    try:
        while True:
            time.sleep(0.5)
    finally:
        viewer.stop()
