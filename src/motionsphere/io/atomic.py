"""Atomic file output: every writer in motionsphere goes through :func:`atomic_write`.

A reader of ``path`` sees either the old file or the complete new one, never a partial
file: the data goes to a temporary file in the same directory (so the final rename stays
on one file system), is flushed and ``fsync``-ed, and is then moved over ``path`` with
:func:`os.replace` (atomic on POSIX and Windows).  On *any* exception — including
``KeyboardInterrupt`` from Ctrl-C — the temporary file is removed and ``path`` is left
untouched: an interrupted run leaves no partial file.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any

__all__ = ["atomic_write", "atomic_write_bytes", "sigint_deferred"]


def _umask() -> int:
    # os.umask can only be read by setting it; restore immediately.
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_write(
    path: str | os.PathLike[str],
    mode: str = "w",
    *,
    encoding: str = "utf-8",
    newline: str | None = "",
) -> Iterator[IO[Any]]:
    """Open a temporary file that replaces ``path`` when the ``with`` block succeeds.

    Parameters
    ----------
    path : the final file name.  Its directory must exist.
    mode : ``"w"`` (text) or ``"wb"`` (binary).
    encoding : text encoding (text mode only).
    newline : passed to :func:`open` in text mode; the default ``""`` writes ``"\\n"``
        unchanged on every platform, so output is byte-identical everywhere.

    Yields
    ------
    The open file object.  Write to it; do not close it.  ``handle.name`` is the temporary
    path, for writers that only accept a file name.

    Notes
    -----
    The new file gets the permissions a plain ``open(path, "w")`` would give it
    (``0o666`` minus the umask), not :func:`tempfile.mkstemp`'s private ``0o600``.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_write mode must be 'w' or 'wb', got {mode!r}")
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    # Ctrl-C between creating the temporary file and entering the clean-up below would leave
    # it behind: SIGINT is held back (this thread) until the clean-up is in place.
    blocked = _block_sigint()
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    except OSError as exc:
        _restore_signals(blocked)
        # Name the file the caller asked for, not the temporary one it never heard of
        # (e.g. "out/x.npz: cannot create a file in out (No such file or directory)").
        raise type(exc)(exc.errno, f"cannot create a file in {directory} ({exc.strerror})",
                        str(path)) from None
    tmp = Path(tmp_name)
    try:
        _restore_signals(blocked)  # a Ctrl-C held back arrives here, inside the clean-up
        try:
            os.chmod(fd, 0o666 & ~_umask())
        finally:
            os.close(fd)
        # Reopen by name so ``handle.name`` is the temporary path (callers that can only
        # write to a path, e.g. savefig, may write to ``handle.name`` instead).
        if mode == "wb":
            handle: IO[Any] = open(tmp, "wb")
        else:
            handle = open(tmp, "w", encoding=encoding, newline=newline)
        with handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        # BaseException on purpose: KeyboardInterrupt / SystemExit must not leave a temp file.
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    _fsync_directory(directory)


@contextlib.contextmanager
def sigint_deferred() -> Iterator[None]:
    """Hold Ctrl-C (SIGINT) back in this thread for the block; one that came in the meantime
    raises ``KeyboardInterrupt`` as soon as the block ends.

    For writers that cannot be interrupted halfway: numpy's zip archive, interrupted inside
    an entry, raises ``ValueError`` from its own clean-up in place of the interrupt and, once
    garbage-collected, a traceback on the closed file.  Inside :func:`atomic_write` the
    deferred interrupt then removes the temporary file as any other would.
    """
    blocked = _block_sigint()
    try:
        yield
    finally:
        _restore_signals(blocked)


class _HeldSigint:
    """A Ctrl-C caught and kept while held back, for :func:`_restore_signals` to deliver."""

    def __init__(self, previous) -> None:
        self.previous = previous
        self.frame = None
        self.received = False

    def __call__(self, signum, frame) -> None:
        self.received, self.frame = True, frame


def _block_sigint() -> _HeldSigint | None:
    """Hold SIGINT back: Python's handler is swapped for one that only notes it.

    Python runs signal handlers in the main thread whichever OS thread the kernel picked
    (numpy's BLAS threads take signals too, so blocking SIGINT in this thread's mask alone
    let some through); ``None`` outside the main thread, where handlers cannot be set.
    """
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None
    held = _HeldSigint(signal.getsignal(signal.SIGINT))
    signal.signal(signal.SIGINT, held)
    return held


def _restore_signals(held: _HeldSigint | None) -> None:
    """Put the previous SIGINT handler back and deliver a Ctrl-C that came meanwhile."""
    import signal

    if held is None:
        return
    signal.signal(signal.SIGINT, held.previous)
    if held.received:
        if callable(held.previous):
            held.previous(signal.SIGINT, held.frame)
        elif held.previous == signal.SIG_DFL:
            raise KeyboardInterrupt


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes | Iterable[bytes]) -> Path:
    """Write ``data`` (bytes, or byte pieces — any iterable, consumed as it is written) to
    ``path`` atomically and return the path."""
    with atomic_write(path, "wb") as f:
        if isinstance(data, (bytes, bytearray, memoryview)):
            f.write(data)
        else:
            f.writelines(data)
    return Path(path)


def _fsync_directory(directory: Path) -> None:
    """Make the rename itself durable (best effort; not supported on every platform)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
