"""Side by side: this checkout against an earlier commit, in one run.

    python benchmarks/against_commit.py [--base COMMIT] [--rounds N] [--only mujoco,...]

The earlier commit is checked out in a temporary git worktree and imported
from its ``src/`` with the same virtual environment (the dependencies are
the same). Each measurement runs in a fresh subprocess, alternating between
the two trees round by round, so that the load of a shared machine falls on
both alike; medians over the rounds and their ratio are printed as a
Markdown table (for BENCHMARKS.md).

Measured: the paper's 10-s run on the rigid-rod plant (CTC and PID), the
MuJoCo closed loop (CTC, 2 s of simulated time), and a sweep of 1,000 10-s
rigid-rod runs on 2 workers (``--sweep``, slow).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SNIPPET = r"""
import json, sys, time
import lindelta as ld
what = sys.argv[1]
robot = ld.RobotParams.paper()
traj = ld.Helix.paper()
def make(name):
    if name == "ctc":
        return ld.ComputedTorque(ld.MassSplitModel(robot), 1500, 200)
    return ld.PID(2500, 200, 350)
out = {}
if what in ("ctc", "pid"):
    plant = ld.RigidRodPlant(robot)
    c = make(what)
    ld.simulate(plant, c, traj, 1.0)  # compile / cache load
    ts = []
    for _ in range(5):
        t0, c0 = time.perf_counter(), time.process_time(); ld.simulate(plant, c, traj, 10.0)
        ts.append((time.perf_counter() - t0, time.process_time() - c0))
    out["s"] = sorted(w for w, _ in ts)[2]; out["cpu"] = sorted(c for _, c in ts)[2]
elif what == "mujoco":
    plant = ld.plants.make_plant("mujoco", robot)
    c = make("ctc")
    ld.simulate(plant, c, traj, 0.2)
    import mujoco
    m = plant.model
    n = int(round(2.0 / m.opt.timestep))
    ts, per = [], []
    for _ in range(3):
        t0, c0 = time.perf_counter(), time.process_time(); ld.simulate(plant, c, traj, 2.0)
        ts.append((time.perf_counter() - t0, time.process_time() - c0))
        # the same number of bare physics steps, MuJoCo's own C loop, same model
        c1 = time.process_time(); mujoco.mj_step(m, plant.data, n)
        per.append(ts[-1][1] / (time.process_time() - c1))
    out["s"] = sorted(w for w, _ in ts)[1]; out["cpu"] = sorted(c for _, c in ts)[1]
    out["per_bare"] = sorted(per)[1]
