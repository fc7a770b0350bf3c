"""The paper's helix, eq. (9): x = x_c + r0 sin(a t), y = y_c + r0 cos(b t),
z = z0 + v t (Table II: r0 = 0.025 m, a = b = 2 rad/s, z0 = 0.3411 m,
v = 0.02 m/s)."""

from __future__ import annotations

import numpy as np

from ..schema import Field, Schema, real
from .base import Trajectory, as_times


class Helix(Trajectory):
    """Helix of eq. (9). Fields: r0 (m), a, b (rad/s), z0 (m), v (m/s), x_c, y_c (m)."""

    name = "helix"
    summary = "the paper's helix, eq. (9)"
    schema = Schema(
        r0=Field(real(nonneg=True), 0.025, "m", "helix radius"),
        a=Field(real(), 2.0, "rad/s", "frequency of x = x_c + r0 sin(a t)"),
        b=Field(real(), 2.0, "rad/s", "frequency of y = y_c + r0 cos(b t)"),
        z0=Field(real(), 0.3411, "m", "height at t = 0"),
        v=Field(real(), 0.02, "m/s", "climb speed along Z"),
        x_c=Field(real(), 0.0, "m", "centre of the helix in X"),
        y_c=Field(real(), 0.0, "m", "centre of the helix in Y"),
    )

    @classmethod
    def paper(cls) -> "Helix":
        """Table II: r0 = 0.025 m, a = b = 2 rad/s, z0 = 0.3411 m, v = 0.02 m/s."""
        return cls()

    def evaluate(self, t):
        """(p, pd, pdd), each (N, 3), at times t (N,) s."""
        t = as_times(t)
        r0, wa, wb = self.r0, self.a, self.b
        with np.errstate(all="ignore"):
            sa, ca = np.sin(wa * t), np.cos(wa * t)
            sb, cb = np.sin(wb * t), np.cos(wb * t)
            p = np.stack([self.x_c + r0 * sa, self.y_c + r0 * cb, self.z0 + self.v * t], axis=1)
            pd = np.stack([r0 * wa * ca, -r0 * wb * sb, np.full_like(t, self.v)], axis=1)
            pdd = np.stack([-r0 * wa * wa * sa, -r0 * wb * wb * cb, np.zeros_like(t)], axis=1)
        return p, pd, pdd
