"""KCA/KUA regions, default ROM, violations, the ROM clamp and subject profiles."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from motionsphere import quaternion as qt
from motionsphere.constraints import (
    DEFAULT_LATERAL_TOLERANCE_DEG,
    CapRegion,
    HingeBand,
    PolygonRegion,
    SegmentConstraint,
    SphericalCap,
    clamp_to_region,
    default_constraints,
    load_profile,
    parse_profile,
    sphere_point,
    violations,
)
from motionsphere.errors import InputError
from motionsphere.motion import Motion
from motionsphere.skeleton import totalcapture_skeleton
from motionsphere.sphere import latitude_longitude, segment_angles, twist_about_rest

ROOT = Path(__file__).resolve().parents[1]
SK = totalcapture_skeleton()
RNG = np.random.default_rng(7)


def random_dirs(n: int, rng: np.random.Generator = RNG) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.rad2deg(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, -1)))


def hinge_dir(name: str, flexion_deg, lateral_deg) -> np.ndarray:
    d0, h, n = SK.hinge_frame(name)
    f = np.deg2rad(np.asarray(flexion_deg, float))[..., None]
    b = np.deg2rad(np.asarray(lateral_deg, float))[..., None]
    return np.cos(b) * (np.cos(f) * d0 + np.sin(f) * n) + np.sin(b) * h


def points_of(region, n: int = 40000) -> np.ndarray:
    """Many region points: random sphere points inside, plus the sampled boundary."""
    w = random_dirs(n)
    inside = w[region.contains(w)]
    return np.vstack([inside, *region.boundary(2048)])


# ------------------------------------------------------------------------------ caps
def test_sphere_point_inverts_latitude_longitude():
    basis = SK.sphere_basis("right_lower_leg")
    lat, lon = RNG.uniform(-89, 89, 50), RNG.uniform(-179, 179, 50)
    la, lo = latitude_longitude(sphere_point(lat, lon, basis), basis)
    np.testing.assert_allclose(np.rad2deg(la), lat, atol=1e-9)
    np.testing.assert_allclose(np.rad2deg(lo), lon, atol=1e-9)


def test_single_cap_inside_outside_and_exact_distance():
    cap = CapRegion([SphericalCap(10.0, 30.0, 20.0)])
    centre = sphere_point(10.0, 30.0)
    w = random_dirs(5000)
    expected = np.maximum(angle_deg(w, centre) - 20.0, 0.0)
    np.testing.assert_allclose(cap.distance_deg(w), expected, atol=1e-9)
    np.testing.assert_array_equal(cap.contains(w), angle_deg(w, centre) <= 20.0)
    # constructed points: 19.9° from the centre inside, 20.1° outside at 0.1°
    other = sphere_point(10.0, 30.0 + 90.0)
    axis = np.cross(centre, other)
    axis /= np.linalg.norm(axis)
    p_in = qt.rotate(qt.from_axis_angle(axis, np.deg2rad(19.9)), centre)
    p_out = qt.rotate(qt.from_axis_angle(axis, np.deg2rad(20.1)), centre)
    assert cap.contains(p_in) and not cap.contains(p_out)
    assert cap.distance_deg(p_out) == pytest.approx(0.1, abs=1e-9)


def test_cap_union_distance_is_min_over_caps_and_nan_passes():
    region = CapRegion([(0, 0, 10), (0, 90, 30), (-60, 180, 15)])
    w = random_dirs(3000)
    d = np.stack(
        [np.maximum(angle_deg(w, c.center()) - c.radius_deg, 0) for c in region.caps]
    ).min(axis=0)
    np.testing.assert_allclose(region.distance_deg(w), d, atol=1e-9)
    nan = np.full((2, 3), np.nan)
    assert not region.contains(nan).any()
    assert np.isnan(region.distance_deg(nan)).all()
    assert np.isnan(region.nearest(nan)).all()


@pytest.mark.parametrize(
    "region",
    [
        CapRegion([(0, 0, 10), (20, 40, 25), (-70, -120, 12)]),
        HingeBand((0.0, 150.0), 5.0, skeleton=SK, name="right_lower_leg"),
        HingeBand((-10.0, 120.0), 12.0, skeleton=SK, name="left_lower_arm"),
        PolygonRegion([(-80, 0), (-30, -60), (10, 0), (-30, 50)]),
    ],
    ids=["caps", "knee", "elbow", "polygon"],
)
def test_nearest_is_inside_and_closest(region):
    w = random_dirs(300)
    near = region.nearest(w)
    np.testing.assert_allclose(np.linalg.norm(near, axis=1), 1.0, atol=1e-12)
    assert region.contains(near).all()
    inside = region.contains(w)
    np.testing.assert_array_equal(near[inside], w[inside])
    # distance_deg is the angle to the nearest point ...
    np.testing.assert_allclose(region.distance_deg(w), angle_deg(w, near), atol=1e-7)
    # ... and no sampled point of the region is closer (up to the sampling resolution)
    pts = points_of(region)
    out = ~inside
    brute = angle_deg(w[out, None, :], pts[None, :, :]).min(axis=1)
    d = region.distance_deg(w[out])
    assert np.all(d <= brute + 1e-7)
    assert np.all(brute - d < 0.5)  # sampling (2048 border points) bounds the gap


def test_boundary_lies_on_the_border():
    for region in (
        CapRegion([(0, 0, 10), (5, 12, 10)]),
        HingeBand(skeleton=SK, name="right_lower_leg"),
        PolygonRegion([(-80, 0), (-30, -60), (10, 0)]),
    ):
        lines = region.boundary(400)
        assert lines and all(line.ndim == 2 and line.shape[1] == 3 for line in lines)
        pts = np.vstack(lines)
        assert region.contains(pts).all()
        # a 0.2° step in some direction leaves the region from every border point
        e1 = np.cross(pts, [0.3, 0.5, 0.81])
        e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
        e2 = np.cross(pts, e1)
        step = np.deg2rad(0.2)
        left = np.zeros(len(pts), dtype=bool)
        for a in np.linspace(0, 2 * np.pi, 16, endpoint=False):
            moved = np.cos(step) * pts + np.sin(step) * (np.cos(a) * e1 + np.sin(a) * e2)
            left |= ~region.contains(moved)
        assert left.all()
    # overlapping caps: no boundary point strictly inside the other cap
    two = CapRegion([(0, 0, 10), (5, 12, 10)])
    pts = np.vstack(two.boundary(400))
    for c in two.caps:
        assert np.all(angle_deg(pts, c.center()) >= c.radius_deg - 1e-6)


# ----------------------------------------------------------------------------- bands
def test_knee_band_inside_outside():
    band = HingeBand((0.0, 150.0), 5.0, skeleton=SK, name="right_lower_leg")
    f = np.array([0.0, 30.0, 90.0, 149.0, 60.0, 60.0, 60.0, -20.0, 160.0, 60.0])
    b = np.array([0.0, 4.9, -4.9, 0.0, 5.1, -6.0, 30.0, 0.0, 0.0, 90.0])
    w = hinge_dir("right_lower_leg", f, b)
    np.testing.assert_array_equal(
        band.contains(w), [True, True, True, True, False, False, False, False, False, False]
    )
    np.testing.assert_allclose(
        band.distance_deg(w)[4:], [0.1, 1.0, 25.0, 20.0, 10.0, 85.0], atol=1e-9
    )
    phi, beta = band.angles(w[:4])
    np.testing.assert_allclose(np.rad2deg(phi), f[:4], atol=1e-9)
    np.testing.assert_allclose(np.rad2deg(beta), b[:4], atol=1e-9)


def test_band_requires_a_frame():
    with pytest.raises(TypeError):
        HingeBand((0, 150), 5)


# --------------------------------------------------------------------------- polygon
def test_polygon_contains_either_orientation():
    verts = [(-80, 0), (-30, -60), (10, 0), (-30, 50)]
    a, b = PolygonRegion(verts), PolygonRegion(verts[::-1])
    w = random_dirs(3000)
    np.testing.assert_array_equal(a.contains(w), b.contains(w))
    lat, lon = latitude_longitude(w, a.basis)
    # a point well inside and one well outside in map coordinates
    assert a.contains(sphere_point(-35, 0)) and not a.contains(sphere_point(-35, 120))
    assert not a.contains(-sphere_point(-35, 0))  # the antipode of an inside point
    assert 0.05 < a.contains(w).mean() < 0.3
    with pytest.raises(ValueError):
        PolygonRegion([(0, 0), (0, 120), (0, -120)])  # not within a hemisphere


# -------------------------------------------------------------------------- defaults
def rom_along(region, lon_deg: float, basis) -> float:
    """Largest angle from the south pole along a meridian that stays inside."""
    theta = np.arange(0.0, 180.01, 0.25)
    inside = region.contains(sphere_point(theta - 90.0, np.full_like(theta, lon_deg), basis))
    out = np.flatnonzero(~inside)
    return float(theta[out[0] - 1]) if out.size else 180.0


def test_default_rom_numbers():
    cs = default_constraints(SK)
    hip, shoulder = cs["right_upper_leg"].region, cs["right_upper_arm"].region
    b = SK.sphere_basis("right_upper_leg")
    # right side: outside is lon -90, inside (the body's midline) +90
    assert rom_along(hip, 0, b) == pytest.approx(120, abs=2)  # flexion
    assert rom_along(hip, 180, b) == pytest.approx(25, abs=1)  # extension
    assert rom_along(hip, -90, b) == pytest.approx(45, abs=1)  # abduction
    assert rom_along(hip, 90, b) == pytest.approx(25, abs=1)  # adduction
    b = SK.sphere_basis("right_upper_arm")
    assert rom_along(shoulder, 0, b) == 180.0
    assert rom_along(shoulder, -90, b) == 180.0
    assert rom_along(shoulder, 180, b) == pytest.approx(50, abs=1)
    assert rom_along(shoulder, 90, b) == pytest.approx(30, abs=1)
    # more freedom to the outside than to the inside
    assert rom_along(cs["left_upper_leg"].region, 90, b) == pytest.approx(45, abs=1)


def test_default_set_contents():
    cs = default_constraints()
    assert set(cs) == {
        "right_upper_arm", "right_lower_arm", "left_upper_arm", "left_lower_arm",
        "right_upper_leg", "right_lower_leg", "left_upper_leg", "left_lower_leg",
    }
    for knee in ("right_lower_leg", "left_lower_leg"):
        assert isinstance(cs[knee].region, HingeBand) and cs[knee].twist_range_deg is None
        assert cs[knee].region.flexion_deg == pytest.approx((0.0, 150.0))
    for elbow in ("right_lower_arm", "left_lower_arm"):
        assert cs[elbow].twist_range_deg == pytest.approx((-90.0, 90.0))
        assert cs[elbow].region.lateral_tolerance_deg == 7.0


def test_rest_pose_inside_and_impossible_directions_outside():
    cs = default_constraints(SK)
    # the attention pose in relative terms
    local = np.stack([SK.rest_relative(n) for n in SK.names])[None]
    rest = violations(local, SK, cs)
    assert all(not v.in_kua[0] and v.distance_deg[0] == 0 for v in rest.values())
    knee = cs["right_lower_leg"].region
    assert not knee.contains(hinge_dir("right_lower_leg", -30, 0))  # bent forwards
    assert not knee.contains(hinge_dir("right_lower_leg", 60, 30))  # 30° sideways
    assert knee.contains(hinge_dir("right_lower_leg", 90, 0))
    elbow = cs["right_lower_arm"].region
    assert not elbow.contains(hinge_dir("right_lower_arm", -30, 0))  # bent backwards
    assert elbow.contains(hinge_dir("right_lower_arm", 120, 3))
    for side, inside_lon in (("right", 90), ("left", -90)):
        hip = cs[f"{side}_upper_leg"].region
        hb = SK.sphere_basis(f"{side}_upper_leg")  # the sphere lives in the pelvis frame
        # leg far behind the body and crossing to the other side
        assert not hip.contains(sphere_point(-45, 180 - np.sign(inside_lon) * 30, hb))
        assert not hip.contains(sphere_point(-40, inside_lon, hb))  # 50° across
        assert not hip.contains(sphere_point(60, 0, hb))  # 150° flexion
        assert hip.contains(sphere_point(-45, -inside_lon, hb))  # 45° abduction
        assert hip.contains(sphere_point(0, 0, hb))  # 90° flexion
        arm = cs[f"{side}_upper_arm"].region
        ab = SK.sphere_basis(f"{side}_upper_arm")
        assert arm.contains(sphere_point(89.9, 0, ab))  # overhead
        assert not arm.contains(sphere_point(-20, 180, ab))  # 70° behind the body
        assert not arm.contains(sphere_point(0, inside_lon, ab))  # straight through the chest


def test_left_right_mirror_symmetry():
    cs = default_constraints(SK)
    mirror = np.diag([-1.0, 1.0, 1.0])  # world x (the subject's left) flips
    for right, left in (
        ("right_upper_leg", "left_upper_leg"),
        ("right_upper_arm", "left_upper_arm"),
        ("right_lower_leg", "left_lower_leg"),
        ("right_lower_arm", "left_lower_arm"),
    ):
        pr, pl = SK.rest[SK.parents[SK.index(right)]], SK.rest[SK.parents[SK.index(left)]]
        w = random_dirs(4000)
        world = qt.rotate(pr, w)  # right parent frame -> world (rest pose)
        w_left = qt.rotate(qt.conjugate(pl), world @ mirror)
        a, b = cs[right].region, cs[left].region
        np.testing.assert_array_equal(a.contains(w), b.contains(w_left))
        np.testing.assert_allclose(a.distance_deg(w), b.distance_deg(w_left), atol=1e-9)


# ------------------------------------------------------------------ walk and violations
def walk_local(frames: int = 600, noise_deg: float = 3.0, seed: int = 3) -> np.ndarray:
    """Relative orientations of a plausible walk at 1 Hz cadence with IMU-like noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / 60.0
    local = np.tile(qt.IDENTITY, (frames, len(SK), 1))

    def rot(axis, deg):
        return qt.from_axis_angle(np.asarray(axis, float), np.deg2rad(deg))

    for side, phase in (("right", 0.0), ("left", np.pi)):
        s = np.sin(2 * np.pi * t + phase)
        hip_flex = 7.5 + 22.5 * s  # -15 .. +30
        knee = 35 + 30 * np.sin(2 * np.pi * t + phase - 1.2)  # 5 .. 65
        arm_swing = -20 * s
        elbow = 25 + 10 * s
        i = SK.index(f"{side}_upper_leg")
        # flexion about world -x seen from the pelvis (leg forward = front), slight adduction
        q = qt.multiply(rot((-1, 0, 0), hip_flex), rot((0, 0, 1), 4 * np.cos(2 * np.pi * t)))
        local[:, i] = qt.multiply(q, SK.rest[i])  # pelvis rests at identity
        j = SK.index(f"{side}_lower_leg")
        local[:, j] = rot(SK[f"{side}_lower_leg"].hinge_axis, knee)
        k = SK.index(f"{side}_upper_arm")
        local[:, k] = qt.multiply(rot((-1, 0, 0), arm_swing), SK.rest[k])
        m = SK.index(f"{side}_lower_arm")
        local[:, m] = qt.multiply(
            rot(SK[f"{side}_lower_arm"].hinge_axis, elbow), rot(SK.bone_axes[m], 30 * s)
        )
    noise = qt.exp(np.deg2rad(noise_deg) / np.sqrt(3) * rng.normal(size=local.shape[:2] + (3,)))
    return qt.multiply(local, noise)


