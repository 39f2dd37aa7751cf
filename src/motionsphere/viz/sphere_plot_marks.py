"""How each kind of mark on a Motion-sphere figure is drawn: colours and sizes, the shaded
KCA/KUA surface, markers, the twist colour bar, the grid's angle labels and the legend (see
:mod:`motionsphere.viz.sphere_plot`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .sphere_plot_geometry import SUPERSAMPLE, cells, coverage, from_lat_lon, screen_frame

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.cm import ScalarMappable
    from matplotlib.figure import Figure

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
#: Step of the grid's angle labels (degrees) and the parallels that get one.
_LABEL_STEP_DEG = 30
_LABEL_LATS_DEG = (-60, -30, 0, 30, 60)
_SIDE_NAMES = {0: "Front", 90: "Left", 180: "Back", -90: "Right"}
_MESH_STEP_DEG = 3.0


def surface(v: np.ndarray, basis: np.ndarray, region: Any) -> tuple[np.ndarray, np.ndarray]:
    """Quads (N, 4, 3) of the visible half of the sphere and their RGBA colours (N, 4).

    A mesh of ``_MESH_STEP_DEG`` cells; a cell's KCA coverage is the fraction of
    ``SUPERSAMPLE²`` sample points inside the region.  Cells on the border (partly covered)
    are split into ``SUPERSAMPLE²`` sub-cells with their own coverage, so the border is
    resolved to a third of a cell and anti-aliased.  The colour mixes KCA and KUA by coverage
    and is Lambert-shaded by a light slightly above the camera.
    """
    from matplotlib.colors import to_rgb

    step = np.deg2rad(_MESH_STEP_DEG)
    lat_edges = np.arange(-np.pi / 2, np.pi / 2 - 1e-9, step)
    lon_edges = np.arange(-np.pi, np.pi - 1e-9, step)
    la0, lo0 = (g.ravel() for g in np.meshgrid(lat_edges, lon_edges, indexing="ij"))
    keep = from_lat_lon(la0 + step / 2, lo0 + step / 2) @ v > -0.15  # margin past the rim
    la0, lo0 = la0[keep], lo0[keep]
    sizes = np.full(len(la0), step)
    if region is None:
        frac = np.ones(len(la0))
        kca = np.array(to_rgb(PLAIN_COLOR))
    else:
        frac = coverage(region, basis, la0, lo0, step)
        border = (frac > 0.0) & (frac < 1.0)
        k = SUPERSAMPLE
        sub = step / k
        offs = np.arange(k) * sub
        bl = (la0[border][:, None, None] + offs[None, :, None] + 0.0 * offs[None, None, :]).ravel()
        bo = (lo0[border][:, None, None] + offs[None, None, :] + 0.0 * offs[None, :, None]).ravel()
        la0 = np.concatenate([la0[~border], bl])
        lo0 = np.concatenate([lo0[~border], bo])
        frac = np.concatenate([frac[~border], coverage(region, basis, bl, bo, sub)])
        sizes = np.concatenate([sizes[~border], np.full(len(bl), sub)])
        kca = np.array(to_rgb(KCA_COLOR))
    quads = np.concatenate([cells(la0[sizes == s], lo0[sizes == s], s) for s in np.unique(sizes)])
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


def twist_colorbar(fig: Figure, mappable: ScalarMappable, ax: Any, **kw: Any) -> Any:
    """The twist colour bar: whole-degree ticks, symmetric about 0."""
    from matplotlib.ticker import MaxNLocator

    bar = fig.colorbar(mappable, ax=ax, label="twist τ (°)", **kw)
    bar.locator = MaxNLocator(nbins=6, steps=[1, 2, 5, 10], integer=True, symmetric=True)
    bar.update_ticks()
    return bar


def add_lines(ax: Axes, collection: Any) -> None:
    """Add a Line3DCollection unless it is empty (matplotlib cannot autoscale an empty one)."""
    if len(collection.get_segments()) or len(getattr(collection, "_segments3d", [])):
        ax.add_collection3d(collection, autolim=False)


def draw_marker(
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


def angle_labels(ax: Axes, v: np.ndarray, azim_deg: float, crowd: np.ndarray) -> list:
    """Label the grid every :data:`_LABEL_STEP_DEG` degrees, where the labels cover no data.

    Camera elevation ``e`` (``sin e = v_up``), azimuth ``a``.  A meridian at longitude λ leaves
    the disc where ``p·v = 0``: at latitude ``atan(−cos e cos(λ − a) / sin e)``; meridians with
    ``|λ − a| ≤ 90°`` face the camera and get their label just outside the rim there.  A
    parallel at latitude φ meets the rim where ``cos(λ − a) = −tan e tan φ``; its label sits
    just inside the rim on the screen side (left or right) with fewer ``crowd`` points (map
    coordinates of trajectory and KCA samples) near the rim; the parallels from the camera's
    pole up to 30° beyond the equator are labelled.  Returns the text artists.
    """
    right, up = screen_frame(v)
    e, a = np.arcsin(v[2]), np.deg2rad(azim_deg)
    texts = []
    for lon in range(-180, 180, _LABEL_STEP_DEG):
        rel = np.deg2rad(lon) - a
        if np.cos(rel) < -1e-9:
            continue
        p = from_lat_lon(np.arctan(-np.cos(e) * np.cos(rel) / np.sin(e)), np.deg2rad(lon))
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
        p = from_lat_lon(np.deg2rad(lat), a + side * np.arccos(c))
        sx, sy = p @ right - side * 0.035, p @ up
        q = sx * right + sy * up + np.sqrt(max(0.0, 1.0 - sx * sx - sy * sy)) * v
        texts.append(ax.text(
            *(q * 1.006), f"{lat}°".replace("-", "\u2212"), ha="left" if side < 0 else "right",
            va="center", fontsize=8, color=LABEL_COLOR, zorder=5,
            bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.85},
        ))  # fmt: skip
    return texts

