"""Motion kinds (issue 11, item 5): profiles, blended paths, recorded paths and
the pick-and-place cycle, each against closed forms or finite differences."""

import math
import warnings

import numpy as np
import pytest

import lindelta as ld
from lindelta.errors import ConfigError, ParameterError
from lindelta.motion import (BlendedPath, JerkLimited, PickPlaceCycle, PointToPoint, Quintic,
                             Recorded, Trapezoid, Waypoints, fit_pick_place, pick_place_points)
from lindelta.trajectories import check_trajectory

PRINTER = ld.RobotParams(a=0.12, c=0.02, d=0.03, L=0.25, z_min=0.25, z_max=0.45, m_p=0.1,
                         m_s=0.15, m_l=0.02, gravity=(0, 0, -9.81), rod_radius=0.003,
                         parallelogram_width=0.04)
PAPER = ld.RobotParams.paper()


def _fd_check(traj, T, n=4001, tol=1e-4):
    """pd and pdd of a trajectory against central differences of p and pd."""
    t = np.linspace(0.0, T, n)
    p, pd, pdd = traj.evaluate(t)
    h = t[1] - t[0]
    fd_v = (p[2:] - p[:-2]) / (2 * h)
    fd_a = (pd[2:] - pd[:-2]) / (2 * h)
    sv = np.abs(pd).max() + 1e-12
    sa = np.abs(pdd).max() + 1e-12
    # the trapezoid's speed has kinks and its acceleration jumps: compare
    # away from those few samples
    err_v = np.abs(fd_v - pd[1:-1]).max(axis=1)
    assert np.quantile(err_v, 0.995) <= tol * sv
    assert err_v.max() <= 0.01 * sv
    err = np.abs(fd_a - pdd[1:-1]).max(axis=1)
    assert np.quantile(err, 0.99) <= 10 * tol * sa


def test_quintic_closed_form():
    prof = Quintic(0.3, v_max=1.0, a_max=10.0)
    D, T = 0.3, prof.duration
    assert math.isclose(T, max(15 * D / 8 / 1.0, math.sqrt(10 * D / math.sqrt(3) / 10.0)))
    t = np.linspace(0, T, 20001)
    s, sd, sdd = prof.evaluate(t)
    assert s[0] == 0 and math.isclose(s[-1], D) and sd[0] == sd[-1] == 0 and abs(sdd[0]) < 1e-12
    assert math.isclose(sd.max(), 15 * D / (8 * T), rel_tol=1e-6)
    assert math.isclose(np.abs(sdd).max(), 10 * D / (math.sqrt(3) * T ** 2), rel_tol=1e-5)
    assert sd.max() <= 1.0 + 1e-9 and np.abs(sdd).max() <= 10.0 + 1e-6
    _fd_check(PointToPoint([0, 0, 0.3], [0.1, 0.05, 0.35], "quintic", duration=0.5), 0.5)


def test_trapezoid_and_triangle():
    tr = Trapezoid(0.3, 1.0, 10.0)
    assert math.isclose(tr.duration, 0.3 / 1.0 + 1.0 / 10.0)
    t = np.linspace(0, tr.duration, 20001)
    s, sd, sdd = tr.evaluate(t)
    assert math.isclose(s[-1], 0.3) and math.isclose(sd.max(), 1.0) and np.abs(sdd).max() == 10
    tri = Trapezoid(0.05, 1.0, 10.0)  # 0.05 < v^2 / a = 0.1
    assert math.isclose(tri.duration, 2 * math.sqrt(0.05 / 10.0))
    assert math.isclose(tri.evaluate(np.array([tri.duration / 2]))[1][0], math.sqrt(0.05 * 10))
    _fd_check(PointToPoint([0, 0, 0.3], [0.1, 0, 0.3], "trapezoid", v_max=0.5, a_max=5.0),
              0.5, tol=2e-4)


def test_jerk_limited_by_ruckig_respects_its_limits():
    jl = JerkLimited(0.3, 1.0, 10.0, 200.0)
    t = np.linspace(0, jl.duration, 40001)
    s, sd, sdd = jl.evaluate(t)
    assert math.isclose(s[-1], 0.3, abs_tol=1e-9) and abs(sd[-1]) < 1e-9
    assert sd.max() <= 1.0 + 1e-9 and np.abs(sdd).max() <= 10.0 + 1e-9
    jerk = np.diff(sdd) / np.diff(t)
    assert np.abs(jerk).max() <= 200.0 * (1 + 1e-3)
    # the jerk limit costs time against the trapezoid with the same v, a
    assert jl.duration > Trapezoid(0.3, 1.0, 10.0).duration
    assert math.isclose(jl.duration, Trapezoid(0.3, 1.0, 10.0).duration + 10.0 / 200.0,
                        rel_tol=1e-6)  # closed form when both v and a are reached
    with pytest.raises(ParameterError, match="j_max"):
        PointToPoint([0, 0, 0.3], [0.1, 0, 0.3], "jerk", v_max=1.0, a_max=5.0)


