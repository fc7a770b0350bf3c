"""MJCF builder on ``mujoco.MjSpec``, with geometric errors.

The same model as :func:`lindelta.plants.mujoco.build_mjcf` (same bodies,
joints, sites, equalities, actuators and options; ``docs/mujoco.md``), built
through MuJoCo's model-editing API instead of string formatting, and
optionally with the errors of :class:`lindelta.calibration.GeometryErrors`
(``docs/calibration.md``):

* slider i moves along the tilted unit rail direction ``u_i`` through
  ``A_i = (a + da_i) e(theta_i + dtheta_i)`` at z = 0, its ``qpos`` the
  commanded slider coordinate ``q_i`` (the carriage is at
  ``A_i + (q_i + dq0_i) u_i``);
* the carriage and platform joints keep their nominal offsets ``-c e_i`` and
  ``d e_i`` (the parallelograms stay parallelograms), the two rods of limb i
  have length ``L + dL_i``;
* the reference pose is the nominal one in commanded sliders, q0 = IK(p0),
  and the platform at the forward kinematics of q0 with the errors.

With all errors zero the model equals the string-built one (tested field by
field in ``tests/test_mjcf.py``).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from ..params import RobotParams

try:
    import mujoco
except ImportError as exc:  # pragma: no cover
    from ..errors import LindeltaError

    raise LindeltaError(f"the MJCF builder needs the 'mujoco' package: {exc}") from exc

from .mujoco import DEFAULT_SOLIMP, _three, slider_ranges

__all__ = ["build_spec", "build_mjcf", "rest_frames", "assemble"]

_INTEGRATORS = {"Euler": mujoco.mjtIntegrator.mjINT_EULER,
                "RK4": mujoco.mjtIntegrator.mjINT_RK4,
                "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
                "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}


def rest_frames(geometry, p0, q0):
    """Rotation (3, 3, 3) of each limb's rods at the reference pose: columns
    (t', n x t', n), n the rod direction at (p0, q0) with the errors and t'
    the tower's t_i made orthogonal to n (equal to t_i without errors)."""
    S = geometry.centres(np.asarray(q0, dtype=float)[None])[0]
    R0 = np.empty((3, 3, 3))
    for i in range(3):
        n = (p0 - S[i]) / geometry.L[i]
        n = n / np.linalg.norm(n)
        t = geometry.t0[i] - (geometry.t0[i] @ n) * n
        t = t / np.linalg.norm(t)
        R0[i] = np.stack([t, np.cross(n, t), n], axis=1)
    return R0


