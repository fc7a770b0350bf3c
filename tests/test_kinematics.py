"""Kinematics against its definitions: round trips, finite differences, branches."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import sample_points
from lindelta import WorkspaceError
from lindelta import kinematics as kin


def constraint_residual(robot, p, q):
    """|D_i - C_i| - L for each chain, built from the raw geometry of docs/conventions.md."""
    u = np.array([0.0, 0.0, 1.0])
    e = robot.e
    C = robot.a * e + q[:, None] * u - robot.c * e
    D = p + robot.d * e
    return np.linalg.norm(D - C, axis=1) - robot.L


def test_ik_satisfies_the_rod_constraint(robot, rng):
    for p in sample_points(robot, rng, 50):
        q = kin.inverse(robot, p)
        assert np.abs(constraint_residual(robot, p, q)).max() < 1e-14


def test_fk_of_ik_is_identity(robot, rng):
    P = sample_points(robot, rng, 300)
    back = kin.forward(robot, kin.inverse(robot, P))
    assert np.abs(back - P).max() < 1e-12


def test_ik_of_fk_is_identity(robot, rng):
    # slider vectors spread around feasible ones (not only IK images of a grid)
    q = kin.inverse(robot, sample_points(robot, rng, 200)) + rng.uniform(-0.01, 0.01, (200, 3))
    back = kin.inverse(robot, kin.forward(robot, q))
    assert np.abs(back - q).max() < 1e-12


def test_batch_equals_single(robot, rng):
    P = sample_points(robot, rng, 20)
    Pd = rng.normal(0.0, 0.3, (20, 3))
    Q = kin.inverse(robot, P)
    Jb = kin.jacobian(robot, P)
    hb = kin.accel_bias(robot, P, Pd)
    Fb = kin.forward(robot, Q)
    assert Q.shape == (20, 3) and Jb.shape == (20, 3, 3) and hb.shape == (20, 3)
    for k in range(20):
        assert np.array_equal(kin.inverse(robot, P[k]), Q[k])
        assert np.array_equal(kin.forward(robot, Q[k]), Fb[k])
        assert np.array_equal(kin.jacobian(robot, P[k]), Jb[k])
        assert np.array_equal(kin.accel_bias(robot, P[k], Pd[k]), hb[k])


def test_jacobian_against_central_differences_of_ik(robot, rng):
    eps = 1e-6
    worst = 0.0
    for p in sample_points(robot, rng, 40):
        J = kin.jacobian(robot, p)
        Jfd = np.empty((3, 3))
        for k in range(3):
            dp = np.zeros(3)
            dp[k] = eps
            Jfd[:, k] = (kin.inverse(robot, p + dp) - kin.inverse(robot, p - dp)) / (2 * eps)
        worst = max(worst, np.abs(J - Jfd).max())
    # truncation eps^2 q'''/6 ~ 1e-12 * 10 and rounding 1e-16 * 0.5 / 1e-6: both < 1e-9
    assert worst < 1e-8


def test_jacobian_rows_are_the_papers_eq3(robot, rng):
    """Row i is l_i^T / (l_i^T u) with l_i the unit rod vector from the raw geometry."""
    u = np.array([0.0, 0.0, 1.0])
    e = robot.e
    for p in sample_points(robot, rng, 10):
        q = kin.inverse(robot, p)
        l = (p + robot.d * e - (robot.a * e + q[:, None] * u - robot.c * e)) / robot.L
        assert np.allclose(np.linalg.norm(l, axis=1), 1.0, atol=1e-14)
        assert np.allclose(kin.jacobian(robot, p), l / (l @ u)[:, None], rtol=0, atol=1e-13)


def test_accel_bias_against_finite_differences(robot, rng):
    """Along p(t) = p0 + pd t + pdd t^2 / 2, qdd(0) of q(t) = IK(p(t)) equals J pdd + h."""
    tau = 1e-3
    worst = 0.0
    for p0 in sample_points(robot, rng, 30):
        pd = rng.normal(0.0, 0.5, 3)
        pdd = rng.normal(0.0, 2.0, 3)
        qt = [kin.inverse(robot, p0 + pd * t + 0.5 * pdd * t * t)
              for t in (-2 * tau, -tau, 0.0, tau, 2 * tau)]
        # fourth-order stencil: truncation tau^4 q^(6)/90, rounding 1e-16 * 16 / (12 tau^2)
        qdd_fd = (-qt[0] + 16 * qt[1] - 30 * qt[2] + 16 * qt[3] - qt[4]) / (12 * tau * tau)
        qdd = kin.jacobian(robot, p0) @ pdd + kin.accel_bias(robot, p0, pd)
        worst = max(worst, np.abs(qdd - qdd_fd).max())
    assert worst < 1e-6


def test_accel_bias_is_the_papers_hessian_form(robot, rng):
    """h_i = Pd^T H_i Pd with H_i = (I - u J_i)^T (I - u J_i) / (L l_i^T u) (eq. 4)."""
    u = np.array([0.0, 0.0, 1.0])
    for p in sample_points(robot, rng, 10):
        pd = rng.normal(0.0, 0.5, 3)
        J = kin.jacobian(robot, p)
        q = kin.inverse(robot, p)
        lu = (p[2] - q) / robot.L
        h = np.empty(3)
        for i in range(3):
            A = np.eye(3) - np.outer(u, J[i])
            h[i] = pd @ (A.T @ A) @ pd / (robot.L * lu[i])
        assert np.allclose(kin.accel_bias(robot, p, pd), h, rtol=1e-13, atol=1e-15)


def test_branch_platform_beyond_sliders(robot, rng):
    """l_i . u > 0: the platform is farther from the base than every slider, and
    FK returns that assembly, not its mirror image (which also satisfies the
    constraints)."""
    P = sample_points(robot, rng, 100)
    Q = kin.inverse(robot, P)
    assert (P[:, 2:3] - Q > 0).all()
    # the mirrored assembly: reflect P through the plane of the three sphere centres
    for p, q in zip(P[:20], Q[:20]):
        S = np.stack([robot.R * robot.e[:, 0], robot.R * robot.e[:, 1], q], axis=1)
        n = np.cross(S[1] - S[0], S[2] - S[0])
        n /= np.linalg.norm(n)
        mirror = p - 2 * ((p - S[0]) @ n) * n
        assert np.abs(constraint_residual(robot, mirror, q)).max() < 1e-13
        assert (mirror[2] - q < 0).all()
        back = kin.forward(robot, q)
        assert np.abs(back - p).max() < 1e-12


def test_unreachable_point_raises(robot):
    with pytest.raises(WorkspaceError, match="reach"):
        kin.inverse(robot, np.array([0.6, 0.0, 0.5]))
    # one bad row in a batch names that row's point
    P = np.array([[0.0, 0.0, 0.5], [0.0, 0.7, 0.5]])
    with pytest.raises(WorkspaceError, match="0.7"):
        kin.inverse(robot, P)


def test_q_without_real_fk_raises(robot):
    # sliders 1 m apart along the rails: the three spheres of radius L cannot meet
    with pytest.raises(WorkspaceError, match="forward"):
        kin.forward(robot, np.array([0.0, 0.0, 1.0]))
    with pytest.raises(WorkspaceError):
        kin.forward(robot, np.array([0.0, np.nan, 0.0]))


def test_check_point_reasons(robot):
    ok = kin.check_point(robot, np.array([0.0, 0.0, 0.5]))
    assert ok.ok and ok.reason == "" and 1.0 <= ok.cond < 10.0

    low = kin.check_point(robot, np.array([0.0, 0.0, robot.z_min - 0.01]))
    high = kin.check_point(robot, np.array([0.0, 0.0, robot.z_max + 0.01]))
    assert not low.ok and not high.ok
    assert "z" in low.reason and "limit" in low.reason and "limit" in high.reason

    far = kin.check_point(robot, np.array([0.6, 0.0, 0.5]))
    assert not far.ok and "unreachable" in far.reason

    # towards -Y, rod 3 (tower at 90 deg) becomes perpendicular to its rail at
    # |P_xy| = L - R; just inside, the point is reachable but J is ill-conditioned
    edge = robot.L - robot.R
    near = kin.check_point(robot, np.array([0.0, -(edge - 1e-7), 0.5]))
    assert not near.ok and "singular" in near.reason and near.cond > 100.0
    # the reported condition number is cond(J) of eq. (3)
    p = np.array([0.0, -(edge - 1e-3), 0.5])
    chk = kin.check_point(robot, p, cond_max=1e6)
    assert chk.ok
    assert np.isclose(chk.cond, np.linalg.cond(kin.jacobian(robot, p)), rtol=1e-10)
    assert not kin.check_point(robot, p, cond_max=chk.cond / 2).ok


def test_closed_form_eigenvalues_and_condition_number_match_lapack():
    """The workspace check's cond(J) comes from closed-form 3x3 eigenvalues of
    J^T J; compare with LAPACK (numpy). Measured: eigenvalues 1.4e-14 of the
    largest; cond(J) 2e-9 relative (the small eigenvalue of J^T J carries
    cond^2 times the rounding), far below what a threshold of 100 needs."""
    from lindelta import _kernels as K

    rng = np.random.default_rng(5)
    for _ in range(2000):
        A = rng.normal(size=(3, 3))
        S = A @ A.T
        np.testing.assert_allclose(K.eig3sym(S), np.linalg.eigvalsh(S), rtol=0,
                                   atol=1e-12 * np.abs(S).max())
    np.testing.assert_allclose(K.eig3sym(np.diag([3.0, 1.0, 2.0])), [1.0, 2.0, 3.0])
    from lindelta import RobotParams

    robot = RobotParams.paper()
    P = rng.uniform([-0.12, -0.12, robot.z_min], [0.12, 0.12, robot.z_max], (500, 3))
    for p in P:
        J = kin.jacobian(robot, p)
        assert abs(K.cond_jac(J) - np.linalg.cond(J)) <= 1e-6 * np.linalg.cond(J)
