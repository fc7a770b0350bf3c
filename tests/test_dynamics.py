"""Dynamic models against hand computations and an independent Lagrangian reference."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import sample_points
from lindelta import MassSplitModel, ParameterError, RigidRodModel, RobotParams
from lindelta import kinematics as kin
from reference_lagrange import Reference

#: gravity with components along every axis, so that the slider and the
#: platform parts of G are both exercised
TILTED_G = (1.3, -9.81, 2.2)


def random_states(robot, rng, n, speed=0.5):
    P = sample_points(robot, rng, n)
    return kin.inverse(robot, P), rng.normal(0.0, speed, (n, 3))


@pytest.mark.parametrize("make", [lambda r: MassSplitModel(r, 0.5), lambda r: MassSplitModel(r, 0.1),
                                  RigidRodModel])
def test_mass_matrix_symmetric_positive_definite(robot, rng, make):
    model = make(robot)
    Q, _ = random_states(robot, rng, 200)
    for q in Q:
        M = model.mass_matrix(q)
        assert np.array_equal(M, M.T)
        # T >= the sliders' own kinetic energy m_s |qd|^2 / 2, so M >= m_s I
        assert np.linalg.eigvalsh(M).min() > robot.m_s * (1 - 1e-12)


def test_mass_split_against_hand_computation_of_eq6():
    """Eq. (6) at one point, written out from the paper's formulas with numpy."""
    r = RobotParams.paper()
    a, c, d, L = 0.280, 0.030, 0.05351, 0.365          # Table I
    m_p, m_s, m_l, m_load, w, g = 0.180, 0.560, 0.080, 0.0, 0.5, 9.81
    th = np.radians([210.0, 330.0, 90.0])
    e = np.stack([np.cos(th), np.sin(th), np.zeros(3)], axis=1)
    u = np.array([0.0, 0.0, 1.0])
    P = np.array([0.02, -0.03, 0.45])
    # inverse kinematics from |D_i - C_i| = L, D_i = P + d e_i, C_i = a e_i + q_i u - c e_i
    q = np.empty(3)
    for i in range(3):
        r_xy = (P + d * e[i] - (a - c) * e[i])[:2]
        q[i] = P[2] - np.sqrt(L ** 2 - r_xy @ r_xy)
    l = np.stack([(P + d * e[i] - (a * e[i] + q[i] * u - c * e[i])) / L for i in range(3)])
    Jq = np.stack([l[i] / (l[i] @ u) for i in range(3)])        # eq. (3)
    Jinv = np.linalg.inv(Jq)
    qd = np.array([0.10, -0.20, 0.05])
    Pd = Jinv @ qd
    H = [(np.eye(3) - np.outer(u, Jq[i])).T @ (np.eye(3) - np.outer(u, Jq[i])) / (L * (l[i] @ u))
         for i in range(3)]
    V = np.zeros((3, 9))
    for i in range(3):
        V[i, 3 * i:3 * i + 3] = Pd
    Hbig = np.zeros((9, 9))
    for i in range(3):
        Hbig[3 * i:3 * i + 3, 3 * i:3 * i + 3] = H[i]
    VHV = V @ Hbig @ np.concatenate([Pd, Pd, Pd])                 # eq. (4)
    ms_bar = m_s + 2 * (1 - w) * m_l
    mp_bar = m_p + m_load + 6 * w * m_l
    Ms, Mp = np.diag([ms_bar] * 3), np.diag([mp_bar] * 3)
    M_hand = Ms + Jinv.T @ Mp @ Jinv                              # eq. (6)
    C_hand = Jinv.T @ Mp @ Jinv @ (-VHV)
    # G_s = 0; the holding force balances the platform weight (0, -mp_bar g, 0)
    # (docs/conventions.md fixes the sign: f = G keeps the robot at rest)
    G_hand = np.zeros(3) - Jinv.T @ np.array([0.0, -mp_bar * g, 0.0])

    model = MassSplitModel(r, w=0.5)
    assert np.allclose(model.ms_bar, 0.64) and np.allclose(model.mp_bar, 0.42)
    assert np.allclose(kin.inverse(r, P), q, rtol=0, atol=1e-15)
    M, C, G = model.terms(q, qd)
    assert np.allclose(M, M_hand, rtol=1e-13, atol=0)
    assert np.allclose(C, C_hand, rtol=1e-12, atol=1e-15)
    assert np.allclose(G, G_hand, rtol=1e-13, atol=1e-14)
    qdd = np.array([0.3, -1.0, 2.0])
    assert np.allclose(model.inverse(q, qd, qdd), M_hand @ qdd + C_hand + G_hand, rtol=1e-13)


