"""eval's measures: joint angle and flexion error per hinge, distal displacement by the edit,
drift per metre and the ideal-anchor drift, the α sweep and the truth-mismatch check.

Expectations come from the skeleton (its hinge frames, bone axes, lengths) and from physical
facts (a rotation injected into one segment is that angle), so they hold in any segment frames.
"""

from __future__ import annotations

import json
import os
from dataclasses import replace

import numpy as np
import pytest

from motionsphere import quaternion as qt
from motionsphere.cli import main
from motionsphere.edit import edit_motion
from motionsphere.kinematics import ideal_anchor_root, path_length, pelvis_drift
from motionsphere.metrics import (
    MISMATCH_HEADING_DEG,
    SWEEP_ALPHAS,
    compare_report,
    distal_displacement,
    hinge_children,
    hinge_flexion,
    joint_angle_errors,
    position_report,
    truth_mismatch,
)
from motionsphere.synth import synthesize, write_capture

DEG = np.pi / 180.0


@pytest.fixture(scope="module")
def walk():
    return synthesize("walk", seconds=8.0, seed=3)


def _with_local_rotation(motion, child: str, axis: np.ndarray, angle: float, *, right=False):
    """Global orientations where only ``child``'s K changes: K' = rot·K (left) or K·rot (right)."""
    from motionsphere.motion import local_to_global

    sk = motion.skeleton
    local = motion.local()
    i = sk.index(child)
    r = qt.from_axis_angle(axis, angle)
    local[:, i] = qt.multiply(local[:, i], r) if right else qt.multiply(r, local[:, i])
    return replace(motion, orientations=local_to_global(local, sk.parents))


def test_truth_against_itself_is_zero(walk):
    truth = walk.truth.motion
    errors = joint_angle_errors(truth, truth)
    assert set(errors) == set(hinge_children(truth.skeleton)) and len(errors) == 4
    for child, (angle, flexion) in errors.items():
        assert np.nanmax(angle) < 1e-6, child
        assert np.nanmax(np.abs(flexion)) < 1e-9, child


def test_rotation_about_the_hinge_axis_is_flexion_error(walk):
    """Rotating the shank by 20° about the knee's hinge axis: joint angle error 20°, flexion
    error 20° (signed), in every frame."""
    truth = walk.truth.motion
    sk = truth.skeleton
    child = "right_lower_leg"
    _d0, h, _n = sk.hinge_frame(child)
    moved = _with_local_rotation(truth, child, h, 20 * DEG)
    angle, flexion = joint_angle_errors(moved, truth)[child]
    np.testing.assert_allclose(angle, 20 * DEG, atol=1e-9)
    np.testing.assert_allclose(flexion, 20 * DEG, atol=1e-9)
    # the other hinges are untouched
    for other, (a, f) in joint_angle_errors(moved, truth).items():
        if other != child:
            assert np.nanmax(a) < 1e-6 and np.nanmax(np.abs(f)) < 1e-9


def test_twist_about_the_bone_is_joint_angle_error_but_not_flexion(walk):
    """A 15° forearm twist about its own bone axis changes K by 15° but not the flexion
    (the twist about ĥ of rot(ĥ, φ)·rot(d0, τ) is φ for any τ)."""
    truth = walk.truth.motion
    sk = truth.skeleton
    child = "left_lower_arm"
    moved = _with_local_rotation(truth, child, sk.bone_axes[sk.index(child)], 15 * DEG,
                                 right=True)
    angle, flexion = joint_angle_errors(moved, truth)[child]
    np.testing.assert_allclose(angle, 15 * DEG, atol=1e-9)
    assert np.max(np.abs(flexion)) < 1e-9


