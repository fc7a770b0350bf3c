"""Motion kinds: point-to-point, lines and waypoints, recorded paths, the
pick-and-place cycle.

Each kind is a trajectory: ``evaluate(t) -> (p, pd, pdd)`` for times t (N,),
each (N, 3) in m, m/s, m/s^2 (like :class:`lindelta.Helix`), and a
``duration`` (s) after which it holds its last point. The math is in
``docs/planning.md``.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from .._util import real_number
from ..errors import ConfigError, ParameterError, WorkspaceError
from ..params import RobotParams
from .paths import BlendedPath
from .profiles import make_profile

__all__ = ["PathTrajectory", "PointToPoint", "Waypoints", "Recorded", "PickPlaceCycle",
           "pick_place_points", "fit_pick_place", "up_axis", "VENDOR_CYCLE", "FIT_MARGIN"]

#: The vendors' pick-and-place test cycle: 25 mm up, 305 mm across, 25 mm down, m.
VENDOR_CYCLE = (0.025, 0.305, 0.025)


class PathTrajectory:
    """A geometric path p(s) timed by a scalar profile s(t):
    pd = p'(s) sd, pdd = p''(s) sd^2 + p'(s) sdd."""

    def __init__(self, path, profile, t_start: float = 0.0):
        self.path, self.profile = path, profile
        self.t_start = real_number("t_start", t_start, nonneg=True)
        self.duration = self.t_start + profile.duration

    def evaluate(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        s, sd, sdd = self.profile.evaluate(t - self.t_start)
        p, d1, d2 = self.path(s)
        return p, d1 * sd[:, None], d2 * (sd ** 2)[:, None] + d1 * sdd[:, None]


class PointToPoint(PathTrajectory):
    """Straight line from ``start`` to ``goal`` (m) with a rest-to-rest profile.

    Parameters
    ----------
    start, goal : (3,) m
    profile : "quintic" | "trapezoid" | "jerk"
        quintic polynomial, trapezoidal speed, or jerk-limited (ruckig).
    duration : float, s (quintic; or give v_max and a_max)
    v_max, a_max, j_max : float, limits along the line (m/s, m/s^2, m/s^3)
    t_start : float, s, time spent at ``start`` before moving
    """

    def __init__(self, start, goal, profile: str = "quintic", duration=None, v_max=None,
                 a_max=None, j_max=None, t_start: float = 0.0):
        path = BlendedPath([start, goal])
        super().__init__(path, make_profile(profile, path.length, duration, v_max, a_max, j_max),
                         t_start)
        self.kind = profile


class Waypoints(PathTrajectory):
    """Straight lines through ``points`` (K, 3) m with blended corners
    (``blend`` m, :class:`~lindelta.motion.paths.BlendedPath`), timed along
    the path parameter by a profile (as :class:`PointToPoint`). Two points
    make a straight line. The profile's limits bound the speed along the
    path; on a blend of radius of curvature rho the platform also has the
    normal acceleration sd^2 / rho (``docs/planning.md``); for limits on the
    actuators use :func:`lindelta.motion.timing.time_optimal`."""

    def __init__(self, points, blend: float = 0.0, profile: str = "trapezoid", duration=None,
                 v_max=None, a_max=None, j_max=None, t_start: float = 0.0):
        path = BlendedPath(points, blend)
        super().__init__(path, make_profile(profile, path.length, duration, v_max, a_max, j_max),
                         t_start)
        self.kind = profile


class Recorded:
    """A recorded path from a CSV file with columns t, x, y, z (s, m).

    The derivatives come from a quintic smoothing spline per axis
    (``scipy.interpolate.make_splrep``, k = 5) with smoothing factor
    s = N * ``smoothing_m``^2, i.e. the spline's RMS deviation from the
    samples is about ``smoothing_m`` (m): set it to the noise of the
    recording. 0 (default) interpolates the samples. The spline is C4, so
    pd and pdd are continuous. Before the first and after the last sample
    the path holds its end points.

    Parameters
    ----------
    source : str or Path (a CSV file with a header t,x,y,z) or an array (N, 4)
    smoothing_m : float, m
    """

    def __init__(self, source, smoothing_m: float = 0.0):
        from scipy.interpolate import make_splrep

        self.smoothing_m = real_number("smoothing_m", smoothing_m, nonneg=True)
        data, where = self._read(source)
        t = data[:, 0]
        if data.shape[0] < 6:
            raise ConfigError(f"{where}: a recorded path needs at least 6 samples, got "
                              f"{data.shape[0]}")
        dt = np.diff(t)
        if not (dt > 0).all():
            k = int(np.argmax(~(dt > 0)))
            raise ConfigError(f"{where}: row {k + 3}: the times must increase, got t = {t[k + 1]} "
                              f"after {t[k]} s")
        self.t0, self.t1 = float(t[0]), float(t[-1])
        s = data.shape[0] * self.smoothing_m ** 2
        self._spl = [make_splrep(t, data[:, 1 + a], k=5, s=s) for a in range(3)]
        self.duration = self.t1
        self.samples = data
        fit = np.stack([sp(t) for sp in self._spl], axis=1)
        self.rms_deviation_m = float(np.sqrt(((fit - data[:, 1:]) ** 2).sum(axis=1).mean()))

    @staticmethod
    def _read(source):
        if isinstance(source, (str, Path)):
            path = Path(source)
            where = str(path)
            try:
                text = path.read_text()
            except OSError as exc:
                raise ConfigError(f"{where}: cannot read the recorded path: {exc.strerror}") from None
            lines = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
            if not lines:
                raise ConfigError(f"{where}: the file is empty")
            head = [h.strip().lower() for h in lines[0].split(",")]
            if head != ["t", "x", "y", "z"]:
                raise ConfigError(f"{where}: line 1: the header must be t,x,y,z (s, m), got "
                                  f"{lines[0]!r}")
            rows = []
            for k, ln in enumerate(lines[1:], start=2):
                parts = ln.split(",")
                try:
                    vals = [float(x) for x in parts]
                except ValueError:
                    raise ConfigError(f"{where}: line {k}: not 4 numbers: {ln!r}") from None
                if len(vals) != 4 or not all(math.isfinite(v) for v in vals):
                    raise ConfigError(f"{where}: line {k}: need 4 finite numbers t,x,y,z, got {ln!r}")
                rows.append(vals)
            return np.array(rows), where
        arr = np.asarray(source, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != 4 or not np.isfinite(arr).all():
            raise ParameterError(f"a recorded path must be an array (N, 4) of t, x, y, z, got "
                                 f"shape {arr.shape}")
        return arr, "<array>"

    def evaluate(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        tc = np.clip(t, self.t0, self.t1)
        p = np.stack([sp(tc) for sp in self._spl], axis=1)
        pd = np.stack([sp(tc, 1) for sp in self._spl], axis=1)
        pdd = np.stack([sp(tc, 2) for sp in self._spl], axis=1)
        out = (t < self.t0) | (t > self.t1)
        pd[out] = 0.0
        pdd[out] = 0.0
        return p, pd, pdd


# --------------------------------------------------------------------------- #
# the pick-and-place cycle


def up_axis(robot: RobotParams) -> np.ndarray:
    """The robot's "up": against gravity (+Z, along the rails, without gravity)."""
    g = robot.g
    n = float(np.linalg.norm(g))
    return -g / n + 0.0 if n > 0 else np.array([0.0, 0.0, 1.0])   # + 0.0: no -0.0