def test_walk_is_inside_the_defaults():
    local = walk_local()
    found = violations(local, SK)
    for name in ("right_upper_leg", "left_upper_leg", "right_upper_arm", "left_upper_arm"):
        assert found[name].kua_fraction == 0.0, name
    for name in ("right_lower_arm", "left_lower_arm"):
        assert found[name].twist_fraction == 0.0
    # 3° noise on both segments sometimes pushes a hinge out of its ±7° band, not often
    for name in ("right_lower_leg", "left_lower_leg"):
        assert found[name].kua_fraction < 0.1
        lat = segment_angles(local, SK, name).lateral
        np.testing.assert_allclose(found[name].lateral_deg, np.rad2deg(lat), atol=1e-9)


def test_violations_report_per_frame_and_missing():
    local = walk_local(200, noise_deg=0.0)
    j = SK.index("right_lower_leg")
    # 20° about the thigh's y: ŵ = (−sin 20, 0, cos 20), lateral β = 20° toward ĥ = −x
    local[50:60, j] = qt.from_axis_angle(np.array([0.0, -1.0, 0.0]), np.deg2rad(20.0))
    local[70:75, j] = np.nan
    m = SK.index("right_lower_arm")
    d0_twist = qt.from_axis_angle(SK.bone_axes[m], np.deg2rad(120.0))
    local[100:110, m] = d0_twist  # forearm twisted 120°: 30° past supination
    motion = Motion.from_local(local, SK)
    found = violations(motion)
    v = found["right_lower_leg"]
    assert v.in_kua[50:60].all() and not v.in_kua[:50].any() and not v.in_kua[76:].any()
    np.testing.assert_allclose(v.lateral_deg[50:60], 20.0, atol=1e-6)
    np.testing.assert_allclose(v.distance_deg[50:60], 20.0 - DEFAULT_LATERAL_TOLERANCE_DEG,
                               atol=1e-6)
    assert v.missing[70:75].all() and v.missing_frames == 5
    assert not v.in_kua[70:75].any() and np.isnan(v.distance_deg[70:75]).all()
    assert v.kua_fraction == pytest.approx(10 / 195)
    e = found["right_lower_arm"]
    np.testing.assert_allclose(e.twist_excess_deg[100:110], 30.0, atol=1e-6)
    assert not e.in_kua[100:110].any() and e.violation[100:110].all()
    assert e.kua_fraction == pytest.approx(10 / 200) and e.swing_kua_fraction == 0.0
    np.testing.assert_allclose(e.twist_excess_deg[:100], 0.0)
    # Motion and (local, skeleton) agree
    again = violations(motion.local(), SK, default_constraints(SK))
    np.testing.assert_array_equal(again["right_lower_leg"].in_kua, v.in_kua)
    with pytest.raises(TypeError):
        violations(local)


