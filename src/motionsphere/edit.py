"""The kinematic edit: knees and elbows made hinges while the pose is kept (paper §IV).

For each limb pair (parent p, child c) — (b2, b3), (b4, b5), (b6, b7), (b8, b9) — the child's
bone direction in the parent frame, ŵ = q_rel v̂_c q_rel⁻¹ (eq. 1), should lie in the flexion plane
spanned by the rest direction ``d0`` (the parent's bone axis v̂_p) and the flexion side ``n̂``
(:meth:`~motionsphere.skeleton.Skeleton.hinge_frame`).  Sensor data leaves it out of the plane by
the lateral swing β = asin(ŵ·ĥ).  The edit (docs/mathematics.md):

1. ψ = atan2(ŵ·ĥ, ŵ·n̂) is how far ŵ lies around the parent's bone axis out of the flexion plane.
2. The parent is twisted about its own bone axis, ``R_p' = R_p · rot(v̂_p, γ)`` with
   ``γ = α_eff (ψ − ψ*)``.  Seen from the twisted parent the child direction is
   ``rot(v̂_p, −γ) ŵ``, whose azimuth is ψ − γ; with α_eff = 1 it lies at ψ*, while its world
   direction — hence every joint position — is unchanged (paper step 2, "compensate the negated
   swing by adding upper-segment twist").  ψ* is the azimuth that keeps the lateral swing the
   joint may keep, λ* = clip(β, ±κ(θ)) (see *near full extension*): sin λ* = sin θ sin ψ*;
   where κ = 0 (all flexions beyond 30°) ψ* = 0 and the child ends in the flexion plane.
3. Any remainder is negated by projecting onto the flexion plane (paper step 1, "negate the lateral
   swing"): flexion ``φ' = atan2(sin θ cos(ψ − γ), cos θ)`` with θ the angle between ŵ and v̂_p,
   clamped to the segment's flexion range; the lateral swing ``λ = clip(asin(sin θ sin(ψ − γ)),
   ±κ(θ))`` is kept (λ = 0 beyond 30° of flexion).
4. The child is rebuilt on the hinge: ``R_c' = R_p' · S · Q_rest · rot(v̂_c, τ')`` with S the
   shortest swing from d0 to ``cos λ (cos φ' d0 + sin φ' n̂) + sin λ ĥ`` (``rot(ĥ, φ')`` for
   λ = 0), τ' = 0 for the knee (one DoF) and, for the elbow (hinge + pronation/supination, paper
   §II/§VI), the forearm's measured twist about its own axis relative to the new hinge frame,
   limited to the pronation/supination range.  With α = 1 and τ within range the forearm's world
   orientation is untouched: only the upper arm's twist changes.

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
parent by it would flip the upper segment between frames.  More generally, rotating ŵ about d0
by dγ changes its lateral part ŵ·ĥ by −(ŵ·n̂) dγ: a twist removes lateral swing at the rate
``k = ŵ·n̂`` (≈ sin φ_s, φ_s = atan2(ŵ·n̂, ŵ·d0) the sagittal flexion), which vanishes as the
limb straightens, so removing a lateral bend there takes a parent twist of about 1/k times the
bend (ψ → 90° as φ_s → 0): part of it must either move the distal joint or stay.

It stays up to the joint's *laxity*: ``κ(θ) = κ₀ (1 − S((θ − φ₀)/(φ₁ − φ₀)))`` (S the
smoothstep, default φ₀ = 10°, φ₁ = 30°), κ₀ = 7° by default (a straight knee has a few degrees
of varus–valgus laxity, p95 ≈ 7° in a real walk's optical truth; 7° is also the default
half-width of the KCA's hinge band, so an edited frame lies in the KCA).  A frame whose lateral
swing is within κ is left as it is (parent bits untouched: a twist below 1e-12 rad counts as
none).

The band kept may be centred on the person's own straight limb instead of the hinge plane (a
real knee's straight direction sits a few degrees off it, more under load): with ``lateral_zero``
δ and ζ = clip(δ/κ₀, ±1) (:func:`zero_share`) it is ``κ(θ) [ζ − 1, ζ + 1]`` — δ ± κ₀ near full
extension, the plane beyond φ₁ — in steps 2 and 3 in place of ±κ.  δ is carried by the
skeleton (``Segment.lateral_zero``, 0 where unset): :func:`motionsphere.hinge_fit.fit_hinges`
estimates it from the data (every command does before editing) or a profile gives it.

The excess ``e = |β| − κ`` (beyond the band) is shared between the parent twist and the
child's motion by least squares.  A twist γ leaves ``e − k γ`` (linearized) to be projected
away, which moves the distal joint by L (e − k γ); with the twist penalized by μ, minimizing
``(e − k γ)² + μ² γ²`` gives ``γ = k e / (k² + μ²) = w · e/k``, ``w = k² / (k² + μ²)``
(:func:`twist_share`), and e/k is, to
first order, ψ − ψ*, the twist that removes the excess exactly (step 2).  So
``α_eff = α · w · S((π − φ_s − φ₀)/(φ₁ − φ₀))`` — the last factor fades the twist out again where
ŵ nears the anti-pole (φ_s → 180°, beyond any flexion range), where ψ is undefined too — with
``k = max(ŵ·n̂, 0)`` and ``μ = sin φ₀ · (1 − S(φ_s/φ₀))``: zero twist on the back of the hinge
and at the pole (k = 0), half of the correction where k = μ (φ_s ≈ φ₀/2), all of it from φ₀
on (μ = 0, w = 1).  Between φ₀ and 180° − φ₁ (which contains the flexion ranges, 0–150°) the
edit is therefore fully pose-preserving; below φ₀ the distal joint moves only where |β| > κ,
by about ``L (1 − w)(|β| − κ)``.  Why this μ: the twist needed changes with ŵ at up to 1/k per
radian (|∇ψ| = 1/sin θ, k ≤ sin θ); the share turns that into w/k = k/(k² + μ²), whose largest
value over φ_s is 7.5 (at φ_s ≈ 7°) — about the 1/sin φ₀ = 5.8 of the full twist at φ₀ itself —
so the twist changes at most about 7.5 times as fast as the shank moves relative to the thigh,
however straight the limb (measured ≤ 7.4× on the synthetic walk).

Bounds of the parent twist: |γ| ≤ w |ψ − ψ*| < 90° (where w > 0, ŵ is on the flexion side and
ψ, ψ* lie on the same side of it), and near extension |γ| ≈ w e/k ≤ 7.5 e; its change
between frames is at most ≈ 7.5 times the child's direction change relative to the parent (on
the synthetic walk |γ| ≤ 30°, its rate ≤ 720°/s at p99, in the swing phase, where the knee
itself turns at up to 740°/s).
γ is continuous: wherever w > 0, ψ is continuous (|ψ| < 90°), ψ* is continuous in θ and β, and
ψ − ψ* = 0 from both sides of |β| = κ; w → 0 as k → 0 (the pole and the back of the hinge,
where ψ jumps) while |ψ − ψ*| stays below 90°, so γ → 0 there.  The edit is per-frame
(causal), so the streaming editor gives the same result.  κ is a function of θ, which neither
the parent twist nor the kept swing changes (and projection only lowers), so a second edit
finds nothing left to do.  ``laxity=0`` removes every lateral swing (the paper's strict hinge;
ψ* = 0, and γ ≈ w ψ → 0 at the pole since w ≤ sin²θ/μ²).
Hyperextension (the child on the wrong side of the hinge, ŵ·n̂ < 0, |ψ| > 90°) is never "fixed"
by a ±180° parent twist: the weight is zero there, flexion is clamped at the range's lower end
and the frame is reported.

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

#: Default conditioning band (φ₀, φ₁), radians: below φ₀ the parent twist is penalized (it takes
#: its least-squares share, :func:`twist_share`), over φ₀–φ₁ the laxity fades out.
DEFAULT_CONDITIONING = (np.deg2rad(10.0), np.deg2rad(30.0))

#: Default lateral laxity κ₀ (radians) kept near full extension: the lateral swing a straight
#: knee or elbow may keep (real knees have a few degrees of varus–valgus laxity there: the
#: optical truth of a real level walk shows p95 ≈ 7°), equal to the default half-width of the
#: hinge band of the KCA (``constraints.DEFAULT_LATERAL_TOLERANCE_DEG``), so an edited frame
#: lies in the KCA.
DEFAULT_LAXITY = np.deg2rad(7.0)


def laxity_at(theta: np.ndarray, laxity: float, conditioning: tuple[float, float]) -> np.ndarray:
    """κ(θ) = κ₀ (1 − S((θ − φ₀)/(φ₁ − φ₀))): the lateral swing kept at angle θ from d0.

    Full laxity below φ₀, none beyond φ₁ (S the smoothstep).  A function of θ, the angle of ŵ
    from the parent's bone axis, which neither the parent twist nor keeping ŵ changes — so a
    second edit finds nothing left to do (idempotence).
    """
    lo_c, hi_c = conditioning
    return float(laxity) * (1.0 - _smoothstep((theta - lo_c) / (hi_c - lo_c)))


def zero_share(lateral_zero: float, laxity: float) -> float:
    """ζ = clip(δ/κ₀, −1, 1): where the laxity band sits about the hinge plane.

    The band of lateral swing kept at θ is ``κ(θ) · [ζ − 1, ζ + 1]``: ``[δ − κ₀, δ + κ₀]`` near
    full extension for a knee whose own straight direction lies δ off the hinge plane (|δ| ≤ κ₀),
    shrinking to 0 with κ.  It always contains 0 and scales with κ(θ), so a frame that a second
    edit sees (θ unchanged or lowered, κ unchanged or larger) lies in its band: idempotence.
    """
    if laxity <= 0.0:
        return 0.0
    return float(np.clip(float(lateral_zero) / float(laxity), -1.0, 1.0))


def skeleton_lateral_zero(skeleton: Skeleton, child: str) -> float:
    """δ of ``child`` that the skeleton carries (``Segment.lateral_zero``; 0 where unset)."""
    delta = skeleton[child].lateral_zero
    return 0.0 if delta is None else float(delta)


def twist_share(wn: np.ndarray, sagittal: np.ndarray, phi0: float) -> np.ndarray:
    """w = k² / (k² + μ²): the least-squares share of the correction given to the parent twist.

    ``k = max(ŵ·n̂, 0)`` is the lateral swing a unit twist removes (∂(ŵ·ĥ)/∂γ = −ŵ·n̂) and
    ``μ = sin φ₀ · (1 − S(φ_s/φ₀))`` (S the smoothstep, φ_s the sagittal flexion, φ₀ > 0) the
    twist's penalty: minimizing ``(e − k γ)² + μ² γ²`` over the twist γ for an excess lateral
    swing e gives ``γ = k e / (k² + μ²) = w · e / k``.  μ vanishes from φ₀ on (w = 1 exactly:
    pose preserving); below, the twist takes half of the correction at about φ₀/2.  Zero on
    the back of the hinge (ŵ·n̂ ≤ 0) and at the pole.
    """
    mu = np.sin(phi0) * (1.0 - _smoothstep(sagittal / phi0))
    k = np.maximum(wn, 0.0)
    kk = k * k
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(mu > 0.0, kk / (kk + mu * mu), 1.0)


#: A parent twist below this (radians) is none, and the parent keeps its input bits: the lateral
#: swing is already within κ (ψ and ψ* then differ by rounding only), or the twist's share
#: vanishes (a straight limb, whose ψ is rounding noise).
TWIST_EPSILON = 1e-12


def _parent_twist(weight: np.ndarray, psi: np.ndarray, psi_target: np.ndarray | float
                  ) -> np.ndarray:
    """γ = α_eff (ψ − ψ*), exactly 0 where it is below :data:`TWIST_EPSILON` (a straight limb's
    ψ is rounding noise, and its weight a vanishing share)."""
    g = weight * (psi - psi_target)
    return np.where(np.abs(g) <= TWIST_EPSILON, 0.0, g)


def _hinge_swing(flexion: np.ndarray, kept: np.ndarray, h: np.ndarray, n: np.ndarray
                 ) -> np.ndarray:
    """Shortest swing from d0 to u = cos λ (cos φ d0 + sin φ n̂) + sin λ ĥ (unit quaternions).

    (1 + d0·u, d0 × u) normalized, with d0·u = cos λ cos φ and d0 × u = cos λ sin φ ĥ − sin λ n̂
    (d0 × n̂ = ĥ, d0 × ĥ = −n̂); for λ = 0 it is rot(ĥ, φ).  u ≠ −d0 as |φ| ≤ 150°, |λ| < 90°.
    """
    cl, sl = np.cos(kept), np.sin(kept)
    q = np.concatenate([(1.0 + cl * np.cos(flexion))[..., None],
                        (cl * np.sin(flexion))[..., None] * h - sl[..., None] * n], axis=-1)
    return qt.normalize(q)


def _target_azimuth(sin_beta: np.ndarray, sin_theta: np.ndarray, low: np.ndarray,
                    high: np.ndarray) -> np.ndarray:
    """ψ*: the azimuth about d0 at which ŵ keeps the lateral swing λ* = clip(β, low, high).

    ``[low, high] = κ(θ) · [ζ − 1, ζ + 1]`` contains 0, so |sin λ*| ≤ |sin β| ≤ sin θ.
    sin λ* = sin θ sin ψ*, on the flexion side (cos ψ* ≥ 0): ψ* = atan2(sin λ*,
    √(sin²θ − sin²λ*)).  With κ = 0 it is 0 (the whole swing is removed).
    """
    s = np.clip(sin_beta, np.sin(low), np.sin(high))
    return np.arctan2(s, np.sqrt(np.maximum(sin_theta * sin_theta - s * s, 0.0)))


@dataclass
class PairReport:
    """What the edit did to one (parent, child) pair, per frame (arrays of length T)."""

    parent: str
    child: str
    parent_twist: np.ndarray  #: γ applied to the parent (radians)
    lateral_before: np.ndarray  #: β before the edit (radians)
    lateral_kept: np.ndarray  #: λ, the lateral swing kept near extension (radians, |λ| ≤ κ(θ))
    weight: np.ndarray  #: α_eff per frame
    hyperextended: np.ndarray  #: bool: child on the wrong side of the hinge, flexion clamped at 0
    flexion_clamped: np.ndarray  #: bool: flexion beyond the range's upper limit, clamped
    twist_limited: np.ndarray  #: bool: forearm twist beyond pronation/supination range, limited
    missing: np.ndarray  #: bool: parent or child sample missing, passed through

    def summary(self) -> dict[str, float | int]:
        valid = ~self.missing
        twist = np.abs(np.rad2deg(self.parent_twist[valid]))
        kept = np.abs(np.rad2deg(self.lateral_kept[valid]))
        return {
            "frames_edited": int(valid.sum()),
            "missing_frames": int(self.missing.sum()),
            "hyperextended_frames": int(self.hyperextended.sum()),
            "flexion_clamped_frames": int(self.flexion_clamped.sum()),
            "twist_limited_frames": int(self.twist_limited.sum()),
            "ill_conditioned_frames": int(((self.weight < 1.0) & valid).sum()),
            "parent_twist_deg_median": float(np.median(twist)) if twist.size else 0.0,
            "parent_twist_deg_max": float(np.max(twist)) if twist.size else 0.0,
            "lateral_kept_frames": int((kept > 1e-9).sum()),
            "lateral_kept_deg_max": float(np.max(kept)) if kept.size else 0.0,
        }


@dataclass
class EditReport:
    """Per-pair reports, ROM-clamped frame counts, and the options used."""

    pairs: dict[str, PairReport] = field(default_factory=dict)
    rom_clamped: dict[str, int] = field(default_factory=dict)
    alpha: float = 1.0
    hinge_axes: dict[str, dict[str, object]] = field(default_factory=dict)
    #: set when the edit went through key frames: the selection (JSON-ready) and the mode
    keyframes: dict[str, object] | None = None

    def summary(self) -> dict[str, object]:
        out: dict[str, object] = {
            "alpha": self.alpha,
            "pairs": {child: r.summary() for child, r in self.pairs.items()},
            "rom_clamped_frames": dict(self.rom_clamped),
            "hinge_axes": self.hinge_axes,
        }
        if self.keyframes is not None:
            out["keyframes"] = self.keyframes
        return out


@dataclass
class EditResult:
    """The edited capture (EHMD) and what was done.

    ``full_edit`` is set when ``motion`` was synthesized from edited key frames: the full
    per-frame edit it approximates, for measuring the interpolation artefacts.
    """

    motion: Motion
    report: EditReport
    full_edit: Motion | None = None


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _checked_conditioning(conditioning: tuple[float, float]) -> tuple[float, float]:
    """(φ₀, φ₁) as floats, 0 < φ₀ < φ₁ (the twist's penalty fades out over [0, φ₀]), else
    ValueError.  Shared by the implementations of the edit."""
    lo_c, hi_c = (float(x) for x in conditioning)
    if not 0.0 < lo_c < hi_c:
        raise ValueError(f"conditioning band must satisfy 0 < φ₀ < φ₁, got {conditioning}")
    return lo_c, hi_c


def _checked_hinge_frame(
    skeleton: Skeleton, parent: str, child: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``skeleton.hinge_frame(child)`` → (d0, ĥ, n̂), for a hinge the edit can handle.

    Step 2 twists the parent about its bone axis v̂_p to move ŵ around d0, so d0 must lie along
    v̂_p; otherwise ValueError.  Shared by the three implementations of the edit.
    """
    d0, h, n = skeleton.hinge_frame(child)
    v_p = skeleton.bone_axes[skeleton.index(parent)]
    if abs(float(np.dot(d0, v_p))) < 1.0 - 1e-9:
        raise ValueError(
            f"hinge {child!r}: its rest direction must lie along the parent's bone axis"
        )
    return d0, h, n


def edit_pair_reference(
    parent_q: np.ndarray,
    child_q: np.ndarray,
    skeleton: Skeleton,
    parent: str,
    child: str,
    *,
    alpha: float = 1.0,
    conditioning: tuple[float, float] = DEFAULT_CONDITIONING,
    laxity: float = DEFAULT_LAXITY,
    lateral_zero: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, PairReport]:
    """Edit one limb pair: the readable definition of the edit (module docstring, steps 1–4).

    Whole-array numpy, one line per step of the maths.  The same maths is written twice more,
    for speed: :func:`edit_pair` / :func:`edit_orientations` compute it blockwise with fused
    component arithmetic (:func:`_edit_block`), and :class:`motionsphere.stream.PairKernel`
    on plain floats, one frame at a time.  ``tests/test_bench.py`` compares the blockwise path
    with this one to 1e-12 on random and adversarial input, ``tests/test_stream.py`` the
    scalar one with the blockwise one.

    Parameters
    ----------
    parent_q, child_q : global orientations R_p, R_c, shape (T, 4) (any leading shape).
    alpha : split of the correction between parent twist (1: pose preserving) and negation of
        the child's lateral swing (0), see the module docstring.
    conditioning : (φ₀, φ₁) in radians, 0 < φ₀ < φ₁: below φ₀ the parent twist is penalized
        (:func:`twist_share`), over φ₀–φ₁ the laxity fades out.
    laxity : κ₀, the lateral swing (radians) kept near full extension (module docstring).
    lateral_zero : δ, the lateral swing (radians) of the person's own straight limb
        (``Segment.lateral_zero``): the band kept is κ(θ) [ζ − 1, ζ + 1], ζ =
        :func:`zero_share` (δ ± κ₀ near full extension); 0 centres it on the hinge plane.

    Returns
    -------
    parent_new, child_new, report
    """
    seg_c = skeleton[child]
    i_p, i_c = skeleton.index(parent), skeleton.index(child)
    v_p = skeleton.bone_axes[i_p]
    v_c = skeleton.bone_axes[i_c]
    d0, h, n = _checked_hinge_frame(skeleton, parent, child)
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

    lo_c, hi_c = _checked_conditioning(conditioning)
    # the least-squares share of the twist near extension, and the fade-out approaching the
    # anti-pole (φ_s → 180°)
    weight = (
        float(alpha)
        * twist_share(wn, sagittal, lo_c)
        * _smoothstep((np.pi - sagittal - lo_c) / (hi_c - lo_c))
    )
    # step 2: twist the parent towards ψ*, where ŵ keeps only the lateral swing allowed at θ
    kappa = laxity_at(theta, laxity, conditioning)
    zeta = zero_share(lateral_zero, laxity)
    k_lo, k_hi = kappa * (zeta - 1.0), kappa * (zeta + 1.0)  # the band kept: κ [ζ − 1, ζ + 1]
    psi_target = _target_azimuth(wh, np.hypot(wh, wn), k_lo, k_hi)
    gamma = _parent_twist(weight, psi, psi_target)
    p_new = qt.multiply(p, qt.from_axis_angle(v_p, gamma))

    # step 3: flexion and lateral swing of ŵ seen from the twisted parent; the lateral swing
    # beyond κ(θ) is projected away, the rest kept
    remainder = psi - gamma
    flexion = np.arctan2(np.sin(theta) * np.cos(remainder), np.cos(theta))
    kept = np.clip(np.arcsin(np.clip(np.sin(theta) * np.sin(remainder), -1.0, 1.0)),
                   k_lo, k_hi)
    hyperextended = flexion < lo
    flexion_clamped = flexion > hi
    flexion = np.clip(flexion, lo, hi)

    # step 4: the shortest swing from d0 to cos λ (cos φ' d0 + sin φ' n̂) + sin λ ĥ, then Q_rest
    # (no twist about the bone: for λ = 0 the swing is rot(ĥ, φ'))
    hinge = qt.multiply(_hinge_swing(flexion, kept, h, n), q_rest)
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
        lateral_kept=np.where(missing, np.nan, kept),
        weight=np.where(missing, zero, weight),
        hyperextended=hyperextended & ~missing & (theta > 1e-9),
        flexion_clamped=flexion_clamped & ~missing,
        twist_limited=twist_limited & ~missing,
        missing=missing,
    )
    return p_out, c_out, report


