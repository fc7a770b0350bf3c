"""Speed of the controllers (issue 9), medians over repeated measurements.

    python benchmarks/controllers.py [--compare] [--repeats N]

* every law, one call from Python: through the controller's ``__call__``
  (array checks and the output array included) and the compiled law alone
  with ready arrays, us (goal: <= 5 us);
* a 10-s rigid-rod run of the paper's helix in the compiled loop, ms, and
  its ratio to the CTC run measured interleaved with it (goal: <= 1.5);
* with ``--compare``: ``lindelta compare examples/compare_controllers.toml``
  on 2 local workers, wall time (goal: <= 60 s for 7 controllers x 6
  scenarios; the example has 8 x 6).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import lindelta as ld
from lindelta.controllers import CONTROLLERS
from lindelta.simulation import _example, warm_up

ROOT = Path(__file__).resolve().parent.parent


def law_call_us(ctrl, n=2000, repeats=7):
    q = ld.kinematics.inverse(ctrl_robot, np.array([0.01, 0.02, 0.35]))
    qd = np.array([0.01, -0.02, 0.03])
    ref = ld.JointReference(q + 1e-3, qd * 0.9, np.array([0.1, 0.2, -0.1]))
    ctrl.reset()
    ctrl(0.0, q, qd, ref)
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for k in range(n):
            ctrl(k * 1e-3, q, qd, ref)
        out.append((time.perf_counter() - t0) / n * 1e6)
    return statistics.median(out)


def raw_law_us(ctrl, n=2000, repeats=7):
    """The compiled law alone, called from Python with ready float64 arrays."""
    q = ld.kinematics.inverse(ctrl_robot, np.array([0.01, 0.02, 0.35]))
    qd, qr, qdr, qddr = np.array([0.01, -0.02, 0.03]), q + 1e-3, np.zeros(3), np.zeros(3)
    f = np.empty(3)
    law, params, state = type(ctrl).law, ctrl.params, ctrl.state
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for k in range(n):
            law(k * 1e-3, q, qd, qr, qdr, qddr, params, state, f)
        out.append((time.perf_counter() - t0) / n * 1e6)
    return statistics.median(out)


def run10_ms(ctrl, plant):
    t0 = time.perf_counter()
    res = ld.simulate(plant, ctrl, ld.Helix.paper(), 10.0, engine="compiled")
    assert res.complete
    return (time.perf_counter() - t0) * 1e3


ctrl_robot = ld.RobotParams.paper()


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--compare", action="store_true")
    a = ap.parse_args(argv)
    warm_up()
    robot = ctrl_robot
    plant = ld.plants.make_plant("rigid-rod", robot)
    ctc = _example("ctc", robot)
    print(f"{'controller':16s} {'call (us)':>10s} {'law (us)':>9s} {'10-s run (ms)':>14s} "
          f"{'/ CTC':>7s}")
    for name in CONTROLLERS:
        c = _example(name, robot)
        us = law_call_us(c)
        raw = raw_law_us(c)
        mine, base = [], []
        for _ in range(a.repeats):          # interleaved with CTC: shared, noisy machines
            mine.append(run10_ms(c, plant))
            base.append(run10_ms(ctc, plant))
        m, b = statistics.median(mine), statistics.median(base)
        print(f"{name:16s} {us:10.2f} {raw:9.2f} {m:14.1f} {m / b:7.2f}")
    if a.compare:
        from lindelta.compare.run import run_compare
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            r = run_compare(ROOT / "examples" / "compare_controllers.toml", Path(d) / "out",
                            workers=2, progress=False)
            wall = time.perf_counter() - t0
        print(f"compare: {r['n_runs']} runs ({len(r['spec'].controllers)} controllers x "
              f"{len(r['spec'].scenarios)} scenarios) on 2 workers: {wall:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
