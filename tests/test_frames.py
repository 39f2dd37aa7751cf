"""Segment frames: results do not depend on them, and synthetic captures are written in the
real TotalCapture (Vicon) frames.

* Frame independence: a capture, its truth and its skeleton re-expressed in random constant
  per-segment frames (``motionsphere.frames``) give the same ``inspect`` and ``eval`` figures
  (1e-9; counts exactly), and the edit of the re-expressed capture, mapped back, is the edit of
  the original — in memory and through ``.npz`` (the format that carries its skeleton).
* The literal facts of TotalCapture's Vicon frames, read from the **files** a synthetic capture
  writes (``gt_skel_gbl_*.txt`` parsed here with scipy, independently of the package's reader),
  not from the package's constants.
* Forward kinematics with the truth's own orientations and the fitted skeleton reproduces every
  segment end the truth holds, pelvis and chest included.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motionsphere import io
from motionsphere import quaternion as qt
from motionsphere.constraints import default_constraints
from motionsphere.edit import edit_motion
from motionsphere.frames import reexpress_motion, reexpress_skeleton, reexpress_truth
from motionsphere.kinematics import forward_kinematics, skeleton_from_truth
from motionsphere.metrics import compare_report, inspect_report, position_report
from motionsphere.synth import synthesize, write_capture


@pytest.fixture(scope="module")
def walk():
    return synthesize("walk", seconds=12.0, seed=2)


def random_frames(n_segments: int, seed: int) -> np.ndarray:
    return qt.normalize(np.random.default_rng(seed).normal(size=(n_segments, 4)))


def assert_same_report(a, b, path: str = "") -> None:
    """Equal structure; numbers equal to 1e-9, integers and strings exactly."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), path
        for k in a:
            assert_same_report(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same_report(x, y, f"{path}[{i}]")
    elif isinstance(a, bool) or a is None or isinstance(a, str):
        assert a == b, path
    elif isinstance(a, int | np.integer):
        assert int(a) == int(b), path
    elif isinstance(a, float | np.floating):
        if math.isnan(a):
            assert math.isnan(b), path
        else:
            assert b == pytest.approx(a, rel=1e-9, abs=1e-9), path


def eval_report(sensors, truth):
    constraints = default_constraints(sensors.skeleton)
    result = edit_motion(sensors)
    positions = position_report(sensors, result.motion, truth)
    report = compare_report(sensors, result.motion, truth, constraints, positions=positions)
    report["edit"] = result.report.summary()
    return report, result.motion


def test_reexpressed_skeleton_keeps_geometry(walk):
    sk = walk.sensors.skeleton
    c = random_frames(len(sk), 1)
    other = reexpress_skeleton(sk, c)
    for name in sk.names:  # rest bone directions in the world, hinge axes in the world
        i = sk.index(name)
        np.testing.assert_allclose(qt.rotate(other.rest[i], other.bone_axes[i]),
                                   qt.rotate(sk.rest[i], sk.bone_axes[i]), atol=1e-12)
        # the sphere lives in the parent frame: its basis takes C_p⁻¹ (the root's is the world)
        p = sk.parents[i]
        expected = (sk.sphere_basis(name) if p < 0
                    else qt.rotate(qt.conjugate(c[p]), sk.sphere_basis(name)))
        np.testing.assert_allclose(other.sphere_basis(name), expected, atol=1e-12)
    np.testing.assert_allclose(forward_kinematics(other.rest[None], other)[0],
                               forward_kinematics(sk.rest[None], sk)[0], atol=1e-12)


def test_inspect_and_eval_do_not_depend_on_segment_frames(walk):
    sensors, truth = walk.sensors, walk.truth
    c = random_frames(len(sensors.skeleton), 7)
    skel = reexpress_skeleton(sensors.skeleton, c)
    sensors_c = reexpress_motion(sensors, c, skel)
    truth_c = reexpress_truth(truth, c, skel)
    assert not np.allclose(sensors_c.orientations, sensors.orientations)
    assert_same_report(inspect_report(sensors, default_constraints(sensors.skeleton)),
                       inspect_report(sensors_c, default_constraints(skel)))
    report, edited = eval_report(sensors, truth)
    report_c, edited_c = eval_report(sensors_c, truth_c)
    assert_same_report(report, report_c)
    # the edit of the re-expressed capture, mapped back, is the edit of the original
    back = reexpress_motion(edited_c, qt.conjugate(c), sensors.skeleton)
    np.testing.assert_allclose(qt.angle_between(back.orientations, edited.orientations), 0.0,
                               atol=1e-9)


def test_frame_independence_through_npz(walk, tmp_path):
    from motionsphere.cli import main

    sensors, truth = walk.sensors, walk.truth
    c = random_frames(len(sensors.skeleton), 11)
    skel = reexpress_skeleton(sensors.skeleton, c)
    for name, (m, t) in {"a": (sensors, truth),
                         "b": (reexpress_motion(sensors, c, skel),
                               reexpress_truth(truth, c, skel))}.items():
        (tmp_path / name).mkdir()
        io.write(m, tmp_path / name / "cap.npz")
        io.write_truth(t, tmp_path / name / "truth.npz")
    reports = {}
    for cmd in ("inspect", "eval"):
        for name in ("a", "b"):
            out = tmp_path / f"{cmd}-{name}.json"
            args = [cmd, str(tmp_path / name / "cap.npz"), "--json"]
            if cmd == "eval":
                args += ["--truth", str(tmp_path / name / "truth.npz")]
            import contextlib
            import io as pyio

            buf = pyio.StringIO()
            with contextlib.redirect_stdout(buf):
                assert main(args) == 0
            out.write_text(buf.getvalue())
            reports[cmd, name] = json.loads(buf.getvalue())
        assert_same_report(reports[cmd, "a"], reports[cmd, "b"])
    # edit through npz: the re-expressed capture's edit mapped back equals the original's
    for name in ("a", "b"):
        assert main(["edit", str(tmp_path / name / "cap.npz"), "-o",
                     str(tmp_path / name / "edited.npz")]) == 0
    a = io.read(tmp_path / "a" / "edited.npz")
    b = io.read(tmp_path / "b" / "edited.npz")
    back = reexpress_motion(b, qt.conjugate(c), a.skeleton)
    np.testing.assert_allclose(qt.angle_between(back.orientations, a.orientations), 0.0,
                               atol=1e-9)


# ------------------------------------------------------------------ the Vicon frames, from files
def _read_gt(path: Path) -> tuple[list[str], np.ndarray]:
    """A TotalCapture ground-truth file parsed here: joint names, (T, J, 3 or 4) values."""
    lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
    names = lines[0].split()
    rows = [[float(v) for v in ln.split()] for ln in lines[1:]]
    values = np.array(rows)
    return names, values.reshape(len(rows), len(names), -1)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """The files of a synthetic ROM capture (arms raised to a T, knees and elbows bent)."""
    d = tmp_path_factory.mktemp("rom")
    write_capture(synthesize("rom", seconds=40.0, seed=1), d)
    names, ori = _read_gt(d / "gt_skel_gbl_ori.txt")
    _names, pos = _read_gt(d / "gt_skel_gbl_pos.txt")
    rot = {n: Rotation.from_quat(ori[:, j]) for j, n in enumerate(names)}  # x y z w
    return d, rot, {n: pos[:, j] * 0.0254 for j, n in enumerate(names)}  # inches → m


def _in_frame(rot: Rotation, vec: np.ndarray) -> np.ndarray:
    return rot.inv().apply(vec)


def test_joint_offsets_are_the_vicon_skeletons(written):
    _d, rot, pos = written
    hip_r = np.median(_in_frame(rot["Hips"], pos["RightUpLeg"] - pos["Hips"]), axis=0)
    hip_l = np.median(_in_frame(rot["Hips"], pos["LeftUpLeg"] - pos["Hips"]), axis=0)
    np.testing.assert_allclose(hip_r, [0.09, 0.0, 0.03], atol=0.02)
    np.testing.assert_allclose(hip_l, [-0.09, 0.0, 0.03], atol=0.02)
    chest = np.median(_in_frame(rot["Hips"], pos["Spine3"] - pos["Hips"]), axis=0)
    assert chest[2] < -0.25 and abs(chest[0]) < 0.02  # pelvis → chest along −z
    shoulder = np.median(_in_frame(rot["Spine3"], pos["RightArm"] - pos["Spine3"]), axis=0)
    assert shoulder[0] > 0.1 and shoulder[2] < -0.1  # right, above the chest joint
    for bone, joint, child in (("+z", "RightUpLeg", "RightLeg"), ("+z", "LeftLeg", "LeftFoot"),
                               ("+x", "RightArm", "RightForeArm"),
                               ("-x", "LeftArm", "LeftForeArm")):
        d = _in_frame(rot[joint], pos[child] - pos[joint])
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        axis = {"+z": [0, 0, 1], "+x": [1, 0, 0], "-x": [-1, 0, 0]}[bone]
        assert np.all(d @ axis > np.cos(np.deg2rad(1.0))), (joint, bone)
    # standing upright the pelvis frame is R_x(+90°) times a heading: local z points down
    down = rot["Hips"].apply([0.0, 0.0, 1.0])
    assert np.median(down[:, 1]) < -0.95


def test_t_pose_is_the_identity(written):
    """Where the ROM raises the arms sideways with straight elbows (the T of the elbow piece),
    the upper arm relative to the chest is within a few degrees of the identity, and then the
    arm points sideways (+x = right) and horizontally in the world."""
    _d, rot, pos = written
    for arm, fore, side in (("RightArm", "RightForeArm", 1.0), ("LeftArm", "LeftForeArm", -1.0)):
        rel = (rot["Spine3"].inv() * rot[arm]).magnitude()
        t = int(np.argmin(rel))
        assert np.rad2deg(rel[t]) < 8.0
        bone = pos[fore][t] - pos[arm][t]
        bone /= np.linalg.norm(bone)
        assert abs(bone[1]) < 0.15  # horizontal
        lateral = rot["Hips"][t].apply([side, 0.0, 0.0])  # the pelvis's own ±x at that frame
        assert bone @ lateral > 0.9
        knee = (rot["RightUpLeg"].inv() * rot["RightLeg"]).magnitude()
        assert np.rad2deg(knee.min()) < 8.0  # straight knees are near the identity too


def test_hinges_flex_about_the_vicon_axes(written):
    _d, rot, pos = written
    for thigh, shank, foot in (("RightUpLeg", "RightLeg", "RightFoot"),
                               ("LeftUpLeg", "LeftLeg", "LeftFoot")):
        k = (rot[thigh].inv() * rot[shank]).as_rotvec()
        bent = np.linalg.norm(k, axis=-1) > np.deg2rad(30.0)
        assert bent.sum() > 100
        axis = k[bent] / np.linalg.norm(k[bent], axis=-1, keepdims=True)
        assert np.all(axis @ [-1.0, 0.0, 0.0] > np.cos(np.deg2rad(2.0)))  # about −x
        shin = _in_frame(rot[thigh], pos[foot] - pos[shank])[bent]
        assert np.all(shin[:, 1] > 0)  # the shank moves toward +y (backward)
    for upper, fore, hand_axis, hinge in (("RightArm", "RightForeArm", [1.0, 0, 0], [0, 0, -1.0]),
                                          ("LeftArm", "LeftForeArm", [-1.0, 0, 0], [0, 0, 1.0])):
        rel = rot[upper].inv() * rot[fore]
        bone_dir = rel.apply(hand_axis)  # the forearm's bone in the upper arm's frame
        bent = np.arccos(np.clip(bone_dir @ hand_axis, -1, 1)) > np.deg2rad(30.0)
        assert bent.sum() > 100
        swing_axis = np.cross(hand_axis, bone_dir[bent])
        swing_axis /= np.linalg.norm(swing_axis, axis=-1, keepdims=True)
        assert np.all(swing_axis @ hinge > np.cos(np.deg2rad(2.0)))
        assert np.all(bone_dir[bent, 1] < 0)  # the forearm moves toward −y (forward)


def test_sensors_are_in_the_same_frames_as_the_truth(written):
    """R_bone = R_ref · R_imu · R_bone_calib⁻¹ from the .sensors and calibration files lands
    within the sensor error of the truth's orientation (same segment frames)."""
    d, rot, _pos = written
    motion = io.read(next(d.glob("*_Xsens.sensors")))
    q = motion.orientations[:, motion.skeleton.index("right_lower_leg")]
    truth = rot["RightLeg"].as_quat()  # x y z w
    truth_wxyz = np.concatenate([truth[:, 3:], truth[:, :3]], axis=-1)
    err = np.rad2deg(qt.angle_between(q, truth_wxyz))
    assert np.median(err) < 10.0


def test_forward_kinematics_on_the_truths_own_orientations(written):
    d, _rot, _pos = written
    truth = io.read_truth(d)
    fitted = skeleton_from_truth(truth)
    joints, ends = forward_kinematics(truth.motion.orientations, fitted,
                                      truth.motion.root_positions)
    sk = truth.motion.skeleton
    for i, name in enumerate(sk.names):
        if np.all(np.isfinite(truth.ends[:, i])):
            err = np.linalg.norm(ends[:, i] - truth.ends[:, i], axis=-1)
            assert np.median(err) < 0.005, name  # pelvis and chest included
        if np.all(np.isfinite(truth.joints[:, i])):
            err = np.linalg.norm(joints[:, i] - truth.joints[:, i], axis=-1)
            assert np.median(err) < 0.005, name