# ---------------------------------------------------------------------------- the fast path
#
# The same edit as :func:`edit_pair_reference`, computed on blocks of frames with every
# quaternion held as four contiguous component arrays (docs/performance.md has the figures):
#
# * Fused component arithmetic: no ``np.stack``/``moveaxis``/``concatenate`` per operation;
#   products with constant quaternions and axes (the rest offset Q_rest, axis-aligned bone and
#   hinge axes) drop the terms that are exactly zero (:func:`_mul`, :func:`_lin`).
# * No normalization pass: ψ, φ_s, θ and the flexion are atan2 of ratios, unchanged when q_rel
#   is scaled; only β (an arcsin) and the outputs need the true scale, applied as factors.
# * No sin/cos (numpy's are ~5× slower than its SIMD tan/atan2 here): rotations by γ and the
#   remainder use the tangent half-angle identities cos x = (1 − t²)/(1 + t²),
#   sin x = 2t/(1 + t²) with t = tan(x/2); the hinge rotation by φ' = atan2(Y, X) uses
#   (cos φ'/2, sin φ'/2) ∝ (ρ + X, Y) and the forearm twist (cos τ/2, sin τ/2) ∝ (|r_w|,
#   sign(r_w) r·v̂_c), so neither angle is formed.  Only clamped or limited frames (rare) take
#   cos/sin of the limit.
# * Blocks of :data:`BLOCK` frames keep the temporaries in the L2 cache; they also bound the
#   extra memory to the output array, the report and a few MB.

