"""Round trips of every format (hypothesis, NaN samples included), BVH layout, atomic writes."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from motionsphere import io
from motionsphere import quaternion as qt
from motionsphere.errors import InputError
from motionsphere.io import bvh, npz
from motionsphere.io.atomic import atomic_write
from motionsphere.motion import GroundTruth, Motion
from motionsphere.skeleton import Skeleton, totalcapture_skeleton

SKEL = totalcapture_skeleton()
FPS = [24.0, 25.0, 29.97, 30.0, 50.0, 59.94, 60.0, 100.0, 120.0, 240.0]


def random_motion(seed: int, n_frames: int, nan_fraction: float = 0.0, fps: float = 60.0,
                  root: bool = True, channels: bool = True) -> Motion:
    rng = np.random.default_rng(seed)
    q = Rotation.random(max(n_frames * len(SKEL), 1), random_state=seed).as_quat(
        scalar_first=True)[: n_frames * len(SKEL)].reshape(n_frames, len(SKEL), 4)
    q[rng.random(q.shape[:2]) < nan_fraction] = np.nan
    chans = {"acc": rng.normal(size=(n_frames, len(SKEL), 3))} if channels else {}
    return Motion(q, fps=fps, skeleton=SKEL, channels=chans,
                  root_positions=rng.normal(size=(n_frames, 3)) if root else None,
                  meta={"subject": "s1", "numbers": [1.5, 2], "arr": np.arange(3.0)})


def rotation_error(a: np.ndarray, b: np.ndarray) -> float:
    """Max angle (rad) between matching rotations; NaN positions must coincide."""
    nan_a, nan_b = np.isnan(a).any(-1), np.isnan(b).any(-1)
    assert np.array_equal(nan_a, nan_b)
    if (~nan_a).sum() == 0:
        return 0.0
    return float(np.max(qt.angle_between(a[~nan_a], b[~nan_a])))


motions = st.builds(
    random_motion,
    seed=st.integers(0, 2**31 - 1),
    n_frames=st.integers(0, 12),
    nan_fraction=st.sampled_from([0.0, 0.1, 0.5]),
    fps=st.sampled_from(FPS),
    root=st.booleans(),
)
fast = settings(max_examples=25, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


@fast
@given(motion=motions)
def test_npz_round_trip_is_exact(tmp_path, motion):
    io.write(motion, tmp_path / "m.npz")
    back = io.read(tmp_path / "m.npz")
    np.testing.assert_array_equal(back.orientations, motion.orientations)
    assert back.fps == motion.fps
    assert back.skeleton.segments == motion.skeleton.segments
    assert back.skeleton.name == motion.skeleton.name
    if motion.root_positions is None:
        assert back.root_positions is None
    else:
        np.testing.assert_array_equal(back.root_positions, motion.root_positions)
    assert back.channels.keys() == motion.channels.keys()
    for k in motion.channels:
        np.testing.assert_array_equal(back.channels[k], motion.channels[k])
    assert back.meta["subject"] == "s1" and back.meta["numbers"] == [1.5, 2]
    np.testing.assert_array_equal(back.meta["arr"], np.arange(3.0))


@fast
@given(motion=motions)
def test_csv_round_trip_is_exact(tmp_path, motion):
    io.write(motion, tmp_path / "m.csv")
    back = io.read(tmp_path / "m.csv")
    np.testing.assert_array_equal(back.orientations, motion.orientations)
    if motion.n_frames >= 2:
        assert back.fps == motion.fps
    if motion.root_positions is None or motion.n_frames == 0:
        assert back.root_positions is None
    else:
        np.testing.assert_array_equal(back.root_positions, motion.root_positions)


@fast
@given(motion=motions)
def test_bvh_round_trip(tmp_path, motion):
    io.write(motion, tmp_path / "m.bvh")
    back = io.read(tmp_path / "m.bvh")
    assert rotation_error(back.orientations, motion.orientations) < 1e-9
    root = np.zeros((motion.n_frames, 3)) if motion.root_positions is None \
        else motion.root_positions
    np.testing.assert_allclose(back.root_positions, root, rtol=0, atol=1e-9)
    assert back.fps == motion.fps
    np.testing.assert_allclose(back.skeleton.lengths, SKEL.lengths, rtol=0, atol=1e-12)
    np.testing.assert_allclose(back.skeleton.offsets(), SKEL.offsets(), rtol=0, atol=1e-12)


@fast
@given(motion=motions)
def test_sensors_round_trip(tmp_path, motion):
    files = io.write(motion, tmp_path / "s1_x_Xsens.sensors")
    back = io.read(files[0])
    # Six decimals on disk: the documented round trip of io.totalcapture.sensors_bytes.
    assert rotation_error(back.orientations, motion.orientations) < 2e-6
    if motion.channels:
        np.testing.assert_allclose(back.channels["acc"], motion.channels["acc"], rtol=0,
                                   atol=5e-7 * (1 + 1e-9))
    # Writing what was read reproduces the files byte for byte.
    out = tmp_path / "again"
    out.mkdir(exist_ok=True)
    for a, b in zip(files, io.write(back, out / files[0].name), strict=True):
        assert a.read_bytes() == b.read_bytes()


def test_writers_never_modify_inputs(tmp_path):
    motion = random_motion(1, 5, nan_fraction=0.2)
    snapshot = motion.copy()
    meta_keys = set(motion.meta)
    for suffix in (".npz", ".csv", ".bvh", ".sensors"):
        io.write(motion, tmp_path / f"m{suffix}")
    np.testing.assert_array_equal(motion.orientations, snapshot.orientations)
    np.testing.assert_array_equal(motion.root_positions, snapshot.root_positions)
    np.testing.assert_array_equal(motion.channels["acc"], snapshot.channels["acc"])
    assert set(motion.meta) == meta_keys


def test_write_returns_paths_and_csv_header(tmp_path):
    motion = random_motion(2, 3)
    motion.orientations[1, 2] = np.nan
    (path,) = io.write(motion, tmp_path / "m.csv")
    lines = path.read_text().splitlines()
    head = lines[0].split(",")
    assert head[:9] == ["frame", "time", "root_x", "root_y", "root_z",
                        "pelvis_w", "pelvis_x", "pelvis_y", "pelvis_z"]
    assert len(head) == 5 + 4 * 13
    row = lines[2].split(",")
    assert row[0] == "1" and float(row[1]) == 1 / 60
    assert row[5 + 8 : 5 + 12] == ["", "", "", ""]  # NaN = empty cells
    assert float(row[5]) == motion.orientations[1, 0, 0]  # repr-exact


# ------------------------------------------------------------------ BVH specifics
def test_bvh_hierarchy_and_attention_pose(tmp_path):
    rest = Motion(np.tile(SKEL.rest, (2, 1, 1)), skeleton=SKEL)
    (path,) = io.write(rest, tmp_path / "rest.bvh")
    text = path.read_text()
    assert text.startswith("HIERARCHY\nROOT pelvis\n{\n\tOFFSET 0.000000 0.000000 0.000000\n"
                           "\tCHANNELS 6 Xposition Yposition Zposition "
                           "Zrotation Xrotation Yrotation\n")
    assert text.count("CHANNELS 3 Zrotation Xrotation Yrotation") == 12
    assert text.count("End Site") == 5  # leaves: forearms, head, feet
    assert "Frames: 2\nFrame Time: 0.016666666666666666\n" in text
    frames = text.split("Frame Time: 0.016666666666666666\n")[1].splitlines()
    values = np.array([line.split() for line in frames], float)
    assert values.shape == (2, 3 + 13 * 3)
    np.testing.assert_allclose(values, 0.0, atol=1e-12)  # zero rotation = attention pose
    # OFFSETs in metres, world-aligned: the right knee sits 0.43 m below the hip.
    block = text[text.index("JOINT right_lower_leg"):]
    offset = [float(x) for x in re.search(r"OFFSET (\S+) (\S+) (\S+)", block).groups()]
    np.testing.assert_allclose(offset, [0.0, -0.43, 0.0], atol=1e-15)


def test_bvh_euler_angles_are_intrinsic_zxy(tmp_path):
    q = np.tile(SKEL.rest, (1, 1, 1))
    r = Rotation.from_euler("ZXY", [30.0, 20.0, 10.0], degrees=True)
    root_q = (r * Rotation.from_quat(SKEL.rest[0], scalar_first=True)).as_quat(scalar_first=True)
    q[0, 0] = root_q
    # keep the other segments at rest *relative* to the pelvis so only the root channels move
    for i in range(1, len(SKEL)):
        q[0, i] = qt.multiply(root_q, qt.multiply(qt.conjugate(SKEL.rest[0]), SKEL.rest[i]))
    (path,) = io.write(Motion(q, skeleton=SKEL), tmp_path / "r.bvh")
    values = np.array(path.read_text().splitlines()[-1].split(), float)
    np.testing.assert_allclose(values[3:6], [30.0, 20.0, 10.0], atol=1e-12)
    np.testing.assert_allclose(values[6:], 0.0, atol=1e-12)


def _foreign_bvh(path, unit=100.0):
    """A small BVH in centimetres with Vicon joint names, a T-pose right arm and an extra joint."""
    u = unit
    path.write_text(f"""HIERARCHY
