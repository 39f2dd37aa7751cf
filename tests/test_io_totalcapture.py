"""TotalCapture I/O: .sensors (plain, AuxFields), calibration algebra, ground truth."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motionsphere import io
from motionsphere import quaternion as qt
from motionsphere.errors import InputError
from motionsphere.io import totalcapture as tc
from motionsphere.motion import GroundTruth, Motion
from motionsphere.skeleton import Skeleton, totalcapture_skeleton

# Sensor order of a real TotalCapture file differs from our segment order on purpose.
FILE_ORDER = tc.IMU_NAMES


def _fmt(x: float, decimals: int) -> str:
    return f"{x:.{decimals}f}"


def make_capture(
    directory,
    n_frames: int = 4,
    *,
    aux: bool = False,
    seed: int = 0,
    decimals: int = 6,
    sep: str = "\t",
    newline: str = "\n",
    bom: bool = False,
    zero_sample: tuple[int, int] | None = None,
    stem: str = "s1_acting1",
    fixed: bool = False,
):
    """Hand-write a small capture the way TotalCapture's files look (6-decimal quaternions;
    channels with 6 significant digits, or with ``fixed`` the quaternions' decimals, the
    dataset's own layout that the reader's fast path takes)."""
    rng = np.random.default_rng(seed)
    quats = Rotation.random(n_frames * 13, random_state=seed).as_quat(scalar_first=True)
    quats = quats.reshape(n_frames, 13, 4)
    extra = rng.normal(size=(n_frames, 13, 9 if aux else 3)) * 4
    lines = [f"13{sep}{n_frames}"]
    for t in range(n_frames):
        lines.append(str(t + 1))
        for k, name in enumerate(FILE_ORDER):
            q = quats[t, k]
            if zero_sample == (t, k):
                q = np.zeros(4)
            nums = [_fmt(x, decimals) for x in q] + [
                _fmt(x, decimals) if fixed else f"{x:g}" for x in extra[t, k]]
            lines.append(sep.join([name, *nums]))
    text = newline.join(lines) + newline
    suffix = "_Xsens_AuxFields.sensors" if aux else "_Xsens.sensors"
    path = directory / f"{stem}{suffix}"
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.encode("ascii"))
    cal_rng = Rotation.random(26, random_state=seed + 100).as_quat()  # x y z w
    for kind, block in (("ref", cal_rng[:13]), ("bone", cal_rng[13:])):
        body = "".join(
            f"{name} " + " ".join(_fmt(x, 6) for x in block[k]) + "\n"
            for k, name in enumerate(FILE_ORDER)
        )
        (directory / f"{stem}_calib_imu_{kind}.txt").write_text(f"13\n{body}")
    return path


#: The documented round trip of a written quaternion: six decimals, then the reader's
#: normalization, give back a rotation within 2·10⁻⁶ rad (io.totalcapture.sensors_bytes).
SENSORS_ROUND_TRIP_RAD = 2e-6
#: Ground truth: six significant digits, orientation within 2·10⁻⁵ rad (write_ground_truth).
TRUTH_ROUND_TRIP_RAD = 2e-5


def _rotation_angles(a, b):
    """Angles (rad) between rotations a and b, sign-insensitive; NaN must match NaN."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    nan_a, nan_b = np.isnan(a).any(-1), np.isnan(b).any(-1)
    assert np.array_equal(nan_a, nan_b)
    a, b = a[~nan_a], b[~nan_a]
    cos = np.abs(np.sum(a * b, axis=-1)) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return 2 * np.arccos(np.minimum(cos, 1.0))


def _same_rotation(a, b, atol):
    """Distance between rotations regardless of quaternion sign; NaN must match NaN."""
    a, b = np.asarray(a), np.asarray(b)
    nan_a, nan_b = np.isnan(a).any(-1), np.isnan(b).any(-1)
    assert np.array_equal(nan_a, nan_b)
    ok = ~nan_a
    dot = np.abs(np.sum(a[ok] * b[ok], axis=-1))
    assert np.all(np.abs(1 - dot) <= atol), np.max(np.abs(1 - dot))


