"""Kinematics of the linear delta: inverse, forward, Jacobian, acceleration bias.

Conventions are those of :mod:`lindelta.params` (docs/conventions.md): rails along Z,
``q_i`` the slider position along rail i from the base plane,
``D_i - C_i = P - R e_i - q_i e_z`` with ``R = a - c - d``.

Every function takes one point (shape (3,)) or a batch (shape (N, 3)) and
returns the matching shape. Points that have no solution raise
:class:`~lindelta.errors.WorkspaceError` naming the first offending row.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _kernels as K
from .errors import WorkspaceError
from .params import RobotParams

#: Default bound on cond(J) beyond which a point counts as near-singular.
COND_MAX = 100.0


def _as_points(x, name: str) -> tuple[np.ndarray, bool]:
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise WorkspaceError(f"{name} must be numbers of shape (3,) or (N, 3), got "
                             f"{type(x).__name__} {x!r:.80}") from None
    if arr.ndim == 1 and arr.shape[0] == 3:
        return arr[None, :], True
    if arr.ndim == 2 and arr.shape[1] == 3:
        return arr, False
    raise WorkspaceError(f"{name} must have shape (3,) or (N, 3), got {arr.shape}")


def _check_finite(arr: np.ndarray, name: str) -> None:
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        raise WorkspaceError(f"{name}[{k}] = {arr[k].tolist()} is not finite")


def inverse(robot: RobotParams, p) -> np.ndarray:
    """Slider positions q for platform position(s) p.

    Parameters
    ----------
    p : array, shape (3,) or (N, 3)
        Platform position(s) P in the base frame, m.

    Returns
    -------
    q : array, shape (3,) or (N, 3)
        Slider positions along the rails, m.
    """
    pts, single = _as_points(p, "p")
    _check_finite(pts, "p")
    rp = robot.packed
    out = np.empty_like(pts)
    for k in range(pts.shape[0]):
        q, st = K.ik(rp, pts[k])
        if st != K.OK:
            i = int(np.argmax(~np.isfinite(q)))
            raise WorkspaceError(
                f"p = {pts[k].tolist()} is out of reach: its horizontal distance to the "
                f"sphere centre of chain {i + 1} exceeds the rod length L = {robot.L} m")
        out[k] = q
    return out[0] if single else out


def forward(robot: RobotParams, q) -> np.ndarray:
    """Platform position(s) for slider positions q (intersection of three spheres).

    Parameters
    ----------
    q : array, shape (3,) or (N, 3)
        Slider positions, m.

    Returns
    -------
    p : array, shape (3,) or (N, 3)
        Platform position, m; the assembly with the platform farther from the
        base than the sliders.
    """
    qs, single = _as_points(q, "q")
    _check_finite(qs, "q")
    rp = robot.packed
    out = np.empty_like(qs)
    for k in range(qs.shape[0]):
        p, st = K.fk(rp, qs[k])
        if st != K.OK:
            raise WorkspaceError(
                f"q = {qs[k].tolist()} has no real forward-kinematics solution: the three "
                f"spheres of radius L = {robot.L} m around the carriages do not intersect "
                f"(the sliders are too far apart)")
        out[k] = p
    return out[0] if single else out


def jacobian(robot: RobotParams, p) -> np.ndarray:
    """Jacobian J with qd = J pd (rows l_i^T / (l_i^T u_i), eq. 3).

    Returns shape (3, 3) for one point, (N, 3, 3) for a batch.
    """
    pts, single = _as_points(p, "p")
    q = inverse(robot, pts)
    rp = robot.packed
    out = np.empty((pts.shape[0], 3, 3))
    for k in range(pts.shape[0]):
        out[k], _ = K.jac(rp, pts[k], q[k])
    return out[0] if single else out


def accel_bias(robot: RobotParams, p, pd) -> np.ndarray:
    """Acceleration bias h with qdd = J pdd + h (the V H V-hat term of eq. 4).

    Parameters
    ----------
    p, pd : array, shape (3,) or (N, 3)
        Platform position (m) and velocity (m/s).

    Returns
    -------
    h : array, shape (3,) or (N, 3), m/s^2.
    """
    pts, single = _as_points(p, "p")
    vel, _ = _as_points(pd, "pd")
    if vel.shape != pts.shape:
        raise WorkspaceError(f"pd must have the shape of p {pts.shape}, got {vel.shape}")
    q = inverse(robot, pts)
    rp = robot.packed
    out = np.empty_like(pts)
    for k in range(pts.shape[0]):
        J, _ = K.jac(rp, pts[k], q[k])
        out[k] = K.bias(pts[k], q[k], vel[k], J @ vel[k])
    return out[0] if single else out


@dataclass(frozen=True)
class WorkspaceCheck:
    """Outcome of :func:`check_point`: ``ok`` and, if not, ``reason``."""

    ok: bool
    reason: str
    cond: float


def check_point(robot: RobotParams, p, cond_max: float = COND_MAX) -> WorkspaceCheck:
    """Say whether platform position p is usable, and why not.

    A point fails if it is outside [z_min, z_max], out of reach of a rod, or
    near-singular: the condition number of J exceeds ``cond_max``.
    """
    pts, single = _as_points(p, "p")
    if not single:
        raise WorkspaceError(f"check_point takes one point of shape (3,), got {pts.shape}")
    p = pts[0]
    if not np.isfinite(p).all():
        return WorkspaceCheck(False, f"p = {p.tolist()} is not finite", float("inf"))
    if p[2] < robot.z_min - 1e-12 or p[2] > robot.z_max + 1e-12:
        return WorkspaceCheck(
            False, f"z = {p[2]:.6g} m is outside the z limits [{robot.z_min}, {robot.z_max}] m",
            float("nan"))
    q, st = K.ik(robot.packed, p)
    if st != K.OK:
        i = int(np.argmax(~np.isfinite(q)))
        return WorkspaceCheck(
            False, f"unreachable: chain {i + 1} would need a rod longer than L = {robot.L} m",
            float("inf"))
    J, st = K.jac(robot.packed, p, q)
    cond = float(K.cond_jac(J)) if st == K.OK else float("inf")
    if not cond <= cond_max:
        return WorkspaceCheck(
            False, f"near-singular: cond(J) = {cond:.3g} exceeds {cond_max:g} "
                   f"(a rod is close to perpendicular to its rail)", cond)
    return WorkspaceCheck(True, "", cond)


def in_workspace(robot: RobotParams, p, cond_max: float = COND_MAX) -> np.ndarray:
    """Boolean mask (or bool) of points that pass :func:`check_point`."""
    pts, single = _as_points(p, "p")
    ok = np.array([check_point(robot, x, cond_max).ok for x in pts])
    return bool(ok[0]) if single else ok
