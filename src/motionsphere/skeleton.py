"""Segments, parents, bone axes, joint kinds and the rest (attention) pose.

World frame: metres, **Y up**; the built-in skeleton faces **+z** in its rest pose, so the
subject's left is **+x** and right is **−x**.  The segment frames are TotalCapture's Vicon
skeleton's (:func:`totalcapture_skeleton`): in the T-pose every segment has the same frame,
local x = the subject's right, y = backward, z = down; leg bones point along local **+z**,
the right arm bones along **+x**, the left along **−x**, pelvis/chest/head along **−z**, feet
forward along **−y**.  Other sources bring their own frames; nothing below assumes any of
them, every module reads them from the :class:`Skeleton`.

Rest pose = the paper's *attention pose* (§III): standing, limbs pointing down, forearms
neutral (thumb forward).  It is the reference of every Motion-sphere.

Hinge geometry of a child ``c`` under parent ``p``, all vectors in the parent's
frame: the rest direction of the child bone ``d0 = Q_rest v̂_c`` (equal to the parent's bone
axis for knees and elbows), the hinge axis ``ĥ`` (⟂ ``d0``) and the flexion side
``n̂ = ĥ × d0``; flexing by φ is ``rot(ĥ, φ)`` and moves the bone to ``cos φ d0 + sin φ n̂``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from enum import StrEnum

import numpy as np

from . import quaternion as qt

# Paper indices b0–b9.
PAPER_ALIASES: dict[str, str] = {
    "b0": "pelvis",
    "b1": "chest",
    "b2": "right_upper_arm",
    "b3": "right_lower_arm",
    "b4": "left_upper_arm",
    "b5": "left_lower_arm",
    "b6": "right_upper_leg",
    "b7": "right_lower_leg",
    "b8": "left_upper_leg",
    "b9": "left_lower_leg",
}

#: The limb pairs (parent, child) that the edit corrects.
LIMB_PAIRS: tuple[tuple[str, str], ...] = (
    ("right_upper_arm", "right_lower_arm"),
    ("left_upper_arm", "left_lower_arm"),
    ("right_upper_leg", "right_lower_leg"),
    ("left_upper_leg", "left_lower_leg"),
)

WORLD_UP = np.array([0.0, 1.0, 0.0])
WORLD_FORWARD = np.array([0.0, 0.0, 1.0])
WORLD_LEFT = np.array([1.0, 0.0, 0.0])


class JointKind(StrEnum):
    """How a segment may move relative to its parent."""

    ROOT = "root"  #: no parent; free in the world
    BALL = "ball"  #: 3 rotational DoF (hip, shoulder, spine, neck, ankle)
    HINGE = "hinge"  #: 1 DoF, flexion about ĥ (knee)
    HINGE_TWIST = "hinge_twist"  #: flexion about ĥ plus twist about the child axis (elbow)


@dataclass(frozen=True)
class Segment:
    """One rigid body segment.

    Parameters
    ----------
    name : canonical snake_case name.
    parent : parent segment name, ``None`` for the root.
    bone_axis : unit vector along the bone (proximal joint → distal joint) in its own frame.
    length : bone length in metres.
    kind : joint kind of the proximal joint.
    rest : global orientation (w, x, y, z) in the attention pose.
    offset : position of the proximal joint in the parent's frame, metres; ``None`` means at
        the parent's distal end (``length_p · v̂_p``), so it follows length changes.
    hinge_axis : ĥ in the parent's frame (hinge joints only).
    flexion_range : allowed flexion (radians) for hinge joints.
    lateral_zero : δ, the lateral swing (radians) of the person's own straight limb about the
        hinge plane (hinge joints only), around which the edit keeps the laxity near full
        extension and the default KCA band is centred; None where not given (0 is used; the
        hinge fit estimates it from the data), a number where a profile or the fit set it.
    twist_range : allowed twist about the own bone axis (radians), e.g. pronation/supination.
    contacts : named points in the segment frame (metres), e.g. heel and toe of a foot.
    """

    name: str
    parent: str | None
    bone_axis: tuple[float, float, float]
    length: float
    kind: JointKind
    rest: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    offset: tuple[float, float, float] | None = None
    hinge_axis: tuple[float, float, float] | None = None
    flexion_range: tuple[float, float] = (0.0, np.deg2rad(150.0))
    lateral_zero: float | None = None
    twist_range: tuple[float, float] = (0.0, 0.0)
    contacts: Mapping[str, tuple[float, float, float]] = field(default_factory=dict)

    @property
    def is_hinge(self) -> bool:
        return self.kind in (JointKind.HINGE, JointKind.HINGE_TWIST)


class Skeleton:
    """An ordered tree of :class:`Segment` (parents before children).

    Arrays for vectorized code are precomputed: ``parents`` (index, −1 for the root),
    ``bone_axes`` (S, 3), ``lengths`` (S,), ``rest`` (S, 4).
    """

    def __init__(self, segments: Sequence[Segment], name: str = "custom") -> None:
        self.name = name
        self.segments: tuple[Segment, ...] = tuple(segments)
        self.names: tuple[str, ...] = tuple(s.name for s in self.segments)
        self._index = {n: i for i, n in enumerate(self.names)}
        if len(self._index) != len(self.names):
            raise ValueError("segment names must be unique")
        for s in self.segments:
            if s.parent is not None and (
                s.parent not in self._index or self._index[s.parent] >= self._index[s.name]
            ):
                raise ValueError(f"segment {s.name!r}: parent {s.parent!r} must come before it")
        self.parents = np.array(
            [-1 if s.parent is None else self._index[s.parent] for s in self.segments], dtype=int
        )
        self.bone_axes = np.array([s.bone_axis for s in self.segments], dtype=np.float64)
        self.bone_axes /= np.linalg.norm(self.bone_axes, axis=1, keepdims=True)
        self.lengths = np.array([s.length for s in self.segments], dtype=np.float64)
        self.rest = qt.normalize(np.array([s.rest for s in self.segments], dtype=np.float64))

    # ----------------------------------------------------------------- lookup
    def __len__(self) -> int:
        return len(self.segments)

    def __iter__(self):
        return iter(self.segments)

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and self.resolve(name, strict=False) is not None

    def resolve(self, name: str, strict: bool = True) -> str | None:
        """Canonical name of ``name`` (accepts paper aliases ``b0``–``b9``, any case, '-')."""
        key = name.strip().lower().replace("-", "_").replace(" ", "_")
        key = PAPER_ALIASES.get(key, key)
        if key in self._index:
            return key
        if strict:
            raise KeyError(f"unknown segment {name!r}; known: {', '.join(self.names)}")
        return None

    def index(self, name: str) -> int:
        """Column of segment ``name`` in ``(T, S, 4)`` arrays."""
        return self._index[self.resolve(name)]

    def __getitem__(self, name: str) -> Segment:
        return self.segments[self.index(name)]

    def children(self, name: str) -> list[str]:
        n = self.resolve(name)
        return [s.name for s in self.segments if s.parent == n]

    # --------------------------------------------------------------- geometry
    def offsets(self) -> np.ndarray:
        """(S, 3) proximal-joint offsets in the parent frames (zeros for the root)."""
        out = np.zeros((len(self), 3))
        for i, s in enumerate(self.segments):
            p = self.parents[i]
            if p < 0:
                continue
            out[i] = (
                self.lengths[p] * self.bone_axes[p] if s.offset is None else np.asarray(s.offset)
            )
        return out

    def rest_relative(self, name: str) -> np.ndarray:
        """Q_rest = R_p,rest⁻¹ R_c,rest: the child's rest orientation in its parent frame."""
        i = self.index(name)
        p = self.parents[i]
        if p < 0:
            return self.rest[i].copy()
        return qt.multiply(qt.conjugate(self.rest[p]), self.rest[i])

    def rest_direction(self, name: str) -> np.ndarray:
        """d0: the child's bone direction in the attention pose, in the parent frame."""
        i = self.index(name)
        return qt.rotate(self.rest_relative(name), self.bone_axes[i])

    def hinge_frame(self, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(d0, ĥ, n̂)`` of hinge segment ``name``, orthonormal, in the parent frame."""
        seg = self[name]
        if seg.hinge_axis is None:
            raise ValueError(f"segment {seg.name!r} has no hinge axis")
        d0 = self.rest_direction(name)
        h = np.asarray(seg.hinge_axis, dtype=np.float64)
        h = h - np.dot(h, d0) * d0  # exact orthogonality even for a slightly off profile axis
        length = float(np.linalg.norm(h))
        if not length > 1e-9:  # along the bone (or zero / NaN): no hinge frame exists
            raise ValueError(
                f"segment {seg.name!r}: hinge axis {seg.hinge_axis} lies along the bone"
            )
        h /= length
        return d0, h, np.cross(h, d0)

    def sphere_basis(self, name: str) -> np.ndarray:
        """(3, 3) rows ``front, left, up`` of the segment's Motion-sphere, in the parent frame.

        The sphere lives in the parent's frame and is labelled by the body directions of the
        attention pose (paper §III); for the root it is the world frame.
        """
        i = self.index(name)
        p = self.parents[i]
        inv = qt.conjugate(self.rest[p]) if p >= 0 else qt.IDENTITY
        return np.stack([qt.rotate(inv, v) for v in (WORLD_FORWARD, WORLD_LEFT, WORLD_UP)])

    def with_lengths(self, lengths: Mapping[str, float]) -> Skeleton:
        """A copy with some bone lengths changed (children attached at bone ends follow)."""
        resolved = {self.resolve(k): float(v) for k, v in lengths.items()}
        segs = [replace(s, length=resolved.get(s.name, s.length)) for s in self.segments]
        return Skeleton(segs, name=self.name)

    def with_segments(self, updates: Iterable[Segment]) -> Skeleton:
        """A copy with whole segment definitions replaced by name."""
        new = {s.name: s for s in updates}
        return Skeleton([new.get(s.name, s) for s in self.segments], name=self.name)

    def subset(self, names: Iterable[str]) -> Skeleton:
        """A copy holding only the segments ``names`` (in this skeleton's order).

        For captures with fewer sensors (e.g. a lower-body set: pelvis, chest, thighs, shanks,
        feet).  Every kept segment's parent must be kept too: a segment cannot hang in the air,
        and its orientation relative to a parent nobody measured would be invented.
        """
        keep = {self.resolve(n) for n in names}
        for s in self.segments:
            if s.name in keep and s.parent is not None and s.parent not in keep:
                raise ValueError(f"segment {s.name!r} needs its parent {s.parent!r}")
        return Skeleton([s for s in self.segments if s.name in keep], name=self.name)

    def scaled(self, factor: float) -> Skeleton:
        """Uniformly scaled lengths, offsets and contact points (e.g. to a body height)."""
        segs = []
        for s in self.segments:
            segs.append(
                replace(
                    s,
                    length=s.length * factor,
                    offset=None if s.offset is None else tuple(np.multiply(s.offset, factor)),
                    contacts={k: tuple(np.multiply(v, factor)) for k, v in s.contacts.items()},
                )
            )
        return Skeleton(segs, name=self.name)

    @property
    def limb_pairs(self) -> list[tuple[str, str]]:
        """Edited (parent, child) pairs present in this skeleton."""
        return [(p, c) for p, c in LIMB_PAIRS if p in self._index and c in self._index]

    def __repr__(self) -> str:
        return f"Skeleton({self.name!r}, {len(self)} segments)"


def _rot(axis: Sequence[float], deg: float) -> tuple[float, float, float, float]:
    return tuple(qt.from_axis_angle(np.asarray(axis, float), np.deg2rad(deg)).tolist())


def _compose(*qs: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    out = np.asarray(qt.IDENTITY, dtype=np.float64)
    for q in qs:
        out = qt.multiply(out, np.asarray(q, dtype=np.float64))
    return tuple(float(x) for x in qt.normalize(out))


#: Body height the built-in segment lengths correspond to.
DEFAULT_HEIGHT = 1.75

# Attention-pose orientations in TotalCapture's Vicon segment frames.  In the T-pose every
# segment frame is the same: local x = the subject's right, y = backward, z = down.  Standing
# upright that frame is R_x(+90°) (local z → world down, y → world +z) times a heading about
# world Y; the built-in rest pose faces world +z, so the heading is 180° (local y → world −z,
# i.e. backward; local x → world −x, the subject's right).  The attention pose lowers each arm
# from the T-pose by 90° about the world forward axis (+z): right arm R_z(+90°) (−x → down),
# left arm R_z(−90°) (+x → down).
_T_POSE = _compose(_rot((0, 1, 0), 180.0), _rot((1, 0, 0), 90.0))
_RIGHT_ARM_REST = _compose(_rot((0, 0, 1), 90.0), _T_POSE)
_LEFT_ARM_REST = _compose(_rot((0, 0, 1), -90.0), _T_POSE)
_ELBOW_FLEXION = (0.0, np.deg2rad(150.0))
_PRONATION = (np.deg2rad(-90.0), np.deg2rad(90.0))
_KNEE_FLEXION = (0.0, np.deg2rad(150.0))
# Foot frame = shank frame when standing; forward is local −y, the sole below the ankle (+z).
_FOOT_CONTACTS = {"heel": (0.0, 0.05, 0.075), "toe": (0.0, -0.17, 0.075)}


def totalcapture_skeleton(height: float = DEFAULT_HEIGHT) -> Skeleton:
    """The 13-segment skeleton of TotalCapture's Xsens IMUs on its Vicon skeleton.

    Segment frames are the Vicon skeleton's (measured on a real TotalCapture capture against
    its Vicon truth): in the T-pose all equal, x = right, y = backward, z = down.  Bones:
    pelvis → chest and chest → head along −z; thighs and shanks along +z; right arm bones +x,
    left −x; the foot points forward along −y.  Joints: hips at (±0.09, 0, +0.03) m in the
    pelvis frame (right +x), the chest joint at (0, +0.03, −0.34) m, shoulders at
    (±0.17, −0.04, −0.22) m in the chest frame.  Hinges: knees flex about −x of the thigh (the
    shank swings toward +y, backward); the right elbow about −z and the left about +z of the
    upper arm (the forearm swings toward −y, forward), with ±90° pronation/supination.

    Segment order is the paper's b0–b9 followed by head and feet, so ``index("b7") == 7``.
    """
    J = JointKind
    segs = [
        Segment("pelvis", None, (0, 0, -1), 0.34, J.ROOT, _T_POSE),
        Segment("chest", "pelvis", (0, 0, -1), 0.27, J.BALL, _T_POSE, offset=(0.0, 0.03, -0.34)),
        Segment("right_upper_arm", "chest", (1, 0, 0), 0.29, J.BALL, _RIGHT_ARM_REST,
                offset=(0.17, -0.04, -0.22), twist_range=(np.deg2rad(-90), np.deg2rad(90))),
        Segment("right_lower_arm", "right_upper_arm", (1, 0, 0), 0.26, J.HINGE_TWIST,
                _RIGHT_ARM_REST, hinge_axis=(0, 0, -1), flexion_range=_ELBOW_FLEXION,
                twist_range=_PRONATION),
        Segment("left_upper_arm", "chest", (-1, 0, 0), 0.29, J.BALL, _LEFT_ARM_REST,
                offset=(-0.17, -0.04, -0.22), twist_range=(np.deg2rad(-90), np.deg2rad(90))),
        Segment("left_lower_arm", "left_upper_arm", (-1, 0, 0), 0.26, J.HINGE_TWIST,
                _LEFT_ARM_REST, hinge_axis=(0, 0, 1), flexion_range=_ELBOW_FLEXION,
                twist_range=_PRONATION),
        Segment("right_upper_leg", "pelvis", (0, 0, 1), 0.43, J.BALL, _T_POSE,
                offset=(0.09, 0.0, 0.03), twist_range=(np.deg2rad(-45), np.deg2rad(45))),
        Segment("right_lower_leg", "right_upper_leg", (0, 0, 1), 0.42, J.HINGE, _T_POSE,
                hinge_axis=(-1, 0, 0), flexion_range=_KNEE_FLEXION),
        Segment("left_upper_leg", "pelvis", (0, 0, 1), 0.43, J.BALL, _T_POSE,
                offset=(-0.09, 0.0, 0.03), twist_range=(np.deg2rad(-45), np.deg2rad(45))),
        Segment("left_lower_leg", "left_upper_leg", (0, 0, 1), 0.42, J.HINGE, _T_POSE,
                hinge_axis=(-1, 0, 0), flexion_range=_KNEE_FLEXION),
        Segment("head", "chest", (0, 0, -1), 0.20, J.BALL, _T_POSE),
        Segment("right_foot", "right_lower_leg", (0, -1, 0), 0.17, J.BALL, _T_POSE,
                contacts=_FOOT_CONTACTS),
        Segment("left_foot", "left_lower_leg", (0, -1, 0), 0.17, J.BALL, _T_POSE,
                contacts=_FOOT_CONTACTS),
    ]
    skel = Skeleton(segs, name="totalcapture")
    if height != DEFAULT_HEIGHT:
        skel = skel.scaled(height / DEFAULT_HEIGHT)
    return skel
