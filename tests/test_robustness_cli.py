"""Robustness at the level a user sees: the ``motionsphere`` command on bad, odd and huge inputs.

The reader-level corpus and the hypothesis fuzzing live in ``test_io_bad_input.py``; this file
runs the committed corpus ``tests/data/bad/`` (malformed) and ``tests/data/odd/`` (odd but valid)
through the real command and checks what the user gets (docs/robustness.md):

* bad input: exit code 2, exactly one line on stderr naming the file and the line or field, no
  traceback, nothing written at OUTPUT (no temporary file either), the input unchanged;
* odd input: exit 0, ``inspect --json`` reports the missing frames, ``edit`` writes a readable file;
* ``edit`` never overwrites its input or an existing output without ``--force``; Ctrl-C while it
  writes leaves neither the output nor a temporary file;
* ``edit`` keeps every channel and sensor line it does not edit byte for byte;
* ``view`` binds 127.0.0.1 unless told otherwise and warns when it is.

About 200 command runs: starting a fresh interpreter for each costs ~0.5 s of CPU (numpy, scipy
imports), so the corpus goes through a *prefork runner*: one process imports motionsphere once
and forks a child per command, which runs ``motionsphere/__main__.py`` exactly as
``python -m motionsphere`` does (``runpy``, ``sys.exit`` → exit code, an uncaught exception
printed as a traceback), with its own stdout/stderr files and working directory.
``test_prefork_runner_matches_the_real_command`` checks the runner against real
``sys.executable -m motionsphere`` subprocesses; the interrupt, huge-input and viewer tests use
real subprocesses only.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

DATA = Path(__file__).resolve().parent / "data"
BAD_DIR = DATA / "bad"
ODD_DIR = DATA / "odd"


def _load_corpus_module():
    spec = importlib.util.spec_from_file_location("make_corpus", BAD_DIR / "make_corpus.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["make_corpus"] = module  # dataclasses need the module registered
    spec.loader.exec_module(module)
    return module


mc = _load_corpus_module()
# The case tables, built in memory (no files written): the committed files are checked against
# a regeneration in test_corpus_is_current.
BAD, ODD = mc.BAD, mc.ODD
if not BAD:
    import tempfile

    with tempfile.TemporaryDirectory() as _d:
        mc.build(Path(_d) / "bad", Path(_d) / "odd")

EXIT_BAD_INPUT = 2


# ================================================================== running the command
@dataclass
class Run:
    argv: list[str]
    returncode: int
    stdout: str
    stderr: str

    def lines(self) -> list[str]:
        return self.stderr.splitlines()


_CHILD_ENV = {k: v for k, v in os.environ.items() if k not in ("PYTHONWARNINGS", "COLUMNS")}

_RUNNER = r'''
import json, os, runpy, signal, sys, time, traceback
import numpy, scipy.spatial.transform  # noqa: F401  (the expensive imports, done once)
import motionsphere.cli
from motionsphere import io, metrics, edit, constraints, kinematics  # noqa: F401
import rich.console, rich.table, rich.progress  # noqa: F401
motionsphere.cli.build_parser()  # imports every sub-command module
sys.stdout.write("ready\n"); sys.stdout.flush()
for request in sys.stdin:
    r = json.loads(request)
    sys.stdout.flush(); sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # the child: behave exactly like `python -m motionsphere ARGV`
        code = 1
        try:
            for fd, name, flags in ((0, os.devnull, os.O_RDONLY),
                                    (1, r["out"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC),
                                    (2, r["err"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC)):
                new = os.open(name, flags, 0o644)
                os.dup2(new, fd)
                os.close(new)
            sys.argv = ["motionsphere", *r["argv"]]
            try:
                os.chdir(r["cwd"])
                runpy.run_module("motionsphere", run_name="__main__", alter_sys=True)
                code = 0
            except SystemExit as exc:  # what the interpreter does with sys.exit(x)
                if exc.code is None:
                    code = 0
                elif isinstance(exc.code, int):
                    code = exc.code
                else:
                    print(exc.code, file=sys.stderr)
                    code = 1
            except BaseException:
                traceback.print_exc()
                code = 1
            sys.stdout.flush(); sys.stderr.flush()
        finally:
            os._exit(code)
    deadline = time.monotonic() + r["timeout"]
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            status = -1
            break
        time.sleep(0.002)
    rc = os.waitstatus_to_exitcode(status) if status != -1 else -9
    sys.stdout.write(json.dumps({"rc": rc}) + "\n"); sys.stdout.flush()
'''


class PreforkRunner:
    """One warm interpreter that forks a child per command (see the module docstring)."""

    def __init__(self, workdir: Path) -> None:
        self.workdir = workdir
        self.count = 0
        self.lock = threading.Lock()
        self.log = workdir / "runner.log"
        with open(self.log, "w") as log:
            self.proc = subprocess.Popen(
                [sys.executable, "-c", _RUNNER], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                stderr=log, text=True, env=_CHILD_ENV,
            )
        ready = self.proc.stdout.readline()
        if ready.strip() != "ready":
            raise RuntimeError(f"runner did not start: {ready!r} {self.log.read_text()}")

    def __call__(self, *argv: str, cwd: Path | None = None, timeout: float = 60.0) -> Run:
        with self.lock:
            self.count += 1
            out = self.workdir / f"run{self.count}.out"
            err = self.workdir / f"run{self.count}.err"
            request = {"argv": [str(a) for a in argv], "cwd": str(cwd or self.workdir),
                       "out": str(out), "err": str(err), "timeout": timeout}
            self.proc.stdin.write(json.dumps(request) + "\n")
            self.proc.stdin.flush()
            reply = self.proc.stdout.readline()
        if not reply:
            raise RuntimeError(f"runner died: {self.log.read_text()}")
        rc = json.loads(reply)["rc"]
        return Run([str(a) for a in argv], rc, out.read_text(errors="replace"),
                   err.read_text(errors="replace"))

    def close(self) -> None:
        self.proc.stdin.close()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def real_cli(*argv: str, cwd: Path | None = None, timeout: float = 60.0) -> Run:
    """``python -m motionsphere ARGV`` in a fresh interpreter."""
    p = subprocess.run([sys.executable, "-m", "motionsphere", *map(str, argv)], cwd=cwd,
                       capture_output=True, text=True, timeout=timeout, env=_CHILD_ENV,
                       stdin=subprocess.DEVNULL)
    return Run([str(a) for a in argv], p.returncode, p.stdout, p.stderr)


@pytest.fixture(scope="module")
def cli(tmp_path_factory):
    runner = PreforkRunner(tmp_path_factory.mktemp("runner"))
    yield runner
    runner.close()


@pytest.fixture(scope="module")
def capture(tmp_path_factory) -> Path:
    """A good 3-frame capture (for ground-truth and profile cases), read-only."""
    from motionsphere import io

    path = tmp_path_factory.mktemp("capture") / "good.npz"
    io.write(mc._motion(mc.N_FRAMES, 8), path)
    return path


# ================================================================== helpers
def digest(path: Path) -> dict[str, str]:
    """Hash of a file, or of every file under a directory (relative names)."""
    if path.is_dir():
        return {str(p.relative_to(path)): hashlib.sha256(p.read_bytes()).hexdigest()
                for p in sorted(path.rglob("*")) if p.is_file()}
    return {path.name: hashlib.sha256(path.read_bytes()).hexdigest()} if path.exists() else {}


def related_inputs(path: Path) -> list[Path]:
    """The input and what the reader opens beside it (a capture's calibration files)."""
    out = [path]
    if path.suffix == ".sensors":
        from motionsphere.io.totalcapture import calibration_paths

        out += [p for p in calibration_paths(path) if p.exists()]
    return out


def assert_one_line_error(run: Run, command: str, names: Path, where: str | None) -> None:
    """Exit 2, stdout empty, one stderr line ``motionsphere CMD: error: FILE<where>: …``."""
    assert "Traceback" not in run.stderr, run.stderr
    assert run.returncode == EXIT_BAD_INPUT, (run.argv, run.returncode, run.stderr)
    assert len(run.lines()) == 1, run.stderr
    prefix = f"motionsphere {command}: error: {names}"
    line = run.lines()[0]
    assert line.startswith(prefix), (line, prefix)
    rest = line[len(prefix):]
    if where is None:  # any line or field, or just the file (a missing file, a directory)
        assert re.match(r"(:\d+)?(: field \S+)?: \S", rest), line
    else:
        assert rest.startswith(where + ": "), (line, where)
    assert run.stdout == "", run.stdout


def case_path(case) -> Path:
    return (BAD_DIR if case in BAD else ODD_DIR) / case.file


# ================================================================== the corpus itself
def test_corpus_is_current(tmp_path):
    """The committed files are what make_corpus.py generates (and nothing else is there)."""
    mc.build(tmp_path / "bad", tmp_path / "odd")
    for committed, fresh in ((BAD_DIR, tmp_path / "bad"), (ODD_DIR, tmp_path / "odd")):
        names = {str(p.relative_to(committed)) for p in committed.rglob("*")
                 if p.is_file() and "__pycache__" not in p.parts and p.name != "make_corpus.py"}
        fresh_names = {str(p.relative_to(fresh)) for p in fresh.rglob("*") if p.is_file()}
        assert names == fresh_names, names ^ fresh_names
        for name in sorted(names):
            a, b = committed / name, fresh / name
            if a.suffix == ".npz" and a.read_bytes()[:2] == b"PK" and "truncated" not in name:
                with np.load(a, allow_pickle=True) as fa, np.load(b, allow_pickle=True) as fb:
                    assert fa.files == fb.files, name
                    for k in fa.files:
                        np.testing.assert_array_equal(fa[k], fb[k], err_msg=f"{name}:{k}")
            elif a.suffix != ".npz":
                assert a.read_bytes() == b.read_bytes(), f"{name} differs: re-run make_corpus.py"
    assert len(BAD) >= 40
    readme = (BAD_DIR / "README.md").read_text()
    assert all(f"`{c.file}`" in readme for c in BAD)
    assert all(f"`{c.file}`" in (ODD_DIR / "README.md").read_text() for c in ODD)
    formats = {Path(c.file).suffix or c.kind for c in BAD}
    assert {".sensors", ".csv", ".npz", ".bvh", ".toml", "truth"} <= formats


# ================================================================== bad input
OUTPUT_SUFFIXES = (".npz", ".sensors", ".csv", ".bvh")


@pytest.mark.parametrize("case", BAD, ids=[c.file for c in BAD])
def test_bad_input_fails_well(cli, capture, tmp_path, case):
    path = BAD_DIR / case.file
    names = BAD_DIR / (case.names or case.file)
    inputs = related_inputs(path) + ([path.parent / case.names] if case.names else [])
    before = {str(p): digest(p) for p in inputs}
    listing = sorted(os.listdir(BAD_DIR))
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    suffix = OUTPUT_SUFFIXES[BAD.index(case) % len(OUTPUT_SUFFIXES)]
    out = out_dir / f"edited_Xsens{suffix}"

    if case.kind == "capture":
        runs = [("inspect", cli("inspect", path)), ("edit", cli("edit", path, "-o", out))]
    elif case.kind == "truth":
        runs = [("eval", cli("eval", capture, "--truth", path))]
    else:
        runs = [("inspect", cli("inspect", capture, "--profile", path)),
                ("edit", cli("edit", capture, "-o", out, "--profile", path))]
    for command, run in runs:
        assert_one_line_error(run, command, names, case.where)

    assert list(out_dir.iterdir()) == []  # no output, no temporary file, no calibration files
    assert {str(p): digest(p) for p in inputs} == before
    assert sorted(os.listdir(BAD_DIR)) == listing


def test_missing_input_and_unknown_suffix(cli, tmp_path):
    for argv, names in (
        (("inspect", tmp_path / "nope.sensors"), tmp_path / "nope.sensors"),
        (("edit", tmp_path / "nope.npz", "-o", tmp_path / "o.npz"), tmp_path / "nope.npz"),
        (("inspect", tmp_path / "capture.txt"), tmp_path / "capture.txt"),
        (("inspect", str(tmp_path / "*.sensors")), tmp_path / "*.sensors"),
    ):
        assert_one_line_error(cli(*argv), argv[0], names, None)
    assert sorted(p.name for p in tmp_path.iterdir()) == []


# ================================================================== odd but valid input
@pytest.mark.parametrize("case", ODD, ids=[c.file for c in ODD])
def test_odd_input_works(cli, tmp_path, case):
    from motionsphere import io

    path = ODD_DIR / case.file
    inputs = related_inputs(path)
    before = {str(p): digest(p) for p in inputs}
    run = cli("inspect", path, "--json")
    assert run.returncode == 0, run.stderr
    assert run.stderr == ""
    report = json.loads(run.stdout)
    frames = mc.N_FRAMES if case.frames is None else case.frames
    assert report["frames"] == frames
    for name, n in case.missing.items():
        assert report["segments"][name]["missing_frames"] == n, name

    out = tmp_path / "out" / "edited.npz"
    out.parent.mkdir()
    run = cli("edit", path, "-o", out)
    assert run.returncode == 0, run.stderr
    assert "Traceback" not in run.stderr and "Warning" not in run.stderr, run.stderr
    assert run.stdout.strip() == str(out)
    assert [p.name for p in out.parent.iterdir()] == ["edited.npz"]
    edited, original = io.read(out), io.read(path)
    assert edited.n_frames == frames
    # missing samples stay missing, none is invented
    np.testing.assert_array_equal(np.isnan(edited.orientations).any(-1),
                                  np.isnan(original.orientations).any(-1))
    assert {str(p): digest(p) for p in inputs} == before


def _leg_capture(path: Path, n_frames: int) -> np.ndarray:
    """A long two-segment capture (thigh as the root, shank): knee bending with lateral noise,
    the shank missing in frames 5000–5099 and the thigh in 9000–9049.  Returns orientations."""
    from dataclasses import replace

    from motionsphere import Motion, Skeleton, io, totalcapture_skeleton
    from motionsphere import quaternion as qt

    full = totalcapture_skeleton()
    skel = Skeleton([replace(full["right_upper_leg"], parent=None), full["right_lower_leg"]],
                    name="right-leg")
    t = np.arange(n_frames) / 60.0
    rest = Motion(np.broadcast_to(skel.rest, (1, 2, 4)).copy(), skeleton=skel).local()
    local = np.repeat(rest, n_frames, axis=0)
    _, h, n = skel.hinge_frame("right_lower_leg")
    bend = qt.from_axis_angle(h, np.deg2rad(40.0 + 35.0 * np.sin(t)))
    side = qt.from_axis_angle(n, np.deg2rad(5.0 * np.sin(3.0 * t)))
    local[:, 1] = qt.multiply(side, qt.multiply(bend, local[:, 1]))
    motion = Motion.from_local(local, skel, fps=60.0)
    motion.orientations[5000:5100, 1] = np.nan  # a dropped-out shank sensor
    motion.orientations[9000:9050, 0] = np.nan  # and thigh sensor
    io.write(motion, path)
    return motion.orientations


def test_a_million_frames(tmp_path):
    """10⁶ frames (4.6 h at 60 Hz) through the real command: inspect --json and edit work.

    Two segments (thigh, shank) keep this at ~5 s of CPU: ``inspect`` of a full 13-segment
    body costs ~50 µs per frame on this machine (≈50 s for 10⁶ frames; see docs/robustness.md).
    The edit goes through the chunked path with a progress bar (more than ``CHUNK`` frames).
    """
    from motionsphere import io
    from motionsphere.cli.edit_cmd import CHUNK

    n = 1_000_000
    assert n > CHUNK
    path = tmp_path / "long.npz"
    original = _leg_capture(path, n)
    before = digest(path)
    with ThreadPoolExecutor(2) as pool:
        inspect = pool.submit(real_cli, "inspect", path, "--json", timeout=120)
        edit = pool.submit(real_cli, "edit", path, "-o", tmp_path / "out.npz", timeout=120)
        inspect, edit = inspect.result(), edit.result()
    assert inspect.returncode == 0, inspect.stderr
    report = json.loads(inspect.stdout)
    assert report["frames"] == n
    # the knee angle is missing where the shank or the thigh is
    assert report["segments"]["right_lower_leg"]["missing_frames"] == 150
    assert edit.returncode == 0, edit.stderr
    assert re.search(r"missing frames\s*│\s*150\s*│", edit.stderr), edit.stderr
    out = io.read(tmp_path / "out.npz").orientations
    assert out.shape == (n, 2, 4)
    np.testing.assert_array_equal(np.isnan(out), np.isnan(original))  # none invented
    np.testing.assert_array_equal(out[9000:9050, 1], original[9000:9050, 1])  # passed through
    ok = ~np.isnan(out).any(-1)
    np.testing.assert_allclose(np.linalg.norm(out[ok], axis=-1), 1.0, atol=1e-12)
    assert digest(path) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.npz", "out.npz"]


# ================================================================== the runner is the command
def test_prefork_runner_matches_the_real_command(cli, capture, tmp_path):
    """Same exit code, stdout and stderr as ``sys.executable -m motionsphere`` (a sample)."""
    out = tmp_path / "o.npz"
    sample = [
        ("inspect", BAD_DIR / "tc_truncated_mid_frame_Xsens.sensors"),
        ("edit", BAD_DIR / "csv_unknown_column.csv", "-o", out),
        ("inspect", BAD_DIR / "npz_skeleton_hinge_axis_along_bone.npz"),
        ("edit", BAD_DIR / "bvh_missing_brace.bvh", "-o", out),
        ("eval", capture, "--truth", BAD_DIR / "gt_unknown_joint"),
        ("inspect", ODD_DIR / "tc_all_nan_segment_Xsens.sensors", "--json"),
    ]
    with ThreadPoolExecutor(3) as pool:
        real = list(pool.map(lambda argv: real_cli(*argv, cwd=tmp_path), sample))
    for argv, r in zip(sample, real, strict=True):
        f = cli(*argv, cwd=tmp_path)
        assert (f.returncode, f.stdout, f.stderr) == (r.returncode, r.stdout, r.stderr), argv
    assert [r.returncode for r in real] == [2, 2, 2, 2, 2, 0]
    assert not out.exists()


def test_prefork_runner_reports_a_traceback_like_python(cli, tmp_path):
    """If an exception escaped, the runner would show it as Python does (exit 1, Traceback)."""
    run = cli("inspect", tmp_path / "x.npz", "--profile", tmp_path / "p.toml",
              cwd=tmp_path / "does-not-exist")
    assert run.returncode == 1 and "Traceback" in run.stderr  # chdir failed in the child


# ================================================================== edit's output rules
def _good_capture(directory: Path, stem: str = "s1_walk", text: str | None = None,
                  aux: bool = False) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    return mc._write_capture(directory, stem, text or mc.sensors_text(20, aux=aux), aux=aux)[0]


def test_edit_refuses_to_overwrite_its_input(cli, tmp_path):
    src = _good_capture(tmp_path / "in")
    before = digest(src.parent)
    for output in (src, src.parent / "." / src.name, src.parent.parent / "in" / src.name):
        run = cli("edit", src, "-o", output, "--force")
        assert_one_line_error(run, "edit", output, None)
        assert "INPUT" in run.stderr
    link = tmp_path / "link_Xsens.sensors"
    link.symlink_to(src)
    run = cli("edit", src, "-o", link, "--force")
    assert run.returncode == 2 and len(run.lines()) == 1, run.stderr
    assert digest(src.parent) == before
    run = cli("edit", src, "-o", src, cwd=src.parent)  # relative spelling, no --force
    assert run.returncode == 2 and len(run.lines()) == 1
    assert digest(src.parent) == before


def test_edit_refuses_an_existing_output_without_force(cli, tmp_path):
    src = _good_capture(tmp_path / "in")
    out = tmp_path / "out" / "edited.csv"
    out.parent.mkdir()
    out.write_text("precious\n")
    run = cli("edit", src, "-o", out)
    assert_one_line_error(run, "edit", out, None)
    assert "--force" in run.stderr
    assert out.read_text() == "precious\n"
    assert sorted(p.name for p in out.parent.iterdir()) == ["edited.csv"]
    run = cli("edit", src, "-o", out, "--force")
    assert run.returncode == 0, run.stderr
    assert out.read_text().startswith("frame,time,")
    assert sorted(p.name for p in out.parent.iterdir()) == ["edited.csv"]


def test_edit_rejects_unusable_outputs(cli, tmp_path):
    src = _good_capture(tmp_path / "in")
    (tmp_path / "dir.npz").mkdir()
    for output in (tmp_path / "edited.txt", tmp_path / "dir.npz"):
        assert_one_line_error(cli("edit", src, "-o", output, "--force"), "edit", output, None)
    missing_dir = tmp_path / "no" / "such" / "edited.npz"
    assert_one_line_error(cli("edit", src, "-o", missing_dir), "edit", missing_dir, None)
    assert not (tmp_path / "no").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir.npz", "in"]


def test_edit_refuses_existing_calibration_files_without_force(cli, tmp_path):
    src = _good_capture(tmp_path / "in")
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    other = out_dir / "s9_calib_imu_ref.txt"  # another capture's calibration
    other.write_text(mc.calibration_text(42))
    before = other.read_bytes()
    run = cli("edit", src, "-o", out_dir / "s9_Xsens.sensors")
    assert other.read_bytes() == before
    assert run.returncode == 2


def test_sigint_while_edit_writes_leaves_nothing(tmp_path):
    """Ctrl-C (a real SIGINT to a real ``motionsphere edit``) while the output is being written.

    200 000 frames with an acceleration channel make a ~145 MB NPZ whose write (+ fsync) takes
    ~0.5 s; the test waits until the temporary file appears in the output directory, sends
    SIGINT, and requires exit 130, one 'interrupted' line, and no temporary file left.  The
    output must not exist (or, if the signal raced the final rename, be complete).
    """
    from motionsphere import Motion, io, totalcapture_skeleton

    skel = totalcapture_skeleton()
    n = 200_000
    src = tmp_path / "big.npz"
    io.write(Motion(np.broadcast_to(skel.rest, (n, 13, 4)).copy(), skeleton=skel,
                    channels={"acc": np.zeros((n, 13, 3))}), src)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    out = out_dir / "edited.npz"
    before = digest(src)
    proc = subprocess.Popen([sys.executable, "-m", "motionsphere", "edit", str(src), "-o",
                             str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=_CHILD_ENV)
    seen = None
    try:
        deadline = time.monotonic() + 60
        while proc.poll() is None and time.monotonic() < deadline:
            temps = [n for n in os.listdir(out_dir) if n.endswith(".tmp")]
            if temps:
                seen = temps[0]
                proc.send_signal(signal.SIGINT)
                break
            time.sleep(0.001)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert seen is not None and seen.startswith(".edited.npz."), "never saw the write start"
    # Under load the signal can land after the final rename, even after the process finished
    # its last instruction: then it exits 0 (or 130 after the rename) with a complete output.
    if proc.returncode == 130:
        assert stderr.strip().splitlines()[-1] == "motionsphere edit: interrupted"
    else:  # finished (0) or stopped by the default handler during interpreter shutdown
        assert proc.returncode in (0, -signal.SIGINT), stderr
        assert sorted(os.listdir(out_dir)) == ["edited.npz"]
    assert "Traceback" not in stderr
    left = sorted(os.listdir(out_dir))
    assert not [n for n in left if n.endswith(".tmp")], left
    if left:  # the signal arrived after the rename: the file must then be complete
        assert left == ["edited.npz"] and io.read(out).n_frames == n
    assert digest(src) == before


# ================================================================== nothing lost
@pytest.mark.parametrize("aux", [False, True], ids=["acc", "aux-fields"])
def test_edit_keeps_untouched_channels_and_sensors_byte_for_byte(cli, tmp_path, aux):
    """edit → .sensors: frame lines, separators, line ends, every acc (gyro, mag) field and every
    line of a sensor the edit does not touch are the input's text; only quaternions of the
    edited limbs change; the calibration files are copied exactly."""
    from motionsphere.io.totalcapture import IMU_TO_SEGMENT

    text = mc.sensors_text(40, aux=aux, seed=11).replace("\n", "\r\n")  # CRLF survives too
    src = _good_capture(tmp_path / "in", text=text, aux=aux)
    out = tmp_path / "out" / f"edited_Xsens{'_AuxFields' if aux else ''}.sensors"
    out.parent.mkdir()
    run = cli("edit", src, "-o", out)
    assert run.returncode == 0, run.stderr
    assert sorted(p.name for p in out.parent.iterdir()) == sorted(
        [out.name, "edited_calib_imu_ref.txt", "edited_calib_imu_bone.txt"])
    for kind in ("ref", "bone"):
        assert (out.parent / f"edited_calib_imu_{kind}.txt").read_bytes() == (
            src.parent / f"s1_walk_calib_imu_{kind}.txt").read_bytes()
    a, b = src.read_bytes().split(b"\r\n"), out.read_bytes().split(b"\r\n")
    assert len(a) == len(b)
    edited = {"right_upper_arm", "right_lower_arm", "left_upper_arm", "left_lower_arm",
              "right_upper_leg", "right_lower_leg", "left_upper_leg", "left_lower_leg"}
    changed = set()
    for la, lb in zip(a, b, strict=True):
        fa, fb = la.split(b"\t"), lb.split(b"\t")
        if len(fa) < 8:  # header, frame number, end
            assert la == lb
            continue
        name = fa[0].decode()
        assert fb[0] == fa[0]
        assert fb[5:] == fa[5:], name  # acc (+ gyro, mag): the input's text
        if IMU_TO_SEGMENT[name] in edited:
            changed.add(name) if fb[1:5] != fa[1:5] else None
        else:
            assert lb == la, name  # untouched sensor: the whole line
    assert {IMU_TO_SEGMENT[n] for n in changed} == edited  # the edit did edit every limb


# ================================================================== the viewer's address
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _serve(tmp_path: Path, *extra: str, until: str) -> tuple[subprocess.Popen, list[str],
                                                          list[str], int | None]:
    """Start ``motionsphere view`` on a capture; wait until a line containing ``until`` is
    printed (stdout or stderr, 60 s at most); return the process (still running), its stdout
    and stderr lines so far and the port of the URL it printed (if any)."""
    port = _free_port()
    src = _good_capture(tmp_path / "in")
    proc = subprocess.Popen(
        [sys.executable, "-m", "motionsphere", "view", str(src), "--port", str(port),
         "--export-dir", str(tmp_path / "exports"), *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_CHILD_ENV,
    )
    out: list[str] = []
    err: list[str] = []
    for stream, sink in ((proc.stdout, out), (proc.stderr, err)):
        threading.Thread(target=lambda st=stream, sk=sink: sk.extend(st), daemon=True).start()
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None and not any(
            until in ln for ln in out + err):
        time.sleep(0.05)
    url = [ln for ln in out if ln.startswith("motionsphere view: http")]
    shown = int(re.search(r":(\d+)/", url[0]).group(1)) if url else None
    return proc, out, err, shown


def _stop(proc: subprocess.Popen) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait()


def _listening(port: int) -> list[tuple[str, int]]:
    """(address, port) of the TCP sockets in LISTEN state on ``port`` (from /proc/net)."""
    found = []
    for table, family in (("/proc/net/tcp", 4), ("/proc/net/tcp6", 6)):
        try:
            rows = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            local, state = row.split()[1], row.split()[3]
            addr, p = local.split(":")
            if state != "0A" or int(p, 16) != port:
                continue
            raw = bytes.fromhex(addr)
            if family == 4:
                found.append((socket.inet_ntop(socket.AF_INET, raw[::-1]), int(p, 16)))
            else:
                words = b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4))
                found.append((socket.inet_ntop(socket.AF_INET6, words), int(p, 16)))
    return found


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc/net")
def test_view_binds_loopback_by_default(tmp_path):
    pytest.importorskip("viser")
    proc, out, err, port = _serve(tmp_path, until="motionsphere view: http")
    try:
        assert port is not None, (out, err)
        listening = _listening(port)
        assert proc.poll() is None
    finally:
        rc = _stop(proc)
    assert listening and all(addr in ("127.0.0.1", "::1") for addr, _ in listening), listening
    assert not any("warning" in ln.lower() for ln in err), err
    assert rc == 130 and "Traceback" not in "".join(err)


def test_view_warns_when_told_another_host(tmp_path):
    """A non-loopback --host gets one warning line naming it, before anything is served.

    192.0.2.1 (TEST-NET-1, RFC 5737) is no address of this machine, so nothing is exposed by
    the test: the server cannot bind there (see the next test for what happens then).
    """
    pytest.importorskip("viser")
    proc, out, err, port = _serve(tmp_path, "--host", "192.0.2.1", until="warning")
    rc = _stop(proc)
    warnings = [ln for ln in err if "warning" in ln.lower()]
    assert len(warnings) == 1 and "192.0.2.1" in warnings[0], err
    assert warnings[0].startswith("motionsphere view: warning: serving on 192.0.2.1")
    assert "Traceback" not in "".join(err) and port is None and rc != 0


# ================================================================== parsers not fuzzed elsewhere
# test_io_bad_input.py fuzzes .sensors, calibration, CSV, BVH and NPZ with hypothesis; the
# ground-truth text files and subject profiles are user input too.
_fuzz = settings(max_examples=60, deadline=None,
                 suppress_health_check=[HealthCheck.function_scoped_fixture])


@st.composite
def _mutated(draw, base: bytes) -> bytes:
    """1–6 random byte flips, insertions (also of TOML/number tokens), deletions, truncations."""
    data = bytearray(base)
    tokens = [b"]", b"[", b"=", b"\"", b"nan", b"inf", b"-1e308", b"\n", b"\t", b"{", b",",
              b"[segments.", b"1.5"]
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["flip", "insert", "token", "delete", "truncate"]))
        pos = draw(st.integers(0, max(len(data) - 1, 0)))
        if op == "flip" and data:
            data[pos] = draw(st.integers(0, 255))
        elif op == "insert":
            data[pos:pos] = draw(st.binary(min_size=1, max_size=8))
        elif op == "token":
            data[pos:pos] = draw(st.sampled_from(tokens))
        elif op == "delete" and data:
            del data[pos:pos + draw(st.integers(1, 16))]
        elif op == "truncate":
            del data[pos:]
    return bytes(data)


