"""Static figures: Motion-sphere PNG/SVG/PDF, SHMD vs EHMD, avatar, ``motionsphere plot``.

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
from motionsphere.viz import figures  # noqa: E402
from motionsphere.viz import sphere_plot as sp  # noqa: E402
from motionsphere.viz import sphere_plot_geometry as spg  # noqa: E402
from motionsphere.viz import sphere_plot_marks as spm  # noqa: E402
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
    ok = (s >= 1.0 - spm.SHADE - 0.03) & (s <= 1.0 + 0.01)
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
        assert spg.choose_view(pts, -1.0) == side
    # a segment that never moves: the default side, not a crash
    assert spg.choose_view(np.tile([0.0, 0.0, -1.0], (5, 1))) == "front"


def test_hidden_half_is_split_off():
    # a meridian from the front (+x) over the south pole to the back (−x), camera at the front
    lat = np.deg2rad(np.linspace(0.0, -180.0, 181))
    line = np.stack([np.cos(lat), np.zeros_like(lat), np.sin(lat)], axis=1)
    v = np.array([1.0, 0.0, 0.0])
    visible, hidden = spg.split_polyline(line, v)
    assert len(visible) == 1 and len(hidden) == 1
    assert np.all(visible[0][1:-1] @ v > 0) and np.all(hidden[0][1:-1] @ v < 0)
    # NaN (missing frames) breaks the line instead of bridging it
    line[50] = np.nan
    visible, _ = spg.split_polyline(line, v)
    assert len(visible) == 2


def test_plot_sphere_needs_3d_axes(motion):
    fig = figures.new_figure(4, 4)
    with pytest.raises(ValueError, match="3-D axes"):
        sp.plot_sphere(fig.add_subplot(), motion.local(), motion.skeleton, "b7")


def test_plot_sphere_returns_view_and_twist_scale(motion):
    fig = figures.new_figure(5, 5)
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
    assert shaded_like(rgb, spm.KCA_COLOR) < 1e-3  # no constraints → no KCA
    assert [p.name for p in tmp_path.iterdir()] == ["s.png"]  # no temp file left


def test_kca_shading_present_with_constraints(tmp_path, motion, constraints):
    out = sp.plot_sphere_figure(
        motion, None, "b7", tmp_path / "k.png", constraints=constraints, dpi=DPI
    )
    rgb = read_png(out)
    assert rgb.shape[:2] == expected_pixels(sp.figure_size(1))
    assert shaded_like(rgb, spm.KCA_COLOR) > 0.01, "no KCA-coloured pixels"
    assert shaded_like(rgb, spm.KUA_COLOR) > 0.05, "no KUA-coloured pixels"
    # the hip's KCA (a ball joint's ROM) is much larger than the knee's hinge band
    hip = read_png(sp.plot_sphere_figure(
        motion, None, "b6", tmp_path / "h.png", constraints=constraints, dpi=DPI, view="front"
    ))  # fmt: skip
    assert shaded_like(hip, spm.KCA_COLOR) > 3 * shaded_like(rgb, spm.KCA_COLOR)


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
    assert shaded_like(left, spm.KCA_COLOR) > 0.01 and shaded_like(right, spm.KCA_COLOR) > 0.01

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
    assert shaded_like(rgb, spm.KCA_COLOR) > 0.01  # default constraints are drawn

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


# ------------------------------------------- the figures as a reader sees them (artist API)
def drawn_figure(motion, segment="right_lower_leg", **kw):
    fig = sp.motion_sphere_figure(motion, None, segment, **kw)
    fig.canvas.draw()
    return fig, fig.canvas.get_renderer()


def labelled(ax, label):
    """The artists of ``ax`` with this label that hold data."""
    out = []
    for art in [*ax.collections, *ax.lines]:
        if art.get_label() != label:
            continue
        if hasattr(art, "get_segments"):
            has = len(getattr(art, "_segments3d", [])) > 0
        elif hasattr(art, "get_offsets"):
            has = len(art.get_offsets()) > 0
        else:
            has = len(art.get_xdata()) > 0
        if has:
            out.append(art)
    return out


def to_display(ax, pts):
    """Map points (N, 3) of a sphere axes → display pixels (N, 2), as matplotlib projects them."""
    from mpl_toolkits.mplot3d import proj3d

    x, y, _ = proj3d.proj_transform(*np.asarray(pts).T, ax.get_proj())
    return ax.transData.transform(np.c_[x, y])


def text_box(ax, text, renderer):
    """Display box of a text on a 3-D axes.  ``Text3D`` projects its position only while it
    draws (its 2-D position is the 3-D one otherwise), so project it the same way here."""
    from matplotlib import cbook
    from mpl_toolkits.mplot3d import proj3d

    x, y, _ = proj3d.proj_transform(text._x, text._y, text._z, ax.get_proj())
    with cbook._setattr_cm(text, _x=x, _y=y):
        return text.get_window_extent(renderer)


def marker_boxes(ax, renderer):
    """Display boxes (x0, y0, x1, y1) of the attention-pose, first- and last-frame markers."""
    boxes = {}
    for name in ("attention pose", "first frame", "last frame"):
        (col,) = labelled(ax, name)
        (x, y), = ax.transData.transform(col.get_offsets())
        r = np.sqrt(col.get_sizes()[0]) / 2 * renderer.points_to_pixels(1.0)
        boxes[name] = (x - r, y - r, x + r, y + r)
    return boxes


def overlaps(a, b):
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def test_sphere_legend_entries_each_have_an_artist_styled_alike(motion, edited, constraints):
    from matplotlib.colors import to_rgb, to_rgba

    fig, _ = drawn_figure(motion, edited=edited, constraints=constraints)
    (legend,) = fig.legends
    texts = [t.get_text() for t in legend.get_texts()]
    key = {f"swing trajectory ({spm.TRAJECTORY_COLOR_NAME})": "swing trajectory",
           "trajectory behind the sphere": "hidden side", "KCA": "KCA/KUA",
           "KUA": "KCA/KUA"}  # fmt: skip
    for text, handle in zip(texts, legend.legend_handles, strict=True):
        artists = [a for ax in fig.axes[:2] for a in labelled(ax, key.get(text, text))]
        assert artists, f"legend entry {text!r} has nothing drawn"
        art = artists[0]
        if text.startswith("swing trajectory"):
            drawn = art.get_color()[0]
            assert np.allclose(to_rgba(handle.get_color(), handle.get_alpha()), drawn)
            assert handle.get_linewidth() == pytest.approx(art.get_linewidth()[0])
            # the colour the label names is the colour drawn
            assert np.allclose(to_rgb(spm.TRAJECTORY_COLOR_NAME), drawn[:3], atol=0.1)
        elif text in ("attention pose", "first frame", "last frame"):
            assert handle.get_markersize() == pytest.approx(np.sqrt(art.get_sizes()[0]))
            face = art.get_facecolor()
            assert np.allclose(to_rgba(handle.get_markerfacecolor()), face[0] if len(face) else 0)
    # the knee seen from behind: nothing is on the far side, so there is no entry for it
    assert "trajectory behind the sphere" not in texts
    assert not any(labelled(ax, "hidden side") for ax in fig.axes[:2])


def test_sphere_hidden_side_entry_when_something_is_behind(motion):
    # the knee flexes backwards: seen from the front, its trajectory is behind the sphere
    fig, _ = drawn_figure(motion, view="front")
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "trajectory behind the sphere" in texts
    assert labelled(fig.axes[0], "hidden side")


def grid_label_texts(ax):
    return [t for t in ax.texts if t.get_text().rstrip().endswith("°")]


@pytest.mark.parametrize(
    "segment, view",
    [("right_lower_leg", "back"), ("right_lower_leg", "front"), ("right_lower_leg", "left"),
     ("right_lower_leg", "right"), ("chest", "back")],
)  # fmt: skip
def test_sphere_grid_labelled_every_30_degrees(motion, constraints, segment, view):
    fig, _ = drawn_figure(motion, segment, constraints=constraints, view=view)
    ax = fig.axes[0]
    labels = {t.get_text().split("\n")[-1].replace("\u2212", "-") for t in grid_label_texts(ax)}
    azim = spg.SIDES[view]
    # every meridian on the camera's half (|λ − azimuth| ≤ 90°), every 30°
    lons = {int((azim + d + 180) % 360 - 180) for d in range(-90, 91, 30)}
    want = {f"{180 if lon == -180 else lon}°" for lon in lons}
    # parallels every 30° from the pole the camera sees (a limb's south, the chest's north) to
    # 30° beyond the equator (the 60° one there is a sliver along the rim, among the meridians')
    south = sk_rest_is_south(motion.skeleton, segment)
    want |= {f"{lat if south else -lat}°" for lat in (-60, -30, 0, 30)}
    assert labels == want
    # the four sides of the parent are named on the meridians facing the camera
    named = {t.get_text().split("\n")[0] for t in grid_label_texts(ax) if "\n" in t.get_text()}
    facing = {name for lon, name in ((0, "Front"), (90, "Left"), (180, "Back"), (-90, "Right"))
              if np.cos(np.deg2rad(lon - azim)) > -1e-9}  # fmt: skip
    assert named == facing


def sk_rest_is_south(sk, segment):
    return float(sk.sphere_basis(segment)[2] @ sk.rest_direction(segment)) < 0.0


@pytest.mark.parametrize("edited_panel", [False, True])
def test_sphere_labels_cover_no_band_marker_or_other_label(
    motion, edited, constraints, edited_panel
):
    fig, renderer = drawn_figure(
        motion, constraints=constraints, edited=edited if edited_panel else None
    )
    sk = motion.skeleton
    basis = sk.sphere_basis("right_lower_leg")
    region = constraints["right_lower_leg"].region
    v = spg.view_vector("back", -1.0)
    band = spg.region_samples(region, basis, step_deg=1.0)
    band = band[band @ v > 0.0]
    assert len(band) > 100
    for ax in fig.axes[: 2 if edited_panel else 1]:
        texts = [t for t in ax.texts if t.get_text()]
        assert len(texts) >= 12  # 7 meridians, 4 parallels, the attention pose
        boxes = [text_box(ax, t, renderer) for t in texts]
        band_px = to_display(ax, band)
        markers = marker_boxes(ax, renderer)
        title = ax.title.get_window_extent(renderer)
        for text, box in zip(texts, boxes, strict=True):
            inside = ((band_px[:, 0] > box.x0) & (band_px[:, 0] < box.x1)
                      & (band_px[:, 1] > box.y0) & (band_px[:, 1] < box.y1))  # fmt: skip
            assert not inside.any(), f"{text.get_text()!r} covers the KCA band"
            b = (box.x0, box.y0, box.x1, box.y1)
            for name, m in markers.items():
                assert not overlaps(b, m), f"{text.get_text()!r} covers the {name} marker"
            assert not overlaps(b, (title.x0, title.y0, title.x1, title.y1)), text.get_text()
        for i in range(len(boxes)):
            for j in range(i):
                a, b = boxes[i], boxes[j]
                assert not overlaps((a.x0, a.y0, a.x1, a.y1), (b.x0, b.y0, b.x1, b.y1)), (
                    texts[i].get_text(), texts[j].get_text())  # fmt: skip


def test_sphere_markers_that_coincide_all_show(motion):
    # out and back: the first and the last frame are both the attention pose
    local = motion.local()
    there_and_back = Motion.from_local(np.concatenate([local, local[::-1]]), motion.skeleton)
    fig, renderer = drawn_figure(there_and_back)
    ax = fig.axes[0]
    cols = {name: labelled(ax, name)[0] for name in ("attention pose", "last frame", "first frame")}
    centres = np.array([ax.transData.transform(c.get_offsets())[0] for c in cols.values()])
    assert np.ptp(centres, axis=0).max() < 1.0  # one point on the screen
    stack = list(cols.values())  # bottom to top
    z = [c.get_zorder() for c in stack]
    size = [c.get_sizes()[0] for c in stack]
    assert z == sorted(z) and len(set(z)) == 3
    assert size == sorted(size, reverse=True) and len(set(size)) == 3  # each smaller on top
    # the middle one is hollow: the star under it shows through, the triangle sits inside
    face = cols["last frame"].get_facecolor()
    assert len(face) == 0 or np.all(face[:, 3] == 0.0)
    assert cols["last frame"].get_linewidth()[0] >= 1.0
    # and the pixels say so: the star's white, the square's outline, the triangle's green
    rgb = np.asarray(renderer.buffer_rgba())[..., :3] / 255.0
    x, y = centres[0]
    r = int(np.ceil(np.sqrt(size[0]) / 2 * renderer.points_to_pixels(1.0)))
    h = rgb.shape[0]
    patch = rgb[int(h - y) - r : int(h - y) + r + 1, int(x) - r : int(x) + r + 1]
    from matplotlib.colors import to_rgb

    green = np.all(np.abs(patch - to_rgb(spm.FIRST_COLOR)) < 0.08, axis=-1)
    white = np.all(patch > 0.95, axis=-1)
    dark = np.all(patch < 0.15, axis=-1)
    assert green.sum() > 3 and white.sum() > 3 and dark.sum() > 3


# -------------------------------------------------------------------------- Fig. 9 artists
def walk_then_turn_right(sk, n=600, fps=60.0):
    """A pelvis path: 1 s standing, 4 m straight ahead of the rest pose, then a curve to the
    subject's right.  Ahead and right are read off the skeleton (hips and rest heading)."""
    from motionsphere.kinematics import forward_kinematics

    rest = np.stack([sk.rest[i] for i in range(len(sk))])[None]
    joints, _ = forward_kinematics(rest, sk)
    right = joints[0, sk.index("right_upper_leg")] - joints[0, sk.index("left_upper_leg")]
    right = right * [1.0, 0.0, 1.0]
    right /= np.linalg.norm(right)
    ahead = np.cross([0.0, 1.0, 0.0], right)  # Y up: up × right = forward
    s = np.clip((np.arange(n) / fps - 1.0) * 1.2, 0.0, None)  # metres along the path
    straight = np.minimum(s, 4.0)
    bend = np.clip(s - 4.0, 0.0, None)
    radius = 3.0
    a = bend / radius
    pos = (straight + radius * np.sin(a))[:, None] * ahead
    pos = pos + (radius * (1.0 - np.cos(a)))[:, None] * right
    return pos + [0.5, 0.95, -2.0], ahead, right


