"""The comparison metrics of one run (``lindelta compare``, ``lindelta tune``).

Each is a value of :func:`lindelta.experiments.metrics.metrics` (the one
metrics function), under the name compare has always used. All errors are
the platform's, e = p_ref - p (m), over the control samples, measured with
the Euclidean norm |e|. A settling window [0, window) can be left out of the
RMSE and the largest error (the start from rest off the reference is then
not counted); the other metrics are over the whole run.

* ``rmse_x``, ``rmse_y``, ``rmse_z`` (m): sqrt(mean(e_i^2)) after the window;
  ``rmse`` (m): the RMS of |e| after the window, sqrt(rmse_x^2 + rmse_y^2 + rmse_z^2);
* ``max_error`` (m): max |e| after the window;
* ``ise`` (m^2 s): the integral of |e|^2 over the whole run (trapezoid);
* ``peak_force`` (N): max |f_i| over the run; ``rms_force`` (N):
  sqrt(mean(f_i^2)) over the run and the three actuators (the last,
  never applied, sample left out of both);
* ``settling_time`` (s): the first time after which |e| stays at or below
  ``settle_tol`` (m) to the end (NaN if it never does);
* ``force_tv`` (N/s): the force's total variation per second,
  sum_k sum_i |f_i[k+1] - f_i[k]| / duration: chattering.
"""

from __future__ import annotations

from ..experiments.metrics import DEFAULT_SETTLE_TOL, metrics

#: metric -> (unit, meaning)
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

#: compare's name -> the key of :func:`~lindelta.experiments.metrics.metrics`
#: (a pair: a component of it), and whether it is measured after the window
NAMES = {
    "rmse_x": (("rmse_m", "x"), True),
    "rmse_y": (("rmse_m", "y"), True),
    "rmse_z": (("rmse_m", "z"), True),
    "rmse": ("rmse_norm_m", True),
    "max_error": ("max_error_m", True),
    "ise": ("ise_m2_s", False),
    "peak_force": ("peak_force_n", False),
    "rms_force": ("rms_force_n", False),
    "settling_time": ("settling_time_s", False),
    "force_tv": ("force_tv_n_s", False),
}


def _get(m: dict, key):
    return m[key[0]][key[1]] if isinstance(key, tuple) else m[key]


def compare_metrics(result, window: float = 0.0, settle_tol: float = DEFAULT_SETTLE_TOL) -> dict:
    """The metrics of :data:`METRICS` for one SimResult (see the module
    docstring): :func:`~lindelta.experiments.metrics.metrics` over the whole
    run, and over t >= ``window`` for the RMSE and the largest error."""
    keys = {w: tuple(dict.fromkeys(k[0] if isinstance(k, tuple) else k
                                   for k, windowed in NAMES.values() if windowed == w))
            for w in (True, False)}
    if window <= 0.0:
        whole = after = metrics(result, norm="2", settle_tol=settle_tol,
                                keys=keys[True] + keys[False])
    else:
        whole = metrics(result, norm="2", settle_tol=settle_tol, keys=keys[False])
        after = metrics(result, window=(window, None), norm="2", keys=keys[True])
    out = {name: float(_get(after if windowed else whole, key))
           for name, (key, windowed) in NAMES.items()}
    return {name: out[name] for name in ("rmse_x", "rmse_y", "rmse_z", "rmse", "max_error",
                                         "ise", "peak_force", "rms_force", "settling_time",
                                         "force_tv")}


def force_tv_per_s(result) -> float:
    """Total variation of the applied force per second, N/s (the last,
    unapplied sample left out): ``force_tv`` of :func:`compare_metrics`."""
    return metrics(result, keys=("force_tv_n_s",))["force_tv_n_s"]
