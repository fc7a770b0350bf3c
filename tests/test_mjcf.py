"""The MjSpec MJCF builder: equal to the string builder without errors, and
with geometric errors its assembled MuJoCo model agrees with the error-model
forward kinematics."""

import mujoco
import numpy as np
import pytest

import lindelta as ld
from lindelta import kinematics as kin
from lindelta.geometry import Geometry, GeometryErrors
from lindelta.errors import ParameterError
from lindelta.plants.mjcf import assemble as assemble_closed_form
from lindelta.plants.mjcf import build_mjcf, build_spec
from lindelta.plants.mujoco import build_mjcf as build_mjcf_old

PRINTER = ld.RobotParams(a=0.12, c=0.02, d=0.03, L=0.25, z_min=0.25, z_max=0.45, m_p=0.1,
                         m_s=0.15, m_l=0.02, gravity=(0, 0, -9.81), rod_radius=0.003,
                         parallelogram_width=0.04)
ROBOTS = [pytest.param(ld.RobotParams(), id="paper"), pytest.param(PRINTER, id="printer")]

FIELDS = ("qpos0", "body_mass", "body_inertia", "body_pos", "body_quat", "body_ipos",
          "body_iquat", "body_parentid", "jnt_type", "jnt_axis", "jnt_pos", "jnt_range",
          "jnt_limited", "jnt_bodyid", "dof_damping", "dof_frictionloss", "eq_type", "eq_data",
          "eq_solref", "eq_solimp", "eq_obj1id", "eq_obj2id", "site_pos", "site_bodyid",
          "actuator_gear", "actuator_ctrlrange", "actuator_ctrllimited", "actuator_gainprm",
          "actuator_biasprm", "actuator_trnid", "geom_contype", "geom_conaffinity")
OBJECTS = ((mujoco.mjtObj.mjOBJ_BODY, "nbody"), (mujoco.mjtObj.mjOBJ_JOINT, "njnt"),
           (mujoco.mjtObj.mjOBJ_SITE, "nsite"), (mujoco.mjtObj.mjOBJ_ACTUATOR, "nu"),
           (mujoco.mjtObj.mjOBJ_EQUALITY, "neq"))


def _names(m, obj, count):
    return [mujoco.mj_id2name(m, obj, k) for k in range(getattr(m, count))]


@pytest.mark.parametrize("robot", ROBOTS)
def test_zero_errors_same_model_as_string_builder(robot):
    opts = dict(timestep=5e-4, integrator="implicitfast", viscous=(0.1, 0.2, 0.3), coulomb=0.05,
                solref=(0.002, 1.0), ctrlrange=250.0, hinge_margin_deg=4.0)
    m_old = mujoco.MjModel.from_xml_string(build_mjcf_old(robot, **opts))
    m_new = mujoco.MjModel.from_xml_string(build_mjcf(robot, **opts))
    for f in FIELDS:
        a, b = getattr(m_old, f), getattr(m_new, f)
        assert a.shape == b.shape, f
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12, err_msg=f)
    for obj, count in OBJECTS:
        assert _names(m_new, obj, count) == _names(m_old, obj, count)
    for f in ("timestep", "integrator", "disableflags", "gravity"):
        np.testing.assert_array_equal(getattr(m_new.opt, f), getattr(m_old.opt, f))
    assert (m_new.nq, m_new.nv, m_new.neq) == (m_old.nq, m_old.nv, m_old.neq) == (22, 21, 6)  # 3 sliders, 12 hinges, a free joint


