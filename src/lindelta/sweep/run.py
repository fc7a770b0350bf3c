"""Running a sweep: one run of the sweep (in a worker) and the whole sweep
(in the parent), on the executors of :mod:`lindelta.sweep.executors`."""

from __future__ import annotations

import functools
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._util import jsonable
from ..errors import Interrupted, LindeltaError, OutputError, ParameterError, SimulationError
from ..io import MARKER, DirLock, OutputDir, atomic_write_json, marker_names
from .executors import (DEFAULT_WORKER_TIMEOUT, ExecutionError, InProcess, LocalPool,
                        make_executor, run_journaled)
from .journal import invocation_history, new_invocation, read_runs
from .report import write_summaries
from .spec import SweepSpec, load_sweep

__all__ = ["SweepSummary", "run_sweep", "run_sweep_spec", "run_one", "sweep_metrics",
           "OUTPUTS", "ExecutionError"]

OUTPUTS = ("sweep.json", "runs.jsonl", "summary.csv", "summary.md", "heatmap_rmse.png")


#: layout of each runs.jsonl line: a results.json run entry of this format
#: version (lindelta.experiments.results.FORMAT_VERSION) plus the sweep's fields
RUN_FORMAT_VERSION = 2


# --------------------------------------------------------------------------- #
# worker side: top-level functions (spawn- and Dask-safe)
def _worker_init() -> None:
    """Import lindelta once per worker process."""
    from .. import config  # noqa: F401
    from ..experiments import metrics  # noqa: F401


def sweep_metrics(result) -> dict:
    """The metrics of a sweep's run: :func:`~lindelta.experiments.metrics.run_metrics`
    plus ``rmse_norm_m``, the RMSE of the 3-D position error |p_ref - p|, m."""
    from ..experiments.metrics import SWEEP_KEYS, run_metrics

    return run_metrics(result, extra=SWEEP_KEYS)


def run_one(base, item) -> dict:
    """Run one run of a sweep (in a worker): the job function of the sweep.

    Parameters
    ----------
    base : Experiment  the sweep's base experiment
    item : (index, id, overrides)

    Returns
    -------
    dict, the run's record: ``id``, ``index``, ``overrides``, ``wall_s``,
    ``compile_s`` (numba's compile time inside ``wall_s``: 0 once the parent
    has warmed the sweep's code up) and
    the fields of a ``results.json`` run entry
    (:func:`lindelta.experiments.results.run_entry`: complete, message,
    timeseries (null: a sweep keeps none), metrics, config, seeds,
    simulation, engine, wall_time_s). A run that lindelta refuses before it
    starts has null metrics, config and simulation. A run that stops early
    (SimulationError), ends incomplete, or that lindelta refuses
    (LindeltaError) is a finished run marked incomplete; any other exception
    propagates (a bug).
    """
    from ..config import run_experiment
    from ..experiments.results import run_entry

    from .._jit import compile_seconds

    index, rid, ov = item
    c0, t0 = compile_seconds(), time.perf_counter()
    entry = None
    try:
        exp = base.with_overrides(ov, source=f"{base.source} run {rid}")
        res = run_experiment(exp, on_failure="return")
    except SimulationError as exc:
        res = exc.result
        if res is not None:
            res.message = str(exc)
            res.complete = False
        else:
            entry = _refused(str(exc))
    except LindeltaError as exc:
        entry = _refused(f"{type(exc).__name__}: {exc}")
    wall = time.perf_counter() - t0
    compile_s = compile_seconds() - c0
    if entry is None:
        entry = run_entry(res, exp.resolved, timeseries=None, wall_time_s=wall,
                          metrics=sweep_metrics(res))
        del res
    rec = {"id": rid, "index": int(index), "overrides": ov, "wall_s": wall,
           "compile_s": compile_s, **entry,
           "warnings": list(getattr(exp, "warnings", ()) if entry.get("config") else ())}
    return jsonable(rec, nonfinite="none")


def _refused(message: str) -> dict:
    """The run entry of a run that lindelta refused before it started."""
    return {"complete": False, "message": message, "timeseries": None, "metrics": None,
            "config": None, "seeds": None, "simulation": None, "engine": None,
            "wall_time_s": None}


