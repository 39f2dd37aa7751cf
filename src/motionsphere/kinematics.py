"""Forward kinematics, the ellipsoid avatar and vector-based position estimation.

Forward kinematics
------------------
Each segment ``s`` has a proximal joint ``p_s`` and a distal end ``e_s``:

``p_s = p_parent + R_parent · o_s``  (``o_s`` the joint offset in the parent frame,
                                   ``L_parent v̂_parent`` for limbs attached at bone ends)
``e_s = p_s + R_s · (L_s v̂_s)``

The root joint sits at the given root positions (or the origin).

Position estimation (paper §V-B, its ref. [9])
----------------------------------------------
IMUs give orientations only.  The pelvis position follows from them by the *vector* method:
while a foot supports the body, its contact point with the ground stays fixed in the world,
and the pelvis is that anchor minus the forward-kinematic vector pelvis → contact point,

``r(t) = A_k − c_a(t)``,   ``c_a(t) = (FK of the leg chain with the root at the origin)``.

At each hand-over (a new stance foot, or a roll from heel to toe) the new anchor is placed
where the new contact point is at that frame, so ``r`` is continuous; a flat floor pulls the
anchor's height back to the floor over a short settling time so that hand-over offsets do
not accumulate vertically.  See :func:`estimate_positions`; its causal one-frame-at-a-time
form, :class:`motionsphere.stream.LivePositionEstimator`, calls the same per-frame rules
defined here.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from . import quaternion as qt
from .metrics import summarize_drift
from .motion import GroundTruth
from .savgol import savgol_filter
from .skeleton import Skeleton, totalcapture_skeleton

__all__ = [
    "GRAVITY",
    "Ellipsoids",
    "PositionEstimate",
    "align_start",
    "avatar_ellipsoids",
    "chain_joints",
    "contact_points",
    "detect_support",
    "estimate_positions",
    "forward_kinematics",
    "heading_angle",
    "ideal_anchor_root",
    "joint_position_errors",
    "path_length",
    "pelvis_drift",
    "position_rmse_cm",
    "skeleton_for_height",
    "skeleton_from_truth",
    "support_segments",
]

#: Standard gravity, m/s² (ballistic flight, take-off test).
GRAVITY = 9.80665

_UP = np.array([0.0, 1.0, 0.0])
_SIDES = ("right", "left")  # support index 0 = right foot, 1 = left foot


# ====================================================================== forward kinematics
def forward_kinematics(
    orientations: np.ndarray,
    skeleton: Skeleton,
    root_positions: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Proximal joints and distal ends of every segment, each (T, S, 3) metres.

    Vectorized over frames; one step per segment down the tree.  NaN orientations propagate
    NaN into the positions that depend on them (never invented).
    """
    orientations = np.asarray(orientations, dtype=np.float64)
    n_frames, n_seg = orientations.shape[:2]
    offsets = skeleton.offsets()
    joints = np.zeros((n_frames, n_seg, 3))
    if root_positions is not None:
        joints[:, skeleton.parents < 0] = np.asarray(root_positions, dtype=np.float64)[:, None]
    for i, p in enumerate(skeleton.parents):
        if p >= 0:
            joints[:, i] = joints[:, p] + qt.rotate(orientations[:, p], offsets[i])
    ends = joints + qt.rotate(orientations, skeleton.bone_axes * skeleton.lengths[:, None])
    return joints, ends


def _segment_quaternions(orientations: np.ndarray, i: int) -> np.ndarray:
    """(T, 4) orientations of segment ``i`` laid out component by component in memory.

    :func:`~motionsphere.quaternion.rotate` then reads each component contiguously instead
    of through the (T, S, 4) array's stride, which halves its time; the values are the same.
    """
    return np.ascontiguousarray(orientations[:, i].T).T


def chain_joints(
    orientations: np.ndarray,
    skeleton: Skeleton,
    segments: Sequence[int],
    root_positions: np.ndarray | None = None,
) -> dict[int, np.ndarray]:
    """Proximal joints (T, 3) of ``segments`` (indices) and of every segment above them.

    :func:`forward_kinematics` restricted to the chains from the root down to ``segments``
    (the same values: the same operations), for a caller that needs a few limbs, or one
    segment at a time, and not all joints and ends of every segment at once.
    """
    orientations = np.asarray(orientations, dtype=np.float64)
    offsets = skeleton.offsets()
    needed: set[int] = set()
    for i in segments:
        while i >= 0 and i not in needed:
            needed.add(i)
            i = int(skeleton.parents[i])
    joints: dict[int, np.ndarray] = {}
    quats: dict[int, np.ndarray] = {}
    for i in sorted(needed):  # parents before children, as in the skeleton's order
        p = int(skeleton.parents[i])
        if p >= 0:
            if p not in quats:
                quats[p] = _segment_quaternions(orientations, p)
            joints[i] = joints[p] + qt.rotate(quats[p], offsets[i])
        elif root_positions is None:
            joints[i] = np.zeros((orientations.shape[0], 3))
        else:
            joints[i] = np.array(root_positions, dtype=np.float64)
    return joints


def contact_points(
    orientations: np.ndarray,
    skeleton: Skeleton,
    joints: np.ndarray,
    segment: str,
) -> dict[str, np.ndarray]:
    """World positions (T, 3) of the named contact points (e.g. heel, toe) of ``segment``."""
    i = skeleton.index(segment)
    return {
        name: joints[:, i] + qt.rotate(orientations[:, i], np.asarray(local, dtype=np.float64))
        for name, local in skeleton.segments[i].contacts.items()
    }


# ====================================================================== skeletons
def skeleton_for_height(height: float) -> Skeleton:
    """The built-in TotalCapture skeleton scaled to a body height in metres."""
    if not (np.isfinite(height) and height > 0):
        raise ValueError(f"body height must be positive, got {height}")
    return totalcapture_skeleton(height)


def skeleton_from_truth(truth: GroundTruth, skeleton: Skeleton | None = None) -> Skeleton:
    """Bone vectors and joint offsets fitted to ground-truth positions.

    For every segment whose joint and end are known, the bone vector in the segment's own
    frame is ``b_s = median_t R_s⁻¹ (e_s − p_s)`` (componentwise median over the frames where
    both are finite); its length is ``L_s`` and its direction the fitted bone axis (a real
    skeleton's distal joint need not lie exactly on the template's axis: TotalCapture's chest
    joint sits 3 cm behind the pelvis's −z axis).  For every child ``c`` of ``p`` with both
    joints known, the offset in the parent frame is ``o_c = median_t R_p⁻¹ (p_c − p_p)``.
    Joint kinds, hinge axes and rest pose are the template's.  With a rigid truth
    ``forward_kinematics(truth.motion.orientations, fitted, truth.motion.root_positions)``
    reproduces ``truth.joints`` and ``truth.ends`` to rounding.

    Offsets that equal the fitted parent end ``b_p`` (within 1e-9 m) stay "attached at the
    parent's end", so :meth:`Skeleton.with_lengths` keeps working on the result.  Foot
    contact points are scaled by the ratio of fitted to template foot length.

    Parameters
    ----------
    truth : reference positions; its columns follow ``truth.motion.skeleton``.
    skeleton : the template (segment order must match the truth's); default the truth's own.
    """
    skeleton = truth.motion.skeleton if skeleton is None else skeleton
    if tuple(skeleton.names) != tuple(truth.motion.skeleton.names):
        raise ValueError(
            "template skeleton segments differ from the truth's: "
            f"{skeleton.names} vs {truth.motion.skeleton.names}"
        )
    # segment-major copies, so that each segment's series is contiguous (the same values):
    # joints[i], ends[i] (T, 3) and the inverse orientations R_s⁻¹ component by component
    joints = np.ascontiguousarray(np.moveaxis(np.asarray(truth.joints, dtype=np.float64), 1, 0))
    ends = np.ascontiguousarray(np.moveaxis(np.asarray(truth.ends, dtype=np.float64), 1, 0))
    inverse = np.ascontiguousarray(np.moveaxis(
        qt.conjugate(np.asarray(truth.motion.orientations, dtype=np.float64)), 0, -1))
    fitted_vec = skeleton.bone_axes * skeleton.lengths[:, None]
    for i in range(len(skeleton)):  # per segment: (T, 3) temporaries, not (T, S, 3)
        with np.errstate(invalid="ignore"):
            bones_t = qt.rotate(inverse[i].T, ends[i] - joints[i])
        ok = np.all(np.isfinite(bones_t), axis=-1)
        if np.any(ok):
            vec = np.median(bones_t[ok], axis=0)
            if np.linalg.norm(vec) > 1e-9:
                fitted_vec[i] = vec
    fitted_len = np.linalg.norm(fitted_vec, axis=-1)

    segments = []
    for i, seg in enumerate(skeleton.segments):
        p = skeleton.parents[i]
        update: dict[str, Any] = {
            "length": float(fitted_len[i]),
            "bone_axis": tuple(float(v) for v in fitted_vec[i] / fitted_len[i]),
        }
        if p >= 0:
            rel = qt.rotate(inverse[p].T, joints[i] - joints[p])
            ok = np.all(np.isfinite(rel), axis=-1)
            if np.any(ok):
                off = np.median(rel[ok], axis=0)
                at_end = fitted_vec[p]
                update["offset"] = None if np.allclose(off, at_end, rtol=0, atol=1e-9) else (
                    tuple(float(v) for v in off)
                )
            elif seg.offset is not None:
                update["offset"] = seg.offset
        if seg.contacts and seg.length > 0:
            k = fitted_len[i] / seg.length
            update["contacts"] = {n: tuple(np.multiply(v, k)) for n, v in seg.contacts.items()}
        segments.append(replace(seg, **update))
    return Skeleton(segments, name=f"{skeleton.name}-fitted")


