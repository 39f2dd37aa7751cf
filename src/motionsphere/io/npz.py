"""NPZ: motionsphere's native, lossless format for a :class:`Motion` or a :class:`GroundTruth`.

One ``numpy.savez`` archive (read with ``allow_pickle=False``, so a file can never run code):

===================  ===========================================================================
key                  content
===================  ===========================================================================
``format``           ``"motionsphere.motion/1"`` or ``"motionsphere.truth/1"``
``orientations``     (T, S, 4) float64 global orientations (w, x, y, z), NaN = missing
``fps``              () float64
``segment_names``    (S,) str
``skeleton``         () str: JSON of every segment (name, parent, bone_axis, length, kind, rest,
                     offset, hinge_axis, flexion_range, twist_range, contacts) and the skeleton name
``root_positions``   (T, 3) float64, only when the motion has them
``channel_<name>``   every entry of ``Motion.channels`` (leading axis T)
``meta``             () str: JSON of ``Motion.meta``; numpy arrays and bytes inside it are stored as
                     ``meta_array_<k>`` entries and referenced as ``{"__ndarray__": key}`` /
                     ``{"__bytes__": key}``, so e.g. a TotalCapture source text survives
``joints``, ``ends`` (T, S, 3) float64 (truth files only)
``extra_<name>``     (T, 3) float64 extra reference joints (truth files only)
===================  ===========================================================================

Floats go through JSON with Python's ``repr`` and arrays bit for bit, so ``read(write(m))``
reproduces ``m`` exactly.  Every field is validated on read; a bad one raises
:class:`~motionsphere.errors.InputError` naming it (``field="orientations"``).
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .. import quaternion as qt
from ..errors import InputError
from ..motion import GroundTruth, Motion
from ..skeleton import JointKind, Segment, Skeleton
from .atomic import atomic_write, sigint_deferred

__all__ = [
    "FORMAT_MOTION",
    "FORMAT_TRUTH",
    "skeleton_to_dict",
    "skeleton_from_dict",
    "read_motion",
    "write_motion",
    "read_truth",
    "write_truth",
]

FORMAT_MOTION = "motionsphere.motion/1"
FORMAT_TRUTH = "motionsphere.truth/1"

#: Largest norm error accepted for a stored orientation (the writer stores unit quaternions).
NORM_TOLERANCE = 1e-6


# ------------------------------------------------------------------ skeleton <-> JSON
def _floats(v: Any) -> list[float] | None:
    return None if v is None else [float(x) for x in v]


def skeleton_to_dict(skeleton: Skeleton) -> dict[str, Any]:
    """Everything needed to rebuild ``skeleton`` exactly, as JSON-ready data."""
    return {
        "name": skeleton.name,
        "segments": [
            {
                "name": s.name,
                "parent": s.parent,
                "bone_axis": _floats(s.bone_axis),
                "length": float(s.length),
                "kind": str(JointKind(s.kind).value),
                "rest": _floats(s.rest),
                "offset": _floats(s.offset),
                "hinge_axis": _floats(s.hinge_axis),
                "flexion_range": _floats(s.flexion_range),
                "twist_range": _floats(s.twist_range),
                "contacts": {k: _floats(v) for k, v in s.contacts.items()},
            }
            for s in skeleton.segments
        ],
    }


def _tuple(v: Any, n: int, what: str) -> tuple[float, ...]:
    if not isinstance(v, list) or len(v) != n:
        raise ValueError(f"{what} must be a list of {n} numbers")
    out = tuple(float(x) for x in v)
    if not all(np.isfinite(out)):
        raise ValueError(f"{what} must be finite")
    return out


def skeleton_from_dict(data: Any) -> Skeleton:
    """Inverse of :func:`skeleton_to_dict`; ``ValueError`` on a malformed definition."""
    if not isinstance(data, dict) or not isinstance(data.get("segments"), list):
        raise ValueError("expected an object with a 'segments' list")
    segments = []
    for k, s in enumerate(data["segments"]):
        if not isinstance(s, dict):
            raise ValueError(f"segment {k} is not an object")
        name = s.get("name")
        if not isinstance(name, str) or not name:
            raise ValueError(f"segment {k} has no name")
        parent = s.get("parent")
        if parent is not None and not isinstance(parent, str):
            raise ValueError(f"segment {name!r}: parent must be a name or null")
        contacts = s.get("contacts") or {}
        if not isinstance(contacts, dict):
            raise ValueError(f"segment {name!r}: contacts must be an object")
        length = float(s.get("length"))
        if not np.isfinite(length) or length < 0:
            raise ValueError(f"segment {name!r}: length must be finite and >= 0")
        segments.append(
            Segment(
                name=name,
                parent=parent,
                bone_axis=_tuple(s.get("bone_axis"), 3, f"{name}.bone_axis"),
                length=length,
                kind=JointKind(s.get("kind")),
                rest=_tuple(s.get("rest"), 4, f"{name}.rest"),
                offset=None if s.get("offset") is None else _tuple(s["offset"], 3,
                                                                    f"{name}.offset"),
                hinge_axis=None if s.get("hinge_axis") is None else _tuple(
                    s["hinge_axis"], 3, f"{name}.hinge_axis"),
                flexion_range=_tuple(s.get("flexion_range"), 2, f"{name}.flexion_range"),
                twist_range=_tuple(s.get("twist_range"), 2, f"{name}.twist_range"),
                contacts={str(c): _tuple(v, 3, f"{name}.contacts.{c}")
                          for c, v in contacts.items()},
            )
        )
    if not segments:
        raise ValueError("a skeleton needs at least one segment")
    for s in segments:
        if np.linalg.norm(s.bone_axis) == 0 or np.linalg.norm(s.rest) == 0:
            raise ValueError(f"segment {s.name!r}: zero bone axis or rest quaternion")
    skeleton = Skeleton(segments, name=str(data.get("name", "custom")))
    for s in skeleton.segments:
        if s.hinge_axis is None or s.parent is None:
            continue
        # The hinge frame (d0, ĥ, n̂) needs ĥ well away from the bone; the rule of subject
        # profiles (docs/profiles.md: at least 45°).  An axis along the bone has no frame at
        # all (the edit would write NaN), one a few degrees off a meaningless one.
        h = np.asarray(s.hinge_axis, dtype=np.float64)
        d0 = skeleton.rest_direction(s.name)
        n = float(np.linalg.norm(h))
        off = 0.0 if n == 0 else float(np.rad2deg(np.arccos(min(1.0, abs(h @ d0) / n))))
        if off < 45.0:
            raise ValueError(f"segment {s.name!r}: hinge axis {off:.1f}° from the bone's rest "
                             "direction (it must be at least 45° away)")
    return skeleton


# ------------------------------------------------------------------ meta <-> JSON
def _encode_meta(obj: Any, arrays: dict[str, np.ndarray]) -> Any:
    if isinstance(obj, dict):
        return {str(k): _encode_meta(v, arrays) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_encode_meta(v, arrays) for v in obj]
    if isinstance(obj, (bytes, bytearray, memoryview)):
        key = f"meta_array_{len(arrays)}"
        arrays[key] = np.frombuffer(bytes(obj), dtype=np.uint8)
        return {"__bytes__": key}
    if isinstance(obj, np.ndarray):
        if obj.dtype.hasobject:
            return [_encode_meta(v, arrays) for v in obj.tolist()]
        key = f"meta_array_{len(arrays)}"
        arrays[key] = obj
        return {"__ndarray__": key}
    if isinstance(obj, np.generic):
        return obj.item()
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return repr(obj)  # not representable: keep a description rather than fail the write


def _decode_meta(obj: Any, npz: Any, path: Path) -> Any:
    if isinstance(obj, dict):
        if set(obj) == {"__ndarray__"} or set(obj) == {"__bytes__"}:
            key = obj.get("__ndarray__", obj.get("__bytes__"))
            if not isinstance(key, str) or not key.startswith("meta_array_"):
                raise InputError(path, "bad array reference in meta", field="meta")
            arr = _get(npz, key, path)
            return arr.tobytes() if "__bytes__" in obj else arr
        return {k: _decode_meta(v, npz, path) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_decode_meta(v, npz, path) for v in obj]
    return obj


# ------------------------------------------------------------------ writing
def _motion_entries(motion: Motion) -> dict[str, np.ndarray]:
    entries: dict[str, np.ndarray] = {
        "orientations": np.asarray(motion.orientations, dtype=np.float64),
        "fps": np.asarray(float(motion.fps), dtype=np.float64),
        "segment_names": np.asarray(list(motion.skeleton.names), dtype=str),
        "skeleton": np.asarray(json.dumps(skeleton_to_dict(motion.skeleton))),
    }
    if motion.root_positions is not None:
        entries["root_positions"] = np.asarray(motion.root_positions, dtype=np.float64)
    for name, value in motion.channels.items():
        arr = np.asarray(value)
        if arr.dtype.hasobject:
            raise ValueError(f"channel {name!r} has dtype object; NPZ stores numeric arrays only")
        entries[f"channel_{name}"] = arr
    arrays: dict[str, np.ndarray] = {}
    entries["meta"] = np.asarray(json.dumps(_encode_meta(motion.meta, arrays)))
    entries.update(arrays)
    return entries


def _save(path: str | os.PathLike[str], entries: dict[str, np.ndarray]) -> list[Path]:
    with atomic_write(path, "wb") as f, sigint_deferred():
        np.savez(f, **entries)
    return [Path(path)]


def write_motion(motion: Motion, path: str | os.PathLike[str]) -> list[Path]:
    """Write ``motion`` losslessly to an ``.npz`` file (atomically); returns ``[path]``."""
    entries = {"format": np.asarray(FORMAT_MOTION), **_motion_entries(motion)}
    return _save(path, entries)


def write_truth(truth: GroundTruth, path: str | os.PathLike[str]) -> list[Path]:
    """Write ``truth`` (its motion, joints, ends and extra joints) to an ``.npz`` file."""
    entries = {"format": np.asarray(FORMAT_TRUTH), **_motion_entries(truth.motion)}
    entries["joints"] = np.asarray(truth.joints, dtype=np.float64)
    entries["ends"] = np.asarray(truth.ends, dtype=np.float64)
    for name, value in truth.extra_joints.items():
        entries[f"extra_{name}"] = np.asarray(value, dtype=np.float64)
    return _save(path, entries)


# ------------------------------------------------------------------ reading
def _open(path: str | os.PathLike[str]):
    path = Path(path)
    if path.is_dir():
        raise InputError(path, "is a directory, expected an .npz file")
    if not path.is_file():
        raise InputError(path, "file not found")
    if path.stat().st_size == 0:
        raise InputError(path, "empty file", line=1)
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise InputError(path, f"not a readable NPZ archive ({exc})") from None
    except Exception as exc:  # zipfile/zlib raise assorted types on a damaged archive
        raise InputError(path, f"not a readable NPZ archive ({type(exc).__name__}: {exc})") \
            from None


def _get(npz: Any, key: str, path: Path, required: bool = True) -> np.ndarray | None:
    if key not in npz.files:
        if required:
            raise InputError(path, "missing", field=key)
        return None
    try:
        return npz[key]
    except ValueError as exc:  # object arrays need pickle, which is refused
        raise InputError(path, f"cannot be loaded without pickle ({exc})", field=key) from None
    except Exception as exc:  # zlib.error, NotImplementedError, struct.error, ... on damage
        raise InputError(path, f"corrupt entry ({type(exc).__name__}: {exc})",
                         field=key) from None


def _json(npz: Any, key: str, path: Path) -> Any:
    arr = _get(npz, key, path)
    if arr.shape != () or arr.dtype.kind != "U":
        raise InputError(path, "must be a JSON string", field=key)
    try:
        return json.loads(str(arr))
    except ValueError as exc:
        raise InputError(path, f"invalid JSON ({exc})", field=key) from None


def _float_array(npz: Any, key: str, path: Path, shape: tuple[int | None, ...],
                 required: bool = True) -> np.ndarray | None:
    arr = _get(npz, key, path, required)
    if arr is None:
        return None
    if arr.dtype.kind != "f":
        raise InputError(path, f"dtype {arr.dtype} is not a float type", field=key)
    if arr.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(arr.shape, shape, strict=True)
    ):
        want = "(" + ", ".join("*" if w is None else str(w) for w in shape) + ")"
        raise InputError(path, f"shape {arr.shape}, expected {want}", field=key)
    arr = arr.astype(np.float64)
    if np.isinf(arr).any():
        raise InputError(path, "contains infinite values", field=key)
    return arr


def _read_motion_entries(npz: Any, path: Path, skeleton: Skeleton | None) -> Motion:
    names_arr = _get(npz, "segment_names", path)
    if names_arr.ndim != 1 or names_arr.dtype.kind != "U" or names_arr.size == 0:
        raise InputError(path, "must be a non-empty 1-D array of names", field="segment_names")
    names = [str(n) for n in names_arr]
    if len(set(names)) != len(names):
        raise InputError(path, "duplicated segment name", field="segment_names")
    try:
        stored = skeleton_from_dict(_json(npz, "skeleton", path))
    except (ValueError, TypeError, KeyError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(path, f"invalid skeleton definition ({exc})", field="skeleton") from None
    if list(stored.names) != names:
        raise InputError(path, "skeleton segments differ from segment_names", field="skeleton")
    fps_arr = _get(npz, "fps", path)
    if fps_arr.shape != () or fps_arr.dtype.kind not in "fiu":
        raise InputError(path, "must be a number", field="fps")
    fps = float(fps_arr)
    if not (np.isfinite(fps) and fps > 0):
        raise InputError(path, f"must be positive and finite, got {fps}", field="fps")
    orientations = _float_array(npz, "orientations", path, (None, len(names), 4))
    n_frames = orientations.shape[0]
    present = ~qt.is_missing(orientations)
    with np.errstate(over="ignore"):  # a 1e308 component: norm inf, rejected below, no warning
        norms = np.linalg.norm(orientations[present], axis=-1)
    if norms.size and not np.all(np.abs(norms - 1.0) <= NORM_TOLERANCE):
        raise InputError(path, "non-unit quaternion (norm "
                         f"{norms[np.argmax(np.abs(norms - 1.0))]:.9g})", field="orientations")
    root = _float_array(npz, "root_positions", path, (n_frames, 3), required=False)
    channels = {}
    for key in npz.files:
        if key.startswith("channel_"):
            arr = _get(npz, key, path)
            if arr.dtype.kind not in "biuf" or arr.ndim == 0 or arr.shape[0] != n_frames:
                raise InputError(path, f"channel must be numeric with leading axis {n_frames}, "
                                 f"got dtype {arr.dtype} shape {arr.shape}", field=key)
            channels[key[len("channel_"):]] = arr
    meta = _decode_meta(_json(npz, "meta", path), npz, path)
    if not isinstance(meta, dict):
        raise InputError(path, "must be a JSON object", field="meta")
    meta.setdefault("source", str(path))
    motion = Motion(orientations, fps=fps, skeleton=stored, root_positions=root,
                    channels=channels, meta=meta)
    if skeleton is not None:
        motion = conform(motion, skeleton, path)
    return motion


def conform(motion: Motion, skeleton: Skeleton, path: str | os.PathLike[str] | None) -> Motion:
    """``motion`` on another skeleton with the same segment names (columns reordered by name).

    Channels whose second axis has one entry per segment are reordered alike.
    """
    if set(skeleton.names) != set(motion.skeleton.names):
        raise InputError(
            path,
            "the given skeleton's segments differ from the file's: "
            f"{sorted(set(skeleton.names) ^ set(motion.skeleton.names))}",
            field="segment_names",
        )
    order = [motion.skeleton.names.index(n) for n in skeleton.names]
    n_seg = len(order)
    channels = {
        k: (v[:, order] if np.ndim(v) >= 2 and np.shape(v)[1] == n_seg else v)
        for k, v in motion.channels.items()
    }
    return Motion(motion.orientations[:, order], fps=motion.fps, skeleton=skeleton,
                  root_positions=motion.root_positions, channels=channels, meta=motion.meta)


def _format(npz: Any, path: Path) -> str:
    fmt = _get(npz, "format", path)
    if fmt.shape != () or fmt.dtype.kind != "U" or str(fmt) not in (FORMAT_MOTION, FORMAT_TRUTH):
        raise InputError(path, f"not a motionsphere NPZ (format {fmt!r})", field="format")
    return str(fmt)


def read_motion(path: str | os.PathLike[str], skeleton: Skeleton | None = None) -> Motion:
    """Read a motion ``.npz`` (a truth ``.npz`` gives its motion).

    ``skeleton``, when given, must have the same segment names; columns are reordered to it.
    """
    path = Path(path)
    with _open(path) as npz:
        _format(npz, path)
        return _read_motion_entries(npz, path, skeleton)


def read_truth(path: str | os.PathLike[str], skeleton: Skeleton | None = None) -> GroundTruth:
    """Read a truth ``.npz`` written by :func:`write_truth`."""
    path = Path(path)
    with _open(path) as npz:
        if _format(npz, path) != FORMAT_TRUTH:
            raise InputError(path, "a motion NPZ, not ground truth", field="format")
        motion = _read_motion_entries(npz, path, None)
        shape = (motion.n_frames, len(motion.skeleton), 3)
        joints = _float_array(npz, "joints", path, shape)
        ends = _float_array(npz, "ends", path, shape)
        extra = {
            key[len("extra_"):]: _float_array(npz, key, path, (motion.n_frames, 3))
            for key in npz.files
            if key.startswith("extra_")
        }
    if skeleton is not None:
        old = motion.skeleton.names
        motion = conform(motion, skeleton, path)
        order = [old.index(n) for n in skeleton.names]
        joints, ends = joints[:, order], ends[:, order]
    return GroundTruth(motion=motion, joints=joints, ends=ends, extra_joints=extra)
