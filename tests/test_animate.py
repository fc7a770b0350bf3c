"""The animation: frame count, image size, timing, and the drawn robot's geometry."""

import numpy as np
import pytest
from PIL import Image

from lindelta import PID, ComputedTorque, Helix, MassSplitModel, RobotParams, simulate
from lindelta.errors import OutputError
from lindelta.experiments.outputs import write_timeseries_csv
from lindelta.experiments.results import results_document, run_entry, write_results
from lindelta.plants import make_plant
from lindelta.viz import animate, robot_points


@pytest.fixture(scope="module")
def result_dir(tmp_path_factory):
    """A small reproduce-like directory: 1 s of CTC and of PID on the rigid-rod plant."""
    d = tmp_path_factory.mktemp("anim")
    robot = RobotParams.paper()
    runs = {"ctc": ComputedTorque(MassSplitModel(robot, 0.5), 1500, 200),
            "pid": PID(2500, 200, 350)}
    entries = {}
    for name, ctrl in runs.items():
        res = simulate(make_plant("rigid-rod", robot), ctrl, Helix.paper(), 1.0)
        write_timeseries_csv(d / f"timeseries_{name}.csv", res, run=name, plant="rigid-rod")
        cfg = {"robot": robot.to_dict(), "plant": {"type": "rigid-rod"},
               "controller": {"type": name}, "trajectory": {"type": "helix"}}
        entries[name] = run_entry(res, cfg, f"timeseries_{name}.csv")
    write_results(d / "results.json", results_document("reproduce", entries, "rigid-rod", True))
    return d


def test_gif_frame_count_size_and_timing(result_dir, tmp_path):
    out = animate(result_dir, tmp_path / "a.gif", run="ctc", fps=10)
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.n_frames == 11  # 1 s at 10 fps, both ends included
        assert im.size == (800, 400)
        assert im.info["duration"] == 100
        # frames differ: the robot moves
        im.seek(0)
        first = np.asarray(im.convert("RGB"), dtype=int)
        im.seek(10)
        last = np.asarray(im.convert("RGB"), dtype=int)
    assert np.abs(first - last).sum() > 0


def test_duration_and_run_selection(result_dir, tmp_path):
    out = animate(result_dir, tmp_path / "b.gif", run="pid", fps=20, duration=0.25, dpi=50)
    with Image.open(out) as im:
        assert im.n_frames == 6  # 0.25 s at 20 fps
        assert im.size == (500, 250)


def test_missing_run_is_a_clear_error(result_dir, tmp_path):
    with pytest.raises(OutputError, match="no run 'lqr'; its runs: ctc, pid"):
        animate(result_dir, tmp_path / "c.gif", run="lqr")
    with pytest.raises(OutputError, match="does not exist"):
        animate(tmp_path / "nowhere", tmp_path / "d.gif")


@pytest.mark.parametrize("angles", [(210.0, 330.0, 90.0), (0.0, 120.0, 240.0)])
def test_drawn_robot_is_the_spec_robot(angles):
    """Every drawn rod has length L; sliders lie on rails at a e_i parallel to Z; each
    parallelogram is a rectangle of the robot's width (the rods are parallel)."""
    robot = RobotParams(tower_angles_deg=angles)
    p = np.array([0.01, -0.02, 0.45])
    from lindelta.kinematics import inverse

    q = inverse(robot, p)
    pts = robot_points(robot, q, p)
    rod_len = np.linalg.norm(pts["rods"][:, 1] - pts["rods"][:, 0], axis=1)
    np.testing.assert_allclose(rod_len, robot.L, rtol=1e-12)
    th = np.radians(angles)
    np.testing.assert_allclose(pts["B"][:, 0], robot.a * np.cos(th), atol=1e-15)
    np.testing.assert_allclose(pts["B"][:, 1], robot.a * np.sin(th), atol=1e-15)
    np.testing.assert_allclose(pts["B"][:, 2], q, atol=1e-15)
    for i in range(3):
        r1, r2 = pts["rods"][2 * i], pts["rods"][2 * i + 1]
        np.testing.assert_allclose(r1[1] - r1[0], r2[1] - r2[0], atol=1e-15)
        assert np.linalg.norm(r2[0] - r1[0]) == pytest.approx(robot.parallelogram_width)
    # platform joints at distance sqrt(d^2 + (w/2)^2) from P
    rad = np.linalg.norm(pts["platform"] - p, axis=1)
    np.testing.assert_allclose(rad, np.hypot(robot.d, robot.parallelogram_width / 2),
                               rtol=1e-12)
