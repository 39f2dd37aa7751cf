"""The main job through the real command line: synth → inspect → edit → eval, and demo."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from motionsphere import io
from motionsphere.cli import main

STATS = {"median", "p95", "max"}
DRIFT = {"mean", "max", "rmse"}


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "motionsphere", *args], capture_output=True, text=True,
        timeout=300, cwd=cwd,
    )


@pytest.fixture(scope="module")
def walk(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("walk")
    args = ["synth", "-o", str(out), "--motion", "walk", "--seconds", "30", "--seed", "0"]
    assert main(args) == 0
    return out


def test_inspect_json_on_totalcapture_layout(walk, capsys):
    assert main(["inspect", str(walk / "s1_walk_Xsens.sensors"), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["frames"] == 1800
    for name in ("right_lower_leg", "left_lower_leg", "right_lower_arm", "left_lower_arm"):
        seg = report["segments"][name]
        for key in ("lateral_swing_deg", "relative_twist_deg", "flexion_deg"):
            assert set(seg[key]) == STATS
        assert 0.0 < seg["kua_fraction"] <= 1.0
        assert seg["missing_frames"] == 0
    # issue 2: knee lateral swing p95 in the 8–11° range measured on real data (DESIGN §6)
    knees = [report["segments"][n]["lateral_swing_deg"]["p95"]
             for n in ("right_lower_leg", "left_lower_leg")]
    assert 8.0 <= float(np.mean(knees)) <= 11.0


def test_edit_then_inspect_shows_hinges(walk, tmp_path, capsys):
    out = tmp_path / "edited" / "s1_walk_Xsens.sensors"
    out.parent.mkdir()
    source = walk / "s1_walk_Xsens.sensors"
    before = source.read_bytes()
    assert main(["edit", str(source), "-o", str(out)]) == 0
    assert source.read_bytes() == before  # the input is never modified
    assert (out.parent / "s1_walk_calib_imu_ref.txt").exists()
    capsys.readouterr()
    assert main(["inspect", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    # The edited quaternions are written with six decimals, as the dataset's: each rotation
    # reads back within 2e-6 rad (docs/formats.md), so a knee's relative angles within
    # 2 × 2e-6 rad = 2.3e-4 degrees of the edit's zero.
    for name in ("right_lower_leg", "left_lower_leg"):
        assert report["segments"][name]["lateral_swing_deg"]["max"] < 2.3e-4
        assert report["segments"][name]["relative_twist_deg"]["max"] < 2.3e-4
        # Frames the edit clamped at full extension lie on the KCA border; rounding to six
        # decimals moves some of them up to 4e-6 rad past it (the border tolerance is 1e-9).
        assert report["segments"][name]["kua_fraction"] < 1e-3
    # accelerations and every other channel survive bit-for-bit
    a, b = io.read(source), io.read(out)
    assert np.array_equal(a.channels["acc"], b.channels["acc"])
    untouched = [a.skeleton.index(n) for n in ("pelvis", "chest", "head", "right_foot")]
    assert np.array_equal(a.orientations[:, untouched], b.orientations[:, untouched])


def test_edit_refuses_existing_output_and_input(walk, tmp_path):
    source = walk / "walk.npz"
    target = tmp_path / "out.npz"
    target.write_bytes(b"keep me")
    result = run_cli("edit", str(source), "-o", str(target))
    assert result.returncode == 2 and "--force" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert target.read_bytes() == b"keep me"
    result = run_cli("edit", str(source), "-o", str(source))
    assert result.returncode == 2 and "Traceback" not in result.stderr


def test_eval_json_has_the_design_keys(walk, tmp_path, capsys):
    plot = tmp_path / "fig9.png"
    assert main(["eval", str(walk / "s1_walk_Xsens.sensors"), "--truth", str(walk),
                 "--json", "--plot", str(plot)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["frames"] == 1800
    seg = report["segments"]["right_lower_leg"]
    for key in ("lateral_swing_deg", "relative_twist_deg", "orientation_error_deg"):
        assert set(seg[key]) >= {"shmd", "ehmd"}
        assert set(seg[key]["shmd"]) == STATS
    assert set(seg["kua_fraction"]) >= {"shmd", "ehmd"}
    assert seg["lateral_swing_deg"]["ehmd"]["max"] < 1e-6 < seg["lateral_swing_deg"]["shmd"]["p95"]
    assert set(report["joint_position_error_cm"]) >= {"shmd", "ehmd"}
    assert set(report["joint_position_error_cm"]["ehmd"]) == STATS
    drift = report["pelvis_drift_cm"]
    assert set(drift) >= {"shmd", "ehmd", "truth_orientations"}
    for value in drift.values():
        assert set(value) >= DRIFT
    # the estimator's floor: truth orientations drift far less than the sensors
    assert drift["truth_orientations"]["mean"] < drift["shmd"]["mean"]
    # pose preserving: the eight limbs' ends hardly move
    assert abs(report["joint_position_error_cm"]["ehmd"]["median"]
               - report["joint_position_error_cm"]["shmd"]["median"]) < 0.5
    # the paper's Fig. 9
    from matplotlib.image import imread

    image = imread(plot)
    assert image.shape[0] > 300 and image.shape[1] > 600 and image.std() > 0.05


def test_edit_and_eval_through_keyframes(walk, tmp_path, capsys):
    source = walk / "walk.npz"
    out = tmp_path / "kf.npz"
    assert main(["edit", str(source), "-o", str(out), "--keyframes", "auto", "--count", "40",
                 "--interp", "spline"]) == 0
    edited = io.read(out)
    full = io.read(source)
    assert edited.n_frames == full.n_frames
    capsys.readouterr()
    assert main(["eval", str(source), "--truth", str(walk), "--json",
                 "--keyframes", "0,300,600,900,1200,1500,1799", "--interp", "cubic"]) == 0
    report = json.loads(capsys.readouterr().out)
    kf = report["keyframes"]
    assert kf["frames"] == [0, 300, 600, 900, 1200, 1500, 1799]
    assert kf["interp"] == "cubic"
    leg = kf["artifacts"]["segments"]["right_lower_leg"]
    # interpolating 7 keys over 30 s of walking is far from the per-frame edit: measured, shown
    assert leg["vs_full_edit_deg"]["p95"] > 5.0
    assert leg["vs_truth_deg"]["median"] > leg["full_edit_vs_truth_deg"]["median"]
    result = run_cli("edit", str(source), "-o", str(tmp_path / "bad.npz"),
                     "--keyframes", "5,3,x")
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1


def test_demo_writes_everything(tmp_path):
    result = run_cli("demo", "-o", "out", "--seconds", "8", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    out = tmp_path / "out"
    for rel in ("capture/s1_walk_Xsens.sensors", "capture/gt_skel_gbl_pos.txt",
                "edited/s1_walk_Xsens.sensors", "edited/s1_walk_calib_imu_bone.txt",
                "pelvis_trajectory.png", "sphere_right_lower_leg.png"):
        assert (out / rel).exists(), rel
    assert "EHMD" in result.stdout and "pelvis_trajectory.png" in result.stdout


def test_help_on_every_command():
    for command in ("demo", "synth", "inspect", "edit", "eval", "plot", "view", "stream",
                    "replay", "bench"):
        result = run_cli(command, "--help")
        assert result.returncode == 0, (command, result.stderr)
        assert "usage: motionsphere " + command in result.stdout


def test_edit_never_replaces_the_inputs_calibration_files(walk, tmp_path):
    """``X_Xsens_AuxFields.sensors`` shares ``X``'s calibration files: refused, even --force."""
    import shutil

    for name in ("s1_walk_Xsens.sensors", "s1_walk_calib_imu_ref.txt",
                 "s1_walk_calib_imu_bone.txt"):
        shutil.copy(walk / name, tmp_path / name)
    stamp = (tmp_path / "s1_walk_calib_imu_ref.txt").stat().st_mtime_ns
    result = run_cli("edit", str(tmp_path / "s1_walk_Xsens.sensors"), "-o",
                     str(tmp_path / "s1_walk_Xsens_AuxFields.sensors"), "--force")
    assert result.returncode == 2 and "INPUT's calibration" in result.stderr
    assert (tmp_path / "s1_walk_calib_imu_ref.txt").stat().st_mtime_ns == stamp
    assert not (tmp_path / "s1_walk_Xsens_AuxFields.sensors").exists()


def test_view_on_an_address_it_cannot_bind_exits_2(walk):
    """viser binds in a thread; the command must not wait forever when that fails."""
    result = run_cli("view", str(walk / "walk.npz"), "--host", "192.0.2.1", "--port", "8765")
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1].startswith(
        "motionsphere view: error: --host/--port: cannot serve on 192.0.2.1:8765")
    assert "Traceback" not in result.stderr


def test_an_error_raised_while_handling_ctrl_c_still_counts_as_interrupted():
    """zipfile's close raises ValueError when Ctrl-C hits np.savez: exit 130, not a crash."""
    from motionsphere.cli import _caused_by_interrupt

    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise ValueError("Can't close the ZIP file: open writing handle")  # noqa: B904
    except ValueError as exc:
        assert _caused_by_interrupt(exc)
    assert not _caused_by_interrupt(ValueError("a real bug"))
