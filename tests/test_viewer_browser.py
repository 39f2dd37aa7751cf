"""The browser viewer/editor (issues 5, 6), driven in a real headless chromium with Playwright.

The viewer runs as ``motionsphere view`` in a subprocess on a free 127.0.0.1 port, on a
constructed capture with lateral swing in knees and elbows.  The page is checked, not the Python
objects: the status line and reports the server writes, the GUI controls, screenshots of the
WebGL canvas (software rendering, SwiftShader) and the files the viewer exports.  The last
screenshot (with key-frame rings) is written in the test's temporary directory, and also to the
path in the environment variable ``MOTIONSPHERE_VIEWER_PNG`` when it is set: ``make images``
sets it to regenerate ``docs/images/viewer.png``.
"""

from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from motionsphere import quaternion as qt
from motionsphere.motion import Motion
from motionsphere.skeleton import totalcapture_skeleton

pytestmark = pytest.mark.browser

CHROMIUM = Path("/usr/bin/chromium")
needs_chromium = pytest.mark.skipif(not CHROMIUM.exists(), reason="/usr/bin/chromium not installed")
#: Where ``make images`` wants the last screenshot (``docs/images/viewer.png``); unset: nowhere
#: outside the test's temporary directory.
SCREENSHOT_ENV = "MOTIONSPHERE_VIEWER_PNG"
CHROMIUM_ARGS = [
    "--headless=new", "--no-sandbox", "--disable-gpu",
    "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--no-first-run", "--disable-dev-shm-usage",
]
VIEWPORT = {"width": 1280, "height": 720}
#: The scene part of the page (left of the control panel docked on the right).
SCENE = (slice(60, 700), slice(0, 900))


def constructed_capture(n_frames: int = 600, fps: float = 60.0, seed: int = 0) -> Motion:
    """A walk-like capture: legs and arms swing, knees/elbows flex with lateral swing and twist
    (so part of every hinge trajectory lies in the KUA), the pelvis moves forward."""
    skel = totalcapture_skeleton()
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames) / fps
    phase = 2 * np.pi * 1.0 * t
    local = np.empty((n_frames, len(skel), 4))

    def rot(axis, angle):
        return qt.from_axis_angle(np.asarray(axis, float), angle)

    for i, seg in enumerate(skel.segments):
        q = np.tile(skel.rest_relative(seg.name), (n_frames, 1))
        shift = np.pi if seg.name.startswith("left") else 0.0
        if seg.name.endswith("upper_leg"):
            q = qt.multiply(rot((1, 0, 0), -0.45 * np.sin(phase + shift)), q)
        elif seg.name.endswith("upper_arm"):
            q = qt.multiply(rot((1, 0, 0), 0.4 * np.sin(phase + shift + np.pi)), q)
        elif seg.is_hinge:
            d0, h, n = skel.hinge_frame(seg.name)
            flex = 0.7 + 0.55 * np.sin(phase + shift)
            lateral = np.deg2rad(9) * np.sin(3 * phase) + np.deg2rad(3) * rng.standard_normal(
                n_frames)
            twist = np.deg2rad(35) * np.sin(0.5 * phase + shift)
            q = qt.multiply(qt.multiply(rot(n, lateral), rot(h, flex)), q)
            q = qt.multiply(q, rot(skel.bone_axes[i], twist))
        local[:, i] = q
    root = np.stack([np.zeros(n_frames), 0.95 + 0.02 * np.sin(2 * phase), 1.1 * t], axis=-1)
    return Motion.from_local(local, skel, fps=fps, root_positions=root,
                             meta={"path": "walk_constructed.npz"})


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Served:
    """The viewer under test: a ``motionsphere view`` subprocess on an NPZ of the capture."""

    def __init__(self, tmp_path: Path, motion: Motion) -> None:
        from motionsphere import io as msio

        self.export_dir = tmp_path / "export"
        self.port = _free_port()
        self.url = f"http://127.0.0.1:{self.port}/"
        path = tmp_path / "walk_constructed.npz"
        msio.write(motion, path)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "motionsphere", "view", str(path), "--port",
             str(self.port), "--export-dir", str(self.export_dir)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
        )
        self._wait_for_url()

    def _wait_for_url(self) -> None:
        deadline = time.monotonic() + 60
        assert self.proc is not None and self.proc.stdout is not None
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if not line and self.proc.poll() is not None:
                raise AssertionError(f"view exited: {self.proc.stderr.read()}")
            if self.url.rstrip("/") in line and "motionsphere view:" in line:
                return
        raise AssertionError("motionsphere view did not print its URL")

    def stop(self) -> None:
        self.proc.send_signal(2)  # Ctrl-C
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def _row_input(page, label: str):
    """The text input of the GUI row labelled ``label`` (slider/number rows)."""
    return page.locator(
        f"xpath=//label[normalize-space(text())='{label}']/ancestor::div[2]"
    ).locator("input[type=text]").first


