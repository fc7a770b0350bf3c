"""The physical workspace (issue 11, item 1): rail stroke, universal-joint
ranges, rail clearance and units, one definition for the check, the compiled
path check and the MuJoCo plant's joint ranges."""

import math

import numpy as np
import pytest

import lindelta as ld
from lindelta import _kernels as K
from lindelta import kinematics as kin
from lindelta.errors import ParameterError, WorkspaceError
from lindelta.trajectories import check_trajectory
from lindelta.workspace import check_run, joint_ranges

PRINTER = ld.RobotParams(a=0.12, c=0.02, d=0.03, L=0.25, z_min=0.25, z_max=0.45, m_p=0.1,
                         m_s=0.15, m_l=0.02, gravity=(0, 0, -9.81), rod_radius=0.003,
                         parallelogram_width=0.04)
PAPER = ld.RobotParams.paper()


def _edge(robot, direction, z, r_max=0.4):
    """Largest r with p = r u + z e_z in the workspace along the ray (first exit)."""
    u = np.array([math.cos(direction), math.sin(direction), 0.0])
    rs = np.linspace(0.0, r_max, 4001)
    ok = kin.in_workspace(robot, rs[:, None] * u + np.array([0, 0, z]))
    k = int(np.argmin(ok)) if not ok.all() else rs.size
    return rs[k - 1], u


def test_printer_point_of_the_issue_is_refused_naming_the_limit():
    chk = kin.check_point(PRINTER, [0.0, 0.2, 0.4])
    assert not chk.ok
    assert "rail 3" in chk.reason and "limb 3" in chk.reason and "rail clearance" in chk.reason
    with pytest.raises(WorkspaceError, match="rail clearance"):
        ld.simulate(ld.plants.make_plant("rigid-rod", PRINTER),
                    ld.ComputedTorque(ld.RigidRodModel(PRINTER), kp=400, kv=40),
                    ld.Hold((0.0, 0.2, 0.4)), duration=0.1, start=np.array([0, 0, 0.35]))


@pytest.mark.parametrize("direction_deg", [90.0, -90.0])
def test_points_at_the_edge_of_the_check_are_reached_on_both_plants(direction_deg):
    """Just inside the boundary the check draws (towards rail 3 the platform
    meets the rail; away from it a rod nearly horizontal, cond(J) ~ 12, beyond
    the old MuJoCo disc of cond <= 10), both plants hold the point to 1e-4 m."""
    r, u = _edge(PRINTER, math.radians(direction_deg), 0.4)
    target = 0.995 * r * u + np.array([0, 0, 0.4])
    assert kin.check_point(PRINTER, target).ok
    for name in ("rigid-rod", "mujoco"):
        res = ld.simulate(ld.plants.make_plant(name, PRINTER),
                          ld.ComputedTorque(ld.RigidRodModel(PRINTER), kp=400, kv=40),
                          ld.Hold(tuple(target)), duration=1.5, start=np.array([0, 0, 0.35]))
        assert res.complete
        err = np.abs(res.p[-1] - target).max()
        assert err < 1e-4, (name, target, res.p[-1])


def test_helix_beyond_the_rails_is_refused():
    """The issue's helix of radius 0.15 m on rails at 0.12 m."""
    helix = ld.Helix(r0=0.15, z0=0.3, v=0.01)
    with pytest.raises(WorkspaceError, match="rail"):
        check_trajectory(PRINTER, helix, 3.0)
    check_trajectory(PAPER, ld.Helix.paper(), 10.0)  # the paper's helix still passes


def test_stroke_limits_refuse_and_name_the_bound():
    robot = PRINTER.replace(q_min=0.05, q_max=0.2)
    p_hi = np.array([0.0, 0.0, 0.45])   # q = 0.45 - sqrt(L^2 - R^2) = 0.21 m
    chk = kin.check_point(robot, p_hi)
    assert not chk.ok and "q_max = 0.2" in chk.reason and "carriage 1" in chk.reason
    q = kin.inverse(robot, p_hi)
    assert np.isclose(q[0], 0.45 - math.sqrt(0.25 ** 2 - robot.R ** 2))
    assert kin.check_point(robot, [0.0, 0.0, 0.42]).ok
    assert not kin.check_point(PRINTER.replace(q_min=0.2), [0.0, 0.0, 0.3]).ok
    # the MuJoCo sliders stop exactly at the stroke
    q_range, _, _, _ = joint_ranges(robot)
    assert q_range.tolist() == [[0.05, 0.2]] * 3      # (rail, lower / upper)
    with pytest.raises(ParameterError, match="q_min < q_max"):
        PRINTER.replace(q_min=0.3, q_max=0.2)


