"""Pelvis trajectories against ground truth: the paper's Fig. 9 (§V-B).

Left panel: the pelvis path in the ground plane (x–z, seen from above, equal aspect) for the
ground truth and any number of estimates (SHMD, EHMD, …); right panel: each estimate's
horizontal distance from the truth over time.  Estimates are first aligned to the truth's
start position and initial heading only (:func:`motionsphere.kinematics.align_start`), so what
the figure shows is the drift that :func:`motionsphere.kinematics.pelvis_drift` measures.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..kinematics import align_start, pelvis_drift

__all__ = ["plot_pelvis_trajectories"]

#: Colours for the estimates, in order (colour-blind safe; the truth is black).
_COLOURS = ("#d55e00", "#0072b2", "#009e73", "#cc79a7", "#e69f00", "#56b4e9")


def plot_pelvis_trajectories(
    truth_root: np.ndarray,
    estimates: Mapping[str, np.ndarray],
    path: str | os.PathLike[str],
    *,
    fps: float = 60.0,
    align: bool = True,
    title: str | None = "Pelvis trajectory: estimates against ground truth",
    size: tuple[float, float] = (11.0, 4.8),
    dpi: float = 150,
) -> Path:
    """Draw Fig. 9 and save it as PNG, SVG or PDF (by the suffix of ``path``), atomically.

    Parameters
    ----------
    truth_root : (T, 3) true pelvis (root joint) positions, metres, Y up.
    estimates : label → (T, 3) estimated root positions, e.g. ``{"SHMD": …, "EHMD": …}``.
    path : output file; ``.png`` is exactly ``size × dpi`` pixels.
    fps : frame rate (time axis and the first second used by the heading alignment).
    align : align every estimate's start position and initial heading to the truth first.
    title : figure title (``None`` for none).

    Returns
    -------
    The path written.
    """
    from .sphere_plot import new_figure, save_figure

    truth = np.asarray(truth_root, dtype=np.float64)
    if truth.ndim != 2 or truth.shape[1] != 3:
        raise ValueError(f"truth_root must be (T, 3), got {truth.shape}")
    fig = new_figure(*size)
    ax_path, ax_err = fig.subplots(1, 2, width_ratios=(1.0, 1.25))
    time = np.arange(truth.shape[0]) / fps

    ax_path.plot(truth[:, 0], truth[:, 2], color="black", lw=2.0, label="ground truth")
    ok = np.flatnonzero(np.all(np.isfinite(truth), axis=1))
    if ok.size:
        ax_path.plot(*truth[ok[0], [0, 2]], "o", color="black", ms=6)
    for i, (label, est) in enumerate(estimates.items()):
        est = np.asarray(est, dtype=np.float64)
        if est.shape != truth.shape:
            raise ValueError(f"estimate {label!r} has shape {est.shape}, truth {truth.shape}")
        colour = _COLOURS[i % len(_COLOURS)]
        shown = align_start(est, truth, fps) if align else est
        drift = pelvis_drift(shown, truth, fps, align=False)["horizontal"]
        legend = f"{label} (mean {drift['mean']:.1f} cm, max {drift['max']:.1f} cm)"
        ax_path.plot(shown[:, 0], shown[:, 2], color=colour, lw=1.4, label=legend)
        err_cm = 100.0 * np.linalg.norm((shown - truth)[:, [0, 2]], axis=1)
        ax_err.plot(time, err_cm, color=colour, lw=1.4, label=label)

    # Seen from above with Y up and the subject facing +z: +x (the subject's left) points
    # to the viewer's left, so the x axis is inverted for a true top view.
    ax_path.set_aspect("equal", adjustable="datalim")
    ax_path.invert_xaxis()
    ax_path.set_xlabel("x (m)  ← subject's left", fontsize=11)
    ax_path.set_ylabel("z (m)", fontsize=11)
    ax_path.set_title("ground plane (top view)", fontsize=12)
    ax_path.grid(True, alpha=0.3)
    ax_path.legend(fontsize=9, loc="best", framealpha=0.85)

    ax_err.set_xlabel("time (s)", fontsize=11)
    ax_err.set_ylabel("horizontal error (cm)", fontsize=11)
    ax_err.set_title("distance from ground truth", fontsize=12)
    ax_err.set_xlim(time[0] if time.size else 0.0, time[-1] if time.size > 1 else 1.0)
    ax_err.set_ylim(bottom=0.0)
    ax_err.grid(True, alpha=0.3)
    if estimates:
        ax_err.legend(fontsize=9, loc="upper left", framealpha=0.85)
    for ax in (ax_path, ax_err):
        ax.tick_params(labelsize=10)
    if title:
        fig.suptitle(title, fontsize=13)
    return save_figure(fig, path, dpi=dpi)
