"""Measurement-pose planning: D-optimal greedy selection from a workspace grid.

The information of a set of poses about the scaled parameters is
``M = sum_k J_k^T J_k`` (J_k the scaled residual Jacobian rows of pose k).
Greedy D-optimal design adds, one at a time, the candidate that most
increases ``log det(M + delta I)``; the gain of candidate block B is
``log det(I + B (M + delta I)^-1 B^T)`` (matrix determinant lemma). The small
``delta`` keeps the criterion finite when some directions stay invisible
(probe mode), so the design still spreads over the identifiable ones.
"""

from __future__ import annotations

import math

import numpy as np
from threadpoolctl import threadpool_limits

from .. import _kernels as K
from .. import kinematics as kin
from ..errors import ParameterError, WorkspaceError
from ..params import RobotParams
from .estimate import identifiability, residual_jacobian, scales
from ..geometry import NAMES, Geometry

#: cond(J) bound of the calibration workspace (the MuJoCo plant's default).
COND_MAX = 10.0
#: distance (m) every grid point keeps from the workspace's boundary in XY:
#: the robot with its errors (prior 1 mm, 0.5 deg) must reach it too
GRID_MARGIN = 0.002


def xy_radius(robot: RobotParams, cond_max: float = COND_MAX, z=None) -> float:
    """Radius (m) of the largest centred XY disc on which every point is
    reachable with cond(J) <= cond_max (J depends on XY only)."""
    z = robot.z_max if z is None else z
    ang = np.linspace(0.0, 2 * np.pi, 73)

    def ok(r):
        return all(kin.check_point(robot, np.array([r * math.cos(a), r * math.sin(a), z]),
                                   cond_max).ok for a in ang)

    lo, hi = 0.0, robot.L + robot.R
    for _ in range(25):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def reachable(robot: RobotParams, P, cond_max: float = COND_MAX, margin: float = 0.0):
    """(N,) bool: platform positions P (N, 3) m that pass lindelta's workspace
    check (:func:`lindelta.kinematics.check_point`: z limits, reach, rail
    strokes, cond(J) <= ``cond_max``, joint ranges, rail clearance), and so do
    the four points ``margin`` m away along +-x and +-y."""
    P = np.ascontiguousarray(np.atleast_2d(P), dtype=float)
    ok = np.ones(P.shape[0], dtype=bool)
    shifts = [(0.0, 0.0)] + ([(margin, 0.0), (-margin, 0.0), (0.0, margin), (0.0, -margin)]
                             if margin > 0 else [])
    for dx, dy in shifts:
        codes, _ = K.classify_points(robot.packed_workspace,
                                     np.ascontiguousarray(P + [dx, dy, 0.0]), float(cond_max))
        ok &= codes == K.PATH_OK
    return ok


def reachable_extent(robot: RobotParams, zs, cond_max: float = COND_MAX, n_ang: int = 36,
                     n_rad: int = 80) -> float:
    """Largest distance (m) from the axis of a reachable point (:func:`reachable`)
    at the heights ``zs``, from a polar scan (``n_ang`` directions, ``n_rad``
    radii up to L + R)."""
    ang = np.linspace(0.0, 2 * np.pi, n_ang, endpoint=False)
    rad = np.linspace(0.0, robot.L + robot.R, n_rad)
    A, Rr = np.meshgrid(ang, rad)
    xy = np.column_stack([(Rr * np.cos(A)).ravel(), (Rr * np.sin(A)).ravel()])
    best = 0.0
    for z in np.atleast_1d(zs):
        P = np.column_stack([xy, np.full(xy.shape[0], float(z))])
        ok = reachable(robot, P, cond_max)
        if ok.any():
            best = max(best, float(np.hypot(P[ok, 0], P[ok, 1]).max()))
    # one scan step beyond the last reachable radius may still be inside
    return best + rad[1]


