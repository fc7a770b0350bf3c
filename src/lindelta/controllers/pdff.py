"""PD plus computed feedforward (augmented PD on the reference), joint space.

    f = M(q_d) qdd_d + c(q_d, qd_d) + G(q_d) + Kp e + Kv e',   e = q_d - q

The model's inverse dynamics is evaluated on the reference only, so it can
be computed ahead of time (dynamic feedforward control, the paper's [17];
the LIRMM baseline for parallel robots). On a plant equal to its model,
started on the reference, the feedforward alone keeps e = 0; the PD only
corrects what the feedforward misses (model error, disturbances, the hold
of a digital controller).

A digital controller holds f over each period T, while the inverse
dynamics it should apply changes along the reference: feedforward sampled at
t_k misses the mean force of the hold by f_d' T / 2, an O(T) tracking error
(3e-7 m on the paper's helix at 1 kHz). With ``hold_compensation`` (the
default) the feedforward is evaluated on the reference at the middle of the
hold, t_k + T/2 (extrapolated with qd_d, qdd_d and the jerk from the last
two qdd_d), which leaves O(T^2). Gains are forces (N/m, N s/m); (omega_n, zeta)
map to them through the model's mass matrix at the workspace's centre.
"""

from __future__ import annotations

import numpy as np

from .. import _kernels as K
from .._util import Layout
from ..params import N_DYNAMICS
from ..dynamics import DynamicModel, make_model
from ..errors import ParameterError
from ..schema import Field, Schema, boolean
from . import _gains
from .base import FORCE_LIMIT, Controller, gain_text, law

#: the packed parameters: the robot, the model's coefficients, Kp, Kv, the force limit,
#: the hold compensation (0 or 1)
PARAMS = Layout(rp=N_DYNAMICS, coef=5, kp=9, kv=9, fmax=3, advance=1)
# state: qdd_d at the previous call (3) | t_prev | started
_RP, _CO, _KP, _KV, _FM, _AD, _N = PARAMS.bounds


@law
def pdff_law(t, q, qd, qr, qdr, qddr, params, state, f):
    # K.terms_into's scratch, then the reference at the middle of the coming
    # hold (qa, qda, qdda) and the jerk from the last two qdd_d
    W = np.empty((K.N_WORK + 2, 3, 3))
    qa, qda, qdda = W[K.N_WORK, 0], W[K.N_WORK, 1], W[K.N_WORK, 2]
    jerk = W[K.N_WORK + 1, 0]
    h = 0.0  # half the time since the previous call, T/2
    for i in range(3):
        jerk[i] = 0.0
    if state[4] > 0.0 and params[_AD] > 0.0:
        T = t - state[3]
        if T > 0.0:
            h = 0.5 * T
            for i in range(3):
                jerk[i] = (qddr[i] - state[i]) / T
    for i in range(3):
        state[i] = qddr[i]
    state[3] = t
    state[4] = 1.0
    h2, h3 = 0.5 * h * h, h * h * h / 6.0
    for i in range(3):
        qa[i] = qr[i] + h * qdr[i] + h2 * qddr[i] + h3 * jerk[i]
        qda[i] = qdr[i] + h * qddr[i] + h2 * jerk[i]
        qdda[i] = qddr[i] + h * jerk[i]
    st = K.terms_into(params[_RP:_CO], params[_CO:_KP], qa, qda, W)  # M, c, G in place
    if st != K.OK:
        for i in range(3):
            f[i] = np.nan
        return 0
    M, c, G = W[2], W[4, 1], W[4, 2]
    Kp = params[_KP:_KV].reshape((3, 3))
    Kv = params[_KV:_FM].reshape((3, 3))
    e, ed = W[K.N_WORK + 1, 1], W[K.N_WORK + 1, 2]
    for i in range(3):
        e[i] = qr[i] - q[i]
        ed[i] = qdr[i] - qd[i]
    for i in range(3):
        f[i] = ((M[i, 0] * qdda[0] + M[i, 1] * qdda[1] + M[i, 2] * qdda[2]) + c[i] + G[i]
                + (Kp[i, 0] * e[0] + Kp[i, 1] * e[1] + Kp[i, 2] * e[2])
                + (Kv[i, 0] * ed[0] + Kv[i, 1] * ed[1] + Kv[i, 2] * ed[2]))
    K.saturate_into(f, params[_FM:_AD], f)
    return 0


class PDFeedforward(_gains.ModelGainsConfig, Controller):
    """PD + computed feedforward on the reference (see the module docstring).

    Parameters
    ----------
    model : DynamicModel
    kp, kv : scalar, (3,) or (3, 3), N/m and N s/m, positive definite
    omega_n, zeta : scalar or (3,), rad/s and -, instead of kp, kv
    force_limit : None, float or (3,), N
    hold_compensation : bool
        Feedforward at the middle of the hold (module docstring).
    """

    name = "pd-feedforward"
    summary = "PD + inverse-dynamics feedforward on the reference (augmented PD)"
    has_model = True
    law = pdff_law
    state_size = 5
    schema = Schema(**_gains.model_fields(),
                    **_gains.fields("N/m", "N s/m"), force_limit=FORCE_LIMIT,
                    hold_compensation=Field(boolean(), True, "",
                                            "evaluate the feedforward at the middle of the "
                                            "hold, t + T/2 (O(T^2) instead of O(T))"))

    def __init__(self, model: DynamicModel, kp=None, kv=None, force_limit=None, *,
                 omega_n=None, zeta=None, hold_compensation=True):
        if not isinstance(model, DynamicModel):
            raise ParameterError(f"model must be a DynamicModel, got {type(model).__name__}",
                                 keys="model")
        self.model = model
        omega_n, zeta = self._check("omega_n", omega_n), self._check("zeta", zeta)
        kp, kv = _gains.force_gains(model, kp, kv, omega_n, zeta)
        self.kp = self._gain("kp", kp)
        self.kv = self._gain("kv", kv)
        self.force_limit = self._force_limit(force_limit)
        self.hold_compensation = self._check("hold_compensation", hold_compensation)

    @classmethod
    def from_config(cls, values, robot, model_robot):
        model = make_model(values["model"], model_robot, values.get("w", 0.5))
        return cls.from_checked(model, values.get("kp"), values.get("kv"), values["force_limit"],
                                omega_n=values.get("omega_n"), zeta=values.get("zeta"),
                                hold_compensation=values.get("hold_compensation", True))

    @classmethod
    def example(cls, robot):
        from ..dynamics import RigidRodModel
        return cls(RigidRodModel(robot), omega_n=30.0, zeta=1.0)

    def pack(self):
        return PARAMS.pack(self.model.robot.packed, self.model.coef, self.kp, self.kv,
                           self.force_limit, 1.0 if self.hold_compensation else 0.0)

    def __repr__(self):
        return (f"PDFeedforward({self.model!r}, kp={gain_text(self.kp)}, "
                f"kv={gain_text(self.kv)}, force_limit={self.force_limit.tolist()})")
