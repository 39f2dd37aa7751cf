"""TotalCapture: Xsens ``.sensors`` captures, their IMU calibration files and rate sidecar.

The Vicon ground truth is read and written by :mod:`.totalcapture_truth`; the joint tables
both use are here.

Formats (Trumble et al., BMVC 2017; docs/formats.md):

``<seq>_Xsens.sensors`` / ``<seq>_Xsens_AuxFields.sensors``
    First line ``<sensors> <frames>``; then, per frame, a line with the frame number followed by
    one line per sensor ``name w x y z ax ay az`` (the AuxFields variant appends gyro ``x y z``
    and magnetometer ``x y z``).  Whitespace separated (tabs in the originals).
``<seq>_calib_imu_ref.txt`` / ``<seq>_calib_imu_bone.txt``
    First line the count, then ``name x y z w`` — scalar **last**.
``gt_skel_gbl_ori.txt`` / ``gt_skel_gbl_pos.txt`` (:mod:`.totalcapture_truth`)
    A header of the 21 Vicon joint names, then one line per frame with a tab-separated group per
    joint: ``x y z w`` (orientation, scalar last) or ``x y z`` (position, **inches**, Y up).

Bone orientation in the Vicon world::

    R_bone = R_ref · R_imu · R_bone_calib⁻¹          (read)
    R_imu  = R_ref⁻¹ · R_bone · R_bone_calib         (write)

Parsing is vectorized over the whole file: the layout the dataset writes (tabs, ``\n``, one
count of decimals) takes a fast path that checks and converts every number, a block of sensor
lines at a time (:func:`~.text.fixed_block`); any other layout, and every bad input, goes to
the general tokenizer (:class:`~.text.TextTokens`), which names the offending line.  Python
loops run only over sensors/joints (≤ 21), blocks of numbers, or, on the error path, the
tokens.

Nothing is lost: accelerations, gyro and magnetometer go to ``Motion.channels`` and the
original bytes go to ``meta["totalcapture"]``, so writing an unedited capture back reproduces
the file byte for byte; edited numbers are written as the dataset writes them (six decimals in
``.sensors``, six significant digits in ground truth), every other field keeps its original
text.  A capture's rate travels in the sidecar ``X_Xsens.sensors.fps`` (:func:`read_rate`).
"""

from __future__ import annotations

import copy
import os
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import quaternion as qt
from ..errors import InputError
from ..motion import Motion
from ..skeleton import Skeleton, totalcapture_skeleton
from . import _ctext
from .atomic import atomic_write_bytes
from .text import (
    _BOM,
    TextTokens,
    check_quaternion_norms,
    find_bytes,
    format_floats,
    join_cells,
    number_cells,
    read_input_bytes,
    same_bits,
    splice_numbers,
    text_cells,
)

__all__ = [
    "IMU_NAMES",
    "IMU_TO_SEGMENT",
    "SEGMENT_TO_IMU",
    "VICON_JOINTS",
    "SEGMENT_TO_VICON",
    "SEGMENT_END_VICON",
    "EXTRA_VICON_JOINTS",
    "INCH",
    "SensorsFile",
    "calibration_paths",
    "read_sensors",
    "write_sensors",
    "read_calibration",
    "write_calibration",
    "read_capture",
    "read_rate",
    "rate_path",
    "write_capture",
]

#: The 13 Xsens IMUs of TotalCapture, in the dataset's order (the order we write).
IMU_NAMES: tuple[str, ...] = (
    "Head", "Sternum", "Pelvis", "L_UpArm", "R_UpArm", "L_LowArm", "R_LowArm",
    "L_UpLeg", "R_UpLeg", "L_LowLeg", "R_LowLeg", "L_Foot", "R_Foot",
)  # fmt: skip

#: IMU name → segment of :func:`~motionsphere.skeleton.totalcapture_skeleton`.
IMU_TO_SEGMENT: dict[str, str] = {
    "Head": "head",
    "Sternum": "chest",
    "Pelvis": "pelvis",
    "L_UpArm": "left_upper_arm",
    "R_UpArm": "right_upper_arm",
    "L_LowArm": "left_lower_arm",
    "R_LowArm": "right_lower_arm",
    "L_UpLeg": "left_upper_leg",
    "R_UpLeg": "right_upper_leg",
    "L_LowLeg": "left_lower_leg",
    "R_LowLeg": "right_lower_leg",
    "L_Foot": "left_foot",
    "R_Foot": "right_foot",
}
SEGMENT_TO_IMU: dict[str, str] = {v: k for k, v in IMU_TO_SEGMENT.items()}

#: The 21 joints of TotalCapture's Vicon skeleton, in the files' order.
VICON_JOINTS: tuple[str, ...] = (
    "Hips", "Spine", "Spine1", "Spine2", "Spine3", "Neck", "Head",
    "RightShoulder", "RightArm", "RightForeArm", "RightHand",
    "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand",
    "RightUpLeg", "RightLeg", "RightFoot", "LeftUpLeg", "LeftLeg", "LeftFoot",
)  # fmt: skip

#: Segment → the Vicon joint at its proximal end, whose orientation is the segment's.
SEGMENT_TO_VICON: dict[str, str] = {
    "pelvis": "Hips",
    "chest": "Spine3",
    "head": "Head",
    "right_upper_arm": "RightArm",
    "right_lower_arm": "RightForeArm",
    "left_upper_arm": "LeftArm",
    "left_lower_arm": "LeftForeArm",
    "right_upper_leg": "RightUpLeg",
    "right_lower_leg": "RightLeg",
    "left_upper_leg": "LeftUpLeg",
    "left_lower_leg": "LeftLeg",
    "right_foot": "RightFoot",
    "left_foot": "LeftFoot",
}
VICON_TO_SEGMENT: dict[str, str] = {v: k for k, v in SEGMENT_TO_VICON.items()}

#: Segment → the Vicon joint at its distal end, where the Vicon skeleton has one.
SEGMENT_END_VICON: dict[str, str] = {
    "pelvis": "Spine3",
    "chest": "Head",
    "right_upper_arm": "RightForeArm",
    "right_lower_arm": "RightHand",
    "left_upper_arm": "LeftForeArm",
    "left_lower_arm": "LeftHand",
    "right_upper_leg": "RightLeg",
    "right_lower_leg": "RightFoot",
    "left_upper_leg": "LeftLeg",
    "left_lower_leg": "LeftFoot",
}

#: Vicon joints no segment maps to (kept in ``GroundTruth.extra_joints``).
EXTRA_VICON_JOINTS: tuple[str, ...] = tuple(j for j in VICON_JOINTS if j not in VICON_TO_SEGMENT)

#: One inch in metres (ground-truth positions are in inches).
INCH = 0.0254

#: TotalCapture's capture rate.
TOTALCAPTURE_FPS = 60.0

