"""Geometric calibration: error model, identifiability, fit, firmware model,
CSV formats, CLI (docs/calibration.md)."""

import json
import math
import tomllib

import numpy as np
import pytest

import lindelta as ld
from lindelta import kinematics as kin
from lindelta.calibration.data import check_full, read_measurements, write_csv
from lindelta.calibration.firmware import (FIRMWARE6, KlipperDelta, best_klipper, fit_klipper,
                                           printer_cfg)
from lindelta.calibration.estimate import FitError, fit, residual_jacobian, scales
from lindelta.geometry import NAMES, Geometry, GeometryErrors
from lindelta.calibration.plan import plan, workspace_grid
from lindelta.calibration.report import load_geometry
from lindelta.calibration.study import simulate_full, simulate_probe, study
from lindelta.cli import main
from lindelta.config import load_robot
from lindelta.errors import ConfigError, WorkspaceError

from robots import PRINTER

PAPER = ld.RobotParams()
ROBOTS = [pytest.param(PAPER, id="paper"), pytest.param(PRINTER, id="printer")]


def _points(robot, n=40, seed=0):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-0.06, 0.06, (n, 2)),
                            rng.uniform(robot.z_min, robot.z_max, n)])


# --------------------------------------------------------------------------- #
# the error model


@pytest.mark.parametrize("robot", ROBOTS)
def test_zero_errors_equal_lindelta_kinematics(robot):
    g = Geometry(robot)
    p = _points(robot)
    q = kin.inverse(robot, p)
    assert np.abs(g.inverse(p) - q).max() < 1e-12
    assert np.abs(g.forward(q) - kin.forward(robot, q)).max() < 1e-12
    assert np.abs(g.joint_jacobian(p) - kin.jacobian(robot, p)).max() < 1e-12
    # single points keep their shape
    assert g.inverse(p[0]).shape == (3,) and g.forward(q[0]).shape == (3,)


@pytest.mark.parametrize("robot", ROBOTS)
def test_error_fk_closed_form_against_newton_and_ik(robot):
    rng = np.random.default_rng(3)
    g = Geometry(robot, GeometryErrors.random(rng, 1e-3, 0.5))
    p = _points(robot, seed=1)
    q = g.inverse(p)
    # the errors matter at the mm level
    assert np.abs(q - kin.inverse(robot, p)).max() > 5e-4
    assert np.abs(g.forward(q) - p).max() < 1e-12
    # Newton alone, started at the nominal closed form (a second computation)
    p_newton = g.forward_newton(q, kin.forward(robot, q))
    assert np.abs(p_newton - p).max() < 1e-12
    # each rod has its own length
    S = g.centres(q)
    np.testing.assert_allclose(np.linalg.norm(p[:, None, :] - S, axis=2), g.L[None].repeat(40, 0),
                               atol=1e-12)


@pytest.mark.parametrize("robot", ROBOTS)
def test_position_jacobian_against_finite_differences(robot):
    rng = np.random.default_rng(5)
    err = GeometryErrors.random(rng)
    g = Geometry(robot, err)
    q = g.inverse(_points(robot, 10, seed=2))
    J = g.position_jacobian(q)
    x = err.to_vector()
    h = 1e-7
    for k in range(len(NAMES)):
        xp, xm = x.copy(), x.copy()
        xp[k] += h
        xm[k] -= h
        fd = (Geometry(robot, GeometryErrors.from_vector(xp)).forward(q)
              - Geometry(robot, GeometryErrors.from_vector(xm)).forward(q)) / (2 * h)
        assert np.abs(J[:, :, k] - fd).max() < 1e-7 * max(1.0, np.abs(fd).max()), NAMES[k]


def test_error_vector_round_trip_and_names():
    e = GeometryErrors(dtheta=(1e-3, 0, 0), dL=(0, 0, -2e-4), tilt_t=(0, 5e-4, 0))
    x = e.to_vector()
    assert x[NAMES.index("dtheta_1")] == 1e-3 and x[NAMES.index("dL_3")] == -2e-4
    assert x[NAMES.index("tilt_t_2")] == 5e-4 and np.count_nonzero(x) == 3
    assert GeometryErrors.from_vector(x) == e
    assert GeometryErrors.from_dict(e.to_dict()) == e
    assert len(NAMES) == 18 and GeometryErrors().is_zero()


