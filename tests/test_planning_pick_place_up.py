"""A ``pick_place`` trajectory without ``up`` lifts against the robot's
gravity, as ``lindelta cycle`` does (issue 18, item 12): it lifted along +Z
whatever the gravity, towards the bed on a printer."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import lindelta as ld
from lindelta.config import Experiment
from lindelta.errors import ParameterError
from lindelta.motion import fit_pick_place, up_axis
from lindelta.trajectories import TRAJECTORIES

PickPlace = TRAJECTORIES["pick_place"]


def _lift(traj):
    """The direction of the first move's lift: pick point to the top of the lift."""
    motion = traj.motion
    path = motion.moves[0].path
    return (path.points[1] - path.points[0]) / np.linalg.norm(path.points[1] - path.points[0])


@pytest.mark.parametrize("gravity", [(0.0, -9.81, 0.0), (0.0, 0.0, 9.81), (0.0, 0.0, -9.81)])
def test_pick_place_without_up_lifts_against_gravity(gravity):
    robot = ld.RobotParams.paper().replace(gravity=gravity)
    traj = PickPlace(center=[0.0, 0.0, 0.6], height_up=0.02, span=0.1, v_max=0.5, a_max=5.0)
    made = traj.for_robot(robot)
    np.testing.assert_allclose(_lift(made), -np.asarray(gravity) / 9.81, atol=1e-12)
    assert made.up == pytest.approx(list(up_axis(robot)))
    # the same as lindelta cycle's geometry for this robot
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        path, _ = fit_pick_place(robot, 0.02, 0.1, center=[0.0, 0.0, 0.6])
    np.testing.assert_allclose(made.motion.moves[0].path.points, path.points, atol=1e-12)
    # before it is made for a robot it does not pretend to know where up is
    with pytest.raises(ParameterError, match="against the robot's gravity"):
        traj.evaluate([0.0])
    # a given up is kept
    given = PickPlace(center=[0.0, 0.0, 0.6], up=[0.0, 0.0, 1.0], height_up=0.02, span=0.1,
                      v_max=0.5, a_max=5.0)
    assert given.for_robot(robot) is given
    np.testing.assert_allclose(_lift(given), [0.0, 0.0, 1.0], atol=1e-12)


def test_the_experiment_records_the_up_it_used():
    cfg = {"robot": {"gravity": [0.0, 0.0, 9.81]},
           "controller": {"type": "ctc", "kp": 1500.0, "kv": 200.0},
           "plant": {"type": "rigid-rod"}, "simulation": {"duration": 0.2},
           "trajectory": {"type": "pick_place", "center": [0.0, 0.0, 0.6], "height_up": 0.02,
                          "span": 0.1, "v_max": 0.5, "a_max": 5.0}}
    ex = Experiment.from_dict(cfg)
    assert ex.resolved["trajectory"]["up"] == [0.0, 0.0, -1.0]
    p, _, _ = ex.trajectory.evaluate(np.linspace(0.0, 0.1, 50))
    assert p[-1, 2] < p[0, 2] - 1e-4         # lifting towards -Z: against +Z gravity
    again = Experiment.from_dict(ex.resolved)
    assert again.resolved["trajectory"] == ex.resolved["trajectory"]
