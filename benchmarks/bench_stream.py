"""Benchmark of the real-time stream: in-process and loopback end-to-end latency.

* In-process: :meth:`StreamEditor.push` per 13-sensor frame (dict of TotalCapture IMU names;
  bone orientations, and raw IMU orientations with a calibration), median / p99 / max in µs.
* End to end: ``replay`` (a child process, the library's scheduler) → ``motionsphere stream``
  (a subprocess) → a receiver (this process), on 127.0.0.1, at each rate for ``seconds``:
  latency from the send call to the receipt of the edited frame (µs), frames lost, and the
  CPU share of one core of the stream process (``/proc/PID/stat`` over the sending window;
  the stream's own ``--stats-json`` figure is reported too).

Targets: in-process p99 ≤ 200 µs, end-to-end p99 ≤ 2 ms, zero frames lost at 120 Hz, under a
quarter of a core.  ``run_benchmark()`` returns the figures as a dict (for ``motionsphere
bench``); ``main()`` prints them.

    python benchmarks/bench_stream.py --seconds 60            # the full run
    python benchmarks/bench_stream.py --seconds 20 --json     # shorter, JSON on stdout
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import select
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from motionsphere import Motion, totalcapture_skeleton
from motionsphere import quaternion as qt
from motionsphere.stream import (
    StreamEditor,
    raw_from_bone,
    replay_messages,
    send_scheduled,
)

TARGETS = {"inprocess_p99_us": 200.0, "e2e_p99_us": 2000.0, "lost_at_120": 0, "cpu_share": 0.25}
IMUS = ("Head", "Sternum", "Pelvis", "L_UpArm", "R_UpArm", "L_LowArm", "R_LowArm", "L_UpLeg",
        "R_UpLeg", "L_LowLeg", "R_LowLeg", "L_Foot", "R_Foot")


def synthetic_motion(n_frames: int, fps: float, seed: int = 0) -> Motion:
    """Smooth motion: every joint oscillates about the attention pose (not admissible)."""
    rng = np.random.default_rng(seed)
    skel = totalcapture_skeleton()
    s = len(skel)
    t = np.arange(n_frames)[:, None, None] / fps
    amp = rng.uniform(0.1, 0.6, size=(1, s, 3))
    freq = rng.uniform(0.3, 1.5, size=(1, s, 3))
    phase = rng.uniform(0, 2 * np.pi, size=(1, s, 3))
    local_rest = Motion(skel.rest[None], skeleton=skel).local()
    local = qt.multiply(qt.exp(amp * np.sin(2 * np.pi * freq * t + phase)), local_rest)
    return Motion.from_local(local, skel, fps=fps)


def _stats(us: np.ndarray) -> dict[str, float | int]:
    if us.size == 0:
        return {"count": 0, "median": None, "p99": None, "max": None}
    return {"count": int(us.size), "median": float(np.median(us)),
            "p99": float(np.percentile(us, 99)), "max": float(us.max())}


def bench_inprocess(frames: int = 20000, seed: int = 0, realtime: bool = False) -> dict[str, dict]:
    """Latency of ``StreamEditor.push`` per 13-sensor frame, bone and raw+calibration input."""
    motion = synthetic_motion(frames, 120.0, seed)
    skel = motion.skeleton
    imu_of = {"head": "Head", "chest": "Sternum", "pelvis": "Pelvis"}
    for imu in IMUS:
        from motionsphere.io.totalcapture import IMU_TO_SEGMENT

        imu_of[IMU_TO_SEGMENT[imu]] = imu
    names = [imu_of[n] for n in skel.names]
    rng = np.random.default_rng(seed + 1)
    calib = {k: {imu: qt.normalize(rng.normal(size=4)) for imu in IMUS} for k in ("ref", "bone")}
    out = {}
    for label, data, calibration in (
        ("bone", motion.orientations, None),
        ("raw_calibrated", raw_from_bone(motion.orientations, skel, calib), calib),
    ):
        editor = StreamEditor(skel, calibration=calibration)
        rows = [dict(zip(names, [tuple(q) for q in row], strict=True)) for row in data.tolist()]
        for i in range(200):  # warm up
            editor.push(i, 0.0, rows[i])
        editor.reset()
        lat = np.empty(len(rows))
        cpu = np.empty(len(rows))
        if realtime:
            _set_realtime(True)
        clock, cpu_clock = time.perf_counter_ns, time.thread_time_ns
        for i, row in enumerate(rows):
            c0, t0 = cpu_clock(), clock()
            editor.push(i, i / 120.0, row)
            t1, c1 = clock(), cpu_clock()
            lat[i] = (t1 - t0) / 1e3
            cpu[i] = (c1 - c0) / 1e3
        if realtime:
            _set_realtime(False)
        out[label] = _stats(lat)
        # CPU time of the thread per push: the code's own cost, without the time the process
        # was preempted on a busy machine (wall-clock figures above include that)
        out[label + "_thread_cpu"] = _stats(cpu)
    return out


def _cpu_seconds(pid: int) -> float | None:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _set_realtime(enabled: bool) -> None:
    """SCHED_FIFO priority 10 for this process (needs privileges), or back to SCHED_OTHER."""
    if enabled:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
    else:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def _sender(address, n_frames, rate, fmt, send_times, done, seed, realtime=False) -> None:
    if realtime:
        _set_realtime(True)
    motion = synthetic_motion(n_frames, float(rate), seed)
    msgs = replay_messages(motion, binary=fmt == "binary")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        def on_sent(i: int, t: float) -> None:
            send_times[i] = t

        report = send_scheduled(sock, tuple(address), msgs, float(rate), on_sent=on_sent)
    done.put(report)


def _start_stream(
    rx_port: int, stats: Path, seconds: float, realtime: bool = False
) -> tuple[subprocess.Popen, int]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "motionsphere", "stream", "--listen", "127.0.0.1:0",
         "--forward", f"127.0.0.1:{rx_port}", "--stats-json", str(stats),
         "--max-seconds", str(seconds + 30), "--quiet"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        preexec_fn=(lambda: _set_realtime(True)) if realtime else None,
    )
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stderr], [], [], 0.5)
        if ready:
            line = proc.stderr.readline()
            if "listening on" in line:
                return proc, int(line.split("listening on ")[1].split(",")[0].rsplit(":", 1)[1])
            if not line:
                break
    proc.kill()
    raise RuntimeError("motionsphere stream did not start")


def bench_loopback(
    rate: float, seconds: float, fmt: str = "json", seed: int = 0, realtime: bool = False
) -> dict:
    """replay → stream → receiver over 127.0.0.1 at ``rate`` Hz for ``seconds``.

    ``realtime`` runs the three processes under SCHED_FIFO (as a live deployment would,
    e.g. ``chrt -f 10 motionsphere stream …``), so other load on the machine does not preempt
    them; it needs the privilege to do so.
    """
    n = int(round(rate * seconds))
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
    rx.bind(("127.0.0.1", 0))
    recv_times = np.full(n, np.nan)
    with tempfile.TemporaryDirectory() as tmp:
        stats_path = Path(tmp) / "stats.json"
        proc, port = _start_stream(rx.getsockname()[1], stats_path, seconds, realtime)
        ctx = mp.get_context("fork")
        send_times = ctx.RawArray("d", n)
        done = ctx.Queue()
        sender = ctx.Process(target=_sender,
                             args=(("127.0.0.1", port), n, rate, fmt, send_times, done, seed,
                                   realtime))
        if realtime:
            _set_realtime(True)
        cpu0, wall0 = _cpu_seconds(proc.pid), time.perf_counter()
        sender.start()
        received = duplicates = 0
        deadline = time.perf_counter() + seconds + 10
        buf = bytearray(1 << 16)
        while received < n and time.perf_counter() < deadline:
            ready, _, _ = select.select([rx], [], [], 0.2)
            if not ready:
                if not sender.is_alive() and time.perf_counter() > wall0 + seconds + 2:
                    break
                continue
            nbytes = rx.recv_into(buf)
            t = time.perf_counter()
            data = bytes(buf[:nbytes])
            if data[:4] == b"MSPH":
                frame = int.from_bytes(data[8:12], "little")
            else:
                frame = json.loads(data)["frame"]
            if 0 <= frame < n:
                if np.isnan(recv_times[frame]):
                    recv_times[frame] = t
                    received += 1
                else:
                    duplicates += 1
        cpu1, wall1 = _cpu_seconds(proc.pid), time.perf_counter()
        if realtime:
            _set_realtime(False)
        sender.join(10)
        report = done.get(timeout=10) if sender.exitcode == 0 else {}
        proc.send_signal(signal.SIGTERM)
        try:
            proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
        stream_stats = json.loads(stats_path.read_text()) if stats_path.exists() else {}
    rx.close()
    sent = np.frombuffer(send_times, dtype=np.float64)
    ok = ~np.isnan(recv_times)
    lat = (recv_times[ok] - sent[ok]) * 1e6
    cpu_share = None if cpu0 is None or cpu1 is None else (cpu1 - cpu0) / (wall1 - wall0)
    return {
        "rate_hz": rate,
        "seconds": seconds,
        "realtime": realtime,
        "format": fmt,
        "frames_sent": int(report.get("sent", 0)),
        "frames_received": int(received),
        "frames_lost": int(n - received),
        "duplicates": int(duplicates),
        "latency_us": _stats(lat),
        "sender_late_frames": report.get("late"),
        "sender_max_late_us": report.get("max_late_us"),
        "stream_cpu_share": cpu_share,
        "stream_stats_cpu_share": stream_stats.get("cpu_share"),
        "stream_server_latency_us": stream_stats.get("latency_us", {}).get("server"),
        "stream_edit_latency_us": stream_stats.get("latency_us", {}).get("edit"),
        "stream_dropped": stream_stats.get("dropped"),
    }


def run_benchmark(
    seconds: float = 60.0,
    rates: tuple[float, ...] = (60.0, 120.0),
    frames: int = 20000,
    fmt: str = "json",
    realtime: bool = False,
) -> dict:
    """All stream figures as one dict (``inprocess`` and ``loopback`` per rate, ``targets``)."""
    result: dict = {"load_average_before": os.getloadavg()[0], "cores": os.cpu_count(),
                    "realtime": realtime,
                    "inprocess_us": bench_inprocess(frames, realtime=realtime)}
    result["loopback"] = {f"{r:g}hz": bench_loopback(r, seconds, fmt, realtime=realtime)
                          for r in rates}
    p99 = result["inprocess_us"]["bone"]["p99"]
    checks = {"inprocess_p99_le_200us": p99 is not None and p99 <= 200.0}
    for key, lb in result["loopback"].items():
        lp99 = lb["latency_us"]["p99"]
        checks[f"{key}_e2e_p99_le_2ms"] = lp99 is not None and lp99 <= 2000.0
        cpu = lb["stream_cpu_share"]
        checks[f"{key}_cpu_under_quarter_core"] = cpu is not None and cpu < 0.25
    if "120hz" in result["loopback"]:
        checks["120hz_zero_lost"] = result["loopback"]["120hz"]["frames_lost"] == 0
    result["targets_met"] = checks
    return result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="per rate (default 60)")
    ap.add_argument("--rates", type=float, nargs="+", default=[60.0, 120.0])
    ap.add_argument("--frames", type=int, default=20000, help="in-process frames")
    ap.add_argument("--format", choices=("json", "binary"), default="json")
    ap.add_argument("--realtime", action="store_true",
                    help="run sender, stream and receiver under SCHED_FIFO (needs privileges)")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    args = ap.parse_args(argv)
    res = run_benchmark(args.seconds, tuple(args.rates), args.frames, args.format,
                        args.realtime)
    if args.json:
        json.dump(res, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    for label, s in res["inprocess_us"].items():
        print(f"in-process push ({label}, 13 sensors, {s['count']} frames): median "
              f"{s['median']:.1f} µs, p99 {s['p99']:.1f} µs, max {s['max']:.0f} µs")
    for key, lb in res["loopback"].items():
        lat = lb["latency_us"]
        cpu = lb["stream_cpu_share"]
        print(f"loopback {key} ({lb['format']}, {lb['seconds']:g} s): {lb['frames_received']}/"
              f"{lb['frames_sent']} received, {lb['frames_lost']} lost; latency median "
              f"{lat['median']:.0f} µs, p99 {lat['p99']:.0f} µs, max {lat['max']:.0f} µs; "
              f"stream CPU {100 * cpu:.1f}% of a core" if lat["count"] else
              f"loopback {key}: nothing received")
    print("targets met:", res["targets_met"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
