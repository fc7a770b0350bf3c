"""Shared fixtures of lindelta's tests: the paper robot and seeded samplers.

Randomness comes only from seeded generators, so every failure reproduces.
"""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))  # for reference_lagrange

from lindelta import RobotParams  # noqa: E402

#: The smallest experiment file: a short CTC run on the analytic plant (the
#: config and CLI tests build their bad inputs from it).
MINIMAL_EXPERIMENT = """
[controller]
type = "ctc"
kp = 1500.0
kv = 200.0

[plant]
type = "rigid-rod"

[simulation]
duration = 0.2
"""

#: Radius of the XY disc sampled by the workspace tests, m. With R = a - c - d
#: = 0.19649 m and L = 0.365 m, every point with |P_xy| < L - R = 0.1685 m is
#: reachable; 0.12 m keeps cond(J) moderate (< 10) over the whole z range.
XY_RADIUS = 0.12


@pytest.fixture(scope="session", autouse=True)
def _compiled_kernels_ready():
    """Compile the kernels once, in this process, before any test starts a
    subprocess or worker (CLI runs, sweeps, Dask): they then all load numba's
    cache instead of compiling and writing it at the same time."""
    from lindelta.simulation import warm_up

    warm_up(("rigid-rod", "mujoco"))


@pytest.fixture(scope="session")
def robot() -> RobotParams:
    return RobotParams.paper()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240611)


def sample_points(robot: RobotParams, rng: np.random.Generator, n: int,
                  radius: float = XY_RADIUS) -> np.ndarray:
    """n platform positions (n, 3), m: uniform in a disc of ``radius`` in XY
    and uniform in [z_min, z_max] in Z."""
    r = radius * np.sqrt(rng.uniform(0.0, 1.0, n))
    phi = rng.uniform(0.0, 2 * np.pi, n)
    z = rng.uniform(robot.z_min, robot.z_max, n)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
