"""Geometric paths p(s) in task space: straight lines and polylines whose
corners are blended, C2 in s.

A path is evaluated at path positions s (N,) in [0, length] and returns
(p, p', p''), each (N, 3), in m, m/m and 1/m: derivatives with respect to
s. On a straight piece s is the arc length (|p'| = 1); on a blend it is
close to it (|p'| = 1 at both ends of a blend, continuous, and p'' = 0 at
both ends: each corner is a quintic Bezier curve whose first three and
last three control points lie on the incoming and outgoing lines, equally
spaced, so position, tangent and second derivative are continuous where a
blend meets a line). ``docs/planning.md`` derives it.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError

# Bernstein coefficients of the quintic Bezier curve and its derivatives
_B5 = np.array([1, 5, 10, 10, 5, 1], dtype=float)


def _bezier(ctrl, u):
    """Quintic Bezier point and its first two derivatives in u (ctrl (6, 3), u (N,))."""
    u = u[:, None]
    v = 1.0 - u
    P = sum(_B5[k] * u ** k * v ** (5 - k) * ctrl[k] for k in range(6))
    d1 = ctrl[1:] - ctrl[:-1]            # (5, 3)
    B4 = np.array([1, 4, 6, 4, 1], dtype=float)
    D1 = 5.0 * sum(B4[k] * u ** k * v ** (4 - k) * d1[k] for k in range(5))
    d2 = d1[1:] - d1[:-1]                # (4, 3)
    B3 = np.array([1, 3, 3, 1], dtype=float)
    D2 = 20.0 * sum(B3[k] * u ** k * v ** (3 - k) * d2[k] for k in range(4))
    return P, D1, D2


def _points(points, name: str) -> np.ndarray:
    try:
        arr = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a list of points [x, y, z] (m), got {points!r:.80}",
                             keys=name) from None
    if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] < 2:
        raise ParameterError(f"{name} must be at least 2 points of 3 coordinates (m), got shape "
                             f"{arr.shape}", keys=name)
    if not np.isfinite(arr).all():
        raise ParameterError(f"{name} holds a value that is not finite", keys=name)
    return arr


class BlendedPath:
    """Polyline through ``points`` with each inner corner blended.

    Parameters
    ----------
    points : (K, 3) m
        Waypoints (K >= 2). Consecutive points must differ.
    blend : float, m
        Blend distance: each corner is replaced by a curve that leaves the
        incoming line ``blend`` before the corner and joins the outgoing line
        ``blend`` after it (limited to 45 % of each adjacent segment). 0:
        sharp corners (the path then stops at each corner when timed).

    Attributes
    ----------
    length : float
        Total path parameter range, m (the arc length on the lines; a blend
        counts 2 blend lengths' worth of s, close to its arc length).
    """

    def __init__(self, points, blend: float = 0.0):
        P = _points(points, "points")
        seg = np.diff(P, axis=0)
        lens = np.linalg.norm(seg, axis=1)
        if (lens < 1e-9).any():
            k = int(np.argmax(lens < 1e-9))
            raise ParameterError(f"points {k} and {k + 1} coincide ({P[k].tolist()}): a path "
                                 f"needs distinct consecutive points", keys="points")
        try:
            blend = float(blend)
        except (TypeError, ValueError):
            raise ParameterError(f"blend must be a number (m), got {blend!r}", keys="blend") from None
        if not (math.isfinite(blend) and blend >= 0):
            raise ParameterError(f"blend must be >= 0 m, got {blend!r}", keys="blend")
        self.points = P
        self.blend = blend
        dirs = seg / lens[:, None]
        # pieces: ("line", a, b) or ("bez", ctrl); each with its s-length
        pieces = []
        start = P[0]
        for k in range(1, P.shape[0] - 1):
            d_in, d_out = dirs[k - 1], dirs[k]
            r = min(blend, 0.45 * lens[k - 1], 0.45 * lens[k])
            if r <= 0 or np.allclose(d_in, d_out, atol=1e-12):
                pieces.append(("line", start, P[k]))
                start = P[k]
                continue
            a, b = P[k] - r * d_in, P[k] + r * d_out
            pieces.append(("line", start, a))
            ctrl = np.array([P[k] - r * d_in, P[k] - 0.6 * r * d_in, P[k] - 0.2 * r * d_in,
                             P[k] + 0.2 * r * d_out, P[k] + 0.6 * r * d_out, P[k] + r * d_out])
            pieces.append(("bez", ctrl, 2.0 * r))   # |dP/du| = 5 * 0.4 r = 2 r at the ends
            start = b
        pieces.append(("line", start, P[-1]))
        self._pieces = []
        s0 = 0.0
        for pc in pieces:
            if pc[0] == "line":
                ell = float(np.linalg.norm(pc[2] - pc[1]))
                if ell <= 1e-15:
                    continue
                self._pieces.append(("line", s0, ell, pc[1], (pc[2] - pc[1]) / ell))
            else:
                ell = pc[2]
                self._pieces.append(("bez", s0, ell, pc[1], None))
            s0 += ell
        self.length = s0
        self.breaks = np.array([pc[1] for pc in self._pieces] + [s0])

    def __call__(self, s, order: int | None = None):
        """(p, p', p'') at path positions s (N,), each (N, 3); with ``order``
        only that derivative."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        p = np.empty((s.size, 3))
        d1 = np.empty_like(p)
        d2 = np.empty_like(p)
        sc = np.clip(s, 0.0, self.length)
        idx = np.clip(np.searchsorted(self.breaks, sc, side="right") - 1, 0, len(self._pieces) - 1)
        for k, (kind, s0, ell, a, u) in enumerate(self._pieces):
            m = idx == k
            if not m.any():
                continue
            loc = sc[m] - s0
            if kind == "line":
                p[m] = a + loc[:, None] * u
                d1[m] = u
                d2[m] = 0.0
            else:
                P_, D1, D2 = _bezier(a, loc / ell)
                p[m] = P_
                d1[m] = D1 / ell
                d2[m] = D2 / ell ** 2
        if order is None:
            return p, d1, d2
        return (p, d1, d2)[order]


class Profile:
    """A scalar motion profile s(t) on [0, duration] from 0 to ``distance``:
    ``evaluate(t) -> (s, sd, sdd)``, each (N,)."""

    distance: float
    duration: float

    def evaluate(self, t):  # pragma: no cover - interface
        raise NotImplementedError
