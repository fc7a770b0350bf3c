"""The MuJoCo multibody plant, cross-validated against the analytic rigid-rod model.

Every tolerance below is a small factor above the value measured with
MuJoCo 4.0.1 (RK4, 1 ms, solref (2 ms, 1), solimp 0.9999); the measured value
is stated next to it (docs/mujoco.md).
"""

from __future__ import annotations

import json
import os
import math

import mujoco
import numpy as np
import pytest

from lindelta import (PID, ComputedTorque, Helix, LindeltaError, MassSplitModel, ParameterError,
                      RigidRodModel, RigidRodPlant, RobotParams, SimulationError, simulate)
from lindelta import _kernels as K
from lindelta import kinematics as kin
from lindelta.plants import make_plant
from lindelta.plants.mujoco import MujocoPlant, build_mjcf, export_mjcf
from lindelta.viz.viewer import view, _read_timeseries

ROBOT = RobotParams.paper()
SLENDER = 1e-4  # rod radius (m) standing in for "radius -> 0"


@pytest.fixture(scope="module")
def plant():
    return MujocoPlant(ROBOT)


@pytest.fixture(scope="module")
def slender():
    return MujocoPlant(ROBOT, rod_radius=SLENDER)


def random_states(n, seed, rho=0.12):
    """n (q, qd, f) drawn across the workspace: XY disc of radius rho, z in
    [z_min, z_max], platform speeds ~0.3 m/s, forces ~20 N."""
    g = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        ph, rr = g.uniform(0, 2 * np.pi), rho * math.sqrt(g.uniform())
        p = np.array([rr * math.cos(ph), rr * math.sin(ph), g.uniform(ROBOT.z_min, ROBOT.z_max)])
        q = kin.inverse(ROBOT, p)
        qd = kin.jacobian(ROBOT, p) @ g.normal(0, 0.3, 3)
        out.append((q, qd, g.normal(0, 20, 3)))
    return out


# --------------------------------------------------------------------------- #
# the generated model


def test_exported_mjcf_loads_on_its_own(tmp_path):
    path = export_mjcf(ROBOT, tmp_path / "robot.xml")
    m = mujoco.MjModel.from_xml_path(str(path))
    assert (m.nq, m.nv, m.nu, m.neq) == (22, 21, 3, 6)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert m.opt.timestep == pytest.approx(1e-3)
    np.testing.assert_allclose(m.opt.gravity, ROBOT.gravity)
    total = 3 * ROBOT.m_s + 6 * ROBOT.m_l + ROBOT.m_p + ROBOT.m_load
    assert m.body_mass.sum() == pytest.approx(total, rel=1e-12)
    # no damping, friction loss, or actuator limits unless asked
    assert not m.dof_damping.any() and not m.dof_frictionloss.any()
    assert not m.actuator_ctrllimited.any()
    np.testing.assert_array_equal(m.actuator_gear[:, 0], 1.0)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)  # the model's own reference pose is assembled
    assert np.abs(d.efc_pos[:18]).max() < 1e-12


def test_mjcf_options_reach_the_model():
    m = mujoco.MjModel.from_xml_string(
        build_mjcf(ROBOT, viscous=(1.0, 2.0, 3.0), coulomb=0.5, ctrlrange=80.0, timestep=5e-4))
    slides = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"slide{i}") for i in (1, 2, 3)]
    dofs = m.jnt_dofadr[slides]
    np.testing.assert_allclose(m.dof_damping[dofs], [1.0, 2.0, 3.0])
    np.testing.assert_allclose(m.dof_frictionloss[dofs], 0.5)
    assert m.dof_damping.sum() == pytest.approx(6.0)  # nothing on the rods or the platform
    np.testing.assert_allclose(m.actuator_ctrlrange, [[-80.0, 80.0]] * 3)
    np.testing.assert_allclose(m.eq_solref[:, 0], 1e-3)  # 2 timesteps
    np.testing.assert_allclose(m.eq_solimp[:, :2], 0.9999)


def test_slider_range_covers_the_workspace(plant):
    lo, hi = plant.q_range.T      # (3,) each: the range of sliders 1, 2, 3
    pts = np.array([[0, 0, ROBOT.z_min], [0, 0, ROBOT.z_max], [0.1, 0.05, ROBOT.z_max],
                    [-0.12, -0.05, ROBOT.z_min], *Helix.paper().evaluate(np.linspace(0, 10, 50))[0]])
    q = kin.inverse(ROBOT, pts)
    assert (q.min(axis=0) > lo + 0.009).all() and (q.max(axis=0) < hi - 0.009).all()


