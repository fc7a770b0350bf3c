"""The MuJoCo plant of a robot as built: ``geometry_errors`` (the 18 errors of
docs/calibration.md) that the controller's model does not know."""

import numpy as np
import pytest

import lindelta as ld
from lindelta.config import Experiment, run_experiment
from lindelta.geometry import Geometry, GeometryErrors
from lindelta.plants import make_plant

PRINTER = ld.RobotParams(a=0.12, c=0.02, d=0.03, L=0.25, z_min=0.25, z_max=0.45, m_p=0.1,
                         m_s=0.15, m_l=0.02, gravity=(0, 0, -9.81), rod_radius=0.003,
                         parallelogram_width=0.04)
ERR = GeometryErrors(dtheta=(0.004, -0.003, 0.002), da=(0.001, -0.0005, 0.0),
                     dq0=(0.0008, -0.0004, 0.0002), tilt_r=(0.003, -0.002, 0.001),
                     tilt_t=(-0.002, 0.001, 0.003), dL=(0.0005, -0.0003, 0.0002))
ROBOTS = {"printer": (PRINTER, np.array([0.02, -0.01, 0.35])),
          "paper": (ld.RobotParams.paper(), np.array([0.03, 0.02, 0.55]))}


def test_zero_errors_are_the_nominal_plant():
    a = make_plant("mujoco", PRINTER)
    b = make_plant("mujoco", PRINTER, geometry_errors=GeometryErrors())
    assert a.xml == b.xml and b.geometry is None
    assert b.settings()["geometry_errors"] is None


@pytest.mark.parametrize("name", list(ROBOTS))
def test_assembly_and_velocity_follow_the_error_model(name):
    """reset(q, qd) puts the platform where the error model's FK puts it and
    moves it with the error model's velocity (central differences of FK);
    the rods stay closed while it moves."""
    robot, p_star = ROBOTS[name]
    plant = make_plant("mujoco", robot, geometry_errors=ERR)
    g = Geometry(robot, ERR)
    q = ld.kinematics.inverse(robot, p_star)
    qd = np.array([0.05, -0.03, 0.02])
    plant.reset(q, qd)
    _, _, p = plant.measure()
    assert np.abs(p - g.forward(q)).max() < 1e-12
    assert np.abs(p - p_star).max() > 1e-4          # the errors move the platform (0.4-3 mm)
    h = 1e-6
    pd_fd = (g.forward(q + h * qd) - g.forward(q - h * qd)) / (2 * h)
    pd = plant.data.qvel[plant._pv:plant._pv + 3]
    assert np.abs(pd - pd_fd).max() < 1e-7 * np.abs(pd_fd).max() + 1e-10
    assert plant.sample_diagnostics()["constraint_residual_m"] < 1e-12
    # 20 unforced steps: the rods stay as closed as on the nominal robot
    # (measured 4.9e-10 m printer, 1.9e-8 m paper, with or without errors)
    nominal = make_plant("mujoco", robot)
    nominal.reset(q, qd)
    for pl in (plant, nominal):
        for _ in range(20):
            assert pl.step(np.zeros(3), 1) is None
    gap = plant.sample_diagnostics()["constraint_residual_m"]
    assert gap < 1.05 * nominal.sample_diagnostics()["constraint_residual_m"] + 1e-12


@pytest.mark.parametrize("name", list(ROBOTS))
def test_joint_pid_lands_where_the_robot_as_built_puts_it(name):
    """PID drives the sliders towards the nominal IK of p*; wherever the sliders
    come to rest, MuJoCo's closed chain has carried the platform to the error
    model's FK of those sliders (after 3 s of dynamics, not by the reset),
    away from p*: calibration's premise, checked on a second engine."""
    robot, p_star = ROBOTS[name]
    plant = make_plant("mujoco", robot, geometry_errors=ERR)
    g = Geometry(robot, ERR)
    q_ref = ld.kinematics.inverse(robot, p_star)
    res = ld.simulate(plant, ld.PID(2500.0, 2000.0, 350.0), ld.Hold(point=p_star), 3.0,
                      start=p_star)
    assert res.complete
    assert np.abs(res.q[-1] - q_ref).max() < 2e-4         # near the nominal IK ...
    assert np.abs(res.q[-1] - res.q[0]).max() > 1e-5      # ... after moving there
    assert np.abs(res.qd[-1]).max() < 1e-3                # and nearly at rest
    miss = np.linalg.norm(res.p[-1] - p_star)
    assert miss > 1e-4
    # the error model accounts for the miss down to MuJoCo's soft-constraint
    # floor (rod ends give under load by ~1e-7 m, docs/mujoco.md); measured
    # 3.6e-8 m against a 2.9 mm miss on the printer
    assert np.linalg.norm(res.p[-1] - g.forward(res.q[-1])) < 3e-7


def test_config_table_and_bad_values(tmp_path):
    """[plant] geometry_errors in a config; unknown groups and large errors are
    refused naming the key."""
    cfg = {"robot": PRINTER.to_dict(),
           "trajectory": {"type": "hold", "point": [0.02, -0.01, 0.35]},
           "controller": {"type": "pid", "kp": 2500.0, "ki": 2000.0, "kd": 350.0},
           "plant": {"type": "mujoco", "geometry_errors": {"dq0": [0.001, 0.0, 0.0]}},
           "simulation": {"duration": 0.05, "start": [0.02, -0.01, 0.35]}}
    exp = Experiment.from_dict(cfg, source="test")
    res = run_experiment(exp)
    ge = res.meta["plant"]["geometry_errors"]
    assert ge["dq0"] == [0.001, 0.0, 0.0] and ge["dL"] == [0.0, 0.0, 0.0]
    assert exp.resolved["plant"]["geometry_errors"]["dq0"] == [0.001, 0.0, 0.0]
    for bad, words in (({"dq": [0.0, 0.0, 0.0]}, "unknown geometry error 'dq'"),
                       ({"dL": [0.5, 0.0, 0.0]}, "exceeds 0.05 m"),
                       ("x", "table of geometric errors")):
        with pytest.raises(ld.ConfigError) as exc:
            Experiment.from_dict(dict(cfg, plant={"type": "mujoco", "geometry_errors": bad}),
                                 source="test")
        assert "geometry_errors" in str(exc.value) and words in str(exc.value), str(exc.value)
