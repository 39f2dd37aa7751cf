"""Automatic key-frame selection: turning points, greedy insertion, refinement."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .. import quaternion as qt
from ..errors import InputError
from ..motion import Motion
from .interpolation import interp_columns
from .keys import KeyframeSelection

#: Tolerance used by :func:`select_keyframes` when neither ``count`` nor ``tolerance_deg`` is given.
DEFAULT_TOLERANCE_DEG = 5.0
#: Below this reconstruction error (degrees) another key frame gains nothing.
_EXACT_DEG = 1e-9
#: A turning point must be a swing of at least this many degrees on both sides.
TURNING_MIN_DEG = 10.0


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
        rec = interp_columns(sub_q, keymask, "slerp", "in-out")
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

