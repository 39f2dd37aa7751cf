"""Text readers beside a C tokenizer: CSV, BVH, OpenSim ``.sto``, Xsens MT ``.txt`` and the
TotalCapture ground-truth files, each a 10-minute file written as its own tool writes it.

Run ``python benchmarks/bench_readers.py [--seconds S] [--repeats R] [--only FMT ...]
[--keep DIR] [--json]``; or import :func:`bench_readers`.

The files: ``motionsphere synth``'s walk (seed 3, 60 Hz) written by our writers as CSV and
BVH (the truth motion, with root positions; ``repr`` digits) and as ``.sto`` (its sensors,
``%.16g``, as OpenSense writes them), the two truth files as ``synth`` writes them (six
significant digits), and one sensor's MT Manager export at 100 Hz laid out as the real
recording of the OpenSense example (five comment lines, 26 columns of which 14 are empty,
the counter as five digits wrapping at 65536, acceleration and ``Mat[r][c]`` with six
decimals).  For each, the best of ``repeats`` wall-clock times (``time.perf_counter``) of our
reader and of pandas' C tokenizer (``pandas.read_csv(engine="c")``) on the same numbers in the
same process (the ``bench`` extra; without pandas the ratio is skipped and said).  The
tokenizer only splits and converts: our readers also check every value and build the Motion.
"""

from __future__ import annotations

import argparse
import io as _io
import json
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

FORMATS = ("csv", "bvh", "sto", "xsens_mt", "truth")
MT_COLUMNS = (["PacketCounter", "SampleTimeFine", "Year", "Month", "Day", "Second", "UTC_Nano",
               "UTC_Year", "UTC_Month", "UTC_Day", "UTC_Hour", "UTC_Minute", "UTC_Second",
               "UTC_Valid", "Acc_X", "Acc_Y", "Acc_Z"]
              + [f"Mat[{r}][{c}]" for c in (1, 2, 3) for r in (1, 2, 3)])
MT_HEADER = ("// Start Time: Unknown\n// Update Rate: 100.0Hz\n// Filter Profile: human (46.1)\n"
             "// Option Flags: AHS Disabled ICC Disabled \n// Firmware Version: 4.0.2\n")


def write_mt_export(path: Path, seconds: float, fps: float = 100.0, seed: int = 0,
                    first_counter: int = 30000) -> Path:
    """One sensor's MT Manager ``.txt`` export: a slow tumble, noisy accelerations."""
    from scipy.spatial.transform import Rotation

    rows = int(round(seconds * fps))
    rng = np.random.default_rng(seed)
    t = np.arange(rows) / fps
    rotvec = np.stack([np.sin(0.5 * t), 0.3 * np.cos(0.7 * t), 0.2 * np.sin(1.1 * t)], axis=1)
    mat = Rotation.from_rotvec(rotvec).as_matrix().transpose(0, 2, 1).reshape(rows, 9)
    acc = rng.normal(scale=3.0, size=(rows, 3)) + [0.0, 0.0, 9.81]
    counter = (first_counter + np.arange(rows)) % 65536
    cells = np.char.mod("%.6f", np.concatenate([acc, mat], axis=1)).tolist()
    lines = [f"{c:05d}" + "\t" * 14 + "\t".join(r) for c, r in zip(counter.tolist(), cells,
                                                                     strict=True)]
    path.write_text(MT_HEADER + "\t".join(MT_COLUMNS) + "\n" + "\n".join(lines) + "\n")
    return path


def make_files(directory: Path, seconds: float = 600.0) -> dict[str, Path]:
    """Write the test files into ``directory`` (reusing those already there)."""
    from motionsphere import io
    from motionsphere.io import sto
    from motionsphere.synth import synthesize

    directory.mkdir(parents=True, exist_ok=True)
    files = {"csv": directory / "walk.csv", "bvh": directory / "walk.bvh",
             "sto": directory / "walk.sto", "xsens_mt": directory / "walk_00B421E6.txt",
             "truth": directory}
    truth_files = [directory / "gt_skel_gbl_ori.txt", directory / "gt_skel_gbl_pos.txt"]
    if not all(p.exists() for p in [*files.values(), *truth_files]):
        cap = synthesize("walk", seconds=seconds, seed=3)
        for p in [files["csv"], files["bvh"], files["sto"], *truth_files]:
            p.unlink(missing_ok=True)
        io.write(cap.truth.motion, files["csv"])
        io.write(cap.truth.motion, files["bvh"])
        sto.write_sto(cap.sensors, files["sto"])
        io.write_truth(cap.truth, directory)
        write_mt_export(files["xsens_mt"], seconds)
    return files


