"""Results as objects: SimResult.save writes the directory `lindelta simulate`
writes (file for file), SimResult.plot draws its figures without writing,
and a run read back with load_run saves and draws itself again with the
same metrics."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from cli_common import run

import lindelta as ld
from lindelta.config import load_experiment, run_experiment
from lindelta.errors import OutputError, SimulationError
from lindelta.experiments.plots import FIGURE_NAMES
from lindelta.experiments.results import load_run
from lindelta.io import MARKER, read_marker
from lindelta.plants import make_plant

PAPER_TOML = """
[controller]
type = "ctc"
kp = 1500.0
kv = 200.0

[plant]
type = "rigid-rod"

[simulation]
duration = 0.4
"""

PRINTER_TOML = """
description = "a printer-sized robot"
[robot]
a = 0.12
c = 0.02
d = 0.03
L = 0.25
z_min = 0.25
z_max = 0.45
m_p = 0.1
m_s = 0.15
m_l = 0.02
gravity = [0.0, 0.0, -9.81]
rod_radius = 0.003
parallelogram_width = 0.04

[trajectory]
type = "hold"
point = [0.01, 0.0, 0.3]

[controller]
type = "pid"
kp = 2500.0
ki = 200.0
kd = 350.0

[plant]
type = "rigid-rod"

[simulation]
duration = 0.3
start = [0.0, 0.0, 0.3]
"""

#: stops early: a weak PID starting on the point sags out of a 0.1-mm bound
STOPPING_TOML = (PRINTER_TOML.replace("start = [0.0, 0.0, 0.3]",
                                      "start = [0.01, 0.0, 0.3]\nmax_tracking_error = 1e-4")
                 .replace("kp = 2500.0\nki = 200.0\nkd = 350.0", "kp = 5.0\nki = 0.0\nkd = 0.0"))

CONFIGS = {"paper": PAPER_TOML, "printer": PRINTER_TOML}


def _timeless(doc: dict) -> dict:
    """results.json without what differs from one writing to the next: the
    time it was written and the wall time of the simulation."""
    doc = json.loads(json.dumps(doc))
    doc["provenance"].pop("created_utc")
    for entry in doc["runs"].values():
        entry.pop("wall_time_s")
    return doc


def _files(d) -> dict:
    """name -> bytes of every file of a result directory but the manifest
    (which names the writing command: 'simulate' or 'python')."""
    return {p.name: p.read_bytes() for p in sorted(d.iterdir()) if p.name != MARKER}


def _same_directory(a, b):
    fa, fb = _files(a), _files(b)
    assert sorted(fa) == sorted(fb)
    for name in fa:
        if name == "results.json":
            assert _timeless(json.loads(fa[name])) == _timeless(json.loads(fb[name]))
        else:
            assert fa[name] == fb[name], name
    assert sorted(read_marker(a)) == sorted(read_marker(b))


@pytest.mark.parametrize("robot", list(CONFIGS))
@pytest.mark.parametrize("plots", [False, True], ids=["data", "plots"])
def test_save_writes_what_simulate_writes(tmp_path, capsys, robot, plots):
    cfg = tmp_path / f"{robot}.toml"
    cfg.write_text(CONFIGS[robot])
    code, _, err = run(capsys, ["simulate", cfg, "--out", tmp_path / "cli"]
                       + (["--plots"] if plots else []))
    assert code == 0, err
    res = run_experiment(load_experiment(cfg))
    assert res.experiment is not None                   # the result knows its experiment
    doc = res.save(tmp_path / "api", plots=plots)
    _same_directory(tmp_path / "cli", tmp_path / "api")
    names = set(_files(tmp_path / "api"))
    assert names == {"results.json", "timeseries.csv"} | (
        {f"{n}.png" for n in FIGURE_NAMES} if plots else set())
    assert doc["runs"][res.experiment.resolved["controller"]["type"]]["config"] == \
        res.experiment.resolved


def test_save_of_a_run_that_stopped_early(tmp_path, capsys):
    cfg = tmp_path / "stop.toml"
    cfg.write_text(STOPPING_TOML)
    code, _, err = run(capsys, ["simulate", cfg, "--out", tmp_path / "cli"])
    assert code == 1 and "marked incomplete" in err
    with pytest.raises(SimulationError) as info:
        run_experiment(load_experiment(cfg))
    doc = info.value.result.save(tmp_path / "api")
    assert doc["complete"] is False and "tracking" in doc["message"]
    _same_directory(tmp_path / "cli", tmp_path / "api")


def test_save_keeps_what_is_not_its_own(tmp_path):
    res = run_experiment(load_experiment_text(tmp_path, PAPER_TOML))
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match="not empty"):
        res.save(tmp_path / "busy")
    assert sorted(p.name for p in (tmp_path / "busy").iterdir()) == ["notes.txt"]
    res.save(tmp_path / "run")
    with pytest.raises(OutputError, match="already holds lindelta results"):
        res.save(tmp_path / "run")
    (tmp_path / "run" / "trajectory.png").write_text("not lindelta's")  # a file in the way
    with pytest.raises(OutputError, match="lindelta did not write it"):
        res.save(tmp_path / "run", force=True, plots=True)
    assert (tmp_path / "run" / "trajectory.png").read_text() == "not lindelta's"
    assert not (tmp_path / "run" / "RUNNING").exists()
    (tmp_path / "run" / "trajectory.png").unlink()
    res.save(tmp_path / "run", force=True, plots=True)   # replaces its own files
    assert read_marker(tmp_path / "run")["results.json"] == "python"
    res.save(tmp_path / "run", force=True)               # and removes its old figures
    assert not (tmp_path / "run" / "forces.png").exists()


def load_experiment_text(d, text):
    cfg = d / "cfg.toml"
    cfg.write_text(text)
    return load_experiment(cfg)


def test_plot_draws_without_writing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = run_experiment(load_experiment_text(tmp_path, PRINTER_TOML))
    figs = res.plot()
    assert list(figs) == list(FIGURE_NAMES)
    from matplotlib.figure import Figure

    assert all(isinstance(f, Figure) for f in figs.values())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cfg.toml"]
    title = figs["task_errors"].texts[-1].get_text()       # the subtitle: the run's own
    assert "hold trajectory" in title and "rigid-rod plant" in title and "-Z" in title
    # the figures drawn one by one are those simulate --plots writes
    res.save(tmp_path / "saved", plots=True)
    res.plot(out=tmp_path / "drawn")
    for n in FIGURE_NAMES:
        assert (tmp_path / "drawn" / f"{n}.png").read_bytes() == \
            (tmp_path / "saved" / f"{n}.png").read_bytes(), n


def test_a_result_of_simulate_saves_itself(tmp_path):
    """Without an experiment: what the result's meta knows (the robot, the
    plant, the trajectory and the controller's type)."""
    from lindelta.params import RobotParams

    robot = RobotParams(a=0.12, c=0.02, d=0.03, L=0.25, z_min=0.25, z_max=0.45, m_p=0.1,
                        m_s=0.15, m_l=0.02, gravity=(0, 0, -9.81), rod_radius=0.003,
                        parallelogram_width=0.04)
    res = ld.simulate(make_plant("rigid-rod", robot), ld.PID(2500.0, 200.0, 350.0),
                      ld.Hold([0.01, 0.0, 0.3]), 0.2, start=[0.0, 0.0, 0.3])
    doc = res.save(tmp_path / "run", plots=True)
    assert list(doc["runs"]) == ["pid"] and doc["plant"] == "rigid-rod"
    rd = load_run(tmp_path / "run")
    assert rd.run().robot == robot and rd.run().labels()["trajectory"] == "hold"
    assert rd.run().metrics["rmse_m"] == ld.experiments.metrics.run_metrics(res)["rmse_m"]