ROOT Hips
{{
  OFFSET 0 {90 * u / 100} 0
  CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation
  JOINT Spine3
  {{
    OFFSET 0 {30 * u / 100} 0
    CHANNELS 3 Xrotation Yrotation Zrotation
    JOINT RightArm
    {{
      OFFSET {-18 * u / 100} {20 * u / 100} 0
      CHANNELS 3 Xrotation Yrotation Zrotation
      JOINT RightForeArm
      {{
        OFFSET {-29 * u / 100} 0 0
        CHANNELS 3 Xrotation Yrotation Zrotation
        End Site
        {{
          OFFSET {-26 * u / 100} 0 0
        }}
      }}
    }}
    JOINT Prop
    {{
      OFFSET 0 {22 * u / 100} 0
      CHANNELS 3 Xrotation Yrotation Zrotation
      End Site
      {{
        OFFSET 0 {10 * u / 100} 0
      }}
    }}
  }}
}}
MOTION
Frames: 2
Frame Time: 0.01
1 2 3 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0
4 5 6 0 90 0 0 0 0 0 0 0 0 0 0 0 0 0
""")


def test_bvh_import_of_foreign_file(tmp_path):
    path = tmp_path / "f.bvh"
    _foreign_bvh(path)
    m = io.read(path)
    assert m.meta["bvh_unit_scale"] == 0.01
    assert m.fps == 100.0
    np.testing.assert_allclose(m.root_positions, [[0.01, 0.92, 0.03], [0.04, 0.95, 0.06]],
                               atol=1e-12)
    notes = " ".join(m.meta["notes"])
    assert "Prop" in notes and "right_lower_arm" in notes  # ignored joint, T-pose correction
    skel = m.skeleton
    # T-pose arm (zero pose along -x world) corrected onto the attention pose (arm down):
    ua = skel.index("right_upper_arm")
    bone_world = qt.rotate(m.orientations[0, ua], skel.bone_axes[ua])
    np.testing.assert_allclose(bone_world, [-1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(m.orientations[0, 0], SKEL.rest[0], atol=1e-12)
    assert np.isnan(m.orientations[:, skel.index("left_upper_leg")]).all()
    # 90° yaw of the hips in frame 2
    forward = qt.rotate(qt.conjugate(SKEL.rest[0]), [0, 0, 1.0])  # the pelvis's local forward
    np.testing.assert_allclose(qt.rotate(m.orientations[1, 0], forward), [1.0, 0, 0],
                               atol=1e-12)
    np.testing.assert_allclose(skel["right_lower_arm"].length, 0.26, atol=1e-12)


# ------------------------------------------------------------------ truth + dispatch
def test_truth_npz_round_trip(tmp_path):
    motion = random_motion(4, 6, nan_fraction=0.1)
    rng = np.random.default_rng(0)
    truth = GroundTruth(motion, rng.normal(size=(6, 13, 3)), rng.normal(size=(6, 13, 3)),
                        {"Neck": rng.normal(size=(6, 3))})
    io.write_truth(truth, tmp_path / "t.npz")
    back = io.read_truth(tmp_path / "t.npz")
    np.testing.assert_array_equal(back.joints, truth.joints)
    np.testing.assert_array_equal(back.ends, truth.ends)
    np.testing.assert_array_equal(back.extra_joints["Neck"], truth.extra_joints["Neck"])
    np.testing.assert_array_equal(back.motion.orientations, motion.orientations)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.npz"]
    # a directory holding only truth.npz
    d = tmp_path / "d"
    d.mkdir()
    io.write_truth(truth, d / "truth.npz")
    np.testing.assert_array_equal(io.read_truth(d).joints, truth.joints)
    # a truth NPZ read as a motion gives its motion
    np.testing.assert_array_equal(io.read(tmp_path / "t.npz").orientations, motion.orientations)


def test_read_with_other_skeleton_order(tmp_path):
    motion = random_motion(5, 4)
    io.write(motion, tmp_path / "m.npz")
    # same segments, another (still parent-first) order: the leaves moved to the end
    order = [n for n in SKEL.names if n not in ("head", "right_foot")] + ["right_foot", "head"]
    other = Skeleton([SKEL[n] for n in order], name="reordered")
    back = io.read(tmp_path / "m.npz", skeleton=other)
    assert back.skeleton is other
    np.testing.assert_array_equal(back.segment("head"), motion.segment("head"))
    np.testing.assert_array_equal(back.channels["acc"][:, other.index("right_foot")],
                                  motion.channels["acc"][:, SKEL.index("right_foot")])


@pytest.mark.parametrize("name", ["m.txt", "m", "m.json"])
def test_unknown_suffix(tmp_path, name):
    (tmp_path / name).write_text("x")
    with pytest.raises(InputError, match="cannot read files of type"):
        io.read(tmp_path / name)
    with pytest.raises(InputError):
        io.write(random_motion(0, 1), tmp_path / name)


# ------------------------------------------------------------------ atomic writes
def test_atomic_write_replaces_only_on_success(tmp_path):
    target = tmp_path / "f.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_write(target) as f:
            f.write("partial")
            raise RuntimeError("boom")
    assert target.read_text() == "old"
    with pytest.raises(KeyboardInterrupt):
        with atomic_write(target, "wb") as f:
            f.write(b"partial")
            raise KeyboardInterrupt
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.txt"]  # no temp files
    with atomic_write(target) as f:
        f.write("new\n")
    assert target.read_bytes() == b"new\n"
    mask = os.umask(0)
    os.umask(mask)
    assert (target.stat().st_mode & 0o777) == (0o666 & ~mask)
    with pytest.raises(ValueError):
        with atomic_write(target, "a"):
            pass
    # writers that only take a file name may write to handle.name (the temp file)
    with atomic_write(tmp_path / "g.bin", "wb") as f:
        assert Path(f.name).parent == tmp_path and Path(f.name).name.startswith(".g.bin.")
        Path(f.name).write_bytes(b"by name")
    assert (tmp_path / "g.bin").read_bytes() == b"by name"


def test_failed_sensors_write_leaves_nothing(tmp_path):
    motion = random_motion(0, 3)
    motion.channels["acc"] = np.zeros((3, 5))  # wrong shape: formatting fails
    with pytest.raises(ValueError):
        io.write(motion, tmp_path / "x_Xsens.sensors")
    assert list(tmp_path.iterdir()) == []


def test_npz_meta_with_bytes_survives(tmp_path):
    motion = random_motion(0, 2)
    motion.meta["blob"] = b"\x00\x01abc"
    npz.write_motion(motion, tmp_path / "b.npz")
    assert npz.read_motion(tmp_path / "b.npz").meta["blob"] == b"\x00\x01abc"


def test_bvh_text_is_deterministic():
    m = random_motion(3, 2)
    assert bvh.bvh_text(m) == bvh.bvh_text(m)


def test_sigint_during_write_leaves_no_file(tmp_path):
    """A real Ctrl-C (SIGINT) in the middle of a write leaves neither target nor temp file."""
    import signal
    import subprocess
    import sys
    import time

    target = tmp_path / "big.bin"
    script = (
        "import sys, time\n"
        "from motionsphere.io.atomic import atomic_write\n"
        f"with atomic_write({str(target)!r}, 'wb') as f:\n"
        "    f.write(b'x' * 1000)\n"
        "    f.flush()\n"
        "    print('writing', flush=True)\n"
        "    time.sleep(30)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "writing"
        assert len(list(tmp_path.iterdir())) == 1  # the temporary file exists meanwhile
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode != 0 and "KeyboardInterrupt" in proc.stderr.read()
    time.sleep(0.05)
    assert list(tmp_path.iterdir()) == []
