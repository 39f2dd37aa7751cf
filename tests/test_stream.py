"""Real-time stream: the per-frame editor equals the batch edit; UDP in/out over loopback.

Every socket is on 127.0.0.1 with an ephemeral port; every loop is bounded in count and time.
"""

from __future__ import annotations

import json
import math
import os
import select
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motionsphere import Motion, totalcapture_skeleton
from motionsphere import quaternion as qt
from motionsphere import stream_protocol as proto
from motionsphere.edit import edit_orientations
from motionsphere.motion import local_to_global
from motionsphere.stream import (
    LivePositionEstimator,
    StreamEditor,
    StreamServer,
    bone_from_raw,
    raw_from_bone,
    replay_messages,
)

SKEL = totalcapture_skeleton()
IMUS = ("Head", "Sternum", "Pelvis", "L_UpArm", "R_UpArm", "L_LowArm", "R_LowArm", "L_UpLeg",
        "R_UpLeg", "L_LowLeg", "R_LowLeg", "L_Foot", "R_Foot")


# ------------------------------------------------------------------------ captures
def admissible_plus_noise(n: int, seed: int, noise: float = 0.12) -> np.ndarray:
    """(n, S, 4) global orientations: hinged knees/elbows, free ball joints, then IMU noise."""
    rng = np.random.default_rng(seed)
    s = len(SKEL)
    local = np.empty((n, s, 4))
    for i, seg in enumerate(SKEL.segments):
        if seg.parent is None:
            local[:, i] = qt.multiply(qt.exp(rng.normal(scale=0.3, size=(n, 3))), seg.rest)
        elif seg.is_hinge:
            _d0, h, _n = SKEL.hinge_frame(seg.name)
            phi = rng.uniform(0.0, np.deg2rad(130.0), n)
            tau = rng.uniform(*seg.twist_range, n) if seg.twist_range[1] > 0 else np.zeros(n)
            q = qt.multiply(qt.from_axis_angle(h, phi), SKEL.rest_relative(seg.name))
            local[:, i] = qt.multiply(q, qt.from_axis_angle(SKEL.bone_axes[i], tau))
        else:
            local[:, i] = qt.multiply(qt.exp(rng.normal(scale=0.35, size=(n, 3))),
                                      SKEL.rest_relative(seg.name))
    glob = local_to_global(local, SKEL.parents)
    return qt.normalize(qt.multiply(glob, qt.exp(rng.normal(scale=noise, size=(n, s, 3)))))


