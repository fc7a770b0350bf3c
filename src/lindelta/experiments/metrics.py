"""Run metrics: one function, :func:`metrics`, for every command.

``simulate``, ``reproduce``, a sweep's runs, ``compare`` and ``tune`` all
measure a run with :func:`metrics`; what each reports is a selection of its
keys under the command's own names (:func:`run_metrics` for results.json,
:data:`SWEEP_KEYS` for a sweep's records,
:func:`lindelta.compare.metrics.compare_metrics` for compare). The formulas,
windows and norms are listed in ``docs/results.md`` ("Metrics").

RMSE in results.json is the paper's: over every control sample of the run
(the 25 mm initial error in Y included, docs/conventions.md),
``sqrt(mean((p_ref - p)**2))`` per axis. A run that stopped early is
measured over the samples it has, and is marked ``"complete": False``.
"""

from __future__ import annotations

import math

import numpy as np

#: The paper's Table III (RMSE in metres), in the shape of :func:`run_metrics`.
PAPER_TABLE3 = {
    "ctc": {"rmse_m": {"x": 6.0694e-05, "y": 0.0017, "z": 8.5907e-05}},
    "pid": {"rmse_m": {"x": 4.3934e-05, "y": 0.0023, "z": 1.5499e-04}},
}

#: Keys that :func:`run_metrics` always returns; plant diagnostics never overwrite them.
CORE_KEYS = ("rmse_m", "joint_rmse_m", "max_abs_error_m", "max_abs_force_n", "n_samples",
             "duration_s", "complete", "message")
#: What a sweep's runs add to :data:`CORE_KEYS` (``runs.jsonl``, ``summary.csv``).
SWEEP_KEYS = ("rmse_norm_m",)
#: The norms of the 3-D platform error e = p_ref - p at one sample.
NORMS = ("2", "inf")
#: Default band of the settling time, m.
DEFAULT_SETTLE_TOL = 1e-3


def _float(x) -> float:
    return float(x) if x is not None else math.nan


def _rms(e: np.ndarray) -> np.ndarray:
    """Column RMS of the rows of e (N, k) that are finite; NaN when none are."""
    e = np.asarray(e, dtype=float)
    ok = np.isfinite(e).all(axis=1)
    if not ok.any():
        return np.full(e.shape[1], math.nan)
    return np.sqrt(np.mean(e[ok] ** 2, axis=0))


def _max_abs(a: np.ndarray) -> float:
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    return float(np.max(np.abs(a))) if a.size else math.nan


def _diag_name(key: str) -> str:
    return key if key.startswith("max_") else f"max_{key}"


def _window(t: np.ndarray, window) -> tuple:
    """(selection of the samples t0 <= t <= t1, t0, t1) of ``window``."""
    if window is None:
        return slice(None), -math.inf, math.inf
    try:
        t0, t1 = window
        t0 = -math.inf if t0 is None else float(t0)
        t1 = math.inf if t1 is None else float(t1)
    except (TypeError, ValueError):
        raise ValueError(f"window must be None or (t0, t1) in s (None for an open end), "
                         f"got {window!r}") from None
    if math.isnan(t0) or math.isnan(t1) or t1 < t0:
        raise ValueError(f"window must be (t0, t1) with t0 <= t1 (s), got {window!r}")
    if t0 == -math.inf and t1 == math.inf:
        return slice(None), t0, t1
    return (t >= t0) & (t <= t1), t0, t1


def _norm(e: np.ndarray, norm: str) -> np.ndarray:
    """|e| of each row of e (N, 3): Euclidean ("2") or largest component ("inf")."""
    if norm == "2":
        return np.linalg.norm(e, axis=1)
    return np.max(np.abs(e), axis=1) if e.shape[0] else np.empty(0)