def _set_value(page, label: str, value: str) -> None:
    box = _row_input(page, label)
    box.fill(value)
    box.press("Enter")


def _check(page, label: str) -> None:
    """Tick the GUI checkbox labelled ``label`` (a DOM click, as :func:`_click`)."""
    box = page.locator(
        f"xpath=//label[normalize-space(text())='{label}']/ancestor::div[2]"
    ).locator("input[type=checkbox]").first
    if not box.is_checked():
        box.dispatch_event("click")
    assert box.is_checked()


def _key_pixels(img: np.ndarray) -> int:
    """Scene pixels near the key-frame ring colour (magenta, 200/30/190)."""
    region = img[SCENE].astype(int)
    return int(np.sum(np.abs(region - (200, 30, 190)).sum(axis=-1) < 90))


def _click(page, name: str) -> None:
    """Click a GUI button.  A DOM click event, not a mouse move: Playwright's "stable" check
    waits on animation frames, which software WebGL makes slow."""
    page.get_by_role("button", name=name).dispatch_event("click")


def _status_frame(page) -> int:
    text = page.get_by_text(re.compile(r"^Frame \d+$")).first.inner_text()
    return int(text.split()[1])


def _shot(page, path: Path) -> np.ndarray:
    from PIL import Image

    page.screenshot(path=str(path))
    return np.asarray(Image.open(path).convert("RGB"))


def _scene_stats(img: np.ndarray) -> tuple[int, float]:
    region = img[SCENE].reshape(-1, 3)
    distinct = len(np.unique(region, axis=0))
    non_white = float(np.mean(region.min(axis=1) < 235))
    return distinct, non_white


def _wait_rendered(page, tmp_path: Path, timeout: float = 60.0) -> np.ndarray:
    """A screenshot once the canvas shows the scene (software WebGL needs a moment)."""
    deadline = time.monotonic() + timeout
    distinct = coverage = 0
    while time.monotonic() < deadline:
        time.sleep(1.0)  # let the renderer draw what the last message changed
        img = _shot(page, tmp_path / "wait.png")
        distinct, coverage = _scene_stats(img)
        if distinct > 500 and coverage > 0.03:
            return img
    raise AssertionError(f"scene did not render: {distinct} colours, {coverage:.3f} coverage")


def _wait_frame(page, predicate, timeout: float = 20.0) -> int:
    deadline = time.monotonic() + timeout
    frame = _status_frame(page)
    while time.monotonic() < deadline:
        frame = _status_frame(page)
        if predicate(frame):
            return frame
        time.sleep(0.2)
    raise AssertionError(f"frame shown stayed at {frame}")


def _save_screenshot(img: np.ndarray, path: Path) -> None:
    """Write ``img`` as a PNG small enough to commit (quantized to 256 colours if needed)."""
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    pic = Image.fromarray(img)
    tmp = path.with_suffix(".tmp.png")
    pic.save(tmp, optimize=True)
    if tmp.stat().st_size > 400_000:  # keep the committed copy small
        pic.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(tmp, optimize=True)
    os.replace(tmp, path)


