"""Plain-numpy implementations of the control laws: the baseline of the
control-update benchmark (issue 4 target 1).

These are written the way one would write them without a compiler:
vectorised numpy, ``np.linalg`` for the inverse, no per-element loops. They
are NOT used by lindelta itself; the benchmark asserts that they give the same
force as the compiled kernels, so this is also a second implementation of
eq. (8) checked on every benchmark run.
"""

from __future__ import annotations

import numpy as np


class NumpyCTC:
    """f = M(q)(qdd_d + Kv e' + Kp e) + c + G with the mass-split model, numpy."""

    def __init__(self, robot, w, kp, kv):
        th = np.radians(robot.tower_angles_deg)
        self.E = robot.R * np.stack([np.cos(th), np.sin(th)], axis=1)  # (3, 2) R e_i
        self.L = robot.L
        self.ms_bar = robot.m_s + 2 * (1 - w) * robot.m_l
        self.mp_bar = robot.m_p + robot.m_load + 6 * w * robot.m_l
        self.g = np.asarray(robot.gravity, dtype=float)
        self.kp = np.diag(np.broadcast_to(kp, 3)).astype(float)
        self.kv = np.diag(np.broadcast_to(kv, 3)).astype(float)

    def fk(self, q):
        S = np.column_stack([self.E, q])  # sphere centres
        ex = S[1] - S[0]
        d = np.linalg.norm(ex)
        ex = ex / d
        t = S[2] - S[0]
        i = ex @ t
        ey = t - i * ex
        j = np.linalg.norm(ey)
        ey = ey / j
        ez = np.cross(ex, ey)
        x = d / 2
        y = (i * i + j * j - 2 * i * x) / (2 * j)
        z = np.sqrt(self.L ** 2 - x * x - y * y)
        if ez[2] < 0:
            z = -z
        return S[0] + x * ex + y * ey + z * ez

    def __call__(self, t, q, qd, ref):
        p = self.fk(q)
        l = np.column_stack([p[:2] - self.E, p[2] - q])  # L l_i, rows
        J = l / l[:, 2:3]
        Ji = np.linalg.inv(J)
        pd = Ji @ qd
        v = pd[None, :] - np.outer(qd, [0.0, 0.0, 1.0])
        h = np.einsum("ij,ij->i", v, v) / l[:, 2]
        Mp = self.mp_bar * Ji.T @ Ji
        M = self.ms_bar * np.eye(3) + Mp
        c = -Mp @ h
        G = -self.ms_bar * self.g[2] * np.ones(3) - self.mp_bar * Ji.T @ self.g
        a = ref[2] + self.kv @ (ref[1] - qd) + self.kp @ (ref[0] - q)
        return M @ a + c + G


class NumpyPID:
    def __init__(self, kp, ki, kd):
        self.kp = np.diag(np.broadcast_to(kp, 3)).astype(float)
        self.ki = np.diag(np.broadcast_to(ki, 3)).astype(float)
        self.kd = np.diag(np.broadcast_to(kd, 3)).astype(float)
        self.integral = np.zeros(3)
        self.t_prev = None

    def __call__(self, t, q, qd, ref):
        dt = 0.0 if self.t_prev is None else t - self.t_prev
        self.t_prev = t
        e = ref[0] - q
        self.integral = self.integral + e * dt
        return self.kp @ e + self.ki @ self.integral + self.kd @ (ref[1] - qd)
