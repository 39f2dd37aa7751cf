"""Where things go on a Motion-sphere figure: pure numpy, no matplotlib.

The map frame (front, left, up), latitude/longitude, the camera of each named side and what it
sees (the sign of ``p·v``), the grid lines, the KCA coverage of mesh cells, the frames that get a
bead and the trajectory thinned for drawing (see :mod:`motionsphere.viz.sphere_plot`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

#: Camera azimuth (degrees, about the sphere's up axis, from its front) of each named side.
SIDES: dict[str, float] = {"front": 0.0, "left": 90.0, "back": 180.0, "right": -90.0}
#: Camera elevation (degrees) above the equator, towards the attention-pose pole so it is seen.
ELEVATION_DEG = 20.0
#: Without key frames, beads are spaced this far (degrees of swing + half the twist change) …
BEAD_SPACING_DEG = 3.0
#: … and there are at most this many.
MAX_BEADS = 80
_GRID_STEP_DEG = 10.0
SUPERSAMPLE = 3


def view_vector(side: str, up_sign: float = -1.0) -> np.ndarray:
    """Unit vector from the centre towards the camera, in sphere map coordinates.

    ``side`` is one of :data:`SIDES`; the camera is raised by :data:`ELEVATION_DEG` towards
    ``up_sign`` (−1: below the equator, where the limbs' south pole is).
    """
    azim = np.deg2rad(SIDES[side])
    elev = np.deg2rad(ELEVATION_DEG) * np.sign(up_sign or 1.0)
    return np.array([np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)])


def choose_view(points: np.ndarray, up_sign: float = -1.0) -> str:
    """The side that best shows ``points`` (N, 3 map coordinates; NaN rows ignored).

    Score of a side = Σ max(0, p·v): points on the visible half count, the more face-on the more.
    Ties (e.g. a segment that never leaves its pole) go to the first of front, back, right, left.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    points = points[np.all(np.isfinite(points), axis=1)]
    best, best_score = "front", -1.0
    for side in ("front", "back", "right", "left"):
        score = float(np.clip(points @ view_vector(side, up_sign), 0.0, None).sum())
        if score > best_score + 1e-9 * max(1.0, best_score):
            best, best_score = side, score
    return best


def map_points(w: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """Parent-frame directions → map coordinates (front, left, up)."""
    return np.asarray(w, dtype=np.float64) @ basis.T


def from_lat_lon(lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    """Map coordinates of latitude/longitude (radians)."""
    c = np.cos(lat)
    return np.stack([c * np.cos(lon), c * np.sin(lon), np.sin(lat)], axis=-1)


def _runs(points: np.ndarray, seg_mask: np.ndarray) -> list[np.ndarray]:
    """Polylines made of the consecutive segments ``i → i+1`` of ``points`` where the mask holds."""
    idx = np.flatnonzero(seg_mask)
    if idx.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) > 1)
    starts = np.r_[idx[0], idx[breaks + 1]]
    ends = np.r_[idx[breaks], idx[-1]]
    return [points[a : b + 2] for a, b in zip(starts, ends, strict=True)]


def split_polyline(points: np.ndarray, v: np.ndarray) -> tuple[list, list]:
    """Visible and hidden runs of a polyline (segments judged by their midpoint's side)."""
    points = np.asarray(points, dtype=np.float64)
    if len(points) < 2:
        return [], []
    s = points @ v
    mid = 0.5 * (s[1:] + s[:-1])
    ok = np.isfinite(mid)
    return _runs(points, ok & (mid >= 0.0)), _runs(points, ok & (mid < 0.0))


def grid_lines(step_deg: float = _GRID_STEP_DEG) -> list[tuple[np.ndarray, bool]]:
    """The latitude/longitude grid as ``(polyline, major)``; major: equator and the four sides."""
    lines = []
    lon = np.deg2rad(np.linspace(-180.0, 180.0, 361))
    for lat_deg in np.arange(-90.0 + step_deg, 90.0, step_deg):
        lines.append((from_lat_lon(np.full_like(lon, np.deg2rad(lat_deg)), lon), lat_deg == 0))
    lat = np.deg2rad(np.linspace(-90.0, 90.0, 181))
    for lon_deg in np.arange(-180.0, 180.0, step_deg):
        major = lon_deg % 90.0 == 0.0
        lines.append((from_lat_lon(lat, np.full_like(lat, np.deg2rad(lon_deg))), major))
    return lines


def region_of(constraints: Any, segment: str) -> Any:
    """``constraints[segment].region`` or ``None`` when the set has nothing for the segment."""
    if constraints is None:
        return None
    try:
        entry = constraints[segment]
    except (KeyError, IndexError):
        return None
    return getattr(entry, "region", entry)


def cells(la0: np.ndarray, lo0: np.ndarray, step: float) -> np.ndarray:
    """Corner points (N, 4, 3) of latitude/longitude cells with lower corners (la0, lo0)."""
    return np.stack(
        [
            from_lat_lon(la0, lo0),
            from_lat_lon(la0, lo0 + step),
            from_lat_lon(la0 + step, lo0 + step),
            from_lat_lon(la0 + step, lo0),
        ],
        axis=1,
    )


def coverage(
    region: Any, basis: np.ndarray, la0: np.ndarray, lo0: np.ndarray, step: float
) -> np.ndarray:
    """Fraction of ``SUPERSAMPLE²`` sample points of each cell inside the region."""
    k = SUPERSAMPLE
    offs = (np.arange(k) + 0.5) / k * step
    lat = np.broadcast_to(la0[:, None, None] + offs[None, :, None], (len(la0), k, k))
    lon = np.broadcast_to(lo0[:, None, None] + offs[None, None, :], (len(la0), k, k))
    samples = from_lat_lon(lat, lon).reshape(-1, 3)
    inside = np.asarray(region.contains(samples @ basis), dtype=bool)
    return inside.reshape(len(la0), k * k).mean(axis=1)


def screen_frame(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (map coordinates) of screen right and screen up for the camera at ``v``."""
    right = np.cross([0.0, 0.0, 1.0], v)
    right /= np.linalg.norm(right)
    return right, np.cross(v, right)


def region_samples(region: Any, basis: np.ndarray, step_deg: float = 5.0) -> np.ndarray:
    """Map points of a ``step_deg`` latitude/longitude mesh that lie inside the KCA."""
    lat, lon = np.meshgrid(np.deg2rad(np.arange(-90.0 + step_deg / 2, 90.0, step_deg)),
                           np.deg2rad(np.arange(-180.0, 180.0, step_deg)))  # fmt: skip
    pts = from_lat_lon(lat.ravel(), lon.ravel())
    return pts[np.asarray(region.contains(pts @ basis), dtype=bool)]


def bead_frames(
    shown: np.ndarray,
    keyframes: Sequence[int] | np.ndarray | None,
    n_frames: int,
    points: np.ndarray,
    twist_deg: np.ndarray,
) -> np.ndarray:
    """Frames that get a bead: the key frames, or shown frames spaced along the trajectory.

    Without key frames the beads are spaced by the distance travelled on the sphere plus half
    the change of twist (degrees), at least :data:`BEAD_SPACING_DEG` apart and at most
    :data:`MAX_BEADS` in all, so they neither pile up where the segment rests nor hide a twist
    that happens in place.
    """
    if keyframes is not None:
        kf = np.asarray(keyframes, dtype=int).ravel()
        if kf.size and (kf.min() < 0 or kf.max() >= n_frames):
            raise ValueError(f"key frames must lie in 0..{n_frames - 1}")
        return kf
    p, tw = points[shown], twist_deg[shown]
    step = np.degrees(np.arccos(np.clip(np.sum(p[1:] * p[:-1], axis=1), -1.0, 1.0)))
    step = step + 0.5 * np.abs(np.diff(tw))
    travelled = np.concatenate([[0.0], np.cumsum(np.nan_to_num(step))])
    spacing = max(BEAD_SPACING_DEG, travelled[-1] / MAX_BEADS)
    _, first = np.unique(np.floor(travelled / spacing), return_index=True)
    picked = np.union1d(first, [len(shown) - 1])
    return shown[picked]


def thinned_trajectory(
    points: np.ndarray, step_deg: float = 0.5, max_points: int = 8000
) -> tuple[np.ndarray, float]:
    """Points of the trajectory polyline, at least ``step_deg`` apart along it, and its length.

    A capture at 60 Hz moves a fraction of a degree per frame most of the time; keeping only
    points that advanced ``step_deg`` along the sphere keeps the drawn line exact to that
    resolution while the file stays small.  Missing frames (NaN) are kept: they break the line.
    Beyond ``max_points`` the kept points are thinned evenly.  Returns the points and the
    travelled length in degrees.
    """
    step = np.degrees(np.arccos(np.clip(np.sum(points[1:] * points[:-1], axis=1), -1.0, 1.0)))
    missing = ~np.all(np.isfinite(points), axis=1)
    travelled = np.concatenate([[0.0], np.cumsum(np.nan_to_num(step))])
    _, keep = np.unique(np.floor(travelled / step_deg), return_index=True)
    keep = np.union1d(keep, np.flatnonzero(missing))
    keep = np.union1d(keep, np.flatnonzero(missing[1:]))  # the points either side of a gap
    keep = np.union1d(keep, np.flatnonzero(missing[:-1]) + 1)
    keep = np.union1d(keep, [len(points) - 1])
    if len(keep) > max_points:
        keep = keep[np.unique(np.linspace(0, len(keep) - 1, max_points).round().astype(int))]
    return points[keep], float(travelled[-1])

