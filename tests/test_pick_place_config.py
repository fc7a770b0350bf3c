"""The pick-and-place cycle of an experiment file (issue 11, item 3): with
its size left out it is the vendors' 25/305/25 mm cycle, scaled down with a
warning where the workspace is smaller, by the same rule (the same function)
as ``lindelta cycle``; the warning reaches the CLI user and results.json,
and the resolved config reruns to the same result. A size given is taken as
given and refused, naming the key, where it does not fit."""

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import lindelta as ld
from lindelta.cli import main
from lindelta.config import Experiment, run_experiment
from lindelta.cycle import read_robot_file
from lindelta.errors import ConfigError
from lindelta.experiments.outputs import read_timeseries_csv
from lindelta.motion import FIT_MARGIN, fit_pick_place
from lindelta.trajectories import TRAJECTORIES

ROOT = Path(__file__).resolve().parents[1]
PAPER = ld.RobotParams.paper()
#: the printer of examples/printer_delta.toml, with its stroke, joint ranges, rails
PRINTER = read_robot_file(ROOT / "examples" / "printer_delta.toml")[0]
PickPlace = TRAJECTORIES["pick_place"]


def _config(robot, traj, duration=1.0):
    return {"robot": robot.to_dict(), "trajectory": {"type": "pick_place", **traj},
            "controller": {"type": "ctc", "model": "rigid-rod", "kp": 1500.0, "kv": 200.0},
            "plant": {"type": "rigid-rod"},
            "simulation": {"duration": duration, "start": "reference"}}


def _up(robot):
    return (-robot.g / np.linalg.norm(robot.g)).tolist()


def _corners(traj):
    return traj.motion.moves[0].path.points


def test_on_the_paper_robot_the_full_cycle_runs_at_the_centre():
    """The paper's robot (inscribed cylinder of radius 168 mm, the "0.17 m
    disc"): the whole 25/305/25 mm cycle about the axis, no warning."""
    exp = Experiment.from_dict(_config(PAPER, {"center": [0.0, 0.0, 0.5966], "up": _up(PAPER),
                                               "v_max": 1.0, "a_max": 10.0}))
    assert exp.warnings == ()
    tr = exp.resolved["trajectory"]
    assert tr["span"] is None and tr["height_up"] is None      # the default size, as given
    path = exp.trajectory.motion.moves[0].path
    assert math.isclose(np.linalg.norm(path.points[2] - path.points[1]), 0.305)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _, info = fit_pick_place(PAPER, center=[0.0, 0.0, 0.5966])
    np.testing.assert_array_equal(_corners(exp.trajectory), info["points_m"])
    res = run_experiment(exp)
    assert res.complete and np.abs(res.p - res.p_ref).max() < 2e-4


def test_off_the_axis_the_paper_robot_scales_it_as_the_cycle_command_does():
    centre = [0.05, 0.0, 0.6]          # 50 mm off the axis, along the span
    exp = Experiment.from_dict(_config(PAPER, {"center": centre, "up": _up(PAPER),
                                               "v_max": 1.0, "a_max": 10.0}))
    with pytest.warns(UserWarning, match="scaled by") as rec:
        _, info = fit_pick_place(PAPER, center=centre)
    assert 0.80 < info["scale"] < 0.90                      # measured 0.8511
    (note,) = exp.warnings
    assert note == f"[trajectory]: {rec[0].message}" and "25/305/25 mm" in note
    tr = exp.resolved["trajectory"]
    assert tr["span"] == info["span_m"] and tr["height_up"] == info["height_up_m"]
    np.testing.assert_allclose(_corners(exp.trajectory), info["points_m"], rtol=0, atol=1e-15)
    # the scaled cycle is in the workspace on the run's own grid (the check passed), and
    # 1e-3 larger than the largest fitting scale would not be
    res = run_experiment(exp)
    assert res.complete
    bigger = info["scale"] / (1 - FIT_MARGIN) * (1 + 2e-4)
    with pytest.raises(ConfigError, match=r"\[trajectory\] height_up, span: .*does not fit"):
        Experiment.from_dict(_config(PAPER, {"center": centre, "up": _up(PAPER),
                                             "span": 0.305 * bigger,
                                             "height_up": 0.025 * bigger, "v_max": 1.0,
                                             "a_max": 10.0}))


