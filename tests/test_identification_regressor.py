"""The regressor f = Y theta (docs/derivations.md, section 7): against both
models' inverse dynamics, against an independent Lagrangian reference (column
by column), against the analytic plant's friction law, and its rank."""

import numpy as np
import pytest

import lindelta as ld
from lindelta import _kernels as K
from lindelta.errors import ParameterError, WorkspaceError
from lindelta import regressor as R
from reference_lagrange import Reference

PAPER = ld.RobotParams.paper()
PRINTER = ld.RobotParams(a=0.12, c=0.02, d=0.03, L=0.25, z_min=0.25, z_max=0.45, m_p=0.1,
                         m_s=0.15, m_l=0.02, gravity=(0, 0, -9.81), rod_radius=0.003,
                         parallelogram_width=0.04)
# not the paper's either: tilted gravity, a payload, other tower angles
ODD = ld.RobotParams(a=0.2, c=0.02, d=0.04, L=0.3, z_min=0.26, z_max=0.5, m_p=0.3, m_s=0.4,
                     m_l=0.05, m_load=0.2, tower_angles_deg=(0, 125, 240),
                     gravity=(1.0, -3.0, -9.0))
ROBOTS = {"paper": PAPER, "printer": PRINTER, "odd": ODD}


def random_states(robot, n, seed=0, vel=0.4, acc=4.0):
    rng = np.random.default_rng(seed)
    r = 0.3 * robot.R
    ang = rng.uniform(0, 2 * np.pi, n)
    rad = r * np.sqrt(rng.uniform(0, 1, n))
    P = np.column_stack([rad * np.cos(ang), rad * np.sin(ang),
                         rng.uniform(robot.z_min, robot.z_max, n)])
    Q = ld.kinematics.inverse(robot, P)
    return Q, rng.normal(0, vel, (n, 3)), rng.normal(0, acc, (n, 3))


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("model", ["exact", "lumped", "free"])
def test_regressor_equals_inverse_dynamics(name, model):
    robot = ROBOTS[name]
    dyn = ld.MassSplitModel(robot, 0.5) if model == "lumped" else ld.RigidRodModel(robot)
    theta = R.physical_parameters(robot, model)
    Q, QD, QDD = random_states(robot, 200, seed=1)
    Y = R.model_regressor(robot, Q, QD, QDD, model)
    assert Y.shape == (200, 3, R.parametrisation(model).n)
    for k in range(200):
        f = dyn.inverse(Q[k], QD[k], QDD[k])
        assert np.abs(Y[k] @ theta - f).max() <= 1e-12 * np.abs(f).max()


@pytest.mark.parametrize("w", [0.0, 0.3, 1.0])
def test_lumped_any_w(w):
    """The lumped parametrisation holds for any w (m_s_bar, m_p_bar of eq. 1)."""
    dyn = ld.MassSplitModel(PRINTER, w)
    theta = np.r_[dyn.ms_bar, dyn.mp_bar, np.zeros(6)]
    Q, QD, QDD = random_states(PRINTER, 50, seed=2)
    Y = R.model_regressor(PRINTER, Q, QD, QDD, "lumped")
    for k in range(50):
        f = dyn.inverse(Q[k], QD[k], QDD[k])
        assert np.abs(Y[k] @ theta - f).max() <= 1e-12 * np.abs(f).max()


@pytest.mark.parametrize("name", ["paper", "printer"])
def test_columns_against_lagrange_reference(name):
    """Each exact-model mass column is the change of the independent
    Lagrangian reference's force when that mass grows by 1 kg (f is linear in
    the masses), so every column is checked on its own."""
    robot = ROBOTS[name]
    Q, QD, QDD = random_states(robot, 2, seed=3)
    Y = R.model_regressor(robot, Q, QD, QDD, "exact")

    def ref_force(rb, k):
        ref = Reference(rb)
        q, qd, qdd = Q[k], QD[k], QDD[k]
        return ref.mass_matrix(q) @ qdd + ref.coriolis(q, qd) + ref.gravity(q)

    bumps = [dict(m_p=robot.m_p + 1.0), dict(m_s=robot.m_s + 1.0), dict(m_l=robot.m_l + 1.0)]
    for k in range(2):
        f0 = ref_force(robot, k)
        for j, bump in enumerate(bumps):
            col = ref_force(robot.replace(**bump), k) - f0
            assert np.abs(Y[k, :, j] - col).max() <= 1e-6 * max(1.0, np.abs(col).max()), (k, j)


