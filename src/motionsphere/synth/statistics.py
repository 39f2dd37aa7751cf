"""The real-data statistics of a capture the sensor error model was tuned to."""

from __future__ import annotations

import numpy as np

from .. import quaternion as qt
from ..metrics import summarize
from ..motion import Motion
from ..sphere import segment_angles
from .curves import SIDES


def error_statistics(sensors: Motion, truth: Motion | None = None,
                     pooled: bool = False) -> dict[str, dict]:
    """The real-data statistics of a capture, degrees (median / p95 / max of absolute values).

    ``lateral``, ``twist`` and ``flexion``: lateral swing β, relative twist τ and flexion φ of
    each knee and elbow (the lower leg / lower arm segment) from
    :func:`motionsphere.sphere.segment_angles` on the relative orientations; with ``pooled``
    also ``"knee"`` and ``"elbow"``, both sides together.  ``orientation``: the angle between
    each segment and the truth (when ``truth`` is given).
    """
    sk = sensors.skeleton
    local = sensors.local()
    out: dict[str, dict] = {"lateral": {}, "twist": {}, "flexion": {}}
    raw: dict[str, dict[str, list[np.ndarray]]] = {k: {"knee": [], "elbow": []} for k in out}
    for side in SIDES:
        for joint, j in (("knee", f"{side}_lower_leg"), ("elbow", f"{side}_lower_arm")):
            ang = segment_angles(local, sk, j)
            for key, val in (("lateral", ang.lateral), ("twist", ang.twist),
                             ("flexion", ang.flexion)):
                deg = np.rad2deg(val)
                out[key][j] = summarize(deg, empty=np.nan)
                raw[key][joint].append(deg)
    if pooled:
        for key in out:
            for joint, parts in raw[key].items():
                out[key][joint] = summarize(np.concatenate(parts), empty=np.nan)
    if truth is not None:
        err = np.rad2deg(qt.angle_between(sensors.orientations, truth.orientations))
        out["orientation"] = {
            name: summarize(err[:, i], empty=np.nan) for i, name in enumerate(sk.names)
        }
    return out
