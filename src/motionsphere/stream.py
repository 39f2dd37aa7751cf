"""Real time: edit a live IMU stream frame by frame, with live pelvis and foot positions.

Paper §V-C applies the method "on Motion-Capture in real time".  Three layers:

* :class:`StreamEditor` — one frame in, one edited frame out.  The kinematic edit of
  :mod:`motionsphere.edit` is a per-frame (causal, stateless) function: the near-extension
  handling fades α with the sagittal flexion of the same frame, with no look-ahead.  The
  streaming editor therefore gives *exactly* the batch result
  (:func:`~motionsphere.edit.edit_orientations`) for every frame, with zero added latency.
  Numpy costs tens of µs per call on a one-frame array, so the streaming path evaluates the
  same equations (edit module docstring, steps 1–4) on plain Python floats:
  :class:`PairKernel`.  It is a second transcription of those equations, kept honest by
  ``tests/test_stream.py``, which compares it with ``edit_orientations`` on thousands of random
  frames (hypothesis) to 1e-12.  The ROM clamp (``clamp_rom=True``) has no scalar
  transcription: with it every frame goes through ``edit_orientations`` itself.
* :class:`LivePositionEstimator` — the causal vector-based pelvis/foot estimator (paper §V-B):
  the supporting foot is held fixed on the ground and the pelvis is placed by the leg's bone
  vectors; support hands over between the feet with hysteresis.  See its docstring for the
  per-frame rules.
* :class:`StreamServer` — UDP in, UDP out, one frame per datagram (wire formats in
  :mod:`motionsphere.stream_protocol`, docs/stream.md), with drop counters by reason, bounded
  memory and latency statistics.

Inputs are bone orientations, or raw IMU orientations with a calibration
(TotalCapture): ``R_bone = R_ref · R_imu · R_bone_calib⁻¹`` (:func:`bone_from_raw`,
inverse :func:`raw_from_bone`).
"""

from __future__ import annotations

import math
import os
import select
import socket
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import quaternion as qt
from . import stream_protocol as proto
from .edit import (
    DEFAULT_CONDITIONING,
    DEFAULT_LAXITY,
    TWIST_EPSILON,
    _checked_conditioning,
    _checked_hinge_frame,
    edit_orientations,
    skeleton_lateral_zero,
    zero_share,
)
from .kinematics.estimate import _Anchor
from .kinematics.support import (
    _DEFAULT,
    _below,
    _dragged,
    _first_support,
    _flat,
    _foot_chains,
    _pivot_beaten,
    _refractory_frames,
    _swung,
    _touched_down,
)
from .motion import Motion
from .skeleton import JointKind, Skeleton, totalcapture_skeleton

Quat = tuple[float, float, float, float]
Vec = tuple[float, float, float]
_NAN4: Quat = (math.nan, math.nan, math.nan, math.nan)
_NAN3: Vec = (math.nan, math.nan, math.nan)

__all__ = [
    "EditedFrame",
    "LatencyWindow",
    "LiveView",
    "LivePositionEstimator",
    "PairKernel",
    "Session",
    "StreamEditor",
    "StreamServer",
    "StreamStats",
    "bone_from_raw",
    "calibration_by_segment",
    "raw_from_bone",
    "replay_messages",
    "send_scheduled",
    "sensor_names",
    "wait_until",
]


# ----------------------------------------------------------------------- scalar algebra
# Plain-float versions of quaternion.multiply / rotate (Hamilton product, q v q⁻¹).
def _qmul(a: Sequence[float], b: Sequence[float]) -> Quat:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def _rotate(q: Sequence[float], v: Sequence[float]) -> Vec:
    w, ux, uy, uz = q
    vx, vy, vz = v
    tx = 2.0 * (uy * vz - uz * vy)
    ty = 2.0 * (uz * vx - ux * vz)
    tz = 2.0 * (ux * vy - uy * vx)
    return (
        vx + w * tx + (uy * tz - uz * ty),
        vy + w * ty + (uz * tx - ux * tz),
        vz + w * tz + (ux * ty - uy * tx),
    )


def _missing(q: Sequence[float]) -> bool:
    """Same rule as :func:`motionsphere.quaternion.is_missing`: any NaN, or all zero."""
    w, x, y, z = q
    return w != w or x != x or y != y or z != z or (w == 0.0 and x == 0.0 and y == 0.0 and z == 0.0)


