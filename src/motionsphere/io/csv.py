"""CSV: one row per frame, for spreadsheets and pandas.

Columns (a single header row, no comments)::

    frame,time,root_x,root_y,root_z,<segment>_w,<segment>_x,<segment>_y,<segment>_z,...

``frame`` is the 0-based frame index, ``time = frame / fps`` in seconds, ``root_*`` the root
(pelvis) joint position in metres (world, Y up), then the global orientation (w, x, y, z) of
every segment in skeleton order.  Floats are written with :func:`repr` (exact round trip);
a missing value (NaN quaternion, absent root) is an empty cell.  ``fps`` is recovered from the
``time`` column: the shortest decimal value that reproduces every ``frame / fps`` exactly, else
``(frames − 1) / time span``; a 0- or 1-frame file gets 60 fps (noted in ``meta``).

Only orientations and root positions are stored; use NPZ to keep channels and meta.
Errors name the line and the column: ``file.csv:12: field right_knee_w: non-numeric ...``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .. import quaternion as qt
from ..errors import InputError
from ..motion import Motion
from ..skeleton import Skeleton, totalcapture_skeleton
from .atomic import atomic_write_bytes
from .numbers import decimals_to_float, separators_below
from .text import (
    _BAD_TABLE,
    _BOM,
    _NUMBER_RE,
    check_quaternion_norms,
    format_floats,
    printed_decimals,
    read_input_bytes,
)

__all__ = ["columns", "read_csv", "write_csv"]

_FIXED = ("frame", "time", "root_x", "root_y", "root_z")
DEFAULT_FPS = 60.0
#: Cells beyond this magnitude are overflow garbage (metres, seconds, quaternion parts).
_MAX_VALUE = 1e9


def columns(skeleton: Skeleton) -> list[str]:
    """The header of a CSV file for ``skeleton``."""
    out = list(_FIXED)
    for name in skeleton.names:
        out += [f"{name}_{c}" for c in "wxyz"]
    return out


def csv_text(motion: Motion) -> str:
    """The CSV text of ``motion`` (see the module docstring for the columns)."""
    n_frames = motion.n_frames
    frames = np.arange(n_frames)
    root = (
        np.full((n_frames, 3), np.nan)
        if motion.root_positions is None
        else np.asarray(motion.root_positions, dtype=np.float64)
    )
    quats = np.asarray(motion.orientations, dtype=np.float64).copy()
    quats[qt.is_missing(quats)] = np.nan
    flat = quats.reshape(n_frames, 4 * len(motion.skeleton))
    values = np.concatenate([(frames / motion.fps)[:, None], root, flat], axis=1)
    cells = ["" if s == "nan" else s for s in format_floats(values)]
    width = values.shape[1]
    lines = [",".join(columns(motion.skeleton))]
    for t in range(n_frames):
        lines.append(f"{t}," + ",".join(cells[t * width : (t + 1) * width]))
    return "\n".join(lines) + "\n"


def write_csv(motion: Motion, path: str | os.PathLike[str]) -> list[Path]:
    """Write ``motion`` as CSV, atomically; returns ``[path]``."""
    return [atomic_write_bytes(path, csv_text(motion).encode("ascii"))]


def _recover_fps(frames: np.ndarray, times: np.ndarray) -> float | None:
    """The fps that reproduces ``times == frames / fps`` bitwise, preferring short decimals."""
    if frames.size < 2 or not np.all(np.isfinite(times)):
        return None
    last = frames[-1] - frames[0]
    span = times[-1] - times[0]
    if last <= 0 or span <= 0:
        return None
    estimate = last / span
    candidates = [float(f"{estimate:.{p}g}") for p in range(1, 18)]
    if frames[-1] > 0 and times[-1] > 0:
        candidates.append(frames[-1] / times[-1])
    for fps in candidates:
        if fps > 0 and np.array_equal(frames / fps, times):
            return fps
    return float(estimate)


def _segment_columns(path: Path, header: list[str], skeleton: Skeleton) -> dict[int, int]:
    """Column → segment index * 4 + component of the columns after the fixed ones."""
    if tuple(header[: len(_FIXED)]) != _FIXED:
        raise InputError(path, f"header must start with {','.join(_FIXED)}", line=1)
    seg_cols: dict[int, int] = {}
    for c, name in enumerate(header[len(_FIXED):], start=len(_FIXED)):
        base, _, comp = name.rpartition("_")
        seg = skeleton.resolve(base, strict=False) if base and comp in ("w", "x", "y", "z") \
            else None
        if seg is None:
            raise InputError(path, f"unknown column {name!r} (expected <segment>_w/x/y/z with "
                             "a segment of the skeleton)", line=1, field=name or f"#{c + 1}")
        key = skeleton.index(seg) * 4 + "wxyz".index(comp)
        if key in seg_cols.values():
            raise InputError(path, f"duplicated column {name!r}", line=1, field=name)
        seg_cols[c] = key
    return seg_cols


def _line_cells(path: Path, text: str, skeleton: Skeleton
                ) -> tuple[list[str], dict[int, int], np.ndarray, np.ndarray, np.ndarray]:
    """Any layout, line by line: header, segment columns, (T, width) values (NaN where a
    cell is empty), the empty mask and the cell strings; InputError at the first bad header,
    row or cell."""
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise InputError(path, "empty file", line=1)
    header = [c.strip() for c in lines[0].split(",")]
    seg_cols = _segment_columns(path, header, skeleton)
    width = len(header)
    rows = lines[1:]
    for r, line in enumerate(rows, start=2):
        n = line.count(",") + 1
        if n != width:
            raise InputError(path, f"expected {width} cells, found {n}", line=r)
    n_frames = len(rows)
    cells = np.array(",".join(rows).split(",") if rows else [], dtype=str).reshape(
        n_frames, width
    )
    cells = np.char.strip(cells)
    empty = cells == ""
    values = np.full((n_frames, width), np.nan)
    ok = ~empty
    try:
        if any("_" in row for row in rows):  # Python's float() accepts "1_0"; we do not
            raise ValueError("underscore")
        values[ok] = cells[ok].astype(np.float64)
    except ValueError:
        for (t, c) in zip(*np.nonzero(ok), strict=True):
            if _NUMBER_RE.fullmatch(cells[t, c].encode("ascii")) is None:
                raise InputError(path, f"non-numeric cell {cells[t, c][:40]!r}", line=t + 2,
                                 field=header[c]) from None
        raise InputError(path, "could not parse the cells as numbers") from None
    return header, seg_cols, values, empty, cells


def _fast_cells(data: bytes, body: int, width: int
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """The rows after the header (from byte ``body``) as (T, width) values (NaN where a cell
    is empty), the empty mask and every cell's byte span, parsed on the whole buffer; or
    ``None`` when the layout is not the plain one we write (no blanks, no CR, ``width``
    cells a row) or a cell is not a number: the line-by-line path then decides and names
    the line and field of any error."""
    if b"\r" in data or b" " in data or b"\t" in data:
        return None
    end = len(data)
    while end > body and data[end - 1] == 10:  # trailing line ends are not rows
        end -= 1
    if end <= body:
        return None
    arr = np.frombuffer(data, np.uint8)
    seps = separators_below(data, 45, body, end)  # ',' and '\n' (numbers are >= '-')
    seps = np.append(seps, np.array([end], dtype=seps.dtype))
    if seps.size % width:
        return None
    n_rows = seps.size // width
    kind = arr[seps[:-1]]
    newline = kind == 10
    if not (np.all(newline | (kind == 44)) and np.count_nonzero(newline) == n_rows - 1
            and np.all(newline[width - 1 :: width])):
        return None  # a separator other than ',' / '\n', or a row of another width
    starts = np.concatenate([np.array([body], dtype=seps.dtype), seps[:-1] + 1])
    empty = seps == starts
    if empty.any():
        values = np.full(seps.size, np.nan)
        parsed = decimals_to_float(data, starts[~empty], seps[~empty])
        if parsed is None:
            return None
        values[~empty] = parsed
    else:
        values = decimals_to_float(data, starts, seps)
        if values is None:
            return None
    return values.reshape(n_rows, width), empty.reshape(n_rows, width), starts, seps


def read_csv(path: str | os.PathLike[str], skeleton: Skeleton | None = None) -> Motion:
    """Read a CSV written by :func:`write_csv` (or by hand with the same columns).

    Segment columns are matched by name to ``skeleton`` (default: the TotalCapture skeleton);
    segments without columns are missing (NaN).  Unknown columns, wrong cell counts,
    non-numeric or infinite cells, non-integer frames and quaternions whose norm is off by more
    than their printed precision explains raise InputError naming the line and column.
    """
    skeleton = skeleton or totalcapture_skeleton()
    path = Path(path)
    data = read_input_bytes(path)
    offset = len(_BOM) if data.startswith(_BOM) else 0
    head_end = data.find(b"\n", offset)
    head = data[offset : len(data) if head_end < 0 else head_end]
    fast = None
    if head_end >= 0 and not _BAD_TABLE[np.frombuffer(head, np.uint8)].any():
        header = [c.strip() for c in head.decode("ascii").split(",")]
        if b"\r" not in head and tuple(header[: len(_FIXED)]) == _FIXED:
            # A body the fast path reads holds no binary byte (each is a separator it checks
            # or a digit of a number it parsed), so the scan for one is made only otherwise.
            fast = _fast_cells(data, head_end + 1, len(header))
    if fast is None:
        arr = np.frombuffer(data, dtype=np.uint8)
        bad = _BAD_TABLE[arr]
        bad[:offset] = False
        if bad.any():
            pos = int(np.argmax(bad))
            raise InputError(path, f"binary or non-ASCII data (byte 0x{arr[pos]:02x})",
                             line=data.count(b"\n", 0, pos) + 1)
    if fast is not None:
        seg_cols = _segment_columns(path, header, skeleton)
        values, empty, cell_starts, cell_ends = fast
        n_frames, width = values.shape

        def cell_text(t: int, c: int) -> bytes:
            i = t * width + c
            return data[cell_starts[i] : cell_ends[i]]
    else:
        header, seg_cols, values, empty, cells = _line_cells(
            path, data[offset:].decode("ascii"), skeleton)
        n_frames, width = values.shape

        def cell_text(t: int, c: int) -> str:
            return cells[t, c]
    with np.errstate(invalid="ignore"):
        huge = np.isinf(values) | (np.abs(values) > _MAX_VALUE)
    if huge.any():
        t, c = np.argwhere(huge)[0]
        raise InputError(path, "infinite or implausibly large value", line=int(t) + 2,
                         field=header[c])
    frames, times = values[:, 0], values[:, 1]
    if empty[:, :2].any():
        t, c = np.argwhere(empty[:, :2])[0]
        raise InputError(path, "empty cell", line=int(t) + 2, field=header[c])
    nonint = ~(frames == np.round(frames))
    if nonint.any():
        t = int(np.argmax(nonint))
        raise InputError(path, "frame must be an integer", line=t + 2, field="frame")

    orientations = np.full((n_frames, len(skeleton) * 4), np.nan)
    for c, key in seg_cols.items():
        orientations[:, key] = values[:, c]
    orientations = orientations.reshape(n_frames, len(skeleton), 4)
    col_of = {key: c for c, key in seg_cols.items()}
    tok_cols = np.array([[col_of.get(s * 4 + k, 0) for k in range(4)]
                         for s in range(len(skeleton))])

    def decimals_of(idx: np.ndarray) -> np.ndarray:
        t, s = np.divmod(idx, len(skeleton))
        return np.array([[printed_decimals(cell_text(ti, c)) for c in tok_cols[si]]
                         for ti, si in zip(t.tolist(), s.tolist(), strict=True)])

    def raise_norm(k: int, norm: float, tol: float) -> None:
        t, s = divmod(k, len(skeleton))
        raise InputError(path, f"quaternion norm {norm:.9g} is off by more than its printed "
                         f"precision explains (tolerance {tol:.2g})", line=t + 2,
                         field=header[tok_cols[s][0]])

    check_quaternion_norms(orientations, decimals_of, raise_norm)
    missing = qt.is_missing(orientations)
    orientations[missing] = np.nan
    # Renormalize only visibly rounded quaternions, so our own repr-exact files read back
    # bit for bit.
    with np.errstate(invalid="ignore"):
        rounded = np.abs(np.linalg.norm(orientations, axis=-1) - 1.0) > 1e-12
    orientations[rounded] = qt.normalize(orientations[rounded])
    root = values[:, 2:5]
    root_positions = None if (n_frames == 0 or empty[:, 2:5].all()) else root.copy()
    meta: dict = {"source": str(path), "format": "csv"}
    fps = _recover_fps(frames, times)
    if fps is None:
        fps = DEFAULT_FPS
        meta["notes"] = [f"fps could not be recovered from the time column; assumed {fps:g}"]
    return Motion(orientations, fps=fps, skeleton=skeleton, root_positions=root_positions,
                  meta=meta)
