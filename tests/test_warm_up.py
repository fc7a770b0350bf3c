"""Warm-up of a run's own code, compile time kept apart from work time, and
sweeps on forked workers giving the same runs as anywhere else."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import numpy as np
import pytest

import lindelta as ld
from lindelta import simulation
from lindelta._jit import JIT_ENABLED, compile_seconds
from lindelta.sweep import run_sweep
from lindelta.sweep.executors import LocalPool

SWEEP = """
name = "warm-grid"
[sweep]
mode = "grid"
[sweep.grid]
"controller.kp" = [800.0, 1500.0, 3000.0]
"controller.kv" = [100.0, 250.0]
[base.controller]
type = "ctc"
kp = 1500.0
kv = 200.0
[base.plant]
type = "rigid-rod"
[base.simulation]
duration = 0.2
"""


def _lines(path: Path) -> list:
    return [json.loads(x) for x in path.read_text().splitlines() if x.strip()]


@pytest.mark.skipif(not JIT_ENABLED, reason="numba disabled")
def test_compile_seconds_counts_a_compile_once_and_not_a_compiled_call():
    import numba

    @numba.njit  # no cache: this compiles in every process
    def inner(x):
        return x * 2.0 + 1.0

    @numba.njit
    def outer(x):
        return inner(x) - 1.0

    c0 = compile_seconds()
    assert outer(1.5) == 3.0
    c1 = compile_seconds()
    assert c1 > c0  # the compile of outer (inner's inside it, counted once)
    assert outer(2.5) == 5.0
    assert compile_seconds() == c1  # a call of compiled code is no compile


def test_warm_up_runs_the_run_own_objects_and_leaves_them_as_fresh():
    robot = ld.RobotParams.paper()
    plant, traj = ld.RigidRodPlant(robot), ld.Helix.paper()
    ctrl = ld.PID.example(robot)
    spent = simulation.warm_up(plant, ctrl, traj, duration=0.3, control_rate=1000.0)
    assert spent >= 0.0
    after = ld.simulate(plant, ctrl, traj, 0.3)
    fresh = ld.simulate(ld.RigidRodPlant(robot), ld.PID.example(robot), traj, 0.3)
    for k in ("q", "qd", "p", "f"):
        np.testing.assert_array_equal(getattr(after, k), getattr(fresh, k))
    assert after.meta["compile_s"] == 0.0  # warmed: nothing left to compile


def test_warm_up_has_no_controller_or_plant_names():
    """The warm-up knows no controller or plant by name: it runs what it is
    given, or each registered controller's own ``example``."""
    for fn in (simulation.warm_up, simulation._warm_run):
        code = fn.__code__  # its names and constants, the docstring (the first) apart
        used = set(code.co_names) | {c for c in code.co_consts[1:] if isinstance(c, str)}
        for name in ("ComputedTorque", "PID", "MassSplitModel", "_example", "ctc", "pid",
                     "rigid-rod", "mujoco"):
            assert name not in used, (fn.__name__, name)
    from lindelta.controllers import CONTROLLERS

    robot = ld.RobotParams.paper()
    for cls in CONTROLLERS.values():
        ex = getattr(cls, "example", None)
        if ex is not None:
            assert isinstance(ex(robot), cls)
    assert hasattr(ld.ComputedTorque, "example") and hasattr(ld.PID, "example")


def test_warm_up_of_a_controller_defined_outside_lindelta():
    from lindelta.schema import REQUIRED, Field, Schema, real

    @ld.law
    def warm_pd_law(t, q, qd, qr, qdr, qddr, params, state, f):
        for i in range(3):
            f[i] = params[0] * (qr[i] - q[i]) + params[1] * (qdr[i] - qd[i])
        return 0

    class WarmPD(ld.Controller):
        name = "warm-pd-test"
        summary = "a PD law for the warm-up test"
        law = warm_pd_law
        schema = Schema(kp=Field(real(positive=True), REQUIRED, "N/m", "stiffness"),
                        kd=Field(real(nonneg=True), 0.0, "N s/m", "damping"))

        def __init__(self, kp, kd=0.0):
            self.kp, self.kd = float(kp), float(kd)

        def pack(self):
            return np.array([self.kp, self.kd])

    try:
        robot = ld.RobotParams.paper()
        plant = ld.RigidRodPlant(robot)
        simulation.warm_up(plant, WarmPD(3000.0, 300.0), ld.Helix.paper())
        if JIT_ENABLED:
            assert getattr(warm_pd_law, "_lindelta_ready", False)
        res = ld.simulate(plant, WarmPD(3000.0, 300.0), ld.Helix.paper(), 0.05)
        assert res.complete and res.meta["compile_s"] == 0.0
    finally:
        from lindelta.controllers import CONTROLLERS

        CONTROLLERS.remove("warm-pd-test")


def test_simulate_and_workspace_record_compile_time_apart():
    robot = ld.RobotParams.paper()
    res = ld.simulate(ld.RigidRodPlant(robot), ld.PID.example(robot), ld.Helix.paper(), 0.05)
    assert res.meta["compile_s"] >= 0.0
    from lindelta.workspace import analyse

    g = analyse(robot, n_points=2000).summary["grid"]
    assert g["compile_s"] >= 0.0 and g["evaluation_s"] >= 0.0


def test_local_pool_forks_on_linux_with_one_thread_else_spawns(monkeypatch):
    import sys
    import threading

    pool = LocalPool(2)
    monkeypatch.setattr(threading, "active_count", lambda: 1)
    monkeypatch.setattr(sys, "platform", "linux")
    assert pool._method() == "fork"
    monkeypatch.setattr(threading, "active_count", lambda: 2)
    assert pool._method() == "spawn"
    monkeypatch.setattr(threading, "active_count", lambda: 1)
    monkeypatch.setattr(sys, "platform", "darwin")
    assert pool._method() == "spawn"
    assert LocalPool(2, start_method="spawn")._method() == "spawn"


def test_a_sweep_gives_the_same_runs_forked_spawned_and_in_process(tmp_path, monkeypatch):
    import lindelta.sweep.executors as E

    path = tmp_path / "sweep.toml"
    path.write_text(textwrap.dedent(SWEEP))
    got = {}
    s = run_sweep(path, tmp_path / "fork", workers=2, progress=False)
    got["fork"] = _lines(tmp_path / "fork" / "runs.jsonl")
    run_sweep(path, tmp_path / "inproc", workers=0, progress=False)
    got["inproc"] = _lines(tmp_path / "inproc" / "runs.jsonl")
    real = E.LocalPool
    monkeypatch.setattr(E, "LocalPool",
                        lambda n, init=None: real(n, init, start_method="spawn"))
    run_sweep(path, tmp_path / "spawn", workers=2, progress=False)
    got["spawn"] = _lines(tmp_path / "spawn" / "runs.jsonl")
    metrics = {k: {r["id"]: r["metrics"] for r in v} for k, v in got.items()}
    assert len(metrics["fork"]) == 6
    assert metrics["fork"] == metrics["inproc"] == metrics["spawn"]
    # compile time apart from the runs' wall time: in every record, and the call's
    assert all(r["compile_s"] >= 0.0 and r["compile_s"] <= r["wall_s"] for r in got["fork"])
    assert s.compile_s >= 0.0
    inv = json.loads((tmp_path / "fork" / "sweep.json").read_text())["invocations"][-1]
    assert inv["compile_s"] == pytest.approx(s.compile_s)
