"""I/O throughput: TotalCapture ``.sensors`` read and write, NPZ read.

Run ``python benchmarks/bench_io.py [--frames N] [--repeats R]``; or import
:func:`bench_io`, which returns the figures as a dict (``motionsphere bench`` uses it).

The test file looks like TotalCapture's: 13 sensors, tab-separated, quaternions with 6
decimals, accelerations with 6 significant digits (about 3 MB for 3,000 frames).  Timings are
the best of ``repeats`` runs (wall clock, ``time.perf_counter``).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from motionsphere import io
from motionsphere.io import totalcapture as tc


def make_sensors_file(directory: Path, frames: int = 3000, seed: int = 0) -> Path:
    """Write a TotalCapture-like capture (+ identity calibration files) and return its path."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    q = Rotation.random(frames * 13, random_state=seed).as_quat(scalar_first=True)
    q = q.reshape(frames, 13, 4)
    acc = rng.normal(scale=5.0, size=(frames, 13, 3))
    lines = [f"13\t{frames}"]
    for t in range(frames):
        lines.append(str(t + 1))
        for k, name in enumerate(tc.IMU_NAMES):
            lines.append("\t".join([name, *(f"{x:.6f}" for x in q[t, k]),
                                    *(f"{x:g}" for x in acc[t, k])]))
    path = directory / "s1_bench_Xsens.sensors"
    path.write_text("\n".join(lines) + "\n")
    calib = "13\n" + "".join(f"{n}\t0\t0\t0\t1\n" for n in tc.IMU_NAMES)
    for kind in ("ref", "bone"):
        (directory / f"s1_bench_calib_imu_{kind}.txt").write_text(calib)
    return path


def _best(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_io(frames: int = 3000, repeats: int = 5) -> dict[str, float]:
    """Measure I/O speed; returns seconds and MB/s for each operation.

    Keys: ``sensors_mb``, ``sensors_read_s``, ``sensors_read_mb_per_s`` (``io.read``: parse +
    calibration), ``sensors_parse_mb_per_s`` (``read_sensors``: parse only),
    ``sensors_write_unchanged_s``, ``sensors_write_edited_s`` and ``..._mb_per_s`` (every
    quaternion re-formatted), ``npz_mb``, ``npz_read_s``, ``npz_read_mb_per_s``.
    """
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        src = make_sensors_file(d, frames)
        mb = src.stat().st_size / 1e6
        read_s = _best(lambda: io.read(src), repeats)
        parse_s = _best(lambda: tc.read_sensors(src), repeats)
        motion = io.read(src)
        out = d / "out"
        out.mkdir()
        unchanged_s = _best(lambda: io.write(motion, out / src.name), repeats)
        edited = motion.with_orientations(-motion.orientations)  # same rotations, new numbers
        edited_s = _best(lambda: io.write(edited, out / src.name), repeats)
        edited_mb = (out / src.name).stat().st_size / 1e6
        npz_path = d / "m.npz"
        io.write(motion.with_orientations(motion.orientations), npz_path)
        npz_mb = npz_path.stat().st_size / 1e6
        npz_s = _best(lambda: io.read(npz_path), repeats)
    return {
        "frames": float(frames),
        "sensors_mb": mb,
        "sensors_read_s": read_s,
        "sensors_read_mb_per_s": mb / read_s,
        "sensors_parse_mb_per_s": mb / parse_s,
        "sensors_write_unchanged_s": unchanged_s,
        "sensors_write_unchanged_mb_per_s": mb / unchanged_s,
        "sensors_write_edited_s": edited_s,
        "sensors_write_edited_mb_per_s": edited_mb / edited_s,
        "npz_mb": npz_mb,
        "npz_read_s": npz_s,
        "npz_read_mb_per_s": npz_mb / npz_s,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args()
    figures = bench_io(args.frames, args.repeats)
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f".sensors file: {figures['frames']:.0f} frames x 13 sensors, "
          f"{figures['sensors_mb']:.2f} MB")
    print(f"  read (parse + calibration): {figures['sensors_read_s'] * 1e3:7.1f} ms  "
          f"{figures['sensors_read_mb_per_s']:6.1f} MB/s")
    print(f"  parse only (read_sensors):            "
          f"{figures['sensors_parse_mb_per_s']:6.1f} MB/s")
    print(f"  write, unchanged (byte-exact): {figures['sensors_write_unchanged_s'] * 1e3:7.1f} "
          f"ms  {figures['sensors_write_unchanged_mb_per_s']:6.1f} MB/s")
    print(f"  write, every quaternion edited: {figures['sensors_write_edited_s'] * 1e3:6.1f} ms  "
          f"{figures['sensors_write_edited_mb_per_s']:6.1f} MB/s")
    print(f"NPZ read: {figures['npz_mb']:.2f} MB in {figures['npz_read_s'] * 1e3:.1f} ms  "
          f"{figures['npz_read_mb_per_s']:6.1f} MB/s")


if __name__ == "__main__":
    main()
