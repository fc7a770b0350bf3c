"""The calibration study of docs/calibration.md (issue 12).

    python examples/calibration_study.py [--seeds 5] [--out DIR]

For the printer-sized robot and the paper's: true errors drawn at random
(uniform, up to 1 mm and 0.5 deg on all 18 parameters), 10 um measurement
noise; 60 planned full 3-D measurements and 40 planned probe heights; the
full 18-parameter fit and the firmware's 6-parameter model (Klipper's basic
DELTA_CALIBRATE parameters) fitted to the same data; the position error over
a held-out grid (7 x 7 XY, 4 heights, not the planner's grid) and the z error
on the bed. Then the same with unequal rods as the only error, to show the
bias they leave in the firmware model, and random errors on vertical rails (no
tilts: what Klipper's model can express but for the tower circle's offset).
The Klipper fragments are the ones ``lindelta calibrate`` writes, driven on the
true robot. Prints a Markdown table (um) and, with --out, writes it to
DIR/calibration_study.md.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

import lindelta as ld
from lindelta.geometry import GeometryErrors
from lindelta.calibration.study import study

# A printer-sized delta described as a printer is (docs/conventions.md,
# "Describing a printer"): the effector hangs below the carriages, so Z
# points down and gravity is +Z. Calibration is kinematic: the study's
# numbers do not depend on the gravity (measured: identical for +Z and -Z).
PRINTER = ld.RobotParams(a=0.12, c=0.02, d=0.03, L=0.25, z_min=0.25, z_max=0.45, m_p=0.1,
                         m_s=0.15, m_l=0.02, gravity=(0, 0, 9.81), rod_radius=0.003,
                         parallelogram_width=0.04)
ROBOTS = (("printer", PRINTER), ("paper", ld.RobotParams()))
COLS = (("nominal_grid_rms", "uncalibrated, 3-D"), ("full_grid_rms", "full fit, 3-D"),
        ("firmware_full_grid_rms", "firmware-6 on 3-D data, 3-D"),
        ("probe_grid_rms", "probe fit, 3-D"), ("nominal_bed_z_rms", "uncalibrated, bed z"),
        ("full_bed_z_rms", "full fit, bed z"), ("probe_bed_z_rms", "probe fit, bed z"),
        ("firmware_probe_bed_z_rms", "firmware-6 on probe data, bed z"),
        ("export_full_shape_rms", "Klipper fragment from 3-D data, 3-D shape"),
        ("export_full_bed_z_rms", "Klipper fragment from 3-D data, bed z"),
        ("export_probe_bed_z_rms", "Klipper fragment from probe data, bed z"))


def vertical_rails(seed: int) -> GeometryErrors:
    """Random errors (1 mm, 0.5 deg) on everything but the rail tilts: what
    Klipper's model can express, up to the tower circle's XY offset."""
    e = GeometryErrors.random(np.random.default_rng(1000 + seed))
    return GeometryErrors(dtheta=e.dtheta, da=e.da, dq0=e.dq0, dL=e.dL)


def run(seeds: int):
    rows = []
    for name, robot in ROBOTS:
        runs = [study(robot, seed=s) for s in range(seeds)]
        zmax = max(max(abs(v) for v in o["full_z_scores"].values()) for o in runs)
        ranks = sorted({o["probe"].ident.rank for o in runs})
        med = {k: statistics.median(o[k] for o in runs) for k, _ in COLS}
        rows.append((f"{name}, random errors ({seeds} seeds, median)", med,
                     f"max abs(fit - true) / se over 18 x {seeds}: {zmax:.2f}; probe rank "
                     f"{'/'.join(map(str, ranks))} of 18"))
        vert = [study(robot, seed=s, errors=vertical_rails(s)) for s in range(seeds)]
        rows.append((f"{name}, random errors, vertical rails ({seeds} seeds, median)",
                     {k: statistics.median(o[k] for o in vert) for k, _ in COLS},
                     "tower circle offset left by the 3-D fragment: "
                     + ", ".join(f"{1e3 * float(np.hypot(*o['export_full_offset'])):.2f}"
                                 for o in vert) + " mm"))
        rods = study(robot, seed=0, errors=GeometryErrors(dL=(0.5e-3, -0.3e-3, 0.0)))
        rows.append((f"{name}, unequal rods only (+0.5, -0.3, 0 mm)",
                     {k: rods[k] for k, _ in COLS}, ""))
    return rows


def table(rows) -> str:
    head = "| case | " + " | ".join(lab for _, lab in COLS) + " | note |"
    sep = "|---" * (len(COLS) + 2) + "|"
    lines = [head, sep]
    for case, vals, note in rows:
        lines.append(f"| {case} | " + " | ".join(f"{vals[k] * 1e6:.1f}" for k, _ in COLS)
                     + f" | {note} |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    text = ("RMS position errors in um over the held-out grid (3-D) and on the bed plane "
            "(bed z), 10 um noise, 60 full / 40 probe measurements\n\n" + table(run(args.seeds)))
    print(text)
    if args.out:
        from lindelta.io import OutputDir, atomic_write_text

        out = OutputDir(args.out, force=True)
        atomic_write_text(out.file("calibration_study.md"), text + "\n")


if __name__ == "__main__":
    main()
