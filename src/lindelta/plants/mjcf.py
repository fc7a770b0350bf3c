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
from pathlib import Path

import numpy as np

from .. import _kernels as K
from ..errors import ParameterError, WorkspaceError
from ..params import RobotParams

try:
    import mujoco
except ImportError as exc:  # pragma: no cover
    from ..errors import LindeltaError

    raise LindeltaError(f"the MJCF builder needs the 'mujoco' package: {exc}") from exc


#: Equality-constraint impedance. MuJoCo's default (0.9 0.95 ...) makes the
#: connect rows 5-10 % soft; because the rods are light (80 g against a 560 g
#: slider) that softness made the slider accelerations at rest 50-100 % wrong
#: in the measurements of research/simulation-engines.md. 0.9999 makes the
#: constraint regularisation 1e-4 of the constraint-space inertia.
DEFAULT_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)


# --------------------------------------------------------------------------- #
# geometry helpers


def _frames(robot: RobotParams):
    """Per limb i: e_i, t_i = e_z x e_i (both (3,))."""
    e = robot.e
    t = np.stack([-e[:, 1], e[:, 0], np.zeros(3)], axis=1)
    return e, t


def _rod_rest_frames(robot: RobotParams, p0, q0):
    """Rotation R0_i (3, 3) of each limb's rods at the assembled reference pose:
    columns (t_i, n_i x t_i, n_i) with n_i the rod direction at (p0, q0)."""
    e, t = _frames(robot)
    R0 = np.empty((3, 3, 3))
    for i in range(3):
        n = (p0 - robot.R * e[i] - q0[i] * np.array([0.0, 0.0, 1.0])) / robot.L
        R0[i] = np.stack([t[i], np.cross(n, t[i]), n], axis=1)
    return R0


def _hinge_angles(R0, l):
    """Universal-joint angles (theta1 about t, theta2 about the rotated second
    axis) that point the rod along unit vector l: l = R0 Rx(th1) Ry(th2) e_z."""
    v = R0.T @ l
    th2 = math.asin(max(-1.0, min(1.0, v[0])))
    th1 = math.atan2(-v[1], v[2])
    return th1, th2, v


def _workspace_samples(robot: RobotParams, xy_radius: float, n_ang=181, n_rad=6, n_z=6):
    ang = np.linspace(0.0, 2.0 * np.pi, n_ang)
    pts = [np.array([0.0, 0.0, z]) for z in np.linspace(robot.z_min, robot.z_max, n_z)]
    for z in np.linspace(robot.z_min, robot.z_max, n_z):
        for rad in np.linspace(xy_radius / n_rad, xy_radius, n_rad):
            pts.extend(np.stack([rad * np.cos(ang), rad * np.sin(ang), np.full(n_ang, z)], 1))
    return np.array(pts)


def reachable_radius(robot: RobotParams, cond_max: float = 10.0) -> float:
    """Radius (m) of the largest XY disc centred on the Z axis on which
    cond(J) <= cond_max (J depends on the platform's XY only, not on z)."""
    ang = np.linspace(0.0, 2.0 * np.pi, 361)
    rp = robot.packed

    def ok(rad):
        for a in ang:
            p = np.array([rad * math.cos(a), rad * math.sin(a), robot.z_max])
            q, st = K.ik(rp, p)
            if st != K.OK:
                return False
            J, st = K.jac(rp, p, q)
            if st != K.OK or not np.linalg.cond(J) <= cond_max:
                return False
        return True

    lo, hi = 0.0, robot.L + robot.R
    if not ok(0.0):
        raise ParameterError(f"the robot's centre point has cond(J) > {cond_max}")
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def slider_ranges(robot: RobotParams, xy_radius: float | None = None, margin: float = 0.01,
                  hinge_margin_deg: float = 3.0, cond_max: float = 10.0):
    """Joint ranges of the generated model.

    Slider range: the slider positions used by platform positions with z in
    [z_min, z_max] over the centred XY disc of radius ``xy_radius`` (default:
    the disc with cond(J) <= ``cond_max``), widened by ``margin`` (m).
    Universal-joint ranges: the hinge angles used over the same workspace,
    widened by ``hinge_margin_deg``. The hinge ranges are what keep an
    unforced robot in its assembly mode (rods cannot pass horizontal); the
    function checks that every rod keeps a positive elevation over the whole
    hinge box and raises ParameterError otherwise.

    Returns
    -------
    q_range : (2,) m, xy_radius : float m, hinge_ranges : (3, 2, 2) rad
        (limb, hinge 1/2, lo/hi), p0, q0 : (3,) the assembled reference pose.
    """
    if xy_radius is None:
        xy_radius = reachable_radius(robot, cond_max)
    xy_radius = float(xy_radius)
    pts = _workspace_samples(robot, xy_radius)
    qs = np.empty_like(pts)
    rp = robot.packed
    for k, p in enumerate(pts):
        qs[k], st = K.ik(rp, p)
        if st != K.OK:
            raise WorkspaceError(f"xy_radius = {xy_radius} m: p = {p.tolist()} is out of reach")
    q_range = np.array([qs.min() - margin, qs.max() + margin])
    p0 = np.array([0.0, 0.0, 0.5 * (robot.z_min + robot.z_max)])
    q0, _ = K.ik(rp, p0)
    R0 = _rod_rest_frames(robot, p0, q0)
    e = robot.e
    hinge = np.empty((3, 2, 2))
    mg = math.radians(hinge_margin_deg)
    for i in range(3):
        l = (pts - robot.R * e[i] - qs[:, i:i + 1] * np.array([0.0, 0.0, 1.0])) / robot.L
        v = l @ R0[i]
        th2 = np.arcsin(np.clip(v[:, 0], -1, 1))
        th1 = np.arctan2(-v[:, 1], v[:, 2])
        hinge[i, 0] = th1.min() - mg, th1.max() + mg
        hinge[i, 1] = th2.min() - mg, th2.max() + mg
        # elevation of the rod over the whole hinge box must stay positive
        a1 = np.linspace(*hinge[i, 0], 41)[:, None]
        a2 = np.linspace(*hinge[i, 1], 41)[None, :]
        vb = np.stack([np.sin(a2) + 0 * a1, -np.sin(a1) * np.cos(a2), np.cos(a1) * np.cos(a2)], -1)
        lz = vb @ R0[i][2]
        if not lz.min() > 0.0:
            raise ParameterError(
                f"the universal-joint range of limb {i + 1} (workspace xy_radius {xy_radius:.4g} m "
                f"plus {hinge_margin_deg} deg) lets a rod pass horizontal; use a smaller "
                f"xy_radius or hinge margin")
    return q_range, xy_radius, hinge, p0, q0


