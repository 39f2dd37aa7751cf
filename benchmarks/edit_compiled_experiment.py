"""Experiment (issue 8): would a compiled per-frame kernel of the edit reach 2 M frames/s?

Measures, does not adopt: numba is not a dependency of motionsphere and this script installs
nothing.  Put numba on the path yourself, outside the project venv, e.g.::

    pip install --target /tmp/numba_pkgs numba     # then remove its numpy copy, or keep it
    PYTHONPATH=/tmp/numba_pkgs .venv/bin/python benchmarks/edit_compiled_experiment.py

Without numba it prints one line and exits 0.

Three ``@njit(fastmath=False, parallel=False)`` kernels of the SAME edit as
:func:`motionsphere.edit.edit_pair_reference` (module docstring of ``motionsphere.edit``, steps
1–4: parent twist γ = α_eff ψ, the near-extension fade, flexion projection and clamp, forearm
twist limit for the elbow, input hemisphere, untwisted parents keep their input bits, missing
samples pass through), one loop over frames, the four limb pairs inside, report arrays filled:

* ``trig``: a line-by-line transcription of the reference with scalar ``math`` trig
  (4 atan2, asin, ~10 sin/cos per pair and frame, like ``stream.PairKernel``).
* ``notrig``: the maths of the numpy fast path (``edit._edit_block``) — unnormalized q_rel
  (ŵ |q_rel|² = M(q_rel) v̂_c), hinge and forearm half-angles from (ρ + X, Y) without forming
  the angle, limits compared through precomputed cos/sin — plus what only a scalar loop can
  do: branch on the fade.  Outside the fade band (φ_s ≤ φ₀ or ≥ φ₁, decided by cross products
  against precomputed (cos φ₀, sin φ₀), (cos φ₁, sin φ₁)) no atan2 of φ_s is needed; with
  α_eff = 0 the parent is untouched and sin θ cos ψ = ŵ·n̂; with α_eff = 1 the rotation by
  γ = ψ is (cos ψ/2, sin ψ/2) ∝ (ρ + ŵ·n̂, ŵ·ĥ) and the remainder is 0.  What is left per pair
  and frame: asin (β, for the report), atan2 (ψ, for the report's γ) when α_eff > 0, and in
  the band one atan2 and two tan.
* ``const``: ``notrig`` with the skeleton's constants compiled in: its source is generated
  with the exact-zero terms of the axis-aligned products left out (fastmath=False forbids the
  compiler to drop x·0.0), written to a file named by its hash so that ``cache=True`` works.

Also timed, not verified: a copy-only loop (the memory floor), and ``notrig``/``const``
writing into arrays allocated once (the kernel without the page faults of a fresh output).

All three are checked against ``edit_orientations`` (outputs and every report array) to 1e-9 on
10⁵ frames of ``benchmarking.walk_orientations`` with some missing samples, at α = 1 and 0.5,
then timed on 10⁶ frames (α = 1) against the numpy kernel in the same process, interleaved,
median of 5, ``process_time`` and wall.  Compile time is measured in three fresh subprocesses
(``--compile-probe``): numba import and the first call of each kernel without cache, with a
cold ``cache=True`` cache (compiles and writes it) and with the warm cache (loads it).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

try:
    _t_import = time.perf_counter()
    import numba
    IMPORT_S = time.perf_counter() - _t_import
except ImportError:  # pragma: no cover - the normal case in the project venv
    print("numba is not importable: edit_compiled_experiment skipped (it is an experiment, "
          "see its docstring)")
    sys.exit(0)

import numpy as np

from motionsphere.benchmarking import walk_orientations
from motionsphere.edit import DEFAULT_CONDITIONING, edit_orientations
from motionsphere.skeleton import JointKind, Skeleton, totalcapture_skeleton

CACHE = os.environ.get("EDIT_EXPERIMENT_CACHE") == "1"
#: numba's default error model ("python") tests every float division for zero to raise
#: ZeroDivisionError; "numpy" gives IEEE inf/NaN like the numpy kernel (not fastmath).
ERROR_MODEL = os.environ.get("EDIT_EXPERIMENT_ERROR_MODEL", "numpy")
jit = numba.njit(cache=CACHE, fastmath=False, parallel=False, nogil=True,
                 error_model=ERROR_MODEL)

# per-pair float parameters (columns of FPAR)
(V_P, V_C, D0, H, N, Q_REST) = (0, 3, 6, 9, 12, 15)
(LO, HI, C_LO, C_SCALE, ALPHA, T_LO, T_HI, C_SPAN) = range(19, 27)
(COS_LO2, SIN_LO2, COS_HI2, SIN_HI2, COS_TLO2, SIN_TLO2, COS_THI2, SIN_THI2,
 COS_CLO, SIN_CLO, COS_CHI, SIN_CHI) = range(27, 39)
NF = 39


def pair_parameters(skeleton: Skeleton, alpha: float,
                    conditioning: tuple[float, float] = DEFAULT_CONDITIONING
                    ) -> tuple[np.ndarray, np.ndarray]:
    """(P, NF) float and (P, 3) int (i_p, i_c, twist) parameters of the limb pairs."""
    lo_c, hi_c = conditioning
    # the fade-band shortcut compares angles by cross products: valid for 0 ≤ φ₀ < φ₁ < π
    assert 0.0 <= lo_c < hi_c < math.pi
    fpar = np.zeros((len(skeleton.limb_pairs), NF))
    ipar = np.zeros((len(skeleton.limb_pairs), 3), dtype=np.int64)
    for k, (parent, child) in enumerate(skeleton.limb_pairs):
        seg = skeleton[child]
        i_p, i_c = skeleton.index(parent), skeleton.index(child)
        d0, h, n = skeleton.hinge_frame(child)
        lo, hi = (float(x) for x in seg.flexion_range)
        t_lo, t_hi = (float(x) for x in seg.twist_range)
        assert -math.pi < lo < hi < math.pi and -math.pi <= t_lo <= t_hi <= math.pi
        f = fpar[k]
        f[V_P:V_P + 3] = skeleton.bone_axes[i_p]
        f[V_C:V_C + 3] = skeleton.bone_axes[i_c]
        f[D0:D0 + 3], f[H:H + 3], f[N:N + 3] = d0, h, n
        f[Q_REST:Q_REST + 4] = skeleton.rest_relative(child)
        f[LO], f[HI], f[T_LO], f[T_HI] = lo, hi, t_lo, t_hi
        f[C_LO], f[C_SPAN], f[C_SCALE] = lo_c, hi_c - lo_c, 1.0 / (hi_c - lo_c)
        f[ALPHA] = alpha
        for at, angle in ((COS_LO2, lo / 2), (COS_HI2, hi / 2), (COS_TLO2, t_lo / 2),
                          (COS_THI2, t_hi / 2), (COS_CLO, lo_c), (COS_CHI, hi_c)):
            f[at], f[at + 1] = math.cos(angle), math.sin(angle)
        ipar[k] = i_p, i_c, int(seg.kind == JointKind.HINGE_TWIST)
    return fpar, ipar


# ------------------------------------------------------------------------ scalar helpers
@jit
def qmul(aw, ax, ay, az, bw, bx, by, bz):
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


@jit
def is_missing(w, x, y, z):
    return (w != w or x != x or y != y or z != z
            or (w == 0.0 and x == 0.0 and y == 0.0 and z == 0.0))


@jit
def write_missing(k, t, gamma, lateral, weight, hyper, clamped, limited, missing):
    gamma[k, t] = 0.0
    weight[k, t] = 0.0
    lateral[k, t] = np.nan
    hyper[k, t] = clamped[k, t] = limited[k, t] = False
    missing[k, t] = True


# ------------------------------------------------------- kernel 1: transcribed, scalar trig
@jit
def edit_trig(src, out, fpar, ipar, gamma_o, lateral_o, weight_o, hyper_o, clamped_o,
              limited_o, missing_o):
    sin, cos, atan2 = math.sin, math.cos, math.atan2
    n_frames, n_seg = src.shape[0], src.shape[1]
    for t in range(n_frames):
        for s in range(n_seg):
            for j in range(4):
                out[t, s, j] = src[t, s, j]
        for k in range(fpar.shape[0]):
            f = fpar[k]
            i_p, i_c, twist = ipar[k, 0], ipar[k, 1], ipar[k, 2]
            p0, p1, p2, p3 = src[t, i_p, 0], src[t, i_p, 1], src[t, i_p, 2], src[t, i_p, 3]
            c0, c1, c2, c3 = src[t, i_c, 0], src[t, i_c, 1], src[t, i_c, 2], src[t, i_c, 3]
            if is_missing(p0, p1, p2, p3) or is_missing(c0, c1, c2, c3):
                write_missing(k, t, gamma_o, lateral_o, weight_o, hyper_o, clamped_o,
                              limited_o, missing_o)
                continue
            s_ = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2 + p3 * p3)
            pw, px, py, pz = p0 / s_, p1 / s_, p2 / s_, p3 / s_
            s_ = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2 + c3 * c3)
            cw, cx, cy, cz = c0 / s_, c1 / s_, c2 / s_, c3 / s_
            # q_rel = R_p⁻¹ R_c; ŵ = q_rel v̂_c q_rel⁻¹ (eq. 1)
            rw, rx, ry, rz = qmul(pw, -px, -py, -pz, cw, cx, cy, cz)
            vx, vy, vz = f[V_C], f[V_C + 1], f[V_C + 2]
            tx = 2.0 * (ry * vz - rz * vy)
            ty = 2.0 * (rz * vx - rx * vz)
            tz = 2.0 * (rx * vy - ry * vx)
            wx = vx + rw * tx + (ry * tz - rz * ty)
            wy = vy + rw * ty + (rz * tx - rx * tz)
            wz = vz + rw * tz + (rx * ty - ry * tx)
            wd = wx * f[D0] + wy * f[D0 + 1] + wz * f[D0 + 2]
            wh = wx * f[H] + wy * f[H + 1] + wz * f[H + 2]
            wn = wx * f[N] + wy * f[N + 1] + wz * f[N + 2]
            psi = atan2(wh, wn)
            theta = atan2(math.hypot(wh, wn), wd)
            sagittal = atan2(wn, wd)
            x = (sagittal - f[C_LO]) / f[C_SPAN]
            x = 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)
            weight = f[ALPHA] * (x * x * (3.0 - 2.0 * x))
            gamma = weight * psi
            half = 0.5 * gamma
            sh = sin(half)
            qw, qx, qy, qz = qmul(pw, px, py, pz, cos(half), sh * f[V_P], sh * f[V_P + 1],
                                  sh * f[V_P + 2])
            flexion = atan2(sin(theta) * cos(psi - gamma), cos(theta))
            hyper = flexion < f[LO]
            over = flexion > f[HI]
            flexion = f[LO] if hyper else (f[HI] if over else flexion)
            half = 0.5 * flexion
            sh = sin(half)
            hw, hx, hy, hz = qmul(cos(half), sh * f[H], sh * f[H + 1], sh * f[H + 2],
                                  f[Q_REST], f[Q_REST + 1], f[Q_REST + 2], f[Q_REST + 3])
            limited = False
            if twist:
                aw, ax, ay, az = qmul(qw, -qx, -qy, -qz, cw, cx, cy, cz)
                ew, ex, ey, ez = qmul(hw, -hx, -hy, -hz, aw, ax, ay, az)
                proj = ex * vx + ey * vy + ez * vz
                a = 2.0 * atan2(proj, ew)
                tau = atan2(sin(a), cos(a))  # (-π, π], like qt.twist_angle
                below, above = tau < f[T_LO], tau > f[T_HI]
                limited = below or above
                tau = f[T_LO] if below else (f[T_HI] if above else tau)
                half = 0.5 * tau
                sh = sin(half)
                hw, hx, hy, hz = qmul(hw, hx, hy, hz, cos(half), sh * vx, sh * vy, sh * vz)
            nw, nx, ny, nz = qmul(qw, qx, qy, qz, hw, hx, hy, hz)
            if gamma == 0.0:  # an untwisted parent keeps its input bits
                for j in range(4):
                    out[t, i_p, j] = src[t, i_p, j]
            else:
                sg = -1.0 if qw * pw + qx * px + qy * py + qz * pz < 0.0 else 1.0
                out[t, i_p, 0], out[t, i_p, 1] = sg * qw, sg * qx
                out[t, i_p, 2], out[t, i_p, 3] = sg * qy, sg * qz
            sg = -1.0 if nw * cw + nx * cx + ny * cy + nz * cz < 0.0 else 1.0
            out[t, i_c, 0], out[t, i_c, 1] = sg * nw, sg * nx
            out[t, i_c, 2], out[t, i_c, 3] = sg * ny, sg * nz
            gamma_o[k, t] = gamma
            lateral_o[k, t] = math.asin(-1.0 if wh < -1.0 else (1.0 if wh > 1.0 else wh))
            weight_o[k, t] = weight
            hyper_o[k, t] = hyper and theta > 1e-9
            clamped_o[k, t] = over
            limited_o[k, t] = limited
            missing_o[k, t] = False


# ----------------------------------------------- kernel 2: no scalar trig where avoidable
@jit
def edit_notrig(src, out, fpar, ipar, gamma_o, lateral_o, weight_o, hyper_o, clamped_o,
                limited_o, missing_o):
    n_frames, n_seg = src.shape[0], src.shape[1]
    for t in range(n_frames):
        for s in range(n_seg):
            for j in range(4):
                out[t, s, j] = src[t, s, j]
        for k in range(fpar.shape[0]):
            f = fpar[k]
            i_p, i_c, twist = ipar[k, 0], ipar[k, 1], ipar[k, 2]
            p0, p1, p2, p3 = src[t, i_p, 0], src[t, i_p, 1], src[t, i_p, 2], src[t, i_p, 3]
            c0, c1, c2, c3 = src[t, i_c, 0], src[t, i_c, 1], src[t, i_c, 2], src[t, i_c, 3]
            np2 = p0 * p0 + p1 * p1 + p2 * p2 + p3 * p3
            k2 = np2 * (c0 * c0 + c1 * c1 + c2 * c2 + c3 * c3)  # |q_rel|²
            if not k2 > 0.0:  # NaN or an all-zero sample: missing, passed through
                write_missing(k, t, gamma_o, lateral_o, weight_o, hyper_o, clamped_o,
                              limited_o, missing_o)
                continue
            if k2 == np.inf:  # non-finite input comes out NaN, as in the reference
                for j in range(4):
                    out[t, i_p, j] = out[t, i_c, j] = np.nan
                gamma_o[k, t] = weight_o[k, t] = lateral_o[k, t] = np.nan
                hyper_o[k, t] = clamped_o[k, t] = limited_o[k, t] = missing_o[k, t] = False
                continue
            # unnormalized q_rel = R_p⁻¹ R_c; W = M(q_rel) v̂_c = |q_rel|² ŵ (eq. 1)
            rw, rx, ry, rz = qmul(p0, -p1, -p2, -p3, c0, c1, c2, c3)
            vx, vy, vz = f[V_C], f[V_C + 1], f[V_C + 2]
            sc = rw * rw - rx * rx - ry * ry - rz * rz
            dv = 2.0 * (rx * vx + ry * vy + rz * vz)
            rw2 = rw + rw
            wx = sc * vx + dv * rx + rw2 * (ry * vz - rz * vy)
            wy = sc * vy + dv * ry + rw2 * (rz * vx - rx * vz)
            wz = sc * vz + dv * rz + rw2 * (rx * vy - ry * vx)
            wd = wx * f[D0] + wy * f[D0 + 1] + wz * f[D0 + 2]
            wh = wx * f[H] + wy * f[H + 1] + wz * f[H + 2]
            wn = wx * f[N] + wy * f[N + 1] + wz * f[N + 2]
            b_ = wh / k2
            lateral_o[k, t] = math.asin(-1.0 if b_ < -1.0 else (1.0 if b_ > 1.0 else b_))
            rperp = math.sqrt(wh * wh + wn * wn)  # sin θ, times |q_rel|²
            # the fade x = (φ_s − φ₀)/(φ₁ − φ₀) clipped, φ_s = atan2(ŵ·n̂, ŵ·d0): outside
            # the band decided by the sign of (cos φ, sin φ) × (ŵ·d0, ŵ·n̂)
            if wn > 0.0:
                if wn * f[COS_CHI] - wd * f[SIN_CHI] >= 0.0:
                    x = 1.0
                elif wn * f[COS_CLO] - wd * f[SIN_CLO] <= 0.0:
                    x = 0.0
                else:
                    x = (math.atan2(wn, wd) - f[C_LO]) * f[C_SCALE]
                    x = 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)
            elif wn < 0.0:
                x = 0.0
            else:  # ŵ·n̂ = ±0 exactly: φ_s = ±0 or ±π
                x = (math.atan2(wn, wd) - f[C_LO]) * f[C_SCALE]
                x = 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)
            weight = x * x * (3.0 - (x + x))
            if f[ALPHA] != 1.0:
                weight *= f[ALPHA]
            # γ = α_eff ψ, rot(v̂_p, γ) = (cg, sg v̂_p); y = sin θ cos(ψ − γ) (times |q_rel|²)
            if weight == 0.0:
                gamma, cg, sg, y = 0.0, 1.0, 0.0, wn  # sin θ cos ψ = ŵ·n̂
            elif weight == 1.0:  # γ = ψ (here ŵ·n̂ > 0): half-angle of (ŵ·n̂, ŵ·ĥ), remainder 0
                gamma = math.atan2(wh, wn)
                cg = rperp + wn
                inv = 1.0 / math.sqrt(cg * cg + wh * wh)
                cg *= inv
                sg = wh * inv
                y = rperp
            else:
                psi = math.atan2(wh, wn)
                gamma = weight * psi
                tq = math.tan(0.25 * gamma)
                d = 1.0 / (1.0 + tq * tq)
                cg, sg = (1.0 - tq * tq) * d, (tq + tq) * d
                tq = math.tan(0.5 * (psi - gamma))
                tq *= tq
                y = rperp * (1.0 - tq) / (1.0 + tq)
            # hinge rot(ĥ, φ'), φ' = atan2(y, ŵ·d0): (cos φ'/2, sin φ'/2) ∝ (ρ + ŵ·d0, y)
            ch = math.sqrt(y * y + wd * wd) + wd
            n2 = ch * ch + y * y
            if n2 == 0.0:  # ŵ = ±ĥ exactly or ŵ = −d0 with y = ±0: take the angle
                flexion = math.atan2(y, wd)
                hyper, over = flexion < f[LO], flexion > f[HI]
                half = 0.5 * (f[LO] if hyper else (f[HI] if over else flexion))
                ch, sh = math.cos(half), math.sin(half)
            else:
                inv = 1.0 / math.sqrt(n2)
                ch *= inv
                sh = y * inv
                hyper = sh * f[COS_LO2] < ch * f[SIN_LO2]  # φ'/2 < lo/2, both in (−90°, 90°]
                over = sh * f[COS_HI2] > ch * f[SIN_HI2]
                if hyper:
                    ch, sh = f[COS_LO2], f[SIN_LO2]
                elif over:
                    ch, sh = f[COS_HI2], f[SIN_HI2]
            hw, hx, hy, hz = qmul(ch, sh * f[H], sh * f[H + 1], sh * f[H + 2],
                                  f[Q_REST], f[Q_REST + 1], f[Q_REST + 2], f[Q_REST + 3])
            limited = False
            if twist:  # forearm twist of rot(ĥ, φ')⁻¹ rot(v̂_p, γ)⁻¹ q_rel, limited
                aw, ax, ay, az = qmul(cg, -sg * f[V_P], -sg * f[V_P + 1], -sg * f[V_P + 2],
                                      rw, rx, ry, rz)
                ew, ex, ey, ez = qmul(hw, -hx, -hy, -hz, aw, ax, ay, az)
                rs = ex * vx + ey * vy + ez * vz
                a = abs(ew)
                b = -rs if ew < 0.0 else rs  # (a, b) ∝ (cos τ/2, sin τ/2), a ≥ 0
                below = b * f[COS_TLO2] < a * f[SIN_TLO2]
                above = b * f[COS_THI2] > a * f[SIN_THI2]
                limited = below or above
                if below:
                    a, b = f[COS_TLO2], f[SIN_TLO2]
                elif above:
                    a, b = f[COS_THI2], f[SIN_THI2]
                else:
                    nt = math.sqrt(a * a + b * b)
                    if nt == 0.0:
                        a, b = 1.0, 0.0
                    else:
                        a, b = a / nt, b / nt
                hw, hx, hy, hz = qmul(hw, hx, hy, hz, a, b * vx, b * vy, b * vz)
            ip = 1.0 / math.sqrt(np2)
            if gamma == 0.0:  # the parent keeps its input bits; R_c' rescaled to unit
                qw, qx, qy, qz = p0, p1, p2, p3
                hw, hx, hy, hz = hw * ip, hx * ip, hy * ip, hz * ip
            else:  # cos(γ/2) ≥ 0: R_p' is on the input's hemisphere
                cg *= ip
                sg *= ip
                qw, qx, qy, qz = qmul(p0, p1, p2, p3, cg, sg * f[V_P], sg * f[V_P + 1],
                                      sg * f[V_P + 2])
            nw, nx, ny, nz = qmul(qw, qx, qy, qz, hw, hx, hy, hz)
            sgn = -1.0 if nw * c0 + nx * c1 + ny * c2 + nz * c3 < 0.0 else 1.0
            out[t, i_p, 0], out[t, i_p, 1], out[t, i_p, 2], out[t, i_p, 3] = qw, qx, qy, qz
            out[t, i_c, 0], out[t, i_c, 1] = sgn * nw, sgn * nx
            out[t, i_c, 2], out[t, i_c, 3] = sgn * ny, sgn * nz
            gamma_o[k, t] = gamma
            weight_o[k, t] = weight
            hyper_o[k, t] = hyper and rperp > 1e-9 * wd
            clamped_o[k, t] = over
            limited_o[k, t] = limited
            missing_o[k, t] = False


# ------------------------------- kernel 3: notrig with the pair constants compiled in
#
# With fastmath=False the compiler may not drop x·0.0 or x + 0.0 (NaN, inf, −0), so the
# axis-aligned bone/hinge axes cost full 3-vector and quaternion products in ``notrig``.  Here
# the kernel source is generated for the skeleton at hand with the constants as literals and
# the exact-zero terms left out (what ``edit._mul``/``_lin`` do for numpy).  Non-finite
# samples take the missing/inf branches before any of these products, so nothing changes.

def _c(x: float) -> float:
    return 0.0 if abs(x) < 1e-15 else float(x)


def _m(a, b):
    """a·b on floats (constants) or strings (expressions), constant 0/±1 folded."""
    if isinstance(a, float) and isinstance(b, float):
        return a * b
    if isinstance(a, float):
        a, b = b, a
    if isinstance(b, float):
        if b == 0.0:
            return 0.0
        if b == 1.0:
            return a
        if b == -1.0:
            return f"(-{a})"
        return f"({a} * {b!r})"
    return f"({a} * {b})"


def _lin(*terms):
    const, parts = 0.0, []
    for sign, v in terms:
        if isinstance(v, float):
            const += sign * v
        else:
            parts.append(("+ " if sign > 0 else "- ") + v)
    if not parts:
        return const
    expr = " ".join(parts)
    expr = expr[2:] if expr.startswith("+ ") else "-" + expr[2:]
    return f"({expr} + {const!r})" if const else f"({expr})"


def _qm(a, b):
    (aw, ax, ay, az), (bw, bx, by, bz) = a, b
    return (_lin((1, _m(aw, bw)), (-1, _m(ax, bx)), (-1, _m(ay, by)), (-1, _m(az, bz))),
            _lin((1, _m(aw, bx)), (1, _m(ax, bw)), (1, _m(ay, bz)), (-1, _m(az, by))),
            _lin((1, _m(aw, by)), (-1, _m(ax, bz)), (1, _m(ay, bw)), (1, _m(az, bx))),
            _lin((1, _m(aw, bz)), (1, _m(ax, by)), (-1, _m(ay, bx)), (1, _m(az, bw))))


def _assign(names: str, values) -> str:
    return f"{names} = " + ", ".join(repr(v) if isinstance(v, float) else v for v in values)


def _bind(names: tuple[str, ...], values) -> tuple[str, tuple]:
    """Assign the non-constant components to ``names``; constants stay literals."""
    syms = tuple(v if isinstance(v, float) else name for name, v in zip(names, values,
                                                                         strict=True))
    pairs = [(n, v) for n, v in zip(names, values, strict=True) if not isinstance(v, float)]
    line = (", ".join(n for n, _ in pairs) + " = " + ", ".join(v for _, v in pairs)) if pairs \
        else "pass"
    return line, syms


def _pair_source(k: int, f: np.ndarray, i_p: int, i_c: int, twist: bool) -> list[str]:
    """The body of ``edit_notrig`` for pair k, constants inlined (same statements)."""
    vp = tuple(_c(x) for x in f[V_P:V_P + 3])
    vc = tuple(_c(x) for x in f[V_C:V_C + 3])
    d0, h, n = (tuple(_c(x) for x in f[i:i + 3]) for i in (D0, H, N))
    qr = tuple(_c(x) for x in f[Q_REST:Q_REST + 4])
    g = {name: repr(float(f[i])) for name, i in (
        ("lo", LO), ("hi", HI), ("c_lo", C_LO), ("c_scale", C_SCALE), ("alpha", ALPHA),
        ("cos_lo2", COS_LO2), ("sin_lo2", SIN_LO2), ("cos_hi2", COS_HI2),
        ("sin_hi2", SIN_HI2), ("cos_tlo2", COS_TLO2), ("sin_tlo2", SIN_TLO2),
        ("cos_thi2", COS_THI2), ("sin_thi2", SIN_THI2), ("cos_clo", COS_CLO),
        ("sin_clo", SIN_CLO), ("cos_chi", COS_CHI), ("sin_chi", SIN_CHI))}
    r = ("rw", "rx", "ry", "rz")
    # W = (rw² − |r|²) v̂_c + 2 (r·v̂_c) r + 2 rw (r × v̂_c)
    dv = _m(2.0, _lin(*((1, _m(r[i + 1], vc[i])) for i in range(3))))
    cross = (_lin((1, _m("ry", vc[2])), (-1, _m("rz", vc[1]))),
             _lin((1, _m("rz", vc[0])), (-1, _m("rx", vc[2]))),
             _lin((1, _m("rx", vc[1])), (-1, _m("ry", vc[0]))))
    wv = tuple(_lin((1, _m("sc", vc[i])), (1, _m("dv", r[i + 1])), (1, _m("rw2", cross[i])))
               for i in range(3))
    dots = tuple(_lin(*((1, _m(f"w{'xyz'[i]}", a[i])) for i in range(3))) for a in (d0, h, n))
    hn = ("hw", "hx", "hy", "hz")
    hinge_line, hinge = _bind(hn, _qm(("ch", _m("sh", h[0]), _m("sh", h[1]), _m("sh", h[2])),
                                      qr))
    lines = f"""
