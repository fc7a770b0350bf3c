"""Kinematics of the linear delta: inverse, forward, Jacobian, acceleration bias.

Conventions are those of :mod:`lindelta.params` (docs/conventions.md): rails along Z,
``q_i`` the slider position along rail i from the base plane,
``D_i - C_i = P - R e_i - q_i e_z`` with ``R = a - c - d``.

Every function takes one point (shape (3,)) or a batch (shape (N, 3)) and
returns the matching shape. Points that have no solution raise
:class:`~lindelta.errors.WorkspaceError` naming the first offending row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _kernels as K
from .errors import ParameterError, WorkspaceError
from .params import RobotParams

#: Default bound on cond(J) beyond which a point counts as near-singular.
COND_MAX = 100.0


def _robot(robot, what: str):
    """``robot``'s packed parameters (``what``: "packed" or
    "packed_workspace"), refusing anything but a RobotParams."""
    if not isinstance(robot, RobotParams):
        raise ParameterError(f"robot must be a lindelta.RobotParams (e.g. RobotParams.paper()), "
                             f"got {type(robot).__name__}", keys="robot")
    return getattr(robot, what)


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
    rp = _robot(robot, "packed")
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
    rp = _robot(robot, "packed")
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
    rp = _robot(robot, "packed")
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
    rp = _robot(robot, "packed")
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

    The tests, in order (the first that fails is reported, naming the limit):
    a point more than 100 rod lengths away (a units mistake: lindelta uses
    SI units), the z limits [z_min, z_max], reach of every rod, the rail
    stroke [q_min_i, q_max_i] of each rail, near-singularity (cond(J) >
    ``cond_max``), the universal-joint ranges (incline and skew) and the rail
    clearance of the rods and the platform (``docs/workspace.md``).
    """
    pts, single = _as_points(p, "p")
    if not single:
        raise WorkspaceError(f"check_point takes one point of shape (3,), got {pts.shape}")
    p = pts[0]
    code, i, j, val, cond = K.check_one(_robot(robot, "packed_workspace"), p, float(cond_max),
                                        1e-12)
    return WorkspaceCheck(code == K.PATH_OK, _reason(robot, p, code, i, j, val, cond, cond_max),
                          float(cond))


def _reason(robot: RobotParams, p, code, i, j, val, cond, cond_max) -> str:
    """The one-line reason of a failed :func:`lindelta._kernels.check_one`."""
    if code == K.PATH_OK:
        return ""
    if code == K.PATH_NONFINITE:
        return f"p = {p.tolist()} is not finite"
    if code == K.PATH_FAR:
        return (f"|p| = {val:.4g} m is more than {K.FAR_RODS:g} rod lengths (L = {robot.L} m) "
                f"from the origin: a point in millimetres? lindelta uses SI units (m)")
    if code == K.PATH_Z_LIMITS:
        return f"z = {p[2]:.6g} m is outside the z limits [{robot.z_min}, {robot.z_max}] m"
    if code == K.PATH_UNREACHABLE:
        return f"unreachable: chain {i + 1} would need a rod longer than L = {robot.L} m"
    if code == K.PATH_STROKE:
        name = "q_min" if j == 0 else "q_max"
        given = getattr(robot, name)
        lim = (robot.q_min_rails if j == 0 else robot.q_max_rails)[i]
        where = f"{name} = {lim} m" if not isinstance(given, tuple) else \
            f"rail {i + 1}'s {name} = {lim} m ({name}[{i}])"
        return (f"rail stroke: carriage {i + 1} would be at q = {val:.6g} m, "
                f"{'below' if j == 0 else 'above'} {where}")
    if code == K.PATH_SINGULAR:
        return (f"near-singular: cond(J) = {cond:.3g} exceeds {cond_max:g} "
                f"(a rod is close to perpendicular to its rail)")
    if code == K.PATH_INCLINE:
        name = "joint_incline_min_deg" if j == 0 else "joint_incline_max_deg"
        return (f"universal-joint limit: limb {i + 1}'s incline {np.degrees(val):.4g} deg is "
                f"beyond {name} = {getattr(robot, name)} deg")
    if code == K.PATH_SKEW:
        return (f"universal-joint limit: limb {i + 1}'s skew {np.degrees(val):.4g} deg is "
                f"beyond joint_skew_max_deg = {robot.joint_skew_max_deg} deg")
    if code == K.PATH_ROD_RAIL:
        return (f"rail clearance: a rod of limb {i + 1} comes {val:.3g} m closer than "
                f"rail_radius + rod_radius = {robot.rail_radius + robot.rod_radius:.4g} m to "
                f"rail {j + 1}")
    if code == K.PATH_RAIL_BETWEEN:
        return (f"rail clearance: rail {j + 1} would pass between the two rods of limb {i + 1} "
                f"(the limb reaches past the rail)")
    if code == K.PATH_PLATFORM_RAIL:
        rad = float(np.hypot(robot.d, 0.5 * robot.parallelogram_width))
        return (f"rail clearance: the platform (radius {rad:.4g} m) comes {val:.3g} m closer "
                f"than rail_radius = {robot.rail_radius} m to rail {j + 1}")
    return f"workspace check failed (code {code})"


