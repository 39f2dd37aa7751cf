"""Motions built on the built-in skeleton for tests (no files needed)."""

from __future__ import annotations

import numpy as np

from motionsphere import Motion, totalcapture_skeleton
from motionsphere import quaternion as qt


def random_local_motion(n_frames: int, seed: int, scale: float = 0.4) -> Motion:
    """Rest pose perturbed by random rotations of every segment (not admissible)."""
    rng = np.random.default_rng(seed)
    skeleton = totalcapture_skeleton()
    rest = Motion(np.broadcast_to(skeleton.rest, (1, len(skeleton), 4)).copy(), skeleton=skeleton)
    local = np.repeat(rest.local(), n_frames, axis=0)
    noise = qt.exp(rng.normal(scale=scale, size=(n_frames, len(skeleton), 3)))
    return Motion.from_local(qt.multiply(noise, local), skeleton, fps=60.0)
