"""``lindelta tune``: minimise a metric over bounds on one controller's gains.

::

    description = "..."

    [tune]
    metric = "ise"            # any compare metric (lindelta.compare.metrics)
    seed = 1
    maxiter = 30              # generations of differential evolution
    popsize = 10              # population = popsize x number of gains
    log = true                # search log10 of the gains (they span decades)
    window = 0.0              # s, settling window of the error metrics
    settle_tol = 0.001        # m

    [tune.bounds]             # controller keys -> [low, high]
    kv = [2.0, 200.0]

    [base]                    # a whole experiment, its [controller] included
    [base.controller]
    type = "ctc"
    kp = 400.0
    kv = 40.0

    [scenario]                # optional: the same keys as a compare scenario
    payload = 0.5

The optimiser is scipy's ``differential_evolution`` (docs/controllers.md
says why): seeded, its population evaluated as one batch on the
executors (local worker processes or a Dask cluster), so that a run gives the
same gains for any number of workers. A candidate the controller refuses (e.g. ADRC with
omega_o below omega_c), a run that stops early or a metric without a value
scores a penalty (for the optimiser only: never reported as a value) and is
recorded with its reason. When no candidate has a value, ``run_tune`` writes
tune.json with ``"status": "failed"``, trials.csv and convergence.png, no
best.toml, and raises SimulationError (the CLI: exit 1). A best gain within
ON_BOUND of its search range from a bound is reported (``on_bound``).

Refused before anything runs: ``seed`` outside [0, 2**32 - 1], ``popsize``
< 1, a population above MAX_POPULATION, more than MAX_TRIALS trials or more
steps than compare.spec.MAX_STEPS, and a ``window`` not shorter than the run.
"""

from __future__ import annotations

import csv
import functools
import io
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from .. import plugins
from .._util import read_toml, show, suggest
from ..errors import ConfigError, LindeltaError, SimulationError
from ..io import OutputDir, atomic_savefig, atomic_write_json, atomic_write_text
from ..schema import Field, Invalid, Schema, any_table, boolean, optional, real, text
from .metrics import METRICS, compare_metrics
from .spec import (SCENARIO, STEPS_PER_S, _Tag, experiment_config, int_range,
                   run_steps, work_problem)

#: the score of a candidate that was refused, whose run stopped early or whose
#: metric is undefined (never reported as a value of the metric)
PENALTY = 1e30
#: Bounds of a tuning's work, checked before anything runs: the population of
#: a generation (scipy: max(5, popsize x gains), rounded up to a power of 2
#: with Sobol' initialisation, 2 gains or more), and the trials of the
#: whole search, (maxiter + 1) x population; the physics steps of all those
#: trials are bounded as a comparison's (compare.spec.MAX_STEPS).
MAX_POPULATION = 2_000
MAX_TRIALS = 100_000
#: the seed numpy's RandomState takes (scipy seeds the search with it)
MAX_SEED = 2 ** 32 - 1
#: a best gain within this fraction of its search range (log10 of the gain
#: when log = true) of a bound is reported as sitting on that bound
ON_BOUND = 0.01

TUNE = Schema(
    metric=Field(lambda v: _metric(v), "ise", "", "the metric to minimise"),
    seed=Field(int_range(0, MAX_SEED), 0, "", "seed of the optimiser"),
    maxiter=Field(int_range(0), 30, "", "generations of differential evolution"),
    popsize=Field(int_range(1), 10, "", "population size per gain"),
    log=Field(boolean(), True, "", "search the log10 of the gains"),
    tol=Field(real(positive=True), 1e-3, "", "relative convergence tolerance of the population"),
    window=Field(real(nonneg=True), 0.0, "s", "settling window of the error metrics"),
    settle_tol=Field(real(positive=True), 1e-3, "m", "band of the settling time"),
    bounds=Field(optional(any_table("controller key -> [low, high]")), None, "",
                 "[tune.bounds]: the gains searched, each between its bounds"),
).with_options(doc="the search: metric, optimiser settings, bounds")
#: the top level of a tuning file
TUNE_FILE = Schema(
    description=Field(text(), "", "", "free text describing the tuning"),
    tune=Field(any_table(), {}, "", "the search: the [tune] table"),
    base=Field(any_table("an experiment's tables"), {}, "",
               "the base experiment, its [controller] (the one tuned) included"),
    scenario=Field(any_table("a scenario table"), {}, "",
                   "optional: what changes from the base, as a compare scenario"),
).with_options(doc="a tuning file (lindelta tune)")