#: Frames per block of the fast path (temporaries stay in cache; see docs/performance.md).
BLOCK = 8192

_Comp = float | np.ndarray  # one component: a constant (0.0 terms are skipped) or per-frame values


def _mul(a: _Comp, b: _Comp) -> _Comp:
    """a·b, where a constant 0 or ±1 saves the multiplication."""
    if isinstance(a, float):
        if isinstance(b, float):
            return a * b
        a, b = b, a
    if isinstance(b, float):
        if b == 0.0:
            return 0.0
        if b == 1.0:
            return a
        if b == -1.0:
            return -a
    return a * b


def _lin(*terms: tuple[float, _Comp]) -> _Comp:
    """Σ sign·value over ``(±1, value)`` terms, skipping constant zeros; accumulates in place."""
    const = 0.0
    acc: np.ndarray | None = None
    owned = False
    for sign, value in terms:
        if isinstance(value, float):
            const += sign * value
        elif acc is None:
            acc, owned = (value, False) if sign > 0 else (-value, True)
        elif owned:
            if sign > 0:
                acc += value
            else:
                acc -= value
        else:
            acc, owned = (acc + value if sign > 0 else acc - value), True
    if acc is None:
        return const
    return acc + const if const != 0.0 else acc


def _qmul(p: tuple[_Comp, ...], q: tuple[_Comp, ...],
          parts: tuple[int, ...] = (0, 1, 2, 3)) -> tuple[_Comp, ...]:
    """Hamilton product ``p q`` on components (constants allowed); only the ``parts`` asked."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    m = _mul
    rows = (
        lambda: _lin((1, m(pw, qw)), (-1, m(px, qx)), (-1, m(py, qy)), (-1, m(pz, qz))),
        lambda: _lin((1, m(pw, qx)), (1, m(px, qw)), (1, m(py, qz)), (-1, m(pz, qy))),
        lambda: _lin((1, m(pw, qy)), (-1, m(px, qz)), (1, m(py, qw)), (1, m(pz, qx))),
        lambda: _lin((1, m(pw, qz)), (1, m(px, qy)), (-1, m(py, qx)), (1, m(pz, qw))),
    )
    return tuple(rows[k]() for k in parts)


def _axis_quat(c: _Comp, s: _Comp, axis: tuple[float, float, float]) -> tuple[_Comp, ...]:
    """(c, s · axis): a rotation about a constant axis from its half-angle cosine and sine."""
    return (c, *(_mul(s, a) for a in axis))


def _conj(q: tuple[_Comp, ...]) -> tuple[_Comp, ...]:
    return (q[0], *(_mul(-1.0, x) for x in q[1:]))


def _half_angle(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(cos x, sin x) from t = tan(x/2)."""
    t2 = t * t
    d = 1.0 / (1.0 + t2)
    return (1.0 - t2) * d, (t + t) * d


