"""Generate the bad-input corpus ``tests/data/bad/`` and the odd-but-valid set ``tests/data/odd/``.

Run once from the repository root and commit the outputs (they are real files, so a reader of the
corpus needs no Python to see what each case is)::

    .venv/bin/python tests/data/bad/make_corpus.py

The script is deterministic: ``tests/test_robustness_cli.py`` regenerates the corpus into a
temporary directory and checks the committed files are what this script writes (text byte for
byte, NPZ entry by entry), so a case changed here without re-running the script is caught.

Every file starts from a small good capture (3 frames, 13 sensors) and breaks exactly one thing.
``BAD`` lists each malformed input with what is wrong and where the error must point (the line
or the field); ``ODD`` lists the odd-but-valid inputs with the missing frames ``inspect --json``
must report.  Both tables also go into ``README.md`` here and in ``tests/data/odd/``.
"""

from __future__ import annotations

import io as pyio
import json
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ODD_DIR = HERE.parent / "odd"

IMU_NAMES = (
    "Head", "Sternum", "Pelvis", "L_UpArm", "R_UpArm", "L_LowArm", "R_LowArm",
    "L_UpLeg", "R_UpLeg", "L_LowLeg", "R_LowLeg", "L_Foot", "R_Foot",
)  # fmt: skip
N_FRAMES = 3


@dataclass(frozen=True)
class Case:
    """One corpus input.

    file : path relative to the corpus directory (a ``.sensors`` case also has its two
        calibration files beside it, named after it).
    what : what is wrong (bad/) or odd (odd/) about it.
    where : for bad/: the place the one-line error must name after the file name, as the
        ``InputError`` prints it (``":40"``, ``": field orientations"``); ``None`` = any line
        or field.
    names : the file the error must name, relative to the corpus directory (default ``file``;
        e.g. the calibration file for a calibration case).
    kind : ``"capture"`` (run through ``inspect`` and ``edit``), ``"truth"`` (a ground-truth
        directory, run through ``eval --truth``) or ``"profile"`` (a subject profile, run through
        ``inspect --profile`` and ``edit --profile``).
    missing : for odd/: expected ``segments.<name>.missing_frames`` of ``inspect --json``.
    frames : for odd/: expected frame count.
    """

    file: str
    what: str
    where: str | None = None
    names: str | None = None
    kind: str = "capture"
    missing: dict[str, int] = field(default_factory=dict)
    frames: int | None = None


# ---------------------------------------------------------------- base content
def _rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