def test_bad_options_are_refused():
    with pytest.raises(ParameterError, match="unknown key"):
        MujocoPlant(ROBOT, stiffness=3)
    with pytest.raises(ParameterError):
        MujocoPlant(ROBOT, physics_dt=0.0)
    with pytest.raises(ParameterError):
        MujocoPlant(ROBOT, residual_limit=-1)
    with pytest.raises(ParameterError, match="parallelogram_width"):
        MujocoPlant(ROBOT.replace(parallelogram_width=0.0))
    p = make_plant("mujoco", ROBOT, viscous=2.0)
    with pytest.raises(LindeltaError, match="slider range"):
        p.reset([0.9, 0.1, 0.1], np.zeros(3))
    assert p.name == "mujoco" and p.settings()["viscous_n_s_per_m"] == [2.0, 2.0, 2.0]


# --------------------------------------------------------------------------- #
# (e) geometry against kinematics.inverse


def test_geometry_matches_inverse_kinematics(plant):
    """Assemble at IK points of the helix; the engine's carriage joints sit at
    C_i +- (w/2) t_i (docs/conventions.md), the rods are L long, and the rod ends meet the
    platform sites (measured gap 1e-16 m)."""
    m, d = plant.model, plant.data
    e = ROBOT.e
    t = np.stack([-e[:, 1], e[:, 0], np.zeros(3)], 1)
    w = ROBOT.parallelogram_width
    for p in Helix.paper().evaluate(np.linspace(0, 10, 21))[0]:
        q = kin.inverse(ROBOT, p)
        plant.reset(q, np.zeros(3))
        mujoco.mj_kinematics(m, d)
        qm, _, pm = plant.measure()
        np.testing.assert_allclose(qm, q, atol=1e-15)
        np.testing.assert_allclose(pm, p, atol=1e-15)
        for i in range(3):
            C = ROBOT.a * e[i] + q[i] * np.array([0, 0, 1.0]) - ROBOT.c * e[i]
            for k, s in enumerate((-1, 1)):
                tag = f"{i + 1}{'ab'[k]}"
                xj = d.body(f"rod{tag}").xpos
                np.testing.assert_allclose(xj, C + s * 0.5 * w * t[i], atol=1e-14)
                end = d.site(f"rod{tag}_end").xpos
                plat = d.site(f"plat{tag}").xpos
                np.testing.assert_allclose(plat, p + ROBOT.d * e[i] + s * 0.5 * w * t[i],
                                           atol=1e-14)
                assert np.linalg.norm(end - plat) < 1e-12
                assert np.linalg.norm(end - xj) == pytest.approx(ROBOT.L, abs=1e-14)


def test_reset_is_consistent_in_velocity(plant):
    """Platform velocity J^-1 qd and hinge rates from the rod directions leave
    no constraint velocity (measured 2e-16 m/s)."""
    for q, qd, _ in random_states(5, seed=3):
        plant.reset(q, qd)
        d = plant.data
        assert d.nefc == 18
        assert np.abs(d.efc_pos[:18]).max() < 1e-12
        assert np.abs(d.efc_vel[:18]).max() < 1e-12


def test_sliders_follow_inverse_kinematics_along_a_run(plant):
    """During a CTC run the engine's sliders equal kinematics.inverse of its
    platform (measured max 2.7e-7 m, in the first second's 25 mm transient:
    the rod-end compliance; bound 1e-6 m)."""
    res = simulate(plant, ComputedTorque(MassSplitModel(ROBOT, 0.5), 1500, 200), Helix.paper(), 1.0)
    gap = np.abs(res.q - kin.inverse(ROBOT, res.p)).max()
    assert gap < 1e-6
    assert res.extra["constraint_residual_m"].max() < 3e-7  # measured 8e-8 m
    assert res.meta["plant_summary"]["max_platform_tilt_rad"] < 1e-5  # measured 4.5e-6 rad
    json.dumps(res.meta)  # settings and summary go into results.json


# --------------------------------------------------------------------------- #
# (a) accelerations against RigidRodModel.forward


def _accel_errors(pl, states, model):
    errs = []
    for q, qd, f in states:
        pl.reset(q, qd)
        a_mj = pl.slider_accel(f)
        a_rr = model.forward(q, qd, f)
        errs.append(np.abs(a_mj - a_rr).max() / np.abs(a_rr).max())
    return np.array(errs)


