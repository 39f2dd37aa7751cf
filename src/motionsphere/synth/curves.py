"""The small vocabulary the synthetic-capture generator is written in.

Angles in radians (:data:`DEG` converts), sides ``"right"``/``"left"`` with the lateral sign of
each in the body frame, rotations about the design axes, products of several quaternions, and
key-frame curves eased by a quintic smoothstep.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .. import quaternion as qt

#: Gravity (m/s²) of the generator's jump and of its accelerometers.
GRAVITY = 9.81
DEG = np.pi / 180.0
SIDES = ("right", "left")
#: Lateral sign of each side in the body frame (the subject's left is +x).
SIDE_SIGN = {"right": -1.0, "left": 1.0}


def smooth(x: np.ndarray) -> np.ndarray:
    """Quintic smoothstep on [0, 1] (zero first and second derivative at both ends), clipped."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (x * (6.0 * x - 15.0) + 10.0)


def axis_rot(axis: Sequence[float], angle: np.ndarray) -> np.ndarray:
    return qt.from_axis_angle(np.asarray(axis, dtype=np.float64), np.asarray(angle, float))


def rx(a: np.ndarray) -> np.ndarray:
    return axis_rot((1.0, 0.0, 0.0), a)


def ry(a: np.ndarray) -> np.ndarray:
    return axis_rot((0.0, 1.0, 0.0), a)


def rz(a: np.ndarray) -> np.ndarray:
    return axis_rot((0.0, 0.0, 1.0), a)


def mul(*qs: np.ndarray) -> np.ndarray:
    out = qs[0]
    for q in qs[1:]:
        out = qt.multiply(out, q)
    return out


def track(t: np.ndarray, keys: Sequence[tuple[float, Sequence[float] | float]]) -> np.ndarray:
    """Key-frame curve: smoothstep from each key to the next, held before the first/after the last.

    ``keys`` are ``(time, value)`` with scalar or vector values; returns (T, n).
    """
    times = np.array([k[0] for k in keys], dtype=np.float64)
    vals = np.array([np.atleast_1d(k[1]) for k in keys], dtype=np.float64)
    if len(times) == 1:
        return np.broadcast_to(vals[0], (len(t), vals.shape[1])).copy()
    i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    span = np.maximum(times[i + 1] - times[i], 1e-9)
    s = smooth((t - times[i]) / span)
    return vals[i] + (vals[i + 1] - vals[i]) * s[:, None]


def smooth_relu(x: np.ndarray, m: float) -> np.ndarray:
    """C¹ ramp ≥ max(x, 0) that is exactly 0 for x ≤ −m (used to lower the pelvis softly)."""
    return np.where(x <= -m, 0.0, np.where(x >= m, x, (x + m) ** 2 / (4.0 * m)))