# ------------------------------------------------------------------ calibration algebra
def test_bone_orientation_matches_scipy_composition(tmp_path):
    path = make_capture(tmp_path, n_frames=5, seed=3)
    motion = io.read(path)
    raw = tc.read_sensors(path)
    ref = tc.read_calibration(tc.calibration_paths(path)[0])
    bone = tc.read_calibration(tc.calibration_paths(path)[1])
    skel = motion.skeleton
    for k, imu in enumerate(raw.sensors):
        r_ref = Rotation.from_quat(ref[imu], scalar_first=True)
        r_bone = Rotation.from_quat(bone[imu], scalar_first=True)
        r_imu = Rotation.from_quat(raw.quaternions[:, k], scalar_first=True)  # normalizes
        expected = (r_ref * r_imu * r_bone.inv()).as_quat(scalar_first=True)
        got = motion.orientations[:, skel.index(tc.IMU_TO_SEGMENT[imu])]
        _same_rotation(got, expected, 1e-14)
    # meta keeps the calibration (scalar first) for writers and synth
    cal = motion.meta["calibration"]
    assert set(cal) == {"ref", "bone"} and set(cal["ref"]) == set(tc.IMU_NAMES)
    np.testing.assert_allclose(np.abs(np.dot(cal["ref"]["Head"], ref["Head"])), 1.0, atol=1e-15)


def test_calibration_file_is_scalar_last(tmp_path):
    p = tmp_path / "c.txt"
    p.write_text("1\nHead 0.0 0.0 0.7071068 0.7071068\n")  # 90° about z, scalar last
    q = tc.read_calibration(p)["Head"]
    np.testing.assert_allclose(q, [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-7)


def test_write_applies_inverse_calibration(tmp_path):
    """A synthetic motion with a non-identity calibration: R_imu = R_ref⁻¹ R_bone R_bc."""
    skel = totalcapture_skeleton()
    rots = Rotation.random(6 * 13, random_state=7).as_quat(scalar_first=True).reshape(6, 13, 4)
    cal_q = Rotation.random(26, random_state=8).as_quat(scalar_first=True)
    calibration = {
        "ref": {imu: cal_q[k].tolist() for k, imu in enumerate(tc.IMU_NAMES)},
        "bone": {imu: cal_q[13 + k].tolist() for k, imu in enumerate(tc.IMU_NAMES)},
    }
    motion = Motion(rots, skeleton=skel, meta={"calibration": calibration},
                    channels={"acc": np.arange(6 * 13 * 3, dtype=float).reshape(6, 13, 3)})
    files = io.write(motion, tmp_path / "s9_x_Xsens.sensors")
    assert [f.name for f in files] == [
        "s9_x_Xsens.sensors", "s9_x_calib_imu_ref.txt", "s9_x_calib_imu_bone.txt"]
    raw = tc.read_sensors(files[0])
    k = raw.sensors.index("L_LowArm")
    r_ref = Rotation.from_quat(cal_q[k], scalar_first=True)
    r_bc = Rotation.from_quat(cal_q[13 + k], scalar_first=True)
    r_bone = Rotation.from_quat(rots[:, skel.index("left_lower_arm")], scalar_first=True)
    expected = (r_ref.inv() * r_bone * r_bc).as_quat(scalar_first=True)
    assert _rotation_angles(raw.quaternions[:, k], expected).max() <= SENSORS_ROUND_TRIP_RAD
    # Printed as the dataset prints them: six decimals, each within half a unit of the last.
    sign = np.sign(np.sum(raw.quaternions[:, k] * expected, axis=-1))[:, None]
    assert np.abs(raw.quaternions[:, k] - sign * expected).max() <= 5e-7 * (1 + 1e-9)
    line = files[0].read_text().splitlines()[2].split("\t")
    assert all(len(f.split(".")[1]) == 6 for f in line[1:])
    back = io.read(files[0])
    assert _rotation_angles(back.orientations, rots).max() <= SENSORS_ROUND_TRIP_RAD
    np.testing.assert_array_equal(back.channels["acc"], motion.channels["acc"])
    # Identity calibration when the motion has none.
    plain = Motion(rots, skeleton=skel)
    io.write(plain, tmp_path / "s8_x_Xsens.sensors")
    assert tc.read_calibration(tmp_path / "s8_x_calib_imu_ref.txt")["Head"].tolist() == [
        1.0, 0.0, 0.0, 0.0]


# ------------------------------------------------------------------ byte-exact round trips
@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"aux": True},
        {"sep": " "},
        {"newline": "\r\n"},
        {"bom": True, "newline": "\r\n", "aux": True},
        {"decimals": 4, "zero_sample": (1, 5)},
    ],
    ids=["plain", "auxfields", "spaces", "crlf", "bom-crlf-aux", "4dec-missing"],
)
def test_unedited_capture_written_back_byte_for_byte(tmp_path, kwargs):
    src = make_capture(tmp_path, **kwargs)
    motion = io.read(src)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    files = io.write(motion, out_dir / src.name)
    for f in files:
        assert f.read_bytes() == (tmp_path / f.name).read_bytes(), f.name
    assert not list(out_dir.glob(".*tmp"))  # no temporary files left


