"""The physical workspace of a linear delta: one definition, used everywhere.

A platform position p is *in the workspace* when it passes
:func:`lindelta.kinematics.check_point` (compiled in
:func:`lindelta._kernels.check_one`): z limits, reach, the rail stroke
[q_min_i, q_max_i] of each rail, cond(J) <= 100, the universal-joint ranges (incline, skew)
and the rail clearance of the rods and the platform. This module

* sizes the joint ranges of the multibody plant from the same limits
  (:func:`joint_ranges`), so that a point the check accepts is reachable on
  every plant;
* checks a finished run against the limits (:func:`check_run`);
* analyses the workspace on a grid (:func:`analyse`): reachable volume,
  the largest inscribed vertical cylinder, the extent, maps of cond(J) and
  of the force and velocity capability by direction, figures
  (:func:`plot`), and the ``lindelta workspace`` command.

The derivations are in ``docs/workspace.md``.
"""

from __future__ import annotations

import math
import time

import numpy as np

from . import _kernels as K
from ._jit import JIT_ENABLED
from .errors import ConfigError, WorkspaceError
from .kinematics import COND_MAX, _rest_pose, check_point, joint_ranges  # noqa: F401
from .params import PACK_FIELDS, RobotParams

__all__ = ["joint_ranges", "check_run", "grid_points", "evaluate_points", "analyse",
           "WorkspaceMaps", "plot", "run"]


# --------------------------------------------------------------------------- #
# joint ranges of the multibody plant


def check_run(robot: RobotParams, result, cond_max: float = COND_MAX, tol: float = 1e-4):
    """First sample of a run whose platform or carriages pass a limit.

    Parameters
    ----------
    robot : RobotParams
    result : SimResult (or any object with t (N,), p (N, 3), q (N, 3))
    tol : float, m
        Allowed excursion beyond the stroke limits (the controller's tracking
        error at a limit), m.

    Returns
    -------
    None if every sample keeps the limits, else a one-line message naming
    the time, the point and the limit.
    """
    t = np.asarray(result.t, dtype=float)
    q = np.asarray(result.q, dtype=float)
    p = np.ascontiguousarray(result.p, dtype=float)
    lo = np.array(robot.q_min_rails) - tol      # (3,): rails 1, 2, 3
    hi = np.array(robot.q_max_rails) + tol
    bad = ((q < lo) | (q > hi)).any(axis=1)
    k_stroke = int(np.argmax(bad)) if bad.any() else t.size
    k, code, _ = K.check_path(robot.packed_workspace, p[:k_stroke], float(cond_max), 1e-9)
    if k >= 0:
        chk = check_point(robot, p[k], cond_max)
        return f"the run passes a limit at t = {t[k]:.6g} s, p = {p[k].tolist()} m: {chk.reason}"
    if k_stroke < t.size:
        i = int(np.argmax((q[k_stroke] < lo) | (q[k_stroke] > hi)))
        return (f"the run passes the rail stroke at t = {t[k_stroke]:.6g} s: carriage {i + 1} at "
                f"q = {q[k_stroke, i]:.6g} m, rail {i + 1}'s stroke [{robot.q_min_rails[i]}, "
                f"{robot.q_max_rails[i]}] m")
    return None


# --------------------------------------------------------------------------- #
# analysis on a grid


def _cond_rows(ax, ay, bx, by, cx, cy):
    """cond(J) for J with rows (ax, ay, 1), (bx, by, 1), (cx, cy, 1), from
    the closed-form eigenvalues of J^T J (as lindelta._kernels.eig3sym),
    without arrays."""
    a00 = ax * ax + bx * bx + cx * cx
    a01 = ax * ay + bx * by + cx * cy
    a02 = ax + bx + cx
    a11 = ay * ay + by * by + cy * cy
    a12 = ay + by + cy
    a22 = 3.0
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    tr = a00 + a11 + a22
    if p1 == 0.0:
        lo = min(a00, a11, a22)
        hi = max(a00, a11, a22)
    else:
        m = tr / 3.0
        d0, d1, d2 = a00 - m, a11 - m, a22 - m
        pp = np.sqrt((d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1) / 6.0)
        b00, b11, b22 = d0 / pp, d1 / pp, d2 / pp
        b01, b02, b12 = a01 / pp, a02 / pp, a12 / pp
        detb = (b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02)
                + b02 * (b01 * b12 - b11 * b02))
        rr = min(max(0.5 * detb, -1.0), 1.0)
        phi = np.arccos(rr) / 3.0
        hi = m + 2.0 * pp * np.cos(phi)
        lo = m + 2.0 * pp * np.cos(phi + 2.0 * np.pi / 3.0)
    if not lo > 0.0:
        return np.inf
    return np.sqrt(hi / lo)


