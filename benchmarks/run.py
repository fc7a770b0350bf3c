"""lindelta's benchmark suite (issue 4): one command, results in BENCHMARKS.md.

    python benchmarks/run.py            # all targets, writes BENCHMARKS.md (about 25 min)
    python benchmarks/run.py --only control,run10s --out /tmp/B.md

Sections: the core loop and sweeps (issue 4), the plug-in design against the
commit before it (issue 8: side by side in a git worktree), controllers
(issue 9), identification (10), planning (11), calibration (12) and the
command line's start-up (``--help`` of every command, side by side with 52e2b0e)
and the start-up of calibrate and identify beyond their work (commands.py).

Every number is a median over repeated measurements taken in this process;
every ratio compares two things measured side by side, interleaved, in the
same run (the machines are shared and noisy). Nothing here is a unit test.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

import lindelta as ld  # noqa: E402
from numpy_baseline import NumpyCTC, NumpyPID  # noqa: E402


# --------------------------------------------------------------------------- #
def machine() -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numba

    try:
        import mujoco

        mj = mujoco.__version__
    except ImportError:  # pragma: no cover
        mj = "not installed"
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, "numba": numba.__version__, "mujoco": mj,
            "lindelta": ld.__version__, "os": platform.platform()}


def pct(xs, q):
    return float(np.percentile(np.asarray(xs), q))


def row(target, goal, measured, spread, baseline="", ratio="", met=None, note=""):
    return {"target": target, "goal": goal, "measured": measured, "spread": spread,
            "baseline": baseline, "ratio": ratio,
            "met": "yes" if met else ("no" if met is not None else "n/a"), "note": note}


# --------------------------------------------------------------------------- #
_CONTROL_NOTES = {
    "CTC": "the issue expected 20-50x; the compiled law alone, called with ready arrays, takes "
           "{law:.2f} us of the {call:.2f} us: the rest is Python-side dispatch and argument "
           "handling",
    "PID": "PID is three 3x3 products: numpy is already fast, the call is dispatch-bound (the "
           "compiled law alone: {law:.2f} us)",
}


def _law_alone_us(ctrl, q, qd, ref, calls, rounds) -> float:
    """Median (us) of the compiled law of ``ctrl`` called with ready arrays."""
    law, params, state, f = type(ctrl).law, ctrl.params, ctrl.state, np.empty(3)
    qr, qdr, qddr = (np.ascontiguousarray(x, dtype=float) for x in ref)
    pc = time.perf_counter_ns
    meds = []
    for _ in range(rounds):
        ctrl.reset()
        ts = np.empty(calls)
        for k in range(calls):
            t0 = pc()
            law(k * 1e-3, q, qd, qr, qdr, qddr, params, state, f)
            ts[k] = pc() - t0
        meds.append(float(np.median(ts)) / 1e3)
    return statistics.median(meds)


def bench_control(rounds=7, calls=20000):
    """Target 1: one control update from Python, compiled vs plain numpy."""
    robot = ld.RobotParams.paper()
    rng = np.random.default_rng(1)
    p = np.array([0.01, 0.02, 0.45])
    q = ld.kinematics.inverse(robot, p)
    qd = rng.normal(0, 0.05, 3)
    ref = ld.JointReference(q + 1e-3, qd + 1e-3, rng.normal(0, 0.5, 3))
    out = []
    pairs = {
        "CTC": (ld.ComputedTorque(ld.MassSplitModel(robot, 0.5), 1500, 200),
                NumpyCTC(robot, 0.5, 1500, 200)),
        "PID": (ld.PID(2500, 200, 350), NumpyPID(2500, 200, 350)),
    }
    for name, (fast, slow) in pairs.items():
        f1 = fast(0.0, q, qd, ref)
        f2 = slow(0.0, q, qd, ref)
        if name == "CTC" and not np.allclose(f1, f2, rtol=1e-10, atol=1e-10):
            raise AssertionError(f"numpy baseline disagrees with lindelta: {f1} vs {f2}")
        fast_all, slow_all, fast_med, slow_med = [], [], [], []
        for r in range(rounds):
            for ctrl, sink, meds, n in ((fast, fast_all, fast_med, calls),
                                        (slow, slow_all, slow_med, calls // 10)):
                ctrl.reset() if hasattr(ctrl, "reset") else None
                ts = np.empty(n)
                pc = time.perf_counter_ns
                for k in range(n):
                    t0 = pc()
                    ctrl(k * 1e-3, q, qd, ref)
                    ts[k] = pc() - t0
                ts /= 1e3
                sink.append(ts)
                meds.append(float(np.median(ts)))
        fa = np.concatenate(fast_all)
        sa = np.concatenate(slow_all)
        med_f = statistics.median(fast_med)
        med_s = statistics.median(slow_med)
        p99 = pct(fa, 99)
        out.append(row(f"1. {name} control update (Python call)", "median <= 5 us, p99 <= 20 us",
                       f"median {med_f:.2f} us, p99 {p99:.2f} us",
                       f"round medians {min(fast_med):.2f}-{max(fast_med):.2f} us",
                       f"numpy {med_s:.1f} us (p99 {pct(sa, 99):.1f})", f"{med_s / med_f:.1f}x",
                       med_f <= 5 and p99 <= 20,
                       _CONTROL_NOTES[name].format(law=_law_alone_us(fast, q, qd, ref, calls // 4,
                                                                      rounds), call=med_f)))
    return out


def bench_run10s(repeats=7):
    """Target 2: the paper's 10-s experiment on the rigid-rod plant."""
    robot = ld.RobotParams.paper()
    traj = ld.Helix.paper()
    out = []
    for name, make in (("CTC", lambda: ld.ComputedTorque(ld.MassSplitModel(robot), 1500, 200)),
                       ("PID", lambda: ld.PID(2500, 200, 350))):
        plant = ld.RigidRodPlant(robot)
        ctrl = make()
        ld.simulate(plant, ctrl, traj, 1.0)  # warm-up (compile / cache load)
        ld.simulate(plant, ctrl, traj, 1.0, engine="python")
        comp, py = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            ld.simulate(plant, ctrl, traj, 10.0, engine="compiled")
            comp.append(time.perf_counter() - t0)
            if len(py) < 3:
                t0 = time.perf_counter()
                ld.simulate(plant, ctrl, traj, 10.0, engine="python")
                py.append(time.perf_counter() - t0)
        m = statistics.median(comp)
        out.append(row(f"2. 10-s paper run, rigid-rod plant, {name}", "<= 0.2 s per run",
                       f"{m * 1e3:.0f} ms", f"{min(comp) * 1e3:.0f}-{max(comp) * 1e3:.0f} ms",
                       f"Python loop {statistics.median(py) * 1e3:.0f} ms",
                       f"{statistics.median(py) / m:.1f}x", m <= 0.2,
                       "10,000 control ticks, 40,000 RK4 stages"))
    return out