# ====================================================================== avatar
#: Ellipsoid radii across the bone as fractions of the segment length: (first, second)
#: cross axis in the segment frame's axis order after removing the bone axis.  Pelvis and
#: chest are wide (x) and shallow (z); limbs are round; the head is nearly a sphere.
_WIDTH_FRACTION: dict[str, tuple[float, float]] = {
    "pelvis": (0.53, 0.37),
    "chest": (0.71, 0.46),
    "head": (0.39, 0.43),
    "upper_arm": (0.17, 0.17),
    "lower_arm": (0.15, 0.15),
    "upper_leg": (0.17, 0.17),
    "lower_leg": (0.13, 0.13),
}


def _kind_of(name: str) -> str:
    for key in ("foot", "pelvis", "chest", "head", "upper_arm", "lower_arm", "upper_leg",
                "lower_leg"):
        if key in name:
            return key
    return "other"


@dataclass(frozen=True)
class Ellipsoids:
    """The avatar: one ellipsoid per segment and frame (paper §I, "parametric ellipsoids").

    Attributes
    ----------
    centers : (T, S, 3) world centres, metres.
    rotations : (T, S, 4) wxyz ellipsoid → world; equal to the segment orientations R_s, so
        ``radii`` are along the segment's own axes.
    radii : (S, 3) semi-axes along the segment frame's x, y, z.
    names : segment names, in column order.
    """

    centers: np.ndarray
    rotations: np.ndarray
    radii: np.ndarray
    names: tuple[str, ...] = ()

    def surface(
        self, frame: int, n_lat: int = 10, n_lon: int = 16
    ) -> tuple[np.ndarray, np.ndarray]:
        """Triangle meshes of every ellipsoid at one frame.

        Returns ``vertices (S, V, 3)`` world positions and ``faces (F, 3)`` vertex indices
        (the same for every segment): ``x = c + R (radii ∘ u)`` for points ``u`` of a UV
        unit sphere.
        """
        unit, faces = _unit_sphere(n_lat, n_lon)
        local = unit[None, :, :] * self.radii[:, None, :]
        rot = self.rotations[frame][:, None, :]
        return self.centers[frame][:, None, :] + qt.rotate(rot, local), faces


def _unit_sphere(n_lat: int, n_lon: int) -> tuple[np.ndarray, np.ndarray]:
    theta = np.linspace(0.0, np.pi, n_lat + 1)
    phi = np.linspace(0.0, 2.0 * np.pi, n_lon, endpoint=False)
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    verts = np.stack([np.sin(th) * np.cos(ph), np.cos(th), np.sin(th) * np.sin(ph)], -1)
    verts = verts.reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n_lat), np.arange(n_lon), indexing="ij")
    a = i * n_lon + j
    b = i * n_lon + (j + 1) % n_lon
    c = a + n_lon
    d = b + n_lon
    faces = np.concatenate([np.stack([a, c, b], -1), np.stack([b, c, d], -1)]).reshape(-1, 3)
    return verts, faces


def avatar_ellipsoids(
    orientations: np.ndarray,
    skeleton: Skeleton,
    root_positions: np.ndarray | None = None,
) -> Ellipsoids:
    """An ellipsoid per segment along its bone (the avatar of the paper's figures).

    Limb, trunk and head ellipsoids are centred mid-bone, ``p_s + R_s (L_s/2) v̂_s``, with
    semi-axis ``L_s/2`` along the bone and widths proportional to the length (wide, shallow
    pelvis and chest; near-spherical head).  A foot with ``heel``/``toe`` contact points is a
    flat ellipsoid whose sole touches both points: centre above their midpoint by its
    half-height, long semi-axis half the heel–toe distance.  NaN orientations give NaN
    centres and rotations for the segments they affect.
    """
    orientations = np.asarray(orientations, dtype=np.float64)
    joints, _ = forward_kinematics(orientations, skeleton, root_positions)
    n_seg = len(skeleton)
    local_center = np.zeros((n_seg, 3))
    radii = np.zeros((n_seg, 3))
    for i, seg in enumerate(skeleton.segments):
        length = skeleton.lengths[i]
        axis = skeleton.bone_axes[i]
        k = int(np.argmax(np.abs(axis)))
        cross = [a for a in range(3) if a != k]
        kind = _kind_of(seg.name)
        if kind == "foot" and {"heel", "toe"} <= set(seg.contacts):
            heel = np.asarray(seg.contacts["heel"], dtype=np.float64)
            toe = np.asarray(seg.contacts["toe"], dtype=np.float64)
            half_height = 0.2 * length
            # sole plane: "down" of the foot is the contact side, perpendicular to heel→toe
            along = toe - heel
            span = float(np.linalg.norm(along))
            mid = 0.5 * (heel + toe)
            down = mid - np.dot(mid, along) / span**2 * along  # ankle → sole, ⟂ heel→toe
            down_n = down / max(float(np.linalg.norm(down)), 1e-12)
            local_center[i] = mid - half_height * down_n
            kk = int(np.argmax(np.abs(along)))
            dd = int(np.argmax(np.abs(down_n)))
            radii[i] = 0.26 * length
            radii[i, kk] = 0.5 * span * 1.05
            radii[i, dd] = half_height
            continue
        fx, fz = _WIDTH_FRACTION.get(kind, (0.15, 0.15))
        radii[i, k] = 0.5 * length
        radii[i, cross[0]] = fx * length
        radii[i, cross[1]] = fz * length
        local_center[i] = 0.5 * length * axis
    centers = joints + qt.rotate(orientations, local_center)
    return Ellipsoids(centers, orientations.copy(), radii, tuple(skeleton.names))


# ====================================================================== support detection
@dataclass(frozen=True)
class _Defaults:
    """Default parameters of the vector method, in one place for :func:`detect_support`,
    :func:`estimate_positions` and :class:`motionsphere.stream.LivePositionEstimator`
    (their docstrings say what each means)."""

    hysteresis: float = 0.02
    swing_height: float = 0.03
    land_height: float = 0.01
    land_speed: float = 0.5
    min_stance: float = 0.1
    pivot_margin: float = 0.003
    level_ground: bool = True
    settle: float = 0.15
    smooth: float = 0.1  # batch only (the live estimator does not smooth)
    flat_height: float = 0.01  # a foot is flat when its contact points are this level


_DEFAULT = _Defaults()


# The per-frame rules of the vector method live here once.  The batch estimator
# (detect_support, estimate_positions) applies them vectorized over frames; the causal live
# estimator (motionsphere.stream.LivePositionEstimator) calls the same functions on one frame
# of plain floats: the predicates below work on floats and on arrays alike.
@dataclass(frozen=True)
class _FootChain:
    """Where one foot's contact points are: the kinematic chain and points in its last frame.

    ``chain`` runs root → ``segment``; ``locals`` are the points in ``segment``'s frame
    relative to its proximal joint, named ``names``: a foot segment's ``contacts`` (heel,
    toe) and its proximal joint (the ankle, ``(0, 0, 0)``), or, without a foot segment, the
    lower leg's distal end (also called the ankle).
    """

    foot: int  # 0 right, 1 left
    side: str
    chain: tuple[int, ...]
    segment: int
    locals: tuple[tuple[float, float, float], ...]
    names: tuple[str, ...]


