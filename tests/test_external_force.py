"""simulate(external_force=...): a force on the rails the controller does not
know, applied by every plant beside the actuator force and never clipped by
the actuators' limits."""

import numpy as np
import pytest

import lindelta as ld
from lindelta.config import Experiment, run_experiment
from lindelta.plants import make_plant

PRINTER = ld.RobotParams(a=0.12, c=0.02, d=0.03, L=0.25, z_min=0.25, z_max=0.45, m_p=0.1,
                         m_s=0.15, m_l=0.02, gravity=(0, 0, -9.81), rod_radius=0.003,
                         parallelogram_width=0.04)
P0 = np.array([0.01, -0.005, 0.35])


class Const:
    """A Python controller that always commands ``f`` (runs the Python loop)."""

    def __init__(self, f):
        self.f = np.asarray(f, dtype=float)

    def __call__(self, t, q, qd, ref):
        return self.f

    def reset(self):
        pass


def gravity_force(robot):
    q0 = ld.kinematics.inverse(robot, P0)
    return ld.RigidRodModel(robot).gravity(q0)


@pytest.mark.parametrize("plant_name", ["rigid-rod", "mujoco"])
def test_external_force_acts_like_the_actuator_force_but_is_not_logged(plant_name):
    """Holding still with the gravity force supplied by the actuators, or by
    the external force with the actuators at zero, is the same motion; the
    logged (actuator) force is the controller's."""
    G = gravity_force(PRINTER)
    runs = {}
    for how, ctrl, fe in (("actuator", Const(G), None), ("external", Const(np.zeros(3)), G)):
        plant = make_plant(plant_name, PRINTER)
        runs[how] = ld.simulate(plant, ctrl, ld.Hold(point=P0), 0.3, start=P0,
                                external_force=fe)
    a, e = runs["actuator"], runs["external"]
    assert a.complete and e.complete
    tol = 0.0 if plant_name == "rigid-rod" else 1e-12   # same arithmetic up to summation order
    assert np.abs(a.q - e.q).max() <= tol
    assert np.abs(e.f).max() == 0.0 and np.allclose(a.f[:-1], G)
    assert e.meta["external_force_n"] == pytest.approx(G.tolist())
    # and the force really does something: without it the robot falls
    plant = make_plant(plant_name, PRINTER)
    fall = ld.simulate(plant, Const(np.zeros(3)), ld.Hold(point=P0), 0.3, start=P0,
                       on_failure="return")
    assert np.abs(fall.q[-1] - fall.q[0]).max() > 1e-3


def test_actuator_limits_never_clip_the_external_force():
    """MuJoCo's ctrlrange of 0.01 N clips the actuators, not the 2 N-scale
    external force that holds the printer robot up."""
    G = gravity_force(PRINTER)
    assert np.abs(G).max() > 1.0
    plant = make_plant("mujoco", PRINTER, ctrlrange=0.01)
    res = ld.simulate(plant, Const(np.zeros(3)), ld.Hold(point=P0), 0.3, start=P0,
                      external_force=G)
    assert res.complete
    assert np.abs(res.q - res.q[0]).max() < 1e-6


def test_time_varying_external_force_equals_the_same_force_commanded():
    """A function of t, held per control period like the actuator force: a
    controller commanding G + u(t_k) and one commanding G with u as the
    external force give the same run on the rigid-rod plant (to rounding)."""
    G = gravity_force(PRINTER)

    def u(t):
        return 0.1 * np.stack([np.sin(7 * t), 0.5 * np.cos(3 * t), 0.2 * t], axis=1)

    class Plus(Const):
        def __call__(self, t, q, qd, ref):
            return self.f + u(np.array([t]))[0]

    plant = make_plant("rigid-rod", PRINTER)
    a = ld.simulate(plant, Plus(G), ld.Hold(point=P0), 0.5, start=P0, max_tracking_error=1.0)
    b = ld.simulate(plant, Const(G), ld.Hold(point=P0), 0.5, start=P0, external_force=u,
                    max_tracking_error=1.0)
    assert np.abs(a.q - b.q).max() < 1e-15
    assert np.abs(a.q[-1] - a.q[0]).max() > 1e-4  # the force moved it
    assert b.meta["external_force_n"].startswith("function ")


def test_compiled_controller_rejects_the_unknown_force_on_both_plants():
    """ADRC (compiled) holds a point under 5 N on rail 1 that it does not know:
    the force moves the platform, and the observer brings it back."""
    robot = PRINTER
    ctrl = ld.controllers.make_controller("adrc", {"omega_c": 30.0, "omega_o": 150.0}, robot)
    for plant_name, tol in (("rigid-rod", 1e-9), ("mujoco", 2e-6)):
        plant = make_plant(plant_name, robot)
        res = ld.simulate(plant, ctrl, ld.Hold(point=P0), 3.0, start=P0,
                          external_force=[5.0, 0.0, 0.0])
        assert res.meta["engine"] == "compiled"
        err = np.linalg.norm(res.task_error, axis=1)
        assert err.max() > 1e-3, plant_name
        assert err[-1] < tol, (plant_name, err[-1])


@pytest.mark.parametrize("bad, words", [
    ([1.0, 2.0], "3 numbers"),
    ("x", "3 numbers"),
    ([np.nan, 0, 0], "rail 1"),
    ([0, 0, 1e300], "rail 3"),
    (lambda t: np.zeros((t.size, 2)), "returned shape"),
    (lambda t: np.full((t.size, 3), np.inf), "finite"),
    (lambda t: 1 / 0, None),
])
def test_bad_external_force_is_refused_naming_it(bad, words):
    plant = make_plant("rigid-rod", PRINTER)
    if words is None:  # a function that raises something else is the user's bug: it propagates
        with pytest.raises(ZeroDivisionError):
            ld.simulate(plant, Const(np.zeros(3)), ld.Hold(point=P0), 0.1, start=P0,
                        external_force=bad)
        return
    with pytest.raises(ld.ParameterError) as exc:
        ld.simulate(plant, Const(np.zeros(3)), ld.Hold(point=P0), 0.1, start=P0,
                    external_force=bad)
    assert "external_force" in str(exc.value) and words in str(exc.value)
    assert exc.value.keys == ("external_force",)


def test_config_key_simulation_external_force(tmp_path):
    """[simulation] external_force in a config is the same as the API's."""
    G = gravity_force(PRINTER)
    exp = Experiment.from_dict({
        "robot": PRINTER.to_dict(),
        "trajectory": {"type": "hold", "point": P0.tolist()},
        "controller": {"type": "pd-gravity", "omega_n": 20.0, "zeta": 1.0},
        "plant": {"type": "rigid-rod"},
        "simulation": {"duration": 0.2, "start": P0.tolist(), "external_force": G.tolist()},
    }, source="test")
    res = run_experiment(exp)
    assert res.meta["external_force_n"] == pytest.approx(G.tolist())
    # pd-gravity already supplies G, so the external G pushes it up; the error shows it
    assert np.linalg.norm(res.task_error[-1]) > 1e-4
    with pytest.raises(ld.ConfigError) as exc:
        exp.with_overrides({"simulation.external_force": [1.0, "a", 2.0]})
    assert "external_force" in str(exc.value)
