"""Speed of the controllers: the three targets of issue 9, for BENCHMARKS.md.

    python benchmarks/controllers.py                 # all three, Markdown table at the end
    python benchmarks/controllers.py --quick         # a short check that it runs (numbers
                                                     # not worth quoting)
    python benchmarks/run.py --only controllers      # the same rows into BENCHMARKS.md

1. *Every law costs at most 5 us per call from Python, median*: each
   registered built-in controller called as ``f = ctrl(t, q, qd, ref)``
   (its input checks, the output array and the dispatch included), every
   call timed; the median over all calls, the spread of the medians of the
   rounds, and beside it the compiled law alone, called with ready arrays
   (what the checks and dispatch of ``__call__`` add).
2. *In the compiled loop, a 10-s rigid-rod run costs at most 1.5x the CTC
   run*: the paper's helix, 10 s at 1 kHz on the rigid-rod plant, each law's
   run interleaved with a CTC run (the machine is shared: side by side, the
   ratio moves less than the times); medians, and the ratio of the medians.
3. *``compare`` with 7 controllers on 6 scenarios on the rigid-rod plant
   takes at most 60 s on 2 cores*: ``lindelta compare`` as a user runs it (a
   new process, imports, validation of the 42 pairs, compile-cache loading,
   2 local workers, the 42 10-s runs, the reports and figures), on
   ``examples/compare_controllers.toml`` without its PID (the paper's
   baseline CTC and issue 9's six laws); the time inside the runs (from the
   journal) beside the wall time shows what the set-up costs.

The controllers have the gains of ``examples/compare_controllers.toml``
(the adaptive CTC, not in it, its defaults).
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import lindelta as ld
from lindelta.controllers import CONTROLLERS, make_controller
from lindelta.simulation import warm_up

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "compare_controllers.toml"
CALL_GOAL_US, RUN_GOAL_RATIO, COMPARE_GOAL_S = 5.0, 1.5, 60.0


def controllers(robot):
    """name -> controller with the example's gains (defaults where it has none)."""
    import tomllib

    tables = {t["type"]: {k: v for k, v in t.items() if k != "type"}
              for t in tomllib.loads(EXAMPLE.read_text())["controllers"].values()}
    return {name: make_controller(name, tables.get(name, {}), robot)
            for name, cls in CONTROLLERS.items() if cls.__module__.startswith("lindelta.")}


# --------------------------------------------------------------------------- #
def _inputs(robot):
    q = ld.kinematics.inverse(robot, np.array([0.01, 0.02, 0.35]))
    qd = np.array([0.01, -0.02, 0.03])
    ref = ld.JointReference(q + 1e-3, qd * 0.9, np.array([0.1, 0.2, -0.1]))
    return q, qd, ref


def call_us(ctrl, robot, calls, rounds):
    """Median and round medians (us) of ``ctrl(t, q, qd, ref)``, every call timed,
    and the median of the compiled law alone with ready arrays."""
    q, qd, ref = _inputs(robot)
    ctrl.reset()
    ctrl(0.0, q, qd, ref)
    law, params, state, f = type(ctrl).law, ctrl.params, ctrl.state, np.empty(3)
    qr, qdr, qddr = ref
    pc = time.perf_counter_ns
    full, meds, raw = [], [], []
    for _ in range(rounds):
        ctrl.reset()
        ts = np.empty(calls)
        for k in range(calls):
            t0 = pc()
            ctrl(k * 1e-3, q, qd, ref)
            ts[k] = pc() - t0
        full.append(ts / 1e3)
        meds.append(float(np.median(ts)) / 1e3)
        ctrl.reset()
        ts = np.empty(calls)
        for k in range(calls):
            t0 = pc()
            law(k * 1e-3, q, qd, qr, qdr, qddr, params, state, f)
            ts[k] = pc() - t0
        raw.append(float(np.median(ts)) / 1e3)
    return float(np.median(np.concatenate(full))), meds, statistics.median(raw)


