"""Joint-space PID without gravity compensation, the paper's baseline.

    f = Kp e + Ki int(e) dt + Kd e',   e = q_d - q,  e' = qd_d - qd

The integral advances by the time since the previous call (backward Euler).
With a force limit the output is clipped and the integral is not advanced in
a saturated component that the error drives further (conditional
integration anti-windup). The anti-windup knows only this limit: an actuator
limit given to :func:`lindelta.simulate` (``force_limit``) is hardware the
controller does not know about, and a PID without its own limit winds up
against it, as a real one would.
"""

from __future__ import annotations

import numpy as np

from .. import _kernels as K
from .._util import Layout
from ..schema import REQUIRED, Field, Schema, gain
from .base import FORCE_LIMIT, Controller, gain_text, law

#: the packed parameters: Kp, Ki, Kd, the force limit
PARAMS = Layout(kp=9, ki=9, kd=9, fmax=3)
_KP, _KI, _KD, _FM, _N = PARAMS.bounds
# state: integral (3) | t_prev | started


@law
def pid_law(t, q, qd, qr, qdr, qddr, params, state, f):
    Kp = params[_KP:_KI].reshape((3, 3))
    Ki = params[_KI:_KD].reshape((3, 3))
    Kd = params[_KD:_FM].reshape((3, 3))
    dt = t - state[3] if state[4] > 0.0 else 0.0
    S = np.empty((3, 3))  # e, e' and the new integral
    K.pid_command_into(Kp, Ki, Kd, params[_FM:_N], q, qd, qr, qdr, state[0:3], dt, f, S)
    for i in range(3):
        state[i] = S[2, i]
    state[3] = t
    state[4] = 1.0
    return 0


class PID(Controller):
    """Joint-space PID (see the module docstring).

    Parameters
    ----------
    kp : scalar, (3,) or (3, 3), N/m, positive definite
    ki : scalar, (3,) or (3, 3), N/(m s), positive semi-definite
    kd : scalar, (3,) or (3, 3), N s/m, positive semi-definite
    force_limit : None, float or (3,), N
    """

    name = "pid"
    summary = "joint-space PID without gravity compensation (the paper's baseline)"
    law = pid_law
    state_size = 5
    schema = Schema(
        kp=Field(gain(), REQUIRED, "N/m", "proportional gain"),
        ki=Field(gain(allow_zero=True), REQUIRED, "N/(m s)", "integral gain"),
        kd=Field(gain(allow_zero=True), REQUIRED, "N s/m", "derivative gain"),
        force_limit=FORCE_LIMIT,
    )

    def __init__(self, kp, ki, kd, force_limit=None):
        self.kp = self._gain("kp", kp)
        self.ki = self._gain("ki", ki)
        self.kd = self._gain("kd", kd)
        self.force_limit = self._force_limit(force_limit)
        self.reset()

    @classmethod
    def example(cls, robot):
        """The paper's gains (Kp = 2500, Ki = 200, Kd = 350)."""
        return cls(2500.0, 200.0, 350.0)

    def pack(self):
        return PARAMS.pack(self.kp, self.ki, self.kd, self.force_limit)

    @property
    def integral(self) -> np.ndarray:
        """The integral of the joint error, (3,) m s (a view of the state)."""
        return self.state[0:3]

    @integral.setter
    def integral(self, value):
        self.state[0:3] = value

    def __repr__(self):
        return (f"PID(kp={gain_text(self.kp)}, ki={gain_text(self.ki)}, "
                f"kd={gain_text(self.kd)}, force_limit={self.force_limit.tolist()})")
