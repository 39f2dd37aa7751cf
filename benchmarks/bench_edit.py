"""Edit throughput: the fast edit, its readable whole-array definition, and the per-frame scipy
baseline, side by side on a synthetic walk (13 segments, the four limb pairs, α = 1).

    python benchmarks/bench_edit.py                       # 10⁶ frames, median of 5
    python benchmarks/bench_edit.py --frames 100000 --json

The measuring code lives in :mod:`motionsphere.benchmarking` (so ``motionsphere bench`` works
from an installed package); this script adds the whole-array reference implementation
(``edit_pair_reference``, the pre-optimization edit) as a third column and prints a table.
The baseline runs on a slice (``--baseline-frames``) and is scaled; it is checked to agree
with the fast edit to 1e-9 on that slice.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from motionsphere import totalcapture_skeleton
from motionsphere.benchmarking import bench_edit, walk_orientations
from motionsphere.edit import edit_pair_reference


def reference_frames_per_s(q: np.ndarray, repeats: int = 3) -> float:
    """Throughput of the whole-array numpy definition (one call per pair over all frames)."""
    skeleton = totalcapture_skeleton()

    def run() -> None:
        out = q.copy()
        for parent, child in skeleton.limb_pairs:
            i, j = skeleton.index(parent), skeleton.index(child)
            out[:, i], out[:, j], _ = edit_pair_reference(out[:, i], out[:, j], skeleton,
                                                          parent, child)

    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        times.append(time.perf_counter() - t0)
    return len(q) / statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--baseline-frames", type=int, default=1000)
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args()
    q = walk_orientations(args.frames)
    figures = bench_edit(args.frames, args.repeats, args.baseline_frames, orientations=q)
    figures["reference_frames_per_s"] = reference_frames_per_s(q[: min(len(q), 200_000)])
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f"edit of {figures['edit_frames']:,} frames (13 segments, 4 limb pairs, alpha = 1)")
    print(f"  fast edit (edit_orientations)     {figures['edit_frames_per_s']:>14,.0f} frames/s"
          f"  (median of {len(figures['edit_runs_s'])})")
    print(f"  whole-array reference             {figures['reference_frames_per_s']:>14,.0f} "
          "frames/s")
    print(f"  per-frame scipy Rotation baseline {figures['baseline_frames_per_s']:>14,.0f} "
          f"frames/s  ({figures['baseline_frames']:,} frames, scaled)")
    print(f"  speed-up vs baseline              {figures['speedup_vs_baseline']:>14,.0f}x"
          f"  (agreement {figures['baseline_max_difference']:.1e})")


if __name__ == "__main__":
    main()
