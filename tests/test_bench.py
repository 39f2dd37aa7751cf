"""Performance machinery: the fast edit equals its readable definition, the per-frame baseline
agrees with both, and ``motionsphere bench`` reports its figures.  No timing is asserted: speed
is measured by ``motionsphere bench`` and ``benchmarks/``, never by tests."""

from __future__ import annotations

import json
from dataclasses import fields, replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from builders import random_local_motion
from motionsphere import Motion, totalcapture_skeleton
from motionsphere import quaternion as qt
from motionsphere.benchmarking import (
    baseline_edit_orientations,
    quaternion_difference,
    walk_orientations,
)
from motionsphere.cli import main
from motionsphere.edit import PairReport, edit_orientations, edit_pair, edit_pair_reference
from motionsphere.stream import PairKernel

SKEL = totalcapture_skeleton()


def reference_orientations(q, skeleton, lateral_zero=None, **kwargs):
    """edit_orientations spelled with the readable whole-array definition."""
    out = np.array(q, dtype=np.float64, copy=True)
    reports = {}
    for parent, child in skeleton.limb_pairs:
        i, j = skeleton.index(parent), skeleton.index(child)
        out[:, i], out[:, j], reports[child] = edit_pair_reference(
            out[:, i], out[:, j], skeleton, parent, child,
            lateral_zero=(lateral_zero or {}).get(child, 0.0), **kwargs)
    return out, reports


def assert_reports_equal(fast: PairReport, ref: PairReport, tol: float = 1e-12) -> None:
    for f in fields(PairReport):
        a, b = getattr(fast, f.name), getattr(ref, f.name)
        if isinstance(a, str):
            assert a == b
        elif a.dtype == bool:
            assert np.array_equal(a, b), f.name
        else:
            assert np.array_equal(np.isnan(a), np.isnan(b)), f.name
            with np.errstate(invalid="ignore"):  # inf − inf where both are inf
                assert np.nanmax(np.abs(a - b), initial=0.0) <= tol, f.name


def assert_same(a, b, tol=1e-12):
    assert np.array_equal(np.isnan(a), np.isnan(b))
    with np.errstate(invalid="ignore"):  # an inf sample passes through both (missing pair)
        assert np.nanmax(np.abs(a - b), initial=0.0) <= tol


@st.composite
def adversarial(draw):
    """Random poses with sign flips, non-unit scale, missing and non-finite samples, straight
    and hyperextended limbs, any α."""
    n = draw(st.integers(1, 300))
    seed = draw(st.integers(0, 2**32 - 1))
    scale = draw(st.sampled_from([0.05, 0.4, 1.5, 3.0]))
    q = random_local_motion(n, seed=seed % 10_000, scale=scale).orientations
    rng = np.random.default_rng(seed)
    q = q * rng.choice([-1.0, 1.0], size=q.shape[:2] + (1,))
    q = q * rng.uniform(0.2, 5.0, size=q.shape[:2] + (1,))
    kinds = rng.random(q.shape[:2])
    q[kinds < 0.03] = np.nan
    q[(kinds >= 0.03) & (kinds < 0.05)] = 0.0
    if draw(st.booleans()):
        q[rng.integers(n), rng.integers(13), rng.integers(4)] = np.inf
    if draw(st.booleans()):  # straight limbs: child = parent exactly
        for parent, child in SKEL.limb_pairs:
            q[::3, SKEL.index(child)] = q[::3, SKEL.index(parent)]
    alpha = draw(st.sampled_from([1.0, 0.0, 0.5, draw(st.floats(0.0, 1.0))]))
    block = draw(st.sampled_from([1, 7, 64, 16384]))
    # the limbs' own lateral zero: none, or up to ±0.2 rad (beyond κ₀: limited)
    zero = None
    if draw(st.booleans()):
        zero = {c: float(x) for (_, c), x in zip(SKEL.limb_pairs, rng.uniform(-0.2, 0.2, 4),
                                                 strict=True)}
    return q, alpha, block, zero


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(adversarial())
def test_fast_edit_equals_reference(case):
    q, alpha, block, zero = case
    ref, ref_reports = reference_orientations(q, SKEL, alpha=alpha, lateral_zero=zero)
    fast, report = edit_orientations(q, SKEL, alpha=alpha, block=block, lateral_zero=zero)
    assert_same(fast, ref)
    for child, r in ref_reports.items():
        assert_reports_equal(report.pairs[child], r)
    # frames whose parent is not twisted keep the input bits, like the reference
    untwisted = ~np.isnan(ref) & (ref == q)
    assert np.array_equal(fast[untwisted], q[untwisted])