def in_workspace(robot: RobotParams, p, cond_max: float = COND_MAX) -> np.ndarray:
    """Boolean mask (or bool) of points that pass :func:`check_point` (compiled)."""
    pts, single = _as_points(p, "p")
    codes, _ = K.classify_points(_robot(robot, "packed_workspace"), np.ascontiguousarray(pts),
                                 float(cond_max))
    ok = codes == K.PATH_OK
    return bool(ok[0]) if single else ok


# --------------------------------------------------------------------------- #
# joint ranges of a multibody model, from the robot's own limits

def _rest_pose(robot: RobotParams):
    p0 = np.array([0.0, 0.0, 0.5 * (robot.z_min + robot.z_max)])
    q0, _ = K.ik(_robot(robot, "packed"), p0)
    return p0, q0


def joint_ranges(robot: RobotParams, slider_margin: float = 0.01):
    """Joint ranges of the multibody plant from the robot's limits.

    The slide joint of rail i gets its rail stroke [q_min_i, q_max_i]
    exactly (the end stops); where no stroke is given, the slider positions
    any workspace point can need, [z_min - L, z_max - L cos(skew_max) min
    cos(incline)], widened by ``slider_margin``. The two hinges of each universal joint
    (MuJoCo's hinge coordinates, zero at the rest pose p0 = (0, 0, (z_min +
    z_max) / 2)) get the joint ranges exactly: hinge 1 = incline(p0) -
    incline over [joint_incline_min_deg, joint_incline_max_deg], hinge 2 =
    skew over [-joint_skew_max_deg, joint_skew_max_deg]. Both ranges lie
    inside (-90, 90) deg, so no rod can pass horizontal (the assembly mode
    is kept).

    Parameters
    ----------
    robot : RobotParams
    slider_margin : float, m
        Widening of the derived slider range (not of a given stroke).

    Returns
    -------
    q_range : (3, 2) m
        (rail, lower / upper), rails in tower order.
    hinge : (3, 2, 2) rad
        (limb, hinge 1 / 2, lower / upper).
    p0, q0 : (3,) the rest pose (platform position m, slider positions m).
    """
    p0, q0 = _rest_pose(robot)
    inc_lo, inc_hi = math.radians(robot.joint_incline_min_deg), \
        math.radians(robot.joint_incline_max_deg)
    skew = math.radians(robot.joint_skew_max_deg)
    cos_inc = min(math.cos(inc_lo), math.cos(inc_hi))  # smallest cos over the range
    q_range = np.empty((3, 2))
    for i in range(3):
        lo = robot.z_min - robot.L - slider_margin if robot.q_min is None else \
            robot.q_min_rails[i]
        hi = (robot.z_max - robot.L * math.cos(skew) * cos_inc + slider_margin
              if robot.q_max is None else robot.q_max_rails[i])
        if robot.q_min is None and robot.q_max is not None:
            lo = min(lo, hi - slider_margin)
        if robot.q_max is None and robot.q_min is not None:
            hi = max(hi, lo + slider_margin)
        q_range[i] = lo, hi
    hinge = np.empty((3, 2, 2))
    for i in range(3):
        inc0, _ = K.joint_angles(_robot(robot, "packed"), p0, q0, i)
        hinge[i, 0] = inc0 - inc_hi, inc0 - inc_lo
        hinge[i, 1] = -skew, skew
    return q_range, hinge, p0, q0


# --------------------------------------------------------------------------- #
# a finished run against the limits


def _point_text(p) -> str:
    """A point for a message, 6 significant digits (no numpy arithmetic, so
    huge values cannot overflow)."""
    return "[" + ", ".join(f"{float(x):.6g}" for x in p) + "]"


def check_points(robot: RobotParams, t, p, cond_max: float = COND_MAX) -> None:
    """:func:`check_trajectory` for already evaluated samples p (N, 3) at times t (N,)."""
    k, _, _ = K.check_path(_robot(robot, "packed_workspace"), np.ascontiguousarray(p, dtype=float),
                           float(cond_max),
                           1e-12)
    if k >= 0:
        chk = check_point(robot, p[k], cond_max)
        raise WorkspaceError(
            f"trajectory fails at t = {t[k]:.6g} s, p = {_point_text(p[k])} m: "
            f"{chk.reason}")
