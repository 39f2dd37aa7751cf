"""TotalCapture's Vicon ground truth: ``gt_skel_gbl_ori.txt`` and ``gt_skel_gbl_pos.txt``.

Format (Trumble et al., BMVC 2017): a header of the 21 Vicon joint names, then one line per
frame with a tab-separated group per joint: ``x y z w`` (orientation, scalar last) or ``x y z``
(position, **inches**, Y up).  Each segment of the skeleton takes the orientation and position
of its proximal joint (:data:`~.totalcapture.SEGMENT_TO_VICON`) and the position of its distal
one (:data:`~.totalcapture.SEGMENT_END_VICON`); the other joints are kept too.  Numbers are
written with six significant digits, as the dataset's; files in that layout are parsed on the
whole buffer by one compiled pass, any other by the general tokenizer.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .. import quaternion as qt
from ..errors import InputError
from ..motion import GroundTruth, Motion
from ..skeleton import Skeleton, totalcapture_skeleton
from . import _ctext
from .atomic import atomic_write_bytes
from .numbers import separators_below, token_decimals
from .text import (
    _BOM,
    TextTokens,
    check_quaternion_norms,
    join_cells,
    number_cells,
    read_input_bytes,
)
from .totalcapture import (
    EXTRA_VICON_JOINTS,
    INCH,
    MAX_CHANNEL,
    SEGMENT_END_VICON,
    SEGMENT_TO_VICON,
    TOTALCAPTURE_FPS,
    VICON_JOINTS,
    WRITE_FRAMES,
)

__all__ = ["ground_truth_bytes", "read_ground_truth", "write_ground_truth"]

GT_ORI = "gt_skel_gbl_ori.txt"
GT_POS = "gt_skel_gbl_pos.txt"

#: Nearest mapped ancestor of each extra joint (its orientation when none is stored).
_EXTRA_ORIENTATION_FROM: dict[str, str] = {
    "Spine": "Hips",
    "Spine1": "Hips",
    "Spine2": "Hips",
    "Neck": "Spine3",
    "RightShoulder": "Spine3",
    "LeftShoulder": "Spine3",
    "RightHand": "RightForeArm",
    "LeftHand": "LeftForeArm",
}


class _NotFast(Exception):
    """The fast path does not apply; the general parser decides (and names any error)."""


class _LazyTokens:
    """The tokens of a file, made only if an error message needs a line number."""

    def __init__(self, path: Path, data: bytes) -> None:
        self._args = (path, data)
        self._tok: TextTokens | None = None

    def _get(self) -> TextTokens:
        if self._tok is None:
            self._tok = TextTokens(*self._args)
        return self._tok

    def __len__(self) -> int:
        return len(self._get())

    def __getattr__(self, name: str):
        return getattr(self._get(), name)


def _wxyz_tokens(idx: np.ndarray | int) -> np.ndarray:
    """(..., 4) the numbers (w, x, y, z) of quaternions ``idx`` among an orientation file's
    numbers (frame-major, file joint order; each written ``x y z w``)."""
    return 4 * np.asarray(idx)[..., None] + np.array([3, 0, 1, 2])


def _parse_gt_fast(data: bytes, group: int) -> tuple[list[str], np.ndarray] | None:
    """The layout the dataset and :func:`write_ground_truth` write, parsed fast, or ``None``.

    That layout: the joint names on the first line, then one line per frame of numbers
    separated by one space or tab, ``\n`` line ends, every number a plain decimal.  One
    compiled pass (:func:`~._ctext.table`) checks the layout and parses the numbers with
    ``float()``'s bits; orientation files are checked against the printed precision here.
    Anything else, or any check failing, returns ``None``: the general
    tokenizer parses and names the error.
    """
    if not data or data.startswith(_BOM) or b"\r" in data:
        return None
    head_end = data.find(b"\n")
    if head_end < 0:
        return None
    names = [n.decode("ascii", "replace") for n in data[:head_end].split(b"\t")]
    if sorted(names) != sorted(VICON_JOINTS):
        return None
    per_line = len(names) * group
    # room for every line after the header: a final line end, or none
    out = np.empty((data.count(b"\n", head_end + 1) + 1, per_line))
    n_frames = _ctext.table(data, head_end + 1, per_line, b" \t", out)
    if n_frames <= 0:
        return None  # another layout, a token of another form, or no frame
    values = out[:n_frames].reshape(n_frames, len(names), group)
    if group == 4:
        q = qt.from_xyzw(values)

        def decimals_of(idx: np.ndarray) -> np.ndarray:
            # the tokens' spans, found only when a norm needs the printed precision
            seps = separators_below(data, 33, head_end + 1)
            if seps.size < values.size:
                seps = np.append(seps, np.array([len(data)], dtype=seps.dtype))
            starts = np.concatenate([np.array([head_end + 1], dtype=seps.dtype), seps[:-1] + 1])
            order = _wxyz_tokens(idx).ravel()
            return token_decimals(data, starts[order], seps[order]).reshape(-1, 4)

        def fail(*_args) -> None:
            raise _NotFast

        try:
            check_quaternion_norms(q, decimals_of, fail)
        except _NotFast:
            return None
    return names, values


def _parse_gt(path: Path, group: int) -> tuple[list[str], np.ndarray, TextTokens]:
    """Header names and (T, 21, group) values of a ``gt_skel_gbl_*.txt`` file."""
    data = read_input_bytes(path)
    fast = _parse_gt_fast(data, group)
    if fast is not None:
        return fast[0], fast[1], _LazyTokens(path, data)
    tok = TextTokens(path, data)
    if len(tok) == 0:
        raise InputError(path, "empty file", line=1)
    per_line = tok.tokens_per_line()
    lines = np.flatnonzero(per_line)
    n_header = int(per_line[lines[0]])
    names = [tok.text(i) for i in range(n_header)]
    unknown = [n for n in names if n not in VICON_JOINTS]
    if unknown or len(set(names)) != len(names) or n_header != len(VICON_JOINTS):
        detail = (
            f"unknown joint {unknown[0]!r}" if unknown
            else "duplicated joint name" if len(set(names)) != len(names)
            else f"{n_header} joint names, expected {len(VICON_JOINTS)}"
        )
        raise InputError(path, f"header must list the 21 Vicon joints: {detail}",
                         line=int(lines[0]) + 1)
    body = lines[1:]
    want = len(names) * group
    bad = np.flatnonzero(per_line[body] != want)
    if bad.size:
        ln = int(body[bad[0]])
        raise InputError(path, f"expected {want} numbers ({len(names)} joints × {group}), "
                         f"found {per_line[ln]}", line=ln + 1)
    values = tok.numbers(skip=np.arange(n_header), what="value")
    values = values.reshape(body.size, len(names), group)
    return names, values, tok


def _reorder(names: list[str], values: np.ndarray) -> np.ndarray:
    order = [names.index(j) for j in VICON_JOINTS]
    return values[:, order]


def read_ground_truth(
    directory: str | os.PathLike[str], skeleton: Skeleton | None = None
) -> GroundTruth:
    """Read TotalCapture's Vicon ground truth (``gt_skel_gbl_ori.txt`` + ``gt_skel_gbl_pos.txt``).

    Positions are converted from inches to metres (× :data:`INCH`).  Each segment gets the
    orientation and position of its proximal Vicon joint (:data:`SEGMENT_TO_VICON`); ``ends``
    the position of its distal joint where the Vicon skeleton has one
    (:data:`SEGMENT_END_VICON`, NaN otherwise); ``root_positions`` the Hips.  The unmapped
    joints go to ``extra_joints`` (positions) and, so nothing is lost, their orientations to
    ``motion.channels["extra_orientations"]`` (T, 8, 4) in the order of
    ``motion.meta["extra_orientation_joints"]``.
    """
    skeleton = skeleton or totalcapture_skeleton()
    directory = Path(directory)
    if not directory.is_dir():
        raise InputError(directory, "ground truth must be a directory holding "
                         f"{GT_ORI} and {GT_POS}")
    ori_path, pos_path = directory / GT_ORI, directory / GT_POS
    for p in (ori_path, pos_path):
        if not p.is_file():
            raise InputError(p, "ground-truth file not found")
    # The orientations are read, checked and normalized before the positions are read, and
    # each file's text is let go once its checks are done: the two texts and their arrays
    # are never all held at once (peak memory).
    ori_names, ori, ori_tok = _parse_gt(ori_path, 4)
    quats = qt.from_xyzw(ori)  # (T, 21, 4) in file joint order
    del ori
    if np.isinf(quats).any():
        frame = int(np.argmax(np.isinf(quats).any(axis=(1, 2))))
        raise InputError(ori_path, "infinite quaternion",
                         line=ori_tok.line(len(ori_names) + frame * len(ori_names) * 4))

    def qtok(idx: np.ndarray | int) -> np.ndarray:
        """The tokens (w, x, y, z) of quaternions ``idx`` (frame-major, file joint order)."""
        return len(ori_names) + _wxyz_tokens(idx)  # after the header's names

    def decimals_of(idx: np.ndarray) -> np.ndarray:
        return ori_tok.decimals(qtok(idx).ravel()).reshape(-1, 4)

    def raise_norm(k: int, norm: float, tol: float) -> None:
        raise InputError(
            ori_path,
            f"joint {ori_names[k % len(ori_names)]}: quaternion norm {norm:.9g} is off by more "
            f"than its printed precision explains (tolerance {tol:.2g})",
            line=ori_tok.line(int(qtok(k)[0])),
        )

    if not isinstance(ori_tok, _LazyTokens):  # the fast path has checked them already
        check_quaternion_norms(quats, decimals_of, raise_norm)
    ori_tok = None  # checked: its text is let go (the closures above are done with it)
    missing = qt.is_missing(quats)
    quats = qt.normalize(quats)
    quats[missing] = np.nan
    del missing
    pos_names, pos, pos_tok = _parse_gt(pos_path, 3)
    if quats.shape[0] != pos.shape[0]:
        raise InputError(pos_path, f"{pos.shape[0]} frames but {GT_ORI} has {quats.shape[0]}",
                         line=int(pos_tok.line_of[-1]) + 1 if len(pos_tok) else 1)
    with np.errstate(invalid="ignore"):
        huge = np.isinf(pos) | (np.abs(pos) > MAX_CHANNEL)
    if huge.any():
        k = int(np.argmax(huge.reshape(-1)))
        raise InputError(pos_path, "infinite or implausibly large position",
                         line=pos_tok.line(len(pos_names) + k))
    del pos_tok, huge
    quats = _reorder(ori_names, quats)
    pos = _reorder(pos_names, pos) * INCH
    j = {name: k for k, name in enumerate(VICON_JOINTS)}

    n_frames, n_seg = quats.shape[0], len(skeleton)
    orientations = np.full((n_frames, n_seg, 4), np.nan)
    joints = np.full((n_frames, n_seg, 3), np.nan)
    ends = np.full((n_frames, n_seg, 3), np.nan)
    for i, seg in enumerate(skeleton.names):
        vj = SEGMENT_TO_VICON.get(seg)
        if vj is not None:
            orientations[:, i] = quats[:, j[vj]]
            joints[:, i] = pos[:, j[vj]]
        ve = SEGMENT_END_VICON.get(seg)
        if ve is not None:
            ends[:, i] = pos[:, j[ve]]
    extra = {name: pos[:, j[name]].copy() for name in EXTRA_VICON_JOINTS}
    motion = Motion(
        orientations,
        fps=TOTALCAPTURE_FPS,
        skeleton=skeleton,
        root_positions=pos[:, j["Hips"]].copy(),
        channels={"extra_orientations": quats[:, [j[n] for n in EXTRA_VICON_JOINTS]].copy()},
        meta={
            "source": str(directory),
            "format": "totalcapture_truth",
            "extra_orientation_joints": list(EXTRA_VICON_JOINTS),
        },
    )
    return GroundTruth(motion=motion, joints=joints, ends=ends, extra_joints=extra)


def _truth_arrays(truth: GroundTruth) -> tuple[np.ndarray, np.ndarray]:
    """(T, 21, 4) orientations and (T, 21, 3) positions (metres) of the Vicon joints."""
    motion = truth.motion
    skel = motion.skeleton
    n_frames = motion.n_frames
    nan3 = np.full((n_frames, 3), np.nan)
    nan4 = np.full((n_frames, 4), np.nan)
    joints = np.asarray(truth.joints, dtype=np.float64)
    ends = np.asarray(truth.ends, dtype=np.float64)

    def seg_col(arr: np.ndarray, seg: str, default: np.ndarray) -> np.ndarray:
        name = skel.resolve(seg, strict=False)
        return default if name is None else arr[:, skel.index(name)]

    pos: dict[str, np.ndarray] = {}
    ori: dict[str, np.ndarray] = {}
    for seg, vj in SEGMENT_TO_VICON.items():
        pos[vj] = seg_col(joints, seg, nan3)
        ori[vj] = seg_col(motion.orientations, seg, nan4)
    if motion.root_positions is not None:
        pos["Hips"] = motion.root_positions
    extra = truth.extra_joints or {}
    derived = {
        "Spine": pos["Hips"] + 0.25 * (pos["Spine3"] - pos["Hips"]),
        "Spine1": pos["Hips"] + 0.50 * (pos["Spine3"] - pos["Hips"]),
        "Spine2": pos["Hips"] + 0.75 * (pos["Spine3"] - pos["Hips"]),
        "Neck": 0.5 * (pos["Spine3"] + pos["Head"]),
        "RightShoulder": 0.5 * (pos["Spine3"] + pos["RightArm"]),
        "LeftShoulder": 0.5 * (pos["Spine3"] + pos["LeftArm"]),
        "RightHand": seg_col(ends, "right_lower_arm", nan3),
        "LeftHand": seg_col(ends, "left_lower_arm", nan3),
    }
    stored_names = list(motion.meta.get("extra_orientation_joints") or [])
    stored = motion.channels.get("extra_orientations")
    for name in EXTRA_VICON_JOINTS:
        pos[name] = np.asarray(extra[name], dtype=np.float64) if name in extra else derived[name]
        if stored is not None and name in stored_names:
            ori[name] = np.asarray(stored)[:, stored_names.index(name)]
        else:
            ori[name] = ori[_EXTRA_ORIENTATION_FROM[name]]
    return (
        np.stack([ori[n] for n in VICON_JOINTS], axis=1),
        np.stack([pos[n] for n in VICON_JOINTS], axis=1),
    )


#: Significant digits of every number motionsphere writes to a ground-truth file.
TRUTH_SIGNIFICANT = 6


def _gt_text(values: np.ndarray) -> bytes:
    """Header of joint names, then per frame tab-separated groups of space-separated numbers,
    each with :data:`TRUTH_SIGNIFICANT` significant digits (the dataset's precision; no
    exponent), vectorised a block of frames at a time."""
    n_frames, n_joints, group = values.shape
    out = ["\t".join(VICON_JOINTS).encode("ascii") + b"\n"]
    for a in range(0, n_frames, WRITE_FRAMES):
        block = values[a : a + WRITE_FRAMES].reshape(-1, n_joints * group)
        cells = []
        for c in range(n_joints * group):
            prefix = b"" if c == 0 else (b"\t" if c % group == 0 else b" ")
            suffix = b"\n" if c == n_joints * group - 1 else b""
            cells.append(number_cells(block[:, c], significant=TRUTH_SIGNIFICANT,
                                      prefix=prefix, suffix=suffix))
        out.append(join_cells(cells))
    return b"".join(out)


def ground_truth_bytes(truth: GroundTruth) -> dict[str, bytes]:
    """``{file name: bytes}`` of the two TotalCapture ground-truth files of ``truth``."""
    ori, pos = _truth_arrays(truth)
    missing = qt.is_missing(ori)
    xyzw = qt.to_xyzw(ori)
    xyzw[missing] = np.nan
    return {GT_ORI: _gt_text(xyzw), GT_POS: _gt_text(pos / INCH)}


def write_ground_truth(truth: GroundTruth, directory: str | os.PathLike[str]) -> list[Path]:
    """Write ``gt_skel_gbl_ori.txt`` and ``gt_skel_gbl_pos.txt`` (inches) into ``directory``.

    Numbers have six significant digits, as the dataset's, and at most eight decimals: read
    back, each value is within 5·10⁻⁶ of itself relative or 5·10⁻⁹ absolute, so an
    orientation within 2·10⁻⁵ rad and a position within 5·10⁻⁶ of its distance from the
    origin (or 1.3·10⁻¹⁰ m).

    Mapped joints take the segments' orientations and proximal-joint positions (Hips: the root
    positions when present).  The other joints take ``extra_joints`` when present, otherwise
    positions derived from the mapped ones (Spine, Spine1, Spine2 evenly between Hips and
    Spine3; Neck midway Spine3 → Head; shoulders midway Spine3 → upper arm; hands = forearm
    ends) and the orientation stored on read or, failing that, that of the nearest mapped
    ancestor.  The directory is created if needed.
    """
    directory = Path(directory)
    files = ground_truth_bytes(truth)
    directory.mkdir(parents=True, exist_ok=True)
    return [atomic_write_bytes(directory / name, data) for name, data in files.items()]
