"""Stay at one platform position (a regulation task)."""

from __future__ import annotations

import numpy as np

from ..schema import REQUIRED, Field, Schema, vec3
from .base import Trajectory, as_times


class Hold(Trajectory):
    """Hold ``point`` (m)."""

    name = "hold"
    summary = "hold one platform position"
    schema = Schema(point=Field(vec3(), REQUIRED, "m", "platform position to hold"))

    def __init__(self, *args, **values):
        super().__init__(*args, **values)
        object.__setattr__(self, "point", tuple(self.point))

    def evaluate(self, t):
        t = as_times(t)
        p = np.tile(np.asarray(self.point, dtype=float), (t.size, 1))
        return p, np.zeros_like(p), np.zeros_like(p)