def _horizontal_frame(robot: RobotParams, orientation_deg: float):
    """Span direction h (horizontal, at orientation_deg about up from the
    horizontal part of X, or of Y where X is vertical) and up."""
    up = up_axis(robot)
    ref = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    h0 = ref - up * (ref @ up)
    h0 /= np.linalg.norm(h0)
    th = math.radians(orientation_deg)
    h = math.cos(th) * h0 + math.sin(th) * np.cross(up, h0)
    return h, up


def pick_place_points(robot: RobotParams, height_up=0.025, span=0.305, height_down=None,
                      orientation_deg: float = 0.0, center=None):
    """Corner points of one pick-to-place move: pick, above pick, above place, place.

    The pick and place points are ``span`` apart along the horizontal
    direction at ``orientation_deg`` about "up" (against gravity), centred
    on ``center`` (default: the robot's axis at mid height, (0, 0, (z_min +
    z_max) / 2) for any orientation of gravity); the path rises
    ``height_up`` above the pick point and comes down ``height_down``
    (default: = height_up) to the place point, so that the place point is
    lower by height_down - height_up. Returns (4, 3) m.
    """
    hu = real_number("height_up", height_up, positive=True)
    hd = hu if height_down is None else real_number("height_down", height_down, positive=True)
    sp = real_number("span", span, positive=True)
    h, up = _horizontal_frame(robot, real_number("orientation_deg", orientation_deg))
    c = (np.array([0.0, 0.0, 0.5 * (robot.z_min + robot.z_max)]) if center is None
         else np.asarray(center, dtype=float))
    top = c + 0.5 * max(hu, hd) * up
    a_top, b_top = top - 0.5 * sp * h, top + 0.5 * sp * h
    return np.array([a_top - hu * up, a_top, b_top, b_top - hd * up])