_PROFILE = (Path(__file__).resolve().parents[1] / "examples" / "profile.toml").read_bytes()


@_fuzz
@given(data=_mutated(_PROFILE))
def test_fuzz_profile(tmp_path, data):
    from motionsphere.constraints import load_profile
    from motionsphere.errors import InputError

    path = tmp_path / "p.toml"
    path.write_bytes(data)
    try:
        load_profile(path)
    except InputError as exc:
        assert str(exc).startswith(str(path)) and "\n" not in str(exc)


_GT = {name: (BAD_DIR / "gt_missing_pos" / name).read_bytes() if name.endswith("ori.txt")
       else (BAD_DIR / "gt_unknown_joint" / name).read_bytes()
       for name in ("gt_skel_gbl_ori.txt", "gt_skel_gbl_pos.txt")}


@_fuzz
@given(which=st.sampled_from(sorted(_GT)), data=st.data())
def test_fuzz_ground_truth(tmp_path, which, data):
    from motionsphere import io
    from motionsphere.errors import InputError

    for name, good in _GT.items():
        (tmp_path / name).write_bytes(good)
    (tmp_path / which).write_bytes(data.draw(_mutated(_GT[which])))
    try:
        io.read_truth(tmp_path)
    except InputError as exc:
        assert str(exc).startswith(str(tmp_path)) and "\n" not in str(exc)


def test_ctrl_c_inside_the_npz_archive_is_an_interrupt_and_leaves_nothing(tmp_path, monkeypatch):
    """A real SIGINT delivered while numpy's zip archive closes an entry (the window where
    zipfile's own clean-up used to raise ValueError over the interrupt, and a traceback on the
    closed file at garbage collection): the write raises KeyboardInterrupt, nothing is left."""
    import gc
    import zipfile

    from motionsphere.io import npz

    close = zipfile._ZipWriteFile.close
    sent = []

    def close_with_ctrl_c(self):
        if not sent:
            sent.append(True)
            os.kill(os.getpid(), signal.SIGINT)
        return close(self)

    monkeypatch.setattr(zipfile._ZipWriteFile, "close", close_with_ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        npz._save(tmp_path / "out.npz", {"a": np.zeros(10), "b": np.ones(5)})
    gc.collect()
    assert sent and os.listdir(tmp_path) == []
