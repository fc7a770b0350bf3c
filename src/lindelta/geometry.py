"""Geometric error model of the linear delta (``docs/calibration.md``).

Per tower i (1..3) five errors, per parallelogram one:

* ``dtheta_i`` (rad): the rail stands at angle theta_i + dtheta_i about Z;
* ``da_i`` (m): ... at radius a + da_i from the Z axis (at z = 0);
* ``dq0_i`` (m): carriage zero offset, actual slider coordinate along the
  rail ``s_i = q_i + dq0_i`` for the commanded (encoder) value ``q_i``;
* ``tilt_r_i``, ``tilt_t_i`` (rad): rail tilt towards the outside (radial,
  about t_i) and sideways (tangential, about -e_i); the rail direction is
  ``u_i = cos(tt) (sin(tr) e_i + cos(tr) e_z) + sin(tt) t_i``;
* ``dL_i`` (m): rod length of parallelogram i, ``L_i = L + dL_i`` (both rods).

``e_i, t_i`` are the nominal tower frame (:mod:`lindelta.params`). The carriage
joints keep their nominal orientation (the slider translates along the rail),
so every parallelogram stays one and the platform only translates. Each limb
is then a sphere of radius ``L_i`` around

    S_i(s_i) = b_i + s_i u_i,   b_i = (a + da_i) e(theta_i + dtheta_i) - (c + d) e_i,

and ``|P - S_i| = L_i``. With all errors zero ``S_i = (R e_i, q_i)``, the
kinematics of :mod:`lindelta.kinematics`.

All functions are batched: ``q`` and ``p`` of shape (N, 3) (or (3,)).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .errors import ParameterError, WorkspaceError
from .params import RobotParams

#: Parameter groups, in the order of the vector form (group-major, tower-minor).
GROUPS = ("dtheta", "da", "dq0", "tilt_r", "tilt_t", "dL")
#: Physical kind of each group: "angle" (rad) or "length" (m).
KIND = {"dtheta": "angle", "da": "length", "dq0": "length", "tilt_r": "angle",
        "tilt_t": "angle", "dL": "length"}
NAMES = tuple(f"{g}_{i}" for g in GROUPS for i in (1, 2, 3))
N_PARAMS = len(NAMES)


def param_kind(name: str) -> str:
    return KIND[name.rsplit("_", 1)[0]]


@dataclass(frozen=True)
class GeometryErrors:
    """The 18 geometric errors of a linear delta (SI: m and rad).

    Each field is a tuple of 3 floats, one per tower/parallelogram.
    """

    dtheta: tuple = (0.0, 0.0, 0.0)
    da: tuple = (0.0, 0.0, 0.0)
    dq0: tuple = (0.0, 0.0, 0.0)
    tilt_r: tuple = (0.0, 0.0, 0.0)
    tilt_t: tuple = (0.0, 0.0, 0.0)
    dL: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        for g in GROUPS:
            raw = getattr(self, g)
            try:
                vals = tuple(float(v) for v in raw)
            except (TypeError, ValueError):
                raise ParameterError(f"GeometryErrors.{g} must be 3 numbers, got {raw!r}",
                                     keys=(g,)) from None
            if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
                raise ParameterError(f"GeometryErrors.{g} must be 3 finite numbers, got {raw!r}",
                                     keys=(g,))
            lim = 0.2 if KIND[g] == "angle" else 0.05
            if max(abs(v) for v in vals) > lim:
                unit = "rad" if KIND[g] == "angle" else "m"
                raise ParameterError(
                    f"GeometryErrors.{g} = {vals} exceeds {lim} {unit}: the error model is for "
                    f"small errors (use SI units: m and rad)", keys=(g,))
            object.__setattr__(self, g, vals)

    # vector form ------------------------------------------------------- #
    def to_vector(self) -> np.ndarray:
        """Shape (18,), in the order of :data:`NAMES`."""
        return np.array([v for g in GROUPS for v in getattr(self, g)], dtype=float)

    @classmethod
    def from_vector(cls, x) -> "GeometryErrors":
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.shape != (N_PARAMS,):
            raise ParameterError(f"a geometry error vector has {N_PARAMS} values, got {x.shape}")
        return cls(**{g: tuple(x[3 * k:3 * k + 3]) for k, g in enumerate(GROUPS)})

    @staticmethod
    def names() -> tuple:
        return NAMES

    def to_dict(self) -> dict:
        return {g: list(getattr(self, g)) for g in GROUPS}

    @classmethod
    def from_dict(cls, d: dict, source: str = "<dict>") -> "GeometryErrors":
        bad = sorted(set(d) - set(GROUPS))
        if bad:
            raise ParameterError(f"{source}: unknown geometry error {bad[0]!r}; allowed "
                                 f"{', '.join(GROUPS)}", keys=(bad[0],))
        return cls(**{k: tuple(v) for k, v in d.items()})

    def is_zero(self) -> bool:
        return not np.any(self.to_vector())

    def replace(self, **kw) -> "GeometryErrors":
        return dataclasses.replace(self, **kw)

    @classmethod
    def random(cls, rng, length: float = 1e-3, angle_deg: float = 0.5,
               groups=GROUPS) -> "GeometryErrors":
        """Errors uniform in +-length (m) and +-angle_deg (deg) for ``groups``."""
        x = np.zeros(N_PARAMS)
        for k, g in enumerate(GROUPS):
            if g in groups:
                lim = math.radians(angle_deg) if KIND[g] == "angle" else length
                x[3 * k:3 * k + 3] = rng.uniform(-lim, lim, 3)
        return cls.from_vector(x)


# --------------------------------------------------------------------------- #
class Geometry:
    """A robot with geometric errors: the per-limb vectors of the model.

    Attributes
    ----------
    robot : RobotParams
        The nominal robot.
    errors : GeometryErrors
    b : (3, 3) m
        Rail point at s = 0, minus the carriage and platform joint offsets
        (``b_i`` of the module docstring), rows per limb.
    u : (3, 3)
        Unit rail directions, rows.
    L : (3,) m
        Rod lengths.
    dq0 : (3,) m
        Carriage zero offsets.
    """

    def __init__(self, robot: RobotParams, errors: GeometryErrors | None = None):
        if not isinstance(robot, RobotParams):
            raise ParameterError(f"robot must be a RobotParams, got {type(robot).__name__}")
        if errors is None:
            errors = GeometryErrors()
        if not isinstance(errors, GeometryErrors):
            raise ParameterError(f"errors must be GeometryErrors, got {type(errors).__name__}")
        self.robot = robot
        self.errors = errors
        th0 = np.radians(robot.tower_angles_deg)
        self.th0 = th0
        self.e0 = np.stack([np.cos(th0), np.sin(th0), np.zeros(3)], axis=1)
        self.t0 = np.stack([-np.sin(th0), np.cos(th0), np.zeros(3)], axis=1)
        ez = np.array([0.0, 0.0, 1.0])
        th = th0 + np.array(errors.dtheta)
        self.th = th
        self.e_act = np.stack([np.cos(th), np.sin(th), np.zeros(3)], axis=1)
        self.e_act_d = np.stack([-np.sin(th), np.cos(th), np.zeros(3)], axis=1)
        self.radius = robot.a + np.array(errors.da)
        #: rail axis point at z = 0, (3, 3)
        self.A = self.radius[:, None] * self.e_act
        self.b = self.A - (robot.c + robot.d) * self.e0
        tr = np.array(errors.tilt_r)
        tt = np.array(errors.tilt_t)
        self.tr, self.tt = tr, tt
        self.u = (np.cos(tt)[:, None] * (np.sin(tr)[:, None] * self.e0 + np.cos(tr)[:, None] * ez)
                  + np.sin(tt)[:, None] * self.t0)
        self.L = robot.L + np.array(errors.dL)
        self.dq0 = np.array(errors.dq0)

    # ------------------------------------------------------------------ #
    def centres(self, q) -> np.ndarray:
        """Sphere centres S_i of commanded slider positions q (N, 3) -> (N, 3, 3) m."""
        s = np.asarray(q, dtype=float) + self.dq0
        return self.b[None, :, :] + s[:, :, None] * self.u[None, :, :]

    def carriage_joints(self, q) -> np.ndarray:
        """Carriage joint points C_i (N, 3, 3) m (limb centre, between the two rods)."""
        return self.centres(q) + self.robot.d * self.e0[None]

    def inverse(self, p, check: bool = True) -> np.ndarray:
        """Commanded slider positions q for platform positions p.

        Solves ``|P - b_i - s u_i| = L_i`` for the root with the slider on the
        base side of the platform: ``s = w.u - sqrt((w.u)^2 - |w|^2 + L^2)``,
        ``w = P - b_i``; ``q = s - dq0``.

        Parameters
        ----------
        p : (3,) or (N, 3) m

        Returns
        -------
        q : (3,) or (N, 3) m
        """
        pts, single = _points(p, "p")
        w = pts[:, None, :] - self.b[None]
        wu = np.einsum("nij,ij->ni", w, self.u)
        disc = wu * wu - np.einsum("nij,nij->ni", w, w) + self.L[None] ** 2
        if check and not (disc > 0).all():
            k = int(np.argmax(~(disc > 0).all(axis=1)))
            raise WorkspaceError(f"p = {pts[k].tolist()} is out of reach of the rods of the "
                                 f"robot with errors")
        s = wu - np.sqrt(np.where(disc > 0, disc, np.nan))
        q = s - self.dq0[None]
        return q[0] if single else q

    def forward(self, q, newton_steps: int = 2, check: bool = True) -> np.ndarray:
        """Platform positions for commanded slider positions q.

        Closed-form intersection of the three spheres (radii L_i, centres
        :meth:`centres`), the solution farther along the rails than the
        centres, polished by ``newton_steps`` Newton steps on
        ``|P - S_i|^2 - L_i^2 = 0``.

        Parameters
        ----------
        q : (3,) or (N, 3) m

        Returns
        -------
        p : (3,) or (N, 3) m
        """
        qs, single = _points(q, "q")
        S = self.centres(qs)
        P = trilaterate(S, self.L, self.u.mean(axis=0))
        if check and not np.isfinite(P).all():
            k = int(np.argmax(~np.isfinite(P).all(axis=1)))
            raise WorkspaceError(f"q = {qs[k].tolist()} has no forward-kinematics solution: the "
                                 f"three rod spheres do not intersect")
        for _ in range(newton_steps):
            n = P[:, None, :] - S
            F = 0.5 * (np.einsum("nij,nij->ni", n, n) - self.L[None] ** 2)
            P = P - np.linalg.solve(n, F[..., None])[..., 0]
        return P[0] if single else P

    def forward_newton(self, q, p0, tol: float = 1e-14, max_iter: int = 50) -> np.ndarray:
        """Forward kinematics by Newton iteration alone, from start ``p0``
        (e.g. the nominal closed-form FK). Used as the second, independent
        computation in the tests. Shapes as :meth:`forward`."""
        qs, single = _points(q, "q")
        P = np.array(_points(p0, "p0")[0], dtype=float)
        S = self.centres(qs)
        for _ in range(max_iter):
            n = P[:, None, :] - S
            F = 0.5 * (np.einsum("nij,nij->ni", n, n) - self.L[None] ** 2)
            dP = np.linalg.solve(n, F[..., None])[..., 0]
            P = P - dP
            if np.abs(dP).max() < tol:
                break
        return P[0] if single else P

    # ------------------------------------------------------------------ #
    def centre_derivatives(self, q) -> np.ndarray:
        """dS_i/dx_k for the 6 parameters of limb i, shape (N, 3, 6, 3):
        limb, (dtheta, da, dq0, tilt_r, tilt_t, dL), xyz. The dL column is
        zero (L enters the sphere radius, not its centre)."""
        qs = np.asarray(q, dtype=float)
        s = qs + self.dq0
        N = qs.shape[0]
        out = np.zeros((N, 3, 6, 3))
        ez = np.array([0.0, 0.0, 1.0])
        cr, sr = np.cos(self.tr), np.sin(self.tr)
        ct, st = np.cos(self.tt), np.sin(self.tt)
        du_dtr = (ct * cr)[:, None] * self.e0 - (ct * sr)[:, None] * ez
        du_dtt = -(st * sr)[:, None] * self.e0 - (st * cr)[:, None] * ez + ct[:, None] * self.t0
        out[:, :, 0, :] = (self.radius[:, None] * self.e_act_d)[None]
        out[:, :, 1, :] = self.e_act[None]
        out[:, :, 2, :] = self.u[None]
        out[:, :, 3, :] = s[:, :, None] * du_dtr[None]
        out[:, :, 4, :] = s[:, :, None] * du_dtt[None]
        return out

    def position_jacobian(self, q, p=None) -> np.ndarray:
        """dP/dx of the platform position at commanded q with respect to the
        18 errors (implicit differentiation of ``|P - S_i|^2 = L_i^2``).

        Returns (N, 3, 18) m per unit parameter (m or rad)."""
        qs, _ = _points(q, "q")
        if p is None:
            p = self.forward(qs)
        P, _ = _points(p, "p")
        S = self.centres(qs)
        n = P[:, None, :] - S                          # (N, 3 limbs, 3)
        dS = self.centre_derivatives(qs)               # (N, 3, 6, 3)
        G = np.zeros((qs.shape[0], 3, N_PARAMS))       # dF_i/dx at fixed P (F = |n|^2/2 - L^2/2)
        g_local = -np.einsum("nij,nikj->nik", n, dS)   # (N, 3, 6)
        g_local[:, :, 5] = -self.L[None]
        for i in range(3):
            for k in range(6):
                G[:, i, 3 * k + i] = g_local[:, i, k]
        return -np.linalg.solve(n, G)

    def joint_jacobian(self, p) -> np.ndarray:
        """J with qd = J pd at platform position(s) p, (N, 3, 3)."""
        pts, _ = _points(p, "p")
        q = self.inverse(pts)
        S = self.centres(q)
        n = pts[:, None, :] - S
        return n / np.einsum("nij,ij->ni", n, self.u)[..., None]


def trilaterate(S, L, up) -> np.ndarray:
    """Intersection of three spheres with centres S (N, 3, 3) and radii L (3,):
    the solution on the side ``up`` (3,) of the centres' plane. NaN where the
    spheres do not meet."""
    S1, S2, S3 = S[:, 0], S[:, 1], S[:, 2]
    d12 = S2 - S1
    dist = np.linalg.norm(d12, axis=1)
    ex = d12 / dist[:, None]
    v = S3 - S1
    i = np.einsum("ij,ij->i", ex, v)
    ey = v - i[:, None] * ex
    j = np.linalg.norm(ey, axis=1)
    ey = ey / j[:, None]
    ez = np.cross(ex, ey)
    L1, L2, L3 = L
    x = (L1 ** 2 - L2 ** 2 + dist ** 2) / (2 * dist)
    y = (L1 ** 2 - L3 ** 2 + i ** 2 + j ** 2) / (2 * j) - (i / j) * x
    z2 = L1 ** 2 - x ** 2 - y ** 2
    z = np.sqrt(np.where(z2 >= 0, z2, np.nan))
    sign = np.where(ez @ np.asarray(up, dtype=float) >= 0, 1.0, -1.0)
    return S1 + x[:, None] * ex + y[:, None] * ey + (sign * z)[:, None] * ez


def _points(x, name):
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise WorkspaceError(f"{name} must be numbers of shape (3,) or (N, 3)") from None
    if arr.ndim == 1 and arr.shape[0] == 3:
        return arr[None, :], True
    if arr.ndim == 2 and arr.shape[1] == 3:
        return arr, False
    raise WorkspaceError(f"{name} must have shape (3,) or (N, 3), got {arr.shape}")
