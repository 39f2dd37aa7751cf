"""motionsphere: make sensor-acquired human motion kinematically admissible.

Read captures (:mod:`motionsphere.io`), look at them on the Motion-sphere
(:mod:`motionsphere.sphere`, :mod:`motionsphere.viz`), edit knees and elbows into kinematically
admissible data (:mod:`motionsphere.edit`), and measure the effect against ground truth
(:mod:`motionsphere.metrics`, :mod:`motionsphere.kinematics`).

Conventions (docs/conventions.md): quaternions (w, x, y, z), Hamilton product, arrays (T, S, 4),
SI units, Y up.
"""

from .errors import InputError
from .motion import Motion
from .skeleton import JointKind, Segment, Skeleton, totalcapture_skeleton

__version__ = "0.1.0"

__all__ = ["InputError", "JointKind", "Motion", "Segment", "Skeleton", "totalcapture_skeleton"]
