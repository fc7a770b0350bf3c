"""Scalar motion profiles s(t) from 0 to a distance D, at rest at both ends.

Each has ``distance`` (m), ``duration`` (s) and a vectorised
``evaluate(t) -> (s, sd, sdd)`` (each (N,), m, m/s, m/s^2); before 0 it
holds 0, after ``duration`` it holds D. ``docs/planning.md`` derives them.

* :class:`Quintic`: s = D (10 tau^3 - 15 tau^4 + 6 tau^5), tau = t / T; rest to
  rest with zero acceleration at both ends. Peak speed 15 D / (8 T), peak
  acceleration 10 D / (sqrt(3) T^2); given limits, T is the smallest that
  keeps both.
* :class:`Trapezoid`: constant acceleration a, cruise at v, constant
  deceleration; triangular when D < v^2 / a.
* :class:`JerkLimited`: jerk, acceleration and speed limited (seven phases),
  computed by ruckig (the standard library for it; time-optimal under those
  three limits).
"""

from __future__ import annotations

import math

import numpy as np

from .._util import real_number
from ..errors import ParameterError


def _pos(name, v):
    return real_number(name, v, positive=True, key=name.split(".")[-1])


def _hold_ends(t, T, D, s, sd, sdd):
    before, after = t <= 0.0, t >= T
    s[before], sd[before], sdd[before] = 0.0, 0.0, 0.0
    s[after], sd[after], sdd[after] = D, 0.0, 0.0
    return s, sd, sdd


class Quintic:
    """Quintic rest-to-rest profile over distance D (m).

    Give ``duration`` (s), or ``v_max`` (m/s) and ``a_max`` (m/s^2) for the
    shortest duration within both (peak speed 1.875 D / T, peak acceleration
    5.7735 D / T^2).
    """

    def __init__(self, distance, duration=None, v_max=None, a_max=None):
        self.distance = real_number("distance", distance, nonneg=True)
        if duration is None:
            if v_max is None or a_max is None:
                raise ParameterError("quintic: give duration, or both v_max and a_max",
                                     keys=("duration", "v_max", "a_max"))
            v, a = _pos("v_max", v_max), _pos("a_max", a_max)
            D = self.distance
            duration = max(15.0 * D / (8.0 * v), math.sqrt(10.0 * D / (math.sqrt(3.0) * a)), 1e-9)
        self.duration = _pos("duration", duration)

    def evaluate(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        T, D = self.duration, self.distance
        tau = np.clip(t / T, 0.0, 1.0)
        s = D * tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau ** 2)
        sd = D / T * 30.0 * tau ** 2 * (1.0 - tau) ** 2
        sdd = D / T ** 2 * 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
        return _hold_ends(t, T, D, s, sd, sdd)


class Trapezoid:
    """Trapezoidal-velocity profile over D (m) with speed v_max (m/s) and
    acceleration a_max (m/s^2); triangular when D < v_max^2 / a_max."""

    def __init__(self, distance, v_max, a_max):
        self.distance = D = real_number("distance", distance, nonneg=True)
        v, a = _pos("v_max", v_max), _pos("a_max", a_max)
        if D >= v * v / a:
            self.t_acc, self.v_peak = v / a, v
            self.t_cruise = (D - v * v / a) / v
        else:
            self.t_acc = math.sqrt(D / a)
            self.v_peak, self.t_cruise = a * self.t_acc, 0.0
        self.a = a
        self.duration = max(2.0 * self.t_acc + self.t_cruise, 1e-9)

    def evaluate(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        ta, tc, a, v, D = self.t_acc, self.t_cruise, self.a, self.v_peak, self.distance
        s = np.empty_like(t)
        sd = np.empty_like(t)
        sdd = np.empty_like(t)
        m1 = t < ta
        m2 = (t >= ta) & (t < ta + tc)
        m3 = t >= ta + tc
        s[m1], sd[m1], sdd[m1] = 0.5 * a * t[m1] ** 2, a * t[m1], a
        tt = t[m2] - ta
        s[m2], sd[m2], sdd[m2] = 0.5 * a * ta ** 2 + v * tt, v, 0.0
        tr = np.maximum(self.duration - t[m3], 0.0)
        s[m3], sd[m3], sdd[m3] = D - 0.5 * a * tr ** 2, a * tr, -a
        return _hold_ends(t, self.duration, D, s, sd, sdd)


class JerkLimited:
    """Jerk-limited (seven-phase) profile over D (m) by ruckig, time-optimal
    under v_max (m/s), a_max (m/s^2) and j_max (m/s^3)."""

    def __init__(self, distance, v_max, a_max, j_max):
        from ruckig import InputParameter, Result, Ruckig, Trajectory

        self.distance = D = real_number("distance", distance, nonneg=True)
        self.v_max, self.a_max, self.j_max = (_pos("v_max", v_max), _pos("a_max", a_max),
                                              _pos("j_max", j_max))
        inp = InputParameter(1)
        inp.current_position, inp.target_position = [0.0], [D]
        inp.current_velocity = inp.current_acceleration = [0.0]
        inp.target_velocity = inp.target_acceleration = [0.0]
        inp.max_velocity, inp.max_acceleration = [self.v_max], [self.a_max]
        inp.max_jerk = [self.j_max]
        self._traj = Trajectory(1)
        res = Ruckig(1).calculate(inp, self._traj)
        if res not in (Result.Working, Result.Finished):
            raise ParameterError(f"ruckig could not plan the jerk-limited profile ({res})")
        self.duration = max(float(self._traj.duration), 1e-9)

    def evaluate(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        s = np.empty_like(t)
        sd = np.empty_like(t)
        sdd = np.empty_like(t)
        T = self.duration
        for k, tk in enumerate(t):
            p, v, a = self._traj.at_time(min(max(float(tk), 0.0), T))
            s[k], sd[k], sdd[k] = p[0], v[0], a[0]
        return _hold_ends(t, T, self.distance, s, sd, sdd)


def make_profile(kind: str, distance: float, duration=None, v_max=None, a_max=None, j_max=None):
    """Profile by name: "quintic", "trapezoid" or "jerk" (ruckig)."""
    if kind == "quintic":
        return Quintic(distance, duration, v_max, a_max)
    need = {"trapezoid": ("v_max", "a_max"), "jerk": ("v_max", "a_max", "j_max")}
    if kind not in need:
        raise ParameterError(f"profile must be 'quintic', 'trapezoid' or 'jerk', got {kind!r}",
                             keys="profile")
    given = {"v_max": v_max, "a_max": a_max, "j_max": j_max}
    missing = [k for k in need[kind] if given[k] is None]
    if missing:
        raise ParameterError(f"profile {kind!r} needs {', '.join(need[kind])}; missing "
                             f"{', '.join(missing)}", keys=tuple(missing))
    if kind == "trapezoid":
        return Trapezoid(distance, v_max, a_max)
    return JerkLimited(distance, v_max, a_max, j_max)
