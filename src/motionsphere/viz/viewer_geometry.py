"""Pure-numpy geometry for the browser viewer (no viser import, so it is testable alone).

Everything the viewer draws is precomputed here once, vectorized over frames, so that a
frame change only moves transforms (DESIGN §2: data flows one way; the viewer never
recomputes geometry per frame).

Display frame of a Motion-sphere
--------------------------------
A segment's sphere lives in its parent's frame (paper §III).  It is drawn fixed in the world,
oriented like the attention pose: with ``B = skeleton.sphere_basis(name)`` (rows front, left,
up, in the parent frame) a sphere point ŵ is shown at world coordinates

``x = ŵ·left,  y = ŵ·up,  z = ŵ·front``            (world: Y up, +z front, +x left; DESIGN §3)

so limbs rest at the south pole and the Front/Back/Left/Right labels are the body's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import quaternion as qt
from ..skeleton import Skeleton

# ------------------------------------------------------------------ display frame


def display_matrix(skeleton: Skeleton, name: str) -> np.ndarray:
    """(3, 3) matrix ``M`` with ``p_world = M @ ŵ_parent`` (see module doc).

    Rows are the parent-frame ``left``, ``up`` and ``front`` of the segment's sphere; ``M`` is
    orthonormal, so ``ŵ = M.T @ p`` maps back.
    """
    front, left, up = skeleton.sphere_basis(name)
    return np.stack([left, up, front])


def to_display(w: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """Sphere points ŵ (..., 3) in the parent frame → display coordinates (..., 3)."""
    return np.asarray(w, dtype=np.float64) @ matrix.T


def from_display(p: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """Display coordinates (..., 3) → parent-frame points (inverse of :func:`to_display`)."""
    return np.asarray(p, dtype=np.float64) @ matrix


# ------------------------------------------------------------------ sphere meshes


def uv_sphere(n_lat: int = 36, n_lon: int = 72) -> tuple[np.ndarray, np.ndarray]:
    """Unit UV sphere in display coordinates (pole on +y): ``vertices (V, 3)``, ``faces (F, 3)``.

    Latitude rings every ``180/n_lat`` degrees, so the mesh edges fall on the 10° grid when
    ``n_lat`` is a multiple of 18 and faces can be classified KCA/KUA finely.
    """
    lat = np.linspace(-np.pi / 2, np.pi / 2, n_lat + 1)
    lon = np.linspace(-np.pi, np.pi, n_lon + 1)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    verts = np.stack([np.cos(la) * np.sin(lo), np.sin(la), np.cos(la) * np.cos(lo)], axis=-1)
    verts = verts.reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n_lat), np.arange(n_lon), indexing="ij")
    a = (i * (n_lon + 1) + j).ravel()
    b = a + 1
    c = a + (n_lon + 1)
    d = c + 1
    # counter-clockwise seen from outside (normals outward)
    faces = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    return verts, faces.astype(np.uint32)


def split_faces(
    vertices: np.ndarray, faces: np.ndarray, inside: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Faces whose centroid is inside / outside a region: ``(faces_in, faces_out)``."""
    inside = np.asarray(inside, dtype=bool)
    return faces[inside], faces[~inside]


