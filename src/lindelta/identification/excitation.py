"""Exciting trajectories for identification: a finite Fourier series per axis.

The platform position, per axis j (x, y, z), is the periodic series

    p_j(t) = c_j + sum_k [ a_jk / (k w) sin(k w t) - b_jk / (k w) cos(k w t) ]
    pd_j   = sum_k [ a_jk cos(k w t) + b_jk sin(k w t) ]
    pdd_j  = sum_k k w [ -a_jk sin(k w t) + b_jk cos(k w t) ]

with base angular frequency ``w = 2 pi / period`` and k = 1..K (Swevers et
al.'s form; periodic, so a log can hold whole periods). Two linear
constraints per axis, ``sum_k a_jk = 0`` and ``sum_k k b_jk = 0``, make the
path start (and end every period) at rest with zero acceleration, so a real
controller can start it from standstill.

:func:`design` chooses the coefficients with ``scipy.optimize.minimize``
(SLSQP) to minimise the condition number of the column-normalised stacked
regressor of the exact model (:func:`lindelta.identification.regressor.condition_number`)
over one period, under constraints on a grid of samples: z within the
workspace limits (with a margin), the platform's XY inside the disc on which
cond(J) stays below ``cond_max`` (the disc MuJoCo's joint ranges are built
on), slider speeds below ``v_max`` and actuator forces of the nominal exact
model below ``f_max``. The result is checked on a 1 kHz grid with lindelta's
own workspace check (which also holds the robot file's stroke, joint ranges
and rod-rail clearance, unknown to the optimiser); if the fine grid violates
a limit the oscillation is shrunk, and its centre drawn towards the
workspace's (0, 0, z_c), until it does not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _kernels as K
from .._util import real_number
from ..errors import ParameterError, WorkspaceError
from ..params import RobotParams
from ..trajectories.fourier import FourierExcitation, complete as _complete, fourier_batch
from .. import regressor as R


# --------------------------------------------------------------------------- #
def xy_radius(robot: RobotParams, cond_max: float = 10.0) -> float:
    """Radius (m) of the largest XY disc about the Z axis on which cond(J)
    <= cond_max (J depends on the platform's XY only). Bisection on 361
    directions; the same disc that MuJoCo's joint ranges are built on."""
    ang = np.linspace(0.0, 2.0 * np.pi, 361)
    rp = robot.packed

    def ok(rad):
        for a in ang:
            p = np.array([rad * math.cos(a), rad * math.sin(a), robot.z_max])
            q, st = K.ik(rp, p)
            if st != K.OK:
                return False
            J, st = K.jac(rp, p, q)
            if st != K.OK or not K.cond_jac(J) <= cond_max:
                return False
        return True

    if not ok(0.0):
        raise ParameterError(f"the robot's centre point has cond(J) > {cond_max}")
    lo, hi = 0.0, robot.L + robot.R
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


@dataclass(frozen=True)
class Limits:
    """Limits an excitation must respect.

    Parameters
    ----------
    v_max : float, m/s      largest slider speed |qd_i|
    f_max : float, N        largest actuator force |f_i| of the nominal exact model
    cond_max : float        cond(J) bound that defines the usable XY disc
    xy_fraction : float     share of that disc's radius the path may use
    z_margin : float, m     distance kept from z_min and z_max
    """

    v_max: float = 0.5
    f_max: float = 50.0
    cond_max: float = 10.0
    xy_fraction: float = 0.85
    z_margin: float = 0.01

    def __post_init__(self):
        for name in ("v_max", "f_max", "cond_max", "xy_fraction"):
            v = real_number(f"excitation.{name}", getattr(self, name))
            if not v > 0:
                raise ParameterError(f"excitation.{name} must be > 0, got {v!r}", keys=(name,))
        if not self.xy_fraction <= 1:
            raise ParameterError(f"excitation.xy_fraction must be in (0, 1], got "
                                 f"{self.xy_fraction!r}", keys=("xy_fraction",))
        if not real_number("excitation.z_margin", self.z_margin) >= 0:
            raise ParameterError(f"excitation.z_margin must be >= 0 m, got {self.z_margin!r}",
                                 keys=("z_margin",))


def _path_quantities(robot, traj, t, theta_nom, v_eps=0.0):
    """(p, q, qd, qdd, Y_exact (N, 3, 9), f_nominal (N, 3)) along traj at t."""
    p, pd, pdd = traj.evaluate(t)
    q, qd, qdd, bad = K.joint_ref_batch(robot.packed, p, pd, pdd)
    if bad >= 0:
        return p, q, qd, qdd, None, None
    Y, bad = R.regressor_batch(robot.packed, q, qd, qdd, v_eps)
    if bad >= 0:
        return p, q, qd, qdd, None, None
    Ym = Y @ R.PARAMETRISATIONS["exact"].full_matrix()
    return p, q, qd, qdd, Ym, Ym @ theta_nom


def excitation_condition(robot: RobotParams, trajectory, duration: float, n: int = 2000,
                         model: str = "exact") -> float:
    """Condition number of the column-normalised stacked regressor of
    ``model`` along ``trajectory`` over [0, duration], n samples."""
    t = np.linspace(0.0, duration, n)
    p, pd, pdd = trajectory.evaluate(t)
    q, qd, qdd, bad = K.joint_ref_batch(robot.packed, np.ascontiguousarray(p),
                                        np.ascontiguousarray(pd), np.ascontiguousarray(pdd))
    if bad >= 0:
        raise WorkspaceError(f"the trajectory leaves the workspace at t = {t[bad]:.6g} s")
    W = R.stack(R.model_regressor(robot, q, qd, qdd, model))
    return R.condition_number(W)


@dataclass
class Design:
    """Outcome of :func:`design`.

    Attributes
    ----------
    trajectory : FourierExcitation
    cond : float               scaled condition number of the exact-model regressor over one period
    cond_initial : float       the same for the starting guess
    max_speed, max_force : float   m/s and N over one period (1 kHz grid)
    xy_max, z_range : float, (2,)  m
    shrink : float             factor applied after the optimiser (1: none)
    optimizer : dict           scipy's message, iterations, evaluations
    """

    trajectory: FourierExcitation
    cond: float
    cond_initial: float
    max_speed: float
    max_force: float
    xy_max: float
    z_range: tuple
    shrink: float
    optimizer: dict


def design(robot: RobotParams, limits: Limits = Limits(), harmonics: int = 5,
           period: float = 5.0, n_eval: int = 100, starts: int = 3, seed: int = 0,
           maxiter: int = 150, friction=None) -> Design:
    """Optimise a :class:`FourierExcitation` for identification (module docstring).

    Parameters
    ----------
    robot : RobotParams
        Geometry, gravity and the nominal masses (for the force limit).
    limits : Limits
    harmonics : int >= 2
    period : float, s
    n_eval : int
        Samples per period at which the objective and constraints are evaluated.
    starts : int
        Random starting points; the best result is kept.
    seed : int
    maxiter : int
        SLSQP iterations per start.
    friction : None or (6,)
        Nominal friction (b_1..3 N s/m, F_1..3 N) added to the force limit check.

    Returns
    -------
    Design
    """
    from scipy.optimize import minimize

    if isinstance(harmonics, bool) or not isinstance(harmonics, int) or harmonics < 2:
        raise ParameterError(f"harmonics must be an integer >= 2, got {harmonics!r}",
                             keys=("harmonics",))
    period = real_number("period", period)
    if not period > 0:
        raise ParameterError(f"period must be > 0 s, got {period!r}", keys=("period",))
    if not isinstance(limits, Limits):
        raise ParameterError("limits must be a Limits", keys=("limits",))
    theta = R.physical_parameters(robot, "exact", friction)
    rxy = limits.xy_fraction * xy_radius(robot, limits.cond_max)
    zlo, zhi = robot.z_min + limits.z_margin, robot.z_max - limits.z_margin
    if not zhi > zlo:
        raise ParameterError(f"z_margin {limits.z_margin} m leaves no room in [z_min, z_max]",
                             keys=("z_margin",))
    zc = 0.5 * (zlo + zhi)
    t = np.linspace(0.0, period, n_eval, endpoint=False)
    nf = 2 * (harmonics - 1)
    w = 2.0 * math.pi / period
    kk = np.arange(2, harmonics + 1)
    # scale of the free variables: a velocity amplitude that would move
    # each harmonic over a fraction of the workspace
    span = np.array([rxy, rxy, 0.5 * (zhi - zlo)])

    def unpack(x):
        center = np.array([x[0] * rxy, x[1] * rxy, zc + x[2] * 0.5 * (zhi - zlo)])
        free = x[3:].reshape(3, nf) * (span[:, None] * w)
        return FourierExcitation.from_free(center, free, harmonics, period)

    cache = {}
    rp = robot.packed
    T = R.PARAMETRISATIONS["exact"].full_matrix()

    def evaluate(x):
        key = x.tobytes()
        if key not in cache:
            center = np.array([x[0] * rxy, x[1] * rxy, zc + x[2] * 0.5 * (zhi - zlo)])
            A, B = _complete(x[3:].reshape(3, nf) * (span[:, None] * w), harmonics)
            p, pd, pdd = fourier_batch(center, A, B, w, t)
            q, qd, qdd, bad = K.joint_ref_batch(rp, p, pd, pdd)
            Y = None
            if bad < 0:
                Yf, bad = R.regressor_batch(rp, q, qd, qdd, 0.01)
                if bad < 0:
                    Y = Yf @ T
            cache[key] = (p, qd, Y, None if Y is None else Y @ theta)
            if len(cache) > 256:
                cache.pop(next(iter(cache)))
        return cache[key]

    def objective(x):
        r = evaluate(x)
        if r[2] is None:
            return 1e3
        return math.log(R.condition_number(R.stack(r[2])))

    def constraints(x):
        r = evaluate(x)
        if r[2] is None:
            return -np.ones(n_eval * 9)
        p, qd, Y, f = r
        g = [(p[:, 2] - zlo) / (zhi - zlo), (zhi - p[:, 2]) / (zhi - zlo),
             1.0 - (p[:, 0] ** 2 + p[:, 1] ** 2) / rxy ** 2]
        g += [1.0 - (qd[:, i] / limits.v_max) ** 2 for i in range(3)]
        g += [1.0 - (f[:, i] / limits.f_max) ** 2 for i in range(3)]
        return np.concatenate(g)

    rng = np.random.default_rng(seed)
    best = None
    for s in range(max(1, starts)):
        # a small feasible start: random amplitudes, shrunk until feasible
        x0 = np.r_[0.0, 0.0, 0.0, rng.normal(0.0, 0.15, 3 * nf) / np.tile(kk, 6)]
        for _ in range(30):
            if constraints(x0).min() >= 0:
                break
            x0[3:] *= 0.7
        c0 = objective(x0)
        res = minimize(objective, x0, method="SLSQP",
                       constraints=[{"type": "ineq", "fun": constraints}],
                       options={"maxiter": maxiter, "ftol": 1e-6})
        # a slightly infeasible optimum is kept: the check below shrinks it
        x = res.x if np.all(np.isfinite(res.x)) and objective(res.x) < c0 else x0
        val = objective(x)
        if best is None or val < best[0]:
            best = (val, x, c0, res)
    val, x, c0, res = best
    traj = unpack(x)
    # check on a 1 kHz grid; shrink the oscillation, and draw its centre towards
    # the workspace's (0, 0, z_c), until the limits hold: the optimiser does not
    # see the robot file's physical limits (stroke, joint ranges, rod-rail
    # clearance), and shrinking about an infeasible centre cannot fix those
    shrink = 1.0
    tf = np.arange(0.0, period, 1e-3)
    c_opt = np.asarray(traj.center, dtype=float)
    c_mid = np.array([0.0, 0.0, zc])
    free0 = np.concatenate([np.asarray(traj.a)[:, 1:], np.asarray(traj.b)[:, 1:]], axis=1)
    for _ in range(150):
        p, q, qd, qdd, Y, f = _path_quantities(robot, traj, tf, theta)
        ok = Y is not None
        if ok:
            k, code, _ = K.check_path(getattr(robot, "packed_workspace", robot.packed),
                                      np.ascontiguousarray(p), limits.cond_max, 0.0)
            ok = (k < 0 and p[:, 2].min() >= zlo - 1e-9 and p[:, 2].max() <= zhi + 1e-9
                  and np.hypot(p[:, 0], p[:, 1]).max() <= rxy + 1e-9
                  and np.abs(qd).max() <= limits.v_max and np.abs(f).max() <= limits.f_max)
        if ok:
            break
        shrink *= 0.97
        traj = FourierExcitation.from_free(c_mid + shrink * (c_opt - c_mid), free0 * shrink,
                                           harmonics, period)
    else:
        raise WorkspaceError("could not make the excitation respect the limits; relax them "
                             "(v_max, f_max) or lengthen the period")
    cond = R.condition_number(R.stack(Y))
    return Design(traj, cond, math.exp(c0), float(np.abs(qd).max()), float(np.abs(f).max()),
                  float(np.hypot(p[:, 0], p[:, 1]).max()),
                  (float(p[:, 2].min()), float(p[:, 2].max())), shrink,
                  {"message": str(res.message), "iterations": int(res.nit),
                   "evaluations": int(res.nfev), "success": bool(res.success)})


# --------------------------------------------------------------------------- #
def trajectory_table(robot: RobotParams, trajectory, duration: float, rate: float = 1000.0):
    """Samples a controller can play: (names, array (N, 19)) with t and the
    platform's p, pd, pdd, then the joints' q, qd, qdd (qd = J pd,
    qdd = J pdd + h), at ``rate`` Hz over [0, duration]."""
    n = int(round(duration * rate))
    t = np.arange(n + 1) / rate
    p, pd, pdd = trajectory.evaluate(t)
    q, qd, qdd, bad = K.joint_ref_batch(robot.packed, p, pd, pdd)
    if bad >= 0:
        raise WorkspaceError(f"the excitation leaves the workspace at t = {t[bad]:.6g} s")
    names = ["t_s", "x_m", "y_m", "z_m", "xd_m_s", "yd_m_s", "zd_m_s", "xdd_m_s2", "ydd_m_s2",
             "zdd_m_s2", "q1_m", "q2_m", "q3_m", "qd1_m_s", "qd2_m_s", "qd3_m_s",
             "qdd1_m_s2", "qdd2_m_s2", "qdd3_m_s2"]
    return names, np.column_stack([t, p, pd, pdd, q, qd, qdd])


def write_trajectory_csv(path, robot: RobotParams, trajectory, duration: float,
                         rate: float = 1000.0):
    """Write :func:`trajectory_table` as CSV (atomically)."""
    import io as _io

    from ..io import atomic_write_text

    names, data = trajectory_table(robot, trajectory, duration, rate)
    buf = _io.StringIO()
    buf.write(f"# lindelta excitation trajectory, {rate:g} Hz, {duration:g} s; platform position "
              f"p = (x, y, z) and slider positions q with first and second derivatives; SI "
              f"units; starts and ends at rest\n")
    buf.write(",".join(names) + "\n")
    np.savetxt(buf, data, fmt="%.12g", delimiter=",")
    return atomic_write_text(path, buf.getvalue())


def load_excitation(path) -> FourierExcitation:
    """The :class:`FourierExcitation` of an ``excitation.json`` written by
    ``lindelta excite`` (its ``"trajectory"`` entry)."""
    import json
    from pathlib import Path

    from ..errors import ConfigError

    p = Path(path)
    try:
        doc = json.loads(p.read_text())
        tr = doc["trajectory"]
        return FourierExcitation(center=tr["center"], a=tr["a"], b=tr["b"], period=tr["period"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"{p}: not an excitation file written by 'lindelta excite' ({exc})",
                          source=str(p)) from None
