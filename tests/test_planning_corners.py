"""The time-optimal timing refuses a path whose tangent jumps (issue 18,
item 14): one such path passed its own force recheck at 1.0005 of the limit
and needed 5.3 times the limit on MuJoCo."""

from __future__ import annotations

import numpy as np
import pytest

import lindelta as ld
from lindelta.errors import ParameterError
from lindelta.motion import BlendedPath
from lindelta.motion.timing import tangent_jumps, time_optimal

ROBOT = ld.RobotParams.paper().replace(m_load=0.1)
CORNER = [[0.0, 0.0, 0.6], [0.1, 0.0, 0.6], [0.1, 0.1, 0.6]]


def test_a_corner_is_refused_naming_where_it_is():
    with pytest.raises(ParameterError, match=r"tangent jumps at s = 0\.1 m \(p = \[0\.1, 0, "
                                             r"0\.6\] m; it turns by 90 deg") as info:
        time_optimal(ROBOT, BlendedPath(CORNER, 0.0), 100.0, 2.0)
    assert "blend the corners" in str(info.value) and info.value.keys == ("path",)


class _Kinked:
    """A path given as a plain callable, with a kink and no break list."""

    length = 0.2

    def __call__(self, s, order=None):
        s = np.atleast_1d(np.asarray(s, dtype=float))
        a = np.where(s < 0.1037, 1.0, 0.5)[:, None]          # the speed along s halves
        p0 = np.array([0.0, 0.0, 0.6])
        x = np.where(s < 0.1037, s, 0.1037 + 0.5 * (s - 0.1037))
        p = p0 + x[:, None] * np.array([1.0, 0.0, 0.0])
        d1 = a * np.array([1.0, 0.0, 0.0])
        d2 = np.zeros_like(p)
        out = (p, d1, d2)
        return out if order is None else out[order]


def test_a_kink_of_a_callable_path_off_the_grid_is_refused():
    """No direction change, but |p'| jumps by half: qd would jump too."""
    with pytest.raises(ParameterError, match=r"tangent jumps .* it turns by 0 deg, \|p'\| "
                                             r"changes by 0\.5"):
        time_optimal(ROBOT, _Kinked(), 100.0, 2.0)


def test_blended_and_straight_paths_pass():
    assert tangent_jumps(BlendedPath(CORNER, 0.02), np.linspace(0.0, 0.16, 4001)) == []
    line = BlendedPath([[0.0, 0.0, 0.6], [0.07, 0.0, 0.6], [0.14, 0.0, 0.6]])   # no turn
    tp = time_optimal(ROBOT, line, 100.0, 2.0)
    assert tp.duration > 0
    tp = time_optimal(ROBOT, BlendedPath(CORNER, 0.02), 100.0, 2.0)
    assert tp.duration > 0
