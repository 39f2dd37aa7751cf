"""Motion-sphere geometry: where a segment points in its parent's frame, and how it twists.

For a child ``c`` with relative orientation ``q_rel = R_p⁻¹ R_c`` and bone axis v̂ the sphere
point is ŵ = q_rel v̂ q_rel⁻¹ (paper eq. 1).  The sphere is referenced to the attention pose
(§III): limbs rest at the south pole, pelvis/chest/head at the north pole; its labels
Front/Back/Left/Right are the body directions of that pose seen from the parent.

Angles reported per segment (all radians here, degrees only at the user interface):

* ``flexion`` φ — angle of ŵ in the flexion plane spanned by the rest direction ``d0`` and the
  flexion side ``n̂`` (knees flex backwards, elbows forwards; for ball joints "flexion" is the
  forward swing), negative when the segment points to the other side (hyperextension).
* ``lateral`` β = asin(ŵ · ĥ) — swing out of that plane.  For ball joints ĥ is the
  subject's left seen from the parent.
* ``azimuth`` ψ = atan2(ŵ·ĥ, ŵ·n̂) — how far around ``d0`` ŵ lies out of the flexion plane.
* ``twist`` τ — the rotation about the own bone axis left after the shortest swing from the
  rest direction: ``q_rel = swing(d0 → ŵ) · Q_rest · rot(v̂, τ)``; the bead colour.
* ``latitude``/``longitude`` — the sphere's map coordinates (paper eq. 4–5): latitude
  asin(ŵ·up), longitude atan2(ŵ·left, ŵ·front).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import quaternion as qt
from .skeleton import Skeleton


@dataclass(frozen=True)
class SegmentAngles:
    """Per-frame Motion-sphere quantities of one segment (arrays of shape (T,), (T, 3))."""

    direction: np.ndarray
    flexion: np.ndarray
    lateral: np.ndarray
    azimuth: np.ndarray
    twist: np.ndarray
    latitude: np.ndarray
    longitude: np.ndarray


def flexion_frame(skeleton: Skeleton, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(d0, lateral_axis, flexion_side)``, orthonormal, in the parent frame.

    Hinge joints use their hinge frame (d0, ĥ, n̂).  Ball joints (and the root) use the
    subject's left as lateral axis and the front as flexion side, made orthogonal to d0.
    """
    seg = skeleton[name]
    if seg.is_hinge and seg.hinge_axis is not None:
        return skeleton.hinge_frame(name)
    d0 = skeleton.rest_direction(name)
    front, left, _up = skeleton.sphere_basis(name)
    lateral = left - np.dot(left, d0) * d0
    if np.linalg.norm(lateral) < 1e-9:  # d0 along left/right: fall back to the front
        lateral = front - np.dot(front, d0) * d0
    lateral /= np.linalg.norm(lateral)
    side = np.cross(lateral, d0)
    if np.dot(side, front) < 0:  # make "flexion" positive forwards for ball joints
        side = -side
    return d0, lateral, side


def direction(local: np.ndarray, skeleton: Skeleton, name: str) -> np.ndarray:
    """ŵ: bone direction of ``name`` in its parent frame (eq. 1), shape (T, 3)."""
    i = skeleton.index(name)
    return qt.rotate(component_rows(local[..., i, :]), skeleton.bone_axes[i])


def component_rows(q: np.ndarray, where: np.ndarray | None = None) -> np.ndarray:
    """``q`` (or ``q[where]``), the same values laid out component by component.

    The result is a (..., 4) view of a (4, ...) array: each component is contiguous, which
    elementwise quaternion arithmetic (:func:`~motionsphere.quaternion.rotate`, …) reads
    about three times faster than one segment's column of a (T, S, 4) capture.
    """
    rows = np.ascontiguousarray(np.moveaxis(np.asarray(q, dtype=np.float64), -1, 0))
    if where is not None:
        rows = rows[:, where]
    return np.moveaxis(rows, 0, -1)


