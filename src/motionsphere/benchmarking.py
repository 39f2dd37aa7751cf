"""Measured performance: what ``motionsphere bench`` and ``benchmarks/*.py`` report.

Everything here runs from an installed package (no files of the source tree are needed):

* :func:`bench_edit`: throughput of :func:`~motionsphere.edit.edit_orientations` (13 segments,
  the four limb pairs, α = 1) on a realistic capture — a synthetic 60 s walk
  (:func:`motionsphere.synth.synthesize`) tiled to the number of frames asked — as the median
  of several runs; side by side the straightforward per-frame implementation of the same edit
  with scipy ``Rotation`` objects (:func:`baseline_edit_orientations`), run on a slice and
  scaled, checked to agree with the fast edit to 1e-9 on that slice;
* :func:`peak_memory_ratio`: the peak of the memory allocated while editing (``tracemalloc``,
  which numpy reports to) relative to the size of the orientation array;
* :func:`bench_io`: TotalCapture ``.sensors`` read (parse + calibration), parse only, write,
  and NPZ read throughput (MB/s of the files), best of a few runs;
* :func:`bench_eval`: the time ``eval`` spends on a 10-minute capture (edit + the full
  report against ground truth; the synthesis is not timed);
* :func:`bench_commands`: what a user waits for — the whole process (start-up, read, work,
  write) of ``inspect``, ``edit`` to ``.sensors`` and to ``.npz`` and ``eval`` with truth on a
  capture as ``synth`` writes it, each with its wall time, peak resident memory (``wait4``'s
  ``ru_maxrss`` of that child), frames per second and the load average when it started;
* :func:`bench_tokenizer`: ``io.read`` of that ``.sensors`` file beside pandas' C tokenizer
  on the same file in the same process (pandas from the optional ``bench`` extra; without it
  the ratio is skipped and said).

Timings are wall clock (``time.perf_counter``).  The machine may be shared: the report
records the load average before and after so that a figure can be judged.
"""

from __future__ import annotations

import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from . import quaternion as qt
from .edit import (
    DEFAULT_CONDITIONING,
    DEFAULT_LAXITY,
    TWIST_EPSILON,
    _checked_conditioning,
    edit_orientations,
    skeleton_lateral_zero,
    zero_share,
)
from .skeleton import JointKind, Skeleton, totalcapture_skeleton

#: Tolerance of the baseline/fast agreement check (radians of quaternion difference).
AGREEMENT_TOL = 1e-9


# ----------------------------------------------------------------------------- input data
def walk_orientations(frames: int, seconds: float = 60.0, seed: int = 0) -> np.ndarray:
    """(frames, 13, 4) sensor orientations: a synthetic walk of ``seconds``, tiled."""
    from .synth import synthesize

    walk = synthesize("walk", seconds=seconds, seed=seed).sensors.orientations
    return np.resize(walk, (frames,) + walk.shape[1:])


