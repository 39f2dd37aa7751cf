"""OpenSim quaternion .sto tables: read, written, round trip, bad input."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from motionsphere import calibration, io
from motionsphere import quaternion as qt
from motionsphere.errors import InputError
from motionsphere.io import sto
from motionsphere.io.xsens_mt import ZUP_TO_YUP

DATA = Path(__file__).parent / "data" / "opensense"


def first_cell(path: Path, column: int) -> np.ndarray:
    lines = path.read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.strip() == "endheader")
    return np.array([float(x) for x in lines[k + 2].split("\t")[column].split(",")])


def test_reads_opensense_tables():
    m = io.read_raw(DATA / "myComplexTasksTrial_orientations.sto")
    assert m.fps == 100.0 and m.n_frames == 6
    assert set(m.skeleton.names) == {"pelvis", "right_upper_leg", "right_lower_leg",
                                     "left_upper_leg", "left_lower_leg", "right_foot",
                                     "left_foot"}
    assert m.meta["orientation_frames"] == "sensor"
    # cell w,x,y,z of the file (Z-up IMU world) → ours: W · q
    q = first_cell(DATA / "myComplexTasksTrial_orientations.sto", 1)  # pelvis_imu
    assert np.allclose(np.abs(m.orientations[0, 0] @ qt.multiply(ZUP_TO_YUP, q)), 1.0)
    # no DataRate line: the rate comes from the time column
    two = io.read_raw(DATA / "imuOrientations.sto")
    assert "DataRate" not in (DATA / "imuOrientations.sto").read_text()
    assert two.fps == 100.0 and two.n_frames == 2


def test_round_trip_is_exact_to_print_precision(tmp_path):
    m = io.read_raw(DATA / "myComplexTasksTrial_orientations.sto")
    out = io.write(m, tmp_path / "back.sto")
    again = io.read_raw(out[0])
    assert again.fps == m.fps and again.skeleton.names == m.skeleton.names
    assert np.max(np.abs(again.orientations - m.orientations)) < 1e-15
    assert np.allclose(again.meta["time"], m.meta["time"], atol=1e-12)
    assert (tmp_path / "back.sto").read_text().splitlines()[5].split("\t")[1] == "pelvis_imu"


def test_calibrated_capture_writes_its_sensors_back(tmp_path):
    """Calibrate, write .sto: the file holds the sensors as recorded (C_s applied back), so
    OpenSense's own calibration sees what it would have seen."""
    raw = io.read_raw(DATA, mapping=DATA / "myIMUMappings.xml")
    motion, _ = calibration.calibrate(raw)
    assert not np.allclose(np.abs(np.sum(motion.orientations * raw.orientations, -1)), 1.0)
    path = io.write(motion, tmp_path / "cal.sto")[0]
    back = io.read_raw(path)
    assert back.fps == 100.0
    assert np.allclose(np.abs(np.sum(back.orientations * raw.orientations, -1)), 1.0,
                       atol=1e-12)
    header = path.read_text().splitlines()[5].split("\t")
    assert header[:3] == ["time", "pelvis_imu", "torso_imu"]


