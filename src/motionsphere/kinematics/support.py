"""Which foot supports the body, frame by frame: foot chains, contact heights, stance and
flight decisions (the batch :func:`detect_support`; the streaming estimator calls the same
per-frame rules).
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import quaternion as qt
from ..savgol import savgol_filter
from ..skeleton import Skeleton
from .forward import _SIDES, _segment_quaternions, chain_joints


# ====================================================================== support detection
@dataclass(frozen=True)
class _Defaults:
    """Default parameters of the vector method, in one place for :func:`detect_support`,
    :func:`estimate_positions` and :class:`motionsphere.stream.LivePositionEstimator`
    (their docstrings say what each means)."""

    hysteresis: float = 0.02
    swing_height: float = 0.03
    land_height: float = 0.01
    land_speed: float = 0.5
    min_stance: float = 0.1
    pivot_margin: float = 0.003
    level_ground: bool = True
    settle: float = 0.15
    smooth: float = 0.1  # batch only (the live estimator does not smooth)
    flat_height: float = 0.01  # a foot is flat when its contact points are this level


_DEFAULT = _Defaults()


# The per-frame rules of the vector method live here once.  The batch estimator
# (detect_support, estimate_positions) applies them vectorized over frames; the causal live
# estimator (motionsphere.stream.LivePositionEstimator) calls the same functions on one frame
# of plain floats: the predicates below work on floats and on arrays alike.
@dataclass(frozen=True)
class _FootChain:
    """Where one foot's contact points are: the kinematic chain and points in its last frame.

    ``chain`` runs root → ``segment``; ``locals`` are the points in ``segment``'s frame
    relative to its proximal joint, named ``names``: a foot segment's ``contacts`` (heel,
    toe) and its proximal joint (the ankle, ``(0, 0, 0)``), or, without a foot segment, the
    lower leg's distal end (also called the ankle).
    """

    foot: int  # 0 right, 1 left
    side: str
    chain: tuple[int, ...]
    segment: int
    locals: tuple[tuple[float, float, float], ...]
    names: tuple[str, ...]


def _foot_chains(skeleton: Skeleton) -> tuple[_FootChain, ...]:
    """The contact point layout of both feet (right first), see :class:`_FootChain`."""
    out = []
    for f, side in enumerate(_SIDES):
        foot_name, shank_name = f"{side}_foot", f"{side}_lower_leg"
        if foot_name in skeleton:
            i = skeleton.index(foot_name)
            seg = skeleton.segments[i]
            pts = [tuple(float(x) for x in v) for v in seg.contacts.values()]
            names = list(seg.contacts)
            pts.append((0.0, 0.0, 0.0))
        elif shank_name in skeleton:
            i = skeleton.index(shank_name)
            pts = [tuple(float(x) for x in skeleton.bone_axes[i] * skeleton.lengths[i])]
            names = []
        else:
            raise ValueError(f"skeleton {skeleton.name!r} has no {side} foot or lower leg")
        names.append("ankle")
        chain = [i]
        while skeleton.parents[chain[-1]] >= 0:
            chain.append(int(skeleton.parents[chain[-1]]))
        out.append(_FootChain(f, side, tuple(reversed(chain)), i, tuple(pts), tuple(names)))
    return tuple(out)


def support_segments(skeleton: Skeleton) -> frozenset[int]:
    """The segments whose orientations :func:`estimate_positions` reads (by index).

    The chains from the root down to each foot (or lower leg) of :func:`_foot_chains`: the
    estimate of two captures that agree on these columns is the same, whatever the others.
    """
    return frozenset(i for c in _foot_chains(skeleton) for i in c.chain)


def _foot_points(
    orientations: np.ndarray, skeleton: Skeleton
) -> tuple[np.ndarray, tuple[str, ...], np.ndarray]:
    """Contact points of both feet relative to the root joint (root at the origin).

    Returns ``points (T, P, 3)``, their names (``"right_heel"``, …, ``"left_ankle"``) and the
    foot (0 right, 1 left) each belongs to, laid out by :func:`_foot_chains`: forward
    kinematics ``p_s = p_parent + R_parent o_s`` down each chain, then
    ``c_j = p_s + R_s l_j`` for the local points ``l_j`` of the chain's last segment.
    """
    chains = _foot_chains(skeleton)
    # forward kinematics of the chains root → feet only (not arms, head, distal ends)
    joints = chain_joints(orientations, skeleton, [c.segment for c in chains])
    pts, names, foot = [], [], []
    for c in chains:
        i = c.segment
        q = _segment_quaternions(orientations, i)
        for name, local in zip(c.names, c.locals, strict=True):
            # the ankle of a foot segment is its proximal joint itself (no rotation needed)
            pts.append(joints[i] if not any(local) and name == "ankle" else
                       joints[i] + qt.rotate(q, np.asarray(local)))
            names.append(f"{c.side}_{name}")
            foot.append(c.foot)
    return np.stack(pts, axis=1), tuple(names), np.asarray(foot)


def _contact_mask(names: Sequence[str]) -> np.ndarray:
    """(P,) True for the contact points (heel, toe, …) among :func:`_foot_points`' names."""
    return np.array([not n.endswith("_ankle") for n in names], dtype=bool)