def test_hinge_flexion_of_the_truth_is_its_bend(walk):
    """On the admissible truth the flexion about ĥ equals the bend of the bone direction in
    the flexion plane, atan2(ŵ·n̂, ŵ·d0) (the knee's truth has no lateral swing)."""
    truth = walk.truth.motion
    sk = truth.skeleton
    local = truth.local()
    for child in hinge_children(sk):
        d0, _h, n = sk.hinge_frame(child)
        w = qt.rotate(local[:, sk.index(child)], sk.bone_axes[sk.index(child)])
        np.testing.assert_allclose(hinge_flexion(local, sk, child),
                                   np.arctan2(w @ n, w @ d0), atol=1e-6)


def test_compare_report_has_the_joint_keys_only_for_hinges(walk):
    edited = edit_motion(walk.sensors).motion
    report = compare_report(walk.sensors, edited, walk.truth)
    hinges = set(hinge_children(walk.sensors.skeleton))
    for name, s in report["segments"].items():
        assert ("joint_angle_error_deg" in s) == (name in hinges), name
        if name in hinges:
            assert set(s["joint_angle_error_deg"]) == {"shmd", "ehmd"}
            assert set(s["joint_angle_error_deg"]["shmd"]) == {"median", "p95", "max"}
            assert set(s["flexion_error_deg"]["ehmd"]) == {"rmse"}
            assert s["joint_angle_error_deg"]["shmd"]["median"] > 0.5  # sensor errors are real
    assert report["truth_mismatch"] is None


def test_distal_displacement_is_the_chord_of_an_injected_rotation(walk):
    """The edit-free capture moves nothing; a shank rotated by δ about the hinge moves the
    ankle relative to the hip by the chord 2 L⊥ sin(δ/2), L⊥ = L √(1 − (ŵ·ĥ)²) the shank's
    length across ĥ (the realistic walk's straight knee sits a few degrees off the plane)."""
    m = walk.truth.motion
    sk = m.skeleton
    assert all(np.nanmax(d) < 1e-12 for d in distal_displacement(m, m).values())
    child = "left_lower_leg"
    _d0, h, _n = sk.hinge_frame(child)
    moved = _with_local_rotation(m, child, h, 12 * DEG)
    shift = distal_displacement(m, moved)
    i = sk.index(child)
    w = qt.rotate(m.local()[:, i], sk.bone_axes[i])
    across = sk.lengths[i] * np.sqrt(1.0 - (w @ h) ** 2)
    np.testing.assert_allclose(shift[child], 2 * across * np.sin(6 * DEG), atol=1e-9)
    assert np.nanmax(shift["right_lower_leg"]) < 1e-12


def test_pose_preserving_edit_keeps_the_ankle_where_the_hinge_is_well_conditioned(walk):
    """α = 1 keeps the child's world direction wherever the correction is not faded out
    (weight 1), so the distal joint does not move there."""
    result = edit_motion(walk.sensors, alpha=1.0)
    shift = distal_displacement(walk.sensors, result.motion)
    for child, pair in result.report.pairs.items():
        full = (pair.weight >= 1.0) & ~pair.missing & ~pair.flexion_clamped
        assert full.sum() > 50, child
        assert np.max(shift[child][full]) < 1e-9, child


