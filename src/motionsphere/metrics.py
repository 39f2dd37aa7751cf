"""Everything ``inspect`` and ``eval`` report (DESIGN §7), as plain JSON-ready dicts.

Angles are reported in degrees as absolute values, summarized by ``{"median", "p95", "max"}``
over the frames where the sample is present (missing samples are counted, not summarized).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from . import quaternion as qt
from .motion import GroundTruth, Motion
from .sphere import direction, flexion_frame, twist_about_rest

if TYPE_CHECKING:  # pragma: no cover
    from .constraints import ConstraintSet


def summarize(values: np.ndarray, empty: float | None = None) -> dict[str, float | None]:
    """``{"median", "p95", "max"}`` of ``|values|`` over finite entries.

    Every value is ``empty`` when there is no finite entry (None for JSON reports; ``nan`` for
    callers that want numbers throughout).
    """
    v = np.abs(np.asarray(values, dtype=np.float64))
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"median": empty, "p95": empty, "max": empty}
    return {
        "median": float(np.median(v)),
        "p95": float(np.percentile(v, 95)),
        "max": float(np.max(v)),
    }


def summarize_drift(error_m: np.ndarray, empty: float | None = None) -> dict[str, float | None]:
    """``{"mean", "max", "rmse"}`` of a distance series given in metres, reported in cm.

    ``rmse = sqrt(mean e²)`` over the finite entries; every value is ``empty`` without any.
    """
    e = np.asarray(error_m, dtype=np.float64)
    e = e[np.isfinite(e)] * 100.0
    if e.size == 0:
        return {"mean": empty, "max": empty, "rmse": empty}
    return {
        "mean": float(np.mean(e)),
        "max": float(np.max(e)),
        "rmse": float(np.sqrt(np.mean(e * e))),
    }


def segment_statistics(
    motion: Motion, constraints: ConstraintSet | None = None
) -> dict[str, dict[str, Any]]:
    """Per non-root segment: lateral swing, relative twist, flexion, KUA fraction, missing.

    The angles are those of :func:`motionsphere.sphere.segment_angles`; for constrained
    segments the lateral swing and twist come from the violation detection, which has already
    computed them (same definitions), so nothing is computed twice.
    """
    from .constraints import default_constraints, violations

    skeleton = motion.skeleton
    local = motion.local()
    missing = qt.is_missing(local)
    constraints = constraints if constraints is not None else default_constraints(skeleton)
    found = violations(local, skeleton, constraints)
    out: dict[str, dict[str, Any]] = {}
    for i, name in enumerate(skeleton.names):
        if skeleton.parents[i] < 0:
            continue
        w = direction(local, skeleton, name)
        d0, lateral_axis, side = flexion_frame(skeleton, name)
        flexion = np.rad2deg(np.arctan2(w @ side, w @ d0))
        v = found.get(name)
        if v is not None:
            lateral, twist = v.lateral_deg, v.twist_deg
            kua: float | None = float(v.kua_fraction)
        else:
            lateral = np.rad2deg(np.arcsin(np.clip(w @ lateral_axis, -1.0, 1.0)))
            twist = np.rad2deg(twist_about_rest(local[:, i], skeleton, name))
            kua = None
        out[name] = {
            "lateral_swing_deg": summarize(lateral),
            "relative_twist_deg": summarize(twist),
            "flexion_deg": summarize(flexion),
            "kua_fraction": kua,
            "missing_frames": int(missing[:, i].sum()),
        }
    return out


def inspect_report(motion: Motion, constraints: ConstraintSet | None = None) -> dict[str, Any]:
    """The ``inspect --json`` object: the capture as it is (DESIGN §7)."""
    return {
        "frames": motion.n_frames,
        "fps": motion.fps,
        "duration_s": motion.duration,
        "segments": segment_statistics(motion, constraints),
    }


def orientation_errors(motion: Motion, truth: Motion) -> np.ndarray:
    """(T, S) geodesic angle (radians) between estimated and true global orientations."""
    if motion.n_frames != truth.n_frames:
        raise ValueError(
            f"capture has {motion.n_frames} frames but the ground truth {truth.n_frames}"
        )
    return qt.angle_between(motion.orientations, truth.orientations)


def compare_report(
    shmd: Motion,
    ehmd: Motion,
    truth: GroundTruth | None = None,
    constraints: ConstraintSet | None = None,
    positions: PositionComparison | None = None,
) -> dict[str, Any]:
    """SHMD and EHMD side by side: per-segment statistics, and errors against the truth.

    ``positions`` may be given when the caller needs the trajectories too (it is computed
    from ``truth`` otherwise).
    """
    before = segment_statistics(shmd, constraints)
    after = segment_statistics(ehmd, constraints)
    segments: dict[str, dict[str, Any]] = {}
    for name in before:
        entry: dict[str, Any] = {
            key: {"shmd": before[name][key], "ehmd": after[name][key]}
            for key in ("lateral_swing_deg", "relative_twist_deg", "flexion_deg", "kua_fraction")
        }
        entry["missing_frames"] = before[name]["missing_frames"]
        segments[name] = entry
    report: dict[str, Any] = {"frames": shmd.n_frames, "fps": shmd.fps, "segments": segments}
    if truth is not None:
        positions = positions if positions is not None else position_report(shmd, ehmd, truth)
        report.update(positions.summary)
        err_s = np.rad2deg(orientation_errors(shmd, truth.motion))
        err_e = np.rad2deg(orientation_errors(ehmd, truth.motion))
        for i, name in enumerate(shmd.skeleton.names):
            if name in segments:
                segments[name]["orientation_error_deg"] = {
                    "shmd": summarize(err_s[:, i]),
                    "ehmd": summarize(err_e[:, i]),
                }
    return report


class PositionComparison:
    """Position errors of SHMD, EHMD and the truth's own orientations (paper §V-B).

    ``summary`` holds the DESIGN §7 keys: ``joint_position_error_cm`` (forward kinematics
    from the true root with the truth's fitted skeleton: every segment's distal end),
    ``pelvis_drift_cm`` (horizontal drift of the vector-based estimator after aligning the
    start position and heading only; ``truth_orientations`` is the estimator's floor),
    ``pelvis_drift_3d_cm`` and ``foot_position_rmse_cm`` (ankles, 3-D).  ``roots`` keeps the
    estimated pelvis trajectories for the Fig. 9 plot.
    """

    def __init__(self, shmd: Motion, ehmd: Motion, truth: GroundTruth) -> None:
        from .kinematics import (
            estimate_positions,
            joint_position_errors,
            pelvis_drift,
            position_rmse_cm,
            skeleton_from_truth,
        )

        fitted = skeleton_from_truth(truth, shmd.skeleton)
        sources = {"shmd": shmd, "ehmd": ehmd, "truth_orientations": truth.motion}
        self.truth_root = truth.motion.root_positions
        self.roots: dict[str, np.ndarray] = {}
        drift: dict[str, Any] = {}
        drift_3d: dict[str, Any] = {}
        feet: dict[str, Any] = {}
        initial = None if self.truth_root is None else self.truth_root[0]
        for key, motion in sources.items():
            est = estimate_positions(
                motion.orientations, fitted, motion.fps, initial_root=initial
            )
            self.roots[key] = est.root
            if self.truth_root is None:
                continue
            d = pelvis_drift(est.root, self.truth_root, motion.fps)
            drift[key], drift_3d[key] = d["horizontal"], d["3d"]
            feet[key] = {
                side: position_rmse_cm(
                    est.feet[f"{side}_ankle"], truth.joints[:, fitted.index(f"{side}_foot")]
                )
                for side in ("right", "left")
            }
        joint = {
            key: summarize(100.0 * joint_position_errors(m.orientations, fitted, truth,
                                                         fit=False))
            for key, m in (("shmd", shmd), ("ehmd", ehmd))
        }
        self.summary: dict[str, Any] = {"joint_position_error_cm": joint}
        if drift:
            self.summary.update(
                pelvis_drift_cm=drift, pelvis_drift_3d_cm=drift_3d, foot_position_rmse_cm=feet
            )


def position_report(shmd: Motion, ehmd: Motion, truth: GroundTruth) -> PositionComparison:
    """Joint position error and pelvis drift for SHMD, EHMD and the truth's orientations."""
    return PositionComparison(shmd, ehmd, truth)
