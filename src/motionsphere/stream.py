"""Real time: edit a live IMU stream frame by frame, with live pelvis and foot positions.

Paper §V-C applies the method "on Motion-Capture in real time".  Three layers:

* :class:`StreamEditor` — one frame in, one edited frame out.  The kinematic edit of
  :mod:`motionsphere.edit` is a per-frame (causal, stateless) function: the near-extension
  handling fades α with the sagittal flexion of the same frame, with no look-ahead.  The
  streaming editor therefore gives *exactly* the batch result
  (:func:`~motionsphere.edit.edit_orientations`) for every frame, with zero added latency.
  Numpy costs tens of µs per call on a one-frame array, so the streaming path evaluates the
  same equations (edit module docstring, steps 1–4; DESIGN §4) on plain Python floats:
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
(TotalCapture, DESIGN §5): ``R_bone = R_ref · R_imu · R_bone_calib⁻¹`` (:func:`bone_from_raw`,
inverse :func:`raw_from_bone`).
"""

from __future__ import annotations

import math
import os
import select
import socket
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import quaternion as qt
from . import stream_protocol as proto
from .edit import DEFAULT_CONDITIONING, edit_orientations
from .skeleton import JointKind, Skeleton, totalcapture_skeleton

Quat = tuple[float, float, float, float]
Vec = tuple[float, float, float]
_NAN4: Quat = (math.nan, math.nan, math.nan, math.nan)
_NAN3: Vec = (math.nan, math.nan, math.nan)

