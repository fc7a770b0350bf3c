"""Time-optimal timing of a path under actuator force and speed limits.

Given a task-space path p(s) (:class:`~lindelta.motion.paths.BlendedPath`),
its joint-space image q(s) = IK(p(s)) has q' = J p' and q'' = J p'' + h(p, p')
(``lindelta.kinematics``: the Jacobian and the acceleration bias with pd =
p'). Along the path, with x = sd^2 and u = sdd, the exact rigid-rod model
f = M(q) qdd + c(q, qd) + G(q) becomes linear in (u, x) (c is quadratic in
qd):

    f(s) = a(s) u + b(s) x + g(s),   a = M q',  b = M q'' + c(q, q'),  g = G,

and the speed limits become x <= (v_max,i / |q'_i(s)|)^2. Minimising the
time integral of 1 / sqrt(x) under |f_i| <= f_max,i is the classic
time-optimal path parametrisation; we use toppra (reachability analysis on a
grid, the field's standard library, robust at the switching points where
the numerical integration of the older methods fails) with the
"interpolation" discretisation: the constraint at grid point i holds with
the segment's u at both ends of segment [s_i, s_(i+1)], so the forces stay
within the limits across each segment to O(ds^2). ``docs/planning.md``
derives the terms and reports the checks (tests/test_timing.py): forces
recomputed from the exact model within the limits to 0.1 %, a limit active
at every instant to 1 %, the time within 2 % of a CasADi direct
collocation, the timed path played on MuJoCo under CTC within the limit
plus 2 %.
"""

from __future__ import annotations

import numpy as np

from .. import _kernels as K
from .._jit import kernel
from ..dynamics import RigidRodModel
from ..errors import ParameterError, WorkspaceError
from ..params import RobotParams


def _limit3(value, name) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (3,)).astype(float)
    if not (np.isfinite(arr).all() and (arr > 0).all()):
        raise ParameterError(f"{name} must be > 0 and finite (one value or three), got {value!r}",
                             keys=name)
    return arr


def joint_path(robot: RobotParams, path, s):
    """q(s), q'(s), q''(s) of a task-space path, each (N, 3) (m, m/m, 1/m).

    q = IK(p), q' = J p', q'' = J p'' + h(p, p') (compiled
    :func:`lindelta._kernels.joint_ref_batch` with pd = p', pdd = p'')."""
    p, d1, d2 = path(np.atleast_1d(np.asarray(s, dtype=float)))
    q, q1, q2, k = K.joint_ref_batch(robot.packed, np.ascontiguousarray(p),
                                     np.ascontiguousarray(d1), np.ascontiguousarray(d2))
    if k >= 0:
        raise WorkspaceError(f"the path leaves the workspace at s = {float(np.atleast_1d(s)[k]):.6g} "
                             f"m, p = {p[k].tolist()} m")
    return q, q1, q2


@kernel
def _path_dyn_batch(rp, coef, q, q1, q2):
    n = q.shape[0]
    a = np.empty((n, 3))
    b = np.empty((n, 3))
    g = np.empty((n, 3))
    for k in range(n):
        M, c, G, p, pd, st = K.terms(rp, coef, q[k], q1[k])
        if st != K.OK:
            return a, b, g, k
        for i in range(3):
            a[k, i] = M[i, 0] * q1[k, 0] + M[i, 1] * q1[k, 1] + M[i, 2] * q1[k, 2]
            b[k, i] = M[i, 0] * q2[k, 0] + M[i, 1] * q2[k, 1] + M[i, 2] * q2[k, 2] + c[i]
            g[k, i] = G[i]
    return a, b, g, -1


def path_dynamics(model, q, q1, q2):
    """a(s), b(s), g(s) (each (N, 3)) of f = a u + b x + g along a joint path:
    a = M q', b = M q'' + c(q, q'), g = G (compiled)."""
    a, b, g, k = _path_dyn_batch(model.robot.packed, model.coef, np.ascontiguousarray(q),
                                 np.ascontiguousarray(q1), np.ascontiguousarray(q2))
    if k >= 0:
        raise WorkspaceError(f"singular configuration on the path at q = {q[k].tolist()}")
    return a, b, g


