"""Run metrics: the numbers of the paper's Table III and the plant's diagnostics.

RMSE here is the paper's: over every control sample of the run (the 25 mm
initial error in Y included, docs/conventions.md), ``sqrt(mean((p_ref - p)**2))`` per
axis. A run that stopped early is measured over the samples it has, and is
marked ``"complete": False``.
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


def run_metrics(result) -> dict:
    """Metrics of one run.

    Parameters
    ----------
    result : SimResult
        With t (N,), q, q_ref, p, p_ref, f (N, 3), ``extra`` (N,) columns and
        ``meta["plant_summary"]``.

    Returns
    -------
    dict
        ``rmse_m``: {"x", "y", "z"} task-space RMSE of p_ref - p, m;
        ``joint_rmse_m``: [3] RMSE of q_ref - q, m;
        ``max_abs_error_m``: largest |p_ref - p| component, m;
        ``max_abs_force_n``: largest |f| component, N;
        ``n_samples``, ``duration_s`` (time of the last sample, s),
        ``complete``, ``message``; and for each plant diagnostic its maximum
        over the run: ``max_<column>`` of each ``result.extra`` column of
        absolute values (e.g. ``max_constraint_residual_m``,
        ``max_platform_tilt_rad``), merged with the numeric entries of
        ``result.meta["plant_summary"]`` (the larger value wins where both
        name the same quantity).
    """
    e_task = np.asarray(result.p_ref, dtype=float) - np.asarray(result.p, dtype=float)
    e_joint = np.asarray(result.q_ref, dtype=float) - np.asarray(result.q, dtype=float)
    rt = _rms(e_task) if e_task.size else np.full(3, math.nan)
    rj = _rms(e_joint) if e_joint.size else np.full(3, math.nan)
    t = np.asarray(result.t, dtype=float)
    out = {
        "rmse_m": {"x": float(rt[0]), "y": float(rt[1]), "z": float(rt[2])},
        "joint_rmse_m": [float(v) for v in rj],
        "max_abs_error_m": _max_abs(e_task),
        "max_abs_force_n": _max_abs(result.f),
        "n_samples": int(t.size),
        "duration_s": float(t[-1]) if t.size else 0.0,
        "complete": bool(result.complete),
        "message": str(result.message or ""),
    }
    diag: dict[str, float] = {}
    for key, col in (result.extra or {}).items():
        diag[_diag_name(key)] = _max_abs(col)
    summary = (getattr(result, "meta", None) or {}).get("plant_summary") or {}
    for key, val in summary.items():
        if isinstance(val, bool) or not isinstance(val, (int, float, np.floating, np.integer)):
            continue
        val = int(val) if isinstance(val, (int, np.integer)) else float(val)
        if key in diag and math.isfinite(diag[key]) and math.isfinite(val):
            diag[key] = max(diag[key], float(val))
        else:
            diag[key] = val
    for key, val in diag.items():
        if key not in CORE_KEYS:
            out[key] = val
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
