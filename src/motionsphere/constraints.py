"""KCA/KUA regions on the Motion-sphere, subject profiles (TOML) and violation detection.

The *kinematically constrained area* (KCA) of a segment is the set of bone directions ŵ it may
take in its parent's frame (paper §III–IV, Figs. 1, 2, 4, 5); the rest of its
Motion-sphere is the *unconstrained area* (KUA), where a human joint cannot go.  A region is
an object with vectorized methods on unit directions ``w`` of shape ``(..., 3)`` in the parent
frame (``sphere.direction(local, skeleton, name)``):

``contains(w)``
    bool array, True in the KCA (points within 1e-9 rad of the border count as inside).
``distance_deg(w)``
    angular distance in degrees to the region, 0 inside.
``nearest(w)``
    the closest point of the region (``w`` itself inside), used by the ROM clamp.
``boundary(n)``
    list of ``(N, 3)`` polylines of the border, for drawing.

Three kinds, all editable by an analyst (the paper: "Motion-sphere provides controls to modify
KCAs and KUAs"), parametrized in the sphere's map coordinates — latitude/longitude of
:func:`motionsphere.sphere.latitude_longitude` with the rows ``front, left, up`` of
:meth:`Skeleton.sphere_basis` (Front = lon 0°, Left = lon +90°, up = lat +90°; a resting limb is
at the south pole):

* :class:`CapRegion` — a union of :class:`SphericalCap` (ball joints: hips, shoulders).
* :class:`HingeBand` — flexion φ = atan2(ŵ·n̂, ŵ·d0) within a range and lateral swing
  β = asin(ŵ·ĥ) within a tolerance, in the hinge frame ``(d0, ĥ, n̂)`` of
  :meth:`Skeleton.hinge_frame` (knees behind the upper leg, elbows in front of the upper arm).
* :class:`PolygonRegion` — a spherical polygon with vertices in latitude/longitude and
  great-circle edges.

Distances and nearest points are exact for all three (closest point of the region's border when
outside, a minimum over the border's arcs computed in closed form).

A :class:`ConstraintSet` maps segment names to :class:`SegmentConstraint` (a region plus an
optional twist range, e.g. forearm pronation/supination ±90°).  :func:`default_constraints`
builds the human defaults, :func:`load_profile` a subject's overrides from TOML
(``docs/profiles.md``), :func:`violations` the per-frame report and :func:`clamp_to_region`
the optional ROM clamp of ``edit --clamp-rom`` (off by default: the paper edits, it does not
clip).
"""

from __future__ import annotations

import math
import os
import re
import tomllib
from abc import ABC, abstractmethod
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from . import quaternion as qt
from .errors import InputError
from .motion import Motion
from .skeleton import DEFAULT_HEIGHT, JointKind, Skeleton, totalcapture_skeleton
from .sphere import component_rows, flexion_frame, twist_about_rest

__all__ = [
    "Region",
    "SphericalCap",
    "CapRegion",
    "HingeBand",
    "PolygonRegion",
    "SegmentConstraint",
    "ConstraintSet",
    "SegmentViolations",
    "Profile",
    "DEFAULT_LATERAL_TOLERANCE_DEG",
    "HIP_CAPS_RIGHT",
    "SHOULDER_CAPS_RIGHT",
    "sphere_point",
    "default_constraints",
    "violations",
    "clamp_to_region",
    "load_profile",
    "parse_profile",
]

#: Sphere basis (rows front, left, up) of a segment whose parent rests with the identity
#: orientation — the pelvis and chest of the built-in skeleton (world: +z front, +x left, +y up).
WORLD_BASIS = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])

#: Points this close to a border (radians) count as inside, so ``nearest`` lands inside.
BORDER_TOL = 1e-9

#: Default lateral tolerance of knee and elbow bands, degrees.  A true hinge has none; a few
#: degrees absorb the varus–valgus laxity of a real knee and the calibration error a good
#: capture still has (the optical truth of a real level walk shows knee lateral swing p95 ≈ 7°;
#: sensor data median 1.5–3°).  Equal to the edit's near-extension laxity
#: (:data:`motionsphere.edit.DEFAULT_LAXITY`), so an edited frame lies in the KCA.
DEFAULT_LATERAL_TOLERANCE_DEG = 7.0


