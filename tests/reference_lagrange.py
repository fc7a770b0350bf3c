"""An independent reference for the joint-space dynamics, used only by tests.

Nothing here calls lindelta's kernels or its J / h formulas. The robot is
rebuilt from the raw fields of :class:`lindelta.RobotParams` as a set of mass
points and slender rods in 3-D, straight from the geometry of docs/conventions.md:

* ``A_i = a e_i``, slider joint ``B_i = A_i + q_i u`` (u = e_z),
  carriage joint ``C_i = B_i - c e_i``, platform joint ``D_i = P + d e_i``,
  ``|D_i - C_i| = L``;
* each limb is a parallelogram of two rods, offset by +-w/2 along the tangent
  ``t_i = e_z x e_i`` (w = ``parallelogram_width``), each a uniform slender
  bar of mass m_l from ``C_i + o`` to ``D_i + o``.

Forward kinematics is solved by Newton's method on the three constraints, in
complex arithmetic, so that every velocity is a complex-step derivative
``v = Im r(q + i h qd) / h`` (exact to rounding, no formula for J used).

* T(q, qd) = 1/2 sum m |v|^2: point masses for sliders and platform, and for
  each rod Gauss-Legendre quadrature of 1/2 rho |v(s)|^2 along its length.
* M(q) = Hessian of T in qd (polarisation; T is exactly quadratic in qd).
* c(q, qd)_i = sum_jk (dM_ij/dq_k - 1/2 dM_jk/dq_i) qd_j qd_k (Lagrange's
  equations), dM/dq by a fourth-order central difference.
* V(q) = -g . sum m r_cm, G = dV/dq by complex step.

``lumped=True`` (with ``w``) replaces each rod by the paper's two point
masses, (1 - w) m_l at its carriage end and w m_l at its platform end, which
gives the paper's mass-split model through the same Lagrangian machinery.
"""

from __future__ import annotations

import numpy as np

_CS_H = 1e-30  # complex-step size
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(5)
GAUSS_S = 0.5 * (_GAUSS_X + 1.0)   # nodes on [0, 1]
GAUSS_W = 0.5 * _GAUSS_W           # weights on [0, 1], sum 1


