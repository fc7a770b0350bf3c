"""The linear extended state observer (ESO) shared by ADRC and ESO-PD+.

Per joint i, the slider is modelled as a double integrator driven by the
acceleration u_i the controller commands plus a total disturbance x3:

    x1' = x2,  x2' = x3 + u,  x3' ~ 0,  y = x1 = q_i

and the observer (Gao 2003, "Scaling and bandwidth-parameterization based
controller tuning") is

    z1' = z2 + 3 w_o (y - z1)
    z2' = z3 + u + 3 w_o^2 (y - z1)
    z3' = w_o^3 (y - z1)

whose error poles are all at -w_o. The digital observer is its exact
discretisation under the zero-order hold, in the "current" predictor-
corrector form (Miklosovic, Radke and Gao, "Discrete implementation and
generalization of the extended state observer", ACC 2006): over the time T
since the previous call,

    predict:  z1 += T z2 + T^2/2 (z3 + u),  z2 += T (z3 + u)
    correct:  z += L (y - z1),  L = (1 - b^3, 3/(2T) (1 - b)^2 (1 + b), (1 - b)^3 / T^2)

with b = exp(-w_o T): the error matrix (I - L C) Phi has the triple
eigenvalue b, the image of -w_o, stable for every T. (An explicit Euler
observer is stable only for w_o T < 2 and, worse, reads its own
discretisation error as a disturbance: 3e-3 of the error on a perfect
model at 1 kHz, against 1e-5 for this one.)
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel


@kernel(inline=True)
def eso_step(z, y, u, dt, w):
    """Advance the observer state z (9,) = (z1, z2, z3) per joint, in place,
    by dt (s) with measurement y (3,) m and the acceleration u (3,) m/s^2
    commanded over the hold."""
    b = np.exp(-w * dt)
    ib = 1.0 - b
    l1 = 1.0 - b * b * b
    l2 = 1.5 / dt * ib * ib * (1.0 + b)
    l3 = ib * ib * ib / (dt * dt)
    for i in range(3):
        z1 = z[i]
        z2 = z[3 + i]
        z3 = z[6 + i]
        acc = z3 + u[i]
        z1 = z1 + dt * z2 + 0.5 * dt * dt * acc
        z2 = z2 + dt * acc
        e = y[i] - z1
        z[i] = z1 + l1 * e
        z[3 + i] = z2 + l2 * e
        z[6 + i] = z3 + l3 * e


@kernel(inline=True)
def eso_tick(t, q, qd, state, w):
    """Start (z1 = q, z2 = qd, z3 = 0) or advance the observer whose state
    is state[0:9], with u = state[9:12], t_prev = state[12] and a started
    flag state[13]. Returns 0."""
    if state[13] > 0.0:
        dt = t - state[12]
        if dt > 0.0:
            eso_step(state[0:9], q, state[9:12], dt, w)
    else:
        for i in range(3):
            state[i] = q[i]
            state[3 + i] = qd[i]
            state[6 + i] = 0.0
    state[12] = t
    state[13] = 1.0
    return 0


#: size of the observer's part of a law's state
STATE_SIZE = 14


def check_bandwidths(omega_o: float, omega_loop: float, loop_name: str):
    """Refuse an observer slower than the loop it serves."""
    from ..errors import ParameterError
    if not omega_o >= omega_loop:
        reason = (f"must be >= {loop_name} = {omega_loop:.6g} rad/s, got {omega_o:.6g}: an "
                  f"observer slower than the loop it serves feeds the loop a disturbance "
                  f"estimate that lags it (the separation argument needs omega_o above the "
                  f"loop's bandwidth; the usual choice is 3 to 10 times {loop_name})")
        raise ParameterError(f"omega_o {reason}", keys="omega_o", reason=reason)
    return float(omega_o)


def nominal_masses(model) -> np.ndarray:
    """Diagonal of the model's mass matrix at the workspace's centre, kg (3,)."""
    from ._gains import design_point
    return np.diag(model.mass_matrix(design_point(model.robot))).copy()
