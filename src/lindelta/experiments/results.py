"""One result layout: ``results.json`` of every run, its writer and its loader.

``lindelta simulate``, ``lindelta reproduce`` and each run of a sweep write
the same document (``docs/results.md`` lists every field, its unit and the
format version). In short::

    {"format": "lindelta-results", "format_version": 2, "kind": "simulate",
     "lindelta_version": "0.1.0", "complete": true, "status": "complete",
     "message": "", "plant": "mujoco",
     "runs": {"ctc": {"complete": true, "message": "", "timeseries": "timeseries.csv",
                      "metrics": {...}, "config": {...}, "seeds": {...},
                      "simulation": {...}, "engine": "compiled", "wall_time_s": 1.2}},
     "provenance": {...}, ...}

Numbers that do not exist (an RMSE over no samples, the largest force of a
run that stopped before its first sample) are ``null``, never a bare NaN:
the file is strict JSON (:func:`write_results` refuses NaN and infinity).

:func:`load_run` reads a result directory of this format, and of the two
layouts written before it (``simulate`` and ``reproduce`` of lindelta 0.1,
without ``format_version``), into a :class:`RunDir`; ``lindelta plot``,
``lindelta animate`` and ``lindelta view`` read results through it. It
reads a sweep's directory too: each line of its ``runs.jsonl`` is a run
entry of this layout (without a time series), and the sweep becomes a
document of kind ``"sweep"`` whose runs are the sweep's, by id.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path


from ..errors import OutputError
from ..io import atomic_write_text, strict_json
from ..simulation import SimResult
from .words import controller_words, gravity_words

FORMAT = "lindelta-results"
#: Version of the layout written by :func:`results_document`. 1 is the name
#: given to the two layouts of lindelta 0.1 that carry no version.
FORMAT_VERSION = 2
#: What wrote a results.json ("sweep": a sweep directory, whose runs.jsonl
#: lines are run entries, read by :func:`load_run` as one document).
KINDS = ("simulate", "reproduce", "sweep")


# --------------------------------------------------------------------------- #
# writing

def run_entry(result, config: dict, timeseries: str, wall_time_s: float | None = None,
              metrics: dict | None = None) -> dict:
    """The ``runs[name]`` entry of one simulated run.

    Parameters
    ----------
    result : SimResult
        The run (complete or not).
    config : dict
        The run's resolved configuration (``Experiment.resolved``): it loads
        again with ``Experiment.from_dict`` to the same run.
    timeseries : str or None
        File name of the run's time series CSV, relative to the directory
        (None: not written).
    wall_time_s : float, optional
        Wall time of the simulation, s.
    metrics : dict, optional
        Default :func:`lindelta.experiments.metrics.run_metrics` of ``result``.
    """
    from .metrics import run_metrics

    meta = dict(getattr(result, "meta", None) or {})
    sensor = (config.get("sensor") or {}) if isinstance(config, dict) else {}
    return {
        "complete": bool(result.complete),
        "message": str(result.message or ""),
        "timeseries": None if timeseries is None else str(timeseries),
        "metrics": run_metrics(result) if metrics is None else metrics,
        "config": config,
        "seeds": {"sensor": sensor.get("seed")},
        "simulation": meta,
        "engine": meta.get("engine"),
        "wall_time_s": wall_time_s,
    }


def results_document(kind: str, runs: dict, plant: str, complete: bool, status: str = "",
                     message: str = "", **extra) -> dict:
    """A whole ``results.json`` document (see ``docs/results.md``).

    Parameters
    ----------
    kind : "simulate", "reproduce" or "sweep"
    runs : dict
        name -> :func:`run_entry`.
    plant : str
        The plant type of the runs (``config.plant.type``).
    complete : bool
        True only when every run did all that was asked.
    status : str
        "running", "complete" or "incomplete: <why>" (default from ``complete``).
    message : str
        Why the result is incomplete ("" when complete).
    **extra
        Fields of the kind (e.g. ``paper``, ``reference_plant`` of reproduce,
        ``source`` of simulate).
    """
    from .outputs import provenance

    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    prov = provenance()
    doc = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "kind": kind,
        "lindelta_version": prov["lindelta"],
        "complete": bool(complete),
        "status": status or ("complete" if complete else "incomplete"),
        "message": str(message or ""),
        "plant": plant,
        "runs": runs,
        "provenance": prov,
    }
    doc.update(extra)
    return doc


def dumps(doc: dict) -> str:
    """``doc`` as strict JSON text: NaN and infinities become null."""
    return strict_json(doc)


def write_results(path, doc: dict) -> Path:
    """Write ``doc`` to ``path`` atomically as strict JSON (NaN -> null)."""
    return atomic_write_text(path, dumps(doc))


# --------------------------------------------------------------------------- #
# a run written as a directory (SimResult.save and lindelta simulate)

#: the files of a saved run (the figures' are :data:`lindelta.experiments.plots.FIGURE_NAMES`)
TIMESERIES, RESULTS = "timeseries.csv", "results.json"


@dataclass
class RunOrigin:
    """What results.json recorded of where a loaded run came from: it stands
    for the run's :class:`~lindelta.config.Experiment` when the run is saved
    or drawn again.

    Attributes
    ----------
    resolved : dict
        The run's ``config`` (resolved configuration).
    source : str
    warnings : tuple of str
    robot : RobotParams
    entry : dict
        The run's entry (its recorded metrics, sizing and wall time are
        written again as they are: the time series CSV keeps 12 digits).
    """

    resolved: dict
    source: str
    warnings: tuple
    robot: object
    entry: dict


def _controller_name(meta: dict) -> str:
    """The registry name of the controller a result's meta describes ("run"
    for a controller that is not a registered class)."""
    from ..controllers import CONTROLLERS

    head = str(meta.get("controller") or "").split("(", 1)[0]
    for key, cls in CONTROLLERS.items():
        if cls.__name__ == head:
            return key
    return "run"


def describe(result, experiment=None, name: str | None = None) -> dict:
    """What results.json and the figures say about ``result``: "name",
    "config", "plant", "source", "warnings", "robot", "entry" (the recorded
    entry of a loaded run, else None).

    ``experiment`` (default: ``result.experiment``) is an Experiment or a
    :class:`RunOrigin`. Without one (a result of ``simulate()`` in Python)
    the configuration is what the result's meta records: the plant's type
    and robot, the trajectory and the controller's type, not a
    configuration that reruns the run (the controller's gains are not in
    it).
    """
    from ..params import RobotParams

    exp = experiment if experiment is not None else getattr(result, "experiment", None)
    meta = dict(getattr(result, "meta", None) or {})
    if exp is not None:
        config = exp.resolved
        robot = exp.robot
        source, warnings = str(exp.source), list(exp.warnings)
        entry = getattr(exp, "entry", None)
    else:
        plant = meta.get("plant") if isinstance(meta.get("plant"), dict) else {}
        rob = plant.get("robot") if isinstance(plant.get("robot"), dict) else {}
        names = set(RobotParams.field_names())
        robot = RobotParams(**{k: v for k, v in rob.items() if k in names}) if rob \
            else RobotParams.paper()
        traj = meta.get("trajectory")
        config = {"robot": robot.to_dict(), "plant": {"type": str(plant.get("name") or "?")},
                  "trajectory": traj if isinstance(traj, dict) else {"type": str(traj or "?")},
                  "controller": {"type": name or _controller_name(meta)}}
        source, warnings, entry = "python", [], None
    if name is None:
        name = str((config.get("controller") or {}).get("type") or _controller_name(meta))
    plant_type = str((config.get("plant") or {}).get("type") or "?")
    return {"name": name, "config": config, "plant": plant_type, "source": source,
            "warnings": warnings, "robot": robot, "entry": entry}


def run_files(out, plots: bool = False) -> dict:
    """Claim the files of a saved run in ``out`` (an
    :class:`~lindelta.io.OutputDir`): "timeseries", "results" and, with
    ``plots``, each figure name -> its path. A name taken by a file lindelta
    did not write is refused here, before anything runs."""
    paths = {"timeseries": out.file(TIMESERIES), "results": out.file(RESULTS)}
    if plots:
        from .plots import FIGURE_NAMES

        paths.update({n: out.file(f"{n}.png") for n in FIGURE_NAMES})
    return paths


def save_run(result, out, *, experiment=None, name: str | None = None,
             wall_time_s: float | None = None, plots: bool = False, zoom=None) -> dict:
    """Write one run into ``out`` (an open :class:`~lindelta.io.OutputDir`;
    the caller starts and finishes it): ``timeseries.csv``, the figures
    (with ``plots``) and ``results.json`` last. ``lindelta simulate`` and
    :meth:`lindelta.simulation.SimResult.save` both write through it.

    Returns the results.json document.
    """
    from .outputs import write_timeseries_csv

    d = describe(result, experiment, name)
    paths = run_files(out, plots)
    recorded = d["entry"] or {}
    wall = wall_time_s if wall_time_s is not None else recorded.get("wall_time_s")
    metrics = recorded.get("metrics") if isinstance(recorded.get("metrics"), dict) else None
    entry = run_entry(result, d["config"], paths["timeseries"].name, wall, metrics=metrics)
    entry["sizing"] = recorded["sizing"] if "sizing" in recorded else _sizing(result, d["robot"])
    doc = results_document("simulate", {d["name"]: entry}, d["plant"], bool(result.complete),
                           message=result.message or "", source=d["source"],
                           warnings=list(d["warnings"]))
    write_timeseries_csv(paths["timeseries"], result, run=d["name"], plant=d["plant"])
    if plots:
        from . import plots as _plots

        _plots.draw_all({d["name"]: result}, _plots.plot_info(d), paths.__getitem__, zoom=zoom)
    write_results(paths["results"], doc)
    return doc


def _sizing(result, robot) -> dict:
    """The actuator requirements of the run (peak and RMS force, speed,
    power), or {"error": why} for a run they cannot be computed from."""
    from ..errors import LindeltaError
    from ..sizing import sizing

    try:
        return sizing(result, robot=robot)
    except LindeltaError as exc:  # e.g. a run that stopped before two samples
        return {"error": str(exc)}


def save(result, directory, *, force: bool = False, plots: bool = False, zoom=None,
         experiment=None, name: str | None = None, wall_time_s: float | None = None) -> dict:
    """:meth:`lindelta.simulation.SimResult.save`: ``result`` written into
    a new :class:`~lindelta.io.OutputDir` at ``directory`` by
    :func:`save_run`. On an error the directory is left as it was found
    when nothing was written yet (:meth:`~lindelta.io.OutputDir.abort`)."""
    from ..io import OutputDir

    out = OutputDir(directory, force=force)
    try:
        run_files(out, plots)
        out.start()
        doc = save_run(result, out, experiment=experiment, name=name, wall_time_s=wall_time_s,
                       plots=plots, zoom=zoom)
        out.finish()
    except BaseException:
        out.abort()
        raise
    return doc


# --------------------------------------------------------------------------- #
# reading

def _num(x) -> float:
    """A metric read back: null -> NaN, so that arithmetic and comparisons work."""
    return math.nan if x is None else float(x)


@dataclass
class RunSeries(SimResult):
    """The samples of one run read back from its CSV: the fields of
    :class:`~lindelta.simulation.SimResult` (declared there once), ``meta``
    the entry's ``simulation`` and ``experiment`` a :class:`RunOrigin`, so
    that it saves (:meth:`~lindelta.simulation.SimResult.save`, its recorded
    metrics kept) and draws itself (:meth:`~lindelta.simulation.SimResult.plot`)
    as the run it was read from."""


@dataclass
class Run:
    """One run of a result directory.

    Attributes
    ----------
    name : str
        Its key in ``runs`` ("ctc", "pid" for reproduce; the controller type
        for simulate).
    entry : dict
        Its ``runs[name]`` entry (``docs/results.md``).
    directory : Path
    """

    name: str
    entry: dict
    directory: Path
    document: dict | None = None

    @property
    def complete(self) -> bool:
        return bool(self.entry.get("complete", False))

    @property
    def message(self) -> str:
        return str(self.entry.get("message") or "")

    @property
    def config(self) -> dict:
        cfg = self.entry.get("config")
        return cfg if isinstance(cfg, dict) else {}

    @property
    def metrics(self) -> dict:
        m = self.entry.get("metrics")
        return m if isinstance(m, dict) else {}

    @property
    def timeseries_path(self) -> Path | None:
        """The run's time series CSV, or None for a run that kept none (a
        sweep's)."""
        if "timeseries" in self.entry and self.entry["timeseries"] is None:
            return None
        return self.directory / str(self.entry.get("timeseries") or "timeseries.csv")

    @property
    def robot(self):
        """The run's :class:`~lindelta.params.RobotParams` (``config.robot``;
        the paper's Table I robot when the run records none)."""
        from ..params import RobotParams

        rob = self.config.get("robot")
        if not isinstance(rob, dict) or not rob:
            rob = (self.config.get("plant") or {}).get("robot")
        if not isinstance(rob, dict) or not rob:
            return RobotParams.paper()
        names = set(RobotParams.field_names())
        try:
            return RobotParams(**{k: v for k, v in rob.items() if k in names})
        except Exception as exc:  # a hand-edited or damaged file
            raise OutputError(f"{str(self.directory / 'results.json')!r}: run {self.name!r} "
                              f"records a robot lindelta refuses: {exc}") from None

    def labels(self) -> dict:
        """Words for titles and legends, from the run's configuration.

        Returns
        -------
        dict with "run" (e.g. "CTC"), "controller" (e.g. "CTC (mass-split
        model, w = 0.5)"), "plant" (e.g. "mujoco"), "trajectory" (e.g.
        "helix") and "gravity" (e.g. "-Y", "-Z", "none" or a vector).
        """
        cfg = self.config
        return {"run": self.name.upper(), "controller": controller_words(cfg, self.name),
                "plant": str((cfg.get("plant") or {}).get("type") or "?"),
                "trajectory": str((cfg.get("trajectory") or {}).get("type") or "?"),
                "gravity": gravity_words(self.robot.g)}

    def load(self) -> RunSeries:
        """Read the run's time series CSV (SI units)."""
        from .outputs import COLUMNS, read_timeseries_csv, stack

        path = self.timeseries_path
        if path is None:
            raise OutputError(f"run {self.name!r} of {str(self.directory)!r} kept no time series "
                              f"(a sweep keeps only metrics); to see it, run its configuration "
                              f"(the entry's 'config') with 'lindelta simulate'")
        if not path.is_file():
            raise OutputError(f"run {self.name!r} of {str(self.directory)!r}: its time series "
                              f"{path.name!r} is missing")
        ts = read_timeseries_csv(path)
        arrays = {}
        for attr, stem, unit in COLUMNS:
            arrays[attr] = stack(ts, stem.split("{")[0].rstrip("_"), unit, axes="{ax}" in stem)
        fixed = {"t_s"} | {stem.format(i=i + 1, ax=ax) + "_" + unit
                           for _, stem, unit in COLUMNS for i, ax in enumerate("xyz")}
        extra = {k: v for k, v in ts.items() if k not in fixed and not k.startswith("_")}
        sim = self.entry.get("simulation")
        doc = self.document or {}
        origin = RunOrigin(resolved=self.config, source=str(doc.get("source") or self.directory),
                           warnings=tuple(doc.get("warnings") or ()), robot=self.robot,
                           entry=self.entry)
        return RunSeries(t=ts["t_s"], extra=extra, complete=self.complete,
                         message=self.message, meta=dict(sim) if isinstance(sim, dict) else {},
                         experiment=origin, **arrays)