def test_channels_and_missing_samples(tmp_path):
    src = make_capture(tmp_path, aux=True, zero_sample=(2, 0))
    motion = io.read(src)
    raw = tc.read_sensors(src)
    skel = motion.skeleton
    head = skel.index("head")
    assert np.isnan(motion.orientations[2, head]).all()  # all-zero quaternion = missing
    assert motion.missing.sum() == 1
    for name, arr in (("acc", raw.acc), ("gyro", raw.gyro), ("mag", raw.mag)):
        ch = motion.channels[name]
        assert ch.shape == (motion.n_frames, 13, 3)
        for k, imu in enumerate(raw.sensors):
            np.testing.assert_array_equal(ch[:, skel.index(tc.IMU_TO_SEGMENT[imu])], arr[:, k])


def test_edited_segment_changes_only_its_quaternion_text(tmp_path):
    src = make_capture(tmp_path, n_frames=3)
    motion = io.read(src)
    edited = motion.copy()
    j = edited.skeleton.index("right_lower_leg")
    rot = qt.from_axis_angle(np.array([1.0, 0, 0]), 0.3)
    edited.orientations[1, j] = qt.multiply(edited.orientations[1, j], rot)
    before = motion.orientations.copy()
    files = io.write(edited, tmp_path / "out_Xsens.sensors")
    np.testing.assert_array_equal(motion.orientations, before)  # inputs untouched
    old_lines = src.read_text().splitlines()
    new_lines = files[0].read_text().splitlines()
    assert len(old_lines) == len(new_lines)
    diff = [i for i, (a, b) in enumerate(zip(old_lines, new_lines, strict=True)) if a != b]
    assert len(diff) == 1
    old_f, new_f = old_lines[diff[0]].split("\t"), new_lines[diff[0]].split("\t")
    assert old_f[0] == new_f[0] == "R_LowLeg"
    assert old_f[5:] == new_f[5:]  # accelerations keep their text
    assert old_f[1:5] != new_f[1:5]
    back = io.read(files[0])
    assert _rotation_angles(back.orientations, edited.orientations).max() <= SENSORS_ROUND_TRIP_RAD
    # Unchanged segments come back bit for bit.
    mask = np.ones(back.orientations.shape[:2], bool)
    mask[1, j] = False
    np.testing.assert_array_equal(back.orientations[mask], motion.orientations[mask])
    # Calibration files unchanged.
    for kind in ("ref", "bone"):
        assert (tmp_path / f"out_calib_imu_{kind}.txt").read_bytes() == (
            tmp_path / f"s1_acting1_calib_imu_{kind}.txt").read_bytes()