# ----------------------------------------------------------------------------- helpers
def _unit(v: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between unit vectors, radians; atan2 form is accurate near 0 and π."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))


def _angle_xyz(
    ax: np.ndarray, ay: np.ndarray, az: np.ndarray, bx: Any, by: Any, bz: Any
) -> np.ndarray:
    """:func:`_angle` from components, bit-identical to it and several times cheaper.

    Same operations in the same order as ``np.cross`` (``a1 b2 − a2 b1``, …), ``np.linalg.norm``
    and ``np.sum`` over a last axis of 3 (``(s0 + s1) + s2``), without the (N, 3) temporaries.
    The equality matters: these angles decide inside/outside at the 1e-9 border.
    """
    cx = ay * bz - az * by
    cy = az * bx - ax * bz
    cz = ax * by - ay * bx
    return np.arctan2(np.sqrt((cx * cx + cy * cy) + cz * cz), (ax * bx + ay * by) + az * bz)


def _min_as_argmin(dists: Sequence[np.ndarray]) -> np.ndarray:
    """``d[argmin(where(isnan(d), inf, d))]`` over the candidates, without stacking them.

    ``fmin`` gives the smallest non-NaN value; where that is not finite, argmin's choice is the
    first candidate (all are inf or NaN there), so that one is returned, as argmin would.
    """
    m = dists[0]
    for d in dists[1:]:
        m = np.fmin(m, d)
    return np.where(m < np.inf, m, dists[0])


def _directions(w: Any) -> np.ndarray:
    w = np.asarray(w, dtype=np.float64)
    if w.shape[-1:] != (3,):
        raise ValueError(f"directions need a last axis of length 3, got shape {w.shape}")
    return _unit(w)


def _keep_nan(w: np.ndarray, out: np.ndarray) -> np.ndarray:
    """NaN rows of ``w`` stay NaN (a missing sample is never invented)."""
    return np.where(np.isnan(w).any(axis=-1, keepdims=True), np.nan, out)


def _any_perpendicular(c: np.ndarray) -> np.ndarray:
    """A unit vector ⟂ each row of ``c`` (``(..., 3)``)."""
    ref = np.where(np.abs(c[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    return _unit(np.cross(c, ref))


def _check_basis(basis: Any) -> np.ndarray:
    b = WORLD_BASIS.copy() if basis is None else np.array(basis, dtype=np.float64)
    if b.shape != (3, 3) or not np.allclose(b @ b.T, np.eye(3), atol=1e-6):
        raise ValueError("basis must be 3 orthonormal rows (front, left, up)")
    return b


def sphere_point(lat_deg: Any, lon_deg: Any, basis: Any = None) -> np.ndarray:
    """Unit direction at latitude/longitude (degrees) of a sphere with rows ``front, left, up``.

    Inverse of :func:`motionsphere.sphere.latitude_longitude`:
    ``ŵ = cos lat (cos lon · front + sin lon · left) + sin lat · up``.
    """
    b = _check_basis(basis)
    lat = np.deg2rad(np.asarray(lat_deg, dtype=np.float64))[..., None]
    lon = np.deg2rad(np.asarray(lon_deg, dtype=np.float64))[..., None]
    return np.cos(lat) * (np.cos(lon) * b[0] + np.sin(lon) * b[1]) + np.sin(lat) * b[2]


def _arc_nearest(
    p: np.ndarray, a: np.ndarray, b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Closest point of the minor great-circle arc a→b to ``p``, and its angle.

    Shapes broadcast: ``p`` (..., 1, 3) against arcs ``a``, ``b`` (E, 3) gives (..., E).
    The foot of ``p`` on the arc's great circle is the answer if it lies between ``a`` and
    ``b``; otherwise the nearer end point is (the angle to points of a great circle grows
    monotonically away from the foot).
    """
    m = _unit(np.cross(a, b))
    pm = np.sum(p * m, axis=-1, keepdims=True)
    foot = p - pm * m
    fn = np.linalg.norm(foot, axis=-1, keepdims=True)
    # p at a pole of the great circle: every point of the circle is 90° away; take a.
    foot = np.where(fn > 1e-12, foot / np.where(fn > 1e-12, fn, 1.0), a)
    on_arc = (np.sum(np.cross(a, foot) * m, axis=-1) >= 0) & (
        np.sum(np.cross(foot, b) * m, axis=-1) >= 0
    )
    da, db, df = _angle(p, a), _angle(p, b), _angle(p, foot)
    end = np.where((da <= db)[..., None], a, b)
    point = np.where(on_arc[..., None], foot, end)
    dist = np.where(on_arc, df, np.minimum(da, db))
    return point, dist


# ----------------------------------------------------------------------------- regions
class Region(ABC):
    """A KCA on a segment's Motion-sphere (directions in the parent frame).

    Every method is vectorized over leading axes of ``w`` (``(..., 3)``, unit vectors).
    NaN directions give ``contains`` False, ``distance_deg`` NaN and ``nearest`` NaN.
    """

    @abstractmethod
    def contains(self, w: Any) -> np.ndarray:
        """Bool array (...,): ŵ in the KCA (border within 1e-9 rad included)."""

    @abstractmethod
    def distance_deg(self, w: Any) -> np.ndarray:
        """Angular distance (degrees) from ŵ to the region; 0 inside."""

    @abstractmethod
    def nearest(self, w: Any) -> np.ndarray:
        """Closest point of the region to each ŵ, ``(..., 3)``; ŵ itself where inside."""

    @abstractmethod
    def boundary(self, n: int = 256) -> list[np.ndarray]:
        """Border as a list of ``(N, 3)`` polylines in the parent frame (about ``n`` points)."""

    def _inside_and_distance(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(contains(w), distance_deg(w))``, for :func:`violations`.

        The built-in regions compute both in one pass, with results bit-identical to the two
        public calls; a subclass that overrides either public method gets this generic form.
        """
        return self.contains(w), self.distance_deg(w)

    def _overrides_public(self, cls: type) -> bool:
        """A subclass of ``cls`` changed ``contains`` or ``distance_deg``: no fused pass."""
        t = type(self)
        return t.contains is not cls.contains or t.distance_deg is not cls.distance_deg  # type: ignore[attr-defined]

    def mirrored(self) -> Region:
        """The region reflected left ↔ right (longitude → −longitude)."""
        raise NotImplementedError(f"{type(self).__name__} cannot be mirrored by longitude")


@dataclass(frozen=True)
class SphericalCap:
    """All directions within ``radius_deg`` of the centre (``lat_deg``, ``lon_deg``), degrees."""

    lat_deg: float
    lon_deg: float
    radius_deg: float

    def __post_init__(self) -> None:
        for name in ("lat_deg", "lon_deg", "radius_deg"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
                raise TypeError(f"{name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
        if not -90.0 <= self.lat_deg <= 90.0:
            raise ValueError(f"lat_deg must be in [-90, 90], got {self.lat_deg}")
        if not 0.0 < self.radius_deg <= 180.0:
            raise ValueError(f"radius_deg must be in (0, 180], got {self.radius_deg}")

    def center(self, basis: Any = None) -> np.ndarray:
        """Unit centre direction in the parent frame."""
        return sphere_point(self.lat_deg, self.lon_deg, basis)

    def mirrored(self) -> SphericalCap:
        return SphericalCap(self.lat_deg, -self.lon_deg, self.radius_deg)


class CapRegion(Region):
    """Union of spherical caps: the KCA of a ball joint (paper Figs. 2, 4, 5).

    ŵ is inside when ``∠(ŵ, c_k) ≤ r_k`` for some cap k; the distance to a union is the
    smallest distance to a member, ``min_k max(0, ∠(ŵ, c_k) − r_k)``, exact; the nearest point
    lies on the great circle from the nearest cap's centre through ŵ, at ``r_k`` from the centre.

    Parameters
    ----------
    caps : :class:`SphericalCap` or ``(lat_deg, lon_deg, radius_deg)`` triples (at least one).
    basis : rows ``front, left, up`` of the sphere in the parent frame
        (:meth:`Skeleton.sphere_basis`); default :data:`WORLD_BASIS`, right for segments under
        the pelvis and chest of the built-in skeleton.
    """

    def __init__(self, caps: Iterable[SphericalCap | Sequence[float]], basis: Any = None):
        self.caps: tuple[SphericalCap, ...] = tuple(
            c if isinstance(c, SphericalCap) else SphericalCap(*(float(x) for x in c))
            for c in caps
        )
        if not self.caps:
            raise ValueError("a CapRegion needs at least one cap")
        self.basis = _check_basis(basis)
        self._centers = np.stack([c.center(self.basis) for c in self.caps])
        self._radii = np.deg2rad([c.radius_deg for c in self.caps])

    @classmethod
    def for_segment(
        cls, skeleton: Skeleton, name: str, caps: Iterable[SphericalCap | Sequence[float]]
    ) -> CapRegion:
        """Caps in the map coordinates of segment ``name``'s Motion-sphere."""
        return cls(caps, basis=skeleton.sphere_basis(name))

    def _gaps(self, w: np.ndarray) -> np.ndarray:
        """(..., K) angle to each cap's border, negative inside."""
        return _angle(w[..., None, :], self._centers) - self._radii

    def contains(self, w: Any) -> np.ndarray:
        gaps = self._gaps(_directions(w))
        return np.any(gaps <= BORDER_TOL, axis=-1)

    def distance_deg(self, w: Any) -> np.ndarray:
        gap = np.min(self._gaps(_directions(w)), axis=-1)
        return np.rad2deg(np.where(gap <= BORDER_TOL, 0.0, gap))

    def _inside_and_distance(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._overrides_public(CapRegion):
            return super()._inside_and_distance(w)
        # contains and distance_deg both take the gaps of the same normalized ŵ: once here,
        # per cap on contiguous components (the values _gaps gives, bit for bit).
        wx, wy, wz = np.ascontiguousarray(np.moveaxis(_directions(w), -1, 0))
        inside = None
        gap = None
        for (cx, cy, cz), r in zip(self._centers, self._radii, strict=True):
            g = _angle_xyz(wx, wy, wz, cx, cy, cz) - r
            inside = g <= BORDER_TOL if inside is None else inside | (g <= BORDER_TOL)
            gap = g if gap is None else np.minimum(gap, g)  # NaN propagates, like np.min
        return inside, np.rad2deg(np.where(gap <= BORDER_TOL, 0.0, gap))

    def nearest(self, w: Any) -> np.ndarray:
        raw = np.asarray(w, dtype=np.float64)
        w = _directions(raw)
        gaps = self._gaps(w)
        k = np.argmin(np.where(np.isnan(gaps), np.inf, gaps), axis=-1)
        c, r = self._centers[k], self._radii[k]
        t = w - np.sum(w * c, axis=-1, keepdims=True) * c
        tn = np.linalg.norm(t, axis=-1, keepdims=True)
        # ŵ = −c: every border point is equally near; any perpendicular will do.
        t = np.where(tn > 1e-12, t / np.where(tn > 1e-12, tn, 1.0), _any_perpendicular(c))
        border = np.cos(r)[..., None] * c + np.sin(r)[..., None] * t
        inside = np.min(gaps, axis=-1) <= 0.0
        return _keep_nan(w, np.where(inside[..., None], raw, border))

    def boundary(self, n: int = 256) -> list[np.ndarray]:
        """Parts of each cap's circle not inside another cap (the union's outline)."""
        lines: list[np.ndarray] = []
        per_cap = max(16, n // len(self.caps))
        t = np.linspace(0.0, 2.0 * np.pi, per_cap, endpoint=False)
        for k, (c, r) in enumerate(zip(self._centers, self._radii, strict=True)):
            e1 = _any_perpendicular(c)
            e2 = np.cross(c, e1)
            pts = np.cos(r) * c + np.sin(r) * (np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2)
            others = np.delete(np.arange(len(self.caps)), k)
            if others.size:
                g = _angle(pts[:, None, :], self._centers[others]) - self._radii[others]
                keep = ~np.any(g < -1e-9, axis=-1)
            else:
                keep = np.ones(per_cap, dtype=bool)
            lines.extend(_runs(pts, keep, closed=True))
        return lines

    def mirrored(self) -> CapRegion:
        return CapRegion([c.mirrored() for c in self.caps], basis=self.basis)

    def with_caps(self, caps: Iterable[SphericalCap | Sequence[float]]) -> CapRegion:
        """A copy with further caps added (same sphere basis)."""
        return CapRegion([*self.caps, *caps], basis=self.basis)

    def __repr__(self) -> str:
        inner = ", ".join(f"({c.lat_deg:g}, {c.lon_deg:g}, {c.radius_deg:g})" for c in self.caps)
        return f"CapRegion([{inner}])"


def _runs(points: np.ndarray, keep: np.ndarray, closed: bool) -> list[np.ndarray]:
    """Split a sampled closed curve into the polylines where ``keep`` holds."""
    if np.all(keep):
        return [np.vstack([points, points[:1]])] if closed else [points]
    if not np.any(keep):
        return []
    # Start right after a dropped sample so a run never wraps around the array end.
    start = int(np.flatnonzero(~keep)[0]) + 1
    order = np.roll(np.arange(len(points)), -start)
    pts, kp = points[order], keep[order]
    out = []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], kp.astype(int), [0]])))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        if b - a >= 2:
            out.append(pts[a:b])
    return out


class HingeBand(Region):
    """The band a hinge child may move in: flexion in range, small lateral swing (Fig. 2b, e).

    In the hinge frame ``(d0, ĥ, n̂)`` (parent frame, :meth:`Skeleton.hinge_frame`), with
    ``x = ŵ·d0, y = ŵ·n̂, z = ŵ·ĥ``: flexion ``φ = atan2(y, x)`` and lateral swing
    ``β = asin(z)`` (docs/mathematics.md).  The KCA is ``φ ∈ [φ_min, φ_max]`` and
    ``|β − c| ≤ tol``: a "rectangle" in the coordinates that have ĥ as pole, bounded by two
    small circles ``β = c ± tol`` and two meridian arcs ``φ = φ_min``, ``φ = φ_max``.  The
    centre c is the lateral swing of the person's own straight limb (``Segment.lateral_zero``,
    0 by default), about which the edit keeps its laxity, so a straight limb the edit keeps is
    inside.  Outside, the distance is the minimum over these four arcs, each in closed form
    (exact, not an approximation): to a small circle at the same φ, ``|β − c| − tol``; to a
    meridian, the maximum of ``cos β_p cos(φ_p − φ_e) cos β + sin β_p sin β`` over
    ``β ∈ [c − tol, c + tol]``.

    Parameters
    ----------
    flexion_deg : ``(φ_min, φ_max)`` degrees, ``φ_min < φ_max``, span below 360°.
    lateral_tolerance_deg : ``tol`` degrees, in [0, 90).
    lateral_centre_deg : ``c`` degrees, ``|c| + tol < 90``.
    skeleton, name : build the hinge frame from ``skeleton.hinge_frame(name)``; or
    frame : ``(d0, ĥ, n̂)`` given directly (orthonormal, parent frame).
    """

    def __init__(
        self,
        flexion_deg: Sequence[float] = (0.0, 150.0),
        lateral_tolerance_deg: float = DEFAULT_LATERAL_TOLERANCE_DEG,
        *,
        skeleton: Skeleton | None = None,
        name: str | None = None,
        frame: Sequence[Any] | None = None,
        lateral_centre_deg: float = 0.0,
    ) -> None:
        lo, hi = (float(x) for x in flexion_deg)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi and hi - lo < 360.0):
            raise ValueError(f"flexion range must satisfy min < max < min + 360, got {lo, hi}")
        tol = float(lateral_tolerance_deg)
        if not 0.0 <= tol < 90.0:
            raise ValueError(f"lateral tolerance must be in [0, 90) degrees, got {tol}")
        mid = float(lateral_centre_deg)
        if not abs(mid) + tol < 90.0:
            raise ValueError(f"lateral centre ± tolerance must lie within ±90°, got {mid}")
        if frame is None:
            if skeleton is None or name is None:
                raise TypeError(
                    "HingeBand needs its hinge frame: pass skeleton= and name= "
                    "(or frame=(d0, h, n)); see HingeBand.for_segment"
                )
            frame = skeleton.hinge_frame(name)
        d0, h, n = (np.asarray(v, dtype=np.float64) for v in frame)
        m = np.stack([d0, h, n])
        if not np.allclose(m @ m.T, np.eye(3), atol=1e-6):
            raise ValueError("hinge frame (d0, h, n) must be orthonormal")
        self.flexion_deg = (lo, hi)
        self.lateral_tolerance_deg = tol
        self.d0, self.hinge, self.normal = d0, h, n
        self._lo, self._span = np.deg2rad(lo), np.deg2rad(hi - lo)
        self._tol = np.deg2rad(tol)
        self.lateral_centre_deg, self._mid = mid, np.deg2rad(mid)

    @classmethod
    def for_segment(
        cls,
        skeleton: Skeleton,
        name: str,
        flexion_deg: Sequence[float] | None = None,
        lateral_tolerance_deg: float = DEFAULT_LATERAL_TOLERANCE_DEG,
    ) -> HingeBand:
        """Band of hinge segment ``name``: the segment's own flexion range (by default) and
        lateral zero (``Segment.lateral_zero`` as centre, 0 where unset)."""
        if flexion_deg is None:
            flexion_deg = tuple(np.rad2deg(skeleton[name].flexion_range))
        mid = float(np.rad2deg(skeleton[name].lateral_zero or 0.0))
        return cls(flexion_deg, lateral_tolerance_deg, skeleton=skeleton, name=name,
                   lateral_centre_deg=mid)

    # coordinates ------------------------------------------------------------
    def angles(self, w: Any) -> tuple[np.ndarray, np.ndarray]:
        """Flexion φ and lateral swing β (radians) of directions ŵ in this hinge frame."""
        return self._unit_angles(_directions(w))

    def _unit_angles(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`angles` of already normalized ``w``."""
        phi = np.arctan2(w @ self.normal, w @ self.d0)
        beta = np.arcsin(np.clip(w @ self.hinge, -1.0, 1.0))
        return phi, beta

    def _inside_angles(self, phi: np.ndarray, beta: np.ndarray) -> np.ndarray:
        """:meth:`contains` from the angles."""
        return (np.abs(beta - self._mid) <= self._tol + BORDER_TOL) & self._in_flexion(
            phi, BORDER_TOL)

    def _point(self, phi: np.ndarray, beta: np.ndarray) -> np.ndarray:
        cb = np.cos(beta)[..., None]
        return cb * (
            np.cos(phi)[..., None] * self.d0 + np.sin(phi)[..., None] * self.normal
        ) + np.sin(beta)[..., None] * self.hinge

    def _in_flexion(self, phi: np.ndarray, tol: float = 0.0) -> np.ndarray:
        rel = np.mod(phi - self._lo + tol, 2.0 * np.pi) - tol  # in [-tol, 2π - tol)
        return (rel >= -tol) & (rel <= self._span + tol)

    def contains(self, w: Any) -> np.ndarray:
        return self._inside_angles(*self.angles(w))

    def _distance(self, w: np.ndarray, phi: np.ndarray, beta: np.ndarray) -> np.ndarray:
        """The distance of :meth:`_nearest_and_distance` (same values, bit for bit).

        ``phi``, ``beta`` are the angles of ``_directions(w)``; only the two meridian arcs need
        their closest point (for the angle to it), built per component.
        """
        in_range = self._in_flexion(phi)
        dists = [np.where(in_range, np.abs(beta - (self._mid + sign * self._tol)), np.inf)
                 for sign in (1.0, -1.0)]
        cos_beta, sin_beta = np.cos(beta), np.sin(beta)
        wx, wy, wz = np.ascontiguousarray(np.moveaxis(w, -1, 0))
        for phi_e in (self._lo, self._lo + self._span):
            best = np.clip(
                np.arctan2(sin_beta, cos_beta * np.cos(phi - phi_e)), self._mid - self._tol,
                self._mid + self._tol)
            # _point(φ_e, best): the meridian's own direction is one constant vector.
            merid = np.cos(phi_e) * self.d0 + np.sin(phi_e) * self.normal
            cb, sb = np.cos(best), np.sin(best)
            px, py, pz = (cb * merid[j] + sb * self.hinge[j] for j in range(3))
            dists.append(_angle_xyz(wx, wy, wz, px, py, pz))
        return _min_as_argmin(dists)

    def _inside_and_distance(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._overrides_public(HingeBand):
            return super()._inside_and_distance(w)
        w1 = _directions(w)
        phi, beta = self._unit_angles(w1)
        inside = self._inside_angles(phi, beta)
        # distance_deg(w) normalizes once more (w1 → w2) before taking the angles, for both
        # its distance and its inside test; reuse the first angles where that changed nothing.
        w2 = _unit(w1)
        if np.array_equal(w1, w2):
            phi2, beta2, inside2 = phi, beta, inside
        else:
            phi2, beta2 = self._unit_angles(w2)
            inside2 = self._inside_angles(phi2, beta2)
        # The distance is only reported outside; its arithmetic is elementwise (no BLAS), so
        # on those rows alone it gives the same bits as on all of them.
        out = ~inside2
        dist = np.zeros(inside2.shape)
        dist[out] = np.rad2deg(self._distance(w1[out], phi2[out], beta2[out]))
        return inside, dist

    def _nearest_and_distance(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        phi, beta = self.angles(w)
        cands, dists = [], []
        # Small circles β = ±tol, reachable at the same φ only when φ is in range.
        in_range = self._in_flexion(phi)
        for sign in (1.0, -1.0):
            edge = self._mid + sign * self._tol
            cands.append(self._point(phi, np.full_like(beta, edge)))
            dists.append(np.where(in_range, np.abs(beta - edge), np.inf))
        # Meridian arcs φ = φ_e, |β| ≤ tol: maximize A cos β + B sin β on the interval.
        for phi_e in (self._lo, self._lo + self._span):
            a = np.cos(beta) * np.cos(phi - phi_e)
            b = np.sin(beta)
            best = np.clip(np.arctan2(b, a), self._mid - self._tol, self._mid + self._tol)
            pt = self._point(np.full_like(phi, phi_e), best)
            cands.append(pt)
            dists.append(_angle(w, pt))
        dist = np.stack(dists, axis=-1)
        k = np.argmin(np.where(np.isnan(dist), np.inf, dist), axis=-1)
        point = np.take_along_axis(np.stack(cands, axis=-2), k[..., None, None], axis=-2)[..., 0, :]
        d = np.take_along_axis(dist, k[..., None], axis=-1)[..., 0]
        return point, d

    def distance_deg(self, w: Any) -> np.ndarray:
        w = _directions(w)
        _, d = self._nearest_and_distance(w)
        inside = self.contains(w)
        return np.where(inside, 0.0, np.rad2deg(d))

    def nearest(self, w: Any) -> np.ndarray:
        raw = np.asarray(w, dtype=np.float64)
        w = _directions(raw)
        point, _ = self._nearest_and_distance(w)
        return _keep_nan(w, np.where(self.contains(w)[..., None], raw, point))

    def boundary(self, n: int = 256) -> list[np.ndarray]:
        """One closed loop: β = c + tol from φ_min to φ_max, the φ_max meridian, back along
        c − tol."""
        m = max(8, n // 2 - 8)
        phi = self._lo + np.linspace(0.0, self._span, m)
        hi, lo = self._mid + self._tol, self._mid - self._tol
        beta = np.linspace(hi, lo, 8)[1:-1]
        top = self._point(phi, np.full(m, hi))
        right = self._point(np.full(beta.size, phi[-1]), beta)
        bottom = self._point(phi[::-1], np.full(m, lo))
        left = self._point(np.full(beta.size, phi[0]), beta[::-1])
        return [np.vstack([top, right, bottom, left, top[:1]])]

    def __repr__(self) -> str:
        lo, hi = self.flexion_deg
        tol = self.lateral_tolerance_deg
        mid = f", lateral_centre_deg={self.lateral_centre_deg:g}" if self._mid else ""
        return f"HingeBand(flexion_deg=({lo:g}, {hi:g}), lateral_tolerance_deg={tol:g}{mid})"


class PolygonRegion(Region):
    """A spherical polygon: vertices in latitude/longitude (degrees), great-circle edges.

    Inside is decided by the winding number of the border around ŵ (sum of the signed angles
    the edges subtend at ŵ, seen in its tangent plane): for a polygon inside an open hemisphere
    (required, checked: every vertex within 90° of the vertex mean ĉ), ŵ is inside iff the
    winding number is non-zero and ŵ·ĉ > 0 (the antipode of an inside point winds too).
    Vertex order (clockwise or not) does not matter.  The distance outside is the minimum over
    the edges of the exact point–arc distance.  For regions larger than a hemisphere use a
    :class:`CapRegion`.
    """

    def __init__(self, vertices_deg: Iterable[Sequence[float]], basis: Any = None) -> None:
        verts = [tuple(float(x) for x in v) for v in vertices_deg]
        if len(verts) < 3 or any(len(v) != 2 for v in verts):
            raise ValueError("a polygon needs at least 3 (lat_deg, lon_deg) vertices")
        lat, lon = np.array(verts).T
        if np.any(~np.isfinite(lat)) or np.any(np.abs(lat) > 90.0) or np.any(~np.isfinite(lon)):
            raise ValueError("polygon latitudes must be in [-90, 90] and longitudes finite")
        self.vertices_deg: tuple[tuple[float, float], ...] = tuple(verts)  # type: ignore[assignment]
        self.basis = _check_basis(basis)
        self._v = sphere_point(lat, lon, self.basis)
        self._a, self._b = self._v, np.roll(self._v, -1, axis=0)
        if np.any(np.linalg.norm(np.cross(self._a, self._b), axis=-1) < 1e-9):
            raise ValueError("consecutive polygon vertices must differ and not be antipodal")
        mean = self._v.mean(axis=0)
        if np.linalg.norm(mean) < 1e-6 or np.any(self._v @ _unit(mean) <= 1e-6):
            raise ValueError("polygon must lie within an open hemisphere")
        self._c = _unit(mean)

    @classmethod
    def for_segment(
        cls, skeleton: Skeleton, name: str, vertices_deg: Iterable[Sequence[float]]
    ) -> PolygonRegion:
        return cls(vertices_deg, basis=skeleton.sphere_basis(name))

    def _winding(self, w: np.ndarray) -> np.ndarray:
        p = w[..., None, :]
        ta = self._a - np.sum(self._a * p, axis=-1, keepdims=True) * p
        tb = self._b - np.sum(self._b * p, axis=-1, keepdims=True) * p
        ang = np.arctan2(np.sum(np.cross(ta, tb) * p, axis=-1), np.sum(ta * tb, axis=-1))
        return np.rint(np.sum(ang, axis=-1) / (2.0 * np.pi))

    def _edges(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        points, dist = _arc_nearest(w[..., None, :], self._a, self._b)
        k = np.argmin(np.where(np.isnan(dist), np.inf, dist), axis=-1)
        point = np.take_along_axis(points, k[..., None, None], axis=-2)[..., 0, :]
        return point, np.take_along_axis(dist, k[..., None], axis=-1)[..., 0]

    def contains(self, w: Any) -> np.ndarray:
        w = _directions(w)
        inside = (self._winding(w) != 0) & (w @ self._c > 0)
        _, d = self._edges(w)
        return inside | (d <= BORDER_TOL)

    def distance_deg(self, w: Any) -> np.ndarray:
        w = _directions(w)
        _, d = self._edges(w)
        return np.where(self.contains(w), 0.0, np.rad2deg(d))

    def _inside_and_distance(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._overrides_public(PolygonRegion):
            return super()._inside_and_distance(w)
        w1 = _directions(w)
        wound = (self._winding(w1) != 0) & (w1 @ self._c > 0)
        # The edge distances (the costly part) matter only where the winding says outside;
        # they are computed row by row (last-axis sums, per-row argmin), so a subset gives
        # the same bits.
        d = np.full(wound.shape, np.nan)
        d[~wound] = self._edges(w1[~wound])[1]
        inside = wound | (d <= BORDER_TOL)
        # distance_deg's own inside test sees w normalized twice; the same unless that moved it.
        if np.array_equal(w1, _unit(w1)):
            inside2 = inside
        else:
            inside2 = self.contains(w1)
            need = ~inside2 & wound  # outside after all, but its distance was skipped
            d[need] = self._edges(w1[need])[1]
        return inside, np.where(inside2, 0.0, np.rad2deg(d))

    def nearest(self, w: Any) -> np.ndarray:
        raw = np.asarray(w, dtype=np.float64)
        w = _directions(raw)
        point, _ = self._edges(w)
        return _keep_nan(w, np.where(self.contains(w)[..., None], raw, point))

    def boundary(self, n: int = 256) -> list[np.ndarray]:
        per = max(4, n // len(self._a))
        t = np.linspace(0.0, 1.0, per, endpoint=False)[:, None]
        pieces = []
        for a, b in zip(self._a, self._b, strict=True):
            omega = _angle(a, b)
            pieces.append((np.sin((1 - t) * omega) * a + np.sin(t * omega) * b) / np.sin(omega))
        loop = np.vstack(pieces)
        return [np.vstack([loop, loop[:1]])]

    def mirrored(self) -> PolygonRegion:
        return PolygonRegion([(la, -lo) for la, lo in self.vertices_deg], basis=self.basis)

    def __repr__(self) -> str:
        return f"PolygonRegion({list(self.vertices_deg)!r})"


# ------------------------------------------------------------------------ constraint sets
@dataclass(frozen=True)
class SegmentConstraint:
    """The constraint of one segment: a KCA region and an optional twist range.

    ``region`` None means every direction is allowed (only the twist is limited).
    ``twist_range_deg`` limits τ of :func:`motionsphere.sphere.twist_about_rest` (the twist
    left after the shortest swing from the rest direction; for an elbow the forearm's
    pronation/supination), ``(lo, hi)`` degrees, or None for no limit.
    """

    region: Region | None
    twist_range_deg: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.twist_range_deg is not None:
            lo, hi = (float(x) for x in self.twist_range_deg)
            if not -180.0 <= lo <= hi <= 180.0:
                raise ValueError(f"twist range must satisfy -180 <= lo <= hi <= 180, got {lo, hi}")
            object.__setattr__(self, "twist_range_deg", (lo, hi))


class ConstraintSet(dict[str, SegmentConstraint]):
    """Mapping segment name → :class:`SegmentConstraint` (canonical names)."""

    def copy(self) -> ConstraintSet:  # keep the type
        return ConstraintSet(self)

    def __repr__(self) -> str:
        return f"ConstraintSet({dict.__repr__(self)})"


# Default ROM of the ball joints, as caps on the right side's sphere (degrees; lat −90 is the
# resting limb, lon 0 front, lon +90 the subject's left = the body's midline for the right
# side, lon −90 the right = outside).  The left side mirrors them (lon → −lon).  Measured ROM
# of the union along the four cardinal planes (tests/test_constraints.py checks it):
#
#   hip:      flexion 120°, extension 25°, abduction 45°, adduction 25°
#   shoulder: flexion 180°, extension 50°, abduction 180°, adduction 30° (coronal) and
#             50° across the front at shoulder height (horizontal adduction)
#
# (textbook active ROM, e.g. AAOS: hip flexion 120, extension 20–30, abduction 45, adduction
# 25–30; shoulder flexion 180, extension 50–60, abduction 180, cross-body adduction 30–45).
# Wide forward and outward, little backward and inward, like the paper's Figs. 2, 4, 5.
HIP_CAPS_RIGHT: tuple[SphericalCap, ...] = (
    SphericalCap(-90.0, 0.0, 25.0),  # around the rest pose: extension, adduction
    SphericalCap(-50.0, -25.0, 40.0),  # forward and outward, low
    SphericalCap(-8.0, -12.0, 40.0),  # flexion up to lat +30 at the front
    SphericalCap(-60.0, -90.0, 15.0),  # abduction (outside) to lat -45
)
SHOULDER_CAPS_RIGHT: tuple[SphericalCap, ...] = (
    SphericalCap(0.0, -40.0, 90.0),  # hemisphere front/outside: flexion, abduction to 180
    SphericalCap(-90.0, 0.0, 30.0),  # around the rest pose (the hemisphere's border)
    SphericalCap(-65.0, 180.0, 25.0),  # extension behind the body to lat -40
    SphericalCap(-30.0, 40.0, 28.0),  # adduction across the front of the body
)


def _side(name: str) -> str | None:
    if name.startswith("right_"):
        return "right"
    if name.startswith("left_"):
        return "left"
    return None


def default_constraints(
    skeleton: Skeleton | None = None,
    lateral_tolerance_deg: float = DEFAULT_LATERAL_TOLERANCE_DEG,
) -> ConstraintSet:
    """Human default KCAs for a skeleton (built-in TotalCapture skeleton if None).

    * Hinge children (knees: ``HINGE``, elbows: ``HINGE_TWIST``): :class:`HingeBand` with the
      segment's ``flexion_range`` (0–150°) and ±``lateral_tolerance_deg``; elbows also the
      segment's ``twist_range`` (±90° pronation/supination) as twist limit.
    * ``{right,left}_upper_leg``: :data:`HIP_CAPS_RIGHT` (mirrored on the left);
      ``{right,left}_upper_arm``: :data:`SHOULDER_CAPS_RIGHT` (mirrored on the left), each in
      its sphere's basis.  No twist limit (the edit puts the hinge's lateral swing there).
    * Other segments (chest, head, feet) are unconstrained and absent from the set.
    """
    skeleton = skeleton if skeleton is not None else totalcapture_skeleton()
    out = ConstraintSet()
    for seg in skeleton:
        if seg.parent is None:
            continue
        if seg.is_hinge and seg.hinge_axis is not None:
            band = HingeBand.for_segment(
                skeleton, seg.name, lateral_tolerance_deg=lateral_tolerance_deg
            )
            twist = None
            if seg.kind == JointKind.HINGE_TWIST:
                twist = tuple(float(x) for x in np.rad2deg(seg.twist_range))
            out[seg.name] = SegmentConstraint(band, twist)  # type: ignore[arg-type]
            continue
        side = _side(seg.name)
        caps = {"upper_leg": HIP_CAPS_RIGHT, "upper_arm": SHOULDER_CAPS_RIGHT}.get(
            seg.name.split("_", 1)[-1]
        )
        if side is None or caps is None:
            continue
        region = CapRegion.for_segment(skeleton, seg.name, caps)
        out[seg.name] = SegmentConstraint(region if side == "right" else region.mirrored())
    return out


# ----------------------------------------------------------------------------- violations
@dataclass(frozen=True)
class SegmentViolations:
    """Per-frame constraint report of one segment (arrays of shape (T,)).

    Attributes
    ----------
    name : segment name.
    in_kua : ŵ outside the KCA region (False on missing frames).
    distance_deg : angular distance of ŵ to the region (0 inside, NaN on missing frames).
    lateral_deg : signed lateral swing β = asin(ŵ·ĥ) in the band's hinge frame for hinge
        regions, else in :func:`motionsphere.sphere.flexion_frame` (swing to the subject's
        left); NaN on missing frames.
    twist_deg : τ, the twist about the own bone axis (:func:`sphere.twist_about_rest`).
    twist_excess_deg : degrees beyond the twist range (0 inside or without a range).
    missing : the segment's or its parent's sample is missing (NaN quaternion).
    """

    name: str
    in_kua: np.ndarray
    distance_deg: np.ndarray
    lateral_deg: np.ndarray
    twist_deg: np.ndarray
    twist_excess_deg: np.ndarray
    missing: np.ndarray

    @property
    def twist_out(self) -> np.ndarray:
        """Frames whose twist is beyond the range."""
        return np.nan_to_num(self.twist_excess_deg, nan=0.0) > 0.0

    @property
    def violation(self) -> np.ndarray:
        """Frames violating the constraint at all: in the KUA or twist beyond range."""
        return self.in_kua | self.twist_out

    @property
    def missing_frames(self) -> int:
        return int(np.count_nonzero(self.missing))

    @property
    def valid_frames(self) -> int:
        return int(self.missing.size - self.missing_frames)

    def _fraction(self, flags: np.ndarray) -> float:
        n = self.valid_frames
        return float(np.count_nonzero(flags & ~self.missing)) / n if n else float("nan")

    @property
    def kua_fraction(self) -> float:
        """Fraction of valid (non-missing) frames that violate the constraint: ŵ in the KUA
        **or** twist beyond its range (:attr:`violation`).  NaN when no frame is valid."""
        return self._fraction(self.violation)

    @property
    def swing_kua_fraction(self) -> float:
        """Fraction of valid frames with ŵ in the KUA (direction only)."""
        return self._fraction(self.in_kua)

    @property
    def twist_fraction(self) -> float:
        """Fraction of valid frames with twist beyond range."""
        return self._fraction(self.twist_out)


def violations(
    motion_or_local: Motion | np.ndarray,
    skeleton: Skeleton | None = None,
    constraints: Mapping[str, SegmentConstraint] | None = None,
) -> dict[str, SegmentViolations]:
    """Per-frame constraint violations of every constrained segment.

    Parameters
    ----------
    motion_or_local : a :class:`Motion` (its ``local()`` is used), or relative orientations
        ``(T, S, 4)`` q_rel = R_p⁻¹ R_c, in which case ``skeleton`` is required.
    skeleton : overrides the Motion's skeleton (e.g. a profile's).
    constraints : default :func:`default_constraints` of the skeleton; segments not in the
        skeleton are skipped.

    Returns
    -------
    dict name → :class:`SegmentViolations`, in skeleton order.
    """
    if isinstance(motion_or_local, Motion):
        skeleton = skeleton if skeleton is not None else motion_or_local.skeleton
        local = motion_or_local.local()
    else:
        if skeleton is None:
            raise TypeError("violations(local, skeleton): a skeleton is required with arrays")
        local = np.asarray(motion_or_local, dtype=np.float64)
        if local.ndim != 3 or local.shape[1:] != (len(skeleton), 4):
            raise ValueError(f"local must have shape (T, {len(skeleton)}, 4), got {local.shape}")
    if constraints is None:
        constraints = default_constraints(skeleton)
    wanted = {}
    for key, con in constraints.items():
        name = skeleton.resolve(key, strict=False)
        if name is not None and skeleton.parents[skeleton.index(name)] >= 0:
            wanted[name] = con
    out: dict[str, SegmentViolations] = {}
    for name in skeleton.names:
        if name in wanted:
            out[name] = _segment_violations(local, skeleton, name, wanted[name])
    return out


def _segment_violations(
    local: np.ndarray, skeleton: Skeleton, name: str, con: SegmentConstraint
) -> SegmentViolations:
    i = skeleton.index(name)
    q_all = local[:, i]
    missing = qt.is_missing(q_all)
    t = q_all.shape[0]
    valid = ~missing
    q = component_rows(q_all, valid)
    w = qt.rotate(q, skeleton.bone_axes[i])

    def full(values: np.ndarray, fill: Any = np.nan, dtype: Any = np.float64) -> np.ndarray:
        arr = np.full(t, fill, dtype=dtype)
        arr[valid] = values
        return arr

    region = con.region
    if region is None:
        inside = np.ones(w.shape[0], dtype=bool)
        dist = np.zeros(w.shape[0])
    else:
        inside, dist = region._inside_and_distance(w)
    if isinstance(region, HingeBand):
        lat_axis = region.hinge
    else:
        _d0, lat_axis, _side_axis = flexion_frame(skeleton, name)
    lateral = np.rad2deg(np.arcsin(np.clip(w @ lat_axis, -1.0, 1.0)))
    twist = np.rad2deg(twist_about_rest(q, skeleton, name, w))
    if con.twist_range_deg is None:
        excess = np.zeros_like(twist)
    else:
        lo, hi = con.twist_range_deg
        excess = np.maximum(np.maximum(lo - twist, twist - hi), 0.0)
    return SegmentViolations(
        name=name,
        in_kua=full(~inside, False, bool),
        distance_deg=full(dist),
        lateral_deg=full(lateral),
        twist_deg=full(twist),
        twist_excess_deg=full(excess),
        missing=missing,
    )


# ------------------------------------------------------------------------------- clamping
def clamp_to_region(
    local_q: np.ndarray,
    skeleton: Skeleton,
    name: str,
    region: Region | None,
    *,
    preserve_twist: bool = True,
) -> np.ndarray:
    """Move frames whose bone direction lies in the KUA onto the nearest KCA point.

    For each frame with ŵ = q v̂ q⁻¹ outside ``region``, the target is
    ``t = region.nearest(ŵ)`` and the new relative orientation is

    * ``preserve_twist=True`` (default): ``q' = swing(d0 → t) · swing(d0 → ŵ)⁻¹ · q``, which
      takes ŵ to t by a swing in the parent frame and keeps the twist τ of
      :func:`motionsphere.sphere.twist_about_rest` (the Motion-sphere bead colour) exactly,
      since ``q = swing(d0 → ŵ) · Q_rest · rot(v̂, τ)``.  It differs from the shortest arc
      ŵ → t by a rotation about t equal to the area of the spherical triangle (d0, ŵ, t)
      (small for small corrections); τ is ill-defined close to −d0, and so is this there.
    * ``preserve_twist=False``: the shortest arc, ``q' = swing(ŵ → t) · q``.

    Frames inside the region and missing (NaN) frames are returned bit-identical; signs are
    kept in the input's hemisphere (``q'·q ≥ 0``) for continuity.

    Parameters
    ----------
    local_q : (T, 4) relative orientations of segment ``name`` (q_rel = R_p⁻¹ R_c).
    region : the KCA; None returns a copy.
    """
    q = qt.asarray(local_q)
    out = q.copy()
    if region is None or q.size == 0:
        return out
    i = skeleton.index(name)
    w = qt.rotate(q, skeleton.bone_axes[i])
    valid = ~qt.is_missing(q)
    outside = np.zeros(q.shape[:-1], dtype=bool)
    outside[valid] = ~region.contains(w[valid])
    if not np.any(outside):
        return out
    qo, wo = q[outside], w[outside]
    target = region.nearest(wo)
    if preserve_twist:
        d0 = skeleton.rest_direction(name)
        move = qt.multiply(
            qt.between_vectors(d0, target), qt.conjugate(qt.between_vectors(d0, wo))
        )
    else:
        move = qt.between_vectors(wo, target)
    new = qt.normalize(qt.multiply(move, qo))
    new = np.where(np.sum(new * qo, axis=-1, keepdims=True) < 0, -new, new)
    out[outside] = new
    return out


# ------------------------------------------------------------------------------- profiles
@dataclass(frozen=True)
class Profile:
    """One subject: a skeleton with their segment lengths, axes, ranges, and their KCAs.

    Attributes
    ----------
    name : the profile's ``name`` (file stem if absent).
    height : body height in metres (``height`` key, else :data:`DEFAULT_HEIGHT`).
    skeleton : the overridden skeleton.
    constraints : the overridden :class:`ConstraintSet`.
    description : free text.
    path : the file it came from (None for :func:`parse_profile` without a path).
    """

    name: str
    height: float
    skeleton: Skeleton
    constraints: ConstraintSet
    description: str = ""
    path: str | None = None


_TOP_KEYS = {"name", "height", "description", "segments"}
_SEGMENT_KEYS = {
    "length",
    "hinge_axis",
    "flexion_range_deg",
    "lateral_tolerance_deg",
    "lateral_zero_deg",
    "twist_range_deg",
    "caps",
    "add_caps",
    "polygon",
}
_CAP_KEYS = ("lat_deg", "lon_deg", "radius_deg")


class _Checker:
    """Type/range checks that raise :class:`InputError` naming the field."""

    def __init__(self, path: str | None) -> None:
        self.path = path

    def fail(self, field: str, message: str) -> InputError:
        return InputError(self.path, message, field=field)

    def number(self, value: Any, field: str, lo: float, hi: float, *, open_lo: bool = False,
               open_hi: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(field, f"expected a number, got {type(value).__name__} {value!r}")
        v = float(value)
        bad = (
            not math.isfinite(v)
            or v < lo or v > hi
            or (open_lo and v == lo) or (open_hi and v == hi)
        )
        if bad:
            lb, rb = "(" if open_lo else "[", ")" if open_hi else "]"
            raise self.fail(field, f"{v:g} is out of range {lb}{lo:g}, {hi:g}{rb}")
        return v

    def array(self, value: Any, field: str, n: int | None) -> list[Any]:
        if not isinstance(value, list):
            raise self.fail(field, f"expected an array, got {type(value).__name__} {value!r}")
        if n is not None and len(value) != n:
            raise self.fail(field, f"expected {n} values, got {len(value)}")
        return value

    def range_deg(self, value: Any, field: str, lo: float, hi: float, strict: bool) -> tuple:
        a, b = (
            self.number(x, f"{field}[{k}]", lo, hi)
            for k, x in enumerate(self.array(value, field, 2))
        )
        if a > b or (strict and a == b):
            raise self.fail(field, f"minimum {a:g} must be {'<' if strict else '<='} {b:g}")
        return a, b

    def caps(self, value: Any, field: str) -> list[SphericalCap]:
        items = self.array(value, field, None)
        if not items:
            raise self.fail(field, "needs at least one cap")
        caps = []
        for k, item in enumerate(items):
            f = f"{field}[{k}]"
            if isinstance(item, dict):
                unknown = set(item) - set(_CAP_KEYS)
                if unknown:
                    key = sorted(unknown)[0]
                    raise self.fail(f"{f}.{key}", f"unknown key; expected {', '.join(_CAP_KEYS)}")
                absent = [key for key in _CAP_KEYS if key not in item]
                if absent:
                    raise self.fail(f"{f}.{absent[0]}", "missing")
                vals = [item[key] for key in _CAP_KEYS]
                names = [f"{f}.{key}" for key in _CAP_KEYS]
            else:
                vals = self.array(item, f, 3)
                names = [f"{f}[{j}]" for j in range(3)]
            lat = self.number(vals[0], names[0], -90.0, 90.0)
            lon = self.number(vals[1], names[1], -360.0, 360.0)
            rad = self.number(vals[2], names[2], 0.0, 180.0, open_lo=True)
            caps.append(SphericalCap(lat, lon, rad))
        return caps


_LINE_RE = re.compile(r"line (\d+)")


def load_profile(path: str | os.PathLike[str], skeleton: Skeleton | None = None) -> Profile:
    """Read a subject profile (TOML, ``docs/profiles.md``) and apply it.

    Parameters
    ----------
    path : the ``.toml`` file.
    skeleton : base skeleton (e.g. a capture's); default the built-in
        ``totalcapture_skeleton(height)``.

    Raises
    ------
    InputError
        Unreadable file, TOML syntax error (with its line), unknown key or segment, wrong type
        or out-of-range value (with the dotted ``field``, e.g.
        ``segments.right_lower_leg.flexion_range_deg``).
    """
    p = os.fspath(path)
    try:
        with open(p, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise InputError(p, f"cannot read profile: {exc.strerror or exc}") from exc
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise InputError(p, "profile is not UTF-8 text", line=line) from exc
    return parse_profile(text, skeleton, path=p)


def parse_profile(
    text: str, skeleton: Skeleton | None = None, *, path: str | None = None
) -> Profile:
    """:func:`load_profile` on TOML text (``path`` only names the source in errors)."""
    chk = _Checker(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = _LINE_RE.search(msg)
        raise InputError(
            path, f"TOML syntax error: {msg}", line=int(m.group(1)) if m else None
        ) from exc

    for key in data:
        if key not in _TOP_KEYS:
            raise chk.fail(key, f"unknown key; expected one of {', '.join(sorted(_TOP_KEYS))}")
    name = data.get("name")
    if name is None:
        name = os.path.splitext(os.path.basename(path))[0] if path else "profile"
    elif not isinstance(name, str) or not name.strip():
        raise chk.fail("name", f"expected a non-empty string, got {name!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise chk.fail("description", f"expected a string, got {description!r}")
    height = None
    if "height" in data:
        height = chk.number(data["height"], "height", 0.5, 2.5)

    # Base skeleton, scaled to the body height.
    if skeleton is None:
        skel = totalcapture_skeleton(height if height is not None else DEFAULT_HEIGHT)
    else:
        skel = skeleton
        if height is not None:
            skel = skel.scaled(height / _skeleton_height(skel))

    segments = data.get("segments", {})
    if not isinstance(segments, dict):
        raise chk.fail("segments", "expected a table of segment tables")
    entries: dict[str, tuple[str, dict[str, Any]]] = {}
    for key, table in segments.items():
        field = f"segments.{key}"
        canon = skel.resolve(key, strict=False)
        if canon is None:
            raise chk.fail(field, f"unknown segment; known: {', '.join(skel.names)} (or b0–b9)")
        if canon in entries:
            raise chk.fail(field, f"segment given twice (also as {entries[canon][0]!r})")
        if not isinstance(table, dict):
            raise chk.fail(field, "expected a table")
        for k in table:
            if k not in _SEGMENT_KEYS:
                known = ", ".join(sorted(_SEGMENT_KEYS))
                raise chk.fail(f"{field}.{k}", f"unknown key; expected one of {known}")
        if skel.parents[skel.index(canon)] < 0 and set(table) - {"length"}:
            raise chk.fail(f"{field}.{sorted(set(table) - {'length'})[0]}",
                           "the root segment has no joint to constrain")
        entries[canon] = (key, table)

    # 1. skeleton overrides: lengths, hinge axes, flexion and twist ranges.
    lengths: dict[str, float] = {}
    updates = []
    for canon, (key, table) in entries.items():
        field = f"segments.{key}"
        seg = skel[canon]
        if "length" in table:
            lengths[canon] = chk.number(table["length"], f"{field}.length", 0.0, 3.0, open_lo=True)
        changes: dict[str, Any] = {}
        hinge_keys = {"hinge_axis", "flexion_range_deg", "lateral_tolerance_deg",
                      "lateral_zero_deg"} & set(table)
        if hinge_keys and not seg.is_hinge:
            k = sorted(hinge_keys)[0]
            raise chk.fail(f"{field}.{k}", f"{canon} is not a hinge joint ({seg.kind.value})")
        if "hinge_axis" in table:
            f = f"{field}.hinge_axis"
            axis = np.array(
                [chk.number(x, f"{f}[{j}]", -1e6, 1e6)
                 for j, x in enumerate(chk.array(table["hinge_axis"], f, 3))]
            )
            n = np.linalg.norm(axis)
            if n < 1e-9:
                raise chk.fail(f, "the hinge axis must not be zero")
            d0 = skel.rest_direction(canon)
            off = np.rad2deg(np.arccos(min(1.0, abs(float(axis @ d0)) / n)))
            if off < 45.0:
                raise chk.fail(
                    f, f"the hinge axis is only {off:.1f}° from the bone's rest direction "
                    "(it must be roughly perpendicular, at least 45°)"
                )
            changes["hinge_axis"] = tuple(float(x) for x in axis / n)
        if "flexion_range_deg" in table:
            lo, hi = chk.range_deg(
                table["flexion_range_deg"], f"{field}.flexion_range_deg", -180.0, 180.0, True
            )
            changes["flexion_range"] = (float(np.deg2rad(lo)), float(np.deg2rad(hi)))
        if "lateral_zero_deg" in table:  # the edit keeps its laxity (≤ 7°) about it
            lim = DEFAULT_LATERAL_TOLERANCE_DEG
            changes["lateral_zero"] = float(np.deg2rad(chk.number(
                table["lateral_zero_deg"], f"{field}.lateral_zero_deg", -lim, lim)))
        if "twist_range_deg" in table:
            lo, hi = chk.range_deg(
                table["twist_range_deg"], f"{field}.twist_range_deg", -180.0, 180.0, False
            )
            changes["twist_range"] = (float(np.deg2rad(lo)), float(np.deg2rad(hi)))
        if changes:
            updates.append(replace(seg, **changes))
    if updates:
        skel = skel.with_segments(updates)
    if lengths:
        skel = skel.with_lengths(lengths)

    # 2. constraints of the new skeleton (bands follow the new axes and flexion ranges).
    cons = default_constraints(skel)
    for canon, (key, table) in entries.items():
        field = f"segments.{key}"
        current = cons.get(canon)
        region = current.region if current is not None else None
        twist = current.twist_range_deg if current is not None else None
        shapes = [k for k in ("caps", "polygon") if k in table]
        if len(shapes) > 1:
            raise chk.fail(f"{field}.polygon", "give either caps or polygon, not both")
        if "lateral_tolerance_deg" in table:
            tol = chk.number(
                table["lateral_tolerance_deg"], f"{field}.lateral_tolerance_deg", 0.0, 90.0,
                open_hi=True,
            )
            if shapes:
                raise chk.fail(f"{field}.lateral_tolerance_deg",
                               f"not allowed together with {shapes[0]} (the band is replaced)")
            region = HingeBand.for_segment(skel, canon, lateral_tolerance_deg=tol)
        if "caps" in table:
            region = CapRegion.for_segment(skel, canon, chk.caps(table["caps"], f"{field}.caps"))
        if "polygon" in table:
            f = f"{field}.polygon"
            verts = []
            for j, v in enumerate(chk.array(table["polygon"], f, None)):
                pair = chk.array(v, f"{f}[{j}]", 2)
                verts.append((chk.number(pair[0], f"{f}[{j}][0]", -90.0, 90.0),
                              chk.number(pair[1], f"{f}[{j}][1]", -360.0, 360.0)))
            try:
                region = PolygonRegion.for_segment(skel, canon, verts)
            except ValueError as exc:
                raise chk.fail(f, str(exc)) from exc
        if "add_caps" in table:
            f = f"{field}.add_caps"
            extra = chk.caps(table["add_caps"], f)
            if region is None:
                region = CapRegion.for_segment(skel, canon, extra)
            elif isinstance(region, CapRegion):
                region = region.with_caps(extra)
            else:
                raise chk.fail(f, f"{canon}'s region is a {type(region).__name__}, not caps")
        if "twist_range_deg" in table:
            twist = tuple(np.rad2deg(skel[canon].twist_range))
        if region is not None or twist is not None:
            cons[canon] = SegmentConstraint(region, twist)  # type: ignore[arg-type]
    ordered = ConstraintSet((n, cons[n]) for n in skel.names if n in cons)
    return Profile(
        name=name,
        height=height if height is not None else DEFAULT_HEIGHT,
        skeleton=skel,
        constraints=ordered,
        description=description,
        path=path,
    )


def _skeleton_height(skeleton: Skeleton) -> float:
    """Body height a skeleton corresponds to, judged against the built-in one.

    ``DEFAULT_HEIGHT · Σ lengths / Σ default lengths`` over the segments both have, so a
    built-in skeleton of any height gives exactly that height.
    """
    ref = totalcapture_skeleton()
    common = [n for n in skeleton.names if n in ref.names]
    if not common:
        return DEFAULT_HEIGHT
    own = sum(skeleton[n].length for n in common)
    base = sum(ref[n].length for n in common)
    return DEFAULT_HEIGHT * own / base