def _unit(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    q = rng.normal(size=shape + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def sensors_text(n_frames: int = N_FRAMES, aux: bool = False, seed: int = 1) -> str:
    """A TotalCapture ``.sensors`` text: 6-decimal quaternions, 5-decimal channels, tabs."""
    rng = _rng(seed)
    q = _unit(rng, (n_frames, 13))
    extra = rng.normal(scale=3.0, size=(n_frames, 13, 9 if aux else 3))
    lines = [f"13\t{n_frames}"]
    for t in range(n_frames):
        lines.append(str(t + 1))
        for k, name in enumerate(IMU_NAMES):
            nums = [f"{x:.6f}" for x in q[t, k]] + [f"{x:.5f}" for x in extra[t, k]]
            lines.append("\t".join([name, *nums]))
    return "\n".join(lines) + "\n"


def calibration_text(seed: int) -> str:
    """A calibration file: count, then ``name x y z w`` (scalar last), 6 decimals."""
    q = _unit(_rng(seed), (13,))
    return "13\n" + "".join(
        f"{n}\t" + "\t".join(f"{x:.6f}" for x in (*q[k, 1:], q[k, 0])) + "\n"
        for k, n in enumerate(IMU_NAMES)
    )


GOOD = sensors_text()
GOOD_AUX = sensors_text(aux=True)
REF = calibration_text(2)
BONE = calibration_text(3)


def _lines(text: str) -> list[str]:
    return text.split("\n")


def set_field(text: str, line: int, fld: int, value: str) -> str:
    """Replace field ``fld`` (0-based, tab separated) of 1-based line ``line``."""
    lines = _lines(text)
    parts = lines[line - 1].split("\t")
    parts[fld] = value
    lines[line - 1] = "\t".join(parts)
    return "\n".join(lines)


def drop_lines(text: str, first: int, last: int) -> str:
    """Remove 1-based lines ``first..last``."""
    lines = _lines(text)
    return "\n".join(lines[: first - 1] + lines[last:])


def drop_last_field(text: str, line: int) -> str:
    lines = _lines(text)
    lines[line - 1] = lines[line - 1].rsplit("\t", 1)[0]
    return "\n".join(lines)


def scale_quaternion(text: str, line: int, factor: float) -> str:
    """``text`` with the quaternion of ``line`` (1-based) multiplied by ``factor``: a sensor line
    and a calibration line alike hold a name, then the four components."""
    lines = _lines(text)
    parts = lines[line - 1].split("\t")
    parts[1:5] = [f"{float(x) * factor:.6f}" for x in parts[1:5]]
    lines[line - 1] = "\t".join(parts)
    return "\n".join(lines)


# Line numbers in GOOD: 1 header, 2 frame "1", 3..15 sensors of frame 1 (3 Head, 4 Sternum,
# 5 Pelvis, 6 L_UpArm, 7 R_UpArm, ...), 16 frame "2", 17..29, 30 frame "3", 31..43.
def _sensor_line(frame: int, imu: str) -> int:
    return 2 + (frame - 1) * 14 + 1 + IMU_NAMES.index(imu)


def _write_capture(directory: Path, stem: str, data: str | bytes, *, aux: bool = False,
                   ref: str | None = REF, bone: str | None = BONE) -> list[Path]:
    path = directory / f"{stem}_Xsens{'_AuxFields' if aux else ''}.sensors"
    path.write_bytes(data if isinstance(data, bytes) else data.encode("utf-8"))
    written = [path]
    for kind, body in (("ref", ref), ("bone", bone)):
        if body is not None:
            p = directory / f"{stem}_calib_imu_{kind}.txt"
            p.write_bytes(body.encode("utf-8") if isinstance(body, str) else body)
            written.append(p)
    return written


# ---------------------------------------------------------------- the other formats
def _motion(n_frames: int, seed: int, root: bool = True):
    from motionsphere import Motion, totalcapture_skeleton
    from motionsphere import quaternion as qt

    skel = totalcapture_skeleton()
    rng = _rng(seed)
    rest = Motion(np.broadcast_to(skel.rest, (1, 13, 4)).copy(), skeleton=skel).local()
    local = qt.multiply(qt.exp(rng.normal(scale=0.3, size=(n_frames, 13, 3))),
                        np.repeat(rest, n_frames, axis=0))
    rp = rng.normal(scale=0.1, size=(n_frames, 3)) + [0.0, 0.95, 0.0] if root else None
    m = Motion.from_local(local, skel, fps=60.0)
    return Motion(m.orientations, fps=60.0, skeleton=skel, root_positions=rp)


def csv_text(n_frames: int = N_FRAMES) -> str:
    from motionsphere.io import csv as csv_mod

    return csv_mod.csv_text(_motion(n_frames, 4))


def bvh_text(n_frames: int = N_FRAMES) -> str:
    from motionsphere.io import bvh as bvh_mod

    return bvh_mod.bvh_text(_motion(n_frames, 5))


def npz_entries(n_frames: int = N_FRAMES, acc: bool = True) -> dict[str, np.ndarray]:
    from motionsphere import Motion
    from motionsphere.io import npz as npz_mod

    m = _motion(n_frames, 6)
    if acc:
        m = Motion(m.orientations, fps=m.fps, skeleton=m.skeleton,
                   root_positions=m.root_positions,
                   channels={"acc": _rng(7).normal(size=(n_frames, 13, 3))})
    return {"format": np.asarray(npz_mod.FORMAT_MOTION), **npz_mod._motion_entries(m)}


def save_npz(path: Path, entries: dict[str, np.ndarray]) -> None:
    buf = pyio.BytesIO()
    np.savez(buf, **entries)
    path.write_bytes(buf.getvalue())


def _with(entries: dict[str, np.ndarray], **changes) -> dict[str, np.ndarray]:
    out = dict(entries)
    for k, v in changes.items():
        if v is None:
            out.pop(k)
        else:
            out[k] = v
    return out


def _skeleton_with(entries: dict[str, np.ndarray], segment: str, **changes) -> np.ndarray:
    data = json.loads(str(entries["skeleton"]))
    for s in data["segments"]:
        if s["name"] == segment:
            s.update(changes)
    return np.asarray(json.dumps(data))


def _truth_files(directory: Path) -> tuple[str, str]:
    """Good TotalCapture ground-truth texts (ori, pos) of 3 frames."""
    from motionsphere import io
    from motionsphere.motion import GroundTruth

    m = _motion(N_FRAMES, 8)
    tmp = directory / ".truth-tmp"
    io.write_truth(GroundTruth(m, np.zeros((N_FRAMES, 13, 3)), np.zeros((N_FRAMES, 13, 3))),
                   tmp)
    ori = (tmp / "gt_skel_gbl_ori.txt").read_text()
    pos = (tmp / "gt_skel_gbl_pos.txt").read_text()
    shutil.rmtree(tmp)
    return ori, pos


def _drop_gt_joint_from_header(text: str) -> str:
    lines = _lines(text)
    lines[0] = lines[0].split("\t", 1)[1] if "\t" in lines[0] else " ".join(
        lines[0].split()[1:])
    return "\n".join(lines)


def _drop_gt_group(text: str, line: int) -> str:
    lines = _lines(text)
    lines[line - 1] = lines[line - 1].rsplit("\t", 1)[0]
    return "\n".join(lines)


# ---------------------------------------------------------------- bad/
BAD: list[Case] = []
ODD: list[Case] = []


def _bad(*args, **kwargs) -> None:
    BAD.append(Case(*args, **kwargs))


def _odd(*args, **kwargs) -> None:
    ODD.append(Case(*args, **kwargs))


def build_bad(out: Path) -> None:  # noqa: C901 - one flat list of cases reads best
    out.mkdir(parents=True, exist_ok=True)
    BAD.clear()

    def tc(name: str, data: str | bytes, what: str, where: str | None, names: str | None = None,
           **kwargs) -> None:
        stem = f"tc_{name}"
        _write_capture(out, stem, data, **kwargs)
        aux = "_AuxFields" if kwargs.get("aux") else ""
        _bad(f"{stem}_Xsens{aux}.sensors", what, where,
             names=None if names is None else names.format(stem=stem))

    # --- TotalCapture .sensors: structure
    tc("truncated_mid_frame", drop_lines(GOOD, 40, 44),
       "file ends after 8 of the 13 sensor lines of frame 3", ":39")
    tc("truncated_mid_line", "\n".join(_lines(GOOD)[:42]) + "\n" + "\t".join(
        _lines(GOOD)[42].split("\t")[:2]),
       "file ends in the middle of the last sensor line (2 of 7 fields)", ":43")
    tc("header_frames_too_many", GOOD.replace("13\t3", "13\t4", 1),
       "header says 4 frames, the body has 3", ":1")
    tc("header_frames_too_few", GOOD.replace("13\t3", "13\t2", 1),
       "header says 2 frames, a third follows", ":30")
    tc("header_sensors_12", GOOD.replace("13\t3", "12\t3", 1),
       "header says 12 sensors, frames list 13", ":15")
    tc("header_sensors_14", GOOD.replace("13\t3", "14\t3", 1),
       "header says 14 sensors, frames list 13", ":16")
    tc("header_negative_frames", GOOD.replace("13\t3", "13\t-3", 1),
       "negative frame count in the header", ":1")
    tc("header_missing", drop_lines(GOOD, 1, 1), "no header line: the file starts with frame 1",
       ":1")
    tc("duplicated_sensor", set_field(GOOD, 4, 0, "Head"),
       "Sternum renamed Head: Head listed twice in frame 1", ":4")
    tc("unknown_sensor", set_field(GOOD, 6, 0, "L_Hand"), "unknown sensor name L_Hand", ":6")
    tc("sensor_order_changes", set_field(GOOD, 21, 0, "R_Foot"),
       "frame 2 lists R_Foot where frame 1 has R_UpArm", ":21")
    tc("non_numeric_quaternion", set_field(GOOD, 5, 3, "abc"),
       "non-numeric quaternion component", ":5")
    tc("non_numeric_acc", set_field(GOOD, 8, 6, "1.2.3"), "acceleration '1.2.3'", ":8")
    tc("empty_field", set_field(GOOD, 9, 2, ""),
       "an empty field (two tabs): the line has 7 fields", ":9")
    tc("frame_number_fraction", GOOD.replace("\n2\n", "\n2.5\n", 1),
       "frame number 2.5", ":16")
    tc("non_unit_quaternion", scale_quaternion(GOOD, 10, 1.1), "quaternion of norm 1.1", ":10")
    tc("non_unit_quaternion_1e-4", scale_quaternion(GOOD, 11, 1.0001),
       "norm off by 1e-4 with 6 printed decimals (more than rounding explains)", ":11")
    tc("inf_quaternion", set_field(GOOD, 3, 2, "inf"), "inf in a quaternion", ":3")
    tc("1e308_quaternion", set_field(GOOD, 3, 2, "1e308"), "1e308 in a quaternion", ":3")
    tc("inf_acc", set_field(GOOD, 3, 6, "-inf"), "-inf acceleration", ":3")
    tc("1e308_acc", set_field(GOOD, 3, 6, "1e308"), "acceleration 1e308 (above 1e9)", ":3")
    tc("overflow_acc", set_field(GOOD, 3, 6, "1e999"), "1e999 overflows to inf", ":3")
    tc("aux_line_13_fields", drop_last_field(GOOD_AUX, 4),
       "AuxFields capture with a sensor line of 13 fields (14 expected)", ":4", aux=True)
    # --- bytes
    tc("binary_garbage", _rng(9).integers(0, 256, 2048, dtype=np.uint8).tobytes(),
       "2 KiB of random bytes", ":1")
    tc("nul_byte", GOOD[:200] + "\x00" + GOOD[201:], "a NUL byte inside frame 1", ":5")
    tc("non_ascii_name", set_field(GOOD, 4, 0, "Stérnum"), "non-ASCII sensor name", ":4")
    tc("utf16", GOOD.encode("utf-16"), "the file re-encoded as UTF-16 (BOM FF FE, NULs)", ":1")
    tc("empty", b"", "an empty file", ":1")
    tc("whitespace_only", " \r\n\t\n", "blanks and line ends only", ":1")
    # --- calibration
    tc("missing_calibration", GOOD, "no calibration files beside the capture", None,
       names="{stem}_calib_imu_ref.txt", ref=None, bone=None)
    tc("missing_bone_calibration", GOOD, "the bone calibration file is missing", None,
       names="{stem}_calib_imu_bone.txt", bone=None)
    tc("calibration_non_unit", GOOD, "bone calibration quaternion of norm ~1.1", ":2",
       names="{stem}_calib_imu_bone.txt", bone=scale_quaternion(BONE, 2, 1.1))
    tc("calibration_unknown_sensor", GOOD, "ref calibration names 'Belly' instead of Pelvis",
       ":4", names="{stem}_calib_imu_ref.txt", ref=REF.replace("Pelvis", "Belly"))
    tc("calibration_zero", GOOD, "an all-zero bone calibration quaternion", ":3",
       names="{stem}_calib_imu_bone.txt",
       bone=BONE.replace(_lines(BONE)[2], "Sternum\t0.000000\t0.000000\t0.000000\t0.000000"))
    tc("calibration_count", GOOD, "ref calibration header says 14 sensors", ":1",
       names="{stem}_calib_imu_ref.txt", ref=REF.replace("13\n", "14\n", 1))
    tc("calibration_binary", GOOD, "the ref calibration file is binary garbage", ":1",
       names="{stem}_calib_imu_ref.txt",
       ref=_rng(10).integers(0, 256, 300, dtype=np.uint8).tobytes())
    # --- a directory where a file is expected
    d = out / "directory.sensors"
    d.mkdir(exist_ok=True)
    (d / ".keep").write_text("this directory stands where a capture file is expected\n")
    _bad("directory.sensors", "a directory named like a capture", None)

    # --- CSV
    good_csv = csv_text()
    header = good_csv.split("\n", 1)[0].split(",")

    def csv(name: str, text: str | bytes, what: str, where: str | None) -> None:
        p = out / f"csv_{name}.csv"
        p.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8"))
        _bad(p.name, what, where)

    def csv_cell(line: int, column: str, value: str) -> str:
        lines = _lines(good_csv)
        cells = lines[line - 1].split(",")
        cells[header.index(column)] = value
        lines[line - 1] = ",".join(cells)
        return "\n".join(lines)

    csv("unknown_column", good_csv.replace("head_w", "hat_w", 1),
        "unknown column hat_w (head_w renamed)", ":1: field hat_w")
    csv("duplicate_column", good_csv.replace("head_w", "pelvis_w", 1),
        "pelvis_w appears twice", ":1: field pelvis_w")
    csv("wrong_fixed_columns", good_csv.replace("frame,time", "time,frame", 1),
        "header does not start with frame,time", ":1")
    csv("missing_root_columns", good_csv.replace(",root_z", "", 1),
        "root_z column dropped from the header only", ":1")
    csv("extra_cell", csv_cell(3, "time", "0.0,0.5"), "a row with one cell too many", ":3")
    csv("non_numeric", csv_cell(3, "pelvis_x", "x"), "non-numeric cell", ":3: field pelvis_x")
    csv("empty_time", csv_cell(4, "time", ""), "empty time cell", ":4: field time")
    csv("inf", csv_cell(4, "root_y", "inf"), "inf root position", ":4: field root_y")
    csv("1e308", csv_cell(2, "root_x", "1e308"), "root position 1e308 m", ":2: field root_x")
    csv("non_integer_frame", csv_cell(4, "frame", "2.5"), "frame 2.5", ":4: field frame")
    csv("non_unit", csv_cell(2, "chest_w", "1.5"), "chest quaternion of norm > 1",
        ":2: field chest_w")
    csv("empty", "", "an empty file", ":1")
    csv("binary", good_csv[:50] + "\x00\x01" + good_csv[52:], "control bytes in the header",
        ":1")

    # --- NPZ
    e = npz_entries()

    def npz(name: str, entries: dict[str, np.ndarray] | bytes, what: str, where: str | None
            ) -> None:
        p = out / f"npz_{name}.npz"
        if isinstance(entries, bytes):
            p.write_bytes(entries)
        else:
            save_npz(p, entries)
        _bad(p.name, what, where)

    o = e["orientations"]
    npz("orientations_3_components", _with(e, orientations=o[..., :3].copy()),
        "orientations of shape (3, 13, 3)", ": field orientations")
    npz("orientations_12_segments", _with(e, orientations=o[:, :12].copy()),
        "orientations for 12 of the 13 segments", ": field orientations")
    npz("orientations_int", _with(e, orientations=np.ones((3, 13, 4), dtype=np.int64)),
        "integer orientations", ": field orientations")
    npz("orientations_complex", _with(e, orientations=o.astype(np.complex128)),
        "complex orientations", ": field orientations")
    npz("orientations_object", _with(e, orientations=np.array([None, 1], dtype=object)),
        "object array (needs pickle, refused)", ": field orientations")
    npz("orientations_non_unit", _with(e, orientations=o * 0.9),
        "quaternions of norm 0.9", ": field orientations")
    big = o.copy()
    big[1, 2] = [1e308, 0.0, 0.0, 0.0]
    npz("orientations_1e308", _with(e, orientations=big), "a quaternion (1e308, 0, 0, 0)",
        ": field orientations")
    inf = o.copy()
    inf[0, 0, 0] = np.inf
    npz("orientations_inf", _with(e, orientations=inf), "an inf component",
        ": field orientations")
    npz("no_orientations", _with(e, orientations=None), "the orientations entry is absent",
        ": field orientations")
    npz("fps_negative", _with(e, fps=np.asarray(-60.0)), "fps -60", ": field fps")
    npz("fps_nan", _with(e, fps=np.asarray(np.nan)), "fps NaN", ": field fps")
    npz("segment_names_duplicated", _with(e, segment_names=np.asarray(["pelvis"] * 13)),
        "every segment named pelvis", ": field segment_names")
    npz("skeleton_not_json", _with(e, skeleton=np.asarray("{not json")),
        "skeleton entry is not JSON", ": field skeleton")
    npz("skeleton_negative_length", _with(e, skeleton=_skeleton_with(
        e, "right_lower_leg", length=-0.4)), "a negative bone length", ": field skeleton")
    npz("skeleton_hinge_axis_along_bone", _with(e, skeleton=_skeleton_with(
        e, "right_lower_leg", hinge_axis=[0.0, 0.0, 1.0])),
        "right knee hinge axis along the thigh (no hinge frame exists)", ": field skeleton")
    npz("skeleton_hinge_axis_near_bone", _with(e, skeleton=_skeleton_with(
        e, "left_lower_arm", hinge_axis=[-1.0, 0.05, 0.0])),
        "left elbow hinge axis 3° from the upper arm's bone", ": field skeleton")
    npz("channel_wrong_frames", _with(e, channel_acc=np.zeros((4, 13, 3))),
        "acc channel with 4 frames for 3", ": field channel_acc")
    npz("root_wrong_shape", _with(e, root_positions=np.zeros((3, 2))),
        "root positions of shape (3, 2)", ": field root_positions")
    npz("format_other", _with(e, format=np.asarray("someone.else/1")),
        "format tag of another program", ": field format")
    npz("not_a_zip", b"this is not a zip archive\n", "plain text named .npz", None)
    full = pyio.BytesIO()
    np.savez(full, **e)
    npz("truncated", full.getvalue()[: len(full.getvalue()) // 2],
        "the first half of a good archive", None)

    # --- BVH
    good_bvh = bvh_text()

    def bvh(name: str, text: str, what: str, where: str | None) -> None:
        p = out / f"bvh_{name}.bvh"
        p.write_bytes(text.encode("utf-8"))
        _bad(p.name, what, where)

    def last_values(text: str, f) -> str:
        head, last = text.rstrip("\n").rsplit("\n", 1)
        return head + "\n" + f(last.split(" ")) + "\n"

    close = good_bvh.index("\t\t}\n")
    bvh_lines = _lines(good_bvh)
    n_motion = bvh_lines.index("MOTION") + 1  # 1-based line of MOTION
    n_last = len(bvh_lines) - 1  # 1-based line of the last frame (the text ends with "\n")
    bvh("channels_2_names", good_bvh.replace("CHANNELS 3 Zrotation Xrotation Yrotation",
                                             "CHANNELS 3 Zrotation Xrotation", 1),
        "CHANNELS 3 followed by 2 names", ":10")
    bvh("channels_7", good_bvh.replace("CHANNELS 6", "CHANNELS 7", 1),
        "CHANNELS 7 on the root", ":5")
    bvh("channel_name", good_bvh.replace("Xrotation", "Wrotation", 1),
        "unknown channel Wrotation", ":5")
    bvh("missing_brace", good_bvh[:close] + good_bvh[close + 4:],
        "one closing brace of the hierarchy removed", f":{n_motion - 1}")
    bvh("extra_brace", good_bvh.replace("MOTION", "}\nMOTION", 1),
        "one closing brace too many before MOTION", f":{n_motion}")
    bvh("joint_without_name", good_bvh.replace("JOINT chest", "JOINT", 1),
        "JOINT keyword without a name", ":7")
    bvh("offset_non_numeric", good_bvh.replace("OFFSET 0.000000", "OFFSET zero", 1),
        "OFFSET zero ...", ":4")
    bvh("no_motion", good_bvh[: good_bvh.index("MOTION")], "the MOTION section is absent",
        f":{n_motion - 1}")
    bvh("frames_count", good_bvh.replace(f"Frames: {N_FRAMES}", f"Frames: {N_FRAMES + 1}"),
        "Frames: 4 with 3 frame lines", f":{n_last}")
    bvh("frame_time_zero", "\n".join(
        "Frame Time: 0" if ln.startswith("Frame Time") else ln for ln in bvh_lines),
        "Frame Time: 0", f":{n_motion + 2}")
    bvh("short_frame_line", last_values(good_bvh, lambda v: " ".join(v[:-1])),
        "the last frame line lacks one value", f":{n_last}")
    bvh("non_numeric_value", last_values(good_bvh, lambda v: " ".join([*v[:-1], "x"])),
        "a channel value 'x'", f":{n_last}")
    bvh("inf_value", last_values(good_bvh, lambda v: " ".join([*v[:-1], "inf"])),
        "a channel value inf", f":{n_last}")
    bvh("empty", "", "an empty file", ":1")

    # --- ground truth (directories of gt_skel_gbl_ori.txt + gt_skel_gbl_pos.txt)
    ori, pos = _truth_files(out)

    def gt(name: str, what: str, where: str | None, names: str, ori_text: str | None = ori,
           pos_text: str | None = pos) -> None:
        d = out / f"gt_{name}"
        d.mkdir(exist_ok=True)
        for fname, text in (("gt_skel_gbl_ori.txt", ori_text), ("gt_skel_gbl_pos.txt",
                                                                 pos_text)):
            if text is not None:
                (d / fname).write_bytes(text.encode("utf-8"))
        _bad(d.name, what, where, names=f"{d.name}/{names}", kind="truth")

    gt("header_20_joints", "orientation header lists 20 joints, the lines have 21 groups",
       ":1", "gt_skel_gbl_ori.txt", ori_text=_drop_gt_joint_from_header(ori))
    gt("line_20_groups", "a position line with 20 joint groups for 21 names", ":3",
       "gt_skel_gbl_pos.txt", pos_text=_drop_gt_group(pos, 3))
    gt("unknown_joint", "joint 'Tail' in the orientation header", ":1",
       "gt_skel_gbl_ori.txt", ori_text=ori.replace("Spine1", "Tail", 1))
    gt("duplicated_joint", "joint Spine listed twice in the position header", ":1",
       "gt_skel_gbl_pos.txt", pos_text=pos.replace("Spine1", "Spine", 1))
    gt("frames_differ", "the position file has one frame fewer", ":3", "gt_skel_gbl_pos.txt",
       pos_text=pos.rstrip("\n").rsplit("\n", 1)[0] + "\n")
    gt("non_unit", "an orientation of norm 1.5", ":2", "gt_skel_gbl_ori.txt",
       ori_text=_scale_first_gt_quaternion(ori, 1.5))
    gt("missing_pos", "gt_skel_gbl_pos.txt is absent", None, "gt_skel_gbl_pos.txt",
       pos_text=None)

    # --- subject profiles (run with a good capture through --profile)
    def profile(name: str, text: str, what: str, where: str | None) -> None:
        p = out / f"profile_{name}.toml"
        p.write_bytes(text.encode("utf-8"))
        _bad(p.name, what, where, kind="profile")

    profile("hinge_axis_along_bone", "[segments.right_lower_leg]\nhinge_axis = [0, 0, 1]\n",
            "knee hinge axis along the thigh",
            ": field segments.right_lower_leg.hinge_axis")
    profile("hinge_axis_near_bone",
            "[segments.left_lower_leg]\nhinge_axis = [0.2, 0.0, 1.0]\n",
            "knee hinge axis 11° from the thigh (at least 45° required)",
            ": field segments.left_lower_leg.hinge_axis")
    profile("not_toml", "[segments.right_lower_leg\nlength = 0.4\n", "unclosed table header",
            ":1")
    profile("unknown_segment", "[segments.tail]\nlength = 0.4\n", "segment 'tail'",
            ": field segments.tail")


def _scale_first_gt_quaternion(text: str, factor: float) -> str:
    lines = _lines(text)
    groups = lines[1].split("\t")
    groups[0] = " ".join(repr(float(x) * factor) for x in groups[0].split())
    lines[1] = "\t".join(groups)
    return "\n".join(lines)


# ---------------------------------------------------------------- odd/ (valid)
def build_odd(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    ODD.clear()
    all3 = {"chest": 0, "right_lower_leg": 0}

    def tc(name: str, data: str | bytes, what: str, missing: dict[str, int],
           frames: int = N_FRAMES, **kwargs) -> None:
        stem = f"tc_{name}"
        _write_capture(out, stem, data, **kwargs)
        aux = "_AuxFields" if kwargs.get("aux") else ""
        _odd(f"{stem}_Xsens{aux}.sensors", what, missing=missing, frames=frames)

    tc("crlf", GOOD.replace("\n", "\r\n"), "CRLF line ends", all3)
    tc("lone_cr", GOOD.replace("\n", "\r"), "old-Mac CR line ends", all3)
    tc("mixed_endings", "".join(ln + ("\r\n" if i % 2 else "\n")
                                for i, ln in enumerate(GOOD.splitlines())),
       "LF and CRLF alternating", all3)
    tc("bom", "\ufeff" + GOOD, "UTF-8 byte-order mark", all3)
    tc("bom_crlf_calibration", "\ufeff" + GOOD.replace("\n", "\r\n"),
       "BOM + CRLF in the capture and in both calibration files", all3,
       ref="\ufeff" + REF.replace("\n", "\r\n"), bone="\ufeff" + BONE.replace("\n", "\r\n"))
    tc("spaces", GOOD.replace("\t", "   "), "runs of spaces instead of tabs", all3)
    tc("blank_lines", GOOD.replace("\n2\n", "\n\n2\n\n"), "blank lines between frames", all3)
    tc("nan_quaternion", set_field(GOOD, _sensor_line(2, "R_LowLeg"), 1, "nan"),
       "R_LowLeg of frame 2 has a NaN component: a missing sample (its knee and ankle angles "
       "are missing in that frame)", {"right_lower_leg": 1, "right_foot": 1, "left_lower_leg": 0})
    zero = GOOD
    for f in range(1, 5):
        zero = set_field(zero, _sensor_line(1, "Pelvis"), f, "0")
    tc("zero_quaternion", zero, "Pelvis of frame 1 is (0, 0, 0, 0): a missing sample (the "
       "joints below it have no angle in that frame)",
       {"chest": 1, "right_upper_leg": 1, "left_upper_leg": 1, "right_lower_leg": 0})
    seg = GOOD
    for t in (1, 2, 3):
        for f in range(1, 5):
            seg = set_field(seg, _sensor_line(t, "R_UpArm"), f, "nan")
    tc("all_nan_segment", seg, "R_UpArm is NaN in every frame (a lost sensor): shoulder and "
       "elbow angles missing", {"right_upper_arm": 3, "right_lower_arm": 3, "left_upper_arm": 0})
    low = GOOD
    for f, v in zip(range(1, 5), ("0.71", "0.71", "0", "0"), strict=True):
        low = set_field(low, _sensor_line(1, "L_UpLeg"), f, v)
    tc("low_precision", low, "0.71 0.71 0 0 (norm 1.004, explained by 2 decimals)",
       {"left_upper_leg": 0})
    tc("zero_frames", "13\t0\n", "a header and no frames", {}, frames=0)
    tc("one_frame", sensors_text(1), "a single frame", {"chest": 0}, frames=1)
    tc("aux_fields", GOOD_AUX, "AuxFields variant (gyro + magnetometer)", all3, aux=True)

    # CSV
    good_csv = csv_text()
    p = out / "csv_crlf_bom.csv"
    p.write_bytes(("\ufeff" + good_csv.replace("\n", "\r\n")).encode("utf-8"))
    _odd(p.name, "BOM + CRLF", missing={"chest": 0})
    header = good_csv.split("\n", 1)[0].split(",")
    keep = [i for i, h in enumerate(header) if not h.startswith("head_")]
    p = out / "csv_no_head_columns.csv"
    p.write_bytes("\n".join(",".join(ln.split(",")[i] for i in keep) if ln else ln
                            for ln in good_csv.split("\n")).encode())
    _odd(p.name, "no head_* columns: the head is missing in every frame",
         missing={"head": 3, "chest": 0})
    lines = good_csv.split("\n")
    cells = lines[2].split(",")
    for c in ("left_lower_arm_w", "left_lower_arm_x", "left_lower_arm_y", "left_lower_arm_z"):
        cells[header.index(c)] = ""
    lines[2] = ",".join(cells)
    p = out / "csv_empty_cells.csv"
    p.write_bytes("\n".join(lines).encode())
    _odd(p.name, "empty left_lower_arm cells in frame 1: a missing sample",
         missing={"left_lower_arm": 1})
    p = out / "csv_header_only.csv"
    p.write_bytes(good_csv.split("\n", 1)[0].encode() + b"\n")
    _odd(p.name, "the header and no rows", frames=0)

    # NPZ
    e = npz_entries()
    o = e["orientations"].copy()
    o[:, 9] = np.nan
    o[1, 0] = 0.0
    save_npz(out / "npz_missing.npz", _with(e, orientations=o))
    _odd("npz_missing.npz", "left lower leg NaN in all frames, pelvis all-zero in frame 1",
         missing={"left_lower_leg": 3, "left_foot": 3, "chest": 1, "right_upper_leg": 1,
                  "right_lower_leg": 0})
    save_npz(out / "npz_float32.npz", _with(e, orientations=e["orientations"].astype(
        np.float32)))
    _odd("npz_float32.npz", "float32 orientations (unit within 1e-6)", missing={"chest": 0})
    save_npz(out / "npz_zero_frames.npz", npz_entries(0))
    _odd("npz_zero_frames.npz", "0 frames", frames=0)
    save_npz(out / "npz_one_frame.npz", npz_entries(1))
    _odd("npz_one_frame.npz", "1 frame", frames=1, missing={"chest": 0})

    # BVH
    good_bvh = bvh_text()
    p = out / "bvh_crlf.bvh"
    p.write_bytes(good_bvh.replace("\n", "\r\n").encode())
    _odd(p.name, "CRLF line ends", missing={"chest": 0})
    p = out / "bvh_duplicated_joint.bvh"
    p.write_bytes(good_bvh.replace("JOINT left_foot", "JOINT right_foot", 1).encode())
    _odd(p.name, "two joints named right_foot: the first is used, the second ignored and "
         "noted, so the left foot is missing", missing={"left_foot": 3, "right_foot": 0})
    p = out / "bvh_one_frame.bvh"
    p.write_bytes(bvh_text(1).encode())
    _odd(p.name, "1 frame", frames=1, missing={"chest": 0})


# ---------------------------------------------------------------- README
def _readme(title: str, intro: str, cases: list[Case], odd: bool) -> str:
    rows = []
    for c in cases:
        if odd:
            miss = ", ".join(f"{k} {v}" for k, v in c.missing.items()) or "–"
            frames = N_FRAMES if c.frames is None else c.frames
            rows.append(f"| `{c.file}` | {c.what} | {frames} | {miss} |")
        else:
            names = f"`{c.names or c.file}{c.where or ''}`" + ("" if c.where else " (any place)")
            run = {"capture": "inspect, edit", "truth": "eval --truth",
                   "profile": "inspect/edit --profile"}[c.kind]
            rows.append(f"| `{c.file}` | {c.what} | {names} | {run} |")
    head = ("| file | what is odd | frames | missing frames (inspect --json) |\n"
            "|---|---|---|---|" if odd else
            "| file | what is wrong | error names | run through |\n|---|---|---|---|")
    return f"# {title}\n\n{intro}\n\n{head}\n" + "\n".join(rows) + "\n"


BAD_INTRO = """\
Malformed inputs, one defect each, generated by `make_corpus.py` (run it from the repository root
and commit the result). `tests/test_robustness_cli.py` runs every one through the real command
(`python -m motionsphere inspect FILE` and `edit FILE -o OUT`; ground-truth directories through
`eval CAPTURE --truth DIR`; profiles through `--profile`) and requires: exit code 2, exactly one
line on stderr naming the file and the line or field, no traceback, nothing written at OUT (no
temporary file either) and the input unchanged. See `docs/robustness.md`.

A `.sensors` case comes with its two calibration files (`<stem>_calib_imu_ref.txt`,
`<stem>_calib_imu_bone.txt`), good unless the case is about them. Line numbers are 1-based."""

ODD_INTRO = """\
Odd but valid inputs, generated by `../bad/make_corpus.py`. Each must be accepted by `inspect`
and `edit` (exit 0) and `inspect --json` must report the missing frames listed (NaN or all-zero
quaternions are missing samples, never invented). The 10⁶-frame case is generated in a
temporary directory by the test, not stored."""


def build(bad_dir: Path = HERE, odd_dir: Path = ODD_DIR) -> tuple[list[Case], list[Case]]:
    """Write both sets (replacing generated files) and their READMEs; return the case tables."""
    for d in (bad_dir, odd_dir):
        if d.exists():
            for p in d.iterdir():
                if p.name in ("make_corpus.py", "__pycache__"):
                    continue
                shutil.rmtree(p) if p.is_dir() else p.unlink()
    build_bad(bad_dir)
    build_odd(odd_dir)
    (bad_dir / "README.md").write_text(
        _readme("Bad-input corpus", BAD_INTRO, BAD, odd=False), encoding="utf-8")
    (odd_dir / "README.md").write_text(
        _readme("Odd-but-valid inputs", ODD_INTRO, ODD, odd=True), encoding="utf-8")
    return list(BAD), list(ODD)


if __name__ == "__main__":
    bad, odd = build()
    print(f"{len(bad)} bad cases in {HERE}, {len(odd)} odd-but-valid in {ODD_DIR}",
          file=sys.stderr)