# ------------------------------------------------------------------------- the edit
class PairKernel:
    """The edit of one limb pair on plain floats (edit module docstring, steps 1–4).

    Transcribes the definition, :func:`motionsphere.edit.edit_pair_reference`, for a single
    frame (the third implementation of the edit, beside the blockwise
    :func:`motionsphere.edit._edit_block`):
    ŵ = q_rel v̂_c q_rel⁻¹ with q_rel = R_p⁻¹ R_c (eq. 1); ψ = atan2(ŵ·ĥ, ŵ·n̂);
    θ = atan2(|ŵ − (ŵ·d0) d0|, ŵ·d0);
    α_eff = α · w · S((π − φ_s − φ₀)/(φ₁ − φ₀)) (S the smoothstep) with w = k²/(k² + μ²),
    k = max(ŵ·n̂, 0), μ = sin φ₀ (1 − S(φ_s/φ₀)), φ_s = atan2(ŵ·n̂, ŵ·d0);
    κ = κ(θ) the laxity kept near extension, the band κ [ζ − 1, ζ + 1] about the limb's own
    lateral zero (``lateral_zero``, ζ = :func:`~motionsphere.edit.zero_share`), ψ* the azimuth
    that keeps λ* = clip(β, band);
    R_p' = R_p · rot(v̂_p, γ), γ = α_eff (ψ − ψ*);
    φ' = clip(atan2(sin θ cos(ψ − γ), cos θ), flexion range),
    λ = clip(asin(sin θ sin(ψ − γ)), band);
    R_c' = R_p' · S · Q_rest · rot(v̂_c, τ'), S the shortest swing from d0 to
    cos λ (cos φ' d0 + sin φ' n̂) + sin λ ĥ (rot(ĥ, φ') for λ = 0), τ' the limited forearm twist
    (elbow) or 0
    (knee); signs follow the input's hemisphere, and an untwisted parent (γ = 0) keeps its
    input bits.  Verified against ``edit_orientations`` (the blockwise path) in
    ``tests/test_stream.py`` (hypothesis, 1e-12).
    """

    __slots__ = (
        "parent", "child", "i_p", "i_c", "v_p", "v_c", "d0", "h", "n", "q_rest",
        "lo", "hi", "c_lo", "c_span", "mu0", "laxity", "zeta", "alpha", "twist", "t_lo", "t_hi",
    )

    def __init__(
        self,
        skeleton: Skeleton,
        parent: str,
        child: str,
        *,
        alpha: float = 1.0,
        conditioning: tuple[float, float] = DEFAULT_CONDITIONING,
        laxity: float = DEFAULT_LAXITY,
        lateral_zero: float | None = None,
    ) -> None:
        seg_c = skeleton[child]
        if lateral_zero is None:  # the skeleton's (the hinge fit's or a profile's)
            lateral_zero = skeleton_lateral_zero(skeleton, child)
        self.parent, self.child = skeleton.resolve(parent), skeleton.resolve(child)
        self.i_p, self.i_c = skeleton.index(parent), skeleton.index(child)
        self.v_p = tuple(float(x) for x in skeleton.bone_axes[self.i_p])
        self.v_c = tuple(float(x) for x in skeleton.bone_axes[self.i_c])
        d0, h, n = _checked_hinge_frame(skeleton, parent, child)
        self.d0 = tuple(float(x) for x in d0)
        self.h = tuple(float(x) for x in h)
        self.n = tuple(float(x) for x in n)
        self.q_rest = tuple(float(x) for x in skeleton.rest_relative(child))
        self.lo, self.hi = (float(x) for x in seg_c.flexion_range)
        self.c_lo, c_hi = _checked_conditioning(conditioning)
        self.c_span = c_hi - self.c_lo
        self.mu0 = math.sin(self.c_lo)
        self.laxity = float(laxity)
        self.zeta = zero_share(lateral_zero, laxity)
        self.alpha = float(alpha)
        self.twist = seg_c.kind == JointKind.HINGE_TWIST
        self.t_lo, self.t_hi = (float(x) for x in seg_c.twist_range)

    def __call__(self, p: Quat, c: Quat) -> tuple[Quat, Quat, float, bool]:
        """Edit one frame: ``(R_p', R_c', γ, hyperextended)``; inputs must not be missing."""
        sqrt, atan2, sin, cos = math.sqrt, math.atan2, math.sin, math.cos
        pw, px, py, pz = p
        s = sqrt(pw * pw + px * px + py * py + pz * pz)
        pw, px, py, pz = pw / s, px / s, py / s, pz / s
        cw, cx, cy, cz = c
        s = sqrt(cw * cw + cx * cx + cy * cy + cz * cz)
        cw, cx, cy, cz = cw / s, cx / s, cy / s, cz / s
        # q_rel = R_p⁻¹ R_c, ŵ = q_rel v̂_c q_rel⁻¹ (eq. 1)
        rel = _qmul((pw, -px, -py, -pz), (cw, cx, cy, cz))
        w = _rotate(rel, self.v_c)
        d0, h, n = self.d0, self.h, self.n
        wd = w[0] * d0[0] + w[1] * d0[1] + w[2] * d0[2]
        wh = w[0] * h[0] + w[1] * h[1] + w[2] * h[2]
        wn = w[0] * n[0] + w[1] * n[1] + w[2] * n[2]
        psi = atan2(wh, wn)
        theta = atan2(math.hypot(wh, wn), wd)
        sagittal = atan2(wn, wd)
        # the least-squares share of the twist, k² / (k² + μ²) with k = max(ŵ·n̂, 0) and the
        # penalty μ = sin φ₀ (1 − S(φ_s/φ₀)) (edit.twist_share)
        x = sagittal / self.c_lo
        x = 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)
        mu = self.mu0 * (1.0 - x * x * (3.0 - 2.0 * x))
        k = wn if wn > 0.0 else 0.0
        share = k * k / (k * k + mu * mu) if mu > 0.0 else 1.0
        z = (math.pi - sagittal - self.c_lo) / self.c_span  # fade-out near the anti-pole
        z = 0.0 if z < 0.0 else (1.0 if z > 1.0 else z)
        weight = self.alpha * share * (z * z * (3.0 - 2.0 * z))
        # the lateral swing κ(θ) kept near extension, and the azimuth ψ* that keeps it
        u = (theta - self.c_lo) / self.c_span
        u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)
        kappa = self.laxity * (1.0 - u * u * (3.0 - 2.0 * u))
        k_lo, k_hi = kappa * (self.zeta - 1.0), kappa * (self.zeta + 1.0)  # κ [ζ − 1, ζ + 1]
        sin_theta = math.hypot(wh, wn)
        s_lo, s_hi = sin(k_lo), sin(k_hi)
        sb = s_lo if wh < s_lo else (s_hi if wh > s_hi else wh)
        psi_target = atan2(sb, sqrt(max(sin_theta * sin_theta - sb * sb, 0.0)))
        need = psi - psi_target
        gamma = weight * need
        if abs(gamma) <= TWIST_EPSILON:  # none: a straight limb's rounding, or no share
            gamma = 0.0
        half = 0.5 * gamma
        sh = sin(half)
        vp = self.v_p
        pn = _qmul((pw, px, py, pz), (cos(half), sh * vp[0], sh * vp[1], sh * vp[2]))
        flexion = atan2(sin(theta) * cos(psi - gamma), cos(theta))
        lateral = math.asin(max(-1.0, min(1.0, sin(theta) * sin(psi - gamma))))
        kept = k_lo if lateral < k_lo else (k_hi if lateral > k_hi else lateral)
        hyper = flexion < self.lo and theta > 1e-9
        flexion = self.lo if flexion < self.lo else (self.hi if flexion > self.hi else flexion)
        half = 0.5 * flexion
        sh = sin(half)
        if kept == 0.0:
            hinge = _qmul((cos(half), sh * h[0], sh * h[1], sh * h[2]), self.q_rest)
        else:  # shortest swing from d0 to cos λ (cos φ' d0 + sin φ' n̂) + sin λ ĥ, then Q_rest
            cl, sl = cos(kept), sin(kept)
            qw, sw = 1.0 + cl * cos(flexion), cl * sin(flexion)
            qn = sqrt(qw * qw + sw * sw + sl * sl)
            qw, sw, sl = qw / qn, sw / qn, sl / qn
            hinge = _qmul((qw, sw * h[0] - sl * n[0], sw * h[1] - sl * n[1],
                           sw * h[2] - sl * n[2]), self.q_rest)
        if self.twist:
            inv_pn = (pn[0], -pn[1], -pn[2], -pn[3])
            residual = _qmul((hinge[0], -hinge[1], -hinge[2], -hinge[3]),
                             _qmul(inv_pn, (cw, cx, cy, cz)))
            vc = self.v_c
            proj = residual[1] * vc[0] + residual[2] * vc[1] + residual[3] * vc[2]
            a = 2.0 * atan2(proj, residual[0])
            tau = atan2(sin(a), cos(a))  # wrap to (-π, π] like twist_angle
            tau = self.t_lo if tau < self.t_lo else (self.t_hi if tau > self.t_hi else tau)
            half = 0.5 * tau
            sh = sin(half)
            child_rel = _qmul(hinge, (cos(half), sh * vc[0], sh * vc[1], sh * vc[2]))
        else:
            child_rel = hinge
        cn = _qmul(pn, child_rel)
        if gamma == 0.0:  # a parent that is not twisted keeps its input bits (α = 0, straight)
            pn = p
        elif pn[0] * pw + pn[1] * px + pn[2] * py + pn[3] * pz < 0.0:
            pn = (-pn[0], -pn[1], -pn[2], -pn[3])
        if cn[0] * cw + cn[1] * cx + cn[2] * cy + cn[3] * cz < 0.0:
            cn = (-cn[0], -cn[1], -cn[2], -cn[3])
        return pn, cn, gamma, hyper


# ------------------------------------------------------------------ calibration
def _imu_to_segment() -> dict[str, str]:
    from .io.totalcapture import IMU_TO_SEGMENT

    return dict(IMU_TO_SEGMENT)


def sensor_names(skeleton: Skeleton) -> dict[str, int]:
    """Every accepted sensor name → segment index.

    Segment names, paper aliases (``b0``–``b9``) and the TotalCapture IMU names
    (``io.totalcapture.IMU_TO_SEGMENT``), each also in lower case.  A fixed table, so unknown
    names from the network never grow it.
    """
    table: dict[str, int] = {}
    for i, name in enumerate(skeleton.names):
        table[name] = i
    for alias in [f"b{k}" for k in range(10)]:
        seg = skeleton.resolve(alias, strict=False)
        if seg is not None:
            table[alias] = skeleton.index(seg)
    for imu, seg in _imu_to_segment().items():
        if skeleton.resolve(seg, strict=False) is not None:
            table[imu] = skeleton.index(seg)
    for key, i in list(table.items()):
        table.setdefault(key.lower(), i)
    return table


def calibration_by_segment(
    calibration: Mapping[str, Mapping[str, Sequence[float]]], skeleton: Skeleton
) -> dict[int, tuple[Quat, Quat]]:
    """``{"ref": {imu: q}, "bone": {imu: q}}`` → segment index → ``(R_ref, R_bone_calib)``.

    Keys may be IMU names or segment names.  Segments without both quaternions are left out
    (their sensors then arrive as missing).
    """
    names = sensor_names(skeleton)
    ref, bone = calibration.get("ref", {}), calibration.get("bone", {})
    out: dict[int, tuple[Quat, Quat]] = {}
    for key, q_ref in ref.items():
        if key not in bone or key not in names:
            continue
        r = qt.normalize(np.asarray(q_ref, dtype=float))
        b = qt.normalize(np.asarray(bone[key], dtype=float))
        out[names[key]] = (tuple(float(x) for x in r), tuple(float(x) for x in b))
    return out


