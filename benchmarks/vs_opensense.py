"""motionsphere and OpenSense side by side on the same real Xsens recording.

Run ``python benchmarks/vs_opensense.py [--data DIR] [--json]`` with the ``opensense`` extra
installed (``pip install motionsphere[opensense]``: OpenSim 4.6's Python package).

``DIR`` holds an OpenSense example: ``MT_<trial>_<sensor>.txt`` files (in ``DIR`` or
``DIR/IMUData/``), ``myIMUMappings.xml``,
``myIMUPlacer_Setup.xml``, ``myIMUIK_Setup.xml`` and ``Rajagopal_2015.osim`` (default: the
10-second excerpt in ``tests/data/opensense/``; the whole 24-second recording is opensim-core's
``Bindings/Java/Matlab/OpenSenseExample/``).

Both tools are calibrated on the same frame, OpenSense's: the first, taken as the standing
pose (OpenSense's IMUPlacer with the shipped set-up: heading from the pelvis IMU's ``z``,
``sensor_to_opensim_rotations = -pi/2 0 0``; ours: ``calibrate(frames=(0, 1))`` with the same
base and axis).  Then OpenSense's IMU inverse kinematics and our edit run over the set-up's
time range (7.25–15 s, clipped to the recording) and over the whole walk (from the end of the
5 s standing pose).

Reported, per range:

* knee flexion of both: OpenSim's ``knee_angle_r/l`` (degrees, flexion positive, 0 in the
  model's default pose, which IMUPlacer equates with the calibration frame) and ours, the
  flexion φ of the shank in its thigh's hinge frame (degrees, flexion positive, 0 in the
  attention pose, which our calibration equates with the same frame), before (SHMD) and after
  (EHMD) our edit; agreement as RMSE and largest difference, per knee;
* what each leaves unexplained: OpenSense's knee has one degree of freedom, so its per-IMU
  orientation tracking error (the angle between each measured IMU and the model's); and our
  edit's change to each segment (the angle between its SHMD and EHMD orientations);
* frames per second: solver (IK) or edit alone, and the whole pipeline from the ``.txt``
  files.  OpenSense's own Xsens reader refuses this recording (its files differ in length:
  "All data files in the trial do not have the same line length"), so its pipeline starts
  from our reader's ``.sto`` (aligned by ``PacketCounter``), timed with it.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from motionsphere import calibration, io
from motionsphere import quaternion as qt
from motionsphere.edit import edit_motion

DEFAULT_DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "opensense"
KNEES = {"right_lower_leg": "knee_angle_r", "left_lower_leg": "knee_angle_l"}
SETUP_RANGE = (7.25, 15.0)
STANDING_S = 5.0  # the recording's standing pose; "the whole walk" starts after it


def flexion_deg(motion, child: str) -> np.ndarray:
    """φ = atan2(ŵ·n̂, ŵ·d0), ŵ = q_rel v̂_c (paper eq. 1), in the thigh's hinge frame."""
    sk = motion.skeleton
    q = qt.multiply(qt.conjugate(motion.segment(sk[child].parent)), motion.segment(child))
    d0, _h, n = sk.hinge_frame(child)
    w = qt.rotate(q, sk.bone_axes[sk.index(child)])
    return np.rad2deg(np.arctan2(w @ n, w @ d0))


def read_table(path: Path) -> tuple[list[str], np.ndarray]:
    """Column labels and values of an OpenSim .mot/.sto of plain numbers."""
    lines = path.read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.strip() == "endheader")
    labels = lines[k + 1].split("\t")
    values = np.array([[float(x) for x in ln.split("\t")] for ln in lines[k + 2:] if ln.strip()])
    return labels, values


def stats(x: np.ndarray) -> dict[str, float]:
    x = np.abs(x[np.isfinite(x)])
    return {"median": float(np.median(x)), "p95": float(np.percentile(x, 95)),
            "max": float(np.max(x))}