def test_blended_path_is_c2_and_stays_near_the_corners():
    pts = np.array([[0, 0, 0.3], [0, 0, 0.33], [0.2, 0, 0.33], [0.2, 0.1, 0.3]])
    path = BlendedPath(pts, blend=0.02)
    p, d1, d2 = path(path.breaks)
    eps = 1e-11  # the third derivative is about 1e4 / m^2 on a blend
    for sb in path.breaks[1:-1]:
        a = path(np.array([sb - eps]))
        b = path(np.array([sb + eps]))
        for k in range(3):
            assert np.abs(a[k] - b[k]).max() < 1e-6, (sb, k)
    s = np.linspace(0, path.length, 20001)
    P, D1, D2 = path(s)
    np.testing.assert_allclose(P[0], pts[0]) and np.testing.assert_allclose(P[-1], pts[-1])
    assert np.abs(np.linalg.norm(D1, axis=1) - 1).max() < 0.35  # close to arc length
    # central differences
    h = s[1] - s[0]
    assert np.abs((P[2:] - P[:-2]) / (2 * h) - D1[1:-1]).max() < 1e-6
    assert np.abs((D1[2:] - D1[:-2]) / (2 * h) - D2[1:-1]).max() < 1e-3 * np.abs(D2).max()
    # every point within blend of the polyline's corners region
    for c in pts[1:-1]:
        near = np.linalg.norm(P - c, axis=1) < 0.02 + 1e-9
        assert near.any() and np.linalg.norm(P - c, axis=1).min() > 1e-3  # corner cut
    wp = Waypoints(pts, blend=0.02, profile="trapezoid", v_max=0.5, a_max=5.0)
    _fd_check(wp, wp.duration, tol=3e-4)
    with pytest.raises(ParameterError, match="coincide"):
        BlendedPath([[0, 0, 0.3], [0, 0, 0.3]])


def test_recorded_path_from_csv(tmp_path):
    t = np.linspace(0, 2, 401)
    x, y, z = 0.02 * np.sin(3 * t), 0.01 * np.cos(2 * t), 0.35 + 0.01 * t
    f = tmp_path / "rec.csv"
    f.write_text("t,x,y,z\n" + "\n".join(f"{a},{b},{c},{d}" for a, b, c, d in zip(t, x, y, z)))
    rec = Recorded(f)
    tt = np.linspace(0.2, 1.8, 50)
    p, pd, pdd = rec.evaluate(tt)
    np.testing.assert_allclose(pd[:, 0], 0.06 * np.cos(3 * tt), atol=1e-6)
    np.testing.assert_allclose(pdd[:, 0], -0.18 * np.sin(3 * tt), atol=1e-4)
    assert rec.rms_deviation_m < 1e-12  # interpolating
    # noisy samples: the smoothing spline with the noise level stated gets the
    # velocity far better than interpolating
    rng = np.random.default_rng(0)
    noisy = np.column_stack([t, x + rng.normal(0, 1e-4, t.size), y, z])
    raw, smooth = Recorded(noisy), Recorded(noisy, smoothing_m=1e-4)
    e_raw = np.abs(raw.evaluate(tt)[1][:, 0] - 0.06 * np.cos(3 * tt)).max()
    e_sm = np.abs(smooth.evaluate(tt)[1][:, 0] - 0.06 * np.cos(3 * tt)).max()
    assert e_sm < 0.2 * e_raw and math.isclose(smooth.rms_deviation_m, 1e-4, rel_tol=0.3)
    check_trajectory(PAPER.replace(z_min=0.3), rec, 2.0)
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x,y,z\n0,0,0,0.4\n0.1,0,0,zero\n")
    with pytest.raises(ConfigError, match="line 3"):
        Recorded(bad)
    bad.write_text("time,x,y,z\n")
    with pytest.raises(ConfigError, match="header"):
        Recorded(bad)