def test_edited_channel_and_calibration(tmp_path):
    src = make_capture(tmp_path, n_frames=3)
    motion = io.read(src)
    m = motion.copy()
    m.channels = {k: v.copy() for k, v in motion.channels.items()}
    m.channels["acc"][0, 0, 0] = 1.25
    cal = {"ref": dict(motion.meta["calibration"]["ref"]),
           "bone": dict(motion.meta["calibration"]["bone"])}
    cal["bone"]["Pelvis"] = [1.0, 0.0, 0.0, 0.0]
    m.meta = dict(motion.meta, calibration=cal)
    files = io.write(m, tmp_path / "e_Xsens.sensors")
    back = io.read(files[0])
    assert back.channels["acc"][0, 0, 0] == 1.25
    _same_rotation(back.orientations, motion.orientations, 1e-12)
    assert back.meta["calibration"]["bone"]["Pelvis"] == [1.0, 0.0, 0.0, 0.0]


def test_sliced_frames_are_written_canonically(tmp_path):
    motion = io.read(make_capture(tmp_path, n_frames=5, aux=True))
    part = motion.frames(slice(1, 3))
    files = io.write(part, tmp_path / "cut_Xsens_AuxFields.sensors")
    text = files[0].read_text()
    assert text.startswith("13\t2\n1\n")
    back = io.read(files[0])
    assert _rotation_angles(back.orientations, part.orientations).max() <= SENSORS_ROUND_TRIP_RAD
    # Channels are written with six decimals too.
    np.testing.assert_allclose(back.channels["gyro"], part.channels["gyro"], rtol=0,
                               atol=5e-7 * (1 + 1e-9))


def test_npz_round_trip_keeps_byte_exact_sensors(tmp_path):
    src = make_capture(tmp_path, n_frames=3)
    motion = io.read(src)
    io.write(motion, tmp_path / "m.npz")
    again = io.read(tmp_path / "m.npz")
    out = tmp_path / "o"
    out.mkdir()
    files = io.write(again, out / src.name)
    assert files[0].read_bytes() == src.read_bytes()


def test_skeleton_without_a_segment(tmp_path):
    src = make_capture(tmp_path, n_frames=2)
    full = totalcapture_skeleton()
    skel = Skeleton([s for s in full.segments if s.name != "head"], name="headless")
    motion = io.read(src, skeleton=skel)
    assert motion.orientations.shape == (2, 12, 4)
    assert "Head" in motion.meta["totalcapture"]["unmapped_sensors"]
    (tmp_path / "h").mkdir()
    files = io.write(motion, tmp_path / "h" / src.name)
    assert files[0].read_bytes() == src.read_bytes()  # head kept from the original text


def test_missing_calibration_file_names_it(tmp_path):
    src = make_capture(tmp_path)
    (tmp_path / "s1_acting1_calib_imu_bone.txt").unlink()
    with pytest.raises(InputError) as e:
        io.read(src)
    assert "s1_acting1_calib_imu_bone.txt" in str(e.value)


def test_calibration_paths_by_name(tmp_path):
    for name in ("s2_walking1_Xsens.sensors", "s2_walking1_Xsens_AuxFields.sensors"):
        ref, bone = tc.calibration_paths(tmp_path / name)
        assert ref.name == "s2_walking1_calib_imu_ref.txt"
        assert bone.name == "s2_walking1_calib_imu_bone.txt"


# ------------------------------------------------------------------ mapping tables
def test_mapping_tables():
    skel = totalcapture_skeleton()
    assert set(tc.IMU_TO_SEGMENT.values()) == set(skel.names)
    assert len(tc.VICON_JOINTS) == 21 and len(set(tc.VICON_JOINTS)) == 21
    assert set(tc.SEGMENT_TO_VICON) == set(skel.names)
    assert tc.SEGMENT_TO_VICON["right_lower_leg"] == "RightLeg"
    assert tc.SEGMENT_TO_VICON["chest"] == "Spine3"
    assert set(tc.EXTRA_VICON_JOINTS) == {
        "Spine", "Spine1", "Spine2", "Neck", "RightShoulder", "LeftShoulder", "RightHand",
        "LeftHand"}


