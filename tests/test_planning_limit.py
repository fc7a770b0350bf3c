"""The time-optimal timing keeps the force limit itself (issue 18): the
shipped example's limiting case ran 0.02-0.03 % past it (150.03 N against
150 N)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lindelta.cycle import cycle_time, load_cycle_config
from lindelta.motion import PickPlaceCycle
from lindelta.motion.timing import forces_along, time_optimal

ROOT = Path(__file__).resolve().parents[1]
GEO = ("height_up", "span", "height_down", "orientation_deg", "dwell", "center",
       "blend_fraction")


@pytest.fixture(scope="module")
def example():
    robot, spec, _ = load_cycle_config(ROOT / "examples" / "pick_and_place.toml")
    return robot, spec


def test_the_examples_limiting_case_stays_within_the_force_limit(example):
    robot, spec = example
    heavy = max(spec["payloads"])
    r = cycle_time(robot, spec["force_limit"][0], spec["speed_limit"][0], payload=heavy,
                   **{k: spec[k] for k in GEO})
    cyc = PickPlaceCycle(r["moves"][0].path, spec["dwell"], timed=r["moves"])
    # the time series lindelta cycle writes (2 kHz) and a 20x finer one
    for rate in (2000, 40000):
        t = np.linspace(0.0, cyc.duration, int(cyc.duration * rate) + 1)
        f = forces_along(r["robot"], cyc, t)[3]
        peak = np.abs(f).max() / spec["force_limit"][0]
        assert 0.999 < peak <= 1.0, peak          # used, and not passed
    assert r["cycle_time_s"] == pytest.approx(0.6603, abs=2e-4)   # 0.660 s in docs/planning.md


@pytest.mark.parametrize("payload", [0.0, 5.0])           # speed-limited, force-limited
@pytest.mark.parametrize("tol", [0.0, 5e-4, 0.02])
def test_any_refinement_tolerance_keeps_the_limits(example, tol, payload):
    """With no planning margin, or a coarse one, the final check slows the
    timing down by the exact factor where a force or a speed still passes
    its limit."""
    robot, spec = example
    r = cycle_time(robot, 150.0, 3.0, payload=payload, **{k: spec[k] for k in GEO})
    path = r["moves"][0].path
    tp = time_optimal(r["robot"], path, 150.0, 3.0, tol=tol, max_refine=2 if tol else 6)
    t = np.linspace(0.0, tp.duration, 100001)
    _, qd, _, f = forces_along(r["robot"], tp, t)
    assert np.abs(f).max() <= 150.0 * (1.0 + 1e-6), np.abs(f).max()
    assert np.abs(qd).max() <= 3.0 * (1.0 + 1e-6), np.abs(qd).max()
    assert tp.meta["slowed_by"] >= 1.0
    use = max(np.abs(f).max() / 150.0, np.abs(qd).max() / 3.0)
    assert use >= 1.0 - max(2 * tol, 1e-3)
