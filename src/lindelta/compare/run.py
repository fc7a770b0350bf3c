"""``lindelta compare``: every controller on every scenario, on the same
plant, with the same metrics; resumable, on local worker processes."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from .. import plugins
from ..errors import Interrupted, LindeltaError, OutputError
from ..io import MARKER, OutputDir, atomic_write_json
from .metrics import compare_metrics
from .spec import CompareSpec, load_compare

#: what a comparison writes (besides the figures of its scenarios)
OUTPUTS = ("compare.json", "runs.jsonl", "metrics.csv", "ranking.md", "overview.png")


def build_run(exp, f_ext, source="compare"):
    """(plant, controller, trajectory, simulate kwargs) of one pair; ``exp``
    an Experiment, or a config dict (validated here)."""
    from ..config import Experiment, build

    if isinstance(exp, dict):
        exp = Experiment.from_dict(exp, source=source)
    plant, ctrl, traj, kw = build(exp)
    if f_ext is not None:  # on the rails, unknown to the controller, on any plant
        kw["external_force"] = np.asarray(f_ext, dtype=float)
    return plant, ctrl, traj, kw


def evaluate(job) -> dict:
    """Worker: simulate one pair; its metrics and a thinned error trace."""
    from ..simulation import simulate

    run_id, config, f_ext, window, settle_tol, every = job
    plant, ctrl, traj, kw = build_run(config, f_ext, source=run_id)
    t0 = time.perf_counter()
    res = simulate(plant, ctrl, traj, on_failure="return", **kw)
    wall = time.perf_counter() - t0
    m = compare_metrics(res, window, settle_tol)
    en = np.linalg.norm(res.p_ref - res.p, axis=1)
    sl = slice(None, None, max(1, int(every)))
    return {"complete": bool(res.complete), "message": res.message, "wall_s": wall,
            "metrics": {k: (None if not math.isfinite(v) else v) for k, v in m.items()},
            "trace_t": res.t[sl].round(9).tolist(),
            "trace_e": [float(f"{x:.6g}") for x in en[sl]]}


def _prepare(spec: CompareSpec, out_dir, force: bool):
    """A new output directory, or the same comparison's to resume."""
    p = Path(out_dir)
    cj = p / "compare.json"
    if cj.exists() and (p / MARKER).exists() and "compare.json" in (p / MARKER).read_text():
        try:
            old = json.loads(cj.read_text())
        except (OSError, ValueError):
            old = {}
        if old.get("hash") == spec.hash and not force:
            return OutputDir(p, force=True), True
        if not force:
            raise OutputError(f"output directory {str(p)!r} holds a different comparison (from "
                              f"{old.get('source', '?')!r}); choose another directory, or pass "
                              f"--force to start this one over there")
        out = OutputDir(p, force=True)
        for name in list(out.written):
            if name in OUTPUTS or name.startswith("traces_"):
                (p / name).unlink(missing_ok=True)
        return out, False
    return OutputDir(p, force=force), False


def read_journal(path) -> dict:
    """id -> record of a JSON-lines journal (a torn last line is ignored)."""
    out = {}
    p = Path(path)
    if not p.exists():
        return out
    for line in p.read_text().splitlines():
        try:
            rec = json.loads(line)
        except ValueError:
            continue
        if isinstance(rec, dict) and "id" in rec:
            out[rec["id"]] = rec
    return out


def _job_id(job) -> str:
    return job[0]


def warm_worker() -> None:
    """Initializer of each worker: import what a run needs (a forked worker
    has it already, and the code the parent warmed up)."""
    from .. import config  # noqa: F401


def warm_runs(runs) -> None:
    """Compile (or load from numba's cache), before any worker starts, the code
    of these runs: one run of a few control periods for each distinct
    (controller type, plant type) among them, with its own objects."""
    from ..simulation import warm_up

    seen = set()
    for r in runs:
        try:
            plant, ctrl, traj, kw = build_run(r.experiment or r.config, r.f_ext, source=r.id)
        except LindeltaError:  # the run itself will say why
            continue
        key = (type(plant), type(ctrl))
        if key not in seen:
            seen.add(key)
            warm_up(plant, ctrl, traj, **kw)


def run_compare(path, out_dir, workers=None, force=False, progress=True,
                scheduler=None) -> dict:
    """Run a comparison file; returns {"records": ..., "n_resumed", "wall_s", ...}.

    The runs go to the sweep executors (:mod:`lindelta.sweep.executors`):
    local worker processes, this process (``workers=0``) or a Dask cluster
    (``scheduler``)."""
    from ..sweep.executors import make_executor, run_journaled
    from .report import write_reports

    from .._jit import compile_seconds

    spec = load_compare(path)                      # every pair checked first
    t0, c0 = time.perf_counter(), compile_seconds()
    warm_runs(spec.runs)                           # compile once, before any worker
    compile_s = compile_seconds() - c0             # numba's share of wall_s (0 when cached)
    with make_executor(workers, scheduler=scheduler, initializer=warm_worker) as ex:
        out, resumed = _prepare(spec, out_dir, force)
        out.start()
        atomic_write_json(out.file("compare.json"),
                          {"format": 1, "source": spec.source, "hash": spec.hash,
                           "description": spec.description, "options": spec.options,
                           "plant": spec.plant_type, "controllers": list(spec.controllers),
                           "scenarios": {k: v.get("description", "")
                                         for k, v in spec.scenarios.items()},
                           "plugins": plugins.record(), "compile_s": compile_s})
        journal = out.file("runs.jsonl")
        n_done = len(read_journal(journal)) if resumed else 0
        if not resumed:
            journal.write_text("")
        o = spec.options
        jobs = [(r.id, r.experiment, r.f_ext, o["window"], o["settle_tol"], o["trace_every"])
                for r in spec.runs]
        try:
            for _ in run_journaled(evaluate, jobs, journal, ex, key=_job_id, desc="compare",
                                   progress=progress, total=len(jobs), initial=n_done):
                pass
        except KeyboardInterrupt:
            raise Interrupted.runs_saved(len(read_journal(journal)), len(jobs),
                                         out.path) from None
    recs = read_journal(journal)
    records = [recs[r.id] for r in spec.runs]
    write_reports(spec, records, out)
    out.finish()
    return {"records": records, "n_runs": len(spec.runs), "n_resumed": n_done,
            "wall_s": time.perf_counter() - t0, "compile_s": compile_s, "spec": spec}


# --------------------------------------------------------------------------- #
# the command line
def run(args) -> int:
    res = run_compare(args.config, args.out, workers=args.workers, force=args.force,
                      scheduler=args.scheduler)
    spec = res["spec"]
    n_bad = sum(1 for r in res["records"] if not r["complete"])
    print(f"{res['n_runs']} runs ({len(spec.controllers)} controllers x {len(spec.scenarios)} "
          f"scenarios; {res['n_resumed']} already done), {n_bad} stopped early; "
          f"{res['wall_s']:.1f} s; results in {args.out}")
    from .report import markdown
    print(markdown(spec, res["records"], spec.options["metrics"][0]))
    # a controller that loses the robot in a scenario is a result of the
    # comparison (ranked last there, "stopped" in the tables), not a failure of
    # the command: every pair ran, as a sweep counts its failed runs and exits 0
    return 0
