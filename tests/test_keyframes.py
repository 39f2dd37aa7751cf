"""Key frames: selection, every interpolation mode, editing through key frames, artefacts."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from motionsphere import InputError, Motion, totalcapture_skeleton
from motionsphere import keyframes as kf
from motionsphere import quaternion as qt
from motionsphere.sphere import segment_angles

NON_CONSTANT = ("slerp", "sine", "quad", "cubic", "quart", "quint", "expo", "circ", "spline")
EASED_PAIRS = [(m, e) for m in kf.EASED_MODES for e in kf.EASES]
ALL_PAIRS = [("slerp", "in-out"), ("constant", "in-out"), ("spline", "in-out")] + EASED_PAIRS

# Penner's curves written out independently of the implementation (u in [0, 1]).
PENNER = {
    ("sine", "in"): lambda u: 1 - np.cos(u * np.pi / 2),
    ("sine", "out"): lambda u: np.sin(u * np.pi / 2),
    ("sine", "in-out"): lambda u: (1 - np.cos(np.pi * u)) / 2,
    ("quad", "in"): lambda u: u**2,
    ("quad", "out"): lambda u: 1 - (1 - u) ** 2,
    ("quad", "in-out"): lambda u: np.where(u < 0.5, 2 * u**2, 1 - (-2 * u + 2) ** 2 / 2),
    ("cubic", "in"): lambda u: u**3,
    ("cubic", "out"): lambda u: 1 - (1 - u) ** 3,
    ("cubic", "in-out"): lambda u: np.where(u < 0.5, 4 * u**3, 1 - (-2 * u + 2) ** 3 / 2),
    ("quart", "in"): lambda u: u**4,
    ("quart", "out"): lambda u: 1 - (1 - u) ** 4,
    ("quart", "in-out"): lambda u: np.where(u < 0.5, 8 * u**4, 1 - (-2 * u + 2) ** 4 / 2),
    ("quint", "in"): lambda u: u**5,
    ("quint", "out"): lambda u: 1 - (1 - u) ** 5,
    ("quint", "in-out"): lambda u: np.where(u < 0.5, 16 * u**5, 1 - (-2 * u + 2) ** 5 / 2),
    ("expo", "in"): lambda u: np.where(u == 0, 0.0, 2.0 ** (10 * u - 10)),
    ("expo", "out"): lambda u: np.where(u == 1, 1.0, 1 - 2.0 ** (-10 * u)),
    ("expo", "in-out"): lambda u: np.where(
        u == 0, 0.0, np.where(u == 1, 1.0, np.where(
            u < 0.5, 2.0 ** (20 * u - 10) / 2, (2 - 2.0 ** (-20 * u + 10)) / 2))),
    ("circ", "in"): lambda u: 1 - np.sqrt(1 - u**2),
    ("circ", "out"): lambda u: np.sqrt(1 - (u - 1) ** 2),
    ("circ", "in-out"): lambda u: np.where(
        u < 0.5, (1 - np.sqrt(np.clip(1 - (2 * u) ** 2, 0, 1))) / 2,
        (np.sqrt(np.clip(1 - (-2 * u + 2) ** 2, 0, 1)) + 1) / 2),
}


def random_unit(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    return qt.normalize(rng.normal(size=shape + (4,)))


def keyed_track(rng, n_frames, keys, n_seg=3, max_step_deg=150.0):
    """(T, S, 4) with random rotations at ``keys`` (consecutive keys < max_step apart), NaN
    elsewhere except that every frame is 'valid' for interpolate: fill with noise."""
    q = random_unit(rng, (n_frames, n_seg))  # non-key samples must not matter
    current = random_unit(rng, (n_seg,))
    for k in keys:
        step = rng.normal(size=(n_seg, 3))
        step /= np.linalg.norm(step, axis=-1, keepdims=True)
        step *= np.radians(rng.uniform(5.0, max_step_deg, size=(n_seg, 1)))
        current = qt.multiply(current, qt.exp(step))
        q[k] = current * rng.choice([-1.0, 1.0], size=(n_seg, 1))  # sign must not matter
    return q


keys_strategy = st.lists(st.integers(0, 59), min_size=2, max_size=8, unique=True).map(sorted)


# ------------------------------------------------------------------------------ easing curves
@pytest.mark.parametrize(("mode", "ease"), EASED_PAIRS)
def test_easing_matches_penner(mode, ease):
    u = np.linspace(0.0, 1.0, 1001)
    np.testing.assert_allclose(kf.easing(u, mode, ease), PENNER[(mode, ease)](u), atol=1e-12)


@pytest.mark.parametrize(("mode", "ease"), EASED_PAIRS)
def test_rotation_angle_fraction_is_the_easing(mode, ease):
    """Between two keys 120° apart, ∠(q_a, q(t)) / ∠(q_a, q_b) = E(u)."""
    rng = np.random.default_rng(3)
    qa = random_unit(rng, ())
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    qb = qt.multiply(qa, qt.from_axis_angle(axis, np.radians(120.0)))
    n = 41
    q = np.full((n, 1, 4), 0.5)  # non-key frames: any valid value
    q[0, 0], q[-1, 0] = qa, qb
    out = kf.interpolate(q, [0, n - 1], mode=mode, ease=ease)
    frac = qt.angle_between(qa, out[:, 0]) / np.radians(120.0)
    u = np.arange(n) / (n - 1)
    np.testing.assert_allclose(frac, PENNER[(mode, ease)](u), atol=1e-9)
    # and it turns about the one axis: the path is the geodesic
    axes, _ = qt.to_axis_angle(qt.multiply(qt.conjugate(qa), out[1:, 0]))
    np.testing.assert_allclose(np.abs(axes @ axis), 1.0, atol=1e-9)


def test_slerp_is_linear_in_angle_and_matches_scipy():
    from scipy.spatial.transform import Rotation, Slerp

    rng = np.random.default_rng(11)
    keys = np.array([0, 7, 20, 33, 49])
    q = keyed_track(rng, 50, keys, n_seg=1, max_step_deg=120)
    out = kf.interpolate(q, keys, mode="slerp")
    ref = Slerp(keys, Rotation.from_quat(q[keys, 0], scalar_first=True))(np.arange(50))
    diff = qt.angle_between(out[:, 0], ref.as_quat(scalar_first=True))
    assert diff.max() < 1e-9


# ------------------------------------------------------------------ properties of every mode
@settings(max_examples=25, deadline=None)
@given(keys=keys_strategy, seed=st.integers(0, 2**31 - 1),
       pair=st.sampled_from(ALL_PAIRS))
def test_every_mode_hits_keys_and_stays_unit(keys, seed, pair):
    mode, ease = pair
    rng = np.random.default_rng(seed)
    q = keyed_track(rng, 60, keys)
    out = kf.interpolate(q, keys, mode=mode, ease=ease)
    assert out.shape == q.shape
    assert np.max(np.abs(out[keys] - q[keys])) <= 1e-12
    assert np.max(np.abs(qt.norm(out) - 1.0)) <= 1e-12


@settings(max_examples=25, deadline=None)
@given(keys=keys_strategy, seed=st.integers(0, 2**31 - 1),
       pair=st.sampled_from([p for p in ALL_PAIRS if p[0] not in ("constant", "spline")]))
def test_angle_from_previous_key_grows_monotonically(keys, seed, pair):
    mode, ease = pair
    rng = np.random.default_rng(seed)
    q = keyed_track(rng, 60, keys, max_step_deg=170.0)
    out = kf.interpolate(q, keys, mode=mode, ease=ease)
    for a, b in zip(keys[:-1], keys[1:], strict=True):
        ang = qt.angle_between(q[a], out[a:b + 1])  # (b − a + 1, S)
        assert np.all(np.diff(ang, axis=0) >= -1e-12)
        np.testing.assert_allclose(ang[-1], qt.angle_between(q[a], q[b]), atol=1e-12)


def test_constant_holds_the_previous_key():
    rng = np.random.default_rng(5)
    keys = [3, 10, 25]
    q = keyed_track(rng, 30, keys)
    out = kf.interpolate(q, keys, mode="constant")
    np.testing.assert_array_equal(out[3:10], np.broadcast_to(q[3], (7, 3, 4)))
    np.testing.assert_array_equal(out[10:25], np.broadcast_to(q[10], (15, 3, 4)))
    np.testing.assert_array_equal(out[25:], np.broadcast_to(q[25], (5, 3, 4)))
    np.testing.assert_array_equal(out[:3], np.broadcast_to(q[3], (3, 3, 4)))  # held before


def _one_sided_rates(q: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Second-order one-sided angular velocity (body frame, rad/frame) left/right of frame k."""
    def r(j):
        return qt.log(qt.multiply(qt.conjugate(q[k]), q[j]))

    left = (4 * (-r(k - 1)) - (-r(k - 2))) / 2   # (3 r(k) − 4 r(k−1) + r(k−2))/2, r(k) = 0
    right = (4 * r(k + 1) - r(k + 2)) / 2
    return left, right