def assemble(m, q, tol=1e-13, max_iter=50):
    """Close the mechanism with MuJoCo's own kinematics: sliders held at q,
    Gauss-Newton on the 18 rod-end gaps (site Jacobians, mj_jacSite) over the
    hinge and platform coordinates, from the model's reference pose."""
    d = mujoco.MjData(m)
    jid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)  # noqa: E731
    sid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n)  # noqa: E731
    qa = [m.jnt_qposadr[jid(f"slide{i}")] for i in (1, 2, 3)]
    va = [m.jnt_dofadr[jid(f"slide{i}")] for i in (1, 2, 3)]
    free = np.setdiff1d(np.arange(m.nv), va)
    tags = [f"{i}{ab}" for i in (1, 2, 3) for ab in "ab"]
    s1 = [sid(f"rod{t}_end") for t in tags]
    s2 = [sid(f"plat{t}") for t in tags]
    d.qpos[:] = m.qpos0
    d.qpos[qa] = q
    ja, jb = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    for _ in range(max_iter):
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        r = np.concatenate([d.site_xpos[a] - d.site_xpos[b] for a, b in zip(s1, s2)])
        if np.abs(r).max() < tol:
            break
        J = []
        for a, b in zip(s1, s2):
            mujoco.mj_jacSite(m, d, ja, None, a)
            mujoco.mj_jacSite(m, d, jb, None, b)
            J.append(ja - jb)
        J = np.vstack(J)[:, free]
        dv = np.zeros(m.nv)
        dv[free] = -np.linalg.lstsq(J, r, rcond=None)[0]
        mujoco.mj_integratePos(m, d.qpos, dv, 1.0)
    pq = m.jnt_qposadr[jid("platform_free")]
    return d.qpos[pq:pq + 3].copy(), d.qpos[pq + 3:pq + 7].copy(), float(np.abs(r).max())


@pytest.mark.parametrize("robot,seed", [(ld.RobotParams(), 0), (PRINTER, 1)],
                         ids=["paper", "printer"])
def test_errors_assembled_model_matches_error_fk(robot, seed):
    rng = np.random.default_rng(seed)
    err = GeometryErrors.random(rng, 1e-3, 0.5)
    spec, info = build_spec(robot, geometry_errors=err)
    m = spec.compile()
    geom = Geometry(robot, err)
    # the text route loads to the same model
    m_txt = mujoco.MjModel.from_xml_string(build_mjcf(robot, geometry_errors=err))
    np.testing.assert_allclose(m_txt.body_pos, m.body_pos, atol=1e-12)
    np.testing.assert_allclose(m_txt.jnt_axis, m.jnt_axis, atol=1e-12)
    # rail axes are the tilted u_i, rods per limb L + dL_i
    jid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)  # noqa: E731
    for i in range(3):
        np.testing.assert_allclose(m.jnt_axis[jid(f"slide{i + 1}")], geom.u[i], atol=1e-12)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "rod2b_end")
    assert m.site_pos[sid][2] == pytest.approx(robot.L + err.dL[1], abs=1e-15)
    pts = np.array([[0.0, 0.0, 0.5 * (robot.z_min + robot.z_max)],
                    [0.03, -0.02, robot.z_min + 0.01], [-0.04, 0.03, robot.z_max - 0.01]])
    for p_target in pts:
        q = kin.inverse(robot, p_target)         # commanded sliders
        p_mj, quat, gap = assemble(m, q)
        assert gap < 1e-12
        p_model = geom.forward(q)
        assert np.abs(p_mj - p_model).max() < 1e-7
        # the errors are visible: the platform is not where the nominal robot puts it
        assert np.abs(p_model - p_target).max() > 1e-5
        # parallelograms: the platform does not rotate
        assert 2 * np.arccos(min(1.0, abs(quat[0]))) < 1e-9
        # the closed-form assembly (for a plant's reset) closes every rod
        d = mujoco.MjData(m)
        p_cf = assemble_closed_form(m, d, info, q)
        assert np.abs(p_cf - p_mj).max() < 1e-12
        gaps = [np.linalg.norm(d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE,
                                                             f"rod{t}_end")]
                               - d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE,
                                                               f"plat{t}")])
                for t in ("1a", "1b", "2a", "2b", "3a", "3b")]
        assert max(gaps) < 1e-12


def test_builder_refuses_bad_errors():
    with pytest.raises(ParameterError, match="geometry_errors"):
        build_mjcf(PRINTER, geometry_errors={"dL": (0, 0, 0)})
    with pytest.raises(ParameterError, match="exceeds"):
        GeometryErrors(dL=(1.0, 0.0, 0.0))
