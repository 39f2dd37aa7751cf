"""Does the skeleton's hinge model fit this capture, and what hinge does the data show?

The edit (:mod:`motionsphere.edit`) makes each knee and elbow a hinge about the skeleton's axis
ĥ, flexing towards n̂ = ĥ × d0 from the straight limb d0 (:meth:`Skeleton.hinge_frame`).
When the skeleton's segment frames are not the data's — a knee axis of the wrong sign, an elbow
axis a quarter turn off — the edit twists every upper segment by up to 180° and clamps every
flexion at zero: it makes the data much worse and nothing in its output says so.  This module
looks at the data first.

Notation: ŵ is the child bone direction in the parent frame (eq. 1), θ its angle from d0, and a
*flexed* frame one with θ > :data:`MIN_SWING_DEG` (near the straight limb the flexion direction is
lost in noise).  For a hinge, the swing axis ``d0 × ŵ`` (length sin θ) of every flexed frame is
``± sin θ ĥ``; its principal direction over the flexed frames is the data's hinge axis, and the
ratio of the two largest eigenvalues of ``Σ (d0 × ŵ)(d0 × ŵ)ᵀ`` says how clearly the data shows
one axis (1 for isotropic scatter, large for a hinge).

The fit check (:func:`check_hinge_fit`), per hinge pair, with these documented thresholds:

* at least :data:`MIN_FLEXED_FRAMES` flexed frames, else the pair is not judged (too little
  flexion to tell);
* **wrong side** — at least :data:`WRONG_SIDE_FRACTION` of the flexed frames lie behind the
  flexion side (ŵ·n̂ < 0): a knee or elbow flexes one way only, so the skeleton's axis has the
  wrong sign (a real TotalCapture knee under a flipped axis gives 99.9 %; isotropic noise ~50 %);
* **axis** — where the data shows one axis (eigenvalue ratio at least :data:`AXIS_DOMINANCE`),
  it lies more than :data:`AXIS_MISFIT_DEG` from the skeleton's (sign ignored): e.g. an axis
  turned 90° about the bone.  Soft-tissue twist that grows with flexion and sensor misalignment
  tilt the data's axis by 6–27° on the realistic synthetic captures, so 45° leaves room for them
  and still catches a quarter turn.

A pair that fails either is a misfit: :func:`require_hinge_fit` raises
:class:`~motionsphere.errors.HingeFitError`, which :func:`~motionsphere.edit.edit_motion` does
unless called with ``check_fit=False``.

The estimate (:func:`estimate_hinges`) replaces, per pair, what the data can tell:

* **axis** — the data's principal swing axis (above), independent of the skeleton's axis;
* **flexion side** — its sign is chosen so that the median of ŵ·n̂ over flexed frames is
  positive (most flexion positive), so a flipped skeleton is repaired;
* **frame axis** — motion-capture skeletons define segment frames anatomically, with the bone
  and the flexion axis along frame axes; where the frames are such (the straight limb d0 lies
  along a parent frame axis), the data is not an exact hinge (lateral RMS about its own axis
  above :data:`EXACT_HINGE_DEG`: soft tissue, misalignment) and a parent frame axis
  perpendicular to the bone lies within :data:`FRAME_AXIS_DEG` of the data's, that frame axis is
  used: the data's own axis is biased by the sensor errors by more than that prior is (in other
  frames the data's axis is used as it is);
* **zero** (the straight limb) — estimated where the data shows the limb straight: if at least
  :data:`ZERO_MIN_FRAMES` frames lie within :data:`ZERO_WINDOW_DEG` of the skeleton's zero (d0),
  the data's lowest sustained flexion (minimum of a 5-frame running median, in time order) is
  the straight limb if it lies beyond the skeleton's zero by more than
  :data:`ZERO_DEADBAND_DEG` (noise) and less than :data:`ZERO_WINDOW_DEG`; otherwise the
  skeleton's zero is kept — data that stays above it (a walk never quite straightens the knee)
  does not show where the straight limb is, and moving the zero up would clamp those frames.
  The zero can be estimated alone, in the skeleton's hinge frame (``axes=False``): the command
  line does that by default, the axis and side only with ``--estimate-axes``;
* **lateral zero** δ (the lateral swing of the person's own straight limb, about which the edit
  keeps the laxity near full extension and the default KCA band is centred; a real knee's
  straight direction sits a few degrees off any hinge plane) — the median lateral swing
  β = asin(ŵ·ĥ) over the frames whose flexion from d0 is below the edit's φ₀ (10°), limited to
  the laxity κ₀ (7°) and rounded to :data:`LATERAL_ZERO_STEP_DEG`; 0 (``"skeleton"``) with
  fewer than :data:`ZERO_MIN_FRAMES` such frames.  A profile's ``lateral_zero_deg`` wins over
  the estimate (``"profile"``).  Why the rounding: the estimate on an edited capture must give
  the same δ, so that a second edit changes nothing.  The edit leaves every frame within the
  band δ ± κ₀ as it is and puts the others on the band's edge on their own side of δ, which
  keeps the median as long as the set of frames stays the same — a frame leaves it only where
  the parent twist raises its flexion past φ₀.  On the synthetic walks (seeds 0–4, 30 s) the
  set stays the same and the median moves by < 1e-13° (rounding); the step absorbs such
  noise (and a rare frame crossing φ₀), so the rounded δ is the same unless the median lies
  that close to a rounding boundary.

:func:`apply_hinges` returns the adjusted skeleton: each child's ``hinge_axis`` replaced and
its flexion range starting at the estimated zero (the edit measures flexion from the parent's
bone axis, about which it twists the parent, so the straight limb enters as the lower end of the
flexion range; the default KCA band follows it), so every module that takes the skeleton — edit,
constraints, Motion-sphere, metrics — sees the same hinge.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from .edit import DEFAULT_CONDITIONING, DEFAULT_LAXITY
from .errors import HingeFitError
from .motion import Motion
from .skeleton import Skeleton

if TYPE_CHECKING:  # pragma: no cover
    from .constraints import ConstraintSet

__all__ = [
    "AXIS_DOMINANCE",
    "AXIS_MISFIT_DEG",
    "EXACT_HINGE_DEG",
    "FRAME_AXIS_DEG",
    "MIN_FLEXED_FRAMES",
    "MIN_SWING_DEG",
    "WRONG_SIDE_FRACTION",
    "ZERO_DEADBAND_DEG",
    "ZERO_MIN_FRAMES",
    "ZERO_WINDOW_DEG",
    "HingeEstimate",
    "HingeFinding",
    "apply_hinges",
    "check_hinge_fit",
    "estimate_hinges",
    "fit_and_check",
    "fit_hinges",
    "misfits",
    "require_hinge_fit",
]

#: A frame is *flexed* when the child lies more than this from the straight limb d0 (degrees).
MIN_SWING_DEG = 15.0
#: Fewer flexed frames than this: the pair is neither judged nor estimated.
MIN_FLEXED_FRAMES = 30
#: Misfit when at least this fraction of the flexed frames lies on the wrong side of the hinge.
WRONG_SIDE_FRACTION = 0.75
#: The data shows one hinge axis when the largest eigenvalue of the swing-axis scatter is at
#: least this many times the second (isotropic scatter gives about 1).
AXIS_DOMINANCE = 4.0
#: Misfit when the data's hinge axis lies more than this from the skeleton's (degrees).
AXIS_MISFIT_DEG = 45.0
#: Data whose lateral RMS about its own axis is below this (degrees) is an exact hinge: its
#: axis is used as it is, never replaced by a frame axis.
EXACT_HINGE_DEG = 1.0
#: A parent frame axis within this of the data's axis (degrees) is taken as the hinge axis.
FRAME_AXIS_DEG = 40.0
#: The zero is estimated from frames within this of the skeleton's zero (degrees) ...
ZERO_WINDOW_DEG = 10.0
#: ... when at least this many frames lie there ...
ZERO_MIN_FRAMES = 10
#: ... and moved only when the data's straight limb lies beyond it by more than this (degrees).
ZERO_DEADBAND_DEG = 1.0
_ZERO_MEDIAN_FRAMES = 5
#: The lateral zero δ is rounded to this (degrees): a re-estimate on edited data gives the
#: same δ (module docstring), so editing an edited capture changes nothing.
LATERAL_ZERO_STEP_DEG = 0.1


@dataclass(frozen=True)
class HingeFinding:
    """The fit check of one hinge pair (:func:`check_hinge_fit`).

    ``wrong_side_fraction`` and ``kua_fraction`` are fractions of the flexed frames;
    ``data_axis_angle_deg`` is the angle (sign ignored) between the data's axis and the
    skeleton's, None where the data shows no single axis.  ``problems`` is empty when it fits.
    """

    parent: str
    child: str
    checked: bool
    flexed_frames: int
    wrong_side_fraction: float | None
    kua_fraction: float | None
    data_axis_angle_deg: float | None
    problems: tuple[str, ...] = ()

    @property
    def fits(self) -> bool:
        return not self.problems

    def to_dict(self) -> dict[str, Any]:
        return {
            "fits": self.fits, "checked": self.checked, "flexed_frames": self.flexed_frames,
            "wrong_side_fraction": self.wrong_side_fraction, "kua_fraction": self.kua_fraction,
            "data_axis_angle_deg": self.data_axis_angle_deg, "problems": list(self.problems),
        }


@dataclass(frozen=True)
class HingeEstimate:
    """What hinge the data of one pair shows (:func:`estimate_hinges`).

    ``axis`` is the hinge axis to use (parent frame, unit, ⟂ d0), ``data_axis`` the data's own
    principal axis with the same sign (the skeleton's where the data shows none);
    ``axis_source`` is ``"data"`` or ``"skeleton"`` (only the zero estimated), ``frame_axis``
    tells whether ``axis`` is a parent frame axis taken for it.  ``flipped``: the data flexes
    about the opposite of the skeleton's axis.  ``zero_deg`` is the straight limb's flexion
    measured from d0 in the new hinge frame (0 when the skeleton's is kept) and
    ``zero_source`` ``"data"`` or ``"skeleton"``, with the reason.  ``lateral_zero_deg`` is δ,
    the straight limb's lateral swing about the hinge plane, ``lateral_zero_source``
    ``"data"``, ``"profile"`` (given, kept) or ``"skeleton"`` (too few straight frames: 0).
    """

    child: str
    axis: np.ndarray
    data_axis: np.ndarray
    frame_axis: bool
    axis_source: str
    angle_to_skeleton_deg: float
    flipped: bool
    lateral_rms_deg: float
    zero_deg: float
    zero_source: str
    zero_reason: str
    frames_used: int
    lateral_zero_deg: float = 0.0
    lateral_zero_source: str = "skeleton"

    def zero_dict(self) -> dict[str, Any]:
        """The zeros alone, JSON-ready (the same in whatever segment frames the capture uses)."""
        return {"zero_deg": self.zero_deg, "zero_source": self.zero_source,
                "zero_reason": self.zero_reason, "lateral_zero_deg": self.lateral_zero_deg,
                "lateral_zero_source": self.lateral_zero_source}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready; ``axis`` and ``data_axis`` are coordinates in the parent's frame."""
        return {
            "axis": [float(x) for x in self.axis],
            "data_axis": [float(x) for x in self.data_axis],
            "frame_axis": self.frame_axis,
            "axis_source": self.axis_source,
            "angle_to_defined_deg": self.angle_to_skeleton_deg,
            "flipped": self.flipped,
            "lateral_rms_deg": self.lateral_rms_deg,
            "zero_deg": self.zero_deg,
            "zero_source": self.zero_source,
            "zero_reason": self.zero_reason,
            "lateral_zero_deg": self.lateral_zero_deg,
            "lateral_zero_source": self.lateral_zero_source,
            "frames_used": self.frames_used,
        }


@dataclass(frozen=True)
class _PairData:
    """ŵ of the valid frames (time order) of one pair and the derived swing statistics."""

    w: np.ndarray  #: (N, 3) child directions in the parent frame
    flexed: np.ndarray  #: (N,) bool
    axis: np.ndarray | None  #: the data's principal swing axis (unsigned), None if none shows
    dominance: float  #: eigenvalue ratio λ1/λ2 of the swing-axis scatter


def _directions(motion: Motion, child: str) -> np.ndarray:
    """ŵ = q_rel v̂_c q_rel⁻¹ (eq. 1) of the frames where parent and child are valid, (N, 3).

    Written on component arrays of this pair only (not the capture's local orientations):
    q_rel = R_p⁻¹ R_c unnormalized, then ŵ = M(q_rel) v̂_c / |q_rel|² with M the rotation
    matrix times |q|², so the check costs less than the edit.
    """
    skeleton = motion.skeleton
    i = skeleton.index(child)
    # one pass gathers both segments into contiguous component rows (strided column reads
    # of the (T, S, 4) array would touch every cache line again for each component)
    comps = np.asarray(motion.orientations[:, [skeleton.parents[i], i]],
                       dtype=np.float64).transpose(1, 2, 0).copy()
    (p0, p1, p2, p3), (c0, c1, c2, c3) = comps
    with np.errstate(all="ignore"):  # NaN/inf samples are dropped below
        w = p0 * c0 + p1 * c1 + p2 * c2 + p3 * c3
        x = p0 * c1 - p1 * c0 - p2 * c3 + p3 * c2
        y = p0 * c2 + p1 * c3 - p2 * c0 - p3 * c1
        z = p0 * c3 - p1 * c2 + p2 * c1 - p3 * c0
        k2 = w * w + x * x + y * y + z * z
        vx, vy, vz = skeleton.bone_axes[i]
        out = np.stack([
            (w * w + x * x - y * y - z * z) * vx + 2 * (x * y - w * z) * vy
            + 2 * (x * z + w * y) * vz,
            2 * (x * y + w * z) * vx + (w * w - x * x + y * y - z * z) * vy
            + 2 * (y * z - w * x) * vz,
            2 * (x * z - w * y) * vx + 2 * (y * z + w * x) * vy
            + (w * w - x * x - y * y + z * z) * vz,
        ], axis=-1) / k2[:, None]
    keep = (k2 > 0.0) & np.isfinite(k2) & np.all(np.isfinite(out), axis=-1)
    return out[keep]


def _pair_data(motion: Motion, child: str) -> _PairData:
    d0 = motion.skeleton.rest_direction(child)
    w = _directions(motion, child)
    cos_d0 = w @ d0
    flexed = (cos_d0 < np.cos(np.deg2rad(MIN_SWING_DEG))) & (cos_d0 > -0.99)
    if flexed.sum() < MIN_FLEXED_FRAMES:
        return _PairData(w, flexed, None, 0.0)
    swing = np.cross(d0, w[flexed])
    vals, vecs = np.linalg.eigh(swing.T @ swing)
    dominance = float(vals[-1] / vals[-2]) if vals[-2] > 0 else np.inf
    axis = vecs[:, -1] - np.dot(vecs[:, -1], d0) * d0
    return _PairData(w, flexed, axis / np.linalg.norm(axis), dominance)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.rad2deg(np.arccos(np.clip(float(np.dot(a, b)), -1.0, 1.0))))


def check_hinge_fit(
    motion: Motion,
    constraints: ConstraintSet | None = None,
    pairs: Sequence[tuple[str, str]] | None = None,
    *,
    _data: Mapping[str, _PairData] | None = None,
) -> dict[str, HingeFinding]:
    """Judge each hinge pair of ``motion`` against its skeleton (module docstring: the rules).

    Parameters
    ----------
    motion : the capture, with the skeleton (and hinge axes) the edit would use.
    constraints : KCA regions for the reported ``kua_fraction`` (default: the skeleton's).
    pairs : (parent, child) pairs; default ``motion.skeleton.limb_pairs``.

    Returns
    -------
    dict child → :class:`HingeFinding`; never raises on the data.
    """
    from .constraints import default_constraints

    skeleton = motion.skeleton
    pairs = list(skeleton.limb_pairs if pairs is None else pairs)
    if constraints is None:
        constraints = default_constraints(skeleton)
    out: dict[str, HingeFinding] = {}
    for parent, child in pairs:
        data = _data[child] if _data is not None else _pair_data(motion, child)
        n_flexed = int(data.flexed.sum())
        if n_flexed < MIN_FLEXED_FRAMES:
            out[child] = HingeFinding(parent, child, False, n_flexed, None, None, None)
            continue
        _d0, h, n = skeleton.hinge_frame(child)
        wf = data.w[data.flexed]
        wrong = float(np.mean(wf @ n < 0.0))
        region = constraints[child].region if child in constraints else None
        kua = None if region is None else float(np.mean(~region.contains(wf)))
        angle = None
        if data.axis is not None and data.dominance >= AXIS_DOMINANCE:
            angle = _angle_deg(data.axis, h)
            angle = min(angle, 180.0 - angle)
        problems = []
        if wrong >= WRONG_SIDE_FRACTION:
            problems.append(
                f"flexes the wrong way ({100 * wrong:.0f}% of {n_flexed} flexed frames bend "
                "to the other side of the hinge)"
            )
        if angle is not None and angle > AXIS_MISFIT_DEG:
            problems.append(f"the data's hinge axis is {angle:.0f}° from the skeleton's")
        out[child] = HingeFinding(parent, child, True, n_flexed, wrong, kua, angle,
                                  tuple(problems))
    return out


def misfits(findings: Mapping[str, HingeFinding]) -> list[tuple[str, str]]:
    """``(segment, what does not fit)`` of every pair that does not fit."""
    return [(child, " and ".join(f.problems)) for child, f in findings.items() if not f.fits]


def require_hinge_fit(
    motion: Motion,
    constraints: ConstraintSet | None = None,
    pairs: Sequence[tuple[str, str]] | None = None,
    *,
    advice: str = "estimate the hinges from the data (motionsphere.hinge_fit.fit_hinges) or "
    "give the hinge axes in a subject profile",
) -> dict[str, HingeFinding]:
    """:func:`check_hinge_fit`, raising :class:`~motionsphere.errors.HingeFitError` on a misfit.

    ``advice`` ends the error's one-line message: what the caller can do about it.
    """
    findings = check_hinge_fit(motion, constraints, pairs)
    bad = misfits(findings)
    if bad:
        raise HingeFitError(bad, advice)
    return findings


def _frame_axis(axis: np.ndarray, d0: np.ndarray) -> np.ndarray | None:
    """The parent frame axis (±e_k ⟂ d0) nearest to ``axis``, if within FRAME_AXIS_DEG.

    Only for anatomical frames, recognized by the straight limb d0 lying along a frame axis
    (within 1e-6); in any other frames the frame axes mean nothing and None is returned.
    """
    if np.max(np.abs(d0)) < 1.0 - 1e-6:
        return None
    best, best_dot = None, np.cos(np.deg2rad(FRAME_AXIS_DEG))
    for e in np.eye(3):
        if abs(float(e @ d0)) > 0.5:  # along the bone: not a hinge axis candidate
            continue
        c = e
        dot = float(c @ axis)
        if abs(dot) > best_dot:
            best, best_dot = np.sign(dot) * c, abs(dot)
    return best


def _zero(phi: np.ndarray) -> tuple[float, str, str]:
    """(zero radians, source, reason) from the flexion of the valid frames in time order."""
    window = np.deg2rad(ZERO_WINDOW_DEG)
    near = int(np.sum(np.abs(phi) <= window))
    if near < ZERO_MIN_FRAMES or phi.size < _ZERO_MEDIAN_FRAMES:
        return 0.0, "skeleton", (f"the data never shows the limb straight ({near} frames within "
                                 f"{ZERO_WINDOW_DEG:g}° of the skeleton's zero)")
    # the lowest 5-frame running median; a window whose median lies beyond the deadband holds
    # frames beyond it, so only the windows around those frames need computing
    deadband = -np.deg2rad(ZERO_DEADBAND_DEG)
    beyond = np.flatnonzero(phi < deadband)
    if beyond.size == 0:
        return 0.0, "skeleton", "consistent with the data (no frame beyond it)"
    span = np.arange(_ZERO_MEDIAN_FRAMES)
    starts = np.unique(np.clip((beyond[:, None] - span).ravel(), 0,
                               phi.size - _ZERO_MEDIAN_FRAMES))
    edge = float(np.min(np.median(phi[starts[:, None] + span], axis=-1)))
    if -window <= edge < deadband:
        return edge, "data", (f"the limb straightens {-np.rad2deg(edge):.1f}° beyond the "
                              "skeleton's zero")
    if edge < -window:
        return 0.0, "skeleton", (f"the data goes {-np.rad2deg(edge):.0f}° beyond the zero, "
                                 "more than a straight limb")
    return 0.0, "skeleton", "consistent with the data (no frame beyond it)"


def _lateral_zero(w: np.ndarray, d0: np.ndarray, h: np.ndarray, n: np.ndarray,
                  given: float | None) -> tuple[float, str]:
    """(δ degrees, source): the median lateral swing of the straight frames (module docstring)."""
    if given is not None:
        return float(np.rad2deg(given)), "profile"
    phi0, _phi1 = DEFAULT_CONDITIONING
    near = np.arctan2(w @ n, w @ d0) < phi0
    if int(near.sum()) < ZERO_MIN_FRAMES:
        return 0.0, "skeleton"
    beta = float(np.median(np.arcsin(np.clip(w[near] @ h, -1.0, 1.0))))
    beta = float(np.clip(beta, -DEFAULT_LAXITY, DEFAULT_LAXITY))
    step = LATERAL_ZERO_STEP_DEG
    return round(round(float(np.rad2deg(beta)) / step) * step, 6) + 0.0, "data"


def estimate_hinges(
    motion: Motion,
    pairs: Sequence[tuple[str, str]] | None = None,
    *,
    axes: bool = True,
    _data: Mapping[str, _PairData] | None = None,
) -> dict[str, HingeEstimate]:
    """Estimate each hinge's axis, flexion side and zero from the data (module docstring).

    With ``axes`` the result does not depend on the sign or direction of the skeleton's hinge
    axes, only on its bone axes and rest pose (d0); pairs with fewer than
    :data:`MIN_FLEXED_FRAMES` flexed frames, or whose data shows no single axis, are omitted
    (the skeleton's hinge stays).  With ``axes=False`` only the zero is estimated, in the
    skeleton's hinge frame, for every pair (``axis_source`` ``"skeleton"``).

    Returns
    -------
    dict child → :class:`HingeEstimate`.
    """
    skeleton = motion.skeleton
    pairs = list(skeleton.limb_pairs if pairs is None else pairs)
    out: dict[str, HingeEstimate] = {}
    for _parent, child in pairs:
        data = _data[child] if _data is not None else _pair_data(motion, child)
        shows_axis = data.axis is not None and data.dominance >= AXIS_DOMINANCE
        if axes and not shows_axis:
            continue
        d0, h_skel, _n = skeleton.hinge_frame(child)
        wf = data.w[data.flexed]
        axis = data.axis if shows_axis else h_skel
        if wf.size and np.median(wf @ np.cross(axis, d0)) < 0:  # flexion mostly positive
            axis = -axis
        lateral = np.arcsin(np.clip(wf @ (axis if axes else h_skel), -1.0, 1.0))
        lateral_rms = float(np.rad2deg(np.sqrt(np.mean(lateral ** 2)))) if wf.size else 0.0
        chosen, frame = (axis if axes else h_skel), False
        if axes and lateral_rms > EXACT_HINGE_DEG:
            snapped = _frame_axis(axis, d0)
            if snapped is not None:
                chosen, frame = snapped, True
        n_new = np.cross(chosen, d0)
        phi = np.arctan2(data.w @ n_new, data.w @ d0)
        zero, source, reason = _zero(phi)
        lat, lat_source = _lateral_zero(data.w, d0, chosen, n_new, skeleton[child].lateral_zero)
        out[child] = HingeEstimate(
            child=child, axis=chosen, data_axis=axis, frame_axis=frame,
            axis_source="data" if axes else "skeleton",
            angle_to_skeleton_deg=_angle_deg(chosen, h_skel),
            flipped=bool(np.dot(chosen, h_skel) < 0), lateral_rms_deg=lateral_rms,
            zero_deg=float(np.rad2deg(zero)), zero_source=source, zero_reason=reason,
            frames_used=int(data.flexed.sum()),
            lateral_zero_deg=lat, lateral_zero_source=lat_source,
        )
    return out


def apply_hinges(skeleton: Skeleton, estimates: Mapping[str, HingeEstimate]) -> Skeleton:
    """The skeleton with each estimated hinge: axis replaced, flexion range from the zero.

    Where the zero was estimated from the data, the flexion range's lower end becomes
    ``min(lower end, zero)``, so a straight limb beyond the skeleton's zero is no longer
    clamped; each child's ``lateral_zero`` becomes the estimate's δ; everything else (a
    profile's flexion range too) is kept.
    """
    updates = []
    for child, est in estimates.items():
        seg = skeleton[child]
        lo, hi = seg.flexion_range
        if est.zero_source == "data":
            lo = min(lo, float(np.deg2rad(est.zero_deg)))
        axis = seg.hinge_axis if est.axis_source == "skeleton" else tuple(
            float(x) for x in est.axis)
        updates.append(replace(seg, hinge_axis=axis, flexion_range=(lo, hi),
                               lateral_zero=seg.lateral_zero if est.lateral_zero_source
                               == "skeleton" else float(np.deg2rad(est.lateral_zero_deg))))
    return skeleton.with_segments(updates)


def _refit_constraints(
    constraints: ConstraintSet, skeleton: Skeleton, children: Sequence[str]
) -> ConstraintSet:
    """Hinge bands of ``children`` rebuilt in the adjusted skeleton's hinge frames."""
    from .constraints import HingeBand, SegmentConstraint

    out = constraints.copy()
    for child in children:
        current = out.get(child)
        if current is not None and isinstance(current.region, HingeBand):
            band = HingeBand.for_segment(
                skeleton, child, lateral_tolerance_deg=current.region.lateral_tolerance_deg)
            out[child] = SegmentConstraint(band, current.twist_range_deg)
    return out


def fit_hinges(
    motion: Motion, constraints: ConstraintSet | None = None, *, axes: bool = True
) -> tuple[Motion, ConstraintSet | None, dict[str, HingeEstimate]]:
    """Estimate the hinges and apply them: ``(motion, constraints, estimates)``.

    The motion (same orientations) carries the adjusted skeleton (:func:`apply_hinges`); given
    constraints have their hinge bands moved to the new hinge frames (None stays None: the
    defaults of the adjusted skeleton apply).  ``axes=False`` estimates only the zeros
    (:func:`estimate_hinges`); where none moves, motion and constraints are returned as given.
    """
    return _fit(motion, constraints, axes, None)


def _fit(
    motion: Motion,
    constraints: ConstraintSet | None,
    axes: bool,
    data: Mapping[str, _PairData] | None,
) -> tuple[Motion, ConstraintSet | None, dict[str, HingeEstimate]]:
    estimates = estimate_hinges(motion, axes=axes, _data=data)
    if not axes and all(e.zero_source == "skeleton" and e.lateral_zero_source != "data"
                        for e in estimates.values()):
        return motion, constraints, estimates
    if not estimates:
        return motion, constraints, estimates
    skeleton = apply_hinges(motion.skeleton, estimates)
    if constraints is not None:
        constraints = _refit_constraints(constraints, skeleton, list(estimates))
    return replace(motion, skeleton=skeleton), constraints, estimates


def fit_and_check(
    motion: Motion, constraints: ConstraintSet | None = None, *, axes: bool = True
) -> tuple[Motion, ConstraintSet | None, dict[str, HingeEstimate], dict[str, HingeFinding]]:
    """:func:`fit_hinges`, then :func:`check_hinge_fit` of the result, sharing one pass over
    the data (ŵ depends on the bone axes and rest pose only, which neither changes).

    Returns ``(motion, constraints, estimates, findings)``; never raises on the data.
    """
    data = {child: _pair_data(motion, child) for _parent, child in motion.skeleton.limb_pairs}
    motion, constraints, estimates = _fit(motion, constraints, axes, data)
    return motion, constraints, estimates, check_hinge_fit(motion, constraints, _data=data)
