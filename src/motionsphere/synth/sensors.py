"""What calibrated IMUs would report for a true motion: the sensor error model.

The error sources are also described in docs/mathematics.md.

For every segment s the simulated calibrated IMU reports ::

    R̃_s(t) = rot(ŷ, δ_s(t)) · R_s(t) · rot(v̂_s, ε_s(t)) · W_s(t) · M_s · N_s(t)

* ``M_s`` constant sensor-to-segment misalignment, largest about the bone axis v̂_s;
* ``ε_s`` soft-tissue twist of a limb sensor about its bone axis that grows with the flexion of
  the adjacent joint (thigh and shank with the knee, upper arm and forearm with the elbow; the
  forearm sensor also lags part of the pronation), ``W_s`` a small soft-tissue wobble;
* ``δ_s`` magnetic heading drift about the world vertical: low-frequency (≈ 0.03 Hz) noise
  common to all sensors plus a smaller part and an offset of each sensor's own;
* ``N_s`` white plus low-pass noise;

all of it on the truth delayed by 1–2 frames (:data:`SENSOR_LAG_FRAMES`): a real IMU
stream lags its optical truth.

The magnitudes (:data:`ERROR_MODEL`) were tuned so that :func:`~.statistics.error_statistics`
on the walk gives knee lateral swing p95 10–14° (a real level walk, Xsens against Vicon; its
median of 5–7° is mostly the truth's own straight-knee offset), elbow lateral swing median ≈ 3°
/ p95 11–13°, knee relative twist p95 13–21°, forearm relative twist p95 44–54° (it includes
the true pronation) and per-segment orientation errors with a median of 2–10°, the numbers
measured on real TotalCapture data.  The range-of-motion pieces bend knees and elbows much
further (to 120–140°), where the same soft-tissue model gives far larger lateral swing, as in
the paper's ROM figures (Fig. 8: ≈ 35° in the lower leg).
"""

from __future__ import annotations

import numpy as np

from .. import quaternion as qt
from ..motion import GroundTruth, Motion
from ..sphere import segment_angles
from .curves import DEG, GRAVITY, SIDES, axis_rot, mul, ry

#: Range (frames) of the delay of the IMU stream behind the optical truth, drawn per
#: capture (a real walk's Xsens stream is 1–2 frames behind its Vicon).
SENSOR_LAG_FRAMES = (1.0, 2.0)

#: Where the knee's lateral swing in the sensor data comes from
#: (:func:`~motionsphere.synth.synthesize`).
ERROR_SOURCES: tuple[str, ...] = ("thigh", "shank")

#: Segment → TotalCapture IMU name.
IMU_NAMES: dict[str, str] = {
    "pelvis": "Pelvis",
    "chest": "Sternum",
    "right_upper_arm": "R_UpArm",
    "right_lower_arm": "R_LowArm",
    "left_upper_arm": "L_UpArm",
    "left_lower_arm": "L_LowArm",
    "right_upper_leg": "R_UpLeg",
    "right_lower_leg": "R_LowLeg",
    "left_upper_leg": "L_UpLeg",
    "left_lower_leg": "L_LowLeg",
    "head": "Head",
    "right_foot": "R_Foot",
    "left_foot": "L_Foot",
}


def _lowpass(x: np.ndarray, fps: float, cutoff_hz: float, order: int = 2) -> np.ndarray:
    """Zero-phase low-pass along axis 0: Butterworth magnitude ``1/(1 + (f/f_c)^(2·order))``
    applied in the frequency domain (periodic extension; fine for noise)."""
    n = x.shape[0]
    f = np.fft.rfftfreq(n, d=1.0 / fps)
    gain = 1.0 / (1.0 + (f / cutoff_hz) ** (2 * order))
    shape = (-1,) + (1,) * (x.ndim - 1)
    return np.fft.irfft(np.fft.rfft(x, axis=0) * gain.reshape(shape), n=n, axis=0)


def _lowpass_noise(rng: np.random.Generator, shape: tuple[int, ...], fps: float,
                   cutoff_hz: float, sigma: float) -> np.ndarray:
    """Gaussian noise (axis 0 = time) low-passed at ``cutoff_hz``, scaled to std ``sigma``."""
    white = rng.normal(size=shape)
    n = shape[0]
    if n < 16:
        return sigma * white
    # scale by the filter's power gain (not the sample std, which ignores the slow part a
    # short record shows as an offset): var = Σ|H(f)|² / n over the full spectrum
    f = np.fft.rfftfreq(n, d=1.0 / fps)
    gain2 = (1.0 / (1.0 + (f / cutoff_hz) ** 4)) ** 2
    power = (gain2[0] + 2.0 * gain2[1:].sum() - (gain2[-1] if n % 2 == 0 else 0.0)) / n
    return sigma * _lowpass(white, fps, cutoff_hz) / np.sqrt(power)


