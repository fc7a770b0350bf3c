"""Actuator sizing (issue 11, item 3) against closed forms of a sinusoidal run."""

import math

import numpy as np
import pytest

import lindelta as ld
from lindelta.errors import ParameterError
from lindelta.sizing import Transmission, plot_sizing, sizing


class Run:
    """f_i = F_i sin(w t), qd_i = V_i cos(w t) over whole periods."""

    def __init__(self, F=(10.0, 20.0, 5.0), V=(0.5, 1.0, 0.2), w=2 * math.pi, periods=3,
                 n=20001):
        self.t = np.linspace(0.0, periods * 2 * math.pi / w, n)
        self.f = np.outer(np.sin(w * self.t), F)
        self.qd = np.outer(np.cos(w * self.t), V)
        self.q = np.tile(ld.kinematics.inverse(ld.RobotParams.paper(), [0, 0, 0.5]), (n, 1))
        self.F, self.V, self.w = np.array(F), np.array(V), w


def test_per_axis_numbers_match_the_closed_form():
    run = Run()
    out = sizing(run)
    T = run.t[-1]
    for i, ax in enumerate(out["axes"]):
        F, V = run.F[i], run.V[i]
        assert math.isclose(ax["peak_force_N"], F, rel_tol=1e-6)
        assert math.isclose(ax["rms_force_N"], F / math.sqrt(2), rel_tol=1e-4)
        assert math.isclose(ax["peak_speed_m_s"], V, rel_tol=1e-6)
        # P = F V sin cos = F V / 2 sin(2 w t)
        assert math.isclose(ax["peak_power_W"], F * V / 2, rel_tol=1e-6)
        assert abs(ax["mean_power_W"]) < 1e-4 * F * V
        assert math.isclose(ax["mean_positive_power_W"], F * V / (2 * math.pi), rel_tol=1e-4)
        assert math.isclose(ax["regenerated_energy_J"], F * V / 2 * T / math.pi, rel_tol=1e-4)
    assert math.isclose(out["duration_s"], T)


def test_belt_and_screw_transmissions():
    run = Run()
    r, eta, J = 0.01, 0.8, 2e-5
    belt = Transmission("belt", pulley_radius=r, efficiency=eta, rotor_inertia=J)
    out = sizing(run, belt, robot=ld.RobotParams.paper())
    ax = out["axes"][1]
    F, V, w = run.F[1], run.V[1], run.w
    assert math.isclose(ax["peak_speed_rpm"], V / r * 60 / (2 * math.pi), rel_tol=1e-6)
    # tau = f r / eta when driving, f r eta when braking, plus J qdd / r with
    # qdd = -V w sin(w t): driving quadrants dominate; the peak is at most
    assert ax["peak_torque_Nm"] <= (F * r / eta + J * V * w / r) * (1 + 1e-4)
    assert ax["peak_torque_Nm"] >= F * r / eta * 0.9
    assert math.isclose(ax["torque_from_rotor_inertia_Nm"], J * V * w / r, rel_tol=1e-3)
    # inertia ratio: M_ii (constant q) r^2 / J
    M = ld.RigidRodModel(ld.RobotParams.paper()).mass_matrix(run.q[0])
    assert math.isclose(ax["inertia_ratio_max"], M[1, 1] * r ** 2 / J, rel_tol=1e-9)
    lead = 0.01
    screw = Transmission("screw", lead=lead, efficiency=1.0)
    ax = sizing(run, screw)["axes"][0]
    assert math.isclose(ax["peak_speed_rpm"], run.V[0] / lead * 60, rel_tol=1e-6)
    assert math.isclose(ax["peak_torque_Nm"], run.F[0] * lead / (2 * math.pi), rel_tol=1e-6)
    with pytest.raises(ParameterError, match="pulley_radius"):
        Transmission("belt")
    with pytest.raises(ParameterError, match="efficiency"):
        Transmission("screw", lead=0.01, efficiency=1.5)
    # a pulley or a lead in millimetres is named, not taken for a 6-m pulley
    with pytest.raises(ParameterError, match="pulley_radius = 6.37 m.*millimetres") as exc:
        Transmission("belt", pulley_radius=6.37)
    assert exc.value.keys == ("pulley_radius",)
    with pytest.raises(ParameterError, match="lead = 8.0 m per revolution.*millimetres"):
        Transmission("screw", lead=8.0)