# --------------------------------------------------------------------------- #
# identifiability


def _xy_shift(robot, v):
    """Error vector moving every sphere centre by the horizontal vector v (m):
    a translation of the robot's base frame in XY."""
    x = np.zeros(18)
    th = np.radians(robot.tower_angles_deg)
    for i in range(3):
        e = np.array([math.cos(th[i]), math.sin(th[i])])
        ed = np.array([-math.sin(th[i]), math.cos(th[i])])
        x[NAMES.index(f"da_{i + 1}")] = v @ e
        x[NAMES.index(f"dtheta_{i + 1}")] = (v @ ed) / robot.a
    return x


@pytest.mark.parametrize("robot", ROBOTS)
def test_probe_heights_cannot_see_an_xy_shift_full_positions_can(robot):
    p = workspace_grid(robot, 7, 3)
    q = kin.inverse(robot, p)
    g = Geometry(robot)
    v = _xy_shift(robot, np.array([1e-3, -0.5e-3]))
    _, Jf = residual_jacobian(g, "full", q, p)
    _, Jp = residual_jacobian(g, "probe", q, None, robot.z_max)
    # full mode: the platform moves with the base frame, exactly
    np.testing.assert_allclose((Jf @ v).reshape(-1, 3), np.tile([1e-3, -0.5e-3, 0.0], (len(p), 1)),
                               atol=1e-12)
    assert np.abs(Jp @ v).max() < 1e-15
    # a common zero offset of vertical rails moves the platform along z
    c = np.zeros(18)
    c[[NAMES.index(f"dq0_{i}") for i in (1, 2, 3)]] = 1e-4
    np.testing.assert_allclose((Jf @ c).reshape(-1, 3)[:, 2], 1e-4, atol=1e-15)


@pytest.mark.parametrize("robot", ROBOTS)
def test_plan_identifiability_per_mode(robot):
    _, _, full = plan(robot, "full", 30)
    assert full.rank == 18 and not full.held and full.condition < 1e3
    _, _, probe = plan(robot, "probe", 30)
    # probe heights: at least the XY shift (2) and the rotation about Z (1)
    # are exact null directions; zero offsets stay identifiable
    exact = [s for s, _ in probe.null_directions if s < 1e-12]
    assert len(exact) >= 3 and probe.rank <= 15
    assert all(f"dq0_{i}" in probe.free for i in (1, 2, 3))
    # the named directions are really invisible: J v ~ 0 for the exact ones
    z = robot.z_max
    pts = workspace_grid(robot, 9, z_levels=[z])
    _, J = residual_jacobian(Geometry(robot), "probe", kin.inverse(robot, pts), None, z)
    Js = J * scales(NAMES)[None]
    smax = np.linalg.svd(Js, compute_uv=False)[0]
    for (s, comp), v in zip(probe.null_directions, probe.null_vectors):
        if s < 1e-12:
            assert np.abs(Js @ v).max() < 1e-9 * smax
    # and the xy shift and the z rotation lie in the space they span
    N = probe.null_vectors[[k for k, (s, _) in enumerate(probe.null_directions) if s < 1e-12]]
    for v in (_xy_shift(robot, np.array([1e-3, 0.0])), _xy_shift(robot, np.array([0.0, 1e-3]))):
        vs = v / scales(NAMES)
        vs /= np.linalg.norm(vs)
        assert np.linalg.norm(N.T @ (N @ vs)) > 0.999


# --------------------------------------------------------------------------- #
# the study (issue 12): full mode below 20 um, parameters within 3 standard
# errors; the firmware's 6 parameters leave much more