# --------------------------------------------------------------------------------- clamp
def test_clamp_keeps_twist_and_inside_frames_bit_identical():
    name = "right_upper_leg"
    region = default_constraints(SK)[name].region
    i = SK.index(name)
    rng = np.random.default_rng(11)
    q = qt.normalize(rng.normal(size=(400, 4)))
    # keep ŵ away from the antipode of the rest direction, where τ is undefined
    w = qt.rotate(q, SK.bone_axes[i])
    q = q[angle_deg(w, -SK.rest_direction(name)) > 20]
    q[:5] = np.nan
    local = np.tile(qt.IDENTITY, (len(q), len(SK), 1))
    local[:, i] = q
    inside = region.contains(qt.rotate(q, SK.bone_axes[i]))
    assert 20 < inside.sum() < len(q) - 20
    out = clamp_to_region(q, SK, name, region)
    assert out.shape == q.shape
    np.testing.assert_array_equal(out[inside], q[inside])  # bit-identical
    assert np.isnan(out[:5]).all()
    moved = ~inside & ~qt.is_missing(q)
    w_new = qt.rotate(out[moved], SK.bone_axes[i])
    assert region.contains(w_new).all()
    np.testing.assert_allclose(
        w_new, region.nearest(qt.rotate(q[moved], SK.bone_axes[i])), atol=1e-9
    )
    np.testing.assert_allclose(
        twist_about_rest(out[moved], SK, name), twist_about_rest(q[moved], SK, name), atol=1e-9
    )
    np.testing.assert_allclose(qt.norm(out[moved]), 1.0, atol=1e-12)
    # the shortest-arc variant lands on the same point
    alt = clamp_to_region(q, SK, name, region, preserve_twist=False)
    np.testing.assert_allclose(qt.rotate(alt[moved], SK.bone_axes[i]), w_new, atol=1e-9)
    np.testing.assert_array_equal(alt[inside], q[inside])