#: The scale :func:`fit_pick_place` takes is this fraction below the largest
#: one found: a margin for the path points between the ``n_check`` it tests
#: (a run's check samples the path at other points, on its time grid).
FIT_MARGIN = 1e-3


def fit_pick_place(robot: RobotParams, height_up=0.025, span=0.305, height_down=None,
                   orientation_deg=0.0, center=None, blend_fraction=0.9, n_check=2001,
                   scale_to_fit: bool = True):
    """The pick-and-place path, scaled down (with a warning) until it fits the workspace.

    The corner points of :func:`pick_place_points` are scaled about their
    centre by the largest factor <= 1 (bisection to 1e-4, then
    :data:`FIT_MARGIN` below it) for which the blended path (blend =
    ``blend_fraction`` times the smaller height) passes the workspace check
    at ``n_check`` points. The one rule for ``lindelta cycle`` and for a
    ``pick_place`` trajectory of an experiment file.

    Parameters
    ----------
    scale_to_fit : bool
        False: take the cycle as given; WorkspaceError naming the limit if it
        does not fit.

    Returns
    -------
    path : BlendedPath of the pick-to-place move
    info : dict: scale, span_m, height_up_m, height_down_m, blend_m, points_m,
        warning (None if not scaled)
    """
    from ..kinematics import check_point, in_workspace

    pts0 = pick_place_points(robot, height_up, span, height_down, orientation_deg, center)
    mid = 0.5 * (pts0[1] + pts0[2]) - 0.5 * (pts0[1] - pts0[0])
    hu0 = float(np.linalg.norm(pts0[1] - pts0[0]))
    hd0 = float(np.linalg.norm(pts0[2] - pts0[3]))
    sp0 = float(np.linalg.norm(pts0[2] - pts0[1]))
    size = f"{hu0 * 1e3:.4g}/{sp0 * 1e3:.4g}/{hd0 * 1e3:.4g} mm"

    def build(k):
        pts = mid + k * (pts0 - mid) if k != 1.0 else pts0
        return pts, BlendedPath(pts, blend_fraction * k * min(hu0, hd0))

    def problem(k):
        """None if the path at scale k passes the workspace check, else where
        and why not."""
        _, path = build(k)
        P = path(np.linspace(0.0, path.length, n_check))[0]
        ok = in_workspace(robot, P)
        if ok.all():
            return None
        j = int(np.argmin(ok))
        shown = "[" + ", ".join(f"{x:.6g}" for x in P[j]) + "]"
        return f"at p = {shown} m, {check_point(robot, P[j]).reason}"

    scale, why = 1.0, None
    first = problem(1.0)
    if first is not None and not scale_to_fit:
        raise WorkspaceError(f"the {size} pick-and-place cycle about {mid.tolist()} m does not "
                             f"fit the workspace: {first}")
    if first is not None:
        lo, hi = 0.0, 1.0
        tiny = problem(1e-3)
        if tiny is not None:
            raise WorkspaceError(f"the pick-and-place cycle does not fit the workspace even "
                                 f"scaled to 1/1000 about its centre {mid.tolist()}: {tiny}")
        while hi - lo > 1e-4:
            m = 0.5 * (lo + hi)
            lo, hi = (m, hi) if problem(m) is None else (lo, m)
        scale = lo * (1.0 - FIT_MARGIN)
        why = (f"the {hu0 * 1e3:.0f}/{sp0 * 1e3:.0f}/{hd0 * 1e3:.0f} mm pick-and-place cycle "
               f"does not fit the workspace; scaled by {scale:.4f} to {hu0 * scale * 1e3:.1f}/"
               f"{sp0 * scale * 1e3:.1f}/{hd0 * scale * 1e3:.1f} mm")
        warnings.warn(why, stacklevel=2)
    pts, path = build(scale)
    info = {"scale": scale, "span_m": sp0 * scale, "height_up_m": hu0 * scale,
            "height_down_m": hd0 * scale, "blend_m": blend_fraction * scale * min(hu0, hd0),
            "orientation_deg": float(orientation_deg), "points_m": pts.tolist(),
            "center_m": mid.tolist(), "up": up_axis(robot).tolist(), "warning": why}
    return path, info


