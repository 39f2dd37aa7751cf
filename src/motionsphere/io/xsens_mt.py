"""Xsens MT Manager ``.txt`` exports (MTw, MTi, DOT): one file per sensor, a trial per prefix.

Format (as MT Manager writes it)::

    // Start Time: Unknown
    // Update Rate: 100.0Hz
    ...
    PacketCounter<TAB>SampleTimeFine<TAB>...<TAB>Acc_X<TAB>Acc_Y<TAB>Acc_Z<TAB>Mat[1][1]<TAB>...
    00472<TAB><TAB>...<TAB>0.102257<TAB>...

* ``//`` lines are comments; ``// Update Rate: <f>Hz`` is the sample rate.
* The first other line names the tab-separated columns; empty cells are fields not recorded.
* Orientation (sensor → Xsens world, world **Z up**) is ``Quat_q0 … Quat_q3`` (scalar first)
  or the nine ``Mat[r][c]`` (row r, column c of the rotation matrix, listed column by column).
* ``PacketCounter`` counts samples in 16 bits: it wraps to 0 after 65535 (about every 11
  minutes at 100 Hz).  The sensors of one trial share it, so it aligns the files; a lost
  packet is a missing frame (NaN), never interpolated.

A trial is the set of files ``<prefix>_<sensor id>.txt``; a mapping (:mod:`.imu_mapping`)
names the segment of each sensor.  :func:`read_trial` returns a :class:`~motionsphere.Motion`
of **sensor** orientations in our world (Y up, ``R = W · R_xsens`` with ``W`` = −90° about x,
the rotation OpenSense's set-up calls ``sensor_to_opensim_rotations = -pi/2 0 0``); it is not
yet in segment frames: :mod:`motionsphere.calibration` turns it into a capture.

Parsing: rows laid out as MT Manager writes them (tab-separated, ``\n``) are parsed on the
whole buffer, only the columns used (:func:`~.numbers.decimals_to_float`); any other layout
goes through numpy's tokenizer (:func:`numpy.loadtxt`), and a Python loop runs only on the
error path, to name the line and column of the first bad value.
"""

from __future__ import annotations

import io as _io
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import quaternion as qt
from ..errors import InputError
from ..motion import Motion
from ..skeleton import Skeleton, totalcapture_skeleton
from .imu_mapping import SensorMapping, sensor_key
from .numbers import decimals_to_float, plain_head, plain_rows
from .text import read_input_bytes, read_text_lines

__all__ = ["ZUP_TO_YUP", "COUNTER_MODULUS", "MTFile", "read_mt_file", "trial_files",
           "read_trial", "SENSOR_FRAMES"]

#: Rotation taking a Z-up world (Xsens, MVN) to ours (Y up): −90° about x (z → y, y → −z).
ZUP_TO_YUP = qt.from_axis_angle(np.array([1.0, 0.0, 0.0]), -np.pi / 2)

#: PacketCounter is a 16-bit counter.
COUNTER_MODULUS = 65536

#: ``meta["orientation_frames"]`` of a Motion whose orientations are raw sensor frames.
SENSOR_FRAMES = "sensor"

_RATE_RE = re.compile(r"//\s*Update Rate:\s*([0-9.eE+-]+)\s*Hz", re.IGNORECASE)
_QUAT = ("Quat_q0", "Quat_q1", "Quat_q2", "Quat_q3")
_MAT = tuple(f"Mat[{r}][{c}]" for c in (1, 2, 3) for r in (1, 2, 3))
_ACC = ("Acc_X", "Acc_Y", "Acc_Z")
_GYR = ("Gyr_X", "Gyr_Y", "Gyr_Z")
_MAG = ("Mag_X", "Mag_Y", "Mag_Z")


