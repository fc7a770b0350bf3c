"""One metrics function serves simulate, compare and sweep: every number
each reported before it is the same now, on the paper's robot and on a
printer-sized one, against copies of the three old implementations kept
here as the independent reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

import lindelta as ld
from lindelta.compare.metrics import compare_metrics, force_tv_per_s
from lindelta.experiments.metrics import ALL_KEYS, metrics, run_metrics
from lindelta.plants import make_plant
from lindelta.sweep.run import sweep_metrics

PRINTER = ld.RobotParams(a=0.12, c=0.02, d=0.03, L=0.25, z_min=0.25, z_max=0.45, m_p=0.1,
                         m_s=0.15, m_l=0.02, gravity=(0, 0, -9.81), rod_radius=0.003,
                         parallelogram_width=0.04)
ROBOTS = {"paper": ld.RobotParams.paper(), "printer": PRINTER}


# --------------------------------------------------------------------------- #
# the old implementations, as they were (experiments/metrics.py, sweep/run.py,
# compare/metrics.py before the one function)
def _old_rms(e):
    e = np.asarray(e, dtype=float)
    ok = np.isfinite(e).all(axis=1)
    if not ok.any():
        return np.full(e.shape[1], math.nan)
    return np.sqrt(np.mean(e[ok] ** 2, axis=0))


def _old_max_abs(a):
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    return float(np.max(np.abs(a))) if a.size else math.nan


def old_run_metrics(result):
    core = ("rmse_m", "joint_rmse_m", "max_abs_error_m", "max_abs_force_n", "n_samples",
            "duration_s", "complete", "message")
    e_task = np.asarray(result.p_ref, dtype=float) - np.asarray(result.p, dtype=float)
    e_joint = np.asarray(result.q_ref, dtype=float) - np.asarray(result.q, dtype=float)
    rt = _old_rms(e_task) if e_task.size else np.full(3, math.nan)
    rj = _old_rms(e_joint) if e_joint.size else np.full(3, math.nan)
    t = np.asarray(result.t, dtype=float)
    out = {"rmse_m": {"x": float(rt[0]), "y": float(rt[1]), "z": float(rt[2])},
           "joint_rmse_m": [float(v) for v in rj],
           "max_abs_error_m": _old_max_abs(e_task), "max_abs_force_n": _old_max_abs(result.f),
           "n_samples": int(t.size), "duration_s": float(t[-1]) if t.size else 0.0,
           "complete": bool(result.complete), "message": str(result.message or "")}
    diag = {}
    for key, col in (result.extra or {}).items():
        diag[key if key.startswith("max_") else f"max_{key}"] = _old_max_abs(col)
    for key, val in ((result.meta or {}).get("plant_summary") or {}).items():
        if isinstance(val, bool) or not isinstance(val, (int, float, np.floating, np.integer)):
            continue
        val = int(val) if isinstance(val, (int, np.integer)) else float(val)
        if key in diag and math.isfinite(diag[key]) and math.isfinite(val):
            diag[key] = max(diag[key], float(val))
        else:
            diag[key] = val
    for key, val in diag.items():
        if key not in core:
            out[key] = val
    return out


def old_sweep_metrics(result):
    m = old_run_metrics(result)
    r = m["rmse_m"]
    m["rmse_norm_m"] = float(math.sqrt(r["x"] ** 2 + r["y"] ** 2 + r["z"] ** 2))
    return m


def old_force_tv(result):
    f = np.asarray(result.f, float)[:-1]
    t = np.asarray(result.t, float)[:-1]
    if f.shape[0] < 2:
        return math.nan
    dur = t[-1] - t[0]
    return float(np.abs(np.diff(f, axis=0)).sum() / dur) if dur > 0 else math.nan


def old_compare_metrics(result, window=0.0, settle_tol=1e-3):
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
    out["force_tv"] = old_force_tv(result)
    return out


# --------------------------------------------------------------------------- #
def _same(a, b):
    """a and b identical, NaN equal to NaN (bit for bit for floats)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and list(a) == list(b) and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(map(_same, a, b))
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return type(a) is type(b) and a == b


#: compare's RMSEs were sums in another order (a column at a time; the sum of
#: the squared components per sample) than simulate's (all columns at once;
#: the root of the squared per-axis RMSEs); one function computes them one
#: way, simulate's, so compare's move by rounding: measured at most 4e-15
#: relative on these runs (the two old formulas differ from each other by as
#: much); each summation's error bound is ~N eps = 2e-12 for N = 1e4
ROUNDING = 2e-14
#: the RMSE keys of compare that moved by rounding; all the others are bit for bit
ROUNDED = {"rmse_x", "rmse_y", "rmse_z", "rmse"}


def _runs(robot):
    """A complete CTC run on the helix, a PID hold off its start, and a run
    that stops early (tracking bound), on the rigid-rod plant."""
    plant = make_plant("rigid-rod", robot)
    zc = 0.5 * (robot.z_min + robot.z_max)
    helix = ld.Helix(r0=0.02, z0=robot.z_min + 0.02, v=0.01) if robot is PRINTER else \
        ld.Helix.paper()
    ctc = ld.ComputedTorque(ld.MassSplitModel(robot), 1500.0, 200.0)
    out = {"ctc": ld.simulate(plant, ctc, helix, 3.0, start="paper" if robot is not PRINTER
                              else [0.0, 0.005, robot.z_min + 0.02]),
           "pid": ld.simulate(make_plant("rigid-rod", robot), ld.PID(2500.0, 200.0, 350.0),
                              ld.Hold([0.01, 0.0, zc]), 2.0, start=[0.0, 0.0, zc]),
           "stopped": ld.simulate(make_plant("rigid-rod", robot), ld.PID(5.0, 0.0, 0.0),
                                  ld.Hold([0.0, 0.0, zc]), 2.0, start=[0.0, 0.0, zc],
                                  max_tracking_error=1e-4, on_failure="return")}
    assert out["ctc"].complete and out["pid"].complete and not out["stopped"].complete
    return out


