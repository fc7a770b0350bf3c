"""A rail stroke per rail (issue 11, item 1): q_min, q_max take one number
(every rail) or three (rails 1, 2, 3 in tower order), in Python and in a
config file, and every consumer uses the stroke of each rail: the compiled
point check (naming the rail), the workspace maps and inscribed cylinder,
the MuJoCo slider ranges, the loop's stroke check, results round-trip."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

import lindelta as ld
from lindelta import _kernels as K
from lindelta import kinematics as kin
from lindelta.cli import main
from lindelta.config import Experiment, run_experiment
from lindelta.errors import ConfigError, ParameterError
from lindelta.params import PACK, PACK_FIELDS
from lindelta.workspace import analyse, check_run, evaluate_points, inscribed_cylinder, \
    joint_ranges

ROOT = Path(__file__).resolve().parents[1]
PRINTER = ld.RobotParams(a=0.12, c=0.02, d=0.03, L=0.25, z_min=0.25, z_max=0.45, m_p=0.1,
                         m_s=0.15, m_l=0.02, gravity=(0, 0, -9.81), rod_radius=0.003,
                         parallelogram_width=0.04)
#: rail 2 has a higher bottom stop than rails 1 and 3 (a shorter carriage
#: travel at the bottom), rail 3 a lower top stop
PER_RAIL = PRINTER.replace(q_min=[0.0, 0.06, 0.0], q_max=[0.44, 0.44, 0.2])
#: a point near rail 2: q = (0.0716, 0.0513, 0.0702) m, only rail 2 below 0.06
NEAR_RAIL_2 = np.array([0.04, -0.02, 0.3])


def test_the_kernels_read_the_packed_layout():
    assert [K._QMIN, K._QMAX] == [PACK["q_min1"], PACK["q_max1"]]
    assert PACK_FIELDS[K._QMIN:K._QMIN + 3] == ("q_min1", "q_min2", "q_min3")
    assert PACK_FIELDS[K._QMAX:K._QMAX + 3] == ("q_max1", "q_max2", "q_max3")
    assert [K._IMIN, K._IMAX, K._SKEW] == [PACK["incline_min"], PACK["incline_max"],
                                           PACK["skew_max"]]
    assert [K._A, K._C, K._D, K._W, K._RODR, K._RAILR] == [
        PACK[n] for n in ("a", "c", "d", "w", "rod_radius", "rail_radius")]
    assert K._RAILR == len(PACK_FIELDS) - 1
    np.testing.assert_array_equal(PER_RAIL.packed_workspace[K._QMIN:K._QMAX + 3],
                                  [0.0, 0.06, 0.0, 0.44, 0.44, 0.2])
    # not given: -inf / +inf on every rail
    np.testing.assert_array_equal(PRINTER.packed_workspace[K._QMIN:K._QMAX + 3],
                                  [-np.inf] * 3 + [np.inf] * 3)


def test_one_value_or_three_and_messages_that_name_the_rail():
    assert PRINTER.replace(q_min=0.05).q_min == 0.05            # a float stays a float
    r = PRINTER.replace(q_min=np.array([0.0, 0.06, 0.0]))
    assert r.q_min == (0.0, 0.06, 0.0) and r.q_min_rails == (0.0, 0.06, 0.0)
    assert r.q_max is None and r.q_max_rails == (math.inf,) * 3
    assert PRINTER.replace(q_max=0.3).q_max_rails == (0.3, 0.3, 0.3)
    assert PER_RAIL.to_dict()["q_min"] == [0.0, 0.06, 0.0]
    assert ld.RobotParams(**{k: tuple(v) if isinstance(v, list) else v
                             for k, v in PER_RAIL.to_dict().items()}) == PER_RAIL
    with pytest.raises(ParameterError, match=r"q_min\[2\] = 0.3 >= q_max\[2\] = 0.2 on rail 3") \
            as info:
        PRINTER.replace(q_min=[0.0, 0.0, 0.3], q_max=[0.4, 0.4, 0.2])
    assert info.value.keys == ("q_min", "q_max")
    with pytest.raises(ParameterError, match=r"q_min\[1\] = 0.5 >= q_max = 0.4 on rail 2"):
        PRINTER.replace(q_min=[0.0, 0.5, 0.0], q_max=0.4)
    with pytest.raises(ParameterError, match=r"need q_min < q_max \(rail stroke\), got "
                                             r"q_min=0.5, q_max=0.4"):
        PRINTER.replace(q_min=0.5, q_max=0.4)
    with pytest.raises(ParameterError, match="one number .every rail. or a list of 3.*got 2"):
        PRINTER.replace(q_min=[0.0, 0.1])
    with pytest.raises(ParameterError, match=r"q_max\[1\] must be finite"):
        PRINTER.replace(q_max=[0.4, math.inf, 0.4])
    with pytest.raises(ParameterError, match=r"q_min must be None, a number or a list"):
        PRINTER.replace(q_min="0.1")
    with pytest.raises(ParameterError, match=r"q_max\[0\] = 4000.0 is beyond 1e6|SI units"):
        PRINTER.replace(q_max=[4e6, 0.4, 0.4])


def test_the_point_check_names_the_rail_whose_stroke_binds():
    q = kin.inverse(PRINTER, NEAR_RAIL_2)
    assert q[1] < 0.06 < min(q[0], q[2])
    chk = kin.check_point(PER_RAIL, NEAR_RAIL_2)
    assert not chk.ok
    assert "carriage 2" in chk.reason and "rail 2's q_min = 0.06 m (q_min[1])" in chk.reason
    code, i, j, val, _ = K.check_one(PER_RAIL.packed_workspace, NEAR_RAIL_2, 100.0, 1e-12)
    assert (code, i, j) == (K.PATH_STROKE, 1, 0) and val == pytest.approx(q[1], abs=1e-15)
    # the same bottom stop on rails 1 and 3 only: the point is fine
    assert kin.check_point(PRINTER.replace(q_min=[0.06, 0.0, 0.06]), NEAR_RAIL_2).ok
    # rail 3's top stop: away from rail 3 (towards -Y) its carriage climbs above 0.2 m
    top = np.array([0.0, -0.05, 0.43])
    q = kin.inverse(PRINTER, top)                       # (0.188, 0.188, 0.211) m
    assert q[2] > 0.2 > max(q[0], q[1])
    chk = kin.check_point(PER_RAIL, top)
    assert "carriage 3" in chk.reason and "rail 3's q_max = 0.2 m (q_max[2])" in chk.reason


def test_check_agrees_with_inverse_kinematics_rail_by_rail():
    """On random points within z and reach, the compiled check calls a point a
    stroke failure exactly where numpy's IK puts a carriage outside its own
    rail's stroke; the fast map kernel agrees with the check."""
    rng = np.random.default_rng(11)
    P = np.column_stack([rng.uniform(-0.12, 0.12, 20000), rng.uniform(-0.12, 0.12, 20000),
                         rng.uniform(0.25, 0.45, 20000)])
    lo, hi = np.array([0.05, 0.06, 0.04]), np.array([0.2, 0.22, 0.18])
    robot = PRINTER.replace(q_min=lo.tolist(), q_max=hi.tolist())
    codes, _ = K.classify_points(robot.packed_workspace, P, 100.0)
    R, L = PRINTER.R, PRINTER.L
    s2 = L ** 2 - ((P[:, None, :2] - R * PRINTER.e[None, :, :2]) ** 2).sum(axis=2)
    reach = (s2 > 0).all(axis=1)
    q = P[:, 2:3] - np.sqrt(np.where(s2 > 0, s2, np.nan))
    out = ((q < lo) | (q > hi)).any(axis=1)
    assert reach.sum() > 15000 and (reach & out).sum() > 2000
    np.testing.assert_array_equal(codes[reach] == K.PATH_STROKE, out[reach])
    # each rail's own limit binds somewhere among them
    for i in range(3):
        assert ((q[:, i] < lo[i]) | (q[:, i] > hi[i]))[reach].sum() > 100, i
    fast, _, _, _ = evaluate_points(robot, P)
    np.testing.assert_array_equal(fast, codes)