def random_calibration(seed: int) -> dict[str, dict[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return {k: {imu: qt.normalize(rng.normal(size=4)) for imu in IMUS} for k in ("ref", "bone")}


def push_all(editor: StreamEditor, orientations: np.ndarray) -> np.ndarray:
    return np.array([editor.push(i, i / 60.0, orientations[i]).orientations
                     for i in range(len(orientations))])


def assert_same(a: np.ndarray, b: np.ndarray, tol: float) -> None:
    assert a.shape == b.shape
    assert np.array_equal(np.isnan(a), np.isnan(b))
    assert np.nanmax(np.abs(a - b), initial=0.0) <= tol


# --------------------------------------------------- the scalar kernel = the batch edit
@st.composite
def frames(draw):
    n = draw(st.integers(1, 40))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    kind = draw(st.sampled_from(["admissible", "wild", "uniform", "straight"]))
    if kind == "admissible":
        q = admissible_plus_noise(n, seed, noise=draw(st.floats(0.0, 0.6)))
    elif kind == "uniform":  # any orientation at all, including hyperextension
        q = qt.normalize(rng.normal(size=(n, len(SKEL), 4)))
    elif kind == "straight":  # near full extension, where the fade acts
        q = admissible_plus_noise(n, seed, noise=0.0)
        q[:] = np.broadcast_to(SKEL.rest, q.shape)
        q = qt.multiply(q, qt.exp(rng.normal(scale=draw(st.floats(0.0, 0.5)), size=q.shape[:2]
                                             + (3,))))
    else:
        q = qt.normalize(admissible_plus_noise(n, seed, noise=1.5))
    # sign flips and missing samples (non-unit input: see the test below)
    q = qt.normalize(q) * rng.choice([-1.0, 1.0], size=q.shape[:2] + (1,))
    missing = rng.random(q.shape[:2]) < draw(st.sampled_from([0.0, 0.05, 0.3]))
    q[missing] = np.nan
    alpha = draw(st.sampled_from([1.0, 0.0, 0.5, draw(st.floats(0.0, 1.0))]))
    return q, alpha


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(frames())
def test_stream_editor_equals_batch_edit(case):
    """Thousands of random frames: per-frame scalar path == edit_orientations to 1e-12."""
    q, alpha = case
    batch, _report = edit_orientations(q, SKEL, alpha=alpha)
    streamed = push_all(StreamEditor(SKEL, alpha=alpha, positions=False), q)
    assert_same(streamed, batch, 1e-12)
    # segments outside the edited pairs pass bit-identically (as in the batch)
    for name in ("pelvis", "chest", "head", "left_foot", "right_foot"):
        i = SKEL.index(name)
        assert np.array_equal(streamed[:, i], q[:, i], equal_nan=True)


def test_stream_editor_non_unit_input_gives_the_batch_rotations():
    """Non-unit quaternions: the same rotations as the batch (both normalize edited pairs;
    whether an untwisted parent keeps its input scale is not compared)."""
    rng = np.random.default_rng(3)
    q = admissible_plus_noise(500, seed=3, noise=0.5)
    q = q * rng.uniform(0.5, 2.0, size=q.shape[:2] + (1,))
    batch, _ = edit_orientations(q, SKEL)
    streamed = push_all(StreamEditor(SKEL, positions=False), q)
    assert_same(qt.normalize(streamed), qt.normalize(batch), 1e-12)


def test_stream_editor_reports_like_batch():
    q = admissible_plus_noise(300, seed=4, noise=0.5)
    _out, report = edit_orientations(q, SKEL)
    ed = StreamEditor(SKEL)
    for i in range(len(q)):
        ef = ed.push(i, 0.0, q[i])
        for child, pr in report.pairs.items():
            assert ef.parent_twist[child] == pytest.approx(pr.parent_twist[i], abs=1e-12)
            assert (child in ef.hyperextended) == bool(pr.hyperextended[i])


def test_reference_path_for_rom_clamp_and_infinite_input():
    q = admissible_plus_noise(50, seed=5, noise=0.6)
    batch, _ = edit_orientations(q, SKEL, clamp_rom=True)
    assert_same(push_all(StreamEditor(SKEL, clamp_rom=True, positions=False), q), batch, 1e-12)
    bad = q[:3].copy()
    bad[1, SKEL.index("right_upper_arm"), 0] = np.inf
    with np.errstate(invalid="ignore"):
        expected, _ = edit_orientations(bad, SKEL)
    assert_same(push_all(StreamEditor(SKEL, positions=False), bad), expected, 1e-12)


def test_calibration_raw_to_bone_matches_batch():
    bone = admissible_plus_noise(200, seed=6)
    calib = random_calibration(1)
    raw = raw_from_bone(bone, SKEL, calib)
    assert_same(bone_from_raw(raw, SKEL, calib), bone, 1e-12)
    ed = StreamEditor(SKEL, calibration=calib, positions=False)
    by_imu = []
    for i in range(len(raw)):
        sensors = dict(zip(IMUS, [raw[i, SKEL.index(_seg(imu))] for imu in IMUS], strict=True))
        by_imu.append(ed.push(i, i / 60, sensors).orientations)
    batch, _ = edit_orientations(bone_from_raw(raw, SKEL, calib), SKEL)
    assert_same(np.array(by_imu), batch, 1e-12)


def _seg(imu: str) -> str:
    from motionsphere.io.totalcapture import IMU_TO_SEGMENT

    return IMU_TO_SEGMENT[imu]


def test_missing_sensor_passes_as_missing_and_its_pair_is_not_edited():
    q = admissible_plus_noise(1, seed=8, noise=0.3)[0]
    sensors = {imu: q[SKEL.index(_seg(imu))] for imu in IMUS if imu != "L_LowLeg"}
    ef = StreamEditor(SKEL).push(0, 0.0, sensors)
    out = ef.orientations
    assert np.isnan(out[SKEL.index("left_lower_leg")]).all()
    assert np.array_equal(out[SKEL.index("left_upper_leg")], q[SKEL.index("left_upper_leg")])
    assert "left_lower_leg" in ef.missing and "left_lower_leg" not in ef.edited
    assert "right_lower_leg" in ef.edited
    # without a shank no position (as the batch estimator: NaN, never invented)
    assert ef.support == "none" and all(math.isnan(v) for v in ef.pelvis_position)
    assert all(math.isnan(v) for v in ef.feet["left"]["heel"])


# ------------------------------------------------------------------------ positions
def gait(n_steps: int = 4, fps: float = 60.0, step_frames: int = 40) -> np.ndarray:
    """A walk in place of the legs: each leg swings forward with its knee bent, alternately."""
    n = n_steps * step_frames
    t = np.arange(n)
    local = np.broadcast_to(Motion(SKEL.rest[None], skeleton=SKEL).local(), (n, len(SKEL), 4))
    local = local.copy()
    phase = (t % (2 * step_frames)) / step_frames  # 0..2: right swings in [0,1), left in [1,2)
    amplitude = 0.3
    for side, offset in (("right", 0.0), ("left", 1.0)):
        v = (phase - offset) % 2.0
        swing = v < 1.0
        # swing: the leg goes from behind (+A about x) to in front (−A), knee bent on the way;
        # stance: back again with the knee straight, carrying the body forward
        hip = np.where(swing, amplitude * np.cos(np.pi * v), -amplitude * np.cos(np.pi * (v - 1)))
        s = np.where(swing, np.sin(np.pi * v), 0.0)
        i_ul, i_ll = SKEL.index(f"{side}_upper_leg"), SKEL.index(f"{side}_lower_leg")
        # the subject's left (world +x at rest) in the pelvis frame, and the knee's hinge axis
        left = qt.rotate(qt.conjugate(SKEL.rest[SKEL.index("pelvis")]), np.array([1.0, 0, 0]))
        _d0, knee_axis, _n = SKEL.hinge_frame(f"{side}_lower_leg")
        local[:, i_ul] = qt.multiply(qt.from_axis_angle(left, hip), local[:, i_ul])
        local[:, i_ll] = qt.multiply(qt.from_axis_angle(knee_axis, 0.9 * s), local[:, i_ll])
    return local_to_global(local, SKEL.parents)


def test_live_positions_stand_still_on_the_ground():
    est = LivePositionEstimator(SKEL)
    rest = [tuple(q) for q in SKEL.rest.tolist()]
    first = est.step(rest)
    for _ in range(20):
        pelvis, feet, support = est.step(rest)
    assert pelvis == pytest.approx(first[0], abs=1e-12)
    assert support in ("left", "right")
    assert min(feet[support]["heel"][1], feet[support]["toe"][1]) == pytest.approx(0.0, abs=1e-12)
    # hip below the pelvis joint, thigh, shank, ankle above the sole (world heights at rest)
    hip_drop = -qt.rotate(SKEL.rest[0], np.array(SKEL["right_upper_leg"].offset))[1]
    foot = SKEL.index("right_foot")
    sole = -qt.rotate(SKEL.rest[foot], np.array(SKEL["right_foot"].contacts["heel"]))[1]
    expected = hip_drop + 0.43 + 0.42 + sole
    assert pelvis[1] == pytest.approx(expected, abs=1e-9)


def test_live_positions_walk_hands_over_and_holds_the_support_foot():
    q = gait()
    ed = StreamEditor(SKEL)
    frames_out = [ed.push(i, i / 60, q[i]) for i in range(len(q))]
    support = [f.support for f in frames_out]
    pelvis = np.array([f.pelvis_position for f in frames_out])
    changes = sum(a != b for a, b in zip(support, support[1:], strict=False))
    assert 2 <= changes <= 8  # hand-overs at the steps, no chatter
    assert pelvis[-1, 2] - pelvis[0, 2] > 0.3  # walks forward (+z)
    # the hand-over is seamless horizontally: no jump beyond the walking speed around it
    step = np.linalg.norm(np.diff(pelvis[:, [0, 2]], axis=0), axis=1)
    for k in (k for k in range(1, len(support) - 2) if support[k] != support[k + 1]):
        assert step[k] <= 1.2 * max(step[k - 1], step[k + 1]) + 1e-4
    assert np.max(np.abs(np.diff(pelvis[:, 1]))) < ed.estimator.hysteresis + 0.01
    # while one foot supports it stays on the ground, and the contact point it stands on
    # (heel, then toe) does not slide
    low = []
    for f in frames_out:
        pts = f.feet[f.support]
        name = min(pts, key=lambda c: pts[c][1])
        low.append((f.support, name, pts[name]))
    settle = int(ed.estimator.settle_frames)
    for k in range(len(low)):
        recent = any(low[j][:2] != low[j - 1][:2] for j in range(max(1, k - settle), k + 1))
        # on the ground, once a hand-over's height offset has faded (level_ground)
        assert abs(low[k][2][1]) < (0.05 if recent or k <= settle else 1e-9)
    runs, start = [], 0
    for k in range(1, len(low) + 1):
        if k == len(low) or low[k][:2] != low[start][:2]:
            runs.append(np.array([low[j][2] for j in range(start, k)]))
            start = k
    assert len(runs) >= 4
    for run in runs:
        assert np.ptp(run[:, [0, 2]], axis=0).max() < 0.005


def test_live_positions_equal_the_batch_estimator_on_a_clean_walk():
    """Where the batch estimator's look-ahead changes nothing, live == batch to rounding."""
    from motionsphere.kinematics import estimate_positions

    q = gait(6)[20:]  # start in mid-stance, so the first support is not a tie
    batch = estimate_positions(q, SKEL, 60.0)
    live = LivePositionEstimator(SKEL, 60.0)
    res = [live.step([tuple(r) for r in q[i].tolist()], i) for i in range(len(q))]
    support = np.array([{"right": 0, "left": 1, "none": -1}[r[2]] for r in res])
    assert np.array_equal(support, batch.support)
    assert batch.n_steps >= 4
    assert_same(np.array([r[0] for r in res]), batch.root, 1e-9)
    for side in ("left", "right"):
        for point in ("heel", "toe", "ankle"):
            assert_same(np.array([r[1][side][point] for r in res]),
                        batch.feet[f"{side}_{point}"], 1e-9)
    # with IMU-like noise they differ only by the batch's smoothing and averaging
    rng = np.random.default_rng(0)
    noisy = qt.normalize(qt.multiply(q, qt.exp(rng.normal(scale=0.01, size=q.shape[:2] + (3,)))))
    batch = estimate_positions(noisy, SKEL, 60.0)
    live.reset()
    res = [live.step([tuple(r) for r in noisy[i].tolist()], i) for i in range(len(q))]
    support = np.array([{"right": 0, "left": 1, "none": -1}[r[2]] for r in res])
    assert np.mean(support == batch.support) > 0.95
    assert np.max(np.linalg.norm(np.array([r[0] for r in res]) - batch.root, axis=1)) < 0.06


# ------------------------------------------------------------------------- protocol
def test_protocol_round_trips_and_rejections():
    q = admissible_plus_noise(1, seed=9)[0]
    sensors = {name: tuple(q[i]) for i, name in enumerate(SKEL.names)}
    f = proto.decode(proto.encode_input_json(7, 0.25, sensors))
    assert isinstance(f, proto.Frame) and f.frame == 7 and f.time == 0.25 and not f.binary
    assert f.sensors["pelvis"] == sensors["pelvis"]
    b = proto.encode_input_binary(8, 0.5, dict(enumerate(sensors.values())), float64=False)
    g = proto.decode(b)
    assert g.binary and not g.float64 and g.frame == 8
    assert np.allclose(g.sensors[0], sensors["pelvis"], atol=1e-7)
    cases = {
        b"{not json": "malformed",
        b"[1, 2]": "malformed",
        b'{"frame": -1, "time": 0, "sensors": {}}': "malformed",
        b'{"frame": true, "time": 0, "sensors": {}}': "malformed",
        b'{"frame": 1, "time": 0, "sensors": {"Pelvis": [1, 0, 0]}}': "malformed",
        b'{"frame": 1, "time": 0, "sensors": {"Pelvis": [1, 0, 0, "x"]}}': "malformed",
        b'{"frame": 1, "time": 0, "sensors": {"Pelvis": [1, 0, 0, Infinity]}}': "malformed",
        b"\xff\xfe": "malformed",
        b"[" * 100000: "malformed",
        b"MSP": "truncated",
        b[:-3]: "truncated",
        b[:10]: "truncated",
        b + b"\0": "malformed",
        b[:4] + b"\x09" + b[5:]: "unsupported_version",
    }
    for data, reason in cases.items():
        r = proto.decode(data)
        assert isinstance(r, proto.Rejected) and r.reason == reason, (data[:40], r)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300) | st.binary(max_size=200).map(lambda b: proto.MAGIC + b))
