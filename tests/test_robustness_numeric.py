"""Numerical edge cases of the edit and of swing–twist, beyond ``test_edit.py``.

Each case is checked twice: on :func:`motionsphere.edit.edit_motion` (outputs unit, finite,
continuous — no frame-to-frame jump the input does not have — and the expected angles) and on
:func:`motionsphere.quaternion.swing_twist` / ``twist_angle`` (the decomposition of the same
quaternions is exact, finite and sign-independent).  Cases: an exactly straight limb, flexion
exactly at the range limits, rotations of exactly 180°, q and −q mixed within a sequence and
sign flips frame to frame, a hinge axis (nearly) along the bone.

Near 180° of flexion (the anti-pole, where ψ is undefined as at full extension) the parent twist
must stay continuous too: the edit fades its correction out there.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from motionsphere import Motion, totalcapture_skeleton
from motionsphere import quaternion as qt
from motionsphere.edit import edit_motion
from motionsphere.errors import InputError
from motionsphere.sphere import segment_angles

SKEL = totalcapture_skeleton()
CHILDREN = ("right_lower_leg", "left_lower_leg", "right_lower_arm", "left_lower_arm")
KNEES = ("right_lower_leg", "left_lower_leg")
PAIRS = dict((c, p) for p, c in SKEL.limb_pairs)
HI = np.deg2rad(150.0)  # the default flexion limit of knees and elbows
DEG = np.deg2rad(1.0)


# ================================================================== building motions
def limb_motion(child: str, flexion, lateral=0.0, twist=0.0, skeleton=SKEL) -> Motion:
    """Attention pose except ``child``: q_rel = rot(n̂, −β) · rot(ĥ, φ) · Q_rest · rot(v̂, τ).

    φ flexes about the hinge axis ĥ (docs/mathematics.md), β swings towards ĥ (the sensor-like error
    the edit removes), τ twists about the child's own bone axis v̂.  Arrays broadcast over
    frames.
    """
    flexion = np.atleast_1d(np.asarray(flexion, dtype=float))
    n = flexion.shape[0]
    lateral = np.broadcast_to(np.asarray(lateral, dtype=float), (n,))
    twist = np.broadcast_to(np.asarray(twist, dtype=float), (n,))
    rest = Motion(np.broadcast_to(skeleton.rest, (1, len(skeleton), 4)).copy(),
                  skeleton=skeleton).local()
    local = np.repeat(rest, n, axis=0)
    i = skeleton.index(child)
    _, h, side = skeleton.hinge_frame(child)
    v = skeleton.bone_axes[i]
    q = qt.multiply(local[:, i], qt.from_axis_angle(v, twist))
    q = qt.multiply(qt.from_axis_angle(h, flexion), q)
    local[:, i] = qt.multiply(qt.from_axis_angle(side, -lateral), q)
    return Motion.from_local(local, skeleton)


def all_limbs_motion(n: int, seed: int = 0) -> Motion:
    """Every knee and elbow bending smoothly (5–140°) with a smooth lateral error (±6°) and
    forearm twist, on smoothly moving upper segments: a continuous capture, ≤ ~1° per frame."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n)[:, None]
    rest = Motion(np.broadcast_to(SKEL.rest, (1, 13, 4)).copy(), skeleton=SKEL).local()
    local = np.repeat(rest, n, axis=0)
    # smooth wandering of every segment (a sum of slow sines per component of the log)
    freq = rng.uniform(0.5, 2.0, size=(1, 13, 3))
    phase = rng.uniform(0, 2 * np.pi, size=(1, 13, 3))
    local = qt.multiply(qt.exp(0.15 * np.sin(2 * np.pi * freq * t[..., None] + phase)), local)
    for k, child in enumerate(CHILDREN):
        i = SKEL.index(child)
        _, h, side = SKEL.hinge_frame(child)
        flex = np.deg2rad(72.5 + 67.5 * np.sin(2 * np.pi * (t[:, 0] + k / 4)))
        lat = np.deg2rad(6.0 * np.sin(2 * np.pi * 3 * t[:, 0] + k))
        tw = np.deg2rad(40.0 * np.sin(2 * np.pi * 2 * t[:, 0] + k)) if "arm" in child else 0.0
        q = qt.multiply(rest[:, i], qt.from_axis_angle(SKEL.bone_axes[i], tw))
        q = qt.multiply(qt.from_axis_angle(h, flex), q)
        local[:, i] = qt.multiply(qt.from_axis_angle(side, -lat), q)
    return Motion.from_local(local, SKEL)


