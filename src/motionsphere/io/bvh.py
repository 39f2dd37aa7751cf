"""BVH (Biovision hierarchy) export that Blender imports, and import of the same.

Export
------
The hierarchy is the skeleton's tree: ``ROOT`` (the root segment, normally ``pelvis``) with 6
channels ``Xposition Yposition Zposition Zrotation Xrotation Yrotation``, every other segment a
``JOINT`` with 3 channels ``Zrotation Xrotation Yrotation``, and an ``End Site`` at the tip of
every leaf bone.  Lengths are in **metres** (Blender's importer uses them as-is at its default
scale 1.0; for tools that expect centimetres, scale by 100 on import).

The zero-rotation pose is the attention (rest) pose and every joint frame is world-aligned in
it.  With ``G_s = R_s · rest_s⁻¹`` (the rotation of segment s away from its rest orientation):

* the joint's channels hold ``G_p⁻¹ · G_s`` (the root: ``G_root``) as intrinsic Z-X-Y Euler
  angles in degrees (``scipy``'s ``as_euler("ZXY")``), the order of the channels;
* ``OFFSET`` of s is ``rest_p · o_s`` (its offset in the parent's frame, rotated to the world);
  the ``End Site`` of a leaf is ``rest_s · (L_s v̂_s)``.

A missing sample (NaN quaternion) is written as ``nan`` channels; its children are expressed
relative to the nearest present ancestor, so they survive (such a file is exact for us, but other
tools may not accept ``nan``).

Import
------
Joints are matched to segments by our names (any case), by the TotalCapture/Vicon joint names
(``Hips``, ``Spine3``, ``RightArm``, ... see :data:`~.totalcapture.SEGMENT_TO_VICON`) or by the
Xsens IMU names, after dropping a ``namespace:`` prefix; unmatched joints still move their
descendants but are otherwise ignored (listed in ``meta["notes"]``).  Any rotation-channel
order is accepted.  The file's zero pose is taken as the attention pose; where a matched
joint's zero-pose bone direction (towards its only child or End Site) differs from the rest
direction by more than 1°, the shortest rotation between them is applied (e.g. a T-pose
file's arms), noted in ``meta``.  Unit: metres if the zero pose is at most 4 units tall,
centimetres up to 400, else millimetres (``meta["bvh_unit_scale"]``).  Segment lengths and
explicit joint offsets are taken from the file.

``read(write(m))`` reproduces orientations to ~1e-13 rad and root positions to ~1e-15 m.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .. import quaternion as qt
from ..errors import InputError
from ..motion import Motion
from ..skeleton import Skeleton, totalcapture_skeleton
from .atomic import atomic_write_bytes
from .numbers import decimals_to_float, plain_rows
from .text import TextTokens, format_float, format_floats, read_input_bytes
from .totalcapture import (
    IMU_TO_SEGMENT,
    VICON_TO_SEGMENT,
)

__all__ = ["read_bvh", "write_bvh", "bvh_text"]

_ROT_CHANNELS = {"Xrotation": "X", "Yrotation": "Y", "Zrotation": "Z"}
_POS_CHANNELS = {"Xposition": 0, "Yposition": 1, "Zposition": 2}
_ROOT_CHANNELS = "Xposition Yposition Zposition Zrotation Xrotation Yrotation"
_JOINT_CHANNELS = "Zrotation Xrotation Yrotation"
_CORRECTION_THRESHOLD = np.deg2rad(1.0)
#: Offsets and channel values beyond this are garbage (overflow), not motion.
_MAX_VALUE = 1e9


# ================================================================== export
def _dfs_order(skeleton: Skeleton) -> list[int]:
    children: dict[int, list[int]] = {i: [] for i in range(len(skeleton))}
    roots = []
    for i, p in enumerate(skeleton.parents):
        (roots if p < 0 else children[int(p)]).append(i)
    order: list[int] = []

    def visit(i: int) -> None:
        order.append(i)
        for c in children[i]:
            visit(c)

    for r in roots:
        visit(r)
    return order


def _deltas(motion: Motion) -> np.ndarray:
    """(T, S, 4) ``G_p⁻¹ G_s`` (root: ``G_s``) with ``G = R · rest⁻¹``, NaN where missing."""
    skel = motion.skeleton
    R = np.asarray(motion.orientations, dtype=np.float64)
    missing = qt.is_missing(R)
    G = qt.multiply(R, qt.conjugate(skel.rest))
    G[missing] = np.nan
    n_frames = R.shape[0]
    g_eff = np.empty_like(G)
    local = np.empty_like(G)
    for i, p in enumerate(skel.parents):
        parent = np.broadcast_to(qt.IDENTITY, (n_frames, 4)) if p < 0 else g_eff[:, p]
        local[:, i] = qt.multiply(qt.conjugate(parent), G[:, i])
        g_eff[:, i] = np.where(missing[:, i, None], parent, G[:, i])
    local[missing] = np.nan
    return local


def bvh_text(motion: Motion) -> str:
    """The BVH text of ``motion`` (see the module docstring for the conventions)."""
    skel = motion.skeleton
    order = _dfs_order(skel)
    offsets = skel.offsets()
    world_offsets = np.zeros_like(offsets)
    for i, p in enumerate(skel.parents):
        if p >= 0:
            world_offsets[i] = qt.rotate(skel.rest[p], offsets[i])
    has_child = np.zeros(len(skel), dtype=bool)
    has_child[skel.parents[skel.parents >= 0]] = True

    lines = ["HIERARCHY"]

    def vec(v: np.ndarray) -> str:  # offsets in µm (6 decimals): no 5.551115123125783e-17
        return " ".join(f"{x:.6f}" for x in (np.round(v, 6) + 0.0).tolist())

    def emit(i: int, depth: int) -> None:
        ind = "\t" * depth
        p = skel.parents[i]
        lines.append(f"{ind}{'ROOT' if p < 0 else 'JOINT'} {skel.names[i]}")
        lines.append(f"{ind}{{")
        lines.append(f"{ind}\tOFFSET {vec(world_offsets[i])}")
        channels = _ROOT_CHANNELS if p < 0 else _JOINT_CHANNELS
        lines.append(f"{ind}\tCHANNELS {len(channels.split())} {channels}")
        for c in range(len(skel)):
            if skel.parents[c] == i:
                emit(c, depth + 1)
        if not has_child[i]:
            tip = qt.rotate(skel.rest[i], skel.bone_axes[i] * skel.lengths[i])
            lines.extend([f"{ind}\tEnd Site", f"{ind}\t{{", f"{ind}\t\tOFFSET {vec(tip)}",
                          f"{ind}\t}}"])
        lines.append(f"{ind}}}")

    for i in order:
        if skel.parents[i] < 0:
            emit(i, 0)

    n_frames = motion.n_frames
    local = _deltas(motion)
    euler = np.full((n_frames, len(skel), 3), np.nan)
    ok = ~np.any(np.isnan(local), axis=-1)
    if ok.any():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # gimbal lock: the angles still give the rotation
            from scipy.spatial.transform import (
                Rotation,  # lazily: slow to import
            )
            euler[ok] = Rotation.from_quat(local[ok], scalar_first=True).as_euler(
                "ZXY", degrees=True
            )
    root = (
        np.zeros((n_frames, 3))
        if motion.root_positions is None
        else np.asarray(motion.root_positions, dtype=np.float64)
    )
    blocks = []
    for i in order:
        if skel.parents[i] < 0:
            blocks.append(root)
        blocks.append(euler[:, i])
    values = np.concatenate(blocks, axis=1) if blocks else np.zeros((n_frames, 0))
    text = format_floats(values)
    width = values.shape[1]
    lines += ["MOTION", f"Frames: {n_frames}", f"Frame Time: {format_float(1.0 / motion.fps)}"]
    lines += [" ".join(text[t * width : (t + 1) * width]) for t in range(n_frames)]
    return "\n".join(lines) + "\n"


def write_bvh(motion: Motion, path: str | os.PathLike[str]) -> list[Path]:
    """Write ``motion`` as BVH (metres, Z-X-Y Euler channels), atomically; returns ``[path]``."""
    return [atomic_write_bytes(path, bvh_text(motion).encode("ascii"))]


# ================================================================== import
@dataclass
class _Joint:
    name: str
    parent: int
    line: int
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    channels: list[str] = field(default_factory=list)
    end_site: np.ndarray | None = None
    children: list[int] = field(default_factory=list)
    first_channel: int = 0


class _HierarchyParser:
    def __init__(self, tok: TextTokens) -> None:
        self.tok = tok
        self.i = 0
        self.joints: list[_Joint] = []
        self.n_channels = 0

    def error(self, message: str, token: int | None = None) -> InputError:
        token = min(self.i if token is None else token, len(self.tok) - 1)
        return InputError(self.tok.path, message, line=self.tok.line(token) if token >= 0 else 1)

    def peek(self) -> str | None:
        return self.tok.text(self.i) if self.i < len(self.tok) else None

    def take(self, what: str) -> str:
        if self.i >= len(self.tok):
            raise self.error(f"unexpected end of file, expected {what}", len(self.tok) - 1)
        text = self.tok.text(self.i)
        self.i += 1
        return text

    def expect(self, word: str) -> None:
        got = self.take(repr(word))
        if got != word:
            raise self.error(f"expected {word!r}, found {got[:30]!r}", self.i - 1)

    def number(self, what: str) -> float:
        text = self.take(what)
        try:
            value = float(text)
        except ValueError:
            raise self.error(f"{what} {text[:30]!r} is not a number", self.i - 1) from None
        if not np.isfinite(value) or abs(value) > _MAX_VALUE:
            raise self.error(f"{what} must be finite and below {_MAX_VALUE:g}", self.i - 1)
        return value

    def parse(self) -> int:
        """Parse HIERARCHY …; return the index of the ``MOTION`` token."""
        self.expect("HIERARCHY")
        if self.peek() != "ROOT":
            raise self.error("expected ROOT after HIERARCHY")
        while self.peek() == "ROOT":
            self.i += 1
            self.joint(-1)
        if self.peek() != "MOTION":
            found = self.peek()
            raise self.error("expected MOTION after the hierarchy" if found is None
                             else f"expected ROOT or MOTION, found {found[:30]!r}")
        return self.i

    def joint(self, parent: int) -> None:
        line_token = self.i
        name = self.take("joint name")
        if name in ("{", "}"):
            raise self.error("joint without a name", self.i - 1)
        index = len(self.joints)
        j = _Joint(name=name, parent=parent, line=self.tok.line(line_token))
        self.joints.append(j)
        if parent >= 0:
            self.joints[parent].children.append(index)
        self.expect("{")
        self.expect("OFFSET")
        j.offset = np.array([self.number("OFFSET value") for _ in range(3)])
        if self.peek() == "CHANNELS":
            self.i += 1
            count_tok = self.i
            count_text = self.take("channel count")
            if not count_text.isdigit() or int(count_text) > 6:
                raise self.error(f"channel count {count_text!r} must be 0–6", count_tok)
            for _ in range(int(count_text)):
                ch = self.peek()
                if ch not in _ROT_CHANNELS and ch not in _POS_CHANNELS:
                    raise self.error(
                        f"CHANNELS {count_text} lists {len(j.channels)} valid channel names, "
                        f"then {ch!r}" if ch is not None else "unexpected end of file in CHANNELS"
                    )
                self.i += 1
                j.channels.append(ch)
            if len(set(j.channels)) != len(j.channels):
                raise self.error("duplicated channel", count_tok)
        j.first_channel = self.n_channels
        self.n_channels += len(j.channels)
        while True:
            word = self.take("JOINT, End Site or '}'")
            if word == "JOINT":
                self.joint(index)
            elif word == "End":
                self.expect("Site")
                self.expect("{")
                self.expect("OFFSET")
                j.end_site = np.array([self.number("OFFSET value") for _ in range(3)])
                self.expect("}")
            elif word == "}":
                return
            else:
                raise self.error(f"unexpected {word[:30]!r} in joint {name!r}", self.i - 1)


def _match(name: str, skeleton: Skeleton) -> str | None:
    bare = name.rsplit(":", 1)[-1]
    for candidate in (bare, VICON_TO_SEGMENT.get(bare), IMU_TO_SEGMENT.get(bare)):
        if candidate is not None:
            seg = skeleton.resolve(candidate, strict=False)
            if seg is not None:
                return seg
    return None


def _fps_from_frame_time(frame_time: float) -> float:
    estimate = 1.0 / frame_time
    for p in range(1, 18):
        fps = float(f"{estimate:.{p}g}")
        if fps > 0 and 1.0 / fps == frame_time:
            return fps
    return estimate


def _euler_to_quat(angles: np.ndarray, axes: str) -> np.ndarray:
    """(T, 4) wxyz of intrinsic Euler ``angles`` (T, k) in degrees about ``axes``; NaN kept.

    ``q = e(a₁) · e(a₂) · e(a₃)`` with ``e(a)`` the rotation by ``a`` about the axis,
    ``(cos a/2, sin a/2 · axis)``, composed by the Hamilton product, vectorised over frames.
    The operations are scipy's ``Rotation.from_euler`` (``deg2rad``, its product written
    term by term in its order), so the bits are the same wherever numpy's sine and cosine
    are the C library's, at several times the speed and without importing scipy.
    """
    out = np.full((angles.shape[0], 4), np.nan)
    if not axes:
        out[:] = qt.IDENTITY
        return out
    ok = ~np.any(np.isnan(angles), axis=-1)
    if not ok.any():
        return out
    a = np.deg2rad(angles[ok])
    n = a.shape[0]

    def elementary(k: int) -> np.ndarray:  # (x, y, z, w), as scipy builds it
        e = np.zeros((n, 4))
        e[:, 3] = np.cos(a[:, k] / 2)
        e[:, "XYZ".index(axes[k])] = np.sin(a[:, k] / 2)
        return e

    p = elementary(0)
    for k in range(1, len(axes)):
        q = elementary(k)
        r = np.empty((n, 4))
        for i, (j, m) in enumerate(((1, 2), (2, 0), (0, 1))):  # p × q, then the vector part
            cross = p[:, j] * q[:, m] - p[:, m] * q[:, j]
            r[:, i] = p[:, 3] * q[:, i] + q[:, 3] * p[:, i] + cross
        r[:, 3] = p[:, 3] * q[:, 3] - p[:, 0] * q[:, 0] - p[:, 1] * q[:, 1] - p[:, 2] * q[:, 2]
        p = r
    out[ok] = p[:, [3, 0, 1, 2]]
    return out


def _frame_header(tok: TextTokens, parser: _HierarchyParser, motion_tok: int
                  ) -> tuple[int, float]:
    """``Frames: N`` and ``Frame Time: s`` after ``MOTION``: the frame count and time."""
    i = motion_tok + 1
    if tok.text(min(i, len(tok) - 1)) != "Frames:" or i + 1 >= len(tok):
        raise parser.error("expected 'Frames: N' after MOTION", i)
    n_text = tok.text(i + 1)
    if not n_text.isdigit():
        raise parser.error(f"frame count {n_text!r} is not a whole number", i + 1)
    if i + 4 >= len(tok) or tok.text(i + 2) != "Frame" or tok.text(i + 3) != "Time:":
        raise parser.error("expected 'Frame Time: seconds' after the frame count", i + 2)
    try:
        frame_time = float(tok.text(i + 4))
    except ValueError:
        frame_time = float("nan")
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise parser.error(f"frame time {tok.text(i + 4)!r} must be a positive number", i + 4)
    return int(n_text), frame_time


def _plain_motion(path: Path, data: bytes) -> tuple | None:
    """Joints, frame count, frame time, (T, channels) values and each frame's 0-based line,
    when the frame lines are laid out as we (and most tools) write them: one space between
    values, ``\n`` line ends, as many lines as ``Frames:`` says.  Only the head up to the
    ``Frame Time`` line is tokenized; the frame values are parsed on the whole buffer.
    ``None`` for any other file or any error: :func:`_tokenized_motion` then reads it all
    and names the line of what is wrong.
    """
    at = data.find(b"Frame Time:", max(data.rfind(b"MOTION", 0, data.find(b"Frames:")), 0))
    body = data.find(b"\n", at) + 1
    if at < 0 or body <= 0 or b"\r" in data[:body]:
        return None
    try:
        tok = TextTokens(path, data[:body])
        parser = _HierarchyParser(tok)
        motion_tok = parser.parse()
        n_frames, frame_time = _frame_header(tok, parser, motion_tok)
    except InputError:
        return None
    width = parser.n_channels
    if len(tok) != motion_tok + 6 or width == 0:
        return None  # something after the frame time on its line
    spans = plain_rows(data, body, b" " * (width - 1) + b"\n", limit=33)
    if spans is None or spans[0].shape[0] != n_frames or np.any(spans[1] == spans[0]):
        return None
    values = decimals_to_float(data, spans[0].ravel(), spans[1].ravel())
    if values is None:
        return None
    data_lines = tok.n_lines - 1 + np.arange(n_frames)
    return parser.joints, n_frames, frame_time, values.reshape(n_frames, width), data_lines


def _tokenized_motion(path: Path, data: bytes) -> tuple:
    """:func:`_plain_motion` for any layout, from the whole file's tokens; InputError at the
    first problem, with its line."""
    tok = TextTokens(path, data)
    if len(tok) == 0:
        raise InputError(path, "empty file", line=1)
    parser = _HierarchyParser(tok)
    motion_tok = parser.parse()
    joints = parser.joints
    n_frames, frame_time = _frame_header(tok, parser, motion_tok)
    i = motion_tok + 1
    data_start = i + 5
    width = parser.n_channels
    per_line = tok.tokens_per_line()
    first_data_line = int(tok.line_of[i + 4]) + 1
    data_lines = np.flatnonzero(per_line[first_data_line:]) + first_data_line
    bad = np.flatnonzero(per_line[data_lines] != width)
    if bad.size:
        ln = int(data_lines[bad[0]])
        raise InputError(path, f"frame line has {per_line[ln]} values, the hierarchy declares "
                         f"{width} channels", line=ln + 1)
    if data_lines.size != n_frames:
        where = int(data_lines[-1]) + 1 if data_lines.size else tok.line(i + 1)
        raise InputError(path, f"'Frames: {n_frames}' but {data_lines.size} frame lines follow",
                         line=where)
    values = decimals_to_float(tok.data, tok.starts[data_start:], tok.ends[data_start:])
    if values is None:
        values = tok.numbers(skip=np.arange(data_start), what="channel value")
    values = values.reshape(n_frames, width)
    return joints, n_frames, frame_time, values, data_lines


def read_bvh(path: str | os.PathLike[str], skeleton: Skeleton | None = None) -> Motion:
    """Read a BVH file into a Motion on ``skeleton`` (default: the TotalCapture skeleton).

    Raises
    ------
    InputError
        With the line: a broken hierarchy (missing braces, OFFSET or names), CHANNELS whose
        count disagrees with the channel names, a frame count or frame line whose number of
        values disagrees with the header / the channels, non-numeric or infinite values.
    """
    base = skeleton or totalcapture_skeleton()
    path = Path(path)
    data = read_input_bytes(path)
    fast = _plain_motion(path, data)
    if fast is not None:
        joints, n_frames, frame_time, values, data_lines = fast
    else:
        joints, n_frames, frame_time, values, data_lines = _tokenized_motion(path, data)
    with np.errstate(invalid="ignore"):
        huge = np.isinf(values) | (np.abs(values) > _MAX_VALUE)
    if huge.any():
        t = int(np.argmax(huge.any(axis=1)))
        raise InputError(path, "infinite or implausibly large channel value",
                         line=int(data_lines[t]) + 1)

    # Units from the zero-pose height.
    rest_pos = np.zeros((len(joints), 3))
    tips = []
    for k, j in enumerate(joints):
        rest_pos[k] = j.offset + (rest_pos[j.parent] if j.parent >= 0 else 0.0)
        if j.end_site is not None:
            tips.append(rest_pos[k] + j.end_site)
    all_pos = np.vstack([rest_pos, *tips]) if tips else rest_pos
    extent = float(np.ptp(all_pos[:, 1])) if all_pos.size else 0.0
    scale = 1.0 if extent <= 4.0 else 0.01 if extent <= 400.0 else 0.001

    # Forward kinematics over the file's joints (vectorized over frames).
    n_joints = len(joints)
    G = np.empty((n_frames, n_joints, 4))
    g_eff = np.empty_like(G)
    pos = np.empty((n_frames, n_joints, 3))
    notes: list[str] = []
    for k, j in enumerate(joints):
        rot_idx = [c for c, ch in enumerate(j.channels) if ch in _ROT_CHANNELS]
        axes = "".join(_ROT_CHANNELS[j.channels[c]] for c in rot_idx)
        local = _euler_to_quat(values[:, [j.first_channel + c for c in rot_idx]], axes)
        missing = np.any(np.isnan(local), axis=-1)
        if j.parent < 0:
            parent_eff = np.broadcast_to(qt.IDENTITY, (n_frames, 4))
            parent_g = parent_eff
            parent_pos = np.zeros((n_frames, 3))
        else:
            parent_eff, parent_g, parent_pos = g_eff[:, j.parent], G[:, j.parent], pos[:, j.parent]
        G[:, k] = qt.multiply(parent_eff, local)
        G[missing, k] = np.nan
        g_eff[:, k] = np.where(missing[:, None], parent_eff, G[:, k])
        offset = j.offset * scale
        if j.parent < 0:
            translation = np.zeros((n_frames, 3))
            for c, ch in enumerate(j.channels):
                if ch in _POS_CHANNELS:
                    translation[:, _POS_CHANNELS[ch]] = values[:, j.first_channel + c] * scale
            pos[:, k] = offset + translation
        else:
            if any(ch in _POS_CHANNELS for ch in j.channels):
                notes.append(f"position channels of non-root joint {j.name!r} ignored")
            pos[:, k] = parent_pos + qt.rotate(parent_g, offset)

    # Match joints to segments.
    seg_joint: dict[str, int] = {}
    unmatched = []
    for k, j in enumerate(joints):
        seg = _match(j.name, base)
        if seg is None:
            unmatched.append(j.name)
        elif seg in seg_joint:
            notes.append(f"joint {j.name!r} also matches {seg!r}; ignored")
        else:
            seg_joint[seg] = k
    if unmatched:
        notes.append(f"joints without a segment (ignored): {', '.join(unmatched)}")
    absent = [s for s in base.names if s not in seg_joint]
    if absent:
        notes.append(f"segments not in the file (missing): {', '.join(absent)}")

    # Geometry from the file: lengths and explicit offsets, in the skeleton's frames.
    joint_seg = {k: s for s, k in seg_joint.items()}
    lengths: dict[str, float] = {}
    updates = {}
    corrections = {}
    for seg, k in seg_joint.items():
        j = joints[k]
        i_seg = base.index(seg)
        rest = base.rest[i_seg]
        bone_world = qt.rotate(rest, base.bone_axes[i_seg])
        targets = [c for c in j.children]
        if j.end_site is not None and not targets:
            direction = j.end_site * scale
        elif len(targets) == 1:
            direction = joints[targets[0]].offset * scale
        else:
            direction = None
        if direction is not None and np.linalg.norm(direction) > 0:
            d = direction / np.linalg.norm(direction)
            if np.arccos(np.clip(np.dot(d, bone_world), -1.0, 1.0)) > _CORRECTION_THRESHOLD:
                corrections[seg] = qt.between_vectors(bone_world, d)
        if j.end_site is not None and not j.children:
            lengths[seg] = float(np.linalg.norm(j.end_site * scale))
        parent_seg = joint_seg.get(j.parent)
        segment = base[seg]
        if parent_seg is not None and parent_seg == segment.parent:
            i_par = base.index(parent_seg)
            local_offset = qt.rotate(qt.conjugate(base.rest[i_par]), j.offset * scale)
            if segment.offset is None:
                lengths.setdefault(parent_seg, float(np.linalg.norm(local_offset)))
            else:
                updates[seg] = replace(segment, offset=tuple(float(x) for x in local_offset))
    skel = base.with_segments(updates.values()) if updates else base
    if lengths:
        skel = skel.with_lengths(lengths)
    if corrections:
        notes.append("zero pose differs from the attention pose; bone directions corrected for: "
                     + ", ".join(sorted(corrections)))

    orientations = np.full((n_frames, len(skel), 4), np.nan)
    for seg, k in seg_joint.items():
        i_seg = skel.index(seg)
        g = G[:, k]
        if seg in corrections:
            g = qt.multiply(g, corrections[seg])
        orientations[:, i_seg] = qt.multiply(g, skel.rest[i_seg])
    root_seg = next((s for s in skel.names if skel[s].parent is None), None)
    root_positions = pos[:, seg_joint[root_seg]].copy() if root_seg in seg_joint else None
    meta = {"source": str(path), "format": "bvh", "bvh_unit_scale": scale}
    if notes:
        meta["notes"] = notes
    return Motion(orientations, fps=_fps_from_frame_time(frame_time), skeleton=skel,
                  root_positions=root_positions, meta=meta)