def test_ideal_anchor_drift_is_the_slip_of_the_supporting_ankle():
    """Constructed: a pelvis walking along x over two ankles that alternate support.  Feet
    that stay put give the truth exactly; a supporting ankle that slides 1 cm/s gives 1 cm/s
    of drift."""
    fps, n = 60.0, 600
    t = np.arange(n) / fps
    pelvis = np.stack([0.8 * t, np.full(n, 0.95), np.zeros(n)], axis=1)
    step = 0.8  # m per stance of 1 s: the supporting ankle sits under the pelvis at its start
    phase, frac = np.floor(t), t % 1.0
    ankles = np.zeros((n, 2, 3))
    supports = np.stack([(phase % 2) == foot for foot in (0, 1)], axis=1)
    for foot in (0, 1):
        s = supports[:, foot]
        # stance k at x = step·k; the swing goes from stance k−1 to stance k+1, raised
        ankles[:, foot, 0] = np.where(s, step * phase, step * (phase - 1 + 2 * frac))
        ankles[:, foot, 1] = np.where(s, 0.08, 0.08 + 0.1 * np.sin(np.pi * frac))
    still = ideal_anchor_root(pelvis, ankles)
    np.testing.assert_allclose(still, pelvis, atol=1e-12)
    slipping = ankles.copy()
    slipping[:, :, 0] += 0.01 * np.cumsum(supports, axis=0) / fps  # slides only in stance
    drifted = ideal_anchor_root(pelvis, slipping)
    # one frame of slide is missed at each hand-over (the old foot is still the lower one)
    handovers = int(np.count_nonzero(np.diff(phase)))
    expected = 0.01 * (t[-1] - handovers / fps)
    assert pelvis[-1, 0] - drifted[-1, 0] == pytest.approx(expected, abs=1e-9)
    d = pelvis_drift(drifted, pelvis, fps, align=False)["horizontal"]
    path = path_length(pelvis, (0, 2))
    assert path == pytest.approx(0.8 * t[-1])
    assert d["per_metre_pct"] == pytest.approx(d["mean"] / path)
    assert d["max"] == pytest.approx(100 * expected)
    # frames with a missing pelvis are NaN, and a gap invents no slip
    gap = pelvis.copy()
    gap[100:110] = np.nan
    out = ideal_anchor_root(gap, ankles)
    assert np.isnan(out[100:110]).all()
    np.testing.assert_allclose(out[200:], pelvis[200:], atol=1e-12)


def test_drift_per_metre_needs_a_path():
    """Standing still (no path) has no per-metre figure; mean, max and RMSE stay."""
    tr = np.zeros((120, 3))
    est = tr + [0.02, 0.0, 0.0]
    d = pelvis_drift(est, tr, 60.0, align=False)["horizontal"]
    assert d["mean"] == pytest.approx(2.0) and np.isnan(d["per_metre_pct"])


def test_position_report_ideal_anchor_and_sweep(walk):
    edited = edit_motion(walk.sensors).motion
    positions = position_report(walk.sensors, edited, walk.truth)
    drift = positions.summary["pelvis_drift_cm"]
    assert list(drift) == ["shmd", "ehmd", "truth_orientations", "ideal_anchor"]
    for d in drift.values():
        assert set(d) == {"mean", "max", "rmse", "per_metre_pct"}
        assert d["mean"] <= d["rmse"] <= d["max"]
    # the ideal anchor is built from the truth's own positions: its drift is the ankle slip
    assert drift["ideal_anchor"]["mean"] > 0
    from motionsphere.metrics import alpha_sweep

    calls = []

    def edit_at(alpha):
        calls.append(alpha)
        return edit_motion(walk.sensors, alpha=alpha).motion

    sweep = alpha_sweep(positions, edit_at)
    assert calls == list(SWEEP_ALPHAS)
    assert list(sweep["pelvis_drift_cm"]) == ["0", "0.25", "0.5", "0.75", "1"]
    assert sweep["pelvis_drift_cm"]["1"] == drift["ehmd"]  # same edit, same estimate
    means = {float(a): d["mean"] for a, d in sweep["pelvis_drift_cm"].items()}
    assert sweep["best_alpha"] == min(means, key=means.get)
    # estimates made elsewhere (eval's second process), cut to what the comparison reads
    from motionsphere.metrics import compared_part, estimated_drift

    given = {key: compared_part(positions.estimate(m))
             for key, m in (("shmd", walk.sensors), ("truth_orientations", walk.truth.motion))}
    assert set(given["shmd"].feet) == {"right_ankle", "left_ankle"}
    again = position_report(walk.sensors, edited, walk.truth, positions.fitted, given)
    assert again.summary == positions.summary
    # a drift measured elsewhere is taken as it is, the rest measured

    calls.clear()
    elsewhere = estimated_drift(edit_motion(walk.sensors, alpha=0.25).motion, positions.fitted,
                                walk.truth.motion.root_positions)
    assert elsewhere == sweep["pelvis_drift_cm"]["0.25"]
    again = alpha_sweep(positions, edit_at, measured={0.25: {"mean": -1.0}})
    assert calls == [a for a in SWEEP_ALPHAS if a != 0.25]
    assert again["pelvis_drift_cm"]["0.25"] == {"mean": -1.0} and again["best_alpha"] == 0.25