@dataclass
class MTFile:
    """One sensor's export.

    Attributes
    ----------
    path : the file.
    counter : (N,) PacketCounter as written (0–65535).
    quaternions : (N, 4) sensor → Xsens world (Z up), (w, x, y, z); NaN where not recorded.
    fps : the ``Update Rate``, or None when the file does not state it.
    channels : ``acc`` (m/s²), ``gyro`` (rad/s), ``mag`` (a.u.): (N, 3) in the sensor frame,
        those the file has.
    lines : (N,) 1-based line number of each sample (for messages).
    """

    path: Path
    counter: np.ndarray
    quaternions: np.ndarray
    fps: float | None
    channels: dict[str, np.ndarray]
    lines: np.ndarray


def _diagnose(path: Path, rows: list[str], first_line: int, names: list[str],
              cols: list[int]) -> np.ndarray:
    """Slow path: parse the used columns line by line; empty orientation cells are missing.

    Returns the (N, len(cols)) values, or raises InputError at the first bad field.
    """
    out = np.full((len(rows), len(cols)), np.nan)
    for k, row in enumerate(rows):
        cells = row.rstrip("\r\n").split("\t")
        line = first_line + k
        if len(cells) < max(cols) + 1:
            raise InputError(path, f"{len(cells)} columns, the header names {len(names)}",
                             line=line)
        for j, c in enumerate(cols):
            text = cells[c].strip()
            if not text and j > 0:
                continue  # a sample the sensor did not record: missing
            try:
                value = float(text)
            except ValueError:
                shown = text[:40] or "(empty)"
                raise InputError(path, f"not a number: {shown!r}", line=line,
                                 field=names[c]) from None
            if not np.isfinite(value) and j == 0:
                raise InputError(path, f"not a counter: {text!r}", line=line, field=names[c])
            out[k, j] = value
    return out