def test_protocol_never_raises_on_random_bytes(data):
    r = proto.decode(data)
    assert isinstance(r, (proto.Frame, proto.Rejected))


def test_binary_output_decodes_to_the_json_form():
    q = admissible_plus_noise(1, seed=10)[0]
    ed = StreamEditor(SKEL)
    ef = ed.push(3, 0.05, q)
    a = proto.decode_output(ed.encode(ef))
    b = proto.decode_output(ed.encode(ef, binary=True))
    assert a == b
    assert a["support"] in ("left", "right") and len(a["pelvis_position"]) == 3


# --------------------------------------------------------------------- loopback UDP
class Receiver:
    """A UDP socket on an ephemeral loopback port collecting output datagrams."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
        self.sock.bind(("127.0.0.1", 0))
        self.address = self.sock.getsockname()

    def collect(self, count: int, timeout: float = 10.0) -> list[dict]:
        out: list[dict] = []
        deadline = time.monotonic() + timeout
        while len(out) < count and time.monotonic() < deadline:
            ready, _, _ = select.select([self.sock], [], [], 0.2)
            if ready:
                out.append(proto.decode_output(self.sock.recv(1 << 16)))
        return out

    def close(self) -> None:
        self.sock.close()


def frames_of(messages: list[dict]) -> np.ndarray:
    return np.array([[m["segments"][n] if m["segments"][n] is not None else [np.nan] * 4
                      for n in SKEL.names] for m in messages], dtype=float)


@pytest.fixture
def server_thread():
    """A StreamServer on an ephemeral port in a thread, forwarding to a Receiver."""
    started = []

    def start(**kwargs):
        rx = Receiver()
        server = StreamServer(StreamEditor(SKEL, **kwargs.pop("editor", {})),
                              ("127.0.0.1", 0), rx.address, **kwargs)
        th = threading.Thread(target=server.serve, kwargs={"max_seconds": 30}, daemon=True)
        th.start()
        started.append((server, th, rx))
        return server, rx

    yield start
    for server, th, rx in started:
        server.stop()
        th.join(5)
        server.close()
        rx.close()


def test_server_thread_edits_every_frame_like_the_batch(server_thread):
    q = admissible_plus_noise(120, seed=11)
    server, rx = server_thread()
    motion = Motion(q, skeleton=SKEL)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for k, msg in enumerate(replay_messages(motion, binary=False)):
        tx.sendto(msg, server.address)
        if k % 20 == 19:
            time.sleep(0.005)
    got = rx.collect(len(q))
    tx.close()
    assert [m["frame"] for m in got] == list(range(len(q)))
    batch, _ = edit_orientations(q, SKEL)
    assert_same(frames_of(got), batch, 1e-9)
    assert server.stats.edited == len(q) and server.stats.forwarded == len(q)


def garbage_plan(q: np.ndarray, max_datagram: int) -> tuple[list[bytes], list[int], dict]:
    """Good frames interleaved with every kind of bad datagram, and the counts expected."""
    sensors = [{n: tuple(q[i, j]) for j, n in enumerate(SKEL.names)} for i in range(len(q))]
    good = [proto.encode_input_json(i, i / 60, s) for i, s in enumerate(sensors)]
    binary = proto.encode_input_binary(0, 0.0, dict(enumerate(sensors[0].values())))
    plan: list[bytes] = []
    expect = dict.fromkeys(proto.DROP_REASONS, 0)
    frames_out = []
    for i, msg in enumerate(good):
        plan.append(msg)
        frames_out.append(i)
        bad = [
            (b'{"frame": 3, "sensors": ', "malformed"),
            (os.urandom(40), "malformed"),
            (binary[: 20 + 5], "truncated"),
            (b" " * (max_datagram + 1), "oversized"),
            (msg, "duplicate"),
        ]
        if i >= 2:
            bad.append((good[i - 2], "out_of_order"))
        data, reason = bad[i % len(bad)]
        if data[:4] == proto.MAGIC[:4] and reason == "malformed":
            continue  # os.urandom produced the magic: skip this one
        plan.append(data)
        expect[reason] += 1
    return plan, frames_out, expect


def test_server_thread_drops_garbage_and_counts_by_reason(server_thread):
    q = admissible_plus_noise(60, seed=12)
    server, rx = server_thread(max_datagram=2048)
    plan, frames_out, expect = garbage_plan(q, 2048)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for data in plan:
        tx.sendto(data, server.address)
        time.sleep(0.0005)
    got = rx.collect(len(frames_out))
    time.sleep(0.2)
    tx.close()
    assert [m["frame"] for m in got] == frames_out
    batch, _ = edit_orientations(q, SKEL)
    assert_same(frames_of(got), batch, 1e-9)
    stats = server.stats
    assert stats.dropped == expect
    assert stats.received == len(plan)
    assert stats.edited == stats.forwarded == len(frames_out)
    assert stats.internal_errors == 0


# ------------------------------------------------------------ the CLI as subprocesses
def start_stream(*args: str) -> tuple[subprocess.Popen, tuple[str, int]]:
    proc = subprocess.Popen(
        # no fit-check warm-up: every frame is compared with the batch edit (tests of the
        # warm-up itself are in test_hinge_fit.py)
        [sys.executable, "-m", "motionsphere", "stream", "--listen", "127.0.0.1:0",
         "--warmup", "0", *args],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stderr], [], [], 0.5)
        if ready:
            line = proc.stderr.readline()
            if "listening on" in line:
                host, port = line.split("listening on ")[1].split(",")[0].strip().rsplit(":", 1)
                return proc, (host, int(port))
            if not line and proc.poll() is not None:
                break
    proc.kill()
    raise AssertionError("stream did not start")


def finish(proc: subprocess.Popen, timeout: float = 20) -> str:
    try:
        _out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    return err


def write_capture(path: Path, q: np.ndarray, calib=None) -> Path:
    from motionsphere import io

    meta = {} if calib is None else {"calibration": calib}
    io.write(Motion(q, fps=120.0, skeleton=SKEL, meta=meta), path)
    return path


@pytest.mark.parametrize("fmt", ["json", "binary"])
def test_replay_to_stream_subprocesses_equal_the_batch_edit(tmp_path, fmt):
    q = admissible_plus_noise(150, seed=13)
    q[40, SKEL.index("right_lower_arm")] = np.nan  # a missing sensor passes as missing
    capture = write_capture(tmp_path / "walk.npz", q)
    rx = Receiver()
    stats = tmp_path / "stats.json"
    proc, addr = start_stream("--forward", f"127.0.0.1:{rx.address[1]}",
                              "--stats-json", str(stats), "--max-frames", str(len(q)),
                              "--max-seconds", "40")
    replay = subprocess.run(
        [sys.executable, "-m", "motionsphere", "replay", str(capture), "--to",
         f"{addr[0]}:{addr[1]}", "--rate", "2", "--format", fmt],
        capture_output=True, text=True, timeout=40,
    )
    assert replay.returncode == 0, replay.stderr
    got = rx.collect(len(q), timeout=15)
    finish(proc)
    rx.close()
    assert proc.returncode == 0
    assert [m["frame"] for m in got] == list(range(len(q)))
    batch, _ = edit_orientations(q, SKEL)
    out = frames_of(got)
    assert_same(out, batch, 1e-9)
    assert got[40]["segments"]["right_lower_arm"] is None
    s = json.loads(stats.read_text())
    assert s["received"] == s["edited"] == s["forwarded"] == len(q)
    assert s["dropped_total"] == 0 and s["stopped_by"] == "max_frames"
    assert s["formats"][fmt] == len(q)
    assert s["latency_us"]["edit"]["count"] == len(q)


def test_replay_raw_through_stream_with_calibration_files(tmp_path):
    from motionsphere.io.totalcapture import write_calibration

    q = admissible_plus_noise(60, seed=14)
    calib = random_calibration(2)
    capture = write_capture(tmp_path / "raw.npz", q, calib)
    write_calibration(tmp_path / "ref.txt", calib["ref"])
    write_calibration(tmp_path / "bone.txt", calib["bone"])
    rx = Receiver()
    proc, addr = start_stream("--forward", f"127.0.0.1:{rx.address[1]}", "--calib-ref",
                              str(tmp_path / "ref.txt"), "--calib-bone",
                              str(tmp_path / "bone.txt"), "--max-frames", str(len(q)),
                              "--max-seconds", "40")
    replay = subprocess.run(
        [sys.executable, "-m", "motionsphere", "replay", str(capture), "--to",
         f"{addr[0]}:{addr[1]}", "--rate", "0", "--raw", "--format", "binary"],
        capture_output=True, text=True, timeout=40,
    )
    assert replay.returncode == 0, replay.stderr
    got = rx.collect(len(q), timeout=15)
    finish(proc)
    rx.close()
    batch, _ = edit_orientations(q, SKEL)
    # the calibration files hold repr floats, so raw → bone is exact to rounding
    assert_same(frames_of(got), batch, 1e-9)


def test_stream_subprocess_garbage_counters_in_stats_json(tmp_path):
    q = admissible_plus_noise(40, seed=15)
    plan, frames_out, expect = garbage_plan(q, 2048)
    rx = Receiver()
    stats = tmp_path / "stats.json"
    proc, addr = start_stream("--forward", f"127.0.0.1:{rx.address[1]}", "--max-datagram",
                              "2048", "--stats-json", str(stats), "--max-seconds", "40")
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for data in plan:
        tx.sendto(data, addr)
        time.sleep(0.0005)
    got = rx.collect(len(frames_out))
    time.sleep(0.3)
    proc.send_signal(signal.SIGTERM)
    finish(proc)
    tx.close()
    rx.close()
    assert proc.returncode == 0
    assert [m["frame"] for m in got] == frames_out
    s = json.loads(stats.read_text())
    assert s["dropped"] == expect
    assert s["received"] == len(plan)
    assert s["edited"] == s["forwarded"] == len(frames_out)
    assert s["stopped_by"] == "SIGTERM" and s["internal_errors"] == 0


def _rss_kib(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise AssertionError("no VmRSS")


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs /proc for RSS")
def test_stream_survives_a_flood_of_garbage_with_bounded_memory(tmp_path):
    rx = Receiver()
    stats = tmp_path / "stats.json"
    proc, addr = start_stream("--forward", f"127.0.0.1:{rx.address[1]}",
                              "--stats-json", str(stats), "--max-seconds", "60")
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    q = admissible_plus_noise(3, seed=16)
    sensors = [{n: tuple(q[i, j]) for j, n in enumerate(SKEL.names)} for i in range(3)]
    tx.sendto(proto.encode_input_json(0, 0.0, sensors[0]), addr)
    assert len(rx.collect(1)) == 1
    rng = np.random.default_rng(0)
    kinds = [
        lambda k: rng.bytes(int(rng.integers(1, 64))),
        lambda k: b'{"frame": %d, "time": 0, "sensors": {"Pelvis": [1, 0, 0, 0' % k,
        lambda k: proto.MAGIC + rng.bytes(int(rng.integers(0, 16))),  # shorter than the header
        lambda k: proto.MAGIC + bytes([7]) + rng.bytes(15 + k % 40),  # unsupported version
        lambda k: b" " * (16384 + 1 + k % 1000),  # oversized
    ]
    # Warm-up: every rejection path once (first use may import or allocate for good), then
    # measure what the flood adds on top.
    for k in range(5 * len(kinds)):
        tx.sendto(kinds[k % len(kinds)](k), addr)
    time.sleep(1.0)
    rss_before = _rss_kib(proc.pid)
    t0 = time.monotonic()
    for k in range(100_000):
        try:
            tx.sendto(kinds[k % len(kinds)](k), addr)
        except OSError:  # pragma: no cover - transient ENOBUFS
            pass
        if time.monotonic() - t0 > 15:
            break
    sent = k + 1
    time.sleep(0.5)
    tx.sendto(proto.encode_input_json(5, 0.1, sensors[1]), addr)
    after = rx.collect(1, timeout=10)
    rss_after = _rss_kib(proc.pid)
    proc.send_signal(signal.SIGINT)
    finish(proc)
    tx.close()
    rx.close()
    assert proc.returncode == 0
    assert [m["frame"] for m in after] == [5]
    s = json.loads(stats.read_text())
    assert sent >= 50_000 and s["received"] > 1000
    assert s["edited"] == 2 and s["internal_errors"] == 0
    assert s["dropped_total"] == s["received"] - 2
    assert min(s["dropped"][r] for r in ("malformed", "truncated", "oversized",
                                         "unsupported_version")) > 0, s["dropped"]
    assert rss_after - rss_before < 4096, (rss_before, rss_after)


def test_stream_cli_bad_arguments_exit_2(tmp_path):
    for args in (["--listen", "127.0.0.1:notaport"], ["--calib-ref", str(tmp_path / "x.txt")],
                 ["--calib-ref", str(tmp_path / "x"), "--calib-bone", str(tmp_path / "y")],
                 ["--alpha", "2"]):
        r = subprocess.run([sys.executable, "-m", "motionsphere", "stream", *args],
                           capture_output=True, text=True, timeout=30)
        assert r.returncode == 2, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "motionsphere", "replay", str(tmp_path / "no.npz"),
                        "--to", "127.0.0.1:9"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_binary_header_layout_is_as_documented():
    b = proto.encode_input_binary(0x01020304, 1.5, {2: (1.0, 0.0, 0.0, 0.0)}, float64=False)
    assert b[:4] == b"MSPH" and b[4] == 1 and b[5] == 0 and b[6] == 1 and b[7] == 0
    assert struct.unpack_from("<Id", b, 8) == (0x01020304, 1.5)
    assert len(b) == 20 + 17 and b[20] == 2


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_live_view_draws_the_stream_in_a_real_viser_server():
    import urllib.request

    from motionsphere import sphere
    from motionsphere.stream import LiveView
    from motionsphere.viz import viewer_geometry as vg

    q = admissible_plus_noise(5, seed=17)
    view = LiveView(SKEL, port=_free_port(), rate=50.0)
    try:
        ed = StreamEditor(SKEL)
        frames_in = [ed.push(i, i / 60, q[i]) for i in range(len(q))]
        for f in frames_in:
            view.update(f)
        deadline = time.monotonic() + 10
        while view.frames_rendered == 0 and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(0.2)
        assert view.frames_rendered >= 1
        with urllib.request.urlopen(view.url, timeout=10) as r:
            assert r.status == 200
        last = frames_in[-1]
        local = Motion(last.orientations[None], skeleton=SKEL).local()
        for name in view.segments:
            w = sphere.direction(local, SKEL, name)[0]
            expected = view._centres[name] + view.radius * vg.to_display(
                w, vg.display_matrix(SKEL, name))
            assert np.allclose(view.last_points[name], expected, atol=1e-9)
    finally:
        view.stop()


def test_stream_cli_view_starts_the_viewer_and_ends(tmp_path):
    port = _free_port()
    r = subprocess.run(
        [sys.executable, "-m", "motionsphere", "stream", "--listen", "127.0.0.1:0", "--view",
         "--view-port", str(port), "--max-seconds", "1", "--stats-json",
         str(tmp_path / "s.json")], capture_output=True, text=True, timeout=60,
    )
    assert r.returncode == 0, r.stderr
    assert f"viewer at http://127.0.0.1:{port}/" in r.stderr
    assert json.loads((tmp_path / "s.json").read_text())["stopped_by"] == "max_seconds"


# --------------------------------------------------------------------------- sessions
def _datagrams(q: np.ndarray, frames: range) -> list[bytes]:
    return [proto.encode_input_json(
        f, f / 60, {n: tuple(q[k, j]) for j, n in enumerate(SKEL.names)})
        for k, f in enumerate(frames)]


def _send(sock: socket.socket, address, datagrams: list[bytes]) -> None:
    for k, data in enumerate(datagrams):
        sock.sendto(data, address)
        if k % 20 == 19:
            time.sleep(0.003)


def _fresh_pelvis(q: np.ndarray, frames: range, editor: StreamEditor | None = None):
    editor = editor if editor is not None else StreamEditor(SKEL)
    return np.array([editor.push(f, f / 60, q[k]).pelvis_position
                     for k, f in enumerate(frames)])


def _pelvis_of(messages: list[dict]) -> np.ndarray:
    return np.array([m["pelvis_position"] or [np.nan] * 3 for m in messages], dtype=float)


def test_a_restarted_sender_is_a_new_session_with_fresh_state(server_thread):
    """A second sender (a new address), then the same sender numbering from 0 again: each is
    a new session whose output equals a freshly started editor's, and nothing is dropped."""
    gait_q = gait(n_steps=6)  # positions depend on the support history: reset is visible
    first, second = gait_q[:150], gait_q[40:140]
    notices: list[str] = []
    server, rx = server_thread(on_notice=notices.append)
    a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    b.bind(("127.0.0.1", 0))
    a.bind(("127.0.0.1", 0))
    a_port, b_port = a.getsockname()[1], b.getsockname()[1]
    try:
        _send(a, server.address, _datagrams(first, range(500, 650)))
        assert len(rx.collect(150)) == 150
        # another process starts replaying from frame 0 while the stream runs
        _send(b, server.address, _datagrams(second, range(100)))
        got = rx.collect(100)
        assert [m["frame"] for m in got] == list(range(100))
        want = _fresh_pelvis(second, range(100))
        np.testing.assert_allclose(_pelvis_of(got), want, atol=1e-9)
        # the test has teeth: without the reset the estimator would carry the first run on
        carried = StreamEditor(SKEL)
        _fresh_pelvis(first, range(500, 650), carried)
        assert np.nanmax(np.abs(_fresh_pelvis(second, range(100), carried) - want)) > 0.05
        b_session = server.session
        assert (b_session.number, b_session.began) == (2, "new source")
        assert b_session.source == ("127.0.0.1", b_port)
        assert (b_session.first_frame, b_session.last_frame, b_session.edited) == (0, 99, 100)
        # the same sender restarts its numbering: a jump back of more than restart_frames
        assert server.restart_frames == 120  # the default; 199 → 0 is more
        _send(b, server.address, _datagrams(gait_q[140:240], range(100, 200)))
        assert len(rx.collect(100)) == 100
        _send(b, server.address, _datagrams(second[:30], range(30)))
        got = rx.collect(30)
        assert [m["frame"] for m in got] == list(range(30))
        np.testing.assert_allclose(_pelvis_of(got), _fresh_pelvis(second[:30], range(30)),
                                   atol=1e-9)
    finally:
        a.close()
        b.close()
    stats = server.stats.as_dict(server.editor)
    assert stats["sessions"] == 3 and stats["dropped_total"] == 0
    assert stats["edited"] == 150 + 100 + 100 + 30
    assert stats["session"] == {
        "number": 3, "source": f"127.0.0.1:{b_port}",
        "began": "frames jumped back", "first_frame": 0, "last_frame": 29, "edited": 30,
        "duplicate": 0, "out_of_order": 0,
    }
    assert notices[0].startswith(f"session 1 from 127.0.0.1:{a_port} begins at "
                                 "frame 500")
    assert notices[1].startswith("session 2 from ") and "a new source" in notices[1]
    assert notices[2].endswith("frame numbers jumped back from 199 to 0")
    assert len(notices) == 3  # nothing dropped, nothing else said


