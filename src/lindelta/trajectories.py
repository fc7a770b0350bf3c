"""Task-space reference trajectories and their joint-space images.

A trajectory is any object with ``evaluate(t) -> (p, pd, pdd)`` for an array
of times t (shape (N,)), returning three arrays of shape (N, 3) in m, m/s,
m/s^2. :class:`Helix` is the paper's eq. (9); :class:`Hold` keeps a point.
:func:`joint_reference` maps a trajectory to (q_d, qd_d, qdd_d) by inverse
kinematics: q_d = IK(p), qd_d = J pd, qdd_d = J pdd + h.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _kernels as K
from ._util import real_number
from .errors import ParameterError, WorkspaceError
from .kinematics import COND_MAX, check_point
from .params import RobotParams


def _point_text(p) -> str:
    """A point for a message, 6 significant digits (no numpy arithmetic, so
    huge values cannot overflow)."""
    return "[" + ", ".join(f"{float(x):.6g}" for x in p) + "]"


_num = real_number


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
        t = np.ascontiguousarray(np.atleast_1d(np.asarray(t, dtype=float)))
        return K.helix_batch(self.packed, t)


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
    return joint_reference_points(robot, t, *trajectory.evaluate(t))


def joint_reference_points(robot: RobotParams, t, p, pd, pdd):
    """:func:`joint_reference` for already evaluated task-space samples (N, 3)."""
    p, pd, pdd = (np.ascontiguousarray(x, dtype=float) for x in (p, pd, pdd))
    with np.errstate(all="ignore"):
        bad = ~(np.isfinite(pd).all(axis=1) & np.isfinite(pdd).all(axis=1))
    if bad.any():
        k = int(np.argmax(bad))
        raise WorkspaceError(
            f"the reference's velocity or acceleration is not finite at t = {t[k]:.6g} s "
            f"(pd = {_point_text(pd[k])} m/s, pdd = {_point_text(pdd[k])} m/s^2)")
    q, qd, qdd, k = K.joint_ref_batch(robot.packed, p, pd, pdd)
    if k >= 0:
        raise WorkspaceError(
            f"trajectory leaves the workspace at t = {t[k]:.6g} s, p = "
            f"{_point_text(p[k])} m: no inverse kinematics (or singular)")
    with np.errstate(all="ignore"):
        bad = ~(np.isfinite(qd).all(axis=1) & np.isfinite(qdd).all(axis=1)
                & (np.abs(qdd) < 1e9).all(axis=1))
    if bad.any():
        k = int(np.argmax(bad))
        raise WorkspaceError(
            f"the joint reference is not finite or absurd at t = {t[k]:.6g} s (qd_d = "
            f"{_point_text(qd[k])} m/s, qdd_d = {_point_text(qdd[k])} m/s^2): the trajectory "
            f"moves too fast for the robot")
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
    check_points(robot, t, p, cond_max)


def check_points(robot: RobotParams, t, p, cond_max: float = COND_MAX) -> None:
    """:func:`check_trajectory` for already evaluated samples p (N, 3) at times t (N,)."""
    k, _, _ = K.check_path(robot.packed, np.ascontiguousarray(p, dtype=float), float(cond_max),
                           1e-12)
    if k >= 0:
        chk = check_point(robot, p[k], cond_max)
        raise WorkspaceError(
            f"trajectory fails at t = {t[k]:.6g} s, p = {_point_text(p[k])} m: "
            f"{chk.reason}")
