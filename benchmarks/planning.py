"""Speed targets of issue 11 (workspace, time-optimal timing, cycle), medians.

    python benchmarks/planning.py            # prints a Markdown table
    python benchmarks/planning.py --repeats 5

Targets: workspace maps of one million points <= 2 s; a time-optimal
parametrisation of the pick-and-place cycle (both moves) <= 1 s; `cycle` over
10 payloads <= 30 s (the computation of ``lindelta cycle`` without figures and
files, i.e. lindelta.cycle.cycle_table). Every number is the median of
several runs after one warm-up run (numba compiles on first use); the
spread is min .. max. Nothing here is a unit test.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import lindelta as ld  # noqa: E402
from lindelta import workspace as W  # noqa: E402
from lindelta.cycle import cycle_table  # noqa: E402
from lindelta.motion import BlendedPath, fit_pick_place  # noqa: E402
from lindelta.motion.timing import time_optimal  # noqa: E402

PAPER = ld.RobotParams.paper()
PAYLOADS = [0.0, 0.1, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0]


def timed(fn, repeats):
    fn()  # warm-up (compilation)
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), min(ts), max(ts)


def bench_workspace(repeats):
    P, _, _ = W.grid_points(PAPER, 1_000_000)
    return timed(lambda: W.evaluate_points(PAPER, P), repeats), P.shape[0]


def bench_timing(repeats):
    robot = PAPER.replace(m_load=0.1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        path, _ = fit_pick_place(robot)
    back = BlendedPath(path.points[::-1], path.blend)
    return timed(lambda: [time_optimal(robot, p, 150.0, 3.0) for p in (path, back)], repeats)


def bench_cycle(repeats):
    return timed(lambda: cycle_table(PAPER, 150.0, 3.0, PAYLOADS), repeats)


def bench_planning(repeats=5):
    """The three targets as rows of benchmarks/run.py (BENCHMARKS.md)."""
    from run import row

    out = []
    (m, lo, hi), n = bench_workspace(repeats)
    out.append(row("workspace maps, 1e6 points", "<= 2 s", f"{m:.3f} s", f"{lo:.3f} .. {hi:.3f} s",
                   met=m <= 2.0, note=f"{n} points, paper's robot: every workspace test, cond(J), "
                                      f"velocity and force capability; compiled, both cores"))
    m, lo, hi = bench_timing(repeats)
    out.append(row("time-optimal pick-and-place cycle", "<= 1 s", f"{m:.3f} s",
                   f"{lo:.3f} .. {hi:.3f} s", met=m <= 1.0,
                   note="both moves, paper's robot, 0.1 kg, 150 N, 3 m/s; grid refined until the "
                        "exact-model forces stay within 0.05 %"))
    m, lo, hi = bench_cycle(max(1, repeats // 2))
    out.append(row("cycle over 10 payloads", "<= 30 s", f"{m:.2f} s", f"{lo:.2f} .. {hi:.2f} s",
                   met=m <= 30.0, note="lindelta.cycle.cycle_table, 0 .. 5 kg, paper's robot"))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    rows = []
    (m, lo, hi), n = bench_workspace(args.repeats)
    rows.append(("workspace maps, 1e6 points (paper's robot)", "<= 2 s", m, lo, hi,
                 f"{n} points: every workspace test, cond(J), velocity and force capability"))
    m, lo, hi = bench_timing(args.repeats)
    rows.append(("time-optimal pick-and-place cycle (both moves)", "<= 1 s", m, lo, hi,
                 "paper's robot, 0.1 kg, 150 N, 3 m/s, refined until 0.05 % between grid points"))
    m, lo, hi = bench_cycle(max(1, args.repeats // 2))
    rows.append(("cycle over 10 payloads", "<= 30 s", m, lo, hi, "0 .. 5 kg, paper's robot"))
    print("| target | goal | median (s) | spread (s) | met | what |")
    print("|---|---|---:|---|---|---|")
    for name, goal, m, lo, hi, what in rows:
        limit = float(goal.split()[1])
        print(f"| {name} | {goal} | {m:.3f} | {lo:.3f} .. {hi:.3f} | "
              f"{'yes' if m <= limit else 'NO'} | {what} |")


if __name__ == "__main__":
    main()
