"""Quaternion identities (against scipy) and swing–twist properties (eq. 1–3)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from motionsphere import quaternion as qt

finite = st.floats(-1.0, 1.0, allow_nan=False, width=64)
quats = arrays(np.float64, (8, 4), elements=finite).filter(
    lambda a: np.all(np.linalg.norm(a, axis=-1) > 0.1)
).map(qt.normalize)
vectors = arrays(np.float64, (8, 3), elements=st.floats(-10, 10, allow_nan=False))
axes = arrays(np.float64, (3,), elements=finite).filter(lambda a: np.linalg.norm(a) > 0.1)


def scipy_rot(q):
    return Rotation.from_quat(q, scalar_first=True)


@given(quats, quats)
def test_multiply_matches_scipy(p, q):
    expected = (scipy_rot(p) * scipy_rot(q)).as_quat(scalar_first=True)
    np.testing.assert_allclose(qt.canonical(qt.multiply(p, q)), qt.canonical(expected), atol=1e-12)


@given(quats, vectors)
def test_rotate_matches_scipy_and_hamilton(q, v):
    np.testing.assert_allclose(qt.rotate(q, v), scipy_rot(q).apply(v), atol=1e-11)
    pure = np.concatenate([np.zeros((8, 1)), v], axis=-1)
    sandwich = qt.multiply(qt.multiply(q, pure), qt.conjugate(q))
    np.testing.assert_allclose(sandwich[:, 1:], qt.rotate(q, v), atol=1e-11)


@given(quats)
def test_inverse_log_exp_matrix(q):
    ident = qt.multiply(q, qt.inverse(q))
    np.testing.assert_allclose(qt.canonical(ident), np.tile(qt.IDENTITY, (8, 1)), atol=1e-12)
    # compare as rotations: q and −q are the same (w = 0 makes `canonical` ambiguous)
    assert np.all(qt.angle_between(qt.exp(qt.log(q)), q) < 1e-7)
    np.testing.assert_allclose(qt.to_matrix(q), scipy_rot(q).as_matrix(), atol=1e-12)
    assert np.all(qt.angle_between(qt.from_matrix(qt.to_matrix(q)), q) < 1e-7)
    np.testing.assert_allclose(qt.from_xyzw(qt.to_xyzw(q)), q)


@given(quats, quats)
def test_angle_between_matches_scipy(p, q):
    expected = (scipy_rot(p).inv() * scipy_rot(q)).magnitude()
    np.testing.assert_allclose(qt.angle_between(p, q), expected, atol=1e-9)
    np.testing.assert_allclose(qt.angle_between(p, -q), expected, atol=1e-9)


@given(quats, axes)
def test_swing_twist_properties(q, axis):
    axis = axis / np.linalg.norm(axis)
    swing, twist = qt.swing_twist(q, axis)
    # q = q_s q_t (eq. 3)
    np.testing.assert_allclose(qt.multiply(swing, twist), q, atol=1e-12)
    # twist is a rotation about the axis only
    np.testing.assert_allclose(np.cross(twist[:, 1:], axis), 0.0, atol=1e-12)
    # swing axis is perpendicular to the bone axis, and the swing takes v̂ to ŵ (eq. 1–2)
    np.testing.assert_allclose(swing[:, 1:] @ axis, 0.0, atol=1e-12)
    np.testing.assert_allclose(qt.rotate(swing, axis), qt.rotate(q, axis), atol=1e-11)
    np.testing.assert_allclose(qt.norm(swing), 1.0, atol=1e-12)
    np.testing.assert_allclose(qt.norm(twist), 1.0, atol=1e-12)


def test_swing_twist_degenerate_180_degree_swing():
    axis = np.array([0.0, 0.0, 1.0])
    q = qt.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.pi)  # exactly 180° about x ⟂ axis
    swing, twist = qt.swing_twist(q, axis)
    np.testing.assert_allclose(twist, qt.IDENTITY)
    np.testing.assert_allclose(swing, q)
    assert np.all(np.isfinite(swing))


def test_twist_angle_signed_and_wrapped():
    axis = np.array([0.0, 1.0, 0.0])
    for deg in (-170.0, -30.0, 0.0, 45.0, 179.0):
        q = qt.from_axis_angle(axis, np.deg2rad(deg))
        assert np.isclose(np.rad2deg(qt.twist_angle(q, axis)), deg)
        assert np.isclose(np.rad2deg(qt.twist_angle(-q, axis)), deg)


@given(arrays(np.float64, (6, 3), elements=finite).filter(
    lambda a: np.all(np.linalg.norm(a, axis=-1) > 0.1)))
def test_between_vectors_including_antiparallel(raw):
    a = raw / np.linalg.norm(raw, axis=-1, keepdims=True)
    b = np.roll(a, 1, axis=0)
    b[0] = -a[0]  # one exactly antiparallel pair
    q = qt.between_vectors(a, b)
    # Nearly antiparallel pairs are ill-conditioned: |a × b| ≈ 1e-9 carries an absolute
    # rounding error of ~1e-16, so the axis direction (and the rotated vector) is only good to
    # ~1e-16 / |a × b| ≈ 1e-7 just above the antiparallel threshold.
    np.testing.assert_allclose(qt.rotate(q, a), b, atol=1e-6)
    np.testing.assert_allclose(qt.norm(q), 1.0, atol=1e-12)


@settings(max_examples=30)
@given(st.integers(0, 2**31 - 1))
def test_make_continuous_removes_sign_flips_and_skips_nan(seed):
    rng = np.random.default_rng(seed)
    steps = qt.exp(rng.normal(scale=0.05, size=(200, 3)))
    seq = np.empty((200, 4))
    seq[0] = qt.IDENTITY
    for i in range(1, 200):  # build a smooth path (test-side loop only)
        seq[i] = qt.multiply(seq[i - 1], steps[i])
    flipped = seq * rng.choice([-1.0, 1.0], size=(200, 1))
    flipped[50:53] = np.nan
    out = qt.make_continuous(flipped)
    valid = ~np.isnan(out[:, 0])
    good = out[valid]
    assert np.all(np.sum(good[1:] * good[:-1], axis=-1) > 0)
    assert np.all(np.isnan(out[50:53]))
    np.testing.assert_allclose(np.abs(np.sum(out[valid] * seq[valid], axis=-1)), 1.0, atol=1e-12)


def test_slerp_endpoints_and_midpoint():
    p = qt.IDENTITY
    q = qt.from_axis_angle(np.array([0.0, 0.0, 1.0]), np.deg2rad(120))
    out = qt.slerp(p, -q, np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(qt.canonical(out[0]), p, atol=1e-12)
    np.testing.assert_allclose(qt.canonical(out[2]), qt.canonical(q), atol=1e-12)
    assert np.isclose(np.rad2deg(qt.angle(out[1])), 60.0)


def test_normalize_zero_is_missing():
    out = qt.normalize(np.array([[0.0, 0.0, 0.0, 0.0], [2.0, 0.0, 0.0, 0.0]]))
    assert np.all(np.isnan(out[0]))
    np.testing.assert_allclose(out[1], qt.IDENTITY)
    samples = np.array([[0.0, 0, 0, 0], [np.nan, 0, 0, 1], [1.0, 0, 0, 0]])
    assert qt.is_missing(samples).tolist() == [True, True, False]


def _reference_angle_between(p, q):
    """The plain formulas: angle(multiply(conjugate(p), q)), component views, linalg.norm."""
    c = p * np.array([1.0, -1.0, -1.0, -1.0])
    pw, px, py, pz = np.moveaxis(c, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    r = np.stack((pw * qw - px * qx - py * qy - pz * qz, pw * qx + px * qw + py * qz - pz * qy,
                  pw * qy - px * qz + py * qw + pz * qx, pw * qz + px * qy - py * qx + pz * qw),
                 axis=-1)
    return 2.0 * np.arctan2(np.linalg.norm(r[..., 1:], axis=-1), np.abs(r[..., 0]))


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([(7,), (3000, 13), (5000, 2)]))
def test_component_rows_give_the_interleaved_values(seed, shape):
    # large interleaved arrays are copied into component rows (speed): the same bits as the
    # component views of small ones, NaN (missing) samples included
    rng = np.random.default_rng(seed)
    p = qt.normalize(rng.normal(size=(*shape, 4)))
    q = qt.normalize(rng.normal(size=(*shape, 4)))
    p[::97] = np.nan
    v = rng.normal(size=3)
    got = qt.angle_between(p, q)
    assert got.tobytes() == _reference_angle_between(p, q).tobytes()
    assert qt.angle_between(p[0], q).tobytes() == _reference_angle_between(p[:1], q).tobytes()
    for big, small in ((qt.multiply(p, q), [qt.multiply(a, b) for a, b in zip(p, q, strict=True)]),
                       (qt.rotate(q, v), [qt.rotate(a, v) for a in q]),
                       (qt.angle(p), [qt.angle(a) for a in p])):
        assert big.tobytes() == np.array(small).tobytes()
