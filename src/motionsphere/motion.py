"""`Motion`: a capture as global segment orientations over time.

``orientations`` has shape ``(T, S, 4)`` — frames, segments of the skeleton in its order —
unit quaternions (w, x, y, z) mapping segment-local vectors to the world (docs/conventions.md).  A
missing sample is a NaN (or all-zero) quaternion and is never invented or dropped.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from . import quaternion as qt
from .skeleton import Skeleton, totalcapture_skeleton


@dataclass
class Motion:
    """Global orientations of every segment over time.

    Attributes
    ----------
    orientations : (T, S, 4) float64 global orientations R_s, NaN where missing.
    fps : frames per second.
    skeleton : the segment definitions; ``orientations[:, i]`` belongs to
        ``skeleton.names[i]``.
    root_positions : optional (T, 3) world position of the root joint (metres).
    channels : other per-frame data carried through untouched (e.g. accelerations),
        each an array with leading axis T.
    meta : free-form information about the source (file name, format details needed
        to write it back).
    """

    orientations: np.ndarray
    fps: float = 60.0
    skeleton: Skeleton = field(default_factory=totalcapture_skeleton)
    root_positions: np.ndarray | None = None
    channels: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.orientations = np.asarray(self.orientations, dtype=np.float64)
        if self.orientations.ndim != 3 or self.orientations.shape[1:] != (len(self.skeleton), 4):
            raise ValueError(
                f"orientations must have shape (T, {len(self.skeleton)}, 4), "
                f"got {self.orientations.shape}"
            )
        if self.root_positions is not None:
            self.root_positions = np.asarray(self.root_positions, dtype=np.float64)
            if self.root_positions.shape != (self.n_frames, 3):
                raise ValueError(f"root_positions must have shape ({self.n_frames}, 3)")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise ValueError(f"fps must be positive, got {self.fps}")

    # ------------------------------------------------------------------ shape
    @property
    def n_frames(self) -> int:
        return self.orientations.shape[0]

    @property
    def segment_names(self) -> tuple[str, ...]:
        return self.skeleton.names

    @property
    def duration(self) -> float:
        """Seconds spanned by the frames."""
        return self.n_frames / self.fps

    @property
    def missing(self) -> np.ndarray:
        """(T, S) bool: samples that are NaN or all-zero."""
        return qt.is_missing(self.orientations)

    def segment(self, name: str) -> np.ndarray:
        """(T, 4) global orientations of one segment (a view)."""
        return self.orientations[:, self.skeleton.index(name)]

    # ------------------------------------------------------------ local/global
    def local(self) -> np.ndarray:
        """(T, S, 4) relative orientations q_rel = R_p⁻¹ R_c (the root keeps its global one)."""
        return global_to_local(self.orientations, self.skeleton.parents)

    @classmethod
    def from_local(
        cls, local: np.ndarray, skeleton: Skeleton | None = None, **kwargs: Any
    ) -> Motion:
        """Build a Motion from relative orientations (inverse of :meth:`local`)."""
        skeleton = skeleton or totalcapture_skeleton()
        return cls(local_to_global(local, skeleton.parents), skeleton=skeleton, **kwargs)

    # ----------------------------------------------------------------- copies
    def copy(self) -> Motion:
        return replace(
            self,
            orientations=self.orientations.copy(),
            root_positions=None if self.root_positions is None else self.root_positions.copy(),
            channels={k: v.copy() for k, v in self.channels.items()},
            meta=dict(self.meta),
        )

    def with_orientations(self, orientations: np.ndarray) -> Motion:
        """Same capture with other orientations; every other channel is shared unchanged."""
        return replace(self, orientations=orientations)

    def frames(self, index: slice | np.ndarray) -> Motion:
        """A sub-range of frames (channels sliced alike)."""
        return replace(
            self,
            orientations=self.orientations[index],
            root_positions=None if self.root_positions is None else self.root_positions[index],
            channels={k: v[index] for k, v in self.channels.items()},
        )


def global_to_local(orientations: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """q_rel = R_p⁻¹ R_c for every segment with a parent; vectorized over frames and segments."""
    orientations = np.asarray(orientations, dtype=np.float64)
    parents = np.asarray(parents)
    has = np.flatnonzero(parents >= 0)
    roots = np.flatnonzero(parents < 0)
    # np.take, not fancy indexing (orientations[..., idx, :] costs ten times more on (T, S, 4))
    rel = qt.multiply(qt.conjugate(np.take(orientations, parents[has], axis=-2)),
                      np.take(orientations, has, axis=-2))
    both = np.concatenate([np.take(orientations, roots, axis=-2), rel], axis=-2)
    return np.take(both, np.argsort(np.concatenate([roots, has])), axis=-2)


def local_to_global(local: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """R_c = R_p q_rel, walking the tree root-first (a loop over segments, not frames)."""
    local = np.asarray(local, dtype=np.float64)
    out = local.copy()
    for i, p in enumerate(parents):
        if p >= 0:
            out[..., i, :] = qt.multiply(out[..., p, :], local[..., i, :])
    return out


@dataclass
class GroundTruth:
    """Reference data for evaluation (TotalCapture's Vicon skeleton, or ``synth``'s truth).

    Attributes
    ----------
    motion : true global orientations of the skeleton's segments (NaN where the reference has
        none) with ``root_positions`` the true pelvis (root joint) positions.
    joints : (T, S, 3) true proximal-joint position of every segment, metres (NaN if unknown).
    ends : (T, S, 3) true distal-end position of every segment (NaN if unknown), e.g. wrists.
    extra_joints : further named reference joints (T, 3), e.g. ``"Neck"`` (TotalCapture names).
    """

    motion: Motion
    joints: np.ndarray
    ends: np.ndarray
    extra_joints: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return self.motion.n_frames

    def segment_lengths(self) -> dict[str, float]:
        """Median true bone length of every segment whose joint and end are both known."""
        lengths = np.linalg.norm(self.ends - self.joints, axis=-1)
        out = {}
        for i, name in enumerate(self.motion.skeleton.names):
            column = lengths[:, i]
            if np.any(np.isfinite(column)):
                out[name] = float(np.nanmedian(column))
        return out
