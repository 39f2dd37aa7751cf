"""Properties of the kinematic edit (paper §IV; docs/mathematics.md), each a test."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from builders import random_local_motion
from motionsphere import Motion
from motionsphere import quaternion as qt
from motionsphere.edit import DEFAULT_CONDITIONING, edit_motion
from motionsphere.hinge_fit import estimate_hinges
from motionsphere.kinematics import forward_kinematics
from motionsphere.sphere import segment_angles

CHILDREN = ("right_lower_arm", "left_lower_arm", "right_lower_leg", "left_lower_leg")
KNEES = ("right_lower_leg", "left_lower_leg")
UNTOUCHED = ("pelvis", "chest", "head", "right_foot", "left_foot")


def test_shape_untouched_segments_and_channels_bit_identical(noisy_motion, skeleton):
    noisy_motion.channels["acc"] = np.random.default_rng(0).normal(size=(2000, 13, 3))
    edited = edit_motion(noisy_motion).motion
    assert edited.orientations.shape == noisy_motion.orientations.shape
    assert edited.segment_names == noisy_motion.segment_names
    for name in UNTOUCHED:
        i = skeleton.index(name)
        assert np.array_equal(edited.orientations[:, i], noisy_motion.orientations[:, i])
    assert edited.channels["acc"] is noisy_motion.channels["acc"]
    assert not np.array_equal(edited.orientations, noisy_motion.orientations)


def test_input_not_modified(noisy_motion):
    before = noisy_motion.orientations.copy()
    edit_motion(noisy_motion)
    assert np.array_equal(before, noisy_motion.orientations)


def test_lateral_swing_zero_and_knee_twist_zero(noisy_motion, skeleton):
    local = edit_motion(noisy_motion, laxity=0.0).motion.local()
    for child in CHILDREN:
        a = segment_angles(local, skeleton, child)
        assert np.max(np.abs(np.rad2deg(a.lateral))) <= 1e-6
        if child in KNEES:
            assert np.max(np.abs(np.rad2deg(a.twist))) <= 1e-6
        else:  # elbow twist within pronation/supination
            assert np.max(np.abs(np.rad2deg(a.twist))) <= 90.0 + 1e-9


def test_pose_preserving_alpha_one(noisy_motion, skeleton):
    edited = edit_motion(noisy_motion, alpha=1.0).motion
    _, ends_before = forward_kinematics(noisy_motion.orientations, skeleton)
    joints_after, ends_after = forward_kinematics(edited.orientations, skeleton)
    joints_before, _ = forward_kinematics(noisy_motion.orientations, skeleton)
    local = noisy_motion.local()
    checked = 0
    for child in CHILDREN:
        a = segment_angles(local, skeleton, child)
        lo, hi = skeleton[child].flexion_range
        theta = np.arccos(np.clip(a.direction @ skeleton.rest_direction(child), -1, 1))
        well = (a.flexion > DEFAULT_CONDITIONING[1]) & (theta < hi)
        i = skeleton.index(child)
        dist = np.linalg.norm(ends_after[:, i] - ends_before[:, i], axis=-1)
        assert np.max(dist[well]) < 1e-9
        checked += well.sum()
    assert checked > 500
    # hips, shoulders, knees and elbows never move: parents only twist about their own axis
    limbs = [skeleton.index(n) for pair in skeleton.limb_pairs for n in pair]
    np.testing.assert_allclose(joints_after[:, limbs], joints_before[:, limbs], atol=1e-9)


def test_alpha_zero_leaves_parent_and_negates_child(noisy_motion, skeleton):
    edited = edit_motion(noisy_motion, alpha=0.0, laxity=0.0).motion
    for parent, child in skeleton.limb_pairs:
        i = skeleton.index(parent)
        assert np.array_equal(edited.orientations[:, i], noisy_motion.orientations[:, i])
        a = segment_angles(edited.local(), skeleton, child)
        assert np.max(np.abs(a.lateral)) < 1e-9


@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.0])
def test_idempotent(noisy_motion, alpha):
    once = edit_motion(noisy_motion, alpha=alpha).motion
    twice = edit_motion(once, alpha=alpha).motion
    assert np.max(qt.angle_between(once.orientations, twice.orientations)) < 1e-9


def test_nan_frames_stay_nan_and_are_reported(noisy_motion, skeleton):
    i = skeleton.index("right_lower_leg")
    noisy_motion.orientations[10:15, i] = np.nan
    noisy_motion.orientations[20, skeleton.index("left_upper_arm")] = 0.0  # all-zero = missing
    result = edit_motion(noisy_motion)
    out = result.motion.orientations
    assert np.all(np.isnan(out[10:15, i]))
    assert np.array_equal(
        out[10:15, skeleton.index("right_upper_leg")],
        noisy_motion.orientations[10:15, skeleton.index("right_upper_leg")],
    )
    assert np.all(out[20, skeleton.index("left_upper_arm")] == 0.0)
    assert result.report.pairs["right_lower_leg"].summary()["missing_frames"] == 5
    assert np.all(np.isfinite(out[16:19]))


def _knee_sweep(skeleton, flexion_deg, lateral_deg):
    """Right knee following a flexion curve with a lateral swing (sensor-like error)."""
    n = len(flexion_deg)
    rest = Motion(np.broadcast_to(skeleton.rest, (1, 13, 4)).copy(), skeleton=skeleton).local()
    local = np.repeat(rest, n, axis=0)
    i = skeleton.index("right_lower_leg")
    d0, h, nn = skeleton.hinge_frame("right_lower_leg")
    flex = qt.from_axis_angle(h, np.deg2rad(flexion_deg))
    side = qt.from_axis_angle(nn, -np.deg2rad(lateral_deg))  # swing towards ±ĥ
    local[:, i] = qt.multiply(side, qt.multiply(flex, local[:, i]))
    return Motion.from_local(local, skeleton)


def test_continuous_through_full_extension(skeleton):
    """Passing through φ = 0 with lateral noise must not flip the thigh twist between frames."""
    t = np.linspace(0.0, 4.0, 960)
    flexion = 40.0 * np.abs(np.sin(np.pi * t / 2.0)) - 3.0  # dips slightly into hyperextension
    lateral = 4.0 * np.sin(7.0 * t) + 2.0
    motion = _knee_sweep(skeleton, flexion, lateral)
    result = edit_motion(motion)
    i = skeleton.index("right_upper_leg")
    jump = np.rad2deg(qt.angle_between(result.motion.orientations[1:, i],
                                       result.motion.orientations[:-1, i]))
    twist = np.rad2deg(result.report.pairs["right_lower_leg"].parent_twist)
    assert np.max(jump) < 3.0  # per frame at 240 Hz, no flips
    assert np.max(np.abs(np.diff(twist))) < 3.0
    assert np.max(np.abs(twist)) < 45.0
    child = skeleton.index("right_lower_leg")
    jump_c = np.rad2deg(qt.angle_between(result.motion.orientations[1:, child],
                                         result.motion.orientations[:-1, child]))
    assert np.max(jump_c) < 3.0
    assert result.report.pairs["right_lower_leg"].hyperextended.any()


def test_hyperextension_never_twists_by_180(skeleton):
    motion = _knee_sweep(skeleton, np.full(50, -20.0), np.linspace(-10, 10, 50))
    # every frame flexes the wrong way, which the fit check refuses: opt out to test the edit
    result = edit_motion(motion, check_fit=False)
    twist = np.rad2deg(result.report.pairs["right_lower_leg"].parent_twist)
    assert np.max(np.abs(twist)) < 1e-9
    a = segment_angles(result.motion.local(), skeleton, "right_lower_leg")
    np.testing.assert_allclose(a.flexion, 0.0, atol=1e-9)  # clamped at 0
    assert result.report.pairs["right_lower_leg"].hyperextended.all()


def test_straight_limb_and_range_limit(skeleton):
    motion = _knee_sweep(skeleton, np.array([0.0, 150.0, 170.0]), np.zeros(3))
    result = edit_motion(motion)
    a = segment_angles(result.motion.local(), skeleton, "right_lower_leg")
    np.testing.assert_allclose(np.rad2deg(a.flexion), [0.0, 150.0, 150.0], atol=1e-9)
    assert result.report.pairs["right_lower_leg"].flexion_clamped.tolist() == [False, False, True]
    assert np.all(np.isfinite(result.motion.orientations))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.0, 1.0))
def test_unit_finite_and_sign_mixing_irrelevant(seed, alpha):
    motion = random_local_motion(64, seed=seed, scale=1.2)
    signs = np.random.default_rng(seed).choice([-1.0, 1.0], size=(64, 13, 1))
    flipped = Motion(motion.orientations * signs, skeleton=motion.skeleton)
    a = edit_motion(motion, alpha=alpha).motion.orientations
    b = edit_motion(flipped, alpha=alpha).motion.orientations
    assert np.all(np.isfinite(a))
    np.testing.assert_allclose(qt.norm(a), 1.0, atol=1e-12)
    assert np.max(qt.angle_between(a, b)) < 1e-7


def test_exact_180_degree_rotations(skeleton):
    motion = random_local_motion(4, seed=2)
    i = skeleton.index("right_lower_arm")
    motion.orientations[:, i] = qt.from_axis_angle(np.array([0.0, 0.0, 1.0]), np.pi)
    motion.orientations[1, i] = qt.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.pi)
    out = edit_motion(motion).motion.orientations
    assert np.all(np.isfinite(out))
    np.testing.assert_allclose(qt.norm(out), 1.0, atol=1e-12)


def test_elbow_forearm_world_orientation_kept_with_alpha_one(skeleton):
    """Elbow: α = 1 moves only the upper arm's twist while τ is within range."""
    motion = random_local_motion(500, seed=11, scale=0.3)
    local = motion.local()
    i = skeleton.index("right_lower_arm")
    d0, h, _ = skeleton.hinge_frame("right_lower_arm")
    local[:, i] = qt.multiply(qt.from_axis_angle(h, np.deg2rad(70.0)), local[:, i])
    motion = Motion.from_local(local, skeleton)
    result = edit_motion(motion)
    pair = result.report.pairs["right_lower_arm"]
    keep = (pair.weight == 1.0) & ~pair.twist_limited & ~pair.flexion_clamped
    assert keep.sum() > 400
    diff = qt.angle_between(result.motion.orientations[keep, i], motion.orientations[keep, i])
    assert np.max(diff) < 1e-9


