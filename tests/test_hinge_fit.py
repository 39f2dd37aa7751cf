"""Hinges estimated from the data, and the fit check that refuses to make data worse.

Wrong skeletons are built from the skeleton itself (so the tests hold in any segment frames):
the hinge axis negated (flipped), turned 90° about the rest direction d0, or turned 20°.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from motionsphere import Motion, io
from motionsphere import quaternion as qt
from motionsphere.cli import main
from motionsphere.edit import edit_motion, edit_orientations
from motionsphere.errors import HingeFitError, InputError
from motionsphere.hinge_fit import (
    apply_hinges,
    check_hinge_fit,
    estimate_hinges,
    fit_hinges,
    require_hinge_fit,
)
from motionsphere.metrics import orientation_errors
from motionsphere.sphere import segment_angles
from motionsphere.stream import StreamEditor
from motionsphere.synth import synthesize

MOTIONS = ("walk", "rom", "mixed")
WRONG = {"flipped": 180.0, "turned 90°": 90.0, "20° off": 20.0}
OPENSENSE = Path(__file__).resolve().parents[2] / "shared" / "data" / "opensense-example"


def wrong_skeleton(skeleton, turn_deg: float):
    """Every hinge axis turned by ``turn_deg`` about its rest direction d0 (180°: negated)."""
    segments = []
    for _parent, child in skeleton.limb_pairs:
        d0, h, _n = skeleton.hinge_frame(child)
        axis = -h if turn_deg == 180.0 else qt.rotate(
            qt.from_axis_angle(d0, np.deg2rad(turn_deg)), h)
        segments.append(replace(skeleton[child], hinge_axis=tuple(axis)))
    return skeleton.with_segments(segments)


def angle_deg(a, b) -> float:
    return float(np.rad2deg(np.arccos(np.clip(np.dot(a, b), -1.0, 1.0))))


@pytest.fixture(scope="module")
def captures():
    return {m: synthesize(m, seconds=30.0, seed=0) for m in MOTIONS}


def median_errors(motion: Motion, truth: Motion) -> np.ndarray:
    return np.rad2deg(np.median(orientation_errors(motion, truth), axis=0))


# ------------------------------------------------------------ error-free: exact recovery
@pytest.mark.parametrize("motion", ["rom", "mixed"])
@pytest.mark.parametrize("wrong", list(WRONG))
def test_error_free_capture_recovers_axis_side_and_zero_within_1deg(captures, motion, wrong):
    """The truth as a perfect sensor: axis, flexion side and zero come back within 1°."""
    truth = captures[motion].truth.motion
    skeleton = truth.skeleton
    given = replace(truth, skeleton=wrong_skeleton(skeleton, WRONG[wrong]))
    est = estimate_hinges(given)
    assert set(est) == {c for _p, c in skeleton.limb_pairs}
    for child, e in est.items():
        _d0, h, _n = skeleton.hinge_frame(child)
        assert angle_deg(e.axis, h) < 1.0, child  # the sign too: the flexion side
        assert not e.frame_axis  # an exact hinge keeps its own axis
        assert abs(e.zero_deg) < 1.0
        assert e.zero_source == "skeleton"
    fitted = apply_hinges(given.skeleton, est)
    assert all(f.fits for f in check_hinge_fit(replace(truth, skeleton=fitted)).values())
    for child in est:  # the skeleton's zero kept: its flexion range too
        assert fitted[child].flexion_range == given.skeleton[child].flexion_range


def test_error_free_zero_beyond_the_skeletons_is_estimated(captures):
    """Knees that straighten 5° beyond the skeleton's zero: the zero is found within 1°."""
    truth = captures["rom"].truth.motion
    skeleton = truth.skeleton
    local = truth.local()
    # the knees the truth straightens fully (the lunge's); a knee that never does shows no zero
    knees = [c for c in ("right_lower_leg", "left_lower_leg")
             if np.rad2deg(segment_angles(local, skeleton, c).flexion.min()) < 0.5]
    assert knees
    for child in knees:
        _d0, h, _n = skeleton.hinge_frame(child)
        i = skeleton.index(child)
        local[:, i] = qt.multiply(qt.from_axis_angle(h, np.deg2rad(-5.0)), local[:, i])
    shifted = Motion.from_local(local, skeleton, fps=truth.fps)
    est = estimate_hinges(replace(shifted, skeleton=wrong_skeleton(skeleton, 20.0)))
    for child in knees:
        assert est[child].zero_source == "data"
        assert abs(est[child].zero_deg + 5.0) < 1.0
        assert angle_deg(est[child].axis, skeleton.hinge_frame(child)[1]) < 1.0
    # the adjusted skeleton no longer clamps the straight knee: the edit keeps it
    motion, _c, _e = fit_hinges(shifted)
    edited = edit_motion(motion)
    for child in knees:
        i = skeleton.index(child)
        err = qt.angle_between(edited.motion.orientations[:, i], shifted.orientations[:, i])
        assert np.rad2deg(np.max(err)) < 1e-6


