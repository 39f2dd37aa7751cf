"""Which IMU sits on which segment: sensor → segment mappings for raw IMU recordings.

Two kinds of file are understood:

OpenSense's ``myIMUMappings.xml`` (``XsensDataReaderSettings``)
    ``<trial_prefix>`` and one ``<ExperimentalSensor name="_00B42268">`` per sensor holding
    ``<name_in_model>torso_imu</name_in_model>``.  OpenSim frame names are translated with
    :data:`OPENSENSE_FRAMES` (``torso_imu`` → ``chest``, ``femur_r_imu`` → ``right_upper_leg``,
    ``tibia_r_imu`` → ``right_lower_leg``, ``calcn_r_imu`` → ``right_foot`` …).
A small TOML or JSON file of ours::

    trial_prefix = "MT_012005D6_009-001"   # optional: the files' common prefix
    [sensors]                               # sensor id → segment
    "00B42268" = "chest"
    "00B42279" = "pelvis"

    {"trial_prefix": "MT_012005D6_009-001", "sensors": {"00B42268": "chest", ...}}

Segments are the built-in skeleton's names (``right_lower_leg``), the paper's ``b0``–``b9`` or
OpenSense frame names.  Sensor ids are written with or without OpenSense's leading underscore.
An example is ``examples/imu-mapping.toml``.
"""

from __future__ import annotations

import json
import os
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..skeleton import Skeleton, totalcapture_skeleton

__all__ = ["OPENSENSE_FRAMES", "SEGMENT_TO_OPENSENSE", "SensorMapping", "read_mapping",
           "segment_of", "sensor_key"]

#: OpenSim (Rajagopal 2015 model) IMU frame names → segments of the built-in skeleton.
OPENSENSE_FRAMES: dict[str, str] = {
    "pelvis_imu": "pelvis",
    "torso_imu": "chest",
    "head_imu": "head",
    "humerus_r_imu": "right_upper_arm",
    "humerus_l_imu": "left_upper_arm",
    "radius_r_imu": "right_lower_arm",
    "radius_l_imu": "left_lower_arm",
    "ulna_r_imu": "right_lower_arm",
    "ulna_l_imu": "left_lower_arm",
    "femur_r_imu": "right_upper_leg",
    "femur_l_imu": "left_upper_leg",
    "tibia_r_imu": "right_lower_leg",
    "tibia_l_imu": "left_lower_leg",
    "calcn_r_imu": "right_foot",
    "calcn_l_imu": "left_foot",
}

#: Segment → the OpenSense frame name written as a ``.sto`` column label.
SEGMENT_TO_OPENSENSE: dict[str, str] = {}
for _frame, _segment in OPENSENSE_FRAMES.items():
    SEGMENT_TO_OPENSENSE.setdefault(_segment, _frame)


def sensor_key(sensor_id: str) -> str:
    """The id as we compare it: without OpenSense's leading underscore, upper case."""
    return sensor_id.strip().lstrip("_").upper()


def segment_of(name: str, skeleton: Skeleton | None = None) -> str | None:
    """Our segment for a segment name, paper alias or OpenSense frame name (None if unknown)."""
    skeleton = skeleton or totalcapture_skeleton()
    key = name.strip()
    if key.lower() in OPENSENSE_FRAMES:
        return OPENSENSE_FRAMES[key.lower()]
    return skeleton.resolve(key, strict=False)


@dataclass(frozen=True)
class SensorMapping:
    """Sensor id → segment, in the order the file lists them.

    Attributes
    ----------
    sensors : sensor id as written in the file (e.g. ``_00B42268``) → segment name.
    trial_prefix : the common prefix of the recording's files, when the mapping names it.
    source : the mapping file (for messages).
    """

    sensors: dict[str, str]
    trial_prefix: str | None = None
    source: Path | None = None

    def segment_for(self, sensor_id: str) -> str | None:
        key = sensor_key(sensor_id)
        for sid, seg in self.sensors.items():
            if sensor_key(sid) == key:
                return seg
        return None