def twist_about_rest(
    local_q: np.ndarray, skeleton: Skeleton, name: str, w: np.ndarray | None = None
) -> np.ndarray:
    """τ: twist left after the shortest swing from the rest direction (see module doc).

    ``residual = Q_rest⁻¹ · swing(d0 → ŵ)⁻¹ · q_rel`` is a rotation about the bone axis v̂
    (paper eq. 3 with the swing taken from the rest direction d0); τ is its angle.  ``w``:
    ŵ = q_rel v̂ q_rel⁻¹ (eq. 1) when the caller has it already.

    Written out per component: the operations, in their order, of
    :func:`~motionsphere.quaternion.between_vectors`, two
    :func:`~motionsphere.quaternion.multiply` and
    :func:`~motionsphere.quaternion.twist_angle` (a conjugate's signs folded into the sums,
    which is exact), so the angles are theirs bit for bit, without their (N, 4) temporaries.
    """
    i = skeleton.index(name)
    axis = skeleton.bone_axes[i]
    d0 = skeleton.rest_direction(name)
    q = np.asarray(local_q, dtype=np.float64)
    if w is None:
        w = qt.rotate(q, axis)
    # components as contiguous rows: a segment's column of (T, S, 4) is strided, and every
    # one of the ~40 elementwise steps below would walk it
    qw, qx, qy, qz = np.ascontiguousarray(np.moveaxis(q, -1, 0))
    wx, wy, wz = np.ascontiguousarray(np.moveaxis(w, -1, 0))
    # Each sum is accumulated in place, term after term in the order written in the comments
    # (IEEE products and sums commute, so ``acc += c * x`` is ``acc + c * x``): the same bits
    # with a handful of arrays instead of a fresh temporary for every step.
    tmp = np.empty_like(wx)

    def dot(out, *terms):  # out = ((t0 ± t1) ± t2) ± …, each term (sign, constant, row)
        sign, c, x = terms[0]
        np.multiply(x, c, out=out)
        if sign < 0:
            np.negative(out, out=out)
        for sign, c, x in terms[1:]:
            np.multiply(x, c, out=tmp)
            (np.add if sign > 0 else np.subtract)(out, tmp, out=out)
        return out

    # swing(d0 → ŵ) ∝ (1 + d0·ŵ, d0 × ŵ), normalized (between_vectors):
    # s0 = 1 + ((a0 wx + a1 wy) + a2 wz), s1 = a1 wz − a2 wy, s2 = a2 wx − a0 wz,
    # s3 = a0 wy − a1 wx
    a0, a1, a2 = (float(c) for c in d0)
    s0 = dot(np.empty_like(wx), (1, a0, wx), (1, a1, wy), (1, a2, wz))
    s0 += 1.0
    s1 = dot(np.empty_like(wx), (1, a1, wz), (-1, a2, wy))
    s2 = dot(np.empty_like(wx), (1, a2, wx), (-1, a0, wz))
    s3 = dot(np.empty_like(wx), (1, a0, wy), (-1, a1, wx))
    # n = sqrt(((s0² + s1²) + s2²) + s3²)
    n = np.multiply(s0, s0)
    for sk in (s1, s2, s3):
        np.multiply(sk, sk, out=tmp)
        n += tmp
    np.sqrt(n, out=n)
    anti = n < 1e-9
    with np.errstate(invalid="ignore", divide="ignore"):
        for sk in (s0, s1, s2, s3):
            sk /= n
    if np.any(anti):  # ŵ = −d0: between_vectors picks the 180° axis
        swing = qt.between_vectors(d0, w[anti])
        for comp, k in ((s0, 0), (s1, 1), (s2, 2), (s3, 3)):
            comp[anti] = swing[:, k]
    # inner = swing⁻¹ · q_rel:
    # iw = ((s0 qw + s1 qx) + s2 qy) + s3 qz,  ix = ((s0 qx − s1 qw) − s2 qz) + s3 qy,
    # iy = ((s0 qy + s1 qz) − s2 qw) − s3 qx,  iz = ((s0 qz − s1 qy) + s2 qx) − s3 qw
    iw = dot(np.empty_like(wx), (1, s0, qw), (1, s1, qx), (1, s2, qy), (1, s3, qz))
    ix = dot(np.empty_like(wx), (1, s0, qx), (-1, s1, qw), (-1, s2, qz), (1, s3, qy))
    iy = dot(np.empty_like(wx), (1, s0, qy), (1, s1, qz), (-1, s2, qw), (-1, s3, qx))
    iz = dot(s0, (1, s0, qz), (-1, s1, qy), (1, s2, qx), (-1, s3, qw))  # s0 read first
    # residual = Q_rest⁻¹ · inner (only ow and the projection on v̂ are needed):
    # ow = ((rw iw − rx ix) − ry iy) − rz iz,  ox = ((rw ix + rx iw) + ry iz) − rz iy,
    # oy = ((rw iy − rx iz) + ry iw) + rz ix,  oz = ((rw iz + rx iy) − ry ix) + rz iw
    rw, rx, ry, rz = (float(c) for c in qt.conjugate(skeleton.rest_relative(name)))
    ow = dot(s1, (1, rw, iw), (-1, rx, ix), (-1, ry, iy), (-1, rz, iz))
    ox = dot(s2, (1, rw, ix), (1, rx, iw), (1, ry, iz), (-1, rz, iy))
    oy = dot(s3, (1, rw, iy), (-1, rx, iz), (1, ry, iw), (1, rz, ix))
    oz = dot(n, (1, rw, iz), (1, rx, iy), (-1, ry, ix), (1, rz, iw))
    # twist_angle(residual, v̂): proj = (ox v0 + oy v1) + oz v2
    v = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    proj = dot(iw, (1, float(v[0]), ox), (1, float(v[1]), oy), (1, float(v[2]), oz))
    return np.angle(np.exp(1j * (2.0 * np.arctan2(proj, ow))))


