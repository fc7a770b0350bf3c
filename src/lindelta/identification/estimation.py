"""Identification from a log: filtering, bounded least squares, report.

The log
-------
A CSV file, one row per sample, with a header line naming the columns;
lines starting with ``#`` are comments. Required columns (SI units):

    t    time, s, strictly increasing (uniform sampling is not required, but
         the filter assumes it: the sample step may vary by at most 1 %)
    q1, q2, q3   slider positions along the rails, m (measured: encoder)
    f1, f2, f3   actuator forces, N

A column may carry lindelta's unit suffix (``t_s``, ``q1_m``, ``f1_n``), so
a lindelta run's ``timeseries.csv`` is a log as it is. Other columns are
ignored. The force of row k is the force commanded at t_k and held until
t_(k+1) (a zero-order hold, how lindelta and most drives log it); the fit
uses the mid-point value ``(f_(k-1) + f_k) / 2`` at t_k, which removes the
hold's half-sample delay. :func:`write_log` writes the format.

The fit
-------
1. Positions pass a zero-phase Butterworth low-pass (``scipy.signal.butter``
   + ``sosfiltfilt``, order 4, cut-off :data:`DEFAULT_CUTOFF` Hz unless
   given); velocities and accelerations are central differences of the
   filtered positions. The forces are not filtered by default: Coulomb
   friction makes them jump when a slider reverses, a filter smears that
   jump over its impulse response while ``sign(qd)`` still switches at once,
   and that mismatch biased the friction estimates by 2-6 % in the MuJoCo
   tests; white force noise needs no filter in least squares. With
   ``filter_force=True`` they pass the same filter as the positions.
2. The first and last ``3 / cutoff`` s are dropped (filter edges), and so is
   each rail equation of a sample whose slider moves slower than ``v_min``
   (:data:`DEFAULT_V_MIN`; near standstill the Coulomb term is ill-defined),
   and every sample closer than ``reversal_window`` (default ``1 / cutoff``)
   to a reversal of any slider: there Coulomb friction makes the true
   acceleration jump, and the filtered acceleration smears the jump over the
   filter's impulse response. Without this window the friction estimates on
   MuJoCo were 2-8 % off; with it, within 1.2 % (tests and
   ``examples/identify_mujoco.py``).
3. The last ``holdout`` share of the log (by time) is kept out of the fit and
   used to measure the force-prediction RMSE.
4. The stacked regressor is checked: the condition number of its
   column-normalised form must not exceed ``cond_max``, else the log is
   refused, naming the parameter combinations that are barely excited.
5. Least squares on the column-normalised regressor; if the unconstrained
   solution has a negative mass or friction, ``scipy.optimize.lsq_linear``
   (bounded-variable least squares) with all parameters >= 0 instead.

Standard errors are ``sqrt(diag(s^2 (Y^T Y)^-1))`` with ``s^2`` the residual
variance (times ``sqrt(fs / (2 cutoff))`` when the forces are filtered:
then only about one sample in ``fs / (2 cutoff)`` carries independent
noise). They describe noise, not model error.
"""

from __future__ import annotations

import io as _io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError, ParameterError, WorkspaceError
from ..io import atomic_write_text
from ..params import RobotParams
from .. import regressor as R

#: Default low-pass cut-off, Hz.
DEFAULT_CUTOFF = 20.0
#: Default speed below which a rail equation is not fitted, m/s.
DEFAULT_V_MIN = 0.01
#: Largest accepted condition number of the column-normalised regressor.
DEFAULT_COND_MAX = 1000.0
#: Fewest samples a fit accepts (after trimming), per parameter.
MIN_SAMPLES_PER_PARAMETER = 20
MIN_SAMPLES = 200

_ALIASES = {"t": ("t", "t_s"), "q1": ("q1", "q1_m"), "q2": ("q2", "q2_m"), "q3": ("q3", "q3_m"),
            "f1": ("f1", "f1_n", "f1_N"), "f2": ("f2", "f2_n", "f2_N"),
            "f3": ("f3", "f3_n", "f3_N")}