elif what == "sweep":
    import tempfile, pathlib
    from lindelta.sweep import run_sweep
    spec = sys.argv[2]
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter(); run_sweep(spec, pathlib.Path(d) / "out", workers=2); out["s"] = time.perf_counter() - t0
print(json.dumps(out))
"""


#: which clock the comparisons use: "s" (wall) or "cpu" (the process's CPU
#: time, which a shared machine's load moves less; the sweep, which runs in
#: worker processes, is always timed by the wall clock)
CLOCK = "s"


#: per measurement and tree, the closed loop's CPU time over that of as many
#: bare mj_step calls in the same process (MuJoCo only): the cost of
#: lindelta's own work per tick, which the machine's load moves much less
#: than either time
PER_BARE: dict = {}


def run(src: Path, what: str, *extra) -> float:
    env = dict(os.environ, PYTHONPATH=str(src))
    r = subprocess.run([sys.executable, "-c", SNIPPET, what, *extra], env=env,
                       capture_output=True, text=True, timeout=3600)
    if r.returncode:
        raise SystemExit(f"{what} failed under {src}:\n{r.stderr[-2000:]}")
    got = json.loads(r.stdout.strip().splitlines()[-1])
    if "per_bare" in got:
        PER_BARE.setdefault((what, str(src)), []).append(got["per_bare"])
    return got.get(CLOCK, got["s"])


def sweep_spec(tmp: Path) -> Path:
    """The 40 x 25 gain grid of examples/sweep_gains.toml: 1,000 10-s runs."""
    return ROOT / "examples" / "sweep_gains.toml"


NAMES = {"ctc": "10-s paper run, rigid-rod, CTC", "pid": "10-s paper run, rigid-rod, PID",
         "mujoco": "MuJoCo closed loop, CTC, 2 s simulated",
         "sweep": "sweep of 1,000 10-s rigid-rod runs, 2 workers"}
#: the last landing before the plug-in redesign (issue 8)
BASE = "c69bf19"


def measure(base=BASE, rounds=5, sweep=False, sweep_rounds=3, only=None):
    """{what: (before medians list, after list)}: each measurement in a fresh
    process, the two trees alternating round by round; ``only``: a list of
    the measurements to make (default: all)."""
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        wt = tmp / "base"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "-q", "--detach", str(wt),
                        base], check=True)
        try:
            trees = {"before": wt / "src", "after": ROOT / "src"}
            whats = [("ctc", ()), ("pid", ()), ("mujoco", ())]
            if sweep:
                whats.append(("sweep", (str(sweep_spec(tmp)),)))
            if only:
                whats = [(w, x) for w, x in whats if w in only]
            res = {(w, k): [] for w, _ in whats for k in trees}
            for r in range(rounds):
                for w, extra in whats:
                    if w == "sweep" and r >= sweep_rounds:
                        continue
                    order = list(trees) if r % 2 == 0 else list(trees)[::-1]
                    for k in order:
                        res[(w, k)].append(run(trees[k], w, *extra))
                print(f"round {r + 1}/{rounds} done", file=sys.stderr, flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(wt)])
    return {w: (res[(w, "before")], res[(w, "after")]) for w, _ in whats}


def bench_side_by_side(rounds=5, sweep=True, base=BASE):
    """Rows for benchmarks/run.py: each measurement against ``base``, goal
    within 5 % (issue 8)."""
    rows = []
    for w, (b, a) in measure(base, rounds, sweep).items():
        mb, ma = statistics.median(b), statistics.median(a)
        rows.append({"target": f"{NAMES[w]}: this tree against {base}", "goal": "<= 1.05x",
                     "measured": f"{ma * 1e3:.0f} ms", "spread": f"{min(a) * 1e3:.0f}-"
                     f"{max(a) * 1e3:.0f} ms", "baseline": f"{base}: {mb * 1e3:.0f} ms",
                     "ratio": f"{ma / mb:.2f}", "met": "yes" if ma / mb <= 1.05 else "no",
                     "note": f"{len(a)} rounds, fresh processes, the trees alternating"})
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base", default=BASE, help="the earlier commit (default: the last "
                                                 "landing before the plug-in redesign)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--sweep", action="store_true", help="also the 1,000-run sweep (slow)")
    ap.add_argument("--cpu", action="store_true",
                    help="compare process CPU time instead of wall time (a loaded machine)")
    ap.add_argument("--only", default=None,
                    help="comma-separated measurements to make: " + ", ".join(NAMES)
                         + " (default: all but sweep, unless --sweep)")
    args = ap.parse_args(argv)
    only = None
    if args.only:
        only = [w.strip() for w in args.only.split(",") if w.strip()]
        bad = [w for w in only if w not in NAMES]
        if bad:
            ap.error(f"unknown measurement {bad[0]!r}; choose from {', '.join(NAMES)}")
        if "sweep" in only:
            args.sweep = True
    global CLOCK
    CLOCK = "cpu" if args.cpu else "s"
    got = measure(args.base, args.rounds, args.sweep, only=only)
    print(f"| measurement | before ({args.base}) | after | after / before | median of the "
          f"paired ratios | fastest before, after | rounds |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for w, (b, a) in got.items():
        mb, ma = statistics.median(b), statistics.median(a)
        paired = statistics.median(x / y for x, y in zip(a, b))
        print(f"| {NAMES[w]} | {mb * 1e3:.1f} ms | {ma * 1e3:.1f} ms | {ma / mb:.3f} | "
              f"{paired:.3f} | {min(b) * 1e3:.1f} ms, {min(a) * 1e3:.1f} ms | {len(a)} |")
    for (w, src), v in sorted(PER_BARE.items()):
        tree = "after" if Path(src) == ROOT / "src" else "before"
        print(f"\n{NAMES[w]}, {tree}: the closed loop over as many bare mj_step (C loop, same "
              f"process, CPU time): median {statistics.median(v):.3f} over {len(v)} rounds "
              f"({min(v):.3f}-{max(v):.3f})")


if __name__ == "__main__":
    main()