def latitude_longitude(w: np.ndarray, basis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Latitude asin(ŵ·up) and longitude atan2(ŵ·left, ŵ·front) of sphere points ``w``.

    ``basis`` rows are ``front, left, up`` (:meth:`Skeleton.sphere_basis`).
    """
    front, left, up = basis
    lat = np.arcsin(np.clip(w @ up, -1.0, 1.0))
    lon = np.arctan2(w @ left, w @ front)
    return lat, lon


def polar_azimuth(
    w: np.ndarray, axis: np.ndarray, ref: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Paper eq. 4–5 about ``axis``: θ = atan(√(x²+y²)/z) from the axis, φ = atan(y/x).

    ``x`` is measured along ``ref`` (⟂ axis) and ``y`` along ``axis × ref``.
    """
    ref = ref - np.dot(ref, axis) * axis
    ref = ref / np.linalg.norm(ref)
    other = np.cross(axis, ref)
    x, y, z = w @ ref, w @ other, w @ axis
    return np.arctan2(np.hypot(x, y), z), np.arctan2(y, x)


def segment_angles(local: np.ndarray, skeleton: Skeleton, name: str) -> SegmentAngles:
    """All Motion-sphere quantities of segment ``name`` from relative orientations (T, S, 4)."""
    i = skeleton.index(name)
    q = local[..., i, :]
    w = qt.rotate(q, skeleton.bone_axes[i])
    d0, lat_axis, side = flexion_frame(skeleton, name)
    wd, wh, wn = w @ d0, w @ lat_axis, w @ side
    lat, lon = latitude_longitude(w, skeleton.sphere_basis(name))
    return SegmentAngles(
        direction=w,
        flexion=np.arctan2(wn, wd),
        lateral=np.arcsin(np.clip(wh, -1.0, 1.0)),
        azimuth=np.arctan2(wh, wn),
        twist=twist_about_rest(q, skeleton, name),
        latitude=lat,
        longitude=lon,
    )
