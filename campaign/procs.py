"""The subprocess families: interrupted sweeps, Ctrl-C on a run, two
concurrent runs into one directory, Dask failures. Every subprocess has a
timeout; a timeout is a hang."""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from common import (lost_user_files, outcome, plant_user_files, read_csv, strict_json,
                    toml_dumps, verify_complete)

PY = sys.executable
# the console script a user runs (its entry point catches a Ctrl-C that comes
# while lindelta is still importing); `python -m lindelta` imports the
# package before any lindelta code can catch one
_SCRIPT = Path(PY).with_name("lindelta")
LINDELTA = [str(_SCRIPT)] if _SCRIPT.is_file() else [PY, "-m", "lindelta"]
ENV = dict(os.environ, PYTHONUNBUFFERED="1")
TIMEOUT = 180.0


def _default_sigint():
    # a campaign started in the background of a non-interactive shell inherits
    # SIGINT ignored; a terminal's lindelta has Python's handler
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(argv, **kw):
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env=ENV, preexec_fn=_default_sigint, **kw)


def _finish(p, timeout=TIMEOUT):
    """(returncode, stdout, stderr, hung): on a timeout the process group is
    killed and hung is True."""
    try:
        so, se = p.communicate(timeout=timeout)
        return p.returncode, so, se, False
    except subprocess.TimeoutExpired:
        _kill_group(p.pid)
        so, se = p.communicate()
        return p.returncode, so, se, True


