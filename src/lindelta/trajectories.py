"""Task-space reference trajectories and their joint-space images.

A trajectory is any object with ``evaluate(t) -> (p, pd, pdd)`` for an array
of times t (shape (N,)), returning three arrays of shape (N, 3) in m, m/s,
m/s^2. :class:`Helix` is the paper's eq. (9); :class:`Hold` keeps a point.
:func:`joint_reference` maps a trajectory to (q_d, qd_d, qdd_d) by inverse
kinematics: q_d = IK(p), qd_d = J pd, qdd_d = J pdd + h.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _kernels as K
from .errors import ParameterError, WorkspaceError
from .kinematics import COND_MAX, check_point
from .params import RobotParams


def _num(name, v, positive=False, nonneg=False):
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {v!r}") from None
    if not math.isfinite(x):
        raise ParameterError(f"{name} must be finite, got {v!r}")
    if positive and x <= 0:
        raise ParameterError(f"{name} must be > 0, got {v!r}")
    if nonneg and x < 0:
        raise ParameterError(f"{name} must be >= 0, got {v!r}")
    return x


@dataclass(frozen=True)
class Helix:
    """Helix of eq. (9): x = x_c + r0 sin(a t), y = y_c + r0 cos(b t), z = z0 + v t.

    Parameters
    ----------
    r0 : float, m          helix radius
    a, b : float, rad/s    frequencies of x and y
    z0 : float, m          height at t = 0
    v : float, m/s         climb speed along Z
    x_c, y_c : float, m    centre of the helix in X and Y (0 in the paper)
    """

    r0: float = 0.025
    a: float = 2.0
    b: float = 2.0
    z0: float = 0.3411
    v: float = 0.02
    x_c: float = 0.0
    y_c: float = 0.0

    def __post_init__(self):
        for name in ("a", "b", "z0", "v", "x_c", "y_c"):
            object.__setattr__(self, name, _num(f"Helix.{name}", getattr(self, name)))
        object.__setattr__(self, "r0", _num("Helix.r0", self.r0, nonneg=True))

    @classmethod
    def paper(cls) -> "Helix":
        """Table II: r0 = 0.025 m, a = b = 2 rad/s, z0 = 0.3411 m, v = 0.02 m/s."""
        return cls()

    @property
    def packed(self) -> np.ndarray:
        return np.array([self.r0, self.a, self.b, self.z0, self.v, self.x_c, self.y_c])

    def evaluate(self, t):
        """(p, pd, pdd), each (N, 3), at times t (N,) s."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        hp = self.packed
        p = np.empty((t.size, 3))
        pd = np.empty_like(p)
        pdd = np.empty_like(p)
        for k in range(t.size):
            p[k], pd[k], pdd[k] = K.helix(hp, t[k])
        return p, pd, pdd


@dataclass(frozen=True)
class Hold:
    """Stay at one platform position (a regulation task)."""

    point: tuple = (0.0, 0.0, 0.4)

    def __post_init__(self):
        pt = tuple(_num(f"Hold.point[{k}]", v) for k, v in enumerate(self.point))
        if len(pt) != 3:
            raise ParameterError(f"Hold.point must have 3 values, got {len(pt)}")
        object.__setattr__(self, "point", pt)

    def evaluate(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        p = np.tile(np.asarray(self.point, dtype=float), (t.size, 1))
        return p, np.zeros_like(p), np.zeros_like(p)


def joint_reference(robot: RobotParams, trajectory, t):
    """Joint references (q_d, qd_d, qdd_d), each (N, 3), at times t (N,).

    Raises WorkspaceError naming the first time whose point has no inverse
    kinematics.
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    p, pd, pdd = trajectory.evaluate(t)
    rp = robot.packed
    q = np.empty_like(p)
    qd = np.empty_like(p)
    qdd = np.empty_like(p)
    for k in range(t.size):
        q[k], qd[k], qdd[k], st = K.joint_ref(rp, p[k], pd[k], pdd[k])
        if st != K.OK:
            raise WorkspaceError(
                f"trajectory leaves the workspace at t = {t[k]:.6g} s, p = "
                f"{np.round(p[k], 6).tolist()} m: no inverse kinematics (or singular)")
    return q, qd, qdd


def check_trajectory(robot: RobotParams, trajectory, duration: float, dt: float = 1e-3,
                     cond_max: float = COND_MAX) -> None:
    """Check every point of the trajectory over [0, duration] on a grid of step dt.

    Raises WorkspaceError naming the first time and point that fails, and why
    (z limits, out of reach, near-singular).
    """
    n = int(round(duration / dt))
    t = np.linspace(0.0, n * dt, n + 1)
    p, _, _ = trajectory.evaluate(t)
    for k in range(t.size):
        chk = check_point(robot, p[k], cond_max)
        if not chk.ok:
            raise WorkspaceError(
                f"trajectory fails at t = {t[k]:.6g} s, p = {np.round(p[k], 6).tolist()} m: "
                f"{chk.reason}")
