"""Key frames: selection, interpolation between them, and editing through them (paper §VI).

Animators "edit selected key frames and interpolate rotation and position between them"; the
paper's Motion-sphere implements SLERP, and Blender offers constant, linear, Bézier and the
eased interpolations sine, quadratic, cubic, quartic, quintic, exponential and circular.  This
module provides

* :func:`select_keyframes` — automatic selection (greedy insertion of the frame the current
  piecewise SLERP reconstructs worst, seeded with the turning points of the Motion-sphere
  trajectories) with a target ``count`` and/or error ``tolerance_deg``; every key frame carries
  the reason it was chosen.  :meth:`KeyframeSelection.manual` validates a user's list.
* :func:`interpolate` / :func:`interpolate_positions` — orientations (T, S, 4) and positions
  (T, 3) synthesized from their key-frame samples, frame count unchanged, key frames hit
  exactly, missing samples (NaN) never invented.
* :func:`edit_keyframes` — apply an edit to the key frames only and synthesize the rest from
  the *edited* key frames; segments the edit does not change stay bit-identical.
* :func:`keyframe_artifacts` — how far that result is from the full per-frame edit and from
  the ground truth (the artefacts the paper warns about, measured).

Interpolation between two keys ``q_a`` (frame a) and ``q_b`` (frame b) at frame t uses the
normalized time ``u = (t − a)/(b − a) ∈ [0, 1]``, an easing ``s = E(u)`` and
``q(t) = slerp(q_a, q_b, s) = q_a (q_a⁻¹ q_b)^s`` along the short arc (:func:`easing` lists the
curves).  ``spline`` is scipy's :class:`~scipy.spatial.transform.RotationSpline` (a cubic in
rotation vectors with continuous angular rate *and* acceleration across keys, non-uniform key
spacing handled exactly).  See ``docs/keyframes.md``.

The package: :mod:`.modes` the modes and easing curves, :mod:`.keys` a list of key frames and
:class:`KeyframeSelection`, :mod:`.interpolation` the synthesis from key samples,
:mod:`.selection` the automatic selection, :mod:`.editing` the edit through key frames and its
artefacts.
"""

from __future__ import annotations

from .editing import edit_keyframes, keyframe_artifacts
from .interpolation import interpolate, interpolate_positions
from .keys import KeyframeSelection
from .modes import EASED_MODES, EASES, MODES, easing
from .selection import DEFAULT_TOLERANCE_DEG, TURNING_MIN_DEG, select_keyframes

__all__ = [
    "MODES",
    "EASED_MODES",
    "EASES",
    "easing",
    "KeyframeSelection",
    "interpolate",
    "interpolate_positions",
    "DEFAULT_TOLERANCE_DEG",
    "TURNING_MIN_DEG",
    "select_keyframes",
    "edit_keyframes",
    "keyframe_artifacts",
]