# ================================================================== checks
def steps(q: np.ndarray) -> np.ndarray:
    """Frame-to-frame rotation angle per segment, (T−1, S), sign-independent."""
    return qt.angle_between(q[1:], q[:-1])


def assert_sane(out: np.ndarray, inp: np.ndarray) -> None:
    """Same shape, NaN exactly where the input is missing, otherwise finite and unit."""
    assert out.shape == inp.shape
    missing = qt.is_missing(inp)
    assert np.array_equal(qt.is_missing(out), missing)
    ok = out[~missing]
    assert np.isfinite(ok).all()
    np.testing.assert_allclose(np.linalg.norm(ok, axis=-1), 1.0, atol=1e-12)


def assert_continuous(out: np.ndarray, inp: np.ndarray, factor: float = 3.0,
                      atol: float = 1e-9) -> None:
    """No jump the input does not have: for every limb pair, the largest frame-to-frame step
    of the edited parent and child is at most ``factor`` × the largest step of the input's
    pair (the pose-preserving twist moves the parent by about the lateral error's change)."""
    s_out, s_in = steps(out), steps(inp)
    for parent, child in SKEL.limb_pairs:
        ip, ic = SKEL.index(parent), SKEL.index(child)
        bound = factor * np.nanmax(s_in[:, [ip, ic]]) + atol
        assert np.nanmax(s_out[:, [ip, ic]]) <= bound, (child, np.nanmax(s_out[:, [ip, ic]]),
                                                        bound)
    for name in ("pelvis", "chest", "head", "right_foot", "left_foot"):  # never edited
        i = SKEL.index(name)
        assert np.array_equal(out[:, i], inp[:, i], equal_nan=True)


def angles_of(motion: Motion, child: str):
    return segment_angles(motion.local(), motion.skeleton, child)


def swing_twist_of_child(motion: Motion, child: str):
    """swing, twist of the child's q_rel about its own bone axis, and the reconstruction check."""
    i = motion.skeleton.index(child)
    q = motion.local()[:, i]
    v = motion.skeleton.bone_axes[i]
    swing, twist = qt.swing_twist(q, v)
    assert np.isfinite(swing).all() and np.isfinite(twist).all()
    np.testing.assert_allclose(qt.norm(swing), 1.0, atol=1e-12)
    np.testing.assert_allclose(qt.norm(twist), 1.0, atol=1e-12)
    assert np.max(qt.angle_between(qt.multiply(swing, twist), q)) < 1e-9  # q = q_s q_t
    np.testing.assert_allclose(np.cross(twist[:, 1:], v), 0.0, atol=1e-12)  # twist about v̂
    axis, _ = qt.to_axis_angle(swing)
    moving = qt.angle(swing) > 1e-9
    np.testing.assert_allclose(axis[moving] @ v, 0.0, atol=1e-9)  # swing axis ⟂ v̂
    return swing, twist