def test_fast_edit_equals_reference_with_profile_axes_and_conditioning():
    """A skeleton with tilted hinge axes (profiles, estimated axes) and another fade band:
    none of the zero-term shortcuts apply."""
    tilt = {"right_lower_leg": (1.0, 0.2, 0.0), "left_lower_leg": (1.0, -0.1, 0.0),
            "right_lower_arm": (0.1, -1.0, 0.05), "left_lower_arm": (-0.2, 1.0, 0.0)}
    skel = SKEL.with_segments(replace(SKEL[n], hinge_axis=a) for n, a in tilt.items())
    q = random_local_motion(3000, seed=11, scale=0.8).orientations
    conditioning = (np.deg2rad(5.0), np.deg2rad(40.0))
    for alpha in (1.0, 0.3):
        ref, ref_reports = reference_orientations(q, skel, alpha=alpha, conditioning=conditioning)
        fast, report = edit_orientations(q, skel, alpha=alpha, conditioning=conditioning)
        assert_same(fast, ref)
        for child, r in ref_reports.items():
            assert_reports_equal(report.pairs[child], r)


def test_edit_pair_any_leading_shape():
    q = random_local_motion(60, seed=2).orientations
    p, c = q[:, 6].reshape(3, 20, 4), q[:, 7].reshape(3, 20, 4)
    fp, fc, fr = edit_pair(p, c, SKEL, "right_upper_leg", "right_lower_leg")
    rp, rc, rr = edit_pair_reference(p, c, SKEL, "right_upper_leg", "right_lower_leg")
    assert fp.shape == fc.shape == (3, 20, 4) and fr.weight.shape == (3, 20)
    assert_same(fp, rp)
    assert_same(fc, rc)
    assert_reports_equal(fr, rr)


def test_block_size_does_not_change_the_result():
    q = walk_orientations(5000, seconds=10.0)
    whole, _ = edit_orientations(q, SKEL, block=len(q))
    for block in (1000, 4096, 16384):
        part, _ = edit_orientations(q, SKEL, block=block)
        assert np.array_equal(part, whole)


def test_per_frame_scipy_baseline_agrees_with_the_fast_edit():
    q = walk_orientations(400, seconds=10.0)
    q[5:8, SKEL.index("left_lower_arm")] = np.nan
    slow = baseline_edit_orientations(q, SKEL)
    fast, _ = edit_orientations(q, SKEL)
    assert quaternion_difference(slow, fast) <= 1e-9
    assert np.array_equal(np.isnan(slow), np.isnan(fast))
    # the baseline really edits (the fast edit is not the identity on this data)
    assert qt.angle_between(fast, q)[~qt.is_missing(q)].max() > np.deg2rad(1.0)
    motion = Motion(q, skeleton=SKEL)
    assert motion.n_frames == 400


def test_the_four_edits_agree_with_a_lateral_zero():
    """With the limbs' own lateral zero δ (one beyond κ₀, limited): the scipy baseline and the
    per-frame stream kernel give the blockwise result, and a second edit with the same δ
    changes nothing."""
    q = walk_orientations(400, seconds=10.0)
    zero = {"right_lower_leg": -0.1, "left_lower_leg": 0.09, "right_lower_arm": 0.3}
    for alpha in (1.0, 0.4):
        fast, _ = edit_orientations(q, SKEL, alpha=alpha, lateral_zero=zero)
        assert quaternion_difference(fast, edit_orientations(q, SKEL, alpha=alpha)[0]) > 1e-3
        slow = baseline_edit_orientations(q, SKEL, alpha=alpha, lateral_zero=zero)
        assert quaternion_difference(slow, fast) <= 1e-9
        streamed = q.copy()
        for parent, child in SKEL.limb_pairs:
            kernel = PairKernel(SKEL, parent, child, alpha=alpha,
                                lateral_zero=zero.get(child, 0.0))
            i, j = SKEL.index(parent), SKEL.index(child)
            for t in range(q.shape[0]):
                streamed[t, i], streamed[t, j], _, _ = kernel(tuple(q[t, i]), tuple(q[t, j]))
        assert quaternion_difference(streamed, fast) <= 1e-12
        twice, _ = edit_orientations(fast, SKEL, alpha=alpha, lateral_zero=zero)
        assert quaternion_difference(twice, fast) <= 1e-12


