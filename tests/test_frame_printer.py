"""The printer example is a real printer in lindelta's frame (issue 18, item
11): Z from the base plane towards the platform along the rails, carriages
on the base side (q_i < z), so a hanging effector has Z pointing down and
gravity +Z. It used -Z, which put the carriages below the effector."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from lindelta import kinematics
from lindelta.cycle import load_cycle_config
from lindelta.dynamics import RigidRodModel
from lindelta.motion import up_axis

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def printer():
    return load_cycle_config(ROOT / "examples" / "printer_delta.toml")[0]


def _rest(robot):
    """The effector at the centre of the bed, 50 mm above it."""
    return np.array([0.0, 0.0, robot.z_max - 0.05])


def test_the_carriages_hang_the_effector_below_them(printer):
    """In a printer the carriages are above the effector: against gravity
    from the platform joints."""
    g_hat = np.asarray(printer.gravity) / np.linalg.norm(printer.gravity)
    p = _rest(printer)
    q = kinematics.inverse(printer, p)
    th = np.radians(printer.tower_angles_deg)
    for i in range(3):
        e = np.array([math.cos(th[i]), math.sin(th[i]), 0.0])
        C = (printer.a - printer.c) * e + q[i] * np.array([0.0, 0.0, 1.0])
        D = p + printer.d * e
        assert np.isclose(np.linalg.norm(D - C), printer.L)
        assert (C - D) @ g_hat < -0.05, f"carriage {i + 1} is not above the effector"
    # the bed is the lowest place of the workspace: z_max, along gravity
    assert g_hat @ np.array([0.0, 0.0, printer.z_max - printer.z_min]) > 0
    # and lindelta's "up" (the lift of the cycle, the figures) points to the towers' tops
    np.testing.assert_allclose(up_axis(printer), [0.0, 0.0, -1.0])


def test_at_rest_the_carriages_hold_the_weight_against_gravity(printer):
    """The static force on each carriage points against gravity (the belts
    hold the carriages up), and together they carry the whole weight: moving
    the three carriages together translates the whole robot along the rails,
    so by virtual work sum f_i = -m_total g_z (rails parallel to gravity)."""
    model = RigidRodModel(printer)
    for p in (_rest(printer), np.array([0.04, -0.03, 0.3]), np.array([-0.05, 0.02, 0.4])):
        q = kinematics.inverse(printer, p)
        G = model.gravity(q)
        g_hat = np.asarray(printer.gravity) / np.linalg.norm(printer.gravity)
        assert (G * g_hat[2] < 0).all(), G         # each actuator force is against gravity
        m_total = printer.m_p + printer.m_load + 3 * printer.m_s + 6 * printer.m_l
        assert G.sum() == pytest.approx(-m_total * printer.gravity[2], rel=1e-12)
        # held by G the robot stays at rest; let go it falls with g, all of it
        np.testing.assert_allclose(model.forward(q, np.zeros(3), G), 0.0, atol=1e-9)
        np.testing.assert_allclose(model.forward(q, np.zeros(3), np.zeros(3)),
                                   [printer.gravity[2]] * 3, rtol=1e-9)


def test_the_towers_map_to_klippers_default_angles(printer):
    """Klipper's frame is lindelta's turned 180 deg about Y: Klipper angle =
    180 - theta (docs/conventions.md); Klipper's defaults are 210, 330, 90
    for stepper_a, b, c."""
    klipper = [(180.0 - t) % 360.0 for t in printer.tower_angles_deg]
    assert klipper == [330.0, 210.0, 90.0]     # rails 1, 2, 3 = stepper_b, stepper_a, stepper_c
    R = printer.a - printer.c - printer.d
    assert R == pytest.approx(0.1055)          # Klipper's delta_radius
    # a Kossel-mini-sized printer: 215 mm rods, a print radius of about 85 mm
    assert printer.L == pytest.approx(0.215)
