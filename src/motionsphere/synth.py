"""Synthetic captures: admissible ground truth plus the IMU errors of real data.

:func:`synthesize` builds a motion on :func:`~motionsphere.skeleton.totalcapture_skeleton` and
returns a :class:`Capture`: the **truth** (kinematically admissible, with positions) and the
**sensors** (what calibrated Xsens IMUs would report for it), the IMU calibration and the
accelerations.  :func:`write_capture` writes it in the TotalCapture layout and as NPZ, so the
real readers are exercised end to end.

Ground truth
------------
Built from relative orientations (``Motion.from_local``) that are admissible by construction:

* knees are hinges, ``q_rel = rot(ĥ, φ) · Q_rest`` with φ in [0°, 150°] (no lateral swing,
  no twist) in ``rom`` and ``mixed``; in the realistic ``walk`` and ``acting`` they flex
  about the same ĥ from the person's own straight-knee direction, a few degrees outwards of
  the skeleton's zero and a little more under load (:meth:`_Body.set_knee_zero`), as the
  optical truth of a real walk shows;
* elbows are hinge + pronation, ``q_rel = rot(ĥ, φ) · Q_rest · rot(v̂, τ)``, |τ| ≤ 90°
  (paper §II, §VI);
* hips and shoulders are ball joints inside a human range, spine and neck move a little, the
  ankles are ball joints.

Legs are solved by analytic two-bone inverse kinematics from where the feet must be, so a
supporting foot never slides: during stance the foot rolls over its heel (loading), lies flat,
then rolls over its toe (push-off) — the contact point it rolls on is a fixed point on the floor
(y = 0) and the ankle follows from it.  The pelvis height comes from the stance leg: given the
knee flexion the stance phase should have, the hip lies at the bone-vector distance
``|L_thigh v̂ + L_shank rot(ĥ, φ) v̂|`` above the (fixed) ankle; in double support the two
legs' heights are blended by the weight each carries, and the pelvis is lowered (smoothly)
wherever a foot on the floor would otherwise be out of reach, so the IK always closes.  The
horizontal pelvis path integrates the walking speed along a slowly turning heading; footholds
are laid along it.  ``truth.motion.channels["support"]`` (T,) says which foot carries the body
(0 right, 1 left, −1 none) and ``channels["contact"]`` (T, 2) which feet touch the floor.
Standing pieces (range of motion, side steps, pivots, kick, crouch) keep the feet on fixed
footholds, stepping a foot to a new one, rolling it onto its heel or toe, or turning it
about the vertical through that heel or toe (a pivot: that point stays where it is).

Sensor errors (docs/mathematics.md)
-------------------------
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

The magnitudes (:data:`ERROR_MODEL`) were tuned so that :func:`error_statistics` on the walk
gives knee lateral swing p95 10–14° (a real level walk, Xsens against Vicon; its median of
5–7° is mostly the truth's own straight-knee offset), elbow lateral swing median ≈ 3° / p95
11–13°, knee relative twist p95 13–21°, forearm relative twist p95 44–54° (it includes the true
pronation) and per-segment orientation errors with a median of 2–10°, the numbers measured on
real TotalCapture data.  The range-of-motion pieces bend knees and elbows much
further (to 120–140°), where the same soft-tissue model gives far larger lateral swing, as in
the paper's ROM figures (Fig. 8: ≈ 35° in the lower leg).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import quaternion as qt
from .frames import reexpress_motion, reexpress_skeleton, rest_frame_changes
from .kinematics import contact_points, forward_kinematics
from .metrics import summarize
from .motion import GroundTruth, Motion
from .skeleton import Skeleton, totalcapture_skeleton
from .sphere import segment_angles

__all__ = [
    "MOTIONS",
    "IMU_NAMES",
    "ERROR_MODEL",
    "ERROR_SOURCES",
    "GRAVITY",
    "Capture",
    "synthesize",
    "write_capture",
    "error_statistics",
]

#: Motions :func:`synthesize` knows.
MOTIONS: tuple[str, ...] = ("walk", "rom", "mixed", "acting")

#: Motions whose person has knees of their own zero (:data:`KNEE_ZERO_OFFSET_DEG`): the
#: realistic ones.  ``rom`` and ``mixed`` keep the skeleton's strict hinge (the paper's
#: range-of-motion figures).
_OWN_KNEE_ZERO = ("walk", "acting")

#: Range (degrees) of the per-subject lateral offset of the straight knee from the
#: skeleton's hinge zero (valgus); a real walk's optical truth shows about 4°.
KNEE_ZERO_OFFSET_DEG = (3.0, 4.5)

#: Range (degrees) of the further valgus of a knee that carries the whole body weight.
KNEE_LAXITY_DEG = (2.0, 3.0)

#: Range (frames) of the delay of the IMU stream behind the optical truth, drawn per
#: capture (a real walk's Xsens stream is 1–2 frames behind its Vicon).
SENSOR_LAG_FRAMES = (1.0, 2.0)

#: Where the knee's lateral swing in the sensor data comes from (:func:`synthesize`).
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

GRAVITY = 9.81
_DEG = np.pi / 180.0
_SIDES = ("right", "left")
#: Lateral sign of each side in the body frame (the subject's left is +x).
_SIDE_SIGN = {"right": -1.0, "left": 1.0}
#: Sign of pronation as a twist about each forearm's bone axis (right +x, left −x).
_PRONATION_SIGN = {"right": -1.0, "left": 1.0}


def _design_rest() -> dict[str, np.ndarray]:
    """Attention-pose orientations of the generator's own *design* segment frames.

    The generator builds every motion in frames that make its formulas short: facing world
    +z, pelvis, chest, head and feet have the identity rest (x = the subject's left, y = up,
    z = forward), legs R_x(90°) (bone +z down, y forward), the right arm R_z(−90°) and the
    left R_z(+90°) (bones ±x down).  :func:`synthesize` re-expresses the skeleton it is given
    in these frames (:func:`motionsphere.frames.rest_frame_changes`) and its results back in
    the skeleton's own, so what it writes is in the built-in skeleton's (TotalCapture's Vicon)
    frames.
    """
    legs = qt.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.pi / 2)
    right_arm = qt.from_axis_angle(np.array([0.0, 0.0, 1.0]), -np.pi / 2)
    left_arm = qt.from_axis_angle(np.array([0.0, 0.0, 1.0]), np.pi / 2)
    out = {n: np.array(qt.IDENTITY, dtype=np.float64)
           for n in ("pelvis", "chest", "head", "right_foot", "left_foot")}
    for side in _SIDES:
        out[f"{side}_upper_leg"] = out[f"{side}_lower_leg"] = legs
    out["right_upper_arm"] = out["right_lower_arm"] = right_arm
    out["left_upper_arm"] = out["left_lower_arm"] = left_arm
    return out


# ============================================================================ public types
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


# ============================================================================ small helpers
def _smooth(x: np.ndarray) -> np.ndarray:
    """Quintic smoothstep on [0, 1] (zero first and second derivative at both ends), clipped."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (x * (6.0 * x - 15.0) + 10.0)


def _axis_rot(axis: Sequence[float], angle: np.ndarray) -> np.ndarray:
    return qt.from_axis_angle(np.asarray(axis, dtype=np.float64), np.asarray(angle, float))


def _rx(a: np.ndarray) -> np.ndarray:
    return _axis_rot((1.0, 0.0, 0.0), a)


def _ry(a: np.ndarray) -> np.ndarray:
    return _axis_rot((0.0, 1.0, 0.0), a)


def _rz(a: np.ndarray) -> np.ndarray:
    return _axis_rot((0.0, 0.0, 1.0), a)


def _mul(*qs: np.ndarray) -> np.ndarray:
    out = qs[0]
    for q in qs[1:]:
        out = qt.multiply(out, q)
    return out


def _track(t: np.ndarray, keys: Sequence[tuple[float, Sequence[float] | float]]) -> np.ndarray:
    """Key-frame curve: smoothstep from each key to the next, held before the first/after the last.

    ``keys`` are ``(time, value)`` with scalar or vector values; returns (T, n).
    """
    times = np.array([k[0] for k in keys], dtype=np.float64)
    vals = np.array([np.atleast_1d(k[1]) for k in keys], dtype=np.float64)
    if len(times) == 1:
        return np.broadcast_to(vals[0], (len(t), vals.shape[1])).copy()
    i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    span = np.maximum(times[i + 1] - times[i], 1e-9)
    s = _smooth((t - times[i]) / span)
    return vals[i] + (vals[i + 1] - vals[i]) * s[:, None]


def _smooth_relu(x: np.ndarray, m: float) -> np.ndarray:
    """C¹ ramp ≥ max(x, 0) that is exactly 0 for x ≤ −m (used to lower the pelvis softly)."""
    return np.where(x <= -m, 0.0, np.where(x >= m, x, (x + m) ** 2 / (4.0 * m)))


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


def _gaussian_smooth(x: np.ndarray, sigma_frames: float) -> np.ndarray:
    """Gaussian smoothing of a 1-D series, edges held (numpy only: scipy.ndimage is slow to
    import)."""
    r = int(np.ceil(4 * sigma_frames))
    if r < 1 or len(x) < 2:
        return x.copy()
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma_frames) ** 2)
    k /= k.sum()
    padded = np.concatenate([np.full(r, x[0]), x, np.full(r, x[-1])])
    return np.convolve(padded, k, mode="valid")