# ------------------------------------------------------------------------------ profiles
def test_example_profile_overrides_take_effect():
    prof = load_profile(ROOT / "examples" / "profile.toml")
    base = totalcapture_skeleton(prof.height)
    assert prof.height != 1.75 and prof.name
    sk, cs = prof.skeleton, prof.constraints
    # stiffer left knee
    lo, hi = cs["left_lower_leg"].region.flexion_deg
    assert hi < 150 and sk["left_lower_leg"].flexion_range[1] == pytest.approx(np.deg2rad(hi))
    assert cs["right_lower_leg"].region.flexion_deg == pytest.approx((0.0, 150.0))
    # custom hinge axis: the band follows it
    assert not np.allclose(sk["left_lower_leg"].hinge_axis, base["left_lower_leg"].hinge_axis)
    band = cs["left_lower_leg"].region
    np.testing.assert_allclose(band.hinge, sk.hinge_frame("left_lower_leg")[1])
    knee = hinge_dir("left_lower_leg", 60, 0)  # in the DEFAULT hinge plane: now 6° off
    assert not band.contains(knee) and band.distance_deg(knee) > 1.0
    # wider right hip: everything the default allows still allowed, and more
    default_hip = default_constraints(base)["right_upper_leg"].region
    hip = cs["right_upper_leg"].region
    w = random_dirs(20000)
    assert np.all(hip.contains(w[default_hip.contains(w)]))
    assert hip.contains(w).sum() > default_hip.contains(w).sum()
    # segment lengths: given ones exact, the rest scaled to the height
    assert sk["right_upper_leg"].length != base["right_upper_leg"].length
    assert sk["head"].length == pytest.approx(base["head"].length)