def test_joint_angles_against_an_independent_formula_and_the_limits():
    rng = np.random.default_rng(3)
    P = np.column_stack([rng.uniform(-0.08, 0.08, 200), rng.uniform(-0.08, 0.08, 200),
                         rng.uniform(0.26, 0.44, 200)])
    q = kin.inverse(PRINTER, P)
    for k in range(0, 200, 7):
        for i in range(3):
            inc, skew = K.joint_angles(PRINTER.packed, P[k], q[k], i)
            # rod from the carriage joint C_i to the platform joint D_i
            e = PRINTER.e[i]
            C = (PRINTER.a - PRINTER.c) * e + np.array([0, 0, q[k, i]])
            D = P[k] + PRINTER.d * e
            rod = D - C
            assert np.isclose(np.linalg.norm(rod), PRINTER.L)
            t = np.cross([0, 0, 1.0], e)
            in_plane = rod - (rod @ t) * t       # projection on the radial plane
            ang = math.acos(in_plane[2] / np.linalg.norm(in_plane))
            assert np.isclose(abs(inc), ang, atol=1e-12)
            assert np.sign(inc) == np.sign(-(rod @ e)) or abs(inc) < 1e-12
            assert np.isclose(skew, math.asin(rod @ t / PRINTER.L), atol=1e-12)
    # a tight incline range refuses the centre of the printer (incline 16.3 deg)
    inc0 = math.degrees(math.asin(PRINTER.R / PRINTER.L))
    tight = PRINTER.replace(joint_incline_max_deg=inc0 - 0.5)
    chk = kin.check_point(tight, [0, 0, 0.4])
    assert not chk.ok and "joint_incline_max_deg" in chk.reason
    assert kin.check_point(PRINTER.replace(joint_incline_max_deg=inc0 + 0.5), [0, 0, 0.4]).ok
    skewed = PRINTER.replace(joint_skew_max_deg=5.0)
    assert not kin.check_point(skewed, [0.0, 0.06, 0.4]).ok
    assert "joint_skew_max_deg" in kin.check_point(skewed, [0.0, 0.06, 0.4]).reason


def test_mujoco_hinge_ranges_hold_every_accepted_point():
    """The MuJoCo model's hinge ranges, read back from the compiled model, hold
    the hinge angles (computed with the plant's own frame math) of accepted
    points; and a range equal to the limits means the box edges are the limits."""
    import mujoco

    from lindelta.plants import mujoco as M

    robot = PRINTER.replace(joint_incline_min_deg=-20.0, joint_incline_max_deg=60.0,
                            joint_skew_max_deg=30.0, q_min=-0.05, q_max=0.3)
    model = mujoco.MjModel.from_xml_string(M.build_mjcf(robot))
    rng = np.random.default_rng(0)
    P = np.column_stack([rng.uniform(-0.2, 0.2, 4000), rng.uniform(-0.2, 0.2, 4000),
                         rng.uniform(0.25, 0.45, 4000)])
    P = P[kin.in_workspace(robot, P)]
    assert P.shape[0] > 300
    _, _, p0, q0 = joint_ranges(robot)
    R0 = M._rod_rest_frames(robot, p0, q0)
    for i in range(3):
        r1 = model.jnt_range[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"rod{i + 1}a_u1")]
        r2 = model.jnt_range[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"rod{i + 1}a_u2")]
        assert np.isclose(r2[1], math.radians(30.0)) and np.isclose(r1[1] - r1[0], math.radians(80))
        for p in P[::5]:
            q = kin.inverse(robot, p)
            l = (p - robot.R * robot.e[i] - q[i] * np.array([0, 0, 1.0])) / robot.L
            th1, th2, _ = M._hinge_angles(R0[i], l)
            assert r1[0] - 1e-12 <= th1 <= r1[1] + 1e-12
            assert r2[0] - 1e-12 <= th2 <= r2[1] + 1e-12
    s = model.jnt_range[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "slide1")]
    assert s.tolist() == [-0.05, 0.3]


