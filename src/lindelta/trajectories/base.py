"""What a trajectory is, the registry that knows them all, and the joint
references of a task-space path.

A trajectory is one module: a subclass of :class:`Trajectory` that declares

* ``name``: its config name (``[trajectory] type = "..."``); defining the
  class registers it;
* ``schema``: its parameters, with units, defaults and bounds (array-valued
  fields too: waypoints, recorded paths);
* ``evaluate(t) -> (p, pd, pdd)``: platform position (m), velocity (m/s) and
  acceleration (m/s^2), each (N, 3), at times t (N,) s, vectorised;
* optionally ``validate()`` for checks across fields,
  ``duration_hint`` (s), the natural length of the motion (None: endless),
  and ``for_robot(robot)``, the trajectory adapted to a robot (default:
  itself).

Instances are immutable; their fields are the schema's keys, set by keyword
(or positionally, in schema order). :func:`joint_reference` maps a
trajectory to (q_d, qd_d, qdd_d) by inverse kinematics: q_d = IK(p),
qd_d = J pd, qdd_d = J pdd + h.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from .. import _kernels as K
from ..errors import ParameterError, WorkspaceError
from ..kinematics import COND_MAX, check_point, check_points  # noqa: F401
from ..params import RobotParams
from .. import plugins
from ..schema import Configurable, Schema, registered

#: name -> Trajectory subclass, filled by defining the classes (the built-ins
#: are declared by name in lindelta.trajectories and imported on first use)
TRAJECTORIES = plugins.registry("trajectory")


def _point_text(p) -> str:
    """A point for a message, 6 significant digits (no numpy arithmetic, so
    huge values cannot overflow)."""
    return "[" + ", ".join(f"{float(x):.6g}" for x in p) + "]"


class Trajectory(Configurable):
    """Base class of the task-space references (see the module docstring)."""

    name: ClassVar[str | None] = None
    schema: ClassVar[Schema] = Schema()
    summary: ClassVar[str] = ""
    duration_hint: ClassVar[float | None] = None

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        name = cls.__dict__.get("name")
        if name is None:
            return
        TRAJECTORIES.register(cls)
        registered()

    def evaluate(self, t):  # pragma: no cover - abstract
        raise NotImplementedError

    def for_robot(self, robot: RobotParams) -> "Trajectory":
        """This trajectory made for ``robot`` (default: ``self``).

        The experiment loader calls it once the robot is known, before the
        workspace check, and records what it returns (its ``config()``) as
        the run's resolved trajectory; a UserWarning it raises is reported
        with the run (``Experiment.warnings``). The pick-and-place cycle
        scales its default size to the robot's workspace here.
        """
        return self


def as_times(t) -> np.ndarray:
    """Times as a C-contiguous float64 (N,) array."""
    try:
        return np.ascontiguousarray(np.atleast_1d(np.asarray(t, dtype=float)))
    except (TypeError, ValueError):
        raise ParameterError(f"times must be numbers (s), got {t!r:.80}") from None


def make_trajectory(name: str, values: dict) -> Trajectory:
    cls = TRAJECTORIES.get(name)
    if cls is None:
        from .._util import suggest
        raise ParameterError(f"unknown trajectory {name!r}{suggest(name, TRAJECTORIES) or ';'} "
                             f"known: {', '.join(TRAJECTORIES)}", keys="type")
    return cls(**values)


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