# ------------------------------------------------------------------ ground truth
def _write_gt(directory, n_frames=3, seed=0):
    rng = np.random.default_rng(seed)
    ori = Rotation.random(n_frames * 21, random_state=seed).as_quat().reshape(n_frames, 21, 4)
    pos = rng.uniform(-60, 60, size=(n_frames, 21, 3)).round(4)  # inches
    header = "\t".join(tc.VICON_JOINTS)

    def body(values):
        return "".join(
            "\t".join(" ".join(f"{x:.6f}" if values is ori else f"{x:.4f}" for x in g)
                      for g in frame) + "\n"
            for frame in values
        )

    (directory / "gt_skel_gbl_ori.txt").write_text(header + "\n" + body(ori))
    (directory / "gt_skel_gbl_pos.txt").write_text(header + "\n" + body(pos))
    return ori, pos


def test_ground_truth_inches_to_metres_and_mapping(tmp_path):
    ori, pos = _write_gt(tmp_path)
    truth = io.read_truth(tmp_path)
    skel = truth.motion.skeleton
    j = {n: k for k, n in enumerate(tc.VICON_JOINTS)}
    np.testing.assert_allclose(truth.motion.root_positions, pos[:, j["Hips"]] * 0.0254,
                               rtol=0, atol=1e-15)
    knee = skel.index("right_lower_leg")
    np.testing.assert_allclose(truth.joints[:, knee], pos[:, j["RightLeg"]] * 0.0254, atol=1e-15)
    np.testing.assert_allclose(truth.ends[:, knee], pos[:, j["RightFoot"]] * 0.0254, atol=1e-15)
    np.testing.assert_allclose(truth.ends[:, skel.index("chest")], pos[:, j["Head"]] * 0.0254)
    assert np.isnan(truth.ends[:, skel.index("head")]).all()
    assert np.isnan(truth.ends[:, skel.index("left_foot")]).all()
    np.testing.assert_allclose(truth.extra_joints["Neck"], pos[:, j["Neck"]] * 0.0254)
    q = truth.motion.orientations[:, skel.index("left_lower_arm")]
    _same_rotation(q, qt.from_xyzw(ori[:, j["LeftForeArm"]]), 1e-11)
    # A known value: 100 inches is 2.54 m.
    assert abs(100 * tc.INCH - 2.54) < 1e-15


def test_ground_truth_round_trip(tmp_path):
    _write_gt(tmp_path)
    truth = io.read_truth(tmp_path)
    out = tmp_path / "out"
    written = io.write_truth(truth, out)
    assert {p.name for p in written} == {"gt_skel_gbl_ori.txt", "gt_skel_gbl_pos.txt",
                                         "truth.npz"}
    again = io.read_truth(out)
    angles = _rotation_angles(again.motion.orientations, truth.motion.orientations)
    assert angles.max() <= TRUTH_ROUND_TRIP_RAD
    # Six significant digits: within 5·10⁻⁶ relative of each coordinate (inches on disk).
    np.testing.assert_allclose(again.joints, truth.joints, rtol=5e-6, atol=2e-10)
    np.testing.assert_allclose(again.ends, truth.ends, rtol=5e-6, atol=2e-10)
    for name, arr in truth.extra_joints.items():
        np.testing.assert_allclose(again.extra_joints[name], arr, rtol=5e-6, atol=2e-10)
    np.testing.assert_array_equal(again.motion.channels["extra_orientations"].shape, (3, 8, 4))
    # the NPZ copy is exact
    exact = io.read_truth(out / "truth.npz")
    np.testing.assert_array_equal(exact.joints, truth.joints)


