"""Bad-input corpus for the io readers (the first part of the bad-input corpus) and bounded fuzzing.

Every malformed file is generated here from a good one.  Each must raise InputError — and
nothing else — whose message names the file and a line or a field.  Odd but valid inputs
(CRLF, lone CR, BOM, 0 or 1 frame, NaN / all-zero quaternions, low printed precision) must
read.
"""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from motionsphere import io
from motionsphere.errors import InputError
from motionsphere.io import totalcapture as tc
from motionsphere.io import totalcapture_truth
from motionsphere.motion import Motion
from motionsphere.skeleton import totalcapture_skeleton

STEM = "s1_bad"


def sensors_text(n_frames: int = 3, aux: bool = False, seed: int = 0) -> str:
    q = Rotation.random(n_frames * 13, random_state=seed).as_quat(scalar_first=True)
    q = q.reshape(n_frames, 13, 4)
    rng = np.random.default_rng(seed)
    extra = rng.normal(size=(n_frames, 13, 9 if aux else 3))
    lines = [f"13\t{n_frames}"]
    for t in range(n_frames):
        lines.append(str(t + 1))
        for k, name in enumerate(tc.IMU_NAMES):
            nums = [f"{x:.6f}" for x in q[t, k]] + [f"{x:.5f}" for x in extra[t, k]]
            lines.append("\t".join([name, *nums]))
    return "\n".join(lines) + "\n"


CALIB = "13\n" + "".join(f"{n}\t0.000000\t0.000000\t0.000000\t1.000000\n" for n in tc.IMU_NAMES)


def write_capture(directory: Path, text: str | bytes, aux: bool = False,
                  ref: str | None = CALIB, bone: str | None = CALIB) -> Path:
    path = directory / f"{STEM}_Xsens{'_AuxFields' if aux else ''}.sensors"
    path.write_bytes(text if isinstance(text, bytes) else text.encode("latin-1"))
    for kind, body in (("ref", ref), ("bone", bone)):
        if body is not None:
            (directory / f"{STEM}_calib_imu_{kind}.txt").write_text(body)
    return path


def lines_of(text: str) -> list[str]:
    return text.split("\n")


def replace_field(text: str, line: int, field: int, value: str) -> str:
    """Replace field ``field`` of 0-based line ``line``."""
    lines = lines_of(text)
    parts = lines[line].split("\t")
    parts[field] = value
    lines[line] = "\t".join(parts)
    return "\n".join(lines)


def scale_quaternion(text: str, line: int, factor: float) -> str:
    lines = lines_of(text)
    parts = lines[line].split("\t")
    parts[1:5] = [f"{float(x) * factor:.6f}" for x in parts[1:5]]
    lines[line] = "\t".join(parts)
    return "\n".join(lines)


def assert_names_file_and_place(exc: InputError, path: Path) -> None:
    message = str(exc)
    assert "\n" not in message
    assert message.startswith(str(path)), message
    assert re.match(re.escape(str(path)) + r"(:\d+|: field \S+)", message), message


GOOD = sensors_text()
GOOD_AUX = sensors_text(aux=True)

