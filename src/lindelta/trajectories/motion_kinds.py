"""Trajectory plug-ins of the motion kinds of :mod:`lindelta.motion`:
``point_to_point`` (quintic, trapezoidal or jerk-limited), ``waypoints``
(straight lines with blended corners), ``recorded`` (a CSV path, spline
derivatives) and ``pick_place`` (the pick-and-place cycle).

Each one only declares its schema and hands the math to
:mod:`lindelta.motion` (``docs/planning.md``); ``duration_hint`` is the
length of the motion (it holds its last point afterwards). The
pick-and-place cycle needs its ``center`` and the ``up`` direction; with its
size left out (no ``span``, ``height_up``, ``height_down``) it is the
vendors' 25/305/25 mm cycle, and :meth:`PickPlaceTrajectory.for_robot`
(which the experiment loader calls once the robot is known) scales it down to
fit the robot's workspace, with a warning, by the rule of ``lindelta cycle``
(:func:`lindelta.motion.fit_pick_place`). A size that is given is taken as
given: where it does not fit, it is refused naming the key and the limit.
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


#: a trajectory point farther than this many rod lengths from the origin, or
#: a length (blend, span, height) longer than MM_LENGTH_RODS rod lengths, is
#: taken for millimetres (the workspace check's rule for points,
#: docs/workspace.md)
MM_POINT_RODS = 100.0
MM_LENGTH_RODS = 10.0


def _check_mm(robot, values: dict, length: bool = False) -> None:
    """Refuse points (or, ``length``, lengths) that look like millimetres for
    this robot, naming the key; a ParameterError."""
    lim = (MM_LENGTH_RODS if length else MM_POINT_RODS) * robot.L
    for key, v in values.items():
        if v is None:
            continue
        arr = np.abs(np.asarray(v, dtype=float))
        if arr.size and float(arr.max()) > lim:
            what = "a length" if length else "a coordinate"
            raise ParameterError(
                f"{what} of {float(arr.max()):g} m is more than "
                f"{MM_LENGTH_RODS if length else MM_POINT_RODS:g} rod lengths (L = {robot.L:g} m): "
                f"millimetres? lindelta uses SI units (m)", keys=key)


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

    def for_robot(self, robot):
        """Itself, once its points are checked for millimetres."""
        _check_mm(robot, {"start": self.start, "goal": self.goal})
        return self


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

    def for_robot(self, robot):
        """Itself, once its points and blend are checked for millimetres."""
        _check_mm(robot, {"points": self.points})
        _check_mm(robot, {"blend": self.blend}, length=True)
        return self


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
        up=Field(optional(vec3()), None, "-",
                 "the direction 'up' (default: opposite to the robot's gravity vector; +Z "
                 "without gravity)"),
        height_up=Field(optional(real(positive=True)), None, "m",
                        "lift at the pick point (default 0.025; with span and height_down "
                        "omitted, the 25/305/25 mm cycle scaled to fit the robot)"),
        span=Field(optional(real(positive=True)), None, "m",
                   "pick to place, horizontal (default 0.305, scaled to fit as height_up)"),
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

        # without 'up' the cycle lifts against the robot's gravity, which only
        # for_robot knows: until then it is built along +Z for its duration
        # (which does not depend on the direction), and evaluate() refuses
        object.__setattr__(self, "_unbound", self.up is None)
        up = np.asarray([0.0, 0.0, 1.0] if self.up is None else self.up, dtype=float)
        n = float(np.linalg.norm(up))
        if not n > 0:
            raise ParameterError("pick_place.up must be a non-zero vector", keys="up")
        if self.cycles < 1:
            raise ParameterError("pick_place.cycles must be >= 1", keys="cycles")
        # the geometry of lindelta.motion.pick_place_points for a robot whose
        # gravity is -up (only the direction is used)
        dummy = RobotParams(gravity=tuple(-9.81 * up / n))
        hu, sp, hd = self._size()
        pts = pick_place_points(dummy, hu, sp, hd, self.orientation_deg,
                                center=np.asarray(self.center, float))
        path = BlendedPath(pts, self.blend_fraction * min(hu, hd))
        self._set(PickPlaceCycle(path, self.dwell, self.profile, self.duration, self.v_max,
                                 self.a_max, self.j_max, cycles=self.cycles))

    def evaluate(self, t):
        if self._unbound:
            raise ParameterError("pick_place without 'up' lifts against the robot's gravity: "
                                 "make it for the robot first (for_robot(robot); the experiment "
                                 "loader and lindelta.simulate do), or give 'up'", keys="up")
        return super().evaluate(t)

    def _size(self):
        """(height_up, span, height_down), m, with the defaults filled in."""
        from ..motion import VENDOR_CYCLE

        hu = VENDOR_CYCLE[0] if self.height_up is None else self.height_up
        sp = VENDOR_CYCLE[1] if self.span is None else self.span
        return hu, sp, hu if self.height_down is None else self.height_down

    def for_robot(self, robot):
        """This cycle on ``robot``: the vendors' default, where its size is
        left out, scaled down to fit the workspace (a UserWarning says how
        much; :func:`lindelta.motion.fit_pick_place`, the rule of ``lindelta
        cycle``), returned with the scaled size given; else ``self``.

        Raises ParameterError naming ``span``, ``height_up`` or
        ``height_down`` (those given) when a given size does not fit, and
        naming ``center`` when even 1/1000 of the cycle does not fit there.
        """
        from ..errors import WorkspaceError
        from ..motion import fit_pick_place

        from ..motion import up_axis

        given = tuple(k for k in ("height_up", "span", "height_down")
                      if getattr(self, k) is not None)
        _check_mm(robot, {k: getattr(self, k) for k in given}, length=True)
        _check_mm(robot, {"center": self.center})
        up = up_axis(robot) if self.up is None else np.asarray(self.up, dtype=float)
        # the robot's limits with "up" along this cycle's up (gravity takes no
        # part in the workspace check; it only orients the cycle)
        rob = robot.replace(gravity=tuple(-9.81 * up / float(np.linalg.norm(up))))
        hu, sp, hd = self._size()
        try:
            _, info = fit_pick_place(rob, hu, sp, hd, self.orientation_deg,
                                     np.asarray(self.center, float), self.blend_fraction,
                                     scale_to_fit=not given)
        except WorkspaceError as exc:
            if given:
                raise ParameterError(
                    f"{exc}; give a smaller size (span, height_up, height_down), or leave all "
                    f"three out to have the 25/305/25 mm cycle scaled to fit",
                    keys=given) from None
            raise ParameterError(str(exc), keys="center") from None
        if info["scale"] == 1.0 and self.up is not None:
            return self
        vals = {k: v for k, v in self.config().items() if k != "type"}
        vals["up"] = [float(x) + 0.0 for x in up]     # recorded, so that the run reruns as it ran
        if info["scale"] != 1.0:
            vals.update(height_up=info["height_up_m"], span=info["span_m"],
                        height_down=info["height_down_m"])
        return type(self)(**vals)
