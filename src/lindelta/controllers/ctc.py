"""Computed-torque control, the paper's eq. (8), in joint space.

    f = M(q) [qdd_d + Kv (qd_d - qd) + Kp (q_d - q)] + c(q, qd) + G(q)

with M, c, G of the controller's own model at the measured state (p by
forward kinematics of q, pd = J^-1 qd). On a plant equal to its model the
joint error obeys e'' + Kv e' + Kp e = 0. The gains may be given as a
natural frequency and damping ratio instead: Kp = omega_n^2, Kv = 2 zeta
omega_n (:mod:`lindelta.controllers._gains`).
"""

from __future__ import annotations

import numpy as np

from .. import _kernels as K
from .._util import Layout
from ..dynamics import DynamicModel
from ..params import N_DYNAMICS
from ..errors import ParameterError
from ..schema import Schema
from . import _gains
from .base import FORCE_LIMIT, Controller, gain_text, law

#: the packed parameters: the robot, the model's coefficients, Kp, Kv, the force limit
PARAMS = Layout(rp=N_DYNAMICS, coef=5, kp=9, kv=9, fmax=3)
_RP, _CO, _KP, _KV, _FM, _N = PARAMS.bounds


@law
def ctc_law(t, q, qd, qr, qdr, qddr, params, state, f):
    rp = params[_RP:_CO]
    coef = params[_CO:_KP]
    Kp = params[_KP:_KV].reshape((3, 3))
    Kv = params[_KV:_FM].reshape((3, 3))
    K.ctc_command_into(rp, coef, Kp, Kv, params[_FM:_N], q, qd, qr, qdr, qddr, f,
                       np.empty((K.N_WORK, 3, 3)))
    return 0


class ComputedTorque(_gains.ModelGainsConfig, Controller):
    """Computed-torque control, eq. (8), with M, c, G of ``model`` at the
    measured state.

    Parameters
    ----------
    model : DynamicModel
        The controller's own model (model mismatch with the plant is the
        user's choice).
    kp, kv : scalar, (3,) or (3, 3)
        Proportional (1/s^2) and derivative (1/s) gains.
    omega_n, zeta : scalar or (3,), rad/s and -
        Instead of kp, kv: Kp = omega_n^2, Kv = 2 zeta omega_n.
    force_limit : None, float or (3,), N
        Command saturation (the output is clipped to +-limit).
    """

    name = "ctc"
    summary = "computed torque in joint space, the paper's eq. (8)"
    has_model = True
    law = ctc_law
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
        """The paper's gains (Kp = 1500, Kv = 200) on a mass-split model of ``robot``."""
        from ..dynamics import MassSplitModel
        return cls(MassSplitModel(robot), 1500.0, 200.0)

    def pack(self):
        return PARAMS.pack(self.model.robot.packed, self.model.coef, self.kp, self.kv,
                           self.force_limit)

    def __repr__(self):
        return (f"ComputedTorque({self.model!r}, kp={gain_text(self.kp)}, "
                f"kv={gain_text(self.kv)}, force_limit={self.force_limit.tolist()})")
