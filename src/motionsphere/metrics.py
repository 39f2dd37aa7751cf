"""Everything ``inspect`` and ``eval`` report, as plain JSON-ready dicts.

Angles are reported in degrees as absolute values, summarized by ``{"median", "p95", "max"}``
over the frames where the sample is present (missing samples are counted, not summarized).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from . import quaternion as qt
from .motion import GroundTruth, Motion, global_to_local
from .sphere import direction, flexion_frame, twist_about_rest

if TYPE_CHECKING:  # pragma: no cover
    from .constraints import ConstraintSet
    from .skeleton import Skeleton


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


def summarize_drift(
    error_m: np.ndarray, empty: float | None = None, path_m: float | None = None
) -> dict[str, float | None]:
    """``{"mean", "max", "rmse", "per_metre_pct"}`` of a distance series given in metres,
    reported in cm.

    ``rmse = sqrt(mean e²)`` over the finite entries; ``per_metre_pct = 100 · mean e / L``
    (percent of the path length ``path_m`` = L, in metres, travelled meanwhile), ``empty``
    without a usable ``path_m``; every value is ``empty`` without any finite entry.
    """
    e = np.asarray(error_m, dtype=np.float64)
    e = e[np.isfinite(e)] * 100.0
    if e.size == 0:
        return {"mean": empty, "max": empty, "rmse": empty, "per_metre_pct": empty}
    mean = float(np.mean(e))
    usable = path_m is not None and np.isfinite(path_m) and path_m > 0
    return {
        "mean": mean,
        "max": float(np.max(e)),
        "rmse": float(np.sqrt(np.mean(e * e))),
        # mean in cm over the path in cm, times 100: cm per metre is exactly percent
        "per_metre_pct": mean / path_m if usable else empty,
    }


def segment_statistics(
    motion: Motion, constraints: ConstraintSet | None = None, *, local: np.ndarray | None = None
) -> dict[str, dict[str, Any]]:
    """Per non-root segment: lateral swing, relative twist, flexion, KUA fraction, missing.

    The angles are those of :func:`motionsphere.sphere.segment_angles`; for constrained
    segments the lateral swing and twist come from the violation detection, which has already
    computed them (same definitions), so nothing is computed twice.  ``local`` is
    ``motion.local()`` when the caller has it already.
    """
    from .constraints import default_constraints, violations

    skeleton = motion.skeleton
    local = motion.local() if local is None else local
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
            twist = np.rad2deg(twist_about_rest(local[:, i], skeleton, name, w))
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
    """The ``inspect --json`` object: the capture as it is."""
    return {
        "frames": motion.n_frames,
        "fps": motion.fps,
        "duration_s": motion.duration,
        "segments": segment_statistics(motion, constraints),
    }


def _same_frames(motion: Motion, truth: Motion) -> None:
    """A clear error unless the capture and the truth have the same number of frames."""
    if motion.n_frames != truth.n_frames:
        raise ValueError(
            f"capture has {motion.n_frames} frames but the ground truth {truth.n_frames}"
        )


def orientation_errors(motion: Motion, truth: Motion) -> np.ndarray:
    """(T, S) geodesic angle (radians) between estimated and true global orientations."""
    _same_frames(motion, truth)
    return qt.angle_between(motion.orientations, truth.orientations)


def hinge_flexion(local: np.ndarray, skeleton: Skeleton, child: str) -> np.ndarray:
    """(T,) flexion angle (radians) of hinge ``child``: the twist about the hinge axis.

    With ``K = R_p⁻¹ R_c`` the child's rotation relative to its parent and ``Q_rest`` its rest
    value (:meth:`~motionsphere.skeleton.Skeleton.rest_relative`), ``K Q_rest⁻¹`` is the
    rotation away from the rest pose, in the parent frame.  Its swing–twist decomposition
    about ĥ (:meth:`~motionsphere.skeleton.Skeleton.hinge_frame`; paper eq. 1–3 with ĥ in
    place of the bone axis) gives the flexion as the twist angle.  For an admissible joint,
    ``K = rot(ĥ, φ) Q_rest rot(v̂_c, τ)``, so ``K Q_rest⁻¹ = rot(ĥ, φ) rot(d0, τ)`` whose twist
    about ĥ is exactly φ whatever the forearm twist τ; lateral swing does not enter it either
    (it is the swing part).
    """
    i = skeleton.index(child)
    _d0, h, _n = skeleton.hinge_frame(child)
    away = qt.multiply(local[:, i], qt.conjugate(skeleton.rest_relative(child)))
    return qt.twist_angle(away, h)


def hinge_children(skeleton: Skeleton) -> list[str]:
    """The edited hinge segments (knees' and elbows' children) that have a hinge axis."""
    return [c for _p, c in skeleton.limb_pairs if skeleton[c].hinge_axis is not None]


def joint_angle_errors(
    motion: Motion,
    truth: Motion,
    *,
    local: np.ndarray | None = None,
    local_true: np.ndarray | None = None,
    flexion_true: dict[str, np.ndarray] | None = None,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per hinge child: ``(joint angle error, flexion error)``, each (T,) radians.

    The joint angle error is the angle of ``K_truth⁻¹ K`` with ``K = R_parent⁻¹ R_child``: the
    3-D rotation of the child relative to its parent against the truth's, independent of any
    heading or world-frame error the two segments share.  The flexion error is
    ``wrap(φ − φ_truth)`` with φ from :func:`hinge_flexion`, both about the hinge axis of
    ``motion``'s skeleton.  NaN where either side is missing.

    A caller comparing several captures with one truth may pass what does not depend on the
    capture, computed once: ``local`` = ``motion.local()``, ``local_true`` the truth's
    relative orientations in ``motion``'s skeleton (:func:`~motionsphere.motion.
    global_to_local`), ``flexion_true`` = :func:`truth_flexions` of them.
    """
    skeleton = motion.skeleton
    _same_frames(motion, truth)
    local = motion.local() if local is None else local
    if local_true is None:
        local_true = global_to_local(truth.orientations, skeleton.parents)
    if flexion_true is None:
        flexion_true = truth_flexions(local_true, skeleton)
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for child in hinge_children(skeleton):
        i = skeleton.index(child)
        with np.errstate(invalid="ignore"):
            angle = qt.angle_between(local[:, i], local_true[:, i])
            dphi = hinge_flexion(local, skeleton, child) - flexion_true[child]
            out[child] = (angle, np.angle(np.exp(1j * dphi)))
    return out