# (id, text, expected line or None, regex of the message)
SENSORS_CASES = [
    ("truncated-mid-frame", "\n".join(lines_of(GOOD)[:-4]) + "\n", 40, "truncated mid-frame"),
    ("truncated-mid-line", GOOD[: GOOD.rindex("\t", 0, len(GOOD) - 20)], 43, "fields"),
    ("header-frames-too-many", GOOD.replace("13\t3", "13\t4", 1), 1, "header says 4 frames"),
    ("header-frames-too-few", GOOD.replace("13\t3", "13\t2", 1), 30, "more lines follow"),
    ("header-sensors-12", GOOD.replace("13\t3", "12\t3", 1), 15, "more than the header"),
    ("header-sensors-14", GOOD.replace("13\t3", "14\t3", 1), 16, "the header says 14"),
    ("header-not-integer", GOOD.replace("13\t3", "13.0\t3", 1), 1, "whole number"),
    ("header-one-field", GOOD.replace("13\t3", "13", 1), 1, "header"),
    ("non-numeric", replace_field(GOOD, 5, 3, "abc"), 6, "non-numeric"),
    ("non-numeric-acc", replace_field(GOOD, 7, 6, "1.2.3"), 8, "non-numeric"),
    ("hex-number", replace_field(GOOD, 7, 6, "0x1A"), 8, "non-numeric"),
    ("underscore-number", replace_field(GOOD, 7, 6, "1_000"), 8, "non-numeric"),
    ("unknown-sensor", replace_field(GOOD, 4, 0, "L_Hand"), 5, "unknown sensor"),
    ("duplicated-sensor", replace_field(GOOD, 3, 0, "Head"), 4, "twice"),
    ("renamed-later-frame", replace_field(GOOD, 20, 0, "R_Foot"), 21, "out of order"),
    ("unknown-later-frame", replace_field(GOOD, 20, 0, "Tail"), 21, "unknown sensor"),
    ("non-unit-quaternion", scale_quaternion(GOOD, 9, 1.1), 10, "norm"),
    ("quaternion-off-by-1e-4", scale_quaternion(GOOD, 9, 1.0001), 10, "precision"),
    ("inf-quaternion", replace_field(GOOD, 3, 2, "inf"), 4, "infinite"),
    ("1e308-quaternion", replace_field(GOOD, 3, 2, "1e308"), 4, "norm"),
    ("inf-acc", replace_field(GOOD, 3, 6, "-inf"), 4, "infinite"),
    ("1e308-acc", replace_field(GOOD, 3, 6, "1e308"), 4, "implausibly large"),
    ("overflow-acc", replace_field(GOOD, 3, 6, "1e999"), 4, "infinite"),
    ("frame-number-fraction", GOOD.replace("\n2\n", "\n2.5\n", 1), 16, "not an integer"),
    ("sensor-line-9-fields", replace_field(GOOD, 3, 7, "0.1\t0.2"), 4, "9 fields"),
    ("sensor-line-7-fields", GOOD.replace("\n1\n", "\n1\n", 1).replace(
        "\t".join(lines_of(GOOD)[2].split("\t")[-1:]), "", 1).replace("\t\n", "\n", 1), 3,
     "fields"),
    ("aux-line-13-fields", "\n".join(
        ln if i != 3 else ln.rsplit("\t", 1)[0] for i, ln in enumerate(lines_of(GOOD_AUX))),
     4, "13 fields"),
    ("nul-byte", GOOD[:200] + "\x00" + GOOD[201:], None, "binary"),
    ("non-ascii-name", replace_field(GOOD, 3, 0, "Stérnum"), 4, "non-ASCII"),
    ("empty-file", "", 1, "empty"),
    ("whitespace-only", " \n\t\n", 1, "empty"),
    ("header-only-missing-frames", "13\t3\n", 1, "header says 3 frames"),
]


@pytest.mark.parametrize("case", SENSORS_CASES, ids=[c[0] for c in SENSORS_CASES])
def test_bad_sensors(tmp_path, case):
    _, text, line, pattern = case
    path = write_capture(tmp_path, text, aux="aux" in case[0])
    with pytest.raises(InputError) as e:
        io.read(path)
    assert_names_file_and_place(e.value, path)
    assert re.search(pattern, str(e.value)), str(e.value)
    if line is not None:
        assert e.value.line == line, str(e.value)


def test_binary_garbage(tmp_path):
    rng = np.random.default_rng(0)
    path = write_capture(tmp_path, rng.integers(0, 256, 4096, dtype=np.uint8).tobytes())
    with pytest.raises(InputError, match="binary") as e:
        io.read(path)
    assert_names_file_and_place(e.value, path)


def test_directory_given_as_file(tmp_path):
    d = tmp_path / "x.sensors"
    d.mkdir()
    with pytest.raises(InputError, match="directory") as e:
        io.read(d)
    assert str(e.value).startswith(str(d))
    with pytest.raises(InputError, match="directory"):
        io.npz.read_motion(tmp_path)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        io.read(tmp_path / "nope.csv")


@pytest.mark.parametrize("kind", ["ref", "bone"])
def test_missing_calibration(tmp_path, kind):
    kwargs = {kind: None}
    path = write_capture(tmp_path, GOOD, **kwargs)
    with pytest.raises(InputError) as e:
        io.read(path)
    assert str(e.value).startswith(str(tmp_path / f"{STEM}_calib_imu_{kind}.txt"))