# ============================================================================ body model
class _Body:
    """Geometry the generator needs, read from the skeleton (so scaled skeletons work)."""

    def __init__(self, skeleton: Skeleton) -> None:
        need = set(IMU_NAMES)
        missing = need - set(skeleton.names)
        if missing:
            raise ValueError(f"synth needs the TotalCapture segments; missing {sorted(missing)}")
        self.sk = skeleton
        self.idx = {n: skeleton.index(n) for n in skeleton.names}
        off = skeleton.offsets()
        self.leg = {}
        for side in _SIDES:
            th, sh, ft = f"{side}_upper_leg", f"{side}_lower_leg", f"{side}_foot"
            _d0, h, _n = skeleton.hinge_frame(sh)
            foot = skeleton[ft]
            contacts = {k: np.asarray(v, float) for k, v in foot.contacts.items()}
            if not {"heel", "toe"} <= set(contacts):
                raise ValueError(f"{ft} needs 'heel' and 'toe' contact points")
            rest_foot = skeleton.rest[self.idx[ft]]
            self.leg[side] = {
                "thigh": th, "shank": sh, "foot": ft,
                "L1": float(skeleton.lengths[self.idx[th]]),
                "L2": float(skeleton.lengths[self.idx[sh]]),
                "hip_offset": off[self.idx[th]],
                "v_thigh": skeleton.bone_axes[self.idx[th]],
                "v_shank": skeleton.bone_axes[self.idx[sh]],
                "h_local": h,
                "knee_rest": skeleton.rest_relative(sh),
                # the person's straight knee (Z · Q_rest, see set_knee_zero); Q_rest until set
                "knee_zero": skeleton.rest_relative(sh),
                "rest_foot": rest_foot,
                # heel/toe of a flat, forward-facing foot (rest), relative to the ankle
                "heel": qt.rotate(rest_foot, contacts["heel"]),
                "toe": qt.rotate(rest_foot, contacts["toe"]),
            }
            # the same points in the foot's own frame, for rolling a rotated foot about them
            for point in ("heel", "toe"):
                self.leg[side][f"{point}_local"] = qt.rotate(qt.conjugate(rest_foot),
                                                             self.leg[side][point])
        self.knee_lateral = 0.0  # the person's straight-knee lateral offset (radians) ...
        self.knee_laxity = 0.0  # ... and how much it grows under load (set_knee_zero)
        # ankle height of a flat foot: the lower of heel/toe touches y = 0
        self.ankle_height = -min(self.leg["right"]["heel"][1], self.leg["right"]["toe"][1])
        L1, L2 = self.leg["right"]["L1"], self.leg["right"]["L2"]
        self.d_max = self.leg_span(2.0 * _DEG)  # longest hip–ankle distance we let IK use
        self.knee_neutral = 7.0 * _DEG
        hip_y = self.leg["right"]["hip_offset"][1]
        self.pelvis_height = self.ankle_height + self.leg_span(self.knee_neutral) - hip_y
        self.hip_width = abs(self.leg["right"]["hip_offset"][0])
        self.L1, self.L2 = L1, L2

    def set_knee_zero(self, lateral: float, laxity: float = 0.0) -> None:
        """Give the person's knees a straight-leg direction off the skeleton's hinge zero:
        ``lateral`` radians outwards (valgus), plus up to ``laxity`` more under load.

        The knee flexes about the skeleton's ĥ, but from the person's own zero:
        ``q_rel = rot(ĥ, φ) · Z(δ) · Q_rest`` with ``Z(δ) = rot(n̂, ∓δ)``, so the shank
        direction ``rot(ĥ, φ) (cos δ d0 ± sin δ ĥ)`` has the lateral swing β = ±δ at every
        flexion; ``δ = lateral + laxity · w`` with ``w`` the share of the body weight the leg
        carries (varus–valgus laxity of a loaded, near-straight knee).  A real knee's zero is
        not the skeleton's: on a real walk the optical truth's straight knee sits about 4°
        from the hinge zero and its lateral swing reaches 7° (p95).  The ± points the ankle
        away from the body's midline (the side of the hip offset), mirror-symmetric.
        """
        self.knee_lateral = float(lateral)
        self.knee_laxity = float(laxity)
        for side in _SIDES:
            g = self.leg[side]
            _d0, h, n = self.sk.hinge_frame(g["shank"])
            # the hip's side of the body, in the thigh frame of the rest pose
            outward = qt.rotate(qt.conjugate(self.sk.rest_relative(g["thigh"])),
                                g["hip_offset"])
            # rot(n̂, θ) d0 = cos θ d0 − sin θ ĥ: θ = −s δ tilts d0 towards s ĥ
            g["zero_sign"] = -1.0 if float(np.dot(outward, h)) >= 0.0 else 1.0
            g["n_local"] = n
            g["knee_zero"] = self.knee_zero(side, self.knee_lateral)
        # the longest leg the IK may use, with the most laxity (so it is always reachable)
        self.d_max = self.leg_span(2.0 * _DEG, self.knee_lateral + self.knee_laxity)
        hip_y = self.leg["right"]["hip_offset"][1]
        self.pelvis_height = self.ankle_height + self.leg_span(self.knee_neutral) - hip_y

    def knee_zero(self, side: str, delta: np.ndarray | float) -> np.ndarray:
        """``Z(δ) · Q_rest`` of :meth:`set_knee_zero` for lateral offsets ``delta``."""
        g = self.leg[side]
        if "n_local" not in g:
            return np.broadcast_to(g["knee_rest"], np.shape(delta) + (4,)).copy()
        z = _axis_rot(g["n_local"], g["zero_sign"] * np.asarray(delta, dtype=np.float64))
        return qt.multiply(z, g["knee_rest"])

    def leg_span(self, knee: np.ndarray | float,
                 lateral: np.ndarray | float | None = None) -> np.ndarray:
        """Hip–ankle distance at knee flexion φ: |L1 v̂ + L2 rot(ĥ, φ) Z(δ) d0|
        = sqrt(L1² + L2² + 2 L1 L2 cos δ cos φ), δ the knee's lateral offset (default the
        unloaded one, :meth:`set_knee_zero`)."""
        L1, L2 = self.leg["right"]["L1"], self.leg["right"]["L2"]
        c = np.cos(self.knee_lateral if lateral is None else lateral)
        return np.sqrt(L1 * L1 + L2 * L2 + 2.0 * L1 * L2 * c * np.cos(knee))

    def neutral_feet(self) -> dict[str, np.ndarray]:
        """Flat-foot ankle positions of the neutral stance (piece frame, heading +z)."""
        return {
            s: np.array([_SIDE_SIGN[s] * self.hip_width, self.ankle_height, 0.0]) for s in _SIDES
        }


@dataclass
class _LegTarget:
    """Where one foot must be: ankle (T, 3), foot orientation (T, 4), IK knee-plane reference
    (T, 3), whether the foot is on the floor (T,), how strongly its reach limits the pelvis
    height (T,), and the share of body weight it carries (T,)."""

    ankle: np.ndarray
    foot: np.ndarray
    ref: np.ndarray
    grounded: np.ndarray
    reach: np.ndarray
    weight: np.ndarray


@dataclass
class _Piece:
    """One stretch of motion in its own frame (starts at the origin facing +z)."""

    local: np.ndarray  # (T, S, 4); the pelvis column is its global orientation
    root: np.ndarray  # (T, 3)
    grounded: np.ndarray  # (T, 2) right, left
    weight: np.ndarray  # (T, 2)
    end_xz: np.ndarray  # (2,) where the next piece starts (x, z)
    end_yaw: float  # heading the next piece starts with


def _pelvis_heights(body: _Body, root_xz: np.ndarray, pelvis_q: np.ndarray,
                    legs: dict[str, _LegTarget], design_y: np.ndarray) -> np.ndarray:
    """Pelvis height: the designed one, lowered smoothly wherever a foot would be out of reach.

    For leg k the hip is ``P + R_p o_k``; its ankle is reachable iff
    ``|hip − ankle| ≤ d_max``, i.e. ``P_y ≤ a_y + sqrt(d_max² − horiz²) − (R_p o_k)_y``.
    """
    y = design_y.copy()
    for side, leg in legs.items():
        off = qt.rotate(pelvis_q, body.leg[side]["hip_offset"])
        horiz = np.hypot(root_xz[:, 0] + off[:, 0] - leg.ankle[:, 0],
                         root_xz[:, 1] + off[:, 2] - leg.ankle[:, 2])
        y_max = leg.ankle[:, 1] + np.sqrt(np.maximum(body.d_max**2 - horiz**2, 0.0)) - off[:, 1]
        y = y - leg.reach * _smooth_relu(y - y_max, 0.005)
    return y


def _within_reach(body: _Body, side: str, root: np.ndarray, pelvis_q: np.ndarray,
                  ankle: np.ndarray, margin: np.ndarray) -> np.ndarray:
    """Pull a swinging foot's target softly inside the leg's reach.

    The hip–ankle distance d is mapped through ``d1 + m tanh((d − d1)/m)`` above
    ``d1 = d_max − m`` (identity below, C¹, never beyond d_max); ``margin`` m (T,) may shrink
    to 0, where the map becomes ``min(d, d_max)``.
    """
    hip = root + qt.rotate(pelvis_q, body.leg[side]["hip_offset"])
    a = ankle - hip
    d = np.linalg.norm(a, axis=-1)
    m = np.maximum(margin, 1e-9)
    d1 = body.d_max - m
    d_new = np.where(d > d1, d1 + m * np.tanh((d - d1) / m), d)
    return hip + a * (d_new / np.maximum(d, 1e-12))[:, None]