def _consts(v: np.ndarray) -> tuple[float, ...]:
    """A constant vector as floats, rounding noise (|x| < 1e-15) made exact zeros so that the
    terms it multiplies vanish."""
    return tuple(0.0 if abs(x) < 1e-15 else float(x) for x in np.asarray(v, dtype=np.float64))


# ŵ = q v̂ q⁻¹ = M(q) v̂ / |q|² with M homogeneous quadratic in q (so an unnormalized q_rel can be
# used): monomials q_a q_b and the coefficients K[i, j, m] of M_ij over them.
_MONOMIALS = ((0, 0), (1, 1), (2, 2), (3, 3), (0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))
_K = np.zeros((3, 3, 10))
for (_i, _j), _terms in {
    (0, 0): {0: 1, 1: 1, 2: -1, 3: -1}, (1, 1): {0: 1, 1: -1, 2: 1, 3: -1},
    (2, 2): {0: 1, 1: -1, 2: -1, 3: 1}, (0, 1): {7: 2, 6: -2}, (0, 2): {8: 2, 5: 2},
    (1, 0): {7: 2, 6: 2}, (1, 2): {9: 2, 4: -2}, (2, 0): {8: 2, 5: -2}, (2, 1): {9: 2, 4: 2},
}.items():
    for _m, _v in _terms.items():
        _K[_i, _j, _m] = _v


