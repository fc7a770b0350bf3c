"""The dynamic regressor: f = Y(q, qd, qdd) theta for both models.

Both of lindelta's models share (``docs/derivations.md``, section 4)

    M = alpha I + beta J^-T J^-1 + gamma (U J^-1 + J^-T U^T)
    c = -(beta J^-T + gamma U) J^-1 h
    G = -sigma U g - pi J^-T g

so the inverse dynamics plus rail friction ``b_i qd_i + F_i sign(qd_i)`` is
linear in the 11 *free coefficients*
``theta = (alpha, beta, gamma, sigma, pi, b_1..3, F_1..3)`` (section 7.1):

    Y_alpha = qdd,  Y_beta = J^-T Pdd,  Y_gamma = Pdd_z 1 + (1^T qdd) J^-T e_z,
    Y_sigma = -g_z 1,  Y_pi = -J^-T g,  Y_b = diag(qd),  Y_F = diag(sign(qd)).

The physical parameters of each model map linearly onto the coefficients
(section 7.2): :data:`PARAMETRISATIONS` holds the matrices, and
:func:`model_regressor` returns ``Y C`` for the exact model (``m_P, m_s,
m_l``: 9 parameters with friction) or the lumped one (``m_s_bar, m_p_bar``: 8).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _kernels as K
from ._jit import kernel
from .errors import ParameterError, WorkspaceError
from .params import RobotParams

#: Names of the 11 free coefficients, in column order of :func:`regressor`.
COEF_NAMES = ("alpha", "beta", "gamma", "sigma", "pi",
              "b1", "b2", "b3", "F1", "F2", "F3")
FRICTION_NAMES = ("b1", "b2", "b3", "F1", "F2", "F3")
#: Units of the friction parameters.
FRICTION_UNITS = ("N s/m",) * 3 + ("N",) * 3

# rows alpha, beta, gamma, sigma, pi; columns the physical masses
_C_EXACT = np.array([[0.0, 1.0, 2.0 / 3.0],
                     [1.0, 0.0, 2.0],
                     [0.0, 0.0, 1.0 / 3.0],
                     [0.0, 1.0, 1.0],
                     [1.0, 0.0, 3.0]])
_C_LUMPED = np.array([[1.0, 0.0],
                      [0.0, 1.0],
                      [0.0, 0.0],
                      [1.0, 0.0],
                      [0.0, 1.0]])
_C_FREE = np.eye(5)


@dataclass(frozen=True)
class Parametrisation:
    """How a model's physical parameters reach the coefficients.

    Attributes
    ----------
    name : str
        ``"exact"``, ``"lumped"`` or ``"free"``.
    mass_names : tuple of str
        The mass-like parameters (kg), in column order.
    C : ndarray (5, n_mass)
        ``(alpha, beta, gamma, sigma, pi) = C @ masses``.
    """

    name: str
    mass_names: tuple
    C: np.ndarray

    @property
    def names(self) -> tuple:
        """All parameter names: masses, then b1..b3 (N s/m), F1..F3 (N)."""
        return self.mass_names + FRICTION_NAMES

    @property
    def units(self) -> tuple:
        return ("kg",) * len(self.mass_names) + FRICTION_UNITS

    @property
    def n(self) -> int:
        return len(self.mass_names) + 6

    def full_matrix(self) -> np.ndarray:
        """(11, n): theta_free = full_matrix() @ theta_model."""
        m = len(self.mass_names)
        T = np.zeros((11, m + 6))
        T[:5, :m] = self.C
        T[5:, m:] = np.eye(6)
        return T

    def coefficients(self, theta) -> np.ndarray:
        """(alpha, beta, gamma, sigma, pi) from this model's parameter vector."""
        theta = np.asarray(theta, dtype=float)
        return self.C @ theta[:len(self.mass_names)]


PARAMETRISATIONS = {
    "exact": Parametrisation("exact", ("m_P", "m_s", "m_l"), _C_EXACT),
    "lumped": Parametrisation("lumped", ("m_s_bar", "m_p_bar"), _C_LUMPED),
    "free": Parametrisation("free", ("alpha", "beta", "gamma", "sigma", "pi"), _C_FREE),
}