class PickPlaceCycle:
    """The pick-and-place cycle as a trajectory: pick -> up -> across -> down
    -> place, dwell, and back the same way, dwell; ``cycles`` times.

    Each move is a rest-to-rest timing of the blended path: either a
    ``profile`` along the path (as :class:`Waypoints`) or, given ``timed``
    (a pair of :class:`lindelta.motion.timing.TimedPath` for the two
    moves), the time-optimal one.

    Parameters
    ----------
    path : BlendedPath of the pick-to-place move (see :func:`fit_pick_place`)
    dwell : float, s, at each end
    profile, duration, v_max, a_max, j_max : as :class:`Waypoints`
    timed : (TimedPath, TimedPath) or None
    cycles : int
    """

    def __init__(self, path, dwell: float = 0.0, profile: str = "trapezoid", duration=None,
                 v_max=None, a_max=None, j_max=None, timed=None, cycles: int = 1):
        self.dwell = real_number("dwell", dwell, nonneg=True)
        if not (isinstance(cycles, int) and cycles >= 1):
            raise ParameterError(f"cycles must be an integer >= 1, got {cycles!r}", keys="cycles")
        self.cycles = cycles
        back = BlendedPath(path.points[::-1], path.blend)
        if timed is None:
            self.moves = [PathTrajectory(pp, make_profile(profile, pp.length, duration, v_max,
                                                          a_max, j_max)) for pp in (path, back)]
        else:
            self.moves = list(timed)
        self.period = sum(m.duration for m in self.moves) + 2.0 * self.dwell
        self.duration = self.cycles * self.period

    def evaluate(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        p = np.empty((t.size, 3))
        pd = np.zeros_like(p)
        pdd = np.zeros_like(p)
        tt = np.clip(t, 0.0, self.duration)
        local = np.where(t >= self.duration, self.period, np.mod(tt, self.period))
        local[(t >= self.duration)] = self.period
        T1 = self.moves[0].duration
        edges = [0.0, T1, T1 + self.dwell, T1 + self.dwell + self.moves[1].duration, self.period]
        m1 = local < edges[1]
        m2 = (local >= edges[1]) & (local < edges[2])
        m3 = (local >= edges[2]) & (local < edges[3])
        m4 = local >= edges[3]
        for m, move, t0 in ((m1, self.moves[0], 0.0), (m3, self.moves[1], edges[2])):
            if m.any():
                p[m], pd[m], pdd[m] = move.evaluate(local[m] - t0)
        if m2.any():
            p[m2] = self.moves[0].evaluate(np.array([self.moves[0].duration]))[0]
        if m4.any():
            p[m4] = self.moves[1].evaluate(np.array([self.moves[1].duration]))[0]
        return p, pd, pdd
