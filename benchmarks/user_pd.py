"""A user's own controller, defined outside lindelta (for the benchmark of a
user-defined compiled law against a built-in one)."""

import numpy as np

import lindelta as ld
from lindelta.schema import REQUIRED, Field, Schema, real


@ld.law
def user_pid_law(t, q, qd, qr, qdr, qddr, params, state, f):
    # the built-in PID's arithmetic without its anti-windup: f = Kp e + Ki int e + Kd e'
    kp, ki, kd = params[0], params[1], params[2]
    dt = t - state[3] if state[4] > 0.0 else 0.0
    for i in range(3):
        e = qr[i] - q[i]
        state[i] += e * dt
        f[i] = kp * e + ki * state[i] + kd * (qdr[i] - qd[i])
    state[3] = t
    state[4] = 1.0
    return 0


class UserPID(ld.Controller):
    name = "bench-user-pid"
    law = user_pid_law
    state_size = 5
    schema = Schema(kp=Field(real(positive=True), REQUIRED, "N/m", ""),
                    ki=Field(real(nonneg=True), REQUIRED, "N/(m s)", ""),
                    kd=Field(real(nonneg=True), REQUIRED, "N s/m", ""))

    def __init__(self, kp, ki, kd):
        self.kp, self.ki, self.kd = float(kp), float(ki), float(kd)

    def pack(self):
        return np.array([self.kp, self.ki, self.kd])
