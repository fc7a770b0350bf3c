"""The workspace's reported cond(J) range bounds what random points find,
and the grid's size stays bounded whatever the z range (issue 18, item 16
and the hostile inputs)."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import lindelta as ld
from lindelta import _kernels as K
from lindelta.cycle import read_robot_file
from lindelta.workspace import _xy_box, analyse, evaluate_points, grid_points

ROOT = Path(__file__).resolve().parents[1]


def _random_cond(robot, n, seed):
    x0, x1, y0, y1 = _xy_box(robot)
    rng = np.random.default_rng(seed)
    P = np.column_stack([rng.uniform(x0, x1, n), rng.uniform(y0, y1, n),
                         rng.uniform(robot.z_min, robot.z_max, n)])
    codes, cond, _, _ = evaluate_points(robot, P)
    return cond[codes == K.PATH_OK]


@pytest.mark.parametrize("robot", [ld.RobotParams.paper(),
                                   read_robot_file(ROOT / "examples" / "printer_delta.toml")[0]],
                         ids=["paper", "printer"])
def test_the_cond_range_bounds_random_points(robot):
    """On 2e4 grid points the paper's robot had cond(J) up to 34.5 (71 on
    1e6), random points up to 99.9; the bound is 100."""
    c = analyse(robot, 20_000).summary["cond"]
    rand = _random_cond(robot, 400_000, seed=7)
    assert c["max"] >= rand.max() and c["min"] <= rand.min(), (c, rand.min(), rand.max())
    assert c["grid_max"] <= c["max"] <= c["upper_bound"] == 100.0
    assert c["min"] <= c["grid_min"]
    assert "bisection" in c["refinement"]


def test_the_paper_robots_range_reaches_its_bound():
    c = analyse(ld.RobotParams.paper(), 20_000).summary["cond"]
    assert c["grid_max"] < 50.0 and c["max"] > 99.9         # measured 34.5 and 100.0


def test_a_thin_z_range_keeps_the_grid_at_the_size_asked_for():
    """z_max - z_min = 1e-8 m asked cubic cells of 1e-5 m: 3.6e9 points, 24 GB."""
    robot = ld.RobotParams.paper().replace(z_max=0.3411 + 1e-8)
    P, axes, dv = grid_points(robot, 20_000)
    assert 10_000 <= P.shape[0] <= 25_000 and axes[2].size == 4


def test_the_workspace_command_on_a_thin_z_range(tmp_path):
    """Run in a process with 6 GiB of address space: the unbounded grid dies
    of a MemoryError there instead of the machine's OOM killer."""
    cfg = tmp_path / "thin.toml"
    cfg.write_text("[robot]\nz_min = 0.5\nz_max = 0.50000001\n")

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (6 * 2 ** 30, 6 * 2 ** 30))

    env = dict(os.environ)
    r = subprocess.run([sys.executable, "-m", "lindelta", "workspace", str(cfg), "--out",
                        str(tmp_path / "ws"), "--points", "20000"], capture_output=True,
                       text=True, timeout=600, preexec_fn=limit, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "reachable volume" in r.stdout