def test_edit_writes_sto_from_the_command_line(tmp_path):
    raw = io.read_raw(DATA, mapping=DATA / "myIMUMappings.xml")
    motion, _ = calibration.calibrate(raw)
    io.write(motion, tmp_path / "cal.npz")
    r = subprocess.run([sys.executable, "-m", "motionsphere", "edit", str(tmp_path / "cal.npz"),
                        "-o", str(tmp_path / "ehmd.sto")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    back = io.read_raw(tmp_path / "ehmd.sto")
    pelvis = back.skeleton.index("pelvis")
    knee = back.skeleton.index("right_lower_leg")
    # the pelvis is not edited: its sensor is written as recorded; the shank's changed
    dot = np.abs(np.sum(back.orientations * raw.orientations, -1))
    assert np.allclose(dot[:, pelvis], 1.0, atol=1e-12)
    assert not np.allclose(dot[:, knee], 1.0, atol=1e-6)


def test_sto_is_not_read_as_a_capture(tmp_path):
    with pytest.raises(InputError, match="calibrate it first"):
        io.read(DATA / "imuOrientations.sto")


def good(tmp_path: Path) -> Path:
    path = tmp_path / "t.sto"
    path.write_text((DATA / "myComplexTasksTrial_orientations.sto").read_text())
    return path


def edit_line(path: Path, lineno: int, fn) -> None:
    lines = path.read_text().split("\n")
    lines[lineno - 1] = fn(lines[lineno - 1])
    path.write_text("\n".join(lines))


@pytest.mark.parametrize("lineno,fn,pattern,field", [
    (8, lambda s: s.replace(",", ",x", 1), "not a number", "pelvis_imu"),
    (9, lambda s: s.rsplit("\t", 1)[0], "cells, the header has", None),
    (9, lambda s: s.replace(",", ";", 1), "comma-separated", "pelvis_imu"),
    (9, lambda s: "0.5" + s[s.index("\t"):], "time steps by", "time"),
    (8, lambda s: s.split("\t", 1)[0] + "\t2,0,0,0\t" + s.split("\t", 2)[2], "norm 2.0000",
     "pelvis_imu"),
    (6, lambda s: s.replace("pelvis_imu", "spleen_imu"), "unknown sensor", "spleen_imu"),
    (2, lambda s: "DataType=Vec3", "only quaternion", None),
])
def test_bad_tables_name_line_and_field(tmp_path, lineno, fn, pattern, field):
    path = good(tmp_path)
    edit_line(path, lineno, fn)
    before = path.read_bytes()
    with pytest.raises(InputError, match=pattern) as e:
        sto.read_sto(path)
    assert e.value.line == lineno and e.value.field == field
    assert path.read_bytes() == before


def test_no_endheader(tmp_path):
    path = tmp_path / "t.sto"
    path.write_text("time\tpelvis_imu\n0\t1,0,0,0\n")
    with pytest.raises(InputError, match="endheader"):
        sto.read_sto(path)


def test_missing_cells_pass_through(tmp_path):
    path = good(tmp_path)
    edit_line(path, 8, lambda s: s.split("\t", 1)[0] + "\tnan,nan,nan,nan\t"
              + s.split("\t", 2)[2])
    m = sto.read_sto(path)
    assert m.missing.sum() == 1 and m.missing[1, m.skeleton.index("pelvis")]
    again = sto.read_sto(io.write(m, tmp_path / "again.sto")[0])
    assert again.missing[1, again.skeleton.index("pelvis")]


def test_written_sto_goes_through_opensense(tmp_path, monkeypatch):
    """OpenSense's shipped set-up (IMUPlacer on the first frame, IMU inverse kinematics) runs
    on an edited capture written as .sto, and its knee follows ours."""
    osim = pytest.importorskip("opensim")
    import shutil

    from motionsphere.edit import edit_motion

    raw = io.read_raw(DATA, mapping=DATA / "myIMUMappings.xml")
    motion, _ = calibration.calibrate(raw, frames=(0, 1))  # OpenSense's calibration frame
    edited = edit_motion(motion).motion
    for name in ("myIMUPlacer_Setup.xml", "myIMUIK_Setup.xml", "Rajagopal_2015.osim"):
        shutil.copy(DATA / name, tmp_path / name)
    io.write(edited, tmp_path / "MT_012005D6_009-001_orientations.sto")  # the set-up's name
    monkeypatch.chdir(tmp_path)
    osim.Logger.setLevelString("error")
    placer = osim.IMUPlacer("myIMUPlacer_Setup.xml")
    placer.run(False)
    placer.getCalibratedModel().printToXML("Rajagopal_2015_calibrated.osim")
    ik = osim.IMUInverseKinematicsTool("myIMUIK_Setup.xml")
    ik.set_time_range(0, 7.25)
    ik.set_time_range(1, 7.5)
    ik.set_report_errors(True)
    ik.run(False)
    mot = (tmp_path / "IKResults" / "ik_MT_012005D6_009-001_orientations.mot").read_text()
    lines = mot.splitlines()
    k = lines.index("endheader")
    labels = lines[k + 1].split("\t")
    rows = np.array([[float(x) for x in ln.split("\t")] for ln in lines[k + 2:] if ln.strip()])
    assert rows.shape[0] == 26 and np.all(np.isfinite(rows))
    frames = np.round(rows[:, 0] * 100).astype(int)
    sk = edited.skeleton
    for child, coord in (("right_lower_leg", "knee_angle_r"), ("left_lower_leg", "knee_angle_l")):
        q = qt.multiply(qt.conjugate(edited.segment(sk[child].parent)), edited.segment(child))
        d0, _h, n = sk.hinge_frame(child)
        w = qt.rotate(q, sk.bone_axes[sk.index(child)])
        ours = np.rad2deg(np.arctan2(w @ n, w @ d0))[frames]
        theirs = rows[:, labels.index(coord)]  # degrees, flexion positive
        assert np.sqrt(np.mean((ours - theirs) ** 2)) < 6.0, coord