def test_spline_has_continuous_angular_velocity_across_keys():
    rng = np.random.default_rng(8)
    keys = np.array([0, 60, 130, 180, 260])  # non-uniform spacing
    q = keyed_track(rng, 261, keys, n_seg=2, max_step_deg=60.0)
    spline = kf.interpolate(q, keys, mode="spline")
    slerp = kf.interpolate(q, keys, mode="slerp")
    for k in keys[1:-1]:
        left, right = _one_sided_rates(spline, k)
        jump = np.linalg.norm(right - left, axis=-1)
        speed = np.linalg.norm(right, axis=-1)
        # measured ≈ 1e-3 (the O(h²) error of the one-sided differences)
        assert np.all(jump < 1e-2 * speed), (k, jump, speed)
        s_left, s_right = _one_sided_rates(slerp, k)
        # SLERP's angular velocity jumps at the key (measured 0.9–7× the speed): caught above
        assert np.all(np.linalg.norm(s_right - s_left, axis=-1) > 0.3 * speed)


def test_nan_keys_are_skipped_and_nan_frames_stay_nan():
    rng = np.random.default_rng(2)
    keys = [0, 10, 20, 30]
    q = keyed_track(rng, 31, keys, n_seg=2)
    q[10, 1] = np.nan            # a missing key sample of segment 1
    q[[5, 15], 0] = np.nan       # missing frames of segment 0
    q[:, 1][[3]] = 0.0           # an all-zero sample is missing too
    out = kf.interpolate(q, keys, mode="slerp")
    assert np.all(np.isnan(out[[5, 15], 0]))
    assert np.all(np.isnan(out[[3, 10], 1]))
    # segment 1 interpolates across its missing key: between frames 0 and 20
    expected = qt.slerp(q[0, 1], q[20, 1], (np.arange(21) / 20.0))
    valid = np.setdiff1d(np.arange(21), [3, 10])
    assert qt.angle_between(out[valid, 1], expected[valid]).max() < 1e-12
    # a segment without any valid key cannot be synthesized: missing, never invented
    q[keys, 1] = np.nan
    assert np.all(np.isnan(kf.interpolate(q, keys)[:, 1]))