# ------------------------------------------------------------------- the per-frame baseline
def baseline_edit_orientations(
    orientations: np.ndarray,
    skeleton: Skeleton,
    *,
    alpha: float = 1.0,
    conditioning: tuple[float, float] = DEFAULT_CONDITIONING,
    laxity: float = DEFAULT_LAXITY,
    lateral_zero: Mapping[str, float] | None = None,
) -> np.ndarray:
    """The edit written the straightforward way: a Python loop over frames and pairs, one
    scipy ``Rotation`` object per rotation (edit module docstring, steps 1–4).

    Only a yardstick for the benchmark (the product never loops over frames in Python); it
    computes what :func:`~motionsphere.edit.edit_orientations` computes, including the
    near-extension and anti-pole fades, the flexion clamp, the forearm twist limit, the input's
    hemisphere and untouched missing samples.
    """
    from scipy.spatial.transform import Rotation as R

    out = np.array(orientations, dtype=np.float64, copy=True)
    lo_c, hi_c = _checked_conditioning(conditioning)
    pairs = []
    for parent, child in skeleton.limb_pairs:
        seg = skeleton[child]
        i_p, i_c = skeleton.index(parent), skeleton.index(child)
        d0, h, n = skeleton.hinge_frame(child)
        pairs.append((
            i_p, i_c, skeleton.bone_axes[i_p], skeleton.bone_axes[i_c], d0, h, n,
            R.from_quat(skeleton.rest_relative(child), scalar_first=True), seg.flexion_range,
            seg.twist_range if seg.kind == JointKind.HINGE_TWIST else None,
            zero_share((lateral_zero or {}).get(child, skeleton_lateral_zero(skeleton, child)),
                       laxity),
        ))
    for t in range(out.shape[0]):
        for i_p, i_c, v_p, v_c, d0, h, n, q_rest, (lo, hi), twist, zeta in pairs:
            pq, cq = out[t, i_p], out[t, i_c]
            if not (np.all(np.isfinite(pq)) and pq.any() and np.all(np.isfinite(cq)) and cq.any()):
                continue  # missing (NaN / all-zero) samples pass through
            rp = R.from_quat(pq, scalar_first=True)
            rc = R.from_quat(cq, scalar_first=True)
            w = (rp.inv() * rc).apply(v_c)
            wd, wh, wn = float(w @ d0), float(w @ h), float(w @ n)
            psi = math.atan2(wh, wn)
            theta = math.atan2(math.hypot(wh, wn), wd)
            sagittal = math.atan2(wn, wd)
            # the twist's least-squares share k² / (k² + μ²), k = ŵ·n̂ ≥ 0, and its penalty
            # μ = sin φ₀ (1 − S(φ_s/φ₀))
            x = min(max(sagittal / lo_c, 0.0), 1.0)
            mu = math.sin(lo_c) * (1.0 - x * x * (3.0 - 2.0 * x))
            share = max(wn, 0.0) ** 2 / (max(wn, 0.0) ** 2 + mu * mu) if mu > 0.0 else 1.0
            z = min(max((math.pi - sagittal - lo_c) / (hi_c - lo_c), 0.0), 1.0)  # anti-pole
            weight = alpha * share * z * z * (3.0 - 2.0 * z)
            # the laxity κ(θ) kept near extension and the azimuth ψ* that keeps it
            u = min(max((theta - lo_c) / (hi_c - lo_c), 0.0), 1.0)
            kappa = laxity * (1.0 - u * u * (3.0 - 2.0 * u))
            k_lo, k_hi = kappa * (zeta - 1.0), kappa * (zeta + 1.0)  # the band κ [ζ − 1, ζ + 1]
            sb = min(max(wh, math.sin(k_lo)), math.sin(k_hi))
            psi_t = math.atan2(sb, math.sqrt(max(math.hypot(wh, wn) ** 2 - sb * sb, 0.0)))
            gamma = weight * (psi - psi_t)
            gamma = 0.0 if abs(gamma) <= TWIST_EPSILON else gamma
            rp_new = rp * R.from_rotvec(gamma * v_p)
            flexion = math.atan2(math.sin(theta) * math.cos(psi - gamma), math.cos(theta))
            lateral = math.asin(min(max(math.sin(theta) * math.sin(psi - gamma), -1.0), 1.0))
            kept = min(max(lateral, k_lo), k_hi)
            flexion = min(max(flexion, lo), hi)
            u_dir = math.cos(kept) * (math.cos(flexion) * d0 + math.sin(flexion) * n)
            u_dir = u_dir + math.sin(kept) * h
            axis = np.cross(d0, u_dir)  # the shortest swing d0 → u_dir (never antiparallel)
            angle = math.atan2(float(np.linalg.norm(axis)), float(d0 @ u_dir))
            norm = float(np.linalg.norm(axis))
            swing = R.from_rotvec(axis / norm * angle) if norm > 0 else R.identity()
            child_rel = swing * q_rest
            if twist is not None:
                residual = (child_rel.inv() * rp_new.inv() * rc).as_quat(scalar_first=True)
                tau = 2.0 * math.atan2(float(residual[1:] @ v_c), residual[0])
                tau = math.atan2(math.sin(tau), math.cos(tau))
                child_rel = child_rel * R.from_rotvec(min(max(tau, twist[0]), twist[1]) * v_c)
            p_new = rp_new.as_quat(scalar_first=True)
            c_new = (rp_new * child_rel).as_quat(scalar_first=True)
            if gamma != 0.0:
                out[t, i_p] = p_new if p_new @ pq >= 0 else -p_new
            out[t, i_c] = c_new if c_new @ cq >= 0 else -c_new
    return out


