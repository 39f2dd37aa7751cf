"""Xsens MT Manager .txt trials and sensor → segment mappings.

Written files here are small MT exports built from known rotations; the real recording (an
excerpt of OpenSense's example, tests/data/opensense/) is read in test_real_opensense.py.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motionsphere import io
from motionsphere import quaternion as qt
from motionsphere.errors import InputError
from motionsphere.io import imu_mapping, xsens_mt

DATA = Path(__file__).parent / "data" / "opensense"
HEADER_COLS = ["PacketCounter", "SampleTimeFine", "Year", "UTC_Valid", "Acc_X", "Acc_Y", "Acc_Z"]


def mt_text(counters, quats, *, matrix=True, rate="100.0", extra_comment=True) -> str:
    """An MT Manager export of sensor → world rotations ``quats`` (scalar first)."""
    lines = []
    if extra_comment:
        lines.append("// Start Time: Unknown")
    if rate is not None:
        lines.append(f"// Update Rate: {rate}Hz")
    lines.append("// Filter Profile: human (46.1)")
    orient = ([f"Mat[{r}][{c}]" for c in (1, 2, 3) for r in (1, 2, 3)] if matrix
              else ["Quat_q0", "Quat_q1", "Quat_q2", "Quat_q3"])
    lines.append("\t".join(HEADER_COLS + orient))
    for k, q in zip(counters, quats, strict=True):
        if np.isnan(q).any():
            values = [""] * (9 if matrix else 4)
        elif matrix:
            m = qt.to_matrix(q)
            values = [f"{m[r, c]:.9f}" for c in range(3) for r in range(3)]
        else:
            values = [f"{x:.9f}" for x in q]
        lines.append("\t".join([f"{k:05d}", "", "", "", "0.1", "0.2", "9.8", *values]))
    return "\n".join(lines) + "\n"


def write_trial(tmp_path: Path, counters_by_sensor: dict, quats_by_sensor: dict, **kw):
    for sid, counters in counters_by_sensor.items():
        (tmp_path / f"MT_T1-001_{sid}.txt").write_text(
            mt_text(counters, quats_by_sensor[sid], **kw))
    return tmp_path


def mapping_file(tmp_path: Path, sensors: dict, kind: str = "toml") -> Path:
    if kind == "toml":
        body = 'trial_prefix = "MT_T1-001"\n[sensors]\n' + "".join(
            f'"{k}" = "{v}"\n' for k, v in sensors.items())
        path = tmp_path / "map.toml"
        path.write_text(body)
    else:
        path = tmp_path / "map.json"
        path.write_text(json.dumps({"trial_prefix": "MT_T1-001", "sensors": sensors}))
    return path


def rotations(n: int, seed: int) -> np.ndarray:
    return qt.make_continuous(Rotation.random(n, random_state=seed).as_quat(scalar_first=True))


def same_rotation(a: np.ndarray, b: np.ndarray, tol: float = 1e-7) -> bool:
    return bool(np.all(np.abs(np.abs(np.sum(a * b, axis=-1)) - 1.0) < tol))


@pytest.mark.parametrize("matrix", [True, False])
def test_orientation_is_sensor_to_world_in_y_up(tmp_path, matrix):
    q = rotations(20, 1)
    write_trial(tmp_path, {"00B1": range(10, 30)}, {"00B1": q}, matrix=matrix)
    mp = mapping_file(tmp_path, {"00B1": "pelvis"})
    m = io.read_raw(tmp_path, mapping=mp)
    assert m.fps == 100.0 and m.n_frames == 20 and m.skeleton.names == ("pelvis",)
    assert m.meta["orientation_frames"] == "sensor"
    # The Xsens world is Z up; ours Y up: a sensor axis pointing up in Xsens points along +y.
    expected = qt.multiply(xsens_mt.ZUP_TO_YUP, q)
    assert same_rotation(m.orientations[:, 0], expected)
    up_xsens = qt.rotate(q, [0, 0, 1.0])
    assert np.allclose(qt.rotate(m.orientations[:, 0], [0, 0, 1.0])[:, 1], up_xsens[:, 2],
                       atol=1e-7)


def test_matrix_columns_are_listed_column_by_column(tmp_path):
    # Mat[r][c] in the order Mat[1][1] Mat[2][1] Mat[3][1] …: a transposed reading would
    # give the inverse rotation, which differs for any rotation that is not its own inverse.
    q = qt.from_axis_angle(np.array([0, 0, 1.0]), np.deg2rad(30.0))[None].repeat(3, 0)
    write_trial(tmp_path, {"A": range(3)}, {"A": q})
    f = xsens_mt.read_mt_file(tmp_path / "MT_T1-001_A.txt")
    assert same_rotation(f.quaternions, q)
    assert not same_rotation(f.quaternions, qt.conjugate(q))


def test_packet_counter_aligns_sensors_and_lost_packets_are_missing(tmp_path):
    qa, qb = rotations(12, 2), rotations(12, 3)
    # b starts two samples later and lost packet 105; both run past each other's ends.
    ca = list(range(100, 112))
    cb = [c for c in range(102, 115) if c != 105][:12]
    write_trial(tmp_path, {"A": ca, "B": cb}, {"A": qa, "B": qb[: len(cb)]})
    mp = mapping_file(tmp_path, {"A": "pelvis", "B": "chest"})
    m = io.read_raw(tmp_path, mapping=mp)
    # Frames are the span where both recorded: 102..111.
    assert list(m.meta["packet_counter"]) == list(range(102, 112))
    missing = m.missing[:, m.skeleton.index("chest")]
    assert missing.tolist() == [c == 105 for c in range(102, 112)]
    assert not m.missing[:, m.skeleton.index("pelvis")].any()
    # Nothing was interpolated: the samples on either side of the gap are the file's.
    j = m.skeleton.index("chest")
    b_rows = {c: k for k, c in enumerate(cb)}
    for t, c in enumerate(range(102, 112)):
        if c != 105:
            assert same_rotation(m.orientations[t, j],
                                 qt.multiply(xsens_mt.ZUP_TO_YUP, qb[b_rows[c]]))


def test_packet_counter_wraps_at_16_bits(tmp_path):
    q = rotations(10, 4)
    counters = [65533, 65534, 65535, 0, 1, 2, 3, 4, 5, 6]
    write_trial(tmp_path, {"A": counters, "B": counters}, {"A": q, "B": q})
    m = io.read_raw(tmp_path, mapping=mapping_file(tmp_path, {"A": "pelvis", "B": "chest"}))
    assert m.n_frames == 10 and not m.missing.any()
    assert list(m.meta["packet_counter"]) == counters


def test_empty_orientation_cells_are_missing_frames(tmp_path):
    q = rotations(5, 5)
    q[2] = np.nan
    write_trial(tmp_path, {"A": range(5)}, {"A": q})
    m = io.read_raw(tmp_path, mapping=mapping_file(tmp_path, {"A": "pelvis"}))
    assert m.missing[:, 0].tolist() == [False, False, True, False, False]


def test_fps_override_and_missing_rate(tmp_path):
    q = rotations(4, 6)
    write_trial(tmp_path, {"A": range(4)}, {"A": q}, rate=None)
    mp = mapping_file(tmp_path, {"A": "pelvis"})
    with pytest.raises(InputError, match="Update Rate"):
        io.read_raw(tmp_path, mapping=mp)
    assert io.read_raw(tmp_path, mapping=mp, fps=40.0).fps == 40.0


def test_mapping_formats_agree(tmp_path):
    toml = imu_mapping.read_mapping(mapping_file(tmp_path, {"_00B42268": "torso_imu",
                                                            "00B42279": "b0"}))
    js = imu_mapping.read_mapping(mapping_file(tmp_path, {"00B42268": "chest",
                                                          "00B42279": "pelvis"}, "json"))
    xml = imu_mapping.read_mapping(DATA / "myIMUMappings.xml")
    for m in (toml, js, xml):
        assert m.segment_for("00B42268") == "chest"
        assert m.segment_for("_00B42279") == "pelvis"
    assert xml.trial_prefix == "MT_012005D6_009-001"
    assert xml.segment_for("00B4227C") == "right_upper_leg"
    assert xml.segment_for("00B421E6") == "left_foot"


def test_example_mapping_reads():
    example = Path(__file__).parents[1] / "examples" / "imu-mapping.toml"
    m = imu_mapping.read_mapping(example)
    assert sorted(m.sensors.values()) == sorted(
        ["chest", "pelvis", "right_upper_leg", "right_lower_leg", "left_upper_leg",
         "left_lower_leg", "right_foot", "left_foot"])
    assert io.read_raw(DATA, mapping=example).n_frames == 1000


@pytest.mark.parametrize("body,field,pattern", [
    ('[sensors]\n"A" = "elbow"\n', "sensors.A", "unknown segment"),
    ('[sensors]\n"A" = "pelvis"\n"B" = "pelvis"\n', "sensors.B", "two sensors"),
    ('[sensors]\n"A" = 3\n', "sensors.A", "must be a string"),
    ('sensors = 1\n', "sensors", "sensor id"),
])
def test_bad_mappings_name_the_field(tmp_path, body, field, pattern):
    path = tmp_path / "m.toml"
    path.write_text(body)
    with pytest.raises(InputError, match=pattern) as e:
        imu_mapping.read_mapping(path)
    assert e.value.field == field and str(path) in str(e.value)


def good_file(tmp_path: Path) -> Path:
    write_trial(tmp_path, {"A": range(6)}, {"A": rotations(6, 7)})
    return tmp_path / "MT_T1-001_A.txt"


def replace_line(path: Path, lineno: int, fn) -> None:
    lines = path.read_text().split("\n")
    lines[lineno - 1] = fn(lines[lineno - 1])
    path.write_text("\n".join(lines))


@pytest.mark.parametrize("edit,line,field,pattern", [
    # line 6 is the second sample (3 comments, header, first sample)
    (lambda s: s.replace("\t0.1\t", "\t0.1\t", 1).rsplit("\t", 1)[0] + "\tabc", 6,
     "Mat[3][3]", "not a number"),
    (lambda s: "\t".join(s.split("\t")[:5]), 6, None, "columns"),
    (lambda s: "00000" + s[5:], 6, "PacketCounter", "repeats"),
    (lambda s: "70000" + s[5:], 6, "PacketCounter", "0–65535"),
    (lambda s: "x" + s[1:], 6, "PacketCounter", "not a number"),
])
def test_bad_samples_name_line_and_column(tmp_path, edit, line, field, pattern):
    path = good_file(tmp_path)
    replace_line(path, line, edit)
    before = path.read_bytes()
    with pytest.raises(InputError, match=pattern) as e:
        io.read_raw(tmp_path, mapping=mapping_file(tmp_path, {"A": "pelvis"}))
    assert e.value.line == line and e.value.field == field
    assert str(path) in str(e.value)
    assert path.read_bytes() == before  # input never modified


def test_not_a_rotation_matrix(tmp_path):
    path = good_file(tmp_path)
    replace_line(path, 5, lambda s: "\t".join(s.split("\t")[:7] + ["2.0"] * 9))
    with pytest.raises(InputError, match="not a rotation") as e:
        xsens_mt.read_mt_file(path)
    assert e.value.line == 5


def test_missing_header_columns_and_files(tmp_path):
    path = tmp_path / "MT_T1-001_A.txt"
    path.write_text("// Update Rate: 100.0Hz\nPacketCounter\tAcc_X\n00001\t0.1\n")
    with pytest.raises(InputError, match="no orientation columns") as e:
        xsens_mt.read_mt_file(path)
    assert e.value.line == 2
    mp = mapping_file(tmp_path, {"A": "pelvis", "ZZ": "chest"})
    with pytest.raises(InputError, match="no file for sensor ZZ") as e:
        io.read_raw(tmp_path, mapping=mp)
    assert e.value.field == "ZZ"
    with pytest.raises(InputError, match="needs its parent"):
        io.read_raw(tmp_path, mapping=mapping_file(tmp_path, {"A": "right_lower_leg"}))


def test_cli_bad_input_exits_2_with_one_line(tmp_path):
    path = good_file(tmp_path)
    replace_line(path, 7, lambda s: s[:-3] + "zz")
    mp = mapping_file(tmp_path, {"A": "pelvis"})
    r = subprocess.run([sys.executable, "-m", "motionsphere", "calibrate", str(tmp_path),
                        "--mapping", str(mp), "-o", str(tmp_path / "x.npz")],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and f"{path}:7: field Mat[3][3]" in r.stderr
    assert not (tmp_path / "x.npz").exists()
