"""Xsens MVN Analyze ``.mvnx`` (XML) captures, parsed incrementally.

Structure read (namespace ``http://www.xsens.com/mvn/mvnx`` or none)::

    <mvnx><subject frameRate="240" segmentCount="23" ...>
      <segments><segment label="Pelvis" id="1"><points>...</points></segment> ...</segments>
      <frames>
        <frame type="identity"|"tpose"|"tpose-isb" ...> ... </frame>
        <frame type="normal" time="0" index="0" ...>
          <orientation>q0 q1 q2 q3 ...</orientation>   4 per segment, scalar first
          <position>x y z ...</position>               3 per segment, metres
          ...
        </frame> ...

Orientations map segment → world, world **Z up**; positions are segment origins.  13 of MVN's
23 segments map onto the built-in skeleton (:data:`MVN_TO_SEGMENT`: ``T8`` → ``chest``, …);
the others are skipped.

Segment frames: MVN's are its own, and the file says what they are: in its ``tpose`` frame
the subject stands in a T-pose.  With ``W`` the Z-up → Y-up rotation and ``T_s`` the
skeleton's T-pose (:func:`t_pose`: the attention pose ``skeleton.rest`` with each arm raised
sideways), the constant per-segment rotation ``C_s`` is fixed by requiring the T-pose there::

    W · R_tpose,s · C_s⁻¹ = H · T_s   ⇒   C_s = (H · T_s)⁻¹ · W · R_tpose,s
    R_s(t) = W · R_mvn,s(t) · C_s⁻¹

``H`` is the heading about world up in the T-pose, taken from positions (physical, not a frame
convention): the right hip (``RightUpperLeg`` origin) lies to the subject's right of the left.
Missing samples (NaN) pass through.

Memory: :func:`xml.etree.ElementTree.iterparse` reads the file one frame at a time; each frame
element is cleared and dropped once its numbers are kept, so memory follows the arrays
returned, not the XML tree.  Only the numbers used are converted (the 13 mapped segments'
orientations and the pelvis position); the others are checked for count, not parsed.
"""

from __future__ import annotations

import operator
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .. import quaternion as qt
from ..errors import InputError
from ..motion import Motion
from ..skeleton import WORLD_LEFT, WORLD_UP, Skeleton, totalcapture_skeleton
from .xsens_mt import ZUP_TO_YUP

__all__ = ["MVN_SEGMENTS", "MVN_TO_SEGMENT", "t_pose", "read_mvnx"]

#: MVN's 23 segments in the order MVN Analyze writes them.
MVN_SEGMENTS: tuple[str, ...] = (
    "Pelvis", "L5", "L3", "T12", "T8", "Neck", "Head",
    "RightShoulder", "RightUpperArm", "RightForeArm", "RightHand",
    "LeftShoulder", "LeftUpperArm", "LeftForeArm", "LeftHand",
    "RightUpperLeg", "RightLowerLeg", "RightFoot", "RightToe",
    "LeftUpperLeg", "LeftLowerLeg", "LeftFoot", "LeftToe",
)  # fmt: skip

#: MVN segment → segment of the built-in skeleton.
MVN_TO_SEGMENT: dict[str, str] = {
    "Pelvis": "pelvis", "T8": "chest", "Head": "head",
    "RightUpperArm": "right_upper_arm", "RightForeArm": "right_lower_arm",
    "LeftUpperArm": "left_upper_arm", "LeftForeArm": "left_lower_arm",
    "RightUpperLeg": "right_upper_leg", "RightLowerLeg": "right_lower_leg",
    "LeftUpperLeg": "left_upper_leg", "LeftLowerLeg": "left_lower_leg",
    "RightFoot": "right_foot", "LeftFoot": "left_foot",
}  # fmt: skip

_ARMS = ("right_upper_arm", "left_upper_arm")

#: Normal frames gathered as Python floats before they become one array.
CHUNK_FRAMES = 4096


def t_pose(skeleton: Skeleton) -> np.ndarray:
    """(S, 4) global orientations of the T-pose: the attention pose with the arms raised.

    Each upper arm's subtree is turned by the shortest rotation that takes the upper arm's
    rest bone direction (down) to the side its shoulder is on (``±WORLD_LEFT``, from the
    shoulder offset in the chest); the attention pose is the T-pose with the upper arms
    rotated 90° down.  Segments outside the arms keep ``skeleton.rest``.
    """
    out = skeleton.rest.copy()
    for arm in _ARMS:
        if arm not in skeleton:
            continue
        i = skeleton.index(arm)
        p = skeleton.parents[i]
        down = qt.rotate(skeleton.rest[i], skeleton.bone_axes[i])
        shoulder = qt.rotate(skeleton.rest[p], skeleton.offsets()[i]) if p >= 0 else WORLD_LEFT
        lateral = shoulder - (shoulder @ WORLD_UP) * WORLD_UP
        side = np.sign(lateral @ WORLD_LEFT) or (1.0 if arm.startswith("left") else -1.0)
        g = qt.between_vectors(down, side * WORLD_LEFT)
        subtree = {arm}
        for k, s in enumerate(skeleton.segments):  # parents come first: one pass suffices
            if s.parent in subtree:
                subtree.add(s.name)
            if s.name in subtree:
                out[k] = qt.multiply(g, skeleton.rest[k])
    return out


