"""The avatar at key frames: stick figure and parametric ellipsoids (paper Figs. 6(a), 7(a)).

The paper reconstructs a capture on "a stick model comprising parametric ellipsoids" and shows
key frames of SHMD and EHMD superimposed: the pose-preserving edit (α = 1) changes
only twists about bone axes, which an ellipsoid avatar does not show, so the two coincide.  This
module draws that figure: the key frames in a row, each pose from
:func:`motionsphere.kinematics.forward_kinematics` (joints ``p_s`` and bone ends ``e_s``), with
its feet put on the ground and its pelvis at the pose's slot in the row.

* ``layout="superimposed"`` — SHMD as shaded ellipsoids with its stick figure, EHMD's stick
  figure drawn over it (dashed), so any change of joint positions is visible.
* ``layout="side_by_side"`` — SHMD in the top row, EHMD in the bottom row, both as ellipsoids.

The ellipsoids are :func:`motionsphere.kinematics.avatar_ellipsoids` (the viewer's too): limbs,
trunk and head centred mid-bone with half the bone length along it, feet resting on their heel
and toe points.  They are drawn as one depth-sorted polygon collection per panel (matplotlib's
3-D axes sort faces within a collection but not across collections).

World coordinates are Y up; plotted as ``(x, −z, y)`` so matplotlib's vertical axis
is up, seen from the subject's front-left.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import quaternion as qt
from ..kinematics import avatar_ellipsoids, forward_kinematics
from ..motion import Motion
from ..skeleton import Skeleton
from .figures import new_figure, save_figure

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

SHMD_COLOR = "#6f9fd8"
EHMD_COLOR = "#f2a65a"
SHMD_STICK = "#1f3f73"
EHMD_STICK = "#c0392b"
GROUND_COLOR = "#d9dde3"
#: Camera of the avatar panels (degrees).
AVATAR_ELEV, AVATAR_AZIM = 10.0, -90.0
#: Default number of key frames when none are given.
DEFAULT_KEYFRAMES = 6

def _to_plot(p: np.ndarray) -> np.ndarray:
    """World (x, y, z), Y up → plot (x, −z, y), Z up (a proper rotation)."""
    p = np.asarray(p, dtype=np.float64)
    return np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1)


def _unit_sphere(n_u: int = 14, n_v: int = 8) -> np.ndarray:
    """Quads (n_u·n_v, 4, 3) of a unit sphere."""
    u = np.linspace(0.0, 2 * np.pi, n_u + 1)
    t = np.linspace(0.0, np.pi, n_v + 1)
    uu, tt = np.meshgrid(u, t, indexing="ij")
    pts = np.stack([np.cos(uu) * np.sin(tt), np.sin(uu) * np.sin(tt), np.cos(tt)], axis=-1)
    return np.stack([pts[:-1, :-1], pts[1:, :-1], pts[1:, 1:], pts[:-1, 1:]], axis=2).reshape(
        -1, 4, 3
    )


def ellipsoids(
    orientations: np.ndarray, skeleton: Skeleton
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centres (K, S, 3), rotations (K, S, 4) and semi-axes (S, 3) of the avatar's ellipsoids.

    :func:`motionsphere.kinematics.avatar_ellipsoids` (root at the origin, as
    :func:`_poses`' joints; feet resting on their heel and toe points), as plain arrays.
    """
    e = avatar_ellipsoids(orientations, skeleton)
    return np.asarray(e.centers), np.asarray(e.rotations), np.asarray(e.radii)