# ------------------------------------------------------------ realistic captures
@pytest.mark.parametrize("motion", MOTIONS)
def test_no_false_alarm_on_the_correct_skeleton(captures, motion):
    findings = check_hinge_fit(captures[motion].sensors)
    assert all(f.checked for f in findings.values())
    assert all(f.fits for f in findings.values()), findings
    edit_motion(captures[motion].sensors)  # does not raise
    # the default zero estimate keeps the skeleton's: the synthetic limbs never overshoot it;
    # only the lateral zero (the straight limb's own lateral swing) comes from the data
    fitted, _c, est = fit_hinges(captures[motion].sensors, axes=False)
    assert all(e.zero_source == "skeleton" and e.axis_source == "skeleton"
               for e in est.values())
    for child, e in est.items():
        seg, old = fitted.skeleton[child], captures[motion].sensors.skeleton[child]
        assert (seg.hinge_axis, seg.flexion_range) == (old.hinge_axis, old.flexion_range)
        if e.lateral_zero_source == "data":
            assert seg.lateral_zero == pytest.approx(np.deg2rad(e.lateral_zero_deg))
            assert abs(e.lateral_zero_deg) <= 7.0


@pytest.mark.parametrize("motion", MOTIONS)
@pytest.mark.parametrize("wrong", list(WRONG))
def test_wrong_skeleton_refused_and_repaired_by_the_estimate(captures, motion, wrong):
    cap = captures[motion]
    skeleton = cap.sensors.skeleton
    given = replace(cap.sensors, skeleton=wrong_skeleton(skeleton, WRONG[wrong]))
    findings = check_hinge_fit(given)
    if wrong != "20° off":  # flipped and 90° are refused; 20° off need not be
        assert not any(f.fits for f in findings.values()), findings
        with pytest.raises(HingeFitError) as info:
            edit_motion(given)
        assert "right_lower_leg" in str(info.value) and "\n" not in str(info.value)
    fitted, _constraints, _est = fit_hinges(given)
    repaired = median_errors(edit_motion(fitted).motion, cap.truth.motion)
    # the right skeleton, with the lateral zeros the data shows (as the fit above estimates)
    own, _c, _e = fit_hinges(cap.sensors, axes=False)
    correct = median_errors(edit_motion(own).motion, cap.truth.motion)
    for parent, child in skeleton.limb_pairs:
        for name in (parent, child):
            i = skeleton.index(name)
            assert abs(repaired[i] - correct[i]) <= 0.5, (name, repaired[i], correct[i])