class _ToppraPath:
    """A task-space path as toppra's geometric path in joint space."""

    def __init__(self, robot, path):
        import toppra

        self.robot, self.path = robot, path
        self._base = toppra.interpolator.AbstractGeometricPath

    def __call__(self, ss, order=0):
        single = np.ndim(ss) == 0
        q, q1, q2 = joint_path(self.robot, self.path, np.atleast_1d(ss))
        out = (q, q1, q2)[order]
        return out[0] if single else out

    @property
    def dof(self):
        return 3

    @property
    def path_interval(self):
        return np.array([0.0, self.path.length])

    @property
    def waypoints(self):
        return None


class TimedPath:
    """A path with its time-optimal timing: a trajectory (``evaluate(t) ->
    (p, pd, pdd)``, each (N, 3)) at rest at both ends.

    Attributes
    ----------
    s, sd : (n,) grid of path positions (m) and path speeds (m/s)
    t_grid : (n,) times at the grid points, s
    u : (n - 1,) path acceleration on each segment, m/s^2
    duration : float, s
    f_max, v_max : (3,) the limits, N and m/s
    """

    def __init__(self, path, s, sd, f_max, v_max, meta=None):
        self.path = path
        self.s = np.asarray(s, dtype=float)
        self.sd = np.maximum(np.asarray(sd, dtype=float), 0.0)
        x = self.sd ** 2
        ds = np.diff(self.s)
        self.u = (x[1:] - x[:-1]) / (2.0 * ds)
        v_sum = self.sd[1:] + self.sd[:-1]
        if (v_sum <= 0).any():
            k = int(np.argmax(v_sum <= 0))
            raise WorkspaceError(f"the timed path stops inside the path at s = {self.s[k]:.4g} m "
                                 f"(the limits allow no motion there)")
        dt = 2.0 * ds / v_sum
        self.t_grid = np.concatenate([[0.0], np.cumsum(dt)])
        self.duration = float(self.t_grid[-1])
        self.f_max, self.v_max = f_max, v_max
        self.meta = meta or {}

    def path_state(self, t):
        """(s, sd, sdd) at times t (N,): constant u on each segment."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        k = np.clip(np.searchsorted(self.t_grid, t, side="right") - 1, 0, self.u.size - 1)
        tau = t - self.t_grid[k]
        u = self.u[k]
        sd = np.maximum(self.sd[k] + u * tau, 0.0)
        s = np.minimum(self.s[k] + self.sd[k] * tau + 0.5 * u * tau ** 2, self.s[k + 1])
        return s, sd, u

    def evaluate(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        s, sd, sdd = self.path_state(t)
        p, d1, d2 = self.path(s)
        pd = d1 * sd[:, None]
        pdd = d2 * (sd ** 2)[:, None] + d1 * sdd[:, None]
        rest = (t < 0.0) | (t > self.duration)
        pd[rest] = 0.0
        pdd[rest] = 0.0
        return p, pd, pdd


@kernel(inline=True)
def _u_interval(a, b, g, a1, b1, g1, ds, x, F, kmax):
    """Interval [lo, hi] of u at stage i given x: the forces at s_i
    (a u + b x + g) and at s_(i+1) ((a1 + 2 ds b1) u + b1 x + g1) within
    +-F, and 0 <= x + 2 ds u <= kmax."""
    lo = -x / (2.0 * ds)
    hi = (kmax - x) / (2.0 * ds)
    for j in range(3):
        for e in range(2):
            if e == 0:
                al, r = a[j], b[j] * x + g[j]
            else:
                al, r = a1[j] + 2.0 * ds * b1[j], b1[j] * x + g1[j]
            if abs(al) > 1e-14:
                u1 = (F[j] - r) / al
                u2 = (-F[j] - r) / al
                if al < 0.0:
                    u1, u2 = u2, u1
                lo = max(lo, u2)
                hi = min(hi, u1)
            elif abs(r) > F[j]:
                return 1.0, -1.0
    return lo, hi


@kernel
def _reachability(s, a, b, g, F, xv):
    """Time-optimal x = sd^2 on grid s (n,) by reachability analysis (the
    TOPP-RA algorithm of Pham and Pham 2018, interpolation discretisation),
    rest to rest. a, b, g (n, 3) the path dynamics, F (3,) force limits,
    xv (n,) the speed-limit bound on x. Returns (x (n,), k_fail) with
    k_fail = -1 on success, else the first stage that has no feasible u.
    Backward: the controllable sets [0, K_i] (largest x from which the end
    can be reached at rest), each by bisection on x of the u-interval's
    emptiness (60 halvings); forward: the largest u at each stage."""
    n = s.shape[0]
    K = np.zeros(n)
    for i in range(n - 2, -1, -1):
        ds = s[i + 1] - s[i]
        lo_x, hi_x = 0.0, xv[i]
        if not np.isfinite(hi_x):
            hi_x = 1.0
            for _ in range(200):
                l2, h2 = _u_interval(a[i], b[i], g[i], a[i + 1], b[i + 1], g[i + 1], ds, hi_x,
                                     F, K[i + 1])
                if l2 > h2:
                    break
                hi_x *= 4.0
        l0, h0 = _u_interval(a[i], b[i], g[i], a[i + 1], b[i + 1], g[i + 1], ds, 0.0, F, K[i + 1])
        if l0 > h0 + 1e-12 * (abs(l0) + 1.0):
            return K, i
        l1, h1 = _u_interval(a[i], b[i], g[i], a[i + 1], b[i + 1], g[i + 1], ds, hi_x, F, K[i + 1])
        if l1 <= h1:
            K[i] = hi_x
            continue
        for _ in range(60):
            mid = 0.5 * (lo_x + hi_x)
            lm, hm = _u_interval(a[i], b[i], g[i], a[i + 1], b[i + 1], g[i + 1], ds, mid, F,
                                 K[i + 1])
            if lm <= hm:
                lo_x = mid
            else:
                hi_x = mid
        K[i] = lo_x
    x = np.zeros(n)
    for i in range(n - 1):
        ds = s[i + 1] - s[i]
        lo, hi = _u_interval(a[i], b[i], g[i], a[i + 1], b[i + 1], g[i + 1], ds, x[i], F,
                             K[i + 1])
        u = hi if hi >= lo else min(hi, lo)
        x[i + 1] = min(max(x[i] + 2.0 * ds * u, 0.0), K[i + 1])
    x[n - 1] = 0.0
    return x, -1


def _solve_own(robot, path, grid, model, f_max, v_max):
    q, q1, q2 = joint_path(robot, path, grid)
    a, b, g = path_dynamics(model, q, q1, q2)
    with np.errstate(divide="ignore"):
        xv = np.min((v_max[None, :] / np.abs(q1)) ** 2, axis=1)
    x, k = _reachability(grid, a, b, g, f_max, xv)
    if k >= 0:
        raise WorkspaceError(f"no feasible timing at s = {grid[k]:.4g} m of the path: the force "
                             f"limits cannot hold the robot there (f_max too small)")
    return TimedPath(path, grid, np.sqrt(np.maximum(x, 0.0)), f_max, v_max)


def _force_constraint(model, f_max):
    """toppra's second-order constraint |f| <= f_max with the path dynamics
    computed in one compiled batch (instead of three inverse-dynamics calls
    per grid point)."""
    import toppra.constraint as constraint
    from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate

    class ForceLimit(constraint.SecondOrderConstraint):
        def compute_constraint_params(self, path, gridpoints):
            q, q1, q2 = path(gridpoints), path(gridpoints, 1), path(gridpoints, 2)
            a, b, c = path_dynamics(model, q, q1, q2)
            n = gridpoints.size
            F = np.broadcast_to(np.vstack([np.eye(3), -np.eye(3)]), (n, 6, 3)).copy()
            g = np.broadcast_to(np.concatenate([f_max, f_max]), (n, 6)).copy()
            return canlinear_colloc_to_interpolate(a, b, c, F, g, None, None, gridpoints)

    lim = np.stack([-f_max, f_max], axis=1)
    base = constraint.SecondOrderConstraint.joint_torque_constraint(
        lambda q, qd, qdd: np.zeros(3), lim, np.zeros(3),
        discretization_scheme=constraint.DiscretizationType.Interpolation)
    out = ForceLimit(base.inv_dyn, base.constraint_F, base.constraint_g, 3, None,
                     discretization_scheme=constraint.DiscretizationType.Interpolation)
    return out


def _solve(robot, path, grid, model, f_max, v_max):
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    jp = _ToppraPath(robot, path)
    ct = _force_constraint(model, f_max)
    cv = constraint.JointVelocityConstraint(np.stack([-v_max, v_max], axis=1))
    inst = algo.TOPPRA([cv, ct], jp, gridpoints=grid, solver_wrapper="seidel")
    sdd, sd, _, _ = inst.compute_parameterization(0.0, 0.0, return_data=True)
    if sd is None:
        raise WorkspaceError("toppra found no feasible timing: the force limits cannot hold the "
                             "robot against gravity somewhere on the path (f_max too small)")
    return TimedPath(path, grid, sd, f_max, v_max)


def _segment_use(robot, model, tp, fracs=(0.25, 0.5, 0.75)):
    """Largest and smallest use of the limits inside each segment, each (n - 1,):
    use = max_i max(|f_i| / f_max_i, |qd_i| / v_max_i) at 1/4, 1/2, 3/4 of its time."""
    dt = np.diff(tp.t_grid)
    t = (tp.t_grid[:-1][None, :] + np.asarray(fracs)[:, None] * dt[None, :]).ravel()
    _, qd, _, f = forces_along(robot, tp, t, model)
    use = np.maximum((np.abs(f) / tp.f_max).max(axis=1), (np.abs(qd) / tp.v_max).max(axis=1))
    use = use.reshape(len(fracs), dt.size)
    return use.max(axis=0), use.min(axis=0)


#: the final check of :func:`time_optimal` brings the forces and speeds at
#: its 9 instants per segment to at most this fraction below the limits, a
#: margin for the instants between them (measured: up to 2.5e-6 of the limit
#: between them with no planning margin, tol = 0)
CHECK_MARGIN = 1e-5


def tangent_jumps(path, grid):
    """Where the path's tangent p'(s) jumps between neighbouring grid points:
    a list of (s, turn in degrees, relative jump), empty for a path that is
    C1 on this grid.

    A jump between s_k and s_(k+1) is a change of p' larger than the second
    derivative can explain (4 times ds times the larger |p''| at the two
    points, plus 1e-9 of |p'|): a corner of a polyline, however fine the grid."""
    g = np.asarray(grid, dtype=float)
    _, d1, d2 = path(g)
    jump = np.linalg.norm(np.diff(d1, axis=0), axis=1)
    scale = np.maximum(np.linalg.norm(d1[:-1], axis=1), np.linalg.norm(d1[1:], axis=1))
    curv = np.maximum(np.linalg.norm(d2[:-1], axis=1), np.linalg.norm(d2[1:], axis=1))
    allowed = 4.0 * curv * np.diff(g) + 1e-9 * scale
    out = []
    for k in np.where(jump > allowed)[0]:
        a, b = d1[k], d1[k + 1]
        c = float(a @ b / max(np.linalg.norm(a) * np.linalg.norm(b), 1e-300))
        out.append((float(g[k + 1]), float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))),
                    float(jump[k] / max(scale[k], 1e-300))))
    return out