def _metric(v):
    if v not in METRICS:
        raise Invalid(f"must be a metric name{suggest(str(v), METRICS) or ';'} known: "
                      f"{', '.join(METRICS)}")
    return v


def bound_pair(log: bool):
    """A schema check: ``[low, high]`` of finite numbers, low < high (and
    low > 0 when the search is in log10)."""
    what = f"[low, high] with low < high{' and low > 0 (log = true)' if log else ''}"

    def check(v):
        ok = (isinstance(v, list) and len(v) == 2 and all(isinstance(x, (int, float))
                                                           and not isinstance(x, bool)
                                                           and math.isfinite(x) for x in v))
        if not ok or not v[0] < v[1] or (log and v[0] <= 0):
            raise Invalid(f"must be {what}, got {show(v)}")
        return [float(v[0]), float(v[1])]
    check.kind = what
    return check


def _err(src, where, msg):
    return ConfigError(f"{src}: {where}: {msg}", source=src, table=where, reason=msg)


def load_tune(path) -> dict:
    """Read and validate a tuning file; the base experiment is built at the
    centre of the bounds before anything runs."""
    from ..config import Experiment

    from ..config import SCHEMA, resolve_table

    p = Path(path)
    d = read_toml(p, "tune")
    plugins.load_document(d, p)
    src = str(p)
    top = resolve_table(TUNE_FILE, d, src, None)
    opts = resolve_table(TUNE, top["tune"], src, "tune")
    bounds = opts.pop("bounds")
    base = top["base"]
    ctl = base.get("controller")
    if not isinstance(ctl, dict) or "type" not in ctl:
        raise _err(src, "[base.controller]", "missing: the controller to tune, with its type")
    from ..controllers import CONTROLLERS
    cls = CONTROLLERS[resolve_table(_Tag(SCHEMA.table("controller")), ctl, src,
                                    "base.controller")]
    if not isinstance(bounds, dict) or not bounds:
        raise _err(src, "[tune.bounds]", "missing or empty: give [low, high] for at least one "
                                         f"gain of {ctl['type']!r} ({', '.join(cls.schema)})")
    for k in bounds:
        if k not in cls.schema:
            raise _err(src, f"[tune.bounds] {k}", f"not a key of controller {ctl['type']!r}"
                                                  f"{suggest(k, list(cls.schema)) or ';'} keys: "
                                                  f"{', '.join(cls.schema)}")
    pair = bound_pair(opts["log"])
    checked = resolve_table(Schema(**{k: Field(pair, None, f.unit, f.doc)
                                      for k, f in cls.schema.items()}).with_options(partial=True),
                            bounds, src, "tune.bounds")
    keys = list(bounds)
    lo = [checked[k][0] for k in keys]
    hi = [checked[k][1] for k in keys]
    scen = resolve_table(SCENARIO, top["scenario"], src, "scenario")
    base_wo = {k: v for k, v in base.items() if k != "controller"}
    centre = candidate(keys, np.sqrt(np.array(lo) * np.array(hi)) if opts["log"]
                       else 0.5 * (np.array(lo) + np.array(hi)))
    cfg, f_ext = experiment_config(base_wo, {**ctl, **centre}, scen)
    try:
        exp = Experiment.from_dict(cfg, source=f"{src} (the centre of [tune.bounds])")
    except ConfigError as exc:
        raise ConfigError(f"{src}: the base experiment at the centre of the bounds cannot run: "
                          f"{('[' + exc.table + '] ') if exc.table else ''}"
                          f"{(exc.key + ': ') if exc.key else ''}{exc.reason}", source=src,
                          table=exc.table, key=exc.key, reason=exc.reason) from None
    _check_work(src, opts, len(keys), exp)
    return {"source": src, "description": str(d.get("description", "")), "options": opts,
            "keys": keys, "lo": lo, "hi": hi, "base": base_wo, "controller": ctl,
            "scenario": scen}


