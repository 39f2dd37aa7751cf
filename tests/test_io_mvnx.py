"""Xsens MVNX: the reader finds the file's segment frames from its own tpose frame.

No MVNX file can be shipped, so the files are written here from MVNX's structure, with
segment frames that are *not* MVN's usual ones (random per segment) and a T-pose heading
that is not zero: only a reader that uses the tpose frame recovers the motion.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from builders import random_local_motion
from motionsphere import io
from motionsphere import quaternion as qt
from motionsphere.errors import InputError
from motionsphere.io import mvnx
from motionsphere.io.xsens_mt import ZUP_TO_YUP
from motionsphere.skeleton import WORLD_LEFT, WORLD_UP

NS = "http://www.xsens.com/mvn/mvnx"


def mvnx_text(motion, *, seed=0, heading_deg=37.0, fps=240, namespace=True, tpose=True,
              nan_frame=None) -> tuple[str, dict]:
    """MVNX of ``motion`` with random MVN segment frames; returns (text, the frames used)."""
    sk = motion.skeleton
    rng = np.random.default_rng(seed)
    n = len(mvnx.MVN_SEGMENTS)
    frames_c = {lab: Rotation.random(random_state=rng.integers(1 << 30)).as_quat(
        scalar_first=True) for lab in mvnx.MVN_SEGMENTS}  # C_s: ours → MVN's segment frame
    w_inv = qt.conjugate(ZUP_TO_YUP)
    h = qt.from_axis_angle(WORLD_UP, np.deg2rad(heading_deg))
    tp = mvnx.t_pose(sk)
    seg_of = {lab: mvnx.MVN_TO_SEGMENT.get(lab) for lab in mvnx.MVN_SEGMENTS}

    def orientation_row(orient_of):
        cells = []
        for lab in mvnx.MVN_SEGMENTS:
            seg = seg_of[lab]
            q = orient_of(seg) if seg is not None else qt.IDENTITY
            q = qt.multiply(w_inv, qt.multiply(q, frames_c[lab]))  # R_mvn = W⁻¹ R C
            cells += [f"{x:.17g}" for x in q]
        return " ".join(cells)

    hips = {"RightUpperLeg": -0.09, "LeftUpperLeg": 0.09}
    tpos = []
    for lab in mvnx.MVN_SEGMENTS:
        p = np.array([0.3, 0.95, -0.2]) + hips.get(lab, 0.0) * qt.rotate(h, WORLD_LEFT)
        tpos += [f"{x:.9f}" for x in qt.rotate(w_inv, p)]
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           f'<mvnx version="4"{f" xmlns={chr(34)}{NS}{chr(34)}" if namespace else ""}>',
           f'<subject label="test" frameRate="{fps}" segmentCount="{n}">', "<segments>"]
    for k, lab in enumerate(mvnx.MVN_SEGMENTS):
        out.append(f'<segment label="{lab}" id="{k + 1}"><points><point label="p{lab}">'
                   "<pos_b>0 0 0</pos_b></point></points></segment>")
    out += ["</segments>", '<sensors><sensor label="Pelvis"/></sensors>', "<frames>"]
    ident = " ".join(["1 0 0 0"] * n)
    out.append(f'<frame time="0" index="" type="identity"><orientation>{ident}</orientation>'
               f"<position>{' '.join(['0 0 0'] * n)}</position></frame>")
    if tpose:
        t_row = orientation_row(lambda seg: qt.multiply(h, tp[sk.index(seg)]))
        out.append(f'<frame time="0" index="" type="tpose"><orientation>{t_row}</orientation>'
                   f"<position>{' '.join(tpos)}</position></frame>")
        out.append(f'<frame time="0" index="" type="tpose-isb"><orientation>{ident}'
                   f"</orientation><position>{' '.join(tpos)}</position></frame>")
    for t in range(motion.n_frames):
        row = orientation_row(lambda seg, t=t: motion.orientations[t, sk.index(seg)])
        if t == nan_frame:
            cells = row.split()
            k = mvnx.MVN_SEGMENTS.index("RightLowerLeg")
            cells[4 * k:4 * k + 4] = ["nan"] * 4
            row = " ".join(cells)
        pos = " ".join(f"{x:.9f}" for x in np.tile(qt.rotate(w_inv, [t * 0.01, 0.9, 0.0]), n))
        out.append(f'<frame time="{t}" index="{t}" tc="" ms="{t}" type="normal">'
                   f"<orientation>{row}</orientation><position>{pos}</position>"
                   f"<velocity>{' '.join(['0 0 0'] * n)}</velocity></frame>")
    out += ["</frames>", "</subject>", "</mvnx>"]
    return "\n".join(out) + "\n", frames_c


@pytest.fixture
def motion():
    return random_local_motion(30, seed=11)


def same_rotation(a, b, tol=1e-9):
    return np.all(np.abs(np.abs(np.sum(a * b, axis=-1)) - 1.0) < tol)


@pytest.mark.parametrize("namespace", [True, False])
def test_reader_recovers_the_motion_through_the_tpose_frame(tmp_path, motion, namespace):
    text, frames_c = mvnx_text(motion, namespace=namespace)
    # the test's segment frames are far from MVN's identity T-pose frames
    assert min(qt.angle(q) for q in frames_c.values()) > np.deg2rad(5)
    path = tmp_path / "walk.mvnx"
    path.write_text(text)
    m = io.read(path)
    assert m.fps == 240.0 and m.n_frames == motion.n_frames
    assert m.skeleton.names == motion.skeleton.names
    assert same_rotation(m.orientations, motion.orientations)
    assert np.allclose(m.root_positions[:, 0], np.arange(30) * 0.01)
    assert np.allclose(m.root_positions[:, 1], 0.9)  # Z up in the file → Y up here
    assert m.meta["mvnx"]["heading_deg"] == pytest.approx(37.0)


def test_ignoring_the_tpose_frame_would_not_recover_the_motion(tmp_path, motion):
    """The same motion with other segment frames is a different file: the reader's result is
    the same only because it uses the tpose frame."""
    a, _ = mvnx_text(motion, seed=1)
    b, _ = mvnx_text(motion, seed=2, heading_deg=-80.0)
    (tmp_path / "a.mvnx").write_text(a)
    (tmp_path / "b.mvnx").write_text(b)
    ma, mb = io.read(tmp_path / "a.mvnx"), io.read(tmp_path / "b.mvnx")
    assert same_rotation(ma.orientations, mb.orientations)
    raw_a = np.array([float(x) for x in a.split('type="normal"><orientation>')[1].split("<")[0]
                      .split()[:4]])
    raw_b = np.array([float(x) for x in b.split('type="normal"><orientation>')[1].split("<")[0]
                      .split()[:4]])
    assert not np.allclose(np.abs(raw_a @ raw_b), 1.0)


def test_t_pose_raises_the_arms_sideways(skeleton):
    tp = mvnx.t_pose(skeleton)
    for arm, side in (("right_upper_arm", -1), ("left_upper_arm", 1),
                      ("right_lower_arm", -1), ("left_lower_arm", 1)):
        i = skeleton.index(arm)
        d = qt.rotate(tp[i], skeleton.bone_axes[i])
        assert np.allclose(d, side * WORLD_LEFT, atol=1e-12)
    legs = skeleton.index("right_lower_leg")
    assert np.allclose(tp[legs], skeleton.rest[legs])


def test_missing_samples_pass_through(tmp_path, motion):
    text, _ = mvnx_text(motion, nan_frame=4)
    path = tmp_path / "m.mvnx"
    path.write_text(text)
    m = io.read(path)
    j = m.skeleton.index("right_lower_leg")
    assert m.missing[:, j].tolist() == [t == 4 for t in range(30)]
    assert m.missing.sum() == 1


def test_lower_body_mvnx_gives_a_subset(tmp_path, motion):
    text, _ = mvnx_text(motion)
    path = tmp_path / "m.mvnx"
    path.write_text(text)
    sk = motion.skeleton.subset(["pelvis", "chest", "right_upper_leg", "right_lower_leg",
                                 "left_upper_leg", "left_lower_leg"])
    m = io.read(path, skeleton=sk)
    assert m.skeleton.names == sk.names


@pytest.mark.parametrize("edit,pattern,field,line", [
    (lambda t: t.replace('frameRate="240"', 'frameRate="fast"'), "frameRate", "subject.frameRate",
     None),
    (lambda t: t.replace('type="tpose"', 'type="other"'), "tpose", "frames", None),
    (lambda t: t.replace("</frames>", "</frame>"), "not well-formed", None, "any"),
    (lambda t: t.replace('type="normal"><orientation>', 'type="normal"><orientation>1 ', 1),
     "frame 0: 93 values, expected 92", "orientation", None),
    (lambda t: t.replace('type="normal"><orientation>', 'type="normal"><orientation>x ', 1),
     "non-numeric value 'x'", "orientation", None),
])
def test_bad_mvnx_names_the_field(tmp_path, motion, edit, pattern, field, line):
    text, _ = mvnx_text(motion)
    path = tmp_path / "bad.mvnx"
    path.write_text(edit(text))
    with pytest.raises(InputError, match=pattern) as e:
        io.read(path)
    assert e.value.field == field
    if line == "any":
        assert e.value.line is not None
    assert str(path) in str(e.value)


def test_mvnx_is_read_only(tmp_path, motion):
    with pytest.raises(InputError, match="read, not written"):
        io.write(motion, tmp_path / "x.mvnx")
    assert not Path(tmp_path / "x.mvnx").exists()
