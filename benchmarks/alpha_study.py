"""Which edit α gives the smallest pelvis drift?  (issue 4; paper §V-B, Fig. 9)

For the synthetic walk (``synthesize("walk", seconds=60, seed=s)``, seeds 0–4) the pelvis is
estimated from orientations alone (:func:`motionsphere.kinematics.estimate_positions`, segment
lengths fitted to the truth) for

* the truth's own orientations (the estimator's floor),
* SHMD (the simulated IMUs),
* EHMD, the edit at α ∈ {0, 0.25, 0.5, 0.75, 1},

and the horizontal drift after aligning start position and initial heading
(:func:`motionsphere.kinematics.pelvis_drift`) is tabulated: mean / max / RMSE in cm, averaged
over the seeds (per-seed means in the last column).

Run:  .venv/bin/python benchmarks/alpha_study.py [--seconds 60] [--seeds 0 1 2 3 4]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from motionsphere import kinematics as k
from motionsphere.edit import edit_motion
from motionsphere.synth import synthesize

ALPHAS = (0.0, 0.25, 0.5, 0.75, 1.0)


def study(seconds: float, seeds: list[int]) -> dict[str, list[dict[str, float]]]:
    rows: dict[str, list[dict[str, float]]] = {}
    for seed in seeds:
        cap = synthesize("walk", seconds=seconds, seed=seed)
        truth = cap.truth
        fps = truth.motion.fps
        fitted = k.skeleton_from_truth(truth, cap.sensors.skeleton)
        variants = {"truth orientations": truth.motion.orientations,
                    "SHMD": cap.sensors.orientations}
        for a in ALPHAS:
            variants[f"EHMD α={a:g}"] = edit_motion(cap.sensors, alpha=a).motion.orientations
        for label, ori in variants.items():
            est = k.estimate_positions(ori, fitted, fps)
            drift = k.pelvis_drift(est.root, truth.motion.root_positions, fps)["horizontal"]
            drift["steps"] = est.n_steps
            drift["flights"] = float(est.flight.any())
            rows.setdefault(label, []).append(drift)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    args = ap.parse_args()
    t0 = time.perf_counter()
    rows = study(args.seconds, args.seeds)
    print(f"synthetic walk, {args.seconds:g} s, seeds {args.seeds}: horizontal pelvis drift (cm)")
    print(f"{'orientations':<20} {'mean':>7} {'max':>7} {'rmse':>7}   per-seed mean")
    for label, ds in rows.items():
        m = np.mean([d["mean"] for d in ds])
        mx = np.mean([d["max"] for d in ds])
        r = np.mean([d["rmse"] for d in ds])
        per = " ".join(f"{d['mean']:6.1f}" for d in ds)
        print(f"{label:<20} {m:7.1f} {mx:7.1f} {r:7.1f}   {per}")
    best = min((lbl for lbl in rows if lbl.startswith("EHMD")),
               key=lambda lbl: np.mean([d["mean"] for d in rows[lbl]]))
    print(f"smallest mean drift among the edits: {best}")
    print(f"({time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
