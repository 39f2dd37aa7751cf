"""``motionsphere bench``: measure edit, I/O and eval speed on this machine."""

from __future__ import annotations

import argparse

from ._common import print_json, stderr_console, stdout_console


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bench",
        help="measure edit throughput (vs a per-frame scipy baseline), I/O, memory, eval time",
        description="Benchmarks in one run: edit throughput on 10⁶ frames of walking (10⁵ with "
        "--quick; 13 segments, four limb pairs, α = 1; median of several runs) beside a "
        "straightforward per-frame implementation with scipy Rotation objects (run on a slice "
        "and scaled, checked to agree to 1e-9); TotalCapture .sensors read/parse/write and NPZ "
        "read throughput; peak memory of the edit relative to its orientation array; the eval "
        "time of a 10-minute capture; then what a user waits for: the whole process of inspect, "
        "edit (to .sensors and to .npz) and eval with truth on the 10-minute capture synth "
        "writes (1 minute with --quick), with wall time, peak memory, frames/s and the load "
        "average, and read beside pandas' C tokenizer (the bench extra). Timings are wall "
        "clock: run it on a quiet machine.",
    )
    p.add_argument("--quick", action="store_true",
                   help="10⁵ edit frames, fewer repeats, whole commands on a 1-minute capture "
                   "(a smoke test, not the headline figures)")
    p.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..benchmarking import run_all

    console = stderr_console()
    with console.status("benchmarking") as status:
        figures = run_all(quick=args.quick, progress=lambda msg: status.update(msg))
    if args.json:
        print_json(figures)
    else:
        _print_table(figures)
    return 0


def _print_table(f: dict) -> None:
    from rich.table import Table

    from ..benchmarking import memory_text

    table = Table(title="motionsphere bench" + (" --quick" if f["quick"] else ""),
                  title_justify="left")
    table.add_column("measure")
    table.add_column("value", justify="right")
    table.add_column("note")
    rows = [
        ("edit", f"{f['edit_frames_per_s']:,.0f} frames/s",
         f"{f['edit_frames']:,} frames, median of {len(f['edit_runs_s'])}"),
        ("per-frame scipy baseline", f"{f['baseline_frames_per_s']:,.0f} frames/s",
         f"{f['baseline_frames']:,} frames, agrees to {f['baseline_max_difference']:.1e}"),
        ("speed-up", f"{f['speedup_vs_baseline']:,.0f}×", "edit / baseline"),
        ("peak memory", f"{f['peak_memory_ratio']:.2f}×",
         f"of the {f['orientation_bytes'] / 1e6:,.0f} MB orientation array"),
        (".sensors parse", f"{f['parse_mb_per_s']:.1f} MB/s", f"{f['sensors_mb']:.1f} MB file"),
        (".sensors read", f"{f['read_mb_per_s']:.1f} MB/s", "parse + calibration"),
        (".sensors write", f"{f['write_mb_per_s']:.1f} MB/s", "edited, every number formatted"),
        ("NPZ read", f"{f['npz_read_mb_per_s']:.1f} MB/s", f"{f['npz_mb']:.1f} MB file"),
        ("eval, 10-minute capture", f"{f['eval_10min_s']:.2f} s",
         f"{f['eval_frames']:,} frames: edit + report with truth"),
    ]
    minutes = f["commands_seconds"] / 60
    for name, c in f["commands"].items():
        rows.append((f"{name.replace('_', ' → .')} ({minutes:g} min)", f"{c['wall_s']:.2f} s",
                     f"{c['frames_per_s']:,.0f} frames/s, {memory_text(c)}, "
                     f"load {c['load_average']:.2f}"))
    ratio = f.get("read_vs_tokenizer")
    rows.append((".sensors read / C tokenizer",
                 "–" if ratio is None else f"{ratio:.2f}×",
                 f"read {f['read_s']:.2f} s ({f['read_sensors_mb_per_s']:.0f} MB/s)"
                 + ("" if f.get("tokenizer_s") is None else f", tokenizer {f['tokenizer_s']:.2f} s")
                 + f"; {f['tokenizer_note']}"))
    for row in rows:
        table.add_row(*row)
    load = f.get("load_average") or [None, None]
    if load[0] is not None:
        table.caption = (f"load average {load[0]:.2f} → {load[1]:.2f} on {f['cpu_count']} CPUs "
                         "(figures are wall clock)")
    stdout_console().print(table)
