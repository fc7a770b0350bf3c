"""Hostile inputs for ``lindelta calibrate`` (issue 18): each refused with
one line and exit 2, or accepted unambiguously; strict JSON everywhere."""

import json
import math

import numpy as np
import pytest

from lindelta import kinematics as kin
from lindelta.calibration.data import read_measurements, write_csv
from lindelta.calibration.estimate import FitError, fit
from lindelta.calibration.plan import plan
from lindelta.calibration.study import simulate_full, simulate_probe
from lindelta.cli import main
from lindelta.errors import ConfigError
from lindelta.geometry import Geometry, GeometryErrors

from robots import PRINTER

FULL = ("q1_m", "q2_m", "q3_m", "x_m", "y_m", "z_m")
ERR = GeometryErrors.random(np.random.default_rng(7))


def _robot_file(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text("[robot]\n" + "\n".join(f"{k} = {json.dumps(v)}"
                                            for k, v in PRINTER.to_dict().items()) + "\n")
    return path


def _strict(path):
    """Parse JSON refusing NaN and Infinity (RFC 8259)."""
    def bad(tok):
        raise AssertionError(f"{path.name} holds a bare {tok}")
    return json.loads(path.read_text(), parse_constant=bad)


def _calibrate(tmp_path, rows, name="m.csv", extra=()):
    meas = tmp_path / name
    write_csv(meas, FULL, rows)
    return main(["calibrate", str(meas), "--config", str(_robot_file(tmp_path)), "--out",
                 str(tmp_path / "out"), *extra])


def test_one_pose_measured_40_times_is_refused(tmp_path, capsys):
    """Before: exit 0, three offsets 'fitted' with standard errors of 1e-12 m
    while 1.2 mm off. One pose gives 3 distinct numbers, however often
    measured: no parameter set can be judged by them."""
    p = np.tile([[0.02, 0.01, 0.35]], (40, 1))
    q = kin.inverse(PRINTER, p)
    pm = Geometry(PRINTER, ERR).forward(q)
    assert _calibrate(tmp_path, np.column_stack([q, pm])) == 2
    err = capsys.readouterr().err
    assert "1 distinct pose" in err and "at most 2 parameters" in err
    assert not (tmp_path / "out").exists()
    # nor when asked for the offsets alone
    with pytest.raises(FitError, match="1 distinct pose.*at most 2 parameters"):
        fit(PRINTER, "full", q, pm, names=("dq0_1", "dq0_2", "dq0_3"))


def test_poses_on_one_vertical_line_are_refused_naming_what_is_undetermined(tmp_path, capsys):
    """Before: exit 0 and a bare Infinity in calibration.json."""
    p = np.column_stack([np.zeros(40), np.zeros(40), np.linspace(0.26, 0.44, 40)])
    q = kin.inverse(PRINTER, p)
    pm = simulate_full(Geometry(PRINTER, ERR), q, 1e-5, np.random.default_rng(1))
    assert _calibrate(tmp_path, np.column_stack([q, pm])) == 2
    err = capsys.readouterr().err
    assert "do not determine" in err and "dtheta" in err and "--params" in err
    assert "Traceback" not in err and not (tmp_path / "out").exists()


def test_full_rows_with_unknown_slider_headers_are_refused(tmp_path, capsys):
    """Before: a header q1,q2,q3 was read as probe mode and fitted."""
    cfg = _robot_file(tmp_path)
    _, q, _ = plan(PRINTER, "full", 30)
    pm = Geometry(PRINTER, ERR).forward(q)
    meas = tmp_path / "m.csv"
    write_csv(meas, ("q1", "q2", "q3", "x_m", "y_m", "z_m"), np.column_stack([q, pm]))
    assert main(["calibrate", str(meas), "--config", str(cfg), "--out",
                 str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "'q1'" in err and "q1_m,q2_m,q3_m,x_m,y_m,z_m" in err and "x_m,y_m,z_m" in err
    with pytest.raises(ConfigError, match="'x'"):
        write_csv(meas, ("x", "y_m", "z_m"), [[0.0, 0.0, 0.45]])
        read_measurements(meas, PRINTER)


def test_a_utf8_bom_before_the_header_is_accepted(tmp_path):
    """Before: the BOM made 'q1_m' unknown and the file was read as probe mode."""
    _, q, _ = plan(PRINTER, "full", 30)
    pm = Geometry(PRINTER, ERR).forward(q)
    meas = tmp_path / "m.csv"
    write_csv(meas, FULL, np.column_stack([q, pm]))
    meas.write_bytes(b"\xef\xbb\xbf" + meas.read_bytes())
    m = read_measurements(meas, PRINTER)
    assert m.mode == "full" and m.n == 30
    np.testing.assert_allclose(m.p, pm, atol=1e-9)
    # probe files too
    write_csv(meas, ("x_m", "y_m", "z_m"), [[0.0, 0.0, 0.45], [0.01, 0.0, 0.45]])
    meas.write_bytes(b"\xef\xbb\xbf" + meas.read_bytes())
    assert read_measurements(meas, PRINTER).mode == "probe"


@pytest.mark.parametrize("n", ["0", "-3", "100000000"])
def test_plan_poses_bounds_checked_before_the_work(tmp_path, capsys, n):
    """Before: --poses 0 planned the default 40."""
    out = tmp_path / "plan"
    assert main(["calibrate", "--plan", str(_robot_file(tmp_path)), "--out", str(out),
                 "--poses", n]) == 2
    err = capsys.readouterr().err
    assert f"--poses {n}" in err
    assert ("at least 1" in err) if int(n) < 1 else ("candidate poses" in err and "at most" in err)
    assert not out.exists()


def test_outputs_are_strict_json(tmp_path):
    """calibration.json and plan.json never hold a bare NaN or Infinity: the
    probe plan's condition number of all 18 (one direction exactly
    invisible) was written as Infinity."""
    cfg = _robot_file(tmp_path)
    assert main(["calibrate", "--plan", str(cfg), "--out", str(tmp_path / "plan")]) == 0
    doc = _strict(tmp_path / "plan" / "plan.json")
    assert doc["modes"]["probe"]["condition_number_all"] is None
    pts, _, _ = plan(PRINTER, "probe", 30)
    zt = simulate_probe(Geometry(PRINTER, ERR), pts[:, :2], PRINTER.z_max, 1e-5,
                        np.random.default_rng(5))
    meas = tmp_path / "probe.csv"
    write_csv(meas, ("x_m", "y_m", "z_m"), np.column_stack([pts[:, :2], zt]),
              "frame: lindelta")
    assert main(["calibrate", str(meas), "--config", str(cfg), "--out",
                 str(tmp_path / "fit")]) == 0
    rep = _strict(tmp_path / "fit" / "calibration.json")
    assert rep["identifiability"]["condition_number_all"] is None
    assert math.isfinite(rep["identifiability"]["condition_number"])


def test_measurement_file_size_bounded_before_reading(tmp_path, capsys):
    big = tmp_path / "big.csv"
    with open(big, "w") as fh:
        fh.write("x_m,y_m,z_m\n")
        fh.write("0.0,0.0,0.45\n" * 25_000)
    assert main(["calibrate", str(big), "--config", str(_robot_file(tmp_path)), "--out",
                 str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "25000 measurement rows" in err and "at most 20000" in err and " s at that" in err


def test_options_that_do_not_apply_are_refused(tmp_path, capsys):
    """A result that is not what was asked is never reported as complete:
    --frame on a plan and --poses on a fit were ignored silently."""
    cfg = _robot_file(tmp_path)
    assert main(["calibrate", "--plan", str(cfg), "--out", str(tmp_path / "p"),
                 "--frame", "klipper"]) == 2
    assert "--frame is for a fit" in capsys.readouterr().err
    meas = tmp_path / "m.csv"
    write_csv(meas, ("x_m", "y_m", "z_m"), [[0.0, 0.0, 0.45], [0.01, 0.0, 0.45]])
    assert main(["calibrate", str(meas), "--config", str(cfg), "--out", str(tmp_path / "o"),
                 "--poses", "10"]) == 2
    assert "--poses is for --plan" in capsys.readouterr().err
    assert not (tmp_path / "p").exists() and not (tmp_path / "o").exists()


def test_a_fit_that_does_not_explain_the_data_says_so(tmp_path, capsys):
    """One zero offset asked of one pose measured 40 times: it fits (what was
    asked) but leaves 1.3 mm, 129 times the noise: the user is told."""
    p = np.tile([[0.02, 0.01, 0.35]], (40, 1))
    q = kin.inverse(PRINTER, p)
    pm = Geometry(PRINTER, ERR).forward(q)
    assert _calibrate(tmp_path, np.column_stack([q, pm]), extra=("--params", "dq0_1")) == 0
    err = capsys.readouterr().err
    assert "times the assumed noise" in err
    rep = json.loads((tmp_path / "out" / "calibration.json").read_text())
    assert any("times the assumed noise" in w for w in rep["warnings"])