@dataclass
class RunDir:
    """A result directory read by :func:`load_run`.

    Attributes
    ----------
    path : Path
    doc : dict
        results.json, converted to the current layout.
    runs : dict
        name -> :class:`Run`, in the order of the file.
    """

    path: Path
    doc: dict
    runs: dict

    @property
    def format_version(self) -> int:
        return int(self.doc.get("format_version", 1))

    @property
    def kind(self) -> str:
        return str(self.doc.get("kind"))

    @property
    def complete(self) -> bool:
        return bool(self.doc.get("complete", False))

    @property
    def plant(self) -> str:
        p = self.doc.get("plant")
        return str(p.get("type") if isinstance(p, dict) else p or "?")

    def run(self, name: str | None = None) -> Run:
        """The run called ``name`` (default: the first)."""
        if not self.runs:
            raise OutputError(f"{str(self.path)!r}: results.json records no run")
        if name is None:
            return next(iter(self.runs.values()))
        if name not in self.runs:
            raise OutputError(f"{str(self.path)!r} has no run {name!r}; its runs: "
                              f"{', '.join(self.runs)}")
        return self.runs[name]


def _upgrade(doc: dict) -> dict:
    """A results.json of lindelta 0.1 (no format_version) in the current layout."""
    doc = dict(doc)
    cfg = doc.get("config") if isinstance(doc.get("config"), dict) else {}
    # a robot recorded beside the runs (config.robot, or the plant's) applies to each
    shared = cfg.get("robot") or ((cfg.get("plant") or {}).get("robot")
                                  if isinstance(cfg.get("plant"), dict) else None)
    if isinstance(doc.get("run"), dict):  # simulate, 0.1
        name = str((cfg.get("controller") or {}).get("type") or "run")
        doc["runs"] = {name: {"complete": doc.get("complete", False),
                              "message": doc.get("message") or "",
                              "timeseries": "timeseries.csv", "metrics": doc["run"],
                              "config": cfg, "seeds": doc.get("seeds") or {},
                              "simulation": doc.get("simulation") or {}}}
        doc["kind"] = "simulate"
    elif isinstance(doc.get("runs"), dict):  # reproduce, 0.1
        cruns = cfg.get("runs") if isinstance(cfg.get("runs"), dict) else {}
        runs = {}
        for name, m in doc["runs"].items():
            if not isinstance(m, dict):
                continue
            runs[name] = {"complete": m.get("complete", False), "message": m.get("message", ""),
                          "timeseries": f"timeseries_{name}.csv", "metrics": m,
                          "config": cruns.get(name) or {},
                          "seeds": (doc.get("seeds") or {}).get(name) or {},
                          "engine": m.get("engine"), "wall_time_s": m.get("wall_time_s")}
        for entry in runs.values():
            if isinstance(shared, dict) and not (entry["config"] or {}).get("robot"):
                entry["config"] = dict(entry["config"], robot=shared)
        doc["runs"] = runs
        doc["kind"] = "reproduce"
    else:
        doc["runs"] = {}
    doc["format"], doc["format_version"] = FORMAT, 1
    return doc