def test_rated_curve(tmp_path):
    run = Run()
    r = 0.01
    need = run.F.max() * r  # N m
    ok = Transmission("belt", pulley_radius=r, rated_curve=[[0, 1.2 * need], [5000, 1.2 * need]],
                      rated_torque=need)
    low = Transmission("belt", pulley_radius=r, rated_curve=[[0, 0.5 * need], [5000, 0.5 * need]])
    a_ok = sizing(run, ok)["axes"]
    a_low = sizing(run, low)["axes"]
    assert all(a["within_rated_curve"] for a in a_ok)
    assert not a_low[1]["within_rated_curve"]
    assert math.isclose(a_low[1]["worst_torque_to_rated"], 2.0, rel_tol=1e-4)
    assert math.isclose(a_ok[1]["rms_to_rated"], 1 / math.sqrt(2), rel_tol=1e-4)
    # beyond the curve's last speed the motor has nothing
    fast = Transmission("belt", pulley_radius=r, rated_curve=[[0, 10 * need], [100, 10 * need]])
    assert not sizing(run, fast)["axes"][1]["within_rated_curve"]
    path = plot_sizing(run, tmp_path / "s.png", ok)
    assert path.stat().st_size > 10_000


def test_a_simulated_run_is_sized():
    robot = ld.RobotParams.paper()
    res = ld.simulate(ld.plants.make_plant("rigid-rod", robot),
                      ld.ComputedTorque(ld.MassSplitModel(robot), kp=1500, kv=200),
                      ld.Helix.paper(), duration=2.0)
    out = sizing(res)
    peak = np.abs(res.f[:-1]).max(axis=0)
    np.testing.assert_allclose([a["peak_force_N"] for a in out["axes"]], peak)
    # energy balance: the mean power times the time is the work of the actuators
    work = [(res.f[:-1, i] * res.qd[:-1, i] * np.diff(res.t)).sum() for i in range(3)]
    np.testing.assert_allclose([a["mean_power_W"] * out["duration_s"] for a in out["axes"]], work,
                               rtol=1e-9)


def test_simulate_writes_the_sizing_of_the_run(tmp_path):
    """results.json of `lindelta simulate` carries the run's actuator sizing,
    and its peak force is the largest applied force of the time series."""
    import csv
    import json
    from pathlib import Path

    from lindelta.cli import main

    ex = Path(__file__).resolve().parents[1] / "examples" / "paper_ctc.toml"
    out = tmp_path / "run"
    assert main(["simulate", str(ex), "--out", str(out), "--set", "plant.type=rigid-rod",
                 "--set", "simulation.duration=0.5"]) == 0
    doc = json.loads((out / "results.json").read_text())
    axes = next(iter(doc["runs"].values()))["sizing"]["axes"]
    lines = [ln for ln in (out / "timeseries.csv").read_text().splitlines()
             if not ln.startswith("#")]
    rows = list(csv.DictReader(lines))
    f1 = [abs(float(r["f1_n"])) for r in rows[:-1]]
    assert axes[0]["peak_force_N"] == pytest.approx(max(f1), rel=1e-9)


def test_verdict_names_the_worst_axis_and_says_not_enough():
    from lindelta.sizing import verdict

    ok = {"axes": [{"worst_torque_to_rated": 0.5, "rms_to_rated": 0.3, "inertia_ratio_max": 2.0},
                   {"worst_torque_to_rated": 0.8, "rms_to_rated": 0.4}]}
    assert verdict(ok).startswith("motor: enough") and "0.80 of the rated curve (axis 2" in \
        verdict(ok) and "inertia ratio up to 2.0" in verdict(ok)
    peak = {"axes": [{"worst_torque_to_rated": 0.5}, {"worst_torque_to_rated": 1.24},
                     {"worst_torque_to_rated": 0.9}]}
    assert verdict(peak).startswith("motor: NOT enough") and "1.24" in verdict(peak) \
        and "axis 2" in verdict(peak) and "OUTSIDE" in verdict(peak)
    rms = {"axes": [{"worst_torque_to_rated": 0.9, "rms_to_rated": 1.1}]}
    assert verdict(rms).startswith("motor: NOT enough") and "OVER" in verdict(rms)
    assert verdict({"axes": [{"peak_force_N": 3.0}]}) is None   # no rating: no verdict