def population(popsize: int, n_gains: int) -> int:
    """Members of a generation, as scipy's differential_evolution makes it
    (with the initialisation :func:`run_tune` chooses)."""
    n = max(5, popsize * n_gains)
    return 2 ** math.ceil(math.log2(n)) if n_gains > 1 else n   # Sobol': a power of 2


def _check_work(src, opts, n_gains, exp) -> None:
    """The window against the run's duration, and the population, trials and
    physics steps against their bounds, before anything runs."""
    dur = exp.resolved["simulation"]["duration"]
    if opts["window"] >= dur:
        raise _err(src, "[tune] window",
                   f"the settling window of {opts['window']:g} s is not shorter than the run "
                   f"({dur:g} s, [simulation] duration): no sample would be left for the "
                   f"error metrics; give a window shorter than {dur:g} s")
    pop = population(opts["popsize"], n_gains)
    if pop > MAX_POPULATION:
        raise _err(src, "[tune] popsize",
                   f"popsize = {opts['popsize']} with {n_gains} gain(s) is a population of "
                   f"{pop:,} runs per generation; at most {MAX_POPULATION:,} are allowed "
                   f"(popsize <= {MAX_POPULATION // n_gains} here)")
    trials = (opts["maxiter"] + 1) * pop
    _, steps = run_steps(exp)
    if trials > MAX_TRIALS:
        raise _err(src, "[tune] maxiter",
                   f"maxiter = {opts['maxiter']} generations of {pop:,} runs is up to "
                   f"{trials:,} trials ({trials * steps:.3g} steps, about "
                   f"{trials * steps / STEPS_PER_S / 3600:.3g} core-hours at "
                   f"{STEPS_PER_S:.0e} steps/s); at most {MAX_TRIALS:,} trials are allowed: "
                   f"lower maxiter or popsize")
    too_much = work_problem(trials, trials * steps, f"maxiter = {opts['maxiter']} generations "
                                                    f"of {pop:,} runs of {dur:g} s")
    if too_much:
        raise _err(src, "[tune] maxiter", too_much)


def candidate(keys, x) -> dict:
    return {k: float(v) for k, v in zip(keys, x)}


def score(u, spec) -> tuple:
    """(metric value or PENALTY, complete, message) of one candidate u (the
    search variables: log10 of the gains when ``log``)."""
    from ..config import Experiment
    from ..simulation import simulate
    from .run import build_run

    o = spec["options"]
    x = 10.0 ** np.asarray(u, float) if o["log"] else np.asarray(u, float)
    gains = candidate(spec["keys"], x)
    cfg, f_ext = experiment_config(spec["base"], {**spec["controller"], **gains},
                                   spec["scenario"])
    try:
        exp = Experiment.from_dict(cfg, source="candidate")
    except ConfigError as exc:
        return PENALTY, False, f"refused: {exc.reason}"
    plant, ctrl, traj, kw = build_run(exp, f_ext)
    res = simulate(plant, ctrl, traj, on_failure="return", **kw)
    if not res.complete:
        return PENALTY, False, res.message
    v = compare_metrics(res, o["window"], o["settle_tol"])[o["metric"]]
    if not math.isfinite(v):
        why = (f"never stayed within settle_tol = {o['settle_tol']:g} m"
               if o["metric"] == "settling_time" else "not finite")
        return PENALTY, True, f"{o['metric']} undefined: {why}"
    return float(v), True, ""


def _warm_up(spec) -> None:
    """Compile (or load from numba's cache), before any worker starts, the code
    of the tuned run itself: its controller and plant, at the middle of the
    search bounds, for a few control periods."""
    from ..config import Experiment
    from ..simulation import warm_up
    from .run import build_run

    lo, hi = np.array(spec["lo"]), np.array(spec["hi"])
    x = np.sqrt(lo * hi) if spec["options"]["log"] else (lo + hi) / 2
    cfg, f_ext = experiment_config(spec["base"], {**spec["controller"],
                                                  **candidate(spec["keys"], x)}, spec["scenario"])
    try:
        plant, ctrl, traj, kw = build_run(Experiment.from_dict(cfg, source="warm-up"), f_ext)
    except LindeltaError:  # the candidates will say why
        return
    warm_up(plant, ctrl, traj, **kw)


def _score_job(job, spec):
    """Job function of the executors: job = (index, u) -> its score as a dict."""
    i, u = job
    v, ok, msg = score(u, spec)
    return {"i": i, "value": v, "complete": ok, "message": msg}


