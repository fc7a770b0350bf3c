"""Exciting trajectories: the Fourier series (derivatives, rest at the
ends, plug-in config), the optimiser's result against its limits, and the
CSV a controller plays."""

import numpy as np
import pytest

import lindelta as ld
from lindelta.config import Experiment
from lindelta.errors import ParameterError
from lindelta.identification import excitation as E
from lindelta.identification.estimation import read_log
from lindelta.trajectories import TRAJECTORIES, check_trajectory
from identification_common import PAPER, PRINTER, excitation


def test_derivatives_and_rest():
    tr = excitation("paper")
    t = np.linspace(0.0, 2 * tr.period, 4001)
    p, pd, pdd = tr.evaluate(t)
    dt = t[1] - t[0]
    assert np.abs(np.gradient(p, dt, axis=0)[2:-2] - pd[2:-2]).max() < 1e-4 * np.abs(pd).max()
    assert np.abs(np.gradient(pd, dt, axis=0)[2:-2] - pdd[2:-2]).max() < 1e-4 * np.abs(pdd).max()
    # at rest with zero acceleration at t = 0 and after each period; periodic
    for k in (0, 2000, 4000):
        assert np.abs(pd[k]).max() < 1e-12 and np.abs(pdd[k]).max() < 1e-11
        assert np.allclose(p[k], p[0], atol=1e-12)
    assert np.allclose(tr.start, p[0])


