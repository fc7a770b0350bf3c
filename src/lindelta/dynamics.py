"""Joint-space dynamic models f = M(q) qdd + c(q, qd) + G(q).

Two models share one interface (and one compiled kernel, because both have
the same structure; see ``docs/derivations.md``):

* :class:`MassSplitModel`: the paper's eqs. (1)-(6): rods massless, each rod's
  mass split w to the platform and 1-w to its slider.
* :class:`RigidRodModel`: the exact dynamics with each rod a uniform slender
  bar of mass m_l (no lumping).

Both are written with coefficients (alpha, beta, gamma, sigma, pi):

    M = alpha I + beta J^-T J^-1 + gamma (U J^-1 + J^-T U^T)
    c = -(beta J^-T + gamma U) J^-1 h
    G = -sigma U g - pi J^-T g

where U has rows u_i^T = e_z^T and g is the gravity vector. ``G`` is the
actuator force that holds the robot still (the sign convention of docs/conventions.md).
"""

from __future__ import annotations

import numpy as np

from . import _kernels as K
from .errors import ParameterError, WorkspaceError
from .params import RobotParams


def _vec3(x, name: str) -> np.ndarray:
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be 3 numbers, got {x!r:.80}") from None
    if arr.shape != (3,):
        raise ParameterError(f"{name} must have shape (3,), got {arr.shape}")
    return arr


def _check_robot(robot) -> None:
    if not isinstance(robot, RobotParams):
        raise ParameterError(f"robot must be a RobotParams, got {type(robot).__name__}")


class DynamicModel:
    """Base of the joint-space models; subclasses set ``coef``.

    Attributes
    ----------
    robot : RobotParams
    coef : ndarray, shape (5,)
        (alpha, beta, gamma, sigma, pi), kg.
    """

    name = "model"

    def __init__(self, robot: RobotParams, coef):
        if not isinstance(robot, RobotParams):
            raise ParameterError(f"robot must be a RobotParams, got {type(robot).__name__}")
        self.robot = robot
        self.coef = np.asarray(coef, dtype=float)
        self.coef.setflags(write=False)

    def _terms(self, q, qd):
        q = _vec3(q, "q")
        qd = _vec3(qd, "qd")
        M, c, G, p, pd, st = K.terms(self.robot.packed, self.coef, q, qd)
        if st == K.NO_SOLUTION:
            raise WorkspaceError(f"q = {q.tolist()} has no real forward-kinematics solution")
        if st != K.OK:
            raise WorkspaceError(f"q = {q.tolist()} is a singular configuration (J not invertible)")
        return M, c, G

    def terms(self, q, qd):
        """(M, c, G) at joint state (q, qd).

        Parameters
        ----------
        q : array (3,), m
        qd : array (3,), m/s

        Returns
        -------
        M : array (3, 3), kg
        c : array (3,), N (velocity-product forces, already times qd)
        G : array (3,), N (holding force against gravity)
        """
        return self._terms(q, qd)

    def mass_matrix(self, q) -> np.ndarray:
        """M(q), shape (3, 3), kg."""
        return self._terms(q, np.zeros(3))[0]

    def gravity(self, q) -> np.ndarray:
        """G(q), shape (3,), N: the force that holds the robot still."""
        return self._terms(q, np.zeros(3))[2]

    def forward(self, q, qd, f) -> np.ndarray:
        """Slider accelerations qdd (3,), m/s^2, under actuator forces f (3,), N."""
        M, c, G = self._terms(q, qd)
        return np.linalg.solve(M, _vec3(f, "f") - c - G)

    def inverse(self, q, qd, qdd) -> np.ndarray:
        """Actuator forces f (3,), N, that give slider accelerations qdd (3,)."""
        M, c, G = self._terms(q, qd)
        return M @ _vec3(qdd, "qdd") + c + G

    def __repr__(self):
        return f"{type(self).__name__}(coef={self.coef.tolist()})"


class MassSplitModel(DynamicModel):
    """The paper's lumped model, eqs. (1)-(6).

    Parameters
    ----------
    robot : RobotParams
    w : float in [0, 1]
        Mass proportion ratio: the share of each rod's mass lumped at the
        platform (the rest goes to its slider). The paper uses 0.5.

    Notes
    -----
    m_s_bar = m_s + 2 (1 - w) m_l, m_p_bar = m_p + m_load + 6 w m_l;
    M = m_s_bar I + m_p_bar J^-T J^-1, c = -m_p_bar J^-T J^-1 h,
    G = -m_s_bar U g - m_p_bar J^-T g (zero slider part for g perpendicular
    to the rails, as in the paper).
    """

    name = "mass-split"

    def __init__(self, robot: RobotParams, w: float = 0.5):
        _check_robot(robot)
        try:
            w = float(w)
        except (TypeError, ValueError, OverflowError):
            raise ParameterError(f"w must be a number in [0, 1], got {w!r}") from None
        if not 0.0 <= w <= 1.0:
            raise ParameterError(f"w (mass proportion ratio) must be in [0, 1], got {w!r}")
        self.w = w
        ms_bar = robot.m_s + 2.0 * (1.0 - w) * robot.m_l
        mp_bar = robot.m_p + robot.m_load + 6.0 * w * robot.m_l
        super().__init__(robot, (ms_bar, mp_bar, 0.0, ms_bar, mp_bar))

    @property
    def ms_bar(self) -> float:
        return float(self.coef[0])

    @property
    def mp_bar(self) -> float:
        return float(self.coef[1])


class RigidRodModel(DynamicModel):
    """Exact dynamics with each of the six rods a uniform slender bar of mass m_l.

    From d'Alembert's principle with the rod velocity field
    v(s) = (1 - s) qd_i u + s Pd (docs/derivations.md):
    alpha = m_s + 2 m_l / 3, beta = m_p + m_load + 2 m_l, gamma = m_l / 3,
    sigma = m_s + m_l, pi = m_p + m_load + 3 m_l.
    """

    name = "rigid-rod"

    def __init__(self, robot: RobotParams):
        _check_robot(robot)
        ml = robot.m_l
        mP = robot.m_p + robot.m_load
        super().__init__(robot, (robot.m_s + 2.0 * ml / 3.0, mP + 2.0 * ml, ml / 3.0,
                                 robot.m_s + ml, mP + 3.0 * ml))

    def energy(self, q, qd) -> float:
        """Total mechanical energy T + V, J (potential up to a constant)."""
        return float(K.energy(self.robot.packed, self.coef, _vec3(q, "q"), _vec3(qd, "qd")))


def make_model(name: str, robot: RobotParams, w: float = 0.5) -> DynamicModel:
    """Model by name: ``"mass-split"`` (with w) or ``"rigid-rod"``."""
    if name == "mass-split":
        return MassSplitModel(robot, w)
    if name == "rigid-rod":
        return RigidRodModel(robot)
    raise ParameterError(f"unknown model {name!r}; allowed: 'mass-split', 'rigid-rod'")