def bench_mujoco(rounds=5, sim_seconds=2.0):
    """Target 3: closed loop on the MuJoCo plant vs a bare mj_step loop."""
    import mujoco

    from lindelta.plants.mujoco import MujocoPlant

    robot = ld.RobotParams.paper()
    traj = ld.Helix.paper()
    plant = MujocoPlant(robot)
    m, d = plant.model, plant.data
    n = int(round(sim_seconds / plant.physics_dt))
    ctrl = ld.ComputedTorque(ld.MassSplitModel(robot), 1500, 200)
    ld.simulate(plant, ctrl, traj, 0.2)  # warm-up
    q0 = ld.kinematics.inverse(robot, [0.0, 0.0, robot.z_min])
    bare, cloop, loop, pyloop = [], [], [], []
    for r in range(rounds):
        plant.reset(q0, np.zeros(3))
        d.ctrl[:] = plant_model_gravity(robot)
        t0 = time.perf_counter()
        for _ in range(n):
            mujoco.mj_step(m, d)
        bare.append(n / (time.perf_counter() - t0))
        plant.reset(q0, np.zeros(3))
        d.ctrl[:] = plant_model_gravity(robot)
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, n)
        cloop.append(n / (time.perf_counter() - t0))
        t0 = time.perf_counter()
        ld.simulate(plant, ctrl, traj, sim_seconds)
        loop.append(n / (time.perf_counter() - t0))
        if r < 2:
            t0 = time.perf_counter()
            ld.simulate(plant, ctrl, traj, sim_seconds, engine="python")
            pyloop.append(n / (time.perf_counter() - t0))
    b = statistics.median(bare)
    bc = statistics.median(cloop)
    c = statistics.median(loop)
    ratios = [x / y for x, y in zip(loop, bare)]
    return [row("3. MuJoCo closed loop (CTC, 1 kHz, RK4 1 ms) vs bare mj_step",
                ">= 80 % of bare steps/s", f"{c:,.0f} steps/s",
                f"ratio per round {min(ratios):.0%}-{max(ratios):.0%}",
                f"Python loop of mj_step {b:,.0f} steps/s; mj_step(m, d, nstep) in C "
                f"{bc:,.0f} steps/s", f"{c / b:.0%} (vs C loop {c / bc:.0%})", c / b >= 0.8,
                "whole simulate() call incl. reference, checks, logging, diagnostics each tick; "
                f"the Python engine of the same loop: {statistics.median(pyloop):,.0f} steps/s")]