def _pivot_beaten(h_pivot: Any, h_low: Any, margin: float) -> Any:
    """Pivot rule: the current pivot gives way when it is above the lowest point by ``margin``."""
    return h_pivot > h_low + margin


def _swung(d: Any, swing_height: float) -> Any:
    """The other foot, ``d`` m above the supporting one, has swung (risen ``swing_height``)."""
    return d > swing_height


def _touched_down(d: Any, speed: Any, land_height: float, land_speed: float) -> Any:
    """Touch-down of the other foot: back within ``land_height`` and planted.

    Planted: the two feet's pivots move relative to each other slower than ``land_speed``.
    """
    return (d < land_height) & (speed < land_speed)


def _below(d: Any, hysteresis: float) -> Any:
    """The other foot is lower than the supporting one by more than ``hysteresis``."""
    return d < -hysteresis


def _dragged(d: Any, speed: Any, land_speed: float, other_flat: Any, own_flat: Any) -> Any:
    """Shuffle rule: the supporting foot is the one moving, so support passes to the other.

    The other foot lies flat (all its contact points level, :func:`_flat`) and not higher
    (``d ≤ 0``) while the supporting foot rests on one point only (heel or toe, the other
    points raised), and the two feet's pivots move relative to each other faster than
    ``land_speed``: one of them slides, and a flat foot carrying the body does not — it is
    the one-point foot that drags (a turn on the spot, shuffling), which a pivoting foot,
    whose pivot stays where it is, never does.
    """
    return (d <= 0.0) & (speed > land_speed) & (other_flat > own_flat)


def _flat(heights: Sequence[float], flat_height: float) -> bool:
    """A foot with the given contact point heights (heel, toe, …; not the ankle) is flat.

    A foot without contact points (only an ankle) counts as flat, so the shuffle rule never
    fires for it.
    """
    return not heights or max(heights) - min(heights) <= flat_height


def _refractory_frames(min_stance: float, fps: float) -> int:
    """Frames after a hand-over in which support may not change again (at least one)."""
    return max(int(round(min_stance * fps)), 1)


def _first_support(h: np.ndarray) -> int:
    """The foot that starts a support run: lower on average over the rows of ``h`` (n, 2).

    Ties go to the right foot (0).  The batch estimator passes the next quarter second
    (look-ahead), the live one the current frame only.
    """
    return int(np.argmin(np.asarray(h, dtype=np.float64).mean(axis=0)))


def _hysteretic_argmin(values: np.ndarray, margin: float) -> np.ndarray:
    """Index of the lowest column per row, switching only when beaten by ``margin``.

    The state keeps its column while that column is within ``margin`` of the row minimum
    and jumps to the row's arg-min otherwise (a Schmitt trigger for ``n`` candidates).
    Rows with a NaN give −1 and the state restarts at the arg-min after them.  The loop runs
    over switches (binary search for the next frame where the current column drops out),
    not over frames.
    """
    values = np.asarray(values, dtype=np.float64)
    n_frames, n = values.shape
    out = np.full(n_frames, -1, dtype=np.int64)
    valid = np.all(np.isfinite(values), axis=1)
    if not np.any(valid):
        return out
    filled = np.where(valid[:, None], values, np.inf)
    amin = np.argmin(filled, axis=1)
    low = filled[np.arange(n_frames), amin]
    drop = _pivot_beaten(filled, low[:, None], margin) | ~valid[:, None]
    drop_frames = [np.flatnonzero(drop[:, j]) for j in range(n)]
    valid_frames = np.flatnonzero(valid)
    t = int(valid_frames[0])
    while t < n_frames:
        j = int(amin[t])
        frames = drop_frames[j]
        k = frames.searchsorted(t)  # the method: np.searchsorted's wrapper costs per call
        end = int(frames[k]) if k < frames.size else n_frames
        out[t:end] = j
        t = end
        if t < n_frames and not valid[t]:
            k = valid_frames.searchsorted(t)
            t = int(valid_frames[k]) if k < valid_frames.size else n_frames
    return out


def _savgol_window(smooth: float, fps: float) -> int:
    """Savitzky–Golay window over ``smooth`` seconds: odd, at least 5 frames."""
    return max(int(round(smooth * fps)) | 1, 5)


