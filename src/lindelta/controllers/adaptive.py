"""Adaptive computed torque (Slotine and Li), with the identification regressor.

With e = q_d - q, a reference velocity and acceleration

    v = qd_d + Lambda e,   a = qdd_d + Lambda e',   s = v - qd = e' + Lambda e

the law is

    f = Y(q, qd, v, a) theta_hat + K_D s
    theta_hat' = Proj[ Gamma Y^T s ]

where ``Y theta = M(q) a + C(q, qd) v + G(q) + b v + F tanh(v / v_c)`` is the
Slotine-Li regressor of the exact (rigid-rod) model
(:func:`lindelta.regressor.sl_regressor_at`) with a C for
which Mdot - 2C is skew (docs/derivations.md, section 7.4). The parameters
are the exact model's base parameters theta = (m_P, m_s, m_l, b_1..3,
F_1..3). With ``adapt = "payload"`` only m_P = m_p + m_load adapts (the rest
is the model robot's, friction as given); with ``adapt = "all"`` every one
does. Gamma is diagonal and the projection clips each estimate to its box
[lower, upper] after each Euler step (a projection that keeps the Lyapunov
function V = s^T M s / 2 + (theta_hat - theta)^T Gamma^-1 (theta_hat - theta) / 2
non-increasing for a box that holds the true parameters, and the estimates
physical and bounded whatever the noise).

The estimates are the controller's state (``controller.state[:9]``), so after
a run they hold the final estimates; :attr:`AdaptiveComputedTorque.estimates`
names them.
"""

from __future__ import annotations

import numpy as np

from .._util import Layout
from ..dynamics import DynamicModel, RigidRodModel
from ..errors import ParameterError
from ..regressor import PARAMETRISATIONS, physical_parameters, sl_regressor_at
from ..params import N_DYNAMICS, RobotParams
from ..schema import Field, Schema, choice, gain, real
from .base import FORCE_LIMIT, Controller, gain_text, law

#: names of the nine adapted parameters, in state order
NAMES = PARAMETRISATIONS["exact"].names

#: the packed parameters: the robot, T (11 x 9, the full regressor's columns to the nine
#: adapted parameters), Kd, Lambda, Gamma, the lower and upper bounds, the force limit, v_c
PARAMS = Layout(rp=N_DYNAMICS, T=11 * 9, kd=9, lam=9, gamma=9, lower=9, upper=9, fmax=3, v_c=1)
_RP, _T, _KD, _LA, _GA, _LO, _HI, _FM, _VC, _N = PARAMS.bounds
#: state: theta_hat (9) | t of the last call | 1 once started
_STATE = 11


@law
def adaptive_law(t, q, qd, qr, qdr, qddr, params, state, f):
    rp = params[_RP:_T]
    T = params[_T:_KD].reshape((11, 9))
    Kd = params[_KD:_LA].reshape((3, 3))
    La = params[_LA:_GA].reshape((3, 3))
    e = qr - q
    ed = qdr - qd
    v = np.empty(3)
    a = np.empty(3)
    s = np.empty(3)
    for i in range(3):
        v[i] = qdr[i] + La[i, 0] * e[0] + La[i, 1] * e[1] + La[i, 2] * e[2]
        a[i] = qddr[i] + La[i, 0] * ed[0] + La[i, 1] * ed[1] + La[i, 2] * ed[2]
        s[i] = v[i] - qd[i]
    Yf = np.empty((3, 11))
    st = sl_regressor_at(rp, q, qd, v, a, params[_VC], Yf)
    if st != 0:
        for i in range(3):
            f[i] = np.nan
        return 0
    Y = np.empty((3, 9))
    for i in range(3):
        for j in range(9):
            acc = 0.0
            for c in range(11):
                acc += Yf[i, c] * T[c, j]
            Y[i, j] = acc
    th = state[:9]
    for i in range(3):
        acc = Kd[i, 0] * s[0] + Kd[i, 1] * s[1] + Kd[i, 2] * s[2]
        for k in range(9):
            acc += Y[i, k] * th[k]
        fm = params[_FM + i]
        f[i] = min(max(acc, -fm), fm)
    # adaptation: Euler step over the time since the last call, then projection
    dt = t - state[9] if state[10] > 0.0 else 0.0
    state[9] = t
    state[10] = 1.0
    if dt > 0.0:
        for k in range(9):
            g = params[_GA + k]
            if g > 0.0:
                x = th[k] + dt * g * (Y[0, k] * s[0] + Y[1, k] * s[1] + Y[2, k] * s[2])
                th[k] = min(max(x, params[_LO + k]), params[_HI + k])
    return 0


