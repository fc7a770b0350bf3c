"""PD plus gravity compensation, in joint space (Takegaki and Arimoto 1981).

    f = Kp e + Kv e' + G(q),   e = q_d - q,  e' = qd_d - qd

with G of the controller's own model at the measured q. For a set point
(qd_d = 0) on a plant whose gravity is G, V = e' M e' / 2 + e Kp e / 2 is a
Lyapunov function and, by LaSalle, e -> 0 for every positive definite Kp, Kv:
zero steady-state error under gravity at any reachable set point, without
an integral. Gains are forces (N/m, N s/m); (omega_n, zeta) map to them
through the model's mass matrix at the workspace's centre
(:func:`lindelta.controllers._gains.force_gains`).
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
def pdg_law(t, q, qd, qr, qdr, qddr, params, state, f):
    # K.terms_into's scratch (M, c, G in place), then e, e' and a zero velocity
    W = np.empty((K.N_WORK + 1, 3, 3))
    e, ed, zero = W[K.N_WORK, 0], W[K.N_WORK, 1], W[K.N_WORK, 2]
    for i in range(3):
        zero[i] = 0.0
    st = K.terms_into(params[_RP:_CO], params[_CO:_KP], q, zero, W)
    G = W[4, 2]
    if st != K.OK:
        for i in range(3):
            f[i] = np.nan
        return 0
    Kp = params[_KP:_KV].reshape((3, 3))
    Kv = params[_KV:_FM].reshape((3, 3))
    for i in range(3):
        e[i] = qr[i] - q[i]
        ed[i] = qdr[i] - qd[i]
    for i in range(3):
        f[i] = ((Kp[i, 0] * e[0] + Kp[i, 1] * e[1] + Kp[i, 2] * e[2])
                + (Kv[i, 0] * ed[0] + Kv[i, 1] * ed[1] + Kv[i, 2] * ed[2])) + G[i]
    K.saturate_into(f, params[_FM:_N], f)
    return 0


class PDGravity(_gains.ModelGainsConfig, Controller):
    """PD + gravity compensation (see the module docstring).

    Parameters
    ----------
    model : DynamicModel
        Gives G(q).
    kp, kv : scalar, (3,) or (3, 3), N/m and N s/m, positive definite
    omega_n, zeta : scalar or (3,), rad/s and -, instead of kp, kv
    force_limit : None, float or (3,), N
    """

    name = "pd-gravity"
    summary = "PD + gravity compensation (Takegaki-Arimoto)"
    has_model = True
    law = pdg_law
    schema = Schema(**_gains.model_fields(),
                    **_gains.fields("N/m", "N s/m"), force_limit=FORCE_LIMIT)

    def __init__(self, model: DynamicModel, kp=None, kv=None, force_limit=None, *,
                 omega_n=None, zeta=None):
        if not isinstance(model, DynamicModel):
            raise ParameterError(f"model must be a DynamicModel, got {type(model).__name__}",
                                 keys="model")
        self.model = model
        omega_n, zeta = self._check("omega_n", omega_n), self._check("zeta", zeta)
        kp, kv = _gains.force_gains(model, kp, kv, omega_n, zeta)
        self.kp = self._gain("kp", kp)
        self.kv = self._gain("kv", kv)
        self.force_limit = self._force_limit(force_limit)

    @classmethod
    def example(cls, robot):
        from ..dynamics import RigidRodModel
        return cls(RigidRodModel(robot), omega_n=30.0, zeta=1.0)

    def pack(self):
        return PARAMS.pack(self.model.robot.packed, self.model.coef, self.kp, self.kv,
                           self.force_limit)

    def __repr__(self):
        return (f"PDGravity({self.model!r}, kp={gain_text(self.kp)}, kv={gain_text(self.kv)}, "
                f"force_limit={self.force_limit.tolist()})")