def quaternion_difference(a: np.ndarray, b: np.ndarray) -> float:
    """max |a − b| over valid samples, sign-insensitive (q and −q are one rotation)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    valid = ~(qt.is_missing(a) | qt.is_missing(b))
    d = np.minimum(np.abs(a - b).max(axis=-1), np.abs(a + b).max(axis=-1))
    return float(d[valid].max(initial=0.0))


# --------------------------------------------------------------------------- measurements
def _median_time(fn: Callable[[], object], repeats: int) -> tuple[float, list[float]]:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def bench_edit(
    frames: int = 1_000_000,
    repeats: int = 5,
    baseline_frames: int = 1000,
    orientations: np.ndarray | None = None,
) -> dict[str, Any]:
    """Edit throughput (median of ``repeats``) and the per-frame scipy baseline.

    Returns ``edit_frames`` and ``edit_frames_per_s``, ``edit_runs_s``, ``baseline_frames``,
    ``baseline_frames_per_s`` (the baseline on the first ``baseline_frames`` frames, scaled),
    ``speedup_vs_baseline`` and ``baseline_max_difference`` (sign-insensitive, ≤ 1e-9 or
    ValueError).
    """
    skeleton = totalcapture_skeleton()
    q = walk_orientations(frames) if orientations is None else orientations
    edit_orientations(q[:1000], skeleton)  # warm up (imports, allocator)
    median, runs = _median_time(lambda: edit_orientations(q, skeleton), repeats)
    part = q[:baseline_frames]
    t0 = time.perf_counter()
    slow = baseline_edit_orientations(part, skeleton)
    baseline_s = time.perf_counter() - t0
    fast, _ = edit_orientations(part, skeleton)
    diff = quaternion_difference(slow, fast)
    if not diff <= AGREEMENT_TOL:
        raise ValueError(f"baseline and fast edit disagree by {diff:g} (> {AGREEMENT_TOL:g})")
    edit_fps = len(q) / median
    base_fps = len(part) / baseline_s
    return {
        "edit_frames": len(q),
        "edit_frames_per_s": edit_fps,
        "edit_runs_s": runs,
        "baseline_frames": len(part),
        "baseline_frames_per_s": base_fps,
        "speedup_vs_baseline": edit_fps / base_fps,
        "baseline_max_difference": diff,
    }


def peak_memory_ratio(frames: int = 1_000_000, orientations: np.ndarray | None = None) -> dict:
    """Peak memory allocated by the edit of ``frames`` frames / bytes of its orientations.

    Measured with ``tracemalloc`` (numpy reports its allocations to it); the input array
    exists before and is not counted; the output array (1×) and the report are.
    """
    skeleton = totalcapture_skeleton()
    q = walk_orientations(frames) if orientations is None else orientations
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        base, _ = tracemalloc.get_traced_memory()
        out, report = edit_orientations(q, skeleton)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    del out, report
    return {"peak_memory_bytes": peak - base, "orientation_bytes": q.nbytes,
            "peak_memory_ratio": (peak - base) / q.nbytes}


def bench_io(seconds: float = 60.0, repeats: int = 3) -> dict[str, float]:
    """TotalCapture ``.sensors`` read/parse/write and NPZ read throughput of a synthetic walk.

    The capture (13 IMUs, quaternions and accelerations, 60 Hz) is written by
    :func:`motionsphere.synth.write_capture`; figures are MB of the file per second, best of
    ``repeats``.  Write = ``io.write`` of the edited capture (every number re-formatted).
    """
    from . import io
    from .edit import edit_motion
    from .io import totalcapture
    from .synth import synthesize, write_capture

    def best(fn: Callable[[], object]) -> float:
        return min(_median_time(fn, 1)[0] for _ in range(repeats))

    capture = synthesize("walk", seconds=seconds, seed=1)
    with tempfile.TemporaryDirectory(prefix="motionsphere-bench-") as tmp:
        d = Path(tmp)
        written = write_capture(capture, d / "in", name="bench")
        sensors = next(p for p in written if p.suffix == ".sensors")
        npz = next(p for p in written if p.name == "bench.npz")
        mb = sensors.stat().st_size / 1e6
        read_s = best(lambda: io.read(sensors))
        parse_s = best(lambda: totalcapture.read_sensors(sensors))
        edited = edit_motion(io.read(sensors)).motion
        out = d / "out"
        out.mkdir()
        write_s = best(lambda: io.write(edited, out / sensors.name))
        out_mb = (out / sensors.name).stat().st_size / 1e6
        npz_mb = npz.stat().st_size / 1e6
        npz_s = best(lambda: io.read(npz))
    return {
        "sensors_frames": capture.sensors.n_frames,
        "sensors_mb": mb,
        "read_mb_per_s": mb / read_s,
        "parse_mb_per_s": mb / parse_s,
        "write_mb_per_s": out_mb / write_s,
        "npz_mb": npz_mb,
        "npz_read_mb_per_s": npz_mb / npz_s,
    }


def bench_eval(seconds: float = 600.0, repeats: int = 1) -> dict[str, float]:
    """Seconds that ``eval`` needs for a capture of ``seconds`` (edit + report with truth).

    What :func:`motionsphere.cli.eval_cmd.evaluate` computes, on the capture in memory:
    :func:`~motionsphere.cli.edit_cmd.edit_capture` then
    :func:`~motionsphere.metrics.compare_report` against the ground truth.
    """
    import argparse

    from .cli.edit_cmd import edit_capture
    from .metrics import compare_report
    from .synth import synthesize

    capture = synthesize("walk", seconds=seconds, seed=2)
    args = argparse.Namespace(alpha=None, clamp_rom=False, estimate_axes=False, profile=None)

    def run() -> None:
        result = edit_capture(capture.sensors, args, None, progress=False)
        compare_report(capture.sensors, result.motion, capture.truth)

    run_s, runs = _median_time(run, repeats)
    return {"eval_frames": capture.sensors.n_frames, "eval_10min_s": run_s}


#: Peak resident memory allowed for inspect, edit and eval on file inputs:
#: MEMORY_BASE_MIB + MEMORY_PER_INPUT × the size of their input files.
MEMORY_BASE_MIB = 150.0
MEMORY_PER_INPUT = 2.0


def _load() -> float | None:
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else None


#: Runs one command and reports it (see :func:`run_process`): a small process forks it, so
#: the command's peak-memory count starts from that small process, not from ours (Linux carries
#: a forked process's high-water mark across ``exec``).  While it runs, the launcher samples the
#: proportional set size (PSS) of the command and every process it forks, summed, every
#: 20 ms: a command that does part of its work in a forked second process shares most of its
#: pages with it copy-on-write, so the sum of their RSS would count those twice, and the
#: command's own ``ru_maxrss`` would not count the second process's own pages at all.
_LAUNCHER = """
import json, os, sys, time