def test_ground_truth_without_extras_derives_them(tmp_path):
    skel = totalcapture_skeleton()
    n = 2
    rng = np.random.default_rng(1)
    joints = rng.normal(size=(n, 13, 3))
    ends = rng.normal(size=(n, 13, 3))
    rots = Rotation.random(n * 13, random_state=2).as_quat(scalar_first=True).reshape(n, 13, 4)
    truth = GroundTruth(Motion(rots, skeleton=skel, root_positions=joints[:, 0]), joints, ends)
    io.write_truth(truth, tmp_path)
    back = io.read_truth(tmp_path)
    hips, spine3 = joints[:, skel.index("pelvis")], joints[:, skel.index("chest")]
    tol = {"rtol": 5e-6, "atol": 2e-10}  # six significant digits on disk
    np.testing.assert_allclose(back.extra_joints["Spine1"], 0.5 * (hips + spine3), **tol)
    np.testing.assert_allclose(back.extra_joints["Spine"], hips + 0.25 * (spine3 - hips), **tol)
    np.testing.assert_allclose(
        back.extra_joints["RightShoulder"],
        0.5 * (spine3 + joints[:, skel.index("right_upper_arm")]), **tol)
    np.testing.assert_allclose(back.extra_joints["LeftHand"],
                               ends[:, skel.index("left_lower_arm")], **tol)
    neck_q = back.motion.channels["extra_orientations"][:, tc.EXTRA_VICON_JOINTS.index("Neck")]
    assert _rotation_angles(neck_q, rots[:, skel.index("chest")]).max() <= TRUTH_ROUND_TRIP_RAD
    text = (tmp_path / "gt_skel_gbl_pos.txt").read_text().splitlines()
    assert text[0].split("\t") == list(tc.VICON_JOINTS)
    assert len(text[1].split("\t")) == 21 and len(text[1].split("\t")[0].split(" ")) == 3
    # Hips in inches
    hips_in = np.array(text[1].split("\t")[0].split(" "), float)
    np.testing.assert_allclose(hips_in * 0.0254, joints[0, 0], rtol=5e-6, atol=2e-10)
    digits = [len(x.lstrip("-").replace(".", "").lstrip("0")) for x in text[1].split()]
    assert max(digits) <= 6 and "e" not in text[1]


def test_ground_truth_frame_mismatch(tmp_path):
    _write_gt(tmp_path)
    p = tmp_path / "gt_skel_gbl_pos.txt"
    p.write_text("\n".join(p.read_text().splitlines()[:-1]) + "\n")
    with pytest.raises(InputError, match="gt_skel_gbl_pos.txt:"):
        io.read_truth(tmp_path)


def test_ground_truth_header_in_another_order(tmp_path):
    ori, pos = _write_gt(tmp_path, n_frames=2)
    order = list(range(21))[::-1]
    header = "\t".join(tc.VICON_JOINTS[k] for k in order)
    for name, values, fmt in (("gt_skel_gbl_ori.txt", ori, "{:.6f}"),
                              ("gt_skel_gbl_pos.txt", pos, "{:.4f}")):
        body = "".join("\t".join(" ".join(fmt.format(x) for x in frame[k]) for k in order)
                       + "\n" for frame in values)
        (tmp_path / name).write_text(header + "\n" + body)
    truth = io.read_truth(tmp_path)
    j = tc.VICON_JOINTS.index("LeftLeg")
    np.testing.assert_allclose(truth.joints[:, truth.motion.skeleton.index("left_lower_leg")],
                               pos[:, j] * tc.INCH, atol=1e-15)