def _rail_clearance_brute(robot, p, n=2001):
    """Smallest distance of the rods to the rail axes, sampled along the rods,
    and whether a rail axis lies between the two rods of a limb (by the sign
    of its offset along t_i at the matching point of the limb's mid-line)."""
    q = kin.inverse(robot, p)
    w = robot.parallelogram_width
    s = np.linspace(0, 1, n)[:, None]
    worst = np.inf
    for i in range(3):
        e = robot.e[i]
        t = np.cross([0, 0, 1.0], e)
        C = (robot.a - robot.c) * e + np.array([0, 0, q[i]])
        D = p + robot.d * e
        for sg in (-1, 1):
            pts = C + sg * w / 2 * t + s * (D - C)
            for j in range(3):
                A = robot.a * robot.e[j]
                dist = np.hypot(pts[:, 0] - A[0], pts[:, 1] - A[1]).min()
                if j == i:
                    start = math.hypot(*(C + sg * w / 2 * t - A)[:2])
                    if dist >= min(start, robot.rod_radius + robot.rail_radius) * (1 - 1e-6):
                        continue
                worst = min(worst, dist - (robot.rod_radius + robot.rail_radius))
    return worst


def test_rail_clearance_against_sampled_rods():
    robot = PRINTER.replace(rail_radius=0.01)
    rng = np.random.default_rng(1)
    P = np.column_stack([rng.uniform(-0.12, 0.12, 800), rng.uniform(-0.12, 0.12, 800),
                         np.full(800, 0.4)])
    tol = 7e-5  # sampling the rods every L / 2000 overestimates a distance by <= L / 4000
    n_rod = 0
    for p in P:
        code, i, j, val, _ = K.check_one(robot.packed_workspace, p, 1e12, 1e-12)
        if code in (K.PATH_UNREACHABLE, K.PATH_PLATFORM_RAIL, K.PATH_RAIL_BETWEEN):
            continue
        worst = _rail_clearance_brute(robot, p)
        if code == K.PATH_ROD_RAIL:
            n_rod += 1
            assert worst < tol, (p, worst)
            assert 0 < val <= -worst + tol  # the first failing rod, not always the worst
        elif code == K.PATH_OK or code in (K.PATH_SINGULAR, K.PATH_INCLINE, K.PATH_SKEW):
            if code == K.PATH_OK:
                assert worst > -1e-9, (p, worst)  # sampling can only overestimate
    assert n_rod > 5


def test_units_are_checked():
    with pytest.raises(ParameterError, match="SI units"):
        ld.RobotParams(a=120.0, c=20.0, d=30.0, L=250.0, z_min=250.0, z_max=450.0)
    chk = kin.check_point(PAPER, [0.0, 0.0, 40.0])
    assert not chk.ok and "SI units" in chk.reason
    with pytest.raises(ParameterError, match="inside the platform"):
        PRINTER.replace(d=0.13, c=0.0)
    with pytest.raises(ParameterError, match="inside the platform"):
        PRINTER.replace(rail_radius=0.095)


def test_compiled_path_check_agrees_with_check_point():
    robot = PRINTER.replace(q_min=0.0, q_max=0.25, rail_radius=0.008,
                            joint_incline_max_deg=70.0, joint_skew_max_deg=40.0)
    rng = np.random.default_rng(2)
    P = np.column_stack([rng.uniform(-0.2, 0.2, 2000), rng.uniform(-0.2, 0.2, 2000),
                         rng.uniform(0.2, 0.5, 2000)])
    mask = kin.in_workspace(robot, P)
    ref = np.array([kin.check_point(robot, p).ok for p in P])
    assert (mask == ref).all()
    codes, _ = K.classify_points(robot.packed_workspace, P, 100.0)
    seen = set(np.unique(codes).tolist())
    for c in (K.PATH_OK, K.PATH_Z_LIMITS, K.PATH_STROKE, K.PATH_UNREACHABLE, K.PATH_ROD_RAIL):
        assert c in seen, c
    k_first = int(np.argmin(mask))
    k, code, _ = K.check_path(robot.packed_workspace, P, 100.0, 1e-12)
    assert k == k_first and code == codes[k_first]


def test_check_run_names_the_limit():
    robot = PRINTER.replace(q_max=0.2)

    class Run:
        t = np.array([0.0, 0.1, 0.2])
        p = np.array([[0, 0, 0.4], [0, 0, 0.4], [0, 0, 0.4]])
        q = kin.inverse(robot, p)
    assert check_run(robot, Run) is None
    Run.q = Run.q.copy()
    Run.q[2, 1] = 0.21
    msg = check_run(robot, Run)
    assert "t = 0.2" in msg and "carriage 2" in msg
    Run.p = np.array([[0, 0, 0.4], [0, 0.2, 0.4], [0, 0, 0.4]])
    assert "t = 0.1" in check_run(robot, Run) and "rail" in check_run(robot, Run)