def run_opensense(work: Path, sto_name: str, t0: float, t1: float) -> dict:
    import opensim as osim

    osim.Logger.setLevelString("error")
    cwd = os.getcwd()
    os.chdir(work)  # the shipped set-up files name their inputs relative to themselves
    try:
        start = time.perf_counter()
        placer = osim.IMUPlacer("myIMUPlacer_Setup.xml")
        placer.set_orientation_file_for_calibration(sto_name)
        placer.run(False)
        placer.getCalibratedModel().printToXML("Rajagopal_2015_calibrated.osim")
        placer_s = time.perf_counter() - start
        ik = osim.IMUInverseKinematicsTool("myIMUIK_Setup.xml")
        ik.set_orientations_file(sto_name)
        ik.set_time_range(0, t0)
        ik.set_time_range(1, t1)
        ik.set_report_errors(True)
        start = time.perf_counter()
        ik.run(False)
        ik_s = time.perf_counter() - start
    finally:
        os.chdir(cwd)
    stem = Path(sto_name).stem
    labels, mot = read_table(work / "IKResults" / f"ik_{stem}.mot")
    elabels, err = read_table(work / "IKResults" / f"ik_{stem}_orientationErrors.sto")
    return {"placer_s": placer_s, "ik_s": ik_s, "labels": labels, "mot": mot,
            "error_labels": elabels, "errors": err}


def txt_dir(data: Path) -> Path:
    """Where the ``.txt`` files are: ``DIR/IMUData/`` (OpenSense's layout) or ``DIR``."""
    return data / "IMUData" if (data / "IMUData").is_dir() else data