#: the summary file of each other command's output directory -> (the
#: command, where its figures are): what :func:`load_run` says instead of
#: "not a result directory" when it is given one
OTHER_OUTPUTS = {
    "compare.json": ("compare", "its figures are overview.png and traces_<scenario>.png; "
                                "'lindelta compare CONFIG --out DIR' again redraws them and "
                                "keeps the runs already done"),
    "tune.json": ("tune", "its figure is convergence.png; to see a run with the tuned gains, "
                          "put best.toml's table in a config and run 'lindelta simulate' with "
                          "--plots"),
    "cycle.json": ("cycle", "its figures are cycle_vs_payload.png, cycle_forces.png and "
                            "cycle_sizing.png"),
    "workspace.json": ("workspace", "its figures are workspace_xy.png, workspace_xz.png and "
                                    "workspace_3d.png"),
    "calibration.json": ("calibrate", "its figure is residual_map.png"),
    "plan.json": ("calibrate --plan", "it is a plan of measurement poses (plan.md)"),
    "report.json": ("identify", "its figure is forces.png"),
    "excitation.json": ("excite", "its figure is excitation.png; 'lindelta simulate "
                                  "experiment.toml --out RUN --plots' in it runs the excitation"),
}


def load_run(result_dir) -> RunDir:
    """Read the results.json of a result directory.

    Parameters
    ----------
    result_dir : str or Path
        A directory written by ``lindelta simulate``, ``lindelta reproduce``
        or a sweep run (format version 2, or the unversioned layouts of
        lindelta 0.1).

    Returns
    -------
    RunDir

    Raises
    ------
    OutputError
        No such directory, no results.json, a file that is not JSON or not a
        lindelta results file, or a format version newer than this lindelta
        reads.
    """
    d = Path(result_dir)
    if not d.is_dir():
        raise OutputError(f"result directory {str(d)!r} does not exist" if not d.exists()
                          else f"{str(d)!r} is not a directory (expected a lindelta result "
                               f"directory)")
    path = d / "results.json"
    if not path.is_file() and (d / "sweep.json").is_file():
        return _load_sweep(d)
    if not path.is_file():
        for name, (command, figures) in OTHER_OUTPUTS.items():
            if (d / name).is_file():
                raise OutputError(
                    f"{str(d)!r} holds no results.json: it is the output of 'lindelta {command}' "
                    f"({name}), which keeps no time series of a run; {figures}")
        raise OutputError(f"{str(d)!r} holds no results.json: it is not a lindelta result "
                          f"directory (make one with 'lindelta reproduce' or 'lindelta simulate')")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise OutputError(f"cannot read {str(path)!r}: {exc}") from None
    if not isinstance(doc, dict):
        raise OutputError(f"{str(path)!r} is not a lindelta results file (not a JSON object)")
    version = doc.get("format_version")
    if version is None:
        doc = _upgrade(doc)
    elif not isinstance(version, int) or isinstance(version, bool) or version < 2:
        raise OutputError(f"{str(path)!r}: format_version {version!r} is not a version lindelta "
                          f"wrote (expected an integer >= 2, or none)")
    elif version > FORMAT_VERSION:
        raise OutputError(f"{str(path)!r} has format_version {version}; this lindelta reads up "
                          f"to {FORMAT_VERSION}: upgrade lindelta to read it")
    runs = doc.get("runs") if isinstance(doc.get("runs"), dict) else {}
    return RunDir(path=d, doc=doc, runs={str(k): Run(str(k), v, d, doc) for k, v in runs.items()
                                         if isinstance(v, dict)})