def _kill_group(pgid):
    try:
        os.killpg(pgid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def _group_alive(pgid) -> bool:
    try:
        os.killpg(pgid, 0)
        return True
    except ProcessLookupError:
        return False
    except PermissionError:
        return True


def _one_line_error(se: str) -> bool:
    lines = [ln.strip() for ln in se.replace("\r", "\n").splitlines()
             if ln.strip() and not ("|" in ln and ("run/s" in ln or "s/run" in ln
                                                   or "?run" in ln))]
    errs = [ln for ln in lines if ln.startswith("lindelta") and (": error:" in ln
                                                                 or "interrupted" in ln)]
    return len(errs) >= 1 and len(lines) == len(errs)


# --------------------------------------------------------------------------- #
# interrupted sweeps
SWEEP = {"name": "campaign-interrupt",
         "base": {"plant": {"type": "rigid-rod"},
                  "controller": {"type": "ctc", "kp": 1500.0, "kv": 200.0},
                  "simulation": {"duration": 4.0}},
         # one axis: no heat map to draw, so an invocation costs little beyond its runs
         "sweep": {"mode": "grid", "grid": {"controller.kp": [
             600.0, 800.0, 1000.0, 1200.0, 1500.0, 1800.0, 2000.0, 2500.0, 3000.0, 4000.0,
             5000.0, 6000.0]}}}


def sweep_file(work: Path, batch_size=None) -> Path:
    d = json.loads(json.dumps(SWEEP))
    if batch_size:
        d["sweep"]["batch_size"] = batch_size
    p = work / (f"sweep_b{batch_size}.toml" if batch_size else "sweep.toml")
    p.write_text(toml_dumps(d))
    return p


def read_runs(out: Path) -> list:
    return [json.loads(x) for x in (out / "runs.jsonl").read_text().splitlines() if x.strip()]


def _metrics_by_id(runs):
    return {r["id"]: json.dumps(r["metrics"], sort_keys=True) for r in runs}


def reference_sweep(work: Path):
    """The uninterrupted sweep: id -> metrics (JSON text)."""
    out = work / "reference-sweep"
    p = _start(LINDELTA + ["sweep", str(sweep_file(work)), "--out", str(out), "--workers", "2"])
    rc, so, se, hung = _finish(p)
    if rc != 0:
        raise RuntimeError(f"the reference sweep failed (exit {rc}): {se[-2000:]}")
    return _metrics_by_id(read_runs(out))


def compare_runs(out: Path, ref: dict) -> str:
    runs = read_runs(out)
    ids = [r["id"] for r in runs]
    if len(ids) != len(set(ids)):
        return f"duplicate ids: {len(ids)} lines for {len(set(ids))} ids"
    if set(ids) != set(ref):
        return f"ids differ from the grid: {len(set(ids) ^ set(ref))} differ"
    got = _metrics_by_id(runs)
    diff = [i for i in ref if got[i] != ref[i]]
    if diff:
        a, b = json.loads(got[diff[0]]), json.loads(ref[diff[0]])
        keys = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
        shown = "; ".join(f"{k}: {a.get(k)!r:.80} vs {b.get(k)!r:.80}" for k in keys[:3])
        return (f"metrics differ from the uninterrupted sweep in {len(diff)} runs, e.g. "
                f"{diff[0]}: {shown}")
    return ""


def gen_interrupt(rng, n):
    """A third of the interrupts at a random time from the start (start-up
    included), the rest a random moment after a random number of runs is saved."""
    modes = ["int-group", "int-group", "int-parent", "kill-parent", "kill-group"]
    out = []
    for i in range(n):
        when = "time" if i % 3 == 0 else "runs"
        out.append({"i": i, "mode": modes[i % len(modes)], "when": when,
                    "after_s": round(rng.uniform(0.3, 5.0) if when == "time"
                                     else rng.uniform(0.0, 0.4), 2),
                    "after_runs": rng.randrange(0, 12) if when == "runs" else None,
                    "batch": rng.choice([None, None, 1, 2])})
    return out


def _saved_runs(path: Path) -> int:
    try:
        return path.read_bytes().count(b"\n")
    except OSError:
        return 0


def run_interrupt(spec, case_dir: Path, ctx):
    ref = ctx["sweep_ref"]
    sf = sweep_file(ctx["work"], spec["batch"])
    out = case_dir / "out"
    argv = LINDELTA + ["sweep", str(sf), "--out", str(out), "--workers", "2"]
    p = _start(argv)
    if spec["when"] == "runs":  # wait for the sweep to start and save k runs
        t0 = time.time()
        while p.poll() is None and time.time() - t0 < 120:
            if (out / "RUNNING").exists() and _saved_runs(out / "runs.jsonl") >= \
                    spec["after_runs"]:
                break
            time.sleep(0.01)
    time.sleep(spec["after_s"])
    when = (f"at {spec['after_s']} s" if spec["when"] == "time" else
            f"{spec['after_s']} s after {spec['after_runs']} runs were saved")
    sig = signal.SIGINT if spec["mode"].startswith("int") else signal.SIGKILL
    try:
        if spec["mode"].endswith("group"):
            os.killpg(p.pid, sig)
        else:
            os.kill(p.pid, sig)
    except ProcessLookupError:
        pass
    rc, so, se, hung = _finish(p, 120)
    if hung:
        return outcome("hang", f"the interrupted sweep did not exit ({spec['mode']})")
    # workers must die with their parent
    t0 = time.time()
    while _group_alive(p.pid) and time.time() - t0 < 10:
        time.sleep(0.1)
    if _group_alive(p.pid):
        _kill_group(p.pid)
        return outcome("wrong-outcome", f"worker processes outlived the sweep ({spec['mode']} "
                                        f"{when})")
    if "Traceback" in se:
        return outcome("traceback", f"traceback after {spec['mode']}", stderr=se[-3000:])
    if sig == signal.SIGINT and rc not in (0, 130):
        return outcome("wrong-outcome", f"exit {rc} after SIGINT", stderr=se[-1500:])
    if sig == signal.SIGINT and rc == 130 and not _one_line_error(se):
        return outcome("unclean", "more than the one interrupt line on stderr", stderr=se[-1500:])
    finished_first = rc == 0
    p2 = _start(argv)
    rc2, so2, se2, hung2 = _finish(p2)
    if hung2:
        return outcome("hang", "the resumed sweep did not finish")
    if rc2 != 0 or "Traceback" in se2:
        return outcome("traceback" if "Traceback" in se2 else "wrong-outcome",
                       f"{spec['mode']} {when} gave exit {rc}; the resume "
                       f"(the same command) gave exit {rc2}: {se2.strip()[-300:]}",
                       stderr=se[-1500:] + "\n---\n" + se2[-1500:])
    why = compare_runs(out, ref)
    if why:
        return outcome("wrong-outcome", why)
    n_before = so2.split(" already done")[0].rsplit("(", 1)[-1] if "already done" in so2 else "?"
    return outcome("resumed", f"{spec['mode']} {when} (exit {rc}); resumed with "
                              f"{n_before} runs already done" + (" (it had finished)"
                                                                 if finished_first else ""))


# --------------------------------------------------------------------------- #
# Ctrl-C on a long run, both plants
# a short physics step keeps the run busy for many seconds on any machine, with
# few samples to write: a 600-s run at 1 ms ends in about 2 s on a fast one,
# and its 124 MB CSV then takes 8 s, where the Ctrl-C fell
PHYSICS_DT = {"rigid-rod": 1e-5, "mujoco": 2e-4}


def _hold_config(case_dir: Path, plant: str, duration: float) -> Path:
    cfg = case_dir / "hold.toml"
    cfg.write_text('[trajectory]\ntype = "hold"\npoint = [0.0, 0.0, 0.5]\n'
                   '[controller]\ntype = "ctc"\nkp = 1500.0\nkv = 200.0\n'
                   f'[plant]\ntype = "{plant}"\nphysics_dt = {PHYSICS_DT[plant]}\n'
                   f'[simulation]\nduration = {duration}\nstart = [0.0, 0.0, 0.5]\n')
    return cfg


def gen_ctrlc(rng, n):
    return [{"i": i, "plant": ("rigid-rod", "mujoco")[i % 2],
             "after_s": round(rng.uniform(1.0, 4.0), 2)} for i in range(n)]


def run_ctrlc(spec, case_dir: Path, ctx):
    rng = random.Random(f"ctrlc-{spec['i']}")
    duration = 60.0
    cfg = _hold_config(case_dir, spec["plant"], duration)
    out = case_dir / "out"
    sums = plant_user_files(out, rng)
    p = _start(LINDELTA + ["simulate", str(cfg), "--out", str(out), "--force"])
    t0 = time.time()
    while not (out / "RUNNING").exists() and time.time() - t0 < 120 and p.poll() is None:
        time.sleep(0.02)
    time.sleep(spec["after_s"])
    os.killpg(p.pid, signal.SIGINT)  # a terminal's Ctrl-C: the whole process group
    rc, so, se, hung = _finish(p, 120)
    if hung:
        return outcome("hang", "no exit within 120 s after SIGINT")
    lost = lost_user_files(out, sums)
    if lost:
        return outcome("files-lost", "; ".join(lost))
    if "Traceback" in se or rc < 0:
        return outcome("traceback", f"exit {rc}", stderr=se[-3000:])
    probs = []
    if rc != 130:
        probs.append(f"exit {rc}, not 130")
    if rc == 130 and "interrupted before its results were all written: " in se:
        # the run had ended and the Ctrl-C fell on the writing: the directory
        # must say so (RUNNING), and the CLI must have said where
        if not (out / "RUNNING").exists() or str(out) not in se:
            return outcome("wrong-outcome", "interrupted while writing, but RUNNING is not "
                           "left or the message does not name the directory", stderr=se[-1000:])
        return outcome("clean", f"{spec['plant']}: SIGINT after {spec['after_s']} s, while "
                                f"the results were written; {se.strip()[:160]}")
    if "interrupted at t = " not in se:
        probs.append("no 'interrupted at t = ' on stderr")
    if (out / "RUNNING").exists():
        probs.append("RUNNING left")
    try:
        doc = strict_json(out / "results.json")
        if doc.get("complete") is not False:
            probs.append("results.json not marked incomplete")
        if not str(doc.get("message", "")).startswith("interrupted at t = "):
            probs.append(f"message {doc.get('message')!r}")
        header, data = read_csv(out / "timeseries.csv")
        t_int = float(doc["message"].split("t = ")[1].split()[0])
        if (len(data) < 2 and t_int > 0) or (len(data) and abs(data[-1, 0] - t_int) > 2e-3):
            probs.append(f"{len(data)} samples, last at {data[-1, 0] if len(data) else None} s, "
                         f"interrupted at {t_int} s")
    except (OSError, ValueError, KeyError, IndexError) as exc:
        probs.append(f"outputs: {type(exc).__name__}: {exc}")
    if probs:
        return outcome("wrong-outcome", "; ".join(probs), stderr=se[-1000:])
    return outcome("clean", f"{spec['plant']}: SIGINT after {spec['after_s']} s; "
                            f"{se.strip().splitlines()[-1][:160]}")


# --------------------------------------------------------------------------- #
# two concurrent simulate --force into one directory
def gen_concurrent(rng, n):
    return [{"i": i, "plant": ("mujoco", "rigid-rod")[i % 2], "delay_s":
             round(rng.uniform(0.0, 0.3), 3)} for i in range(n)]


CONCURRENT_DT = {"rigid-rod": 5e-5, "mujoco": 2e-4}


def _conc_config(case_dir: Path, plant: str, tag: str, duration: float, kp: float) -> Path:
    cfg = case_dir / f"{tag}.toml"
    step = f'physics_dt = {CONCURRENT_DT[plant]}\n'
    cfg.write_text(f'description = "run {tag}"\n'
                   '[trajectory]\ntype = "hold"\npoint = [0.0, 0.0, 0.5]\n'
                   '[controller]\ntype = "ctc"\n'
                   f'kp = {kp}\nkv = 200.0\n'
                   f'[plant]\ntype = "{plant}"\n{step}'
                   f'[simulation]\nduration = {duration}\nstart = [0.0, 0.0, 0.5]\n')
    return cfg


def run_concurrent(spec, case_dir: Path, ctx):
    rng = random.Random(f"conc-{spec['i']}")
    out = case_dir / "out"
    if ctx.get("reference") is not None and rng.random() < 0.5:
        shutil.copytree(ctx["reference"], out, dirs_exist_ok=True)
    sums = plant_user_files(out, rng)
    # runs long enough that the two overlap, on a fast machine too (where a
    # 3-s MuJoCo run at 1 ms took 0.12 s, a 60-s rigid-rod run 0.2 s, and the
    # two ran one after the other three times in a row): a few seconds each
    dur = (10.0, 8.0) if spec["plant"] == "mujoco" else (60.0, 50.0)
    a = _conc_config(case_dir, spec["plant"], "A", dur[0], 1500.0)
    b = _conc_config(case_dir, spec["plant"], "B", dur[1], 2000.0)
    sequential = 0
    for attempt in range(3):  # both exit 0: they did not overlap (start-up jitter); again
        pa = _start(LINDELTA + ["simulate", str(a), "--out", str(out), "--force"])
        time.sleep(spec["delay_s"])
        pb = _start(LINDELTA + ["simulate", str(b), "--out", str(out), "--force"])
        ra, sa_out, sa, ha = _finish(pa)
        rb, sb_out, sb, hb = _finish(pb)
        if ha or hb:
            return outcome("hang", "a concurrent run did not finish")
        if not (ra == 0 and rb == 0):
            break
        sequential += 1
    lost = lost_user_files(out, sums)
    if lost:
        return outcome("files-lost", "; ".join(lost))
    if "Traceback" in sa + sb:
        return outcome("traceback", "traceback in a concurrent run", stderr=(sa + sb)[-3000:])
    rcs = sorted([ra, rb])
    if rcs != [0, 2]:
        return outcome("wrong-outcome", f"exit statuses {ra} and {rb} (expected one 0, one 2)",
                       stderr=(sa + sb)[-1500:])
    (winner, w_pid, w_dur), (loser_err, l_other_pid) = (
        (("A", pa.pid, dur[0]), (sb, pa.pid)) if ra == 0 else (("B", pb.pid, dur[1]), (sa, pb.pid)))
    if f"in use by another lindelta run: pid {l_other_pid}" not in loser_err:
        return outcome("wrong-outcome", "the refusal does not name the holder's pid",
                       stderr=loser_err[-800:])
    if not _one_line_error(loser_err):
        return outcome("unclean", "refusal is not one line", stderr=loser_err[-800:])
    try:
        doc = strict_json(out / "results.json")
        viol = verify_complete(out, doc)
        run = next(iter(doc["runs"].values()))
        if abs(run["config"]["simulation"]["duration"] - w_dur) > 1e-12:
            viol.append(f"results.json from the other run ({run['config']['simulation']})")
        if doc.get("description", run["config"].get("description")) not in (f"run {winner}",):
            if run["config"].get("description") != f"run {winner}":
                viol.append("results.json's description is not the winner's")
        header, data = read_csv(out / "timeseries.csv")
        e = data[:, [header.index(f"p_ref_{c}_m") for c in "xyz"]] - \
            data[:, [header.index(f"p_{c}_m") for c in "xyz"]]
        rm = np.sqrt((e ** 2).mean(axis=0))
        want = [run["metrics"]["rmse_m"][c] for c in "xyz"]
        if not np.allclose(rm, want, rtol=1e-6, atol=1e-12):
            viol.append(f"timeseries.csv RMSE {rm.tolist()} != results.json {want}")
        if (out / "RUNNING").exists():
            viol.append("RUNNING left")
    except (OSError, ValueError, KeyError, StopIteration) as exc:
        viol = [f"outputs: {type(exc).__name__}: {exc}"]
    if viol:
        return outcome("wrong-outcome", "; ".join(viol))
    return outcome("one-refused", f"{winner} ran ({spec['plant']}), the other was refused "
                                  f"naming pid {l_other_pid}" + (
                                      f" ({sequential} earlier attempt(s) did not overlap)"
                                      if sequential else ""))


# --------------------------------------------------------------------------- #
# Dask: a scheduler with no workers, workers killed mid-sweep, the scheduler killed
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask(args):
    exe = Path(PY).with_name("dask")
    return subprocess.Popen([str(exe)] + args, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True, env=ENV)


def _wait_port(port, timeout=60):
    t0 = time.time()
    while time.time() - t0 < timeout:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return True
        time.sleep(0.2)
    return False


def dask_available() -> str:
    try:
        import dask.distributed  # noqa: F401
    except ImportError as exc:
        return f"dask.distributed is not installed ({exc})"
    if not Path(PY).with_name("dask").exists():
        return "the 'dask' command is not installed beside this python"
    return ""


def gen_dask(rng, n):
    kinds = ["no-workers", "kill-workers", "kill-scheduler", "kill-workers"]
    return [{"i": i, "kind": kinds[i % len(kinds)], "after_s": round(rng.uniform(3.0, 6.0), 2)}
            for i in range(n)]


def run_dask(spec, case_dir: Path, ctx):
    ref = ctx["sweep_ref"]
    sf = sweep_file(ctx["work"], 1)
    out = case_dir / "out"
    procs = []
    try:
        port = _free_port()
        addr = f"tcp://127.0.0.1:{port}"
        sched = _dask(["scheduler", "--host", "127.0.0.1", "--port", str(port),
                       "--dashboard-address", ":0", "--no-show"])
        procs.append(sched)
        if not _wait_port(port):
            return outcome("skipped", "the Dask scheduler did not start")
        argv = LINDELTA + ["sweep", str(sf), "--out", str(out), "--scheduler", addr,
                           "--worker-timeout", "5"]

        def worker():
            w = _dask(["worker", addr, "--nthreads", "1", "--no-nanny",
                       "--local-directory", str(case_dir / "dask-worker")])
            procs.append(w)
            return w

        if spec["kind"] == "no-workers":
            p = _start(argv)
            rc, so, se, hung = _finish(p, 120)
            if hung:
                return outcome("hang", "no message with no workers")
            first = f"exit {rc}: {se.strip().splitlines()[-1][:200] if se.strip() else ''}"
            if rc in (0,) or "Traceback" in se or not _one_line_error(se):
                return outcome("traceback" if "Traceback" in se else "wrong-outcome", first,
                               stderr=se[-2000:])
        else:
            w = worker()
            p = _start(argv)
            time.sleep(spec["after_s"])
            if spec["kind"] == "kill-workers":
                w.kill()
            else:
                sched.kill()
            rc, so, se, hung = _finish(p, 120)
            if hung:
                return outcome("hang", f"the sweep did not end after {spec['kind']}")
            first = f"exit {rc}: {se.strip().splitlines()[-1][:200] if se.strip() else ''}"
            if "Traceback" in se:
                return outcome("traceback", first, stderr=se[-3000:])
            if rc != 0 and not _one_line_error(se):
                return outcome("unclean", first, stderr=se[-2000:])
            if rc == 0:
                first += " (finished before the kill)"
            if spec["kind"] == "kill-scheduler":
                port = _free_port()
                addr = f"tcp://127.0.0.1:{port}"
                sched = _dask(["scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--dashboard-address", ":0", "--no-show"])
                procs.append(sched)
                _wait_port(port)
                argv = argv[:argv.index("--scheduler") + 1] + [addr] + \
                    argv[argv.index("--scheduler") + 2:]
        worker()
        p2 = _start(argv)
        rc2, so2, se2, hung2 = _finish(p2, 180)
        if hung2 or rc2 != 0:
            return outcome("hang" if hung2 else "wrong-outcome", f"resume: exit {rc2}",
                           stderr=se2[-2000:])
        why = compare_runs(out, ref)
        if why:
            return outcome("wrong-outcome", why)
        return outcome("resumed", f"{spec['kind']}: {first}; resumed correctly")
    finally:
        for pr in procs:
            if pr.poll() is None:
                pr.kill()
                try:
                    pr.wait(10)
                except subprocess.TimeoutExpired:
                    pass
        shutil.rmtree(case_dir / "dask-worker", ignore_errors=True)


FAMILIES = {
    "interrupted-sweeps": (gen_interrupt, run_interrupt, 47),
    "ctrl-c": (gen_ctrlc, run_ctrlc, 20),
    "concurrent": (gen_concurrent, run_concurrent, 40),
    "dask": (gen_dask, run_dask, 4),
}
