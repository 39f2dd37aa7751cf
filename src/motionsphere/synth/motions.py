"""The motions the generator knows, built into one admissible ground truth.

Built from relative orientations (``Motion.from_local``) that are admissible by construction:

* knees are hinges, ``q_rel = rot(ĥ, φ) · Q_rest`` with φ in [0°, 150°] (no lateral swing,
  no twist) in ``rom`` and ``mixed``; in the realistic ``walk`` and ``acting`` they flex
  about the same ĥ from the person's own straight-knee direction, a few degrees outwards of
  the skeleton's zero and a little more under load (:meth:`~.body.Body.set_knee_zero`), as the
  optical truth of a real walk shows;
* elbows are hinge + pronation, ``q_rel = rot(ĥ, φ) · Q_rest · rot(v̂, τ)``, |τ| ≤ 90°
  (paper §II, §VI);
* hips and shoulders are ball joints inside a human range, spine and neck move a little, the
  ankles are ball joints.

Legs are solved by analytic two-bone inverse kinematics from where the feet must be, so a
supporting foot never slides: during stance the foot rolls over its heel (loading), lies flat,
then rolls over its toe (push-off) — the contact point it rolls on is a fixed point on the floor
(y = 0) and the ankle follows from it.  The pelvis height comes from the stance leg: given the
knee flexion the stance phase should have, the hip lies at the bone-vector distance
``|L_thigh v̂ + L_shank rot(ĥ, φ) v̂|`` above the (fixed) ankle; in double support the two
legs' heights are blended by the weight each carries, and the pelvis is lowered (smoothly)
wherever a foot on the floor would otherwise be out of reach, so the IK always closes.  The
horizontal pelvis path integrates the walking speed along a slowly turning heading; footholds
are laid along it.  ``truth.motion.channels["support"]`` (T,) says which foot carries the body
(0 right, 1 left, −1 none) and ``channels["contact"]`` (T, 2) which feet touch the floor.
Standing pieces (range of motion, side steps, pivots, kick, crouch) keep the feet on fixed
footholds, stepping a foot to a new one, rolling it onto its heel or toe, or turning it
about the vertical through that heel or toe (a pivot: that point stays where it is).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .. import quaternion as qt
from ..kinematics import contact_points
from ..motion import Motion
from .body import Body, Piece
from .curves import DEG, SIDES, ry, smooth
from .gait import gait_piece, gait_style, walk_heading
from .standing import jump_piece, rom_pieces, standing_piece

#: Motions :func:`~motionsphere.synth.synthesize` knows.
MOTIONS: tuple[str, ...] = ("walk", "rom", "mixed", "acting")

#: Motions whose person has knees of their own zero (:data:`KNEE_ZERO_OFFSET_DEG`): the
#: realistic ones.  ``rom`` and ``mixed`` keep the skeleton's strict hinge (the paper's
#: range-of-motion figures).
_OWN_KNEE_ZERO = ("walk", "acting")

#: Range (degrees) of the per-subject lateral offset of the straight knee from the
#: skeleton's hinge zero (valgus); a real walk's optical truth shows about 4°.
KNEE_ZERO_OFFSET_DEG = (3.0, 4.5)

#: Range (degrees) of the further valgus of a knee that carries the whole body weight.
KNEE_LAXITY_DEG = (2.0, 3.0)


def _acting_pieces(body: Body, fps: float, rng: np.random.Generator, style: dict[str, float],
                   speed: float, cadence: float) -> tuple[list[Piece], list[tuple[float, float,
                                                                               str, str]]]:
    """Turns, steps and pivots of an acting take, and the pivots' times.

    A few steps forward, a turn on the spot (≈ 180°), side steps to the right and back,
    walking backwards, a pivot on the right toe and one on the left heel (≈ 45° out and
    back), a kick, a crouch.  Returns the pieces and ``(t0, t1, side, point)`` of every
    pivot, seconds from the start of its piece list.
    """
    D = DEG
    pieces: list[Piece] = []
    pivots: list[tuple[float, float, str, str]] = []
    pieces.append(gait_piece(body, fps, 5.0, speed, lambda t: 0.0 * t, cadence, style))
    turn = rng.choice([-1.0, 1.0]) * rng.uniform(160, 200) * D

    def on_spot(t: np.ndarray, total: float = turn) -> np.ndarray:
        return total * smooth((t - 1.0) / 3.0)

    pieces.append(gait_piece(body, fps, 5.0, 0.1, on_spot, 1.1, style, ramp=0.6,
                              lift_scale=0.6))
    # side steps: right foot out, left follows; then back (Δleft < 0 is to the right)
    w = 0.3
    pieces.append(standing_piece(
        body, fps, 6.0,
        pelvis=[(0.0, (0, 0, 0, 0, 0, 0)), (0.9, (0, 0.04, -0.005, 0, 0, 0)),
                (1.8, (0, -w / 2 - 0.04, -0.01, 0, 0, 0)), (2.8, (0, -w / 2, -0.01, 0, 0, 0)),
                (3.5, (0, -w / 2 + 0.04, -0.005, 0, 0, 0)),
                (4.4, (0, -0.04, -0.01, 0, 0, 0)), (5.6, (0, 0, 0, 0, 0, 0))],
        steps={"right": [(1.0, 1.6, 0.0, -w), (3.6, 4.2, 0.0, w)],
               "left": [(2.0, 2.6, 0.0, -w), (4.6, 5.2, 0.0, w)]},
        weight=[(0.0, 0.5), (0.9, 0.0), (1.7, 1.0), (2.7, 1.0), (3.5, 0.0), (4.3, 1.0),
                (5.3, 1.0), (5.9, 0.5)]))
    # walking backwards: flat-footed short steps
    back = dict(style, heel_strike_pitch=3 * D, toe_off_pitch=8 * D, knee_swing_peak=45 * D)
    pieces.append(gait_piece(body, fps, 5.0, -0.6, lambda t: 0.0 * t, cadence, back))
    # pivots: on the right toe (heel up), then on the left heel (toe up), out and back
    a_toe = rng.uniform(40, 50) * D
    a_heel = rng.uniform(35, 45) * D
    t_piece = sum(len(p.root) for p in pieces) / fps
    pivots += [(t_piece + 1.4, t_piece + 3.4, "right", "toe"),
               (t_piece + 5.2, t_piece + 7.2, "left", "heel")]
    pieces.append(standing_piece(
        body, fps, 8.4,
        pelvis=[(0.0, (0, 0, 0, 0, 0, 0)), (0.8, (0, -0.03, -0.005, 0, 0, 0)),
                (2.4, (0, -0.03, -0.01, 0.4 * a_toe, 0, 0)), (3.4, (0, -0.03, -0.005, 0, 0, 0)),
                (4.4, (0, 0.03, -0.005, 0, 0, 0)),
                (6.2, (0, 0.03, -0.01, -0.4 * a_heel, 0, 0)), (7.2, (0, 0.03, -0.005, 0, 0, 0)),
                (8.2, (0, 0, 0, 0, 0, 0))],
        pitch={"right": [(0.8, 0.0), (1.4, 25 * D), (3.4, 25 * D), (4.0, 0.0)],
               "left": [(4.6, 0.0), (5.2, -20 * D), (7.2, -20 * D), (7.8, 0.0)]},
        turn={"right": [(1.4, 0.0), (2.4, a_toe), (3.4, 0.0)],
              "left": [(5.2, 0.0), (6.2, -a_heel), (7.2, 0.0)]},
        weight=[(0.0, 0.5), (0.8, 0.8), (3.6, 0.8), (4.4, 0.2), (7.4, 0.2), (8.4, 0.5)]))
    # a kick with the right leg (weight on the left)
    T, t0, t1 = 4.0, 1.0, 3.0
    kick = [(t0, (0, 0, 0, 0, 0)), (t0 + 0.4, (25 * D, 0, 0, 45 * D, 20 * D)),
            (t0 + 0.8, (50 * D, 0, 0, 70 * D, 15 * D)), (t0 + 1.1, (75 * D, 0, 0, 10 * D, 10 * D)),
            (t0 + 1.5, (40 * D, 0, 0, 60 * D, 15 * D)), (t1, (0, 0, 0, 0, 0))]
    pieces.append(standing_piece(
        body, fps, T,
        pelvis=[(0.0, (0, 0, 0, 0, 0, 0)), (0.9, (0, 0.045, -0.006, 0, 0, 0)),
                (T - 0.9, (0, 0.045, -0.006, 0, 0, 0)), (T, (0, 0, 0, 0, 0, 0))],
        free={"right": (t0, t1, kick)}, weight=[(0.0, 0.5), (0.9, 0.0), (T - 0.9, 0.0), (T, 0.5)]))
    # a crouch: pelvis down and back, trunk leaning forward
    pieces.append(standing_piece(
        body, fps, 5.0,
        pelvis=[(0.0, (0, 0, 0, 0, 0, 0)), (1.6, (-0.12, 0, -0.38, 0, 25 * D, 0)),
                (3.0, (-0.12, 0, -0.38, 0, 25 * D, 0)), (4.6, (0, 0, 0, 0, 0, 0))]))
    return pieces, pivots


def _compose(pieces: Sequence[Piece], body: Body) -> tuple[np.ndarray, np.ndarray,
                                                               np.ndarray, np.ndarray]:
    """Place pieces one after the other (each starts where and how the last one ended)."""
    locals_, roots, grounded, weight = [], [], [], []
    yaw, origin = 0.0, np.zeros(2)
    pel = body.idx["pelvis"]
    for p in pieces:
        q = ry(np.array(yaw))
        local = p.local.copy()
        local[:, pel] = qt.multiply(q, local[:, pel])
        root = qt.rotate(q, p.root)
        root[:, 0] += origin[0]
        root[:, 2] += origin[1]
        locals_.append(local)
        roots.append(root)
        grounded.append(p.grounded)
        weight.append(p.weight)
        end = qt.rotate(q, np.array([p.end_xz[0], 0.0, p.end_xz[1]]))
        origin = origin + end[[0, 2]]
        yaw += p.end_yaw
    local = qt.make_continuous(np.concatenate(locals_))
    return local, np.concatenate(roots), np.concatenate(grounded), np.concatenate(weight)


def build_truth(motion: str, seconds: float, fps: float, rng: np.random.Generator,
                 body: Body, info: dict[str, object], own_knee_zero: bool = True
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    n_target = max(int(round(seconds * fps)), 1)
    style = gait_style(rng)
    cadence = rng.uniform(1.0, 1.05)
    speed = rng.uniform(1.22, 1.32)
    if motion in _OWN_KNEE_ZERO and own_knee_zero:
        body.set_knee_zero(rng.uniform(*KNEE_ZERO_OFFSET_DEG) * DEG,
                           rng.uniform(*KNEE_LAXITY_DEG) * DEG)
    seconds_f = n_target / fps + 1.0 / fps
    pieces: list[Piece] = []
    if motion == "walk":
        dur = max(seconds_f, 2.0)
        pieces.append(gait_piece(body, fps, dur, speed, walk_heading(rng, dur), cadence,
                                  style))
    elif motion == "rom":
        k = float(np.clip(seconds_f / 58.2, 0.6, 1.0))  # 58.2 s: the pieces at k = 1
        total = 0.0
        while total < seconds_f:
            for p in rom_pieces(body, fps, k):
                pieces.append(p)
                total += len(p.root) / fps
    elif motion == "mixed":
        k = float(np.clip(seconds_f / 90.0, 0.6, 1.0))
        rom = rom_pieces(body, fps, k)
        turn = rng.choice([-1.0, 1.0]) * rng.uniform(80, 100) * DEG

        def pivot(t: np.ndarray, total: float = turn) -> np.ndarray:
            return total * smooth((t - 1.2) / 2.6)

        fixed = [rom[0], rom[2], gait_piece(body, fps, 5.0, 0.12, pivot, 1.1, style,
                                             ramp=0.6, lift_scale=0.6),
                 rom[3], jump_piece(body, fps), rom[1], rom[6]]
        fixed_s = sum(len(p.root) for p in fixed) / fps
        walk_s = max((seconds_f - fixed_s) / 2.0, 6.0)
        w1 = gait_piece(body, fps, walk_s, speed, walk_heading(rng, walk_s), cadence, style)
        w2 = gait_piece(body, fps, walk_s, speed, walk_heading(rng, walk_s), cadence, style)
        # knee bend, turn on the spot and jump come first so that a short capture has them
        knee_r, elbows, turn_p, lunge, jump, knee_l, arms = fixed
        pieces = [w1, knee_r, turn_p, jump, w2, lunge, elbows, knee_l, arms]
    elif motion == "acting":
        walk_s = 0.0
        while True:
            pieces, pivots = _acting_pieces(body, fps, rng, style, speed, cadence)
            if walk_s:  # fill a longer take with walking at the end
                pieces.append(gait_piece(body, fps, walk_s, speed,
                                          walk_heading(rng, walk_s), cadence, style))
            total = sum(len(p.root) for p in pieces) / fps
            if total >= seconds_f:
                break
            walk_s = max(seconds_f - total + 1.0, 6.0)
        info["pivots"] = [(int(round(a * fps)), int(round(b * fps)), side, point)
                          for a, b, side, point in pivots if b * fps < n_target]
    else:  # pragma: no cover - checked by synthesize
        raise ValueError(motion)
    local, root, grounded, weight = _compose(pieces, body)
    return (local[:n_target], root[:n_target], grounded[:n_target], weight[:n_target])


def foot_contacts(truth: Motion, joints: np.ndarray, body: Body) -> dict[str, dict]:
    return {
        side: contact_points(truth.orientations, body.sk, joints, body.leg[side]["foot"])
        for side in SIDES
    }
