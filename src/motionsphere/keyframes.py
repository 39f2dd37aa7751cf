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
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from . import quaternion as qt
from .errors import InputError
from .metrics import summarize
from .motion import GroundTruth, Motion, global_to_local

#: Interpolation modes, Blender's names (``slerp`` is Blender's "linear"; ``linear`` is accepted).
MODES: tuple[str, ...] = (
    "slerp", "constant", "sine", "quad", "cubic", "quart", "quint", "expo", "circ", "spline",
)
#: Modes whose curve is an easing of the normalized time (``ease`` applies to them).
EASED_MODES: tuple[str, ...] = ("sine", "quad", "cubic", "quart", "quint", "expo", "circ")
EASES: tuple[str, ...] = ("in", "out", "in-out")

_POWERS = {"quad": 2, "cubic": 3, "quart": 4, "quint": 5}

#: Tolerance used by :func:`select_keyframes` when neither ``count`` nor ``tolerance_deg`` is given.
DEFAULT_TOLERANCE_DEG = 5.0
#: Below this reconstruction error (degrees) another key frame gains nothing.
_EXACT_DEG = 1e-9
#: A turning point must be a swing of at least this many degrees on both sides.
TURNING_MIN_DEG = 10.0


# ------------------------------------------------------------------------------------ easing
def _check_mode(mode: str, ease: str) -> tuple[str, str]:
    mode = "slerp" if mode == "linear" else mode
    if mode not in MODES:
        raise InputError(
            None, f"unknown interpolation {mode!r}; use one of {', '.join(MODES)}", field="interp"
        )
    if ease not in EASES:
        raise InputError(None, f"unknown ease {ease!r}; use one of {', '.join(EASES)}",
                         field="ease")
    return mode, ease


def easing(u: np.ndarray, mode: str = "quad", ease: str = "in-out") -> np.ndarray:
    """Easing curve ``s = E(u)`` mapping normalized time u ∈ [0, 1] to the SLERP fraction s.

    Robert Penner's equations, as Blender uses them (``ease`` = ``in`` starts slowly, ``out``
    ends slowly, ``in-out`` both, symmetric about u = ½):

    * sine — in 1 − cos(πu/2); out sin(πu/2); in-out (1 − cos πu)/2
    * quad, cubic, quart, quint (n = 2…5) — in uⁿ; out 1 − (1 − u)ⁿ;
      in-out 2ⁿ⁻¹uⁿ for u < ½, 1 − (2 − 2u)ⁿ/2 after
    * expo — in 2^(10u − 10); out 1 − 2^(−10u); in-out 2^(20u − 10)/2, (2 − 2^(10 − 20u))/2
    * circ — in 1 − √(1 − u²); out √(1 − (u − 1)²);
      in-out (1 − √(1 − 4u²))/2, (1 + √(1 − (2 − 2u)²))/2

    ``expo`` is pinned to E(0) = 0 and E(1) = 1 as in Penner's code, so it steps by 2⁻¹⁰ (0.1 %
    of the arc) just after the key it leaves (``in``) or before the one it reaches (``out``).
    ``slerp`` is s = u and ``constant`` s = 0.  Every curve is non-decreasing with E(0) = 0 and
    E(1) = 1, which makes the angle from the previous key monotone between two keys.
    """
    mode, ease = _check_mode(mode, ease)
    u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
    if mode == "slerp" or mode == "spline":
        return u.copy()
    if mode == "constant":
        return np.zeros_like(u)

    def e_in(x: np.ndarray) -> np.ndarray:
        if mode == "sine":
            return 1.0 - np.cos(0.5 * np.pi * x)
        if mode == "expo":
            return np.where(x <= 0.0, 0.0, np.exp2(10.0 * x - 10.0))
        if mode == "circ":
            return 1.0 - np.sqrt(np.maximum(1.0 - x * x, 0.0))
        return x ** _POWERS[mode]

    # out(u) = 1 − in(1 − u) and in-out is in/out compressed into each half: exact identities
    # for every Penner curve, except that expo's pinned end points need restating below.
    if ease == "in":
        s = e_in(u)
    elif ease == "out":
        s = 1.0 - e_in(1.0 - u)
    else:
        s = np.where(u < 0.5, 0.5 * e_in(2.0 * u), 1.0 - 0.5 * e_in(2.0 - 2.0 * u))
    if mode == "expo":
        s = np.where(u <= 0.0, 0.0, np.where(u >= 1.0, 1.0, s))
    return s