@needs_chromium
@pytest.mark.timeout(480)  # a hang guard: on the shared 2 cores under load it took 256 s
def test_view_in_real_browser(tmp_path: Path) -> None:
    from playwright.sync_api import sync_playwright

    from motionsphere import io as msio
    from motionsphere.edit import edit_motion
    from motionsphere.hinge_fit import fit_hinges

    motion = constructed_capture()
    served = _Served(tmp_path, motion)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
            page = browser.new_page(viewport=VIEWPORT)
            errors: list[str] = []
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.goto(served.url)
            page.wait_for_selector("canvas", timeout=60_000)
            page.get_by_text(re.compile(r"^Frame 0$")).first.wait_for(timeout=60_000)
            # The "software WebGL" notice covers part of the scene: close it.
            page.get_by_text("Software WebGL rendering detected").first.wait_for(timeout=5_000)
            # (its close button races React's mount; hiding it is what a user's click does)
            page.add_style_tag(content="#webgl-software-rendering{display:none!important}")
            assert page.evaluate("() => !!document.querySelector('canvas').getContext")

            first = _wait_rendered(page, tmp_path)
            distinct, coverage = _scene_stats(first)
            assert distinct > 500, "canvas looks blank"
            # Scene labels are drawn in WebGL, not the DOM; the GUI says what is shown.
            assert page.get_by_text(re.compile(r"In KUA: ")).count() >= 1
            assert page.get_by_text("Twist τ of the bead", exact=False).count() == 1

            # Move the timeline from the page: the server's frame follows, the picture too.
            _set_value(page, "Frame", "150")
            assert _wait_frame(page, lambda f: f == 150) == 150
            moved = _wait_rendered(page, tmp_path)
            changed = np.mean(np.any(moved[SCENE] != first[SCENE], axis=-1))
            assert changed > 0.002, f"picture did not change with the frame ({changed:.4f})"

            # Play, then pause: the frame advances by itself.
            _click(page, "Play")
            playing_at = _wait_frame(page, lambda f: f > 160)
            _click(page, "Pause")
            assert playing_at > 150

            # Edit: α = 0.5, apply; the EHMD avatar and spheres appear.
            _set_value(page, "α (pose preservation)", "0.5")
            _click(page, "Apply edit")
            page.get_by_text(re.compile(r"α = 0\.50")).first.wait_for(timeout=60_000)
            report = re.compile(r"right lower leg: KUA [\d.]+% → [\d.]+%")
            page.get_by_text(report).first.wait_for()
            edited = _wait_rendered(page, tmp_path)
            distinct_e, coverage_e = _scene_stats(edited)
            assert coverage_e > coverage, "EHMD avatar and spheres did not add to the picture"
            assert distinct_e > 500

            # Export the edit and a PNG of the view into the export directory only.
            _click(page, "Save PNG of current view")
            page.get_by_text(re.compile(r"^Saved ")).first.wait_for(timeout=60_000)
            pngs = list(served.export_dir.glob("*.png"))
            assert len(pngs) == 1 and pngs[0].stat().st_size > 10_000
            from PIL import Image

            rendered = np.asarray(Image.open(pngs[0]))
            assert rendered.ndim == 3 and len(np.unique(rendered.reshape(-1, rendered.shape[-1]),
                                                        axis=0)) > 200
            _click(page, "Export edited")
            page.get_by_text(re.compile(r"^Exported ")).first.wait_for(timeout=60_000)
            out = served.export_dir / "walk_constructed_edited.npz"
            assert out.exists()
            full = msio.read(out)

            # Key frames: auto-select 4, add the current frame, rings on the spheres.
            _set_value(page, "Key frame count", "4")
            _click(page, "Auto-select key frames")
            page.get_by_text("4 key frames", exact=True).first.wait_for(timeout=60_000)
            assert page.get_by_text("first frame", exact=False).count() >= 1
            _set_value(page, "Frame", "290")
            assert _wait_frame(page, lambda f: f == 290) == 290
            _click(page, "Add key frame")
            page.get_by_text("5 key frames", exact=True).first.wait_for(timeout=30_000)
            page.get_by_text("(4.83 s): manual", exact=False).first.wait_for(timeout=10_000)
            page.get_by_text(re.compile(r"key frame \d/5 \(manual\)")).first.wait_for()
            keyed = _wait_rendered(page, tmp_path)
            assert _key_pixels(keyed) > _key_pixels(edited) + 50, "no key-frame rings drawn"
            changed = np.mean(np.any(keyed[SCENE] != edited[SCENE], axis=-1))
            assert changed > 0.002, f"rings/frame change not visible ({changed:.4f})"

            # Edit through the key frames: the report gives the interpolation artefact.
            _check(page, "Through key frames")
            _click(page, "Apply edit")
            page.get_by_text(re.compile(r"EHMD through 5 key frames \(slerp\), α = 0\.50")
                             ).first.wait_for(timeout=60_000)
            artefact = page.get_by_text(re.compile(r"artefact vs the full edit: p95 [\d.]+°"))
            p95 = float(re.search(r"p95 ([\d.]+)°", artefact.first.inner_text()).group(1))
            assert p95 > 0.0
            _click(page, "Export edited")
            page.get_by_text(re.compile(r"^Exported ")).first.wait_for(timeout=60_000)
            keyed_edit = msio.read(out)
            # The server used exactly the listed key frames, 290 among them: the key frames
            # carry the per-frame edit of those frames, the frames between are interpolated.
            frames = keyed_edit.meta["keyframes"]["frames"]
            assert len(frames) == 5 and 290 in frames and frames[0] == 0
            assert keyed_edit.meta["keyframes"]["interp"] == "slerp"
            # (about the hinges `view` fits to the whole capture: zeros and lateral zeros)
            fitted = fit_hinges(motion, axes=False)[0]
            at_keys = edit_motion(fitted.frames(np.asarray(frames)), alpha=0.5).motion
            dots = np.abs(np.sum(keyed_edit.orientations[frames] * at_keys.orientations, -1))
            assert np.all(dots > 1 - 1e-9)
            between = np.setdiff1d(np.arange(motion.n_frames), frames)
            gap = np.abs(np.sum(keyed_edit.orientations[between] * full.orientations[between],
                                -1))
            assert np.min(gap) < 1 - 1e-4, "frames between the keys equal the full edit"
            assert not errors, errors
            shots = [tmp_path / "viewer.png"]
            if os.environ.get(SCREENSHOT_ENV):
                shots.append(Path(os.environ[SCREENSHOT_ENV]).resolve())
            for shot in shots:
                _save_screenshot(keyed, shot)
            browser.close()
    finally:
        served.stop()
    for shot in shots:
        assert shot.exists() and 10_000 < shot.stat().st_size < 400_000


