"""cli._background: a generator run in a forked child gives what it gives in this process."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest

from motionsphere.cli import _background

needs_fork = pytest.mark.skipif(not (hasattr(os, "fork") and _background.second_cpu()),
                                reason="needs os.fork and a second CPU")


def _work():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(2000, 3))
    yield {"pid": os.getpid(), "sum": np.cumsum(x, axis=0), "label": "α"}
    yield np.linalg.norm(x, axis=1).max()


@needs_fork
def test_forked_values_are_the_in_process_ones():
    bg = _background.start(_work)
    assert bg.forked and bg._pid != os.getpid()  # really another process
    first, second = bg.next(), bg.next()
    want = list(_work())
    assert first["pid"] != os.getpid() and first["label"] == "α"
    assert first["sum"].tobytes() == want[0]["sum"].tobytes() and second == want[1]
    with pytest.raises(StopIteration):
        bg.next()
    assert bg._pid is None  # reaped


def test_not_parallel_runs_here_value_by_value():
    calls = []

    def fn():
        calls.append("first")
        yield 1
        calls.append("second")
        yield 2

    bg = _background.start(fn, parallel=False)
    assert calls == []  # nothing before the first value is asked for
    assert bg.next() == 1 and calls == ["first"]
    assert bg.next() == 2 and calls == ["first", "second"]


@needs_fork
def test_a_failing_child_raises_in_the_parent_after_its_values():
    parent = os.getpid()

    def fn():
        yield "sent by the child" if os.getpid() != parent else "computed again here"
        raise ValueError(f"bad input in {'child' if os.getpid() != parent else 'parent'}")

    bg = _background.start(fn)
    assert bg.next() == "sent by the child"
    with pytest.raises(ValueError, match="bad input in parent"):  # re-run here, raised here
        bg.next()


@needs_fork
def test_a_killed_child_is_computed_again_here():
    parent = os.getpid()

    def fn():
        yield "from the child" if os.getpid() != parent else "again here"
        if os.getpid() != parent:
            os.kill(os.getpid(), signal.SIGKILL)  # as the out-of-memory killer would
        yield "computed in the parent"

    bg = _background.start(fn)
    assert bg.next() == "from the child"
    assert bg.next() == "computed in the parent"


@needs_fork
def test_a_child_whose_values_are_not_wanted_is_stopped():
    def fn():
        yield 1
        while True:  # would never end on its own
            pass
        yield 2  # pragma: no cover

    bg = _background.start(fn)
    pid = bg._pid
    assert bg.next() == 1
    bg.close()
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, os.WNOHANG)  # already reaped


@needs_fork
def test_no_child_without_the_memory_for_it(monkeypatch):
    monkeypatch.setattr(_background, "memory_for_a_child", lambda: False)
    bg = _background.start(_work)
    assert not bg.forked and bg._pid is None
    assert bg.next()["pid"] == os.getpid()  # computed here


def test_memory_for_a_child_compares_free_memory_with_this_process():
    import resource

    free = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    assert _background.memory_for_a_child() is (free > peak)