#: Channel values beyond this magnitude are overflow garbage, not IMU readings.
MAX_CHANNEL = 1e9


# ============================================================ .sensors files
@dataclass
class SensorsFile:
    """The raw content of a ``.sensors`` file (IMU frame, before calibration).

    Attributes
    ----------
    sensors : IMU names in file order.
    quaternions : (T, n, 4) IMU orientations (w, x, y, z) as printed (all-zero / NaN = missing).
    acc : (T, n, 3) accelerations.
    gyro, mag : (T, n, 3) or ``None`` (AuxFields variant only).
    frame_numbers : (T,) the frame numbers printed before each frame.
    source_text : the original bytes, when read from a file; :func:`write_sensors` keeps the
        text of every field whose value is unchanged (bitwise) from it.
    """

    sensors: tuple[str, ...]
    quaternions: np.ndarray
    acc: np.ndarray
    gyro: np.ndarray | None = None
    mag: np.ndarray | None = None
    frame_numbers: np.ndarray | None = None
    source_text: bytes | None = None

    @property
    def n_frames(self) -> int:
        return int(self.quaternions.shape[0])

    @property
    def auxfields(self) -> bool:
        return self.gyro is not None or self.mag is not None

    def fields(self) -> np.ndarray:
        """(T, n, F) all numeric fields per sensor line, in file order."""
        parts = [self.quaternions, self.acc]
        if self.auxfields:
            t, n = self.quaternions.shape[:2]
            parts.append(self.gyro if self.gyro is not None else np.zeros((t, n, 3)))
            parts.append(self.mag if self.mag is not None else np.zeros((t, n, 3)))
        return np.concatenate([np.asarray(p, dtype=np.float64) for p in parts], axis=-1)


def _parse_sensors(
    path: str | os.PathLike[str], data: bytes
) -> tuple[SensorsFile, TextTokens | None]:
    """Parse a ``.sensors`` file: the fast path for the dataset's own layout, else the general
    tokenizer (which also finds and names every kind of bad input).

    The second item is the file's tokens when the general path parsed it, ``None`` when the fast
    path did (:func:`_field_spans` then finds the fields from the layout).
    """
    fast = _parse_sensors_fast(data)
    if fast is not None:
        return fast, None
    return _parse_sensors_tokens(path, data)


class _NotCanonical(Exception):
    """The fast path does not apply; the general parser decides (and names any error)."""


#: Decimals the fast path accepts (TotalCapture and motionsphere write six).
_FAST_DECIMALS = range(1, 9)


def _parse_sensors_fast(data: bytes) -> SensorsFile | None:
    """Parse the layout TotalCapture and :func:`write_sensors` write, or return ``None``.

    That layout: ``<sensors>\t<frames>``, then per frame the frame number alone on a line and
    one line per sensor, fields separated by one tab, lines ended by ``\n``, every number with
    the same count k of decimals (six in the dataset).  The structure is checked with a few
    whole-buffer numpy passes (line ends, tabs, points, sensor names); every byte of every
    number is checked and parsed by :func:`~.text.fixed_decimals_to_float` (integers over
    10**k, exact).  Anything
    else — spaces, CR, a BOM, ``nan``, exponents, another count of decimals, any malformed
    field — returns ``None`` and the general tokenizer parses the file, giving the same values
    or the error naming its line.
    """
    try:
        return _parse_canonical(data)
    except _NotCanonical:
        return None


def _canonical_lines(data: bytes) -> tuple[np.ndarray, int, int, int]:
    """(line ends, sensors, frames, fields per sensor line) of a canonical ``.sensors`` file."""
    n_sensors, n_frames, body = _canonical_header(data)
    ends = find_bytes(data, b"\n")
    if not data.endswith(b"\n"):
        ends = np.append(ends, len(data))
    if ends.size != 1 + n_frames * (1 + n_sensors):
        raise _NotCanonical
    width = data.count(b"\t", int(ends[1]) + 1, int(ends[2])) + 1
    if width not in (8, 14):
        raise _NotCanonical
    return ends, n_sensors, n_frames, width


def _canonical_header(data: bytes) -> tuple[int, int, int]:
    """(sensors, frames, offset of the first frame line) of a canonical header line."""
    if not data or data.startswith(_BOM) or b"\r" in data or b" " in data:
        raise _NotCanonical
    head_end = data.find(b"\n")
    head = data[:head_end].split(b"\t")
    if head_end < 0 or len(head) != 2 or not all(h.isdigit() and 0 < len(h) <= 9 for h in head):
        raise _NotCanonical
    n_sensors, n_frames = int(head[0]), int(head[1])
    if n_sensors < 1 or n_frames < 1:
        raise _NotCanonical
    return n_sensors, n_frames, head_end + 1


def _parse_canonical(data: bytes) -> SensorsFile:
    n_sensors, n_frames, body = _canonical_header(data)
    # Frame 1's sensor lines give the names (known, unique), the fields per line and the
    # decimals k of its first number; every other line must repeat them, which the compiled
    # loop checks as it parses every number (:func:`~._ctext.sensors`).
    lines, at = [], data.find(b"\n", body) + 1  # frame 1's number, then its sensor lines
    for _ in range(n_sensors):
        stop = data.find(b"\n", at)
        if at == 0 or stop < 0:
            raise _NotCanonical
        lines.append(data[at:stop])
        at = stop + 1
    cells = [line.split(b"\t") for line in lines]
    names = tuple(c[0].decode("ascii", "replace") for c in cells)
    width = len(cells[0])
    if (width not in (8, 14) or len(set(names)) != n_sensors
            or not all(n in IMU_TO_SEGMENT for n in names)):
        raise _NotCanonical
    first = cells[0][1]
    k = len(first) - first.find(b".") - 1 if b"." in first else 0
    if k not in _FAST_DECIMALS:
        raise _NotCanonical
    n_fields = width - 1
    quats = np.empty((n_frames, n_sensors, 4))
    channels = np.empty((n_frames, n_sensors, n_fields - 4))
    frame_numbers = np.empty(n_frames, dtype=np.int64)
    if not _ctext.sensors(data, body, n_frames, tuple(n.encode("ascii") for n in names),
                          n_fields, k, quats, channels, frame_numbers):
        raise _NotCanonical
    if np.abs(channels).max(initial=0.0) > MAX_CHANNEL:
        raise _NotCanonical  # the general path names the line

    def decimals_of(idx: np.ndarray) -> np.ndarray:
        return np.full((idx.size, 4), k)

    def fail(*_args) -> None:
        raise _NotCanonical

    check_quaternion_norms(quats, decimals_of, fail)
    aux = width == 14
    return SensorsFile(
        sensors=tuple(names),
        quaternions=quats,
        acc=np.ascontiguousarray(channels[..., :3]) if aux else channels,
        gyro=np.ascontiguousarray(channels[..., 3:6]) if aux else None,
        mag=np.ascontiguousarray(channels[..., 6:9]) if aux else None,
        frame_numbers=frame_numbers,
        source_text=data,
    )