def test_fig9_truth_on_top_dashed_and_legend_outside():
    from motionsphere.viz.trajectory import pelvis_trajectory_figure

    truth, _, _ = walk_then_turn_right(totalcapture_skeleton())
    rng = np.random.default_rng(1)
    shmd = truth + np.cumsum(rng.normal(scale=0.002, size=truth.shape), axis=0)
    ehmd = shmd.copy()  # an edit that leaves the path as it was: both must still show
    fig = pelvis_trajectory_figure(truth, {"SHMD": shmd, "EHMD": ehmd}, fps=60.0)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    ax_path, ax_err = fig.axes
    lines = {ln.get_label(): ln for ln in ax_path.get_lines()}
    gt = lines["ground truth"]
    estimates = [ln for k, ln in lines.items() if k.startswith(("SHMD", "EHMD"))]
    assert len(estimates) == 2
    # drawn last and on top, thin and dashed
    assert gt.get_zorder() > max(ln.get_zorder() for ln in estimates)
    assert gt.get_linestyle() == "--"  # a dash pattern, not a solid line
    assert gt.get_linewidth() < min(ln.get_linewidth() for ln in estimates)
    # coinciding estimates: the one drawn later is narrower, so the earlier shows at its sides
    shmd_line, ehmd_line = estimates
    assert ehmd_line.get_zorder() > shmd_line.get_zorder()
    assert ehmd_line.get_linewidth() < shmd_line.get_linewidth()
    # one legend, outside both panels, naming every line drawn (and only those)
    assert ax_path.get_legend() is None and ax_err.get_legend() is None
    (legend,) = fig.legends
    lb = legend.get_window_extent(renderer)
    for ax in (ax_path, ax_err):
        ab = ax.get_window_extent(renderer)
        assert not overlaps((lb.x0, lb.y0, lb.x1, lb.y1), (ab.x0, ab.y0, ab.x1, ab.y1))
    texts = [t.get_text() for t in legend.get_texts()]
    assert set(texts) == set(lines)
    assert texts[0] == "ground truth"
    for text in texts:
        assert len(lines[text].get_xdata()) > 0
    assert any("drift mean" in t and "cm" in t for t in texts if t.startswith("SHMD"))


