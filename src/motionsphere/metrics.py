"""Everything ``inspect`` and ``eval`` report (DESIGN §7), as plain JSON-ready dicts.

Angles are reported in degrees as absolute values, summarized by ``{"median", "p95", "max"}``
over the frames where the sample is present (missing samples are counted, not summarized).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from . import quaternion as qt
from .motion import GroundTruth, Motion
from .sphere import segment_angles

if TYPE_CHECKING:  # pragma: no cover
    from .constraints import ConstraintSet


def summarize(values: np.ndarray) -> dict[str, float | None]:
    """``{"median", "p95", "max"}`` of ``|values|`` over finite entries (None when empty)."""
    v = np.abs(np.asarray(values, dtype=np.float64))
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"median": None, "p95": None, "max": None}
    return {
        "median": float(np.median(v)),
        "p95": float(np.percentile(v, 95)),
        "max": float(np.max(v)),
    }


def summarize_drift(error_m: np.ndarray) -> dict[str, float | None]:
    """``{"mean", "max", "rmse"}`` of a distance series given in metres, reported in cm."""
    e = np.asarray(error_m, dtype=np.float64)
    e = e[np.isfinite(e)] * 100.0
    if e.size == 0:
        return {"mean": None, "max": None, "rmse": None}
    return {
        "mean": float(np.mean(e)),
        "max": float(np.max(e)),
        "rmse": float(np.sqrt(np.mean(e * e))),
    }


def segment_statistics(
    motion: Motion, constraints: ConstraintSet | None = None
) -> dict[str, dict[str, Any]]:
    """Per non-root segment: lateral swing, relative twist, flexion, KUA fraction, missing."""
    skeleton = motion.skeleton
    local = motion.local()
    missing = qt.is_missing(local)
    kua = _kua_fractions(local, skeleton, constraints)
    out: dict[str, dict[str, Any]] = {}
    for i, name in enumerate(skeleton.names):
        if skeleton.parents[i] < 0:
            continue
        a = segment_angles(local, skeleton, name)
        out[name] = {
            "lateral_swing_deg": summarize(np.rad2deg(a.lateral)),
            "relative_twist_deg": summarize(np.rad2deg(a.twist)),
            "flexion_deg": summarize(np.rad2deg(a.flexion)),
            "kua_fraction": kua.get(name),
            "missing_frames": int(missing[:, i].sum()),
        }
    return out


def _kua_fractions(
    local: np.ndarray, skeleton, constraints: ConstraintSet | None
) -> dict[str, float | None]:
    try:
        from .constraints import default_constraints, violations
    except ImportError:  # constraints not available in this build
        return {}
    constraints = constraints if constraints is not None else default_constraints(skeleton)
    found = violations(local, skeleton, constraints)
    return {name: float(v.kua_fraction) for name, v in found.items()}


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
) -> dict[str, Any]:
    """SHMD and EHMD side by side: per-segment statistics, and errors against the truth."""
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
        err_s = np.rad2deg(orientation_errors(shmd, truth.motion))
        err_e = np.rad2deg(orientation_errors(ehmd, truth.motion))
        for i, name in enumerate(shmd.skeleton.names):
            if name in segments:
                segments[name]["orientation_error_deg"] = {
                    "shmd": summarize(err_s[:, i]),
                    "ehmd": summarize(err_e[:, i]),
                }
    return report