def _settling(t: np.ndarray, en: np.ndarray, tol: float) -> float:
    """The first sample time after which en stays <= tol to the end; NaN if
    the last sample is outside (or not a number)."""
    if t.size == 0:
        return math.nan
    bad = np.nonzero(~(en <= tol))[0]
    if bad.size == 0:
        return float(t[0])
    if bad[-1] == t.size - 1:
        return math.nan
    return float(t[bad[-1] + 1])


def metrics(result, window=None, norm: str = "2",
            settle_tol: float = DEFAULT_SETTLE_TOL) -> dict:
    """Every metric of one run, over the samples in a time window.

    Parameters
    ----------
    result : SimResult (or RunSeries)
        With t (N,), q, q_ref, p, p_ref, f (N, 3), ``extra`` (N,) columns,
        ``complete``, ``message`` and ``meta["plant_summary"]``.
    window : None or (t0, t1), s
        The samples t0 <= t <= t1 (None for an open end); None: every sample.
    norm : "2" or "inf"
        How the platform error e = p_ref - p is measured at one sample, for
        ``rmse_norm_m``, ``max_error_m``, ``ise_m2_s`` and
        ``settling_time_s``: the Euclidean norm |e| or the largest component.
    settle_tol : float, m
        The band of ``settling_time_s``.

    Returns
    -------
    dict (``docs/results.md`` gives each formula)
        ``rmse_m`` {"x", "y", "z"}: RMS of each component of e, m;
        ``rmse_norm_m``: RMS of the norm of e, m (norm "2":
        sqrt(rmse_x^2 + rmse_y^2 + rmse_z^2));
        ``joint_rmse_m`` [3]: RMS of q_ref - q per slider, m;
        ``max_abs_error_m``: largest |e_i| component, m;
        ``max_error_m``: largest norm of e, m;
        ``ise_m2_s``: integral of the squared norm of e (trapezoid), m^2 s;
        ``settling_time_s``: the first time after which the norm of e stays
        within ``settle_tol`` to the window's end, s (NaN: never);
        ``max_abs_force_n``: largest |f_i| of every sample, N;
        ``peak_force_n``, ``rms_force_n``: largest |f_i| and RMS of f_i over
        the applied forces (the run's last sample, never applied, left out), N;
        ``force_tv_n_s``: total variation of the applied force per second,
        sum |f_i[k+1] - f_i[k]| / time, N/s;
        ``n_samples``, ``duration_s`` (time of the last sample of the run),
        ``complete``, ``message``; and for each plant diagnostic its largest
        absolute value, ``max_<column>`` of each ``result.extra`` column, and
        over the whole run the numeric entries of
        ``result.meta["plant_summary"]`` (the larger value wins where both
        name the same quantity).

    The error and position RMS and maxima are over the samples whose values
    are finite; ISE, settling time and the applied-force metrics count a
    sample that is not a number (NaN). Without samples a value is NaN.
    """
    if norm not in NORMS:
        raise ValueError(f"norm must be one of {', '.join(map(repr, NORMS))}, got {norm!r}")
    t_all = np.asarray(result.t, dtype=float)
    sel, t0, t1 = _window(t_all, window)
    t = t_all[sel]
    e_task = (np.asarray(result.p_ref, dtype=float) - np.asarray(result.p, dtype=float))[sel]
    q, q_ref = getattr(result, "q", None), getattr(result, "q_ref", None)
    e_joint = (np.full((t_all.size, 3), math.nan) if q is None or q_ref is None else
               np.asarray(q_ref, dtype=float) - np.asarray(q, dtype=float))[sel]
    rt = _rms(e_task) if e_task.size else np.full(3, math.nan)
    rj = _rms(e_joint) if e_joint.size else np.full(3, math.nan)
    f_all = np.asarray(result.f, dtype=float)
    ok = np.isfinite(e_task).all(axis=1)
    en = _norm(e_task, norm)
    if norm == "2":
        rnorm = float(math.sqrt(rt[0] ** 2 + rt[1] ** 2 + rt[2] ** 2))
    else:
        rnorm = float(np.sqrt(np.mean(en[ok] ** 2))) if ok.any() else math.nan
    # the applied forces: every sample but the run's last (computed, never applied)
    held_sel = np.zeros(t_all.size, dtype=bool)
    held_sel[sel] = True
    if t_all.size > 1:
        held_sel[-1] = False
    f_held, t_held = f_all[held_sel], t_all[held_sel]
    out = {
        "rmse_m": {"x": float(rt[0]), "y": float(rt[1]), "z": float(rt[2])},
        "joint_rmse_m": [float(v) for v in rj],
        "max_abs_error_m": _max_abs(e_task),
        "max_abs_force_n": _max_abs(f_all[sel]),
        "n_samples": int(t_all.size),
        "duration_s": float(t_all[-1]) if t_all.size else 0.0,
        "complete": bool(getattr(result, "complete", True)),
        "message": str(getattr(result, "message", "") or ""),
        "rmse_norm_m": rnorm,
        "max_error_m": float(en[ok].max()) if ok.any() else math.nan,
        "ise_m2_s": float(np.trapezoid(en ** 2, t)) if t.size > 1 else math.nan,
        "settling_time_s": _settling(t, en, settle_tol),
        "peak_force_n": float(np.abs(f_held).max()) if f_held.size else math.nan,
        "rms_force_n": float(np.sqrt(np.mean(f_held ** 2))) if f_held.size else math.nan,
        "force_tv_n_s": _total_variation(t_held, f_held),
    }
    diag: dict[str, float] = {}
    for key, col in (getattr(result, "extra", None) or {}).items():
        diag[_diag_name(key)] = _max_abs(np.asarray(col, dtype=float)[sel])
    whole = t0 == -math.inf and t1 == math.inf
    summary = ((getattr(result, "meta", None) or {}).get("plant_summary") or {}) if whole else {}
    for key, val in summary.items():
        if isinstance(val, bool) or not isinstance(val, (int, float, np.floating, np.integer)):
            continue
        val = int(val) if isinstance(val, (int, np.integer)) else float(val)
        if key in diag and math.isfinite(diag[key]) and math.isfinite(val):
            diag[key] = max(diag[key], float(val))
        else:
            diag[key] = val
    for key, val in diag.items():
        if key not in out:
            out[key] = val
    return out


