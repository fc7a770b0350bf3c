"""Identifiability and the bounded least-squares fit of the geometric errors.

``docs/calibration.md`` derives the residuals and Jacobians used here:

* full 3-D mode: ``r_k = P(q_k; x) - p_k`` (3 rows per measurement), with
  ``q_k`` the commanded sliders and ``p_k`` the measured platform position;
* probe mode: ``r_k = P_z(q_k; x) - z_bed`` (1 row per measurement), with
  ``q_k = IK_nominal(x_k, y_k, z_k)`` the sliders the (nominal) firmware sent
  when the probe triggered at commanded height ``z_k`` above point (x_k, y_k).

Parameters are scaled by their prior size (:data:`PRIOR_SCALE`: 1 mm and
0.5 deg) before the SVD, so singular values are residual metres per prior
unit and comparable across kinds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from ..errors import LindeltaError, ParameterError
from ..geometry import GROUPS, N_PARAMS, NAMES, Geometry, GeometryErrors, param_kind

#: Prior size of an error, used to scale the Jacobian's columns: m or rad.
PRIOR_SCALE = {"length": 1e-3, "angle": math.radians(0.5)}
#: Bounds of the fit, in prior units (5 mm, 2.5 deg).
BOUND_PRIOR_UNITS = 5.0
#: A parameter combination is identifiable when the data determine it to
#: better than this fraction of its prior size at the assumed noise.
SE_FRACTION = 0.3
#: ... and its singular value is not below this fraction of the largest one
#: (an exact null direction, at round-off level).
REL_TOL = 1e-9
#: Order in which parameters are kept free when some must be held: the kinds
#: a firmware calibration adjusts first, rail tilts last.
PRIORITY = ("dq0", "da", "dtheta", "dL", "tilt_r", "tilt_t")


class FitError(LindeltaError, RuntimeError):
    """The fit did not converge, or the data cannot support what was asked."""


def scales(names=NAMES) -> np.ndarray:
    return np.array([PRIOR_SCALE[param_kind(n)] for n in names])


def expand_groups(spec) -> tuple:
    """Parameter names of a selection: "all", "firmware" (dq0, da, dtheta: the
    kinds the firmware fits), "tilt" (both tilt groups), group names
    (``dL``) or parameter names (``dL_2``), comma separated or a sequence."""
    if isinstance(spec, str):
        items = [s.strip() for s in spec.split(",") if s.strip()]
    else:
        items = list(spec)
    out = []
    for it in items:
        if it == "all":
            out += list(NAMES)
        elif it == "firmware":
            out += [n for n in NAMES if n.rsplit("_", 1)[0] in ("dq0", "da", "dtheta")]
        elif it == "tilt":
            out += [n for n in NAMES if n.startswith("tilt")]
        elif it in GROUPS:
            out += [f"{it}_{i}" for i in (1, 2, 3)]
        elif it in NAMES:
            out.append(it)
        else:
            raise ParameterError(f"unknown parameter selection {it!r}; use all, firmware, tilt, a "
                                 f"group ({', '.join(GROUPS)}) or a name such as dL_2",
                                 keys=("params",))
    return tuple(n for n in NAMES if n in set(out))


# --------------------------------------------------------------------------- #
def residual_jacobian(geometry: Geometry, mode: str, q, p=None, z_bed=None):
    """Residuals (m) and their Jacobian (m per unit parameter) of ``geometry``.

    Parameters
    ----------
    mode : "full" or "probe"
    q : (N, 3) commanded slider positions, m
    p : (N, 3) measured platform positions, m (full mode)
    z_bed : float, m (probe mode)

    Returns
    -------
    r : (3N,) or (N,), J : (3N, 18) or (N, 18)
    """
    P = geometry.forward(q, check=False)
    J = geometry.position_jacobian(q, P)
    if mode == "full":
        return (P - p).ravel(), J.reshape(-1, N_PARAMS)
    return P[:, 2] - z_bed, J[:, 2, :]


@dataclass
class Identifiability:
    """SVD of the scaled calibration Jacobian for a parameter selection.

    Attributes
    ----------
    names : tuple, the parameters asked for
    singular_values : (n,) m per prior unit, descending
    rank : int
    condition : float, sigma_1 / sigma_rank (of the identifiable part)
    condition_all : float, sigma_1 / sigma_n (inf when rank-deficient)
    free, held : tuples of names (held ones stay at nominal)
    null_directions : list of (sigma, {name: coefficient}) for the
        unidentifiable directions, components >= 0.2 (largest first)
    null_vectors : (k, n) the whole unit vectors of those directions, in
        prior units (multiply by :func:`scales` for m and rad)
    predicted_se : dict name -> standard error (m or rad) at ``noise`` of the
        free parameters (held: None)
    """

    names: tuple
    singular_values: np.ndarray
    rank: int
    condition: float
    condition_all: float
    free: tuple
    held: tuple
    null_directions: list
    predicted_se: dict
    noise: float
    null_vectors: np.ndarray = None
    recognised: list = None
    #: number of directions above the threshold (may exceed len(free): a
    #: kind is freed whole, and at most ``max_free`` are freed)
    identifiable_directions: int = None
    max_free: int = None

    def describe_null(self, k: int) -> str:
        sig, comp = self.null_directions[k]
        terms = " ".join(f"{c:+.2f} {n}" for n, c in comp.items())
        return f"{terms} (singular value {sig:.3g} m per prior unit)"

    def to_dict(self) -> dict:
        return {"parameters": list(self.names), "rank": self.rank,
                "condition_number": self.condition,
                "condition_number_all": self.condition_all,
                "singular_values_m_per_prior_unit": self.singular_values.tolist(),
                "free": list(self.free), "held_at_nominal": list(self.held),
                "unidentifiable_directions": [
                    {"singular_value": s, "combination": c} for s, c in self.null_directions],
                "recognised_in_the_unidentifiable_space": list(self.recognised or []),
                "identifiable_directions": self.identifiable_directions,
                "max_free": self.max_free,
                "predicted_standard_error": self.predicted_se,
                "assumed_noise_m": self.noise}


def known_directions(robot) -> list:
    """Physically meaningful parameter directions (name, (18,) vector in m and
    rad) that :func:`identifiability` tries to recognise in the null space:
    base-frame translations in x and y, the rotation about Z, a common shift
    along the rails (= a z translation for vertical rails) and, per limb, a
    zero offset traded against the rod length (``dq0_i = -(L/h) dL_i`` with
    ``h = sqrt(L^2 - R^2)``, invisible at the centre of one height)."""
    out = []
    th = np.radians(robot.tower_angles_deg)
    e = np.stack([np.cos(th), np.sin(th)], 1)
    ed = np.stack([-np.sin(th), np.cos(th)], 1)

    def vec(**kw):
        x = np.zeros(N_PARAMS)
        for n, v in kw.items():
            x[NAMES.index(n)] = v
        return x

    for lab, v in (("x", np.array([1.0, 0.0])), ("y", np.array([0.0, 1.0]))):
        kw = {}
        for i in range(3):
            kw[f"da_{i + 1}"] = v @ e[i]
            kw[f"dtheta_{i + 1}"] = (v @ ed[i]) / robot.a
        out.append((f"translation of the base frame along {lab} (probe heights on a flat bed "
                    f"cannot see it)", vec(**kw)))
    out.append(("rotation of the base frame about Z",
                vec(**{f"dtheta_{i}": robot.R / robot.a for i in (1, 2, 3)})))
    out.append(("common shift of the three carriage zero offsets (moves the frame along Z)",
                vec(**{f"dq0_{i}": 1.0 for i in (1, 2, 3)})))
    h = math.sqrt(robot.L ** 2 - robot.R ** 2)
    out.append(("common rod length change traded against the zero offsets",
                vec(**{f"dL_{i}": 1e-3 for i in (1, 2, 3)},
                    **{f"dq0_{i}": -1e-3 * robot.L / h for i in (1, 2, 3)})))
    for i in (1, 2, 3):
        out.append((f"rod length {i} traded against zero offset {i}",
                    vec(**{f"dL_{i}": 1e-3, f"dq0_{i}": -1e-3 * robot.L / h})))
    return out


def _name_null(N, names, sc, robot):
    """Descriptions of the null space rows N (k, n; scaled units): known
    directions that lie in it (overlap > 0.99) first, then the rest."""
    out = []
    if N.shape[0] == 0:
        return out
    Q = np.zeros((0, N.shape[1]))
    if robot is not None:
        idx = [NAMES.index(n) for n in names]
        for label, v in known_directions(robot):
            vs = v[idx] / sc
            if not np.any(vs) or np.linalg.norm(v) - np.linalg.norm(v[idx]) > 1e-12:
                continue
            vs = vs / np.linalg.norm(vs)
            inside = np.linalg.norm(N @ vs)
            resid = vs - Q.T @ (Q @ vs)
            if inside > 0.99 and np.linalg.norm(resid) > 0.1 and Q.shape[0] < N.shape[0]:
                out.append(label)
                Q = np.vstack([Q, resid / np.linalg.norm(resid)])
    return out


def identifiability(J, names, noise: float = 1e-5, robot=None,
                    max_free: int | None = None) -> Identifiability:
    """Rank, condition number and unidentifiable directions of Jacobian J
    (rows: residuals, columns: all 18 parameters) restricted to ``names``.

    A direction counts as unidentifiable when its singular value is below
    ``REL_TOL`` sigma_1 (exactly invisible) or when ``noise / sigma`` exceeds
    ``SE_FRACTION`` prior units (the data would fit it to noise). Which
    parameters to hold: going through :data:`PRIORITY`, a parameter is kept
    free when the free set's smallest singular value stays above the same
    threshold; the rest are held at nominal. The parameters of one kind (e.g.
    dL_1, dL_2, dL_3) are kept or held together: a tower's numbering must not
    decide which of them the fit frees. ``max_free`` caps the number kept free
    (:func:`fit` passes the number of distinct residual rows minus one, so
    that the fit leaves a residual to judge it by).
    """
    names = tuple(names)
    idx = [NAMES.index(n) for n in names]
    sc = scales(names)
    Js = np.asarray(J)[:, idx] * sc[None, :]
    if Js.shape[0] == 0 or not names:
        raise FitError("no measurements or no parameters to identify")
    # Js = Q R: R (n x n) has Js's singular values and right vectors, and
    # the columns of any subset of R those of the same subset of Js
    R = np.linalg.qr(Js, mode="r") if Js.shape[0] > Js.shape[1] else Js
    _, svals, Vt = np.linalg.svd(R, full_matrices=True)
    svals = np.concatenate([svals, np.zeros(len(names) - svals.size)])
    thr = max(REL_TOL * svals[0], noise / SE_FRACTION)
    rank = n_ident = int((svals > thr).sum())
    null = []
    for k in range(rank, len(names)):
        v = Vt[k]
        order = np.argsort(-np.abs(v))
        comp = {names[j]: float(v[j]) for j in order if abs(v[j]) >= 0.2}
        if not comp:
            comp = {names[order[0]]: float(v[order[0]])}
        null.append((float(svals[k]), comp))
    # which parameters to keep free: in PRIORITY order, each group (the asked
    # parameters of one kind, all towers together) that keeps the free set's
    # smallest singular value above the threshold. A group is kept or held
    # whole, so that the choice does not depend on how the towers are numbered.
    cap = rank if max_free is None else min(rank, int(max_free))
    free_idx: list = []
    for kind in PRIORITY:
        group = [j for j in range(len(names)) if names[j].rsplit("_", 1)[0] == kind]
        if not group or len(free_idx) + len(group) > cap:
            continue
        trial = free_idx + group
        if np.linalg.svd(R[:, trial], compute_uv=False)[-1] > thr:
            free_idx = trial
    free_idx = sorted(free_idx)
    rank = len(free_idx)
    free = tuple(names[j] for j in free_idx)
    held = tuple(n for n in names if n not in free)
    pse = {n: None for n in names}
    if rank:
        Jf = Js[:, free_idx]
        cov = np.linalg.pinv(Jf.T @ Jf) * noise ** 2
        for j, n in zip(range(len(free)), free):
            pse[n] = float(math.sqrt(max(cov[j, j], 0.0)) * sc[names.index(n)])
    # condition numbers: of the free set (the fit's), and of all asked (None
    # when some direction is exactly invisible: strict JSON has no infinity)
    cond = float(np.linalg.cond(R[:, free_idx])) if rank else None
    cond_all = float(svals[0] / svals[-1]) if svals[-1] > REL_TOL * svals[0] else None
    Nv = Vt[len(svals) - len(null):] if null else np.zeros((0, len(names)))
    return Identifiability(names, svals, rank, cond, cond_all, free, held, null, pse, noise,
                           Nv, _name_null(Nv, names, sc, robot), n_ident,
                           None if max_free is None else int(max_free))


# --------------------------------------------------------------------------- #
@dataclass
class FitResult:
    """Outcome of :func:`fit`.

    Attributes
    ----------
    errors : GeometryErrors, the fitted errors (held ones at nominal 0)
    geometry : Geometry of the fitted errors
    std_errors : dict name -> standard error (m or rad) of the free ones
    ident : Identifiability at the nominal start
    residual_before, residual_after : arrays of residuals, m
    rms_before, rms_after : float, m (RMS over residual rows)
    sigma : float, m, residual standard deviation after the fit
    at_bound : tuple of names ending at their bound
    nfev : int
    """

    mode: str
    errors: GeometryErrors
    geometry: Geometry
    std_errors: dict
    covariance: np.ndarray
    ident: Identifiability
    residual_before: np.ndarray
    residual_after: np.ndarray
    rms_before: float
    rms_after: float
    sigma: float
    at_bound: tuple
    nfev: int
    message: str


def distinct_poses(q, tol: float = 1e-7) -> int:
    """Number of distinct commanded slider triples among q (N, 3) m (equal to
    ``tol``)."""
    q = np.asarray(q, dtype=float)
    if q.size == 0:
        return 0
    return int(np.unique(np.round(q / tol).astype(np.int64), axis=0).shape[0])


def _compact(names) -> str:
    """``names`` with whole groups written as the group (dq0 for dq0_1..3)."""
    names = list(names)
    out = []
    for g in GROUPS:
        members = [f"{g}_{i}" for i in (1, 2, 3)]
        if all(m in names for m in members):
            out.append(g)
        else:
            out += [m for m in members if m in names]
    return ",".join(out)


def _why_held(ident: Identifiability, what: str, distinct_rows: int) -> str:
    """Why the parameters ``ident.held`` are held, for a message."""
    if ident.max_free is not None and ident.identifiable_directions > ident.max_free:
        return (f"{what} give {distinct_rows} distinct residual rows, which can determine at "
                f"most {ident.max_free} parameters with a residual left to check the fit")
    weak = ident.names and len(ident.names) - ident.identifiable_directions
    return (f"of the {len(ident.names)} parameter combinations asked, {weak} are invisible "
            f"to {what} or determined to worse than {SE_FRACTION:g} of their prior size "
            f"(1 mm, 0.5 deg) at the assumed noise {ident.noise:g} m")


def _least_squares(least_squares, fun, x0, jac, lim, sc, max_nfev):
    return least_squares(fun, x0, jac=jac, bounds=(-lim, lim), x_scale=sc, method="trf",
                         xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=max_nfev)


def fit(robot, mode: str, q, p=None, z_bed=None, names=NAMES, noise: float = 1e-5,
        start: GeometryErrors | None = None, max_nfev: int = 200) -> FitResult:
    """Fit the geometric errors ``names`` to measurements.

    Parameters
    ----------
    robot : RobotParams (nominal)
    mode : "full" or "probe"
    q : (N, 3) m, commanded sliders of each measurement
    p : (N, 3) m, measured platform positions (full mode)
    z_bed : float, m, bed height (probe mode)
    names : parameters to fit; unidentifiable ones are held at nominal
    noise : float, m, assumed measurement noise for the identifiability test

    Raises
    ------
    FitError
        fewer than 2 distinct residual rows, nothing identifiable, in full
        mode an asked parameter the poses leave undetermined (holding it
        would bias the others), or no convergence. At most (distinct
        residual rows - 1) parameters are freed.
    """
    # the matrices are small (a few hundred rows, 18 columns): a multi-threaded
    # BLAS only adds contention (measured 0.15 s against 0.004 s per SVD of a
    # 600 x 18 matrix on a loaded 2-core machine), so the fit uses one thread
    with threadpool_limits(limits=1, user_api="blas"):
        return _fit(robot, mode, q, p, z_bed, names, noise, start, max_nfev)


def _fit(robot, mode, q, p, z_bed, names, noise, start, max_nfev) -> FitResult:
    from scipy.optimize import least_squares

    if mode not in ("full", "probe"):
        raise ParameterError(f"mode must be 'full' or 'probe', got {mode!r}", keys=("mode",))
    names = tuple(names)
    q = np.asarray(q, dtype=float)
    x_start = (start or GeometryErrors()).to_vector()
    g0 = Geometry(robot, GeometryErrors.from_vector(x_start))
    r0, J0 = residual_jacobian(g0, mode, q, p, z_bed)
    per = 3 if mode == "full" else 1
    n_poses = distinct_poses(q)
    distinct_rows = n_poses * per
    what = f"{q.shape[0]} {mode}-mode measurement{'s' if q.shape[0] != 1 else ''}"
    if n_poses < q.shape[0]:
        what += f" at {n_poses} distinct pose{'s' if n_poses != 1 else ''}"
    if distinct_rows < 2:
        raise FitError(f"too few measurements: {what} give {distinct_rows} distinct residual "
                       f"row; a fit needs at least 2 (one parameter and a residual to judge it)")
    # a pose measured again averages its noise but says nothing new about the
    # geometry: at most (distinct rows - 1) parameters, so that a residual is
    # left that can show a wrong model
    ident = identifiability(J0, names, noise, robot, max_free=distinct_rows - 1)
    if ident.rank == 0:
        raise FitError(f"the measurements identify none of the parameters asked for "
                       f"({_compact(names)}): " + _why_held(ident, what, distinct_rows))
    if mode == "full" and ident.held:
        # 3-D positions in the base frame determine all 18 parameters when the
        # poses spread over the workspace: a parameter they leave undetermined
        # is a property of these poses, and holding it would bias the others
        capped = distinct_rows <= len(names)
        head = (f"too few measurements: {what} give {distinct_rows} distinct residual rows "
                f"for {len(names)} parameters; at least {len(names) // per + 1} distinct poses "
                f"are needed (and about 3x that for useful standard errors). "
                if capped else "")
        raise FitError(
            head + f"these measurements do not determine {_compact(ident.held)}: "
            + _why_held(ident, what, distinct_rows)
            + f"; holding them at nominal would bias the {len(ident.free)} fitted ones "
              f"({_compact(ident.free)}) by whatever their true errors are. Measure poses "
              f"spread over the workspace at several heights (lindelta calibrate --plan), or "
              f"ask only for what these data determine (--params {_compact(ident.free)})")
    free_idx = np.array([NAMES.index(n) for n in ident.free])
    sc = scales(ident.free)
    lim = BOUND_PRIOR_UNITS * sc

    def fun(xf):
        x = x_start.copy()
        x[free_idx] = xf
        r, _ = residual_jacobian(Geometry(robot, GeometryErrors.from_vector(x)), mode, q, p, z_bed)
        return np.where(np.isfinite(r), r, 1.0)

    def jac(xf):
        x = x_start.copy()
        x[free_idx] = xf
        _, J = residual_jacobian(Geometry(robot, GeometryErrors.from_vector(x)), mode, q, p, z_bed)
        return np.where(np.isfinite(J), J, 0.0)[:, free_idx]

    x0f = np.clip(x_start[free_idx], -lim * 0.999, lim * 0.999)
    res = _least_squares(least_squares, fun, x0f, jac, lim, sc, max_nfev)
    if res.status <= 0 or not np.isfinite(res.cost):
        raise FitError(f"the {mode}-mode fit did not converge: {res.message} after "
                       f"{res.nfev} evaluations; check that the measurements belong to this "
                       f"robot configuration")
    x = x_start.copy()
    x[free_idx] = res.x
    errors = GeometryErrors.from_vector(x)
    geom = Geometry(robot, errors)
    r1, J1 = residual_jacobian(geom, mode, q, p, z_bed)
    n_rows = r0.size
    dof = n_rows - len(free_idx)
    sigma = float(math.sqrt(float(r1 @ r1) / dof))
    Jf = J1[:, free_idx] * sc[None, :]
    cov_s = np.linalg.pinv(Jf.T @ Jf) * sigma ** 2
    cov = cov_s * np.outer(sc, sc)
    se = {n: float(math.sqrt(max(cov[j, j], 0.0))) for j, n in enumerate(ident.free)}
    at_bound = tuple(n for j, n in enumerate(ident.free) if abs(res.x[j]) >= lim[j] * (1 - 1e-6))
    rms = lambda r: float(math.sqrt(np.mean(r * r)))  # noqa: E731
    return FitResult(mode, errors, geom, se, cov, ident, r0, r1, rms(r0), rms(r1), sigma,
                     at_bound, int(res.nfev), str(res.message))
