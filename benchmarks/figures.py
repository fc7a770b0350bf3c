"""How much of ``lindelta reproduce`` is spent drawing figures (issue 8).

    python benchmarks/figures.py [--repeats 5] [--plant mujoco] [--src DIR ...]

Each repeat runs ``lindelta reproduce --out TMP --force`` in a fresh process
and times, inside that process, the whole command and the figure phase
(every function of ``lindelta.experiments.plots.FIGURES``, ``plots.save``
and ``plots.draw_all`` where it exists), in wall time and in the process's
CPU time (the machines are shared: CPU time moves less with their load). With several ``--src`` directories (e.g. the ``src`` of a
git worktree of an earlier commit) the versions are run interleaved, one
repeat of each in turn, so that they see the same machine load; each is
given a warm-up run first (numba compiles into its cache). Prints medians.
Nothing here is a unit test.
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

DRIVER = r"""
import json, sys, time
t_start, c_start = time.perf_counter(), time.process_time()
from lindelta.experiments import plots
from lindelta.cli import main

spent = {"figures": 0.0, "figures_cpu": 0.0, "depth": 0}

def timed(fn):
    def wrapper(*a, **k):
        spent["depth"] += 1
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            return fn(*a, **k)
        finally:
            spent["depth"] -= 1
            if spent["depth"] == 0:  # count nested calls once (draw_all calls save)
                spent["figures"] += time.perf_counter() - t0
                spent["figures_cpu"] += time.process_time() - c0
    return wrapper

for name in list(plots.FIGURES):
    plots.FIGURES[name] = timed(plots.FIGURES[name])
plots.save = timed(plots.save)
if hasattr(plots, "draw_all"):
    plots.draw_all = timed(plots.draw_all)
code = main(["reproduce", "--out", sys.argv[1], "--force", "--plant", sys.argv[2]])
total, cpu = time.perf_counter() - t_start, time.process_time() - c_start
print("BENCH " + json.dumps({"code": code, "total_s": total, "figures_s": spent["figures"],
                             "cpu_s": cpu, "figures_cpu_s": spent["figures_cpu"]}))
"""


def run_once(src: Path, out: Path, plant: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(src), MPLBACKEND="Agg")
    r = subprocess.run([sys.executable, "-c", DRIVER, str(out), plant], capture_output=True,
                       text=True, env=env, timeout=900)
    for line in r.stdout.splitlines():
        if line.startswith("BENCH "):
            return json.loads(line[6:])
    raise RuntimeError(f"reproduce failed with {src}:\n{r.stdout}\n{r.stderr}")


def bench_figures(repeats=5, plant="mujoco"):
    """The figure share of ``lindelta reproduce`` as a row for benchmarks/run.py
    (issue 8: at most a quarter of its time), CPU time of the process."""
    with tempfile.TemporaryDirectory() as tmp:
        run_once(ROOT / "src", Path(tmp) / "warm", plant)
        rs = [run_once(ROOT / "src", Path(tmp) / f"r{k}", plant) for k in range(repeats)]
    med = statistics.median
    share = [r["figures_cpu_s"] / r["cpu_s"] for r in rs]
    wall = [r["figures_s"] / r["total_s"] for r in rs]
    return [{"target": f"share of `lindelta reproduce` (plant {plant}) spent on figures",
             "goal": "<= 25 %", "measured": f"{100 * med(share):.0f} % of CPU time",
             "spread": f"{100 * min(share):.0f}-{100 * max(share):.0f} %",
             "baseline": f"reproduce {med([r['cpu_s'] for r in rs]):.2f} s CPU, "
                         f"{med([r['total_s'] for r in rs]):.2f} s wall",
             "ratio": f"{100 * med(wall):.0f} % of wall time", "met":
             "yes" if med(share) <= 0.25 else "no",
             "note": f"{repeats} fresh processes; four figures (trajectory, joint and task "
                     f"errors, forces)"}]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--plant", default="mujoco")
    ap.add_argument("--src", action="append", default=None,
                    help="a lindelta src directory to measure (repeatable; default: this tree)")
    args = ap.parse_args(argv)
    srcs = [Path(s).resolve() for s in (args.src or [ROOT / "src"])]
    rows = {s: [] for s in srcs}
    with tempfile.TemporaryDirectory() as tmp:
        for s in srcs:  # warm-up: numba cache, file system
            run_once(s, Path(tmp) / "warm", args.plant)
        for k in range(args.repeats):
            for s in srcs:
                rows[s].append(run_once(s, Path(tmp) / f"r{k}", args.plant))
    med = statistics.median
    for s, rs in rows.items():
        for clock, tk, fk in (("wall", "total_s", "figures_s"), ("CPU", "cpu_s", "figures_cpu_s")):
            tot = [r[tk] for r in rs]
            fig = [r[fk] for r in rs]
            share = [r[fk] / r[tk] for r in rs]
            print(f"{s} ({clock} time): reproduce --plant {args.plant} total median "
                  f"{med(tot):.2f} s [{min(tot):.2f}-{max(tot):.2f}], figures median "
                  f"{med(fig):.2f} s [{min(fig):.2f}-{max(fig):.2f}], figure share median "
                  f"{100 * med(share):.0f} % [{100 * min(share):.0f}-{100 * max(share):.0f} %] "
                  f"over {len(rs)} runs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
