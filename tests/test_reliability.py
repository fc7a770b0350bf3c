"""Findings of the adversarial campaign (issue 13) that concern the loop, the
plants and their options: each failed before its fix."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import lindelta as ld
from lindelta.config import Experiment, paper_experiment, run_experiment
from lindelta.errors import ConfigError, SimulationError

ROBOT = ld.RobotParams.paper()
LINDELTA = [sys.executable, "-m", "lindelta"]


def ctc(robot=ROBOT, **kw):
    return ld.ComputedTorque(ld.MassSplitModel(robot), 1500, 200, **kw)


# --------------------------------------------------------------------------- #
# 2. reported forces are the applied forces
def test_engine_clipped_forces_are_reported_as_applied():
    exp = paper_experiment("ctc", plant="mujoco").with_overrides({"simulation.duration": 1.0})
    by_engine = run_experiment(exp.with_overrides({"plant.ctrlrange": 10.0}))
    by_loop = run_experiment(exp.with_overrides({"simulation.force_limit": 10.0}))
    assert np.abs(by_engine.f[:-1]).max() <= 10.0 + 1e-12
    assert np.abs(by_engine.f[:-1]).max() == pytest.approx(10.0)  # it does clip
    np.testing.assert_allclose(by_engine.f[:-1], by_loop.f[:-1], atol=1e-9)
    np.testing.assert_allclose(by_engine.p, by_loop.p, atol=1e-12)


# --------------------------------------------------------------------------- #
# 3. friction too stiff for RK4 is refused with the bound, not run to a blow-up
@pytest.mark.parametrize("coulomb", [1e4, 1e5])
def test_stiff_coulomb_friction_is_refused_with_the_step_that_would_work(coulomb):
    exp = paper_experiment("ctc", plant="rigid-rod")
    with pytest.raises(ConfigError) as info:
        exp.with_overrides({"plant.coulomb": coulomb})
    msg = str(info.value)
    assert "[plant] coulomb" in msg and "RK4" in msg and "physics_dt <=" in msg
    assert info.value.table == "plant" and info.value.key.startswith("coulomb")


def test_friction_within_the_bound_runs_and_only_dissipates():
    # 2 N Coulomb at 1 ms is inside RK4's limit: accepted; the free robot slows down
    plant = ld.RigidRodPlant(ROBOT.replace(gravity=(0.0, 0.0, 0.0)), coulomb=2.0, viscous=1.0)
    q0 = ld.kinematics.inverse(ROBOT, [0.0, 0.0, 0.5])
    plant.reset(q0, np.array([0.05, -0.02, 0.01]))
    model = ld.RigidRodModel(ROBOT.replace(gravity=(0.0, 0.0, 0.0)))
    e = [model.energy(*plant.measure()[:2])]
    for _ in range(200):
        assert plant.step(np.zeros(3), 5) is None
        e.append(model.energy(*plant.measure()[:2]))
    assert np.all(np.diff(e) <= 1e-12) and e[-1] < 0.5 * e[0]


# --------------------------------------------------------------------------- #
# 7. "complete" means the run did what was asked, on every plant
@pytest.mark.parametrize("plant", ["rigid-rod", "mujoco"])
@pytest.mark.parametrize("override", [{"simulation.control_rate": 1.0,
                                       "plant.physics_dt": 1e-3 if False else 1e-3},
                                      {"simulation.force_limit": 1e-300}])
def test_runs_that_lose_the_robot_end_incomplete(plant, override):
    exp = paper_experiment("ctc", plant=plant).with_overrides(
        {"simulation.duration": 4.0, **override})
    res = run_experiment(exp, on_failure="return")
    assert not res.complete
    assert any(w in res.message for w in ("tracking error", "left the workspace",
                                          "reached its range", "diverged", "tilt")), res.message
    assert "at t = " in res.message


def test_a_joint_range_that_binds_ends_the_run_naming_the_joint():
    exp = paper_experiment("ctc", plant="mujoco").with_overrides(
        {"simulation.duration": 2.0, "plant.xy_radius": 0.012, "plant.hinge_margin_deg": 0.0,
         "simulation.start": "reference"})
    res = run_experiment(exp, on_failure="return")
    assert not res.complete and "reached its range" in res.message
    assert "universal joint" in res.message or "slider" in res.message


def test_xy_radius_zero_is_refused():
    with pytest.raises(ConfigError, match=r"\[plant\] xy_radius: must be > 0"):
        paper_experiment("ctc").with_overrides({"plant.xy_radius": 0})


# --------------------------------------------------------------------------- #
# 11, 12, 16: plant options and masses are checked before anything is claimed
@pytest.mark.parametrize("key,value,words", [
    ("plant.solref", "x", "[plant] solref"),
    ("plant.solimp", ["a", "b"], "[plant] solimp"),
    ("plant.solimp", [0.9, 0.95, 0.001, 0.5], "[plant] solimp"),
    ("plant.solimp", [1.5, 0.95, 0.001, 0.5, 2], "dmin and dmax"),
    ("plant.xy_radius", "x", "[plant] xy_radius"),
    ("plant.ctrlrange", "x", "[plant] ctrlrange"),
    ("plant.ctrlrange", 10 ** 400, "[plant] ctrlrange"),
    ("plant.slider_margin", [1], "[plant] slider_margin"),
    ("plant.slider_margin", -0.01, "[plant] slider_margin"),
    ("plant.platform_thickness", 1e300, "[plant] platform_thickness"),
    ("plant.platform_thickness", 5e-324, "[plant] platform_thickness"),
    ("plant.integrator", "rk4", "did you mean 'RK4'"),
    ("plant.stiffness", 1.0, "unknown key"),
    ("robot.m_l", 0.0, "[robot] m_l"),
    ("robot.m_l", 1e-12, "[robot] m_l"),
    ("robot.parallelogram_width", 0.0, "[robot] parallelogram_width"),
])
def test_hostile_plant_options_are_refused_at_load(key, value, words):
    with pytest.raises(ConfigError) as info:
        paper_experiment("ctc", plant="mujoco").with_overrides({key: value})
    assert words in str(info.value), str(info.value)


def test_hostile_options_leave_no_running_marker(tmp_path):
    cfg = tmp_path / "x.toml"
    cfg.write_text('[controller]\ntype = "ctc"\nkp = 1500.0\nkv = 200.0\n'
                   '[robot]\nm_l = 0.0\n[simulation]\nduration = 0.1\n')
    out = tmp_path / "out"
    r = subprocess.run(LINDELTA + ["simulate", str(cfg), "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "[robot] m_l" in r.stderr and "rigid-rod" in r.stderr
    assert not out.exists()


# --------------------------------------------------------------------------- #
# 18: messages that name what happened
def test_a_controller_returning_the_wrong_shape_is_named_so():
    class Bad:
        def __call__(self, t, q, qd, ref):
            return np.zeros(2)

        def reset(self):
            pass

    with pytest.raises(SimulationError, match=r"returned an array of shape \(2,\)"):
        ld.simulate(ld.RigidRodPlant(ROBOT), Bad(), ld.Helix.paper(), 0.1)


def test_limit_messages_print_enough_digits():
    from lindelta import status as S

    msg = S.message(S.CONSTRAINT_GAP, 0.5, [1.00000432e-5, 1e-5])
    assert "1.00000" in msg and "1e-05" in msg


# --------------------------------------------------------------------------- #
# 10: Ctrl-C ends a run cleanly on both plants: exit 130, samples saved
# a short physics step keeps the run busy for many seconds on any machine (a
# 600-s run at 1 ms ended in under 2 s on a fast one, and the Ctrl-C then
# fell on the writing of its results), with few samples to keep
@pytest.mark.parametrize("plant,duration,physics_dt", [("rigid-rod", 60.0, 1e-5),
                                                       ("mujoco", 60.0, 2e-4)])
def test_ctrl_c_saves_the_samples_and_exits_130(tmp_path, plant, duration, physics_dt):
    cfg = tmp_path / "hold.toml"
    cfg.write_text('[trajectory]\ntype = "hold"\npoint = [0.0, 0.0, 0.5]\n'
                   '[controller]\ntype = "ctc"\nkp = 1500.0\nkv = 200.0\n'
                   f'[plant]\ntype = "{plant}"\nphysics_dt = {physics_dt}\n'
                   f'[simulation]\nduration = {duration}\nstart = [0.0, 0.0, 0.5]\n')
    out = tmp_path / "out"
    # SIGINT at its default in the child, as in a terminal (a suite run in the
    # background of a shell, e.g. under nohup, would have it ignored)
    p = subprocess.Popen(LINDELTA + ["simulate", str(cfg), "--out", str(out)],
                         stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.time()
    while not (out / "RUNNING").exists() and time.time() - t0 < 120:
        time.sleep(0.02)
    time.sleep(2.5)
    p.send_signal(signal.SIGINT)
    err = p.communicate(timeout=120)[1]
    assert p.returncode == 130, err
    assert "Traceback" not in err and "interrupted at t = " in err
    doc = json.loads((out / "results.json").read_text())
    assert doc["complete"] is False and doc["message"].startswith("interrupted at t = ")
    assert not (out / "RUNNING").exists()
    lines = (out / "timeseries.csv").read_text().splitlines()
    assert len(lines) > 2


# --------------------------------------------------------------------------- #
# 19: a run too long to keep in memory is refused with what it would need
def test_a_run_too_long_for_memory_is_refused_with_the_estimate():
    from lindelta.simulation import BYTES_PER_TICK, MAX_RUN_BYTES, MAX_TICKS

    assert MAX_TICKS * BYTES_PER_TICK <= MAX_RUN_BYTES
    exp = paper_experiment("ctc", plant="rigid-rod")
    with pytest.raises(ConfigError) as info:
        exp.with_overrides({"simulation.duration": 1e4})   # 1e7 periods at 1 kHz
    msg = str(info.value)
    assert "[simulation] duration" in msg and "GB of memory" in msg and "9.2 GB" in msg
    with pytest.raises(ld.ParameterError, match="GB of memory"):
        ld.simulate(ld.RigidRodPlant(ROBOT), ctc(), ld.Helix.paper(), 1e4)


# --------------------------------------------------------------------------- #
# a slider that leaves its stroke ends the run, on the plant that has no stops
def test_leaving_the_rail_stroke_ends_the_run_naming_the_slider():
    robot = ROBOT.replace(q_min=0.15, q_max=0.6)
    q0 = ld.kinematics.inverse(robot, [0.0, 0.0, 0.5])
    # no force at all: with gravity along the rails the robot falls below q_min
    fall = robot.replace(gravity=(0.0, 0.0, -9.81))

    class Off:
        def __call__(self, t, q, qd, ref):
            return np.zeros(3)

        def reset(self):
            pass

    res = ld.simulate(ld.RigidRodPlant(fall), Off(), ld.Hold(point=(0.0, 0.0, 0.5)), 2.0,
                      start=[0.0, 0.0, 0.5], on_failure="return", max_tracking_error=np.inf)
    assert not res.complete and "left its stroke" in res.message, res.message
    # the run keeps the samples inside; it ends after about a free fall of
    # q0 - q_min (the rods slow the sliders a little)
    assert res.q[-1].min() >= 0.15 and res.t[-1] == pytest.approx(
        np.sqrt(2 * (q0.min() - 0.15) / 9.81), rel=0.5)