class Reference:
    """Lagrangian reference model of a linear delta built from raw parameters.

    Parameters
    ----------
    robot : lindelta.RobotParams (only its plain fields are read)
    lumped : bool
        False: slender rods (integrated); True: the paper's lumped rod masses.
    w : float
        Mass proportion ratio for ``lumped=True``.
    """

    def __init__(self, robot, lumped: bool = False, w: float = 0.5):
        th = np.radians(np.asarray(robot.tower_angles_deg, dtype=float))
        self.e = np.stack([np.cos(th), np.sin(th), np.zeros(3)], axis=1)
        self.t = np.stack([-np.sin(th), np.cos(th), np.zeros(3)], axis=1)
        self.u = np.array([0.0, 0.0, 1.0])
        self.a, self.c, self.d, self.L = robot.a, robot.c, robot.d, robot.L
        self.width = robot.parallelogram_width
        self.m_s, self.m_l = robot.m_s, robot.m_l
        self.m_P = robot.m_p + robot.m_load
        self.g = np.asarray(robot.gravity, dtype=float)
        self.lumped = lumped
        self.w = w

    # ---------------------------------------------------------------- geometry
    def carriage_joints(self, q):
        """C_i (3, 3), rows, for slider positions q (may be complex)."""
        q = np.asarray(q)
        return (self.a - self.c) * self.e + q[:, None] * self.u[None, :]

    def platform(self, q):
        """P solving |P + d e_i - C_i| = L by Newton (real first, then complex)."""
        q = np.asarray(q)
        C = self.carriage_joints(q)
        S = C - self.d * self.e  # sphere centres
        qr = np.real(q)
        Sr = np.real(S)
        P = np.array([0.0, 0.0, np.mean(qr) + self.L])
        for _ in range(100):
            F = np.sum((P - Sr) ** 2, axis=1) - self.L ** 2
            dP = np.linalg.solve(2.0 * (P - Sr), F)
            P = P - dP
            if np.max(np.abs(dP)) < 1e-15:
                break
        if not np.iscomplexobj(q):
            return P
        P = P.astype(complex)
        for _ in range(6):
            F = np.sum((P - S) ** 2, axis=1) - self.L ** 2
            P = P - np.linalg.solve(2.0 * (P - S), F)
        return P

    def points(self, q):
        """Mass points (N, 3) and masses (N,) of the whole robot at q.

        Each rod contributes its Gauss nodes with masses m_l * weight (or, when
        lumped, its two end points).
        """
        q = np.asarray(q)
        C = self.carriage_joints(q)
        P = self.platform(q)
        D = P[None, :] + self.d * self.e
        B = self.a * self.e + q[:, None] * self.u[None, :]
        pts = [B[i] for i in range(3)] + [P]
        mass = [self.m_s] * 3 + [self.m_P]
        for i in range(3):
            for sign in (-1.0, 1.0):
                o = sign * 0.5 * self.width * self.t[i]
                ca, cb = C[i] + o, D[i] + o
                if self.lumped:
                    pts += [ca, cb]
                    mass += [(1.0 - self.w) * self.m_l, self.w * self.m_l]
                else:
                    for s, wt in zip(GAUSS_S, GAUSS_W):
                        pts.append((1.0 - s) * ca + s * cb)
                        mass.append(self.m_l * wt)
        return np.array(pts), np.array(mass)

    def velocities(self, q, qd):
        """Velocities (N, 3) of the mass points by complex step along qd."""
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        pts, _ = self.points(q + 1j * _CS_H * qd)
        return np.imag(pts) / _CS_H

    # ---------------------------------------------------------------- energies
    def kinetic(self, q, qd) -> float:
        """T = 1/2 sum m |v|^2, J."""
        _, mass = self.points(np.asarray(q, dtype=float))
        v = self.velocities(q, qd)
        return 0.5 * float(np.sum(mass * np.sum(v * v, axis=1)))

    def potential(self, q) -> float:
        """V = -g . sum m r, J (real or complex q)."""
        pts, mass = self.points(q)
        return -(mass @ pts) @ self.g

    def energy(self, q, qd) -> float:
        return self.kinetic(q, qd) + float(np.real(self.potential(np.asarray(q, dtype=float))))

    # ---------------------------------------------------------------- dynamics
    def mass_matrix(self, q) -> np.ndarray:
        """M(q) (3, 3) as the Hessian of T in qd (polarisation identity)."""
        E = np.eye(3)
        M = np.empty((3, 3))
        Tj = [self.kinetic(q, E[j]) for j in range(3)]
        for j in range(3):
            M[j, j] = 2.0 * Tj[j]
            for k in range(j + 1, 3):
                M[j, k] = M[k, j] = self.kinetic(q, E[j] + E[k]) - Tj[j] - Tj[k]
        return M

    def mass_matrix_derivatives(self, q, h: float = 2e-4) -> np.ndarray:
        """dM/dq_k stacked as (3, 3, 3) [k, i, j], fourth-order central differences."""
        q = np.asarray(q, dtype=float)
        out = np.empty((3, 3, 3))
        for k in range(3):
            dq = np.zeros(3)
            dq[k] = h
            out[k] = (-self.mass_matrix(q + 2 * dq) + 8 * self.mass_matrix(q + dq)
                      - 8 * self.mass_matrix(q - dq) + self.mass_matrix(q - 2 * dq)) / (12 * h)
        return out

    def coriolis(self, q, qd) -> np.ndarray:
        """c(q, qd) (3,): c_i = sum_jk (dM_ij/dq_k - 1/2 dM_jk/dq_i) qd_j qd_k, N."""
        qd = np.asarray(qd, dtype=float)
        dM = self.mass_matrix_derivatives(q)  # [k, i, j]
        c = np.empty(3)
        for i in range(3):
            c[i] = qd @ (dM[:, i, :].T - 0.5 * dM[i]) @ qd
        return c

    def gravity(self, q) -> np.ndarray:
        """G = dV/dq (3,), N, by complex step (the force that holds the robot still)."""
        q = np.asarray(q, dtype=float)
        G = np.empty(3)
        for k in range(3):
            dq = np.zeros(3, dtype=complex)
            dq[k] = 1j * _CS_H
            G[k] = np.imag(self.potential(q + dq)) / _CS_H
        return G
