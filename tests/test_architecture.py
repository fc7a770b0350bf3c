"""The worked examples of docs/architecture.md, run as written: a user's own
controller, trajectory and plant, each one file, registered by defining it,
usable from Python and from a config file, and compiled."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import numpy as np
import pytest

import lindelta as ld
from lindelta.config import Experiment, build
from lindelta.controllers import CONTROLLERS
from lindelta.plants import PLANTS
from lindelta.trajectories import TRAJECTORIES

from robots import PRINTER

DOC = Path(__file__).resolve().parents[1] / "docs" / "architecture.md"
ROBOT = ld.RobotParams.paper()


def blocks() -> dict:
    """The python blocks of the doc, by the file name in their first comment."""
    out = {}
    for code in re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S):
        m = re.match(r"# (\w+\.py)", code)
        if m:
            out[m.group(1)] = code
    return out


@pytest.fixture
def user_module(tmp_path):
    """Write one block to a file of its own, import it, and unregister what it
    registered afterwards (the registries are global)."""
    before = (dict(CONTROLLERS), dict(TRAJECTORIES), dict(PLANTS))
    loaded = []

    def load(name):
        path = tmp_path / name
        path.write_text(blocks()[name])
        spec = importlib.util.spec_from_file_location(path.stem, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[path.stem] = mod
        spec.loader.exec_module(mod)
        loaded.append(path.stem)
        return mod

    yield load
    for reg, old in zip((CONTROLLERS, TRAJECTORIES, PLANTS), before):
        reg.clear()
        reg.update(old)
    for name in loaded:
        sys.modules.pop(name, None)


def test_the_doc_has_the_three_examples():
    assert set(blocks()) >= {"my_pd.py", "circle.py", "free_sliders.py"}


def test_a_users_controller_runs_compiled_and_matches_its_python_twin(user_module):
    mod = user_module("my_pd.py")
    assert CONTROLLERS["my-pd"] is mod.MyPD
    plant = ld.RigidRodPlant(PRINTER)
    ref = ld.Hold(point=(0.0, 0.01, 0.35))
    ctl = mod.MyPD(kp=3000.0, kd=120.0)
    res = ld.simulate(plant, ctl, ref, 1.0, start=[0.0, 0.0, 0.35])
    assert res.meta["engine"] == "compiled" and res.complete
    # the law's own state: one call per tick
    assert ctl.state[0] == res.t.size

    class Twin:  # the same law as a plain Python callable
        def __call__(self, t, q, qd, r):
            return 3000.0 * (r.q - q) + 120.0 * (r.qd - qd)

        def reset(self):
            pass

    twin = ld.simulate(ld.RigidRodPlant(PRINTER), Twin(), ref, 1.0, start=[0.0, 0.0, 0.35])
    assert twin.meta["engine"] == "python"
    np.testing.assert_allclose(res.q, twin.q, rtol=0, atol=1e-13)
    # a PD without gravity compensation settles with the offset G / Kp
    G = ld.RigidRodModel(PRINTER).gravity(res.q_ref[-1])
    np.testing.assert_allclose(res.q_ref[-1] - res.q[-1], G / 3000.0, rtol=0.02)


def test_a_users_controller_from_a_config_file(user_module):
    user_module("my_pd.py")
    d = {"robot": {}, "trajectory": {"type": "hold", "point": [0.0, 0.0, 0.5]},
         "controller": {"type": "my-pd", "kp": 4000.0, "kd": 150.0},
         "plant": {"type": "rigid-rod"}, "simulation": {"duration": 0.2, "start": [0, 0, 0.5]}}
    exp = Experiment.from_dict(d)
    plant, ctl, traj, kw = build(exp)
    assert type(ctl).__name__ == "MyPD" and ctl.kp == 4000.0
    bad = dict(d, controller={"type": "my-pd", "kp": -1.0})
    with pytest.raises(ld.ConfigError, match=r"\[controller\] kp: must be > 0"):
        Experiment.from_dict(bad)
    typo = dict(d, controller={"type": "my-pd", "kp": 1.0, "kdd": 2.0})
    with pytest.raises(ld.ConfigError, match="did you mean 'kd'"):
        Experiment.from_dict(typo)


def test_a_users_trajectory_is_consistent_and_configurable(user_module):
    mod = user_module("circle.py")
    c = mod.Circle(centre=[0.0, 0.0, 0.45], radius=0.03, period=1.5)
    t = np.linspace(0.0, 3.0, 3001)
    p, pd, pdd = c.evaluate(t)
    h = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(p, h, axis=0)[1:-1], pd[1:-1], atol=1e-5)
    np.testing.assert_allclose(np.gradient(pd, h, axis=0)[1:-1], pdd[1:-1], atol=1e-4)
    assert np.allclose(np.linalg.norm(p[:, :2], axis=1), 0.03)
    d = {"trajectory": {"type": "circle", "centre": [0.0, 0.0, 0.45], "radius": 0.03},
         "controller": {"type": "ctc", "kp": 1500.0, "kv": 200.0},
         "plant": {"type": "rigid-rod"}, "simulation": {"duration": 1.0, "start": "reference"}}
    exp = Experiment.from_dict(d)
    assert exp.trajectory == mod.Circle(centre=(0.0, 0.0, 0.45), radius=0.03)
    res = ld.config.run_experiment(exp)
    assert res.complete and np.abs(res.task_error).max() < 1e-3
    # outside the workspace: refused by name, before anything runs
    far = dict(d, trajectory={"type": "circle", "centre": [0.0, 0.0, 0.45], "radius": 0.5})
    with pytest.raises(ld.ConfigError, match=r"\[trajectory\].*type = 'circle'"):
        Experiment.from_dict(far)


def test_a_users_plant_runs_compiled_with_the_right_physics(user_module):
    mod = user_module("free_sliders.py")
    plant = mod.FreeSliders(ROBOT, physics_dt=1e-4)
    q0 = ld.kinematics.inverse(ROBOT, [0.0, 0.0, 0.5])
    plant.reset(q0, np.zeros(3))
    f = np.array([0.3, -0.2, 0.1])
    assert plant.step(f, 1000) is None   # 0.1 s
    q, qd, p = plant.measure()
    np.testing.assert_allclose(qd, f / ROBOT.m_s * 0.1, rtol=1e-12)
    # semi-implicit Euler: q = q0 + f/m dt^2 n(n+1)/2
    np.testing.assert_allclose(q - q0, f / ROBOT.m_s * 1e-8 * 1000 * 1001 / 2, rtol=1e-9)
    np.testing.assert_allclose(p, ld.kinematics.forward(ROBOT, q), atol=1e-12)
    # in the loop, from a config file, under CTC (whose model does not match)
    d = {"trajectory": {"type": "hold", "point": [0.0, 0.0, 0.5]},
         "controller": {"type": "pid", "kp": 2500.0, "ki": 0.0, "kd": 350.0},
         "plant": {"type": "free-sliders"},
         "simulation": {"duration": 0.5, "start": [0.0, 0.01, 0.5]}}
    res = ld.config.run_experiment(Experiment.from_dict(d))
    assert res.meta["engine"] == "compiled" and res.complete
    assert np.abs(res.task_error[-1]).max() < 1e-3
