"""The paper's experiment (Section V) end to end: two runs, Table III, Figs. 4-7.

:func:`reproduce` runs computed torque and PID along the paper's helix
(Table II) from the paper's start state (at rest at (0, 0, z_min), 25 mm from
the reference in Y) for 10 s with a 1 kHz digital controller, on the
``"mujoco"`` plant (multibody) or the ``"rigid-rod"`` one (exact analytic).
Each run is :func:`lindelta.config.paper_experiment` built by
:func:`lindelta.config.build`, so it is exactly what its configuration says.
It writes into the output directory:

* ``results.json`` in the layout of every lindelta run (``docs/results.md``,
  :mod:`lindelta.experiments.results`, ``"kind": "reproduce"``): per run its
  metrics, resolved configuration (it loads with ``Experiment.from_dict``
  and reruns the same run), seeds and completeness, the authority on whether
  the runs finished; beside them the paper's Table III (``"paper"``), the
  same runs on the rigid-rod plant (``"reference_plant"``, when the main
  plant is MuJoCo), provenance and the time spent (``"timing_s"``);
* ``table3_rmse.md``: our Table III beside the paper's, with ratios;
* ``fig4_trajectory.png`` ... ``fig7_forces.png``: the figures of
  :mod:`lindelta.experiments.plots` under the paper's figure numbers;
* ``timeseries_ctc.csv``, ``timeseries_pid.csv``.

The controller's model is the paper's mass-split model (w = 0.5); the
simulated plant is never that model, as in the paper (docs/conventions.md).
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from ..config import build, paper_experiment
from ..errors import ParameterError, SimulationError
from ..io import OutputDir, atomic_write_text
from ..plants import PLANTS
from ..simulation import simulate
from . import plots
from .metrics import PAPER_TABLE3, run_metrics
from .outputs import write_timeseries_csv
from .results import results_document, run_entry, write_results

#: The paper's two runs, in the order they are simulated. Their values
#: (Tables I-II, gains, timing, start) come from
#: :func:`lindelta.config.paper_experiment`, the one place that holds them.
RUNS = ("ctc", "pid")

#: File name and title prefix of each figure of :mod:`.plots`: the paper's numbers.
PAPER_FIGURES = {"trajectory": ("fig4_trajectory.png", "Fig. 4  "),
                 "joint_errors": ("fig5_joint_errors.png", "Fig. 5  "),
                 "task_errors": ("fig6_task_errors.png", "Fig. 6  "),
                 "forces": ("fig7_forces.png", "Fig. 7  ")}
#: The zoom window of the time plots, s: after the start transient of the
#: paper's 25 mm start error, to the end of its 10 s run.
PAPER_ZOOM = (1.0, 10.0)

OUTPUT_FILES = ("results.json", "table3_rmse.md",
                *(f for f, _ in PAPER_FIGURES.values()),
                "timeseries_ctc.csv", "timeseries_pid.csv")


def plant_label(name) -> str:
    """The registered plant's ``label`` ("MuJoCo multibody"), or the name."""
    cls = PLANTS.get(name)
    return cls.label if cls is not None else str(name)


def paper_experiments(plant: str = "mujoco", plant_options: dict | None = None) -> dict:
    """The paper's two runs as validated experiments.

    Parameters
    ----------
    plant : "mujoco" or "rigid-rod"
    plant_options : dict, optional
        Options of the plant, applied as ``plant.<key>`` overrides (validated
        like an experiment file's ``[plant]`` table).

    Returns
    -------
    dict
        ``{"ctc": Experiment, "pid": Experiment}`` from
        :func:`lindelta.config.paper_experiment`.

    Raises
    ------
    ParameterError
        Unknown plant name.
    ConfigError
        A bad plant option.
    """
    if plant not in PLANTS:
        raise ParameterError(f"unknown plant {plant!r}; allowed: {', '.join(PLANTS)}")
    out = {}
    for name in RUNS:
        exp = paper_experiment(name, plant=plant)
        if plant_options:
            exp = exp.with_overrides({f"plant.{k}": v for k, v in plant_options.items()})
        out[name] = exp
    return out


