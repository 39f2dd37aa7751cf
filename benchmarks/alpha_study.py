"""Pelvis drift against the edit's α, and the knee figures that decide it (paper §V-B, Fig. 9).

For a synthetic capture (``synthesize(motion, seconds, seed=s, error_source=...)``, seeds
0–4 by default) the pelvis is estimated from orientations alone
(:func:`motionsphere.kinematics.estimate_positions`, segment lengths fitted to the truth) for

* the truth's own orientations (the estimator's floor with perfect orientations),
* SHMD (the simulated IMUs),
* EHMD, the edit at α ∈ {0, 0.25, 0.5, 0.75, 1} as the command line makes it: after the hinge
  fit (:func:`motionsphere.hinge_fit.fit_hinges`, ``axes=False``: each hinge's flexion zero and
  lateral zero δ from the data, which the edit keeps its laxity about),
* for comparison, the edit at α = 1 about the hinge plane (δ = 0: the skeleton alone),

beside the *ideal anchor* (the lower of the two true ankles held fixed: the floor of any
foot-anchored estimate on this take), and the horizontal drift after aligning the start
position and initial heading (:func:`motionsphere.kinematics.pelvis_drift`) is tabulated:
mean / max / RMSE in cm and the mean per metre of pelvis path (%), averaged over the seeds,
with the α of the smallest mean drift.

``--figures`` also prints, per seed and knee, what decides what the edit does to positions:
the sensor-derived knee flexion histogram (shares below 10°, 10°–30°, above 30°), the
lateral swing of the sensors and of the truth (median / p95, degrees), how far the edit
at α = 1 about the hinge plane (δ = 0) moves the ankle relative to the hip (median / p95 /
max, cm; and its max where the flexion is 30° or more, with the lateral swing left there),
the parent twist it adds (max size, rate p99 / max in °/s, and the largest change between
frames per degree of the shank's own motion relative to the thigh), and the ankle
displacement and twist of the command line's edit (about the fitted δ).

Run:  .venv/bin/python benchmarks/alpha_study.py [--motion walk] [--seconds 30]
      [--seeds 0 1 2 3 4] [--error-source thigh|shank] [--figures]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from motionsphere import kinematics as k
from motionsphere.edit import edit_motion
from motionsphere.hinge_fit import fit_hinges
from motionsphere.metrics import distal_displacement
from motionsphere.sphere import segment_angles
from motionsphere.synth import ERROR_SOURCES, MOTIONS, synthesize

ALPHAS = (0.0, 0.25, 0.5, 0.75, 1.0)
SIDES = ("right", "left")


def knee_figures(cap, result) -> dict[str, dict[str, float]]:
    sk = cap.sensors.skeleton
    edited = result.motion
    local, true_local = cap.sensors.local(), cap.truth.motion.local()
    shifted = distal_displacement(cap.sensors, edited)  # metres
    fps = cap.sensors.fps
    out = {}
    for side in SIDES:
        knee = f"{side}_lower_leg"
        a = segment_angles(local, sk, knee)
        phi = np.rad2deg(a.flexion)
        lat = np.abs(np.rad2deg(a.lateral))
        tlat = np.abs(np.rad2deg(segment_angles(true_local, sk, knee).lateral))
        lat_after = np.abs(np.rad2deg(segment_angles(edited.local(), sk, knee).lateral))
        moved = 100 * shifted[knee]  # ankle relative to the hip, cm
        flexed = phi >= 30.0
        # the parent twist: size, rate, and its change per unit of the knee's own motion
        gamma = np.rad2deg(result.report.pairs[knee].parent_twist)
        step = np.rad2deg(np.arccos(np.clip(np.sum(a.direction[1:] * a.direction[:-1], axis=1),
                                            -1.0, 1.0)))
        dg = np.abs(np.diff(gamma))
        out[side] = {
            "below_10": np.mean(phi < 10), "10_to_30": np.mean((phi >= 10) & (phi <= 30)),
            "above_30": np.mean(phi > 30),
            "lateral_median": np.median(lat), "lateral_p95": np.percentile(lat, 95),
            "truth_lateral_median": np.median(tlat), "truth_lateral_p95": np.percentile(tlat, 95),
            "ankle_moved_median": np.median(moved), "ankle_moved_p95": np.percentile(moved, 95),
            "ankle_moved_max": moved.max(),
            "ankle_moved_flexed_max": moved[flexed].max(),
            "lateral_flexed_max": lat_after[flexed].max(),
            "twist_max": np.abs(gamma).max(), "twist_rate_p99": np.percentile(dg * fps, 99),
            "twist_rate_max": dg.max() * fps,
            "twist_per_knee_max": np.max(dg[step > 0] / step[step > 0]),
        }
    return out


def study(motion: str, seconds: float, seeds: list[int], error_source: str,
          figures: bool) -> dict[str, list[dict[str, float]]]:
    rows: dict[str, list[dict[str, float]]] = {}
    for seed in seeds:
        cap = synthesize(motion, seconds=seconds, seed=seed, error_source=error_source)
        truth = cap.truth
        fps = truth.motion.fps
        root = truth.motion.root_positions
        path = float(np.linalg.norm(np.diff(root[:, [0, 2]], axis=0), axis=1).sum())
        fitted = k.skeleton_from_truth(truth, cap.sensors.skeleton)
        variants = {"truth orientations": truth.motion.orientations,
                    "SHMD": cap.sensors.orientations}
        # the command line's edit: the zeros (flexion and lateral) fitted to the data first
        zeroed, _c, hinges = fit_hinges(cap.sensors, axes=False)
        zero = {c: np.deg2rad(e.lateral_zero_deg) for c, e in hinges.items()}
        edits = {a: edit_motion(zeroed, alpha=a) for a in ALPHAS}
        for a, r in edits.items():
            variants[f"EHMD α={a:g}"] = r.motion.orientations
        plane = edit_motion(cap.sensors)  # the skeleton's hinge plane (δ = 0)
        variants["EHMD α=1, δ = 0"] = plane.motion.orientations
        roots = {label: k.estimate_positions(ori, fitted, fps, initial_root=root[0]).root
                 for label, ori in variants.items()}
        ankles = np.stack([truth.joints[:, fitted.index(f"{s}_foot")] for s in SIDES], axis=1)
        roots["ideal anchor"] = k.ideal_anchor_root(root, ankles)
        for label, est in roots.items():
            drift = k.pelvis_drift(est, root, fps)["horizontal"]
            drift["per_metre_pct"] = drift["mean"] / path if path > 0 else float("nan")
            rows.setdefault(label, []).append(drift)
        if figures:
            own = edits[1.0]
            shifted = distal_displacement(cap.sensors, own.motion)
            for side, f in knee_figures(cap, plane).items():
                knee = f"{side}_lower_leg"
                moved = 100 * shifted[knee]
                print(f"seed {seed} {side:5} flexion <10° {f['below_10']:.0%} "
                      f"10–30° {f['10_to_30']:.0%} >30° {f['above_30']:.0%} | lateral "
                      f"sensors {f['lateral_median']:.1f}/{f['lateral_p95']:.1f}° truth "
                      f"{f['truth_lateral_median']:.1f}/{f['truth_lateral_p95']:.1f}° "
                      f"(median/p95) | ankle moved by the edit (α=1, δ = 0) "
                      f"{f['ankle_moved_median']:.1f}/{f['ankle_moved_p95']:.1f}/"
                      f"{f['ankle_moved_max']:.1f} cm (median/p95/max), "
                      f"{f['ankle_moved_flexed_max']:.3f} cm max where flexion ≥ 30° (lateral "
                      f"after {f['lateral_flexed_max']:.2f}° max) | parent twist "
                      f"{f['twist_max']:.1f}° max, {f['twist_rate_p99']:.0f}/"
                      f"{f['twist_rate_max']:.0f}°/s (p99/max), ≤ "
                      f"{f['twist_per_knee_max']:.1f}× the knee's motion per frame | with the "
                      f"knee's own lateral zero δ = {np.rad2deg(zero[knee]):+.1f}°: ankle moved "
                      f"{np.percentile(moved, 95):.2f}/{moved.max():.2f} cm (p95/max), twist "
                      f"{np.rad2deg(np.abs(own.report.pairs[knee].parent_twist)).max():.1f}° "
                      f"max; path {path:.1f} m")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--motion", choices=MOTIONS, default="walk")
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--error-source", choices=ERROR_SOURCES, default="thigh")
    ap.add_argument("--figures", action="store_true",
                    help="also print the knee flexion, lateral swing and ankle displacement")
    args = ap.parse_args()
    t0 = time.perf_counter()
    rows = study(args.motion, args.seconds, args.seeds, args.error_source, args.figures)
    print(f"synthetic {args.motion} ({args.error_source} errors), {args.seconds:g} s, seeds "
          f"{args.seeds}: horizontal pelvis drift (cm), means over the seeds")
    print(f"{'orientations':<20} {'mean':>7} {'max':>7} {'rmse':>7} {'%/m':>6}   per-seed mean")
    for label, ds in rows.items():
        m, mx, r, pm = (np.mean([d[key] for d in ds])
                        for key in ("mean", "max", "rmse", "per_metre_pct"))
        per = " ".join(f"{d['mean']:6.1f}" for d in ds)
        print(f"{label:<20} {m:7.1f} {mx:7.1f} {r:7.1f} {pm:6.2f}   {per}")
    for label in ("EHMD α=1", "EHMD α=1, δ = 0"):
        diff = [e["mean"] - d["mean"] for e, d in zip(rows[label], rows["SHMD"], strict=True)]
        print(f"{label} − SHMD, per seed (cm): " + " ".join(f"{x:+.4f}" for x in diff)
              + f"; EHMD ≤ SHMD on {sum(x <= 0.0 for x in diff)} of {len(diff)}, within "
              f"0.001 cm on {sum(abs(x) < 1e-3 for x in diff)}")
    best = min((lbl for lbl in rows if lbl.startswith("EHMD α=") and "δ" not in lbl),
               key=lambda lbl: np.mean([d["mean"] for d in rows[lbl]]))
    print(f"smallest mean drift among the edits: {best}")
    print(f"({time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
