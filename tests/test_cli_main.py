"""The main job through the real command line: synth → inspect → edit → eval, and demo."""

from __future__ import annotations

import json
import re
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
    # knee lateral swing p95 in the 10–14° range of a real level walk (Xsens against Vicon)
    knees = [report["segments"][n]["lateral_swing_deg"]["p95"]
             for n in ("right_lower_leg", "left_lower_leg")]
    assert 10.0 <= float(np.mean(knees)) <= 14.0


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
        # near full extension the knee keeps up to the default 7° laxity (the KCA's band)
        # about its own lateral zero δ (which inspect finds again on the edited data);
        # six decimals move a rotation by at most 2e-6 rad
        delta = abs(report["hinge_fit"][name]["lateral_zero_deg"])
        assert 0.0 < delta <= 7.0
        assert report["segments"][name]["lateral_swing_deg"]["max"] <= delta + 7.0 + 2.3e-4
        assert report["segments"][name]["relative_twist_deg"]["max"] < 2.3e-4
        # Frames the edit left at the laxity's edge or clamped at full extension lie on the
        # KCA border; rounding to six decimals moves some of them up to 4e-6 rad past it (the
        # border tolerance is 1e-9): under 1% of the frames.
        assert report["segments"][name]["kua_fraction"] < 1e-2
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
    # at most the 7° laxity kept near full extension about the knee's own lateral zero δ,
    # none where the knee is bent
    delta = abs(report["hinge_fit"]["right_lower_leg"]["lateral_zero_deg"])
    assert seg["lateral_swing_deg"]["ehmd"]["max"] <= delta + 7.0 + 1e-6
    assert seg["kua_fraction"]["ehmd"] == 0.0  # the KCA band is centred on δ as well
    assert seg["lateral_swing_deg"]["ehmd"]["p95"] < seg["lateral_swing_deg"]["shmd"]["p95"]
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
    # the whole report on stdout (table, drift, joint error), only progress on stderr
    assert "pelvis drift" in result.stdout and "joint position error" in result.stdout
    assert "synthesizing" in result.stderr
    for word in ("drift", "joint position", "EHMD", "SHMD", "cm"):
        assert word not in result.stderr, word

    # an earlier demo is never replaced silently: refused, nothing written …
    from motionsphere.cli.demo_cmd import demo_files

    files = demo_files(out, "walk")
    assert all(f.exists() for f in files)  # the list is what the demo writes
    before = {f: (f.read_bytes(), f.stat().st_mtime_ns) for f in files}
    again = run_cli("demo", "-o", "out", "--seconds", "4", "--seed", "3", cwd=tmp_path)
    assert again.returncode == 2
    assert again.stderr.strip().splitlines() == [again.stderr.strip()]
    assert "--force" in again.stderr and again.stdout == ""
    assert {f: (f.read_bytes(), f.stat().st_mtime_ns) for f in files} == before
    # … and --force (what `make demo` passes) replaces it
    forced = run_cli("demo", "-o", "out", "--seconds", "4", "--seed", "3", "--force",
                     cwd=tmp_path)
    assert forced.returncode == 0, forced.stderr
    assert (out / "capture/s1_walk_Xsens.sensors").read_bytes() != before[files[0]][0]


def test_make_demo_owns_its_folder():
    """`make demo` twice in a row must work: its demo command passes --force."""
    makefile = (Path(__file__).resolve().parents[1] / "Makefile").read_text()
    recipe = makefile.split("\ndemo:", 1)[1].split("\n\n", 1)[0]
    assert "motionsphere demo -o demo-output --force" in recipe


