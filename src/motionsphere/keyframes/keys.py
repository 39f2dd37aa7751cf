"""Which frames are keys: validation of a list of key frames and :class:`KeyframeSelection`."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError


def validate_frames(frames: Any, n_frames: int, path: Any = None) -> np.ndarray:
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
        arr = validate_frames(frames, int(n_frames), path)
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