def _clearance_fast(rp, x, y):
    """:func:`lindelta._kernels.rail_clearance`'s verdict (code only), with a
    quick rejection: a rail farther than w/2 + clearance from a limb's
    mid-line segment is clear of both its rods and not between them."""
    a, c, d, w = rp[K._A], rp[K._C], rp[K._D], rp[K._W]
    half = 0.5 * w
    clr = rp[K._RODR] + rp[K._RAILR]
    rplat = np.sqrt(d * d + half * half) + rp[K._RAILR]
    for j in range(3):
        dx, dy = x - a * rp[2 + 2 * j], y - a * rp[3 + 2 * j]
        if dx * dx + dy * dy < rplat * rplat:
            return K.PATH_PLATFORM_RAIL
    for i in range(3):
        ex, ey = rp[2 + 2 * i], rp[3 + 2 * i]
        s0x, s0y = (a - c) * ex, (a - c) * ey
        e0x, e0y = x + d * ex, y + d * ey
        for j in range(3):
            dm = K._seg_dist(a * rp[2 + 2 * j], a * rp[3 + 2 * j], s0x, s0y, e0x, e0y)
            if dm > half + clr:
                continue
            # close: the full test of the kernel for this point
            p = np.empty(3)
            p[0], p[1], p[2] = x, y, 0.0
            code, _, _, _ = K.rail_clearance(rp, p)
            return code
    return K.PATH_OK


def _maps_point(rp, p, cond_max, q, J, out_v, out_f, lim):
    """One point of :func:`_maps_kernel`, allocation-free: the tests of
    :func:`lindelta._kernels.check_one` in the same order (the tests compare
    the two on random points), then the capabilities. Writes q (3,), J (3, 3)
    and the capability rows; returns (code, cond)."""
    x, y, z = p[0], p[1], p[2]
    if not (np.isfinite(x) and np.isfinite(y) and np.isfinite(z)):
        return K.PATH_NONFINITE, np.nan
    far = K.FAR_RODS * rp[1]
    if x * x + y * y + z * z > far * far:
        return K.PATH_FAR, np.nan
    if z < rp[8] - 1e-12 or z > rp[9] + 1e-12:
        return K.PATH_Z_LIMITS, np.nan
    R, L = rp[0], rp[1]
    for i in range(3):
        lx = x - R * rp[2 + 2 * i]
        ly = y - R * rp[3 + 2 * i]
        s2 = L * L - lx * lx - ly * ly
        if not s2 > 0.0:
            return K.PATH_UNREACHABLE, np.inf
        lz = np.sqrt(s2)
        q[i] = z - lz
        J[i, 0] = lx / lz
        J[i, 1] = ly / lz
        J[i, 2] = 1.0
    for i in range(3):
        if q[i] < rp[K._QMIN + i] - 1e-12 or q[i] > rp[K._QMAX + i] + 1e-12:
            return K.PATH_STROKE, np.nan
    cj = _cond_rows(J[0, 0], J[0, 1], J[1, 0], J[1, 1], J[2, 0], J[2, 1])
    if not cj <= cond_max:
        return K.PATH_SINGULAR, cj
    # joint ranges without trigonometry: with l_z > 0, incline = atan(-l_e / l_z)
    # is monotonic in -l_e / l_z, and |skew| <= s_max iff |l_t| <= L sin(s_max)
    for i in range(3):
        ex, ey = rp[2 + 2 * i], rp[3 + 2 * i]
        lx = x - R * ex
        ly = y - R * ey
        lz = z - q[i]
        ne = -(lx * ex + ly * ey)
        if ne < lz * lim[0] - 1e-12 * L or ne > lz * lim[1] + 1e-12 * L:
            return K.PATH_INCLINE, cj
        if abs(-lx * ey + ly * ex) > L * lim[2] + 1e-12 * L:
            return K.PATH_SKEW, cj
    code = _clearance_fast(rp, x, y)
    if code != K.PATH_OK:
        return code, cj
    # capabilities: J^-1 by the adjugate (J has its third column all ones)
    a, b, c = J[0, 0], J[0, 1], J[0, 2]
    d, e, f = J[1, 0], J[1, 1], J[1, 2]
    g, h, k = J[2, 0], J[2, 1], J[2, 2]
    c00, c01, c02 = e * k - f * h, f * g - d * k, d * h - e * g
    det = a * c00 + b * c01 + c * c02
    r = 1.0 / det
    # Ji[row][col]
    i00, i01, i02 = c00 * r, (c * h - b * k) * r, (b * f - c * e) * r
    i10, i11, i12 = c01 * r, (a * k - c * g) * r, (c * d - a * f) * r
    i20, i21, i22 = c02 * r, (b * g - a * h) * r, (a * e - b * d) * r
    # velocity: 1 / |J e_a|_inf (column a of J); worst 1 / max row norm
    out_v[0] = 1.0 / max(abs(a), abs(d), abs(g))
    out_v[1] = 1.0 / max(abs(b), abs(e), abs(h))
    out_v[2] = 1.0
    out_v[3] = 1.0 / np.sqrt(max(a * a + b * b + 1.0, d * d + e * e + 1.0, g * g + h * h + 1.0))
    # force: 1 / |J^-T e_a|_inf = 1 / max_i |Ji[a, i]|; worst 1 / max column norm of Ji
    out_f[0] = 1.0 / max(abs(i00), abs(i01), abs(i02))
    out_f[1] = 1.0 / max(abs(i10), abs(i11), abs(i12))
    out_f[2] = 1.0 / max(abs(i20), abs(i21), abs(i22))
    out_f[3] = 1.0 / np.sqrt(max(i00 * i00 + i10 * i10 + i20 * i20,
                                 i01 * i01 + i11 * i11 + i21 * i21,
                                 i02 * i02 + i12 * i12 + i22 * i22))
    return K.PATH_OK, cj