def _total_variation(t: np.ndarray, f: np.ndarray) -> float:
    """sum_k sum_i |f_i[k+1] - f_i[k]| / (t[-1] - t[0]), N/s; NaN with fewer
    than two samples or no time between them."""
    if f.shape[0] < 2:
        return math.nan
    dur = t[-1] - t[0]
    return float(np.abs(np.diff(f, axis=0)).sum() / dur) if dur > 0 else math.nan


#: keys of :func:`metrics` that results.json does not record (compare's and
#: the sweep's: they ask for them by name)
NOT_IN_RESULTS = frozenset({"rmse_norm_m", "max_error_m", "ise_m2_s", "settling_time_s",
                             "peak_force_n", "rms_force_n", "force_tv_n_s"})


def run_metrics(result, extra=()) -> dict:
    """The metrics of results.json: :func:`metrics` over the whole run (the
    keys of :data:`CORE_KEYS` and the plant's ``max_<diagnostic>``), plus the
    keys named in ``extra`` (a sweep adds :data:`SWEEP_KEYS`)."""
    m = metrics(result)
    out = {k: v for k, v in m.items() if k not in NOT_IN_RESULTS}
    for k in extra:
        out[k] = m[k]
    return out


def ratios(ours: dict, paper: dict = None) -> dict:
    """Ours / paper RMSE ratios, {"ctc": {"x", "y", "z"}, "pid": {...}}."""
    paper = PAPER_TABLE3 if paper is None else paper
    out = {}
    for run, pm in paper.items():
        if run not in ours:
            continue
        out[run] = {ax: (_float(ours[run]["rmse_m"][ax]) / pm["rmse_m"][ax])
                    for ax in ("x", "y", "z")}
    return out