p0, p1, p2, p3 = src[t, {i_p}, 0], src[t, {i_p}, 1], src[t, {i_p}, 2], src[t, {i_p}, 3]
c0, c1, c2, c3 = src[t, {i_c}, 0], src[t, {i_c}, 1], src[t, {i_c}, 2], src[t, {i_c}, 3]
np2 = p0 * p0 + p1 * p1 + p2 * p2 + p3 * p3
k2 = np2 * (c0 * c0 + c1 * c1 + c2 * c2 + c3 * c3)
if not k2 > 0.0:
    write_missing({k}, t, gamma_o, lateral_o, weight_o, hyper_o, clamped_o, limited_o,
                  missing_o)
elif k2 == np.inf:
    for j in range(4):
        out[t, {i_p}, j] = out[t, {i_c}, j] = np.nan
    gamma_o[{k}, t] = weight_o[{k}, t] = lateral_o[{k}, t] = np.nan
    hyper_o[{k}, t] = clamped_o[{k}, t] = limited_o[{k}, t] = missing_o[{k}, t] = False
else:
    rw, rx, ry, rz = qmul(p0, -p1, -p2, -p3, c0, c1, c2, c3)
    sc = rw * rw - rx * rx - ry * ry - rz * rz
    dv = {dv}
    rw2 = rw + rw
    {_assign("wx, wy, wz", wv)}
    {_assign("wd, wh, wn", dots)}
    b_ = wh / k2
    lateral_o[{k}, t] = math.asin(-1.0 if b_ < -1.0 else (1.0 if b_ > 1.0 else b_))
    rperp = math.sqrt(wh * wh + wn * wn)
    if wn > 0.0:
        if wn * {g['cos_chi']} - wd * {g['sin_chi']} >= 0.0:
            x = 1.0
        elif wn * {g['cos_clo']} - wd * {g['sin_clo']} <= 0.0:
            x = 0.0
        else:
            x = (math.atan2(wn, wd) - {g['c_lo']}) * {g['c_scale']}
            x = 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)
    elif wn < 0.0:
        x = 0.0
    else:
        x = (math.atan2(wn, wd) - {g['c_lo']}) * {g['c_scale']}
        x = 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)
    weight = x * x * (3.0 - (x + x))
    {"weight *= " + g['alpha'] if f[ALPHA] != 1.0 else ""}
    if weight == 0.0:
        gamma, cg, sg, y = 0.0, 1.0, 0.0, wn
    elif weight == 1.0:
        gamma = math.atan2(wh, wn)
        cg = rperp + wn
        inv = 1.0 / math.sqrt(cg * cg + wh * wh)
        cg *= inv
        sg = wh * inv
        y = rperp
    else:
        psi = math.atan2(wh, wn)
        gamma = weight * psi
        tq = math.tan(0.25 * gamma)
        d = 1.0 / (1.0 + tq * tq)
        cg, sg = (1.0 - tq * tq) * d, (tq + tq) * d
        tq = math.tan(0.5 * (psi - gamma))
        tq *= tq
        y = rperp * (1.0 - tq) / (1.0 + tq)
    ch = math.sqrt(y * y + wd * wd) + wd
    n2 = ch * ch + y * y
    if n2 == 0.0:
        flexion = math.atan2(y, wd)
        hyper, over = flexion < {g['lo']}, flexion > {g['hi']}
        half = 0.5 * ({g['lo']} if hyper else ({g['hi']} if over else flexion))
        ch, sh = math.cos(half), math.sin(half)
    else:
        inv = 1.0 / math.sqrt(n2)
        ch *= inv
        sh = y * inv
        hyper = sh * {g['cos_lo2']} < ch * {g['sin_lo2']}
        over = sh * {g['cos_hi2']} > ch * {g['sin_hi2']}
        if hyper:
            ch, sh = {g['cos_lo2']}, {g['sin_lo2']}
        elif over:
            ch, sh = {g['cos_hi2']}, {g['sin_hi2']}
    {hinge_line}
    limited = False