def test_the_inscribed_cylinder_keeps_rail_3_below_its_top_stop():
    """Closed form: on a cylinder of radius r about the axis, carriage i is
    highest at the point farthest from R e_i, q = z - sqrt(L^2 - (R + r)^2);
    so rail 3's top stop caps the cylinder at z = q_max3 + sqrt(L^2 - (R + r)^2)."""
    robot = PRINTER.replace(q_max=[0.44, 0.44, 0.2])
    cyl = inscribed_cylinder(robot, n_z=81)
    r = cyl["radius_m"]
    z_cap = 0.2 + math.sqrt(robot.L ** 2 - (robot.R + r) ** 2)
    dz = (robot.z_max - robot.z_min) / 80
    assert cyl["z_high_m"] <= z_cap + 1e-9 and cyl["z_high_m"] > z_cap - dz - 1e-9
    # the same top stop on every rail gives the same height (the disc is round):
    # only rail 3 binds, so a 0.2 m stop on rails 1, 2 changes nothing
    cyl_all = inscribed_cylinder(PRINTER.replace(q_max=0.2), n_z=81)
    assert cyl_all["z_high_m"] == cyl["z_high_m"] and cyl_all["radius_m"] == pytest.approx(r)
    # a top stop on rails 1 and 2 only caps it too, below the cylinder without a stroke
    free = inscribed_cylinder(PRINTER, n_z=81)
    only12 = inscribed_cylinder(PRINTER.replace(q_max=[0.2, 0.2, 1.0]), n_z=81)
    assert only12["z_high_m"] < free["z_high_m"]


