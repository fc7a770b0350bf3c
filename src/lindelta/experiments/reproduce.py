"""The paper's experiment (Section V) end to end: two runs, Table III, Figs. 4-7.

:func:`reproduce` runs computed torque and PID along the paper's helix
(Table II) from the SPEC's start state (at rest at (0, 0, z_min), 25 mm from
the reference in Y) for 10 s with a 1 kHz digital controller, on a plant built
by :func:`lindelta.plants.make_plant` (``"mujoco"``, the multibody plant, or
``"rigid-rod"``, the exact analytic one), and writes into the output
directory:

* ``results.json``: metrics of both runs, the paper's Table III, provenance
  and the full resolved configuration; its ``"complete"`` flags are the
  authority on whether the runs finished;
* ``table3_rmse.md``: our Table III beside the paper's, with ratios;
* ``fig4_trajectory.png`` ... ``fig7_forces.png``;
* ``timeseries_ctc.csv``, ``timeseries_pid.csv``.

The controller's model is the paper's mass-split model (w = 0.5); the
simulated plant is never that model, as in the paper (SPEC.md).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time

import numpy as np
from pathlib import Path

from ..controllers import PID, ComputedTorque
from ..dynamics import MassSplitModel
from ..errors import SimulationError
from ..io import OutputDir, atomic_write_json, atomic_write_text
from ..params import RobotParams
from ..plants import make_plant
from ..simulation import simulate
from ..trajectories import Helix
from . import plots
from .metrics import PAPER_TABLE3, run_metrics
from .outputs import provenance, write_timeseries_csv

#: The paper's experiment (Section V, Table II; SPEC.md).
DURATION_S = 10.0
CONTROL_RATE_HZ = 1000.0
START = "paper"
CTC_GAINS = {"kp": 1500.0, "kv": 200.0}
CTC_MODEL = {"name": "mass-split", "w": 0.5}
PID_GAINS = {"kp": 2500.0, "ki": 200.0, "kd": 350.0}
RUNS = ("ctc", "pid")

OUTPUT_FILES = ("results.json", "table3_rmse.md", "fig4_trajectory.png",
                "fig5_joint_errors.png", "fig6_task_errors.png", "fig7_forces.png",
                "timeseries_ctc.csv", "timeseries_pid.csv")

PLANT_LABEL = {"mujoco": "MuJoCo multibody", "rigid-rod": "analytic rigid-rod"}


def paper_config(robot: RobotParams | None = None, trajectory: Helix | None = None) -> dict:
    """The paper's two runs as plain data (robot, trajectory, controllers, timing)."""
    robot = robot or RobotParams.paper()
    trajectory = trajectory or Helix.paper()
    return {
        "robot": robot.to_dict(),
        "trajectory": {"type": "helix", **dataclasses.asdict(trajectory)},
        "controllers": {
            "ctc": {"type": "computed-torque", **CTC_GAINS, "model": dict(CTC_MODEL),
                    "force_limit_n": None},
            "pid": {"type": "pid", **PID_GAINS, "force_limit_n": None},
        },
        "control_rate_hz": CONTROL_RATE_HZ,
        "duration_s": DURATION_S,
        "start": START,
        "sensor": "ideal",
    }


def _controllers(robot):
    return {
        "ctc": ComputedTorque(MassSplitModel(robot, CTC_MODEL["w"]), CTC_GAINS["kp"],
                              CTC_GAINS["kv"]),
        "pid": PID(PID_GAINS["kp"], PID_GAINS["ki"], PID_GAINS["kd"]),
    }


def _say(progress, msg):
    if progress:
        print(msg, file=sys.stderr, flush=True)