""".strip("\n").split("\n")
    if twist:
        inner = _qm(("cg", _m("msg", vp[0]), _m("msg", vp[1]), _m("msg", vp[2])), r)
        res = _qm((hinge[0], *(_m(x, -1.0) for x in hinge[1:])), ("aw", "ax", "ay", "az"))
        rs = _lin(*((1, _m(("ex", "ey", "ez")[i], vc[i])) for i in range(3)))
        tw_line, hinge = _bind(hn, _qm(hinge, ("a", _m("b", vc[0]), _m("b", vc[1]),
                                                 _m("b", vc[2]))))
        lines += f"""
    msg = -sg
    {_assign("aw, ax, ay, az", inner)}
    {_assign("ew, ex, ey, ez", res)}
    rs = {rs}
    a = abs(ew)
    b = -rs if ew < 0.0 else rs
    below = b * {g['cos_tlo2']} < a * {g['sin_tlo2']}
    above = b * {g['cos_thi2']} > a * {g['sin_thi2']}
    limited = below or above
    if below:
        a, b = {g['cos_tlo2']}, {g['sin_tlo2']}
    elif above:
        a, b = {g['cos_thi2']}, {g['sin_thi2']}
    else:
        nt = math.sqrt(a * a + b * b)
        if nt == 0.0:
            a, b = 1.0, 0.0
        else:
            a, b = a / nt, b / nt
    {tw_line}
