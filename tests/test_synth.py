"""Synthetic captures: admissible truth, feet that do not slide, real IMU error statistics."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from motionsphere import io, synth
from motionsphere import quaternion as qt
from motionsphere.cli import main
from motionsphere.sphere import segment_angles
from motionsphere.synth.curves import GRAVITY
from motionsphere.synth.statistics import error_statistics

DEG = np.pi / 180.0
KNEES = ("right_lower_leg", "left_lower_leg")
ELBOWS = ("right_lower_arm", "left_lower_arm")


@pytest.fixture(scope="module")
def walk():
    return synth.synthesize("walk", 30.0, seed=0)


@pytest.fixture(scope="module")
def mixed():
    return synth.synthesize("mixed", 75.0, seed=0)


@pytest.fixture(scope="module")
def rom():
    return synth.synthesize("rom", 60.0, seed=0)


@pytest.fixture(scope="module")
def acting():
    return synth.synthesize("acting", 45.0, seed=0)


def _all(walk, mixed, rom, acting=None):
    return {"walk": walk, "mixed": mixed, "rom": rom, "acting": acting}


# ----------------------------------------------------------------------------- truth
@pytest.mark.parametrize("name", ["walk", "mixed", "rom", "acting"])
def test_truth_is_admissible(name, walk, mixed, rom, acting):
    cap = _all(walk, mixed, rom, acting)[name]
    truth = cap.truth.motion
    sk = truth.skeleton
    assert not np.isnan(truth.orientations).any()
    assert not np.isnan(cap.truth.joints).any() and not np.isnan(cap.truth.ends).any()
    np.testing.assert_allclose(qt.norm(truth.orientations), 1.0, atol=1e-12)
    local = truth.local()
    for knee in KNEES:
        a = segment_angles(local, sk, knee)
        if name in ("walk", "acting"):  # a hinge about the person's own zero (_check_own_knee_zero)
            _check_own_knee_zero(cap, knee, local)
            continue
        assert np.abs(a.lateral).max() <= 1e-9
        assert np.abs(a.twist).max() <= 1e-9
        assert a.flexion.min() >= -1e-9 and a.flexion.max() <= 150 * DEG
    for elbow in ELBOWS:
        a = segment_angles(local, sk, elbow)
        assert np.abs(a.lateral).max() <= 1e-9
        assert np.abs(a.twist).max() <= 90 * DEG + 1e-9
        assert a.flexion.min() >= -1e-9 and a.flexion.max() <= 150 * DEG
    # ball joints inside a human range
    for hip in ("right_upper_leg", "left_upper_leg"):
        a = segment_angles(local, sk, hip)
        assert -35 * DEG < a.flexion.min() and a.flexion.max() < 120 * DEG
        assert np.abs(a.lateral).max() < 50 * DEG
        assert np.abs(a.twist).max() < 45 * DEG
    for shoulder in ("right_upper_arm", "left_upper_arm"):
        assert np.abs(segment_angles(local, sk, shoulder).twist).max() <= 90 * DEG + 1e-9
    for seg in ("chest", "head"):
        assert qt.angle(local[:, sk.index(seg)]).max() < 20 * DEG
    # the truth is smooth: no segment turns by more than 15° between frames
    step = qt.angle_between(truth.orientations[1:], truth.orientations[:-1])
    assert step.max() < 15 * DEG


def _check_own_knee_zero(cap, knee, local):
    """The truth's knee flexes about the skeleton's hinge axis ĥ from the person's own
    straight-knee direction, tilted outwards by δ (between the unloaded offset and the
    offset plus laxity): ``q_rel = rot(ĥ, φ) · rot(n̂, −β) · Q_rest`` with β = asin(ŵ·ĥ)."""
    sk = cap.truth.motion.skeleton
    d0, h, n = sk.hinge_frame(knee)
    beta = segment_angles(local, sk, knee).lateral
    lo = cap.info["knee_zero_lateral_deg"] * DEG
    hi = lo + cap.info["knee_laxity_deg"] * DEG
    assert 2.5 * DEG < lo < 5.0 * DEG and 1.5 * DEG < hi - lo < 3.5 * DEG
    assert lo - 1e-9 <= np.abs(beta).min() and np.abs(beta).max() <= hi + 1e-9
    # outwards: towards the hip's side of the body (the hip offset, seen in the thigh frame)
    thigh = sk.parents[sk.index(knee)]
    hip = sk.offsets()[thigh]
    outward = qt.rotate(qt.conjugate(sk.rest_relative(sk.names[thigh])), hip)
    assert np.all(np.sign(beta) == np.sign(np.dot(outward, h)))
    zero = qt.multiply(qt.from_axis_angle(n, -beta), sk.rest_relative(knee))
    r = qt.multiply(local[:, sk.index(knee)], qt.conjugate(zero))
    assert np.abs(np.cross(r[:, 1:], h)).max() < 1e-9  # a rotation about ĥ only
    phi = 2.0 * np.arctan2(r[:, 1:] @ h, r[:, 0])
    assert phi.min() >= -1e-9 and phi.max() <= 150 * DEG


@pytest.mark.parametrize("name", ["walk", "mixed", "rom", "acting"])
def test_feet_do_not_slide_or_sink(name, walk, mixed, rom, acting):
    cap = _all(walk, mixed, rom, acting)[name]
    truth = cap.truth.motion
    fps = truth.fps
    contact = truth.channels["contact"].astype(bool)
    support = truth.channels["support"]
    assert support.shape == (truth.n_frames,) and set(np.unique(support)) <= {-1, 0, 1}
    for i, side in enumerate(("right", "left")):
        assert np.all(contact[support == i, i])  # the supporting foot touches the floor
        lowest = None
        for point in ("heel", "toe"):
            p = cap.truth.extra_joints[f"{side}_{point}"]
            assert p[:, 1].min() > -1e-9  # never below the floor
            on = (p[1:, 1] < 1e-6) & (p[:-1, 1] < 1e-6) & contact[1:, i] & contact[:-1, i]
            speed = np.linalg.norm(np.diff(p, axis=0), axis=1) * fps
            assert on.sum() > 0.1 * truth.n_frames
            assert speed[on].max() < 1e-3, f"{side} {point} slides"
            low = p[:, 1]
            lowest = low if lowest is None else np.minimum(lowest, low)
        # a foot in contact has a point on the floor
        assert np.abs(lowest[contact[:, i]]).max() < 1e-6
    # the pelvis hangs on the supporting leg: FK from the root reproduces the feet exactly
    joints = cap.truth.joints
    np.testing.assert_allclose(joints[:, truth.skeleton.index("pelvis")], truth.root_positions)


def test_walk_covers_metres_with_a_realistic_gait(walk):
    truth = walk.truth.motion
    root = truth.root_positions
    path = np.linalg.norm(np.diff(root[:, [0, 2]], axis=0), axis=1).sum()
    assert path > 25.0  # 30 s at ≈ 1.2–1.4 m/s
    heading = np.arctan2(np.diff(root[:, 0]), np.diff(root[:, 2]))
    assert np.ptp(np.unwrap(heading[60:-60])) > 20 * DEG  # it turns
    sk = truth.skeleton
    local = truth.local()
    knee = np.rad2deg(segment_angles(local, sk, "right_lower_leg").flexion)
    hip = np.rad2deg(segment_angles(local, sk, "right_upper_leg").flexion)
    elbow = np.rad2deg(segment_angles(local, sk, "right_lower_arm").flexion)
    assert 50 < knee.max() < 75 and knee.min() < 8
    assert -25 < hip.min() < -10 and 20 < hip.max() < 38
    assert 8 < elbow.min() and elbow.max() < 42
    support = truth.channels["support"]
    assert abs((support == 0).mean() - 0.5) < 0.05  # alternating feet
    assert (truth.channels["contact"].all(axis=1)).mean() > 0.1  # double support exists
    # pelvis bob of a few centimetres
    assert 0.02 < np.ptp(root[120:-120, 1]) < 0.08


def test_mixed_has_a_flight_phase(mixed):
    support = mixed.truth.motion.channels["support"]
    assert 5 < (support == -1).sum() < 40  # a short jump, ≈ 0.3 s at 60 Hz


# ----------------------------------------------------------------------- determinism
def test_same_seed_same_arrays_other_seed_differs():
    a = synth.synthesize("mixed", 6.0, seed=3)
    b = synth.synthesize("mixed", 6.0, seed=3)
    c = synth.synthesize("mixed", 6.0, seed=4)
    for x, y in ((a.sensors.orientations, b.sensors.orientations),
                 (a.truth.motion.orientations, b.truth.motion.orientations),
                 (a.truth.motion.root_positions, b.truth.motion.root_positions),
                 (a.imu_acc, b.imu_acc)):
        np.testing.assert_array_equal(x, y)
    for k in a.calibration["ref"]:
        np.testing.assert_array_equal(a.calibration["ref"][k], b.calibration["ref"][k])
    assert not np.allclose(a.sensors.orientations, c.sensors.orientations)
    assert not np.allclose(a.truth.motion.orientations, c.truth.motion.orientations)


def test_shape_fps_and_bad_arguments():
    cap = synth.synthesize("rom", 2.0, fps=100.0, seed=1)
    assert cap.n_frames == 200 and cap.sensors.fps == 100.0
    assert cap.sensors.root_positions is None
    assert cap.imu_acc.shape == (200, 13, 3)
    assert set(cap.calibration) == {"ref", "bone"} and len(cap.calibration["bone"]) == 13
    for q in list(cap.calibration["ref"].values()) + list(cap.calibration["bone"].values()):
        assert abs(np.linalg.norm(q) - 1) < 1e-12 and qt.angle(q) > 5 * DEG
    with pytest.raises(ValueError):
        synth.synthesize("run")
    with pytest.raises(ValueError):
        synth.synthesize("walk", seconds=-1.0)


def test_accelerometer_sees_gravity(walk):
    # in the world frame (IMU frame → world by truth · bone calibration, up to the small
    # mounting errors) the specific force averages to +g: the body's own acceleration
    # averages out over 30 s because its velocity stays bounded
    pelvis = walk.truth.motion.skeleton.index("pelvis")
    bone = walk.calibration["bone"]["Pelvis"]
    frame = qt.multiply(walk.truth.motion.orientations[:, pelvis], bone)
    world = qt.rotate(frame, walk.imu_acc[:, pelvis])
    assert abs(world[:, 1].mean() - GRAVITY) < 0.2
    assert np.abs(world[:, [0, 2]].mean(axis=0)).max() < 0.6  # mounting tilt ≤ 3°
    # walking shakes the pelvis by a few m/s² vertically (most at heel strike, where the
    # near-straight landing leg stops the pelvis's descent)
    assert 1.0 < world[:, 1].std() < 6.0


# ------------------------------------------------------------------------ statistics
#: Real data: the ranges the walk must reproduce.  Elbows, knee twist and orientation
#: errors as measured on TotalCapture; the knee's lateral swing as on a real level walk
#: (Xsens against Vicon: p95 10–14°), whose median is the person's own straight-knee offset
#: from the hinge zero (about 4°, more under load) plus the sensors' errors.
RANGES = {
    ("lateral", "knee", "median"): (4.5, 8.0),
    ("lateral", "knee", "p95"): (10.0, 14.0),
    ("lateral", "elbow", "median"): (2.0, 4.0),  # "≈ 3°"
    ("lateral", "elbow", "p95"): (11.0, 13.0),
    ("twist", "knee", "p95"): (13.0, 21.0),
    ("twist", "elbow", "p95"): (44.0, 54.0),
}


def _check_ranges(stats, widen=0.0):
    bad = []
    for (kind, joint, stat), (lo, hi) in RANGES.items():
        value = stats[kind][joint][stat]
        if not (lo - widen <= value <= hi + widen):
            bad.append(f"{kind} {joint} {stat} = {value:.2f} not in [{lo}, {hi}]")
    errs = [v["median"] for v in stats["orientation"].values()]
    if not (2.0 - widen / 4 <= min(errs) and max(errs) <= 10.0 + widen):
        bad.append(f"orientation error medians {min(errs):.1f}–{max(errs):.1f}")
    return bad


def test_walk_statistics_match_real_data_default_seed(walk):
    stats = error_statistics(walk.sensors, walk.truth.motion, pooled=True)
    assert _check_ranges(stats) == []
    # each side on its own is close too
    for knee in KNEES:
        assert 4.0 < stats["lateral"][knee]["median"] < 8.5
        assert 9.5 < stats["lateral"][knee]["p95"] < 14.5
    # the truth's own knee: the person's straight-knee offset, its laxity under load, and
    # nothing else (a real walk's Vicon: lateral p95 about 7°)
    truth = error_statistics(walk.truth.motion, pooled=True)
    lo = walk.info["knee_zero_lateral_deg"]
    hi = lo + walk.info["knee_laxity_deg"]
    assert lo - 1e-6 < truth["lateral"]["knee"]["median"] < hi + 1e-6
    assert 5.5 < truth["lateral"]["knee"]["p95"] <= hi + 1e-6


@pytest.mark.parametrize("seed", [0, 3])
def test_walk_knee_flexion_looks_like_a_real_walk(seed):
    # sensor-derived knee flexion of a real level walk: about 40–45 % of frames below 10°,
    # 35 % in 10°–30°, 20–25 % above 30°; stance near extension, about 60° in swing
    cap = synth.synthesize("walk", 30.0, seed=seed)
    local, sk = cap.sensors.local(), cap.sensors.skeleton
    true_local = cap.truth.motion.local()
    for knee in KNEES:
        phi = np.rad2deg(segment_angles(local, sk, knee).flexion)
        assert 0.36 <= np.mean(phi < 10) <= 0.50
        assert 0.28 <= np.mean((phi >= 10) & (phi <= 30)) <= 0.43
        assert 0.17 <= np.mean(phi > 30) <= 0.27
        true_phi = np.rad2deg(segment_angles(true_local, sk, knee).flexion)
        assert 55 < true_phi.max() < 65
        contact = cap.truth.motion.channels["contact"].astype(bool)
        i = KNEES.index(knee)
        single = contact[:, i] & ~contact[:, 1 - i]  # the leg carries the body alone
        assert np.percentile(true_phi[single], 95) < 20
    # the sensor stream is 1–2 frames behind the truth
    assert 1.0 <= cap.info["sensor_lag_frames"] <= 2.0


@pytest.mark.parametrize("seed", [1, 2])
def test_walk_statistics_other_seeds(seed):
    cap = synth.synthesize("walk", 30.0, seed=seed)
    stats = error_statistics(cap.sensors, cap.truth.motion, pooled=True)
    # same ranges, with 0.6° of slack: a 30 s capture holds few independent samples of the
    # slow error terms (drift, misalignment), so its p95 varies by about that much
    assert _check_ranges(stats, widen=0.6) == []


# ------------------------------------------------------------------------ files / CLI
def test_written_capture_reads_back_with_the_same_statistics(tmp_path):
    cap = synth.synthesize("walk", 20.0, seed=0)
    paths = synth.write_capture(cap, tmp_path)
    names = {p.name for p in paths}
    assert names == {"s1_walk_Xsens.sensors", "s1_walk_calib_imu_ref.txt",
                     "s1_walk_calib_imu_bone.txt", "gt_skel_gbl_ori.txt", "gt_skel_gbl_pos.txt",
                     "truth.npz", "walk.npz"}
    motion = io.read(tmp_path / "s1_walk_Xsens.sensors")
    # the IMU file holds R_imu = R_ref⁻¹ R_bone R_bone_calib, not the bone orientations
    raw = (tmp_path / "s1_walk_Xsens.sensors").read_text().splitlines()
    assert raw[0].split() == ["13", str(cap.n_frames)]
    # Six decimals on disk, as TotalCapture's: within the documented 2e-6 rad round trip.
    assert qt.angle_between(motion.orientations, cap.sensors.orientations).max() < 2e-6
    np.testing.assert_allclose(motion.channels["acc"], cap.imu_acc, atol=5e-7 * (1 + 1e-9))
    truth = io.read_truth(tmp_path)
    # Truth files hold six significant digits: within 5e-6 of each coordinate, relative.
    np.testing.assert_allclose(truth.motion.root_positions, cap.truth.motion.root_positions,
                               rtol=5e-6, atol=1e-9)
    a = error_statistics(motion, truth.motion, pooled=True)
    b = error_statistics(cap.sensors, cap.truth.motion, pooled=True)
    for kind in ("lateral", "twist"):
        for joint in ("knee", "elbow"):
            # two rotations, each within 2e-6 rad of the written one: 2.3e-4 degrees
            assert a[kind][joint]["p95"] == pytest.approx(b[kind][joint]["p95"], abs=2.3e-4)
    assert 9.5 < a["lateral"]["knee"]["p95"] < 14.5
    native = io.read(tmp_path / "walk.npz")
    np.testing.assert_array_equal(native.orientations, cap.sensors.orientations)


def test_cli_writes_the_files(tmp_path, capsys):
    assert main(["synth", "-o", str(tmp_path / "out"), "--motion", "mixed", "--seconds", "4",
                 "--seed", "2", "--fps", "30"]) == 0
    lines = capsys.readouterr().out.splitlines()
    # 30 fps is not TotalCapture's 60: the rate sidecar is the eighth file.
    assert len(lines) == 8 and all((tmp_path / "out").joinpath(p.split("/")[-1]).is_file()
                                   for p in lines)
    assert any(p.endswith("s1_mixed_Xsens.sensors.fps") for p in lines)
    motion = io.read(tmp_path / "out" / "s1_mixed_Xsens.sensors")
    assert motion.n_frames == 120


def test_cli_bad_arguments_exit_2_with_one_line(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "motionsphere", "synth", "-o", str(tmp_path), "--seconds", "-2"],
        capture_output=True, text=True,
    )
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "seconds" in proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    assert not any(tmp_path.iterdir())


def test_without_sensor_errors_the_sensors_are_the_truth(tmp_path):
    cap = synth.synthesize("walk", seconds=3.0, seed=4, sensor_errors=False)
    assert np.max(qt.angle_between(cap.sensors.orientations, cap.truth.motion.orientations)) < 1e-12
    synth.write_capture(cap, tmp_path)
    back = io.read(next(tmp_path.glob("*.sensors")))  # through the calibration files
    assert np.max(qt.angle_between(back.orientations, cap.truth.motion.orientations)) < 1e-4