#: Limb segment → the hinge joint whose flexion drives its sensor's soft-tissue twist.
_LIMBS = {
    "right_upper_leg": "right_lower_leg",
    "right_lower_leg": "right_lower_leg",
    "left_upper_leg": "left_lower_leg",
    "left_lower_leg": "left_lower_leg",
    "right_upper_arm": "right_lower_arm",
    "right_lower_arm": "right_lower_arm",
    "left_upper_arm": "left_lower_arm",
    "left_lower_arm": "left_lower_arm",
}

#: Magnitudes of the sensor error model (degrees unless stated; ranges are drawn per subject).
ERROR_MODEL: dict[str, object] = {
    # constant misalignment about the bone axis |m| ~ U(lo, hi), random sign, per segment kind
    "misalign_twist": {"upper_leg": (0.3, 1.0), "lower_leg": (0.5, 2.0),
                       "upper_arm": (0.3, 1.0), "lower_arm": (2.5, 4.0), "other": (1.5, 3.0)},
    "misalign_perp": 0.3,  # limbs: std per perpendicular axis
    "misalign_tilt": (2.0, 3.0),  # torso, head, feet: size of the perpendicular part
    # soft-tissue twist: thigh/shank linear in knee flexion (deg per deg), upper arm
    # E·tanh(g φ² / E) in elbow flexion φ (rad), forearm linear in elbow flexion and a lag
    # of the pronation
    "st_upper_leg": (0.17, 0.19),
    "st_lower_leg": (0.09, 0.12),
    "st_upper_arm_gain": (0.76, 0.78),  # rad⁻¹
    "st_upper_arm_max": 30.0,
    "st_lower_arm": (0.04, 0.07),
    "pronation_lag": (0.06, 0.10),  # fraction of the pronation the sensor misses
    "st_noise": 0.5,  # low-passed (1.5 Hz) extra soft-tissue twist
    "wobble": 0.5,  # 3 Hz wobble about all axes, ×(1 + 1.5 φ) on limbs
    # heading drift about the world vertical: common to all sensors + per sensor (≈ 0.03 Hz)
    "drift_common": 1.5,
    "drift_each": 0.5,
    "drift_offset": 0.5,
    "noise_white": 0.3,
    "noise_lowpass": 0.5,  # 2 Hz
}