def bone_from_raw(
    raw: np.ndarray, skeleton: Skeleton, calibration: Mapping[str, Mapping[str, Sequence[float]]]
) -> np.ndarray:
    """Bone orientations from raw IMU ones, ``R_bone = R_ref · R_imu · R_bone_calib⁻¹``.

    ``raw`` is (T, S, 4) in skeleton order; segments without calibration become NaN.
    Vectorized counterpart of what :class:`StreamEditor` does per frame.
    """
    raw = np.asarray(raw, dtype=np.float64)
    out = np.full_like(raw, np.nan)
    for i, (r, b) in calibration_by_segment(calibration, skeleton).items():
        out[:, i] = qt.multiply(qt.multiply(r, raw[:, i]), qt.conjugate(b))
    return out


def raw_from_bone(
    bone: np.ndarray, skeleton: Skeleton, calibration: Mapping[str, Mapping[str, Sequence[float]]]
) -> np.ndarray:
    """Inverse of :func:`bone_from_raw`: ``R_imu = R_ref⁻¹ · R_bone · R_bone_calib``."""
    bone = np.asarray(bone, dtype=np.float64)
    out = np.full_like(bone, np.nan)
    for i, (r, b) in calibration_by_segment(calibration, skeleton).items():
        out[:, i] = qt.multiply(qt.multiply(qt.conjugate(r), bone[:, i]), b)
    return out


# ------------------------------------------------------------------------ positions
_SIDES = ("right", "left")  # foot 0 = right, 1 = left, as in kinematics.estimate_positions


class LivePositionEstimator:
    """Causal vector-based pelvis and foot positions (paper §V-B/§V-C), one frame at a time.

    The per-frame rules of the batch estimator
    :func:`motionsphere.kinematics.estimate_positions` (same parameters and defaults,
    ``kinematics.support._DEFAULT``), in their causal form, calling the same definitions in
    :mod:`motionsphere.kinematics`.  With the pelvis joint at the origin, forward kinematics of
    each leg (``p_s = p_parent + R_parent o_s``) gives the contact points ``c_j(t)`` of each
    foot — its ``contacts`` (heel, toe) and its ankle, laid out by ``_foot_chains`` — relative
    to the pelvis, in world axes (on plain floats here: numpy costs µs per one-frame call).

    1. **Pivot** of each foot: its lowest contact point, kept until another is lower by
       ``pivot_margin`` (``_pivot_beaten``).
    2. **Support** starts on the lower foot (``_first_support``) and passes to the other one
       ``o`` at its touch-down — it rose ``swing_height`` above the supporting foot since the
       last hand-over (``_swung``) and is back within ``land_height`` while the two pivots
       move relative to each other slower than ``land_speed`` (``_touched_down``) — or when
       ``o`` is lower by more than ``hysteresis`` (``_below``), or when ``o`` lies flat and
       not higher while the supporting foot rests on one point and the pivots move
       relative to each other faster than ``land_speed`` (``_dragged``: a shuffle); never
       within ``min_stance`` s of the last hand-over (``_refractory_frames``).
    3. **Stance**: the pivot's world position ``A`` is fixed, ``r = A − c_a(t)``.  A new pivot
       ``b`` (heel → toe, or a step) takes ``A' = r(t) + c_b(t)``, so the root is continuous;
       with ``level_ground`` the new anchor's height above the floor (the first pivot's
       height) fades to zero over ``settle`` s (cosine, ``_settle``).  The anchor is the
       batch's own (``kinematics.estimate._Anchor``).
    4. **Missing** pelvis/leg/foot orientations: no position (NaN), support ``"none"``;
       afterwards the pivots restart at the lowest points, the support at the lower foot,
       and the last pivot is assumed to have stayed planted.

    Where the batch estimator differs (it sees the whole take; this class sees only the
    past), listed in full:

    * **Smoothing** — the batch takes its support and pivot decisions on heights smoothed
      by a centred Savitzky–Golay filter over ``smooth`` s (raw within a window of a gap);
      here they are the raw heights of the frame.
    * **Relative pivot speed** (touch-down test) — batch: centred Savitzky–Golay derivative
      over ``smooth`` s (infinite within a window of a gap, zero for a take shorter than the
      window); here: the backward difference to the previous frame, over the frame numbers'
      difference (infinite for a repeated or earlier frame number).
    * **First foot** (at the start and after each gap) — batch: the foot lower on average
      over the next 0.25 s; here: the lower foot in that frame.
    * **Double support** — at a step the batch averages the new anchor ``r_old(τ) + c_b(τ)``
      over the double-support frames (until the old foot is ``hysteresis`` higher, the feet
      move relative to each other faster than ``land_speed``, a gap, or ``blend`` s) and
      cross-fades the root from the old leg's estimate to the new one over
      them; here the anchor is placed at the touch-down frame and the root follows it at once.
    * **Flight** — the batch finds take-off from centred second and first derivatives of the
      pivot's height (``takeoff_accel``, ``takeoff_speed``), moves it to just after the frame
      of fastest rise and extrapolates the root ballistically until the landing test; here
      there are no flight phases (a valid frame always has a supporting foot).
    * **After a gap** — the batch carries the pelvis on horizontally at its mean horizontal
      velocity of the last half second before the gap (height from the planted pivot); here
      the last pivot is assumed planted in all three coordinates.
    * **Start** — the batch takes ``initial_root``; here the first root is above the origin
      with the floor at y = 0 (the batch's default).
    * **Inputs** — each quaternion is normalized here; the batch uses them as given.
    * **settle = 0** — the batch puts a new anchor on the floor at its hand-over frame, this
      class one frame later.

    On a clean walk, where smoothing changes no decision, the two agree to 1e-9 frame by
    frame (``tests/test_stream.py``); the batch keeps its vectorized form (a loop over
    hand-overs, not frames) because per-frame Python would cost ~15 µs × frames.

    Times are frame numbers; ``fps`` converts the parameters given in seconds.
    """

    def __init__(
        self,
        skeleton: Skeleton,
        fps: float = 60.0,
        *,
        hysteresis: float = _DEFAULT.hysteresis,
        swing_height: float = _DEFAULT.swing_height,
        land_height: float = _DEFAULT.land_height,
        land_speed: float = _DEFAULT.land_speed,
        min_stance: float = _DEFAULT.min_stance,
        pivot_margin: float = _DEFAULT.pivot_margin,
        level_ground: bool = _DEFAULT.level_ground,
        settle: float = _DEFAULT.settle,
    ) -> None:
        self.skeleton = skeleton
        self.fps = float(fps)
        self.hysteresis = float(hysteresis)
        self.swing_height = float(swing_height)
        self.land_height = float(land_height)
        self.land_speed = float(land_speed)
        self.refractory = _refractory_frames(min_stance, fps)
        self.pivot_margin = float(pivot_margin)
        self.settle_frames = settle * fps if level_ground else None
        self._offsets = [tuple(float(x) for x in o) for o in skeleton.offsets()]
        # per foot: the chain root → foot segment, its contact points (segment frame), and
        # the ankle: the layout the batch estimator uses (kinematics.support._foot_chains)
        layout = _foot_chains(skeleton)
        self.chains: list[tuple[int, ...]] = [c.chain for c in layout]
        self.locals: list[list[Vec]] = [list(c.locals) for c in layout]
        self.point_names: list[list[str]] = [list(c.names) for c in layout]
        # the contact points proper (not the ankle), for the shuffle rule's flat feet
        self._contact_idx = [[i for i, nm in enumerate(names) if nm != "ankle"]
                             for names in self.point_names]
        self.flat_height = _DEFAULT.flat_height
        self._nan_feet = {side: dict.fromkeys(self.point_names[f], _NAN3)
                          for f, side in enumerate(_SIDES)}
        self.reset()

    def reset(self) -> None:
        """Forget everything (a new session)."""
        self.state: int | None = None  # supporting foot, None before the first valid frame
        self.pivots: list[int | None] = [None, None]  # pivot point index per foot
        # the anchor of the pivot (foot, point) and its settle ramp, as in the batch; the
        # floor is the first pivot's height, 0
        self.anchor = _Anchor(0.0, self.settle_frames)
        self.t_switch = 0
        self.swung = False
        self.prev_rel: Vec | None = None
        self.prev_t: int | None = None
        self.in_gap = False

    # -------------------------------------------------------------------- geometry
    def contact_points(self, quats: Sequence[Quat]) -> list[list[Vec]] | None:
        """``c_j`` of each foot relative to the pelvis joint, or None if any is missing."""
        out = []
        offsets = self._offsets
        for chain, pts_local in zip(self.chains, self.locals, strict=True):
            units = []
            for i in chain:
                q = quats[i]
                if _missing(q):
                    return None
                units.append(_unit(q))
            px = py = pz = 0.0
            for k in range(1, len(chain)):
                o = _rotate(units[k - 1], offsets[chain[k]])
                px, py, pz = px + o[0], py + o[1], pz + o[2]
            q = units[-1]
            pts = []
            for local in pts_local:
                o = _rotate(q, local)
                pts.append((px + o[0], py + o[1], pz + o[2]))
            out.append(pts)
        return out

    def _root(self, t: int, pts: list[list[Vec]]) -> Vec:
        foot, point = self.anchor.pivot
        return self.anchor.implied_root(t, pts[foot][point])

    def _place(self, t: int, foot: int, point: int, root: Vec, pts: list[list[Vec]]) -> None:
        """New anchor at frame ``t`` such that the root there is ``root`` (continuity)."""
        self.anchor.hand_over(t, (foot, point), root, pts[foot][point])

    # ------------------------------------------------------------------------ step
    def step(
        self, quats: Sequence[Quat], t: int | None = None
    ) -> tuple[Vec, dict[str, dict[str, Vec]], str]:
        """One frame (global orientations in skeleton order, NaN where missing).

        ``t`` is the frame number (default: the previous one + 1).  Returns
        ``(pelvis_position, feet, support)``; feet maps side → contact → world position.
        """
        if t is None:
            t = 0 if self.prev_t is None else self.prev_t + 1
        pts = self.contact_points(quats)
        if pts is None:
            self.in_gap = self.state is not None
            self.pivots = [None, None]  # the pivots restart at the lowest point after a gap
            self.prev_rel = None
            self.prev_t = t
            return _NAN3, self._nan_feet, "none"
        heights = [[p[1] for p in f] for f in pts]
        for f in (0, 1):  # 1. pivots, with hysteresis
            h = heights[f]
            k = min(range(len(h)), key=h.__getitem__)
            j = self.pivots[f]
            if j is None or _pivot_beaten(h[j], h[k], self.pivot_margin):
                self.pivots[f] = k
        low = [min(heights[0]), min(heights[1])]
        pr, pl = pts[0][self.pivots[0]], pts[1][self.pivots[1]]
        rel = (pr[0] - pl[0], pr[1] - pl[1], pr[2] - pl[2])
        if self.prev_rel is None or self.prev_t is None or t <= self.prev_t:
            speed = 0.0 if self.state is None or self.in_gap else math.inf
        else:
            dt = (t - self.prev_t) / self.fps
            speed = math.dist(rel, self.prev_rel) / dt
        self.prev_rel, self.prev_t = rel, t

        if self.state is None:  # the first frame
            self.state = _first_support([low])
            self.t_switch, self.swung = t, False
            a = self.pivots[self.state]
            c = pts[self.state][a]
            self._place(t, self.state, a, (0.0, -c[1], 0.0), pts)
        elif self.in_gap:  # 4. after a gap: the last pivot stayed planted
            root = self._root(t, pts)
            self.state = _first_support([low])
            self.t_switch, self.swung = t, False
            self._place(t, self.state, self.pivots[self.state], root, pts)
        else:  # 2. support
            s = self.state
            d = low[1 - s] - low[s]
            flat = [_flat([heights[f][i] for i in self._contact_idx[f]], self.flat_height)
                    for f in (0, 1)]
            if t >= self.t_switch + self.refractory and (
                _below(d, self.hysteresis)
                or (math.isfinite(speed)
                    and _dragged(d, speed, self.land_speed, flat[1 - s], flat[s]))
                or (self.swung and _touched_down(d, speed, self.land_height, self.land_speed))
            ):
                root = self._root(t, pts)
                self.state = 1 - s
                self.t_switch, self.swung = t, False
                self._place(t, self.state, self.pivots[self.state], root, pts)
            elif self.pivots[s] != self.anchor.pivot[1]:  # roll to another point, same foot
                self._place(t, s, self.pivots[s], self._root(t, pts), pts)
        if _swung(low[1 - self.state] - low[self.state], self.swing_height):
            self.swung = True  # the other foot has swung since the last hand-over
        self.in_gap = False
        root = self._root(t, pts)  # 3. stance
        rx, ry, rz = root
        feet = {
            side: {name: (rx + p[0], ry + p[1], rz + p[2])
                   for name, p in zip(self.point_names[f], pts[f], strict=True)}
            for f, side in enumerate(_SIDES)
        }
        return root, feet, _SIDES[self.state]