def _solve_leg(body: _Body, side: str, root: np.ndarray, pelvis_q: np.ndarray,
               leg: _LegTarget) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two-bone IK: relative orientations of thigh, shank (a hinge) and foot.

    With a = ankle − hip, d = |a|: knee flexion from ``d² = L1² + L2² + 2 L1 L2 cos δ cos φ``
    (:meth:`_Body.leg_span`), the shank ``rot(ĥ, φ) · Z · Q_rest`` in the thigh frame; the
    thigh turns the leg vector ``ℓ = L1 v̂_thigh + L2 ŵ_shank`` (its own frame) onto a and
    the hinge axis ĥ (made ⟂ ℓ) onto the knee-plane reference (made ⟂ a).
    """
    g = body.leg[side]
    L1, L2 = g["L1"], g["L2"]
    hip = root + qt.rotate(pelvis_q, g["hip_offset"])
    a = leg.ankle - hip
    d = np.linalg.norm(a, axis=-1)
    d = np.clip(d, abs(L1 - L2) + 1e-6, L1 + L2)
    ah = a / np.linalg.norm(a, axis=-1, keepdims=True)
    delta = body.knee_lateral + body.knee_laxity * leg.weight
    cos_knee = np.clip((d * d - L1 * L1 - L2 * L2) / (2.0 * L1 * L2 * np.cos(delta)),
                       np.cos(150 * _DEG), 1.0)
    knee = np.arccos(cos_knee)
    hl, vl = g["h_local"], g["v_thigh"]
    knee_q = qt.multiply(_axis_rot(hl, knee), body.knee_zero(side, delta))
    ell = L1 * vl + L2 * qt.rotate(knee_q, g["v_shank"])
    ell /= np.linalg.norm(ell, axis=-1, keepdims=True)
    h_ell = hl - np.sum(hl * ell, axis=-1, keepdims=True) * ell
    h_ell /= np.linalg.norm(h_ell, axis=-1, keepdims=True)
    h = leg.ref - np.sum(leg.ref * ah, axis=-1, keepdims=True) * ah
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    # thigh frame: local (ℓ̂, ĥ⊥, ℓ̂ × ĥ⊥) goes to world (â, h, â × h)
    local_basis = np.stack([ell, h_ell, np.cross(ell, h_ell)], axis=-1)  # columns
    world_basis = np.stack([ah, h, np.cross(ah, h)], axis=-1)
    thigh = qt.make_continuous(qt.from_matrix(world_basis @ np.swapaxes(local_basis, -1, -2)))
    shank = qt.multiply(thigh, knee_q)
    foot_local = qt.make_continuous(qt.multiply(qt.conjugate(shank), leg.foot))
    thigh_local = qt.multiply(qt.conjugate(pelvis_q), thigh)
    return thigh_local, knee_q, foot_local


# ---------------------------------------------------------------------------- upper body
@dataclass
class _Upper:
    """Upper-body angle curves (radians), each (T,): spine/neck and per-side arms."""

    chest: np.ndarray  # (T, 3) flex forward, lateral bend (to the left), axial twist (to the left)
    head: np.ndarray  # (T, 3)
    arm_dir: dict[str, np.ndarray]  # (T, 3) upper-arm direction in the chest frame
    arm_twist: dict[str, np.ndarray]  # (T,) humeral axial rotation (external +)
    elbow: dict[str, np.ndarray]  # (T,) elbow flexion
    pronation: dict[str, np.ndarray]  # (T,) forearm pronation (+) / supination (−)


def _spine_q(angles: np.ndarray) -> np.ndarray:
    """Spine/neck relative rotation: twist about up, then forward flexion, then lateral bend."""
    return _mul(_ry(angles[:, 2]), _rx(angles[:, 0]), _rz(-angles[:, 1]))


def _arm_direction(side: str, elevation: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """Upper-arm direction in the chest frame: elevation from hanging down, in a plane at
    ``plane`` from the front (0) towards the side (90°)."""
    out = _SIDE_SIGN[side]
    e, p = elevation, plane
    return np.stack(
        [np.sin(e) * np.sin(p) * out, -np.cos(e), np.sin(e) * np.cos(p)], axis=-1
    )


def _neutral_upper(n: int) -> _Upper:
    z = np.zeros(n)
    return _Upper(
        chest=np.zeros((n, 3)),
        head=np.zeros((n, 3)),
        arm_dir={s: _arm_direction(s, z + 5 * _DEG, z + 90 * _DEG) for s in _SIDES},
        arm_twist={s: z.copy() for s in _SIDES},
        elbow={s: z + 10 * _DEG for s in _SIDES},
        pronation={s: z + 20 * _DEG for s in _SIDES},
    )


def _assemble(body: _Body, pelvis_q: np.ndarray, root: np.ndarray, legs: dict[str, _LegTarget],
              upper: _Upper, end_xz: np.ndarray, end_yaw: float,
              free: dict[str, tuple[int, int, np.ndarray]] | None = None) -> _Piece:
    """Solve the legs, add the upper body, and return the piece's relative orientations.

    ``free[side] = (i0, i1, (T, 5) angles)`` lets a leg leave IK on frames i0..i1: its hip,
    knee and ankle are the IK solution at i0 composed with the given deltas (hip flexion,
    abduction, axial rotation; knee flexion; ankle dorsiflexion), so it is continuous.
    """
    sk = body.sk
    n = len(root)
    local = np.empty((n, len(sk), 4))
    local[:, body.idx["pelvis"]] = pelvis_q
    for side in _SIDES:
        g = body.leg[side]
        thigh, knee, foot = _solve_leg(body, side, root, pelvis_q, legs[side])
        if free and side in free:
            i0, i1, ang = free[side]
            sl = slice(i0, i1 + 1)
            ab = _SIDE_SIGN[side]
            delta = _mul(_rx(-ang[sl, 0]), _rz(ab * ang[sl, 1]))
            thigh[sl] = qt.multiply(delta, thigh[i0])
            thigh[sl] = qt.multiply(thigh[sl], _axis_rot(g["v_thigh"], ab * ang[sl, 2]))
            phi0 = qt.twist_angle(qt.multiply(knee[i0], qt.conjugate(g["knee_zero"])),
                                  g["h_local"])
            knee[sl] = qt.multiply(_axis_rot(g["h_local"], phi0 + ang[sl, 3]), g["knee_zero"])
            foot[sl] = qt.multiply(_rx(-ang[sl, 4]), foot[i0])
        local[:, body.idx[g["thigh"]]] = thigh
        local[:, body.idx[g["shank"]]] = knee
        local[:, body.idx[g["foot"]]] = foot
    local[:, body.idx["chest"]] = _spine_q(upper.chest)
    local[:, body.idx["head"]] = _spine_q(upper.head)
    for side in _SIDES:
        ua, fa = f"{side}_upper_arm", f"{side}_lower_arm"
        d0 = sk.rest_direction(ua)
        v_ua = sk.bone_axes[body.idx[ua]]
        swing = qt.between_vectors(d0, upper.arm_dir[side] /
                                   np.linalg.norm(upper.arm_dir[side], axis=-1, keepdims=True))
        # external rotation of the humerus: about the bone axis, sign mirrored per side
        twist = _axis_rot(v_ua, -_SIDE_SIGN[side] * upper.arm_twist[side])
        local[:, body.idx[ua]] = _mul(swing, sk.rest_relative(ua), twist)
        _d0, h, _n = sk.hinge_frame(fa)
        v_fa = sk.bone_axes[body.idx[fa]]
        tau = _PRONATION_SIGN[side] * upper.pronation[side]
        local[:, body.idx[fa]] = _mul(_axis_rot(h, upper.elbow[side]), sk.rest_relative(fa),
                                      _axis_rot(v_fa, tau))
    local = qt.make_continuous(qt.normalize(local))
    grounded = np.stack([legs[s].grounded for s in _SIDES], axis=-1)
    weight = np.stack([legs[s].weight for s in _SIDES], axis=-1)
    return _Piece(local, root, grounded, weight, np.asarray(end_xz, float), float(end_yaw))


# ============================================================================ walking
def _gait_piece(body: _Body, fps: float, duration: float, speed: float,
                heading: Callable[[np.ndarray], np.ndarray], cadence: float,
                style: dict[str, float], ramp: float = 1.2, hold: float = 0.9,
                lift_scale: float = 1.0) -> _Piece:
    """Walking (or stepping on the spot, with a small ``speed``) along a turning heading.

    ``cadence`` is strides (gait cycles) per second.  The gait's amplitude a(t) rises from 0
    (neutral stance) over ``ramp`` seconds after ``hold`` seconds and falls back at the end,
    so the piece starts and ends in the neutral stance.  The gait cycle of the right leg
    (phase c ∈ [0, 1), heel strike at 0): stance 0–0.6 with double support 0–0.1 and
    0.5–0.6, swing 0.6–1.0; the left leg is half a cycle later.
    """
    n = max(int(round(duration * fps)), 2)
    t = np.arange(n) / fps
    D = t[-1]
    a = _smooth((t - hold) / ramp) * _smooth((D - hold - t) / ramp)
    h = heading(t)
    fwd = np.stack([np.sin(h), np.zeros(n), np.cos(h)], axis=-1)
    left = np.stack([np.cos(h), np.zeros(n), -np.sin(h)], axis=-1)
    vel = (a * speed)[:, None] * fwd
    path = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (vel[1:] + vel[:-1]), 0) / fps])
    c = cadence * t
    two_pi_c = 2.0 * np.pi * c

    # pelvis: rotation (leading hip forward), obliquity (swing side drops), tilt, sway
    yaw = h + a * style["pelvis_rot"] * np.cos(two_pi_c)
    obl = -a * style["pelvis_obl"] * np.sin(two_pi_c - 0.6)
    tilt = a * (style["pelvis_tilt"] + 1.5 * _DEG * np.cos(2 * two_pi_c - 0.8))
    pelvis_q = _mul(_ry(yaw), _rx(tilt), _rz(obl))
    sway = -a * style["sway"] * np.sin(two_pi_c - 0.5)
    root_xz = (path + sway[:, None] * left)[:, [0, 2]]

    legs: dict[str, _LegTarget] = {}
    heights = {}
    moving = {}
    swing_amp: dict[str, np.ndarray] = {}
    u1, u2 = 0.12, 0.58  # heel rocker ends, heel-off starts (fractions of stance)
    p_hs, p_to = -style["heel_strike_pitch"], style["toe_off_pitch"]
    for side, phase_off in (("right", 0.0), ("left", 0.5)):
        g = body.leg[side]
        ck = c - phase_off
        nk = np.floor(ck).astype(int)
        u = ck - nk
        stance = u < 0.6
        us = np.clip(u / 0.6, 0.0, 1.0)
        s = np.clip((u - 0.6) / 0.4, 0.0, 1.0)
        # footholds, one per stride, laid along the path at mid-stance
        steps = np.arange(nk.min() - 1, nk.max() + 2)
        tm = np.clip((steps + phase_off + style["midstance"]) / cadence, 0.0, D)
        pm = np.stack([np.interp(tm, t, path[:, i]) for i in (0, 2)], axis=-1)
        hm = np.interp(tm, t, h)
        am = np.interp(tm, t, a)
        half_width = body.hip_width + am * (style["step_half_width"] - body.hip_width)
        lm = np.stack([np.cos(hm), -np.sin(hm)], axis=-1)
        foot_xz = pm + (_SIDE_SIGN[side] * half_width)[:, None] * lm
        foot_yaw = hm + _SIDE_SIGN[side] * style["toe_out"] * am
        ankle_flat = np.stack([foot_xz[:, 0], np.full(len(steps), body.ankle_height),
                               foot_xz[:, 1]], axis=-1)
        yaw_q = _ry(foot_yaw)
        heel_w = ankle_flat + qt.rotate(yaw_q, g["heel"])
        toe_w = ankle_flat + qt.rotate(yaw_q, g["toe"])
        j = nk - steps[0]
        # foot pitch (+ toe down): heel rocker, flat, heel-off, swing (C¹ at every phase)
        pitch = np.where(
            stance,
            np.where(us < u1, p_hs * (1 - _smooth(us / u1)),
                     np.where(us < u2, 0.0, p_to * _smooth((us - u2) / (1 - u2)) ** 1.6)),
            p_to + (p_hs - p_to) * _smooth(s),
        ) * a
        yaw_f = np.where(stance, foot_yaw[j],
                         foot_yaw[j] + (foot_yaw[np.minimum(j + 1, len(steps) - 1)]
                                        - foot_yaw[j]) * _smooth(s))
        foot_q = _mul(_ry(yaw_f), _rx(pitch), g["rest_foot"])
        # stance: roll about the contact point that is down (heel if toe up, toe if toe down)
        heel_l, toe_l = g["heel_local"], g["toe_local"]
        on_heel = (pitch < 0)[:, None]
        pivot_w = np.where(on_heel, heel_w[j], toe_w[j])
        pivot_l = np.where(on_heel, heel_l, toe_l)
        ankle_st = pivot_w - qt.rotate(foot_q, pivot_l)
        # swing: a reference point moving from this toe to the next heel, lifted
        jn = np.minimum(j + 1, len(steps) - 1)
        # the same progress for the point and for which foot point it is, so a foot whose
        # two footholds coincide stays put
        # the foot is forward over its foothold by 85 % of the swing (horizontal progress
        # prog_h) and then comes down while the hip passes on: the knee extends in terminal
        # swing, as in real gait
        prog = _smooth(s ** style["swing_warp"])[:, None]
        prog_h = _smooth(s / 0.85)[:, None]
        ref_l = toe_l + (heel_l - toe_l) * prog_h
        point = toe_w[j] + (heel_w[jn] - toe_w[j]) * prog_h
        point[:, 1] = (toe_w[j] + (heel_w[jn] - toe_w[j]) * prog)[:, 1]
        # the lift belongs to the step (a foot that moves at all leaves the floor)
        a_step = np.maximum(am[j], am[jn])
        lift = a_step * lift_scale * style["lift"] * np.sin(np.pi * s ** 0.75) ** 2
        point = point + lift[:, None] * np.array([0.0, 1.0, 0.0])
        ankle_sw = point - qt.rotate(foot_q, ref_l)
        ankle = np.where(stance[:, None], ankle_st, ankle_sw)
        # weight carried: ramps over the double-support parts of stance
        ds = 1.0 / 6.0
        weight = np.where(stance, _smooth(us / ds) * (1 - _smooth((us - 1 + ds) / ds)), 0.0)
        # a foot that does not move this step (standing, a = 0) counts as supporting
        still = ~stance & (a_step == 0.0)
        reach = np.where(stance | still, 1.0,
                         1.0 - _smooth(s / 0.25) + _smooth((s - 0.55) / 0.45))
        ref = qt.rotate(pelvis_q, np.array([1.0, 0.0, 0.0])) + qt.rotate(
            foot_q, qt.rotate(qt.conjugate(g["rest_foot"]), np.array([1.0, 0.0, 0.0])))
        ref = ref / np.linalg.norm(ref, axis=-1, keepdims=True)
        legs[side] = _LegTarget(ankle, foot_q, ref, stance | still, reach, weight)
        moving[side] = ~(stance | still)
        swing_amp[side] = np.where(moving[side], a_step, 0.0)
        # pelvis height this leg would give at its desired stance knee flexion
        # loading-response flexion, then the pre-swing flexion that goes with heel rise
        # standing (a = 0) the neutral knee, walking the subject's straighter stance knee
        knee_d = style["knee_stance"] + (1.0 - a) * (body.knee_neutral - style["knee_stance"])
        knee_d = knee_d + a * (
            style["knee_loading"] * np.sin(np.pi * np.clip(us / 0.4, 0, 1)) ** 2
            + style["knee_preswing"] * _smooth((us - style["preswing_start"])
                                               / (1.0 - style["preswing_start"])))
        off = qt.rotate(pelvis_q, g["hip_offset"])
        horiz2 = ((root_xz[:, 0] + off[:, 0] - ankle[:, 0]) ** 2
                  + (root_xz[:, 1] + off[:, 2] - ankle[:, 2]) ** 2)
        span = body.leg_span(knee_d)
        heights[side] = ankle[:, 1] + np.sqrt(np.maximum(span**2 - horiz2, 1e-6)) - off[:, 1]
    wr, wl = legs["right"].weight, legs["left"].weight
    wsum = np.maximum(wr + wl, 1e-9)
    design_y = (wr * heights["right"] + wl * heights["left"]) / wsum
    # the two legs' heights differ a little where the weight passes from one to the other:
    # smooth the design over ≈ 0.1 s (the reach limits below keep the feet exact)
    design_y = _gaussian_smooth(design_y, 0.05 * fps)
    # standing still (a = 0) the design is exactly the neutral height
    y = _pelvis_heights(body, root_xz, pelvis_q, legs, design_y)
    root = np.stack([root_xz[:, 0], y, root_xz[:, 1]], axis=-1)
    for side, phase_off in (("right", 0.0), ("left", 0.5)):
        # a swinging foot trails inside the leg's reach; by heel strike (margin → 0) the
        # pelvis height already makes the foothold reachable, so the target is unchanged
        u = (c - phase_off) % 1.0
        s = np.clip((u - 0.6) / 0.4, 0.0, 1.0)
        margin = np.where(moving[side], 0.02 * (1.0 - _smooth((s - 0.6) / 0.4)), 0.0)
        leg = legs[side]
        leg.ankle = np.where(moving[side][:, None],
                             _within_reach(body, side, root, pelvis_q, leg.ankle, margin),
                             leg.ankle)
        # swing knee: the hip–ankle distance is drawn towards the leg span of a swing
        # flexion profile φ_sw(s) = φ_peak exp(−((s − 0.3)/0.32)²) (peak at s = 0.3, i.e.
        # 72 % of the cycle; 30° by s ≈ 0.57, near straight for heel strike), with a weight
        # that is zero, with zero slope, at toe-off and heel strike (footholds kept); the leg
        # is only ever shortened (drawing the foot towards the hip lifts it) ...
        b = swing_amp[side] * _smooth(s / 0.1) * (1.0 - _smooth((s - 0.55) / 0.3))
        phi_sw = style["knee_swing_peak"] * np.exp(-(((s - 0.3) / 0.28) ** 2))
        hip = root + qt.rotate(pelvis_q, body.leg[side]["hip_offset"])
        v = leg.ankle - hip
        d = np.linalg.norm(v, axis=-1)
        d_new = d + b * np.minimum(body.leg_span(phi_sw) - d, 0.0)  # only ever shorter
        ankle = hip + v * (d_new / np.maximum(d, 1e-12))[:, None]
        # ... and the foot's lowest point kept 1.5 cm above the floor (raising the ankle)
        low = np.minimum(qt.rotate(leg.foot, body.leg[side]["heel_local"])[:, 1],
                         qt.rotate(leg.foot, body.leg[side]["toe_local"])[:, 1])
        short = 0.015 - (ankle[:, 1] + low)
        ankle[:, 1] += b * _smooth_relu(short, 0.01)
        leg.ankle = np.where(moving[side][:, None], ankle, leg.ankle)

    up = _neutral_upper(n)
    osc = np.cos(two_pi_c)
    up.chest[:, 0] = a * style["lean"]
    up.chest[:, 1] = a * 1.5 * _DEG * np.sin(two_pi_c - 0.6)
    up.chest[:, 2] = -a * style["thorax_rot"] * osc
    up.head[:, 2] = a * (style["thorax_rot"] - style["pelvis_rot"]) * osc
    up.head[:, 0] = -a * style["lean"] + a * 1.5 * _DEG * np.cos(2 * two_pi_c)
    lag = 0.3
    for side in _SIDES:
        # each arm swings forward with the opposite leg: right arm forward at c = 0.5
        sgn = 1.0 if side == "right" else -1.0
        swing = -sgn * np.cos(two_pi_c - lag)  # +1 forward extreme, −1 back
        theta = a * (style["arm_mid"] + style["arm_amp"] * swing)
        abd = 5 * _DEG + a * 4 * _DEG
        down = np.array([0.0, -1.0, 0.0])
        w = qt.rotate(_mul(_rx(-theta), _rz(_SIDE_SIGN[side] * abd)), down)
        up.arm_dir[side] = w
        up.arm_twist[side] = a * 4 * _DEG * swing
        up.elbow[side] = 10 * _DEG + a * (style["elbow_mid"] - 10 * _DEG
                                          + style["elbow_amp"] * swing)
        up.pronation[side] = 20 * _DEG + a * (style["pron_mid"] - 20 * _DEG
                                              + style["pron_amp"] * swing)
    return _assemble(body, pelvis_q, root, legs, up, path[-1, [0, 2]], float(h[-1]))


def _gait_style(rng: np.random.Generator) -> dict[str, float]:
    """Per-subject gait parameters (radians / metres), drawn around typical adult values."""
    u = rng.uniform
    return {
        "midstance": u(0.19, 0.22),
        "pelvis_rot": u(4, 6) * _DEG,
        "pelvis_obl": u(3, 5) * _DEG,
        "pelvis_tilt": u(1, 3) * _DEG,
        "sway": u(0.015, 0.025),
        "step_half_width": u(0.05, 0.07),
        "toe_out": u(4, 8) * _DEG,
        "heel_strike_pitch": u(15, 19) * _DEG,
        "toe_off_pitch": u(39, 43) * _DEG,
        "swing_warp": u(1.2, 1.4),
        "lift": u(0.03, 0.04),
        "knee_stance": u(2.5, 4.0) * _DEG,
        "knee_loading": u(15, 18) * _DEG,
        "knee_preswing": u(20, 25) * _DEG,
        "preswing_start": u(0.72, 0.76),
        "knee_swing_peak": u(57, 62) * _DEG,
        "lean": u(2, 4) * _DEG,
        "thorax_rot": u(5, 8) * _DEG,
        "arm_mid": u(1, 4) * _DEG,
        "arm_amp": u(16, 20) * _DEG,
        "elbow_mid": u(25.5, 26) * _DEG,
        "elbow_amp": u(14.5, 15) * _DEG,
        "pron_mid": u(21, 24) * _DEG,
        "pron_amp": u(8, 10) * _DEG,
    }


def _walk_heading(rng: np.random.Generator, duration: float) -> Callable[[np.ndarray], np.ndarray]:
    """A slowly wandering heading: two low-frequency sinusoids (≈ ±40°), held at the ends."""
    amp = rng.uniform(25, 40, size=2) * _DEG
    period = rng.uniform(14, 26, size=2)
    phase = rng.uniform(0, 2 * np.pi, size=2)

    def heading(t: np.ndarray) -> np.ndarray:
        tt = np.clip(t, 1.5, max(duration - 1.5, 1.5))
        return sum(amp[i] * (np.sin(2 * np.pi * tt / period[i] + phase[i]) - np.sin(
            2 * np.pi * 1.5 / period[i] + phase[i])) for i in range(2))

    return heading


# ============================================================================ standing pieces
def _standing_piece(body: _Body, fps: float, duration: float, *,
                    pelvis: Sequence[tuple[float, Sequence[float]]] = ((0.0, (0,) * 6),),
                    upper: Callable[[np.ndarray, _Upper], None] | None = None,
                    free: dict[str, tuple[float, float, Sequence]] | None = None,
                    steps: dict[str, Sequence[tuple[float, float, float, float]]] | None = None,
                    pitch: dict[str, Sequence[tuple[float, float]]] | None = None,
                    turn: dict[str, Sequence[tuple[float, float]]] | None = None,
                    flight: tuple[float, float] | None = None,
                    weight: Sequence[tuple[float, float]] = ((0.0, 0.5),)) -> _Piece:
    """Standing motion on fixed footholds (range-of-motion pieces, lunge, jump).

    ``pelvis`` key frames ``(t, (forward, left, dy, yaw, tilt, obliquity))`` in metres/radians
    from the neutral stance; ``free[side] = (t0, t1, keys)`` lifts a leg off IK with angle key
    frames ``(t, (hip flex, abduction, axial, knee, dorsiflexion))`` (zero at t0 and t1);
    ``steps[side]`` moves a foot ``(t0, t1, Δforward, Δleft)`` to a new foothold (foot level,
    lifted); ``pitch[side]`` key frames roll a grounded foot on its toe (+) or heel (−);
    ``turn[side]`` key frames turn it about the vertical through that toe or heel (a pivot;
    change it only while the foot is rolled, so a flat foot never slides);
    ``flight = (t0, t1)``: both feet leave the floor, carried by the pelvis; ``weight`` key
    frames give the right foot's share of the weight.
    """
    n = max(int(round(duration * fps)), 2)
    t = np.arange(n) / fps
    pv = _track(t, pelvis)
    pelvis_q = _mul(_ry(pv[:, 3]), _rx(pv[:, 4]), _rz(pv[:, 5]))
    root_xz = np.stack([pv[:, 1], pv[:, 0]], axis=-1)
    design_y = body.pelvis_height + pv[:, 2]
    neutral = body.neutral_feet()
    wr = _track(t, weight)[:, 0]
    legs = {}
    for side in _SIDES:
        g = body.leg[side]
        ankle = np.repeat(neutral[side][None], n, axis=0)
        grounded = np.ones(n, dtype=bool)
        reach = np.ones(n)
        for t0, t1, dfw, dlt in (steps or {}).get(side, ()):
            s = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
            move = np.array([dlt, 0.0, dfw])
            ankle = ankle + _smooth(s)[:, None] * move
            ankle[:, 1] += 0.06 * np.sin(np.pi * s) ** 2
            inside = (t > t0) & (t < t1)
            grounded &= ~inside
            # the reach of a stepping foot limits the pelvis again as it comes down
            reach = np.where(inside, 1.0 - _smooth(s / 0.3) + _smooth((s - 0.5) / 0.5), reach)
        p = _track(t, pitch.get(side, ((0.0, 0.0),)))[:, 0] if pitch else np.zeros(n)
        yaw = _track(t, turn.get(side, ((0.0, 0.0),)))[:, 0] if turn else np.zeros(n)
        foot_q = _mul(_ry(yaw), _rx(p), g["rest_foot"])
        # roll on the toe (p > 0) or heel (p < 0) of the current foothold, and pivot there
        piv_l = np.where((p < 0)[:, None], g["heel_local"], g["toe_local"])
        ankle = ankle + qt.rotate(g["rest_foot"], piv_l) - qt.rotate(foot_q, piv_l)
        if flight is not None:
            f0, f1 = flight
            air = (t > f0) & (t < f1)
            grounded &= ~air
            reach = np.where(air, 0.0, reach)
        legs[side] = _LegTarget(ankle, foot_q, np.zeros((n, 3)), grounded, reach,
                                wr if side == "right" else 1.0 - wr)
        ref = qt.rotate(pelvis_q, np.array([1.0, 0.0, 0.0]))
        legs[side].ref = ref
    if flight is not None:
        f0, f1 = flight
        air = (t > f0) & (t < f1)
        y_to = np.interp(f0, t, design_y)
        for side in _SIDES:
            legs[side].ankle[air, 1] += design_y[air] - y_to
    free_frames = {}
    for side, (t0, t1, keys) in (free or {}).items():
        # i0: the last frame at or before t0 (where the deltas are still exactly zero)
        i0 = max(int(np.searchsorted(t, t0, side="right")) - 1, 0)
        i1 = min(int(np.searchsorted(t, t1)), n - 1)
        ang = _track(t, keys)
        free_frames[side] = (i0, i1, ang)
        legs[side].grounded[i0 + 1:i1] = False
        legs[side].reach[i0 + 1:i1] = 0.0
    y = _pelvis_heights(body, root_xz, pelvis_q, legs, design_y)
    root = np.stack([root_xz[:, 0], y, root_xz[:, 1]], axis=-1)
    up = _neutral_upper(n)
    if upper is not None:
        upper(t, up)
    for side in _SIDES:  # a foot in the air carries no weight
        legs[side].weight = np.where(legs[side].grounded, legs[side].weight, 0.0)
    return _assemble(body, pelvis_q, root, legs, up, np.zeros(2), 0.0, free_frames)


def _rom_pieces(body: _Body, fps: float, k: float) -> list[_Piece]:
    """The paper's range-of-motion sequences (Figs. 4–8), time scaled by ``k``."""
    D = _DEG
    pieces = []
    # -- knee bends, each leg (Fig. 1, 7): shift weight, lift, bend the knee twice, put down
    for side, other in (("right", "left"), ("left", "right")):
        shift = 0.045 * _SIDE_SIGN[other]
        T = 9.0 * k
        pel = [(0.0, (0, 0, 0, 0, 0, 0)), (1.0 * k, (0, shift, -0.006, 0, 0, 0)),
               (T - 1.0 * k, (0, shift, -0.006, 0, 0, 0)), (T, (0, 0, 0, 0, 0, 0))]
        t0, t1 = 1.2 * k, T - 1.2 * k
        keys = [(t0, (0, 0, 0, 0, 0)), (t0 + 0.8 * k, (20 * D, 0, 0, 40 * D, 20 * D)),
                (t0 + 1.8 * k, (8 * D, 0, 0, 105 * D, -10 * D)),
                (t0 + 2.8 * k, (10 * D, 0, 0, 50 * D, 0)),
                (t0 + 3.8 * k, (8 * D, 0, 0, 115 * D, -10 * D)),
                (t1 - 0.8 * k, (20 * D, 0, 0, 40 * D, 20 * D)), (t1, (0, 0, 0, 0, 0))]
        wr = 0.0 if side == "right" else 1.0
        pieces.append(_standing_piece(
            body, fps, T, pelvis=pel, free={side: (t0, t1, keys)},
            weight=[(0.0, 0.5), (1.0 * k, wr), (T - 1.0 * k, wr), (T, 0.5)]))

    # -- elbow bends from T-pose with supination (Fig. 6)
    def elbows(t: np.ndarray, up: _Upper) -> None:
        for side in _SIDES:
            ang = _track(t, [(0.0, (5 * D, 90 * D, 0, 10 * D, 20 * D)),
                             (1.5 * k, (90 * D, 90 * D, 0, 5 * D, 0)),
                             (2.5 * k, (90 * D, 90 * D, 0, 140 * D, -60 * D)),
                             (3.5 * k, (90 * D, 90 * D, 0, 10 * D, 0)),
                             (4.5 * k, (90 * D, 90 * D, 60 * D, 135 * D, -70 * D)),
                             (5.5 * k, (90 * D, 90 * D, 0, 5 * D, 0)),
                             (7.0 * k, (5 * D, 90 * D, 0, 10 * D, 20 * D))])
            up.arm_dir[side] = _arm_direction(side, ang[:, 0], ang[:, 1])
            up.arm_twist[side] = ang[:, 2]
            up.elbow[side] = ang[:, 3]
            up.pronation[side] = ang[:, 4]

    pieces.append(_standing_piece(body, fps, 7.0 * k, upper=elbows))
    # -- lunge (Fig. 7): right foot forward, sink, rise, step back
    T = 8.0 * k
    pieces.append(_standing_piece(
        body, fps, T,
        pelvis=[(0.0, (0, 0, 0, 0, 0, 0)), (0.6 * k, (-0.03, 0.03, -0.01, 0, 0, 0)),
                (1.8 * k, (0.30, 0.0, -0.10, 0, 0, 0)), (3.3 * k, (0.32, 0.0, -0.40, 0, 0, 0)),
                (4.3 * k, (0.32, 0.0, -0.40, 0, 0, 0)), (5.8 * k, (0.30, 0.0, -0.10, 0, 0, 0)),
                (7.2 * k, (-0.03, 0.03, -0.01, 0, 0, 0)), (T, (0, 0, 0, 0, 0, 0))],
        steps={"right": [(0.7 * k, 1.7 * k, 0.70, 0.0), (6.0 * k, 7.1 * k, -0.70, 0.0)]},
        pitch={"left": [(1.7 * k, 0.0), (3.3 * k, 40 * D), (4.3 * k, 40 * D), (5.9 * k, 0.0)]},
        weight=[(0.0, 0.5), (0.6 * k, 0.0), (1.8 * k, 0.7), (5.8 * k, 0.7), (7.1 * k, 0.0),
                (T, 0.5)]))
    # -- upper leg forward then lateral (Figs. 5, 8), each leg
    for side, other in (("right", "left"), ("left", "right")):
        shift = 0.045 * _SIDE_SIGN[other]
        T = 8.0 * k
        pel = [(0.0, (0, 0, 0, 0, 0, 0)), (1.0 * k, (0, shift, -0.006, 0, 0, 0)),
               (T - 1.0 * k, (0, shift, -0.006, 0, 0, 0)), (T, (0, 0, 0, 0, 0, 0))]
        t0, t1 = 1.2 * k, T - 1.2 * k
        keys = [(t0, (0, 0, 0, 0, 0)), (t0 + 0.6 * k, (20 * D, 0, 0, 40 * D, 20 * D)),
                (t0 + 1.6 * k, (55 * D, 0, 0, 10 * D, 0)),
                (t0 + 2.4 * k, (20 * D, 0, 0, 40 * D, 20 * D)),
                (t0 + 3.2 * k, (5 * D, 40 * D, 0, 10 * D, 5 * D)),
                (t1 - 0.6 * k, (20 * D, 5 * D, 0, 40 * D, 20 * D)), (t1, (0, 0, 0, 0, 0))]
        wr = 0.0 if side == "right" else 1.0
        pieces.append(_standing_piece(
            body, fps, T, pelvis=pel, free={side: (t0, t1, keys)},
            weight=[(0.0, 0.5), (1.0 * k, wr), (T - 1.0 * k, wr), (T, 0.5)]))

    # -- upper arm forward rotation (Fig. 4), each arm: raise forward to 160° and lower, then
    # a forward circle (a cone about a forward axis 55° up, never near the pole where the
    # shortest-arc swing would spin the arm about itself)
    def circles(t: np.ndarray, up: _Upper) -> None:
        n = len(t)
        for i, side in enumerate(_SIDES):
            t0 = i * 4.6 * k
            key = _track(t, [(t0, (5 * D, 90 * D)), (t0 + 0.3 * k, (8 * D, 15 * D)),
                             (t0 + 1.2 * k, (160 * D, 15 * D)), (t0 + 2.0 * k, (5 * D, 15 * D)),
                             (t0 + 4.0 * k, (5 * D, 15 * D)), (t0 + 4.4 * k, (5 * D, 90 * D))])
            w = _arm_direction(side, key[:, 0], key[:, 1])
            th = 2 * np.pi * _smooth((t - t0 - 2.0 * k) / (2.0 * k))
            ax = _arm_direction(side, np.full(n, 55 * D), np.full(n, 15 * D))
            e1 = _arm_direction(side, np.full(n, 5 * D), np.full(n, 15 * D))
            e1 = e1 - np.sum(e1 * ax, -1, keepdims=True) * ax
            e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
            e2 = -_SIDE_SIGN[side] * np.cross(ax, e1)
            w_circle = (np.cos(50 * D) * ax
                        + np.sin(50 * D) * (np.cos(th)[:, None] * e1 + np.sin(th)[:, None] * e2))
            on = ((t > t0 + 2.0 * k) & (t < t0 + 4.0 * k))[:, None]
            w = np.where(on, w_circle, w)
            up.arm_dir[side] = np.where((t < t0)[:, None], up.arm_dir[side], w)
            up.elbow[side] = _track(t, [(t0, 10 * D), (t0 + 0.5 * k, 5 * D),
                                        (t0 + 4.0 * k, 5 * D), (t0 + 4.4 * k, 10 * D)])[:, 0]

    pieces.append(_standing_piece(body, fps, 9.2 * k, upper=circles))
    return pieces