def _parse_sensors_tokens(
    path: str | os.PathLike[str], data: bytes
) -> tuple[SensorsFile, TextTokens]:
    tok = TextTokens(path, data)
    if len(tok) == 0:
        raise InputError(path, "empty file", line=1)
    per_line = tok.tokens_per_line()
    lines = np.flatnonzero(per_line)
    header_line = int(lines[0])
    if per_line[header_line] != 2:
        raise InputError(
            path,
            f"header must be '<sensors> <frames>', found {per_line[header_line]} fields",
            line=header_line + 1,
        )
    n_sensors = _header_int(tok, 0, "sensor count")
    n_frames = _header_int(tok, 1, "frame count")
    if n_sensors < 1:
        raise InputError(path, "header sensor count must be at least 1", line=header_line + 1)
    body = lines[1:]
    counts = per_line[body]
    if n_frames > 0 and body.size >= 2:
        width = int(counts[1])
        if width not in (8, 14):
            raise InputError(
                path,
                f"sensor line has {width} fields; expected 8 (name w x y z ax ay az) or 14 "
                "(AuxFields: ... gx gy gz mx my mz)",
                line=int(body[1]) + 1,
            )
    else:
        width = 8
    per_frame = 1 + n_sensors
    expected_lines = n_frames * per_frame
    n = min(body.size, expected_lines)
    pattern = np.tile(np.r_[1, np.full(n_sensors, width)], max(n_frames, 0))[:n]
    mismatch = np.flatnonzero(counts[:n] != pattern)
    if mismatch.size:
        m = int(mismatch[0])
        found, want = int(counts[m]), int(pattern[m])
        frame, slot = divmod(m, per_frame)
        if want == 1 and found == width:
            msg = (
                f"frame {frame} has more than the header's {n_sensors} sensors "
                "(expected a frame-number line)"
            )
        elif want == width and found == 1:
            msg = f"frame {frame + 1} has {slot - 1} sensor lines, the header says {n_sensors}"
        elif want == 1:
            msg = f"expected a frame-number line (1 field), found {found} fields"
        else:
            msg = f"sensor line has {found} fields, expected {width}"
        raise InputError(path, msg, line=int(body[m]) + 1)
    if body.size < expected_lines:
        complete, partial = divmod(int(body.size), per_frame)
        last = int(body[-1]) + 1 if body.size else header_line + 1
        if partial:
            raise InputError(
                path,
                f"truncated mid-frame: frame {complete + 1} has {partial - 1} of "
                f"{n_sensors} sensor lines",
                line=last,
            )
        raise InputError(
            path,
            f"header says {n_frames} frames, the file has {complete}",
            line=header_line + 1,
        )
    if body.size > expected_lines:
        raise InputError(
            path,
            f"header says {n_frames} frames of {n_sensors} sensors but more lines follow",
            line=int(body[expected_lines]) + 1,
        )

    # Token layout is now fixed: 2 header tokens, then per frame 1 + n_sensors * width.
    tokens_per_frame = 1 + n_sensors * width
    name_tok = (
        2
        + np.arange(n_frames)[:, None] * tokens_per_frame
        + 1
        + np.arange(n_sensors)[None, :] * width
    )
    sensors = _check_sensor_names(tok, name_tok)
    values = tok.numbers(skip=name_tok.ravel(), what="field")
    frames_block = values[2:].reshape(n_frames, 1 + n_sensors * (width - 1))
    frame_numbers = frames_block[:, 0]
    fields = frames_block[:, 1:].reshape(n_frames, n_sensors, width - 1)
    frame_tok = 2 + np.arange(n_frames) * tokens_per_frame
    integral = np.isfinite(frame_numbers) & (frame_numbers == np.round(frame_numbers))
    if not integral.all():
        k = int(np.argmax(~integral))
        raise InputError(
            path, f"frame number {tok.text(int(frame_tok[k]))!r} is not an integer",
            line=tok.line(int(frame_tok[k])),
        )
    # Field token index of fields[t, s, f]:
    field_tok = name_tok[..., None] + 1 + np.arange(width - 1)

    def raise_field(flat: int, message: str) -> None:
        i = int(field_tok.reshape(-1)[flat])
        raise InputError(path, f"{message} ({tok.text(i)!r})", line=tok.line(i))

    quats = fields[..., :4]
    channels = fields[..., 4:]
    with np.errstate(invalid="ignore"):
        bad_channel = np.isinf(channels) | (np.abs(channels) > MAX_CHANNEL)
    if bad_channel.any():
        t, s, f = np.unravel_index(int(np.argmax(bad_channel)), bad_channel.shape)
        raise_field(int(np.ravel_multi_index((t, s, f + 4), fields.shape)),
                    "infinite or implausibly large sensor value")
    if np.isinf(quats).any():
        t, s, f = np.unravel_index(int(np.argmax(np.isinf(quats))), quats.shape)
        raise_field(int(np.ravel_multi_index((t, s, f), fields.shape)), "infinite quaternion")
    qtok = field_tok[..., :4].reshape(-1, 4)

    def decimals_of(idx: np.ndarray) -> np.ndarray:
        return tok.decimals(qtok[idx].ravel()).reshape(-1, 4)

    def raise_norm(k: int, norm: float, tol: float) -> None:
        i = int(qtok[k, 0])
        raise InputError(
            path,
            f"sensor {tok.text(int(name_tok.reshape(-1)[k]))}: quaternion norm {norm:.9g} is "
            f"off by more than its printed precision explains (tolerance {tol:.2g})",
            line=tok.line(i),
        )

    check_quaternion_norms(quats, decimals_of, raise_norm)
    sf = SensorsFile(
        sensors=sensors,
        quaternions=np.ascontiguousarray(quats),
        acc=np.ascontiguousarray(fields[..., 4:7]),
        gyro=np.ascontiguousarray(fields[..., 7:10]) if width == 14 else None,
        mag=np.ascontiguousarray(fields[..., 10:13]) if width == 14 else None,
        frame_numbers=frame_numbers.astype(np.int64),
        source_text=data,
    )
    return sf, tok


def _header_int(tok: TextTokens, i: int, what: str) -> int:
    text = tok.text(i)
    if not re.fullmatch(r"\+?\d{1,9}", text):
        raise InputError(
            tok.path, f"header {what} {text!r} is not a whole number", line=tok.line(i)
        )
    return int(text)


