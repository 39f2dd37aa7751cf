"""Vector-based pelvis position estimation (paper §V-B, its ref. [9]).

IMUs give orientations only.  The pelvis position follows from them by the *vector* method:
while a foot supports the body, its contact point with the ground stays fixed in the world,
and the pelvis is that anchor minus the forward-kinematic vector pelvis → contact point,

``r(t) = A_k − c_a(t)``,   ``c_a(t) = (FK of the leg chain with the root at the origin)``.

At each hand-over (a new stance foot, or a roll from heel to toe) the new anchor is placed
where the new contact point is at that frame, so ``r`` is continuous; a flat floor pulls the
anchor's height back to the floor over a short settling time so that hand-over offsets do
not accumulate vertically.  See :func:`estimate_positions`; its causal one-frame-at-a-time
form, :class:`motionsphere.stream.LivePositionEstimator`, calls the same per-frame rules.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..savgol import savgol_filter
from ..skeleton import Skeleton
from .forward import _UP, GRAVITY
from .support import (
    _DEFAULT,
    _contact_mask,
    _decision_heights,
    _foot_points,
    _near_gap,
    _next,
    _pivots,
    _relative_pivot_speed,
    _savgol_window,
    _support_states,
)


# ====================================================================== estimation
@dataclass
class PositionEstimate:
    """Result of :func:`estimate_positions`.

    Attributes
    ----------
    root : (T, 3) estimated root (pelvis joint) positions, metres; NaN where orientations
        are missing.
    feet : contact point trajectories (T, 3) by name: ``right_heel``, ``right_toe``,
        ``right_ankle``, ``left_heel``, ``left_toe``, ``left_ankle``.
    support : (T,) int, −1 no support (flight or missing data), 0 right foot, 1 left foot.
    anchor : (T,) int index into ``anchor_names`` of the contact point held fixed, −1 none.
    anchor_names : names of the contact points, as in ``feet``.
    flight : (T,) bool, frames extrapolated ballistically (no foot on the ground).
    missing : (T,) bool, frames whose leg/foot orientations are missing (root NaN).
    notes : human-readable reports (flights, gaps, hand-overs).
    fps : frame rate of the input.
    """

    root: np.ndarray
    feet: dict[str, np.ndarray]
    support: np.ndarray
    anchor: np.ndarray
    anchor_names: tuple[str, ...]
    flight: np.ndarray
    missing: np.ndarray
    notes: list[str] = field(default_factory=list)
    fps: float = 60.0

    @property
    def n_steps(self) -> int:
        """Number of support hand-overs between feet (steps)."""
        s = self.support[self.support >= 0]
        return int(np.count_nonzero(np.diff(s) != 0))


def _settle(tau: Any, settle_frames: float | None) -> Any:
    """Weight of a hand-over's height offset ``tau`` frames after it: 1 → 0, C¹ cosine.

    ``w(τ) = ½ (1 + cos(π clip(τ / N, 0, 1)))`` over ``N = settle_frames``; a step at 0 for
    ``N ≤ 0``; 1 (no floor) for None.  ``tau`` an array (batch) or a number (live: plain
    ``math``, as numpy costs µs per scalar call).
    """
    if not isinstance(tau, np.ndarray) and settle_frames is not None:
        cos, clip = math.cos, (lambda x: min(max(x, 0.0), 1.0))
    else:
        tau = np.asarray(tau, dtype=np.float64)
        cos, clip = np.cos, (lambda x: np.clip(x, 0.0, 1.0))
    if settle_frames is None:
        return np.ones_like(tau)
    if settle_frames <= 0:
        return 1.0 * (tau <= 0)
    return 0.5 * (1.0 + cos(np.pi * clip(tau / settle_frames)))


def _frame_ranges(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive (first, last) frames of every run of True in ``mask``."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    d = np.flatnonzero(np.diff(m.astype(np.int8)))
    return [(int(a), int(b) - 1) for a, b in zip(d[::2], d[1::2], strict=True)]


def _span(first: int, last: int, fps: float) -> str:
    return f"frames {first}–{last} ({(last - first + 1) / fps:.2f} s)"


class _Anchor:
    """The anchor ``A`` of the current pivot and the root it implies (vector method).

    Stance: ``r(t) = A − c_a(t)``.  A hand-over at frame ``t`` onto pivot ``b`` places
    ``A' = r(t) + c_b(t)``, so the root is continuous there.  With a level floor
    (``settle_frames`` not None) the anchor's height is ``floor + offset · w(t − t_offset)``,
    the hand-over's height offset above the floor fading out (:func:`_settle`, step 3 of
    :func:`estimate_positions`); otherwise ``A[1]`` itself.

    One frame of plain floats (``frames`` an int, ``c`` an (x, y, z) of floats: the live
    estimator) or many (``frames`` an ascending array, ``c`` the (3, n) coordinates over
    them: the batch estimator).  ``pivot`` is the caller's key for the contact point.
    """

    def __init__(self, floor: float, settle_frames: float | None) -> None:
        self.floor = floor
        self.settle_frames = settle_frames
        self.pivot: Any = -1
        self.A: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.offset = 0.0
        self.t_offset = 0

    def height(self, frames: Any) -> Any:
        """The anchor's height at ``frames`` (a float for an int, an array for an array)."""
        array = isinstance(frames, np.ndarray)
        if self.settle_frames is None:
            h = self.A[1]
        elif self.offset == 0.0 or (
            (not array or frames.size) and (frames[0] if array else frames) - self.t_offset
            >= self.settle_frames
            # settle ≤ 0 (no ramp): the batch puts the anchor on the floor at the hand-over
            # frame itself, the live estimator keeps it there for that frame (as they were)
            and (array or self.settle_frames > 0)
        ):
            h = self.floor  # settled (the common case): w = 0
        else:
            return self.floor + self.offset * _settle(frames - self.t_offset,
                                                      self.settle_frames)
        return np.full(frames.shape, h) if array else h

    def implied_root(self, frames: Any, c: Any) -> tuple[Any, Any, Any]:
        """``r = A − c`` for the pivot's contact point ``c`` at ``frames``, as (x, y, z)."""
        return (self.A[0] - c[0], self.height(frames) - c[1], self.A[2] - c[2])

    def place(self, t: int, pivot: Any, anchor: Any) -> None:
        """Put the anchor of ``pivot`` at ``anchor`` from frame ``t`` on."""
        self.A = (float(anchor[0]), float(anchor[1]), float(anchor[2]))
        self.pivot = pivot
        self.offset = self.A[1] - self.floor
        self.t_offset = t

    def hand_over(self, t: int, pivot: Any, root: Any, c: Any) -> None:
        """Hand over to ``pivot`` at frame ``t``: ``A' = r(t) + c_b(t)`` (root continuous)."""
        self.place(t, pivot, (root[0] + c[0], root[1] + c[1], root[2] + c[2]))


