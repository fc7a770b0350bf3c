"""Task-space reference trajectories: each one module, registered by defining it.

See :mod:`lindelta.trajectories.base` for what a trajectory declares.
"""

from .base import (TRAJECTORIES, Trajectory, check_points, check_trajectory, joint_reference,
                   joint_reference_points, make_trajectory)
from .helix import Helix
from .hold import Hold
from .motion_kinds import (PickPlaceTrajectory, PointToPointTrajectory, RecordedTrajectory,
                           WaypointsTrajectory)
from .fourier import FourierExcitation  # identification's exciting trajectory (issue 10)

__all__ = ["Trajectory", "TRAJECTORIES", "Helix", "Hold", "PointToPointTrajectory",
           "WaypointsTrajectory", "RecordedTrajectory", "PickPlaceTrajectory",
           "FourierExcitation", "make_trajectory", "joint_reference",
           "joint_reference_points", "check_trajectory", "check_points"]
