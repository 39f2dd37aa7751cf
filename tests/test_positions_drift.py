"""Whether an edit can lower the pelvis drift depends on where the lateral swing comes from.

On the synthetic walk with ``error_source="shank"`` the knee's lateral swing in the sensor
data is an error of the shank's direction (the same sense on both legs, so it accumulates
in the vector estimate): negating it moves the ankles back onto the truth, and some α < 1
gives less drift than the sensor data.
"""

from __future__ import annotations

import numpy as np
import pytest

from motionsphere import kinematics as k
from motionsphere import synth
from motionsphere.edit import edit_motion
from motionsphere.sphere import segment_angles

KNEES = ("right_lower_leg", "left_lower_leg")


def _drift(cap, orientations):
    truth = cap.truth
    fitted = k.skeleton_from_truth(truth, cap.sensors.skeleton)
    root = truth.motion.root_positions
    est = k.estimate_positions(orientations, fitted, truth.motion.fps, initial_root=root[0])
    return k.pelvis_drift(est.root, root, truth.motion.fps)["horizontal"]["mean"]


def test_shank_source_errors_are_in_the_shank_not_the_thigh():
    cap = synth.synthesize("walk", 10.0, seed=0, error_source="shank")
    sk = cap.sensors.skeleton
    truth = cap.truth.motion
    local = truth.local()
    for knee in KNEES:  # the person's knee is the skeleton's strict hinge here
        assert np.abs(segment_angles(local, sk, knee).lateral).max() < 1e-9
    # the sensors' knee swings sideways with flexion, the same sense on both legs
    sensed = cap.sensors.local()
    beta = {knee: segment_angles(sensed, sk, knee).lateral for knee in KNEES}
    phi = segment_angles(local, sk, "right_lower_leg").flexion
    bent = phi > 40 * np.pi / 180
    assert np.median(np.rad2deg(beta["right_lower_leg"][bent])) > 5.0
    phi_l = segment_angles(local, sk, "left_lower_leg").flexion
    assert np.median(np.rad2deg(beta["left_lower_leg"][phi_l > 40 * np.pi / 180])) > 5.0
    with pytest.raises(ValueError):
        synth.synthesize("walk", 1.0, error_source="knee")


@pytest.mark.parametrize("seed", [0, 2])
def test_some_alpha_below_one_lowers_the_drift_when_the_shank_is_wrong(seed):
    cap = synth.synthesize("walk", 30.0, seed=seed, error_source="shank")
    shmd = _drift(cap, cap.sensors.orientations)
    edited = {a: _drift(cap, edit_motion(cap.sensors, alpha=a).motion.orientations)
              for a in (0.0, 0.25, 0.5, 0.75)}
    assert min(edited.values()) < 0.85 * shmd, (shmd, edited)
