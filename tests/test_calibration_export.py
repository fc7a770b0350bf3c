"""The Klipper fragment of ``lindelta calibrate`` checked through an
independent implementation of Klipper's delta kinematics (issue 18, items 1
and 2).

``KlipperKin`` below is written from Klipper's documentation (docs/
Kinematics.md, Config_Reference "delta") and the arithmetic of its delta
kinematics: tower i at ``(r cos(angle_i), r sin(angle_i))``; a carriage at
height ``h_i = z + sqrt(arm_i^2 - |tower_i - xy|^2)`` for a nozzle at
(x, y, z); at the endstop ``h_i = position_endstop_i + sqrt(arm_i^2 - r^2)``;
a stepper's position is its distance below the endstop. Its forward
kinematics is solved here by eliminating x and y linearly and taking the
lower root of a quadratic in z (not lindelta's trilateration). The frame and
tower mapping of docs/calibration.md: ``x_K = -x, y_K = y, z_K = z_bed - z``;
stepper_a = lindelta tower 2, stepper_b = tower 1, stepper_c = tower 3;
lindelta's commanded slider q_i is ``q_home`` plus the distance below the
endstop.
"""

import json
import math
import re

import numpy as np
import pytest

from lindelta.calibration.data import write_csv
from lindelta.calibration.plan import plan, workspace_grid
from lindelta.calibration.study import simulate_full, simulate_probe
from lindelta.cli import main
from lindelta.geometry import Geometry, GeometryErrors

from robots import PRINTER

STEPPERS = ("stepper_a", "stepper_b", "stepper_c")
TOWER = {"stepper_a": 1, "stepper_b": 0, "stepper_c": 2}      # lindelta tower index


class KlipperKin:
    """Klipper's delta kinematics, SI units (m, rad), steppers a, b, c."""

    def __init__(self, radius, angles, arms, endstops):
        self.r = radius
        self.ang = np.asarray(angles, dtype=float)
        self.arm = np.asarray(arms, dtype=float)
        self.end = np.asarray(endstops, dtype=float)
        self.t = radius * np.stack([np.cos(self.ang), np.sin(self.ang)], 1)
        self.h_end = self.end + np.sqrt(self.arm ** 2 - radius ** 2)

    @classmethod
    def from_cfg(cls, text):
        r = float(re.search(r"^delta_radius:\s*(\S+)", text, re.M).group(1)) * 1e-3
        vals = {}
        for sec in STEPPERS:
            block = text.split(f"[{sec}]")[1].split("[")[0]
            get = lambda k: float(re.search(rf"^{k}:\s*(\S+)", block, re.M).group(1))  # noqa
            vals[sec] = (math.radians(get("angle")), get("arm_length") * 1e-3,
                         get("position_endstop") * 1e-3)
        return cls(r, [vals[s][0] for s in STEPPERS], [vals[s][1] for s in STEPPERS],
                   [vals[s][2] for s in STEPPERS])

    @classmethod
    def nominal(cls, robot, z_bed, q_home=0.0):
        th = np.radians(robot.tower_angles_deg)
        ang = [math.pi - th[TOWER[s]] for s in STEPPERS]
        end = z_bed - q_home - math.sqrt(robot.L ** 2 - robot.R ** 2)
        return cls(robot.R, ang, [robot.L] * 3, [end] * 3)

    def stepper_distance(self, pk):
        """Distance of each carriage below its endstop (N, 3) for nozzle points pk."""
        pk = np.atleast_2d(pk)
        d2 = ((self.t[None] - pk[:, None, :2]) ** 2).sum(2)
        h = pk[:, 2:3] + np.sqrt(self.arm[None] ** 2 - d2)
        return self.h_end[None] - h

    def nozzle(self, dist):
        """Nozzle points (N, 3) of stepper distances below the endstops (N, 3)."""
        out = []
        for d in np.atleast_2d(dist):
            h = self.h_end - d
            # |p - (t_i, h_i)|^2 = arm_i^2; rows 2, 3 minus row 1 are linear:
            # A (x, y) = b0 + b1 z
            A = 2 * (self.t[1:] - self.t[0])
            c = (self.t ** 2).sum(1) + h ** 2 - self.arm ** 2
            b0 = c[1:] - c[0]
            b1 = -2 * (h[1:] - h[0])
            u, v = np.linalg.solve(A, b0), np.linalg.solve(A, b1)
            # (u + v z - t_0)^2 + (z - h_0)^2 = arm_0^2
            w = u - self.t[0]
            qa = v @ v + 1.0
            qb = 2 * (w @ v) - 2 * h[0]
            qc = w @ w + h[0] ** 2 - self.arm[0] ** 2
            z = (-qb - math.sqrt(qb * qb - 4 * qa * qc)) / (2 * qa)  # below the carriages
            out.append([*(u + v * z), z])
        return np.array(out)


def to_k(p, zb):
    p = np.atleast_2d(p)
    return np.column_stack([-p[:, 0], p[:, 1], zb - p[:, 2]])