@dataclass(frozen=True)
class _Hinge:
    """Constants of one limb pair for the fast path (names as in :func:`edit_pair_reference`)."""

    v_p: tuple[float, float, float]
    v_c: tuple[float, float, float]
    h: tuple[float, float, float]
    minus_n: tuple[float, float, float]
    q_rest: tuple[float, float, float, float]
    #: ŵ·d0, ŵ·ĥ, ŵ·n̂ times |q_rel|²: per row, the (monomial, coefficient) terms
    w_terms: tuple[tuple[tuple[int, float], ...], ...]
    lo: float
    hi: float
    c_lo: float
    c_hi: float
    c_scale: float
    laxity: float
    zeta: float
    alpha: float
    twist: bool
    t_lo: float
    t_hi: float

    @classmethod
    def of(cls, skeleton: Skeleton, parent: str, child: str, alpha: float,
           conditioning: tuple[float, float], laxity: float = DEFAULT_LAXITY,
           lateral_zero: float = 0.0) -> _Hinge:
        seg_c = skeleton[child]
        i_p, i_c = skeleton.index(parent), skeleton.index(child)
        v_p, v_c = skeleton.bone_axes[i_p], skeleton.bone_axes[i_c]
        d0, h, n = _checked_hinge_frame(skeleton, parent, child)
        coef = np.einsum("ai,j,ijm->am", np.stack([d0, h, n]), v_c, _K)
        w_terms = tuple(
            tuple((m, c) for m, c in enumerate(_consts(row)) if c != 0.0) for row in coef
        )
        lo_c, hi_c = _checked_conditioning(conditioning)
        t_lo, t_hi = seg_c.twist_range
        return cls(
            v_p=_consts(v_p), v_c=_consts(v_c), h=_consts(h), minus_n=_consts(-n),
            q_rest=_consts(skeleton.rest_relative(child)), w_terms=w_terms,
            lo=float(seg_c.flexion_range[0]), hi=float(seg_c.flexion_range[1]),
            c_lo=float(lo_c), c_hi=float(hi_c), c_scale=1.0 / (hi_c - lo_c),
            laxity=float(laxity), zeta=zero_share(lateral_zero, laxity),
            alpha=float(alpha),
            twist=seg_c.kind == JointKind.HINGE_TWIST, t_lo=float(t_lo), t_hi=float(t_hi),
        )