""".strip("\n").split("\n")
    pq = _qm(("p0", "p1", "p2", "p3"), ("cg", _m("sg", vp[0]), _m("sg", vp[1]),
                                          _m("sg", vp[2])))
    scale = "; ".join(f"{x} = {x} * ip" for x in hinge if not isinstance(x, float)) or "pass"
    final = _qm(("qw", "qx", "qy", "qz"), hinge)
    lines += f"""
    ip = 1.0 / math.sqrt(np2)
    if gamma == 0.0:
        qw, qx, qy, qz = p0, p1, p2, p3
        {scale}
    else:
        cg *= ip
        sg *= ip
        {_assign("qw, qx, qy, qz", pq)}
    {_assign("nw, nx, ny, nz", final)}
    sgn = -1.0 if nw * c0 + nx * c1 + ny * c2 + nz * c3 < 0.0 else 1.0
    out[t, {i_p}, 0], out[t, {i_p}, 1], out[t, {i_p}, 2], out[t, {i_p}, 3] = qw, qx, qy, qz
    out[t, {i_c}, 0], out[t, {i_c}, 1] = sgn * nw, sgn * nx
    out[t, {i_c}, 2], out[t, {i_c}, 3] = sgn * ny, sgn * nz
    gamma_o[{k}, t] = gamma
    weight_o[{k}, t] = weight
    hyper_o[{k}, t] = hyper and rperp > 1e-9 * wd
    clamped_o[{k}, t] = over
    limited_o[{k}, t] = limited
    missing_o[{k}, t] = False
