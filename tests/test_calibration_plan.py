"""``calibrate --plan`` plans only poses the robot can reach, over the whole
workspace (issue 18, item 4), on a Kossel-mini-sized printer (not the
paper's robot): its reachable disc shrinks towards the bottom of the range,
where carriages reach their stops."""

import json

import numpy as np
import pytest

import lindelta as ld
from lindelta import kinematics as kin
from lindelta.calibration.plan import plan
from lindelta.cli import main

#: Kossel mini: 215 mm rods, delta radius 105.5 mm (smooth-rod offset 145,
#: effector 20, carriage 19.5 mm), carriages on [0, 0.30] m from the homing
#: end, an effector hanging below them (lindelta's frame: +Z from the top)
KOSSEL = ld.RobotParams(a=0.145, c=0.0195, d=0.020, L=0.215, z_min=0.19, z_max=0.41,
                        m_p=0.05, m_s=0.08, m_l=0.01, gravity=(0.0, 0.0, 9.81),
                        rod_radius=0.002, parallelogram_width=0.04, q_min=0.0, q_max=0.30,
                        joint_incline_min_deg=-30.0, joint_incline_max_deg=60.0,
                        joint_skew_max_deg=40.0)


def _robot_file(tmp_path, robot):
    path = tmp_path / "robot.toml"
    path.write_text("[robot]\n" + "\n".join(f"{k} = {json.dumps(v)}"
                                            for k, v in robot.to_dict().items()) + "\n")
    return path


@pytest.mark.parametrize("mode", ["full", "probe"])
def test_every_planned_pose_passes_the_workspace_check(mode):
    """Before: 19 of 40 full-mode poses drove a carriage past its stop (the
    grid was sized at the top height only)."""
    poses, q, ident = plan(KOSSEL, mode, 40 if mode == "full" else 30)
    bad = [p for p in poses if not kin.check_point(KOSSEL, p).ok]
    assert not bad, f"{len(bad)} planned poses outside the workspace, e.g. {bad[0]}: " \
                    f"{kin.check_point(KOSSEL, bad[0]).reason}"
    assert np.all(q >= KOSSEL.q_min_rails) and np.all(q <= KOSSEL.q_max_rails)
    if mode == "full":
        assert ident.rank == 18


def test_the_plan_spans_the_workspace():
    """Candidates at every height the workspace has, each reaching out to
    where the workspace ends at that height, and the D-optimal poses use the
    full height range."""
    from lindelta.calibration.plan import candidates

    cand = candidates(KOSSEL, "full")
    zs = np.unique(cand[:, 2])
    assert zs.min() == pytest.approx(KOSSEL.z_min) and zs.max() == pytest.approx(KOSSEL.z_max)
    ang = np.linspace(0.0, 2 * np.pi, 24, endpoint=False)
    for z in zs:
        here = cand[np.isclose(cand[:, 2], z)]
        r_cand = np.hypot(here[:, 0], here[:, 1]).max()
        # the workspace's own extent at this height, from its check on a fine polar scan
        r_ws = max(r for r in np.linspace(0.0, 0.2, 401) for a in ang
                   if kin.check_point(KOSSEL, np.array([r * np.cos(a), r * np.sin(a), z]),
                                      10.0).ok)
        if r_ws > 0.02:
            assert r_cand > 0.6 * r_ws, (z, r_cand, r_ws)
    poses, _, _ = plan(KOSSEL, "full", 40)
    assert poses[:, 2].min() < KOSSEL.z_min + 0.25 * (KOSSEL.z_max - KOSSEL.z_min)
    assert poses[:, 2].max() == pytest.approx(KOSSEL.z_max)


def test_cli_plan_on_a_kossel(tmp_path):
    out = tmp_path / "plan"
    assert main(["calibrate", "--plan", str(_robot_file(tmp_path, KOSSEL)), "--out",
                 str(out)]) == 0
    data = np.loadtxt(out / "plan_full.csv", delimiter=",", comments="#", skiprows=3)
    assert data.shape == (40, 6)
    assert all(kin.check_point(KOSSEL, p).ok for p in data[:, 3:])