@pytest.mark.parametrize("offset_deg", [-7.0, -4.0, 4.0])
def test_no_false_alarm_on_a_walk_whose_straight_knee_is_off_the_zero(captures, offset_deg):
    """Sensors whose straight knee sits a few degrees from the hinge zero still fit.  The
    synthetic walk's stance knee is itself 2.5–4° flexed (a real walk's), so 4° beyond the zero
    leaves it within the 1° dead band of its own straight knee and 7° clearly beyond."""
    sensors = captures["walk"].sensors
    skeleton = sensors.skeleton
    local = sensors.local()
    for child in ("right_lower_leg", "left_lower_leg"):
        _d0, h, _n = skeleton.hinge_frame(child)
        i = skeleton.index(child)
        local[:, i] = qt.multiply(qt.from_axis_angle(h, np.deg2rad(offset_deg)), local[:, i])
    shifted = Motion.from_local(local, skeleton, fps=sensors.fps)
    assert all(f.fits for f in check_hinge_fit(shifted).values())
    est = estimate_hinges(shifted)
    for child in ("right_lower_leg", "left_lower_leg"):
        if offset_deg < -5.0:  # the knee straightens beyond the zero: estimated from the data
            assert est[child].zero_source == "data"
            # beyond the zero by the offset less the walk's own stance flexion (2.5–4°)
            assert -offset_deg - 5.0 < -est[child].zero_deg < -offset_deg - 2.0
        elif offset_deg > 0:  # it never reaches the zero: the skeleton's is kept
            assert est[child].zero_source == "skeleton"


def test_isotropic_noise_is_not_judged_a_misfit(noisy_motion):
    """Random relative rotations show no hinge at all: nothing to refuse, nothing estimated."""
    assert all(f.fits for f in check_hinge_fit(noisy_motion).values())
    assert estimate_hinges(noisy_motion) == {}


def test_library_opt_out_and_error_type(captures):
    given = replace(captures["walk"].sensors,
                    skeleton=wrong_skeleton(captures["walk"].sensors.skeleton, 180.0))
    with pytest.raises(HingeFitError) as info:
        require_hinge_fit(given, advice="do X")
    assert isinstance(info.value, InputError)
    assert str(info.value).endswith("do X")
    assert {seg for seg, _ in info.value.problems} == {
        "right_lower_arm", "left_lower_arm", "right_lower_leg", "left_lower_leg"}
    edit_motion(given, check_fit=False)  # the caller opted out


def _real_recordings() -> list[tuple[Path, Path]]:
    """(trial folder, mapping) of the real OpenSense recording: the excerpt kept as a test
    fixture, and the whole example folder where present (or named by the environment)."""
    excerpt = Path(__file__).parent / "data" / "opensense"
    full = Path(os.environ.get("MOTIONSPHERE_OPENSENSE_EXAMPLE", OPENSENSE))
    return [(d, m) for d, m in ((excerpt, excerpt / "myIMUMappings.xml"),
                                (full / "IMUData", full / "myIMUMappings.xml")) if m.is_file()]


def test_real_recording_no_false_alarm():
    """The real Xsens walk (OpenSense example): its knees fit; flipped, they are refused."""
    if not hasattr(io, "read_raw"):
        pytest.skip("the Xsens MT trial reader (io.read_raw) is not on this branch yet")
    cb = pytest.importorskip("motionsphere.calibration")
    recordings = _real_recordings()
    if not recordings:
        pytest.skip("the OpenSense recording is not here")
    for folder, mapping in recordings:
        motion, _calibration = cb.calibrate(io.read_raw(folder, mapping=mapping))
        findings = check_hinge_fit(motion)
        assert findings and all(f.checked and f.fits for f in findings.values()), findings
        flipped = replace(motion, skeleton=wrong_skeleton(motion.skeleton, 180.0))
        assert not any(f.fits for f in check_hinge_fit(flipped).values())


# ------------------------------------------------------------ command line
@pytest.fixture(scope="module")
def walk_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("walk")
    assert main(["synth", "-o", str(out), "--motion", "walk", "--seconds", "20"]) == 0
    return out


def _profile(path: Path, turn_deg: float) -> Path:
    from motionsphere import totalcapture_skeleton

    skeleton = wrong_skeleton(totalcapture_skeleton(), turn_deg)
    lines = []
    for _p, child in skeleton.limb_pairs:
        axis = ", ".join(f"{x:.9f}" for x in skeleton[child].hinge_axis)
        lines += [f"[segments.{child}]", f"hinge_axis = [{axis}]"]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("turn", [180.0, 90.0])