def test_joint_ranges_and_the_mujoco_sliders_take_each_rails_stroke():
    q_range, _, _, _ = joint_ranges(PER_RAIL)
    np.testing.assert_array_equal(q_range, [[0.0, 0.44], [0.06, 0.44], [0.0, 0.2]])
    # one stop given, the other derived, per rail
    q_range, _, _, _ = joint_ranges(PRINTER.replace(q_min=[0.0, 0.06, 0.0]))
    np.testing.assert_array_equal(q_range[:, 0], [0.0, 0.06, 0.0])
    assert (q_range[:, 1] == q_range[0, 1]).all() and q_range[0, 1] > 0.2
    import mujoco

    plant = ld.plants.make_plant("mujoco", PRINTER.replace(q_min=[0.0, 0.06, 0.0], q_max=0.44))
    m = plant.model
    rng_ = [m.jnt_range[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"slide{i + 1}")]
            for i in range(3)]
    np.testing.assert_array_equal(rng_, [[0.0, 0.44], [0.06, 0.44], [0.0, 0.44]])
    np.testing.assert_array_equal(plant.q_range, rng_)
    assert plant.settings()["slider_range_m"] == [[0.0, 0.44], [0.06, 0.44], [0.0, 0.44]]
    # a start below rail 2's stop is refused naming it
    with pytest.raises(ld.errors.WorkspaceError, match="slider range of rail 2"):
        plant.reset(np.array([0.07, 0.05, 0.07]), np.zeros(3))


class _Off:
    """No force: with gravity along the rails the carriages fall."""

    def __call__(self, t, q, qd, ref):
        return np.zeros(3)

    def reset(self):
        pass


def _fall(robot):
    return ld.simulate(ld.RigidRodPlant(robot), _Off(), ld.Hold(point=(0.0, 0.0, 0.35)), 0.5,
                       start=[0.0, 0.0, 0.35], on_failure="return", max_tracking_error=np.inf)


def test_a_rigid_rod_run_stops_at_the_rail_whose_stroke_it_leaves():
    q0 = kin.inverse(PRINTER, [0.0, 0.0, 0.35])          # 0.110 m on every rail
    res = _fall(PRINTER.replace(q_min=[0.0, 0.08, 0.0]))
    assert not res.complete and res.meta["status"] == "stroke", res.message
    assert "slider 2 left its stroke" in res.message and "[0.08, inf]" in res.message
    assert res.q[:, 1].min() >= 0.08 and res.q[:, [0, 2]].min() > 0.08 - 0.01
    # a free fall of q0 - 0.08 = 0.030 m, slowed a little by the rods
    assert res.t[-1] == pytest.approx(math.sqrt(2 * (q0[1] - 0.08) / 9.81), rel=0.5)
    # rail 3's stop instead: slider 3 named
    res3 = _fall(PRINTER.replace(q_min=[0.0, 0.0, 0.09]))
    assert "slider 3 left its stroke" in res3.message and res3.t[-1] < res.t[-1] * 1.5
    # check_run on the finished run names the same carriage
    full = _fall(PRINTER)
    msg = check_run(PRINTER.replace(q_min=[0.0, 0.08, 0.0]), full)
    assert "carriage 2" in msg and "rail 2's stroke [0.08, inf]" in msg


def test_one_value_and_three_equal_values_give_identical_results():
    a, b = PRINTER.replace(q_min=0.08, q_max=0.3), PRINTER.replace(q_min=[0.08] * 3,
                                                                     q_max=(0.3, 0.3, 0.3))
    np.testing.assert_array_equal(a.packed_workspace, b.packed_workspace)
    ra, rb = _fall(a), _fall(b)
    assert ra.message == rb.message and ra.meta["status"] == rb.meta["status"] == "stroke"
    for name in ("t", "q", "qd", "p", "f"):
        np.testing.assert_array_equal(getattr(ra, name), getattr(rb, name))
    ma, mb = analyse(a, 20_000), analyse(b, 20_000)
    np.testing.assert_array_equal(ma.codes, mb.codes)
    assert json.dumps(ma.summary["cylinder"]) == json.dumps(mb.summary["cylinder"])
    assert ma.summary["volume_m3"] == mb.summary["volume_m3"]
    np.testing.assert_array_equal(joint_ranges(a)[0], joint_ranges(b)[0])


