"""Vectorized quaternion algebra on ``(..., 4)`` float64 arrays.

Convention (docs/conventions.md): unit quaternions, **scalar first** ``(w, x, y, z)``, Hamilton
product, and ``q v q⁻¹`` rotates the vector ``v``.  Every function broadcasts over leading
axes, so an array of shape ``(T, S, 4)`` (frames, segments) is handled in one call.  Other
orders (scipy's, TotalCapture's calibration files) are converted only in :mod:`motionsphere.io`
or with :func:`to_xyzw` / :func:`from_xyzw` at an edge.

The swing–twist split (paper eq. 1–3) is :func:`swing_twist`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])

#: Below this vector-part norm a rotation is treated as the identity (or its axis as undefined).
EPS = 1e-12


def asarray(q: ArrayLike) -> FloatArray:
    """Return ``q`` as a float64 array whose last axis has length 4."""
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise ValueError(f"quaternion arrays need a last axis of length 4, got shape {q.shape}")
    return q


#: From this many elements on, :func:`_parts` copies interleaved components into rows.
_ROWS_FROM = 4096


def _parts(a: np.ndarray) -> np.ndarray:
    """The components of ``a`` (..., n) along a first axis: ``(n, ...)``, each row contiguous.

    Elementwise arithmetic reads a component of an interleaved (..., 4) array with a stride
    of four values, so every step walks all of its memory; on a contiguous copy of the rows
    (one pass) each step reads only its own component, several times faster on large
    arrays.  The values are the same either way; small or already component-major inputs
    are used as they are.
    """
    rows = np.moveaxis(a, -1, 0)
    if a.size >= _ROWS_FROM and a.strides[-1] == a.itemsize:
        return np.ascontiguousarray(rows)
    return rows


def multiply(p: ArrayLike, q: ArrayLike) -> FloatArray:
    """Hamilton product ``p q`` (apply ``q`` first, then ``p``)."""
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    pw, px, py, pz = _parts(p)
    qw, qx, qy, qz = _parts(q)
    return np.stack(
        (
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ),
        axis=-1,
    )


def conjugate(q: ArrayLike) -> FloatArray:
    """Conjugate ``(w, -x, -y, -z)``; the inverse of a unit quaternion."""
    q = asarray(q)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def inverse(q: ArrayLike) -> FloatArray:
    """Multiplicative inverse ``q* / |q|²`` (exact for non-unit quaternions too)."""
    q = asarray(q)
    return conjugate(q) / np.sum(q * q, axis=-1, keepdims=True)


def norm(q: ArrayLike) -> FloatArray:
    """Euclidean norm over the last axis."""
    return np.linalg.norm(asarray(q), axis=-1)


def normalize(q: ArrayLike) -> FloatArray:
    """Scale to unit norm.  Zero quaternions become NaN (a missing sample, never invented)."""
    q = asarray(q)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = q / n
    out[np.broadcast_to(n == 0.0, out.shape)] = np.nan
    return out


def make_continuous(q: ArrayLike, axis: int = 0) -> FloatArray:
    """Flip signs so consecutive quaternions along ``axis`` lie in the same hemisphere.

    ``q`` and ``-q`` are the same rotation; interpolation, differentiation and plotting need
    the representative closest to the previous sample.  NaN samples are skipped: the sign is
    carried across the gap from the last valid sample.
    """
    q = asarray(q).copy()
    q = np.moveaxis(q, axis, 0)
    valid = ~np.any(np.isnan(q), axis=-1)
    # Sign of each sample relative to its predecessor; a cumulative product turns the
    # pairwise decisions into absolute ones without a Python loop over frames.
    prev_index = np.where(valid, np.arange(q.shape[0]).reshape((-1,) + (1,) * (q.ndim - 2)), -1)
    prev_index = np.maximum.accumulate(prev_index, axis=0)
    # index of the last valid sample strictly before each frame
    shifted = np.concatenate([np.full_like(prev_index[:1], -1), prev_index[:-1]], axis=0)
    have_prev = valid & (shifted >= 0)
    safe = np.maximum(shifted, 0)
    prev_q = np.take_along_axis(q, safe[..., None].repeat(4, axis=-1), axis=0)
    dots = np.sum(q * prev_q, axis=-1)
    flip = np.where(have_prev & (dots < 0), -1.0, 1.0)
    sign = np.cumprod(flip, axis=0)
    q = q * sign[..., None]
    return np.moveaxis(q, 0, axis)


def canonical(q: ArrayLike) -> FloatArray:
    """The representative with ``w >= 0`` (for comparisons, not for time series)."""
    q = asarray(q)
    return np.where(q[..., :1] < 0, -q, q)


def rotate(q: ArrayLike, v: ArrayLike) -> FloatArray:
    """Rotate vectors ``v`` (``(..., 3)``) by unit quaternions ``q``: ``q v q⁻¹``.

    Uses the expanded form ``v + 2w (u × v) + 2 u × (u × v)`` with ``u`` the vector part,
    which is exact for unit ``q`` and avoids two full Hamilton products.  The cross products
    are written out per component (``np.cross`` costs several times more on (N, 3) arrays).
    """
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    w, x, y, z = _parts(q)
    vx, vy, vz = _parts(v)
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return np.stack(
        (
            vx + w * tx + (y * tz - z * ty),
            vy + w * ty + (z * tx - x * tz),
            vz + w * tz + (x * ty - y * tx),
        ),
        axis=-1,
    )


def from_axis_angle(axis: ArrayLike, angle: ArrayLike) -> FloatArray:
    """Rotation by ``angle`` (radians) about the unit ``axis`` (``(..., 3)``)."""
    axis = np.asarray(axis, dtype=np.float64)
    half = 0.5 * np.asarray(angle, dtype=np.float64)[..., None]
    vector = np.sin(half) * axis
    scalar = np.broadcast_to(np.cos(half), vector.shape[:-1] + (1,))
    return np.concatenate([scalar, vector], axis=-1)


def to_axis_angle(q: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Unit axis and angle in ``[0, π]`` of each rotation; identity gets the axis ``x``."""
    q = canonical(q)
    s = np.linalg.norm(q[..., 1:], axis=-1)
    angle = 2.0 * np.arctan2(s, q[..., 0])
    with np.errstate(invalid="ignore", divide="ignore"):
        axis = q[..., 1:] / s[..., None]
    axis = np.where((s > EPS)[..., None], axis, np.array([1.0, 0.0, 0.0]))
    return axis, angle


