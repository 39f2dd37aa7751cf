"""The ``motionsphere`` command: one entry point, one module per sub-command.

Each sub-command module in this package defines ``register(subparsers)`` (adds its parser and
sets ``func``) and keeps its heavy imports inside the function it runs, so ``--help`` is quick.
A command line that names its sub-command first (``motionsphere inspect …``) imports only that
module (every command pays the start-up, and the others' modules are not needed to parse it),
``--version`` none; anything else (``--help``, no or an unknown command) builds the whole
parser, so the overview lists every command.
Bad input (:class:`~motionsphere.errors.InputError`, unreadable paths) ends with a one-line
message on stderr and exit code 2, never a traceback.  A reader that goes away (``… | head``)
is not a mistake of the user: no message, exit status 141 (128 + SIGPIPE), as other tools give.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from ..errors import InputError

#: Exit status when stdout's reader has gone: 128 + SIGPIPE (13), what a shell shows for
#: ``cat`` or ``grep`` killed by a closed pipe (spelled out: Windows has no SIGPIPE).
EXIT_BROKEN_PIPE = 141

#: Sub-command modules, in the order ``--help`` lists them.
COMMANDS = (
    "demo", "synth", "inspect", "edit", "eval", "plot", "view", "stream", "replay", "bench",
    "calibrate",
)


def build_parser(commands: Sequence[str] = COMMANDS) -> argparse.ArgumentParser:
    """The ``motionsphere`` parser with the sub-commands ``commands`` (default all; a command
    line of one sub-command parses the same with only that one)."""
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="motionsphere",
        description="Make IMU motion capture kinematically admissible: inspect, edit, "
        "evaluate and view captures on the Motion-sphere.",
    )
    parser.add_argument("--version", action="version", version=f"motionsphere {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in commands:
        importlib.import_module(f"{__name__}.{name}_cmd").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(_commands_for(argv))
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        status = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows up here rather than at interpreter exit
        return status
    except BrokenPipeError:
        return _closed_pipe()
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


def _commands_for(argv: Sequence[str]) -> Sequence[str]:
    """The sub-commands whose parsers ``argv`` can need (their modules are imported)."""
    if argv and argv[0] in COMMANDS:
        return (argv[0],)
    if list(argv) == ["--version"]:
        return ()
    return COMMANDS


def _closed_pipe() -> int:
    """Quietly end after stdout's reader closed the pipe.

    Whatever is still buffered for stdout can never be written; pointing stdout at the null
    device lets the interpreter's final flush succeed instead of printing an error.
    """
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # stdout already closed or not a real file
        pass
    return EXIT_BROKEN_PIPE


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