def _best(fn: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Best wall-clock and best CPU seconds (this process) of ``repeats`` runs."""
    wall = cpu = float("inf")
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return wall, cpu


def _header_lines(path: Path, last: bytes) -> int:
    """Lines up to and including the first one starting with ``last``."""
    with open(path, "rb") as f:
        for k, line in enumerate(f, start=1):
            if line.startswith(last):
                return k
    raise ValueError(f"{path}: no line starting with {last!r}")


def _readers(files: dict[str, Path]) -> dict[str, tuple[Callable, Callable | None, int]]:
    """Format → (our reader, the C tokenizer on the same numbers or None, bytes read)."""
    from motionsphere import io
    from motionsphere.io import sto, xsens_mt
    from motionsphere.io.totalcapture_truth import read_ground_truth

    try:
        import pandas as pd
    except ImportError:
        pd = None
    truth = [files["truth"] / "gt_skel_gbl_ori.txt", files["truth"] / "gt_skel_gbl_pos.txt"]
    bvh_skip = _header_lines(files["bvh"], b"Frame Time:")
    sto_skip = _header_lines(files["sto"], b"endheader") + 1

    def sto_tokenizer() -> object:
        # The C tokenizer takes one separator: the cells' commas and the tabs made one.
        data = files["sto"].read_bytes().replace(b"\t", b",")
        return pd.read_csv(_io.BytesIO(data), header=None, skiprows=sto_skip, engine="c")

    c = {
        "csv": lambda: pd.read_csv(files["csv"], engine="c"),
        "bvh": lambda: pd.read_csv(files["bvh"], sep=" ", header=None, skiprows=bvh_skip,
                                   engine="c"),
        "sto": sto_tokenizer,
        "xsens_mt": lambda: pd.read_csv(files["xsens_mt"], sep="\t", skiprows=5, engine="c"),
        "truth": lambda: [pd.read_csv(p, sep=r"\s+", header=None, skiprows=1, engine="c")
                          for p in truth],
    }
    ours = {
        "csv": lambda: io.read(files["csv"]),
        "bvh": lambda: io.read(files["bvh"]),
        "sto": lambda: sto.read_sto(files["sto"]),
        "xsens_mt": lambda: xsens_mt.read_mt_file(files["xsens_mt"]),
        "truth": lambda: read_ground_truth(files["truth"]),
    }
    size = {k: os.path.getsize(p) for k, p in files.items() if k != "truth"}
    size["truth"] = sum(os.path.getsize(p) for p in truth)
    return {k: (ours[k], c[k] if pd is not None else None, size[k]) for k in FORMATS}


def bench_readers(seconds: float = 600.0, repeats: int = 5, only: list[str] | None = None,
                  keep: Path | None = None) -> dict[str, dict[str, float | None]]:
    """Per format: ``mb``, ``read_s``, ``read_mb_per_s``, ``tokenizer_s``,
    ``tokenizer_mb_per_s`` and ``ratio`` (ours / tokenizer, wall clock; None without pandas),
    and ``read_cpu_s``, ``tokenizer_cpu_s``, ``cpu_ratio`` (process CPU time: steadier than
    wall clock when other work shares the machine)."""
    with tempfile.TemporaryDirectory() as tmp:
        files = make_files(keep or Path(tmp), seconds)
        out: dict[str, dict[str, float | None]] = {}
        for name, (ours, tokenizer, size) in _readers(files).items():
            if only and name not in only:
                continue
            mb = size / 1e6
            read_s, read_cpu = _best(ours, repeats)
            tok_s, tok_cpu = _best(tokenizer, repeats) if tokenizer is not None else (None, None)
            out[name] = {"mb": mb, "read_s": read_s, "read_mb_per_s": mb / read_s,
                         "tokenizer_s": tok_s,
                         "tokenizer_mb_per_s": None if tok_s is None else mb / tok_s,
                         "ratio": None if tok_s is None else read_s / tok_s,
                         "read_cpu_s": read_cpu, "tokenizer_cpu_s": tok_cpu,
                         "cpu_ratio": None if tok_cpu is None else read_cpu / tok_cpu}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=600.0)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--only", nargs="+", choices=FORMATS)
    parser.add_argument("--keep", type=Path, help="write the files here (reused if present)")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args()
    figures = bench_readers(args.seconds, args.repeats, args.only, args.keep)
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f"{args.seconds:g} s files, best of {args.repeats}; load average "
          f"{os.getloadavg()[0]:.2f}")
    print(f"{'format':9} {'MB':>6} {'ours s':>7} {'MB/s':>6} {'C tok s':>7} {'MB/s':>6} "
          f"{'ratio':>5} | CPU s: {'ours':>6} {'C tok':>6} {'ratio':>5}")
    for name, f in figures.items():
        head = f"{name:9} {f['mb']:6.1f} {f['read_s']:7.3f} {f['read_mb_per_s']:6.1f}"
        if f["tokenizer_s"] is None:
            print(f"{head}   (pandas not installed: no C tokenizer, ratio skipped) | CPU s: "
                  f"{f['read_cpu_s']:6.3f}")
            continue
        print(f"{head} {f['tokenizer_s']:7.3f} {f['tokenizer_mb_per_s']:6.1f} {f['ratio']:5.2f}"
              f" |        {f['read_cpu_s']:6.3f} {f['tokenizer_cpu_s']:6.3f} "
              f"{f['cpu_ratio']:5.2f}")


if __name__ == "__main__":
    main()
