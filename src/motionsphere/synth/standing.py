"""Standing motion on fixed footholds: the range-of-motion pieces and the jump.

:func:`standing_piece` keeps the feet on fixed footholds, stepping a foot to a new one,
rolling it onto its heel or toe, or turning it about the vertical through that heel or toe
(a pivot: that point stays where it is); :func:`rom_pieces` are the paper's range-of-motion
sequences and :func:`jump_piece` a counter-movement jump.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .. import quaternion as qt
from .body import (
    Body,
    LegTarget,
    Piece,
    Upper,
    arm_direction,
    assemble,
    neutral_upper,
    pelvis_heights,
)
from .curves import DEG, GRAVITY, SIDE_SIGN, SIDES, mul, rx, ry, rz, smooth, track


def standing_piece(body: Body, fps: float, duration: float, *,
                    pelvis: Sequence[tuple[float, Sequence[float]]] = ((0.0, (0,) * 6),),
                    upper: Callable[[np.ndarray, Upper], None] | None = None,
                    free: dict[str, tuple[float, float, Sequence]] | None = None,
                    steps: dict[str, Sequence[tuple[float, float, float, float]]] | None = None,
                    pitch: dict[str, Sequence[tuple[float, float]]] | None = None,
                    turn: dict[str, Sequence[tuple[float, float]]] | None = None,
                    flight: tuple[float, float] | None = None,
                    weight: Sequence[tuple[float, float]] = ((0.0, 0.5),)) -> Piece:
    """Standing motion on fixed footholds (range-of-motion pieces, lunge, jump).

    ``pelvis`` key frames ``(t, (forward, left, dy, yaw, tilt, obliquity))`` in metres/radians
    from the neutral stance; ``free[side] = (t0, t1, keys)`` lifts a leg off IK with angle key
    frames ``(t, (hip flex, abduction, axial, knee, dorsiflexion))`` (zero at t0 and t1);
    ``steps[side]`` moves a foot ``(t0, t1, Δforward, Δleft)`` to a new foothold (foot level,
    lifted); ``pitch[side]`` key frames roll a grounded foot on its toe (+) or heel (−);
    ``turn[side]`` key frames turn it about the vertical through that toe or heel (a pivot;
    change it only while the foot is rolled, so a flat foot never slides);
    ``flight = (t0, t1)``: both feet leave the floor, carried by the pelvis; ``weight`` key
    frames give the right foot's share of the weight.
    """
    n = max(int(round(duration * fps)), 2)
    t = np.arange(n) / fps
    pv = track(t, pelvis)
    pelvis_q = mul(ry(pv[:, 3]), rx(pv[:, 4]), rz(pv[:, 5]))
    root_xz = np.stack([pv[:, 1], pv[:, 0]], axis=-1)
    design_y = body.pelvis_height + pv[:, 2]
    neutral = body.neutral_feet()
    wr = track(t, weight)[:, 0]
    legs = {}
    for side in SIDES:
        g = body.leg[side]
        ankle = np.repeat(neutral[side][None], n, axis=0)
        grounded = np.ones(n, dtype=bool)
        reach = np.ones(n)
        for t0, t1, dfw, dlt in (steps or {}).get(side, ()):
            s = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
            move = np.array([dlt, 0.0, dfw])
            ankle = ankle + smooth(s)[:, None] * move
            ankle[:, 1] += 0.06 * np.sin(np.pi * s) ** 2
            inside = (t > t0) & (t < t1)
            grounded &= ~inside
            # the reach of a stepping foot limits the pelvis again as it comes down
            reach = np.where(inside, 1.0 - smooth(s / 0.3) + smooth((s - 0.5) / 0.5), reach)
        p = track(t, pitch.get(side, ((0.0, 0.0),)))[:, 0] if pitch else np.zeros(n)
        yaw = track(t, turn.get(side, ((0.0, 0.0),)))[:, 0] if turn else np.zeros(n)
        foot_q = mul(ry(yaw), rx(p), g["rest_foot"])
        # roll on the toe (p > 0) or heel (p < 0) of the current foothold, and pivot there
        piv_l = np.where((p < 0)[:, None], g["heel_local"], g["toe_local"])
        ankle = ankle + qt.rotate(g["rest_foot"], piv_l) - qt.rotate(foot_q, piv_l)
        if flight is not None:
            f0, f1 = flight
            air = (t > f0) & (t < f1)
            grounded &= ~air
            reach = np.where(air, 0.0, reach)
        legs[side] = LegTarget(ankle, foot_q, np.zeros((n, 3)), grounded, reach,
                                wr if side == "right" else 1.0 - wr)
        ref = qt.rotate(pelvis_q, np.array([1.0, 0.0, 0.0]))
        legs[side].ref = ref
    if flight is not None:
        f0, f1 = flight
        air = (t > f0) & (t < f1)
        y_to = np.interp(f0, t, design_y)
        for side in SIDES:
            legs[side].ankle[air, 1] += design_y[air] - y_to
    free_frames = {}
    for side, (t0, t1, keys) in (free or {}).items():
        # i0: the last frame at or before t0 (where the deltas are still exactly zero)
        i0 = max(int(np.searchsorted(t, t0, side="right")) - 1, 0)
        i1 = min(int(np.searchsorted(t, t1)), n - 1)
        ang = track(t, keys)
        free_frames[side] = (i0, i1, ang)
        legs[side].grounded[i0 + 1:i1] = False
        legs[side].reach[i0 + 1:i1] = 0.0
    y = pelvis_heights(body, root_xz, pelvis_q, legs, design_y)
    root = np.stack([root_xz[:, 0], y, root_xz[:, 1]], axis=-1)
    up = neutral_upper(n)
    if upper is not None:
        upper(t, up)
    for side in SIDES:  # a foot in the air carries no weight
        legs[side].weight = np.where(legs[side].grounded, legs[side].weight, 0.0)
    return assemble(body, pelvis_q, root, legs, up, np.zeros(2), 0.0, free_frames)


def _on_one_leg(body: Body, fps: float, k: float, side: str, duration: float,
                lift: Callable[[float, float], Sequence[tuple[float, Sequence[float]]]]) -> Piece:
    """Stand on the other foot and move ``side``'s leg off IK (a range-of-motion piece).

    The pelvis shifts 4.5 cm over the other foot, and the weight onto it, in the first ``k``
    seconds and back in the last; between t0 = 1.2 k and t1 = duration − 1.2 k the leg follows
    the key frames ``lift(t0, t1)`` (``free`` of :func:`standing_piece`, zero at t0 and t1).
    """
    other = "left" if side == "right" else "right"
    shift = 0.045 * SIDE_SIGN[other]
    T = duration
    pel = [(0.0, (0, 0, 0, 0, 0, 0)), (1.0 * k, (0, shift, -0.006, 0, 0, 0)),
           (T - 1.0 * k, (0, shift, -0.006, 0, 0, 0)), (T, (0, 0, 0, 0, 0, 0))]
    t0, t1 = 1.2 * k, T - 1.2 * k
    wr = 0.0 if side == "right" else 1.0
    return standing_piece(body, fps, T, pelvis=pel, free={side: (t0, t1, lift(t0, t1))},
                          weight=[(0.0, 0.5), (1.0 * k, wr), (T - 1.0 * k, wr), (T, 0.5)])


def rom_pieces(body: Body, fps: float, k: float) -> list[Piece]:
    """The paper's range-of-motion sequences (Figs. 4–8), time scaled by ``k``."""
    D = DEG
    pieces = []
    # -- knee bends, each leg (Fig. 1, 7): shift weight, lift, bend the knee twice, put down
    def knee_bends(t0: float, t1: float) -> list[tuple[float, tuple[float, ...]]]:
        return [(t0, (0, 0, 0, 0, 0)), (t0 + 0.8 * k, (20 * D, 0, 0, 40 * D, 20 * D)),
                (t0 + 1.8 * k, (8 * D, 0, 0, 105 * D, -10 * D)),
                (t0 + 2.8 * k, (10 * D, 0, 0, 50 * D, 0)),
                (t0 + 3.8 * k, (8 * D, 0, 0, 115 * D, -10 * D)),
                (t1 - 0.8 * k, (20 * D, 0, 0, 40 * D, 20 * D)), (t1, (0, 0, 0, 0, 0))]

    for side in SIDES:
        pieces.append(_on_one_leg(body, fps, k, side, 9.0 * k, knee_bends))

    # -- elbow bends from T-pose with supination (Fig. 6)
    def elbows(t: np.ndarray, up: Upper) -> None:
        for side in SIDES:
            ang = track(t, [(0.0, (5 * D, 90 * D, 0, 10 * D, 20 * D)),
                             (1.5 * k, (90 * D, 90 * D, 0, 5 * D, 0)),
                             (2.5 * k, (90 * D, 90 * D, 0, 140 * D, -60 * D)),
                             (3.5 * k, (90 * D, 90 * D, 0, 10 * D, 0)),
                             (4.5 * k, (90 * D, 90 * D, 60 * D, 135 * D, -70 * D)),
                             (5.5 * k, (90 * D, 90 * D, 0, 5 * D, 0)),
                             (7.0 * k, (5 * D, 90 * D, 0, 10 * D, 20 * D))])
            up.arm_dir[side] = arm_direction(side, ang[:, 0], ang[:, 1])
            up.arm_twist[side] = ang[:, 2]
            up.elbow[side] = ang[:, 3]
            up.pronation[side] = ang[:, 4]

    pieces.append(standing_piece(body, fps, 7.0 * k, upper=elbows))
    # -- lunge (Fig. 7): right foot forward, sink, rise, step back
    T = 8.0 * k
    pieces.append(standing_piece(
        body, fps, T,
        pelvis=[(0.0, (0, 0, 0, 0, 0, 0)), (0.6 * k, (-0.03, 0.03, -0.01, 0, 0, 0)),
                (1.8 * k, (0.30, 0.0, -0.10, 0, 0, 0)), (3.3 * k, (0.32, 0.0, -0.40, 0, 0, 0)),
                (4.3 * k, (0.32, 0.0, -0.40, 0, 0, 0)), (5.8 * k, (0.30, 0.0, -0.10, 0, 0, 0)),
                (7.2 * k, (-0.03, 0.03, -0.01, 0, 0, 0)), (T, (0, 0, 0, 0, 0, 0))],
        steps={"right": [(0.7 * k, 1.7 * k, 0.70, 0.0), (6.0 * k, 7.1 * k, -0.70, 0.0)]},
        pitch={"left": [(1.7 * k, 0.0), (3.3 * k, 40 * D), (4.3 * k, 40 * D), (5.9 * k, 0.0)]},
        weight=[(0.0, 0.5), (0.6 * k, 0.0), (1.8 * k, 0.7), (5.8 * k, 0.7), (7.1 * k, 0.0),
                (T, 0.5)]))
    # -- upper leg forward then lateral (Figs. 5, 8), each leg
    def forward_then_lateral(t0: float, t1: float) -> list[tuple[float, tuple[float, ...]]]:
        return [(t0, (0, 0, 0, 0, 0)), (t0 + 0.6 * k, (20 * D, 0, 0, 40 * D, 20 * D)),
                (t0 + 1.6 * k, (55 * D, 0, 0, 10 * D, 0)),
                (t0 + 2.4 * k, (20 * D, 0, 0, 40 * D, 20 * D)),
                (t0 + 3.2 * k, (5 * D, 40 * D, 0, 10 * D, 5 * D)),
                (t1 - 0.6 * k, (20 * D, 5 * D, 0, 40 * D, 20 * D)), (t1, (0, 0, 0, 0, 0))]

    for side in SIDES:
        pieces.append(_on_one_leg(body, fps, k, side, 8.0 * k, forward_then_lateral))

    # -- upper arm forward rotation (Fig. 4), each arm: raise forward to 160° and lower, then
    # a forward circle (a cone about a forward axis 55° up, never near the pole where the
    # shortest-arc swing would spin the arm about itself)
    def circles(t: np.ndarray, up: Upper) -> None:
        n = len(t)
        for i, side in enumerate(SIDES):
            t0 = i * 4.6 * k
            key = track(t, [(t0, (5 * D, 90 * D)), (t0 + 0.3 * k, (8 * D, 15 * D)),
                             (t0 + 1.2 * k, (160 * D, 15 * D)), (t0 + 2.0 * k, (5 * D, 15 * D)),
                             (t0 + 4.0 * k, (5 * D, 15 * D)), (t0 + 4.4 * k, (5 * D, 90 * D))])
            w = arm_direction(side, key[:, 0], key[:, 1])
            th = 2 * np.pi * smooth((t - t0 - 2.0 * k) / (2.0 * k))
            ax = arm_direction(side, np.full(n, 55 * D), np.full(n, 15 * D))
            e1 = arm_direction(side, np.full(n, 5 * D), np.full(n, 15 * D))
            e1 = e1 - np.sum(e1 * ax, -1, keepdims=True) * ax
            e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
            e2 = -SIDE_SIGN[side] * np.cross(ax, e1)
            w_circle = (np.cos(50 * D) * ax
                        + np.sin(50 * D) * (np.cos(th)[:, None] * e1 + np.sin(th)[:, None] * e2))
            on = ((t > t0 + 2.0 * k) & (t < t0 + 4.0 * k))[:, None]
            w = np.where(on, w_circle, w)
            up.arm_dir[side] = np.where((t < t0)[:, None], up.arm_dir[side], w)
            up.elbow[side] = track(t, [(t0, 10 * D), (t0 + 0.5 * k, 5 * D),
                                        (t0 + 4.0 * k, 5 * D), (t0 + 4.4 * k, 10 * D)])[:, 0]

    pieces.append(standing_piece(body, fps, 9.2 * k, upper=circles))
    return pieces