def _check_sensor_names(tok: TextTokens, name_tok: np.ndarray) -> tuple[str, ...]:
    """Names of frame 0 must be known and unique; every frame must repeat them in order."""
    path = tok.path
    n_frames, n_sensors = name_tok.shape
    if n_frames == 0:  # no names to read: a 0-frame file lists TotalCapture's sensors
        if n_sensors > len(IMU_NAMES):
            raise InputError(path, f"header lists {n_sensors} sensors; TotalCapture has "
                             f"{len(IMU_NAMES)}", line=1)
        return IMU_NAMES[:n_sensors]
    first = [tok.text(int(i)) for i in name_tok[0]]
    seen: dict[str, int] = {}
    for k, name in enumerate(first):
        i = int(name_tok[0, k])
        if name not in IMU_TO_SEGMENT:
            raise InputError(
                path,
                f"unknown sensor name {name!r}; known: {', '.join(IMU_NAMES)}",
                line=tok.line(i),
            )
        if name in seen:
            raise InputError(
                path,
                f"sensor {name!r} appears twice in frame 1 (first on line {seen[name]})",
                line=tok.line(i),
            )
        seen[name] = tok.line(i)
    # Compare every frame's name bytes with frame 0's, vectorized over frames.
    starts = tok.starts[name_tok]
    lengths = tok.ends[name_tok] - starts
    width = int(lengths.max())
    cols = np.arange(width)
    idx = np.minimum(starts[..., None] + cols, tok.arr.size - 1)
    chars = np.where(cols < lengths[..., None], tok.arr[idx], 0)
    differs = np.any(chars != chars[:1], axis=-1) | (lengths != lengths[:1])
    if differs.any():
        t, s = np.unravel_index(int(np.argmax(differs)), differs.shape)
        i = int(name_tok[t, s])
        name = tok.text(i)
        if name not in IMU_TO_SEGMENT:
            msg = f"unknown sensor name {name!r}"
        elif name in first and first.index(name) != s:
            msg = f"sensor {name!r} out of order or duplicated (expected {first[s]!r})"
        else:
            msg = f"sensor {name!r} where frame 1 has {first[s]!r}"
        raise InputError(path, msg, line=tok.line(i))
    return tuple(first)


def read_sensors(path: str | os.PathLike[str]) -> SensorsFile:
    """Read a ``.sensors`` file (plain or AuxFields) into its raw IMU-frame content.

    Raises
    ------
    InputError
        With the file and line: truncated frames, header counts that disagree with the body,
        non-numeric fields, unknown or duplicated sensor names, quaternions whose norm is off by
        more than the printed precision explains (:func:`rounding_tolerance`), inf or
        implausible (> 1e9) values, binary garbage, an empty file.  A UTF-8 BOM and CRLF (or
        mixed) line endings are accepted.  NaN or all-zero quaternions are missing samples.
    """
    return _parse_sensors(path, read_input_bytes(path))[0]


def _sensor_line_width(sf: SensorsFile) -> int:
    return 14 if sf.auxfields else 8


#: Decimals of every number motionsphere writes to a ``.sensors`` file (TotalCapture's own).
SENSORS_DECIMALS = 6

#: Frames formatted, or calibrated when read, per vectorised step (bounds the temporary arrays).
WRITE_FRAMES = 4096


def sensors_bytes(sf: SensorsFile) -> bytes:
    """The text of ``sf`` as a ``.sensors`` file.

    If ``sf.source_text`` holds a file with the same frames and sensors, its text is kept for
    every field whose value is bitwise unchanged (NaN counts as equal to NaN) and the file is
    reproduced byte for byte when nothing changed.  Changed fields are written as the dataset
    writes them, with :data:`SENSORS_DECIMALS` decimals (``nan`` for a missing sample).
    Without a source text the canonical layout is written: tab-separated fields, ``\n`` line
    ends, frame numbers from 1, every number with six decimals.

    Round trip: a value written and read back differs from it by at most half a unit of the
    sixth decimal, 5·10⁻⁷ (plus 2⁻⁵³ relative); a unit quaternion so written comes back, after
    the reader's normalization, as a rotation within 2·‖δ‖ ≤ 2·10⁻⁶ rad (0.00012°) of it.
    """
    if sf.source_text is not None:
        try:
            old, tok = _parse_sensors("<source>", sf.source_text)
        except InputError:
            old = None
        if (
            old is not None
            and old.sensors == tuple(sf.sensors)
            and old.n_frames == sf.n_frames
            and old.auxfields == sf.auxfields
        ):
            return b"".join(_splice(sf, old, tok))
    return _canonical_sensors(sf, sf.fields())