# --------------------------------------------------------------------------- validation
def _validate_frames(frames: Any, n_frames: int, path: Any = None) -> np.ndarray:
    """Key frames as a sorted, unique int array within ``[0, n_frames)``, else InputError."""
    if isinstance(frames, KeyframeSelection):
        frames = frames.frames
    if isinstance(frames, str):
        raise InputError(path, "key frames must be a list of frame numbers", field="keyframes")
    try:
        items = list(np.asarray(frames, dtype=object).reshape(-1))
    except Exception as exc:  # noqa: BLE001 - any failure is bad input
        raise InputError(path, f"key frames must be a list of frame numbers ({exc})",
                         field="keyframes") from None
    out = []
    for item in items:
        if isinstance(item, bool | np.bool_):
            raise InputError(path, f"key frame {item!r} is not a frame number", field="keyframes")
        try:
            value = float(str(item).strip()) if isinstance(item, str) else float(item)
        except (TypeError, ValueError):
            raise InputError(path, f"key frame {item!r} is not a frame number",
                             field="keyframes") from None
        if not np.isfinite(value) or value != int(value):
            raise InputError(path, f"key frame {item!r} is not a whole frame number",
                             field="keyframes")
        out.append(int(value))
    if not out:
        raise InputError(path, "at least one key frame is needed", field="keyframes")
    arr = np.asarray(out, dtype=np.int64)
    bad = arr[(arr < 0) | (arr >= n_frames)]
    if bad.size:
        raise InputError(path, f"key frame {int(bad[0])} is outside 0..{n_frames - 1}",
                         field="keyframes")
    steps = np.diff(arr)
    if np.any(steps == 0):
        dup = int(arr[1:][steps == 0][0])
        raise InputError(path, f"key frame {dup} is listed twice", field="keyframes")
    if np.any(steps < 0):
        at = int(np.flatnonzero(steps < 0)[0])
        raise InputError(path, f"key frames must be ascending ({arr[at]} before {arr[at + 1]})",
                         field="keyframes")
    return arr


