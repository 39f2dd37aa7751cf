"""Forward kinematics: joint positions from global orientations and segment lengths.

Each segment ``s`` has a proximal joint ``p_s`` and a distal end ``e_s``:

``p_s = p_parent + R_parent · o_s``  (``o_s`` the joint offset in the parent frame,
                                   ``L_parent v̂_parent`` for limbs attached at bone ends)
``e_s = p_s + R_s · (L_s v̂_s)``

The root joint sits at the given root positions (or the origin).
"""

from __future__ import annotations

import numpy as np

from . import quaternion as qt
from .skeleton import Skeleton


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