""".strip("\n").split("\n")
    return lines


_GENERATED: dict[bytes, object] = {}


def specialized_kernel(fpar: np.ndarray, ipar: np.ndarray):
    """Generate, exec and JIT the constant-folded kernel for these pair parameters."""
    key = fpar.tobytes() + ipar.tobytes()
    if key not in _GENERATED:
        body = []
        for k in range(fpar.shape[0]):
            body += _pair_source(k, fpar[k], int(ipar[k, 0]), int(ipar[k, 1]),
                                 bool(ipar[k, 2]))
        src = "\n".join(
            ["def edit_const(src, out, fpar, ipar, gamma_o, lateral_o, weight_o, hyper_o,",
             "               clamped_o, limited_o, missing_o):",
             "    for t in range(src.shape[0]):",
             "        for s in range(src.shape[1]):",
             "            for j in range(4):",
             "                out[t, s, j] = src[t, s, j]"]
            + ["        " + line if line.strip() else "" for line in body])
        # numba caches a function by its source file: write the generated source to a file
        # named by its hash (never rewritten, so the cache stays valid) and import it
        folder = os.path.join(os.environ.get("NUMBA_CACHE_DIR", tempfile.gettempdir()),
                              "edit_compiled_experiment")
        os.makedirs(folder, exist_ok=True)
        name = "edit_const_" + hashlib.sha1(src.encode()).hexdigest()[:16]
        path = os.path.join(folder, name + ".py")
        if not os.path.exists(path):
            with open(path + ".tmp", "w") as fh:
                fh.write(src + "\n")
            os.replace(path + ".tmp", path)
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        module.__dict__.update(math=math, np=np, qmul=qmul, write_missing=write_missing)
        sys.modules[name] = module  # a cache hit re-imports it by name
        spec.loader.exec_module(module)
        _GENERATED[key] = jit(module.edit_const)
    return _GENERATED[key]


KERNELS = {"trig": edit_trig, "notrig": edit_notrig, "const": specialized_kernel}


@jit
def copy_floor(src, out, fpar, ipar, gamma_o, lateral_o, weight_o, hyper_o, clamped_o,
               limited_o, missing_o):
    """Not an edit: copy the frames and fill the report with constants, the memory floor of
    any kernel that returns a new array and a report (timed, not verified)."""
    for t in range(src.shape[0]):
        for s in range(src.shape[1]):
            for j in range(4):
                out[t, s, j] = src[t, s, j]
        for k in range(fpar.shape[0]):
            gamma_o[k, t] = lateral_o[k, t] = weight_o[k, t] = 0.0
            hyper_o[k, t] = clamped_o[k, t] = limited_o[k, t] = missing_o[k, t] = False


def get_kernel(name: str, fpar: np.ndarray, ipar: np.ndarray):
    return specialized_kernel(fpar, ipar) if name == "const" else KERNELS[name]

REPORT_KEYS = ("parent_twist", "lateral_before", "weight", "hyperextended", "flexion_clamped",
               "twist_limited", "missing")


def compiled_edit(kernel, src: np.ndarray, fpar: np.ndarray, ipar: np.ndarray):
    """Allocate the output and report arrays (as ``edit_orientations`` does) and run."""
    n, p = src.shape[0], fpar.shape[0]
    out = np.empty(src.shape)
    arrays = [np.empty((p, n)) for _ in range(3)] + [np.empty((p, n), dtype=bool)
                                                      for _ in range(4)]
    kernel(src, out, fpar, ipar, *arrays)
    return out, dict(zip(REPORT_KEYS, arrays, strict=True))


def reusing_runner(kernel, src: np.ndarray, fpar: np.ndarray, ipar: np.ndarray):
    """The kernel alone: output and report arrays allocated (and page-faulted) once."""
    n, p = src.shape[0], fpar.shape[0]
    arrays = [np.empty(src.shape)] + [np.empty((p, n)) for _ in range(3)] + [
        np.empty((p, n), dtype=bool) for _ in range(4)]
    kernel(src, arrays[0], fpar, ipar, *arrays[1:])
    return lambda: kernel(src, arrays[0], fpar, ipar, *arrays[1:])


def runner(kernel, src: np.ndarray, fpar: np.ndarray, ipar: np.ndarray):
    return lambda: compiled_edit(kernel, src, fpar, ipar)


def verify(skeleton: Skeleton, frames: int) -> dict[str, float]:
    """Max |difference| of outputs and report arrays, compiled vs ``edit_orientations``."""
    src = walk_orientations(frames)
    rng = np.random.default_rng(0)
    src[rng.integers(0, frames, 50), rng.integers(0, src.shape[1], 50)] = np.nan
    src[rng.integers(0, frames, 10), 3] = 0.0
    result = {}
    for alpha in (1.0, 0.5):
        ref, report = edit_orientations(src, skeleton, alpha=alpha)
        fpar, ipar = pair_parameters(skeleton, alpha)
        for name in KERNELS:
            out, rep = compiled_edit(get_kernel(name, fpar, ipar), src, fpar, ipar)
            nan_ok = np.array_equal(np.isnan(out), np.isnan(ref))
            worst = float(np.nanmax(np.abs(out - ref))) if nan_ok else math.inf
            for k, (_p, child) in enumerate(skeleton.limb_pairs):
                r = report.pairs[child]
                for key in REPORT_KEYS:
                    a, b = getattr(r, key), rep[key][k]
                    if a.dtype == bool:
                        worst = max(worst, float(np.sum(a != b)))  # flag mismatches count
                    elif np.array_equal(np.isnan(a), np.isnan(b)):
                        worst = max(worst, float(np.nanmax(np.abs(a - b))))
                    else:
                        worst = math.inf
            result[f"{name}_alpha{alpha:g}"] = worst
    return result


def timed(fn) -> tuple[float, float]:
    w, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w, time.process_time() - c


def load() -> float:
    return os.getloadavg()[0]


def compile_probe() -> None:
    """In a fresh process: numba import time and the first (compiling) call of each kernel."""
    skeleton = totalcapture_skeleton()
    src = walk_orientations(100)
    fpar, ipar = pair_parameters(skeleton, 1.0)
    first = {}
    for name in KERNELS:
        first[name] = timed(lambda n=name: compiled_edit(get_kernel(n, fpar, ipar), src,
                                                          fpar, ipar))[0]
    print(json.dumps({"import_s": IMPORT_S, "first_call_s": first}))


def compile_times() -> dict[str, object]:
    env = dict(os.environ)
    with tempfile.TemporaryDirectory() as cache_dir:
        env["NUMBA_CACHE_DIR"] = cache_dir
        runs = {}
        for label, cache in (("nocache", "0"), ("cache_cold", "1"), ("cache_warm", "1")):
            env["EDIT_EXPERIMENT_CACHE"] = cache
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, __file__, "--compile-probe"], env=env,
                                  capture_output=True, text=True)
            if proc.returncode:
                raise RuntimeError(f"compile probe failed:\n{proc.stderr}")
            runs[label] = json.loads(proc.stdout.strip().splitlines()[-1])
            runs[label]["process_s"] = time.perf_counter() - t0
    return runs


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=1_000_000)
    ap.add_argument("--verify-frames", type=int, default=100_000)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--compile-probe", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.compile_probe:
        compile_probe()
        return 0

    skeleton = totalcapture_skeleton()
    load_before = load()
    compile_info = compile_times()
    diffs = verify(skeleton, args.verify_frames)
    ok = all(d <= 1e-9 for d in diffs.values())

    src = walk_orientations(args.frames)
    fpar, ipar = pair_parameters(skeleton, 1.0)
    _, report = edit_orientations(src[:100_000], skeleton)
    weights = np.concatenate([r.weight for r in report.pairs.values()])
    fade = {"weight_0": float(np.mean(weights == 0.0)), "weight_1": float(np.mean(weights == 1.0))}
    compiled_edit(copy_floor, src[:10], fpar, ipar)  # compile it before timing
    contenders = {
        "numpy": lambda: edit_orientations(src, skeleton),
        **{name: runner(get_kernel(name, fpar, ipar), src, fpar, ipar) for name in KERNELS},
        "copy_floor": runner(copy_floor, src, fpar, ipar),
        # the same kernels writing into arrays allocated once: without the page faults of a
        # fresh 10⁶-frame output (which edit_orientations pays too, and which vary with load)
        **{f"{name}_reused_out": reusing_runner(get_kernel(name, fpar, ipar), src, fpar, ipar)
           for name in ("notrig", "const")},
        "copy_floor_reused_out": reusing_runner(copy_floor, src, fpar, ipar),
    }
    wall: dict[str, list[float]] = {name: [] for name in contenders}
    cpu: dict[str, list[float]] = {name: [] for name in contenders}
    for _ in range(args.runs):  # interleaved, so every contender sees the same load
        for name, fn in contenders.items():
            w, c = timed(fn)
            wall[name].append(w)
            cpu[name].append(c)
    load_after = load()
    rates = {
        name: {"wall_frames_per_s": args.frames / statistics.median(wall[name]),
               "cpu_frames_per_s": args.frames / statistics.median(cpu[name]),
               "best_wall_frames_per_s": args.frames / min(wall[name]),
               "wall_s": [round(x, 4) for x in wall[name]]}
        for name in contenders
    }
    result = {"numba": numba.__version__, "numpy": np.__version__, "frames": args.frames,
              "verify_max_difference": diffs, "verified": ok, "fade_fractions": fade,
              "rates": rates, "compile": compile_info,
              "load_average": [load_before, load_after]}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"numba {numba.__version__}, numpy {np.__version__}, {args.frames:,} frames, "
              f"load {load_before:.2f} -> {load_after:.2f}")
        print("max difference vs edit_orientations (1e-9 required): "
              + ", ".join(f"{k} {v:.2g}" for k, v in diffs.items()))
        print(f"fade: α_eff = 0 on {fade['weight_0']:.1%}, = 1 on {fade['weight_1']:.1%} "
              "of pair-frames")
        for name, r in rates.items():
            print(f"{name:>21}: {r['cpu_frames_per_s'] / 1e6:5.2f} M frames/s CPU, "
                  f"{r['wall_frames_per_s'] / 1e6:5.2f} M wall (median), best "
                  f"{r['best_wall_frames_per_s'] / 1e6:5.2f} M  {r['wall_s']}")
        for label, c in compile_info.items():
            print(f"compile {label:>10}: import numba {c['import_s']:.2f} s, first call "
                  + ", ".join(f"{k} {v:.2f} s" for k, v in c["first_call_s"].items())
                  + f" (whole process {c['process_s']:.2f} s)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