def _force_scale(G, f, f_max) -> float:
    """The largest lam <= 1 for which G + lam (f - G) lies within +-f_max at
    every checked sample (rows of f (N, 3) with their gravity load G at the
    same path positions, G (N, 3)): a uniform slow-down of the timing
    by 1 / sqrt(lam) scales f - G by lam exactly (f - G is linear in sdd and
    sd^2)."""
    lam = 1.0
    over = np.abs(f) > f_max[None, :]
    if over.any():
        fo, Go, F = f[over], G[over], np.broadcast_to(f_max, f.shape)[over]
        bound = np.sign(fo) * F
        with np.errstate(divide="ignore", invalid="ignore"):
            r = (bound - Go) / (fo - Go)
        lam = float(np.clip(np.nanmin(r), 0.0, 1.0))
    return lam


def time_optimal(robot: RobotParams, path, f_max, v_max, model=None, n_grid: int = 300,
                 method: str = "own",
                 n_blend: int = 80, tol: float = 5e-4, active_tol: float = 0.005,
                 max_refine: int = 6):
    """Minimum-time rest-to-rest timing of ``path`` under |f_i| <= f_max_i and
    |qd_i| <= v_max_i, with the exact rigid-rod model (toppra).

    The grid starts uniform (``n_grid`` points, plus the corners of the
    path's pieces) and is refined where it matters: every segment inside
    which the forces or speeds recomputed from the exact model (at 1/4, 1/2
    and 3/4 of its time) exceed a limit by more than ``tol``, or in which no
    limit is within ``active_tol`` of being reached (the optimum uses a
    limit at every instant; where the active actuator changes quickly, as on
    a blend, a coarse grid cannot follow), is cut in four, and toppra runs again
    (at most ``max_refine`` times; segments shorter than length / 25000 are
    not cut further).

    Parameters
    ----------
    robot : RobotParams (its payload m_load included)
    path : BlendedPath (or any callable s -> (p, p', p'') with ``length``)
    f_max : float or (3,), N, actuator force limits
    v_max : float or (3,), m/s, actuator speed limits
    model : DynamicModel, default RigidRodModel(robot)
    n_grid : int, initial grid points along the path
    n_blend : int, further initial grid points on each blend of the path
    method : "own" (default) or "toppra"
        The same algorithm (reachability analysis, TOPP-RA) either compiled
        here (:func:`_reachability`: about 100x faster, the refinement loop
        stays within milliseconds) or by the toppra library (the reference
        it is tested against).
    tol : float, allowed relative excess between grid points

    The limits are kept, not only approached: the solve uses the force and
    speed limits less ``tol`` (so that what the refinement allows between
    grid points stays under the limits themselves), and the result is checked
    at 9 instants of every grid segment with the exact model; if a force or a
    speed still passes its limit there, the whole timing is slowed down
    uniformly by the exact factor that brings it back (f - G scales with sd^2
    and sdd, qd with sd).

    A path whose tangent p'(s) jumps (a corner, :func:`tangent_jumps`) is
    refused: timed on a grid it would be passed at speed, which takes an
    unbounded force (measured: a force recheck at 1.0005 of the limit, 5.3
    times the limit on MuJoCo). Blend the corner or time each piece.

    Returns
    -------
    TimedPath (``meta``: method, grid size, refinements, largest excess,
    ``slowed_by``: the uniform slow-down of the last step, 1 if none)
    """
    f_max = _limit3(f_max, "f_max")
    v_max = _limit3(v_max, "v_max")
    if not 0.0 <= tol < 0.1:
        raise ParameterError(f"tol must be in [0, 0.1), got {tol!r}", keys="tol")
    model = RigidRodModel(robot) if model is None else model
    if not (isinstance(n_grid, int) and 20 <= n_grid <= 100_000):
        raise ParameterError(f"n_grid must be an integer in [20, 100000], got {n_grid!r}",
                             keys="n_grid")
    if method not in ("own", "toppra"):
        raise ParameterError(f"method must be 'own' or 'toppra', got {method!r}", keys="method")
    solve = _solve_own if method == "own" else _solve
    if method == "toppra":
        import toppra

        toppra.setup_logging("WARNING")
    L = float(path.length)
    grid = np.union1d(np.linspace(0.0, L, n_grid), getattr(path, "breaks", np.array([0.0, L])))
    # blends: where the active actuator changes fast; n_blend points on each
    for kind, s0, ell, _, _ in getattr(path, "_pieces", []):
        if kind == "bez":
            grid = np.union1d(grid, np.linspace(s0, s0 + ell, n_blend))
    grid = grid[np.concatenate([[True], np.diff(grid) > 1e-12 * max(L, 1.0)])]
    jumps = tangent_jumps(path, grid)
    if jumps:
        s_j, turn, rel = jumps[0]
        p_j = path(np.array([s_j]))[0][0]
        raise ParameterError(
            f"the path's tangent jumps at s = {s_j:.6g} m (p = [" +
            ", ".join(f"{x:.6g}" for x in p_j) + f"] m; it turns by {turn:.3g} deg, |p'| "
            f"changes by {rel:.3g} of itself; {len(jumps)} such point(s)): a timing must stop "
            f"at a corner, which a time-optimal timing on a grid does not do (it would pass it "
            f"at speed, with an unbounded force); blend the corners (BlendedPath(points, "
            f"blend > 0)) or time the pieces between them separately", keys="path")
    refine = 0
    ds_min = L / 50_000.0
    f_plan, v_plan = f_max * (1.0 - tol), v_max * (1.0 - tol)
    while True:
        tp = solve(robot, path, grid, model, f_plan, v_plan)
        hi, lo = _segment_use(robot, model, tp)
        long_enough = np.diff(grid) > 2.0 * ds_min
        bad = np.where(((hi > 1.0 + tol) | (lo < 1.0 - active_tol)) & long_enough)[0]
        if bad.size == 0 or refine >= max_refine:
            break
        ds = (grid[bad + 1] - grid[bad])[:, None]
        grid = np.union1d(grid, (grid[bad][:, None] + ds * np.array([0.25, 0.5, 0.75])).ravel())
        refine += 1
    # the check against the limits themselves, at 9 instants of every segment
    fr = np.linspace(0.0, 1.0, 9)
    dt = np.diff(tp.t_grid)
    t_chk = (tp.t_grid[:-1][None, :] + fr[:, None] * dt[None, :]).ravel()
    q_c = forces_along(robot, tp, t_chk, model)
    s_c = tp.path_state(t_chk)[0]
    G_c = path_dynamics(model, *joint_path(robot, path, s_c))[2]
    lam = _force_scale(G_c, q_c[3], f_max * (1.0 - CHECK_MARGIN))
    v_use = (np.abs(q_c[1]) / (v_max * (1.0 - CHECK_MARGIN))).max()   # qd: sqrt(lam)
    if v_use > 1.0:
        lam = min(lam, 1.0 / v_use ** 2)
    if lam < 1.0:
        tp = TimedPath(path, tp.s, tp.sd * np.sqrt(lam), f_max, v_max)
    tp.f_max, tp.v_max = f_max, v_max
    tp.meta = {"method": ("lindelta's compiled reachability analysis" if method == "own" else
                          "toppra") + " (TOPP-RA, interpolation discretisation)",
               "n_grid": int(grid.size), "refinements": refine,
               "planned_force_limit_fraction": 1.0 - tol,
               "max_excess_between_grid_points": float(max(hi.max() * (1.0 - tol) - 1.0, 0.0)),
               "slowed_by": float(1.0 / np.sqrt(lam))}
    return tp