def error_model(truth: Motion, rng: np.random.Generator,
                 error_source: str = "thigh") -> tuple[np.ndarray, np.ndarray]:
    """Sensor orientations R̃_s (module doc) and the physical IMU orientations (without drift
    and noise, for the accelerometer).

    ``error_source="shank"`` moves the knee's flexion-driven error from the thigh sensor's
    twist to the shank sensor's direction: the thigh sensor gets no soft-tissue twist and the
    shank sensor swings out of the flexion plane by ``β = g φ`` (g the thigh gain),
    ``R̃ = R · rot(v̂ × ĥ_c, β)`` with ĥ_c the hinge axis in the shank's frame — towards the
    same side on both legs (as a shared calibration error would), so the ankle errors it
    makes do not cancel between the legs' stances and the pelvis estimate drifts sideways.
    """
    P = ERROR_MODEL
    sk = truth.skeleton
    n = truth.n_frames
    fps = truth.fps
    R = truth.orientations
    local = truth.local()
    flex, pron = {}, {}
    for side in SIDES:
        for j in (f"{side}_lower_leg", f"{side}_lower_arm"):
            ang = segment_angles(local, sk, j)
            flex[j] = np.clip(ang.flexion, 0.0, None)
            pron[j] = ang.twist
    phys = np.empty_like(R)
    meas = np.empty_like(R)
    u = rng.uniform
    g_th, g_sh = u(*P["st_upper_leg"]), u(*P["st_lower_leg"])
    g_ua, e_ua = u(*P["st_upper_arm_gain"]), P["st_upper_arm_max"] * DEG
    g_fa, lag = u(*P["st_lower_arm"]), u(*P["pronation_lag"])
    drift_common = _lowpass_noise(rng, (n,), fps, 0.03, P["drift_common"] * DEG)
    for i, name in enumerate(sk.names):
        v = sk.bone_axes[i]
        part = name.split("_", 1)[1] if name in _LIMBS else "other"
        lo, hi = P["misalign_twist"][part]
        perp = rng.normal(size=3)
        perp -= np.dot(perp, v) * v
        if part == "other":  # torso, head, feet: a tilt of fixed size in a random direction
            perp *= u(*P["misalign_tilt"]) * DEG / np.linalg.norm(perp)
        else:
            perp *= P["misalign_perp"] * DEG
        about = rng.choice([-1.0, 1.0]) * u(lo, hi) * DEG
        M = qt.exp(perp + about * v)
        wob = _lowpass_noise(rng, (n, 3), fps, 3.0, P["wobble"] * DEG)
        st = np.zeros(n)
        if name in _LIMBS:
            # soft tissue, mirror-symmetric between the sides (one anatomy)
            sign = 1.0 if name.startswith("right") else -1.0
            phi = flex[_LIMBS[name]]
            shank_swing = None
            if part == "upper_leg":
                st = sign * g_th * phi if error_source == "thigh" else 0.0 * phi
            elif part == "lower_leg":
                st = -sign * g_sh * phi
                if error_source == "shank":
                    h_c = qt.rotate(qt.conjugate(sk.rest_relative(name)),
                                    sk.hinge_frame(name)[1])
                    # the same sense on both legs (ĥ is the same body axis for both knees)
                    shank_swing = axis_rot(np.cross(v, h_c), g_th * phi)
            elif part == "upper_arm":
                st = sign * e_ua * np.tanh(g_ua * phi**2 / e_ua)
            else:  # forearm: a wrist-mounted sensor misses part of the pronation
                st = -sign * g_fa * phi - lag * pron[name]
            st = st + _lowpass_noise(rng, (n,), fps, 1.5, P["st_noise"] * DEG)
            wob = wob * (1.0 + 1.5 * phi)[:, None]
        body_q = mul(R[:, i], axis_rot(v, st), qt.exp(wob), M)
        if name in _LIMBS and shank_swing is not None:  # the shank's direction is off
            body_q = mul(R[:, i], shank_swing, axis_rot(v, st), qt.exp(wob), M)
        phys[:, i] = body_q
        drift = (drift_common + _lowpass_noise(rng, (n,), fps, 0.03, P["drift_each"] * DEG)
                 + rng.normal(scale=P["drift_offset"] * DEG))
        noise = (rng.normal(scale=P["noise_white"] * DEG, size=(n, 3))
                 + _lowpass_noise(rng, (n, 3), fps, 2.0, P["noise_lowpass"] * DEG))
        meas[:, i] = mul(ry(drift), body_q, qt.exp(noise))
    return qt.make_continuous(qt.normalize(meas)), qt.normalize(phys)


def delayed(orientations: np.ndarray, frames: float) -> np.ndarray:
    """``R(t − frames)``: the orientations delayed by a (fractional) number of frames.

    SLERP between the two neighbouring frames; the first frames hold the first sample.
    """
    n = orientations.shape[0]
    src = np.clip(np.arange(n) - frames, 0.0, n - 1)
    i = np.minimum(np.floor(src).astype(int), max(n - 2, 0))
    f = src - i
    if n < 2:
        return orientations.copy()
    return qt.normalize(qt.slerp(orientations[i], orientations[i + 1], f[:, None]))


def random_rotations(rng: np.random.Generator, k: int, min_angle: float = 10 * DEG) -> np.ndarray:
    """``k`` random rotations (uniform on SO(3)) of at least ``min_angle``, as (k, 4)."""
    q = qt.normalize(rng.normal(size=(k, 4)))
    small = qt.angle(q) < min_angle
    while np.any(small):
        q[small] = qt.normalize(rng.normal(size=(int(small.sum()), 4)))
        small = qt.angle(q) < min_angle
    return qt.canonical(q)


def imu_accelerations(truth: GroundTruth, phys: np.ndarray, bone_calib: np.ndarray,
                   rng: np.random.Generator) -> np.ndarray:
    """Specific force (a − g, with g pointing down) in each IMU's frame, noisy, (T, S, 3).

    The IMU sits mid-segment; its physical frame in the world is R_phys · R_bone_calib
    (R_ref · R_imu = R_bone · R_bone_calib).
    """
    sk = truth.motion.skeleton
    fps = truth.motion.fps
    R = truth.motion.orientations
    pos = truth.joints + qt.rotate(R, 0.5 * sk.lengths[:, None] * sk.bone_axes)
    n = len(pos)
    if n >= 3:
        vel = np.gradient(pos, 1.0 / fps, axis=0)
        acc = np.gradient(vel, 1.0 / fps, axis=0)
    else:
        acc = np.zeros_like(pos)
    specific = acc + np.array([0.0, GRAVITY, 0.0])
    frame = qt.multiply(phys, bone_calib[None])
    out = qt.rotate(qt.conjugate(frame), specific)
    # white noise plus a constant bias per axis
    out += rng.normal(scale=0.03, size=out.shape)
    out += rng.normal(scale=0.05, size=(1,) + out.shape[1:])
    return out