CALIB_CASES = [
    ("non-numeric", CALIB.replace("0.000000", "zero", 1), 2, "non-numeric"),
    ("count-too-high", CALIB.replace("13\n", "14\n", 1), 1, "header says 14"),
    ("unknown-name", CALIB.replace("Pelvis", "Belly"), 4, "unknown sensor"),
    ("duplicate-name", CALIB.replace("Sternum", "Head"), 3, "twice"),
    ("non-unit", CALIB.replace("1.000000", "1.100000", 1), 2, "norm"),
    ("zero", CALIB.replace("1.000000", "0.000000", 1), 2, "zero"),
    ("four-fields", CALIB.replace("\t1.000000\n", "\n", 1), 2, "5 fields"),
    ("lacks-sensor", "12\n" + "".join(CALIB.splitlines(True)[1:13]), None, "no calibration"),
]


@pytest.mark.parametrize("case", CALIB_CASES, ids=[c[0] for c in CALIB_CASES])
def test_bad_calibration(tmp_path, case):
    _, text, line, pattern = case
    path = write_capture(tmp_path, GOOD, bone=text)
    bone = tmp_path / f"{STEM}_calib_imu_bone.txt"
    with pytest.raises(InputError) as e:
        io.read(path)
    assert str(e.value).startswith(str(bone)), str(e.value)
    assert re.search(pattern, str(e.value)), str(e.value)
    if line is not None:
        assert e.value.line == line


# ------------------------------------------------------------------ odd but valid
@pytest.mark.parametrize(
    "variant",
    ["crlf", "lone-cr", "mixed", "bom", "spaces", "blank-lines", "trailing-spaces"],
)
def test_odd_but_valid_sensors(tmp_path, variant):
    text = {
        "crlf": GOOD.replace("\n", "\r\n"),
        "lone-cr": GOOD.replace("\n", "\r"),
        "mixed": "".join(ln + ("\r\n" if i % 2 else "\n")
                         for i, ln in enumerate(GOOD.splitlines())),
        "bom": "\ufeff" + GOOD,
        "spaces": GOOD.replace("\t", "   "),
        "blank-lines": GOOD.replace("\n2\n", "\n\n2\n\n"),
        "trailing-spaces": GOOD.replace("\n", " \t\n"),
    }[variant]
    path = write_capture(tmp_path, text.encode("utf-8"))
    motion = io.read(path)
    (tmp_path / "ref").mkdir()
    reference = io.read(write_capture(tmp_path / "ref", GOOD))
    np.testing.assert_array_equal(motion.orientations, reference.orientations)
    out = tmp_path / "out"
    out.mkdir()
    assert io.write(motion, out / path.name)[0].read_bytes() == path.read_bytes()


def test_missing_samples_and_low_precision_are_valid(tmp_path):
    text = replace_field(GOOD, 3, 1, "nan")  # one NaN component: the sample is missing
    for f in range(1, 5):
        text = replace_field(text, 4, f, "0")  # all-zero quaternion: missing
    text = replace_field(text, 5, 1, "0.71")  # 2 decimals: norm 1.004 is explained
    text = replace_field(text, 5, 2, "0.71")
    text = replace_field(text, 5, 3, "0")
    text = replace_field(text, 5, 4, "0")
    motion = io.read(write_capture(tmp_path, text))
    skel = motion.skeleton
    # lines 3, 4, 5 are Sternum, Pelvis and L_UpArm of frame 1
    assert np.isnan(motion.segment("chest")[0]).all()
    assert np.isnan(motion.segment("pelvis")[0]).all()
    assert motion.missing.sum() == 2
    np.testing.assert_allclose(np.linalg.norm(motion.segment("left_upper_arm")[0]), 1.0,
                               atol=1e-15)
    assert skel is motion.skeleton


def test_zero_and_one_frame(tmp_path):
    m0 = io.read(write_capture(tmp_path, "13\t0\n"))
    assert m0.orientations.shape == (0, 13, 4)
    m1 = io.read(write_capture(tmp_path, sensors_text(1)))
    assert m1.n_frames == 1
    for suffix in (".npz", ".csv", ".bvh"):
        for m in (m0, m1):
            io.write(m, tmp_path / f"o{suffix}")
            assert io.read(tmp_path / f"o{suffix}").n_frames == m.n_frames