def _load_sweep(d: Path) -> RunDir:
    """A sweep directory as a :class:`RunDir` of kind "sweep": its runs.jsonl
    lines (run entries) by id, the first line of each id (as resuming does)."""
    try:
        sweep = json.loads((d / "sweep.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise OutputError(f"cannot read {str(d / 'sweep.json')!r}: {exc}") from None
    if not isinstance(sweep, dict) or "spec_hash" not in sweep:
        raise OutputError(f"{str(d / 'sweep.json')!r} is not a lindelta sweep file")
    version = sweep.get("run_format_version", 1)
    if isinstance(version, int) and version > FORMAT_VERSION:
        raise OutputError(f"{str(d)!r}: its runs have format_version {version}; this lindelta "
                          f"reads up to {FORMAT_VERSION}: upgrade lindelta to read it")
    runs = {}
    path = d / "runs.jsonl"
    if path.is_file():
        with open(path, encoding="utf-8", errors="replace") as fh:
            for line in fh:
                try:
                    rec = json.loads(line)
                except ValueError:  # a torn last line
                    continue
                if isinstance(rec, dict) and "id" in rec and str(rec["id"]) not in runs:
                    if "config" not in rec:  # a sweep of format 1: metrics only
                        rec = dict(rec, timeseries=None, config=None)
                    runs[str(rec["id"])] = Run(str(rec["id"]), rec, d)
    n_runs = sweep.get("n_runs")
    complete = (isinstance(n_runs, int) and len(runs) == n_runs
                and all(r.complete for r in runs.values()))
    base_plant = "?"
    for r in runs.values():
        base_plant = str((r.config.get("plant") or {}).get("type") or "?")
        if base_plant != "?":
            break
    doc = {"format": FORMAT, "format_version": FORMAT_VERSION, "kind": "sweep",
           "complete": complete, "status": "complete" if complete else "incomplete",
           "message": "" if complete else f"{sum(r.complete for r in runs.values())} of "
                                          f"{n_runs} runs complete",
           "plant": base_plant, "runs": {k: r.entry for k, r in runs.items()}, "sweep": sweep}
    return RunDir(path=d, doc=doc, runs=runs)


def plot_result(result, zoom=None, out=None, force: bool = False, experiment=None,
                name=None) -> dict:
    """:meth:`lindelta.simulation.SimResult.plot`: the figures of one run,
    dict name -> Figure; with ``out``, also written there as PNG files (an
    :class:`~lindelta.io.OutputDir`, as ``lindelta plot`` writes them)."""
    from . import plots as _plots

    d = describe(result, experiment, name)
    runs, info = {d["name"]: result}, _plots.plot_info(d)
    figs = _plots.figures(runs, info, zoom=zoom)
    if out is not None:
        from ..io import OutputDir

        od = OutputDir(out, force=force)
        try:
            paths = {n: od.file(f"{n}.png") for n in _plots.FIGURE_NAMES}
            od.start()
            for n, fig in figs.items():
                _plots.save(fig, paths[n])
            od.finish()
        except BaseException:
            od.abort()
            raise
    return figs


def plot_run(result_dir, out_dir=None, zoom=None, force: bool = False) -> list:
    """Draw the figures of a result directory (``lindelta plot``).

    Parameters
    ----------
    result_dir : str or Path
        Written by ``lindelta simulate`` or ``lindelta reproduce`` (read
        with :func:`lindelta.experiments.results.load_run`; a sweep's
        directory, which keeps no time series, is refused with the way out).
    out_dir : str or Path, optional
        Where to write ``trajectory.png``, ``joint_errors.png``,
        ``task_errors.png`` and ``forces.png`` (default: ``result_dir/figures``);
        an :class:`~lindelta.io.OutputDir` (refused if it holds results,
        unless ``force``).
    zoom : (t0, t1) s, None (the last 90 % of the runs) or False (no zoom column)
    force : bool

    Returns
    -------
    list of the paths written.

    Raises
    ------
    OutputError
        Not a result directory, a run whose time series is missing or
        damaged, or an output directory lindelta may not write.
    """
    from pathlib import Path

    from ..io import OutputDir
    from . import plots as _plots

    rd = load_run(result_dir)
    if rd.kind == "sweep":
        from ..errors import OutputError

        raise OutputError(f"{str(rd.path)!r} is a sweep: it keeps metrics, not time series "
                          f"(its figure is heatmap_rmse.png); to plot one of its runs, run that "
                          f"run's 'config' (a line of runs.jsonl) with 'lindelta simulate "
                          f"--plots'")
    if not rd.runs:
        from ..errors import OutputError

        raise OutputError(f"{str(rd.path)!r}: results.json records no run to plot")
    series = {name: run.load() for name, run in rd.runs.items()}
    out = OutputDir(Path(out_dir) if out_dir is not None else rd.path / "figures", force=force)
    paths = {n: out.file(f"{n}.png") for n in _plots.FIGURE_NAMES}
    out.start()
    written = _plots.draw_all(series, _plots.PlotInfo.from_run_dir(rd), paths.__getitem__,
                              zoom=zoom)
    out.finish()
    return written