# ------------------------------------------------------------------ capture rate sidecar
def test_rate_sidecar_keeps_a_100_hz_capture_at_100_hz(tmp_path):
    skel = totalcapture_skeleton()
    rots = Rotation.random(5 * 13, random_state=3).as_quat(scalar_first=True).reshape(5, 13, 4)
    files = io.write(Motion(rots, fps=100.0, skeleton=skel), tmp_path / "a_Xsens.sensors")
    assert files[-1] == tmp_path / "a_Xsens.sensors.fps"
    assert files[-1].read_text() == "100\n"
    back = io.read(files[0])
    assert back.fps == 100.0
    again = io.write(back, tmp_path / "b_Xsens.sensors")  # through another write
    assert io.read(again[0]).fps == 100.0
    assert io.read(again[0], fps=50).fps == 50.0  # the --fps override wins
    (tmp_path / "n.npz").unlink(missing_ok=True)
    io.write(back, tmp_path / "n.npz")
    assert io.read(tmp_path / "n.npz").fps == 100.0
    assert io.read(tmp_path / "n.npz", fps=25).fps == 25.0


def test_no_sidecar_means_60_hz_and_none_is_left_stale(tmp_path):
    skel = totalcapture_skeleton()
    rots = np.tile(skel.rest, (3, 1, 1))
    files = io.write(Motion(rots, fps=60.0, skeleton=skel), tmp_path / "c_Xsens.sensors")
    assert not tc.rate_path(files[0]).exists() and len(files) == 3
    assert io.read(files[0]).fps == 60.0
    tc.rate_path(files[0]).write_text("120\n")
    assert io.read(files[0]).fps == 120.0
    files = io.write(Motion(rots, fps=60.0, skeleton=skel), files[0])
    assert tc.rate_path(files[0]).read_text() == "60\n"  # rewritten, not left saying 120


@pytest.mark.parametrize("text", ["", "fast\n", "0\n", "-5\n", "nan\n", "inf\n"])
def test_bad_rate_sidecar_names_it(tmp_path, text):
    src = make_capture(tmp_path, n_frames=2)
    tc.rate_path(src).write_text(text)
    with pytest.raises(InputError) as e:
        io.read(src)
    assert str(tc.rate_path(src)) in str(e.value) and e.value.line == 1


def test_bad_fps_override(tmp_path):
    src = make_capture(tmp_path, n_frames=2)
    with pytest.raises(InputError, match="--fps"):
        io.read(src, fps=0.0)


# ------------------------------------------------------------------ fast path = general path
@pytest.mark.parametrize("kwargs", [{}, {"aux": True}, {"decimals": 4}, {"n_frames": 1}])
def test_fast_path_gives_the_general_parsers_bits(tmp_path, kwargs):
    """The dataset's own layout goes through the fast path; the values must be bitwise those of
    the general tokenizer (which also parses every other layout)."""
    src = make_capture(tmp_path, seed=4, fixed=True, **kwargs)
    data = src.read_bytes()
    fast = tc._parse_sensors_fast(data)
    assert fast is not None
    slow, _ = tc._parse_sensors_tokens(src, data)
    for name in ("quaternions", "acc", "gyro", "mag", "frame_numbers"):
        a, b = getattr(fast, name), getattr(slow, name)
        if a is None:
            assert b is None
            continue
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(np.signbit(a), np.signbit(b))
    assert fast.sensors == slow.sensors


@pytest.mark.parametrize(
    "mutate",
    [
        lambda t: t.replace("\t", " ", 1),                   # spaces: general layout
        lambda t: t.replace("\n", "\r\n"),                   # CRLF
        lambda t: t.replace("0.", "0.0", 1),                 # a field with 7 decimals
        lambda t: t.replace("\t-", "\t- ", 1),               # a stray space
        lambda t: t.replace("\t0.", "\tnan\t0.", 1),       # nan: a missing sample
        lambda t: t.replace("\t0.", "\t1e0.", 1),           # an exponent
        lambda t: t.replace("Head", "Hoad", 1),              # unknown sensor
        lambda t: t.rsplit("\n", 3)[0] + "\n",               # truncated
    ],
)
def test_fast_path_declines_anything_else(tmp_path, mutate):
    text = make_capture(tmp_path, n_frames=3, fixed=True).read_text()
    assert tc._parse_sensors_fast(text.encode("ascii")) is not None
    assert tc._parse_sensors_fast(mutate(text).encode("ascii")) is None