def test_a_span_given_too_large_is_refused_naming_the_key():
    with pytest.raises(ConfigError) as info:
        Experiment.from_dict(_config(PAPER, {"center": [0.0, 0.0, 0.5966], "up": _up(PAPER),
                                             "span": 0.5, "v_max": 1.0, "a_max": 10.0}),
                             source="cell.toml")
    msg, err = str(info.value), info.value
    assert msg.startswith("cell.toml: [trajectory] span: ") and err.key == "span"
    assert "25/500/25 mm" in msg and "unreachable: chain 2" in msg
    assert "leave all three out" in msg
    # on the printer, the vendors' size given explicitly is refused too, naming its limit
    with pytest.raises(ConfigError, match=r"\[trajectory\] height_up, span: .*"
                                          r"25/305/25 mm.*unreachable: chain 2"):
        Experiment.from_dict(_config(PRINTER, {"center": [0.0, 0.0, 0.35], "height_up": 0.025,
                                               "span": 0.305, "v_max": 0.5, "a_max": 5.0}))
    # a cycle that cannot fit even at 1/1000 (centre outside the workspace) names center
    with pytest.raises(ConfigError, match=r"\[trajectory\] center: .*even scaled to 1/1000"):
        Experiment.from_dict(_config(PRINTER, {"center": [0.0, 0.0, 0.5], "v_max": 0.5,
                                               "a_max": 5.0}))


def test_the_printer_runs_the_scaled_cycle_and_reruns_it_from_results(tmp_path, capsys):
    with pytest.warns(UserWarning, match="scaled by"):
        _, info = fit_pick_place(PRINTER, center=[0.0, 0.0, 0.35])
    assert 0.6 < info["scale"] < 0.7                          # measured 0.6376
    cfg = _config(PRINTER, {"center": [0.0, 0.0, 0.35], "v_max": 0.5, "a_max": 5.0,
                            "dwell": 0.05}, duration=1.5)
    toml = tmp_path / "printer_cycle.toml"
    toml.write_text(_toml(cfg))
    out = tmp_path / "run"
    assert main(["simulate", str(toml), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("lindelta: warning: [trajectory]: ")
    assert f"scaled by {info['scale']:.4f}" in lines[0]
    doc = json.loads((out / "results.json").read_text())
    assert doc["complete"] and doc["warnings"] == [lines[0][len("lindelta: warning: "):]]
    (entry,) = doc["runs"].values()
    tr = entry["config"]["trajectory"]
    assert tr["span"] == info["span_m"] and tr["height_down"] == info["height_down_m"]
    # the recorded config reruns the same run, with no warning (the size is given now)
    again = Experiment.from_dict(entry["config"], source="results.json")
    assert again.warnings == ()
    res = run_experiment(again)
    ts = read_timeseries_csv(out / "timeseries.csv")
    np.testing.assert_allclose(res.q[:, 0], ts["q1_m"], rtol=0, atol=1e-11)
    np.testing.assert_allclose(res.p_ref[:, 0], ts["p_ref_x_m"], rtol=0, atol=1e-11)
    # every sample of the reference lies in the printer's workspace, none in the margin's way
    assert ld.kinematics.in_workspace(PRINTER, res.p_ref).all()
    assert np.abs(res.p_ref[:, 0]).max() == pytest.approx(info["span_m"] / 2, rel=1e-9)


def test_for_robot_from_python():
    cyc = PickPlace(center=[0.0, 0.0, 0.35], v_max=0.5, a_max=5.0)
    with pytest.warns(UserWarning, match="scaled by 0.63"):
        fitted = cyc.for_robot(PRINTER)
    assert fitted is not cyc and fitted.span < 0.2 and fitted.height_up == fitted.height_down
    # a cycle that fits is returned as it is, and a plain trajectory too
    paper = PickPlace(center=[0.0, 0.0, 0.5966], up=[0, 1, 0], v_max=1.0, a_max=10.0)
    assert paper.for_robot(PAPER) is paper
    assert fitted.for_robot(PRINTER) is fitted
    hold = ld.Hold(point=(0.0, 0.0, 0.35))
    assert hold.for_robot(PRINTER) is hold


def test_simulate_makes_the_cycle_for_its_plants_robot():
    """ld.simulate applies for_robot as the config loader does: the default
    cycle, too large for the printer, is scaled (with the warning), runs to
    completion, and the run records the cycle it ran."""
    cyc = PickPlace(center=[0.0, 0.0, 0.35], v_max=0.5, a_max=5.0)
    plant = ld.plants.make_plant("rigid-rod", PRINTER)
    ctrl = ld.PDFeedforward(ld.RigidRodModel(PRINTER), omega_n=40.0, zeta=1.0)
    with pytest.warns(UserWarning, match="scaled by 0.63"):
        res = ld.simulate(plant, ctrl, cyc, 1.0, start="reference")
    assert res.complete
    ran = res.meta["trajectory"]
    with pytest.warns(UserWarning, match="scaled by 0.63"):
        fitted = cyc.for_robot(PRINTER)
    assert ran["type"] == "pick_place" and ran["span"] == pytest.approx(fitted.span)
    assert np.abs(res.p_ref[:, 0]).max() < 0.5 * 0.305   # not the 305 mm span


def _toml(cfg: dict) -> str:
    """A small TOML writer for the flat tables of these tests."""
    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return repr(float(v)) if isinstance(v, float) else str(v)
    out = []
    for table, keys in cfg.items():
        out.append(f"[{table}]")
        out += [f"{k} = {val(v)}" for k, v in keys.items() if v is not None]
    return "\n".join(out) + "\n"