def run10_s(ctrl, plant, traj):
    t0 = time.perf_counter()
    res = ld.simulate(plant, ctrl, traj, 10.0, control_rate=1000.0, start="paper",
                      engine="compiled")
    wall = time.perf_counter() - t0
    if not res.complete:
        raise RuntimeError(f"{ctrl!r}: the 10-s run did not complete: {res.message}")
    return wall


def bench_laws(robot, calls, rounds, repeats):
    plant = ld.plants.make_plant("rigid-rod", robot)
    traj = ld.Helix.paper()
    ctls = controllers(robot)
    ctc = ctls["ctc"]
    rows = []
    for name, c in ctls.items():
        med, meds, raw = call_us(c, robot, calls, rounds)
        mine, base = [], []
        for _ in range(repeats):                 # interleaved with CTC
            mine.append(run10_s(c, plant, traj))
            base.append(run10_s(ctc, plant, traj))
        m, b = statistics.median(mine), statistics.median(base)
        ratios = [x / y for x, y in zip(mine, base)]
        rows.append({"name": name, "call_us": med, "call_lo": min(meds), "call_hi": max(meds),
                     "law_us": raw, "run_ms": m * 1e3, "ctc_ms": b * 1e3, "ratio": m / b,
                     "ratio_lo": min(ratios), "ratio_hi": max(ratios)})
        print(f"  {name:15s} call {med:6.2f} us (law alone {raw:5.2f} us)   10-s run "
              f"{m * 1e3:6.1f} ms, CTC {b * 1e3:6.1f} ms, ratio {m / b:4.2f}",
              file=sys.stderr, flush=True)
    return rows


# --------------------------------------------------------------------------- #
def compare_config(tmp: Path) -> Path:
    """examples/compare_controllers.toml without its [controllers.pid] table:
    7 controllers x 6 scenarios."""
    text = EXAMPLE.read_text()
    new, n = re.subn(r"^\[controllers\.pid\]\n(?:[^\[\n][^\n]*\n)*", "", text, flags=re.M)
    if n != 1:
        raise RuntimeError("cannot find [controllers.pid] in the example")
    path = tmp / "compare_7x6.toml"
    path.write_text(new)
    from lindelta.compare.spec import load_compare
    spec = load_compare(path)
    if (len(spec.controllers), len(spec.scenarios), spec.plant_type) != (7, 6, "rigid-rod"):
        raise RuntimeError(f"expected 7 x 6 on rigid-rod, got {len(spec.controllers)} x "
                           f"{len(spec.scenarios)} on {spec.plant_type}")
    return path


def _lindelta_cmd():
    exe = Path(sys.executable).with_name("lindelta")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "lindelta"]


def bench_compare(repeats, workers=2):
    walls, inside, longest = [], [], []
    with tempfile.TemporaryDirectory() as d:
        cfg = compare_config(Path(d))
        for r in range(repeats):
            out = Path(d) / f"out{r}"
            t0 = time.perf_counter()
            p = subprocess.run(_lindelta_cmd() + ["compare", str(cfg), "--out", str(out),
                                                  "--workers", str(workers)],
                               capture_output=True, text=True)
            wall = time.perf_counter() - t0
            recs = [json.loads(x) for x in (out / "runs.jsonl").read_text().splitlines()]
            if p.returncode not in (0, 1) or len(recs) != 42:   # 1: a run stopped early
                raise RuntimeError(f"compare failed (exit {p.returncode}): {p.stderr[-2000:]}")
            walls.append(wall)
            inside.append(sum(x["wall_s"] for x in recs))
            longest.append(max(recs, key=lambda x: x["wall_s"]))
            print(f"  compare 7 x 6 on {workers} workers: {wall:.1f} s wall, runs "
                  f"{inside[-1]:.1f} s in all (longest {longest[-1]['id']} "
                  f"{longest[-1]['wall_s']:.2f} s)", file=sys.stderr, flush=True)
    return {"wall": statistics.median(walls), "lo": min(walls), "hi": max(walls),
            "inside": statistics.median(inside), "workers": workers, "n": len(walls)}