def test_all_nan_segment(tmp_path):
    skel = totalcapture_skeleton()
    q = np.tile(skel.rest, (4, 1, 1))
    q[:, skel.index("right_upper_arm")] = np.nan
    m = Motion(q, skeleton=skel)
    for suffix in (".npz", ".csv", ".bvh", ".sensors"):
        written = io.write(m, tmp_path / f"a{suffix}")
        back = io.read(written[0])
        assert np.isnan(back.segment("right_upper_arm")).all()
        child = back.segment("right_lower_arm")  # survives its missing parent
        np.testing.assert_allclose(np.abs(np.sum(child * skel.rest[3], -1)), 1.0, atol=1e-12)


# ------------------------------------------------------------------ CSV
def good_csv(tmp_path: Path) -> str:
    skel = totalcapture_skeleton()
    # identity orientations (the T-pose of the built-in frames): cells are exactly 1.0 / 0.0
    m = Motion(np.tile([1.0, 0.0, 0.0, 0.0], (3, len(skel), 1)), skeleton=skel,
               root_positions=np.zeros((3, 3)))
    (p,) = io.write(m, tmp_path / "good.csv")
    return p.read_text()


CSV_CASES = [
    ("cell-count", lambda t: t.replace("\n1,", "\n1,0,", 1), 3, None, "cells"),
    ("non-numeric", lambda t: t.replace("\n1,", "\n1,x", 1), 3, "time", "non-numeric"),
    ("underscore", lambda t: t.replace("\n1,", "\n1_0,", 1), 3, "frame", "non-numeric"),
    ("unknown-column", lambda t: t.replace("head_w", "hat_w"), 1, "hat_w", "unknown column"),
    ("bad-header", lambda t: t.replace("frame,time", "time,frame"), 1, None, "header"),
    ("inf", lambda t: re.sub(r"\n2,[^,]*,", "\n2,inf,", t, count=1), 4, "time", "infinite"),
    ("1e308-root", lambda t: re.sub(r"\n2,([^,]*),[^,]*,", r"\n2,\1,1e308,", t, count=1), 4,
     "root_x", "implausibly large"),
    ("non-integer-frame", lambda t: t.replace("\n2,", "\n2.5,", 1), 4, "frame", "integer"),
    ("empty-time", lambda t: re.sub(r"\n2,[^,]*,", "\n2,,", t, count=1), 4, "time", "empty"),
    ("non-unit", lambda t: t.replace("\n1,0.016666666666666666,0.0,0.0,0.0,1.0",
                                     "\n1,0.016666666666666666,0.0,0.0,0.0,1.5", 1), 3,
     "pelvis_w", "norm"),
    ("duplicate-column", lambda t: t.replace("head_w", "pelvis_w"), 1, "pelvis_w", "duplic"),
    ("empty", lambda t: "", 1, None, "empty"),
    ("binary", lambda t: t[:50] + "\x00\x01" + t[52:], 1, None, "binary"),
]


@pytest.mark.parametrize("case", CSV_CASES, ids=[c[0] for c in CSV_CASES])
def test_bad_csv(tmp_path, case):
    _, mutate, line, column, pattern = case
    path = tmp_path / "bad.csv"
    path.write_text(mutate(good_csv(tmp_path)))
    with pytest.raises(InputError) as e:
        io.read(path)
    assert_names_file_and_place(e.value, path)
    assert re.search(pattern, str(e.value)), str(e.value)
    assert e.value.line == line
    if column is not None:
        assert e.value.field == column


# ------------------------------------------------------------------ NPZ
def _npz_entries(tmp_path: Path) -> dict[str, np.ndarray]:
    skel = totalcapture_skeleton()
    io.write(Motion(np.tile(skel.rest, (2, 1, 1)), skeleton=skel,
                    channels={"acc": np.zeros((2, 13, 3))}), tmp_path / "good.npz")
    with np.load(tmp_path / "good.npz") as f:
        return {k: f[k] for k in f.files}