def test_a_late_datagram_is_out_of_order_not_a_new_session(server_thread):
    """Within restart_frames of the last frame, an older number is a late datagram, also from
    the previous session's sender after a new one took over; the drop is told while the
    stream runs, not only at the end."""
    q = admissible_plus_noise(200, seed=21)
    notices: list[str] = []
    server, rx = server_thread(on_notice=notices.append, restart_frames=50)
    a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        late = _datagrams(q, range(200))
        _send(a, server.address, late[:100])
        assert len(rx.collect(100)) == 100
        a.sendto(late[60], server.address)  # 39 frames late: out of order, same session
        a.sendto(late[99], server.address)  # the last again: duplicate
        _send(a, server.address, late[100:120])
        assert [m["frame"] for m in rx.collect(20)] == list(range(100, 120))
        assert server.session.number == 1
        assert (server.session.out_of_order, server.session.duplicate) == (1, 1)
        deadline = time.monotonic() + 5
        while not any(n.startswith("dropped") for n in notices) and time.monotonic() < deadline:
            time.sleep(0.02)
        live = [n for n in notices if n.startswith("dropped")]
        assert live, notices  # told while the server still runs
        assert "out_of_order" in " ".join(live) or "duplicate" in " ".join(live)
        # a second sender takes over; then a straggler of the first arrives
        _send(b, server.address, late[:10])
        assert len(rx.collect(10)) == 10
        a.sendto(late[115], server.address)  # within 50 of the first sender's last (119)
        b.sendto(late[10], server.address)
        assert [m["frame"] for m in rx.collect(1)] == [10]
    finally:
        a.close()
        b.close()
    server.stop()  # serve() then tells what is still untold
    deadline = time.monotonic() + 5
    while "3 dropped in all" not in notices[-1] and time.monotonic() < deadline:
        time.sleep(0.02)
    stats = server.stats
    assert stats.sessions == 2
    assert stats.dropped["out_of_order"] == 2 and stats.dropped["duplicate"] == 1
    assert stats.edited == 120 + 11
    assert server.session.out_of_order == 0  # the straggler was the old session's
    said = " ".join(n for n in notices if n.startswith("dropped"))
    assert "3 dropped in all" in said  # every drop told by the end