def tree(pid):
    pids = [pid]
    try:
        for task in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{task}/children") as f:
                for child in f.read().split():
                    pids += tree(int(child))
    except OSError:
        pass
    return pids

def pss_kib(pid):
    try:
        with open(f"/proc/{pid}/smaps_rollup") as f:
            for line in f:
                if line.startswith("Pss:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0

t0 = time.perf_counter()
pid = os.fork()
if pid == 0:
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.dup2(null, 2)
    os.execv(sys.argv[1], sys.argv[1:])
sampled = os.path.exists(f"/proc/{os.getpid()}/smaps_rollup")
peak_pss, processes = 0, 1
while True:
    done, status, usage = os.wait4(pid, os.WNOHANG)
    if done:
        break
    if sampled:
        pids = tree(pid)
        processes = max(processes, len(pids))
        peak_pss = max(peak_pss, sum(pss_kib(p) for p in pids))
    time.sleep(0.02)
print(json.dumps({"wall_s": time.perf_counter() - t0, "maxrss_kib": usage.ru_maxrss,
                  "tree_pss_kib": peak_pss if sampled else None, "processes": processes,
                  "exit_code": os.waitstatus_to_exitcode(status)}))
"""


def run_process(argv: list[str], env: dict[str, str] | None = None) -> dict[str, Any]:
    """Run one command to its end: wall seconds, peak memory (MiB) and exit code.

    ``peak_rss_mib`` is ``ru_maxrss`` from :func:`os.wait4` of the command (Linux: KiB): its
    own high-water mark, start-up included (of a process it forked and waited for, the larger
    of the two).  ``peak_tree_pss_mib`` is the largest summed PSS of the command and the
    processes it forked, sampled every 20 ms (Linux; ``None`` elsewhere), with ``processes``
    the most seen at once; ``peak_memory_mib`` is the larger of the two figures, the one the
    memory bound is judged by.  The command runs with Python's bytecode cache on (as a user's
    does, whatever ``PYTHONDONTWRITEBYTECODE`` says here); it is forked by a small launcher
    process so that the mark does not start from this (large) process's.
    """
    load = _load()
    # With the bytecode cache off every command would recompile its ~30 modules (0.2-0.5 s):
    # a user's Python writes and reuses .pyc files, so the timed process does too.
    env = {k: v for k, v in (os.environ if env is None else env).items()
           if k != "PYTHONDONTWRITEBYTECODE"}
    done = subprocess.run([sys.executable, "-c", _LAUNCHER, *argv], env=env, check=True,
                          capture_output=True, text=True)
    r = json.loads(done.stdout)
    rss = r["maxrss_kib"] / 1024.0
    pss = None if r["tree_pss_kib"] is None else r["tree_pss_kib"] / 1024.0
    return {"wall_s": r["wall_s"], "peak_rss_mib": rss, "peak_tree_pss_mib": pss,
            "processes": r["processes"], "peak_memory_mib": max(rss, pss or 0.0),
            "exit_code": r["exit_code"], "load_average": load}


def memory_text(c: dict[str, Any]) -> str:
    """A command's memory figures: its peak RSS, the summed PSS of its processes, the bound."""
    pss = c.get("peak_tree_pss_mib")
    tree = "" if pss is None else (f", {c['processes']} process"
                                   f"{'es' if c['processes'] > 1 else ''} {pss:.0f} MiB PSS")
    return (f"peak {c['peak_rss_mib']:.0f} MiB RSS{tree} (judged {c['peak_memory_mib']:.0f}, "
            f"bound {c['memory_bound_mib']:.0f})")