def _edit_block(
    g: _Hinge,
    p: tuple[np.ndarray, ...],
    c: tuple[np.ndarray, ...],
    rep: dict[str, np.ndarray],
) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """The edit of one pair on one block: component arrays in, component arrays out.

    ``p``/``c`` are the four components of R_p, R_c (contiguous, any positive scale); ``rep``
    holds the block's slices of the report arrays, filled in place.  Steps as in the module
    docstring; each has its line in :func:`edit_pair_reference`.
    """
    p0, p1, p2, p3 = p
    c0, c1, c2, c3 = c
    np2 = p0 * p0 + p1 * p1 + p2 * p2 + p3 * p3
    nc2 = c0 * c0 + c1 * c1 + c2 * c2 + c3 * c3
    k2 = np2 * nc2  # |q_rel|²: NaN for a NaN sample, 0 for an all-zero one
    missing = np.less_equal(k2, 0.0, out=rep["missing"])
    np.logical_or(missing, np.isnan(k2), out=missing)
    # q_rel = R_p⁻¹ R_c, unnormalized (scale |R_p||R_c|); ŵ·d0, ŵ·ĥ, ŵ·n̂ times |q_rel|² (eq. 1)
    r = (
        p0 * c0 + p1 * c1 + p2 * c2 + p3 * c3,
        p0 * c1 - p1 * c0 - p2 * c3 + p3 * c2,
        p0 * c2 + p1 * c3 - p2 * c0 - p3 * c1,
        p0 * c3 - p1 * c2 + p2 * c1 - p3 * c0,
    )
    mono: dict[int, np.ndarray] = {}
    for row in g.w_terms:
        for m, _ in row:
            if m not in mono:
                a, b = _MONOMIALS[m]
                mono[m] = r[a] * r[b]
    wd, wh, wn = (
        np.broadcast_to(np.asarray(x, dtype=np.float64), p0.shape) if isinstance(x, float) else x
        for x in (_lin(*((1, _mul(mono[m], k)) for m, k in row)) for row in g.w_terms)
    )
    np.arcsin(np.clip(wh / k2, -1.0, 1.0), out=rep["lateral_before"])  # β
    rperp = np.sqrt(wh * wh + wn * wn)  # sin θ (times |q_rel|²)
    # step 1 and the conditioning weight α_eff = α w, w the least-squares share of the twist
    # (twist_share: k = ŵ·n̂ ≥ 0, its penalty faded out by φ₀)
    psi = np.arctan2(wh, wn)
    sagittal = np.arctan2(wn, wd)
    weight = rep["weight"]
    weight[...] = twist_share(wn / k2, sagittal, g.c_lo)
    # ... and the fade-out towards the anti-pole: smoothstep((π − φ_s − φ₀)/(φ₁ − φ₀))
    z = np.subtract(np.pi - g.c_lo, sagittal, out=sagittal)
    z *= g.c_scale
    np.clip(z, 0.0, 1.0, out=z)
    weight *= z * z * (3.0 - (z + z))
    if g.alpha != 1.0:
        weight *= g.alpha
    # step 2: γ = α_eff (ψ − ψ*) and rot(v̂_p, γ) = (cg, sg v̂_p); ψ* keeps the laxity κ(θ)
    gamma = rep["parent_twist"]
    kept = rep["lateral_kept"]
    if g.laxity > 0.0:
        kappa = laxity_at(np.arctan2(rperp, wd), g.laxity, (g.c_lo, g.c_hi))
        k_lo, k_hi = kappa * (g.zeta - 1.0), kappa * (g.zeta + 1.0)  # κ [ζ − 1, ζ + 1]
        inv_k2 = 1.0 / k2
        gamma[...] = _parent_twist(weight, psi, _target_azimuth(wh * inv_k2, rperp * inv_k2,
                                                                 k_lo, k_hi))
    else:  # ψ* = 0: the whole swing goes (a twist below TWIST_EPSILON still counts as none)
        gamma[...] = _parent_twist(weight, psi, 0.0)
    cg, sg = _half_angle(np.tan(0.25 * gamma))
    # step 3: φ' = atan2(sin θ cos(ψ − γ), cos θ), clamped to the flexion range; the lateral
    # swing λ = clip(asin(sin θ sin(ψ − γ)), ±κ) is kept
    cr, sr = _half_angle(np.tan(0.5 * (psi - gamma)))
    y = rperp * cr  # sin θ cos(ψ − γ)
    if g.laxity > 0.0:
        np.clip(np.arcsin(np.clip(rperp * sr * inv_k2, -1.0, 1.0)), k_lo, k_hi, out=kept)
    else:
        kept[...] = 0.0
    flexion = np.arctan2(y, wd)
    hyper = flexion < g.lo
    np.logical_and(hyper, rperp > 1e-9 * wd, out=rep["hyperextended"])  # and θ > 1e-9
    over = np.greater(flexion, g.hi, out=rep["flexion_clamped"])
    # step 4: hinge = rot(ĥ, φ') Q_rest with (cos φ'/2, sin φ'/2) ∝ (ρ + wd, y)
    ch = np.sqrt(y * y + wd * wd)
    ch += wd
    n2 = ch * ch + y * y
    inv = 1.0 / np.sqrt(n2)
    ch *= inv
    sh = y * inv
    fix = np.flatnonzero(hyper | over | (n2 == 0.0))
    if fix.size:  # at a limit; or ŵ = ±ĥ exactly, where φ' = atan2(0, 0) = 0
        half = np.where(hyper[fix], 0.5 * g.lo, np.where(over[fix], 0.5 * g.hi, 0.0))
        ch[fix] = np.cos(half)
        sh[fix] = np.sin(half)
    if g.laxity > 0.0:
        # the shortest swing from d0 to cos λ (cos φ' d0 + sin φ' n̂) + sin λ ĥ, from the
        # half angle (ch, sh) of φ': (1 + cos λ cos φ', cos λ sin φ' ĥ − sin λ n̂), normalized
        cl, sl = np.cos(kept), np.sin(kept)
        cf = ch * ch - sh * sh
        sf = ch * sh
        sf += sf
        sw = cl * sf
        qw = 1.0 + cl * cf
        qn = 1.0 / np.sqrt(qw * qw + sw * sw + sl * sl)  # ĥ ⟂ n̂, both unit
        qw *= qn
        sw *= qn
        sl *= qn
        swing = (qw, *(_lin((1, _mul(sw, hk)), (1, _mul(sl, nk)))
                       for hk, nk in zip(g.h, g.minus_n, strict=True)))
        hinge = _qmul(swing, g.q_rest)
    else:
        hinge = _qmul(_axis_quat(ch, sh, g.h), g.q_rest)
    if g.twist:
        # forearm twist τ about v̂_c of rot(ĥ, φ')⁻¹ rot(v̂_p, γ)⁻¹ q_rel, limited to its range
        need = (0,) + tuple(k + 1 for k in range(3) if g.v_c[k] != 0.0)
        res = dict(zip(need, _qmul(_conj(hinge), _qmul(_conj(_axis_quat(cg, sg, g.v_p)), r),
                                   parts=need), strict=True))
        rw = res[0]
        rs = _lin(*((1, _mul(res[k], g.v_c[k - 1])) for k in need[1:]))
        b = np.where(rw < 0.0, -rs, rs)  # (a, b) ∝ (cos τ/2, sin τ/2), a ≥ 0
        a = np.abs(rw)
        nt = np.sqrt(a * a + b * b)
        lo2, hi2 = 0.5 * g.t_lo, 0.5 * g.t_hi
        below = b * np.cos(lo2) < a * np.sin(lo2)  # τ/2 < τ_lo/2, both in [−90°, 90°]
        above = b * np.cos(hi2) > a * np.sin(hi2)
        limited = np.logical_or(below, above, out=rep["twist_limited"])
        inv = 1.0 / nt
        a *= inv
        b *= inv
        fix = np.flatnonzero(limited | (nt == 0.0))
        if fix.size:  # limited; or no twist defined (τ = atan2(0, 0) = 0)
            tau = np.where(below[fix], g.t_lo, np.where(above[fix], g.t_hi, 0.0))
            a[fix] = np.cos(0.5 * tau)
            b[fix] = np.sin(0.5 * tau)
        child_rel = _qmul(hinge, _axis_quat(a, b, g.v_c))
    else:
        rep["twist_limited"][...] = False
        child_rel = hinge
    # R_p' = R_p rot(v̂_p, γ)/|R_p|, except that γ = 0 keeps the input bits (factor exactly 1);
    # R_c' = R_p' child_rel, rescaled to unit where R_p' kept the input's scale
    ip = 1.0 / np.sqrt(np2)
    straight = gamma == 0.0
    p_new = _qmul(p, _axis_quat(np.where(straight, 1.0, cg * ip), sg * ip, g.v_p))
    scale = np.where(straight, ip, 1.0)
    c_new = _qmul(p_new, tuple(_mul(x, scale) for x in child_rel))
    # R_p'·R_p = cos(γ/2)|R_p| ≥ 0 always; R_c' takes the input's hemisphere
    flip = np.where(c_new[0] * c0 + c_new[1] * c1 + c_new[2] * c2 + c_new[3] * c3 < 0.0,
                    -1.0, 1.0)
    c_new = tuple(x * flip for x in c_new)
    bad = np.flatnonzero(missing | (k2 == np.inf))
    if bad.size:
        # missing samples pass through; non-finite ones come out NaN, as in the reference
        p_new = tuple(np.array(x, dtype=np.float64) for x in p_new)
        keep, nan = bad[missing[bad]], bad[~missing[bad]]
        for k in range(4):
            p_new[k][keep], c_new[k][keep] = p[k][keep], c[k][keep]
            p_new[k][nan] = c_new[k][nan] = np.nan
        gamma[keep] = weight[keep] = 0.0
        gamma[nan] = weight[nan] = np.nan
        rep["lateral_before"][bad] = np.nan
        kept[bad] = np.nan
        for key in ("hyperextended", "flexion_clamped", "twist_limited"):
            rep[key][bad] = False
    return p_new, c_new