class _Stance(_Anchor):
    """:class:`_Anchor` over the whole take: the batch estimator's stance.

    ``points`` are all contact points (T, P, 3); ``pivot`` is a column of it.  After a step
    the root cross-fades from the previous stance (``prev``) over the double-support frames.

    The hand-over loop calls these methods once or twice per pivot change (every couple of
    frames in a walk), mostly on one frame, so they avoid numpy's per-call overhead: a
    frame range is filled in place from a precomputed frame index, and a single frame is
    computed on plain floats.  Both give exactly the values of :meth:`_Anchor.height` and
    :meth:`_Anchor.implied_root` with the **array** semantics (the batch's; with
    ``settle_frames ≤ 0`` the anchor is on the floor at the hand-over frame itself): the
    same IEEE operations in the same order, and the ramp's cosine from ``np.cos`` (the
    array ufunc's own loop) rather than ``math.cos``.
    """

    def __init__(self, points: np.ndarray, floor: float, settle_frames: float | None) -> None:
        super().__init__(floor, settle_frames)
        self.points = points
        self.frames = np.arange(points.shape[0])
        self.prev: _Stance | None = None
        self.blend_start = 0
        self.blend_len = 0
        self.sid: int | None = None  # the _StanceFill record of the current parameters
        # the settle ramp w(τ) tabulated once for τ = 0 … T frames since the hand-over
        # (elementwise, so the same values as computed per range; constant from τ ≥ N on)
        self.ramp: np.ndarray | None = None
        if settle_frames is not None and settle_frames > 0:
            n = points.shape[0]
            k = n if not settle_frames < n else math.ceil(settle_frames)
            ramp = _settle(np.arange(k + 1), settle_frames)
            self.ramp = np.concatenate([ramp, np.full(n - k, ramp[-1])])

    def _heights(self, start: int, stop: int) -> Any:
        """``height(np.arange(start, stop))``: the array semantics, a float when constant."""
        sf = self.settle_frames
        if sf is None:
            return self.A[1]
        if self.offset == 0.0 or (stop > start and start - self.t_offset >= sf):
            return self.floor
        tau = start - self.t_offset
        if self.ramp is None or tau < 0:
            return self.floor + self.offset * _settle(self.frames[start:stop] - self.t_offset, sf)
        return self.floor + self.offset * self.ramp[tau:tau + stop - start]

    def _height_at(self, t: int) -> float:
        """``height(np.array([t]))[0]`` on plain floats (see the class docstring)."""
        sf = self.settle_frames
        if sf is None:
            return self.A[1]
        tau = t - self.t_offset
        if self.offset == 0.0 or tau >= sf:
            return self.floor
        if self.ramp is not None and tau >= 0:
            w = float(self.ramp[tau])
        else:  # settle_frames <= 0 (a step at the hand-over), or before the hand-over
            w = float(_settle(np.array([tau]), sf)[0])
        return self.floor + self.offset * w

    def own_at(self, t: int) -> tuple[float, float, float]:
        """``own(t, t + 1)[0]`` as plain floats."""
        cx, cy, cz = self.points[t, self.pivot].tolist()
        return (self.A[0] - cx, self._height_at(t) - cy, self.A[2] - cz)

    def own(self, start: int, stop: int) -> np.ndarray:
        """Root over frames [start, stop) from this pivot alone: ``r = A − c_a(t)``."""
        r = np.subtract(self.A, self.points[start:stop, self.pivot])
        r[:, 1] = np.subtract(self._heights(start, stop), self.points[start:stop, self.pivot, 1])
        return r

    def root_at_tuple(self, t: int) -> tuple[float, float, float]:
        """``root(t, t + 1)[0]`` as plain floats (the cross-fade's smoothstep included)."""
        r = self.own_at(t)
        if self.prev is not None and self.blend_start <= t < self.blend_start + self.blend_len:
            x = (t - self.blend_start) / self.blend_len
            w = x * x * (3.0 - 2.0 * x)
            p = self.prev.root_at_tuple(t)
            r = ((1.0 - w) * p[0] + w * r[0], (1.0 - w) * p[1] + w * r[1],
                 (1.0 - w) * p[2] + w * r[2])
        return r

    def roots_at(self, start: int, stop: int) -> list[tuple[float, float, float]]:
        """``[root_at_tuple(t) for t in range(start, stop)]``, the pivot's rows read at once."""
        a0, a2 = self.A[0], self.A[2]
        out = [(a0 - cx, self._height_at(t) - cy, a2 - cz) for t, (cx, cy, cz) in zip(
            range(start, stop), self.points[start:stop, self.pivot].tolist(), strict=True)]
        prev = self.prev
        if prev is not None:
            lo = max(start, self.blend_start)
            hi = min(stop, self.blend_start + self.blend_len)
            for t, p in zip(range(lo, hi), prev.roots_at(lo, hi) if lo < hi else (),
                            strict=True):
                x = (t - self.blend_start) / self.blend_len
                w = x * x * (3.0 - 2.0 * x)
                r = out[t - start]
                out[t - start] = ((1.0 - w) * p[0] + w * r[0], (1.0 - w) * p[1] + w * r[1],
                                  (1.0 - w) * p[2] + w * r[2])
        return out

    def root(self, start: int, stop: int) -> np.ndarray:
        """Root over [start, stop), cross-faded from the previous stance after a step."""
        if stop - start == 1:
            return np.array([self.root_at_tuple(start)])
        r = self.own(start, stop)
        lo, hi = max(start, self.blend_start), min(stop, self.blend_start + self.blend_len)
        if self.prev is not None and lo < hi:
            x = (self.frames[lo:hi] - self.blend_start) / self.blend_len
            w = (x * x * (3.0 - 2.0 * x))[:, None]
            r[lo - start:hi - start] = (1.0 - w) * self.prev.root(lo, hi) + w * r[
                lo - start:hi - start]
        return r

    def root_at(self, t: int) -> np.ndarray:
        return np.array(self.root_at_tuple(t))

    def place(self, t: int, pivot: Any, anchor: Any) -> None:
        super().place(t, pivot, anchor)
        self.sid = None

    def restart(self, t: int, pivot: int, root_t: np.ndarray) -> None:
        """Restart at frame ``t`` on ``pivot`` so that the root there is ``root_t``."""
        self.hand_over(t, pivot, np.asarray(root_t, dtype=np.float64), self.points[t, pivot])
        self.prev = None

    def pivot_over(self, t: int, pivot: int) -> None:
        """Roll to another contact point of the same foot (rigid: ``A' − c' = A − c``)."""
        self.hand_over(t, pivot, self.own_at(t), self.points[t, pivot].tolist())

    def step_over(self, t: int, pivot: int, n_frames: int) -> None:
        """Step onto another foot at ``t``; both feet planted for ``n_frames`` frames.

        The new anchor is the mean of ``r_old(τ) + c_b(τ)`` over those frames (averaging
        out orientation noise and the bias of the frame that triggered the hand-over), and
        the root cross-fades from the old stance to the new one over them (C⁰ at ``t``).
        """
        old = object.__new__(_Stance)  # a shallow copy (copy.copy, without its overhead)
        old.__dict__.update(self.__dict__)
        if old.prev is not None and old.blend_start + old.blend_len <= t:
            old.prev = None
            old.sid = None
        n_frames = max(int(n_frames), 1)
        # Σ_τ old.root(τ) + c_b(τ) on floats (a few frames: numpy's per-call overhead would
        # dominate), summed row after row from the first as numpy's reduce over rows does
        sx = sy = sz = 0.0
        for k, ((rx, ry, rz), (cx, cy, cz)) in enumerate(zip(
                old.roots_at(t, t + n_frames), self.points[t:t + n_frames, pivot].tolist(),
                strict=True)):
            if k:
                sx, sy, sz = sx + (rx + cx), sy + (ry + cy), sz + (rz + cz)
            else:
                sx, sy, sz = rx + cx, ry + cy, rz + cz
        self.place(t, pivot, (sx / n_frames, sy / n_frames, sz / n_frames))  # the mean
        self.prev, self.blend_start, self.blend_len = old, t, n_frames