def face_centroids(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit-length centroids (F, 3) of the faces (on the sphere, for region tests)."""
    c = vertices[faces].mean(axis=1)
    return c / np.linalg.norm(c, axis=1, keepdims=True)


def grid_lines(step_deg: float = 10.0, samples_per_line: int = 72) -> np.ndarray:
    """Latitude/longitude grid on the unit sphere, display frame, as segments (N, 2, 3).

    Parallels every ``step_deg`` (poles excluded), meridians every ``step_deg`` from pole to
    pole: the paper's 10°×10° grid (Fig. 1).
    """
    segs = []
    t = np.linspace(-np.pi, np.pi, samples_per_line + 1)
    for lat in np.deg2rad(np.arange(-90 + step_deg, 90, step_deg)):
        ring = np.stack([np.cos(lat) * np.sin(t), np.full_like(t, np.sin(lat)),
                         np.cos(lat) * np.cos(t)], axis=-1)
        segs.append(np.stack([ring[:-1], ring[1:]], axis=1))
    s = np.linspace(-np.pi / 2, np.pi / 2, samples_per_line // 2 + 1)
    for lon in np.deg2rad(np.arange(-180, 180, step_deg)):
        mer = np.stack([np.cos(s) * np.sin(lon), np.sin(s), np.cos(s) * np.cos(lon)], axis=-1)
        segs.append(np.stack([mer[:-1], mer[1:]], axis=1))
    return np.concatenate(segs).astype(np.float32)


def polyline_segments(points: np.ndarray) -> np.ndarray:
    """Consecutive points (N, 3) → segments (N−1, 2, 3), skipping pairs with a NaN end."""
    seg = np.stack([points[:-1], points[1:]], axis=1)
    ok = np.all(np.isfinite(seg), axis=(1, 2))
    return seg[ok]


def decimation(n_frames: int, max_points: int) -> np.ndarray:
    """Frame indices of an even subsample of at most ``max_points`` (always ≥ 1 frame)."""
    if n_frames <= 0:
        return np.zeros(0, dtype=int)
    stride = max(1, int(np.ceil(n_frames / max(1, max_points))))
    return np.arange(0, n_frames, stride)


# ------------------------------------------------------------------ colours


def twist_colors(twist: np.ndarray, limit: float, cmap: str = "coolwarm") -> np.ndarray:
    """RGB uint8 (N, 3) bead colours for twist angles (radians) on a ±``limit`` scale."""
    from matplotlib import colormaps

    u = 0.5 + 0.5 * np.clip(np.nan_to_num(twist), -limit, limit) / limit
    rgba = colormaps[cmap](u)
    return (rgba[:, :3] * 255).astype(np.uint8)


def colorbar_css(limit_deg: float, cmap: str = "coolwarm", stops: int = 9) -> str:
    """HTML legend: a CSS gradient bar for the twist colours with tick labels (degrees)."""
    from matplotlib import colormaps

    colours = colormaps[cmap](np.linspace(0, 1, stops))[:, :3]
    grad = ", ".join(
        f"rgb({int(r * 255)},{int(g * 255)},{int(b * 255)})" for r, g, b in colours
    )
    ticks = "".join(
        f"<span>{v:+.0f}°</span>" for v in np.linspace(-limit_deg, limit_deg, 5)
    )
    return (
        "<div style='font-size:0.8em;padding:2px 0 6px 0'>"
        "<div style='margin-bottom:3px'>Twist τ of the bead (about the own bone axis)</div>"
        f"<div style='height:12px;border-radius:3px;background:linear-gradient(90deg,{grad})'>"
        "</div><div style='display:flex;justify-content:space-between'>"
        f"{ticks}</div></div>"
    )


# ------------------------------------------------------------------ avatar

#: Half-thickness (metres) of each segment's ellipsoid across the bone, by name.
_THICKNESS = {
    "pelvis": 0.13, "chest": 0.15, "head": 0.09,
    "right_upper_arm": 0.05, "left_upper_arm": 0.05,
    "right_lower_arm": 0.04, "left_lower_arm": 0.04,
    "right_upper_leg": 0.075, "left_upper_leg": 0.075,
    "right_lower_leg": 0.055, "left_lower_leg": 0.055,
    "right_foot": 0.045, "left_foot": 0.045,
}


@dataclass(frozen=True)
class AvatarGeometry:
    """Ellipsoids of every segment over time: centres (T, S, 3), rotations (T, S, 4) wxyz,
    radii (S, 3) along the segment's own axes."""

    centers: np.ndarray
    rotations: np.ndarray
    radii: np.ndarray


def avatar_geometry(
    orientations: np.ndarray, skeleton: Skeleton, root_positions: np.ndarray | None
) -> AvatarGeometry:
    """Avatar ellipsoids, from :func:`motionsphere.kinematics.avatar_ellipsoids` when available.

    Fallback (until that lands): an ellipsoid per segment centred between its proximal joint
    and distal end (forward kinematics), rotated with the segment (R_s), with semi-axis
    ``L/2`` along the bone axis and a per-segment thickness across it.
    """
    from .. import kinematics

    make = getattr(kinematics, "avatar_ellipsoids", None)
    if make is not None:
        e = make(orientations, skeleton, root_positions)
        return AvatarGeometry(np.asarray(e.centers), np.asarray(e.rotations),
                              np.asarray(e.radii))
    joints, ends = kinematics.forward_kinematics(orientations, skeleton, root_positions)
    axes = np.abs(skeleton.bone_axes)
    thick = np.array([_THICKNESS.get(n, 0.05) for n in skeleton.names])
    radii = thick[:, None] * (1.0 - axes) + (0.5 * skeleton.lengths)[:, None] * axes
    radii = np.maximum(radii, thick[:, None] * 0.8)
    return AvatarGeometry(0.5 * (joints + ends), np.asarray(orientations), radii)


def root_positions_of(motion: Any) -> np.ndarray | None:
    """Root (pelvis) positions of a capture: its own, else the estimator's, else ``None``."""
    if getattr(motion, "root_positions", None) is not None:
        return np.asarray(motion.root_positions, dtype=np.float64)
    from .. import kinematics

    estimate = getattr(kinematics, "estimate_positions", None)
    if estimate is None:
        return None
    try:
        return np.asarray(estimate(motion.orientations, motion.skeleton, motion.fps).root)
    except Exception:  # noqa: BLE001 - an estimator failure must not stop the viewer
        return None


# ------------------------------------------------------------------ KCA editing


def region_parameters(region: Any) -> dict[str, float]:
    """Numeric KCA parameters the viewer edits (degrees).

    :class:`~motionsphere.constraints.HingeBand` → ``lateral_tolerance``, ``flexion_min``,
    ``flexion_max``; :class:`~motionsphere.constraints.CapRegion` → ``cap_margin`` (degrees
    added to every cap's radius, 0 = the region as given); anything else → ``{}``.
    """
    from ..constraints import CapRegion, HingeBand

    if isinstance(region, HingeBand):
        lo, hi = region.flexion_deg
        return {"lateral_tolerance": float(region.lateral_tolerance_deg),
                "flexion_min": float(lo), "flexion_max": float(hi)}
    if isinstance(region, CapRegion):
        return {"cap_margin": 0.0}
    return {}


def with_region_parameters(base: Any, params: dict[str, float]) -> Any:
    """A new region from ``base`` with parameters (degrees) of :func:`region_parameters`.

    Hinge bands keep their hinge frame; cap regions keep centres and basis, each radius grown
    by ``cap_margin`` (limited to [1°, 180°]).
    """
    from ..constraints import CapRegion, HingeBand, SphericalCap

    if isinstance(base, HingeBand):
        lo0, hi0 = base.flexion_deg
        lo = float(params.get("flexion_min", lo0))
        hi = float(params.get("flexion_max", hi0))
        if hi <= lo:
            hi = lo + 1.0
        tol = float(np.clip(params.get("lateral_tolerance", base.lateral_tolerance_deg),
                            0.0, 89.0))
        return HingeBand((lo, hi), tol, frame=(base.d0, base.hinge, base.normal))
    if isinstance(base, CapRegion):
        m = float(params.get("cap_margin", 0.0))
        caps = [SphericalCap(c.lat_deg, c.lon_deg, float(np.clip(c.radius_deg + m, 1.0, 180.0)))
                for c in base.caps]
        return CapRegion(caps, basis=base.basis)
    return base


# ------------------------------------------------------------------ misc


def marker_rotation(direction: np.ndarray) -> np.ndarray:
    """wxyz (..., 4) rotating +y onto ``direction`` (for needle-shaped markers)."""
    return qt.between_vectors(np.array([0.0, 1.0, 0.0]), direction)