def _matrix_to_quaternion(m: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions of rotation matrices (N, 3, 3), Shepperd's method, vectorized.

    Each row takes the largest of ``4w², 4x², 4y², 4z²`` (from the trace and the diagonal) as
    its pivot, so no division is by a small number; the result is normalized, which absorbs
    the six-decimal rounding of exported matrices.  (scipy's orthogonalizing SVD costs ten
    times more and changes nothing for matrices this close to orthonormal.)
    """
    m00, m11, m22 = m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]
    cand = np.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22,
                     1 - m00 - m11 + m22], axis=1)
    k = np.argmax(cand, axis=1)
    r = np.sqrt(np.maximum(cand[np.arange(len(k)), k], 1e-300))  # 2|q_k|
    q = np.empty((m.shape[0], 4))
    a21, a12 = m[:, 2, 1], m[:, 1, 2]
    a02, a20 = m[:, 0, 2], m[:, 2, 0]
    a10, a01 = m[:, 1, 0], m[:, 0, 1]
    rows = [
        (r, (a21 - a12) / r, (a02 - a20) / r, (a10 - a01) / r),
        ((a21 - a12) / r, r, (a01 + a10) / r, (a02 + a20) / r),
        ((a02 - a20) / r, (a01 + a10) / r, r, (a12 + a21) / r),
        ((a10 - a01) / r, (a02 + a20) / r, (a12 + a21) / r, r),
    ]
    with np.errstate(divide="ignore", invalid="ignore"):
        for pivot, comps in enumerate(rows):
            sel = k == pivot
            q[sel] = np.stack([c[sel] for c in comps], axis=1)
    return qt.canonical(qt.normalize(q))


_WHAT = "an MT Manager .txt export"


def _header_read(lines: list[str]) -> bool:
    """The head of an export is read once a line that is neither a comment nor blank is."""
    last = lines[-1]
    return not last.lstrip().startswith("//") and bool(last.strip())


def _plain_values(data: bytes, body: int, n_columns: int, cols: list[int]) -> np.ndarray | None:
    """(N, len(cols)) values of the used columns of the rows from byte ``body``, when every
    row has ``n_columns`` tab-separated cells without blanks, as MT Manager writes them,
    and every used cell is a number or, outside the counter, empty (missing: NaN); parsed
    on the whole buffer.  Else ``None``: the line-by-line path decides and names any error.
    """
    spans = plain_rows(data, body, b"\t" * (n_columns - 1) + b"\n", limit=33)
    if spans is None:
        return None
    starts, ends = spans[0][:, cols], spans[1][:, cols]
    empty = ends == starts
    if empty[:, 0].any():
        return None
    values = np.full(starts.shape, np.nan)
    parsed = decimals_to_float(data, starts[~empty], ends[~empty])
    if parsed is None:
        return None
    values[~empty] = parsed
    return values if np.all(np.isfinite(values[:, 0])) else None


def _line_values(path: Path, rows: list[str], header_line: int, names: list[str],
                 cols: list[int]) -> np.ndarray:
    """(N, len(cols)) values of the used columns of the sample lines, any layout."""
    rows = list(rows)
    # Trailing blank lines are not samples; blank lines inside are (a lost line is an error).
    while rows and not rows[-1].strip():
        rows.pop()
    if not rows:
        raise InputError(path, "no samples after the header", line=header_line)
    try:
        values = np.loadtxt(_io.StringIO("".join(rows)), delimiter="\t", usecols=cols,
                            dtype=np.float64, ndmin=2, comments=None)
        if values.shape[0] != len(rows) or not np.all(np.isfinite(values[:, 0])):
            raise ValueError("row count")
    except ValueError:
        values = _diagnose(path, rows, header_line + 1, names, cols)
    return values


def read_mt_file(path: str | os.PathLike[str]) -> MTFile:
    """Read one MT Manager export (see the module docstring for the format).

    Raises
    ------
    InputError
        No header, no ``PacketCounter`` or orientation columns, a bad number (line and column
        named), a counter outside 0–65535 or repeated.
    """
    path = Path(path)
    data = read_input_bytes(path, _WHAT)
    head = plain_head(data, _header_read)
    if head is None:
        lines, body_at = read_text_lines(path, _WHAT), None
    else:
        lines, body_at = head
    fps = None
    k = 0
    while k < len(lines) and (lines[k].lstrip().startswith("//") or not lines[k].strip()):
        m = _RATE_RE.search(lines[k])
        if m:
            try:
                fps = float(m.group(1))
            except ValueError:
                fps = None
            if fps is None or not (np.isfinite(fps) and fps > 0):
                raise InputError(path, f"bad update rate {m.group(1)!r}", line=k + 1)
        k += 1
    if k >= len(lines):
        raise InputError(path, "no column header (expected 'PacketCounter<TAB>...')",
                         line=k)
    header_line = k + 1
    names = [c.strip() for c in lines[k].rstrip("\r\n").split("\t")]
    index = {n: i for i, n in enumerate(names)}
    if "PacketCounter" not in index:
        raise InputError(path, "no PacketCounter column", line=header_line)
    if all(n in index for n in _QUAT):
        orient = list(_QUAT)
    elif all(n in index for n in _MAT):
        orient = list(_MAT)
    else:
        raise InputError(path, "no orientation columns (Quat_q0..Quat_q3 or the nine "
                         "Mat[r][c]); export orientation as quaternion or matrix",
                         line=header_line)
    groups = [g for g in (_ACC, _GYR, _MAG) if all(n in index for n in g)]
    used = ["PacketCounter", *orient, *(n for g in groups for n in g)]
    cols = [index[n] for n in used]
    values = None if body_at is None else _plain_values(data, body_at, len(names), cols)
    if values is None:
        if body_at is not None:
            lines = read_text_lines(path, _WHAT)
        values = _line_values(path, lines[k + 1:], header_line, names, cols)
    n_rows = values.shape[0]
    line_numbers = np.arange(n_rows) + header_line + 1
    counter_f = values[:, 0]
    bad = (counter_f != np.round(counter_f)) | (counter_f < 0) | (counter_f >= COUNTER_MODULUS)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(path, f"PacketCounter must be an integer 0–65535, got {counter_f[i]:g}",
                         line=int(line_numbers[i]), field="PacketCounter")
    counter = counter_f.astype(np.int64)
    o = values[:, 1:1 + len(orient)]
    if orient == list(_QUAT):
        quats = o.copy()
    else:
        # Mat[r][c] listed column by column: column c is the image of the sensor's axis c.
        m = o.reshape(-1, 3, 3).transpose(0, 2, 1)
        ok = np.all(np.isfinite(m), axis=(1, 2))
        quats = np.full((n_rows, 4), np.nan)
        if ok.any():
            det = np.linalg.det(m[ok])
            orth = np.abs(det - 1.0) < 1e-2
            if not orth.all():
                i = int(np.flatnonzero(ok)[np.argmax(~orth)])
                raise InputError(path, f"Mat[r][c] is not a rotation (determinant "
                                 f"{np.linalg.det(m[i]):.4f})", line=int(line_numbers[i]))
            quats[ok] = _matrix_to_quaternion(m[ok])
    norms = np.linalg.norm(quats, axis=1)
    finite = np.isfinite(norms)
    off = finite & (np.abs(norms - 1.0) > 1e-2)
    if off.any():
        i = int(np.argmax(off))
        raise InputError(path, f"orientation quaternion has norm {norms[i]:.4f}, expected 1",
                         line=int(line_numbers[i]), field="Quat_q0")
    quats[finite] /= norms[finite, None]
    channels = {}
    start = 1 + len(orient)
    for name, g in zip(("acc", "gyro", "mag"), (_ACC, _GYR, _MAG), strict=True):
        if g in groups:
            channels[name] = values[:, start:start + 3].copy()
            start += 3
    return MTFile(path, counter, quats, fps, channels, line_numbers)


def trial_files(directory: str | os.PathLike[str], prefix: str | None = None) -> dict[str, Path]:
    """Sensor id → file of the trial ``prefix`` in ``directory`` (``<prefix>_<id>.txt``).

    Without a prefix, the directory must hold exactly one trial.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise InputError(directory, "not a directory")
    files = sorted(p for p in directory.glob("*.txt") if "_" in p.stem)
    trials: dict[str, dict[str, Path]] = {}
    for p in files:
        head, _, sid = p.stem.rpartition("_")
        trials.setdefault(head, {})[sid] = p
    if prefix is not None:
        if prefix not in trials:
            raise InputError(directory, f"no files named {prefix}_<sensor>.txt here")
        return trials[prefix]
    if len(trials) != 1:
        raise InputError(directory, f"holds {len(trials)} trials ({', '.join(trials) or 'none'}); "
                         "name one with a trial prefix")
    return next(iter(trials.values()))


def _align(files: list[MTFile]) -> tuple[np.ndarray, list[np.ndarray]]:
    """Unwrapped sample numbers common to all files, and each file's row per sample (−1 = lost).

    Counters are unwrapped per file (a step back means the 16-bit counter wrapped) and put on
    the first file's time line by the nearest wrap of their first value.  The frames kept are
    those between the latest first sample and the earliest last sample of all sensors, where
    every sensor was recording; a packet lost inside that span is a missing frame.
    """
    unwrapped = []
    ref = int(files[0].counter[0])
    for f in files:
        steps = np.diff(f.counter) % COUNTER_MODULUS
        if steps.size and np.any(steps == 0):
            i = int(np.argmax(steps == 0)) + 1
            raise InputError(f.path, f"PacketCounter {f.counter[i]} repeats the previous sample",
                             line=int(f.lines[i]), field="PacketCounter")
        if steps.size and np.any(steps > COUNTER_MODULUS // 2):
            i = int(np.argmax(steps > COUNTER_MODULUS // 2)) + 1
            raise InputError(f.path, f"PacketCounter goes back from {f.counter[i - 1]} to "
                             f"{f.counter[i]}", line=int(f.lines[i]), field="PacketCounter")
        first = ref + (int(f.counter[0]) - ref + COUNTER_MODULUS // 2) % COUNTER_MODULUS \
            - COUNTER_MODULUS // 2
        unwrapped.append(first + np.concatenate([[0], np.cumsum(steps)]))
    start = max(int(u[0]) for u in unwrapped)
    stop = min(int(u[-1]) for u in unwrapped)
    if stop < start:
        raise InputError(files[0].path.parent, "the sensors' recordings do not overlap in time "
                         "(PacketCounter ranges are disjoint)")
    samples = np.arange(start, stop + 1)
    rows = []
    for u in unwrapped:
        r = np.full(samples.size, -1, dtype=np.int64)
        inside = (u >= start) & (u <= stop)
        r[u[inside] - start] = np.flatnonzero(inside)
        rows.append(r)
    return samples, rows


def read_trial(
    source: str | os.PathLike[str],
    mapping: SensorMapping,
    *,
    prefix: str | None = None,
    skeleton: Skeleton | None = None,
    fps: float | None = None,
) -> Motion:
    """Read a trial of MT exports into a Motion of **sensor** orientations (world Y up).

    Parameters
    ----------
    source : the directory holding the files, or one of the trial's files.
    mapping : sensor id → segment; every mapped sensor must have a file.
    prefix : the trial prefix (default: the mapping's, else the only trial in the directory,
        or the prefix of the file named).
    skeleton : the full skeleton the segments belong to (default the built-in one); the
        Motion's skeleton is its subset of mapped segments.
    fps : override the files' ``Update Rate`` (needed when they do not state it).

    Returns
    -------
    Motion with ``meta["orientation_frames"] == "sensor"``, ``meta["sensors"]`` (segment →
    sensor id), channels ``acc``/``gyro``/``mag`` (T, S, 3) in the sensor frames, and
    ``meta["packet_counter"]`` (T,) the unwrapped sample numbers.
    """
    source = Path(source)
    skeleton = skeleton or totalcapture_skeleton()
    if source.is_file():
        head, _, _ = source.stem.rpartition("_")
        prefix = prefix or head
        directory = source.parent
    else:
        directory = source
    by_id = trial_files(directory, prefix or mapping.trial_prefix)
    found = {sensor_key(s): p for s, p in by_id.items()}
    order = [s for s in skeleton.names if s in mapping.sensors.values()]
    sensor_of = {seg: sid for sid, seg in mapping.sensors.items()}
    where = mapping.source or directory
    for seg in order:  # every file must be there before any is parsed
        sid = sensor_of[seg]
        if sensor_key(sid) not in found:
            raise InputError(where, f"no file for sensor {sid} ({seg}) in {directory}",
                             field=sid)
    try:
        sub = skeleton.subset(order)
    except ValueError as exc:
        raise InputError(where, f"cannot build a skeleton from the mapped segments: {exc}"
                         ) from None
    files = [read_mt_file(found[sensor_key(sensor_of[seg])]) for seg in order]
    rates = {f.fps for f in files}
    if fps is None:
        if None in rates:
            f = next(f for f in files if f.fps is None)
            raise InputError(f.path, "no '// Update Rate: <f>Hz' line; give the rate (--fps)")
        if len(rates) > 1:
            raise InputError(directory, f"the sensors state different rates: "
                             f"{', '.join(f'{r:g} Hz' for r in sorted(rates))}")
        fps = float(files[0].fps)
    samples, rows = _align(files)
    T, S = samples.size, len(files)
    orient = np.full((T, S, 4), np.nan)
    channels: dict[str, np.ndarray] = {}
    for name in ("acc", "gyro", "mag"):
        if all(name in f.channels for f in files):
            channels[name] = np.full((T, S, 3), np.nan)
    for j, (f, r) in enumerate(zip(files, rows, strict=True)):
        have = r >= 0
        q = qt.multiply(ZUP_TO_YUP, f.quaternions[r[have]])
        orient[have, j] = q
        for name, arr in channels.items():
            arr[have, j] = f.channels[name][r[have]]
    for j in range(S):  # sign continuity per sensor: averages and slerp need it
        ok = ~qt.is_missing(orient[:, j])
        if ok.any():
            orient[ok, j] = qt.make_continuous(orient[ok, j])
    return Motion(
        orient, fps=fps, skeleton=sub, channels=channels,
        meta={
            "source": str(directory),
            "format": "xsens_mt",
            "orientation_frames": SENSOR_FRAMES,
            "sensors": {seg: sensor_of[seg] for seg in order},
            "sensor_files": {seg: str(f.path) for seg, f in zip(order, files, strict=True)},
            "packet_counter": samples % COUNTER_MODULUS,
        },
    )