def parametrisation(model: str) -> Parametrisation:
    """The :class:`Parametrisation` of ``"exact"``, ``"lumped"`` or ``"free"``."""
    try:
        return PARAMETRISATIONS[model]
    except (KeyError, TypeError):
        raise ParameterError(f"model must be one of {', '.join(PARAMETRISATIONS)}, got {model!r}",
                             keys=("model",)) from None


def physical_parameters(robot: RobotParams, model: str = "exact", friction=None) -> np.ndarray:
    """The parameter vector of ``model`` for a robot (and friction), the
    values that make ``Y theta`` equal that model's inverse dynamics.

    Parameters
    ----------
    robot : RobotParams
    model : "exact" (rigid-rod: m_P, m_s, m_l), "lumped" (mass-split with
        w = 0.5: m_s_bar, m_p_bar) or "free" (the five coefficients of the
        rigid-rod model)
    friction : None or (6,) (b_1..3 N s/m, F_1..3 N)

    Returns
    -------
    theta : (n,) array
    """
    fr = np.zeros(6) if friction is None else np.asarray(friction, dtype=float).reshape(6)
    mP = robot.m_p + robot.m_load
    if model == "exact":
        masses = [mP, robot.m_s, robot.m_l]
    elif model == "lumped":
        masses = [robot.m_s + robot.m_l, mP + 3.0 * robot.m_l]
    elif model == "free":
        masses = list(_C_EXACT @ np.array([mP, robot.m_s, robot.m_l]))
    else:
        parametrisation(model)
    return np.concatenate([np.asarray(masses, dtype=float), fr])


# --------------------------------------------------------------------------- #
# the per-sample kernel


@kernel(inline=True)
def regressor_at(rp, q, qd, qdd, v_eps, Y):
    """Fill Y (3, 11) with the free-coefficient regressor at (q, qd, qdd).

    Returns the kinematics status (OK, NO_SOLUTION or SINGULAR)."""
    p, status = K.fk(rp, q)
    if status != K.OK:
        Y[:, :] = np.nan
        return status
    J, status = K.jac(rp, p, q)
    Ji, det = K.inv3(J)
    if status != K.OK or not np.isfinite(det):
        Y[:, :] = np.nan
        return K.SINGULAR
    pd0 = Ji[0, 0] * qd[0] + Ji[0, 1] * qd[1] + Ji[0, 2] * qd[2]
    pd1 = Ji[1, 0] * qd[0] + Ji[1, 1] * qd[1] + Ji[1, 2] * qd[2]
    pd2 = Ji[2, 0] * qd[0] + Ji[2, 1] * qd[1] + Ji[2, 2] * qd[2]
    # b = qdd - h, h_i = |pd - qd_i u|^2 / (p_z - q_i)
    vv = pd0 * pd0 + pd1 * pd1
    b0 = qdd[0] - (vv + (pd2 - qd[0]) ** 2) / (p[2] - q[0])
    b1 = qdd[1] - (vv + (pd2 - qd[1]) ** 2) / (p[2] - q[1])
    b2 = qdd[2] - (vv + (pd2 - qd[2]) ** 2) / (p[2] - q[2])
    a0 = Ji[0, 0] * b0 + Ji[0, 1] * b1 + Ji[0, 2] * b2          # Pdd
    a1 = Ji[1, 0] * b0 + Ji[1, 1] * b1 + Ji[1, 2] * b2
    a2 = Ji[2, 0] * b0 + Ji[2, 1] * b1 + Ji[2, 2] * b2
    g0, g1, g2 = rp[14], rp[15], rp[16]
    sq = qdd[0] + qdd[1] + qdd[2]
    for r in range(3):
        Y[r, 0] = qdd[r]
        Y[r, 1] = Ji[0, r] * a0 + Ji[1, r] * a1 + Ji[2, r] * a2
        Y[r, 2] = a2 + sq * Ji[2, r]
        Y[r, 3] = -g2
        Y[r, 4] = -(Ji[0, r] * g0 + Ji[1, r] * g1 + Ji[2, r] * g2)
        for k in range(6):
            Y[r, 5 + k] = 0.0
        Y[r, 5 + r] = qd[r]
        if v_eps > 0.0:
            Y[r, 8 + r] = np.tanh(qd[r] / v_eps)
        else:
            Y[r, 8 + r] = np.sign(qd[r])
    return K.OK


