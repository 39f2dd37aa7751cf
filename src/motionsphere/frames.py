"""Constant per-segment frame changes: the same capture written in other segment frames.

Every source names its own segment frames (TotalCapture's Vicon skeleton, Xsens MVN, BVH files,
OpenSim models, raw IMUs).  A change of segment frame is a constant rotation per segment:
with ``C_s`` taking vectors written in the *new* frame of segment s to its *old* frame
(``v_old = C_s v_new``), a global orientation becomes ``R_new = R_old · C_s`` and every vector
fixed in a segment (bone axis, contact points) becomes ``C_s⁻¹ v``; vectors fixed in the
parent (joint offsets, hinge axes) take the parent's ``C_p⁻¹``.  World positions do not change.

Nothing the program measures may depend on these frames: the Motion-sphere, the edit, the
positions and every figure of ``inspect`` and ``eval`` are functions of the body's motion, not
of how its segment frames were chosen.  The tests re-express captures in random frames to check
exactly that, and :mod:`motionsphere.synth` uses the same change to write the motions it builds
in its own design frames in the built-in skeleton's frames.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from . import quaternion as qt
from .motion import GroundTruth, Motion
from .skeleton import Skeleton

__all__ = [
    "frame_changes",
    "rest_frame_changes",
    "reexpress_skeleton",
    "reexpress_motion",
    "reexpress_truth",
]


def frame_changes(skeleton: Skeleton, changes: Mapping[str, np.ndarray] | np.ndarray
                  ) -> np.ndarray:
    """(S, 4) unit quaternions ``C_s`` in skeleton order (identity where not given)."""
    if isinstance(changes, Mapping):
        out = np.tile(qt.IDENTITY, (len(skeleton), 1)).astype(np.float64)
        for name, q in changes.items():
            out[skeleton.index(name)] = np.asarray(q, dtype=np.float64)
    else:
        out = np.array(changes, dtype=np.float64)
        if out.shape != (len(skeleton), 4):
            raise ValueError(f"need ({len(skeleton)}, 4) frame changes, got {out.shape}")
    return qt.normalize(out)


def rest_frame_changes(from_skeleton: Skeleton, rest: Mapping[str, np.ndarray]) -> np.ndarray:
    """``C_s = R_rest,old⁻¹ · R_rest,new``: the changes that give each segment the rest
    orientation ``rest[s]`` (world unchanged), e.g. a design frame set → the built-in one."""
    new = np.array([np.asarray(rest.get(n, from_skeleton.rest[i]), dtype=np.float64)
                    for i, n in enumerate(from_skeleton.names)])
    return qt.normalize(qt.multiply(qt.conjugate(from_skeleton.rest), new))


def _vec(q: np.ndarray, v: tuple[float, ...] | None) -> tuple[float, float, float] | None:
    if v is None:
        return None
    return tuple(float(x) for x in qt.rotate(qt.conjugate(q), np.asarray(v, dtype=np.float64)))


def reexpress_skeleton(skeleton: Skeleton, changes: Mapping[str, np.ndarray] | np.ndarray
                       ) -> Skeleton:
    """The same skeleton with segment frames changed by ``C_s`` (see module docstring).

    Lengths, joint kinds and ranges are frame-free and kept; bone axes and contact points
    take ``C_s⁻¹``; offsets and hinge axes (given in the parent frame) take ``C_p⁻¹``; the
    rest orientation becomes ``R_rest · C_s``.
    """
    c = frame_changes(skeleton, changes)
    segments = []
    for i, seg in enumerate(skeleton.segments):
        p = skeleton.parents[i]
        cp = c[p] if p >= 0 else qt.IDENTITY
        segments.append(replace(
            seg,
            bone_axis=_vec(c[i], seg.bone_axis),
            rest=tuple(float(x) for x in qt.multiply(skeleton.rest[i], c[i])),
            offset=_vec(cp, seg.offset),
            hinge_axis=_vec(cp, seg.hinge_axis),
            contacts={k: _vec(c[i], v) for k, v in seg.contacts.items()},
        ))
    return Skeleton(segments, name=skeleton.name)


def reexpress_motion(motion: Motion, changes: Mapping[str, np.ndarray] | np.ndarray,
                     skeleton: Skeleton | None = None) -> Motion:
    """``R_new = R_old · C_s`` for every frame (missing samples stay missing).

    ``skeleton`` is the already re-expressed skeleton if the caller has it (so several
    motions share one object); by default it is made with :func:`reexpress_skeleton`.
    """
    c = frame_changes(motion.skeleton, changes)
    missing = motion.missing
    with np.errstate(invalid="ignore"):
        ori = qt.multiply(motion.orientations, c[None])
    ori[missing] = np.nan
    new_skeleton = reexpress_skeleton(motion.skeleton, c) if skeleton is None else skeleton
    return replace(motion, orientations=ori, skeleton=new_skeleton)


def reexpress_truth(truth: GroundTruth, changes: Mapping[str, np.ndarray] | np.ndarray,
                    skeleton: Skeleton | None = None) -> GroundTruth:
    """Ground truth with its orientations re-expressed; joint positions are world positions
    and stay as they are."""
    return replace(truth, motion=reexpress_motion(truth.motion, changes, skeleton))