def test_export_path_stays_in_export_dir(tmp_path: Path) -> None:
    from motionsphere.viz.viewer import launch_viewer

    export = tmp_path / "exports"
    export.mkdir()
    outside = tmp_path / "secret.npz"
    (export / "link.npz").symlink_to(outside)
    viewer = launch_viewer(constructed_capture(60), port=_free_port(), export_dir=export)
    try:
        assert viewer._export_path("edited.npz") == export.resolve() / "edited.npz"
        for bad in ("../x.npz", "/etc/passwd", "a/b.npz", ".hidden", "", "x\0.npz", "..",
                    "link.npz", "sub\\x.npz"):
            with pytest.raises(ValueError):
                viewer._export_path(bad)
        with pytest.raises(ValueError, match="apply the edit"):
            viewer.export_edited("edited.npz")
    finally:
        viewer.stop()
    assert not outside.exists()


def test_timeline_violations_and_edit_in_process(tmp_path: Path) -> None:
    from motionsphere.viz.viewer import launch_viewer

    motion = constructed_capture(300)
    viewer = launch_viewer(motion, port=_free_port(), export_dir=tmp_path)
    try:
        assert viewer.shown_segments == ("right_lower_arm", "left_lower_arm",
                                         "right_lower_leg", "left_lower_leg")
        viewer.frame = 10_000
        assert viewer.frame == motion.n_frames - 1
        viewer.frame = 0
        kua = viewer.kua_frames("right_lower_leg")
        assert 0 < kua.mean() < 1
        hit = viewer.next_violation()
        assert hit is not None and hit == viewer.frame
        assert any(viewer.kua_frames(n)[hit] for n in viewer.shown_segments)
        # A wider lateral tolerance shrinks the KUA fraction.
        viewer.set_region("right_lower_leg", lateral_tolerance=40.0, flexion_min=0.0,
                          flexion_max=150.0)
        assert viewer.kua_frames("right_lower_leg").mean() < kua.mean()
        edited = viewer.apply_edit(alpha=1.0)
        assert edited.n_frames == motion.n_frames
        assert viewer.kua_frames("right_lower_arm", "EHMD").mean() < viewer.kua_frames(
            "right_lower_arm").mean()
    finally:
        viewer.stop()