def _jump_piece(body: _Body, fps: float) -> _Piece:
    """Counter-movement jump on the spot: crouch, push off on the toes, fly, land, recover."""
    D = _DEG
    v0 = 1.4  # take-off speed, m/s → about 0.29 s of flight
    t_to = 1.6
    t_fl = 2 * v0 / GRAVITY
    t_ld = t_to + t_fl
    T = t_ld + 1.8
    n = int(round(T * fps))
    t = np.arange(n) / fps
    y_to = 0.03
    # before take-off: crouch then a push whose end speed matches v0 (cubic Hermite)
    keys = [(0.0, 0.0), (0.9, -0.16)]
    dy = _track(t, keys)[:, 0]
    push = (t >= 0.9) & (t <= t_to)
    s = (t[push] - 0.9) / (t_to - 0.9)
    span = t_to - 0.9
    h00, h01, h11 = 2 * s**3 - 3 * s**2 + 1, -2 * s**3 + 3 * s**2, s**3 - s**2
    dy[push] = h00 * -0.16 + h01 * y_to + h11 * span * v0
    air = (t > t_to) & (t < t_ld)
    ta = t[air] - t_to
    dy[air] = y_to + v0 * ta - 0.5 * GRAVITY * ta**2
    land = t >= t_ld
    s = np.clip((t[land] - t_ld) / 0.9, 0, 1)
    # landing: absorb (Hermite from −v0 at y_to down to −0.12) then rise back to 0
    s1 = np.clip((t[land] - t_ld) / 0.35, 0, 1)
    first = t[land] - t_ld <= 0.35
    h00, h01, h10 = 2 * s1**3 - 3 * s1**2 + 1, -2 * s1**3 + 3 * s1**2, s1**3 - 2 * s1**2 + s1
    absorb = h00 * y_to + h01 * -0.12 + h10 * 0.35 * -v0
    rise = -0.12 + 0.12 * _smooth((t[land] - t_ld - 0.35) / 1.2)
    dy[land] = np.where(first, absorb, rise)
    del s
    pelvis_track = np.stack([np.zeros(n), np.zeros(n), dy, np.zeros(n),
                             _track(t, [(0.0, 0.0), (0.9, 12 * D), (t_to, 0.0),
                                        (t_ld + 0.3, 10 * D), (T, 0.0)])[:, 0], np.zeros(n)], 1)

    def arms(tt: np.ndarray, up: _Upper) -> None:
        for side in _SIDES:
            ang = _track(tt, [(0.0, (5 * D, 10 * D)), (0.9, (45 * D, 40 * D)),
                              (t_to, (100 * D, 60 * D)), (t_ld + 0.3, (30 * D, 30 * D)),
                              (T, (5 * D, 10 * D))])
            up.arm_dir[side] = _arm_direction(side, ang[:, 0], np.full(len(tt), 10 * D))
            up.elbow[side] = ang[:, 1]

    # the pelvis track is given per frame: feed it as dense key frames
    pel_keys = list(zip(t.tolist(), pelvis_track.tolist(), strict=True))
    toe = [(0.0, 0.0), (1.0, 0.0), (t_to, 35 * D), (t_ld, 20 * D), (t_ld + 0.15, 0.0)]
    return _standing_piece(body, fps, T, pelvis=pel_keys, upper=arms,
                           pitch={"right": toe, "left": toe}, flight=(t_to, t_ld + 1e-9))


