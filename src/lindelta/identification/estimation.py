"""Identification from a log: filtering, bounded least squares, report.

The log
-------
A CSV file, one row per sample, with a header line naming the columns;
lines starting with ``#`` are comments. Required columns (SI units):

    t    time, s, strictly increasing; the sample step may vary by at most
         1 % (a log whose step varies is resampled onto a uniform grid
         before filtering: :func:`prepare`)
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
1. Positions pass a zero-phase Butterworth low-pass (:mod:`.lowpass`: the
   same numbers as ``scipy.signal.butter`` + ``sosfiltfilt``), order 4,
   cut-off :data:`DEFAULT_CUTOFF` Hz unless given); velocities and
   accelerations are central differences of the filtered positions. The forces are not filtered by default: Coulomb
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
   the MuJoCo log of ``examples/identify_mujoco.py`` were 0.9-5.0 % off;
   with it, within 0.21 %.
3. The last ``holdout`` share of the log (by time) is kept out of the fit and
   used to measure the force-prediction RMSE.
4. The stacked regressor is checked: the condition number of its
   column-normalised form must not exceed ``cond_max``, else the log is
   refused, naming the parameter combinations that are barely excited.
5. Least squares on the column-normalised regressor; if the unconstrained
   solution has a negative mass or friction, ``scipy.optimize.lsq_linear``
   (bounded-variable least squares) with all parameters >= 0 instead.
6. The fit is refused (:class:`LogDoesNotFitError`) when it shows that the
   log does not fit the robot: a mass at its bound 0, more than
   :data:`MAX_UNEXPLAINED` of the held-out force unexplained, or a moving
   mass :data:`MASS_RATIO_MAX` times off the robot file's.

The held-out RMSE is reported over every held-out sample and over those
farther than the reversal window from a reversal: the second is the one a
wrong model (geometry, mass split) shows in (docs/identification.md).

Standard errors are Newey-West (:func:`hac_covariance`), robust to the
residuals' correlation in time (the mid-point forces, the filtered
positions, filtered or coloured force noise); the white-noise values
``sqrt(diag(s^2 (Y^T Y)^-1))`` are kept beside them (``se_white``). They
describe noise, not model error.
"""

from __future__ import annotations

import io as _io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._util import read_bounded
from ..errors import ConfigError, ParameterError, WorkspaceError
from ..io import atomic_write_text
from ..params import RobotParams
from .. import regressor as R

from .defaults import DEFAULT_COND_MAX, DEFAULT_CUTOFF, DEFAULT_V_MIN  # noqa: E402,F401
#: Fewest samples a fit accepts (after trimming), per parameter.
MIN_SAMPLES_PER_PARAMETER = 20
MIN_SAMPLES = 200
#: Largest log read (bytes), and most samples: about 17 min at 1 kHz; the fit
#: holds about 1.2 kB per sample (regressors and their stacked copies).
MAX_LOG_BYTES = 512 * 2 ** 20
MAX_SAMPLES = 1_000_000
#: Largest share of the held-out force (RMS) a fit may leave unexplained.
MAX_UNEXPLAINED = 0.5
#: Largest ratio (either way) of the identified moving mass to the robot file's.
MASS_RATIO_MAX = 10.0
LUMPED_SUM_NOTE = ("3 m_s_bar + m_p_bar: the lumped model's moving mass, a least-squares "
                   "compromise that depends on the trajectory, not the robot's total moving "
                   "mass 3 m_s + m_P + 6 m_l (docs/identification.md, 'What the lumped model "
                   "identifies'); exact_fit_total_moving_mass_kg is that total")

_ALIASES = {"t": ("t", "t_s"), "q1": ("q1", "q1_m"), "q2": ("q2", "q2_m"), "q3": ("q3", "q3_m"),
            "f1": ("f1", "f1_n", "f1_N"), "f2": ("f2", "f2_n", "f2_N"),
            "f3": ("f3", "f3_n", "f3_N")}


