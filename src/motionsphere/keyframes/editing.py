"""Editing through key frames, and how far that is from the per-frame edit and the truth."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from .. import quaternion as qt
from ..errors import InputError
from ..metrics import summarize
from ..motion import GroundTruth, Motion, global_to_local
from .interpolation import interp_columns, interp_positions
from .keys import KeyframeSelection, validate_frames
from .modes import check_mode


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
    mode, ease = check_mode(mode, ease)
    if space not in ("local", "global"):
        raise InputError(None, f"space must be 'local' or 'global', got {space!r}", field="space")
    keys = validate_frames(keyframes, motion.n_frames)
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
        glob = interp_columns(keyed[:, cols], key_valid, mode, ease)
        if space == "global":
            out[:, cols] = glob
        else:
            parents = motion.skeleton.parents
            local_keys = np.full((n, n_seg, 4), np.nan)
            local_keys[keys] = global_to_local(edited.orientations, parents)
            loc_valid = np.zeros((n, cols.size), dtype=bool)
            loc_valid[keys] = ~qt.is_missing(local_keys[keys][:, cols])
            loc = interp_columns(local_keys[:, cols], loc_valid, mode, ease)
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
            synth = interp_positions(keyed_p, pos_mask, mode, ease)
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
        frames = [int(f) for f in validate_frames(keyframes, keyframe_result.n_frames)]
    return {
        "frames": int(keyframe_result.n_frames),
        "keyframes": frames,
        "segments": segments,
        "overall": overall,
    }