def test_two_replays_into_a_running_stream_lose_nothing(tmp_path):
    """The reported case: a second ``replay`` into a running ``stream``: two sessions, every
    frame of both edited, and the new session announced on stderr."""
    q = admissible_plus_noise(120, seed=22)
    capture = write_capture(tmp_path / "take.npz", q)
    rx = Receiver()
    stats = tmp_path / "stats.json"
    proc, addr = start_stream("--forward", f"127.0.0.1:{rx.address[1]}", "--stats-json",
                              str(stats), "--max-frames", str(2 * len(q)), "--max-seconds", "60")
    for _ in range(2):
        replay = subprocess.run(
            [sys.executable, "-m", "motionsphere", "replay", str(capture), "--to",
             f"{addr[0]}:{addr[1]}", "--rate", "4"],
            capture_output=True, text=True, timeout=40,
        )
        assert replay.returncode == 0, replay.stderr
    got = rx.collect(2 * len(q), timeout=15)
    err = finish(proc)
    rx.close()
    assert proc.returncode == 0, err
    assert [m["frame"] for m in got] == [*range(len(q)), *range(len(q))]
    s = json.loads(stats.read_text())
    assert s["edited"] == 2 * len(q) and s["dropped_total"] == 0 and s["sessions"] == 2
    assert s["session"]["began"] == "new source" and s["session"]["edited"] == len(q)
    lines = err.splitlines()
    assert any(ln.startswith("motionsphere stream: session 2 from 127.0.0.1:") for ln in lines)
    assert "2 session(s)" in lines[-1]
