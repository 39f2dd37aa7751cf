"""cli._background: a function run in a forked child gives what it gives in this process."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest

from motionsphere.cli import _background

needs_fork = pytest.mark.skipif(not (hasattr(os, "fork") and _background.second_cpu()),
                                reason="needs os.fork and a second CPU")


def _work() -> dict:
    rng = np.random.default_rng(3)
    x = rng.normal(size=(2000, 3))
    return {"pid": os.getpid(), "sum": np.cumsum(x, axis=0), "label": "α"}


@needs_fork
def test_forked_result_is_the_in_process_one():
    bg = _background.start(_work)
    assert bg._pid is not None and bg._pid != os.getpid()  # really another process
    got = bg.result()
    want = _work()
    assert got["pid"] != os.getpid()
    assert got["sum"].tobytes() == want["sum"].tobytes() and got["label"] == "α"


def test_not_parallel_runs_here_when_asked():
    calls = []

    def fn() -> int:
        calls.append(os.getpid())
        return 7

    bg = _background.start(fn, parallel=False)
    assert calls == []  # deferred until the result is asked for
    assert bg.result() == 7 and calls == [os.getpid()]


@needs_fork
def test_a_failing_child_raises_in_the_parent():
    parent = os.getpid()

    def fn() -> None:
        raise ValueError(f"bad input in {'child' if os.getpid() != parent else 'parent'}")

    bg = _background.start(fn)
    with pytest.raises(ValueError, match="bad input in parent"):  # re-run here, raised here
        bg.result()


@needs_fork
def test_a_killed_child_is_computed_again_here():
    parent = os.getpid()

    def fn() -> str:
        if os.getpid() != parent:
            os.kill(os.getpid(), signal.SIGKILL)  # as the out-of-memory killer would
        return "computed in the parent"

    assert _background.start(fn).result() == "computed in the parent"
