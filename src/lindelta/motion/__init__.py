"""Motion planning for a linear delta: geometric paths, profiles, motion
kinds (point-to-point, lines and waypoints, recorded paths, the
pick-and-place cycle) and time-optimal timing under actuator limits.

See ``docs/planning.md``.
"""

from .kinds import (FIT_MARGIN, VENDOR_CYCLE, PathTrajectory, PickPlaceCycle, PointToPoint,
                    Recorded, Waypoints, fit_pick_place, pick_place_points, up_axis)
from .paths import BlendedPath
from .profiles import JerkLimited, Quintic, Trapezoid, make_profile

__all__ = ["BlendedPath", "Quintic", "Trapezoid", "JerkLimited", "make_profile",
           "PathTrajectory", "PointToPoint", "Waypoints", "Recorded", "PickPlaceCycle",
           "fit_pick_place", "pick_place_points", "up_axis", "VENDOR_CYCLE", "FIT_MARGIN"]
