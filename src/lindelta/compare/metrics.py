"""The comparison metrics of one run (``lindelta compare``, ``lindelta tune``).

All errors are the platform's, e = p_ref - p (m), over the control samples.
A settling window [0, window) can be left out of the error metrics (the
start from rest off the reference is then not counted).

* ``rmse_x``, ``rmse_y``, ``rmse_z`` (m): sqrt(mean(e_i^2)) after the window;
  ``rmse`` (m): sqrt(mean(|e|^2)), the three together;
* ``max_error`` (m): max |e| after the window;
* ``ise`` (m^2 s): the integral of |e|^2 over the whole run (trapezoid);
* ``peak_force`` (N): max |f_i| over the run; ``rms_force`` (N):
  sqrt(mean(f_i^2)) over the run and the three actuators;
* ``settling_time`` (s): the first time after which |e| stays at or below
  ``settle_tol`` (m) to the end (NaN if it never does);
* ``force_tv`` (N/s): the force's total variation per second,
  sum_k sum_i |f_i[k+1] - f_i[k]| / duration: chattering.
"""

from __future__ import annotations

import math

import numpy as np

#: metric -> (unit, meaning, lower is better)
METRICS = {
    "rmse": ("m", "RMSE of |p_ref - p| after the window"),
    "rmse_x": ("m", "RMSE in X after the window"),
    "rmse_y": ("m", "RMSE in Y after the window"),
    "rmse_z": ("m", "RMSE in Z after the window"),
    "max_error": ("m", "largest |p_ref - p| after the window"),
    "ise": ("m^2 s", "integral of |p_ref - p|^2 over the run"),
    "peak_force": ("N", "largest actuator force"),
    "rms_force": ("N", "RMS actuator force"),
    "settling_time": ("s", "time after which |p_ref - p| stays within settle_tol"),
    "force_tv": ("N/s", "force total variation per second (chattering)"),
}


def force_tv_per_s(result) -> float:
    """Total variation of the applied force per second, N/s (the last,
    unapplied sample left out)."""
    f = np.asarray(result.f, float)[:-1]
    t = np.asarray(result.t, float)[:-1]
    if f.shape[0] < 2:
        return math.nan
    dur = t[-1] - t[0]
    return float(np.abs(np.diff(f, axis=0)).sum() / dur) if dur > 0 else math.nan


def compare_metrics(result, window: float = 0.0, settle_tol: float = 1e-3) -> dict:
    """The metrics of :data:`METRICS` for one SimResult (see the module docstring)."""
    t = np.asarray(result.t, float)
    e = np.asarray(result.p_ref, float) - np.asarray(result.p, float)
    en = np.linalg.norm(e, axis=1)
    after = t >= window
    out = {}
    if after.any() and np.isfinite(e[after]).all():
        ea = e[after]
        for i, ax in enumerate("xyz"):
            out[f"rmse_{ax}"] = float(np.sqrt(np.mean(ea[:, i] ** 2)))
        out["rmse"] = float(np.sqrt(np.mean(np.sum(ea ** 2, axis=1))))
        out["max_error"] = float(en[after].max())
    else:
        for k in ("rmse_x", "rmse_y", "rmse_z", "rmse", "max_error"):
            out[k] = math.nan
    out["ise"] = float(np.trapezoid(en ** 2, t)) if t.size > 1 else math.nan
    f = np.asarray(result.f, float)[:-1] if len(result.f) > 1 else np.asarray(result.f, float)
    out["peak_force"] = float(np.abs(f).max()) if f.size else math.nan
    out["rms_force"] = float(np.sqrt(np.mean(f ** 2))) if f.size else math.nan
    bad = np.nonzero(~(en <= settle_tol))[0]
    if bad.size == 0:
        out["settling_time"] = float(t[0])
    elif bad[-1] == t.size - 1:
        out["settling_time"] = math.nan
    else:
        out["settling_time"] = float(t[bad[-1] + 1])
    out["force_tv"] = force_tv_per_s(result)
    return out
