"""The simulation loop and the library's errors (issue 18): Ctrl-C is
honoured within a bounded amount of physics work whatever the physics step,
a run's physics-step count is bounded before it starts, and wrong input
raises lindelta's own errors naming what is wrong."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import lindelta as ld
from lindelta import kinematics
from lindelta.errors import LindeltaError, ParameterError, SimulationError

from conftest import MINIMAL_EXPERIMENT as BASE  # noqa: E402


def _ctc(robot):
    return ld.ComputedTorque(ld.MassSplitModel(robot), 1500.0, 200.0)


@pytest.mark.parametrize("start", [[0.0, 0.0, 5.0], [0.0, 0.0, -5.0], [5.0, 5.0, 5.0],
                                   [1.0, 0.0, 0.5]])
def test_unreachable_start_is_refused_naming_the_start(robot, start):
    with pytest.raises(ParameterError, match="start point") as info:
        ld.simulate(ld.RigidRodPlant(robot), _ctc(robot), ld.Helix.paper(), 0.01, start=start)
    assert "start" in info.value.keys


@pytest.mark.parametrize("fn", ["inverse", "forward", "jacobian", "in_workspace"])
@pytest.mark.parametrize("bad", [None, "robot"])
def test_kinematics_refuse_what_is_not_a_robot(fn, bad):
    with pytest.raises(ParameterError, match="RobotParams"):
        getattr(kinematics, fn)(bad, [0.0, 0.0, 0.5])


def test_a_python_controller_that_raises_is_named_with_its_message(robot):
    def law(t, q, qd, ref):
        if t > 0.004:
            raise RuntimeError("gain table has no entry for t")
        return np.zeros(3)
    law.reset = lambda: None
    with pytest.raises(SimulationError) as info:
        ld.simulate(ld.RigidRodPlant(robot), law, ld.Hold(point=[0, 0, robot.z_min]), 0.01)
    msg = str(info.value)
    assert "RuntimeError" in msg and "gain table has no entry for t" in msg, msg
    assert "not numbers" not in msg
    assert info.value.result is not None and not info.value.result.complete
    assert isinstance(info.value.__cause__, RuntimeError)  # the traceback is kept


def test_physics_step_count_is_bounded_before_the_run(tmp_path):
    """20 s at 1 kHz with a 1e-8 s step: 2e9 RK4 steps (about 50 min) are
    refused at once, with the count, and nothing is written."""
    cfg = tmp_path / "long.toml"
    cfg.write_text(BASE.replace('type = "rigid-rod"', 'type = "rigid-rod"\nphysics_dt = 1e-8')
                   .replace("duration = 0.2", "duration = 20.0"))
    out = tmp_path / "out"
    try:
        proc = subprocess.run([sys.executable, "-m", "lindelta", "simulate", str(cfg),
                               "--out", str(out)], capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        pytest.fail("a run of 2e9 physics steps was started instead of refused")
    assert proc.returncode == 2, proc.stderr
    assert "2e+09 physics steps" in proc.stderr and "1e+09" in proc.stderr, proc.stderr
    assert not out.exists()


def test_ctrl_c_is_honoured_with_a_tiny_physics_step(tmp_path):
    """1e5 RK4 steps per control period, a 2-s run (2e8 steps, minutes):
    Ctrl-C after it started stops it within seconds, marked incomplete."""
    cfg = tmp_path / "slow.toml"
    cfg.write_text(BASE.replace('type = "rigid-rod"', 'type = "rigid-rod"\nphysics_dt = 1e-8')
                   .replace("duration = 0.2", "duration = 2.0"))
    out = tmp_path / "out"
    env = dict(os.environ)
    proc = subprocess.Popen([sys.executable, "-m", "lindelta", "simulate", str(cfg),
                             "--out", str(out)], stderr=subprocess.PIPE, text=True, env=env)
    try:
        # the run says how long it will take once its first chunk ran
        got = []
        reader = threading.Thread(target=lambda: got.append(proc.stderr.readline()),
                                  daemon=True)
        reader.start()
        reader.join(timeout=180)
        line = got[0] if got else ""
        assert "physics steps" in line and "Ctrl-C" in line, line
        assert proc.poll() is None
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        t0 = time.perf_counter()
        try:
            code = proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            pytest.fail("Ctrl-C was not honoured within 30 s")
        waited = time.perf_counter() - t0
        err = line + proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert code == 130, err
    assert "interrupted at t =" in err, err
    assert waited < 15, waited
    import json
    doc = json.loads((out / "results.json").read_text())
    assert doc["complete"] is False


def test_library_errors_are_lindelta_errors(robot):
    with pytest.raises(LindeltaError):
        kinematics.inverse(None, [0, 0, 0.5])