# --------------------------------------------------------------------------- #
def rows(laws, cmp, rounds, repeats) -> list:
    """The measurements as rows of benchmarks/run.py's table (BENCHMARKS.md)."""
    def row(target, goal, measured, spread, baseline, ratio, met, note):
        return {"target": target, "goal": goal, "measured": measured, "spread": spread,
                "baseline": baseline, "ratio": ratio, "met": "yes" if met else "no",
                "note": note}

    out = []
    for r in laws:
        out.append(row(f"9.1 `{r['name']}` control update (Python call)",
                       f"median <= {CALL_GOAL_US:g} us", f"{r['call_us']:.2f} us",
                       f"round medians {r['call_lo']:.2f}-{r['call_hi']:.2f} us",
                       f"compiled law alone {r['law_us']:.2f} us",
                       f"{r['call_us'] / r['law_us']:.2f}x", r["call_us"] <= CALL_GOAL_US,
                       f"{rounds} rounds, every call timed; input checks and dispatch included"))
    for r in laws:
        out.append(row(f"9.2 10-s paper run, rigid-rod, compiled, `{r['name']}`",
                       f"<= {RUN_GOAL_RATIO:g}x the CTC run", f"{r['run_ms']:.0f} ms",
                       f"ratio per pair {r['ratio_lo']:.2f}-{r['ratio_hi']:.2f}",
                       f"CTC {r['ctc_ms']:.0f} ms", f"{r['ratio']:.2f}x",
                       r["ratio"] <= RUN_GOAL_RATIO, f"{repeats} pairs, interleaved with CTC"))
    if cmp is not None:
        setup = cmp["wall"] - cmp["inside"] / cmp["workers"]
        out.append(row("9.3 `lindelta compare`, 7 controllers x 6 scenarios, rigid-rod",
                       f"<= {COMPARE_GOAL_S:g} s on 2 cores", f"{cmp['wall']:.1f} s",
                       f"{cmp['lo']:.1f}-{cmp['hi']:.1f} s over {cmp['n']}",
                       f"the 42 runs alone {cmp['inside']:.1f} s (sum)",
                       f"set-up and reports {setup:.1f} s", cmp["wall"] <= COMPARE_GOAL_S,
                       f"a new process, {cmp['workers']} local workers, "
                       f"examples/compare_controllers.toml without PID"))
    return out


def markdown(table) -> str:
    keys = ("target", "goal", "measured", "spread", "baseline", "ratio", "met", "note")
    lines = ["| " + " | ".join(keys).replace("measured", "measured (median)") + " |",
             "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(str(r[k]) for k in keys) + " |" for r in table]
    return "\n".join(lines) + "\n"


def bench_controllers(quick=False, rounds=7, calls=5000, repeats=7, compare_repeats=3,
                      compare=True) -> list:
    """Issue 9's three targets as table rows (``benchmarks/run.py --only controllers``)."""
    if quick:
        rounds, calls, repeats, compare_repeats = 2, 300, 1, 1
    robot = ld.RobotParams.paper()
    warm_up(("rigid-rod",))
    print("[bench] laws: per call from Python, 10-s runs against CTC", file=sys.stderr)
    laws = bench_laws(robot, calls, rounds, repeats)
    cmp = None
    if compare:
        print("[bench] compare 7 x 6", file=sys.stderr)
        cmp = bench_compare(compare_repeats)
    return rows(laws, cmp, rounds, repeats)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true",
                    help="few calls and repeats: checks that it runs (numbers not worth quoting)")
    ap.add_argument("--rounds", type=int, default=7, help="rounds of timed calls per law")
    ap.add_argument("--calls", type=int, default=5000, help="timed calls per round")
    ap.add_argument("--repeats", type=int, default=7, help="10-s run pairs per law")
    ap.add_argument("--compare-repeats", type=int, default=3)
    ap.add_argument("--no-compare", action="store_true")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    table = bench_controllers(a.quick, a.rounds, a.calls, a.repeats, a.compare_repeats,
                              not a.no_compare)
    print(f"[bench] {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    print(markdown(table))
    return 0


if __name__ == "__main__":
    sys.exit(main())