def _unit(q: Sequence[float]) -> Quat:
    w, x, y, z = q
    s = math.sqrt(w * w + x * x + y * y + z * z)
    return (w / s, x / s, y / s, z / s)


# --------------------------------------------------------------------- the editor
@dataclass(slots=True)
class EditedFrame:
    """One edited frame.

    ``quats`` are the edited global orientations in skeleton order (NaN where missing);
    ``orientations`` gives them as an (S, 4) array.  ``pelvis_position`` and the ``feet``
    contact points are world positions (metres); ``support`` is the supporting side or
    ``"none"``; ``latency_us`` is the time :meth:`StreamEditor.push` took.
    """

    frame: int
    time: float
    names: tuple[str, ...]
    quats: list[Quat]
    pelvis_position: Vec
    feet: dict[str, dict[str, Vec]]
    support: str
    missing: tuple[str, ...] = ()
    edited: tuple[str, ...] = ()  #: children of the pairs edited this frame
    hyperextended: tuple[str, ...] = ()
    parent_twist: dict[str, float] = field(default_factory=dict)  #: γ per child (radians)
    latency_us: float = 0.0

    @property
    def orientations(self) -> np.ndarray:
        return np.array(self.quats, dtype=np.float64)

    @property
    def segments(self) -> dict[str, Quat]:
        return dict(zip(self.names, self.quats, strict=True))