class PoorExcitationError(ParameterError):
    """The log does not excite every parameter: ``parameters`` names those
    that cannot be told apart, ``cond`` is the condition number."""

    def __init__(self, message, parameters=(), cond=float("inf")):
        super().__init__(message, keys=tuple(parameters))
        self.parameters = tuple(parameters)
        self.cond = cond


@dataclass
class Log:
    """A measured run: t (N,) s, q (N, 3) m, f (N, 3) N, and where it came from."""

    t: np.ndarray
    q: np.ndarray
    f: np.ndarray
    source: str = "<log>"


def read_log(path) -> Log:
    """Read a log CSV (module docstring). ConfigError names the file, and
    the column or row, for anything wrong."""
    p = Path(path)
    src = str(p)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{src}: log file does not exist", source=src) from None
    except IsADirectoryError:
        raise ConfigError(f"{src}: is a directory, not a log file", source=src) from None
    except UnicodeDecodeError:
        raise ConfigError(f"{src}: not a log: not UTF-8 text", source=src) from None
    except OSError as exc:
        raise ConfigError(f"{src}: cannot read log: {exc.strerror or exc}", source=src) from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise ConfigError(f"{src}: the log is empty (no header line)", source=src)
    names = [n.strip() for n in lines[0].split(",")]
    cols = {}
    for key, aliases in _ALIASES.items():
        found = [names.index(a) for a in aliases if a in names]
        if not found:
            raise ConfigError(f"{src}: the log has no column {key!r} (required: t, q1, q2, q3, "
                              f"f1, f2, f3, with or without unit suffix _s, _m, _n; found "
                              f"{', '.join(names[:12])})", source=src, key=key)
        cols[key] = found[0]
    try:
        data = np.loadtxt(_io.StringIO("\n".join(lines[1:])), delimiter=",", ndmin=2,
                          dtype=float) if len(lines) > 1 else np.empty((0, len(names)))
    except ValueError as exc:
        raise ConfigError(f"{src}: a row is not numbers: {exc}", source=src) from None
    if data.shape[0] and data.shape[1] != len(names):
        raise ConfigError(f"{src}: {data.shape[1]} values per row but {len(names)} column names",
                          source=src)
    t = data[:, cols["t"]]
    q = data[:, [cols["q1"], cols["q2"], cols["q3"]]]
    f = data[:, [cols["f1"], cols["f2"], cols["f3"]]]
    log = Log(t.copy(), np.ascontiguousarray(q), np.ascontiguousarray(f), src)
    check_log(log)
    return log


def check_log(log: Log) -> None:
    """Refuse a log with NaN, non-monotonic time, uneven sampling or too few samples."""
    src = log.source
    t, q, f = np.asarray(log.t, float), np.asarray(log.q, float), np.asarray(log.f, float)
    if t.ndim != 1 or q.shape != (t.size, 3) or f.shape != (t.size, 3):
        raise ConfigError(f"{src}: t must be (N,), q and f (N, 3); got {t.shape}, {q.shape}, "
                          f"{f.shape}", source=src)
    for name, arr in (("t", t[:, None]), ("q", q), ("f", f)):
        bad = ~np.isfinite(arr).all(axis=1)
        if bad.any():
            k = int(np.argmax(bad))
            raise ConfigError(f"{src}: sample {k} (t = {t[k]!r}) has a non-finite {name} "
                              f"({arr[k].tolist()}); {int(bad.sum())} such samples; remove or "
                              f"repair them (nothing is fitted silently)", source=src, key=name)
    if t.size < MIN_SAMPLES:
        raise ConfigError(f"{src}: only {t.size} samples; at least {MIN_SAMPLES} are needed",
                          source=src)
    dt = np.diff(t)
    if not (dt > 0).all():
        k = int(np.argmax(~(dt > 0)))
        raise ConfigError(f"{src}: time is not strictly increasing at sample {k + 1} (t = "
                          f"{t[k]!r} then {t[k + 1]!r})", source=src, key="t")
    med = float(np.median(dt))
    if np.abs(dt - med).max() > 0.01 * med:
        k = int(np.argmax(np.abs(dt - med)))
        raise ConfigError(f"{src}: uneven sampling: step {dt[k]:.6g} s at sample {k + 1} against "
                          f"the median {med:.6g} s (at most 1 % difference; resample the log)",
                          source=src, key="t")


