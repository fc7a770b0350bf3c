"""Analytic plant: the rigid-rod model integrated with classical RK4."""

from __future__ import annotations

import numpy as np

from .. import _kernels as K
from ..dynamics import RigidRodModel
from ..errors import ParameterError
from ..params import RobotParams


def _nonneg3(value, name):
    arr = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()
    if not np.isfinite(arr).all() or (arr < 0).any():
        raise ParameterError(f"{name} must be >= 0 and finite (one value or three), got {value!r}")
    return arr


class RigidRodPlant:
    """The exact slender-rod dynamics (:class:`~lindelta.dynamics.RigidRodModel`)
    of ``robot``, integrated in joint space with fixed-step RK4.

    Parameters
    ----------
    robot : RobotParams
        The simulated robot (its m_load is the real payload).
    physics_dt : float, s
        RK4 step. 1 ms gives trajectory errors far below the controller effects.
    viscous : float or (3,), N s/m
        Viscous friction on each rail.
    coulomb : float or (3,), N
        Coulomb friction on each rail, smoothed as Fc tanh(qd / coulomb_velocity).
    coulomb_velocity : float, m/s
        Smoothing velocity of the Coulomb friction.
    """

    name = "rigid-rod"

    def __init__(self, robot: RobotParams, physics_dt: float = 1e-3, viscous=0.0,
                 coulomb=0.0, coulomb_velocity: float = 1e-3):
        if not isinstance(robot, RobotParams):
            raise ParameterError(f"robot must be a RobotParams, got {type(robot).__name__}")
        try:
            physics_dt = float(physics_dt)
        except (TypeError, ValueError, OverflowError):
            raise ParameterError(f"physics_dt must be a number, got {physics_dt!r}") from None
        if not (np.isfinite(physics_dt) and 0 < physics_dt <= 0.1):
            raise ParameterError(f"physics_dt must be in (0, 0.1] s, got {physics_dt!r}")
        if not (np.isfinite(coulomb_velocity) and coulomb_velocity > 0):
            raise ParameterError(f"coulomb_velocity must be > 0, got {coulomb_velocity!r}")
        self.robot = robot
        self.model = RigidRodModel(robot)
        self.physics_dt = physics_dt
        self.viscous = _nonneg3(viscous, "viscous")
        self.coulomb = _nonneg3(coulomb, "coulomb")
        self.coulomb_velocity = float(coulomb_velocity)
        self._rp = robot.packed
        self._coef = np.ascontiguousarray(self.model.coef)
        self.q = np.zeros(3)
        self.qd = np.zeros(3)

    def reset(self, q, qd):
        self.q = np.array(q, dtype=float).reshape(3)
        self.qd = np.array(qd, dtype=float).reshape(3)

    def step(self, f, n=1):
        q, qd, st = K.rk4_steps(self._rp, self._coef, self.q, self.qd,
                                np.asarray(f, dtype=float), self.physics_dt, int(n),
                                self.viscous, self.coulomb, self.coulomb_velocity)
        self.q, self.qd = q, qd
        if st != K.OK:
            return ("plant diverged: the state left the workspace (no forward kinematics or "
                    "singular Jacobian)")
        return None

    def measure(self):
        p, st = K.fk(self._rp, self.q)
        return self.q.copy(), self.qd.copy(), p

    def sample_diagnostics(self):
        return {}

    def summary(self):
        return {}

    def settings(self):
        return {"name": self.name, "integrator": "rk4", "physics_dt": self.physics_dt,
                "viscous_n_s_per_m": self.viscous.tolist(), "coulomb_n": self.coulomb.tolist(),
                "coulomb_velocity_m_s": self.coulomb_velocity,
                "robot": self.robot.to_dict()}

    def _compiled_loop(self, ctx, n_sub):
        """Run :func:`lindelta.simulation.closed_loop_rigid` from the current state."""
        from ..simulation import _status_message, closed_loop_rigid

        k, st, q, qd = closed_loop_rigid(
            (self._rp, self._coef, self.viscous, self.coulomb, self.coulomb_velocity),
            self.physics_dt, n_sub, self.q, self.qd, ctx.ctrl, ctx.refs, ctx.sensor, ctx.logs,
            ctx.fmax_act, ctx.state)
        self.q, self.qd = q, qd
        return k, _status_message(st, _TimeView(ctx), k), {}


class _TimeView:
    """The two fields of a SimResult that the status messages read."""

    def __init__(self, ctx):
        self.t = ctx.refs[0]
        self.f = ctx.logs[3]
