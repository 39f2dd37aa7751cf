"""Orientations and positions synthesized from their key-frame samples (SLERP, eased, spline)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .. import quaternion as qt
from .keys import KeyframeSelection, validate_frames
from .modes import check_mode, easing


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


def interp_columns(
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
    mode, ease = check_mode(mode, ease)
    q = qt.asarray(orientations)
    if q.ndim != 3:
        raise ValueError(f"orientations must have shape (T, S, 4), got {q.shape}")
    keys = validate_frames(keyframes, q.shape[0])
    valid = ~qt.is_missing(q)
    out = interp_columns(q, _keymask(keys, valid), mode, ease)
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
    mode, ease = check_mode(mode, ease)
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 2:
        raise ValueError(f"positions must have shape (T, D), got {p.shape}")
    keys = validate_frames(keyframes, p.shape[0])
    valid = np.all(np.isfinite(p), axis=1)
    out = interp_positions(p, _keymask(keys, valid), mode, ease)
    out[~valid] = np.nan
    return out


def interp_positions(p: np.ndarray, keymask: np.ndarray, mode: str, ease: str) -> np.ndarray:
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