def _acting_pieces(body: _Body, fps: float, rng: np.random.Generator, style: dict[str, float],
                   speed: float, cadence: float) -> tuple[list[_Piece], list[tuple[float, float,
                                                                               str, str]]]:
    """Turns, steps and pivots of an acting take, and the pivots' times.

    A few steps forward, a turn on the spot (≈ 180°), side steps to the right and back,
    walking backwards, a pivot on the right toe and one on the left heel (≈ 45° out and
    back), a kick, a crouch.  Returns the pieces and ``(t0, t1, side, point)`` of every
    pivot, seconds from the start of its piece list.
    """
    D = _DEG
    pieces: list[_Piece] = []
    pivots: list[tuple[float, float, str, str]] = []
    pieces.append(_gait_piece(body, fps, 5.0, speed, lambda t: 0.0 * t, cadence, style))
    turn = rng.choice([-1.0, 1.0]) * rng.uniform(160, 200) * D

    def on_spot(t: np.ndarray, total: float = turn) -> np.ndarray:
        return total * _smooth((t - 1.0) / 3.0)

    pieces.append(_gait_piece(body, fps, 5.0, 0.1, on_spot, 1.1, style, ramp=0.6,
                              lift_scale=0.6))
    # side steps: right foot out, left follows; then back (Δleft < 0 is to the right)
    w = 0.3
    pieces.append(_standing_piece(
        body, fps, 6.0,
        pelvis=[(0.0, (0, 0, 0, 0, 0, 0)), (0.9, (0, 0.04, -0.005, 0, 0, 0)),
                (1.8, (0, -w / 2 - 0.04, -0.01, 0, 0, 0)), (2.8, (0, -w / 2, -0.01, 0, 0, 0)),
                (3.5, (0, -w / 2 + 0.04, -0.005, 0, 0, 0)),
                (4.4, (0, -0.04, -0.01, 0, 0, 0)), (5.6, (0, 0, 0, 0, 0, 0))],
        steps={"right": [(1.0, 1.6, 0.0, -w), (3.6, 4.2, 0.0, w)],
               "left": [(2.0, 2.6, 0.0, -w), (4.6, 5.2, 0.0, w)]},
        weight=[(0.0, 0.5), (0.9, 0.0), (1.7, 1.0), (2.7, 1.0), (3.5, 0.0), (4.3, 1.0),
                (5.3, 1.0), (5.9, 0.5)]))
    # walking backwards: flat-footed short steps
    back = dict(style, heel_strike_pitch=3 * D, toe_off_pitch=8 * D, knee_swing_peak=45 * D)
    pieces.append(_gait_piece(body, fps, 5.0, -0.6, lambda t: 0.0 * t, cadence, back))
    # pivots: on the right toe (heel up), then on the left heel (toe up), out and back
    a_toe = rng.uniform(40, 50) * D
    a_heel = rng.uniform(35, 45) * D
    t_piece = sum(len(p.root) for p in pieces) / fps
    pivots += [(t_piece + 1.4, t_piece + 3.4, "right", "toe"),
               (t_piece + 5.2, t_piece + 7.2, "left", "heel")]
    pieces.append(_standing_piece(
        body, fps, 8.4,
        pelvis=[(0.0, (0, 0, 0, 0, 0, 0)), (0.8, (0, -0.03, -0.005, 0, 0, 0)),
                (2.4, (0, -0.03, -0.01, 0.4 * a_toe, 0, 0)), (3.4, (0, -0.03, -0.005, 0, 0, 0)),
                (4.4, (0, 0.03, -0.005, 0, 0, 0)),
                (6.2, (0, 0.03, -0.01, -0.4 * a_heel, 0, 0)), (7.2, (0, 0.03, -0.005, 0, 0, 0)),
                (8.2, (0, 0, 0, 0, 0, 0))],
        pitch={"right": [(0.8, 0.0), (1.4, 25 * D), (3.4, 25 * D), (4.0, 0.0)],
               "left": [(4.6, 0.0), (5.2, -20 * D), (7.2, -20 * D), (7.8, 0.0)]},
        turn={"right": [(1.4, 0.0), (2.4, a_toe), (3.4, 0.0)],
              "left": [(5.2, 0.0), (6.2, -a_heel), (7.2, 0.0)]},
        weight=[(0.0, 0.5), (0.8, 0.8), (3.6, 0.8), (4.4, 0.2), (7.4, 0.2), (8.4, 0.5)]))
    # a kick with the right leg (weight on the left)
    T, t0, t1 = 4.0, 1.0, 3.0
    kick = [(t0, (0, 0, 0, 0, 0)), (t0 + 0.4, (25 * D, 0, 0, 45 * D, 20 * D)),
            (t0 + 0.8, (50 * D, 0, 0, 70 * D, 15 * D)), (t0 + 1.1, (75 * D, 0, 0, 10 * D, 10 * D)),
            (t0 + 1.5, (40 * D, 0, 0, 60 * D, 15 * D)), (t1, (0, 0, 0, 0, 0))]
    pieces.append(_standing_piece(
        body, fps, T,
        pelvis=[(0.0, (0, 0, 0, 0, 0, 0)), (0.9, (0, 0.045, -0.006, 0, 0, 0)),
                (T - 0.9, (0, 0.045, -0.006, 0, 0, 0)), (T, (0, 0, 0, 0, 0, 0))],
        free={"right": (t0, t1, kick)}, weight=[(0.0, 0.5), (0.9, 0.0), (T - 0.9, 0.0), (T, 0.5)]))
    # a crouch: pelvis down and back, trunk leaning forward
    pieces.append(_standing_piece(
        body, fps, 5.0,
        pelvis=[(0.0, (0, 0, 0, 0, 0, 0)), (1.6, (-0.12, 0, -0.38, 0, 25 * D, 0)),
                (3.0, (-0.12, 0, -0.38, 0, 25 * D, 0)), (4.6, (0, 0, 0, 0, 0, 0))]))
    return pieces, pivots


