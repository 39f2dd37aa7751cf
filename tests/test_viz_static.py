"""Static figures (issue 5): Motion-sphere PNG/SVG/PDF, SHMD vs EHMD, avatar, ``motionsphere plot``.

Every figure is rendered for real from a constructed capture — a right knee flexing 0→90° with a
lateral swing towards the subject's left and a twist (the kind of error the edit removes) — and
read back: size, not blank, KCA shading present exactly when constraints are given.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")

from motionsphere import Motion, totalcapture_skeleton  # noqa: E402
from motionsphere import quaternion as qt  # noqa: E402
from motionsphere.viz import sphere_plot as sp  # noqa: E402
from motionsphere.viz.avatar_plot import avatar_size, plot_avatar  # noqa: E402

DPI = 60  # small files, fast tests; the layout is the same at any dpi


def knee_capture(n_frames: int = 90, lateral_deg: float = 12.0, twist_deg: float = 25.0):
    """Right knee flexing 0→90° with lateral swing β and twist τ; hip flexing 0→30° forwards."""
    sk = totalcapture_skeleton()
    local = np.stack([sk.rest_relative(n) for n in sk.names])[None].repeat(n_frames, 0)
    t = np.linspace(0.0, 1.0, n_frames)
    phi = np.deg2rad(90.0) * np.sin(np.pi * t / 2) ** 2
    beta = np.deg2rad(lateral_deg) * np.sin(np.pi * t)
    tau = np.deg2rad(twist_deg) * np.sin(2 * np.pi * t)
    name = "right_lower_leg"
    i = sk.index(name)
    d0, h, n = sk.hinge_frame(name)
    w = np.cos(beta)[:, None] * (np.cos(phi)[:, None] * d0 + np.sin(phi)[:, None] * n)
    w = w + np.sin(beta)[:, None] * h
    swing = qt.between_vectors(np.broadcast_to(d0, w.shape), w)
    local[:, i] = qt.multiply(
        qt.multiply(swing, sk.rest_relative(name)), qt.from_axis_angle(sk.bone_axes[i], tau)
    )
    j = sk.index("right_upper_leg")
    # forward flexion of the hip: about the subject's left (world +x at rest), in the pelvis frame
    left = qt.rotate(qt.conjugate(sk.rest[sk.index("pelvis")]), np.array([1.0, 0.0, 0.0]))
    hip = qt.from_axis_angle(left, -np.deg2rad(30.0) * t)
    local[:, j] = qt.multiply(hip, sk.rest_relative("right_upper_leg"))
    return Motion.from_local(local, sk)


@pytest.fixture(scope="module")
def motion():
    return knee_capture()


@pytest.fixture(scope="module")
def edited(motion):
    edit = pytest.importorskip("motionsphere.edit")
    return edit.edit_motion(motion).motion


@pytest.fixture(scope="module")
def constraints(motion):
    cons = pytest.importorskip("motionsphere.constraints")
    return cons.default_constraints(motion.skeleton)


def read_png(path):
    import matplotlib.image as mpimg

    img = mpimg.imread(path)
    assert img.dtype == np.float32 and img.ndim == 3
    return img[..., :3]


def expected_pixels(size_in, dpi=DPI):
    w, h = size_in
    return round(h * dpi), round(w * dpi)


def assert_not_blank(rgb):
    assert rgb.std() > 0.1, "image is (nearly) uniform"
    distinct = np.unique((rgb * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(distinct) > 500, f"only {len(distinct)} distinct colours"


def shaded_like(rgb, color, tol=0.035):
    """Fraction of pixels that are ``color`` times a Lambert factor in [1 − SHADE, 1]."""
    from matplotlib.colors import to_rgb

    ref = np.array(to_rgb(color))
    k = int(np.argmax(ref))
    s = rgb[..., k] / ref[k]
    ok = (s >= 1.0 - sp.SHADE - 0.03) & (s <= 1.0 + 0.01)
    ok &= np.all(np.abs(rgb - s[..., None] * ref) < tol, axis=-1)
    return float(ok.mean())


# ------------------------------------------------------------------------------ geometry
def test_auto_view_faces_the_trajectory(motion):
    local = motion.local()
    sk = motion.skeleton
    # the knee flexes backwards: seen from the back; the hip flexes forwards: from the front
    for segment, side in (("right_lower_leg", "back"), ("right_upper_leg", "front")):
        basis = sk.sphere_basis(segment)
        from motionsphere import sphere

        pts = sphere.direction(local, sk, segment) @ basis.T
        assert sp.choose_view(pts, -1.0) == side
    # a segment that never moves: the default side, not a crash
    assert sp.choose_view(np.tile([0.0, 0.0, -1.0], (5, 1))) == "front"


def test_hidden_half_is_split_off():
    # a meridian from the front (+x) over the south pole to the back (−x), camera at the front
    lat = np.deg2rad(np.linspace(0.0, -180.0, 181))
    line = np.stack([np.cos(lat), np.zeros_like(lat), np.sin(lat)], axis=1)
    v = np.array([1.0, 0.0, 0.0])
    visible, hidden = sp._split_polyline(line, v)
    assert len(visible) == 1 and len(hidden) == 1
    assert np.all(visible[0][1:-1] @ v > 0) and np.all(hidden[0][1:-1] @ v < 0)
    # NaN (missing frames) breaks the line instead of bridging it
    line[50] = np.nan
    visible, _ = sp._split_polyline(line, v)
    assert len(visible) == 2


def test_plot_sphere_needs_3d_axes(motion):
    fig = sp.new_figure(4, 4)
    with pytest.raises(ValueError, match="3-D axes"):
        sp.plot_sphere(fig.add_subplot(), motion.local(), motion.skeleton, "b7")


def test_plot_sphere_returns_view_and_twist_scale(motion):
    fig = sp.new_figure(5, 5)
    ax = fig.add_subplot(projection="3d")
    res = sp.plot_sphere(ax, motion.local(), motion.skeleton, "b7", colorbar=False)
    assert res.view == "back"
    assert res.twist_limit_deg == 30.0  # |τ| ≤ 25° rounded up to 10°
    assert res.mappable.norm.vmin == -30.0 and res.mappable.norm.vmax == 30.0
    assert not res.constrained


# ------------------------------------------------------------------------------- figures
def test_single_sphere_png(tmp_path, motion):
    out = sp.plot_sphere_figure(motion, None, "right_lower_leg", tmp_path / "s.png", dpi=DPI)
    assert out.exists()
    rgb = read_png(out)
    assert rgb.shape[:2] == expected_pixels(sp.figure_size(1))
    assert_not_blank(rgb)
    assert shaded_like(rgb, sp.KCA_COLOR) < 1e-3  # no constraints → no KCA
    assert [p.name for p in tmp_path.iterdir()] == ["s.png"]  # no temp file left


def test_kca_shading_present_with_constraints(tmp_path, motion, constraints):
    out = sp.plot_sphere_figure(
        motion, None, "b7", tmp_path / "k.png", constraints=constraints, dpi=DPI
    )
    rgb = read_png(out)
    assert rgb.shape[:2] == expected_pixels(sp.figure_size(1))
    assert shaded_like(rgb, sp.KCA_COLOR) > 0.01, "no KCA-coloured pixels"
    assert shaded_like(rgb, sp.KUA_COLOR) > 0.05, "no KUA-coloured pixels"
    # the hip's KCA (a ball joint's ROM) is much larger than the knee's hinge band
    hip = read_png(sp.plot_sphere_figure(
        motion, None, "b6", tmp_path / "h.png", constraints=constraints, dpi=DPI, view="front"
    ))  # fmt: skip
    assert shaded_like(hip, sp.KCA_COLOR) > 3 * shaded_like(rgb, sp.KCA_COLOR)


def test_side_by_side_svg(tmp_path, motion, edited, constraints):
    out = sp.plot_sphere_figure(
        motion, None, "b7", tmp_path / "cmp.svg", edited=edited, constraints=constraints,
        keyframes=[0, 30, 60, 89], dpi=DPI,
    )  # fmt: skip
    root = ET.parse(out).getroot()
    assert root.tag.endswith("svg")
    ids = {el.get("id") for el in root.iter() if el.get("id")}
    assert {"axes_1", "axes_2", "axes_3"} <= ids  # two spheres and the shared colour bar
    images = [el for el in root.iter() if el.tag.endswith("image")]
    assert len(images) >= 2  # the rasterized sphere surfaces
    assert out.stat().st_size < 3_000_000


def test_side_by_side_png_panels_differ(tmp_path, motion, edited, constraints):
    out = sp.plot_sphere_figure(
        motion, None, "b7", tmp_path / "cmp.png", edited=edited, constraints=constraints,
        dpi=DPI,
    )  # fmt: skip
    rgb = read_png(out)
    assert rgb.shape[:2] == expected_pixels(sp.figure_size(2))
    assert_not_blank(rgb)
    width = rgb.shape[1]  # SHMD sphere, EHMD sphere, then the colour bar (from ~0.92 W)
    left, right = rgb[:, : int(0.46 * width)], rgb[:, int(0.5 * width) : int(0.9 * width)]
    assert shaded_like(left, sp.KCA_COLOR) > 0.01 and shaded_like(right, sp.KCA_COLOR) > 0.01

    # SHMD's twist beads are red/blue; the edited knee has no twist, so its beads are neutral
    # (bead reds of coolwarm have some blue; the KCA border's brown has none)
    def red(im):
        r, g, b = im[..., 0], im[..., 1], im[..., 2]
        return float(np.mean((r > 0.6) & (g < 0.4) & (b > 0.1) & (b < 0.45)))

    assert red(left) > 10 * max(red(right), 1e-5)


def test_pdf(tmp_path, motion, constraints):
    out = sp.plot_sphere_figure(
        motion, None, "b7", tmp_path / "s.pdf", constraints=constraints, frames=slice(10, 80),
        dpi=DPI,
    )  # fmt: skip
    data = out.read_bytes()
    assert data.startswith(b"%PDF-") and data.rstrip().endswith(b"%%EOF")
    assert b"/Type /Page" in data
    assert len(data) > 10_000


def test_figure_rejects_bad_input(tmp_path, motion):
    with pytest.raises(ValueError, match="png"):
        sp.plot_sphere_figure(motion, None, "b7", tmp_path / "s.gif")
    with pytest.raises(KeyError):
        sp.plot_sphere_figure(motion, None, "knee", tmp_path / "s.png")
    with pytest.raises(ValueError, match="view"):
        sp.plot_sphere_figure(motion, None, "b7", tmp_path / "s.png", view="top")
    with pytest.raises(ValueError, match="key frames"):
        sp.plot_sphere_figure(motion, None, "b7", tmp_path / "s.png", keyframes=[0, 999])
    assert list(tmp_path.iterdir()) == []


def test_missing_frames_are_skipped_not_invented(tmp_path, motion):
    ori = motion.orientations.copy()
    ori[20:30, motion.skeleton.index("b7")] = np.nan
    out = sp.plot_sphere_figure(motion.with_orientations(ori), None, "b7",
                                tmp_path / "nan.png", dpi=DPI)  # fmt: skip
    assert_not_blank(read_png(out))


def test_avatar_png(tmp_path, motion, edited):
    frames = [0, 30, 60, 89]
    out = plot_avatar(motion, tmp_path / "a.png", frames=frames, edited=edited, dpi=DPI)
    rgb = read_png(out)
    assert rgb.shape[:2] == expected_pixels(avatar_size(len(frames)))
    assert_not_blank(rgb)
    side = plot_avatar(
        motion, tmp_path / "b.png", frames=frames, edited=edited, layout="side_by_side", dpi=DPI
    )
    assert read_png(side).shape[:2] == expected_pixels(avatar_size(len(frames), rows=2))
    with pytest.raises(ValueError, match="key frames"):
        plot_avatar(motion, tmp_path / "c.png", frames=[500])


# ----------------------------------------------------------------------------------- CLI
@pytest.fixture()
def capture_file(tmp_path, motion):
    io = pytest.importorskip("motionsphere.io")
    path = tmp_path / "knee.npz"
    io.write(motion, path)
    return path


def test_cli_plot_end_to_end(tmp_path, capture_file, capsys):
    from motionsphere.cli import main

    out = tmp_path / "fig.png"
    rc = main(["plot", str(capture_file), "--segment", "b7", "--edited", "--keyframes",
               "0,45,89", "--dpi", str(DPI), "-o", str(out)])  # fmt: skip
    assert rc == 0
    assert capsys.readouterr().out.strip() == str(out)
    rgb = read_png(out)
    assert rgb.shape[:2] == expected_pixels(sp.figure_size(2))
    assert shaded_like(rgb, sp.KCA_COLOR) > 0.01  # default constraints are drawn

    av = tmp_path / "avatar.png"
    rc = main(["plot", str(capture_file), "--avatar", "--compare", str(capture_file),
               "--frames", "0:90", "--dpi", str(DPI), "-o", str(av)])  # fmt: skip
    assert rc == 0
    assert read_png(av).shape[:2] == expected_pixels(avatar_size(6))


@pytest.mark.parametrize(
    "args, message",
    [
        (["--segment", "b77"], "unknown segment"),
        (["--segment", "b7", "--frames", "50:10"], "--frames"),
        (["--segment", "b7", "--frames", "x"], "--frames"),
        (["--segment", "b7", "--frames", "0:1000"], "--frames"),
        (["--segment", "b7", "--keyframes", "1,a"], "--keyframes"),
        (["--segment", "b7", "--keyframes", "1,500"], "key frame 500"),
        (["--segment", "b7", "--edited", "--alpha", "2"], "--alpha"),
        ([], "--segment"),
    ],
)
def test_cli_bad_arguments_exit_2(tmp_path, capture_file, capsys, args, message):
    from motionsphere.cli import main

    out = tmp_path / "fig.png"
    rc = main(["plot", str(capture_file), *args, "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert message in err and len(err.strip().splitlines()) == 1
    assert "Traceback" not in err
    assert not out.exists()


def test_cli_bad_output_and_input(tmp_path, capture_file, capsys):
    from motionsphere.cli import main

    assert main(["plot", str(capture_file), "--segment", "b7", "-o", str(tmp_path / "f.gif")]) == 2
    assert ".gif" in capsys.readouterr().err
    missing = tmp_path / "nope.npz"
    assert main(["plot", str(missing), "--segment", "b7", "-o", str(tmp_path / "f.png")]) == 2
    err = capsys.readouterr().err
    assert "nope.npz" in err and len(err.strip().splitlines()) == 1
    no_dir = tmp_path / "no" / "f.png"
    assert main(["plot", str(capture_file), "--segment", "b7", "-o", str(no_dir)]) == 2
    assert "does not exist" in capsys.readouterr().err