def test_potential_columns_by_finite_differences():
    """Y_pi = d(-g.P)/dq and Y_sigma = d(-g_z sum q)/dq, by central
    differences of forward kinematics (the holding forces of unit masses)."""
    robot = ODD
    g = robot.g
    Q, _, _ = random_states(robot, 5, seed=4)
    Y = R.regressor(robot, Q, np.zeros_like(Q), np.zeros_like(Q))
    h = 1e-6
    for k in range(5):
        for i in range(3):
            dq = np.zeros(3)
            dq[i] = h
            dV = (-g @ ld.kinematics.forward(robot, Q[k] + dq)
                  + g @ ld.kinematics.forward(robot, Q[k] - dq)) / (2 * h)
            assert Y[k, i, 4] == pytest.approx(dV, rel=1e-7, abs=1e-9)
            assert Y[k, i, 3] == pytest.approx(-g[2], rel=1e-15)
        assert np.all(Y[k, :, :3] == 0.0)  # no motion: no inertial force


def test_friction_columns_match_the_analytic_plant():
    """The analytic plant's rail friction (tanh-smoothed Coulomb) is what the
    friction columns with the same smoothing velocity give back."""
    robot = PRINTER
    coef = ld.RigidRodModel(robot).coef
    visc, coul, veps = np.array([1.5, 2.0, 0.7]), np.array([0.3, 0.5, 0.2]), 1e-3
    theta = np.r_[R.physical_parameters(robot, "exact")[:3], visc, coul]
    Q, QD, _ = random_states(robot, 30, seed=5, vel=0.01)
    rng = np.random.default_rng(6)
    for k in range(30):
        f = rng.normal(0, 3, 3)
        qdd, st = K.plant_accel(robot.packed, np.ascontiguousarray(coef), Q[k], QD[k], f,
                                visc, coul, veps)
        assert st == K.OK
        y = R.model_regressor(robot, Q[k], QD[k], qdd, "exact", coulomb_velocity=veps)
        assert np.abs(y @ theta - f).max() <= 1e-11 * np.abs(f).max()
    y = R.regressor(robot, Q[0], np.array([0.2, -0.1, 0.0]), np.zeros(3))
    assert list(np.diag(y[:, 8:])) == [1.0, -1.0, 0.0]
    assert list(np.diag(y[:, 5:8])) == [0.2, -0.1, 0.0]


@pytest.mark.parametrize("name, ranks", [
    ("paper", {"free": 10, "exact": 9, "lumped": 8}),    # g_z = 0: sigma's column is zero
    ("printer", {"free": 11, "exact": 9, "lumped": 8}),
    ("odd", {"free": 11, "exact": 9, "lumped": 8}),
])
def test_rank_and_base_parameters(name, ranks):
    robot = ROBOTS[name]
    Q, QD, QDD = random_states(robot, 300, seed=7)
    for model, rank in ranks.items():
        names = R.parametrisation(model).names
        bp = R.base_parameters(R.stack(R.model_regressor(robot, Q, QD, QDD, model)), names)
        assert bp.rank == rank, (model, bp.singular_values)
        assert len(bp.base) == rank
        s = bp.singular_values
        assert s[rank - 1] / s[0] > 1e-3          # the kept directions are well excited
        if rank < len(names):
            assert s[rank] / s[0] < 1e-12        # the dropped one is round-off
            assert bp.dependent == ("sigma",)
            assert bp.describe_null_space() == ["1 sigma"]