def test_frame_count_is_kept_and_ends_held():
    rng = np.random.default_rng(4)
    q = keyed_track(rng, 40, [12, 30])
    for mode in kf.MODES:
        out = kf.interpolate(q, [12, 30], mode=mode)
        assert out.shape == (40, 3, 4)
        np.testing.assert_array_equal(out[:12], np.broadcast_to(q[12], (12, 3, 4)))
        np.testing.assert_array_equal(out[31:], np.broadcast_to(q[30], (9, 3, 4)))


def test_bad_mode_and_ease_are_input_errors():
    q = np.tile(qt.IDENTITY, (5, 1, 1))
    with pytest.raises(InputError) as e:
        kf.interpolate(q, [0, 4], mode="bezier")
    assert e.value.field == "interp"
    with pytest.raises(InputError) as e:
        kf.interpolate(q, [0, 4], mode="quad", ease="sideways")
    assert e.value.field == "ease"
    assert kf.interpolate(q, [0, 4], mode="linear").shape == q.shape  # Blender's name


# ---------------------------------------------------------------------------------- positions
def test_interpolate_positions_modes():
    rng = np.random.default_rng(6)
    p = rng.normal(size=(50, 3))
    keys = [0, 12, 30, 49]
    for mode in kf.MODES:
        out = kf.interpolate_positions(p, keys, mode)
        np.testing.assert_array_equal(out[keys], p[keys])
    lin = kf.interpolate_positions(p, keys, "slerp")
    np.testing.assert_allclose(lin[6], 0.5 * (p[0] + p[12]), atol=1e-12)
    quad = kf.interpolate_positions(p, keys, "quad", "in")
    np.testing.assert_allclose(quad[6], p[0] + 0.25 * (p[12] - p[0]), atol=1e-12)
    const = kf.interpolate_positions(p, keys, "constant")
    np.testing.assert_array_equal(const[12:30], np.broadcast_to(p[12], (18, 3)))
    # spline: C¹ across interior keys (first differences continuous up to O(h²))
    spl = kf.interpolate_positions(p, keys, "spline")
    for k in keys[1:-1]:
        left = (3 * spl[k] - 4 * spl[k - 1] + spl[k - 2]) / 2
        right = (-3 * spl[k] + 4 * spl[k + 1] - spl[k + 2]) / 2
        assert np.linalg.norm(left - right) < 0.05 * np.linalg.norm(right) + 1e-3
    # missing rows stay missing and are skipped as keys
    p[12] = np.nan
    p[20, 1] = np.nan
    out = kf.interpolate_positions(p, keys, "slerp")
    assert np.all(np.isnan(out[[12, 20]]))
    np.testing.assert_allclose(out[15], p[0] + 15 / 30 * (p[30] - p[0]), atol=1e-12)


