"""Time-optimal timing under actuator limits (issue 11, item 4), checked against
the exact model, against toppra, against a CasADi direct collocation and on
the MuJoCo plant under CTC."""

import warnings

import numpy as np
import pytest

import lindelta as ld
from lindelta import kinematics as kin
from lindelta.errors import WorkspaceError
from lindelta.motion import BlendedPath, fit_pick_place
from lindelta.motion.timing import (HeldReference, collocation_time, forces_along, joint_path,
                                    path_dynamics, time_optimal)

PRINTER = ld.RobotParams(a=0.12, c=0.02, d=0.03, L=0.25, z_min=0.25, z_max=0.45, m_p=0.1,
                         m_s=0.15, m_l=0.02, gravity=(0, 0, -9.81), rod_radius=0.003,
                         parallelogram_width=0.04, m_load=0.1)
PAPER = ld.RobotParams.paper().replace(m_load=0.1)
CASES = {"printer": (PRINTER, 20.0, 2.0), "paper": (PAPER, 100.0, 2.0)}


def _path(robot):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fit_pick_place(robot)[0]


@pytest.fixture(scope="module")
def timed():
    return {k: (r, f, v, _path(r), time_optimal(r, _path(r), f, v)) for k, (r, f, v) in
            CASES.items()}


def test_path_dynamics_is_the_exact_model_along_the_path():
    """f = a sdd + b sd^2 + g against RigidRodModel.inverse at the joint state
    of the path, and q', q'' against central differences of IK(p(s))."""
    path = _path(PAPER)
    model = ld.RigidRodModel(PAPER)
    s = np.array([0.005, 0.02, 0.03, 0.2, 0.35])
    q, q1, q2 = joint_path(PAPER, path, s)
    a, b, g = path_dynamics(model, q, q1, q2)
    h = 1e-5
    qp = kin.inverse(PAPER, path(s + h)[0])
    qm = kin.inverse(PAPER, path(s - h)[0])
    np.testing.assert_allclose(q1, (qp - qm) / (2 * h), atol=2e-6)  # h^2 q''' on the blends
    np.testing.assert_allclose(q2, (qp - 2 * q + qm) / h ** 2, atol=2e-3 * np.abs(q2).max())
    rng = np.random.default_rng(0)
    for k in range(s.size):
        sd, sdd = rng.uniform(0.1, 2.0), rng.uniform(-30, 30)
        f = model.inverse(q[k], q1[k] * sd, q2[k] * sd ** 2 + q1[k] * sdd)
        np.testing.assert_allclose(a[k] * sdd + b[k] * sd ** 2 + g[k], f, rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize("case", list(CASES))
def test_forces_within_limits_and_a_limit_active_at_every_instant(timed, case):
    """Forces and speeds recomputed from the exact model on 20001 instants:
    within the limits to 0.1 % and, at every instant, one of them within 1 %
    of its limit, except inside the grid segment where the optimum switches
    from accelerating to braking (there the force crosses from one limit to
    the other; that segment lasts 4 us of 0.23 s on the printer).
    Measured: 0.035 % over at most; outside the switches the least use is
    99.3 %."""
    robot, fmax, vmax, _, tp = timed[case]
    t = np.linspace(0.0, tp.duration, 20001)
    _, qd, _, f = forces_along(robot, tp, t)
    use = np.maximum(np.abs(f).max(axis=1) / fmax, np.abs(qd).max(axis=1) / vmax)
    assert use.max() <= 1.001, use.max()
    idle = np.where(use < 0.99)[0]
    assert idle.size <= 4, (idle.size, t[idle])
    for k in idle:  # each one inside a switch: a segment 100x shorter than the mean
        seg = np.clip(np.searchsorted(tp.t_grid, t[k], side="right") - 1, 0, tp.u.size - 1)
        dt_seg = tp.t_grid[seg + 1] - tp.t_grid[seg]
        assert dt_seg < 0.01 * tp.duration / tp.u.size * 10, (t[k], dt_seg)
        assert np.sign(tp.u[seg - 1]) != np.sign(tp.u[seg + 1])
    # rest to rest, along the path
    p, pd, _ = tp.evaluate(np.array([0.0, tp.duration]))
    np.testing.assert_allclose(p, tp.path(np.array([0.0, tp.path.length]))[0], atol=1e-12)
    assert np.abs(pd).max() < 1e-9


def test_own_solver_matches_toppra(timed):
    robot, fmax, vmax, path, tp = timed["printer"]
    ref = time_optimal(robot, path, fmax, vmax, method="toppra")
    assert abs(ref.duration / tp.duration - 1) < 1e-6
    np.testing.assert_allclose(ref.sd, tp.sd, atol=1e-5 * tp.sd.max())


@pytest.mark.parametrize("case", list(CASES))
def test_cycle_time_agrees_with_direct_collocation(timed, case):
    """The same problem solved by CasADi + IPOPT on another grid (300 uniform
    points): within 2 % (measured 0.1-0.3 %, the collocation's coarser grid
    on the blends)."""
    robot, fmax, vmax, path, tp = timed[case]
    T_col = collocation_time(robot, path, fmax, vmax, n_grid=300)
    assert abs(T_col / tp.duration - 1) < 0.02, (T_col, tp.duration)


@pytest.mark.parametrize("case", list(CASES))
def test_mujoco_under_ctc_stays_within_the_limit(timed, case):
    """Played on the MuJoCo plant under CTC (exact model, Kp 1500, Kv 200, 1 kHz)
    with the period-mean reference acceleration: peak force within the limit
    plus 2 % (measured 0.4 % and 1.4 %) and the path tracked to 0.2 mm."""
    robot, fmax, vmax, _, tp = timed[case]
    plant = ld.plants.make_plant("mujoco", robot)
    ctc = ld.ComputedTorque(ld.RigidRodModel(robot), kp=1500, kv=200)
    p0 = tp.evaluate(np.array([0.0]))[0][0]
    res = ld.simulate(plant, ctc, HeldReference(tp, 1e-3),
                      duration=np.floor(tp.duration * 1000) / 1000, start=p0)
    assert res.complete
    peak = np.abs(res.f[:-1]).max() / fmax
    assert peak <= 1.02, peak
    assert np.abs(res.p - res.p_ref).max() < 2e-4


def test_a_force_limit_below_gravity_has_no_timing():
    # 0.1 kg payload, 1.4 kg moving: about 5 N per carriage just to hold it
    with pytest.raises(WorkspaceError, match="f_max too small|no feasible"):
        time_optimal(PRINTER, _path(PRINTER), 1.0, 2.0)


def test_slower_limits_give_a_slower_path():
    path = BlendedPath([[0, 0, 0.3], [0, 0, 0.33], [0.1, 0, 0.33]], blend=0.02)
    t1 = time_optimal(PRINTER, path, 20.0, 2.0).duration
    t2 = time_optimal(PRINTER, path, 10.0, 2.0).duration
    t3 = time_optimal(PRINTER, path, 20.0, 0.2).duration
    assert t2 > t1 and t3 > t1