def test_profile_lateral_zero_centres_the_band_and_wins_over_the_estimate(tmp_path):
    """A knee whose straight shank sits δ off the hinge plane: the band is δ ± tol about it (the
    edit keeps its laxity there), exact distances outside, and the hinge fit keeps the profile's
    δ instead of estimating one."""
    from motionsphere.hinge_fit import fit_hinges
    from motionsphere.synth import synthesize

    prof = load_profile(write(tmp_path, "[segments.right_lower_leg]\nlateral_zero_deg = 4\n"))
    assert prof.skeleton["right_lower_leg"].lateral_zero == pytest.approx(np.deg2rad(4.0))
    assert prof.skeleton["left_lower_leg"].lateral_zero is None
    band = prof.constraints["right_lower_leg"].region
    tol = band.lateral_tolerance_deg
    assert band.lateral_centre_deg == pytest.approx(4.0)
    inside = hinge_dir("right_lower_leg", [5, 5, 60], [4 + tol - 0.1, 4 - tol + 0.1, 0.0])
    assert np.all(band.contains(inside))
    out = hinge_dir("right_lower_leg", [5, 5], [4 + tol + 2.0, 4 - tol - 2.0])
    assert not np.any(band.contains(out))
    np.testing.assert_allclose(band.distance_deg(out), [2.0, 2.0], atol=1e-9)
    np.testing.assert_allclose(band.contains(band.nearest(out)), True)
    # the left knee's band is the default one, on the hinge plane
    assert prof.constraints["left_lower_leg"].region.lateral_centre_deg == 0.0
    sensors = synthesize("walk", seconds=10.0, seed=0).sensors
    from dataclasses import replace

    given = replace(sensors, skeleton=sensors.skeleton.with_segments(
        [prof.skeleton["right_lower_leg"]]))
    fitted, _c, est = fit_hinges(given, axes=False)
    assert est["right_lower_leg"].lateral_zero_source == "profile"
    assert est["right_lower_leg"].lateral_zero_deg == pytest.approx(4.0)
    assert fitted.skeleton["right_lower_leg"].lateral_zero == pytest.approx(np.deg2rad(4.0))
    assert est["left_lower_leg"].lateral_zero_source == "data"


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "p.toml"
    p.write_text(text)
    return p