def _near_gap(valid: np.ndarray, window: int) -> np.ndarray:
    """(T,) bool: a missing frame lies within the centred ``window`` around the frame."""
    return np.convolve((~valid).astype(np.float64), np.ones(window), mode="same") > 0


def _decision_heights(points: np.ndarray, fps: float, smooth: float) -> np.ndarray:
    """Contact heights (T, P) for the support decisions, Savitzky–Golay smoothed.

    Smoothing (quadratic, over ``smooth`` s) keeps the shape of a step but averages out
    frame-to-frame orientation noise, which would otherwise flip support between feet
    whose heights differ by less than the noise.  Missing frames stay NaN; frames whose
    window touches a gap keep their raw value.  The result is rounded to 1e-9 m.
    """
    heights = points[..., 1].copy()
    valid = np.all(np.isfinite(points), axis=(1, 2))
    window = _savgol_window(smooth, fps)
    if heights.shape[0] >= window:
        sm = savgol_filter(np.where(valid[:, None], heights, 0.0), window, 2, axis=0)
        near_gap = _near_gap(valid, window)
        use = valid & ~near_gap
        heights[use] = sm[use]
    # Rounded to a nanometre: an exact truth has exact ties (two flat feet at one height),
    # and a tie must break the same way whatever the rounding of the orientations (the
    # segment frames a file uses, the order of a product) — not by 1e-16 of noise.
    return np.round(heights, 9)


def _pivots(heights: np.ndarray, foot: np.ndarray, pivot_margin: float) -> np.ndarray:
    """(T, 2) point index of each foot's lowest contact point, with hysteresis."""
    out = np.full((heights.shape[0], 2), -1, dtype=np.int64)
    for f in (0, 1):
        idx = np.flatnonzero(foot == f)
        local = _hysteretic_argmin(heights[:, idx], pivot_margin)
        out[:, f] = np.where(local >= 0, idx[np.maximum(local, 0)], -1)
    return out


def _next(frames: list[int], t: int, n_frames: int) -> int:
    """First entry of sorted ``frames`` that is >= t (``n_frames`` if none).

    A list and :func:`bisect.bisect_left` (``np.searchsorted``'s side="left"): the support
    loops call this a few times per hand-over, where numpy's per-call overhead dominates.
    """
    k = bisect.bisect_left(frames, t)
    return frames[k] if k < len(frames) else n_frames


def _relative_pivot_speed(points: np.ndarray, pivots: np.ndarray, valid: np.ndarray,
                          fps: float, smooth: float) -> np.ndarray:
    """(T,) speed of the two feet's pivots relative to each other, m/s.

    The world speed of the other foot's pivot if the supporting one is planted (symmetric,
    so one series serves both states): a Savitzky–Golay derivative over ``smooth`` s,
    infinite within a window of a gap, zero for a take shorter than the window.
    """
    n_frames = points.shape[0]
    rows = np.arange(n_frames)
    rel = points[rows, np.maximum(pivots[:, 0], 0)] - points[rows, np.maximum(pivots[:, 1], 0)]
    window = _savgol_window(smooth, fps)
    if n_frames < window:
        return np.zeros(n_frames)
    vel = savgol_filter(np.where(valid[:, None], rel, 0.0), window, 2, deriv=1,
                        delta=1.0 / fps, axis=0)
    speed = np.linalg.norm(vel, axis=1)
    speed[_near_gap(valid, window)] = np.inf
    return speed


