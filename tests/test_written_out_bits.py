"""Quaternion compositions written out per component for speed give the composition's bits."""

from __future__ import annotations

import numpy as np

from motionsphere import quaternion as qt
from motionsphere.motion import global_to_local
from motionsphere.skeleton import totalcapture_skeleton
from motionsphere.sphere import twist_about_rest


def _composed(local_q, skeleton, name):
    """τ as the module doc defines it: q_rel = swing(d0 → ŵ) · Q_rest · rot(v̂, τ)."""
    axis = skeleton.bone_axes[skeleton.index(name)]
    swing = qt.between_vectors(skeleton.rest_direction(name), qt.rotate(local_q, axis))
    residual = qt.multiply(qt.conjugate(skeleton.rest_relative(name)),
                           qt.multiply(qt.conjugate(swing), local_q))
    return qt.twist_angle(residual, axis)


def test_twist_about_rest_is_the_composition_bit_for_bit():
    skeleton = totalcapture_skeleton()
    rng = np.random.default_rng(7)
    q = qt.normalize(rng.normal(size=(5000, 4)))
    q[::97] = np.nan  # missing samples stay NaN
    for i, name in enumerate(skeleton.names):
        if skeleton.parents[i] < 0:
            continue
        # plus ŵ = −d0 exactly (the swing's 180° case): a half turn about an axis ⟂ v̂
        perp = np.cross(skeleton.bone_axes[i], [0.3, 0.5, 0.7])
        flip = qt.multiply(skeleton.rest_relative(name), np.r_[0.0, perp / np.linalg.norm(perp)])
        rows = np.vstack([q, flip])
        want = _composed(rows, skeleton, name)
        got = twist_about_rest(rows, skeleton, name)
        assert np.array_equal(want, got, equal_nan=True), name
        w = qt.rotate(rows, skeleton.bone_axes[i])
        assert np.array_equal(got, twist_about_rest(rows, skeleton, name, w), equal_nan=True)


def test_global_to_local_is_the_composition_bit_for_bit():
    rng = np.random.default_rng(3)
    q = qt.normalize(rng.normal(size=(400, 6, 4)))
    q[::13, 2] = np.nan
    q[::17, 4] = 0.0
    q[5, 1] = [-0.0, 1.0, -0.0, 0.0]
    for parents in ([-1, 0, 1, 0, 3, 4], [2, -1, 1, -1, 3, 0], [-1, -1, -1, -1, -1, -1]):
        parents = np.array(parents)
        want = q.copy()
        has = parents >= 0
        want[:, has] = qt.multiply(qt.conjugate(q[:, parents[has]]), q[:, has])
        got = global_to_local(q, parents)
        assert np.array_equal(want, got, equal_nan=True)
        assert np.array_equal(np.signbit(want), np.signbit(got))
        assert np.array_equal(global_to_local(q[7], parents), got[7], equal_nan=True)