def command_lines(sensors: Path, truth: Path, out: Path) -> dict[str, list[str]]:
    """The ``motionsphere`` arguments :func:`bench_commands` times, by name."""
    return {
        "inspect": ["inspect", str(sensors), "--json"],
        "edit_sensors": ["edit", str(sensors), "-o", str(out / "edited_Xsens.sensors"),
                         "--force"],
        "edit_npz": ["edit", str(sensors), "-o", str(out / "edited.npz"), "--force"],
        "eval": ["eval", str(sensors), "--truth", str(truth), "--json"],
    }


def bench_commands(
    seconds: float = 600.0,
    repeats: int = 1,
    python: str | None = None,
    env: dict[str, str] | None = None,
    directory: str | os.PathLike[str] | None = None,
) -> dict[str, Any]:
    """Whole-process wall time and peak memory of inspect / edit / eval on a synthetic walk.

    The capture is written by ``motionsphere synth --motion walk --seconds S --seed 3`` (60 Hz;
    S = ``seconds``) into ``directory`` (a temporary one by default; an existing capture there
    is reused), in its own process so that this one stays small.  Each command runs
    ``repeats`` times in a fresh ``python -m motionsphere`` (``python``: another interpreter,
    ``env``: e.g. a ``PYTHONPATH`` of another checkout); the figures are those of the fastest
    run.  ``memory_bound_mib`` is
    :data:`MEMORY_BASE_MIB` + :data:`MEMORY_PER_INPUT` × the input files (the ``.sensors`` file
    and its calibration; for eval also the two truth files).
    """
    python = python or sys.executable
    with tempfile.TemporaryDirectory(prefix="motionsphere-bench-") as tmp:
        base = Path(directory) if directory is not None else Path(tmp)
        capture_dir = base / "capture"
        sensors = capture_dir / "s1_walk_Xsens.sensors"
        if not sensors.exists():  # by the command itself, in its own process (ours stays small)
            subprocess.run([sys.executable, "-m", "motionsphere", "synth", "-o", str(capture_dir),
                            "--motion", "walk", "--seconds", f"{seconds:g}", "--seed", "3"],
                           check=True, capture_output=True)
        out = Path(tmp) / "out"
        out.mkdir()
        frames = int(round(seconds * 60.0))
        inputs = [sensors, *sensors.parent.glob("s1_walk_calib_imu_*.txt")]
        truth = [capture_dir / "gt_skel_gbl_ori.txt", capture_dir / "gt_skel_gbl_pos.txt"]
        mib = 2.0**20
        results: dict[str, Any] = {}
        for name, args in command_lines(sensors, capture_dir, out).items():
            runs = [run_process([python, "-m", "motionsphere", *args], env)
                    for _ in range(repeats)]
            best = min(runs, key=lambda r: r["wall_s"])
            if best["exit_code"] != 0:
                raise RuntimeError(f"motionsphere {' '.join(args)} exited {best['exit_code']}")
            size = sum(p.stat().st_size for p in inputs + (truth if name == "eval" else []))
            results[name] = {
                **best,
                "frames_per_s": frames / best["wall_s"],
                "input_mib": size / mib,
                "memory_bound_mib": MEMORY_BASE_MIB + MEMORY_PER_INPUT * size / mib,
                "command": "motionsphere " + " ".join(args),
            }
        tokenizer = bench_tokenizer(sensors, python=python, env=env)
        sensors_mib = sensors.stat().st_size / mib
    return {"commands_frames": frames, "commands_seconds": seconds,
            "sensors_mib": sensors_mib, "commands": results, **tokenizer}


