"""What the controller measures instead of the true joint state."""

from __future__ import annotations

import numpy as np

from ._jit import kernel
from .schema import Configurable, Field, Schema, integer, real


class SensorModel(Configurable):
    """Measurement model between the plant and the controller.

    Fields
    ------
    position_noise : m        std of white Gaussian noise on q
    velocity_noise : m/s      std of white Gaussian noise on qd
    quantization : m          encoder resolution (0: none); q is rounded to it
    delay : control periods   measurement delay
    dropout : [0, 1)          probability that a sample is lost (the last
                              measurement is held)
    seed : int                seed of the noise and dropout streams
    """

    schema = Schema(
        position_noise=Field(real(nonneg=True), 0.0, "m", "std of white Gaussian noise on q"),
        velocity_noise=Field(real(nonneg=True), 0.0, "m/s", "std of white Gaussian noise on qd"),
        quantization=Field(real(nonneg=True), 0.0, "m",
                           "encoder resolution; q is rounded to it (0: none)"),
        delay=Field(integer(), 0, "control periods", "measurement delay"),
        dropout=Field(real(lo=0.0, hi=1.0, hi_open=True), 0.0, "",
                      "probability that a sample is lost (the last one is held)"),
        seed=Field(integer(), 0, "", "seed of the noise and dropout streams"),
    )

    @property
    def ideal(self) -> bool:
        return (self.position_noise == 0 and self.velocity_noise == 0 and self.quantization == 0
                and self.delay == 0 and self.dropout == 0)

    def streams(self, n: int):
        """Pre-drawn noise (n, 6) and dropout mask (n,) for n samples."""
        rng = np.random.default_rng(self.seed)
        noise = np.zeros((n, 6))
        if self.position_noise > 0:
            noise[:, :3] = rng.normal(0.0, self.position_noise, (n, 3))
        if self.velocity_noise > 0:
            noise[:, 3:] = rng.normal(0.0, self.velocity_noise, (n, 3))
        drop = np.zeros(n, dtype=np.bool_)
        if self.dropout > 0:
            drop = rng.random(n) < self.dropout
            drop[0] = False
        return noise, drop


@kernel(inline=True)
def sense(q_log, qd_log, k, delay, drop, noise, quant, prev):
    """Measured (q, qd) at tick k from the logged true states (k - delay).

    ``prev`` (6,) holds the last measurement and is updated in place."""
    if drop[k] and k > 0:
        return prev[:3].copy(), prev[3:].copy()
    j = k - delay
    if j < 0:
        j = 0
    q = q_log[j] + noise[k, :3]
    qd = qd_log[j] + noise[k, 3:]
    if quant > 0.0:
        for i in range(3):
            q[i] = np.round(q[i] / quant) * quant
    prev[:3] = q
    prev[3:] = qd
    return q, qd