def _check(path: Path, pairs: list[tuple[str, str, str]], prefix: str | None,
           skeleton: Skeleton) -> SensorMapping:
    """Validate ``(sensor id, segment name, field)`` triples into a mapping."""
    out: dict[str, str] = {}
    seen: dict[str, str] = {}
    if not pairs:
        raise InputError(path, "maps no sensor", field="sensors")
    for sid, name, where in pairs:
        if not sid.strip().lstrip("_"):
            raise InputError(path, "empty sensor id", field=where)
        segment = segment_of(name, skeleton)
        if segment is None:
            raise InputError(
                path, f"unknown segment {name!r}; known: {', '.join(skeleton.names)} or "
                f"OpenSense frames {', '.join(OPENSENSE_FRAMES)}", field=where)
        if segment in seen:
            raise InputError(path, f"segment {segment!r} is given two sensors "
                             f"({seen[segment]} and {sid})", field=where)
        if any(sensor_key(s) == sensor_key(sid) for s in out):
            raise InputError(path, f"sensor {sid!r} is mapped twice", field=where)
        seen[segment] = sid
        out[sid] = segment
    return SensorMapping(out, prefix, path)


def _read_xml(path: Path, skeleton: Skeleton) -> SensorMapping:
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else None
        raise InputError(path, f"not well-formed XML ({exc.msg if hasattr(exc, 'msg') else exc})",
                         line=line) from None
    settings = root if root.tag == "XsensDataReaderSettings" else root.find(
        ".//XsensDataReaderSettings")
    if settings is None:
        raise InputError(path, "no <XsensDataReaderSettings> element (expected OpenSense's "
                         "IMU mappings file)")
    prefix_el = settings.find("trial_prefix")
    prefix = (prefix_el.text or "").strip() or None if prefix_el is not None else None
    pairs = []
    for k, el in enumerate(settings.iter("ExperimentalSensor")):
        sid = el.get("name") or ""
        name_el = el.find("name_in_model")
        name = (name_el.text or "").strip() if name_el is not None else ""
        pairs.append((sid, name, f"ExperimentalSensor[{k}] ({sid or 'no name'})"))
    return _check(path, pairs, prefix, skeleton)


def _read_table(path: Path, data: Any, skeleton: Skeleton) -> SensorMapping:
    if not isinstance(data, dict):
        raise InputError(path, "expected a table with 'sensors'")
    sensors = data.get("sensors")
    if not isinstance(sensors, dict):
        raise InputError(path, "expected a table of sensor id → segment", field="sensors")
    prefix = data.get("trial_prefix")
    if prefix is not None and not isinstance(prefix, str):
        raise InputError(path, "must be a string", field="trial_prefix")
    pairs = []
    for sid, name in sensors.items():
        if not isinstance(name, str):
            raise InputError(path, "segment must be a string", field=f"sensors.{sid}")
        pairs.append((str(sid), name, f"sensors.{sid}"))
    return _check(path, pairs, prefix or None, skeleton)


def read_mapping(path: str | os.PathLike[str], skeleton: Skeleton | None = None
                 ) -> SensorMapping:
    """Read a sensor → segment mapping (OpenSense ``.xml``, or our ``.toml`` / ``.json``).

    Raises
    ------
    InputError
        Missing or malformed file, an unknown segment, a segment or sensor given twice.
    """
    path = Path(path)
    skeleton = skeleton or totalcapture_skeleton()
    if path.is_dir():
        raise InputError(path, "is a directory, expected a mapping file")
    if not path.is_file():
        raise InputError(path, "file not found")
    suffix = path.suffix.lower()
    if suffix == ".xml":
        return _read_xml(path, skeleton)
    text = path.read_bytes().decode("utf-8-sig", errors="replace")
    if suffix == ".toml":
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise InputError(path, f"not valid TOML ({exc})") from None
    elif suffix == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(path, f"not valid JSON ({exc.msg})", line=exc.lineno) from None
    else:
        raise InputError(path, "a mapping is an OpenSense .xml, a .toml or a .json file")
    return _read_table(path, data, skeleton)