def test_independent_klipper_model_of_the_nominal_robot():
    """The independent model: nominal Klipper config of lindelta's robot puts
    lindelta's own inverse kinematics back (frame and tower mapping right)."""
    from lindelta import kinematics as kin

    zb = PRINTER.z_max
    k = KlipperKin.nominal(PRINTER, zb)
    p = workspace_grid(PRINTER, 5, 3)
    d = k.stepper_distance(to_k(p, zb))
    q = kin.inverse(PRINTER, p)
    for s, j in zip(STEPPERS, range(3)):
        np.testing.assert_allclose(d[:, j], q[:, TOWER[s]], atol=1e-12)
    np.testing.assert_allclose(k.nozzle(d), to_k(p, zb), atol=1e-12)


def _robot_file(tmp_path, robot):
    path = tmp_path / "robot.toml"
    path.write_text("[robot]\n" + "\n".join(f"{k} = {json.dumps(v)}"
                                            for k, v in robot.to_dict().items()) + "\n")
    return path


def _bed_through(kcal, knom, p_probe, zb):
    """Bed z (m) that config kcal sees at the probe triggers the nominal
    config knom commanded at lindelta points p_probe."""
    d = knom.stepper_distance(to_k(p_probe, zb))
    return kcal.nozzle(d)[:, 2]


@pytest.mark.parametrize("errors", [
    pytest.param(dict(dq0=(6e-4, -3e-4, 2e-4), da=(4e-4, -5e-4, 1e-4),
                      dtheta=(0.003, -0.004, 0.002)), id="klipper-expressible"),
    pytest.param(None, id="random-18"),
])
def test_probe_export_keeps_the_bed_the_fit_reached(tmp_path, errors):
    """Item 1: the probe-mode fragment, evaluated through the independent
    Klipper model on the probed points, leaves the bed its comment states;
    where Klipper's model can express the errors, that is the bed the fit
    reached (before: the 10 values fitted over a 3-D grid the probe data do
    not determine left tens of um more)."""
    zb = PRINTER.z_max
    cfg = _robot_file(tmp_path, PRINTER)
    err = (GeometryErrors(**errors) if errors else
           GeometryErrors.random(np.random.default_rng(3)))
    pts, _, _ = plan(PRINTER, "probe", 30)
    zt = simulate_probe(Geometry(PRINTER, err), pts[:, :2], zb, 1e-5,
                        np.random.default_rng(4))
    meas = tmp_path / "probe.csv"
    write_csv(meas, ("x_m", "y_m", "z_m"), np.column_stack([pts[:, :2], zt]),
              "frame: lindelta")
    out = tmp_path / "cal"
    assert main(["calibrate", str(meas), "--config", str(cfg), "--out", str(out)]) == 0
    text = (out / "klipper_printer.cfg").read_text()
    rep = json.loads((out / "calibration.json").read_text())
    bed = _bed_through(KlipperKin.from_cfg(text), KlipperKin.nominal(PRINTER, zb),
                       np.column_stack([pts[:, :2], zt]), zb)
    rms = math.sqrt(np.mean(bed ** 2))
    stated = float(re.search(r"bed through these values: ([0-9.]+) um RMS", text).group(1))
    # the cfg rounds to 0.1 um (mm with 4 decimals): the comment is the truth
    assert abs(rms * 1e6 - stated) < 0.3
    fit_bed = rep["residual_rms_after_m"]
    if errors:
        assert rms < 1.3 * fit_bed and rms < 15e-6
    else:
        # rail tilts are not expressible; the fragment is still Klipper's own
        # fit of the bed, never worse than its 6-parameter calibration
        assert rms <= rep["firmware_6_parameter_fit"]["residual_rms_after_m"] + 2e-7


def test_probe_comment_names_what_the_export_leaves_not_a_cause(tmp_path):
    """The reviewer's case (unequal rods only, +0.4/-0.3/0 mm, on the
    printer, checked with Klipper's own code): lindelta's fit held the rod
    lengths and bent the bed with radial rail tilts instead, so the fragment
    left 2.5 times its bed. The comment said the difference was "what
    Klipper's model cannot express, e.g. rail tilts", on a robot with
    vertical rails whose error Klipper can carry. It now names what the fit
    freed that the values leave nominal, and says probe heights cannot tell
    tilts from unequal rods."""
    zb = PRINTER.z_max
    cfg = _robot_file(tmp_path, PRINTER)
    err = GeometryErrors(dq0=(0.4e-3, -0.3e-3, 0.15e-3), da=(0.3e-3, -0.2e-3, 0.5e-3),
                         dtheta=tuple(np.radians([0.2, -0.15, 0.1])), dL=(0.4e-3, -0.3e-3, 0.0))
    pts, _, _ = plan(PRINTER, "probe", 30)
    zt = simulate_probe(Geometry(PRINTER, err), pts[:, :2], zb, 1e-5,
                        np.random.default_rng(4))
    meas = tmp_path / "probe.csv"
    write_csv(meas, ("x_m", "y_m", "z_m"), np.column_stack([pts[:, :2], zt]),
              "frame: lindelta")
    out = tmp_path / "cal"
    assert main(["calibrate", str(meas), "--config", str(cfg), "--out", str(out)]) == 0
    text = (out / "klipper_printer.cfg").read_text()
    rep = json.loads((out / "calibration.json").read_text())
    assert "e.g. rail tilts" not in text
    kinds = {n.rsplit("_", 1)[0] for n in rep["identifiability"]["free"]}
    left = kinds - {"dq0", "da", "dtheta"} - ({"dL"} if "arm_length" in text else set())
    if left:   # what the fit freed beyond Klipper's set is named, and the ambiguity
        line = " ".join(text.splitlines())
        assert all(k in line for k in left)
        assert "rail tilts and unequal rods look" in line