class _StanceFill:
    """The stance runs' roots, :meth:`_Stance.root` over each ``[start, stop)``, filled in bulk.

    The hand-over loop records each run with the parameters of its stance (and of the
    stances it cross-fades from); :meth:`flush` evaluates them all at once, vectorized over
    frames: the same IEEE operations in the same order as :meth:`_Stance.root` (so the same
    values to the last bit) without numpy's per-call overhead on runs of a few frames.  The
    loop flushes before it reads ``root`` back.  Without a settle ramp (``level_ground``
    off) each run is computed at once, as :meth:`_Stance.root` does.
    """

    def __init__(self, stance: _Stance, root: np.ndarray) -> None:
        self.root = root
        self.points = stance.points
        self.ramp = stance.ramp
        self.floor = stance.floor
        self.settle_frames = stance.settle_frames
        self.runs: list[tuple[int, int, int]] = []
        # per recorded stance: A_x, A_z, pivot, offset, t_offset, prev record, blend start/len
        self.stances: list[tuple[float, float, int, float, int, int, int, int]] = []

    def _record(self, s: _Stance) -> int:
        if s.sid is None:  # parameters changed since the last record (or never recorded)
            prev = -1 if s.prev is None else self._record(s.prev)
            s.sid = len(self.stances)
            self.stances.append((s.A[0], s.A[2], s.pivot, s.offset, s.t_offset, prev,
                                 s.blend_start, s.blend_len))
        return s.sid

    def add(self, s: _Stance, start: int, stop: int) -> None:
        """``root[start:stop] = s.root(start, stop)``, now or at the next :meth:`flush`."""
        if self.ramp is None:
            self.root[start:stop] = s.root(start, stop)
        elif stop > start:
            self.runs.append((start, stop, self._record(s)))

    def flush(self) -> None:
        if not self.runs:
            return
        start, stop, sid = np.array(self.runs, dtype=np.int64).T
        self.runs = []
        # float64 holds the integer columns exactly (frame and point indices)
        frames, values = self._roots(start, stop, sid, np.array(self.stances, dtype=np.float64))
        self.root[frames] = values

    def _roots(self, start: np.ndarray, stop: np.ndarray, sid: np.ndarray,
               table: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Frames and roots (n, 3) of the ranges ``[start, stop)`` of stances ``sid``."""
        length = stop - start
        first = np.concatenate([[0], np.cumsum(length)[:-1]])  # offset of each range
        rec = np.repeat(np.arange(start.size), length)
        frames = np.arange(rec.size) - first[rec] + start[rec]
        par = table[sid]
        ax, az = par[:, 0].astype(np.float64), par[:, 1].astype(np.float64)
        pivot, offset = par[:, 2].astype(np.int64), par[:, 3].astype(np.float64)
        t_offset, prev = par[:, 4].astype(np.int64), par[:, 5].astype(np.int64)
        c = self.points[frames, pivot[rec]]
        # _Stance._heights: on the floor for the whole range when settled at its start
        settled = (offset == 0.0) | (start - t_offset >= self.settle_frames)
        tau = frames - t_offset[rec]
        weight = self.ramp[np.maximum(tau, 0)]
        early = start < t_offset  # a range before its hand-over (the loop makes none)
        if np.any(early):
            weight = np.where(early[rec], _settle(tau, self.settle_frames), weight)
        ramped = self.floor + offset[rec] * weight
        height = np.where(settled[rec], self.floor, ramped)
        r = np.stack([ax[rec] - c[:, 0], height - c[:, 1], az[rec] - c[:, 2]], axis=1)
        # the cross-fade from the previous stance over [blend_start, blend_start + len)
        b_start, b_len = par[:, 6].astype(np.int64), par[:, 7].astype(np.int64)
        lo, hi = np.maximum(start, b_start), np.minimum(stop, b_start + b_len)
        fade = np.flatnonzero((prev >= 0) & (lo < hi))
        if fade.size:
            sub_frames, sub = self._roots(lo[fade], hi[fade], prev[fade], table)
            k = np.repeat(fade, hi[fade] - lo[fade])
            at = sub_frames - start[k] + first[k]
            x = (sub_frames - b_start[k]) / b_len[k]
            w = (x * x * (3.0 - 2.0 * x))[:, None]
            r[at] = (1.0 - w) * sub + w * r[at]
        return frames, r


def estimate_positions(
    orientations: np.ndarray,
    skeleton: Skeleton,
    fps: float,
    *,
    initial_root: Sequence[float] | np.ndarray | None = None,
    hysteresis: float = _DEFAULT.hysteresis,
    swing_height: float = _DEFAULT.swing_height,
    land_height: float = _DEFAULT.land_height,
    land_speed: float = _DEFAULT.land_speed,
    min_stance: float = _DEFAULT.min_stance,
    pivot_margin: float = _DEFAULT.pivot_margin,
    level_ground: bool = _DEFAULT.level_ground,
    settle: float = _DEFAULT.settle,
    blend: float = 0.1,
    detect_flight: bool = True,
    takeoff_accel: float = 1.5 * GRAVITY,
    takeoff_speed: float = 0.3,
    smooth: float = _DEFAULT.smooth,
    max_flight: float = 1.5,
) -> PositionEstimate:
    """Pelvis and foot positions from orientations alone (vector method, paper §V-B).

    Per frame (all vectors from forward kinematics with the root at the origin, so
    ``c_j(t)`` is contact point ``j`` relative to the pelvis, in world axes):

    1. **Support** (:func:`detect_support`, parameters ``hysteresis``, ``swing_height``,
       ``land_height``, ``land_speed``, ``min_stance``): starts on the lower foot and passes
       to the other at its touch-down; within the supporting foot the **pivot** is its
       lowest contact point (heel, toe or ankle) with ``pivot_margin`` hysteresis, so a
       step rolls heel → toe about the point that is on the ground.
    2. **Stance**: the pivot's world position ``A`` is fixed; the root is ``r = A − c_a(t)``.
    3. **Hand-over** (new pivot ``b`` at frame ``t``): ``A' = r(t) + c_b(t)`` with ``r(t)``
       from the old pivot, so the root is continuous.  On a step (the other foot) ``A'`` is
       averaged over the double-support frames (until the old foot lifts or the feet move
       relative to each other faster than ``land_speed``, at most ``blend`` s) and the
       root cross-fades from the old leg's estimate to the new one over them: that
       averages out orientation noise, which every step would otherwise add to the anchor
       (a random walk).  With ``level_ground`` the height of
       ``A'`` above the floor (the first pivot's height) fades to zero over ``settle``
       seconds (cosine ramp), so the small offsets of many hand-overs do not accumulate.
    4. **Flight** (``detect_flight``): the ground can only push, so a supported body cannot
       fall faster than gravity.  Where the pivot accelerates upward relative to the pelvis
       by more than ``takeoff_accel`` (so the pelvis would have to accelerate downward that
       fast for the foot to stay put; Savitzky–Golay derivatives over ``smooth`` s) while
       the pelvis rises faster than ``takeoff_speed`` m/s, the foot has left the ground.
       The root is then extrapolated ballistically, ``r = r₀ + v₀ τ − ½ g τ² ŷ``, until a
       contact point reaches the floor (landing: a hand-over) or ``max_flight`` s pass.
       Those frames have ``support == −1`` and ``flight`` set, and are reported in ``notes``.
    5. **Missing data**: frames with a NaN pelvis/leg/foot orientation get a NaN root and
       ``support == −1``; afterwards the estimate resumes where the pelvis would be at its
       horizontal velocity of the last half second.  Reported, never invented.

    The loop runs over hand-overs and flights, not frames; the stance runs it finds are
    filled in one vectorized pass (:class:`_StanceFill`), a step's anchor is averaged on
    plain floats (36,000 frames of walking: 0.13 s of CPU on a 2-core machine at load 6).

    The per-frame rules are defined once in this module and shared with the causal
    :class:`motionsphere.stream.LivePositionEstimator`: the contact point layout
    (``_foot_chains``), the pivot margin (``_pivot_beaten``), the support rules (``_swung``,
    ``_touched_down``, ``_below``, ``_refractory_frames``, ``_first_support``), the anchor with
    its hand-over and settle ramp (``_Anchor``, ``_settle``) and the defaults (``_DEFAULT``).
    What only this estimator does, because it looks ahead or back over the take:

    * decisions on Savitzky–Golay-smoothed heights (centred, ``smooth`` s) and a centred
      derivative for the relative pivot speed (live: raw heights, backward difference);
    * the first foot, at the start and after a gap, is the one lower over the next 0.25 s
      (live: lower in that frame);
    * double support: the new anchor averaged over the double-support frames and the root
      cross-faded over them (live: placed at the touch-down frame);
    * flight (step 4: centred derivatives for take-off; live: none);
    * after a gap, the horizontal position carried on at the last half second's velocity
      (live: the last pivot held planted); ``initial_root`` (live: above the origin);
    * quaternions used as given (live: normalized); with ``settle = 0`` the anchor is on the
      floor at the hand-over frame itself (live: one frame later).

    On a clean walk, where none of these changes a decision, the two agree to 1e-9
    (``tests/test_stream.py``); the full list is in the live estimator's docstring.

    Parameters
    ----------
    orientations : (T, S, 4) global orientations R_s.
    skeleton : segment lengths and contact points (e.g. :func:`skeleton_from_truth`).
    fps : frame rate, Hz.
    initial_root : root position at the first valid frame; default above the origin with
        the floor at y = 0.
    """
    orientations = np.asarray(orientations, dtype=np.float64)
    if orientations.ndim != 3 or orientations.shape[1:] != (len(skeleton), 4):
        raise ValueError(
            f"orientations must have shape (T, {len(skeleton)}, 4), got {orientations.shape}"
        )
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be positive, got {fps}")
    n_frames = orientations.shape[0]
    dt = 1.0 / fps
    with np.errstate(invalid="ignore"):
        points, names, foot = _foot_points(orientations, skeleton)
    valid = np.all(np.isfinite(points), axis=(1, 2))
    missing = ~valid
    heights = points[..., 1]
    rows = np.arange(n_frames)

    # 1. support foot and pivot per frame
    decide = _decision_heights(points, fps, smooth)
    foot_h = np.stack([decide[:, foot == f].min(axis=1) for f in (0, 1)], axis=1)
    pivots = _pivots(decide, foot, pivot_margin)
    rel_speed = _relative_pivot_speed(points, pivots, valid, fps, smooth)
    support_foot = _support_states(points, foot, pivots, fps, hysteresis=hysteresis,
                                   swing_height=swing_height, land_height=land_height,
                                   land_speed=land_speed, smooth=smooth, min_stance=min_stance,
                                   heights=decide, contact=_contact_mask(names),
                                   speed=rel_speed)
    anchor = np.where(support_foot >= 0, pivots[rows, np.maximum(support_foot, 0)], -1)
    anchor[~valid] = -1

    # 4. take-off candidates
    acc = np.zeros_like(heights)
    takeoff = np.zeros(n_frames, dtype=bool)
    window = _savgol_window(smooth, fps)
    if detect_flight and n_frames >= window:
        h = np.where(valid[:, None], heights, 0.0)
        acc = savgol_filter(h, window, 2, deriv=2, delta=dt, axis=0)
        vel = savgol_filter(h, window, 2, deriv=1, delta=dt, axis=0)
        near_gap = _near_gap(valid, window)
        a_ = np.maximum(anchor, 0)
        takeoff = (
            (anchor >= 0) & ~near_gap
            & (acc[rows, a_] > takeoff_accel) & (-vel[rows, a_] > takeoff_speed)
        )
    takeoff_runs = _frame_ranges(takeoff)

    root = np.full((n_frames, 3), np.nan)
    flight = np.zeros(n_frames, dtype=bool)
    notes: list[str] = []
    valid_frames = np.flatnonzero(valid)
    for first, last in _frame_ranges(missing):
        notes.append(
            f"orientations missing in {_span(first, last, fps)}: no position there (NaN)"
            + ("" if first == 0 or last == n_frames - 1
               else "; resumed with the pelvis carried on at its last horizontal velocity")
        )
    if valid_frames.size == 0:
        notes.append("no frame has complete pelvis/leg/foot orientations: no position estimate")
        return _result(root, points, names, anchor, foot, flight, missing, notes, fps)

    t = int(valid_frames[0])
    a0 = int(anchor[t])
    r0 = (np.array([0.0, -points[t, a0, 1], 0.0]) if initial_root is None
          else np.asarray(initial_root, dtype=np.float64).reshape(3))
    settle_frames = settle * fps if level_ground else None
    blend_frames = int(round(blend * fps))
    state = _Stance(points, float(r0[1] + points[t, a0, 1]), settle_frames)
    state.restart(t, a0, r0)
    fill = _StanceFill(state, root)
    changes = (np.flatnonzero(anchor[1:] != anchor[:-1]) + 1).tolist()  # for bisect
    # double support ends where the old foot (index) lifts off or the feet slide apart
    lift_frames = [np.flatnonzero(~valid | (foot_h[:, f] - foot_h[:, 1 - f] > hysteresis)
                                  | (rel_speed > land_speed)).tolist() for f in (0, 1)]
    max_flight_frames = max(int(round(max_flight * fps)), 2)
    next_takeoff = 0
    n_flights = 0
    # per-frame flags as lists: the loop reads single entries (numpy scalars cost more)
    valid_l, anchor_l, foot_l = valid.tolist(), anchor.tolist(), foot.tolist()

    while t < n_frames:
        if not valid_l[t]:  # 5. a gap: carry the pelvis on at its last horizontal velocity
            k = np.searchsorted(valid_frames, t)
            if k >= valid_frames.size:
                break
            fill.flush()  # the last half second is read back
            t_new = int(valid_frames[k])
            lo = max(t - int(round(0.5 * fps)), 0)
            seen = np.flatnonzero(np.all(np.isfinite(root[lo:t]), axis=1)) + lo
            velocity = np.zeros(3)
            if seen.size >= 2:
                velocity = (root[seen[-1]] - root[seen[0]]) / ((seen[-1] - seen[0]) * dt)
                velocity[1] = 0.0
            resume = state.root_at(t_new)  # the supporting contact held planted (vertical)
            if seen.size:
                resume[[0, 2]] = (root[seen[-1]] + velocity * (t_new - seen[-1]) * dt)[[0, 2]]
            t = t_new
            state.restart(t, int(anchor[t]), resume)
            continue
        k = bisect.bisect_right(changes, t)
        run_end = changes[k] if k < len(changes) else n_frames
        while next_takeoff < len(takeoff_runs) and takeoff_runs[next_takeoff][1] < t:
            next_takeoff += 1
        t_lift = None
        if next_takeoff < len(takeoff_runs) and max(takeoff_runs[next_takeoff][0], t) < run_end:
            s0, s1 = takeoff_runs[next_takeoff]
            # take-off: right after the frame in which the pelvis rose fastest (the leg
            # reaches full extension and stops pushing), searched around the violation
            seg = np.arange(max(s0 - window // 2, t + 1), min(s1 + 1, run_end))
            if seg.size:
                rise = heights[seg - 1, state.pivot] - heights[seg, state.pivot]
                t_lift = int(seg[np.argmax(rise)]) + 1
                if t_lift >= run_end or t_lift - 2 < t:
                    t_lift = None
        if t_lift is not None:
            r_prev = state.root_at(t_lift - 1)
            v0 = (r_prev - state.root_at(t_lift - 2)) * fps  # last stance velocity
            floor_here = float(state.height(np.array([t_lift - 1]))[0])
            horizon = min(n_frames, t_lift + max_flight_frames)
            tau = (np.arange(t_lift, horizon + 1) - (t_lift - 1)) * dt
            ball = r_prev + v0 * tau[:, None] - 0.5 * GRAVITY * tau[:, None] ** 2 * _UP
            ok = valid[t_lift:horizon]
            low = np.where(ok, np.min(np.where(ok[:, None], heights[t_lift:horizon], 0), 1), 0)
            touch = np.flatnonzero((ball[:-1, 1] + low <= floor_here) | ~ok)
            if touch.size and touch[0] < 2:
                next_takeoff += 1  # the foot never left the ground (noise): stay in stance
                continue
        stop = run_end if t_lift is None else t_lift
        fill.add(state, t, stop)  # root[t:stop] = state.root(t, stop), filled in bulk
        if t_lift is None:
            t = run_end
            if t < n_frames and valid_l[t]:
                b, a_old = anchor_l[t], state.pivot
                if foot_l[b] == foot_l[a_old]:
                    state.pivot_over(t, b)
                else:
                    # double support: until the old foot lifts off or slides (the feet
                    # move relative to each other: a shuffle), a gap, or `blend` s
                    end = min(n_frames, t + max(blend_frames, 1))
                    lifted = min(_next(lift_frames[foot_l[a_old]], t, end), end)
                    state.step_over(t, b, lifted - t)
            continue

        # flight frames [t_lift, land)
        next_takeoff += 1
        n_flights += 1
        land = t_lift + (int(touch[0]) if touch.size else horizon - t_lift)
        root[t_lift:land] = ball[: land - t_lift]
        flight[t_lift:land] = True
        if land >= n_frames:
            how = "the data end in flight"
        elif not valid[land]:
            how = "orientations go missing in flight"
        elif not touch.size:
            how = f"no landing within {max_flight:g} s; support resumed at the lowest foot"
        else:
            how = f"landed on the {names[int(anchor[land])].replace('_', ' ')}"
        notes.append(
            f"no support in {_span(t_lift, land - 1, fps)}, flight: root extrapolated "
            f"ballistically from take-off velocity ({v0[0]:+.2f}, {v0[1]:+.2f}, {v0[2]:+.2f}) "
            f"m/s; {how}"
        )
        t = land
        if land < n_frames:
            if valid[land]:
                state.restart(land, int(anchor[land]), ball[land - t_lift])
            else:  # a gap right after the flight: continue from the last ballistic point
                state.restart(land - 1, int(anchor[land - 1]), root[land - 1])
    fill.flush()
    anchor[flight | missing] = -1
    return _result(root, points, names, anchor, foot, flight, missing, notes, fps)


def _result(
    root: np.ndarray,
    points: np.ndarray,
    names: tuple[str, ...],
    anchor: np.ndarray,
    foot: np.ndarray,
    flight: np.ndarray,
    missing: np.ndarray,
    notes: list[str],
    fps: float,
) -> PositionEstimate:
    feet = {n: root + points[:, j] for j, n in enumerate(names)}
    support = np.where(anchor >= 0, foot[np.maximum(anchor, 0)], -1)
    return PositionEstimate(
        root=root, feet=feet, support=support.astype(np.int64), anchor=anchor,
        anchor_names=names, flight=flight, missing=missing, notes=notes, fps=float(fps),
    )
