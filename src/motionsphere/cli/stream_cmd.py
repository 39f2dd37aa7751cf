"""``motionsphere stream``: edit a live UDP stream of IMU frames, one datagram in, one out."""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path

from ..errors import InputError
from ._common import add_profile_argument, apply_profile, checked_alpha, fmt, misfit_advice

DEFAULT_PORT = 9763

#: Frames of the fit-check warm-up: 5 s at TotalCapture's 60 Hz, long enough for a few steps
#: or arm swings to show which way the knees and elbows flex.
WARMUP_FRAMES = 300


def parse_address(text: str, option: str, default_host: str = "127.0.0.1") -> tuple[str, int]:
    """``HOST:PORT``, ``:PORT`` or ``PORT`` (IPv6 as ``[::1]:PORT``) → (host, port)."""
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = "", text
    host = host.strip("[]") or default_host
    try:
        number = int(port)
    except ValueError:
        number = -1
    if not 0 <= number <= 65535:
        raise InputError(None, f"{option} {text!r}: expected HOST:PORT with a port 0-65535")
    return host, number


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "stream",
        help="edit a live IMU stream in real time (UDP, one frame per datagram)",
        description="Receive frames over UDP (JSON or the compact binary form, see "
        "docs/stream.md), edit knees and elbows frame by frame exactly as `edit` does, estimate "
        "the pelvis and foot positions live, and forward one edited frame per datagram. Bad "
        "datagrams are counted and dropped, with a line on stderr at most once a second "
        "while it happens; the process never stops on input. A new sender address, frame "
        "numbers jumping back by more than --restart-frames, or 2 s without a frame begin a "
        "new session (its state starts afresh; a line on stderr says so). Ends on "
        "--max-seconds, --max-frames, Ctrl-C or SIGTERM, then writes --stats-json.",
    )
    p.add_argument("--listen", default=f"127.0.0.1:{DEFAULT_PORT}", metavar="HOST:PORT",
                   help=f"address to receive frames on (default 127.0.0.1:{DEFAULT_PORT}; "
                   "port 0 picks a free one, printed on stderr)")
    p.add_argument("--forward", metavar="HOST:PORT",
                   help="where edited frames are sent (default: not sent)")
    p.add_argument("--calib-ref", metavar="FILE",
                   help="TotalCapture calib_imu_ref file: the input is raw IMU orientations")
    p.add_argument("--calib-bone", metavar="FILE",
                   help="TotalCapture calib_imu_bone file (with --calib-ref)")
    p.add_argument("--alpha", type=float, default=1.0, metavar="A",
                   help="split of the correction: 1 = pose preserving (default), 0 = negate "
                   "the lateral swing")
    add_profile_argument(p)
    p.add_argument("--warmup", type=int, default=WARMUP_FRAMES, metavar="N",
                   help=f"the first N frames (default {WARMUP_FRAMES}: 5 s at 60 Hz) pass through "
                   "unedited while the skeleton's knees/elbows are checked against them; if "
                   "they do not fit, frames keep passing through unedited and the run ends "
                   "with exit code 2 (0: no check)")
    p.add_argument("--view", action="store_true",
                   help="show the live Motion-spheres and avatar in the browser viewer")
    p.add_argument("--view-port", type=int, default=8080, metavar="PORT",
                   help="viewer port with --view (default 8080)")
    p.add_argument("--stats-json", metavar="FILE",
                   help="write counters and latency statistics here when the stream ends")
    p.add_argument("--max-seconds", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--max-frames", type=int, metavar="N", help="stop after N edited frames")
    p.add_argument("--max-datagram", type=int, default=16384, metavar="BYTES",
                   help="drop larger datagrams as oversized (default 16384)")
    p.add_argument("--restart-frames", type=int, default=120, metavar="N",
                   help="a frame number more than N below the last begins a new session (a "
                   "restarted sender); up to N below is a late datagram, dropped as "
                   "out_of_order (default 120: 2 s at 60 Hz)")
    p.add_argument("--quiet", action="store_true",
                   help="no session, drop or summary lines on stderr")
    p.set_defaults(func=run)


def _calibration(args: argparse.Namespace) -> dict | None:
    if (args.calib_ref is None) != (args.calib_bone is None):
        raise InputError(None, "--calib-ref and --calib-bone go together")
    if args.calib_ref is None:
        return None
    from ..io.totalcapture import read_calibration

    return {"ref": read_calibration(args.calib_ref), "bone": read_calibration(args.calib_bone)}


def _notice(text: str) -> None:
    print(f"motionsphere stream: {text}", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    from ..skeleton import totalcapture_skeleton
    from ..stream import StreamEditor, StreamServer

    listen = parse_address(args.listen, "--listen")
    forward = None if args.forward is None else parse_address(args.forward, "--forward")
    checked_alpha(args.alpha)
    if args.warmup < 0:
        raise InputError(None, f"--warmup must be 0 or more frames, got {args.warmup}")
    if args.max_datagram < 1:
        raise InputError(None, "--max-datagram must be positive")
    if args.restart_frames < 0:
        raise InputError(None, f"--restart-frames must be >= 0, got {args.restart_frames}")
    if args.stats_json is not None and not Path(args.stats_json).resolve().parent.is_dir():
        raise InputError(args.stats_json, "its directory does not exist")
    calibration = _calibration(args)
    skeleton, constraints = apply_profile(totalcapture_skeleton(), args.profile)
    def _misfit(reason: str) -> None:
        advice = misfit_advice(args.profile, estimate_option=False, written=False)
        print(f"motionsphere stream: error: after the {args.warmup}-frame warm-up: {reason}; "
              f"frames pass through unedited: {advice}", file=sys.stderr, flush=True)

    editor = StreamEditor(skeleton, alpha=args.alpha, calibration=calibration,
                          constraints=constraints, warmup=args.warmup, on_misfit=_misfit)
    viewer = None
    try:
        server = StreamServer(editor, listen, forward, max_datagram=args.max_datagram,
                              restart_frames=args.restart_frames,
                              on_notice=None if args.quiet else _notice)
    except OSError as exc:
        raise InputError(None, f"--listen {args.listen}: {exc.strerror or exc}") from None
    try:
        if args.view:
            from ..stream import LiveView

            viewer = LiveView(skeleton, port=args.view_port)
            server.on_frame = viewer.update
            print(f"motionsphere stream: viewer at {viewer.url}", file=sys.stderr, flush=True)
        host, port = server.address
        if host not in ("127.0.0.1", "::1", "localhost"):
            print(f"motionsphere stream: warning: listening on {host}, not only on this "
                  "machine", file=sys.stderr)
        where = "" if forward is None else f", forwarding to {forward[0]}:{forward[1]}"
        print(f"motionsphere stream: listening on {host}:{port}{where}", file=sys.stderr,
              flush=True)

        def _stop(signum, _frame):  # noqa: ANN001 - signal handler signature
            server.stats.stopped_by = signal.Signals(signum).name
            server.stop()

        previous = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            stats = server.serve(max_seconds=args.max_seconds, max_frames=args.max_frames)
        finally:
            for s, h in previous.items():
                signal.signal(s, h)
        summary = stats.as_dict(editor)
        summary["hinge_fit"] = {"warmup_frames": args.warmup, "misfit": editor.misfit,
                                "pairs": {c: e.zero_dict() for c, e in editor.hinges.items()}}
        if args.stats_json is not None:
            from ..io.atomic import atomic_write

            with atomic_write(args.stats_json) as fh:
                json.dump(summary, fh, indent=2)
                fh.write("\n")
        if not args.quiet:
            lat = summary["latency_us"]["edit"]
            med, p99 = fmt(lat["median"], 0), fmt(lat["p99"], 0)
            print(f"motionsphere stream: {summary['received']} received, {summary['edited']} "
                  f"edited, {summary['forwarded']} forwarded, {summary['dropped_total']} "
                  f"dropped {summary['dropped']}, {summary['sessions']} session(s); "
                  f"edit latency median {med} µs, p99 {p99} µs "
                  f"({summary['stopped_by']})", file=sys.stderr)
    finally:
        server.close()
        if viewer is not None:
            viewer.stop()
    return 2 if editor.misfit is not None else 0
