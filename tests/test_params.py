"""RobotParams: Table I, validation that names the field, immutability."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from lindelta import ParameterError, RobotParams


def test_paper_is_table_one():
    r = RobotParams.paper()
    table1 = dict(a=0.280, c=0.030, d=0.05351, L=0.365, m_p=0.180, m_s=0.560, m_l=0.080,
                  m_load=0.0, z_min=0.3411, z_max=0.8521)
    for name, value in table1.items():
        assert getattr(r, name) == value, name
    # docs/conventions.md: wall-mounted robot, gravity along -Y with |g| = 9.81 (Table I)
    assert tuple(r.gravity) == (0.0, -9.81, 0.0)
    assert tuple(r.tower_angles_deg) == (210.0, 330.0, 90.0)
    assert math.isclose(r.R, 0.280 - 0.030 - 0.05351, rel_tol=0, abs_tol=1e-15)


def test_tower_directions_are_unit_and_120_deg_apart(robot):
    e = robot.e
    assert np.allclose(np.linalg.norm(e, axis=1), 1.0, atol=1e-15)
    assert np.allclose(e[:, 2], 0.0)
    # default towers are 120 degrees apart: pairwise dot product -1/2
    for i in range(3):
        for j in range(i + 1, 3):
            assert math.isclose(e[i] @ e[j], -0.5, abs_tol=1e-15)
    assert np.allclose(e.sum(axis=0), 0.0, atol=1e-15)


@pytest.mark.parametrize("change, field", [
    (dict(m_p=-0.1), "m_p"),
    (dict(m_s=0.0), "m_s"),
    (dict(m_l=-1e-3), "m_l"),
    (dict(m_load=-0.5), "m_load"),
    (dict(a=float("nan")), "a"),
    (dict(L=0.15), "L"),                       # shorter than a - c - d = 0.196 m
    (dict(gravity=(0.0, float("inf"), 0.0)), "gravity"),
    (dict(gravity=(0.0, float("nan"), 0.0)), "gravity"),
    (dict(gravity=(0.0, -9.81)), "gravity"),
    (dict(tower_angles_deg=(90.0, 90.0, 210.0)), "tower"),
    (dict(tower_angles_deg=(0.0, 360.0, 120.0)), "tower"),   # same tower modulo 360
    (dict(z_min=0.9), "z_"),                  # z_min above z_max
    (dict(c=0.2, d=0.1), "a - c - d"),        # carriage + platform beyond the rail radius
])
def test_validation_names_the_field(change, field):
    with pytest.raises(ParameterError, match=field.replace("(", r"\(")) as info:
        RobotParams.paper().replace(**change)
    assert field in str(info.value)


def test_valid_variants_are_accepted():
    # a ceiling-mounted robot and a payload are legal
    r = RobotParams.paper().replace(gravity=(0.0, 0.0, 9.81), m_load=0.5)
    assert r.gravity == (0.0, 0.0, 9.81) and r.m_load == 0.5


def test_unknown_field_is_refused():
    with pytest.raises(ParameterError, match="mass_platform"):
        RobotParams.paper().replace(mass_platform=1.0)


def test_frozen(robot):
    with pytest.raises(dataclasses.FrozenInstanceError):
        robot.L = 0.5
    with pytest.raises(ValueError):
        robot.packed[0] = 1.0   # the kernels' vector is read-only too
    assert robot == RobotParams.paper()


def test_absurd_magnitudes_are_refused_before_they_overflow():
    from lindelta import ParameterError, RobotParams

    with pytest.raises(ParameterError, match="gravity"):
        RobotParams(gravity=(0.0, 0.0, 1e308))
    with pytest.raises(ParameterError, match="m_load"):
        RobotParams(m_load=1e300)
    RobotParams(gravity=(0.0, 0.0, 9.81 * 50))  # 50 g is allowed


@pytest.mark.parametrize("field, value", [("q_max", 400.0), ("q_min", (-0.1, -250.0, -0.1)),
                                          ("z_max", 450.0)])
def test_stops_and_heights_in_millimetres_are_named(field, value):
    with pytest.raises(ParameterError, match=rf"RobotParams\.{field} = .* looks like a robot "
                                             rf"given in millimetres") as exc:
        RobotParams(**{field: value})
    assert exc.value.keys == (field,)
    RobotParams(q_min=-0.2, q_max=1.5, z_max=1.2)  # a tall robot in metres is fine