def avatar_faces(
    centres: np.ndarray, rotations: np.ndarray, radii: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World-space quads of one pose's ellipsoids and their outward normals.

    ``x = c + R (radii ∘ u)`` for points ``u`` of a unit sphere; the normal there is
    ``R (u / radii)`` normalized.

    Parameters
    ----------
    centres : (S, 3), rotations : (S, 4) and radii : (S, 3) of one frame (:func:`ellipsoids`).

    Returns
    -------
    quads : (S·F, 4, 3) and normals : (S·F, 3); segments with a missing orientation are left
    out (never invented).
    """
    unit = _unit_sphere()
    ok = ~qt.is_missing(rotations) & np.all(np.isfinite(centres), axis=-1)
    quads, normals = [], []
    for i in np.flatnonzero(ok):
        quads.append(qt.rotate(rotations[i], unit * radii[i]) + centres[i])
        n = qt.rotate(rotations[i], unit.mean(axis=1) / radii[i])
        normals.append(n / np.linalg.norm(n, axis=-1, keepdims=True))
    if not quads:
        return np.empty((0, 4, 3)), np.empty((0, 3))
    return np.concatenate(quads), np.concatenate(normals)


def _poses(motion: Motion, frames: np.ndarray):
    """Global orientations, joints and bone ends (each per key frame) of ``motion``."""
    ori = motion.orientations[frames]
    joints, ends = forward_kinematics(ori, motion.skeleton)
    return ori, joints, ends


def _draw_row(
    ax: Axes,
    motion: Motion,
    frames: np.ndarray,
    place: _Placement,
    color: str,
    stick: str,
    *,
    overlay: Motion | None = None,
    labels: bool = True,
) -> np.ndarray:
    """Draw the key frames of ``motion`` in a row; returns all plotted points (for limits)."""
    from matplotlib.colors import to_rgb
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    skeleton = motion.skeleton
    ori, joints, ends = _poses(motion, frames)
    light = np.array([-0.45, -0.75, 0.5])  # plot coordinates: from the camera's left, above
    light /= np.linalg.norm(light)
    centres, rotations, radii = ellipsoids(ori, skeleton)
    quads, shades = [], []
    for k in range(len(frames)):
        q, n = avatar_faces(centres[k], rotations[k], radii)
        quads.append(place(k, q))
        shades.append(0.5 + 0.5 * np.clip(place.direction(n) @ light, 0.0, 1.0))
    quads = np.concatenate(quads)
    shade = np.concatenate(shades)[:, None]
    rgba = np.concatenate([np.array(to_rgb(color)) * shade, np.ones_like(shade)], axis=1)
    body = Poly3DCollection(quads, facecolors=rgba, edgecolors=rgba, linewidths=0.25, zorder=2)
    ax.add_collection3d(body, autolim=False)

    def sticks(m_joints: np.ndarray, m_ends: np.ndarray) -> list[np.ndarray]:
        segs = []
        for k in range(len(frames)):
            for i in range(len(skeleton)):
                a, b = m_joints[k, i], m_ends[k, i]
                pieces = [(a, b)]
                if skeleton.parents[i] >= 0:  # the offset from the parent (hips, shoulders)
                    pieces.append((m_joints[k, skeleton.parents[i]], a))
                for u, w in pieces:
                    if np.all(np.isfinite(u)) and np.all(np.isfinite(w)):
                        segs.append(place(k, np.stack([u, w])))
        return segs

    ax.add_collection3d(
        Line3DCollection(sticks(joints, ends), colors=stick, linewidths=1.3, zorder=3),
        autolim=False,
    )
    if overlay is not None:
        _, o_joints, o_ends = _poses(overlay, frames)
        ax.add_collection3d(
            Line3DCollection(
                sticks(o_joints, o_ends),
                colors=EHMD_STICK,
                linewidths=1.5,
                linestyles=(0, (3, 1.5)),
                zorder=4,
            ),
            autolim=False,
        )
    for k in range(len(frames)):  # a shadow under each pose
        t = np.linspace(0.0, 2 * np.pi, 49)
        disc = np.stack([0.28 * np.cos(t), np.zeros_like(t), 0.2 * np.sin(t)], axis=1)
        shadow = place.slot(k) + _to_plot(disc)
        ax.add_collection3d(
            Poly3DCollection([shadow], facecolors=GROUND_COLOR, edgecolors="none", zorder=1),
            autolim=False,
        )
    if labels:
        for k, f in enumerate(frames):
            ax.text(
                *(place.slot(k) + [0.0, 0.0, -0.06]),
                f"{k + 1}\nframe {f}",
                ha="center",
                va="top",
                fontsize=9,
                zorder=5,
            )
    return np.concatenate(
        [quads.reshape(-1, 3)] + [place.slot(k)[None] for k in range(len(frames))]
    )


class _Placement:
    """Puts pose k of a row on the ground, turned by ``yaw`` about the vertical, at slot k.

    ``p ↦ to_plot(rot(Y, yaw) (p − r_k)) + slot_k`` with ``r_k`` the root's horizontal position
    and the lowest point of the pose (feet) — taken from SHMD so every row shares it.
    """

    def __init__(
        self, orientations: np.ndarray, joints: np.ndarray, ends: np.ndarray,
        skeleton: Skeleton, spacing: float, yaw_deg: float,
    ) -> None:  # fmt: skip
        centres, rotations, radii = ellipsoids(orientations, skeleton)
        # lowest point of each ellipsoid: c_y − |radii ∘ (R⁻¹ ŷ)| (its support along −ŷ)
        up_local = qt.rotate(qt.conjugate(rotations), np.array([0.0, 1.0, 0.0]))
        bottom = centres[..., 1] - np.linalg.norm(up_local * radii, axis=-1)
        pts_y = np.concatenate([joints[..., 1], ends[..., 1], bottom], axis=1)
        with np.errstate(all="ignore"):
            low = np.nanmin(pts_y, axis=1)
        root = joints[:, skeleton.parents < 0][:, 0]
        self.origin = np.stack([root[:, 0], np.nan_to_num(low), root[:, 2]], axis=1)
        self.spacing = spacing
        self.rot = qt.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.deg2rad(yaw_deg))

    def slot(self, k: int) -> np.ndarray:
        return np.array([k * self.spacing, 0.0, 0.0])

    def direction(self, d: np.ndarray) -> np.ndarray:
        return _to_plot(qt.rotate(self.rot, d))

    def __call__(self, k: int, p: np.ndarray) -> np.ndarray:
        return _to_plot(qt.rotate(self.rot, p - self.origin[k])) + self.slot(k)


def _setup_axes(ax: Axes, points: np.ndarray) -> np.ndarray:
    pts = points[np.all(np.isfinite(points), axis=1)]
    lo = pts.min(axis=0) - [0.12, 0.12, 0.02]
    hi = pts.max(axis=0) + [0.12, 0.12, 0.05]
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo, zoom=1.0)
    ax.set_proj_type("ortho")
    ax.view_init(elev=AVATAR_ELEV, azim=AVATAR_AZIM)
    ax.set_axis_off()
    ax.computed_zorder = False
    for artist in (*ax.collections, *ax.texts):
        artist.set_clip_on(False)  # see _fit_zoom
    return hi - lo


def _fit_zoom(ax: Axes, points: np.ndarray, aspect: np.ndarray, margin: float = 0.95) -> None:
    """Zoom the (laid out) 3-D axes so the projected ``points`` just fill its box.

    matplotlib fits the whole 3-D box, rotated, into the axes; a wide row of poses then uses a
    fraction of it.  Project the points with the axes' own matrix and scale the zoom by how
    much room is left (the orthographic projection is centred on the box centre).
    """
    from mpl_toolkits.mplot3d import proj3d

    pts = points[np.all(np.isfinite(points), axis=1)]
    ax.figure.canvas.draw()
    x, y, _ = proj3d.proj_transform(*pts.T, ax.get_proj())
    disp = ax.transData.transform(np.column_stack([x, y]))
    # the panel the layout gave the axes (Axes3D then draws in a centred square of it; the
    # avatar's artists are not clipped to that square, so the whole panel can be used)
    panel = ax.get_position(original=True).transformed(ax.figure.transSubfigure)
    cx, cy = ax.bbox.x0 + ax.bbox.width / 2, ax.bbox.y0 + ax.bbox.height / 2
    half_w = np.max(np.abs(disp[:, 0] - cx))
    half_h = np.max(np.abs(disp[:, 1] - cy))
    scale = margin * min(panel.width / 2 / half_w, panel.height / 2 / half_h)
    ax.set_box_aspect(aspect, zoom=scale)  # drawn at zoom 1 by _setup_axes


def keyframe_indices(frames: Sequence[int] | np.ndarray | None, n_frames: int) -> np.ndarray:
    """Validated key frames; None → :data:`DEFAULT_KEYFRAMES` evenly spaced frames."""
    if frames is None:
        return np.unique(np.linspace(0, n_frames - 1, DEFAULT_KEYFRAMES).round().astype(int))
    idx = np.asarray(frames, dtype=int).ravel()
    if idx.size == 0:
        raise ValueError("no key frames given")
    if idx.min() < 0 or idx.max() >= n_frames:
        raise ValueError(f"key frames must lie in 0..{n_frames - 1}")
    return idx


def plot_avatar(
    motion: Motion,
    path: str | os.PathLike[str],
    *,
    frames: Sequence[int] | np.ndarray | None,
    edited: Motion | None = None,
    layout: str = "superimposed",
    dpi: float = 150,
    title: str | None = None,
    yaw_deg: float = -35.0,
) -> Path:
    """Save the avatar at key frames, SHMD alone or with EHMD (paper Figs. 6(a), 7(a)).

    Parameters
    ----------
    motion : the capture (SHMD).
    path : ``.png``, ``.svg`` or ``.pdf``; written atomically.
    frames : key frame numbers, drawn left to right and numbered 1…N; None picks
        :data:`DEFAULT_KEYFRAMES` evenly spaced frames.
    edited : the edited capture (EHMD, same frames and skeleton).
    layout : ``"superimposed"`` (EHMD's stick figure over SHMD's ellipsoids) or
        ``"side_by_side"`` (SHMD row above EHMD row); ignored without ``edited``.
    dpi : resolution.
    title : figure title.
    yaw_deg : every pose is turned by this angle about the vertical before it is drawn (the
        camera looks from the front; −35° shows the subject's right side, where knees and
        elbows bend visibly).

    Returns
    -------
    Path : the file written; a PNG is ``figure size × dpi`` pixels (see :func:`avatar_size`).
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if layout not in ("superimposed", "side_by_side"):
        raise ValueError(f"layout must be 'superimposed' or 'side_by_side', got {layout!r}")
    frames = keyframe_indices(frames, motion.n_frames)
    if edited is not None and edited.orientations.shape != motion.orientations.shape:
        raise ValueError(
            f"edited capture has shape {edited.orientations.shape}, "
            f"expected {motion.orientations.shape}"
        )
    rows = 2 if (edited is not None and layout == "side_by_side") else 1
    fig = new_figure(*avatar_size(len(frames), rows))
    ori, joints, ends = _poses(motion, frames)
    place = _Placement(ori, joints, ends, motion.skeleton, spacing=0.9, yaw_deg=yaw_deg)
    handles = [Patch(fc=SHMD_COLOR, label="SHMD"), Line2D([], [], color=SHMD_STICK, lw=1.6,
               label="SHMD stick figure")]  # fmt: skip
    if rows == 1:
        ax = fig.add_subplot(1, 1, 1, projection="3d")
        pts = _draw_row(ax, motion, frames, place, SHMD_COLOR, SHMD_STICK, overlay=edited)
        fits = [(ax, pts, _setup_axes(ax, pts))]
        if edited is not None:
            handles.append(
                Line2D(
                    [], [], color=EHMD_STICK, lw=1.6, ls=(0, (3, 1.5)), label="EHMD stick figure"
                )  # fmt: skip
            )
    else:
        fits = []
        for r, (name, m, color, stick) in enumerate(
            [("SHMD", motion, SHMD_COLOR, SHMD_STICK), ("EHMD", edited, EHMD_COLOR, SHMD_STICK)]
        ):
            ax = fig.add_subplot(2, 1, r + 1, projection="3d")
            pts = _draw_row(ax, m, frames, place, color, stick)
            fits.append((ax, pts, _setup_axes(ax, pts)))
            ax.set_title(name, fontsize=12)
        handles = [Patch(fc=SHMD_COLOR, label="SHMD"), Patch(fc=EHMD_COLOR, label="EHMD")]
    fig.suptitle(title or "Avatar at key frames", fontsize=13)
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=9,
               frameon=False)  # fmt: skip
    for ax, pts, aspect in fits:  # after the layout is final: fill each panel
        _fit_zoom(ax, pts, aspect)
    return save_figure(fig, path, dpi=dpi)


def avatar_size(n_frames: int, rows: int = 1) -> tuple[float, float]:
    """Default (width, height) in inches of an avatar figure."""
    return (max(5.0, 1.15 * n_frames + 1.0), 3.6 * rows + 1.0)