def angle(q: ArrayLike) -> FloatArray:
    """Rotation angle in ``[0, π]`` (sign of ``q`` does not matter):
    ``2 atan2(|(x, y, z)|, |w|)``."""
    w, x, y, z = _parts(asarray(q))
    return _angle(w, x, y, z)


def _angle(w: np.ndarray, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> FloatArray:
    # |(x, y, z)| summed as np.linalg.norm sums a last axis of three: (x² + y²) + z²
    return 2.0 * np.arctan2(np.sqrt((x * x + y * y) + z * z), np.abs(w))


def angle_between(p: ArrayLike, q: ArrayLike) -> FloatArray:
    """Geodesic angle in ``[0, π]`` of the rotation taking ``p`` to ``q``: :func:`angle` of
    ``p⁻¹ q`` (p unit).

    The product :func:`multiply` ``(conjugate(p), q)`` with the conjugate's signs folded into
    its sums (exact: the same bits), on component rows.
    """
    p, q = np.broadcast_arrays(asarray(p), asarray(q))
    if p.ndim < 2 or p.size <= _ROWS_FROM * 16:
        return _angle_between(p, q)
    # a block of rows at a time: the component copies and products stay a few MB (in cache)
    # instead of several times a large input; the values are elementwise, so the same
    out = np.empty(p.shape[:-1])
    step = max(1, (_ROWS_FROM * 16) // (p.size // p.shape[0]))
    for a in range(0, p.shape[0], step):
        out[a:a + step] = _angle_between(p[a:a + step], q[a:a + step])
    return out


def _angle_between(p: np.ndarray, q: np.ndarray) -> FloatArray:
    pw, px, py, pz = _parts(p)
    qw, qx, qy, qz = _parts(q)
    return _angle(
        ((pw * qw + px * qx) + py * qy) + pz * qz,
        ((pw * qx - px * qw) - py * qz) + pz * qy,
        ((pw * qy + px * qz) - py * qw) - pz * qx,
        ((pw * qz - px * qy) + py * qx) - pz * qw,
    )


def log(q: ArrayLike) -> FloatArray:
    """Rotation vector ``θ û`` (``(..., 3)``, radians) of a unit quaternion, ``|θ| ≤ π``."""
    q = canonical(q)
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    theta = 2.0 * np.arctan2(s, q[..., :1])
    # θ/s → 2 as s → 0 (first-order series), avoiding 0/0 at the identity.
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(s > EPS, theta / s, 2.0)
    return q[..., 1:] * scale


def exp(r: ArrayLike) -> FloatArray:
    """Unit quaternion of the rotation vector ``r`` ((..., 3), radians); inverse of :func:`log`."""
    r = np.asarray(r, dtype=np.float64)
    theta = np.linalg.norm(r, axis=-1, keepdims=True)
    half = 0.5 * theta
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(theta > EPS, np.sin(half) / theta, 0.5)
    return np.concatenate([np.cos(half), r * scale], axis=-1)


def between_vectors(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Shortest-arc rotation taking unit vector ``a`` to unit vector ``b`` (paper eq. 2).

    The axis is ``a × b`` and the angle ``acos(a · b)``; computed in half-angle form
    ``(1 + a·b, a × b)`` normalized, which is exact and stable except for antiparallel
    vectors.  For ``b = -a`` the rotation is 180° about an axis perpendicular to ``a``
    (any such axis is valid; the one closest to ``a × x`` or ``a × y`` is chosen).
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    a, b = np.broadcast_arrays(a, b)
    dot = np.sum(a * b, axis=-1, keepdims=True)
    axis = np.cross(a, b)
    q = np.concatenate([1.0 + dot, axis], axis=-1)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    anti = (n[..., 0] < 1e-9)
    if np.any(anti):
        aa = a[anti]
        x_axis, y_axis = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
        ref = np.where(np.abs(aa[:, :1]) < 0.9, x_axis, y_axis)
        perp = np.cross(aa, ref)
        perp /= np.linalg.norm(perp, axis=-1, keepdims=True)
        q = q.copy()
        q[anti] = np.concatenate([np.zeros((perp.shape[0], 1)), perp], axis=-1)
        n = np.linalg.norm(q, axis=-1, keepdims=True)
    return q / n


def swing_twist(q: ArrayLike, axis: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Split ``q`` into swing and twist about ``axis``: ``q = q_s q_t`` (paper eq. 1–3).

    The twist ``q_t`` is a rotation about ``axis`` (the bone axis v̂) and is applied first; the
    swing ``q_s`` has its rotation axis perpendicular to ``axis`` and takes v̂ to
    ŵ = q v̂ q⁻¹ (eq. 1–2).  ``q_t = q_s⁻¹ q`` (eq. 3).

    Computed by projection: ``q_t ∝ (w, (u·v̂) v̂)``.  Degenerate case: when the swing is
    exactly 180° (``w = 0`` and ``u ⟂ v̂``), the twist is undefined; the identity twist is
    returned and the swing is ``q`` itself, which is still a rotation about an axis
    perpendicular to v̂, so both properties hold.
    """
    q = asarray(q)
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    proj = np.sum(q[..., 1:] * axis, axis=-1, keepdims=True)
    vector = proj * axis
    scalar = np.broadcast_to(q[..., :1], vector.shape[:-1] + (1,))
    twist = np.concatenate([scalar, vector], axis=-1)
    n = np.linalg.norm(twist, axis=-1, keepdims=True)
    degenerate = n < 1e-12
    with np.errstate(invalid="ignore", divide="ignore"):
        twist = np.where(degenerate, IDENTITY, twist / n)
    swing = multiply(q, conjugate(twist))
    return swing, twist


def twist_angle(q: ArrayLike, axis: ArrayLike) -> FloatArray:
    """Signed twist angle in ``(-π, π]`` of ``q`` about ``axis`` (right-hand rule)."""
    q = asarray(q)
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    proj = np.sum(q[..., 1:] * axis, axis=-1)
    a = 2.0 * np.arctan2(proj, q[..., 0])
    # map to (-π, π]; q and -q give the same angle after wrapping
    return np.angle(np.exp(1j * a))


def slerp(p: ArrayLike, q: ArrayLike, t: ArrayLike) -> FloatArray:
    """Spherical linear interpolation from ``p`` (t=0) to ``q`` (t=1) along the short arc."""
    p = asarray(p)
    q = asarray(q)
    t = np.asarray(t, dtype=np.float64)
    dot = np.sum(p * q, axis=-1, keepdims=True)
    q = np.where(dot < 0, -q, q)
    delta = log(multiply(conjugate(p), q))
    return multiply(p, exp(delta * t[..., None]))


def to_xyzw(q: ArrayLike) -> FloatArray:
    """Reorder scalar-first to scalar-last (for scipy and file formats, at the edges only)."""
    q = asarray(q)
    return q[..., [1, 2, 3, 0]]


def from_xyzw(q: ArrayLike) -> FloatArray:
    """Reorder scalar-last to scalar-first (for scipy and file formats, at the edges only)."""
    q = asarray(q)
    return q[..., [3, 0, 1, 2]]


def to_matrix(q: ArrayLike) -> FloatArray:
    """Rotation matrices ``(..., 3, 3)`` of unit quaternions."""
    q = asarray(q)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def from_matrix(m: ArrayLike) -> FloatArray:
    """Unit quaternions (``w >= 0``) of rotation matrices ``(..., 3, 3)``."""
    from scipy.spatial.transform import Rotation

    m = np.asarray(m, dtype=np.float64)
    flat = Rotation.from_matrix(m.reshape(-1, 3, 3)).as_quat(scalar_first=True)
    return canonical(flat.reshape(m.shape[:-2] + (4,)))


def is_missing(q: ArrayLike) -> NDArray[np.bool_]:
    """Missing samples: any NaN component, or an all-zero quaternion.

    Component by component: numpy's any/all over a last axis of four are several times
    slower than four elementwise steps, and this runs on every (T, S, 4) array read.
    """
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    nan = np.isnan(w) | np.isnan(x) | np.isnan(y) | np.isnan(z)
    return nan | ((w == 0.0) & (x == 0.0) & (y == 0.0) & (z == 0.0))