@pytest.mark.parametrize("robot,seed", [(PRINTER, 0), (PAPER, 1)], ids=["printer", "paper"])
def test_study_full_mode_and_firmware(robot, seed):
    o = study(robot, seed=seed, noise=1e-5, n_full=60, n_probe=40)
    res = o["full"]
    assert res.ident.rank == 18
    assert o["full_grid_rms"] < 20e-6
    assert o["nominal_grid_rms"] > 50 * o["full_grid_rms"]
    z = np.array(list(o["full_z_scores"].values()))
    assert np.abs(z).max() < 3.0
    # residual sigma recovers the simulated noise (10 um)
    assert 0.8e-5 < res.sigma < 1.2e-5
    # firmware 6-parameter model on the same data: at least 20x worse
    assert o["firmware_full_grid_rms"] > 20 * o["full_grid_rms"]
    # probe mode: the bed gets flat (what probing is for) though 3-D stays off
    assert o["probe_bed_z_rms"] < 0.15 * o["nominal_bed_z_rms"]
    assert o["probe_bed_z_rms"] <= o["firmware_probe_bed_z_rms"] * 1.001


def test_unequal_rods_leave_a_bias_in_the_firmware_fit():
    err = GeometryErrors(dL=(0.5e-3, -0.3e-3, 0.0))
    o = study(PRINTER, seed=2, errors=err, n_full=50, n_probe=30)
    assert o["full_grid_rms"] < 20e-6
    assert o["firmware_full_grid_rms"] > 5 * o["full_grid_rms"]
    # the bias is systematic, not noise: the firmware residual RMS after its
    # own fit is far above the 10 um noise
    rng = np.random.default_rng(0)
    g = Geometry(PRINTER, err)
    _, q, _ = plan(PRINTER, "full", 50)
    p = simulate_full(g, q, 1e-5, rng)
    k, r = fit_klipper(KlipperDelta.nominal(PRINTER, PRINTER.z_max), FIRMWARE6, q, p)
    # (42 um on the poses the physical workspace allows: 4x the noise)
    assert math.sqrt(np.mean(r.fun ** 2)) > 3e-5


# --------------------------------------------------------------------------- #
# firmware model and Klipper mapping


@pytest.mark.parametrize("robot", ROBOTS)
def test_klipper_model_of_nominal_robot_is_lindelta_kinematics(robot):
    k = KlipperDelta.nominal(robot, robot.z_max)
    p = _points(robot)
    q = kin.inverse(robot, p)
    assert np.abs(k.inverse(p) - q).max() < 1e-12
    assert np.abs(k.forward(q) - p).max() < 1e-12
    # default towers land on Klipper's defaults (stepper_a 210, b 330, c 90)
    cfg = printer_cfg(k)
    assert "[stepper_a]\nposition_endstop" in cfg
    blocks = {b.split("]")[0]: b for b in cfg.split("[")[1:]}
    ang = {s: float(blocks[s].split("angle: ")[1].split()[0]) for s in
           ("stepper_a", "stepper_b", "stepper_c")}
    if robot.tower_angles_deg == (210.0, 330.0, 90.0):
        assert ang == {"stepper_a": 210.0, "stepper_b": 330.0, "stepper_c": 90.0}
    # position_endstop: nozzle height over the bed at the centre when homed (mm)
    end = float(blocks["stepper_a"].split("position_endstop: ")[1].split()[0])
    assert end == pytest.approx(1e3 * (robot.z_max - math.sqrt(robot.L ** 2 - robot.R ** 2)),
                                abs=1e-4)


def test_best_klipper_exact_for_what_it_expresses_not_for_tilts():
    grid = workspace_grid(PRINTER, 7, 3)
    g = Geometry(PRINTER, GeometryErrors(dq0=(3e-4, -2e-4, 1e-4), dL=(4e-4, 0, -3e-4)))
    err = best_klipper(g, grid, PRINTER.z_max).shape_error
    assert err.max() < 1e-9
    g = Geometry(PRINTER, GeometryErrors(tilt_r=(0.004, -0.003, 0.0)))
    err = best_klipper(g, grid, PRINTER.z_max).shape_error
    assert math.sqrt(np.mean(err ** 2)) > 1e-5


# --------------------------------------------------------------------------- #
# bad input