def run_tune(path, out_dir, workers=None, force=False, progress=True, scheduler=None) -> dict:
    """Tune; write best.toml, trials.csv, tune.json and convergence.png.

    Each generation runs as one batch on the sweep executors
    (:mod:`lindelta.sweep.executors`): local worker processes, this process
    (``workers=0``) or a Dask cluster (``scheduler``, ``tcp://host:port``;
    the ``lindelta[cluster]`` extra). The scores are put back in the order of
    the population, so the same seed gives the same gains on any of them."""
    from scipy.optimize import differential_evolution
    from tqdm import tqdm

    from ..sweep.executors import make_executor, stream
    from .run import warm_worker

    spec = load_tune(path)
    o = spec["options"]
    lo, hi = np.array(spec["lo"]), np.array(spec["hi"])
    bounds = list(zip(np.log10(lo), np.log10(hi))) if o["log"] else list(zip(lo, hi))
    trials: list = []
    t0 = time.perf_counter()
    n_max = (o["maxiter"] + 1) * population(o["popsize"], len(bounds))
    from .._jit import compile_seconds

    c0 = compile_seconds()
    _warm_up(spec)
    compile_s = compile_seconds() - c0             # numba's share of wall_s (0 when cached)
    with make_executor(workers, scheduler=scheduler, initializer=warm_worker) as ex:
        executor = ex.name
        out = OutputDir(out_dir, force=force)
        out.start()
        bar = tqdm(total=n_max, desc="tune", unit="run", disable=not progress, leave=False)
        fn = functools.partial(_score_job, spec=spec)

        def mapper(func, population):
            # one generation as one batch of jobs, results put back in order
            pop = [np.asarray(u, float) for u in population]
            got = {}
            for job, r in stream(fn, list(enumerate(pop)), ex, total=len(pop),
                                 progress=False):
                got[job[0]] = (r["value"], r["complete"], r["message"])
                bar.update(1)               # per run, as it finishes
            res = [got[i] for i in range(len(pop))]
            for u, (v, ok, msg) in zip(pop, res):
                x = 10.0 ** u if o["log"] else u
                trials.append((candidate(spec["keys"], x), v, ok, msg))
            return [r[0] for r in res]

        try:
            result = differential_evolution(
                lambda u: score(u, spec)[0], bounds, seed=o["seed"],
                maxiter=o["maxiter"], popsize=o["popsize"], tol=o["tol"], polish=False,
                updating="deferred", workers=mapper, init="sobol" if len(bounds) > 1 else
                "latinhypercube")
        finally:
            bar.close()
    valid = [i for i, t in enumerate(trials) if t[1] < PENALTY]
    n_failed = len(trials) - len(valid)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["trial"] + spec["keys"] + [o["metric"], "complete", "message"])
    for i, (g, v, ok, msg) in enumerate(trials):
        w.writerow([i] + [repr(g[k]) for k in spec["keys"]] +
                   ["" if v >= PENALTY else repr(v), ok, msg])
    atomic_write_text(out.file("trials.csv"), buf.getvalue())
    bnds = {k: [a, b] for k, a, b in zip(spec["keys"], spec["lo"], spec["hi"])}
    summary = {"format": 1, "source": spec["source"], "optimiser":
               "scipy.optimize.differential_evolution", "options": o, "bounds": bnds,
               "metric": o["metric"], "n_trials": len(trials), "n_failed": n_failed,
               "generations": int(result.nit), "executor": executor,
               "plugins": plugins.record(), "compile_s": compile_s}
    if not valid:
        # no candidate gave a value: nothing to call best, no best.toml (finish()
        # removes one an earlier tune wrote here)
        reasons = sorted({t[3] for t in trials})
        summary.update(status="failed", best=None, best_value=None, on_bound={},
                       converged=False, message=f"every one of the {len(trials)} candidates "
                                                "was refused, stopped early or had no value "
                                                "of the metric",
                       reasons=reasons[:5], wall_s=time.perf_counter() - t0)
        atomic_write_json(out.file("tune.json"), summary)
        _plot(trials, o["metric"], spec, out)
        out.finish()
        raise SimulationError(
            f"tune: no candidate gave a value of {o['metric']}: all {len(trials)} were refused, "
            f"stopped early or undefined (first reason: {' '.join(reasons[0].split())}); no "
            f"best.toml written; every trial and its reason is in {out.path / 'trials.csv'}")
    best_i = min(valid, key=lambda i: trials[i][1])
    best, best_v = trials[best_i][0], trials[best_i][1]
    on_bound = _on_bound(best, spec)
    # outputs
    ctl = {**spec["controller"], **best}
    lines = [f"# best gains found by lindelta tune ({spec['source']}): {o['metric']} = "
             f"{best_v:.6g} {METRICS[o['metric']][0]}"]
    notes = [_bound_note(k, side, best, bnds) for k, side in on_bound.items()]
    lines += [f"# {note}" for note in notes]
    lines.append("[controller]")
    for k, v in ctl.items():
        lines.append(f"{k} = {json.dumps(v)}")
    atomic_write_text(out.file("best.toml"), "\n".join(lines) + "\n")
    summary.update(status="complete", best=best, best_value=best_v, on_bound=on_bound,
                   on_bound_notes=notes,
                   converged=bool(result.success), message=str(result.message),
                   wall_s=time.perf_counter() - t0)
    atomic_write_json(out.file("tune.json"), summary)
    _plot(trials, o["metric"], spec, out)
    out.finish()
    return summary