def test_edit_of_an_edited_file_changes_nothing_beyond_the_bound(tmp_path):
    from motionsphere.edit import edit_motion

    src = make_capture(tmp_path, n_frames=40, seed=5, fixed=True)
    once = io.write(edit_motion(io.read(src)).motion, tmp_path / "once_Xsens.sensors")
    read_once = io.read(once[0])
    twice = io.write(edit_motion(read_once).motion, tmp_path / "twice_Xsens.sensors")
    read_twice = io.read(twice[0])
    # Editing the rounded rotations again moves them by no more than the documented bound:
    # the rounding plus the near-extension twist's largest gain on it, (7.5 + 1) x 2e-6 rad
    # (docs/formats.md).
    angles = _rotation_angles(read_twice.orientations, read_once.orientations)
    assert angles.max() <= 8.5 * SENSORS_ROUND_TRIP_RAD
    a = once[0].read_text().splitlines()
    b = twice[0].read_text().splitlines()
    assert len(a) == len(b) and a[:2] == b[:2]
    assert all(x.split("\t")[0] == y.split("\t")[0] and x.split("\t")[5:] == y.split("\t")[5:]
               for x, y in zip(a[2:], b[2:], strict=True))


def test_synth_at_100_hz_stays_100_hz_through_edit(tmp_path):
    """The rate travels with the files: synth --fps 100 → edit → .sensors and .npz."""
    from motionsphere.cli import main

    assert main(["synth", "-o", str(tmp_path / "cap"), "--fps", "100", "--seconds", "1"]) == 0
    src = tmp_path / "cap" / "s1_walk_Xsens.sensors"
    assert tc.rate_path(src).read_text() == "100\n" and io.read(src).fps == 100.0
    for out in (tmp_path / "e_Xsens.sensors", tmp_path / "e.npz"):
        assert main(["edit", str(src), "-o", str(out)]) == 0
        assert io.read(out).fps == 100.0
    assert main(["edit", str(src), "-o", str(tmp_path / "f.npz"), "--fps", "50"]) == 0
    assert io.read(tmp_path / "f.npz").fps == 50.0


def test_ground_truth_fast_path_has_the_general_bits_or_declines(tmp_path):
    """The one compiled pass over a truth file gives the general tokenizer's values; a byte out
    of its layout anywhere (two blanks, a trailing blank, a blank line, a short last line, a
    number it does not take) sends the file to the general path."""
    from motionsphere.io import totalcapture_truth as tt

    _write_gt(tmp_path)
    io.write_truth(io.read_truth(tmp_path), tmp_path / "w")  # as the writer lays it out
    for name, group in (("gt_skel_gbl_ori.txt", 4), ("gt_skel_gbl_pos.txt", 3)):
        data = (tmp_path / "w" / name).read_bytes()
        fast = tt._parse_gt_fast(data, group)
        assert fast is not None
        tok = tt.TextTokens(tmp_path / name, data)
        general = tok.numbers(skip=np.arange(21), what="value").reshape(fast[1].shape)
        assert np.array_equal(fast[1].view(np.int64), general.view(np.int64))
        assert tt._parse_gt_fast(data.rstrip(b"\n"), group) is not None
        last = data.rstrip(b"\n").rsplit(b" ", 1)[0]
        body = data.index(b"\n") + 1
        first = data.index(b" ", body)  # the first number of frame 1 is data[body:first]
        for bad in (data.replace(b" ", b"  ", 1), data.replace(b"\n", b" \n", 2),
                    data + b"\n", last + b"\n", data[:body] + b"+" + data[body:],
                    data[:body] + b"nan" + data[first:]):
            assert tt._parse_gt_fast(bad, group) is None, bad[-40:]
