"""``motionsphere replay``: send a recorded capture over UDP at its frame rate, one frame each."""

from __future__ import annotations

import argparse
import sys

from ..errors import InputError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "replay",
        help="send a recorded capture as a live UDP stream (to test `stream` without sensors)",
        description="Send INPUT frame by frame, one datagram per frame, at its real frame rate "
        "times --rate (0 = as fast as possible), in the formats of docs/stream.md. Bone "
        "orientations by default (calibration applied, so `stream` needs none); raw IMU "
        "orientations with --raw (the capture's calibration inverted). Missing samples are "
        "left out of their frame.",
    )
    p.add_argument("input", metavar="INPUT", help="capture to send (any format `inspect` reads)")
    p.add_argument("--to", required=True, metavar="HOST:PORT", help="where to send the frames")
    p.add_argument("--rate", type=float, default=1.0, metavar="R",
                   help="speed factor: 1 = real time (default), 2 = twice as fast, 0 = as fast "
                   "as possible")
    p.add_argument("--format", choices=("json", "binary"), default="json",
                   help="datagram format (default json)")
    p.add_argument("--float32", action="store_true",
                   help="binary format with float32 values (default float64)")
    p.add_argument("--raw", action="store_true",
                   help="send raw IMU orientations (needs the capture's calibration)")
    p.add_argument("--max-frames", type=int, metavar="N", help="send at most N frames")
    p.add_argument("--quiet", action="store_true", help="no summary on stderr")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import socket

    from .. import io
    from ..stream import replay_messages, send_scheduled
    from .stream_cmd import parse_address

    to = parse_address(args.to, "--to")
    if not args.rate >= 0.0 or args.rate == float("inf"):
        raise InputError(None, f"--rate {args.rate}: must be a finite number >= 0")
    if args.max_frames is not None and args.max_frames < 0:
        raise InputError(None, "--max-frames must be >= 0")
    motion = io.read(args.input)
    calibration = None
    if args.raw:
        calibration = motion.meta.get("calibration")
        if not calibration or "ref" not in calibration or "bone" not in calibration:
            raise InputError(args.input, "--raw needs the capture's calibration "
                             "(meta['calibration'] with 'ref' and 'bone'); this one has none")
    n = motion.n_frames if args.max_frames is None else min(args.max_frames, motion.n_frames)
    messages = replay_messages(
        motion, binary=args.format == "binary", float64=not args.float32,
        calibration=calibration, frames=n,
    )
    family = socket.AF_INET6 if ":" in to[0] else socket.AF_INET
    with socket.socket(family, socket.SOCK_DGRAM) as sock:
        # Ctrl-C: cli.main prints "motionsphere replay: interrupted" and exits 130.
        report = send_scheduled(sock, to, messages, motion.fps * args.rate)
    if not args.quiet:
        print(f"motionsphere replay: sent {report['sent']} frames to {to[0]}:{to[1]} in "
              f"{report['seconds']:.2f} s ({report['send_errors']} send errors, "
              f"{report['late']} more than a frame late, worst {report['max_late_us']:.0f} µs)",
              file=sys.stderr)
    return 0