def paper_config(plant: str = "mujoco", plant_options: dict | None = None) -> dict:
    """The paper's two runs as plain data: ``{"runs": {"ctc": cfg, "pid": cfg}}``.

    Each ``cfg`` is the run's resolved configuration (``Experiment.resolved``):
    it loads again with :meth:`lindelta.config.Experiment.from_dict` (or, as
    TOML, with ``lindelta simulate``) to the same run.
    """
    exps = paper_experiments(plant, plant_options)
    return {"runs": {name: exp.resolved for name, exp in exps.items()}}


def _say(progress, msg):
    if progress:
        print(msg, file=sys.stderr, flush=True)


def reproduce(out_dir, plant: str = "mujoco", force: bool = False, progress: bool = True,
              plant_options: dict | None = None) -> dict:
    """Run the paper's CTC and PID experiments on ``plant`` and write every output.

    Both runs are :func:`lindelta.config.paper_experiment` experiments, built
    with :func:`lindelta.config.build`; results.json records each one's
    resolved configuration under ``["runs"][name]["config"]``.

    Parameters
    ----------
    out_dir : str or Path
        Output directory (created; refused if it already holds results,
        unless ``force``; lindelta never deletes files it did not write).
    plant : "mujoco" or "rigid-rod"
    force : bool
        Overwrite lindelta's own files in a directory that already has results.
    progress : bool
        Report each step on stderr.
    plant_options : dict, optional
        Options of the plant (as in an experiment's ``[plant]`` table).

    Returns
    -------
    dict
        The content of ``results.json``.

    Raises
    ------
    ParameterError, ConfigError
        Unknown plant or bad plant option, before anything is written.
    SimulationError
        When a run stops early; what was simulated is saved first and marked
        ``"complete": false`` in results.json.
    """
    t_start = time.perf_counter()
    plant_options = dict(plant_options or {})
    exps = paper_experiments(plant, plant_options)
    # build the first run up front: a plant that cannot be built fails before
    # anything is written
    built = {"ctc": build(exps["ctc"])}
    out = OutputDir(out_dir, force=force)
    for name in OUTPUT_FILES:  # a name taken by a user's file is refused before running
        out.file(name)
    out.start()
    configs = {name: exp.resolved for name, exp in exps.items()}
    extra = {"paper": PAPER_TABLE3, "plant_settings": built["ctc"][0].settings(),
             "plant_options": plant_options}
    runs = {}
    timing = {"simulation": 0.0, "reference_plant": 0.0, "figures": 0.0}
    # a stale results.json from an earlier run must not look complete meanwhile
    write_results(out.file("results.json"),
                  results_document("reproduce", runs, plant, False, "running", **extra))

    sims = {}
    failure = None
    for name in RUNS:
        pl, ctrl, traj, kwargs = built.get(name) or build(exps[name])
        _say(progress, f"lindelta reproduce: {name.upper()} on the {plant} plant "
                       f"({kwargs['duration']:g} s at {kwargs['control_rate']:g} Hz)...")
        t0 = time.perf_counter()
        try:
            res = simulate(pl, ctrl, traj, **kwargs)
        except SimulationError as exc:
            res = exc.result
            failure = exc
        wall = time.perf_counter() - t0
        timing["simulation"] += wall
        if res is not None:
            sims[name] = res
            csv = f"timeseries_{name}.csv"
            runs[name] = run_entry(res, configs[name], csv, wall_time_s=wall)
            write_timeseries_csv(out.file(csv), res, run=name, plant=plant)
        if failure is not None:
            _say(progress, f"lindelta reproduce: {name.upper()} run stopped: {failure}")
            break
        _say(progress, f"  done in {wall:.2f} s")

    if failure is None and plant != "rigid-rod":
        # the analytic exact model beside the multibody one: how much of the
        # result is the plant (rod spin inertia, constraint compliance,
        # discretisation) and how much the controller
        t0 = time.perf_counter()
        extra["reference_plant"] = _reference_plant_runs(sims, progress)
        timing["reference_plant"] = time.perf_counter() - t0

    if sims:
        _say(progress, "lindelta reproduce: figures...")
        t0 = time.perf_counter()
        info = plots.PlotInfo.from_configs({n: configs[n] for n in sims})
        plots.draw_all(sims, info, lambda n: out.file(PAPER_FIGURES[n][0]), zoom=PAPER_ZOOM,
                       title_prefix={n: v[1] for n, v in PAPER_FIGURES.items()})
        timing["figures"] = time.perf_counter() - t0
    complete = failure is None and all(runs.get(n, {}).get("complete", False) for n in RUNS)
    timing["total"] = time.perf_counter() - t_start
    results = results_document(
        "reproduce", runs, plant, complete,
        "complete" if complete else f"incomplete: {failure}",
        "" if complete else str(failure or "a run is incomplete"),
        timing_s=timing, wall_time_s=timing["total"], **extra)
    atomic_write_text(out.file("table3_rmse.md"), markdown_table(table_results(results)))
    write_results(out.file("results.json"), results)
    if failure is not None:
        # RUNNING stays: the directory is visibly incomplete
        raise failure
    out.finish()
    _say(progress, f"lindelta reproduce: wrote {len(OUTPUT_FILES)} files to {out.path} "
                   f"in {results['wall_time_s']:.1f} s")
    return results