# ================================================================== exactly straight limb
@pytest.mark.parametrize("child", CHILDREN)
def test_exactly_straight_limb(child):
    """φ = 0 exactly, with a twist of the child and a lateral error of ±1e-15 whose sign
    flips every frame (the flexion plane is undefined at φ = 0): the edit must not turn the
    rounding into a parent twist, must keep the limb straight and continuous."""
    n = 40
    lateral = 1e-15 * (-1.0) ** np.arange(n)
    lateral[::7] = 0.0
    motion = limb_motion(child, np.zeros(n), lateral=lateral, twist=np.deg2rad(30.0))
    result = edit_motion(motion)
    out = result.motion.orientations
    assert_sane(out, motion.orientations)
    assert_continuous(out, motion.orientations, factor=1.0, atol=1e-9)
    pair = result.report.pairs[child]
    np.testing.assert_allclose(pair.parent_twist, 0.0, atol=1e-12)
    assert not pair.flexion_clamped.any()
    a = angles_of(result.motion, child)
    np.testing.assert_allclose(a.flexion, 0.0, atol=1e-12)
    np.testing.assert_allclose(a.lateral, 0.0, atol=1e-12)
    np.testing.assert_allclose(a.direction, np.broadcast_to(SKEL.rest_direction(child),
                                                            (n, 3)), atol=1e-12)
    # the knee has no twist; the elbow keeps its pronation (30° is within ±90°)
    np.testing.assert_allclose(np.rad2deg(a.twist), 0.0 if child in KNEES else 30.0, atol=1e-9)
    # swing–twist of the edited q_rel about the bone: no swing at all, the twist is all
    swing, twist = swing_twist_of_child(result.motion, child)
    assert np.max(qt.angle(swing)) < 1e-12
    i = SKEL.index(child)
    np.testing.assert_allclose(
        qt.twist_angle(twist, SKEL.bone_axes[i]),
        qt.twist_angle(result.motion.local()[:, i], SKEL.bone_axes[i]), atol=1e-15)


def test_swing_twist_of_pure_twists_and_identity():
    v = np.array([0.0, 0.0, 1.0])
    tau = np.deg2rad([0.0, 1e-10, 30.0, -90.0, 179.999999, 180.0, -180.0])
    q = qt.from_axis_angle(v, tau)
    swing, twist = qt.swing_twist(q, v)
    np.testing.assert_array_equal(twist, q)  # exactly: nothing to project away
    np.testing.assert_allclose(swing, np.broadcast_to(qt.IDENTITY, q.shape), atol=1e-16)
    wrapped = np.angle(np.exp(1j * tau))
    np.testing.assert_allclose(np.abs(qt.twist_angle(q, v)), np.abs(wrapped), atol=1e-12)
    np.testing.assert_allclose(qt.twist_angle(q[:5], v), tau[:5], atol=1e-15)


# ================================================================== range limits
@pytest.mark.parametrize("child", CHILDREN)
def test_flexion_exactly_at_the_range_limits(child):
    """φ at 0 and 150° exactly and a rounding step either side: the output flexion is the
    input clipped to [0, 150°], flagged only strictly outside, without a parent twist."""
    eps = 1e-12
    flexion = np.array([0.0, eps, -eps, HI, HI - eps, HI + eps, HI - DEG, DEG])
    motion = limb_motion(child, flexion)
    result = edit_motion(motion)
    assert_sane(result.motion.orientations, motion.orientations)
    pair = result.report.pairs[child]
    a = angles_of(result.motion, child)
    np.testing.assert_allclose(a.flexion, np.clip(flexion, 0.0, HI), atol=1e-9)
    np.testing.assert_allclose(a.lateral, 0.0, atol=1e-12)
    assert pair.flexion_clamped.tolist() == [False, False, False, False, False, True, False,
                                             False]
    assert not pair.hyperextended[[0, 1, 3, 4, 5, 6, 7]].any()
    np.testing.assert_allclose(pair.parent_twist, 0.0, atol=1e-12)
    # swing–twist: the swing of q_rel takes v̂ to ŵ; its angle is the flexion (Q_rest is a
    # rotation about the bone for knees and elbows, so it only adds twist)
    swing, _ = swing_twist_of_child(result.motion, child)
    np.testing.assert_allclose(qt.angle(swing), np.clip(np.abs(flexion), 0.0, HI), atol=1e-9)


