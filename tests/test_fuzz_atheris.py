"""Coverage-guided fuzzing of every reader with atheris (libFuzzer), a fixed number of inputs.

``test_io_bad_input.py`` fuzzes the parsers with hypothesis (random byte edits of a good file);
atheris adds coverage guidance: it keeps inputs that reach new branches of the (instrumented)
``motionsphere.io`` code, so it digs into the parsers' error paths.  One subprocess fuzzes
every reader (the first byte of an input picks it) until each reader has read ``PER_READER``
inputs, with libFuzzer's seed fixed: the run is the same on a fast or a loaded machine, only
slower.  It starts from the good files of ``tests/data/bad/make_corpus.py``; anything but
:class:`~motionsphere.errors.InputError` escaping a reader is a crash (libFuzzer stops, prints
the traceback, exits non-zero and saves the input in the test's temporary directory).  Skipped
when atheris is not installed (``pip install atheris``; a wheel exists for CPython 3.11 on
x86-64 Linux).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("atheris")

PER_READER = 150  # inputs every reader reads (about 6 s in all on an idle machine)
MAX_SECONDS = 300  # libFuzzer's -max_total_time: only a bound on a run that stops making progress

KINDS = ("sensors", "calibration", "csv", "bvh", "npz", "truth")

# One fuzz target for every reader (one interpreter start, one instrumentation): the first
# byte of an input picks the reader, the rest is the file's content.  Seeds are the good files
# prefixed with their reader's byte, so the mutator starts from every format.
_TARGET = r"""
import json, os, sys
import atheris

with atheris.instrument_imports(include=["motionsphere"]):
    from motionsphere import io
    from motionsphere.errors import InputError

workdir, per_reader = sys.argv[1], int(sys.argv[2])
TARGETS = [  # (file the bytes go to, how it is read); a capture has good calibration beside it
    ("s_Xsens.sensors", io.read),
    ("s_calib_imu_ref.txt", io.totalcapture.read_calibration),  # alone: its own coverage
    ("f.csv", io.read),
    ("f.bvh", io.read),
    ("f.npz", io.read),
    (os.path.join("gt", "gt_skel_gbl_ori.txt"),
     lambda p: io.read_truth(os.path.join(workdir, "gt"))),
]
GOOD = {name: open(os.path.join(workdir, name), "rb").read() for name, _ in TARGETS}
counts = [0] * len(TARGETS)


def one_input(data: bytes) -> None:
    if not data:
        return
    k = data[0] % len(TARGETS)
    if counts[k] >= per_reader:  # this reader has had its inputs; the others go on
        return
    name, read = TARGETS[k]
    path = os.path.join(workdir, name)
    with open(path, "wb") as f:
        f.write(data[1:])
    try:
        read(path)
    except InputError as exc:
        if not str(exc).startswith(workdir):
            raise AssertionError(f"InputError does not name the file: {exc}") from None
    finally:
        with open(path, "wb") as f:  # the other readers need the good file back
            f.write(GOOD[name])
    counts[k] += 1
    done = min(counts) >= per_reader
    if done or sum(counts) % 100 == 0:
        with open(os.path.join(workdir, "counts.json"), "w") as f:
            json.dump(counts, f)
    if done:  # libFuzzer has no stop condition of this kind: end the process here
        print(f"FUZZ-DONE {counts}", file=sys.stderr, flush=True)
        os._exit(0)


atheris.Setup([sys.argv[0], *sys.argv[3:]], one_input)
atheris.Fuzz()
"""


def _load_make_corpus():
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "make_corpus", Path(__file__).parent / "data" / "bad" / "make_corpus.py")
    mc = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("make_corpus", mc)
    spec.loader.exec_module(mc)
    return mc


def _prepare(tmp: Path) -> tuple[Path, Path, Path]:
    """The work directory with a good file for every reader, the seed corpus, artifacts."""
    import io as pyio

    import numpy as np

    from motionsphere import io
    from motionsphere.motion import GroundTruth

    mc = _load_make_corpus()
    work, corpus, artifacts = tmp / "work", tmp / "corpus", tmp / "artifacts"
    for d in (work, corpus, artifacts, work / "gt"):
        d.mkdir(parents=True)
    buf = pyio.BytesIO()
    np.savez(buf, **mc.npz_entries(2))
    m = mc._motion(2, 8)
    io.write_truth(GroundTruth(m, np.zeros((2, 13, 3)), np.zeros((2, 13, 3))), work / "gt")
    (work / "gt" / "truth.npz").unlink()
    good = [mc.sensors_text(2).encode(), mc.REF.encode(), mc.csv_text(2).encode(),
            mc.bvh_text(2).encode(), buf.getvalue(),
            (work / "gt" / "gt_skel_gbl_ori.txt").read_bytes()]
    names = ["s_Xsens.sensors", "s_calib_imu_ref.txt", "f.csv", "f.bvh", "f.npz", None]
    for k, (name, data) in enumerate(zip(names, good, strict=True)):
        if name is not None:
            (work / name).write_bytes(data)
        (corpus / f"seed_{KINDS[k]}").write_bytes(bytes([k]) + data)
    (work / "s_calib_imu_bone.txt").write_bytes(mc.BONE.encode())
    return work, corpus, artifacts


@pytest.fixture(scope="module")
def fuzz_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fuzz")
    work, corpus, artifacts = _prepare(tmp)
    run = subprocess.run(
        [sys.executable, "-c", _TARGET, str(work), str(PER_READER), str(corpus), "-seed=1",
         f"-max_total_time={MAX_SECONDS}", "-timeout=20", "-rss_limit_mb=2048",
         f"-artifact_prefix={artifacts}/", "-print_final_stats=1"],
        capture_output=True, text=True, timeout=MAX_SECONDS + 120, cwd=tmp,
        env={k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"},
    )
    counts = json.loads((work / "counts.json").read_text()) if (work / "counts.json").exists() \
        else [0] * len(KINDS)
    return run, dict(zip(KINDS, counts, strict=True)), artifacts


def test_only_input_errors_escape(fuzz_run):
    run, _, artifacts = fuzz_run
    log = run.stdout + run.stderr
    assert "Uncaught Python exception" not in log, log[-4000:]
    assert run.returncode == 0, log[-4000:]
    assert list(artifacts.iterdir()) == []  # no crashing input saved
    # libFuzzer saw the instrumentation (coverage counters at start-up) and the run got to
    # its end: every reader had its inputs
    inited = [ln for ln in log.splitlines() if "INITED" in ln.split() and "cov:" in ln]
    assert inited, log[-2000:]
    assert "FUZZ-DONE" in log, log[-2000:]


@pytest.mark.parametrize("kind", KINDS)
def test_every_reader_was_fuzzed(fuzz_run, kind):
    _, counts, _ = fuzz_run
    assert counts[kind] == PER_READER, counts
