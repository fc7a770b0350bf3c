"""Klipper-frame measurements (issue 18, item 3): accepted directly with
``--frame klipper`` or a ``# frame: klipper`` line; a mirrored reading never
passes silently."""

import json
import re

import numpy as np
import pytest

from lindelta import kinematics as kin
from lindelta.calibration.data import check_probe, read_measurements, to_klipper_frame, write_csv
from lindelta.calibration.estimate import fit
from lindelta.calibration.firmware import klipper_export
from lindelta.calibration.plan import plan, workspace_grid
from lindelta.calibration.study import simulate_full, simulate_probe
from lindelta.cli import main
from lindelta.errors import ConfigError
from lindelta.geometry import Geometry, GeometryErrors

from robots import PRINTER

ZB = PRINTER.z_max
ERR = GeometryErrors(dq0=(6e-4, -3e-4, 2e-4), da=(4e-4, -5e-4, 1e-4),
                     dtheta=(0.003, -0.004, 0.002))
FULL = ("q1_m", "q2_m", "q3_m", "x_m", "y_m", "z_m")


def _robot_file(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text("[robot]\n" + "\n".join(f"{k} = {json.dumps(v)}"
                                            for k, v in PRINTER.to_dict().items()) + "\n")
    return path


def _probe_points():
    pts, _, _ = plan(PRINTER, "probe", 30)
    zt = simulate_probe(Geometry(PRINTER, ERR), pts[:, :2], ZB, 1e-5, np.random.default_rng(4))
    return np.column_stack([pts[:, :2], zt])


def test_klipper_frame_round_trip():
    p = np.array([[0.01, -0.02, 0.44], [-0.03, 0.0, 0.3]])
    pk = to_klipper_frame(p, ZB)
    np.testing.assert_allclose(pk, [[-0.01, -0.02, 0.01], [0.03, 0.0, 0.15]], atol=1e-15)


@pytest.mark.parametrize("how", ["option", "declaration"])
def test_probe_heights_in_klipper_frame_fit_as_in_lindelta_frame(tmp_path, capsys, how):
    cfg = _robot_file(tmp_path)
    pl = _probe_points()
    ref = tmp_path / "lindelta.csv"
    write_csv(ref, ("x_m", "y_m", "z_m"), pl, "frame: lindelta")
    assert main(["calibrate", str(ref), "--config", str(cfg), "--out", str(tmp_path / "a")]) == 0
    assert "warning" not in capsys.readouterr().err
    kf = tmp_path / "klipper.csv"
    write_csv(kf, ("x_m", "y_m", "z_m"), to_klipper_frame(pl, ZB),
              "frame: klipper" if how == "declaration" else None)
    extra = ["--frame", "klipper"] if how == "option" else []
    assert main(["calibrate", str(kf), "--config", str(cfg), "--out", str(tmp_path / "b"),
                 *extra]) == 0
    assert "warning" not in capsys.readouterr().err
    a = json.loads((tmp_path / "a" / "calibration.json").read_text())
    b = json.loads((tmp_path / "b" / "calibration.json").read_text())
    assert b["frame"] == {"input": "klipper", "declared": True, "outputs": "lindelta"}
    # the same fit (to the CSV's 9 significant digits)
    for n, v in a["parameters"].items():
        assert b["parameters"][n]["value"] == pytest.approx(v["value"], abs=1e-7)

    def numbers(d):
        text = (tmp_path / d / "klipper_printer.cfg").read_text().split("\n[printer]")[1]
        return [float(w) for w in re.findall(r": (-?[0-9.]+)$", text, re.M)]
    assert numbers("b") == pytest.approx(numbers("a"), abs=2e-3)


def test_undeclared_probe_heights_warn_that_a_mirror_cannot_be_told(tmp_path, capsys):
    """Before: Klipper's x fed as lindelta's fitted as well as the right
    reading, and the export made the bed worse than uncalibrated, silently."""
    cfg = _robot_file(tmp_path)
    pl = _probe_points()
    mirrored = pl * [-1.0, 1.0, 1.0]
    f = tmp_path / "m.csv"
    write_csv(f, ("x_m", "y_m", "z_m"), mirrored)
    assert main(["calibrate", str(f), "--config", str(cfg), "--out", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "--frame klipper" in err and "mirror" in err
    rep = json.loads((tmp_path / "o" / "calibration.json").read_text())
    assert rep["frame"]["declared"] is False and rep["warnings"]
    assert "mirror" in (tmp_path / "o" / "calibration.md").read_text()
    # why it matters: the mirrored reading fits as well as the right one, and
    # its fragment leaves the true robot's bed worse than uncalibrated
    right = check_probe(PRINTER, pl, ZB)
    wrong = check_probe(PRINTER, mirrored, ZB)
    fr, fw = fit(PRINTER, "probe", right.q, z_bed=ZB), fit(PRINTER, "probe", wrong.q, z_bed=ZB)
    assert fw.rms_after == pytest.approx(fr.rms_after, rel=0.05)
    true = Geometry(PRINTER, ERR)
    bed = workspace_grid(PRINTER, 9, z_levels=[ZB], fraction=0.85)

    def bed_rms(ik):
        return float(np.sqrt(np.mean((true.forward(ik(bed))[:, 2] - ZB) ** 2)))
    uncal = bed_rms(lambda p: kin.inverse(PRINTER, p))
    b_right = bed_rms(klipper_export(PRINTER, right, fr, ZB)["config"].inverse)
    b_wrong = bed_rms(klipper_export(PRINTER, wrong, fw, ZB)["config"].inverse)
    print(f"residual {fr.rms_after * 1e6:.1f} / {fw.rms_after * 1e6:.1f} um; bed: uncalibrated "
          f"{uncal * 1e6:.0f} um, right reading {b_right * 1e6:.1f} um, mirrored "
          f"{b_wrong * 1e6:.0f} um")
    assert b_right < 0.05 * uncal and b_wrong > uncal


def test_full_mode_klipper_coordinates_without_the_flag_refused_with_the_hint(tmp_path, capsys):
    cfg = _robot_file(tmp_path)
    _, q, _ = plan(PRINTER, "full", 30)
    p = simulate_full(Geometry(PRINTER, ERR), q, 1e-5, np.random.default_rng(2))
    f = tmp_path / "k.csv"
    write_csv(f, FULL, np.column_stack([q, to_klipper_frame(p, ZB)]))
    assert main(["calibrate", str(f), "--config", str(cfg), "--out", str(tmp_path / "o")]) == 2
    assert "--frame klipper" in capsys.readouterr().err
    # x mirrored only (Klipper's x_K = -x, z already lindelta's)
    write_csv(f, FULL, np.column_stack([q, p * [-1.0, 1.0, 1.0]]))
    assert main(["calibrate", str(f), "--config", str(cfg), "--out", str(tmp_path / "o")]) == 2
    assert "mirrored in x" in capsys.readouterr().err
    # and with the flag it is read right
    write_csv(f, FULL, np.column_stack([q, to_klipper_frame(p, ZB)]))
    m = read_measurements(f, PRINTER, frame="klipper", z_bed=ZB)
    np.testing.assert_allclose(m.p, p, atol=1e-9)


def test_a_frame_given_twice_differently_is_refused(tmp_path):
    f = tmp_path / "k.csv"
    write_csv(f, ("x_m", "y_m", "z_m"), [[0.0, 0.0, 0.0]], "frame: klipper")
    with pytest.raises(ConfigError, match="declares '# frame: klipper' but --frame lindelta"):
        read_measurements(f, PRINTER, frame="lindelta")
    write_csv(f, ("x_m", "y_m", "z_m"), [[0.0, 0.0, 0.45]], "frame: printer")
    with pytest.raises(ConfigError, match="must be one of lindelta, klipper"):
        read_measurements(f, PRINTER)
