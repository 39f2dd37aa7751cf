"""Wire formats of the real-time stream: one frame per UDP datagram (docs/stream.md).

Two encodings, told apart by the first four bytes:

* **JSON** (UTF-8, one object).  In::

      {"frame": n, "time": s, "sensors": {"Pelvis": [w, x, y, z], ...}}

  Sensor names are TotalCapture IMU names (``Pelvis``, ``L_LowLeg``, …) or segment names
  (``pelvis``, ``left_lower_leg``, ``b9``, …).  A sensor that is absent, ``null`` or NaN is
  missing for that frame.  Out::

      {"frame": n, "time": s, "segments": {"pelvis": [w, x, y, z], ...},
       "pelvis_position": [x, y, z], "feet": {"left": {"heel": [x, y, z], "toe": [...]}, ...},
       "support": "left" | "right" | "none"}

  Missing values are ``null`` (JSON has no NaN).

* **Binary**, little-endian, starting with the magic ``b"MSPH"``.  Header (20 bytes,
  ``struct`` format ``<4sBBBBId``): magic, version (1), flags (bit 0: float64 values, else
  float32; bit 1: an output frame), sensor count ``K`` (u8), reserved (0), frame number (u32),
  time (f64, seconds).  Then ``K`` records of one id byte (the segment's index in the
  skeleton order, :data:`SEGMENT_IDS`) and ``w x y z`` as 4 float32 (17 bytes) or 4 float64
  (33 bytes); a NaN record or an absent id is a missing sample.  An output frame has every
  segment and then a fixed trailer (169 bytes): support (u8: 0 none, 1 left, 2 right) and
  21 float64 — pelvis position, left heel, toe, ankle, right heel, toe, ankle (metres, NaN
  when unknown).

Decoding never raises for bad bytes: :func:`decode` returns a :class:`Frame` or a
:class:`Rejected` with one of the reasons of :data:`DROP_REASONS`.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

MAGIC = b"MSPH"
VERSION = 1
FLAG_FLOAT64 = 0x01
FLAG_OUTPUT = 0x02
HEADER = struct.Struct("<4sBBBBId")
TRAILER = struct.Struct("<B21d")
SUPPORT_CODES = {"none": 0, "left": 1, "right": 2}
SUPPORT_NAMES = {v: k for k, v in SUPPORT_CODES.items()}
#: Contact points carried by the binary trailer, in order (side, contact).
TRAILER_POINTS = (("left", "heel"), ("left", "toe"), ("left", "ankle"),
                  ("right", "heel"), ("right", "toe"), ("right", "ankle"))

#: Binary sensor ids: the segment order of ``totalcapture_skeleton()`` (the stream's skeleton
#: order in general).
SEGMENT_IDS: tuple[str, ...] = (
    "pelvis", "chest", "right_upper_arm", "right_lower_arm", "left_upper_arm",
    "left_lower_arm", "right_upper_leg", "right_lower_leg", "left_upper_leg",
    "left_lower_leg", "head", "right_foot", "left_foot",
)

#: Why a datagram was dropped (the keys of the ``dropped`` counters).
DROP_REASONS = (
    "malformed", "truncated", "oversized", "unsupported_version", "out_of_order", "duplicate",
)

#: Largest frame number accepted (JSON): 2⁵³, where floats stop being exact integers.
MAX_FRAME = 2**53

_NAN4 = (math.nan, math.nan, math.nan, math.nan)
_REC32 = struct.Struct("<B4f")
_REC64 = struct.Struct("<B4d")


@dataclass(slots=True)
class Frame:
    """A decoded input frame.

    ``sensors`` maps a sensor name (JSON) or a segment id (binary, int) to ``(w, x, y, z)``
    floats (NaN for a sample sent as missing).  ``float64`` is the precision to answer with.
    """

    frame: int
    time: float
    sensors: dict[str | int, tuple[float, float, float, float]]
    binary: bool
    float64: bool = True


@dataclass(slots=True)
class Rejected:
    """A datagram that is not a frame, and why (one of :data:`DROP_REASONS`)."""

    reason: str
    detail: str = ""


def _quat(value: object) -> tuple[float, float, float, float] | None:
    """A JSON sensor value as 4 floats; ``None`` if it is not one (malformed)."""
    if value is None:
        return _NAN4
    if not isinstance(value, list) or len(value) != 4:
        return None
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return None
        f = float(v)
        if math.isinf(f):
            return None
        out.append(f)
    return (out[0], out[1], out[2], out[3])


def decode(data: bytes | bytearray | memoryview) -> Frame | Rejected:
    """Decode one datagram (JSON or binary by its magic); never raises on bad bytes."""
    data = bytes(data)
    if data[:4] == MAGIC:
        return _decode_binary(data)
    if len(data) < HEADER.size and MAGIC.startswith(data[:4]) and data:
        return Rejected("truncated", "shorter than the binary header")
    return _decode_json(data)


def _decode_json(data: bytes) -> Frame | Rejected:
    try:
        obj = json.loads(data)
    except (ValueError, RecursionError, MemoryError) as exc:  # UnicodeDecodeError ⊂ ValueError
        return Rejected("malformed", f"not JSON: {type(exc).__name__}")
    if not isinstance(obj, dict):
        return Rejected("malformed", "not a JSON object")
    frame = obj.get("frame")
    if isinstance(frame, bool) or not isinstance(frame, int) or not 0 <= frame < MAX_FRAME:
        return Rejected("malformed", "'frame' must be an integer >= 0")
    t = obj.get("time", math.nan)
    if isinstance(t, bool) or not isinstance(t, (int, float)) or math.isinf(t):
        return Rejected("malformed", "'time' must be a number")
    sensors = obj.get("sensors")
    if not isinstance(sensors, dict):
        return Rejected("malformed", "'sensors' must be an object")
    out: dict[str | int, tuple[float, float, float, float]] = {}
    for name, value in sensors.items():
        q = _quat(value)
        if q is None:
            return Rejected("malformed", "a sensor value must be [w, x, y, z] or null")
        out[name] = q
    return Frame(frame, float(t), out, binary=False, float64=True)


def _decode_binary(data: bytes) -> Frame | Rejected:
    if len(data) < HEADER.size:
        return Rejected("truncated", "shorter than the binary header")
    _magic, version, flags, count, _reserved, frame, t = HEADER.unpack_from(data)
    if version != VERSION:
        return Rejected("unsupported_version", f"version {version}")
    if flags & FLAG_OUTPUT:
        return Rejected("malformed", "an output frame was sent to the input")
    if flags & ~(FLAG_FLOAT64 | FLAG_OUTPUT):
        return Rejected("malformed", f"unknown flags {flags:#x}")
    rec = _REC64 if flags & FLAG_FLOAT64 else _REC32
    need = HEADER.size + count * rec.size
    if len(data) < need:
        return Rejected("truncated", f"{len(data)} of {need} bytes")
    if len(data) > need:
        return Rejected("malformed", f"{len(data) - need} trailing bytes")
    if math.isinf(t):
        return Rejected("malformed", "time is infinite")
    out: dict[str | int, tuple[float, float, float, float]] = {}
    for sid, w, x, y, z in rec.iter_unpack(data[HEADER.size:]):
        if sid in out:
            return Rejected("malformed", f"sensor id {sid} twice")
        if math.isinf(w) or math.isinf(x) or math.isinf(y) or math.isinf(z):
            return Rejected("malformed", "infinite quaternion component")
        out[sid] = (w, x, y, z)
    return Frame(frame, t, out, binary=True, float64=bool(flags & FLAG_FLOAT64))


# --------------------------------------------------------------------------- encoding
def _list_or_none(q: Sequence[float]) -> list[float] | None:
    return None if q[0] != q[0] or q[1] != q[1] or q[2] != q[2] or q[3] != q[3] else list(q)


def _vec_or_none(v: Sequence[float] | None) -> list[float] | None:
    if v is None or v[0] != v[0]:
        return None
    return [float(v[0]), float(v[1]), float(v[2])]


def encode_input_json(
    frame: int, time: float, sensors: Mapping[str, Sequence[float]]
) -> bytes:
    """An input datagram in JSON; NaN samples are left out (missing)."""
    body = {}
    for name, q in sensors.items():
        v = _list_or_none(q)
        if v is not None:
            body[name] = v
    return json.dumps({"frame": int(frame), "time": float(time), "sensors": body},
                      separators=(",", ":")).encode()


def encode_input_binary(
    frame: int, time: float, sensors: Mapping[int, Sequence[float]], *, float64: bool = True
) -> bytes:
    """An input datagram in binary; ``sensors`` maps segment id → (w, x, y, z)."""
    rec = _REC64 if float64 else _REC32
    parts = [HEADER.pack(MAGIC, VERSION, FLAG_FLOAT64 if float64 else 0, len(sensors), 0,
                         int(frame) & 0xFFFFFFFF, float(time))]
    for sid, q in sensors.items():
        parts.append(rec.pack(sid, q[0], q[1], q[2], q[3]))
    return b"".join(parts)


def encode_output_json(
    frame: int,
    time: float,
    names: Sequence[str],
    quats: Sequence[Sequence[float]],
    pelvis_position: Sequence[float] | None,
    feet: Mapping[str, Mapping[str, Sequence[float]]],
    support: str,
) -> bytes:
    """An output datagram in JSON (missing values as ``null``)."""
    obj = {
        "frame": frame,
        "time": None if time != time else time,
        "segments": {n: _list_or_none(q) for n, q in zip(names, quats, strict=True)},
        "pelvis_position": _vec_or_none(pelvis_position),
        "feet": {side: {k: _vec_or_none(p) for k, p in pts.items()} for side, pts in feet.items()},
        "support": support,
    }
    return json.dumps(obj, separators=(",", ":")).encode()


def encode_output_binary(
    frame: int,
    time: float,
    quats: Sequence[Sequence[float]],
    pelvis_position: Sequence[float] | None,
    feet: Mapping[str, Mapping[str, Sequence[float]]],
    support: str,
    *,
    float64: bool = True,
) -> bytes:
    """An output datagram in binary: every segment by id, then the position trailer."""
    rec = _REC64 if float64 else _REC32
    flags = FLAG_OUTPUT | (FLAG_FLOAT64 if float64 else 0)
    parts = [HEADER.pack(MAGIC, VERSION, flags, len(quats), 0, frame & 0xFFFFFFFF, time)]
    for sid, q in enumerate(quats):
        parts.append(rec.pack(sid, q[0], q[1], q[2], q[3]))
    values = list(pelvis_position) if pelvis_position is not None else [math.nan] * 3
    for side, contact in TRAILER_POINTS:
        p = feet.get(side, {}).get(contact)
        values.extend(p if p is not None else (math.nan, math.nan, math.nan))
    parts.append(TRAILER.pack(SUPPORT_CODES.get(support, 0), *values))
    return b"".join(parts)


def decode_output(data: bytes, names: Sequence[str] = SEGMENT_IDS) -> dict:
    """Decode an output datagram (either encoding) into the JSON form's dict.

    For receivers and tests; raises ``ValueError`` on a datagram that is not an output frame.
    """
    if data[:4] != MAGIC:
        return json.loads(data)
    _m, version, flags, count, _r, frame, t = HEADER.unpack_from(data)
    if version != VERSION or not flags & FLAG_OUTPUT:
        raise ValueError("not a binary output frame")
    rec = _REC64 if flags & FLAG_FLOAT64 else _REC32
    end = HEADER.size + count * rec.size
    if len(data) != end + TRAILER.size:
        raise ValueError("wrong length for a binary output frame")
    segments = {}
    for sid, w, x, y, z in rec.iter_unpack(data[HEADER.size:end]):
        segments[names[sid]] = _list_or_none((w, x, y, z))
    support, *values = TRAILER.unpack_from(data, end)
    feet: dict[str, dict[str, list[float] | None]] = {}
    for k, (side, contact) in enumerate(TRAILER_POINTS):
        feet.setdefault(side, {})[contact] = _vec_or_none(values[3 + 3 * k: 6 + 3 * k])
    return {
        "frame": frame, "time": t, "segments": segments,
        "pelvis_position": _vec_or_none(values[:3]), "feet": feet,
        "support": SUPPORT_NAMES.get(support, "none"),
    }