def forces_along(robot: RobotParams, traj, t, model=None):
    """Joint state and forces of a trajectory recomputed with the exact model.

    Returns (q, qd, qdd, f), each (N, 3): q = IK(p), qd = J pd, qdd = J pdd + h,
    f = M qdd + c + G.
    """
    model = RigidRodModel(robot) if model is None else model
    p, pd, pdd = traj.evaluate(t)
    q, qd, qdd, k = K.joint_ref_batch(robot.packed, np.ascontiguousarray(p),
                                      np.ascontiguousarray(pd), np.ascontiguousarray(pdd))
    if k >= 0:
        raise WorkspaceError(f"the trajectory leaves the workspace at t = {t[k]:.6g} s")
    f = _forces_batch(robot.packed, model.coef, q, qd, qdd)
    return q, qd, qdd, f


@kernel
def _forces_batch(rp, coef, q, qd, qdd):
    """f = M qdd + c + G on every row (compiled)."""
    n = q.shape[0]
    f = np.empty((n, 3))
    for k in range(n):
        M, c, G, p, pd, st = K.terms(rp, coef, q[k], qd[k])
        for i in range(3):
            f[k, i] = (M[i, 0] * qdd[k, 0] + M[i, 1] * qdd[k, 1] + M[i, 2] * qdd[k, 2]
                       + c[i] + G[i])
    return f


