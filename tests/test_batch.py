"""Whole datasets in one command: several inputs and globs, --jobs, per-file failures."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from motionsphere import io
from motionsphere.cli import main
from motionsphere.synth import synthesize, write_capture

NAMES = ("walk00", "walk01", "walk02")


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """Three short synthetic captures in TotalCapture layout, one folder each (with truth)."""
    root = tmp_path_factory.mktemp("captures")
    for seed, name in enumerate(NAMES):
        write_capture(synthesize("walk", seconds=2.0, seed=seed), root / name, name=name)
    return root


def sensors(root: Path) -> list[Path]:
    return sorted(root.glob("*/*.sensors"))


@pytest.fixture
def with_corrupt(dataset, tmp_path) -> Path:
    """The dataset plus a capture whose .sensors file is truncated."""
    root = tmp_path / "set"
    for path in dataset.rglob("*"):
        if path.is_file():
            target = root / path.relative_to(dataset)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(path.read_bytes())
    bad = root / "walk01" / "s1_walk01_Xsens.sensors"
    text = bad.read_text().splitlines()
    bad.write_text("\n".join(text[: len(text) // 2 - 3]) + "\n")
    return root


def run_json(capsys, argv: list[str]) -> tuple[int, dict]:
    code = main(argv)
    captured = capsys.readouterr()
    run_json.stderr = captured.err
    return code, json.loads(captured.out)


def test_batch_edit_writes_all_and_equals_single_edits(dataset, tmp_path, capsys):
    out = tmp_path / "edited"
    code, report = run_json(capsys, ["edit", str(dataset / "*" / "*.sensors"), "-o", str(out),
                                     "--format", "npz", "--json"])
    assert code == 0
    assert report["failed"] == {}
    assert sorted(report["files"]) == [str(p) for p in sensors(dataset)]
    for path in sensors(dataset):
        written = out / path.with_suffix(".npz").name
        assert report["files"][str(path)]["written"] == [str(written)]
        single = tmp_path / f"single_{path.stem}.npz"
        assert main(["edit", str(path), "-o", str(single)]) == 0
        a, b = io.read(written), io.read(single)
        assert np.array_equal(a.orientations, b.orientations)
        # and it is an edit: the knees/elbows changed, the input did not
        assert not np.array_equal(a.orientations, io.read(path).orientations)
    capsys.readouterr()


def test_batch_edit_keeps_the_input_format(dataset, tmp_path, capsys):
    out = tmp_path / "same-format"
    assert main(["edit", *map(str, sensors(dataset)), "-o", str(out)]) == 0
    for path in sensors(dataset):
        assert (out / path.name).is_file()
        assert (out / path.name.replace("_Xsens.sensors", "_calib_imu_ref.txt")).is_file()
    assert "3 of 3 files done" in capsys.readouterr().out


def test_corrupt_file_reported_others_done_exit_1(with_corrupt, tmp_path, capsys):
    out = tmp_path / "edited"
    code, report = run_json(capsys, ["edit", str(with_corrupt / "**" / "*.sensors"), "-o",
                                     str(out), "--format", "npz", "--json", "--jobs", "2"])
    assert code == 1
    bad = str(with_corrupt / "walk01" / "s1_walk01_Xsens.sensors")
    assert list(report["failed"]) == [bad]
    assert "\n" not in report["failed"][bad] and "s1_walk01_Xsens.sensors" in report["failed"][bad]
    assert sorted(report["files"]) == sorted(str(p) for p in sensors(with_corrupt) if str(p) != bad)
    assert sorted(p.name for p in out.iterdir()) == ["s1_walk00_Xsens.npz", "s1_walk02_Xsens.npz"]
    # inspect and eval report it the same way
    code, rep = run_json(capsys, ["inspect", str(with_corrupt / "*" / "*.sensors"), "--json"])
    assert code == 1 and list(rep["failed"]) == [bad] and len(rep["files"]) == 2
    code, rep = run_json(capsys, ["eval", str(with_corrupt / "*" / "*.sensors"), "--json",
                                  "--truth", "beside"])
    assert code == 1 and list(rep["failed"]) == [bad] and len(rep["files"]) == 2
    assert "2 of 3 files done, 1 failed" in run_json.stderr  # the summary: stderr with --json


def test_jobs_2_gives_identical_outputs(dataset, tmp_path, capsys):
    outs = {}
    for jobs in ("1", "2"):
        outs[jobs] = tmp_path / f"jobs{jobs}"
        assert main(["edit", str(dataset / "*" / "*.sensors"), "-o", str(outs[jobs]),
                     "--jobs", jobs]) == 0
    files = sorted(p.name for p in outs["1"].iterdir())
    assert len(files) == 9  # 3 captures × (.sensors + 2 calibration files)
    assert files == sorted(p.name for p in outs["2"].iterdir())
    for name in files:
        assert (outs["1"] / name).read_bytes() == (outs["2"] / name).read_bytes()
    capsys.readouterr()
    one = run_json(capsys, ["inspect", str(dataset / "*" / "*.sensors"), "--json"])
    two = run_json(capsys, ["inspect", str(dataset / "*" / "*.sensors"), "--json", "-j", "2"])
    assert one == two


def test_inspect_and_eval_json_keyed_by_file(dataset, capsys):
    paths = sensors(dataset)
    code, rep = run_json(capsys, ["inspect", *map(str, paths), "--json"])
    assert code == 0 and rep["failed"] == {}
    assert sorted(rep["files"]) == [str(p) for p in paths]
    single = run_json(capsys, ["inspect", str(paths[0]), "--json"])[1]
    assert rep["files"][str(paths[0])] == single  # one file: the plain report, as before
    code, rep = run_json(capsys, ["eval", *map(str, paths[:2]), "--truth", "beside", "--json"])
    assert code == 0
    for path in paths[:2]:
        segs = rep["files"][str(path)]["segments"]
        assert "orientation_error_deg" in segs["right_lower_leg"]  # its own truth was found
    single = run_json(capsys, ["eval", str(paths[1]), "--truth", str(paths[1].parent),
                               "--json"])[1]
    assert rep["files"][str(paths[1])]["segments"] == single["segments"]


def test_bad_arguments_exit_2(dataset, tmp_path, capsys):
    paths = [str(p) for p in sensors(dataset)]
    assert main(["inspect", str(tmp_path / "nothing" / "*.sensors")]) == 2
    a_file = tmp_path / "file.npz"
    a_file.write_bytes(b"x")
    assert main(["edit", *paths, "-o", str(a_file)]) == 2
    # two inputs with the same base name would overwrite each other
    other = tmp_path / "other"
    other.mkdir()
    same = other / Path(paths[0]).name
    same.write_bytes(Path(paths[0]).read_bytes())
    assert main(["edit", paths[0], str(same), "-o", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()
    assert main(["edit", paths[0], "-o", str(tmp_path / "x.npz"), "--format", "csv"]) == 2
    assert main(["inspect", *paths, "--jobs", "-1"]) == 2
    err = capsys.readouterr().err
    assert "no file matches" in err and "same output name" in err


def test_existing_output_fails_that_file_only(dataset, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    first = sensors(dataset)[0]
    (out / first.with_suffix(".csv").name).write_text("keep me")
    code, rep = run_json(capsys, ["edit", str(dataset / "*" / "*.sensors"), "-o", str(out),
                                  "--format", "csv", "--json"])
    assert code == 1
    assert "exists" in rep["failed"][str(first)]
    assert len(rep["files"]) == 2
    assert (out / first.with_suffix(".csv").name).read_text() == "keep me"


def test_batch_eval_summary_has_joint_angles_and_drift(dataset, capsys):
    """The dataset summary of eval shows, per file, the knee/elbow joint angle error and the
    pelvis drift (SHMD → EHMD) of that file's JSON report."""
    paths = sensors(dataset)[:2]
    code, rep = run_json(capsys, ["eval", *map(str, paths), "--truth", "beside", "--json"])
    assert code == 0
    assert main(["eval", *map(str, paths), "--truth", "beside"]) == 0
    out = capsys.readouterr().out
    assert "joint angle error" in out and "pelvis drift" in out
    for path in paths:
        r = rep["files"][str(path)]
        drift = r["pelvis_drift_cm"]
        assert f"{drift['shmd']['mean']:.1f} → {drift['ehmd']['mean']:.1f}" in out
        hinges = [s["joint_angle_error_deg"] for s in r["segments"].values()
                  if "joint_angle_error_deg" in s]
        shmd = sum(h["shmd"]["median"] for h in hinges) / len(hinges)
        ehmd = sum(h["ehmd"]["median"] for h in hinges) / len(hinges)
        assert f"{shmd:.1f} → {ehmd:.1f}" in out