def test_profile_values(tmp_path):
    text = """
name = "t"
height = 1.60
[segments.b7]
flexion_range_deg = [0, 120]
lateral_tolerance_deg = 2
length = 0.38
[segments.right_upper_arm]
caps = [{lat_deg = -90, lon_deg = 0, radius_deg = 40}, [0, 0, 20]]
twist_range_deg = [-60, 70]
[segments.left_upper_leg]
add_caps = [{lat_deg = -30, lon_deg = 90, radius_deg = 10}]
[segments.head]
polygon = [[60, -40], [60, 40], [89, 0]]
"""
    prof = load_profile(write(tmp_path, text))
    band = prof.constraints["right_lower_leg"].region
    assert band.flexion_deg == pytest.approx((0.0, 120.0)) and band.lateral_tolerance_deg == 2.0
    assert prof.skeleton["right_lower_leg"].length == 0.38
    assert prof.skeleton["pelvis"].length == pytest.approx(
        totalcapture_skeleton()["pelvis"].length * 1.60 / 1.75)
    arm = prof.constraints["right_upper_arm"]
    assert len(arm.region.caps) == 2 and arm.twist_range_deg == pytest.approx((-60, 70))
    assert len(prof.constraints["left_upper_leg"].region.caps) == 5
    assert isinstance(prof.constraints["head"].region, PolygonRegion)
    # with a capture's skeleton the height rescales it
    other = load_profile(write(tmp_path, 'height = 1.90\n'), totalcapture_skeleton(1.60))
    tall = totalcapture_skeleton(1.90)
    assert other.skeleton["chest"].length == pytest.approx(tall["chest"].length)
    assert parse_profile("").constraints.keys() == default_constraints().keys()


