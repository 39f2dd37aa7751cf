"""The real Xsens recording of OpenSense's example (tests/data/opensense/, an excerpt: 10 s of
8 lower-body IMUs at 100 Hz, 5 s standing then walking): raw files → calibrated → edited."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from motionsphere import calibration as cb
from motionsphere import io
from motionsphere import quaternion as qt
from motionsphere.edit import edit_motion

DATA = Path(__file__).parent / "data" / "opensense"
MAPPING = DATA / "myIMUMappings.xml"
# The whole recording (OpenSense's example folder: IMUData/, myIMUMappings.xml), where present.
FULL = Path(os.environ.get("MOTIONSPHERE_OPENSENSE_EXAMPLE", "/nonexistent"))
KNEES = ("right_lower_leg", "left_lower_leg")


def hinge_angles(motion, child):
    """Lateral swing β = asin(ŵ·ĥ) and flexion φ (degrees) of a hinge child, paper eq. 1."""
    sk = motion.skeleton
    q = qt.multiply(qt.conjugate(motion.segment(sk[child].parent)), motion.segment(child))
    d0, h, n = sk.hinge_frame(child)
    w = qt.rotate(q, sk.bone_axes[sk.index(child)])
    return np.rad2deg(np.arcsin(np.clip(w @ h, -1, 1))), np.rad2deg(np.arctan2(w @ n, w @ d0))


@pytest.fixture(scope="module")
def calibrated():
    raw = io.read_raw(DATA, mapping=MAPPING)
    return raw, *cb.calibrate(raw)


def test_reads_at_its_own_rate(calibrated):
    raw, motion, _ = calibrated
    assert raw.fps == 100.0 and motion.fps == 100.0
    assert raw.n_frames == 1000 and not raw.missing.any()
    assert set(raw.skeleton.names) == {"pelvis", "chest", "right_upper_leg", "right_lower_leg",
                                       "left_upper_leg", "left_lower_leg", "right_foot",
                                       "left_foot"}
    # gravity: every accelerometer, turned into the world by its sensor's orientation, reads
    # about +9.8 m/s² straight up while the subject stands (Y up here)
    acc = qt.rotate(raw.orientations[:100], raw.channels["acc"][:100])
    assert np.allclose(np.median(acc, axis=0), [0, 9.8, 0], atol=0.15)


def test_calibrates_on_the_standing_pose_and_passes_the_checks(calibrated):
    _, motion, cal = calibrated
    assert cal.period.still and cal.period.stop <= 500  # within the 5 s of standing
    assert np.all(cal.period.mean_speed_deg_s < 3.0)  # a real person standing: ~1-2°/s
    assert cal.ok, [f.message for f in cal.findings if not f.ok]
    hinge = {f.segments[1]: f for f in cal.findings if f.check == "hinge"}
    assert set(hinge) == set(KNEES)
    for knee in KNEES:  # knees flex the right way, well into a walk's range
        assert hinge[knee].values["flexion_p95_deg"] > 40.0


def test_knee_lateral_swing_before_and_after_the_edit(calibrated):
    _, motion, _ = calibrated
    edited = edit_motion(motion).motion
    for knee in KNEES:
        lateral, flexion = hinge_angles(motion, knee)
        p95 = float(np.percentile(np.abs(lateral), 95))
        print(f"{knee}: lateral swing p95 before the edit {p95:.1f}°")
        assert 4.0 <= p95 <= 20.0  # real knees: 8–14°
        lat_e, flex_e = hinge_angles(edited, knee)
        bent = flex_e >= 30.0
        assert bent.sum() > 50
        assert np.abs(lat_e[bent]).max() <= 1.0
    assert not np.isnan(edited.orientations).any()
    changed = [n for n in motion.skeleton.names
               if not np.array_equal(motion.segment(n), edited.segment(n))]
    assert set(changed) <= {"right_upper_leg", "right_lower_leg", "left_upper_leg",
                            "left_lower_leg"}


def test_two_commands_from_raw_files_to_an_edited_capture(tmp_path):
    cal = tmp_path / "walk.npz"
    r = subprocess.run([sys.executable, "-m", "motionsphere", "calibrate", str(DATA),
                        "--mapping", str(MAPPING), "-o", str(cal)], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "100 Hz" in r.stdout and "_00B4227C" in r.stdout
    r = subprocess.run([sys.executable, "-m", "motionsphere", "edit", str(cal), "-o",
                        str(tmp_path / "walk_ehmd.npz")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "not edited: right_lower_arm, left_lower_arm" in " ".join(r.stderr.split())
    edited = io.read(tmp_path / "walk_ehmd.npz")
    assert edited.fps == 100.0 and edited.n_frames == 1000


def test_swapping_two_files_in_the_mapping_is_caught(tmp_path):
    text = MAPPING.read_text()
    # exchange the right and left thigh sensors
    text = text.replace("_00B4227C", "@R").replace("_00B421EE", "_00B4227C").replace(
        "@R", "_00B421EE")
    swapped = tmp_path / "swapped.xml"
    swapped.write_text(text)
    r = subprocess.run([sys.executable, "-m", "motionsphere", "calibrate", str(DATA),
                        "--mapping", str(swapped), "-o", str(tmp_path / "x.npz")],
                       capture_output=True, text=True)
    assert r.returncode == 2, r.stdout + r.stderr
    out = " ".join(r.stdout.split())
    assert "FAIL left_right" in out and "upper_leg sensors are swapped" in out
    assert r.stderr.count("\n") == 1 and "mounting check failed" in r.stderr
    assert not (tmp_path / "x.npz").exists()  # nothing written


@pytest.mark.skipif(not (FULL / "IMUData").is_dir(),
                    reason="MOTIONSPHERE_OPENSENSE_EXAMPLE does not name the whole recording")
def test_whole_recording():
    raw = io.read_raw(FULL / "IMUData", mapping=FULL / "myIMUMappings.xml")
    # files of 2,432–2,505 samples: the frames are the span every sensor recorded
    assert raw.n_frames == 2432 and raw.fps == 100.0
    motion, cal = cb.calibrate(raw)
    assert cal.ok
    for knee in KNEES:
        lateral, _ = hinge_angles(motion, knee)
        assert 4.0 <= np.percentile(np.abs(lateral), 95) <= 20.0


# ------------------------------------------------ a lower-body capture through every command
def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "motionsphere", *map(str, args)],
                          capture_output=True, text=True)


@pytest.fixture(scope="module")
def capture_file(calibrated, tmp_path_factory):
    path = tmp_path_factory.mktemp("lower") / "walk.npz"
    io.write(calibrated[1], path)
    return path


def test_inspect_says_what_is_absent(capture_file):
    import json

    r = run_cli("inspect", capture_file, "--json")
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert set(report["segments"]) == {"chest", "right_upper_leg", "right_lower_leg",
                                       "left_upper_leg", "left_lower_leg", "right_foot",
                                       "left_foot"}
    # said once, on stderr, so the JSON on stdout stays the report
    assert r.stderr == (f"{capture_file}: not in this capture (skipped, nothing invented): "
                        "right_upper_arm, right_lower_arm, left_upper_arm, left_lower_arm, "
                        "head; not edited: right_lower_arm, left_lower_arm\n")


@pytest.mark.parametrize("suffix", [".npz", ".csv", ".bvh", ".sto"])
def test_edit_to_every_format_keeps_segments_and_rate(capture_file, tmp_path, suffix):
    out = tmp_path / f"ehmd{suffix}"
    r = run_cli("edit", capture_file, "-o", out)
    assert r.returncode == 0, r.stderr
    back = io.read_raw(out) if suffix == ".sto" else io.read(out)
    assert back.fps == 100.0 and back.n_frames == 1000
    assert len(back.skeleton) == 8 or suffix in (".csv", ".bvh")
    present = ~back.missing.all(axis=0)
    assert present.sum() == 8  # the lower body, nothing invented for the rest


def test_eval_plot_and_keyframes(capture_file, tmp_path):
    import json

    r = run_cli("eval", capture_file, "--json")
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    swing = report["segments"]["right_lower_leg"]["lateral_swing_deg"]
    assert swing["ehmd"]["p95"] < swing["shmd"]["p95"] / 2
    assert "not edited: right_lower_arm, left_lower_arm" in r.stderr
    for args in (("--segment", "left_lower_leg", "--edited"), ("--avatar",)):
        out = tmp_path / f"{args[0].strip('-')}.png"
        r = run_cli("plot", capture_file, *args, "-o", out)
        assert r.returncode == 0, r.stderr
        assert out.stat().st_size > 10_000
    r = run_cli("plot", capture_file, "--segment", "right_lower_arm", "-o", tmp_path / "x.png")
    assert r.returncode == 2 and "unknown segment 'right_lower_arm'" in r.stderr
    r = run_cli("edit", capture_file, "-o", tmp_path / "kf.npz", "--keyframes", "auto",
                "--count", "40")
    assert r.returncode == 0, r.stderr
    assert io.read(tmp_path / "kf.npz").n_frames == 1000


def test_positions_and_stream(calibrated):
    from motionsphere.kinematics import estimate_positions
    from motionsphere.stream import StreamEditor

    _, motion, _ = calibrated
    est = estimate_positions(motion.orientations, motion.skeleton, motion.fps)
    assert np.all(np.isfinite(est.root)) and est.n_steps >= 3  # steps of the 5 s walk
    path = np.sum(np.linalg.norm(np.diff(est.root[:, [0, 2]], axis=0), axis=1))
    assert path > 1.0  # metres walked, from the feet alone
    editor = StreamEditor(motion.skeleton, fps=motion.fps)
    batch = edit_motion(motion).motion
    for t in range(0, 1000, 7):
        frame = editor.push(t, t / motion.fps, motion.orientations[t])
        assert set(frame.edited) <= {"right_lower_leg", "left_lower_leg"}
        dot = np.abs(np.sum(np.array(frame.quats) * batch.orientations[t], axis=-1))
        assert np.allclose(dot, 1.0, atol=1e-9)


def test_viewer_shows_the_segments_present(calibrated, tmp_path):
    pytest.importorskip("viser")
    import socket

    from motionsphere.viz.viewer import launch_viewer

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    viewer = launch_viewer(calibrated[1].frames(slice(650, 850)), port=port, export_dir=tmp_path)
    try:
        assert viewer.shown_segments == ("right_lower_leg", "left_lower_leg")
        edited = viewer.apply_edit(alpha=1.0)
        assert edited.n_frames == 200 and edited.skeleton.names == calibrated[1].skeleton.names
        lateral, flexion = hinge_angles(edited, "right_lower_leg")
        assert np.abs(lateral[flexion >= 30.0]).max() <= 1.0
    finally:
        viewer.stop()


def test_eval_with_truth_on_a_lower_body_subset(tmp_path):
    """Orientation and position errors against ground truth with only the lower body."""
    import json
    from dataclasses import replace

    from motionsphere.synth import synthesize, write_capture

    cap = synthesize("walk", 12.0, 100.0, 3)
    write_capture(cap, tmp_path, "walk")
    keep = ["pelvis", "chest", "right_upper_leg", "right_lower_leg", "left_upper_leg",
            "left_lower_leg", "right_foot", "left_foot"]
    m = cap.sensors
    cols = [m.skeleton.index(n) for n in keep]
    low = replace(m, orientations=m.orientations[:, cols], skeleton=m.skeleton.subset(keep),
                  channels={k: v[:, cols] for k, v in m.channels.items()})
    io.write(low, tmp_path / "low.npz")
    r = run_cli("eval", tmp_path / "low.npz", "--truth", tmp_path, "--json")
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert set(report["segments"]) == set(keep) - {"pelvis"}
    for side in ("shmd", "ehmd"):
        assert np.isfinite(report["joint_position_error_cm"][side]["median"])
        assert np.isfinite(report["pelvis_drift_cm"][side]["rmse"])
    knee = report["segments"]["right_lower_leg"]["orientation_error_deg"]
    assert np.isfinite(knee["shmd"]["median"]) and np.isfinite(knee["ehmd"]["median"])
