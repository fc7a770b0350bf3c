"""ESO-PD+: computed-torque PD+ with an extended state observer's
disturbance estimate (the paper's [21], there for a revolute delta robot).

    a = qdd_d + Kv e' + Kp e - z3                          (m/s^2)
    f = M(q) a + c(q, qd) + G(q)

with M, c, G of the controller's own model at the measured state (the
paper's eq. (8)) and z3 (3,) the estimate, by a per-joint ESO
(:mod:`lindelta.controllers._eso`, poles at -omega_o), of what the model
misses: the true joint acceleration minus the one the model predicts for
the force applied (qdd = a_applied + delta). With delta estimated, the
closed loop is e'' + Kv e' + Kp e = delta - z3 -> 0: the paper's error
dynamics kept despite model error. With a perfect model delta = 0, z3 stays
near 0 and the law is CTC: the same limit. omega_o below the loop's natural
frequency sqrt(Kp) is refused.
"""

from __future__ import annotations

import numpy as np

from .. import _kernels as K
from .._util import Layout
from ..params import N_DYNAMICS
from ..dynamics import DynamicModel, make_model
from ..errors import ParameterError
from ..schema import Field, Schema, real
from . import _eso, _gains
from .base import FORCE_LIMIT, Controller, gain_text, law

#: the packed parameters: the robot, the model's coefficients, Kp, Kv, the force limit,
#: the observer bandwidth
PARAMS = Layout(rp=N_DYNAMICS, coef=5, kp=9, kv=9, fmax=3, omega_o=1)
_RP, _CO, _KP, _KV, _FM, _WO, _N = PARAMS.bounds


@law
def esopd_law(t, q, qd, qr, qdr, qddr, params, state, f):
    st = _eso.eso_tick(t, q, qd, state, params[_WO])
    if st != 0:
        return st
    # K.terms_into's scratch (M, c, G in place), then e, e', a; the unsaturated
    # force and M^-1 (for a clipped force)
    W = np.empty((K.N_WORK + 3, 3, 3))
    e, ed, a = W[K.N_WORK, 0], W[K.N_WORK, 1], W[K.N_WORK, 2]
    out, b, Mi = W[K.N_WORK + 1, 0], W[K.N_WORK + 1, 1], W[K.N_WORK + 2]
    s2 = K.terms_into(params[_RP:_CO], params[_CO:_KP], q, qd, W)
    M, c, G = W[2], W[4, 1], W[4, 2]
    if s2 != K.OK:
        for i in range(3):
            f[i] = np.nan
        return 0
    Kp = params[_KP:_KV].reshape((3, 3))
    Kv = params[_KV:_FM].reshape((3, 3))
    for i in range(3):
        e[i] = qr[i] - q[i]
        ed[i] = qdr[i] - qd[i]
    for i in range(3):
        a[i] = ((qddr[i] + (Kv[i, 0] * ed[0] + Kv[i, 1] * ed[1] + Kv[i, 2] * ed[2]))
                + (Kp[i, 0] * e[0] + Kp[i, 1] * e[1] + Kp[i, 2] * e[2]))
    for i in range(3):
        a[i] -= state[6 + i]
    for i in range(3):
        out[i] = (M[i, 0] * a[0] + M[i, 1] * a[1] + M[i, 2] * a[2]) + c[i] + G[i]
    K.saturate_into(out, params[_FM:_WO], f)
    clipped = False
    for i in range(3):
        if f[i] != out[i]:
            clipped = True
    if clipped:  # the acceleration the model predicts for the force applied
        for i in range(3):
            b[i] = f[i] - c[i] - G[i]
        K.inv3_into(M, Mi)
        K.matvec3_into(Mi, b, a)
    for i in range(3):
        state[9 + i] = a[i]
    return 0


class ESOPDPlus(_gains.ModelGainsConfig, Controller):
    """ESO-PD+ (see the module docstring).

    Parameters
    ----------
    model : DynamicModel
    kp, kv : scalar, (3,) or (3, 3), 1/s^2 and 1/s (or omega_n, zeta)
    omega_o : float, rad/s, >= sqrt(max eigenvalue of Kp)
    force_limit : None, float or (3,), N
    """

    name = "eso-pd"
    summary = "ESO-PD+: computed-torque PD+ with an extended state observer (the paper's [21])"
    has_model = True
    law = esopd_law
    state_size = _eso.STATE_SIZE
    schema = Schema(**_gains.model_fields(), **_gains.fields(),
                    omega_o=Field(real(positive=True), 200.0, "rad/s",
                                  "observer bandwidth (>= sqrt(Kp))"),
                    force_limit=FORCE_LIMIT)

    def __init__(self, model: DynamicModel, kp=None, kv=None, omega_o=200.0, force_limit=None,
                 *, omega_n=None, zeta=None):
        if not isinstance(model, DynamicModel):
            raise ParameterError(f"model must be a DynamicModel, got {type(model).__name__}",
                                 keys="model")
        self.model = model
        omega_n, zeta = self._check("omega_n", omega_n), self._check("zeta", zeta)
        kp, kv = _gains.to_kp_kv(kp, kv, omega_n, zeta)
        self.kp = self._gain("kp", kp)
        self.kv = self._gain("kv", kv)
        wn = float(np.sqrt(np.linalg.eigvalsh(self.kp).max()))
        self.omega_o = _eso.check_bandwidths(self._check("omega_o", omega_o), wn,
                                             "omega_n = sqrt(Kp)")
        self.force_limit = self._force_limit(force_limit)

    @classmethod
    def from_config(cls, values, robot, model_robot):
        model = make_model(values["model"], model_robot, values.get("w", 0.5))
        return cls.from_checked(model, values.get("kp"), values.get("kv"), values["omega_o"],
                                values["force_limit"], omega_n=values.get("omega_n"),
                                zeta=values.get("zeta"))

    @classmethod
    def example(cls, robot):
        from ..dynamics import MassSplitModel
        return cls(MassSplitModel(robot), 1500.0, 200.0, 200.0)

    def pack(self):
        return PARAMS.pack(self.model.robot.packed, self.model.coef, self.kp, self.kv,
                           self.force_limit, self.omega_o)

    def __repr__(self):
        return (f"ESOPDPlus({self.model!r}, kp={gain_text(self.kp)}, kv={gain_text(self.kv)}, "
                f"omega_o={self.omega_o}, force_limit={self.force_limit.tolist()})")