def test_accelerations_match_rigid_rod_model(slender, plant):
    """Slider accelerations under random forces at random states, relative to
    max|qdd|. Slender rods (r = 0.1 mm): measured max 2.6e-3, median 9.4e-4.
    The floor is MuJoCo's constraint regularisation: impedance is capped at
    0.9999, and with solimp 0.999 the error is 10x larger. Tolerance 5e-3.
    Real radius (5 mm): measured 2.6e-3 against the slender-rod model; the
    radius alone (MuJoCo 5 mm vs MuJoCo 0.1 mm) changes qdd by 4.4e-5 (bound
    1.5e-4): rod inertia about its axis and the r^2 part of the transverse
    inertia."""
    states = random_states(20, seed=1)
    model = RigidRodModel(ROBOT)
    err_slender = _accel_errors(slender, states, model)
    assert err_slender.max() < 5e-3
    err_real = _accel_errors(plant, states, model)
    assert err_real.max() < 5e-3
    radius_effect = []
    for q, qd, f in states:
        plant.reset(q, qd)
        slender.reset(q, qd)
        a, b = plant.slider_accel(f), slender.slider_accel(f)
        radius_effect.append(np.abs(a - b).max() / np.abs(b).max())
    print(f"\nrel. qdd error: slender max {err_slender.max():.3g}, real radius max "
          f"{err_real.max():.3g}, radius effect max {max(radius_effect):.3g}")
    assert max(radius_effect) < 1.5e-4


# --------------------------------------------------------------------------- #
# (b) open-loop runs against RigidRodPlant


def _perturbation(t):
    # cosines: zero-mean velocity, so the neutral robot stays near its start
    return np.array([1.0 * math.cos(2 * math.pi * 1.5 * t), -0.8 * math.cos(2 * math.pi * 1.1 * t),
                     0.6 * math.cos(2 * math.pi * 2.3 * t)])


@pytest.mark.parametrize("radius,viscous,tol,moved", [
    (SLENDER, 0.0, 3e-6, 0.01), (ROBOT.rod_radius, 0.0, 4e-6, 0.01),
    (SLENDER, (5.0, 3.0, 8.0), 5e-7, 0.004)])
def test_open_loop_second_matches_rigid_rod_plant(radius, viscous, tol, moved):
    """1 s under f = G(q) + a smooth perturbation (the robot moves ~2 cm, 6 mm
    with rail damping). Measured max difference of q and p: 1.06e-6 m
    (r = 0.1 mm), 1.42e-6 m (5 mm), 1.6e-7 m (r = 0.1 mm, viscous 5/3/8 N s/m)."""
    p0 = np.array([0.02, -0.01, 0.45])
    q0 = kin.inverse(ROBOT, p0)
    a = MujocoPlant(ROBOT, rod_radius=radius, viscous=viscous)
    b = RigidRodPlant(ROBOT, viscous=viscous)
    model = RigidRodModel(ROBOT)
    a.reset(q0, np.zeros(3))
    b.reset(q0, np.zeros(3))
    worst = 0.0
    for k in range(1001):
        qa, _, pa = a.measure()
        qb, _, pb = b.measure()
        worst = max(worst, np.abs(pa - pb).max(), np.abs(qa - qb).max())
        if k == 1000:
            break
        dist = _perturbation(k * 1e-3)
        assert a.step(model.gravity(qa) + dist, 1) is None
        assert b.step(model.gravity(qb) + dist, 1) is None
    assert np.abs(pb - p0).max() > moved  # it really moved
    assert worst < tol


# --------------------------------------------------------------------------- #
# (c) energy, (d) holding force


def test_kinetic_energy_matches_rigid_rod_model(slender):
    """MuJoCo's kinetic energy equals qd^T M qd / 2 of the rigid-rod model for
    slender rods (measured rel. difference 1.5e-8, bound 5e-8): the model's
    inertias are right; the qdd floor above comes from the constraint solver."""
    model = RigidRodModel(ROBOT)
    for q, qd, _ in random_states(5, seed=7):
        slender.reset(q, qd)
        slender.energy()
        T = float(slender.data.energy[1])
        T_rr = 0.5 * qd @ model.mass_matrix(q) @ qd
        assert T == pytest.approx(T_rr, rel=5e-8)


def test_unforced_undamped_plant_conserves_energy(plant):
    """0.25 s unforced under gravity from a moving start (kinetic energy swings
    0.03 -> 0.5 J, no joint limit touched). Measured drift 4.0e-7 J; bound 2e-6 J."""
    p0 = np.array([0.0, 0.02, 0.5])
    q0 = kin.inverse(ROBOT, p0)
    qd0 = kin.jacobian(ROBOT, p0) @ np.array([0.1, 0.2, -0.15])
    plant.reset(q0, qd0)
    E0 = plant.energy()
    drift = 0.0
    T_max = 0.0
    for _ in range(250):
        assert plant.step(np.zeros(3), 1) is None
        assert plant.data.nefc == 18  # only the connects: no limit is active
        drift = max(drift, abs(plant.energy() - E0))
        T_max = max(T_max, float(plant.data.energy[1]))
    assert T_max > 0.4
    assert drift < 2e-6


