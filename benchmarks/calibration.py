"""Calibration fit speed (issue 12 target: a fit of 200 measurements in at
most 2 s).

    python benchmarks/calibration.py [--runs 7]

Each run: 200 full-mode measurements (and, separately, 200 probe heights) of
a robot with random errors (1 mm, 0.5 deg, 10 um noise) on the printer-sized
robot and the paper's, then ``lindelta.calibration.fit`` (estimate.fit) of all 18
parameters from the nominal start. Prints the median and the range of the
fit's wall time over the runs (data generation not timed; one warm-up fit
first, so numba compilation is not counted).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import lindelta as ld
from lindelta import kinematics as kin
from lindelta.calibration.estimate import fit
from lindelta.geometry import Geometry, GeometryErrors
from lindelta.calibration.plan import workspace_grid
from lindelta.calibration.study import simulate_full, simulate_probe

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from robots import PRINTER  # noqa: E402  (the printer-sized robot of the tests)


def one(robot, mode, seed, n=200):
    rng = np.random.default_rng(seed)
    true = Geometry(robot, GeometryErrors.random(rng))
    if mode == "full":
        cand = workspace_grid(robot, 11, 6)
        p = cand[rng.choice(len(cand), n, replace=False)]
        q = kin.inverse(robot, p)
        pm = simulate_full(true, q, 1e-5, rng)
        t0 = time.perf_counter()
        res = fit(robot, "full", q, pm)
    else:
        cand = workspace_grid(robot, 25, z_levels=[robot.z_max])
        xy = cand[rng.choice(len(cand), n, replace=False), :2]
        zt = simulate_probe(true, xy, robot.z_max, 1e-5, rng)
        q = kin.inverse(robot, np.column_stack([xy, zt]))
        t0 = time.perf_counter()
        res = fit(robot, "probe", q, z_bed=robot.z_max)
    return time.perf_counter() - t0, res


def bench_calibration(runs=7):
    """Rows for benchmarks/run.py (BENCHMARKS.md); also printed."""
    one(PRINTER, "full", 99)  # warm-up (numba compilation of the kinematics kernels)
    print(f"calibration fit, 200 measurements, 18 parameters, median of {runs} runs")
    rows = []
    for name, robot in (("printer", PRINTER), ("paper", ld.RobotParams())):
        for mode in ("full", "probe"):
            ts, nfev = [], []
            for s in range(runs):
                t, res = one(robot, mode, s)
                ts.append(t)
                nfev.append(res.nfev)
            m = statistics.median(ts)
            print(f"  {name:8s} {mode:5s}: median {m:.3f} s "
                  f"(min {min(ts):.3f}, max {max(ts):.3f}; {statistics.median(nfev):.0f} "
                  f"function evaluations; target <= 2 s)")
            rows.append({"target": f"calibration fit, 200 measurements, 18 parameters, "
                                   f"{name} robot, {mode} mode", "goal": "<= 2 s",
                         "measured": f"{m:.3f} s", "spread": f"{min(ts):.3f}-{max(ts):.3f} s",
                         "baseline": "", "ratio": "", "met": "yes" if m <= 2.0 else "no",
                         "note": f"{statistics.median(nfev):.0f} function evaluations, from "
                                 f"the nominal start"})
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=7)
    args = ap.parse_args()
    bench_calibration(args.runs)


if __name__ == "__main__":
    main()
