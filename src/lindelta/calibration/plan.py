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

from .. import kinematics as kin
from ..errors import ParameterError
from ..params import RobotParams
from .estimate import identifiability, residual_jacobian, scales
from ..geometry import NAMES, Geometry

#: cond(J) bound of the calibration workspace (the MuJoCo plant's default).
COND_MAX = 10.0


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


def workspace_grid(robot: RobotParams, n_xy: int = 9, n_z: int = 5, radius=None,
                   z_levels=None, fraction: float = 0.9) -> np.ndarray:
    """Platform positions (N, 3) m on a square XY grid clipped to the disc of
    ``fraction`` times :func:`xy_radius`, at ``n_z`` heights in [z_min, z_max]
    (or at ``z_levels``)."""
    rad = fraction * (xy_radius(robot) if radius is None else radius)
    g = np.linspace(-rad, rad, n_xy)
    X, Y = np.meshgrid(g, g)
    xy = np.column_stack([X.ravel(), Y.ravel()])
    xy = xy[np.hypot(xy[:, 0], xy[:, 1]) <= rad * (1 + 1e-9)]
    zs = np.linspace(robot.z_min, robot.z_max, n_z) if z_levels is None else np.atleast_1d(z_levels)
    return np.array([[x, y, z] for z in zs for x, y in xy])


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
         z_bed: float | None = None, n_xy: int = 11, n_z: int = 6):
    """Propose ``n_poses`` measurement poses for ``mode``.

    Returns
    -------
    poses : (n, 3) m, nominal platform targets (probe: z = z_bed)
    q : (n, 3) m, their commanded sliders (nominal IK)
    ident : Identifiability of the proposed set at ``noise``
    """
    with threadpool_limits(limits=1, user_api="blas"):  # small matrices (see estimate.fit)
        return _plan(robot, mode, n_poses, names, noise, z_bed, n_xy, n_z)


def _plan(robot, mode, n_poses, names, noise, z_bed, n_xy, n_z):
    if mode == "full":
        cand = workspace_grid(robot, n_xy, n_z)
    elif mode == "probe":
        zb = robot.z_max if z_bed is None else z_bed
        cand = workspace_grid(robot, 2 * n_xy - 1, z_levels=[zb])
    else:
        raise ParameterError(f"mode must be 'full' or 'probe', got {mode!r}", keys=("mode",))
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
