"""Sliding-mode control with a boundary layer, joint space (Slotine and Li,
*Applied Nonlinear Control*, 1991, ch. 7).

    s = e' + Lambda e,                       e = q_d - q   (per joint, m/s)
    f = M(q) [qdd_d + Lambda e' + k sat(s / phi)] + c(q, qd) + G(q)

with the controller's own model (M, c, G) and sat(x) = clip(x, -1, 1).
On the true plant, s' = -k sat(s / phi) + d, where
d = (I - M_true^-1 M) a + M_true^-1 (c_true + G_true - c - G) is the model
error in joint accelerations (a the bracket above). If |d_i| <= D_i < k_i,
then outside the layer |s_i|' <= -(k_i - D_i): each s_i enters the boundary
layer |s_i| <= phi_i within

    t_r <= (|s_i(0)| - phi_i) / (k_i - D_i)

and never leaves it; there, |e_i| tends to at most phi_i / Lambda_i.
Inside the layer the law is linear, s' = -(k / phi) s, so the error system
is e'' + (Lambda + k/phi) e' + Lambda (k/phi) e = 0: given Kp, Kv (or
omega_n and zeta >= 1), Lambda and beta = k / phi are its two real roots
(Lambda the slower), and phi = k / beta. A zeta below 1 has no real roots:
no sliding surface gives it, and it is refused. Chattering is what the
boundary layer trades against accuracy: report the force's total variation.
"""

from __future__ import annotations

import numpy as np

from .. import _kernels as K
from .._util import Layout
from ..params import N_DYNAMICS
from ..dynamics import DynamicModel, make_model
from ..errors import ParameterError
from ..schema import Field, Schema, scalar_or_vec3
from . import _gains
from .base import FORCE_LIMIT, Controller, law

#: the packed parameters: the robot, the model's coefficients, Lambda, beta = k / phi, k,
#: the force limit
PARAMS = Layout(rp=N_DYNAMICS, coef=5, lam=3, beta=3, k=3, fmax=3)
_RP, _CO, _LA, _BE, _K, _FM, _N = PARAMS.bounds


@law
def smc_law(t, q, qd, qr, qdr, qddr, params, state, f):
    W = np.empty((K.N_WORK + 1, 3, 3))  # M, c, G in place (K.terms_into), then a
    st = K.terms_into(params[_RP:_CO], params[_CO:_LA], q, qd, W)
    M, c, G = W[2], W[4, 1], W[4, 2]
    if st != K.OK:
        for i in range(3):
            f[i] = np.nan
        return 0
    a = W[K.N_WORK, 0]
    for i in range(3):
        e = qr[i] - q[i]
        ed = qdr[i] - qd[i]
        lam = params[_LA + i]
        s = ed + lam * e
        k = params[_K + i]
        v = params[_BE + i] * s
        if v > k:
            v = k
        elif v < -k:
            v = -k
        a[i] = qddr[i] + lam * ed + v
    for i in range(3):
        f[i] = (M[i, 0] * a[0] + M[i, 1] * a[1] + M[i, 2] * a[2]) + c[i] + G[i]
    K.saturate_into(f, params[_FM:_N], f)
    return 0


def surface(kp, kv):
    """(Lambda, beta) (3,) each, the real roots of x^2 - Kv x + Kp (Lambda <= beta).

    Raises ParameterError when Kv^2 < 4 Kp (zeta < 1)."""
    kp = np.broadcast_to(np.asarray(kp, float), (3,))
    kv = np.broadcast_to(np.asarray(kv, float), (3,))
    disc = kv * kv - 4.0 * kp
    if (disc < -1e-12 * kv * kv).any():
        z = (kv / (2.0 * np.sqrt(kp))).round(4).tolist()
        reason = (f"must give a damping ratio Kv / (2 sqrt(Kp)) >= 1 for sliding mode, got "
                  f"zeta = {z}: inside the boundary layer the error system is "
                  f"(d/dt + Lambda)(d/dt + k/phi) e = 0, whose roots are real")
        raise ParameterError(f"kv {reason}", keys="kv", reason=reason)
    r = np.sqrt(np.maximum(disc, 0.0))
    return 0.5 * (kv - r), 0.5 * (kv + r)


class SlidingMode(_gains.ModelGainsConfig, Controller):
    """Sliding-mode control with a boundary layer (see the module docstring).

    Parameters
    ----------
    model : DynamicModel
    k : scalar or (3,), m/s^2
        Switching gain; must exceed the model error in joint accelerations.
    kp, kv : scalar or (3,), 1/s^2 and 1/s, with Kv^2 >= 4 Kp
    omega_n, zeta : scalar or (3,), rad/s and - (zeta >= 1), instead of kp, kv
    force_limit : None, float or (3,), N

    Attributes
    ----------
    lam : (3,) 1/s, the sliding surface s = e' + lam e
    phi : (3,) m/s, the boundary layer |s| <= phi
    """

    name = "sliding-mode"
    summary = "sliding mode with a boundary layer (Slotine-Li)"
    has_model = True
    law = smc_law
    schema = Schema(**_gains.model_fields(), **_gains.fields(matrix=False),
                    k=Field(scalar_or_vec3(positive=True), 30.0, "m/s^2",
                            "switching gain, above the model error in joint accelerations"),
                    force_limit=FORCE_LIMIT)

    def __init__(self, model: DynamicModel, k=30.0, kp=None, kv=None, force_limit=None, *,
                 omega_n=None, zeta=None):
        if not isinstance(model, DynamicModel):
            raise ParameterError(f"model must be a DynamicModel, got {type(model).__name__}",
                                 keys="model")
        self.model = model
        omega_n, zeta = self._check("omega_n", omega_n), self._check("zeta", zeta)
        kp, kv = _gains.to_kp_kv(kp, kv, omega_n, zeta)
        kp, kv, k = (self._check(n, v) for n, v in (("kp", kp), ("kv", kv), ("k", k)))
        self.lam, self.beta = surface(kp, kv)
        self.k = np.broadcast_to(np.asarray(k, float), (3,)).copy()
        self.phi = self.k / self.beta
        self.force_limit = self._force_limit(force_limit)

    @classmethod
    def from_config(cls, values, robot, model_robot):
        model = make_model(values["model"], model_robot, values.get("w", 0.5))
        return cls.from_checked(model, values["k"], values.get("kp"), values.get("kv"),
                                values["force_limit"], omega_n=values.get("omega_n"),
                                zeta=values.get("zeta"))

    @classmethod
    def example(cls, robot):
        from ..dynamics import MassSplitModel
        return cls(MassSplitModel(robot), 30.0, omega_n=40.0, zeta=1.25)

    def pack(self):
        return PARAMS.pack(self.model.robot.packed, self.model.coef, self.lam, self.beta, self.k,
                           self.force_limit)

    def __repr__(self):
        return (f"SlidingMode({self.model!r}, k={self.k.tolist()}, lam={self.lam.tolist()}, "
                f"phi={self.phi.tolist()}, force_limit={self.force_limit.tolist()})")
