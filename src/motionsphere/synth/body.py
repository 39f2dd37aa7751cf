"""The body the generator poses: skeleton geometry, leg IK, upper body, assembly.

:class:`Body` reads from the skeleton what the generator needs (bone lengths, hip offsets,
hinge axes, heel and toe), in the generator's own *design* segment frames
(:func:`design_rest`).  Legs are solved by analytic two-bone inverse kinematics from where
the feet must be (:class:`LegTarget`); the pelvis is lowered smoothly wherever a foot on the
floor would otherwise be out of reach (:func:`pelvis_heights`), so the IK always closes.
:func:`assemble` adds the upper body (:class:`Upper`) and returns a :class:`Piece`: one
stretch of motion as relative orientations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import quaternion as qt
from ..skeleton import Skeleton
from .curves import DEG, SIDE_SIGN, SIDES, axis_rot, mul, rx, ry, rz, smooth_relu
from .sensors import IMU_NAMES

#: Sign of pronation as a twist about each forearm's bone axis (right +x, left −x).
_PRONATION_SIGN = {"right": -1.0, "left": 1.0}


def design_rest() -> dict[str, np.ndarray]:
    """Attention-pose orientations of the generator's own *design* segment frames.

    The generator builds every motion in frames that make its formulas short: facing world
    +z, pelvis, chest, head and feet have the identity rest (x = the subject's left, y = up,
    z = forward), legs R_x(90°) (bone +z down, y forward), the right arm R_z(−90°) and the
    left R_z(+90°) (bones ±x down).  :func:`~motionsphere.synth.synthesize` re-expresses the
    skeleton it is given in these frames (:func:`motionsphere.frames.rest_frame_changes`) and
    its results back in the skeleton's own, so what it writes is in the built-in skeleton's
    (TotalCapture's Vicon) frames.
    """
    legs = qt.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.pi / 2)
    right_arm = qt.from_axis_angle(np.array([0.0, 0.0, 1.0]), -np.pi / 2)
    left_arm = qt.from_axis_angle(np.array([0.0, 0.0, 1.0]), np.pi / 2)
    out = {n: np.array(qt.IDENTITY, dtype=np.float64)
           for n in ("pelvis", "chest", "head", "right_foot", "left_foot")}
    for side in SIDES:
        out[f"{side}_upper_leg"] = out[f"{side}_lower_leg"] = legs
    out["right_upper_arm"] = out["right_lower_arm"] = right_arm
    out["left_upper_arm"] = out["left_lower_arm"] = left_arm
    return out


class Body:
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
        for side in SIDES:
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
        self.d_max = self.leg_span(2.0 * DEG)  # longest hip–ankle distance we let IK use
        self.knee_neutral = 7.0 * DEG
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
        for side in SIDES:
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
        self.d_max = self.leg_span(2.0 * DEG, self.knee_lateral + self.knee_laxity)
        hip_y = self.leg["right"]["hip_offset"][1]
        self.pelvis_height = self.ankle_height + self.leg_span(self.knee_neutral) - hip_y

    def knee_zero(self, side: str, delta: np.ndarray | float) -> np.ndarray:
        """``Z(δ) · Q_rest`` of :meth:`set_knee_zero` for lateral offsets ``delta``."""
        g = self.leg[side]
        if "n_local" not in g:
            return np.broadcast_to(g["knee_rest"], np.shape(delta) + (4,)).copy()
        z = axis_rot(g["n_local"], g["zero_sign"] * np.asarray(delta, dtype=np.float64))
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
            s: np.array([SIDE_SIGN[s] * self.hip_width, self.ankle_height, 0.0]) for s in SIDES
        }


@dataclass
class LegTarget:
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
class Piece:
    """One stretch of motion in its own frame (starts at the origin facing +z)."""

    local: np.ndarray  # (T, S, 4); the pelvis column is its global orientation
    root: np.ndarray  # (T, 3)
    grounded: np.ndarray  # (T, 2) right, left
    weight: np.ndarray  # (T, 2)
    end_xz: np.ndarray  # (2,) where the next piece starts (x, z)
    end_yaw: float  # heading the next piece starts with


def pelvis_heights(body: Body, root_xz: np.ndarray, pelvis_q: np.ndarray,
                    legs: dict[str, LegTarget], design_y: np.ndarray) -> np.ndarray:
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
        y = y - leg.reach * smooth_relu(y - y_max, 0.005)
    return y


def within_reach(body: Body, side: str, root: np.ndarray, pelvis_q: np.ndarray,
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


def _solve_leg(body: Body, side: str, root: np.ndarray, pelvis_q: np.ndarray,
               leg: LegTarget) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two-bone IK: relative orientations of thigh, shank (a hinge) and foot.

    With a = ankle − hip, d = |a|: knee flexion from ``d² = L1² + L2² + 2 L1 L2 cos δ cos φ``
    (:meth:`Body.leg_span`), the shank ``rot(ĥ, φ) · Z · Q_rest`` in the thigh frame; the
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
                       np.cos(150 * DEG), 1.0)
    knee = np.arccos(cos_knee)
    hl, vl = g["h_local"], g["v_thigh"]
    knee_q = qt.multiply(axis_rot(hl, knee), body.knee_zero(side, delta))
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
class Upper:
    """Upper-body angle curves (radians), each (T,): spine/neck and per-side arms."""

    chest: np.ndarray  # (T, 3) flex forward, lateral bend (to the left), axial twist (to the left)
    head: np.ndarray  # (T, 3)
    arm_dir: dict[str, np.ndarray]  # (T, 3) upper-arm direction in the chest frame
    arm_twist: dict[str, np.ndarray]  # (T,) humeral axial rotation (external +)
    elbow: dict[str, np.ndarray]  # (T,) elbow flexion
    pronation: dict[str, np.ndarray]  # (T,) forearm pronation (+) / supination (−)


def _spine_q(angles: np.ndarray) -> np.ndarray:
    """Spine/neck relative rotation: twist about up, then forward flexion, then lateral bend."""
    return mul(ry(angles[:, 2]), rx(angles[:, 0]), rz(-angles[:, 1]))


def arm_direction(side: str, elevation: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """Upper-arm direction in the chest frame: elevation from hanging down, in a plane at
    ``plane`` from the front (0) towards the side (90°)."""
    out = SIDE_SIGN[side]
    e, p = elevation, plane
    return np.stack(
        [np.sin(e) * np.sin(p) * out, -np.cos(e), np.sin(e) * np.cos(p)], axis=-1
    )


def neutral_upper(n: int) -> Upper:
    z = np.zeros(n)
    return Upper(
        chest=np.zeros((n, 3)),
        head=np.zeros((n, 3)),
        arm_dir={s: arm_direction(s, z + 5 * DEG, z + 90 * DEG) for s in SIDES},
        arm_twist={s: z.copy() for s in SIDES},
        elbow={s: z + 10 * DEG for s in SIDES},
        pronation={s: z + 20 * DEG for s in SIDES},
    )


def assemble(body: Body, pelvis_q: np.ndarray, root: np.ndarray, legs: dict[str, LegTarget],
              upper: Upper, end_xz: np.ndarray, end_yaw: float,
              free: dict[str, tuple[int, int, np.ndarray]] | None = None) -> Piece:
    """Solve the legs, add the upper body, and return the piece's relative orientations.

    ``free[side] = (i0, i1, (T, 5) angles)`` lets a leg leave IK on frames i0..i1: its hip,
    knee and ankle are the IK solution at i0 composed with the given deltas (hip flexion,
    abduction, axial rotation; knee flexion; ankle dorsiflexion), so it is continuous.
    """
    sk = body.sk
    n = len(root)
    local = np.empty((n, len(sk), 4))
    local[:, body.idx["pelvis"]] = pelvis_q
    for side in SIDES:
        g = body.leg[side]
        thigh, knee, foot = _solve_leg(body, side, root, pelvis_q, legs[side])
        if free and side in free:
            i0, i1, ang = free[side]
            sl = slice(i0, i1 + 1)
            ab = SIDE_SIGN[side]
            delta = mul(rx(-ang[sl, 0]), rz(ab * ang[sl, 1]))
            thigh[sl] = qt.multiply(delta, thigh[i0])
            thigh[sl] = qt.multiply(thigh[sl], axis_rot(g["v_thigh"], ab * ang[sl, 2]))
            phi0 = qt.twist_angle(qt.multiply(knee[i0], qt.conjugate(g["knee_zero"])),
                                  g["h_local"])
            knee[sl] = qt.multiply(axis_rot(g["h_local"], phi0 + ang[sl, 3]), g["knee_zero"])
            foot[sl] = qt.multiply(rx(-ang[sl, 4]), foot[i0])
        local[:, body.idx[g["thigh"]]] = thigh
        local[:, body.idx[g["shank"]]] = knee
        local[:, body.idx[g["foot"]]] = foot
    local[:, body.idx["chest"]] = _spine_q(upper.chest)
    local[:, body.idx["head"]] = _spine_q(upper.head)
    for side in SIDES:
        ua, fa = f"{side}_upper_arm", f"{side}_lower_arm"
        d0 = sk.rest_direction(ua)
        v_ua = sk.bone_axes[body.idx[ua]]
        swing = qt.between_vectors(d0, upper.arm_dir[side] /
                                   np.linalg.norm(upper.arm_dir[side], axis=-1, keepdims=True))
        # external rotation of the humerus: about the bone axis, sign mirrored per side
        twist = axis_rot(v_ua, -SIDE_SIGN[side] * upper.arm_twist[side])
        local[:, body.idx[ua]] = mul(swing, sk.rest_relative(ua), twist)
        _d0, h, _n = sk.hinge_frame(fa)
        v_fa = sk.bone_axes[body.idx[fa]]
        tau = _PRONATION_SIGN[side] * upper.pronation[side]
        local[:, body.idx[fa]] = mul(axis_rot(h, upper.elbow[side]), sk.rest_relative(fa),
                                      axis_rot(v_fa, tau))
    local = qt.make_continuous(qt.normalize(local))
    grounded = np.stack([legs[s].grounded for s in SIDES], axis=-1)
    weight = np.stack([legs[s].weight for s in SIDES], axis=-1)
    return Piece(local, root, grounded, weight, np.asarray(end_xz, float), float(end_yaw))