def test_eval_sweep_in_a_second_process_gives_the_same_report(tmp_path, capsys, monkeypatch):
    from motionsphere.cli import _background

    write_capture(synthesize("walk", seconds=6.0, seed=2), tmp_path)
    capture = str(tmp_path / "s1_walk_Xsens.sensors")
    started = []
    start = _background.start

    def recording(fn, *, parallel=True):
        bg = start(fn, parallel=parallel)
        started.append(bg.forked)
        return bg

    monkeypatch.setattr(_background, "start", recording)
    from motionsphere.cli import eval_cmd

    outputs = []
    for jobs in ("1", "2"):  # one job: the sweep may fork; several: it runs in this process
        assert main(["eval", capture, "--truth", str(tmp_path), "--json", "--jobs", jobs]) == 0
        outputs.append(capsys.readouterr().out)
    # a capture longer than the second process is for: this process again
    monkeypatch.setattr(eval_cmd, "SECOND_PROCESS_MAX_FRAMES", 100)
    assert main(["eval", capture, "--truth", str(tmp_path), "--json"]) == 0
    outputs.append(capsys.readouterr().out)
    assert started[1] is False and started[2] is False
    assert started[0] is (hasattr(os, "fork") and _background.second_cpu()
                          and _background.memory_for_a_child())
    assert outputs[0] == outputs[1] == outputs[2] and "alpha_sweep" in json.loads(outputs[0])


def test_a_walk_is_not_a_rom_truth(walk):
    """A walk against the truth of a range-of-motion capture of the same length is refused
    with a reason; against its own truth it is not (nor with a constant heading offset)."""
    rom = synthesize("rom", seconds=8.0, seed=3)
    reason = truth_mismatch(walk.sensors, rom.truth.motion)
    assert reason is not None and "median orientation error" in reason
    assert truth_mismatch(walk.sensors, walk.truth.motion) is None
    # a world frame turned about the vertical is a calibration issue, not another capture
    turn = qt.from_axis_angle([0.0, 1.0, 0.0], 10 * DEG)
    turned = replace(walk.sensors,
                     orientations=qt.multiply(turn, walk.sensors.orientations))
    assert truth_mismatch(turned, walk.truth.motion) is None
    # heading that wanders away from the truth's by ±60° is noticed, whatever the limbs do
    wobble = qt.from_axis_angle([0.0, 1.0, 0.0],
                                (60 * DEG) * np.sign(np.sin(np.arange(walk.n_frames) / 20.0))
                                )[:, None]
    wandering = replace(walk.sensors, orientations=qt.multiply(wobble, walk.truth.motion
                                                                .orientations))
    reason = truth_mismatch(wandering, walk.truth.motion)
    assert reason is not None and "heading" in reason and f"{MISMATCH_HEADING_DEG:g}°" in reason


def test_eval_warns_and_reports_a_truth_of_another_capture(tmp_path, capsys):
    write_capture(synthesize("walk", seconds=6.0, seed=1), tmp_path / "walk")
    write_capture(synthesize("rom", seconds=6.0, seed=1), tmp_path / "rom")
    capture = str(tmp_path / "walk" / "s1_walk_Xsens.sensors")
    assert main(["eval", capture, "--truth", str(tmp_path / "rom"), "--json"]) == 0
    out = capsys.readouterr()
    report = json.loads(out.out)
    assert "median orientation error" in report["truth_mismatch"]
    warning = [line for line in out.err.splitlines() if line.startswith("warning:")]
    assert len(warning) == 1 and report["truth_mismatch"] in warning[0]
    assert main(["eval", capture, "--truth", str(tmp_path / "walk"), "--json"]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["truth_mismatch"] is None and "warning" not in out.err