def test_fig9_is_drawn_in_the_initial_heading_frame():
    from motionsphere.viz.trajectory import ground_plane_frame, pelvis_trajectory_figure

    truth, ahead, right = walk_then_turn_right(totalcapture_skeleton())
    origin, axes, heading = ground_plane_frame(truth)
    assert heading
    np.testing.assert_allclose(axes, [right, ahead], atol=1e-9)
    fig = pelvis_trajectory_figure(truth, {"SHMD": truth.copy()}, fps=60.0)
    ax_path = fig.axes[0]
    assert not ax_path.xaxis_inverted() and not ax_path.yaxis_inverted()
    assert "right" in ax_path.get_xlabel() and "heading" in ax_path.get_ylabel()
    gt = next(ln for ln in ax_path.get_lines() if ln.get_label() == "ground truth")
    x, y = np.asarray(gt.get_xdata()), np.asarray(gt.get_ydata())
    assert x[0] == pytest.approx(0.0) and y[0] == pytest.approx(0.0)  # starts at the origin
    first = y < 3.9  # the straight part runs up the page
    np.testing.assert_allclose(x[first], 0.0, atol=1e-9)
    assert np.all(np.diff(y[first]) >= -1e-12) and y.max() > 4.0
    assert x[-1] > 1.0  # the subject turned to their right: the path goes right on the page

    # standing still has no heading: world axes, said plainly
    still = np.tile(truth[:1], (120, 1))
    _, axes, heading = ground_plane_frame(still)
    assert not heading
    fig = pelvis_trajectory_figure(still, {"SHMD": still + [0.01, 0.0, 0.0]}, fps=60.0)
    assert fig.axes[0].get_xlabel().startswith("world x")
    assert not fig.axes[0].xaxis_inverted()
