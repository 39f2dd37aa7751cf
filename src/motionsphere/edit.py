"""The kinematic edit: knees and elbows made hinges while the pose is kept (paper §IV).

For each limb pair (parent p, child c) — (b2, b3), (b4, b5), (b6, b7), (b8, b9) — the child's
bone direction in the parent frame, ŵ = q_rel v̂_c q_rel⁻¹ (eq. 1), should lie in the flexion plane
spanned by the rest direction ``d0`` (the parent's bone axis v̂_p) and the flexion side ``n̂``
(:meth:`~motionsphere.skeleton.Skeleton.hinge_frame`).  Sensor data leaves it out of the plane by
the lateral swing β = asin(ŵ·ĥ).  The edit (DESIGN §4):

1. ψ = atan2(ŵ·ĥ, ŵ·n̂) is how far ŵ lies around the parent's bone axis out of the flexion plane.
2. The parent is twisted about its own bone axis, ``R_p' = R_p · rot(v̂_p, γ)`` with
   ``γ = α_eff ψ``.  Seen from the twisted parent the child direction is
   ``rot(v̂_p, −γ) ŵ``, whose azimuth is ψ − γ; with α_eff = 1 it lies exactly in the flexion
   plane while its world direction — hence every joint position — is unchanged (paper step 2,
   "compensate the negated swing by adding upper-segment twist").
3. Any remainder is negated by projecting onto the flexion plane (paper step 1, "negate the lateral
   swing"): flexion ``φ' = atan2(sin θ cos(ψ − γ), cos θ)`` with θ the angle between ŵ and v̂_p,
   clamped to the segment's flexion range.
4. The child is rebuilt on the hinge: ``R_c' = R_p' · rot(ĥ, φ') · Q_rest · rot(v̂_c, τ')`` with
   τ' = 0 for the knee (one DoF) and, for the elbow (hinge + pronation/supination, paper §II/§VI),
   the forearm's measured twist about its own axis relative to the new hinge frame, limited to the
   pronation/supination range.  With α = 1 and τ within range the forearm's world orientation is
   untouched: only the upper arm's twist changes.

Relation to the printed equations.  Eq. 4–5 are the azimuth/polar split of ŵ used in steps 1 and
3 (φ of eq. 4 is our ψ measured from the flexion side, θ of eq. 5 our θ).  Eq. 6 left-multiplies
the child by a rotation about the lateral axis; as printed, ``(sin θ, z cos θ)`` has scalar and
vector parts swapped and uses the full instead of the half angle: the intended factor is
``(cos(β/2), ĥ sin(β/2))`` expressed in the parent frame, which is what the projection of step 3
applies.  Eq. 7 twists the parent by δ = acos(w) − θ, i.e. the half-angle of the existing parent
twist minus the lateral swing; geometrically the parent twist that cancels the lateral swing while
keeping the child direction is the azimuth ψ of step 2 (β only equals ψ sin θ for small angles),
so we use ψ, about the parent's bone axis, not the printed ``y`` axis.

Conditioning near full extension.  At φ → 0 the azimuth ψ is undefined and jumps; twisting the
parent by it would flip the upper segment between frames.  The correction is therefore faded with
the (sagittal) flexion: ``α_eff = α · smoothstep((φ_s − φ₀)/(φ₁ − φ₀))``, φ_s = atan2(ŵ·n̂, ŵ·d0),
default φ₀ = 10°, φ₁ = 30°.  Below φ₀ the lateral swing is removed by projection alone (the distal
joint moves by at most L·sin β); above φ₁ the edit is fully pose-preserving.  γ is continuous in
time because ψ is discontinuous only where φ_s ≤ 0, where the weight is zero; the edit is per-frame
(causal), so the streaming editor gives the same result.  Hyperextension (the child on the wrong
side of the hinge, ŵ·n̂ < 0, |ψ| > 90°) is never "fixed" by a ±180° parent twist: the weight is
zero there, flexion is clamped at 0 and the frame is reported.

The edit is idempotent (a second pass finds ψ = 0 and flexion in range) and touches only the
edited segments; NaN samples pass through untouched.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from . import quaternion as qt
from .motion import Motion
from .skeleton import JointKind, Skeleton

if TYPE_CHECKING:  # pragma: no cover
    from .constraints import ConstraintSet

#: Default flexion band (radians) over which the pose-preserving correction fades in.
DEFAULT_CONDITIONING = (np.deg2rad(10.0), np.deg2rad(30.0))


@dataclass
class PairReport:
    """What the edit did to one (parent, child) pair, per frame (arrays of length T)."""

    parent: str
    child: str
    parent_twist: np.ndarray  #: γ applied to the parent (radians)
    lateral_before: np.ndarray  #: β before the edit (radians)
    weight: np.ndarray  #: α_eff per frame
    hyperextended: np.ndarray  #: bool: child on the wrong side of the hinge, flexion clamped at 0
    flexion_clamped: np.ndarray  #: bool: flexion beyond the range's upper limit, clamped
    twist_limited: np.ndarray  #: bool: forearm twist beyond pronation/supination range, limited
    missing: np.ndarray  #: bool: parent or child sample missing, passed through

    def summary(self) -> dict[str, float | int]:
        valid = ~self.missing
        twist = np.abs(np.rad2deg(self.parent_twist[valid]))
        return {
            "frames_edited": int(valid.sum()),
            "missing_frames": int(self.missing.sum()),
            "hyperextended_frames": int(self.hyperextended.sum()),
            "flexion_clamped_frames": int(self.flexion_clamped.sum()),
            "twist_limited_frames": int(self.twist_limited.sum()),
            "ill_conditioned_frames": int(((self.weight < 1.0) & valid).sum()),
            "parent_twist_deg_median": float(np.median(twist)) if twist.size else 0.0,
            "parent_twist_deg_max": float(np.max(twist)) if twist.size else 0.0,
        }


@dataclass
class EditReport:
    """Per-pair reports, ROM-clamped frame counts, and the options used."""

    pairs: dict[str, PairReport] = field(default_factory=dict)
    rom_clamped: dict[str, int] = field(default_factory=dict)
    alpha: float = 1.0
    hinge_axes: dict[str, dict[str, object]] = field(default_factory=dict)

    def summary(self) -> dict[str, object]:
        return {
            "alpha": self.alpha,
            "pairs": {child: r.summary() for child, r in self.pairs.items()},
            "rom_clamped_frames": dict(self.rom_clamped),
            "hinge_axes": self.hinge_axes,
        }


@dataclass
class EditResult:
    """The edited capture (EHMD) and what was done."""

    motion: Motion
    report: EditReport


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def edit_pair(
    parent_q: np.ndarray,
    child_q: np.ndarray,
    skeleton: Skeleton,
    parent: str,
    child: str,
    *,
    alpha: float = 1.0,
    conditioning: tuple[float, float] = DEFAULT_CONDITIONING,
) -> tuple[np.ndarray, np.ndarray, PairReport]:
    """Edit one limb pair; global orientations ``(..., 4)`` in, edited ones out.

    Parameters
    ----------
    parent_q, child_q : global orientations R_p, R_c, shape (T, 4) (any leading shape).
    alpha : split of the correction between parent twist (1: pose preserving) and negation of
        the child's lateral swing (0), see the module docstring.
    conditioning : flexion band (φ₀, φ₁) in radians over which α fades in.

    Returns
    -------
    parent_new, child_new, report
    """
    seg_c = skeleton[child]
    i_p, i_c = skeleton.index(parent), skeleton.index(child)
    v_p = skeleton.bone_axes[i_p]
    v_c = skeleton.bone_axes[i_c]
    d0, h, n = skeleton.hinge_frame(child)
    if abs(float(np.dot(d0, v_p))) < 1.0 - 1e-9:
        raise ValueError(
            f"hinge {child!r}: its rest direction must lie along the parent's bone axis"
        )
    q_rest = skeleton.rest_relative(child)
    lo, hi = seg_c.flexion_range

    missing = qt.is_missing(parent_q) | qt.is_missing(child_q)
    # Work on a copy where missing samples are replaced by the identity, then restore them, so
    # NaN never propagates into valid frames and missing frames come back bit-identical.
    p = np.where(missing[..., None], qt.IDENTITY, parent_q)
    c = np.where(missing[..., None], qt.IDENTITY, child_q)
    p = qt.normalize(p)
    c = qt.normalize(c)

    q_rel = qt.multiply(qt.conjugate(p), c)
    w = qt.rotate(q_rel, v_c)
    wd, wh, wn = w @ d0, w @ h, w @ n
    psi = np.arctan2(wh, wn)
    theta = np.arctan2(np.hypot(wh, wn), wd)  # angle of ŵ from the parent's bone axis
    sagittal = np.arctan2(wn, wd)

    lo_c, hi_c = conditioning
    weight = float(alpha) * _smoothstep((sagittal - lo_c) / (hi_c - lo_c))
    gamma = weight * psi
    p_new = qt.multiply(p, qt.from_axis_angle(v_p, gamma))

    remainder = psi - gamma
    flexion = np.arctan2(np.sin(theta) * np.cos(remainder), np.cos(theta))
    hyperextended = flexion < lo
    flexion_clamped = flexion > hi
    flexion = np.clip(flexion, lo, hi)

    hinge = qt.multiply(qt.from_axis_angle(h, flexion), q_rest)
    twist_limited = np.zeros(flexion.shape, dtype=bool)
    if seg_c.kind == JointKind.HINGE_TWIST:
        residual = qt.multiply(qt.conjugate(hinge), qt.multiply(qt.conjugate(p_new), c))
        tau = qt.twist_angle(residual, v_c)
        t_lo, t_hi = seg_c.twist_range
        twist_limited = (tau < t_lo) | (tau > t_hi)
        child_rel = qt.multiply(hinge, qt.from_axis_angle(v_c, np.clip(tau, t_lo, t_hi)))
    else:
        child_rel = hinge
    c_new = qt.multiply(p_new, child_rel)
    # keep the input's sign convention so time series stay continuous
    p_new = np.where((np.sum(p_new * p, axis=-1) < 0)[..., None], -p_new, p_new)
    c_new = np.where((np.sum(c_new * c, axis=-1) < 0)[..., None], -c_new, c_new)

    # Frames where the parent is not twisted keep their input bits (α = 0, near extension).
    p_out = np.where((missing | (gamma == 0.0))[..., None], parent_q, p_new)
    c_out = np.where(missing[..., None], child_q, c_new)
    zero = np.zeros(flexion.shape)
    report = PairReport(
        parent=parent,
        child=child,
        parent_twist=np.where(missing, 0.0, gamma),
        lateral_before=np.where(missing, np.nan, np.arcsin(np.clip(wh, -1.0, 1.0))),
        weight=np.where(missing, zero, weight),
        hyperextended=hyperextended & ~missing & (theta > 1e-9),
        flexion_clamped=flexion_clamped & ~missing,
        twist_limited=twist_limited & ~missing,
        missing=missing,
    )
    return p_out, c_out, report


def edit_orientations(
    orientations: np.ndarray,
    skeleton: Skeleton,
    *,
    alpha: float = 1.0,
    pairs: Sequence[tuple[str, str]] | None = None,
    constraints: ConstraintSet | None = None,
    clamp_rom: bool = False,
    conditioning: tuple[float, float] = DEFAULT_CONDITIONING,
) -> tuple[np.ndarray, EditReport]:
    """Edit global orientations (T, S, 4); returns a new array and the report.

    Only the segments of the edited pairs (and, with ``clamp_rom``, the ball-joint segments
    clamped into their KCA) change; every other column is returned bit-identical.
    """
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"alpha must be in [0, 1], got {alpha}")
    out = np.array(orientations, dtype=np.float64, copy=True)
    report = EditReport(alpha=float(alpha))
    pairs = list(skeleton.limb_pairs if pairs is None else pairs)
    if clamp_rom:
        report.rom_clamped = _clamp_ball_joints(out, skeleton, constraints, pairs)
    for parent, child in pairs:
        i_p, i_c = skeleton.index(parent), skeleton.index(child)
        out[:, i_p], out[:, i_c], report.pairs[child] = edit_pair(
            out[:, i_p], out[:, i_c], skeleton, parent, child,
            alpha=alpha, conditioning=conditioning,
        )
    return out, report


def _clamp_ball_joints(
    out: np.ndarray,
    skeleton: Skeleton,
    constraints: ConstraintSet | None,
    pairs: Sequence[tuple[str, str]],
) -> dict[str, int]:
    """Clamp the parents of the edited pairs (ball joints) to their KCA border, in place."""
    from .constraints import clamp_to_region, default_constraints

    constraints = constraints if constraints is not None else default_constraints(skeleton)
    counts: dict[str, int] = {}
    for parent, _child in pairs:
        if parent not in constraints:
            continue
        i = skeleton.index(parent)
        j = skeleton.parents[i]
        if j < 0:
            continue
        valid = ~(qt.is_missing(out[:, i]) | qt.is_missing(out[:, j]))
        local = qt.multiply(qt.conjugate(out[valid, j]), out[valid, i])
        clamped = clamp_to_region(local, skeleton, parent, constraints[parent].region)
        changed = np.any(clamped != local, axis=-1)
        counts[parent] = int(changed.sum())
        new = qt.multiply(out[valid, j], clamped)
        column = out[:, i]
        rows = np.flatnonzero(valid)[changed]
        column[rows] = new[changed]
    return counts


def edit_motion(
    motion: Motion,
    *,
    alpha: float = 1.0,
    constraints: ConstraintSet | None = None,
    clamp_rom: bool = False,
    pairs: Sequence[tuple[str, str]] | None = None,
    conditioning: tuple[float, float] = DEFAULT_CONDITIONING,
    hinge_axes: Mapping[str, np.ndarray] | None = None,
) -> EditResult:
    """Edit a capture into kinematically admissible data (EHMD).

    Parameters
    ----------
    motion : the sensor-acquired capture (SHMD); not modified.
    alpha : 1 keeps every joint position (pose preserving, default); 0 negates the lateral
        swing of the child only.
    constraints : KCA/KUA regions (a subject profile's); used by ``clamp_rom``.
    clamp_rom : clamp upper arms/legs that leave their KCA to its border (off by default: the
        paper edits, it does not clip).
    hinge_axes : optional ĥ per child segment (parent frame), e.g. from
        :func:`estimate_hinge_axes`, replacing the skeleton's.

    Returns
    -------
    EditResult with the edited Motion (same frames, segments, channels and metadata; only the
    edited segments' orientations differ) and an :class:`EditReport`.
    """
    skeleton = motion.skeleton
    if hinge_axes:
        skeleton = skeleton.with_segments(
            replace(skeleton[name], hinge_axis=tuple(np.asarray(axis, dtype=float)))
            for name, axis in hinge_axes.items()
        )
    orientations, report = edit_orientations(
        motion.orientations, skeleton, alpha=alpha, pairs=pairs,
        constraints=constraints, clamp_rom=clamp_rom, conditioning=conditioning,
    )
    edited = replace(motion, orientations=orientations)
    return EditResult(motion=edited, report=report)


def estimate_hinge_axes(
    motion: Motion, *, min_swing: float = np.deg2rad(15.0)
) -> dict[str, dict[str, object]]:
    """Estimate each hinge's axis from the data: the axis the child mostly swings about.

    For every frame the shortest swing from the rest direction d0 to ŵ has the axis
    ``d0 × ŵ`` (length sin θ); the hinge axis is the principal direction of these vectors over
    frames with a swing above ``min_swing`` (so near-straight, ill-conditioned frames and twist
    about the bone do not bias it), made perpendicular to d0 and signed like the skeleton's axis.

    Returns
    -------
    dict child → {"axis": (3,) unit vector in the parent frame, "angle_to_defined_deg": float,
    "frames_used": int}; children with fewer than 10 usable frames are omitted.
    """
    skeleton = motion.skeleton
    local = motion.local()
    out: dict[str, dict[str, object]] = {}
    for _parent, child in skeleton.limb_pairs:
        i = skeleton.index(child)
        d0, h_defined, _n = skeleton.hinge_frame(child)
        q = local[:, i]
        valid = ~qt.is_missing(q)
        w = qt.rotate(q[valid], skeleton.bone_axes[i])
        axes = np.cross(d0, w)
        use = np.linalg.norm(axes, axis=-1) > np.sin(min_swing)
        use &= w @ d0 > -0.99
        if use.sum() < 10:
            continue
        a = axes[use]
        _vals, vecs = np.linalg.eigh(a.T @ a)
        axis = vecs[:, -1]
        axis = axis - np.dot(axis, d0) * d0
        axis /= np.linalg.norm(axis)
        if np.dot(axis, h_defined) < 0:
            axis = -axis
        angle = float(np.rad2deg(np.arccos(np.clip(np.dot(axis, h_defined), -1.0, 1.0))))
        out[child] = {"axis": axis, "angle_to_defined_deg": angle, "frames_used": int(use.sum())}
    return out