def test_pick_and_place_geometry_and_scaling():
    pts = pick_place_points(PAPER)
    up = np.array([0.0, 1.0, 0.0])  # the paper's robot: gravity -Y
    assert math.isclose(np.linalg.norm(pts[2] - pts[1]), 0.305)
    assert math.isclose((pts[1] - pts[0]) @ up, 0.025) and math.isclose((pts[2] - pts[3]) @ up, 0.025)
    assert abs((pts[2] - pts[1]) @ up) < 1e-12
    # the paper's robot runs the full 25/305/25 mm cycle (its inscribed
    # cylinder has a 168 mm radius; the corners lie within 155 mm of the axis)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        path, info = fit_pick_place(PAPER)
    assert info["scale"] == 1.0 and info["warning"] is None
    # the printer's is smaller: scaled down, with a warning that says how much
    with pytest.warns(UserWarning, match="scaled by"):
        path, info = fit_pick_place(PRINTER.replace(rail_radius=0.01))
    assert 0.3 < info["scale"] < 1.0
    s = np.linspace(0, path.length, 3001)
    assert ld.kinematics.in_workspace(PRINTER.replace(rail_radius=0.01), path(s)[0]).all()
    # orientation turns the span about "up" (Z for the printer)
    p90 = pick_place_points(PRINTER, orientation_deg=90.0)
    d = p90[2] - p90[1]
    assert abs(d[0]) < 1e-12 and math.isclose(abs(d[1]), 0.305)


def test_pick_place_cycle_evaluates_the_whole_cycle():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        path, _ = fit_pick_place(PAPER)
    cyc = PickPlaceCycle(path, dwell=0.1, profile="trapezoid", v_max=1.0, a_max=10.0, cycles=2)
    T1 = cyc.moves[0].duration
    assert math.isclose(cyc.period, 2 * T1 + 0.2) and math.isclose(cyc.duration, 2 * cyc.period)
    t = np.array([0.0, T1 + 0.05, cyc.period, cyc.duration + 1.0])
    p, pd, _ = cyc.evaluate(t)
    np.testing.assert_allclose(p[1], path.points[-1], atol=1e-12)  # dwelling at the place point
    np.testing.assert_allclose(p[0], path.points[0], atol=1e-12)
    np.testing.assert_allclose(p[2], path.points[0], atol=1e-9)   # back after one period
    assert np.abs(pd[1]).max() == 0 and np.abs(pd[3]).max() == 0
    check_trajectory(PAPER, cyc, cyc.duration)


# --------------------------------------------------------------------------- #
# the same kinds as trajectory plug-ins of an experiment file


def _experiment(traj, duration=1.0):
    from lindelta.config import Experiment

    return Experiment.from_dict({
        "robot": {}, "trajectory": traj,
        "controller": {"type": "ctc", "model": "rigid-rod", "kp": 1500.0, "kv": 200.0},
        "plant": {"type": "rigid-rod"},
        "simulation": {"duration": duration, "start": "reference"}})


@pytest.mark.parametrize("traj", [
    {"type": "point_to_point", "start": [0, 0, 0.5], "goal": [0.05, 0.02, 0.55],
     "profile": "jerk", "v_max": 0.5, "a_max": 5.0, "j_max": 100.0},
    {"type": "waypoints", "points": [[0, 0, 0.5], [0.05, 0, 0.5], [0.05, 0.05, 0.55]],
     "blend": 0.01, "v_max": 0.3, "a_max": 3.0},
    {"type": "pick_place", "center": [0, 0, 0.6], "up": [0, 1, 0], "v_max": 1.0, "a_max": 10.0,
     "dwell": 0.05},
    {"type": "recorded", "samples": [[t, 0.01 * math.sin(t), 0, 0.5] for t in np.linspace(0, 1, 20)]},
])
def test_plugins_run_from_a_config(traj):
    from lindelta.config import run_experiment

    exp = _experiment(traj)
    res = run_experiment(exp)
    assert res.complete and np.abs(res.p - res.p_ref).max() < 2e-4
    assert 0 < exp.trajectory.duration_hint <= 1.5
    # the plug-in evaluates what the motion class evaluates
    t = np.linspace(0, 1, 7)
    for a, b in zip(exp.trajectory.evaluate(t), exp.trajectory.motion.evaluate(t)):
        np.testing.assert_array_equal(a, b)


def test_plugins_refuse_bad_input_naming_the_key(tmp_path):
    from lindelta.errors import ConfigError

    with pytest.raises(ConfigError, match=r"\[trajectory\].*unreachable"):
        _experiment({"type": "pick_place", "center": [0, 0, 0.6], "up": [0, 1, 0], "span": 0.5,
                     "v_max": 1.0, "a_max": 10.0})
    with pytest.raises(ConfigError, match=r"\[trajectory\] v_max, a_max|v_max"):
        _experiment({"type": "waypoints", "points": [[0, 0, 0.5], [0.05, 0, 0.5]]})
    with pytest.raises(ConfigError, match=r"\[trajectory\] file.*cannot read"):
        _experiment({"type": "recorded", "file": str(tmp_path / "missing.csv")})
    with pytest.raises(ConfigError, match=r"\[trajectory\] points"):
        _experiment({"type": "waypoints", "points": [[0, 0, 0.5]], "v_max": 1.0, "a_max": 1.0})