@pytest.mark.parametrize(
    ("text", "field", "line"),
    [
        ("nme = 'x'", "nme", None),
        ("[segments.right_knee]\nlength = 0.4", "segments.right_knee", None),
        ("[segments.right_lower_leg]\nflexion_range_deg = [0, 200]",
         "segments.right_lower_leg.flexion_range_deg[1]", None),
        ("[segments.right_lower_leg]\nflexion_range_deg = [90, 10]",
         "segments.right_lower_leg.flexion_range_deg", None),
        ("[segments.right_lower_leg]\nflexion_range_deg = 'a lot'",
         "segments.right_lower_leg.flexion_range_deg", None),
        ("[segments.b7]\nstiffness = 3", "segments.b7.stiffness", None),
        ("[segments.right_lower_leg]\nlength = -0.4", "segments.right_lower_leg.length", None),
        ("[segments.right_lower_leg]\nlength = true", "segments.right_lower_leg.length", None),
        ("height = 7", "height", None),
        ("[segments.right_upper_leg]\nlateral_tolerance_deg = 3",
         "segments.right_upper_leg.lateral_tolerance_deg", None),
        ("[segments.right_lower_leg]\nhinge_axis = [0, 0, 1]",
         "segments.right_lower_leg.hinge_axis", None),
        ("[segments.right_upper_leg]\ncaps = [{lat_deg = 0, lon_deg = 0}]",
         "segments.right_upper_leg.caps[0].radius_deg", None),
        ("[segments.right_upper_leg]\ncaps = [{lat_deg = 0, lon_deg = 0, radius_deg = 0}]",
         "segments.right_upper_leg.caps[0].radius_deg", None),
        ("[segments.right_lower_leg]\nadd_caps = [[0, 0, 10]]",
         "segments.right_lower_leg.add_caps", None),
        ("[segments.right_upper_leg]\npolygon = [[0, 0], [0, 120], [0, -120]]",
         "segments.right_upper_leg.polygon", None),
        ("[segments.b7]\nlength = 0.4\n[segments.right_lower_leg]\nlength = 0.4",
         "segments.right_lower_leg", None),
        ("name = 'x'\n[segments\nlength = 1", None, 2),
    ],
)
def test_bad_profiles_raise_input_error(tmp_path, text, field, line):
    path = write(tmp_path, text)
    with pytest.raises(InputError) as info:
        load_profile(path)
    err = info.value
    assert err.path == str(path) and err.field == field and err.line == line
    assert "\n" not in str(err)