def _support_states(
    points: np.ndarray,
    foot: np.ndarray,
    pivots: np.ndarray,
    fps: float,
    *,
    hysteresis: float,
    swing_height: float,
    land_height: float,
    land_speed: float,
    smooth: float,
    min_stance: float,
    heights: np.ndarray | None = None,
    contact: np.ndarray | None = None,
    speed: np.ndarray | None = None,
) -> np.ndarray:
    """The support state machine of :func:`detect_support` on precomputed contact points.

    ``heights`` are ``_decision_heights(points, fps, smooth)`` and ``speed`` the
    :func:`_relative_pivot_speed` if the caller has them; ``contact`` (P,) marks the points
    that are contact points (not ankles), for the shuffle rule (:func:`_dragged`; none
    without it).
    """
    n_frames = points.shape[0]
    if heights is None:
        heights = _decision_heights(points, fps, smooth)
    valid = np.all(np.isfinite(points), axis=(1, 2))
    out = np.full(n_frames, -1, dtype=np.int64)
    if not np.any(valid):
        return out
    h = np.stack([np.where(valid, heights[:, foot == f].min(axis=1), np.nan) for f in (0, 1)],
                 axis=1)
    if speed is None:
        speed = _relative_pivot_speed(points, pivots, valid, fps, smooth)
    # flat feet (all contact points within flat_height of each other), for the shuffle rule
    flat = np.ones((n_frames, 2), dtype=bool)
    if contact is not None:
        for f in (0, 1):
            cols = (foot == f) & contact
            if np.any(cols):
                hf = heights[:, cols]
                with np.errstate(invalid="ignore"):
                    flat[:, f] = hf.max(axis=1) - hf.min(axis=1) <= _DEFAULT.flat_height
    events = {}
    for s in (0, 1):
        d = h[:, 1 - s] - h[:, s]  # other foot's height above the supporting one
        with np.errstate(invalid="ignore"):
            dragged = (_dragged(d, speed, land_speed, flat[:, 1 - s], flat[:, s])
                       & valid & np.isfinite(speed))
            events[s] = (
                np.flatnonzero(_swung(d, swing_height)).tolist(),
                np.flatnonzero(_touched_down(d, speed, land_height, land_speed)).tolist(),
                np.flatnonzero(_below(d, hysteresis) | dragged).tolist(),
            )
    invalid = np.flatnonzero(~valid).tolist()
    valid_frames = np.flatnonzero(valid).tolist()
    refractory = _refractory_frames(min_stance, fps)
    ahead = max(int(round(0.25 * fps)), 1)

    def first_state(t0: int) -> int:
        # at a start both feet may be down with one about to lift: take the foot that stays
        # lower over the next quarter second
        seg = h[t0:t0 + ahead]
        return _first_support(seg[np.all(np.isfinite(seg), axis=1)])

    t = int(valid_frames[0])
    state = first_state(t)
    while t < n_frames:
        swing, land, lower = events[state]
        gap = _next(invalid, t, n_frames)
        # no switch within `min_stance` of the last one: right after touch-down the old foot
        # is still down and noise must not hand support back to it
        t_min = t + refractory
        t_swing = _next(swing, t, n_frames)
        t_land = (_next(land, max(t_swing, t_min), n_frames) if t_swing < n_frames
                  else n_frames)
        t_lower = _next(lower, t_min, n_frames)
        switch = min(t_land, t_lower)
        stop = min(switch, gap)
        out[t:stop] = state
        if stop == gap and gap < n_frames:
            t = _next(valid_frames, gap, n_frames)
            if t < n_frames:
                state = first_state(t)
            continue
        t = switch
        state = 1 - state
    return out


def detect_support(
    orientations: np.ndarray,
    skeleton: Skeleton,
    fps: float = 60.0,
    *,
    hysteresis: float = _DEFAULT.hysteresis,
    swing_height: float = _DEFAULT.swing_height,
    land_height: float = _DEFAULT.land_height,
    land_speed: float = _DEFAULT.land_speed,
    min_stance: float = _DEFAULT.min_stance,
    pivot_margin: float = _DEFAULT.pivot_margin,
    smooth: float = _DEFAULT.smooth,
) -> np.ndarray:
    """Supporting foot per frame from orientations alone: 0 right, 1 left, −1 unknown.

    ``h_f`` is the height of foot ``f``'s lowest contact point (heel, toe or ankle)
    relative to the pelvis (forward kinematics, world axes).  Starting with the lower foot,
    support passes to the other foot ``o`` when

    * it has swung (risen ``swing_height`` m above the supporting foot since the last
      hand-over) and has come down again to within ``land_height`` m of it while the two
      feet's pivots move relative to each other slower than ``land_speed`` m/s — i.e. it
      is planted (touch-down, the start of double support); or
    * it is lower than the supporting foot by more than ``hysteresis`` m, or
    * it lies flat (its contact points within 1 cm of each other) and not higher while the
      supporting foot rests on one point only and the two pivots move relative to each
      other faster than ``land_speed``: the supporting foot is the one dragging (a turn on
      the spot, shuffling; :func:`_dragged`),

    but never within ``min_stance`` s of the previous hand-over.

    Handing over at touch-down rather than at the old foot's lift-off keeps the anchor on
    a foot that is really planted; the swing requirement is the hysteresis that stops
    chatter during double support.  Velocities are Savitzky–Golay derivatives over
    ``smooth`` s.  Frames with a missing pelvis/leg/foot orientation give −1.  Flight phases
    need the position estimate and are found by :func:`estimate_positions`.
    """
    with np.errstate(invalid="ignore"):
        points, names, foot = _foot_points(np.asarray(orientations, dtype=np.float64),
                                           skeleton)
    pivots = _pivots(_decision_heights(points, fps, smooth), foot, pivot_margin)
    return _support_states(points, foot, pivots, fps, hysteresis=hysteresis,
                           swing_height=swing_height, land_height=land_height,
                           land_speed=land_speed, smooth=smooth, min_stance=min_stance,
                           contact=_contact_mask(names))