def test_estimate_hinges_recovers_a_tilted_axis_of_an_exact_hinge(skeleton):
    """An exact hinge (no lateral residual) keeps the data's own axis, 8° off any frame axis."""
    tilt = np.deg2rad(8.0)
    d0, h, n = skeleton.hinge_frame("right_lower_leg")
    true_axis = np.cos(tilt) * h + np.sin(tilt) * n
    flexion = np.deg2rad(60.0 + 50.0 * np.sin(np.linspace(0, 12, 600)))
    rest = Motion(np.broadcast_to(skeleton.rest, (1, 13, 4)).copy(), skeleton=skeleton).local()
    local = np.repeat(rest, 600, axis=0)
    i = skeleton.index("right_lower_leg")
    local[:, i] = qt.multiply(qt.from_axis_angle(true_axis, flexion), local[:, i])
    est = estimate_hinges(Motion.from_local(local, skeleton))["right_lower_leg"]
    assert not est.frame_axis and not est.flipped
    assert np.degrees(np.arccos(np.clip(est.axis @ true_axis, -1, 1))) < 0.5
    assert abs(est.angle_to_skeleton_deg - 8.0) < 0.5


def test_laxity_near_extension_is_kept_and_nothing_beyond(noisy_motion, skeleton):
    """Default laxity κ₀ = 7°: near full extension a lateral swing up to κ(θ) stays (the limb is
    not moved for it), none stays beyond the conditioning band, and the knee has no twist."""
    from motionsphere.edit import DEFAULT_LAXITY, laxity_at

    result = edit_motion(noisy_motion)
    before, after = noisy_motion.local(), result.motion.local()
    _, ends_before = forward_kinematics(noisy_motion.orientations, skeleton)
    _, ends_after = forward_kinematics(result.motion.orientations, skeleton)
    kept_somewhere = 0
    for child in CHILDREN:
        a0 = segment_angles(before, skeleton, child)
        a1 = segment_angles(after, skeleton, child)
        d0 = skeleton.rest_direction(child)
        theta0 = np.arccos(np.clip(a0.direction @ d0, -1, 1))
        theta1 = np.arccos(np.clip(a1.direction @ d0, -1, 1))
        kappa = laxity_at(theta1, DEFAULT_LAXITY, DEFAULT_CONDITIONING)
        assert np.all(np.abs(a1.lateral) <= kappa + 1e-9)
        far = theta1 >= DEFAULT_CONDITIONING[1]
        assert np.max(np.abs(a1.lateral[far])) < 1e-9
        np.testing.assert_allclose(result.report.pairs[child].lateral_kept, a1.lateral,
                                   atol=1e-9)
        # within the laxity (and the flexion range) nothing moves: not the distal joint
        lo, hi = skeleton[child].flexion_range
        inside = (np.abs(a0.lateral) <= laxity_at(theta0, DEFAULT_LAXITY, DEFAULT_CONDITIONING)
                  - 1e-6) & (a0.flexion > lo) & (theta0 < hi)
        i = skeleton.index(child)
        moved = np.linalg.norm(ends_after[:, i] - ends_before[:, i], axis=-1)
        assert np.max(moved[inside]) < 1e-9
        kept_somewhere += int(np.sum(np.abs(a1.lateral) > np.deg2rad(1.0)))
        if child in KNEES:
            assert np.max(np.abs(a1.twist)) < 1e-9
    assert kept_somewhere > 50  # the noisy capture does reach the near-extension band


