"""Viewer responsiveness on a long capture (a 36,000-frame capture must stay responsive).

Measures, for a constructed capture of N frames (default 36,000 = 10 min at 60 Hz):

* ``load_s`` — :func:`launch_viewer` until the scene and GUI are built (precomputation of every
  per-frame pose and sphere point, geometry sent to the message buffer);
* ``edit_apply_s`` — "apply edit" (the edit itself plus rebuilding EHMD spheres and avatar);
* ``auto_keyframes_s`` — "auto-select key frames" with ``--keys`` keys (all segments), and
  ``edit_through_keyframes_s`` — "apply edit" through them (key-frame edit, the full edit for
  the artefact statistic, rebuild), with the artefact ``keyframe_artefact_p95_deg``;
* ``frame_updates_per_s`` — server-side frame changes per second (``viewer.frame = i`` over
  random frames: transforms of 26 ellipsoids and 8 sphere markers + status line);
* with ``--browser`` (needs /usr/bin/chromium): the same, measured while a headless chromium
  (software WebGL) is connected, and the browser's own animation frame rate (rAF callbacks per
  second) with the scene still and during playback, each over ``--seconds``, measured after the
  browser has caught up with the burst of frame updates (it shows the burst's last frame).

Run: ``.venv/bin/python benchmarks/bench_viewer.py [--frames 36000] [--browser] [--json]``
"""

from __future__ import annotations

import argparse
import json
import socket
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _updates_per_second(viewer, n: int, seed: int = 0) -> float:
    frames = np.random.default_rng(seed).integers(0, viewer.n_frames, n)
    t0 = time.perf_counter()
    for f in frames:
        viewer.frame = int(f)
    return n / (time.perf_counter() - t0)


_RAF_FPS = """(seconds) => new Promise(done => {
    let n = 0; const t0 = performance.now();
    function tick() { n++; const dt = performance.now() - t0;
        if (dt < seconds * 1000) requestAnimationFrame(tick); else done(n * 1000 / dt); }
    requestAnimationFrame(tick); })"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=36_000)
    parser.add_argument("--updates", type=int, default=2_000)
    parser.add_argument("--browser", action="store_true", help="also measure with chromium")
    parser.add_argument("--keys", type=int, default=8, help="key frames to auto-select")
    parser.add_argument("--seconds", type=float, default=8.0,
                        help="duration of each browser frame-rate measurement")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)

    from motionsphere.viz.viewer import launch_viewer
    from test_viewer_browser import CHROMIUM, CHROMIUM_ARGS, constructed_capture

    t0 = time.perf_counter()
    motion = constructed_capture(args.frames)
    out: dict[str, float | int] = {"frames": args.frames,
                                   "construct_capture_s": time.perf_counter() - t0}
    t0 = time.perf_counter()
    viewer = launch_viewer(motion, port=_free_port(), export_dir="/tmp/bench-viewer-export")
    out["load_s"] = time.perf_counter() - t0
    try:
        out["frame_updates_per_s"] = _updates_per_second(viewer, args.updates)
        t0 = time.perf_counter()
        viewer.apply_edit(alpha=1.0)
        out["edit_apply_s"] = time.perf_counter() - t0
        out["frame_updates_per_s_with_ehmd"] = _updates_per_second(viewer, args.updates)
        if hasattr(viewer, "auto_keyframes"):  # absent in older viewers (A/B runs)
            t0 = time.perf_counter()
            viewer.auto_keyframes(count=args.keys)
            out["auto_keyframes_s"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            viewer.apply_edit(alpha=1.0, through_keyframes=True)
            out["edit_through_keyframes_s"] = time.perf_counter() - t0
            art = viewer.last_keyframe_artifacts["overall"]["vs_full_edit_deg"]
            out["keyframe_artefact_p95_deg"] = float(art["p95"])
        if args.browser and CHROMIUM.exists():
            from playwright.sync_api import sync_playwright

            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
                page = browser.new_page(viewport={"width": 1280, "height": 720})
                t0 = time.perf_counter()
                page.goto(viewer.url)
                page.get_by_text(f"/ {args.frames - 1}").first.wait_for(timeout=120_000)
                out["browser_first_status_s"] = time.perf_counter() - t0
                time.sleep(3.0)
                out["frame_updates_per_s_browser_connected"] = _updates_per_second(
                    viewer, args.updates // 4)
                t0 = time.perf_counter()
                page.get_by_text(f"Frame {viewer.frame}", exact=True).first.wait_for(
                    timeout=300_000)
                out["browser_catch_up_after_burst_s"] = time.perf_counter() - t0
                time.sleep(1.0)
                out["browser_animation_fps_still_swiftshader"] = float(
                    page.evaluate(_RAF_FPS, args.seconds))
                viewer.play(True)
                fps = page.evaluate(_RAF_FPS, args.seconds)
                viewer.play(False)
                out["browser_animation_fps_during_playback_swiftshader"] = float(fps)
                browser.close()
    finally:
        viewer.stop()
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            print(f"{k:52s} {v:10.3f}" if isinstance(v, float) else f"{k:52s} {v:10d}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