def build_spec(robot: RobotParams, timestep: float = 1e-3, integrator: str = "RK4",
               viscous=0.0, coulomb=0.0, solref=None, solimp=DEFAULT_SOLIMP,
               ctrlrange=None, xy_radius: float | None = None, slider_margin: float = 0.01,
               hinge_margin_deg: float = 3.0, platform_thickness: float | None = None,
               geometry_errors=None):
    """The robot as a ``mujoco.MjSpec`` (options as :func:`build_mjcf`).

    Returns
    -------
    spec : mujoco.MjSpec
    info : dict with ``q0`` (3,) m, ``p0`` (3,) m, ``R0`` (3, 3, 3),
        ``geometry`` (the :class:`~lindelta.calibration.model.Geometry`)
    """
    from ..calibration.model import Geometry, GeometryErrors

    if not isinstance(robot, RobotParams):
        raise ParameterError(f"robot must be a RobotParams, got {type(robot).__name__}")
    if not robot.parallelogram_width > 0:
        raise ParameterError(
            "RobotParams.parallelogram_width must be > 0 for the multibody plant: with the two "
            "rods of a limb coincident nothing holds the platform's orientation")
    timestep = float(timestep)
    if not (math.isfinite(timestep) and 0 < timestep <= 0.01):
        raise ParameterError(f"timestep must be in (0, 0.01] s, got {timestep!r}")
    if integrator not in _INTEGRATORS:
        raise ParameterError(f"integrator must be one of {sorted(_INTEGRATORS)}, got "
                             f"{integrator!r}")
    if solref is None:
        solref = (2.0 * timestep, 1.0)
    solref = tuple(float(v) for v in solref)
    solimp = tuple(float(v) for v in solimp)
    if len(solref) != 2 or len(solimp) != 5:
        raise ParameterError("solref needs 2 values and solimp 5")
    visc = _three(viscous, "viscous")
    coul = _three(coulomb, "coulomb")
    if geometry_errors is None:
        geometry_errors = GeometryErrors()
    if not isinstance(geometry_errors, GeometryErrors):
        raise ParameterError(f"geometry_errors must be GeometryErrors, got "
                             f"{type(geometry_errors).__name__}")
    geom = Geometry(robot, geometry_errors)

    q_range, xy_radius, hinge, p0, q0 = slider_ranges(robot, xy_radius, slider_margin,
                                                     hinge_margin_deg)
    if not geometry_errors.is_zero():
        p0 = geom.forward(q0)
    R0 = rest_frames(geom, p0, q0)
    e, t = geom.e0, geom.t0
    w = robot.parallelogram_width
    r_rod, m_rod = robot.rod_radius, robot.m_l
    vis_r = max(r_rod, 0.002)
    m_plat = robot.m_p + robot.m_load
    rad_p = max(math.hypot(robot.d, 0.5 * w), 0.01)
    h_p = float(platform_thickness if platform_thickness is not None else 0.2 * rad_p)
    if not h_p > 0:
        raise ParameterError(f"platform_thickness must be > 0, got {platform_thickness!r}")
    Ip_z = m_plat * rad_p ** 2 / 2.0
    Ip_x = m_plat * (3 * rad_p ** 2 + h_p ** 2) / 12.0
    s_box = 0.02
    I_s = robot.m_s * (2 * (2 * s_box) ** 2) / 12.0

    spec = mujoco.MjSpec()
    spec.modelname = "lindelta"
    spec.compiler.degree = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.autolimits = True
    spec.option.timestep = timestep
    spec.option.integrator = _INTEGRATORS[integrator]
    spec.option.gravity = np.array(robot.gravity, dtype=float)
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    spec.visual.global_.offwidth = 800
    spec.visual.global_.offheight = 600
    spec.default.geom.contype = 0
    spec.default.geom.conaffinity = 0

    wb = spec.worldbody
    wb.add_light(pos=[0.0, 0.0, 2.5 * robot.z_max], dir=[0.0, 0.0, -1.0])
    wb.add_geom(name="base", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                size=[robot.a * 1.2, 0.005, 0.0], pos=[0.0, 0.0, q_range[0] - 0.01],
                rgba=[0.6, 0.6, 0.6, 0.3])
    s_lo, s_hi = q_range[0] + geom.dq0, q_range[1] + geom.dq0
    for i in range(3):
        a0 = geom.A[i] + s_lo[i] * geom.u[i]
        a1 = geom.A[i] + s_hi[i] * geom.u[i]
        g = wb.add_geom(name=f"rail{i + 1}", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                        size=[0.006, 0.0, 0.0], rgba=[0.4, 0.4, 0.4, 1.0])
        g.fromto = np.concatenate([a0, a1])
    L_i = geom.L
    for i in range(3):
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R0[i]).ravel())
        pos = geom.A[i] + (q0[i] + geom.dq0[i]) * geom.u[i]
        sl = wb.add_body(name=f"slider{i + 1}", pos=pos)
        sl.add_joint(name=f"slide{i + 1}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=geom.u[i],
                     ref=q0[i], range=q_range, limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                     damping=visc[i], frictionloss=coul[i])
        sl.mass = robot.m_s
        sl.ipos = [0.0, 0.0, 0.0]
        sl.inertia = [I_s] * 3
        sl.explicitinertial = True
        sl.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[s_box] * 3, rgba=[0.2, 0.4, 0.8, 1.0])
        L = L_i[i]
        I_t = m_rod * (3 * r_rod ** 2 + L ** 2) / 12.0
        I_a = max(m_rod * r_rod ** 2 / 2.0, 1e-9 * I_t)
        for k, sgn in enumerate((-1.0, 1.0)):
            tag = f"{i + 1}{'ab'[k]}"
            rod = sl.add_body(name=f"rod{tag}", pos=-robot.c * e[i] + sgn * 0.5 * w * t[i],
                              quat=quat)
            h1, h2 = hinge[i]
            rod.add_joint(name=f"rod{tag}_u1", type=mujoco.mjtJoint.mjJNT_HINGE,
                          axis=[1.0, 0.0, 0.0], range=h1, limited=mujoco.mjtLimited.mjLIMITED_TRUE)
            rod.add_joint(name=f"rod{tag}_u2", type=mujoco.mjtJoint.mjJNT_HINGE,
                          axis=[0.0, 1.0, 0.0], range=h2, limited=mujoco.mjtLimited.mjLIMITED_TRUE)
            rod.mass = m_rod
            rod.ipos = [0.0, 0.0, L / 2]
            rod.inertia = [I_t, I_t, I_a]
            rod.explicitinertial = True
            cg = rod.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[vis_r, 0.0, 0.0],
                              rgba=[0.85, 0.55, 0.1, 1.0])
            cg.fromto = [0.0, 0.0, 0.0, 0.0, 0.0, L]
            rod.add_site(name=f"rod{tag}_end", pos=[0.0, 0.0, L], size=[0.003, 0.0, 0.0])
    plat = wb.add_body(name="platform", pos=p0)
    plat.add_freejoint(name="platform_free")
    plat.mass = m_plat
    plat.ipos = [0.0, 0.0, 0.0]
    plat.inertia = [Ip_x, Ip_x, Ip_z]
    plat.explicitinertial = True
    plat.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[rad_p, h_p / 2, 0.0],
                  rgba=[0.2, 0.7, 0.3, 1.0])
    for i in range(3):
        for k, sgn in enumerate((-1.0, 1.0)):
            tag = f"{i + 1}{'ab'[k]}"
            plat.add_site(name=f"plat{tag}", pos=robot.d * e[i] + sgn * 0.5 * w * t[i],
                          size=[0.003, 0.0, 0.0])
    for i in range(3):
        for k in range(2):
            tag = f"{i + 1}{'ab'[k]}"
            spec.add_equality(name=f"close{tag}", type=mujoco.mjtEq.mjEQ_CONNECT,
                              objtype=mujoco.mjtObj.mjOBJ_SITE, name1=f"rod{tag}_end",
                              name2=f"plat{tag}", solref=solref, solimp=solimp)
    for i in range(3):
        act = spec.add_actuator(name=f"f{i + 1}", target=f"slide{i + 1}",
                                trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_motor()
        act.gear = [1.0, 0, 0, 0, 0, 0]
        if ctrlrange is not None:
            lim = float(ctrlrange)
            if not lim > 0:
                raise ParameterError(f"ctrlrange must be > 0 N, got {ctrlrange!r}")
            act.ctrlrange = [-lim, lim]
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    return spec, {"q0": np.asarray(q0, dtype=float), "p0": np.asarray(p0, dtype=float),
                  "R0": R0, "geometry": geom, "q_range": q_range}


def assemble(model, data, info, q) -> np.ndarray:
    """Put a model of :func:`build_spec` at commanded sliders q (3,) m, at
    rest: platform at the error-model forward kinematics of q (not rotated),
    each rod along ``D_i - C_i`` through its universal-joint angles (the
    closed-form counterpart of ``MujocoPlant.reset`` for a robot with
    errors). Runs ``mj_forward``; returns the platform position (3,) m."""
    from .mujoco import _hinge_angles

    q = np.asarray(q, dtype=float).reshape(3)
    geom = info["geometry"]
    p = geom.forward(q)
    S = geom.centres(q[None])[0]
    jid = lambda n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)  # noqa: E731
    mujoco.mj_resetData(model, data)
    for i in range(3):
        data.qpos[model.jnt_qposadr[jid(f"slide{i + 1}")]] = q[i]
        th1, th2, _ = _hinge_angles(info["R0"][i], (p - S[i]) / geom.L[i])
        for ab in "ab":
            data.qpos[model.jnt_qposadr[jid(f"rod{i + 1}{ab}_u1")]] = th1
            data.qpos[model.jnt_qposadr[jid(f"rod{i + 1}{ab}_u2")]] = th2
    a = model.jnt_qposadr[jid("platform_free")]
    data.qpos[a:a + 3] = p
    data.qpos[a + 3:a + 7] = (1.0, 0.0, 0.0, 0.0)
    mujoco.mj_forward(model, data)
    return p