def _three(value, name):
    arr = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()
    if not np.isfinite(arr).all() or (arr < 0).any():
        raise ParameterError(f"{name} must be >= 0 and finite (one value or three), got {value!r}")
    return arr



__all__ = ["build_spec", "build_mjcf", "export_mjcf", "rest_frames", "assemble", "slider_ranges",
           "DEFAULT_SOLIMP"]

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
        ``geometry`` (the :class:`~lindelta.geometry.Geometry`), ``q_range``
        (3, 2) m (each slide joint's range, rails in tower order)
    """
    from ..geometry import Geometry, GeometryErrors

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

    if xy_radius is None:  # the robot's own limits: every accepted point is reachable
        from ..kinematics import joint_ranges
        q_range, hinge, p0, q0 = joint_ranges(robot, slider_margin)
    else:
        q_range, xy_radius, hinge, p0, q0 = slider_ranges(robot, xy_radius, slider_margin,
                                                         hinge_margin_deg)
        q_range = np.tile(q_range, (3, 1))
    # q_range (3, 2): the slide joint range of each rail, tower order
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
                size=[robot.a * 1.2, 0.005, 0.0], pos=[0.0, 0.0, q_range[:, 0].min() - 0.01],
                rgba=[0.6, 0.6, 0.6, 0.3])
    s_lo, s_hi = q_range[:, 0] + geom.dq0, q_range[:, 1] + geom.dq0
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
                     ref=q0[i], range=q_range[i], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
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
                          axis=[1.0, 0.0, 0.0], range=h1, limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                          solref_limit=list(solref), solimp_limit=list(solimp))
            rod.add_joint(name=f"rod{tag}_u2", type=mujoco.mjtJoint.mjJNT_HINGE,
                          axis=[0.0, 1.0, 0.0], range=h2, limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                          solref_limit=list(solref), solimp_limit=list(solimp))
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
    return spec_xml(spec, robot)


def spec_xml(spec, robot: RobotParams) -> str:
    """MJCF text of a spec from :func:`build_spec`, marked as lindelta's."""
    spec.compile()
    with _xml_precision(17):
        xml = spec.to_xml()
    head, _, rest = xml.partition("\n")
    import json
    mark = ("  <!-- generated by lindelta.plants.mjcf.build_mjcf from RobotParams; do not edit -->\n"
            f"  <!-- robot: {json.dumps(robot.to_dict())} -->\n")
    return head + "\n" + mark + rest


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


def export_mjcf(robot: RobotParams, path, **options) -> Path:
    """Write :func:`build_mjcf` of ``robot`` to ``path`` (checked to load)."""
    from ..io import atomic_write_text

    xml = build_mjcf(robot, **options)
    mujoco.MjModel.from_xml_string(xml)  # refuse to write a model that does not load
    return atomic_write_text(Path(path), xml)


