"""MVNX reading: time and peak memory on a generated 10-minute, 240 Hz, 23-segment capture.

Run ``python benchmarks/bench_mvnx.py [--minutes M] [--fps F] [--keep FILE] [--json]``.

The file has MVN Analyze's structure (``<segments>``, identity/tpose/tpose-isb frames, then
normal frames with ``orientation`` (4 per segment), ``position``, ``velocity``,
``acceleration``, ``angularVelocity``, ``angularAcceleration`` (3 per segment) written with 6
decimals, as MVN writes them); it is written once, streamed, then :func:`motionsphere.io.read`
reads it in a fresh process whose peak resident memory (``ru_maxrss`` of the child) is
compared with the bound ``150 MiB + 3 × the arrays returned`` (orientations and root
positions).  The parser is incremental (``iterparse``, each frame freed once read), so memory
follows the arrays, not the XML.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

MIB = 1024 * 1024

_CHILD = r"""
import json, resource, sys, time
t0 = time.perf_counter()
from motionsphere import io
m = io.read(sys.argv[1])
wall = time.perf_counter() - t0
arrays = m.orientations.nbytes + (0 if m.root_positions is None else m.root_positions.nbytes)
print(json.dumps({"frames": m.n_frames, "segments": len(m.skeleton), "fps": m.fps,
                  "read_s": wall, "arrays_bytes": arrays,
                  "maxrss_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
"""


def write_mvnx(path: Path, minutes: float = 10.0, fps: float = 240.0, seed: int = 0,
               chunk: int = 2400) -> int:
    """Stream a synthetic MVNX of ``minutes`` at ``fps`` to ``path``; returns its frame count.

    Orientations are smooth random rotations per segment (an MVN file's are smooth too);
    the T-pose frame has non-identity segment orientations and hips apart along y.
    """
    from scipy.spatial.transform import Rotation

    from motionsphere.io.mvnx import MVN_SEGMENTS

    n_seg = len(MVN_SEGMENTS)
    frames = int(round(minutes * 60 * fps))
    rng = np.random.default_rng(seed)
    base = Rotation.random(n_seg, random_state=seed)
    rate = rng.normal(scale=0.5, size=(n_seg, 3))  # rad/s, a slow tumble per segment
    zeros = " ".join(["0.000000"] * (3 * n_seg))
    tpose_pos = np.zeros((n_seg, 3))
    tpose_pos[MVN_SEGMENTS.index("RightUpperLeg"), 1] = -0.09
    tpose_pos[MVN_SEGMENTS.index("LeftUpperLeg"), 1] = 0.09

    def fmt(a: np.ndarray) -> str:
        return " ".join(f"{x:.6f}" for x in a.ravel())

    with open(path, "w", encoding="utf-8") as f:
        f.write('<?xml version="1.0" encoding="UTF-8"?>\n'
                '<mvnx version="4" xmlns="http://www.xsens.com/mvn/mvnx">\n'
                f'<subject label="bench" frameRate="{fps:g}" segmentCount="{n_seg}">\n'
                "<segments>\n")
        for k, lab in enumerate(MVN_SEGMENTS):
            f.write(f'<segment label="{lab}" id="{k + 1}"><points><point label="p{lab}">'
                    "<pos_b>0 0 0</pos_b></point></points></segment>\n")
        f.write("</segments>\n<frames>\n")
        ident = " ".join(["1 0 0 0"] * n_seg)
        tq = base.as_quat(scalar_first=True)
        for kind, q in (("identity", ident), ("tpose", fmt(tq)), ("tpose-isb", fmt(tq))):
            f.write(f'<frame time="0" index="" tc="" ms="" type="{kind}"><orientation>{q}'
                    f"</orientation><position>{fmt(tpose_pos)}</position></frame>\n")
        for start in range(0, frames, chunk):
            t = np.arange(start, min(frames, start + chunk)) / fps
            rot = Rotation.from_rotvec((t[:, None, None] * rate[None]).reshape(-1, 3))
            q = (rot * Rotation.concatenate([base] * t.size)).as_quat(scalar_first=True)
            q = q.reshape(t.size, n_seg, 4)
            pos = np.broadcast_to(np.array([0.0, 0.0, 0.95]), (t.size, n_seg, 3))
            for i in range(t.size):
                k = start + i
                f.write(f'<frame time="{int(round(t[i] * 1000))}" index="{k}" tc="" '
                        f'ms="{t[i] * 1000:.0f}" type="normal">'
                        f"<orientation>{fmt(q[i])}</orientation>"
                        f"<position>{fmt(pos[i])}</position>"
                        f"<velocity>{zeros}</velocity><acceleration>{zeros}</acceleration>"
                        f"<angularVelocity>{zeros}</angularVelocity>"
                        f"<angularAcceleration>{zeros}</angularAcceleration></frame>\n")
        f.write("</frames>\n</subject>\n</mvnx>\n")
    return frames


def bench_mvnx(minutes: float = 10.0, fps: float = 240.0, keep: Path | None = None
               ) -> dict[str, float]:
    """Generate the file, read it in a child process; return sizes, time and peak memory."""
    with tempfile.TemporaryDirectory() as tmp:
        path = keep or Path(tmp) / "bench.mvnx"
        if not path.exists():
            t0 = time.perf_counter()
            write_mvnx(path, minutes, fps)
            write_s = time.perf_counter() - t0
        else:
            write_s = float("nan")
        env = dict(os.environ)
        src = str(Path(__file__).resolve().parents[1] / "src")
        env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
        out = subprocess.run([sys.executable, "-c", _CHILD, str(path)], capture_output=True,
                             text=True, env=env, check=True)
        child = json.loads(out.stdout)
        size = path.stat().st_size
    peak = child["maxrss_kib"] * 1024
    bound = 150 * MIB + 3 * child["arrays_bytes"]
    return {
        "frames": child["frames"], "segments_in_file": 23, "segments_read": child["segments"],
        "fps": child["fps"], "file_mb": size / 1e6, "generate_s": write_s,
        "read_s": child["read_s"], "read_mb_per_s": size / 1e6 / child["read_s"],
        "read_frames_per_s": child["frames"] / child["read_s"],
        "arrays_mib": child["arrays_bytes"] / MIB, "peak_rss_mib": peak / MIB,
        "bound_mib": bound / MIB, "within_bound": bool(peak <= bound),
        "load_1min": os.getloadavg()[0],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--fps", type=float, default=240.0)
    ap.add_argument("--keep", type=Path, help="write the file here (and reuse it if present)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    r = bench_mvnx(args.minutes, args.fps, args.keep)
    if args.json:
        print(json.dumps(r, indent=2))
        return
    print(f"MVNX {r['frames']} frames × {r['segments_in_file']} segments at {r['fps']:g} Hz, "
          f"{r['file_mb']:.0f} MB (generated in {r['generate_s']:.1f} s)")
    print(f"read: {r['read_s']:.1f} s ({r['read_mb_per_s']:.0f} MB/s, "
          f"{r['read_frames_per_s']:,.0f} frames/s), {r['segments_read']} segments kept")
    print(f"peak RSS {r['peak_rss_mib']:.0f} MiB; arrays {r['arrays_mib']:.0f} MiB; bound "
          f"150 + 3 × arrays = {r['bound_mib']:.0f} MiB: "
          f"{'within' if r['within_bound'] else 'OVER'}; load average {r['load_1min']:.2f}")


if __name__ == "__main__":
    main()