def _circumcentre(pts):
    (ax, ay), (bx, by), (cx, cy) = pts
    d = 2 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
    ux = ((ax * ax + ay * ay) * (by - cy) + (bx * bx + by * by) * (cy - ay)
          + (cx * cx + cy * cy) * (ay - by)) / d
    uy = ((ax * ax + ay * ay) * (cx - bx) + (bx * bx + by * by) * (ax - cx)
          + (cx * cx + cy * cy) * (bx - ax)) / d
    return np.array([ux, uy])


def test_full_export_leaves_the_offset_not_the_shape(tmp_path):
    """Item 2: in full mode the fragment reproduces the robot's shape and rod
    lengths and reports the XY offset of the tower circle it cannot express
    (before: the offset was forced to zero and the 10 values distorted the
    print to make up for it: arm lengths 1-1.7 mm off, shape 60-125 um)."""
    zb = PRINTER.z_max
    cfg = _robot_file(tmp_path, PRINTER)
    err = GeometryErrors(dtheta=(0.004, -0.006, 0.002), da=(6e-4, -4e-4, 7e-4),
                         dq0=(-9e-4, 6e-4, 5e-4), dL=(1e-4, 9e-4, -6e-4))
    true = Geometry(PRINTER, err)
    _, q, _ = plan(PRINTER, "full", 40)
    p = simulate_full(true, q, 1e-5, np.random.default_rng(1))
    meas = tmp_path / "full.csv"
    write_csv(meas, ("q1_m", "q2_m", "q3_m", "x_m", "y_m", "z_m"), np.column_stack([q, p]))
    out = tmp_path / "cal"
    assert main(["calibrate", str(meas), "--config", str(cfg), "--out", str(out)]) == 0
    text = (out / "klipper_printer.cfg").read_text()
    rep = json.loads((out / "calibration.json").read_text())
    k = KlipperKin.from_cfg(text)
    # arm lengths within 50 um of the true rods (the fit's standard errors: ~15 um)
    true_arms = [PRINTER.L + err.dL[TOWER[s]] for s in STEPPERS]
    assert np.abs(k.arm - true_arms).max() < 5e-5
    # the offset: the true robot's tower circle is centred at the circumcentre
    # of its sphere-centre lines (lindelta frame)
    th = np.radians(PRINTER.tower_angles_deg)
    b = [(PRINTER.a + err.da[i]) * np.array([math.cos(th[i] + err.dtheta[i]),
                                              math.sin(th[i] + err.dtheta[i])])
         - (PRINTER.c + PRINTER.d) * np.array([math.cos(th[i]), math.sin(th[i])])
         for i in range(3)]
    off_true = _circumcentre(b)
    off = np.array(rep["klipper_export"]["tower_circle_offset_m"])
    assert np.linalg.norm(off_true) > 3e-4            # the case has an offset to report
    assert np.linalg.norm(off - off_true) < 3e-5
    assert f"x_K {-off[0] * 1e3:+.3f} mm" in text
    # print with the fragment on the true robot: the shape is right to the
    # noise once the reported offset is taken off
    held = workspace_grid(PRINTER, 7, 4, fraction=0.85)
    d = k.stepper_distance(to_k(held, zb))
    qk = np.empty_like(d)
    for j, s in enumerate(STEPPERS):
        qk[:, TOWER[s]] = d[:, j]
    reached = true.forward(qk)
    shape = np.linalg.norm(reached - held - [off[0], off[1], 0.0], axis=1)
    assert math.sqrt(np.mean(shape ** 2)) < 1e-5
    assert rep["klipper_export"]["shape_error_rms_m"] < 1e-5
    bed = workspace_grid(PRINTER, 9, z_levels=[zb], fraction=0.85)
    dz = k.stepper_distance(to_k(bed, zb))
    qz = np.empty_like(dz)
    for j, s in enumerate(STEPPERS):
        qz[:, TOWER[s]] = dz[:, j]
    assert math.sqrt(np.mean((true.forward(qz)[:, 2] - zb) ** 2)) < 1e-5