@pytest.mark.parametrize("child", CHILDREN)
def test_sweeps_across_the_limits_are_continuous(child):
    """Flexion sweeping through 0 (into hyperextension) and through 150° with a lateral error:
    the edited limb follows clip(φ) without jumps; the parent twist changes smoothly."""
    n = 400
    t = np.linspace(0.0, 1.0, n)
    for flexion in (np.deg2rad(-12.0 + 24.0 * t), np.deg2rad(135.0 + 30.0 * t)):
        lateral = np.deg2rad(3.0 * np.sin(2 * np.pi * 2 * t) + 1.0)
        motion = limb_motion(child, flexion, lateral=lateral)
        result = edit_motion(motion, laxity=0.0)  # the whole lateral error removed
        out = result.motion.orientations
        assert_sane(out, motion.orientations)
        # the pose-preserving twist scales the lateral error's change by ~1/sin φ (3.9 at 165°)
        assert_continuous(out, motion.orientations, factor=6.0)
        a, a_in = angles_of(result.motion, child), angles_of(motion, child)
        # the lateral swing is removed and the flexion clipped to the range: the pose-keeping
        # edit (weight 1) keeps the angle θ between ŵ and d0 (the parent twists ŵ about d0),
        # the child-only edit (weight 0, at and beyond full extension) keeps the in-plane
        # angle; below φ₀ = 10° the twist's least-squares share w blends the two, so the
        # flexion lies between them (monotone in w: atan2(sin θ cos((1 − w) ψ), cos θ))
        w = result.report.pairs[child].weight
        theta = np.arccos(np.clip(a_in.direction @ SKEL.rest_direction(child), -1.0, 1.0))
        expected = np.clip(np.where(w == 1.0, theta, a_in.flexion), 0.0, HI)
        pure = (w == 0.0) | (w == 1.0)
        np.testing.assert_allclose(a.flexion[pure], expected[pure], atol=1e-9)
        low = np.clip(np.minimum(theta, a_in.flexion), 0.0, HI)
        high = np.clip(np.maximum(theta, a_in.flexion), 0.0, HI)
        assert np.all((a.flexion >= low - 1e-9) & (a.flexion <= high + 1e-9))
        np.testing.assert_allclose(a.lateral, 0.0, atol=1e-9)
        gamma = result.report.pairs[child].parent_twist
        assert np.max(np.abs(np.diff(gamma))) < 2.0 * DEG
        _, twist = swing_twist_of_child(result.motion, child)
        if child in KNEES:
            np.testing.assert_allclose(qt.angle(twist), 0.0, atol=1e-9)


# ================================================================== exactly 180°
HALF_TURNS = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0],
                       [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, -1.0],
                       [0.0, 0.6, 0.0, 0.8], [0.0, -0.48, 0.6, 0.64]])  # w = 0 exactly


def test_parents_turned_by_exactly_180_degrees():
    """Every upper arm/leg turned by exactly 180° in the world (w = 0; about x, y, z, oblique,
    both signs) with the joint flexed 60° and a 5° lateral error: the edit depends on the
    relative orientation only, so the edited q_rel equals that of the untouched pose."""
    n = len(HALF_TURNS)
    base = all_limbs_motion(n, seed=3)
    turned = base.orientations.copy()
    for parent in ("right_upper_arm", "left_upper_arm", "right_upper_leg", "left_upper_leg"):
        i = SKEL.index(parent)
        # turn the parent and its child rigidly: q_rel of the pair is unchanged
        for j in (i, SKEL.index(next(c for c, p in PAIRS.items() if p == parent))):
            turned[:, j] = qt.multiply(HALF_TURNS, base.orientations[:, j])
    # the limb pairs' q_rel are unchanged; the parent's own q_rel (to chest/pelvis) is not
    motion = Motion(turned, skeleton=SKEL)
    result = edit_motion(motion, laxity=0.0)
    reference = edit_motion(base, laxity=0.0)
    assert_sane(result.motion.orientations, turned)
    local, ref_local = result.motion.local(), reference.motion.local()
    for child in CHILDREN:
        i = SKEL.index(child)
        assert np.max(qt.angle_between(local[:, i], ref_local[:, i])) < 1e-9, child
        assert np.max(np.abs(angles_of(result.motion, child).lateral)) < 1e-9
        np.testing.assert_allclose(result.report.pairs[child].parent_twist,
                                   reference.report.pairs[child].parent_twist, atol=1e-9)
        swing_twist_of_child(result.motion, child)


