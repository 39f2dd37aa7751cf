"""Skeleton conventions, Motion local/global round trips, forward kinematics, sphere angles."""

from __future__ import annotations

import numpy as np
import pytest

from builders import random_local_motion
from motionsphere import Motion
from motionsphere import quaternion as qt
from motionsphere.kinematics import forward_kinematics
from motionsphere.sphere import segment_angles


def test_paper_aliases_and_order(skeleton):
    assert skeleton.index("b7") == 7 and skeleton.resolve("b7") == "right_lower_leg"
    assert skeleton.resolve("Left-Lower-Arm") == "left_lower_arm"
    assert skeleton.names[:10] == tuple(skeleton.resolve(f"b{i}") for i in range(10))
    with pytest.raises(KeyError):
        skeleton.index("tail")


def test_local_global_round_trip():
    motion = random_local_motion(500, seed=3)
    back = Motion.from_local(motion.local(), motion.skeleton)
    np.testing.assert_allclose(back.orientations, motion.orientations, atol=1e-12)


def test_hinge_frames_orthonormal_and_flex_the_right_way(skeleton):
    rest = np.broadcast_to(skeleton.rest, (1, len(skeleton), 4)).copy()
    local = Motion(rest, skeleton=skeleton).local()
    for child, side in (("right_lower_leg", -1), ("left_lower_leg", -1),
                        ("right_lower_arm", 1), ("left_lower_arm", 1)):
        d0, h, n = skeleton.hinge_frame(child)
        np.testing.assert_allclose(np.stack([d0, h, n]) @ np.stack([d0, h, n]).T, np.eye(3),
                                   atol=1e-12)
        i = skeleton.index(child)
        bent = local.copy()
        bent[0, i] = qt.multiply(qt.from_axis_angle(h, np.deg2rad(90)), bent[0, i])
        _, ends = forward_kinematics(Motion.from_local(bent, skeleton).orientations, skeleton)
        # knees flex backwards (−z), elbows forwards (+z): the subject faces +z
        assert np.sign(ends[0, i, 2]) == side
        angles = segment_angles(bent, skeleton, child)
        assert np.isclose(np.rad2deg(angles.flexion[0]), 90.0)
        assert abs(angles.lateral[0]) < 1e-12 and abs(angles.twist[0]) < 1e-12


def test_rest_pose_geometry(skeleton):
    rest = np.broadcast_to(skeleton.rest, (1, len(skeleton), 4))
    joints, ends = forward_kinematics(rest, skeleton)
    i_rf, i_lf = skeleton.index("right_foot"), skeleton.index("left_foot")
    assert joints[0, i_rf, 0] < 0 < joints[0, i_lf, 0]  # right is −x
    assert ends[0, skeleton.index("head"), 1] > 0.5 > joints[0, i_rf, 1]
    for name in ("right_lower_leg", "left_lower_arm", "right_upper_leg"):
        a = segment_angles(Motion(rest.copy(), skeleton=skeleton).local(), skeleton, name)
        assert np.isclose(np.rad2deg(a.latitude[0]), -90.0)  # limbs at the south pole
    a = segment_angles(Motion(rest.copy(), skeleton=skeleton).local(), skeleton, "chest")
    assert np.isclose(np.rad2deg(a.latitude[0]), 90.0)


def test_forward_kinematics_nan_propagates_only_downstream(skeleton):
    motion = random_local_motion(10, seed=1)
    motion.orientations[4, skeleton.index("right_upper_leg")] = np.nan
    joints, ends = forward_kinematics(motion.orientations, skeleton)
    assert np.all(np.isnan(joints[4, skeleton.index("right_lower_leg")]))
    assert np.all(np.isfinite(joints[4, skeleton.index("left_lower_leg")]))
    assert np.all(np.isfinite(joints[3]))


def test_scaled_skeleton(skeleton):
    from motionsphere import totalcapture_skeleton

    tall = totalcapture_skeleton(height=2.0)
    np.testing.assert_allclose(tall.lengths, skeleton.lengths * 2.0 / 1.75)
    np.testing.assert_allclose(tall.offsets(), skeleton.offsets() * 2.0 / 1.75)