def _numbers(path: Path, el: ET.Element, what: str, count: int, frame: int) -> np.ndarray:
    text = el.text or ""
    try:
        values = np.fromstring(text, dtype=np.float64, sep=" ")
    except ValueError:
        values = None
    if values is None or values.size != count:
        bad = next((t for t in text.split() if not _is_number(t)), None)
        detail = f"non-numeric value {bad[:40]!r}" if bad is not None else (
            f"{0 if values is None else values.size} values, expected {count}")
        raise InputError(path, f"frame {frame}: {detail}", field=what)
    return values


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def read_mvnx(path: str | os.PathLike[str], *, skeleton: Skeleton | None = None) -> Motion:
    """Read an MVNX capture into a Motion of the built-in skeleton's mapped segments.

    Returns
    -------
    Motion at the file's ``frameRate``, orientations in the skeleton's segment frames (world
    Y up), ``root_positions`` the pelvis origin (metres, Y up), ``meta["mvnx"]`` with the
    T-pose calibration ``C_s`` and the heading used.

    Raises
    ------
    InputError
        Not well-formed XML (line named), no ``frameRate``, no segments or no ``tpose`` frame,
        a frame with the wrong number of values (frame and element named).
    """
    path = Path(path)
    skeleton = skeleton or totalcapture_skeleton()
    if path.is_dir():
        raise InputError(path, "is a directory, expected an .mvnx file")
    if not path.is_file():
        raise InputError(path, "file not found")
    if path.stat().st_size == 0:
        raise InputError(path, "empty file", line=1)
    fps: float | None = None
    labels: list[str] = []
    columns: list[int] = []
    names: list[str] = []
    pelvis_col = -1
    tpose: tuple[np.ndarray, np.ndarray | None] | None = None
    frames_el: ET.Element | None = None
    tags: dict[str, str] = {}
    pick = None  # the orientation tokens of the mapped segments, in skeleton order
    chunks: list[np.ndarray] = []
    roots: list[np.ndarray] = []
    values: list[float] = []
    root_values: list[float] = []
    normal = 0

    def flush() -> None:
        # Python floats are gathered per chunk and turned into one array: the per-frame work
        # is str.split and float(), both C, on the 52 numbers kept.
        if values:
            chunks.append(np.array(values, dtype=np.float64))
            roots.append(np.array(root_values, dtype=np.float64))
            values.clear()
            root_values.clear()

    try:
        for event, el in ET.iterparse(path, events=("start", "end")):
            if not tags:  # the root element: its namespace, if any, prefixes every tag
                ns = el.tag[: el.tag.index("}") + 1] if el.tag.startswith("{") else ""
                tags = {k: ns + k for k in ("subject", "frames", "frame", "segment",
                                            "segments", "orientation", "position")}
            tag = el.tag
            if event == "start":
                if tag == tags["subject"]:
                    rate = el.get("frameRate")
                    try:
                        fps = float(rate) if rate is not None else None
                    except ValueError:
                        fps = None
                    if fps is None or not (np.isfinite(fps) and fps > 0):
                        raise InputError(path, f"frameRate {rate!r} is not a positive number",
                                         field="subject.frameRate")
                elif tag == tags["frames"]:
                    frames_el = el
                    if not labels:
                        raise InputError(path, "no <segments> before <frames>",
                                         field="segments")
                    present = [(k, MVN_TO_SEGMENT[lab]) for k, lab in enumerate(labels)
                               if lab in MVN_TO_SEGMENT
                               and MVN_TO_SEGMENT[lab] in skeleton]
                    order = [s for s in skeleton.names if s in {n for _, n in present}]
                    col_of = {n: k for k, n in present}
                    names, columns = order, [col_of[n] for n in order]
                    if not names:
                        raise InputError(path, "none of its segments maps onto ours "
                                         f"({', '.join(MVN_TO_SEGMENT)})", field="segments")
                    pelvis_col = labels.index("Pelvis") if "Pelvis" in labels else -1
                    pick = operator.itemgetter(*(4 * k + j for k in columns for j in range(4)))
                continue
            if tag == tags["frame"]:
                kind = el.get("type", "normal")
                if kind in ("normal", "tpose"):
                    index = normal if kind == "normal" else -1
                    o_el = el.find(tags["orientation"])
                    p_el = el.find(tags["position"])
                    if o_el is None:
                        raise InputError(path, f"frame {el.get('index', index)} ({kind}) has "
                                         "no <orientation>", field="orientation")
                    if kind == "tpose":
                        q = _numbers(path, o_el, "orientation", 4 * len(labels),
                                     index).reshape(-1, 4)
                        pos = None if p_el is None else _numbers(
                            path, p_el, "position", 3 * len(labels), index).reshape(-1, 3)
                        tpose = (q, pos)
                    else:
                        tokens = (o_el.text or "").split()
                        try:
                            if len(tokens) != 4 * len(labels):
                                raise ValueError
                            values.extend(map(float, pick(tokens)))
                            if pelvis_col >= 0 and p_el is not None:
                                k = 3 * pelvis_col
                                p = (p_el.text or "").split(maxsplit=k + 3)[k:k + 3]
                                root_values.extend(map(float, p))
                                if len(p) != 3:
                                    raise IndexError
                            else:
                                root_values.extend((np.nan, np.nan, np.nan))
                        except ValueError:
                            _numbers(path, o_el, "orientation", 4 * len(labels), index)
                            raise InputError(path, f"frame {index}: bad orientation values",
                                             field="orientation") from None
                        except IndexError:
                            _numbers(path, p_el, "position", 3 * len(labels), index)
                            raise InputError(path, f"frame {index}: bad position values",
                                             field="position") from None
                        normal += 1
                        if normal % CHUNK_FRAMES == 0:
                            flush()
                el.clear()
                if frames_el is not None:
                    frames_el.clear()  # drop the finished frame from the tree
            elif tag == tags["segment"] and frames_el is None:
                labels.append(el.get("label") or "")
                el.clear()
            elif tag == tags["segments"] and frames_el is None:
                el.clear()
    except ET.ParseError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else None
        raise InputError(path, f"not well-formed XML ({exc})", line=line) from None
    flush()
    if fps is None:
        raise InputError(path, "no <subject frameRate=...>", field="subject.frameRate")
    if normal == 0:
        raise InputError(path, "no normal frames", field="frames")
    if tpose is None:
        raise InputError(path, "no frame of type 'tpose': the file's segment frames are "
                         "unknown", field="frames")
    q_t, pos_t = tpose
    sub = skeleton.subset(names)
    heading = _heading(path, labels, pos_t)
    h = qt.from_axis_angle(WORLD_UP, heading)
    target = qt.multiply(h[None], t_pose(sub))
    c = qt.multiply(qt.conjugate(target), qt.multiply(ZUP_TO_YUP[None], q_t[columns]))
    # Memory: the chunks are moved into the output one by one (each freed once copied) and
    # every step after that works in place, one segment column at a time, so the peak stays
    # near one copy of the orientations.
    seg = np.empty((normal, len(names), 4))
    start = 0
    while chunks:
        part = chunks.pop(0).reshape(-1, len(names), 4)
        seg[start:start + part.shape[0]] = part
        start += part.shape[0]
        del part
    cinv = qt.conjugate(c)
    for j in range(len(names)):
        col = seg[:, j]
        norms = np.linalg.norm(col, axis=-1)
        bad = np.isfinite(norms) & (np.abs(norms - 1.0) > 1e-3)
        if bad.any():
            t = int(np.argmax(bad))
            raise InputError(path, f"frame {t}: quaternion of {labels[columns[j]]} has norm "
                             f"{norms[t]:.4f}, expected 1", field="orientation")
        col /= norms[:, None]
        col[:] = qt.multiply(qt.multiply(ZUP_TO_YUP, col), cinv[j])  # W · R_mvn · C_s⁻¹
        ok = ~qt.is_missing(col)
        if ok.any():
            col[ok] = qt.make_continuous(col[ok])
    positions = np.concatenate(roots).reshape(normal, 3)
    positions = qt.rotate(ZUP_TO_YUP, positions) if pelvis_col >= 0 else None
    if positions is not None and not np.isfinite(positions).any():
        positions = None
    return Motion(seg, fps=fps, skeleton=sub, root_positions=positions, meta={
        "source": str(path),
        "format": "mvnx",
        "mvnx": {"segments": {n: labels[k] for n, k in zip(names, columns, strict=True)},
                 "tpose_calibration": {n: c[i].tolist() for i, n in enumerate(names)},
                 "heading_deg": float(np.rad2deg(heading))},
    })


def _heading(path: Path, labels: list[str], pos: np.ndarray | None) -> float:
    """Heading about up of the T-pose: the subject's right is from the left hip to the right."""
    if pos is None:
        raise InputError(path, "the tpose frame has no <position>: its heading is unknown",
                         field="frames")
    for right, left in (("RightUpperLeg", "LeftUpperLeg"), ("RightUpperArm", "LeftUpperArm")):
        if right in labels and left in labels:
            r = qt.rotate(ZUP_TO_YUP, pos[labels.index(right)] - pos[labels.index(left)])
            r = r - (r @ WORLD_UP) * WORLD_UP
            if np.linalg.norm(r) > 1e-3:
                r /= np.linalg.norm(r)
                subject_right = -WORLD_LEFT
                return float(np.arctan2(np.cross(subject_right, r) @ WORLD_UP,
                                        subject_right @ r))
    raise InputError(path, "the tpose frame has no left and right hips (or shoulders) apart: "
                     "its heading is unknown", field="frames")