def test_rank_drops_when_a_rail_does_not_reverse():
    """A rail moving one way only: its Coulomb column is constant, and with
    all three so, their sum is collinear with the sigma column (g_z != 0)."""
    robot = PRINTER
    Q, QD, QDD = random_states(robot, 300, seed=8)
    QD = np.abs(QD) + 0.01
    bp = R.base_parameters(R.stack(R.model_regressor(robot, Q, QD, QDD, "free")),
                           R.COEF_NAMES)
    assert bp.rank == 10
    v = bp.null_space[:, 0]
    nz = {n for n, c in zip(bp.names, v) if abs(c) > 1e-6}
    assert nz == {"sigma", "F1", "F2", "F3"}


def test_exact_parametrisation_inverts():
    """m_l = 3 gamma, m_s = alpha - 2 gamma, m_P = beta - 6 gamma; sigma =
    alpha + gamma and pi = beta + 3 gamma for both models (section 7.2)."""
    k = R.parametrisation("exact").coefficients(R.physical_parameters(ODD, "exact"))
    alpha, beta, gamma, sigma, pi = k
    assert np.allclose(ld.RigidRodModel(ODD).coef, k, rtol=1e-15)
    assert 3 * gamma == pytest.approx(ODD.m_l)
    assert alpha - 2 * gamma == pytest.approx(ODD.m_s)
    assert beta - 6 * gamma == pytest.approx(ODD.m_p + ODD.m_load)
    for coef in (ld.RigidRodModel(ODD).coef, ld.MassSplitModel(ODD, 0.3).coef):
        assert coef[3] == pytest.approx(coef[0] + coef[2])
        assert coef[4] == pytest.approx(coef[1] + 3 * coef[2])


def test_bad_input():
    with pytest.raises(ParameterError):
        R.regressor(PAPER, np.zeros((4, 3)), np.zeros((3, 3)), np.zeros((4, 3)))
    with pytest.raises(ParameterError):
        R.regressor(PAPER, np.zeros(4), np.zeros(4), np.zeros(4))
    with pytest.raises(WorkspaceError, match="sample 1"):
        q = ld.kinematics.inverse(PAPER, [0, 0, 0.5])
        R.regressor(PAPER, np.array([q, q + [0.0, 0.0, 0.5]]), np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(ParameterError, match="model"):
        R.parametrisation("exactly")


def test_compiled_matches_plain_python():
    """The numba kernel against the same source run as plain Python."""
    Q, QD, QDD = random_states(ODD, 20, seed=9)
    Y = R.regressor(ODD, Q, QD, QDD)
    py = getattr(R.regressor_batch, "py_func", R.regressor_batch)
    Yp, bad = py(ODD.packed, Q, QD, QDD, 0.0)
    assert bad == -1
    assert np.allclose(Y, Yp, rtol=1e-13, atol=1e-13)


def test_null_directions_have_a_sign_convention():
    """The SVD's signs are arbitrary (they differed between two CPUs here):
    each null direction is given with its leading entry positive, the first
    of its largest (to round-off: x and z tie below, and for many seeds the
    SVD makes |z| the larger by an ulp)."""
    from lindelta.regressor import base_parameters

    for seed in range(40):
        rng = np.random.default_rng(seed)
        a, b = rng.normal(size=(2, 60))
        _check_signs(base_parameters, a, b)


def _check_signs(base_parameters, a, b):
    # (in the scaled units: columns of unit norm, so -2a counts as -a)
    for cols, text in (([a, b, a], "1 x - 1 z"), ([a, b, -a], "1 x + 1 z"),
                       ([a, b, -2.0 * a], "1 x + 1 z")):
        for flip in (1.0, -1.0):                     # the same space, either sign of W
            bp = base_parameters(flip * np.column_stack(cols), ("x", "y", "z"))
            assert bp.rank == 2 and bp.null_space.shape == (3, 1)
            v = bp.null_space[:, 0]
            assert v[0] > 0 and abs(abs(v[0]) - abs(v[2])) < 1e-12
            assert bp.describe_null_space() == [text]
