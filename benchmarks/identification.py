"""Speed of dynamic identification (issue 10); medians over repeated runs.

    .venv/bin/python benchmarks/identification.py

* the regressor for 10,000 samples (goal <= 50 ms);
* `identify` on a 60-s log at 1 kHz, CSV read included (goal <= 5 s);
* the adaptive law per call (goal <= 10 us): from Python, and its extra
  cost per tick inside the compiled loop over CTC's.

The machines are shared: every figure is a median, with the spread
(min-max) beside it.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

import lindelta as ld  # noqa: E402
from lindelta.controllers import AdaptiveComputedTorque  # noqa: E402
from lindelta.identification import estimation as S  # noqa: E402
from lindelta import regressor as R  # noqa: E402
from identification_common import PAPER, TRUE_PAPER, excitation  # noqa: E402


def timed(fn, repeats):
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return statistics.median(out), min(out), max(out)


#: rows for benchmarks/run.py (BENCHMARKS.md), filled by :func:`show`
ROWS = []


def show(name, goal, med, lo, hi, unit="ms", scale=1e3, note=""):
    ok = "met" if med <= goal else "MISSED"
    print(f"{name:48s} median {med * scale:9.3f} {unit}  (min {lo * scale:.3f}, max "
          f"{hi * scale:.3f})  goal <= {goal * scale:g} {unit}: {ok}")
    ROWS.append({"target": name, "goal": f"<= {goal * scale:g} {unit}",
                 "measured": f"{med * scale:.3g} {unit}",
                 "spread": f"{lo * scale:.3g}-{hi * scale:.3g} {unit}", "baseline": "",
                 "ratio": "", "met": "yes" if med <= goal else "no", "note": note})


def bench_identification():
    """The rows of this benchmark, for benchmarks/run.py."""
    ROWS.clear()
    main()
    return list(ROWS)


def main():
    tr = excitation("paper")
    t = np.arange(0.0, 10.0, 1e-3)
    q, qd, qdd = ld.trajectories.joint_reference(PAPER, tr, t)
    q, qd, qdd = q[:10000], qd[:10000], qdd[:10000]
    R.model_regressor(PAPER, q, qd, qdd, "exact")              # compile
    show("regressor, 10,000 samples (exact model)", 0.05,
         *timed(lambda: R.model_regressor(PAPER, q, qd, qdd, "exact"), 21))
    show("regressor kernel alone, 10,000 samples", 0.05,
         *timed(lambda: R.regressor_batch(PAPER.packed, q, qd, qdd, 0.0), 21))

    plant = ld.plants.make_plant("rigid-rod", TRUE_PAPER, viscous=[2.0, 2.5, 1.8],
                                 coulomb=[0.3, 0.4, 0.5])
    res = ld.simulate(plant, ld.ComputedTorque(ld.MassSplitModel(PAPER, 0.5), 1500, 200), tr,
                      duration=60.0, start=list(tr.start))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "log.csv"
        S.write_log(path, res.t, res.q, res.f)
        S.identify(S.read_log(path), PAPER)                      # warm
        show(f"identify, 60-s log at 1 kHz ({res.t.size} samples), read included", 5.0,
             *timed(lambda: S.identify(S.read_log(path), PAPER), 5), unit="s", scale=1.0)
        log = S.read_log(path)
        show("identify, 60-s log, in memory", 5.0, *timed(lambda: S.identify(log, PAPER), 5),
             unit="s", scale=1.0)

    ada = AdaptiveComputedTorque(PAPER, adapt="all")
    qr = ld.kinematics.inverse(PAPER, [0.0, 0.02, 0.4])
    qm = qr + 1e-4
    ref = (qr, np.full(3, 0.01), np.zeros(3))
    z = np.zeros(3)
    ada(0.0, qm, z, ref)
    n = 20000

    def calls():
        for k in range(n):
            ada(k * 1e-3, qm, z, ref)

    med, lo, hi = timed(calls, 7)
    med_py = med
    show("adaptive law, one call from Python (all 9 adapt)", 10e-6, med / n, lo / n, hi / n,
         unit="us", scale=1e6)
    law, params, state, f = type(ada).law, ada.params, ada.state, np.empty(3)
    qd_r, qdd_r = ref[1].copy(), ref[2].copy()

    def raw():
        for k in range(n):
            law(k * 1e-3, qm, z, qr, qd_r, qdd_r, params, state, f)

    med, lo, hi = timed(raw, 7)
    show("adaptive law, the compiled law called from Python", 10e-6, med / n, lo / n, hi / n,
         unit="us", scale=1e6)
    import numba

    @numba.njit(cache=False)
    def loop(law_, n_, qm_, z_, qr_, qdr_, qddr_, params_, state_, f_):
        for k in range(n_):
            law_(k * 1e-3, qm_, z_, qr_, qdr_, qddr_, params_, state_, f_)
        return f_[0]

    loop(law, 10, qm, z, qr, qd_r, qdd_r, params, state, f)
    med, lo, hi = timed(lambda: loop(law, n, qm, z, qr, qd_r, qdd_r, params, state, f), 7)
    show("adaptive law, per call inside compiled code", 10e-6, med / n, lo / n, hi / n,
         unit="us", scale=1e6)
    ctc = ld.ComputedTorque(ld.RigidRodModel(PAPER), 1500, 200)
    med_c, lo_c, hi_c = timed(lambda: [ctc(k * 1e-3, qm, z, ref) for k in range(n)], 7)
    print(f"{'  (CTC, one call from Python, for comparison)':48s} median {med_c / n * 1e6:9.3f} us")
    py_row = ROWS[-3]
    py_row["baseline"] = f"CTC (rigid-rod model), same way: {med_c / n * 1e6:.3g} us"
    py_row["ratio"] = f"{med_py / med_c:.2f}x CTC"
    # inside the compiled loop: a 10-s run with each, interleaved
    helix = ld.Helix.paper()

    def run(ctl):
        return ld.simulate(ld.RigidRodPlant(PAPER), ctl, helix, duration=10.0, start="paper")

    run(ada), run(ctc)
    ta, tc = [], []
    for _ in range(7):
        ta.append(timed(lambda: run(ada), 1)[0])
        tc.append(timed(lambda: run(ctc), 1)[0])
    extra = (statistics.median(ta) - statistics.median(tc)) / 10000
    ROWS.append({"target": "10-s rigid-rod run, compiled loop: adaptive vs CTC",
                 "goal": "<= 10 us per tick more than CTC", "measured":
                 f"{statistics.median(ta) * 1e3:.0f} ms ({extra * 1e6:+.2f} us per tick)",
                 "spread": f"{min(ta) * 1e3:.0f}-{max(ta) * 1e3:.0f} ms",
                 "baseline": f"CTC {statistics.median(tc) * 1e3:.0f} ms",
                 "ratio": f"{statistics.median(ta) / statistics.median(tc):.2f}",
                 "met": "yes" if extra <= 10e-6 else "no", "note": "interleaved, 7 each"})
    print(f"{'10-s run, rigid-rod plant, compiled loop':48s} adaptive {statistics.median(ta):.4f}"
          f" s, CTC {statistics.median(tc):.4f} s: adaptive costs {extra * 1e6:+.2f} us per tick "
          f"more than CTC")


if __name__ == "__main__":
    main()
