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

The pieces: :mod:`.sphere_plot_geometry` places things (pure numpy),
:mod:`.sphere_plot_marks` styles and draws each kind of mark, :mod:`.figures` makes and saves
the figure; this module draws a panel (:func:`plot_sphere`) and composes the figure.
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
from .figures import SUFFIXES, new_figure, save_figure
from .sphere_plot_geometry import (
    ELEVATION_DEG,
    SIDES,
    bead_frames,
    choose_view,
    grid_lines,
    map_points,
    region_of,
    region_samples,
    screen_frame,
    split_polyline,
    thinned_trajectory,
    view_vector,
)
from .sphere_plot_marks import (
    BOUNDARY_COLOR,
    FIRST_COLOR,
    FIRST_SIZE,
    GRID_COLOR,
    LAST_SIZE,
    REST_SIZE,
    TWIST_CMAP,
    add_lines,
    angle_labels,
    draw_marker,
    legend_handles,
    surface,
    trajectory_style,
    twist_colorbar,
)

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.cm import ScalarMappable
    from matplotlib.figure import Figure

#: Default size of one sphere panel, inches (width, height), before colour bar and legend.
SPHERE_SIZE_IN = 5.0
#: A trajectory longer than this (degrees travelled) is drawn thin: many passes over one arc.
THIN_TRAVEL_DEG = 1500.0


@dataclass(frozen=True)
class SpherePlot:
    """What :func:`plot_sphere` drew: the side it was seen from, the twist colour scale, and
    ``drawn``, the labels of the legend entries (:func:`legend_handles`) it has artists for."""

    view: str
    mappable: ScalarMappable
    twist_limit_deg: float
    constrained: bool
    drawn: tuple[str, ...] = ()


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
    rest = map_points(skeleton.rest_direction(segment), basis)
    up_sign = -1.0 if rest[2] < 0 else 1.0
    angles = sphere.segment_angles(local, skeleton, segment)
    points = map_points(angles.direction, basis)  # (T, 3) map coordinates, NaN if missing
    twist_deg = np.rad2deg(angles.twist)
    beads = bead_frames(shown, keyframes, n_frames, points, twist_deg)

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
    region = region_of(constraints, segment)
    quads, rgba = surface(v, basis, region)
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
    for line, is_major in grid_lines():
        front_runs, _ = split_polyline(line * 1.001, v)
        (major if is_major else minor).extend(front_runs)
    add_lines(
        ax, Line3DCollection(minor, colors=GRID_COLOR, linewidths=0.45, alpha=0.75, zorder=3)
    )
    add_lines(ax, Line3DCollection(major, colors=GRID_COLOR, linewidths=1.0, alpha=0.95, zorder=3))

    # --- KCA border
    if region is not None and hasattr(region, "boundary"):
        border = []
        for poly in region.boundary(180):
            poly = np.asarray(poly, dtype=np.float64)
            if len(poly) > 1:
                border.extend(split_polyline(map_points(poly, basis) * 1.002, v)[0])
        if border:
            add_lines(
                ax, Line3DCollection(border, colors=BOUNDARY_COLOR, linewidths=1.3, zorder=4)
            )

    # --- angle labels every 30°, off the data: meridians outside the rim, parallels inside it
    crowd = points[shown]
    if region is not None:
        crowd = np.concatenate([crowd, region_samples(region, basis)])
    angle_labels(ax, v, SIDES[view], crowd)
    screen_right, screen_up = screen_frame(v)

    # --- trajectory (all shown frames; NaN frames break the line)
    traj, travelled = thinned_trajectory(points[shown])
    busy = travelled > THIN_TRAVEL_DEG if thin_trajectory is None else bool(thin_trajectory)
    style = trajectory_style(busy)
    vis_runs, hid_runs = split_polyline(traj * 1.003, v)
    drawn = ["swing trajectory"] if vis_runs else []
    hidden = Line3DCollection(hid_runs, colors=style["color"], linewidths=style["hidden_lw"],
                              ls="--", alpha=0.35, zorder=6, label="hidden side")  # fmt: skip
    add_lines(ax, hidden)
    line = Line3DCollection(vis_runs, colors=style["color"], linewidths=style["lw"], zorder=7,
                            alpha=style["alpha"], label="swing trajectory")  # fmt: skip
    line.set_path_effects([pe.withStroke(foreground="white", **style["halo"])])
    add_lines(ax, line)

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
    draw_marker(ax, rest, v, "*", REST_SIZE, "white", zorder=11, label="attention pose")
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
        draw_marker(ax, points[finite[-1]], v, "s", LAST_SIZE, "none", zorder=12,
                    label="last frame")  # fmt: skip
        draw_marker(ax, points[finite[0]], v, "^", FIRST_SIZE, FIRST_COLOR, zorder=13,
                    label="first frame")  # fmt: skip
        drawn += ["last frame", "first frame"]
    if region is not None:
        drawn += ["KCA", "KUA"]

    if title is not None:
        where = f"seen from the {view}"
        ax.set_title(f"{title}\n{where}" if title else where, fontsize=12, pad=0)
    if colorbar:
        twist_colorbar(ax.figure, mappable, ax, shrink=0.62, pad=0.02)
    return SpherePlot(view=view, mappable=mappable, twist_limit_deg=limit,
                      constrained=region is not None, drawn=tuple(drawn))  # fmt: skip


def figure_size(n_spheres: int) -> tuple[float, float]:
    """Default (width, height) in inches of a figure with ``n_spheres`` panels."""
    return ((SPHERE_SIZE_IN + 0.6) * n_spheres + 0.9, SPHERE_SIZE_IN + 0.6)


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
    up_sign = -1.0 if (map_points(skeleton.rest_direction(segment), basis))[2] < 0 else 1.0
    twist = []
    pts = []
    for _, loc in panels:
        ang = sphere.segment_angles(loc[shown], skeleton, segment)
        twist.append(np.rad2deg(ang.twist))
        pts.append(map_points(ang.direction, basis))
    if view == "auto":  # one side for all panels so they compare
        view = choose_view(np.concatenate(pts), up_sign)
    limit = _nice_limit(np.concatenate(twist))
    thin = any(thinned_trajectory(p)[1] > THIN_TRAVEL_DEG for p in pts)  # one line style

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
    twist_colorbar(fig, result.mappable, axes, shrink=0.6, pad=0.04, aspect=25)
    fig.suptitle(title or segment_label(skeleton, segment), fontsize=13)
    fig.legend(
        handles=legend_handles(sorted(drawn), thin),
        loc="outside lower center",
        ncol=7 if len(panels) > 1 else 4,
        fontsize=9,
        frameon=False,
    )
    return fig