def compare(data: Path, t0: float, t1: float, label: str) -> dict:
    mapping = data / "myIMUMappings.xml"
    # ---- ours: .txt → calibrated on the first frame → edited
    raw = io.read_raw(txt_dir(data), mapping=mapping)
    motion, _ = calibration.calibrate(raw, frames=(0, 1), base="pelvis", heading_axis="z")
    a, b = int(round(t0 * raw.fps)), min(raw.n_frames, int(round(t1 * raw.fps)) + 1)
    part = motion.frames(slice(a, b))
    start = time.perf_counter()
    edited = edit_motion(part).motion
    edit_s = time.perf_counter() - start
    # the whole pipeline again, timed as one: read the .txt files, calibrate, edit, write
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        m2, _ = calibration.calibrate(io.read_raw(txt_dir(data), mapping=mapping), frames=(0, 1))
        io.write(edit_motion(m2.frames(slice(a, b))).motion, Path(tmp) / "ehmd.npz")
        ours_pipeline_s = time.perf_counter() - start
    # ---- OpenSense on the same recording, written by our reader (aligned) as its .sto
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for name in ("myIMUPlacer_Setup.xml", "myIMUIK_Setup.xml", "Rajagopal_2015.osim"):
            shutil.copy(data / name, work / name)
        sto_name = "orientations.sto"
        start = time.perf_counter()
        io.write(io.read_raw(txt_dir(data), mapping=mapping), work / sto_name)
        to_sto_s = time.perf_counter() - start
        osr = run_opensense(work, sto_name, t0, t1)
    n = b - a
    frames_os = osr["mot"].shape[0]
    times = osr["mot"][:, 0]
    idx = np.round(times * raw.fps).astype(int) - a
    knees = {}
    for child, coord in KNEES.items():
        os_deg = osr["mot"][:, osr["labels"].index(coord)]
        ours_s = flexion_deg(part, child)[idx]
        ours_e = flexion_deg(edited, child)[idx]
        knees[child] = {
            "opensim_coordinate": coord,
            "opensense_deg": stats(os_deg) | {"range": [float(os_deg.min()), float(os_deg.max())]},
            "ours_shmd_deg": {"range": [float(ours_s.min()), float(ours_s.max())]},
            "ours_ehmd_deg": {"range": [float(ours_e.min()), float(ours_e.max())]},
            "rmse_shmd_deg": float(np.sqrt(np.mean((ours_s - os_deg) ** 2))),
            "max_diff_shmd_deg": float(np.max(np.abs(ours_s - os_deg))),
            "rmse_ehmd_deg": float(np.sqrt(np.mean((ours_e - os_deg) ** 2))),
            "max_diff_ehmd_deg": float(np.max(np.abs(ours_e - os_deg))),
        }
    tracking = {lab: stats(np.rad2deg(osr["errors"][:, k]))
                for k, lab in enumerate(osr["error_labels"]) if lab != "time"}
    change = {name: stats(np.rad2deg(qt.angle_between(part.segment(name), edited.segment(name))))
              for name in part.skeleton.names}
    return {
        "range": label, "t0_s": t0, "t1_s": t1, "frames": n, "opensense_frames": frames_os,
        "knees": knees,
        "opensense_tracking_error_deg": tracking,
        "ours_edit_change_deg": change,
        "fps": {
            "opensense_ik": frames_os / osr["ik_s"],
            "opensense_pipeline": frames_os / (to_sto_s + osr["placer_s"] + osr["ik_s"]),
            "ours_edit": n / edit_s,
            "ours_pipeline": n / ours_pipeline_s,
        },
        "seconds": {"opensense_ik": osr["ik_s"], "opensense_placer": osr["placer_s"],
                    "txt_to_sto": to_sto_s, "ours_edit": edit_s,
                    "ours_pipeline": ours_pipeline_s},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    raw = io.read_raw(txt_dir(args.data), mapping=args.data / "myIMUMappings.xml")
    end = (raw.n_frames - 1) / raw.fps
    ranges = [(SETUP_RANGE[0], min(SETUP_RANGE[1], end), "set-up 7.25–15 s"),
              (STANDING_S, end, "whole walk")]
    results = [compare(args.data, t0, t1, label) for t0, t1, label in ranges]
    out = {"data": str(args.data), "fps": raw.fps, "load_1min": os.getloadavg()[0],
           "cpus": os.cpu_count(), "ranges": results}
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"{args.data}: {raw.n_frames} frames at {raw.fps:g} Hz; load average "
          f"{out['load_1min']:.2f} on {out['cpus']} CPUs")
    for r in results:
        print(f"\n== {r['range']} ({r['t0_s']:.2f}–{r['t1_s']:.2f} s, {r['frames']} frames)")
        print("knee flexion (deg): OpenSense range | ours SHMD range | ours EHMD range | "
              "RMSE / max diff SHMD | EHMD")
        for k in r["knees"].values():
            print(f"  {k['opensim_coordinate']}: {k['opensense_deg']['range'][0]:.1f}…"
                  f"{k['opensense_deg']['range'][1]:.1f} | {k['ours_shmd_deg']['range'][0]:.1f}…"
                  f"{k['ours_shmd_deg']['range'][1]:.1f} | {k['ours_ehmd_deg']['range'][0]:.1f}…"
                  f"{k['ours_ehmd_deg']['range'][1]:.1f} | {k['rmse_shmd_deg']:.1f} / "
                  f"{k['max_diff_shmd_deg']:.1f} | {k['rmse_ehmd_deg']:.1f} / "
                  f"{k['max_diff_ehmd_deg']:.1f}")
        print("OpenSense IMU tracking error (deg, median / p95 / max):")
        for lab, s in r["opensense_tracking_error_deg"].items():
            print(f"  {lab}: {s['median']:.1f} / {s['p95']:.1f} / {s['max']:.1f}")
        print("our edit's change per segment (deg, median / p95 / max):")
        for lab, s in r["ours_edit_change_deg"].items():
            print(f"  {lab}: {s['median']:.1f} / {s['p95']:.1f} / {s['max']:.1f}")
        f = r["fps"]
        print(f"frames/s: OpenSense IK {f['opensense_ik']:.1f}, pipeline "
              f"{f['opensense_pipeline']:.1f}; ours edit {f['ours_edit']:,.0f}, pipeline "
              f"{f['ours_pipeline']:,.0f}")


if __name__ == "__main__":
    main()
