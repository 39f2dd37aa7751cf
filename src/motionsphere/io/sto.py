"""OpenSim storage files of IMU orientations (``DataType=Quaternion``), read and written.

Format (as OpenSense writes it)::

    DataRate=100.000000
    DataType=Quaternion
    version=3
    OpenSimVersion=4.1
    endheader
    time<TAB>pelvis_imu<TAB>torso_imu ...
    0<TAB>0.51,0.46,-0.67,0.29<TAB>...

Header lines up to ``endheader``; then the column labels; then one row per sample: the time in
seconds and one cell ``w,x,y,z`` (scalar first) per sensor.  The rate is taken from the time
column (it must step uniformly); ``DataRate`` only serves a one-row table.

Frames: the cells are **sensor** orientations in the IMU world.  OpenSense's shipped set-up
expects that world to be Xsens's (Z up) and turns it into OpenSim's (Y up) itself
(``sensor_to_opensim_rotations = -pi/2 0 0``), so by default the reader applies the same
rotation, ``R = W · R_sto`` (:data:`~.xsens_mt.ZUP_TO_YUP`), and the writer its inverse;
``world="y-up"`` reads and writes tables already in a Y-up world unrotated.  Reading gives a
Motion of sensor orientations (:mod:`motionsphere.calibration` turns it into segment frames);
writing a calibrated capture writes its sensors, ``R_sensor = R_segment · C_s`` with the
calibration ``C_s`` it carries (identity for a capture without one), labelled with OpenSense's
frame names (``pelvis_imu``, ``femur_r_imu`` …), so an edited capture goes back into OpenSense.

Parsing is one ``np.fromstring`` over the body (commas blanked); a Python loop runs only on
the error path, to name the line and column of the first bad cell.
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
from .imu_mapping import SEGMENT_TO_OPENSENSE, SensorMapping, segment_of
from .numbers import decimals_to_float, plain_head, plain_rows
from .text import read_input_bytes, read_text_lines
from .xsens_mt import SENSOR_FRAMES, ZUP_TO_YUP

__all__ = ["WORLDS", "read_sto", "write_sto", "sto_bytes"]

#: IMU worlds a table may be in, and the rotation from each to ours (Y up).
WORLDS = {"z-up": ZUP_TO_YUP, "y-up": qt.IDENTITY}

#: Relative jitter allowed in the time column's step (times are printed with few decimals).
TIME_JITTER = 0.05


def _diagnose(path: Path, lines: list[str], first: int, labels: list[str]) -> None:
    """Find and raise the first malformed cell (slow path, errors only)."""
    for k, row in enumerate(lines):
        line = first + k
        cells = row.rstrip("\r\n").split("\t")
        if len(cells) != len(labels):
            raise InputError(path, f"{len(cells)} cells, the header has {len(labels)} columns",
                             line=line)
        for label, cell in zip(labels, cells, strict=True):
            parts = cell.split(",")
            want = 1 if label == labels[0] else 4
            if len(parts) != want:
                raise InputError(path, f"expected {want} comma-separated number(s), got "
                                 f"{cell[:40]!r}", line=line, field=label)
            for p in parts:
                try:
                    float(p)
                except ValueError:
                    raise InputError(path, f"not a number: {p.strip()[:40]!r}", line=line,
                                     field=label) from None
    raise InputError(path, "could not parse the table's numbers")


def _labels_read(lines: list[str]) -> bool:
    """The head of a table is read once the first non-blank line after ``endheader`` is."""
    seen_end = False
    for ln in lines:
        if seen_end and ln.strip():
            return True
        seen_end = seen_end or ln.strip().lower() == "endheader"
    return False


def _plain_values(data: bytes, body: int, n_sensors: int) -> np.ndarray | None:
    """(rows, 1 + 4·sensors) values of the rows from byte ``body``, when every row is laid
    out as OpenSense writes it (``time<TAB>w,x,y,z<TAB>…``, ``\n``, no empty cell) and every
    cell is a number, parsed on the whole buffer; else ``None``."""
    spans = plain_rows(data, body, b"\t" + b",,,\t" * (n_sensors - 1) + b",,,\n")
    if spans is None:
        return None
    starts, ends = spans
    if np.any(ends == starts):
        return None
    values = decimals_to_float(data, starts.ravel(), ends.ravel())
    return None if values is None else values.reshape(starts.shape)


def _line_values(path: Path, body: list[str], label_line: int, labels: list[str]) -> np.ndarray:
    """(rows, columns) values of the body lines, any layout; InputError naming the line and
    column of the first malformed row or cell."""
    while body and not body[-1].strip():
        body.pop()
    if not body:
        raise InputError(path, "no rows after the column labels", line=label_line)
    width = len(labels)
    n_sensors = width - 1
    raw = "".join(body).encode("utf-8", errors="replace")
    arr = np.frombuffer(raw, dtype=np.uint8)
    # Separators per line, counted with numpy: every row needs one tab per column and three
    # commas per cell; a row with too many cells next to one with too few would otherwise
    # pass the total count.
    ends = np.flatnonzero(arr == 10)
    if ends.size == 0 or ends[-1] != arr.size - 1:
        ends = np.append(ends, arr.size)
    tabs = np.concatenate([[0], np.cumsum(arr == 9)])[ends]
    commas = np.concatenate([[0], np.cumsum(arr == 44)])[ends]
    tabs, commas = np.diff(tabs, prepend=0), np.diff(commas, prepend=0)
    bad_row = (tabs != n_sensors) | (commas != 3 * n_sensors)
    if bad_row.any():
        i = int(np.argmax(bad_row))
        _diagnose(path, body[i:], label_line + 1 + i, labels)
    try:
        values = np.fromstring(raw.replace(b",", b" "), dtype=np.float64, sep=" ")
    except ValueError:
        values = None
    if values is None or values.size != len(body) * width:
        _diagnose(path, body, label_line + 1, labels)
    values = values.reshape(len(body), width)
    return values


def read_sto(
    path: str | os.PathLike[str],
    *,
    mapping: SensorMapping | None = None,
    skeleton: Skeleton | None = None,
    world: str = "z-up",
) -> Motion:
    """Read a ``DataType=Quaternion`` ``.sto`` into a Motion of sensor orientations (Y up).

    Parameters
    ----------
    mapping : column label → segment, for labels that are neither OpenSense frame names nor
        segment names (default: labels are translated by :func:`.imu_mapping.segment_of`).
    skeleton : the full skeleton (default the built-in one); the Motion gets its subset.
    world : ``"z-up"`` (Xsens, OpenSense's shipped set-up) or ``"y-up"``.

    Returns
    -------
    Motion with ``meta["orientation_frames"] == "sensor"``, ``meta["sensors"]`` (segment →
    column label), ``meta["time"]`` (T,) the time column.
    """
    path = Path(path)
    skeleton = skeleton or totalcapture_skeleton()
    if world not in WORLDS:
        raise InputError(None, f"world must be one of {', '.join(WORLDS)}, got {world!r}")
    data = read_input_bytes(path, "an OpenSim .sto text file")
    head = plain_head(data, _labels_read)
    if head is None:
        lines, body_at = read_text_lines(path, "an OpenSim .sto text file"), None
    else:
        lines, body_at = head
    end = next((i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader"), None)
    if end is None:
        raise InputError(path, "no 'endheader' line (expected an OpenSim storage file)")
    header = {}
    for ln in lines[:end]:
        key, sep, value = ln.strip().partition("=")
        if sep:
            header[key.strip().lower()] = value.strip()
    kind = header.get("datatype")
    if kind is not None and kind.lower() != "quaternion":
        raise InputError(path, f"DataType={kind}; only quaternion tables hold orientations",
                         line=next(i for i, ln in enumerate(lines)
                                   if ln.lower().startswith("datatype")) + 1)
    k = end + 1
    while k < len(lines) and not lines[k].strip():
        k += 1
    if k >= len(lines):
        raise InputError(path, "no column labels after endheader", line=end + 1)
    label_line = k + 1
    labels = [c.strip() for c in lines[k].rstrip("\r\n").split("\t")]
    if labels[0].lower() != "time":
        raise InputError(path, f"first column must be 'time', got {labels[0]!r}",
                         line=label_line)
    segments = []
    for label in labels[1:]:
        seg = mapping.segment_for(label) if mapping is not None else None
        seg = seg or segment_of(label, skeleton)
        if seg is None:
            raise InputError(path, f"unknown sensor {label!r} (not an OpenSense frame name or a "
                             "segment; give a mapping)", line=label_line, field=label)
        if seg in segments:
            raise InputError(path, f"two columns for segment {seg!r}", line=label_line,
                             field=label)
        segments.append(seg)
    if not segments:
        raise InputError(path, "no sensor columns", line=label_line)
    values = None if body_at is None else _plain_values(data, body_at, len(segments))
    if values is None:
        if body_at is not None:
            lines = read_text_lines(path, "an OpenSim .sto text file")
        values = _line_values(path, lines[k + 1:], label_line, labels)
    n_rows = values.shape[0]
    time = values[:, 0]
    first_row = label_line + 1
    if not np.all(np.isfinite(time)):
        i = int(np.argmax(~np.isfinite(time)))
        raise InputError(path, "time is not finite", line=first_row + i, field="time")
    if time.size >= 2:
        steps = np.diff(time)
        step = float(np.median(steps))
        if not step > 0:
            raise InputError(path, "time does not increase", line=first_row + 1, field="time")
        off = np.abs(steps - step) > TIME_JITTER * step
        if off.any():
            i = int(np.argmax(off)) + 1
            raise InputError(path, f"time steps by {steps[i - 1]:g} s here, elsewhere by "
                             f"{step:g} s (rows must be evenly sampled)", line=first_row + i,
                             field="time")
        fps = 1.0 / step
        # 0.01 s steps printed with rounding give 99.99… Hz: snap to a rate within 1e-6.
        if abs(fps - round(fps)) < 1e-6 * fps:
            fps = float(round(fps))
    else:
        try:
            fps = float(header.get("datarate", "nan"))
        except ValueError:
            fps = float("nan")
        if not (np.isfinite(fps) and fps > 0):
            raise InputError(path, "one row and no DataRate: the rate is unknown")
    q = values[:, 1:].reshape(n_rows, len(segments), 4)
    norms = np.linalg.norm(q, axis=-1)
    finite = np.isfinite(norms)
    off = finite & (np.abs(norms - 1.0) > 1e-3)
    if off.any():
        r, c = np.argwhere(off)[0]
        raise InputError(path, f"quaternion norm {norms[r, c]:.4f}, expected 1",
                         line=first_row + int(r), field=labels[1 + int(c)])
    q = np.where(finite[..., None], q / np.where(finite, norms, 1.0)[..., None], np.nan)
    q = qt.multiply(WORLDS[world], q)
    order = [s for s in skeleton.names if s in segments]
    try:
        sub = skeleton.subset(order)
    except ValueError as exc:
        raise InputError(path, f"cannot build a skeleton from the columns: {exc}") from None
    cols = [segments.index(s) for s in order]
    orient = q[:, cols]
    for j in range(orient.shape[1]):
        ok = ~qt.is_missing(orient[:, j])
        if ok.any():
            orient[ok, j] = qt.make_continuous(orient[ok, j])
    return Motion(orient, fps=fps, skeleton=sub, meta={
        "source": str(path),
        "format": "sto",
        "orientation_frames": SENSOR_FRAMES,
        "sensors": {s: labels[1 + segments.index(s)] for s in order},
        "time": time,
        "sto_world": world,
    })


def sto_bytes(motion: Motion, *, world: str = "z-up") -> bytes:
    """The text of :func:`write_sto` (nothing written)."""
    if world not in WORLDS:
        raise ValueError(f"world must be one of {', '.join(WORLDS)}, got {world!r}")
    names = motion.skeleton.names
    q = np.asarray(motion.orientations, dtype=np.float64)
    if motion.meta.get("orientation_frames") != SENSOR_FRAMES:
        cal = (motion.meta.get("imu_calibration") or {}).get("sensor_to_segment") or {}
        c = np.array([cal.get(n, qt.IDENTITY) for n in names], dtype=np.float64)
        q = qt.multiply(q, c[None])  # R_sensor = R_segment · C_s
    q = qt.multiply(qt.conjugate(WORLDS[world]), q)
    # A table read from an .sto keeps its labels; anything else gets OpenSense's frame names.
    own = (motion.meta.get("sensors") or {}) if motion.meta.get("format") == "sto" else {}
    labels = [own.get(n) or SEGMENT_TO_OPENSENSE.get(n, n) for n in names]
    time = np.asarray(motion.meta.get("time", []), dtype=np.float64)
    if time.shape != (motion.n_frames,):
        time = np.arange(motion.n_frames) / motion.fps
    cells = np.char.mod("%.16g", q).astype(object)  # (T, S, 4)
    cells = cells[..., 0] + "," + cells[..., 1] + "," + cells[..., 2] + "," + cells[..., 3]
    times = np.char.mod("%.10g", time).astype(object)
    rows = times
    for j in range(len(names)):
        rows = rows + "\t" + cells[:, j]
    head = (f"DataRate={motion.fps:.6f}\nDataType=Quaternion\nversion=3\n"
            f"OpenSimVersion=4.1\nendheader\n" + "\t".join(["time", *labels]) + "\n")
    body = "\n".join(rows.tolist()) + "\n"
    return (head + body).encode("ascii")


def write_sto(motion: Motion, path: str | os.PathLike[str], *, world: str = "z-up"
              ) -> list[Path]:
    """Write ``motion``'s sensors as an OpenSense quaternion table (atomically).

    Missing samples are written as ``nan,nan,nan,nan``.  Returns ``[path]``.
    """
    return [atomic_write_bytes(path, sto_bytes(motion, world=world))]