# --------------------------------------------------------------------------- #
@dataclass
class SweepSummary:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    out_dir : Path
    spec_hash : str
    n_runs : int            runs in the sweep
    n_resumed : int         runs found finished in runs.jsonl at start
    n_computed : int        runs computed by this call
    n_complete : int        runs that completed (``"complete": true``)
    n_failed : int          runs that stopped early, ended incomplete or were refused
    wall_s : float          wall time of this call, s
    compute_s : float       sum of the per-run wall times of this call, s
    best : list of dict     the best complete runs (lowest rmse_norm_m), id/overrides/metrics
    files : dict            name -> Path of each output
    invocation : int        index of this call in sweep.json's ``invocations``
    compile_s : float       numba's compile time of this call (the parent's warm-up
                            and the runs'), s: part of ``wall_s``, 0 with a warm cache
    """

    out_dir: Path
    spec_hash: str
    n_runs: int
    n_resumed: int
    n_computed: int
    n_complete: int
    n_failed: int
    wall_s: float
    compute_s: float
    best: list
    files: dict
    invocation: int = 0
    compile_s: float = 0.0


def _claimed_before_start(p: Path) -> bool:
    """Whether directory ``p`` is what a sweep interrupted before it wrote
    sweep.json leaves: lindelta's record lists only sweep outputs, nothing
    else is there, and no run was saved."""
    from ..io import LOCK, RUNNING, TEMPS

    written = set(marker_names(p))
    if not written <= set(OUTPUTS) | {"runs.jsonl", RUNNING}:
        return False
    if {x.name for x in p.iterdir()} - {MARKER, LOCK, TEMPS} - written:
        return False
    runs = p / "runs.jsonl"
    return not runs.exists() or runs.stat().st_size == 0


def _open_dir(spec: SweepSpec, out_dir, force: bool):
    """Lock the output directory, then open it: new, resumable (the same
    sweep) or refused. Returns (OutputDir, resumable, the old sweep.json)."""
    p = Path(out_dir)
    if p.exists() and not p.is_dir():
        raise OutputError(f"output path {str(p)!r} exists and is not a directory")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create output directory {str(p)!r}: {exc.strerror}") from None
    lock = DirLock(p)  # before reading its state: a concurrent run cannot change it now
    try:
        sj = p / "sweep.json"
        ours = p / MARKER
        old = None
        if sj.exists() and ours.exists() and "sweep.json" in marker_names(p):
            try:
                old = json.loads(sj.read_text())
            except (OSError, ValueError):
                old = {}
            if not isinstance(old, dict):
                old = {}
            if old.get("spec_hash") == spec.hash and not force:
                return OutputDir(p, force=True, lock=lock), True, old
            if not force:
                raise OutputError(
                    f"output directory {str(p)!r} holds a different sweep (from "
                    f"{old.get('source', '?')!r}, hash {str(old.get('spec_hash', '?'))[:12]}; "
                    f"this sweep {spec.source!r} has hash {spec.hash[:12]}): its base experiment "
                    f"or axes differ, so it cannot be resumed; choose another directory, or pass "
                    f"--force (force=True) to start this sweep over there")
            out = OutputDir(p, force=True, lock=lock)
            for name in OUTPUTS:  # start over: remove only what lindelta wrote
                if name in out.written:
                    (p / name).unlink(missing_ok=True)
            return out, False, old
        if ours.exists() and not sj.exists() and _claimed_before_start(p):
            # an interrupted sweep that claimed the directory but had not yet
            # written sweep.json: nothing to resume or to lose; start it here
            return OutputDir(p, force=True, lock=lock), False, None
        return OutputDir(p, force=force, lock=lock), False, None
    except BaseException:
        lock.release()
        raise


def run_sweep(path, out_dir, workers: int | None = None, scheduler: str | None = None,
              force: bool = False, progress: bool = True, batch_size: int | None = None,
              worker_timeout: float = DEFAULT_WORKER_TIMEOUT) -> SweepSummary:
    """Run the sweep file ``path`` into ``out_dir`` (resuming if it was interrupted).

    See :func:`run_sweep_spec` for the arguments.
    """
    return run_sweep_spec(load_sweep(path), out_dir, workers=workers, scheduler=scheduler,
                          force=force, progress=progress, batch_size=batch_size,
                          worker_timeout=worker_timeout)


def _warm_up(base) -> float:
    """Compile (or load from numba's cache) here, before the local workers
    start, the code of the sweep's base experiment: a run of a few control
    periods of its own plant, controller and trajectory. Forked workers then
    inherit the compiled code; spawned ones load the cache rather than all
    compiling (and writing) it at the same time. Returns numba's compile
    time, s."""
    from ..config import build
    from ..simulation import warm_up

    try:
        plant, controller, trajectory, kwargs = build(base)
    except LindeltaError:  # a base that cannot be built: the runs will say why
        return 0.0
    return warm_up(plant, controller, trajectory, **kwargs)


def run_sweep_spec(spec: SweepSpec, out_dir, workers: int | None = None,
                   scheduler: str | None = None, force: bool = False, progress: bool = True,
                   batch_size: int | None = None,
                   worker_timeout: float = DEFAULT_WORKER_TIMEOUT) -> SweepSummary:
    """Run a sweep; results stream to ``out_dir/runs.jsonl`` as batches finish.

    Parameters
    ----------
    spec : SweepSpec (from :func:`load_sweep` or :func:`sweep_from_dict`)
    out_dir : path
        New or empty directory, or the directory of an interrupted run of the
        same sweep (resumed). A different sweep's directory is refused unless
        ``force``. A directory in use by another run is refused.
    workers : int, optional
        Local worker processes (default ``os.cpu_count()``); 0 runs in this
        process. Ignored when ``scheduler`` is given.
    scheduler : str, optional
        Address of a Dask distributed scheduler (``"tcp://host:8786"``); the
        batches run on its workers, which must have lindelta installed
        (``pip install "lindelta[cluster]"``).
    force : bool
        Start over: discard the runs.jsonl and summaries that lindelta wrote
        in ``out_dir`` (of this or another sweep) instead of resuming; write
        beside files lindelta did not write (never deleting them).
    progress : bool
        tqdm progress bar on stderr.
    batch_size : int, optional
        Runs per task (default: ``[sweep] batch_size``, else automatic, at
        most 32, about four tasks per worker).
    worker_timeout : float
        Seconds to wait for a Dask worker, at start and whenever none is left.

    Returns
    -------
    SweepSummary

    Raises
    ------
    ConfigError, OutputError, ParameterError, LindeltaError
        Bad input, an unusable directory or scheduler address: before anything runs.
    ExecutionError
        A worker died or the cluster went away; finished runs are saved and
        the sweep resumes when run again.
    Interrupted
        (a KeyboardInterrupt) Finished runs are saved, and its message says
        how many and where; the sweep resumes when run again.
    """
    t_start = time.perf_counter()
    if batch_size is not None and (isinstance(batch_size, bool) or not isinstance(batch_size, int)
                                   or batch_size < 1):
        raise ParameterError(f"batch_size must be an integer >= 1, got {batch_size!r}",
                             keys=("batch_size",))
    executor = make_executor(workers=workers, scheduler=scheduler,
                             worker_timeout=worker_timeout, initializer=_worker_init)
    compile_s = 0.0
    if isinstance(executor, LocalPool):
        # before the workers start: forked, they inherit the modules a run
        # needs and its compiled code
        _worker_init()
        compile_s = _warm_up(spec.base)
    # entering the executor connects to the cluster and waits for a worker:
    # a cluster that cannot run anything fails before the directory is claimed
    with executor:
        out, resumable, old = _open_dir(spec, out_dir, force)
        try:
            return _run(spec, out, resumable, old, executor, force, progress, batch_size,
                        t_start, compile_s)
        finally:
            out.close()  # releases the lock; RUNNING stays if the sweep did not finish


def _import_figures_meanwhile() -> None:
    """Import matplotlib (0.6-0.9 s) on a thread while the workers run, for
    the heat map at the end: the parent only waits for batches then. Started
    after the pool is entered (its workers are forked from one thread)."""
    import threading

    def load():
        try:
            from matplotlib.backends import backend_agg  # noqa: F401
            from matplotlib import figure  # noqa: F401
        except ImportError:  # pragma: no cover - the heat map will say so
            pass

    threading.Thread(target=load, name="lindelta-import-figures", daemon=True).start()


def _run(spec, out, resumable, old, executor, force, progress, batch_size, t_start,
         compile_s=0.0):
    # claim every output now: a name taken by a file lindelta did not write
    # is refused before anything runs, not after the sweep
    for name in OUTPUTS:
        if name != "heatmap_rmse.png" or (spec.mode == "grid" and len(spec.axes) == 2):
            out.file(name)
    runs_path = out.file("runs.jsonl")
    n = spec.n_runs
    if resumable:
        offsets, _ = read_runs(runs_path, spec, repair=True)
        done = offsets >= 0
        del offsets
    else:
        runs_path.unlink(missing_ok=True)
        done = np.zeros(n, dtype=bool)
    n_resumed = int(done.sum())

    history = invocation_history(old, resumable)
    this = new_invocation(executor.name, n_resumed, force)
    history.append(this)
    k = len(history) - 1
    first = history[0]

    def write_sweep_json():
        doc = {"format": "lindelta-sweep", "run_format_version": RUN_FORMAT_VERSION,
               **spec.to_json(), "created_utc": first.get("started_utc"),
               "lindelta_version": first.get("lindelta_version"),
               "provenance": first.get("provenance"), "invocations": history}
        atomic_write_json(out.file("sweep.json"), jsonable(doc, nonfinite="none"))

    write_sweep_json()
    out.start()

    n_todo = n - n_resumed
    if n_todo and spec.mode == "grid" and len(spec.axes) == 2 \
            and not isinstance(executor, InProcess):
        _import_figures_meanwhile()
    stats = {"computed": 0, "compute_s": 0.0, "compile_s": float(compile_s)}
    this["compile_s"] = stats["compile_s"]
    fn = functools.partial(run_one, spec.base)
    todo = (r for r in spec.runs() if not done[r[0]])
    try:
        if n_todo:
            for _, rec in run_journaled(fn, todo, runs_path, executor, key=lambda r: r[1],
                                        skip=(), extra={"invocation": k},
                                        batch_size=batch_size or spec.batch_size, total=n,
                                        initial=n_resumed, progress=progress,
                                        desc=spec.name or "sweep"):
                stats["computed"] += 1
                stats["compute_s"] += rec.get("wall_s") or 0.0
                stats["compile_s"] += rec.get("compile_s") or 0.0
                this["n_computed"] = stats["computed"]
                this["compile_s"] = stats["compile_s"]
    except BaseException as exc:
        interrupted = isinstance(exc, KeyboardInterrupt)
        this["outcome"] = "interrupted" if interrupted else \
            f"failed: {type(exc).__name__}: {' '.join(str(exc).split())}"[:500]
        this["finished_utc"] = _iso_now()
        try:
            write_sweep_json()
        except OSError:  # pragma: no cover - the disk went away as well
            pass
        if interrupted:
            saved = n_resumed + stats["computed"]
            raise Interrupted.runs_saved(saved, n, out.path,
                                         f" ({stats['computed']} computed now)") from None
        raise
    files = write_summaries(spec, out, runs_path)
    this["outcome"] = "complete"
    this["finished_utc"] = _iso_now()
    write_sweep_json()
    files["sweep.json"] = out.path / "sweep.json"
    out.finish()
    s = files.pop("_stats")
    return SweepSummary(out_dir=out.path, spec_hash=spec.hash, n_runs=n, n_resumed=n_resumed,
                        n_computed=stats["computed"], n_complete=s["n_complete"],
                        n_failed=s["n_failed"], wall_s=time.perf_counter() - t_start,
                        compute_s=stats["compute_s"], best=s["best"], files=files,
                        invocation=k, compile_s=stats["compile_s"])


def _iso_now() -> str:
    from .journal import _iso_now as now

    return now()