def _foot_chains(skeleton: Skeleton) -> tuple[_FootChain, ...]:
    """The contact point layout of both feet (right first), see :class:`_FootChain`."""
    out = []
    for f, side in enumerate(_SIDES):
        foot_name, shank_name = f"{side}_foot", f"{side}_lower_leg"
        if foot_name in skeleton:
            i = skeleton.index(foot_name)
            seg = skeleton.segments[i]
            pts = [tuple(float(x) for x in v) for v in seg.contacts.values()]
            names = list(seg.contacts)
            pts.append((0.0, 0.0, 0.0))
        elif shank_name in skeleton:
            i = skeleton.index(shank_name)
            pts = [tuple(float(x) for x in skeleton.bone_axes[i] * skeleton.lengths[i])]
            names = []
        else:
            raise ValueError(f"skeleton {skeleton.name!r} has no {side} foot or lower leg")
        names.append("ankle")
        chain = [i]
        while skeleton.parents[chain[-1]] >= 0:
            chain.append(int(skeleton.parents[chain[-1]]))
        out.append(_FootChain(f, side, tuple(reversed(chain)), i, tuple(pts), tuple(names)))
    return tuple(out)


def support_segments(skeleton: Skeleton) -> frozenset[int]:
    """The segments whose orientations :func:`estimate_positions` reads (by index).

    The chains from the root down to each foot (or lower leg) of :func:`_foot_chains`: the
    estimate of two captures that agree on these columns is the same, whatever the others.
    """
    return frozenset(i for c in _foot_chains(skeleton) for i in c.chain)


def _foot_points(
    orientations: np.ndarray, skeleton: Skeleton
) -> tuple[np.ndarray, tuple[str, ...], np.ndarray]:
    """Contact points of both feet relative to the root joint (root at the origin).

    Returns ``points (T, P, 3)``, their names (``"right_heel"``, …, ``"left_ankle"``) and the
    foot (0 right, 1 left) each belongs to, laid out by :func:`_foot_chains`: forward
    kinematics ``p_s = p_parent + R_parent o_s`` down each chain, then
    ``c_j = p_s + R_s l_j`` for the local points ``l_j`` of the chain's last segment.
    """
    chains = _foot_chains(skeleton)
    # forward kinematics of the chains root → feet only (not arms, head, distal ends)
    joints = chain_joints(orientations, skeleton, [c.segment for c in chains])
    pts, names, foot = [], [], []
    for c in chains:
        i = c.segment
        q = _segment_quaternions(orientations, i)
        for name, local in zip(c.names, c.locals, strict=True):
            # the ankle of a foot segment is its proximal joint itself (no rotation needed)
            pts.append(joints[i] if not any(local) and name == "ankle" else
                       joints[i] + qt.rotate(q, np.asarray(local)))
            names.append(f"{c.side}_{name}")
            foot.append(c.foot)
    return np.stack(pts, axis=1), tuple(names), np.asarray(foot)


def _contact_mask(names: Sequence[str]) -> np.ndarray:
    """(P,) True for the contact points (heel, toe, …) among :func:`_foot_points`' names."""
    return np.array([not n.endswith("_ankle") for n in names], dtype=bool)


def _pivot_beaten(h_pivot: Any, h_low: Any, margin: float) -> Any:
    """Pivot rule: the current pivot gives way when it is above the lowest point by ``margin``."""
    return h_pivot > h_low + margin


def _swung(d: Any, swing_height: float) -> Any:
    """The other foot, ``d`` m above the supporting one, has swung (risen ``swing_height``)."""
    return d > swing_height


def _touched_down(d: Any, speed: Any, land_height: float, land_speed: float) -> Any:
    """Touch-down of the other foot: back within ``land_height`` and planted.

    Planted: the two feet's pivots move relative to each other slower than ``land_speed``.
    """
    return (d < land_height) & (speed < land_speed)


def _below(d: Any, hysteresis: float) -> Any:
    """The other foot is lower than the supporting one by more than ``hysteresis``."""
    return d < -hysteresis


def _dragged(d: Any, speed: Any, land_speed: float, other_flat: Any, own_flat: Any) -> Any:
    """Shuffle rule: the supporting foot is the one moving, so support passes to the other.

    The other foot lies flat (all its contact points level, :func:`_flat`) and not higher
    (``d ≤ 0``) while the supporting foot rests on one point only (heel or toe, the other
    points raised), and the two feet's pivots move relative to each other faster than
    ``land_speed``: one of them slides, and a flat foot carrying the body does not — it is
    the one-point foot that drags (a turn on the spot, shuffling), which a pivoting foot,
    whose pivot stays where it is, never does.
    """
    return (d <= 0.0) & (speed > land_speed) & (other_flat > own_flat)


def _flat(heights: Sequence[float], flat_height: float) -> bool:
    """A foot with the given contact point heights (heel, toe, …; not the ankle) is flat.

    A foot without contact points (only an ankle) counts as flat, so the shuffle rule never
    fires for it.
    """
    return not heights or max(heights) - min(heights) <= flat_height


def _refractory_frames(min_stance: float, fps: float) -> int:
    """Frames after a hand-over in which support may not change again (at least one)."""
    return max(int(round(min_stance * fps)), 1)


def _first_support(h: np.ndarray) -> int:
    """The foot that starts a support run: lower on average over the rows of ``h`` (n, 2).

    Ties go to the right foot (0).  The batch estimator passes the next quarter second
    (look-ahead), the live one the current frame only.
    """
    return int(np.argmin(np.asarray(h, dtype=np.float64).mean(axis=0)))


def _hysteretic_argmin(values: np.ndarray, margin: float) -> np.ndarray:
    """Index of the lowest column per row, switching only when beaten by ``margin``.

    The state keeps its column while that column is within ``margin`` of the row minimum
    and jumps to the row's arg-min otherwise (a Schmitt trigger for ``n`` candidates).
    Rows with a NaN give −1 and the state restarts at the arg-min after them.  The loop runs
    over switches (binary search for the next frame where the current column drops out),
    not over frames.
    """
    values = np.asarray(values, dtype=np.float64)
    n_frames, n = values.shape
    out = np.full(n_frames, -1, dtype=np.int64)
    valid = np.all(np.isfinite(values), axis=1)
    if not np.any(valid):
        return out
    filled = np.where(valid[:, None], values, np.inf)
    amin = np.argmin(filled, axis=1)
    low = filled[np.arange(n_frames), amin]
    drop = _pivot_beaten(filled, low[:, None], margin) | ~valid[:, None]
    drop_frames = [np.flatnonzero(drop[:, j]) for j in range(n)]
    valid_frames = np.flatnonzero(valid)
    t = int(valid_frames[0])
    while t < n_frames:
        j = int(amin[t])
        frames = drop_frames[j]
        k = frames.searchsorted(t)  # the method: np.searchsorted's wrapper costs per call
        end = int(frames[k]) if k < frames.size else n_frames
        out[t:end] = j
        t = end
        if t < n_frames and not valid[t]:
            k = valid_frames.searchsorted(t)
            t = int(valid_frames[k]) if k < valid_frames.size else n_frames
    return out


def _savgol_window(smooth: float, fps: float) -> int:
    """Savitzky–Golay window over ``smooth`` seconds: odd, at least 5 frames."""
    return max(int(round(smooth * fps)) | 1, 5)


def _near_gap(valid: np.ndarray, window: int) -> np.ndarray:
    """(T,) bool: a missing frame lies within the centred ``window`` around the frame."""
    return np.convolve((~valid).astype(np.float64), np.ones(window), mode="same") > 0


