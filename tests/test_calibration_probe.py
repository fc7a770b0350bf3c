"""Probe mode (issue 18, item 5): Klipper's default 7-point probe set is
accepted with the parameters it can identify, and the free set does not
depend on how the towers are numbered."""

import json
import math

import numpy as np
import pytest

from lindelta.calibration.data import check_probe, write_csv
from lindelta.calibration.estimate import fit
from lindelta.calibration.study import simulate_probe
from lindelta.cli import main
from lindelta.geometry import GROUPS, Geometry, GeometryErrors

from robots import PRINTER

ZB = PRINTER.z_max


def klipper_default_points(radius):
    """DELTA_CALIBRATE's default probe points (Klipper's Delta_Calibrate
    document and delta_calibrate.py): the centre, and six points at 90 + 60 k
    degrees at 0.95, 0.90, 0.85, 0.70, 0.75, 0.80 of the probing radius."""
    pts = [(0.0, 0.0)]
    for k, s in enumerate((0.95, 0.90, 0.85, 0.70, 0.75, 0.80)):
        a = math.radians(90.0 + 60.0 * k)
        pts.append((radius * s * math.cos(a), radius * s * math.sin(a)))
    return np.array(pts)


def _robot_file(tmp_path, robot=PRINTER):
    path = tmp_path / "robot.toml"
    path.write_text("[robot]\n" + "\n".join(f"{k} = {json.dumps(v)}"
                                            for k, v in robot.to_dict().items()) + "\n")
    return path


def test_klippers_7_point_probe_set_is_accepted(tmp_path, capsys):
    """Before: 'at least 19 measurements are needed', and only --params dq0,da
    ran (the message did not suggest it)."""
    err = GeometryErrors(dq0=(6e-4, -3e-4, 2e-4), da=(4e-4, -5e-4, 1e-4),
                         dtheta=(0.003, -0.004, 0.002))
    xy = klipper_default_points(0.08)
    zt = simulate_probe(Geometry(PRINTER, err), xy, ZB, 1e-5, np.random.default_rng(0))
    meas = tmp_path / "k7.csv"
    write_csv(meas, ("x_m", "y_m", "z_m"), np.column_stack([xy, zt]), "frame: lindelta")
    out = tmp_path / "cal"
    assert main(["calibrate", str(meas), "--config", str(_robot_file(tmp_path)), "--out",
                 str(out)]) == 0
    rep = json.loads((out / "calibration.json").read_text())
    fitted = [n for n, v in rep["parameters"].items() if v["status"] == "fitted"]
    # 7 heights: 6 parameters with a residual left, Klipper's own count
    assert sorted(fitted) == sorted(f"{g}_{i}" for g in ("dq0", "da") for i in (1, 2, 3))
    assert rep["residual_rms_after_m"] < 0.1 * rep["residual_rms_before_m"]
    assert rep["klipper_export"]["bed_rms_m"] < 2e-5


def _relabel(robot, err, perm):
    """The same physical robot with lindelta tower i called perm.index(i):
    tower j of the new numbering is old tower perm[j]."""
    ang = tuple(robot.tower_angles_deg[k] for k in perm)
    new = GeometryErrors(**{g: tuple(getattr(err, g)[k] for k in perm) for g in GROUPS})
    return robot.replace(tower_angles_deg=ang), new


def _bed_points():
    """Points of the bed that the workspace check accepts (cond(J) <= 10, 3 mm
    to spare), on a 13 x 13 grid of +-0.18 m."""
    from lindelta import kinematics as kin

    g = np.linspace(-0.18, 0.18, 13)
    X, Y = np.meshgrid(g, g)
    ok = [(x, y) for x, y in zip(X.ravel(), Y.ravel())
          if all(kin.check_point(PRINTER, np.array([x + dx, y + dy, ZB]), 10.0).ok
                 for dx, dy in ((0, 0), (3e-3, 0), (-3e-3, 0), (0, 3e-3), (0, -3e-3)))]
    return np.array(ok)


@pytest.mark.parametrize("seed", [2, 3, 6, 7, 9, 11])
@pytest.mark.parametrize("perm", [(1, 2, 0), (1, 0, 2)], ids=["cyclic", "swap-1-2"])
def test_free_set_does_not_depend_on_tower_numbering(seed, perm):
    """Before: the free set was chosen parameter by parameter in name order,
    so of the same robot and data one numbering freed tilt_t_2 (or dL_3) and
    another held it; on these 25 random bed points, 6 of 12 seeds."""
    err = GeometryErrors.random(np.random.default_rng(seed))
    allp = _bed_points()
    xy = allp[np.random.default_rng(100 + seed).choice(len(allp), 25, replace=False)]
    zt = simulate_probe(Geometry(PRINTER, err), xy, ZB, 1e-5, np.random.default_rng(seed + 10))
    pts = np.column_stack([xy, zt])
    res = {}
    for lab, (robot, e) in (("a", (PRINTER, err)), ("b", _relabel(PRINTER, err, perm))):
        m = check_probe(robot, pts, ZB)
        res[lab] = fit(robot, "probe", m.q, z_bed=ZB)
    a, b = res["a"], res["b"]
    # tower j of b is tower perm[j] of a
    to_a = {f"{g}_{j + 1}": f"{g}_{perm[j] + 1}" for g in GROUPS for j in range(3)}
    assert sorted(to_a[n] for n in b.ident.free) == sorted(a.ident.free)
    assert b.rms_after == pytest.approx(a.rms_after, rel=1e-6, abs=1e-10)
    xa, xb = a.errors.to_dict(), b.errors.to_dict()
    for g in GROUPS:
        for j in range(3):
            assert xb[g][j] == pytest.approx(xa[g][perm[j]], abs=1e-8)