def _maps_loop(rp, P, cond_max, codes, conds, vel, frc, lo, hi):
    q = np.empty(3)
    J = np.empty((3, 3))
    lim = np.array([np.tan(rp[K._IMIN]), np.tan(rp[K._IMAX]), np.sin(rp[K._SKEW])])
    for k in range(lo, hi):
        code, cj = _maps_point(rp, P[k], cond_max, q, J, vel[k], frc[k], lim)
        codes[k] = code
        if code == K.PATH_OK:
            conds[k] = cj
        else:
            conds[k] = np.nan
            vel[k, :] = np.nan
            frc[k, :] = np.nan


def _maps_chunks(rp, P, cond_max, codes, conds, vel, frc, nchunk):
    n = P.shape[0]
    for c in _prange(nchunk):
        lo = c * n // nchunk
        hi = (c + 1) * n // nchunk
        _maps_loop(rp, P, cond_max, codes, conds, vel, frc, lo, hi)


if JIT_ENABLED:
    import numba

    _prange = numba.prange
    _cond_rows = numba.njit(cache=True, inline="always")(_cond_rows)
    _clearance_fast = numba.njit(cache=True)(_clearance_fast)
    _maps_point = numba.njit(cache=True, inline="always")(_maps_point)
    _maps_loop = numba.njit(cache=True)(_maps_loop)
    _maps_chunks = numba.njit(cache=True, parallel=True)(_maps_chunks)
else:  # pragma: no cover - the reference implementation
    _prange = range


def _maps_kernel(rp, P, cond_max):
    """Per point: code, cond(J), and the capabilities (docs/workspace.md),
    compiled and split over the cores.

    Returns codes (N,), cond (N,), vel (N, 4), force (N, 4): columns X, Y, Z
    and the worst direction. vel[:, a] = 1 / |J e_a|_inf (platform speed per
    unit actuator speed along e_a); worst 1 / max_i |J_i|_2. force[:, a] =
    1 / |J^-T e_a|_inf (platform force per unit actuator force); worst
    1 / max_i |(J^-1)_{:, i}|_2.
    """
    if rp.shape[0] < len(PACK_FIELDS):
        raise WorkspaceError("the workspace maps need RobotParams.packed_workspace")
    n = P.shape[0]
    codes = np.empty(n, dtype=np.int64)
    conds = np.empty(n)
    vel = np.empty((n, 4))
    frc = np.empty((n, 4))
    if n < 100_000:  # a thread launch costs more than the work
        _maps_loop(rp, P, float(cond_max), codes, conds, vel, frc, 0, n)
    else:
        _maps_chunks(rp, P, float(cond_max), codes, conds, vel, frc, 64)
    return codes, conds, vel, frc