def test_laxity_equals_the_kca_band_half_width():
    """The edit keeps near extension what the KCA's hinge band allows: one number."""
    from motionsphere.constraints import DEFAULT_LATERAL_TOLERANCE_DEG
    from motionsphere.edit import DEFAULT_LAXITY

    assert DEFAULT_LAXITY == pytest.approx(np.deg2rad(DEFAULT_LATERAL_TOLERANCE_DEG))


@pytest.mark.parametrize("seed", [0, 3, 4])
def test_near_extension_bound_on_the_realistic_walk(seed):
    """α = 1 on the synthetic walk (stance knee near extension, sensor lag, the person's own
    straight knee off the hinge zero): the ankles move relative to the hips by ≤ 2 cm at p95,
    not at all wherever the knee flexes φ₀ = 10° or more (≤ 0.1 cm asked where it flexes 30°),
    and the knee keeps ≤ 1° of lateral swing beyond 30°.  The parent twist stays bounded
    (|γ| < 45°) and changes by at most 8× the knee's own motion between frames (the
    least-squares share's max w/k ≈ 7.5).  Seeds 3 and 4 are the walks whose right knees the
    smoothstep fade moved by 3.0 and 2.2 cm (p95)."""
    from motionsphere.metrics import distal_displacement
    from motionsphere.synth import synthesize

    sensors = synthesize("walk", seconds=30.0, seed=seed).sensors
    result = edit_motion(sensors)
    edited = result.motion
    moved = {c: 100.0 * d for c, d in distal_displacement(sensors, edited).items()}  # cm
    sk = sensors.skeleton
    for child in KNEES:
        a = segment_angles(sensors.local(), sk, child)
        flexion = np.rad2deg(a.flexion)
        flexed = flexion >= 30.0
        assert flexed.sum() > 300
        assert np.percentile(moved[child], 95) <= 2.0, child
        assert np.max(moved[child][flexion >= np.rad2deg(DEFAULT_CONDITIONING[0])]) < 1e-6
        assert np.max(moved[child][flexed]) <= 0.1, child
        lateral = np.rad2deg(np.abs(segment_angles(edited.local(), sk, child).lateral))
        assert np.max(lateral[flexed]) <= 1.0, child
        gamma = np.rad2deg(result.report.pairs[child].parent_twist)
        assert np.max(np.abs(gamma)) < 45.0, child
        step = np.rad2deg(np.arccos(np.clip(np.sum(a.direction[1:] * a.direction[:-1], axis=1),
                                            -1.0, 1.0)))
        assert np.all(np.abs(np.diff(gamma)) <= 8.0 * step + 1e-9), child