def test_synth_refuses_to_overwrite_a_capture(walk, tmp_path):
    """A 30 s capture must not silently become a 5 s one: exit 2, every file as it was."""
    from motionsphere.cli.synth_cmd import capture_files

    files = capture_files(walk, "walk")
    assert sorted(files) == sorted(p for p in walk.iterdir())  # exactly what synth wrote
    before = {f: f.read_bytes() for f in files}
    result = run_cli("synth", "-o", str(walk), "--seconds", "5")
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr.startswith("motionsphere synth: error: ")
    assert "--force" in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert {f: f.read_bytes() for f in files} == before
    # a single existing file of the capture is enough to refuse
    lone = tmp_path / "lone"
    lone.mkdir()
    (lone / "truth.npz").write_bytes(b"keep me")
    result = run_cli("synth", "-o", str(lone), "--motion", "rom", "--seconds", "1")
    assert result.returncode == 2 and "truth.npz" in result.stderr
    assert sorted(p.name for p in lone.iterdir()) == ["truth.npz"]
    assert (lone / "truth.npz").read_bytes() == b"keep me"
    forced = run_cli("synth", "-o", str(lone), "--motion", "rom", "--seconds", "1", "--force")
    assert forced.returncode == 0, forced.stderr
    assert [Path(line) for line in forced.stdout.split()] == capture_files(lone, "rom")
    assert io.read(lone / "s1_rom_Xsens.sensors").n_frames == 60


def _into_closed_pipe(*args: str) -> subprocess.CompletedProcess:
    """Run the command with stdout on a real pipe whose reader has already gone."""
    import os

    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        return subprocess.run([sys.executable, "-m", "motionsphere", *args], stdout=write_end,
                              stderr=subprocess.PIPE, text=True, timeout=300)
    finally:
        os.close(write_end)


@pytest.mark.parametrize("json_flag", [["--json"], []], ids=["json", "table"])
def test_a_closed_pipe_ends_quietly_with_141(walk, json_flag):
    """``inspect … | head``: no message, status 128 + SIGPIPE as for other tools."""
    from motionsphere.cli import EXIT_BROKEN_PIPE

    assert EXIT_BROKEN_PIPE == 128 + 13
    result = _into_closed_pipe("inspect", *json_flag, str(walk / "s1_walk_Xsens.sensors"))
    assert result.returncode == EXIT_BROKEN_PIPE
    assert result.stderr == ""


def test_head_closing_the_pipe_through_a_shell(walk):
    """The user's own pipeline: ``eval --json … | head -c 10``.  ``head`` may or may not have
    gone by the time the report is written; either way the shell sees no error message and
    the status is 0 or 141, never 2."""
    import shlex

    command = (f"{shlex.quote(sys.executable)} -m motionsphere eval --json "
               f"{shlex.quote(str(walk / 's1_walk_Xsens.sensors'))} --truth "
               f"{shlex.quote(str(walk))} | head -c 10; echo \" ${{PIPESTATUS[0]}}\"")
    result = subprocess.run(["bash", "-c", command], capture_output=True, text=True,
                            timeout=300)
    assert result.stdout.startswith("{\n")
    assert result.stdout.split()[-1] in ("0", "141")
    assert result.stderr == ""


def test_stderr_lines_are_not_wrapped_in_logs(walk, tmp_path):
    """Piped stderr (a log, CI) keeps each message on one line, however long."""
    result = run_cli("edit", str(walk / "walk.npz"), "-o", str(tmp_path / "e.npz"))
    assert result.returncode == 0, result.stderr
    lines = [ln for ln in result.stderr.splitlines() if "parent twist" in ln]
    assert len(lines) == 2  # the median and max rows of the per-pair table
    for line in lines:  # each row whole on one line, wider than 80 columns
        assert len(line) > 80 and line.startswith("│") and line.rstrip().endswith("│"), line