def workspace_grid(robot: RobotParams, n_xy: int = 9, n_z: int = 5, radius=None,
                   z_levels=None, fraction: float = 0.9, cond_max: float = COND_MAX,
                   margin: float = GRID_MARGIN) -> np.ndarray:
    """Platform positions (N, 3) m of the workspace: at ``n_z`` heights in
    [z_min, z_max] (or at ``z_levels``), a square ``n_xy`` x ``n_xy`` XY grid
    clipped to the disc of ``fraction`` times the workspace's largest distance
    from the axis (:func:`reachable_extent`, or ``radius``), keeping the points
    that pass lindelta's workspace check with ``margin`` m to spare
    (:func:`reachable`). The reachable region changes with height (a carriage
    reaches its stop near the axis at one end, far from it at the other), so
    each height keeps its own points; a height with none is left out.

    Raises
    ------
    WorkspaceError
        no point of the grid passes.
    """
    zs = np.linspace(robot.z_min, robot.z_max, n_z) if z_levels is None else np.atleast_1d(z_levels)
    rad = fraction * (reachable_extent(robot, zs, cond_max) if radius is None else radius)
    g = np.linspace(-rad, rad, n_xy)
    X, Y = np.meshgrid(g, g)
    xy = np.column_stack([X.ravel(), Y.ravel()])
    xy = xy[np.hypot(xy[:, 0], xy[:, 1]) <= rad * (1 + 1e-9)]
    P = np.array([[x, y, z] for z in zs for x, y in xy]).reshape(-1, 3)
    P = P[reachable(robot, P, cond_max, margin)] if P.size else P
    if P.shape[0] == 0:
        raise WorkspaceError(
            f"no point of a {n_xy} x {n_xy} grid at z = "
            f"{', '.join(f'{z:.4g}' for z in zs)} m passes the workspace check with "
            f"cond(J) <= {cond_max:g} and {margin * 1e3:g} mm to spare: check the robot's "
            f"z limits and rail strokes")
    return P


def greedy_d_optimal(blocks: np.ndarray, n: int, delta: float = 1e-9) -> list:
    """Indices of ``n`` candidates chosen greedily for D-optimality.

    Parameters
    ----------
    blocks : (C, r, p) scaled Jacobian rows of each candidate
    n : number to choose (<= C)
    """
    C, r, pdim = blocks.shape
    if n > C:
        raise ParameterError(f"asked for {n} poses but the workspace grid has only {C} "
                             f"candidates", keys=("poses",))
    scale = max(float(np.einsum("crp,crp->", blocks, blocks)) / C, 1e-300)
    Minv = np.eye(pdim) / (delta * scale)
    chosen: list = []
    avail = np.ones(C, dtype=bool)
    for _ in range(n):
        BM = blocks @ Minv                                  # (C, r, p)
        S = np.einsum("crp,csp->crs", BM, blocks) + np.eye(r)[None]
        sign, logdet = np.linalg.slogdet(S)
        logdet = np.where(avail & (sign > 0), logdet, -np.inf)
        k = int(np.argmax(logdet))
        chosen.append(k)
        avail[k] = False
        B = blocks[k]
        # Sherman-Morrison-Woodbury update of M^-1
        K = Minv @ B.T @ np.linalg.inv(np.eye(r) + B @ Minv @ B.T)
        Minv = Minv - K @ B @ Minv
    return chosen


def plan(robot: RobotParams, mode: str, n_poses: int, names=NAMES, noise: float = 1e-5,
         z_bed: float | None = None, n_xy: int = 11, n_z: int = 6, cand=None):
    """Propose ``n_poses`` measurement poses for ``mode``, chosen among
    ``cand`` (C, 3) m, the candidate poses (default :func:`candidates` of
    ``mode``, ``z_bed``, ``n_xy``, ``n_z``: pass them when already built).

    Returns
    -------
    poses : (n, 3) m, nominal platform targets (probe: z = z_bed)
    q : (n, 3) m, their commanded sliders (nominal IK)
    ident : Identifiability of the proposed set at ``noise``
    """
    with threadpool_limits(limits=1, user_api="blas"):  # small matrices (see estimate.fit)
        if cand is None:
            cand = candidates(robot, mode, z_bed, n_xy, n_z)
        return _plan(robot, mode, n_poses, names, noise, np.asarray(cand, dtype=float))


def candidates(robot: RobotParams, mode: str, z_bed: float | None = None, n_xy: int = 11,
               n_z: int = 6) -> np.ndarray:
    """Candidate poses (C, 3) m of the plan: full, :func:`workspace_grid` of
    ``n_xy`` x ``n_xy`` at ``n_z`` heights; probe, ``2 n_xy - 1`` squared on the
    bed ``z_bed`` (default z_max)."""
    if mode == "full":
        return workspace_grid(robot, n_xy, n_z)
    if mode == "probe":
        zb = robot.z_max if z_bed is None else z_bed
        return workspace_grid(robot, 2 * n_xy - 1, z_levels=[zb])
    raise ParameterError(f"mode must be 'full' or 'probe', got {mode!r}", keys=("mode",))


def _plan(robot, mode, n_poses, names, noise, cand):
    geom = Geometry(robot)
    q = kin.inverse(robot, cand)
    _, J = residual_jacobian(geom, mode, q, cand, cand[0, 2])
    idx = [NAMES.index(n) for n in names]
    Js = J[:, idx] * scales(names)[None]
    rows = 3 if mode == "full" else 1
    blocks = Js.reshape(cand.shape[0], rows, len(idx))
    chosen = greedy_d_optimal(blocks, n_poses)
    ident = identifiability(J.reshape(cand.shape[0], rows, -1)[chosen].reshape(-1, J.shape[1]),
                            names, noise, robot)
    return cand[chosen], q[chosen], ident