def write_log(path, t, q, f, comment: str = "") -> Path:
    """Write a log CSV (columns t_s, q1_m..q3_m, f1_n..f3_n), atomically."""
    t = np.asarray(t, float).reshape(-1, 1)
    data = np.hstack([t, np.asarray(q, float).reshape(-1, 3), np.asarray(f, float).reshape(-1, 3)])
    buf = _io.StringIO()
    buf.write("# lindelta identification log: t (s), slider positions q (m), actuator forces f (N)"
              "; f_k is held from t_k to t_(k+1)\n")
    if comment:
        buf.write("# " + " ".join(comment.split()) + "\n")
    buf.write("t_s,q1_m,q2_m,q3_m,f1_n,f2_n,f3_n\n")
    np.savetxt(buf, data, fmt="%.12g", delimiter=",")
    return atomic_write_text(path, buf.getvalue())


# --------------------------------------------------------------------------- #
@dataclass
class Prepared:
    """Filtered samples: t, q, qd, qdd, f (mid-point, filtered), all (N, 3)
    except t; ``keep`` (N,) marks samples inside the trimmed span."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    f: np.ndarray
    keep: np.ndarray
    fs: float
    cutoff: float


def prepare(log: Log, cutoff: float = DEFAULT_CUTOFF, order: int = 4,
            filter_force: bool = False) -> Prepared:
    """Zero-phase low-pass of q and f, derivatives of q, trimmed edges."""
    from scipy.signal import butter, sosfiltfilt

    check_log(log)
    t = np.asarray(log.t, float)
    dt = float(np.median(np.diff(t)))
    fs = 1.0 / dt
    try:
        cutoff = float(cutoff)
    except (TypeError, ValueError):
        raise ParameterError(f"cutoff must be a number (Hz), got {cutoff!r}", keys=("cutoff",)) from None
    if not (math.isfinite(cutoff) and 0 < cutoff < 0.5 * fs):
        raise ParameterError(f"cutoff must be in (0, {0.5 * fs:.6g}) Hz (below half the sample "
                             f"rate {fs:.6g} Hz of {log.source}), got {cutoff!r}", keys=("cutoff",))
    f = np.asarray(log.f, float)
    fmid = f.copy()
    fmid[1:] = 0.5 * (f[1:] + f[:-1])
    sos = butter(order, cutoff, btype="low", fs=fs, output="sos")
    if t.size <= 3 * (2 * len(sos) + 1):
        raise ConfigError(f"{log.source}: {t.size} samples are too few for the filter",
                          source=log.source)
    qf = sosfiltfilt(sos, log.q, axis=0)
    ff = sosfiltfilt(sos, fmid, axis=0) if filter_force else fmid
    qd = np.gradient(qf, t, axis=0)
    qdd = np.gradient(qd, t, axis=0)
    edge = 3.0 / cutoff
    keep = (t >= t[0] + edge) & (t <= t[-1] - edge)
    return Prepared(t, np.ascontiguousarray(qf), np.ascontiguousarray(qd),
                    np.ascontiguousarray(qdd), np.ascontiguousarray(ff), keep, fs, cutoff)


# --------------------------------------------------------------------------- #
@dataclass
class Identification:
    """Outcome of :func:`identify` (all arrays in SI units).

    Attributes
    ----------
    model : str                       "exact" or "lumped"
    names, units : tuple of str       parameter names and units
    theta, se : (n,)                  estimates and standard errors
    nominal : (n,)                    the robot file's values (friction 0)
    cond : float                      condition number of the fitted, column-normalised regressor
    rmse : (3,) N                     held-out force RMSE per rail
    rmse_fit : (3,) N                 RMSE on the fitted part
    peak_force : float, N             largest |f| over the held-out part
    robot : RobotParams               the identified robot
    friction : (6,)                   b_1..3 (N s/m), F_1..3 (N)
    t_holdout, f_holdout, f_pred : held-out times (M,), measured and predicted forces (M, 3)
    extra : dict                      model-specific figures (w for the lumped model)
    settings : dict                   cutoff, v_min, holdout, samples used
    """

    model: str
    names: tuple
    units: tuple
    theta: np.ndarray
    se: np.ndarray
    nominal: np.ndarray
    cond: float
    rmse: np.ndarray
    rmse_fit: np.ndarray
    peak_force: float
    robot: RobotParams
    friction: np.ndarray
    t_holdout: np.ndarray
    f_holdout: np.ndarray
    f_pred: np.ndarray
    extra: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)

    @property
    def rmse_relative(self) -> float:
        """Largest held-out RMSE over the rails, relative to the peak force."""
        return float(self.rmse.max() / self.peak_force)

    def summary(self) -> dict:
        return {
            "model": self.model,
            "parameters": {n: {"value": float(v), "standard_error": float(s), "unit": u,
                               "nominal": float(m)}
                           for n, v, s, u, m in zip(self.names, self.theta, self.se, self.units,
                                                    self.nominal)},
            "condition_number": self.cond,
            "holdout_rmse_n": self.rmse.tolist(),
            "fit_rmse_n": self.rmse_fit.tolist(),
            "holdout_peak_force_n": self.peak_force,
            "holdout_rmse_relative_to_peak": self.rmse_relative,
            "extra": self.extra,
            "settings": self.settings,
        }


def poorly_excited(W: np.ndarray, names, cond_max: float, tol: float = 0.2):
    """Parameter groups whose combination is barely excited: for each
    right singular vector of the column-normalised W whose singular value is
    below s_max / cond_max, the parameters with a component above ``tol``
    (relative to the largest). Returns a list of (sigma ratio, names)."""
    A = W / R.column_scales(W)
    if A.shape[0] > 20 * A.shape[1]:
        A = np.linalg.qr(A, mode="r")      # same singular values and right vectors
    _, s, Vt = np.linalg.svd(A, full_matrices=False)
    out = []
    for sv, v in zip(s, Vt):
        if sv * cond_max < s[0]:
            v = np.abs(v) / np.abs(v).max()
            out.append((float(sv / s[0]), tuple(n for n, c in zip(names, v) if c > tol)))
    return out


def _bounded_fit(W, F, se_factor=1.0):
    """Bounded least squares (all parameters >= 0) on the column-normalised
    W; returns (theta, standard errors, active-bound mask)."""
    from scipy.optimize import lsq_linear

    n = W.shape[1]
    scale = R.column_scales(W)
    A = W / scale
    G = A.T @ A
    x = np.linalg.solve(G, A.T @ F)     # unconstrained (cond(G) = cond(A)^2 <= 1e6 here)
    active = np.zeros(n, dtype=bool)
    if (x < 0).any():                   # a bound is active: bounded least squares
        res = lsq_linear(A, F, bounds=(np.zeros(n), np.full(n, np.inf)), method="bvls")
        x, active = res.x, res.active_mask != 0
    theta = x / scale
    r = F - W @ theta
    s2 = float(r @ r) / max(1, W.shape[0] - n)
    cov = s2 * np.linalg.inv(G) / np.outer(scale, scale)
    se = np.sqrt(np.clip(np.diag(cov), 0, None)) * se_factor
    return theta, se, active


def identify(log: Log, robot: RobotParams, model: str = "exact", cutoff: float = DEFAULT_CUTOFF,
             v_min: float = DEFAULT_V_MIN, holdout: float = 0.2,
             cond_max: float = DEFAULT_COND_MAX, coulomb_velocity: float = 0.0,
             filter_force: bool = False, reversal_window: float | None = None) -> Identification:
    """Identify the parameters of ``model`` from ``log`` (module docstring).

    Parameters
    ----------
    log : Log
    robot : RobotParams
        Geometry and gravity of the logged robot; its masses are the nominal
        values reported beside the estimates.
    model : "exact" (m_P, m_s, m_l + friction) or "lumped" (m_s_bar, m_p_bar + friction)
    cutoff : float, Hz
    v_min : float, m/s
        Rail equations of samples with |qd_i| below this are not fitted.
    reversal_window : float or None, s
        Samples closer than this to a reversal of any slider are not fitted
        (the filtered acceleration smears the jump that Coulomb friction
        makes there); None: ``1 / cutoff``.
    holdout : float in (0, 0.5]
        Share of the log (its end) kept out of the fit for validation.
    cond_max : float
        Largest accepted condition number of the column-normalised regressor.
    coulomb_velocity : float, m/s
        0: Coulomb term sign(qd); > 0: tanh(qd / coulomb_velocity).

    Raises
    ------
    PoorExcitationError
        The regressor's condition number exceeds ``cond_max``.
    ConfigError
        A bad log (see :func:`check_log`) or too few usable samples.
    """
    par = R.parametrisation(model)
    if model not in ("exact", "lumped"):
        raise ParameterError(f"model must be 'exact' or 'lumped', got {model!r}", keys=("model",))
    if not (isinstance(holdout, (int, float)) and 0 < holdout <= 0.5):
        raise ParameterError(f"holdout must be in (0, 0.5], got {holdout!r}", keys=("holdout",))
    if not (isinstance(v_min, (int, float)) and v_min >= 0):
        raise ParameterError(f"v_min must be >= 0 m/s, got {v_min!r}", keys=("v_min",))
    if not (isinstance(cond_max, (int, float)) and cond_max > 1):
        raise ParameterError(f"cond_max must be > 1, got {cond_max!r}", keys=("cond_max",))
    pre = prepare(log, cutoff, filter_force=filter_force)
    try:
        Y = R.model_regressor(robot, pre.q, pre.qd, pre.qdd, model, coulomb_velocity)
    except WorkspaceError as exc:
        raise WorkspaceError(f"{log.source}: the logged positions do not fit the robot's "
                             f"geometry (wrong --robot file, or q not in m?): {exc}") from None
    n = par.n
    t = pre.t
    t_split = t[pre.keep][0] + (1.0 - holdout) * (t[pre.keep][-1] - t[pre.keep][0])
    fit_s = pre.keep & (t < t_split)
    val_s = pre.keep & (t >= t_split)
    moving = np.abs(pre.qd) >= v_min                       # (N, 3) rail equations
    win = 1.0 / pre.cutoff if reversal_window is None else float(reversal_window)
    if win > 0:
        sgn = np.sign(pre.qd)
        flips = np.flatnonzero((sgn[1:] * sgn[:-1] < 0).any(axis=1))
        near = np.zeros(t.size, dtype=bool)
        if flips.size:
            tf = 0.5 * (t[flips] + t[flips + 1])
            idx = np.searchsorted(tf, t)
            lo = np.abs(t - tf[np.clip(idx - 1, 0, tf.size - 1)])
            hi = np.abs(t - tf[np.clip(idx, 0, tf.size - 1)])
            near = np.minimum(lo, hi) < win
        moving &= ~near[:, None]
    rows_fit = (fit_s[:, None] & moving).ravel()
    W_all = R.stack(Y)
    F_all = pre.f.ravel()
    W, F = W_all[rows_fit], F_all[rows_fit]
    need = max(MIN_SAMPLES, MIN_SAMPLES_PER_PARAMETER * n)
    if W.shape[0] < need:
        raise ConfigError(f"{log.source}: only {W.shape[0]} usable rail equations in the fitted "
                          f"part (moving faster than v_min = {v_min} m/s, away from the filter "
                          f"edges and from reversals); at least {need} are needed", source=log.source)
    cond = R.condition_number(W)
    if not cond <= cond_max:
        groups = poorly_excited(W, par.names, cond_max)
        names = sorted({nm for _, g in groups for nm in g}, key=par.names.index)
        text = "; ".join(f"{{{', '.join(g)}}} (singular value {r:.2g} of the largest)"
                         for r, g in groups)
        raise PoorExcitationError(
            f"{log.source}: excitation too poor to identify the {model} model: condition number "
            f"{cond:.3g} of the column-normalised regressor exceeds the bound {cond_max:g}; "
            f"these parameters cannot be told apart: {text}. Use an exciting trajectory "
            f"('lindelta excite')", parameters=names, cond=cond)
    corr = math.sqrt(max(1.0, pre.fs / (2.0 * pre.cutoff))) if filter_force else 1.0
    theta, se, active = _bounded_fit(W, F, corr)
    # validation on the held-out part (every sample, moving or not)
    f_pred = (Y[val_s] @ theta)
    f_meas = pre.f[val_s]
    rmse = np.sqrt(np.mean((f_pred - f_meas) ** 2, axis=0))
    fit_pred = Y[fit_s] @ theta
    rmse_fit = np.sqrt(np.mean((fit_pred - pre.f[fit_s]) ** 2, axis=0))
    peak = float(np.abs(f_meas).max())
    friction = theta[-6:].copy()
    nominal = R.physical_parameters(robot, model)
    if model == "exact":
        mP, ms, ml = theta[:3]
        ident = robot.replace(m_p=max(mP, 1e-9), m_load=0.0, m_s=max(ms, 1e-9), m_l=ml)
        extra = {"m_P_note": "m_P = m_p + m_load: only the sum is identifiable; written as m_p"}
    else:
        msb, mpb = theta[:2]
        ident = robot.replace(m_p=max(mpb, 1e-9), m_load=0.0, m_s=max(msb, 1e-9), m_l=0.0)
        extra = {"total_moving_mass_kg": float(3 * msb + mpb)}
        # w needs m_s, m_P and m_l: from an exact-model fit of the same rows
        We = R.stack(R.model_regressor(robot, pre.q, pre.qd, pre.qdd, "exact",
                                       coulomb_velocity))[rows_fit]
        if R.condition_number(We) <= cond_max:
            te, _, _ = _bounded_fit(We, F, corr)
            mP, ms, ml = te[:3]
            extra["exact_fit_masses_kg"] = {"m_P": float(mP), "m_s": float(ms), "m_l": float(ml)}
            if ml > 0:
                extra["w_s"] = float(1.0 - (msb - ms) / (2.0 * ml))
                extra["w_p"] = float((mpb - mP) / (6.0 * ml))
                extra["w_note"] = ("w from the identified m_s_bar (w_s) and m_p_bar (w_p) with "
                                   "m_s, m_P and m_l of an exact-model fit of the same log "
                                   "(docs/derivations.md 7.3)")
    settings = {"cutoff_hz": pre.cutoff, "filter": "Butterworth order 4, zero-phase (sosfiltfilt)",
                "sample_rate_hz": pre.fs, "v_min_m_s": v_min, "holdout": holdout,
                "reversal_window_s": win,
                "cond_max": cond_max, "rail_equations_fitted": int(W.shape[0]),
                "samples_held_out": int(val_s.sum()), "t_split_s": float(t_split),
                "coulomb_velocity_m_s": coulomb_velocity, "log": log.source,
                "filter_force": bool(filter_force),
                "active_bounds": [par.names[i] for i in np.flatnonzero(active)]}
    return Identification(model, par.names, par.units, theta, se, nominal, cond, rmse, rmse_fit,
                          peak, ident, friction, t[val_s], f_meas, f_pred, extra, settings)


# --------------------------------------------------------------------------- #
def robot_toml(ident: Identification, robot_name: str = "identified") -> str:
    """TOML text of the identified robot, loadable by ``lindelta.config.load_robot``;
    friction goes in a ``[plant]`` table (ignored by load_robot, usable in an
    experiment)."""
    rb = ident.robot.to_dict()
    lines = [f"# Robot identified by lindelta ({ident.model} model) from {ident.settings['log']}",
             f"# condition number {ident.cond:.4g}; held-out force RMSE "
             f"{', '.join(f'{x:.4g}' for x in ident.rmse)} N "
             f"({100 * ident.rmse_relative:.3g} % of the peak force)"]
    if ident.model == "exact":
        lines.append("# m_p holds the platform plus payload mass (only their sum is identifiable)")
    else:
        lines.append("# lumped model: m_s = m_s_bar and m_p = m_p_bar, m_l = 0 (the rods' masses "
                     "are inside them); use with model = 'mass-split' (any w) or 'rigid-rod'")
    lines.append(f'description = "{robot_name}: identified {ident.model} model"')
    lines.append("")
    lines.append("[robot]")
    for k, v in rb.items():
        lines.append(f"{k} = {json.dumps(v)}")
    lines.append("")
    lines.append("# identified rail friction: viscous (N s/m) and Coulomb (N) per rail")
    lines.append("[plant]")
    lines.append(f"viscous = {json.dumps([float(x) for x in ident.friction[:3]])}")
    lines.append(f"coulomb = {json.dumps([float(x) for x in ident.friction[3:]])}")
    return "\n".join(lines) + "\n"


def report_markdown(ident: Identification) -> str:
    s = ident.settings
    out = [f"# Identification report ({ident.model} model)", "",
           f"Log: `{s['log']}`; sample rate {s['sample_rate_hz']:.6g} Hz; zero-phase Butterworth "
           f"low-pass, order 4, cut-off {s['cutoff_hz']:g} Hz; rail equations with "
           f"|qd| < {s['v_min_m_s']} m/s not fitted; last {100 * s['holdout']:g} % of the log "
           f"(from t = {s['t_split_s']:.4g} s) held out.", "",
           f"Condition number of the column-normalised regressor: **{ident.cond:.4g}** "
           f"(bound {s['cond_max']:g}); {s['rail_equations_fitted']} rail equations fitted.", "",
           "| parameter | estimate | standard error | unit | robot file |",
           "|---|---:|---:|---|---:|"]
    for n, v, se, u, m in zip(ident.names, ident.theta, ident.se, ident.units, ident.nominal):
        out.append(f"| {n} | {v:.6g} | {se:.2g} | {u} | {m:.6g} |")
    out += ["", "Held-out force RMSE per rail: "
            + ", ".join(f"{x:.4g} N" for x in ident.rmse)
            + f"; peak |f| {ident.peak_force:.4g} N; worst rail "
              f"{100 * ident.rmse_relative:.3g} % of the peak.", ""]
    if ident.model == "exact":
        out.append("m_P = m_p + m_load: only the sum is identifiable (docs/derivations.md 7.3).")
    else:
        e = ident.extra
        out.append(f"Total moving mass 3 m_s_bar + m_p_bar = {e['total_moving_mass_kg']:.5g} kg.")
        if "w_s" in e:
            out.append(f"Mass split w from the identified lumped masses and the m_s, m_P, m_l of "
                       f"an exact-model fit of the same log: w_s = {e['w_s']:.4g} (slider side), "
                       f"w_p = {e['w_p']:.4g} (platform side). w itself is not identifiable from "
                       f"forces, and no single w makes the lumped model exact "
                       f"(docs/derivations.md 7.3).")
    if s["active_bounds"]:
        out.append("")
        out.append(f"At their bound (0): {', '.join(s['active_bounds'])}.")
    out += ["", "forces.png: measured and predicted force per rail over the held-out part; the "
                "short residual spikes sit at slider reversals, where Coulomb friction jumps "
                "faster than the position filter follows.",
            "", "Standard errors assume white force noise (corrected for the filter bandwidth "
                "when the forces are filtered); "
                "they do not include model error.", ""]
    return "\n".join(out)


def plot_forces(ident: Identification, path) -> Path:
    """Figure: measured and predicted force per rail over the held-out part,
    and the residual."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io import atomic_savefig

    fig, axes = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True)
    t = ident.t_holdout
    for i, ax in enumerate(axes):
        meas = "measured (filtered)" if ident.settings.get("filter_force") else "measured"
        ax.plot(t, ident.f_holdout[:, i], color="0.2", lw=1.2, label=meas)
        ax.plot(t, ident.f_pred[:, i], color="tab:orange", lw=1.0, ls="--", label="predicted")
        ax.plot(t, ident.f_holdout[:, i] - ident.f_pred[:, i], color="tab:red", lw=0.8,
                label="residual")
        ax.set_ylabel(f"f{i + 1} (N)")
        ax.set_title(f"rail {i + 1}: held-out RMSE {ident.rmse[i]:.3g} N "
                     f"({100 * ident.rmse[i] / ident.peak_force:.2g} % of peak)", fontsize=9)
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.955), ncol=3,
               fontsize=8, frameon=False)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(f"Measured vs predicted actuator force, held-out part ({ident.model} model)")
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    out = atomic_savefig(fig, path, dpi=120)
    plt.close(fig)
    return out