def collocation_time(robot: RobotParams, path, f_max, v_max, n_grid: int = 300, model=None):
    """The same minimum-time problem by direct collocation (CasADi + IPOPT),
    for cross-checking :func:`time_optimal`.

    Convex formulation in b = sd^2 and a = sdd on a uniform grid (Verscheure
    et al. 2009): b_(i+1) = b_i + 2 a_i ds, f = A a + B b + G within the limits
    at both ends of each segment, b <= speed limit; minimise
    sum 2 ds / (sqrt(b_i) + sqrt(b_(i+1))). Returns the time, s.
    """
    import casadi as ca

    f_max = _limit3(f_max, "f_max")
    v_max = _limit3(v_max, "v_max")
    model = RigidRodModel(robot) if model is None else model
    s = np.linspace(0.0, path.length, n_grid)
    q, q1, q2 = joint_path(robot, path, s)
    A, B, G = path_dynamics(model, q, q1, q2)
    ds = s[1] - s[0]
    opti = ca.Opti()
    b = opti.variable(n_grid)
    a = opti.variable(n_grid - 1)
    opti.subject_to(b[0] == 0)
    opti.subject_to(b[-1] == 0)
    opti.subject_to(b >= 0)
    opti.subject_to(b[1:] == b[:-1] + 2 * ds * a)
    with np.errstate(divide="ignore"):
        bv = np.min((v_max[None, :] / np.maximum(np.abs(q1), 1e-12)) ** 2, axis=1)
    opti.subject_to(b <= bv)
    for j in range(3):
        for end in (0, 1):
            sl = slice(end, n_grid - 1 + end)
            fj = A[sl, j] * a + B[sl, j] * b[sl] + G[sl, j]
            opti.subject_to(opti.bounded(-f_max[j], fj, f_max[j]))
    eps = 1e-9
    opti.minimize(ca.sum1(2 * ds / (ca.sqrt(b[:-1] + eps) + ca.sqrt(b[1:] + eps))))
    # start from a slow feasible-looking profile
    opti.set_initial(b, 0.05 * np.minimum(bv, 1.0) * np.sin(np.linspace(0, np.pi, n_grid)) ** 2)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes",
                                                "max_iter": 3000, "tol": 1e-10})
    sol = opti.solve()
    bs = np.maximum(np.asarray(sol.value(b)).ravel(), 0.0)
    return float(np.sum(2 * ds / (np.sqrt(bs[:-1]) + np.sqrt(bs[1:]))))


class HeldReference:
    """A trajectory as a digital controller with zero-order hold should see it.

    The force a controller computes at tick t_k is held until t_k + dt. For
    the platform to arrive at t_k + dt with the reference's velocity, the
    acceleration asked for at t_k must be the mean over the coming period,
    pdd_k = (pd(t_k + dt) - pd(t_k)) / dt, not the sample pdd(t_k): on a
    time-optimal path, whose acceleration jumps where the active limit
    changes, the sample overshoots and the feedback then needs more than the
    limit (measured: 26 % over at 1 kHz with samples, docs/planning.md).
    Positions and velocities are the trajectory's own.

    Parameters
    ----------
    trajectory : any trajectory (``evaluate(t) -> (p, pd, pdd)``, ``duration``)
    dt : float, s, the control period
    """

    def __init__(self, trajectory, dt: float):
        self.trajectory = trajectory
        self.dt = float(dt)
        if not self.dt > 0:
            raise ParameterError(f"dt must be > 0 s, got {dt!r}", keys="dt")
        self.duration = trajectory.duration

    def evaluate(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        p, pd, _ = self.trajectory.evaluate(t)
        _, pd1, _ = self.trajectory.evaluate(t + self.dt)
        return p, pd, (pd1 - pd) / self.dt
