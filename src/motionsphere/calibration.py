"""Sensor-to-segment calibration of raw IMU recordings from a still standing pose.

A raw IMU gives the orientation of its *sensor* frame, ``R_sensor(t)`` (sensor → world),
strapped to a segment at an unknown angle.  The segment's orientation is

    R_segment(t) = R_sensor(t) · C_s⁻¹                                               (1)

with ``C_s`` constant per sensor.  While the subject stands still in the attention pose (the
rest pose of the Motion-sphere; paper §III), every segment is assumed to be at its rest
orientation up to one heading about the vertical, ``R_segment = H · rest_s``, so

    C_s = (H · rest_s)⁻¹ · R̄_sensor                                                  (2)

where ``R̄_sensor`` is the sensor's mean orientation over the still period.  The heading ``H``
(a rotation about world up) is taken as OpenSense's IMUPlacer takes it: one *base* sensor's
axis (``pelvis`` and its ``z`` for OpenSense's shipped recording) is the subject's forward
direction; ``H`` turns the skeleton's forward (``skeleton.WORLD_FORWARD``) onto that axis's
horizontal projection.  Only ``skeleton.rest`` and the skeleton's world directions are used,
so the calibration holds for whatever segment frames the skeleton defines.

A static pose cannot reveal a sensor on the wrong segment (every thigh looks alike when
standing), so :func:`check_mounting` looks at the motion after the still period: each knee must
flex about its hinge the right way (the lateral swing of the shank out of the knee's plane stays
small, flexion is positive), and a left sensor must pair better with its own side than with the
other side's (a left/right swap makes the *crossed* pairing the better hinge).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from . import quaternion as qt
from .io.totalcapture import SEGMENT_TO_IMU
from .io.xsens_mt import ZUP_TO_YUP
from .motion import Motion
from .skeleton import WORLD_FORWARD, WORLD_UP

__all__ = [
    "HEADING_AXES",
    "StillPeriod",
    "Calibration",
    "Finding",
    "angular_speed",
    "find_still_period",
    "heading",
    "calibrate",
    "apply_calibration",
    "check_mounting",
    "report",
]

#: Base-sensor heading axes, as OpenSense's IMUPlacer names them.
HEADING_AXES = {"x": (0, 1.0), "-x": (0, -1.0), "y": (1, 1.0), "-y": (1, -1.0),
                "z": (2, 1.0), "-z": (2, -1.0)}

#: Default length of the still period searched for (seconds).
STILL_SECONDS = 1.0
#: A window is still when every sensor's mean angular speed in it stays below this (deg/s).
STILL_THRESHOLD_DEG_S = 5.0


@dataclass(frozen=True)
class StillPeriod:
    """Frames ``[start, stop)`` taken as the standing pose, and how still each sensor was.

    Attributes
    ----------
    start, stop : frame range.
    still : whether every sensor met the threshold (False: the stillest window was taken).
    mean_speed_deg_s, max_speed_deg_s : (S,) per-sensor angular speed in the window.
    spread_deg : (S,) largest angle between a sample and the sensor's mean orientation there.
    """

    start: int
    stop: int
    still: bool
    mean_speed_deg_s: np.ndarray
    max_speed_deg_s: np.ndarray
    spread_deg: np.ndarray


@dataclass(frozen=True)
class Finding:
    """One result of the mounting check: ``ok`` False names a problem, never fixes it."""

    check: str
    segments: tuple[str, ...]
    ok: bool
    message: str
    values: dict[str, float] = field(default_factory=dict)


@dataclass
class Calibration:
    """The result of :func:`calibrate`.

    Attributes
    ----------
    sensor_to_segment : (S, 4) C_s of eq. (2), in the motion's segment order.
    heading_deg : the heading H about world up, degrees (0 when no base sensor was used).
    base, heading_axis : the base sensor's segment and axis (None: no heading correction).
    period : the still period used.
    findings : the mounting check (:func:`check_mounting`) on the frames after it.
    """

    sensor_to_segment: np.ndarray
    heading_deg: float
    base: str | None
    heading_axis: str | None
    period: StillPeriod
    findings: list[Finding] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(f.ok for f in self.findings)


def angular_speed(orientations: np.ndarray, fps: float) -> np.ndarray:
    """(T−1, S) angular speed in rad/s between consecutive samples (NaN where one is missing).

    ω = angle(R(t)⁻¹ R(t+1)) · fps.
    """
    q = np.asarray(orientations, dtype=np.float64)
    out = qt.angle(qt.multiply(qt.conjugate(q[:-1]), q[1:])) * fps
    out[qt.is_missing(q[:-1]) | qt.is_missing(q[1:])] = np.nan
    return out


def _mean_orientation(q: np.ndarray) -> np.ndarray:
    """(…, 4) chordal mean over axis 0: signs aligned to the first sample, summed, normalized."""
    signs = np.sign(np.sum(q * q[:1], axis=-1, keepdims=True))
    signs[signs == 0] = 1.0
    return qt.normalize(np.sum(q * signs, axis=0))


def _period(motion: Motion, start: int, stop: int, still: bool) -> StillPeriod:
    q = motion.orientations[start:stop]
    w = np.rad2deg(angular_speed(q, motion.fps)) if stop - start > 1 else np.zeros((1, q.shape[1]))
    mean = _mean_orientation(q)
    spread = np.rad2deg(np.max(qt.angle_between(q, mean[None]), axis=0))
    return StillPeriod(start, stop, still, np.mean(w, axis=0), np.max(w, axis=0), spread)


def find_still_period(
    motion: Motion,
    seconds: float = STILL_SECONDS,
    threshold_deg_s: float = STILL_THRESHOLD_DEG_S,
    frames: tuple[int, int] | None = None,
) -> StillPeriod:
    """The earliest window of ``seconds`` in which every sensor is still.

    Still: each sensor's mean angular speed over the window ≤ ``threshold_deg_s`` and no
    sample missing.  Without such a window the stillest one is returned with ``still=False``
    (the caller says so).  ``frames=(start, stop)`` takes the user's frames instead.
    """
    T = motion.n_frames
    if frames is not None:
        start, stop = int(frames[0]), int(frames[1])
        if not 0 <= start < stop <= T:
            raise ValueError(f"frames {start}:{stop} are outside the capture's 0:{T}")
        if qt.is_missing(motion.orientations[start:stop]).any():
            raise ValueError(f"frames {start}:{stop} hold missing samples")
        p = _period(motion, start, stop, True)
        still = bool(np.all(p.mean_speed_deg_s <= threshold_deg_s))
        return replace(p, still=still)
    n = max(2, min(T, int(round(seconds * motion.fps))))
    w = np.rad2deg(angular_speed(motion.orientations, motion.fps))  # (T-1, S)
    bad = ~np.isfinite(w)
    w = np.where(bad, 0.0, w)
    m = n - 1  # speeds inside a window of n frames
    csum = np.concatenate([np.zeros((1, w.shape[1])), np.cumsum(w, axis=0)])
    cbad = np.concatenate([[0], np.cumsum(bad.any(axis=1))])
    mean = (csum[m:] - csum[:-m]) / m  # (windows, S)
    score = np.max(mean, axis=1)
    score[(cbad[m:] - cbad[:-m]) > 0] = np.inf
    if not np.isfinite(score).any():
        raise ValueError("no window without missing samples to calibrate on")
    ok = np.flatnonzero(score <= threshold_deg_s)
    start = int(ok[0]) if ok.size else int(np.argmin(score))
    return _period(motion, start, start + n, bool(ok.size))


def heading(base_orientation: np.ndarray, axis: str) -> float:
    """Heading (radians about world up) taking the skeleton's forward onto the base axis.

    The base sensor's ``axis`` in the world, ``a = R_base · e_axis``, projected on the
    horizontal plane; the angle is signed about ``WORLD_UP``.
    """
    if axis not in HEADING_AXES:
        raise ValueError(f"heading axis must be one of {', '.join(HEADING_AXES)}, got {axis!r}")
    k, sign = HEADING_AXES[axis]
    e = np.zeros(3)
    e[k] = sign
    a = qt.rotate(base_orientation, e)
    horiz = a - (a @ WORLD_UP) * WORLD_UP
    if np.linalg.norm(horiz) < 0.3:  # within ~17° of vertical: no usable heading
        raise ValueError(f"the base sensor's {axis} axis points almost vertically "
                         f"({np.rad2deg(np.arccos(min(1.0, abs(a @ WORLD_UP)))):.0f}° from up); "
                         "choose the axis that points forward")
    horiz /= np.linalg.norm(horiz)
    return float(np.arctan2(np.cross(WORLD_FORWARD, horiz) @ WORLD_UP, WORLD_FORWARD @ horiz))


def apply_calibration(raw: Motion, sensor_to_segment: np.ndarray) -> np.ndarray:
    """Segment orientations of eq. (1), R_segment = R_sensor · C_s⁻¹; missing stays missing."""
    c = np.asarray(sensor_to_segment, dtype=np.float64)
    return qt.multiply(raw.orientations, qt.conjugate(c)[None])


def calibrate(
    raw: Motion,
    *,
    base: str | None = "pelvis",
    heading_axis: str | None = "z",
    frames: tuple[int, int] | None = None,
    seconds: float = STILL_SECONDS,
    threshold_deg_s: float = STILL_THRESHOLD_DEG_S,
) -> tuple[Motion, Calibration]:
    """Calibrate a Motion of raw sensor orientations (eq. 1–2) and check the mounting.

    Parameters
    ----------
    raw : sensor orientations (``meta["orientation_frames"] == "sensor"``), world Y up, its
        skeleton naming the segment each sensor is on.
    base, heading_axis : the base sensor's segment and its forward axis (OpenSense's
        ``base_imu_label`` / ``base_heading_axis``); ``base=None`` assumes the subject faced
        the skeleton's forward (no heading correction).
    frames : ``(start, stop)`` of the standing pose; default: found by
        :func:`find_still_period` with ``seconds`` and ``threshold_deg_s``.

    Returns
    -------
    ``(motion, calibration)``: the capture in segment frames (same frames, rate, channels;
    ``meta["imu_calibration"]`` records eq. (2), ``meta["calibration"]`` the same as
    TotalCapture ``ref``/``bone`` calibrations so it can be written as a ``.sensors``) and the
    :class:`Calibration` with the stillness report and the mounting findings.
    """
    skeleton = raw.skeleton
    period = find_still_period(raw, seconds, threshold_deg_s, frames)
    mean = _mean_orientation(raw.orientations[period.start:period.stop])  # (S, 4)
    theta = 0.0
    if base is not None:
        b = skeleton.resolve(base, strict=False)
        if b is None:
            raise ValueError(f"base sensor {base!r}: no sensor on that segment "
                             f"(have {', '.join(skeleton.names)})")
        theta = heading(mean[skeleton.index(b)], heading_axis or "z")
        base = b
    h = qt.from_axis_angle(WORLD_UP, theta)
    target = qt.multiply(h[None], skeleton.rest)  # H · rest_s
    c = qt.multiply(qt.conjugate(target), mean)  # eq. (2)
    seg = apply_calibration(raw, c)
    meta = dict(raw.meta)
    meta["orientation_frames"] = "segment"
    meta["imu_calibration"] = {
        "sensor_to_segment": {n: c[i].tolist() for i, n in enumerate(skeleton.names)},
        "heading_deg": float(np.rad2deg(theta)),
        "base": base,
        "heading_axis": heading_axis if base is not None else None,
        "frames": [period.start, period.stop],
        "channels": "in the sensor frames",
    }
    # As TotalCapture calibrations: R_bone = R_ref · R_imu · R_bone_calib⁻¹ with R_imu the
    # sensor in the Xsens (Z-up) world, R_ref that world's rotation to ours and R_bone_calib
    # = C_s, so a .sensors written from this capture holds the sensors' own orientations.
    imus = {n: SEGMENT_TO_IMU[n] for n in skeleton.names if n in SEGMENT_TO_IMU}
    meta["calibration"] = {
        "ref": {imu: ZUP_TO_YUP.tolist() for imu in imus.values()},
        "bone": {imu: c[skeleton.index(n)].tolist() for n, imu in imus.items()},
    }
    motion = replace(raw, orientations=seg, meta=meta)
    findings = check_mounting(motion, start=period.stop)
    cal = Calibration(c, float(np.rad2deg(theta)), base,
                      heading_axis if base is not None else None, period, findings)
    return motion, cal


# ---------------------------------------------------------------- mounting check
def _side(name: str) -> str | None:
    for side in ("right", "left"):
        if name.startswith(side + "_"):
            return side
    return None


def _other(name: str) -> str:
    side = _side(name)
    other = "left" if side == "right" else "right"
    return other + name[len(side):]


def _pair_score(motion: Motion, parent: str, child: str, frames: slice) -> dict[str, float]:
    """How well ``child`` moves under ``parent`` as the skeleton's joint allows (degrees).

    Hinge (knee, elbow): ŵ = q_rel v̂_c (paper eq. 1) in the parent frame, lateral swing
    β = asin(ŵ·ĥ), flexion φ = atan2(ŵ·n̂, ŵ·d0) with (d0, ĥ, n̂) the hinge frame; the score is
    the p95 angle between q_rel and the nearest admissible hinge pose rot(ĥ, max(φ, 0))·Q_rest,
    so lateral swing, twist and hyperextension all count.  Ball (ankle): the p95 angle of q_rel
    away from its rest Q_rest.  Missing frames are skipped.
    """
    sk = motion.skeleton
    rp = motion.orientations[frames, sk.index(parent)]
    rc = motion.orientations[frames, sk.index(child)]
    ok = ~(qt.is_missing(rp) | qt.is_missing(rc))
    q = qt.multiply(qt.conjugate(rp[ok]), rc[ok])
    if q.shape[0] == 0:
        return {}
    seg = sk[child]
    rest = sk.rest_relative(child)
    if seg.is_hinge and seg.hinge_axis is not None:
        d0, h, n = sk.hinge_frame(child)
        w = qt.rotate(q, sk.bone_axes[sk.index(child)])
        lateral = np.rad2deg(np.arcsin(np.clip(w @ h, -1, 1)))
        phi = np.arctan2(w @ n, w @ d0)
        nearest = qt.multiply(qt.from_axis_angle(h, np.maximum(phi, 0.0)), rest[None])
        residual = np.rad2deg(qt.angle_between(q, nearest))
        flexion = np.rad2deg(phi)
        return {"lateral_p95_deg": float(np.percentile(np.abs(lateral), 95)),
                "flexion_p95_deg": float(np.percentile(flexion, 95)),
                "flexion_p5_deg": float(np.percentile(flexion, 5)),
                "score": float(np.percentile(residual, 95))}
    rel = np.rad2deg(qt.angle_between(q, rest[None]))
    return {"rotation_p95_deg": float(np.percentile(rel, 95)),
            "score": float(np.percentile(rel, 95))}


#: A knee whose shank leaves the hinge plane by more than this (p95, degrees) is suspect.
LATERAL_LIMIT_DEG = 25.0
#: Flexion that a walking knee reaches (p95, degrees); below it and hyperextended: wrong way.
FLEXION_MIN_DEG = 15.0
#: The crossed left/right pairing must beat the mapped one by this factor to call a swap.
SWAP_FACTOR = 0.7
#: Least motion (seconds) after the still period for the checks to mean anything.
MIN_MOTION_SECONDS = 1.0


def check_mounting(motion: Motion, start: int = 0) -> list[Finding]:
    """Check a calibrated capture's motion (frames ``start:``) for wrongly mounted sensors.

    * ``hinge``: every hinge child (knee, elbow) present with its parent must flex the right way
      (flexion p95 ≥ 15° unless it hardly moves, and not hyperextending beyond −15°) and stay
      near the hinge plane (lateral swing p95 ≤ 25°; real knees show 8–14°).
    * ``left_right``: for every sided parent/child pair present on both sides (thigh/shank,
      shank/foot, upper/lower arm), the pairing with the other side's parent must not fit the
      joint clearly better (score below 0.7 of the mapped one) for both children: that is a
      left/right swap of the parents' or the children's sensors, and the segment is named.
    * ``symmetry``: both knees (elbows) should flex through similar ranges in a walk
      (p95 flexion within 30°); a large difference is reported.

    Nothing is changed; findings with ``ok=False`` name the segments involved.
    """
    sk = motion.skeleton
    frames = slice(start, None)
    out: list[Finding] = []
    if motion.n_frames - start < MIN_MOTION_SECONDS * motion.fps:
        return [Finding("motion", (), True, "too little motion after the standing pose to "
                        "check the mounting (skipped)")]
    pairs = [(s.parent, s.name) for s in sk.segments if s.parent is not None]
    scores = {c: _pair_score(motion, p, c, frames) for p, c in pairs}
    for p, c in pairs:
        seg = sk[c]
        v = scores[c]
        if not v or "lateral_p95_deg" not in v:
            continue
        problems = []
        if v["flexion_p5_deg"] < -FLEXION_MIN_DEG and v["flexion_p95_deg"] < FLEXION_MIN_DEG:
            problems.append(f"flexes the wrong way (flexion p5 {v['flexion_p5_deg']:.0f}°, "
                            f"p95 {v['flexion_p95_deg']:.0f}°): {p} and {c} sensors swapped, "
                            "or the heading axis is wrong")
        if v["lateral_p95_deg"] > LATERAL_LIMIT_DEG:
            problems.append(f"leaves the {seg.kind.value} plane (lateral swing p95 "
                            f"{v['lateral_p95_deg']:.0f}° > {LATERAL_LIMIT_DEG:.0f}°): is each "
                            "sensor on the segment the mapping says?")
        msg = "; ".join(problems) if problems else (
            f"flexes the right way (p95 {v['flexion_p95_deg']:.0f}°), lateral swing p95 "
            f"{v['lateral_p95_deg']:.1f}°")
        out.append(Finding("hinge", (p, c), not problems, f"{c}: {msg}", dict(v)))
    sided = [(p, c) for p, c in pairs if _side(p) and _side(c) and _side(p) == _side(c)
             and _other(p) in sk and _other(c) in sk and _side(c) == "right"]
    crossed: dict[tuple[str, str], dict[str, float]] = {}
    for p, c in sided:
        pl, cl = _other(p), _other(c)
        values = {"mapped_right": scores[c].get("score", np.nan),
                  "mapped_left": scores[cl].get("score", np.nan),
                  "crossed_right": _pair_score(motion, pl, c, frames).get("score", np.nan),
                  "crossed_left": _pair_score(motion, p, cl, frames).get("score", np.nan)}
        crossed[(p, c)] = values
    flagged = {k for k, v in crossed.items()
               if v["crossed_right"] < SWAP_FACTOR * v["mapped_right"]
               and v["crossed_left"] < SWAP_FACTOR * v["mapped_left"]}
    for (p, c), v in crossed.items():
        pl, cl = _other(p), _other(c)
        if (p, c) not in flagged:
            msg = (f"{p}/{c} and {pl}/{cl} pair with their own side "
                   f"({v['mapped_right']:.0f}°/{v['mapped_left']:.0f}° from the joint's "
                   f"motion, crossed {v['crossed_right']:.0f}°/{v['crossed_left']:.0f}°)")
            out.append(Finding("left_right", (p, c, pl, cl), True, msg, v))
            continue
        # Which of the two segments carries the swapped sensors: the one whose other joint
        # (the pair below the child, or above the parent) is flagged too, else the one whose
        # other joint is fine.
        below = next(((a, b) for a, b in crossed if a == c), None)
        above = next(((a, b) for a, b in crossed if b == p), None)
        if below is not None and below in flagged:
            culprit = c
        elif above is not None and above in flagged:
            continue  # named by the pair above
        elif below is not None:
            culprit = p
        elif above is not None:
            culprit = c
        else:
            culprit = None
        what = (f"the left and right {culprit.removeprefix('right_')} sensors are swapped"
                if culprit else f"the left and right sensors of {p.removeprefix('right_')} "
                f"or of {c.removeprefix('right_')} are swapped")
        msg = (f"{c} moves as a joint with {pl} ({v['crossed_right']:.0f}° against "
               f"{v['mapped_right']:.0f}° with {p}) and {cl} with {p} "
               f"({v['crossed_left']:.0f}° against {v['mapped_left']:.0f}°): {what} in the "
               "mapping")
        segs = (culprit, _other(culprit)) if culprit else (p, c, pl, cl)
        out.append(Finding("left_right", segs, False, msg, v))
    for _, c in sided:
        cl = _other(c)
        if "flexion_p95_deg" in scores[c] and "flexion_p95_deg" in scores[cl]:
            fr, fl = scores[c]["flexion_p95_deg"], scores[cl]["flexion_p95_deg"]
            ok = abs(fr - fl) <= 30.0
            out.append(Finding(
                "symmetry", (c, cl), ok,
                f"{c} flexes to {fr:.0f}° (p95), {cl} to {fl:.0f}°"
                + ("" if ok else ": very different for the two sides"),
                {"right_flexion_p95_deg": fr, "left_flexion_p95_deg": fl}))
    return out


def report(cal: Calibration, motion: Motion) -> dict[str, Any]:
    """JSON-ready description of a calibration: the still period, per-sensor stillness, the
    heading and the mounting findings."""
    sk = motion.skeleton
    sensors = motion.meta.get("sensors", {})
    p = cal.period
    return {
        "frames": motion.n_frames,
        "fps": motion.fps,
        "still_period": {"start": p.start, "stop": p.stop, "start_s": p.start / motion.fps,
                         "stop_s": p.stop / motion.fps, "still": p.still},
        "heading_deg": cal.heading_deg,
        "base": cal.base,
        "heading_axis": cal.heading_axis,
        "sensors": {
            n: {"sensor": sensors.get(n),
                "mean_speed_deg_s": float(p.mean_speed_deg_s[i]),
                "max_speed_deg_s": float(p.max_speed_deg_s[i]),
                "spread_deg": float(p.spread_deg[i]),
                "missing_frames": int(motion.missing[:, i].sum())}
            for i, n in enumerate(sk.names)
        },
        "checks": [{"check": f.check, "segments": list(f.segments), "ok": f.ok,
                    "message": f.message, "values": f.values} for f in cal.findings],
        "ok": cal.ok,
    }