NPZ_CASES = [
    ("orientations-shape", {"orientations": np.zeros((2, 13, 3))}, "orientations"),
    ("orientations-int", {"orientations": np.ones((2, 13, 4), dtype=int)}, "orientations"),
    ("orientations-object", {"orientations": np.array([None, 1], dtype=object)},
     "orientations"),
    ("orientations-non-unit", {"orientations": np.full((2, 13, 4), 0.9)}, "orientations"),
    ("orientations-inf", {"orientations": np.full((2, 13, 4), np.inf)}, "orientations"),
    ("missing-orientations", {"orientations": None}, "orientations"),
    ("fps-negative", {"fps": np.array(-1.0)}, "fps"),
    ("fps-string", {"fps": np.array("sixty")}, "fps"),
    ("skeleton-json", {"skeleton": np.array("{not json")}, "skeleton"),
    ("skeleton-content", {"skeleton": np.array('{"segments": [{"name": 3}]}')}, "skeleton"),
    ("segment-names", {"segment_names": np.array(["a"] * 13)}, "segment_names"),
    ("format", {"format": np.array("other/1")}, "format"),
    ("channel-frames", {"channel_acc": np.zeros((3, 13, 3))}, "channel_acc"),
    ("meta-json", {"meta": np.array("[1, 2")}, "meta"),
    ("root-shape", {"root_positions": np.zeros((2, 2))}, "root_positions"),
]


@pytest.mark.parametrize("case", NPZ_CASES, ids=[c[0] for c in NPZ_CASES])
def test_bad_npz(tmp_path, case):
    _, changes, field = case
    entries = _npz_entries(tmp_path)
    for k, v in changes.items():
        if v is None:
            entries.pop(k)
        else:
            entries[k] = v
    path = tmp_path / "bad.npz"
    np.savez(path, **entries)
    with pytest.raises(InputError) as e:
        io.read(path)
    assert_names_file_and_place(e.value, path)
    assert e.value.field == field, str(e.value)


@pytest.mark.parametrize("content", [b"not a zip at all", b"PK\x03\x04truncated", b""])
def test_npz_not_an_archive(tmp_path, content):
    path = tmp_path / "x.npz"
    path.write_bytes(content)
    with pytest.raises(InputError) as e:
        io.read(path)
    assert str(e.value).startswith(str(path))


def test_npz_truncated_archive(tmp_path):
    _npz_entries(tmp_path)
    data = (tmp_path / "good.npz").read_bytes()
    path = tmp_path / "cut.npz"
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError):
        io.read(path)
    assert zipfile.is_zipfile(tmp_path / "good.npz")


# ------------------------------------------------------------------ BVH
def good_bvh(tmp_path: Path) -> str:
    skel = totalcapture_skeleton()
    (p,) = io.write(Motion(np.tile(skel.rest, (2, 1, 1)), skeleton=skel), tmp_path / "g.bvh")
    return p.read_text()


def _drop_first_brace_close(t: str) -> str:
    i = t.index("\t\t}\n")
    return t[:i] + t[i + 4:]


BVH_CASES = [
    ("channel-count", lambda t: t.replace("CHANNELS 3 Zrotation Xrotation Yrotation",
                                          "CHANNELS 3 Zrotation Xrotation", 1), "CHANNELS 3"),
    ("channel-count-7", lambda t: t.replace("CHANNELS 6", "CHANNELS 7", 1), "0–6"),
    ("bad-channel-name", lambda t: t.replace("Xrotation", "Wrotation", 1), "channel"),
    ("missing-brace", _drop_first_brace_close, "expected|unexpected"),
    ("no-motion", lambda t: t[: t.index("MOTION")], "MOTION"),
    ("no-hierarchy", lambda t: t.replace("HIERARCHY", "HIERARCHIE"), "HIERARCHY"),
    ("offset-non-numeric", lambda t: t.replace("OFFSET 0.0", "OFFSET zero", 1), "number"),
    ("frames-count", lambda t: t.replace("Frames: 2", "Frames: 3"), "frame lines"),
    ("frame-time-zero", lambda t: re.sub(r"Frame Time: \S+", "Frame Time: 0", t), "positive"),
    ("short-frame-line", lambda t: t.rstrip("\n").rsplit(" ", 1)[0] + "\n", "channels"),
    ("non-numeric-value", lambda t: t.rstrip("\n").rsplit(" ", 1)[0] + " x\n", "non-numeric"),
    ("inf-value", lambda t: t.rstrip("\n").rsplit(" ", 1)[0] + " inf\n", "infinite"),
    ("1e308-value", lambda t: t.rstrip("\n").rsplit(" ", 1)[0] + " 1e308\n", "large"),
    ("1e308-offset", lambda t: t.replace("OFFSET 0.0", "OFFSET 1e308", 1), "below"),
    ("empty", lambda t: "", "empty"),
]