class LogDoesNotFitError(ConfigError):
    """The fit itself shows that the log does not fit the robot: a mass at
    its bound 0, most of the held-out force unexplained, or masses far off
    the robot file's (forces not in N, the wrong robot, the wrong sign)."""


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
    the column or row, for anything wrong.

    The file is read in a bounded way: at most :data:`MAX_LOG_BYTES` bytes
    (a larger file, or a device such as ``/dev/zero``, is refused before it
    fills the memory) and at most :data:`MAX_SAMPLES` rows."""
    p = Path(path)
    src = str(p)
    raw = read_bounded(p, MAX_LOG_BYTES, "log file", lambda size: (
        "the log is "
        + (f"{size / 2 ** 20:.4g} MiB" if size else
           f"more than {MAX_LOG_BYTES / 2 ** 20:.4g} MiB (read stopped there; not a regular file)")
        + f"; at most {MAX_LOG_BYTES / 2 ** 20:.4g} MiB and {MAX_SAMPLES:,} samples are read "
          f"(about {MAX_SAMPLES / 6e4:.3g} min at 1 kHz); decimate or split the log"))
    if b"\0" in raw:
        raise ConfigError(f"{src}: not a log: it holds NUL bytes (a binary file)", source=src)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ConfigError(f"{src}: not a log: not UTF-8 text", source=src) from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise ConfigError(f"{src}: the log is empty (no header line)", source=src)
    if len(lines) - 1 > MAX_SAMPLES:
        raise ConfigError(f"{src}: {len(lines) - 1:,} samples; at most {MAX_SAMPLES:,} are read "
                          f"(about {MAX_SAMPLES / 6e4:.3g} min at 1 kHz; the fit needs about "
                          f"1.2 kB of memory per sample); decimate or split the log", source=src)
    names = [n.strip() for n in lines[0].split(",")]
    cols = {}
    for key, aliases in _ALIASES.items():
        found = [a for a in aliases if a in names]
        if not found:
            raise ConfigError(f"{src}: the log has no column {key!r} (required: t, q1, q2, q3, "
                              f"f1, f2, f3, with or without unit suffix _s, _m, _n; found "
                              f"{', '.join(names[:12])})", source=src, key=key)
        if len(found) > 1 or names.count(found[0]) > 1:
            both = " and ".join(repr(a) for a in found) if len(found) > 1 else \
                f"{found[0]!r} twice"
            raise ConfigError(f"{src}: the log has {both}: which one is {key} is ambiguous; keep "
                              f"one column per quantity (rename or drop the other)",
                              source=src, key=key)
        cols[key] = names.index(found[0])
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
    """Refuse a log with NaN, non-monotonic time, uneven sampling, too few
    samples or a force channel that is 0 throughout."""
    if not isinstance(log, Log):
        raise ParameterError(f"log must be a lindelta.identification.estimation.Log (read_log "
                             f"reads one from a CSV file), got {type(log).__name__}",
                             keys=("log",))
    src = log.source
    t, q, f = np.asarray(log.t, float), np.asarray(log.q, float), np.asarray(log.f, float)
    if t.ndim != 1 or q.shape != (t.size, 3) or f.shape != (t.size, 3):
        raise ConfigError(f"{src}: t must be (N,), q and f (N, 3); got {t.shape}, {q.shape}, "
                          f"{f.shape}", source=src)
    for name, arr in (("t", t[:, None]), ("q", q), ("f", f)):
        bad = ~np.isfinite(arr).all(axis=1)
        if bad.any():
            k = int(np.argmax(bad))
            raise ConfigError(f"{src}: sample {k} (t = {_num(t[k])} s) has a non-finite {name} "
                              f"({arr[k].tolist()}); {int(bad.sum())} such samples; remove or "
                              f"repair them (nothing is fitted silently)", source=src, key=name)
    if t.size < MIN_SAMPLES:
        raise ConfigError(f"{src}: only {t.size} samples; at least {MIN_SAMPLES} are needed",
                          source=src)
    dt = np.diff(t)
    if not (dt > 0).all():
        k = int(np.argmax(~(dt > 0)))
        raise ConfigError(f"{src}: time is not strictly increasing at sample {k + 1} (t = "
                          f"{_num(t[k])} s then {_num(t[k + 1])} s)", source=src, key="t")
    med = float(np.median(dt))
    if np.abs(dt - med).max() > 0.01 * med:
        k = int(np.argmax(np.abs(dt - med)))
        raise ConfigError(f"{src}: uneven sampling: step {dt[k]:.6g} s at sample {k + 1} against "
                          f"the median {med:.6g} s (at most 1 % difference; resample the log)",
                          source=src, key="t")
    peak = np.abs(f).max(axis=0)
    if not (peak > 0).all():
        rails = ", ".join(f"f{i + 1}" for i in np.flatnonzero(~(peak > 0)))
        raise ConfigError(f"{src}: every force of {rails} is 0: the force channel was not "
                          f"recorded (or not written into the log); the fit needs the measured "
                          f"actuator forces, N", source=src, key="f")


def _num(x) -> str:
    """A number for a message: a plain float, never a numpy repr."""
    return f"{float(x):.9g}"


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
    resampled: bool = False
    step_deviation: float = 0.0


def prepare(log: Log, cutoff: float = DEFAULT_CUTOFF, order: int = 4,
            filter_force: bool = False) -> Prepared:
    """Zero-phase low-pass of q and f, derivatives of q, trimmed edges.

    A log whose sample step varies (by more than the 1e-6 relative that
    printed time stamps round to) is first resampled onto a uniform grid at
    its median step: positions by a cubic spline, the mid-point forces
    linearly. The filter assumes uniform samples, and differentiating
    filtered positions against jittered time stamps amplifies the jitter
    into the accelerations (0.8 % jitter took m_P from 0.135 to 0.089 kg on
    the printer test log; resampled, module docstring)."""
    from .lowpass import butter_sos, sosfiltfilt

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
                             f"rate {fs:.6g} Hz of {log.source}), got {cutoff:g}", keys=("cutoff",))
    span = float(t[-1] - t[0])
    edge = 3.0 / cutoff
    if 2.0 * edge >= span:
        raise ParameterError(f"cutoff {cutoff:g} Hz is too low for {log.source}: the filter's "
                             f"edges (3 / cutoff = {edge:.4g} s at each end, not fitted) take the "
                             f"whole log ({span:.4g} s); give a cut-off above "
                             f"{1.001 * 6.0 / span:.3g} Hz (default {DEFAULT_CUTOFF:g}), or a "
                             f"longer log", keys=("cutoff",))
    q = np.asarray(log.q, float)
    f = np.asarray(log.f, float)
    fmid = f.copy()
    fmid[1:] = 0.5 * (f[1:] + f[:-1])
    step_dev = float(np.abs(np.diff(t) - dt).max() / dt)
    resampled = step_dev > 1e-6
    if resampled:
        from scipy.interpolate import CubicSpline

        tu = t[0] + dt * np.arange(int(math.floor(span / dt * (1 + 1e-12))) + 1)
        q = CubicSpline(t, q, axis=0)(tu)
        fmid = np.column_stack([np.interp(tu, t, fmid[:, i]) for i in range(3)])
        t = tu
    sos = butter_sos(order, cutoff, fs)
    if t.size <= 3 * (2 * len(sos) + 1):
        raise ConfigError(f"{log.source}: {t.size} samples are too few for the filter",
                          source=log.source)
    qf = sosfiltfilt(sos, q)
    ff = sosfiltfilt(sos, fmid) if filter_force else fmid
    qd = np.gradient(qf, t, axis=0)
    qdd = np.gradient(qd, t, axis=0)
    keep = (t >= t[0] + edge) & (t <= t[-1] - edge)
    return Prepared(t, np.ascontiguousarray(qf), np.ascontiguousarray(qd),
                    np.ascontiguousarray(qdd), np.ascontiguousarray(ff), keep, fs, cutoff,
                    resampled, step_dev)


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
    se_white: np.ndarray | None = None
    rmse_away: np.ndarray | None = None
    fit: dict = field(default_factory=dict)

    @property
    def rmse_relative(self) -> float:
        """Largest held-out RMSE over the rails, relative to the peak force."""
        return float(self.rmse.max() / self.peak_force)

    @property
    def rmse_away_relative(self) -> float:
        """The same, over the held-out samples farther than the reversal
        window from a slider reversal: where Coulomb friction does not jump,
        so that what is left is model error and noise (NaN if fewer than 10
        such samples)."""
        if self.rmse_away is None:
            return float("nan")
        return float(np.max(self.rmse_away) / self.peak_force)

    def summary(self) -> dict:
        """Plain data for report.json (NaN where a figure is undefined:
        write it with strict JSON, NaN as null)."""
        white = self.se_white if self.se_white is not None else np.full(len(self.names), np.nan)
        away = self.rmse_away if self.rmse_away is not None else np.full(3, np.nan)
        return {
            "model": self.model,
            "parameters": {n: {"value": float(v), "standard_error": float(s), "unit": u,
                               "nominal": float(m), "standard_error_white_noise": float(w)}
                           for n, v, s, u, m, w in zip(self.names, self.theta, self.se,
                                                       self.units, self.nominal, white)},
            "condition_number": self.cond,
            "holdout_rmse_n": self.rmse.tolist(),
            "holdout_rmse_away_from_reversals_n": away.tolist(),
            "fit_rmse_n": self.rmse_fit.tolist(),
            "holdout_peak_force_n": self.peak_force,
            "holdout_rmse_relative_to_peak": self.rmse_relative,
            "holdout_rmse_away_from_reversals_relative_to_peak": self.rmse_away_relative,
            "fit_checks": self.fit,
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


def hac_covariance(A, r, sample, bandwidth=None):
    """Newey-West (Bartlett kernel) covariance of least squares on A (m, n)
    with residuals r (m,), robust to residuals correlated in time.

    ``sample`` (m,) is the sample (time) index of each row: the three rail
    equations of one sample share it, and rows of samples left out of the
    fit are simply absent (their score is 0). With the scores
    ``g_k = sum_{rows of sample k} a_row r_row`` (zero for samples not
    fitted) the long-run covariance of the score is

        S = sum_{|l| <= L} (1 - |l| / (L + 1)) Gamma_l,  Gamma_l = sum_k g_k g_(k-l)^T

    computed as ``C^T C / (L + 1)`` with C the moving sums of L + 1
    consecutive scores (the zero-padded series; the same sum, O(m n^2)).
    The covariance of the estimate is ``(A^T A)^-1 S (A^T A)^-1`` times
    m / (m - n). For white residuals it estimates ``s^2 (A^T A)^-1``.

    The bandwidth L is Andrews' (1991) plug-in for the Bartlett kernel from
    an AR(1) fit of each score component (``bandwidth`` overrides it):
    ``L = 1.1447 (alpha N)^(1/3)``, ``alpha = sum 4 rho^2 sigma^4 /
    ((1 - rho)^6 (1 + rho)^2) / sum sigma^4 / (1 - rho)^4``, with rho capped
    at 0.97 and L at N / 4.

    Returns (covariance (n, n), bandwidth L in samples).
    """
    m, n = A.shape
    k0 = int(sample.min())
    N = int(sample.max()) - k0 + 1
    G = np.zeros((N, n))
    np.add.at(G, sample - k0, A * r[:, None])
    if bandwidth is None:
        g0, g1 = G[:-1], G[1:]
        den = np.einsum("ij,ij->j", g0, g0)
        rho = np.clip(np.einsum("ij,ij->j", g1, g0) / np.where(den > 0, den, 1.0), -0.97, 0.97)
        sig2 = np.mean((g1 - rho * g0) ** 2, axis=0)
        num = np.sum(4 * rho ** 2 * sig2 ** 2 / ((1 - rho) ** 6 * (1 + rho) ** 2))
        dd = np.sum(sig2 ** 2 / (1 - rho) ** 4)
        alpha = num / dd if dd > 0 else 0.0
        bandwidth = int(min(N // 4, math.ceil(1.1447 * (alpha * N) ** (1.0 / 3.0))))
    L = max(0, int(bandwidth))
    P = np.zeros((N + 2 * L + 1, n))
    np.cumsum(np.vstack([np.zeros((L, n)), G, np.zeros((L, n))]), axis=0, out=P[1:])
    C = P[L + 1:] - P[:-(L + 1)]
    S = C.T @ C / (L + 1)
    Ginv = np.linalg.inv(A.T @ A)
    cov = Ginv @ S @ Ginv * (m / max(1, m - n))
    return 0.5 * (cov + cov.T), L


def _bounded_fit(W, F, sample):
    """Bounded least squares (all parameters >= 0) on the column-normalised
    W; returns (theta, HAC standard errors, white-noise standard errors,
    active-bound mask, HAC bandwidth in samples)."""
    n = W.shape[1]
    scale = R.column_scales(W)
    A = W / scale
    G = A.T @ A
    x = np.linalg.solve(G, A.T @ F)     # unconstrained (cond(G) = cond(A)^2 <= 1e6 here)
    active = np.zeros(n, dtype=bool)
    if (x < 0).any():                   # a bound is active: bounded least squares
        from scipy.optimize import lsq_linear  # only then: scipy.optimize's import is slow

        res = lsq_linear(A, F, bounds=(np.zeros(n), np.full(n, np.inf)), method="bvls")
        x, active = np.maximum(res.x, 0.0), res.active_mask != 0
    theta = x / scale
    r = F - A @ x
    s2 = float(r @ r) / max(1, W.shape[0] - n)
    white = np.sqrt(np.clip(np.diag(s2 * np.linalg.inv(G)), 0, None)) / scale
    cov, L = hac_covariance(A, r, sample)
    se = np.sqrt(np.clip(np.diag(cov), 0, None)) / scale
    return theta, se, white, active, L


def identify(log: Log, robot: RobotParams, model: str = "exact", cutoff: float = DEFAULT_CUTOFF,
             v_min: float = DEFAULT_V_MIN, holdout: float = 0.2,
             cond_max: float = DEFAULT_COND_MAX, coulomb_velocity: float = 0.0,
             filter_force: bool = False, reversal_window: float | None = None,
             strict: bool = True) -> Identification:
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
    strict : bool
        True: a fit that shows the log does not fit the robot (a mass at
        its bound 0, more than :data:`MAX_UNEXPLAINED` of the held-out force
        unexplained, or a moving mass more than :data:`MASS_RATIO_MAX` times
        off the robot file's) raises :class:`LogDoesNotFitError`; False: it
        is returned, with the problems in ``fit["problems"]``.

    Raises
    ------
    PoorExcitationError
        The regressor's condition number exceeds ``cond_max``.
    LogDoesNotFitError
        The fit shows that the log does not fit the robot (``strict``).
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
    need = max(MIN_SAMPLES, MIN_SAMPLES_PER_PARAMETER * n)
    kept = int(pre.keep.sum())
    if kept < need / (1.0 - holdout):
        edge = 3.0 / pre.cutoff
        raise ConfigError(f"{log.source}: {t.size} samples ({t[-1] - t[0]:.4g} s); dropping "
                          f"3 / cutoff = {edge:.4g} s at each end (the filter's edges) leaves "
                          f"{kept}, and the fit needs at least {math.ceil(need / (1 - holdout))} "
                          f"there ({need} to fit, {100 * holdout:g} % held out): a log of at "
                          f"least {2 * edge + need / (1 - holdout) / pre.fs:.4g} s at "
                          f"{pre.fs:.6g} Hz, longer in practice (slow and reversing samples "
                          f"are not fitted)", source=log.source)
    tk = t[pre.keep]
    t_split = tk[0] + (1.0 - holdout) * (tk[-1] - tk[0])
    fit_s = pre.keep & (t < t_split)
    val_s = pre.keep & (t >= t_split)
    moving = np.abs(pre.qd) >= v_min                       # (N, 3) rail equations
    win = 1.0 / pre.cutoff if reversal_window is None else float(reversal_window)
    near = near_reversal(t, pre.qd, win if win > 0 else 1.0 / pre.cutoff)
    if win > 0:
        moving &= ~near[:, None]
    rows_fit = (fit_s[:, None] & moving).ravel()
    W_all = R.stack(Y)
    F_all = pre.f.ravel()
    W, F = W_all[rows_fit], F_all[rows_fit]
    sample = np.repeat(np.arange(t.size), 3)[rows_fit]
    if W.shape[0] < need:
        raise ConfigError(f"{log.source}: only {W.shape[0]} usable rail equations in the fitted "
                          f"part (moving faster than v_min = {v_min:g} m/s, away from the filter "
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
    theta, se, se_white, active, bandwidth = _bounded_fit(W, F, sample)
    # validation on the held-out part (every sample, moving or not), and away from reversals
    f_pred = (Y[val_s] @ theta)
    f_meas = pre.f[val_s]
    res = f_pred - f_meas
    rmse = np.sqrt(np.mean(res ** 2, axis=0))
    away = ~near[val_s]
    rmse_away = (np.sqrt(np.mean(res[away] ** 2, axis=0)) if away.sum() >= 10
                 else np.full(3, np.nan))
    fit_pred = Y[fit_s] @ theta
    rmse_fit = np.sqrt(np.mean((fit_pred - pre.f[fit_s]) ** 2, axis=0))
    peak = float(np.abs(f_meas).max())
    if not peak > 0:
        raise LogDoesNotFitError(f"{log.source}: every force of the held-out part (from t = "
                                 f"{_num(t_split)} s) is 0: nothing to validate the fit on (a "
                                 f"force channel that stopped recording?)", source=log.source)
    unexplained = float(np.sqrt(np.mean(res ** 2) / np.mean(f_meas ** 2)))
    friction = theta[-6:].copy()
    nominal = R.physical_parameters(robot, model)
    nm = len(par.mass_names)
    fit = {"held_out_unexplained": unexplained}
    problems = []
    zero = [par.names[i] for i in range(nm) if not theta[i] > 0]
    if zero:
        problems.append(f"the best fit with every mass >= 0 puts {', '.join(zero)} at 0 kg")
    if unexplained > MAX_UNEXPLAINED:
        problems.append(f"the fitted model leaves {100 * unexplained:.3g} % of the held-out "
                        f"force (RMS) unexplained (at most {100 * MAX_UNEXPLAINED:g} %)")
    weights = np.array([1.0, 3.0, 6.0]) if model == "exact" else np.array([3.0, 1.0])
    total, total_nom = float(weights @ theta[:nm]), float(weights @ nominal[:nm])
    fit["total_mass_ratio_to_robot_file"] = total / total_nom
    if not zero and not (1.0 / MASS_RATIO_MAX <= total / total_nom <= MASS_RATIO_MAX):
        problems.append(f"the identified moving mass {total:.4g} kg is {total / total_nom:.3g} "
                        f"times the robot file's {total_nom:.4g} kg (forces in mN or kgf rather "
                        f"than N? or the robot file's masses wrong?)")
    if problems:
        msg = (f"{log.source}: the log does not fit the robot: {'; '.join(problems)}; held-out "
               f"force error {100 * rmse.max() / peak:.3g} % of the peak. Check that --robot "
               f"is the logged robot, q is in m, f in N, and f is the actuator force along +q "
               f"(not its reaction); nothing was written")
        if strict:
            raise LogDoesNotFitError(msg, source=log.source)
        fit["problems"] = problems
    if model == "exact":
        mP, ms, ml = np.maximum(theta[:3], 0.0)
        ident = robot.replace(m_p=max(mP, 1e-9), m_load=0.0, m_s=max(ms, 1e-9), m_l=ml)
        extra = {"m_P_note": "m_P = m_p + m_load: only the sum is identifiable; written as m_p",
                 "total_moving_mass_kg": total,
                 "total_moving_mass_note": "3 m_s + m_P + 6 m_l (each limb is two rods)"}
    else:
        msb, mpb = np.maximum(theta[:2], 0.0)
        ident = robot.replace(m_p=max(mpb, 1e-9), m_load=0.0, m_s=max(msb, 1e-9), m_l=0.0)
        extra = {"lumped_mass_sum_kg": total,
                 "lumped_mass_sum_note": LUMPED_SUM_NOTE}
        # w needs m_s, m_P and m_l: from an exact-model fit of the same rows
        We = R.stack(R.model_regressor(robot, pre.q, pre.qd, pre.qdd, "exact",
                                       coulomb_velocity))[rows_fit]
        if R.condition_number(We) <= cond_max:
            te = _bounded_fit(We, F, sample)[0]
            mP, ms, ml = te[:3]
            extra["exact_fit_masses_kg"] = {"m_P": float(mP), "m_s": float(ms), "m_l": float(ml)}
            extra["exact_fit_total_moving_mass_kg"] = float(3 * ms + mP + 6 * ml)
            extra["exact_fit_friction"] = [float(x) for x in te[3:]]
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
                "samples_held_out": int(val_s.sum()),
                "samples_held_out_away_from_reversals": int(away.sum()),
                "t_split_s": float(t_split),
                "coulomb_velocity_m_s": coulomb_velocity, "log": log.source,
                "filter_force": bool(filter_force),
                "resampled": pre.resampled, "largest_step_deviation": pre.step_deviation,
                "standard_errors": ("Newey-West (Bartlett kernel), robust to correlated "
                                    "residuals; bandwidth from Andrews' AR(1) plug-in"),
                "hac_bandwidth_samples": int(bandwidth),
                "active_bounds": [par.names[i] for i in np.flatnonzero(active)]}
    return Identification(model, par.names, par.units, theta, se, nominal, cond, rmse, rmse_fit,
                          peak, ident, friction, t[val_s], f_meas, f_pred, extra, settings,
                          se_white=se_white, rmse_away=rmse_away, fit=fit)


def near_reversal(t, qd, window):
    """(N,) mask: samples closer than ``window`` (s) to a reversal (sign
    change of the velocity) of any slider."""
    near = np.zeros(t.size, dtype=bool)
    if window > 0:
        sgn = np.sign(qd)
        flips = np.flatnonzero((sgn[1:] * sgn[:-1] < 0).any(axis=1))
        if flips.size:
            tf = 0.5 * (t[flips] + t[flips + 1])
            idx = np.searchsorted(tf, t)
            lo = np.abs(t - tf[np.clip(idx - 1, 0, tf.size - 1)])
            hi = np.abs(t - tf[np.clip(idx, 0, tf.size - 1)])
            near = np.minimum(lo, hi) < window
    return near


# --------------------------------------------------------------------------- #
def robot_toml(ident: Identification, robot_name: str = "identified") -> str:
    """TOML text of the identified robot, loadable by ``lindelta.config.load_robot``;
    friction goes in a ``[plant]`` table (ignored by load_robot, usable in an
    experiment)."""
    rb = ident.robot.to_dict()
    lines = [f"# Robot identified by lindelta ({ident.model} model) from {ident.settings['log']}",
             f"# condition number {ident.cond:.4g}; held-out force RMSE "
             f"{', '.join(f'{x:.4g}' for x in ident.rmse)} N "
             f"({100 * ident.rmse_relative:.3g} % of the peak force; "
             f"{100 * ident.rmse_away_relative:.3g} % away from slider reversals)"]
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
    away = ident.rmse_away if ident.rmse_away is not None else np.full(3, np.nan)
    away_text = (", ".join(f"{x:.4g} N" for x in away)
                 + f"; worst rail {100 * ident.rmse_away_relative:.3g} % of the peak"
                 if np.isfinite(away).all() else "fewer than 10 such samples")
    out += ["", "Held-out force RMSE per rail: "
            + ", ".join(f"{x:.4g} N" for x in ident.rmse)
            + f"; peak |f| {ident.peak_force:.4g} N; worst rail "
              f"{100 * ident.rmse_relative:.3g} % of the peak.", "",
            f"The same away from slider reversals (the {s['samples_held_out_away_from_reversals']} "
            f"held-out samples farther than {s['reversal_window_s'] or 1 / s['cutoff_hz']:.3g} s "
            f"from one, where the Coulomb jump and the filter's smearing of it do not count): "
            f"{away_text}. On the noise-free test logs of the right model this was 20-50 "
            f"times smaller than the overall figure, and with force noise it sits at the noise "
            f"level; a wrong model (geometry, mass split) shows as an excess here first "
            f"(docs/identification.md).", ""]
    if ident.model == "exact":
        out.append("m_P = m_p + m_load: only the sum is identifiable (docs/derivations.md 7.3). "
                   f"Total moving mass 3 m_s + m_P + 6 m_l = "
                   f"{ident.extra['total_moving_mass_kg']:.5g} kg.")
    else:
        e = ident.extra
        out.append(f"3 m_s_bar + m_p_bar = {e['lumped_mass_sum_kg']:.5g} kg is the lumped "
                   f"model's moving mass, a least-squares compromise that depends on the "
                   f"trajectory; it is not the robot's total moving mass"
                   + (f" (the exact-model fit of the same log: 3 m_s + m_P + 6 m_l = "
                      f"{e['exact_fit_total_moving_mass_kg']:.5g} kg)"
                      if "exact_fit_total_moving_mass_kg" in e else "")
                   + ". The lumped model's friction is biased the same way; for masses and "
                     "friction use the exact model (docs/identification.md).")
        if "w_s" in e:
            out.append("")
            out.append(f"Mass split w from the identified lumped masses and the m_s, m_P, m_l of "
                       f"an exact-model fit of the same log: w_s = {e['w_s']:.4g} (slider side), "
                       f"w_p = {e['w_p']:.4g} (platform side). w itself is not identifiable from "
                       f"forces, and no single w makes the lumped model exact "
                       f"(docs/derivations.md 7.3).")
    if s["active_bounds"]:
        out.append("")
        out.append(f"At their bound (0): {', '.join(s['active_bounds'])}.")
    if s.get("resampled"):
        out.append("")
        out.append(f"The log's sample step varied by up to {100 * s['largest_step_deviation']:.3g} "
                   f"%: it was resampled onto a uniform grid at its median step before "
                   f"filtering (positions by a cubic spline, forces linearly).")
    out += ["", "forces.png: measured and predicted force per rail over the held-out part; the "
                "short residual spikes sit at slider reversals, where Coulomb friction jumps "
                "faster than the position filter follows.",
            "", f"Standard errors: Newey-West (Bartlett kernel, bandwidth "
                f"{s['hac_bandwidth_samples']} samples, Andrews' plug-in), robust to residuals "
                f"correlated in time (filtered positions, filtered or coloured force noise); "
                f"they do not include a bias of the model (a wrong geometry, non-uniform rods).",
            ""]
    return "\n".join(out)


def plot_forces(ident: Identification, path) -> Path:
    """Figure: measured and predicted force per rail over the held-out part,
    and the residual."""
    from matplotlib.figure import Figure  # no pyplot: no GUI backend, a faster import

    from ..io import atomic_savefig

    fig = Figure(figsize=(9, 7.5))
    axes = fig.subplots(3, 1, sharex=True)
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
    return out