def truth_flexions(local_true: np.ndarray, skeleton: Skeleton) -> dict[str, np.ndarray]:
    """``{child: (T,) flexion φ}`` (:func:`hinge_flexion`) of every :func:`hinge_children`
    segment: the truth's side of :func:`joint_angle_errors`."""
    with np.errstate(invalid="ignore"):
        return {child: hinge_flexion(local_true, skeleton, child)
                for child in hinge_children(skeleton)}


def rmse(values: np.ndarray, empty: float | None = None) -> float | None:
    """``sqrt(mean v²)`` over the finite entries, ``empty`` without any."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    return float(np.sqrt(np.mean(v * v))) if v.size else empty


def distal_displacement(shmd: Motion, ehmd: Motion) -> dict[str, np.ndarray]:
    """Per edited pair: (T,) displacement (m) of the distal joint by the edit, relative to the
    proximal joint.

    With forward kinematics of the capture's skeleton (:func:`~motionsphere.kinematics.
    forward_kinematics`), the vector from the parent's proximal joint (hip, shoulder) to the
    child's distal end (ankle, wrist) is ``u = R_p o_c + R_c L_c v̂_c``; the displacement is
    ``|u_EHMD − u_SHMD|``.  Zero for a pose-preserving edit (the child's world bone direction
    kept, paper §IV); ``L_c sin β`` where only the lateral swing β was projected out.
    """
    from .kinematics import chain_joints

    skeleton = shmd.skeleton
    pairs = [(skeleton.index(p), skeleton.index(c)) for p, c in skeleton.limb_pairs]
    bones = skeleton.bone_axes * skeleton.lengths[:, None]

    def parent_joint_and_end(m: Motion) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        # forward kinematics of the limb chains only: joints p_s, ends e_s = p_s + R_s L_s v̂_s
        joints = chain_joints(m.orientations, skeleton, [c for _p, c in pairs])
        return {c: (joints[p], joints[c] + qt.rotate(m.orientations[:, c], bones[c]))
                for p, c in pairs}

    before, after = parent_joint_and_end(shmd), parent_joint_and_end(ehmd)
    out: dict[str, np.ndarray] = {}
    for _p, c in pairs:
        (joint_s, end_s), (joint_e, end_e) = before[c], after[c]
        with np.errstate(invalid="ignore"):
            out[skeleton.names[c]] = np.linalg.norm((end_e - joint_e) - (end_s - joint_s),
                                                    axis=-1)
    return out


def distal_displacement_report(shmd: Motion, ehmd: Motion) -> dict[str, dict[str, Any]]:
    """``{child: S}`` of :func:`distal_displacement` in centimetres (median, p95, max)."""
    return {child: summarize(100.0 * d) for child, d in distal_displacement(shmd, ehmd).items()}


#: ``truth_mismatch`` bounds (degrees).  A capture against its own truth stays far below both:
#: real captures show per-segment median orientation errors of 2–10° and a root heading that
#: follows the truth's within a few degrees; synthetic ones about 4° and 2°.  A synthetic walk
#: against a range-of-motion truth of the same length gives 28° (median of the segments'
#: medians) and 18°; against another walk 55° and 43°.
MISMATCH_MEDIAN_ERROR_DEG = 20.0
MISMATCH_HEADING_DEG = 30.0


def truth_mismatch(
    motion: Motion, truth: Motion, errors: np.ndarray | None = None
) -> str | None:
    """Why ``truth`` cannot be this capture's ground truth, or None when it can.

    ``errors`` are :func:`orientation_errors` ``(motion, truth)`` if the caller has them.

    Two tests, each far outside what a capture shows against its own truth, the more specific
    first:

    * the root's heading does not follow the truth's (below);
    * half the segments that the truth holds, or more, have a median orientation error above
      :data:`MISMATCH_MEDIAN_ERROR_DEG` (the median over segments of the per-segment
      medians exceeds it).

    The heading test: the heading difference ``θ(t)`` (the twist about world up of
    ``R(t) R_truth(t)⁻¹``, so no segment axis is assumed) minus its circular mean has a median
    magnitude above :data:`MISMATCH_HEADING_DEG`.  A constant heading offset (an uncalibrated
    world frame) passes this test, a different motion does not.
    """
    from .skeleton import WORLD_UP

    _same_frames(motion, truth)
    err = np.rad2deg(orientation_errors(motion, truth) if errors is None else errors)
    root = int(np.flatnonzero(motion.skeleton.parents < 0)[0])
    with np.errstate(invalid="ignore"):
        theta = qt.twist_angle(qt.multiply(motion.orientations[:, root],
                                           qt.conjugate(truth.orientations[:, root])), WORLD_UP)
    theta = theta[np.isfinite(theta)]
    if theta.size:
        mean = np.angle(np.mean(np.exp(1j * theta)))
        spread = float(np.rad2deg(np.median(np.abs(np.angle(np.exp(1j * (theta - mean)))))))
        if spread > MISMATCH_HEADING_DEG:
            return (f"the {motion.skeleton.names[root]} heading does not follow the truth's "
                    f"(median {spread:.1f}° apart after removing a constant offset, bound "
                    f"{MISMATCH_HEADING_DEG:g}°)")
    medians = {}
    for i, name in enumerate(motion.skeleton.names):
        col = err[:, i]
        if np.any(np.isfinite(col)):
            medians[name] = float(np.nanmedian(col))
    if medians:
        typical = float(np.median(list(medians.values())))
        if typical > MISMATCH_MEDIAN_ERROR_DEG:
            above = sum(v > MISMATCH_MEDIAN_ERROR_DEG for v in medians.values())
            return (f"{above} of {len(medians)} segments have a median orientation error above "
                    f"{MISMATCH_MEDIAN_ERROR_DEG:g}° (median over segments {typical:.1f}°)")
    return None


def compare_report(
    shmd: Motion,
    ehmd: Motion,
    truth: GroundTruth | None = None,
    constraints: ConstraintSet | None = None,
    positions: PositionComparison | Callable[[], PositionComparison] | None = None,
) -> dict[str, Any]:
    """SHMD and EHMD side by side: per-segment statistics, and errors against the truth.

    With a truth, per segment ``orientation_error_deg`` {shmd, ehmd: S}; per hinge child
    ``joint_angle_error_deg`` {shmd, ehmd: S} and ``flexion_error_deg`` {shmd, ehmd:
    {"rmse"}} (:func:`joint_angle_errors`); the position keys of
    :class:`PositionComparison`; ``truth_mismatch`` (:func:`truth_mismatch`: a reason, or
    None when the truth fits).  ``positions`` may be given when the caller needs the
    trajectories too (it is computed from ``truth`` otherwise), or a function that returns it,
    called once everything else is computed (so its work may run meanwhile elsewhere).
    """
    # the relative orientations serve the segment statistics and the joint angle errors
    local = {"shmd": shmd.local(), "ehmd": ehmd.local()}
    before = segment_statistics(shmd, constraints, local=local["shmd"])
    after = segment_statistics(ehmd, constraints, local=local["ehmd"])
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
        rad_s = orientation_errors(shmd, truth.motion)
        report["truth_mismatch"] = truth_mismatch(shmd, truth.motion, errors=rad_s)
        if positions is None:  # here, so its temporaries are gone before the arrays below
            positions = position_report(shmd, ehmd, truth)
        err_s = np.rad2deg(rad_s)
        err_e = np.rad2deg(orientation_errors(ehmd, truth.motion))
        for i, name in enumerate(shmd.skeleton.names):
            if name in segments:
                segments[name]["orientation_error_deg"] = {
                    "shmd": summarize(err_s[:, i]),
                    "ehmd": summarize(err_e[:, i]),
                }
        # the truth's side once for both (the hinge axes are the skeleton's: the same one)
        local_true = global_to_local(truth.motion.orientations, shmd.skeleton.parents)
        flexion_true = truth_flexions(local_true, shmd.skeleton)
        shared = {"local_true": local_true, "flexion_true": flexion_true}
        joints = {key: joint_angle_errors(m, truth.motion, local=local[key],
                                          **(shared if m.skeleton is shmd.skeleton else {}))
                  for key, m in (("shmd", shmd), ("ehmd", ehmd))}
        for child in joints["shmd"]:
            segments[child]["joint_angle_error_deg"] = {
                key: summarize(np.rad2deg(joints[key][child][0])) for key in joints
            }
            segments[child]["flexion_error_deg"] = {
                key: {"rmse": rmse(np.rad2deg(joints[key][child][1]))} for key in joints
            }
        if callable(positions):
            positions = positions()
        # the top-level keys after truth_mismatch, as always (the ones above are per segment)
        report.update(positions.summary)
    return report


class PositionComparison:
    """Position errors of SHMD, EHMD and the truth's own orientations (paper §V-B).

    ``summary`` holds: ``joint_position_error_cm`` (forward kinematics from the true root
    with the truth's fitted skeleton: every segment's distal end), ``pelvis_drift_cm``
    (horizontal drift of the vector-based estimator after aligning the start position and
    heading only, :func:`~motionsphere.kinematics.pelvis_drift`; ``truth_orientations`` is the
    estimator's floor with perfect orientations, ``ideal_anchor`` the floor of any
    foot-anchored estimate on this take, :func:`~motionsphere.kinematics.ideal_anchor_root`),
    ``pelvis_drift_3d_cm`` (the same in 3-D) and ``foot_position_rmse_cm`` (ankles, 3-D).
    ``roots`` keeps the estimated pelvis trajectories for the Fig. 9 plot; ``fitted`` is the
    truth's fitted skeleton (:func:`~motionsphere.kinematics.skeleton_from_truth` of the
    truth and ``shmd``'s skeleton; a caller that has it already may pass it).  ``estimates``
    may hold some of the sources' estimates already made (:func:`estimate_from_truth_start`
    of that source with this ``fitted``, e.g. in another process), by source key.
    """

    def __init__(self, shmd: Motion, ehmd: Motion, truth: GroundTruth,
                 fitted: Skeleton | None = None,
                 estimates: Mapping[str, Any] | None = None) -> None:
        from .kinematics import (
            ideal_anchor_root,
            joint_position_errors,
            pelvis_drift,
            position_rmse_cm,
            skeleton_from_truth,
        )

        if fitted is None:
            fitted = skeleton_from_truth(truth, shmd.skeleton)
        self.fitted = fitted
        self.truth = truth
        self._sources = sources = {"shmd": shmd, "ehmd": ehmd,
                                   "truth_orientations": truth.motion}
        self.truth_root = truth.motion.root_positions
        self.roots: dict[str, np.ndarray] = {}
        drift: dict[str, Any] = {}
        drift_3d: dict[str, Any] = {}
        feet: dict[str, Any] = {}
        estimates = estimates or {}
        for key, motion in sources.items():
            est = estimates[key] if key in estimates else self.estimate(motion)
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
        if self.truth_root is not None and all(f"{s}_foot" in fitted for s in ("right", "left")):
            ankles = np.stack([truth.joints[:, fitted.index(f"{s}_foot")]
                               for s in ("right", "left")], axis=1)
            anchored = ideal_anchor_root(self.truth_root, ankles)
            d = pelvis_drift(anchored, self.truth_root, shmd.fps)
            drift["ideal_anchor"], drift_3d["ideal_anchor"] = d["horizontal"], d["3d"]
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

    def estimate(self, motion: Motion):
        """The vector-based estimate of ``motion``'s orientations with the fitted skeleton,
        started at the true root (:func:`estimate_from_truth_start`)."""
        return estimate_from_truth_start(motion, self.fitted, self.truth_root)

    def drift(self, motion: Motion) -> dict[str, float | None]:
        """Horizontal pelvis drift D of ``motion``'s estimate (as ``pelvis_drift_cm``).

        One of the compared captures itself (the EHMD at the sweep's α of the edit) reuses
        its estimate: the estimator is deterministic, so it is the same trajectory.
        """
        from .kinematics import pelvis_drift

        if self.truth_root is None:
            raise ValueError("the ground truth has no root positions")
        known = [key for key, m in self._sources.items() if m is motion]
        if not known:
            return estimated_drift(motion, self.fitted, self.truth_root)
        return pelvis_drift(self.roots[known[0]], self.truth_root, motion.fps)["horizontal"]


def estimate_from_truth_start(motion: Motion, fitted: Skeleton,
                              truth_root: np.ndarray | None):
    """The vector-based estimate (:func:`~motionsphere.kinematics.estimate_positions`) of
    ``motion``'s orientations with the skeleton ``fitted`` to the truth, started at the true
    root ``truth_root[0]`` (above the origin without one)."""
    from .kinematics import estimate_positions

    initial = None if truth_root is None else truth_root[0]
    return estimate_positions(motion.orientations, fitted, motion.fps, initial_root=initial)


def compared_part(estimate):
    """What :class:`PositionComparison` reads of an estimate it is given: the root and the
    ankles (the other contact points dropped, so an estimate kept or sent for it is smaller)."""
    from dataclasses import replace

    return replace(estimate, feet={name: estimate.feet[name]
                                   for name in ("right_ankle", "left_ankle")
                                   if name in estimate.feet})


def estimated_drift(motion: Motion, fitted: Skeleton,
                    truth_root: np.ndarray) -> dict[str, float | None]:
    """Horizontal pelvis drift D (as ``pelvis_drift_cm``) of :func:`estimate_from_truth_start`
    against the true root path: what :meth:`PositionComparison.drift` gives for a capture it
    has not estimated, without the comparison itself (so it can run beside it)."""
    from .kinematics import pelvis_drift

    root = estimate_from_truth_start(motion, fitted, truth_root).root
    return pelvis_drift(root, truth_root, motion.fps)["horizontal"]


def position_report(shmd: Motion, ehmd: Motion, truth: GroundTruth,
                    fitted: Skeleton | None = None,
                    estimates: Mapping[str, Any] | None = None) -> PositionComparison:
    """Joint position error and pelvis drift for SHMD, EHMD and the truth's orientations
    (``fitted``, ``estimates``: as :class:`PositionComparison` takes them)."""
    return PositionComparison(shmd, ehmd, truth, fitted, estimates)


#: α values of ``eval``'s sweep: pure negation (0) to pose preserving (1), paper §IV.
SWEEP_ALPHAS: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0)


def alpha_sweep(
    positions: PositionComparison,
    edit: Callable[[float], Motion],
    alphas: Sequence[float] = SWEEP_ALPHAS,
    measured: Mapping[float, dict[str, float | None]] | None = None,
) -> dict[str, Any]:
    """EHMD pelvis drift at every α, and the α of the smallest mean drift.

    ``edit(α)`` returns the edited capture at that α (same options otherwise).  Returns
    ``{"pelvis_drift_cm": {"<α>": D}, "best_alpha": α}`` with the α keys written by ``:g``
    (``"0"``, ``"0.25"``, …) and D as :func:`~motionsphere.kinematics.pelvis_drift`'s
    horizontal drift; ``best_alpha`` is None when no drift could be measured.  ``measured``
    holds D for some α already (:func:`estimated_drift` of ``edit(α)``, e.g. computed in
    another process); the others are measured here.
    """
    measured = measured or {}
    drifts = {f"{a:g}": measured[a] if a in measured else positions.drift(edit(float(a)))
              for a in alphas}
    means = {a: d["mean"] for a, d in zip(alphas, drifts.values(), strict=True)
             if d["mean"] is not None and np.isfinite(d["mean"])}
    best = min(means, key=means.__getitem__) if means else None
    return {"pelvis_drift_cm": drifts, "best_alpha": None if best is None else float(best)}