def test_missing_profile_file(tmp_path):
    with pytest.raises(InputError):
        load_profile(tmp_path / "nope.toml")


def test_segment_constraint_validates():
    with pytest.raises(ValueError):
        SegmentConstraint(None, (90.0, -90.0))


def _fused_regions() -> list:
    return [
        *(c.region for c in default_constraints(SK).values()),
        HingeBand.for_segment(SK, "left_lower_leg", (-180.0, 179.9), 89.9),
        HingeBand.for_segment(SK, "right_lower_arm", lateral_tolerance_deg=0.0),
        PolygonRegion.for_segment(
            SK, "left_upper_arm", [(-80, 10), (-20, 80), (10, 10), (-20, -60), (-50, -40)]
        ),
        CapRegion([(90, 0, 30), (60, 0, 30)]),
    ]


@pytest.mark.parametrize("region", _fused_regions(), ids=repr)
def test_fused_inside_and_distance_is_bit_identical_to_the_public_methods(region):
    # violations() uses the one-pass _inside_and_distance; its results must be exactly
    # contains() and distance_deg(), including within 1e-9 rad of the border (the tolerance
    # decides there) and for unnormalized directions (both normalize them).
    rng = np.random.default_rng(11)
    border = np.vstack(region.boundary(400))
    near = border[:, None, :] + rng.normal(size=(len(border), 3, 3)) * np.array(
        [5e-10, 1e-9, 2e-9])[None, :, None]
    w = np.vstack([random_dirs(3000, rng) * rng.uniform(0.5, 2.0, (3000, 1)), border,
                   near.reshape(-1, 3)])
    inside, dist = region._inside_and_distance(w)
    assert inside.tobytes() == region.contains(w).tobytes()
    assert dist.tobytes() == region.distance_deg(w).tobytes()
    assert inside.any() and (~inside).any()
    assert (dist[~inside] > 0).all() and (dist[inside] == 0).all()


def test_fused_pass_follows_a_subclass_that_overrides_a_public_method():
    class Everything(CapRegion):
        def contains(self, w):
            return np.ones(np.shape(w)[:-1], dtype=bool)

    region = Everything([(-90, 0, 10)], basis=SK.sphere_basis("right_upper_leg"))
    local = qt.normalize(RNG.normal(size=(200, len(SK), 4)))
    rep = violations(local, SK, {"right_upper_leg": SegmentConstraint(region)})
    assert not rep["right_upper_leg"].in_kua.any()
