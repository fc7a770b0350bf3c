"""Task-space reference trajectories: each one module, registered by defining it.

See :mod:`lindelta.trajectories.base` for what a trajectory declares. The
built-in trajectories are declared here by name (:data:`BUILTIN`) and each
module is imported when its name, or its class, is first used.
"""

from .. import plugins as _plugins
from .._lazy import lazy_exports as _lazy_exports

#: the built-in trajectories: config name -> the module that defines it
BUILTIN = {"helix": "helix", "hold": "hold", "point_to_point": "motion_kinds",
           "waypoints": "motion_kinds", "recorded": "motion_kinds",
           "pick_place": "motion_kinds", "fourier": "fourier"}
#: name -> class, the built-ins declared (the same registry as base.TRAJECTORIES)
TRAJECTORIES = _plugins.registry("trajectory")
for _name, _mod in BUILTIN.items():
    TRAJECTORIES.declare(_name, f"{__name__}.{_mod}")

#: public name -> the module that defines it (imported on first access)
_LAZY = {"Trajectory": "base", "make_trajectory": "base",
         "joint_reference": "base", "joint_reference_points": "base",
         "check_trajectory": "base", "check_points": "base", "Helix": "helix", "Hold": "hold",
         "PointToPointTrajectory": "motion_kinds", "WaypointsTrajectory": "motion_kinds",
         "RecordedTrajectory": "motion_kinds", "PickPlaceTrajectory": "motion_kinds",
         "FourierExcitation": "fourier"}

__all__ = ["Trajectory", "TRAJECTORIES", "Helix", "Hold", "PointToPointTrajectory",
           "WaypointsTrajectory", "RecordedTrajectory", "PickPlaceTrajectory",
           "FourierExcitation", "make_trajectory", "joint_reference",
           "joint_reference_points", "check_trajectory", "check_points", "BUILTIN"]


__getattr__, __dir__ = _lazy_exports(__name__, _LAZY, globals())