@pytest.mark.parametrize("child", CHILDREN)
def test_half_turn_of_the_child_about_its_bone(child):
    """τ = 180° exactly (w = 0): the knee's twist is removed, the elbow's limited to ±90°;
    the bone direction is kept; outputs unit and finite."""
    motion = limb_motion(child, np.deg2rad([0.0, 60.0, 120.0]), twist=np.pi)
    result = edit_motion(motion)
    assert_sane(result.motion.orientations, motion.orientations)
    a_in, a = angles_of(motion, child), angles_of(result.motion, child)
    np.testing.assert_allclose(a.direction, a_in.direction, atol=1e-12)
    np.testing.assert_allclose(np.abs(np.rad2deg(a.twist)), 0.0 if child in KNEES else 90.0,
                               atol=1e-9)
    _, twist = swing_twist_of_child(motion, child)  # the input's: a half turn about v̂
    np.testing.assert_allclose(qt.angle(twist), np.pi, atol=1e-12)


@pytest.mark.parametrize("child", CHILDREN)
def test_flexion_of_exactly_180_degrees(child):
    """ŵ = −d0 (flexion ±180°, the limb folded back along the parent): finite and unit, and
    clamped to one of the range limits (150°, or 0 as hyperextension) and flagged so."""
    motion = limb_motion(child, [np.pi, -np.pi, np.pi - 1e-9, -np.pi + 1e-9])
    result = edit_motion(motion)
    assert_sane(result.motion.orientations, motion.orientations)
    pair = result.report.pairs[child]
    assert (pair.flexion_clamped ^ pair.hyperextended).all()
    a = angles_of(result.motion, child)
    flexion = np.where(pair.flexion_clamped, HI, 0.0)
    np.testing.assert_allclose(a.flexion, flexion, atol=1e-9)
    swing, _ = swing_twist_of_child(motion, child)  # a swing of exactly 180° (degenerate)
    np.testing.assert_allclose(qt.angle(swing), np.pi, atol=1e-8)


def test_swing_twist_of_half_turns_about_any_axis():
    """w = 0 exactly about axes ⟂, ∥ and oblique to v̂, both signs: q = q_s q_t holds, the
    twist is about v̂, the swing about an axis ⟂ v̂; −q gives the same rotations."""
    v = np.array([0.0, 0.0, 1.0])
    q = np.concatenate([HALF_TURNS, -HALF_TURNS])
    swing, twist = qt.swing_twist(q, v)
    assert np.isfinite(swing).all() and np.isfinite(twist).all()
    assert np.max(qt.angle_between(qt.multiply(swing, twist), q)) < 1e-12
    np.testing.assert_allclose(twist[:, 1:3], 0.0, atol=1e-15)
    np.testing.assert_allclose(swing[:, 3], 0.0, atol=1e-15)  # swing axis ⟂ z
    half = len(HALF_TURNS)
    assert np.max(qt.angle_between(swing[:half], swing[half:])) < 1e-12
    assert np.max(qt.angle_between(twist[:half], twist[half:])) < 1e-12
    # ŵ = swing v̂ is where q takes v̂
    np.testing.assert_allclose(qt.rotate(swing, v), qt.rotate(q, v), atol=1e-12)


def test_parent_twist_near_180_degrees_of_flexion_is_continuous():
    child = "right_lower_leg"
    lateral = np.deg2rad(np.linspace(-1.0, 1.0, 21))
    motion = limb_motion(child, np.full(21, np.pi - 1e-6), lateral=lateral)
    result = edit_motion(motion)
    assert_continuous(result.motion.orientations, motion.orientations)


def test_elbow_half_twist_does_not_depend_on_the_quaternion_sign():
    """τ = 180° exactly is as far from +90° as from −90°; q and −q still give one edit.

    (τ = 180° − ε and −180° + ε, two rotations 2ε apart, are limited to +90° and −90°: the
    clamp of a circle to an interval is discontinuous at the point opposite the interval.)
    """
    child = "left_lower_arm"
    motion = limb_motion(child, np.deg2rad([60.0, 60.0]), twist=np.pi)
    flipped = motion.orientations.copy()
    flipped[1] *= -1.0
    out = edit_motion(Motion(flipped, skeleton=SKEL)).motion.orientations
    assert qt.angle_between(out[0], out[1]).max() < 1e-9