def _reference_plant_runs(sims, progress) -> dict:
    """The paper's two runs on the rigid-rod plant, with the largest difference
    of the platform path from the main plant's run."""
    exps = paper_experiments("rigid-rod")
    ref = {"plant": "rigid-rod", "runs": {}}
    _say(progress, "lindelta reproduce: the same runs on the rigid-rod plant, for comparison...")
    for name in RUNS:
        pl, ctrl, traj, kwargs = build(exps[name])
        t0 = time.perf_counter()
        res = simulate(pl, ctrl, traj, **kwargs)
        m = run_metrics(res)
        m["max_platform_difference_m"] = float(np.abs(res.p - sims[name].p).max())
        ref["runs"][name] = run_entry(res, exps[name].resolved, timeseries=None,
                                      wall_time_s=time.perf_counter() - t0, metrics=m)
    return ref


def table_results(results):
    """The results to tabulate: the main plant, then the reference plant if run."""
    if "reference_plant" in results:
        ref = dict(results["reference_plant"], lindelta_version=results["lindelta_version"],
                   paper=results["paper"])
        return [results, ref]
    return results


# --------------------------------------------------------------------------- #
def _fmt(x) -> str:
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.4e}"


def _ratio(ours, paper) -> str:
    if ours is None or paper in (None, 0) or (isinstance(ours, float) and math.isnan(ours)):
        return "n/a"
    return f"{ours / paper:.2f}"


def _rows(results_list):
    """(controller, axis, [ours per result], paper) rows of Table III."""
    paper = results_list[0].get("paper", PAPER_TABLE3)
    rows = []
    for run in ("pid", "ctc"):
        for ax in ("x", "y", "z"):
            ours = [_metrics(r, run).get("rmse_m", {}).get(ax) for r in results_list]
            rows.append((run.upper(), ax.upper(), ours, paper.get(run, {}).get("rmse_m", {}).get(ax)))
    return rows


def _metrics(results: dict, run: str) -> dict:
    """The metrics of ``run`` in a results document (empty if not run)."""
    entry = (results.get("runs") or {}).get(run) or {}
    return entry.get("metrics") or {}


def _g(x) -> str:
    """A number as %g; anything else (a gain given per axis) as is."""
    return f"{x:g}" if isinstance(x, (int, float)) and not isinstance(x, bool) else str(x)


def _described(results_list):
    """(simulation, CTC controller, PID controller) tables of the runs tabulated:
    from the results' recorded configurations, else the paper's."""
    runs = {n: (results_list[0].get("runs", {}).get(n) or {}).get("config") for n in RUNS}
    if not all(isinstance(c, dict) and c for c in runs.values()):
        runs = paper_config("rigid-rod")["runs"]
    return runs["ctc"]["simulation"], runs["ctc"]["controller"], runs["pid"]["controller"]