class StreamEditor:
    """A causal editor: :meth:`push` one frame, get it edited (same as the batch edit).

    Parameters
    ----------
    skeleton : defaults to :func:`~motionsphere.skeleton.totalcapture_skeleton`.
    alpha : split of the correction (1: pose preserving), as in
        :func:`~motionsphere.edit.edit_orientations`.
    calibration : ``{"ref": {imu: q}, "bone": {imu: q}}`` (``read_calibration`` of the two
        TotalCapture files); with it the inputs are raw IMU orientations and
        ``R_bone = R_ref · R_imu · R_bone_calib⁻¹``; without it they are bone orientations.
    constraints : KCA regions for ``clamp_rom``.
    clamp_rom : clamp ball joints into their KCA, as the batch option (slow path: every frame
        goes through ``edit_orientations``).
    conditioning : (φ₀, φ₁) of the edit near full extension (:func:`motionsphere.edit.twist_share`).
    positions : estimate pelvis/foot positions (:class:`LivePositionEstimator`).
    fps : nominal frame rate, for the estimator's parameters given in seconds (frame
        numbers are its clock).
    warmup : frames of the fit check's warm-up window (0: none).  The first ``warmup`` frames
        pass through unedited and are kept; then the skeleton's hinges are checked against
        them (:func:`motionsphere.hinge_fit.check_hinge_fit`).  If a hinge does not fit, the
        editor stops editing for good — every later frame passes through untouched —,
        :attr:`misfit` says why and ``on_misfit`` is called with it; otherwise the hinges'
        zeros (flexion zero and lateral zero δ) are estimated from the warm-up window as the
        batch commands do on a whole capture (:func:`motionsphere.hinge_fit.fit_hinges`,
        ``axes=False``; a profile's lateral zero wins), :attr:`hinges` holds the estimates
        and every later frame is edited exactly as the batch edit with that skeleton.
    """

    def __init__(
        self,
        skeleton: Skeleton | None = None,
        *,
        alpha: float = 1.0,
        calibration: Mapping[str, Mapping[str, Sequence[float]]] | None = None,
        constraints: Any = None,
        clamp_rom: bool = False,
        conditioning: tuple[float, float] = DEFAULT_CONDITIONING,
        positions: bool = True,
        fps: float = 60.0,
        warmup: int = 0,
        on_misfit: Callable[[str], None] | None = None,
    ) -> None:
        if not 0.0 <= alpha <= 1.0:
            raise ValueError(f"alpha must be in [0, 1], got {alpha}")
        self.skeleton = skeleton if skeleton is not None else totalcapture_skeleton()
        self.alpha = float(alpha)
        self.constraints = constraints
        self.clamp_rom = bool(clamp_rom)
        self.conditioning = conditioning
        self.names = self.skeleton.names
        self.n_segments = len(self.names)
        self.name_index = sensor_names(self.skeleton)
        self.kernels = [
            PairKernel(self.skeleton, p, c, alpha=alpha, conditioning=conditioning)
            for p, c in self.skeleton.limb_pairs
        ]
        self.calibration = (
            None if calibration is None else calibration_by_segment(calibration, self.skeleton)
        )
        self.estimator = LivePositionEstimator(self.skeleton, fps) if positions else None
        self.unknown_sensors = 0  #: sensor entries with a name/id not in the skeleton
        self.warmup = max(0, int(warmup))
        self.on_misfit = on_misfit
        #: why editing stopped after the warm-up (a hinge that does not fit), else None
        self.misfit: str | None = None
        #: the zeros estimated from the warm-up window, ``{child: HingeEstimate}`` ({} before)
        self.hinges: dict[str, Any] = {}
        self._warm: list[list[Quat]] | None = [] if self.warmup else None

    def reset(self) -> None:
        """Start a new session (the position estimator forgets its support state)."""
        if self.estimator is not None:
            self.estimator.reset()

    # ------------------------------------------------------------------ input
    def _inputs(self, sensors: Mapping[str | int, Sequence[float]] | np.ndarray) -> list[Quat]:
        """Input orientations in skeleton order, NaN where missing, calibration applied."""
        n = self.n_segments
        if isinstance(sensors, Mapping):
            quats: list[Quat] = [_NAN4] * n
            index = self.name_index
            for key, q in sensors.items():
                i = index.get(key) if isinstance(key, str) else (
                    key if isinstance(key, int) and 0 <= key < n else None)
                if i is None:
                    self.unknown_sensors += 1
                    continue
                quats[i] = (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
        else:
            arr = np.asarray(sensors, dtype=np.float64)
            if arr.shape != (n, 4):
                raise ValueError(f"sensors array must have shape ({n}, 4), got {arr.shape}")
            quats = [tuple(row) for row in arr.tolist()]
        if self.calibration is not None:
            calib = self.calibration
            for i in range(n):
                q = quats[i]
                if _missing(q):
                    continue
                rb = calib.get(i)
                if rb is None:
                    quats[i] = _NAN4  # no calibration for this sensor: not usable
                    continue
                r, b = rb
                quats[i] = _qmul(_qmul(r, q), (b[0], -b[1], -b[2], -b[3]))
        return quats

    # ------------------------------------------------------------------- edit
    def push(
        self,
        frame_number: int,
        time: float,
        sensors: Mapping[str | int, Sequence[float]] | np.ndarray,
    ) -> EditedFrame:
        """Edit one frame.

        ``sensors`` maps IMU or segment names (or binary segment ids) to (w, x, y, z), or is an
        (S, 4) array in skeleton order.  Absent/NaN sensors are missing: they pass through as
        NaN and the pair they belong to is not edited for this frame.
        """
        t0 = _perf_ns()
        quats = self._inputs(sensors)
        missing: list[str] = []
        finite = True
        for i, (w, x, y, z) in enumerate(quats):
            s = w * w + x * x + y * y + z * z
            if s != s or (s == 0.0 and w == 0.0 and x == 0.0 and y == 0.0 and z == 0.0):
                missing.append(self.names[i])
            elif s == math.inf:  # an infinite component (or one ~1e154): reference path
                finite = False
        edited: list[str] = []
        hyper: list[str] = []
        twist: dict[str, float] = {}
        if self._passes_through(quats):
            pass  # warm-up, or a hinge that does not fit: the frame is not edited
        elif self.clamp_rom or not finite:
            quats = self._edit_reference(quats, edited, hyper, twist)
        else:
            for k in self.kernels:
                p, c = quats[k.i_p], quats[k.i_c]
                if _missing(p) or _missing(c):
                    continue
                quats[k.i_p], quats[k.i_c], gamma, hyp = k(p, c)
                edited.append(k.child)
                twist[k.child] = gamma
                if hyp:
                    hyper.append(k.child)
        if self.estimator is not None:
            pelvis, feet, support = self.estimator.step(quats, frame_number)
        else:
            pelvis, feet, support = _NAN3, {}, "none"
        return EditedFrame(
            frame=frame_number, time=time, names=self.names, quats=quats,
            pelvis_position=pelvis, feet=feet, support=support, missing=tuple(missing),
            edited=tuple(edited), hyperextended=tuple(hyper), parent_twist=twist,
            latency_us=(_perf_ns() - t0) / 1e3,
        )

    def _passes_through(self, quats: list[Quat]) -> bool:
        """True while warming up (keeping the frame) and after a misfit; checks at the end."""
        if self.misfit is not None:
            return True
        if self._warm is None:
            return False
        self._warm.append(list(quats))
        if len(self._warm) < self.warmup:
            return True
        from .hinge_fit import check_hinge_fit, fit_hinges, misfits

        window = Motion(np.array(self._warm, dtype=np.float64), skeleton=self.skeleton)
        self._warm = None  # judged once; memory freed
        bad = misfits(check_hinge_fit(window, self.constraints))
        if bad:
            self.misfit = ("the skeleton's hinge does not fit the data: "
                           + "; ".join(f"{c}: {w}" for c, w in bad))
            if self.on_misfit is not None:
                self.on_misfit(self.misfit)
            return True
        fitted, self.constraints, self.hinges = fit_hinges(window, self.constraints, axes=False)
        if fitted.skeleton is not self.skeleton:  # a zero moved: edit about the fitted hinges
            self.skeleton = fitted.skeleton
            self.kernels = [
                PairKernel(self.skeleton, p, c, alpha=self.alpha, conditioning=self.conditioning)
                for p, c in self.skeleton.limb_pairs
            ]
        return True  # the last warm-up frame is not edited either

    def _edit_reference(
        self, quats: list[Quat], edited: list[str], hyper: list[str], twist: dict[str, float]
    ) -> list[Quat]:
        """The batch edit itself on a one-frame array (ROM clamp, or non-finite input)."""
        arr = np.array(quats, dtype=np.float64)[None]
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            out, report = edit_orientations(
                arr, self.skeleton, alpha=self.alpha, constraints=self.constraints,
                clamp_rom=self.clamp_rom, conditioning=self.conditioning,
            )
        for child, r in report.pairs.items():
            if not r.missing[0]:
                edited.append(child)
                twist[child] = float(r.parent_twist[0])
                if r.hyperextended[0]:
                    hyper.append(child)
        return [tuple(row) for row in out[0].tolist()]

    def encode(self, ef: EditedFrame, *, binary: bool = False, float64: bool = True) -> bytes:
        """The output datagram of an edited frame (stream_protocol formats)."""
        if binary:
            return proto.encode_output_binary(
                ef.frame, ef.time, ef.quats, ef.pelvis_position, ef.feet, ef.support,
                float64=float64,
            )
        return proto.encode_output_json(
            ef.frame, ef.time, ef.names, ef.quats, ef.pelvis_position, ef.feet, ef.support
        )


_perf_ns = time.perf_counter_ns


# ------------------------------------------------------------------------ statistics
class LatencyWindow:
    """The most recent ``capacity`` latencies (µs) in a preallocated ring: bounded memory."""

    def __init__(self, capacity: int = 1 << 16) -> None:
        self._buf = np.zeros(int(capacity))
        self.count = 0
        self.max = 0.0
        self.total = 0.0

    def add(self, us: float) -> None:
        self._buf[self.count % self._buf.size] = us
        self.count += 1
        self.total += us
        if us > self.max:
            self.max = us

    def summary(self) -> dict[str, float | int | None]:
        n = min(self.count, self._buf.size)
        if n == 0:
            return {"count": 0, "median": None, "p99": None, "max": None, "mean": None}
        data = self._buf[:n]
        return {
            "count": self.count,
            "window": int(n),
            "median": float(np.median(data)),
            "p99": float(np.percentile(data, 99)),
            "max": float(self.max),
            "mean": float(self.total / self.count),
        }


@dataclass
class StreamStats:
    """Counters and latency statistics of a :class:`StreamServer` run (``--stats-json``)."""

    received: int = 0
    edited: int = 0
    forwarded: int = 0
    dropped: dict[str, int] = field(default_factory=lambda: dict.fromkeys(proto.DROP_REASONS, 0))
    forward_errors: int = 0
    internal_errors: int = 0
    sessions: int = 0
    formats: dict[str, int] = field(default_factory=lambda: {"json": 0, "binary": 0})
    edit_us: LatencyWindow = field(default_factory=LatencyWindow)
    server_us: LatencyWindow = field(default_factory=LatencyWindow)
    started: float = field(default_factory=time.perf_counter)
    cpu_started: float = field(default_factory=time.process_time)
    first_datagram: float | None = None
    cpu_first_datagram: float | None = None
    last_datagram: float | None = None
    cpu_last_datagram: float | None = None
    stopped_by: str = ""
    session: Session | None = None  #: the current (last) session

    def as_dict(self, editor: StreamEditor | None = None) -> dict[str, Any]:
        now, cpu = time.perf_counter(), time.process_time()
        active_wall = active_cpu = None
        if self.first_datagram is not None and self.last_datagram is not None:
            active_wall = self.last_datagram - self.first_datagram
            active_cpu = self.cpu_last_datagram - self.cpu_first_datagram
        return {
            "received": self.received,
            "edited": self.edited,
            "forwarded": self.forwarded,
            "dropped": dict(self.dropped),
            "dropped_total": sum(self.dropped.values()),
            "forward_errors": self.forward_errors,
            "internal_errors": self.internal_errors,
            "unknown_sensors": 0 if editor is None else editor.unknown_sensors,
            "sessions": self.sessions,
            "session": None if self.session is None else self.session.as_dict(),
            "formats": dict(self.formats),
            "latency_us": {"edit": self.edit_us.summary(), "server": self.server_us.summary()},
            "wall_seconds": now - self.started,
            "cpu_seconds": cpu - self.cpu_started,
            "active_wall_seconds": active_wall,
            "active_cpu_seconds": active_cpu,
            "cpu_share": (active_cpu / active_wall) if active_wall else None,
            "stopped_by": self.stopped_by,
        }


# ----------------------------------------------------------------------------- server
Address = tuple[str, int]

#: Why a session began (``Session.began``).
SESSION_STARTS = ("first datagram", "new source", "frames jumped back", "silence")


@dataclass
class Session:
    """One uninterrupted run of one sender: what belongs to it starts afresh with it.

    ``number`` counts from 1; ``source`` is the sender's address; ``began`` one of
    :data:`SESSION_STARTS`; ``first_frame`` / ``last_frame`` the frame numbers edited;
    ``edited``, ``duplicate`` and ``out_of_order`` count this session's datagrams only.
    """

    number: int
    source: Any
    began: str
    first_frame: int
    last_frame: int
    last_valid: float
    edited: int = 0
    duplicate: int = 0
    out_of_order: int = 0

    def as_dict(self) -> dict[str, Any]:
        return {
            "number": self.number, "source": _address_text(self.source), "began": self.began,
            "first_frame": self.first_frame, "last_frame": self.last_frame,
            "edited": self.edited, "duplicate": self.duplicate,
            "out_of_order": self.out_of_order,
        }


def _address_text(address: Any) -> str:
    host, port = address[:2]
    return f"[{host}]:{port}" if ":" in str(host) else f"{host}:{port}"


class StreamServer:
    """UDP stream editor: one frame per datagram in, one edited frame per datagram out.

    Parameters
    ----------
    editor : the :class:`StreamEditor`.
    listen : address to bind (default ``127.0.0.1``, port 0 = an ephemeral port; see
        :attr:`address`).
    forward : where edited frames go (``None``: not sent).
    max_datagram : larger datagrams are dropped as ``oversized``.  UDP over IPv4 cannot carry
        more than 65 507 bytes, so the default is 16 KiB (a 13-sensor JSON frame is ~1 KiB).
    session_gap : after this many seconds without a valid frame the next frame starts a new
        session.
    restart_frames : a frame number more than this many frames below the last one starts a
        new session (a restarted sender); at most this far below, it is a late datagram.
    on_frame : called with every :class:`EditedFrame` (e.g. the viewer); exceptions are counted
        as internal errors, never raised.
    on_notice : called with a one-line message when a session begins and, at most once per
        ``notice_interval`` seconds, with the datagrams dropped since the last such line, so
        drops are seen while they happen; exceptions are counted as internal errors.

    Sessions.  A *session* is one run of one sender; the editor's state (the position
    estimate, anything carried from frame to frame) belongs to it and is reset when a new one
    begins (:attr:`session`, counted in ``stats.sessions``).  A valid datagram begins a new
    session when it is the first, when it comes from another source address than the
    session's, when its frame number is more than ``restart_frames`` below the session's last,
    or after ``session_gap`` seconds without a frame.  Otherwise frame numbers must increase:
    the same number again is dropped as ``duplicate``, a number at most ``restart_frames``
    below the last as ``out_of_order`` (a late frame is useless to a live consumer, and an
    editor without look-ahead never needs it).  A datagram from the *previous* session's
    source whose frame number is within ``restart_frames`` of that session's last is a late
    datagram of that session, also ``out_of_order``, not a new session.  Nothing is queued:
    memory is the receive buffer, one preallocated latency ring per statistic and the editor's
    state.
    """

    def __init__(
        self,
        editor: StreamEditor,
        listen: Address = ("127.0.0.1", 0),
        forward: Address | None = None,
        *,
        max_datagram: int = 16384,
        session_gap: float = 2.0,
        restart_frames: int = 120,
        on_frame: Callable[[EditedFrame], None] | None = None,
        on_notice: Callable[[str], None] | None = None,
        notice_interval: float = 1.0,
    ) -> None:
        self.editor = editor
        self.max_datagram = int(max_datagram)
        self.session_gap = float(session_gap)
        if restart_frames < 0:
            raise ValueError(f"restart_frames must be >= 0, got {restart_frames}")
        self.restart_frames = int(restart_frames)
        self.on_frame = on_frame
        self.on_notice = on_notice
        self.notice_interval = float(notice_interval)
        family = socket.AF_INET6 if ":" in listen[0] else socket.AF_INET
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        except OSError:  # pragma: no cover - platform limits
            pass
        self.sock.bind(listen)
        self.sock.setblocking(False)
        self.forward = forward
        self.out = None
        if forward is not None:
            fam = socket.AF_INET6 if ":" in forward[0] else socket.AF_INET
            self.out = socket.socket(fam, socket.SOCK_DGRAM)
        # one byte more than the limit, so an oversized datagram is seen as such
        self._buf = bytearray(max(self.max_datagram, 1) + 1)
        self._stop = False
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_w, False)
        self.stats = StreamStats()
        self.session: Session | None = None
        self._previous: tuple[Any, int] | None = None  # (source, last frame) of the last session
        self._unreported = dict.fromkeys(proto.DROP_REASONS, 0)  # drops not yet in a notice
        self._noticed_at = -math.inf

    @property
    def address(self) -> Address:
        """The bound (host, port)."""
        host, port = self.sock.getsockname()[:2]
        return host, port

    def stop(self) -> None:
        """Ask :meth:`serve` to return (thread- and signal-safe)."""
        self._stop = True
        try:
            os.write(self._wake_w, b"x")
        except OSError:  # pragma: no cover - pipe full or closed
            pass

    def close(self) -> None:
        self.sock.close()
        if self.out is not None:
            self.out.close()
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass

    def serve(
        self, *, max_seconds: float | None = None, max_frames: int | None = None
    ) -> StreamStats:
        """Receive, edit and forward until stopped, ``max_seconds`` or ``max_frames`` edited."""
        stats = self.stats
        deadline = None if max_seconds is None else time.perf_counter() + max_seconds
        view = memoryview(self._buf)
        sock, fd = self.sock, self.sock.fileno()
        poll = select.poll()
        poll.register(fd, select.POLLIN)
        poll.register(self._wake_r, select.POLLIN)
        while True:
            if self._stop:
                stats.stopped_by = stats.stopped_by or "stop"
                break
            if max_frames is not None and stats.edited >= max_frames:
                stats.stopped_by = "max_frames"
                break
            timeout_ms = 500
            if deadline is not None:
                left = deadline - time.perf_counter()
                if left <= 0:
                    stats.stopped_by = "max_seconds"
                    break
                timeout_ms = min(timeout_ms, max(1, int(left * 1000) + 1))
            ready = poll.poll(timeout_ms)
            self._notice_drops(time.perf_counter())  # drops of a stream that went quiet
            if not ready:
                continue
            # drain everything that is ready, then look at the stop conditions again
            while True:
                try:
                    nbytes, source = sock.recvfrom_into(view)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:  # e.g. ICMP errors surfaced on the socket: never fatal
                    stats.internal_errors += 1
                    break
                self._handle(view[:nbytes], source)
                if max_frames is not None and stats.edited >= max_frames:
                    break
                if self._stop:
                    break
        self._notice_drops(math.inf)
        return stats

    def _handle(self, data: memoryview, source: Any = None) -> None:
        t_recv = time.perf_counter()
        stats = self.stats
        stats.received += 1
        if stats.first_datagram is None:
            stats.first_datagram, stats.cpu_first_datagram = t_recv, time.process_time()
        try:
            self._process(data, t_recv, source)
        except Exception:  # the process never dies on input
            stats.internal_errors += 1
        stats.last_datagram, stats.cpu_last_datagram = time.perf_counter(), time.process_time()

    def _process(self, data: memoryview, t_recv: float, source: Any) -> None:
        stats = self.stats
        if len(data) > self.max_datagram:
            self._drop("oversized", t_recv)
            return
        msg = proto.decode(data)
        if isinstance(msg, proto.Rejected):
            self._drop(msg.reason, t_recv)
            return
        verdict = self._classify(msg.frame, source, t_recv)
        if verdict in ("duplicate", "out_of_order"):
            session = self.session
            if source != session.source:
                pass  # a straggler of the session before: counted in stats only
            elif verdict == "duplicate":
                session.duplicate += 1
            else:
                session.out_of_order += 1
            self._drop(verdict, t_recv)
            return
        if verdict is not None:
            self._begin_session(verdict, source, msg.frame, t_recv)
        session = self.session
        session.last_frame, session.last_valid = msg.frame, t_recv
        session.edited += 1
        stats.formats["binary" if msg.binary else "json"] += 1
        ef = self.editor.push(msg.frame, msg.time, msg.sensors)
        stats.edited += 1
        stats.edit_us.add(ef.latency_us)
        if self.out is not None:
            payload = self.editor.encode(ef, binary=msg.binary, float64=msg.float64)
            try:
                self.out.sendto(payload, self.forward)
                stats.forwarded += 1
            except OSError:
                stats.forward_errors += 1
        stats.server_us.add((time.perf_counter() - t_recv) * 1e6)
        if self.on_frame is not None:
            try:
                self.on_frame(ef)
            except Exception:
                stats.internal_errors += 1


    # ------------------------------------------------------------------ sessions
    def _classify(self, frame: int, source: Any, t_recv: float) -> str | None:
        """The session rule (class docstring): ``None`` for the next frame of this session,
        ``"duplicate"`` / ``"out_of_order"`` for a drop, else why a new session begins."""
        session = self.session
        if session is None:
            return "first datagram"
        if source != session.source:
            previous = self._previous
            if (previous is not None and source == previous[0]
                    and abs(frame - previous[1]) <= self.restart_frames):
                return "out_of_order"  # a straggler of the session before
            return "new source"
        if t_recv - session.last_valid > self.session_gap:
            return "silence"
        if frame == session.last_frame:
            return "duplicate"
        if frame < session.last_frame:
            if session.last_frame - frame > self.restart_frames:
                return "frames jumped back"
            return "out_of_order"
        return None

    def _begin_session(self, began: str, source: Any, frame: int, t_recv: float) -> None:
        old = self.session
        detail = ""
        if old is not None:
            self._previous = (old.source, old.last_frame)
            if began == "frames jumped back":
                detail = f": frame numbers jumped back from {old.last_frame} to {frame}"
            elif began == "silence":
                detail = f": after {t_recv - old.last_valid:.1f} s without a frame"
            elif began == "new source":
                detail = f": a new source (the last was {_address_text(old.source)})"
        self.stats.sessions += 1
        self.session = Session(self.stats.sessions, source, began, frame, frame, t_recv)
        self.stats.session = self.session
        self.editor.reset()
        self._notice_drops(math.inf)  # the old session's drops, before the new session's line
        where = "" if source is None else f" from {_address_text(source)}"
        self._notice(f"session {self.session.number}{where} begins at frame {frame}{detail}")

    # ------------------------------------------------------------------- notices
    def _drop(self, reason: str, t_recv: float) -> None:
        self.stats.dropped[reason] += 1
        self._unreported[reason] += 1
        if self.on_notice is not None and t_recv - self._noticed_at >= self.notice_interval:
            self._notice_drops(t_recv)

    def _notice_drops(self, now: float) -> None:
        """Report the drops not yet reported, if there are some and the last report is at
        least ``notice_interval`` old (``now = inf``: whatever is pending)."""
        pending = self._unreported
        count = sum(pending.values())
        if not count or self.on_notice is None:
            return
        if now != math.inf and now - self._noticed_at < self.notice_interval:
            return
        reasons = ", ".join(f"{k} {v}" for k, v in pending.items() if v)
        total = sum(self.stats.dropped.values())
        self._noticed_at = time.perf_counter() if now == math.inf else now
        for k in pending:
            pending[k] = 0
        self._notice(f"dropped {count} datagram{'s' if count > 1 else ''} ({reasons}); "
                     f"{total} dropped in all")

    def _notice(self, text: str) -> None:
        if self.on_notice is not None:
            try:
                self.on_notice(text)
            except Exception:
                self.stats.internal_errors += 1


