"""ADRC rejects an unknown 5 N force on rail 1 on the MuJoCo plant too, and
compare's disturbance scenario (``simulate(external_force=...)``) runs there.

What "zero steady-state error" can mean on MuJoCo: the task error at rest is

    p_ref - p = (FK(q_ref) - FK(q)) + (FK(q) - p),

the first term the joint error, which ADRC's observer removes (it acts on the
slider positions), the second the soft loop closure: MuJoCo's connects are
soft constraints, and the platform p sits off the rigid forward kinematics
FK(q) of the slider positions. Bound on that offset, delta = p - FK(q): rod k
cannot stretch and its slider hinge is an exact joint, so with n_i the unit
direction of limb i's rods (the rows of the Jacobian J, qd = J pd, normalised),
the gap g_k between rod end and platform site satisfies, to first order,

    |n_i . delta| <= |g_k| + theta r_site,

theta the platform's tilt and r_site the distance of the sites from its
centre (the tilt moves the sites, not the centre). Hence

    |delta| <= sqrt(3) ||N^-1||_2 (g_max + theta r_site),

with g_max and theta as the plant logs them (its own measures of the
constraints' softness; docs/mujoco.md: gaps of 1e-8 to 1e-7 m). And because
at rest the rail force is taken by the slider's actuator, the rods carry the
same load with or without it: the sag, and so the final task error, must be
the one of the same hold without the force.

Measured: task error at the end 1.93e-7 m against a bound of 3.98e-7 m (paper's
robot: gap 3.5e-8 m, tilt 2.0e-6 rad), 1.90e-8 m against 4.5e-8 m (printer);
the same as without the force to 3e-17 m and 4e-13 m.
"""

from __future__ import annotations

import numpy as np
import pytest

import lindelta as ld
from lindelta.plants import make_plant

from robots import PRINTER

pytest.importorskip("mujoco")

ROBOTS = {"paper": ld.RobotParams.paper(), "printer": PRINTER}
F_EXT = [5.0, 0.0, 0.0]


def hold(robot, f_ext):
    p0 = np.array([0.01, 0.01, 0.5 * (robot.z_min + robot.z_max)])
    ctrl = ld.ADRC(30.0, 150.0, 1.0, ld.MassSplitModel(robot))
    res = ld.simulate(make_plant("mujoco", robot), ctrl, ld.Hold(point=p0), 3.0, start=p0,
                      external_force=f_ext)
    assert res.complete and res.meta["engine"] == "compiled"
    return res


def sag_bound(robot, res) -> float:
    """sqrt(3) ||N^-1|| (g + theta r_site) at the end of the run (module docstring)."""
    J = ld.kinematics.jacobian(robot, ld.kinematics.forward(robot, res.q[-1]))
    N = J / np.linalg.norm(J, axis=1, keepdims=True)
    g = float(res.extra["constraint_residual_m"][-1])
    theta = float(res.extra["platform_tilt_rad"][-1])
    r_site = np.hypot(robot.d, 0.5 * robot.parallelogram_width)
    return float(np.sqrt(3.0) * np.linalg.norm(np.linalg.inv(N), 2) * (g + theta * r_site))


@pytest.mark.parametrize("name", list(ROBOTS))
def test_adrc_rejects_the_rail_force_on_mujoco(name):
    robot = ROBOTS[name]
    pushed, still = hold(robot, F_EXT), hold(robot, None)
    err = np.linalg.norm(pushed.task_error, axis=1)
    late = pushed.t >= 2.5
    assert err.max() > 1e-3                                  # the force did push it
    # joint space, where ADRC acts: no error left (measured 1e-15 m paper, 2e-11 m printer)
    assert np.abs(pushed.joint_error[late]).max() < 1e-9
    # task space: what is left is the soft loop closure, inside its bound from
    # the gaps and tilt the plant logs, and a few tenths of a micrometre at most
    delta = np.linalg.norm(ld.kinematics.forward(robot, pushed.q[-1]) - pushed.p[-1])
    bound = sag_bound(robot, pushed)
    assert err[late].max() <= bound
    assert abs(err[-1] - delta) < 1e-9
    assert bound < 2e-6
    # the same sag as without the force (measured equal to 1e-14 m paper, 5e-13 m printer)
    assert abs(err[-1] - np.linalg.norm(still.task_error[-1])) < 1e-10


def test_compare_disturbance_scenario_on_mujoco(tmp_path):
    """The compare file's disturbance scenario on [plant] type = 'mujoco': ADRC's
    error after the window is the MuJoCo sag of the undisturbed hold, and PD +
    gravity compensation keeps the deflection 5 N / Kp."""
    from lindelta.compare.run import run_compare

    cfg = tmp_path / "bench.toml"
    cfg.write_text("""
[compare]
window = 1.5
metrics = ["max_error", "rmse"]
[base.plant]
type = "mujoco"
[base.trajectory]
type = "hold"
point = [0.01, 0.01, 0.45]
[base.simulation]
duration = 2.0
start = [0.01, 0.01, 0.45]
[controllers.adrc]
type = "adrc"
omega_c = 30.0
omega_o = 150.0
[controllers.pdg]
type = "pd-gravity"
omega_n = 30.0
zeta = 1.0
[scenarios.still]
[scenarios.push]
disturbance_force = [5.0, 0.0, 0.0]
""")
    res = run_compare(cfg, tmp_path / "out", workers=0, progress=False)
    assert res["spec"].plant_type == "mujoco"
    by = {r["id"]: r["metrics"] for r in res["records"]}
    assert all(r["complete"] for r in res["records"])
    assert by["adrc|push"]["max_error"] < 2e-6
    assert abs(by["adrc|push"]["max_error"] - by["adrc|still"]["max_error"]) < 1e-9
    assert by["pdg|push"]["max_error"] > 100 * by["adrc|push"]["max_error"]