@pytest.mark.parametrize("case", BVH_CASES, ids=[c[0] for c in BVH_CASES])
def test_bad_bvh(tmp_path, case):
    _, mutate, pattern = case
    path = tmp_path / "bad.bvh"
    path.write_text(mutate(good_bvh(tmp_path)))
    with pytest.raises(InputError) as e:
        io.read(path)
    assert_names_file_and_place(e.value, path)
    assert e.value.line is not None
    assert re.search(pattern, str(e.value)), str(e.value)


# ------------------------------------------------------------------ ground truth
def _good_gt(directory: Path) -> None:
    skel = totalcapture_skeleton()
    from motionsphere.motion import GroundTruth

    m = Motion(np.tile([1.0, 0.0, 0.0, 0.0], (2, len(skel), 1)), skeleton=skel,
               root_positions=np.zeros((2, 3)))
    io.write_truth(GroundTruth(m, np.zeros((2, 13, 3)), np.zeros((2, 13, 3))), directory)
    (directory / "truth.npz").unlink()


def _first_value(text: str, new: str) -> str:
    """The ground-truth text with the first number of its first frame replaced by ``new``."""
    header, first, rest = text.split("\n", 2)
    return "\n".join([header, re.sub(r"^\S+", new, first), rest])


GT_CASES = [
    ("unknown-joint", "gt_skel_gbl_ori.txt", lambda t: t.replace("Spine1", "Tail", 1), 1),
    ("short-line", "gt_skel_gbl_pos.txt", lambda t: t.replace("\t", "  ", 0).rsplit(" ", 1)[0]
     + "\n", 3),
    ("inf", "gt_skel_gbl_pos.txt", lambda t: _first_value(t, "inf"), 2),
    ("1e308", "gt_skel_gbl_pos.txt", lambda t: _first_value(t, "1e308"), 2),
    ("non-unit", "gt_skel_gbl_ori.txt", lambda t: t.replace("1.00000", "1.50000", 1), 2),
    ("frames-differ", "gt_skel_gbl_ori.txt", lambda t: t.rsplit("\n", 2)[0] + "\n", None),
]


@pytest.mark.parametrize("case", GT_CASES, ids=[c[0] for c in GT_CASES])
def test_bad_ground_truth(tmp_path, case):
    _, name, mutate, line = case
    _good_gt(tmp_path)
    p = tmp_path / name
    p.write_text(mutate(p.read_text()))
    with pytest.raises(InputError) as e:
        io.read_truth(tmp_path)
    assert "gt_skel_gbl_" in str(e.value)
    assert e.value.line is not None
    if line is not None:
        assert e.value.line == line, str(e.value)


def test_ground_truth_missing_file(tmp_path):
    _good_gt(tmp_path)
    (tmp_path / "gt_skel_gbl_pos.txt").unlink()
    with pytest.raises(InputError, match="gt_skel_gbl_pos.txt"):
        io.read_truth(tmp_path)


# ------------------------------------------------------------------ fuzzing (bounded)
fuzz = settings(max_examples=60, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])
SMALL = sensors_text(2)


@st.composite
def mutated(draw, base: bytes):
    data = bytearray(base)
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["flip", "insert", "delete", "truncate"]))
        pos = draw(st.integers(0, max(len(data) - 1, 0)))
        if op == "flip" and data:
            data[pos] = draw(st.integers(0, 255))
        elif op == "insert":
            data[pos:pos] = draw(st.binary(min_size=1, max_size=8))
        elif op == "delete" and data:
            del data[pos : pos + draw(st.integers(1, 8))]
        elif op == "truncate":
            del data[pos:]
    return bytes(data)


def _only_input_errors(read, path):
    try:
        read(path)
    except InputError as exc:
        assert str(exc).startswith(str(path))


@fuzz
@given(data=mutated(SMALL.encode()))
def test_fuzz_sensors(tmp_path, data):
    _only_input_errors(io.read, write_capture(tmp_path, data))