def test_per_frame_scipy_baseline_agrees_on_random_poses_near_the_anti_pole():
    """Uniformly random orientations reach every part of the sphere, including flexion near
    180° where the correction fades out again (edit module docstring): a walk never does."""
    rng = np.random.default_rng(3)
    q = qt.normalize(rng.normal(size=(300, len(SKEL), 4)))
    d0, _h, n = SKEL.hinge_frame("right_lower_leg")
    i_p, i_c = SKEL.index("right_upper_leg"), SKEL.index("right_lower_leg")
    w = qt.rotate(qt.multiply(qt.conjugate(q[:, i_p]), q[:, i_c]), SKEL.bone_axes[i_c])
    assert (np.arctan2(w @ n, w @ d0) > np.deg2rad(150.0)).sum() > 10  # the fade-out band
    fast, _ = edit_orientations(q, SKEL)
    assert quaternion_difference(baseline_edit_orientations(q, SKEL), fast) <= 1e-9


@pytest.mark.timeout(300)
def test_bench_quick_json(capsys):
    assert main(["bench", "--quick", "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)
    for key in ("edit_frames_per_s", "baseline_frames_per_s", "parse_mb_per_s",
                "speedup_vs_baseline", "write_mb_per_s", "npz_read_mb_per_s",
                "peak_memory_ratio", "eval_10min_s", "read_mb_per_s"):
        assert isinstance(figures[key], float) and figures[key] > 0, key
    assert figures["edit_frames"] == 100_000
    assert figures["eval_frames"] == 36_000  # 10 minutes at 60 Hz
    assert figures["baseline_max_difference"] <= 1e-9
    assert figures["commands_frames"] == 3600  # --quick: the commands on 1 minute
    for name in ("inspect", "edit_sensors", "edit_npz", "eval"):
        c = figures["commands"][name]
        assert c["exit_code"] == 0 and c["wall_s"] > 0 and c["peak_rss_mib"] > 20, name
    assert figures["speedup_vs_baseline"] == pytest.approx(
        figures["edit_frames_per_s"] / figures["baseline_frames_per_s"])


def test_bench_commands_runs_the_real_commands(tmp_path):
    """Each timed command really ran and wrote what it should; the figures are consistent."""
    from motionsphere import io
    from motionsphere.benchmarking import bench_commands

    figures = bench_commands(seconds=5.0, directory=tmp_path)
    assert figures["commands_frames"] == 300
    sensors = tmp_path / "capture" / "s1_walk_Xsens.sensors"
    assert io.read(sensors).n_frames == 300
    for name, c in figures["commands"].items():
        assert c["exit_code"] == 0, name
        assert c["frames_per_s"] == pytest.approx(300 / c["wall_s"])
        assert c["memory_bound_mib"] == pytest.approx(150 + 2 * c["input_mib"])
        assert c["command"].startswith("motionsphere ")
    assert figures["commands"]["eval"]["input_mib"] > figures["commands"]["inspect"]["input_mib"]
    if figures["tokenizer_s"] is None:
        assert "pandas" in figures["tokenizer_note"] and figures["read_vs_tokenizer"] is None
    else:
        assert figures["read_vs_tokenizer"] == pytest.approx(
            figures["read_s"] / figures["tokenizer_s"])


def test_run_process_counts_a_forked_second_process_once(tmp_path):
    """A command that forks: each process then fills 60 MiB of its own. The command's own
    ru_maxrss sees one of them; the summed PSS of the process tree sees both (and the pages
    they share once), and the memory judged is the larger figure."""
    import sys

    from motionsphere.benchmarking import run_process

    script = tmp_path / "two.py"
    script.write_text(
        "import os, time\n"
        "pid = os.fork()\n"
        "own = bytearray(60 * 2**20)\n"
        "own[::4096] = b'x' * len(own[::4096])  # touch every page\n"
        "time.sleep(0.6)\n"
        "if pid == 0:\n"
        "    os._exit(0)\n"
        "os.waitpid(pid, 0)\n")
    r = run_process([sys.executable, str(script)])
    assert r["exit_code"] == 0
    if r["peak_tree_pss_mib"] is None:
        pytest.skip("no /proc/<pid>/smaps_rollup here")
    assert r["processes"] == 2
    assert r["peak_tree_pss_mib"] >= 120
    assert r["peak_rss_mib"] < r["peak_tree_pss_mib"] - 40
    assert r["peak_memory_mib"] == max(r["peak_rss_mib"], r["peak_tree_pss_mib"])
