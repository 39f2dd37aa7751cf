"""The position estimator on turning and stepping: the synthetic ``acting`` take.

With the truth's own orientations the vector method must come within 1.5× (+ 2 cm) of the
simplest anchor there is, the lower of the two *true* ankles held fixed (its error is the
slip of the supporting ankle over the take), and a foot that pivots on its toe or heel must
not make the anchor slide.
"""

from __future__ import annotations

import numpy as np
import pytest

from motionsphere import kinematics as k
from motionsphere import synth


def _estimate(seed: int):
    cap = synth.synthesize("acting", 45.0, seed=seed)
    truth = cap.truth
    sk = cap.sensors.skeleton
    fitted = k.skeleton_from_truth(truth, sk)
    root = truth.motion.root_positions
    est = k.estimate_positions(truth.motion.orientations, fitted, truth.motion.fps,
                               initial_root=root[0])
    return cap, est


def test_ideal_anchor_helper_is_exact_without_slip():
    # a pelvis carried over fixed ankles: no slip, the ideal anchor reproduces it exactly
    t = np.linspace(0, 1, 50)
    root = np.stack([t, 0.9 + 0.01 * np.sin(6 * t), 0 * t], axis=1)
    ankles = np.broadcast_to(np.array([[0.1, 0.08, 0.0], [-0.1, 0.1, 0.0]]), (50, 2, 3))
    np.testing.assert_allclose(k.ideal_anchor_root(root, ankles), root)
    # the right ankle (lower) slides by 5 cm: the ideal anchor's error is that slip
    slid = ankles.copy()
    slid[:, 0, 0] += 0.05 * t
    err = k.ideal_anchor_root(root, slid) - root
    np.testing.assert_allclose(err[-1], [-0.05, 0, 0], atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_acting_drift_with_true_orientations_near_the_ideal_anchor(seed):
    cap, est = _estimate(seed)
    truth = cap.truth
    sk = truth.motion.skeleton
    root = truth.motion.root_positions
    fps = truth.motion.fps
    ankles = np.stack([truth.joints[:, sk.index(f"{s}_foot")] for s in ("right", "left")], 1)
    ideal = k.pelvis_drift(k.ideal_anchor_root(root, ankles), root, fps)["horizontal"]
    drift = k.pelvis_drift(est.root, root, fps)["horizontal"]
    assert ideal["mean"] > 2.0  # the take really slips (heel and toe rolls, pivots, steps)
    assert drift["mean"] <= 1.5 * ideal["mean"] + 2.0, (drift, ideal)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pivots_do_not_make_the_anchor_slide(seed):
    cap, est = _estimate(seed)
    pivots = cap.info["pivots"]
    assert {(side, point) for _a, _b, side, point in pivots} == {("right", "toe"),
                                                                 ("left", "heel")}
    for first, last, side, point in pivots:
        # the pivot really turns the foot (the truth's heel or toe stays, the foot yaws)
        truth_point = cap.truth.extra_joints[f"{side}_{point}"][first:last + 1]
        assert np.abs(truth_point[:, 1]).max() < 1e-6
        assert np.linalg.norm(truth_point - truth_point[0], axis=1).max() < 1e-6
        other = "heel" if point == "toe" else "toe"
        swept = cap.truth.extra_joints[f"{side}_{other}"][first:last + 1]
        assert np.linalg.norm(swept - swept[0], axis=1).max() > 0.1
        # the estimated contact point of the pivoting foot stays put
        p = est.feet[f"{side}_{point}"][first:last + 1]
        assert np.linalg.norm(p - p[0], axis=1).max() <= 0.02


def test_live_estimator_holds_the_pivots_and_the_drift_bound_too():
    """The causal estimator shares the support rules (the shuffle rule included)."""
    from motionsphere.stream import LivePositionEstimator

    cap = synth.synthesize("acting", 45.0, seed=1)
    truth = cap.truth
    sk = truth.motion.skeleton
    fitted = k.skeleton_from_truth(truth, sk)
    root = truth.motion.root_positions
    fps = truth.motion.fps
    live = LivePositionEstimator(fitted, fps)
    q = truth.motion.orientations
    res = [live.step([tuple(r) for r in q[i].tolist()], i) for i in range(len(q))]
    est_root = np.array([r[0] for r in res])
    ankles = np.stack([truth.joints[:, sk.index(f"{s}_foot")] for s in ("right", "left")], 1)
    ideal = k.pelvis_drift(k.ideal_anchor_root(root, ankles), root, fps)["horizontal"]
    drift = k.pelvis_drift(est_root, root, fps)["horizontal"]
    assert drift["mean"] <= 1.5 * ideal["mean"] + 2.0, (drift, ideal)
    for first, last, side, point in cap.info["pivots"]:
        p = np.array([res[i][1][side][point] for i in range(first, last + 1)])
        assert np.linalg.norm(p - p[0], axis=1).max() <= 0.02


@pytest.mark.parametrize("seed", [0, 1])
def test_the_anchor_is_a_planted_point_throughout_the_take(seed):
    """Turns on the spot, shuffles, side and backward steps: wherever the estimator holds a
    contact point fixed, the truth's own point hardly moves (what moves it is the foot
    lifting off in the last frames before the other one takes over)."""
    cap, est = _estimate(seed)
    truth = cap.truth
    sk = truth.motion.skeleton

    def true_point(name):
        if name.endswith("_ankle"):
            return truth.joints[:, sk.index(name.replace("_ankle", "_foot"))]
        return truth.extra_joints[name]

    a = est.anchor
    change = np.flatnonzero(np.diff(a) != 0) + 1
    runs = zip(np.concatenate([[0], change]), np.concatenate([change, [len(a)]]), strict=True)
    worst = 0.0
    for first, stop in runs:
        if a[first] < 0:
            continue
        p = true_point(est.anchor_names[a[first]])[first:stop]
        worst = max(worst, float(np.linalg.norm(p - p[0], axis=1).max()))
    assert worst <= 0.03
