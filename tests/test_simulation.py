"""The analytic plant and the simulation loop against physics: energy, statics,
the exact error dynamics of computed torque, and two engines that must agree."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from conftest import sample_points
from lindelta import (PID, ComputedTorque, Helix, JointReference, MassSplitModel,
                      ParameterError, RigidRodModel, RigidRodPlant, RobotParams, SensorModel,
                      simulate)
from lindelta import kinematics as kin

KP = np.array([1500.0, 1200.0, 1800.0])
KV = np.array([200.0, 150.0, 250.0])


def coast(robot, p0, pd0, duration=10.0, dt=1e-3, every=10):
    """Unforced run of the plant; returns energies, kinetic energies and positions."""
    plant, model = RigidRodPlant(robot, physics_dt=dt), RigidRodModel(robot)
    q0 = kin.inverse(robot, p0)
    plant.reset(q0, kin.jacobian(robot, p0) @ pd0)
    E, T, P = [], [], []
    for _ in range(int(round(duration / (dt * every)))):
        assert plant.step(np.zeros(3), every) is None
        q, qd, p = plant.measure()
        E.append(model.energy(q, qd))
        T.append(0.5 * qd @ model.mass_matrix(q) @ qd)
        P.append(p)
    E0 = model.energy(q0, kin.jacobian(robot, p0) @ pd0)
    return np.array(E) - E0, np.array(T), np.array(P)


@pytest.mark.parametrize("gravity", [(0.0, 0.0, 0.0), (0.0, 0.0, -9.81)],
                         ids=["no-gravity", "gravity-along-rails"])
def test_unforced_plant_conserves_energy(gravity):
    """With f = 0 the rigid-rod plant conserves T + V over 10 s.

    The paper's wall mount (g along -Y) has no stable unforced motion: the
    platform falls until a rod lies flat, so energy is checked with no gravity
    (coasting) and with gravity along the rails (free fall of the whole robot;
    V changes by ~1e4 J while the XY motion keeps exchanging energy between
    sliders and rods). Measured relative drift |E - E0| / max T: 7e-15 and
    6e-15 (RK4, 1 ms). A wrong velocity term of relative size delta would drift
    by about delta * 3e-2 * T over this run, so the 1e-11 bound detects delta > 1e-9.
    """
    robot = RobotParams.paper().replace(gravity=gravity)
    dE, T, P = coast(robot, np.array([0.03, -0.02, 0.5]), np.array([0.006, -0.004, 0.03]))
    assert np.ptp(P[:, 0]) > 0.03 and np.ptp(P[:, 1]) > 0.02      # a real XY excursion
    assert np.ptp(T) > 0 or gravity == (0.0, 0.0, 0.0)
    drift = np.abs(dE).max() / T.max()
    assert drift < 1e-11, drift


@pytest.mark.parametrize("gravity", [(0.0, -9.81, 0.0), (1.3, -9.81, 2.2)], ids=["spec", "tilted"])
def test_holding_force_keeps_the_robot_still(rng, gravity):
    """f = G(q) at rest: measured drift over 2 s is exactly 0 m (qdd = M^-1 (G - G));
    a 1e-4 relative error in G moves the robot by ~5e-5 m in the same time."""
    robot = RobotParams.paper().replace(gravity=gravity)
    model = RigidRodModel(robot)
    pts = np.vstack([[0.0, 0.0, robot.z_min], sample_points(robot, rng, 3)])
    for p0 in pts:
        plant = RigidRodPlant(robot, physics_dt=1e-3)
        q0 = kin.inverse(robot, p0)
        G = model.gravity(q0)
        plant.reset(q0, np.zeros(3))
        drift = 0.0
        for _ in range(20):
            plant.step(G, 100)
            q, qd, _ = plant.measure()
            drift = max(drift, np.abs(q - q0).max())
        assert drift < 1e-12
        assert np.abs(qd).max() < 1e-12
        plant.reset(q0, np.zeros(3))
        plant.step(1.0001 * G, 2000)
        assert np.abs(plant.q - q0).max() > 1e-6        # the test can see a wrong G


def closed_form_error(e0, ed0, kp, kv, t):
    """Solution of e'' + Kv e' + Kp e = 0 for diagonal gains (overdamped roots)."""
    out = np.empty((t.size, 3))
    for i in range(3):
        disc = np.sqrt(kv[i] ** 2 / 4 - kp[i])
        s1, s2 = -kv[i] / 2 + disc, -kv[i] / 2 - disc
        A = (ed0[i] - s2 * e0[i]) / (s1 - s2)
        out[:, i] = A * np.exp(s1 * t) + (e0[i] - A) * np.exp(s2 * t)
    return out