# ================================================================== q and −q
@pytest.mark.parametrize("alpha", [1.0, 0.5, 0.0])
def test_sign_flips_frame_to_frame_change_nothing(alpha):
    """Every segment's quaternion negated on every other frame and on random samples: the edit
    is the same rotation frame by frame, the report identical, the output as continuous as
    the input; segments that are not edited come back bit for bit (sign included)."""
    n = 600
    motion = all_limbs_motion(n, seed=5)
    signs = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)[:, None, None] * np.ones((1, 13, 1))
    signs *= np.random.default_rng(1).choice([-1.0, 1.0], size=(n, 13, 1))
    flipped = Motion(motion.orientations * signs, skeleton=SKEL)
    a = edit_motion(motion, alpha=alpha, laxity=0.0)
    b = edit_motion(flipped, alpha=alpha, laxity=0.0)
    assert_sane(b.motion.orientations, flipped.orientations)
    assert_continuous(b.motion.orientations, flipped.orientations)
    assert np.max(qt.angle_between(a.motion.orientations, b.motion.orientations)) < 1e-9
    np.testing.assert_array_equal(steps(a.motion.orientations).round(9),
                                  steps(b.motion.orientations).round(9))
    for child in CHILDREN:
        pa, pb = a.report.pairs[child], b.report.pairs[child]
        np.testing.assert_allclose(pa.parent_twist, pb.parent_twist, atol=1e-9)
        for flag in ("hyperextended", "flexion_clamped", "twist_limited", "missing"):
            assert np.array_equal(getattr(pa, flag), getattr(pb, flag)), (child, flag)
        assert np.max(np.abs(np.diff(pb.parent_twist))) < 5.0 * DEG  # no 2π / π wraps
        assert np.max(np.abs(angles_of(b.motion, child).lateral)) < 1e-9
    for parent, _ in SKEL.limb_pairs:
        i = SKEL.index(parent)
        if alpha == 0.0:  # α = 0 leaves the parents alone: bit for bit, sign included
            assert np.array_equal(b.motion.orientations[:, i], flipped.orientations[:, i])


def test_swing_twist_ignores_the_sign_and_make_continuous_fixes_sequences():
    motion = all_limbs_motion(300, seed=9)
    i = SKEL.index("right_lower_arm")
    v = SKEL.bone_axes[i]
    q = motion.local()[:, i]
    alternating = q * np.where(np.arange(len(q)) % 2 == 0, 1.0, -1.0)[:, None]
    np.testing.assert_allclose(qt.twist_angle(q, v), qt.twist_angle(-q, v), atol=1e-15)
    s1, t1 = qt.swing_twist(q, v)
    s2, t2 = qt.swing_twist(alternating, v)
    assert np.max(qt.angle_between(s1, s2)) < 1e-12 and np.max(qt.angle_between(t1, t2)) < 1e-12
    # the twist angle series of a sign-alternating sequence is as smooth as the original's
    tw = qt.twist_angle(alternating, v)
    assert np.max(np.abs(np.diff(tw))) == pytest.approx(np.max(np.abs(np.diff(
        qt.twist_angle(q, v)))), abs=1e-12)
    fixed = qt.make_continuous(alternating)
    assert np.all(np.sum(fixed[1:] * fixed[:-1], axis=-1) > 0)  # one hemisphere throughout
    np.testing.assert_array_equal(np.abs(fixed), np.abs(alternating))


# ================================================================== hinge axis ∥ bone
def test_hinge_axis_along_the_bone_is_an_error():
    d0 = SKEL.rest_direction("right_lower_leg")
    for axis in (tuple(d0), tuple(-d0), (0.0, 0.0, 0.0), tuple(d0 * 3.0)):
        bad = SKEL.with_segments([replace(SKEL["right_lower_leg"], hinge_axis=axis)])
        with pytest.raises(ValueError, match="along the bone"):
            bad.hinge_frame("right_lower_leg")
        with pytest.raises(ValueError, match="along the bone"):  # never NaN orientations
            edit_motion(Motion(limb_motion("right_lower_leg", [0.5]).orientations,
                               skeleton=bad))