def _field_spans(
    sf: SensorsFile, tok: TextTokens | None, changed: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Byte spans ``(starts, ends)`` in ``sf.source_text`` of the fields flagged in ``changed``
    (T, n, F), in file order, from the tokens of the general parser."""
    width = _sensor_line_width(sf)
    n_sensors = changed.shape[1]
    frame, rest = np.divmod(np.flatnonzero(changed), n_sensors * (width - 1))
    sensor, field = np.divmod(rest, width - 1)
    which = 2 + frame * (1 + n_sensors * width) + 1 + sensor * width + 1 + field
    return tok.starts[which], tok.ends[which]


def _canonical_pieces(sf: SensorsFile, changed: np.ndarray) -> Iterator[bytes | memoryview]:
    """The new text of a file in the fast path's layout, :data:`WRITE_FRAMES` frames at a
    time: each span of frames has its tabs found and its changed fields written
    (:func:`~.text.splice_numbers`) only when the writer gets to it, so neither the file's
    tabs nor the new text of all its changed fields is ever held at once.  A changed field is
    the text from the tab before it to the tab (or line end) after it.
    """
    data = sf.source_text
    width = _sensor_line_width(sf)
    n_frames, n_sensors = changed.shape[:2]
    per_frame = 1 + n_sensors
    ends, _, _, _ = _canonical_lines(data)
    view = memoryview(data)
    fields = [sf.quaternions, *(p for p in (sf.acc, sf.gyro, sf.mag) if p is not None)]
    pos = 0
    for a in range(0, n_frames, WRITE_FRAMES):
        b = min(a + WRITE_FRAMES, n_frames)
        which = np.flatnonzero(changed[a:b].ravel())  # (sensor line, field) of frames a … b − 1
        if which.size == 0:
            continue
        lo, hi = int(ends[a * per_frame]) + 1, int(ends[b * per_frame])
        tabs = find_bytes(data, b"\t", lo, hi).reshape(-1, width - 1)
        line_ends = ends[1 + a * per_frame : 1 + b * per_frame].reshape(b - a, per_frame)
        # each sensor line's field separators and its end: field f spans stops[f] + 1 … stops[f + 1]
        stops = np.concatenate([tabs, line_ends[:, 1:].reshape(-1, 1)], axis=1)
        row, field = np.divmod(which, width - 1)
        values = np.concatenate([f[a:b].reshape((b - a) * n_sensors, -1) for f in fields],
                                axis=1)[row, field]
        yield view[pos:lo]
        yield from splice_numbers(view[lo:hi], stops[row, field] + 1 - lo,
                                  stops[row, field + 1] - lo, values, SENSORS_DECIMALS)
        pos = hi
    yield view[pos:]


def _splice(
    sf: SensorsFile, old: SensorsFile, tok: TextTokens | None
) -> Iterator[bytes | memoryview]:
    """The text of ``sf``: its source text, which ``old`` is the parse of (``tok`` its tokens
    when the general parser read it), with every field whose value differs rewritten."""
    parts = [(sf.quaternions, old.quaternions, 0), (sf.acc, old.acc, 4)]
    if sf.auxfields:
        parts += [(sf.gyro, old.gyro, 7), (sf.mag, old.mag, 10)]
    n_fields = _sensor_line_width(sf) - 1
    changed = np.empty((sf.n_frames, len(sf.sensors), n_fields), dtype=bool)
    for new, was, at in parts:  # compared part by part: no (T, n, F) copy of the fields
        changed[..., at : at + new.shape[-1]] = ~same_bits(np.asarray(new, dtype=np.float64),
                                                          was)
    # A quaternion is written whole: if any component changed, rewrite all four (an OR of
    # the four columns: numpy's any over a last axis of four is several times slower).
    changed[..., :4] |= (changed[..., 0] | changed[..., 1] | changed[..., 2]
                         | changed[..., 3])[..., None]
    return _rewritten(sf, changed, tok)


def _rewritten(
    sf: SensorsFile, changed: np.ndarray, tok: TextTokens | None
) -> Iterator[bytes | memoryview]:
    """``sf.source_text`` with the fields flagged in ``changed`` (T, n, F) rewritten from
    ``sf``'s values; ``tok``: the text's tokens when the general parser read it."""
    if not changed.any():
        return iter([sf.source_text])
    if tok is None:
        return _canonical_pieces(sf, changed)
    starts, ends = _field_spans(sf, tok, changed)
    return splice_numbers(sf.source_text, starts, ends, sf.fields()[changed],
                          SENSORS_DECIMALS)


def _canonical_sensors(sf: SensorsFile, fields: np.ndarray) -> bytes:
    """Header, then per frame its number and one tab-separated line per sensor (vectorised:
    one row of cells per sensor line, the frame-number line glued in front of the first)."""
    n_frames, n_sensors, per_line = fields.shape
    frame_numbers = (
        np.arange(1, n_frames + 1) if sf.frame_numbers is None else np.asarray(sf.frame_numbers)
    )
    names = [s.encode("ascii") for s in sf.sensors]
    out = [f"{n_sensors}\t{n_frames}\n".encode("ascii")]
    for a in range(0, n_frames, WRITE_FRAMES):
        b = min(a + WRITE_FRAMES, n_frames)
        rows = (b - a) * n_sensors
        first = np.zeros(rows, dtype=bool)
        first[::n_sensors] = True
        numbers = np.repeat(frame_numbers[a:b], n_sensors).astype(np.float64)
        frame_cell = number_cells(numbers, decimals=0, suffix=b"\n")
        frame_cell[~first] = 0
        cells = [frame_cell, text_cells(names, np.tile(np.arange(n_sensors), b - a))]
        values = fields[a:b].reshape(rows, per_line)
        for f in range(per_line):
            cells.append(number_cells(values[:, f], decimals=SENSORS_DECIMALS, prefix=b"\t",
                                      suffix=b"\n" if f == per_line - 1 else b""))
        out.append(join_cells(cells))
    return b"".join(out)


def write_sensors(path: str | os.PathLike[str], sf: SensorsFile) -> Path:
    """Write a ``.sensors`` file atomically (see :func:`sensors_bytes` for the text kept)."""
    return atomic_write_bytes(path, sensors_bytes(sf))


# ============================================================ calibration files
def calibration_paths(sensors_path: str | os.PathLike[str]) -> tuple[Path, Path]:
    """``(ref, bone)`` calibration files beside a ``.sensors`` file, found by name.

    ``X_Xsens.sensors`` or ``X_Xsens_AuxFields.sensors`` → ``X_calib_imu_ref.txt`` and
    ``X_calib_imu_bone.txt``; any other ``Y.sensors`` → ``Y_calib_imu_ref.txt`` / ``..._bone``.
    """
    p = Path(sensors_path)
    stem = p.name[: -len(".sensors")] if p.name.endswith(".sensors") else p.stem
    for tail in ("_Xsens_AuxFields", "_Xsens"):
        if stem.endswith(tail):
            stem = stem[: -len(tail)]
            break
    return p.with_name(f"{stem}_calib_imu_ref.txt"), p.with_name(f"{stem}_calib_imu_bone.txt")


def _parse_calibration(
    path: str | os.PathLike[str], data: bytes
) -> tuple[dict[str, np.ndarray], tuple[str, ...]]:
    tok = TextTokens(path, data)
    if len(tok) == 0:
        raise InputError(path, "empty file", line=1)
    per_line = tok.tokens_per_line()
    lines = np.flatnonzero(per_line)
    if per_line[lines[0]] != 1:
        raise InputError(path, "first line must be the sensor count", line=int(lines[0]) + 1)
    count = _header_int(tok, 0, "sensor count")
    body = lines[1:]
    bad = np.flatnonzero(per_line[body] != 5)
    if bad.size:
        ln = int(body[bad[0]])
        raise InputError(
            path, f"expected 'name x y z w' (5 fields), found {per_line[ln]}", line=ln + 1
        )
    if body.size != count:
        raise InputError(
            path,
            f"header says {count} sensors, the file lists {body.size}",
            line=int(lines[0]) + 1,
        )
    name_tok = 1 + 5 * np.arange(count)
    values = tok.numbers(skip=name_tok, what="calibration value")[1:].reshape(count, 4)
    names: list[str] = []
    for k in range(count):
        i = int(name_tok[k])
        name = tok.text(i)
        if name not in IMU_TO_SEGMENT:
            raise InputError(path, f"unknown sensor name {name!r}", line=tok.line(i))
        if name in names:
            raise InputError(path, f"sensor {name!r} listed twice", line=tok.line(i))
        names.append(name)
    if not np.all(np.isfinite(values)):
        k = int(np.argmax(~np.all(np.isfinite(values), axis=-1)))
        raise InputError(
            path, "calibration quaternion must be finite", line=tok.line(int(name_tok[k]))
        )
    quats = qt.from_xyzw(values)
    qtok = (name_tok[:, None] + 1 + np.arange(4))[:, [3, 0, 1, 2]]  # wxyz order of tokens

    def decimals_of(idx: np.ndarray) -> np.ndarray:
        return tok.decimals(qtok[idx].ravel()).reshape(-1, 4)

    def raise_norm(k: int, norm: float, tol: float) -> None:
        raise InputError(
            path,
            f"sensor {names[k]}: calibration quaternion norm {norm:.9g} is off by more than "
            f"its printed precision explains (tolerance {tol:.2g})",
            line=tok.line(int(name_tok[k])),
        )

    if np.any(qt.is_missing(quats)):
        k = int(np.argmax(qt.is_missing(quats)))
        raise InputError(
            path, f"sensor {names[k]}: zero calibration quaternion",
            line=tok.line(int(name_tok[k])),
        )
    check_quaternion_norms(quats, decimals_of, raise_norm)
    quats = qt.normalize(quats)
    return {n: quats[k] for k, n in enumerate(names)}, tuple(names)


def read_calibration(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Read a ``calib_imu_ref`` / ``calib_imu_bone`` file: IMU name → unit quaternion (w,x,y,z).

    The file stores ``name x y z w`` (scalar last); it is reordered here.
    """
    return _parse_calibration(path, read_input_bytes(path))[0]


def calibration_bytes(
    calibration: Mapping[str, Sequence[float] | np.ndarray], order: Sequence[str] | None = None
) -> bytes:
    """Text of a calibration file for ``calibration`` (IMU → (w, x, y, z)), ``repr`` numbers."""
    names = [n for n in (order or IMU_NAMES) if n in calibration]
    names += [n for n in calibration if n not in names]
    out = [f"{len(names)}\n"]
    for n in names:
        xyzw = qt.to_xyzw(np.asarray(calibration[n], dtype=np.float64))
        out.append(n + "\t" + "\t".join(format_floats(xyzw)) + "\n")
    return "".join(out).encode("ascii")


def write_calibration(
    path: str | os.PathLike[str],
    calibration: Mapping[str, Sequence[float] | np.ndarray],
    order: Sequence[str] | None = None,
) -> Path:
    """Write a calibration file (``name x y z w``, scalar last) atomically."""
    return atomic_write_bytes(path, calibration_bytes(calibration, order))


# ============================================================ capture = sensors + calibration
def _calibration_arrays(
    calibration: Mapping[str, Mapping[str, Sequence[float]]] | None, sensors: Sequence[str]
) -> tuple[np.ndarray, np.ndarray]:
    """(n, 4) ref and bone quaternions for ``sensors`` (identity where absent)."""
    ref = np.tile(qt.IDENTITY, (len(sensors), 1))
    bone = ref.copy()
    if calibration:
        for k, name in enumerate(sensors):
            if name in calibration.get("ref", {}):
                ref[k] = np.asarray(calibration["ref"][name], dtype=np.float64)
            if name in calibration.get("bone", {}):
                bone[k] = np.asarray(calibration["bone"][name], dtype=np.float64)
    return qt.normalize(ref), qt.normalize(bone)


def imu_to_bone(quaternions: np.ndarray, ref: np.ndarray, bone: np.ndarray) -> np.ndarray:
    """R_bone = R_ref · R_imu · R_bone_calib⁻¹, vectorized; missing → NaN.

    ``quaternions`` (T, n, 4) raw IMU orientations, ``ref`` / ``bone`` (n, 4).  The raw
    quaternion is normalized first (files print 4–6 decimals).
    """
    q = np.asarray(quaternions, dtype=np.float64)
    missing = qt.is_missing(q)
    # p ↦ ref·p·bone⁻¹ is linear in p: one 4×4 matrix per sensor (16 multiply-adds over the
    # frames instead of two Hamilton products); the final normalization also normalizes the
    # printed quaternion (the map preserves norms).
    m = _left_matrix(np.asarray(ref, dtype=np.float64)) @ _right_matrix(
        qt.conjugate(np.asarray(bone, dtype=np.float64)))
    c = np.ascontiguousarray(np.moveaxis(q, -1, 0))  # components as rows: 3x faster below
    rows = [(m[..., i, 0] * c[0] + m[..., i, 1] * c[1]
             + m[..., i, 2] * c[2] + m[..., i, 3] * c[3]) for i in range(4)]
    del c
    # qt.normalize written out (its norm's sum, in its order: the same bits) without a
    # reduction over a last axis of four, which numpy does several times slower
    norm = np.sqrt(((rows[0] * rows[0] + rows[1] * rows[1]) + rows[2] * rows[2])
                   + rows[3] * rows[3])
    out = np.empty_like(q)
    with np.errstate(invalid="ignore", divide="ignore"):
        for i in range(4):
            out[..., i] = rows[i] / norm
    out[missing | (norm == 0.0)] = np.nan
    return out


def _left_matrix(p: np.ndarray) -> np.ndarray:
    """(..., 4, 4) L(p) with p·q = L(p) q (Hamilton product, scalar first)."""
    w, x, y, z = np.moveaxis(p, -1, 0)
    return np.stack([np.stack([w, -x, -y, -z], -1), np.stack([x, w, -z, y], -1),
                     np.stack([y, z, w, -x], -1), np.stack([z, -y, x, w], -1)], -2)


def _right_matrix(r: np.ndarray) -> np.ndarray:
    """(..., 4, 4) R(r) with q·r = R(r) q (Hamilton product, scalar first)."""
    w, x, y, z = np.moveaxis(r, -1, 0)
    return np.stack([np.stack([w, -x, -y, -z], -1), np.stack([x, w, z, -y], -1),
                     np.stack([y, -z, w, x], -1), np.stack([z, y, -x, w], -1)], -2)


def bone_to_imu(orientations: np.ndarray, ref: np.ndarray, bone: np.ndarray) -> np.ndarray:
    """R_imu = R_ref⁻¹ · R_bone · R_bone_calib, the inverse of :func:`imu_to_bone`."""
    q = np.asarray(orientations, dtype=np.float64)
    missing = qt.is_missing(q)
    out = qt.multiply(qt.multiply(qt.conjugate(ref), q), bone)
    out[missing] = np.nan
    return out


def _calibration_dict(quats: Mapping[str, np.ndarray]) -> dict[str, list[float]]:
    return {k: [float(x) for x in np.asarray(v, dtype=np.float64)] for k, v in quats.items()}


# ============================================================ capture rate sidecar
#: Suffix of the rate sidecar: ``X_Xsens.sensors`` → ``X_Xsens.sensors.fps``.
RATE_SUFFIX = ".fps"


def rate_path(sensors_path: str | os.PathLike[str]) -> Path:
    """The rate sidecar beside a ``.sensors`` file: its name plus :data:`RATE_SUFFIX`."""
    p = Path(sensors_path)
    return p.with_name(p.name + RATE_SUFFIX)


def read_rate(sensors_path: str | os.PathLike[str]) -> float:
    """Frames per second of a ``.sensors`` capture: its sidecar, else TotalCapture's 60.

    The ``.sensors`` format has no rate field (its header is ``<sensors> <frames>``), so a
    capture at another rate carries it in a one-line text file beside it,
    ``X_Xsens.sensors.fps``, holding one positive number (``100``).  No sidecar means 60 Hz.
    """
    path = rate_path(sensors_path)
    if not path.exists():
        return TOTALCAPTURE_FPS
    text = read_input_bytes(path).decode("ascii", "replace").strip()
    return checked_fps(text, path, line=1)


def checked_fps(value: str | float, where: str | os.PathLike[str] | None, line=None) -> float:
    """``value`` as a rate in frames per second; not a positive finite number is bad input."""
    try:
        fps = float(value)
    except ValueError:
        fps = float("nan")
    if not (np.isfinite(fps) and fps > 0):
        shown = value if isinstance(value, str) else f"{value:g}"
        raise InputError(where, f"frames per second must be a positive number, got {shown!r}",
                         line=line)
    return fps


def rate_bytes(fps: float) -> bytes:
    """The text of a rate sidecar: the shortest decimal that reads back as ``fps``."""
    return f"{float(fps)!r}\n".encode("ascii").replace(b".0\n", b"\n")


def read_capture(
    path: str | os.PathLike[str], skeleton: Skeleton | None = None, fps: float | None = None
) -> Motion:
    """Read a TotalCapture capture: the ``.sensors`` file and the two calibration files beside it.

    The rate is ``fps`` when given, else that of the rate sidecar (:func:`read_rate`), else 60.

    Returns
    -------
    Motion
        ``orientations`` (T, S, 4): R_bone = R_ref · R_imu · R_bone_calib⁻¹ per IMU, in the
        skeleton's segment order (NaN for missing samples and for segments without an IMU);
        ``fps`` as above; ``channels["acc"]`` (and ``"gyro"``, ``"mag"`` for AuxFields) (T, S, 3)
        per segment, untouched; ``meta["calibration"] = {"ref": {imu: wxyz}, "bone": {...}}``;
        ``meta["totalcapture"]`` holds what :func:`write_capture` needs to write the files back
        byte for byte (the original bytes, sensor order, the calibration as read).
    """
    skeleton = skeleton or totalcapture_skeleton()
    path = Path(path)
    data = read_input_bytes(path)
    sf, tok = _parse_sensors(path, data)
    fps = read_rate(path) if fps is None else checked_fps(fps, "--fps")
    ref_path, bone_path = calibration_paths(path)
    calib_text: dict[str, bytes] = {}
    calib: dict[str, dict[str, np.ndarray]] = {}
    for key, cpath in (("ref", ref_path), ("bone", bone_path)):
        if not cpath.is_file():
            raise InputError(cpath, f"calibration file not found (needed by {path.name})")
        calib_text[key] = read_input_bytes(cpath)
        calib[key], _ = _parse_calibration(cpath, calib_text[key])
        for name in sf.sensors:
            if name not in calib[key]:
                raise InputError(cpath, f"no calibration for sensor {name!r} of {path.name}")
    calibration = {"ref": _calibration_dict(calib["ref"]), "bone": _calibration_dict(calib["bone"])}
    ref, bone = _calibration_arrays(calibration, sf.sensors)

    n_frames, n_seg = sf.n_frames, len(skeleton)
    unmapped, sensor_k, segment_j = [], [], []
    for k, name in enumerate(sf.sensors):
        seg = skeleton.resolve(IMU_TO_SEGMENT[name], strict=False)
        if seg is None:
            unmapped.append(name)
        else:
            sensor_k.append(k)
            segment_j.append(skeleton.index(seg))
    # segments without an IMU are NaN; a sensor for every segment is one np.take per array
    # (an order of magnitude faster than a copy per segment or fancy indexing on both sides)
    order = np.empty(n_seg, dtype=np.int64)
    order[segment_j] = sensor_k
    every = sorted(segment_j) == list(range(n_seg))

    def blank(width: int) -> np.ndarray:
        shape = (n_frames, n_seg, width)
        return np.empty(shape) if every else np.full(shape, np.nan)

    def place(values: np.ndarray, out: np.ndarray) -> np.ndarray:
        """``values`` (frames, sensors, F) into ``out`` (frames, segments, F)."""
        if every:
            out[...] = np.take(values, order, axis=1)
        else:
            for k, j in zip(sensor_k, segment_j, strict=True):
                out[:, j] = values[:, k]
        return out

    orientations = blank(4)
    for a in range(0, n_frames, WRITE_FRAMES):  # calibrated a few thousand frames at a time,
        # so imu_to_bone's temporaries stay small beside the capture
        place(imu_to_bone(sf.quaternions[a : a + WRITE_FRAMES], ref, bone),
              orientations[a : a + WRITE_FRAMES])
    sf.quaternions = None  # calibrated: freed before the channels are copied (peak memory)
    kinds = {"acc": sf.acc, "gyro": sf.gyro, "mag": sf.mag} if sf.auxfields else {"acc": sf.acc}
    channels = {kind: np.take(values, order, axis=1) if every else place(values, blank(3))
                for kind, values in kinds.items()}
    meta = {
        "source": str(path),
        "format": "totalcapture",
        "calibration": calibration,
        "totalcapture": {
            "variant": "auxfields" if sf.auxfields else "plain",
            "sensors": list(sf.sensors),
            "source_text": data,
            "calibration_read": copy.deepcopy(calibration),
            "calibration_text": calib_text,
        },
    }
    if unmapped:
        meta["totalcapture"]["unmapped_sensors"] = unmapped
        meta["notes"] = [f"sensors without a segment in the skeleton kept only for writing: "
                         f"{', '.join(unmapped)}"]
    return Motion(orientations, fps=fps, skeleton=skeleton, channels=channels, meta=meta)


def _channel(motion: Motion, name: str) -> np.ndarray | None:
    ch = motion.channels.get(name)
    if ch is None:
        return None
    ch = np.asarray(ch, dtype=np.float64)
    if ch.shape != (motion.n_frames, len(motion.skeleton), 3):
        raise ValueError(
            f"channel {name!r} must have shape ({motion.n_frames}, {len(motion.skeleton)}, 3) "
            f"to be written to a .sensors file, got {ch.shape}"
        )
    return ch


def capture_bytes(
    motion: Motion, path: str | os.PathLike[str]
) -> dict[Path, bytes | Iterator[bytes | memoryview]]:
    """The files of :func:`write_capture` as ``{path: bytes}``, nothing written yet — except
    an edited ``.sensors`` file: its changed numbers are formatted, but the file is given as
    pieces made while it is written (:func:`~.text.splice_pieces`), so it is never held whole."""
    path = Path(path)
    tc = motion.meta.get("totalcapture") or {}
    skeleton = motion.skeleton
    seg_of = {}
    for imu in IMU_NAMES:
        seg = skeleton.resolve(IMU_TO_SEGMENT[imu], strict=False)
        if seg is not None:
            seg_of[imu] = skeleton.index(seg)
    source_text = tc.get("source_text")
    if isinstance(source_text, np.ndarray):  # came back through NPZ as uint8
        source_text = source_text.tobytes()
    elif source_text is not None and not isinstance(source_text, bytes):
        source_text = bytes(source_text)
    old = old_tok = None
    if source_text is not None:
        try:
            # parsed again (one compiled pass): no parse is carried from the read to here
            old, old_tok = _parse_sensors("<source>", source_text)
        except InputError:
            old = None
        if old is not None and old.n_frames != motion.n_frames:
            old = None  # frames were cut or added: the original text no longer applies
    if old is not None:
        sensors = old.sensors
    else:
        sensors = tuple(tc.get("sensors") or [imu for imu in IMU_NAMES if imu in seg_of])
        sensors = tuple(s for s in sensors if s in seg_of)
    calibration = motion.meta.get("calibration") or {}
    ref, bone = _calibration_arrays(calibration, sensors)
    aux = path.name.endswith("_AuxFields.sensors") or (
        "gyro" in motion.channels and "mag" in motion.channels
    )
    if old is not None and (old.auxfields or not aux):
        sf = old  # the source's parse becomes the new content in place: no second copy
    else:  # a new text: from scratch, or the source's values in the AuxFields layout
        n_frames, n = motion.n_frames, len(sensors)
        sf = SensorsFile(
            sensors=tuple(sensors),
            quaternions=np.full((n_frames, n, 4), np.nan) if old is None
            else old.quaternions.copy(),
            acc=np.zeros((n_frames, n, 3)) if old is None else old.acc.copy(),
            gyro=np.zeros((n_frames, n, 3)) if aux else None,
            mag=np.zeros((n_frames, n, 3)) if aux else None,
            frame_numbers=old.frame_numbers if old is not None else None,
        )
    chans = {name: _channel(motion, name) for name in ("acc", "gyro", "mag")}
    read_cal = None if old is None else (tc.get("calibration_read") or {})
    changed = _update_in_place(sf, motion, seg_of, ref, bone, chans, read_cal)
    out = {path: _rewritten(sf, changed, old_tok) if sf is old else sensors_bytes(sf)}
    ref_path, bone_path = calibration_paths(path)
    read_cal = tc.get("calibration_read")
    texts = tc.get("calibration_text") or {}
    for key, cpath in (("ref", ref_path), ("bone", bone_path)):
        quat_map = {s: (ref if key == "ref" else bone)[k] for k, s in enumerate(sensors)}
        # Calibrations of sensors not in the capture are kept too.
        for s, q in (calibration.get(key) or {}).items():
            quat_map.setdefault(s, qt.normalize(np.asarray(q, dtype=np.float64)))
        text = texts.get(key)
        if isinstance(text, np.ndarray):
            text = text.tobytes()
        if text is not None and read_cal is not None and _same_calibration(
            calibration.get(key), read_cal.get(key)
        ):
            out[cpath] = bytes(text)
        else:
            out[cpath] = calibration_bytes(quat_map, order=sensors)
    rate = rate_path(path)
    if motion.fps != TOTALCAPTURE_FPS or rate.exists():  # no stale rate left beside it
        out[rate] = rate_bytes(motion.fps)
    return out


def _update_in_place(
    sf: SensorsFile, motion: Motion, seg_of: Mapping[str, int], ref: np.ndarray,
    bone: np.ndarray, chans: Mapping[str, np.ndarray | None], read_cal: Mapping | None,
) -> np.ndarray:
    """Write ``motion``'s orientations (back to raw IMU quaternions with the calibration
    ``ref``, ``bone``) and channels into ``sf``, in place, and return which fields changed
    (T, n, F).

    ``read_cal``: the calibration the values in ``sf`` were read with, or ``None`` if they
    were not read (every quaternion is then computed).  A frame whose orientation is bitwise
    the one read, with that same calibration, keeps its raw quaternion, hence its text; a
    rewritten quaternion counts as changed whole.  One sensor at a time: no second (T, n, 4)
    array of the capture.
    """
    if read_cal is not None:
        old_ref, old_bone = _calibration_arrays(read_cal, sf.sensors)
    changed = np.zeros((sf.n_frames, len(sf.sensors), _sensor_line_width(sf) - 1), dtype=bool)
    for k, imu in enumerate(sf.sensors):
        if imu not in seg_of:
            continue  # kept from the original text
        j = seg_of[imu]
        new_q = motion.orientations[:, j]
        redo = np.arange(sf.n_frames)  # the frames whose raw quaternion is new
        if read_cal is not None and bool(np.all(same_bits(ref[k], old_ref[k]))
                                         and np.all(same_bits(bone[k], old_bone[k]))):
            same = same_bits(new_q, imu_to_bone(sf.quaternions[:, k], old_ref[k], old_bone[k]))
            redo = np.flatnonzero(~(same[:, 0] & same[:, 1] & same[:, 2] & same[:, 3]))
        if redo.size:
            raw = bone_to_imu(new_q[redo], ref[k], bone[k])
            kept = same_bits(raw, sf.quaternions[redo, k])
            changed[redo, k, :4] = ~(kept[:, 0] & kept[:, 1] & kept[:, 2] & kept[:, 3])[:, None]
            sf.quaternions[redo, k] = raw
        for name, at in (("acc", 4), ("gyro", 7), ("mag", 10)):
            target = getattr(sf, name)
            if chans[name] is not None and target is not None:
                changed[:, k, at : at + 3] = ~same_bits(chans[name][:, j], target[:, k])
                target[:, k] = chans[name][:, j]
    return changed


def _same_calibration(a, b) -> bool:
    if a is None or b is None or set(a) != set(b):
        return False
    return all(
        np.array_equal(np.asarray(a[k], dtype=np.float64), np.asarray(b[k], dtype=np.float64))
        for k in a
    )


def write_capture(motion: Motion, path: str | os.PathLike[str]) -> list[Path]:
    """Write ``motion`` as a TotalCapture capture: the ``.sensors`` file + its two calibrations.

    R_imu = R_ref⁻¹ · R_bone · R_bone_calib with the calibration of ``meta["calibration"]``
    (identity for IMUs it lacks).  Samples whose orientation, calibration and channels are
    bitwise those read are written with their original text (an unedited capture is reproduced
    byte for byte); changed numbers are written with six decimals (:func:`sensors_bytes`);
    missing samples as ``nan``.
    Channels ``acc`` / ``gyro`` / ``mag`` (T, S, 3) are written per IMU (zeros when absent);
    the AuxFields variant is written when the file name ends in ``_AuxFields.sensors`` or the
    motion has both ``gyro`` and ``mag``.  All three files are formatted before any is
    written, then each is written atomically.

    The rate goes to the sidecar ``<path>.fps`` (:func:`read_rate`) when it is not
    TotalCapture's 60 Hz, or when a sidecar is already there (so none is left stale).

    Returns
    -------
    The paths written: ``[sensors, calib_imu_ref, calib_imu_bone]``, then the sidecar if any.
    """
    return [atomic_write_bytes(p, data) for p, data in capture_bytes(motion, path).items()]