__all__ = [
    "EditedFrame",
    "LatencyWindow",
    "LivePositionEstimator",
    "PairKernel",
    "StreamEditor",
    "StreamServer",
    "StreamStats",
    "bone_from_raw",
    "calibration_by_segment",
    "raw_from_bone",
    "sensor_names",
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

    Transcribes :func:`motionsphere.edit.edit_pair` for a single frame:
    ŵ = q_rel v̂_c q_rel⁻¹ with q_rel = R_p⁻¹ R_c (eq. 1); ψ = atan2(ŵ·ĥ, ŵ·n̂);
    θ = atan2(|ŵ − (ŵ·d0) d0|, ŵ·d0); α_eff = α · smoothstep((φ_s − φ₀)/(φ₁ − φ₀)) with
    φ_s = atan2(ŵ·n̂, ŵ·d0); R_p' = R_p · rot(v̂_p, α_eff ψ);
    φ' = clip(atan2(sin θ cos(ψ − γ), cos θ), flexion range);
    R_c' = R_p' · rot(ĥ, φ') · Q_rest · rot(v̂_c, τ'), τ' the limited forearm twist (elbow) or 0
    (knee); signs follow the input's hemisphere, and an untwisted parent (γ = 0) keeps its
    input bits.  Verified against ``edit_pair`` in
    ``tests/test_stream.py`` (hypothesis, 1e-12).
    """

    __slots__ = (
        "parent", "child", "i_p", "i_c", "v_p", "v_c", "d0", "h", "n", "q_rest",
        "lo", "hi", "c_lo", "c_span", "alpha", "twist", "t_lo", "t_hi",
    )

    def __init__(
        self,
        skeleton: Skeleton,
        parent: str,
        child: str,
        *,
        alpha: float = 1.0,
        conditioning: tuple[float, float] = DEFAULT_CONDITIONING,
    ) -> None:
        seg_c = skeleton[child]
        self.parent, self.child = skeleton.resolve(parent), skeleton.resolve(child)
        self.i_p, self.i_c = skeleton.index(parent), skeleton.index(child)
        self.v_p = tuple(float(x) for x in skeleton.bone_axes[self.i_p])
        self.v_c = tuple(float(x) for x in skeleton.bone_axes[self.i_c])
        d0, h, n = skeleton.hinge_frame(child)
        if abs(float(np.dot(d0, skeleton.bone_axes[self.i_p]))) < 1.0 - 1e-9:
            raise ValueError(
                f"hinge {child!r}: its rest direction must lie along the parent's bone axis"
            )
        self.d0 = tuple(float(x) for x in d0)
        self.h = tuple(float(x) for x in h)
        self.n = tuple(float(x) for x in n)
        self.q_rest = tuple(float(x) for x in skeleton.rest_relative(child))
        self.lo, self.hi = (float(x) for x in seg_c.flexion_range)
        self.c_lo = float(conditioning[0])
        self.c_span = float(conditioning[1] - conditioning[0])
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
        x = (sagittal - self.c_lo) / self.c_span
        x = 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)
        weight = self.alpha * (x * x * (3.0 - 2.0 * x))
        gamma = weight * psi
        half = 0.5 * gamma
        sh = sin(half)
        vp = self.v_p
        pn = _qmul((pw, px, py, pz), (cos(half), sh * vp[0], sh * vp[1], sh * vp[2]))
        flexion = atan2(sin(theta) * cos(psi - gamma), cos(theta))
        hyper = flexion < self.lo and theta > 1e-9
        flexion = self.lo if flexion < self.lo else (self.hi if flexion > self.hi else flexion)
        half = 0.5 * flexion
        sh = sin(half)
        hinge = _qmul((cos(half), sh * h[0], sh * h[1], sh * h[2]), self.q_rest)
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
@dataclass(slots=True)
class _Foot:
    side: str  # "left" / "right"
    chain: tuple[int, ...]  # segment indices root → foot
    contacts: tuple[tuple[str, Vec], ...]  # name, point in the foot frame


class LivePositionEstimator:
    """Causal vector-based pelvis and foot positions (paper §V-B/§V-C), one frame at a time.

    Per frame, with the pelvis joint at the origin, forward kinematics along each leg
    (:func:`~motionsphere.kinematics.forward_kinematics`'s rule, ``p_s = p_parent +
    R_parent o_s``) gives the contact points ``r_k`` (heel, toe: the foot segment's
    ``contacts``) relative to the pelvis.  Rules:

    1. *Support*: the foot whose lowest contact point is lowest supports.  It hands over to the
       other foot only when that one is lower by more than ``hysteresis`` (metres), so support
       does not chatter; a foot whose chain has a missing segment cannot support.
    2. *Anchor*: within the supporting foot the lowest contact point is the anchor (switching
       point only when another is lower by more than ``point_hysteresis``, e.g. heel → toe).
       The anchor's ground-plane position is held fixed while it anchors; a new anchor (a hand
       over, or heel → toe) takes its current position, so the pelvis path is continuous.
    3. *Pelvis*: horizontally ``anchor − r_anchor``; vertically the supporting foot's lowest
       point is on the ground (``ground`` height), so height does not drift.
    4. First frame: pelvis above the origin of the ground plane.  No usable foot (missing
       data): pelvis position NaN, support ``"none"``; the last position is kept for the
       re-anchoring when data returns.

    There is no batch ``kinematics.estimate_positions`` in this tree to share a per-frame step
    with yet; these rules are written once, here, and the two should be unified.
    """

    def __init__(
        self,
        skeleton: Skeleton,
        *,
        hysteresis: float = 0.01,
        point_hysteresis: float = 0.002,
        ground: float = 0.0,
    ) -> None:
        self.skeleton = skeleton
        self.hysteresis = float(hysteresis)
        self.point_hysteresis = float(point_hysteresis)
        self.ground = float(ground)
        offsets = skeleton.offsets()
        self._offsets = [tuple(float(x) for x in o) for o in offsets]
        parents = skeleton.parents
        self.root = int(np.flatnonzero(parents < 0)[0])
        feet = []
        for i, seg in enumerate(skeleton.segments):
            if not seg.contacts:
                continue
            chain = [i]
            while parents[chain[-1]] >= 0:
                chain.append(int(parents[chain[-1]]))
            side = seg.name.removesuffix("_foot")
            feet.append(_Foot(side, tuple(reversed(chain)),
                              tuple((k, tuple(float(x) for x in v))
                                    for k, v in seg.contacts.items())))
        self.feet = tuple(feet)
        self.reset()

    def reset(self) -> None:
        """Forget the support state (a new session)."""
        self.support: int | None = None  # index into self.feet
        self.anchor: int = 0  # contact index within the supporting foot
        self.anchor_xz: tuple[float, float] | None = None
        self.last_pelvis: Vec | None = None

    def _relative_points(self, quats: Sequence[Quat]) -> list[list[Vec] | None]:
        """Contact points of each foot relative to the pelvis joint (world axes)."""
        out: list[list[Vec] | None] = []
        offsets = self._offsets
        for foot in self.feet:
            chain = foot.chain
            units = []
            for i in chain:
                q = quats[i]
                if _missing(q):
                    break
                units.append(_unit(q))
            else:
                px = py = pz = 0.0
                for k in range(1, len(chain)):
                    o = _rotate(units[k - 1], offsets[chain[k]])
                    px, py, pz = px + o[0], py + o[1], pz + o[2]
                q = units[-1]
                pts = []
                for _name, local in foot.contacts:
                    o = _rotate(q, local)
                    pts.append((px + o[0], py + o[1], pz + o[2]))
                out.append(pts)
                continue
            out.append(None)
        return out

    def step(self, quats: Sequence[Quat]) -> tuple[Vec, dict[str, dict[str, Vec]], str]:
        """One frame of global orientations (skeleton order, NaN where missing).

        Returns ``(pelvis_position, feet, support)``: feet maps side → contact → world
        position.
        """
        rel = self._relative_points(quats)
        # lowest contact point (index, height relative to the pelvis) of each usable foot
        low: dict[int, tuple[int, float]] = {}
        for i, pts in enumerate(rel):
            if pts is not None:
                k = min(range(len(pts)), key=lambda j, pts=pts: pts[j][1])
                low[i] = (k, pts[k][1])
        if not low:
            self.support = None
            self.anchor_xz = None
            return _NAN3, {f.side: {k: _NAN3 for k, _ in f.contacts} for f in self.feet}, "none"
        sup = self.support
        if sup is None or sup not in low:
            sup = min(low, key=lambda i: low[i][1])
            self._reanchor(sup, low[sup][0], rel)
        else:
            for other, (k, y) in low.items():
                if other != sup and y < low[sup][1] - self.hysteresis:
                    sup = other
                    self._reanchor(sup, k, rel)
                    break
            else:
                k, y = low[sup]
                if k != self.anchor and y < rel[sup][self.anchor][1] - self.point_hysteresis:
                    self._reanchor(sup, k, rel)
        r = rel[sup][self.anchor]
        ax, az = self.anchor_xz
        px, py, pz = ax - r[0], self.ground - low[sup][1], az - r[2]
        pelvis = (px, py, pz)
        self.last_pelvis = pelvis
        feet: dict[str, dict[str, Vec]] = {}
        for i, foot in enumerate(self.feet):
            pts = rel[i]
            if pts is None:
                feet[foot.side] = {name: _NAN3 for name, _local in foot.contacts}
            else:
                feet[foot.side] = {
                    name: (px + p[0], py + p[1], pz + p[2])
                    for (name, _local), p in zip(foot.contacts, pts, strict=True)
                }
        return pelvis, feet, self.feet[sup].side

    def _reanchor(self, sup: int, k: int, rel: list[list[Vec] | None]) -> None:
        """Make contact ``k`` of foot ``sup`` the anchor where it is now (continuity)."""
        r = rel[sup][k]
        if self.last_pelvis is None:
            base = (0.0, 0.0)
        elif self.anchor_xz is not None and self.support is not None and \
                rel[self.support] is not None:
            # the current pelvis from the old anchor, so the hand-over is seamless
            old = rel[self.support][self.anchor]
            base = (self.anchor_xz[0] - old[0], self.anchor_xz[1] - old[2])
        else:
            base = (self.last_pelvis[0], self.last_pelvis[2])
        self.support, self.anchor = sup, k
        self.anchor_xz = (base[0] + r[0], base[1] + r[2])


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
    conditioning : the flexion band of the near-extension fade.
    positions : estimate pelvis/foot positions (:class:`LivePositionEstimator`).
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
        self.estimator = LivePositionEstimator(self.skeleton) if positions else None
        self.unknown_sensors = 0  #: sensor entries with a name/id not in the skeleton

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
        if self.clamp_rom or not finite:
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
            pelvis, feet, support = self.estimator.step(quats)
        else:
            pelvis, feet, support = _NAN3, {}, "none"
        return EditedFrame(
            frame=frame_number, time=time, names=self.names, quats=quats,
            pelvis_position=pelvis, feet=feet, support=support, missing=tuple(missing),
            edited=tuple(edited), hyperextended=tuple(hyper), parent_twist=twist,
            latency_us=(_perf_ns() - t0) / 1e3,
        )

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
    session_gap : after this many seconds without a valid frame, frame numbers may start
        again (a restarted sender) and the position estimator is reset.
    on_frame : called with every :class:`EditedFrame` (e.g. the viewer); exceptions are counted
        as internal errors, never raised.

    Frames must arrive with increasing frame numbers: a repeated number is dropped as
    ``duplicate``, a smaller one as ``out_of_order`` (a late frame is useless to a live
    consumer, and an editor without look-ahead never needs it).  Nothing is queued: memory is
    the receive buffer, one preallocated latency ring per statistic and the editor's state.
    """

    def __init__(
        self,
        editor: StreamEditor,
        listen: Address = ("127.0.0.1", 0),
        forward: Address | None = None,
        *,
        max_datagram: int = 16384,
        session_gap: float = 2.0,
        on_frame: Callable[[EditedFrame], None] | None = None,
    ) -> None:
        self.editor = editor
        self.max_datagram = int(max_datagram)
        self.session_gap = float(session_gap)
        self.on_frame = on_frame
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
        self._last_frame: int | None = None
        self._last_valid: float = 0.0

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
            if not poll.poll(timeout_ms):
                continue
            # drain everything that is ready, then look at the stop conditions again
            while True:
                try:
                    nbytes = sock.recv_into(view)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:  # e.g. ICMP errors surfaced on the socket: never fatal
                    stats.internal_errors += 1
                    break
                self._handle(view[:nbytes])
                if max_frames is not None and stats.edited >= max_frames:
                    break
                if self._stop:
                    break
        return stats

    def _handle(self, data: memoryview) -> None:
        t_recv = time.perf_counter()
        stats = self.stats
        stats.received += 1
        if stats.first_datagram is None:
            stats.first_datagram, stats.cpu_first_datagram = t_recv, time.process_time()
        try:
            self._process(data, t_recv)
        except Exception:  # the process never dies on input
            stats.internal_errors += 1
        stats.last_datagram, stats.cpu_last_datagram = time.perf_counter(), time.process_time()

    def _process(self, data: memoryview, t_recv: float) -> None:
        stats = self.stats
        if len(data) > self.max_datagram:
            stats.dropped["oversized"] += 1
            return
        msg = proto.decode(data)
        if isinstance(msg, proto.Rejected):
            stats.dropped[msg.reason] += 1
            return
        if self._last_frame is not None and t_recv - self._last_valid > self.session_gap:
            self._last_frame = None  # a new session: numbering may restart
        if self._last_frame is None:
            stats.sessions += 1
            self.editor.reset()
        elif msg.frame == self._last_frame:
            stats.dropped["duplicate"] += 1
            return
        elif msg.frame < self._last_frame:
            stats.dropped["out_of_order"] += 1
            return
        self._last_frame, self._last_valid = msg.frame, t_recv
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


# ----------------------------------------------------------------------------- replay
def replay_messages(
    motion: Any,
    *,
    binary: bool = False,
    float64: bool = True,
    calibration: Mapping[str, Mapping[str, Sequence[float]]] | None = None,
    frames: int | None = None,
    chunk: int = 1000,
):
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