def _new_report_arrays(n: int) -> dict[str, np.ndarray]:
    return {
        "parent_twist": np.empty(n), "lateral_before": np.empty(n), "lateral_kept": np.empty(n),
        "weight": np.empty(n),
        "hyperextended": np.empty(n, dtype=bool), "flexion_clamped": np.empty(n, dtype=bool),
        "twist_limited": np.empty(n, dtype=bool), "missing": np.empty(n, dtype=bool),
    }


def _edit_columns(
    out: np.ndarray,
    pairs: Sequence[tuple[int, int, _Hinge]],
    reports: Sequence[dict[str, np.ndarray]],
    start: int,
    stop: int,
) -> None:
    """Edit frames ``start:stop`` of ``out`` (T, S, 4) in place, pair after pair."""
    block = out[start:stop]
    for (i_p, i_c, g), rep in zip(pairs, reports, strict=True):
        # One pass reads both segments (adjacent in a frame: one cache line) into a compact
        # (2, 4, n) component array; eight strided column reads of the block would each touch
        # every cache line of it again.
        columns = slice(i_p, i_p + 2) if i_c == i_p + 1 else [i_p, i_c]
        comps = block[:, columns].transpose(1, 2, 0).copy()
        with np.errstate(all="ignore"):  # NaN/inf samples are dealt with explicitly
            p_new, c_new = _edit_block(g, tuple(comps[0]), tuple(comps[1]),
                                       {k: v[start:stop] for k, v in rep.items()})
        for k in range(4):
            comps[0, k] = p_new[k]
            comps[1, k] = c_new[k]
        block[:, columns] = comps.transpose(2, 0, 1)


