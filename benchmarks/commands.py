"""Start-up of two short commands, side by side with an earlier commit.

    python benchmarks/commands.py [--base 52e2b0e] [--rounds 5]

`lindelta calibrate` of 200 generated full-mode measurements (the
printer-sized robot of tests/robots.py) and `lindelta identify` of a generated 60-s, 1-kHz
log (the paper's robot, CTC on the rigid-rod plant with friction), each in
a fresh process, ``python -m lindelta`` with ``PYTHONPATH`` the tree's
``src``. The goal: at most 1 s beyond the command's work.

* wall: median over the rounds of a fresh process's wall time;
* work: the same command run a second time inside one process (every
  module imported, every compiled kernel loaded: what remains is the
  command's own work: reading, fitting, writing, drawing), median over the
  rounds;
* start-up: wall minus work (interpreter start, imports, loading compiled
  kernels from numba's cache, first-call costs).

The earlier commit is checked out in a git worktree (``--base-dir``,
default /tmp/base-<commit>, made if missing) and run with the same
virtual environment; rounds alternate the two trees so the load of a shared
machine falls on both alike. Each tree runs both commands once before the
timed rounds (numba's cache filled, nothing compiled while timed).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: data generation, run once with this checkout
GENERATE = r"""
import json, sys
from pathlib import Path
import numpy as np
import lindelta as ld
from lindelta import kinematics as kin
from lindelta.calibration.data import write_csv
from lindelta.calibration.plan import workspace_grid
from lindelta.calibration.study import simulate_full
from lindelta.config import load_robot
from lindelta.geometry import Geometry, GeometryErrors
from lindelta.identification import estimation as S
sys.path.insert(0, sys.argv[2])
from identification_common import PAPER, TRUE_PAPER, excitation
from robots import PRINTER
out = Path(sys.argv[1])

def robot_file(path, robot):
    lines = ["[robot]"] + [f"{k} = {json.dumps(v)}" for k, v in robot.to_dict().items()]
    path.write_text("\n".join(lines) + "\n")

robot_file(out / "printer.toml", PRINTER)
robot = load_robot(out / "printer.toml")
rng = np.random.default_rng(0)
true = Geometry(robot, GeometryErrors.random(rng))
cand = workspace_grid(robot, 11, 6)
q = kin.inverse(robot, cand[rng.choice(len(cand), 200, replace=False)])
write_csv(out / "measurements.csv", ("q1_m", "q2_m", "q3_m", "x_m", "y_m", "z_m"),
          np.column_stack([q, simulate_full(true, q, 1e-5, rng)]), "frame: lindelta")
tr = excitation("paper")
plant = ld.plants.make_plant("rigid-rod", TRUE_PAPER, viscous=[2.0, 2.5, 1.8],
                             coulomb=[0.3, 0.4, 0.5])
res = ld.simulate(plant, ld.ComputedTorque(ld.MassSplitModel(PAPER, 0.5), 1500, 200), tr,
                  duration=60.0, start=list(tr.start))
S.write_log(out / "log.csv", res.t, res.q, res.f)
robot_file(out / "paper.toml", PAPER)
"""

#: the command twice in one process: the second call's wall time is the work
IN_PROCESS = r"""
import contextlib, io, json, sys, time
from lindelta.cli import main
argv = json.loads(sys.argv[1])
with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
    assert main(argv) == 0
    t0 = time.perf_counter()
    assert main(argv) == 0
    work = time.perf_counter() - t0
print(json.dumps({"work": work}))
"""


def commands(data: Path, out: Path) -> dict:
    return {
        "calibrate": ["calibrate", str(data / "measurements.csv"), "--config",
                      str(data / "printer.toml"), "--out", str(out / "cal"), "--force"],
        "identify": ["identify", str(data / "log.csv"), "--robot", str(data / "paper.toml"),
                     "--out", str(out / "idf"), "--force"],
    }


def _env(src: Path) -> dict:
    return dict(os.environ, PYTHONPATH=str(src))


def _fresh(src: Path, argv) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "lindelta", *argv], check=True, env=_env(src),
                   capture_output=True)
    return time.perf_counter() - t0


def _work(src: Path, argv) -> float:
    r = subprocess.run([sys.executable, "-c", IN_PROCESS, json.dumps(argv)], check=True,
                       env=_env(src), capture_output=True, text=True)
    return json.loads(r.stdout.strip().splitlines()[-1])["work"]


def base_tree(commit: str, base_dir: str | None) -> Path:
    path = Path(base_dir or f"/tmp/base-{commit}")
    if not (path / "src" / "lindelta").is_dir():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), commit],
                       check=True, capture_output=True)
    return path


def measure(base: str = "52e2b0e", rounds: int = 5, base_dir: str | None = None) -> dict:
    """{command: {tree: {"wall": [...], "work": [...]}}} over ``rounds``."""
    trees = {"this": ROOT / "src", base: base_tree(base, base_dir) / "src"}
    res = {}
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        data.mkdir()
        subprocess.run([sys.executable, "-c", GENERATE, str(data), str(ROOT / "tests")],
                       check=True, env=_env(ROOT / "src"), capture_output=True)
        cmds = {name: {t: commands(data, Path(tmp) / t)[name] for t in trees} for name in
                ("calibrate", "identify")}
        for name in cmds:
            for t, src in trees.items():   # fill each tree's numba cache, untimed
                _fresh(src, cmds[name][t])
        for name in cmds:
            res[name] = {t: {"wall": [], "work": []} for t in trees}
            for r in range(rounds):
                order = list(trees) if r % 2 == 0 else list(trees)[::-1]
                for t in order:
                    res[name][t]["wall"].append(_fresh(trees[t], cmds[name][t]))
                    res[name][t]["work"].append(_work(trees[t], cmds[name][t]))
    return res


def rows(res: dict, base: str) -> list:
    out = []
    what = {"calibrate": "`lindelta calibrate` of 200 full-mode measurements (fit)",
            "identify": "`lindelta identify` of a 60-s, 1-kHz log"}
    for name, by in res.items():
        med = {t: (statistics.median(v["wall"]), statistics.median(v["work"]))
               for t, v in by.items()}
        (w, k), (wb, kb) = med["this"], med[base]
        over = [a - b for a, b in zip(by["this"]["wall"], by["this"]["work"])]
        out.append({"target": f"{what[name]}: start-up beyond its work",
                    "goal": "<= 1 s", "measured": f"{w - k:.2f} s (wall {w:.2f} s, work {k:.2f} s)",
                    "spread": f"per round {min(over):.2f}-{max(over):.2f} s",
                    "baseline": f"{base}: {wb - kb:.2f} s (wall {wb:.2f} s, work {kb:.2f} s)",
                    "ratio": f"{(wb - kb) / max(w - k, 1e-9):.1f}x less start-up",
                    "met": "yes" if w - k <= 1.0 else "no",
                    "note": f"fresh `python -m lindelta` processes, {len(over)} rounds "
                            f"alternating the two trees; work = the same command again in one "
                            f"process"})
    return out


def bench_commands(rounds: int = 5, base: str = "52e2b0e") -> list:
    """Rows for benchmarks/run.py (BENCHMARKS.md)."""
    return rows(measure(base, rounds), base)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base", default="52e2b0e")
    ap.add_argument("--base-dir", default=None)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args(argv)
    res = measure(args.base, args.rounds, args.base_dir)
    for r in rows(res, args.base):
        print(f"{r['target']}: {r['measured']}; {r['spread']}; {r['baseline']}; {r['ratio']}; "
              f"met {r['met']}")
    print(json.dumps(res))


if __name__ == "__main__":
    main()
