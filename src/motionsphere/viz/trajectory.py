"""Pelvis trajectories against ground truth: the paper's Fig. 9 (§V-B).

Left panel: the pelvis path in the ground plane, seen from above with equal aspect, for the
ground truth and any number of estimates (SHMD, EHMD, …); right panel: each estimate's
horizontal distance from the truth over time.  Estimates are first aligned to the truth's
start position and initial heading only (:func:`motionsphere.kinematics.align_start`), so what
the figure shows is the drift that :func:`motionsphere.kinematics.pelvis_drift` measures.

The ground plane is drawn in the subject's *initial heading frame*: the origin is the truth's
first position, up the page is the direction of the truth's first half metre of travel, and
right on the page is the subject's right (forward × up, Y up).  A reader then sees the walk as
the subject began it, with no mirrored axis.  A capture that never travels half a metre (a
range-of-motion trial) has no heading; it is drawn in the world's x–z plane, labelled so.

The truth is drawn last, as a thin dark dashed line on top of the estimates, and the
estimates with decreasing widths, so lines that coincide (an edit that leaves the pelvis path
as it was) all stay visible.  One legend below both panels names every line.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..kinematics import align_start, pelvis_drift

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = ["ground_plane_frame", "pelvis_trajectory_figure", "plot_pelvis_trajectories"]

#: Colours for the estimates, in order (colour-blind safe; the truth is the dark dashed line).
_COLOURS = ("#d55e00", "#0072b2", "#009e73", "#cc79a7", "#e69f00", "#56b4e9")
TRUTH_COLOR = "#111111"
#: Line widths of the estimates, first to last (the first is widest, drawn under the rest).
_WIDTHS = (3.0, 2.0, 1.3)


def ground_plane_frame(
    truth_root: np.ndarray, travel_m: float = 0.5
) -> tuple[np.ndarray, np.ndarray, bool]:
    """Origin and axes of the ground-plane panel.

    The initial heading is the direction of the first ``travel_m`` metres the truth travels:
    ``f = d/|d|`` with ``d`` the horizontal displacement from its first finite position to the
    first one at least ``travel_m`` away (a capture that stands still before it walks still has
    one).  The page axes are then ``right = f × up`` and ``f`` (Y up: a subject facing +z has
    its right towards −x).  A truth that never goes that far has no heading and the axes are
    the world's x and z.

    Parameters
    ----------
    truth_root : (T, 3) true pelvis positions, metres, Y up.
    travel_m : distance that defines the initial heading, metres.

    Returns
    -------
    origin : (3,) the truth's first finite position (zeros when there is none).
    axes : (2, 3) unit vectors of the page's horizontal and vertical axes, in the world.
    heading : whether ``axes`` is the heading frame (True) or the world's x, z (False).
    """
    truth = np.asarray(truth_root, dtype=np.float64)
    ok = np.flatnonzero(np.all(np.isfinite(truth), axis=1))
    world = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    if ok.size == 0:
        return np.zeros(3), world, False
    origin = truth[ok[0]].copy()
    d = (truth[ok] - origin) * [1.0, 0.0, 1.0]
    far = np.flatnonzero(np.linalg.norm(d, axis=1) >= travel_m)
    if far.size == 0:
        return origin, world, False
    forward = d[far[0]] / np.linalg.norm(d[far[0]])
    right = np.cross(forward, [0.0, 1.0, 0.0])
    return origin, np.stack([right, forward]), True


def pelvis_trajectory_figure(
    truth_root: np.ndarray,
    estimates: Mapping[str, np.ndarray],
    *,
    fps: float = 60.0,
    align: bool = True,
    title: str | None = "Pelvis trajectory: estimates against ground truth",
    size: tuple[float, float] = (11.0, 5.2),
) -> Figure:
    """The Fig. 9 :class:`~matplotlib.figure.Figure` (not saved); see
    :func:`plot_pelvis_trajectories` for the parameters."""
    from .figures import new_figure

    truth = np.asarray(truth_root, dtype=np.float64)
    if truth.ndim != 2 or truth.shape[1] != 3:
        raise ValueError(f"truth_root must be (T, 3), got {truth.shape}")
    shown: dict[str, np.ndarray] = {}
    for label, est in estimates.items():
        est = np.asarray(est, dtype=np.float64)
        if est.shape != truth.shape:
            raise ValueError(f"estimate {label!r} has shape {est.shape}, truth {truth.shape}")
        shown[label] = align_start(est, truth, fps) if align else est

    fig = new_figure(*size)
    ax_path, ax_err = fig.subplots(1, 2, width_ratios=(1.0, 1.25))
    time = np.arange(truth.shape[0]) / fps
    origin, page, heading = ground_plane_frame(truth)

    def on_page(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = (p - origin) @ page.T
        return q[:, 0], q[:, 1]

    for i, (label, est) in enumerate(shown.items()):
        colour = _COLOURS[i % len(_COLOURS)]
        lw = _WIDTHS[min(i, len(_WIDTHS) - 1)]
        drift = pelvis_drift(est, truth, fps, align=False)["horizontal"]
        legend = f"{label}: drift mean {drift['mean']:.1f} cm, max {drift['max']:.1f} cm"
        ax_path.plot(*on_page(est), color=colour, lw=lw, alpha=0.9, label=legend, zorder=2 + i)
        err_cm = 100.0 * np.linalg.norm((est - truth)[:, [0, 2]], axis=1)
        ax_err.plot(time, err_cm, color=colour, lw=lw, alpha=0.9, zorder=2 + i)
    # the truth last and on top: thin, dark and dashed, so the estimates under it still show
    top = 3 + len(shown)
    ax_path.plot(*on_page(truth), color=TRUTH_COLOR, lw=1.3, ls=(0, (5, 3)),
                 label="ground truth", zorder=top)  # fmt: skip
    ok = np.flatnonzero(np.all(np.isfinite(truth), axis=1))
    if ok.size:
        ax_path.plot(*on_page(truth[ok[:1]]), ls="", marker="o", ms=7, mfc="white",
                     mec=TRUTH_COLOR, mew=1.5, label="start", zorder=top + 1)  # fmt: skip
        ax_path.plot(*on_page(truth[ok[-1:]]), ls="", marker="s", ms=6, mfc=TRUTH_COLOR,
                     mec=TRUTH_COLOR, label="end (truth)", zorder=top + 1)  # fmt: skip

    ax_path.set_aspect("equal", adjustable="datalim")
    if heading:
        ax_path.set_xlabel("to the subject's initial right (m)", fontsize=11)
        ax_path.set_ylabel("along the initial heading (m)", fontsize=11)
        ax_path.set_title("ground plane, from above", fontsize=12)
    else:
        ax_path.set_xlabel("world x (m)", fontsize=11)
        ax_path.set_ylabel("world z (m)", fontsize=11)
        ax_path.set_title("ground plane (world x–z)", fontsize=12)
    ax_path.grid(True, alpha=0.3)

    ax_err.set_xlabel("time (s)", fontsize=11)
    ax_err.set_ylabel("horizontal error (cm)", fontsize=11)
    ax_err.set_title("distance from ground truth", fontsize=12)
    ax_err.set_xlim(time[0] if time.size else 0.0, time[-1] if time.size > 1 else 1.0)
    ax_err.set_ylim(bottom=0.0)
    ax_err.grid(True, alpha=0.3)
    for ax in (ax_path, ax_err):
        ax.tick_params(labelsize=10)
    # one legend for both panels, outside them: it covers no data
    handles, labels = ax_path.get_legend_handles_labels()
    order = [labels.index("ground truth"), *range(len(shown))]
    order += [k for k in range(len(labels)) if k not in order]
    fig.legend([handles[k] for k in order], [labels[k] for k in order],
               loc="outside lower center", ncol=3, fontsize=9, frameon=False)  # fmt: skip
    if title:
        fig.suptitle(title, fontsize=13)
    return fig


def plot_pelvis_trajectories(
    truth_root: np.ndarray,
    estimates: Mapping[str, np.ndarray],
    path: str | os.PathLike[str],
    *,
    fps: float = 60.0,
    align: bool = True,
    title: str | None = "Pelvis trajectory: estimates against ground truth",
    size: tuple[float, float] = (11.0, 5.2),
    dpi: float = 150,
) -> Path:
    """Draw Fig. 9 and save it as PNG, SVG or PDF (by the suffix of ``path``), atomically.

    Parameters
    ----------
    truth_root : (T, 3) true pelvis (root joint) positions, metres, Y up.
    estimates : label → (T, 3) estimated root positions, e.g. ``{"SHMD": …, "EHMD": …}``;
        the legend gives each one's horizontal drift (mean and max over the frames, cm).
    path : output file; ``.png`` is exactly ``size × dpi`` pixels.
    fps : frame rate (time axis and the first second used by the heading alignment).
    align : align every estimate's start position and initial heading to the truth first.
    title : figure title (``None`` for none).
    size : figure size, inches.
    dpi : resolution of a PNG.

    Returns
    -------
    The path written.
    """
    from .figures import save_figure

    fig = pelvis_trajectory_figure(
        truth_root, estimates, fps=fps, align=align, title=title, size=size
    )
    return save_figure(fig, path, dpi=dpi)
