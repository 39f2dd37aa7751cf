"""Position errors against a ground truth: headings, start alignment, pelvis drift, the ideal
foot anchor, joint position errors.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .. import quaternion as qt
from ..metrics import summarize_drift
from ..motion import GroundTruth
from ..skeleton import Skeleton
from .forward import _UP, _segment_quaternions, chain_joints, skeleton_from_truth


# ====================================================================== errors against truth
def heading_angle(orientations: np.ndarray, forward: Sequence[float]) -> np.ndarray:
    """Heading (yaw about +y, radians, 0 = facing +z, +π/2 = facing +x) of a segment.

    ``forward`` is the segment-local direction that faces forward in the rest pose, i.e.
    ``R_rest⁻¹ (0, 0, 1)``: −y for the pelvis of the built-in (TotalCapture) skeleton.  It is
    required because no segment frame is assumed (every source has its own).
    """
    f = qt.rotate(np.asarray(orientations, dtype=np.float64), np.asarray(forward, float))
    return np.arctan2(f[..., 0], f[..., 2])


def _yaw(v: np.ndarray) -> float:
    return float(np.arctan2(v[0], v[2]))


def align_start(
    estimate_root: np.ndarray,
    truth_root: np.ndarray,
    fps: float = 60.0,
    *,
    seconds: float = 1.0,
    estimate_heading: float | None = None,
    truth_heading: float | None = None,
    min_travel: float = 0.1,
) -> np.ndarray:
    """The estimate moved onto the truth's start position and initial heading, nothing more.

    A rotation about the vertical through the estimate's first valid point, then a
    translation onto the truth's first valid point.  The rotation angle is the difference
    of the headings of the horizontal displacement over the first ``seconds`` (both must
    travel at least ``min_travel`` m); if either barely moves, the given
    ``estimate_heading``/``truth_heading`` (radians, e.g. :func:`heading_angle` of the
    pelvis at the first frame) are used, else no rotation.  Drift is what remains.
    """
    est = np.asarray(estimate_root, dtype=np.float64)
    tru = np.asarray(truth_root, dtype=np.float64)
    if est.shape != tru.shape or est.ndim != 2 or est.shape[1] != 3:
        raise ValueError(f"need two (T, 3) arrays, got {est.shape} and {tru.shape}")
    both = np.flatnonzero(np.all(np.isfinite(est), 1) & np.all(np.isfinite(tru), 1))
    if both.size == 0:
        return np.full_like(est, np.nan)
    t0 = int(both[0])
    window = both[both <= t0 + max(int(round(seconds * fps)), 1)]
    t1 = int(window[-1])
    d_est = (est[t1] - est[t0]) * [1.0, 0.0, 1.0]
    d_tru = (tru[t1] - tru[t0]) * [1.0, 0.0, 1.0]
    angle = 0.0
    if min(np.linalg.norm(d_est), np.linalg.norm(d_tru)) >= min_travel:
        angle = _yaw(d_tru) - _yaw(d_est)
    elif estimate_heading is not None and truth_heading is not None:
        angle = float(truth_heading) - float(estimate_heading)
    q = qt.from_axis_angle(_UP, angle)
    return qt.rotate(q, est - est[t0]) + tru[t0]


#: Below this pelvis path length (m) drift per metre is not reported (standing still).
MIN_PATH_M = 0.5


def _usable_path(length: float) -> float:
    return length if length >= MIN_PATH_M else math.nan


def path_length(positions: np.ndarray, axes: Sequence[int] = (0, 1, 2)) -> float:
    """Length (m) of a trajectory over consecutive finite frames, in the given world axes.

    ``Σ_t |x(t) − x(t−1)|`` over the pairs of consecutive frames where both are finite (a gap
    contributes nothing: the path across it is not known).
    """
    x = np.asarray(positions, dtype=np.float64)[:, list(axes)]
    with np.errstate(invalid="ignore"):
        steps = np.linalg.norm(np.diff(x, axis=0), axis=1)
    return float(np.sum(steps[np.isfinite(steps)]))


def pelvis_drift(
    estimate_root: np.ndarray,
    truth_root: np.ndarray,
    fps: float = 60.0,
    *,
    align: bool = True,
    **align_kwargs: float,
) -> dict[str, dict[str, float]]:
    """Pelvis drift against the truth, centimetres (``eval``'s ``pelvis_drift_cm``).

    After :func:`align_start` (start position and initial heading only), the error
    ``e(t) = |r̂(t) − r(t)|`` horizontally (x, z) and in 3-D; returns
    ``{"horizontal": D, "3d": D}`` with ``D = {"mean", "max", "rmse", "per_metre_pct"}``
    over the frames where both are finite (NaN when there are none).  ``per_metre_pct`` is
    the mean drift per metre of the truth's pelvis path, ``100 · mean e / L`` with ``L`` the
    :func:`path_length` of ``truth_root`` (horizontal, resp. 3-D), so takes of different
    lengths compare; NaN when the truth moves less than :data:`MIN_PATH_M`.
    """
    est = np.asarray(estimate_root, dtype=np.float64)
    tru = np.asarray(truth_root, dtype=np.float64)
    if align:
        est = align_start(est, tru, fps, **align_kwargs)
    diff = est - tru
    return {
        "horizontal": summarize_drift(np.linalg.norm(diff[:, [0, 2]], axis=1), empty=math.nan,
                                      path_m=_usable_path(path_length(tru, (0, 2)))),
        "3d": summarize_drift(np.linalg.norm(diff, axis=1), empty=math.nan,
                              path_m=_usable_path(path_length(tru))),
    }


def ideal_anchor_root(truth_root: np.ndarray, ankles: np.ndarray) -> np.ndarray:
    """Pelvis path of the simplest anchor: the lower of the two **true** ankles stays put.

    The floor an orientation-only estimator can be compared with on a given take.  While
    ankle ``k`` supports (the lower one, world height y, over each frame interval) its world
    position is taken as fixed, so the pelvis moves by the true pelvis-to-ankle vector only:

    ``r(t) − r(t−1) = (p(t) − p(t−1)) − (a_k(t) − a_k(t−1))``,  ``r(0) = p(0)``

    (``p`` the true pelvis, ``a_k`` the true ankle), i.e. ``r(t) = p(t) − Σ slip``: the error
    is exactly the slip of the supporting ankle accumulated over the take (heel and toe rolls,
    pivots, shuffles), which a vector-based estimator cannot avoid either.  Vectorized (a
    cumulative sum).  Intervals where the pelvis or either ankle is missing add no slip (the
    anchor holds across the gap); frames with a missing pelvis are NaN in the result.

    Parameters
    ----------
    truth_root : (T, 3) true pelvis (root joint) positions, metres.
    ankles : (T, 2, 3) true ankle positions (right, left), metres.
    """
    p = np.asarray(truth_root, dtype=np.float64)
    a = np.asarray(ankles, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or a.shape != (p.shape[0], 2, 3):
        raise ValueError(f"need (T, 3) pelvis and (T, 2, 3) ankles, got {p.shape}, {a.shape}")
    if p.shape[0] == 0:
        return p.copy()
    with np.errstate(invalid="ignore"):
        mid_height = 0.5 * (a[1:, :, 1] + a[:-1, :, 1])  # (T-1, 2)
        support = np.where(mid_height[:, 1] < mid_height[:, 0], 1, 0)
        step = np.diff(a, axis=0)[np.arange(p.shape[0] - 1), support]  # (T-1, 3)
    known = np.all(np.isfinite(step), axis=1) & np.all(np.isfinite(np.diff(p, axis=0)), axis=1)
    step = np.where(known[:, None], step, 0.0)
    slip = np.concatenate([np.zeros((1, 3)), np.cumsum(step, axis=0)])
    return p - slip


def position_rmse_cm(estimated: np.ndarray, truth: np.ndarray) -> float:
    """RMSE of 3-D positions in cm, ``sqrt(mean_t |x̂ − x|²)``, over frames finite in both."""
    est = np.asarray(estimated, dtype=np.float64)
    tru = np.asarray(truth, dtype=np.float64)
    if est.shape != tru.shape:
        raise ValueError(f"shapes differ: {est.shape} vs {tru.shape}")
    d2 = np.sum((est - tru) ** 2, axis=-1)
    d2 = d2[np.isfinite(d2)]
    return float(np.sqrt(d2.mean()) * 100.0) if d2.size else float("nan")


def joint_position_errors(
    orientations: np.ndarray,
    skeleton: Skeleton,
    truth: GroundTruth,
    *,
    fit: bool = True,
) -> np.ndarray:
    """(T, S) distance (m) of every segment's distal end from the truth's.

    Forward kinematics from the **true** root positions with the truth's fitted skeleton
    (:func:`skeleton_from_truth`, unless ``fit=False``), so the error isolates the
    orientations: wrists for the lower arms, ankles for the lower legs, knees for the upper
    legs, toes for the feet.  NaN where either side is unknown.  The root's own error is
    zero by construction.  This is ``eval``'s ``joint_position_error_cm`` (times 100).
    """
    fitted = skeleton_from_truth(truth, skeleton) if fit else skeleton
    root = truth.motion.root_positions
    if root is None:
        root = truth.joints[:, skeleton.parents < 0][:, 0]
    orientations = np.asarray(orientations, dtype=np.float64)
    true_ends = np.asarray(truth.ends, dtype=np.float64)
    # forward_kinematics one segment at a time: the same values, (T, 3) temporaries only
    joints = chain_joints(orientations, fitted, range(len(fitted)), root)
    bones = fitted.bone_axes * fitted.lengths[:, None]
    out = np.empty(orientations.shape[:2])
    with np.errstate(invalid="ignore"):
        for i, joint in joints.items():
            end = joint + qt.rotate(_segment_quaternions(orientations, i), bones[i])
            out[:, i] = np.linalg.norm(end - true_ends[:, i], axis=-1)
    return out
