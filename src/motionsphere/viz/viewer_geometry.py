"""Pure-numpy geometry for the browser viewer (no viser import, so it is testable alone).

Everything the viewer draws is precomputed here once, vectorized over frames, so that a
frame change only moves transforms (data flows one way; the viewer never
recomputes geometry per frame).

Display frame of a Motion-sphere
--------------------------------
A segment's sphere lives in its parent's frame (paper §III).  It is drawn fixed in the world,
oriented like the attention pose: with ``B = skeleton.sphere_basis(name)`` (rows front, left,
up, in the parent frame) a sphere point ŵ is shown at world coordinates

``x = ŵ·left,  y = ŵ·up,  z = ŵ·front``            (world: Y up, +z front, +x left)

so limbs rest at the south pole and the Front/Back/Left/Right labels are the body's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import quaternion as qt
from ..motion import Motion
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


def cylinder(radius: float, length: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """A thin closed-side cylinder from y = 0 to y = length (for the sphere needles)."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.stack([radius * np.cos(a), np.zeros(n), radius * np.sin(a)], axis=1)
    verts = np.concatenate([ring, ring + (0.0, length, 0.0)])
    i = np.arange(n)
    j = (i + 1) % n
    faces = np.concatenate([np.stack([i, i + n, j + n], 1), np.stack([i, j + n, j], 1)])
    return verts.astype(np.float32), faces.astype(np.uint32)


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
    """Avatar ellipsoids of :func:`motionsphere.kinematics.avatar_ellipsoids` as plain arrays."""
    from ..kinematics import avatar_ellipsoids

    e = avatar_ellipsoids(orientations, skeleton, root_positions)
    return AvatarGeometry(np.asarray(e.centers), np.asarray(e.rotations), np.asarray(e.radii))


def root_positions_of(motion: Motion) -> np.ndarray | None:
    """Root (pelvis) positions of a capture: its own, else
    :func:`motionsphere.kinematics.estimate_positions` (paper §V-B).

    ``None`` only for a skeleton the estimator cannot walk (no feet: it raises
    :class:`ValueError`); the avatar then stays in place.
    """
    if motion.root_positions is not None:
        return np.asarray(motion.root_positions, dtype=np.float64)
    from ..kinematics import estimate_positions

    try:
        est = estimate_positions(motion.orientations, motion.skeleton, motion.fps)
    except ValueError:
        return None
    return np.asarray(est.root, dtype=np.float64)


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

    Hinge bands keep their hinge frame and lateral centre; cap regions keep centres and basis,
    each radius grown by ``cap_margin`` (limited to [1°, 180°]).
    """
    from ..constraints import CapRegion, HingeBand, SphericalCap

    if isinstance(base, HingeBand):
        lo0, hi0 = base.flexion_deg
        lo = float(params.get("flexion_min", lo0))
        hi = float(params.get("flexion_max", hi0))
        if hi <= lo:
            hi = lo + 1.0
        mid = base.lateral_centre_deg  # the limb's own lateral zero stays the centre
        tol = float(np.clip(params.get("lateral_tolerance", base.lateral_tolerance_deg),
                            0.0, 89.0 - abs(mid)))
        return HingeBand((lo, hi), tol, frame=(base.d0, base.hinge, base.normal),
                         lateral_centre_deg=mid)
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


def torus(
    major: float = 1.0, minor: float = 0.25, n_major: int = 12, n_minor: int = 4
) -> tuple[np.ndarray, np.ndarray]:
    """A torus about +y (ring in the xz plane): ``vertices (V, 3)``, ``faces (F, 3)``.

    The key-frame rings on the Motion-spheres: rotated with :func:`marker_rotation` so that the
    ring lies tangent to the sphere around a key frame's point ŵ.  Few triangles on purpose
    (software WebGL pays per vertex).
    """
    u = np.linspace(0.0, 2 * np.pi, n_major, endpoint=False)
    v = np.linspace(0.0, 2 * np.pi, n_minor, endpoint=False)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    rad = major + minor * np.cos(vv)
    verts = np.stack([rad * np.cos(uu), minor * np.sin(vv), rad * np.sin(uu)], axis=-1)
    i, j = np.meshgrid(np.arange(n_major), np.arange(n_minor), indexing="ij")
    a = (i * n_minor + j).ravel()
    b = (i * n_minor + (j + 1) % n_minor).ravel()
    c = (((i + 1) % n_major) * n_minor + j).ravel()
    d = (((i + 1) % n_major) * n_minor + (j + 1) % n_minor).ravel()
    faces = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    return verts.reshape(-1, 3), faces.astype(np.uint32)


def text_image(
    text: str, px: int = 40, rgb: tuple[int, int, int] = (35, 35, 45), bold: int = 1
) -> np.ndarray:
    """RGBA uint8 image (H, W, 4) of ``text`` on a transparent background (Pillow's font,
    strokes thickened by ``bold`` pixels so that the text survives minification).

    Scene titles are drawn as textured quads of these images: a viser text label costs the
    software renderer more per frame than a whole Motion-sphere does.
    """
    from PIL import Image, ImageDraw, ImageFont

    font = ImageFont.load_default(size=px)
    pad = max(2, px // 8) + bold
    left, top, right, bottom = font.getbbox(text, stroke_width=bold)
    image = Image.new("RGBA", (right - left + 2 * pad, bottom - top + 2 * pad), (*rgb, 0))
    ImageDraw.Draw(image).text((pad - left, pad - top), text, fill=(*rgb, 255), font=font,
                               stroke_width=bold, stroke_fill=(*rgb, 255))
    return np.asarray(image)


#: Strokes of the sphere's direction letters in a unit box (x right, y up; width ≈ 0.65).
_BOWL = [(0, 1), (0.45, 1), (0.6, 0.88), (0.6, 0.62), (0.45, 0.5), (0, 0.5)]
_LETTERS: dict[str, list[list[tuple[float, float]]]] = {
    "F": [[(0, 0), (0, 1), (0.6, 1)], [(0, 0.5), (0.45, 0.5)]],
    "L": [[(0, 1), (0, 0), (0.6, 0)]],
    "B": [[(0, 0), (0, 1)], _BOWL,
          [(0, 0.5), (0.5, 0.5), (0.65, 0.37), (0.65, 0.13), (0.5, 0), (0, 0)]],
    "R": [[(0, 0), (0, 1)], _BOWL, [(0.3, 0.5), (0.65, 0)]],
}


def letter_segments(letter: str, centre: np.ndarray, height: float) -> np.ndarray:
    """Line segments (N, 2, 3) drawing ``letter`` (F, B, L or R) upright in the xy plane.

    The Motion-sphere's Front/Back/Left/Right marks as strokes instead of text labels: they
    join the grid's single line-segment node, where a text label costs the software renderer
    more than a whole sphere (``benchmarks/bench_viewer.py --browser``).  The plane faces +z,
    the viewer's side of the scene, so the letters read left to right.
    """
    segs = []
    for stroke in _LETTERS[letter]:
        pts = np.asarray(stroke, dtype=np.float64)
        segs.append(np.stack([pts[:-1], pts[1:]], axis=1))
    uv = (np.concatenate(segs) - (0.325, 0.5)) * height
    xyz = np.concatenate([uv, np.zeros(uv.shape[:2] + (1,))], axis=-1)
    return (xyz + np.asarray(centre, dtype=np.float64)).astype(np.float32)