# ----------------------------------------------------------------------------- replay
def replay_messages(
    motion: Any,
    *,
    binary: bool = False,
    float64: bool = True,
    calibration: Mapping[str, Mapping[str, Sequence[float]]] | None = None,
    frames: int | None = None,
    chunk: int = 1000,
) -> Iterator[bytes]:
    """Datagrams of a capture, one per frame, lazily (memory: one chunk of frames).

    Bone orientations by segment name (JSON) or segment id (binary); with ``calibration``
    raw IMU orientations (:func:`raw_from_bone`) by TotalCapture IMU name.  ``frame`` is the
    frame index and ``time`` its time, index / fps.  Missing samples are left out.
    """
    skeleton = motion.skeleton
    n = motion.n_frames if frames is None else min(int(frames), motion.n_frames)
    names = list(skeleton.names)
    if calibration is not None:
        from .io.totalcapture import IMU_TO_SEGMENT

        seg_to_imu = {seg: imu for imu, seg in IMU_TO_SEGMENT.items()}
        names = [seg_to_imu.get(s, s) for s in names]
    fps = float(motion.fps)
    for start in range(0, n, chunk):
        block = motion.orientations[start:min(n, start + chunk)]
        if calibration is not None:
            block = raw_from_bone(block, skeleton, calibration)
        for k, row in enumerate(block.tolist()):
            i = start + k
            if binary:
                sensors = {sid: q for sid, q in enumerate(row) if not _missing(q)}
                yield proto.encode_input_binary(i, i / fps, sensors, float64=float64)
            else:
                sensors = {nm: q for nm, q in zip(names, row, strict=True) if not _missing(q)}
                yield proto.encode_input_json(i, i / fps, sensors)