def test_bvh_offsets_have_fixed_decimals(walk, tmp_path):
    """Offsets in µm, never ``5.551115123125783e-17``; the same values within that."""
    import re

    from motionsphere import quaternion as qt

    result = run_cli("edit", str(walk / "walk.npz"), "-o", str(tmp_path / "e.bvh"))
    assert result.returncode == 0, result.stderr
    text = (tmp_path / "e.bvh").read_text()
    offsets = [line.split()[1:] for line in text.splitlines() if "OFFSET" in line]
    assert offsets
    for numbers in offsets:
        assert all(re.fullmatch(r"-?\d+\.\d{6}", x) for x in numbers), numbers
        assert not any(x.startswith("-") and float(x) == 0.0 for x in numbers)  # no -0.000000
    # the joints' offsets (rotated into the world by the parent's rest pose) within 0.5 µm
    sk = io.read(walk / "walk.npz").skeleton
    world = [qt.rotate(sk.rest[p], sk.offsets()[i]) for i, p in enumerate(sk.parents) if p >= 0]
    written = np.array([[float(x) for x in o] for o in offsets])
    for w in world:
        assert np.min(np.max(np.abs(written - w), axis=1)) <= 5e-7 + 1e-12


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


#: What a clone of the project cannot follow: notes outside it, and numbers of issues in a
#: tracker it does not have ("#12"; colours such as "#1f3f73" are not matched).
OUTSIDE_REFERENCE = re.compile(r"DESIGN|\.\./shared|\b[Ii]ssues? ?#?\d+|(?<![\w&#/])#\d{1,4}\b")


def _self_contained(text: str, where: str) -> None:
    for number, line in enumerate(text.splitlines(), 1):
        found = OUTSIDE_REFERENCE.search(line)
        assert found is None, f"{where}:{number}: {found.group(0)!r} in {line.strip()!r}"


def test_the_project_explains_itself():
    """Package sources, README and docs/ point only inside the project."""
    root = Path(__file__).resolve().parents[1]
    texts = [*sorted((root / "src").rglob("*.py")), root / "README.md",
             *sorted((root / "docs").glob("*.md"))]
    assert len(texts) > 40
    for path in texts:
        _self_contained(path.read_text(encoding="utf-8"), str(path.relative_to(root)))
    # the documents the README promises exist
    for name in ("architecture", "conventions", "mathematics", "reports"):
        assert (root / "docs" / f"{name}.md").is_file(), name
    assert OUTSIDE_REFERENCE.search("see DESIGN §4") and OUTSIDE_REFERENCE.search("(issue 8)")
    assert OUTSIDE_REFERENCE.search("fixed in #12") and not OUTSIDE_REFERENCE.search("#1f3f73")


def test_every_help_text_is_self_contained(capsys):
    from motionsphere.cli import COMMANDS

    for argv in ([], *([c] for c in COMMANDS)):
        with pytest.raises(SystemExit) as done:
            main([*argv, "--help"])
        assert done.value.code == 0
        text = capsys.readouterr().out
        assert text.startswith("usage: motionsphere")
        _self_contained(text, f"motionsphere {' '.join(argv)} --help")


def _json_keys(obj, prefix: str = "") -> set[str]:
    """Every key of a report, with segment names and file paths left out."""
    from motionsphere import totalcapture_skeleton

    names = set(totalcapture_skeleton().names)
    keys: set[str] = set()
    if isinstance(obj, dict):
        for k, v in obj.items():
            if k not in names:
                keys.add(k)
            keys |= _json_keys(v)
    return keys


def test_the_report_documentation_has_every_key(walk, capsys):
    """docs/reports.md names every key that inspect, eval (with key frames) and edit print."""
    doc = (Path(__file__).resolve().parents[1] / "docs" / "reports.md").read_text()
    documented = {*re.findall(r"`([a-z0-9_]+)", doc), *re.findall(r"\.([a-z0-9_]+)", doc),
                  *re.findall(r'"([a-z0-9_.]+)"', doc)}  # `key`, `a.key`, {"key": …}, "0.25"
    source = walk / "s1_walk_Xsens.sensors"
    keys: set[str] = set()
    for argv in (["inspect", str(source)],
                 ["eval", str(source), "--truth", str(walk), "--keyframes", "0,600,1799"]):
        assert main([*argv, "--json"]) == 0
        keys |= _json_keys(json.loads(capsys.readouterr().out))
    missing = sorted(keys - documented)
    assert not missing, f"keys without a line in docs/reports.md: {missing}"