def test_laxity_about_the_knee_own_lateral_zero_keeps_the_walk_pelvis_estimate():
    """The synthetic walk of seed 1, where the α = 1 edit about the hinge plane raises the
    pelvis drift (+0.2 cm): the loaded straight knee's own valgus (the person's knee zero is not
    the skeleton's) lies beyond κ₀ and is partly projected away, moving the landing ankle.
    With the laxity kept about the knee's own lateral zero (estimated from the data) the ankles
    stay where the sensors put them and the drift is SHMD's; beyond 30° of flexion the knee
    still ends in the hinge plane."""
    from motionsphere import kinematics as k
    from motionsphere.hinge_fit import fit_hinges
    from motionsphere.metrics import distal_displacement
    from motionsphere.synth import synthesize

    cap = synthesize("walk", seconds=30.0, seed=1)
    sensors, truth = cap.sensors, cap.truth
    own, _c, hinges = fit_hinges(sensors, axes=False)  # what every command does first
    zero = {c: np.deg2rad(e.lateral_zero_deg) for c, e in hinges.items()}
    for child in KNEES:  # the person's valgus, outwards: right −, left + (3–7.5° in truth)
        assert 3.0 < abs(np.rad2deg(zero[child])) <= 7.0
    assert zero["right_lower_leg"] < 0.0 < zero["left_lower_leg"]
    edited = edit_motion(own).motion  # about the skeleton's fitted δ
    assert np.array_equal(edited.orientations,
                          edit_motion(sensors, lateral_zero=zero).motion.orientations)
    moved = distal_displacement(sensors, edited)
    sk = sensors.skeleton
    for child in KNEES:
        assert np.percentile(moved[child], 99) < 1e-4  # metres
        flexed = segment_angles(sensors.local(), sk, child).flexion >= np.deg2rad(30.0)
        lateral = segment_angles(edited.local(), sk, child).lateral
        assert np.max(np.abs(lateral[flexed])) < 1e-9
    fitted = k.skeleton_from_truth(truth, sk)
    root = truth.motion.root_positions

    def drift(motion):
        est = k.estimate_positions(motion.orientations, fitted, motion.fps, initial_root=root[0])
        return k.pelvis_drift(est.root, root, motion.fps)["horizontal"]["mean"]

    plain = drift(edit_motion(sensors).motion)
    shmd, ehmd = drift(sensors), drift(edited)
    assert plain > shmd + 0.1  # the edit about the hinge plane does worsen it here
    assert abs(ehmd - shmd) < 1e-3