def discrete_zoh_error(res, kp, kv):
    """Error of a plant whose acceleration is exactly the held command
    a_k = qdd_d + Kv e'_k + Kp e_k over each control period (the ideal ZOH loop)."""
    T = res.t[1] - res.t[0]
    q, qd = res.q[0].copy(), res.qd[0].copy()
    out = np.empty_like(res.q)
    for k in range(res.t.size):
        out[k] = res.q_ref[k] - q
        a = res.qdd_ref[k] + kv @ (res.qd_ref[k] - qd) + kp @ (res.q_ref[k] - q)
        q, qd = q + T * qd + 0.5 * T * T * a, qd + T * a
    return out


def run_ctc(robot, model, rate, kp=KP, kv=KV, duration=1.0):
    plant = RigidRodPlant(robot, physics_dt=1.0 / rate)
    return simulate(plant, ComputedTorque(model, kp, kv), Helix.paper(), duration,
                    control_rate=rate, engine="compiled")


def test_ctc_on_its_own_plant_gives_the_linear_error_dynamics(robot):
    """CTC with the plant's own model on the paper helix from the paper's start
    (25 mm initial error): the joint error follows e'' + Kv e' + Kp e = 0.

    The controller is digital (zero-order hold), so the loop matches the
    continuous solution only to O(T): measured 3.6e-4 (10 kHz) and 1.8e-4
    (20 kHz) of max |e|, halving with T. Against the exact discrete-time response
    of the held command it matches to 3.4e-7 (20 kHz); what is left is the change
    of M, c, G within one period. The paper's own (mass-split) model on the same
    plant misses the discrete response by 3.2e-3 of max |e| (model error, not
    timing), 9000 times more.
    """
    model = RigidRodModel(robot)
    dev = {}
    for rate in (10000, 20000):
        res = run_ctc(robot, model, rate)
        e = res.joint_error
        ed0 = res.qd_ref[0] - res.qd[0]
        scale = np.abs(e).max()
        assert scale > 0.01                                      # the initial error is real
        dev[rate] = np.abs(e - closed_form_error(e[0], ed0, KP, KV, res.t)).max() / scale
        disc = np.abs(e - discrete_zoh_error(res, np.diag(KP), np.diag(KV))).max() / scale
        assert disc < 2e-6 * (20000 / rate), (rate, disc)
    assert dev[20000] < 3e-4
    assert 1.8 < dev[10000] / dev[20000] < 2.2                    # first order in T
    # model mismatch shows: the paper's model on the rigid-rod plant
    res = run_ctc(robot, MassSplitModel(robot, 0.5), 20000)
    e = res.joint_error
    mism = np.abs(e - discrete_zoh_error(res, np.diag(KP), np.diag(KV))).max() / np.abs(e).max()
    assert mism > 100 * 3.4e-7