def test_keyframes_in_process(tmp_path: Path) -> None:
    from motionsphere import keyframes as kf
    from motionsphere.edit import edit_motion
    from motionsphere.errors import InputError
    from motionsphere.viz.viewer import launch_viewer

    motion = constructed_capture(240)
    viewer = launch_viewer(motion, port=_free_port(), export_dir=tmp_path)
    try:
        assert viewer.keyframes is None and viewer.next_keyframe() is None
        with pytest.raises(ValueError, match="no key frames"):
            viewer.apply_edit(through_keyframes=True)
        viewer.frame = 100
        viewer.add_keyframe()
        viewer.add_keyframe(30)
        viewer.add_keyframe(100)  # already a key: unchanged
        assert viewer.keyframes.frames.tolist() == [30, 100]
        assert viewer.keyframes.reasons == ["manual", "manual"]
        assert "key frame 2/2 (manual)" in viewer._status.content
        viewer.frame = 0
        assert [viewer.next_keyframe(), viewer.next_keyframe(), viewer.next_keyframe()] == [
            30, 100, None]
        assert viewer.frame == 100 and viewer.previous_keyframe() == 30
        assert viewer.previous_keyframe() is None and viewer.frame == 30
        viewer.remove_keyframe()  # the current frame, 30
        assert viewer.keyframes.frames.tolist() == [100]
        viewer.remove_keyframe(100)
        assert viewer.keyframes is None and "keys" not in viewer._avatar_nodes
        with pytest.raises(InputError):
            viewer.set_keyframes([5, 5])

        auto = viewer.auto_keyframes(count=5)
        assert len(auto) == 5 and auto.reasons[0] == "first frame"
        assert "5 key frames" in viewer._keys_md.content
        viewer.add_keyframe(120)
        keys = viewer.keyframes
        # One ring per key frame and shown sphere (4 SHMD spheres; no EHMD yet).
        rings = viewer._avatar_nodes["keys"].batched_positions
        assert len(rings) == len(keys) * 4
        centre = viewer._layout()[("SHMD", "right_lower_leg")]
        d = viewer._shmd.display("right_lower_leg")[keys.frames]
        k = len(keys)
        assert np.allclose(rings[2 * k:3 * k], centre + 0.38 * 1.06 * d, atol=1e-5)

        out = viewer.apply_edit(alpha=0.5, through_keyframes=True, mode="cubic", ease="out")
        ref = kf.edit_keyframes(motion, keys, edit_fn=lambda m: edit_motion(m, alpha=0.5).motion,
                                mode="cubic", ease="out")
        assert np.array_equal(np.nan_to_num(out.orientations), np.nan_to_num(ref.orientations))
        assert out.meta["keyframes"]["frames"] == keys.frames.tolist()
        full = edit_motion(motion, alpha=0.5).motion
        art = kf.keyframe_artifacts(out, full, keyframes=keys)
        assert viewer.last_keyframe_artifacts["overall"] == art["overall"]
        assert viewer.last_edit["through_keyframes"] and viewer.last_edit["mode"] == "cubic"
        p95 = art["overall"]["vs_full_edit_deg"]["p95"]
        assert f"p95 {p95:.2f}°" in viewer._report_md.content
        assert f"through {len(keys)} key frames (cubic, out), α = 0.50" in viewer._report_md.content
        assert viewer._mode_dd.value == "cubic" and viewer._through_cb.value
        # EHMD spheres now carry rings too.
        assert len(viewer._avatar_nodes["keys"].batched_positions) == len(keys) * 8
        # Without the checkbox the full per-frame edit runs again.
        plain = viewer.apply_edit(through_keyframes=False)
        assert np.array_equal(np.nan_to_num(plain.orientations), np.nan_to_num(full.orientations))
        assert viewer.last_keyframe_artifacts is None
        with pytest.raises(ValueError, match="interpolation"):
            viewer.apply_edit(mode="bezier")
    finally:
        viewer.stop()


def test_view_command_help_and_host_warning() -> None:
    from motionsphere.cli import view_cmd

    assert view_cmd._is_loopback("127.0.0.1") and view_cmd._is_loopback("::1")
    assert view_cmd._is_loopback("localhost")
    assert not view_cmd._is_loopback("0.0.0.0") and not view_cmd._is_loopback("192.168.1.2")
    out = subprocess.run([sys.executable, "-m", "motionsphere", "view", "--help"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "--export-dir" in out.stdout and "127.0.0.1" in out.stdout