def plant_model_gravity(robot):
    q = ld.kinematics.inverse(robot, [0.0, 0.0, robot.z_min])
    return ld.RigidRodModel(robot).gravity(q)


def _lindelta_cmd():
    exe = Path(sys.executable).with_name("lindelta")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "lindelta"]


def bench_reproduce(repeats=3):
    """Target 4: `lindelta reproduce` end to end, warm caches; cold compile separately."""
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        cmd = _lindelta_cmd() + ["reproduce", "--out", f"{tmp}/r", "--force"]
        env = dict(os.environ)
        cold_env = dict(env, NUMBA_CACHE_DIR=f"{tmp}/numba-cold")
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, env=cold_env)
        cold = time.perf_counter() - t0
        subprocess.run(cmd, check=True, capture_output=True, env=env)  # warm the real cache
        warm = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True, env=env)
            warm.append(time.perf_counter() - t0)
        res = json.loads(Path(f"{tmp}/r/results.json").read_text())
    m = statistics.median(warm)
    out.append(row(f"4. `lindelta reproduce` end to end (plant {res.get('plant')}), warm",
                   "<= 10 s wall", f"{m:.2f} s", f"{min(warm):.2f}-{max(warm):.2f} s",
                   f"cold (empty numba cache) {cold:.1f} s",
                   f"compile adds {cold - m:.1f} s", m <= 10,
                   "both runs, 4 figures, CSVs, JSON; process start and imports included"))
    return out


def _sweep_subprocess(spec_path, out_dir, workers):
    code = (
        "import json, resource, time, sys\n"
        "from lindelta.sweep import run_sweep\n"
        "t0 = time.perf_counter()\n"
        f"run_sweep({str(spec_path)!r}, {str(out_dir)!r}, workers={workers}, force=True, "
        "progress=False)\n"
        "wall = time.perf_counter() - t0\n"
        "print(json.dumps({'wall': wall, 'maxrss_kb': "
        "resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))\n")
    r = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


def _sized_sweep(tmp, n_kp, n_kv):
    """A copy of examples/sweep_gains.toml (and its base file) with an
    n_kp x n_kv grid: the ``num`` of its two grid keys replaced."""
    import re
    import tomllib

    src = ROOT / "examples" / "sweep_gains.toml"
    spec = tomllib.loads(src.read_text())
    keys = list(spec["sweep"]["grid"])
    counts = dict(zip(keys, (n_kp, n_kv)))
    out, in_grid = [], False
    for line in src.read_text().splitlines():
        s = line.strip()
        if s.startswith("["):
            in_grid = s.startswith("[sweep.grid]")
        if in_grid:
            for k, n in counts.items():
                if s.startswith(f'"{k}"'):
                    line = re.sub(r"num\s*=\s*\d+", f"num = {n}", line)
        out.append(line)
    path = Path(tmp) / f"sweep_{n_kp}x{n_kv}.toml"
    base = spec.get("base")
    if isinstance(base, str):
        shutil.copy(src.parent / base, Path(tmp) / base)
    path.write_text("\n".join(out) + "\n")
    return path


def bench_sweep(workers=2, repeats=3):
    """Targets 5 and 6b: 1,000-run sweep on 2 workers (each repeat a fresh
    process and output directory); parent memory 100 vs 1,000 runs."""
    with tempfile.TemporaryDirectory() as tmp:
        small = _sized_sweep(tmp, 10, 10)
        big = _sized_sweep(tmp, 40, 25)
        _sweep_subprocess(small, f"{tmp}/warm", workers)  # warm caches
        s = _sweep_subprocess(small, f"{tmp}/s100", workers)
        bigs = []
        for r in range(repeats):
            bigs.append(_sweep_subprocess(big, f"{tmp}/s1000-{r}", workers))
            lines = sum(1 for _ in open(f"{tmp}/s1000-{r}/runs.jsonl"))
            assert lines == 1000, lines
    walls = [b["wall"] for b in bigs]
    m = statistics.median(walls)
    rss_big = statistics.median([b["maxrss_kb"] for b in bigs])
    return [
        row("5. sweep of 1,000 rigid-rod paper runs (Kp x Kv grid)", "<= 60 s on 2 cores",
            f"{m:.1f} s", f"{min(walls):.1f}-{max(walls):.1f} s over {repeats} sweeps",
            f"{workers} local workers", f"{m:.1f} s / 1000 = {m:.0f} ms wall per run",
            m <= 60, "progress bar off; runs.jsonl, summary.csv/.md and heat map written"),
        row("6b. sweep parent peak RSS, 100 vs 1,000 runs", "does not grow with runs",
            f"{s['maxrss_kb'] / 1024:.0f} MB vs {rss_big / 1024:.0f} MB", "",
            "100 runs", f"{rss_big / s['maxrss_kb']:.2f}x",
            rss_big <= 1.15 * s["maxrss_kb"], "results stream to runs.jsonl"),
    ]