#: Times ``io.read`` of a ``.sensors`` file and pandas' C tokenizer on it, interleaved, in
#: the process that runs it (so with the ``motionsphere`` that process imports); prints JSON.
_TOKENIZER_SCRIPT = """
import json, sys, time
from motionsphere import io
path, repeats = sys.argv[1], int(sys.argv[2])
try:
    import pandas as pd
except ImportError:
    pd = None
read_s, tok_s = [], []
for _ in range(repeats):
    t0 = time.perf_counter()
    io.read(path)
    read_s.append(time.perf_counter() - t0)
    if pd is not None:
        t0 = time.perf_counter()
        pd.read_csv(path, sep="\\t", header=None, skiprows=1, names=list(range(8)), engine="c")
        tok_s.append(time.perf_counter() - t0)
print(json.dumps({"read_s": min(read_s), "tokenizer_s": min(tok_s) if tok_s else None,
                  "pandas": pd.__version__ if pd is not None else None}))
"""


def bench_tokenizer(
    sensors: str | os.PathLike[str],
    repeats: int = 3,
    python: str | None = None,
    env: dict[str, str] | None = None,
) -> dict[str, Any]:
    """``io.read`` of a ``.sensors`` capture beside pandas' C tokenizer on the same file.

    The tokenizer: ``pandas.read_csv(path, sep="\\t", header=None, skiprows=1, names=8 columns,
    engine="c")`` (frame-number lines read as short rows) — parsing only, no checks, no
    calibration, which ``read`` also does.  Best of ``repeats``, interleaved, in a fresh process
    (``python`` / ``env``: another checkout's ``io.read``).  Without pandas
    (``pip install motionsphere[bench]``) the ratio is ``None`` and ``tokenizer_note`` says so.
    """
    path = Path(sensors)
    done = subprocess.run([python or sys.executable, "-c", _TOKENIZER_SCRIPT, str(path),
                           str(repeats)], env=env, check=True, capture_output=True, text=True)
    r = json.loads(done.stdout)
    out: dict[str, Any] = {"read_s": r["read_s"],
                           "read_sensors_mb_per_s": path.stat().st_size / 1e6 / r["read_s"]}
    if r["tokenizer_s"] is None:
        out.update(tokenizer_s=None, read_vs_tokenizer=None,
                   tokenizer_note="pandas is not installed (pip install motionsphere[bench]): "
                   "no C-tokenizer ratio")
    else:
        out.update(tokenizer_s=r["tokenizer_s"], read_vs_tokenizer=r["read_s"] / r["tokenizer_s"],
                   tokenizer_note=f"pandas {r['pandas']} read_csv, C engine")
    return out


