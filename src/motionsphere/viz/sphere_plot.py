"""Publication figures of the Motion-sphere (paper §III, Figs. 1–10).

A segment's Motion-sphere is the unit sphere of bone directions in its **parent's** frame.  A
frame's sphere point is ŵ = q_rel v̂ q_rel⁻¹ (paper eq. 1, :func:`motionsphere.sphere.direction`);
the swing is drawn as the trajectory of ŵ over time and the twist τ (the rotation about the bone
left after the shortest swing from the attention pose, :func:`motionsphere.sphere.segment_angles`)
as the colour of beads on it.  The sphere is drawn in the map frame of
:meth:`~motionsphere.skeleton.Skeleton.sphere_basis` — rows *front, left, up* of the attention
pose seen from the parent — so a point ŵ is plotted at ``(ŵ·front, ŵ·left, ŵ·up)``, its latitude
is asin(ŵ·up) and its longitude atan2(ŵ·left, ŵ·front) (paper eq. 4–5,
:func:`motionsphere.sphere.latitude_longitude`), and the 10°×10° grid is the paper's UV grid.
In the attention pose limbs sit at the south pole and pelvis, chest and head at the north pole.

The kinematically constrained area (KCA) of ``constraints[segment].region`` is highlighted and
the unconstrained area (KUA) darkened (paper Fig. 2) by evaluating ``region.contains`` on a mesh of
sphere points; the region's border is drawn from ``region.boundary``.

matplotlib's 3-D axes have no depth test, so the sphere is orthographic and opaque and
everything on it is split by the sign of ``p·v`` (``v`` the unit vector towards the camera):
the visible half is drawn over the surface, the hidden half faint and dashed (trajectory, beads)
or not at all (grid).  Draw order is set explicitly (``computed_zorder = False``).

The grid is labelled every 30° like a map's graticule, where the labels cover no data: each
meridian facing the camera is labelled where it leaves the disc, just outside the rim (the
four sides of the parent by name: Front 0°, Left 90°, Back 180°, Right −90°), and the
parallels from the camera's pole to 30° beyond the equator just inside the rim, boxed, on the
side with less trajectory and KCA.  The legend has an entry for each kind of mark a panel drew,
styled as drawn (the trajectory's colour named).  The markers of the
attention pose, the first and the last frame are nested — each drawn smaller than the one
under it, the middle one hollow — so all three show when they coincide.

matplotlib is imported inside the functions; figures are made with
:class:`matplotlib.figure.Figure` on an Agg canvas, so pyplot's global state and any interactive
backend a notebook uses stay untouched.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import sphere
from ..motion import Motion
from ..skeleton import PAPER_ALIASES, Skeleton

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.cm import ScalarMappable
    from matplotlib.figure import Figure

#: Camera azimuth (degrees, about the sphere's up axis, from its front) of each named side.
SIDES: dict[str, float] = {"front": 0.0, "left": 90.0, "back": 180.0, "right": -90.0}
#: Camera elevation (degrees) above the equator, towards the attention-pose pole so it is seen.
ELEVATION_DEG = 20.0
#: Highlighted kinematically constrained area (KCA) and darkened unconstrained area (KUA).
KCA_COLOR = "#ffd84d"
KUA_COLOR = "#464c55"
#: Sphere colour when no constraints are drawn.
PLAIN_COLOR = "#e6eaf0"
GRID_COLOR = "#8c939c"
BOUNDARY_COLOR = "#a36f00"
TRAJECTORY_COLOR = "#111111"
#: Name of :data:`TRAJECTORY_COLOR` in the legend.
TRAJECTORY_COLOR_NAME = "black"
LABEL_COLOR = "#1d2530"
FIRST_COLOR = "#2ca02c"
#: Marker sizes (points², as ``scatter``'s ``s``), from the bottom of the stack to the top.
REST_SIZE, LAST_SIZE, FIRST_SIZE = 240.0, 100.0, 40.0
#: Diverging colormap for twist, centred at 0°.
TWIST_CMAP = "coolwarm"
#: Lambert shading of the surface: brightness runs from ``1 - SHADE`` (rim) to 1 (facing light).
SHADE = 0.22
#: Default size of one sphere panel, inches (width, height), before colour bar and legend.
SPHERE_SIZE_IN = 5.0
#: Without key frames, beads are spaced this far (degrees of swing + half the twist change) …
BEAD_SPACING_DEG = 3.0
#: … and there are at most this many.
MAX_BEADS = 80
SUFFIXES = (".png", ".svg", ".pdf")

_GRID_STEP_DEG = 10.0
#: A trajectory longer than this (degrees travelled) is drawn thin: many passes over one arc.
THIN_TRAVEL_DEG = 1500.0
#: Step of the grid's angle labels (degrees) and the parallels that get one.
_LABEL_STEP_DEG = 30
_LABEL_LATS_DEG = (-60, -30, 0, 30, 60)
_SIDE_NAMES = {0: "Front", 90: "Left", 180: "Back", -90: "Right"}
_MESH_STEP_DEG = 3.0
_SUPERSAMPLE = 3


@dataclass(frozen=True)
class SpherePlot:
    """What :func:`plot_sphere` drew: the side it was seen from, the twist colour scale, and
    ``drawn``, the labels of the legend entries (:func:`legend_handles`) it has artists for."""

    view: str
    mappable: ScalarMappable
    twist_limit_deg: float
    constrained: bool
    drawn: tuple[str, ...] = ()


# ---------------------------------------------------------------------------------- geometry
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


def _map_points(w: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """Parent-frame directions → map coordinates (front, left, up)."""
    return np.asarray(w, dtype=np.float64) @ basis.T


def _from_lat_lon(lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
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


def _split_polyline(points: np.ndarray, v: np.ndarray) -> tuple[list, list]:
    """Visible and hidden runs of a polyline (segments judged by their midpoint's side)."""
    points = np.asarray(points, dtype=np.float64)
    if len(points) < 2:
        return [], []
    s = points @ v
    mid = 0.5 * (s[1:] + s[:-1])
    ok = np.isfinite(mid)
    return _runs(points, ok & (mid >= 0.0)), _runs(points, ok & (mid < 0.0))


def _grid_lines(step_deg: float = _GRID_STEP_DEG) -> list[tuple[np.ndarray, bool]]:
    """The latitude/longitude grid as ``(polyline, major)``; major: equator and the four sides."""
    lines = []
    lon = np.deg2rad(np.linspace(-180.0, 180.0, 361))
    for lat_deg in np.arange(-90.0 + step_deg, 90.0, step_deg):
        lines.append((_from_lat_lon(np.full_like(lon, np.deg2rad(lat_deg)), lon), lat_deg == 0))
    lat = np.deg2rad(np.linspace(-90.0, 90.0, 181))
    for lon_deg in np.arange(-180.0, 180.0, step_deg):
        major = lon_deg % 90.0 == 0.0
        lines.append((_from_lat_lon(lat, np.full_like(lat, np.deg2rad(lon_deg))), major))
    return lines


def _region_of(constraints: Any, segment: str) -> Any:
    """``constraints[segment].region`` or ``None`` when the set has nothing for the segment."""
    if constraints is None:
        return None
    try:
        entry = constraints[segment]
    except (KeyError, IndexError):
        return None
    return getattr(entry, "region", entry)


def _cells(la0: np.ndarray, lo0: np.ndarray, step: float) -> np.ndarray:
    """Corner points (N, 4, 3) of latitude/longitude cells with lower corners (la0, lo0)."""
    return np.stack(
        [
            _from_lat_lon(la0, lo0),
            _from_lat_lon(la0, lo0 + step),
            _from_lat_lon(la0 + step, lo0 + step),
            _from_lat_lon(la0 + step, lo0),
        ],
        axis=1,
    )


def _coverage(
    region: Any, basis: np.ndarray, la0: np.ndarray, lo0: np.ndarray, step: float
) -> np.ndarray:
    """Fraction of ``_SUPERSAMPLE²`` sample points of each cell inside the region."""
    k = _SUPERSAMPLE
    offs = (np.arange(k) + 0.5) / k * step
    lat = np.broadcast_to(la0[:, None, None] + offs[None, :, None], (len(la0), k, k))
    lon = np.broadcast_to(lo0[:, None, None] + offs[None, None, :], (len(la0), k, k))
    samples = _from_lat_lon(lat, lon).reshape(-1, 3)
    inside = np.asarray(region.contains(samples @ basis), dtype=bool)
    return inside.reshape(len(la0), k * k).mean(axis=1)


def _surface(v: np.ndarray, basis: np.ndarray, region: Any) -> tuple[np.ndarray, np.ndarray]:
    """Quads (N, 4, 3) of the visible half of the sphere and their RGBA colours (N, 4).

    A mesh of ``_MESH_STEP_DEG`` cells; a cell's KCA coverage is the fraction of
    ``_SUPERSAMPLE²`` sample points inside the region.  Cells on the border (partly covered)
    are split into ``_SUPERSAMPLE²`` sub-cells with their own coverage, so the border is
    resolved to a third of a cell and anti-aliased.  The colour mixes KCA and KUA by coverage
    and is Lambert-shaded by a light slightly above the camera.
    """
    from matplotlib.colors import to_rgb

    step = np.deg2rad(_MESH_STEP_DEG)
    lat_edges = np.arange(-np.pi / 2, np.pi / 2 - 1e-9, step)
    lon_edges = np.arange(-np.pi, np.pi - 1e-9, step)
    la0, lo0 = (g.ravel() for g in np.meshgrid(lat_edges, lon_edges, indexing="ij"))
    keep = _from_lat_lon(la0 + step / 2, lo0 + step / 2) @ v > -0.15  # margin past the rim
    la0, lo0 = la0[keep], lo0[keep]
    sizes = np.full(len(la0), step)
    if region is None:
        frac = np.ones(len(la0))
        kca = np.array(to_rgb(PLAIN_COLOR))
    else:
        frac = _coverage(region, basis, la0, lo0, step)
        border = (frac > 0.0) & (frac < 1.0)
        k = _SUPERSAMPLE
        sub = step / k
        offs = np.arange(k) * sub
        bl = (la0[border][:, None, None] + offs[None, :, None] + 0.0 * offs[None, None, :]).ravel()
        bo = (lo0[border][:, None, None] + offs[None, None, :] + 0.0 * offs[None, :, None]).ravel()
        la0 = np.concatenate([la0[~border], bl])
        lo0 = np.concatenate([lo0[~border], bo])
        frac = np.concatenate([frac[~border], _coverage(region, basis, bl, bo, sub)])
        sizes = np.concatenate([sizes[~border], np.full(len(bl), sub)])
        kca = np.array(to_rgb(KCA_COLOR))
    quads = np.concatenate([_cells(la0[sizes == s], lo0[sizes == s], s) for s in np.unique(sizes)])
    order = np.concatenate([np.flatnonzero(sizes == s) for s in np.unique(sizes)])
    frac = frac[order][:, None]
    centre = quads.mean(axis=1)
    centre /= np.linalg.norm(centre, axis=1, keepdims=True)
    base = frac * kca + (1.0 - frac) * np.array(to_rgb(KUA_COLOR))
    up = np.array([0.0, 0.0, 1.0])
    light = v + 0.6 * (up - np.dot(up, v) * v)
    light /= np.linalg.norm(light)
    shade = 1.0 - SHADE + SHADE * np.clip(centre @ light, 0.0, 1.0)
    rgba = np.concatenate([base * shade[:, None], np.ones((len(base), 1))], axis=1)
    return quads, rgba


# --------------------------------------------------------------------------------- helpers
def _as_local(motion_or_local: Motion | np.ndarray, skeleton: Skeleton | None):
    """Relative orientations (T, S, 4) and the skeleton of a Motion or an array."""
    if isinstance(motion_or_local, Motion):
        return motion_or_local.local(), skeleton or motion_or_local.skeleton
    local = np.asarray(motion_or_local, dtype=np.float64)
    if skeleton is None:
        raise ValueError("a skeleton is needed with an array of relative orientations")
    if local.ndim != 3 or local.shape[1:] != (len(skeleton), 4):
        raise ValueError(f"local orientations must be (T, {len(skeleton)}, 4), got {local.shape}")
    return local, skeleton


def frame_indices(frames: slice | Sequence[int] | np.ndarray | None, n_frames: int) -> np.ndarray:
    """Frame numbers selected by ``frames`` (None: all; a slice; or indices), validated."""
    if frames is None:
        return np.arange(n_frames)
    if isinstance(frames, slice):
        idx = np.arange(n_frames)[frames]
    else:
        idx = np.asarray(frames, dtype=int).ravel()
        if idx.size and (idx.min() < 0 or idx.max() >= n_frames):
            raise ValueError(f"frames must lie in 0..{n_frames - 1}")
    if idx.size == 0:
        raise ValueError("no frames selected")
    return idx


def _bead_frames(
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


def _thin_trajectory(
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


def _nice_limit(twist_deg: np.ndarray) -> float:
    """Symmetric colour limit: max |τ| rounded up to 10°, at least 10°."""
    finite = np.abs(twist_deg[np.isfinite(twist_deg)])
    top = float(finite.max()) if finite.size else 0.0
    return max(10.0, 10.0 * np.ceil(top / 10.0 - 1e-9))


def segment_label(skeleton: Skeleton, segment: str) -> str:
    """``"right lower leg (b7)"`` — the canonical name with the paper's index when it has one."""
    name = skeleton.resolve(segment)
    alias = next((k for k, v in PAPER_ALIASES.items() if v == name), None)
    pretty = name.replace("_", " ")
    return f"{pretty} ({alias})" if alias else pretty


# ------------------------------------------------------------------------------- drawing
def plot_sphere(
    ax: Axes,
    local: np.ndarray,
    skeleton: Skeleton,
    segment: str,
    *,
    frames: slice | Sequence[int] | np.ndarray | None = None,
    keyframes: Sequence[int] | np.ndarray | None = None,
    constraints: Any = None,
    view: str = "auto",
    title: str | None = None,
    twist_limit_deg: float | None = None,
    colorbar: bool = True,
    rest_label: bool = True,
    thin_trajectory: bool | None = None,
) -> SpherePlot:
    """Draw the Motion-sphere of ``segment`` on a 3-D axes (paper §III, Fig. 1(b, d)).

    Parameters
    ----------
    ax : a matplotlib 3-D axes (``fig.add_subplot(projection="3d")``); it is set to an
        orthographic, equal-aspect view with the axis box hidden.
    local : (T, S, 4) relative orientations q_rel = R_p⁻¹ R_c (:meth:`Motion.local`).
    skeleton, segment : the segment (canonical name or paper alias such as ``"b7"``).
    frames : frames drawn (trajectory and, without key frames, beads); None for all.
    keyframes : frame numbers that get beads (numbered when there are at most 12); default:
        every shown frame, thinned to :data:`MAX_BEADS`.
    constraints : a constraint set; ``constraints[segment].region`` gives the KCA
        (``region.contains(w)``, ``region.boundary(n)``).  None draws a plain sphere.
    view : ``"front"``, ``"back"``, ``"left"``, ``"right"`` (the side the camera is on, relative
        to the parent) or ``"auto"`` (:func:`choose_view` on the shown trajectory).
    title : axes title; a second line names the side it is seen from.
    twist_limit_deg : symmetric limit of the twist colour scale (default: max |τ| rounded up to
        10°); pass the same value to panels that are compared.
    colorbar : add a colour bar for the twist to the axes' figure.
    rest_label : write "attention pose" beside its marker.
    thin_trajectory : draw the trajectory thin (many passes over the same arc); None decides
        by its length (over 1500° travelled); pass one value to panels that are compared.

    Returns
    -------
    SpherePlot : the side used, the twist ``ScalarMappable`` (for a shared colour bar), the
        colour limit, whether a KCA was drawn and which legend entries have artists.
    """
    import matplotlib.patheffects as pe
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    if getattr(ax, "name", "") != "3d":
        raise ValueError('plot_sphere needs a 3-D axes: fig.add_subplot(projection="3d")')
    segment = skeleton.resolve(segment)
    local = np.asarray(local, dtype=np.float64)
    n_frames = local.shape[0]
    shown = frame_indices(frames, n_frames)

    basis = skeleton.sphere_basis(segment)
    rest = _map_points(skeleton.rest_direction(segment), basis)
    up_sign = -1.0 if rest[2] < 0 else 1.0
    angles = sphere.segment_angles(local, skeleton, segment)
    points = _map_points(angles.direction, basis)  # (T, 3) map coordinates, NaN if missing
    twist_deg = np.rad2deg(angles.twist)
    beads = _bead_frames(shown, keyframes, n_frames, points, twist_deg)

    if view == "auto":
        view = choose_view(points[shown], up_sign)
    if view not in SIDES:
        raise ValueError(f"view must be 'auto' or one of {', '.join(SIDES)}, got {view!r}")
    v = view_vector(view, up_sign)
    limit = float(twist_limit_deg) if twist_limit_deg else _nice_limit(twist_deg[shown])
    norm = Normalize(vmin=-limit, vmax=limit)
    mappable = ScalarMappable(norm=norm, cmap=TWIST_CMAP)

    # --- axes: orthographic, equal aspect, no box; draw order by zorder (no depth sorting)
    ax.set_proj_type("ortho")
    ax.view_init(elev=ELEVATION_DEG * up_sign, azim=SIDES[view])
    r = 1.22
    ax.set_xlim(-r, r)
    ax.set_ylim(-r, r)
    ax.set_zlim(-r, r)
    ax.set_box_aspect((1, 1, 1), zoom=1.55)
    ax.set_axis_off()
    ax.computed_zorder = False

    # --- surface with KCA/KUA shading (rasterized: vector output stays small)
    region = _region_of(constraints, segment)
    quads, rgba = _surface(v, basis, region)
    surf = Poly3DCollection(quads, facecolors=rgba, edgecolors=rgba, linewidths=0.3, zorder=1,
                            label="KCA/KUA" if region is not None else None)
    surf.set_rasterized(True)
    ax.add_collection3d(surf)

    # silhouette
    a = np.cross(v, [0.0, 0.0, 1.0])
    a /= np.linalg.norm(a)
    b = np.cross(v, a)
    t = np.linspace(0.0, 2 * np.pi, 361)
    rim = np.cos(t)[:, None] * a + np.sin(t)[:, None] * b
    ax.plot(*rim.T, color="#2b2f36", lw=1.0, zorder=2)

    # --- grid, visible half only (the opaque sphere hides the rest)
    minor, major = [], []
    for line, is_major in _grid_lines():
        front_runs, _ = _split_polyline(line * 1.001, v)
        (major if is_major else minor).extend(front_runs)
    _add_lines(
        ax, Line3DCollection(minor, colors=GRID_COLOR, linewidths=0.45, alpha=0.75, zorder=3)
    )
    _add_lines(ax, Line3DCollection(major, colors=GRID_COLOR, linewidths=1.0, alpha=0.95, zorder=3))

    # --- KCA border
    if region is not None and hasattr(region, "boundary"):
        border = []
        for poly in region.boundary(180):
            poly = np.asarray(poly, dtype=np.float64)
            if len(poly) > 1:
                border.extend(_split_polyline(_map_points(poly, basis) * 1.002, v)[0])
        if border:
            _add_lines(
                ax, Line3DCollection(border, colors=BOUNDARY_COLOR, linewidths=1.3, zorder=4)
            )

    # --- angle labels every 30°, off the data: meridians outside the rim, parallels inside it
    crowd = points[shown]
    if region is not None:
        crowd = np.concatenate([crowd, _region_samples(region, basis)])
    _angle_labels(ax, v, SIDES[view], crowd)
    screen_right, screen_up = _screen_frame(v)

    # --- trajectory (all shown frames; NaN frames break the line)
    traj, travelled = _thin_trajectory(points[shown])
    busy = travelled > THIN_TRAVEL_DEG if thin_trajectory is None else bool(thin_trajectory)
    style = trajectory_style(busy)
    vis_runs, hid_runs = _split_polyline(traj * 1.003, v)
    drawn = ["swing trajectory"] if vis_runs else []
    hidden = Line3DCollection(hid_runs, colors=style["color"], linewidths=style["hidden_lw"],
                              ls="--", alpha=0.35, zorder=6, label="hidden side")  # fmt: skip
    _add_lines(ax, hidden)
    line = Line3DCollection(vis_runs, colors=style["color"], linewidths=style["lw"], zorder=7,
                            alpha=style["alpha"], label="swing trajectory")  # fmt: skip
    line.set_path_effects([pe.withStroke(foreground="white", **style["halo"])])
    _add_lines(ax, line)

    # --- beads coloured by twist
    bp, bt = points[beads], twist_deg[beads]
    ok = np.all(np.isfinite(bp), axis=1) & np.isfinite(bt)
    vis = ok & (bp @ v >= 0.0)
    hid = ok & ~vis
    common = {"cmap": TWIST_CMAP, "norm": norm, "depthshade": False, "edgecolors": "#1a1a1a"}
    if hid_runs or hid.any():
        drawn.append("hidden side")
    if hid.any():
        ax.scatter(
            *(bp[hid] * 1.004).T, c=bt[hid], s=14, alpha=0.35, linewidths=0.3, zorder=8, **common
        )
    if vis.any():
        ax.scatter(*(bp[vis] * 1.004).T, c=bt[vis], s=34, linewidths=0.5, zorder=9, **common)
    if keyframes is not None and 0 < len(beads) <= 12:
        for k, (p, good) in enumerate(zip(bp, ok, strict=True), start=1):
            if not good:
                continue
            seen = p @ v >= 0.0
            ax.text(
                *(p + 0.06 * screen_right),
                str(k),
                fontsize=9,
                ha="left",
                va="center",
                color="#111111",
                alpha=1.0 if seen else 0.4,
                zorder=10,
            )

    # --- attention pose, last and first frame, nested: each smaller than the one under it and
    # the middle one hollow, so all three show when a capture starts and ends at rest
    _marker(ax, rest, v, "*", REST_SIZE, "white", zorder=11, label="attention pose")
    drawn.append("attention pose")
    if rest_label:
        # beyond the marker, away from the sphere's centre: off the disc, where no data is
        ax.text(
            *(rest + 0.17 * up_sign * screen_up),
            "attention pose",
            fontsize=9,
            ha="center",
            va="center",
            color="#111111",
            zorder=11,
            bbox={"boxstyle": "round,pad=0.12", "fc": "white", "ec": "none", "alpha": 0.7},
        )
    finite = shown[np.all(np.isfinite(points[shown]), axis=1)]
    if finite.size:
        _marker(ax, points[finite[-1]], v, "s", LAST_SIZE, "none", zorder=12, label="last frame")
        _marker(ax, points[finite[0]], v, "^", FIRST_SIZE, FIRST_COLOR, zorder=13,
                label="first frame")  # fmt: skip
        drawn += ["last frame", "first frame"]
    if region is not None:
        drawn += ["KCA", "KUA"]

    if title is not None:
        where = f"seen from the {view}"
        ax.set_title(f"{title}\n{where}" if title else where, fontsize=12, pad=0)
    if colorbar:
        _twist_colorbar(ax.figure, mappable, ax, shrink=0.62, pad=0.02)
    return SpherePlot(view=view, mappable=mappable, twist_limit_deg=limit,
                      constrained=region is not None, drawn=tuple(drawn))  # fmt: skip


def _twist_colorbar(fig: Figure, mappable: ScalarMappable, ax: Any, **kw: Any) -> Any:
    """The twist colour bar: whole-degree ticks, symmetric about 0."""
    from matplotlib.ticker import MaxNLocator

    bar = fig.colorbar(mappable, ax=ax, label="twist τ (°)", **kw)
    bar.locator = MaxNLocator(nbins=6, steps=[1, 2, 5, 10], integer=True, symmetric=True)
    bar.update_ticks()
    return bar


def _add_lines(ax: Axes, collection: Any) -> None:
    """Add a Line3DCollection unless it is empty (matplotlib cannot autoscale an empty one)."""
    if len(collection.get_segments()) or len(getattr(collection, "_segments3d", [])):
        ax.add_collection3d(collection, autolim=False)


def _marker(
    ax: Axes, p: np.ndarray, v: np.ndarray, marker: str, size: float, color: str, zorder: int,
    label: str,
) -> None:
    seen = float(p @ v) >= 0.0
    ax.scatter(
        *(np.asarray(p) * 1.005)[:, None],
        marker=marker,
        s=size,
        c=color,
        edgecolors="#111111",
        linewidths=1.5 if color == "none" else 1.0,
        depthshade=False,
        alpha=1.0 if seen else 0.4,
        zorder=zorder,
        label=label,
    )


def trajectory_style(thin: bool) -> dict[str, Any]:
    """How the visible swing trajectory is drawn (and shown in the legend): colour, width,
    opacity and the white halo that lifts it off the dark KUA; ``thin`` for long captures."""
    if thin:
        return {"color": TRAJECTORY_COLOR, "lw": 0.7, "alpha": 0.9, "hidden_lw": 0.6,
                "halo": {"linewidth": 1.5, "alpha": 0.35}}  # fmt: skip
    return {"color": TRAJECTORY_COLOR, "lw": 1.6, "alpha": 1.0, "hidden_lw": 1.0,
            "halo": {"linewidth": 3.4, "alpha": 0.8}}  # fmt: skip


def legend_handles(drawn: Sequence[str], thin_trajectory: bool = False) -> list:
    """Legend entries (proxy artists) of a Motion-sphere figure for the things ``drawn``
    (:attr:`SpherePlot.drawn`), styled as they are drawn."""
    import matplotlib.patheffects as pe
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    style = trajectory_style(thin_trajectory)
    line = Line2D([], [], color=style["color"], lw=style["lw"], alpha=style["alpha"],
                  label=f"swing trajectory ({TRAJECTORY_COLOR_NAME})")  # fmt: skip
    line.set_path_effects([pe.withStroke(foreground="white", **style["halo"])])
    ms = {name: float(np.sqrt(s)) for name, s in
          (("rest", REST_SIZE), ("last", LAST_SIZE), ("first", FIRST_SIZE))}  # fmt: skip
    entries = {
        "swing trajectory": line,
        "hidden side": Line2D([], [], color=style["color"], lw=style["hidden_lw"], ls="--",
                              alpha=0.35, label="trajectory behind the sphere"),  # fmt: skip
        "attention pose": Line2D([], [], ls="", marker="*", ms=ms["rest"], mfc="white",
                                 mec="#111111", label="attention pose"),  # fmt: skip
        "first frame": Line2D([], [], ls="", marker="^", ms=ms["first"], mfc=FIRST_COLOR,
                              mec="#111111", label="first frame"),  # fmt: skip
        "last frame": Line2D([], [], ls="", marker="s", ms=ms["last"], mfc="none",
                             mec="#111111", mew=1.5, label="last frame"),  # fmt: skip
        "KCA": Patch(fc=KCA_COLOR, ec=BOUNDARY_COLOR, label="KCA"),
        "KUA": Patch(fc=KUA_COLOR, ec="none", label="KUA"),
    }
    return [handle for key, handle in entries.items() if key in drawn]


# ------------------------------------------------------------------------------ labels
def _screen_frame(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (map coordinates) of screen right and screen up for the camera at ``v``."""
    right = np.cross([0.0, 0.0, 1.0], v)
    right /= np.linalg.norm(right)
    return right, np.cross(v, right)


def _region_samples(region: Any, basis: np.ndarray, step_deg: float = 5.0) -> np.ndarray:
    """Map points of a ``step_deg`` latitude/longitude mesh that lie inside the KCA."""
    lat, lon = np.meshgrid(np.deg2rad(np.arange(-90.0 + step_deg / 2, 90.0, step_deg)),
                           np.deg2rad(np.arange(-180.0, 180.0, step_deg)))  # fmt: skip
    pts = _from_lat_lon(lat.ravel(), lon.ravel())
    return pts[np.asarray(region.contains(pts @ basis), dtype=bool)]


def _angle_labels(ax: Axes, v: np.ndarray, azim_deg: float, crowd: np.ndarray) -> list:
    """Label the grid every :data:`_LABEL_STEP_DEG` degrees, where the labels cover no data.

    Camera elevation ``e`` (``sin e = v_up``), azimuth ``a``.  A meridian at longitude λ leaves
    the disc where ``p·v = 0``: at latitude ``atan(−cos e cos(λ − a) / sin e)``; meridians with
    ``|λ − a| ≤ 90°`` face the camera and get their label just outside the rim there.  A
    parallel at latitude φ meets the rim where ``cos(λ − a) = −tan e tan φ``; its label sits
    just inside the rim on the screen side (left or right) with fewer ``crowd`` points (map
    coordinates of trajectory and KCA samples) near the rim; the parallels from the camera's
    pole up to 30° beyond the equator are labelled.  Returns the text artists.
    """
    right, up = _screen_frame(v)
    e, a = np.arcsin(v[2]), np.deg2rad(azim_deg)
    texts = []
    for lon in range(-180, 180, _LABEL_STEP_DEG):
        rel = np.deg2rad(lon) - a
        if np.cos(rel) < -1e-9:
            continue
        p = _from_lat_lon(np.arctan(-np.cos(e) * np.cos(rel) / np.sin(e)), np.deg2rad(lon))
        lon = 180 if lon == -180 else lon
        deg, name = f"{lon}°".replace("-", "\u2212"), _SIDE_NAMES.get(lon)
        theta = np.arctan2(p @ up, p @ right)
        c, s = np.cos(theta), np.sin(theta)
        ha = "left" if c > 0.1 else "right" if c < -0.1 else "center"
        texts.append(ax.text(
            *(p * 1.045), deg if name is None else f"{name}\n{deg}",
            ha=ha, va="bottom" if s > 0.35 else "top" if s < -0.35 else "center",
            multialignment=ha, fontsize=9 if name else 8, color=LABEL_COLOR,
            fontweight="bold" if name else "normal", zorder=5,
        ))  # fmt: skip
    crowd = crowd[np.all(np.isfinite(crowd), axis=1)]
    x = (crowd @ right)[crowd @ v > 0.0]
    side = -1.0 if np.sum(x < -0.5) <= np.sum(x > 0.5) else 1.0
    for lat in _LABEL_LATS_DEG:
        c = -np.tan(e) * np.tan(np.deg2rad(lat))
        if abs(c) >= 1.0 or (lat * v[2] < 0.0 and abs(lat) >= 60):
            # one around the visible pole never reaches the rim; the 60° parallel beyond the
            # equator is a sliver along the rim, its label would sit among the meridians'
            continue
        p = _from_lat_lon(np.deg2rad(lat), a + side * np.arccos(c))
        sx, sy = p @ right - side * 0.035, p @ up
        q = sx * right + sy * up + np.sqrt(max(0.0, 1.0 - sx * sx - sy * sy)) * v
        texts.append(ax.text(
            *(q * 1.006), f"{lat}°".replace("-", "\u2212"), ha="left" if side < 0 else "right",
            va="center", fontsize=8, color=LABEL_COLOR, zorder=5,
            bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.85},
        ))  # fmt: skip
    return texts


# ------------------------------------------------------------------------------- figures
def new_figure(width_in: float, height_in: float) -> Figure:
    """A constrained-layout :class:`~matplotlib.figure.Figure` on an Agg canvas (no pyplot)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def figure_size(n_spheres: int) -> tuple[float, float]:
    """Default (width, height) in inches of a figure with ``n_spheres`` panels."""
    return ((SPHERE_SIZE_IN + 0.6) * n_spheres + 0.9, SPHERE_SIZE_IN + 0.6)


def save_figure(fig: Figure, path: str | os.PathLike[str], dpi: float = 150) -> Path:
    """Save ``fig`` atomically as PNG, SVG or PDF (by suffix) at its exact size.

    The layout engine has already fitted everything inside the figure, so no ``bbox_inches``
    cropping is used and a PNG is exactly ``figsize × dpi`` pixels.
    """
    path = Path(path)
    fmt = path.suffix.lower()
    if fmt not in SUFFIXES:
        raise ValueError(f"{path}: figures are saved as {', '.join(SUFFIXES)}")
    fmt = fmt[1:]
    meta = {
        "png": {"Software": "motionsphere"},
        "svg": {"Date": None},
        "pdf": {"CreationDate": None, "Creator": "motionsphere"},
    }[fmt]
    from ..io.atomic import atomic_write

    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format=fmt, dpi=dpi, metadata=meta)
    return path


def plot_sphere_figure(
    motion_or_local: Motion | np.ndarray,
    skeleton: Skeleton | None,
    segment: str,
    path: str | os.PathLike[str],
    *,
    edited: Motion | np.ndarray | None = None,
    frames: slice | Sequence[int] | np.ndarray | None = None,
    keyframes: Sequence[int] | np.ndarray | None = None,
    constraints: Any = None,
    view: str = "auto",
    dpi: float = 150,
    title: str | None = None,
) -> Path:
    """Save a Motion-sphere figure of ``segment``: SHMD alone, or SHMD and EHMD side by side.

    The figure is :func:`motion_sphere_figure`'s; this checks the suffix first, so a bad
    ``path`` fails before any drawing, and writes the file atomically.

    Parameters
    ----------
    motion_or_local : the capture (a :class:`~motionsphere.motion.Motion`, or relative
        orientations (T, S, 4) with ``skeleton``).
    skeleton : the skeleton; None takes the Motion's.
    segment : canonical name or paper alias (``"b7"``); unknown names raise ``KeyError``.
    path : ``.png``, ``.svg`` or ``.pdf``; written atomically.
    edited : the edited capture (EHMD, same frames); when given the panels are titled "SHMD"
        and "EHMD", seen from the same side and with one twist colour scale.
    frames, keyframes, constraints, view : as in :func:`plot_sphere`.
    dpi : resolution of the PNG (and of the rasterized sphere surface in SVG/PDF).
    title : figure title (default: the segment, e.g. "right lower leg (b7)").

    Returns
    -------
    Path : the file written.  A PNG is :func:`figure_size` × ``dpi`` pixels.
    """
    if Path(path).suffix.lower() not in SUFFIXES:
        raise ValueError(f"{path}: figures are saved as {', '.join(SUFFIXES)}")
    fig = motion_sphere_figure(
        motion_or_local, skeleton, segment, edited=edited, frames=frames, keyframes=keyframes,
        constraints=constraints, view=view, title=title,
    )  # fmt: skip
    return save_figure(fig, path, dpi=dpi)


def motion_sphere_figure(
    motion_or_local: Motion | np.ndarray,
    skeleton: Skeleton | None,
    segment: str,
    *,
    edited: Motion | np.ndarray | None = None,
    frames: slice | Sequence[int] | np.ndarray | None = None,
    keyframes: Sequence[int] | np.ndarray | None = None,
    constraints: Any = None,
    view: str = "auto",
    title: str | None = None,
) -> Figure:
    """The :class:`~matplotlib.figure.Figure` that :func:`plot_sphere_figure` saves (same
    parameters but ``path`` and ``dpi``): one 3-D axes per panel, a shared twist colour bar
    and one legend below the panels with an entry for each kind of mark a panel drew."""
    local, skeleton = _as_local(motion_or_local, skeleton)
    segment = skeleton.resolve(segment)
    panels = [("SHMD" if edited is not None else "", local)]
    if edited is not None:
        local_e, _ = _as_local(edited, skeleton)
        if local_e.shape != local.shape:
            raise ValueError(f"edited capture has shape {local_e.shape}, expected {local.shape}")
        panels.append(("EHMD", local_e))

    shown = frame_indices(frames, local.shape[0])
    basis = skeleton.sphere_basis(segment)
    up_sign = -1.0 if (_map_points(skeleton.rest_direction(segment), basis))[2] < 0 else 1.0
    twist = []
    pts = []
    for _, loc in panels:
        ang = sphere.segment_angles(loc[shown], skeleton, segment)
        twist.append(np.rad2deg(ang.twist))
        pts.append(_map_points(ang.direction, basis))
    if view == "auto":  # one side for all panels so they compare
        view = choose_view(np.concatenate(pts), up_sign)
    limit = _nice_limit(np.concatenate(twist))
    thin = any(_thin_trajectory(p)[1] > THIN_TRAVEL_DEG for p in pts)  # one line style

    fig = new_figure(*figure_size(len(panels)))
    axes = [fig.add_subplot(1, len(panels), k + 1, projection="3d") for k in range(len(panels))]
    result, drawn = None, set()
    for ax, (name, loc) in zip(axes, panels, strict=True):
        result = plot_sphere(
            ax,
            loc,
            skeleton,
            segment,
            frames=frames,
            keyframes=keyframes,
            constraints=constraints,
            view=view,
            title=name,
            twist_limit_deg=limit,
            colorbar=False,
            thin_trajectory=thin,
        )
        drawn.update(result.drawn)
    _twist_colorbar(fig, result.mappable, axes, shrink=0.6, pad=0.04, aspect=25)
    fig.suptitle(title or segment_label(skeleton, segment), fontsize=13)
    fig.legend(
        handles=legend_handles(sorted(drawn), thin),
        loc="outside lower center",
        ncol=7 if len(panels) > 1 else 4,
        fontsize=9,
        frameon=False,
    )
    return fig