def edit_pair(
    parent_q: np.ndarray,
    child_q: np.ndarray,
    skeleton: Skeleton,
    parent: str,
    child: str,
    *,
    alpha: float = 1.0,
    conditioning: tuple[float, float] = DEFAULT_CONDITIONING,
    laxity: float = DEFAULT_LAXITY,
    lateral_zero: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, PairReport]:
    """Edit one limb pair; global orientations ``(..., 4)`` in, edited ones out.

    The fast path: same parameters and results (to rounding) as :func:`edit_pair_reference`.

    Parameters
    ----------
    parent_q, child_q : global orientations R_p, R_c, shape (T, 4) (any leading shape).
    alpha : split of the correction between parent twist (1: pose preserving) and negation of
        the child's lateral swing (0), see the module docstring.
    conditioning : (φ₀, φ₁) in radians, as in :func:`edit_pair_reference`.
    laxity : κ₀, the lateral swing kept near full extension (radians; 0 removes it all).
    lateral_zero : δ of the person's straight limb (radians), as in :func:`edit_pair_reference`.

    Returns
    -------
    parent_new, child_new, report
    """
    parent_q = np.asarray(parent_q, dtype=np.float64)
    child_q = np.asarray(child_q, dtype=np.float64)
    shape = np.broadcast_shapes(parent_q.shape, child_q.shape)
    both = np.stack(np.broadcast_arrays(parent_q, child_q), axis=-2).reshape(-1, 2, 4)
    g = _Hinge.of(skeleton, parent, child, alpha, conditioning, laxity, lateral_zero)
    rep = _new_report_arrays(both.shape[0])
    for start in range(0, both.shape[0], BLOCK):
        _edit_columns(both, [(0, 1, g)], [rep], start, start + BLOCK)
    report = PairReport(parent=parent, child=child,
                        **{k: v.reshape(shape[:-1]) for k, v in rep.items()})
    return both[:, 0].reshape(shape), both[:, 1].reshape(shape), report


def edit_orientations(
    orientations: np.ndarray,
    skeleton: Skeleton,
    *,
    alpha: float = 1.0,
    pairs: Sequence[tuple[str, str]] | None = None,
    constraints: ConstraintSet | None = None,
    clamp_rom: bool = False,
    conditioning: tuple[float, float] = DEFAULT_CONDITIONING,
    laxity: float = DEFAULT_LAXITY,
    lateral_zero: Mapping[str, float] | None = None,
    block: int = BLOCK,
) -> tuple[np.ndarray, EditReport]:
    """Edit global orientations (T, S, 4); returns a new array and the report.

    Only the segments of the edited pairs (and, with ``clamp_rom``, the ball-joint segments
    clamped into their KCA) change; every other column is returned bit-identical.  Frames are
    processed in blocks of ``block`` (copy, then edit every pair in cache); the edit is per
    frame, so the result does not depend on ``block``.  Extra memory: the output array, the
    report (29 bytes per frame and pair) and a few MB of temporaries.  ``lateral_zero``: δ per
    child (radians; absent children: the skeleton's
    :func:`skeleton_lateral_zero`), see :func:`edit_pair_reference`.
    """
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"alpha must be in [0, 1], got {alpha}")
    src = np.asarray(orientations, dtype=np.float64)
    if src.ndim != 3 or src.shape[-1] != 4:
        raise ValueError(f"orientations must have shape (T, S, 4), got {src.shape}")
    block = max(1, int(block))
    pairs = list(skeleton.limb_pairs if pairs is None else pairs)
    hinges = [
        (skeleton.index(p), skeleton.index(c),
         _Hinge.of(skeleton, p, c, alpha, conditioning, laxity,
                   (lateral_zero or {}).get(c, skeleton_lateral_zero(skeleton, c))))
        for p, c in pairs
    ]
    n = src.shape[0]
    reports = [_new_report_arrays(n) for _ in pairs]
    out = np.empty(src.shape)
    report = EditReport(alpha=float(alpha))
    if clamp_rom:
        out[...] = src
        report.rom_clamped = _clamp_ball_joints(out, skeleton, constraints, pairs)
    for start in range(0, n, block):
        if not clamp_rom:
            out[start:start + block] = src[start:start + block]
        _edit_columns(out, hinges, reports, start, start + block)
    for (parent, child), rep in zip(pairs, reports, strict=True):
        report.pairs[child] = PairReport(parent=parent, child=child, **rep)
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
    laxity: float = DEFAULT_LAXITY,
    lateral_zero: Mapping[str, float] | None = None,
    hinge_axes: Mapping[str, np.ndarray] | None = None,
    check_fit: bool = True,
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
    hinge_axes : optional ĥ per child segment (parent frame), replacing the skeleton's (to
        use the whole hinge the data shows — axis, side and zero — pass the motion of
        :func:`motionsphere.hinge_fit.fit_hinges` instead).
    lateral_zero : δ per child segment (radians): the lateral swing of the person's own
        straight limb, around which the laxity is kept near full extension
        absent children take the skeleton's (``Segment.lateral_zero``, which
        :func:`motionsphere.hinge_fit.fit_hinges` estimates from the data; 0 if unset).
    check_fit : first check that the skeleton's hinges fit the data
        (:func:`motionsphere.hinge_fit.require_hinge_fit`); False skips the check.

    Returns
    -------
    EditResult with the edited Motion (same frames, segments, channels and metadata; only the
    edited segments' orientations differ) and an :class:`EditReport`.

    Raises
    ------
    HingeFitError
        With ``check_fit``, where a knee or elbow of the skeleton does not fit the data
        (flexion mostly on the wrong side, or the data's axis far from the skeleton's): the
        edit would make such data worse.
    """
    skeleton = motion.skeleton
    if hinge_axes:
        skeleton = skeleton.with_segments(
            replace(skeleton[name], hinge_axis=tuple(np.asarray(axis, dtype=float)))
            for name, axis in hinge_axes.items()
        )
    if check_fit:
        from .hinge_fit import require_hinge_fit

        require_hinge_fit(replace(motion, skeleton=skeleton), constraints, pairs)
    orientations, report = edit_orientations(
        motion.orientations, skeleton, alpha=alpha, pairs=pairs,
        constraints=constraints, clamp_rom=clamp_rom, conditioning=conditioning,
        laxity=laxity, lateral_zero=lateral_zero,
    )
    edited = replace(motion, orientations=orientations)
    return EditResult(motion=edited, report=report)