def run_all(quick: bool = False, progress: Callable[[str], None] | None = None) -> dict:
    """Every figure of ``motionsphere bench`` (``--quick``: 10⁵ instead of 10⁶ edit frames and
    the whole commands on a 1-minute instead of the 10-minute capture: not the headline).

    Keys (every one is listed in docs/reports.md): ``edit_frames_per_s``,
    ``baseline_frames_per_s``, ``speedup_vs_baseline``,
    ``parse_mb_per_s``, ``read_mb_per_s``, ``write_mb_per_s``, ``npz_read_mb_per_s``,
    ``peak_memory_ratio``, ``eval_10min_s``, ``commands`` (:func:`bench_commands`),
    ``read_vs_tokenizer`` (:func:`bench_tokenizer`) and the details.
    """
    say = progress or (lambda _msg: None)
    frames = 100_000 if quick else 1_000_000
    load_before = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    say(f"preparing {frames:,} frames of walking")
    q = walk_orientations(frames)
    say("edit throughput and the per-frame scipy baseline")
    figures: dict[str, Any] = {"quick": quick}
    figures.update(bench_edit(frames, repeats=3 if quick else 5,
                              baseline_frames=300 if quick else 1000, orientations=q))
    say("peak memory of the edit")
    figures.update(peak_memory_ratio(frames, orientations=q))
    del q
    say("TotalCapture .sensors and NPZ I/O")
    figures.update(bench_io(seconds=20.0 if quick else 60.0, repeats=2 if quick else 3))
    say("eval of a 10-minute capture")
    figures.update(bench_eval(600.0))
    minutes = 1 if quick else 10
    say(f"whole commands on a {minutes}-minute capture, and read beside the C tokenizer")
    figures.update(bench_commands(60.0 * minutes))
    figures["load_average"] = [load_before, _load() if load_before is not None else None]
    figures["cpu_count"] = os.cpu_count()
    return figures