def _decision_heights(points: np.ndarray, fps: float, smooth: float) -> np.ndarray:
    """Contact heights (T, P) for the support decisions, Savitzky–Golay smoothed.

    Smoothing (quadratic, over ``smooth`` s) keeps the shape of a step but averages out
    frame-to-frame orientation noise, which would otherwise flip support between feet
    whose heights differ by less than the noise.  Missing frames stay NaN; frames whose
    window touches a gap keep their raw value.  The result is rounded to 1e-9 m.
    """
    heights = points[..., 1].copy()
    valid = np.all(np.isfinite(points), axis=(1, 2))
    window = _savgol_window(smooth, fps)
    if heights.shape[0] >= window:
        sm = savgol_filter(np.where(valid[:, None], heights, 0.0), window, 2, axis=0)
        near_gap = _near_gap(valid, window)
        use = valid & ~near_gap
        heights[use] = sm[use]
    # Rounded to a nanometre: an exact truth has exact ties (two flat feet at one height),
    # and a tie must break the same way whatever the rounding of the orientations (the
    # segment frames a file uses, the order of a product) — not by 1e-16 of noise.
    return np.round(heights, 9)


def _pivots(heights: np.ndarray, foot: np.ndarray, pivot_margin: float) -> np.ndarray:
    """(T, 2) point index of each foot's lowest contact point, with hysteresis."""
    out = np.full((heights.shape[0], 2), -1, dtype=np.int64)
    for f in (0, 1):
        idx = np.flatnonzero(foot == f)
        local = _hysteretic_argmin(heights[:, idx], pivot_margin)
        out[:, f] = np.where(local >= 0, idx[np.maximum(local, 0)], -1)
    return out


def _next(frames: list[int], t: int, n_frames: int) -> int:
    """First entry of sorted ``frames`` that is >= t (``n_frames`` if none).

    A list and :func:`bisect.bisect_left` (``np.searchsorted``'s side="left"): the support
    loops call this a few times per hand-over, where numpy's per-call overhead dominates.
    """
    k = bisect.bisect_left(frames, t)
    return frames[k] if k < len(frames) else n_frames


def _relative_pivot_speed(points: np.ndarray, pivots: np.ndarray, valid: np.ndarray,
                          fps: float, smooth: float) -> np.ndarray:
    """(T,) speed of the two feet's pivots relative to each other, m/s.

    The world speed of the other foot's pivot if the supporting one is planted (symmetric,
    so one series serves both states): a Savitzky–Golay derivative over ``smooth`` s,
    infinite within a window of a gap, zero for a take shorter than the window.
    """
    n_frames = points.shape[0]
    rows = np.arange(n_frames)
    rel = points[rows, np.maximum(pivots[:, 0], 0)] - points[rows, np.maximum(pivots[:, 1], 0)]
    window = _savgol_window(smooth, fps)
    if n_frames < window:
        return np.zeros(n_frames)
    vel = savgol_filter(np.where(valid[:, None], rel, 0.0), window, 2, deriv=1,
                        delta=1.0 / fps, axis=0)
    speed = np.linalg.norm(vel, axis=1)
    speed[_near_gap(valid, window)] = np.inf
    return speed


def _support_states(
    points: np.ndarray,
    foot: np.ndarray,
    pivots: np.ndarray,
    fps: float,
    *,
    hysteresis: float,
    swing_height: float,
    land_height: float,
    land_speed: float,
    smooth: float,
    min_stance: float,
    heights: np.ndarray | None = None,
    contact: np.ndarray | None = None,
    speed: np.ndarray | None = None,
) -> np.ndarray:
    """The support state machine of :func:`detect_support` on precomputed contact points.

    ``heights`` are ``_decision_heights(points, fps, smooth)`` and ``speed`` the
    :func:`_relative_pivot_speed` if the caller has them; ``contact`` (P,) marks the points
    that are contact points (not ankles), for the shuffle rule (:func:`_dragged`; none
    without it).
    """
    n_frames = points.shape[0]
    if heights is None:
        heights = _decision_heights(points, fps, smooth)
    valid = np.all(np.isfinite(points), axis=(1, 2))
    out = np.full(n_frames, -1, dtype=np.int64)
    if not np.any(valid):
        return out
    h = np.stack([np.where(valid, heights[:, foot == f].min(axis=1), np.nan) for f in (0, 1)],
                 axis=1)
    if speed is None:
        speed = _relative_pivot_speed(points, pivots, valid, fps, smooth)
    # flat feet (all contact points within flat_height of each other), for the shuffle rule
    flat = np.ones((n_frames, 2), dtype=bool)
    if contact is not None:
        for f in (0, 1):
            cols = (foot == f) & contact
            if np.any(cols):
                hf = heights[:, cols]
                with np.errstate(invalid="ignore"):
                    flat[:, f] = hf.max(axis=1) - hf.min(axis=1) <= _DEFAULT.flat_height
    events = {}
    for s in (0, 1):
        d = h[:, 1 - s] - h[:, s]  # other foot's height above the supporting one
        with np.errstate(invalid="ignore"):
            dragged = (_dragged(d, speed, land_speed, flat[:, 1 - s], flat[:, s])
                       & valid & np.isfinite(speed))
            events[s] = (
                np.flatnonzero(_swung(d, swing_height)).tolist(),
                np.flatnonzero(_touched_down(d, speed, land_height, land_speed)).tolist(),
                np.flatnonzero(_below(d, hysteresis) | dragged).tolist(),
            )
    invalid = np.flatnonzero(~valid).tolist()
    valid_frames = np.flatnonzero(valid).tolist()
    refractory = _refractory_frames(min_stance, fps)
    ahead = max(int(round(0.25 * fps)), 1)

    def first_state(t0: int) -> int:
        # at a start both feet may be down with one about to lift: take the foot that stays
        # lower over the next quarter second
        seg = h[t0:t0 + ahead]
        return _first_support(seg[np.all(np.isfinite(seg), axis=1)])

    t = int(valid_frames[0])
    state = first_state(t)
    while t < n_frames:
        swing, land, lower = events[state]
        gap = _next(invalid, t, n_frames)
        # no switch within `min_stance` of the last one: right after touch-down the old foot
        # is still down and noise must not hand support back to it
        t_min = t + refractory
        t_swing = _next(swing, t, n_frames)
        t_land = (_next(land, max(t_swing, t_min), n_frames) if t_swing < n_frames
                  else n_frames)
        t_lower = _next(lower, t_min, n_frames)
        switch = min(t_land, t_lower)
        stop = min(switch, gap)
        out[t:stop] = state
        if stop == gap and gap < n_frames:
            t = _next(valid_frames, gap, n_frames)
            if t < n_frames:
                state = first_state(t)
            continue
        t = switch
        state = 1 - state
    return out


def detect_support(
    orientations: np.ndarray,
    skeleton: Skeleton,
    fps: float = 60.0,
    *,
    hysteresis: float = _DEFAULT.hysteresis,
    swing_height: float = _DEFAULT.swing_height,
    land_height: float = _DEFAULT.land_height,
    land_speed: float = _DEFAULT.land_speed,
    min_stance: float = _DEFAULT.min_stance,
    pivot_margin: float = _DEFAULT.pivot_margin,
    smooth: float = _DEFAULT.smooth,
) -> np.ndarray:
    """Supporting foot per frame from orientations alone: 0 right, 1 left, −1 unknown.

    ``h_f`` is the height of foot ``f``'s lowest contact point (heel, toe or ankle)
    relative to the pelvis (forward kinematics, world axes).  Starting with the lower foot,
    support passes to the other foot ``o`` when

    * it has swung (risen ``swing_height`` m above the supporting foot since the last
      hand-over) and has come down again to within ``land_height`` m of it while the two
      feet's pivots move relative to each other slower than ``land_speed`` m/s — i.e. it
      is planted (touch-down, the start of double support); or
    * it is lower than the supporting foot by more than ``hysteresis`` m, or
    * it lies flat (its contact points within 1 cm of each other) and not higher while the
      supporting foot rests on one point only and the two pivots move relative to each
      other faster than ``land_speed``: the supporting foot is the one dragging (a turn on
      the spot, shuffling; :func:`_dragged`),

    but never within ``min_stance`` s of the previous hand-over.

    Handing over at touch-down rather than at the old foot's lift-off keeps the anchor on
    a foot that is really planted; the swing requirement is the hysteresis that stops
    chatter during double support.  Velocities are Savitzky–Golay derivatives over
    ``smooth`` s.  Frames with a missing pelvis/leg/foot orientation give −1.  Flight phases
    need the position estimate and are found by :func:`estimate_positions`.
    """
    with np.errstate(invalid="ignore"):
        points, names, foot = _foot_points(np.asarray(orientations, dtype=np.float64),
                                           skeleton)
    pivots = _pivots(_decision_heights(points, fps, smooth), foot, pivot_margin)
    return _support_states(points, foot, pivots, fps, hysteresis=hysteresis,
                           swing_height=swing_height, land_height=land_height,
                           land_speed=land_speed, smooth=smooth, min_stance=min_stance,
                           contact=_contact_mask(names))


