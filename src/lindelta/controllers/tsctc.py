"""Computed torque in task space (Paccot, Andreff and Martinet, IJRR 2009).

The platform's error is regulated directly, with task-space gains:

    a_p = pdd_d + Kv (pd_d - pd) + Kp (p_d - p)              (m/s^2)
    qdd_c = J a_p + h(p, q, pd, qd)                          (qdd = J pdd + h)
    f = M(q) qdd_c + c(q, qd) + G(q)

with p = FK(q) and pd = J^-1 qd from the measured joints, and the
reference (p_d, pd_d, pdd_d) recovered from the joint reference the loop
hands the law (p_d = FK(q_d), pd_d = J_d^-1 qd_d, pdd_d = J_d^-1 (qdd_d -
h_d)). On a plant equal to its model, pdd = a_p, so the task error
e_p = p_d - p obeys e_p'' + Kv e_p' + Kp e_p = 0: the gains shape the
platform's error in X, Y, Z, not the sliders'. Gains: Kp 1/s^2, Kv 1/s, or
(omega_n, zeta).
"""

from __future__ import annotations

import numpy as np

from .. import _kernels as K
from .._util import Layout
from ..params import N_DYNAMICS
from ..dynamics import DynamicModel
from ..errors import ParameterError
from ..schema import Schema
from . import _gains
from .base import FORCE_LIMIT, Controller, gain_text, law

#: the packed parameters: the robot, the model's coefficients, Kp, Kv, the force limit
PARAMS = Layout(rp=N_DYNAMICS, coef=5, kp=9, kv=9, fmax=3)
_RP, _CO, _KP, _KV, _FM, _N = PARAMS.bounds


@law
def tsctc_law(t, q, qd, qr, qdr, qddr, params, state, f):
    rp = params[_RP:_CO]
    # K.terms_into's scratch (p, J, M, c, G, pd at the measured state), then
    # J and J^-1 at the reference, and rows for the vectors below
    W = np.empty((K.N_WORK + 4, 3, 3))
    Jr, Jri = W[K.N_WORK], W[K.N_WORK + 1]
    pr, pdr, pddr = W[K.N_WORK + 2, 0], W[K.N_WORK + 2, 1], W[K.N_WORK + 2, 2]
    u, v, w = W[K.N_WORK + 3, 0], W[K.N_WORK + 3, 1], W[K.N_WORK + 3, 2]
    st = K.terms_into(rp, params[_CO:_KP], q, qd, W)
    st2 = K.fk_into(rp, qr, pr)
    if st == K.NO_SOLUTION or st2 != K.OK:
        for i in range(3):
            f[i] = np.nan
        return 0
    p, J, M, c, G, pd = W[4, 0], W[0], W[2], W[4, 1], W[4, 2], W[5, 0]
    str_ = K.jac_into(rp, pr, qr, Jr)
    det = K.inv3_into(Jr, Jri)
    if st != K.OK or str_ != K.OK or not np.isfinite(det):
        for i in range(3):
            f[i] = np.nan
        return 0
    # the task-space reference: pd_d = J_d^-1 qd_d, pdd_d = J_d^-1 (qdd_d - h_d)
    K.matvec3_into(Jri, qdr, pdr)
    K.bias_into(pr, qr, pdr, qdr, u)
    for i in range(3):
        u[i] = qddr[i] - u[i]
    K.matvec3_into(Jri, u, pddr)
    Kp = params[_KP:_KV].reshape((3, 3))
    Kv = params[_KV:_FM].reshape((3, 3))
    for i in range(3):          # u = pd_d - pd, v = p_d - p
        u[i] = pdr[i] - pd[i]
        v[i] = pr[i] - p[i]
    for i in range(3):          # w = a_p
        w[i] = (pddr[i] + (Kv[i, 0] * u[0] + Kv[i, 1] * u[1] + Kv[i, 2] * u[2])
                + (Kp[i, 0] * v[0] + Kp[i, 1] * v[1] + Kp[i, 2] * v[2]))
    K.bias_into(p, q, pd, qd, u)
    for i in range(3):          # v = qdd_c = J a_p + h
        v[i] = (J[i, 0] * w[0] + J[i, 1] * w[1] + J[i, 2] * w[2]) + u[i]
    for i in range(3):
        f[i] = (M[i, 0] * v[0] + M[i, 1] * v[1] + M[i, 2] * v[2]) + c[i] + G[i]
    K.saturate_into(f, params[_FM:_N], f)
    return 0


class TaskSpaceCTC(_gains.ModelGainsConfig, Controller):
    """Computed torque in task space (see the module docstring).

    Parameters
    ----------
    model : DynamicModel
    kp, kv : scalar, (3,) or (3, 3), 1/s^2 and 1/s, task-space (X, Y, Z) gains
    omega_n, zeta : scalar or (3,), rad/s and -, instead of kp, kv
    force_limit : None, float or (3,), N
    """

    name = "task-ctc"
    summary = "computed torque in task space, task-space gains (Paccot et al. 2009)"
    has_model = True
    law = tsctc_law
    schema = Schema(**_gains.model_fields(), **_gains.fields(), force_limit=FORCE_LIMIT)

    def __init__(self, model: DynamicModel, kp=None, kv=None, force_limit=None, *,
                 omega_n=None, zeta=None):
        if not isinstance(model, DynamicModel):
            raise ParameterError(f"model must be a DynamicModel, got {type(model).__name__}",
                                 keys="model")
        self.model = model
        omega_n, zeta = self._check("omega_n", omega_n), self._check("zeta", zeta)
        kp, kv = _gains.to_kp_kv(kp, kv, omega_n, zeta)
        self.kp = self._gain("kp", kp)
        self.kv = self._gain("kv", kv)
        self.force_limit = self._force_limit(force_limit)

    @classmethod
    def example(cls, robot):
        from ..dynamics import MassSplitModel
        return cls(MassSplitModel(robot), 1500.0, 200.0)

    def pack(self):
        return PARAMS.pack(self.model.robot.packed, self.model.coef, self.kp, self.kv,
                           self.force_limit)

    def __repr__(self):
        return (f"TaskSpaceCTC({self.model!r}, kp={gain_text(self.kp)}, "
                f"kv={gain_text(self.kv)}, force_limit={self.force_limit.tolist()})")