def evaluate_points(robot: RobotParams, P, cond_max: float = COND_MAX):
    """Workspace test and capability maps at points P (N, 3), m (compiled).

    Returns
    -------
    codes : (N,) int, 0 where the point is in the workspace, else the
        ``lindelta._kernels.PATH_*`` code of the first failed test
    cond : (N,) cond(J) (NaN outside)
    vel : (N, 4) platform speed per unit actuator speed, (m/s)/(m/s), along
        X, Y, Z and in the worst direction (NaN outside)
    force : (N, 4) platform force per unit actuator force, N/N, likewise
    """
    P = np.ascontiguousarray(P, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3:
        raise WorkspaceError(f"points must have shape (N, 3), got {P.shape}")
    return _maps_kernel(robot.packed_workspace, P, float(cond_max))


def _xy_box(robot: RobotParams):
    """(x_lo, x_hi, y_lo, y_hi) of a box holding every reachable XY: the
    intersection of the three discs of radius L about the sphere centres
    R e_i (found on their boundary circles, 3600 points each)."""
    th = np.linspace(0.0, 2 * np.pi, 3600, endpoint=False)
    ctr = robot.R * robot.e[:, :2]
    pts = np.concatenate([c + robot.L * np.stack([np.cos(th), np.sin(th)], 1) for c in ctr])
    d = np.linalg.norm(pts[:, None, :] - ctr[None, :, :], axis=2)
    inside = (d <= robot.L * (1 + 1e-9)).all(axis=1)
    P = pts[inside]
    step = 2 * np.pi / 3600 * robot.L  # boundary sampling error
    return (P[:, 0].min() - step, P[:, 0].max() + step, P[:, 1].min() - step,
            P[:, 1].max() + step)


def _xy_bound(robot: RobotParams) -> float:
    """Radius of a disc about the axis that holds every workspace point."""
    x0, x1, y0, y1 = _xy_box(robot)
    return float(max(abs(x0), abs(x1), abs(y0), abs(y1)) * math.sqrt(2.0))


def grid_points(robot: RobotParams, n: int = 1_000_000):
    """A regular grid over the box that holds the workspace, about n points.

    The box: the XY box of the intersection of the three reach discs
    (:func:`_xy_box`) times [z_min, z_max]; the points are the centres of
    cells as close to cubes as the box allows.

    Returns (P (N, 3) m, axes (x, y, z) 1-D arrays m, cell volume m^3).
    """
    x0, x1, y0, y1 = _xy_box(robot)
    h = robot.z_max - robot.z_min
    # cells as cubic as the box allows: nx * ny * nz ~ n
    step = ((x1 - x0) * (y1 - y0) * h / n) ** (1.0 / 3.0)
    nz = max(int(round(h / step)), 4)
    if h / step < 4:
        # a thin box (z_max - z_min small against its width): 4 layers, and
        # XY cells coarser than cubes, so that the total stays about n (with
        # cubic cells a z range of 1e-8 m asked for 3.6e9 points)
        step = math.sqrt((x1 - x0) * (y1 - y0) * nz / n)
    nx = max(int(round((x1 - x0) / step)), 8)
    ny = max(int(round((y1 - y0) / step)), 8)
    total = nx * ny * nz
    if total > 2 * n + 4096:
        raise WorkspaceError(
            f"the workspace grid would have {nx} x {ny} x {nz} = {total:.3g} points (about "
            f"{total * GRID_BYTES_PER_POINT / 2 ** 30:.3g} GiB), more than twice the {n} asked for")
    # cell centres: the volume is the number of cells inside times dv
    dx, dy, dz = (x1 - x0) / nx, (y1 - y0) / ny, h / nz
    x = x0 + dx * (np.arange(nx) + 0.5)
    y = y0 + dy * (np.arange(ny) + 0.5)
    z = robot.z_min + dz * (np.arange(nz) + 0.5)
    X, Y, Z = np.meshgrid(x, y, z, indexing="ij")
    P = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
    return P, (x, y, z), dx * dy * dz


#: memory of one grid point in :func:`analyse` (points, maps, codes), bytes
GRID_BYTES_PER_POINT = 200


def _codes(robot, P, cond_max):
    return _maps_kernel(robot.packed_workspace, np.ascontiguousarray(P), cond_max)[0]


def _disc_radii(robot: RobotParams, z, cond_max: float, n_ang: int = 360, n_rad: int = 201,
                r_max: float | None = None) -> np.ndarray:
    """Largest radius r(z) of the disc about the Z axis at each height z (n,)
    whose every point (checked on n_ang rays) is in the workspace.

    The workspace along a ray from the axis is not always an interval, so
    each ray is first sampled at n_rad radii; the disc ends before the
    nearest failing sample, and that radius is then bisected to 1e-6 m (all
    heights at once, one compiled call per halving)."""
    z = np.atleast_1d(np.asarray(z, dtype=float))
    r_max = _xy_bound(robot) if r_max is None else r_max
    ang = np.linspace(0.0, 2 * np.pi, n_ang, endpoint=False)
    c, s = np.cos(ang), np.sin(ang)
    rad = np.linspace(0.0, r_max, n_rad)
    X = (c[:, None] * rad[None, :]).ravel()
    Y = (s[:, None] * rad[None, :]).ravel()
    P = np.column_stack([np.tile(X, z.size), np.tile(Y, z.size), np.repeat(z, X.size)])
    ok = (_codes(robot, P, float(cond_max)) == K.PATH_OK).reshape(z.size, n_ang, n_rad)
    out = np.zeros(z.size)
    first = np.where(ok.all(axis=2), n_rad, np.argmin(ok, axis=2))   # (nz, n_ang)
    kmin = first.min(axis=1)
    centre_ok = ok[:, :, 0].all(axis=1)
    todo = centre_ok & (kmin < n_rad) & (kmin > 0)
    out[centre_ok & (kmin >= n_rad)] = r_max
    lo = np.where(todo, rad[np.maximum(kmin - 1, 0)], 0.0)
    hi = np.where(todo, rad[np.minimum(kmin, n_rad - 1)], 0.0)
    idx = np.where(todo)[0]
    for _ in range(40):
        if idx.size == 0 or (hi[idx] - lo[idx]).max() < 1e-6:
            break
        mid = 0.5 * (lo[idx] + hi[idx])
        Pm = np.column_stack([(mid[:, None] * c[None, :]).ravel(),
                              (mid[:, None] * s[None, :]).ravel(), np.repeat(z[idx], n_ang)])
        good = (_codes(robot, Pm, float(cond_max)) == K.PATH_OK).reshape(idx.size, n_ang).all(1)
        lo[idx] = np.where(good, mid, lo[idx])
        hi[idx] = np.where(good, hi[idx], mid)
    out[todo] = lo[todo]
    return out


def inscribed_cylinder(robot: RobotParams, cond_max: float = COND_MAX, n_z: int = 41):
    """Largest vertical cylinder (axis along the rails, on the robot's axis)
    inside the workspace, by volume.

    The disc radius r(z) is found at n_z heights (:func:`_disc_radii`;
    once, without a rail stroke: then only the z limits depend on z);
    the cylinder of radius r and height h maximises pi r^2 h over the runs of
    heights with r(z) >= r.

    Returns
    -------
    dict: radius_m, height_m, z_low_m, z_high_m, volume_m3, and the profile
    z_m (n_z,), radius_profile_m (n_z,).
    """
    z = np.linspace(robot.z_min, robot.z_max, n_z)
    r_max = _xy_bound(robot)
    if robot.q_min is None and robot.q_max is None:
        # without a stroke every test but the z limits depends on x, y only
        r = np.full(n_z, _disc_radii(robot, 0.5 * (robot.z_min + robot.z_max), cond_max,
                                     r_max=r_max)[0])
    else:
        r = _disc_radii(robot, z, cond_max, n_ang=180, n_rad=101, r_max=r_max)
    best = (0.0, 0.0, z[0], z[0])
    dz = z[1] - z[0]
    for cand in np.unique(r[r > 0]):
        okz = r >= cand
        # longest run of consecutive heights
        run = 0
        for k in range(n_z + 1):
            if k < n_z and okz[k]:
                run += 1
                continue
            if run:
                h = (run - 1) * dz
                vol = math.pi * cand ** 2 * h
                if vol > math.pi * best[0] ** 2 * best[1] or (h == 0 and best[1] == 0
                                                             and cand > best[0]):
                    best = (cand, h, z[k - run], z[k - 1])
            run = 0
    rad, h, zl, zh = best
    return {"radius_m": float(rad), "height_m": float(h), "z_low_m": float(zl),
            "z_high_m": float(zh), "volume_m3": float(math.pi * rad ** 2 * h),
            "z_m": z.tolist(), "radius_profile_m": r.tolist()}


class WorkspaceMaps:
    """The workspace of one robot on a grid (:func:`analyse`).

    Attributes
    ----------
    robot : RobotParams
    axes : (x (nx,), y (ny,), z (nz,)) m
    codes : (nx, ny, nz) int, 0 inside
    cond, vel, force : (nx, ny, nz[, 4]) maps (NaN outside); see
        :func:`evaluate_points`
    summary : dict of the numbers (volume, cylinder, extent, map ranges)
    """

    def __init__(self, robot, axes, codes, cond, vel, force, summary):
        self.robot, self.axes, self.codes = robot, axes, codes
        self.cond, self.vel, self.force, self.summary = cond, vel, force, summary

    @property
    def inside(self) -> np.ndarray:
        return self.codes == K.PATH_OK


_CODE_NAMES = {
    K.PATH_OK: "inside", K.PATH_NONFINITE: "not finite", K.PATH_Z_LIMITS: "z limits",
    K.PATH_UNREACHABLE: "out of reach", K.PATH_SINGULAR: "cond(J) > limit",
    K.PATH_FAR: "too far (units)", K.PATH_STROKE: "rail stroke",
    K.PATH_INCLINE: "joint incline", K.PATH_SKEW: "joint skew",
    K.PATH_ROD_RAIL: "rod-rail clearance", K.PATH_PLATFORM_RAIL: "platform-rail clearance",
    K.PATH_RAIL_BETWEEN: "rail between rods",
}


def cond_range(robot: RobotParams, P, shape, codes, cond, cond_max: float = COND_MAX,
               n_pairs: int = 4000, n_starts: int = 5) -> dict:
    """The range of cond(J) over the workspace, refined beyond the grid.

    The grid's largest cond(J) sits on the workspace's boundary, where cond
    grows towards the limit it may not pass (cond_max) or towards another
    limit: a grid value is only a sample (71 on a million points of the
    paper's robot, where random points find up to 99.9; the bound is 100). So
    between each of the ``n_pairs`` boundary cells of largest cond(J) (a
    point inside with a grid neighbour outside, along x, y or z) and that
    neighbour, the boundary is found by bisection (40 halvings) and cond(J)
    taken at its last point inside; the smallest cond(J), inside, is refined
    by a Nelder-Mead search from the ``n_starts`` smallest grid values.

    Returns min, max (refined), grid_min, grid_max, upper_bound (cond_max:
    every point of the workspace has cond(J) <= it, by definition) and how
    the refinement was made.
    """
    from scipy.optimize import minimize

    C = np.where(codes == K.PATH_OK, cond, np.nan).reshape(shape)
    inside = np.isfinite(C)
    Pg = P.reshape(shape + (3,))
    pin, cin, pout = [], [], []
    for ax in range(3):              # neighbours along x, y, z, in both directions
        for a_sl, b_sl in ((slice(0, -1), slice(1, None)), (slice(1, None), slice(0, -1))):
            ia = tuple(a_sl if k == ax else slice(None) for k in range(3))
            ib = tuple(b_sl if k == ax else slice(None) for k in range(3))
            edge = inside[ia] & ~inside[ib]
            pin.append(Pg[ia][edge])
            cin.append(C[ia][edge])
            pout.append(Pg[ib][edge])
    pin, cin, pout = np.concatenate(pin), np.concatenate(cin), np.concatenate(pout)
    grid_max = float(np.nanmax(C))
    grid_min = float(np.nanmin(C))
    top = np.argsort(-cin)[:n_pairs]
    lo, hi = pin[top].copy(), pout[top].copy()
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        ok = evaluate_points(robot, mid, cond_max)[0] == K.PATH_OK
        lo[ok], hi[~ok] = mid[ok], mid[~ok]
    cb = evaluate_points(robot, lo, cond_max)[1] if lo.shape[0] else np.zeros(0)
    cmax = float(max(grid_max, np.nanmax(cb))) if cb.size else grid_max

    def f(x):
        c = evaluate_points(robot, np.asarray(x, float)[None, :], cond_max)[1][0]
        return c if np.isfinite(c) else 1e9        # outside: never the minimum

    flat = np.where(inside.ravel())[0]
    starts = flat[np.argsort(C.ravel()[flat])[:n_starts]]
    cell = [float(a[1] - a[0]) if a.size > 1 else 1e-3
            for a in (Pg[:, 0, 0, 0], Pg[0, :, 0, 1], Pg[0, 0, :, 2])]
    cmin = grid_min
    for k in starts:                 # a first simplex of one grid cell
        simplex = P[k] + np.vstack([np.zeros(3), np.diag(cell)])
        r = minimize(f, P[k], method="Nelder-Mead",
                     options={"xatol": 1e-9, "fatol": 1e-12, "maxiter": 2000,
                              "initial_simplex": simplex})
        cmin = min(cmin, float(r.fun))
    return {"min": cmin, "max": cmax, "grid_min": grid_min, "grid_max": grid_max,
            "upper_bound": float(cond_max),
            "refinement": f"max: bisection to the boundary between the {min(n_pairs, cin.size)} "
                          f"boundary cells of largest cond(J) and their outside neighbours (40 "
                          f"halvings); min: Nelder-Mead from the {len(starts)} smallest grid "
                          f"values; every workspace point has cond(J) <= upper_bound by "
                          f"definition"}


def analyse(robot: RobotParams, n_points: int = 1_000_000, cond_max: float = COND_MAX,
            n_z_cylinder: int = 41) -> WorkspaceMaps:
    """Workspace numbers and maps of a robot on a grid of about ``n_points``.

    Returns a :class:`WorkspaceMaps`; its ``summary`` holds

    * ``volume_m3``: reachable volume (grid cells inside times the cell volume);
    * ``cylinder``: the largest inscribed vertical cylinder
      (:func:`inscribed_cylinder`);
    * ``extent_m``: min and max of x, y, z over the points inside;
    * ``cond``, ``velocity``, ``force``: min / median / max of the maps over
      the points inside (velocity and force: per unit actuator speed or
      force, in the worst direction and along X, Y, Z);
    * ``excluded``: how many grid points each test excluded;
    * ``grid``: its size and step, the evaluation time (``evaluation_s``)
      and, apart from it, numba's compile time in this call (``compile_s``:
      0 once the cache is warm).
    """
    if not isinstance(robot, RobotParams):
        raise WorkspaceError(f"robot must be a RobotParams, got {type(robot).__name__}")
    from ._jit import compile_seconds

    c_start = compile_seconds()
    P, axes, dv = grid_points(robot, n_points)
    c0, t0 = compile_seconds(), time.perf_counter()
    codes, cond, vel, frc = evaluate_points(robot, P, cond_max)
    # numba's compile on a first run after installation is not evaluation
    t_eval = time.perf_counter() - t0 - (compile_seconds() - c0)
    shape = tuple(a.size for a in axes)
    inside = codes == K.PATH_OK
    n_in = int(inside.sum())
    if n_in == 0:
        raise WorkspaceError("no grid point is in the workspace: check the robot's limits "
                             "(z_min, z_max, stroke, joint ranges, rail_radius)")
    Pin = P[inside]
    cyl = inscribed_cylinder(robot, cond_max, n_z_cylinder)
    t_compile = compile_seconds() - c_start

    def stats(v):
        v = v[np.isfinite(v)]
        return {"min": float(v.min()), "median": float(np.median(v)), "max": float(v.max())}

    names = ("x", "y", "z", "worst")
    summary = {
        "volume_m3": float(n_in * dv),
        "cylinder": {k: v for k, v in cyl.items() if not k.endswith("profile_m") and k != "z_m"},
        "cylinder_profile": {"z_m": cyl["z_m"], "radius_m": cyl["radius_profile_m"]},
        "extent_m": {ax: [float(Pin[:, k].min()), float(Pin[:, k].max())]
                     for k, ax in enumerate("xyz")},
        "cond": {**stats(cond[inside]), **cond_range(robot, P, shape, codes, cond, cond_max)},
        "velocity_per_actuator_speed": {nm: stats(vel[inside, k]) for k, nm in enumerate(names)},
        "force_per_actuator_force": {nm: stats(frc[inside, k]) for k, nm in enumerate(names)},
        "excluded": {_CODE_NAMES.get(int(c), str(c)): int((codes == c).sum())
                     for c in np.unique(codes) if c != K.PATH_OK},
        "grid": {"points": int(P.shape[0]), "shape": list(shape),
                 "step_m": [float(a[1] - a[0]) for a in axes], "inside": n_in,
                 "evaluation_s": t_eval, "compile_s": t_compile},
        "cond_max": float(cond_max),
    }
    return WorkspaceMaps(robot, axes, codes.reshape(shape), cond.reshape(shape),
                         vel.reshape(shape + (4,)), frc.reshape(shape + (4,)), summary)


# --------------------------------------------------------------------------- #
# figures


def _up_axis(robot: RobotParams) -> np.ndarray:
    g = robot.g
    n = np.linalg.norm(g)
    return -g / n if n > 0 else np.array([0.0, 0.0, 1.0])


def _gravity_text(robot) -> str:
    """How the XZ slice stands against gravity, for its title."""
    g = np.asarray(robot.gravity, dtype=float)
    n = np.linalg.norm(g)
    if n == 0:
        return "no gravity"
    u = g / n
    where = f"gravity ({', '.join(f'{v:g}' for v in g)}) m/s^2"
    if abs(u[2]) > 0.999:
        return where + ", drawn down"
    if abs(u[1]) > 0.999:
        return where + ", across the slice (a horizontal slice)"
    if abs(u[1]) < 1e-3:
        return where + ", in the slice's plane"
    return where + ", oblique to the slice"


def plot(maps: WorkspaceMaps, out_dir, files=None):
    """Figures of a workspace: XY and XZ slices of the maps, a 3-D view.

    Writes ``workspace_xy.png`` (slice at the cylinder's mid height),
    ``workspace_xz.png`` (slice y = 0) and ``workspace_3d.png`` (the points
    inside with the rails drawn, oriented so that gravity points down).
    ``files(name)`` gives each output path (default: ``out_dir / name``).
    Returns the list of paths.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from pathlib import Path

    from .io import atomic_savefig

    robot = maps.robot
    files = files or (lambda name: Path(out_dir) / name)
    x, y, z = maps.axes
    cyl = maps.summary["cylinder"]
    z_mid = 0.5 * (cyl["z_low_m"] + cyl["z_high_m"]) if cyl["height_m"] > 0 else \
        0.5 * (robot.z_min + robot.z_max)
    kz = int(np.argmin(abs(z - z_mid)))
    ky = int(np.argmin(abs(y)))
    rails = robot.a * robot.e[:, :2]
    panels = [("cond(J)", maps.cond, "viridis", None),
              ("velocity capability, worst direction\n(m/s per m/s of actuator speed)",
               maps.vel[..., 3], "plasma", None),
              ("force capability, worst direction\n(N per N of actuator force)",
               maps.force[..., 3], "magma", None)]
    paths = []
    # XY slice
    fig, axs = plt.subplots(1, 3, figsize=(15, 4.8), constrained_layout=True)
    for ax, (title, arr, cmap, _) in zip(axs, panels):
        im = ax.pcolormesh(x * 1e3, y * 1e3, arr[:, :, kz].T, cmap=cmap, shading="nearest")
        fig.colorbar(im, ax=ax)
        ax.plot(rails[:, 0] * 1e3, rails[:, 1] * 1e3, "ks", ms=7, label="rails")
        for i in range(3):
            ax.annotate(f"rail {i + 1}", rails[i] * 1e3, textcoords="offset points",
                        xytext=(6, 6), fontsize=8)
        if cyl["radius_m"] > 0:
            th = np.linspace(0, 2 * np.pi, 200)
            ax.plot(cyl["radius_m"] * 1e3 * np.cos(th), cyl["radius_m"] * 1e3 * np.sin(th),
                    "w--", lw=1, label=f"inscribed cylinder r = {cyl['radius_m'] * 1e3:.1f} mm")
        ax.set_aspect("equal")
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        ax.set_title(title, fontsize=10)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), fontsize=7, ncol=2,
                  frameon=False)
    fig.suptitle(f"Workspace, XY slice at z = {z[kz] * 1e3:.1f} mm "
                 f"(white: outside the workspace)")
    paths.append(atomic_savefig(fig, files("workspace_xy.png"), dpi=110))
    plt.close(fig)
    # XZ slice, sized to its aspect (the slice is often much wider than tall),
    # with the rails projected onto it and "up" against gravity
    q_range = joint_ranges(robot)[0]
    rx = robot.a * robot.e[:, 0]
    x_lo = min(x[0], rx.min() - 0.05 * robot.a)
    x_hi = max(x[-1], rx.max() + 0.05 * robot.a)
    aspect = (z[-1] - z[0]) / (x_hi - x_lo)
    panel_w = 4.4
    fig, axs = plt.subplots(1, 3, figsize=(3 * panel_w + 2.4,
                                           max(2.0, 0.85 * panel_w * aspect) + 1.5),
                            constrained_layout=True)
    fig.get_layout_engine().set(wspace=0.12)
    up = _up_axis(robot) if np.linalg.norm(robot.g) > 0 else np.array([0.0, 0.0, 1.0])
    for ax, (title, arr, cmap, _) in zip(axs, panels):
        im = ax.pcolormesh(x * 1e3, z * 1e3, arr[:, ky, :].T, cmap=cmap, shading="nearest")
        # the colour bar as tall as the (equal-aspect) panel, not as its cell
        fig.colorbar(im, cax=ax.inset_axes([1.03, 0.0, 0.04, 1.0]))
        for i in range(3):
            lo, hi = max(q_range[i, 0], z[0]), z[-1]
            ax.plot([rx[i] * 1e3] * 2, [lo * 1e3, hi * 1e3], color="0.45", ls="--", lw=1.2)
            ax.annotate(f"rail {i + 1}\ny = {robot.a * robot.e[i, 1] * 1e3:.0f}",
                        (rx[i] * 1e3, hi * 1e3), textcoords="offset points", xytext=(0, 3),
                        ha="center", va="bottom", fontsize=7, color="0.3")
        ax.set_xlim(x_lo * 1e3, x_hi * 1e3)
        ax.set_aspect("equal")
        if up[2] < -0.9:  # the robot hangs: draw +z downwards, gravity down
            ax.invert_yaxis()
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("z (mm, along the rails)")
        ax.set_title(title, fontsize=10, pad=22)
    g_text = _gravity_text(robot)
    fig.suptitle(f"Workspace, XZ slice at y = {y[ky] * 1e3:.1f} mm (white: outside; dashed: "
                 f"the rails, projected onto it, with their y in mm); {g_text}")
    paths.append(atomic_savefig(fig, files("workspace_xz.png"), dpi=110))
    plt.close(fig)
    # 3-D view, gravity down
    paths.append(_plot_3d(maps, files("workspace_3d.png")))
    return paths


def _plot_3d(maps: WorkspaceMaps, path):
    import matplotlib.pyplot as plt

    from .io import atomic_savefig

    robot = maps.robot
    x, y, z = maps.axes
    inside = maps.inside
    # boundary cells only (inside with an outside neighbour), subsampled
    pad = np.pad(inside, 1, constant_values=False)
    interior = inside.copy()
    for ax_ in range(3):
        for sh in (-1, 1):
            interior &= np.roll(pad, sh, axis=ax_)[1:-1, 1:-1, 1:-1]
    shell = inside & ~interior
    idx = np.argwhere(shell)
    rng = np.random.default_rng(0)
    if idx.shape[0] > 6000:
        idx = idx[rng.choice(idx.shape[0], 6000, replace=False)]
    P = np.stack([x[idx[:, 0]], y[idx[:, 1]], z[idx[:, 2]]], axis=1)
    c = maps.cond[idx[:, 0], idx[:, 1], idx[:, 2]]
    # view frame: the robot's "up" (against gravity) is drawn up
    up = _up_axis(robot)
    ref = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    h1 = ref - up * (ref @ up)
    h1 /= np.linalg.norm(h1)
    h2 = np.cross(up, h1)
    Rv = np.stack([h1, h2, up])          # rows: screen x, y, z (up)

    def view(pts):
        return np.asarray(pts) @ Rv.T

    fig = plt.figure(figsize=(8, 7.5))
    ax = fig.add_subplot(projection="3d")
    V = view(P) * 1e3
    sc = ax.scatter(V[:, 0], V[:, 1], V[:, 2], c=c, s=2, cmap="viridis", alpha=0.5)
    fig.colorbar(sc, ax=ax, shrink=0.6, label="cond(J) on the workspace boundary")
    q_range, _, _, _ = joint_ranges(robot)      # (3, 2): each rail's stroke
    given = robot.q_min is not None or robot.q_max is not None
    for i in range(3):
        A = robot.a * robot.e[i]
        top = max(q_range[i, 1], robot.z_max)
        seg = view(np.array([[A[0], A[1], q_range[i, 0]], [A[0], A[1], top]])) * 1e3
        ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color="0.6", lw=2,
                label="rail" if i == 0 else None)
        if given:  # the carriage travel of this rail, thick
            st = view(np.array([[A[0], A[1], q_range[i, 0]], [A[0], A[1], q_range[i, 1]]])) * 1e3
            ax.plot(st[:, 0], st[:, 1], st[:, 2], color="0.15", lw=5,
                    label="rail stroke (q_min .. q_max)" if i == 0 else None)
        ax.text(*seg[1], f"rail {i + 1}", fontsize=8)
    # the robot at the rest pose
    p0, q0 = _rest_pose(robot)
    for i in range(3):
        C = robot.a * robot.e[i] - robot.c * robot.e[i] + np.array([0, 0, q0[i]])
        D = p0 + robot.d * robot.e[i]
        seg = view(np.array([C, D])) * 1e3
        ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color="tab:orange", lw=2)
    g = robot.g
    if np.linalg.norm(g) > 0:
        base = view(p0) * 1e3
        L = robot.L * 1e3 * 0.4
        ax.quiver(base[0], base[1], base[2], 0, 0, -L, color="tab:red", arrow_length_ratio=0.2)
        ax.text(base[0], base[1], base[2] - L, f"gravity {tuple(round(v, 2) for v in robot.gravity)}",
                color="tab:red", fontsize=8)
    lab = {0: "x", 1: "y", 2: "z"}

    def axis_name(v):
        k = int(np.argmax(abs(v)))
        return f"{'-' if v[k] < 0 else ''}{lab[k]}" if abs(v[k]) > 0.99 else "oblique"

    ax.set_xlabel(f"{axis_name(h1)} (mm)")
    ax.set_ylabel(f"{axis_name(h2)} (mm)")
    ax.set_zlabel(f"{axis_name(up)} (mm, up)")
    try:
        low = view(np.array([[0, 0, q_range[:, 0].min()]])) * 1e3
        ax.set_box_aspect(np.ptp(np.vstack([V, low]), axis=0))
    except (AttributeError, ValueError):
        pass
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title("Workspace boundary, rails and the robot at rest (gravity down)")
    path = atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------- #
# command line


def run(args) -> int:
    """Run ``lindelta workspace``; returns the exit status."""
    from . import __version__
    from ._util import jsonable
    from .cycle import read_robot_file
    from .io import OutputDir, atomic_write_json

    if not 1000 <= args.points <= 20_000_000:
        raise ConfigError(f"--points must be in [1000, 2e7], got {args.points}")
    robot, _, _ = read_robot_file(args.config)
    out = OutputDir(args.out, force=args.force)
    names = ["workspace.json", "workspace_xy.png", "workspace_xz.png", "workspace_3d.png"]
    paths = {n: out.file(n) for n in names}
    out.start()
    maps = analyse(robot, args.points)
    plot(maps, args.out, files=lambda n: paths[n])
    doc = {"lindelta_version": __version__, "complete": True, "source": str(args.config),
           "robot": robot.to_dict(), "workspace": maps.summary}
    atomic_write_json(paths["workspace.json"], jsonable(doc, nonfinite="none"))
    out.finish()
    s = maps.summary
    cyl = s["cylinder"]
    print(f"reachable volume {s['volume_m3'] * 1e3:.4g} L; largest vertical cylinder "
          f"r = {cyl['radius_m'] * 1e3:.1f} mm, h = {cyl['height_m'] * 1e3:.1f} mm "
          f"(z {cyl['z_low_m'] * 1e3:.1f} .. {cyl['z_high_m'] * 1e3:.1f} mm); "
          f"cond(J) {s['cond']['min']:.3g} .. {s['cond']['max']:.3g}; written to {args.out}")
    return 0