@pytest.mark.parametrize("tilt", [1e-3, 1e-7])
def test_hinge_axis_nearly_along_the_bone_uses_its_perpendicular_part(tilt):
    """Documented behaviour (skeleton.hinge_frame): ĥ is made perpendicular to the bone, so an
    axis a hair off the bone acts as the direction of that hair — here the default knee
    axis; the edit is then the default one, finite and unit (profiles and NPZ files refuse
    axes closer than 45° to the bone before this point: see test_profile_axis_near_bone)."""
    d0 = SKEL.rest_direction("right_lower_leg")
    _d0, default_axis, _n = SKEL.hinge_frame("right_lower_leg")
    axis = np.cos(tilt) * d0 + np.sin(tilt) * default_axis
    odd = SKEL.with_segments([replace(SKEL["right_lower_leg"], hinge_axis=tuple(axis))])
    for u, w in zip(odd.hinge_frame("right_lower_leg"), SKEL.hinge_frame("right_lower_leg"),
                    strict=True):
        np.testing.assert_allclose(u, w, atol=1e-9)
    flexion = np.deg2rad(np.linspace(0.0, 140.0, 60))
    m = limb_motion("right_lower_leg", flexion, lateral=np.deg2rad(4.0))
    a = edit_motion(Motion(m.orientations, skeleton=odd)).motion.orientations
    b = edit_motion(m).motion.orientations
    assert_sane(a, m.orientations)
    assert np.max(qt.angle_between(a, b)) < 1e-6


def test_profile_axis_near_bone(tmp_path):
    """A subject profile's hinge axis must be ≥ 45° from the bone: 44° is an InputError naming
    the field, 46° is accepted and the edit about it removes the lateral swing about it."""
    from motionsphere.constraints import load_profile

    def profile(deg: float):
        p = tmp_path / f"p{deg}.toml"
        a = np.deg2rad(deg)  # from the thigh's bone (+z) towards +x
        p.write_text(f"[segments.right_lower_leg]\nhinge_axis = [{float(np.sin(a))!r}, 0.0, "
                     f"{float(np.cos(a))!r}]\n")
        return p

    with pytest.raises(InputError) as e:
        load_profile(profile(44.0))
    assert e.value.field == "segments.right_lower_leg.hinge_axis"
    skel = load_profile(profile(46.0)).skeleton
    _, h, _ = skel.hinge_frame("right_lower_leg")
    np.testing.assert_allclose(h, [1.0, 0.0, 0.0], atol=1e-12)  # its perpendicular part
    m = limb_motion("right_lower_leg", np.deg2rad(np.linspace(5, 140, 50)),
                    lateral=np.deg2rad(3.0), skeleton=skel)
    out = edit_motion(m, laxity=0.0)
    assert_sane(out.motion.orientations, m.orientations)
    assert np.max(np.abs(angles_of(out.motion, "right_lower_leg").lateral)) < 1e-9


# ================================================================== missing samples
def test_missing_samples_inside_edge_cases_stay_missing():
    """NaN and all-zero samples in the middle of 180° turns and sign flips: passed through,
    the neighbours edited as if the gap were not there."""
    n = 50
    motion = all_limbs_motion(n, seed=2)
    q = motion.orientations.copy()
    q[1::2] *= -1.0
    q[10:13, SKEL.index("right_lower_leg")] = np.nan
    q[20, SKEL.index("left_upper_arm")] = 0.0
    q[30, SKEL.index("right_upper_arm")] = HALF_TURNS[0]
    m = Motion(q, skeleton=SKEL)
    out = edit_motion(m).motion.orientations
    assert np.isnan(out[10:13, SKEL.index("right_lower_leg")]).all()
    assert (out[20, SKEL.index("left_upper_arm")] == 0.0).all()
    present = ~qt.is_missing(q)
    assert np.isfinite(out[present]).all()
    np.testing.assert_allclose(np.linalg.norm(out[present], axis=-1), 1.0, atol=1e-12)
    ref = edit_motion(Motion(np.where(present[..., None], q, motion.orientations),
                             skeleton=SKEL)).motion.orientations
    keep = present.copy()
    keep[10:13, SKEL.index("right_upper_leg")] = False  # its pair is missing: passed through
    keep[20, SKEL.index("left_lower_arm")] = False
    assert np.max(qt.angle_between(out[keep], ref[keep])) < 1e-9
