"""Adaptive computed torque (Slotine-Li, lindelta.controllers.adaptive):
its regressor and passivity property, and the issue's targets on MuJoCo."""

import numpy as np
import pytest

import lindelta as ld
from lindelta.config import Experiment, run_experiment
from lindelta.controllers import CONTROLLERS, AdaptiveComputedTorque
from lindelta.errors import ParameterError
from lindelta import regressor as R
from identification_common import PAPER, PRINTER, excitation

ODD = ld.RobotParams(a=0.2, c=0.02, d=0.04, L=0.3, z_min=0.26, z_max=0.5, m_p=0.3, m_s=0.4,
                     m_l=0.05, m_load=0.2, tower_angles_deg=(0, 125, 240),
                     gravity=(1.0, -3.0, -9.0))


@pytest.mark.parametrize("robot", [ODD, PRINTER], ids=["odd", "printer"])
def test_slotine_li_regressor(robot):
    """Y(q, qd, qd, qdd) is the identification regressor; M a + C v + G
    from it matches the rigid-rod model; Mdot - 2C is skew (finite
    differences of M along qd)."""
    rng = np.random.default_rng(0)
    th = R.physical_parameters(robot, "free")
    model = ld.RigidRodModel(robot)
    z = np.zeros(3)
    for _ in range(5):
        p = np.r_[rng.uniform(-0.02, 0.02, 2), rng.uniform(robot.z_min, robot.z_max)]
        q = ld.kinematics.inverse(robot, p)
        qd, qdd = rng.normal(0, 0.3, 3), rng.normal(0, 3, 3)
        assert np.abs(R.sl_regressor(robot, q, qd, qd, qdd) - R.regressor(robot, q, qd, qdd)).max() < 1e-12

        def M(q):
            G = R.sl_regressor(robot, q, z, z, z) @ th
            return np.column_stack([R.sl_regressor(robot, q, z, z, e) @ th - G for e in np.eye(3)])

        def C(q, qd):
            G = R.sl_regressor(robot, q, qd, z, z) @ th
            return np.column_stack([R.sl_regressor(robot, q, qd, e, z) @ th - G for e in np.eye(3)])

        Mq, Mref = M(q), model.mass_matrix(q)
        assert np.abs(Mq - Mref).max() < 1e-13 * np.abs(Mref).max()
        assert np.allclose(C(q, qd) @ qd, model.terms(q, qd)[1], rtol=1e-12, atol=1e-14)
        h = 1e-6
        Md = (M(q + h * qd) - M(q - h * qd)) / (2 * h)
        S = Md - 2 * C(q, qd)
        assert np.abs(S + S.T).max() < 1e-7 * np.abs(S).max()


def _max_after(res, t0):
    e = np.linalg.norm(res.task_error, axis=1)
    return float(e[res.t >= t0].max())


def test_unknown_payload_on_mujoco():
    """The paper's helix and start on MuJoCo with a 0.5 kg payload that no
    controller knows: the adaptive law's largest error after 2 s is at most
    a quarter of the paper's CTC's, and it has found the payload."""
    true = PAPER.replace(m_load=0.5)
    ctc = ld.ComputedTorque(ld.MassSplitModel(PAPER, 0.5), 1500, 200)
    ada = AdaptiveComputedTorque(PAPER)
    out = {}
    for name, ctl in (("ctc", ctc), ("adaptive", ada)):
        res = ld.simulate(ld.plants.make_plant("mujoco", true), ctl, ld.Helix.paper(),
                          duration=10.0, start="paper")
        assert res.meta["engine"] == "compiled"
        out[name] = _max_after(res, 2.0)
    assert out["ctc"] > 3e-3                      # the payload leaves CTC millimetres off
    assert out["adaptive"] <= 0.25 * out["ctc"], out
    assert ada.estimates["m_P"] == pytest.approx(true.m_p + true.m_load, rel=0.05)


def test_payload_estimate_on_an_exciting_trajectory():
    """The stored excitation on MuJoCo, 0.5 kg payload: m_P within 5 %."""
    true = PAPER.replace(m_load=0.5)
    tr = excitation("paper")
    ada = AdaptiveComputedTorque(PAPER, adapt="payload")
    ld.simulate(ld.plants.make_plant("mujoco", true), ada, tr, duration=tr.period,
                start=list(tr.start))
    assert ada.estimates["m_P"] == pytest.approx(true.m_p + true.m_load, rel=0.05)
    assert ada.estimates["m_s"] == PAPER.m_s          # not adapted in this mode


def test_all_parameters_with_noise_stay_bounded_for_60_s():
    """All nine parameters, masses 10-15 % off, friction unknown, sensor noise
    and quantisation, 60 s of the excitation: every estimate stays finite and
    in its box, and ends within 10 % of the truth; tracking improves."""
    true = PAPER.replace(m_load=0.5, m_p=PAPER.m_p * 1.1, m_s=PAPER.m_s * 0.9,
                         m_l=PAPER.m_l * 1.15)
    visc, coul = [2.0, 2.5, 1.8], [0.3, 0.4, 0.5]
    truth = R.physical_parameters(true, "exact", np.r_[visc, coul])
    tr = excitation("paper")
    ada = AdaptiveComputedTorque(PAPER, adapt="all")
    plant = ld.plants.make_plant("rigid-rod", true, viscous=visc, coulomb=coul)
    sensor = ld.SensorModel(position_noise=1e-5, velocity_noise=1e-3, quantization=1e-6, seed=3)
    res = ld.simulate(plant, ada, tr, duration=60.0, start=list(tr.start), sensor=sensor)
    th = ada.state[:9]
    assert np.isfinite(th).all()
    assert (th >= ada.lower).all() and (th <= ada.upper).all()
    assert (np.abs(th - truth) / truth).max() < 0.10, dict(zip(R.PARAMETRISATIONS["exact"].names, th))
    e = np.linalg.norm(res.task_error, axis=1)
    assert e[res.t >= 50].max() < 0.5 * e[(res.t >= 2) & (res.t < 10)].max()


def test_projection_keeps_the_box():
    """A box whose upper m_P is below the truth: the estimate stops there."""
    true = PAPER.replace(m_load=0.5)
    ada = AdaptiveComputedTorque(PAPER, upper=[0.4, 2, 1, 100, 100, 100, 100, 100, 100])
    ld.simulate(ld.RigidRodPlant(true), ada, ld.Helix.paper(), duration=3.0, start="paper")
    assert ada.estimates["m_P"] == 0.4


def test_plugin_config_and_bad_values():
    assert CONTROLLERS["adaptive"] is AdaptiveComputedTorque
    cfg = {"robot": {"m_load": 0.5},
           "controller": {"type": "adaptive", "adapt": "payload", "kd": 200.0, "lam": 20.0,
                          "model_robot": {"m_load": 0.0}},
           "plant": {"type": "rigid-rod"}, "simulation": {"duration": 3.0}}
    res = run_experiment(Experiment.from_dict(cfg))
    assert res.complete
    assert _max_after(res, 2.0) < 1e-3
    with pytest.raises(Exception, match="adapt"):
        Experiment.from_dict(dict(cfg, controller=dict(cfg["controller"], adapt="some")))
    with pytest.raises(ParameterError, match="gamma"):
        AdaptiveComputedTorque(PAPER, gamma=[1.0, 2.0])
    with pytest.raises(ParameterError, match="inside"):
        AdaptiveComputedTorque(PAPER, upper=[0.1] * 9)