def test_ctc_linear_error_dynamics_with_full_gain_matrices(robot):
    """Coupled SPD gains: the error follows x' = [[0, I], [-Kp, -Kv]] x (expm);
    measured 1.9e-4 of max |e| at 20 kHz (the O(T) hold effect, as above)."""
    kp = np.array([[1500.0, 80.0, -20.0], [80.0, 1400.0, 35.0], [-20.0, 35.0, 1600.0]])
    kv = np.array([[200.0, -5.0, 3.0], [-5.0, 180.0, 7.0], [3.0, 7.0, 220.0]])
    res = run_ctc(robot, RigidRodModel(robot), 20000, kp, kv, duration=0.5)
    e = res.joint_error
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-kp, -kv]])
    x0 = np.concatenate([e[0], res.qd_ref[0] - res.qd[0]])
    idx = np.arange(0, res.t.size, 200)
    pred = np.array([(expm(A * res.t[k]) @ x0)[:3] for k in idx])
    assert np.abs(e[idx] - pred).max() / np.abs(e).max() < 3e-4


def test_loop_holds_the_force_for_one_control_period(robot):
    """The result is the plant stepped n_sub times under the controller's force
    computed from the state at each tick (zero-order hold), with the last force
    logged but not applied."""
    ctc = ComputedTorque(MassSplitModel(robot), 1500.0, 200.0)
    plant = RigidRodPlant(robot, physics_dt=2.5e-4)
    res = simulate(plant, ctc, Helix.paper(), 0.05, control_rate=1000, engine="python")
    mine = RigidRodPlant(robot, physics_dt=2.5e-4)
    mine.reset(res.q[0], np.zeros(3))
    assert np.allclose(res.q[0], kin.inverse(robot, [0.0, 0.0, robot.z_min]), atol=1e-15)
    for k in range(res.t.size):
        q, qd, p = mine.measure()
        assert np.array_equal(q, res.q[k]) and np.array_equal(qd, res.qd[k])
        f = ctc(res.t[k], q, qd, JointReference(res.q_ref[k], res.qd_ref[k], res.qdd_ref[k]))
        assert np.array_equal(f, res.f[k])
        mine.step(f, 4)


@pytest.mark.parametrize("rate, dt", [(300.0, 1e-3), (2000.0, 1e-3), (1000.0, 3e-4)])
def test_control_period_not_divided_by_physics_step_is_refused(robot, rate, dt):
    plant = RigidRodPlant(robot, physics_dt=dt)
    ctc = ComputedTorque(MassSplitModel(robot), 1500.0, 200.0)
    with pytest.raises(ParameterError, match="physics step"):
        simulate(plant, ctc, Helix.paper(), 0.1, control_rate=rate)


SENSORS = [None, SensorModel(position_noise=2e-5, velocity_noise=1e-4, quantization=1e-6,
                             delay=2, dropout=0.1, seed=11)]


@pytest.mark.parametrize("sensor", SENSORS, ids=["ideal", "noisy-delayed-dropout-quantised"])
@pytest.mark.parametrize("kind", ["ctc", "pid"])
def test_compiled_and_python_engines_agree(robot, kind, sensor):
    """Both engines run the same loop: agreement to 1e-12 (measured: bit-identical,
    difference 0.0 in q, qd and f, for CTC and PID, ideal and non-ideal sensor)."""
    def make():
        if kind == "ctc":
            return ComputedTorque(MassSplitModel(robot, 0.5), 1500.0, 200.0)
        return PID(2500.0, 200.0, 350.0)
    out = {}
    for engine in ("compiled", "python"):
        plant = RigidRodPlant(robot, physics_dt=1e-3)
        out[engine] = simulate(plant, make(), Helix.paper(), 1.0, control_rate=1000,
                               sensor=sensor, engine=engine)
        assert out[engine].meta["engine"] == engine
    a, b = out["compiled"], out["python"]
    assert a.complete and b.complete
    for name in ("q", "qd", "p", "f"):
        x, y = getattr(a, name), getattr(b, name)
        scale = max(1.0, np.abs(x).max())
        assert np.abs(x - y).max() <= 1e-12 * scale, name
    # the sensor model really changes the run (so the comparison is not trivial)
    if sensor is not None:
        ideal = simulate(RigidRodPlant(robot, physics_dt=1e-3), make(), Helix.paper(), 1.0,
                         control_rate=1000, engine="compiled")
        assert np.abs(ideal.f - a.f).max() > 1e-3
