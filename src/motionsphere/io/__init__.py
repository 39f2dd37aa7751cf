"""Readers and writers: one module per format, dispatched on the file suffix.

=============  =====================================================  =========================
suffix         format                                                 module
=============  =====================================================  =========================
``.sensors``   TotalCapture Xsens capture (+ calibration files        :mod:`.totalcapture`
               beside it, found by name; rate sidecar ``.fps``)
``.npz``       motionsphere native, lossless                          :mod:`.npz`
``.csv``       one row per frame                                      :mod:`.csv`
``.bvh``       Biovision hierarchy (Blender, MotionBuilder)           :mod:`.bvh`
``.mvnx``      Xsens MVN Analyze XML (read only; its tpose frame gives   :mod:`.mvnx`
               the segment frames)
``.sto``       OpenSim quaternion table of IMU (sensor) orientations  :mod:`.sto`
               (written for OpenSense; read with :func:`read_raw`)
=============  =====================================================  =========================

Raw IMU recordings hold *sensor* orientations, not segment ones, and need a calibration
(:mod:`motionsphere.calibration`, ``motionsphere calibrate``) before anything else reads them:
:func:`read_raw` reads an Xsens MT Manager trial (:mod:`.xsens_mt`: a directory of
``<prefix>_<sensor>.txt`` files or one of them, with a sensor → segment mapping,
:mod:`.imu_mapping`) or an ``.sto`` table.

Every reader raises :class:`~motionsphere.errors.InputError` (file + line or field) on bad
input and nothing else; every writer goes through :func:`.atomic.atomic_write`, never modifies
its input and returns the list of files it wrote.  See ``docs/formats.md``.

>>> from motionsphere import io
>>> m = io.read("s1_walking1_Xsens.sensors")      # doctest: +SKIP
>>> io.write(m, "walk.npz")                        # doctest: +SKIP
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

from ..errors import InputError
from ..motion import GroundTruth, Motion
from ..skeleton import Skeleton
from . import bvh, imu_mapping, mvnx, npz, sto, totalcapture, totalcapture_truth, xsens_mt
from . import csv as csv_format
from .atomic import atomic_write

__all__ = [
    "SUFFIXES",
    "atomic_write",
    "read",
    "read_raw",
    "write",
    "read_truth",
    "write_truth",
    "bvh",
    "csv_format",
    "imu_mapping",
    "mvnx",
    "npz",
    "sto",
    "totalcapture",
    "totalcapture_truth",
    "xsens_mt",
]

#: Suffixes :func:`read` and :func:`write` understand.
SUFFIXES = (".sensors", ".npz", ".csv", ".bvh", ".mvnx", ".sto")

TRUTH_NPZ = "truth.npz"


def _suffix(path: Path, action: str) -> str:
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise InputError(
            path,
            f"cannot {action} files of type {suffix or '(none)'!r}; "
            f"known: {', '.join(SUFFIXES)}",
        )
    return suffix


def read(
    path: str | os.PathLike[str], *, skeleton: Skeleton | None = None, fps: float | None = None
) -> Motion:
    """Read a capture, choosing the format by suffix (``.sensors``, ``.npz``, ``.csv``, ``.bvh``,
    ``.mvnx``; an ``.sto`` holds raw sensor orientations: see :func:`read_raw`).

    A ``.sensors`` file needs its calibration files beside it
    (``X_Xsens[_AuxFields].sensors`` → ``X_calib_imu_ref.txt``, ``X_calib_imu_bone.txt``); its
    rate comes from the sidecar ``X_Xsens.sensors.fps`` (absent: TotalCapture's 60 Hz).  Every
    other format stores its rate.  ``fps`` overrides the rate of any format.

    Raises
    ------
    InputError
        Unknown suffix, a directory, a missing or empty file, or any malformed content.
    """
    path = Path(path)
    if path.is_dir():
        raise InputError(path, "is a directory, expected a file")
    suffix = _suffix(path, "read")
    if not path.exists():
        raise InputError(path, "file not found")
    if suffix == ".sensors":
        return totalcapture.read_capture(path, skeleton=skeleton, fps=fps)
    if suffix == ".npz":
        motion = npz.read_motion(path, skeleton=skeleton)
    elif suffix == ".csv":
        motion = csv_format.read_csv(path, skeleton=skeleton)
    elif suffix == ".mvnx":
        motion = mvnx.read_mvnx(path, skeleton=skeleton)
    elif suffix == ".sto":
        raise InputError(path, "holds raw IMU (sensor) orientations; calibrate it first: "
                         f"motionsphere calibrate {path} -o CAPTURE.npz")
    else:
        motion = bvh.read_bvh(path, skeleton=skeleton)
    if fps is not None:
        motion = replace(motion, fps=totalcapture.checked_fps(fps, "--fps"))
    return motion


def read_raw(
    path: str | os.PathLike[str],
    *,
    mapping: str | os.PathLike[str] | imu_mapping.SensorMapping | None = None,
    prefix: str | None = None,
    fps: float | None = None,
    world: str = "z-up",
    skeleton: Skeleton | None = None,
) -> Motion:
    """Read a raw IMU recording: sensor orientations (world Y up) on the mapped segments.

    ``path`` is an ``.sto`` table (labels are OpenSense frame names or segments; ``mapping``
    optional, ``world`` its IMU world), or an Xsens MT Manager trial: a directory of
    ``<prefix>_<sensor>.txt`` files or one of them (``mapping`` required: OpenSense XML, TOML
    or JSON).  ``fps`` overrides the rate the files state.  The result has
    ``meta["orientation_frames"] == "sensor"``; calibrate it before use.
    """
    path = Path(path)
    if isinstance(mapping, (str, os.PathLike)):
        mapping = imu_mapping.read_mapping(mapping, skeleton)
    if path.suffix.lower() == ".sto" and not path.is_dir():
        motion = sto.read_sto(path, mapping=mapping, skeleton=skeleton, world=world)
        return motion if fps is None else replace(motion, fps=float(fps))
    if not path.exists():
        raise InputError(path, "file not found")
    if path.is_dir() or path.suffix.lower() == ".txt":
        if mapping is None:
            raise InputError(path, "an Xsens MT trial needs a sensor → segment mapping "
                             "(OpenSense myIMUMappings.xml, or a TOML/JSON mapping)")
        return xsens_mt.read_trial(path, mapping, prefix=prefix, skeleton=skeleton, fps=fps)
    raise InputError(path, "not a raw IMU recording (expected an .sto table, an Xsens MT "
                     ".txt export or a directory of them)")


def write(motion: Motion, path: str | os.PathLike[str]) -> list[Path]:
    """Write ``motion`` in the format of ``path``'s suffix; returns every file written.

    ``.sensors`` writes the capture and its two calibration files beside it; ``.sto`` writes
    the sensors (the capture's calibration applied back) in OpenSense's Z-up IMU world.  Each
    file is written atomically (temporary file, fsync, rename).
    """
    path = Path(path)
    suffix = _suffix(path, "write")
    if path.is_dir():
        raise InputError(path, "is a directory, expected a file name")
    if suffix == ".sensors":
        return totalcapture.write_capture(motion, path)
    if suffix == ".npz":
        return npz.write_motion(motion, path)
    if suffix == ".csv":
        return csv_format.write_csv(motion, path)
    if suffix == ".sto":
        return sto.write_sto(motion, path)
    if suffix == ".mvnx":
        raise InputError(path, "MVNX is read, not written; write .npz, .bvh, .csv, .sensors "
                         "or .sto")
    return bvh.write_bvh(motion, path)


def read_truth(path: str | os.PathLike[str], *, skeleton: Skeleton | None = None) -> GroundTruth:
    """Read ground truth.

    ``path`` is a directory holding TotalCapture's ``gt_skel_gbl_ori.txt`` +
    ``gt_skel_gbl_pos.txt`` (positions inches → metres), else a directory holding
    ``truth.npz``, or a truth ``.npz`` file.
    """
    path = Path(path)
    if path.is_dir():
        if (path / "gt_skel_gbl_ori.txt").exists() or (path / "gt_skel_gbl_pos.txt").exists():
            return totalcapture_truth.read_ground_truth(path, skeleton=skeleton)
        if (path / TRUTH_NPZ).exists():
            return npz.read_truth(path / TRUTH_NPZ, skeleton=skeleton)
        raise InputError(
            path, f"no ground truth here (expected gt_skel_gbl_ori.txt + gt_skel_gbl_pos.txt "
            f"or {TRUTH_NPZ})"
        )
    if path.suffix.lower() != ".npz":
        raise InputError(path, "ground truth must be a directory or a .npz file")
    return npz.read_truth(path, skeleton=skeleton)


def write_truth(truth: GroundTruth, path: str | os.PathLike[str]) -> list[Path]:
    """Write ground truth: to a ``.npz`` path as NPZ only; otherwise ``path`` is a directory
    (created if needed) that gets both TotalCapture files and ``truth.npz``.
    """
    path = Path(path)
    if path.suffix.lower() == ".npz" and not path.is_dir():
        return npz.write_truth(truth, path)
    written = totalcapture_truth.write_ground_truth(truth, path)
    written += npz.write_truth(truth, path / TRUTH_NPZ)
    return written
