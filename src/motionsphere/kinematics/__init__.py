"""Forward kinematics, the ellipsoid avatar and vector-based position estimation.

* :mod:`.forward` — forward kinematics (``p_s = p_parent + R_parent · o_s``,
  ``e_s = p_s + R_s · (L_s v̂_s)``), skeletons scaled to a height or fitted to a truth, the
  ellipsoid avatar;
* :mod:`.support` — which foot supports the body, frame by frame;
* :mod:`.estimate` — the vector-based pelvis position estimator (paper §V-B, its ref. [9]):
  the pelvis is the supporting foot's fixed contact point minus the forward-kinematic vector
  pelvis → contact point, re-anchored at each hand-over;
* :mod:`.truth_errors` — position errors against a ground truth (pelvis drift, the ideal
  foot anchor, joint position errors).

The names below are the public interface; each lives in one of those modules.
"""

from .estimate import PositionEstimate, estimate_positions
from .forward import (
    GRAVITY,
    Ellipsoids,
    avatar_ellipsoids,
    chain_joints,
    contact_points,
    forward_kinematics,
    skeleton_for_height,
    skeleton_from_truth,
)
from .support import detect_support, support_segments
from .truth_errors import (
    align_start,
    heading_angle,
    ideal_anchor_root,
    joint_position_errors,
    path_length,
    pelvis_drift,
    position_rmse_cm,
)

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