def _on_bound(best: dict, spec) -> dict:
    """gain -> "low" or "high" for each best gain within ON_BOUND of its search
    range (in log10 of the gain when log = true) from a bound."""
    out = {}
    for k, lo, hi in zip(spec["keys"], spec["lo"], spec["hi"]):
        f = (np.log10 if spec["options"]["log"] else float)
        frac = (f(best[k]) - f(lo)) / (f(hi) - f(lo))
        if frac <= ON_BOUND:
            out[k] = "low"
        elif frac >= 1 - ON_BOUND:
            out[k] = "high"
    return out


def _bound_note(k, side, best, bnds) -> str:
    lo, hi = bnds[k]
    return (f"{k} = {best[k]:.6g} sits on the {'lower' if side == 'low' else 'upper'} bound of "
            f"[tune.bounds] {k} = [{lo:g}, {hi:g}]: the optimum may lie "
            f"{'below' if side == 'low' else 'above'} it; widen the bounds to know")


def _plot(trials, metric, spec, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    v = np.array([t[1] for t in trials], float)
    ok = v < PENALTY
    best = np.minimum.accumulate(np.where(ok, v, np.inf))
    n = np.arange(1, v.size + 1)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.semilogy(n[ok], v[ok], ".", ms=3, color="0.6", label="trial")
    ax.semilogy(n, best, "-", color="C0", lw=1.5, label="best so far")
    if (~ok).any():
        ax.plot(n[~ok], np.full((~ok).sum(), np.nanmax(v[ok]) if ok.any() else 1.0), "x",
                color="C3", ms=4, label="refused or stopped")
    unit = METRICS[metric][0]
    ax.set_xlabel("trial")
    ax.set_ylabel(f"{metric} ({unit})")
    ax.set_title(f"lindelta tune: {spec['controller']['type']}, gains "
                 f"{', '.join(spec['keys'])} (differential evolution, seed "
                 f"{spec['options']['seed']})", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.13, top=0.91)
    atomic_savefig(fig, out.file("convergence.png"), dpi=100)
    plt.close(fig)


# --------------------------------------------------------------------------- #
def run(args) -> int:
    s = run_tune(args.config, args.out, workers=args.workers, force=args.force,
                 scheduler=args.scheduler)
    best = ", ".join(f"{k} = {v:.6g}" for k, v in s["best"].items())
    failed = f", {s['n_failed']} refused, stopped or undefined" if s["n_failed"] else ""
    edge = "".join(f"; {k} on its {'lower' if side == 'low' else 'upper'} bound"
                   for k, side in s["on_bound"].items())
    print(f"best {s['metric']} = {s['best_value']:.6g} {METRICS[s['metric']][0]} at {best}"
          f"{edge} ({s['n_trials']} trials{failed}, {s['generations']} generations, "
          f"{s['wall_s']:.1f} s); {args.out}/best.toml")
    for note in s["on_bound_notes"]:
        print(f"lindelta: warning: {note}", file=sys.stderr)
    return 0