def test_fit_refuses_too_few_measurements_and_reports_non_convergence():
    g = Geometry(PRINTER, GeometryErrors.random(np.random.default_rng(0)))
    p = workspace_grid(PRINTER, 5, 2)
    q = kin.inverse(PRINTER, p)
    pm = g.forward(q)
    with pytest.raises(FitError, match="too few measurements.*at least 7"):
        fit(PRINTER, "full", q[:5], pm[:5])
    with pytest.raises(FitError, match="did not converge"):
        fit(PRINTER, "full", q, pm, max_nfev=1)


def test_csv_checks(tmp_path):
    robot = PRINTER
    f = tmp_path / "m.csv"
    f.write_text("q1_m,q2_m,x_m,y_m,z_m\n0.1,0.1,0,0,0.3\n")
    with pytest.raises(ConfigError, match="missing q3_m"):
        read_measurements(f, robot, "full")
    f.write_text("x_mm,y_mm,z_mm\n0,0,400\n")
    with pytest.raises(ConfigError, match="millimetres"):
        read_measurements(f, robot)
    p = np.array([[0.0, 0.0, 0.40]])
    q = kin.inverse(robot, p)
    write_csv(f, ("q1_m", "q2_m", "q3_m", "x_m", "y_m", "z_m"), np.column_stack([q, p * 1e3]))
    with pytest.raises(ConfigError, match="looks like millimetres"):
        read_measurements(f, robot)
    write_csv(f, ("q1_m", "q2_m", "q3_m", "x_m", "y_m", "z_m"),
              np.column_stack([q, [[0.0, 0.0, 0.6]]]))
    with pytest.raises(WorkspaceError, match="outside the workspace"):
        read_measurements(f, robot)
    with pytest.raises(WorkspaceError, match="does not belong"):
        check_full(robot, q, p + [0.0, 0.03, 0.0])
    f.write_text("x_m,y_m,z_m\n0,0,abc\n")
    with pytest.raises(ConfigError, match="row 2, column z_m"):
        read_measurements(f, robot)


# --------------------------------------------------------------------------- #
# CLI end to end


def _robot_file(tmp_path, robot):
    path = tmp_path / "robot.toml"
    lines = ["[robot]"] + [f"{k} = {json.dumps(v)}" for k, v in robot.to_dict().items()]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_cli_plan_then_fit_full(tmp_path, capsys):
    cfg = _robot_file(tmp_path, PRINTER)
    assert main(["calibrate", "--plan", str(cfg), "--out", str(tmp_path / "plan"),
                 "--poses", "40"]) == 0
    plan_json = json.loads((tmp_path / "plan" / "plan.json").read_text())
    assert plan_json["modes"]["full"]["rank"] == 18
    assert plan_json["modes"]["probe"]["held_at_nominal"]
    # "measure" the plan on a robot with errors
    data = np.loadtxt(tmp_path / "plan" / "plan_full.csv", delimiter=",", comments="#",
                      skiprows=3)
    q = data[:, :3]
    err = GeometryErrors.random(np.random.default_rng(7))
    p = simulate_full(Geometry(PRINTER, err), q, 1e-5, np.random.default_rng(8))
    meas = tmp_path / "meas.csv"
    write_csv(meas, ("q1_m", "q2_m", "q3_m", "x_m", "y_m", "z_m"), np.column_stack([q, p]))
    out = tmp_path / "fit"
    assert main(["calibrate", str(meas), "--config", str(cfg), "--out", str(out)]) == 0
    rep = json.loads((out / "calibration.json").read_text())
    assert rep["residual_rms_after_m"] < 1.5e-5 < rep["residual_rms_before_m"]
    assert rep["firmware_6_parameter_fit"]["residual_rms_after_m"] > 5e-5
    for n in NAMES:
        par = rep["parameters"][n]
        assert par["status"] == "fitted"
        assert abs(par["value"] - err.to_vector()[NAMES.index(n)]) < 4 * par["standard_error"]
    # calibrated robot loads; the geometry file round-trips the errors
    rob = load_robot(out / "robot_calibrated.toml")
    assert rob.L == pytest.approx(PRINTER.L + np.mean(err.dL), abs=1e-4)
    g = load_geometry(out / "geometry.toml")
    assert np.abs(g.errors.to_vector() - err.to_vector()).max() < 1e-3
    cfg_text = (out / "klipper_printer.cfg").read_text()
    assert "delta_radius:" in cfg_text and cfg_text.count("arm_length:") == 3
    assert "rail tilts" in cfg_text
    assert (out / "residual_map.png").stat().st_size > 10_000
    # refusing to overwrite without --force
    assert main(["calibrate", str(meas), "--config", str(cfg), "--out", str(out)]) == 2
    assert "already holds lindelta results" in capsys.readouterr().err