def test_default_eval_keeps_the_walk_pelvis_drift(tmp_path, capsys):
    """The command line on the walk of seed 1: ``eval`` fits each knee's lateral zero (reported)
    and its EHMD at α = 1 drifts no more than SHMD (within 0.001 cm), the edited knees lie in
    the KCA centred on that zero, and the α sweep is made with the same δ (its α = 1 is the
    EHMD figure)."""
    import json

    from motionsphere.cli import main

    assert main(["synth", "-o", str(tmp_path), "--seed", "1", "--seconds", "30"]) == 0
    capsys.readouterr()
    assert main(["eval", str(tmp_path / "s1_walk_Xsens.sensors"), "--truth", str(tmp_path),
                 "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    drift = report["pelvis_drift_cm"]
    assert drift["ehmd"]["mean"] <= drift["shmd"]["mean"] + 1e-3
    assert report["alpha_sweep"]["pelvis_drift_cm"]["1"]["mean"] == pytest.approx(
        drift["ehmd"]["mean"], abs=1e-9)
    for child in KNEES:
        fit = report["hinge_fit"][child]
        assert fit["lateral_zero_source"] == "data" and 3.0 < abs(fit["lateral_zero_deg"]) <= 7
        assert report["segments"][child]["kua_fraction"]["ehmd"] == 0.0
        # about the plane the person's own straight knee would count as outside half the time
        assert report["segments"][child]["kua_fraction"]["shmd"] < 0.1
