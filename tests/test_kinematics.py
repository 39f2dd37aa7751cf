"""Forward kinematics, avatar, vector-based position estimation and the Fig. 9 plot.

Ground truths are built here from admissible local orientations and forward kinematics (a
random pose sequence; a constructed walk with heel–flat–toe roll and planted feet; a
counter-movement jump with a ballistic flight), so every expected value is known exactly.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from motionsphere import kinematics as k
from motionsphere import quaternion as qt
from motionsphere.motion import GroundTruth, Motion
from motionsphere.skeleton import totalcapture_skeleton

FPS = 60.0
X = np.array([1.0, 0.0, 0.0])
Y = np.array([0.0, 1.0, 0.0])


# ----------------------------------------------------------------------------- builders
def _rx(a):
    return qt.from_axis_angle(X, np.asarray(a, dtype=np.float64))


def _smooth(s):
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def _leg_ik(hip, ankle, l1, l2):
    """Sagittal two-bone IK: pitch angles (about +x) of thigh and shank, knee forward."""
    d = ankle - hip
    dist = np.minimum(np.linalg.norm(d, axis=-1), l1 + l2)
    th = np.arctan2(-d[..., 2], -d[..., 1])
    g = np.arccos(np.clip((l1**2 + dist**2 - l2**2) / (2 * l1 * dist), -1, 1))
    b = np.arccos(np.clip((l2**2 + dist**2 - l1**2) / (2 * l2 * dist), -1, 1))
    return th - g, th + b


def _world_offsets(skel):
    """Joint offsets as world vectors of the attention pose (the skeleton's frames are its own)."""
    offs = skel.offsets()
    parents = np.maximum(skel.parents, 0)
    return qt.rotate(skel.rest[parents], offs)


def _rest_contact(skel, name):
    """A right-foot contact point relative to the ankle, world vector of the attention pose."""
    i = skel.index("right_foot")
    return qt.rotate(skel.rest[i], np.array(skel["right_foot"].contacts[name]))


def _hip_drop(skel):
    """How far the hip joints sit below the pelvis joint in the attention pose."""
    return -float(_world_offsets(skel)[skel.index("right_upper_leg"), 1])


def _assemble(pelvis, ankles, foot_pitch, skel):
    """Truth from pelvis positions (T,3), ankle targets (T,2,3), foot pitch (T,2)."""
    n = pelvis.shape[0]
    ori = np.tile(skel.rest, (n, 1, 1))
    offs = _world_offsets(skel)
    l1, l2 = skel["right_upper_leg"].length, skel["right_lower_leg"].length
    for f, side in enumerate(("right", "left")):
        up, lo, ft = (skel.index(f"{side}_{s}") for s in ("upper_leg", "lower_leg", "foot"))
        t1, t2 = _leg_ik(pelvis + offs[up], ankles[:, f], l1, l2)
        ori[:, up] = qt.multiply(_rx(t1), skel.rest[up])
        ori[:, lo] = qt.multiply(_rx(t2), skel.rest[lo])
        ori[:, ft] = qt.multiply(_rx(foot_pitch[:, f]), skel.rest[ft])
    joints, ends = k.forward_kinematics(ori, skel, pelvis)
    return GroundTruth(Motion(ori, fps=FPS, skeleton=skel, root_positions=pelvis), joints, ends)


def constructed_walk(seconds=20.0, step_len=0.65, step_time=0.55, stance_frac=0.6):
    """Straight walk along +z; each stance rolls heel → flat → toe about a planted point.

    Returns the truth, the expected support (the foot that touched down most recently and
    is still on the floor: 0 right, 1 left) and the frames of every touch-down.
    """
    skel = totalcapture_skeleton()
    n = int(round(seconds * FPS))
    t = np.arange(n) / FPS
    cycle = 2 * step_time
    ts, tw = stance_frac * cycle, (1 - stance_frac) * cycle
    v = step_len / step_time
    heel, toe = _rest_contact(skel, "heel"), _rest_contact(skel, "toe")
    pelvis = np.stack([np.zeros(n), np.full(n, -heel[1] + 0.70 + _hip_drop(skel)), v * t], -1)
    ankles = np.zeros((n, 2, 3))
    pitch = np.zeros((n, 2))
    last_strike = np.full((n, 2), -np.inf)
    hs, to = np.deg2rad(-15.0), np.deg2rad(30.0)
    strikes = []
    for f, x in enumerate((-0.09, 0.09)):
        t0 = f * step_time - cycle
        while t0 < seconds + cycle:
            strikes.append(t0)
            heel_at = np.array([x, 0.0, v * (t0 + ts / 2) + heel[2]])
            toe_at = heel_at + (toe - heel)
            u = (t - t0) / ts
            st = (u >= 0) & (u < 1)
            last_strike[st, f] = t0
            b = np.zeros(n)
            early, late = st & (u < 0.15), st & (u >= 0.6)
            b[early] = hs * (1 - _smooth(u[early] / 0.15))
            b[late] = to * _smooth((u[late] - 0.6) / 0.4)
            q = _rx(b)
            ank = np.where(late[:, None], toe_at - qt.rotate(q, toe), heel_at - qt.rotate(q, heel))
            ankles[st, f], pitch[st, f] = ank[st], b[st]
            s = (t - t0 - ts) / tw
            sw = (s >= 0) & (s < 1)
            heel_next = np.array([x, 0.0, v * (t0 + cycle + ts / 2) + heel[2]])
            a_start = toe_at - qt.rotate(_rx(to), toe)
            a_end = heel_next - qt.rotate(_rx(hs), heel)
            w = _smooth(s[sw])[:, None]
            lift = 0.08 * np.sin(np.pi * s[sw]) ** 2
            ankles[sw, f] = a_start + w * (a_end - a_start) + lift[:, None] * Y
            pitch[sw, f] = to + _smooth(s[sw]) * (hs - to)
            t0 += cycle
    truth = _assemble(pelvis, ankles, pitch, skel)
    strike_frames = sorted({int(np.ceil(s * FPS - 1e-9)) for s in strikes if 0 < s < seconds})
    return truth, np.argmax(last_strike, axis=1), strike_frames


def constructed_jump(a_push=15.0, a_land=20.0):
    """Stand, dip, push off with constant acceleration, fly ballistically, land, stand."""
    skel = totalcapture_skeleton()
    heel = _rest_contact(skel, "heel")
    reach = skel["right_upper_leg"].length + skel["right_lower_leg"].length - 1e-4
    stand, low = 0.78, 0.55
    dt = 1.0 / FPS
    m = np.arange(24) / 24
    dip = stand + (low - stand) * 0.5 * (1 - np.cos(np.pi * m))
    pre = np.concatenate([np.full(30, stand), dip])
    tp = np.sqrt(2 * (reach - low) / a_push)
    tt = np.arange(0.0, tp, dt)
    pre = np.concatenate([pre, low + 0.5 * a_push * tt**2])
    v0, g = a_push * tp, k.GRAVITY
    hip0 = -heel[1] + _hip_drop(skel)
    tau = np.arange(dt - (tp - tt[-1]), 2 * v0 / g, dt)
    fly = hip0 + reach + v0 * tau - 0.5 * g * tau**2
    ta = np.arange(tau[-1] + dt - 2 * v0 / g, v0 / a_land, dt)
    absorb = reach - v0 * ta + 0.5 * a_land * ta**2
    rec = absorb[-1] + (stand - absorb[-1]) * 0.5 * (1 - np.cos(np.pi * np.arange(30) / 30))
    post = np.concatenate([absorb, rec, np.full(30, stand)])
    legs = np.concatenate([pre, np.full(tau.size, reach), post])
    pel_y = np.concatenate([hip0 + pre, fly, hip0 + post])
    n = pel_y.size
    pelvis = np.stack([np.zeros(n), pel_y, np.zeros(n)], -1)
    ankles = np.stack([np.stack([np.full(n, x), pel_y - _hip_drop(skel) - legs, np.zeros(n)], -1)
                       for x in (-0.09, 0.09)], axis=1)
    truth = _assemble(pelvis, ankles, np.zeros((n, 2)), skel)
    flight = np.zeros(n, dtype=bool)
    flight[pre.size:pre.size + tau.size] = True
    return truth, flight


def random_rigid_truth(seed=0, n=200):
    """Random admissible local orientations (hinge knees/elbows) on a scaled, modified skeleton."""
    rng = np.random.default_rng(seed)
    skel = totalcapture_skeleton(1.62)
    skel = skel.with_segments([
        replace(skel["right_upper_arm"], offset=(-0.16, 0.19, 0.02)),
        replace(skel["left_upper_leg"], offset=(0.085, -0.06, 0.01)),
    ])
    local = np.zeros((n, len(skel), 4))
    for i, seg in enumerate(skel.segments):
        if seg.is_hinge:
            phi = rng.uniform(0.0, np.deg2rad(140.0), n)
            q = qt.multiply(qt.from_axis_angle(np.asarray(seg.hinge_axis, float), phi),
                            skel.rest_relative(seg.name))
            if seg.kind == "hinge_twist":
                q = qt.multiply(q, qt.from_axis_angle(skel.bone_axes[i], rng.uniform(-1, 1, n)))
        else:
            q = qt.multiply(qt.exp(rng.normal(scale=0.4, size=(n, 3))),
                            skel.rest_relative(seg.name))
        local[:, i] = q
    root = np.cumsum(rng.normal(scale=0.02, size=(n, 3)), axis=0) + [0.0, 0.95, 0.0]
    motion = Motion.from_local(local, skel, fps=FPS, root_positions=root)
    joints, ends = k.forward_kinematics(motion.orientations, skel, root)
    return GroundTruth(motion, joints, ends)


def _synth():
    synth = pytest.importorskip("motionsphere.synth")
    return synth


# ----------------------------------------------------------------------------- FK / skeleton
def test_fk_reproduces_constructed_truth_with_fitted_skeleton():
    truth = random_rigid_truth()
    template = totalcapture_skeleton()  # default height: lengths and offsets are refitted
    fitted = k.skeleton_from_truth(truth, template)
    joints, ends = k.forward_kinematics(truth.motion.orientations, fitted,
                                        truth.motion.root_positions)
    np.testing.assert_allclose(joints, truth.joints, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ends, truth.ends, rtol=0, atol=1e-9)
    # attached-at-end children stay attached, explicit offsets are refitted
    assert fitted["right_lower_leg"].offset is None
    np.testing.assert_allclose(fitted["left_upper_leg"].offset, (0.085, -0.06, 0.01), atol=1e-12)
    # foot contacts follow the fitted foot length
    np.testing.assert_allclose(fitted["left_foot"].contacts["toe"],
                               totalcapture_skeleton(1.62)["left_foot"].contacts["toe"])
    # the template is unusable if FK is done with it unfitted
    j0, _ = k.forward_kinematics(truth.motion.orientations, template, truth.motion.root_positions)
    assert np.abs(j0 - truth.joints).max() > 0.01


def test_fitting_ignores_missing_frames_and_nan_propagates():
    truth = random_rigid_truth(seed=3)
    truth.joints[5:9] = np.nan
    truth.ends[5:9] = np.nan
    fitted = k.skeleton_from_truth(truth)
    ori = truth.motion.orientations.copy()
    ori[20, truth.motion.skeleton.index("right_upper_leg")] = np.nan
    joints, ends = k.forward_kinematics(ori, fitted, truth.motion.root_positions)
    ok = np.isfinite(truth.joints)
    np.testing.assert_allclose(joints[:20][ok[:20]], truth.joints[:20][ok[:20]], atol=1e-9)
    sk = truth.motion.skeleton
    assert np.isnan(joints[20, sk.index("right_lower_leg")]).all()
    assert np.isfinite(joints[20, sk.index("left_lower_leg")]).all()


def test_skeleton_for_height():
    a, b = k.skeleton_for_height(1.75), k.skeleton_for_height(1.40)
    np.testing.assert_allclose(b.lengths, a.lengths * 1.40 / 1.75)
    with pytest.raises(ValueError):
        k.skeleton_for_height(-1.0)


def test_fk_exact_on_synth_truth():
    synth = _synth()
    cap = synth.synthesize("walk", seconds=5, seed=2)
    fitted = k.skeleton_from_truth(cap.truth, totalcapture_skeleton())
    joints, ends = k.forward_kinematics(cap.truth.motion.orientations, fitted,
                                        cap.truth.motion.root_positions)
    np.testing.assert_allclose(joints, cap.truth.joints, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ends, cap.truth.ends, rtol=0, atol=1e-9)


def test_joint_position_errors_zero_for_truth_and_positive_for_noise():
    truth = random_rigid_truth(seed=1)
    sk = truth.motion.skeleton
    err = k.joint_position_errors(truth.motion.orientations, totalcapture_skeleton(), truth)
    assert err.shape == (truth.n_frames, len(sk))
    assert np.nanmax(err) < 1e-9
    rng = np.random.default_rng(0)
    noisy = qt.multiply(truth.motion.orientations,
                        qt.exp(rng.normal(scale=np.deg2rad(5), size=err.shape + (3,))))
    err2 = k.joint_position_errors(noisy, totalcapture_skeleton(), truth)
    assert 0.005 < np.nanmedian(err2[:, sk.index("right_lower_arm")]) < 0.1


# ----------------------------------------------------------------------------- avatar
def test_avatar_ellipsoids_follow_bones_and_feet_are_flat():
    truth, _, _ = constructed_walk(seconds=2)
    sk = truth.motion.skeleton
    ell = k.avatar_ellipsoids(truth.motion.orientations, sk, truth.motion.root_positions)
    n, s = truth.n_frames, len(sk)
    assert ell.centers.shape == (n, s, 3) and ell.rotations.shape == (n, s, 4)
    assert ell.radii.shape == (s, 3) and np.all(ell.radii > 0)
    i = sk.index("right_lower_leg")
    np.testing.assert_allclose(ell.centers[:, i], 0.5 * (truth.joints[:, i] + truth.ends[:, i]),
                               atol=1e-12)
    assert ell.radii[i, 2] == pytest.approx(0.5 * sk.lengths[i])
    head = ell.radii[sk.index("head")]
    assert head.max() / head.min() < 1.35  # nearly a sphere
    def local_axis(seg, world):  # which segment-frame axis lies along a world direction at rest
        return int(np.argmax(np.abs(qt.rotate(qt.conjugate(sk.rest[sk.index(seg)]), world))))

    pelvis = ell.radii[sk.index("pelvis")]
    assert pelvis[local_axis("pelvis", X)] > pelvis[local_axis("pelvis", [0, 0, 1])]  # wide
    # rest pose: the foot ellipsoid's sole touches the heel/toe plane; flat (thin vertically)
    rest = np.tile(sk.rest, (1, 1, 1))
    e0 = k.avatar_ellipsoids(rest, sk)
    f = sk.index("left_foot")
    joints, _ = k.forward_kinematics(rest, sk)
    heel = joints[0, f] + qt.rotate(sk.rest[f], np.asarray(sk["left_foot"].contacts["heel"]))
    up, across, along = (local_axis("left_foot", d) for d in (Y, X, [0, 0, 1]))
    assert e0.centers[0, f, 1] - e0.radii[f, up] == pytest.approx(heel[1], abs=1e-12)
    assert e0.radii[f, up] < e0.radii[f, across] < e0.radii[f, along]
    verts, faces = e0.surface(0)
    assert verts.shape[0] == s and faces.max() < verts.shape[1]
    assert verts[f, :, 1].min() == pytest.approx(heel[1], abs=1e-3)


# ----------------------------------------------------------------------------- support
def test_support_detection_on_constructed_gait():
    truth, expected, strikes = constructed_walk(seconds=20)
    sk = truth.motion.skeleton
    got = k.detect_support(truth.motion.orientations, sk, FPS)
    assert got.shape == expected.shape and np.all(got >= 0)
    near = np.zeros(got.size, dtype=bool)
    for s in strikes:
        near[max(s - 3, 0):s + 4] = True
    assert np.array_equal(got[~near], expected[~near])
    # one hand-over per touch-down: no chatter
    assert np.count_nonzero(np.diff(got)) == len([s for s in strikes if s > 3])


def test_support_detection_does_not_chatter_with_noise():
    truth, expected, strikes = constructed_walk(seconds=20)
    rng = np.random.default_rng(4)
    noisy = qt.multiply(truth.motion.orientations,
                        qt.exp(rng.normal(scale=np.deg2rad(0.5),
                                          size=truth.motion.orientations.shape[:2] + (3,))))
    got = k.detect_support(noisy, truth.motion.skeleton, FPS)
    assert abs(np.count_nonzero(np.diff(got)) - len(strikes)) <= 3
    assert np.mean(got == expected) > 0.95


def test_hysteretic_argmin_switches_only_past_margin():
    v = np.array([[0.0, 0.005], [0.004, 0.0], [0.02, 0.0], [0.0, 0.0], [np.nan, 0.0],
                  [0.0, 0.1]])
    assert k.support._hysteretic_argmin(v, 0.01).tolist() == [0, 0, 1, 1, -1, 0]


# ----------------------------------------------------------------------------- estimation
def test_estimator_on_constructed_walk_is_nearly_exact():
    truth, _, _ = constructed_walk(seconds=20)
    est = k.estimate_positions(truth.motion.orientations, truth.motion.skeleton, FPS)
    assert est.notes == []
    assert est.root.shape == (truth.n_frames, 3) and np.isfinite(est.root).all()
    drift = k.pelvis_drift(est.root, truth.motion.root_positions, FPS)
    assert drift["horizontal"]["max"] < 1.0  # cm over 20 s, ~36 steps
    assert drift["3d"]["max"] < 2.0
    # floor at y = 0 by default: the planted contact points are on it
    feet_low = np.minimum(est.feet["right_heel"][:, 1], est.feet["left_toe"][:, 1])
    assert np.nanmin(feet_low) > -0.02
    for name in ("right_heel", "right_toe", "right_ankle", "left_heel", "left_toe",
                 "left_ankle"):
        assert est.feet[name].shape == (truth.n_frames, 3)
    # the pivot rolls: both heel and toe anchor some frames of each foot
    used = {est.anchor_names[a] for a in np.unique(est.anchor[est.anchor >= 0])}
    assert {"right_heel", "right_toe", "left_heel", "left_toe"} <= used
    # continuity of the root (walking speed 1.18 m/s → 2 cm per frame)
    assert np.abs(np.diff(est.root, axis=0)).max() < 0.03


def test_estimator_initial_root_is_respected():
    truth, _, _ = constructed_walk(seconds=3)
    start = truth.motion.root_positions[0]
    est = k.estimate_positions(truth.motion.orientations, truth.motion.skeleton, FPS,
                               initial_root=start)
    np.testing.assert_allclose(est.root[0], start, atol=1e-12)
    np.testing.assert_allclose(est.root, truth.motion.root_positions, atol=0.01)


def test_estimator_on_synth_walk_truth_orientations_within_bound():
    """The estimator's floor: TRUE orientations of a synthetic walk.

    Bound: mean horizontal drift < 5 cm and max < 15 cm over 30 s (measured 1.8 / 6.6 cm for
    seed 0, 1.9 / 5.3 cm for seed 1).
    """
    synth = _synth()
    cap = synth.synthesize("walk", seconds=30, seed=0)
    truth = cap.truth
    fitted = k.skeleton_from_truth(truth, cap.sensors.skeleton)
    est = k.estimate_positions(truth.motion.orientations, fitted, truth.motion.fps)
    d = k.pelvis_drift(est.root, truth.motion.root_positions, truth.motion.fps)
    assert d["horizontal"]["mean"] < 5.0
    assert d["horizontal"]["max"] < 15.0
    assert np.isfinite(est.root).all()


def test_jump_is_reported_and_root_stays_continuous():
    truth, flight = constructed_jump()
    est = k.estimate_positions(truth.motion.orientations, truth.motion.skeleton, FPS)
    assert any("no support" in n and "flight" in n for n in est.notes)
    assert np.isfinite(est.root).all()
    # flagged flight covers the true flight but for a couple of frames at its ends
    overlap = np.count_nonzero(est.flight & flight) / np.count_nonzero(flight)
    assert overlap > 0.9
    assert not np.any(est.flight & ~np.convolve(flight, np.ones(5), "same").astype(bool))
    assert np.all(est.support[est.flight] == -1)
    assert np.all(est.support[~est.flight] >= 0)
    # continuous (take-off at ~3 m/s: 5 cm per frame) and ballistic to within a few cm
    assert np.abs(np.diff(est.root, axis=0)).max() < 0.06
    tr = truth.motion.root_positions
    assert abs(est.root[:, 1].max() - tr[:, 1].max()) < 0.08
    assert np.abs(est.root[-1] - tr[-1]).max() < 0.02  # re-levelled after landing


def test_jump_without_flight_detection_still_runs():
    truth, _ = constructed_jump()
    est = k.estimate_positions(truth.motion.orientations, truth.motion.skeleton, FPS,
                               detect_flight=False)
    assert not est.flight.any() and np.isfinite(est.root).all()


def test_missing_orientations_are_reported_not_invented():
    truth, _, _ = constructed_walk(seconds=6)
    sk = truth.motion.skeleton
    ori = truth.motion.orientations.copy()
    ori[100:130, sk.index("left_lower_leg")] = np.nan
    ori[200, sk.index("pelvis")] = np.nan
    est = k.estimate_positions(ori, sk, FPS)
    assert np.isnan(est.root[100:130]).all() and np.isnan(est.root[200]).all()
    assert np.isfinite(est.root[:100]).all() and np.isfinite(est.root[131:200]).all()
    assert np.all(est.support[100:130] == -1) and est.missing[100:130].all()
    assert any("missing in frames 100–129" in n for n in est.notes)
    assert any("missing in frames 200–200" in n for n in est.notes)
    # the estimate resumes sensibly after the gap (the stance foot assumed planted)
    d = k.pelvis_drift(est.root, truth.motion.root_positions, FPS)
    assert d["horizontal"]["max"] < 40.0
    # all missing: no crash, all NaN, a note
    allnan = np.full_like(ori, np.nan)
    est2 = k.estimate_positions(allnan, sk, FPS)
    assert np.isnan(est2.root).all() and est2.notes


def test_estimator_rejects_bad_shapes():
    sk = totalcapture_skeleton()
    with pytest.raises(ValueError):
        k.estimate_positions(np.zeros((10, 3, 4)), sk, FPS)
    with pytest.raises(ValueError):
        k.estimate_positions(np.tile(sk.rest, (10, 1, 1)), sk, 0.0)


# ----------------------------------------------------------------------------- error measures
def test_align_start_removes_only_start_position_and_heading():
    truth, _, _ = constructed_walk(seconds=10)
    tr = truth.motion.root_positions
    q = qt.from_axis_angle(Y, 0.7)
    moved = qt.rotate(q, tr) + [3.0, 0.2, -1.0]
    aligned = k.align_start(moved, tr, FPS)
    np.testing.assert_allclose(aligned, tr, atol=1e-9)
    d = k.pelvis_drift(moved, tr, FPS)
    assert d["horizontal"]["max"] < 1e-6 and d["3d"]["rmse"] < 1e-6
    # a drift that builds up after the first second is kept
    drifted = tr.copy()
    drifted[:, 0] += np.clip(np.arange(tr.shape[0]) / FPS - 1.0, 0, None) * 0.01
    d = k.pelvis_drift(drifted, tr, FPS)
    assert d["horizontal"]["max"] == pytest.approx(0.01 * (tr.shape[0] - 1) / FPS * 100 - 1.0,
                                                   rel=0.05)
    # standing still: headings given explicitly are used
    still = np.zeros((120, 3))
    est = still + [1.0, 0.0, 0.0]
    out = k.align_start(est, still, FPS, estimate_heading=0.3, truth_heading=0.3)
    np.testing.assert_allclose(out, still)


def test_position_rmse_and_heading():
    a = np.zeros((4, 3))
    b = np.array([[0.0, 0.0, 0.03]] * 4)
    assert k.position_rmse_cm(a, b) == pytest.approx(3.0)
    b[1] = np.nan
    assert k.position_rmse_cm(a, b) == pytest.approx(3.0)
    q = qt.from_axis_angle(Y, np.array([0.0, np.pi / 2]))
    np.testing.assert_allclose(k.heading_angle(q, (0.0, 0.0, 1.0)), [0.0, np.pi / 2], atol=1e-12)
    # the built-in pelvis faces local −y: its rest pose has heading 0
    skel = totalcapture_skeleton()
    rest = skel.rest[skel.index("pelvis")]
    assert k.heading_angle(rest, (0.0, -1.0, 0.0)) == pytest.approx(0.0, abs=1e-12)


# ----------------------------------------------------------------------------- plot
def test_fig9_plot_writes_png_of_expected_size_and_svg(tmp_path):
    from matplotlib.image import imread

    from motionsphere.viz.trajectory import plot_pelvis_trajectories

    truth, _, _ = constructed_walk(seconds=8)
    tr = truth.motion.root_positions
    rng = np.random.default_rng(0)
    shmd = tr + np.cumsum(rng.normal(scale=0.002, size=tr.shape), axis=0)
    ehmd = tr + np.cumsum(rng.normal(scale=0.0005, size=tr.shape), axis=0)
    png = plot_pelvis_trajectories(tr, {"SHMD": shmd, "EHMD": ehmd}, tmp_path / "fig9.png",
                                   fps=FPS, size=(10.0, 4.0), dpi=100)
    img = imread(png)
    assert img.shape[:2] == (400, 1000)
    rgb = img[..., :3]
    assert rgb.std() > 0.05  # not blank
    assert (np.abs(rgb - rgb[0, 0]).sum(axis=-1) > 0.3).mean() > 0.01  # real ink drawn
    svg = plot_pelvis_trajectories(tr, {"SHMD": shmd}, tmp_path / "fig9.svg", fps=FPS)
    text = svg.read_text()
    assert text.lstrip().startswith("<?xml") and "SHMD" in text
    assert not list(tmp_path.glob(".*.tmp"))  # atomic write left no temporary file
    with pytest.raises(ValueError):
        plot_pelvis_trajectories(tr, {"bad": shmd[:10]}, tmp_path / "x.png")


@pytest.mark.parametrize("settle_frames", [9.0, 2.5, 0.0, -1.0, None])
def test_stance_fast_paths_equal_the_anchor_array_semantics(settle_frames):
    # the batch's _Stance computes one frame on floats and ranges in place (speed); its
    # values must be exactly those of _Anchor.height/implied_root on frame arrays
    rng = np.random.default_rng(7)
    pts = rng.normal(size=(60, 4, 3))
    s = k.estimate._Stance(pts, 0.0, settle_frames)
    ref = k.estimate._Anchor(0.0, settle_frames)
    for t0, pivot, anchor in ((3, 1, (0.2, 0.05, -0.3)), (20, 2, (1.0, -0.02, 0.4)),
                              (41, 0, (0.5, 0.0, 0.1))):
        s.place(t0, pivot, anchor)
        ref.place(t0, pivot, anchor)
        for start, stop in ((t0, t0 + 1), (t0, t0 + 5), (t0 + 1, t0 + 2), (t0 + 2, t0 + 15),
                            (t0 + 12, t0 + 13), (t0, t0)):
            frames = np.arange(start, stop)
            want = np.stack(ref.implied_root(frames, pts[start:stop, pivot].T), axis=-1)
            got = s.own(start, stop)
            assert got.shape == want.shape and got.tobytes() == want.tobytes()
            if stop > start:
                assert np.array(s.own_at(start)).tobytes() == want[0].tobytes()
                assert s.root(start, stop).tobytes() == want.tobytes()  # no blend yet
    # a step: the new anchor is the mean of r_old(τ) + c_b(τ) over the double-support
    # frames, as numpy's reduce over the rows gives it (summed on floats by step_over)
    old = [s.root_at_tuple(t) for t in range(45, 49)]
    want = np.add.reduce(np.array(old) + pts[45:49, 3], axis=0) / 4
    s.step_over(45, 3, 4)
    assert np.array(s.A).tobytes() == want.tobytes()
    # cross-fade over those 4 frames; one frame at a time equals the range
    whole = s.root(44, 52)
    assert np.array([s.root_at(t) for t in range(44, 52)]).tobytes() == whole.tobytes()
    assert np.array(s.roots_at(44, 52)).tobytes() == whole.tobytes()
    # a step inside the last one's cross-fade blends three stances
    s.step_over(47, 0, 3)
    assert np.array(s.roots_at(46, 53)).tobytes() == s.root(46, 53).tobytes()
    if settle_frames is not None:
        assert s.height(np.array([44]))[0] == s._height_at(44)


@pytest.mark.parametrize("motion_kind", ["walk", "mixed"])
def test_bulk_stance_fill_equals_per_run_roots(motion_kind, monkeypatch):
    # The estimator fills the stance runs' roots in one vectorized pass; filling each run
    # with _Stance.root as it is found must give the same trajectory to the last bit,
    # through steps, pivots, flights and gaps.
    from motionsphere import kinematics as kin
    from motionsphere import synth

    cap = synth.synthesize(motion_kind, 20.0, seed=2)
    ori = cap.sensors.orientations.copy()
    ori[300:320, cap.sensors.skeleton.index("left_lower_leg")] = np.nan
    ori[700:702] = np.nan
    fitted = kin.skeleton_from_truth(cap.truth, cap.sensors.skeleton)
    start = cap.truth.motion.root_positions[0]
    bulk = kin.estimate_positions(ori, fitted, cap.sensors.fps, initial_root=start)

    def at_once(self, stance, begin, stop):
        self.root[begin:stop] = stance.root(begin, stop)

    monkeypatch.setattr(kin.estimate._StanceFill, "add", at_once)
    per_run = kin.estimate_positions(ori, fitted, cap.sensors.fps, initial_root=start)
    assert np.isfinite(bulk.root).sum() > 0.9 * bulk.root.size
    assert np.array_equal(bulk.root, per_run.root, equal_nan=True)
    assert np.array_equal(bulk.anchor, per_run.anchor) and bulk.notes == per_run.notes


def test_the_estimate_reads_only_the_support_segments():
    # eval's α sweep edits only the pairs on these chains: every other column may be anything
    from motionsphere import synth

    cap = synth.synthesize("walk", 6.0, seed=4)
    sk = cap.sensors.skeleton
    legs = k.support_segments(sk)
    assert {sk.names[i] for i in legs} == {"pelvis", "right_upper_leg", "right_lower_leg",
                                           "right_foot", "left_upper_leg", "left_lower_leg",
                                           "left_foot"}
    ori = cap.sensors.orientations
    other = ori.copy()
    rng = np.random.default_rng(0)
    for i in set(range(len(sk))) - legs:
        other[:, i] = qt.normalize(rng.normal(size=(ori.shape[0], 4)))
    a = k.estimate_positions(ori, sk, cap.sensors.fps)
    b = k.estimate_positions(other, sk, cap.sensors.fps)
    assert a.root.tobytes() == b.root.tobytes() and np.array_equal(a.anchor, b.anchor)