# ============================================================================ composition
def _compose(pieces: Sequence[_Piece], body: _Body) -> tuple[np.ndarray, np.ndarray,
                                                               np.ndarray, np.ndarray]:
    """Place pieces one after the other (each starts where and how the last one ended)."""
    locals_, roots, grounded, weight = [], [], [], []
    yaw, origin = 0.0, np.zeros(2)
    pel = body.idx["pelvis"]
    for p in pieces:
        q = _ry(np.array(yaw))
        local = p.local.copy()
        local[:, pel] = qt.multiply(q, local[:, pel])
        root = qt.rotate(q, p.root)
        root[:, 0] += origin[0]
        root[:, 2] += origin[1]
        locals_.append(local)
        roots.append(root)
        grounded.append(p.grounded)
        weight.append(p.weight)
        end = qt.rotate(q, np.array([p.end_xz[0], 0.0, p.end_xz[1]]))
        origin = origin + end[[0, 2]]
        yaw += p.end_yaw
    local = qt.make_continuous(np.concatenate(locals_))
    return local, np.concatenate(roots), np.concatenate(grounded), np.concatenate(weight)


def _build_truth(motion: str, seconds: float, fps: float, rng: np.random.Generator,
                 body: _Body, info: dict[str, object], own_knee_zero: bool = True
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    n_target = max(int(round(seconds * fps)), 1)
    style = _gait_style(rng)
    cadence = rng.uniform(1.0, 1.05)
    speed = rng.uniform(1.22, 1.32)
    if motion in _OWN_KNEE_ZERO and own_knee_zero:
        body.set_knee_zero(rng.uniform(*KNEE_ZERO_OFFSET_DEG) * _DEG,
                           rng.uniform(*KNEE_LAXITY_DEG) * _DEG)
    seconds_f = n_target / fps + 1.0 / fps
    pieces: list[_Piece] = []
    if motion == "walk":
        dur = max(seconds_f, 2.0)
        pieces.append(_gait_piece(body, fps, dur, speed, _walk_heading(rng, dur), cadence,
                                  style))
    elif motion == "rom":
        k = float(np.clip(seconds_f / 58.2, 0.6, 1.0))  # 58.2 s: the pieces at k = 1
        total = 0.0
        while total < seconds_f:
            for p in _rom_pieces(body, fps, k):
                pieces.append(p)
                total += len(p.root) / fps
    elif motion == "mixed":
        k = float(np.clip(seconds_f / 90.0, 0.6, 1.0))
        rom = _rom_pieces(body, fps, k)
        turn = rng.choice([-1.0, 1.0]) * rng.uniform(80, 100) * _DEG

        def pivot(t: np.ndarray, total: float = turn) -> np.ndarray:
            return total * _smooth((t - 1.2) / 2.6)

        fixed = [rom[0], rom[2], _gait_piece(body, fps, 5.0, 0.12, pivot, 1.1, style,
                                             ramp=0.6, lift_scale=0.6),
                 rom[3], _jump_piece(body, fps), rom[1], rom[6]]
        fixed_s = sum(len(p.root) for p in fixed) / fps
        walk_s = max((seconds_f - fixed_s) / 2.0, 6.0)
        w1 = _gait_piece(body, fps, walk_s, speed, _walk_heading(rng, walk_s), cadence, style)
        w2 = _gait_piece(body, fps, walk_s, speed, _walk_heading(rng, walk_s), cadence, style)
        # knee bend, turn on the spot and jump come first so that a short capture has them
        knee_r, elbows, turn_p, lunge, jump, knee_l, arms = fixed
        pieces = [w1, knee_r, turn_p, jump, w2, lunge, elbows, knee_l, arms]
    elif motion == "acting":
        walk_s = 0.0
        while True:
            pieces, pivots = _acting_pieces(body, fps, rng, style, speed, cadence)
            if walk_s:  # fill a longer take with walking at the end
                pieces.append(_gait_piece(body, fps, walk_s, speed,
                                          _walk_heading(rng, walk_s), cadence, style))
            total = sum(len(p.root) for p in pieces) / fps
            if total >= seconds_f:
                break
            walk_s = max(seconds_f - total + 1.0, 6.0)
        info["pivots"] = [(int(round(a * fps)), int(round(b * fps)), side, point)
                          for a, b, side, point in pivots if b * fps < n_target]
    else:  # pragma: no cover - checked by synthesize
        raise ValueError(motion)
    local, root, grounded, weight = _compose(pieces, body)
    return (local[:n_target], root[:n_target], grounded[:n_target], weight[:n_target])


def _contacts(truth: Motion, joints: np.ndarray, body: _Body) -> dict[str, dict]:
    return {
        side: contact_points(truth.orientations, body.sk, joints, body.leg[side]["foot"])
        for side in _SIDES
    }


# ============================================================================ sensor errors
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


def _error_model(truth: Motion, rng: np.random.Generator,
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
    for side in _SIDES:
        for j in (f"{side}_lower_leg", f"{side}_lower_arm"):
            ang = segment_angles(local, sk, j)
            flex[j] = np.clip(ang.flexion, 0.0, None)
            pron[j] = ang.twist
    phys = np.empty_like(R)
    meas = np.empty_like(R)
    u = rng.uniform
    g_th, g_sh = u(*P["st_upper_leg"]), u(*P["st_lower_leg"])
    g_ua, e_ua = u(*P["st_upper_arm_gain"]), P["st_upper_arm_max"] * _DEG
    g_fa, lag = u(*P["st_lower_arm"]), u(*P["pronation_lag"])
    drift_common = _lowpass_noise(rng, (n,), fps, 0.03, P["drift_common"] * _DEG)
    for i, name in enumerate(sk.names):
        v = sk.bone_axes[i]
        part = name.split("_", 1)[1] if name in _LIMBS else "other"
        lo, hi = P["misalign_twist"][part]
        perp = rng.normal(size=3)
        perp -= np.dot(perp, v) * v
        if part == "other":  # torso, head, feet: a tilt of fixed size in a random direction
            perp *= u(*P["misalign_tilt"]) * _DEG / np.linalg.norm(perp)
        else:
            perp *= P["misalign_perp"] * _DEG
        about = rng.choice([-1.0, 1.0]) * u(lo, hi) * _DEG
        M = qt.exp(perp + about * v)
        wob = _lowpass_noise(rng, (n, 3), fps, 3.0, P["wobble"] * _DEG)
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
                    shank_swing = _axis_rot(np.cross(v, h_c), g_th * phi)
            elif part == "upper_arm":
                st = sign * e_ua * np.tanh(g_ua * phi**2 / e_ua)
            else:  # forearm: a wrist-mounted sensor misses part of the pronation
                st = -sign * g_fa * phi - lag * pron[name]
            st = st + _lowpass_noise(rng, (n,), fps, 1.5, P["st_noise"] * _DEG)
            wob = wob * (1.0 + 1.5 * phi)[:, None]
        body_q = _mul(R[:, i], _axis_rot(v, st), qt.exp(wob), M)
        if name in _LIMBS and shank_swing is not None:  # the shank's direction is off
            body_q = _mul(R[:, i], shank_swing, _axis_rot(v, st), qt.exp(wob), M)
        phys[:, i] = body_q
        drift = (drift_common + _lowpass_noise(rng, (n,), fps, 0.03, P["drift_each"] * _DEG)
                 + rng.normal(scale=P["drift_offset"] * _DEG))
        noise = (rng.normal(scale=P["noise_white"] * _DEG, size=(n, 3))
                 + _lowpass_noise(rng, (n, 3), fps, 2.0, P["noise_lowpass"] * _DEG))
        meas[:, i] = _mul(_ry(drift), body_q, qt.exp(noise))
    return qt.make_continuous(qt.normalize(meas)), qt.normalize(phys)


def _delayed(orientations: np.ndarray, frames: float) -> np.ndarray:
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


def _random_rotations(rng: np.random.Generator, k: int, min_angle: float = 10 * _DEG) -> np.ndarray:
    """``k`` random rotations (uniform on SO(3)) of at least ``min_angle``, as (k, 4)."""
    q = qt.normalize(rng.normal(size=(k, 4)))
    small = qt.angle(q) < min_angle
    while np.any(small):
        q[small] = qt.normalize(rng.normal(size=(int(small.sum()), 4)))
        small = qt.angle(q) < min_angle
    return qt.canonical(q)


def _accelerations(truth: GroundTruth, phys: np.ndarray, bone_calib: np.ndarray,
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


# ============================================================================ public API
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
    to_design = rest_frame_changes(skeleton, _design_rest())
    design = reexpress_skeleton(skeleton, to_design)
    body = _Body(design)
    rng = np.random.default_rng(seed)
    motion_rng, sensor_rng, calib_rng = rng.spawn(3)
    (lag_rng,) = rng.spawn(1)  # a later spawn: the three streams above are unchanged

    info: dict[str, object] = {}
    local, root, grounded, weight = _build_truth(motion, seconds, fps, motion_rng, body, info,
                                                 own_knee_zero=error_source == "thigh")
    design_truth = Motion.from_local(local, design, fps=fps, root_positions=root,
                                     meta={"source": f"synth:{motion}:seed={seed}"})
    # positions are world positions: the same in any segment frames
    joints, ends = forward_kinematics(design_truth.orientations, design, root)
    contacts = _contacts(design_truth, joints, body)
    lag = 0.0
    if sensor_errors:
        lag = float(lag_rng.uniform(*SENSOR_LAG_FRAMES))
        lagged = Motion(_delayed(design_truth.orientations, lag), fps=fps, skeleton=design)
        meas, phys = _error_model(lagged, sensor_rng, error_source)
    else:
        meas = phys = design_truth.orientations.copy()
    # back to the skeleton's own segment frames: R = R_design · C⁻¹
    to_skeleton = qt.conjugate(to_design)
    truth_motion = reexpress_motion(design_truth, to_skeleton, skeleton=skeleton)
    meas = qt.multiply(meas, to_skeleton[None])
    phys = qt.multiply(phys, to_skeleton[None])
    low = np.stack([np.minimum(contacts[s]["heel"][:, 1], contacts[s]["toe"][:, 1])
                    for s in _SIDES], axis=-1)
    contact = grounded | (low < 1e-6)
    w = np.where(contact, weight + 1e-3, -1.0)
    support = np.where(contact.any(axis=1), np.argmax(w, axis=1), -1).astype(np.int64)
    truth_motion.channels["support"] = support
    truth_motion.channels["contact"] = contact.astype(np.int8)
    extra = {f"{side}_{k}": v for side in _SIDES for k, v in contacts[side].items()}
    truth = GroundTruth(truth_motion, joints, ends, extra)

    names = [IMU_NAMES[s] for s in skeleton.names]
    ref = _random_rotations(calib_rng, len(names))
    bone = _random_rotations(calib_rng, len(names))
    calibration = {
        "ref": {nm: ref[i] for i, nm in enumerate(names)},
        "bone": {nm: bone[i] for i, nm in enumerate(names)},
    }
    acc = _accelerations(truth, phys, bone, calib_rng)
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
    from . import io
    from .io import totalcapture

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


# ============================================================================ statistics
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
    for side in _SIDES:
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