def reproduce(out_dir, plant: str = "mujoco", force: bool = False, progress: bool = True,
              plant_options: dict | None = None) -> dict:
    """Run the paper's CTC and PID experiments on ``plant`` and write every output.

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
        Keyword options of the plant (``make_plant(plant, robot, **options)``).

    Returns
    -------
    dict
        The content of ``results.json``.

    Raises
    ------
    SimulationError
        When a run stops early; what was simulated is saved first and marked
        ``"complete": false`` in results.json.
    """
    t_start = time.perf_counter()
    robot = RobotParams.paper()
    trajectory = Helix.paper()
    plant_options = dict(plant_options or {})
    # build one plant up front: an unknown plant name or bad option fails before
    # anything is written
    plants = {"ctc": make_plant(plant, robot, **plant_options)}
    out = OutputDir(out_dir, force=force)
    out.start()
    config = paper_config(robot, trajectory)
    config["plant"] = plants["ctc"].settings()
    config["plant_options"] = plant_options
    results = {
        "lindelta_version": provenance()["lindelta"],
        "plant": plant,
        "complete": False,
        "status": "running",
        "runs": {},
        "paper": PAPER_TABLE3,
        "provenance": provenance(),
        "config": config,
    }
    # a stale results.json from an earlier run must not look complete meanwhile
    atomic_write_json(out.file("results.json"), results)

    sims = {}
    ctrls = _controllers(robot)
    failure = None
    for name in RUNS:
        pl = plants.get(name) or make_plant(plant, robot, **plant_options)
        _say(progress, f"lindelta reproduce: {name.upper()} on the {plant} plant "
                       f"({DURATION_S:g} s at {CONTROL_RATE_HZ:g} Hz)...")
        t0 = time.perf_counter()
        try:
            res = simulate(pl, ctrls[name], trajectory, DURATION_S,
                           control_rate=CONTROL_RATE_HZ, start=START)
        except SimulationError as exc:
            res = exc.result
            failure = exc
        wall = time.perf_counter() - t0
        if res is not None:
            sims[name] = res
            m = run_metrics(res)
            m["engine"] = res.meta.get("engine")
            m["wall_time_s"] = wall
            results["runs"][name] = m
            write_timeseries_csv(out.file(f"timeseries_{name}.csv"), res, run=name, plant=plant)
        if failure is not None:
            _say(progress, f"lindelta reproduce: {name.upper()} run stopped: {failure}")
            break
        _say(progress, f"  done in {wall:.2f} s")

    if failure is None and plant != "rigid-rod":
        # the analytic exact model beside the multibody one: how much of the
        # result is the plant (rod spin inertia, constraint compliance,
        # discretisation) and how much the controller
        results["reference_plant"] = _reference_plant_runs(robot, trajectory, sims, progress)

    if sims:
        _say(progress, "lindelta reproduce: figures...")
        for fname, func in plots.FIGURES.items():
            fig = func(sims, plant=plant)
            plots.save(fig, out.file(fname))
    results["complete"] = failure is None and all(
        results["runs"].get(n, {}).get("complete", False) for n in RUNS)
    results["status"] = "complete" if results["complete"] else f"incomplete: {failure}"
    results["wall_time_s"] = time.perf_counter() - t_start
    atomic_write_text(out.file("table3_rmse.md"), markdown_table(table_results(results)))
    atomic_write_json(out.file("results.json"), results)
    if failure is not None:
        # RUNNING stays: the directory is visibly incomplete
        raise failure
    out.finish()
    _say(progress, f"lindelta reproduce: wrote {len(OUTPUT_FILES)} files to {out.path} "
                   f"in {results['wall_time_s']:.1f} s")
    return results


def _reference_plant_runs(robot, trajectory, sims, progress) -> dict:
    """The paper's two runs on the rigid-rod plant, with the largest difference
    of the platform path from the main plant's run."""
    ref = {"plant": "rigid-rod", "runs": {}}
    ctrls = _controllers(robot)
    _say(progress, "lindelta reproduce: the same runs on the rigid-rod plant, for comparison...")
    for name in RUNS:
        res = simulate(make_plant("rigid-rod", robot), ctrls[name], trajectory, DURATION_S,
                       control_rate=CONTROL_RATE_HZ, start=START)
        m = run_metrics(res)
        m["max_platform_difference_m"] = float(np.abs(res.p - sims[name].p).max())
        ref["runs"][name] = m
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
            ours = [r.get("runs", {}).get(run, {}).get("rmse_m", {}).get(ax) for r in results_list]
            rows.append((run.upper(), ax.upper(), ours, paper.get(run, {}).get("rmse_m", {}).get(ax)))
    return rows


def _as_list(results):
    return list(results) if isinstance(results, (list, tuple)) else [results]


def _notes(results_list):
    notes = []
    for r in results_list:
        for run, m in r.get("runs", {}).items():
            if not m.get("complete", True):
                notes.append(f"{run.upper()} on the {r.get('plant')} plant is INCOMPLETE: "
                             f"{m.get('message', '')}")
            for key in ("max_constraint_residual_m", "max_platform_tilt_rad",
                        "max_platform_difference_m"):
                if key in m:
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
    out = ["Table III: RMSE of the platform position over the 10 s run (m)",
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
    plants_txt = ", ".join(f"{PLANT_LABEL.get(r.get('plant'), r.get('plant'))} plant "
                           f"(`{r.get('plant')}`)" for r in rl)
    lines = [
        "# Table III: RMSE of the platform position (m)",
        "",
        f"Reproduced by lindelta {rl[0].get('lindelta_version')} on the {plants_txt}, "
        f"beside the paper's Table III (Simscape Multibody plant). RMSE over the whole "
        f"10 s run at 1 kHz, the 25 mm start error in Y included. Controllers: CTC with the "
        f"paper's mass-split model (w = 0.5, Kp = 1500, Kv = 200); PID (Kp = 2500, "
        f"Ki = 200, Kd = 350).",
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