@fuzz
@given(data=mutated(CALIB.encode()))
def test_fuzz_calibration(tmp_path, data):
    path = write_capture(tmp_path, SMALL)
    (tmp_path / f"{STEM}_calib_imu_ref.txt").write_bytes(data)
    try:
        io.read(path)
    except InputError as exc:
        assert "calib_imu_ref" in str(exc)


_SKEL = totalcapture_skeleton()
_REST = Motion(np.tile(_SKEL.rest, (2, 1, 1)), skeleton=_SKEL, root_positions=np.zeros((2, 3)))


def _text_of(suffix: str) -> bytes:
    from motionsphere.io import bvh as bvh_mod
    from motionsphere.io import csv as csv_mod

    return (csv_mod.csv_text(_REST) if suffix == ".csv" else bvh_mod.bvh_text(_REST)).encode()


@fuzz
@given(data=mutated(_text_of(".csv")))
def test_fuzz_csv(tmp_path, data):
    path = tmp_path / "f.csv"
    path.write_bytes(data)
    _only_input_errors(io.read, path)


@fuzz
@given(data=mutated(_text_of(".bvh")))
def test_fuzz_bvh(tmp_path, data):
    path = tmp_path / "f.bvh"
    path.write_bytes(data)
    _only_input_errors(io.read, path)


def _npz_bytes() -> bytes:
    import io as pyio

    buf = pyio.BytesIO()
    from motionsphere.io import npz as npz_mod

    np.savez(buf, format=np.asarray(npz_mod.FORMAT_MOTION),
             **npz_mod._motion_entries(_REST))
    return buf.getvalue()


@fuzz
@given(data=mutated(_npz_bytes()))
def test_fuzz_npz(tmp_path, data):
    path = tmp_path / "f.npz"
    path.write_bytes(data)
    _only_input_errors(io.read, path)


def _gt_bytes() -> dict[str, bytes]:
    from motionsphere.motion import GroundTruth

    truth = GroundTruth(_REST, np.zeros((2, 13, 3)), np.zeros((2, 13, 3)))
    return totalcapture_truth.ground_truth_bytes(truth)


@fuzz
@given(data=mutated(_gt_bytes()["gt_skel_gbl_ori.txt"]))
def test_fuzz_ground_truth(tmp_path, data):
    for name, good in _gt_bytes().items():
        (tmp_path / name).write_bytes(good)
    (tmp_path / "gt_skel_gbl_ori.txt").write_bytes(data)
    try:
        io.read_truth(tmp_path)
    except InputError as exc:
        assert "gt_skel_gbl_ori.txt" in str(exc)


VOCAB = ["0", "1", "-1", "7", "13", "2.5", "nan", "inf", "-inf", "1e308", "1e-400", "Head",
         "Pelvis", "{", "}", "JOINT", "ROOT", "End", "Site", "OFFSET", "CHANNELS", "MOTION",
         "Frames:", "Frame", "Time:", "Xrotation", "Zposition", "", "\n", ",", ",,", "x"]


@st.composite
def token_mutated(draw, base: bytes):
    """Mutations at the token level (keeps most of the structure, so parsers get deeper)."""
    parts = re.split(rb"(\s+|,)", base)
    for _ in range(draw(st.integers(1, 4))):
        k = draw(st.integers(0, len(parts) - 1))
        op = draw(st.sampled_from(["replace", "insert", "delete", "duplicate"]))
        word = draw(st.sampled_from(VOCAB)).encode()
        if op == "replace":
            parts[k] = word
        elif op == "insert":
            parts[k:k] = [word, b" "]
        elif op == "delete":
            del parts[k]
        else:
            parts[k:k] = [parts[k]]
    return b"".join(parts)


@fuzz
@given(data=token_mutated(SMALL.encode()))
def test_token_fuzz_sensors(tmp_path, data):
    _only_input_errors(io.read, write_capture(tmp_path, data))


@fuzz
@given(data=token_mutated(_text_of(".bvh")))
def test_token_fuzz_bvh(tmp_path, data):
    path = tmp_path / "f.bvh"
    path.write_bytes(data)
    _only_input_errors(io.read, path)


@fuzz
@given(data=token_mutated(_text_of(".csv")))
def test_token_fuzz_csv(tmp_path, data):
    path = tmp_path / "f.csv"
    path.write_bytes(data)
    _only_input_errors(io.read, path)
