"""Synthetic captures: admissible ground truth plus the IMU errors of real data.

:func:`synthesize` builds a motion on :func:`~motionsphere.skeleton.totalcapture_skeleton` and
returns a :class:`Capture`: the **truth** (kinematically admissible, with positions) and the
**sensors** (what calibrated Xsens IMUs would report for it), the IMU calibration and the
accelerations.  :func:`write_capture` writes it in the TotalCapture layout and as NPZ, so the
real readers are exercised end to end.

How the truth is built (legs by inverse kinematics from where the feet must be, a supporting
foot that never slides) is in :mod:`.motions`, the sensor errors in :mod:`.sensors`, the
real-data statistics they were tuned to in :mod:`.statistics`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import quaternion as qt
from ..frames import reexpress_motion, reexpress_skeleton, rest_frame_changes
from ..kinematics import forward_kinematics
from ..motion import GroundTruth, Motion
from ..skeleton import Skeleton, totalcapture_skeleton
from .body import Body, design_rest
from .curves import SIDES
from .motions import MOTIONS, build_truth, foot_contacts
from .sensors import (
    ERROR_SOURCES,
    IMU_NAMES,
    SENSOR_LAG_FRAMES,
    delayed,
    error_model,
    imu_accelerations,
    random_rotations,
)

__all__ = [
    "MOTIONS",
    "IMU_NAMES",
    "ERROR_SOURCES",
    "Capture",
    "synthesize",
    "write_capture",
]


@dataclass
class Capture:
    """A synthetic capture.

    Attributes
    ----------
    sensors : SHMD, the bone orientations the calibrated IMUs give (``root_positions`` None:
        an IMU suit measures no positions); ``channels["acc"]`` the accelerations,
        ``meta["calibration"]`` the calibration (so :func:`motionsphere.io.totalcapture.
        write_capture` can write it as is).
    truth : the admissible reference (orientations, pelvis positions, joints, ends; heel and
        toe positions in ``extra_joints``; ``support``/``contact`` channels on its motion).
    calibration : ``{"ref": {imu: q}, "bone": {imu: q}}`` (w, x, y, z), TotalCapture IMU names,
        with R_bone = R_ref · R_imu · R_bone_calib⁻¹.
    imu_acc : (T, S, 3) specific force in each IMU's own frame, m/s², skeleton segment order.
    motion_name, seed : how it was made.
    info : what else the generator chose: the person's knee offsets
        (``knee_zero_lateral_deg``, ``knee_laxity_deg``), the sensors' delay
        (``sensor_lag_frames``) and, for ``acting``, the pivots (``pivots``: first and last
        frame, side, ``"toe"`` or ``"heel"``).
    """

    sensors: Motion
    truth: GroundTruth
    calibration: dict[str, dict[str, np.ndarray]]
    imu_acc: np.ndarray
    motion_name: str = "walk"
    seed: int = 0
    info: dict[str, object] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return self.sensors.n_frames


def synthesize(
    motion: str = "walk",
    seconds: float = 30.0,
    fps: float = 60.0,
    seed: int = 0,
    skeleton: Skeleton | None = None,
    sensor_errors: bool = True,
    error_source: str = "thigh",
) -> Capture:
    """A synthetic capture: admissible truth and IMU-like sensor data (module doc).

    Parameters
    ----------
    motion : ``"walk"`` (several metres along a slowly turning path), ``"rom"`` (the paper's
        range-of-motion sequences, Figs. 4–8: knee bends, elbow bends from T-pose, lunge, upper
        leg forward then lateral, upper arm forward rotation), ``"mixed"`` (walks and ROM
        pieces with a turn on the spot and a jump) or ``"acting"`` (a few steps, a turn on
        the spot, side steps, walking backwards, a pivot on the right toe and one on the
        left heel, a kick, a crouch; walking fills a longer take; the pivots' frames are in
        ``info["pivots"]`` as ``(first, last, side, "toe" | "heel")``).  ``info`` also holds
        the person's knee offsets and the sensors' delay.
    seconds, fps : length and rate; the capture has ``round(seconds · fps)`` frames.
    seed : everything random comes from ``numpy.random.default_rng(seed)``; the same seed
        gives identical arrays.
    skeleton : defaults to :func:`~motionsphere.skeleton.totalcapture_skeleton` (any height).
    sensor_errors : False makes the sensors report the true orientations (the error model is
        off; calibration and accelerations are still drawn): a capture on which every estimate
        from the data (hinge axes, sides, zeros) must be exact.
    error_source : where the knee's lateral swing in the sensor data comes from.
        ``"thigh"`` (default, as in real data): soft tissue twists the thigh sensor about the
        bone as the knee flexes, so the shank's direction is right and only the thigh's
        twist is wrong — an edit that keeps the shank's direction (α = 1) keeps the joint
        positions, and one that negates the swing (α < 1) moves them.  ``"shank"``: the
        thigh sensor is not twisted and the shank sensors swing out of the flexion plane
        instead, by the same gain and towards the same side on both legs, on a person whose
        knee is the skeleton's strict hinge — the swing is an error of the shank's
        direction, so negating it (α < 1) moves the ankles back onto the truth and lowers
        the pelvis drift.

    Raises
    ------
    ValueError : unknown motion, non-positive seconds or fps.
    """
    if motion not in MOTIONS:
        raise ValueError(f"unknown motion {motion!r}; choose one of {', '.join(MOTIONS)}")
    if error_source not in ERROR_SOURCES:
        raise ValueError(f"unknown error_source {error_source!r}; choose one of "
                         f"{', '.join(ERROR_SOURCES)}")
    if not (np.isfinite(seconds) and seconds > 0):
        raise ValueError(f"seconds must be positive, got {seconds}")
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be positive, got {fps}")
    skeleton = skeleton or totalcapture_skeleton()
    to_design = rest_frame_changes(skeleton, design_rest())
    design = reexpress_skeleton(skeleton, to_design)
    body = Body(design)
    rng = np.random.default_rng(seed)
    motion_rng, sensor_rng, calib_rng = rng.spawn(3)
    (lag_rng,) = rng.spawn(1)  # a later spawn: the three streams above are unchanged

    info: dict[str, object] = {}
    local, root, grounded, weight = build_truth(motion, seconds, fps, motion_rng, body, info,
                                                 own_knee_zero=error_source == "thigh")
    design_truth = Motion.from_local(local, design, fps=fps, root_positions=root,
                                     meta={"source": f"synth:{motion}:seed={seed}"})
    # positions are world positions: the same in any segment frames
    joints, ends = forward_kinematics(design_truth.orientations, design, root)
    contacts = foot_contacts(design_truth, joints, body)
    lag = 0.0
    if sensor_errors:
        lag = float(lag_rng.uniform(*SENSOR_LAG_FRAMES))
        lagged = Motion(delayed(design_truth.orientations, lag), fps=fps, skeleton=design)
        meas, phys = error_model(lagged, sensor_rng, error_source)
    else:
        meas = phys = design_truth.orientations.copy()
    # back to the skeleton's own segment frames: R = R_design · C⁻¹
    to_skeleton = qt.conjugate(to_design)
    truth_motion = reexpress_motion(design_truth, to_skeleton, skeleton=skeleton)
    meas = qt.multiply(meas, to_skeleton[None])
    phys = qt.multiply(phys, to_skeleton[None])
    low = np.stack([np.minimum(contacts[s]["heel"][:, 1], contacts[s]["toe"][:, 1])
                    for s in SIDES], axis=-1)
    contact = grounded | (low < 1e-6)
    w = np.where(contact, weight + 1e-3, -1.0)
    support = np.where(contact.any(axis=1), np.argmax(w, axis=1), -1).astype(np.int64)
    truth_motion.channels["support"] = support
    truth_motion.channels["contact"] = contact.astype(np.int8)
    extra = {f"{side}_{k}": v for side in SIDES for k, v in contacts[side].items()}
    truth = GroundTruth(truth_motion, joints, ends, extra)

    names = [IMU_NAMES[s] for s in skeleton.names]
    ref = random_rotations(calib_rng, len(names))
    bone = random_rotations(calib_rng, len(names))
    calibration = {
        "ref": {nm: ref[i] for i, nm in enumerate(names)},
        "bone": {nm: bone[i] for i, nm in enumerate(names)},
    }
    acc = imu_accelerations(truth, phys, bone, calib_rng)
    sensors = Motion(meas, fps=fps, skeleton=skeleton, channels={"acc": acc},
                     meta={"source": f"synth:{motion}:seed={seed}", "calibration": calibration})
    info.update(knee_zero_lateral_deg=float(np.rad2deg(body.knee_lateral)),
                knee_laxity_deg=float(np.rad2deg(body.knee_laxity)), sensor_lag_frames=lag)
    return Capture(sensors, truth, calibration, acc, motion, int(seed), info)


def write_capture(capture: Capture, directory: str | os.PathLike[str],
                  name: str | None = None) -> list[Path]:
    """Write ``capture`` in the TotalCapture layout plus NPZ; returns the paths written.

    Files: ``s1_<name>_Xsens.sensors``, ``s1_<name>_calib_imu_ref.txt``,
    ``s1_<name>_calib_imu_bone.txt`` (the SHMD with its calibration and accelerations),
    ``gt_skel_gbl_ori.txt``, ``gt_skel_gbl_pos.txt``, ``truth.npz`` (the ground truth) and
    ``<name>.npz`` (the SHMD, native format).  ``name`` defaults to the motion's name.
    """
    from .. import io
    from ..io import totalcapture

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    name = name or capture.motion_name
    sensors = capture.sensors.copy()
    sensors.channels["acc"] = capture.imu_acc
    sensors.meta["calibration"] = capture.calibration
    written = list(totalcapture.write_capture(sensors, directory / f"s1_{name}_Xsens.sensors"))
    written += list(io.write_truth(capture.truth, directory))
    written += list(io.write(sensors, directory / f"{name}.npz"))
    return [Path(p) for p in written]