def jump_piece(body: Body, fps: float) -> Piece:
    """Counter-movement jump on the spot: crouch, push off on the toes, fly, land, recover."""
    D = DEG
    v0 = 1.4  # take-off speed, m/s → about 0.29 s of flight
    t_to = 1.6
    t_fl = 2 * v0 / GRAVITY
    t_ld = t_to + t_fl
    T = t_ld + 1.8
    n = int(round(T * fps))
    t = np.arange(n) / fps
    y_to = 0.03
    # before take-off: crouch then a push whose end speed matches v0 (cubic Hermite)
    keys = [(0.0, 0.0), (0.9, -0.16)]
    dy = track(t, keys)[:, 0]
    push = (t >= 0.9) & (t <= t_to)
    s = (t[push] - 0.9) / (t_to - 0.9)
    span = t_to - 0.9
    h00, h01, h11 = 2 * s**3 - 3 * s**2 + 1, -2 * s**3 + 3 * s**2, s**3 - s**2
    dy[push] = h00 * -0.16 + h01 * y_to + h11 * span * v0
    air = (t > t_to) & (t < t_ld)
    ta = t[air] - t_to
    dy[air] = y_to + v0 * ta - 0.5 * GRAVITY * ta**2
    land = t >= t_ld
    s = np.clip((t[land] - t_ld) / 0.9, 0, 1)
    # landing: absorb (Hermite from −v0 at y_to down to −0.12) then rise back to 0
    s1 = np.clip((t[land] - t_ld) / 0.35, 0, 1)
    first = t[land] - t_ld <= 0.35
    h00, h01, h10 = 2 * s1**3 - 3 * s1**2 + 1, -2 * s1**3 + 3 * s1**2, s1**3 - 2 * s1**2 + s1
    absorb = h00 * y_to + h01 * -0.12 + h10 * 0.35 * -v0
    rise = -0.12 + 0.12 * smooth((t[land] - t_ld - 0.35) / 1.2)
    dy[land] = np.where(first, absorb, rise)
    del s
    pelvis_track = np.stack([np.zeros(n), np.zeros(n), dy, np.zeros(n),
                             track(t, [(0.0, 0.0), (0.9, 12 * D), (t_to, 0.0),
                                        (t_ld + 0.3, 10 * D), (T, 0.0)])[:, 0], np.zeros(n)], 1)

    def arms(tt: np.ndarray, up: Upper) -> None:
        for side in SIDES:
            ang = track(tt, [(0.0, (5 * D, 10 * D)), (0.9, (45 * D, 40 * D)),
                              (t_to, (100 * D, 60 * D)), (t_ld + 0.3, (30 * D, 30 * D)),
                              (T, (5 * D, 10 * D))])
            up.arm_dir[side] = arm_direction(side, ang[:, 0], np.full(len(tt), 10 * D))
            up.elbow[side] = ang[:, 1]

    # the pelvis track is given per frame: feed it as dense key frames
    pel_keys = list(zip(t.tolist(), pelvis_track.tolist(), strict=True))
    toe = [(0.0, 0.0), (1.0, 0.0), (t_to, 35 * D), (t_ld, 20 * D), (t_ld + 0.15, 0.0)]
    return standing_piece(body, fps, T, pelvis=pel_keys, upper=arms,
                           pitch={"right": toe, "left": toe}, flight=(t_to, t_ld + 1e-9))