class AdaptiveComputedTorque(Controller):
    """Slotine-Li adaptive computed torque (module docstring).

    Parameters
    ----------
    model : DynamicModel or RobotParams
        The robot as the controller believes it: its masses start the
        estimates (a RigidRodModel's robot, or a RobotParams).
    kd : gain, N s/m
        K_D on s.
    lam : gain, 1/s
        Lambda in s = e' + Lambda e.
    adapt : "payload" or "all"
    gamma : None or (9,)
        Adaptation gains of (m_P, m_s, m_l) (kg s^2/m^2), b_1..3 (N s^2/m^3)
        and F_1..3 (N/m); default (30, 30, 30, 3000, 3000, 3000, 300, 300,
        300), tuned on the paper robot (tests/test_adaptive.py). With
        ``adapt = "payload"`` only the first is used.
    friction : (6,) or None
        Initial viscous (N s/m) and Coulomb (N) friction estimates.
    lower, upper : (9,) or None
        Projection box; default masses in [0, 3 x model + payload_max for
        m_P], friction in [0, 100].
    payload_max : float, kg
        Largest payload the box allows (default 5 kg).
    coulomb_velocity : float, m/s
        Smoothing of the Coulomb term, tanh(v / coulomb_velocity).
    force_limit : None, float or (3,), N
    """

    name = "adaptive"
    summary = "Slotine-Li adaptive computed torque (payload or all base parameters)"
    has_model = True
    law = adaptive_law
    state_size = _STATE
    schema = Schema(
        kd=Field(gain(), 200.0, "N s/m", "K_D on the sliding variable s = e' + Lambda e"),
        lam=Field(gain(), 20.0, "1/s", "Lambda in s = e' + Lambda e"),
        adapt=Field(choice("payload", "all"), "payload", "",
                    "adapt the platform + payload mass only, or all nine base parameters"),
        gamma_mass=Field(real(nonneg=True), 30.0, "kg s^2/m^2",
                         "adaptation gain of the masses m_P, m_s, m_l"),
        gamma_viscous=Field(real(nonneg=True), 3000.0, "N s^2/m^3",
                            "adaptation gain of the viscous friction b_i (adapt = 'all')"),
        gamma_coulomb=Field(real(nonneg=True), 300.0, "N/m",
                            "adaptation gain of the Coulomb friction F_i (adapt = 'all')"),
        payload_max=Field(real(nonneg=True), 5.0, "kg", "largest payload the projection allows"),
        coulomb_velocity=Field(real(positive=True), 0.005, "m/s",
                               "Coulomb term tanh(v / coulomb_velocity)"),
        force_limit=FORCE_LIMIT,
    )

    def __init__(self, model, kd=200.0, lam=20.0, adapt: str = "payload", gamma=None,
                 friction=None, lower=None, upper=None, payload_max: float = 5.0,
                 coulomb_velocity: float = 0.005, force_limit=None):
        if isinstance(model, DynamicModel):
            robot = model.robot
        elif isinstance(model, RobotParams):
            robot = model
        else:
            raise ParameterError(f"model must be a DynamicModel or RobotParams, got "
                                 f"{type(model).__name__}", keys="model")
        adapt = self._check("adapt", adapt)
        self.model = RigidRodModel(robot)
        self.kd = self._gain("kd", kd)
        self.lam = self._gain("lam", lam)
        self.adapt = adapt
        g = (np.r_[[30.0] * 3, [3000.0] * 3, [300.0] * 3] if gamma is None
             else np.asarray(gamma, dtype=float).reshape(-1).copy())
        if g.shape != (9,) or not np.all(np.isfinite(g)) or (g < 0).any():
            raise ParameterError(f"gamma must be 9 numbers >= 0 ({', '.join(NAMES)}), got "
                                 f"{gamma!r}", keys="gamma")
        if adapt == "payload":
            g[1:] = 0.0
        self.gamma = g
        payload_max = self._check("payload_max", payload_max)
        self.theta0 = physical_parameters(robot, "exact", friction)
        m0 = self.theta0[:3]
        lo = np.zeros(9) if lower is None else np.asarray(lower, float).reshape(9)
        hi = (np.r_[3 * m0[0] + payload_max, 3 * m0[1:], np.full(6, 100.0)] if upper is None
              else np.asarray(upper, float).reshape(9))
        if adapt == "payload" and lower is None:
            lo[0] = robot.m_p
        if not (np.all(lo <= self.theta0) and np.all(self.theta0 <= hi)):
            raise ParameterError("the initial estimates must lie inside [lower, upper]",
                                 keys=("lower", "upper"))
        self.lower, self.upper = lo, hi
        self.coulomb_velocity = self._check("coulomb_velocity", coulomb_velocity)
        self.force_limit = self._force_limit(force_limit)

    @classmethod
    def from_config(cls, values, robot, model_robot):
        g = np.r_[[values["gamma_mass"]] * 3, [values["gamma_viscous"]] * 3,
                  [values["gamma_coulomb"]] * 3]
        return cls.from_checked(model_robot, kd=values["kd"], lam=values["lam"],
                                adapt=values["adapt"], gamma=g, payload_max=values["payload_max"],
                                coulomb_velocity=values["coulomb_velocity"],
                                force_limit=values["force_limit"])

    def pack(self):
        T = PARAMETRISATIONS["exact"].full_matrix()
        return PARAMS.pack(self.model.robot.packed, T, self.kd, self.lam, self.gamma, self.lower,
                           self.upper, self.force_limit, self.coulomb_velocity)

    def initial_state(self):
        return np.r_[self.theta0, 0.0, 0.0]

    @property
    def estimates(self) -> dict:
        """The current estimates by name (kg, N s/m, N)."""
        return dict(zip(NAMES, self.state[:9].tolist()))

    def __repr__(self):
        return (f"AdaptiveComputedTorque(adapt={self.adapt!r}, kd={gain_text(self.kd)}, "
                f"lam={gain_text(self.lam)}, gamma={self.gamma.tolist()})")