def test_cli_probe_fit_and_bad_input(tmp_path, capsys):
    cfg = _robot_file(tmp_path, PRINTER)
    pts, _, _ = plan(PRINTER, "probe", 30)
    err = GeometryErrors.random(np.random.default_rng(4))
    zt = simulate_probe(Geometry(PRINTER, err), pts[:, :2], PRINTER.z_max, 1e-5,
                        np.random.default_rng(5))
    meas = tmp_path / "probe.csv"
    write_csv(meas, ("x_m", "y_m", "z_m"), np.column_stack([pts[:, :2], zt]))
    out = tmp_path / "fitp"
    assert main(["calibrate", str(meas), "--config", str(cfg), "--out", str(out)]) == 0
    rep = json.loads((out / "calibration.json").read_text())
    assert rep["mode"] == "probe"
    held = [n for n, v in rep["parameters"].items() if v["status"] == "held at nominal"]
    assert held and all(rep["parameters"][n]["value"] == 0.0 for n in held)
    assert rep["residual_rms_after_m"] < 0.1 * rep["residual_rms_before_m"]
    md = (out / "calibration.md").read_text()
    assert "Not identifiable" in md
    tomllib.loads((out / "robot_calibrated.toml").read_text())
    # 5 probe points: the parameters they can identify with a residual left
    # (at most 4: the three zero offsets), not a refusal (issue 18, item 5)
    few = tmp_path / "few.csv"
    write_csv(few, ("x_m", "y_m", "z_m"), np.column_stack([pts[:5, :2], zt[:5]]))
    assert main(["calibrate", str(few), "--config", str(cfg), "--out",
                 str(tmp_path / "x")]) == 0
    rep = json.loads((tmp_path / "x" / "calibration.json").read_text())
    assert [n for n, v in rep["parameters"].items() if v["status"] == "fitted"] == \
        ["dq0_1", "dq0_2", "dq0_3"]
    # one probe point: too few
    write_csv(few, ("x_m", "y_m", "z_m"), np.column_stack([pts[:1, :2], zt[:1]]))
    capsys.readouterr()
    assert main(["calibrate", str(few), "--config", str(cfg), "--out",
                 str(tmp_path / "x1")]) == 2
    assert "too few measurements" in capsys.readouterr().err
    # probe trigger far from the bed
    far = tmp_path / "far.csv"
    write_csv(far, ("x_m", "y_m", "z_m"), np.column_stack([pts[:, :2], zt - 0.05]))
    assert main(["calibrate", str(far), "--config", str(cfg), "--out",
                 str(tmp_path / "y")]) == 2
    assert "bed" in capsys.readouterr().err
    assert main(["calibrate", "--out", str(tmp_path / "z")]) == 2
    # a subset of the parameters: the others are "not asked" and stay at 0
    sub = tmp_path / "sub"
    assert main(["calibrate", str(meas), "--config", str(cfg), "--out", str(sub),
                 "--params", "dq0,dL_1"]) == 0
    rep = json.loads((sub / "calibration.json").read_text())
    asked = {n for n, v in rep["parameters"].items() if v["status"] != "not asked"}
    assert asked == {"dq0_1", "dq0_2", "dq0_3", "dL_1"}
    assert all(v["value"] == 0.0 for n, v in rep["parameters"].items() if n not in asked)
    assert main(["calibrate", str(meas), "--config", str(cfg), "--out", str(sub),
                 "--params", "tilts", "--force"]) == 2
    assert "unknown parameter selection 'tilts'" in capsys.readouterr().err
