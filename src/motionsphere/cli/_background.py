"""Part of a command's work in a second process, beside the rest of it.

A single-file ``eval`` spends a good share of its time on work that needs little of what the
rest computes (the α sweep, four more edits and position estimates, and two of the three
position estimates of the report). :func:`start` runs such work — a generator function, whose
values are wanted one after the other — in a forked child while the parent goes on; each
:meth:`Background.next` returns the next value, waiting for it if the child is not that far.
The child inherits the parent's memory (copy-on-write), so the inputs are neither copied
nor pickled; only the values come back, pickled, through a pipe.

Where there is no second CPU, no ``os.fork`` (Windows), less free memory than this process
already uses (the child's own arrays come on top of the memory it shares) or the caller is
itself one of several worker processes (``--jobs N``), the generator runs in this process,
each value computed when it is asked for: the same calls on the same inputs, so the same
values either way. A child that fails or dies (an exception, killed, out of memory) sends
nothing more, and the generator is run again in the parent from the start (the values
already received are skipped), which then raises the exception with its own traceback, or
goes on.
"""

from __future__ import annotations

import os
import pickle
import struct
from collections.abc import Callable, Iterator
from typing import Any

_LENGTH = struct.Struct("<Q")  # each value's pickle is preceded by its length


def second_cpu() -> bool:
    """This process may run on more than one CPU (its affinity, or the CPU count)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0)) > 1
    return (os.cpu_count() or 1) > 1


def memory_for_a_child() -> bool:
    """The free physical memory exceeds this process's peak resident size so far (Linux;
    True where it cannot be told)."""
    try:
        import resource

        free = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux
    except (ImportError, AttributeError, ValueError, OSError):
        return True
    return free > peak


class Background:
    """The values of a generator function computed in a forked child (or here, see the
    module docstring); ``forked`` says which."""

    def __init__(self, fn: Callable[[], Iterator[Any]], fork: bool) -> None:
        self.forked = fork
        self._fn = fn
        self._local: Iterator[Any] | None = None
        self._received = 0
        self._pid: int | None = None
        self._pipe = None
        if fork:
            read, write = os.pipe()
            pid = os.fork()
            if pid == 0:  # the child: compute, send, and never return into the caller
                os.close(read)
                _child(fn, write)
            os.close(write)
            self._pid, self._pipe = pid, os.fdopen(read, "rb")

    def next(self) -> Any:
        """The generator's next value; its exception is raised here."""
        if self._pipe is not None:
            value = self._receive()
            if value is not _NOTHING and value is not _END:
                self._received += 1
                return value
            if self._close() == 0 and value is _END:  # every value sent, ended well
                raise StopIteration
            self._local = self._fn()  # run it here, skipping what the child did send
            for _ in range(self._received):
                next(self._local)
        if self._local is None:
            self._local = self._fn()
        return next(self._local)

    def _receive(self) -> Any:
        head = self._pipe.read(_LENGTH.size)
        if not head:
            return _END
        if len(head) == _LENGTH.size:
            (size,) = _LENGTH.unpack(head)
            data = self._pipe.read(size)
            if len(data) == size:
                try:
                    return pickle.loads(data)
                except Exception:  # noqa: S110 - a cut or corrupt value: computed here instead
                    pass
        return _NOTHING

    def _close(self) -> int:
        """Close the pipe and reap the child; its exit code (negative: killed by a signal)."""
        self._pipe.close()
        _pid, status = os.waitpid(self._pid, 0)
        self._pipe = self._pid = None
        return os.waitstatus_to_exitcode(status)

    def close(self) -> None:
        """Stop the child (if still running) and reap it; values not asked for are dropped."""
        if self._pipe is not None:
            import signal

            os.kill(self._pid, signal.SIGKILL)
            self._close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: S110 - at interpreter exit os may be half torn down
            pass


_NOTHING, _END = object(), object()  # no (whole) value; the child's end of the pipe


def _child(fn: Callable[[], Iterator[Any]], write: int) -> None:
    """Run ``fn``'s generator in the forked child, sending each value, then ``_exit``."""
    code = 1
    try:
        with os.fdopen(write, "wb") as pipe:
            for value in fn():
                data = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
                pipe.write(_LENGTH.pack(len(data)) + data)
                pipe.flush()
        code = 0
    except BaseException:  # noqa: S110 - the parent runs fn again and raises it itself
        pass
    finally:
        # never return into the parent's code (no atexit, no flush of inherited buffers)
        os._exit(code)


def start(fn: Callable[[], Iterator[Any]], *, parallel: bool = True) -> Background:
    """Start the generator ``fn()`` in a forked child when ``parallel`` and the machine
    allows it (see the module docstring); otherwise it runs here, value by value, as
    :meth:`Background.next` asks."""
    return Background(fn, fork=parallel and hasattr(os, "fork") and second_cpu()
                      and memory_for_a_child())
