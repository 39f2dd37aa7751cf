"""Calibration from a standing pose (eq. 1–2 of motionsphere.calibration) and the mounting check.

Sensors are made from a known admissible motion (``synth``'s truth) and known, random
sensor-to-segment rotations; expectations come from the skeleton (``rest``, the world
directions), so the tests hold for whatever segment frames the built-in skeleton uses.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motionsphere import calibration as cb
from motionsphere import io
from motionsphere import quaternion as qt
from motionsphere.motion import Motion
from motionsphere.skeleton import WORLD_FORWARD, WORLD_UP
from motionsphere.synth import synthesize

LOWER = ("pelvis", "chest", "right_upper_leg", "right_lower_leg", "left_upper_leg",
         "left_lower_leg", "right_foot", "left_foot")
HEADING = np.deg2rad(-63.0)


def standing_then_walking(fps=100.0, stand_s=1.5, walk_s=8.0, seed=0) -> Motion:
    """Segment orientations: ``stand_s`` in the attention pose facing ``HEADING``, then the
    admissible walk of ``synth`` (turned to start with that heading)."""
    walk = synthesize("walk", walk_s, fps, seed).truth.motion
    sk = walk.skeleton.subset(LOWER)
    cols = [walk.skeleton.index(n) for n in LOWER]
    h = qt.from_axis_angle(WORLD_UP, HEADING)
    stand = np.broadcast_to(qt.multiply(h[None], sk.rest), (int(stand_s * fps), len(LOWER), 4))
    # rotate the walk so its first frame's pelvis heading continues the standing one
    first = walk.orientations[0, cols[0]]
    fwd = qt.rotate(first, qt.rotate(qt.conjugate(sk.rest[0]), WORLD_FORWARD))
    yaw = np.arctan2(np.cross(WORLD_FORWARD, fwd) @ WORLD_UP, WORLD_FORWARD @ fwd)
    turn = qt.from_axis_angle(WORLD_UP, HEADING - yaw)
    moving = qt.multiply(turn, walk.orientations[:, cols])
    return Motion(np.concatenate([stand, moving]), fps=fps, skeleton=sk)


def sensors_of(segments: Motion, seed=1, noise_deg=0.0) -> tuple[Motion, np.ndarray]:
    """Raw sensors R_sensor = R_segment · C_s with random C_s; the pelvis sensor's z axis is
    mounted pointing forward (so heading axis 'z' applies, as on OpenSense's recording)."""
    sk = segments.skeleton
    c = Rotation.random(len(sk), random_state=seed).as_quat(scalar_first=True)
    # pelvis: C_p z = rest_p⁻¹ forward, times a twist about z
    fwd_local = qt.rotate(qt.conjugate(sk.rest[0]), WORLD_FORWARD)
    c[0] = qt.multiply(qt.between_vectors(np.array([0, 0, 1.0]), fwd_local),
                       qt.from_axis_angle(np.array([0, 0, 1.0]), 0.7))
    q = qt.multiply(segments.orientations, c[None])
    if noise_deg:
        rng = np.random.default_rng(seed)
        q = qt.multiply(q, qt.exp(rng.normal(scale=np.deg2rad(noise_deg), size=q.shape[:-1]
                                             + (3,))))
    raw = replace(segments, orientations=q, meta={"orientation_frames": "sensor"})
    return raw, c


def same_rotation(a, b, tol=1e-9):
    return bool(np.all(np.abs(np.abs(np.sum(a * b, axis=-1)) - 1.0) < tol))


@pytest.fixture(scope="module")
def truth():
    return standing_then_walking()


def test_calibration_recovers_segments_and_mounting(truth):
    raw, c = sensors_of(truth)
    motion, cal = cb.calibrate(raw)
    assert cal.period.start == 0 and cal.period.still
    assert cal.period.stop <= 150  # inside the standing pose
    assert cal.heading_deg == pytest.approx(np.rad2deg(HEADING), abs=1e-6)
    assert same_rotation(cal.sensor_to_segment, c)
    assert same_rotation(motion.orientations, truth.orientations)
    assert motion.fps == raw.fps and motion.n_frames == raw.n_frames
    assert motion.meta["orientation_frames"] == "segment"
    # eq. (1)-(2): at the standing pose every segment is heading · rest
    h = qt.from_axis_angle(WORLD_UP, HEADING)
    assert same_rotation(motion.orientations[10], qt.multiply(h[None], motion.skeleton.rest))
    assert cal.ok, [f.message for f in cal.findings if not f.ok]


def test_still_period_is_found_after_a_fidget(truth):
    raw, _ = sensors_of(truth)
    q = raw.orientations.copy()
    wobble = qt.from_axis_angle(np.array([1.0, 0, 0]), 0.3 * np.sin(np.arange(30) / 3.0))
    q[:30] = qt.multiply(wobble[:, None], q[:30])
    p = cb.find_still_period(replace(raw, orientations=q))
    assert p.still and p.start >= 29 and p.stop <= 150


def test_stillness_is_reported_per_sensor(truth):
    raw, _ = sensors_of(truth, noise_deg=0.005)  # about 1°/s of noise, as real sensors
    q = raw.orientations.copy()
    j = raw.skeleton.index("left_foot")
    # one sensor drifts slowly during the standing pose: 2°/s about its own z axis
    drift = qt.from_axis_angle(np.array([0, 0, 1.0]), np.deg2rad(2.0) * np.arange(150) / 100)
    q[:150, j] = qt.multiply(q[:150, j], drift)
    _, cal = cb.calibrate(replace(raw, orientations=q))
    speeds = cal.period.mean_speed_deg_s
    assert speeds[j] == max(speeds) and speeds[j] > 1.0
    assert cal.period.spread_deg[j] > 0.9
    report = cb.report(cal, replace(raw, orientations=q))
    assert set(report["sensors"]) == set(LOWER)


def test_no_still_window_is_said(truth):
    raw, _ = sensors_of(truth)
    moving = raw.frames(slice(200, None))
    p = cb.find_still_period(moving, threshold_deg_s=0.5)
    assert not p.still


def test_user_frames(truth):
    raw, c = sensors_of(truth)
    _, cal = cb.calibrate(raw, frames=(20, 60))
    assert (cal.period.start, cal.period.stop) == (20, 60)
    assert same_rotation(cal.sensor_to_segment, c)
    with pytest.raises(ValueError, match="outside"):
        cb.calibrate(raw, frames=(0, 10**6))


def swap(raw: Motion, a: str, b: str) -> Motion:
    """The recording with the files of segments a and b exchanged in the mapping."""
    q = raw.orientations.copy()
    i, j = raw.skeleton.index(a), raw.skeleton.index(b)
    q[:, [i, j]] = q[:, [j, i]]
    return replace(raw, orientations=q)


@pytest.mark.parametrize("a,b,named,check", [
    ("right_upper_leg", "left_upper_leg", "upper_leg", "left_right"),
    ("right_lower_leg", "left_lower_leg", "lower_leg", "left_right"),
    ("right_foot", "left_foot", "foot", "left_right"),
    ("left_upper_leg", "left_lower_leg", "left_lower_leg", "hinge"),
])
def test_swapped_sensors_are_caught_and_named(truth, a, b, named, check):
    raw, _ = sensors_of(truth)
    motion, cal = cb.calibrate(swap(raw, a, b))
    assert not cal.ok
    bad = [f for f in cal.findings if not f.ok]
    assert any(f.check == check and named in f.message for f in bad), \
        [f.message for f in bad]
    if check == "left_right":
        assert any(f.check == "left_right" and f.segments == (f"right_{named}", f"left_{named}")
                   for f in bad)
    # named, not edited: the calibrated capture is just the swapped data calibrated
    assert motion.n_frames == raw.n_frames


def test_wrong_heading_axis_makes_knees_flex_the_wrong_way(truth):
    raw, _ = sensors_of(truth)
    _, cal = cb.calibrate(raw, heading_axis="-z")
    wrong = [f for f in cal.findings if f.check == "hinge" and not f.ok]
    assert {f.segments[1] for f in wrong} == {"right_lower_leg", "left_lower_leg"}
    assert all("wrong way" in f.message for f in wrong)


def test_calibrated_capture_keeps_rate_through_every_format(truth, tmp_path):
    raw, _ = sensors_of(truth)
    motion, _ = cb.calibrate(raw)
    for name in ("cal.npz", "cal.csv", "cal.bvh"):
        back = io.read(io.write(motion, tmp_path / name)[0])
        assert back.fps == 100.0, name
    # the TotalCapture layout holds the sensors themselves and the calibration beside them
    # (and, the rate not being TotalCapture's 60 Hz, the .fps sidecar that carries it)
    written = io.write(motion, tmp_path / "s1_cal_Xsens.sensors")
    assert sorted(p.name for p in written) == sorted([
        "s1_cal_Xsens.sensors", "s1_cal_calib_imu_ref.txt", "s1_cal_calib_imu_bone.txt",
        "s1_cal_Xsens.sensors.fps"])
    back = io.totalcapture.read_capture(written[0])
    assert back.fps == 100.0
    cols = [back.skeleton.index(n) for n in motion.skeleton.names]
    assert same_rotation(back.orientations[:, cols], motion.orientations, tol=1e-6)


def test_cli_calibrate_writes_and_refuses_to_overwrite(truth, tmp_path):
    raw, _ = sensors_of(truth)
    raw.meta["time"] = np.arange(raw.n_frames) / raw.fps
    src = io.write(replace(raw, meta={**raw.meta, "format": "sto"}), tmp_path / "raw.sto")[0]
    out = tmp_path / "cal.npz"
    cmd = [sys.executable, "-m", "motionsphere", "calibrate", str(src), "-o", str(out)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "stillness of the standing pose" in r.stdout and "ok   hinge" in r.stdout
    assert same_rotation(io.read(out).orientations, truth.orientations, tol=1e-9)
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 2 and "--force" in r.stderr