def bench_memory():
    """Target 6a: peak memory a 10-s, 1 kHz logged run adds."""
    robot = ld.RobotParams.paper()
    traj = ld.Helix.paper()
    out = []
    for pname in ("rigid-rod", "mujoco"):
        try:
            plant = ld.plants.make_plant(pname, robot)
        except ImportError:
            continue
        ctrl = ld.ComputedTorque(ld.MassSplitModel(robot), 1500, 200)
        ld.simulate(plant, ctrl, traj, 0.5)
        peaks = []
        for _ in range(3):
            tracemalloc.start()
            ld.simulate(plant, ctrl, traj, 10.0)
            peaks.append(tracemalloc.get_traced_memory()[1] / 2 ** 20)
            tracemalloc.stop()
        mpk = statistics.median(peaks)
        out.append(row(f"6a. peak memory of one 10-s run logged at 1 kHz ({pname})",
                       "<= 50 MB added", f"{mpk:.1f} MB", f"{min(peaks):.1f}-{max(peaks):.1f} MB",
                       "", "", mpk <= 50, "tracemalloc peak during simulate()"))
    return out


def bench_user_law(repeats=9):
    """Issue 8: a user's compiled controller, defined outside lindelta
    (benchmarks/user_pd.py: the PID law without anti-windup), against the
    built-in PID in the compiled loop: 10-s rigid-rod runs, alternating."""
    from user_pd import UserPID

    robot, traj = ld.RobotParams.paper(), ld.Helix.paper()
    plant = ld.RigidRodPlant(robot)
    ctrls = {"user": UserPID(2500.0, 200.0, 350.0), "builtin": ld.PID(2500.0, 200.0, 350.0)}
    for c in ctrls.values():
        ld.simulate(plant, c, traj, 1.0)
    ts = {k: [] for k in ctrls}
    out = {}
    for r in range(repeats):
        for k in (list(ctrls) if r % 2 == 0 else list(ctrls)[::-1]):
            t0 = time.perf_counter()
            out[k] = ld.simulate(plant, ctrls[k], traj, 10.0)
            ts[k].append(time.perf_counter() - t0)
    mu, mb = statistics.median(ts["user"]), statistics.median(ts["builtin"])
    same = float(np.abs(out["user"].q - out["builtin"].q).max())
    return [row("user-defined compiled controller vs the built-in PID, 10-s rigid-rod run",
                ">= 90 % of the built-in's speed", f"{mu * 1e3:.0f} ms",
                f"{min(ts['user']) * 1e3:.0f}-{max(ts['user']) * 1e3:.0f} ms",
                f"built-in PID {mb * 1e3:.0f} ms", f"{100 * mb / mu:.0f} % of its speed",
                mb / mu >= 0.9, f"alternating, {repeats} each; largest q difference {same:.1g} m "
                                 f"(the built-in has anti-windup, inactive here)")]


from planning import bench_planning  # noqa: E402  (issue 11: workspace, timing, cycle)
from identification import bench_identification  # noqa: E402  (issue 10)
from calibration import bench_calibration  # noqa: E402  (issue 12)
from figures import bench_figures  # noqa: E402  (issue 8)
from against_commit import bench_side_by_side  # noqa: E402  (issue 8)
from controllers import bench_controllers  # noqa: E402  (issue 9: laws, 10-s runs, compare)
from startup import bench_startup  # noqa: E402  (the command line's start-up)
from commands import bench_commands  # noqa: E402  (start-up of calibrate and identify)
from sweep_overhead import bench_sweep_overhead  # noqa: E402  (a sweep against its runs alone)