@kernel
def regressor_batch(rp, Q, QD, QDD, v_eps):
    """Free-coefficient regressor (N, 3, 11) along N samples, and the first
    sample without kinematics (-1 if none)."""
    n = Q.shape[0]
    Y = np.empty((n, 3, 11))
    bad = -1
    for k in range(n):
        st = regressor_at(rp, Q[k], QD[k], QDD[k], v_eps, Y[k])
        if st != K.OK and bad < 0:
            bad = k
    return Y, bad


def _samples(x, name: str) -> tuple[np.ndarray, bool]:
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 1 and arr.shape[0] == 3:
        return np.ascontiguousarray(arr[None, :]), True
    if arr.ndim == 2 and arr.shape[1] == 3:
        return np.ascontiguousarray(arr), False
    raise ParameterError(f"{name} must have shape (3,) or (N, 3), got {arr.shape}", keys=(name,))


def regressor(robot: RobotParams, q, qd, qdd, coulomb_velocity: float = 0.0) -> np.ndarray:
    """Free-coefficient regressor Y with f = Y theta, theta as :data:`COEF_NAMES`.

    Parameters
    ----------
    robot : RobotParams
        Geometry and gravity (its masses are not used).
    q, qd, qdd : array (3,) or (N, 3)
        Slider positions (m), velocities (m/s), accelerations (m/s^2).
    coulomb_velocity : float, m/s
        0: Coulomb columns sign(qd); > 0: tanh(qd / coulomb_velocity).

    Returns
    -------
    Y : array (3, 11) or (N, 3, 11)
        Columns: alpha, beta, gamma (kg -> N: m/s^2), sigma, pi (m/s^2),
        b_1..3 (m/s), F_1..3 (1).

    Raises
    ------
    WorkspaceError
        A sample has no forward kinematics or a singular Jacobian.
    """
    Q, single = _samples(q, "q")
    QD, _ = _samples(qd, "qd")
    QDD, _ = _samples(qdd, "qdd")
    if not (Q.shape == QD.shape == QDD.shape):
        raise ParameterError(f"q, qd and qdd must have the same shape, got {Q.shape}, "
                             f"{QD.shape}, {QDD.shape}")
    Y, bad = regressor_batch(robot.packed, Q, QD, QDD, float(coulomb_velocity))
    if bad >= 0:
        raise WorkspaceError(f"sample {bad}: q = {Q[bad].tolist()} has no forward kinematics "
                             f"or a singular Jacobian")
    return Y[0] if single else Y


@kernel
def model_regressor_batch(rp, Q, QD, QDD, v_eps, T):
    """``Y T`` (N, 3, n) along N samples without the (N, 3, 11) intermediate,
    and the first sample without kinematics (-1 if none)."""
    n = Q.shape[0]
    m = T.shape[1]
    Y = np.empty((n, 3, m))
    Yk = np.empty((3, 11))
    bad = -1
    for k in range(n):
        st = regressor_at(rp, Q[k], QD[k], QDD[k], v_eps, Yk)
        if st != K.OK and bad < 0:
            bad = k
        for r in range(3):
            for j in range(m):
                acc = 0.0
                for c in range(11):
                    acc += Yk[r, c] * T[c, j]
                Y[k, r, j] = acc
    return Y, bad


def model_regressor(robot: RobotParams, q, qd, qdd, model: str = "exact",
                    coulomb_velocity: float = 0.0) -> np.ndarray:
    """Regressor of one model's physical parameters: ``Y_model = Y T``.

    Parameters
    ----------
    model : "exact", "lumped" or "free" (see :data:`PARAMETRISATIONS`)

    Returns
    -------
    array (3, n) or (N, 3, n), n = 9 (exact), 8 (lumped), 11 (free)
    """
    T = np.ascontiguousarray(parametrisation(model).full_matrix())
    Q, single = _samples(q, "q")
    QD, _ = _samples(qd, "qd")
    QDD, _ = _samples(qdd, "qdd")
    if not (Q.shape == QD.shape == QDD.shape):
        raise ParameterError(f"q, qd and qdd must have the same shape, got {Q.shape}, "
                             f"{QD.shape}, {QDD.shape}")
    Y, bad = model_regressor_batch(robot.packed, Q, QD, QDD, float(coulomb_velocity), T)
    if bad >= 0:
        raise WorkspaceError(f"sample {bad}: q = {Q[bad].tolist()} has no forward kinematics "
                             f"or a singular Jacobian")
    return Y[0] if single else Y