@pytest.fixture(scope="module", params=list(ROBOTS))
def runs(request):
    return _runs(ROBOTS[request.param])


def test_simulate_and_sweep_numbers_are_bit_for_bit(runs):
    for name, res in runs.items():
        assert _same(run_metrics(res), old_run_metrics(res)), name
        assert _same(sweep_metrics(res), old_sweep_metrics(res)), name


@pytest.mark.parametrize("window,tol", [(0.0, 1e-3), (0.5, 2e-4), (1.5, 1e-2)])
def test_compare_numbers_unchanged(runs, window, tol):
    for name, res in runs.items():
        new, old = compare_metrics(res, window, tol), old_compare_metrics(res, window, tol)
        assert list(new) == list(old)
        for k in old:
            if k in ROUNDED and math.isfinite(old[k]):
                assert abs(new[k] - old[k]) <= ROUNDING * abs(old[k]), (name, k, new[k], old[k])
            else:
                assert _same(new[k], old[k]), (name, k, new[k], old[k])
        assert _same(force_tv_per_s(res), old_force_tv(res))


def test_the_dialects_are_views_of_one_function(runs):
    res = runs["ctc"]
    m = metrics(res)
    assert run_metrics(res)["rmse_m"] is not m["rmse_m"]
    assert _same(run_metrics(res)["rmse_m"], m["rmse_m"])
    c = compare_metrics(res, 0.5)
    w = metrics(res, window=(0.5, None))
    assert c["rmse_x"] == w["rmse_m"]["x"] and c["max_error"] == w["max_error_m"]
    assert c["ise"] == m["ise_m2_s"] and c["force_tv"] == m["force_tv_n_s"]


def test_window_and_norm_by_hand():
    """Formulas on a made-up run: e_x = 3 mm, e_y = 4 mm before t = 1 s, 0 after."""
    t = np.linspace(0.0, 2.0, 201)
    e = np.zeros((t.size, 3))
    e[t < 1.0, 0], e[t < 1.0, 1] = 3e-3, 4e-3
    z = np.zeros_like(e)
    f = np.zeros_like(e)
    f[:, 0] = np.where(np.arange(t.size) % 2 == 0, 2.0, -1.0)
    f[-1, 0] = 50.0                                     # the last sample: never applied
    res = ld.SimResult(t=t, q=z, qd=z, q_ref=e, qd_ref=z, qdd_ref=z, p=z, p_ref=e, f=f)
    m = metrics(res)
    n_before = int((t < 1.0).sum())                     # 100 samples of |e| = 5 mm
    assert m["rmse_m"]["x"] == pytest.approx(3e-3 * math.sqrt(n_before / t.size), rel=1e-14)
    assert m["rmse_norm_m"] == pytest.approx(5e-3 * math.sqrt(n_before / t.size), rel=1e-14)
    assert m["max_error_m"] == pytest.approx(5e-3, rel=1e-15)
    assert m["max_abs_error_m"] == pytest.approx(4e-3, rel=1e-15)
    assert metrics(res, norm="inf")["max_error_m"] == pytest.approx(4e-3, rel=1e-15)
    assert m["settling_time_s"] == pytest.approx(1.0)
    # ISE: 25e-6 m^2 over [0, 0.99] s plus the trapezoid's half step to 1.0 s
    assert m["ise_m2_s"] == pytest.approx(25e-6 * (0.99 + 0.005), rel=1e-12)
    assert m["max_abs_force_n"] == 50.0 and m["peak_force_n"] == 2.0
    assert m["force_tv_n_s"] == pytest.approx(3.0 * 199 / 1.99, rel=1e-12)
    assert m["joint_rmse_m"][1] == m["rmse_m"]["y"]
    late = metrics(res, window=(1.0, None))
    assert late["rmse_m"] == {"x": 0.0, "y": 0.0, "z": 0.0} and late["max_error_m"] == 0.0
    assert late["settling_time_s"] == 1.0
    assert math.isnan(metrics(res, window=(5.0, 6.0))["rmse_m"]["x"])


def test_bad_window_and_norm_are_refused():
    t = np.linspace(0.0, 1.0, 11)
    z = np.zeros((t.size, 3))
    res = ld.SimResult(t=t, q=z, qd=z, q_ref=z, qd_ref=z, qdd_ref=z, p=z, p_ref=z, f=z)
    with pytest.raises(ValueError, match="norm must be one of '2', 'inf'"):
        metrics(res, norm="1")
    with pytest.raises(ValueError, match="t0 <= t1"):
        metrics(res, window=(1.0, 0.5))
    with pytest.raises(ValueError, match="window must be None or"):
        metrics(res, window=3.0)


def test_keys_select_without_changing_a_value(runs):
    res = runs["pid"]
    everything = metrics(res)
    some = metrics(res, keys=("force_tv_n_s", "rmse_m", "diagnostics"))
    assert list(some) == ["rmse_m", "force_tv_n_s"] + [k for k in everything
                                                       if k not in ALL_KEYS]
    assert all(_same(some[k], everything[k]) for k in some)
    with pytest.raises(ValueError, match="no metric 'rmse'"):
        metrics(res, keys=("rmse",))
