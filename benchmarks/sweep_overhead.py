"""What a sweep costs beyond its runs: the same runs alone, and the sweep
command, side by side in one run (alternating, medians over repeats).

    python benchmarks/sweep_overhead.py [--workers 2] [--repeats 3]
                                        [--runs 200] [--mujoco-runs 40]

For each plant (rigid-rod, then MuJoCo) the sweep is a copy of
``examples/sweep_gains.toml`` (the paper's 10-s CTC run, a Kp x Kv grid)
with its ``plant.type`` set, cut to the number of runs asked.

* **runs alone**: the sweep's runs as plain ``simulate`` calls, split over
  ``workers`` processes started together; each process builds its
  experiments and warms the kernels up untimed, then times its loop of
  ``simulate`` calls. The runs' own time is the slowest process's loop:
  the wall time of the runs on ``workers`` cores with nothing else.
* **sweep call**: ``run_sweep`` in a fresh process, timed from the call to
  its return (loading the spec, the warm-up, starting the workers, the runs,
  runs.jsonl, the summaries and the heat map).
* **sweep command**: ``python -m lindelta sweep ... --workers N`` timed from
  outside (the interpreter's start and lindelta's import included).

Printed: medians, and the goal's ratio, sweep wall / runs' own time (at most
1.2). Both sweeps give the same runs.jsonl metrics as a sweep on one worker
(checked here on the first repeat).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

_ALONE = r"""
import json, sys, time
from lindelta.sweep.spec import load_sweep
from lindelta.config import build
from lindelta.simulation import simulate, warm_up
spec = load_sweep(sys.argv[1], validate_runs=False)
k, n = int(sys.argv[2]), int(sys.argv[3])
runs = [build(spec.base.with_overrides(ov)) for i, _, ov in spec.runs() if i % n == k]
p, c, t, kw = runs[0]
warm_up(p, c, t, **kw)
sys.stdout.write("ready\n"); sys.stdout.flush()
sys.stdin.readline()                        # all processes start together
t0 = time.perf_counter()
for p, c, t, kw in runs:
    simulate(p, c, t, on_failure="return", **kw)
print(json.dumps({"loop_s": time.perf_counter() - t0, "runs": len(runs)}))
"""

_CALL = r"""
import json, sys, time
t0 = time.perf_counter()
from lindelta.sweep import run_sweep
t1 = time.perf_counter()
s = run_sweep(sys.argv[1], sys.argv[2], workers=int(sys.argv[3]), force=True, progress=False)
print(json.dumps({"call_s": time.perf_counter() - t1, "import_s": t1 - t0,
                  "compute_s": s.compute_s, "compile_s": s.compile_s, "runs": s.n_computed}))
"""


def sized_sweep(tmp: Path, plant: str, n_runs: int) -> Path:
    """examples/sweep_gains.toml on ``plant`` with an a x b grid of about n_runs."""
    import tomllib
    import shutil

    src = ROOT / "examples" / "sweep_gains.toml"
    spec = tomllib.loads(src.read_text())
    kp_key, kv_key = list(spec["sweep"]["grid"])
    nb = 10 if n_runs >= 100 else max(1, min(10, n_runs // 4))
    na = max(1, n_runs // nb)
    text = src.read_text()
    out, in_grid = [], False
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("["):
            in_grid = s.startswith("[sweep.grid]")
        if in_grid and s.startswith(f'"{kp_key}"'):
            line = re.sub(r"num\s*=\s*\d+", f"num = {na}", line)
        if in_grid and s.startswith(f'"{kv_key}"'):
            line = re.sub(r"num\s*=\s*\d+", f"num = {nb}", line)
        if s.startswith('"plant.type"'):
            line = f'"plant.type" = "{plant}"'
        out.append(line)
    shutil.copy(src.parent / spec["base"], tmp / spec["base"])
    path = tmp / f"sweep_{plant}_{na}x{nb}.toml"
    path.write_text("\n".join(out) + "\n")
    return path


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    return env


def runs_alone(spec: Path, workers: int) -> float:
    """Wall time of the sweep's runs as plain simulate calls on ``workers``
    processes started together (the slowest process's loop), s."""
    procs = [subprocess.Popen([sys.executable, "-c", _ALONE, str(spec), str(k), str(workers)],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                              env=_env())
             for k in range(workers)]
    for p in procs:
        if p.stdout.readline().strip() != "ready":
            raise RuntimeError("a runs-alone process failed")
    for p in procs:
        p.stdin.write("go\n")
        p.stdin.flush()
    out = [json.loads(p.communicate()[0].strip().splitlines()[-1]) for p in procs]
    return max(o["loop_s"] for o in out)


def sweep_call(spec: Path, out: Path, workers: int) -> dict:
    r = subprocess.run([sys.executable, "-c", _CALL, str(spec), str(out), str(workers)],
                       check=True, capture_output=True, text=True, env=_env(),
                       cwd=tempfile.gettempdir())
    return json.loads(r.stdout.strip().splitlines()[-1])


def sweep_command(spec: Path, out: Path, workers: int) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "lindelta", "sweep", str(spec), "--out", str(out),
                    "--workers", str(workers), "--force"], check=True, capture_output=True,
                   env=_env(), cwd=tempfile.gettempdir())
    return time.perf_counter() - t0