# ====================================================================== estimation
@dataclass
class PositionEstimate:
    """Result of :func:`estimate_positions`.

    Attributes
    ----------
    root : (T, 3) estimated root (pelvis joint) positions, metres; NaN where orientations
        are missing.
    feet : contact point trajectories (T, 3) by name: ``right_heel``, ``right_toe``,
        ``right_ankle``, ``left_heel``, ``left_toe``, ``left_ankle``.
    support : (T,) int, −1 no support (flight or missing data), 0 right foot, 1 left foot.
    anchor : (T,) int index into ``anchor_names`` of the contact point held fixed, −1 none.
    anchor_names : names of the contact points, as in ``feet``.
    flight : (T,) bool, frames extrapolated ballistically (no foot on the ground).
    missing : (T,) bool, frames whose leg/foot orientations are missing (root NaN).
    notes : human-readable reports (flights, gaps, hand-overs).
    fps : frame rate of the input.
    """

    root: np.ndarray
    feet: dict[str, np.ndarray]
    support: np.ndarray
    anchor: np.ndarray
    anchor_names: tuple[str, ...]
    flight: np.ndarray
    missing: np.ndarray
    notes: list[str] = field(default_factory=list)
    fps: float = 60.0

    @property
    def n_steps(self) -> int:
        """Number of support hand-overs between feet (steps)."""
        s = self.support[self.support >= 0]
        return int(np.count_nonzero(np.diff(s) != 0))


def _settle(tau: Any, settle_frames: float | None) -> Any:
    """Weight of a hand-over's height offset ``tau`` frames after it: 1 → 0, C¹ cosine.

    ``w(τ) = ½ (1 + cos(π clip(τ / N, 0, 1)))`` over ``N = settle_frames``; a step at 0 for
    ``N ≤ 0``; 1 (no floor) for None.  ``tau`` an array (batch) or a number (live: plain
    ``math``, as numpy costs µs per scalar call).
    """
    if not isinstance(tau, np.ndarray) and settle_frames is not None:
        cos, clip = math.cos, (lambda x: min(max(x, 0.0), 1.0))
    else:
        tau = np.asarray(tau, dtype=np.float64)
        cos, clip = np.cos, (lambda x: np.clip(x, 0.0, 1.0))
    if settle_frames is None:
        return np.ones_like(tau)
    if settle_frames <= 0:
        return 1.0 * (tau <= 0)
    return 0.5 * (1.0 + cos(np.pi * clip(tau / settle_frames)))


