"""`lindelta excite` and `lindelta identify`: outputs, exit status, and one
line on stderr for bad input."""

import json
import tomllib

import numpy as np
import pytest

from lindelta.config import load_robot
from lindelta.experiments.outputs import write_timeseries_csv
from lindelta.identification import estimation as S
from lindelta.identification import excitation as E
from identification_common import PRINTER, noisy_log, simulated_run


from cli_common import run  # noqa: E402


def one_line_error(code, err, *words):
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lindelta: error: "), err
    for w in words:
        assert w in lines[0], (w, err)


def robot_file(path, robot):
    text = "[robot]\n" + "\n".join(f"{k} = {json.dumps(v)}" for k, v in robot.to_dict().items())
    path.write_text(text + "\n")
    return path


@pytest.fixture
def printer_toml(tmp_path):
    return robot_file(tmp_path / "printer.toml", PRINTER)


@pytest.fixture
def paper_toml(tmp_path):
    import lindelta as ld

    return robot_file(tmp_path / "paper.toml", ld.RobotParams.paper())


def test_excite(tmp_path, capsys, printer_toml):
    out = tmp_path / "exc"
    code, so, err = run(capsys, ["excite", str(printer_toml), "--out", str(out), "--harmonics",
                                 "3", "--period", "3", "--periods", "2", "--starts", "1",
                                 "--iterations", "20", "--v-max", "0.3"])
    assert code == 0, err
    assert "condition number" in so and "outside this robot's workspace" in so
    def bare(name):
        raise AssertionError(f"excitation.json: bare {name} (not strict JSON)")

    doc = json.loads((out / "excitation.json").read_text(), parse_constant=bare)
    assert doc["condition_number_paper_helix"] is None   # outside this robot: null, not NaN
    tr = E.load_excitation(out / "excitation.json")
    assert doc["condition_number"] == pytest.approx(
        E.excitation_condition(PRINTER, tr, 3.0, n=3000), rel=0.02)
    assert doc["condition_number"] < doc["condition_number_initial_guess"]
    assert doc["max_slider_speed_m_s"] <= 0.3
    data = np.loadtxt(out / "excitation.csv", delimiter=",", skiprows=2)
    assert data.shape == (6001, 19)
    assert (out / "excitation.png").stat().st_size > 20_000
    # the experiment file runs the excitation; its time series is a log
    from lindelta.config import load_experiment, run_experiment
    exp = load_experiment(out / "experiment.toml").with_overrides(
        {"plant.type": "rigid-rod", "simulation.duration": 3.0})
    res = run_experiment(exp)
    assert res.complete
    assert np.allclose(res.p_ref[0], tr.start) and np.abs(res.task_error).max() < 1e-3
    # again without --force: refused, nothing lost
    code, so, err = run(capsys, ["excite", str(printer_toml), "--out", str(out)])
    one_line_error(code, err, "already holds lindelta results")


def test_identify(tmp_path, capsys, printer_toml):
    res, true, fr = simulated_run("printer", "rigid-rod")
    log = noisy_log(res)
    S.write_log(tmp_path / "log.csv", log.t, log.q, log.f)
    out = tmp_path / "id"
    code, so, err = run(capsys, ["identify", str(tmp_path / "log.csv"), "--out", str(out),
                                 "--robot", str(printer_toml)])
    assert code == 0, err
    assert "exact model" in so
    rb = load_robot(out / "identified_robot.toml")
    assert rb.m_p == pytest.approx(true.m_p + true.m_load, rel=0.02)
    assert rb.m_s == pytest.approx(true.m_s, rel=0.02)
    assert rb.m_l == pytest.approx(true.m_l, rel=0.02)
    plant = tomllib.loads((out / "identified_robot.toml").read_text())["plant"]
    assert np.allclose(plant["viscous"], fr[:3], rtol=0.05)
    assert np.allclose(plant["coulomb"], fr[3:], rtol=0.05)
    rep = json.loads((out / "report.json").read_text())
    assert rep["holdout_rmse_relative_to_peak"] < 0.02
    assert set(rep["parameters"]) == {"m_P", "m_s", "m_l", "b1", "b2", "b3", "F1", "F2", "F3"}
    assert all(v["standard_error"] > 0 for v in rep["parameters"].values())
    assert "| m_l |" in (out / "report.md").read_text()
    assert (out / "forces.png").stat().st_size > 20_000
    # the lumped model, on a lindelta timeseries.csv, with another cut-off
    write_timeseries_csv(tmp_path / "timeseries.csv", res, run="ctc", plant="rigid-rod")
    code, so, err = run(capsys, ["identify", str(tmp_path / "timeseries.csv"), "--out",
                                 str(tmp_path / "id2"), "--robot", str(printer_toml),
                                 "--model", "lumped", "--cutoff", "15"])
    assert code == 0, err
    rep = json.loads((tmp_path / "id2" / "report.json").read_text())
    assert rep["settings"]["cutoff_hz"] == 15.0
    assert "w_s" in rep["extra"] and "w_p" in rep["extra"]


def test_identify_bad_input(tmp_path, capsys, paper_toml):
    p = tmp_path / "bad.csv"
    p.write_text("t,q1,q2,q3,f1,f2\n" + "0,0,0,0,0,0\n" * 300)
    rb = ["--robot", str(paper_toml)]
    code, so, err = run(capsys, ["identify", str(p), "--out", str(tmp_path / "o")] + rb)
    one_line_error(code, err, "bad.csv", "no column 'f3'")
    assert not (tmp_path / "o").exists()
    code, so, err = run(capsys, ["identify", str(tmp_path / "none.csv"), "--out",
                                 str(tmp_path / "o")] + rb)
    one_line_error(code, err, "does not exist")
    code, so, err = run(capsys, ["identify", str(p), "--out", str(tmp_path / "o"), "--cutoff",
                                 "-3"] + rb)
    assert code == 2 and "must be a finite number > 0" in err


def test_identify_refuses_the_helix(tmp_path, capsys, paper_toml):
    import lindelta as ld

    robot = ld.RobotParams.paper()
    res = ld.simulate(ld.RigidRodPlant(robot, viscous=1.0, coulomb=0.2),
                      ld.ComputedTorque(ld.RigidRodModel(robot), 1500, 200), ld.Helix.paper(),
                      duration=10.0, start="reference")
    S.write_log(tmp_path / "helix.csv", res.t, res.q, res.f)
    code, so, err = run(capsys, ["identify", str(tmp_path / "helix.csv"), "--out",
                                 str(tmp_path / "o"), "--robot", str(paper_toml)])
    one_line_error(code, err, "excitation too poor", "cannot be told apart", "lindelta excite")
    assert not (tmp_path / "o").exists()


def test_identify_wrong_robot(tmp_path, capsys, paper_toml):
    """A printer log identified with the Table I geometry: refused, saying why."""
    res, _, _ = simulated_run("printer", "rigid-rod")
    S.write_log(tmp_path / "log.csv", res.t, res.q * 10.0, res.f)
    code, so, err = run(capsys, ["identify", str(tmp_path / "log.csv"), "--out",
                                 str(tmp_path / "o"), "--robot", str(paper_toml)])
    one_line_error(code, err, "log.csv", "do not fit the robot's geometry")
