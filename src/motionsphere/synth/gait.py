"""Walking: a gait cycle on footholds laid along a slowly turning path.

:func:`gait_piece` integrates the walking speed along a heading, lays one foothold per
stride, rolls each supporting foot over its heel, flat and over its toe about a fixed
point on the floor, and swings the other foot from toe-off to the next heel strike;
:func:`gait_style` draws a subject's gait parameters, :func:`walk_heading` a wandering path.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .. import quaternion as qt
from .body import Body, LegTarget, Piece, assemble, neutral_upper, pelvis_heights, within_reach
from .curves import DEG, SIDE_SIGN, SIDES, mul, rx, ry, rz, smooth, smooth_relu


def _gaussian_smooth(x: np.ndarray, sigma_frames: float) -> np.ndarray:
    """Gaussian smoothing of a 1-D series, edges held (numpy only: scipy.ndimage is slow to
    import)."""
    r = int(np.ceil(4 * sigma_frames))
    if r < 1 or len(x) < 2:
        return x.copy()
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma_frames) ** 2)
    k /= k.sum()
    padded = np.concatenate([np.full(r, x[0]), x, np.full(r, x[-1])])
    return np.convolve(padded, k, mode="valid")


def gait_piece(body: Body, fps: float, duration: float, speed: float,
                heading: Callable[[np.ndarray], np.ndarray], cadence: float,
                style: dict[str, float], ramp: float = 1.2, hold: float = 0.9,
                lift_scale: float = 1.0) -> Piece:
    """Walking (or stepping on the spot, with a small ``speed``) along a turning heading.

    ``cadence`` is strides (gait cycles) per second.  The gait's amplitude a(t) rises from 0
    (neutral stance) over ``ramp`` seconds after ``hold`` seconds and falls back at the end,
    so the piece starts and ends in the neutral stance.  The gait cycle of the right leg
    (phase c ∈ [0, 1), heel strike at 0): stance 0–0.6 with double support 0–0.1 and
    0.5–0.6, swing 0.6–1.0; the left leg is half a cycle later.
    """
    n = max(int(round(duration * fps)), 2)
    t = np.arange(n) / fps
    D = t[-1]
    a = smooth((t - hold) / ramp) * smooth((D - hold - t) / ramp)
    h = heading(t)
    fwd = np.stack([np.sin(h), np.zeros(n), np.cos(h)], axis=-1)
    left = np.stack([np.cos(h), np.zeros(n), -np.sin(h)], axis=-1)
    vel = (a * speed)[:, None] * fwd
    path = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (vel[1:] + vel[:-1]), 0) / fps])
    c = cadence * t
    two_pi_c = 2.0 * np.pi * c

    # pelvis: rotation (leading hip forward), obliquity (swing side drops), tilt, sway
    yaw = h + a * style["pelvis_rot"] * np.cos(two_pi_c)
    obl = -a * style["pelvis_obl"] * np.sin(two_pi_c - 0.6)
    tilt = a * (style["pelvis_tilt"] + 1.5 * DEG * np.cos(2 * two_pi_c - 0.8))
    pelvis_q = mul(ry(yaw), rx(tilt), rz(obl))
    sway = -a * style["sway"] * np.sin(two_pi_c - 0.5)
    root_xz = (path + sway[:, None] * left)[:, [0, 2]]

    legs: dict[str, LegTarget] = {}
    heights = {}
    moving = {}
    swing_amp: dict[str, np.ndarray] = {}
    u1, u2 = 0.12, 0.58  # heel rocker ends, heel-off starts (fractions of stance)
    p_hs, p_to = -style["heel_strike_pitch"], style["toe_off_pitch"]
    for side, phase_off in (("right", 0.0), ("left", 0.5)):
        g = body.leg[side]
        ck = c - phase_off
        nk = np.floor(ck).astype(int)
        u = ck - nk
        stance = u < 0.6
        us = np.clip(u / 0.6, 0.0, 1.0)
        s = np.clip((u - 0.6) / 0.4, 0.0, 1.0)
        # footholds, one per stride, laid along the path at mid-stance
        steps = np.arange(nk.min() - 1, nk.max() + 2)
        tm = np.clip((steps + phase_off + style["midstance"]) / cadence, 0.0, D)
        pm = np.stack([np.interp(tm, t, path[:, i]) for i in (0, 2)], axis=-1)
        hm = np.interp(tm, t, h)
        am = np.interp(tm, t, a)
        half_width = body.hip_width + am * (style["step_half_width"] - body.hip_width)
        lm = np.stack([np.cos(hm), -np.sin(hm)], axis=-1)
        foot_xz = pm + (SIDE_SIGN[side] * half_width)[:, None] * lm
        foot_yaw = hm + SIDE_SIGN[side] * style["toe_out"] * am
        ankle_flat = np.stack([foot_xz[:, 0], np.full(len(steps), body.ankle_height),
                               foot_xz[:, 1]], axis=-1)
        yaw_q = ry(foot_yaw)
        heel_w = ankle_flat + qt.rotate(yaw_q, g["heel"])
        toe_w = ankle_flat + qt.rotate(yaw_q, g["toe"])
        j = nk - steps[0]
        # foot pitch (+ toe down): heel rocker, flat, heel-off, swing (C¹ at every phase)
        pitch = np.where(
            stance,
            np.where(us < u1, p_hs * (1 - smooth(us / u1)),
                     np.where(us < u2, 0.0, p_to * smooth((us - u2) / (1 - u2)) ** 1.6)),
            p_to + (p_hs - p_to) * smooth(s),
        ) * a
        yaw_f = np.where(stance, foot_yaw[j],
                         foot_yaw[j] + (foot_yaw[np.minimum(j + 1, len(steps) - 1)]
                                        - foot_yaw[j]) * smooth(s))
        foot_q = mul(ry(yaw_f), rx(pitch), g["rest_foot"])
        # stance: roll about the contact point that is down (heel if toe up, toe if toe down)
        heel_l, toe_l = g["heel_local"], g["toe_local"]
        on_heel = (pitch < 0)[:, None]
        pivot_w = np.where(on_heel, heel_w[j], toe_w[j])
        pivot_l = np.where(on_heel, heel_l, toe_l)
        ankle_st = pivot_w - qt.rotate(foot_q, pivot_l)
        # swing: a reference point moving from this toe to the next heel, lifted
        jn = np.minimum(j + 1, len(steps) - 1)
        # the same progress for the point and for which foot point it is, so a foot whose
        # two footholds coincide stays put
        # the foot is forward over its foothold by 85 % of the swing (horizontal progress
        # prog_h) and then comes down while the hip passes on: the knee extends in terminal
        # swing, as in real gait
        prog = smooth(s ** style["swing_warp"])[:, None]
        prog_h = smooth(s / 0.85)[:, None]
        ref_l = toe_l + (heel_l - toe_l) * prog_h
        point = toe_w[j] + (heel_w[jn] - toe_w[j]) * prog_h
        point[:, 1] = (toe_w[j] + (heel_w[jn] - toe_w[j]) * prog)[:, 1]
        # the lift belongs to the step (a foot that moves at all leaves the floor)
        a_step = np.maximum(am[j], am[jn])
        lift = a_step * lift_scale * style["lift"] * np.sin(np.pi * s ** 0.75) ** 2
        point = point + lift[:, None] * np.array([0.0, 1.0, 0.0])
        ankle_sw = point - qt.rotate(foot_q, ref_l)
        ankle = np.where(stance[:, None], ankle_st, ankle_sw)
        # weight carried: ramps over the double-support parts of stance
        ds = 1.0 / 6.0
        weight = np.where(stance, smooth(us / ds) * (1 - smooth((us - 1 + ds) / ds)), 0.0)
        # a foot that does not move this step (standing, a = 0) counts as supporting
        still = ~stance & (a_step == 0.0)
        reach = np.where(stance | still, 1.0,
                         1.0 - smooth(s / 0.25) + smooth((s - 0.55) / 0.45))
        ref = qt.rotate(pelvis_q, np.array([1.0, 0.0, 0.0])) + qt.rotate(
            foot_q, qt.rotate(qt.conjugate(g["rest_foot"]), np.array([1.0, 0.0, 0.0])))
        ref = ref / np.linalg.norm(ref, axis=-1, keepdims=True)
        legs[side] = LegTarget(ankle, foot_q, ref, stance | still, reach, weight)
        moving[side] = ~(stance | still)
        swing_amp[side] = np.where(moving[side], a_step, 0.0)
        # pelvis height this leg would give at its desired stance knee flexion
        # loading-response flexion, then the pre-swing flexion that goes with heel rise
        # standing (a = 0) the neutral knee, walking the subject's straighter stance knee
        knee_d = style["knee_stance"] + (1.0 - a) * (body.knee_neutral - style["knee_stance"])
        knee_d = knee_d + a * (
            style["knee_loading"] * np.sin(np.pi * np.clip(us / 0.4, 0, 1)) ** 2
            + style["knee_preswing"] * smooth((us - style["preswing_start"])
                                               / (1.0 - style["preswing_start"])))
        off = qt.rotate(pelvis_q, g["hip_offset"])
        horiz2 = ((root_xz[:, 0] + off[:, 0] - ankle[:, 0]) ** 2
                  + (root_xz[:, 1] + off[:, 2] - ankle[:, 2]) ** 2)
        span = body.leg_span(knee_d)
        heights[side] = ankle[:, 1] + np.sqrt(np.maximum(span**2 - horiz2, 1e-6)) - off[:, 1]
    wr, wl = legs["right"].weight, legs["left"].weight
    wsum = np.maximum(wr + wl, 1e-9)
    design_y = (wr * heights["right"] + wl * heights["left"]) / wsum
    # the two legs' heights differ a little where the weight passes from one to the other:
    # smooth the design over ≈ 0.1 s (the reach limits below keep the feet exact)
    design_y = _gaussian_smooth(design_y, 0.05 * fps)
    # standing still (a = 0) the design is exactly the neutral height
    y = pelvis_heights(body, root_xz, pelvis_q, legs, design_y)
    root = np.stack([root_xz[:, 0], y, root_xz[:, 1]], axis=-1)
    for side, phase_off in (("right", 0.0), ("left", 0.5)):
        # a swinging foot trails inside the leg's reach; by heel strike (margin → 0) the
        # pelvis height already makes the foothold reachable, so the target is unchanged
        u = (c - phase_off) % 1.0
        s = np.clip((u - 0.6) / 0.4, 0.0, 1.0)
        margin = np.where(moving[side], 0.02 * (1.0 - smooth((s - 0.6) / 0.4)), 0.0)
        leg = legs[side]
        leg.ankle = np.where(moving[side][:, None],
                             within_reach(body, side, root, pelvis_q, leg.ankle, margin),
                             leg.ankle)
        # swing knee: the hip–ankle distance is drawn towards the leg span of a swing
        # flexion profile φ_sw(s) = φ_peak exp(−((s − 0.3)/0.32)²) (peak at s = 0.3, i.e.
        # 72 % of the cycle; 30° by s ≈ 0.57, near straight for heel strike), with a weight
        # that is zero, with zero slope, at toe-off and heel strike (footholds kept); the leg
        # is only ever shortened (drawing the foot towards the hip lifts it) ...
        b = swing_amp[side] * smooth(s / 0.1) * (1.0 - smooth((s - 0.55) / 0.3))
        phi_sw = style["knee_swing_peak"] * np.exp(-(((s - 0.3) / 0.28) ** 2))
        hip = root + qt.rotate(pelvis_q, body.leg[side]["hip_offset"])
        v = leg.ankle - hip
        d = np.linalg.norm(v, axis=-1)
        d_new = d + b * np.minimum(body.leg_span(phi_sw) - d, 0.0)  # only ever shorter
        ankle = hip + v * (d_new / np.maximum(d, 1e-12))[:, None]
        # ... and the foot's lowest point kept 1.5 cm above the floor (raising the ankle)
        low = np.minimum(qt.rotate(leg.foot, body.leg[side]["heel_local"])[:, 1],
                         qt.rotate(leg.foot, body.leg[side]["toe_local"])[:, 1])
        short = 0.015 - (ankle[:, 1] + low)
        ankle[:, 1] += b * smooth_relu(short, 0.01)
        leg.ankle = np.where(moving[side][:, None], ankle, leg.ankle)

    up = neutral_upper(n)
    osc = np.cos(two_pi_c)
    up.chest[:, 0] = a * style["lean"]
    up.chest[:, 1] = a * 1.5 * DEG * np.sin(two_pi_c - 0.6)
    up.chest[:, 2] = -a * style["thorax_rot"] * osc
    up.head[:, 2] = a * (style["thorax_rot"] - style["pelvis_rot"]) * osc
    up.head[:, 0] = -a * style["lean"] + a * 1.5 * DEG * np.cos(2 * two_pi_c)
    lag = 0.3
    for side in SIDES:
        # each arm swings forward with the opposite leg: right arm forward at c = 0.5
        sgn = 1.0 if side == "right" else -1.0
        swing = -sgn * np.cos(two_pi_c - lag)  # +1 forward extreme, −1 back
        theta = a * (style["arm_mid"] + style["arm_amp"] * swing)
        abd = 5 * DEG + a * 4 * DEG
        down = np.array([0.0, -1.0, 0.0])
        w = qt.rotate(mul(rx(-theta), rz(SIDE_SIGN[side] * abd)), down)
        up.arm_dir[side] = w
        up.arm_twist[side] = a * 4 * DEG * swing
        up.elbow[side] = 10 * DEG + a * (style["elbow_mid"] - 10 * DEG
                                          + style["elbow_amp"] * swing)
        up.pronation[side] = 20 * DEG + a * (style["pron_mid"] - 20 * DEG
                                              + style["pron_amp"] * swing)
    return assemble(body, pelvis_q, root, legs, up, path[-1, [0, 2]], float(h[-1]))


def gait_style(rng: np.random.Generator) -> dict[str, float]:
    """Per-subject gait parameters (radians / metres), drawn around typical adult values."""
    u = rng.uniform
    return {
        "midstance": u(0.19, 0.22),
        "pelvis_rot": u(4, 6) * DEG,
        "pelvis_obl": u(3, 5) * DEG,
        "pelvis_tilt": u(1, 3) * DEG,
        "sway": u(0.015, 0.025),
        "step_half_width": u(0.05, 0.07),
        "toe_out": u(4, 8) * DEG,
        "heel_strike_pitch": u(15, 19) * DEG,
        "toe_off_pitch": u(39, 43) * DEG,
        "swing_warp": u(1.2, 1.4),
        "lift": u(0.03, 0.04),
        "knee_stance": u(2.5, 4.0) * DEG,
        "knee_loading": u(15, 18) * DEG,
        "knee_preswing": u(20, 25) * DEG,
        "preswing_start": u(0.72, 0.76),
        "knee_swing_peak": u(57, 62) * DEG,
        "lean": u(2, 4) * DEG,
        "thorax_rot": u(5, 8) * DEG,
        "arm_mid": u(1, 4) * DEG,
        "arm_amp": u(16, 20) * DEG,
        "elbow_mid": u(25.5, 26) * DEG,
        "elbow_amp": u(14.5, 15) * DEG,
        "pron_mid": u(21, 24) * DEG,
        "pron_amp": u(8, 10) * DEG,
    }


def walk_heading(rng: np.random.Generator, duration: float) -> Callable[[np.ndarray], np.ndarray]:
    """A slowly wandering heading: two low-frequency sinusoids (≈ ±40°), held at the ends."""
    amp = rng.uniform(25, 40, size=2) * DEG
    period = rng.uniform(14, 26, size=2)
    phase = rng.uniform(0, 2 * np.pi, size=2)

    def heading(t: np.ndarray) -> np.ndarray:
        tt = np.clip(t, 1.5, max(duration - 1.5, 1.5))
        return sum(amp[i] * (np.sin(2 * np.pi * tt / period[i] + phase[i]) - np.sin(
            2 * np.pi * 1.5 / period[i] + phase[i])) for i in range(2))

    return heading