def wait_until(target: float, *, spin: float = 0.001) -> None:
    """Sleep until ``spin`` seconds before ``target`` (``perf_counter`` time), then busy-wait.

    ``time.sleep`` alone overshoots by 50 µs to milliseconds under load; the final spin keeps a
    120 Hz schedule to a few µs at the cost of ``spin × rate`` of one core.
    """
    left = target - time.perf_counter()
    if left > spin:
        time.sleep(left - spin)
    while time.perf_counter() < target:
        pass


def send_scheduled(
    sock: socket.socket,
    address: Address,
    messages: Any,
    rate_hz: float,
    *,
    on_sent: Callable[[int, float], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> dict[str, float | int]:
    """Send ``messages`` at ``rate_hz`` (≤ 0: as fast as possible) on a fixed schedule.

    Frame ``i`` is due at ``t0 + i / rate_hz``; a late frame is sent at once (never skipped),
    and the schedule does not slide, so the average rate is kept.  ``on_sent(i, t)`` gets each
    frame's send time (``perf_counter``).
    """
    period = 1.0 / rate_hz if rate_hz > 0 else 0.0
    sent = errors = late = 0
    max_late = 0.0
    t0 = time.perf_counter() + 0.001
    i = -1
    for i, msg in enumerate(messages):
        if should_stop is not None and should_stop():
            break
        if period:
            target = t0 + i * period
            wait_until(target)
        try:
            sock.sendto(msg, address)
            sent += 1
        except OSError:
            errors += 1
        now = time.perf_counter()
        if period:
            lag = now - target
            max_late = max(max_late, lag)
            if lag > period:
                late += 1
        if on_sent is not None:
            on_sent(i, now)
    return {"sent": sent, "frames": i + 1, "send_errors": errors, "late": late,
            "max_late_us": max_late * 1e6, "seconds": time.perf_counter() - t0}


# ------------------------------------------------------------------------- live view
class LiveView:
    """The live avatar and Motion-spheres of a stream in the browser (``stream --view``).

    A viser page (the same geometry as :mod:`motionsphere.viz.viewer`: ellipsoid avatar
    from :func:`~motionsphere.viz.viewer_geometry.avatar_geometry`, spheres in the
    attention-pose display frame with the 10°×10° grid and Front/Back/Left/Right labels) showing
    the *edited* stream: the avatar walking in place at the estimated pelvis height (the
    estimated position and support in the status panel), and on each sphere the current point
    ŵ (eq. 1) with a trail of the last ``trail`` frames.  The recorded-capture
    viewer (:func:`~motionsphere.viz.viewer.launch_viewer`) precomputes a whole capture, so it
    cannot follow a live stream; this class draws frame by frame instead.

    :meth:`update` only stores the latest frame (O(1), called from the server loop, so the
    viewer never slows the stream); a background thread renders at most ``rate`` Hz.  Memory
    is one frame plus the fixed-length trails.
    """

    def __init__(
        self,
        skeleton: Skeleton,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        segments: Sequence[str] = ("right_lower_arm", "left_lower_arm", "right_lower_leg",
                                   "left_lower_leg"),
        trail: int = 120,
        rate: float = 20.0,
    ) -> None:
        import collections
        import threading

        import viser

        from .viz import viewer_geometry as vg

        self._vg = vg
        self.skeleton = skeleton
        self.segments = [skeleton.resolve(s) for s in segments]
        self.radius = 0.3
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.host, self.port = host, self.server.get_port()
        scene = self.server.scene
        scene.set_up_direction("+y")
        self.server.initial_camera.position = (-0.7, 1.5, 3.6)
        self.server.initial_camera.look_at = (-0.7, 0.9, 0.0)
        scene.add_grid("/floor", width=6.0, height=6.0, plane="xz", cell_size=0.25,
                       section_size=1.0)
        verts, faces = vg.uv_sphere(12, 24)
        geo = vg.avatar_geometry(skeleton.rest[None], skeleton, None)
        self._radii = np.asarray(geo.radii, dtype=np.float32)
        self._avatar = scene.add_batched_meshes_simple(
            "/live/avatar", verts, faces, batched_wxyzs=np.asarray(geo.rotations[0], np.float32),
            batched_positions=np.asarray(geo.centers[0], np.float32),
            batched_scales=self._radii, batched_colors=(235, 140, 55), lod="off")
        grid = vg.grid_lines(10.0)
        self._centres = {}
        self._markers = {}
        self._matrices = {}
        self._trails = {name: collections.deque(maxlen=int(trail)) for name in self.segments}
        for k, name in enumerate(self.segments):
            # a 2-column grid left of the avatar (the subject's right limbs on the left)
            centre = np.array([-1.9 + 0.8 * (k % 2), 1.45 - 0.8 * (k // 2), 0.0])
            self._centres[name] = centre
            self._matrices[name] = vg.display_matrix(skeleton, name)
            base = f"/live/spheres/{name}"
            scene.add_line_segments(f"{base}/grid", grid * self.radius, (175, 175, 185),
                                    thickness=1.0, thickness_units="screen", position=centre)
            for text, pos in (("Front", (0, 0, 1.2)), ("Back", (0, 0, -1.2)),
                              ("Left", (1.2, 0, 0)), ("Right", (-1.2, 0, 0))):
                scene.add_label(f"{base}/lbl_{text}", text,
                                position=centre + np.multiply(pos, self.radius))
            scene.add_label(f"{base}/title", name.replace("_", " "),
                            position=centre + (0.0, 1.15 * self.radius, 0.0))
            self._markers[name] = scene.add_icosphere(
                f"{base}/marker", radius=0.025, color=(200, 30, 30), position=centre)
        self._status = self.server.gui.add_markdown("waiting for frames…")
        self._latest: EditedFrame | None = None
        self._shown: EditedFrame | None = None
        self.frames_rendered = 0
        self.last_points: dict[str, np.ndarray] = {}
        self._period = 1.0 / float(rate)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="live-view", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    def update(self, frame: EditedFrame) -> None:
        """Show ``frame`` at the next render (only the latest frame is kept)."""
        self._latest = frame

    def sphere_point(self, frame: EditedFrame, name: str) -> np.ndarray:
        """Display position of ŵ = q_rel v̂ q_rel⁻¹ (eq. 1) of ``name`` on its sphere."""
        skel = self.skeleton
        i = skel.index(name)
        p = skel.parents[i]
        q_c, q_p = frame.quats[i], frame.quats[p]
        if _missing(q_c) or _missing(q_p):
            return np.full(3, np.nan)
        rel = _qmul((q_p[0], -q_p[1], -q_p[2], -q_p[3]), _unit(q_c))
        w = np.asarray(_rotate(_unit(rel), tuple(skel.bone_axes[i])))
        return self._centres[name] + self.radius * self._vg.to_display(w, self._matrices[name])

    def render(self, frame: EditedFrame) -> None:
        """Draw one frame now (the background thread calls this)."""
        orient = frame.orientations
        # the avatar walks in place (its height kept); the position is in the status line
        root = np.asarray(frame.pelvis_position, dtype=np.float64) * (0.0, 1.0, 0.0)
        root = np.where(np.isfinite(root), root, (0.0, 1.0, 0.0))
        geo = self._vg.avatar_geometry(orient[None], self.skeleton, root[None])
        centres = np.asarray(geo.centers[0], np.float64)
        rot = np.asarray(geo.rotations[0], np.float64)
        ok = np.isfinite(centres).all(axis=1) & np.isfinite(rot).all(axis=1)
        with self.server.atomic():
            self._avatar.batched_positions = np.where(ok[:, None], centres, -1e3).astype(
                np.float32)
            self._avatar.batched_wxyzs = np.where(ok[:, None], rot, qt.IDENTITY).astype(
                np.float32)
            for name in self.segments:
                pt = self.sphere_point(frame, name)
                self.last_points[name] = pt
                if np.isfinite(pt).all():
                    self._markers[name].position = pt
                    self._trails[name].append(pt)
                if len(self._trails[name]) > 1:
                    pts = np.array(self._trails[name], dtype=np.float32)
                    self.server.scene.add_line_segments(
                        f"/live/spheres/{name}/trail", np.stack([pts[:-1], pts[1:]], axis=1),
                        (40, 90, 170), thickness=2.0, thickness_units="screen")
            pos = ", ".join(f"{v:.2f}" for v in frame.pelvis_position)
            self._status.content = (f"**frame {frame.frame}** · t = {frame.time:.2f} s  \n"
                                    f"pelvis ({pos}) m · support {frame.support}")
        self.frames_rendered += 1

    def _loop(self) -> None:
        while not self._stop.wait(self._period):
            frame = self._latest
            if frame is None or frame is self._shown:
                continue
            self._shown = frame
            try:
                self.render(frame)
            except Exception:  # noqa: BLE001 - a closed page must never stop the stream
                if self._stop.is_set():
                    return

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.server.stop()