def _frame_ranges(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive (first, last) frames of every run of True in ``mask``."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    d = np.flatnonzero(np.diff(m.astype(np.int8)))
    return [(int(a), int(b) - 1) for a, b in zip(d[::2], d[1::2], strict=True)]


def _span(first: int, last: int, fps: float) -> str:
    return f"frames {first}–{last} ({(last - first + 1) / fps:.2f} s)"


class _Anchor:
    """The anchor ``A`` of the current pivot and the root it implies (vector method).

    Stance: ``r(t) = A − c_a(t)``.  A hand-over at frame ``t`` onto pivot ``b`` places
    ``A' = r(t) + c_b(t)``, so the root is continuous there.  With a level floor
    (``settle_frames`` not None) the anchor's height is ``floor + offset · w(t − t_offset)``,
    the hand-over's height offset above the floor fading out (:func:`_settle`, step 3 of
    :func:`estimate_positions`); otherwise ``A[1]`` itself.

    One frame of plain floats (``frames`` an int, ``c`` an (x, y, z) of floats: the live
    estimator) or many (``frames`` an ascending array, ``c`` the (3, n) coordinates over
    them: the batch estimator).  ``pivot`` is the caller's key for the contact point.
    """

    def __init__(self, floor: float, settle_frames: float | None) -> None:
        self.floor = floor
        self.settle_frames = settle_frames
        self.pivot: Any = -1
        self.A: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.offset = 0.0
        self.t_offset = 0

    def height(self, frames: Any) -> Any:
        """The anchor's height at ``frames`` (a float for an int, an array for an array)."""
        array = isinstance(frames, np.ndarray)
        if self.settle_frames is None:
            h = self.A[1]
        elif self.offset == 0.0 or (
            (not array or frames.size) and (frames[0] if array else frames) - self.t_offset
            >= self.settle_frames
            # settle ≤ 0 (no ramp): the batch puts the anchor on the floor at the hand-over
            # frame itself, the live estimator keeps it there for that frame (as they were)
            and (array or self.settle_frames > 0)
        ):
            h = self.floor  # settled (the common case): w = 0
        else:
            return self.floor + self.offset * _settle(frames - self.t_offset,
                                                      self.settle_frames)
        return np.full(frames.shape, h) if array else h

    def implied_root(self, frames: Any, c: Any) -> tuple[Any, Any, Any]:
        """``r = A − c`` for the pivot's contact point ``c`` at ``frames``, as (x, y, z)."""
        return (self.A[0] - c[0], self.height(frames) - c[1], self.A[2] - c[2])

    def place(self, t: int, pivot: Any, anchor: Any) -> None:
        """Put the anchor of ``pivot`` at ``anchor`` from frame ``t`` on."""
        self.A = (float(anchor[0]), float(anchor[1]), float(anchor[2]))
        self.pivot = pivot
        self.offset = self.A[1] - self.floor
        self.t_offset = t

    def hand_over(self, t: int, pivot: Any, root: Any, c: Any) -> None:
        """Hand over to ``pivot`` at frame ``t``: ``A' = r(t) + c_b(t)`` (root continuous)."""
        self.place(t, pivot, (root[0] + c[0], root[1] + c[1], root[2] + c[2]))


class _Stance(_Anchor):
    """:class:`_Anchor` over the whole take: the batch estimator's stance.

    ``points`` are all contact points (T, P, 3); ``pivot`` is a column of it.  After a step
    the root cross-fades from the previous stance (``prev``) over the double-support frames.

    The hand-over loop calls these methods once or twice per pivot change (every couple of
    frames in a walk), mostly on one frame, so they avoid numpy's per-call overhead: a
    frame range is filled in place from a precomputed frame index, and a single frame is
    computed on plain floats.  Both give exactly the values of :meth:`_Anchor.height` and
    :meth:`_Anchor.implied_root` with the **array** semantics (the batch's; with
    ``settle_frames ≤ 0`` the anchor is on the floor at the hand-over frame itself): the
    same IEEE operations in the same order, and the ramp's cosine from ``np.cos`` (the
    array ufunc's own loop) rather than ``math.cos``.
    """

    def __init__(self, points: np.ndarray, floor: float, settle_frames: float | None) -> None:
        super().__init__(floor, settle_frames)
        self.points = points
        self.frames = np.arange(points.shape[0])
        self.prev: _Stance | None = None
        self.blend_start = 0
        self.blend_len = 0
        self.sid: int | None = None  # the _StanceFill record of the current parameters
        # the settle ramp w(τ) tabulated once for τ = 0 … T frames since the hand-over
        # (elementwise, so the same values as computed per range; constant from τ ≥ N on)
        self.ramp: np.ndarray | None = None
        if settle_frames is not None and settle_frames > 0:
            n = points.shape[0]
            k = n if not settle_frames < n else math.ceil(settle_frames)
            ramp = _settle(np.arange(k + 1), settle_frames)
            self.ramp = np.concatenate([ramp, np.full(n - k, ramp[-1])])

    def _heights(self, start: int, stop: int) -> Any:
        """``height(np.arange(start, stop))``: the array semantics, a float when constant."""
        sf = self.settle_frames
        if sf is None:
            return self.A[1]
        if self.offset == 0.0 or (stop > start and start - self.t_offset >= sf):
            return self.floor
        tau = start - self.t_offset
        if self.ramp is None or tau < 0:
            return self.floor + self.offset * _settle(self.frames[start:stop] - self.t_offset, sf)
        return self.floor + self.offset * self.ramp[tau:tau + stop - start]

    def _height_at(self, t: int) -> float:
        """``height(np.array([t]))[0]`` on plain floats (see the class docstring)."""
        sf = self.settle_frames
        if sf is None:
            return self.A[1]
        tau = t - self.t_offset
        if self.offset == 0.0 or tau >= sf:
            return self.floor
        if self.ramp is not None and tau >= 0:
            w = float(self.ramp[tau])
        else:  # settle_frames <= 0 (a step at the hand-over), or before the hand-over
            w = float(_settle(np.array([tau]), sf)[0])
        return self.floor + self.offset * w

    def own_at(self, t: int) -> tuple[float, float, float]:
        """``own(t, t + 1)[0]`` as plain floats."""
        cx, cy, cz = self.points[t, self.pivot].tolist()
        return (self.A[0] - cx, self._height_at(t) - cy, self.A[2] - cz)

    def own(self, start: int, stop: int) -> np.ndarray:
        """Root over frames [start, stop) from this pivot alone: ``r = A − c_a(t)``."""
        r = np.subtract(self.A, self.points[start:stop, self.pivot])
        r[:, 1] = np.subtract(self._heights(start, stop), self.points[start:stop, self.pivot, 1])
        return r

    def root_at_tuple(self, t: int) -> tuple[float, float, float]:
        """``root(t, t + 1)[0]`` as plain floats (the cross-fade's smoothstep included)."""
        r = self.own_at(t)
        if self.prev is not None and self.blend_start <= t < self.blend_start + self.blend_len:
            x = (t - self.blend_start) / self.blend_len
            w = x * x * (3.0 - 2.0 * x)
            p = self.prev.root_at_tuple(t)
            r = ((1.0 - w) * p[0] + w * r[0], (1.0 - w) * p[1] + w * r[1],
                 (1.0 - w) * p[2] + w * r[2])
        return r

    def roots_at(self, start: int, stop: int) -> list[tuple[float, float, float]]:
        """``[root_at_tuple(t) for t in range(start, stop)]``, the pivot's rows read at once."""
        a0, a2 = self.A[0], self.A[2]
        out = [(a0 - cx, self._height_at(t) - cy, a2 - cz) for t, (cx, cy, cz) in zip(
            range(start, stop), self.points[start:stop, self.pivot].tolist(), strict=True)]
        prev = self.prev
        if prev is not None:
            lo = max(start, self.blend_start)
            hi = min(stop, self.blend_start + self.blend_len)
            for t, p in zip(range(lo, hi), prev.roots_at(lo, hi) if lo < hi else (),
                            strict=True):
                x = (t - self.blend_start) / self.blend_len
                w = x * x * (3.0 - 2.0 * x)
                r = out[t - start]
                out[t - start] = ((1.0 - w) * p[0] + w * r[0], (1.0 - w) * p[1] + w * r[1],
                                  (1.0 - w) * p[2] + w * r[2])
        return out

    def root(self, start: int, stop: int) -> np.ndarray:
        """Root over [start, stop), cross-faded from the previous stance after a step."""
        if stop - start == 1:
            return np.array([self.root_at_tuple(start)])
        r = self.own(start, stop)
        lo, hi = max(start, self.blend_start), min(stop, self.blend_start + self.blend_len)
        if self.prev is not None and lo < hi:
            x = (self.frames[lo:hi] - self.blend_start) / self.blend_len
            w = (x * x * (3.0 - 2.0 * x))[:, None]
            r[lo - start:hi - start] = (1.0 - w) * self.prev.root(lo, hi) + w * r[
                lo - start:hi - start]
        return r

    def root_at(self, t: int) -> np.ndarray:
        return np.array(self.root_at_tuple(t))

    def place(self, t: int, pivot: Any, anchor: Any) -> None:
        super().place(t, pivot, anchor)
        self.sid = None

    def restart(self, t: int, pivot: int, root_t: np.ndarray) -> None:
        """Restart at frame ``t`` on ``pivot`` so that the root there is ``root_t``."""
        self.hand_over(t, pivot, np.asarray(root_t, dtype=np.float64), self.points[t, pivot])
        self.prev = None

    def pivot_over(self, t: int, pivot: int) -> None:
        """Roll to another contact point of the same foot (rigid: ``A' − c' = A − c``)."""
        self.hand_over(t, pivot, self.own_at(t), self.points[t, pivot].tolist())

    def step_over(self, t: int, pivot: int, n_frames: int) -> None:
        """Step onto another foot at ``t``; both feet planted for ``n_frames`` frames.

        The new anchor is the mean of ``r_old(τ) + c_b(τ)`` over those frames (averaging
        out orientation noise and the bias of the frame that triggered the hand-over), and
        the root cross-fades from the old stance to the new one over them (C⁰ at ``t``).
        """
        old = object.__new__(_Stance)  # a shallow copy (copy.copy, without its overhead)
        old.__dict__.update(self.__dict__)
        if old.prev is not None and old.blend_start + old.blend_len <= t:
            old.prev = None
            old.sid = None
        n_frames = max(int(n_frames), 1)
        # Σ_τ old.root(τ) + c_b(τ) on floats (a few frames: numpy's per-call overhead would
        # dominate), summed row after row from the first as numpy's reduce over rows does
        sx = sy = sz = 0.0
        for k, ((rx, ry, rz), (cx, cy, cz)) in enumerate(zip(
                old.roots_at(t, t + n_frames), self.points[t:t + n_frames, pivot].tolist(),
                strict=True)):
            if k:
                sx, sy, sz = sx + (rx + cx), sy + (ry + cy), sz + (rz + cz)
            else:
                sx, sy, sz = rx + cx, ry + cy, rz + cz
        self.place(t, pivot, (sx / n_frames, sy / n_frames, sz / n_frames))  # the mean
        self.prev, self.blend_start, self.blend_len = old, t, n_frames


class _StanceFill:
    """The stance runs' roots, :meth:`_Stance.root` over each ``[start, stop)``, filled in bulk.

    The hand-over loop records each run with the parameters of its stance (and of the
    stances it cross-fades from); :meth:`flush` evaluates them all at once, vectorized over
    frames: the same IEEE operations in the same order as :meth:`_Stance.root` (so the same
    values to the last bit) without numpy's per-call overhead on runs of a few frames.  The
    loop flushes before it reads ``root`` back.  Without a settle ramp (``level_ground``
    off) each run is computed at once, as :meth:`_Stance.root` does.
    """

    def __init__(self, stance: _Stance, root: np.ndarray) -> None:
        self.root = root
        self.points = stance.points
        self.ramp = stance.ramp
        self.floor = stance.floor
        self.settle_frames = stance.settle_frames
        self.runs: list[tuple[int, int, int]] = []
        # per recorded stance: A_x, A_z, pivot, offset, t_offset, prev record, blend start/len
        self.stances: list[tuple[float, float, int, float, int, int, int, int]] = []

    def _record(self, s: _Stance) -> int:
        if s.sid is None:  # parameters changed since the last record (or never recorded)
            prev = -1 if s.prev is None else self._record(s.prev)
            s.sid = len(self.stances)
            self.stances.append((s.A[0], s.A[2], s.pivot, s.offset, s.t_offset, prev,
                                 s.blend_start, s.blend_len))
        return s.sid

    def add(self, s: _Stance, start: int, stop: int) -> None:
        """``root[start:stop] = s.root(start, stop)``, now or at the next :meth:`flush`."""
        if self.ramp is None:
            self.root[start:stop] = s.root(start, stop)
        elif stop > start:
            self.runs.append((start, stop, self._record(s)))

    def flush(self) -> None:
        if not self.runs:
            return
        start, stop, sid = np.array(self.runs, dtype=np.int64).T
        self.runs = []
        # float64 holds the integer columns exactly (frame and point indices)
        frames, values = self._roots(start, stop, sid, np.array(self.stances, dtype=np.float64))
        self.root[frames] = values

    def _roots(self, start: np.ndarray, stop: np.ndarray, sid: np.ndarray,
               table: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Frames and roots (n, 3) of the ranges ``[start, stop)`` of stances ``sid``."""
        length = stop - start
        first = np.concatenate([[0], np.cumsum(length)[:-1]])  # offset of each range
        rec = np.repeat(np.arange(start.size), length)
        frames = np.arange(rec.size) - first[rec] + start[rec]
        par = table[sid]
        ax, az = par[:, 0].astype(np.float64), par[:, 1].astype(np.float64)
        pivot, offset = par[:, 2].astype(np.int64), par[:, 3].astype(np.float64)
        t_offset, prev = par[:, 4].astype(np.int64), par[:, 5].astype(np.int64)
        c = self.points[frames, pivot[rec]]
        # _Stance._heights: on the floor for the whole range when settled at its start
        settled = (offset == 0.0) | (start - t_offset >= self.settle_frames)
        tau = frames - t_offset[rec]
        weight = self.ramp[np.maximum(tau, 0)]
        early = start < t_offset  # a range before its hand-over (the loop makes none)
        if np.any(early):
            weight = np.where(early[rec], _settle(tau, self.settle_frames), weight)
        ramped = self.floor + offset[rec] * weight
        height = np.where(settled[rec], self.floor, ramped)
        r = np.stack([ax[rec] - c[:, 0], height - c[:, 1], az[rec] - c[:, 2]], axis=1)
        # the cross-fade from the previous stance over [blend_start, blend_start + len)
        b_start, b_len = par[:, 6].astype(np.int64), par[:, 7].astype(np.int64)
        lo, hi = np.maximum(start, b_start), np.minimum(stop, b_start + b_len)
        fade = np.flatnonzero((prev >= 0) & (lo < hi))
        if fade.size:
            sub_frames, sub = self._roots(lo[fade], hi[fade], prev[fade], table)
            k = np.repeat(fade, hi[fade] - lo[fade])
            at = sub_frames - start[k] + first[k]
            x = (sub_frames - b_start[k]) / b_len[k]
            w = (x * x * (3.0 - 2.0 * x))[:, None]
            r[at] = (1.0 - w) * sub + w * r[at]
        return frames, r


def estimate_positions(
    orientations: np.ndarray,
    skeleton: Skeleton,
    fps: float,
    *,
    initial_root: Sequence[float] | np.ndarray | None = None,
    hysteresis: float = _DEFAULT.hysteresis,
    swing_height: float = _DEFAULT.swing_height,
    land_height: float = _DEFAULT.land_height,
    land_speed: float = _DEFAULT.land_speed,
    min_stance: float = _DEFAULT.min_stance,
    pivot_margin: float = _DEFAULT.pivot_margin,
    level_ground: bool = _DEFAULT.level_ground,
    settle: float = _DEFAULT.settle,
    blend: float = 0.1,
    detect_flight: bool = True,
    takeoff_accel: float = 1.5 * GRAVITY,
    takeoff_speed: float = 0.3,
    smooth: float = _DEFAULT.smooth,
    max_flight: float = 1.5,
) -> PositionEstimate:
    """Pelvis and foot positions from orientations alone (vector method, paper §V-B).

    Per frame (all vectors from forward kinematics with the root at the origin, so
    ``c_j(t)`` is contact point ``j`` relative to the pelvis, in world axes):

    1. **Support** (:func:`detect_support`, parameters ``hysteresis``, ``swing_height``,
       ``land_height``, ``land_speed``, ``min_stance``): starts on the lower foot and passes
       to the other at its touch-down; within the supporting foot the **pivot** is its
       lowest contact point (heel, toe or ankle) with ``pivot_margin`` hysteresis, so a
       step rolls heel → toe about the point that is on the ground.
    2. **Stance**: the pivot's world position ``A`` is fixed; the root is ``r = A − c_a(t)``.
    3. **Hand-over** (new pivot ``b`` at frame ``t``): ``A' = r(t) + c_b(t)`` with ``r(t)``
       from the old pivot, so the root is continuous.  On a step (the other foot) ``A'`` is
       averaged over the double-support frames (until the old foot lifts or the feet move
       relative to each other faster than ``land_speed``, at most ``blend`` s) and the
       root cross-fades from the old leg's estimate to the new one over them: that
       averages out orientation noise, which every step would otherwise add to the anchor
       (a random walk).  With ``level_ground`` the height of
       ``A'`` above the floor (the first pivot's height) fades to zero over ``settle``
       seconds (cosine ramp), so the small offsets of many hand-overs do not accumulate.
    4. **Flight** (``detect_flight``): the ground can only push, so a supported body cannot
       fall faster than gravity.  Where the pivot accelerates upward relative to the pelvis
       by more than ``takeoff_accel`` (so the pelvis would have to accelerate downward that
       fast for the foot to stay put; Savitzky–Golay derivatives over ``smooth`` s) while
       the pelvis rises faster than ``takeoff_speed`` m/s, the foot has left the ground.
       The root is then extrapolated ballistically, ``r = r₀ + v₀ τ − ½ g τ² ŷ``, until a
       contact point reaches the floor (landing: a hand-over) or ``max_flight`` s pass.
       Those frames have ``support == −1`` and ``flight`` set, and are reported in ``notes``.
    5. **Missing data**: frames with a NaN pelvis/leg/foot orientation get a NaN root and
       ``support == −1``; afterwards the estimate resumes where the pelvis would be at its
       horizontal velocity of the last half second.  Reported, never invented.

    The loop runs over hand-overs and flights, not frames; the stance runs it finds are
    filled in one vectorized pass (:class:`_StanceFill`), a step's anchor is averaged on
    plain floats (36,000 frames of walking: 0.13 s of CPU on a 2-core machine at load 6).

    The per-frame rules are defined once in this module and shared with the causal
    :class:`motionsphere.stream.LivePositionEstimator`: the contact point layout
    (``_foot_chains``), the pivot margin (``_pivot_beaten``), the support rules (``_swung``,
    ``_touched_down``, ``_below``, ``_refractory_frames``, ``_first_support``), the anchor with
    its hand-over and settle ramp (``_Anchor``, ``_settle``) and the defaults (``_DEFAULT``).
    What only this estimator does, because it looks ahead or back over the take:

    * decisions on Savitzky–Golay-smoothed heights (centred, ``smooth`` s) and a centred
      derivative for the relative pivot speed (live: raw heights, backward difference);
    * the first foot, at the start and after a gap, is the one lower over the next 0.25 s
      (live: lower in that frame);
    * double support: the new anchor averaged over the double-support frames and the root
      cross-faded over them (live: placed at the touch-down frame);
    * flight (step 4: centred derivatives for take-off; live: none);
    * after a gap, the horizontal position carried on at the last half second's velocity
      (live: the last pivot held planted); ``initial_root`` (live: above the origin);
    * quaternions used as given (live: normalized); with ``settle = 0`` the anchor is on the
      floor at the hand-over frame itself (live: one frame later).

    On a clean walk, where none of these changes a decision, the two agree to 1e-9
    (``tests/test_stream.py``); the full list is in the live estimator's docstring.

    Parameters
    ----------
    orientations : (T, S, 4) global orientations R_s.
    skeleton : segment lengths and contact points (e.g. :func:`skeleton_from_truth`).
    fps : frame rate, Hz.
    initial_root : root position at the first valid frame; default above the origin with
        the floor at y = 0.
    """
    orientations = np.asarray(orientations, dtype=np.float64)
    if orientations.ndim != 3 or orientations.shape[1:] != (len(skeleton), 4):
        raise ValueError(
            f"orientations must have shape (T, {len(skeleton)}, 4), got {orientations.shape}"
        )
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be positive, got {fps}")
    n_frames = orientations.shape[0]
    dt = 1.0 / fps
    with np.errstate(invalid="ignore"):
        points, names, foot = _foot_points(orientations, skeleton)
    valid = np.all(np.isfinite(points), axis=(1, 2))
    missing = ~valid
    heights = points[..., 1]
    rows = np.arange(n_frames)

    # 1. support foot and pivot per frame
    decide = _decision_heights(points, fps, smooth)
    foot_h = np.stack([decide[:, foot == f].min(axis=1) for f in (0, 1)], axis=1)
    pivots = _pivots(decide, foot, pivot_margin)
    rel_speed = _relative_pivot_speed(points, pivots, valid, fps, smooth)
    support_foot = _support_states(points, foot, pivots, fps, hysteresis=hysteresis,
                                   swing_height=swing_height, land_height=land_height,
                                   land_speed=land_speed, smooth=smooth, min_stance=min_stance,
                                   heights=decide, contact=_contact_mask(names),
                                   speed=rel_speed)
    anchor = np.where(support_foot >= 0, pivots[rows, np.maximum(support_foot, 0)], -1)
    anchor[~valid] = -1

    # 4. take-off candidates
    acc = np.zeros_like(heights)
    takeoff = np.zeros(n_frames, dtype=bool)
    window = _savgol_window(smooth, fps)
    if detect_flight and n_frames >= window:
        h = np.where(valid[:, None], heights, 0.0)
        acc = savgol_filter(h, window, 2, deriv=2, delta=dt, axis=0)
        vel = savgol_filter(h, window, 2, deriv=1, delta=dt, axis=0)
        near_gap = _near_gap(valid, window)
        a_ = np.maximum(anchor, 0)
        takeoff = (
            (anchor >= 0) & ~near_gap
            & (acc[rows, a_] > takeoff_accel) & (-vel[rows, a_] > takeoff_speed)
        )
    takeoff_runs = _frame_ranges(takeoff)

    root = np.full((n_frames, 3), np.nan)
    flight = np.zeros(n_frames, dtype=bool)
    notes: list[str] = []
    valid_frames = np.flatnonzero(valid)
    for first, last in _frame_ranges(missing):
        notes.append(
            f"orientations missing in {_span(first, last, fps)}: no position there (NaN)"
            + ("" if first == 0 or last == n_frames - 1
               else "; resumed with the pelvis carried on at its last horizontal velocity")
        )
    if valid_frames.size == 0:
        notes.append("no frame has complete pelvis/leg/foot orientations: no position estimate")
        return _result(root, points, names, anchor, foot, flight, missing, notes, fps)

    t = int(valid_frames[0])
    a0 = int(anchor[t])
    r0 = (np.array([0.0, -points[t, a0, 1], 0.0]) if initial_root is None
          else np.asarray(initial_root, dtype=np.float64).reshape(3))
    settle_frames = settle * fps if level_ground else None
    blend_frames = int(round(blend * fps))
    state = _Stance(points, float(r0[1] + points[t, a0, 1]), settle_frames)
    state.restart(t, a0, r0)
    fill = _StanceFill(state, root)
    changes = (np.flatnonzero(anchor[1:] != anchor[:-1]) + 1).tolist()  # for bisect
    # double support ends where the old foot (index) lifts off or the feet slide apart
    lift_frames = [np.flatnonzero(~valid | (foot_h[:, f] - foot_h[:, 1 - f] > hysteresis)
                                  | (rel_speed > land_speed)).tolist() for f in (0, 1)]
    max_flight_frames = max(int(round(max_flight * fps)), 2)
    next_takeoff = 0
    n_flights = 0
    # per-frame flags as lists: the loop reads single entries (numpy scalars cost more)
    valid_l, anchor_l, foot_l = valid.tolist(), anchor.tolist(), foot.tolist()

    while t < n_frames:
        if not valid_l[t]:  # 5. a gap: carry the pelvis on at its last horizontal velocity
            k = np.searchsorted(valid_frames, t)
            if k >= valid_frames.size:
                break
            fill.flush()  # the last half second is read back
            t_new = int(valid_frames[k])
            lo = max(t - int(round(0.5 * fps)), 0)
            seen = np.flatnonzero(np.all(np.isfinite(root[lo:t]), axis=1)) + lo
            velocity = np.zeros(3)
            if seen.size >= 2:
                velocity = (root[seen[-1]] - root[seen[0]]) / ((seen[-1] - seen[0]) * dt)
                velocity[1] = 0.0
            resume = state.root_at(t_new)  # the supporting contact held planted (vertical)
            if seen.size:
                resume[[0, 2]] = (root[seen[-1]] + velocity * (t_new - seen[-1]) * dt)[[0, 2]]
            t = t_new
            state.restart(t, int(anchor[t]), resume)
            continue
        k = bisect.bisect_right(changes, t)
        run_end = changes[k] if k < len(changes) else n_frames
        while next_takeoff < len(takeoff_runs) and takeoff_runs[next_takeoff][1] < t:
            next_takeoff += 1
        t_lift = None
        if next_takeoff < len(takeoff_runs) and max(takeoff_runs[next_takeoff][0], t) < run_end:
            s0, s1 = takeoff_runs[next_takeoff]
            # take-off: right after the frame in which the pelvis rose fastest (the leg
            # reaches full extension and stops pushing), searched around the violation
            seg = np.arange(max(s0 - window // 2, t + 1), min(s1 + 1, run_end))
            if seg.size:
                rise = heights[seg - 1, state.pivot] - heights[seg, state.pivot]
                t_lift = int(seg[np.argmax(rise)]) + 1
                if t_lift >= run_end or t_lift - 2 < t:
                    t_lift = None
        if t_lift is not None:
            r_prev = state.root_at(t_lift - 1)
            v0 = (r_prev - state.root_at(t_lift - 2)) * fps  # last stance velocity
            floor_here = float(state.height(np.array([t_lift - 1]))[0])
            horizon = min(n_frames, t_lift + max_flight_frames)
            tau = (np.arange(t_lift, horizon + 1) - (t_lift - 1)) * dt
            ball = r_prev + v0 * tau[:, None] - 0.5 * GRAVITY * tau[:, None] ** 2 * _UP
            ok = valid[t_lift:horizon]
            low = np.where(ok, np.min(np.where(ok[:, None], heights[t_lift:horizon], 0), 1), 0)
            touch = np.flatnonzero((ball[:-1, 1] + low <= floor_here) | ~ok)
            if touch.size and touch[0] < 2:
                next_takeoff += 1  # the foot never left the ground (noise): stay in stance
                continue
        stop = run_end if t_lift is None else t_lift
        fill.add(state, t, stop)  # root[t:stop] = state.root(t, stop), filled in bulk
        if t_lift is None:
            t = run_end
            if t < n_frames and valid_l[t]:
                b, a_old = anchor_l[t], state.pivot
                if foot_l[b] == foot_l[a_old]:
                    state.pivot_over(t, b)
                else:
                    # double support: until the old foot lifts off or slides (the feet
                    # move relative to each other: a shuffle), a gap, or `blend` s
                    end = min(n_frames, t + max(blend_frames, 1))
                    lifted = min(_next(lift_frames[foot_l[a_old]], t, end), end)
                    state.step_over(t, b, lifted - t)
            continue

        # flight frames [t_lift, land)
        next_takeoff += 1
        n_flights += 1
        land = t_lift + (int(touch[0]) if touch.size else horizon - t_lift)
        root[t_lift:land] = ball[: land - t_lift]
        flight[t_lift:land] = True
        if land >= n_frames:
            how = "the data end in flight"
        elif not valid[land]:
            how = "orientations go missing in flight"
        elif not touch.size:
            how = f"no landing within {max_flight:g} s; support resumed at the lowest foot"
        else:
            how = f"landed on the {names[int(anchor[land])].replace('_', ' ')}"
        notes.append(
            f"no support in {_span(t_lift, land - 1, fps)}, flight: root extrapolated "
            f"ballistically from take-off velocity ({v0[0]:+.2f}, {v0[1]:+.2f}, {v0[2]:+.2f}) "
            f"m/s; {how}"
        )
        t = land
        if land < n_frames:
            if valid[land]:
                state.restart(land, int(anchor[land]), ball[land - t_lift])
            else:  # a gap right after the flight: continue from the last ballistic point
                state.restart(land - 1, int(anchor[land - 1]), root[land - 1])
    fill.flush()
    anchor[flight | missing] = -1
    return _result(root, points, names, anchor, foot, flight, missing, notes, fps)


def _result(
    root: np.ndarray,
    points: np.ndarray,
    names: tuple[str, ...],
    anchor: np.ndarray,
    foot: np.ndarray,
    flight: np.ndarray,
    missing: np.ndarray,
    notes: list[str],
    fps: float,
) -> PositionEstimate:
    feet = {n: root + points[:, j] for j, n in enumerate(names)}
    support = np.where(anchor >= 0, foot[np.maximum(anchor, 0)], -1)
    return PositionEstimate(
        root=root, feet=feet, support=support.astype(np.int64), anchor=anchor,
        anchor_names=names, flight=flight, missing=missing, notes=notes, fps=float(fps),
    )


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