def build_mjcf(robot: RobotParams, timestep: float = 1e-3, integrator: str = "RK4",
               viscous=0.0, coulomb=0.0, solref=None, solimp=DEFAULT_SOLIMP,
               ctrlrange=None, xy_radius: float | None = None, slider_margin: float = 0.01,
               hinge_margin_deg: float = 3.0, platform_thickness: float | None = None,
               geometry_errors=None) -> str:
    """MJCF text of the robot, via :func:`build_spec` and ``MjSpec.to_xml``.

    Same signature and options as :func:`lindelta.plants.mujoco.build_mjcf`,
    plus ``geometry_errors`` (a :class:`~lindelta.calibration.GeometryErrors`
    or None).
    """
    spec, _ = build_spec(robot, timestep, integrator, viscous, coulomb, solref, solimp,
                         ctrlrange, xy_radius, slider_margin, hinge_margin_deg,
                         platform_thickness, geometry_errors)
    spec.compile()
    with _xml_precision(17):
        return spec.to_xml()


class _xml_precision:
    """Digits MuJoCo's XML writer prints (its default is 6 significant digits,
    which moves a 0.5 m coordinate by up to 5e-7 m). MuJoCo exports the setter
    only as the private C symbol ``_mjPRIVATE__set_xml_precision``; where it
    is missing the default stays and :func:`build_mjcf` text is rounded."""

    _fns = None

    def __init__(self, digits: int):
        self.digits = digits

    @classmethod
    def _lib(cls):
        if cls._fns is None:
            import ctypes
            import glob
            import os

            here = os.path.dirname(mujoco.__file__)
            cls._fns = ()
            for path in sorted(glob.glob(os.path.join(here, "libmujoco.so*"))
                               + glob.glob(os.path.join(here, "libmujoco*.dylib"))
                               + glob.glob(os.path.join(here, "mujoco*.dll"))):
                try:
                    lib = ctypes.CDLL(path)
                    get = lib._mjPRIVATE__get_xml_precision
                    put = lib._mjPRIVATE__set_xml_precision
                except (OSError, AttributeError):
                    continue
                get.restype = ctypes.c_int
                put.argtypes = [ctypes.c_int]
                cls._fns = (get, put)
                break
        return cls._fns

    def __enter__(self):
        fns = self._lib()
        self._old = fns[0]() if fns else None
        if fns:
            fns[1](self.digits)
        return self

    def __exit__(self, *exc):
        if self._old is not None:
            self._lib()[1](self._old)
        return False