def _printer_config(q_min, q_max):
    return {"robot": {**{k: v for k, v in PRINTER.to_dict().items()}, "q_min": q_min,
                      "q_max": q_max},
            "trajectory": {"type": "hold", "point": [0.0, 0.0, 0.35]},
            "controller": {"type": "ctc", "model": "rigid-rod", "kp": 400.0, "kv": 40.0},
            "plant": {"type": "rigid-rod"},
            "simulation": {"duration": 0.2, "start": [0.02, 0.0, 0.35]}}


def test_a_config_file_takes_three_values_and_reruns_from_results(tmp_path):
    exp = Experiment.from_dict(_printer_config([0.0, 0.06, 0.0], [0.44, 0.44, 0.3]))
    assert exp.robot.q_min == (0.0, 0.06, 0.0)
    res = run_experiment(exp)
    assert res.complete
    # the resolved config (what results.json records) holds the lists and reruns identically
    cfg = json.loads(json.dumps(exp.resolved))
    assert cfg["robot"]["q_min"] == [0.0, 0.06, 0.0] and cfg["robot"]["q_max"] == [0.44, 0.44, 0.3]
    again = run_experiment(Experiment.from_dict(cfg, source="results.json"))
    np.testing.assert_array_equal(again.q, res.q)
    # the scalar form still works, and equal values run identically
    one = run_experiment(Experiment.from_dict(_printer_config(0.0, 0.44)))
    three = run_experiment(Experiment.from_dict(_printer_config([0.0] * 3, [0.44] * 3)))
    np.testing.assert_array_equal(one.q, three.q)
    # bad values name the file, the table, the key and the rail
    with pytest.raises(ConfigError, match=r"\[robot\] q_min, q_max: .*q_min\[2\] = 0.3 >= "
                                          r"q_max = 0.2 on rail 3"):
        Experiment.from_dict(_printer_config([0.0, 0.0, 0.3], 0.2), source="my.toml")
    with pytest.raises(ConfigError, match=r"\[robot\] q_min: .*list of 3"):
        Experiment.from_dict(_printer_config([0.0, 0.1], 0.44), source="my.toml")
    # a start point below rail 2's stop is refused naming the rail
    bad = _printer_config([0.0, 0.06, 0.0], 0.44)
    bad["simulation"]["start"] = NEAR_RAIL_2.tolist()
    with pytest.raises(ConfigError, match=r"\[simulation\] start.*rail 2's q_min"):
        Experiment.from_dict(bad, source="my.toml")


def test_workspace_command_on_the_printer_with_a_stroke_per_rail(tmp_path, capsys):
    text = (ROOT / "examples" / "printer_delta.toml").read_text()
    assert "q_max = 0.34 " in text
    cfg = tmp_path / "printer_rails.toml"
    cfg.write_text(text.replace("q_max = 0.34 ", "q_max = [0.34, 0.34, 0.2] "))
    out = tmp_path / "ws"
    assert main(["workspace", str(cfg), "--out", str(out), "--points", "20000"]) == 0
    doc = json.loads((out / "workspace.json").read_text())
    assert doc["robot"]["q_max"] == [0.34, 0.34, 0.2]
    assert doc["workspace"]["excluded"].get("rail stroke", 0) > 0
    ref = tmp_path / "ws_ref"
    assert main(["workspace", str(ROOT / "examples" / "printer_delta.toml"), "--out", str(ref),
                 "--points", "20000"]) == 0
    doc_ref = json.loads((ref / "workspace.json").read_text())
    # rail 3's lower top stop takes volume and cylinder height away
    assert doc["workspace"]["volume_m3"] < doc_ref["workspace"]["volume_m3"]
    assert doc["workspace"]["cylinder"]["z_high_m"] < doc_ref["workspace"]["cylinder"]["z_high_m"]
    capsys.readouterr()


def test_on_mujoco_the_same_fall_ends_at_that_rails_joint_range():
    """The MuJoCo slider of rail 2 alone has the higher stop: the run ends
    there, naming slider 2, when the rigid-rod run leaves the stroke."""
    robot = PRINTER.replace(q_min=[0.0, 0.08, 0.0])
    rigid = _fall(robot)
    res = ld.simulate(ld.plants.make_plant("mujoco", robot), _Off(),
                      ld.Hold(point=(0.0, 0.0, 0.35)), 0.5, start=[0.0, 0.0, 0.35],
                      on_failure="return", max_tracking_error=np.inf)
    assert not res.complete and "slider 2" in res.message, res.message
    assert res.meta["status"] in ("joint-limit", "stroke")
    assert abs(res.t[-1] - rigid.t[-1]) <= 0.003          # measured 0.078 s and 0.078 s
    assert res.q[-1, 1] == pytest.approx(0.08, abs=1e-3)
