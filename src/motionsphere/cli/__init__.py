"""The ``motionsphere`` command: one entry point, one module per sub-command.

Each sub-command module in this package defines ``register(subparsers)`` (adds its parser and
sets ``func``) and keeps its heavy imports inside the function it runs, so ``--help`` is quick.
Bad input (:class:`~motionsphere.errors.InputError`, unreadable paths) ends with a one-line
message on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from ..errors import InputError

#: Sub-command modules, in the order ``--help`` lists them.
COMMANDS = (
    "demo", "synth", "inspect", "edit", "eval", "plot", "view", "stream", "replay", "bench",
    "calibrate",
)


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="motionsphere",
        description="Make IMU motion capture kinematically admissible: inspect, edit, "
        "evaluate and view captures on the Motion-sphere.",
    )
    parser.add_argument("--version", action="version", version=f"motionsphere {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}_cmd").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"motionsphere {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # unreadable or unwritable paths, a full disk, a port in use …
        where = f"{exc.filename}: " if exc.filename is not None else ""
        reason = exc.strerror or str(exc)
        print(f"motionsphere {args.command}: error: {where}{reason}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"motionsphere {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        # Ctrl-C inside a library's cleanup can surface as another error raised while handling
        # it (zipfile's close under np.savez does): still an interruption, not a crash.
        if _caused_by_interrupt(exc):
            print(f"motionsphere {args.command}: interrupted", file=sys.stderr)
            return 130
        raise


def _caused_by_interrupt(exc: BaseException) -> bool:
    seen: set[int] = set()
    current: BaseException | None = exc
    while current is not None and id(current) not in seen:
        if isinstance(current, KeyboardInterrupt):
            return True
        seen.add(id(current))
        current = current.__cause__ or current.__context__
    return False


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