def test_plugin_and_config():
    """Registered as trajectory type "fourier"; an experiment file can use it."""
    tr = excitation("printer")
    assert TRAJECTORIES["fourier"] is E.FourierExcitation
    cfg = {"robot": PRINTER.to_dict(), "trajectory": tr.config(),
           "controller": {"type": "ctc", "model": "rigid-rod", "kp": 1500.0, "kv": 200.0},
           "plant": {"type": "rigid-rod"}, "simulation": {"duration": 4.0, "start": "reference"}}
    exp = Experiment.from_dict(cfg)
    p, _, _ = exp.trajectory.evaluate([0.7])
    assert np.allclose(p, tr.evaluate([0.7])[0], rtol=1e-15)
    bad = dict(cfg, trajectory=dict(tr.config(), a=[[0.1, 0.0], [0.0, 0.0], [0.0, 0.0]],
                                    b=[[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]))
    with pytest.raises(Exception, match="start at rest"):
        Experiment.from_dict(bad)
    with pytest.raises(ParameterError, match="rows must have the same length"):
        E.FourierExcitation(a=[[0.1, -0.1], [0.0], [0.0]], b=[[0.0], [0.0], [0.0]])


@pytest.mark.parametrize("robot", [PAPER, PRINTER], ids=["paper", "printer"])
def test_design_respects_limits_and_beats_the_helix(robot):
    limits = E.Limits(v_max=0.3, f_max=30.0)
    d = E.design(robot, limits, harmonics=3, period=4.0, starts=1, maxiter=25, n_eval=60)
    tr = d.trajectory
    # lindelta's own workspace check on a 1 kHz grid, with the design's cond(J) bound
    check_trajectory(robot, tr, tr.period, dt=1e-3, cond_max=limits.cond_max)
    t = np.arange(0.0, tr.period, 1e-3)
    q, qd, qdd = ld.trajectories.joint_reference(robot, tr, t)
    assert np.abs(qd).max() <= limits.v_max + 1e-9
    model = ld.RigidRodModel(robot)
    f = np.array([model.inverse(q[k], qd[k], qdd[k]) for k in range(0, t.size, 10)])
    assert np.abs(f).max() <= limits.f_max
    p, _, _ = tr.evaluate(t)
    assert p[:, 2].min() >= robot.z_min + limits.z_margin - 1e-9
    assert np.hypot(p[:, 0], p[:, 1]).max() <= limits.xy_fraction * E.xy_radius(robot) + 1e-9
    # the optimiser improved on its start, and on the paper's helix by far
    assert d.cond < d.cond_initial
    assert d.cond < 100
    helix = ld.Helix.paper() if robot is PAPER else ld.Helix(r0=0.02, z0=0.3, v=0.01)
    assert E.excitation_condition(robot, helix, 10.0) > 10 * d.cond


def test_stored_excitations_condition():
    """The two stored designs (tests/identification_common.py) keep the
    condition numbers `lindelta excite` reported for them."""
    assert E.excitation_condition(PAPER, excitation("paper"), 5.0, n=5000) == pytest.approx(20.1, rel=0.02)
    assert E.excitation_condition(PRINTER, excitation("printer"), 4.0, n=4000) == pytest.approx(27.8, rel=0.02)


def test_csv_for_a_controller(tmp_path):
    tr = excitation("printer")
    path = tmp_path / "exc.csv"
    E.write_trajectory_csv(path, PRINTER, tr, 2 * tr.period, rate=500.0)
    data = np.loadtxt(path, delimiter=",", skiprows=2)
    header = path.read_text().splitlines()[1].split(",")
    assert header[:4] == ["t_s", "x_m", "y_m", "z_m"] and header[10:13] == ["q1_m", "q2_m", "q3_m"]
    assert data.shape == (int(2 * tr.period * 500) + 1, 19)
    assert np.allclose(data[:, 0], np.arange(data.shape[0]) / 500.0)
    # joint columns: inverse kinematics of the platform columns, and their derivatives
    assert np.allclose(data[:, 10:13], ld.kinematics.inverse(PRINTER, data[:, 1:4]), atol=1e-12)
    dt = 1 / 500.0
    assert np.abs(np.gradient(data[:, 10:13], dt, axis=0)[2:-2] - data[2:-2, 13:16]).max() < 1e-3
    assert np.abs(np.gradient(data[:, 13:16], dt, axis=0)[2:-2] - data[2:-2, 16:19]).max() < 2e-2
    assert np.abs(data[[0, -1], 13:19]).max() < 1e-9        # starts and ends at rest


def test_bad_design_settings():
    with pytest.raises(ParameterError, match="harmonics"):
        E.design(PAPER, harmonics=1)
    with pytest.raises(ParameterError, match="v_max"):
        E.Limits(v_max=-1.0)
    with pytest.raises(ParameterError, match="z_margin"):
        E.design(PRINTER, E.Limits(z_margin=0.2), harmonics=2)


def test_excite_respects_the_files_speed_limit(tmp_path, capsys):
    """examples/printer_delta.toml with [actuators] speed_limit = 0.3 m/s:
    before, excite used its own default of 0.5 m/s (0.34-0.43 m/s
    designed). Now the file's limit holds in the design and in the CSV, and
    a larger --v-max is refused."""
    import json
    from pathlib import Path

    from lindelta.cli import main

    src = (Path(__file__).parents[1] / "examples" / "printer_delta.toml").read_text()
    assert "speed_limit = 0.5 " in src
    cfg = tmp_path / "printer.toml"
    cfg.write_text(src.replace("speed_limit = 0.5 ", "speed_limit = 0.3 "))
    out = tmp_path / "exc"
    args = ["excite", str(cfg), "--out", str(out), "--harmonics", "3", "--period", "3",
            "--periods", "1", "--starts", "1", "--iterations", "20"]
    assert main(args) == 0
    so = capsys.readouterr().out
    doc = json.loads((out / "excitation.json").read_text())
    assert doc["limits"]["v_max_m_s"] == 0.3 and doc["limits"]["f_max_n"] == 40.0
    assert doc["limits"]["from"]["v_max"] == "[actuators] speed_limit"
    assert 0 < doc["max_slider_speed_m_s"] <= 0.3 and "(limit 0.3, [actuators] speed_limit)" in so
    data = np.loadtxt(out / "excitation.csv", delimiter=",", skiprows=2)
    assert np.abs(data[:, 13:16]).max() <= 0.3
    check_trajectory(ld.config.load_robot(cfg), E.load_excitation(out / "excitation.json"),
                     3.0, dt=1e-3)
    try:
        code = main(args + ["--force", "--v-max", "0.5"])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and "--v-max 0.5 m/s is above the speed_limit" in err, err


@pytest.mark.parametrize("line,words", [
    ("speed_limit = 300.0", "speed_limit: 300 m/s is beyond 50 m/s and looks like mm/s"),
    ("speed_limit = [0.5, 0.5]", "speed_limit: must be a list of 3 numbers"),
    ("speed_limit = -0.5", "speed_limit: must be > 0"),
    ("force_limit = 4e6", "force_limit: 4e+06 N is beyond 100000 N"),
    ("speed_limt = 0.5", "[actuators] speed_limt: unknown key; did you mean 'speed_limit'?"),
])
def test_excite_reads_actuators_as_cycle_does(tmp_path, line, words):
    """excite reads [actuators] through the planning commands' reader: a
    speed in mm/s, a bad shape, a misspelt key are refused before any design,
    in one line naming the file and the key."""
    from lindelta.errors import ConfigError
    from lindelta.identification.cli import actuator_limits

    cfg = tmp_path / "robot.toml"
    cfg.write_text(f"[robot]\nz_min = 0.3411\n\n[actuators]\n{line}\n")
    with pytest.raises(ConfigError) as exc:
        actuator_limits(cfg)
    assert str(exc.value).startswith(f"{cfg}: ") and words in str(exc.value), str(exc.value)
    assert "\n" not in str(exc.value)