def metrics_of(out: Path) -> dict:
    recs = [json.loads(x) for x in (out / "runs.jsonl").read_text().splitlines() if x.strip()]
    return {r["id"]: r["metrics"] for r in recs}


def measure(plant: str, n_runs: int, workers: int, repeats: int, tmp: Path) -> dict:
    spec = sized_sweep(tmp, plant, n_runs)
    sweep_call(spec, tmp / f"{plant}-warm", workers)           # warm numba's cache
    alone, call, cmd, comp = [], [], [], []
    for r in range(repeats):
        alone.append(runs_alone(spec, workers))
        c = sweep_call(spec, tmp / f"{plant}-call-{r}", workers)
        call.append(c["call_s"])
        comp.append(c["compile_s"])
        cmd.append(sweep_command(spec, tmp / f"{plant}-cmd-{r}", workers))
    one = tmp / f"{plant}-one"
    sweep_call(spec, one, 1)
    same = metrics_of(one) == metrics_of(tmp / f"{plant}-call-0") == metrics_of(
        tmp / f"{plant}-cmd-0")
    m = {k: statistics.median(v) for k, v in
         (("alone", alone), ("call", call), ("cmd", cmd), ("compile", comp))}
    return {"plant": plant, "runs": c["runs"], "workers": workers, "repeats": repeats,
            **m, "alone_range": (min(alone), max(alone)), "call_range": (min(call), max(call)),
            "cmd_range": (min(cmd), max(cmd)), "same_metrics": same,
            "ratio_call": m["call"] / m["alone"], "ratio_cmd": m["cmd"] / m["alone"]}


def bench_sweep_overhead(workers: int = 2, repeats: int = 3, runs: int = 200,
                         mujoco_runs: int = 40) -> list:
    """Rows for benchmarks/run.py: the sweep's wall time against its runs' own."""
    from run import row

    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for plant, n in (("rigid-rod", runs), ("mujoco", mujoco_runs)):
            m = measure(plant, n, workers, repeats, Path(tmp))
            out.append(row(
                f"sweep overhead: {m['runs']} paper CTC 10-s runs on the {plant} plant, "
                f"{workers} local workers", "sweep wall <= 1.2 x runs' own time / workers",
                f"run_sweep {m['call']:.2f} s; command {m['cmd']:.2f} s",
                f"run_sweep {m['call_range'][0]:.2f}-{m['call_range'][1]:.2f} s, command "
                f"{m['cmd_range'][0]:.2f}-{m['cmd_range'][1]:.2f} s",
                f"runs alone on {workers} processes {m['alone']:.2f} s",
                f"{m['ratio_call']:.2f}x (command {m['ratio_cmd']:.2f}x)",
                m["ratio_call"] <= 1.2,
                f"{repeats} repeats, alternating; runs.jsonl metrics identical to a 1-worker "
                f"sweep: {'yes' if m['same_metrics'] else 'NO'}; compile in the sweep "
                f"{m['compile']:.2f} s"))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--mujoco-runs", type=int, default=40)
    ap.add_argument("--plants", default="rigid-rod,mujoco")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for plant in a.plants.split(","):
            n = a.runs if plant == "rigid-rod" else a.mujoco_runs
            m = measure(plant, n, a.workers, a.repeats, Path(tmp))
            print(f"{plant}: {m['runs']} runs on {a.workers} workers, {a.repeats} repeats "
                  f"(medians): runs alone {m['alone']:.2f} s "
                  f"({m['alone_range'][0]:.2f}-{m['alone_range'][1]:.2f}); run_sweep "
                  f"{m['call']:.2f} s ({m['call_range'][0]:.2f}-{m['call_range'][1]:.2f}); "
                  f"command {m['cmd']:.2f} s ({m['cmd_range'][0]:.2f}-{m['cmd_range'][1]:.2f}); "
                  f"ratio run_sweep/alone {m['ratio_call']:.2f}, command/alone "
                  f"{m['ratio_cmd']:.2f}; compile {m['compile']:.2f} s; same metrics "
                  f"{m['same_metrics']}", flush=True)


if __name__ == "__main__":
    main()
