"""Linear active disturbance rejection control (LADRC), one loop per joint
(Han 2009; bandwidth tuning by Gao 2003).

Each slider is taken as qdd_i = u_i + x3_i: u_i = f_i / m_i the commanded
acceleration (m_i a nominal mass, the diagonal of the model's mass matrix at
the workspace's centre unless given) and x3_i everything else (coupling,
gravity, friction, payload, disturbance forces). An extended state observer
(:mod:`lindelta.controllers._eso`, poles at -omega_o) estimates z1 ~ q_i,
z2 ~ qd_i, z3 ~ x3_i from the slider positions alone, and

    f_i = m_i [qdd_d,i + Kp (q_d,i - z1) + Kd (qd_d,i - z2) - z3],
    Kp = omega_c^2,  Kd = 2 zeta omega_c.

At a set point under a constant disturbance the observer's fixed point has
z1 = q, z2 = 0 and z3 = -f / m, so Kp (q_d - q) = 0: zero steady-state error
without an integral. omega_o below omega_c is refused (the observer must be
faster than the loop).
"""

from __future__ import annotations

import numpy as np

from .. import _kernels as K
from .._util import Layout
from ..dynamics import DynamicModel, make_model
from ..errors import ParameterError
from ..schema import Field, Schema, optional, real, scalar_or_vec3
from . import _eso, _gains
from .base import FORCE_LIMIT, Controller, law

#: the packed parameters: the masses, Kp, Kd, the force limit, the observer bandwidth
PARAMS = Layout(m=3, kp=3, kd=3, fmax=3, omega_o=1)
_M, _KP, _KD, _FM, _WO, _N = PARAMS.bounds


@law
def adrc_law(t, q, qd, qr, qdr, qddr, params, state, f):
    st = _eso.eso_tick(t, q, qd, state, params[_WO])
    if st != 0:
        return st
    for i in range(3):
        u0 = (qddr[i] + params[_KP + i] * (qr[i] - state[i])
              + params[_KD + i] * (qdr[i] - state[3 + i]))
        f[i] = params[_M + i] * (u0 - state[6 + i])
    K.saturate_into(f, params[_FM:_WO], f)
    for i in range(3):
        state[9 + i] = f[i] / params[_M + i]
    return 0


class ADRC(Controller):
    """Linear ADRC per joint (see the module docstring).

    Parameters
    ----------
    omega_c : scalar or (3,), rad/s
        Controller bandwidth: Kp = omega_c^2, Kd = 2 zeta omega_c.
    omega_o : float, rad/s, >= max(omega_c)
        Observer bandwidth (all observer poles at -omega_o).
    zeta : scalar or (3,), damping ratio of the loop (default 1)
    model : DynamicModel, optional
        Gives the nominal masses when ``mass`` is not given.
    mass : None, scalar or (3,), kg
    force_limit : None, float or (3,), N
    """

    name = "adrc"
    summary = "linear ADRC: an extended state observer per joint + PD (Han, Gao)"
    has_model = True
    law = adrc_law
    state_size = _eso.STATE_SIZE
    schema = Schema(
        omega_c=Field(scalar_or_vec3(positive=True), 30.0, "rad/s",
                      "controller bandwidth: Kp = omega_c^2, Kd = 2 zeta omega_c"),
        omega_o=Field(real(positive=True), 150.0, "rad/s",
                      "observer bandwidth (>= omega_c)"),
        zeta=Field(scalar_or_vec3(), 1.0, "", "damping ratio of the loop (>= 0)"),
        mass=Field(optional(scalar_or_vec3(positive=True)), None, "kg",
                   "nominal slider mass m_i (omit: the model's M at the workspace's centre)"),
        **_gains.model_fields(), force_limit=FORCE_LIMIT)

    def __init__(self, omega_c=30.0, omega_o=150.0, zeta=1.0, model: DynamicModel | None = None,
                 mass=None, force_limit=None):
        wc = np.broadcast_to(np.asarray(self._check("omega_c", omega_c), float), (3,)).copy()
        z = np.broadcast_to(np.asarray(self._check("zeta", zeta), float), (3,)).copy()
        _gains.check_pair({"omega_n": 1.0, "zeta": zeta})
        if not (z > 0).all():
            reason = f"must be > 0, got {zeta!r}: zeta = 0 leaves the loop undamped"
            raise ParameterError(f"zeta {reason}", keys="zeta", reason=reason)
        self.omega_o = _eso.check_bandwidths(self._check("omega_o", omega_o), float(wc.max()),
                                             "omega_c")
        if mass is None:
            if model is None:
                raise ParameterError("give mass or a model (the nominal masses)", keys="mass")
            mass = _eso.nominal_masses(model).tolist()
        self.mass = np.broadcast_to(np.asarray(self._check("mass", mass), float), (3,)).copy()
        self.model = model
        self.omega_c, self.zeta = wc, z
        self.kp, self.kd = wc ** 2, 2.0 * z * wc
        self.force_limit = self._force_limit(force_limit)

    @classmethod
    def check_config(cls, values, given):
        return _gains.check_model(values, given)

    @classmethod
    def from_config(cls, values, robot, model_robot):
        model = make_model(values["model"], model_robot, values.get("w", 0.5))
        return cls.from_checked(values["omega_c"], values["omega_o"], values["zeta"], model,
                                values["mass"], values["force_limit"])

    @classmethod
    def example(cls, robot):
        from ..dynamics import MassSplitModel
        return cls(30.0, 150.0, 1.0, MassSplitModel(robot))

    def pack(self):
        return PARAMS.pack(self.mass, self.kp, self.kd, self.force_limit, self.omega_o)

    def __repr__(self):
        return (f"ADRC(omega_c={self.omega_c.tolist()}, omega_o={self.omega_o}, "
                f"zeta={self.zeta.tolist()}, mass={self.mass.tolist()}, "
                f"force_limit={self.force_limit.tolist()})")
