"""Trajectory plug-ins of the motion kinds of :mod:`lindelta.motion`:
``point_to_point`` (quintic, trapezoidal or jerk-limited), ``waypoints``
(straight lines with blended corners), ``recorded`` (a CSV path, spline
derivatives) and ``pick_place`` (the pick-and-place cycle).

Each one only declares its schema and hands the math to
:mod:`lindelta.motion` (``docs/planning.md``); ``duration_hint`` is the
length of the motion (it holds its last point afterwards). In an experiment
file the pick-and-place cycle is taken as given: it needs its ``center`` and
the ``up`` direction, and the workspace check before the run refuses it,
naming the limit, where it does not fit; ``lindelta cycle`` and
:func:`lindelta.motion.fit_pick_place` scale it down to fit, with a warning.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError, ParameterError
from ..schema import REQUIRED, Field, Schema, choice, integer, optional, points, real, text, vec3
from .base import Trajectory, as_times

_PROFILES = ("quintic", "trapezoid", "jerk")


def _profile_fields(default="quintic"):
    return dict(
        profile=Field(choice(*_PROFILES), default, "",
                      "speed profile along the path: quintic polynomial, trapezoidal speed, or "
                      "jerk-limited (ruckig)"),
        duration=Field(optional(real(positive=True)), None, "s",
                       "time of the motion (quintic; else from the limits)"),
        v_max=Field(optional(real(positive=True)), None, "m/s", "speed limit along the path"),
        a_max=Field(optional(real(positive=True)), None, "m/s^2",
                    "acceleration limit along the path"),
        j_max=Field(optional(real(positive=True)), None, "m/s^3", "jerk limit (profile 'jerk')"),
    )


class _Delegating(Trajectory):
    """A plug-in whose motion is a lindelta.motion object built in validate()."""

    def _set(self, impl):
        object.__setattr__(self, "_impl", impl)
        object.__setattr__(self, "duration_hint", float(impl.duration))

    def evaluate(self, t):
        t = as_times(t)
        return self._impl.evaluate(t)

    @property
    def motion(self):
        """The underlying :mod:`lindelta.motion` object."""
        return self._impl


class PointToPointTrajectory(_Delegating):
    """Straight line from ``start`` to ``goal`` with a rest-to-rest profile."""

    name = "point_to_point"
    summary = "straight line, rest to rest, quintic / trapezoidal / jerk-limited"
    schema = Schema(
        start=Field(vec3(), REQUIRED, "m", "start point"),
        goal=Field(vec3(), REQUIRED, "m", "goal point"),
        **_profile_fields("quintic"),
        t_start=Field(real(nonneg=True), 0.0, "s", "time at the start before moving"),
    )

    def validate(self):
        from ..motion import PointToPoint

        self._set(PointToPoint(self.start, self.goal, self.profile, self.duration, self.v_max,
                               self.a_max, self.j_max, self.t_start))


class WaypointsTrajectory(_Delegating):
    """Straight lines through ``points`` with corners blended over ``blend``."""

    name = "waypoints"
    summary = "straight lines through waypoints, corners blended (C2)"
    schema = Schema(
        points=Field(points(min_rows=2), REQUIRED, "m", "waypoints [[x, y, z], ...]"),
        blend=Field(real(nonneg=True), 0.0, "m",
                    "corner blend: leaves each line this far before the corner (0: stop)"),
        **_profile_fields("trapezoid"),
        t_start=Field(real(nonneg=True), 0.0, "s", "time at the first point before moving"),
    )

    def validate(self):
        from ..motion import Waypoints

        self._set(Waypoints(self.points, self.blend, self.profile, self.duration, self.v_max,
                            self.a_max, self.j_max, self.t_start))


class RecordedTrajectory(_Delegating):
    """A recorded path from a CSV file (t, x, y, z) or an array of rows."""

    name = "recorded"
    summary = "a recorded path (CSV t,x,y,z), derivatives from a quintic smoothing spline"
    schema = Schema(
        file=Field(optional(text()), None, "",
                   "CSV file with header t,x,y,z (s, m), relative to the working directory"),
        samples=Field(optional(points(min_rows=6, cols=4)), None, "s, m",
                      "the samples [[t, x, y, z], ...] instead of a file"),
        smoothing_m=Field(real(nonneg=True), 0.0, "m",
                          "RMS deviation the spline may take from the samples (their noise); "
                          "0 interpolates"),
    )

    def validate(self):
        from ..motion import Recorded

        if (self.file is None) == (self.samples is None):
            raise ParameterError("recorded: give exactly one of file and samples",
                                 keys=("file", "samples"))
        try:
            self._set(Recorded(self.file if self.file is not None else np.asarray(self.samples),
                               self.smoothing_m))
        except ConfigError as exc:
            raise ParameterError(str(exc), keys="file") from None


class PickPlaceTrajectory(_Delegating):
    """The pick-and-place cycle: up, across, down, dwell, and back."""

    name = "pick_place"
    summary = "the pick-and-place cycle (default 25/305/25 mm), profile-timed"
    schema = Schema(
        center=Field(vec3(), REQUIRED, "m", "centre of the cycle (between pick and place, "
                                            "half the height up)"),
        up=Field(vec3(), [0.0, 0.0, 1.0], "-", "the direction 'up' (against gravity)"),
        height_up=Field(real(positive=True), 0.025, "m", "lift at the pick point"),
        span=Field(real(positive=True), 0.305, "m", "pick to place, horizontal"),
        height_down=Field(optional(real(positive=True)), None, "m",
                          "descent at the place point (default: height_up)"),
        orientation_deg=Field(real(), 0.0, "deg", "span direction about 'up'"),
        dwell=Field(real(nonneg=True), 0.0, "s", "pause at each end"),
        blend_fraction=Field(real(positive=True, hi=1.0), 0.9, "",
                             "corner blend as a fraction of the smaller height"),
        cycles=Field(integer(), 1, "", "number of cycles"),
        **{k: v for k, v in _profile_fields("trapezoid").items()},
    )

    def validate(self):
        from ..motion import BlendedPath, PickPlaceCycle
        from ..motion.kinds import pick_place_points
        from ..params import RobotParams

        up = np.asarray(self.up, dtype=float)
        n = float(np.linalg.norm(up))
        if not n > 0:
            raise ParameterError("pick_place.up must be a non-zero vector", keys="up")
        if self.cycles < 1:
            raise ParameterError("pick_place.cycles must be >= 1", keys="cycles")
        # the geometry of lindelta.motion.pick_place_points for a robot whose
        # gravity is -up (only the direction is used)
        dummy = RobotParams(gravity=tuple(-9.81 * up / n))
        pts = pick_place_points(dummy, self.height_up, self.span, self.height_down,
                                self.orientation_deg, center=np.asarray(self.center, float))
        hmin = min(self.height_up, self.height_down or self.height_up)
        path = BlendedPath(pts, self.blend_fraction * hmin)
        self._set(PickPlaceCycle(path, self.dwell, self.profile, self.duration, self.v_max,
                                 self.a_max, self.j_max, cycles=self.cycles))