#: name -> (section of BENCHMARKS.md, function returning rows)
BENCHES = {
    "control": ("Core: control updates, runs, sweeps, memory (issue 4)", bench_control),
    "run10s": ("Core: control updates, runs, sweeps, memory (issue 4)", bench_run10s),
    "mujoco": ("Core: control updates, runs, sweeps, memory (issue 4)", bench_mujoco),
    "reproduce": ("Core: control updates, runs, sweeps, memory (issue 4)", bench_reproduce),
    "sweep": ("Core: control updates, runs, sweeps, memory (issue 4)", bench_sweep),
    "memory": ("Core: control updates, runs, sweeps, memory (issue 4)", bench_memory),
    "sweep_overhead": ("Sweeps: wall time against the runs alone", bench_sweep_overhead),
    "user_law": ("The plug-in design (issue 8)", bench_user_law),
    "figures": ("The plug-in design (issue 8)", bench_figures),
    "side_by_side": ("The plug-in design (issue 8)", bench_side_by_side),
    "controllers": ("Controllers beyond the paper (issue 9)", bench_controllers),
    "identification": ("Identification and adaptive control (issue 10)", bench_identification),
    "planning": ("Workspace, time-optimal motion, cycle (issue 11)", bench_planning),
    "calibration": ("Geometric calibration (issue 12)", bench_calibration),
    "startup": ("Start-up of the command line", bench_startup),
    "commands": ("Start-up of short commands, side by side with 52e2b0e", bench_commands),
}


def _section_order():
    seen = []
    for title, _ in BENCHES.values():
        if title not in seen:
            seen.append(title)
    return seen


def _old_sections(path) -> dict:
    """title -> text (without its heading) of the sections of an earlier file."""
    try:
        text = Path(path).read_text()
    except OSError:
        return {}
    out = {}
    for chunk in text.split("\n## ")[1:]:
        title, _, body = chunk.partition("\n")
        out[title.strip()] = body.strip("\n")
    return out


def write_md(sections, info, path, elapsed, keep=None):
    """``sections``: {title: (when, rows)}; ``keep``: {title: text} of an
    earlier file for the sections not measured now."""
    now = _dt.datetime.now().astimezone()
    lines = [
        "# lindelta benchmarks",
        "",
        f"Written by `python benchmarks/run.py` (or `make bench`); last run on "
        f"{now:%Y-%m-%d %H:%M %Z}, {elapsed:.0f} s. Each section says when it was measured "
        f"and the machine's load average (1 min) before and after.",
        "",
        "Machine: " + ", ".join(f"{k} {v}" for k, v in info.items()) + ".",
        "",
        "Medians over repeated runs; every ratio compares two measurements taken side by side "
        "in the same run. The machine is shared, so absolute numbers move by 10-30 % between "
        "runs; the ratios move less.",
    ]
    for title in _section_order():
        if title in sections:
            when, rows = sections[title]
            lines += ["", f"## {title}", "", when, "",
                      "| target | goal | measured (median) | spread | baseline | ratio | met | "
                      "note |", "|---|---|---|---|---|---|---|---|"]
            for r in rows:
                lines.append("| " + " | ".join(str(r[k]).replace("|", "/") for k in
                                                ("target", "goal", "measured", "spread",
                                                 "baseline", "ratio", "met", "note")) + " |")
        elif keep and title in keep:
            lines += ["", f"## {title}", "", keep[title]]
    Path(path).write_text("\n".join(lines) + "\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--only", default=",".join(BENCHES), help="comma-separated: " + ",".join(BENCHES))
    ap.add_argument("--out", default=str(ROOT / "BENCHMARKS.md"))
    ap.add_argument("--update", action="store_true",
                    help="keep the sections of --out that this run does not measure")
    args = ap.parse_args(argv)
    names = [n.strip() for n in args.only.split(",") if n.strip()]
    bad = [n for n in names if n not in BENCHES]
    if bad:
        ap.error(f"unknown benchmark {bad[0]!r}; choose from {', '.join(BENCHES)}")
    keep = _old_sections(args.out) if args.update else None
    sections = {}
    t0 = time.perf_counter()
    for n in names:
        print(f"[bench] {n} ...", file=sys.stderr, flush=True)
        t1 = time.perf_counter()
        title, fn = BENCHES[n]
        load0 = os.getloadavg()[0]
        start = _dt.datetime.now().astimezone()
        got = fn()
        for r in got:
            print(f"  {r['target']}: {r['measured']} (baseline {r['baseline']}, ratio {r['ratio']}, "
                  f"met {r['met']})", file=sys.stderr)
        took = time.perf_counter() - t1
        print(f"  ({took:.0f} s)", file=sys.stderr)
        when = (f"`{n}`: measured {start:%Y-%m-%d %H:%M %Z}, {took:.0f} s, load average "
                f"{load0:.1f} before, {os.getloadavg()[0]:.1f} after.")
        old_when, rows = sections.get(title, ("", []))
        sections[title] = ((old_when + " " + when).strip(), rows + got)
    write_md(sections, machine(), args.out, time.perf_counter() - t0, keep)
    print(f"wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
