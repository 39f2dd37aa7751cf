"""One piece of a command's work in a second process, beside the rest of it.

A single-file ``eval`` spends a fixed share of its time on work that needs nothing else the
command computes (the α sweep: four more edits and position estimates). :func:`start` runs
such a function in a forked child while the parent goes on, and :meth:`Background.result`
collects what it returned; the child inherits the parent's memory (copy-on-write), so the
inputs are not copied or pickled, only the (small) result comes back through a pipe.

Where there is no second CPU, no ``os.fork`` (Windows) or the caller is itself one of
several worker processes (``--jobs N``), the function runs in this process when its result
is asked for: the same calls on the same inputs, so the same result either way. A child
that fails or dies without a result (an exception, killed, out of memory) sends none, and
the function is run again in the parent, which then raises the exception (with its own
traceback) or returns the result.
"""

from __future__ import annotations

import os
import pickle
from collections.abc import Callable
from typing import Any, Generic, TypeVar

T = TypeVar("T")


def second_cpu() -> bool:
    """This process may run on more than one CPU (its affinity, or the CPU count)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0)) > 1
    return (os.cpu_count() or 1) > 1


class Background(Generic[T]):
    """A function running in a forked child (or deferred: see the module docstring)."""

    def __init__(self, fn: Callable[[], T], fork: bool) -> None:
        self._fn = fn
        self._pid: int | None = None
        self._read: int | None = None
        if fork:
            read, write = os.pipe()
            pid = os.fork()
            if pid == 0:  # the child: compute, send, and leave without the parent's exit code
                os.close(read)
                _child(fn, write)
            os.close(write)
            self._pid, self._read = pid, read

    def result(self) -> T:
        """The function's return value (waits for the child); its exception is raised here."""
        if self._read is None:
            return self._fn()
        chunks = []
        with os.fdopen(self._read, "rb") as pipe:
            while chunk := pipe.read(1 << 16):
                chunks.append(chunk)
        os.waitpid(self._pid, 0)
        self._read = self._pid = None
        try:
            return pickle.loads(b"".join(chunks))
        except Exception:  # no result, or a cut one (see the module docstring): run it here
            return self._fn()


def _child(fn: Callable[[], Any], write: int) -> None:
    """Run ``fn`` in the forked child, write its pickled result (nothing if it fails) and
    ``_exit``."""
    code = 1
    try:
        data = pickle.dumps(fn(), protocol=pickle.HIGHEST_PROTOCOL)
        with os.fdopen(write, "wb") as pipe:
            pipe.write(data)
        code = 0
    except BaseException:  # noqa: S110 - the parent runs fn again and raises it itself
        pass
    finally:
        # never return into the parent's code (no atexit, no flush of inherited buffers)
        os._exit(code)


def start(fn: Callable[[], T], *, parallel: bool = True) -> Background[T]:
    """Start ``fn()`` in a forked child when ``parallel`` and the machine allows it (see
    the module docstring); otherwise it runs when :meth:`Background.result` is called."""
    return Background(fn, fork=parallel and hasattr(os, "fork") and second_cpu())