def test_rigid_rod_model_against_lagrangian_reference(rng):
    """M, c, G of RigidRodModel equal those of tests/reference_lagrange.py, which
    integrates 1/2 rho |v|^2 along each of the six rods (parallelogram offset
    included), differentiates positions by complex step and applies Lagrange's
    equations. Tolerances: M and G are exact to rounding in both (measured
    < 4e-16 relative), c carries the reference's fourth-order finite difference
    of M (step 2e-4 m: truncation and rounding < 1e-11; measured < 3e-12)."""
    robot = RobotParams.paper().replace(gravity=TILTED_G, m_load=0.07)
    model, ref = RigidRodModel(robot), Reference(robot)
    Q, QD = random_states(robot, rng, 6)
    for q, qd in zip(Q, QD):
        M, c, G = model.terms(q, qd)
        assert np.abs(M - ref.mass_matrix(q)).max() < 1e-13 * np.abs(M).max()
        assert np.abs(G - ref.gravity(q)).max() < 1e-13 * np.abs(G).max()
        assert np.abs(c - ref.coriolis(q, qd)).max() < 1e-9 * max(np.abs(c).max(), 1e-3)


def test_mass_split_model_against_lumped_lagrangian_reference(rng):
    """The paper's model is the exact Lagrangian of its own lumped masses (rods
    replaced by (1-w) m_l at the carriage end and w m_l at the platform end), so
    its c = -J^-T M_p J^-1 h must come out of Lagrange's equations too."""
    w = 0.3
    robot = RobotParams.paper().replace(gravity=TILTED_G)
    model, ref = MassSplitModel(robot, w), Reference(robot, lumped=True, w=w)
    Q, QD = random_states(robot, rng, 3)
    for q, qd in zip(Q, QD):
        M, c, G = model.terms(q, qd)
        assert np.abs(M - ref.mass_matrix(q)).max() < 1e-13 * np.abs(M).max()
        assert np.abs(G - ref.gravity(q)).max() < 1e-13 * np.abs(G).max()
        assert np.abs(c - ref.coriolis(q, qd)).max() < 1e-9 * max(np.abs(c).max(), 1e-3)


def test_rod_kinetic_energy_formula_against_quadrature(rng):
    """A slender rod with end velocities va, vb has T = m (va^2 + va.vb + vb^2) / 6:
    the reference's Gauss quadrature of its velocity field gives the same."""
    from reference_lagrange import GAUSS_S, GAUSS_W
    m = 0.08
    for _ in range(5):
        va, vb = rng.normal(size=3), rng.normal(size=3)
        quad = sum(0.5 * m * wt * np.sum(((1 - s) * va + s * vb) ** 2)
                   for s, wt in zip(GAUSS_S, GAUSS_W))
        assert np.isclose(quad, m * (va @ va + va @ vb + vb @ vb) / 6, rtol=1e-14)


def test_energy_function_matches_reference(rng):
    robot = RobotParams.paper().replace(gravity=TILTED_G)
    model, ref = RigidRodModel(robot), Reference(robot)
    Q, QD = random_states(robot, rng, 4)
    E = np.array([model.energy(q, qd) for q, qd in zip(Q, QD)])
    Er = np.array([ref.energy(q, qd) for q, qd in zip(Q, QD)])
    # potentials are defined up to a constant: compare differences
    assert np.allclose(E - E[0], Er - Er[0], rtol=0, atol=1e-13)


def test_gravity_of_both_models_identical_at_half_split(robot, rng):
    """At w = 1/2 the lumped masses have the rods' centres of mass, so G agrees."""
    r = robot.replace(gravity=TILTED_G)
    a, b = MassSplitModel(r, 0.5), RigidRodModel(r)
    Q, _ = random_states(r, rng, 50)
    for q in Q:
        assert np.allclose(a.gravity(q), b.gravity(q), rtol=1e-14, atol=1e-14)
    # ... and not at another split
    assert not np.allclose(MassSplitModel(r, 0.2).gravity(Q[0]), b.gravity(Q[0]), rtol=1e-3)