@pytest.mark.parametrize("z", [ROBOT.z_min, 0.6, ROBOT.z_max])
def test_gravity_force_holds_it_still(plant, z):
    """f = G(q) for 1 s: measured drift 3.4e-7 m (the connects settle under
    load by their compliance), speed 7e-7 m/s. Bounds 1e-6 m, 2e-6 m/s."""
    p0 = np.array([0.03, -0.02, z])
    q0 = kin.inverse(ROBOT, p0)
    G = RigidRodModel(ROBOT).gravity(q0)
    plant.reset(q0, np.zeros(3))
    for _ in range(10):
        assert plant.step(G, 100) is None
    q, qd, p = plant.measure()
    assert np.abs(q - q0).max() < 1e-6
    assert np.abs(p - p0).max() < 1e-6
    assert np.abs(qd).max() < 2e-6
    # and without the holding force it does move
    plant.reset(q0, np.zeros(3))
    plant.step(np.zeros(3), 100)
    assert np.abs(plant.measure()[2] - p0).max() > 1e-3


def test_unforced_robot_stays_in_its_assembly_mode():
    """Falling freely for 2 s into the joint limits, the rods never pass
    horizontal and the platform stays on the forward-kinematics branch. The
    universal-joint ranges are the robot's limits (default 89.5 deg, where
    the rod is 0.5 deg from horizontal, so that every point the workspace
    check accepts is reachable); the limits are as stiff as the loop
    closures and hold within 0.2 deg of that (measured min rod elevation
    0.47 deg, |p - fk(q)| 1e-7 m, gap 3e-7 m)."""
    pl = MujocoPlant(ROBOT)
    pl.reset(kin.inverse(ROBOT, np.array([0.1, -0.05, 0.4])), np.zeros(3))
    min_lz = 1.0
    for _ in range(200):
        msg = pl.step(np.zeros(3), 10)  # the fall ends in the joint ranges, which it reports
        assert msg is None or "reached its range" in msg
        q, _, p = pl.measure()
        min_lz = min(min_lz, float((p[2] - q).min()) / ROBOT.L)
    pf, st = K.fk(ROBOT.packed, q)
    assert st == K.OK and min_lz > math.sin(math.radians(0.25))
    assert np.abs(p - pf).max() < 1e-6


# --------------------------------------------------------------------------- #
# honest-physics reporting


def test_broken_physics_stops_the_run_and_keeps_the_samples():
    pl = MujocoPlant(ROBOT, residual_limit=1e-9)  # far below the measured 8e-8 m
    ctl = ComputedTorque(MassSplitModel(ROBOT, 0.5), 1500, 200)
    with pytest.raises(SimulationError, match="constraint residual") as info:
        simulate(pl, ctl, Helix.paper(), 1.0)
    part = info.value.result
    assert not part.complete and 0 < part.t.size < 1001
    assert np.isfinite(part.extra["constraint_residual_m"]).all()
    pl = MujocoPlant(ROBOT)
    assert "refused the actuator force" in pl.step(np.array([np.nan, 0.0, 0.0]), 1)
    msg = MujocoPlant(ROBOT).step(np.array([1e8, 0.0, 0.0]), 1)
    assert msg and "exceeds the bound" in msg


def test_settings_describe_the_engine(plant):
    s = plant.settings()
    assert s["mujoco_version"] == mujoco.__version__
    assert s["integrator"] == "RK4" and s["physics_dt"] == 1e-3
    assert s["equality_solref"] == [2e-3, 1.0]
    assert s["equality_solimp"][:2] == [0.9999, 0.9999]
    json.dumps(s)
    assert set(plant.summary()) >= {"max_constraint_residual_m", "max_platform_tilt_rad"}


# --------------------------------------------------------------------------- #
# viewer


