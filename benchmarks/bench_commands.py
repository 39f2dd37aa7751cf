"""Whole commands on 10- and 60-minute captures: wall time, peak memory, frames/s, load.

    python benchmarks/bench_commands.py                      # 10 and 60 minutes, this checkout
    python benchmarks/bench_commands.py --minutes 10 --tree /path/to/other/checkout --json

What a user waits for: ``motionsphere inspect X.sensors --json``, ``edit X.sensors -o
Y.sensors``, ``edit X.sensors -o Y.npz`` and ``eval X.sensors --truth DIR --json``, each the
whole process (start-up, read, work, write), on the walk ``motionsphere synth --motion walk
--seconds S --seed 3`` writes (written once per length by *this* checkout, so every tree is
timed on the same files).  Peak memory is the child's ``ru_maxrss``; the bound is 150 MiB + 2×
the input files.  ``--tree DIR`` times another checkout of motionsphere (its ``src`` on
``PYTHONPATH``) on the same files, interleaved with this one, for a before/after table on one
machine.  ``.sensors`` read is also timed beside pandas' C tokenizer when pandas is installed.
The code is :func:`motionsphere.benchmarking.bench_commands`.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

from motionsphere.benchmarking import bench_commands, memory_text


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, nargs="+", default=[10.0, 60.0])
    parser.add_argument("--repeats", type=int, default=1, help="runs per command (fastest kept)")
    parser.add_argument("--tree", action="append", default=[], metavar="DIR",
                        help="another motionsphere checkout to time on the same files")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args()
    trees = [None, *args.tree]
    report: dict = {"cpu_count": os.cpu_count(), "runs": []}
    with tempfile.TemporaryDirectory(prefix="motionsphere-commands-") as tmp:
        for minutes in args.minutes:
            directory = Path(tmp) / f"{minutes:g}min"
            for tree in trees:
                env = None
                if tree is not None:
                    env = dict(os.environ, PYTHONPATH=str(Path(tree).resolve() / "src"))
                figures = bench_commands(60.0 * minutes, repeats=args.repeats, env=env,
                                         directory=directory)
                figures.update(minutes=minutes, tree=tree or "this checkout")
                report["runs"].append(figures)
                if not args.json:
                    _print(figures)
    if args.json:
        print(json.dumps(report, indent=2))


def _print(f: dict) -> None:
    print(f"{f['tree']}: {f['minutes']:g}-minute capture, {f['commands_frames']:,} frames, "
          f".sensors {f['sensors_mib']:.1f} MiB")
    for name, c in f["commands"].items():
        print(f"  {name:13s} {c['wall_s']:7.2f} s {c['frames_per_s']:>10,.0f} frames/s  "
              f"{memory_text(c)}  load {c['load_average']:.2f}")
    ratio = f["read_vs_tokenizer"]
    print(f"  read {f['read_s']:.2f} s" + ("" if ratio is None else
          f", C tokenizer {f['tokenizer_s']:.2f} s, ratio {ratio:.2f}") +
          f"  ({f['tokenizer_note']})")


if __name__ == "__main__":
    main()