def test_mass_matrices_of_the_two_models(robot, rng):
    """Lumping each rod at its ends (w = 1/2) makes a dumbbell: its kinetic energy
    exceeds the slender rod's by m (va - vb)^2 / 12, the difference of the
    rotational inertias m L^2/4 and m L^2/12. So qd^T (M_ms - M_rr) qd / 2 =
    (m_l / 6) sum_i |Pd - qd_i u|^2 (two rods per limb), and is zero for a pure
    translation along the rails, qd = (1, 1, 1), where both give the total mass."""
    ms, rr = MassSplitModel(robot, 0.5), RigidRodModel(robot)
    total = 3 * robot.m_s + robot.m_p + robot.m_load + 6 * robot.m_l
    u = np.array([0.0, 0.0, 1.0])
    Q, QD = random_states(robot, rng, 100)
    rel = []
    for q, qd in zip(Q, QD):
        A, B = ms.mass_matrix(q), rr.mass_matrix(q)
        p = kin.forward(robot, q)
        Pd = np.linalg.solve(kin.jacobian(robot, p), qd)
        rot = robot.m_l / 3 * sum(np.sum((Pd - qd[i] * u) ** 2) for i in range(3))
        assert np.isclose(qd @ (A - B) @ qd, rot, rtol=1e-12)
        one = np.ones(3)
        assert np.isclose(one @ A @ one, total, rtol=1e-13)
        assert np.isclose(one @ B @ one, total, rtol=1e-13)
        rel.append(np.linalg.norm(A - B, 2) / np.linalg.norm(B, 2))
    print(f"relative |M_ms - M_rr|_2 / |M_rr|_2: {min(rel):.4f} .. {max(rel):.4f}")
    # measured on the paper robot: 12.7 % to 13.9 % (spectral norm) over the sampled
    # workspace; 13.46 % at the start point (0, 0, z_min)
    assert 0.12 < min(rel) and max(rel) < 0.15


def test_forward_dynamics_against_the_lagrangian_reference(rng):
    """forward(q, qd, f) is the qdd of the independent reference's Lagrange
    equations, M_ref qdd = f - c_ref - G_ref (tests/reference_lagrange.py), on a
    printer-sized robot that is not the paper's, with tilted gravity; and
    inverse() of that qdd gives back f. The tolerance is the reference's c
    (fourth-order finite difference of M, < 1e-11 relative)."""
    robot = RobotParams(a=0.12, c=0.02, d=0.03, L=0.25, z_min=0.25, z_max=0.45, m_p=0.1,
                        m_s=0.15, m_l=0.02, gravity=TILTED_G, rod_radius=0.003,
                        parallelogram_width=0.04)
    P = sample_points(robot, rng, 3, radius=0.05)
    Q, QD = kin.inverse(robot, P), rng.normal(0.0, 0.5, (3, 3))
    for model, ref in ((RigidRodModel(robot), Reference(robot)),
                       (MassSplitModel(robot, 0.3), Reference(robot, lumped=True, w=0.3))):
        for q, qd in zip(Q, QD):
            f = rng.normal(0.0, 5.0, 3)
            rhs = f - ref.coriolis(q, qd) - ref.gravity(q)
            want = np.linalg.solve(ref.mass_matrix(q), rhs)
            got = model.forward(q, qd, f)
            scale = np.abs(np.linalg.solve(ref.mass_matrix(q), np.abs(rhs) + 1.0)).max()
            assert np.abs(got - want).max() < 1e-9 * scale, (type(model).__name__, got, want)
            # the robot does accelerate: the comparison is not between zeros
            assert np.abs(want).max() > 1.0
            np.testing.assert_allclose(model.inverse(q, qd, want), f, rtol=0,
                                       atol=1e-9 * (np.abs(f).max() + 1.0))


def test_slider_gravity_vanishes_with_spec_gravity(robot, rng):
    """With g = (0, -9.81, 0) perpendicular to the rails, G_s = 0 (the paper):
    G is J^-T of the platform's holding force alone."""
    model = MassSplitModel(robot, 0.5)
    Q, _ = random_states(robot, rng, 30)
    for q in Q:
        Jinv = np.linalg.inv(kin.jacobian(robot, kin.forward(robot, q)))
        assert np.allclose(model.gravity(q), Jinv.T @ np.array([0.0, 9.81 * model.mp_bar, 0.0]),
                           rtol=1e-13, atol=1e-13)
    # with gravity along the rails the sliders' own weight appears on each actuator
    up = MassSplitModel(robot.replace(gravity=(0.0, 0.0, -9.81)), 0.5)
    q = Q[0]
    Jinv = np.linalg.inv(kin.jacobian(robot, kin.forward(robot, q)))
    G_s = up.gravity(q) - Jinv.T @ np.array([0.0, 0.0, 9.81 * up.mp_bar])
    assert np.allclose(G_s, 9.81 * up.ms_bar, rtol=1e-13)


@pytest.mark.parametrize("w", [-0.1, 1.5, float("nan"), "half"])
def test_mass_split_ratio_validated(robot, w):
    with pytest.raises(ParameterError, match="w"):
        MassSplitModel(robot, w)