def test_edit_and_eval_refuse_a_misfit_profile_and_estimate_axes_repairs(
        walk_dir, tmp_path, capsys, turn):
    source = walk_dir / "s1_walk_Xsens.sensors"
    profile = str(_profile(tmp_path / "wrong.toml", turn))
    out = tmp_path / "edited.npz"
    capsys.readouterr()
    assert main(["edit", str(source), "-o", str(out), "--profile", profile]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "right_lower_leg" in err and "--estimate-axes" in err and profile in err
    assert not out.exists()
    assert main(["eval", str(source), "--truth", str(walk_dir), "--profile", profile]) == 2
    assert "--estimate-axes" in capsys.readouterr().err
    assert main(["eval", str(source), "--truth", str(walk_dir), "--profile", profile,
                 "--estimate-axes", "--json"]) == 0
    fixed = json.loads(capsys.readouterr().out)
    assert main(["eval", str(source), "--truth", str(walk_dir), "--json"]) == 0
    plain = json.loads(capsys.readouterr().out)
    for child in ("right_lower_leg", "left_lower_leg", "right_lower_arm", "left_lower_arm"):
        a = fixed["segments"][child]["orientation_error_deg"]["ehmd"]["median"]
        b = plain["segments"][child]["orientation_error_deg"]["ehmd"]["median"]
        assert abs(a - b) <= 0.5
        assert fixed["edit"]["hinge_axes"][child]["axis_source"] == "data"
        assert fixed["hinge_fit"][child]["fits"]
        assert fixed["hinge_fit"][child]["zero_source"] in ("data", "skeleton")
    assert plain["edit"]["hinge_axes"] == {}  # axes only with --estimate-axes


def test_zero_estimated_by_default_on_the_command_line(walk_dir, tmp_path, capsys):
    """Knees straightening 3–4.5° beyond the skeleton's zero (7° less the walk's own 2.5–4°
    stance flexion): found without --estimate-axes."""
    motion = io.read(walk_dir / "s1_walk_Xsens.sensors")
    skeleton = motion.skeleton
    local = motion.local()
    for child in ("right_lower_leg", "left_lower_leg"):
        _d0, h, _n = skeleton.hinge_frame(child)
        i = skeleton.index(child)
        local[:, i] = qt.multiply(qt.from_axis_angle(h, np.deg2rad(-7.0)), local[:, i])
    path = tmp_path / "overshoot.npz"
    io.write(Motion.from_local(local, skeleton, fps=motion.fps), path)
    capsys.readouterr()
    assert main(["inspect", str(path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    for child in ("right_lower_leg", "left_lower_leg"):
        fit = report["hinge_fit"][child]
        assert fit["fits"] and fit["zero_source"] == "data"
        assert -7.0 < fit["zero_deg"] < -1.0
    assert report["hinge_fit"]["right_lower_arm"]["zero_source"] == "skeleton"
    assert report["hinge_axes"] == {}
    assert main(["edit", str(path), "-o", str(tmp_path / "out.npz"), "--json"]) == 0
    edit = json.loads(capsys.readouterr().out)
    assert edit["hinge_fit"]["right_lower_leg"]["zero_source"] == "data"


@pytest.mark.parametrize("overshoot_deg", [0.0, 7.0])
@pytest.mark.parametrize("suffix", [".npz", ".sensors"])
def test_edit_of_an_edited_capture_changes_nothing(walk_dir, tmp_path, capsys, overshoot_deg,
                                                   suffix):
    """The zeros are re-estimated from the edited data (the command line always fits), and
    come out the same: the lateral zero is a median the edit keeps, rounded to 0.1°.  So a
    second ``edit`` changes nothing beyond the writer's round trip (exact for .npz; 2e-6 rad
    for the six decimals of .sensors).  With the knees straightening 7° beyond the hinge zero
    the flexion zero is estimated too."""
    source = walk_dir / "s1_walk_Xsens.sensors"
    if overshoot_deg:
        motion = io.read(source)
        local = motion.local()
        for child in ("right_lower_leg", "left_lower_leg"):
            _d0, h, _n = motion.skeleton.hinge_frame(child)
            i = motion.skeleton.index(child)
            local[:, i] = qt.multiply(qt.from_axis_angle(h, np.deg2rad(-overshoot_deg)),
                                      local[:, i])
        source = tmp_path / "overshoot.npz"
        io.write(Motion.from_local(local, motion.skeleton, fps=motion.fps), source)
    once, twice = tmp_path / f"once{suffix}", tmp_path / f"twice{suffix}"
    capsys.readouterr()
    assert main(["edit", str(source), "-o", str(once), "--json"]) == 0
    first = json.loads(capsys.readouterr().out)
    assert main(["edit", str(once), "-o", str(twice), "--json"]) == 0
    second = json.loads(capsys.readouterr().out)
    for child in ("right_lower_leg", "left_lower_leg"):
        fit = first["hinge_fit"][child]
        assert fit["lateral_zero_source"] == "data" and abs(fit["lateral_zero_deg"]) >= 1.0
        assert fit["zero_source"] == ("data" if overshoot_deg else "skeleton")
    for child, fit in first["hinge_fit"].items():
        for key in ("lateral_zero_deg", "lateral_zero_source", "zero_source"):
            assert second["hinge_fit"][child][key] == fit[key], (child, key)
        # the flexion zero: the lowest running median of flexions the edit keeps (to rounding)
        assert second["hinge_fit"][child]["zero_deg"] == pytest.approx(
            fit["zero_deg"], abs=1e-9 if suffix == ".npz" else 2e-4)  # 2e-6 rad ≈ 1.1e-4°
    a, b = io.read(once).orientations, io.read(twice).orientations
    err = qt.angle_between(a, b)
    # .sensors: the six decimals move a rotation by ≤ 2e-6 rad (docs/formats.md); a shank the
    # first edit left on the edge of its band may so land up to that outside it, which the
    # second edit removes by a parent twist of at most 7.5× it near extension (edit module
    # docstring: w/k ≤ 7.5), then rounded again: ≤ (7.5 + 1) · 2e-6 rad (measured 1.02e-5)
    bound = 1e-12 if suffix == ".npz" else 8.5 * 2e-6
    assert np.all(np.isfinite(err)) and np.max(err) <= bound


def test_inspect_warns_plot_refuses(walk_dir, tmp_path, capsys):
    source = walk_dir / "s1_walk_Xsens.sensors"
    profile = str(_profile(tmp_path / "flipped.toml", 180.0))
    capsys.readouterr()
    assert main(["inspect", str(source), "--profile", profile, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert not report["hinge_fit"]["right_lower_leg"]["fits"]
    assert report["hinge_fit"]["right_lower_leg"]["wrong_side_fraction"] > 0.9
    assert any("right_lower_leg" in w and "--estimate-axes" in w for w in report["warnings"])
    assert main(["inspect", str(source), "--profile", profile]) == 0
    err = capsys.readouterr().err
    assert any(ln.startswith("warning:") and "right_lower_leg" in ln and "--estimate-axes" in ln
               for ln in err.splitlines()), err
    assert main(["inspect", str(source), "--profile", profile, "--estimate-axes",
                 "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["warnings"] == []
    assert report["hinge_axes"]["right_lower_leg"]["flipped"]
    figure = tmp_path / "sphere.png"
    assert main(["plot", str(source), "--segment", "b7", "--edited", "--profile", profile,
                 "-o", str(figure)]) == 2
    assert "hinge_axis in the profile" in capsys.readouterr().err and not figure.exists()


def test_batch_reports_a_refused_file_as_failed_and_goes_on(walk_dir, tmp_path, capsys):
    motion = io.read(walk_dir / "s1_walk_Xsens.sensors")
    good = tmp_path / "in" / "good.npz"
    bad = tmp_path / "in" / "flipped.npz"
    good.parent.mkdir()
    io.write(motion, good)
    io.write(replace(motion, skeleton=wrong_skeleton(motion.skeleton, 180.0)), bad)
    out = tmp_path / "out"
    capsys.readouterr()
    assert main(["edit", str(good), str(bad), "-o", str(out), "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert list(report["files"]) == [str(good)]
    assert "right_lower_leg" in report["failed"][str(bad)]
    assert (out / "good.npz").exists() and not (out / "flipped.npz").exists()


# ------------------------------------------------------------ streaming
def test_stream_warmup_passes_through_then_equals_the_batch_edit(captures):
    q = captures["walk"].sensors.orientations[:400]
    skeleton = captures["walk"].sensors.skeleton
    editor = StreamEditor(skeleton, positions=False, warmup=300)
    out = np.array([editor.push(t, t / 60.0, q[t]).orientations for t in range(len(q))])
    assert np.array_equal(out[:300], q[:300])  # the warm-up passes through untouched
    assert editor.misfit is None
    # then about the zeros the warm-up shows, as the batch commands fit them on a capture
    fitted, _c, est = fit_hinges(Motion(q[:300], skeleton=skeleton), axes=False)
    assert {c: e.zero_dict() for c, e in editor.hinges.items()} == {
        c: e.zero_dict() for c, e in est.items()}
    assert any(e.lateral_zero_deg != 0.0 for e in est.values())
    assert editor.skeleton["right_lower_leg"].lateral_zero == fitted.skeleton[
        "right_lower_leg"].lateral_zero
    batch, _ = edit_orientations(q, fitted.skeleton)
    assert np.max(np.abs(out[300:] - batch[300:])) < 1e-12
    plain, _ = edit_orientations(q, skeleton)  # the skeleton's zeros would edit differently
    assert np.max(np.abs(out[300:] - plain[300:])) > 1e-6


def test_stream_misfit_stops_editing(captures):
    sensors = captures["walk"].sensors
    q = sensors.orientations[:400]
    said = []
    editor = StreamEditor(wrong_skeleton(sensors.skeleton, 180.0), positions=False,
                          warmup=300, on_misfit=said.append)
    frames = [editor.push(t, t / 60.0, q[t]) for t in range(len(q))]
    assert np.array_equal(np.array([f.orientations for f in frames]), q)
    assert all(f.edited == () for f in frames)
    assert len(said) == 1 and "right_lower_leg" in said[0] and said[0] == editor.misfit


def test_stream_cli_misfit_exit_2(walk_dir, tmp_path):
    profile = str(_profile(tmp_path / "flipped.toml", 180.0))
    proc = subprocess.Popen(
        [sys.executable, "-m", "motionsphere", "stream", "--listen", "127.0.0.1:0",
         "--profile", profile, "--warmup", "120", "--max-frames", "200", "--max-seconds", "60",
         "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    line = proc.stderr.readline()
    port = int(line.split("listening on ")[1].split(",")[0].strip().rsplit(":", 1)[1])
    replay = subprocess.run(
        [sys.executable, "-m", "motionsphere", "replay", str(walk_dir / "s1_walk_Xsens.sensors"),
         "--to", f"127.0.0.1:{port}", "--rate", "0", "--max-frames", "200"],
        capture_output=True, text=True, timeout=60)
    assert replay.returncode == 0, replay.stderr
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    lines = [x for x in err.splitlines() if "error" in x]
    assert len(lines) == 1 and "right_lower_leg" in lines[0] and "120-frame warm-up" in lines[0]


# ------------------------------------------------------------ viewer
def test_viewer_shows_the_misfit_and_does_not_apply_the_edit(captures):
    import socket

    from motionsphere.viz.viewer import launch_viewer

    sensors = captures["walk"].sensors.frames(slice(0, 600))
    given = replace(sensors, skeleton=wrong_skeleton(sensors.skeleton, 180.0))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    viewer = launch_viewer(given, port=port)
    try:
        assert viewer.hinge_misfit is not None and "right_lower_leg" in viewer.hinge_misfit
        assert viewer._apply_button.disabled
        with pytest.raises(HingeFitError):
            viewer.apply_edit()
    finally:
        viewer.stop()