def test_view_says_plainly_without_a_display(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(LindeltaError, match="not a directory"):
        view(tmp_path / "missing")
    with pytest.raises(LindeltaError, match="no timeseries"):
        view(tmp_path)
    (tmp_path / "timeseries_ctc.csv").write_text(
        "# lindelta time series\nt_s,q1_m,q2_m,q3_m,qd1_m_s\n0,0.1,0.1,0.1,0\n0.001,0.1,0.1,0.1,0\n")
    t, q = _read_timeseries(tmp_path / "timeseries_ctc.csv")
    np.testing.assert_allclose(t, [0, 0.001])
    np.testing.assert_allclose(q, 0.1)
    with pytest.raises(LindeltaError, match="no display"):
        view(tmp_path)


# --------------------------------------------------------------------------- #
# the compiled closed loop on MuJoCo (mj_step through the C library) is the same
# loop as the Python one: identical samples, diagnostics and failure handling

@pytest.mark.parametrize("make", [
    lambda r: ComputedTorque(MassSplitModel(r, 0.5), 1500, 200),
    lambda r: PID(2500, 200, 350),
], ids=["ctc", "pid"])
def test_compiled_mujoco_loop_equals_python_loop(make):
    import lindelta as ld_mod
    from lindelta.plants.mujoco import MujocoPlant

    robot = ld_mod.RobotParams.paper()
    sensor = ld_mod.SensorModel(position_noise=1e-6, delay=1, dropout=0.05, seed=3)
    a = ld_mod.simulate(MujocoPlant(robot), make(robot), ld_mod.Helix.paper(), 1.0,
                        engine="compiled", sensor=sensor)
    b = ld_mod.simulate(MujocoPlant(robot), make(robot), ld_mod.Helix.paper(), 1.0,
                        engine="python", sensor=sensor)
    assert a.meta["engine"] == "compiled" and b.meta["engine"] == "python"
    for name in ("q", "qd", "p", "f"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-12)
    for key in ("constraint_residual_m", "platform_tilt_rad"):
        np.testing.assert_allclose(a.extra[key], b.extra[key], rtol=0, atol=1e-15)
    assert a.meta["plant_summary"] == b.meta["plant_summary"]


def test_compiled_mujoco_loop_stops_on_residual_bound():
    import lindelta as ld_mod
    from lindelta.plants.mujoco import MujocoPlant

    robot = ld_mod.RobotParams.paper()
    # a bound below the measured residual (~8e-8 m) must stop the run at once
    plant = MujocoPlant(robot, residual_limit=1e-9)
    with pytest.raises(ld_mod.SimulationError) as err:
        ld_mod.simulate(plant, ld_mod.ComputedTorque(ld_mod.MassSplitModel(robot), 1500, 200),
                        ld_mod.Helix.paper(), 1.0, engine="compiled")
    assert "constraint residual" in str(err.value) and "t = " in str(err.value)
    part = err.value.result
    assert not part.complete and 1 <= part.t.size < 1001
    assert np.isfinite(part.extra["constraint_residual_m"]).all()


def test_huge_force_stops_both_loops_at_the_same_sample(tmp_path, monkeypatch):
    """A force MuJoCo would refuse (> 1e10 N) stops the run with the same message
    and samples in both loops, and MuJoCo's warning goes to the log, not to a
    MUJOCO_LOG.TXT in the working directory."""
    import lindelta as ld_mod
    from lindelta.plants.mujoco import MujocoPlant

    monkeypatch.chdir(tmp_path)
    robot = ld_mod.RobotParams.paper()
    out = {}
    for engine in ("compiled", "python"):
        ctrl = ComputedTorque(MassSplitModel(robot), 1e14, 1e7)
        with pytest.raises(ld_mod.SimulationError) as err:
            ld_mod.simulate(MujocoPlant(robot), ctrl, ld_mod.Helix.paper(), 0.5, engine=engine)
        out[engine] = err.value
    assert str(out["compiled"]) == str(out["python"])
    assert "refused the actuator force" in str(out["compiled"])
    a, b = out["compiled"].result, out["python"].result
    assert a.t.size == b.t.size
    np.testing.assert_array_equal(a.f, b.f)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_view_says_plainly_when_the_display_cannot_be_opened(tmp_path):
    import subprocess
    import sys

    (tmp_path / "timeseries.csv").write_text(
        "# lindelta time series\nt_s,q1_m,q2_m,q3_m\n0,0.05,0.05,0.05\n")
    (tmp_path / "results.json").write_text("{}")
    env = dict(os.environ, DISPLAY=":87")  # no X server there
    env.pop("WAYLAND_DISPLAY", None)
    r = subprocess.run([sys.executable, "-m", "lindelta", "view", str(tmp_path)],
                       capture_output=True, text=True, timeout=60, env=env)
    assert r.returncode == 2
    assert "cannot open a window" in r.stderr and "Traceback" not in r.stderr
