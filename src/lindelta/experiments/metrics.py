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
#: The keys of :func:`metrics`, in its order ("diagnostics": the plant's max_<column>).
ALL_KEYS = CORE_KEYS + ("rmse_norm_m", "max_error_m", "ise_m2_s", "settling_time_s",
                        "peak_force_n", "rms_force_n", "force_tv_n_s", "diagnostics")


def _float(x) -> float:
    return float(x) if x is not None else math.nan


def _rms(e: np.ndarray, ok: np.ndarray | None = None) -> np.ndarray:
    """Column RMS of the rows of e (N, k) that are finite (``ok``, computed
    when not given); NaN when none are."""
    e = np.asarray(e, dtype=float)
    ok = np.isfinite(e).all(axis=1) if ok is None else ok
    if ok.all():
        return np.sqrt(np.mean(e ** 2, axis=0)) if e.shape[0] else np.full(e.shape[1], math.nan)
    if not ok.any():
        return np.full(e.shape[1], math.nan)
    return np.sqrt(np.mean(e[ok] ** 2, axis=0))


def _max_abs(a: np.ndarray) -> float:
    """Largest |a| over the finite entries; NaN when there are none."""
    a = np.asarray(a, dtype=float)
    fin = np.isfinite(a)
    if not fin.all():
        a = a[fin]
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
            settle_tol: float = DEFAULT_SETTLE_TOL, keys=None) -> dict:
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
    keys : iterable of str, optional
        Only these keys (``"diagnostics"`` for the ``max_<diagnostic>``
        entries), in the order below; default: all.

    Returns
    -------
    dict (``docs/results.md`` gives each formula)
        ``rmse_m`` {"x", "y", "z"}: RMS of each component of e, m;
        ``joint_rmse_m`` [3]: RMS of q_ref - q per slider, m;
        ``max_abs_error_m``: largest |e_i| component, m;
        ``max_abs_force_n``: largest |f_i| of every sample, N;
        ``n_samples``, ``duration_s`` (time of the last sample of the run),
        ``complete``, ``message``;
        ``rmse_norm_m``: RMS of the norm of e, m (norm "2":
        sqrt(rmse_x^2 + rmse_y^2 + rmse_z^2));
        ``max_error_m``: largest norm of e, m;
        ``ise_m2_s``: integral of the squared norm of e (trapezoid), m^2 s;
        ``settling_time_s``: the first time after which the norm of e stays
        within ``settle_tol`` to the window's end, s (NaN: never);
        ``peak_force_n``, ``rms_force_n``: largest |f_i| and RMS of f_i over
        the applied forces (the run's last sample, never applied, left out), N;
        ``force_tv_n_s``: total variation of the applied force per second,
        sum |f_i[k+1] - f_i[k]| / time, N/s;
        and for each plant diagnostic its largest absolute value,
        ``max_<column>`` of each ``result.extra`` column, and over the whole
        run the numeric entries of ``result.meta["plant_summary"]`` (the
        larger value wins where both name the same quantity).

    The error and position RMS and maxima are over the samples whose values
    are finite; ISE, settling time and the applied-force metrics count a
    sample that is not a number (NaN). Without samples a value is NaN.
    """
    if norm not in NORMS:
        raise ValueError(f"norm must be one of {', '.join(map(repr, NORMS))}, got {norm!r}")
    want = ALL_KEYS if keys is None else tuple(keys)
    unknown = [k for k in want if k not in ALL_KEYS]
    if unknown:
        raise ValueError(f"no metric {unknown[0]!r}; the metrics: {', '.join(ALL_KEYS)}")
    t_all = np.asarray(result.t, dtype=float)
    sel, t0, t1 = _window(t_all, window)
    whole = isinstance(sel, slice)
    t = t_all[sel]
    f_all = np.asarray(result.f, dtype=float)
    cache: dict = {}

    def e_task():
        if "e" not in cache:
            e = np.asarray(result.p_ref, dtype=float) - np.asarray(result.p, dtype=float)
            cache["e"] = e if whole else e[sel]
            cache["ok"] = np.isfinite(cache["e"]).all(axis=1)
        return cache["e"], cache["ok"]

    def rms_task():
        if "rt" not in cache:
            e, ok = e_task()
            cache["rt"] = _rms(e, ok) if e.size else np.full(3, math.nan)
        return cache["rt"]

    def e_norm():
        if "en" not in cache:
            cache["en"] = _norm(e_task()[0], norm)
        return cache["en"]

    def held():
        """the applied forces: every sample but the run's last (computed, never applied)"""
        if "held" not in cache:
            if whole:
                cut = slice(None, -1) if t_all.size > 1 else slice(None)
                cache["held"] = (t_all[cut], f_all[cut])
            else:
                m = sel.copy()
                if t_all.size > 1:
                    m[-1] = False
                cache["held"] = (t_all[m], f_all[m])
        return cache["held"]

    def joint():
        q, q_ref = getattr(result, "q", None), getattr(result, "q_ref", None)
        if q is None or q_ref is None:
            return [math.nan] * 3
        ej = np.asarray(q_ref, dtype=float) - np.asarray(q, dtype=float)
        ej = ej if whole else ej[sel]
        rj = _rms(ej) if ej.size else np.full(3, math.nan)
        return [float(v) for v in rj]

    def rmse_norm():
        if norm == "2":
            rt = rms_task()
            return float(math.sqrt(rt[0] ** 2 + rt[1] ** 2 + rt[2] ** 2))
        en, ok = e_norm(), e_task()[1]
        return float(np.sqrt(np.mean(en[ok] ** 2))) if ok.any() else math.nan

    def max_error():
        en, ok = e_norm(), e_task()[1]
        return float(en[ok].max()) if ok.any() else math.nan

    def peak_force():
        f = held()[1]
        return float(np.abs(f).max()) if f.size else math.nan

    def rms_force():
        f = held()[1]
        return float(np.sqrt(np.mean(f ** 2))) if f.size else math.nan

    compute = {
        "rmse_m": lambda: dict(zip("xyz", map(float, rms_task()))),
        "joint_rmse_m": joint,
        "max_abs_error_m": lambda: _max_abs(e_task()[0]),
        "max_abs_force_n": lambda: _max_abs(f_all if whole else f_all[sel]),
        "n_samples": lambda: int(t_all.size),
        "duration_s": lambda: float(t_all[-1]) if t_all.size else 0.0,
        "complete": lambda: bool(getattr(result, "complete", True)),
        "message": lambda: str(getattr(result, "message", "") or ""),
        "rmse_norm_m": rmse_norm,
        "max_error_m": max_error,
        "ise_m2_s": lambda: float(np.trapezoid(e_norm() ** 2, t)) if t.size > 1 else math.nan,
        "settling_time_s": lambda: _settling(t, e_norm(), settle_tol),
        "peak_force_n": peak_force,
        "rms_force_n": rms_force,
        "force_tv_n_s": lambda: _total_variation(*held()),
    }
    out = {k: compute[k]() for k in ALL_KEYS if k in want and k != "diagnostics"}
    if "diagnostics" in want:
        for key, val in _diagnostics(result, sel, whole).items():
            if key not in compute:
                out[key] = val
    return out


def _diagnostics(result, sel, whole: bool) -> dict:
    """max_<column> of each extra column in the window; over the whole run
    merged with the plant summary's numbers."""
    diag: dict[str, float] = {}
    for key, col in (getattr(result, "extra", None) or {}).items():
        diag[_diag_name(key)] = _max_abs(np.asarray(col, dtype=float)[sel])
    summary = ((getattr(result, "meta", None) or {}).get("plant_summary") or {}) if whole else {}
    for key, val in summary.items():
        if isinstance(val, bool) or not isinstance(val, (int, float, np.floating, np.integer)):
            continue
        val = int(val) if isinstance(val, (int, np.integer)) else float(val)
        if key in diag and math.isfinite(diag[key]) and math.isfinite(val):
            diag[key] = max(diag[key], float(val))
        else:
            diag[key] = val
    return diag


def _total_variation(t: np.ndarray, f: np.ndarray) -> float:
    """sum_k sum_i |f_i[k+1] - f_i[k]| / (t[-1] - t[0]), N/s; NaN with fewer
    than two samples or no time between them."""
    if f.shape[0] < 2:
        return math.nan
    dur = t[-1] - t[0]
    return float(np.abs(np.diff(f, axis=0)).sum() / dur) if dur > 0 else math.nan


def run_metrics(result, extra=()) -> dict:
    """The metrics of results.json: :func:`metrics` over the whole run (the
    keys of :data:`CORE_KEYS` and the plant's ``max_<diagnostic>``), plus the
    keys named in ``extra`` (a sweep adds :data:`SWEEP_KEYS`), last."""
    m = metrics(result, keys=CORE_KEYS + ("diagnostics",) + tuple(extra))
    return {**{k: v for k, v in m.items() if k not in extra}, **{k: m[k] for k in extra}}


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