def stack(Y: np.ndarray) -> np.ndarray:
    """(N, 3, n) -> (3N, n), rows sample by sample (f_1 of sample 0, f_2, f_3, ...)."""
    return Y.reshape(-1, Y.shape[-1])


# --------------------------------------------------------------------------- #
# rank analysis


def column_scales(W: np.ndarray) -> np.ndarray:
    """2-norm of each column of a stacked regressor W (3N, n); zero columns get 1."""
    s = np.linalg.norm(W, axis=0)
    return np.where(s > 0, s, 1.0)


def condition_number(W: np.ndarray, scaled: bool = True) -> float:
    """2-norm condition number of a stacked regressor (3N, n).

    ``scaled=True`` first divides each column by its norm (equilibration):
    the number then does not depend on the units of the parameters, and is
    within sqrt(n) of the best over all column scalings (van der Sluis).
    """
    A = W / column_scales(W) if scaled else W
    if A.shape[0] > 20 * A.shape[1]:
        # tall: the singular values of A are those of R in A = QR (one
        # Householder pass, cheaper than the SVD of A)
        A = np.linalg.qr(A, mode="r")
    s = np.linalg.svd(A, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")


def _leading(v: np.ndarray) -> int:
    """Index of the first entry of ``v`` as large as the largest to 1e-9
    (relative): entries equal but for round-off must not let the CPU pick."""
    a = np.abs(v)
    return int(np.flatnonzero(a >= a.max() * (1.0 - 1e-9))[0])


@dataclass(frozen=True)
class BaseParameters:
    """Outcome of :func:`base_parameters`.

    Attributes
    ----------
    names : tuple of str        all parameters, in column order
    rank : int                  numerical rank
    base : tuple of str         an independent set (pivoted-QR order)
    dependent : tuple of str    parameters not identifiable given ``base``
    r_diag : ndarray            |R_kk| of the pivoted QR of the scaled regressor,
                                in pivot order
    singular_values : ndarray   of the scaled regressor, descending
    null_space : ndarray (n, n - rank)  combinations that leave f unchanged
                                (rows: parameters, in the scaled units; each
                                column with its leading entry positive: the
                                first of its largest, to 1e-9 relative)
    """

    names: tuple
    rank: int
    base: tuple
    dependent: tuple
    r_diag: np.ndarray
    singular_values: np.ndarray
    null_space: np.ndarray

    def describe_null_space(self, tol: float = 0.05) -> list[str]:
        """Each null direction as text, e.g. ``'sigma'`` or ``'0.71 m_s - 0.71 F1'``."""
        out = []
        for v in self.null_space.T:
            v = v / v[_leading(v)]   # the leading entry +1 (SVD signs are arbitrary)
            terms = [(c, n) for c, n in zip(v, self.names) if abs(c) > tol]
            out.append(" ".join(f"{'+' if c > 0 else '-'} {abs(c):.2g} {n}" for c, n in terms)
                       .lstrip("+ "))
        return out


def base_parameters(W: np.ndarray, names, rtol: float = 1e-8) -> BaseParameters:
    """Rank and base parameters of a stacked regressor by pivoted QR and SVD.

    Parameters
    ----------
    W : array (3N, n)
        Stacked regressor (see :func:`stack`).
    names : sequence of n str
    rtol : float
        A singular value (or R diagonal) below ``rtol`` times the largest
        counts as zero (columns are normalised first).
    """
    from scipy.linalg import qr

    names = tuple(names)
    A = W / column_scales(W)
    _, R, piv = qr(A, mode="economic", pivoting=True)
    rd = np.abs(np.diag(R))
    s = np.linalg.svd(A, compute_uv=False)
    rank = int(np.sum(s > rtol * s[0])) if s[0] > 0 else 0
    _, _, Vt = np.linalg.svd(A)
    null = Vt[rank:].T
    # the SVD's signs are arbitrary (they differ between LAPACK builds and
    # CPUs): each direction is given with its largest entry positive
    if null.size:
        big = np.array([v[_leading(v)] for v in null.T])
        null = null * np.where(big < 0, -1.0, 1.0)
    base = tuple(names[i] for i in piv[:rank])
    dep = tuple(names[i] for i in piv[rank:])
    return BaseParameters(names, rank, base, dep, rd, s, null)


# --------------------------------------------------------------------------- #
# the Slotine-Li regressor (adaptive control, docs/derivations.md 7.4)


@kernel(inline=True)
def sl_regressor_at(rp, q, qd, v, a, v_eps, Y):
    """Fill Y (3, 11) with Y(q, qd, v, a): ``Y theta = M a + C(q, qd) v + G
    + b v + F tanh(v / v_eps)`` with the C of section 7.4 (Mdot - 2C skew).

    With v = qd and a = qdd it is :func:`regressor_at` (up to the Coulomb
    smoothing). Returns the kinematics status."""
    p, status = K.fk(rp, q)
    if status != K.OK:
        Y[:, :] = np.nan
        return status
    J, status = K.jac(rp, p, q)
    A, det = K.inv3(J)
    if status != K.OK or not np.isfinite(det):
        Y[:, :] = np.nan
        return K.SINGULAR
    R_ = rp[0]
    # platform velocity and w = A v
    pdx = A[0, 0] * qd[0] + A[0, 1] * qd[1] + A[0, 2] * qd[2]
    pdy = A[1, 0] * qd[0] + A[1, 1] * qd[1] + A[1, 2] * qd[2]
    pdz = A[2, 0] * qd[0] + A[2, 1] * qd[1] + A[2, 2] * qd[2]
    wx = A[0, 0] * v[0] + A[0, 1] * v[1] + A[0, 2] * v[2]
    wy = A[1, 0] * v[0] + A[1, 1] * v[1] + A[1, 2] * v[2]
    # Jdot w, row i: (pdx wx + pdy wy)/dz - dzdot ((x - R e_ix) wx + (y - R e_iy) wy)/dz^2
    b = np.empty(3)
    for i in range(3):
        dz = p[2] - q[i]
        dzd = pdz - qd[i]
        rx = p[0] - R_ * rp[2 + 2 * i]
        ry = p[1] - R_ * rp[3 + 2 * i]
        b[i] = a[i] - ((pdx * wx + pdy * wy) / dz - dzd * (rx * wx + ry * wy) / (dz * dz))
    # Z = A a + Adot v = A (a - Jdot A v)
    z0 = A[0, 0] * b[0] + A[0, 1] * b[1] + A[0, 2] * b[2]
    z1 = A[1, 0] * b[0] + A[1, 1] * b[1] + A[1, 2] * b[2]
    z2 = A[2, 0] * b[0] + A[2, 1] * b[1] + A[2, 2] * b[2]
    g0, g1, g2 = rp[14], rp[15], rp[16]
    sa = a[0] + a[1] + a[2]
    for r in range(3):
        Y[r, 0] = a[r]
        Y[r, 1] = A[0, r] * z0 + A[1, r] * z1 + A[2, r] * z2
        Y[r, 2] = z2 + sa * A[2, r]
        Y[r, 3] = -g2
        Y[r, 4] = -(A[0, r] * g0 + A[1, r] * g1 + A[2, r] * g2)
        for k in range(6):
            Y[r, 5 + k] = 0.0
        Y[r, 5 + r] = v[r]
        if v_eps > 0.0:
            Y[r, 8 + r] = np.tanh(v[r] / v_eps)
        else:
            Y[r, 8 + r] = np.sign(v[r])
    return K.OK


def sl_regressor(robot: RobotParams, q, qd, v, a, coulomb_velocity: float = 0.0) -> np.ndarray:
    """Slotine-Li regressor (3, 11) at one state: ``Y theta = M(q) a + C(q, qd) v
    + G(q) + b v + F sign(v)``, theta as :data:`COEF_NAMES` (section 7.4)."""
    Y = np.empty((3, 11))
    arrs = [np.ascontiguousarray(np.asarray(x, dtype=float).reshape(3)) for x in (q, qd, v, a)]
    st = _sl_one(robot.packed, *arrs, float(coulomb_velocity), Y)
    if st != K.OK:
        raise WorkspaceError(f"q = {arrs[0].tolist()} has no forward kinematics or a singular "
                             f"Jacobian")
    return Y


@kernel
def _sl_one(rp, q, qd, v, a, v_eps, Y):
    return sl_regressor_at(rp, q, qd, v, a, v_eps, Y)
