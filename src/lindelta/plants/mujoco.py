"""Full multibody plant in MuJoCo, generated from :class:`~lindelta.params.RobotParams`.

The model (``docs/mujoco.md``) is the counterpart of the paper's Simscape
model: 21 degrees of freedom, 18 constraint rows.

* Three sliders on slide joints along Z at ``A_i = a e_i``; ``ref`` is set so
  that ``qpos`` is the absolute slider position ``q_i`` of SPEC.md.
* Each limb a parallelogram of TWO rods (uniform solid cylinders of mass
  ``m_l``, radius ``rod_radius``), ``parallelogram_width`` apart along
  ``t_i = e_z x e_i``. Each rod hangs from its carriage at
  ``C_i +- (w/2) t_i`` on a universal joint (hinge about ``t_i``, then a
  hinge about the rotated second axis) and is closed on the platform by an
  equality ``connect`` between the rod-end site and the platform site at
  ``D_i +- (w/2) t_i``.
* The platform a free body of mass ``m_p + m_load`` with the inertia of a
  disc with thickness. Its orientation is held only by the parallelograms,
  so its tilt is a genuine physics diagnostic.
* Force actuators (``motor``, gear 1) on the sliders; gravity from the robot;
  contacts disabled (the model has no contact geometry on purpose).

Frame, tower order and signs are those of SPEC.md (:mod:`lindelta.params`).
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import numpy as np

from .. import _kernels as K
from .. import status as S
from .._ffi import call_void2, carray, f8_ptr
from .._jit import kernel
from ..errors import LindeltaError, ParameterError, WorkspaceError
from ..params import RobotParams
from ..schema import Field, Invalid, Schema, array, choice, optional, real
from .base import COMMON, READ_SIG, STEP_SIG, Plant, check_reset_state, three

try:  # MuJoCo is a hard dependency, but keep the import error readable
    import mujoco
except ImportError as exc:  # pragma: no cover
    raise LindeltaError(f"the MuJoCo plant needs the 'mujoco' package: {exc}") from exc


_C_ADDR = None


def _c_addresses():
    """Addresses of mj_step and mj_kinematics in the MuJoCo library that the
    Python bindings themselves load (found on first use, then kept)."""
    global _C_ADDR
    if _C_ADDR is not None:
        return _C_ADDR
    import ctypes
    import glob

    here = os.path.dirname(mujoco.__file__)
    libs = (glob.glob(os.path.join(here, f"libmujoco.so.{mujoco.__version__}"))
            + sorted(glob.glob(os.path.join(here, "libmujoco.so*"))
                     + glob.glob(os.path.join(here, "libmujoco*.dylib"))
                     + glob.glob(os.path.join(here, "mujoco*.dll"))))
    for path in libs:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        _C_ADDR = tuple(ctypes.cast(getattr(lib, n), ctypes.c_void_p).value
                        for n in ("mj_step", "mj_kinematics"))
        return _C_ADDR
    raise LindeltaError("the MuJoCo plant cannot find the MuJoCo C library (libmujoco) beside "
                        "the mujoco Python package; reinstall mujoco")


_WARNINGS_ROUTED = False


def _route_mujoco_warnings():
    """Send MuJoCo's warnings to the "lindelta.mujoco" logger instead of a
    MUJOCO_LOG.TXT file in the working directory, unless the user installed a
    handler of their own. Done when the first plant is built, not at import."""
    global _WARNINGS_ROUTED
    import logging

    if not _WARNINGS_ROUTED and mujoco.get_mju_user_warning() is None:
        log = logging.getLogger("lindelta.mujoco")
        mujoco.set_mju_user_warning(lambda msg: log.warning("MuJoCo: %s", msg))
    _WARNINGS_ROUTED = True


#: MuJoCo's own bound on a control value (mjMAXVAL); beyond it mj_step warns
#: "huge value in CTRL" and ignores the force
_MJ_MAXVAL = 1e10
#: Smallest body mass the plant accepts, kg: MuJoCo refuses moving bodies
#: whose mass is at or below mjMINVAL (1e-15) and is ill-conditioned long
#: before; the rigid-rod plant takes massless rods.
MIN_BODY_MASS = 1e-6

__all__ = ["build_mjcf", "export_mjcf", "MujocoPlant", "slider_ranges",
           "DEFAULT_SOLIMP", "DEFAULT_RESIDUAL_LIMIT", "DEFAULT_TILT_LIMIT"]

#: Equality-constraint impedance. MuJoCo's default (0.9 0.95 ...) makes the
#: connect rows 5-10 % soft; because the rods are light (80 g against a 560 g
#: slider) that softness made the slider accelerations at rest 50-100 % wrong
#: in the measurements of research/simulation-engines.md. 0.9999 makes the
#: constraint regularisation 1e-4 of the constraint-space inertia.
DEFAULT_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)

#: Default bound on the largest rod-end gap, m. Measured on the paper's CTC and
#: PID runs: a few 1e-8 m (docs/mujoco.md); 1e-5 m is far above that and still
#: 100x below the millimetre tracking errors under study.
DEFAULT_RESIDUAL_LIMIT = 1e-5
#: Default bound on the platform's rotation away from its assembled
#: orientation, rad. Ideal parallelograms keep it at numerical-noise level
#: (measured < 1e-6 rad); 1e-3 rad flags a mechanism that has come apart.
DEFAULT_TILT_LIMIT = 1e-3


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


# --------------------------------------------------------------------------- #
# MJCF generation


def _f(x) -> str:
    return " ".join(repr(float(v)) for v in np.atleast_1d(x))


def _three(value, name):
    arr = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()
    if not np.isfinite(arr).all() or (arr < 0).any():
        raise ParameterError(f"{name} must be >= 0 and finite (one value or three), got {value!r}")
    return arr


def build_mjcf(robot: RobotParams, timestep: float = 1e-3, integrator: str = "RK4",
               viscous=0.0, coulomb=0.0, solref=None, solimp=DEFAULT_SOLIMP,
               ctrlrange=None, xy_radius: float | None = None, slider_margin: float = 0.01,
               hinge_margin_deg: float = 3.0, platform_thickness: float | None = None) -> str:
    """MJCF text of the robot (see the module docstring for the model).

    Parameters
    ----------
    robot : RobotParams
    timestep : float, s
        MuJoCo step. 1 ms with RK4 gives ~1e-7 m trajectory error.
    integrator : str
        MuJoCo integrator name. RK4 by default: ``implicitfast`` at 1 ms gave
        6.7e-5 m trajectory error (research notes), as large as the effects
        under study.
    viscous, coulomb : float or (3,)
        Rail friction: ``damping`` (N s/m) and ``frictionloss`` (N) on the
        slide joints. Zero by default (no joint damping anywhere).
    solref : (2,) or None
        Equality-constraint reference (time constant s, damping ratio).
        Default (2 timestep, 1): MuJoCo's recommended stiffest stable value;
        its default 0.02 s let the rod ends drift and caused a 2 mm
        trajectory error.
    solimp : (5,)
        Equality-constraint impedance, default :data:`DEFAULT_SOLIMP`.
    ctrlrange : None or float, N
        Symmetric actuator limit; None: unlimited (the simulation loop clips).
    xy_radius, slider_margin, hinge_margin_deg
        Workspace used for the joint ranges (:func:`slider_ranges`).
    platform_thickness : float, m, or None
        Thickness of the platform disc (default a fifth of its radius).

    Returns
    -------
    str : the MJCF document; it loads in MuJoCo on its own.
    """
    if not isinstance(robot, RobotParams):
        raise ParameterError(f"robot must be a RobotParams, got {type(robot).__name__}")
    if not robot.parallelogram_width > 0:
        raise ParameterError(
            "RobotParams.parallelogram_width must be > 0 for the multibody plant: with the two "
            "rods of a limb coincident nothing holds the platform's orientation")
    timestep = float(timestep)
    if not (math.isfinite(timestep) and 0 < timestep <= 0.01):
        raise ParameterError(f"timestep must be in (0, 0.01] s, got {timestep!r}")
    integrators = {"Euler", "RK4", "implicit", "implicitfast"}
    if integrator not in integrators:
        raise ParameterError(f"integrator must be one of {sorted(integrators)}, got {integrator!r}")
    if solref is None:
        solref = (2.0 * timestep, 1.0)
    solref = tuple(float(v) for v in solref)
    solimp = tuple(float(v) for v in solimp)
    if len(solref) != 2 or len(solimp) != 5:
        raise ParameterError("solref needs 2 values and solimp 5")
    visc = _three(viscous, "viscous")
    coul = _three(coulomb, "coulomb")

    q_range, xy_radius, hinge, p0, q0 = slider_ranges(robot, xy_radius, slider_margin,
                                                     hinge_margin_deg)
    R0 = _rod_rest_frames(robot, p0, q0)
    e, t = _frames(robot)
    L, w = robot.L, robot.parallelogram_width
    r_rod = robot.rod_radius
    m_rod = robot.m_l
    # uniform solid cylinder about its end frame: transverse inertia about the
    # centre m(3r^2 + L^2)/12, axial m r^2/2 (floored so MuJoCo accepts r = 0)
    I_t = m_rod * (3 * r_rod ** 2 + L ** 2) / 12.0
    I_a = max(m_rod * r_rod ** 2 / 2.0, 1e-9 * I_t)
    vis_r = max(r_rod, 0.002)

    # platform: a disc through the rod-end points, with thickness
    m_plat = robot.m_p + robot.m_load
    rad_p = max(math.hypot(robot.d, 0.5 * w), 0.01)
    h_p = platform_thickness if platform_thickness is not None else 0.2 * rad_p
    h_p = float(h_p)
    if not h_p > 0:
        raise ParameterError(f"platform_thickness must be > 0, got {platform_thickness!r}")
    Ip_z = m_plat * rad_p ** 2 / 2.0
    Ip_x = m_plat * (3 * rad_p ** 2 + h_p ** 2) / 12.0

    s_box = 0.02  # slider visual half size, m; its inertia is that of a cube
    I_s = robot.m_s * (2 * (2 * s_box) ** 2) / 12.0

    eq_attr = f'solref="{_f(solref)}" solimp="{_f(solimp)}"'
    lines = [
        '<mujoco model="lindelta">',
        "  <!-- generated by lindelta.plants.mujoco.build_mjcf from RobotParams; do not edit -->",
        f"  <!-- robot: {json.dumps(robot.to_dict())} -->",
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        f'  <option timestep="{_f(timestep)}" integrator="{integrator}" gravity="{_f(robot.gravity)}">',
        '    <flag contact="disable"/>',
        "  </option>",
        '  <visual><global offwidth="800" offheight="600"/></visual>',
        "  <default><geom contype=\"0\" conaffinity=\"0\"/></default>",
        "  <worldbody>",
        f'    <light pos="0 0 {_f(2.5 * robot.z_max)}" dir="0 0 -1"/>',
        f'    <geom name="base" type="cylinder" size="{_f(robot.a * 1.2)} 0.005" '
        f'pos="0 0 {_f(q_range[0] - 0.01)}" rgba="0.6 0.6 0.6 0.3"/>',
    ]
    for i in range(3):
        A = robot.a * e[i]
        lines.append(f'    <geom name="rail{i + 1}" type="capsule" size="0.006" '
                     f'fromto="{_f([A[0], A[1], q_range[0]])} {_f([A[0], A[1], q_range[1]])}" '
                     f'rgba="0.4 0.4 0.4 1"/>')
    for i in range(3):
        A = robot.a * e[i]
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R0[i]).ravel())
        lines += [
            f'    <body name="slider{i + 1}" pos="{_f([A[0], A[1], q0[i]])}">',
            f'      <joint name="slide{i + 1}" type="slide" axis="0 0 1" ref="{_f(q0[i])}" '
            f'range="{_f(q_range)}" damping="{_f(visc[i])}" frictionloss="{_f(coul[i])}"/>',
            f'      <inertial pos="0 0 0" mass="{_f(robot.m_s)}" diaginertia="{_f([I_s] * 3)}"/>',
            f'      <geom type="box" size="{s_box} {s_box} {s_box}" rgba="0.2 0.4 0.8 1"/>',
        ]
        for k, sgn in enumerate((-1.0, 1.0)):
            tag = f"{i + 1}{'ab'[k]}"
            pos = -robot.c * e[i] + sgn * 0.5 * w * t[i]
            h1, h2 = hinge[i]
            lines += [
                f'      <body name="rod{tag}" pos="{_f(pos)}" quat="{_f(quat)}">',
                f'        <joint name="rod{tag}_u1" type="hinge" axis="1 0 0" range="{_f(h1)}"/>',
                f'        <joint name="rod{tag}_u2" type="hinge" axis="0 1 0" range="{_f(h2)}"/>',
                f'        <inertial pos="0 0 {_f(L / 2)}" mass="{_f(m_rod)}" '
                f'diaginertia="{_f([I_t, I_t, I_a])}"/>',
                f'        <geom type="cylinder" fromto="0 0 0 0 0 {_f(L)}" size="{_f(vis_r)}" '
                f'rgba="0.85 0.55 0.1 1"/>',
                f'        <site name="rod{tag}_end" pos="0 0 {_f(L)}" size="0.003"/>',
                "      </body>",
            ]
        lines.append("    </body>")
    lines += [
        f'    <body name="platform" pos="{_f(p0)}">',
        '      <freejoint name="platform_free"/>',
        f'      <inertial pos="0 0 0" mass="{_f(m_plat)}" diaginertia="{_f([Ip_x, Ip_x, Ip_z])}"/>',
        f'      <geom type="cylinder" size="{_f(rad_p)} {_f(h_p / 2)}" rgba="0.2 0.7 0.3 1"/>',
    ]
    for i in range(3):
        for k, sgn in enumerate((-1.0, 1.0)):
            tag = f"{i + 1}{'ab'[k]}"
            pos = robot.d * e[i] + sgn * 0.5 * w * t[i]
            lines.append(f'      <site name="plat{tag}" pos="{_f(pos)}" size="0.003"/>')
    lines += ["    </body>", "  </worldbody>", "  <equality>"]
    for i in range(3):
        for k in range(2):
            tag = f"{i + 1}{'ab'[k]}"
            lines.append(f'    <connect name="close{tag}" site1="rod{tag}_end" site2="plat{tag}" '
                         f'{eq_attr}/>')
    lines += ["  </equality>", "  <actuator>"]
    for i in range(3):
        cr = ""
        if ctrlrange is not None:
            lim = float(ctrlrange)
            if not lim > 0:
                raise ParameterError(f"ctrlrange must be > 0 N, got {_f(ctrlrange)}")
            cr = f' ctrlrange="{_f(-lim)} {_f(lim)}"'
        lines.append(f'    <motor name="f{i + 1}" joint="slide{i + 1}" gear="1"{cr}/>')
    lines += ["  </actuator>", "</mujoco>", ""]
    return "\n".join(lines)


def export_mjcf(robot: RobotParams, path, **options) -> Path:
    """Write :func:`build_mjcf` of ``robot`` to ``path`` (checked to load)."""
    from ..io import atomic_write_text

    xml = build_mjcf(robot, **options)
    mujoco.MjModel.from_xml_string(xml)  # refuse to write a model that does not load
    return atomic_write_text(Path(path), xml)


# --------------------------------------------------------------------------- #
# the plant
#
# pi: m, d, mj_step, mj_kinematics, qpos, qvel, ctrl, site_xpos (addresses),
#     nq, nv, nsite, qa (3), va (3), pq, s1 (6), s2 (6), nlim, lim_adr (nlim)
# pf: residual limit, tilt limit, ctrl limit, lim lo/hi (2 nlim)
_PI_QA, _PI_VA, _PI_PQ, _PI_S1, _PI_S2, _PI_NLIM = 11, 14, 17, 18, 24, 30


@kernel(signature=READ_SIG)
def mujoco_read(pf, pi, q, qd, p, diag, info):
    qpos = carray(f8_ptr(pi[4]), pi[8])
    qvel = carray(f8_ptr(pi[5]), pi[9])
    sx = carray(f8_ptr(pi[7]), 3 * pi[10])
    pq = pi[_PI_PQ]
    for i in range(3):
        q[i] = qpos[pi[_PI_QA + i]]
        qd[i] = qvel[pi[_PI_VA + i]]
        p[i] = qpos[pq + i]
    call_void2(pi[3], pi[0], pi[1])  # mj_kinematics: site positions of this qpos
    best = 0.0
    for k in range(6):
        a = 3 * pi[_PI_S1 + k]
        b = 3 * pi[_PI_S2 + k]
        dx = sx[a] - sx[b]
        dy = sx[a + 1] - sx[b + 1]
        dz = sx[a + 2] - sx[b + 2]
        v = dx * dx + dy * dy + dz * dz
        if not v <= best:  # also propagates NaN
            best = v
    gap = np.sqrt(best)
    w = abs(qpos[pq + 3])
    if w > 1.0:
        w = 1.0
    tilt = 2.0 * np.arccos(w)
    diag[0] = gap
    diag[1] = tilt
    if not (np.isfinite(gap) and np.isfinite(tilt)):
        return S.DIVERGED
    for i in range(3):
        if not (np.isfinite(q[i]) and np.isfinite(qd[i]) and np.isfinite(p[i])):
            return S.DIVERGED
    if gap > pf[0]:
        info[0] = gap
        info[1] = pf[0]
        return S.CONSTRAINT_GAP
    if tilt > pf[1]:
        info[0] = tilt
        info[1] = pf[1]
        return S.TILT
    nlim = pi[_PI_NLIM]
    for j in range(nlim):
        x = qpos[pi[_PI_NLIM + 1 + j]]
        if x < pf[3 + 2 * j] or x > pf[4 + 2 * j]:
            info[0] = j
            info[1] = x
            return S.JOINT_LIMIT
    return S.OK


@kernel(signature=STEP_SIG)
def mujoco_step(pf, pi, f, n, f_applied, info):
    ctrl = carray(f8_ptr(pi[6]), 3)
    lim = pf[2]
    for i in range(3):
        x = f[i]
        if not abs(x) <= _MJ_MAXVAL:  # MuJoCo would refuse it and warn
            return S.BAD_CTRL
        if x > lim:
            x = lim
        elif x < -lim:
            x = -lim
        f_applied[i] = x
        ctrl[i] = x
    for _ in range(n):
        call_void2(pi[2], pi[0], pi[1])
    return S.OK


def _solimp(v):
    vals = array(5)(v)
    d0, d1, width, mid, power = vals
    if not (0 < d0 < 1 and 0 < d1 < 1):
        raise Invalid(f"dmin and dmax (elements 0, 1) must be in (0, 1), got {vals.tolist()}")
    if not (width > 0 and 0 < mid < 1 and power >= 1):
        raise Invalid(f"needs width > 0, midpoint in (0, 1) and power >= 1 (elements 2-4), got "
                      f"{vals.tolist()}")
    return [float(x) for x in vals]


_solimp.kind = "list of 5 numbers (dmin, dmax in (0, 1), width > 0, midpoint in (0, 1), power >= 1)"


def _solref(v):
    vals = array(2, positive=True)(v)
    return [float(x) for x in vals]


_solref.kind = "list of 2 numbers > 0 (time constant s, damping ratio)"


class MujocoPlant(Plant):
    """The robot as a MuJoCo multibody system (21 DOF, 18 constraint rows),
    generated from its RobotParams (``docs/mujoco.md``).

    Each sample logs the largest rod-end gap and the platform tilt; a run
    stops, incomplete, when either exceeds its bound, when a joint reaches
    its range (the robot is then no longer the modelled one), or when MuJoCo
    reports an unstable simulation.
    """

    name = "mujoco"
    summary_text = "MuJoCo multibody model: two rods per limb, universal joints, loop closures"
    read = mujoco_read
    step_fn = mujoco_step
    diagnostics = ("constraint_residual_m", "platform_tilt_rad")
    max_physics_dt = 0.01
    chunk_ticks = 250
    schema = COMMON | Schema(
        residual_limit=Field(real(positive=True), DEFAULT_RESIDUAL_LIMIT, "m",
                             "largest allowed rod-end gap before the run stops"),
        tilt_limit=Field(real(positive=True), DEFAULT_TILT_LIMIT, "rad",
                         "largest allowed platform tilt before the run stops"),
        rod_radius=Field(optional(real(nonneg=True)), None, "m",
                         "overrides robot.rod_radius (e.g. 1e-4 for slender rods)"),
        integrator=Field(choice("RK4", "Euler", "implicit", "implicitfast"), "RK4", "",
                         "MuJoCo integrator"),
        solref=Field(optional(_solref), None, "s, -",
                     "equality-constraint reference; default (2 physics_dt, 1)"),
        solimp=Field(_solimp, list(DEFAULT_SOLIMP), "", "equality-constraint impedance"),
        ctrlrange=Field(optional(real(positive=True, hi=1e10)), None, "N",
                        "the engine's own actuator limit (forces are clipped to +-ctrlrange)"),
        xy_radius=Field(optional(real(positive=True)), None, "m",
                        "radius of the XY disc the joint ranges are sized for (default: the "
                        "disc where cond(J) <= 10)"),
        slider_margin=Field(real(nonneg=True, hi=1.0), 0.01, "m",
                            "margin of the slider ranges beyond the workspace"),
        hinge_margin_deg=Field(real(nonneg=True, hi=45.0), 3.0, "deg",
                               "margin of the universal-joint ranges beyond the workspace"),
        platform_thickness=Field(optional(real(lo=1e-5, hi=1.0)), None, "m",
                                 "thickness of the platform disc (default a fifth of its radius)"),
    )

    @classmethod
    def validate(cls, robot: RobotParams, options: dict) -> None:
        """The checks that need no engine (run by the config loader)."""
        for name, m in (("m_l", robot.m_l), ("m_s", robot.m_s),
                        ("m_p", robot.m_p + robot.m_load)):
            if not m >= MIN_BODY_MASS:
                key = name
                raise ParameterError(
                    f"the MuJoCo plant needs every body heavier than {MIN_BODY_MASS:g} kg "
                    f"(MuJoCo refuses lighter moving bodies); robot.{key} gives {m:g} kg: use "
                    f"at least {MIN_BODY_MASS:g} kg, or plant type = 'rigid-rod', which takes "
                    f"massless rods", keys=key)
        if not robot.parallelogram_width > 0:
            raise ParameterError(
                "RobotParams.parallelogram_width must be > 0 for the multibody plant: with the "
                "two rods of a limb coincident nothing holds the platform's orientation",
                keys="parallelogram_width")
        rr = options.get("rod_radius")
        if rr is not None and not rr < 0.25 * robot.L:
            raise ParameterError(f"rod_radius = {rr} m is not slender: it must be < L/4 = "
                                 f"{0.25 * robot.L:g} m", keys="rod_radius",
                                 reason=f"must be < L/4 = {0.25 * robot.L:g} m, got {rr}")

    def _build(self):
        o = self.options
        self.validate(self.robot, o)
        _route_mujoco_warnings()
        step_addr, kin_addr = _c_addresses()
        robot = self.robot if o["rod_radius"] is None else self.robot.replace(
            rod_radius=o["rod_radius"])
        self.robot = robot
        self.residual_limit = float(o["residual_limit"])
        self.tilt_limit = float(o["tilt_limit"])
        mjcf = {k: o[k] for k in ("integrator", "solref", "solimp", "ctrlrange", "xy_radius",
                                  "slider_margin", "hinge_margin_deg", "platform_thickness")}
        self._mjcf_options = {k: v for k, v in mjcf.items() if v is not None}
        self.xml = build_mjcf(robot, timestep=self.physics_dt, viscous=self.viscous,
                              coulomb=self.coulomb, **self._mjcf_options)
        try:
            self.model = m = mujoco.MjModel.from_xml_string(self.xml)
        except ValueError as exc:
            raise ParameterError(f"MuJoCo cannot build this robot: {exc}") from None
        self.data = d = mujoco.MjData(m)

        jid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)  # noqa: E731
        self._qa = np.array([m.jnt_qposadr[jid(f"slide{i + 1}")] for i in range(3)])
        self._va = np.array([m.jnt_dofadr[jid(f"slide{i + 1}")] for i in range(3)])
        hinges = [f"rod{i + 1}{ab}_u{h}" for i in range(3) for ab in "ab" for h in (1, 2)]
        self._hq = np.array([m.jnt_qposadr[jid(n)] for n in hinges]).reshape(6, 2)
        self._hv = np.array([m.jnt_dofadr[jid(n)] for n in hinges]).reshape(6, 2)
        fj = jid("platform_free")
        self._pq = int(m.jnt_qposadr[fj])
        self._pv = int(m.jnt_dofadr[fj])
        sid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n)  # noqa: E731
        tags = [f"{i + 1}{ab}" for i in range(3) for ab in "ab"]
        s1 = [sid(f"rod{t}_end") for t in tags]
        s2 = [sid(f"plat{t}") for t in tags]
        self.q_range = np.array(m.jnt_range[jid("slide1")])
        # limited joints: the sliders, then the hinges (status.JOINT_LIMIT names them)
        lim_names = [f"slide{i + 1}" for i in range(3)] + hinges
        lim = [(int(m.jnt_qposadr[jid(n)]), *m.jnt_range[jid(n)]) for n in lim_names]
        self._lim_names = lim_names
        p0 = np.array([0.0, 0.0, 0.5 * (robot.z_min + robot.z_max)])
        q0, _ = K.ik(robot.packed, p0)
        self._R0 = _rod_rest_frames(robot, p0, q0)
        self._e = robot.e
        self._solref = tuple(float(v) for v in m.eq_solref[0])
        self._solimp = tuple(float(v) for v in m.eq_solimp[0])
        ctrl_lim = float(o["ctrlrange"]) if o["ctrlrange"] is not None else np.inf
        self.pf = np.array([self.residual_limit, self.tilt_limit, ctrl_lim]
                           + [x for _, lo, hi in lim for x in (lo, hi)], dtype=float)
        self.pi = np.array([m._address, d._address, step_addr, kin_addr,
                            d.qpos.ctypes.data, d.qvel.ctypes.data, d.ctrl.ctypes.data,
                            d.site_xpos.ctypes.data, m.nq, m.nv, m.nsite,
                            *self._qa, *self._va, self._pq, *s1, *s2, len(lim),
                            *[a for a, _, _ in lim]], dtype=np.int64)
        self._warn = [d.warning[int(mujoco.mjtWarning.mjWARN_BADQACC)],
                      d.warning[int(mujoco.mjtWarning.mjWARN_BADCTRL)]]
        self._warn0 = [w.number for w in self._warn]
        self.reset(q0, np.zeros(3))

    def reset(self, q, qd):
        """Assemble the mechanism at slider state (q, qd) (m, m/s): platform at
        forward kinematics of q with velocity J^-1 qd, rods along D_i - C_i
        with the hinge rates that keep the rod ends on the platform."""
        q, qd = check_reset_state(q, qd)
        lo, hi = self.q_range
        if q.min() < lo or q.max() > hi:
            raise WorkspaceError(
                f"q = {q.tolist()} leaves the model's slider range [{lo:.4g}, {hi:.4g}] m "
                f"(the workspace z in [{self.robot.z_min}, {self.robot.z_max}] m plus margin)")
        rp = self.robot.packed
        p, st = K.fk(rp, q)
        if st != K.OK:
            raise WorkspaceError(f"q = {q.tolist()} has no forward-kinematics solution")
        J, st = K.jac(rp, p, q)
        if st != K.OK:
            raise WorkspaceError(f"q = {q.tolist()} is singular")
        pd = np.linalg.solve(J, qd)
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        qpos = d.qpos
        qvel = d.qvel
        qpos[self._qa] = q
        qvel[self._va] = qd
        qpos[self._pq:self._pq + 3] = p
        qpos[self._pq + 3:self._pq + 7] = (1.0, 0.0, 0.0, 0.0)
        qvel[self._pv:self._pv + 3] = pd
        qvel[self._pv + 3:self._pv + 6] = 0.0
        ez = np.array([0.0, 0.0, 1.0])
        for i in range(3):
            l = (p - self.robot.R * self._e[i] - q[i] * ez) / self.robot.L
            ld = (pd - qd[i] * ez) / self.robot.L
            th1, th2, v = _hinge_angles(self._R0[i], l)
            vd = self._R0[i].T @ ld
            th2d = vd[0] / math.cos(th2)
            th1d = (-v[2] * vd[1] + v[1] * vd[2]) / (v[1] ** 2 + v[2] ** 2)
            for k in (2 * i, 2 * i + 1):
                qpos[self._hq[k]] = (th1, th2)
                qvel[self._hv[k]] = (th1d, th2d)
        mujoco.mj_forward(m, d)
        self._warn0 = [w.number for w in self._warn]

    def check_chunk(self, t0, t1):
        now = [w.number for w in self._warn]
        if now != self._warn0:
            self._warn0 = now
            return "MuJoCo warning: " + ("bad acceleration" if now[0] else "bad control")
        return None

    def summary(self, extra=None):
        extra = extra or {}
        gap = np.asarray(extra.get("constraint_residual_m", []))
        tilt = np.asarray(extra.get("platform_tilt_rad", []))
        return {"max_constraint_residual_m": float(np.nanmax(gap)) if gap.size else 0.0,
                "max_platform_tilt_rad": float(np.nanmax(tilt)) if tilt.size else 0.0,
                "residual_limit_m": self.residual_limit, "tilt_limit_rad": self.tilt_limit,
                "physics_steps": None}

    def settings(self):
        m = self.model
        integ = {int(mujoco.mjtIntegrator.mjINT_RK4): "RK4",
                 int(mujoco.mjtIntegrator.mjINT_EULER): "Euler",
                 int(mujoco.mjtIntegrator.mjINT_IMPLICIT): "implicit",
                 int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST): "implicitfast"}[int(m.opt.integrator)]
        return {"name": self.name, "engine": "mujoco", "mujoco_version": mujoco.__version__,
                "integrator": integ, "physics_dt": self.physics_dt,
                "equality_solref": list(self._solref), "equality_solimp": list(self._solimp),
                "viscous_n_s_per_m": self.viscous.tolist(), "coulomb_n": self.coulomb.tolist(),
                "residual_limit_m": self.residual_limit, "tilt_limit_rad": self.tilt_limit,
                "slider_range_m": self.q_range.tolist(),
                "nq": int(m.nq), "nv": int(m.nv), "n_equality_rows": 3 * int(m.neq),
                "mjcf_options": {k: (list(v) if isinstance(v, tuple) else v)
                                 for k, v in self._mjcf_options.items()},
                "robot": self.robot.to_dict()}

    # helpers used by tests and the viewer ----------------------------------
    def slider_accel(self, f):
        """Slider accelerations (3,) m/s^2 at the current state under forces f
        (one mj_forward; the state is not advanced)."""
        self.data.ctrl[:] = f
        mujoco.mj_forward(self.model, self.data)
        return self.data.qacc[self._va].copy()

    def energy(self):
        """Kinetic + gravitational potential energy (J) of the current state,
        as MuJoCo computes it (mj_energyPos / mj_energyVel)."""
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_energyPos(m, d)
        mujoco.mj_crb(m, d)  # fills d.M for mj_energyVel
        mujoco.mj_energyVel(m, d)
        return float(d.energy[0] + d.energy[1])


# --------------------------------------------------------------------------- #
# interactive replay


def _read_timeseries(path: Path):
    """(t (N,), q (N, 3)) of a lindelta time series CSV."""
    from ..experiments.outputs import read_timeseries_csv

    ts = read_timeseries_csv(path)
    try:
        return ts["t_s"], np.column_stack([ts[f"q{i}_m"] for i in (1, 2, 3)])
    except KeyError as exc:
        raise LindeltaError(f"{path} has no column {exc.args[0]!r}") from None


def _check_window_system() -> None:
    """Raise LindeltaError unless GLFW can open the display: MuJoCo's viewer
    otherwise ends the whole process ("could not initialize GLFW") without an
    error the caller can catch."""
    import warnings

    where = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    try:
        import glfw
    except Exception as exc:  # pragma: no cover - glfw comes with mujoco
        raise LindeltaError(f"the MuJoCo viewer cannot start: no GLFW ({exc})") from None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ok = glfw.init()
    if not ok:
        raise LindeltaError(f"the MuJoCo viewer cannot open a window on display {where!r} "
                            f"(GLFW could not initialise: is a display server running there?); "
                            f"use 'lindelta animate' to make a GIF instead")
    glfw.terminate()


def view(result_dir, speed: float = 1.0) -> None:
    """Replay a result directory in MuJoCo's interactive viewer.

    Reads every ``timeseries*.csv`` in ``result_dir`` (columns t, q1, q2, q3,
    others ignored) and the robot from ``results.json`` if present, and plays
    the runs one after another in real time (times ``speed``).

    Raises
    ------
    LindeltaError
        if the directory holds no time series, or no display is available.
    """
    result_dir = Path(result_dir)
    if not result_dir.is_dir():
        raise LindeltaError(f"{result_dir} is not a directory")
    # reproduce writes timeseries_ctc.csv / timeseries_pid.csv, simulate timeseries.csv
    files = sorted(result_dir.glob("timeseries*.csv"))
    if not files:
        raise LindeltaError(f"{result_dir} holds no timeseries*.csv file to replay (write one "
                            f"with 'lindelta reproduce' or 'lindelta simulate')")
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise LindeltaError("no display: the MuJoCo viewer needs a graphical session "
                            "(DISPLAY or WAYLAND_DISPLAY is not set); use 'lindelta animate' "
                            "to make a GIF instead")
    runs = [_read_timeseries(f) for f in files]
    from ..experiments.outputs import load_result_robot

    plant = MujocoPlant(load_result_robot(result_dir)[0])
    _check_window_system()
    try:
        import mujoco.viewer

        handle = mujoco.viewer.launch_passive(plant.model, plant.data)
    except Exception as exc:  # the viewer cannot start (no GL, no GLFW, ...)
        raise LindeltaError(f"the MuJoCo viewer cannot start: {exc}") from None
    with handle as v:
        for t, q in runs:
            t0 = time.perf_counter()
            for k in range(t.size):
                if not v.is_running():
                    return
                try:
                    plant.reset(q[k], np.zeros(3))
                except WorkspaceError:
                    continue
                v.sync()
                lag = (t[k] - t[0]) / speed - (time.perf_counter() - t0)
                if lag > 0:
                    time.sleep(lag)