# ---------------------------------------------------------------------------------- selection
def piecewise_slerp_motion(
    n_frames: int, keys: np.ndarray, seed: int, space: str = "local"
) -> Motion:
    """Local (or global) rotations of every segment SLERPed between random key rotations."""
    rng = np.random.default_rng(seed)
    skeleton = totalcapture_skeleton()
    n_seg = len(skeleton)
    key_q = np.empty((keys.size, n_seg, 4))
    current = qt.exp(rng.normal(scale=0.3, size=(n_seg, 3)))
    for i in range(keys.size):
        step = rng.normal(size=(n_seg, 3))
        step *= np.radians(rng.uniform(15.0, 45.0, (n_seg, 1))) / np.linalg.norm(
            step, axis=-1, keepdims=True)
        current = qt.multiply(current, qt.exp(step))
        key_q[i] = current
    local = np.full((n_frames, n_seg, 4), np.nan)
    local[keys] = key_q
    local = kf.interpolate(np.where(np.isnan(local), 1.0, local), keys, mode="slerp")
    if space == "global":
        return Motion(local, skeleton=skeleton, fps=60.0)
    return Motion.from_local(local, skeleton, fps=60.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_selection_recovers_piecewise_slerp_keys(seed):
    rng = np.random.default_rng(100 + seed)
    gaps = rng.integers(8, 40, size=9)
    keys = np.concatenate([[0], np.cumsum(gaps)])
    motion = piecewise_slerp_motion(int(keys[-1]) + 1, keys, seed)
    sel = kf.select_keyframes(motion, count=keys.size)
    np.testing.assert_array_equal(sel.frames, keys)
    assert sel.max_error_deg < 1e-6
    assert sel.reasons[0] == "first frame" and sel.reasons[-1] == "last frame"
    assert all(r.startswith("max interpolation error") for r in sel.reasons[1:-1])
    assert np.all(sel.scores[1:-1] > 1.0)
    # by tolerance instead of count: the same frames, no more
    sel_tol = kf.select_keyframes(motion, tolerance_deg=0.01)
    np.testing.assert_array_equal(sel_tol.frames, keys)
    # a motion piecewise SLERP in the global orientations, selected in the global space
    glob = piecewise_slerp_motion(int(keys[-1]) + 1, keys, seed, space="global")
    sel_glob = kf.select_keyframes(glob, count=keys.size, space="global")
    np.testing.assert_array_equal(sel_glob.frames, keys)


def sine_knee_motion(n_frames: int = 300, fps: float = 60.0) -> Motion:
    """Right knee flexing 0–90° as a 1 Hz cosine, the rest of the body still."""
    skeleton = totalcapture_skeleton()
    t = np.arange(n_frames) / fps
    flex = np.radians(45.0) * (1 - np.cos(2 * np.pi * 1.0 * t))
    local = np.repeat(Motion(skeleton.rest[None].copy(), skeleton=skeleton).local(),
                      n_frames, axis=0)
    i = skeleton.index("right_lower_leg")
    _, hinge, _ = skeleton.hinge_frame("right_lower_leg")
    local[:, i] = qt.multiply(qt.from_axis_angle(hinge, flex), local[:, i])
    return Motion.from_local(local, skeleton, fps=fps)


def test_turning_points_seed_the_selection():
    motion = sine_knee_motion()
    sel = kf.select_keyframes(motion, tolerance_deg=3.0)
    turning = [f for f, r in zip(sel.frames, sel.reasons, strict=True)
               if r.startswith("turning point of right_lower_leg")]
    # extremes of the cosine: flexion maxima at 30, 90, …; the minima at 60, 120, …
    expected = np.arange(30, 300 - 20, 30)
    assert len(turning) == expected.size
    assert np.all(np.abs(np.asarray(turning) - expected) <= 1)
    assert sel.max_error_deg <= 3.0
    assert np.all(np.diff(sel.frames) > 0)
    # more keys, less error; the tolerance is met and every reason names a segment or an end
    coarse = kf.select_keyframes(motion, tolerance_deg=10.0)
    assert len(coarse) < len(sel) and coarse.max_error_deg <= 10.0
    only = kf.select_keyframes(motion, count=4, segments=["b7"])
    assert len(only) == 4 and "right_lower_leg" in " ".join(only.reasons[1:-1])
    off = kf.select_keyframes(motion, tolerance_deg=3.0, seed=False)
    assert not any("turning" in r for r in off.reasons) and off.max_error_deg <= 3.0


def test_selection_with_missing_data_keeps_first_and_last_valid_frame():
    motion = sine_knee_motion(120)
    q = motion.orientations.copy()
    q[:5] = np.nan
    q[-3:] = np.nan
    q[50:60, 7] = np.nan
    sel = kf.select_keyframes(Motion(q, skeleton=motion.skeleton), count=6)
    assert sel.frames[0] == 5 and sel.frames[-1] == 116
    assert len(sel) == 6
    d = sel.to_dict()
    assert d["scores_deg"][0] is None and d["frames"][0] == 5


def test_selection_argument_errors():
    motion = sine_knee_motion(60)
    for kwargs, name in [({"count": 1}, "count"), ({"count": 2.5}, "count"),
                         ({"tolerance_deg": -1.0}, "tolerance"), ({"segments": ["tail"]},
                                                                  "segments")]:
        with pytest.raises(InputError) as e:
            kf.select_keyframes(motion, **kwargs)
        assert e.value.field == name


@pytest.mark.parametrize(
    ("frames", "fragment"),
    [([0, 5, 3], "ascending"), ([0, 3, 3], "twice"), ([0, 100], "outside"), ([-1, 4], "outside"),
     ([0, 2.5], "whole"), ([], "at least one"), (["a"], "not a frame"), ([True, 3], "not a frame")],
)
def test_manual_validation(frames, fragment):
    with pytest.raises(InputError) as e:
        kf.KeyframeSelection.manual(frames, 100, path="capture.npz")
    assert e.value.field == "keyframes"
    assert fragment in str(e.value)
    assert str(e.value).startswith("capture.npz: field keyframes:")


def test_manual_accepts_numbers_and_numeric_strings():
    sel = kf.KeyframeSelection.manual(["0", np.int64(30), 59.0], 60)
    np.testing.assert_array_equal(sel.frames, [0, 30, 59])
    assert sel.reasons == ["manual"] * 3 and len(sel) == 3


# ----------------------------------------------------------------------------------- editing
def smooth_motion(n_frames: int = 240, seed: int = 0) -> Motion:
    """Smooth, non-admissible motion: every segment swings on slow sinusoids (knees sideways)."""
    rng = np.random.default_rng(seed)
    skeleton = totalcapture_skeleton()
    t = np.arange(n_frames)[:, None, None] / 60.0
    amp = rng.uniform(0.1, 0.5, size=(1, len(skeleton), 3))
    freq = rng.uniform(0.2, 0.8, size=(1, len(skeleton), 3))
    phase = rng.uniform(0, 2 * np.pi, size=(1, len(skeleton), 3))
    local = np.repeat(Motion(skeleton.rest[None].copy(), skeleton=skeleton).local(),
                      n_frames, axis=0)
    wobble = qt.exp(amp * np.sin(2 * np.pi * freq * t + phase))
    # bend the knees and elbows so the edit is well conditioned (flexion > 30°)
    for name in ("right_lower_leg", "left_lower_leg", "right_lower_arm", "left_lower_arm"):
        i = skeleton.index(name)
        _, hinge, _ = skeleton.hinge_frame(name)
        flex = np.radians(60.0 + 20.0 * np.sin(2 * np.pi * 0.5 * t[:, 0, 0]))
        local[:, i] = qt.multiply(qt.from_axis_angle(hinge, flex), local[:, i])
    local = qt.multiply(wobble, local)
    root = np.column_stack([np.zeros(n_frames), np.full(n_frames, 0.95), np.arange(n_frames) / 60])
    return Motion.from_local(local, skeleton, fps=60.0, root_positions=root)


def _edit(m: Motion) -> Motion:
    from motionsphere.edit import edit_motion

    return edit_motion(m).motion


def test_edit_keyframes_resynthesizes_only_changed_segments():
    motion = smooth_motion()
    keys = np.array([0, 30, 70, 120, 180, 239])
    result = kf.edit_keyframes(motion, keys, edit_fn=_edit, mode="slerp")
    full = _edit(motion)
    assert result.n_frames == motion.n_frames
    changed = result.meta["keyframes"]["resynthesized"]
    limbs = {"right_upper_arm", "right_lower_arm", "left_upper_arm", "left_lower_arm",
             "right_upper_leg", "right_lower_leg", "left_upper_leg", "left_lower_leg"}
    # (the forearms keep their world orientation under the pose-preserving edit)
    assert {"right_upper_arm", "left_upper_arm", "right_upper_leg", "right_lower_leg",
            "left_upper_leg", "left_lower_leg"} <= set(changed) <= limbs
    for i, name in enumerate(motion.segment_names):
        if name in changed:
            # key frames carry exactly the edited values (the edit is per frame)
            np.testing.assert_array_equal(result.orientations[keys, i],
                                          full.orientations[keys, i])
            assert not np.array_equal(result.orientations[:, i], motion.orientations[:, i])
        else:
            np.testing.assert_array_equal(result.orientations[:, i], motion.orientations[:, i])
    np.testing.assert_array_equal(result.root_positions, motion.root_positions)
    # local SLERP between hinge keys keeps the knee a hinge between the keys
    angles = segment_angles(result.local(), result.skeleton, "right_lower_leg")
    assert np.degrees(np.abs(angles.lateral)).max() < 1e-6
    before = segment_angles(motion.local(), motion.skeleton, "right_lower_leg")
    assert np.degrees(np.abs(before.lateral)).max() > 5.0


def test_edit_keyframes_global_space_and_every_mode():
    motion = smooth_motion(120, seed=1)
    keys = [0, 40, 80, 119]
    full = _edit(motion)
    for mode in kf.MODES:
        for space in ("local", "global"):
            out = kf.edit_keyframes(motion, keys, edit_fn=_edit, mode=mode, ease="out",
                                    space=space)
            assert out.orientations.shape == motion.orientations.shape
            moved = out.meta["keyframes"]["resynthesized"]
            cols = [motion.skeleton.index(m) for m in moved]
            assert len(cols) >= 6
            np.testing.assert_array_equal(out.orientations[keys][:, cols],
                                          full.orientations[keys][:, cols])
            assert qt.angle_between(out.orientations[keys], full.orientations[keys]).max() < 1e-9
            assert np.max(np.abs(qt.norm(out.orientations) - 1)) < 1e-12


def test_edit_keyframes_identity_edit_is_bit_identical_and_nan_passes_through():
    motion = smooth_motion(100, seed=2)
    q = motion.orientations.copy()
    q[10:14, 7] = np.nan  # missing right lower leg
    q[40, 6] = np.nan     # a missing key sample of the right upper leg
    motion = Motion(q, skeleton=motion.skeleton, root_positions=motion.root_positions)
    same = kf.edit_keyframes(motion, [0, 40, 99], edit_fn=lambda m: m.copy())
    np.testing.assert_array_equal(same.orientations, motion.orientations)
    assert same.meta["keyframes"]["resynthesized"] == []
    edited = kf.edit_keyframes(motion, [0, 12, 40, 99], edit_fn=_edit, mode="cubic")
    assert np.all(np.isnan(edited.orientations[10:14, 7]))
    assert np.all(np.isnan(edited.orientations[40, 6]))
    assert not np.any(np.isnan(np.delete(edited.orientations[:, 6], 40, axis=0)))


def test_edit_keyframes_moves_root_positions_only_if_the_edit_does():
    motion = smooth_motion(90, seed=3)

    def lift(m: Motion) -> Motion:
        return Motion(m.orientations, skeleton=m.skeleton,
                      root_positions=m.root_positions + np.array([0.0, 0.1, 0.0]))

    out = kf.edit_keyframes(motion, [0, 45, 89], edit_fn=lift, mode="spline")
    np.testing.assert_array_equal(out.orientations, motion.orientations)
    np.testing.assert_allclose(out.root_positions, motion.root_positions + [0, 0.1, 0],
                               atol=1e-12)  # linear root path: every mode reproduces it


def test_edit_fn_must_return_the_key_frames():
    motion = smooth_motion(30)
    with pytest.raises(ValueError, match="expected"):
        kf.edit_keyframes(motion, [0, 29], edit_fn=lambda m: motion)


# --------------------------------------------------------------------------------- artefacts
def test_keyframe_artifacts_measure_the_difference():
    motion = smooth_motion(200, seed=4)
    full = _edit(motion)
    keys = kf.select_keyframes(motion, count=8)
    result = kf.edit_keyframes(motion, keys, edit_fn=_edit)
    report = kf.keyframe_artifacts(result, full, truth=motion, keyframes=keys)
    assert report["frames"] == 200 and report["keyframes"] == list(keys.frames)
    knee = report["segments"]["right_lower_leg"]
    assert knee["vs_full_edit_deg"]["max"] > 0.5
    assert set(knee["vs_full_edit_deg"]) == {"median", "p95", "max"}
    assert knee["vs_truth_deg"]["median"] > 0 and knee["full_edit_vs_truth_deg"]["max"] > 0
    assert report["segments"]["chest"]["vs_full_edit_deg"]["max"] < 1e-9
    assert report["overall"]["vs_full_edit_deg"]["max"] >= knee["vs_full_edit_deg"]["max"]
    # every frame a key: the key-frame edit is the full edit (the edit is per frame)
    every = kf.edit_keyframes(motion, np.arange(200), edit_fn=_edit)
    zero = kf.keyframe_artifacts(every, full)
    assert zero["overall"]["vs_full_edit_deg"]["max"] < 1e-9
    assert zero["overall"]["vs_truth_deg"] is None
    # more key frames, smaller artefacts
    denser = kf.edit_keyframes(motion, kf.select_keyframes(motion, count=30), edit_fn=_edit)
    dense = kf.keyframe_artifacts(denser, full)
    assert dense["overall"]["vs_full_edit_deg"]["p95"] < report["overall"]["vs_full_edit_deg"][
        "p95"]
    with pytest.raises(InputError):
        kf.keyframe_artifacts(result, full.frames(slice(0, 10)))
