"""Forward kinematics of a skeleton, skeletons scaled or fitted to a truth, and the ellipsoid
avatar.

``p_s = p_parent + R_parent · o_s`` (``o_s`` the joint offset in the parent frame,
``L_parent v̂_parent`` for limbs attached at bone ends), ``e_s = p_s + R_s · (L_s v̂_s)``; the
root joint sits at the given root positions (or the origin).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .. import quaternion as qt
from ..motion import GroundTruth
from ..skeleton import Skeleton, totalcapture_skeleton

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