@dataclass(frozen=True)
class KeyframeSelection:
    """Chosen key frames and why.

    Attributes
    ----------
    frames : (K,) int64, ascending, unique frame indices.
    reasons : one human-readable reason per key frame ("first frame", "max interpolation error
        7.3° on left_lower_arm", "turning point of right_lower_leg (…)", "manual").
    scores : (K,) float64, the SLERP-reconstruction error (degrees) at that frame just before it
        became a key; NaN for the end frames and manual keys.
    n_frames : frames of the motion the selection belongs to.
    max_error_deg : largest remaining SLERP-reconstruction error over the selected segments with
        these keys (degrees); None for a manual selection.
    errors_deg : (T,) that error per frame (max over the selected segments), or None.
    """

    frames: np.ndarray
    reasons: list[str]
    scores: np.ndarray
    n_frames: int
    max_error_deg: float | None = None
    errors_deg: np.ndarray | None = field(default=None, repr=False)

    def __len__(self) -> int:
        return int(self.frames.size)

    @classmethod
    def manual(
        cls, frames: Sequence[int] | np.ndarray, n_frames: int, *, path: Any = None
    ) -> KeyframeSelection:
        """Validate a user's key frames (sorted, unique, within ``0 .. n_frames − 1``).

        Raises :class:`~motionsphere.errors.InputError` with ``field="keyframes"`` otherwise
        (``path`` names the capture in the message).  Frames outside the first/last key are
        held at that key by :func:`interpolate`; list the end frames to avoid it.
        """
        arr = _validate_frames(frames, int(n_frames), path)
        return cls(
            frames=arr, reasons=["manual"] * arr.size, scores=np.full(arr.size, np.nan),
            n_frames=int(n_frames),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (non-finite scores become None)."""
        return {
            "frames": [int(f) for f in self.frames],
            "reasons": list(self.reasons),
            "scores_deg": [float(s) if np.isfinite(s) else None for s in self.scores],
            "n_frames": self.n_frames,
            "max_error_deg": self.max_error_deg,
        }


# ------------------------------------------------------------------------- interpolation
def _brackets(keymask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Previous/next key of every frame per column, vectorized over frames (and columns).

    ``keymask`` (T, C): frame t is a usable key of column c.  Returns ``lo``, ``hi`` (T, C)
    indices (frames before the first key and after the last hold it: lo = hi), ``u`` (T, C) the
    normalized time in [0, 1] and ``has`` (C,) whether the column has any key.
    """
    n = keymask.shape[0]
    idx = np.arange(n).reshape((-1,) + (1,) * (keymask.ndim - 1))
    prev = np.maximum.accumulate(np.where(keymask, idx, -1), axis=0)
    nxt = np.minimum.accumulate(np.where(keymask, idx, n)[::-1], axis=0)[::-1]
    lo = np.where(prev >= 0, prev, nxt)
    hi = np.where(nxt < n, nxt, prev)
    has = np.any(keymask, axis=0)
    lo = np.clip(lo, 0, n - 1)
    hi = np.clip(hi, 0, n - 1)
    span = hi - lo
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(span > 0, (idx - lo) / np.where(span > 0, span, 1), 0.0)
    return lo, hi, np.clip(u, 0.0, 1.0), has


def _keymask(keys: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Frames that are key frames and valid there: ``valid`` restricted to ``keys``."""
    mask = np.zeros(valid.shape, dtype=bool)
    mask[keys] = valid[keys]
    return mask


def _take(values: np.ndarray, index: np.ndarray) -> np.ndarray:
    """values (T, C, D) gathered at index (T, C) along frames."""
    return np.take_along_axis(values, index[..., None], axis=0)


def _interp_columns(
    q: np.ndarray, keymask: np.ndarray, mode: str, ease: str
) -> np.ndarray:
    """Core of :func:`interpolate` on (T, C, 4) with a (T, C) key mask (modes validated)."""
    lo, hi, u, has = _brackets(keymask)
    q0 = _take(q, lo)
    if mode == "constant":
        out = q0
    elif mode == "spline":
        out = _spline_columns(q, keymask, lo, hi)
    else:
        out = qt.slerp(q0, _take(q, hi), easing(u, mode, ease))
    out = np.where(has[None, :, None], out, np.nan)
    # Exactly the key samples at the key frames (the SLERP already is, up to rounding in spline).
    out[keymask] = q[keymask]
    return out


def _spline_columns(
    q: np.ndarray, keymask: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> np.ndarray:
    """scipy RotationSpline through each column's keys; held outside the first/last key.

    One spline per column (segment) because NaN keys make the key times differ per segment;
    evaluation is vectorized over frames.
    """
    from scipy.spatial.transform import Rotation, RotationSpline

    n = q.shape[0]
    out = _take(q, lo)  # holds before the first / after the last key, and 1-key columns
    frames = np.arange(n)
    for c in range(q.shape[1]):
        times = np.flatnonzero(keymask[:, c])
        if times.size < 2:
            continue
        spline = RotationSpline(times, Rotation.from_quat(q[times, c], scalar_first=True))
        inside = slice(times[0], times[-1] + 1)
        val = spline(frames[inside]).as_quat(scalar_first=True)
        # keep the sign of the previous key, so the series has no needless sign flips
        ref = q[lo[inside, c], c]
        val = np.where(np.sum(val * ref, axis=-1, keepdims=True) < 0, -val, val)
        out[inside, c] = val
    return out


def interpolate(
    orientations: np.ndarray,
    keyframes: Sequence[int] | np.ndarray | KeyframeSelection,
    *,
    mode: str = "slerp",
    ease: str = "in-out",
) -> np.ndarray:
    """Synthesize every frame from the key-frame samples, per segment.

    Parameters
    ----------
    orientations : (T, S, 4) unit quaternions (w, x, y, z), NaN where missing (any array of
        rotations per column: global or local orientations).  Only the key-frame samples are
        used for the synthesized frames.
    keyframes : ascending unique frame indices (or a :class:`KeyframeSelection`).
    mode : ``slerp`` (alias ``linear``), ``constant`` (hold the previous key), the eased
        ``sine``, ``quad``, ``cubic``, ``quart``, ``quint``, ``expo``, ``circ`` (SLERP by
        s = :func:`easing` (u)), or ``spline`` (scipy ``RotationSpline``: continuous angular
        velocity and acceleration across keys).
    ease : ``in``, ``out`` or ``in-out`` for the eased modes (ignored by the others).

    Returns
    -------
    (T, S, 4) with the input's frame count.  Key frames equal the input exactly.  Between two
    keys ``q(t) = slerp(q_a, q_b, E(u))``, u = (t − a)/(b − a).  A segment whose sample is NaN at
    a key interpolates across it between its valid keys; frames before the first / after the last
    valid key hold that key; a segment without any valid key and every frame NaN in the input
    come out NaN (missing data is never invented).
    """
    mode, ease = _check_mode(mode, ease)
    q = qt.asarray(orientations)
    if q.ndim != 3:
        raise ValueError(f"orientations must have shape (T, S, 4), got {q.shape}")
    keys = _validate_frames(keyframes, q.shape[0])
    valid = ~qt.is_missing(q)
    out = _interp_columns(q, _keymask(keys, valid), mode, ease)
    out[~valid] = np.nan
    return out


def interpolate_positions(
    positions: np.ndarray,
    keyframes: Sequence[int] | np.ndarray | KeyframeSelection,
    mode: str = "slerp",
    ease: str = "in-out",
) -> np.ndarray:
    """Positions (T, 3) synthesized from their key-frame samples, like :func:`interpolate`.

    Between keys ``p(t) = p_a + E(u) (p_b − p_a)`` (``slerp``/``linear``: E(u) = u; the eased
    modes use the same :func:`easing`; ``constant`` holds p_a).  ``spline`` is the piecewise
    cubic Hermite whose tangents make it C² (scipy ``CubicSpline``, natural ends), the Euclidean
    counterpart of the rotation spline.  Rows with a NaN are missing: they stay NaN and are
    skipped as keys.
    """
    mode, ease = _check_mode(mode, ease)
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 2:
        raise ValueError(f"positions must have shape (T, D), got {p.shape}")
    keys = _validate_frames(keyframes, p.shape[0])
    valid = np.all(np.isfinite(p), axis=1)
    out = _interp_positions(p, _keymask(keys, valid), mode, ease)
    out[~valid] = np.nan
    return out


def _interp_positions(p: np.ndarray, keymask: np.ndarray, mode: str, ease: str) -> np.ndarray:
    """Core of :func:`interpolate_positions` on (T, D) with a (T,) key mask."""
    lo, hi, u, has = _brackets(keymask[:, None])
    lo, hi, u = lo[:, 0], hi[:, 0], u[:, 0]
    if not has[0]:
        return np.full_like(p, np.nan)
    if mode == "constant":
        out = p[lo].copy()
    elif mode == "spline":
        out = p[lo].copy()
        times = np.flatnonzero(keymask)
        if times.size >= 2:
            from scipy.interpolate import CubicSpline

            spline = CubicSpline(times, p[times], axis=0, bc_type="natural")
            inside = slice(times[0], times[-1] + 1)
            out[inside] = spline(np.arange(p.shape[0])[inside])
    else:
        s = easing(u, mode, ease)[:, None]
        out = p[lo] + s * (p[hi] - p[lo])
    out[keymask] = p[keymask]
    return out


# -------------------------------------------------------------------------------- selection
def _segment_columns(motion: Motion, segments: Sequence[str] | None) -> list[int]:
    if segments is None:
        return list(range(len(motion.skeleton)))
    if isinstance(segments, str):
        segments = [segments]
    cols = []
    for name in segments:
        try:
            cols.append(motion.skeleton.index(name))
        except KeyError:
            raise InputError(
                None, f"unknown segment {name!r}; known: {', '.join(motion.segment_names)}",
                field="segments",
            ) from None
    if not cols:
        raise InputError(None, "no segments selected", field="segments")
    return sorted(set(cols))


def _turning_points(
    q: np.ndarray, valid: np.ndarray, fps: float
) -> list[tuple[float, int, int]]:
    """Turning points of each column: (swing degrees, frame, column), strongest first.

    A turning point is a prominent minimum of the (≈ 0.1 s smoothed) angular speed where the
    segment swings at least :data:`TURNING_MIN_DEG` away on both sides within half a second —
    the extreme poses animators key.  Plateaus of constant speed (as in SLERP) are not minima.
    """
    n, cols = valid.shape
    if n < 9:
        return []
    # central-difference angular speed (rad/frame): raw (±1 frame) to locate, and over ±h frames
    # smoothed by a moving average (≈ 0.1 s) to detect, so sensor jitter is no turning point
    speed = np.full((n, cols), np.nan)
    speed[1:-1] = 0.5 * qt.angle_between(q[:-2], q[2:])
    h = max(1, int(round(fps / 30.0)))
    wide = np.full((n, cols), np.nan)
    wide[h:-h] = qt.angle_between(q[:-2 * h], q[2 * h:]) / (2 * h)
    known = np.isfinite(wide)
    kernel = np.ones(2 * max(1, int(round(fps / 20.0))) + 1)
    num = np.apply_along_axis(np.convolve, 0, np.where(known, wide, 0.0), kernel, "same")
    den = np.apply_along_axis(np.convolve, 0, known.astype(float), kernel, "same")
    with np.errstate(invalid="ignore", divide="ignore"):
        smooth = np.where(den >= 0.75 * kernel.size, num / den, np.nan)
    scale = np.nanmax(np.where(np.isfinite(smooth), smooth, -np.inf), axis=0)
    margin = 1e-6 * np.where(np.isfinite(scale) & (scale > 0), scale, np.inf)
    mid = smooth[2:-2]
    is_min = (
        (mid < smooth[1:-3] - margin) & (mid <= smooth[3:-1])
        | (mid <= smooth[1:-3]) & (mid < smooth[3:-1] - margin)
    ) & (mid < np.fmin(smooth[:-4], smooth[4:]) - margin)
    cand_t, cand_c = np.nonzero(is_min)
    cand_t = cand_t + 2
    if cand_t.size == 0:
        return []
    # locate on the raw speed: the slowest frame within ±2 of the smoothed minimum (at a sharp
    # reversal that is the frame itself, smoothing would shift it towards the slower side)
    near = np.clip(cand_t[:, None] + np.arange(-2, 3), 1, n - 2)
    raw = np.where(np.isfinite(speed[near, cand_c[:, None]]), speed[near, cand_c[:, None]], np.inf)
    cand_t = near[np.arange(near.shape[0]), np.argmin(raw, axis=1)]
    half = max(3, int(round(0.5 * fps)))
    offsets = np.arange(1, half + 1)
    before = np.clip(cand_t[:, None] - offsets, 0, n - 1)
    after = np.clip(cand_t[:, None] + offsets, 0, n - 1)
    centre = q[cand_t, cand_c][:, None]
    swing_b = np.nanmax(np.fmax(qt.angle_between(centre, q[before, cand_c[:, None]]), 0), axis=1)
    swing_a = np.nanmax(np.fmax(qt.angle_between(centre, q[after, cand_c[:, None]]), 0), axis=1)
    swing = np.degrees(np.minimum(swing_b, swing_a))
    peak_b = np.nanmax(np.fmax(smooth[before, cand_c[:, None]], 0), axis=1)
    peak_a = np.nanmax(np.fmax(smooth[after, cand_c[:, None]], 0), axis=1)
    slow = smooth[cand_t, cand_c] <= 0.2 * np.minimum(peak_b, peak_a)
    keep = (swing >= TURNING_MIN_DEG) & slow & valid[cand_t, cand_c]
    found = sorted(
        zip(swing[keep].tolist(), cand_t[keep].tolist(), cand_c[keep].tolist(), strict=True),
        key=lambda x: -x[0],
    )
    return found


#: Candidate positions per level of the coarse-to-fine search of :func:`_best_position`.
_REFINE_CANDIDATES = 24


def _window_cost(
    q: np.ndarray, valid: np.ndarray, a: int, c: int, cand: np.ndarray, stride: int = 1
) -> np.ndarray:
    """Largest SLERP-reconstruction error on frames a..c with keys {a, t, c}, for each t in cand.

    Vectorized over candidates and frames; segments invalid at a or c are left out (this is
    only used to choose where a key goes), segments invalid at t interpolate a → c.  Frames
    f ≤ t are reconstructed from a, ``q_a exp(u log(q_a⁻¹ q_t))``, frames after t from c,
    ``q_c exp((1 − u) log(q_c⁻¹ q_t))``; so the error ∠(q_f, ·) = angle(q_f⁻¹ q_a · exp(…))
    needs only one exp and one product per (candidate, frame, segment); ``stride`` > 1 looks at
    every stride-th frame only (for the coarse levels of the search).
    """
    frames = np.arange(a, c + 1, stride)
    win, win_valid = q[frames], valid[frames]
    use = valid[a] & valid[c]
    qa, qc = np.where(use[:, None], q[a], qt.IDENTITY), np.where(use[:, None], q[c], qt.IDENTITY)
    qt_ = np.where(valid[cand][..., None], q[cand], qt.IDENTITY)        # (n, S, 4)
    vt = valid[cand][:, None, :]                                       # (n, 1, S)
    from_a = qt.log(qt.multiply(qt.conjugate(qa), qt_))               # (n, S, 3)
    from_c = qt.log(qt.multiply(qt.conjugate(qc), qt_))
    across = qt.log(qt.multiply(qt.conjugate(qa), qc))                 # (S, 3)
    conj_win = qt.conjugate(np.where(win_valid[..., None], win, qt.IDENTITY))
    pa, pc = qt.multiply(conj_win, qa), qt.multiply(conj_win, qc)      # (L, S, 4)
    f = frames[None, :, None]
    t = cand[:, None, None]
    left = (f <= t) | ~vt                                              # (n, L, S)
    u_left = np.where(vt, (f - a) / np.maximum(t - a, 1), (f - a) / max(c - a, 1))
    u_right = (c - f) / np.maximum(c - t, 1)
    delta = np.where(left[..., None], np.where(vt[..., None], from_a[:, None], across),
                     from_c[:, None])
    scale = np.where(left, u_left, u_right)
    e = qt.angle(qt.multiply(np.where(left[..., None], pa, pc), qt.exp(delta * scale[..., None])))
    e = np.where((win_valid & use)[None], e, 0.0)
    return e.max(axis=(1, 2)) + 1e-3 * e.mean(axis=(1, 2))


def _best_position(
    q: np.ndarray, valid: np.ndarray, a: int, c: int, t: int
) -> tuple[int, float, float]:
    """Frame in (a, c) where one key minimizes :func:`_window_cost`; coarse-to-fine search.

    Returns (best frame, its cost, the cost at ``t``).  Each level tries about
    :data:`_REFINE_CANDIDATES` frames spread over the current bracket plus ``t`` and its
    neighbours, then narrows the bracket around the best by the spacing.
    """
    lo, hi = a + 1, c - 1
    while True:
        step = max(1, int(np.ceil((hi - lo + 1) / _REFINE_CANDIDATES)))
        cand = np.union1d(np.arange(lo, hi + 1, step), [hi, t])  # t is always compared
        cand = cand[np.any(valid[cand], axis=1) | (cand == t)]
        # coarse levels look at every (step // 4)-th frame; the last level at all of them
        costs = _window_cost(q, valid, a, c, cand, stride=max(1, step // 4))
        best = int(cand[np.argmin(costs)])
        if step == 1:
            return best, float(costs.min()), float(costs[np.searchsorted(cand, t)])
        lo, hi = max(a + 1, best - step), min(c - 1, best + step)


def select_keyframes(
    motion: Motion,
    *,
    count: int | None = None,
    tolerance_deg: float | None = None,
    segments: Sequence[str] | None = None,
    space: str = "local",
    seed: bool = True,
    refine: bool = True,
) -> KeyframeSelection:
    """Choose the frames where the motion changes most.

    Greedy insertion: start from the first and last valid frame; repeatedly make the frame with
    the largest SLERP-reconstruction error a key, where the error of frame t is
    ``max_s ∠(q_s(t), q̂_s(t))`` over the chosen segments and q̂ is the piecewise SLERP through
    the current keys (:func:`interpolate`, per segment between its valid keys).  Stop when
    ``count`` keys exist, when the largest error is ≤ ``tolerance_deg``, or when it is zero
    (< 1e-9°).  With neither target, ``tolerance_deg`` = :data:`DEFAULT_TOLERANCE_DEG`.
    Each insertion only recomputes the frames between the new key's neighbours (vectorized).

    Seeding (``seed=True``): before the greedy phase the turning points of the segments'
    trajectories — prominent angular-speed minima where the segment swings ≥ 10° away on both
    sides within 0.5 s, the extreme poses — become keys, strongest first (at most half of the
    remaining ``count``), provided the current reconstruction misses them by more than half the
    tolerance.  A piecewise-SLERP motion has no such minima (constant speed per piece).

    Refinement (``refine=True``): the largest error is a turning frame of the motion as long as
    errors are well below 180°; far from the keys the angle saturates and the worst frame can sit
    beside a turn.  So each greedy key is then moved, in turn, to the frame between its
    neighbours that minimizes the largest error there (a few passes, until no key moves), and
    when only a tolerance is given, keys no longer needed for it are dropped (smallest score
    first; turning points included).
    This recovers the key frames of a piecewise-SLERP motion exactly.

    Parameters
    ----------
    motion : the capture.
    count : target number of key frames (≥ 2 unless the motion has one valid frame).
    tolerance_deg : target largest reconstruction error, degrees.
    segments : names (or aliases b0–b9) to consider; default all.
    space : ``local`` (relative orientations q_rel = R_p⁻¹ R_c, what the Motion-sphere shows and
        :func:`edit_keyframes` interpolates by default) or ``global``.
    seed : add turning points first.
    refine : move greedy keys to better frames afterwards.

    Returns
    -------
    KeyframeSelection with reasons, scores (error at insertion, degrees) and the remaining error.
    """
    if space not in ("local", "global"):
        raise InputError(None, f"space must be 'local' or 'global', got {space!r}", field="space")
    cols = _segment_columns(motion, segments)
    names = [motion.segment_names[c] for c in cols]
    q = (motion.local() if space == "local" else motion.orientations)[:, cols]
    n = q.shape[0]
    valid = ~qt.is_missing(q)
    frame_valid = np.flatnonzero(np.any(valid, axis=1))
    if frame_valid.size == 0:
        raise InputError(None, "no valid frame to select key frames from", field="keyframes")
    first, last = int(frame_valid[0]), int(frame_valid[-1])
    if count is not None:
        if isinstance(count, bool) or int(count) != count or count < 1:
            raise InputError(None, f"count must be a positive whole number, got {count!r}",
                             field="count")
        count = int(count)
        if count < 2 and first != last:
            raise InputError(None, "count must be at least 2 (the first and last frame)",
                             field="count")
    if tolerance_deg is not None and not (np.isfinite(tolerance_deg) and tolerance_deg > 0):
        raise InputError(None, f"tolerance must be positive, got {tolerance_deg!r}",
                         field="tolerance")
    if count is None and tolerance_deg is None:
        tolerance_deg = DEFAULT_TOLERANCE_DEG
    tol = _EXACT_DEG if tolerance_deg is None else max(float(tolerance_deg), _EXACT_DEG)

    is_key = np.zeros(n, dtype=bool)
    is_key[[first, last]] = True
    # key frame -> (reason, score, refinable)
    info: dict[int, tuple[str, float, bool]] = {first: ("first frame", np.nan, False)}
    if last != first:
        info[last] = ("last frame", np.nan, False)

    err = np.zeros((n, len(cols)))  # radians, 0 where missing

    def update(lo: int, hi: int, columns: np.ndarray) -> None:
        window = slice(lo, hi + 1)
        sub_q = q[window][:, columns]
        sub_valid = valid[window][:, columns]
        keymask = is_key[window, None] & sub_valid
        rec = _interp_columns(sub_q, keymask, "slerp", "in-out")
        with np.errstate(invalid="ignore"):
            e = qt.angle_between(sub_q, rec)
        # a valid sample of a segment without any valid key yet is not reconstructed at all
        err[window, columns] = np.where(sub_valid, np.where(np.isfinite(e), e, np.pi), 0.0)

    def affected(t: int) -> tuple[int, int, np.ndarray]:
        """Frames whose reconstruction depends on whether t is a key, and the columns."""
        columns = np.flatnonzero(valid[t])
        keys_now = np.flatnonzero(is_key)
        before, after = keys_now[keys_now < t], keys_now[keys_now > t]
        # per column: the nearest key valid for it on each side (or the ends of the motion)
        vb, va = valid[before][:, columns], valid[after][:, columns]
        lo_c = np.where(vb.any(axis=0), before[::-1][np.argmax(vb[::-1], axis=0)]
                        if before.size else 0, 0)
        hi_c = np.where(va.any(axis=0), after[np.argmax(va, axis=0)] if after.size else n - 1,
                        n - 1)
        lo = int(min(t, lo_c.min())) if columns.size else t
        hi = int(max(t, hi_c.max())) if columns.size else t
        return lo, hi, columns

    def set_key(t: int, on: bool) -> None:
        is_key[t] = False
        lo, hi, columns = affected(t)
        is_key[t] = on
        update(lo, hi, columns)

    update(0, n - 1, np.arange(len(cols)))

    def insert(t: int, reason: str, refinable: bool) -> None:
        info[t] = (reason, float(np.degrees(err[t].max())), refinable)
        set_key(t, True)

    def full() -> bool:
        return count is not None and len(info) >= count

    if seed and not full():
        budget = None if count is None else max(0, (count - len(info)) // 2)
        seed_min = np.radians(0.5 * tol if tolerance_deg is not None else _EXACT_DEG)
        added = 0
        for swing, t, c in _turning_points(q, valid, motion.fps):
            if budget is not None and added >= budget:
                break
            if np.any(is_key[max(0, t - 2):t + 3]) or err[t].max() <= seed_min:
                continue
            insert(t, f"turning point of {names[c]} (angular-speed minimum, swing {swing:.1f}°), "
                      f"interpolation error {np.degrees(err[t].max()):.1f}°", False)
            added += 1

    def greedy() -> None:
        while not full():
            frame_err = err.max(axis=1)
            frame_err[is_key] = -np.inf
            t = int(np.argmax(frame_err))
            worst = float(np.degrees(frame_err[t]))
            if not np.isfinite(worst) or worst <= tol:
                return
            c = int(np.argmax(err[t]))
            if not np.any(is_key & valid[:, c]):
                insert(t, f"first valid sample of {names[c]} (no key of it yet)", True)
            else:
                insert(t, f"max interpolation error {worst:.1f}° on {names[c]}", True)

    greedy()
    if refine:
        for _ in range(4):
            moved = False
            for t in sorted(k for k, v in info.items() if v[2]):
                keys_now = np.flatnonzero(is_key)
                pos = int(np.searchsorted(keys_now, t))
                a, c = int(keys_now[pos - 1]), int(keys_now[pos + 1])
                best, best_cost, current = _best_position(q, valid, a, c, t)
                if best != t and best_cost < current - 1e-12:
                    reason, score, _ = info.pop(t)
                    set_key(t, False)
                    if "(refined from frame" not in reason:
                        reason = f"{reason} (refined from frame {t})"
                    info[best] = (reason, score, True)
                    set_key(best, True)
                    moved = True
            if not moved:
                break
        # a move is judged on its window with the approximate cost above; if the exact error
        # ended above the tolerance, greedy insertion continues
        greedy()
        if count is None:
            # keys inserted before refinement moved their neighbours may have become redundant
            # (turning points too: with only a tolerance asked for, they are where to start)
            ends = {first, last}
            for t in sorted((k for k in info if k not in ends), key=lambda k: info[k][1]):
                set_key(t, False)
                if np.degrees(err.max()) <= tol:
                    info.pop(t)
                else:
                    set_key(t, True)

    frames = np.array(sorted(info), dtype=np.int64)
    errors_deg = np.degrees(err.max(axis=1))
    return KeyframeSelection(
        frames=frames,
        reasons=[info[int(f)][0] for f in frames],
        scores=np.array([info[int(f)][1] for f in frames], dtype=np.float64),
        n_frames=n,
        max_error_deg=float(errors_deg.max()),
        errors_deg=errors_deg,
    )


# ---------------------------------------------------------------------------------- editing
def _changed_columns(before: np.ndarray, after: np.ndarray, tol: float) -> np.ndarray:
    """(S,) bool: some key sample differs by more than ``tol`` radians (or in missingness)."""
    miss_b, miss_a = qt.is_missing(before), qt.is_missing(after)
    with np.errstate(invalid="ignore"):
        diff = qt.angle_between(before, after)
    moved = (~miss_b & ~miss_a) & (diff > tol)
    return np.any(moved | (miss_b != miss_a), axis=0)


def edit_keyframes(
    motion: Motion,
    keyframes: Sequence[int] | np.ndarray | KeyframeSelection,
    *,
    edit_fn: Callable[[Motion], Motion],
    mode: str = "slerp",
    ease: str = "in-out",
    space: str = "local",
    unchanged_tol: float = 1e-9,
) -> Motion:
    """Edit the key frames only and synthesize every other frame from the edited key frames.

    1. ``edit_fn(motion.frames(keyframes))`` edits a K-frame Motion (e.g.
       ``lambda m: edit_motion(m).motion``) and must return K frames of the same skeleton.
    2. A segment is *changed* if one of its key samples moved by more than ``unchanged_tol``
       radians.  Unchanged segments are copied from the input bit for bit (no interpolation
       noise where the edit did nothing: pelvis, chest, head, feet for the limb edit).
    3. Changed segments are re-synthesized with :func:`interpolate` (``mode``, ``ease``) from
       their edited key samples.  ``space="local"`` (default) interpolates the relative
       orientation q_rel = R_p⁻¹ R_c of the edited keys and composes R_c(t) = R_p(t) q_rel(t)
       root-first with the final parent; interpolating two hinge rotations about the same axis
       stays on that axis, so edited knees remain hinges between the keys.  Where the parent is
       missing the child's global orientation is interpolated instead.  ``space="global"``
       interpolates each changed segment's global orientation.
    4. Key frames carry exactly the edited values; frames missing in the input stay missing.
       Root positions are re-synthesized with :func:`interpolate_positions` only if the edit
       changed them at a key; all channels and metadata are kept (``meta["keyframes"]`` records
       what was done).

    The result has the input's frame count.
    """
    mode, ease = _check_mode(mode, ease)
    if space not in ("local", "global"):
        raise InputError(None, f"space must be 'local' or 'global', got {space!r}", field="space")
    keys = _validate_frames(keyframes, motion.n_frames)
    key_motion = motion.frames(keys)
    edited = edit_fn(key_motion)
    if not isinstance(edited, Motion):
        raise TypeError(f"edit_fn must return a Motion, got {type(edited).__name__}")
    if edited.orientations.shape != key_motion.orientations.shape:
        raise ValueError(
            f"edit_fn returned orientations of shape {edited.orientations.shape}, expected "
            f"{key_motion.orientations.shape} (the key frames)"
        )
    n, n_seg = motion.orientations.shape[:2]
    source = motion.orientations
    changed = _changed_columns(key_motion.orientations, edited.orientations, unchanged_tol)
    out = source.copy()
    input_valid = ~qt.is_missing(source)

    if np.any(changed):
        cols = np.flatnonzero(changed)
        keyed = np.full((n, n_seg, 4), np.nan)
        keyed[keys] = edited.orientations
        key_valid = np.zeros((n, cols.size), dtype=bool)
        key_valid[keys] = ~qt.is_missing(edited.orientations[:, cols])
        glob = _interp_columns(keyed[:, cols], key_valid, mode, ease)
        if space == "global":
            out[:, cols] = glob
        else:
            parents = motion.skeleton.parents
            local_keys = np.full((n, n_seg, 4), np.nan)
            local_keys[keys] = global_to_local(edited.orientations, parents)
            loc_valid = np.zeros((n, cols.size), dtype=bool)
            loc_valid[keys] = ~qt.is_missing(local_keys[keys][:, cols])
            loc = _interp_columns(local_keys[:, cols], loc_valid, mode, ease)
            for j, c in enumerate(cols):  # root-first: parents are final before children
                p = parents[c]
                composed = loc[:, j] if p < 0 else qt.multiply(out[:, p], loc[:, j])
                composed = np.where(qt.is_missing(composed)[:, None], glob[:, j], composed)
                out[:, c] = composed
        kv = ~qt.is_missing(edited.orientations[:, cols])
        block = out[keys][:, cols]
        block[kv] = edited.orientations[:, cols][kv]
        out[np.ix_(keys, cols)] = block
        out[:, cols] = np.where(input_valid[:, cols, None], out[:, cols], np.nan)

    root = motion.root_positions
    if root is not None and edited.root_positions is not None:
        before, after = root[keys], np.asarray(edited.root_positions, dtype=np.float64)
        if after.shape != before.shape:
            raise ValueError(f"edit_fn returned root positions of shape {after.shape}, "
                             f"expected {before.shape}")
        if not np.array_equal(before, after, equal_nan=True):
            keyed_p = np.full_like(root, np.nan)
            keyed_p[keys] = after
            pos_mask = np.zeros(n, dtype=bool)
            pos_mask[keys] = np.all(np.isfinite(after), axis=1)
            synth = _interp_positions(keyed_p, pos_mask, mode, ease)
            root = np.where(np.all(np.isfinite(root), axis=1, keepdims=True), synth, np.nan)

    meta = dict(motion.meta)
    meta["keyframes"] = {
        "frames": [int(k) for k in keys],
        "interp": mode,
        "ease": ease,
        "space": space,
        "resynthesized": [motion.segment_names[c] for c in np.flatnonzero(changed)],
    }
    return replace(motion, orientations=out, root_positions=root, meta=meta)


# -------------------------------------------------------------------------------- artefacts
def _stats(angles_deg: np.ndarray) -> dict[str, float | None] | None:
    """:func:`motionsphere.metrics.summarize` of the angles (≥ 0), None without a finite one."""
    stats = summarize(angles_deg)
    return None if stats["max"] is None else stats


def _orientations_of(x: Motion | GroundTruth | np.ndarray, name: str, shape: tuple) -> np.ndarray:
    if isinstance(x, GroundTruth):
        x = x.motion
    q = x.orientations if isinstance(x, Motion) else np.asarray(x, dtype=np.float64)
    if q.shape != shape:
        raise InputError(None, f"{name} has orientations of shape {q.shape}, expected {shape}",
                         field=name)
    return q


def keyframe_artifacts(
    keyframe_result: Motion,
    full_edit: Motion,
    truth: Motion | GroundTruth | np.ndarray | None = None,
    *,
    keyframes: Sequence[int] | np.ndarray | KeyframeSelection | None = None,
) -> dict[str, Any]:
    """Orientation differences of the key-frame result, degrees, per segment.

    Returns ``{"frames": T, "keyframes": [...] | None, "segments": {name: {"vs_full_edit_deg": S,
    "vs_truth_deg": S, "full_edit_vs_truth_deg": S}}, "overall": {same keys}}`` with
    S = ``{"median", "p95", "max"}`` of the geodesic angle ∠(R_a, R_b) over the frames where
    both are valid (None if there is none, or no truth).  ``vs_full_edit_deg`` is the artefact
    of editing through key frames instead of every frame; comparing ``vs_truth_deg`` with
    ``full_edit_vs_truth_deg`` shows what it costs against the ground truth.  ``keyframes``
    (optional) is only recorded.
    """
    q_key = keyframe_result.orientations
    q_full = _orientations_of(full_edit, "full_edit", q_key.shape)
    q_true = None if truth is None else _orientations_of(truth, "truth", q_key.shape)
    with np.errstate(invalid="ignore"):
        diffs = {"vs_full_edit_deg": np.degrees(qt.angle_between(q_key, q_full))}
        if q_true is not None:
            diffs["vs_truth_deg"] = np.degrees(qt.angle_between(q_key, q_true))
            diffs["full_edit_vs_truth_deg"] = np.degrees(qt.angle_between(q_full, q_true))
    keys = ("vs_full_edit_deg", "vs_truth_deg", "full_edit_vs_truth_deg")
    segments = {}
    for i, name in enumerate(keyframe_result.segment_names):
        segments[name] = {k: (_stats(diffs[k][:, i]) if k in diffs else None) for k in keys}
    overall = {k: (_stats(diffs[k].ravel()) if k in diffs else None) for k in keys}
    frames = None
    if keyframes is not None:
        frames = [int(f) for f in _validate_frames(keyframes, keyframe_result.n_frames)]
    return {
        "frames": int(keyframe_result.n_frames),
        "keyframes": frames,
        "segments": segments,
        "overall": overall,
    }