@pytest.mark.parametrize("robot", list(CONFIGS))
def test_a_loaded_run_saves_and_draws_itself(tmp_path, capsys, robot):
    cfg = tmp_path / "cfg.toml"
    cfg.write_text(CONFIGS[robot])
    assert run(capsys, ["simulate", cfg, "--out", tmp_path / "a", "--plots"])[0] == 0
    series = load_run(tmp_path / "a").run().load()
    figs = series.plot()
    assert list(figs) == list(FIGURE_NAMES)
    series.save(tmp_path / "b", plots=True)
    a = json.loads((tmp_path / "a" / "results.json").read_text())
    b = json.loads((tmp_path / "b" / "results.json").read_text())
    name = next(iter(a["runs"]))
    assert b["runs"][name]["metrics"] == a["runs"][name]["metrics"]
    assert _timeless(b)["runs"] == {name: {k: v for k, v in a["runs"][name].items()
                                           if k != "wall_time_s"}}
    assert b["source"] == a["source"] and b["warnings"] == a["warnings"]
    assert b["runs"][name]["wall_time_s"] == a["runs"][name]["wall_time_s"]
    assert (tmp_path / "b" / "timeseries.csv").read_bytes() == \
        (tmp_path / "a" / "timeseries.csv").read_bytes()
    # the metrics of the samples read back are the recorded ones but for the
    # CSV's 12 digits: at most 5e-13 m on each position (under 1 m) and its
    # reference, so at most 1e-12 m on each error and on its RMS
    again = ld.experiments.metrics.run_metrics(series)
    for ax in "xyz":
        assert again["rmse_m"][ax] == pytest.approx(a["runs"][name]["metrics"]["rmse_m"][ax],
                                                    rel=0, abs=1e-12)
    # and it draws what `lindelta plot` draws of the directory (the same samples)
    assert run(capsys, ["plot", tmp_path / "a", "--out", tmp_path / "figs"])[0] == 0
    drawn = _files(tmp_path / "figs")
    assert all(_files(tmp_path / "b")[f"{n}.png"] == drawn[f"{n}.png"] for n in FIGURE_NAMES)


def test_importing_lindelta_imports_no_writer_and_no_matplotlib():
    code = ("import sys, lindelta; r = lindelta.SimResult; "
            "print(sorted(m for m in ('matplotlib', 'lindelta.experiments', "
            "'lindelta.experiments.results', 'lindelta.experiments.plots') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_save_refuses_an_output_path_that_is_a_file(tmp_path):
    res = ld.SimResult(t=np.zeros(1), q=np.zeros((1, 3)), qd=np.zeros((1, 3)),
                       q_ref=np.zeros((1, 3)), qd_ref=np.zeros((1, 3)), qdd_ref=np.zeros((1, 3)),
                       p=np.zeros((1, 3)), p_ref=np.zeros((1, 3)), f=np.zeros((1, 3)))
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError, match="exists and is not a directory"):
        res.save(tmp_path / "f")