def _as_list(results):
    return list(results) if isinstance(results, (list, tuple)) else [results]


def _notes(results_list):
    notes = []
    for r in results_list:
        for run, entry in r.get("runs", {}).items():
            m = entry.get("metrics") or {}
            if not entry.get("complete", True):
                notes.append(f"{run.upper()} on the {r.get('plant')} plant is INCOMPLETE: "
                             f"{entry.get('message', '')}")
            for key in ("max_constraint_residual_m", "max_platform_tilt_rad",
                        "max_platform_difference_m"):
                if isinstance(m.get(key), (int, float)):
                    notes.append(f"{run.upper()} on the {r.get('plant')} plant: {key} = "
                                 f"{m[key]:.3g}")
        missing = [n for n in RUNS if n not in r.get("runs", {})]
        if missing:
            notes.append(f"not run on the {r.get('plant')} plant: "
                         + ", ".join(n.upper() for n in missing))
    return notes


def format_table(results) -> str:
    """Table III as plain text for the terminal: ours beside the paper's, with ratios.

    Parameters
    ----------
    results : dict or list of dict
        One results dict (as returned by :func:`reproduce`) or several (one
        per plant), shown side by side.
    """
    rl = _as_list(results)
    heads = ["controller", "axis"]
    for r in rl:
        heads += [f"lindelta {r.get('plant')} (m)", "ours/paper"]
    heads.append("paper (m)")
    body = []
    for ctrl, ax, ours, paper in _rows(rl):
        row = [ctrl, ax]
        for o in ours:
            row += [_fmt(o), _ratio(o, paper)]
        row.append(_fmt(paper))
        body.append(row)
    widths = [max(len(h), *(len(b[k]) for b in body)) for k, h in enumerate(heads)]
    line = lambda cells: "  ".join(c.rjust(w) if k >= 2 else c.ljust(w)  # noqa: E731
                                   for k, (c, w) in enumerate(zip(cells, widths)))
    d, _, _ = _described(rl)
    out = [f"Table III: RMSE of the platform position over the {_g(d['duration'])} s run (m)",
           line(heads), line(["-" * w for w in widths])]
    for k, b in enumerate(body):
        if k == 3:
            out.append("")
        out.append(line(b))
    out += _notes(rl)
    return "\n".join(out) + "\n"


def markdown_table(results) -> str:
    """Table III in Markdown: ours (per plant) beside the paper's, with ratios."""
    rl = _as_list(results)
    d, c, p = _described(rl)
    plants_txt = ", ".join(f"{plant_label(r.get('plant'))} plant "
                           f"(`{r.get('plant')}`)" for r in rl)
    lines = [
        "# Table III: RMSE of the platform position (m)",
        "",
        f"Reproduced by lindelta {rl[0].get('lindelta_version')} on the {plants_txt}, "
        f"beside the paper's Table III (Simscape Multibody plant). RMSE over the whole "
        f"{_g(d['duration'])} s run at {_g(d['control_rate'] / 1000)} kHz, the 25 mm start "
        f"error in Y included. Controllers: CTC with the paper's {c['model']} model "
        f"(w = {_g(c.get('w'))}, Kp = {_g(c['kp'])}, Kv = {_g(c['kv'])}); PID "
        f"(Kp = {_g(p['kp'])}, Ki = {_g(p['ki'])}, Kd = {_g(p['kd'])}).",
        "",
    ]
    head = "| Controller | Axis |"
    sep = "|---|---|"
    for r in rl:
        head += f" lindelta, {r.get('plant')} (m) | ours / paper |"
        sep += "---:|---:|"
    head += " paper (m) |"
    sep += "---:|"
    lines += [head, sep]
    for ctrl, ax, ours, paper in _rows(rl):
        row = f"| {ctrl} | {ax} |"
        for o in ours:
            row += f" {_fmt(o)} | {_ratio(o, paper)} |"
        row += f" {_fmt(paper)} |"
        lines.append(row)
    notes = _notes(rl)
    if notes:
        lines += [""] + [f"- {n}" for n in notes]
    return "\n".join(lines) + "\n"
